// Why a flow method declines a plant: a reason to report, not a bool to guess from.
#pragma once

#include <string>

namespace neurospike {

enum class RefusalReason : int {
  None = 0,
  // The method cannot be exact on this plant (a forced method raises with the reason):
  Defective = 1,            // the eigenvectors of A do not span the state space (a Jordan block)
  IllConditioned = 2,       // a basis exists but is too ill-conditioned to be exact
  DecompositionFailed = 3,  // the decomposition did not converge or failed its residual check
  // The method would be exact but is not worth it (only Auto declines for these):
  NoFastModes = 4,  // no modes fast enough to lengthen the step
  TooSmall = 5,     // the plant is too small for the method's set-up to pay
  FastCluster = 6,  // a cluster of fast eigenvalues (a repeated pole far out) sets the step
};

// A method's refusal: the reason and the figures behind it (e.g. the condition number).
struct Refusal {
  RefusalReason reason = RefusalReason::None;
  std::string detail;
  explicit operator bool() const { return reason != RefusalReason::None; }
  // A refusal for exactness (a forced method must raise), not for cost.
  bool inexact() const {
    return reason == RefusalReason::Defective || reason == RefusalReason::IllConditioned ||
           reason == RefusalReason::DecompositionFailed;
  }
};

// "defective", "ill-conditioned", ... (the reason's short name).
const char* to_string(RefusalReason r);

}  // namespace neurospike
