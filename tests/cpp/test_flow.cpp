// The flow's Taylor model against closed forms of the linear flow and the potentials.
#include "neurospike/flow.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace neurospike;

namespace {

System scalar_system(double a, double mu) {
  System s;
  s.A = Eigen::MatrixXd::Constant(1, 1, a);
  s.B = Eigen::MatrixXd::Constant(1, 1, 1.0);
  s.C = Eigen::MatrixXd::Constant(1, 1, 1.0);
  NeuronPair p;
  p.alpha[0] = p.alpha[1] = 0.5;
  p.mu[0] = p.mu[1] = mu;
  p.delta[0] = p.delta[1] = 0.1;
  s.pairs.push_back(p);
  return s;
}

}  // namespace

TEST(Flow, ScalarPotentialClosedForm) {
  // xi_1(t) = x0 (e^{a t} - e^{-mu t}) / (a + mu) while x > 0, xi_2 leaks.
  const double a = 1.0, mu = 0.5, x0 = 20.0;
  System s = scalar_system(a, mu);
  Flow f(s);
  double z[3] = {x0, 0.0, 0.07};
  std::int8_t sign[1] = {1};
  const double t = 0.9;
  f.propagate(z, sign, t);
  EXPECT_NEAR(z[0], x0 * std::exp(a * t), 1e-14 * x0 * std::exp(a * t));
  EXPECT_NEAR(z[1], x0 * (std::exp(a * t) - std::exp(-mu * t)) / (a + mu), 1e-13);
  EXPECT_NEAR(z[2], 0.07 * std::exp(-mu * t), 1e-16);
}

TEST(Flow, RotationIsExact) {
  System s = scalar_system(0.0, 0.0);
  s.A.resize(2, 2);
  s.A << 0.0, 3.0, -3.0, 0.0;
  s.B = Eigen::MatrixXd::Zero(2, 1);
  s.B(1, 0) = 1.0;
  s.C = Eigen::MatrixXd::Zero(1, 2);
  s.C(0, 0) = 1.0;
  Flow f(s);
  double z[4] = {1.0, 0.0, 0.0, 0.0};
  std::int8_t sign[1] = {1};
  f.propagate(z, sign, 0.3);  // y = cos(3t) > 0 on [0, 0.3]
  EXPECT_NEAR(z[0], std::cos(0.9), 1e-15);
  EXPECT_NEAR(z[1], -std::sin(0.9), 1e-15);
  EXPECT_NEAR(z[2], std::sin(0.9) / 3.0, 1e-15);  // integral of cos(3t), no leak
}

TEST(Flow, JordanBlockIsExact) {
  // A = [[l, 1], [0, l]]: x1(t) = e^{l t} (x1 + t x2), a defective matrix needs no eigenbasis.
  System s = scalar_system(0.0, 0.2);
  s.A.resize(2, 2);
  s.A << -0.7, 1.0, 0.0, -0.7;
  s.B = Eigen::MatrixXd::Ones(2, 1);
  s.C = Eigen::MatrixXd::Zero(1, 2);
  s.C(0, 0) = 1.0;
  Flow f(s);
  double z[4] = {0.3, 2.0, 0.0, 0.0};
  std::int8_t sign[1] = {1};
  const double t = 5.0;
  f.propagate(z, sign, t);
  EXPECT_NEAR(z[0], std::exp(-0.7 * t) * (0.3 + t * 2.0), 1e-15);
  EXPECT_NEAR(z[1], std::exp(-0.7 * t) * 2.0, 1e-15);
}

TEST(Flow, TailBoundIsTiny) {
  System s = scalar_system(1.0, 0.5);
  Flow f(s);
  double z[3] = {20.0, 0.0, 0.0};
  f.expand_outputs(z, f.max_step());
  std::int8_t sign[1] = {1};
  f.expand_potentials(sign);
  EXPECT_LT(f.tail(), 1e-15 * 20.0);
  EXPECT_GT(f.order(), 5);
}

TEST(Flow, OutputSignFromFirstSignificantDerivative) {
  // y(0) = 0 exactly with y'(0) < 0: the output is negative just after.
  System s = scalar_system(0.0, 0.0);
  s.A.resize(2, 2);
  s.A << 0.0, 1.0, -1.0, 0.0;
  s.B = Eigen::MatrixXd::Ones(2, 1);
  s.C = Eigen::MatrixXd::Zero(1, 2);
  s.C(0, 0) = 1.0;
  Flow f(s);
  double z[4] = {0.0, -1.0, 0.0, 0.0};
  f.expand_outputs(z, 0.1);
  EXPECT_EQ(f.signs()[0], -1);
  EXPECT_EQ(f.zero_order(0), 1);
}
