// libFuzzer target for the engine: bytes -> a small closed loop -> a bounded run -> invariants.
//
// The input is decoded into a plant with 1-4 states, 1-2 inputs and outputs, 1-3 neuron pairs
// (random wiring and parameters, with a bias towards special values: 0, +-1, equal
// parameters), initial state and potentials (some at or above threshold), optionally a
// piecewise-linear disturbance and measurement noise, and a horizon of at most 10 s. The run
// is bounded (at most 2000 jumps, |x| <= 1e8, a step budget) and advanced in 32 chunks; after
// every chunk and at the end it checks:
//   * no exception other than std::invalid_argument from the constructor (rejected input);
//   * a termination is set once t_final is reached or a limit hit;
//   * the state and potentials are finite (unless NonFinite), potentials in [-tol, delta+tol];
//   * spike times are non-decreasing, simultaneous spikes in pair order, jump counters
//     1, 2, ..., the firing neuron at or above its threshold (within tol) just before;
//   * sample_arc on the recorded segments reproduces the final state and keeps potentials in
//     [0, delta] at 64 times.
// Half the plants that admit the modal path (FlowMethod::Modal) run on it.
// A violated invariant calls abort() with a message: libFuzzer saves the input as a crash.
//
// The step budget catches runs that make no progress (the engine's interrupt hook stops them
// as Interrupted): such a crawl fails, as do spikes at equal double times out of pair order.
//
// Build and run: tools/fuzz.sh. Without libFuzzer, compile with -DNS_FUZZ_STANDALONE to get a
// main() that runs the files given on the command line (to reproduce a crash with g++).
#include "neurospike/sample.hpp"
#include "neurospike/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <vector>

using namespace neurospike;

namespace {

class Reader {
 public:
  Reader(const std::uint8_t* d, std::size_t n) : d_(d), n_(n) {}
  std::uint8_t byte() { return i_ < n_ ? d_[i_++] : 0; }
  std::uint16_t u16() {
    const unsigned lo = byte();  // two statements: the order of the reads is fixed
    const unsigned hi = byte();
    return static_cast<std::uint16_t>(lo | (hi << 8));
  }
  int pick(int count) { return static_cast<int>(byte() % static_cast<unsigned>(count)); }
  // Uniform in [lo, hi], or (one time in four) a special value from `specials`.
  double real(double lo, double hi, std::initializer_list<double> specials = {}) {
    const std::uint8_t mode = byte();
    if (specials.size() > 0 && (mode & 3) == 0)
      return *(specials.begin() + (mode >> 2) % specials.size());
    return lo + (hi - lo) * (u16() / 65535.0);
  }

 private:
  const std::uint8_t* d_;
  std::size_t n_, i_ = 0;
};

[[noreturn]] void fail(const char* what, double a = NAN, double b = NAN) {
  std::fprintf(stderr, "fuzz_engine invariant violated: %s (%.17g, %.17g)\n", what, a, b);
  std::abort();
}

bool verbose() {
  const char* s = std::getenv("NS_FUZZ_VERBOSE");
  return s != nullptr && s[0] == '1';
}

// The decoded case, as Python for neurospike (to turn a crash into a reproducer).
void print_case(const System& s, const Eigen::VectorXd& x0, const Eigen::MatrixXd& xi0, const Options& o) {
  auto mat = [](const Eigen::MatrixXd& m) {
    std::fprintf(stderr, "[");
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      std::fprintf(stderr, "[");
      for (Eigen::Index j = 0; j < m.cols(); ++j) std::fprintf(stderr, "%.17g%s", m(i, j), j + 1 < m.cols() ? ", " : "");
      std::fprintf(stderr, "]%s", i + 1 < m.rows() ? ", " : "");
    }
    std::fprintf(stderr, "]");
  };
  std::fprintf(stderr, "plant = ns.Plant(");
  mat(s.A);
  std::fprintf(stderr, ", ");
  mat(s.B);
  std::fprintf(stderr, ", ");
  mat(s.C);
  std::fprintf(stderr, ")\npairs = [");
  for (const NeuronPair& p : s.pairs)
    std::fprintf(stderr, "ns.NeuronPair(alpha=(%.17g, %.17g), mu=(%.17g, %.17g), delta=(%.17g, %.17g), output=%d, input=%d), ",
                 p.alpha[0], p.alpha[1], p.mu[0], p.mu[1], p.delta[0], p.delta[1], p.output, p.input);
  std::fprintf(stderr, "]\nx0 = ");
  mat(x0.transpose());
  std::fprintf(stderr, "[0]\nxi0 = ");
  mat(xi0);
  std::fprintf(stderr, "\nt_final = %.17g\nmax_jumps, state_bound = %lld, %g\nflow = \"%s\"\n", o.t_final, o.max_jumps,
               o.state_bound, o.flow == FlowMethod::Modal ? "modal" : "auto");
  auto pwl = [&](const char* name, const PiecewiseLinear& p) {
    if (p.empty()) {
      std::fprintf(stderr, "%s = None\n", name);
      return;
    }
    std::fprintf(stderr, "%s = ns.PiecewiseLinear(", name);
    mat(p.times.transpose());
    std::fprintf(stderr, "[0], ");
    mat(p.values);
    std::fprintf(stderr, ", after=\"%s\")\n", p.zero_after ? "zero" : "hold");
  };
  pwl("disturbance", s.disturbance);  // through E = B
  pwl("noise", s.noise);
}

void print_spikes(const SpikeLog& sp, Eigen::Index dim) {
  for (std::size_t j = 0; j < sp.size() && j < 5000; ++j) {
    std::fprintf(stderr, "spike %zu: t=%.17g pair %d neuron %d j=%lld  z_before:", j, sp.time[j], sp.pair[j], sp.neuron[j],
                 sp.jump[j]);
    for (Eigen::Index i = 0; i < dim; ++i) std::fprintf(stderr, " %.17g", sp.z_before[j * static_cast<std::size_t>(dim) + static_cast<std::size_t>(i)]);
    std::fprintf(stderr, "\n");
  }
}

PiecewiseLinear signal(Reader& in, Eigen::Index channels, double t_final, double amplitude) {
  PiecewiseLinear s;
  const int m = 1 + in.pick(4);
  s.times.resize(m);
  s.values.resize(m, channels);
  double t = in.real(-0.5, 0.5 * t_final);
  for (int k = 0; k < m; ++k) {
    s.times[k] = t;
    t += in.real(1e-3, t_final);
    for (Eigen::Index c = 0; c < channels; ++c) s.values(k, c) = in.real(-amplitude, amplitude, {0.0});
  }
  s.zero_after = (in.byte() & 1) != 0;
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Reader in(data, size);
  const Eigen::Index n = 1 + in.pick(4), m = 1 + in.pick(2), p = 1 + in.pick(2);
  const int K = 1 + in.pick(3);
  System s;
  s.A.resize(n, n);
  s.B.resize(n, m);
  s.C.resize(p, n);
  const double shift = in.real(-0.5, 2.0, {0.0});
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) s.A(i, j) = in.real(-3.0, 3.0, {0.0, 1.0, -1.0}) - (i == j ? shift : 0.0);
  for (Eigen::Index i = 0; i < s.B.size(); ++i) s.B.data()[i] = in.real(-2.0, 2.0, {0.0, 1.0, -1.0});
  for (Eigen::Index i = 0; i < s.C.size(); ++i) s.C.data()[i] = in.real(-2.0, 2.0, {0.0, 1.0, -1.0});
  Eigen::MatrixXd xi0(K, 2);
  for (int k = 0; k < K; ++k) {
    NeuronPair pr;
    if (k > 0 && (in.byte() & 7) == 0) {
      pr = s.pairs.back();  // an identical copy: simultaneous spikes
    } else {
      for (int l = 0; l < 2; ++l) {
        pr.alpha[l] = in.real(0.01, 2.0, {0.5, 1.0});
        pr.mu[l] = in.real(0.0, 3.0, {0.0, 0.5});
        pr.delta[l] = in.real(1e-3, 2.0, {0.1, 1.0});
      }
      if (in.byte() & 1) {  // symmetric pair
        pr.alpha[1] = pr.alpha[0];
        pr.mu[1] = pr.mu[0];
        pr.delta[1] = pr.delta[0];
      }
      pr.output = in.pick(static_cast<int>(p));
      pr.input = in.pick(static_cast<int>(m));
    }
    s.pairs.push_back(pr);
    for (int l = 0; l < 2; ++l) xi0(k, l) = pr.delta[l] * in.real(0.0, 1.5, {0.0, 1.0});
  }
  Eigen::VectorXd x0(n);
  for (Eigen::Index i = 0; i < n; ++i) x0[i] = in.real(-5.0, 5.0, {0.0, 1.0});
  Options opt;
  opt.t_final = in.real(0.01, 10.0);
  opt.max_jumps = 2000;
  opt.state_bound = 1e8;
  opt.record = true;
  const std::uint8_t sig = in.byte();
  if (sig & 1) {
    s.E = s.B;
    s.disturbance = signal(in, m, opt.t_final, 1.0);
  }
  if (sig & 2) s.noise = signal(in, p, opt.t_final, 0.2);
  // Half the plants that admit it take the modal path (Auto takes it only for stiff ones):
  // its exponential terms, forced modes, shortened steps at zeros and kept modes, fuzzed too.
  if (in.byte() & 1) {
    try {
      s.validate();
      (void)make_flow(s, FlowMethod::Modal);  // throws where the plant refuses the modal path
      opt.flow = FlowMethod::Modal;
    } catch (const std::invalid_argument&) {
    }
  }

  const double tol_rel = 1e-9;
  auto tol = [&](double delta) { return tol_rel * std::max(1.0, delta); };

  try {
    Simulator sim(s, x0, xi0, opt);
    // Step budget: t_final / max_step steps are enough for the flow, a few per jump for events
    // (and the piecewise-linear breakpoints); 20x that plus slack before calling it a crawl.
    const double max_step = sim.flow().max_step();
    const double flow_steps = std::isfinite(max_step) ? opt.t_final / max_step : 1.0;
    const long long budget = static_cast<long long>(std::min(1e7, 20.0 * flow_steps + 50000.0));
    bool crawled = false;
    auto over_budget = [&]() {
      if (sim.steps() > budget) crawled = true;
      return crawled;
    };
    const int chunks = 32;
    Termination term = Termination::Running;
    for (int c = 1; c <= chunks && term == Termination::Running; ++c) {
      term = sim.advance_to(opt.t_final * c / chunks, over_budget);
      if (term == Termination::Interrupted) break;
      const Eigen::VectorXd& z = sim.augmented_state();
      if (term != Termination::NonFinite)
        for (Eigen::Index i = 0; i < z.size(); ++i)
          if (!std::isfinite(z[i])) fail("non-finite state without NonFinite", static_cast<double>(i), z[i]);
      if (term == Termination::NonFinite) break;
      const Eigen::MatrixXd xi = sim.potentials();
      for (int k = 0; k < K; ++k)
        for (int l = 0; l < 2; ++l) {
          const double d = s.pairs[static_cast<std::size_t>(k)].delta[l];
          if (xi(k, l) < -tol(d)) fail("negative potential", xi(k, l), d);
          if (sim.time() > 0 && xi(k, l) > d + tol(d)) fail("potential above threshold after a step", xi(k, l), d);
        }
      if (c < chunks && term == Termination::Running && sim.time() != opt.t_final * c / chunks)
        fail("advance_to stopped early without a termination", sim.time(), opt.t_final * c / chunks);
    }
    if (crawled) {
      fail("no progress: step budget exhausted", static_cast<double>(sim.steps()), sim.time());
    }
    if (term == Termination::Running) fail("no termination at t_final", sim.time(), opt.t_final);
    if (term == Termination::TFinal && sim.time() != opt.t_final) fail("TFinal before t_final", sim.time(), opt.t_final);
    if (term == Termination::MaxJumps && sim.jumps() != opt.max_jumps) fail("MaxJumps with fewer jumps");
    if (term == Termination::StateBound && !(sim.state().cwiseAbs().maxCoeff() > opt.state_bound))
      fail("StateBound within the bound", sim.state().cwiseAbs().maxCoeff(), opt.state_bound);

    // the spike log
    const SpikeLog& sp = sim.spikes();
    const Eigen::Index dim = sim.flow().dim();
    if (verbose()) {
      print_case(s, x0, xi0, opt);
      std::fprintf(stderr, "termination %s at t = %.17g after %lld steps\n", to_string(term), sim.time(), sim.steps());
      print_spikes(sp, dim);
    }
    if (static_cast<long long>(sp.size()) != sim.jumps()) fail("spike log size != jumps");
    for (std::size_t j = 0; j < sp.size(); ++j) {
      if (sp.jump[j] != static_cast<long long>(j + 1)) fail("jump counter", static_cast<double>(sp.jump[j]));
      if (j > 0) {
        if (sp.time[j] < sp.time[j - 1]) fail("spike times decrease", sp.time[j - 1], sp.time[j]);
        if (sp.time[j] == sp.time[j - 1] &&
            !(2 * sp.pair[j] + sp.neuron[j] > 2 * sp.pair[j - 1] + sp.neuron[j - 1]))
          fail("spikes at equal times out of pair order", sp.pair[j], sp.neuron[j]);
      }
      const NeuronPair& pr = s.pairs[static_cast<std::size_t>(sp.pair[j])];
      const int l = sp.neuron[j] - 1;
      const double xi_b = sp.z_before[j * static_cast<std::size_t>(dim) + static_cast<std::size_t>(n + 2 * sp.pair[j] + l)];
      if (xi_b < pr.delta[l] - tol(pr.delta[l])) fail("fired below threshold", xi_b, pr.delta[l]);
      if (sp.time[j] > 0 && xi_b > pr.delta[l] + tol(pr.delta[l])) fail("fired late (above threshold)", xi_b, pr.delta[l]);
    }

    // The same run in one call: the chunks above must not have changed a single bit.
    {
      Simulator one(s, x0, xi0, opt);
      const Termination t1 = one.advance_to(opt.t_final);
      if (t1 != term) fail("one call ends otherwise than 32 chunks", static_cast<double>(t1), static_cast<double>(term));
      const SpikeLog& sp1 = one.spikes();
      if (sp1.size() != sp.size()) fail("one call and 32 chunks spike differently", static_cast<double>(sp1.size()),
                                        static_cast<double>(sp.size()));
      for (std::size_t j = 0; j < sp.size(); ++j)
        if (sp1.time[j] != sp.time[j] || sp1.pair[j] != sp.pair[j] || sp1.neuron[j] != sp.neuron[j])
          fail("one call and 32 chunks: a spike differs", sp1.time[j], sp.time[j]);
      for (Eigen::Index i = 0; i < one.augmented_state().size(); ++i)
        if (!(one.augmented_state()[i] == sim.augmented_state()[i]) &&
            !(std::isnan(one.augmented_state()[i]) && std::isnan(sim.augmented_state()[i])))
          fail("one call and 32 chunks: final states differ", one.augmented_state()[i], sim.augmented_state()[i]);
    }

    // the sampler on the recorded segments
    const SegmentLog& seg = sim.segments();
    if (seg.size() > 0 && term != Termination::NonFinite && std::isfinite(sim.time())) {
      const double t_end = sim.time();
      Eigen::VectorXd times(65);
      for (int q = 0; q <= 64; ++q) times[q] = seg.time.front() + (t_end - seg.time.front()) * q / 64.0;
      times[64] = t_end;
      const Samples smp = sample_arc(s, view(seg), t_end, times);
      for (Eigen::Index q = 0; q < times.size(); ++q)
        for (int k = 0; k < K; ++k)
          for (int l = 0; l < 2; ++l) {
            const double d = s.pairs[static_cast<std::size_t>(k)].delta[l];
            const double v = smp.potentials(q, 2 * k + l);
            if (!std::isfinite(v)) fail("sampled potential not finite", v, times[q]);
            if (v < -tol(d) || (times[q] > 0 && v > d + tol(d))) fail("sampled potential out of [0, delta]", v, d);
          }
      // the end of the arc, a jump at t_end included: the sampler's final state is the simulator's
      const Eigen::VectorXd x_end = sim.state();
      for (Eigen::Index i = 0; i < n; ++i) {
        const double a = smp.states(64, i), b = x_end[i];
        if (!(std::abs(a - b) <= 1e-9 * (1.0 + std::abs(b))))
          fail("sample_arc(t_end) != final state", a, b);
      }
    }
  } catch (const std::invalid_argument&) {
    return 0;  // rejected input (e.g. a signal breakpoint problem): fine
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_engine: unexpected exception: %s\n", e.what());
    std::abort();
  }
  return 0;
}

#ifdef NS_FUZZ_STANDALONE
// Run the given input files (or 1000 pseudo-random inputs) without libFuzzer.
int main(int argc, char** argv) {
  if (argc > 1) {
    for (int a = 1; a < argc; ++a) {
      std::FILE* f = std::fopen(argv[a], "rb");
      if (!f) continue;
      std::vector<std::uint8_t> buf;
      int ch;
      while ((ch = std::fgetc(f)) != EOF) buf.push_back(static_cast<std::uint8_t>(ch));
      std::fclose(f);
      LLVMFuzzerTestOneInput(buf.data(), buf.size());
      std::printf("%s: ok\n", argv[a]);
    }
    return 0;
  }
  std::uint64_t x = 88172645463325252ull;
  std::vector<std::uint8_t> buf(256);
  for (int r = 0; r < 1000; ++r) {
    for (auto& b : buf) {
      x ^= x << 13;
      x ^= x >> 7;
      x ^= x << 17;
      b = static_cast<std::uint8_t>(x);
    }
    if (const char* dump = std::getenv("NS_FUZZ_DUMP")) {  // keep the input being run
      if (std::FILE* f = std::fopen(dump, "wb")) {
        std::fwrite(buf.data(), 1, buf.size(), f);
        std::fclose(f);
      }
    }
    LLVMFuzzerTestOneInput(buf.data(), buf.size());
  }
  std::printf("1000 random inputs: ok\n");
  return 0;
}
#endif
