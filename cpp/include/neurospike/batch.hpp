// Many independent simulations on a thread pool, summarised by their metrics.
#pragma once

#include "neurospike/random_signal.hpp"
#include "neurospike/simulator.hpp"
#include "neurospike/system.hpp"

#include <Eigen/Dense>

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace neurospike {

struct BatchRun {
  const System* system = nullptr;  // not owned; may be shared by many runs
  Eigen::VectorXd initial_state;
  Eigen::MatrixXd initial_potentials;  // (K, 2)
  Options options;
  double window_start = 0.0;
  bool keep_events = false;  // keep this run's spikes (for a few selected runs)
};

struct BatchOutcome {
  Termination termination = Termination::Running;
  Metrics metrics;
  double t_end = 0.0;
  long long steps = 0;
  FlowMethod flow = FlowMethod::Auto;  // the flow method the run took (Auto: not made)
  Eigen::VectorXd final_state;
  std::string error;  // non-empty if the run could not be made (bad input); others go on
  SpikeLog spikes;    // filled only for keep_events runs
};

// Runs every job; `workers` threads (<= 0: hardware concurrency). A run that throws records
// its message in `error` and never stops the others. `interrupted` is polled by the runs (from
// worker threads, so it must be thread-safe); once it returns true, runs not yet finished end
// with Termination::Interrupted. `done`, if given, counts finished runs for progress reports.
std::vector<BatchOutcome> run_batch(const std::vector<BatchRun>& runs, int workers,
                                    const std::function<bool()>& interrupted = {},
                                    std::atomic<long long>* done = nullptr);

// ---------------------------------------------------------------------------------- sweeps
// A sweep's rows as columns: each row's System is the base with some entries replaced, made on
// the worker thread that runs it, so the caller builds no object per row.

// One entry of A, B or C that the sweep varies.
struct MatrixEntry {
  char matrix = 'A';  // 'A', 'B' or 'C'
  Eigen::Index row = 0, col = 0;
};

// A noise or disturbance drawn per row, as PiecewiseLinear.uniform_random(t_final, step,
// amplitude, channels=, t_start=, seed=[seed, stream]) draws it (see random_signal.hpp).
struct RandomSignal {
  double step = 0.01, amplitude = 0.0, t_start = 0.0;
  double t_final = std::numeric_limits<double>::quiet_NaN();  // NaN: the row's t_final
  Eigen::Index channels = 1;
  bool zero_after = false;
  std::uint32_t stream = 0;            // second seed word: 0 disturbance, 1 noise
  std::vector<std::int64_t> seed;      // per row (required, >= 0)
  std::vector<double> step_rows;       // per row, or empty: `step`
  std::vector<double> amplitude_rows;  // per row, or empty: `amplitude`
};

// Layouts are row-major; a null pointer keeps the base's value. Not owned.
struct SweepRows {
  std::size_t rows = 0;
  const double* initial_states = nullptr;      // (rows, n), required
  const double* t_final = nullptr;             // (rows), required
  const double* window_start = nullptr;        // (rows), required
  const double* initial_potentials = nullptr;  // (rows, K, 2); null: zeros
  const double* alpha = nullptr;               // (rows, K, 2)
  const double* mu = nullptr;                  // (rows, K, 2)
  const double* delta = nullptr;               // (rows, K, 2)
  std::vector<MatrixEntry> entries;
  const double* entry_values = nullptr;        // (rows, entries.size())
  const RandomSignal* noise = nullptr;         // replaces the base's noise
  const RandomSignal* disturbance = nullptr;   // replaces the base's disturbance (E stays the base's)
  long long max_jumps = std::numeric_limits<long long>::max();
  double state_bound = std::numeric_limits<double>::infinity();
  FlowMethod flow = FlowMethod::Auto;  // for every row (a row that refuses a forced one fails)
};

// Throws std::invalid_argument if the columns do not fit the base (entry out of range, no
// seeds for a random signal, missing required column). Checked once, before any row runs.
void check_rows(const System& base, const SweepRows& rows);

// Row i's System (throws std::invalid_argument for a bad value of that row).
System row_system(const System& base, const SweepRows& rows, std::size_t i);

// Runs every row as run_batch runs its jobs: a row whose System or options are invalid records
// the message in `error` and the others go on. `keep_events`: rows whose spikes are kept.
std::vector<BatchOutcome> run_sweep(const System& base, const SweepRows& rows, int workers,
                                    const std::vector<std::int64_t>& keep_events = {},
                                    const std::function<bool()>& interrupted = {},
                                    std::atomic<long long>* done = nullptr);

}  // namespace neurospike
