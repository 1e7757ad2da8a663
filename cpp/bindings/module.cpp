// neurospike_cpp: the compiled engine. Thin bindings only; the public API is `neurospike`.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_system(py::module_& m);
void bind_simulator(py::module_& m);
void bind_batch(py::module_& m);
void bind_blocks(py::module_& m);

PYBIND11_MODULE(neurospike_cpp, m) {
  m.doc() = R"doc(
Compiled exact-timing engine of neurospike.

Simulates a continuous-time LTI plant in closed loop with leaky integrate-and-fire neuron
pairs as a hybrid system: flows in closed form (rigorous Taylor models of the augmented
linear flow), every threshold crossing and output sign switch located to machine precision.
Most users want the `neurospike` package, which wraps this module; it is documented so that
it can also be used on its own.
)doc";
  m.attr("__version__") = NEUROSPIKE_VERSION;
  bind_system(m);
  bind_simulator(m);
  bind_batch(m);
  bind_blocks(m);
}
