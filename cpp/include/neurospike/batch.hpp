// Many independent simulations on a thread pool, summarised by their metrics.
#pragma once

#include "neurospike/simulator.hpp"
#include "neurospike/system.hpp"

#include <Eigen/Dense>

#include <atomic>
#include <functional>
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

}  // namespace neurospike
