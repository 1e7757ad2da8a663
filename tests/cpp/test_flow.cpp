// The flow's Taylor model against closed forms of the linear flow and the potentials.
#include "neurospike/flow.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

using namespace neurospike;

namespace {

constexpr long double kEpsForTest = 0x1p-52L;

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
  const auto f_owner = make_flow(s, FlowMethod::Taylor);
  Flow& f = *f_owner;  // the Taylor model itself, as in every test here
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
  const auto f_owner = make_flow(s, FlowMethod::Taylor);
  Flow& f = *f_owner;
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
  const auto f_owner = make_flow(s, FlowMethod::Taylor);
  Flow& f = *f_owner;
  double z[4] = {0.3, 2.0, 0.0, 0.0};
  std::int8_t sign[1] = {1};
  const double t = 5.0;
  f.propagate(z, sign, t);
  EXPECT_NEAR(z[0], std::exp(-0.7 * t) * (0.3 + t * 2.0), 1e-15);
  EXPECT_NEAR(z[1], std::exp(-0.7 * t) * 2.0, 1e-15);
}

TEST(Flow, TailBoundIsTiny) {
  System s = scalar_system(1.0, 0.5);
  const auto f_owner = make_flow(s, FlowMethod::Taylor);
  Flow& f = *f_owner;
  double z[3] = {20.0, 0.0, 0.0};
  f.expand_outputs(z, f.max_step(), false);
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
  const auto f_owner = make_flow(s, FlowMethod::Taylor);
  Flow& f = *f_owner;
  double z[4] = {0.0, -1.0, 0.0, 0.0};
  f.expand_outputs(z, 0.1, false);
  EXPECT_EQ(f.signs()[0], -1);
  EXPECT_EQ(f.zero_order(0), 1);
}

TEST(Flow, FusedSmallSystemKernelMatchesTheGeneralPathBitForBit) {
  // Signal-free plants of 1 to 4 states with 1 or 2 pairs take a fused kernel (two-lane for an
  // even number of states); the same plant with an identically zero disturbance takes the
  // general path. The kernel is meant to do the very same operations, so every coefficient
  // must agree exactly, not just to rounding. Two pairs may also share one output.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int compared = 0;
  for (int n = 1; n <= 4; ++n) {
    for (int K = 1; K <= 3; ++K) {  // K = 3: two pairs on output 0
      for (int trial = 0; trial < 5; ++trial) {
        const int npairs = (K == 3) ? 2 : K;
        System fast;
        fast.A = Eigen::MatrixXd::NullaryExpr(n, n, [&]() { return u(rng); });
        fast.B = Eigen::MatrixXd::NullaryExpr(n, npairs, [&]() { return u(rng); });
        fast.C = Eigen::MatrixXd::NullaryExpr(npairs, n, [&]() { return u(rng); });
        for (int k = 0; k < npairs; ++k) {
          NeuronPair p;
          p.alpha[0] = p.alpha[1] = 0.1;
          p.mu[0] = 0.5 + 0.5 * u(rng);
          p.mu[1] = 0.5 + 0.5 * u(rng);
          p.delta[0] = p.delta[1] = 1.0;
          p.output = (K == 3) ? 0 : k;
          p.input = k;
          fast.pairs.push_back(p);
        }
        System general = fast;
        general.E = Eigen::MatrixXd::Zero(n, 1);
        general.disturbance.times = Eigen::VectorXd::Zero(1);
        general.disturbance.values = Eigen::MatrixXd::Zero(1, 1);
        ASSERT_NO_THROW(fast.validate());
        ASSERT_NO_THROW(general.validate());
        const auto ff_owner = make_flow(fast, FlowMethod::Taylor), fg_owner = make_flow(general, FlowMethod::Taylor);
        Flow &ff = *ff_owner, &fg = *fg_owner;
        const Eigen::Index dim = n + 2 * npairs;
        ASSERT_EQ(fg.dim(), dim + 1);
        std::vector<double> zf(static_cast<std::size_t>(dim)), zg(static_cast<std::size_t>(dim + 1), 0.0);
        for (Eigen::Index i = 0; i < dim; ++i) {
          zf[static_cast<std::size_t>(i)] = (i < n) ? u(rng) : 0.5 * (1.0 + u(rng));
          zg[static_cast<std::size_t>(i)] = zf[static_cast<std::size_t>(i)];
        }
        const double h = 0.9 * std::min(ff.max_step(), fg.max_step());
        ff.expand_outputs(zf.data(), h, false);
        fg.expand_outputs(zg.data(), h, false);
        const int nw = static_cast<int>(ff.watched().size());
        for (int w = 0; w < nw; ++w) ASSERT_EQ(ff.signs()[w], fg.signs()[w]);
        ff.expand_potentials(ff.signs());
        fg.expand_potentials(fg.signs());
        ASSERT_EQ(ff.order(), fg.order()) << "n = " << n << ", K = " << K;
        for (int m = 0; m <= ff.order(); ++m) {
          for (Eigen::Index i = 0; i < dim; ++i)
            ASSERT_EQ(ff.coeff(m)[i], fg.coeff(m)[i]) << "n = " << n << ", K = " << K << ", m = " << m;
          for (int w = 0; w < nw; ++w) ASSERT_EQ(ff.output_coeff(w)[m], fg.output_coeff(w)[m]);
        }
        // evaluate() (register kernels for small dimensions) is Horner's rule, bit for bit,
        // brought back from the balanced coordinates by an exact power of two.
        for (double tau : {0.0, 0.37, 1.0}) {
          std::vector<double> z(static_cast<std::size_t>(dim));
          ff.evaluate(tau, z.data());
          for (Eigen::Index i = 0; i < dim; ++i) {
            double v = ff.coeff(ff.order())[i];
            for (int m = ff.order() - 1; m >= 0; --m) v = v * tau + ff.coeff(m)[i];
            ASSERT_EQ(z[static_cast<std::size_t>(i)], ff.scale(i) * v) << "n = " << n << ", tau = " << tau;
          }
        }
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 60);
}

TEST(Flow, GeneralKernelMatchesALongDoubleRecurrence) {
  // Plants of more than 4 states expand x and the watched outputs by matrix-vector products
  // (blocked sums, another order of additions than the scalar loop). Every coefficient of x
  // and y must agree with K_m = (h A) K_{m-1} / m computed in long double, to the rounding of
  // the magnitudes summed (|A|^m |x| h^m / m!, relative n m eps at most); also with a
  // disturbance (the affine terms).
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n : {5, 8, 17, 40, 64}) {
    for (int with_signal = 0; with_signal < 2; ++with_signal) {
      System s;
      s.A = Eigen::MatrixXd::NullaryExpr(n, n, [&]() { return u(rng); }) / std::sqrt(double(n));
      s.B = Eigen::MatrixXd::NullaryExpr(n, 1, [&]() { return u(rng); });
      s.C = Eigen::MatrixXd::NullaryExpr(1, n, [&]() { return u(rng); });
      NeuronPair p;
      p.alpha[0] = p.alpha[1] = 0.1;
      p.mu[0] = p.mu[1] = 0.5;
      p.delta[0] = p.delta[1] = 1.0;
      s.pairs.push_back(p);
      if (with_signal) {
        s.E = Eigen::MatrixXd::Zero(n, 1);
        s.E(0, 0) = 1.0;
        s.disturbance.times = Eigen::VectorXd::Zero(1);
        s.disturbance.values = Eigen::MatrixXd::Constant(1, 1, 0.3);
      }
      ASSERT_NO_THROW(s.validate());
      const auto f_owner = make_flow(s, FlowMethod::Taylor);
      Flow& f = *f_owner;
      std::vector<double> z(static_cast<std::size_t>(f.dim()), 0.0);
      for (int i = 0; i < n; ++i) z[static_cast<std::size_t>(i)] = u(rng);
      const double h = 0.9 * f.max_step();
      f.expand_outputs(z.data(), h, false);
      f.expand_potentials(f.signs());
      ASSERT_TRUE(f.refine());
      // Long-double recurrence of x (the disturbance enters as E v0 at order 1) and of |.|.
      std::vector<long double> k(z.begin(), z.begin() + n), mag(static_cast<std::size_t>(n));
      for (int i = 0; i < n; ++i) mag[static_cast<std::size_t>(i)] = std::abs((long double)z[static_cast<std::size_t>(i)]);
      for (int m = 1; m <= f.order(); ++m) {
        std::vector<long double> next(static_cast<std::size_t>(n), 0.0L), nmag(static_cast<std::size_t>(n), 0.0L);
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j < n; ++j) {
            next[static_cast<std::size_t>(i)] += (long double)s.A(i, j) * k[static_cast<std::size_t>(j)];
            nmag[static_cast<std::size_t>(i)] += std::abs((long double)s.A(i, j)) * mag[static_cast<std::size_t>(j)];
          }
          if (with_signal && m == 1 && i == 0) {
            next[0] += 0.3L;
            nmag[0] += 0.3L;
          }
          next[static_cast<std::size_t>(i)] *= (long double)h / m;
          nmag[static_cast<std::size_t>(i)] *= (long double)h / m;
        }
        k = next;
        mag = nmag;
        long double y = 0.0L, ymag = 0.0L;
        for (int i = 0; i < n; ++i) {
          // In the caller's coordinates (the balancing scale is an exact power of two).
          const long double xi = (long double)f.coeff(m)[i] * (long double)f.scale(i);
          const long double err = std::abs(xi - k[static_cast<std::size_t>(i)]);
          ASSERT_LE(err, 4.0L * n * m * kEpsForTest * mag[static_cast<std::size_t>(i)] + 1e-300L)
              << "n = " << n << ", m = " << m << ", i = " << i;
          y += (long double)s.C(0, i) * k[static_cast<std::size_t>(i)];
          ymag += std::abs((long double)s.C(0, i)) * mag[static_cast<std::size_t>(i)];
        }
        ASSERT_LE(std::abs((long double)f.output_coeff(0)[m] - y), 4.0L * n * (m + 1) * kEpsForTest * ymag + 1e-300L)
            << "n = " << n << ", m = " << m;
      }
    }
  }
}

TEST(Flow, UnrolledOutputsMatchLongDouble) {
  // outputs() takes unrolled rows for 1 to 4 states (tree-ordered sums) and a loop beyond:
  // every path within 4 ulp of sum |C_oj x_j| of the long-double value, signals included.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 1; n <= 7; ++n) {
    for (int signals = 0; signals <= 1; ++signals) {
      System s;
      s.A = Eigen::MatrixXd::NullaryExpr(n, n, [&]() { return u(rng); });
      s.B = Eigen::MatrixXd::NullaryExpr(n, 1, [&]() { return u(rng); });
      s.C = Eigen::MatrixXd::NullaryExpr(3, n, [&]() { return u(rng); });
      NeuronPair p;
      s.pairs = {p};
      if (signals) {
        s.noise.times = Eigen::VectorXd::LinSpaced(2, 0.0, 1.0);
        s.noise.values = Eigen::MatrixXd::NullaryExpr(2, 3, [&]() { return u(rng); });
      }
      ASSERT_NO_THROW(s.validate());
      const auto f_owner = make_flow(s, FlowMethod::Taylor);
      Flow& f = *f_owner;
      std::vector<double> z(static_cast<std::size_t>(f.dim()), 0.0), y(3);
      for (int i = 0; i < n; ++i) z[static_cast<std::size_t>(i)] = 1e3 * u(rng);
      f.outputs(z.data(), y.data());
      for (int o = 0; o < 3; ++o) {
        long double exact = 0, mag = 0;
        for (int j = 0; j < n; ++j) {
          exact += static_cast<long double>(s.C(o, j)) * z[static_cast<std::size_t>(j)];
          mag += std::fabs(static_cast<long double>(s.C(o, j)) * z[static_cast<std::size_t>(j)]);
        }
        if (signals) {
          exact += s.noise.values(0, o);  // the piece at t = 0, c = 0
          mag += std::fabs(s.noise.values(0, o));
        }
        EXPECT_LE(std::fabs(y[static_cast<std::size_t>(o)] - static_cast<double>(exact)),
                  4 * std::numeric_limits<double>::epsilon() * static_cast<double>(mag))
            << "n = " << n << ", output " << o;
      }
    }
  }
}

// The METHODS table: every method a user can force has one row, named as its enum value, and
// makes a flow that says it is that method, with the layout every method shares.
TEST(Flow, EveryMethodOfTheTableMakesItsFlow) {
  System s;
  s.A = (Eigen::MatrixXd(2, 2) << -1.0, 0.5, 0.0, -3.0).finished();
  s.B = Eigen::MatrixXd::Ones(2, 1);
  s.C = Eigen::MatrixXd::Ones(1, 2);
  NeuronPair p;
  p.alpha[0] = p.alpha[1] = 0.2;
  p.mu[0] = p.mu[1] = 0.5;
  p.delta[0] = p.delta[1] = 0.05;
  s.pairs = {p};
  ASSERT_EQ(flow_methods().size(), 3u);
  int expected = 1;
  for (const FlowMethodInfo& info : flow_methods()) {
    EXPECT_EQ(static_cast<int>(info.method), expected++);
    EXPECT_STREQ(info.name, to_string(info.method));
    Refusal why;
    const std::unique_ptr<Flow> f = info.make(s, why);
    ASSERT_TRUE(f) << info.name << ": " << why.detail;
    EXPECT_EQ(f->method(), info.method);
    EXPECT_EQ(f->dim(), augmented_dim(s));
    EXPECT_EQ(f->watched(), watched_outputs(s));
    EXPECT_EQ(make_flow(s, info.method)->method(), info.method);
  }
}

TEST(Flow, ComponentBoundsCoverEveryStateComponent) {
  // The turning-point search skips a state whose bound from component_bounds is at most the
  // maximum already known; a bound below a value state_component returns would lose that
  // maximum. Random 12-state plants with an unstable mode (the modal bound's growth
  // e^{Re lambda t}), on the Taylor flow's general path and on the modal flow.
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  int checked = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Index n = 12;
    System s;
    s.A.resize(n, n);
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index j = 0; j < n; ++j) s.A(i, j) = g(rng) / std::sqrt(12.0);
    s.A.diagonal().array() += trial % 2 ? 0.8 : -1.2;
    s.B = Eigen::MatrixXd::Ones(n, 1);
    s.C = Eigen::MatrixXd::Ones(1, n);
    NeuronPair p;
    p.alpha[0] = p.alpha[1] = 0.2;
    p.mu[0] = p.mu[1] = 0.5;
    p.delta[0] = p.delta[1] = 1e9;
    s.pairs.push_back(p);
    for (FlowMethod m : {FlowMethod::Taylor, FlowMethod::Modal}) {
      const auto f = make_flow(s, m);
      std::vector<double> z(static_cast<std::size_t>(f->dim()), 0.0);
      for (Eigen::Index i = 0; i < n; ++i) z[static_cast<std::size_t>(i)] = g(rng);
      const double h = f->max_step();
      f->expand_outputs(z.data(), h, false);
      f->expand_potentials(f->signs());
      ASSERT_TRUE(f->refine());
      for (double tau_hi : {0.3, 1.0}) {
        std::vector<double> bound(static_cast<std::size_t>(n)), curvature(static_cast<std::size_t>(n));
        ASSERT_TRUE(f->component_bounds(tau_hi, bound.data(), curvature.data())) << static_cast<int>(m);
        std::vector<double> last_dx(static_cast<std::size_t>(n));
        for (int k = 0; k <= 64; ++k) {
          const double tau = tau_hi * k / 64.0;
          for (Eigen::Index i = 0; i < n; ++i) {
            const std::size_t ii = static_cast<std::size_t>(i);
            double x = 0.0, dx = 0.0;
            ASSERT_TRUE(f->state_component(tau, i, x, dx));
            ASSERT_LE(std::abs(x), bound[ii]) << trial << " " << tau << " " << i;
            // x' changes by at most sup |x''| times the time between two points
            if (k > 0) {
              ASSERT_LE(std::abs(dx - last_dx[ii]), curvature[ii] * h * tau_hi / 64.0 * (1 + 1e-9) + 1e-13)
                  << trial << " " << tau << " " << i;
            }
            last_dx[ii] = dx;
            ++checked;
          }
        }
      }
    }
  }
  EXPECT_EQ(checked, 20 * 2 * 2 * 65 * 12);
}
