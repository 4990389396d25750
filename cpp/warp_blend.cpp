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
  if (code == kFlat) return 1.0;
  if (u < 0.0) u = 0.0;
  if (u > 1.0) u = 1.0;
  const double c = std::cos(kPi * u);
  return code == kRise ? 0.5 - 0.5 * c : 0.5 + 0.5 * c;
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

void min_jerk_smooth(const double* x, std::size_t F, std::size_t ch, double lam, double* y) {
  if (!(lam >= 0.0) || !std::isfinite(lam)) throw std::invalid_argument("lam must be finite and >= 0");
  if (F < 4 || lam == 0.0) {
    if (y != x) std::copy(x, x + F * ch, y);
    return;
  }
  // Upper bands of A = I + lam D3^T D3: band[i * 4 + d] = A(i, i + d).
  static const double c[4] = {-1.0, 3.0, -3.0, 1.0};
  std::vector<double> band(F * 4, 0.0);
  for (std::size_t r = 0; r + 3 < F; ++r) {
    for (int a = 0; a < 4; ++a) {
      for (int b = a; b < 4; ++b) band[(r + a) * 4 + (b - a)] += lam * c[a] * c[b];
    }
  }
  for (std::size_t i = 0; i < F; ++i) band[i * 4] += 1.0;
  // Cholesky A = L L^T, l[i * 4 + d] = L(i, i - d).
  std::vector<double> l(F * 4, 0.0);
  for (std::size_t i = 0; i < F; ++i) {
    const std::size_t dmax = std::min<std::size_t>(3, i);
    for (std::size_t d = dmax + 1; d-- > 0;) {
      const std::size_t j = i - d;
      double s = band[j * 4 + d];
      for (std::size_t k = i - dmax; k < j; ++k) s -= l[i * 4 + (i - k)] * l[j * 4 + (j - k)];
      if (d == 0) {
        if (!(s > 0.0)) throw std::invalid_argument("smoothing matrix is not positive definite");
        l[i * 4] = std::sqrt(s);
      } else {
        l[i * 4 + d] = s / l[j * 4];
      }
    }
  }
  // L z = x, then L^T y = z (z kept in y).
  for (std::size_t i = 0; i < F; ++i) {
    double* yi = y + i * ch;
    const double* xi = x + i * ch;
    const std::size_t dmax = std::min<std::size_t>(3, i);
    for (std::size_t c2 = 0; c2 < ch; ++c2) {
      double s = xi[c2];
      for (std::size_t d = 1; d <= dmax; ++d) s -= l[i * 4 + d] * y[(i - d) * ch + c2];
      yi[c2] = s / l[i * 4];
    }
  }
  for (std::size_t i = F; i-- > 0;) {
    double* yi = y + i * ch;
    for (std::size_t c2 = 0; c2 < ch; ++c2) {
      double s = yi[c2];
      for (std::size_t d = 1; d <= 3 && i + d < F; ++d) s -= l[(i + d) * 4 + d] * y[(i + d) * ch + c2];
      yi[c2] = s / l[i * 4];
    }
  }
}

}  // namespace thinkhead
