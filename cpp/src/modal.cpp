#include "neurospike/modal.hpp"

#include "neurospike/balance.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace neurospike {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

double norm1(const Eigen::MatrixXd& M) { return M.cwiseAbs().colwise().sum().maxCoeff(); }

}  // namespace

bool modal_basis(const Eigen::MatrixXd& A, double mu_max, ModalBasis& out) {
  const Eigen::Index n = A.rows();
  if (n == 0) return false;
  // Balance first (exactly, in powers of two): a change of units scales the eigenvectors'
  // components apart and with them the basis' condition number; balancing undoes it.
  const std::vector<int> e = osborne_exponents(A);
  Eigen::MatrixXd As = A;
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      As(i, j) = std::ldexp(As(i, j), e[static_cast<std::size_t>(j)] - e[static_cast<std::size_t>(i)]);
  Eigen::EigenSolver<Eigen::MatrixXd> es(As, true);
  if (es.info() != Eigen::Success) return false;
  Eigen::MatrixXd W = es.pseudoEigenvectors();
  const Eigen::MatrixXd D = es.pseudoEigenvalueMatrix();
  if (!W.allFinite() || !D.allFinite()) return false;

  std::vector<Mode> modes;
  for (Eigen::Index i = 0; i < n;) {
    Mode m;
    m.col = static_cast<int>(i);
    if (i + 1 < n && D(i, i + 1) != 0.0) {
      // Eigen's 2x2 block of the pair a +- i b is [[a, b], [-b, a]].
      const double a = D(i, i), b = D(i, i + 1);
      if (D(i + 1, i) != -b || D(i + 1, i + 1) != a) return false;
      m.pair = true;
      m.lambda = {a, -b};
      const double s = W.middleCols(i, 2).norm();
      if (!(s > 0.0)) return false;
      W.middleCols(i, 2) /= s;
      i += 2;
    } else {
      m.lambda = {D(i, i), 0.0};
      const double s = W.col(i).norm();
      if (!(s > 0.0)) return false;
      W.col(i) /= s;
      i += 1;
    }
    modes.push_back(m);
  }
  // The decomposition must describe A to rounding: a defective A gives nearly parallel
  // eigenvectors, caught by the condition number below, and a failed iteration a residual.
  const Eigen::MatrixXd R = As * W - W * D;
  const double normA = norm1(As);
  if (!(norm1(R) <= 64.0 * static_cast<double>(n) * kEps * std::max(normA, 1e-300) * norm1(W))) return false;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(W);
  if (!lu.isInvertible()) return false;
  const Eigen::MatrixXd Winv = lu.inverse();
  const double cond = norm1(W) * norm1(Winv);
  if (!(cond <= kMaxModalCondition)) return false;

  // Fast modes: the largest set, taken in order of decreasing |lambda|, whose every member
  // decays at least kFastGap times faster than any rate left (the other modes and the leaks).
  std::vector<std::size_t> order(modes.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return std::abs(modes[a].lambda) > std::abs(modes[b].lambda);
  });
  std::size_t nfast = 0;
  double worst_fast = -std::numeric_limits<double>::infinity();  // max Re lambda among the first k
  for (std::size_t k = 1; k <= order.size(); ++k) {
    worst_fast = std::max(worst_fast, modes[order[k - 1]].lambda.real());
    const double rest = std::max(mu_max, k < order.size() ? std::abs(modes[order[k]].lambda) : 0.0);
    if (worst_fast <= -kFastGap * rest && worst_fast < 0.0) nfast = k;
  }
  double slow = mu_max;
  for (std::size_t k = 0; k < order.size(); ++k) {
    Mode& m = modes[order[k]];
    m.fast = k < nfast;
    if (!m.fast) slow = std::max(slow, std::abs(m.lambda));
  }

  // Fold the balancing into the basis: x = S W f, f = W^-1 S^-1 x, exactly.
  out.V = W;
  out.Vinv = Winv;
  for (Eigen::Index i = 0; i < n; ++i) {
    out.V.row(i) *= std::ldexp(1.0, e[static_cast<std::size_t>(i)]);
    out.Vinv.col(i) *= std::ldexp(1.0, -e[static_cast<std::size_t>(i)]);
  }
  out.modes = std::move(modes);
  out.condition = cond;
  out.slow_rate = slow;
  return true;
}

std::shared_ptr<const ModalBasis> ModalCache::get(const Eigen::MatrixXd& A, double mu_max) {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (!computed_ || mu_max != mu_max_ || A.rows() != A_.rows() || A.cols() != A_.cols() || A != A_) {
    auto basis = std::make_shared<ModalBasis>();
    basis_ = modal_basis(A, mu_max, *basis) ? std::move(basis) : nullptr;
    A_ = A;
    mu_max_ = mu_max;
    computed_ = true;
  }
  return basis_;
}

std::shared_ptr<ModalCache> make_modal_cache() { return std::make_shared<ModalCache>(); }

}  // namespace neurospike
