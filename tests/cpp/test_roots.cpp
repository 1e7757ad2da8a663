// The event search on polynomials with known zeros: first zero, close pairs, tangencies.
#include "neurospike/roots.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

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
