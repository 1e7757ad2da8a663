// The plant in modal coordinates, for the flow's modal path: x = V f with V^-1 A V block
// diagonal, so that every mode moves in closed form, phi_j(t) = e^{lambda_j t} phi_j(0).
#pragma once

#include "neurospike/refusal.hpp"

#include <Eigen/Dense>

#include <complex>
#include <memory>
#include <vector>

namespace neurospike {

// One mode: a real eigenvalue (f[col] alone) or a complex pair (phi = f[col] + i f[col + 1],
// whose block [[a, b], [-b, a]] gives phi' = (a - i b) phi).
struct Mode {
  std::complex<double> lambda;
  int col = 0;
  bool pair = false;
  // Strongly decaying against every other rate of the loop (Re lambda <= -kFastGap times the
  // largest of them): carried by its exponential instead of the Taylor series of the step.
  // Set by modal_basis (see fast_modes); the leaks are the loop's, not the plant's.
  bool fast = false;
};

struct ModalBasis {
  Eigen::MatrixXd V, Vinv;  // x = V f, f = Vinv x (caller's coordinates, balancing folded in)
  std::vector<Mode> modes;
  double condition = 0.0;   // ||V||_1 ||Vinv||_1
  // max_j ||V e_j||_2 ||e_j^T Vinv||_2: the largest eigenvalue condition number (of a pair's
  // real columns), how much one mode can move. cond(V) grows with n on random plants (2e3 at
  // n = 256) while this stays below 100; a near-defective pair raises both, to about 1/sep.
  double max_sensitivity = 0.0;
  double slow_rate = 0.0;   // largest |lambda| of the modes that are not fast, and the leaks
};

// Rates that separate fast modes from the rest: a mode is fast when Re lambda is at most
// -kFastGap times every rate left in the Taylor series (so one step of the others is at least
// kFastGap of its time constants).
inline constexpr double kFastGap = 8.0;
// Largest eigenvector condition number accepted: the modal model of the flow is exact to
// about that many ulps of the state, so beyond it the Taylor path (exact to a few) is kept.
inline constexpr double kMaxModalCondition = 1e4;
// Above this cond(V), with a mode of sensitivity above half of it (close eigenvalues: a
// near-defective pair has cond(V) about twice its sensitivity), and where the block
// decomposition's basis is kBlockGain times better conditioned, the modal flow is refused: its
// spike times drift from the exact ones by about the bar of 1e-12 of the horizon. On the
// near-defective pairs -1, -1 - sep of tests/python/test_block_plants.py (horizon 6) they are
// off by 4.4e-12 at cond(V) = 1e3, 3.6e-12 at 2e3, 2.7e-11 at 4e3, against 1e-14 on the block
// path, which keeps the pair in one block (its basis conditioned near 1). Random plants, whose
// cond(V) grows with n while no mode is sensitive, keep the modal flow without the block
// decomposition's cost.
inline constexpr double kModalExactCondition = 1e3;
inline constexpr double kBlockGain = 10.0;

// The modal basis of A (balanced in powers of two first, which undoes units exactly), with
// the fast modes marked against the leaks mu_max. False, leaving `out` unspecified, when A is
// not diagonalisable with a basis conditioned better than kMaxModalCondition (Jordan blocks,
// nearly repeated eigenvalues with close eigenvectors) or the decomposition fails its residual
// check; `why`, if given, then says which (Defective, IllConditioned with cond(V), or
// DecompositionFailed).
bool modal_basis(const Eigen::MatrixXd& A, double mu_max, ModalBasis& out, Refusal* why = nullptr);
// The same without marking fast modes (they depend on the leaks, the rest on A alone).
bool modal_decomposition(const Eigen::MatrixXd& A, ModalBasis& out, Refusal* why = nullptr);
// Which modes are fast against the leaks mu_max (`fast`, one flag per mode); returns the slow
// rate, the largest |lambda| of the others and the leaks.
double fast_modes(const std::vector<Mode>& modes, double mu_max, std::vector<char>& fast);


}  // namespace neurospike
