// The block flow's set-up (see flow_block.hpp): which blocks are fast, the fast pairs' real
// bases and the fast clusters' scalings, and everything the steps of flow_block.cpp read.
#include "flow_block.hpp"

#include "neurospike/decompositions.hpp"
#include "neurospike/modal.hpp"

#include "flow_rules.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

namespace neurospike {

using namespace flow_rules;

namespace {

double inf_norm_rows(const Eigen::MatrixXd& M) {
  return M.size() ? M.cwiseAbs().rowwise().sum().maxCoeff() : 0.0;
}

// A fast cluster is folded once decayed only when it is this many times faster than every other
// rate of the loop: the chain of four equal filters at -5 beside modes at -1 and -2
// (tools/plants.py, 5x faster) would take 56 steps instead of 137 on the Taylor path in the
// same time; a double pole at -1e4 behind a double integrator is 600x faster.
constexpr double kFoldGain = 100.0;

// How fast a block is for the step: the rate of a real or complex mode (its closed form is
// exact at any step), the norm of a cluster's matrix (its series needs h ||A_b||_inf <= 1).
double speed(const Block& b) { return b.kind == BlockKind::Cluster ? inf_norm_rows(b.matrix) : b.rate; }

// How many blocks, taken by decreasing speed, decay at least kFastGap times faster than any
// rate left (the other blocks and the leaks), as modal.hpp's fast_modes; `clusters` lets a
// cluster be one of them.
std::size_t fast_prefix(const std::vector<Block>& blocks, const std::vector<std::size_t>& order, double mu_max,
                        bool clusters) {
  std::size_t nfast = 0;
  double worst = -std::numeric_limits<double>::infinity();
  for (std::size_t k = 1; k <= order.size(); ++k) {
    const Block& b = blocks[order[k - 1]];
    if (!clusters && b.kind == BlockKind::Cluster) break;
    worst = std::max(worst, b.max_real);
    const double rest = std::max(mu_max, k < order.size() ? speed(blocks[order[k]]) : 0.0);
    if (worst <= -kFastGap * rest && worst < 0.0) nfast = k;
  }
  return nfast;
}

// A real pair's basis W = [Re v, Im v] (v its eigenvector for alpha + i beta, beta > 0), with
// ||W||_1 = 1: W^-1 M W = [[alpha, beta], [-beta, alpha]].
void pair_basis(const Eigen::MatrixXd& M, Eigen::Matrix2d& W, double& alpha, double& beta) {
  alpha = 0.5 * (M(0, 0) + M(1, 1));
  const double half = 0.5 * (M(0, 0) - M(1, 1));
  beta = std::sqrt(std::max(-(half * half + M(0, 1) * M(1, 0)), 0.0));
  W << M(0, 1), 0.0, alpha - M(0, 0), beta;
  W /= W.cwiseAbs().colwise().sum().maxCoeff();
}

// A fast cluster A_b = c I + N decays as e^{(c + ||N||) t} at least: the diagonal scaling s by
// powers of two (exact) that shrinks the couplings above its diagonal until ||N||_inf <= |c| / 2,
// its cost in condition `cond` (at most 1e3) and the rate `decay` = |c| - ||N||_inf it gives;
// false where none does.
bool cluster_scaling(const Block& b, Eigen::VectorXd& s, double& decay, double& cond) {
  const double c = b.matrix.trace() / static_cast<double>(b.size);
  for (int e = 0; e <= 20 && c < 0.0; ++e) {
    cond = std::pow(std::ldexp(1.0, e), static_cast<double>(b.size - 1));
    if (cond > 1e3) break;
    s.resize(b.size);
    for (Eigen::Index i = 0; i < b.size; ++i) s[i] = std::ldexp(1.0, -e * static_cast<int>(i));
    Eigen::MatrixXd N = s.cwiseInverse().asDiagonal() * b.matrix * s.asDiagonal();
    N.diagonal().array() -= c;
    const double nn = inf_norm_rows(N);
    if (nn <= 0.5 * -c) {
      decay = -c - nn;
      return true;
    }
  }
  return false;
}

// A slow cluster's series takes steps of 1 / ||A_b||_inf, which its couplings above the
// diagonal can set far below its eigenvalues: a Jordan block at 0 that the decomposition left
// as [[0, 64], [0, 0]] would take 64 steps per unit of time where [[0, 1], [0, 0]] takes one.
// The diagonal scaling s_i = 2^(-e i) (exact) with the smallest norm whose cost in condition
// 2^(e (size - 1)) stays within 64; e = 0 (none) unless it halves the norm.
int slow_scaling(const Block& b) {
  double best = inf_norm_rows(b.matrix);
  int best_e = 0;
  for (int e = 1; e * (b.size - 1) <= 6; ++e) {
    Eigen::VectorXd sc(b.size);
    for (Eigen::Index i = 0; i < b.size; ++i) sc[i] = std::ldexp(1.0, -e * static_cast<int>(i));
    const double nn = inf_norm_rows(sc.cwiseInverse().asDiagonal() * b.matrix * sc.asDiagonal());
    if (nn <= 0.5 * best) {
      best = nn;
      best_e = e;
    }
  }
  return best_e;
}

}  // namespace

// A fast cluster's closed form (flow_block.hpp): A_b = mu I + N; for 2x2, N^2 = eps2 I; for a
// larger one the weights w_i = 2^(-e i) (exact) that make ||W^-1 N W||_inf smallest with a
// spread 2^(e (size - 1)) of at most 2^20: only the bound of the series' rest uses them, which
// the spread makes that much more pessimistic (a few more terms of the series cover it). True
// when that norm is at most a quarter of ||A_b||_inf (the closed form's step 4x the series').
bool BlockFlow::closed_form(const Eigen::MatrixXd& M, double norm, Closed& cl) {
  const Eigen::Index k = M.rows();
  cl.size = k;
  cl.mu = M.trace() / static_cast<double>(k);
  if (!(cl.mu < 0.0)) return false;
  if (k == 2) {
    cl.mu = 0.5 * (M(0, 0) + M(1, 1));
    cl.n00 = 0.5 * (M(0, 0) - M(1, 1));
    cl.n01 = M(0, 1);
    cl.n10 = M(1, 0);
    cl.eps2 = cl.n00 * cl.n00 + cl.n01 * cl.n10;
    return true;
  }
  cl.N = M;
  cl.N.diagonal().array() -= cl.mu;
  cl.absN = cl.N.cwiseAbs();
  cl.nw = std::numeric_limits<double>::infinity();
  for (int e = 0; e * (k - 1) <= 20; ++e) {
    Eigen::VectorXd w(k);
    for (Eigen::Index i = 0; i < k; ++i) w[i] = std::ldexp(1.0, -e * static_cast<int>(i));
    const double nn = inf_norm_rows(w.cwiseInverse().asDiagonal() * cl.absN * w.asDiagonal());
    if (nn < cl.nw) {
      cl.nw = nn;
      cl.w = w;
    }
  }
  cl.G.setZero(k, kPolyTerms);
  cl.U.setZero(k, kPolyTerms);
  return cl.nw <= 0.25 * norm;
}

std::unique_ptr<Flow> BlockFlow::make(const System& system, Refusal& why) {
  const std::shared_ptr<const BlockDecomposition> d = system.decompositions->blocks(system.A);
  if (d->info != BlockInfo::Success) {
    why = {d->info == BlockInfo::IllConditioned ? RefusalReason::IllConditioned : RefusalReason::DecompositionFailed,
           std::string("block decomposition: ") + to_string(d->info) + (d->message.empty() ? "" : ", " + d->message)};
    return nullptr;
  }
  auto flow = std::make_unique<BlockFlow>(system, *d);
  const double limit = BlockOptions{}.max_condition;
  if (!(flow->condition() <= limit)) {
    std::ostringstream s;
    s << "the fast complex pairs' real bases raise the blocks' condition to " << flow->condition() << " > " << limit;
    why = {RefusalReason::IllConditioned, s.str()};
    return nullptr;
  }
  return flow;
}

BlockFlow::BlockFlow(const System& system, const BlockDecomposition& d) : SplitFlow(system, FlowMethod::Block) {
  double mu_max = 0.0;
  for (double m : mu_) mu_max = std::max(mu_max, m);
  const std::vector<Block>& blocks = d.blocks;
  std::vector<std::size_t> order(blocks.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return speed(blocks[a]) > speed(blocks[b]); });
  const std::size_t nfast = fast_prefix(blocks, order, mu_max, false);
  const std::size_t nall = fast_prefix(blocks, order, mu_max, true);
  X_ = d.X;
  Xinv_ = d.Xinv;
  double worst_w = 1.0;  // the largest cond_1 of a fast pair's real basis or a cluster's scaling
  // Fast clusters are in closed form where their spread is small against the step (see
  // closed_form), and folded once decayed on the steps where it is not (see cluster_scaling).
  // With a disturbance (no particular solution of a cluster here), or where neither applies,
  // they stay in the series and set the step.
  std::vector<double> decay(blocks.size(), 0.0);
  std::vector<Eigen::VectorXd> scaling(blocks.size());
  bool clusters_ok = nall > nfast && !(signals_ && !sys_->disturbance.empty());
  std::vector<Closed> closed(blocks.size());
  std::vector<char> in_closed_form(blocks.size(), 0);
  for (std::size_t k = nfast; clusters_ok && k < nall; ++k) {
    const Block& b = blocks[order[k]];
    if (b.kind != BlockKind::Cluster) continue;
    const bool closed_ok = closed_form(b.matrix, speed(b), closed[order[k]]);
    in_closed_form[order[k]] = closed_ok;
    // Folding costs the short steps of some 50 time constants after each kick: it pays only
    // against a cluster kFoldGain times faster than every other rate of the loop. A cluster in
    // closed form is folded only on the steps too long for its closed form, where it can be.
    const double rest = std::max(mu_max, k + 1 < order.size() ? speed(blocks[order[k + 1]]) : 0.0);
    double cond = 1.0;
    const bool fold_ok = speed(b) >= kFoldGain * rest && cluster_scaling(b, scaling[order[k]], decay[order[k]], cond);
    if (!fold_ok) decay[order[k]] = 0.0;
    if (fold_ok) worst_w = std::max(worst_w, cond);
    if (!closed_ok && !fold_ok) {
      clusters_ok = false;
      break;
    }
  }
  const std::size_t taken = clusters_ok ? nall : nfast;
  fast_cluster_ = nall > taken;
  std::vector<char> fast(blocks.size(), 0);
  for (std::size_t k = 0; k < taken; ++k) fast[order[k]] = 1;
  double slow = mu_max;
  max_norm_ = 0.0;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const Block& b = blocks[i];
    Part part;
    part.offset = b.offset;
    part.size = b.size;
    part.mat = mats_.size();
    Eigen::MatrixXd M = b.matrix;
    if (fast[i] && b.kind == BlockKind::Cluster) {
      part.cluster = true;
      if (decay[i] > 0.0) {
        const Eigen::VectorXd& s = scaling[i];
        M = s.cwiseInverse().asDiagonal() * M * s.asDiagonal();
        X_.middleCols(b.offset, b.size) = X_.middleCols(b.offset, b.size) * s.asDiagonal();
        Xinv_.middleRows(b.offset, b.size) = s.cwiseInverse().asDiagonal() * Xinv_.middleRows(b.offset, b.size);
        part.decay = decay[i];
        folds_ = true;
      }
      // The closed form of the matrix as the flow runs it (scaled for folding or not).
      Closed cl;
      if (in_closed_form[i] && closed_form(M, inf_norm_rows(M), cl)) {
        part.slot = static_cast<int>(closed_.size());
        closed_.push_back(cl);
      }
    } else if (!fast[i] && b.kind == BlockKind::Cluster) {
      if (const int e = slow_scaling(b); e > 0) {
        Eigen::VectorXd sc(b.size);
        for (Eigen::Index r = 0; r < b.size; ++r) sc[r] = std::ldexp(1.0, -e * static_cast<int>(r));
        M = sc.cwiseInverse().asDiagonal() * M * sc.asDiagonal();
        X_.middleCols(b.offset, b.size) = X_.middleCols(b.offset, b.size) * sc.asDiagonal();
        Xinv_.middleRows(b.offset, b.size) = sc.cwiseInverse().asDiagonal() * Xinv_.middleRows(b.offset, b.size);
        worst_w = std::max(worst_w, std::ldexp(1.0, e * static_cast<int>(b.size - 1)));
      }
    } else if (fast[i]) {
      FastMode md;
      md.col = b.offset;
      md.pair = b.size == 2;
      if (md.pair) {
        // In its real basis the pair's block is [[alpha, beta], [-beta, alpha]]: phi = f_a + i f_b,
        // phi' = (alpha - i beta) phi.
        double alpha = 0.0, beta = 0.0;
        Eigen::Matrix2d W;
        pair_basis(M, W, alpha, beta);
        const Eigen::Matrix2d Winv = W.inverse();
        worst_w = std::max(worst_w, Winv.cwiseAbs().colwise().sum().maxCoeff());
        X_.middleCols(b.offset, 2) = X_.middleCols(b.offset, 2) * W;
        Xinv_.middleRows(b.offset, 2) = Winv * Xinv_.middleRows(b.offset, 2);
        M << alpha, beta, -beta, alpha;
        md.lambda = {alpha, -beta};
      } else {
        md.lambda = {M(0, 0), 0.0};
      }
      part.mode = static_cast<int>(modes_.size());
      md.norm = inf_norm_rows(M);
      modes_.push_back(md);
    }
    part.norm = inf_norm_rows(M);
    max_norm_ = std::max(max_norm_, part.norm);
    if (!fast[i]) slow = std::max(slow, part.norm);
    for (Eigen::Index r = 0; r < b.size; ++r)
      for (Eigen::Index c = 0; c < b.size; ++c) mats_.push_back(M(r, c));
    parts_.push_back(part);
    series_cost_ += static_cast<double>(b.size) * static_cast<double>(b.size);
  }
  condition_ = d.condition * worst_w;
  max_step_ = slow > 0.0 ? 1.0 / slow : std::numeric_limits<double>::infinity();

  const std::size_t nm = modes_.size();
  init_split(nm, closed_.size());
  cmag_.setZero(nw_, static_cast<Eigen::Index>(closed_.size()));
  for (const FastMode& md : modes_) lam_.push_back(md.lambda);
  Eigen::MatrixXd Cw(nw_, n_);
  for (Eigen::Index w = 0; w < nw_; ++w) Cw.row(w) = sys_->C.row(watched_[static_cast<std::size_t>(w)]);
  Cf_ = Cw * X_;
  Cf_abs_ = Cf_.cwiseAbs();
  // y_w = Cf_w f: a pair's columns (a, b) carry phi = f_a + i f_b, r_a f_a + r_b f_b = Re((r_a - i r_b) phi).
  Cm_.resize(nw_, static_cast<Eigen::Index>(nm));
  for (Eigen::Index w = 0; w < nw_; ++w)
    for (std::size_t j = 0; j < nm; ++j) {
      const FastMode& md = modes_[j];
      Cm_(w, static_cast<Eigen::Index>(j)) = {Cf_(w, md.col), md.pair ? -Cf_(w, md.col + 1) : 0.0};
    }
  const Eigen::Index P = 2 * K_pairs_;
  Gq_.resize(P, static_cast<Eigen::Index>(nm));
  for (Eigen::Index q = 0; q < P; ++q)
    for (std::size_t j = 0; j < nm; ++j)
      Gq_(q, static_cast<Eigen::Index>(j)) = Cm_(src_[static_cast<std::size_t>(q)], static_cast<Eigen::Index>(j)) /
                                             (modes_[j].lambda + mu_[static_cast<std::size_t>(q)]);
  XinvB_ = Xinv_ * sys_->B;
  if (forced_) XinvE_ = Xinv_ * sys_->E;
  e0_ = Eigen::VectorXd::Zero(n_);
  e1_ = Eigen::VectorXd::Zero(n_);
  v0_ = Eigen::VectorXd::Zero(system.disturbance.channels());
  v1_ = Eigen::VectorXd::Zero(system.disturbance.channels());
  G_.setZero(n_, kMaxOrder + 1);
  U_.setZero(n_, kMaxOrder + 1);
  f0_.setZero(n_);
  f_end_.setZero(n_);
  f_eval_.setZero(n_);
  phi_eval_.assign(nm, 0.0);
  exp_part_.assign(parts_.size(), 0);
  P0_.assign(nm, 0.0);
  P1_.assign(nm, 0.0);
  cluster_out_.assign(static_cast<std::size_t>(nw_), 0.0);
  set_piece(0.0);
}

}  // namespace neurospike
