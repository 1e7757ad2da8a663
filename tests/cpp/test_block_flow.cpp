// The block path: its flow against the matrix exponential on a Jordan block behind fast real
// and complex poles, its runs against the Taylor path on defective, clustered and forced
// plants, chunked runs, and where Auto takes it.
#include "neurospike/decompositions.hpp"
#include "neurospike/simulator.hpp"

#include "flow_test_helpers.hpp"

#include <gtest/gtest.h>
#include <unsupported/Eigen/MatrixFunctions>

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

using namespace neurospike;
using namespace neurospike::testing;

namespace {

// Position, velocity and an actuator state behind the pole -pole: a Jordan block at 0.
System double_integrator(double pole) {
  System s;
  s.A = (Eigen::MatrixXd(3, 3) << 0, 1, 0, 0, 0, 1, 0, 0, -pole).finished();
  s.B = (Eigen::MatrixXd(3, 1) << 0, 0, pole).finished();
  s.C = (Eigen::MatrixXd(1, 3) << 1, 1, 0).finished();
  s.pairs = {pair(0.1, 0.5, 0.005)};
  return s;
}

// T in random orthogonal coordinates, B random unit, C = B^T.
System rotated(const Eigen::MatrixXd& T, std::mt19937& rng, double mu) {
  const Eigen::Index n = T.rows();
  std::normal_distribution<double> g;
  Eigen::MatrixXd R(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) R(i, j) = g(rng);
  const Eigen::MatrixXd Q = Eigen::HouseholderQR<Eigen::MatrixXd>(R).householderQ();
  System s;
  s.A = Q * T * Q.transpose();
  s.B.resize(n, 1);
  for (Eigen::Index i = 0; i < n; ++i) s.B(i, 0) = g(rng);
  s.B /= s.B.norm();
  s.C = s.B.transpose();
  s.pairs = {pair(0.2, mu, 0.05)};
  return s;
}

// A random plant outside the modal path: a Jordan block of size 2 or 3 (or two eigenvalues
// 1e-5 apart, coupled) at a slow eigenvalue, an optional slow complex pair, fast real poles
// up to 1e4 and an optional fast complex pair, strongly non-normal (so that the Taylor path
// can still be run to compare).
System defective_plant(std::mt19937& rng, double mu) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int jordan = 2 + static_cast<int>(u(rng) * 2);
  const bool pair_too = u(rng) < 0.5;
  const int fast = 1 + static_cast<int>(u(rng) * 2);
  const bool fast_pair = u(rng) < 0.5;
  const int n = jordan + (pair_too ? 2 : 0) + fast + (fast_pair ? 2 : 0);
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(n, n);
  const double lam = u(rng) < 0.5 ? 0.0 : -0.5 * u(rng);
  const bool cluster = u(rng) < 0.3;
  for (int i = 0; i < jordan; ++i) {
    T(i, i) = lam - (cluster ? 1e-5 * i : 0.0);
    if (i + 1 < jordan) T(i, i + 1) = 0.5 + u(rng);
  }
  int k = jordan;
  if (pair_too) {
    const double a = -0.2 * u(rng), b = 0.5 + 2.0 * u(rng);
    T(k, k) = T(k + 1, k + 1) = a;
    T(k, k + 1) = b;
    T(k + 1, k) = -b;
    k += 2;
  }
  for (int i = 0; i < fast; ++i, ++k) T(k, k) = -std::pow(10.0, 2.0 + 2.0 * u(rng));
  if (fast_pair) {
    // -a +- i sqrt(b c) with b / c up to 100: the pair's real basis is not orthogonal.
    const double a = std::pow(10.0, 2.0 + 1.5 * u(rng)), w = a * (0.2 + 3.0 * u(rng)), r = 1.0 + 9.0 * u(rng);
    T(k, k) = T(k + 1, k + 1) = -a;
    T(k, k + 1) = w * r;
    T(k + 1, k) = -w / r;
  }
  // Couplings from the slow part to the fast poles (upper triangle: same eigenvalues).
  for (int i = 0; i < jordan; ++i)
    for (int j = jordan; j < n; ++j) T(i, j) = u(rng) - 0.5;
  return rotated(T, rng, mu);
}

// The double integrator behind a double actuator pole at -pole: a fast Jordan block.
System fast_double_pole(double pole) {
  System s = double_integrator(1.0);
  s.A = (Eigen::MatrixXd(4, 4) << 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -pole, pole, 0, 0, 0, -pole).finished();
  s.B = (Eigen::MatrixXd(4, 1) << 0, 0, 0, pole).finished();
  s.C = (Eigen::MatrixXd(1, 4) << 1, 1, 0, 0).finished();
  return s;
}

}  // namespace

namespace {

// The double integrator behind k actuator poles in series at -pole (1 + spread j), j = 0 ..
// k - 1, coupled by `coupling` (unit DC gain): with spread 0 a fast k x k Jordan block; with
// a spread, k close poles that the strong coupling keeps in one cluster.
System fast_poles(double pole, int k, double spread = 0.0, double coupling = -1.0) {
  if (coupling < 0.0) coupling = pole;
  System s = double_integrator(1.0);
  const int n = 2 + k;
  s.A = Eigen::MatrixXd::Zero(n, n);
  s.A(0, 1) = s.A(1, 2) = 1.0;
  double gain = 1.0;
  for (int j = 0; j < k; ++j) {
    s.A(2 + j, 2 + j) = -pole * (1.0 + spread * j);
    gain *= pole * (1.0 + spread * j);
    if (j + 1 < k) {
      s.A(2 + j, 3 + j) = coupling;
      gain /= coupling;
    }
  }
  s.B = Eigen::MatrixXd::Zero(n, 1);
  s.B(n - 1, 0) = gain;
  s.C = Eigen::MatrixXd::Zero(1, n);
  s.C(0, 0) = s.C(0, 1) = 1.0;
  return s;
}

// The same spikes and final state as the Taylor path, in at most `per_spike` steps per spike
// and a twentieth of the Taylor path's steps.
void same_as_taylor_in_fewer_steps(const System& s, double per_spike, const std::string& what) {
  const Eigen::VectorXd x0 = Eigen::VectorXd::Unit(s.A.rows(), 0);
  Simulator a(s, x0, Eigen::MatrixXd::Zero(1, 2), opts(1.0, FlowMethod::Taylor));
  Simulator b(s, x0, Eigen::MatrixXd::Zero(1, 2), opts(1.0, FlowMethod::Auto));
  ASSERT_TRUE(b.flow().method() == FlowMethod::Block) << what;
  a.advance_to(1.0);
  b.advance_to(1.0);
  ASSERT_GE(a.spikes().size(), 6u);
  ASSERT_EQ(a.spikes().size(), b.spikes().size()) << what;
  for (std::size_t i = 0; i < a.spikes().size(); ++i) {
    EXPECT_EQ(a.spikes().neuron[i], b.spikes().neuron[i]) << what << " " << i;
    EXPECT_NEAR(a.spikes().time[i], b.spikes().time[i], 1e-11) << what << " " << i;
  }
  EXPECT_LE((a.state() - b.state()).cwiseAbs().maxCoeff(), 1e-10) << what;
  EXPECT_LT(b.steps() * 20, a.steps()) << what << ": " << b.steps() << " vs " << a.steps();
  EXPECT_LE(b.steps(), static_cast<long long>(per_spike * static_cast<double>(b.spikes().size()))) << what;
  std::printf("%s: %lld steps on the block path, %lld on the Taylor path, %zu spikes\n", what.c_str(), b.steps(),
              a.steps(), b.spikes().size());
}

}  // namespace

TEST(BlockFlow, FastJordanBlocksInClosedForm) {
  // A double, triple and quadruple pole at -1e4 and -1e5 (affordable on the Taylor path):
  // e^{mu t} times a polynomial at the step of the slow blocks, about 2.4 steps per spike as
  // behind one fast pole, instead of 1.4e3 and 1.4e4 on the Taylor path (folded once decayed,
  // the double pole took about 50).
  for (int k : {2, 3, 4})
    for (double pole : {1e4, 1e5})
      same_as_taylor_in_fewer_steps(fast_poles(pole, k), 4.0,
                                    std::to_string(k) + " poles at -" + std::to_string(static_cast<int>(pole)));
}

TEST(BlockFlow, SpreadFastClusterInClosedFormOnShortStepsFoldedOnLongOnes) {
  // Three poles -1e4, -1.01e4, -1.02e4 coupled by 1e6: one cluster whose spread and coupling
  // allow the closed form only on steps of about 1e-3, and which is folded once decayed on the
  // longer ones: about 23 steps per spike (the series alone: 860).
  same_as_taylor_in_fewer_steps(fast_poles(1e4, 3, 0.01, 1e6), 40.0, "spread cluster");
}

TEST(BlockFlow, FastClusterClosedFormMatchesTheMatrixExponential) {
  // The double integrator behind two poles 2e-5 apart at -2e4 (a 2x2 cluster, its eigenvectors
  // 1e-9 from parallel), or a double pole there, beside a slow real mode: the cluster is
  // e^{mu t} (cosh(eps t) + sinh(eps t) / eps N) f0 at the step of the slow blocks, with power
  // terms in the event functions.
  for (double sep : {2e-5, 0.0}) {
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(5, 5);
    A(0, 1) = 1.0;
    A(1, 2) = 1.0;
    A(2, 2) = -2e4;
    A(2, 3) = 2e4;
    A(3, 3) = -2e4 - sep;
    A(4, 4) = -0.7;
    A(0, 4) = 0.3;
    A(4, 3) = 2.0;
    const System s = watched_sum(A);
    const auto f_owner = make_flow(s, FlowMethod::Block);
    Flow& f = *f_owner;
    ASSERT_TRUE(f.method() == FlowMethod::Block);
    std::vector<double> z = {0.3, -1.2, 0.8, 2.0, 0.5, 0.0, 0.0};
    Eigen::Matrix<double, 5, 1> x0;
    for (int i = 0; i < 5; ++i) x0[i] = z[static_cast<std::size_t>(i)];
    EXPECT_GT(f.max_step(), 0.1) << sep;
    const double h = 0.7 * f.max_step();
    f.expand_outputs(z.data(), h, false);
    ASSERT_FALSE(f.shorter_step() < h) << sep;
    f.expand_potentials(f.signs());
    ASSERT_TRUE(f.refine());
    int terms = 0;
    double bound = 0.0;
    const ExpTerm* t = f.output_terms(0, terms, bound);
    ASSERT_GE(terms, 2) << sep;  // e^{mu s} (c0 + c1 s + ...)
    int powers = 0;
    for (int i = 0; i < terms; ++i) powers += t[i].k > 0;
    EXPECT_GE(powers, 1) << sep;
    for (double tau : {0.0, 1e-6, 1e-4, 1e-3, 0.25, 1.0}) {
      std::vector<double> out(z.size());
      f.evaluate(tau, out.data());
      using M5 = Eigen::Matrix<long double, 5, 5>;
      const Eigen::Matrix<long double, 5, 1> exact =
          (M5(A.cast<long double>()) * static_cast<long double>(h * tau)).exp() * x0.cast<long double>();
      for (int i = 0; i < 5; ++i)
        EXPECT_NEAR(out[static_cast<std::size_t>(i)], static_cast<double>(exact[i]), 1e-15 * x0.cwiseAbs().sum())
            << sep << " " << tau << " " << i;
    }
  }
}

TEST(BlockFlow, ClosedFormMatchesTheMatrixExponential) {
  // A double integrator behind the pole -2e4, beside a fast damped pair -3e4 +- 5e4 i and a
  // slow real mode: the Jordan block in the series, the fast modes as exponentials.
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(6, 6);
  A(0, 1) = 1.0;
  A(1, 2) = 1.0;
  A(2, 2) = -2e4;
  A(3, 3) = A(4, 4) = -3e4;
  A(3, 4) = 5e4;
  A(4, 3) = -5e4;
  A(5, 5) = -0.7;
  A(0, 5) = 0.3;
  A(5, 3) = 2.0;
  const System s = watched_sum(A);
  const auto f_owner = make_flow(s, FlowMethod::Block);
  Flow& f = *f_owner;
  ASSERT_TRUE(f.method() == FlowMethod::Block);
  std::vector<double> z = {0.3, -1.2, 0.8, 2.0, -1.0, 0.5, 0.0, 0.0};
  Eigen::Matrix<double, 6, 1> x0;
  for (int i = 0; i < 6; ++i) x0[i] = z[static_cast<std::size_t>(i)];
  // The step follows the slow blocks and the leaks, not the poles at 1e4.
  EXPECT_GT(f.max_step(), 0.1);
  const double h = 0.7 * f.max_step();
  f.expand_outputs(z.data(), h, false);
  ASSERT_FALSE(f.shorter_step() < h);
  f.expand_potentials(f.signs());
  ASSERT_TRUE(f.refine());
  int terms = 0;
  double bound = 0.0;
  f.output_terms(0, terms, bound);
  EXPECT_EQ(terms, 2);  // the fast real mode and the fast pair
  for (double tau : {0.0, 1e-6, 1e-3, 0.25, 1.0}) {
    std::vector<double> out(z.size());
    f.evaluate(tau, out.data());
    using M6 = Eigen::Matrix<long double, 6, 6>;
    const Eigen::Matrix<long double, 6, 1> exact =
        (M6(A.cast<long double>()) * static_cast<long double>(h * tau)).exp() * x0.cast<long double>();
    for (int i = 0; i < 6; ++i)
      EXPECT_NEAR(out[static_cast<std::size_t>(i)], static_cast<double>(exact[i]), 1e-15 * x0.cwiseAbs().sum())
          << tau << " " << i;
  }
}

TEST(BlockFlow, DoubleIntegratorBehindAFastPoleCostsAFewStepsPerSpike) {
  for (double pole : {1e3, 1e6, 1e9}) {
    const System s = double_integrator(pole);
    Simulator sim(s, (Eigen::VectorXd(3) << 1.0, 0.0, 0.0).finished(), Eigen::MatrixXd::Zero(1, 2),
                  opts(1.0, FlowMethod::Auto));
    ASSERT_TRUE(sim.flow().method() == FlowMethod::Block) << pole;
    // Why not the modal flow: defective, or eigenvectors too close to parallel.
    EXPECT_TRUE(sim.flow_declined().inexact()) << pole << " " << sim.flow_declined().detail;
    sim.advance_to(1.0);
    ASSERT_GE(sim.spikes().size(), 6u) << pole;
    EXPECT_LE(sim.steps(), static_cast<long long>(4 * sim.spikes().size())) << pole;
  }
}

TEST(BlockFlow, DefectivePlantsSpikeAsOnTheTaylorPath) {
  // Two different computations of the same arcs: Jordan blocks and clusters, slow pairs and
  // fast poles in random coordinates, one or two pairs; the same first 20 spikes.
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int compared = 0;
  for (int trial = 0; trial < 150; ++trial) {
    System s = defective_plant(rng, 0.2 + u(rng));
    s.pairs[0].delta[0] = 0.02 + 0.1 * u(rng);
    s.pairs[0].delta[1] = 0.02 + 0.1 * u(rng);
    if (u(rng) < 0.3) s.pairs.push_back(s.pairs[0]);  // a twin pair: simultaneous spikes
    const Eigen::Index n = s.nstates();
    Eigen::VectorXd x0(n);
    for (Eigen::Index i = 0; i < n; ++i) x0[i] = 4.0 * u(rng) - 2.0;
    compared += static_cast<int>(expect_same_first_spikes(s, x0, trial, FlowMethod::Block));
  }
  EXPECT_GT(compared, 800);
}

TEST(BlockFlow, ForcedDefectivePlantsSpikeAsOnTheTaylorPath) {
  // Disturbance (through B and a second direction) and measurement noise, piecewise linear:
  // the blocks' forced series and the fast modes' particular solutions.
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int compared = 0;
  for (int trial = 0; trial < 90; ++trial) {
    System s = defective_plant(rng, 0.2 + u(rng));
    const Eigen::Index n = s.nstates();
    const int kind = trial % 3;  // disturbance, noise, both
    if (kind != 1) {
      s.E.resize(n, 2);
      s.E.col(0) = s.B.col(0);
      for (Eigen::Index i = 0; i < n; ++i) s.E(i, 1) = u(rng) - 0.5;
      s.disturbance = random_signal(rng, 2, 1 + static_cast<int>(u(rng) * 4), 1.0, 1.0);
    }
    if (kind != 0) s.noise = random_signal(rng, 1, 1 + static_cast<int>(u(rng) * 4), 1.0, 0.05);
    Eigen::VectorXd x0(n);
    for (Eigen::Index i = 0; i < n; ++i) x0[i] = 4.0 * u(rng) - 2.0;
    compared += static_cast<int>(expect_same_first_spikes(s, x0, trial, FlowMethod::Block));
  }
  EXPECT_GT(compared, 500);
}

TEST(BlockFlow, ChunkedRunsAreBitIdentical) {
  std::mt19937 rng(5);
  for (const System& s : {double_integrator(1e6), defective_plant(rng, 0.5)}) {
    const Eigen::Index n = s.nstates();
    const Eigen::VectorXd x0 = Eigen::VectorXd::Constant(n, 1.0);
    Simulator one(s, x0, Eigen::MatrixXd::Zero(s.npairs(), 2), opts(3.0, FlowMethod::Block));
    one.advance_to(3.0);
    Simulator cut(s, x0, Eigen::MatrixXd::Zero(s.npairs(), 2), opts(3.0, FlowMethod::Block));
    for (int c = 1; c <= 13; ++c) cut.advance_to(3.0 * c / 13);
    ASSERT_GE(one.spikes().size(), 5u);
    ASSERT_EQ(one.spikes().size(), cut.spikes().size());
    for (std::size_t i = 0; i < one.spikes().size(); ++i) EXPECT_EQ(one.spikes().time[i], cut.spikes().time[i]);
    EXPECT_EQ(one.state(), cut.state());
  }
}

TEST(BlockFlow, WhereAutoTakesIt) {
  std::mt19937 rng(3);
  // Diagonalisable stiff plants keep the modal path, small soft ones the Taylor path.
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(4, 4);
  D.diagonal() << 1.0, -1.0, -1e3, -1e6;
  EXPECT_TRUE(make_flow(rotated(D, rng, 0.5), FlowMethod::Auto)->method() == FlowMethod::Modal);
  const System jordan_soft = rotated((Eigen::MatrixXd(2, 2) << -1, 1, 0, -1).finished(), rng, 0.5);
  Refusal declined;
  EXPECT_TRUE(make_flow(jordan_soft, FlowMethod::Auto, &declined)->method() == FlowMethod::Taylor);
  EXPECT_EQ(make_flow(jordan_soft, FlowMethod::Block)->method(), FlowMethod::Block);
  // A near-defective pair (cond(V) ~ 5e3, below the modal flow's outer gate of 1e4) behind a
  // fast pole: the modal flow, exact to cond(V) ulps only, refuses it and says why; Auto takes
  // the block flow, exact.
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(3, 3);
  N << -1.0, 1.0, 0.3, 0.0, -1.0 - 5e-4, 0.5, 0.0, 0.0, -1e4;
  const System near = rotated(N, rng, 0.5);
  try {
    make_flow(near, FlowMethod::Modal);
    ADD_FAILURE() << "the modal flow took a near-defective pair";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("close eigenvalues"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(make_flow(near, FlowMethod::Auto, &declined)->method() == FlowMethod::Block);
  EXPECT_EQ(declined.reason, RefusalReason::IllConditioned) << declined.detail;
  // Well apart (cond(V) ~ 1e2), the same plant keeps the modal flow when forced.
  N(1, 1) = -1.02;
  EXPECT_TRUE(make_flow(rotated(N, rng, 0.5), FlowMethod::Modal)->method() == FlowMethod::Modal);
  // A double pole far out (a fast Jordan block): folded once decayed, the block flow; with a
  // disturbance it stays in the series and sets the step: exact, but Auto keeps the Taylor
  // flow and says why.
  const System fast_jordan = fast_double_pole(1e5);
  EXPECT_TRUE(make_flow(fast_jordan, FlowMethod::Auto, &declined)->method() == FlowMethod::Block);
  System disturbed = fast_jordan;
  disturbed.E = Eigen::MatrixXd::Ones(4, 1);
  disturbed.disturbance.times = Eigen::VectorXd::Zero(1);
  disturbed.disturbance.values = Eigen::MatrixXd::Constant(1, 1, 0.3);
  EXPECT_TRUE(make_flow(disturbed, FlowMethod::Auto, &declined)->method() == FlowMethod::Taylor);
  EXPECT_NE(declined.detail.find("fast cluster"), std::string::npos) << declined.detail;
  EXPECT_LT(make_flow(disturbed, FlowMethod::Block)->max_step(), 1e-4);
  // A Jordan block of 40 equal filters is one cluster: no cheaper than the Taylor series.
  System chain = double_integrator(1.0);
  chain.A = -Eigen::MatrixXd::Identity(40, 40);
  for (int i = 0; i + 1 < 40; ++i) chain.A(i, i + 1) = 1.0;
  chain.B = Eigen::MatrixXd::Zero(40, 1);
  chain.B(39, 0) = 1.0;
  chain.C = Eigen::MatrixXd::Zero(1, 40);
  chain.C(0, 0) = 1.0;
  EXPECT_TRUE(make_flow(chain, FlowMethod::Auto, &declined)->method() == FlowMethod::Taylor) << declined.detail;
  // Ten double integrators, each behind its own fast actuator (40 states in small blocks).
  System many = double_integrator(1.0);
  many.A = Eigen::MatrixXd::Zero(40, 40);
  for (int k = 0; k < 40; k += 4) {
    many.A(k, k + 1) = many.A(k + 1, k + 2) = 1.0;
    many.A(k + 2, k + 2) = -1e2 * (k + 4);
    many.A(k + 3, k + 3) = -0.5;
  }
  many.B = Eigen::MatrixXd::Ones(40, 1);
  many.C = Eigen::MatrixXd::Ones(1, 40);
  EXPECT_TRUE(make_flow(many, FlowMethod::Auto, &declined)->method() == FlowMethod::Block) << declined.detail;
}

TEST(DecompositionCache, ComputesEachOnceAndForgetsAChangedMatrix) {
  // Every flow of a System (Auto's trial of both methods, the sampling of a result, the runs of
  // a batch) shares one modal basis and one block decomposition; a changed A gets new ones.
  System s = fast_double_pole(1e5);
  const auto d1 = s.decompositions->blocks(s.A);
  make_flow(s, FlowMethod::Block);
  make_flow(s, FlowMethod::Auto);
  EXPECT_EQ(s.decompositions->blocks(s.A).get(), d1.get());
  EXPECT_EQ(d1->info, BlockInfo::Success);
  Refusal why;
  EXPECT_EQ(s.decompositions->modal(s.A, &why), nullptr);  // a Jordan block: no modal basis
  EXPECT_EQ(why.reason, RefusalReason::Defective) << why.detail;
  s.A(0, 0) = -0.5;  // no longer the matrix the decompositions describe
  const auto d2 = s.decompositions->blocks(s.A);
  EXPECT_NE(d2.get(), d1.get());
  ASSERT_EQ(d2->info, BlockInfo::Success);
  const Eigen::MatrixXd back = d2->X * d2->block_diagonal() * d2->Xinv;
  EXPECT_LT((back - s.A).norm(), 1e-9 * s.A.norm());  // it describes the new A
}
