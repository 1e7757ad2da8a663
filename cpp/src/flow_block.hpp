// The block flow: the plant's decoupled blocks, each on its own (FlowMethod::Block). Private
// to the engine (flow_block.cpp, its set-up in flow_block_setup.cpp, and the METHODS table in
// flow.cpp).
#pragma once

#include "flow_split.hpp"
#include "neurospike/blocks.hpp"

#include <complex>
#include <limits>
#include <memory>
#include <vector>

namespace neurospike {

// In the block coordinates f = X^-1 x of block_decomposition (blocks.hpp) every block moves on
// its own, f_b' = A_b f_b (+ its share of E v): a Jordan block or a cluster of close
// eigenvalues needs no eigenvector basis, so every plant whose blocks are well conditioned is
// exact here. A block slow against the step is a Taylor series of its own small matrix
// (O(sum size_b^2) per order instead of O(n^2)); a fast block of one real eigenvalue or one
// complex pair is a mode in closed form, carried by its decaying exponential exactly as the
// modal flow carries it (flow_modal.hpp), so that the step is set by the slow blocks and the
// leaks. A fast cluster of real eigenvalues (a repeated pole far out, a Jordan block, close
// real poles) is A_b = mu I + N with N small against the step where A_b is not: e^{A_b t} is
// e^{mu t} times e^{N t}, a short polynomial in t on a step with h ||N|| <= 1 (in a weighted
// norm; for a 2x2 one, N^2 = eps^2 I and the polynomial is cosh(eps t) I + sinh(eps t) / eps N
// with |eps h| <= 1), which the search takes as power terms (roots.hpp), exactly, at any step.
// A fast cluster whose N is not that small (spread or non-normal eigenvalues) is in the series
// on the short steps it allows until its whole future share of every event function is below
// the fold threshold, then folded into their enclosures and moved in closed form (e^{A_b t})
// by evaluate, so that it costs a few dozen short steps per kick instead of setting the step.
// Runs in the caller's coordinates (the balancing is inside X), so nothing is scaled.
class BlockFlow final : public SplitFlow {
 public:
  // The block flow of `system`, or null with the reason in `why` when the decomposition is
  // ill-conditioned or failed.
  static std::unique_ptr<Flow> make(const System& system, Refusal& why);
  BlockFlow(const System& system, const BlockDecomposition& blocks);

  // True when some block is carried by its exponential or folded once it has decayed (fast
  // against the loop's leaks).
  bool has_fast_modes() const { return !modes_.empty() || folds_ || !closed_.empty(); }
  // True when a cluster fast against the rest of the loop is kept in the series and sets the
  // step: with a disturbance, or where no scaling bounds its decay (see flow_block.cpp).
  bool fast_cluster() const { return fast_cluster_; }
  // ||X||_1 ||X^-1||_1 of the blocks' basis (the fast pairs' rotations included).
  double condition() const { return condition_; }
  // sum size_b^2 over the blocks: the series' cost per order (the Taylor flow's is n^2).
  double series_cost() const { return series_cost_; }

  void expand_outputs(const double* z, double h, bool continued) override;
  void evaluate(double tau, double* z) const override;
  void advance(double tau, double* z) override;
  void jump(double* z, int input, double kick) override;

 private:
  void set_piece_impl(double t) override;
  void series_order(int m) override;  // f's coefficient m and the outputs' from it
  double output_tails(int p) override;

  // A block of the decomposition as the flow runs it: rows [offset, offset + size) of f, its
  // matrix (row-major, at mat in mats_), ||A_b||_inf, and the mode carrying it when it is fast.
  // A fast cluster (cluster) is folded into the enclosures on a step where its whole future
  // share of every event function is negligible (decay: a rate with ||e^{A_b t}||_inf <=
  // e^{-decay t}), and moved in closed form by evaluate; else it is in the series.
  struct Part {
    Eigen::Index offset = 0, size = 0;
    std::size_t mat = 0;
    double norm = 0.0;
    int mode = -1;
    bool cluster = false;
    double decay = 0.0;
    int slot = -1;  // a fast cluster in closed form: its index in closed_ and poly_
  };
  // A fast cluster in closed form, A_b = mu I + N (mu its mean eigenvalue). A 2x2 one has
  // N = [[n00, n01], [n10, -n00]], N^2 = eps2 I: on a step, its start f0 (a0) and h N f0 (a1),
  // kappa = eps2 h^2 and the number of terms of cosh and sinh kept (degree 2 terms - 1). A
  // larger one is e^{mu t} times the series of e^{N t} f0 (coefficients G, their magnitudes U),
  // its rest bounded in the norm weighted by w (powers of two), in which ||W^-1 N W||_inf = nw.
  struct Closed {
    Eigen::Index size = 2;
    double mu = 0.0, n00 = 0.0, n01 = 0.0, n10 = 0.0, eps2 = 0.0;
    Eigen::Vector2d a0 = Eigen::Vector2d::Zero(), a1 = Eigen::Vector2d::Zero();
    double kappa = 0.0;
    int terms = 0;
    Eigen::MatrixXd N, absN, G, U;
    Eigen::VectorXd w;
    double nw = 0.0;
    int deg = 0;
  };
  // A fast block as a mode: phi = f[col] (+ i f[col + 1] for a pair), phi' = lambda phi.
  struct FastMode {
    std::complex<double> lambda;
    Eigen::Index col = 0;
    bool pair = false;
    double norm = 0.0;  // ||A_b||_inf of its block: in the series when h norm <= 1
  };
  std::vector<Part> parts_;
  std::vector<double> mats_;
  std::vector<FastMode> modes_;
  std::vector<Closed> closed_;
  Eigen::MatrixXd cmag_;  // nw x closed clusters: the magnitudes each one's terms are formed from
  bool fast_cluster_ = false;
  bool folds_ = false;  // some fast cluster is folded once it has decayed
  double condition_ = 0.0;
  double series_cost_ = 0.0;
  double max_norm_ = 0.0;  // the largest ||A_b||_inf: below 1 / max_norm_ every block is in the series
  Eigen::MatrixXd X_, Xinv_;
  Eigen::MatrixXd Cf_, Cf_abs_;  // watched rows of C X and their magnitudes (nw x n)
  Eigen::MatrixXd XinvB_, XinvE_;
  Eigen::MatrixXcd Cm_;  // nw x modes: the fast modes' share of y_w is Re(Cm(w, j) phi_j)
  // The step's series of f (n x (kMaxOrder + 1), zero on the rows of this step's exponential
  // modes), and componentwise bounds of the magnitudes summed into each coefficient.
  Eigen::MatrixXd G_, U_;
  Eigen::VectorXd f0_, f_end_;       // f at the start of the step, and where advance ended it
  mutable Eigen::VectorXd f_eval_;   // f where evaluate was last called
  mutable std::vector<std::complex<double>> phi_eval_;
  std::vector<char> exp_part_;       // per part: carried in closed form on this step
  // Signals: E v0, E v1 in block coordinates on the current piece, and per fast mode at the
  // step's start: beta = b0 + b1 c0, the particular solution P0 + P1 t of an exponential mode
  // and its free part hom = phi - P0 (phi without signals).
  Eigen::VectorXd e0_, e1_, v0_, v1_;
  double c0_ = 0.0;
  std::vector<std::complex<double>> P0_, P1_;
  // The folded fast clusters' bounds per output (the potentials' are pot_extra_).
  std::vector<double> cluster_out_;
  // The closed form of a fast cluster's matrix M (||M||_inf = norm) into cl; false where it
  // would not lengthen the step (see flow_block_setup.cpp).
  static bool closed_form(const Eigen::MatrixXd& M, double norm, Closed& cl);
  // A closed cluster's rate: the closed form takes steps up to its inverse.
  static double closed_rate(const Closed& cl) { return cl.size == 2 ? std::sqrt(std::abs(cl.eps2)) : cl.nw; }
  bool closed_now(const Part& part, double h) const {
    return part.slot >= 0 && closed_rate(closed_[static_cast<std::size_t>(part.slot)]) * h <= 1.0;
  }
  bool fold_clusters(double h);  // decides this step's folds; false: the step must be shorter
  bool closed_clusters(double h);  // the closed clusters' polynomials; false: the step must be shorter
};

}  // namespace neurospike
