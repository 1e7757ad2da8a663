// What a run watches while it goes: a proof that it diverges, and the exact maxima of the
// state between the ends of its steps.
#pragma once

#include "neurospike/flow.hpp"
#include "neurospike/system.hpp"

#include <Eigen/Dense>

#include <vector>

namespace neurospike {

// A sound test that the state grows without bound, whatever the neurons do next.
//
// Between jumps ||x||' = x'Ax / ||x|| >= m ||x|| with m = lambda_min((A + A') / 2). A potential
// resets by delta after rising from its value with xi' <= max(0, +-y_k) (leak >= 0), so neuron
// l of pair k fires at most (xi_kl(s) + int_s^t max(0, +-y_k)) / delta_l times in [s, t], and
// |y_k| <= ||C_k|| ||x||; each spike moves ||x|| by at most alpha_l ||B_{i_k}||. Over [s, t],
// u = ||x|| therefore satisfies u(t) >= u(s) - P(s) + g int_s^t u with
//   g = m - sum_k ||B_{i_k}|| ||C_k|| max_l(alpha_l / delta_l),  P = sum_kl alpha_l ||B_{i_k}|| xi_kl / delta_l,
// so that once g > 0 and u(s) > P(s), u(t) >= (u(s) - P(s)) e^{g (t - s)}: the kicks can never
// pull the state back. The rates and P carry margins of 1e-6 against rounding (the firing
// allowance, the eigenvalue). Exact for a scalar plant (m = a); for others a sufficient
// condition only (it needs every direction to expand). Not applied with signals.
class DivergenceTest {
 public:
  explicit DivergenceTest(const System& system);
  // True when g > 0: some states provably diverge, and proves() is worth asking.
  bool applies() const { return applies_; }
  double growth() const { return growth_; }      // m, or min A_ii >= m where that rules the test out
  double pull_back() const { return pull_; }     // the kicks' largest rate, per unit of ||x||
  // True when the augmented state z = [x; xi; ...] is one of those states.
  bool proves(const double* z) const;

 private:
  Eigen::Index n_ = 0;
  bool applies_ = false;
  double growth_ = 0.0, pull_ = 0.0;
  std::vector<double> weight_;  // per potential (pair-major): alpha_l ||B_{i_k}|| / delta_l
};

// The largest |x_i| on the open part of a step where the flow's state is not known from its ends:
// at the zeros of x_i' = (A x + E v)_i, which a step brackets when x_i' has opposite signs at
// its ends, located by the Illinois method on the step's own expansion (Flow::evaluate) to
// 1e-9 of the step, so that the value there is exact to rounding. A step is at most
// 1 / ||M||_inf long on the Taylor path, so a state turns at most once in it but in
// degenerate cases (an inflection at an end).
class FlowMaxima {
 public:
  explicit FlowMaxima(const System& system);
  // Over tau in (tau_lo, tau_hi) of the current expansion of a step of length h that started
  // at time t0, where the states are x_lo and x_hi (the state at the start, an event or the
  // window's start): the largest |x_i| at interior turning points above `known` (the maximum
  // the caller already has: states whose bound on the arc does not exceed it are not
  // searched), or 0.
  double interior(const Flow& flow, double t0, double h, double tau_lo, const double* x_lo, double tau_hi,
                  const double* x_hi, double known);

 private:
  const System* sys_;
  Eigen::Index n_;
  Eigen::VectorXd z_, d_lo_, d_hi_, v_, slope_, x_last_, bound_, curvature_;
  double t_last_ = -1.0;  // d_hi_ is x' at (t_last_, x_last_): the next step's start, unless it jumped
  void rate(const double* x, double t, Eigen::VectorXd& d);  // x' at time t
  double rate_i(const double* x, double t, Eigen::Index i);  // its component i
};

}  // namespace neurospike
