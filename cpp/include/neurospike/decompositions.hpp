// The decompositions of one plant matrix A, computed once and shared: the modal basis and the
// block decomposition each cost O(n^3), and every flow of a System (the runs of a batch, the
// sampling of a result, Auto's trial of both methods) would otherwise compute them again.
#pragma once

#include "neurospike/blocks.hpp"
#include "neurospike/modal.hpp"
#include "neurospike/refusal.hpp"

#include <Eigen/Dense>

#include <memory>
#include <mutex>

namespace neurospike {

// Each decomposition is computed by the first caller that needs it, outside the lock (threads of
// a batch wait for nobody's O(n^3)); an A changed since the last call gives new ones. Fast modes
// are not marked (they depend on the leaks: each flow marks them).
class DecompositionCache {
 public:
  // The modal basis of A, or null with the reason in `why` (if given) when it has none.
  std::shared_ptr<const ModalBasis> modal(const Eigen::MatrixXd& A, Refusal* why = nullptr);
  // The block decomposition of A with the default BlockOptions; never null (its `info` says
  // whether it succeeded).
  std::shared_ptr<const BlockDecomposition> blocks(const Eigen::MatrixXd& A);

 private:
  // Forgets both decompositions when A is not the matrix they were computed for.
  void check_matrix(const Eigen::MatrixXd& A);

  std::mutex mutex_;
  Eigen::MatrixXd A_;
  bool modal_done_ = false;
  std::shared_ptr<const ModalBasis> basis_;
  Refusal refusal_;
  std::shared_ptr<const BlockDecomposition> blocks_;
};

}  // namespace neurospike
