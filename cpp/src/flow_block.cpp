// The block flow (see flow_block.hpp): the decoupled blocks of block_decomposition, slow ones
// as Taylor series of their own matrices, fast real and complex modes as exponentials, fast
// clusters folded once decayed. The set-up is in flow_block_setup.cpp.
#include "flow_block.hpp"

#include "flow_rules.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>

namespace neurospike {

using namespace flow_rules;

namespace {

// 1 / j! for the closed-form clusters' cosh and sinh, to their largest degree (19).
struct InvFactorial {
  double v[20];
  constexpr InvFactorial() : v() {
    v[0] = 1.0;
    for (int j = 1; j < 20; ++j) v[j] = v[j - 1] / j;
  }
};
constexpr InvFactorial kInvFactorial{};

}  // namespace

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
    exp_part_[i] = (part.mode >= 0 || part.slot >= 0) && part.norm * h > 1.0;
    if (part.mode >= 0) exp_[static_cast<std::size_t>(part.mode)] = exp_part_[i];
  }
  if (!fold_clusters(h) || !closed_clusters(h)) return;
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
    for (std::size_t c = 0; c < poly_.size(); ++c)
      if (poly_[c].deg >= 0) total += cmag_(w, static_cast<Eigen::Index>(c));
    int count = 0;
    double bound = 0.0, fold = 0.0;
    ExpTerm* terms = out_terms_.data() + wi * term_stride_;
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
    for (std::size_t c = 0; c < poly_.size(); ++c) {
      const PolySlot& ps = poly_[c];
      if (ps.deg < 0) continue;
      const Eigen::Index base = static_cast<Eigen::Index>(c) * kPolyTerms;
      fast0 += polyc_(w, base);
      for (int j = 0; j <= ps.deg; ++j) {
        const double u = polyc_(w, base + j), a = std::abs(u) * ps.peak[j];
        if (a <= kFold * total) {
          fold += a;
        } else {
          terms[count++] = ExpTerm{ps.rate * h, 0.0, u, 0.0, j};
          bound += a;
        }
      }
    }
    Y_(0, w) = y0;
    Ymag_(0, w) = slow_mag;
    out_count_[wi] = count;
    out_bound_[wi] = bound;
    out_fold_[wi] = fold + cluster_out_[wi];
    // At a zero: a step short enough to carry every block in the series (just below
    // 1 / max_norm_: h max_norm_ must not round above 1 on the shorter step).
    start_sign(wi, y0 + fast0, total, count, std::nextafter(1.0 / max_norm_, 0.0));
  }
  if (shorter_ < h) return;
  const int min_order = signals_ ? 3 : 1;  // the forcing reaches order 2
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    series_order(m);
    const double size = G_.col(m).cwiseAbs().maxCoeff();
    peak = std::max(peak, size);
    if (m >= min_order && size <= kNegligible * peak) break;
  }
  order_x_ = std::min(m, kMaxOrder);
  signs_from_series();
}

bool BlockFlow::fold_clusters(double h) {
  std::fill(cluster_out_.begin(), cluster_out_.end(), 0.0);
  std::fill(pot_extra_.begin(), pot_extra_.end(), 0.0);
  bool any = false;
  for (const Part& part : parts_) any = any || (part.cluster && part.norm * h > 1.0 && !closed_now(part, h));
  if (!any) return true;
  // Every event function's scale at the start: the magnitudes its value is formed from.
  const Eigen::VectorXd fa = f0_.cwiseAbs();
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const Part& part = parts_[i];
    // In the series on this step, or in closed form.
    if (!part.cluster || part.norm * h <= 1.0 || closed_now(part, h)) continue;
    exp_part_[i] = 0;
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
    if (!(part.decay > 0.0) || !negligible) {
      // Until it has decayed, the cluster is carried by the series of steps it allows, or by
      // its closed form on the steps that one allows.
      const double rate = part.slot >= 0 ? closed_rate(closed_[static_cast<std::size_t>(part.slot)]) : part.norm;
      shorter_ = std::min(shorter_, std::nextafter(1.0 / rate, 0.0));
      continue;
    }
    exp_part_[i] = 1;
    for (Eigen::Index w = 0; w < nw_; ++w)
      cluster_out_[static_cast<std::size_t>(w)] += Cf_abs_.row(w).segment(part.offset, part.size).sum() * fn;
    for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q)
      pot_extra_[static_cast<std::size_t>(q)] +=
          Cf_abs_.row(src_[static_cast<std::size_t>(q)]).segment(part.offset, part.size).sum() * fn / part.decay;
  }
  return !(shorter_ < h);
}

bool BlockFlow::closed_clusters(double h) {
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const Part& part = parts_[i];
    if (part.slot < 0) continue;
    const std::size_t c = static_cast<std::size_t>(part.slot);
    Closed& cl = closed_[c];
    PolySlot& ps = poly_[c];
    ps.deg = -1;
    // In the series on this step, or (fold_clusters) folded: the polynomial needs |eps h| <= 1
    // (2x2) or h ||N||_w <= 1, which a cluster's close eigenvalues allow on steps several times
    // the series' 1 / ||A_b||.
    if (!exp_part_[i] || !closed_now(part, h)) continue;
    const bool two = cl.size == 2;
    double rest = 0.0;  // the polynomial's rest: in |output| per |Cf_b| (2x2) or per ||.||_w
    if (two) {
      cl.kappa = cl.eps2 * h * h;
      cl.a0 = f0_.segment<2>(part.offset);
      cl.a1 = h * Eigen::Vector2d(cl.n00 * cl.a0[0] + cl.n01 * cl.a0[1], cl.n10 * cl.a0[0] - cl.n00 * cl.a0[1]);
      // cosh and sinh to the order 2 M - 1 where q_M = |kappa|^M / (2M)! <= 2^-60; the rest
      // of each is at most 2 q_M (their ratios are below 1/12 for |kappa| <= 1), M <= 10.
      const double ak = std::abs(cl.kappa);
      int M = 1;
      double qM = 0.5 * ak;
      while (qM > 0x1p-60) {
        qM *= ak / ((2.0 * M + 1.0) * (2.0 * M + 2.0));
        ++M;
      }
      cl.terms = M;
      cl.deg = 2 * M - 1;
      rest = 2.0 * qM;
    } else {
      // g_m = (h / m) N g_(m-1), u_m = W^-1 g_m: ||u_(m+1)||_inf <= nu / (m + 1) ||u_m||_inf with
      // nu = h ||N||_w <= 1, so the rest after g_D is at most 2 nu / (D + 1) ||u_D||_inf.
      const Eigen::Index k = cl.size;
      const double nu = h * cl.nw;
      cl.G.col(0) = f0_.segment(part.offset, k);
      cl.U.col(0) = cl.G.col(0).cwiseAbs();
      const double u0 = cl.G.col(0).cwiseQuotient(cl.w).cwiseAbs().maxCoeff();
      double last = u0;
      int D = 0;
      for (int m = 1; m < kPolyTerms && last > 0.0 && 2.0 * nu / m * last > 0x1p-60 * u0; ++m) {
        const double hm = h / m;
        cl.G.col(m).noalias() = hm * (cl.N * cl.G.col(m - 1));
        cl.U.col(m).noalias() = hm * (cl.absN * cl.U.col(m - 1));
        last = cl.G.col(m).cwiseQuotient(cl.w).cwiseAbs().maxCoeff();
        D = m;
      }
      cl.deg = D;
      rest = 2.0 * nu / (D + 1) * last;
    }
    ps.rate = cl.mu;
    ps.deg = cl.deg;
    const double rho = cl.mu * h;
    for (int j = 0; j <= cl.deg; ++j) {
      // sup s^j e^{rho s} on [0, 1]: (j / (e |rho|))^j at s = j / |rho| when inside.
      const double s = std::min(1.0, j / -rho);
      ps.peak[j] = (1.0 + 64.0 * kEps) * std::pow(s, j) * std::exp(rho * s);
    }
    const Eigen::Index base = static_cast<Eigen::Index>(c) * kPolyTerms;
    for (Eigen::Index w = 0; w < nw_; ++w) {
      const auto cf = Cf_.row(w).segment(part.offset, part.size);
      const auto cfa = Cf_abs_.row(w).segment(part.offset, part.size);
      double bound, mag = 0.0;  // mag: the magnitudes summed into the terms, at their sizes
      if (two) {
        const double y0 = cf.dot(cl.a0), y1 = cf.dot(cl.a1);
        polyc_(w, base) = y0;
        polyc_(w, base + 1) = y1;
        double m0 = cfa.dot(cl.a0.cwiseAbs()), m1 = cfa.dot(cl.a1.cwiseAbs());
        mag = m0 * ps.peak[0] + m1 * ps.peak[1];
        for (int j = 2; j <= cl.deg; ++j) {
          const double f = cl.kappa / (j * (j - 1.0));
          polyc_(w, base + j) = polyc_(w, base + j - 2) * f;
          double& mj = (j % 2 == 0) ? m0 : m1;
          mj *= std::abs(f);
          mag += mj * ps.peak[j];
        }
        bound = rest * (std::abs(y0) + std::abs(y1));
      } else {
        for (int j = 0; j <= cl.deg; ++j) {
          polyc_(w, base + j) = cf.dot(cl.G.col(j));
          mag += cfa.dot(cl.U.col(j)) * ps.peak[j];
        }
        bound = rest * cfa.dot(cl.w);
      }
      // As for every other part of an event function, the rounding of the coefficients is the
      // search's (against these magnitudes); the enclosure holds what the polynomial leaves out.
      cmag_(w, static_cast<Eigen::Index>(c)) = mag;
      const double tail = bound;
      cluster_out_[static_cast<std::size_t>(w)] += tail;
      // A potential integrates the output over at most h.
      for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q)
        if (src_[static_cast<std::size_t>(q)] == w) pot_extra_[static_cast<std::size_t>(q)] += h * tail;
    }
  }
  return !(shorter_ < h);
}

void BlockFlow::series_order(int m) {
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

double BlockFlow::output_tails(int p) {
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
  return total;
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
    if (part.slot >= 0 && poly_[static_cast<std::size_t>(part.slot)].deg >= 0) {
      const Closed& cl = closed_[static_cast<std::size_t>(part.slot)];
      if (cl.size > 2) {
        // e^{mu t} sum_m G_m tau^m, the event functions' polynomials.
        Eigen::VectorXd v = cl.G.col(cl.deg);
        for (int m = cl.deg - 1; m >= 0; --m) v = v * tau + cl.G.col(m);
        f_eval_.segment(part.offset, part.size) = std::exp(cl.mu * t) * v;
        continue;
      }
      // e^{mu t} (cosh(eps t) f0 + sinh(eps t) / eps N f0), as the event functions' polynomials.
      const double x = cl.kappa * tau * tau;
      double ch = 0.0, sh = 0.0;
      for (int m = cl.terms - 1; m >= 0; --m) {
        ch = ch * x + kInvFactorial.v[2 * m];
        sh = sh * x + kInvFactorial.v[2 * m + 1];
      }
      f_eval_.segment<2>(part.offset) = std::exp(cl.mu * t) * (ch * cl.a0 + (sh * tau) * cl.a1);
      continue;
    }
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
    if (drive_[qi] != 0.0) {
      for (std::size_t j = 0; j < modes_.size(); ++j)
        if (exp_[j]) v += drive_[qi] * (Gq_(q, static_cast<Eigen::Index>(j)) * phi_eval_[j]).real();
      for (std::size_t c = 0; c < poly_.size(); ++c) {
        const int deg = poly_[c].deg;
        if (deg < 0) continue;
        const Eigen::Index base = static_cast<Eigen::Index>(c) * kPolyTerms;
        double e = polye_(q, base + deg);
        for (int j = deg - 1; j >= 0; --j) e = e * tau + polye_(q, base + j);
        v += std::exp(poly_[c].rate * t) * e;
      }
    }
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
