// The modal path: the basis (reconstruction, fast modes, refusals), its closed-form flow
// against the matrix exponential, and its runs against the Taylor path and closed forms.
#include "neurospike/modal.hpp"
#include "neurospike/simulator.hpp"

#include "flow_test_helpers.hpp"

#include <gtest/gtest.h>
#include <unsupported/Eigen/MatrixFunctions>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

using namespace neurospike;
using namespace neurospike::testing;

namespace {

Eigen::MatrixXd orthogonal(int n, std::mt19937& rng) {
  std::normal_distribution<double> g;
  Eigen::MatrixXd R(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) R(i, j) = g(rng);
  return Eigen::HouseholderQR<Eigen::MatrixXd>(R).householderQ();
}

// The block-diagonal D of the basis, rebuilt from its modes.
Eigen::MatrixXd modal_matrix(const ModalBasis& b, Eigen::Index n) {
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(n, n);
  for (const Mode& m : b.modes) {
    D(m.col, m.col) = m.lambda.real();
    if (m.pair) {
      // phi' = lambda phi with phi = f_a + i f_b: f_a' = a f_a + b f_b, b = -Im lambda.
      D(m.col + 1, m.col + 1) = m.lambda.real();
      D(m.col, m.col + 1) = -m.lambda.imag();
      D(m.col + 1, m.col) = m.lambda.imag();
    }
  }
  return D;
}

// A plant with eigenvalues lam in random orthogonal coordinates, collocated unit B, C = B^T.
System stiff_plant(const std::vector<double>& lam, unsigned seed, double mu = 0.5) {
  std::mt19937 rng(seed);
  const int n = static_cast<int>(lam.size());
  const Eigen::MatrixXd Q = orthogonal(n, rng);
  Eigen::VectorXd l(n);
  for (int i = 0; i < n; ++i) l[i] = lam[static_cast<std::size_t>(i)];
  System s;
  s.A = Q * l.asDiagonal() * Q.transpose();
  std::normal_distribution<double> g;
  s.B.resize(n, 1);
  for (int i = 0; i < n; ++i) s.B(i, 0) = g(rng);
  s.B /= s.B.norm();
  s.C = s.B.transpose();
  s.pairs = {pair(0.2, mu, 0.05)};
  return s;
}

System random_plant(int n, int pairs, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  System s;
  s.A.resize(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) s.A(i, j) = g(rng) / std::sqrt(static_cast<double>(n)) - (i == j ? 1.2 : 0.0);
  s.B.resize(n, pairs);
  s.C.resize(pairs, n);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < pairs; ++k) s.B(i, k) = g(rng) / std::sqrt(static_cast<double>(n));
  s.C = s.B.transpose();
  for (int k = 0; k < pairs; ++k) s.pairs.push_back(pair(0.2, 0.5, 0.01, k, k));
  return s;
}

}  // namespace

TEST(ModalBasis, ReconstructsAWithRealAndComplexModes) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  Eigen::MatrixXd A(7, 7);
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 7; ++j) A(i, j) = g(rng);
  ModalBasis b;
  ASSERT_TRUE(modal_basis(A, 0.0, b));
  int pairs = 0;
  for (const Mode& m : b.modes) pairs += m.pair;
  EXPECT_GE(pairs, 1);
  EXPECT_EQ(static_cast<int>(b.modes.size()) + pairs, 7);
  const Eigen::MatrixXd R = b.V * modal_matrix(b, 7) * b.Vinv - A;
  EXPECT_LE(R.cwiseAbs().maxCoeff(), 1e-13 * A.cwiseAbs().maxCoeff() * b.condition);
  EXPECT_LE(b.condition, kMaxModalCondition);
}

TEST(ModalBasis, MarksTheFastModes) {
  const System s = stiff_plant({1.0, -1.0, -1e3, -1e6}, 1);
  ModalBasis b;
  ASSERT_TRUE(modal_basis(s.A, 0.5, b));
  int fast = 0;
  for (const Mode& m : b.modes) {
    EXPECT_EQ(m.fast, m.lambda.real() < -10.0) << m.lambda;
    fast += m.fast;
  }
  EXPECT_EQ(fast, 2);
  EXPECT_NEAR(b.slow_rate, 1.0, 1e-9);
  // Equal fast eigenvalues: both fast, the leak alone sets the slow rate.
  ModalBasis d;
  ASSERT_TRUE(modal_basis(-1e6 * Eigen::MatrixXd::Identity(2, 2), 0.5, d));
  EXPECT_TRUE(d.modes[0].fast && d.modes[1].fast);
  EXPECT_EQ(d.slow_rate, 0.5);
  // A gap below kFastGap: nothing is fast.
  ModalBasis e;
  ASSERT_TRUE(modal_basis(stiff_plant({1.0, -1.0, -5.0}, 2).A, 0.5, e));
  for (const Mode& m : e.modes) EXPECT_FALSE(m.fast);
}

TEST(ModalBasis, RefusesDefectiveAndIllConditionedPlants) {
  ModalBasis b;
  EXPECT_FALSE(modal_basis((Eigen::MatrixXd(2, 2) << 0, 1, 0, 0).finished(), 0.0, b));    // double integrator
  EXPECT_FALSE(modal_basis((Eigen::MatrixXd(2, 2) << -1, 1, 0, -1).finished(), 0.0, b));  // Jordan block
  EXPECT_FALSE(modal_basis((Eigen::MatrixXd(2, 2) << -1, 1, 0, -1 - 1e-9).finished(), 0.0, b));
  EXPECT_TRUE(modal_basis(Eigen::MatrixXd::Zero(3, 3), 0.0, b));  // A = 0: any basis
}

TEST(ModalBasis, BalancingUndoesUnits) {
  // The same plant in mixed units (states times 1e6, 1, 1e-6, 1e3): its raw eigenvectors have
  // a condition number near 1e12, the balanced ones that of the plant.
  System s = stiff_plant({1.0, -1.0, -10.0, -100.0}, 4);
  const Eigen::Vector4d D(1e6, 1.0, 1e-6, 1e3);
  const Eigen::MatrixXd A = D.asDiagonal() * s.A * D.cwiseInverse().asDiagonal();
  ModalBasis b;
  ASSERT_TRUE(modal_basis(A, 0.5, b));
  EXPECT_LE(b.condition, 100.0);
  const Eigen::MatrixXd R = b.V * modal_matrix(b, 4) * b.Vinv - A;
  // Entry by entry in the balanced units, where every entry of A is of the plant's size.
  const Eigen::MatrixXd Rb = D.cwiseInverse().asDiagonal() * R * D.asDiagonal();
  EXPECT_LE(Rb.cwiseAbs().maxCoeff(), 1e-12 * s.A.cwiseAbs().maxCoeff());
}

TEST(ModalFlow, ClosedFormMatchesTheMatrixExponential) {
  // A lightly damped pair, a real mode and a fast one: x(t) from the modes against expm.
  Eigen::MatrixXd A(4, 4);
  A << -0.1, 2.0, 0.0, 0.3, -2.0, -0.1, 0.0, 0.0, 0.0, 0.5, -0.7, 0.0, 0.0, 0.0, 0.0, -2e4;
  const System s = watched_sum(A);
  const auto f_owner = make_flow(s, FlowMethod::Modal);
  Flow& f = *f_owner;
  ASSERT_TRUE(f.method() == FlowMethod::Modal);
  std::vector<double> z = {0.3, -1.2, 0.8, 2.0, 0.0, 0.0};
  const Eigen::Vector4d x0(z[0], z[1], z[2], z[3]);
  const double h = 0.7 * f.max_step();
  f.expand_outputs(z.data(), h, false);
  ASSERT_FALSE(f.shorter_step() < h);
  f.expand_potentials(f.signs());
  ASSERT_TRUE(f.refine());
  for (double tau : {0.0, 1e-6, 1e-3, 0.25, 1.0}) {
    std::vector<double> out(z.size());
    f.evaluate(tau, out.data());
    // In long double: the double-precision exponential of a matrix this stiff is itself off
    // by about 1e-13.
    using M4 = Eigen::Matrix<long double, 4, 4>;
    const Eigen::Matrix<long double, 4, 1> exact =
        (M4(A.cast<long double>()) * static_cast<long double>(h * tau)).exp() * x0.cast<long double>();
    for (int i = 0; i < 4; ++i)
      EXPECT_NEAR(out[static_cast<std::size_t>(i)], static_cast<double>(exact[i]), 1e-15 * x0.cwiseAbs().sum())
          << tau;
  }
}

TEST(ModalFlow, RunsAgreeWithTheTaylorPath) {
  // Different arithmetic, the same arc: spike for spike, to a small multiple of the
  // basis' condition number in ulps of the time scale.
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const System s = random_plant(10, 2, seed);
    const Eigen::VectorXd x0 = Eigen::VectorXd::Constant(10, 2.0);
    Simulator a(s, x0, Eigen::MatrixXd::Zero(2, 2), opts(4.0, FlowMethod::Taylor));
    Simulator b(s, x0, Eigen::MatrixXd::Zero(2, 2), opts(4.0, FlowMethod::Modal));
    a.advance_to(4.0);
    b.advance_to(4.0);
    ASSERT_TRUE(b.flow().method() == FlowMethod::Modal);
    ASSERT_GT(a.spikes().size(), 10u);
    // Chaotic arcs drift apart eventually; the first 30 spikes stay together.
    const std::size_t N = std::min<std::size_t>(30, a.spikes().size());
    ASSERT_GE(b.spikes().size(), N);
    for (std::size_t i = 0; i < N; ++i) {
      EXPECT_EQ(a.spikes().pair[i], b.spikes().pair[i]) << seed << " " << i;
      EXPECT_EQ(a.spikes().neuron[i], b.spikes().neuron[i]) << seed << " " << i;
      EXPECT_NEAR(a.spikes().time[i], b.spikes().time[i], 1e-11) << seed << " " << i;
    }
    // The modal step is set by the modes and leaks, not by ||M||_inf.
    EXPECT_GT(b.flow().max_step(), a.flow().max_step());
  }
}

TEST(ModalFlow, StiffFirstSpikesMatchTheirClosedForm) {
  // x' = diag(l1, l2) x, y = x1 + x2, mu = 0 (no leak): xi1(t) = sum_i x_i (e^{l_i t} - 1) / l_i
  // while y > 0. With l2 = -1e6 the Taylor path would take a million steps per unit time.
  for (double l2 : {-1e3, -1e6, -1e9}) {
    System s;
    s.A = (Eigen::MatrixXd(2, 2) << 0.5, 0.0, 0.0, l2).finished();
    s.B = (Eigen::MatrixXd(2, 1) << 1.0, 1.0).finished();
    s.C = (Eigen::MatrixXd(1, 2) << 1.0, 1.0).finished();
    s.pairs = {pair(0.5, 0.0, 0.3)};
    s.pairs[0].mu[0] = s.pairs[0].mu[1] = 0.0;
    const double x1 = 0.4, x2 = 3.0;
    Simulator sim(s, (Eigen::VectorXd(2) << x1, x2).finished(), Eigen::MatrixXd::Zero(1, 2),
                  opts(1.0, FlowMethod::Auto));
    ASSERT_TRUE(sim.flow().method() == FlowMethod::Modal) << l2;
    sim.advance_to(1.0);
    ASSERT_GE(sim.spikes().size(), 1u) << l2;
    const long double a = 0.5L, b = l2;
    auto xi = [&](long double t) {
      return x1 * std::expm1(a * t) / a + x2 * std::expm1(b * t) / b;
    };
    long double lo = 0.0L, hi = 1.0L;
    for (int it = 0; it < 200; ++it) {
      const long double mid = 0.5L * (lo + hi);
      (xi(mid) >= 0.3L ? hi : lo) = mid;
    }
    EXPECT_NEAR(sim.spikes().time[0], static_cast<double>(lo), 4e-16) << l2;
    EXPECT_LT(sim.steps(), 200) << l2;
  }
}

TEST(ModalFlow, ChunkedRunsAreBitIdentical) {
  for (const System& s : {stiff_plant({1.0, -1.0, -1e3, -1e6}, 1), random_plant(9, 1, 7)}) {
    const Eigen::Index n = s.nstates();
    const Eigen::VectorXd x0 = Eigen::VectorXd::Constant(n, 2.0);
    Simulator one(s, x0, Eigen::MatrixXd::Zero(s.npairs(), 2), opts(3.0, FlowMethod::Modal));
    one.advance_to(3.0);
    Simulator cut(s, x0, Eigen::MatrixXd::Zero(s.npairs(), 2), opts(3.0, FlowMethod::Modal));
    for (int c = 1; c <= 13; ++c) cut.advance_to(3.0 * c / 13);
    ASSERT_GT(one.spikes().size(), 5u);
    ASSERT_EQ(one.spikes().size(), cut.spikes().size());
    for (std::size_t i = 0; i < one.spikes().size(); ++i) EXPECT_EQ(one.spikes().time[i], cut.spikes().time[i]);
    EXPECT_EQ(one.state(), cut.state());
  }
}

TEST(ModalFlow, ModalIsRefusedWhereItDoesNotApply) {
  System jordan;
  jordan.A = (Eigen::MatrixXd(2, 2) << -1, 1, 0, -1).finished();
  jordan.B = Eigen::MatrixXd::Ones(2, 1);
  jordan.C = Eigen::MatrixXd::Ones(1, 2);
  jordan.pairs = {pair(0.1, 0.5, 0.1)};
  EXPECT_THROW(make_flow(jordan, FlowMethod::Modal), std::invalid_argument);
  // The refusal says why: a Jordan block is defective.
  try {
    make_flow(jordan, FlowMethod::Modal);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("(defective)"), std::string::npos) << e.what();
  }
  Refusal why;
  ModalBasis basis;
  EXPECT_FALSE(modal_decomposition(jordan.A, basis, &why));
  EXPECT_EQ(why.reason, RefusalReason::Defective) << why.detail;
  EXPECT_TRUE(why.inexact());
  // Auto says why it kept the Taylor flow; a forced method declines nothing.
  Refusal declined;
  EXPECT_EQ(make_flow(stiff_plant({1.0, -1.0, -2.0}, 3), FlowMethod::Auto, &declined)->method(), FlowMethod::Taylor);
  EXPECT_EQ(declined.reason, RefusalReason::NoFastModes) << declined.detail;
  EXPECT_EQ(make_flow(stiff_plant({1.0, -1.0, -2.0}, 3), FlowMethod::Modal, &declined)->method(), FlowMethod::Modal);
  EXPECT_FALSE(declined);
  EXPECT_FALSE(make_flow(jordan, FlowMethod::Auto)->method() == FlowMethod::Modal);
  // Signals force the modes; a stiff plant with them still takes the modal path.
  System signals = stiff_plant({1.0, -1e6}, 2);
  signals.E = Eigen::MatrixXd::Ones(2, 1);
  signals.disturbance.times = Eigen::VectorXd::Zero(1);
  signals.disturbance.values = Eigen::MatrixXd::Constant(1, 1, 0.3);
  EXPECT_TRUE(make_flow(signals, FlowMethod::Auto)->method() == FlowMethod::Modal);
  // Small plants without fast modes keep the Taylor path under Auto.
  EXPECT_FALSE(make_flow(stiff_plant({1.0, -1.0, -2.0}, 3), FlowMethod::Auto)->method() == FlowMethod::Modal);
  EXPECT_TRUE(make_flow(stiff_plant({1.0, -1.0, -1e3, -1e6}, 3), FlowMethod::Auto)->method() == FlowMethod::Modal);
  // Non-stiff plants take it from 32 states, where it costs half the Taylor path or less.
  EXPECT_FALSE(make_flow(random_plant(16, 1, 5), FlowMethod::Auto)->method() == FlowMethod::Modal);
  EXPECT_TRUE(make_flow(random_plant(32, 1, 5), FlowMethod::Auto)->method() == FlowMethod::Modal);
}

TEST(ModalFlow, StiffPlantsWithSignalsSpikeAsOnTheTaylorPath) {
  // Disturbance (through E = B and a second direction) and measurement noise, piecewise
  // linear: the modes' forced series, the fast modes' particular solutions and the noise in
  // the outputs, against the Taylor path's augmented system.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int compared = 0;
  for (int trial = 0; trial < 120; ++trial) {
    const int n = 2 + static_cast<int>(u(rng) * 3);
    std::vector<double> lam;
    lam.push_back(u(rng) < 0.5 ? 0.5 : -0.3);
    for (int i = 1; i < n; ++i) lam.push_back(-std::pow(10.0, 4.0 * u(rng)));
    System s = stiff_plant(lam, static_cast<unsigned>(300 + trial), 0.2 + u(rng));
    const int kind = trial % 3;  // disturbance, noise, both
    if (kind != 1) {
      s.E.resize(n, 2);
      s.E.col(0) = s.B.col(0);
      for (int i = 0; i < n; ++i) s.E(i, 1) = u(rng) - 0.5;
      s.disturbance = random_signal(rng, 2, 1 + static_cast<int>(u(rng) * 4), 1.0, 1.0);
    }
    if (kind != 0) s.noise = random_signal(rng, 1, 1 + static_cast<int>(u(rng) * 4), 1.0, 0.05);
    Eigen::VectorXd x0(n);
    for (int i = 0; i < n; ++i) x0[i] = 4.0 * u(rng) - 2.0;
    compared += static_cast<int>(expect_same_first_spikes(s, x0, trial, FlowMethod::Modal));
  }
  EXPECT_GT(compared, 500);
}

TEST(ModalFlow, RandomStiffPlantsSpikeAsOnTheTaylorPath) {
  // Two different computations of the same arcs: random plants of 2-4 states with eigenvalues
  // spread up to 1e4 (affordable on the Taylor path), one or two pairs, random parameters.
  // The same first 20 spikes, to 1e-11 of the horizon; a skipped or extra event would differ.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int compared = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int n = 2 + static_cast<int>(u(rng) * 3);
    std::vector<double> lam;
    lam.push_back(u(rng) < 0.5 ? 0.5 : -0.3);
    for (int i = 1; i < n; ++i) lam.push_back(-std::pow(10.0, 4.0 * u(rng)));
    System s = stiff_plant(lam, static_cast<unsigned>(100 + trial), 0.2 + u(rng));
    s.pairs[0].delta[0] = 0.02 + 0.1 * u(rng);
    s.pairs[0].delta[1] = 0.02 + 0.1 * u(rng);
    s.pairs[0].alpha[0] = 0.05 + 0.3 * u(rng);
    s.pairs[0].alpha[1] = 0.05 + 0.3 * u(rng);
    if (u(rng) < 0.3) s.pairs.push_back(s.pairs[0]);  // a twin pair: simultaneous spikes
    Eigen::VectorXd x0(n);
    for (int i = 0; i < n; ++i) x0[i] = 4.0 * u(rng) - 2.0;
    compared += static_cast<int>(expect_same_first_spikes(s, x0, trial, FlowMethod::Modal));
  }
  EXPECT_GT(compared, 1500);
}
