#include "neurospike/decompositions.hpp"

namespace neurospike {

void DecompositionCache::check_matrix(const Eigen::MatrixXd& A) {
  if (A.rows() == A_.rows() && A.cols() == A_.cols() && A == A_) return;
  A_ = A;
  modal_done_ = false;
  basis_.reset();
  refusal_ = Refusal{};
  blocks_.reset();
}

std::shared_ptr<const ModalBasis> DecompositionCache::modal(const Eigen::MatrixXd& A, Refusal* why) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    check_matrix(A);
    if (modal_done_) {
      if (why && !basis_) *why = refusal_;
      return basis_;
    }
  }
  auto basis = std::make_shared<ModalBasis>();
  std::shared_ptr<const ModalBasis> result;
  Refusal refusal;
  if (modal_decomposition(A, *basis, &refusal)) result = std::move(basis);
  if (why && !result) *why = refusal;
  const std::lock_guard<std::mutex> lock(mutex_);
  check_matrix(A);
  basis_ = result;
  refusal_ = std::move(refusal);
  modal_done_ = true;
  return result;
}

std::shared_ptr<const BlockDecomposition> DecompositionCache::blocks(const Eigen::MatrixXd& A) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    check_matrix(A);
    if (blocks_) return blocks_;
  }
  auto d = std::make_shared<const BlockDecomposition>(block_decomposition(A));
  const std::lock_guard<std::mutex> lock(mutex_);
  check_matrix(A);
  blocks_ = d;
  return d;
}

std::shared_ptr<DecompositionCache> make_decomposition_cache() { return std::make_shared<DecompositionCache>(); }

}  // namespace neurospike
