// Helpers of the closed-form flows' tests (test_modal.cpp, test_block_flow.cpp): a neuron pair,
// run options, a random piecewise-linear signal, and the comparison of a flow's spikes with the
// Taylor flow's on the same run.
#pragma once

#include "neurospike/simulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <limits>
#include <random>

namespace neurospike::testing {

inline NeuronPair pair(double alpha, double mu, double delta, int output = 0, int input = 0) {
  NeuronPair p;
  p.alpha[0] = p.alpha[1] = alpha;
  p.mu[0] = p.mu[1] = mu;
  p.delta[0] = p.delta[1] = delta;
  p.output = output;
  p.input = input;
  return p;
}

// x' = A x watched through the sum of the states, kicked along the sum, by a pair that never
// fires (threshold 1e9): a plant whose flow alone a closed-form test compares.
inline System watched_sum(const Eigen::MatrixXd& A) {
  System s;
  s.A = A;
  s.B = Eigen::MatrixXd::Ones(A.rows(), 1);
  s.C = Eigen::MatrixXd::Ones(1, A.rows());
  s.pairs = {pair(0.1, 0.5, 1e9)};
  return s;
}

inline Options opts(double t_final, FlowMethod flow, long long max_jumps = std::numeric_limits<long long>::max()) {
  Options o;
  o.t_final = t_final;
  o.flow = flow;
  o.max_jumps = max_jumps;
  return o;
}

// A piecewise-linear signal with `pieces` random pieces over [0, t_final] on `channels`.
inline PiecewiseLinear random_signal(std::mt19937& rng, int channels, int pieces, double t_final, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  PiecewiseLinear p;
  p.times.resize(pieces + 1);
  p.values.resize(pieces + 1, channels);
  for (int k = 0; k <= pieces; ++k) {
    p.times[k] = t_final * k / pieces;
    for (int c = 0; c < channels; ++c) p.values(k, c) = scale * u(rng);
  }
  p.zero_after = (rng() & 1) != 0;
  return p;
}

// Runs s from x0 on the Taylor path and on `method` to t = 1 (at most 60 spikes) and compares
// their first 20 spikes (pair, neuron, time to 1e-11); returns how many were compared.
inline std::size_t expect_same_first_spikes(const System& s, const Eigen::VectorXd& x0, int trial,
                                            FlowMethod method) {
  const Eigen::MatrixXd xi0 = Eigen::MatrixXd::Zero(s.npairs(), 2);
  Simulator a(s, x0, xi0, opts(1.0, FlowMethod::Taylor, 60));
  Simulator b(s, x0, xi0, opts(1.0, method, 60));
  a.advance_to(1.0);
  b.advance_to(1.0);
  EXPECT_TRUE(b.flow().method() == method);
  const std::size_t N = std::min<std::size_t>(20, a.spikes().size());
  EXPECT_GE(b.spikes().size(), N) << trial;
  for (std::size_t i = 0; i < std::min(N, b.spikes().size()); ++i) {
    EXPECT_EQ(a.spikes().pair[i], b.spikes().pair[i]) << trial << " " << i;
    EXPECT_EQ(a.spikes().neuron[i], b.spikes().neuron[i]) << trial << " " << i;
    EXPECT_NEAR(a.spikes().time[i], b.spikes().time[i], 1e-11) << trial << " " << i;
  }
  EXPECT_EQ(a.termination(), b.termination()) << trial;
  EXPECT_EQ(a.spikes().size(), b.spikes().size()) << trial;
  if (a.termination() == Termination::TFinal) {
    EXPECT_LE((a.state() - b.state()).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + a.state().cwiseAbs().maxCoeff())) << trial;
  }
  return N;
}

}  // namespace neurospike::testing
