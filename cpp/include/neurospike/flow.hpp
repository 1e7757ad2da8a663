// The flow between jumps as a rigorous Taylor model of the augmented linear system.
#pragma once

#include "neurospike/modal.hpp"
#include "neurospike/roots.hpp"
#include "neurospike/system.hpp"

#include <Eigen/Dense>

#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <vector>

namespace neurospike {

// How the flow between events is computed. Taylor: a Taylor model of the augmented system in
// the caller's (balanced) coordinates, steps with h ||M||_inf <= 1. Modal: in modal
// coordinates (modal.hpp), every mode in closed form; the event functions are Taylor series
// of the modes slower than 1/h plus the fast modes' decaying exponentials, so that the step
// is set by the slow modes and the leaks alone, and a step costs O(modes) per event function
// instead of O(n^2) per order; a disturbance forces the modes (the fast ones through their
// particular solution). Auto: Modal where it is exact (a basis conditioned better than
// kMaxModalCondition) and pays (n >= 32, or fast modes that make the steps at least 4x longer).
enum class FlowMethod : int { Auto = 0, Taylor = 1, Modal = 2 };

// Layout of the augmented state z used by the engine:
//   z = [x (n); xi (2K, pair-major: xi_{0,1}, xi_{0,2}, xi_{1,1}, ...); c (1 if signals)]
// where c is the time since the current signal piece began, so that on a piece
// v(t) = v0 + v1 c and w(t) = w0 + w1 c and the whole flow is linear:
//   x'  = A x + E (v0 + v1 c),   c' = 1,
//   xi' = -mu xi + s max(0, s y)  with y = C x + w0 + w1 c, s the sign of y on the flow.
// While the sign s_o of every watched output is fixed (the "pattern") this is z' = M z + b,
// and on a step of length h, z(t + h tau) = sum_m K_m tau^m + tail with
// K_m = (h M)^m z / m! (affine terms folded in). With theta = h ||M||_inf <= 1 the tail after
// order p is at most ||K_p|| theta / (p + 1 - theta), a rigorous bound the event search uses.
class Flow {
 public:
  // Throws std::invalid_argument if `method` is Modal and the plant admits no modal path.
  explicit Flow(const System& system, FlowMethod method = FlowMethod::Auto);

  // True when this flow takes the modal path.
  bool modal() const { return modal_; }
  const ModalBasis& basis() const { return *mb_; }

  const System& system() const { return *sys_; }
  Eigen::Index dim() const { return dim_; }
  Eigen::Index nstates() const { return n_; }
  // Watched outputs: the distinct rows of C some pair listens to, in first-use order.
  const std::vector<int>& watched() const { return watched_; }
  // For pair k, the index into watched() of its output.
  int watched_index(Eigen::Index k) const { return pair_watch_[static_cast<std::size_t>(k)]; }

  // Set the signal values on the piece that starts at time t (no-op without signals).
  void set_piece(double t);
  // Largest step with h ||M||_inf <= 1 on the current piece (infinity if M is zero).
  double max_step() const { return max_step_; }

  // Expand the exogenous part (x and c) of z over a step of length h and the watched outputs;
  // determine the sign of each watched output just after the start (first significant Taylor
  // coefficient) into `sign` and the order of its zero at the start into `zero_order`.
  void expand_outputs(const double* z, double h);
  // Expand the potentials for the given pattern (sign per watched output). Call after
  // expand_outputs; completes K and the tail bound.
  void expand_potentials(const std::int8_t* sign);

  const std::int8_t* signs() const { return sign_.data(); }
  int zero_order(int w) const { return zero_order_[static_cast<std::size_t>(w)]; }
  int order() const { return order_; }
  double tail() const { return tail_; }
  // False if the expansion overflowed (the state is too large to represent its flow).
  // Overflow propagates to the last coefficient (inf, or NaN from inf * 0), hence to the tail.
  bool finite() const { return std::isfinite(tail_); }
  // Coefficient m of z's series, in the balanced coordinates z~ = S^-1 z (see balance.hpp):
  // component i is scale(i) times it in the caller's coordinates, exactly.
  const double* coeff(int m) const { return K_.data() + static_cast<Eigen::Index>(m) * dim_; }
  double scale(Eigen::Index i) const { return sc_[static_cast<std::size_t>(i)]; }
  bool scaled() const { return scaled_; }
  // Taylor coefficients of watched output w (measured y, noise included).
  const double* output_coeff(int w) const {
    return Y_.data() + static_cast<Eigen::Index>(w) * (kMaxOrder + 1);
  }
  // Enclosure radius of output w's polynomial (tail plus rounding).
  double output_radius(int w) const { return yrad_[static_cast<std::size_t>(w)]; }
  // Rounding level of coefficient m of output w, below which it counts as zero: a cheap
  // bound from ||C_o||_1 and the whole state's size.
  double output_noise(int w, int m) const;
  // The same level from the magnitudes actually summed to form the coefficient (|C_o| times
  // the componentwise magnitude of K_m[x]): never larger, and the one that decides when the
  // cheap bound cannot, so that a small output next to a large unobserved state keeps its sign.
  double output_noise_exact(int w, int m);
  // Truncation bound of potential q's series (pair-major index), from its own recurrence:
  // relative to that potential and the output it integrates, not to the whole state.
  // In the caller's coordinates.
  double potential_tail(Eigen::Index q) const {
    return (xi_tail_uniform_ ? tail_ : xi_tail_[static_cast<std::size_t>(q)]) *
           sc_[static_cast<std::size_t>(n_ + q)];
  }

  // After expand_potentials: extend the expansion until every tail that an event function
  // uses is negligible against that function's own scale (watched outputs with a sign against
  // their coefficients, integrating potentials against their thresholds). False when order
  // kMaxOrder is not enough: the step must be shortened.
  bool refine() { return adequate_ || refine_further(); }

  // z(t + h tau) from the current expansion.
  void evaluate(double tau, double* z) const;
  // After evaluate, when z (its output) is the state the next step starts from: the modal path
  // keeps the modes it evaluated, so that the next step starts from them exactly instead of
  // projecting z again (a projection costs a few ulps of the state each time).
  void remember(const double* z) {
    if (modal_) remember_modal(z);
  }
  // Around a jump x += kick B[:, input]: the modes kept by remember() follow it by the kick's
  // own projection (exact columns V^-1 B, formed once), so the state is not projected again.
  void before_kick(const double* z) {
    kick_ok_ = modal_ && cache_valid_ && std::equal(z, z + n_, x_cache_.begin());
  }
  void after_kick(const double* z, int input, double kick) {
    if (modal_) after_kick_modal(z, input, kick);
  }

  // Modal path, after expand_outputs: where an output starts at a zero (a switch) while fast
  // modes still move it, the step must be short enough for every mode to be in the Taylor
  // series (the zero is divided out of a polynomial); this is that length, else infinity.
  double shorter_step() const { return shorter_; }
  // The decaying exponential terms of watched output w, and of potential q's threshold
  // function delta - xi (after expand_potentials), in step units; `bound` gets the sum of
  // their amplitudes, which bounds their sum on the whole step. None on the Taylor path.
  const ExpTerm* output_terms(int w, int& count, double& bound) const {
    const std::size_t wi = static_cast<std::size_t>(w);
    count = out_count_.empty() ? 0 : out_count_[wi];
    bound = count ? out_bound_[wi] : 0.0;
    return count ? out_terms_.data() + wi * static_cast<std::size_t>(nm_) : nullptr;
  }
  const ExpTerm* potential_terms(Eigen::Index q, int& count, double& bound) const {
    const std::size_t qi = static_cast<std::size_t>(q);
    count = pot_count_.empty() ? 0 : pot_count_[qi];
    bound = count ? pot_bound_[qi] : 0.0;
    return count ? pot_terms_.data() + qi * static_cast<std::size_t>(nm_) : nullptr;
  }

  // Propagate z over dt >= 0 with the pattern held fixed (no event search): sampling.
  void propagate(double* z, const std::int8_t* sign, double dt);

  // Measured outputs y = C x + w at the current piece, given z.
  void outputs(const double* z, double* y) const;

 private:
  const System* sys_;
  Eigen::Index n_, K_pairs_, dim_;
  bool signals_;
  std::vector<int> watched_, pair_watch_;
  bool scaled_ = false;
  std::vector<double> sc_, isc_;  // S and S^-1 (dim entries; 1 where unscaled)
  std::vector<double> xinv_;      // S^-1 of each potential: its drive in the balanced coordinates
  Eigen::MatrixXd As_;  // S^-1 A S
  Eigen::MatrixXd Cw_;  // watched rows of C, times S
  Eigen::VectorXd ev0_, ev1_, w0_, w1_;  // E v0, E v1 (n); w0, w1 (all outputs)
  Eigen::VectorXd v0_, v1_;
  double ev0_norm_ = 0.0, ev1_norm_ = 0.0;
  std::vector<double> At_, Cw_rows_, C_rows_;  // row-major copies for the inner loops
  std::vector<double> Acm_, Cw_pairs_;  // column-major copies for the two-lane kernel
  double piece_start_ = 0.0;
  double normA_ = 0.0, max_step_ = 0.0;
  std::vector<double> row_norm_C_;  // ||C_o||_1 for watched rows
  // Expansion workspace
  Eigen::MatrixXd K_;  // dim x (kMaxOrder + 1), column m = K_m
  Eigen::MatrixXd Y_;  // (kMaxOrder + 1) x watched, column w = output w's coefficients
  std::vector<double> xmag_;  // rigorous magnitude bound of |K_m[x]|
  std::vector<std::int8_t> sign_;
  std::vector<int> zero_order_;
  std::vector<double> yrad_;
  std::vector<double> xi_tail_;           // per potential
  const std::int8_t* drive_sign_ = nullptr;  // the pattern of the current expansion
  std::vector<double> CA_abs_;            // |C_w| |A| per watched row (row-major, nw x n)
  Eigen::MatrixXd U_;                     // componentwise magnitudes of K_m[x], n x (kMaxOrder + 1)
  int u_order_ = -1;                      // columns of U_ valid for this step
  void magnitudes_to(int m);
  bool adequate_ = true;  // set by finish_expansion
  bool xi_tail_uniform_ = true;  // tail_ is every potential's tail (see finish_expansion)
  double min_delta_ = std::numeric_limits<double>::infinity();
  // Every watched output with a sign has a tail below kAdequate times its scale on the step.
  bool outputs_adequate() const {
    const double* Y = Y_.data();
    for (Eigen::Index w = 0; w < nw_; ++w) {
      if (drive_sign_[w] == 0) continue;
      const double* y = Y + w * (kMaxOrder + 1);
      const double r = yrad_[static_cast<std::size_t>(w)];
      // The output's scale: its largest coefficient (the first two usually settle it).
      if (!(r <= 0x1p-50 * std::max(std::abs(y[0]), std::abs(y[1]))) && !outputs_adequate_slow(w))
        return false;
    }
    return true;
  }
  bool outputs_adequate_slow(Eigen::Index w) const;
  bool refine_further();
  int order_x_ = 0, order_ = 0;
  bool x_pending_ = false;  // x block not yet expanded beyond order 0 (see expand_outputs)
  double h_ = 0.0, tail_ = 0.0, theta_ = 0.0, x_tail_ = 0.0;

  // Extend the x block and the watched outputs to order m; returns ||K_m[x]||_inf.
  template <int N>
  double extend_x_n(int m);
  double extend_x_gemv(int m);  // the same for n > 4, by matrix-vector products
  void extend_x_tail(int m, double extra_mag);  // the signal clock and the magnitude bound
  Eigen::VectorXd y_m_;  // watched outputs at one order (extend_x_gemv's workspace)
  double (Flow::*extend_)(int) = nullptr;
  template <int N>
  void expand_potentials_n(const std::int8_t* sign);
  void (Flow::*expand_xi_)(const std::int8_t*) = nullptr;
  template <int N, int P>
  void expand_fast_n(const std::int8_t* sign);
  template <int N, int P>
  void expand_pairs_n(const std::int8_t* sign);
  template <int D>
  void evaluate_n(double tau, double* z) const;
  template <int N>
  void outputs_n(const double* z, double* y) const;
  void select_kernels();  // in cpp/src/flow_kernels.hpp, with the fused kernels
  void (Flow::*evaluate_)(double, double*) const = nullptr;  // null: the general loop
  void (Flow::*expand_fast_)(const std::int8_t*) = nullptr;  // null: no fast kernel fits
  // Order p = min(m, kMaxOrder) reached: the tail bound and the output enclosure radii.
  void finish_expansion(int m);
  Eigen::Index nw_ = 0;

  // The modal path (flow_modal.cpp).
  bool modal_ = false;
  std::shared_ptr<const ModalBasis> mb_;
  Eigen::Index nm_ = 0;                    // modes
  std::vector<std::complex<double>> lam_;  // per mode
  std::vector<double> rho1_;               // |lambda| per mode
  std::vector<char> fast_;                 // per mode: fast against this loop's leaks (fast_modes)
  double max_rate_ = 0.0;                  // largest |lambda|
  Eigen::MatrixXcd Cm_;  // nw x modes: y_w = Re sum_j Cm(w, j) phi_j
  Eigen::MatrixXcd Gq_;  // potentials x modes: Cm(src, j) / (lambda_j + mu_q), fast modes
  std::vector<std::complex<double>> phi_;  // modes at the start of the step
  // By components, for vectorised loops over the modes: lambda, (lambda h)^m / m! (zero for the
  // step's exponential modes), its magnitude |lambda h|^m / m!, and |lambda|.
  Eigen::ArrayXd lr_, li_, pr_, pi_, pa_, rho_, tmp_;
  // Per watched output (columns): u = Cm phi by components, and |Re u| + |Im u|, a bound of
  // each mode's share of the output.
  Eigen::ArrayXXd ur_, ui_, ua_;
  mutable std::vector<std::complex<double>> phi_eval_;  // modes where evaluate was last called
  std::vector<std::complex<double>> phi_cache_;
  std::vector<double> x_cache_;
  bool cache_valid_ = false, kick_ok_ = false;
  Eigen::MatrixXcd VinvB_;  // modes x inputs: the projection of each kick direction
  // Signals on the modal path: the disturbance's projection (modes x channels), its value and
  // slope on the current piece per mode, and per mode at the step's start: beta = b0 + b1 c0,
  // the exponential modes' particular solution P0 + P1 t, and the homogeneous part (phi - P0
  // for them, phi for the others).
  Eigen::MatrixXcd VinvE_;
  std::vector<std::complex<double>> b0_, b1_, beta_, P0_, P1_, hom_;
  bool forced_ = false;  // a disturbance drives the modes
  // With a disturbance: (lambda h)^{m-2} / (m-2)! (and its magnitude) for the forced series,
  // and each output's shares u1 = Cm beta, u2 = Cm b1 by components with their bounds.
  Eigen::ArrayXd qr_, qi_, qa_;
  Eigen::ArrayXXd u1r_, u1i_, u1a_, u2r_, u2i_, u2a_;
  std::vector<double> sig1_, sig1mag_;  // per watched output: the signals' order-1 coefficient
  void set_piece_modal(double t);
  mutable Eigen::VectorXd f_eval_;
  std::vector<char> exp_;  // per mode: an exponential term on this step (fast, |lambda| h > 1)
  std::vector<ExpTerm> out_terms_, pot_terms_;
  std::vector<int> out_count_, pot_count_;
  std::vector<double> out_bound_, pot_bound_, out_fold_, pot_fold_, ytail_;
  Eigen::MatrixXd Ymag_;  // (kMaxOrder + 1) x nw: magnitudes summed into each output coefficient
  double shorter_ = std::numeric_limits<double>::infinity();
  bool try_modal(FlowMethod method);
  void remember_modal(const double* z);
  void after_kick_modal(const double* z, int input, double kick);
  void expand_outputs_modal(const double* z, double h);
  void modal_order(int m);  // output coefficients of order m from the Taylor modes
  void expand_potentials_modal(const std::int8_t* sign);
  void potentials_order(int m);
  void finish_modal(int m);
  bool refine_modal();
  void evaluate_modal(double tau, double* z) const;

  // Per potential (pair-major): leak, watched output index, and drive under the current pattern.
  std::vector<double> mu_, delta_;
  std::vector<int> src_;
  std::vector<double> drive_;
};

}  // namespace neurospike
