// Bindings of the batch runner: many runs on C++ threads with the GIL released. The outcome
// is a read-only BatchResult: per-run BatchOutcome objects, and the same fields as columns.
#include "bindings.hpp"

#include "neurospike/batch.hpp"
#include "neurospike/flow.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <thread>
#include <tuple>

namespace py = pybind11;
using namespace neurospike;

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

struct BatchResult {
  std::vector<BatchOutcome> outcomes;
  std::vector<std::int64_t> kept;  // runs whose spikes were kept, ascending
  bool interrupted = false;
};

// Step 1: one BatchRun per system, each taking its leading entries of the padded rows.
std::vector<BatchRun> make_runs(const std::vector<const System*>& systems,
                                const Eigen::Ref<const Eigen::MatrixXd>& initial_states,
                                const py::object& initial_potentials, const Eigen::Ref<const Eigen::VectorXd>& t_final,
                                std::int64_t max_jumps, double state_bound,
                                const Eigen::Ref<const Eigen::VectorXd>& window_start, FlowMethod flow) {
  const std::size_t R = systems.size();
  if (static_cast<std::size_t>(initial_states.rows()) != R || static_cast<std::size_t>(t_final.size()) != R ||
      static_cast<std::size_t>(window_start.size()) != R)
    throw std::invalid_argument("systems, initial_states rows, t_final and window_start must all have " +
                                std::to_string(R) + " entries");
  const bool zero_potentials = initial_potentials.is_none();
  DoubleArray xi0;
  if (!zero_potentials) {
    xi0 = DoubleArray::ensure(initial_potentials);
    if (!xi0 || xi0.ndim() != 3 || static_cast<std::size_t>(xi0.shape(0)) != R || xi0.shape(2) != 2)
      throw std::invalid_argument("initial_potentials must have shape (runs, K, 2)");
  }
  std::vector<BatchRun> runs(R);
  for (std::size_t i = 0; i < R; ++i) {
    if (systems[i] == nullptr) throw std::invalid_argument("systems[" + std::to_string(i) + "] is None");
    const Eigen::Index row = static_cast<Eigen::Index>(i);
    BatchRun& r = runs[i];
    r.system = systems[i];
    const Eigen::Index n = systems[i]->nstates();
    const Eigen::Index K = systems[i]->npairs();
    if (initial_states.cols() < n)
      throw std::invalid_argument("initial_states has " + std::to_string(initial_states.cols()) + " columns, run " +
                                  std::to_string(i) + " needs " + std::to_string(n));
    r.initial_state = initial_states.row(row).head(n).transpose();
    if (zero_potentials) {
      r.initial_potentials = Eigen::MatrixXd::Zero(K, 2);
    } else {
      if (xi0.shape(1) < K)
        throw std::invalid_argument("initial_potentials has room for " + std::to_string(xi0.shape(1)) +
                                    " pairs, run " + std::to_string(i) + " needs " + std::to_string(K));
      r.initial_potentials.resize(K, 2);
      for (Eigen::Index k = 0; k < K; ++k)
        for (int l = 0; l < 2; ++l) r.initial_potentials(k, l) = *xi0.data(static_cast<py::ssize_t>(i), k, l);
    }
    r.options.t_final = t_final[row];
    r.options.max_jumps = max_jumps;
    r.options.state_bound = state_bound;
    r.options.flow = flow;
    r.window_start = window_start[row];
  }
  return runs;
}

// Step 2: the runs whose spikes are kept.
std::vector<std::int64_t> mark_kept(std::vector<BatchRun>& runs, std::vector<std::int64_t> keep_events) {
  for (std::int64_t k : keep_events) {
    if (k < 0 || static_cast<std::size_t>(k) >= runs.size())
      throw std::invalid_argument("keep_events index " + std::to_string(k) + " is out of range");
    runs[static_cast<std::size_t>(k)].keep_events = true;
  }
  std::sort(keep_events.begin(), keep_events.end());
  keep_events.erase(std::unique(keep_events.begin(), keep_events.end()), keep_events.end());
  return keep_events;
}

// Calls progress(done, total) with the GIL held. A failing callback must not lose the runs: it
// is reported once, as a RuntimeWarning, and not called again.
class ProgressReporter {
 public:
  explicit ProgressReporter(py::object callback) : callback_(std::move(callback)) {}
  // Returns true if a Ctrl-C arrived while the callback ran (Python raised KeyboardInterrupt
  // in it): that is the user's interrupt, not a failing callback.
  bool report(std::int64_t done, std::int64_t total) {
    if (callback_.is_none() || failed_) return false;
    try {
      callback_(done, total);
    } catch (py::error_already_set& e) {
      if (e.matches(PyExc_KeyboardInterrupt)) return true;
      failed_ = true;
      const std::string msg = std::string("run_batch: the progress callback raised (") + e.what() +
                              "); progress is no longer reported, the runs go on";
      if (PyErr_WarnEx(PyExc_RuntimeWarning, msg.c_str(), 1) != 0) PyErr_Clear();
    }
    return false;
  }

 private:
  py::object callback_;
  bool failed_ = false;
};

// Step 3: the runs go on a worker pool started from a helper thread while this (the calling,
// usually main) thread waits with the GIL released, waking every 50 ms to poll for Ctrl-C and
// to report progress: Python handles signals only in the main thread, so the workers
// themselves could never see a Ctrl-C. Returns the outcomes; sets `interrupted` on Ctrl-C
// (the unfinished runs then report INTERRUPTED, the finished ones are kept).
using Runner = std::function<std::vector<BatchOutcome>(const std::function<bool()>&, std::atomic<long long>*)>;

std::vector<BatchOutcome> run_interruptible(std::size_t count, const Runner& run, ProgressReporter& progress,
                                            bool& interrupted) {
  const auto total = static_cast<std::int64_t>(count);
  std::vector<BatchOutcome> out;
  std::atomic<long long> done{0};
  std::atomic<bool> stop{false};
  std::mutex m_done;
  std::condition_variable cv_done;
  bool finished = false;
  std::exception_ptr failure;
  {
    py::gil_scoped_release release;
    std::thread runner([&]() {
      try {
        out = run([&stop]() { return stop.load(); }, &done);
      } catch (...) {
        failure = std::current_exception();
      }
      std::lock_guard<std::mutex> lock(m_done);
      finished = true;
      cv_done.notify_all();
    });
    while (true) {
      {
        std::unique_lock<std::mutex> lock(m_done);
        if (cv_done.wait_for(lock, std::chrono::milliseconds(50), [&] { return finished; })) break;
      }
      py::gil_scoped_acquire acquire;
      if (PyErr_CheckSignals() != 0) {
        PyErr_Clear();
        interrupted = true;
        stop.store(true);
      }
      if (progress.report(done.load(), total)) {
        interrupted = true;
        stop.store(true);
      }
    }
    runner.join();
  }
  if (failure) std::rethrow_exception(failure);
  if (progress.report(done.load(), total)) interrupted = true;
  return out;
}

BatchResult run_batch_binding(const std::vector<const System*>& systems,
                              const Eigen::Ref<const Eigen::MatrixXd>& initial_states,
                              const py::object& initial_potentials, const Eigen::Ref<const Eigen::VectorXd>& t_final,
                              std::int64_t max_jumps, double state_bound,
                              const Eigen::Ref<const Eigen::VectorXd>& window_start, int workers,
                              std::vector<std::int64_t> keep_events, py::object progress, FlowMethod flow) {
  std::vector<BatchRun> runs =
      make_runs(systems, initial_states, initial_potentials, t_final, max_jumps, state_bound, window_start, flow);
  BatchResult res;
  res.kept = mark_kept(runs, std::move(keep_events));
  ProgressReporter reporter(std::move(progress));
  res.outcomes = run_interruptible(
      runs.size(), [&](const std::function<bool()>& stop, std::atomic<long long>* done) {
        return run_batch(runs, workers, stop, done);
      },
      reporter, res.interrupted);
  return res;
}

// ------------------------------------------------------------------------------------ run_sweep
// An optional (rows, ...) float64 column with `per_row` values per row, or null.
const double* optional_column(const py::object& obj, DoubleArray& keep, std::size_t rows, py::ssize_t per_row,
                              const char* name) {
  if (obj.is_none()) return nullptr;
  keep = DoubleArray::ensure(obj);
  if (!keep || keep.ndim() < 1 || static_cast<std::size_t>(keep.shape(0)) != rows ||
      keep.size() != static_cast<py::ssize_t>(rows) * per_row)
    throw std::invalid_argument(std::string(name) + " must have " + std::to_string(rows) + " rows of " +
                                std::to_string(per_row) + " values");
  return keep.data();
}

BatchResult run_sweep_binding(const System& base, const py::object& initial_states, const py::object& t_final,
                              const py::object& window_start, std::int64_t max_jumps, double state_bound,
                              const py::object& alpha, const py::object& mu, const py::object& delta,
                              const py::object& initial_potentials,
                              const std::vector<std::tuple<std::string, std::int64_t, std::int64_t>>& matrix_entries,
                              const py::object& matrix_values, std::optional<RandomSignal> noise,
                              std::optional<RandomSignal> disturbance, int workers,
                              std::vector<std::int64_t> keep_events, py::object progress, FlowMethod flow) {
  DoubleArray x0 = DoubleArray::ensure(initial_states);
  if (!x0 || x0.ndim() != 2 || x0.shape(1) != base.nstates())
    throw std::invalid_argument("initial_states must have shape (rows, " + std::to_string(base.nstates()) + ")");
  SweepRows rows;
  rows.rows = static_cast<std::size_t>(x0.shape(0));
  rows.initial_states = x0.data();
  const auto K2 = static_cast<py::ssize_t>(2 * base.npairs());
  DoubleArray tf, ws, al, mu_a, de, xi0, ev;
  rows.t_final = optional_column(t_final, tf, rows.rows, 1, "t_final");
  rows.window_start = optional_column(window_start, ws, rows.rows, 1, "window_start");
  rows.alpha = optional_column(alpha, al, rows.rows, K2, "alpha");
  rows.mu = optional_column(mu, mu_a, rows.rows, K2, "mu");
  rows.delta = optional_column(delta, de, rows.rows, K2, "delta");
  rows.initial_potentials = optional_column(initial_potentials, xi0, rows.rows, K2, "initial_potentials");
  for (const auto& [m, i, j] : matrix_entries) {
    if (m.size() != 1) throw std::invalid_argument("matrix_entries: matrix '" + m + "' must be A, B or C");
    rows.entries.push_back(MatrixEntry{m[0], static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)});
  }
  if (!rows.entries.empty())
    rows.entry_values = optional_column(matrix_values, ev, rows.rows,
                                        static_cast<py::ssize_t>(rows.entries.size()), "matrix_values");
  rows.noise = noise ? &*noise : nullptr;
  rows.disturbance = disturbance ? &*disturbance : nullptr;
  rows.max_jumps = max_jumps;
  rows.state_bound = state_bound;
  rows.flow = flow;
  check_rows(base, rows);
  BatchResult res;
  std::sort(keep_events.begin(), keep_events.end());
  keep_events.erase(std::unique(keep_events.begin(), keep_events.end()), keep_events.end());
  for (std::int64_t k : keep_events)
    if (k < 0 || static_cast<std::size_t>(k) >= rows.rows)
      throw std::invalid_argument("keep_events index " + std::to_string(k) + " is out of range");
  res.kept = keep_events;
  ProgressReporter reporter(std::move(progress));
  res.outcomes = run_interruptible(
      rows.rows, [&](const std::function<bool()>& stop, std::atomic<long long>* done) {
        return run_sweep(base, rows, workers, keep_events, stop, done);
      },
      reporter, res.interrupted);
  return res;
}

std::vector<std::int64_t> int64_vector(const py::object& obj, const char* name) {
  if (obj.is_none()) return {};
  auto a = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 1) throw std::invalid_argument(std::string(name) + " must be a 1-d array of integers");
  return std::vector<std::int64_t>(a.data(), a.data() + a.size());
}

std::vector<double> double_vector(const py::object& obj, const char* name) {
  if (obj.is_none()) return {};
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a || a.ndim() != 1) throw std::invalid_argument(std::string(name) + " must be a 1-d array of numbers");
  return std::vector<double>(a.data(), a.data() + a.size());
}

RandomSignal make_random_signal(double step, double amplitude, std::int64_t channels, const py::object& seed,
                                std::uint32_t stream, double t_start, std::optional<double> t_final,
                                bool zero_after, const py::object& step_rows, const py::object& amplitude_rows) {
  RandomSignal r;
  r.step = step;
  r.amplitude = amplitude;
  r.channels = static_cast<Eigen::Index>(channels);
  r.seed = int64_vector(seed, "seed");
  r.stream = stream;
  r.t_start = t_start;
  if (t_final) r.t_final = *t_final;
  r.zero_after = zero_after;
  r.step_rows = double_vector(step_rows, "step_rows");
  r.amplitude_rows = double_vector(amplitude_rows, "amplitude_rows");
  return r;
}

void bind_random_signal(py::module_& m) {
  py::class_<RandomSignal>(m, "RandomSignal", R"doc(
A noise or disturbance that run_sweep draws for every row, exactly as
neurospike.PiecewiseLinear.uniform_random(t_final, step, amplitude, channels=channels,
t_start=t_start, seed=[seed[row], stream], after="zero" if zero_after else "hold") draws it.
t_final None: the row's t_final. step_rows / amplitude_rows: per-row values, or None.
)doc")
      .def(py::init(&make_random_signal), py::kw_only(), py::arg("step"), py::arg("amplitude"), py::arg("channels"),
           py::arg("seed"), py::arg("stream"), py::arg("t_start") = 0.0, py::arg("t_final") = py::none(),
           py::arg("zero_after") = false, py::arg("step_rows") = py::none(), py::arg("amplitude_rows") = py::none())
      .def_readonly("step", &RandomSignal::step, "Spacing of the breakpoints (when step_rows is empty).")
      .def_readonly("amplitude", &RandomSignal::amplitude, "Half-width (when amplitude_rows is empty).")
      .def_readonly("stream", &RandomSignal::stream, "Second seed word (0 disturbance, 1 noise).")
      .def_property_readonly(
          "rows", [](const RandomSignal& r) { return r.seed.size(); }, "Number of rows (seeds).");
}

// Columns of a BatchResult, built on access.
template <typename T, typename F>
py::array_t<T> column(const BatchResult& r, F field) {
  py::array_t<T> a(static_cast<py::ssize_t>(r.outcomes.size()));
  T* out = a.mutable_data();
  for (std::size_t i = 0; i < r.outcomes.size(); ++i) out[i] = static_cast<T>(field(r.outcomes[i]));
  return a;
}

py::object error_or_none(const BatchOutcome& o) {
  return o.error.empty() ? py::object(py::none()) : py::object(py::str(o.error));
}

const BatchOutcome& outcome_at(const BatchResult& r, std::int64_t i) {
  const auto R = static_cast<std::int64_t>(r.outcomes.size());
  if (i < 0) i += R;
  if (i < 0 || i >= R) throw py::index_error("run " + std::to_string(i) + " is out of range");
  return r.outcomes[static_cast<std::size_t>(i)];
}

void bind_outcome(py::module_& m) {
  py::class_<BatchOutcome>(m, "BatchOutcome", "The outcome of one run of run_batch (read-only).")
      .def_property_readonly(
          "termination", [](const BatchOutcome& o) { return o.termination; },
          "Why the run stopped (RUNNING for a run that could not be made).")
      .def_readonly("metrics", &BatchOutcome::metrics, "The run's Metrics.")
      .def_readonly("t_end", &BatchOutcome::t_end, "Time reached.")
      .def_property_readonly(
          "steps", [](const BatchOutcome& o) { return static_cast<std::int64_t>(o.steps); }, "Flow steps taken.")
      .def_readonly("flow", &BatchOutcome::flow,
                    "The flow method the run took (TAYLOR, MODAL or BLOCK; AUTO for a run that could not be made).")
      .def_readonly("final_state", &BatchOutcome::final_state, "State x at t_end (n,).")
      .def_property_readonly("error", &error_or_none, "None, or why the run could not be made.")
      .def_property_readonly(
          "spike_times",
          [](const BatchOutcome& o) {
            py::array_t<double> a(static_cast<py::ssize_t>(o.spikes.size()));
            if (o.spikes.size()) std::memcpy(a.mutable_data(), o.spikes.time.data(), o.spikes.size() * sizeof(double));
            return a;
          },
          "Spike times of a kept run (empty otherwise).")
      .def_property_readonly(
          "spike_pairs", [](const BatchOutcome& o) { return to_int64(o.spikes.pair); },
          "Pair index of every spike of a kept run (int64).")
      .def_property_readonly(
          "spike_neurons", [](const BatchOutcome& o) { return to_int64(o.spikes.neuron); },
          "Neuron (1 or 2) of every spike of a kept run (int64).");
}

void bind_result(py::module_& m) {
  py::class_<BatchResult>(m, "BatchResult", R"doc(
What run_batch returns (read-only): `len(result)` runs, `result[i]` the BatchOutcome of run i,
and the same fields as columns (numpy arrays in run order), `kept` (runs whose spikes were
kept) and `interrupted` (Ctrl-C stopped the batch; unfinished runs report INTERRUPTED).
)doc")
      .def("__len__", [](const BatchResult& r) { return r.outcomes.size(); }, "Number of runs.")
      .def("__getitem__", &outcome_at, py::arg("run"), py::return_value_policy::reference_internal,
           "The BatchOutcome of run `run`.")
      .def_readonly("interrupted", &BatchResult::interrupted, "True if Ctrl-C stopped the batch.")
      .def_readonly("kept", &BatchResult::kept, "Runs whose spikes were kept (ascending).")
      .def_property_readonly(
          "termination",
          [](const BatchResult& r) {
            return column<std::int64_t>(r, [](const BatchOutcome& o) { return static_cast<int>(o.termination); });
          },
          "Int codes of Termination (int64).")
      .def_property_readonly(
          "spikes", [](const BatchResult& r) { return column<std::int64_t>(r, [](const BatchOutcome& o) { return o.metrics.spikes; }); },
          "Spikes of every run (int64).")
      .def_property_readonly(
          "steps", [](const BatchResult& r) { return column<std::int64_t>(r, [](const BatchOutcome& o) { return o.steps; }); },
          "Flow steps of every run (int64).")
      .def_property_readonly(
          "flow",
          [](const BatchResult& r) {
            return column<std::int64_t>(r, [](const BatchOutcome& o) { return static_cast<int>(o.flow); });
          },
          "Int codes of the FlowMethod every run took (int64; AUTO for a run that could not be made).")
      .def_property_readonly(
          "t_end", [](const BatchResult& r) { return column<double>(r, [](const BatchOutcome& o) { return o.t_end; }); },
          "Time reached by every run.")
      .def_property_readonly(
          "last_spike_time",
          [](const BatchResult& r) { return column<double>(r, [](const BatchOutcome& o) { return o.metrics.last_spike_time; }); },
          "Metrics.last_spike_time of every run.")
      .def_property_readonly(
          "min_isi", [](const BatchResult& r) { return column<double>(r, [](const BatchOutcome& o) { return o.metrics.min_isi; }); },
          "Metrics.min_isi of every run.")
      .def_property_readonly(
          "min_isi_window",
          [](const BatchResult& r) { return column<double>(r, [](const BatchOutcome& o) { return o.metrics.min_isi_window; }); },
          "Metrics.min_isi_window of every run.")
      .def_property_readonly(
          "max_abs_x_window",
          [](const BatchResult& r) { return column<double>(r, [](const BatchOutcome& o) { return o.metrics.max_abs_x_window; }); },
          "Metrics.max_abs_x_window of every run.")
      .def_property_readonly(
          "max_abs_y_window",
          [](const BatchResult& r) { return column<double>(r, [](const BatchOutcome& o) { return o.metrics.max_abs_y_window; }); },
          "Metrics.max_abs_y_window of every run.")
      .def_property_readonly(
          "error",
          [](const BatchResult& r) {
            py::list l;
            for (const BatchOutcome& o : r.outcomes) l.append(error_or_none(o));
            return l;
          },
          "None, or why the run could not be made, for every run (the others still ran).")
      .def_property_readonly(
          "final_states",
          [](const BatchResult& r) {
            Eigen::Index n = 0;
            for (const BatchOutcome& o : r.outcomes) n = std::max(n, o.final_state.size());
            py::array_t<double> a({static_cast<py::ssize_t>(r.outcomes.size()), static_cast<py::ssize_t>(n)});
            double* out = a.mutable_data();
            for (const BatchOutcome& o : r.outcomes) {
              for (Eigen::Index i = 0; i < n; ++i)
                out[i] = i < o.final_state.size() ? o.final_state[i] : std::numeric_limits<double>::quiet_NaN();
              out += n;
            }
            return a;
          },
          "State at t_end of every run as a (runs, n_max) array, NaN-padded (NaN for a run not made).")
      .def_property_readonly(
          "failed",
          [](const BatchResult& r) {
            return column<bool>(r, [](const BatchOutcome& o) { return !o.error.empty(); });
          },
          "True for every run that could not be made (its message is in `error`).")
      .def_property_readonly(
          "final_state",
          [](const BatchResult& r) {
            py::list l;
            for (const BatchOutcome& o : r.outcomes) l.append(o.final_state);
            return l;
          },
          "State at t_end of every run (arrays of each run's own length n).");
}

}  // namespace

void bind_batch(py::module_& m) {
  bind_outcome(m);
  bind_result(m);
  bind_random_signal(m);
  m.def("run_sweep", &run_sweep_binding, py::arg("base"), py::arg("initial_states"), py::kw_only(),
        py::arg("t_final"), py::arg("window_start"), py::arg("max_jumps"), py::arg("state_bound"),
        py::arg("alpha") = py::none(), py::arg("mu") = py::none(), py::arg("delta") = py::none(),
        py::arg("initial_potentials") = py::none(),
        py::arg("matrix_entries") = std::vector<std::tuple<std::string, std::int64_t, std::int64_t>>{},
        py::arg("matrix_values") = py::none(), py::arg("noise") = py::none(), py::arg("disturbance") = py::none(),
        py::arg("workers") = 0, py::arg("keep_events") = std::vector<std::int64_t>{},
        py::arg("progress") = py::none(), py::arg("flow") = FlowMethod::Auto,
        R"doc(
Run the rows of a sweep given as columns on `workers` C++ threads (0: all cores) with the GIL
released: each row's System is `base` with its own values, made on the worker thread.

initial_states: (rows, n); t_final, window_start: (rows,); alpha, mu, delta,
initial_potentials: (rows, K, 2) or None (the base's values; zero potentials);
matrix_entries: [("A"|"B"|"C", i, j)] with matrix_values (rows, len(matrix_entries));
noise, disturbance: RandomSignal drawn per row (replacing the base's), or None; max_jumps,
state_bound: for every row; keep_events, progress, flow: as in run_batch.

Returns a BatchResult. A row whose values are invalid (delta <= 0, say) has its message in
`error` and never stops the others; a columns' shape that does not fit the base raises
ValueError before any row runs.
)doc");
  m.def("run_batch", &run_batch_binding, py::arg("systems"), py::arg("initial_states"), py::kw_only(),
        py::arg("initial_potentials") = py::none(), py::arg("t_final"), py::arg("max_jumps"), py::arg("state_bound"),
        py::arg("window_start"), py::arg("workers") = 0, py::arg("keep_events") = std::vector<std::int64_t>{},
        py::arg("progress") = py::none(), py::arg("flow") = FlowMethod::Auto,
        R"doc(
Run many independent simulations on `workers` C++ threads (0: all cores) with the GIL
released, keeping only per-run metrics.

systems: list of System (one per run, may repeat); initial_states: (runs, n_max) with each
run taking its first n entries; initial_potentials: (runs, K_max, 2) or None (zeros);
t_final, window_start: (runs,); max_jumps, state_bound: for every run; keep_events: indices
of runs whose spikes are kept; progress: callable(done, total) called about every 0.05 s and
at the end (if it raises, a RuntimeWarning says so and it is not called again; the runs are
kept); flow: the FlowMethod of every run (AUTO: each run's own choice, reported in
`BatchResult.flow`; a forced method that refuses a run's plant fails that run with the reason
in `error`).

Returns a BatchResult. A run that could not be made (bad input) has its message in `error`
and never stops the others.
)doc");
}
