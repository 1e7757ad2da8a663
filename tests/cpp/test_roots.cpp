// The event search on polynomials with known zeros: first zero, close pairs, tangencies; and
// on polynomials plus decaying exponential terms against an independent long double search.
#include "neurospike/roots.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

using neurospike::Enclosure;
using neurospike::ExpTerm;
using neurospike::eval3;
using neurospike::first_nonpositive;
using neurospike::horner;
using neurospike::taylor_shift;

namespace {

// Coefficients of prod (s - r_i) times `scale`.
std::vector<double> from_roots(const std::vector<double>& roots, double scale) {
  std::vector<double> c{scale};
  for (double r : roots) {
    std::vector<double> next(c.size() + 1, 0.0);
    for (std::size_t m = 0; m < c.size(); ++m) {
      next[m + 1] += c[m];
      next[m] -= r * c[m];
    }
    c = next;
  }
  return c;
}

}  // namespace

TEST(Roots, LinearZeroIsExact) {
  const double c[2] = {1.0, -4.0};
  double root = 0;
  ASSERT_TRUE(first_nonpositive(c, 1, 0.0, 1.0, root));
  EXPECT_DOUBLE_EQ(root, 0.25);
}

TEST(Roots, NoZeroOnInterval) {
  const double c[3] = {1.0, -1.0, 0.3};  // min at s = 5/3 > 1: p(1) = 0.3 > 0
  double root = 0;
  EXPECT_FALSE(first_nonpositive(c, 2, 0.0, 1.0, root));
}

TEST(Roots, FirstOfTwoVeryCloseZeros) {
  // Zeros at 0.5 and 0.5 + 1e-6: the function dips below zero by only 2.5e-13. The zero is
  // conditioned by the slope there (1e-6): double precision locates it to about eps / 1e-6.
  auto c = from_roots({0.5, 0.5 + 1e-6}, 1.0);
  double root = 0;
  ASSERT_TRUE(first_nonpositive(c.data(), 2, 0.0, 1.0, root));
  EXPECT_NEAR(root, 0.5, 1e-9);
  EXPECT_LE(root, 0.5 + 1e-6);
}

TEST(Roots, NearTangentApproachIsNotAZero) {
  // (s - 0.4)^2 + 1e-9: approaches zero tangentially and turns back.
  const double c[3] = {0.16 + 1e-9, -0.8, 1.0};
  double root = 0;
  EXPECT_FALSE(first_nonpositive(c, 2, 0.0, 1.0, root));
}

TEST(Roots, ExactTouchIsAZero) {
  // (s - 0.5)^2 touches zero: a potential that touches its threshold fires.
  const double c[3] = {0.25, -1.0, 1.0};
  double root = 0;
  ASSERT_TRUE(first_nonpositive(c, 2, 0.0, 1.0, root));
  EXPECT_NEAR(root, 0.5, 1e-7);  // a double zero is only determined to sqrt(eps)
}

TEST(Roots, HighDegreeManyZerosFindsTheFirst) {
  auto c = from_roots({0.91, 0.3, 0.3000001, 0.7, 0.12345678901234}, -1.0);
  double root = 0;
  ASSERT_TRUE(c[0] > 0);
  ASSERT_TRUE(first_nonpositive(c.data(), 5, 0.0, 1.0, root));
  EXPECT_NEAR(root, 0.12345678901234, 1e-15);
}

TEST(Roots, EnclosureRadiusMakesNearZeroAZero) {
  // p stays at 1e-12 above zero, inside an enclosure of radius 1e-10: counts as reaching.
  const double c[3] = {0.16 + 1e-12, -0.8, 1.0};
  double root = 0;
  EXPECT_TRUE(first_nonpositive(c, 2, 1e-10, 1.0, root));
  EXPECT_NEAR(root, 0.4, 1e-4);
}

TEST(Roots, TaylorShiftMatchesEvaluation) {
  const double c[5] = {0.3, -1.2, 0.7, 2.5, -0.4};
  double d[5];
  taylor_shift(c, 4, 0.37, d);
  for (double s : {0.0, 0.1, 0.25, 0.6}) EXPECT_NEAR(horner(d, 4, s), horner(c, 4, 0.37 + s), 1e-15);
}

TEST(Roots, TwoLaneEval3MatchesLongDoubleHorner) {
  // The polish's two-lane power sums against Horner in long double, for p, p' and p'': each
  // within 8 ulp of the sum of the magnitudes of its terms, for every degree the engine uses.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int deg = 2; deg <= neurospike::kMaxOrder; ++deg) {
    std::vector<double> c(static_cast<std::size_t>(deg + 1));
    for (double& x : c) x = u(rng);
    for (double s : {0.0, 0.013, 0.37, 0.5, 0.999, 1.0}) {
      long double v = 0, dv = 0, d2v = 0, mv = 0, mdv = 0, md2v = 0;
      for (int m = deg; m >= 0; --m) {
        const long double cm = c[static_cast<std::size_t>(m)];
        const long double pw = std::pow(static_cast<long double>(s), m);
        v += cm * pw;
        mv += std::fabs(cm) * pw;
        if (m >= 1) {
          const long double p1 = m * std::pow(static_cast<long double>(s), m - 1);
          dv += cm * p1;
          mdv += std::fabs(cm) * p1;
        }
        if (m >= 2) {
          const long double p2 = m * (m - 1) * std::pow(static_cast<long double>(s), m - 2);
          d2v += cm * p2;
          md2v += std::fabs(cm) * p2;
        }
      }
      double a, b, e;
      eval3(c.data(), deg, s, a, b, e);
      const double eps = std::numeric_limits<double>::epsilon();
      EXPECT_LE(std::fabs(a - static_cast<double>(v)), 8 * eps * static_cast<double>(mv)) << deg << " " << s;
      EXPECT_LE(std::fabs(b - static_cast<double>(dv)), 8 * eps * static_cast<double>(mdv)) << deg << " " << s;
      EXPECT_LE(std::fabs(e - static_cast<double>(d2v)), 8 * eps * static_cast<double>(md2v) + 1e-300) << deg << " " << s;
    }
  }
}

// ---- Polynomials plus decaying exponential terms ----------------------------------------

namespace {

using LD = long double;

// f = p + terms in long double, with the magnitudes summed (the scale of the double rounding)
// and f', for the reference search. A real term may carry a power s^k (k > 0, w == 0).
struct Mixed {
  std::vector<double> c;
  std::vector<ExpTerm> t;

  LD value(LD s) const {
    LD v = 0;
    for (std::size_t m = c.size(); m-- > 0;) v = v * s + c[m];
    for (const ExpTerm& g : t)
      v += std::exp(g.r * s) * (g.a * std::cos(g.w * s) + g.b * std::sin(g.w * s)) * std::pow(s, g.k);
    return v;
  }
  LD slope(LD s) const {
    LD v = 0;
    for (std::size_t m = c.size(); m-- > 1;) v = v * s + static_cast<LD>(m) * c[m];
    for (const ExpTerm& g : t) {
      const LD E = std::exp(g.r * s), cw = std::cos(g.w * s), sw = std::sin(g.w * s);
      if (g.k > 0) {
        v += E * g.a * (g.r * std::pow(s, g.k) + g.k * std::pow(s, g.k - 1));
        continue;
      }
      v += E * ((g.r * g.a + g.w * g.b) * cw + (g.r * g.b - g.w * g.a) * sw);
    }
    return v;
  }
  LD magnitude(LD s) const {
    LD v = 0;
    for (std::size_t m = c.size(); m-- > 0;) v = v * s + std::fabs(static_cast<LD>(c[m]));
    for (const ExpTerm& g : t)
      v += std::exp(g.r * s) * std::hypot(static_cast<LD>(g.a), static_cast<LD>(g.b)) * std::pow(s, g.k);
    return v;
  }
  // At s in one pass: f, the magnitudes, and the terms' bound on |f''| from s on (they decay;
  // one decayed past e^-80 is left out of the curvature, whose use has a margin far larger).
  void sample(LD s, LD& v, LD& mag, LD& tcurv) const {
    v = mag = tcurv = 0;
    for (std::size_t m = c.size(); m-- > 0;) {
      v = v * s + c[m];
      mag = mag * s + std::fabs(static_cast<LD>(c[m]));
    }
    for (const ExpTerm& g : t) {
      const LD rho = std::hypot(static_cast<LD>(g.a), static_cast<LD>(g.b));
      if (g.r * s < -80) {  // below 2e-35 rho: counted in the magnitudes, not evaluated
        mag += 2e-35L * rho;
        continue;
      }
      const LD E = std::exp(g.r * s);
      if (g.k > 0) {  // |g''| <= |a| e^{r s} (|r| + k)^2 on s <= 1
        v += E * g.a * std::pow(s, g.k);
        mag += E * rho * std::pow(s, g.k);
        tcurv += E * rho * (std::fabs(static_cast<LD>(g.r)) + g.k) * (std::fabs(static_cast<LD>(g.r)) + g.k);
        continue;
      }
      v += E * (g.w == 0 ? g.a : g.a * std::cos(g.w * s) + g.b * std::sin(g.w * s));
      mag += E * rho;
      tcurv += E * rho * (static_cast<LD>(g.r) * g.r + static_cast<LD>(g.w) * g.w);
    }
  }
  // sup |p''| on [0, s].
  LD pcurv(LD s) const {
    LD v = 0;
    for (std::size_t m = c.size(); m-- > 2;)
      v = v * s + static_cast<LD>(m) * static_cast<LD>(m - 1) * std::fabs(static_cast<LD>(c[m]));
    return v;
  }
  // The fastest rate |r + i w| among the terms that still matter at s (for the step only: the
  // curvature bound counts all of them).
  LD rate(LD s) const {
    LD k = 0;
    for (const ExpTerm& g : t)
      if (g.r * s > -40) k = std::max(k, std::hypot(static_cast<LD>(g.r), static_cast<LD>(g.w)));
    return k;
  }
  bool engine(double T, double r, double& root) const {
    return first_nonpositive(c.data(), static_cast<int>(c.size()) - 1, Enclosure{r, 0.0, 0.0}, t.data(),
                             static_cast<int>(t.size()), T, root);
  }
};

// Zero of f in [lo, hi] where f(lo) > 0 >= f(hi), by bisection in long double.
LD bisect(const Mixed& f, LD lo, LD hi) {
  for (int it = 0; it < 200 && hi - lo > 1e-21L * hi; ++it) {
    const LD mid = 0.5L * (lo + hi);
    (f.value(mid) > 0 ? lo : hi) = mid;
  }
  return 0.5L * (lo + hi);
}

// What dense sampling says about f on [0, T]: steps of at most T / 5000 and a tenth of the
// fastest live term's decay time or period over 2 pi, so that between samples f cannot stray from
// the chord by more than (h^2 / 8) sup |f''|, which each segment records.
struct Scan {
  bool crossed = false;  // a sample with f <= 0 was found
  LD lo = 0, hi = 0;     // the first sign change: f(lo) > 0 >= f(hi)
  LD clearly_below = -1; // the first sample with f clearly below zero (-1: none)
  bool clearly_positive = true;  // f > 0 proven between all samples before `hi` (or on [0, T])
};

Scan scan(const Mixed& f, double T) {
  Scan r;
  const LD eps = std::numeric_limits<double>::epsilon();
  LD s = 0, v, mag, tcurv;
  f.sample(0, v, mag, tcurv);
  while (s < T) {
    const LD k = f.rate(s);
    LD h = static_cast<LD>(T) / 5000;
    if (k > 0) h = std::min(h, 0.1L / k);
    const LD s2 = std::min(s + h, static_cast<LD>(T));
    LD v2, mag2, tcurv2;
    f.sample(s2, v2, mag2, tcurv2);
    if (!r.crossed && v2 <= 0) {
      r.crossed = true;
      r.lo = s;
      r.hi = s2;
    } else if (!r.crossed && std::min(v, v2) <= (s2 - s) * (s2 - s) / 8 * (f.pcurv(s2) + tcurv) + 64 * eps * mag2) {
      r.clearly_positive = false;
    }
    if (r.crossed && v2 < -1e-9L * mag2) {
      r.clearly_below = s2;
      break;
    }
    s = s2;
    v = v2;
    tcurv = tcurv2;
  }
  return r;
}

// A zero reported by the engine must be one: f within rounding of zero or below there.
::testing::AssertionResult genuine(const Mixed& f, double root) {
  const LD eps = std::numeric_limits<double>::epsilon();
  const LD tol = 64 * eps * f.magnitude(root) + 8 * eps * root * std::fabs(f.slope(root));
  const LD v = f.value(root);
  if (v <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "f(" << root << ") = " << static_cast<double>(v) << " > " << static_cast<double>(tol);
}

// What a random case showed, over a test's cases.
struct Tally {
  int cross = 0;       // crossings (a sample clearly below zero)
  int agree = 0;       // of them, clear enough to hold the zero to 1e-12
  int clear_none = 0;  // f provably positive on the whole interval
};

// The engine against the scan on one case: a zero no later than the first sample clearly below
// zero, the reference's zero to 1e-12 where the crossing is clear, no zero where f is provably
// positive between the samples, and every reported zero a genuine one.
void check_against_scan(const Mixed& f, double T, Tally& tally) {
  double root = -1;
  const bool found = f.engine(T, 0.0, root);
  const Scan sc = scan(f, T);
  if (found) {
    EXPECT_GT(root, 0.0);
    EXPECT_LE(root, T);
    EXPECT_TRUE(genuine(f, root));
  }
  if (sc.clearly_below >= 0) {
    ++tally.cross;
    ASSERT_TRUE(found);
    EXPECT_LE(root, static_cast<double>(sc.clearly_below));  // no zero skipped
    const LD ref = bisect(f, sc.lo, sc.hi);
    const LD eps = std::numeric_limits<double>::epsilon();
    // Clear: f provably positive before the bracket, and a slope that fixes the zero to
    // 1e-13 relative against rounding of 64 ulp of the magnitudes.
    if (sc.clearly_positive && 64 * eps * f.magnitude(ref) <= 1e-13L * ref * std::fabs(f.slope(ref))) {
      ++tally.agree;
      EXPECT_NEAR(root, static_cast<double>(ref), 1e-12 * static_cast<double>(ref));
    }
  } else if (!sc.crossed && sc.clearly_positive) {
    ++tally.clear_none;
    EXPECT_FALSE(found) << root;
  }
}

}  // namespace

TEST(RootsExp, SlowCrossingPastAFastPositiveTransient) {
  // 0.3 - 0.9 s + 0.5 e^{-1000 s}: the transient has decayed to e^{-333} by the zero, which is
  // 1/3 to double precision; near s = 0 the term only lifts f.
  const Mixed f{{0.3, -0.9}, {{-1000.0, 0.0, 0.5, 0.0}}};
  double root = 0;
  ASSERT_TRUE(f.engine(1.0, 0.0, root));
  EXPECT_NEAR(root, 1.0 / 3.0, 1e-15);
}

TEST(RootsExp, TransientKeepsFPositiveWhereThePolynomialDips) {
  // p = 1e4 (s - 0.001)(s - 0.003) is negative on (0.001, 0.003), down to -0.01, where
  // 0.5 e^{-100 s} >= 0.37 holds f up: no zero on [0, 1].
  const Mixed f{{0.03, -40.0, 1e4}, {{-100.0, 0.0, 0.5, 0.0}}};
  double root = 0;
  EXPECT_FALSE(f.engine(1.0, 0.0, root)) << root;
  // With the term decaying a hundred times faster it no longer covers the dip.
  const Mixed g{{0.03, -40.0, 1e4}, {{-1e4, 0.0, 0.5, 0.0}}};
  ASSERT_TRUE(g.engine(1.0, 0.0, root));
  const Scan sc = scan(g, 1.0);
  ASSERT_TRUE(sc.crossed);
  EXPECT_NEAR(root, static_cast<double>(bisect(g, sc.lo, sc.hi)), 1e-15);
}

TEST(RootsExp, BriefDipInsideTheTransientIsTheFirstZero) {
  // 0.2 + s - 2 s^2 - 0.5 (e^{-2000 s} - e^{-20000 s}): the difference of the two modes rises
  // to 0.35 near s = 1.3e-4 and is gone by s = 0.01, so f is negative only on a window of
  // about 1e-4 there, long before p's own zero near 0.65.
  const Mixed f{{0.2, 1.0, -2.0}, {{-2000.0, 0.0, -0.5, 0.0}, {-20000.0, 0.0, 0.5, 0.0}}};
  double root = 0;
  ASSERT_TRUE(f.engine(1.0, 0.0, root));
  const Scan sc = scan(f, 1.0);
  ASSERT_TRUE(sc.crossed);
  ASSERT_LT(sc.hi, 1e-3L);
  const double ref = static_cast<double>(bisect(f, sc.lo, sc.hi));
  EXPECT_NEAR(root, ref, 1e-15 * ref);
  // Narrower still: the dip of 0.2 + s - 0.36 (e^{-2e6 s} - e^{-2e7 s}) lasts about 1e-6.
  const Mixed g{{0.2, 1.0}, {{-2e6, 0.0, -0.36, 0.0}, {-2e7, 0.0, 0.36, 0.0}}};
  ASSERT_TRUE(g.engine(1.0, 0.0, root));
  const Scan sg = scan(g, 1.0);
  ASSERT_TRUE(sg.crossed);
  const double refg = static_cast<double>(bisect(g, sg.lo, sg.hi));
  EXPECT_LT(refg, 1e-6);
  EXPECT_NEAR(root, refg, 1e-14 * refg);
}

TEST(RootsExp, ShallowDipInsideAFastTransientIsFoundAndAClearedOneIsNot) {
  // q(s) = s - 0.36 (e^{-2e6 s} - e^{-2e7 s}) has its minimum near s = 1.3e-7; with the
  // constant set 1e-12 below or above that minimum, f dips by 1e-12 between a pair of zeros
  // 9e-13 apart (f'' = 1e13 there) or clears zero by 1e-12: far above rounding, far below
  // anything a coarse look at f would notice.
  const std::vector<ExpTerm> t{{-2e6, 0.0, -0.36, 0.0}, {-2e7, 0.0, 0.36, 0.0}};
  const Mixed q{{0.0, 1.0}, t};
  LD lo = 1e-8L, hi = 1e-6L;
  for (int it = 0; it < 300; ++it) {  // q is convex near its minimum: ternary search
    const LD m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
    (q.value(m1) < q.value(m2) ? hi : lo) = (q.value(m1) < q.value(m2) ? m2 : m1);
  }
  const LD smin = 0.5L * (lo + hi), qmin = q.value(smin);
  const Mixed dip{{static_cast<double>(-qmin - 1e-12L), 1.0}, t};
  ASSERT_LT(dip.value(smin), -0.5e-12L);
  double root = 0;
  ASSERT_TRUE(dip.engine(1.0, 0.0, root));
  const LD ref = bisect(dip, smin - 1e-9L, smin);
  // The slope at the zero is about 4.5: rounding of 1e-16 in f moves it by 2e-17.
  EXPECT_NEAR(root, static_cast<double>(ref), 1e-16);
  EXPECT_LT(root, static_cast<double>(smin));
  const Mixed clear{{static_cast<double>(-qmin + 1e-12L), 1.0}, t};
  ASSERT_GT(clear.value(smin), 0.5e-12L);
  EXPECT_FALSE(clear.engine(1.0, 0.0, root)) << root;
}

TEST(RootsExp, OscillatingTermFirstCrossing) {
  // 0.2 - 0.2 s + 0.4 e^{-30 s} cos(200 s): the first trough (s = pi/200) reaches below zero.
  const Mixed f{{0.2, -0.2}, {{-30.0, 200.0, 0.4, 0.0}}};
  double root = 0;
  ASSERT_TRUE(f.engine(1.0, 0.0, root));
  const Scan sc = scan(f, 1.0);
  ASSERT_TRUE(sc.crossed);
  ASSERT_LT(sc.hi, 0.0157L);
  const double ref = static_cast<double>(bisect(f, sc.lo, sc.hi));
  EXPECT_NEAR(root, ref, 1e-15);
  // Shallower: f stays up through the first troughs and crosses at a later one, where the
  // decaying oscillation (phase-shifted by the sine part) meets the falling polynomial.
  const Mixed g{{0.25, -0.5}, {{-3.0, 40.0, 0.15, 0.1}}};
  ASSERT_TRUE(g.engine(1.0, 0.0, root));
  const Scan sg = scan(g, 1.0);
  ASSERT_TRUE(sg.crossed);
  ASSERT_GT(sg.lo, 0.1L);  // not in the first trough
  const double refg = static_cast<double>(bisect(g, sg.lo, sg.hi));
  EXPECT_NEAR(root, refg, 1e-15);
}

TEST(RootsExp, TangentialTouchByATransient) {
  // f = e^{-100 s} + 2 s + C has its minimum at s* = ln(50) / 100, where f(s*) = 0.02 + 2 s* + C.
  const LD sstar = std::log(50.0L) / 100;
  const double C = static_cast<double>(-(0.02L + 2 * sstar));
  const Mixed touch{{C, 2.0}, {{-100.0, 0.0, 1.0, 0.0}}};
  ASSERT_LT(std::fabs(touch.value(sstar)), 1e-16L);
  double root = 0;
  // Touching within an enclosure of 1e-10 is a zero: f'' = 200 there, so anywhere within
  // sqrt(2e-10 / 200) = 1e-6 of s* qualifies.
  ASSERT_TRUE(touch.engine(1.0, 1e-10, root));
  EXPECT_NEAR(root, static_cast<double>(sstar), 1.1e-6);
  // Staying 1e-8 above, outside the enclosure: not a zero.
  const Mixed above{{C + 1e-8, 2.0}, {{-100.0, 0.0, 1.0, 0.0}}};
  EXPECT_FALSE(above.engine(1.0, 1e-10, root)) << root;
  // The same for an oscillating transient: 0.05 + 0.1 s + e^{-10 s} (0.2 cos(60 s)) - m with m
  // its minimum over [0, 1] found by the reference, touched and cleared.
  const Mixed base{{0.05, 0.1}, {{-10.0, 60.0, 0.2, 0.0}}};
  LD smin = 0, vmin = base.value(0);
  for (int i = 1; i <= 200000; ++i) {
    const LD s = i / 200000.0L;
    if (base.value(s) < vmin) vmin = base.value(s), smin = s;
  }
  {  // refine the minimum by ternary search on the grid's bracket around it
    LD lo = smin - 1e-5L, hi = smin + 1e-5L;
    for (int it = 0; it < 200; ++it) {
      const LD m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
      if (base.value(m1) < base.value(m2))
        hi = m2;
      else
        lo = m1;
    }
    smin = 0.5L * (lo + hi);
  }
  vmin = base.value(smin);
  const Mixed otouch{{static_cast<double>(0.05L - vmin), 0.1}, base.t};
  ASSERT_TRUE(otouch.engine(1.0, 1e-10, root));
  // As above: within an enclosure of 1e-10 anywhere within sqrt(2e-10 / f'') of the minimum
  // qualifies; f'' there (about 430) by a central difference of the reference.
  const LD hd = 1e-4L;
  const LD f2 = (base.value(smin + hd) - 2 * base.value(smin) + base.value(smin - hd)) / (hd * hd);
  ASSERT_GT(f2, 100.0L);
  EXPECT_NEAR(root, static_cast<double>(smin), static_cast<double>(1.1L * std::sqrt(2e-10L / f2)));
  EXPECT_TRUE(genuine(otouch, root) || std::fabs(otouch.value(root)) < 1e-10L);
  const Mixed oabove{{static_cast<double>(0.05L - vmin) + 1e-8, 0.1}, base.t};
  EXPECT_FALSE(oabove.engine(1.0, 1e-10, root)) << root;
}

TEST(RootsExp, NoTermsIsThePolynomialSearch) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ExpTerm unused{-5.0, 1.0, 1.0, 1.0};
  for (int k = 0; k < 200; ++k) {
    const int deg = 1 + k % 8;
    std::vector<double> c(static_cast<std::size_t>(deg + 1));
    for (double& x : c) x = u(rng);
    c[0] = std::fabs(c[0]) + 1e-3;
    const Enclosure e{1e-13 * (k % 3), (k % 2) ? 1e-15 : 0.0, c[0]};
    double r1 = -1, r2 = -2;
    const bool a = first_nonpositive(c.data(), deg, e, 1.0, r1);
    const bool b = first_nonpositive(c.data(), deg, e, &unused, 0, 1.0, r2);
    ASSERT_EQ(a, b) << k;
    if (a) {
      EXPECT_EQ(std::memcmp(&r1, &r2, sizeof r1), 0) << k << " " << r1 << " " << r2;
    }
  }
}

TEST(RootsExp, RandomAgainstDenseLongDoubleSearch) {
  // Random p of degree <= 6 plus 1 to 4 terms with rates log-uniform over six decades, half of
  // them oscillating, with f(0) > 0. Against the scan: a zero no later than the first sample
  // clearly below zero, the reference's zero to 1e-12 where the crossing is clear, no zero
  // where f is provably positive between the samples, and every reported zero a genuine one.
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
  Tally tally;
  for (int k = 0; k < 3000; ++k) {
    Mixed f;
    const int deg = 1 + static_cast<int>(rng() % 6);
    f.c.resize(static_cast<std::size_t>(deg + 1));
    for (int m = 1; m <= deg; ++m) f.c[static_cast<std::size_t>(m)] = 2.0 * u(rng);
    const int nt = 1 + static_cast<int>(rng() % 4);
    double sum_a = 0;
    for (int i = 0; i < nt; ++i) {
      ExpTerm g;
      g.r = -std::pow(10.0, 6.0 * u01(rng));
      if (rng() % 2) g.w = std::min(std::pow(10.0, 5.0 * u01(rng)), 30.0 * -g.r);  // keeps the scan affordable
      g.a = u(rng);
      g.b = g.w > 0 ? u(rng) : 0.0;
      sum_a += g.a;
      f.t.push_back(g);
    }
    f.c[0] = 0.02 + 0.5 * u01(rng) - std::min(0.0, sum_a + 0.5 * u(rng));
    if (f.value(0) <= 0.01L) f.c[0] += 0.02 - static_cast<double>(f.value(0));
    const double T = (k % 4 == 0) ? 0.3 + 0.7 * u01(rng) : 1.0;
    SCOPED_TRACE(::testing::Message() << "case " << k);
    check_against_scan(f, T, tally);
  }
  // The generator must produce all the kinds of cases in numbers.
  EXPECT_GT(tally.cross, 1000);
  EXPECT_GT(tally.agree, 800);
  EXPECT_GT(tally.clear_none, 800);
  std::printf("crossings %d (clear %d), provably none %d\n", tally.cross, tally.agree, tally.clear_none);
}

TEST(RootsExp, PowerTermDipIsFoundAndAShallowerOneIsNot) {
  // 0.15 + s + a s e^{-1000 s}: the term peaks at s = 1e-3 with a e^-1 / 1000, the shape of a
  // fast Jordan block's t e^{lambda t}. With a = -0.2e3 e it reaches -0.2 there and f dips
  // below zero before 1e-3; with a tenth of that it only bends f, which stays above 0.13.
  const double e1 = std::exp(1.0);
  const Mixed f{{0.15, 1.0}, {{-1000.0, 0.0, -0.2e3 * e1, 0.0, 1}}};
  double root = 0;
  ASSERT_TRUE(f.engine(1.0, 0.0, root));
  const Scan sc = scan(f, 1.0);
  ASSERT_TRUE(sc.crossed);
  ASSERT_LT(sc.hi, 1e-3L);
  const double ref = static_cast<double>(bisect(f, sc.lo, sc.hi));
  EXPECT_NEAR(root, ref, 1e-14 * ref);
  const Mixed g{{0.15, 1.0}, {{-1000.0, 0.0, -0.02e3 * e1, 0.0, 1}}};
  EXPECT_FALSE(g.engine(1.0, 0.0, root)) << root;
  // A rising power term cannot hide the later zero of a falling polynomial: 0.4 - s + the
  // bump 0.3 (1000 s)^2 e^{2 - 1000 s} / 4 gone by s = 0.05, zero at 0.4.
  const Mixed h{{0.4, -1.0}, {{-1000.0, 0.0, 0.3e6 * e1 * e1 / 4.0, 0.0, 2}}};
  ASSERT_TRUE(h.engine(1.0, 0.0, root));
  EXPECT_NEAR(root, 0.4, 1e-15);
}

TEST(RootsExp, RandomPowerTermsAgainstDenseLongDoubleSearch) {
  // As the random test above, with 1 or 2 groups e^{r s} sum_{j<=J} a_j s^j (J <= 6) of the
  // shape a fast 2x2 cluster gives in the block flow, e^{r s} (y0 cosh(sqrt(kappa) s) + y1
  // sinh(sqrt(kappa) s) / sqrt(kappa)) truncated: a_0 = y0, a_1 = y1 up to |r| (a Jordan
  // block's coupling is as fast as its pole), a_j = a_{j-2} kappa / (j (j - 1)), |kappa| <= 1;
  // rates over four decades, beside plain real and oscillating terms.
  std::mt19937_64 rng(20261220);
  std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
  Tally tally;
  for (int k = 0; k < 600; ++k) {
    Mixed f;
    const int deg = 1 + static_cast<int>(rng() % 4);
    f.c.resize(static_cast<std::size_t>(deg + 1));
    for (int m = 1; m <= deg; ++m) f.c[static_cast<std::size_t>(m)] = 2.0 * u(rng);
    const int ngroups = 1 + static_cast<int>(rng() % 2);
    for (int i = 0; i < ngroups; ++i) {
      const double r = -std::pow(10.0, 1.0 + 4.0 * u01(rng));
      const int J = 1 + static_cast<int>(rng() % 6);
      const double kappa = u(rng);
      std::vector<double> a{0.5 * u(rng), 0.5 * u(rng) * -r * u01(rng)};
      for (int j = 2; j <= J; ++j) a.push_back(a[static_cast<std::size_t>(j - 2)] * kappa / (j * (j - 1.0)));
      for (int j = 0; j <= J; ++j) f.t.push_back(ExpTerm{r, 0.0, a[static_cast<std::size_t>(j)], 0.0, j});
    }
    if (rng() % 2) {
      ExpTerm g{-std::pow(10.0, 4.0 * u01(rng)), 0.0, u(rng), 0.0, 0};
      if (rng() % 2) {
        g.w = std::min(std::pow(10.0, 3.0 * u01(rng)), 30.0 * -g.r);
        g.b = u(rng);
      }
      f.t.push_back(g);
    }
    f.c[0] = 0.02 + 0.5 * u01(rng);
    if (f.value(0) <= 0.01L) f.c[0] += 0.02 - static_cast<double>(f.value(0));
    const double T = (k % 4 == 0) ? 0.3 + 0.7 * u01(rng) : 1.0;
    SCOPED_TRACE(::testing::Message() << "case " << k);
    check_against_scan(f, T, tally);
  }
  EXPECT_GT(tally.cross, 220);
  EXPECT_GT(tally.agree, 90);
  EXPECT_GT(tally.clear_none, 110);
  std::printf("power terms: crossings %d (clear %d), provably none %d\n", tally.cross, tally.agree, tally.clear_none);
}
