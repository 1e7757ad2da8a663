// The modal flow (see flow_modal.hpp): modes in closed form, event functions as Taylor series
// of the slow modes plus exponentials of the fast ones.
#include "flow_modal.hpp"

#include "flow_rules.hpp"
#include "neurospike/decompositions.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace neurospike {

using namespace flow_rules;

std::unique_ptr<Flow> ModalFlow::make(const System& system, Refusal& why) {
  std::shared_ptr<const ModalBasis> basis = system.decompositions->modal(system.A, &why);
  if (!basis) return nullptr;
  if (basis->condition > kModalExactCondition && basis->max_sensitivity > 0.5 * kModalExactCondition) {
    const std::shared_ptr<const BlockDecomposition> d = system.decompositions->blocks(system.A);
    if (d->info == BlockInfo::Success && kBlockGain * d->condition <= basis->condition) {
      std::ostringstream s;
      s << "cond(V) = " << basis->condition << " > " << kModalExactCondition << ", against " << d->condition
        << " for the block basis: close eigenvalues, which the modal flow resolves to about cond(V) ulps only "
        << "and flow='block' keeps in one block";
      why = {RefusalReason::IllConditioned, s.str()};
      return nullptr;
    }
  }
  return std::make_unique<ModalFlow>(system, std::move(basis));
}

bool ModalFlow::has_fast_modes() const {
  return std::any_of(fast_.begin(), fast_.end(), [](char f) { return f != 0; });
}

ModalFlow::ModalFlow(const System& system, std::shared_ptr<const ModalBasis> basis)
    : SplitFlow(system, FlowMethod::Modal), mb_(std::move(basis)) {
  double mu_max = 0.0;
  for (double m : mu_) mu_max = std::max(mu_max, m);
  const double slow_rate = fast_modes(mb_->modes, mu_max, fast_);
  max_step_ = slow_rate > 0.0 ? 1.0 / slow_rate : std::numeric_limits<double>::infinity();
  nm_ = static_cast<Eigen::Index>(mb_->modes.size());
  init_split(mb_->modes.size());
  v0_ = Eigen::VectorXd::Zero(system.disturbance.channels());
  v1_ = Eigen::VectorXd::Zero(system.disturbance.channels());
  const std::size_t nm = static_cast<std::size_t>(nm_);
  lam_.resize(nm);
  rho1_.resize(nm);
  max_rate_ = 0.0;
  for (std::size_t j = 0; j < nm; ++j) {
    lam_[j] = mb_->modes[j].lambda;
    rho1_[j] = std::abs(lam_[j]);
    max_rate_ = std::max(max_rate_, rho1_[j]);
  }
  // y_w = C_w V f: a pair's columns (V_a, V_b) carry phi = f_a + i f_b, and
  // r_a f_a + r_b f_b = Re((r_a - i r_b) phi).
  Eigen::MatrixXd Cw(nw_, n_);
  for (Eigen::Index w = 0; w < nw_; ++w) Cw.row(w) = sys_->C.row(watched_[static_cast<std::size_t>(w)]);
  const Eigen::MatrixXd CV = Cw * mb_->V;
  Cm_.resize(nw_, nm_);
  for (Eigen::Index w = 0; w < nw_; ++w)
    for (std::size_t j = 0; j < nm; ++j) {
      const Mode& md = mb_->modes[j];
      Cm_(w, static_cast<Eigen::Index>(j)) =
          md.pair ? std::complex<double>(CV(w, md.col), -CV(w, md.col + 1)) : std::complex<double>(CV(w, md.col), 0.0);
    }
  // A potential integrating Re(c phi e^{lambda t}) gains Re(c phi e^{lambda t} / (lambda + mu))
  // plus a slow e^{-mu t} part: the fast modes' share of xi is in closed form, and the rest of
  // xi has a Taylor series as slow as the leak.
  const Eigen::Index P = 2 * K_pairs_;
  Gq_.setZero(P, nm_);
  for (Eigen::Index q = 0; q < P; ++q)
    for (std::size_t j = 0; j < nm; ++j)
      if (fast_[j])
        Gq_(q, static_cast<Eigen::Index>(j)) =
            Cm_(src_[static_cast<std::size_t>(q)], static_cast<Eigen::Index>(j)) /
            (lam_[j] + mu_[static_cast<std::size_t>(q)]);
  phi_.assign(nm, 0.0);
  lr_.resize(nm_);
  li_.resize(nm_);
  rho_.resize(nm_);
  for (std::size_t j = 0; j < nm; ++j) {
    lr_[static_cast<Eigen::Index>(j)] = lam_[j].real();
    li_[static_cast<Eigen::Index>(j)] = lam_[j].imag();
    rho_[static_cast<Eigen::Index>(j)] = rho1_[j];
  }
  pr_.setZero(nm_);
  pi_.setZero(nm_);
  pa_.setZero(nm_);
  tmp_.setZero(nm_);
  phi_eval_.assign(nm, 0.0);
  phi_end_.assign(nm, 0.0);
  ur_.setZero(nm_, nw_);
  ui_.setZero(nm_, nw_);
  ua_.setZero(nm_, nw_);
  f_eval_.setZero(n_);
  absV_ = mb_->V.cwiseAbs();
  amp_.setZero(n_);
  amp2_.setZero(n_);
  b0_.assign(nm, 0.0);
  b1_.assign(nm, 0.0);
  beta_.assign(nm, 0.0);
  P0_.assign(nm, 0.0);
  P1_.assign(nm, 0.0);
  qr_.setZero(nm_);
  qi_.setZero(nm_);
  qa_.setZero(nm_);
  u1r_.setZero(nm_, nw_);
  u1i_.setZero(nm_, nw_);
  u1a_.setZero(nm_, nw_);
  u2r_.setZero(nm_, nw_);
  u2i_.setZero(nm_, nw_);
  u2a_.setZero(nm_, nw_);
  // Directions in the state (kicks, disturbances) as modes: V^-1 M, a pair's rows as one
  // complex entry.
  auto as_modes = [&](const Eigen::MatrixXd& M) {
    const Eigen::MatrixXd VM = mb_->Vinv * M;
    Eigen::MatrixXcd out(nm_, VM.cols());
    for (std::size_t j = 0; j < nm; ++j) {
      const Mode& md = mb_->modes[j];
      for (Eigen::Index c = 0; c < VM.cols(); ++c)
        out(static_cast<Eigen::Index>(j), c) = {VM(md.col, c), md.pair ? VM(md.col + 1, c) : 0.0};
    }
    return out;
  };
  if (forced_) VinvE_ = as_modes(sys_->E);
  VinvB_ = as_modes(sys_->B);
  set_piece(0.0);
}

void ModalFlow::set_piece_impl(double t) {
  // The step is fixed by the modes; the signals only force them (the noise is the base's).
  if (forced_) {
    sys_->disturbance.value_and_slope(sys_->disturbance.piece(t), t, v0_, v1_);
    const Eigen::VectorXcd b0 = VinvE_ * v0_.cast<std::complex<double>>();
    const Eigen::VectorXcd b1 = VinvE_ * v1_.cast<std::complex<double>>();
    for (Eigen::Index j = 0; j < nm_; ++j) {
      b0_[static_cast<std::size_t>(j)] = b0[j];
      b1_[static_cast<std::size_t>(j)] = b1[j];
    }
  }
}

void ModalFlow::expand_outputs(const double* z, double h, bool continued) {
  h_ = h;
  shorter_ = std::numeric_limits<double>::infinity();
  const std::size_t nm = static_cast<std::size_t>(nm_);
  // The modes at the start: those the last step ended with, if this is its state.
  if (continued) {
    phi_ = phi_end_;
  } else {
    f_eval_.noalias() = mb_->Vinv * Eigen::Map<const Eigen::VectorXd>(z, n_);
    for (std::size_t j = 0; j < nm; ++j) {
      const Mode& md = mb_->modes[j];
      phi_[j] = {f_eval_[md.col], md.pair ? f_eval_[md.col + 1] : 0.0};
    }
  }
  double* k0 = K_.data();
  std::copy(z + n_, z + dim_, k0 + n_);
  const double c0 = signals_ ? z[dim_ - 1] : 0.0;
  // This step's exponential modes: fast ones that the series of a step this long cannot carry.
  for (std::size_t j = 0; j < nm; ++j) {
    exp_[j] = fast_[j] && rho1_[j] * h > 1.0;
    const Eigen::Index jj = static_cast<Eigen::Index>(j);
    pr_[jj] = exp_[j] ? 0.0 : 1.0;
    pi_[jj] = 0.0;
    pa_[jj] = pr_[jj];
    qr_[jj] = qi_[jj] = qa_[jj] = 0.0;
    // phi' = lambda phi + beta + b1 (t - t0) on the piece. An exponential mode is its
    // particular solution P0 + P1 (t - t0) plus a free part that decays; the others take the
    // forcing into their series.
    hom_[j] = phi_[j];
    if (forced_) {
      beta_[j] = b0_[j] + b1_[j] * c0;
      if (exp_[j]) {
        P1_[j] = -b1_[j] / lam_[j];
        P0_[j] = (P1_[j] - beta_[j]) / lam_[j];
        hom_[j] = phi_[j] - P0_[j];
      }
    }
  }
  double peak = 0.0;
  for (Eigen::Index w = 0; w < nw_; ++w) {
    const std::size_t wi = static_cast<std::size_t>(w);
    double* ur = ur_.col(w).data();
    double* ui = ui_.col(w).data();
    double* ua = ua_.col(w).data();
    double total = 0.0, slow_mag = 0.0, y0 = 0.0, fast0 = 0.0;
    double y1 = 0.0, mag1 = 0.0;  // the signals' share of order 1
    if (signals_) {
      // Noise, and the exponential modes' particular solutions, in the polynomial.
      const int o = watched_[wi];
      y0 += w0_[o] + w1_[o] * c0;
      slow_mag += std::abs(w0_[o]) + std::abs(w1_[o] * c0);
      y1 += w1_[o] * h;
      mag1 += std::abs(w1_[o]) * h;
      if (forced_) {
        double* u1r = u1r_.col(w).data();
        double* u1i = u1i_.col(w).data();
        double* u1a = u1a_.col(w).data();
        double* u2r = u2r_.col(w).data();
        double* u2i = u2i_.col(w).data();
        double* u2a = u2a_.col(w).data();
        for (std::size_t j = 0; j < nm; ++j) {
          const std::complex<double> c = Cm_(w, static_cast<Eigen::Index>(j));
          if (exp_[j]) {
            const std::complex<double> p0 = c * P0_[j], p1 = c * P1_[j] * h;
            y0 += p0.real();
            slow_mag += mag(p0);
            y1 += p1.real();
            mag1 += mag(p1);
            u1r[j] = u1i[j] = u1a[j] = u2r[j] = u2i[j] = u2a[j] = 0.0;
          } else {
            const std::complex<double> a = c * beta_[j], b = c * b1_[j];
            u1r[j] = a.real();
            u1i[j] = a.imag();
            u1a[j] = mag(a);
            u2r[j] = b.real();
            u2i[j] = b.imag();
            u2a[j] = mag(b);
          }
        }
      }
      total += slow_mag;
    }
    sig1_[wi] = y1;
    sig1mag_[wi] = mag1;
    for (std::size_t j = 0; j < nm; ++j) {
      const std::complex<double> u = Cm_(w, static_cast<Eigen::Index>(j)) * hom_[j];
      ur[j] = u.real();
      ui[j] = u.imag();
      ua[j] = mag(u);
      total += ua[j];
      if (exp_[j]) {
        fast0 += u.real();
      } else {
        y0 += u.real();
        slow_mag += ua[j];
      }
    }
    Y_(0, w) = y0;
    Ymag_(0, w) = slow_mag;
    peak = std::max(peak, slow_mag);
    int count = 0;
    double bound = 0.0, fold = 0.0;
    ExpTerm* terms = out_terms_.data() + wi * nm;
    for (std::size_t j = 0; j < nm; ++j) {
      if (!exp_[j]) continue;
      if (ua[j] <= kFold * total) {
        fold += ua[j];
      } else {
        terms[count++] = term({ur[j], ui[j]}, lam_[j], h);
        bound += ua[j];
      }
    }
    out_count_[wi] = count;
    out_bound_[wi] = bound;
    out_fold_[wi] = fold;
    // At a zero: a step short enough to carry every mode in the series.
    start_sign(wi, y0 + fast0, total, count, 1.0 / max_rate_);
  }
  if (shorter_ < h) return;
  const int min_order = signals_ ? 3 : 1;  // the forcing reaches order 2
  int m = 1;
  for (; m <= kMaxOrder; ++m) {
    series_order(m);
    double size = 0.0;
    for (Eigen::Index w = 0; w < nw_; ++w) size = std::max(size, Ymag_(m, w));
    peak = std::max(peak, size);
    if (m >= min_order && size <= kNegligible * peak) break;
  }
  order_x_ = std::min(m, kMaxOrder);
  signs_from_series();
}

void ModalFlow::series_order(int m) {
  // (lambda h)^m / m! from order m - 1, all modes at once (the exponential modes' zeros stay
  // zero); then each output's coefficient and the magnitudes summed into it.
  const double hm = h_ * (1.0 / m);
  if (!forced_) {
    tmp_ = (pr_ * lr_ - pi_ * li_) * hm;
    pi_ = (pr_ * li_ + pi_ * lr_) * hm;
    pr_ = tmp_;
    pa_ *= rho_ * hm;
    for (Eigen::Index w = 0; w < nw_; ++w) {
      Y_(m, w) = (ur_.col(w) * pr_ - ui_.col(w) * pi_).sum();
      Ymag_(m, w) = (ua_.col(w) * pa_).sum();
      if (m == 1 && signals_) {
        Y_(1, w) += sig1_[static_cast<std::size_t>(w)];
        Ymag_(1, w) += sig1mag_[static_cast<std::size_t>(w)];
      }
    }
    return;
  }
  // With a disturbance, the series of phi' = lambda phi + beta + b1 s from phi0:
  // phi_m = phi0 P_m + beta (h/m) P_{m-1} + b1 h^2 / (m (m - 1)) P_{m-2}, P_k = (lambda h)^k / k!.
  // pr_/pi_ hold P_{m-1} on entry and qr_/qi_ P_{m-2}; afterwards P_m and P_{m-1}.
  Eigen::ArrayXd p1r = pr_, p1i = pi_, p1a = pa_;
  tmp_ = (pr_ * lr_ - pi_ * li_) * hm;
  pi_ = (pr_ * li_ + pi_ * lr_) * hm;
  pr_ = tmp_;
  pa_ *= rho_ * hm;
  const double k1 = h_ / m, k2 = m >= 2 ? h_ * h_ / (m * (m - 1.0)) : 0.0;
  for (Eigen::Index w = 0; w < nw_; ++w) {
    double y = (ur_.col(w) * pr_ - ui_.col(w) * pi_).sum() + k1 * (u1r_.col(w) * p1r - u1i_.col(w) * p1i).sum();
    double s = (ua_.col(w) * pa_).sum() + k1 * (u1a_.col(w) * p1a).sum();
    if (m >= 2) {
      y += k2 * (u2r_.col(w) * qr_ - u2i_.col(w) * qi_).sum();
      s += k2 * (u2a_.col(w) * qa_).sum();
    }
    if (m == 1) {
      y += sig1_[static_cast<std::size_t>(w)];
      s += sig1mag_[static_cast<std::size_t>(w)];
    }
    Y_(m, w) = y;
    Ymag_(m, w) = s;
  }
  qr_ = p1r;
  qi_ = p1i;
  qa_ = p1a;
}

double ModalFlow::output_tails(int p) {
  const std::size_t nm = static_cast<std::size_t>(nm_);
  // The series of a mode beyond order p: sum_{m>p} rho^m / m! <= rho^p / p! x / (1 - x) with
  // x = rho / (p + 1) <= 1/2 (rho = |lambda| h <= 1 for every mode in the series).
  double total = 0.0;
  for (Eigen::Index w = 0; w < nw_; ++w) {
    const std::size_t wi = static_cast<std::size_t>(w);
    const double* ua = ua_.col(w).data();
    double t = 0.0;
    for (std::size_t j = 0; j < nm; ++j) {
      if (exp_[j]) continue;  // not in the series (and its x may exceed 1)
      const Eigen::Index jj = static_cast<Eigen::Index>(j);
      const double x = rho1_[j] * h_ / (p + 1);
      t += ua[j] * pa_[jj] * x / (1.0 - x);
      if (forced_) {
        // The forcing's series beyond p: its first terms are (h/(p+1)) P_p and
        // h^2/(p (p+1)) P_{p-1} in magnitude, each term at most x times the one before.
        t += (u1a_(jj, w) * pa_[jj] * h_ / (p + 1) + u2a_(jj, w) * qa_[jj] * h_ * h_ / (p * (p + 1.0))) / (1.0 - x);
      }
    }
    ytail_[wi] = t;
    yrad_[wi] = t + out_fold_[wi];
    total += yrad_[wi];
  }
  return total;
}

namespace {

// phi1(z) = (e^z - 1) / z and phi2(z) = (e^z - 1 - z) / z^2, the forced response's shape:
// by their series near 0, where the closed forms cancel.
void phi12(std::complex<double> z, std::complex<double>& p1, std::complex<double>& p2) {
  if (std::abs(z) < 1.0) {
    std::complex<double> term = 1.0, s1 = 0.0, s2 = 0.0;  // term = z^k / k!
    for (int k = 0; k <= 26; ++k) {
      // z^k / (k + 1)! and z^k / (k + 2)!
      s1 += term / (k + 1.0);
      s2 += term / ((k + 1.0) * (k + 2.0));
      term *= z / (k + 1.0);
    }
    p1 = s1;
    p2 = s2;
  } else {
    const std::complex<double> e = std::exp(z);
    p1 = (e - 1.0) / z;
    p2 = (e - 1.0 - z) / (z * z);
  }
}

// e^{lambda t}: a real mode's without the complex exponential's sine and cosine.
inline std::complex<double> growth(std::complex<double> lambda, bool pair, double t) {
  if (!pair) return std::exp(lambda.real() * t);
  const double r = std::exp(lambda.real() * t), a = lambda.imag() * t;
  return {r * std::cos(a), r * std::sin(a)};
}

}  // namespace

void ModalFlow::evaluate(double tau, double* z) const {
  const std::size_t nm = static_cast<std::size_t>(nm_);
  const double t = h_ * tau;
  for (std::size_t j = 0; j < nm; ++j) {
    const Mode& md = mb_->modes[j];
    const std::complex<double> e = growth(lam_[j], md.pair, t);
    std::complex<double> v = hom_[j] * e;
    if (forced_) {
      if (exp_[j]) {
        v += P0_[j] + P1_[j] * t;
      } else {
        std::complex<double> p1, p2;
        phi12(lam_[j] * t, p1, p2);
        v += beta_[j] * t * p1 + b1_[j] * (t * t) * p2;
      }
    }
    phi_eval_[j] = v;
    f_eval_[md.col] = v.real();
    if (md.pair) f_eval_[md.col + 1] = v.imag();
  }
  Eigen::Map<Eigen::VectorXd>(z, n_).noalias() = mb_->V * f_eval_;
  for (Eigen::Index q = 0; q < 2 * K_pairs_; ++q) {
    const std::size_t qi = static_cast<std::size_t>(q);
    double v = coeff(order_)[n_ + q];
    for (int m = order_ - 1; m >= 0; --m) v = v * tau + coeff(m)[n_ + q];
    if (drive_[qi] != 0.0)
      for (std::size_t j = 0; j < nm; ++j)
        if (exp_[j]) {
          // The free part of the exponential mode, hom e^{lambda t}, as in expand_potentials.
          const std::complex<double> free = forced_ ? phi_eval_[j] - P0_[j] - P1_[j] * t : phi_eval_[j];
          v += drive_[qi] * (Gq_(q, static_cast<Eigen::Index>(j)) * free).real();
        }
    z[n_ + q] = v;
  }
  if (signals_) z[dim_ - 1] = K_.data()[dim_ - 1] + t;
}

bool ModalFlow::state_component(double tau, Eigen::Index i, double& x, double& dx) const {
  if (forced_) return false;  // the particular solutions' derivatives: evaluate and A x instead
  // Without a disturbance every mode is its free part, v_j = hom_j e^{lambda_j t}, v_j' = lambda_j v_j.
  const std::size_t nm = static_cast<std::size_t>(nm_);
  const double t = h_ * tau;
  double xv = 0.0, dv = 0.0;
  for (std::size_t j = 0; j < nm; ++j) {
    const Mode& md = mb_->modes[j];
    const std::complex<double> e = growth(lam_[j], md.pair, t);
    const std::complex<double> v = hom_[j] * e, d = lam_[j] * v;
    const double c = mb_->V(i, md.col);
    xv += c * v.real();
    dv += c * d.real();
    if (md.pair) {
      const double c2 = mb_->V(i, md.col + 1);
      xv += c2 * v.imag();
      dv += c2 * d.imag();
    }
  }
  x = xv;
  dx = dv;
  return true;
}

bool ModalFlow::component_bounds(double tau_hi, double* bound, double* curvature) const {
  if (forced_) return false;
  // x_i = sum over V's columns of V(i, col) Re v_j or Im v_j, each at most |v_j| =
  // |hom_j| e^{Re lambda_j t}, largest at an end of [0, h tau_hi]; x_i'' likewise with
  // |lambda_j|^2 |v_j|.
  const double t = h_ * tau_hi;
  for (Eigen::Index j = 0; j < nm_; ++j) {
    const std::size_t jj = static_cast<std::size_t>(j);
    const Mode& md = mb_->modes[jj];
    const double re = lam_[jj].real();
    const double a = std::abs(hom_[jj]) * (re > 0.0 ? std::exp(re * t) : 1.0);
    amp_[md.col] = a;
    amp2_[md.col] = a * rho1_[jj] * rho1_[jj];
    if (md.pair) {
      amp_[md.col + 1] = a;
      amp2_[md.col + 1] = amp2_[md.col];
    }
  }
  // The rounding of state_component's sum and of e^{lambda t}: a few ulps per term.
  const double margin = 1.0 + 8.0 * static_cast<double>(n_ + 2) * kEps;
  Eigen::Map<Eigen::VectorXd>(bound, n_).noalias() = margin * (absV_ * amp_);
  if (curvature != nullptr) Eigen::Map<Eigen::VectorXd>(curvature, n_).noalias() = margin * (absV_ * amp2_);
  return true;
}

void ModalFlow::advance(double tau, double* z) {
  evaluate(tau, z);
  phi_end_ = phi_eval_;
}

void ModalFlow::jump(double* z, int input, double kick) {
  Flow::jump(z, input, kick);
  // The kick's own projection (exact columns V^-1 B, formed once): the state is not projected
  // again.
  for (Eigen::Index j = 0; j < nm_; ++j) phi_end_[static_cast<std::size_t>(j)] += kick * VinvB_(j, input);
}

}  // namespace neurospike
