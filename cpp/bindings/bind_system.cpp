// Bindings of the model description: NeuronPair, PiecewiseLinear, System.
#include "neurospike/system.hpp"

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <optional>

namespace py = pybind11;
using neurospike::NeuronPair;
using neurospike::PiecewiseLinear;
using neurospike::System;

void bind_system(py::module_& m) {
  py::class_<NeuronPair>(m, "NeuronPair", R"doc(
A pair of leaky integrate-and-fire neurons on one output and one input of the plant.

Index 0 of each parameter is neuron 1 (integrates max(0, y), fires -alpha[0]), index 1 is
neuron 2 (integrates max(0, -y), fires +alpha[1]).
)doc")
      .def(py::init([](std::array<double, 2> alpha, std::array<double, 2> mu,
                       std::array<double, 2> delta, int output, int input) {
             NeuronPair p;
             for (int l = 0; l < 2; ++l) {
               p.alpha[l] = alpha[static_cast<std::size_t>(l)];
               p.mu[l] = mu[static_cast<std::size_t>(l)];
               p.delta[l] = delta[static_cast<std::size_t>(l)];
             }
             p.output = output;
             p.input = input;
             return p;
           }),
           py::kw_only(), py::arg("alpha"), py::arg("mu"), py::arg("delta"), py::arg("output") = 0,
           py::arg("input") = 0,
           "alpha, mu, delta: (neuron 1, neuron 2) amplitudes (> 0), leaks (>= 0), thresholds "
           "(> 0); output: row of C watched; input: column of B kicked.")
      .def_property_readonly("alpha", [](const NeuronPair& p) { return py::make_tuple(p.alpha[0], p.alpha[1]); })
      .def_property_readonly("mu", [](const NeuronPair& p) { return py::make_tuple(p.mu[0], p.mu[1]); })
      .def_property_readonly("delta", [](const NeuronPair& p) { return py::make_tuple(p.delta[0], p.delta[1]); })
      .def_readonly("output", &NeuronPair::output)
      .def_readonly("input", &NeuronPair::input);

  py::class_<PiecewiseLinear>(m, "PiecewiseLinear", R"doc(
A piecewise-linear signal: breakpoints `times` (strictly increasing) and `values`
(len(times), channels), linear in between; the first value is held before the first
breakpoint, the last one after the last breakpoint unless `zero_after`.
)doc")
      .def(py::init([](Eigen::VectorXd times, Eigen::MatrixXd values, bool zero_after) {
             PiecewiseLinear s;
             s.times = std::move(times);
             s.values = std::move(values);
             s.zero_after = zero_after;
             return s;
           }),
           py::kw_only(), py::arg("times"), py::arg("values"), py::arg("zero_after") = false)
      .def_readonly("times", &PiecewiseLinear::times)
      .def_readonly("values", &PiecewiseLinear::values)
      .def_readonly("zero_after", &PiecewiseLinear::zero_after);

  py::class_<System>(m, "System", R"doc(
The closed loop: x' = A x + E v(t), y = C x + w(t), with neuron pairs kicking x along B.
Validated on construction; bad shapes or values raise ValueError naming the problem.
)doc")
      .def(py::init([](Eigen::MatrixXd A, Eigen::MatrixXd B, Eigen::MatrixXd C,
                       std::vector<NeuronPair> pairs, std::optional<Eigen::MatrixXd> E,
                       std::optional<PiecewiseLinear> disturbance,
                       std::optional<PiecewiseLinear> noise) {
             System s;
             s.A = std::move(A);
             s.B = std::move(B);
             s.C = std::move(C);
             s.pairs = std::move(pairs);
             if (E) s.E = std::move(*E);
             if (disturbance) s.disturbance = std::move(*disturbance);
             if (noise) s.noise = std::move(*noise);
             s.validate();
             return s;
           }),
           py::kw_only(), py::arg("A"), py::arg("B"), py::arg("C"), py::arg("pairs"),
           py::arg("E") = py::none(), py::arg("disturbance") = py::none(),
           py::arg("noise") = py::none(),
           "A (n, n), B (n, m), C (p, n); pairs: list of NeuronPair; E (n, channels of "
           "disturbance); disturbance v and noise w (p channels): PiecewiseLinear or None.")
      .def_readonly("A", &System::A)
      .def_readonly("B", &System::B)
      .def_readonly("C", &System::C)
      .def_readonly("E", &System::E)
      .def_readonly("pairs", &System::pairs)
      .def_property_readonly("nstates", &System::nstates)
      .def_property_readonly("npairs", &System::npairs);
}
