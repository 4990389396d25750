// Time warping of database segments to target phone boundaries, the windowed blend of
// overlapping segments, and minimum-jerk smoothing.
//
// Warps map target time t (the new utterance) to source time s (the database sentence)
// through knots (x[i] = target phone boundaries, y[i] = source phone boundaries, both
// strictly increasing):
//   C0: piecewise linear between the knots (the original's warp; continuous).
//   C1: the monotone cubic Hermite spline of Fritsch & Carlson (1980) through the knots:
//       secants d_i, end slopes m_0 = d_0 and m_{n-1} = d_{n-2}, interior slopes
//       (d_{i-1} + d_i) / 2, then for i = 0..n-2 in order: with a = m_i / d_i,
//       b = m_{i+1} / d_i, if a^2 + b^2 > 9 both are scaled by 3 / sqrt(a^2 + b^2).
//       Monotone, C1 (velocity continuous at the boundaries), exact at the knots.
//   t outside [x_0, x_{n-1}] is clamped.
//
// Blend windows (one code per phone a segment covers), u in [0, 1] across the phone:
//   FLAT 1;  RISE 0.5 - 0.5 cos(pi u) (0 -> 1);  FALL 0.5 + 0.5 cos(pi u) (1 -> 0).
// A triphone gets RISE, FLAT, FALL; a RISE on the utterance's first phone and a FALL on its
// last become FLAT (nothing to blend with there, so the weight never vanishes at the ends).
// The output frame is the weight-normalised sum of the segments covering it.
//
// Output frames: F = floor((b_N - b_0) * rate + 1e-9) + 1 frames at t_f = b_0 + f / rate;
// phone i owns frames [lo_i, lo_{i+1}) with lo_i = clamp(ceil((b_i - b_0) * rate - 1e-9), 0, F),
// lo_0 = 0 and lo_N = F.
//
// Minimum-jerk smoothing solves (I + lam D3^T D3) y = x per channel, D3 the (F-3) x F third
// difference, by a banded Cholesky factorisation (bandwidth 3). Its gain on a long signal is
// 1 / (1 + lam (2 sin(pi f / rate))^6), one half at the cutoff f_c when
// lam = (2 sin(pi f_c / rate))^-6 (min_jerk_lambda).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace thinkhead {

enum class Warp : int { kC0 = 0, kC1 = 1 };
enum WindowCode : std::uint8_t { kFlat = 0, kRise = 1, kFall = 2 };

// Throws std::invalid_argument unless n >= 2 and x, y are finite and strictly increasing.
void check_knots(const double* x, const double* y, std::size_t n);

// Fritsch-Carlson slopes m (n) of the monotone cubic through n >= 2 knots.
void fc_slopes(const double* x, const double* y, int n, double* m);

// Evaluates the warp (kind C0 or C1; m is ignored by C0) at t, clamped into the knots.
// `k` is the knot interval holding t when the caller knows it, else -1.
double warp_at(Warp kind, const double* x, const double* y, const double* m, int n, double t, int k = -1);

// Where source time s (seconds) falls in a trajectory of `rows` rows sampled at `rate`:
// clamped into it, between rows i0 and i1 with weight frac (read by linear interpolation).
struct RowPos {
  std::int64_t i0, i1;
  double frac;
};
inline RowPos row_position(double s, double rate, std::int64_t rows) {
  double r = s * rate;
  const double last = static_cast<double>(rows - 1);
  if (!(r > 0.0)) r = 0.0;
  if (r > last) r = last;
  std::int64_t i0 = static_cast<std::int64_t>(r);  // == floor(r): r >= 0 here
  if (i0 > rows - 2) i0 = rows - 2 > 0 ? rows - 2 : 0;
  const std::int64_t i1 = i0 + 1 < rows - 1 ? i0 + 1 : rows - 1;
  return {i0, i1, r - static_cast<double>(i0)};
}

// Checked batch evaluation (bindings, tests); throws for a kind that is neither C0 nor C1.
void warp_many(Warp kind, const double* x, const double* y, std::size_t n, const double* t, std::size_t count,
               double* out);

double window_weight(int code, double u);

// Throws unless bounds (n_phones + 1) are finite and strictly increasing, n_phones >= 1.
void check_bounds(const double* bounds, std::size_t n_phones);
std::size_t output_frames(const double* bounds, std::size_t n_phones, double rate);

class Blender {
 public:
  Blender(const double* bounds, std::size_t n_phones, double rate, std::size_t channels);

  std::size_t frames() const { return frames_; }
  std::size_t channels() const { return ch_; }
  std::size_t lo(std::size_t phone) const { return lo_[phone]; }  // phone in 0..n_phones
  double frame_time(std::size_t f) const { return bounds_[0] + static_cast<double>(f) / rate_; }
  const double* bounds() const { return bounds_; }

  // Adds a segment covering phones first..first+len-1 with one window code per phone;
  // traj holds the segment at the frames lo(first)..lo(first+len)-1 (frames x channels).
  void add(std::size_t first, std::size_t len, const std::uint8_t* codes, const double* traj);
  // The normalised blend (frames x channels). A frame no segment covers (impossible when
  // the segments cover every phone) repeats the previous frame (zeros at frame 0).
  void finish(double* out) const;

 private:
  const double* bounds_;
  std::size_t n_, ch_, frames_;
  double rate_;
  std::vector<std::size_t> lo_;
  std::vector<double> acc_, wsum_;
};

double min_jerk_lambda(double cutoff_hz, double rate);
// y = (I + lam D3^T D3)^-1 x for each channel of x (frames x channels); y may alias x.
// Frames < 4 (no third difference) and lam == 0 copy x.
void min_jerk_smooth(const double* x, std::size_t frames, std::size_t channels, double lam, double* y);

}  // namespace thinkhead
