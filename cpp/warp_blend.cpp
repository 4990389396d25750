#include "warp_blend.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "detail/frames.h"
#include "detail/warp_basis.h"

namespace thinkhead {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

void check_knots(const double* x, const double* y, std::size_t n) {
  if (n < 2 || n > 64) throw std::invalid_argument("a warp needs 2..64 knots, got " + std::to_string(n));
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) throw std::invalid_argument("warp knots must be finite");
    if (i > 0 && !(x[i] > x[i - 1] && y[i] > y[i - 1])) {
      throw std::invalid_argument("warp knots must be strictly increasing (knot " + std::to_string(i) + ")");
    }
  }
}

void fc_slopes(const double* x, const double* y, int n, double* m) {
  double d[64];
  for (int i = 0; i + 1 < n; ++i) d[i] = (y[i + 1] - y[i]) / (x[i + 1] - x[i]);
  m[0] = d[0];
  m[n - 1] = d[n - 2];
  for (int i = 1; i + 1 < n; ++i) m[i] = 0.5 * (d[i - 1] + d[i]);
  for (int i = 0; i + 1 < n; ++i) {
    const double a = m[i] / d[i], b = m[i + 1] / d[i];
    const double r = a * a + b * b;
    if (r > 9.0) {
      const double tau = 3.0 / std::sqrt(r);
      m[i] = tau * a * d[i];
      m[i + 1] = tau * b * d[i];
    }
  }
}

double warp_at(Warp kind, const double* x, const double* y, const double* m, int n, double t, int k) {
  return detail::WarpBasis(kind, x, n, t, k).eval(kind, y, m, n);
}

void warp_many(Warp kind, const double* x, const double* y, std::size_t n, const double* t, std::size_t count,
               double* out) {
  if (kind != Warp::kC0 && kind != Warp::kC1) throw std::invalid_argument("warp kind must be 0 (C0) or 1 (C1)");
  check_knots(x, y, n);
  double m[64];
  const int ni = static_cast<int>(n);
  if (kind == Warp::kC1) fc_slopes(x, y, ni, m);
  for (std::size_t i = 0; i < count; ++i) {
    if (std::isnan(t[i])) throw std::invalid_argument("warp times must not be NaN");
    out[i] = warp_at(kind, x, y, m, ni, t[i]);
  }
}

double window_weight(int code, double u) {
  return code == kFlat ? 1.0 : detail::window_of_cos(code, detail::window_cos(u));
}

void check_bounds(const double* bounds, std::size_t n_phones) {
  if (n_phones == 0) throw std::invalid_argument("the phone sequence is empty");
  for (std::size_t i = 0; i <= n_phones; ++i) {
    if (!std::isfinite(bounds[i])) {
      throw std::invalid_argument("phone boundary " + std::to_string(i) + " is not finite");
    }
    if (i > 0 && !(bounds[i] > bounds[i - 1])) {
      throw std::invalid_argument("phone " + std::to_string(i - 1) +
                                  " does not end after it starts (times must increase)");
    }
  }
}

std::size_t output_frames(const double* bounds, std::size_t n_phones, double rate) {
  check_bounds(bounds, n_phones);
  if (!(rate > 0.0) || !std::isfinite(rate)) throw std::invalid_argument("rate must be positive");
  const double span = (bounds[n_phones] - bounds[0]) * rate;
  if (span > 1e8) throw std::invalid_argument("the utterance is too long");
  return static_cast<std::size_t>(std::floor(span + 1e-9)) + 1;
}

Blender::Blender(const double* bounds, std::size_t n_phones, double rate, std::size_t channels)
    : bounds_(bounds), n_(n_phones), ch_(channels), frames_(output_frames(bounds, n_phones, rate)), rate_(rate) {
  if (ch_ == 0) throw std::invalid_argument("blend needs at least one channel");
  lo_.resize(n_ + 1);
  lo_[0] = 0;
  lo_[n_] = frames_;
  for (std::size_t i = 1; i < n_; ++i) lo_[i] = std::min(frames_, detail::first_frame(bounds[i], bounds[0], rate));
  acc_.assign(frames_ * ch_, 0.0);
  wsum_.assign(frames_, 0.0);
}

void Blender::add(std::size_t first, std::size_t len, const std::uint8_t* codes, const double* traj) {
  if (len == 0 || first + len > n_) throw std::invalid_argument("segment phones out of range");
  const std::size_t f0 = lo_[first];
  for (std::size_t j = 0; j < len; ++j) {
    const std::size_t i = first + j;
    if (codes[j] > kFall) throw std::invalid_argument("window code must be 0, 1 or 2");
    const int code = detail::edge_code(codes[j], i == 0, i + 1 == n_);
    const double b0 = bounds_[i], inv = 1.0 / (bounds_[i + 1] - bounds_[i]);
    for (std::size_t f = lo_[i]; f < lo_[i + 1]; ++f) {
      const double w = window_weight(code, (frame_time(f) - b0) * inv);
      if (w == 0.0) continue;
      const double* x = traj + (f - f0) * ch_;
      double* a = acc_.data() + f * ch_;
      for (std::size_t c = 0; c < ch_; ++c) a[c] += w * x[c];
      wsum_[f] += w;
    }
  }
}

void Blender::finish(double* out) const {
  for (std::size_t f = 0; f < frames_; ++f) {
    detail::normalise_frame(acc_.data() + f * ch_, wsum_[f], ch_, f ? out + (f - 1) * ch_ : nullptr, out + f * ch_);
  }
}

double min_jerk_lambda(double cutoff_hz, double rate) {
  if (!(cutoff_hz > 0.0) || !(cutoff_hz < rate / 2.0) || !std::isfinite(cutoff_hz)) {
    throw std::invalid_argument("the smoothing cutoff must lie between 0 and half the rate (Hz)");
  }
  return std::pow(2.0 * std::sin(kPi * cutoff_hz / rate), -6.0);
}

namespace {

// Row i of the upper bands of A = I + lam D3^T D3 (a[d] = A(i, i + d), 0 beyond the matrix):
// the stencil's products summed over the rows r of D3 that cover (i, i + d), in increasing r,
// then the identity: the values the whole band built row of D3 by row of D3 would hold.
void band_row(std::size_t i, std::size_t F, double lam, double* a) {
  static const double c[4] = {-1.0, 3.0, -3.0, 1.0};
  for (std::size_t d = 0; d < 4; ++d) {
    double v = 0.0;
    for (std::size_t k = 4 - d; k-- > 0;) {  // r = i - k increasing
      if (k > i || i - k + 3 >= F) continue;
      v += lam * c[k] * c[k + d];
    }
    a[d] = d == 0 ? v + 1.0 : v;
  }
}

// L z = x, then L^T y = z (z kept in y), every channel of a row at once (rows: `row(i)` the
// factor's row i, l[d] = L(i, i - d), with inv[i] = 1 / L(i, i)); the nearest row's term
// subtracted last (the shortest chain from one row to the next).
template <class Row>
__attribute__((always_inline)) inline void banded_solves(const double* x, std::size_t F, std::size_t ch, Row&& row,
                                                         double* y) {
  for (std::size_t i = 0; i < F; ++i) {
    const double* l = row(i);
    const double inv = l[4];
    double* yi = y + i * ch;
    const double* xi = x + i * ch;
    if (i >= 3) {
      const double *y1 = yi - ch, *y2 = y1 - ch, *y3 = y2 - ch;
      const double l1 = l[1], l2 = l[2], l3 = l[3];
      for (std::size_t c = 0; c < ch; ++c) yi[c] = (xi[c] - l3 * y3[c] - l2 * y2[c] - l1 * y1[c]) * inv;
    } else {
      for (std::size_t c = 0; c < ch; ++c) {
        double s = xi[c];
        for (std::size_t d = i; d >= 1; --d) s -= l[d] * y[(i - d) * ch + c];
        yi[c] = s * inv;
      }
    }
  }
  for (std::size_t i = F; i-- > 0;) {
    double* yi = y + i * ch;
    const double inv = row(i)[4];
    if (i + 3 < F) {
      const double *y1 = yi + ch, *y2 = y1 + ch, *y3 = y2 + ch;
      const double l1 = row(i + 1)[1], l2 = row(i + 2)[2], l3 = row(i + 3)[3];
      for (std::size_t c = 0; c < ch; ++c) yi[c] = (yi[c] - l3 * y3[c] - l2 * y2[c] - l1 * y1[c]) * inv;
    } else {
      for (std::size_t c = 0; c < ch; ++c) {
        double s = yi[c];
        for (std::size_t d = F - 1 - i; d >= 1; --d) s -= row(i + d)[d] * y[(i + d) * ch + c];
        yi[c] = s * inv;
      }
    }
  }
}

// The factor's rows: the computed rows 0..n_head - 1, then (once converged) the last of them
// for every row up to F - 4, then the last three rows.
struct BandFactor {
  std::vector<double> head;  // 5 doubles a row: L(i, i - d) for d = 0..3, then 1 / L(i, i)
  double tail[3 * 5];
  std::size_t n_head = 0, tail_from = 0;
  bool converged = false;
  const double* row(std::size_t i) const {
    if (i < n_head) return head.data() + i * 5;
    if (i >= tail_from) return tail + (i - tail_from) * 5;
    return head.data() + (n_head - 1) * 5;
  }
};

template <class Row>
void solves_baseline(const double* x, std::size_t F, std::size_t ch, const Row& row, double* y) {
  banded_solves(x, F, ch, row, y);
}
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
template <class Row>
__attribute__((target("avx2"))) void solves_avx2(const double* x, std::size_t F, std::size_t ch, const Row& row,
                                                 double* y) {
  banded_solves(x, F, ch, row, y);
}
#endif

}  // namespace

void min_jerk_smooth(const double* x, std::size_t F, std::size_t ch, double lam, double* y) {
  if (!(lam >= 0.0) || !std::isfinite(lam)) throw std::invalid_argument("lam must be finite and >= 0");
  if (F < 4 || lam == 0.0) {
    if (y != x) std::copy(x, x + F * ch, y);
    return;
  }
  // Cholesky A = L L^T, row by row. Row i depends only on the band rows i - 3..i and the
  // factor rows i - 3..i - 1. Inside the matrix (band rows 3..F - 4 are all the same) the rows
  // converge geometrically to the spectral factor of the stencil, then wander in the last bits
  // (the subtraction s = A - sum cancels: A is ill-conditioned); once kSettle consecutive rows
  // agree to kSettleTol of their largest entry, that row is kept for every later interior row
  // and only the last three rows (the matrix's lower edge) are computed after it. The factor
  // then differs from the row-by-row one by about its own rounding noise (1e-14 relative).
  constexpr std::size_t kSettle = 8;
  constexpr double kSettleTol = 1e-13;
  BandFactor L;
  L.tail_from = F;
  L.head.reserve(5 * std::min<std::size_t>(F, 1024));
  double band[4][4];  // band rows i - 3..i, row j at band[j % 4]
  std::size_t settled = 0;
  for (std::size_t i = 0; i < F; ++i) {
    band_row(i, F, lam, band[i % 4]);
    if (L.converged && i + 3 < F) continue;
    double r[5];
    const std::size_t dmax = std::min<std::size_t>(3, i);
    for (std::size_t d = dmax + 1; d-- > 0;) {
      const std::size_t j = i - d;
      double s = band[j % 4][d];
      const double* lj = d == 0 ? r : L.row(j);  // row i itself for the diagonal
      for (std::size_t k = i - dmax; k < j; ++k) s -= r[i - k] * lj[j - k];
      if (d == 0) {
        if (!(s > 0.0)) throw std::invalid_argument("smoothing matrix is not positive definite");
        r[0] = std::sqrt(s);
      } else {
        r[d] = s / lj[0];
      }
    }
    for (std::size_t d = dmax + 1; d < 4; ++d) r[d] = 0.0;
    r[4] = 1.0 / r[0];
    if (L.converged) {
      std::copy(r, r + 5, L.tail + (i - L.tail_from) * 5);
      continue;
    }
    // Settled: this row and the kSettle - 1 before it within the tolerance of the one before
    // each, every band row they read interior, and interior rows left to skip.
    if (i >= 3 + 3 && L.n_head > 0) {
      const double* p = L.row(i - 1);
      double big = 0.0, diff = 0.0;
      for (int q = 0; q < 4; ++q) {
        big = std::max(big, std::fabs(r[q]));
        diff = std::max(diff, std::fabs(r[q] - p[q]));
      }
      settled = diff <= kSettleTol * big ? settled + 1 : 0;
    }
    L.head.insert(L.head.end(), r, r + 5);
    ++L.n_head;
    if (settled >= kSettle && i + 4 < F) {
      L.converged = true;
      L.tail_from = F - 3;
    }
  }
  auto row = [&L](std::size_t i) { return L.row(i); };
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2) return solves_avx2(x, F, ch, row, y);
#endif
  solves_baseline(x, F, ch, row, y);
}

}  // namespace thinkhead
