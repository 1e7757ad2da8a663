#include "neurospike/batch.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace neurospike {

namespace {

// The worker pool shared by run_batch and run_sweep: `run(i, should_stop, outcome)` for every
// i < count on `workers` threads, a throwing run recording its message in outcome.error.
template <typename Run>
std::vector<BatchOutcome> run_pool(std::size_t count, int workers, const std::function<bool()>& interrupted,
                                   std::atomic<long long>* done, const Run& run) {
  std::vector<BatchOutcome> out(count);
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex poll_mutex;
  // Serialise the caller's check: it may need a lock of its own (the GIL, say).
  const std::function<bool()> should_stop = [&]() {
    if (stop.load(std::memory_order_relaxed)) return true;
    if (!interrupted) return false;
    std::lock_guard<std::mutex> lock(poll_mutex);
    if (interrupted()) stop.store(true);
    return stop.load();
  };
  auto work = [&]() {
    while (true) {
      const std::size_t i = next.fetch_add(1);
      if (i >= count) return;
      try {
        run(i, stop, should_stop, out[i]);
      } catch (const std::exception& e) {
        out[i].error = e.what();
      }
      if (done != nullptr) done->fetch_add(1);
    }
  };
  int n = workers > 0 ? workers : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  n = std::min<int>(n, static_cast<int>(std::max<std::size_t>(count, 1)));
  if (n <= 1) {
    work();
  } else {
    std::vector<std::thread> pool;
    pool.reserve(static_cast<std::size_t>(n));
    for (int t = 0; t < n; ++t) pool.emplace_back(work);
    for (auto& t : pool) t.join();
  }
  return out;
}

void simulate_into(const System& system, const Eigen::VectorXd& x0, const Eigen::MatrixXd& xi0, Options opt,
                   double window_start, bool keep_events, const std::atomic<bool>& stop,
                   const std::function<bool()>& should_stop, BatchOutcome& o) {
  opt.record = keep_events;
  Simulator sim(system, x0, xi0, opt, window_start);
  if (stop.load()) {
    o.termination = Termination::Interrupted;
  } else {
    o.termination = sim.advance_to(opt.t_final, should_stop);
  }
  o.metrics = sim.metrics();
  o.t_end = sim.time();
  o.steps = sim.steps();
  o.flow = sim.flow().method();
  o.final_state = sim.state();
  if (keep_events) o.spikes = std::move(sim.spikes());
}

Eigen::MatrixXd& matrix_of(System& s, char m) { return m == 'A' ? s.A : (m == 'B' ? s.B : s.C); }

void check_signal(const RandomSignal* sig, std::size_t rows, const char* name) {
  if (sig == nullptr) return;
  if (sig->seed.size() != rows)
    throw std::invalid_argument(std::string(name) + ": " + std::to_string(sig->seed.size()) + " seeds for " +
                                std::to_string(rows) + " rows");
  if (!sig->step_rows.empty() && sig->step_rows.size() != rows)
    throw std::invalid_argument(std::string(name) + ": step_rows must have " + std::to_string(rows) + " entries");
  if (!sig->amplitude_rows.empty() && sig->amplitude_rows.size() != rows)
    throw std::invalid_argument(std::string(name) + ": amplitude_rows must have " + std::to_string(rows) +
                                " entries");
}

PiecewiseLinear draw(const RandomSignal& sig, std::size_t i, double row_t_final) {
  const std::int64_t seed = sig.seed[i];
  if (seed < 0) throw std::invalid_argument("seed must be >= 0, got " + std::to_string(seed));
  std::vector<std::uint32_t> entropy;
  append_entropy_words(static_cast<std::uint64_t>(seed), entropy);
  append_entropy_words(sig.stream, entropy);
  return uniform_random(std::isnan(sig.t_final) ? row_t_final : sig.t_final,
                        sig.step_rows.empty() ? sig.step : sig.step_rows[i],
                        sig.amplitude_rows.empty() ? sig.amplitude : sig.amplitude_rows[i], sig.channels,
                        sig.t_start, sig.zero_after, entropy);
}

}  // namespace

std::vector<BatchOutcome> run_batch(const std::vector<BatchRun>& runs, int workers,
                                    const std::function<bool()>& interrupted,
                                    std::atomic<long long>* done) {
  return run_pool(runs.size(), workers, interrupted, done,
                  [&](std::size_t i, const std::atomic<bool>& stop, const std::function<bool()>& should_stop,
                      BatchOutcome& o) {
                    const BatchRun& r = runs[i];
                    if (r.system == nullptr) throw std::invalid_argument("run has no system");
                    simulate_into(*r.system, r.initial_state, r.initial_potentials, r.options, r.window_start,
                                  r.keep_events, stop, should_stop, o);
                  });
}

void check_rows(const System& base, const SweepRows& rows) {
  if (rows.initial_states == nullptr || rows.t_final == nullptr || rows.window_start == nullptr)
    throw std::invalid_argument("a sweep needs initial_states, t_final and window_start for every row");
  for (const MatrixEntry& e : rows.entries) {
    if (e.matrix != 'A' && e.matrix != 'B' && e.matrix != 'C')
      throw std::invalid_argument(std::string("matrix entry of unknown matrix '") + e.matrix + "' (A, B or C)");
    const Eigen::MatrixXd& M = e.matrix == 'A' ? base.A : (e.matrix == 'B' ? base.B : base.C);
    if (e.row < 0 || e.col < 0 || e.row >= M.rows() || e.col >= M.cols())
      throw std::invalid_argument(std::string(1, e.matrix) + "[" + std::to_string(e.row) + "," +
                                  std::to_string(e.col) + "] is out of range for shape (" +
                                  std::to_string(M.rows()) + ", " + std::to_string(M.cols()) + ")");
  }
  if (!rows.entries.empty() && rows.entry_values == nullptr)
    throw std::invalid_argument("matrix entries given without their values");
  check_signal(rows.noise, rows.rows, "noise");
  check_signal(rows.disturbance, rows.rows, "disturbance");
  if (rows.disturbance != nullptr && base.E.rows() != base.nstates())
    throw std::invalid_argument("a random disturbance needs the base's disturbance matrix E");
}

System row_system(const System& base, const SweepRows& rows, std::size_t i) {
  System s = base;
  const std::size_t K = base.pairs.size();
  for (std::size_t k = 0; k < K; ++k)
    for (std::size_t l = 0; l < 2; ++l) {
      const std::size_t at = (i * K + k) * 2 + l;
      NeuronPair& p = s.pairs[k];
      if (rows.alpha != nullptr) p.alpha[l] = rows.alpha[at];
      if (rows.mu != nullptr) p.mu[l] = rows.mu[at];
      if (rows.delta != nullptr) p.delta[l] = rows.delta[at];
    }
  const std::size_t E = rows.entries.size();
  bool new_A = false;
  for (std::size_t q = 0; q < E; ++q) {
    const MatrixEntry& e = rows.entries[q];
    matrix_of(s, e.matrix)(e.row, e.col) = rows.entry_values[i * E + q];
    new_A = new_A || e.matrix == 'A';
  }
  // A row of its own A keeps its own decompositions, rather than taking turns in the base's slot.
  if (new_A) s.decompositions = make_decomposition_cache();
  const double tf = rows.t_final[i];
  if (rows.noise != nullptr) {
    try {
      s.noise = draw(*rows.noise, i, tf);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("noise: ") + e.what());
    }
  }
  if (rows.disturbance != nullptr) {
    try {
      s.disturbance = draw(*rows.disturbance, i, tf);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("disturbance: ") + e.what());
    }
  }
  return s;
}

std::vector<BatchOutcome> run_sweep(const System& base, const SweepRows& rows, int workers,
                                    const std::vector<std::int64_t>& keep_events,
                                    const std::function<bool()>& interrupted, std::atomic<long long>* done) {
  check_rows(base, rows);
  std::vector<char> keep(rows.rows, 0);
  for (std::int64_t k : keep_events) {
    if (k < 0 || static_cast<std::size_t>(k) >= rows.rows)
      throw std::invalid_argument("keep_events index " + std::to_string(k) + " is out of range");
    keep[static_cast<std::size_t>(k)] = 1;
  }
  const Eigen::Index n = base.nstates();
  const Eigen::Index K = base.npairs();
  return run_pool(rows.rows, workers, interrupted, done,
                  [&](std::size_t i, const std::atomic<bool>& stop, const std::function<bool()>& should_stop,
                      BatchOutcome& o) {
                    const System s = row_system(base, rows, i);
                    const Eigen::VectorXd x0 =
                        Eigen::Map<const Eigen::VectorXd>(rows.initial_states + static_cast<Eigen::Index>(i) * n, n);
                    Eigen::MatrixXd xi0 = Eigen::MatrixXd::Zero(K, 2);
                    if (rows.initial_potentials != nullptr)
                      for (Eigen::Index k = 0; k < K; ++k)
                        for (Eigen::Index l = 0; l < 2; ++l)
                          xi0(k, l) = rows.initial_potentials[(static_cast<Eigen::Index>(i) * K + k) * 2 + l];
                    Options opt;
                    opt.t_final = rows.t_final[i];
                    opt.max_jumps = rows.max_jumps;
                    opt.state_bound = rows.state_bound;
                    opt.flow = rows.flow;
                    simulate_into(s, x0, xi0, opt, rows.window_start[i], keep[i] != 0, stop, should_stop, o);
                  });
}

}  // namespace neurospike
