#include "neurospike/roots.hpp"

#include "simd.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace neurospike {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

// m and m (m - 1) as doubles, for the derivative sums: a table load instead of an integer
// product and a conversion per term (the values are exact, so the results are the same).
struct Orders {
  double v[kMaxOrder + 2], v2[kMaxOrder + 2];
  constexpr Orders() : v(), v2() {
    for (int m = 0; m <= kMaxOrder + 1; ++m) {
      v[m] = m;
      v2[m] = m * (m - 1);
    }
  }
};
constexpr Orders kOrder{};

// Power sums in two lanes (see simd.hpp): lane 0 takes the even orders, lane 1 the odd ones,
// so each sum has two accumulators and the powers advance by s^2 in both lanes at once.
using simd::V2;
using simd::abs2;
using simd::load2;

// p, p' and p'' at s. Power sums, not Horner: Horner's multiply-add per coefficient is one
// long dependency chain, while here the powers step by s^2 and each sum has an accumulator
// per parity, so the work runs at the machine's throughput. The error bound is the same, a
// few ulp of sum |c_m| s^m.
#if defined(__GNUC__)
[[gnu::always_inline]]  // inside polish's loop: a call there costs about 7% of a scalar run
#endif
inline void eval3_lanes(const double* c, int deg, double s, double& v, double& dv, double& d2v) {
  const double s2 = s * s;
  const V2 step = {s2, s2};
  V2 pw = {s2, s * s2}, pd = {s, s2}, pe = {1.0, s};  // s^m, s^(m-1), s^(m-2) for m, m + 1
  V2 v2 = {c[0], c[1] * s}, dv2 = {c[1], 0.0}, e2 = {0.0, 0.0};
  int m = 2;
  for (; m + 1 <= deg; m += 2) {
    const V2 a = load2(c + m);
    v2 += a * pw;
    dv2 += (load2(kOrder.v + m) * a) * pd;
    e2 += (load2(kOrder.v2 + m) * a) * pe;
    pw *= step;
    pd *= step;
    pe *= step;
  }
  if (m <= deg) {  // an even last order: lane 0 only
    const V2 a = {c[m], 0.0};
    v2 += a * pw;
    dv2 += (load2(kOrder.v + m) * a) * pd;
    e2 += (load2(kOrder.v2 + m) * a) * pe;
  }
  v = v2[0] + v2[1];
  dv = dv2[0] + dv2[1];
  d2v = e2[0] + e2[1];
}

// Bounds on p and p' over [0, w] from the coefficients d of the expansion about the left end,
// and p(w) alongside: the powers of w come from a table built in two interleaved chains
// (w^m = w^(m-2) w^2), so the sums below are independent multiply-adds instead of one chain
// through w^m.
struct PolyBounds {
  double rest;     // >= |p(s) - d0 - d1 s| on [0, w]
  double drest;    // >= |p'(s) - d1| on [0, w]
  double p_right;  // p(w)
  double mag;      // the magnitudes summed: the scale of the rounding of all of the above
};

#if defined(__GNUC__)
[[gnu::always_inline]]  // once per interval in both searches
#endif
inline PolyBounds poly_bounds(const double* d, int deg, double w) {
  V2 rest2 = {0.0, 0.0}, drest2 = {0.0, 0.0};
  V2 p2 = {d[0], d[1] * w};  // p(b): even orders in lane 0, odd in lane 1, as in eval3
  const double w2 = w * w;
  const V2 step = {w2, w2};
  V2 pw = {w2, w * w2};  // w^m, w^(m+1)
  V2 pd = {w, w2};       // w^(m-1), w^m
  int m = 2;
  for (; m + 1 <= deg; m += 2) {
    const V2 dm = load2(d + m), am = abs2(dm);
    rest2 += am * pw;
    drest2 += (load2(kOrder.v + m) * am) * pd;
    p2 += dm * pw;
    pw *= step;
    pd *= step;
  }
  if (m <= deg) {  // an even last order: lane 0 only
    const V2 dm = {d[m], 0.0}, am = abs2(dm);
    rest2 += am * pw;
    drest2 += (load2(kOrder.v + m) * am) * pd;
    p2 += dm * pw;
  }
  PolyBounds r;
  r.rest = rest2[0] + rest2[1];
  r.drest = drest2[0] + drest2[1];
  r.p_right = p2[0] + p2[1];
  r.mag = std::abs(d[0]) + std::abs(d[1]) * w + r.rest;
  return r;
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
    eval3_lanes(c, deg, s, v, dv, d2v);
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

void eval3(const double* c, int deg, double s, double& v, double& dv, double& d2v) {
  eval3_lanes(c, deg, s, v, dv, d2v);
}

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

bool first_nonpositive(const double* c, int deg, const Enclosure& e, double T, double& root) {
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
  // The enclosure at s grows with s: on [a, b] it is largest at b.
  const bool relative = e.rel > 0.0;
  auto radius = [&](double s) {
    if (!relative || s == 0.0) return e.fixed + e.rel * e.q0;
    double q = std::abs(c[deg]);
    for (int m = deg - 1; m >= 1; --m) q = q * s + std::abs(c[m]);
    return e.fixed + e.rel * (e.q0 + q * s);
  };
  const double r0 = radius(0.0);

  while (top > 0) {
    const Interval iv = stack[--top];
    const double w = iv.b - iv.a;
    const double* d = c;
    if (iv.a != 0.0) {
      taylor_shift(c, deg, iv.a, shifted);
      d = shifted;
    }
    const PolyBounds bounds = poly_bounds(d, deg, w);
    const double rest = bounds.rest, drest = bounds.drest, p_right = bounds.p_right, mag = bounds.mag;
    const double local = 8.0 * kEps * mag;  // rounding of the bounds formed here
    // On [0, b] the sums just formed are those of the enclosure at b.
    const double rb = !relative ? r0
                      : iv.a == 0.0 ? e.fixed + e.rel * (e.q0 + (mag - std::abs(d[0])))
                                    : radius(iv.b);
    const double noise = rb + local;
    const double lower = d[0] + std::min(0.0, d[1] * w) - rest;
    if (lower > noise) continue;  // provably positive on [a, b]
    if (iv.a > 0.0 && d[0] <= noise && d[0] <= (relative ? radius(iv.a) : r0) + local) {
      root = iv.a;  // reached within the enclosure at the left end
      return true;
    }
    if (d[0] > noise && d[1] - drest > 0.0) continue;  // positive at a and increasing
    if (d[1] + drest < 0.0) {
      // Strictly decreasing: a zero iff the right end is not positive.
      const double pb = p_right;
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
