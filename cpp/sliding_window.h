// The sliding-window model's inference (after Taylor et al., SIGGRAPH 2017): a window of
// phone features around each model frame -> one hidden ReLU layer -> a window of PC values
// around the frame; a frame's output is the mean of the predictions the overlapping windows
// make for it; linear between model frames onto the generator's output grid. The numpy twin
// and the training: python/thinkhead_native/motion/sliding_window.py (MLPModel).
//
// The input layer is not computed as a dense product: a phone's features at an input offset
// are a fixed row of the phone table, so the standardised first layer's contribution of phone
// p at offset j is a fixed vector (precomputed at construction, n_offsets x 40 x hidden), and
// a frame's pre-activation is the sum of its bins' phone shares times those vectors, plus the
// three position inputs. The output layer (hidden x output window) is the remaining cost.
#pragma once
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "span.h"

namespace thinkhead {

struct SlidingWindowShape {
  int n_offsets = 21;         // input offsets (odd): (j - n_offsets / 2) * input_step, j = 0..n-1
  double input_step = 0.03;   // s; each offset's features are averaged over a bin this wide
  int output_half = 10;       // output offsets -output_half..+output_half model frames
  double frame_rate = 100.0;  // Hz, the model's frames t0 + k / frame_rate
  int per_phone = 52;         // features of one phone (a row of the phone table)
  int hidden = 256;
  int n_pcs = 12;

  int n_inputs() const { return n_offsets * per_phone + 3; }
  int n_outputs() const { return (2 * output_half + 1) * n_pcs; }
  // Throws std::invalid_argument naming the first field out of range: n_offsets odd >= 1,
  // input_step finite > 0, output_half >= 0, frame_rate finite > 0, per_phone, hidden, n_pcs >= 1.
  void Validate() const;
};

class SlidingWindowModel {
 public:
  static constexpr int kPhones = 40;  // rows of the phone table (the canonical phone set)
  static constexpr int kSil = 0;      // the phone read beyond the timing

  // Sizes (D = shape.n_inputs(), O = shape.n_outputs(), H = shape.hidden):
  //   phone_table 40 x per_phone; x_mean, x_scale D (x_scale > 0); w1 D x H; b1 H;
  //   w2 H x O; b2 O; y_mean O. The prediction is ((relu(((x - x_mean) / x_scale) w1 + b1)) w2
  //   + b2) y_scale + y_mean. Validates the shape and every size; copies what it keeps.
  SlidingWindowModel(const SlidingWindowShape& shape, Span<const float> phone_table, Span<const float> x_mean,
                     Span<const float> x_scale, Span<const float> w1, Span<const float> b1, Span<const float> w2,
                     Span<const float> b2, Span<const float> y_mean, float y_scale);

  const SlidingWindowShape& shape() const { return shape_; }

  // Model frames of a timing: floor((end - t0) frame_rate + 1e-9) + 2 (one past the end).
  std::int64_t ModelFrames(double t0, double end) const;

  // Averaged model frames k0..k1-1 (out (k1 - k0) x n_pcs) of the grid t0 + k / frame_rate,
  // k = 0..n_total-1, over the phones ids (N >= 1, each < 40) with boundaries bounds (N + 1,
  // increasing); times beyond them read SIL. `ids`/`bounds` may be a part of the utterance
  // (a stream) when they cover every time the frames read: k0 / rate - output_half / rate -
  // half the input window - half a bin to the same beyond k1 - 1.
  void PredictFrames(Span<const std::uint8_t> ids, Span<const double> bounds, double t0, std::int64_t n_total,
                     std::int64_t k0, std::int64_t k1, Span<float> out) const;

  // The whole utterance on the output grid t0 + f / out_rate, f = 0..F-1 (out F x n_pcs,
  // F = floor((end - t0) out_rate + 1e-9) + 1, t0 = bounds[0]): linear between model frames.
  // With weight w in [0, 1], out = (1 - w s(t)) out + w s(t) model instead (the blend with unit
  // selection). s(t) = 1 when silence_ramp <= 0; else SilenceWeight: 1 in speech, falling to 0
  // inside a silence over silence_ramp seconds from the speech's edge (the model holds the lips
  // too open in silence). Frames of weight 0 are left as they are and their model frames skipped.
  void Predict(Span<const std::uint8_t> ids, Span<const double> bounds, double out_rate, Span<float> out) const;
  void Blend(Span<const std::uint8_t> ids, Span<const double> bounds, double out_rate, double weight,
             double silence_ramp, Span<float> inout) const;

  // Output frames f0..f1-1 only (inout (f1 - f0) x n_pcs), the grid and the model frames of
  // the timing so far (a stream: frames whose time + Lookahead() is before bounds[N] are final;
  // silence_ramp must not exceed Lookahead() for that to hold).
  // phone_weights (N values in 0..1, or empty): per phone, a factor of the weight, so that the
  // weight becomes w s(t) p(t) with p(t) = PhoneWeight (the coverage gate); a stream's frame at
  // t then also needs the weights of the phones up to t + crossfade.
  void BlendRange(Span<const std::uint8_t> ids, Span<const double> bounds, double out_rate, double weight,
                  double silence_ramp, std::int64_t f0, std::int64_t f1, Span<float> inout,
                  Span<const double> phone_weights = {}, double crossfade = 0.0) const;

  // p(t) of the grid frames f0..f1-1 (out f1 - f0): the mean of the per-phone weights
  // phone_weights (N = bounds.size() - 1) over [t - crossfade, t + crossfade] (the first and
  // last phone's weight beyond the timing), a crossfade without a step; crossfade 0: the weight
  // of the phone holding t (the later one at a boundary).
  static void PhoneWeight(Span<const double> bounds, Span<const double> phone_weights, double out_rate,
                          double crossfade, std::int64_t f0, std::int64_t f1, Span<double> out);

  // The relative weight s(t) of the grid frames f0..f1-1 (out f1 - f0), as in Blend.
  static void SilenceWeight(Span<const std::uint8_t> ids, Span<const double> bounds, double out_rate,
                            double silence_ramp, std::int64_t f0, std::int64_t f1, Span<double> out);
  // Output grid frames of a timing: floor((end - t0) out_rate + 1e-9) + 1.
  static std::int64_t GridFrames(double t0, double end, double out_rate);

  // Seconds of timing a model frame at time t reads beyond t (input window, bin, output window).
  double Lookahead() const;

 private:
  void Check(Span<const std::uint8_t> ids, Span<const double> bounds) const;
  // The first layer's terms of the model frame at time t (each bin's phones: their rows of
  // offset_table_ and shares) and its 3 position inputs q.
  void Terms(Span<const std::uint8_t> ids, Span<const double> bounds, double t,
             std::vector<std::pair<const float*, float>>& terms, float* q) const;

  SlidingWindowShape shape_;
  std::vector<float> offset_table_;  // n_offsets x 40 x H: standardised first layer per phone and offset
  std::vector<float> position_w_;    // 3 x H: the position inputs' rows, divided by their scale
  std::vector<float> bias1_;         // H: b1 minus the standardisation's shift
  static constexpr int kLanes = 16;  // outputs per block of the packed output layer (the kernels' 16)

  int o_padded_ = 0;          // O rounded up to kLanes
  std::vector<float> w2_;     // o_padded_ / kLanes blocks of H x kLanes, times y_scale
  std::vector<float> bias2_;  // o_padded_: b2 y_scale + y_mean (0 in the padding)
};

}  // namespace thinkhead
