// Exact values of a recorded hybrid arc at arbitrary times, from its flow segments.
#pragma once

#include "neurospike/simulator.hpp"
#include "neurospike/system.hpp"

#include <Eigen/Dense>

#include <cstddef>
#include <cstdint>

namespace neurospike {

// Row-major (samples x columns) so that numpy receives C-contiguous arrays.
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Samples {
  RowMatrix states;         // (T, n)
  RowMatrix potentials;     // (T, 2K), pair-major; never above their thresholds
  RowMatrix outputs;        // (T, p) measured: C x + w
  RowMatrix true_outputs;   // (T, p) C x
};

// Borrowed view of recorded flow segments (see SegmentLog), so that callers holding them in
// their own arrays need not copy millions of segments to sample a few times.
struct SegmentView {
  FlowMethod method = FlowMethod::Taylor;  // the flow the run took (never Auto)
  const double* time = nullptr;
  const double* z = nullptr;            // size * dim
  const std::int8_t* sign = nullptr;    // size * watched
  std::size_t size = 0;
};

inline SegmentView view(const SegmentLog& log) {
  return {log.method, log.time.data(), log.z.data(), log.sign.data(), log.size()};
}

// Values at `times` (any order, each within [segments.time[0], t_end]) of the arc whose
// segments were recorded by a Simulator on `system`, by the flow method the run took (one flow,
// built once per call). At a jump instant the post-jump value is returned. Throws
// std::invalid_argument for times outside the recorded range or NaN, or for a method Auto.
Samples sample_arc(const System& system, const SegmentView& segments, double t_end,
                   const Eigen::Ref<const Eigen::VectorXd>& times);

}  // namespace neurospike
