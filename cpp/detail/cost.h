// Internal: the one quantisation of costs (segment_index.h, "Costs are compared as integers"),
// inline so that the join-cost loop (selection.cpp) and the target costs (segment_index.cpp)
// share it without a call per cost.
#pragma once
#include <cmath>
#include <cstdint>

#include "segment_index.h"

namespace thinkhead::detail {

inline std::int64_t quantise(double c) {
  if (!(c >= 0.0)) c = (c < 0.0) ? 0.0 : kCostClamp;  // NaN counts as the worst cost
  if (c > kCostClamp) c = kCostClamp;
  // c / kCostQuantum + 0.5 is >= 0.5 here, so truncation is std::floor (and no libm call).
  return static_cast<std::int64_t>(c / kCostQuantum + 0.5);
}

}  // namespace thinkhead::detail
