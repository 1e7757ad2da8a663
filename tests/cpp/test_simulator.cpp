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

// A 2-state plant whose pair watches state `watched` and never fires (threshold 1e300), kicking
// state 1 if it did: its arc is the free flow of A.
System never_spiking(const Eigen::Matrix2d& A, int watched) {
  System s;
  s.A = A;
  s.B = Eigen::MatrixXd::Zero(2, 1);
  s.B(1, 0) = 1.0;
  s.C = Eigen::MatrixXd::Zero(1, 2);
  s.C(0, watched) = 1.0;
  NeuronPair p;
  p.delta[0] = p.delta[1] = 1e300;
  s.pairs.push_back(p);
  return s;
}

// The metrics of a run of s from x0 to t_final on flow method m, its window from `window`.
Metrics free_run(const System& s, const Eigen::VectorXd& x0, double t_final, double window, FlowMethod m,
                 long long& steps) {
  Options o = opts(t_final);
  o.flow = m;
  Simulator sim(s, x0, Eigen::MatrixXd::Zero(1, 2), o, window);
  EXPECT_EQ(sim.advance_to(t_final), Termination::TFinal);
  steps = sim.steps();
  return sim.metrics();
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
  o.stop_diverged = false;  // else DivergenceTest stops it at once
  Simulator sim(s, Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), o);
  EXPECT_EQ(sim.advance_to(1000.0), Termination::StateBound);
  EXPECT_LT(sim.time(), 20.0);
}

TEST(Simulator, DivergenceWithoutBoundStopsAsNonFinite) {
  // The neurons watch an output that does not see the state: x = 20 e^t overflows near t = 703.
  System s = paper_system();
  s.C(0, 0) = 0.0;
  Options o = opts(1e6);
  o.stop_diverged = false;
  Simulator sim(s, Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), o);
  EXPECT_EQ(sim.advance_to(1e6), Termination::NonFinite);
  EXPECT_GT(sim.time(), 690.0);
  EXPECT_LT(sim.time(), 710.0);
  EXPECT_TRUE(std::isfinite(sim.state()[0]));  // the last finite state is kept
}

// x' = a x + u with one pair (alpha, mu = 0.5, delta): the kicks pull |x| back at a rate of
// at most alpha / delta per unit of |x|, so a > alpha / delta diverges once |x| exceeds what
// the potentials hold (alpha xi / delta summed over the neurons).
System scalar_system(double a, double alpha, double delta) {
  System s = paper_system();
  s.A(0, 0) = a;
  for (int l = 0; l < 2; ++l) {
    s.pairs[0].alpha[l] = alpha;
    s.pairs[0].delta[l] = delta;
  }
  return s;
}

TEST(Simulator, DivergedStopsARunThatCannotBePulledBack) {
  // a = 3 against a pull-back rate of 0.05 / 0.1 = 0.5: provably diverging from the start.
  const System s = scalar_system(3.0, 0.05, 0.1);
  const DivergenceTest test(s);
  EXPECT_TRUE(test.applies());
  EXPECT_NEAR(test.growth(), 3.0, 1e-5);
  EXPECT_NEAR(test.pull_back(), 0.5, 1e-5);
  Simulator sim(s, Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(50.0));
  EXPECT_EQ(sim.advance_to(50.0), Termination::Diverged);
  EXPECT_EQ(sim.jumps(), 0);
  EXPECT_EQ(sim.time(), 0.0);
  // Asked for, the long run is made: it spikes on (here to max_jumps) and never comes back.
  Options o = opts(50.0);
  o.stop_diverged = false;
  o.max_jumps = 2000;
  Simulator on(s, Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), o);
  EXPECT_EQ(on.advance_to(50.0), Termination::MaxJumps);
  EXPECT_EQ(on.jumps(), 2000);
  EXPECT_GT(std::abs(on.state()[0]), 20.0);
}

TEST(Simulator, DivergedWaitsUntilTheStateOutgrowsThePotentials) {
  // |x| = 0.01 below alpha xi / delta = 0.05 * 0.09 / 0.1 = 0.045: the spike the potential is
  // about to fire could still bring x back, so no proof yet. Without a leak xi rises with x,
  // and fires at x = 0.04 < 0.05; the kick leaves |x| = 0.01 and empty potentials: proved.
  System s = scalar_system(3.0, 0.05, 0.1);
  s.pairs[0].mu[0] = s.pairs[0].mu[1] = 0.0;
  Eigen::MatrixXd xi0(1, 2);
  xi0 << 0.09, 0.0;
  Simulator sim(s, Eigen::VectorXd::Constant(1, 0.01), xi0, opts(50.0));
  EXPECT_EQ(sim.advance_to(50.0), Termination::Diverged);
  EXPECT_GT(sim.time(), 0.0);
  EXPECT_EQ(sim.jumps(), 1);
}

TEST(Simulator, DivergedNeverStopsARunTheKicksCanHold) {
  // The paper's plant: a = 1 against a pull-back rate of 0.5 / 0.1 = 5. The test does not
  // apply, the run settles with its 84 spikes; nor at a = 0.49 against 0.5.
  EXPECT_FALSE(DivergenceTest(paper_system()).applies());
  Simulator sim(paper_system(), Eigen::VectorXd::Constant(1, 20.0), Eigen::MatrixXd::Zero(1, 2), opts(20.0));
  EXPECT_EQ(sim.advance_to(20.0), Termination::TFinal);
  EXPECT_EQ(sim.jumps(), 84);
  EXPECT_FALSE(DivergenceTest(scalar_system(0.49, 0.05, 0.1)).applies());
  // Signals are not covered by the argument: never applied with them.
  System noisy = scalar_system(3.0, 0.05, 0.1);
  noisy.noise.times = Eigen::VectorXd::LinSpaced(2, 0.0, 1.0);
  noisy.noise.values = Eigen::MatrixXd::Zero(2, 1);
  EXPECT_FALSE(DivergenceTest(noisy).applies());
}

TEST(Simulator, WindowMaximumIsTheSupOfTheArcBetweenSteps) {
  // A damped oscillator that never spikes: x(t) = 2 e^{-t/5} (cos t, -sin t). Over t >= 1 the
  // largest |x_i| is |x_2| at its turning point t* = atan 5, 2 e^{-t*/5} 5 / sqrt(26), inside a
  // step: step ends alone miss it.
  Eigen::Matrix2d A;
  A << -0.2, 1.0, -1.0, -0.2;
  const System s = never_spiking(A, 0);
  Eigen::VectorXd x0(2);
  x0 << 2.0, 0.0;
  for (FlowMethod m : {FlowMethod::Taylor, FlowMethod::Modal}) {
    long long steps = 0;
    const Metrics mt = free_run(s, x0, 20.0, 1.0, m, steps);
    const long double ts = std::atan(5.0L);
    const double sup = static_cast<double>(2.0L * std::exp(-ts / 5) * 5.0L / std::sqrt(26.0L));
    EXPECT_NEAR(mt.max_abs_x_window, sup, 4e-15) << static_cast<int>(m);
    EXPECT_GT(steps, 10);
  }
  // A window that starts inside a step counts the state at its start: past t* = 1.37, |x_2| falls
  // from t = 1.5 to its next turning point (t* + pi, about 0.8), so the sup is |x_2(1.5)|.
  Simulator late(s, x0, Eigen::MatrixXd::Zero(1, 2), opts(20.0), 1.5);
  ASSERT_EQ(late.advance_to(20.0), Termination::TFinal);
  const double at = static_cast<double>(2.0L * std::exp(-1.5L / 5) * std::abs(std::sin(1.5L)));
  EXPECT_NEAR(late.metrics().max_abs_x_window, at, 4e-15);
}

TEST(Simulator, WholeRunMaximumIsTheSupOfTheArcBeforeTheWindow) {
  // x1' = -x1, x2' = 10 x1 - 2 x2 from (1, 0): x2 = 10 (e^{-t} - e^{-2t}) rises to 2.5 at
  // t = ln 2, inside a step, and decays; the window from t = 5 sees none of it.
  Eigen::Matrix2d A;
  A << -1.0, 0.0, 10.0, -2.0;
  const System s = never_spiking(A, 1);
  Eigen::VectorXd x0(2);
  x0 << 1.0, 0.0;
  const double at5 = static_cast<double>(10.0L * (std::exp(-5.0L) - std::exp(-10.0L)));
  for (FlowMethod m : {FlowMethod::Taylor, FlowMethod::Modal}) {
    long long steps = 0;
    const Metrics mt = free_run(s, x0, 8.0, 5.0, m, steps);
    EXPECT_NEAR(mt.max_abs_x, 2.5, 4e-15) << static_cast<int>(m);
    EXPECT_NEAR(mt.max_abs_x_window, at5, 4e-15) << static_cast<int>(m);
  }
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
