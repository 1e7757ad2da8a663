// The thresholds of the flow's expansions, one definition for its Taylor path (flow.cpp) and
// its modal path (flow_modal.cpp). Private to those two files.
#pragma once

#include <limits>

namespace neurospike {
namespace flow_rules {

constexpr double kEps = std::numeric_limits<double>::epsilon();
// A Taylor coefficient below this fraction of the largest one no longer changes a sum in
// double precision; the expansion stops there and the rest goes into the tail bound.
constexpr double kNegligible = 0x1p-57;
// Coefficients of a watched output smaller than this many ulps of the magnitudes that were
// summed to form them are rounding noise: the output is treated as vanishing to that order.
constexpr double kSignificance = 64.0 * kEps;
// See Flow::refine.
constexpr double kAdequate = 0x1p-50;

}  // namespace flow_rules
}  // namespace neurospike
