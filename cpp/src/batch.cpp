#include "neurospike/batch.hpp"

#include <algorithm>
#include <exception>
#include <mutex>
#include <thread>

namespace neurospike {

std::vector<BatchOutcome> run_batch(const std::vector<BatchRun>& runs, int workers,
                                    const std::function<bool()>& interrupted,
                                    std::atomic<long long>* done) {
  std::vector<BatchOutcome> out(runs.size());
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex poll_mutex;
  // Serialise the caller's check: it may need a lock of its own (the GIL, say).
  auto should_stop = [&]() {
    if (stop.load(std::memory_order_relaxed)) return true;
    if (!interrupted) return false;
    std::lock_guard<std::mutex> lock(poll_mutex);
    if (interrupted()) stop.store(true);
    return stop.load();
  };
  auto work = [&]() {
    while (true) {
      const std::size_t i = next.fetch_add(1);
      if (i >= runs.size()) return;
      const BatchRun& r = runs[i];
      BatchOutcome& o = out[i];
      try {
        if (r.system == nullptr) throw std::invalid_argument("run has no system");
        Options opt = r.options;
        opt.record = r.keep_events;
        Simulator sim(*r.system, r.initial_state, r.initial_potentials, opt, r.window_start);
        if (stop.load()) {
          o.termination = Termination::Interrupted;
        } else {
          o.termination = sim.advance_to(opt.t_final, should_stop);
        }
        o.metrics = sim.metrics();
        o.t_end = sim.time();
        o.steps = sim.steps();
        o.final_state = sim.state();
        if (r.keep_events) o.spikes = std::move(sim.spikes());
      } catch (const std::exception& e) {
        o.error = e.what();
      }
      if (done != nullptr) done->fetch_add(1);
    }
  };
  int n = workers > 0 ? workers : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  n = std::min<int>(n, static_cast<int>(std::max<std::size_t>(runs.size(), 1)));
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

}  // namespace neurospike
