// The simulator on cases with closed-form answers, the simultaneity rule and terminations.
#include "neurospike/sample.hpp"
#include "neurospike/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace neurospike;

namespace {

System paper_system() {
  System s;
  s.A = Eigen::MatrixXd::Ones(1, 1);
  s.B = Eigen::MatrixXd::Ones(1, 1);
  s.C = Eigen::MatrixXd::Ones(1, 1);
  NeuronPair p;
  p.alpha[0] = p.alpha[1] = 0.5;
  p.mu[0] = p.mu[1] = 0.5;
  p.delta[0] = p.delta[1] = 0.1;
  s.pairs.push_back(p);
  return s;
}

Options opts(double t_final) {
  Options o;
  o.t_final = t_final;
  return o;
}

// Zero of f on [lo, hi] by bisection in long double: an independent check of the engine.
template <typename F>
long double bisect(F f, long double lo, long double hi) {
  for (int i = 0; i < 200; ++i) {
    long double mid = 0.5L * (lo + hi);
    if ((f(mid) > 0) == (f(lo) > 0))
      lo = mid;
    else
      hi = mid;
  }
  return 0.5L * (lo + hi);
}

}  // namespace

TEST(Simulator, PaperFirstSpikeMatchesClosedForm) {
  Simulator sim(paper_system(), Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(0.1));
  sim.advance_to(0.1);
  ASSERT_GE(sim.spikes().size(), 2u);
  // xi_1(t) = 20 (e^t - e^{-t/2}) / 1.5 reaches 0.1.
  auto f = [](long double t) { return 20.0L * (std::exp(t) - std::exp(-0.5L * t)) / 1.5L - 0.1L; };
  const long double t1 = bisect(f, 0.0L, 0.01L);
  EXPECT_NEAR(sim.spikes().time[0], static_cast<double>(t1), 1e-17);
  EXPECT_NEAR(sim.spikes().time[0], 0.0049937500324609, 1e-15);
  EXPECT_EQ(sim.spikes().neuron[0], 1);
  // Second spike: from x = 20 e^{t1} - 0.5 with xi_1 = 0.
  const long double x1 = 20.0L * std::exp(t1) - 0.5L;
  auto g = [&](long double t) { return x1 * (std::exp(t) - std::exp(-0.5L * t)) / 1.5L - 0.1L; };
  const long double t2 = t1 + bisect(g, 0.0L, 0.01L);
  EXPECT_NEAR(sim.spikes().time[1], static_cast<double>(t2), 1e-16);
}

TEST(Simulator, TerminatesAtTFinalWithReason) {
  Simulator sim(paper_system(), Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(20.0));
  EXPECT_EQ(sim.advance_to(5.0), Termination::Running);
  EXPECT_DOUBLE_EQ(sim.time(), 5.0);
  EXPECT_EQ(sim.advance_to(100.0), Termination::TFinal);
  EXPECT_DOUBLE_EQ(sim.time(), 20.0);
  EXPECT_EQ(sim.metrics().spikes, static_cast<long long>(sim.spikes().size()));
}

TEST(Simulator, IncrementalEqualsOneShot) {
  Simulator a(paper_system(), Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(20.0));
  Simulator b(paper_system(), Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(20.0));
  a.advance_to(20.0);
  for (int c = 1; c <= 37; ++c) b.advance_to(20.0 * c / 37.0);
  ASSERT_EQ(a.spikes().size(), b.spikes().size());
  for (std::size_t i = 0; i < a.spikes().size(); ++i)
    EXPECT_NEAR(a.spikes().time[i], b.spikes().time[i], 1e-13);
}

TEST(Simulator, MaxJumpsStopsAndSays) {
  Options o = opts(20.0);
  o.max_jumps = 5;
  Simulator sim(paper_system(), Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), o);
  EXPECT_EQ(sim.advance_to(20.0), Termination::MaxJumps);
  EXPECT_EQ(sim.jumps(), 5);
  EXPECT_EQ(sim.spikes().size(), 5u);
}

TEST(Simulator, DivergenceStopsAtStateBound) {
  System s = paper_system();
  s.pairs[0].delta[0] = s.pairs[0].delta[1] = 50.0;  // far too slow to hold the unstable plant
  Options o = opts(1000.0);
  o.state_bound = 1e6;
  Simulator sim(s, Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), o);
  EXPECT_EQ(sim.advance_to(1000.0), Termination::StateBound);
  EXPECT_LT(sim.time(), 20.0);
}

TEST(Simulator, DivergenceWithoutBoundStopsAsNonFinite) {
  // The neurons watch an output that does not see the state: x = 20 e^t overflows near t = 703.
  System s = paper_system();
  s.C(0, 0) = 0.0;
  Simulator sim(s, Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(1e6));
  EXPECT_EQ(sim.advance_to(1e6), Termination::NonFinite);
  EXPECT_GT(sim.time(), 690.0);
  EXPECT_LT(sim.time(), 710.0);
  EXPECT_TRUE(std::isfinite(sim.state()[0]));  // the last finite state is kept
}

TEST(Simulator, InitialPotentialsAtThresholdFireAtZeroInPairOrder) {
  System s = paper_system();
  s.pairs.push_back(s.pairs[0]);
  Eigen::MatrixXd xi0(2, 2);
  xi0 << 0.1, 0.0, 0.2, 0.1;  // pair 0 neuron 1 at threshold, pair 1 both above or at
  Simulator sim(s, Eigen::VectorXd::Constant(1, 0.0), xi0, opts(1e-9));
  sim.advance_to(1e-9);
  ASSERT_GE(sim.spikes().size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(sim.spikes().time[static_cast<std::size_t>(i)], 0.0);
  EXPECT_EQ(sim.spikes().pair[0], 0);
  EXPECT_EQ(sim.spikes().neuron[0], 1);
  EXPECT_EQ(sim.spikes().pair[1], 1);
  EXPECT_EQ(sim.spikes().neuron[1], 1);
  EXPECT_EQ(sim.spikes().pair[2], 1);
  EXPECT_EQ(sim.spikes().neuron[2], 2);
  EXPECT_EQ(sim.spikes().jump[2], 3);
}

TEST(Simulator, IdenticalPairsFireTogether) {
  System s = paper_system();
  s.pairs.push_back(s.pairs[0]);
  Simulator sim(s, Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(2, 2), opts(0.5));
  sim.advance_to(0.5);
  ASSERT_GE(sim.spikes().size(), 4u);
  for (std::size_t i = 0; i + 1 < sim.spikes().size(); i += 2) {
    EXPECT_EQ(sim.spikes().time[i], sim.spikes().time[i + 1]);
    EXPECT_EQ(sim.spikes().pair[i], 0);
    EXPECT_EQ(sim.spikes().pair[i + 1], 1);
  }
}

TEST(Simulator, SampleReproducesClosedFormBetweenSpikes) {
  Simulator sim(paper_system(), Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(3.0));
  sim.advance_to(3.0);
  const SpikeLog& sp = sim.spikes();
  ASSERT_GE(sp.size(), 3u);
  // Midway between spikes 1 and 2, x = x_after(1) e^{dt}.
  const double t1 = sp.time[1], t2 = sp.time[2];
  const double x_after = sp.z_before[1 * 3] - 0.5 * (sp.neuron[1] == 1 ? 1 : -1);
  Eigen::VectorXd times(2);
  times << 0.5 * (t1 + t2), t1;
  Samples smp = sample_arc(sim.system(), view(sim.segments()), sim.time(), times);
  EXPECT_NEAR(smp.states(0, 0), x_after * std::exp(0.5 * (t2 - t1)), 1e-13);
  EXPECT_NEAR(smp.states(1, 0), x_after, 1e-15);  // post-jump value at the jump instant
}

TEST(Simulator, RejectsBadInputWithMessage) {
  System s = paper_system();
  s.pairs[0].delta[1] = -1.0;
  EXPECT_THROW(Simulator(s, Eigen::VectorXd::Constant(1, 1.0), Eigen::MatrixXd::Zero(1, 2), opts(1.0)),
               std::invalid_argument);
  System t = paper_system();
  EXPECT_THROW(Simulator(t, Eigen::VectorXd::Constant(2, 1.0), Eigen::MatrixXd::Zero(1, 2), opts(1.0)),
               std::invalid_argument);
  EXPECT_THROW(Simulator(t, Eigen::VectorXd::Constant(1, NAN), Eigen::MatrixXd::Zero(1, 2), opts(1.0)),
               std::invalid_argument);
  EXPECT_THROW(Simulator(t, Eigen::VectorXd::Constant(1, 1.0), Eigen::MatrixXd::Zero(1, 2), opts(-1.0)),
               std::invalid_argument);
}

TEST(Simulator, WindowOutputMetricCoversEveryOutput) {
  // 70 outputs y_o = c_o x of the paper plant, the pair on output 0 (c_0 = 1): the window's
  // max |y| is max |c| times the window's max |x|, the largest output at the largest state.
  // (Plants with more than 64 outputs used to be left out of this metric.)
  System s = paper_system();
  const Eigen::Index p = 70;
  s.C = Eigen::MatrixXd::Ones(p, 1);
  for (Eigen::Index o = 1; o < p; ++o) s.C(o, 0) = (o % 2 ? -1.0 : 1.0) * (1.0 + 0.01 * static_cast<double>(o));
  const double cmax = s.C.cwiseAbs().maxCoeff();
  Simulator sim(s, Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(20.0), 10.0);
  sim.advance_to(20.0);
  const Metrics& m = sim.metrics();
  ASSERT_GT(m.max_abs_x_window, 0.0);
  EXPECT_EQ(m.max_abs_y_window, cmax * m.max_abs_x_window);
}
