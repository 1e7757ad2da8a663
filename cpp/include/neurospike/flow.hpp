// The flow between jumps: one interface for the event search, one class per method.
//
// Modelled on scipy's OdeSolver: `Flow` is what the Simulator and the sampler call, each
// method derives from it in its own files (cpp/src/flow_<method>.{hpp,cpp}) with its workspace
// private there, `flow_methods()` is the METHODS table, and `make_flow` holds the one Auto
// policy. As in diffrax, the state a step starts from is the caller's, with an explicit flag
// (`continued`) instead of a cache the caller must keep valid.
#pragma once

#include "neurospike/refusal.hpp"
#include "neurospike/roots.hpp"
#include "neurospike/system.hpp"

#include <Eigen/Dense>

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace neurospike {

// How the flow between events is computed. Taylor: a Taylor model of the augmented system in
// the caller's (balanced) coordinates, steps with h ||M||_inf <= 1. Modal: in modal
// coordinates (modal.hpp), every mode in closed form; the event functions are Taylor series
// of the modes slower than 1/h plus the fast modes' decaying exponentials, so that the step
// is set by the slow modes and the leaks alone, and a step costs O(modes) per event function
// instead of O(n^2) per order; a disturbance forces the modes (the fast ones through their
// particular solution). Block: in the block coordinates of blocks.hpp (Jordan blocks and
// clusters of close eigenvalues kept whole, so no eigenvector basis is needed): slow blocks as
// Taylor series of their own matrices, fast real and complex modes as the modal flow has them;
// exact on every plant with a well-conditioned block basis. Auto: see make_flow.
enum class FlowMethod : int { Auto = 0, Taylor = 1, Modal = 2, Block = 3 };

// "auto", "taylor", "modal", "block".
const char* to_string(FlowMethod m);

// Layout of the augmented state z used by the engine:
//   z = [x (n); xi (2K, pair-major: xi_{0,1}, xi_{0,2}, xi_{1,1}, ...); c (1 if signals)]
// where c is the time since the current signal piece began, so that on a piece
// v(t) = v0 + v1 c and w(t) = w0 + w1 c and the whole flow is linear:
//   x'  = A x + E (v0 + v1 c),   c' = 1,
//   xi' = -mu xi + s max(0, s y)  with y = C x + w0 + w1 c, s the sign of y on the flow.
// While the sign s_o of every watched output is fixed (the "pattern") this is z' = M z + b.
Eigen::Index augmented_dim(const System& system);
// Watched outputs: the distinct rows of C some pair listens to, in first-use order.
std::vector<int> watched_outputs(const System& system);

// The flow of one System between jumps, as the event search consumes it. A step from z of
// length h gives, per event function (each watched output, each potential's threshold
// function delta - xi), a polynomial in tau in [0, 1], an enclosure radius around it and
// optionally decaying exponential terms; evaluate gives z(t + h tau), jump applies a kick.
//
// Calling order per step: expand_outputs, [shorter_step], expand_potentials, refine, then the
// accessors, evaluate (any number of times) and advance (once, to end the step).
class Flow {
 public:
  virtual ~Flow() = default;
  Flow(const Flow&) = delete;
  Flow& operator=(const Flow&) = delete;

  // The method this flow is (never Auto).
  FlowMethod method() const { return method_; }
  const System& system() const { return *sys_; }
  Eigen::Index dim() const { return dim_; }
  Eigen::Index nstates() const { return n_; }
  const std::vector<int>& watched() const { return watched_; }
  // For pair k, the index into watched() of its output.
  int watched_index(Eigen::Index k) const { return pair_watch_[static_cast<std::size_t>(k)]; }

  // Set the signal values on the piece that starts at time t (no-op without signals).
  void set_piece(double t);
  // Largest step the method allows on the current piece (infinity if unbounded).
  double max_step() const { return max_step_; }

  // Begin a step of length h from z: expand the exogenous part and the watched outputs, and
  // find the sign of each watched output just after the start (first significant coefficient)
  // into signs() and the order of its zero at the start into zero_order().
  // `continued`: z is the state the last advance() produced, changed since only by jump()
  // (diffrax's solver state and made_jump): a method carrying its own coordinates of the state
  // continues from them instead of converting z again (each conversion costs a few ulps).
  virtual void expand_outputs(const double* z, double h, bool continued) = 0;
  // After expand_outputs: a step length the method needs instead of h (a zero of an output at
  // the start that it cannot divide out on longer steps); call expand_outputs again with it.
  // Infinity when h is fine.
  double shorter_step() const { return shorter_; }
  // Expand the potentials for the given pattern (sign per watched output); completes the
  // step's polynomials and enclosures. `sign` must outlive the step.
  void expand_potentials(const std::int8_t* sign) {
    drive_sign_ = sign;
    expand_potentials_impl(sign);
  }
  // After expand_potentials: extend the expansion until every enclosure is negligible against
  // its event function's own scale. False when the method cannot: the step must be shortened.
  bool refine() { return adequate_ || refine_further(); }

  const std::int8_t* signs() const { return sign_.data(); }
  int zero_order(int w) const { return zero_order_[static_cast<std::size_t>(w)]; }
  // Degree of the step's polynomials.
  int order() const { return order_; }
  double tail() const { return tail_; }
  // False if the expansion overflowed (the state is too large to represent its flow).
  // Overflow propagates to the tail.
  bool finite() const { return std::isfinite(tail_); }
  // Coefficient m of z's polynomial (the potentials' entries are the ones every method
  // fills), in the scaled coordinates z~ = S^-1 z: component i is scale(i) times it in the
  // caller's coordinates, exactly (S a diagonal of powers of two, see balance.hpp).
  const double* coeff(int m) const { return K_.data() + static_cast<Eigen::Index>(m) * dim_; }
  double scale(Eigen::Index i) const { return sc_[static_cast<std::size_t>(i)]; }
  bool scaled() const { return scaled_; }
  // Polynomial coefficients of watched output w (measured y, noise included).
  const double* output_coeff(int w) const {
    return Y_.data() + static_cast<Eigen::Index>(w) * (kMaxOrder + 1);
  }
  // Enclosure radius of output w's polynomial (tail plus rounding).
  double output_radius(int w) const { return yrad_[static_cast<std::size_t>(w)]; }
  // Truncation bound of potential q's polynomial (pair-major index), relative to that
  // potential and the output it integrates, in the caller's coordinates.
  double potential_tail(Eigen::Index q) const {
    return (xi_tail_uniform_ ? tail_ : xi_tail_[static_cast<std::size_t>(q)]) *
           sc_[static_cast<std::size_t>(n_ + q)];
  }
  // The decaying exponential terms of watched output w, and of potential q's threshold
  // function delta - xi, in step units; `bound` gets the sum of their amplitudes, which bounds
  // their sum on the whole step. None (null, count 0) for a method without them.
  const ExpTerm* output_terms(int w, int& count, double& bound) const {
    const std::size_t wi = static_cast<std::size_t>(w);
    count = out_count_.empty() ? 0 : out_count_[wi];
    bound = count ? out_bound_[wi] : 0.0;
    return count ? out_terms_.data() + wi * term_stride_ : nullptr;
  }
  const ExpTerm* potential_terms(Eigen::Index q, int& count, double& bound) const {
    const std::size_t qi = static_cast<std::size_t>(q);
    count = pot_count_.empty() ? 0 : pot_count_[qi];
    bound = count ? pot_bound_[qi] : 0.0;
    return count ? pot_terms_.data() + qi * term_stride_ : nullptr;
  }

  // z(t + h tau) of the current step, in the caller's coordinates.
  virtual void evaluate(double tau, double* z) const = 0;
  // evaluate, ending the step there: z is the state the next step starts from (with
  // continued = true, see expand_outputs).
  virtual void advance(double tau, double* z) = 0;
  // The jump x += kick B[:, input] (Eq. (JumpMap)) applied to z, and to the method's own
  // coordinates of it, so that a continued step need not convert z again.
  virtual void jump(double* z, int input, double kick);

  // State component i at t + h tau and its time derivative, where a method forms them
  // without the whole state (O(n) or less, against evaluate's O(n^2)): the window metrics'
  // search for each state's turning points. False where it does not (then evaluate).
  virtual bool state_component(double /*tau*/, Eigen::Index /*i*/, double& /*x*/, double& /*dx*/) const {
    return false;
  }
  // Where state_component forms x_i: bounds over tau in [0, tau_hi] of |x_i| (`bound`, at
  // least every value state_component returns there, rounding included) and of |x_i''| in
  // time (`curvature`, when not null), n values each, so that the turning point search can
  // skip a state that cannot raise the maximum already known. O(n^2) or less for all states at
  // once. False where the method gives none.
  virtual bool component_bounds(double /*tau_hi*/, double* /*bound*/, double* /*curvature*/) const { return false; }

  // Propagate z over dt >= 0 with the pattern held fixed (no event search): sampling.
  void propagate(double* z, const std::int8_t* sign, double dt);
  // Measured outputs y = C x + w at the current piece, given z.
  void outputs(const double* z, double* y) const;

 protected:
  Flow(const System& system, FlowMethod method);
  virtual void set_piece_impl(double t) = 0;
  virtual void expand_potentials_impl(const std::int8_t* sign) = 0;
  virtual bool refine_further() = 0;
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
  // Room for `per_function` exponential terms per event function.
  void reserve_terms(std::size_t per_function);

  // The plant and the loop, as every method sees them.
  const System* sys_;
  FlowMethod method_;
  Eigen::Index n_, K_pairs_, dim_, nw_ = 0;
  bool signals_;
  std::vector<int> watched_, pair_watch_;
  std::vector<double> C_rows_;           // C row-major, for outputs()
  Eigen::VectorXd w0_, w1_;              // the noise's value and slope on the current piece
  std::vector<double> mu_;               // per potential (pair-major): its leak
  std::vector<int> src_;                 // per potential: the watched output it integrates
  double max_step_ = 0.0;

  // The step's product, read through the accessors above.
  Eigen::MatrixXd K_;  // dim x (kMaxOrder + 1), column m = coefficient m of z (scaled)
  Eigen::MatrixXd Y_;  // (kMaxOrder + 1) x watched, column w = output w's coefficients
  std::vector<double> sc_;  // S (dim entries; 1 where unscaled)
  bool scaled_ = false;
  std::vector<std::int8_t> sign_;
  std::vector<int> zero_order_;
  std::vector<double> yrad_;
  std::vector<double> xi_tail_;   // per potential
  bool xi_tail_uniform_ = true;   // tail_ is every potential's tail
  int order_ = 0;
  double tail_ = 0.0;
  bool adequate_ = true;
  double shorter_ = std::numeric_limits<double>::infinity();
  const std::int8_t* drive_sign_ = nullptr;  // the pattern of the current expansion
  std::size_t term_stride_ = 0;
  std::vector<ExpTerm> out_terms_, pot_terms_;
  std::vector<int> out_count_, pot_count_;
  std::vector<double> out_bound_, pot_bound_;

 private:
  template <int N>
  void outputs_n(const double* z, double* y) const;
};

// One row of the METHODS table: a method a user can force, and how to make it.
struct FlowMethodInfo {
  FlowMethod method;
  const char* name;     // as to_string(method)
  const char* summary;  // one line for documentation
  // The method's flow of `system`, or null with the reason in `why` (only for exactness: a
  // method makes its flow wherever it is exact, whatever it costs).
  std::unique_ptr<Flow> (*make)(const System& system, Refusal& why);
};
// Every method, in FlowMethod order (Auto excluded): adding a method is one row here.
const std::vector<FlowMethodInfo>& flow_methods();

// The flow of `system` by `method`; Auto picks the method (the one place that policy lives):
// Modal where it is exact (a basis conditioned better than kMaxModalCondition, or than
// kModalExactCondition where the block basis is kBlockGain times better) and pays (n >= 32,
// or fast modes that make the steps at least 4x longer); Block where Modal refuses the plant
// as inexact (a Jordan block, close eigenvalues), with the same rule of pay; else Taylor. For Auto,
// `declined` (if given) gets why the other methods were not taken. A forced method that
// refuses the plant throws std::invalid_argument with its reason.
std::unique_ptr<Flow> make_flow(const System& system, FlowMethod method = FlowMethod::Auto,
                                Refusal* declined = nullptr);

}  // namespace neurospike
