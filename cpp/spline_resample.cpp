#include "spline_resample.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace thinkhead {

namespace {

void check_input(const float* y, std::size_t n, std::size_t ch) {
  if (n < 3) {
    throw std::invalid_argument("spline resampling needs at least 3 samples, got " + std::to_string(n));
  }
  if (ch == 0) throw std::invalid_argument("spline resampling needs at least one channel");
  for (std::size_t k = 0; k < n * ch; ++k) {
    if (!std::isfinite(y[k])) {
      throw std::invalid_argument("trajectory holds a non-finite value (NaN or inf) at frame " +
                                  std::to_string(k / ch) + ", channel " + std::to_string(k % ch));
    }
  }
}

void check_rate(double rate, const char* name) {
  if (!(rate > 0.0) || !std::isfinite(rate)) {
    throw std::invalid_argument(std::string(name) + " must be a positive finite rate");
  }
}

}  // namespace

std::size_t resampled_length(std::size_t n, double rate_in, double rate_out) {
  check_rate(rate_in, "rate_in");
  check_rate(rate_out, "rate_out");
  if (n == 0) return 0;
  const double last = static_cast<double>(n - 1) * rate_out / rate_in;
  // A limit against absurd rates or sizes (the result would not fit in memory, or in size_t).
  if (!(last < kMaxResampledFrames)) {
    throw std::invalid_argument("resampling " + std::to_string(n) + " frames from " + std::to_string(rate_in) +
                                " Hz to " + std::to_string(rate_out) + " Hz gives too many frames (limit 1e8)");
  }
  // The small tolerance keeps an exact multiple (e.g. 74 * 12) from losing its last frame.
  return static_cast<std::size_t>(std::floor(last + 1e-9)) + 1;
}

void quadratic_spline_coefficients(const float* y, std::size_t n, std::size_t ch, double* coef) {
  check_input(y, n, ch);
  // Thomas algorithm, all channels at once. Rows scaled by 8:
  //   row 0:   6 c0 + 2 c1          = 8 y0
  //   row i:   c(i-1) + 6 ci + c(i+1) = 8 yi
  //   row n-1: 2 c(n-2) + 6 c(n-1)  = 8 y(n-1)
  std::vector<double> cprime(n);
  cprime[0] = 2.0 / 6.0;
  for (std::size_t c = 0; c < ch; ++c) coef[c] = 8.0 * y[c] / 6.0;
  for (std::size_t i = 1; i < n; ++i) {
    const double lower = (i == n - 1) ? 2.0 : 1.0;
    const double upper = 1.0;
    const double denom = 6.0 - lower * cprime[i - 1];
    cprime[i] = (i == n - 1) ? 0.0 : upper / denom;
    const double inv = 1.0 / denom;
    double* row = coef + i * ch;
    const double* prev = coef + (i - 1) * ch;
    const float* yi = y + i * ch;
    for (std::size_t c = 0; c < ch; ++c) row[c] = (8.0 * yi[c] - lower * prev[c]) * inv;
  }
  for (std::size_t i = n - 1; i-- > 0;) {
    double* row = coef + i * ch;
    const double* next = coef + (i + 1) * ch;
    for (std::size_t c = 0; c < ch; ++c) row[c] -= cprime[i] * next[c];
  }
}

void quadratic_spline_eval(const double* coef, std::size_t n, std::size_t ch, const double* x, std::size_t m,
                           float* out) {
  const double last = static_cast<double>(n - 1);
  auto mirror = [n](std::ptrdiff_t j) -> std::size_t {
    if (j < 0) return static_cast<std::size_t>(-j);
    if (j >= static_cast<std::ptrdiff_t>(n)) return static_cast<std::size_t>(2 * (n - 1) - j);
    return static_cast<std::size_t>(j);
  };
  for (std::size_t k = 0; k < m; ++k) {
    double xk = x[k];
    if (!(xk >= 0.0)) xk = 0.0;  // also catches NaN
    if (xk > last) xk = last;
    const double kc = std::floor(xk + 0.5);
    const double d = xk - kc;  // in [-1/2, 1/2]
    const double wl = 0.5 * (0.5 - d) * (0.5 - d);
    const double wc = 0.75 - d * d;
    const double wr = 0.5 * (0.5 + d) * (0.5 + d);
    const auto j = static_cast<std::ptrdiff_t>(kc);
    const double* cl = coef + mirror(j - 1) * ch;
    const double* cc = coef + mirror(j) * ch;
    const double* cr = coef + mirror(j + 1) * ch;
    float* o = out + k * ch;
    for (std::size_t c = 0; c < ch; ++c) {
      o[c] = static_cast<float>(wl * cl[c] + wc * cc[c] + wr * cr[c]);
    }
  }
}

void quadratic_spline_resample(const float* y, std::size_t n, std::size_t ch, double rate_in, double rate_out,
                               float* out) {
  const std::size_t m = resampled_length(n, rate_in, rate_out);
  std::vector<double> coef(n * ch);
  quadratic_spline_coefficients(y, n, ch, coef.data());
  std::vector<double> x(m);
  const double step = rate_in / rate_out;
  for (std::size_t k = 0; k < m; ++k) x[k] = static_cast<double>(k) * step;
  quadratic_spline_eval(coef.data(), n, ch, x.data(), m, out);
}

void quadratic_spline_resample_batch(const float* y, const std::int64_t* src_offsets, std::size_t S, std::size_t ch,
                                     double rate_in, double rate_out, float* out, const std::int64_t* out_offsets) {
  const double ratio = rate_out / rate_in;
  const long long r = static_cast<long long>(std::llround(ratio));
  const bool integer_ratio = r >= 1 && std::fabs(ratio - static_cast<double>(r)) < 1e-9;
  // Validate every trajectory before writing anything.
  for (std::size_t s = 0; s < S; ++s) {
    const long long n = src_offsets[s + 1] - src_offsets[s];
    if (n < 3) {
      throw std::invalid_argument("trajectory " + std::to_string(s) + " has " + std::to_string(n) +
                                  " samples; spline resampling needs at least 3");
    }
    const auto m = static_cast<long long>(resampled_length(static_cast<std::size_t>(n), rate_in, rate_out));
    if (out_offsets[s + 1] - out_offsets[s] != m) {
      throw std::invalid_argument("output rows of trajectory " + std::to_string(s) +
                                  " do not match its resampled length");
    }
  }
  if (!integer_ratio) {
    for (std::size_t s = 0; s < S; ++s) {
      quadratic_spline_resample(y + src_offsets[s] * ch, static_cast<std::size_t>(src_offsets[s + 1] - src_offsets[s]),
                                ch, rate_in, rate_out, out + out_offsets[s] * ch);
    }
    return;
  }
  // Phase p of an input interval sits at x = j + p / r: its centre tap and three weights.
  std::vector<float> wl(r), wc(r), wr(r);
  std::vector<int> centre(r);
  for (long long p = 0; p < r; ++p) {
    const double f = static_cast<double>(p) / static_cast<double>(r);
    const int c = f < 0.5 ? 0 : 1;
    const double d = f - c;
    centre[p] = c;
    wl[p] = static_cast<float>(0.5 * (0.5 - d) * (0.5 - d));
    wc[p] = static_cast<float>(0.75 - d * d);
    wr[p] = static_cast<float>(0.5 * (0.5 + d) * (0.5 + d));
  }
  std::vector<double> coef;
  std::vector<float> cf;
  for (std::size_t s = 0; s < S; ++s) {
    const auto n = static_cast<std::size_t>(src_offsets[s + 1] - src_offsets[s]);
    coef.resize(n * ch);
    quadratic_spline_coefficients(y + src_offsets[s] * ch, n, ch, coef.data());
    // Mirrored padding of one coefficient row each side, so the taps need no index checks.
    cf.resize((n + 2) * ch);
    for (std::size_t c = 0; c < ch; ++c) {
      cf[c] = static_cast<float>(coef[1 * ch + c]);
      cf[(n + 1) * ch + c] = static_cast<float>(coef[(n - 2) * ch + c]);
    }
    for (std::size_t k = 0; k < n * ch; ++k) cf[ch + k] = static_cast<float>(coef[k]);
    float* o = out + out_offsets[s] * ch;
    const std::size_t m = static_cast<std::size_t>(out_offsets[s + 1] - out_offsets[s]);
    std::size_t k = 0;
    for (std::size_t j = 0; k < m; ++j) {
      for (long long p = 0; p < r && k < m; ++p, ++k) {
        const std::size_t kc = j + static_cast<std::size_t>(centre[p]);  // centre tap (unpadded)
        const float* cl = cf.data() + kc * ch;                           // padded row kc-1
        const float* cc = cl + ch;
        const float* cr = cc + ch;
        const float a = wl[p], b = wc[p], c2 = wr[p];
        float* row = o + k * ch;
        for (std::size_t c = 0; c < ch; ++c) row[c] = a * cl[c] + b * cc[c] + c2 * cr[c];
      }
    }
  }
}

void quadratic_spline_at_times(const float* y, std::size_t n, std::size_t ch, double rate_in, const double* times,
                               std::size_t m, float* out) {
  check_rate(rate_in, "rate_in");
  std::vector<double> coef(n * ch);
  quadratic_spline_coefficients(y, n, ch, coef.data());
  std::vector<double> x(m);
  for (std::size_t k = 0; k < m; ++k) {
    if (!std::isfinite(times[k])) throw std::invalid_argument("times hold a non-finite value");
    x[k] = times[k] * rate_in;
  }
  quadratic_spline_eval(coef.data(), n, ch, x.data(), m, out);
}

}  // namespace thinkhead
