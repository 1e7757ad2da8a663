// The block-diagonal decomposition: which eigenvalues share a block (Jordan blocks, clusters,
// repeated pairs, fast actuators apart), the reconstruction A X = X D and X^-1 X = I checked
// in long double, and the blocks' eigenvalues against exactly known ones: every test plant
// below is S T S^-1 with T triangular and S, S^-1 integer, formed exactly in integers, so its
// eigenvalues are T's diagonal whatever rounding the solver meets.
#include "neurospike/blocks.hpp"

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

using namespace neurospike;
using Eigen::Index;
using Eigen::MatrixXd;

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
using MatrixL = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
using MatrixI = Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>;

long double norm1(const MatrixL& M) { return M.cwiseAbs().colwise().sum().maxCoeff(); }

// S = L U with unit triangular L, U of entries in {-1, 0, 1}: S and S^-1 integer.
void integer_similarity(Index n, unsigned seed, MatrixI& S, MatrixI& Sinv) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> d(-1, 1);
  MatrixI L = MatrixI::Identity(n, n), U = MatrixI::Identity(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < i; ++j) {
      L(i, j) = d(rng);
      U(j, i) = d(rng);
    }
  // Inverses of unit triangular integer matrices by substitution, in integers.
  auto inv_lower = [n](const MatrixI& M) {
    MatrixI R = MatrixI::Identity(n, n);
    for (Index c = 0; c < n; ++c)
      for (Index i = c + 1; i < n; ++i) {
        std::int64_t s = 0;
        for (Index k = c; k < i; ++k) s += M(i, k) * R(k, c);
        R(i, c) = -s;
      }
    return R;
  };
  const MatrixI Linv = inv_lower(L);
  const MatrixI Uinv = inv_lower(MatrixI(U.transpose())).transpose();
  S = L * U;
  Sinv = Uinv * Linv;
  ASSERT_TRUE((S * Sinv - MatrixI::Identity(n, n)).isZero());
}

// S (T 2^scale_bits) S^-1 / 2^scale_bits, exactly: T's entries times 2^scale_bits must be
// integers and every entry of the product below 2^53.
MatrixXd similar(const MatrixXd& T, unsigned seed, int scale_bits = 0) {
  const Index n = T.rows();
  MatrixI S, Sinv;
  integer_similarity(n, seed, S, Sinv);
  MatrixI Ti(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j) {
      const double v = std::ldexp(T(i, j), scale_bits);
      EXPECT_EQ(v, std::round(v));
      Ti(i, j) = static_cast<std::int64_t>(v);
    }
  const MatrixI P = S * Ti * Sinv;
  MatrixXd A(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j) {
      EXPECT_LT(std::abs(P(i, j)), std::int64_t{1} << 53);
      A(i, j) = std::ldexp(static_cast<double>(P(i, j)), -scale_bits);
    }
  return A;
}

// Q T Q^T, exactly, with Q orthogonal: a product of `reflectors` Householder reflections
// I - v v^T / 2 with v of four entries +-1 (so 2 Q is integer per reflection). T's entries
// times 2^scale_bits must be integers, and the product below 2^53 after scaling.
MatrixXd orthogonally_similar(const MatrixXd& T, unsigned seed, int reflectors, int scale_bits = 0) {
  const Index n = T.rows();
  std::mt19937 rng(seed);
  MatrixI Q2 = MatrixI::Identity(n, n);  // 2^reflectors Q
  for (int r = 0; r < reflectors; ++r) {
    std::vector<Index> idx(static_cast<std::size_t>(n));
    for (Index i = 0; i < n; ++i) idx[static_cast<std::size_t>(i)] = i;
    std::shuffle(idx.begin(), idx.end(), rng);
    Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> v = Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>::Zero(n);
    for (int i = 0; i < 4; ++i) v[idx[static_cast<std::size_t>(i)]] = (rng() & 1) ? 1 : -1;
    const MatrixI H2 = 2 * MatrixI::Identity(n, n) - v * v.transpose();  // 2 H
    Q2 = MatrixI(Q2 * H2);
  }
  const MatrixI I = MatrixI::Identity(n, n) * (std::int64_t{1} << (2 * reflectors));
  EXPECT_TRUE((Q2 * Q2.transpose() - I).isZero());
  MatrixI Ti(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j) {
      const double v = std::ldexp(T(i, j), scale_bits);
      EXPECT_EQ(v, std::round(v));
      Ti(i, j) = static_cast<std::int64_t>(v);
    }
  const MatrixI P = Q2 * Ti * Q2.transpose();
  MatrixXd A(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j) {
      EXPECT_LT(std::abs(P(i, j)), std::int64_t{1} << 53);
      A(i, j) = std::ldexp(static_cast<double>(P(i, j)), -scale_bits - 2 * reflectors);
    }
  return A;
}

// The decomposition reproduces A (A X = X D and X^-1 X = I to rounding, in long double) and
// its blocks tile the state.
void check_reconstruction(const MatrixXd& A, const BlockDecomposition& d) {
  ASSERT_EQ(d.info, BlockInfo::Success) << d.message;
  const Index n = A.rows();
  Index at = 0;
  for (const Block& b : d.blocks) {
    EXPECT_EQ(b.offset, at);
    EXPECT_EQ(b.matrix.rows(), b.size);
    EXPECT_EQ(static_cast<Index>(b.eigenvalues.size()), b.size);
    at += b.size;
  }
  ASSERT_EQ(at, n);
  const MatrixL Al = A.cast<long double>(), X = d.X.cast<long double>(), Y = d.Xinv.cast<long double>();
  const MatrixL D = d.block_diagonal().cast<long double>();
  const long double r = norm1(MatrixL(Al * X - X * D));
  EXPECT_LE(r, 64.0L * n * kEps * norm1(Al) * norm1(X) + 1e-300L) << "A X - X D";
  const long double s = norm1(MatrixL(Y * X - MatrixL::Identity(n, n)));
  EXPECT_LE(s, 64.0L * n * kEps * d.condition) << "X^-1 X - I";
  EXPECT_LE(d.condition, 1e4);
  EXPECT_GE(d.condition, 1.0 - 1e-12);
}

std::vector<std::complex<double>> all_eigenvalues(const BlockDecomposition& d) {
  std::vector<std::complex<double>> l;
  for (const Block& b : d.blocks) l.insert(l.end(), b.eigenvalues.begin(), b.eigenvalues.end());
  return l;
}

// Every expected eigenvalue is matched by a distinct one of the blocks within tol(lambda).
template <class Tol>
void expect_spectrum(const BlockDecomposition& d, std::vector<std::complex<double>> expected, Tol tol) {
  std::vector<std::complex<double>> got = all_eigenvalues(d);
  ASSERT_EQ(got.size(), expected.size());
  for (const std::complex<double>& e : expected) {
    auto best = std::min_element(got.begin(), got.end(), [&](auto a, auto b) { return std::abs(a - e) < std::abs(b - e); });
    EXPECT_LE(std::abs(*best - e), tol(e)) << "eigenvalue " << e.real() << " + " << e.imag() << "i, got "
                                           << best->real() << " + " << best->imag() << "i";
    got.erase(best);
  }
}

int count(const BlockDecomposition& d, BlockKind kind) {
  return static_cast<int>(std::count_if(d.blocks.begin(), d.blocks.end(), [&](const Block& b) { return b.kind == kind; }));
}

MatrixXd double_integrator(double pole) {
  MatrixXd A = MatrixXd::Zero(3, 3);
  A(0, 1) = 1.0;
  A(1, 2) = 1.0;
  A(2, 2) = -pole;
  return A;
}

}  // namespace

// The Jordan block at 0 is one slow block, the actuator a fast real block with its pole to
// the ulp, whether the plant comes triangular or in integer coordinates that mix the states.
TEST(Blocks, DoubleIntegratorWithActuator) {
  for (double pole : {1e3, 1e4, 1e6}) {
    for (unsigned seed : {0u, 1u, 2u}) {
      const MatrixXd A = seed == 0 ? double_integrator(pole) : similar(double_integrator(pole), seed);
      const BlockDecomposition d = block_decomposition(A);
      check_reconstruction(A, d);
      ASSERT_EQ(d.blocks.size(), 2u) << "pole " << pole << " seed " << seed;
      const Block& slow = d.blocks[0];
      const Block& fast = d.blocks[1];
      EXPECT_EQ(slow.kind, BlockKind::Cluster);
      EXPECT_EQ(slow.size, 2);
      EXPECT_EQ(fast.kind, BlockKind::Real);
      EXPECT_NEAR(fast.matrix(0, 0), -pole, 4 * kEps * pole);
      // Nilpotent: trace and determinant 0 to the rounding of the slow block's own entries.
      const double scale = slow.matrix.cwiseAbs().maxCoeff();
      EXPECT_LE(std::abs(slow.matrix.trace()), 16 * kEps * scale);
      EXPECT_LE(std::abs(slow.matrix.determinant()), 16 * kEps * scale * scale);
      EXPECT_GT(scale, 0.1);  // a Jordan block, not a zero matrix
    }
  }
}

// -1 and -1 - 3e-4 with a unit coupling: splitting them would need ||Z|| ~ 3e3, so they stay
// one cluster, apart from a fast pole. With a dyadic gap (2^-12) the plant is exact and the
// cluster's trace and determinant are checked to ulps.
TEST(Blocks, CloseEigenvaluesAreOneCluster) {
  MatrixXd T(3, 3);
  T << -1.0, 1.0, 3.0, 0.0, -1.0 - 3e-4, 1.0, 0.0, 0.0, -1e4;
  BlockDecomposition d = block_decomposition(T);
  check_reconstruction(T, d);
  ASSERT_EQ(d.blocks.size(), 2u);
  EXPECT_EQ(d.blocks[0].kind, BlockKind::Cluster);
  EXPECT_NEAR(d.blocks[0].min_real, -1.0 - 3e-4, 1e-9);
  EXPECT_NEAR(d.blocks[0].max_real, -1.0, 1e-9);

  const double g = std::ldexp(1.0, -12);
  T << -1.0, 1.0, 3.0, 0.0, -1.0 - g, 1.0, 0.0, 0.0, -1048576.0;
  for (unsigned seed : {3u, 4u, 5u}) {
    const MatrixXd A = similar(T, seed, 12);
    d = block_decomposition(A);
    check_reconstruction(A, d);
    ASSERT_EQ(d.blocks.size(), 2u);
    const Block& c = d.blocks[0];
    ASSERT_EQ(c.kind, BlockKind::Cluster);
    const double m = c.matrix.cwiseAbs().maxCoeff();  // the rounding of the block's own entries
    EXPECT_NEAR(c.matrix.trace(), -2.0 - g, 8 * kEps * m);
    EXPECT_NEAR(c.matrix.determinant(), 1.0 + g, 8 * kEps * m * m);
    EXPECT_NEAR(d.blocks[1].matrix(0, 0), -1048576.0, 4 * kEps * 1048576.0);
  }
}

// Refinement: in a stiff plant (||A|| ~ 1e6) the slow eigenvalues come out to the ulp of
// themselves, not of ||A|| (a backward stable Schur form alone is off by ~eps ||A|| = 2e-10).
TEST(Blocks, StiffEigenvaluesToTheUlp) {
  const std::vector<double> lam = {1.0, -1.0, -3.0, -1000.0, -65536.0, -1e6, -2e6};
  const Index n = static_cast<Index>(lam.size());
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> c(-4, 4);
  for (unsigned seed : {11u, 12u, 13u, 14u}) {
    MatrixXd T = MatrixXd::Zero(n, n);
    for (Index i = 0; i < n; ++i) {
      T(i, i) = lam[static_cast<std::size_t>(i)];
      for (Index j = i + 1; j < n; ++j) T(i, j) = c(rng);
    }
    const MatrixXd A = orthogonally_similar(T, seed, 6);
    const BlockDecomposition d = block_decomposition(A);
    check_reconstruction(A, d);
    EXPECT_EQ(count(d, BlockKind::Real), n);
    // Without the refinement the slow eigenvalues are off by about eps ||A||: the test sees it.
    BlockOptions raw;
    raw.refinements = 0;
    const BlockDecomposition r = block_decomposition(A, raw);
    double worst = 0.0;
    for (const Block& b : r.blocks)
      if (b.rate < 10.0) worst = std::max(worst, std::abs(b.matrix(0, 0) - std::round(b.matrix(0, 0))));
    std::printf("seed %u: slow eigenvalues unrefined off by %.3g, refined to the ulp\n", seed, worst);
    std::vector<std::complex<double>> expected(lam.begin(), lam.end());
    expect_spectrum(d, expected, [](std::complex<double> e) { return 2 * kEps * std::abs(e); });
    // The couplings left between slow blocks (which a flow in block coordinates neglects) are
    // of the order of eps times the slow rates, not eps ||A|| = 4e-10.
    const MatrixL C = d.Xinv.cast<long double>() * A.cast<long double>() * d.X.cast<long double>();
    for (const Block& a : d.blocks)
      for (const Block& b : d.blocks)
        if (a.offset != b.offset && a.rate < 10.0 && b.rate < 10.0) {
          EXPECT_LE(std::abs(static_cast<double>(C(a.offset, b.offset))), 64 * kEps * 10.0 * d.condition)
              << "coupling of the slow blocks at " << a.offset << " and " << b.offset;
        }
  }
}

// A 2-mass spring chain (two lightly damped pairs) with a force actuator at -1e6.
TEST(Blocks, SpringChainWithActuator) {
  MatrixXd A = MatrixXd::Zero(5, 5);
  const double K[2][2] = {{2.0, -1.0}, {-1.0, 1.0}};
  for (int i = 0; i < 2; ++i) {
    A(i, 2 + i) = 1.0;
    for (int j = 0; j < 2; ++j) {
      A(2 + i, j) = -K[i][j];
      A(2 + i, 2 + j) = -0.02 * K[i][j];
    }
  }
  A(2, 4) = 1.0;
  A(4, 4) = -1e6;
  const BlockDecomposition d = block_decomposition(A);
  check_reconstruction(A, d);
  EXPECT_EQ(count(d, BlockKind::ComplexPair), 2);
  ASSERT_EQ(count(d, BlockKind::Real), 1);
  EXPECT_NEAR(d.blocks.back().matrix(0, 0), -1e6, 4 * kEps * 1e6);
  // The pairs: eigenvalues of the undamped chain's K are (3 -+ sqrt 5) / 2.
  std::vector<std::complex<double>> expected = {-1e6};
  for (double k : {(3.0 - std::sqrt(5.0)) / 2.0, (3.0 + std::sqrt(5.0)) / 2.0}) {
    const double re = -0.01 * k, im = std::sqrt(k - re * re);
    expected.push_back({re, im});
    expected.push_back({re, -im});
  }
  expect_spectrum(d, expected, [](std::complex<double> e) { return 16 * kEps * std::max(1.0, std::abs(e)); });
}

// The lightly damped beam (tools/plants.py): 20 pairs at omega_i = i^2, zeta = 0.005.
TEST(Blocks, FlexibleBeam) {
  const int modes = 20;
  MatrixXd A = MatrixXd::Zero(2 * modes, 2 * modes);
  std::vector<std::complex<double>> expected;
  for (int i = 0; i < modes; ++i) {
    const double w = (i + 1.0) * (i + 1.0), zeta = 0.005;
    A(2 * i, 2 * i + 1) = w;
    A(2 * i + 1, 2 * i) = -w;
    A(2 * i + 1, 2 * i + 1) = -2 * zeta * w;
    expected.push_back({-zeta * w, w * std::sqrt(1 - zeta * zeta)});
    expected.push_back({-zeta * w, -w * std::sqrt(1 - zeta * zeta)});
  }
  const BlockDecomposition d = block_decomposition(A);
  check_reconstruction(A, d);
  EXPECT_EQ(count(d, BlockKind::ComplexPair), modes);
  expect_spectrum(d, expected, [](std::complex<double> e) { return 8 * kEps * std::abs(e); });
  for (std::size_t k = 1; k < d.blocks.size(); ++k) EXPECT_LE(d.blocks[k - 1].rate, d.blocks[k].rate);
}

// Random plants n = 32 .. 256: reconstruction, and (to n = 128, where it is quick) the
// spectrum against Eigen's own eigenvalue solver (a different QR implementation), within
// their conditioning.
TEST(Blocks, RandomPlants) {
  for (int n : {32, 64, 128, 256}) {
    std::mt19937 rng(static_cast<unsigned>(n));
    std::normal_distribution<double> g;
    MatrixXd A(n, n);
    for (Index i = 0; i < n; ++i)
      for (Index j = 0; j < n; ++j) A(i, j) = g(rng) / std::sqrt(static_cast<double>(n)) - (i == j ? 1.2 : 0.0);
    const BlockDecomposition d = block_decomposition(A);
    check_reconstruction(A, d);
    if (n <= 128) {
      Eigen::EigenSolver<MatrixXd> es(A, false);
      std::vector<std::complex<double>> expected(es.eigenvalues().data(), es.eigenvalues().data() + n);
      expect_spectrum(d, expected, [](std::complex<double>) { return 1e-9; });
    }
    std::size_t largest = 0;
    for (const Block& b : d.blocks) largest = std::max(largest, static_cast<std::size_t>(b.size));
    EXPECT_LE(largest, 8u) << "n = " << n;  // random plants are nearly normal: small blocks
  }
}

// A = 0: diagonal already, every state its own (zero) block, X = I.
TEST(Blocks, ZeroMatrix) {
  const MatrixXd A = MatrixXd::Zero(5, 5);
  const BlockDecomposition d = block_decomposition(A);
  check_reconstruction(A, d);
  EXPECT_EQ(count(d, BlockKind::Real), 5);
  for (const Block& b : d.blocks) EXPECT_EQ(b.matrix(0, 0), 0.0);
  EXPECT_EQ(d.condition, 1.0);
}

// A nilpotent 4x4 Jordan block is one cluster, also in coordinates where rounding splits its
// eigenvalue into four at distance ~eps^(1/4).
TEST(Blocks, NilpotentJordanBlock) {
  MatrixXd J = MatrixXd::Zero(4, 4);
  for (int i = 0; i < 3; ++i) J(i, i + 1) = 1.0;
  for (unsigned seed : {0u, 21u, 22u}) {
    const MatrixXd A = seed == 0 ? J : similar(J, seed);
    const BlockDecomposition d = block_decomposition(A);
    check_reconstruction(A, d);
    ASSERT_EQ(d.blocks.size(), 1u);
    EXPECT_EQ(d.blocks[0].kind, BlockKind::Cluster);
    const MatrixXd& M = d.blocks[0].matrix;
    const MatrixXd M4 = M * M * M * M;
    EXPECT_LE(M4.cwiseAbs().maxCoeff(), 64 * kEps * std::pow(M.cwiseAbs().maxCoeff(), 4));
  }
}

// Repeated complex pairs: two copies of one oscillator (semisimple) and a defective pair
// [[R, I], [0, R]]. The defective one must be one cluster of four; both reproduce A and
// their eigenvalues.
TEST(Blocks, RepeatedComplexPairs) {
  MatrixXd R(2, 2);
  R << -0.125, 2.0, -2.0, -0.125;
  MatrixXd T = MatrixXd::Zero(4, 4);
  T.topLeftCorner(2, 2) = R;
  T.bottomRightCorner(2, 2) = R;
  const std::vector<std::complex<double>> expected = {{-0.125, 2.0}, {-0.125, -2.0}, {-0.125, 2.0}, {-0.125, -2.0}};
  for (unsigned seed : {31u, 32u}) {
    const MatrixXd A = similar(T, seed, 3);
    const BlockDecomposition d = block_decomposition(A);
    check_reconstruction(A, d);
    expect_spectrum(d, expected, [](std::complex<double>) { return 1e-9; });
  }
  T.topRightCorner(2, 2).setIdentity();
  for (unsigned seed : {0u, 33u, 34u}) {
    const MatrixXd A = seed == 0 ? T : similar(T, seed, 3);
    const BlockDecomposition d = block_decomposition(A);
    check_reconstruction(A, d);
    ASSERT_EQ(d.blocks.size(), 1u);
    EXPECT_EQ(d.blocks[0].kind, BlockKind::Cluster);
    EXPECT_NEAR(d.blocks[0].matrix.trace(), -0.5, 64 * kEps);
    expect_spectrum(d, expected, [](std::complex<double>) { return 1e-6; });  // defective: ~sqrt(eps)
  }
}

// The bound on each split is what clusters: with a looser one two moderately coupled
// eigenvalues are split, with a tighter one kept together.
TEST(Blocks, CouplingBoundDecidesTheSplit) {
  MatrixXd A(2, 2);
  A << -1.0, 50.0, 0.0, -2.0;  // splitting needs ||Z|| = 50
  BlockOptions loose, tight;
  loose.max_coupling = 100.0;
  loose.max_condition = 1e5;
  tight.max_coupling = 10.0;
  const BlockDecomposition a = block_decomposition(A, loose), b = block_decomposition(A, tight);
  ASSERT_EQ(a.info, BlockInfo::Success) << a.message;
  EXPECT_EQ(a.blocks.size(), 2u);
  EXPECT_NEAR(std::max(a.blocks[0].coupling, a.blocks[1].coupling), 50.0, 1e-12);
  ASSERT_EQ(b.info, BlockInfo::Success) << b.message;
  ASSERT_EQ(b.blocks.size(), 1u);
  EXPECT_EQ(b.blocks[0].kind, BlockKind::Cluster);
}

// Refusals say which and why.
TEST(Blocks, Refusals) {
  MatrixXd A = MatrixXd::Identity(3, 3);
  A(1, 2) = std::nan("");
  BlockDecomposition d = block_decomposition(A);
  EXPECT_EQ(d.info, BlockInfo::InvalidInput);
  EXPECT_NE(d.message.find("non-finite"), std::string::npos);
  d = block_decomposition(MatrixXd::Zero(2, 3));
  EXPECT_EQ(d.info, BlockInfo::InvalidInput);
  EXPECT_NE(d.message.find("2 x 3"), std::string::npos);

  A.resize(2, 2);
  A << -1.0, 8.0, 0.0, -2.0;  // split with ||Z|| = 8: condition ~ 66
  BlockOptions strict;
  strict.max_condition = 2.0;
  d = block_decomposition(A, strict);
  EXPECT_EQ(d.info, BlockInfo::IllConditioned);
  EXPECT_NE(d.message.find("exceeds 2"), std::string::npos) << d.message;
  EXPECT_STREQ(to_string(d.info), "ill-conditioned");
}
