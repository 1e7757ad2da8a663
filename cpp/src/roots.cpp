#include "neurospike/roots.hpp"

#include "simd.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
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

// The polishes' shared steps. narrow: the bracket [lo, hi] around the zero of a decreasing f
// after f(s) = v; true when v is exactly zero. halley_step: Halley's step from (v, dv, d2v),
// Newton's where its denominator is not positive; ok is false where f is not decreasing at s.
inline bool narrow(double v, double s, double& lo, double& hi) {
  if (v > 0) {
    lo = s;
  } else if (v < 0) {
    hi = s;
  } else {
    return true;
  }
  return false;
}
inline double halley_step(double v, double dv, double d2v, bool& ok) {
  ok = dv < 0;
  if (!ok) return 0.0;
  const double den = 2.0 * dv * dv - v * d2v;
  return (den > 0.0) ? -2.0 * v * dv / den : -v / dv;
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
    if (narrow(v, s, lo, hi)) return s;
    bool ok;
    const double step = halley_step(v, dv, d2v, ok);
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

// ---- Exponential terms ----------------------------------------------------------------------

// x y = p + e exactly: Dekker's product with Veltkamp's splitting, which needs no FMA and so
// gives the same bits on every machine. The terms' arguments r s and w s are large where the
// modes are fast (w s = 1e5 for w = 1e5 at the end of a unit step): rounded, they would cost
// |w s| ulp of the term; with the error part the term is good to about an ulp.
inline void split(double x, double& hi, double& lo) {
  const double t = 134217729.0 * x;  // 2^27 + 1
  hi = t - (t - x);
  lo = x - hi;
}

inline void two_prod(double x, double y, double& p, double& e) {
  p = x * y;
  double xh, xl, yh, yl;
  split(x, xh, xl);
  split(y, yh, yl);
  e = ((xh * yh - p) + xh * yl + xl * yh) + xl * yl;
}

// e^{r x}, r x <= 0, to about 2 ulp: |e| <= ulp(r x) / 2 < 1e-13 wherever the result is
// normal, so the first order of e^e is exact to rounding. Below e^-708 it is 0: subnormal
// arithmetic costs a hundred times more, and the search allows 1e-290 of each amplitude for
// it (kUnderflow).
inline double exp_rx(double r, double x) {
  double p, e;
  two_prod(r, x, p, e);
  if (p < -708.0) return 0.0;
  const double v = std::exp(p);
  return v + v * e;
}

// cos(w x) and sin(w x) to about 2 ulp: second order in the error part, whose cube is below
// eps for |w x| < 1e11.
inline void cos_sin_wx(double w, double x, double& cw, double& sw) {
  double p, e;
  two_prod(w, x, p, e);
  const double c = std::cos(p), s = std::sin(p);
  const double h = 0.5 * e * e;
  cw = c - (s * e + c * h);
  sw = s + (c * e - s * h);
}

// Allowance per unit amplitude for the terms' underflow: e^-708 < 1e-290.
constexpr double kUnderflow = 1e-290;

// An upper bound on e^y, y <= 0, within a factor 4 down to 2^-600, from the binary exponent
// alone: deciding that a term is negligible costs no exponential. The rounding of y log2(e)
// (a few ulp of at most 700) is far inside the margin of the +1; the floor keeps the bound
// and its products with amplitudes normal (subnormals are slow), and it is still far below
// any rounding level.
inline double exp_bound(double y) {
  const double l = std::max(y * 1.4426950408889634, -700.0);
  const int k = std::max(static_cast<int>(l) + 1, -600);  // truncation rounds up for l <= 0
  const std::uint64_t bits = static_cast<std::uint64_t>(k + 1023) << 52;
  double v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

// rho = |(a, b)|; a real term needs no square root. With a power, |a| s^k <= |a| on s <= 1.
inline double amplitude(const ExpTerm& t) {
  return t.w == 0.0 ? std::abs(t.a) : std::sqrt(t.a * t.a + t.b * t.b);
}

// |r + i w|, the factor each derivative of a term brings (|g^(n)| <= rho |r + i w|^n e^{r s});
// with a power, |r| + k: by Leibniz g^(n) = a e^{r s} sum_i C(n, i) r^(n-i) k!/(k-i)! s^(k-i),
// at most |a| e^{r s} (|r| + k)^n on s <= 1.
inline double rate(const ExpTerm& t) {
  return t.w == 0.0 ? std::abs(t.r) + t.k : std::sqrt(t.r * t.r + t.w * t.w);
}

// x^k by repeated products (k is small: the degree of a fast cluster's polynomial).
inline double ipow(double x, int k) {
  double v = 1.0;
  for (int i = 0; i < k; ++i) v *= x;
  return v;
}

// A real term with a power, g = a x^k e^{r x}, and its first two derivatives at x, from
// E = e^{r x}: g' = a E (r x^k + k x^(k-1)), g'' = a E (r^2 x^k + 2 r k x^(k-1) + k (k-1) x^(k-2)).
inline void power_term3(const ExpTerm& t, double x, double E, double& v, double& dv, double& d2v) {
  const int k = t.k;
  const double p2 = k >= 2 ? ipow(x, k - 2) : 0.0;
  const double p1 = k >= 2 ? p2 * x : 1.0;
  const double p0 = p1 * x;
  const double aE = t.a * E;
  v = aE * p0;
  dv = aE * (t.r * p0 + k * p1);
  d2v = aE * (t.r * t.r * p0 + 2.0 * t.r * k * p1 + static_cast<double>(k) * (k - 1) * p2);
}

// A term's bound rho e^{r x} on [x, ...], without an exponential; it is counted as rounding
// there when this is at most `level`, a share of the rounding of p on the interval.
inline double cheap_bound(const ExpTerm& t, double x) { return amplitude(t) * exp_bound(t.r * x); }

// One term and its first two derivatives at x.
#if defined(__GNUC__)
[[gnu::always_inline]]
#endif
inline void term3(const ExpTerm& t, double x, double& v, double& dv, double& d2v, double& scale) {
  const double E = exp_rx(t.r, x);
  if (t.k > 0) {
    power_term3(t, x, E, v, dv, d2v);
    scale = std::abs(t.a) * E;
    return;
  }
  if (t.w == 0.0) {
    v = t.a * E;
    dv = t.r * v;
    d2v = t.r * dv;
    scale = std::abs(t.a) * E;
    return;
  }
  double cw, sw;
  cos_sin_wx(t.w, x, cw, sw);
  // g = Re((a - i b) e^{(r + i w) s}): each derivative multiplies (a - i b) by (r + i w).
  const double p1 = t.r * t.a + t.w * t.b, q1 = t.r * t.b - t.w * t.a;
  const double p2 = t.r * p1 + t.w * q1, q2 = t.r * q1 - t.w * p1;
  v = E * (t.a * cw + t.b * sw);
  dv = E * (p1 * cw + q1 * sw);
  d2v = E * (p2 * cw + q2 * sw);
  scale = amplitude(t) * E;
}

// The sum of the terms not negligible on [x0, ...] at x, and its first two derivatives; `d3`
// bounds the sum's third derivative, for the polish's test of convergence.
inline void terms3(const ExpTerm* t, int n, double x0, double level, double x, double& v, double& dv,
                   double& d2v, double& d3) {
  v = dv = d2v = d3 = 0.0;
  for (int i = 0; i < n; ++i) {
    if (cheap_bound(t[i], x0) <= level) continue;
    double tv, tdv, td2v, scale;
    term3(t[i], x, tv, tdv, td2v, scale);
    const double k = rate(t[i]);
    v += tv;
    dv += tdv;
    d2v += td2v;
    d3 += scale * (k * k * k);
  }
}

// The sum of the terms not negligible on [x0, ...] at x; real ones only when `real` is set,
// oscillating ones only when `oscillating` is.
inline double terms_value(const ExpTerm* t, int n, double x0, double level, double x, bool real,
                          bool oscillating) {
  double v = 0.0;
  for (int i = 0; i < n; ++i) {
    if (!(t[i].w == 0.0 ? real : oscillating) || cheap_bound(t[i], x0) <= level) continue;
    const double E = exp_rx(t[i].r, x);
    if (t[i].w == 0.0) {
      v += t[i].a * ipow(x, t[i].k) * E;
    } else {
      double cw, sw;
      cos_sin_wx(t[i].w, x, cw, sw);
      v += E * (t[i].a * cw + t[i].b * sw);
    }
  }
  return v;
}

// What the terms contribute on an interval [a, b] of width h.
struct TermBounds {
  double lower = 0.0;       // <= sum g on [a, b]
  double at_a = 0.0;        // sum g(a)
  double real_at_b = 0.0;   // sum g(b) over the real terms (the oscillating ones on demand)
  double dlower = 0.0;      // <= sum g' on [a, b]
  double dupper = 0.0;      // >= sum g' on [a, b]
  double mag = 0.0;         // sum rho e^{r a}: the scale of the rounding of the above
  double dmag = 0.0;        // sum rho |r + i w| e^{r a}: that of the derivative bounds
  double folded = 0.0;      // sum of the bounds of the negligible terms, counted as rounding
  double dfolded = 0.0;     // and of their derivatives
  bool oscillating = false;  // an oscillating term was evaluated: f(b) needs another pass
};

// sup of s^k e^{r s} on [a, b] (k > 0, r <= 0): at the peak k / |r| when inside, else at the
// nearer end; a little above the computed value, so that rounding cannot make it too small.
inline double sup_power(int k, double r, double a, double b) {
  const double peak = r < 0.0 ? k / -r : std::numeric_limits<double>::infinity();
  const double s = std::clamp(peak, a, b);
  return (1.0 + 64.0 * kEps) * ipow(s, k) * exp_rx(r, s);
}

// A real term with a power, g = a s^k e^{r s}, on [a, b]: it is monotone but for one extremum
// at k / |r| and its derivative but for two, at (k +- sqrt k) / |r| (the zeros of g''), so
// the ranges are those of the values at the ends and at these points where inside.
void power_bounds(const ExpTerm& g, double a, double b, double Ea, TermBounds& tb) {
  double v, dv, d2v;
  power_term3(g, a, Ea, v, dv, d2v);
  double lo = v, dlo = dv, dhi = dv;
  tb.at_a += v;
  power_term3(g, b, exp_rx(g.r, b), v, dv, d2v);
  tb.real_at_b += v;
  lo = std::min(lo, v);
  dlo = std::min(dlo, dv);
  dhi = std::max(dhi, dv);
  if (g.r < 0.0) {
    const double k = g.k, q = std::sqrt(k), ir = 1.0 / -g.r;
    const double pts[3] = {k * ir, (k - q) * ir, (k + q) * ir};
    for (int i = 0; i < 3; ++i) {
      const double x = pts[i];
      if (!(x > a && x < b)) continue;
      power_term3(g, x, exp_rx(g.r, x), v, dv, d2v);
      if (i == 0) {
        lo = std::min(lo, v);
      } else {
        dlo = std::min(dlo, dv);
        dhi = std::max(dhi, dv);
      }
    }
  }
  tb.lower += lo;
  tb.dlower += dlo;
  tb.dupper += dhi;
}

TermBounds term_bounds(const ExpTerm* t, int n, double a, double b, double h, double level) {
  TermBounds tb;
  for (int i = 0; i < n; ++i) {
    const ExpTerm& g = t[i];
    const double rho = amplitude(g);
    const double bound = rho * exp_bound(g.r * a);
    const double k = rate(g);
    if (bound <= level) {
      tb.folded += bound;
      tb.dfolded += bound * k;
      continue;
    }
    const double Ea = exp_rx(g.r, a);
    if (g.k > 0) {
      // sup |g| and sup |g'| <= |a| (k s^(k-1) + |r| s^k) e^{r s} on [a, b], from the sups of
      // the powers: the coefficient of a power is far above its term's size (by about |r|^k).
      const double S = sup_power(g.k, g.r, a, b);
      const double S1 = g.k > 1 ? sup_power(g.k - 1, g.r, a, b) : (1.0 + 64.0 * kEps) * Ea;
      tb.mag += rho * S;
      tb.dmag += rho * (g.k * S1 + std::abs(g.r) * S);
      power_bounds(g, a, b, Ea, tb);
      continue;
    }
    const double m0 = rho * Ea, m1 = m0 * k;  // sup |g|, sup |g'| on [a, b]
    tb.mag += m0;
    tb.dmag += m1;
    if (g.w == 0.0) {
      // Monotone: the range is that of the end values, and so is the derivative's.
      const double Eb = exp_rx(g.r, b);
      const double ga = g.a * Ea, gb = g.a * Eb;
      tb.at_a += ga;
      tb.real_at_b += gb;
      tb.lower += std::min(ga, gb);
      const double da = g.r * ga, db = g.r * gb;
      tb.dlower += std::min(da, db);
      tb.dupper += std::max(da, db);
      continue;
    }
    tb.oscillating = true;
    double cw, sw;
    cos_sin_wx(g.w, a, cw, sw);
    const double p1 = g.r * g.a + g.w * g.b, q1 = g.r * g.b - g.w * g.a;
    const double ga = Ea * (g.a * cw + g.b * sw), da = Ea * (p1 * cw + q1 * sw);
    const double m2 = m1 * k;  // sup |g''|
    tb.at_a += ga;
    // The expansions about a are sharp on short intervals, the amplitude on long ones.
    tb.lower += std::max({-m0, ga - h * m1, ga + std::min(0.0, da * h) - 0.5 * h * h * m2});
    tb.dlower += std::max(-m1, da - h * m2);
    tb.dupper += std::min(m1, da + h * m2);
  }
  return tb;
}

// Zero of f = p + terms on [0, w] (p's coefficients d about x0, the terms at x0 + s) where
// f(0) = fa > 0 >= f(w) = fb and f is strictly decreasing. Halley's iteration as in polish,
// from the secant's point since a fast term makes the quadratic model of p a poor start.
double polish_terms(const double* d, int deg, double x0, double w, const ExpTerm* t, int n, double level,
                    double fa, double fb) {
  double lo = 0.0, hi = w;
  double s = w * (fa / (fa - fb));
  if (!(s > lo && s < hi)) s = 0.5 * w;
  // Halley's steps stay on one side of a convex zero, so the bracket need not shrink while
  // they converge; only a run without the steps themselves shrinking calls for bisection.
  double last = w;
  int slow = 0;
  for (int it = 0; it < 200; ++it) {
    double v, dv, d2v, tv, tdv, td2v, d3;
    eval3_lanes(d, deg, s, v, dv, d2v);
    terms3(t, n, x0, level, x0 + s, tv, tdv, td2v, d3);
    v += tv;
    dv += tdv;
    d2v += td2v;
    if (narrow(v, s, lo, hi)) return s;
    bool ok;
    const double step = halley_step(v, dv, d2v, ok);
    const double x = x0 + s;
    double next = s + step;
    if (std::abs(step) > 0.5 * last) {
      if (++slow >= 4) ok = false;
    } else {
      slow = 0;
    }
    if (!ok || !(next > lo && next < hi)) {
      next = 0.5 * (lo + hi);
      slow = 0;
    } else {
      // Halley's error after a step h is about h^3 (f''^2 / (4 f'^2) + |f'''| / (6 |f'|)):
      // p's third derivative is not at hand, the 1e-6 covers it as in polish.
      const double q = d2v / dv;
      const double err = std::abs(step) * step * step * (0.25 * q * q + d3 / (6.0 * std::abs(dv)));
      if (std::abs(step) <= 1e-6 * s && err <= 0.1 * kEps * x) return next;
      last = std::abs(step);
    }
    if (std::abs(next - s) <= 2.0 * kEps * x || hi - lo <= 2.0 * kEps * (x0 + hi)) return next;
    s = next;
  }
  return s;
}

// The pending intervals of a search: depth first, left half first; halving from T down to
// the rounding resolution takes fewer than 80 levels and each level leaves at most one
// pending right half.
struct Search {
  struct Interval {
    double a, b;
  };
  Interval stack[192];
  int top = 0;
  double floor_width;  // below this width the search has reached rounding resolution
  explicit Search(double T) : floor_width(8.0 * kEps * T * 1e-6) { stack[top++] = {0.0, T}; }
  // Left half on top, so that it is searched first.
  void halve(const Interval& iv) {
    const double mid = iv.a + 0.5 * (iv.b - iv.a);
    stack[top++] = {mid, iv.b};
    stack[top++] = {iv.a, mid};
  }
  // Rounding resolution reached on iv without a decision: a value within the enclosure at
  // its middle or right end (f there given) counts as the zero.
  bool resolved(const Interval& iv, double f_mid, double f_b, double noise, double& root) const {
    if (f_mid <= noise) {
      root = iv.a + 0.5 * (iv.b - iv.a);
      return true;
    }
    if (f_b <= noise) {
      root = iv.b;
      return true;
    }
    return false;
  }
};

// Enclosure e of the polynomial c at s: fixed + rel (q0 + sum_{m>=1} |c_m| s^m). It grows
// with s, so on [a, b] it is largest at b.
struct RadiusAt {
  const double* c;
  int deg;
  const Enclosure& e;
  double operator()(double s) const {
    if (!(e.rel > 0.0) || s == 0.0) return e.fixed + e.rel * e.q0;
    double q = std::abs(c[deg]);
    for (int m = deg - 1; m >= 1; --m) q = q * s + std::abs(c[m]);
    return e.fixed + e.rel * (e.q0 + q * s);
  }
};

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
  Search sr(T);
  auto& stack = sr.stack;
  int& top = sr.top;
  double shifted[kMaxOrder + 1];
  const double floor_width = sr.floor_width;
  const bool relative = e.rel > 0.0;
  const RadiusAt radius{c, deg, e};
  const double r0 = radius(0.0);

  while (top > 0) {
    const Search::Interval iv = stack[--top];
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
      if (sr.resolved(iv, horner(d, deg, 0.5 * w), horner(d, deg, w), noise, root)) return true;
      continue;
    }
    sr.halve(iv);
  }
  return false;
}

bool first_nonpositive(const double* c, int deg, const Enclosure& e, const ExpTerm* terms, int nterms,
                       double T, double& root) {
  if (nterms <= 0) return first_nonpositive(c, deg, e, T, root);
  Search sr(T);
  auto& stack = sr.stack;
  int& top = sr.top;
  double shifted[kMaxOrder + 1];
  const double floor_width = sr.floor_width;
  const bool relative = e.rel > 0.0;
  const RadiusAt radius{c, deg, e};
  const double r0 = radius(0.0);
  double under = 0.0, dunder = 0.0;  // what the flushing of underflow may hide, in f and f'
  for (int i = 0; i < nterms; ++i) {
    under += kUnderflow * amplitude(terms[i]);
    dunder += kUnderflow * amplitude(terms[i]) * rate(terms[i]);
  }

  while (top > 0) {
    const Search::Interval iv = stack[--top];
    const double w = iv.b - iv.a;
    const double* d = c;
    if (iv.a != 0.0) {
      taylor_shift(c, deg, iv.a, shifted);
      d = shifted;
    }
    const PolyBounds bounds = poly_bounds(d, deg, w);
    const double rest = bounds.rest, drest = bounds.drest, mag = bounds.mag;
    // A term below this share of p's rounding is counted as rounding: all of them together
    // add at most one more eps of p's magnitudes to the allowance.
    const double level = kEps * mag / nterms;
    const TermBounds tb = term_bounds(terms, nterms, iv.a, iv.b, w, level);
    // exp, cos and sin are good to about an ulp and a term's value to about 8; the expansions
    // about a add those of g' and of sup |g'|, sup |g''| times h, which when they give the
    // bound are at most twice the amplitude: about 50 ulp of the terms' magnitudes at worst.
    const double local = 8.0 * kEps * mag + 64.0 * kEps * tb.mag + tb.folded + under;
    const double rb = !relative ? r0
                      : iv.a == 0.0 ? e.fixed + e.rel * (e.q0 + (mag - std::abs(d[0])))
                                    : radius(iv.b);
    const double noise = rb + local;
    const double lower = d[0] + std::min(0.0, d[1] * w) - rest + tb.lower;
    if (lower > noise) continue;  // provably positive on [a, b]
    const double fa = d[0] + tb.at_a;
    if (iv.a > 0.0 && fa <= noise && fa <= (relative ? radius(iv.a) : r0) + local) {
      root = iv.a;  // reached within the enclosure at the left end
      return true;
    }
    // Unlike p's bounds, those of the terms' derivatives are not grossly pessimistic, so
    // their rounding must be allowed for, as above.
    const double dslack = 8.0 * kEps * (std::abs(d[1]) + drest) + 64.0 * kEps * tb.dmag + tb.dfolded + dunder;
    if (fa > noise && d[1] - drest + tb.dlower - dslack > 0.0) continue;  // positive at a and increasing
    if (d[1] + drest + tb.dupper + dslack < 0.0) {
      // Strictly decreasing: a zero iff the right end is not positive.
      double fb = bounds.p_right + tb.real_at_b;
      if (tb.oscillating) fb += terms_value(terms, nterms, iv.a, level, iv.b, false, true);
      if (fb > noise) continue;
      if (fb > 0.0) {
        root = iv.b;  // stays within the enclosure: counts as touching
        return true;
      }
      root = iv.a + polish_terms(d, deg, iv.a, w, terms, nterms, level, fa, fb);
      return true;
    }
    if (w <= std::max(8.0 * kEps * iv.b, floor_width)) {
      const double fmid = horner(d, deg, 0.5 * w) + terms_value(terms, nterms, iv.a, level, iv.a + 0.5 * w, true, true);
      const double fb = horner(d, deg, w) + terms_value(terms, nterms, iv.a, level, iv.b, true, true);
      if (sr.resolved(iv, fmid, fb, noise, root)) return true;
      continue;
    }
    sr.halve(iv);
  }
  return false;
}

}  // namespace neurospike
