#include "neurospike/blocks.hpp"

#include "neurospike/balance.hpp"

#include "lapack.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numeric>
#include <sstream>

namespace neurospike {

namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Cd = std::complex<double>;

constexpr double kEps = std::numeric_limits<double>::epsilon();

int to_int(Index i) { return static_cast<int>(i); }
double norm1(const MatrixXd& M) { return M.size() ? M.cwiseAbs().colwise().sum().maxCoeff() : 0.0; }

// C = alpha op(A) op(B) + beta C, through the optimised BLAS (Eigen's own product is
// compiled for the baseline ISA only).
void gemm(const MatrixXd& A, bool ta, const MatrixXd& B, bool tb, double alpha, double beta, MatrixXd& C) {
  const int m = to_int(ta ? A.cols() : A.rows()), k = to_int(ta ? A.rows() : A.cols());
  const int n = to_int(tb ? B.rows() : B.cols());
  if (beta == 0.0) C.resize(m, n);
  if (m == 0 || n == 0) return;
  const int lda = std::max(1, to_int(A.rows())), ldb = std::max(1, to_int(B.rows())), ldc = std::max(1, m);
  dgemm_(ta ? "T" : "N", tb ? "T" : "N", &m, &n, &k, &alpha, A.data(), &lda, B.data(), &ldb, &beta, C.data(), &ldc,
         1, 1);
}

// Error-free transformations: a + b = s + e and a b = p + e exactly.
inline void two_sum(double a, double b, double& s, double& e) {
  s = a + b;
  const double bb = s - a;
  e = (a - (s - bb)) + (b - bb);
}

// The size of the Schur form's diagonal block at k: 1, or 2 for a complex pair.
Index diagonal_size(const MatrixXd& T, Index k) { return (k + 1 < T.rows() && T(k + 1, k) != 0.0) ? 2 : 1; }

// Eigenvalues of a standardised Schur diagonal block at k (the upper half-plane one of a pair).
Cd schur_eigenvalue(const MatrixXd& T, Index k) {
  if (diagonal_size(T, k) == 1) return {T(k, k), 0.0};
  const double a = T(k, k), bc = T(k, k + 1) * T(k + 1, k);
  return {a, std::sqrt(std::max(-bc, 0.0))};
}

// Gaussian elimination with complete pivoting on K x = b of order m <= 4, pivots below smin
// raised to smin (as dtrsyl perturbs a singular Sylvester equation): x in b.
void solve_small(double K[4][4], double b[4], int m, double smin) {
  int col[4] = {0, 1, 2, 3};
  for (int c = 0; c < m; ++c) {
    int pr = c, pc = c;
    for (int i = c; i < m; ++i)
      for (int j = c; j < m; ++j)
        if (std::abs(K[i][j]) > std::abs(K[pr][pc])) {
          pr = i;
          pc = j;
        }
    std::swap(K[c], K[pr]);
    std::swap(b[c], b[pr]);
    for (int i = 0; i < m; ++i) std::swap(K[i][c], K[i][pc]);
    std::swap(col[c], col[pc]);
    if (std::abs(K[c][c]) < smin) K[c][c] = std::copysign(smin, K[c][c]);
    for (int i = c + 1; i < m; ++i) {
      const double f = K[i][c] / K[c][c];
      for (int j = c + 1; j < m; ++j) K[i][j] -= f * K[c][j];
      b[i] -= f * b[c];
    }
  }
  double x[4];
  for (int c = m - 1; c >= 0; --c) {
    double v = b[c];
    for (int j = c + 1; j < m; ++j) v -= K[c][j] * x[j];
    x[c] = v / K[c][c];
  }
  for (int c = 0; c < m; ++c) b[col[c]] = x[c];
}

// Solve T(b, b) Z - Z T(r, r) = -T(b, r) for the block b = [k, k + p) against the rest
// r = [k + p, n) (Bartels-Stewart: one column block of T(r, r) after the other); Z in `Z`
// (p x (n - k - p)). A singular equation is perturbed as dtrsyl does: its Z is then exact
// when the coupling is zero (A = 0, repeated decoupled eigenvalues) and otherwise too large
// to be accepted. False if Z is not finite.
bool split(const MatrixXd& T, Index k, Index p, MatrixXd& Z) {
  const Index n = T.rows(), r = k + p, q = n - r;
  if (p > 2) {
    // A growing cluster: LAPACK's solver (rare, so its per-call cost does not matter).
    Z = -T.block(k, r, p, q);
    const int m = to_int(p), nn = to_int(q), ld = to_int(n), ldz = std::max(1, m), isgn = -1;
    double scale = 1.0;
    int info = 0;
    dtrsyl_("N", "N", &isgn, &m, &nn, &T(k, k), &ld, &T(r, r), &ld, Z.data(), &ldz, &scale, &info, 1, 1);
    return (info == 0 || info == 1) && scale == 1.0 && Z.allFinite();
  }
  const double smin = std::max(kEps * T.bottomRightCorner(n - k, n - k).cwiseAbs().maxCoeff(),
                               std::numeric_limits<double>::min());
  Z.resize(p, q);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 2, 2> rhs;
  for (Index l = 0; l < q;) {
    const Index w = diagonal_size(T, r + l);
    rhs = -T.block(k, r + l, p, w);
    if (l > 0) rhs.noalias() += Z.leftCols(l) * T.block(r, r + l, l, w);
    // vec(T11 Z_l - Z_l T22_ll) = (I (x) T11 - T22_ll^T (x) I) vec(Z_l)
    double K[4][4] = {}, b[4];
    const int pi = static_cast<int>(p), wi = static_cast<int>(w);
    for (int jj = 0; jj < wi; ++jj)
      for (int ii = 0; ii < pi; ++ii) {
        const int row = jj * pi + ii;
        b[row] = rhs(ii, jj);
        for (int kk = 0; kk < pi; ++kk) K[row][jj * pi + kk] += T(k + ii, k + kk);
        for (int ll = 0; ll < wi; ++ll) K[row][ll * pi + ii] -= T(r + l + ll, r + l + jj);
      }
    solve_small(K, b, pi * wi, smin);
    for (int jj = 0; jj < wi; ++jj)
      for (int ii = 0; ii < pi; ++ii) Z(ii, l + jj) = b[jj * pi + ii];
    l += w;
  }
  return Z.allFinite();
}

// Bring the Schur form T = U^T As U to block form: on return `T`'s diagonal blocks are the
// blocks and its strictly block-upper part holds Zhat (every accepted split), and `U` has
// followed every reordering.
struct Split {
  Index offset, size;
  double coupling;
};

std::vector<Split> cluster(MatrixXd& T, MatrixXd& U, double max_coupling) {
  const Index n = T.rows();
  const int nn = to_int(n);
  std::vector<Split> out;
  std::vector<double> work(static_cast<std::size_t>(n));
  MatrixXd Z;
  const double near = std::sqrt(kEps) * T.cwiseAbs().maxCoeff();
  for (Index k = 0; k < n;) {
    Index p = diagonal_size(T, k);
    int failures = 0;
    for (;;) {
      if (k + p == n) {
        out.push_back({k, p, 0.0});
        break;
      }
      if (split(T, k, p, Z)) {
        const double c = Z.norm();
        if (c <= max_coupling) {
          T.block(k, k + p, p, n - k - p) = Z;
          out.push_back({k, p, c});
          break;
        }
      }
      // The rest's eigenvalue nearest to the block's joins it, and with it every other within
      // twice that distance of the block as it was, or within sqrt(eps) ||T|| (numerically
      // one eigenvalue: a split from it would need a coupling below ~1e-8 ||T||). From the
      // third failure on the block at least doubles: the eigenvalues of a Jordan block of
      // size k split by rounding lie on a circle of radius ~eps^(1/k), and one retry per
      // member would cost O(n^4) on a large one; doubling keeps it O(n^3).
      ++failures;
      const Index before = p;
      std::vector<Cd> mine;
      for (Index i = k; i < k + p; i += diagonal_size(T, i)) mine.push_back(schur_eigenvalue(T, i));
      double reach = -1.0;
      for (;;) {
        Index best = -1;
        double best_d = std::numeric_limits<double>::infinity();
        for (Index j = k + p; j < n; j += diagonal_size(T, j)) {
          const Cd mu = schur_eigenvalue(T, j);
          for (const Cd& l : mine) {
            const double d = std::min(std::abs(l - mu), std::abs(l - std::conj(mu)));
            if (d < best_d) {
              best_d = d;
              best = j;
            }
          }
        }
        if (best < 0 || (reach >= 0.0 && best_d > reach && (failures < 3 || p >= 2 * before))) break;
        if (reach < 0.0) reach = std::max(2.0 * best_d, near);
        if (best == k + p) {
          p += diagonal_size(T, best);
          continue;
        }
        int ifst = to_int(best) + 1, ilst = to_int(k + p) + 1, info = 0;
        dtrexc_("V", &nn, T.data(), &nn, U.data(), &nn, &ifst, &ilst, work.data(), &info, 1);
        // A swap refused (the two blocks too close to exchange stably) leaves the moving block
        // at ilst: everything up to it joins.
        const Index at = static_cast<Index>(ilst - 1);
        p = at + diagonal_size(T, at) - k;
      }
    }
    k += p;
  }
  return out;
}

// The product A X with every entry to about 2^-20 ulp (Ozaki's splitting): A = A1 + A2 by
// rows and X = X1 + X2 by columns, with A1, X1 holding so few leading bits that every
// partial sum of A1 X1 is exact in double. Returns A1 X1 exactly in `exact` and the rest,
// A1 X2 + A2 X, rounded in `rest` (its own error ~ eps 2^-(53 - beta) |A| |X|).
void split_rows(const MatrixXd& M, bool by_rows, int beta, MatrixXd& hi) {
  hi.resize(M.rows(), M.cols());
  const Index outer = by_rows ? M.rows() : M.cols();
  for (Index i = 0; i < outer; ++i) {
    const double mx = by_rows ? M.row(i).cwiseAbs().maxCoeff() : M.col(i).cwiseAbs().maxCoeff();
    if (!(mx > 0.0)) {
      if (by_rows) hi.row(i).setZero(); else hi.col(i).setZero();
      continue;
    }
    const double sigma = std::ldexp(1.0, std::ilogb(mx) + 1 + beta);
    if (by_rows) {
      for (Index j = 0; j < M.cols(); ++j) hi(i, j) = (M(i, j) + sigma) - sigma;
    } else {
      for (Index j = 0; j < M.rows(); ++j) hi(j, i) = (M(j, i) + sigma) - sigma;
    }
  }
}

void exact_product(const MatrixXd& A, const MatrixXd& X, MatrixXd& exact, MatrixXd& rest) {
  const Index n = A.cols();
  const int beta = static_cast<int>(std::ceil((53.0 + std::log2(static_cast<double>(std::max<Index>(n, 2)))) / 2.0));
  MatrixXd A1, X1;
  split_rows(A, true, beta, A1);
  split_rows(X, false, beta, X1);
  const MatrixXd A2 = A - A1, X2 = X - X1;  // exact
  gemm(A1, false, X1, false, 1.0, 0.0, exact);
  gemm(A1, false, X2, false, 1.0, 0.0, rest);
  gemm(A2, false, X, false, 1.0, 1.0, rest);
}

// A X - X D on block b's columns, to far below the rounding of either product: A X from
// exact_product (P exact, Q the rest), X D summed in double-double.
MatrixXd block_residual(const MatrixXd& P, const MatrixXd& Q, const MatrixXd& X, const Split& b, const MatrixXd& D) {
  const Index n = X.rows(), o = b.offset, s = b.size;
  MatrixXd R(n, s);
  if (s > 8) {
    // A large cluster: X_b D_b by the same error-free splitting as A X, O(n s^2) in BLAS.
    MatrixXd P2, Q2;
    exact_product(X.middleCols(o, s), D, P2, Q2);
    for (Index j = 0; j < s; ++j)
      for (Index i = 0; i < n; ++i) {
        double hi, e;
        two_sum(P(i, o + j), -P2(i, j), hi, e);
        R(i, j) = hi + ((e + Q(i, o + j)) - Q2(i, j));
      }
    return R;
  }
  for (Index j = 0; j < s; ++j)
    for (Index i = 0; i < n; ++i) {
      double hi = P(i, o + j), lo = Q(i, o + j);
      for (Index l = 0; l < s; ++l) {
        const double a = -X(i, o + l), d = D(l, j);
        const double prod = a * d, err = std::fma(a, d, -prod);
        double sum, e;
        two_sum(hi, prod, sum, e);
        hi = sum;
        lo += e + err;
      }
      R(i, j) = hi + lo;
    }
  return R;
}

struct Refined {
  double correction = 0.0, residual = 0.0;
};

// One pair's Newton correction of the basis, S_i Z - Z S_j = -F_ij (S the standardised Schur
// blocks, which the refined blocks differ from by rounding), into Z at (oi, oj). Left zero when
// the pair is one eigenspace to working precision (A = 0, repeated decoupled eigenvalues):
// a correction is small, a large one means the equation is singular, not the basis wrong.
void pair_correction(const MatrixXd& Si, const MatrixXd& Sj, const MatrixXd& F, Index oi, Index oj, MatrixXd& Z) {
  const Index p = Si.rows(), q = Sj.rows();
  constexpr double kLargest = 1e-3;
  if (p * q <= 4) {
    double K[4][4] = {}, b[4];
    const int pi = static_cast<int>(p), qi = static_cast<int>(q);
    double big = 0.0;
    for (int jj = 0; jj < qi; ++jj)
      for (int ii = 0; ii < pi; ++ii) {
        const int row = jj * pi + ii;
        b[row] = -F(oi + ii, oj + jj);
        for (int kk = 0; kk < pi; ++kk) K[row][jj * pi + kk] += Si(ii, kk);
        for (int ll = 0; ll < qi; ++ll) K[row][ll * pi + ii] -= Sj(ll, jj);
        big = std::max({big, std::abs(Si(ii, ii)), std::abs(Sj(jj, jj))});
      }
    solve_small(K, b, pi * qi, std::max(kEps * big, std::numeric_limits<double>::min()));
    for (int r = 0; r < pi * qi; ++r)
      if (!(std::abs(b[r]) <= kLargest)) return;
    for (int jj = 0; jj < qi; ++jj)
      for (int ii = 0; ii < pi; ++ii) Z(oi + ii, oj + jj) = b[jj * pi + ii];
    return;
  }
  MatrixXd C = -F.block(oi, oj, p, q);
  const int m = to_int(p), nn = to_int(q), isgn = -1;
  double scale = 1.0;
  int info = 0;
  dtrsyl_("N", "N", &isgn, &m, &nn, Si.data(), &m, Sj.data(), &nn, C.data(), &m, &scale, &info, 1, 1);
  if (info == 0 && scale == 1.0 && C.allFinite() && C.cwiseAbs().maxCoeff() <= kLargest) Z.block(oi, oj, p, q) = C;
}

// Newton refinement of A X = X D against exact residuals R = A X - X D: with F = X^-1 R, the
// blocks take D_i += F_ii and the basis X (I + Z), X^-1 (I - Z), S_i Z_ij - Z_ij S_j = -F_ij.
// A backward stable Schur form leaves both off by ~eps ||A||: on a stiff plant the slow
// eigenvalues lose digits, and the couplings between slow blocks, Y_i A X_j, are then as
// large as eps ||A|| against rates of order 1, which a flow in block coordinates would
// integrate. After one step they are ~eps |lambda| cond. The last step corrects only the
// blocks (D_i += Y_i R_i, the projection of A on the final basis) and measures: each step
// costs three products of n^3 for A X, the others two more for X^-1 R and one for the basis.
Refined refine(const MatrixXd& As, MatrixXd& X, MatrixXd& Xinv, const std::vector<Split>& blocks,
               const std::vector<MatrixXd>& S, std::vector<MatrixXd>& D, int iterations) {
  Refined out;
  const Index n = As.rows();
  const double normA = norm1(As);
  MatrixXd P, Q, R(n, n), F, Z(n, n);
  if (iterations == 0) return out;
  for (int it = 0; it < iterations; ++it) {
    exact_product(As, X, P, Q);
    for (std::size_t b = 0; b < blocks.size(); ++b)
      R.middleCols(blocks[b].offset, blocks[b].size) = block_residual(P, Q, X, blocks[b], D[b]);
    const bool last = it + 1 == iterations;
    out.correction = 0.0;
    if (!last) gemm(Xinv, false, R, false, 1.0, 0.0, F);
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const Index o = blocks[b].offset, sz = blocks[b].size;
      const MatrixXd dD = last ? MatrixXd(Xinv.middleRows(o, sz) * R.middleCols(o, sz)) : MatrixXd(F.block(o, o, sz, sz));
      const double scale = std::max(norm1(D[b]), kEps * normA);
      out.correction = std::max(out.correction, scale > 0.0 ? norm1(dD) / scale : 0.0);
      D[b] += dD;
    }
    const double denom = normA * norm1(X);
    out.residual = denom > 0.0 ? norm1(R) / denom : 0.0;
    if (last) break;
    Z.setZero();
    for (std::size_t i = 0; i < blocks.size(); ++i)
      for (std::size_t j = 0; j < blocks.size(); ++j)
        if (i != j) pair_correction(S[i], S[j], F, blocks[i].offset, blocks[j].offset, Z);
    MatrixXd T;  // BLAS forbids the output to alias an input
    gemm(X, false, Z, false, 1.0, 0.0, T);
    X += T;
    gemm(Z, false, Xinv, false, 1.0, 0.0, T);
    Xinv -= T;
  }
  return out;
}

// The block's eigenvalues and their extremes; a cluster's read from its Schur block S (those
// of the refined block differ by rounding, amplified by the cluster's own conditioning).
void describe(Block& b, const MatrixXd& S) {
  const MatrixXd& M = b.matrix;
  b.eigenvalues.clear();
  if (b.size == 1) {
    b.eigenvalues.push_back({M(0, 0), 0.0});
  } else if (b.size == 2) {
    const double h = 0.5 * (M(0, 0) + M(1, 1)), d = 0.5 * (M(0, 0) - M(1, 1));
    const double disc = d * d + M(0, 1) * M(1, 0);
    if (disc < 0.0) {
      b.eigenvalues.push_back({h, std::sqrt(-disc)});
      b.eigenvalues.push_back({h, -std::sqrt(-disc)});
    } else {
      // The root of larger magnitude first, the other from the determinant (no cancellation).
      const double r = h + std::copysign(std::sqrt(disc), h);
      const double det = M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0);
      b.eigenvalues.push_back({r, 0.0});
      b.eigenvalues.push_back({r != 0.0 ? det / r : 0.0, 0.0});
    }
  } else {
    for (Index i = 0; i < b.size; i += diagonal_size(S, i)) {
      const Cd l = schur_eigenvalue(S, i);
      b.eigenvalues.push_back(l);
      if (diagonal_size(S, i) == 2) b.eigenvalues.push_back(std::conj(l));
    }
  }
  b.min_real = std::numeric_limits<double>::infinity();
  b.max_real = -std::numeric_limits<double>::infinity();
  b.max_imag = 0.0;
  b.rate = 0.0;
  for (const Cd& l : b.eigenvalues) {
    b.min_real = std::min(b.min_real, l.real());
    b.max_real = std::max(b.max_real, l.real());
    b.max_imag = std::max(b.max_imag, std::abs(l.imag()));
    b.rate = std::max(b.rate, std::abs(l));
  }
}

BlockDecomposition fail(BlockInfo info, const std::string& message) {
  BlockDecomposition d;
  d.info = info;
  d.message = message;
  return d;
}

}  // namespace

const char* to_string(BlockInfo info) {
  switch (info) {
    case BlockInfo::Success: return "success";
    case BlockInfo::InvalidInput: return "invalid input";
    case BlockInfo::NoConvergence: return "no convergence";
    case BlockInfo::IllConditioned: return "ill-conditioned";
    case BlockInfo::NotAccurate: return "not accurate";
  }
  return "?";
}

const char* to_string(BlockKind kind) {
  switch (kind) {
    case BlockKind::Real: return "real";
    case BlockKind::ComplexPair: return "complex pair";
    case BlockKind::Cluster: return "cluster";
  }
  return "?";
}

MatrixXd BlockDecomposition::block_diagonal() const {
  const Index n = X.cols();
  MatrixXd D = MatrixXd::Zero(n, n);
  for (const Block& b : blocks) D.block(b.offset, b.offset, b.size, b.size) = b.matrix;
  return D;
}

BlockDecomposition block_decomposition(const MatrixXd& A, const BlockOptions& options) {
  const Index n = A.rows();
  if (n == 0 || A.cols() != n) {
    std::ostringstream m;
    m << "A must be square and non-empty, got " << A.rows() << " x " << A.cols();
    return fail(BlockInfo::InvalidInput, m.str());
  }
  if (!A.allFinite()) return fail(BlockInfo::InvalidInput, "A has a non-finite entry");
  if (!(options.max_coupling > 0.0) || !(options.max_condition >= 1.0) || options.refinements < 0)
    return fail(BlockInfo::InvalidInput, "options: max_coupling > 0, max_condition >= 1, refinements >= 0");
  // 1. Balance exactly, then the real Schur form.
  const std::vector<int> e = osborne_exponents(A);
  MatrixXd As(n, n);
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < n; ++i)
      As(i, j) = std::ldexp(A(i, j), e[static_cast<std::size_t>(j)] - e[static_cast<std::size_t>(i)]);
  MatrixXd T = As, U(n, n);
  {
    const int nn = to_int(n);
    int sdim = 0, info = 0, lwork = -1;
    std::vector<double> wr(static_cast<std::size_t>(n)), wi(static_cast<std::size_t>(n));
    double query = 0.0;
    dgees_("V", "N", nullptr, &nn, T.data(), &nn, &sdim, wr.data(), wi.data(), U.data(), &nn, &query, &lwork,
           nullptr, &info, 1, 1);
    lwork = std::max(1, static_cast<int>(query));
    std::vector<double> work(static_cast<std::size_t>(lwork));
    dgees_("V", "N", nullptr, &nn, T.data(), &nn, &sdim, wr.data(), wi.data(), U.data(), &nn, work.data(), &lwork,
           nullptr, &info, 1, 1);
    if (info != 0) {
      std::ostringstream m;
      m << "the real Schur iteration (dgees) did not converge: info = " << info;
      return fail(BlockInfo::NoConvergence, m.str());
    }
  }
  // 2. Cluster and split.
  const std::vector<Split> splits = cluster(T, U, options.max_coupling);
  // 3. X = U M^-1, X^-1 = M U^T with M = I - Zhat (unit upper triangular).
  MatrixXd M = -T.triangularView<Eigen::StrictlyUpper>().toDenseMatrix();
  std::vector<MatrixXd> S, D;
  for (const Split& s : splits) {
    S.push_back(T.block(s.offset, s.offset, s.size, s.size));
    M.block(s.offset, s.offset, s.size, s.size).setZero();
  }
  M.diagonal().setOnes();
  D = S;
  MatrixXd X = U, Xinv = U.transpose();
  {
    const int nn = to_int(n);
    const double one = 1.0;
    dtrsm_("R", "U", "N", "U", &nn, &nn, &one, M.data(), &nn, X.data(), &nn, 1, 1, 1, 1);
    dtrmm_("L", "U", "N", "U", &nn, &nn, &one, M.data(), &nn, Xinv.data(), &nn, 1, 1, 1, 1);
  }
  // Each block's columns scaled by a power of two (exactly) to balance ||X_i|| against ||Y_i||:
  // the splits leave them unnormalised, and their spread would enter the condition number.
  for (const Split& s : splits) {
    const double cx = X.middleCols(s.offset, s.size).norm(), cy = Xinv.middleRows(s.offset, s.size).norm();
    if (!(cx > 0.0) || !(cy > 0.0)) continue;
    const int k = static_cast<int>(std::lround(0.5 * std::log2(cy / cx)));
    X.middleCols(s.offset, s.size) *= std::ldexp(1.0, k);
    Xinv.middleRows(s.offset, s.size) *= std::ldexp(1.0, -k);
  }
  // 4. Refine against exact residuals.
  const Refined r = refine(As, X, Xinv, splits, S, D, options.refinements);
  BlockDecomposition out;
  out.correction = r.correction;
  out.residual = r.residual;
  out.condition = norm1(X) * norm1(Xinv);

  // Blocks from slow to fast; the balancing folded into the basis.
  std::vector<Block> blocks(splits.size());
  for (std::size_t b = 0; b < splits.size(); ++b) {
    Block& bl = blocks[b];
    bl.offset = splits[b].offset;
    bl.size = splits[b].size;
    bl.coupling = splits[b].coupling;
    bl.matrix = D[b];
    // A standard 2x2 block [[a, b], [c, a]] is a pair whose complex eigenvectors have condition
    // about sqrt(|b / c|): far from 1 it is a Jordan block split by rounding, a cluster.
    const bool pair = bl.size == 2 && S[b](1, 0) != 0.0 &&
                      std::max(std::abs(S[b](0, 1)), std::abs(S[b](1, 0))) <=
                          options.max_coupling * options.max_coupling *
                              std::min(std::abs(S[b](0, 1)), std::abs(S[b](1, 0)));
    bl.kind = bl.size == 1 ? BlockKind::Real : pair ? BlockKind::ComplexPair : BlockKind::Cluster;
    describe(bl, S[b]);
    bl.projector_norm = X.middleCols(bl.offset, bl.size).norm() * Xinv.middleRows(bl.offset, bl.size).norm();
  }
  std::vector<std::size_t> order(blocks.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return blocks[a].rate < blocks[b].rate; });
  out.X.resize(n, n);
  out.Xinv.resize(n, n);
  Index at = 0;
  for (std::size_t k : order) {
    Block bl = blocks[k];
    out.X.middleCols(at, bl.size) = X.middleCols(bl.offset, bl.size);
    out.Xinv.middleRows(at, bl.size) = Xinv.middleRows(bl.offset, bl.size);
    bl.offset = at;
    at += bl.size;
    out.blocks.push_back(std::move(bl));
  }
  for (Index i = 0; i < n; ++i) {
    out.X.row(i) *= std::ldexp(1.0, e[static_cast<std::size_t>(i)]);
    out.Xinv.col(i) *= std::ldexp(1.0, -e[static_cast<std::size_t>(i)]);
  }

  // Backward stable to rounding, and the projection converged (its last step a few ulps).
  const double tol = 64.0 * static_cast<double>(n) * kEps;
  if (!out.X.allFinite() || !out.Xinv.allFinite() || !(out.residual <= tol) ||
      (options.refinements > 1 && !(out.correction <= tol * out.condition))) {
    std::ostringstream m;
    m << "the refined decomposition does not reproduce A: residual " << out.residual << ", last correction "
      << out.correction << ", tolerance " << tol;
    out.info = BlockInfo::NotAccurate;
    out.message = m.str();
  } else if (!(out.condition <= options.max_condition)) {
    std::ostringstream m;
    m << "||X||_1 ||X^-1||_1 = " << out.condition << " exceeds " << options.max_condition
      << " although every split has ||Z||_F <= " << options.max_coupling << " (" << out.blocks.size()
      << " blocks): the clusters' couplings compound";
    out.info = BlockInfo::IllConditioned;
    out.message = m.str();
  } else {
    out.info = BlockInfo::Success;
  }
  return out;
}

}  // namespace neurospike
