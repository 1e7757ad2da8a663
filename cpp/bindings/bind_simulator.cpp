// Bindings of the simulator, its logs and the arc sampler. Long calls release the GIL.
#include "neurospike/flow.hpp"
#include "neurospike/sample.hpp"
#include "neurospike/simulator.hpp"

#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <cstring>
#include <string>

namespace py = pybind11;
using namespace neurospike;

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

template <typename T>
py::array_t<T> to_array(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
  return a;
}

// Widened copy, so that Python receives the int64 indices it uses without a second pass.
py::array_t<std::int64_t> to_int64(const std::vector<int>& v) {
  py::array_t<std::int64_t> a(static_cast<py::ssize_t>(v.size()));
  std::int64_t* out = a.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = v[i];
  return a;
}

template <typename T>
py::array_t<T> to_matrix(const std::vector<T>& v, py::ssize_t cols) {
  const py::ssize_t rows = cols > 0 ? static_cast<py::ssize_t>(v.size()) / cols : 0;
  py::array_t<T> a({rows, cols});
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
  return a;
}

py::dict take_spikes(Simulator& sim) {
  SpikeLog& log = sim.spikes();
  py::dict d;
  d["time"] = to_array(log.time);
  d["pair"] = to_int64(log.pair);
  d["neuron"] = to_int64(log.neuron);
  d["jump"] = to_array(log.jump);
  d["z_before"] = to_matrix(log.z_before, static_cast<py::ssize_t>(sim.flow().dim()));
  log.clear();
  return d;
}

// Read-only in place (NumPy's own flag): the results are the engine's record, and calling
// setflags from Python costs more per array than creating it.
template <typename A>
A read_only(A a) {
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// The spike log as a tuple (time, pair, neuron, jump, z_before) of read-only arrays, for run():
// one short run's results cross into Python several times faster as a tuple than as a dict.
py::tuple take_spike_arrays(Simulator& sim) {
  SpikeLog& log = sim.spikes();
  py::tuple t = py::make_tuple(read_only(to_array(log.time)), read_only(to_int64(log.pair)),
                               read_only(to_int64(log.neuron)), read_only(to_array(log.jump)),
                               to_matrix(log.z_before, static_cast<py::ssize_t>(sim.flow().dim())));
  log.clear();
  return t;
}

py::dict take_segments(Simulator& sim) {
  SegmentLog& log = sim.segments();
  py::dict d;
  d["time"] = to_array(log.time);
  d["z"] = to_matrix(log.z, static_cast<py::ssize_t>(sim.flow().dim()));
  d["sign"] = to_matrix(log.sign, static_cast<py::ssize_t>(sim.flow().watched().size()));
  log.clear();
  return d;
}

py::dict metrics_dict(const Simulator& s) {
  const Metrics& mt = s.metrics();
  py::dict d;
  d["spikes"] = mt.spikes;
  d["last_spike_time"] = mt.last_spike_time;
  d["min_isi"] = mt.min_isi;
  d["min_isi_window"] = mt.min_isi_window;
  d["max_abs_x_window"] = mt.max_abs_x_window;
  d["max_abs_y_window"] = mt.max_abs_y_window;
  d["window_start"] = mt.window_start;
  return d;
}

// Advance with the GIL released; Ctrl-C (polled every few thousand steps) stops the run with
// INTERRUPTED and keeps its events instead of raising.
Termination advance_released(Simulator& sim, double t) {
  bool interrupted = false;
  py::gil_scoped_release release;
  return sim.advance_to(t, [&interrupted]() {
    py::gil_scoped_acquire acquire;
    if (PyErr_CheckSignals() != 0) {
      PyErr_Clear();
      interrupted = true;
    }
    return interrupted;
  });
}

Options make_options(double t_final, long long max_jumps, double state_bound, bool record) {
  Options o;
  o.t_final = t_final;
  o.max_jumps = max_jumps;
  o.state_bound = state_bound;
  o.record = record;
  return o;
}

}  // namespace

void bind_simulator(py::module_& m) {
  py::native_enum<Termination>(m, "Termination", "enum.Enum", "Why a simulation stopped.")
      .value("RUNNING", Termination::Running, "not stopped: can be advanced further")
      .value("T_FINAL", Termination::TFinal, "t_final reached")
      .value("MAX_JUMPS", Termination::MaxJumps, "max_jumps jumps made")
      .value("STATE_BOUND", Termination::StateBound, "max |x_i| exceeded state_bound")
      .value("NON_FINITE", Termination::NonFinite, "the state overflowed")
      .value("INTERRUPTED", Termination::Interrupted, "interrupted (Ctrl-C); events so far kept")
      .finalize();

  py::class_<Simulator>(m, "Simulator", R"doc(
The hybrid arc of a System, advanced incrementally with exact event timing.

The augmented state is z = [x; xi (pair-major, neuron 1 then 2); c] where c (present only
with signals) is the time since the current signal piece began.
)doc")
      .def(py::init([](const System& system, const Eigen::VectorXd& initial_state,
                       const Eigen::MatrixXd& initial_potentials, double t_final,
                       long long max_jumps, double state_bound, bool record,
                       double window_start) {
             return std::make_unique<Simulator>(system, initial_state, initial_potentials,
                                                make_options(t_final, max_jumps, state_bound, record),
                                                window_start);
           }),
           py::arg("system"), py::arg("initial_state"), py::arg("initial_potentials"),
           py::kw_only(), py::arg("t_final"), py::arg("max_jumps"),
           py::arg("state_bound") = std::numeric_limits<double>::infinity(),
           py::arg("record") = true, py::arg("window_start") = 0.0,
           "initial_state (n,); initial_potentials (K, 2) >= 0; t_final > 0; max_jumps >= 0; "
           "state_bound > 0 stops the run when max |x_i| exceeds it; record keeps spikes and "
           "flow segments; window_start begins the window of the steady-state metrics.")
      .def(
          "advance_to",
          [](Simulator& sim, double t) { return advance_released(sim, t); },
          py::arg("t"),
          "Advance to min(t, t_final) or until the run terminates; returns the termination "
          "(RUNNING if t was reached before t_final). Releases the GIL; Ctrl-C stops promptly.")
      .def("take_spikes", &take_spikes,
           "Spikes recorded since the last call, as a dict of arrays (time, pair, neuron, jump, "
           "z_before (N, dim)); clears them from the simulator.")
      .def("take_segments", &take_segments,
           "Flow segment starts recorded since the last call (time, z (S, dim), sign (S, "
           "watched)); clears them from the simulator.")
      .def_property_readonly("time", &Simulator::time)
      .def_property_readonly("jumps", &Simulator::jumps)
      .def_property_readonly("steps", &Simulator::steps)
      .def_property_readonly("termination", &Simulator::termination)
      .def_property_readonly("state", &Simulator::state)
      .def_property_readonly("potentials", &Simulator::potentials)
      .def_property_readonly("augmented_state", &Simulator::augmented_state)
      .def_property_readonly("dim", [](const Simulator& s) { return s.flow().dim(); })
      .def_property_readonly("watched", [](const Simulator& s) { return s.flow().watched(); })
      .def_property_readonly(
          "metrics",
          [](const Simulator& s) { return metrics_dict(s); },
          "Running summaries (kept even with record=False).");

  m.def(
      "run",
      [](const System& system, const DoubleArray& initial_state, const DoubleArray& initial_potentials,
         double t_final, long long max_jumps, double state_bound, bool record, double window_start) {
        // Arrays in and out by hand rather than through the Eigen casters, which wrap and
        // copy every argument and result through temporary NumPy arrays: on a short run
        // that was a third of the call.
        if (initial_state.ndim() != 1)
          throw std::invalid_argument("initial_state must be a vector, got " +
                                      std::to_string(initial_state.ndim()) + " dimensions");
        if (initial_potentials.ndim() != 2)
          throw std::invalid_argument("initial_potentials must have shape (K, 2), got " +
                                      std::to_string(initial_potentials.ndim()) + " dimensions");
        const Eigen::VectorXd x0 = Eigen::Map<const Eigen::VectorXd>(initial_state.data(), initial_state.shape(0));
        const Eigen::MatrixXd xi0 = Eigen::Map<const RowMajor>(
            initial_potentials.data(), initial_potentials.shape(0), initial_potentials.shape(1));
        Simulator sim(system, x0, xi0, make_options(t_final, max_jumps, state_bound, record), window_start);
        const Termination term = advance_released(sim, t_final);
        const Eigen::VectorXd& z = sim.augmented_state();
        const py::ssize_t n = system.nstates(), K = system.npairs();
        py::array_t<double> state(n), potentials({K, static_cast<py::ssize_t>(2)});
        std::memcpy(state.mutable_data(), z.data(), static_cast<std::size_t>(n) * sizeof(double));
        // z holds the potentials pair-major, neuron 1 then 2: the (K, 2) C-order layout.
        std::memcpy(potentials.mutable_data(), z.data() + n, static_cast<std::size_t>(2 * K) * sizeof(double));
        return py::make_tuple(static_cast<int>(term), sim.time(), state, potentials, metrics_dict(sim),
                              take_spike_arrays(sim),
                              record ? py::object(take_segments(sim)) : py::object(py::none()));
      },
      py::arg("system"), py::arg("initial_state"), py::arg("initial_potentials"),
      py::arg("t_final"), py::arg("max_jumps"),
      py::arg("state_bound") = std::numeric_limits<double>::infinity(), py::arg("record") = true,
      py::arg("window_start") = 0.0,
      "A whole run in one call, for short runs where crossing into Python costs as much as the "
      "run: Simulator(...).advance_to(t_final) and everything it kept, as a tuple (termination "
      "as an int code of Termination, time, state, potentials, metrics dict, spikes as a tuple "
      "(time, pair, neuron, jump, z_before) of read-only arrays, segments dict or None without "
      "record). Releases the GIL; Ctrl-C stops with INTERRUPTED.");

  m.def(
      "sample_arc",
      [](const System& system, py::array_t<double, py::array::c_style | py::array::forcecast> segment_time,
         py::array_t<double, py::array::c_style | py::array::forcecast> segment_z,
         py::array_t<std::int8_t, py::array::c_style | py::array::forcecast> segment_sign,
         double t_end, const Eigen::Ref<const Eigen::VectorXd>& times) {
        // The segment arrays are borrowed, not copied: a long run has millions of them.
        const Flow flow(system);
        const py::ssize_t S = segment_time.ndim() == 1 ? segment_time.shape(0) : -1;
        if (S < 0 || segment_z.ndim() != 2 || segment_z.shape(0) != S ||
            segment_z.shape(1) != static_cast<py::ssize_t>(flow.dim()) || segment_sign.ndim() != 2 ||
            segment_sign.shape(0) != S ||
            segment_sign.shape(1) != static_cast<py::ssize_t>(flow.watched().size()))
          throw std::invalid_argument("segment_time (S,), segment_z (S, " + std::to_string(flow.dim()) +
                                      ") and segment_sign (S, " + std::to_string(flow.watched().size()) +
                                      ") do not match");
        SegmentView v{segment_time.data(), segment_z.data(), segment_sign.data(), static_cast<std::size_t>(S)};
        Samples s;
        {
          py::gil_scoped_release release;
          s = sample_arc(system, v, t_end, times);
        }
        py::dict d;
        d["states"] = s.states;
        d["potentials"] = s.potentials;
        d["outputs"] = s.outputs;
        d["true_outputs"] = s.true_outputs;
        return d;
      },
      py::arg("system"), py::arg("segment_time"), py::arg("segment_z"), py::arg("segment_sign"),
      py::arg("t_end"), py::arg("times"),
      "Exact values at `times` of an arc recorded by Simulator (its segments): a dict of "
      "(T, n) states, (T, 2K) potentials, (T, p) measured and true outputs. Post-jump values "
      "at jump instants.");
}
