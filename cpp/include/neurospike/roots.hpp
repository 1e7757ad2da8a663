// Provably safe location of the first zero of a Taylor polynomial with a known enclosure.
#pragma once

namespace neurospike {

// Largest Taylor order the engine uses; polynomials have at most kMaxOrder + 1 coefficients.
inline constexpr int kMaxOrder = 40;

// p(s) = sum_{m<=deg} c[m] s^m.
double horner(const double* c, int deg, double s);

// p(s), p'(s) and p''(s) by power sums in two lanes (the polish's evaluation; see roots.cpp):
// each within a few ulp of the corresponding sum of |terms|.
void eval3(const double* c, int deg, double s, double& v, double& dv, double& d2v);

// Coefficients d of s -> p(a + s), d and c may not alias.
void taylor_shift(const double* c, int deg, double a, double* d);

// What is known of the error e(s) = f(s) - p(s) of a polynomial model p of a function f:
//   |e(s)| <= fixed + rel * (q0 + sum_{m>=1} |c_m| s^m)   for s >= 0.
// `fixed` is a truncation bound; the `rel` part is rounding relative to the magnitudes summed
// to form p(s) (q0 those of the constant term), so that it is small where p is formed from
// small terms (a potential just after its reset) however large the coefficients over the
// whole step are.
struct Enclosure {
  double fixed = 0.0;
  double rel = 0.0;
  double q0 = 0.0;
};

// Find the first s in (0, T] where the function f, known as f(s) = p(s) + e(s) with e
// enclosed as above, can be <= 0. Requires p(0) > e's bound at 0 (f is positive at 0).
//
// Safety: an interval [a, b] is discarded only when a rigorous lower bound of p on it,
// from the Taylor expansion about a (p(a) + min(0, p'(a) w) - sum_{m>=2} |d_m| w^m),
// exceeds r plus the rounding of that bound; otherwise it is halved, left half first, so
// the first zero is never skipped, however close two zeros are or however tangentially f
// approaches zero. Once f is provably decreasing on an interval with a sign change, the zero
// is polished by safeguarded Halley iteration to machine precision. Where halving reaches
// rounding resolution without deciding, a value within the enclosure counts as a zero: a function
// that touches zero exactly is a zero, one that stays above the enclosure is not.
//
// Returns true and the zero in `root`, or false when f is provably positive on (0, T].
bool first_nonpositive(const double* c, int deg, const Enclosure& e, double T, double& root);
// The same with a constant enclosure |e(s)| <= r.
inline bool first_nonpositive(const double* c, int deg, double r, double T, double& root) {
  return first_nonpositive(c, deg, Enclosure{r, 0.0, 0.0}, T, root);
}

// A decaying term e^{r s} (a cos(w s) + b sin(w s)) of an event function, r <= 0, w >= 0;
// a real one (w == 0) may carry a power of s, a s^k e^{r s}: the closed form of a fast Jordan
// block or cluster of close real eigenvalues, e^{r s} times a polynomial, is a sum of them.
struct ExpTerm {
  double r = 0.0, w = 0.0, a = 0.0, b = 0.0;
  int k = 0;  // the power of s (w == 0 only)
};

// first_nonpositive for f(s) = p(s) + sum of the terms, with p's error enclosed by e as before;
// the rounding of the terms' own evaluation is accounted for inside. nterms == 0 gives exactly
// the polynomial version's result.
//
// The terms are the fast modes of a stiff flow, so the search keeps the same promise: on
// [a, b] each term is bounded rigorously (a real one, w == 0, is monotone, so its range is
// that of its end values, and with a power s^k it has one extremum, at k / |r|, and its
// derivative two, at (k +- sqrt k) / |r|, taken when inside; an oscillating one by the better
// of |g| <= rho e^{r a} and its first- and second-order expansions about a), and likewise its
// derivative for the monotonicity tests. A term whose bound on [a, b] is below a share of the rounding of p
// there is counted as rounding instead of being evaluated, which after the first part of a
// step is the common case.
//
// Range: T <= 1 where a term has a power (s^k <= 1 there, which the bounds use), k <= kMaxOrder,
// |r|, w and the amplitudes at most 1e150 (the exact products r s, w s), |w| T below
// 1e11 (the terms to about an ulp), and |r|, w well below 1e20 / T: halving stops at
// 8 eps T 1e-6 near s = 0 as in the polynomial search, so a term must not change appreciably
// over that width.
bool first_nonpositive(const double* c, int deg, const Enclosure& e, const ExpTerm* terms, int nterms,
                       double T, double& root);

}  // namespace neurospike
