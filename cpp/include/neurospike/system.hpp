// The closed-loop hybrid system: an LTI plant, its neuron pairs and the exogenous signals.
#pragma once

#include <Eigen/Dense>

#include <cstddef>
#include <memory>
#include <vector>

namespace neurospike {

class DecompositionCache;  // decompositions.hpp
std::shared_ptr<DecompositionCache> make_decomposition_cache();

// A pair of leaky integrate-and-fire neurons watching output `output` of the plant and
// kicking input `input`. Index 0 is neuron 1 (integrates max(0, y), fires -alpha),
// index 1 is neuron 2 (integrates max(0, -y), fires +alpha), as in the paper's Fig. 1.
struct NeuronPair {
  double alpha[2] = {1.0, 1.0};  // spike amplitudes, > 0
  double mu[2] = {0.0, 0.0};     // leak rates, >= 0
  double delta[2] = {1.0, 1.0};  // firing thresholds, > 0
  int output = 0;                // row of C
  int input = 0;                 // column of B
};

// A piecewise-linear signal with one column per channel. Before the first breakpoint the
// first value is held; after the last one the last value is held, or zero if zero_after.
struct PiecewiseLinear {
  Eigen::VectorXd times;   // strictly increasing breakpoints
  Eigen::MatrixXd values;  // (times.size(), channels)
  bool zero_after = false;

  bool empty() const { return times.size() == 0; }
  Eigen::Index channels() const { return values.cols(); }
  // Index of the piece containing t (right-continuous): -1 before times[0], k for
  // times[k] <= t < times[k+1], size()-1 on and after the last breakpoint.
  Eigen::Index piece(double t) const;
  // Value and slope on piece k, the value taken at time t.
  void value_and_slope(Eigen::Index k, double t, Eigen::Ref<Eigen::VectorXd> value,
                       Eigen::Ref<Eigen::VectorXd> slope) const;
};

// x' = A x + E v(t), y = C x + w(t), plus the neuron pairs. v and w may be empty.
struct System {
  Eigen::MatrixXd A, B, C;
  std::vector<NeuronPair> pairs;
  Eigen::MatrixXd E;  // (n, v.channels()); ignored when v is empty
  PiecewiseLinear disturbance;  // v
  PiecewiseLinear noise;        // w, one channel per output
  // The modal basis and the block decomposition of A, computed by the first flow that needs
  // them and shared by every copy of this System (the runs of a batch, the sampling of a
  // result): each costs O(n^3).
  std::shared_ptr<DecompositionCache> decompositions = make_decomposition_cache();

  Eigen::Index nstates() const { return A.rows(); }
  Eigen::Index npairs() const { return static_cast<Eigen::Index>(pairs.size()); }
  bool has_signals() const { return !disturbance.empty() || !noise.empty(); }

  // Throws std::invalid_argument naming the first problem found (shape, non-finite value,
  // parameter out of range). Release-mode Eigen checks nothing, so everything is checked here.
  void validate() const;
};

}  // namespace neurospike
