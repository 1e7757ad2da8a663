// The thresholds of the flow's expansions and the sums they share, one definition for every
// flow method (flow.cpp, flow_taylor.cpp, flow_modal.cpp, flow_block.cpp). Private to the flow's files.
#pragma once

#include "neurospike/roots.hpp"

#include <Eigen/Core>

#include <cmath>
#include <complex>
#include <limits>

namespace neurospike {
namespace flow_rules {

constexpr double kEps = std::numeric_limits<double>::epsilon();
// A Taylor coefficient below this fraction of the largest one no longer changes a sum in
// double precision; the expansion stops there and the rest goes into the tail bound.
constexpr double kNegligible = 0x1p-57;
// Coefficients of a watched output smaller than this many ulps of the magnitudes that were
// summed to form them are rounding noise: the output is treated as vanishing to that order.
constexpr double kSignificance = 64.0 * kEps;
// See Flow::refine.
constexpr double kAdequate = 0x1p-50;

// 1/m for the recurrences' h/m: a multiplication is several times cheaper than a division in
// the innermost loops, at the cost of one extra rounding (covered by the significance margin).
struct Reciprocals {
  double v[kMaxOrder + 1];
  constexpr Reciprocals() : v() {
    v[0] = 0.0;
    for (int m = 1; m <= kMaxOrder; ++m) v[m] = 1.0 / m;
  }
};
inline constexpr Reciprocals kInv{};

// sum_j a[j] x[j] for the recurrences. With the length known at compile time (N = 1..4) the
// products are added as a tree, (a0 x0 + a1 x1) + (a2 x2 + a3 x3): the expansion is bound by
// the latency of A x from order to order, and a tree halves the additions on that path. Every
// kernel uses this one order of operations, so they agree bit for bit. N = 0: a plain loop.
template <int N>
inline double dot(const double* a, const double* x, Eigen::Index n) {
  if constexpr (N == 1) {
    return a[0] * x[0];
  } else if constexpr (N == 2) {
    return a[0] * x[0] + a[1] * x[1];
  } else if constexpr (N == 3) {
    return (a[0] * x[0] + a[1] * x[1]) + a[2] * x[2];
  } else if constexpr (N == 4) {
    return (a[0] * x[0] + a[1] * x[1]) + (a[2] * x[2] + a[3] * x[3]);
  } else {
    double s = 0.0;
    for (Eigen::Index j = 0; j < n; ++j) s += a[j] * x[j];
    return s;
  }
}

// The closed-form fast modes of the modal and block flows (flow_modal.cpp, flow_block.cpp):
// a fast mode's term smaller than this fraction of the magnitudes its event function is
// formed from is not searched but added to the function's enclosure: it is far below the
// function's own rounding (kSignificance), and it spares the search an exponential per test.
constexpr double kFold = 0x1p-60;
// |Re| + |Im|: an upper bound of |u| without a square root.
inline double mag(std::complex<double> u) { return std::abs(u.real()) + std::abs(u.imag()); }

// The term Re(K e^{lambda h tau}) as e^{r tau} (a cos(w tau) + b sin(w tau)), w >= 0.
inline ExpTerm term(std::complex<double> K, std::complex<double> lambda, double h) {
  ExpTerm t{lambda.real() * h, lambda.imag() * h, K.real(), -K.imag()};
  if (t.w < 0.0) {
    t.w = -t.w;
    t.b = -t.b;
  }
  if (t.w == 0.0) t.b = 0.0;
  return t;
}

}  // namespace flow_rules
}  // namespace neurospike
