#include "neurospike/monitor.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>

namespace neurospike {

namespace {
constexpr double kMargin = 1e-6;  // against rounding: see DivergenceTest
constexpr double kEpsilon = std::numeric_limits<double>::epsilon();
}

DivergenceTest::DivergenceTest(const System& sys) : n_(sys.nstates()) {
  if (sys.has_signals()) return;  // a disturbance or noise is not bounded by this argument
  weight_.assign(static_cast<std::size_t>(2 * sys.npairs()), 0.0);
  for (Eigen::Index k = 0; k < sys.npairs(); ++k) {
    const NeuronPair& p = sys.pairs[static_cast<std::size_t>(k)];
    const double b = sys.B.col(p.input).norm(), c = sys.C.row(p.output).norm();
    double most = 0.0;
    for (int l = 0; l < 2; ++l) {
      const double per_unit = p.alpha[l] / (p.delta[l] * (1.0 - kMargin));
      weight_[static_cast<std::size_t>(2 * k + l)] = b * per_unit;
      most = std::max(most, per_unit);
    }
    pull_ += b * c * most;
  }
  pull_ *= 1.0 + kMargin;
  // lambda_min(S) <= S_ii = A_ii (the Rayleigh quotient of e_i): most plants, with some
  // A_ii <= pull, are settled here without the O(n^3) eigenvalues.
  growth_ = sys.A.diagonal().minCoeff();
  if (!(growth_ > pull_)) return;
  const Eigen::MatrixXd S = 0.5 * (sys.A + sys.A.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S, Eigen::EigenvaluesOnly);
  if (es.info() != Eigen::Success) return;
  // The eigenvalue to rounding of ||A||, and every rate a little worse than computed.
  growth_ = es.eigenvalues().minCoeff() - kMargin * S.cwiseAbs().rowwise().sum().maxCoeff();
  applies_ = growth_ > pull_;
}

bool DivergenceTest::proves(const double* z) const {
  if (!applies_) return false;
  double u2 = 0.0;
  for (Eigen::Index i = 0; i < n_; ++i) u2 += z[i] * z[i];
  double P = 0.0;
  for (std::size_t q = 0; q < weight_.size(); ++q) P += weight_[q] * z[n_ + static_cast<Eigen::Index>(q)];
  return std::sqrt(u2) * (1.0 - kMargin) > P;
}

FlowMaxima::FlowMaxima(const System& sys) : sys_(&sys), n_(sys.nstates()) {
  d_lo_.setZero(n_);
  d_hi_.setZero(n_);
  x_last_.setZero(n_);
  v_.setZero(sys.disturbance.channels());
  slope_.setZero(sys.disturbance.channels());
}

void FlowMaxima::rate(const double* x, double t, Eigen::VectorXd& d) {
  d.noalias() = sys_->A * Eigen::Map<const Eigen::VectorXd>(x, n_);
  if (!sys_->disturbance.empty()) {
    sys_->disturbance.value_and_slope(sys_->disturbance.piece(t), t, v_, slope_);
    d.noalias() += sys_->E * v_;
  }
}

double FlowMaxima::rate_i(const double* x, double t, Eigen::Index i) {
  double d = sys_->A.row(i).dot(Eigen::Map<const Eigen::VectorXd>(x, n_));
  if (!sys_->disturbance.empty()) {
    sys_->disturbance.value_and_slope(sys_->disturbance.piece(t), t, v_, slope_);
    d += sys_->E.row(i).dot(v_);
  }
  return d;
}

double FlowMaxima::interior(const Flow& flow, double t0, double h, double tau_lo, const double* x_lo,
                            double tau_hi, const double* x_hi, double known) {
  const double t_lo = t0 + h * tau_lo, t_hi = t0 + h * tau_hi;
  // A state whose every value on the arc is at most what is known cannot change the maximum:
  // most of them, where one state dominates (the flexible beam of tools/plants.py: 70% of a
  // run went into these searches), and after the transient every state, so that the step
  // needs not even the rates at its ends.
  if (bound_.size() != n_) {
    bound_.resize(n_);
    curvature_.resize(n_);
  }
  const bool bounds = flow.component_bounds(tau_hi, bound_.data(), nullptr);
  if (bounds && bound_.maxCoeff() <= known) {
    t_last_ = -1.0;  // d_hi_ is not this step's end
    return 0.0;
  }
  // The end of the last step is this one's start unless a jump moved the state in between.
  if (t_lo == t_last_ && std::equal(x_lo, x_lo + n_, x_last_.data()))
    d_lo_.swap(d_hi_);
  else
    rate(x_lo, t_lo, d_lo_);
  rate(x_hi, t_hi, d_hi_);
  std::copy(x_hi, x_hi + n_, x_last_.data());
  t_last_ = t_hi;
  double best = 0.0;
  bool curved = false;  // curvature_ formed for this step
  for (Eigen::Index i = 0; i < n_; ++i) {
    if (!((d_lo_[i] > 0 && d_hi_[i] < 0) || (d_lo_[i] < 0 && d_hi_[i] > 0))) continue;
    // The same per state: the flow's bound, or the excursion from either end,
    // |x(e)| + |x'(e)| dt + sup|x''| dt^2 / 2, tighter on short arcs; the allowance covers the
    // rounding of the values and rates it starts from.
    if (bounds && bound_[i] <= std::max(known, best)) continue;
    if (bounds && !curved) {
      flow.component_bounds(tau_hi, bound_.data(), curvature_.data());
      curved = true;
    }
    if (bounds) {
      const double dt = h * (tau_hi - tau_lo), bend = 0.5 * curvature_[i] * dt * dt;
      const double from_lo = std::abs(x_lo[i]) + std::abs(d_lo_[i]) * dt + bend;
      const double from_hi = std::abs(x_hi[i]) + std::abs(d_hi_[i]) * dt + bend;
      const double allowance = 64.0 * static_cast<double>(n_ + 2) * kEpsilon * (bound_[i] + (std::abs(d_lo_[i]) + std::abs(d_hi_[i])) * dt);
      if (std::min({bound_[i], from_lo + allowance, from_hi + allowance}) <= std::max(known, best)) continue;
    }
    // x_i turns inside: the Illinois method on x_i', every iterate an exact value of the arc.
    if (z_.size() != flow.dim()) z_.resize(flow.dim());
    double a = tau_lo, b = tau_hi, fa = d_lo_[i], fb = d_hi_[i];
    int side = 0;
    for (int it = 0; it < 100 && b - a > 1e-9 * (tau_hi - tau_lo); ++it) {
      double c = (a * fb - b * fa) / (fb - fa);
      if (!(c > a && c < b)) c = 0.5 * (a + b);
      double xc, fc;
      if (!flow.state_component(c, i, xc, fc)) {
        flow.evaluate(c, z_.data());
        xc = z_[i];
        fc = rate_i(z_.data(), t0 + h * c, i);
      }
      best = std::max(best, std::abs(xc));
      if (fc == 0.0) break;
      if ((fc > 0) == (fa > 0)) {
        a = c;
        fa = fc;
        if (side == -1) fb *= 0.5;
        side = -1;
      } else {
        b = c;
        fb = fc;
        if (side == 1) fa *= 0.5;
        side = 1;
      }
    }
  }
  return best;
}

}  // namespace neurospike
