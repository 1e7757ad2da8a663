// The flow interface: what every method shares, the METHODS table and the Auto policy.
#include "neurospike/flow.hpp"

#include "flow_block.hpp"
#include "flow_modal.hpp"
#include "flow_rules.hpp"
#include "flow_taylor.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>

namespace neurospike {

using namespace flow_rules;

const char* to_string(FlowMethod m) {
  switch (m) {
    case FlowMethod::Auto: return "auto";
    case FlowMethod::Taylor: return "taylor";
    case FlowMethod::Modal: return "modal";
    case FlowMethod::Block: return "block";
  }
  return "unknown";
}

const char* to_string(RefusalReason r) {
  switch (r) {
    case RefusalReason::None: return "none";
    case RefusalReason::Defective: return "defective";
    case RefusalReason::IllConditioned: return "ill-conditioned";
    case RefusalReason::DecompositionFailed: return "decomposition failed";
    case RefusalReason::NoFastModes: return "no fast modes";
    case RefusalReason::TooSmall: return "too small";
    case RefusalReason::FastCluster: return "fast cluster";
  }
  return "unknown";
}

Eigen::Index augmented_dim(const System& system) {
  return system.nstates() + 2 * system.npairs() + (system.has_signals() ? 1 : 0);
}

std::vector<int> watched_outputs(const System& system) {
  std::vector<int> w;
  for (const NeuronPair& p : system.pairs)
    if (std::find(w.begin(), w.end(), p.output) == w.end()) w.push_back(p.output);
  return w;
}

Flow::Flow(const System& system, FlowMethod method)
    : sys_(&system),
      method_(method),
      n_(system.nstates()),
      K_pairs_(system.npairs()),
      dim_(augmented_dim(system)),
      signals_(system.has_signals()) {
  for (const NeuronPair& p : system.pairs) {
    auto it = std::find(watched_.begin(), watched_.end(), p.output);
    if (it == watched_.end()) {
      pair_watch_.push_back(static_cast<int>(watched_.size()));
      watched_.push_back(p.output);
    } else {
      pair_watch_.push_back(static_cast<int>(it - watched_.begin()));
    }
  }
  nw_ = static_cast<Eigen::Index>(watched_.size());
  C_rows_.resize(static_cast<std::size_t>(system.C.rows() * n_));
  for (Eigen::Index o = 0; o < system.C.rows(); ++o)
    for (Eigen::Index j = 0; j < n_; ++j) C_rows_[static_cast<std::size_t>(o * n_ + j)] = system.C(o, j);
  w0_ = Eigen::VectorXd::Zero(system.C.rows());
  w1_ = Eigen::VectorXd::Zero(system.C.rows());
  for (Eigen::Index k = 0; k < K_pairs_; ++k)
    for (int l = 0; l < 2; ++l) {
      mu_.push_back(system.pairs[static_cast<std::size_t>(k)].mu[l]);
      src_.push_back(pair_watch_[static_cast<std::size_t>(k)]);
    }
  K_.setZero(dim_, kMaxOrder + 1);
  Y_.setZero(kMaxOrder + 1, nw_);
  sc_.assign(static_cast<std::size_t>(dim_), 1.0);
  sign_.assign(static_cast<std::size_t>(nw_), 0);
  zero_order_.assign(static_cast<std::size_t>(nw_), -1);
  yrad_.assign(static_cast<std::size_t>(nw_), 0.0);
  xi_tail_.assign(static_cast<std::size_t>(2 * K_pairs_), 0.0);
}

void Flow::reserve_terms(std::size_t per_function) {
  const std::size_t P = static_cast<std::size_t>(2 * K_pairs_), nw = static_cast<std::size_t>(nw_);
  term_stride_ = per_function;
  out_terms_.assign(nw * per_function, ExpTerm{});
  pot_terms_.assign(P * per_function, ExpTerm{});
  out_count_.assign(nw, 0);
  pot_count_.assign(P, 0);
  out_bound_.assign(nw, 0.0);
  pot_bound_.assign(P, 0.0);
}

void Flow::set_piece(double t) {
  if (signals_ && !sys_->noise.empty()) sys_->noise.value_and_slope(sys_->noise.piece(t), t, w0_, w1_);
  set_piece_impl(t);
}

bool Flow::outputs_adequate_slow(Eigen::Index w) const {
  const double* y = Y_.data() + w * (kMaxOrder + 1);
  double scale = 0.0;
  for (int m = 0; m <= order_; ++m) scale = std::max(scale, std::abs(y[m]));
  return yrad_[static_cast<std::size_t>(w)] <= kAdequate * scale;
}

void Flow::jump(double* z, int input, double kick) {
  for (Eigen::Index r = 0; r < n_; ++r) z[r] += kick * sys_->B(r, input);
}

void Flow::propagate(double* z, const std::int8_t* sign, double dt) {
  while (dt > 0.0) {
    double h = std::min(dt, max_step_);
    expand_outputs(z, h, false);
    if (shorter_ < h) {
      h = shorter_;
      expand_outputs(z, h, false);
    }
    expand_potentials(sign);
    evaluate(1.0, z);
    dt = (h == dt) ? 0.0 : dt - h;
  }
}

void Flow::outputs(const double* z, double* y) const {
#ifdef NEUROSPIKE_GENERAL_PATH
  outputs_n<0>(z, y);
#else
  switch (n_) {  // the metrics call this after every step: unrolled rows for small plants
    case 1: outputs_n<1>(z, y); break;
    case 2: outputs_n<2>(z, y); break;
    case 3: outputs_n<3>(z, y); break;
    case 4: outputs_n<4>(z, y); break;
    default: outputs_n<0>(z, y); break;
  }
#endif
}

template <int N>
void Flow::outputs_n(const double* z, double* y) const {
  const Eigen::Index p = sys_->C.rows();
  const double* C = C_rows_.data();
  for (Eigen::Index o = 0; o < p; ++o) {
    double s = dot<N>(C + o * n_, z, n_);
    if (signals_) s += w0_[o] + w1_[o] * z[dim_ - 1];
    y[o] = s;
  }
}

// ------------------------------------------------------------------------ the METHODS table

const std::vector<FlowMethodInfo>& flow_methods() {
  static const std::vector<FlowMethodInfo> table = {
      {FlowMethod::Taylor, "taylor", "Taylor model of the augmented system, steps with h ||M||_inf <= 1",
       [](const System& s, Refusal&) -> std::unique_ptr<Flow> { return std::make_unique<TaylorFlow>(s); }},
      {FlowMethod::Modal, "modal",
       "modal coordinates, every mode in closed form; steps set by the slow modes and the leaks "
       "(needs a well-conditioned eigenvector basis)",
       &ModalFlow::make},
      {FlowMethod::Block, "block",
       "block coordinates (Jordan blocks and clusters kept whole), slow blocks as Taylor series of their "
       "own matrices, fast real and complex modes in closed form (needs a well-conditioned block basis)",
       &BlockFlow::make},
  };
  return table;
}

namespace {

// From this dimension the Taylor flow's O(n^2) per order costs more than twice the modal
// flow's O(n) per mode and O(n^2) per step (random stable plants: 1.9x at n = 32, 4.5x at 64).
constexpr Eigen::Index kModalDimension = 32;

const FlowMethodInfo& method_info(FlowMethod m) {
  for (const FlowMethodInfo& info : flow_methods())
    if (info.method == m) return info;
  throw std::invalid_argument("unknown flow method " + std::to_string(static_cast<int>(m)));
}

std::string refusal_message(FlowMethod m, const Refusal& why) {
  std::ostringstream s;
  s << "flow='" << to_string(m) << "' refuses this plant (" << to_string(why.reason) << ")";
  if (!why.detail.empty()) s << ": " << why.detail;
  s << "; flow='auto' or 'taylor' applies";
  return s.str();
}

// The block flow pays by dimension alone where its series costs this many times less than the
// Taylor flow's (sum size_b^2 against n^2): a single cluster of 34 states (the chain of equal
// filters of tools/plants.py) runs 3.3x slower on the block path than on the Taylor path.
constexpr double kSmallBlocks = 8.0;

// The Auto policy: the modal flow where it is exact and pays; the block flow where the modal
// one refuses the plant as inexact (a Jordan block, close eigenvalues: see
// kModalExactCondition) and the block flow pays; else the Taylor flow.
std::unique_ptr<Flow> choose_flow(const System& system, Refusal* declined) {
  Refusal note;
  auto taylor = std::make_unique<TaylorFlow>(system);
  const Eigen::Index n = system.nstates();
  double mu_max = 0.0;
  for (const NeuronPair& p : system.pairs) mu_max = std::max({mu_max, p.mu[0], p.mu[1]});
  // The closed-form methods pay from kModalDimension states, or with fast modes that make the
  // steps at least 4x longer.
  auto pays = [&](const Flow& f, bool fast) {
    return n >= kModalDimension || (fast && f.max_step() >= 4.0 * taylor->max_step());
  };
  // Small plants gain only from fast modes that lengthen the step 4x: that needs the leaks
  // below a quarter of the Taylor rate and |lambda| >= kFastGap mu_max somewhere (|lambda| <= ||A||).
  // Cheap necessary conditions, so that the small plants of a sweep skip the decomposition.
  if (n < kModalDimension && !(mu_max <= 0.25 / taylor->max_step() &&
                               system.A.cwiseAbs().rowwise().sum().maxCoeff() >= kFastGap * mu_max)) {
    note = {RefusalReason::NoFastModes, "no mode can be fast against the leaks (||A||_inf < 8 mu_max, or the leaks set the step)"};
  } else {
    Refusal why;
    std::unique_ptr<Flow> modal = ModalFlow::make(system, why);
    if (!modal && why.inexact()) {
      Refusal block_why;
      std::unique_ptr<Flow> block = BlockFlow::make(system, block_why);
      if (block) {
        const BlockFlow& b = static_cast<const BlockFlow&>(*block);
        // By dimension only where the blocks are small: one cluster of all n states (a chain
        // of equal filters) costs what the Taylor series costs, plus the change of basis.
        const double nn = static_cast<double>(n) * static_cast<double>(n);
        const bool cheap = n >= kModalDimension && kSmallBlocks * b.series_cost() <= nn;
        const bool fast = b.has_fast_modes() && block->max_step() >= 4.0 * taylor->max_step();
        if (cheap || fast) {
          if (declined) *declined = why;
          return block;
        }
        block_why = b.fast_cluster() ? Refusal{RefusalReason::FastCluster, "a fast cluster of eigenvalues sets its step"}
                    : b.has_fast_modes() ? Refusal{RefusalReason::TooSmall, "its fast modes lengthen the step less than 4x"}
                                         : Refusal{RefusalReason::NoFastModes, "no block is fast against the loop's other rates"};
      }
      why.detail += std::string("; the block flow: ") + to_string(block_why.reason) +
                    (block_why.detail.empty() ? "" : " (" + block_why.detail + ")");
    }
    if (!modal) {
      note = why;
    } else {
      // The modal model of the flow is exact to about cond(V) ulps, the Taylor model to a few:
      // below kModalDimension states and without fast modes that lengthen the step 4x, the
      // modal flow gains 2x at most, and the Taylor flow is kept.
      const bool fast = static_cast<const ModalFlow&>(*modal).has_fast_modes();
      if (pays(*modal, fast)) {
        if (declined) *declined = Refusal{};
        return modal;
      }
      note = fast ? Refusal{RefusalReason::TooSmall, "the fast modes lengthen the step less than 4x"}
                  : Refusal{RefusalReason::NoFastModes, "no mode is fast against the loop's other rates"};
    }
  }
  if (declined) *declined = note;
  return taylor;
}

}  // namespace

std::unique_ptr<Flow> make_flow(const System& system, FlowMethod method, Refusal* declined) {
  if (method == FlowMethod::Auto) return choose_flow(system, declined);
  Refusal why;
  std::unique_ptr<Flow> flow = method_info(method).make(system, why);
  if (!flow) throw std::invalid_argument(refusal_message(method, why));
  if (declined) *declined = Refusal{};
  return flow;
}

}  // namespace neurospike
