#include "neurospike/balance.hpp"

#include <algorithm>
#include <cmath>

namespace neurospike {

namespace {

// Exponents stay within this range, so that scaled values of any representable state stay
// far from overflow and subnormals.
constexpr int kMaxExponent = 256;

int clamp_exponent(int e) { return std::max(-kMaxExponent, std::min(kMaxExponent, e)); }

}  // namespace

std::vector<int> osborne_exponents(const Eigen::MatrixXd& A) {
  const Eigen::Index n = A.rows();
  std::vector<int> e(static_cast<std::size_t>(n), 0);
  const Eigen::MatrixXd absA = A.cwiseAbs();
  std::vector<double> s(static_cast<std::size_t>(n), 1.0);

  // Osborne's iteration: for each state, the power of two that brings the off-diagonal row
  // and column sums of D^-1 |A| D closest; converges in a few sweeps.
  for (int sweep = 0; sweep < 64; ++sweep) {
    bool changed = false;
    for (Eigen::Index i = 0; i < n; ++i) {
      double r = 0.0, c = 0.0;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (j == i) continue;
        r += absA(i, j) * s[static_cast<std::size_t>(j)];
        c += absA(j, i) / s[static_cast<std::size_t>(j)];
      }
      const double si = s[static_cast<std::size_t>(i)];
      r /= si;
      c *= si;
      if (r == 0.0 || c == 0.0) continue;  // decoupled: any scale will do
      // Scaling state i by 2^k multiplies its row sum by 2^-k and its column sum by 2^k.
      int k = 0;
      double rr = r, cc = c;
      while (cc < 0.5 * rr && k < 2 * kMaxExponent) { cc *= 2.0; rr *= 0.5; ++k; }
      while (cc > 2.0 * rr && k > -2 * kMaxExponent) { cc *= 0.5; rr *= 2.0; --k; }
      // Osborne's acceptance test: only a real reduction of the sum, so the sweeps end.
      if (k != 0 && rr + cc < 0.95 * (r + c)) {
        const int ei = clamp_exponent(e[static_cast<std::size_t>(i)] + k);
        if (ei != e[static_cast<std::size_t>(i)]) {
          e[static_cast<std::size_t>(i)] = ei;
          s[static_cast<std::size_t>(i)] = std::ldexp(1.0, ei);
          changed = true;
        }
      }
    }
    if (!changed) break;
  }
  return e;
}

std::vector<int> balance_exponents(const System& system) {
  const Eigen::Index n = system.nstates();
  const Eigen::Index K = system.npairs();
  std::vector<int> e = osborne_exponents(system.A);
  e.resize(static_cast<std::size_t>(n + 2 * K), 0);
  const Eigen::MatrixXd absA = system.A.cwiseAbs();
  std::vector<double> s(static_cast<std::size_t>(n), 1.0);
  for (Eigen::Index i = 0; i < n; ++i) s[static_cast<std::size_t>(i)] = std::ldexp(1.0, e[static_cast<std::size_t>(i)]);

  // The states' own rate after scaling, and the potentials' rows.
  double rate_x = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    double r = 0.0;
    for (Eigen::Index j = 0; j < n; ++j)
      r += absA(i, j) * s[static_cast<std::size_t>(j)] / s[static_cast<std::size_t>(i)];
    rate_x = std::max(rate_x, r);
  }
  double mu_max = 0.0;
  for (const NeuronPair& p : system.pairs) mu_max = std::max({mu_max, p.mu[0], p.mu[1]});
  const double target = std::max(rate_x, mu_max);
  double rate = rate_x, rate_before = system.A.cwiseAbs().rowwise().sum().maxCoeff();
  for (Eigen::Index k = 0; k < K; ++k) {
    const NeuronPair& p = system.pairs[static_cast<std::size_t>(k)];
    double cs = 0.0;  // ||C_o||_1 in the scaled states
    for (Eigen::Index j = 0; j < n; ++j)
      cs += std::abs(system.C(p.output, j)) * s[static_cast<std::size_t>(j)];
    const double c_before = system.C.row(p.output).cwiseAbs().sum();
    int ek = 0;
    if (target > 0.0 && cs > target) ek = clamp_exponent(static_cast<int>(std::ceil(std::log2(cs / target))));
    for (int l = 0; l < 2; ++l) {
      e[static_cast<std::size_t>(n + 2 * k + l)] = ek;
      rate = std::max(rate, p.mu[l] + std::ldexp(cs, -ek));
      rate_before = std::max(rate_before, p.mu[l] + c_before);
    }
  }
  if (!(rate <= 0.5 * rate_before)) std::fill(e.begin(), e.end(), 0);
  return e;
}

}  // namespace neurospike
