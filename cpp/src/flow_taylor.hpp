// The Taylor flow: a rigorous Taylor model of the augmented linear system (FlowMethod::Taylor).
// Private to the engine (flow_taylor.cpp, flow_kernels.hpp and the METHODS table in flow.cpp).
#pragma once

#include "neurospike/flow.hpp"

#include <limits>
#include <vector>

namespace neurospike {

// On a step of length h, z(t + h tau) = sum_m K_m tau^m + tail with K_m = (h M)^m z / m!
// (affine terms folded in), in the balanced coordinates of balance.hpp. With
// theta = h ||M||_inf <= 1 the tail after order p is at most ||K_p|| theta / (p + 1 - theta),
// a rigorous bound the event search uses.
class TaylorFlow final : public Flow {
 public:
  explicit TaylorFlow(const System& system);

  void expand_outputs(const double* z, double h, bool continued) override;
  void evaluate(double tau, double* z) const override;
  bool state_component(double tau, Eigen::Index i, double& x, double& dx) const override;
  bool component_bounds(double tau_hi, double* bound, double* curvature) const override;
  void advance(double tau, double* z) override { evaluate(tau, z); }

  // Rounding level of coefficient m of output w, below which it counts as zero: a cheap
  // bound from ||C_o||_1 and the whole state's size.
  double output_noise(int w, int m) const;
  // The same level from the magnitudes actually summed to form the coefficient (|C_o| times
  // the componentwise magnitude of K_m[x]): never larger, and the one that decides when the
  // cheap bound cannot, so that a small output next to a large unobserved state keeps its sign.
  double output_noise_exact(int w, int m);

 private:
  void set_piece_impl(double t) override;
  void expand_potentials_impl(const std::int8_t* sign) override;
  bool refine_further() override;

  std::vector<double> isc_;   // S^-1 (dim entries; 1 where unscaled)
  std::vector<double> xinv_;  // S^-1 of each potential: its drive in the balanced coordinates
  Eigen::MatrixXd As_;  // S^-1 A S
  Eigen::MatrixXd Cw_;  // watched rows of C, times S
  Eigen::VectorXd ev0_, ev1_;  // E v0, E v1 (n)
  Eigen::VectorXd v0_, v1_;
  double ev0_norm_ = 0.0, ev1_norm_ = 0.0;
  std::vector<double> At_, Cw_rows_;  // row-major copies for the inner loops
  std::vector<double> Acm_, Cw_pairs_;  // column-major copies for the two-lane kernel
  double normA_ = 0.0;
  std::vector<double> row_norm_C_;  // ||C_o||_1 for watched rows
  std::vector<double> xmag_;  // rigorous magnitude bound of |K_m[x]|
  std::vector<double> CA_abs_;            // |C_w| |A| per watched row (row-major, nw x n)
  Eigen::MatrixXd U_;                     // componentwise magnitudes of K_m[x], n x (kMaxOrder + 1)
  int u_order_ = -1;                      // columns of U_ valid for this step
  void magnitudes_to(int m);
  double min_delta_ = std::numeric_limits<double>::infinity();
  int order_x_ = 0;
  bool x_pending_ = false;  // x block not yet expanded beyond order 0 (see expand_outputs)
  double h_ = 0.0, theta_ = 0.0;
  // Per potential (pair-major): threshold (scaled) and drive under the current pattern.
  std::vector<double> delta_;
  std::vector<double> drive_;

  // Extend the x block and the watched outputs to order m; returns ||K_m[x]||_inf.
  template <int N>
  double extend_x_n(int m);
  double extend_x_gemv(int m);  // the same for n > 4, by matrix-vector products
  void extend_x_tail(int m, double extra_mag);  // the signal clock and the magnitude bound
  Eigen::VectorXd y_m_;  // watched outputs at one order (extend_x_gemv's workspace)
  double (TaylorFlow::*extend_)(int) = nullptr;
  template <int N>
  void expand_potentials_n(const std::int8_t* sign);
  void (TaylorFlow::*expand_xi_)(const std::int8_t*) = nullptr;
  template <int N, int P>
  void expand_fast_n(const std::int8_t* sign);
  template <int N, int P>
  void expand_pairs_n(const std::int8_t* sign);
  template <int D>
  void evaluate_n(double tau, double* z) const;
  void select_kernels();  // in cpp/src/flow_kernels.hpp, with the fused kernels
  void (TaylorFlow::*evaluate_)(double, double*) const = nullptr;  // null: the general loop
  void (TaylorFlow::*expand_fast_)(const std::int8_t*) = nullptr;  // null: no fast kernel fits
  // Order p = min(m, kMaxOrder) reached: the tail bound and the output enclosure radii.
  void finish_expansion(int m);
};

}  // namespace neurospike
