#include "neurospike/sample.hpp"

#include "neurospike/flow.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

namespace neurospike {

Samples sample_arc(const System& system, const SegmentView& segments, double t_end,
                   const Eigen::Ref<const Eigen::VectorXd>& times) {
  system.validate();
  // The run's own method: Auto would decide again, and could decide otherwise (the sampled
  // values would then not be those of the run's flow, only close to them).
  if (segments.method == FlowMethod::Auto)
    throw std::invalid_argument("sample_arc needs the flow method the run took, not 'auto'");
  const std::unique_ptr<Flow> flow_owner = make_flow(system, segments.method);
  Flow& flow = *flow_owner;
  const Eigen::Index n = system.nstates();
  const Eigen::Index K = system.npairs();
  const Eigen::Index p = system.C.rows();
  const Eigen::Index dim = flow.dim();
  const std::size_t nw = flow.watched().size();
  const std::size_t S = segments.size;
  if (S == 0) throw std::invalid_argument("the arc has no recorded segments (record=False?)");
  const double t0 = segments.time[0];
  if (!std::isfinite(t_end) || !std::isfinite(t0) || t_end < t0)
    throw std::invalid_argument("t_end must be finite and >= the first segment time, got " +
                                std::to_string(t_end));
  const Eigen::Index T = times.size();
  for (Eigen::Index q = 0; q < T; ++q)
    if (!(times[q] >= t0 && times[q] <= t_end))
      throw std::invalid_argument("sample time " + std::to_string(times[q]) +
                                  " is outside the simulated interval [" + std::to_string(t0) +
                                  ", " + std::to_string(t_end) + "]");

  Samples out;
  out.states.resize(T, n);
  out.potentials.resize(T, 2 * K);
  out.outputs.resize(T, p);
  out.true_outputs.resize(T, p);

  std::vector<Eigen::Index> order(static_cast<std::size_t>(T));
  std::iota(order.begin(), order.end(), Eigen::Index{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](Eigen::Index a, Eigen::Index b) { return times[a] < times[b]; });

  // Each sample is one partial step from a checkpoint: the segment start or a point a whole
  // number of full steps after it. Checkpoints depend only on the segment, so a sample's value
  // does not depend on which other times are sampled, and rounding does not build up over
  // dense grids (propagating from the previous sample would add one rounding per sample).
  Eigen::VectorXd z(dim), anchor(dim);
  std::vector<double> y(static_cast<std::size_t>(p));
  std::size_t current = S;  // segment the checkpoint belongs to
  double t_seg = 0.0;       // start of that segment
  double t_anchor = 0.0;    // time of the checkpoint
  double k_anchor = 0.0;    // full steps from the segment start to the checkpoint
  for (Eigen::Index q : order) {
    const double t = times[q];
    // Last segment starting at or before t: at a jump instant, the post-jump one.
    const std::size_t s = static_cast<std::size_t>(
        std::upper_bound(segments.time, segments.time + S, t) - segments.time - 1);
    if (s != current) {
      current = s;
      t_seg = t_anchor = segments.time[s];
      k_anchor = 0.0;
      std::copy(segments.z + s * static_cast<std::size_t>(dim),
                segments.z + (s + 1) * static_cast<std::size_t>(dim), anchor.data());
      flow.set_piece(t_seg);
      if (system.has_signals()) anchor[dim - 1] = 0.0;  // c counts from the piece origin just set
    }
    const double H = flow.max_step();
    while (std::isfinite(H)) {
      const double t_next = t_seg + (k_anchor + 1.0) * H;
      if (!(t_next <= t)) break;
      flow.propagate(anchor.data(), segments.sign + s * nw, t_next - t_anchor);
      t_anchor = t_next;
      k_anchor += 1.0;
    }
    z = anchor;
    flow.propagate(z.data(), segments.sign + s * nw, t - t_anchor);
    out.states.row(q) = z.head(n).transpose();
    // Between events every potential is below its threshold: the run found each crossing and
    // jumped there. This propagation is not the run's (its steps start from the checkpoints,
    // not where the event search stopped), so near a spike it can read a potential a few
    // rounding errors of the state above delta; the true value is at most delta.
    for (Eigen::Index k = 0; k < K; ++k)
      for (int l = 0; l < 2; ++l)
        out.potentials(q, 2 * k + l) = std::min(z[n + 2 * k + l], system.pairs[static_cast<std::size_t>(k)].delta[l]);
    flow.outputs(z.data(), y.data());
    for (Eigen::Index o = 0; o < p; ++o) out.outputs(q, o) = y[static_cast<std::size_t>(o)];
    out.true_outputs.row(q) = (system.C * z.head(n)).transpose();
  }
  return out;
}

}  // namespace neurospike
