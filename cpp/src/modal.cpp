#include "neurospike/modal.hpp"

#include "neurospike/balance.hpp"

#include "lapack.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <vector>

namespace neurospike {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

double norm1(const Eigen::MatrixXd& M) { return M.cwiseAbs().colwise().sum().maxCoeff(); }

// Error-free transformations: a + b = s + e and a b = p + e exactly.
inline void two_sum(double a, double b, double& s, double& e) {
  s = a + b;
  const double bb = s - a;
  e = (a - (s - bb)) + (b - bb);
}
inline void two_prod(double a, double b, double& p, double& e) {
  p = a * b;
  e = std::fma(a, b, -p);
}

// A double-double accumulator: sums of exact products, rounded once at the end.
struct Acc {
  double hi = 0.0, lo = 0.0;
  void add_prod(double a, double b) {
    double p, e, s, f;
    two_prod(a, b, p, e);
    two_sum(hi, p, s, f);
    hi = s;
    lo += f + e;
  }
  double value() const { return hi + lo; }
};

using Cd = std::complex<double>;

// One column of A times (vr, vi) added to the double-double accumulators of every row: the
// rows are independent, so the loop vectorises (4 rows at a time with FMA, in the clone for
// x86-64-v3; the default clone calls fma from libm). Both clones give the same bits: every
// product is exact and the sums run in the same order.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("arch=x86-64-v3", "default")))
#endif
void add_column(const double* __restrict a, double br, double bi, Eigen::Index n, double* __restrict hr,
                double* __restrict lr, double* __restrict hi, double* __restrict li) {
  for (Eigen::Index i = 0; i < n; ++i) {
    const double pr = a[i] * br, er = std::fma(a[i], br, -pr);
    const double sr = hr[i] + pr, tr = sr - hr[i];
    lr[i] += ((hr[i] - (sr - tr)) + (pr - tr)) + er;
    hr[i] = sr;
    const double pi = a[i] * bi, ei = std::fma(a[i], bi, -pi);
    const double si = hi[i] + pi, ti = si - hi[i];
    li[i] += ((hi[i] - (si - ti)) + (pi - ti)) + ei;
    hi[i] = si;
  }
}

// r = A v - lambda v, each component from exact products summed in double-double: the
// residual of a good eigenpair is a few ulps of ||A|| |v|, which double arithmetic cannot see.
Eigen::VectorXcd residual(const Eigen::MatrixXd& A, const Eigen::VectorXcd& v, Cd lambda) {
  const Eigen::Index n = A.rows();
  std::vector<double> acc(4 * static_cast<std::size_t>(n), 0.0);
  double* hr = acc.data();
  double* lr = hr + n;
  double* hi = lr + n;
  double* li = hi + n;
  for (Eigen::Index j = 0; j < n; ++j) add_column(A.col(j).data(), v[j].real(), v[j].imag(), n, hr, lr, hi, li);
  Eigen::VectorXcd r(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    Acc re{hr[i], lr[i]}, im{hi[i], li[i]};
    re.add_prod(-lambda.real(), v[i].real());
    re.add_prod(lambda.imag(), v[i].imag());
    im.add_prod(-lambda.real(), v[i].imag());
    im.add_prod(-lambda.imag(), v[i].real());
    r[i] = {re.value(), im.value()};
  }
  return r;
}

// Newton refinement of every eigenpair against extended-precision residuals. A backward
// stable eigensolver gives the eigenvalues of A + E with ||E|| ~ eps ||A||: on a stiff plant
// (||A|| = 1e6) the slow eigenvalues are then off by ~1e-10 absolute, which moves every spike
// time a little more at each period. After refinement they are those of A itself to ulps.
// Eigenvectors are corrected in the approximate eigenbasis (first-order perturbation), the
// eigenvalues by the two-sided Rayleigh quotient's correction w^H r / w^H v. `conj_of[j]` is
// the column holding column j's conjugate (j itself for a real mode): its residual is the
// conjugate one, not formed again.
void refine(const Eigen::MatrixXd& A, Eigen::MatrixXcd& Vc, Eigen::VectorXcd& lam, const std::vector<Eigen::Index>& conj_of,
            int iterations) {
  const Eigen::Index n = A.rows();
  const int ni = static_cast<int>(n);
  Eigen::MatrixXcd R(n, n), D(n, n), C(n, n), LU(n, n), VD(n, n);
  std::vector<int> pivots(static_cast<std::size_t>(n));
  for (int it = 0; it < iterations; ++it) {
    for (Eigen::Index j = 0; j < n; ++j) {
      const Eigen::Index c = conj_of[static_cast<std::size_t>(j)];
      if (c < j) {
        R.col(j) = R.col(c).conjugate();
      } else {
        R.col(j) = residual(A, Vc.col(j), lam[j]);
      }
    }
    // Each residual in the eigenbasis, C = Vc^-1 R (LAPACK: the complex products are most of
    // the set-up's cost after the eigensolver).
    LU = Vc;
    C = R;
    int info = 0;
    zgesv_(&ni, &ni, LU.data(), &ni, pivots.data(), C.data(), &ni, &info);
    if (info != 0) return;  // Vc singular: the condition check of the caller refuses the basis
    for (Eigen::Index j = 0; j < n; ++j) lam[j] += C(j, j);
    for (Eigen::Index j = 0; j < n; ++j)
      for (Eigen::Index k = 0; k < n; ++k) {
        const Cd gap = lam[k] - lam[j];
        // (A - lambda_j)(v_j + sum d_k v_k) = 0 to first order: d_k = -c_k / (lambda_k - lambda_j).
        // Modes of (nearly) the same eigenvalue are one eigenspace: no correction between them.
        D(k, j) = (k != j && std::abs(gap) > 1e-8 * (std::abs(lam[j]) + std::abs(lam[k]))) ? -C(k, j) / gap : Cd(0.0);
      }
    const Cd one(1.0, 0.0), zero(0.0, 0.0);
    zgemm_("N", "N", &ni, &ni, &ni, &one, Vc.data(), &ni, D.data(), &ni, &zero, VD.data(), &ni, 1, 1);
    Vc += VD;
    // A first-order correction leaves an error of about its square: below 1e-8 it is done.
    if (D.cwiseAbs().maxCoeff() <= 1e-8) break;
  }
}

// The real eigenvectors W and the block-diagonal D0 of A (A W = W D0), in the form Eigen's
// pseudo-eigenvectors take: a pair a +- i b (b > 0) has the columns u, w of the eigenvector
// u + i w of a + i b and the block [[a, b], [-b, a]]. LAPACK's dgeev (what numpy.linalg.eig
// calls): 3-5x faster than Eigen's EigenSolver from n = 64 on, which would dominate the set-up.
bool eigenpairs(const Eigen::MatrixXd& As, Eigen::MatrixXd& W, Eigen::MatrixXd& D0) {
  const int n = static_cast<int>(As.rows()), one = 1;
  Eigen::MatrixXd a = As;
  W.resize(n, n);
  std::vector<double> wr(static_cast<std::size_t>(n)), wi(static_cast<std::size_t>(n));
  int info = 0, lwork = -1;
  double query = 0.0, vl = 0.0;
  dgeev_("N", "V", &n, a.data(), &n, wr.data(), wi.data(), &vl, &one, W.data(), &n, &query, &lwork, &info, 1, 1);
  if (info != 0) return false;
  lwork = static_cast<int>(query);
  std::vector<double> work(static_cast<std::size_t>(std::max(lwork, 1)));
  dgeev_("N", "V", &n, a.data(), &n, wr.data(), wi.data(), &vl, &one, W.data(), &n, work.data(), &lwork, &info,
         1, 1);
  if (info != 0) return false;
  D0 = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    const std::size_t u = static_cast<std::size_t>(i);
    D0(i, i) = wr[u];
    // dgeev stores a pair with wi > 0 first: columns i, i + 1 are u, w.
    if (wi[u] > 0.0 && i + 1 < n) {
      D0(i + 1, i + 1) = wr[u];
      D0(i, i + 1) = wi[u];
      D0(i + 1, i) = -wi[u];
      ++i;
    }
  }
  return true;
}

}  // namespace

bool modal_decomposition(const Eigen::MatrixXd& A, ModalBasis& out, Refusal* why) {
  auto refuse = [why](RefusalReason r, std::string detail) {
    if (why) *why = Refusal{r, std::move(detail)};
    return false;
  };
  auto failed = [&refuse](const char* what) { return refuse(RefusalReason::DecompositionFailed, what); };
  const Eigen::Index n = A.rows();
  if (n == 0) return failed("the plant has no states");
  // Balance first (exactly, in powers of two): a change of units scales the eigenvectors'
  // components apart and with them the basis' condition number; balancing undoes it.
  const std::vector<int> e = osborne_exponents(A);
  Eigen::MatrixXd As = A;
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      As(i, j) = std::ldexp(As(i, j), e[static_cast<std::size_t>(j)] - e[static_cast<std::size_t>(i)]);
  Eigen::MatrixXd W, D0;
  if (!eigenpairs(As, W, D0)) return failed("the eigenvalue iteration (dgeev) did not converge");
  if (!W.allFinite() || !D0.allFinite()) return failed("the eigenvectors are not finite");

  std::vector<Mode> modes;
  for (Eigen::Index i = 0; i < n;) {
    Mode m;
    m.col = static_cast<int>(i);
    if (i + 1 < n && D0(i, i + 1) != 0.0) {
      // The 2x2 block of the pair a +- i b is [[a, b], [-b, a]].
      const double a = D0(i, i), b = D0(i, i + 1);
      if (D0(i + 1, i) != -b || D0(i + 1, i + 1) != a) return failed("a complex pair's block is not in normal form");
      m.pair = true;
      m.lambda = {a, -b};
      const double s = W.middleCols(i, 2).norm();
      if (!(s > 0.0)) return refuse(RefusalReason::Defective, "an eigenvector is zero");
      W.middleCols(i, 2) /= s;
      i += 2;
    } else {
      m.lambda = {D0(i, i), 0.0};
      const double s = W.col(i).norm();
      if (!(s > 0.0)) return refuse(RefusalReason::Defective, "an eigenvector is zero");
      W.col(i) /= s;
      i += 1;
    }
    modes.push_back(m);
  }
  // Refine the eigenpairs in complex form (a pair's vector V_a - i V_b belongs to a - i b,
  // its conjugate to a + i b), then write them back in the real block form.
  {
    Eigen::MatrixXcd Vc(n, n);
    Eigen::VectorXcd lam(n);
    std::vector<Eigen::Index> conj_of(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) conj_of[static_cast<std::size_t>(i)] = i;
    for (const Mode& m : modes) {
      if (m.pair) {
        conj_of[static_cast<std::size_t>(m.col)] = m.col + 1;
        conj_of[static_cast<std::size_t>(m.col + 1)] = m.col;
        const Eigen::VectorXcd v = W.col(m.col).cast<Cd>() - Cd(0.0, 1.0) * W.col(m.col + 1).cast<Cd>();
        Vc.col(m.col) = v;
        Vc.col(m.col + 1) = v.conjugate();
        lam[m.col] = m.lambda;
        lam[m.col + 1] = std::conj(m.lambda);
      } else {
        Vc.col(m.col) = W.col(m.col).cast<Cd>();
        lam[m.col] = m.lambda;
      }
    }
    refine(As, Vc, lam, conj_of, 2);
    if (!Vc.allFinite() || !lam.allFinite()) return failed("the refined eigenpairs are not finite");
    for (Mode& m : modes) {
      if (m.pair) {
        // Keep the pair conjugate: its two refined halves agree to rounding.
        m.lambda = 0.5 * (lam[m.col] + std::conj(lam[m.col + 1]));
        const Eigen::VectorXcd v = 0.5 * (Vc.col(m.col) + Vc.col(m.col + 1).conjugate());
        W.col(m.col) = v.real();
        W.col(m.col + 1) = -v.imag();
      } else {
        m.lambda = {lam[m.col].real(), 0.0};
        W.col(m.col) = Vc.col(m.col).real();
      }
    }
  }
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(n, n);
  for (const Mode& m : modes) {
    D(m.col, m.col) = m.lambda.real();
    if (m.pair) {
      D(m.col + 1, m.col + 1) = m.lambda.real();
      D(m.col, m.col + 1) = -m.lambda.imag();
      D(m.col + 1, m.col) = m.lambda.imag();
    }
  }

  // The decomposition must describe A to rounding: a defective A gives nearly parallel
  // eigenvectors, caught by the condition number below, and a failed iteration a residual.
  // (LAPACK's products and inverse, like the eigensolver: Eigen's full-pivoting LU and
  // products were a tenth of the set-up at n = 256.)
  const int ni = static_cast<int>(n);
  Eigen::MatrixXd R(n, n);
  {
    const double one = 1.0, zero = 0.0;
    dgemm_("N", "N", &ni, &ni, &ni, &one, As.data(), &ni, W.data(), &ni, &zero, R.data(), &ni, 1, 1);
    for (const Mode& m : modes) {  // W D, D block diagonal: column by column
      if (m.pair) {
        const Eigen::VectorXd a = W.col(m.col), b = W.col(m.col + 1);
        R.col(m.col) -= D(m.col, m.col) * a + D(m.col + 1, m.col) * b;
        R.col(m.col + 1) -= D(m.col, m.col + 1) * a + D(m.col + 1, m.col + 1) * b;
      } else {
        R.col(m.col) -= D(m.col, m.col) * W.col(m.col);
      }
    }
  }
  const double normA = norm1(As);
  if (!(norm1(R) <= 64.0 * static_cast<double>(n) * kEps * std::max(normA, 1e-300) * norm1(W)))
    return failed("the eigenpairs do not reproduce A to rounding (residual check)");
  Eigen::MatrixXd Winv = W;
  {
    std::vector<int> pivots(static_cast<std::size_t>(n));
    int info = 0;
    dgetrf_(&ni, &ni, Winv.data(), &ni, pivots.data(), &info);
    if (info != 0)
      return refuse(RefusalReason::Defective,
                    "the eigenvectors are linearly dependent (A has a Jordan block: not diagonalisable)");
    int lwork = -1;
    double query = 0.0;
    dgetri_(&ni, Winv.data(), &ni, pivots.data(), &query, &lwork, &info);
    lwork = std::max(static_cast<int>(query), 1);
    std::vector<double> work(static_cast<std::size_t>(lwork));
    dgetri_(&ni, Winv.data(), &ni, pivots.data(), work.data(), &lwork, &info);
    if (info != 0) return failed("the eigenvector basis could not be inverted (dgetri)");
  }
  const double cond = norm1(W) * norm1(Winv);
  if (!(cond <= kMaxModalCondition)) {
    // Far beyond the gate the eigenvectors are parallel to rounding: a Jordan block.
    const bool defective = cond > 1e12;
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "%s cond(V) = %.3g > %.0e after balancing (A is %s), and the modal flow would be "
                  "exact only to about cond(V) ulps",
                  defective ? "eigenvectors parallel to rounding," : "ill-conditioned basis", cond, kMaxModalCondition,
                  defective ? "defective: a Jordan block" : "nearly defective");
    return refuse(defective ? RefusalReason::Defective : RefusalReason::IllConditioned, buf);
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
  out.max_sensitivity = 0.0;
  for (Eigen::Index j = 0; j < n; ++j)
    out.max_sensitivity = std::max(out.max_sensitivity, W.col(j).norm() * Winv.row(j).norm());
  out.slow_rate = 0.0;
  return true;
}

double fast_modes(const std::vector<Mode>& modes, double mu_max, std::vector<char>& fast) {
  // The largest set, taken in order of decreasing |lambda|, whose every member decays at least
  // kFastGap times faster than any rate left (the other modes and the leaks).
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
  fast.assign(modes.size(), 0);
  double slow = mu_max;
  for (std::size_t k = 0; k < order.size(); ++k) {
    fast[order[k]] = k < nfast;
    if (k >= nfast) slow = std::max(slow, std::abs(modes[order[k]].lambda));
  }
  return slow;
}

bool modal_basis(const Eigen::MatrixXd& A, double mu_max, ModalBasis& out, Refusal* why) {
  if (!modal_decomposition(A, out, why)) return false;
  std::vector<char> fast;
  out.slow_rate = fast_modes(out.modes, mu_max, fast);
  for (std::size_t j = 0; j < fast.size(); ++j) out.modes[j].fast = fast[j] != 0;
  return true;
}

}  // namespace neurospike
