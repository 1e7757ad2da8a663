// The block flow (see flow_block.hpp): the decoupled blocks of block_decomposition, slow ones
// as Taylor series of their own matrices, fast real and complex modes as exponentials.
#include "flow_block.hpp"

#include "neurospike/modal.hpp"

#include "flow_rules.hpp"

#include <unsupported/Eigen/MatrixFunctions>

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

}  // namespace

std::unique_ptr<Flow> BlockFlow::make(const System& system, Refusal& why) {
  BlockDecomposition d = block_decomposition(system.A);
  if (d.info != BlockInfo::Success) {
    why = {d.info == BlockInfo::IllConditioned ? RefusalReason::IllConditioned : RefusalReason::DecompositionFailed,
           std::string("block decomposition: ") + to_string(d.info) + (d.message.empty() ? "" : ", " + d.message)};
    return nullptr;
  }
  auto flow = std::make_unique<BlockFlow>(system, std::move(d));
  const double limit = BlockOptions{}.max_condition;
  if (!(flow->condition() <= limit)) {
    std::ostringstream s;
    s << "the fast complex pairs' real bases raise the blocks' condition to " << flow->condition() << " > " << limit;
    why = {RefusalReason::IllConditioned, s.str()};
    return nullptr;
  }
  return flow;
}

BlockFlow::BlockFlow(const System& system, BlockDecomposition d) : Flow(system, FlowMethod::Block) {
  double mu_max = 0.0;
  for (double m : mu_) mu_max = std::max(mu_max, m);
  const std::vector<Block>& blocks = d.blocks;
  std::vector<std::size_t> order(blocks.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return speed(blocks[a]) > speed(blocks[b]); });
  const std::size_t nfast = fast_prefix(blocks, order, mu_max, false);
  const std::size_t nall = fast_prefix(blocks, order, mu_max, true);
  X_ = std::move(d.X);
  Xinv_ = std::move(d.Xinv);
  double worst_w = 1.0;  // the largest cond_1 of a fast pair's real basis or a cluster's scaling
  // A fast cluster A_b = c I + N decays as e^{(c + ||N||) t} at least: a diagonal scaling by
  // powers of two (exact) shrinks the couplings above its diagonal until ||N||_inf <= |c| / 2,
  // at a cost of at most 1e3 in condition. With a disturbance (no particular solution of a
  // cluster here) or where that fails, fast clusters stay in the series and set the step.
  std::vector<double> decay(blocks.size(), 0.0);
  std::vector<Eigen::VectorXd> scaling(blocks.size());
  bool clusters_ok = nall > nfast && !(signals_ && !sys_->disturbance.empty());
  for (std::size_t k = nfast; clusters_ok && k < nall; ++k) {
    const Block& b = blocks[order[k]];
    if (b.kind != BlockKind::Cluster) continue;
    // Folding costs the short steps of some 50 time constants after each kick: it pays only
    // against a cluster kFoldGain times faster than every other rate of the loop.
    const double rest = std::max(mu_max, k + 1 < order.size() ? speed(blocks[order[k + 1]]) : 0.0);
    if (!(speed(b) >= kFoldGain * rest)) {
      clusters_ok = false;
      break;
    }
    const double c = b.matrix.trace() / static_cast<double>(b.size);
    bool done = false;
    for (int e = 0; e <= 20 && !done; ++e) {
      const double eps = std::ldexp(1.0, -e);
      if (std::pow(eps, -static_cast<double>(b.size - 1)) > 1e3) break;
      Eigen::VectorXd s(b.size);
      for (Eigen::Index i = 0; i < b.size; ++i) s[i] = std::ldexp(1.0, -e * static_cast<int>(i));
      Eigen::MatrixXd N = s.cwiseInverse().asDiagonal() * b.matrix * s.asDiagonal();
      N.diagonal().array() -= c;
      const double nn = inf_norm_rows(N);
      if (c < 0.0 && nn <= 0.5 * -c) {
        decay[order[k]] = -c - nn;
        scaling[order[k]] = s;
        worst_w = std::max(worst_w, std::pow(eps, -static_cast<double>(b.size - 1)));
        done = true;
      }
    }
    clusters_ok = done;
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
      const Eigen::VectorXd& s = scaling[i];
      M = s.cwiseInverse().asDiagonal() * M * s.asDiagonal();
      X_.middleCols(b.offset, b.size) = X_.middleCols(b.offset, b.size) * s.asDiagonal();
      Xinv_.middleRows(b.offset, b.size) = s.cwiseInverse().asDiagonal() * Xinv_.middleRows(b.offset, b.size);
      part.cluster = true;
      part.decay = decay[i];
      folds_ = true;
    } else if (fast[i]) {
      FastMode md;
      md.col = b.offset;
      md.pair = b.size == 2;
      if (md.pair) {
        // A real pair's basis [Re v, Im v] (v its eigenvector for alpha + i beta) brings the
        // block to [[alpha, beta], [-beta, alpha]], so that phi = f_a + i f_b, phi' = (alpha - i beta) phi.
        const double alpha = 0.5 * (M(0, 0) + M(1, 1)), half = 0.5 * (M(0, 0) - M(1, 1));
        const double beta = std::sqrt(std::max(-(half * half + M(0, 1) * M(1, 0)), 0.0));
        Eigen::Matrix2d W;
        W << M(0, 1), 0.0, alpha - M(0, 0), beta;
        W /= W.cwiseAbs().colwise().sum().maxCoeff();  // ||W||_1 = 1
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
  for (Eigen::Index k = 0; k < K_pairs_; ++k)
    for (int l = 0; l < 2; ++l) delta_.push_back(sys_->pairs[static_cast<std::size_t>(k)].delta[l]);
  drive_.assign(static_cast<std::size_t>(2 * K_pairs_), 0.0);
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
  forced_ = signals_ && !sys_->disturbance.empty();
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
  exp_.assign(nm, 0);
  exp_part_.assign(parts_.size(), 0);
  hom_.assign(nm, 0.0);
  P0_.assign(nm, 0.0);
  P1_.assign(nm, 0.0);
  reserve_terms(nm);
  sig1_.assign(static_cast<std::size_t>(nw_), 0.0);
  sig1mag_.assign(static_cast<std::size_t>(nw_), 0.0);
  out_fold_.assign(static_cast<std::size_t>(nw_), 0.0);
  ytail_.assign(static_cast<std::size_t>(nw_), 0.0);
  pot_fold_.assign(static_cast<std::size_t>(P), 0.0);
  cluster_out_.assign(static_cast<std::size_t>(nw_), 0.0);
  cluster_pot_.assign(static_cast<std::size_t>(P), 0.0);
  Ymag_.setZero(kMaxOrder + 1, nw_);
  set_piece(0.0);
}

void BlockFlow::set_piece_impl(double t) {
  if (forced_) {
    sys_->disturbance.value_and_slope(sys_->disturbance.piece(t), t, v0_, v1_);
    e0_.noalias() = XinvE_ * v0_;
    e1_.noalias() = XinvE_ * v1_;
  }
}

void BlockFlow::expand_outputs(const double* z, double h, bool continued) {
  h_ = h;
  shorter_ = std::numeric_limits<double>::infinity();
  if (continued) {
    f0_ = f_end_;
  } else {
    f0_.noalias() = Xinv_ * Eigen::Map<const Eigen::VectorXd>(z, n_);
  }
  double* k0 = K_.data();
  std::copy(z + n_, z + dim_, k0 + n_);
  c0_ = signals_ ? z[dim_ - 1] : 0.0;
  G_.col(0) = f0_;
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const Part& part = parts_[i];
    exp_part_[i] = part.mode >= 0 && part.norm * h > 1.0;
    if (part.mode >= 0) exp_[static_cast<std::size_t>(part.mode)] = exp_part_[i];
  }
  if (!fold_clusters(h)) return;
  for (std::size_t i = 0; i < parts_.size(); ++i)
    if (exp_part_[i]) G_.col(0).segment(parts_[i].offset, parts_[i].size).setZero();
  U_.col(0) = G_.col(0).cwiseAbs();
  // An exponential mode's free part: phi less its particular solution P0 + P1 (t - t0) on the
  // piece (phi' = lambda phi + beta + b1 (t - t0)).
  for (std::size_t j = 0; j < modes_.size(); ++j) {
    if (!exp_[j]) continue;
    const FastMode& md = modes_[j];
    const std::complex<double> phi{f0_[md.col], md.pair ? f0_[md.col + 1] : 0.0};
    hom_[j] = phi;
    if (forced_) {
      const std::complex<double> b0{e0_[md.col], md.pair ? e0_[md.col + 1] : 0.0};
      const std::complex<double> b1{e1_[md.col], md.pair ? e1_[md.col + 1] : 0.0};
      P1_[j] = -b1 / md.lambda;
      P0_[j] = (P1_[j] - (b0 + b1 * c0_)) / md.lambda;
      hom_[j] = phi - P0_[j];
    }
  }
  double peak = G_.col(0).cwiseAbs().maxCoeff();
  for (Eigen::Index w = 0; w < nw_; ++w) {
    const std::size_t wi = static_cast<std::size_t>(w);
    double y0 = Cf_.row(w).dot(G_.col(0)), slow_mag = Cf_abs_.row(w).dot(U_.col(0));
    double y1 = 0.0, mag1 = 0.0, fast0 = 0.0;
    if (signals_) {
      const int o = watched_[wi];
      y0 += w0_[o] + w1_[o] * c0_;
      slow_mag += std::abs(w0_[o]) + std::abs(w1_[o] * c0_);
      y1 += w1_[o] * h;
      mag1 += std::abs(w1_[o]) * h;
      if (forced_)
        for (std::size_t j = 0; j < modes_.size(); ++j) {
          if (!exp_[j]) continue;
          const std::complex<double> c = Cm_(w, static_cast<Eigen::Index>(j));
          const std::complex<double> p0 = c * P0_[j], p1 = c * P1_[j] * h;
          y0 += p0.real();
          slow_mag += mag(p0);
          y1 += p1.real();
          mag1 += mag(p1);
        }
    }
    sig1_[wi] = y1;
    sig1mag_[wi] = mag1;
    double total = slow_mag;
    for (std::size_t j = 0; j < modes_.size(); ++j)
      if (exp_[j]) total += mag(Cm_(w, static_cast<Eigen::Index>(j)) * hom_[j]);
    int count = 0;
    double bound = 0.0, fold = 0.0;
    ExpTerm* terms = out_terms_.data() + wi * modes_.size();
    for (std::size_t j = 0; j < modes_.size(); ++j) {
      if (!exp_[j]) continue;
      const std::complex<double> u = Cm_(w, static_cast<Eigen::Index>(j)) * hom_[j];
      fast0 += u.real();
      if (mag(u) <= kFold * total) {
        fold += mag(u);
      } else {
        terms[count++] = term(u, modes_[j].lambda, h);
        bound += mag(u);
      }
    }
    Y_(0, w) = y0;
    Ymag_(0, w) = slow_mag;
    out_count_[wi] = count;
    out_bound_[wi] = bound;
    out_fold_[wi] = fold + cluster_out_[wi];
    const double full = y0 + fast0;
    if (std::abs(full) > kSignificance * total) {
      sign_[wi] = full > 0 ? 1 : -1;
      zero_order_[wi] = 0;
    } else {
      sign_[wi] = 0;
      zero_order_[wi] = -1;
      // A zero at the start is divided out of a polynomial, which the exponentials are not:
      // a step short enough to carry every block in the series.
      // (Just below 1 / max_norm_: h max_norm_ must not round above 1 on the shorter step.)
      if (count > 0) shorter_ = std::min(shorter_, std::nextafter(1.0 / max_norm_, 0.0));
    }
  }
  if (shorter_ < h) return;
  const int min_order = signals_ ? 3 : 1;  // the forcing reaches order 2
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    blocks_order(m);
    const double size = G_.col(m).cwiseAbs().maxCoeff();
    peak = std::max(peak, size);
    if (m >= min_order && size <= kNegligible * peak) break;
  }
  order_x_ = std::min(m, kMaxOrder);
  for (Eigen::Index w = 0; w < nw_; ++w) {
    const std::size_t wi = static_cast<std::size_t>(w);
    if (zero_order_[wi] == 0) continue;
    for (int q = 1; q <= order_x_; ++q) {
      const double c = Y_(q, w);
      if (std::abs(c) > kSignificance * Ymag_(q, w)) {
        sign_[wi] = c > 0 ? 1 : -1;
        zero_order_[wi] = q;
        break;
      }
    }
  }
}

bool BlockFlow::fold_clusters(double h) {
  std::fill(cluster_out_.begin(), cluster_out_.end(), 0.0);
  std::fill(cluster_pot_.begin(), cluster_pot_.end(), 0.0);
  bool any = false;
  for (const Part& part : parts_) any = any || (part.cluster && part.norm * h > 1.0);
  if (!any) return true;
  // Every event function's scale at the start: the magnitudes its value is formed from.
  const Eigen::VectorXd fa = f0_.cwiseAbs();
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const Part& part = parts_[i];
    if (!part.cluster || part.norm * h <= 1.0) continue;  // in the series on this step
    // |y_b(t)| <= ||Cf_b||_1 ||f_b||_inf for all t >= 0, and its integral up to that / decay.
    const double fn = fa.segment(part.offset, part.size).maxCoeff();
    bool negligible = true;
    for (Eigen::Index w = 0; w < nw_ && negligible; ++w) {
      const double share = Cf_abs_.row(w).segment(part.offset, part.size).sum() * fn;
      negligible = share <= kFold * Cf_abs_.row(w).dot(fa);
    }
    const double* z_xi = K_.data() + n_;
    for (Eigen::Index q = 0; q < 2 * K_pairs_ && negligible; ++q) {
      const std::size_t qi = static_cast<std::size_t>(q);
      const double share = Cf_abs_.row(src_[qi]).segment(part.offset, part.size).sum() * fn / part.decay;
      negligible = share <= kFold * (delta_[qi] + std::abs(z_xi[q]));
    }
    if (!negligible) {
      // Until it has decayed, the cluster is carried by the series of steps it allows.
      shorter_ = std::min(shorter_, std::nextafter(1.0 / part.norm, 0.0));
      continue;
    }
    exp_part_[i] = 1;
    for (Eigen::Index w = 0; w < nw_; ++w)
      cluster_out_[static_cast<std::size_t>(w)] += Cf_abs_.row(w).segment(part.offset, part.size).sum() * fn;
    for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q)
      cluster_pot_[static_cast<std::size_t>(q)] +=
          Cf_abs_.row(src_[static_cast<std::size_t>(q)]).segment(part.offset, part.size).sum() * fn / part.decay;
  }
  return !(shorter_ < h);
}

void BlockFlow::blocks_order(int m) {
  // f_m = (h/m) (A_b f_{m-1} + the forcing: E v0 + E v1 c0 at order 1, E v1 h at order 2),
  // block by block, with U_m = (h/m) (|A_b| U_{m-1} + |forcing|) bounding what is summed.
  const double hm = h_ * (1.0 / m);
  const double* prev = G_.col(m - 1).data();
  const double* uprev = U_.col(m - 1).data();
  double* cur = G_.col(m).data();
  double* ucur = U_.col(m).data();
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const Part& part = parts_[i];
    const Eigen::Index o = part.offset, s = part.size;
    if (exp_part_[i]) {
      for (Eigen::Index r = 0; r < s; ++r) cur[o + r] = ucur[o + r] = 0.0;
      continue;
    }
    const double* M = mats_.data() + part.mat;
    for (Eigen::Index r = 0; r < s; ++r) {
      double v = 0.0, u = 0.0;
      for (Eigen::Index c = 0; c < s; ++c) {
        v += M[r * s + c] * prev[o + c];
        u += std::abs(M[r * s + c]) * uprev[o + c];
      }
      if (forced_ && m <= 2) {
        const double a = (m == 1) ? e0_[o + r] + e1_[o + r] * c0_ : e1_[o + r] * h_;
        v += a;
        u += (m == 1) ? std::abs(e0_[o + r]) + std::abs(e1_[o + r] * c0_) : std::abs(a);
      }
      cur[o + r] = hm * v;
      ucur[o + r] = hm * u;
    }
  }
  for (Eigen::Index w = 0; w < nw_; ++w) {
    double y = Cf_.row(w).dot(G_.col(m)), s = Cf_abs_.row(w).dot(U_.col(m));
    if (m == 1 && signals_) {
      y += sig1_[static_cast<std::size_t>(w)];
      s += sig1mag_[static_cast<std::size_t>(w)];
    }
    Y_(m, w) = y;
    Ymag_(m, w) = s;
  }
}

void BlockFlow::expand_potentials_impl(const std::int8_t* sign) {
  const std::size_t nm = modes_.size();
  const Eigen::Index P = 2 * K_pairs_;
  double* k0 = K_.data() + n_;
  double peak = 0.0;
  for (Eigen::Index q = 0; q < P; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    const std::int8_t s = sign[src_[qi]];
    const double d = (q % 2 == 0) ? (s > 0 ? 1.0 : 0.0) : (s < 0 ? -1.0 : 0.0);
    drive_[qi] = d;
    int count = 0;
    double bound = 0.0, fold = 0.0, fast0 = 0.0;
    if (d != 0.0) {
      const double scale = delta_[qi] + std::abs(k0[q]);
      ExpTerm* terms = pot_terms_.data() + qi * nm;
      for (std::size_t j = 0; j < nm; ++j) {
        if (!exp_[j]) continue;
        // xi's fast part Re(D e^{lambda t}); its threshold function delta - xi has -D.
        const std::complex<double> D = d * Gq_(q, static_cast<Eigen::Index>(j)) * hom_[j];
        fast0 += D.real();
        const double a = mag(D);
        if (a <= kFold * scale) {
          fold += a;
        } else {
          terms[count++] = term(-D, modes_[j].lambda, h_);
          bound += a;
        }
      }
    }
    pot_count_[qi] = count;
    pot_bound_[qi] = bound;
    pot_fold_[qi] = fold + (d != 0.0 ? cluster_pot_[qi] : 0.0);
    k0[q] -= fast0;  // the slow part's value at the start
    peak = std::max(peak, std::abs(k0[q]));
  }
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    if (m > order_x_) {
      blocks_order(m);
      order_x_ = m;
    }
    potentials_order(m);
    double size = 0.0;
    const double* cur = coeff(m) + n_;
    for (Eigen::Index q = 0; q < P; ++q) size = std::max(size, std::abs(cur[q]));
    peak = std::max(peak, size);
    if (m >= order_x_ && size <= kNegligible * peak) break;
  }
  finish_block(std::min(m, kMaxOrder));
}

void BlockFlow::potentials_order(int m) {
  const double hm = h_ * (1.0 / m);
  const double* prev = coeff(m - 1) + n_;
  double* cur = K_.data() + static_cast<Eigen::Index>(m) * dim_ + n_;
  for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    cur[q] = hm * (-mu_[qi] * prev[q] + drive_[qi] * Y_(m - 1, src_[qi]));
  }
}

void BlockFlow::finish_block(int p) {
  order_ = p;
  adequate_ = true;
  // Each block's series beyond order p: ||f_{m+1}|| <= h ||A_b||_inf / (m + 1) ||f_m|| once the
  // forcing is done (p >= 2 with signals), so the rest is at most ||f_p|| x / (1 - x) with
  // x = h ||A_b||_inf / (p + 1) <= 1/2 (h ||A_b||_inf <= 1 for every block in the series).
  double total = 0.0;
  for (Eigen::Index w = 0; w < nw_; ++w) {
    const std::size_t wi = static_cast<std::size_t>(w);
    double t = 0.0;
    for (std::size_t i = 0; i < parts_.size(); ++i) {
      if (exp_part_[i]) continue;
      const Part& part = parts_[i];
      const double x = part.norm * h_ / (p + 1);
      const double fp = G_.col(p).segment(part.offset, part.size).cwiseAbs().maxCoeff();
      if (fp == 0.0) continue;
      t += Cf_abs_.row(w).segment(part.offset, part.size).sum() * fp * x / (1.0 - x);
    }
    ytail_[wi] = t;
    yrad_[wi] = t + out_fold_[wi];
    total += yrad_[wi];
  }
  // Each potential's tail from its recurrence, as in finish_expansion.
  const double hp = h_ / (p + 1);
  const double* last = coeff(p) + n_;
  for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    const std::size_t src = static_cast<std::size_t>(src_[qi]);
    const bool driven = drive_[qi] != 0.0;
    const double drive = driven ? std::abs(Y_(p, static_cast<Eigen::Index>(src))) + ytail_[src] : 0.0;
    const double lm = hp * mu_[qi];
    const double t = hp * (mu_[qi] * std::abs(last[q]) + drive) * (1.0 + 2.0 * lm) + pot_fold_[qi];
    xi_tail_[qi] = t;
    total += t;
    if (driven && !(t <= kAdequate * delta_[qi])) adequate_ = false;
  }
  xi_tail_uniform_ = false;
  tail_ = total;  // NaN or inf anywhere reaches it (see finite())
  if (adequate_) adequate_ = outputs_adequate();
}

bool BlockFlow::refine_further() {
  if (!finite()) return true;  // the caller stops on the overflow
  while (!adequate_) {
    if (order_ >= kMaxOrder) return false;
    const int m = order_ + 1;
    if (m > order_x_) {
      blocks_order(m);
      order_x_ = m;
    }
    potentials_order(m);
    finish_block(m);
  }
  return true;
}

void BlockFlow::evaluate(double tau, double* z) const {
  const double t = h_ * tau;
  // The series blocks by Horner (zero rows for the exponential modes), then those in closed form.
  f_eval_ = G_.col(order_x_);
  for (int m = order_x_ - 1; m >= 0; --m) f_eval_ = f_eval_ * tau + G_.col(m);
  for (std::size_t j = 0; j < modes_.size(); ++j) {
    if (!exp_[j]) continue;
    const FastMode& md = modes_[j];
    std::complex<double> e;
    if (md.pair) {
      const double r = std::exp(md.lambda.real() * t), a = md.lambda.imag() * t;
      e = {r * std::cos(a), r * std::sin(a)};
    } else {
      e = std::exp(md.lambda.real() * t);
    }
    const std::complex<double> free = hom_[j] * e;
    phi_eval_[j] = free;  // the free part, for the potentials below
    std::complex<double> v = free;
    if (forced_) v += P0_[j] + P1_[j] * t;
    f_eval_[md.col] = v.real();
    if (md.pair) f_eval_[md.col + 1] = v.imag();
  }
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const Part& part = parts_[i];
    if (!part.cluster || !exp_part_[i]) continue;
    // A folded fast cluster in closed form (its share of the event functions is in their enclosures).
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(
        mats_.data() + part.mat, part.size, part.size);
    const Eigen::MatrixXd Mt = M * t;
    f_eval_.segment(part.offset, part.size) = Mt.exp() * f0_.segment(part.offset, part.size);
  }
  Eigen::Map<Eigen::VectorXd>(z, n_).noalias() = X_ * f_eval_;
  for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    double v = coeff(order_)[n_ + q];
    for (int m = order_ - 1; m >= 0; --m) v = v * tau + coeff(m)[n_ + q];
    if (drive_[qi] != 0.0)
      for (std::size_t j = 0; j < modes_.size(); ++j)
        if (exp_[j]) v += drive_[qi] * (Gq_(q, static_cast<Eigen::Index>(j)) * phi_eval_[j]).real();
    z[n_ + q] = v;
  }
  if (signals_) z[dim_ - 1] = K_.data()[dim_ - 1] + t;
}

void BlockFlow::advance(double tau, double* z) {
  evaluate(tau, z);
  f_end_ = f_eval_;
}

void BlockFlow::jump(double* z, int input, double kick) {
  Flow::jump(z, input, kick);
  // The kick's own projection (exact columns X^-1 B, formed once): the state is not projected again.
  f_end_ += kick * XinvB_.col(input);
}

}  // namespace neurospike
