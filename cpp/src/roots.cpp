#include "neurospike/roots.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace neurospike {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

// p, p' and p'' at s. Power sums, not Horner: Horner's multiply-add per coefficient is one
// long dependency chain, while here the powers step by s^2 in two interleaved chains and
// each sum has an accumulator per parity, so the work runs at the machine's throughput. The
// error bound is the same, a few ulp of sum |c_m| s^m.
void eval3(const double* c, int deg, double s, double& v, double& dv, double& d2v) {
  double P[kMaxOrder + 1];
  P[0] = 1.0;
  P[1] = s;
  const double s2 = s * s;
  for (int m = 2; m <= deg; ++m) P[m] = P[m - 2] * s2;
  double v0 = c[0], v1 = c[1] * s, d0 = c[1], d1 = 0.0, e0 = 0.0, e1 = 0.0;
  int m = 2;
  for (; m + 1 <= deg; m += 2) {
    const double a = c[m], b = c[m + 1];
    v0 += a * P[m];
    v1 += b * P[m + 1];
    d0 += (m * a) * P[m - 1];
    d1 += ((m + 1) * b) * P[m];
    e0 += (m * (m - 1) * a) * P[m - 2];
    e1 += ((m + 1) * m * b) * P[m - 1];
  }
  if (m <= deg) {
    const double a = c[m];
    v0 += a * P[m];
    d0 += (m * a) * P[m - 1];
    e0 += (m * (m - 1) * a) * P[m - 2];
  }
  v = v0 + v1;
  dv = d0 + d1;
  d2v = e0 + e1;
}

// p(s) by power sums (see eval3): used where only the value is needed and Horner's chain
// would dominate, as at the right end of a monotone interval.
double eval1(const double* c, int deg, double s) {
  const double s2 = s * s;
  double pe = s2, po = s * s2;  // s^m for the even and the odd m of each pair
  double v0 = c[0], v1 = (deg >= 1) ? c[1] * s : 0.0;
  int m = 2;
  for (; m + 1 <= deg; m += 2) {
    v0 += c[m] * pe;
    v1 += c[m + 1] * po;
    pe *= s2;
    po *= s2;
  }
  if (m <= deg) v0 += c[m] * pe;
  return v0 + v1;
}

// Zero of p on [0, w] where p(0) > 0 >= p(w) and p is strictly decreasing.
double polish(const double* c, int deg, double w) {
  double lo = 0.0, hi = w;
  // Start from the zero of the quadratic Taylor model, which for the smooth flows seen in
  // practice is already close.
  double s = -1.0;
  if (deg >= 2 && c[2] != 0.0) {
    const double disc = c[1] * c[1] - 4.0 * c[2] * c[0];
    if (disc >= 0.0) {
      // Stable form of the smaller positive root of c0 + c1 s + c2 s^2.
      const double q = -0.5 * (c[1] - std::sqrt(disc));
      if (q != 0.0) s = c[0] / q;
    }
  } else if (c[1] != 0.0) {
    s = -c[0] / c[1];
  }
  if (!(s > lo && s < hi)) {
    const double phi = horner(c, deg, w);
    s = lo + (hi - lo) * (c[0] / (c[0] - phi));
    if (!(s > lo && s < hi)) s = 0.5 * (lo + hi);
  }
  // Halley's iteration: cubic convergence, so from the quadratic model's start two steps
  // usually reach full precision where Newton needs four, at the same cost per step.
  for (int it = 0; it < 100; ++it) {
    double v, dv, d2v;
    eval3(c, deg, s, v, dv, d2v);
    if (v > 0) {
      lo = s;
    } else if (v < 0) {
      hi = s;
    } else {
      return s;
    }
    double step = 0.0;
    bool ok = dv < 0;
    if (ok) {
      const double den = 2.0 * dv * dv - v * d2v;
      step = (den > 0.0) ? -2.0 * v * dv / den : -v / dv;
    }
    double next = s + step;
    if (!ok || !(next > lo && next < hi)) {
      next = 0.5 * (lo + hi);
    } else if (std::abs(step) <= 1e-6 * s) {
      // Cubic convergence: after a step this small the error is below eps.
      return next;
    }
    if (std::abs(next - s) <= 2.0 * kEps * std::abs(s) || hi - lo <= 2.0 * kEps * hi) return next;
    s = next;
  }
  return s;
}

}  // namespace

double horner(const double* c, int deg, double s) {
  double v = c[deg];
  for (int m = deg - 1; m >= 0; --m) v = v * s + c[m];
  return v;
}

void taylor_shift(const double* c, int deg, double a, double* d) {
  for (int m = 0; m <= deg; ++m) d[m] = c[m];
  // Repeated synthetic division by (s - a): O(deg^2), exact in exact arithmetic.
  for (int k = 0; k < deg; ++k)
    for (int m = deg - 1; m >= k; --m) d[m] += a * d[m + 1];
}

bool first_nonpositive(const double* c, int deg, double r, double T, double& root) {
  struct Interval {
    double a, b;
  };
  // Depth-first, left half first; halving from T down to the rounding resolution takes
  // fewer than 80 levels and each level leaves at most one pending right half.
  Interval stack[192];
  int top = 0;
  stack[top++] = {0.0, T};
  double shifted[kMaxOrder + 1];
  const double floor_width = 8.0 * kEps * T * 1e-6;

  while (top > 0) {
    const Interval iv = stack[--top];
    const double w = iv.b - iv.a;
    const double* d = c;
    if (iv.a != 0.0) {
      taylor_shift(c, deg, iv.a, shifted);
      d = shifted;
    }
    // Bounds on p and p' over [a, b] from the expansion about a.
    double rest = 0.0, drest = 0.0, mag = std::abs(d[0]) + std::abs(d[1]) * w;
    double wm = w;  // w^(m-1)
    for (int m = 2; m <= deg; ++m) {
      const double term = std::abs(d[m]) * wm;  // |d_m| w^(m-1)
      drest += m * term;
      wm *= w;
      rest += term * w;
    }
    mag += rest;
    const double noise = r + 8.0 * kEps * mag;
    const double lower = d[0] + std::min(0.0, d[1] * w) - rest;
    if (lower > noise) continue;  // provably positive on [a, b]
    if (d[0] <= noise && iv.a > 0.0) {
      root = iv.a;  // reached within the enclosure at the left end
      return true;
    }
    if (d[0] > noise && d[1] - drest > 0.0) continue;  // positive at a and increasing
    if (d[1] + drest < 0.0) {
      // Strictly decreasing: a zero iff the right end is not positive.
      const double pb = eval1(d, deg, w);
      if (pb > noise) continue;
      if (pb > 0.0) {
        root = iv.b;  // stays within the enclosure: counts as touching
        return true;
      }
      root = iv.a + polish(d, deg, w);
      return true;
    }
    if (w <= std::max(8.0 * kEps * iv.b, floor_width)) {
      // Rounding resolution reached without a decision.
      const double mid = horner(d, deg, 0.5 * w);
      const double pb = horner(d, deg, w);
      if (mid <= noise) {
        root = iv.a + 0.5 * w;
        return true;
      }
      if (pb <= noise) {
        root = iv.b;
        return true;
      }
      continue;
    }
    const double mid = iv.a + 0.5 * w;
    stack[top++] = {mid, iv.b};
    stack[top++] = {iv.a, mid};
  }
  return false;
}

}  // namespace neurospike
