// Binding of the block-diagonal decomposition (blocks.hpp), for inspection and for the
// high-precision reference tests: one function returning plain dicts and arrays.
#include "neurospike/blocks.hpp"

#include <pybind11/complex.h>
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>

namespace py = pybind11;

namespace {

py::dict to_dict(const neurospike::BlockDecomposition& d) {
  py::list blocks;
  for (const neurospike::Block& b : d.blocks) {
    py::dict e;
    e["offset"] = b.offset;
    e["size"] = b.size;
    e["kind"] = neurospike::to_string(b.kind);
    e["matrix"] = b.matrix;
    e["eigenvalues"] = b.eigenvalues;
    e["min_real"] = b.min_real;
    e["max_real"] = b.max_real;
    e["max_imag"] = b.max_imag;
    e["rate"] = b.rate;
    e["coupling"] = b.coupling;
    e["projector_norm"] = b.projector_norm;
    blocks.append(e);
  }
  py::dict out;
  out["info"] = neurospike::to_string(d.info);
  out["message"] = d.message;
  out["X"] = d.X;
  out["Xinv"] = d.Xinv;
  out["blocks"] = blocks;
  out["condition"] = d.condition;
  out["correction"] = d.correction;
  out["residual"] = d.residual;
  return out;
}

}  // namespace

void bind_blocks(py::module_& m) {
  m.def(
      "block_decomposition",
      [](const Eigen::Ref<const Eigen::MatrixXd>& A, double max_coupling, double max_condition, int refinements) {
        if (A.rows() != A.cols() || A.rows() == 0)
          throw std::invalid_argument("A must be square and non-empty, got " + std::to_string(A.rows()) + " x " +
                                      std::to_string(A.cols()));
        neurospike::BlockOptions o;
        o.max_coupling = max_coupling;
        o.max_condition = max_condition;
        o.refinements = refinements;
        const Eigen::MatrixXd a = A;
        neurospike::BlockDecomposition d;
        {
          py::gil_scoped_release release;
          d = neurospike::block_decomposition(a, o);
        }
        return to_dict(d);
      },
      py::arg("A"), py::kw_only(), py::arg("max_coupling") = 10.0, py::arg("max_condition") = 1e4,
      py::arg("refinements") = 2,
      R"doc(
Block-diagonal decomposition A = X diag(A_1 .. A_m) X^-1 (real Schur form, reordering and
Sylvester splits with ||Z||_F <= max_coupling, blocks refined against exact residuals).

Returns a dict: ``info`` ("success", "invalid input", "no convergence", "ill-conditioned",
"not accurate") and ``message``; ``X``, ``Xinv``; ``condition`` (||X||_1 ||X^-1||_1,
balanced); ``correction`` (relative last refinement step); ``residual``
(||A X - X D||_1 / (||A||_1 ||X||_1)); ``blocks``, slow to fast, each a dict with ``offset``,
``size``, ``kind`` ("real", "complex pair", "cluster"), ``matrix``, ``eigenvalues``,
``min_real``, ``max_real``, ``max_imag``, ``rate`` (largest |lambda|), ``coupling`` (||Z||_F
of its split) and ``projector_norm``.
)doc");
}
