#include "neurospike/system.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace neurospike {

namespace {

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument(what); }

std::string shape(const Eigen::MatrixXd& m) {
  std::ostringstream s;
  s << "(" << m.rows() << ", " << m.cols() << ")";
  return s.str();
}

void require_finite(const Eigen::MatrixXd& m, const char* name) {
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      if (!std::isfinite(m(i, j))) {
        std::ostringstream s;
        s << name << "[" << i << ", " << j << "] is not finite (" << m(i, j) << ")";
        fail(s.str());
      }
}

void validate_signal(const PiecewiseLinear& sig, const char* name, Eigen::Index channels) {
  if (sig.empty()) return;
  if (sig.values.rows() != sig.times.size()) {
    std::ostringstream s;
    s << name << " has " << sig.times.size() << " breakpoints but values of shape "
      << shape(sig.values);
    fail(s.str());
  }
  if (sig.values.cols() != channels) {
    std::ostringstream s;
    s << name << " has " << sig.values.cols() << " channels, expected " << channels;
    fail(s.str());
  }
  require_finite(sig.times, name);
  require_finite(sig.values, name);
  for (Eigen::Index k = 1; k < sig.times.size(); ++k)
    if (!(sig.times[k] > sig.times[k - 1])) {
      std::ostringstream s;
      s << name << " breakpoints must be strictly increasing: times[" << k - 1
        << "] = " << sig.times[k - 1] << ", times[" << k << "] = " << sig.times[k];
      fail(s.str());
    }
}

}  // namespace

Eigen::Index PiecewiseLinear::piece(double t) const {
  const double* begin = times.data();
  const double* end = begin + times.size();
  // upper_bound gives the first breakpoint > t; the piece starts one before it.
  return static_cast<Eigen::Index>(std::upper_bound(begin, end, t) - begin) - 1;
}

void PiecewiseLinear::value_and_slope(Eigen::Index k, double t, Eigen::Ref<Eigen::VectorXd> value,
                                      Eigen::Ref<Eigen::VectorXd> slope) const {
  const Eigen::Index last = times.size() - 1;
  if (k < 0) {
    value = values.row(0).transpose();
    slope.setZero();
  } else if (k >= last) {
    if (zero_after)
      value.setZero();
    else
      value = values.row(last).transpose();
    slope.setZero();
  } else {
    const double dt = times[k + 1] - times[k];
    slope = (values.row(k + 1) - values.row(k)).transpose() / dt;
    value = values.row(k).transpose() + slope * (t - times[k]);
  }
}

void System::validate() const {
  const Eigen::Index n = A.rows();
  if (n == 0 || A.cols() != n) fail("A must be square and non-empty, got shape " + shape(A));
  if (B.rows() != n || B.cols() == 0)
    fail("B must have " + std::to_string(n) + " rows and at least one column, got shape " +
         shape(B));
  if (C.cols() != n || C.rows() == 0)
    fail("C must have " + std::to_string(n) + " columns and at least one row, got shape " +
         shape(C));
  require_finite(A, "A");
  require_finite(B, "B");
  require_finite(C, "C");
  if (pairs.empty()) fail("at least one neuron pair is required");
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const NeuronPair& p = pairs[k];
    // Messages are composed only on failure: a Simulator validates its System on every run,
    // and formatting them up front cost more than a short run.
    const auto where = [k]() { return "pair " + std::to_string(k) + ": "; };
    for (int l = 0; l < 2; ++l) {
      const auto who = [&]() { return where() + "neuron " + std::to_string(l + 1) + " "; };
      if (!(std::isfinite(p.alpha[l]) && p.alpha[l] > 0))
        fail(who() + "alpha must be finite and > 0, got " + std::to_string(p.alpha[l]));
      if (!(std::isfinite(p.mu[l]) && p.mu[l] >= 0))
        fail(who() + "mu must be finite and >= 0, got " + std::to_string(p.mu[l]));
      if (!(std::isfinite(p.delta[l]) && p.delta[l] > 0))
        fail(who() + "delta must be finite and > 0, got " + std::to_string(p.delta[l]));
    }
    if (p.output < 0 || p.output >= C.rows())
      fail(where() + "output " + std::to_string(p.output) + " is out of range for " +
           std::to_string(C.rows()) + " outputs");
    if (p.input < 0 || p.input >= B.cols())
      fail(where() + "input " + std::to_string(p.input) + " is out of range for " +
           std::to_string(B.cols()) + " inputs");
  }
  if (!disturbance.empty()) {
    if (E.rows() != n || E.cols() != disturbance.channels())
      fail("disturbance matrix E must have shape (" + std::to_string(n) + ", " +
           std::to_string(disturbance.channels()) + "), got " + shape(E));
    require_finite(E, "E");
  }
  validate_signal(disturbance, "disturbance", disturbance.empty() ? 0 : E.cols());
  validate_signal(noise, "noise", C.rows());
}

}  // namespace neurospike
