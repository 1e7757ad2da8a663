// The modal flow: modes in closed form (FlowMethod::Modal). Private to the engine
// (flow_modal.cpp and the METHODS table in flow.cpp).
#pragma once

#include "flow_split.hpp"
#include "neurospike/modal.hpp"

#include <complex>
#include <limits>
#include <memory>
#include <vector>

namespace neurospike {

// In modal coordinates (modal.hpp) every mode moves in closed form; the event functions are
// Taylor series of the modes slower than 1/h plus the fast modes' decaying exponentials, so
// that the step is set by the slow modes and the leaks alone. Runs in the caller's coordinates
// (the balancing is inside the basis), so nothing is scaled.
class ModalFlow final : public SplitFlow {
 public:
  // The modal flow of `system`, or null with the reason in `why` when its basis would not be
  // exact (defective, ill-conditioned, or a failed decomposition).
  static std::unique_ptr<Flow> make(const System& system, Refusal& why);
  ModalFlow(const System& system, std::shared_ptr<const ModalBasis> basis);

  // True when some mode is fast against the loop's leaks (carried by its exponential).
  bool has_fast_modes() const;
  const ModalBasis& basis() const { return *mb_; }

  void expand_outputs(const double* z, double h, bool continued) override;
  void evaluate(double tau, double* z) const override;
  bool state_component(double tau, Eigen::Index i, double& x, double& dx) const override;
  bool component_bounds(double tau_hi, double* bound, double* curvature) const override;
  void advance(double tau, double* z) override;
  void jump(double* z, int input, double kick) override;

 private:
  void set_piece_impl(double t) override;
  void series_order(int m) override;  // output coefficients of order m from the Taylor modes
  double output_tails(int p) override;

  std::shared_ptr<const ModalBasis> mb_;
  Eigen::Index nm_ = 0;                    // modes
  std::vector<double> rho1_;               // |lambda| per mode
  std::vector<char> fast_;                 // per mode: fast against this loop's leaks (fast_modes)
  double max_rate_ = 0.0;                  // largest |lambda|
  Eigen::MatrixXcd Cm_;  // nw x modes: y_w = Re sum_j Cm(w, j) phi_j
  std::vector<std::complex<double>> phi_;  // modes at the start of the step
  // By components, for vectorised loops over the modes: lambda, (lambda h)^m / m! (zero for the
  // step's exponential modes), its magnitude |lambda h|^m / m!, and |lambda|.
  Eigen::ArrayXd lr_, li_, pr_, pi_, pa_, rho_, tmp_;
  // Per watched output (columns): u = Cm phi by components, and |Re u| + |Im u|, a bound of
  // each mode's share of the output.
  Eigen::ArrayXXd ur_, ui_, ua_;
  mutable std::vector<std::complex<double>> phi_eval_;  // modes where evaluate was last called
  // The modes of the state the last advance() produced, moved by jump() since: where a
  // continued step starts (see Flow::expand_outputs).
  std::vector<std::complex<double>> phi_end_;
  Eigen::MatrixXcd VinvB_;  // modes x inputs: the projection of each kick direction
  // Signals: the disturbance's projection (modes x channels), its value and slope on the
  // current piece per mode, and per mode at the step's start: beta = b0 + b1 c0, the
  // exponential modes' particular solution P0 + P1 t, and the homogeneous part (phi - P0 for
  // them, phi for the others).
  Eigen::MatrixXcd VinvE_;
  Eigen::VectorXd v0_, v1_;
  std::vector<std::complex<double>> b0_, b1_, beta_, P0_, P1_;
  // With a disturbance: (lambda h)^{m-2} / (m-2)! (and its magnitude) for the forced series,
  // and each output's shares u1 = Cm beta, u2 = Cm b1 by components with their bounds.
  Eigen::ArrayXd qr_, qi_, qa_;
  Eigen::ArrayXXd u1r_, u1i_, u1a_, u2r_, u2i_, u2a_;
  mutable Eigen::VectorXd f_eval_;
  Eigen::MatrixXd absV_;                  // |V|, for component_bounds
  mutable Eigen::VectorXd amp_, amp2_;    // per column of V: bounds of its mode's |v_j| and |v_j''|
};

}  // namespace neurospike
