// What the modal and the block flow share (flow_modal.hpp, flow_block.hpp): both split every
// event function into a Taylor series of the plant's slow part and the closed-form
// exponentials of its fast modes, and both expand the potentials and bound what is left the
// same way. Private to the engine.
#pragma once

#include "neurospike/flow.hpp"

#include <complex>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace neurospike {

class SplitFlow : public Flow {
 protected:
  SplitFlow(const System& system, FlowMethod method) : Flow(system, method) {}

  // The outputs' series coefficients of order m, Y_(m, .), and the magnitudes summed into them,
  // Ymag_(m, .), from those of order m - 1 (called for m = 1, 2, ... in turn).
  virtual void series_order(int m) = 0;
  // Each output's series tail beyond order p into ytail_, its enclosure radius yrad_ (the tail
  // and what was folded into it); returns the sum of the radii.
  virtual double output_tails(int p) = 0;

  // Sizes the shared workspaces for `modes` fast-mode slots (lam_ and the subclass fill them)
  // and `clusters` slots of clusters in closed form (poly_).
  void init_split(std::size_t modes, std::size_t clusters = 0);
  // An output's sign at the step's start from its value `full` against the magnitudes it is
  // formed from; at a zero (the search divides it out of a polynomial, which exponentials are
  // not) the step is shortened to `short_step`, if some exponential term is searched.
  void start_sign(std::size_t w, double full, double total, int count, double short_step);
  // Each output vanishing at the start takes the sign of its first significant coefficient.
  void signs_from_series();

  // Per fast-mode slot: its eigenvalue, whether its exponential carries it on this step, and
  // the free part of the mode at the step's start (the mode less its particular solution).
  std::vector<std::complex<double>> lam_;
  std::vector<char> exp_;
  std::vector<std::complex<double>> hom_;
  // Fast clusters in closed form on a step (the block flow's 2x2 clusters, flow_block.hpp):
  // slot i moves every event function by e^{rate h s} times a polynomial in s of degree deg
  // (deg < 0: not on this step). Output w's coefficient j is polyc_(w, i * kPolyTerms + j),
  // filled by the subclass; potential q's, its drive included, polye_(q, ...), filled by
  // expand_potentials as the particular solution of xi' = -mu_q xi + drive y.
  static constexpr int kPolyTerms = 20;
  struct PolySlot {
    double rate = 0.0;
    int deg = -1;
    // sup of s^j e^{rate h s} on [0, 1]: a power's coefficient is far above its term's size.
    double peak[kPolyTerms] = {};
  };
  std::vector<PolySlot> poly_;
  Eigen::MatrixXd polyc_, polye_;
  // Potentials x slots: the output's share Cm(src, j) / (lambda_j + mu_q) a potential gains.
  Eigen::MatrixXcd Gq_;
  // Per potential (pair-major): threshold, drive under the current pattern, and a bound the
  // subclass adds to its enclosure while driven (the block flow's decayed clusters).
  std::vector<double> delta_, drive_, pot_extra_;
  // Per output: folded terms, series tail, the signals' order-1 coefficient and its magnitude;
  // per potential: folded terms.
  std::vector<double> out_fold_, ytail_, sig1_, sig1mag_, pot_fold_;
  Eigen::MatrixXd Ymag_;  // (kMaxOrder + 1) x nw: magnitudes summed into each output coefficient
  double h_ = 0.0;
  int order_x_ = 0;      // outputs expanded to this order
  bool forced_ = false;  // a disturbance drives the plant

 private:
  void expand_potentials_impl(const std::int8_t* sign) final;
  bool refine_further() final;
  void potentials_order(int m);
  void finish(int p);
};

}  // namespace neurospike
