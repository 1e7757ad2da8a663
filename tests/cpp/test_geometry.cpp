// Event geometry with closed-form answers: grazing outputs, tangential potentials, jumps
// landing on y = 0, simultaneous and nearly simultaneous spikes, initial potentials at the
// threshold, slow creeping and defective plants. The Python twin (tests/python/test_geometry.py)
// also compares with the mpmath reference; the tolerances are explained there.
#include "neurospike/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

using namespace neurospike;

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

NeuronPair pair(double a1, double a2, double mu, double d1, double d2, int output = 0,
                int input = 0) {
  NeuronPair p;
  p.alpha[0] = a1;
  p.alpha[1] = a2;
  p.mu[0] = p.mu[1] = mu;
  p.delta[0] = d1;
  p.delta[1] = d2;
  p.output = output;
  p.input = input;
  return p;
}

System make(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& C,
            std::vector<NeuronPair> pairs) {
  System s;
  s.A = A;
  s.B = B;
  s.C = C;
  s.pairs = std::move(pairs);
  return s;
}

Eigen::MatrixXd M(std::initializer_list<std::initializer_list<double>> rows) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(rows.size()),
                    static_cast<Eigen::Index>(rows.begin()->size()));
  Eigen::Index i = 0;
  for (auto r : rows) {
    Eigen::Index j = 0;
    for (double v : r) m(i, j++) = v;
    ++i;
  }
  return m;
}

Eigen::VectorXd V(std::initializer_list<double> v) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double a : v) x[i++] = a;
  return x;
}

Options opts(double t_final, long long max_jumps = std::numeric_limits<long long>::max()) {
  Options o;
  o.t_final = t_final;
  o.max_jumps = max_jumps;
  return o;
}

template <typename F>
long double bisect(F f, long double lo, long double hi) {
  for (int i = 0; i < 200; ++i) {
    const long double mid = 0.5L * (lo + hi);
    if ((f(mid) > 0) == (f(lo) > 0))
      lo = mid;
    else
      hi = mid;
  }
  return 0.5L * (lo + hi);
}

// The oscillator x1' = x2, x2' = -x1 plus a constant x3, y = x1 - x3; kicks lower x3's
// opposite (negative feedback through B = -e3).
System oscillator(double d1, double d2) {
  return make(M({{0, 1, 0}, {-1, 0, 0}, {0, 0, 0}}), M({{0}, {0}, {-1}}), M({{1, 0, -1}}),
              {pair(0.1, 0.1, 0.0, d1, d2)});
}

// x' = -x, y = x, x0 = 1, mu = 2: xi1 = e^{-t} - e^{-2t}, maximum exactly 1/4 at ln 2.
System tangent(double delta) {
  return make(M({{-1}}), M({{1}}), M({{1}}), {pair(0.1, 0.1, 2.0, delta, 1.0)});
}

}  // namespace

TEST(Geometry, OutputGrazingZeroHasTwoCrossingsATinyTimeApart) {
  // y = cos(t - 2) - (1 - 1e-10): positive for 2.8e-5 s around t = 2.
  const double gap = 1e-10;
  const Eigen::VectorXd x0 = V({std::cos(-2.0), std::sin(2.0), 1.0 - gap});
  Simulator sim(oscillator(1.0, 1e3), x0, Eigen::MatrixXd::Zero(1, 2), opts(3.0));
  EXPECT_EQ(sim.advance_to(3.0), Termination::TFinal);
  EXPECT_EQ(sim.spikes().size(), 0u);
  const SegmentLog& seg = sim.segments();
  ASSERT_EQ(seg.size(), 3u);
  EXPECT_EQ(seg.sign[0], -1);
  EXPECT_EQ(seg.sign[1], 1);
  EXPECT_EQ(seg.sign[2], -1);
  const long double a = x0[0], s = x0[1], b = x0[2];
  const long double R = std::sqrt(a * a + s * s), phi = std::atan2(s, a);
  const long double w = std::acos(b / R);
  // Conditioning: rounding 8 eps of y over the slope R sin(w) ~ 1.4e-5 at the crossings.
  const double tol = 8 * kEps / static_cast<double>(R * std::sin(w));
  EXPECT_NEAR(seg.time[1], static_cast<double>(phi - w), tol);
  EXPECT_NEAR(seg.time[2], static_cast<double>(phi + w), tol);
  const double lobe = static_cast<double>(2 * R * std::sin(w) - 2 * b * w);
  EXPECT_NEAR(sim.potentials()(0, 0), lobe, lobe * 8 * kEps / gap);
}

TEST(Geometry, OutputTouchingZeroWithoutCrossingNeverFeedsNeuron1) {
  // y = -cos t - 1 <= 0 touches zero at pi, 3 pi, 5 pi.
  Simulator sim(oscillator(1e-12, 1e3), V({-1.0, 0.0, 1.0}), Eigen::MatrixXd::Zero(1, 2), opts(20.0));
  EXPECT_EQ(sim.advance_to(20.0), Termination::TFinal);
  EXPECT_EQ(sim.spikes().size(), 0u);
  EXPECT_GE(sim.potentials()(0, 0), 0.0);
  EXPECT_LE(sim.potentials()(0, 0), 3 * 8 * kEps * 2 * std::sqrt(16 * kEps));
  EXPECT_NEAR(sim.potentials()(0, 1), 20.0 + std::sin(20.0), 1e-13 * 20.0);
}

TEST(Geometry, PotentialTurningBackJustBelowThresholdDoesNotFire) {
  for (double margin : {1e-9, 1e-12}) {
    Simulator sim(tangent(0.25 + margin), V({1.0}), Eigen::MatrixXd::Zero(1, 2), opts(3.0));
    sim.advance_to(3.0);
    EXPECT_EQ(sim.spikes().size(), 0u) << "margin " << margin;
    EXPECT_NEAR(sim.potentials()(0, 0), std::exp(-3.0) - std::exp(-6.0), 1e-15);
  }
}

TEST(Geometry, PotentialCrossingJustBelowItsMaximumFiresAtTheFirstCrossing) {
  const double delta = 0.25 - 1e-9;
  Simulator sim(tangent(delta), V({1.0}), Eigen::MatrixXd::Zero(1, 2), opts(3.0, 1));
  sim.advance_to(3.0);
  ASSERT_EQ(sim.spikes().size(), 1u);
  const long double t1 = bisect(
      [&](long double t) { return std::exp(-t) - std::exp(-2 * t) - static_cast<long double>(delta); },
      0.6L, std::log(2.0L));
  // slope 3.2e-5 at the crossing, potential known to ~8 eps * 0.5: ~3e-11 (see the Python twin)
  EXPECT_NEAR(sim.spikes().time[0], static_cast<double>(t1), 5e-11);
}

// The rule: a potential that touches its threshold within rounding fires, whatever the sign of
// the last-ulp rounding at the touch (xi1 = x0 (e^-t - e^-2t) peaks at exactly x0 / 4 at ln 2).
TEST(Geometry, PotentialTouchingThresholdExactlyFires) {
  for (double x0 : {1.0, 0.1, 3.0, 7.0, 1e3}) {
    System s = tangent(0.25 * x0);
    Simulator sim(s, V({x0}), Eigen::MatrixXd::Zero(1, 2), opts(3.0, 1));
    sim.advance_to(3.0);
    ASSERT_EQ(sim.spikes().size(), 1u) << "x0 = " << x0;
    EXPECT_NEAR(sim.spikes().time[0], std::log(2.0), 2e-7) << "x0 = " << x0;
  }
}

TEST(Geometry, PairsSpiking1e12ApartKeepTheirOrder) {
  const double d0 = 0.5 + 1e-12;
  System s = make(Eigen::MatrixXd::Zero(2, 2), Eigen::MatrixXd::Identity(2, 2),
                  Eigen::MatrixXd::Identity(2, 2),
                  {pair(0.1, 0.1, 0.0, d0, 9.0, 0, 0), pair(0.1, 0.1, 0.0, 0.5, 9.0, 1, 1)});
  Simulator sim(s, V({1.0, 1.0}), Eigen::MatrixXd::Zero(2, 2), opts(0.75));
  sim.advance_to(0.75);
  const SpikeLog& sp = sim.spikes();
  ASSERT_EQ(sp.size(), 2u);
  EXPECT_EQ(sp.pair[0], 1);
  EXPECT_EQ(sp.pair[1], 0);
  EXPECT_EQ(sp.jump[0], 1);
  EXPECT_EQ(sp.jump[1], 2);
  EXPECT_NEAR(sp.time[0], 0.5, 4 * kEps);
  EXPECT_NEAR(sp.time[1], d0, 4 * kEps);
  EXPECT_LT(sp.time[0], sp.time[1]);
}

TEST(Geometry, SimultaneousSpikesFireTogetherInPairOrder) {
  // outputs +1 and -2 reach 0.5 and 1.0 at t = 0.5 exactly
  System s = make(Eigen::MatrixXd::Zero(2, 2), Eigen::MatrixXd::Identity(2, 2),
                  Eigen::MatrixXd::Identity(2, 2),
                  {pair(0.25, 0.25, 0.0, 0.5, 9.0, 0, 0), pair(0.25, 0.25, 0.0, 9.0, 1.0, 1, 1)});
  Simulator sim(s, V({1.0, -2.0}), Eigen::MatrixXd::Zero(2, 2), opts(0.75));
  sim.advance_to(0.75);
  const SpikeLog& sp = sim.spikes();
  ASSERT_EQ(sp.size(), 2u);
  EXPECT_EQ(sp.time[0], sp.time[1]);
  EXPECT_NEAR(sp.time[0], 0.5, 4 * kEps);
  EXPECT_EQ(sp.pair[0], 0);
  EXPECT_EQ(sp.neuron[0], 1);
  EXPECT_EQ(sp.pair[1], 1);
  EXPECT_EQ(sp.neuron[1], 2);
  EXPECT_EQ(sp.jump[0], 1);
  EXPECT_EQ(sp.jump[1], 2);
  EXPECT_EQ(sim.state()[0], 0.75);
  EXPECT_EQ(sim.state()[1], -1.75);
}

TEST(Geometry, SimultaneousWithinRoundingOutputsYAnd3Y) {
  // thresholds 0.1 and 0.3 on y and 3y are equal only to rounding: one instant, pair order
  System s = make(M({{1}}), M({{1}}), M({{1}, {3}}),
                  {pair(0.5, 0.5, 0.5, 0.1, 0.1, 0, 0), pair(0.5, 0.5, 0.5, 0.3, 0.3, 1, 0)});
  Simulator sim(s, V({20.0}), Eigen::MatrixXd::Zero(2, 2), opts(1.0, 8));
  sim.advance_to(1.0);
  const SpikeLog& sp = sim.spikes();
  ASSERT_EQ(sp.size(), 8u);
  for (std::size_t i = 0; i < 8; i += 2) {
    EXPECT_EQ(sp.time[i], sp.time[i + 1]);
    EXPECT_EQ(sp.pair[i], 0);
    EXPECT_EQ(sp.pair[i + 1], 1);
    EXPECT_EQ(sp.jump[i], static_cast<long long>(i + 1));
    if (i > 0) {
      EXPECT_LT(sp.time[i - 1], sp.time[i]);
    }
  }
}

TEST(Geometry, JumpLandingOnZeroOutputTakesTheSignOfTheDerivative) {
  // double integrator (exact polynomial flow); see the Python twin for the derivation
  System s = make(M({{0, 1}, {0, 0}}), M({{1}, {0}}), M({{1, 0}}), {pair(1.5, 1.5, 0.0, 1.75, 0.25)});
  Simulator sim(s, V({2.0, -0.5}), Eigen::MatrixXd::Zero(1, 2), opts(10.0, 5));
  sim.advance_to(10.0);
  const SpikeLog& sp = sim.spikes();
  ASSERT_EQ(sp.size(), 5u);
  const double t[] = {1.0, 2.0, 5.0, 6.0, 4.0 + std::sqrt(5.0)};
  const int n[] = {1, 2, 2, 1, 2};
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_NEAR(sp.time[i], t[i], 1e-12) << i;
    EXPECT_EQ(sp.neuron[i], n[i]) << i;
  }
  // landed exactly on y = 0 at the first spike: x_before(2nd) = (-0.5 * 1, -0.5)
  EXPECT_NEAR(sp.z_before[static_cast<std::size_t>(sim.flow().dim())], -0.5, 1e-15);
}

TEST(Geometry, JumpLandingOnZeroOutputThatStaysZero) {
  System s = make(M({{0, 1}, {0, 0}}), M({{1}, {0}}), M({{1, 0}}), {pair(1.0, 1.0, 0.0, 1.0, 1.0)});
  Simulator sim(s, V({1.0, 0.0}), Eigen::MatrixXd::Zero(1, 2), opts(10.0));
  EXPECT_EQ(sim.advance_to(10.0), Termination::TFinal);
  ASSERT_EQ(sim.spikes().size(), 1u);
  EXPECT_NEAR(sim.spikes().time[0], 1.0, 4 * kEps);
  EXPECT_EQ(sim.state()[0], 0.0);
  EXPECT_EQ(sim.potentials()(0, 0), 0.0);
  EXPECT_EQ(sim.potentials()(0, 1), 0.0);
}

TEST(Geometry, JumpLandingOnADoubleZeroOfTheOutput) {
  // triple integrator: lands on y = y' = 0, y'' = -3; neuron 2 reaches 0.5 at t = 2
  System s = make(M({{0, 1, 0}, {0, 0, 1}, {0, 0, 0}}), M({{1}, {0}, {0}}), M({{1, 0, 0}}),
                  {pair(2.0, 1.0, 0.0, 1.5, 0.5)});
  Simulator sim(s, V({0.5, 3.0, -3.0}), Eigen::MatrixXd::Zero(1, 2), opts(10.0, 2));
  sim.advance_to(10.0);
  ASSERT_EQ(sim.spikes().size(), 2u);
  EXPECT_EQ(sim.spikes().neuron[0], 1);
  EXPECT_EQ(sim.spikes().neuron[1], 2);
  EXPECT_NEAR(sim.spikes().time[0], 1.0, 1e-12);
  EXPECT_NEAR(sim.spikes().time[1], 2.0, 1e-12);
}

TEST(Geometry, InitialPotentialsAtOrAboveThresholdFireAtZeroInPairOrder) {
  System s = make(M({{1, 0}, {0, -1}}), Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Identity(2, 2),
                  {pair(0.1, 0.1, 0.5, 0.2, 0.3, 0, 0), pair(0.2, 0.2, 0.5, 0.4, 0.5, 1, 1)});
  Eigen::MatrixXd xi0 = M({{0.2, 0.7}, {1e3, 0.5}});
  Simulator sim(s, V({1.0, -1.0}), xi0, opts(1.0, 4));
  EXPECT_EQ(sim.advance_to(1.0), Termination::MaxJumps);
  const SpikeLog& sp = sim.spikes();
  ASSERT_EQ(sp.size(), 4u);
  const int pr[] = {0, 0, 1, 1}, nr[] = {1, 2, 1, 2};
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(sp.time[i], 0.0);
    EXPECT_EQ(sp.pair[i], pr[i]);
    EXPECT_EQ(sp.neuron[i], nr[i]);
    EXPECT_EQ(sp.jump[i], static_cast<long long>(i + 1));
  }
  // before the 4th kick: x0 - 0.1 e1 + 0.1 e1 - 0.2 e2; the run then flows on until the 5th
  // spike is due (MaxJumps leaves the state just before it)
  const Eigen::Index dim = sim.flow().dim();
  EXPECT_NEAR(sp.z_before[static_cast<std::size_t>(3 * dim)], 1.0, 1e-15);
  EXPECT_NEAR(sp.z_before[static_cast<std::size_t>(3 * dim + 1)], -1.2, 1e-15);
  EXPECT_GT(sim.time(), 0.0);
}

TEST(Geometry, PotentialOneUlpBelowThresholdThatOnlyLeaksNeverFires) {
  System s = make(M({{-1}}), M({{1}}), M({{1}}), {pair(0.1, 0.1, 0.5, 0.2, 9.0)});
  Eigen::MatrixXd xi0(1, 2);
  xi0 << std::nextafter(0.2, 0.0), 0.0;
  Simulator sim(s, V({-1.0}), xi0, opts(5.0));  // y < 0: neuron 1 leaks
  sim.advance_to(5.0);
  EXPECT_EQ(sim.spikes().size(), 0u);
}

TEST(Geometry, SlowCreepOver1e4Seconds) {
  // x' = -1e-4 x: xi1 = 1e4 (1 - e^{-1e-4 t}) reaches 1e4 (1 - e^{-1}) at t = 1e4
  const double delta = 1e4 * (1 - std::exp(-1.0));
  System s = make(M({{-1e-4}}), M({{1}}), M({{1}}), {pair(0.5, 0.5, 0.0, delta, 1e9)});
  Simulator sim(s, V({1.0}), Eigen::MatrixXd::Zero(1, 2), opts(2e4, 1));
  sim.advance_to(2e4);
  ASSERT_EQ(sim.spikes().size(), 1u);
  const long double exact = -std::log(1.0L - static_cast<long double>(delta) / 1e4L) * 1e4L;
  EXPECT_NEAR(sim.spikes().time[0], static_cast<double>(exact), 1e-6);
}

TEST(Geometry, JordanBlockFirstSpikeClosedForm) {
  // x' = [[l, 1], [0, l]] x, l = -1/2, mu = 0: y = e^{l t} (a + b t),
  // xi1 = int_0^t y = [e^{l s} ((a + b s) / l - b / l^2)]_0^t
  const long double l = -0.5L, a = 0.3L, b = 1.0L;
  auto xi = [&](long double t) {
    auto F = [&](long double s) { return std::exp(l * s) * ((a + b * s) / l - b / (l * l)); };
    return F(t) - F(0);
  };
  System s = make(M({{-0.5, 1}, {0, -0.5}}), M({{0}, {1}}), M({{1, 0}}), {pair(0.2, 0.3, 0.0, 0.05, 0.08)});
  Simulator sim(s, V({0.3, 1.0}), Eigen::MatrixXd::Zero(1, 2), opts(1.0, 1));
  sim.advance_to(1.0);
  ASSERT_EQ(sim.spikes().size(), 1u);
  const long double t1 = bisect([&](long double t) { return xi(t) - 0.05L; }, 0.0L, 1.0L);
  EXPECT_NEAR(sim.spikes().time[0], static_cast<double>(t1), 1e-15);
}

// Regression (fixed in 5468279): a watched output far below the Taylor tail of the (leaking)
// potentials was searched for sign switches with the tail of the whole state as its enclosure
// radius, so |y(0)| < radius and every step "found" a zero at the search's floor width: the
// run advanced ~1e-21 s per step. A step budget (through the interrupt hook) keeps the test
// from hanging if it comes back.
TEST(Geometry, TinyOutputNextToLeakingPotentialsMakesProgress) {
  System s = make(M({{1}}), M({{1}}), M({{1}}), {pair(0.5, 0.5, 0.5, 0.5, 0.5)});
  Simulator sim(s, V({1e-30}), M({{0.3, 0.2}}), opts(1.0));
  const Termination t = sim.advance_to(1.0, [&]() { return sim.steps() > 100000; });
  EXPECT_EQ(t, Termination::TFinal);
  EXPECT_LT(sim.steps(), 1000);
}

// Regression (fixed in 5468279): events closer than half an ulp of t (but beyond the old
// simultaneity tolerance) were separate instants with equal recorded times, higher pair first.
TEST(Geometry, SpikesAtEqualRecordedTimesAreInPairOrder) {
  NeuronPair p0 = pair(1e-3, 1.0, 0.0, 0.5, 1.0), p1 = pair(0.01, 1.0, 0.0, 0.1, 1.0);
  p0.mu[1] = p1.mu[1] = 5.0;
  System s = make(M({{-0.3}}), M({{1}}), M({{1}}), {p0, p1});
  Simulator sim(s, V({20.0}), Eigen::MatrixXd::Zero(2, 2), opts(20.0, 600));
  sim.advance_to(20.0);
  const SpikeLog& sp = sim.spikes();
  for (std::size_t j = 1; j < sp.size(); ++j) {
    if (sp.time[j] == sp.time[j - 1]) {
      EXPECT_GT(2 * sp.pair[j] + sp.neuron[j], 2 * sp.pair[j - 1] + sp.neuron[j - 1]) << "spike " << j;
    }
  }
}

// Regression (introduced in 5468279, fixed in 7eba8ae): the simultaneity tolerance
// 2 eps |t| / h (in step units) exceeded 1 for a tiny step, so the "no zero" sentinel (2.0) of
// every potential passed and all neurons fired. x' = -v (v = 1 until the breakpoint t = 5),
// x0 = 5: y = -x reaches 0 at the breakpoint, which is also the end of the first advance. No
// spike is possible.
TEST(Geometry, NoSpuriousSpikesAtABreakpointThatEndsAnAdvance) {
  System s = make(M({{0}}), M({{-1}}), M({{-1}}), {pair(2.0, 2.0, 3.0, 2.0, 2.0)});
  s.E = s.B;
  s.disturbance.times = V({5.0, 15.0});
  s.disturbance.values = M({{1.0}, {0.0}});
  Simulator sim(s, V({5.0}), Eigen::MatrixXd::Zero(1, 2), opts(10.0));
  sim.advance_to(5.0);
  sim.advance_to(10.0);
  EXPECT_EQ(sim.spikes().size(), 0u);
}
