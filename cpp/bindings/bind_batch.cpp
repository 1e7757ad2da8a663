// Bindings of the batch runner: many runs on C++ threads with the GIL released.
#include "neurospike/batch.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <cstring>
#include <stdexcept>
#include <string>
#include <thread>

namespace py = pybind11;
using namespace neurospike;

void bind_batch(py::module_& m) {
  m.def(
      "run_batch",
      [](const std::vector<const System*>& systems, const Eigen::Ref<const Eigen::MatrixXd>& initial_states,
         py::object initial_potentials, const Eigen::Ref<const Eigen::VectorXd>& t_final,
         long long max_jumps, double state_bound, const Eigen::Ref<const Eigen::VectorXd>& window_start,
         int workers, std::vector<long long> keep_events, py::object progress) {
        const std::size_t R = systems.size();
        if (static_cast<std::size_t>(initial_states.rows()) != R || static_cast<std::size_t>(t_final.size()) != R ||
            static_cast<std::size_t>(window_start.size()) != R)
          throw std::invalid_argument("systems, initial_states rows, t_final and window_start must all have " +
                                      std::to_string(R) + " entries");
        std::vector<BatchRun> runs(R);
        for (std::size_t i = 0; i < R; ++i) {
          if (systems[i] == nullptr) throw std::invalid_argument("systems[" + std::to_string(i) + "] is None");
          BatchRun& r = runs[i];
          r.system = systems[i];
          const Eigen::Index n = systems[i]->nstates();
          const Eigen::Index K = systems[i]->npairs();
          // Rows are padded to the widest plant; each run takes its own leading entries.
          if (initial_states.cols() < n)
            throw std::invalid_argument("initial_states has " + std::to_string(initial_states.cols()) +
                                        " columns, run " + std::to_string(i) + " needs " + std::to_string(n));
          r.initial_state = initial_states.row(static_cast<Eigen::Index>(i)).head(n).transpose();
          if (initial_potentials.is_none()) {
            r.initial_potentials = Eigen::MatrixXd::Zero(K, 2);
          } else {
            auto arr = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(initial_potentials);
            if (!arr || arr.ndim() != 3 || static_cast<std::size_t>(arr.shape(0)) != R || arr.shape(2) != 2 ||
                arr.shape(1) < K)
              throw std::invalid_argument("initial_potentials must have shape (runs, K, 2)");
            r.initial_potentials.resize(K, 2);
            for (Eigen::Index k = 0; k < K; ++k)
              for (int l = 0; l < 2; ++l) r.initial_potentials(k, l) = *arr.data(static_cast<py::ssize_t>(i), k, l);
          }
          r.options.t_final = t_final[static_cast<Eigen::Index>(i)];
          r.options.max_jumps = max_jumps;
          r.options.state_bound = state_bound;
          r.window_start = window_start[static_cast<Eigen::Index>(i)];
        }
        for (long long k : keep_events) {
          if (k < 0 || static_cast<std::size_t>(k) >= R)
            throw std::invalid_argument("keep_events index " + std::to_string(k) + " is out of range");
          runs[static_cast<std::size_t>(k)].keep_events = true;
        }
        std::vector<BatchOutcome> out;
        std::atomic<long long> done{0};
        std::atomic<bool> stop{false};
        bool interrupted = false;
        // A failing progress callback must not lose the runs: it is reported once, as a
        // RuntimeWarning, and not called again. Called with the GIL held.
        bool progress_failed = false;
        auto report = [&]() {
          if (progress.is_none() || progress_failed) return;
          try {
            progress(done.load(), static_cast<long long>(R));
          } catch (py::error_already_set& e) {
            progress_failed = true;
            const std::string msg = std::string("run_batch: the progress callback raised (") + e.what() +
                                    "); progress is no longer reported, the runs go on";
            if (PyErr_WarnEx(PyExc_RuntimeWarning, msg.c_str(), 1) != 0) PyErr_Clear();
          }
        };
        {
          // The runs go on a worker pool started from a helper thread while this (the calling,
          // usually main) thread waits with the GIL released, waking every 50 ms to poll for
          // Ctrl-C and to report progress: Python handles signals only in the main thread, so
          // the workers themselves could never see a Ctrl-C.
          std::mutex m_done;
          std::condition_variable cv_done;
          bool finished = false;
          std::exception_ptr failure;
          py::gil_scoped_release release;
          std::thread runner([&]() {
            try {
              out = run_batch(runs, workers, [&stop]() { return stop.load(); }, &done);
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
              PyErr_Clear();  // the unfinished runs report INTERRUPTED; the finished ones are kept
              interrupted = true;
              stop.store(true);
            }
            report();
          }
          runner.join();
          if (failure) std::rethrow_exception(failure);
        }
        report();
        // Columnar results.
        py::array_t<int> term(static_cast<py::ssize_t>(R));
        py::array_t<long long> spikes(static_cast<py::ssize_t>(R)), steps(static_cast<py::ssize_t>(R));
        py::array_t<double> t_end(static_cast<py::ssize_t>(R)), last(static_cast<py::ssize_t>(R)),
            min_isi(static_cast<py::ssize_t>(R)), min_isi_w(static_cast<py::ssize_t>(R)),
            max_x(static_cast<py::ssize_t>(R)), max_y(static_cast<py::ssize_t>(R));
        py::list errors, finals, kept;
        for (std::size_t i = 0; i < R; ++i) {
          const BatchOutcome& o = out[i];
          const py::ssize_t q = static_cast<py::ssize_t>(i);
          term.mutable_at(q) = static_cast<int>(o.termination);
          spikes.mutable_at(q) = o.metrics.spikes;
          steps.mutable_at(q) = o.steps;
          t_end.mutable_at(q) = o.t_end;
          last.mutable_at(q) = o.metrics.last_spike_time;
          min_isi.mutable_at(q) = o.metrics.min_isi;
          min_isi_w.mutable_at(q) = o.metrics.min_isi_window;
          max_x.mutable_at(q) = o.metrics.max_abs_x_window;
          max_y.mutable_at(q) = o.metrics.max_abs_y_window;
          errors.append(o.error.empty() ? py::object(py::none()) : py::object(py::str(o.error)));
          finals.append(o.final_state);
          if (runs[i].keep_events) {
            py::dict d;
            const SpikeLog& s = o.spikes;
            py::array_t<double> tt(static_cast<py::ssize_t>(s.size()));
            py::array_t<int> pp(static_cast<py::ssize_t>(s.size())), nn(static_cast<py::ssize_t>(s.size()));
            if (s.size()) {
              std::memcpy(tt.mutable_data(), s.time.data(), s.size() * sizeof(double));
              std::memcpy(pp.mutable_data(), s.pair.data(), s.size() * sizeof(int));
              std::memcpy(nn.mutable_data(), s.neuron.data(), s.size() * sizeof(int));
            }
            d["run"] = static_cast<long long>(i);
            d["time"] = tt;
            d["pair"] = pp;
            d["neuron"] = nn;
            kept.append(d);
          }
        }
        py::dict res;
        res["termination"] = term;
        res["spikes"] = spikes;
        res["steps"] = steps;
        res["t_end"] = t_end;
        res["last_spike_time"] = last;
        res["min_isi"] = min_isi;
        res["min_isi_window"] = min_isi_w;
        res["max_abs_x_window"] = max_x;
        res["max_abs_y_window"] = max_y;
        res["error"] = errors;
        res["final_state"] = finals;
        res["events"] = kept;
        res["interrupted"] = interrupted;
        return res;
      },
      py::arg("systems"), py::arg("initial_states"), py::kw_only(), py::arg("initial_potentials") = py::none(),
      py::arg("t_final"), py::arg("max_jumps"), py::arg("state_bound"), py::arg("window_start"),
      py::arg("workers") = 0, py::arg("keep_events") = std::vector<long long>{}, py::arg("progress") = py::none(),
      R"doc(
Run many independent simulations on `workers` C++ threads (0: all cores) with the GIL
released, keeping only per-run metrics.

systems: list of System (one per run, may repeat); initial_states: (runs, n_max) with each
run taking its first n entries; initial_potentials: (runs, K_max, 2) or None (zeros);
t_final, window_start: (runs,); keep_events: indices of runs whose spikes are returned;
progress: callable(done, total) called about every 0.05 s and at the end (if it raises, a
RuntimeWarning says so and it is not called again; the runs are kept).

Returns a dict of per-run arrays: termination (int codes of Termination), spikes, steps,
t_end, last_spike_time, min_isi, min_isi_window, max_abs_x_window, max_abs_y_window; lists
error (None or the message of a run that could not be made; the others still run) and
final_state; events (dicts for the kept runs); interrupted (Ctrl-C).
)doc");
}
