// Bindings of the simulator, its logs, its metrics and the arc sampler. Long calls release the
// GIL. Every index or count crosses as a 64-bit integer (numpy int64, Python int).
#include "bindings.hpp"

#include "neurospike/flow.hpp"
#include "neurospike/sample.hpp"
#include "neurospike/simulator.hpp"

#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <limits>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>

namespace py = pybind11;
using namespace neurospike;

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using SignArray = py::array_t<std::int8_t, py::array::c_style | py::array::forcecast>;
using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

template <typename T>
py::array_t<T> to_array(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
  return a;
}

template <typename T>
py::array_t<T> to_matrix(const std::vector<T>& v, py::ssize_t cols) {
  const py::ssize_t rows = cols > 0 ? static_cast<py::ssize_t>(v.size()) / cols : 0;
  py::array_t<T> a({rows, cols});
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
  return a;
}

// Read-only in place (NumPy's own flag): the results are the engine's record, and calling
// setflags from Python costs more per array than creating it.
template <typename A>
A read_only(A a) {
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// The spike log as a tuple (time, pair, neuron, jump, z_before) of read-only arrays, cleared
// from the simulator: one short run's results cross into Python several times faster as a
// tuple than as a dict.
py::tuple take_spikes(Simulator& sim) {
  SpikeLog& log = sim.spikes();
  py::tuple t = py::make_tuple(read_only(to_array(log.time)), read_only(to_int64(log.pair)),
                               read_only(to_int64(log.neuron)), read_only(to_int64(log.jump)),
                               read_only(to_matrix(log.z_before, static_cast<py::ssize_t>(sim.flow().dim()))));
  log.clear();
  return t;
}

// The segment log as a tuple (time, z, sign, flow) of read-only arrays and the run's
// FlowMethod, cleared from the simulator.
py::tuple take_segments(Simulator& sim) {
  SegmentLog& log = sim.segments();
  py::tuple t = py::make_tuple(
      read_only(to_array(log.time)), read_only(to_matrix(log.z, static_cast<py::ssize_t>(sim.flow().dim()))),
      read_only(to_matrix(log.sign, static_cast<py::ssize_t>(sim.flow().watched().size()))), log.method);
  log.clear();
  return t;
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

Options make_options(double t_final, std::int64_t max_jumps, double state_bound, bool record,
                     FlowMethod flow = FlowMethod::Auto, bool stop_diverged = true) {
  Options o;
  o.stop_diverged = stop_diverged;
  o.flow = flow;
  o.t_final = t_final;
  o.max_jumps = max_jumps;
  o.state_bound = state_bound;
  o.record = record;
  return o;
}

// The metrics' field names, in the order of Metrics: what keys() and __iter__ give.
constexpr std::array<const char*, 8> kMetricNames = {"spikes",           "last_spike_time",  "min_isi",
                                                     "min_isi_window",   "max_abs_x_window", "max_abs_y_window",
                                                     "window_start",     "max_abs_x"};

py::object metric(const Metrics& mt, const std::string& name) {
  if (name == "spikes") return py::int_(mt.spikes);
  if (name == "last_spike_time") return py::float_(mt.last_spike_time);
  if (name == "min_isi") return py::float_(mt.min_isi);
  if (name == "min_isi_window") return py::float_(mt.min_isi_window);
  if (name == "max_abs_x_window") return py::float_(mt.max_abs_x_window);
  if (name == "max_abs_y_window") return py::float_(mt.max_abs_y_window);
  if (name == "window_start") return py::float_(mt.window_start);
  if (name == "max_abs_x") return py::float_(mt.max_abs_x);
  throw py::key_error(name);
}

std::string refusal_text(const Refusal& r) {
  if (!r) return "";
  std::string s = to_string(r.reason);
  if (!r.detail.empty()) s += ": " + r.detail;
  return s;
}

py::tuple metric_names() {
  py::tuple t(kMetricNames.size());
  for (std::size_t i = 0; i < kMetricNames.size(); ++i) t[i] = py::str(kMetricNames[i]);
  return t;
}

py::tuple run_whole(const System& system, const DoubleArray& initial_state, const DoubleArray& initial_potentials,
                    double t_final, std::int64_t max_jumps, double state_bound, bool record, double window_start,
                    FlowMethod flow, bool stop_diverged) {
  // Arrays in and out by hand rather than through the Eigen casters, which wrap and copy
  // every argument and result through temporary NumPy arrays: on a short run that was a
  // third of the call.
  if (initial_state.ndim() != 1)
    throw std::invalid_argument("initial_state must be a vector, got " + std::to_string(initial_state.ndim()) +
                                " dimensions");
  if (initial_potentials.ndim() != 2)
    throw std::invalid_argument("initial_potentials must have shape (K, 2), got " +
                                std::to_string(initial_potentials.ndim()) + " dimensions");
  const Eigen::VectorXd x0 = Eigen::Map<const Eigen::VectorXd>(initial_state.data(), initial_state.shape(0));
  const Eigen::MatrixXd xi0 =
      Eigen::Map<const RowMajor>(initial_potentials.data(), initial_potentials.shape(0), initial_potentials.shape(1));
  Simulator sim(system, x0, xi0, make_options(t_final, max_jumps, state_bound, record, flow, stop_diverged),
                window_start);
  const Termination term = advance_released(sim, t_final);
  const Eigen::VectorXd& z = sim.augmented_state();
  const py::ssize_t n = system.nstates(), K = system.npairs();
  py::array_t<double> state(n), potentials({K, static_cast<py::ssize_t>(2)});
  std::memcpy(state.mutable_data(), z.data(), static_cast<std::size_t>(n) * sizeof(double));
  // z holds the potentials pair-major, neuron 1 then 2: the (K, 2) C-order layout.
  std::memcpy(potentials.mutable_data(), z.data() + n, static_cast<std::size_t>(2 * K) * sizeof(double));
  return py::make_tuple(static_cast<int>(term), sim.time(), state, potentials, sim.metrics(), take_spikes(sim),
                        record ? py::object(take_segments(sim)) : py::object(py::none()), sim.flow().method());
}

py::dict sample_segments(const System& system, const DoubleArray& segment_time, const DoubleArray& segment_z,
                         const SignArray& segment_sign, double t_end,
                         const Eigen::Ref<const Eigen::VectorXd>& times, FlowMethod flow) {
  // The segment arrays are borrowed, not copied: a long run has millions of them. Their shape
  // is checked from the layout alone: the one flow is built by sample_arc.
  const auto dim = static_cast<py::ssize_t>(augmented_dim(system));
  const auto nw = static_cast<py::ssize_t>(watched_outputs(system).size());
  const py::ssize_t S = segment_time.ndim() == 1 ? segment_time.shape(0) : -1;
  if (S < 0 || segment_z.ndim() != 2 || segment_z.shape(0) != S || segment_z.shape(1) != dim ||
      segment_sign.ndim() != 2 || segment_sign.shape(0) != S || segment_sign.shape(1) != nw)
    throw std::invalid_argument("segment_time (S,), segment_z (S, " + std::to_string(dim) + ") and segment_sign (S, " +
                                std::to_string(nw) + ") do not match");
  SegmentView v{flow, segment_time.data(), segment_z.data(), segment_sign.data(), static_cast<std::size_t>(S)};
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
}

void bind_metrics(py::module_& m) {
  py::class_<Metrics>(m, "Metrics", R"doc(
Running summaries of a run, kept whatever `record` says (read-only).

Also reads as a mapping of its field names (`metrics["spikes"]`, `keys()`, `dict(metrics)`).
max_abs_x_window is the sup of |x_i| of the arc over t >= window_start: jump sides, step ends
and each state's turning points inside the steps; max_abs_x is the same sup over the whole run;
max_abs_y_window is taken at jump sides and step ends only.
)doc")
      .def_readonly("spikes", &Metrics::spikes, "Spikes (jumps) so far.")
      .def_readonly("last_spike_time", &Metrics::last_spike_time, "Time of the last spike (NaN before the first).")
      .def_readonly("min_isi", &Metrics::min_isi, "Smallest inter-spike time over the whole run (inf below 2 spikes).")
      .def_readonly("min_isi_window", &Metrics::min_isi_window,
                    "Smallest inter-spike time whose later spike is at t >= window_start.")
      .def_readonly("max_abs_x_window", &Metrics::max_abs_x_window, "sup |x_i| of the arc over t >= window_start (turning points included).")
      .def_readonly("max_abs_y_window", &Metrics::max_abs_y_window, "max |y_i| over t >= window_start, at jump sides and step ends.")
      .def_readonly("window_start", &Metrics::window_start, "Start of the steady-state window.")
      .def_readonly("max_abs_x", &Metrics::max_abs_x,
                    "sup |x_i| of the arc over the whole run (turning points included; NaN for a run saved "
                    "before it was kept).")
      .def("keys", [](const Metrics&) { return metric_names(); }, "The field names, in order.")
      .def("__getitem__", &metric, py::arg("name"), "The field `name`; KeyError for another name.")
      .def(
          "get",
          [](const Metrics& mt, const std::string& name, py::object default_value) {
            for (const char* k : kMetricNames)
              if (name == k) return metric(mt, name);
            return default_value;
          },
          py::arg("name"), py::arg("default") = py::none(), "The field `name`, or `default` for another name.")
      .def(
          "__contains__",
          [](const Metrics&, const std::string& name) {
            for (const char* k : kMetricNames)
              if (name == k) return true;
            return false;
          },
          py::arg("name"), "True for a field name.")
      .def("__iter__", [](const Metrics&) { return py::iter(metric_names()); }, "Iterate over the field names.")
      .def("__len__", [](const Metrics&) { return kMetricNames.size(); }, "Number of fields.")
      .def(
          "as_dict",
          [](const Metrics& mt) {
            py::dict d;
            for (const char* k : kMetricNames) d[k] = metric(mt, k);
            return d;
          },
          "The fields as a dict.")
      .def("__repr__",
           [](const Metrics& mt) {
             std::string s = "Metrics(";
             for (std::size_t i = 0; i < kMetricNames.size(); ++i)
               s += std::string(i ? ", " : "") + kMetricNames[i] + "=" + py::repr(metric(mt, kMetricNames[i])).cast<std::string>();
             return s + ")";
           })
      .def(py::pickle(
          [](const Metrics& mt) {
            return py::make_tuple(mt.spikes, mt.last_spike_time, mt.min_isi, mt.min_isi_window, mt.max_abs_x_window,
                                  mt.max_abs_y_window, mt.window_start, mt.max_abs_x);
          },
          [](const py::tuple& t) {
            // Seven entries: a run saved before max_abs_x was kept, which is then unknown.
            if (t.size() != kMetricNames.size() && t.size() != 7)
              throw std::invalid_argument("Metrics: a pickled state has 8 entries (7 before max_abs_x)");
            Metrics mt;
            mt.spikes = t[0].cast<long long>();
            mt.last_spike_time = t[1].cast<double>();
            mt.min_isi = t[2].cast<double>();
            mt.min_isi_window = t[3].cast<double>();
            mt.max_abs_x_window = t[4].cast<double>();
            mt.max_abs_y_window = t[5].cast<double>();
            mt.window_start = t[6].cast<double>();
            mt.max_abs_x = t.size() > 7 ? t[7].cast<double>() : std::numeric_limits<double>::quiet_NaN();
            return mt;
          }));
}

}  // namespace

py::array_t<std::int64_t> to_int64(const std::vector<int>& v) {
  py::array_t<std::int64_t> a(static_cast<py::ssize_t>(v.size()));
  std::int64_t* out = a.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = v[i];
  return a;
}

py::array_t<std::int64_t> to_int64(const std::vector<long long>& v) {
  py::array_t<std::int64_t> a(static_cast<py::ssize_t>(v.size()));
  std::int64_t* out = a.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = static_cast<std::int64_t>(v[i]);
  return a;
}

void bind_simulator(py::module_& m) {
  py::native_enum<Termination>(m, "Termination", "enum.Enum", "Why a simulation stopped.")
      .value("RUNNING", Termination::Running, "not stopped: can be advanced further")
      .value("T_FINAL", Termination::TFinal, "t_final reached")
      .value("MAX_JUMPS", Termination::MaxJumps, "max_jumps jumps made")
      .value("STATE_BOUND", Termination::StateBound, "max |x_i| exceeded state_bound")
      .value("NON_FINITE", Termination::NonFinite, "the state overflowed")
      .value("INTERRUPTED", Termination::Interrupted, "interrupted (Ctrl-C); events so far kept")
      .value("DIVERGED", Termination::Diverged,
             "the state provably outgrew what the kicks can pull back (see stop_diverged)")
      .finalize();

  {
    // The methods from the engine's METHODS table, so that a new method needs no binding.
    py::native_enum<FlowMethod> e(m, "FlowMethod", "enum.Enum", "How the flow between events is computed.");
    e.value("AUTO", FlowMethod::Auto, "MODAL where it is exact and pays, BLOCK where MODAL is not exact and BLOCK pays, else TAYLOR");
    for (const FlowMethodInfo& info : flow_methods()) {
      std::string name = info.name;
      for (char& c : name) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      e.value(name.c_str(), info.method, info.summary);
    }
    e.finalize();
  }

  bind_metrics(m);

  py::class_<Simulator>(m, "Simulator", R"doc(
The hybrid arc of a System, advanced incrementally with exact event timing.

The augmented state is z = [x; xi (pair-major, neuron 1 then 2); c] where c (present only
with signals) is the time since the current signal piece began.
)doc")
      .def(py::init([](const System& system, const Eigen::VectorXd& initial_state,
                       const Eigen::MatrixXd& initial_potentials, double t_final, std::int64_t max_jumps,
                       double state_bound, bool record, double window_start, FlowMethod flow,
                       bool stop_diverged) {
             return std::make_unique<Simulator>(
                 system, initial_state, initial_potentials,
                 make_options(t_final, max_jumps, state_bound, record, flow, stop_diverged), window_start);
           }),
           py::arg("system"), py::arg("initial_state"), py::arg("initial_potentials"), py::kw_only(),
           py::arg("t_final"), py::arg("max_jumps"), py::arg("state_bound") = std::numeric_limits<double>::infinity(),
           py::arg("record") = true, py::arg("window_start") = 0.0, py::arg("flow") = FlowMethod::Auto,
           py::arg("stop_diverged") = true,
           "initial_state (n,); initial_potentials (K, 2) >= 0; t_final > 0; max_jumps >= 0; "
           "state_bound > 0 stops the run when max |x_i| exceeds it; record keeps spikes and "
           "flow segments; window_start begins the window of the steady-state metrics; flow "
           "chooses how flows are computed (FlowMethod; ValueError if MODAL or BLOCK does not apply); "
           "stop_diverged stops the run with DIVERGED once its state provably outgrows what the "
           "kicks can pull back.")
      .def(
          "advance_to", [](Simulator& sim, double t) { return advance_released(sim, t); }, py::arg("t"),
          "Advance to min(t, t_final) or until the run terminates; returns the termination "
          "(RUNNING if t was reached before t_final). Releases the GIL; Ctrl-C stops promptly.")
      .def("take_spikes", &take_spikes,
           "Spikes recorded since the last call, as a tuple of read-only arrays (time, pair, neuron, "
           "jump, z_before (N, dim)); clears them from the simulator.")
      .def("take_segments", &take_segments,
           "Flow segment starts recorded since the last call, as a tuple (time, z (S, dim), sign (S, "
           "watched), flow) of read-only arrays and the FlowMethod the run takes (what sample_arc "
           "needs); clears them from the simulator.")
      .def_property_readonly("time", &Simulator::time, "Time reached.")
      .def_property_readonly(
          "flow", [](const Simulator& s) { return s.flow().method(); },
          "The flow method this run takes (TAYLOR, MODAL or BLOCK; AUTO resolved).")
      .def_property_readonly(
          "flow_declined", [](const Simulator& s) { return refusal_text(s.flow_declined()); },
          "With flow=AUTO, why the other method was not taken (e.g. 'defective: ...'); '' when "
          "forced or when MODAL was taken (with BLOCK taken, why MODAL was not).")
      .def_property_readonly(
          "jumps", [](const Simulator& s) { return static_cast<std::int64_t>(s.jumps()); }, "Jumps so far.")
      .def_property_readonly(
          "steps", [](const Simulator& s) { return static_cast<std::int64_t>(s.steps()); }, "Flow steps so far.")
      .def_property_readonly("termination", &Simulator::termination, "Why the run stopped, or RUNNING.")
      .def_property_readonly("state", &Simulator::state, "Plant state x (n,).")
      .def_property_readonly("potentials", &Simulator::potentials, "Potentials (K, 2).")
      .def_property_readonly("augmented_state", &Simulator::augmented_state, "z = [x; xi; c].")
      .def_property_readonly(
          "dim", [](const Simulator& s) { return static_cast<std::int64_t>(s.flow().dim()); },
          "Length of the augmented state z.")
      .def_property_readonly(
          "watched",
          [](const Simulator& s) {
            std::vector<std::int64_t> w(s.flow().watched().begin(), s.flow().watched().end());
            return w;
          },
          "Outputs watched by some pair, in the order of the sign columns of the segments.")
      .def_property_readonly(
          "metrics", [](const Simulator& s) { return s.metrics(); }, "Running summaries (kept even with record=False).");

  m.def("run", &run_whole, py::arg("system"), py::arg("initial_state"), py::arg("initial_potentials"),
        py::arg("t_final"), py::arg("max_jumps"), py::arg("state_bound") = std::numeric_limits<double>::infinity(),
        py::arg("record") = true, py::arg("window_start") = 0.0, py::arg("flow") = FlowMethod::Auto,
        py::arg("stop_diverged") = true,
        "A whole run in one call, for short runs where crossing into Python costs as much as the "
        "run: Simulator(...).advance_to(t_final) and everything it kept, as a tuple (termination "
        "as an int code of Termination, time, state, potentials, Metrics, spikes as in "
        "Simulator.take_spikes, segments as in Simulator.take_segments or None without record, the "
        "FlowMethod the run took). "
        "Positional arguments are accepted (keyword matching costs a microsecond here). Releases "
        "the GIL; Ctrl-C stops with INTERRUPTED.");

  m.def(
      "apply_jumps",
      [](const System& system, const DoubleArray& z_before, const py::array_t<std::int64_t>& pair,
         const py::array_t<std::int64_t>& neuron) {
        // z = [x; xi; c], c only with signals (flow.hpp).
        const py::ssize_t dim = static_cast<py::ssize_t>(system.nstates() + 2 * system.npairs() +
                                                         (system.has_signals() ? 1 : 0));
        if (z_before.ndim() != 2 || z_before.shape(1) != dim || pair.ndim() != 1 || neuron.ndim() != 1 ||
            pair.shape(0) != z_before.shape(0) || neuron.shape(0) != z_before.shape(0))
          throw std::invalid_argument("apply_jumps: z_before (N, " + std::to_string(dim) +
                                      "), pair (N,) and neuron (N,) do not match");
        const py::ssize_t N = z_before.shape(0);
        py::array_t<double> out({N, dim});
        double* z = out.mutable_data();
        if (N > 0) std::memcpy(z, z_before.data(), static_cast<std::size_t>(N * dim) * sizeof(double));
        const std::int64_t* k = pair.data();
        const std::int64_t* l = neuron.data();
        for (py::ssize_t j = 0; j < N; ++j) {
          if (k[j] < 0 || k[j] >= system.npairs() || (l[j] != 1 && l[j] != 2))
            throw std::invalid_argument("apply_jumps: spike " + std::to_string(j) + " names no neuron");
          apply_jump(system, z + j * dim, static_cast<Eigen::Index>(k[j]), static_cast<int>(l[j] - 1));
        }
        return read_only(out);
      },
      py::arg("system"), py::arg("z_before"), py::arg("pair"), py::arg("neuron"),
      "The engine's jump map applied to each spike: z just after it, (N, dim), from z just before "
      "it (N, dim) and the neuron that fired (pair (N,), neuron 1 or 2 (N,)).");

  m.def("sample_arc", &sample_segments, py::arg("system"), py::arg("segment_time"), py::arg("segment_z"),
        py::arg("segment_sign"), py::arg("t_end"), py::arg("times"), py::kw_only(), py::arg("flow"),
        "Exact values at `times` of an arc recorded by Simulator (its segments: time (S,), z (S, "
        "dim), sign (S, watched)) up to t_end, by `flow`, the FlowMethod the run took (as "
        "take_segments gives it; AUTO raises ValueError): a dict of (T, n) states, (T, 2K) "
        "potentials, (T, p) measured and true outputs. Post-jump values at jump instants.");

  m.def(
      "auto_flow",
      [](const System& system) {
        system.validate();
        Refusal declined;
        const FlowMethod method = make_flow(system, FlowMethod::Auto, &declined)->method();
        return py::make_tuple(method, refusal_text(declined));
      },
      py::arg("system"),
      "The FlowMethod flow=AUTO takes for `system`, and why it declined the other one ('' if "
      "none), as a tuple (method, reason). Builds the flow (the modal basis for a large plant).");
}
