// Second-order (quadratic) B-spline resampling of multichannel trajectories.
//
// Samples y[i] (i = 0..n-1, uniformly spaced at rate_in) are interpolated by a
// uniform quadratic B-spline s(x) = sum_j c[j] * B2(x - j), x in sample units,
// so that s(i) = y[i]. With B2(0) = 3/4 and B2(+-1) = 1/8 the coefficients solve
// the tridiagonal system (c[i-1] + 6 c[i] + c[i+1]) / 8 = y[i], with the signal
// mirrored about its end samples (c[-1] = c[1], c[n] = c[n-2]). The spline is C1
// everywhere and passes through every sample.
//
// Layout: row-major (frames x channels), float32 in and out, double inside.
#pragma once
#include <cstddef>
#include <cstdint>

namespace thinkhead {

// Number of output frames when resampling n frames from rate_in to rate_out,
// keeping frame 0 at time 0 and never extrapolating past the last input frame.
// Throws std::invalid_argument for rates that are not positive and finite, and when the
// result would exceed kMaxResampledFrames.
constexpr double kMaxResampledFrames = 1e8;
std::size_t resampled_length(std::size_t n, double rate_in, double rate_out);

// Interpolating coefficients of `y` (n x ch) into `coef` (n x ch, double).
// Requires n >= 3. Throws std::invalid_argument on bad sizes or non-finite input.
void quadratic_spline_coefficients(const float* y, std::size_t n, std::size_t ch, double* coef);

// Evaluates the spline of `coef` at positions `x` (m values, in input sample
// units, clamped to [0, n-1]) into `out` (m x ch).
void quadratic_spline_eval(const double* coef, std::size_t n, std::size_t ch, const double* x, std::size_t m,
                           float* out);

// Convenience: resample `y` (n x ch) at rate_in to rate_out into `out`
// (resampled_length(n, rate_in, rate_out) x ch).
void quadratic_spline_resample(const float* y, std::size_t n, std::size_t ch, double rate_in, double rate_out,
                               float* out);

// Evaluates the spline through `y` at arbitrary times (seconds) into `out` (m x ch).
void quadratic_spline_at_times(const float* y, std::size_t n, std::size_t ch, double rate_in, const double* times,
                               std::size_t m, float* out);

// Resamples S trajectories stored back to back: trajectory s is rows
// src_offsets[s]..src_offsets[s+1] of `y` (ch channels) and goes to rows
// out_offsets[s]..out_offsets[s+1] of `out`, where each output length must equal
// resampled_length(). One call for a whole database; an integer rate ratio (25 -> 300 Hz)
// takes a fast path with the tap weights of each phase computed once.
void quadratic_spline_resample_batch(const float* y, const std::int64_t* src_offsets, std::size_t S, std::size_t ch,
                                     double rate_in, double rate_out, float* out, const std::int64_t* out_offsets);

}  // namespace thinkhead
