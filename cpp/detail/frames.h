// Internal: the output frame grid and the blend's edge rule (warp_blend.h, "Output frames"
// and "Blend windows"), shared by the Blender, the one-call generator and the stream.
#pragma once
#include <cmath>
#include <cstddef>

#include "warp_blend.h"

namespace thinkhead::detail {

// Frame f of an utterance whose first phone starts at b0.
inline double frame_time(double b0, std::size_t f, double rate) { return b0 + static_cast<double>(f) / rate; }

// The first frame of the phone starting at boundary bi: ceil((bi - b0) rate - 1e-9), at least 0.
// Not clamped to the utterance's frames (the stream does not know their number yet).
inline std::size_t first_frame(double bi, double b0, double rate) {
  const double v = std::ceil((bi - b0) * rate - 1e-9);
  return v <= 0.0 ? 0 : static_cast<std::size_t>(v);
}

// The edge rule: a RISE on the utterance's first phone and a FALL on its last become FLAT
// (nothing to blend with there, so the weight never vanishes at the ends).
inline int edge_code(int code, bool first_phone, bool last_phone) {
  return (code == kRise && first_phone) || (code == kFall && last_phone) ? kFlat : code;
}

// The blend windows (warp_blend.h) in two halves, so that the cosine of a frame's place u in
// its phone is computed once for the pieces that share the frame: window_cos(u) = cos(pi u)
// of u clamped into 0..1, then window_of_cos(code, c) the window's weight; window_weight(code,
// u) is the two in one call.
inline double window_cos(double u) {
  if (u < 0.0) u = 0.0;
  if (u > 1.0) u = 1.0;
  return std::cos(3.14159265358979323846 * u);
}
inline double window_of_cos(int code, double c) {
  return code == kFlat ? 1.0 : code == kRise ? 0.5 - 0.5 * c : 0.5 + 0.5 * c;
}

// One output frame from its blend accumulators: acc / wsum; a frame no segment covered
// (impossible when the segments cover every phone) repeats `prev`, or is zero without one.
template <class T>
inline void normalise_frame(const double* acc, double wsum, std::size_t channels, const T* prev, T* out) {
  if (wsum > 0.0) {
    const double inv = 1.0 / wsum;
    for (std::size_t c = 0; c < channels; ++c) out[c] = static_cast<T>(acc[c] * inv);
  } else {
    for (std::size_t c = 0; c < channels; ++c) out[c] = prev ? prev[c] : T(0);
  }
}

}  // namespace thinkhead::detail
