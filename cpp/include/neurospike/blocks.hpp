// The plant split into decoupled blocks, for a block flow that moves every LTI plant in
// closed form: A = X diag(A_1 .. A_m) X^-1 with X real and well conditioned. Unlike the
// modal basis (modal.hpp) this needs no eigenvector basis: a Jordan block, or eigenvalues too
// close to separate without an ill-conditioned X, stay together in one block.
//
// Algorithm (Bavely and Stewart's block diagonalisation, as SLICOT's MB03RD does it):
//   1. A is balanced exactly in powers of two (osborne_exponents) and brought to real Schur
//      form T = U^T A U (LAPACK dgees: Hessenberg reduction and Francis QR, ~25 n^3 flops).
//   2. From the top left, the leading diagonal block T_11 is split from the rest by the
//      Sylvester equation T_11 Z - Z T_22 = -T_12 (LAPACK dtrsyl, Bartels-Stewart on the
//      quasi-triangular factors). The split is accepted when ||Z||_F <= max_coupling, which
//      bounds the condition of that step's similarity [I Z; 0 I] by (1 + max_coupling)^2 in
//      the 2-norm, and bounds sep(T_11, T_22) >= ||T_12||_F / max_coupling. Otherwise the
//      eigenvalue of T_22 closest to the block's is moved next to it (LAPACK dtrexc,
//      Bai-Demmel swaps) and joins the block, and the split is tried again. Repeated and
//      nearly repeated eigenvalues, Jordan blocks and strongly non-normal clusters therefore
//      end in one block; well separated fast and slow eigenvalues in different ones.
//   3. X = U (I - Zhat)^-1 and X^-1 = (I - Zhat) U^T, where Zhat holds every accepted Z
//      (the product of the unit block-triangular steps has this closed-form inverse).
//   4. Newton refinement of A X = X D against residuals formed with error-free products
//      (Ozaki's splitting of the matrix product into exactly computed parts): the blocks and
//      the couplings left between them become exact to the rounding of the blocks' own
//      entries rather than of ||A||, so the slow eigenvalues of a stiff plant are those of
//      the float A to ulps, as in the modal basis, and the slow blocks' flow is that of A.
// Cost: 1.3 - 1.5x numpy.linalg.eig (dgeev with eigenvectors) on random plants n = 32 .. 256,
// 1.5 - 3x on structured ones (a Jordan block of 240, repeated oscillators), measured by
// tools/bench_blocks.py: dgees ~ dgeev, splits O(n^2) per block, refinement 9 products of
// n^3. A random plant of n = 1000 has eigenvalue condition numbers ~30 > max_coupling, and
// comes out as one cluster of 992 (4.6x eig); max_coupling = 30 splits it into 512 blocks
// (2.3x) at ||X|| ||X^-1|| = 4.9e4, above max_condition.
#pragma once

#include <Eigen/Dense>

#include <complex>
#include <string>
#include <vector>

namespace neurospike {

// What a block is: one real eigenvalue, one complex pair in LAPACK's standard form
// [[a, b], [c, a]] (b c < 0, eigenvalues a +- i sqrt(-b c)), or a cluster of eigenvalues
// that could not be split with a well-conditioned similarity (a Jordan block, close or
// repeated eigenvalues, a strongly non-normal group), of any size.
enum class BlockKind { Real, ComplexPair, Cluster };

// Why a decomposition is not to be used (Eigen's ComputationInfo, with the reason named).
enum class BlockInfo {
  Success,
  InvalidInput,    // A not square, empty, or not finite
  NoConvergence,   // the Schur iteration (dgees) did not converge
  IllConditioned,  // ||X||_1 ||X^-1||_1 above max_condition despite the clustering
  NotAccurate,     // the refined decomposition does not reproduce A to rounding
};

struct Block {
  Eigen::Index offset = 0;  // first column of X (row of X^-1) belonging to the block
  Eigen::Index size = 0;
  BlockKind kind = BlockKind::Real;
  // A_i (size x size): A X_i = X_i A_i, where X_i = X.middleCols(offset, size). Refined
  // (step 4), so no longer quasi-triangular inside a cluster.
  Eigen::MatrixXd matrix;
  // A_i's eigenvalues (a pair's both halves), and their extremes.
  std::vector<std::complex<double>> eigenvalues;
  double min_real = 0.0, max_real = 0.0, max_imag = 0.0;
  double rate = 0.0;  // largest |lambda| of the block
  // ||Z||_F of the Sylvester solution that split this block from the blocks after it in the
  // Schur order (0 for the last one): how strongly it was coupled to them.
  double coupling = 0.0;
  // ||X_i||_F ||Y_i||_F (Y_i the block's rows of X^-1), a bound on the norm of the spectral
  // projector onto the block: how much larger its part of a state can be than the state.
  double projector_norm = 0.0;
};

struct BlockOptions {
  double max_coupling = 10.0;   // largest ||Z||_F of an accepted split (see step 2)
  double max_condition = 1e4;   // largest ||X||_1 ||X^-1||_1 (balanced) reported as Success
  int refinements = 2;          // steps of step 4 (the last corrects the blocks only, and measures)
};

struct BlockDecomposition {
  BlockInfo info = BlockInfo::InvalidInput;
  std::string message;  // why, with the numbers, when info != Success
  // x = X f, f = Xinv x, in the caller's coordinates (the balancing is folded in exactly).
  Eigen::MatrixXd X, Xinv;
  // Ordered from slow to fast (by rate), contiguous: blocks[k].offset = sum of earlier sizes.
  std::vector<Block> blocks;
  double condition = 0.0;  // ||X||_1 ||X^-1||_1 of the balanced problem
  // Relative size of the last refinement step of the blocks, max_i ||dA_i||_1 / ||A_i||_1
  // (the iterate before it was already this close), and the backward error left,
  // ||A X - X D||_1 / (||A||_1 ||X||_1) (balanced), both from exact residuals.
  double correction = 0.0;
  double residual = 0.0;
  // diag(A_1 .. A_m), n x n.
  Eigen::MatrixXd block_diagonal() const;
};

const char* to_string(BlockInfo info);
const char* to_string(BlockKind kind);

// The block-diagonal decomposition of A (see the top of this file). Never throws on
// numerical trouble: `info` and `message` say what went wrong.
BlockDecomposition block_decomposition(const Eigen::MatrixXd& A, const BlockOptions& options = {});

}  // namespace neurospike
