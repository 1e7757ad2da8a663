// The plant in modal coordinates, for the flow's modal path: x = V f with V^-1 A V block
// diagonal, so that every mode moves in closed form, phi_j(t) = e^{lambda_j t} phi_j(0).
#pragma once

#include "neurospike/refusal.hpp"

#include <Eigen/Dense>

#include <complex>
#include <memory>
#include <mutex>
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
  double slow_rate = 0.0;   // largest |lambda| of the modes that are not fast, and the leaks
};

// Rates that separate fast modes from the rest: a mode is fast when Re lambda is at most
// -kFastGap times every rate left in the Taylor series (so one step of the others is at least
// kFastGap of its time constants).
inline constexpr double kFastGap = 8.0;
// Largest eigenvector condition number accepted: the modal model of the flow is exact to
// about that many ulps of the state, so beyond it the Taylor path (exact to a few) is kept.
inline constexpr double kMaxModalCondition = 1e4;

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

// The decomposition of one A, kept: flows of the same plant share it (see System), and an A
// changed since gives a new one. Fast modes are not marked (Flow marks them for its leaks).
class ModalCache {
 public:
  // The decomposition of A, or null (with the reason in `why`, if given) if it has none; safe
  // from any thread.
  std::shared_ptr<const ModalBasis> get(const Eigen::MatrixXd& A, Refusal* why = nullptr);

 private:
  std::mutex mutex_;
  bool computed_ = false;
  Eigen::MatrixXd A_;
  std::shared_ptr<const ModalBasis> basis_;
  Refusal refusal_;
};

}  // namespace neurospike
