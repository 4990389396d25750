// Internal: warp_at (warp_blend.h) split in two. What depends only on the target knots x and
// the time t (the clamping, the knot interval, the Hermite basis) is computed once; eval()
// then applies it to one segment's source knots y and slopes m. The generator computes the
// basis once a frame and shares it by every candidate of a piece (they differ only in y and
// m); warp_at is the two halves in one call, so the values are the same either way.
#pragma once
#include "warp_blend.h"

namespace thinkhead::detail {

struct WarpBasis {
  int mode = 0;  // 0: before the first knot (y[0]); 1: after the last (y[n-1]); 2: inside interval k
  int k = 0;
  double u = 0, h10h = 0, h11h = 0, h00 = 0, h01 = 0;

  WarpBasis() = default;
  // `k_hint`: the knot interval holding t when the caller knows it, else -1.
  WarpBasis(Warp kind, const double* x, int n, double t, int k_hint) {
    if (!(t > x[0])) {
      mode = 0;
      return;
    }
    if (!(t < x[n - 1])) {
      mode = 1;
      return;
    }
    mode = 2;
    k = k_hint;
    if (k < 0 || k > n - 2 || t < x[k] || t > x[k + 1]) {
      k = 0;
      while (k < n - 2 && t >= x[k + 1]) ++k;
    }
    const double h = x[k + 1] - x[k];
    u = (t - x[k]) / h;
    if (kind == Warp::kC0) return;
    const double u2 = u * u, u3 = u2 * u;
    h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
    h10h = (u3 - 2.0 * u2 + u) * h;
    h01 = -2.0 * u3 + 3.0 * u2;
    h11h = (u3 - u2) * h;
  }

  double eval(Warp kind, const double* y, const double* m, int n) const {
    if (mode == 0) return y[0];
    if (mode == 1) return y[n - 1];
    if (kind == Warp::kC0) return y[k] + u * (y[k + 1] - y[k]);
    return h00 * y[k] + h10h * m[k] + h01 * y[k + 1] + h11h * m[k + 1];
  }
};

}  // namespace thinkhead::detail
