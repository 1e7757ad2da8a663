// Provably safe location of the first zero of a Taylor polynomial with a known enclosure.
#pragma once

namespace neurospike {

// Largest Taylor order the engine uses; polynomials have at most kMaxOrder + 1 coefficients.
inline constexpr int kMaxOrder = 40;

// p(s) = sum_{m<=deg} c[m] s^m.
double horner(const double* c, int deg, double s);

// Coefficients d of s -> p(a + s), d and c may not alias.
void taylor_shift(const double* c, int deg, double a, double* d);

// Find the first s in (0, T] where the function f, known as f(s) = p(s) + e(s) with
// |e(s)| <= r, can be <= 0. Requires p(0) > r (f is positive at 0).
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
bool first_nonpositive(const double* c, int deg, double r, double T, double& root);

}  // namespace neurospike
