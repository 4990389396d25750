#include "sliding_window.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define THINKHEAD_SW_AVX2 1  // x86 with GCC or Clang: an AVX2 + FMA build beside the baseline
#include <immintrin.h>
#else
#define THINKHEAD_SW_AVX2 0
#endif

namespace thinkhead {

namespace {

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("SlidingWindowModel: " + what); }

void need(const char* name, std::size_t got, std::size_t want) {
  if (got != want) bad(std::string(name) + " has " + std::to_string(got) + " values, expected " + std::to_string(want));
}

}  // namespace

namespace {

// 8 floats as one SIMD value (GCC/Clang vector extension: two SSE registers in the baseline,
// one AVX register in the AVX2 entry points below); 16 in one AVX-512 register (the AVX-512
// entry points). The packed output layer's blocks of 16 outputs (kLanes) are 2 or 1 of them.
typedef float Lanes __attribute__((vector_size(32)));
typedef float Lanes16 __attribute__((vector_size(64)));
static_assert(sizeof(Lanes) == 8 * sizeof(float) && sizeof(Lanes16) == 16 * sizeof(float), "8 and 16 floats");

// One phone's share of one input bin: (its first-layer vector at that offset, the share).
using HiddenTerm = std::pair<const float*, float>;

// One tile of frames: kTile frames' hidden layers, then their outputs.
constexpr int kTile = 4;

// y (kTile x op) = h (kTile x H) w (op / 16 blocks of H x 16) + bias, 4 frames x 16 outputs
// at a time in 8 independent register accumulators: the model's one dense product. Inlined
// into two entry points, the x86-64 baseline and AVX2 + FMA; output_tile_avx512 is the third;
// chosen once by the CPU (output_tile). active (n_active): the units on in any of the 4
// frames (active_units).
__attribute__((always_inline)) inline void output_tile_body(const float* hidden, int H, int op, const float* w,
                                                            const float* bias, float* y, const int* active,
                                                            int n_active) {
  const float *h0 = hidden, *h1 = hidden + H, *h2 = hidden + 2 * H, *h3 = hidden + 3 * H;
  for (int ob = 0; ob < op / 16; ++ob) {
    Lanes b0, b1;
    std::memcpy(&b0, bias + ob * 16, sizeof b0);
    std::memcpy(&b1, bias + ob * 16 + 8, sizeof b1);
    Lanes a00 = b0, a01 = b1, a10 = b0, a11 = b1, a20 = b0, a21 = b1, a30 = b0, a31 = b1;
    const float* wb = w + static_cast<std::size_t>(ob) * H * 16;
    for (int a = 0; a < n_active; ++a) {
      const int i = active[a];
      Lanes x0, x1;
      std::memcpy(&x0, wb + i * 16, sizeof x0);
      std::memcpy(&x1, wb + i * 16 + 8, sizeof x1);
      a00 += h0[i] * x0;
      a01 += h0[i] * x1;
      a10 += h1[i] * x0;
      a11 += h1[i] * x1;
      a20 += h2[i] * x0;
      a21 += h2[i] * x1;
      a30 += h3[i] * x0;
      a31 += h3[i] * x1;
    }
    const Lanes acc[4][2] = {{a00, a01}, {a10, a11}, {a20, a21}, {a30, a31}};
    for (int r = 0; r < kTile; ++r) std::memcpy(y + r * op + ob * 16, acc[r], sizeof acc[r]);
  }
}

// The units on (h > 0) in any of R frames (rows of H), in increasing order, into active (room
// for H + 8); returns their number. ReLU leaves about two thirds of the units on in the union
// of 4 frames; the others would add exact zeros, so skipping them leaves the sums as they are.
// Without branches: which units are on is random, and a branch on it mispredicted.
template <int R>
int active_units_baseline(const float* hidden, int H, int* active) {
  int n = 0;
  for (int i = 0; i < H; ++i) {
    active[n] = i;
    bool on = false;
    for (int r = 0; r < R; ++r) on |= hidden[r * H + i] != 0.0f;
    n += on;
  }
  return n;
}

#if THINKHEAD_SW_AVX2
// Bytes 0..7 of entry m: the positions of m's set bits in increasing order (a left-pack table).
struct PackTable {
  std::uint8_t at[256][8];
  PackTable() : at() {
    for (int m = 0; m < 256; ++m) {
      int n = 0;
      for (int b = 0; b < 8; ++b) {
        if (m >> b & 1) at[m][n++] = static_cast<std::uint8_t>(b);
      }
    }
  }
};
const PackTable kPack;

// The same, 8 units at a time: a unit is on when the OR of its R values' bits is not 0 (a
// ReLU output is +0 or positive), the on units' indices left-packed with kPack.
template <int R>
__attribute__((target("avx2,fma"))) int active_units_avx2(const float* hidden, int H, int* active) {
  const __m256i zero = _mm256_setzero_si256();
  int n = 0, i = 0;
  for (; i + 8 <= H; i += 8) {
    __m256i any = zero;
    for (int r = 0; r < R; ++r) {
      any = _mm256_or_si256(any, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(hidden + r * H + i)));
    }
    const __m256i off = _mm256_cmpeq_epi32(any, zero);
    const unsigned m = ~static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(off))) & 0xffu;
    const __m256i idx = _mm256_add_epi32(
        _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(kPack.at[m]))), _mm256_set1_epi32(i));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(active + n), idx);
    n += __builtin_popcount(m);
  }
  for (; i < H; ++i) {
    active[n] = i;
    bool on = false;
    for (int r = 0; r < R; ++r) on |= hidden[r * H + i] != 0.0f;
    n += on;
  }
  return n;
}

__attribute__((target("avx2,fma"))) void output_tile_avx2(const float* hidden, int H, int op, const float* w,
                                                          const float* bias, float* y, int* active) {
  output_tile_body(hidden, H, op, w, bias, y, active, active_units_avx2<4>(hidden, H, active));
}

// AVX-512 (Zen 4: 512-bit operations as two 256-bit halves, so no more multiply-adds a cycle
// than AVX2, but 32 registers): the tile as two pairs of frames, each over the union of its own
// 2 frames' units (about 0.56 of them against 0.64 for 4 frames: fewer multiply-adds of exact
// zeros), the two pairs in step (each its own unit) so that 8 accumulators of 16 outputs (32
// outputs x 4 frames) hide the latency; the pair with more units finishes alone. Each frame's
// sum is over its units in increasing order, as in output_tile_body: the same values.
__attribute__((target("avx512f,avx512vl,avx2,fma"))) void output_tile_avx512(const float* hidden, int H, int op,
                                                                             const float* w, const float* bias,
                                                                             float* y, int* active) {
  int* act_a = active;
  int* act_b = active + H + 8;
  const int na = active_units_avx2<2>(hidden, H, act_a);
  const int nb = active_units_avx2<2>(hidden + 2 * H, H, act_b);
  const int nc = std::min(na, nb);
  const float *h0 = hidden, *h1 = hidden + H, *h2 = hidden + 2 * H, *h3 = hidden + 3 * H;
  const int blocks = op / 16;
  for (int ob = 0; ob < blocks; ob += 2) {
    const bool two = ob + 1 < blocks;  // the last block may be alone
    Lanes16 b0, b1 = {};
    std::memcpy(&b0, bias + ob * 16, sizeof b0);
    if (two) std::memcpy(&b1, bias + (ob + 1) * 16, sizeof b1);
    Lanes16 a00 = b0, a01 = b1, a10 = b0, a11 = b1, a20 = b0, a21 = b1, a30 = b0, a31 = b1;
    const float* w0 = w + static_cast<std::size_t>(ob) * H * 16;
    const float* w1 = two ? w0 + static_cast<std::size_t>(H) * 16 : w0;
    int k = 0;
    for (; k < nc; ++k) {
      const int i = act_a[k], j = act_b[k];
      Lanes16 x0, x1, z0, z1;
      std::memcpy(&x0, w0 + i * 16, sizeof x0);
      std::memcpy(&x1, w1 + i * 16, sizeof x1);
      std::memcpy(&z0, w0 + j * 16, sizeof z0);
      std::memcpy(&z1, w1 + j * 16, sizeof z1);
      a00 += h0[i] * x0;
      a01 += h0[i] * x1;
      a10 += h1[i] * x0;
      a11 += h1[i] * x1;
      a20 += h2[j] * z0;
      a21 += h2[j] * z1;
      a30 += h3[j] * z0;
      a31 += h3[j] * z1;
    }
    for (int ka = k; ka < na; ++ka) {
      const int i = act_a[ka];
      Lanes16 x0, x1;
      std::memcpy(&x0, w0 + i * 16, sizeof x0);
      std::memcpy(&x1, w1 + i * 16, sizeof x1);
      a00 += h0[i] * x0;
      a01 += h0[i] * x1;
      a10 += h1[i] * x0;
      a11 += h1[i] * x1;
    }
    for (int kb = k; kb < nb; ++kb) {
      const int j = act_b[kb];
      Lanes16 z0, z1;
      std::memcpy(&z0, w0 + j * 16, sizeof z0);
      std::memcpy(&z1, w1 + j * 16, sizeof z1);
      a20 += h2[j] * z0;
      a21 += h2[j] * z1;
      a30 += h3[j] * z0;
      a31 += h3[j] * z1;
    }
    const Lanes16 acc[4][2] = {{a00, a01}, {a10, a11}, {a20, a21}, {a30, a31}};
    for (int r = 0; r < kTile; ++r) {
      std::memcpy(y + r * op + ob * 16, &acc[r][0], sizeof(Lanes16));
      if (two) std::memcpy(y + r * op + (ob + 1) * 16, &acc[r][1], sizeof(Lanes16));
    }
  }
}
#endif

void output_tile_baseline(const float* hidden, int H, int op, const float* w, const float* bias, float* y,
                          int* active) {
  output_tile_body(hidden, H, op, w, bias, y, active, active_units_baseline<4>(hidden, H, active));
}

// A frame's bins' terms and its position inputs.
// A frame's bins' terms and its position inputs.
struct FrameTerms {
  const HiddenTerm* terms;
  std::size_t n_terms;
  float q[3];
};

// Units k0.. (VB vectors V of them) of the 4 frames of a tile: relu(bias + the sum of share x
// row over each frame's terms + q . position rows), in registers (4 x VB accumulators), the 4
// frames in step over their terms (the lists padded to one length with terms of share 0 on a
// row of zeros, which add +0: the sums are those of each frame's own terms, in their order). A
// row that consecutive frames share is read from L2 once per block, not once per frame.
template <int VB, typename V = Lanes>
__attribute__((always_inline)) inline void hidden_block(float* hidden, const float* bias, const FrameTerms* frames,
                                                        std::size_t n, const float* position_w, int H, int k0) {
  constexpr int L = sizeof(V) / sizeof(float);
  V acc[4][VB];
  for (int r = 0; r < 4; ++r) std::memcpy(acc[r], bias + k0, sizeof acc[r]);
  const HiddenTerm *t0 = frames[0].terms, *t1 = frames[1].terms, *t2 = frames[2].terms, *t3 = frames[3].terms;
  for (std::size_t t = 0; t < n; ++t) {
    const HiddenTerm* term[4] = {t0 + t, t1 + t, t2 + t, t3 + t};
    for (int r = 0; r < 4; ++r) {
      const float* row = term[r]->first + k0;
      const float share = term[r]->second;
      for (int v = 0; v < VB; ++v) {
        V x;
        std::memcpy(&x, row + L * v, sizeof x);
        acc[r][v] += share * x;
      }
    }
  }
  for (int r = 0; r < 4; ++r) {
    const float* q = frames[r].q;
    float* h = hidden + r * H;
    for (int v = 0; v < VB; ++v) {
      V p0, p1, p2;
      std::memcpy(&p0, position_w + k0 + L * v, sizeof p0);
      std::memcpy(&p1, position_w + H + k0 + L * v, sizeof p1);
      std::memcpy(&p2, position_w + 2 * H + k0 + L * v, sizeof p2);
      const V x = acc[r][v] + q[0] * p0 + q[1] * p1 + q[2] * p2;
      const V zero = {};
      const V y = x > zero ? x : zero;
      std::memcpy(h + k0 + L * v, &y, sizeof y);
    }
  }
}

// Units k0..H-1 of a tile's 4 hidden layers: blocks of 24 units, then of 16, then one at a time.
__attribute__((always_inline)) inline void hidden_rest(float* hidden, const float* bias, const FrameTerms* frames,
                                                       const float* position_w, int H, int k0) {
  const std::size_t n = frames[0].n_terms;
  for (; k0 + 24 <= H; k0 += 24) hidden_block<3>(hidden, bias, frames, n, position_w, H, k0);
  for (; k0 + 16 <= H; k0 += 16) hidden_block<2>(hidden, bias, frames, n, position_w, H, k0);
  for (int r = 0; r < 4; ++r) {
    const HiddenTerm* terms = frames[r].terms;
    const float* q = frames[r].q;
    for (int k = k0; k < H; ++k) {
      float v = bias[k];
      for (std::size_t t = 0; t < n; ++t) v += terms[t].second * terms[t].first[k];
      v = v + q[0] * position_w[k] + q[1] * position_w[H + k] + q[2] * position_w[2 * H + k];
      hidden[r * H + k] = v > 0.0f ? v : 0.0f;
    }
  }
}

// h (4 x H): the hidden layers of a tile's 4 frames from their bins' phone vectors (each
// frame's n terms, padded as hidden_block says); the same builds as the output layer.
__attribute__((always_inline)) inline void hidden_body(float* hidden, const float* bias, const FrameTerms* frames,
                                                       const float* position_w, int H) {
  hidden_rest(hidden, bias, frames, position_w, H, 0);
}

#if THINKHEAD_SW_AVX2
__attribute__((target("avx2,fma"))) void hidden_avx2(float* hidden, const float* bias, const FrameTerms* frames,
                                                     const float* position_w, int H) {
  hidden_body(hidden, bias, frames, position_w, H);
}
#endif
#if THINKHEAD_SW_AVX2
// Zen 4 and other AVX-512 cores: 64 units x 4 frames in 16 of the 32 registers, one 64-byte
// row load per frame and term instead of two (the same FMAs lane by lane: the same values).
__attribute__((target("avx512f,avx512vl,avx2,fma"))) void hidden_avx512(float* hidden, const float* bias,
                                                                        const FrameTerms* frames,
                                                                        const float* position_w, int H) {
  const std::size_t n = frames[0].n_terms;
  int k0 = 0;
  for (; k0 + 64 <= H; k0 += 64) hidden_block<4, Lanes16>(hidden, bias, frames, n, position_w, H, k0);
  if (k0 < H) hidden_rest(hidden, bias, frames, position_w, H, k0);
}
#endif
void hidden_baseline(float* hidden, const float* bias, const FrameTerms* frames, const float* position_w, int H) {
  hidden_body(hidden, bias, frames, position_w, H);
}

#if THINKHEAD_SW_AVX2
bool have_avx2_fma() {
  static const bool ok = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return ok;
}
bool have_avx512() {
  static const bool ok = have_avx2_fma() && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl");
  return ok;
}
#endif

void hidden_tile(float* hidden, const float* bias, const FrameTerms* frames, const float* position_w, int H) {
#if THINKHEAD_SW_AVX2
  if (have_avx512()) return hidden_avx512(hidden, bias, frames, position_w, H);
  if (have_avx2_fma()) return hidden_avx2(hidden, bias, frames, position_w, H);
#endif
  hidden_baseline(hidden, bias, frames, position_w, H);
}

void output_tile(const float* hidden, int H, int op, const float* w, const float* bias, float* y, int* active) {
#if THINKHEAD_SW_AVX2
  if (have_avx512()) return output_tile_avx512(hidden, H, op, w, bias, y, active);
  if (have_avx2_fma()) return output_tile_avx2(hidden, H, op, w, bias, y, active);
#endif
  output_tile_baseline(hidden, H, op, w, bias, y, active);
}

}  // namespace

void SlidingWindowShape::Validate() const {
  if (n_offsets < 1 || n_offsets % 2 == 0) bad("n_offsets must be odd and >= 1, got " + std::to_string(n_offsets));
  if (!(input_step > 0.0) || !std::isfinite(input_step)) bad("input_step must be finite and > 0");
  if (output_half < 0) bad("output_half must be >= 0, got " + std::to_string(output_half));
  if (!(frame_rate > 0.0) || !std::isfinite(frame_rate)) bad("frame_rate must be finite and > 0");
  if (per_phone < 1 || hidden < 1 || n_pcs < 1) bad("per_phone, hidden and n_pcs must be >= 1");
}

SlidingWindowModel::SlidingWindowModel(const SlidingWindowShape& shape, Span<const float> phone_table,
                                       Span<const float> x_mean, Span<const float> x_scale, Span<const float> w1,
                                       Span<const float> b1, Span<const float> w2, Span<const float> b2,
                                       Span<const float> y_mean, float y_scale)
    : shape_(shape) {
  shape_.Validate();
  const std::size_t P = shape_.per_phone, H = shape_.hidden, D = shape_.n_inputs(), O = shape_.n_outputs();
  const std::size_t J = shape_.n_offsets;
  need("phone_table", phone_table.size(), kPhones * P);
  need("x_mean", x_mean.size(), D);
  need("x_scale", x_scale.size(), D);
  need("w1", w1.size(), D * H);
  need("b1", b1.size(), H);
  need("w2", w2.size(), H * O);
  need("b2", b2.size(), O);
  need("y_mean", y_mean.size(), O);
  for (std::size_t i = 0; i < D; ++i) {
    if (!(x_scale[i] > 0.0f) || !std::isfinite(x_scale[i])) bad("x_scale must be finite and > 0");
  }
  if (!std::isfinite(y_scale)) bad("y_scale must be finite");

  // The standardisation folded into the first layer: ((x - m) / s) w1 + b1 = x (w1 / s) + b1 - (m / s) w1.
  std::vector<double> bias(b1.begin(), b1.end());
  for (std::size_t i = 0; i < D; ++i) {
    const double shift = static_cast<double>(x_mean[i]) / x_scale[i];
    for (std::size_t h = 0; h < H; ++h) bias[h] -= shift * w1[i * H + h];
  }
  bias1_.assign(bias.begin(), bias.end());
  offset_table_.assign(J * kPhones * H, 0.0f);
  std::vector<double> row(H);
  for (std::size_t j = 0; j < J; ++j) {
    for (std::size_t p = 0; p < kPhones; ++p) {
      std::fill(row.begin(), row.end(), 0.0);
      for (std::size_t f = 0; f < P; ++f) {
        const std::size_t i = j * P + f;
        const double v = static_cast<double>(phone_table[p * P + f]) / x_scale[i];
        if (v == 0.0) continue;
        for (std::size_t h = 0; h < H; ++h) row[h] += v * w1[i * H + h];
      }
      std::copy(row.begin(), row.end(), offset_table_.begin() + (j * kPhones + p) * H);
    }
  }
  position_w_.resize(3 * H);
  for (std::size_t q = 0; q < 3; ++q) {
    const std::size_t i = J * P + q;
    for (std::size_t h = 0; h < H; ++h) position_w_[q * H + h] = w1[i * H + h] / x_scale[i];
  }
  // The output layer packed in blocks of kLanes outputs (H x kLanes each, O padded with zeros),
  // so that the product streams through it and keeps a block of frames x outputs in registers.
  o_padded_ = static_cast<int>((O + kLanes - 1) / kLanes * kLanes);
  w2_.assign(static_cast<std::size_t>(o_padded_) * H, 0.0f);
  for (std::size_t h = 0; h < H; ++h) {
    for (std::size_t o = 0; o < O; ++o) w2_[((o / kLanes) * H + h) * kLanes + o % kLanes] = w2[h * O + o] * y_scale;
  }
  bias2_.assign(o_padded_, 0.0f);
  for (std::size_t o = 0; o < O; ++o) bias2_[o] = b2[o] * y_scale + y_mean[o];
}

std::int64_t SlidingWindowModel::ModelFrames(double t0, double end) const {
  return static_cast<std::int64_t>(std::floor((end - t0) * shape_.frame_rate + 1e-9)) + 2;
}

double SlidingWindowModel::Lookahead() const {
  return (shape_.output_half + 1) / shape_.frame_rate + (shape_.n_offsets / 2) * shape_.input_step +
         shape_.input_step / 2;
}

void SlidingWindowModel::Check(Span<const std::uint8_t> ids, Span<const double> bounds) const {
  if (ids.empty()) bad("the phone sequence is empty");
  if (bounds.size() != ids.size() + 1) bad("bounds must have len(ids) + 1 values");
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] >= kPhones) bad("phone id " + std::to_string(ids[i]) + " out of range 0..39");
    if (!(bounds[i + 1] > bounds[i])) bad("bounds must increase");
  }
  if (!std::isfinite(bounds[0]) || !std::isfinite(bounds[ids.size()])) bad("bounds must be finite");
}

void SlidingWindowModel::Terms(Span<const std::uint8_t> ids, Span<const double> bounds, double t,
                               std::vector<std::pair<const float*, float>>& terms, float* q) const {
  const int H = shape_.hidden, J = shape_.n_offsets;
  const std::size_t N = ids.size();
  const double step = shape_.input_step, half = step / 2;
  terms.clear();
  auto add = [&](int j, int p, double share) {
    terms.emplace_back(offset_table_.data() + (static_cast<std::size_t>(j) * kPhones + p) * H,
                       static_cast<float>(share));
  };
  const double* b = bounds.data();
  // below: the boundaries <= the bin's start (std::upper_bound's index), found for the first
  // bin and then walked forward (the bins' starts increase).
  std::size_t below = std::upper_bound(b, b + N + 1, (t + (0 - J / 2) * step) - half) - b;
  for (int j = 0; j < J; ++j) {
    const double a = t + (j - J / 2) * step;
    const double lo = a - half, hi = a + half;
    // Each phone's share of the bin [lo, hi]; SIL before the first phone and after the last.
    double sil = std::max(0.0, std::min(hi, b[0]) - lo) + std::max(0.0, hi - std::max(lo, b[N]));
    while (below <= N && b[below] <= lo) ++below;
    std::size_t i = below == 0 ? 0 : below - 1;
    for (; i < N && b[i] < hi; ++i) {
      const double overlap = std::min(hi, b[i + 1]) - std::max(lo, b[i]);
      if (overlap > 0) {
        if (ids[i] == kSil) {
          sil += overlap;
        } else {
          add(j, ids[i], overlap / step);
        }
      }
    }
    if (sil > 0) add(j, kSil, sil / step);
  }
  // The frame's own phone: position in it, its square, its duration (capped at 0.5 s).
  std::size_t own = std::upper_bound(b, b + N + 1, t) - b;
  own = std::min(N - 1, own == 0 ? 0 : own - 1);
  const double dur = b[own + 1] - b[own];
  const double pos = std::clamp((t - b[own]) / dur, 0.0, 1.0);
  q[0] = static_cast<float>(pos);
  q[1] = static_cast<float>(pos * pos);
  q[2] = static_cast<float>(std::min(dur, 0.5));
}

void SlidingWindowModel::PredictFrames(Span<const std::uint8_t> ids, Span<const double> bounds, double t0,
                                       std::int64_t n_total, std::int64_t k0, std::int64_t k1, Span<float> out) const {
  Check(ids, bounds);
  if (!(0 <= k0 && k0 <= k1 && k1 <= n_total)) bad("frames k0..k1 must lie within 0..n_total");
  const int K = shape_.n_pcs, half = shape_.output_half, H = shape_.hidden, Op = o_padded_;
  need("out", out.size(), static_cast<std::size_t>(k1 - k0) * K);
  std::fill(out.begin(), out.end(), 0.0f);
  if (k1 == k0) return;
  // The frames whose output windows reach k0..k1-1, kTile at a time: their hidden layers,
  // their outputs, and those added to the frames they predict (in the order of the frames, as
  // one pass over all of them would add them).
  const std::int64_t s0 = std::max<std::int64_t>(0, k0 - half), s1 = std::min(n_total, k1 + half);
  std::vector<float> hidden(static_cast<std::size_t>(kTile) * H, 0.0f), y(static_cast<std::size_t>(kTile) * Op);
  const std::vector<float> zero_row(H, 0.0f);
  std::vector<int> active(2 * (static_cast<std::size_t>(H) + 8));  // 2 lists; active_units writes 8 at a time
  std::vector<std::pair<const float*, float>> terms[kTile];        // each frame's bins, reused
  for (auto& v : terms) v.reserve(4 * static_cast<std::size_t>(shape_.n_offsets));
  for (std::int64_t s = s0; s < s1; s += kTile) {
    const int rows = static_cast<int>(std::min<std::int64_t>(kTile, s1 - s));
    FrameTerms frames[kTile];
    std::size_t n_max = 0;
    for (int r = 0; r < kTile; ++r) {
      if (r < rows) {
        Terms(ids, bounds, t0 + static_cast<double>(s + r) / shape_.frame_rate, terms[r], frames[r].q);
      } else {
        terms[r].clear();
        std::fill(frames[r].q, frames[r].q + 3, 0.0f);
      }
      n_max = std::max(n_max, terms[r].size());
    }
    for (int r = 0; r < kTile; ++r) {
      terms[r].resize(n_max, {zero_row.data(), 0.0f});  // hidden_block's padding
      frames[r].terms = terms[r].data();
      frames[r].n_terms = n_max;
    }
    hidden_tile(hidden.data(), bias1_.data(), frames, position_w_.data(), H);
    // A tile beyond the last frame: its missing frames' units off (not in the union of units).
    if (rows < kTile) std::fill(hidden.begin() + static_cast<std::ptrdiff_t>(rows) * H, hidden.end(), 0.0f);
    output_tile(hidden.data(), H, Op, w2_.data(), bias2_.data(), y.data(), active.data());
    for (int r = 0; r < rows; ++r) {
      // Output block j of frame s + r predicts frame s + r + j - half.
      const std::int64_t sr = s + r;
      const int j0 = static_cast<int>(std::max<std::int64_t>(0, k0 - sr + half));
      const int j1 = static_cast<int>(std::min<std::int64_t>(2 * half + 1, k1 - sr + half));
      const float* ys = y.data() + r * Op;
      for (int j = j0; j < j1; ++j) {
        float* dst = out.data() + (sr + j - half - k0) * K;
        for (int k = 0; k < K; ++k) dst[k] += ys[j * K + k];
      }
    }
  }
  for (std::int64_t t = k0; t < k1; ++t) {
    // Predictions made for frame t: offsets o with 0 <= t - o < n_total.
    const std::int64_t lo = std::max<std::int64_t>(-half, t - n_total + 1), hi = std::min<std::int64_t>(half, t);
    const float inv = 1.0f / static_cast<float>(std::max<std::int64_t>(1, hi - lo + 1));
    for (int k = 0; k < K; ++k) out[(t - k0) * K + k] *= inv;
  }
}

namespace {

// Output frames f of the grid t0 + f / out_rate -> (model frame, fraction) for linear interpolation.
struct GridPoint {
  std::int64_t k;
  double frac;
};

constexpr double kPi = 3.14159265358979323846;

GridPoint grid_point(std::int64_t f, double rate, double out_rate, std::int64_t n_model) {
  const double x = static_cast<double>(f) * rate / out_rate;
  std::int64_t k = static_cast<std::int64_t>(std::floor(x));
  double frac = x - static_cast<double>(k);
  if (k >= n_model - 1) return {n_model - 2, 1.0};
  if (k < 0) return {0, 0.0};
  return {k, frac};
}

}  // namespace

void SlidingWindowModel::Predict(Span<const std::uint8_t> ids, Span<const double> bounds, double out_rate,
                                 Span<float> out) const {
  Blend(ids, bounds, out_rate, 1.0, 0.0, out);
}

void SlidingWindowModel::Blend(Span<const std::uint8_t> ids, Span<const double> bounds, double out_rate, double weight,
                               double silence_ramp, Span<float> inout) const {
  Check(ids, bounds);
  BlendRange(ids, bounds, out_rate, weight, silence_ramp, 0, GridFrames(bounds[0], bounds[ids.size()], out_rate),
             inout);
}

std::int64_t SlidingWindowModel::GridFrames(double t0, double end, double out_rate) {
  return static_cast<std::int64_t>(std::floor((end - t0) * out_rate + 1e-9)) + 1;
}

void SlidingWindowModel::SilenceWeight(Span<const std::uint8_t> ids, Span<const double> bounds, double out_rate,
                                       double silence_ramp, std::int64_t f0, std::int64_t f1, Span<double> out) {
  need("silence weight", out.size(), static_cast<std::size_t>(f1 - f0));
  if (!(silence_ramp > 0.0)) {
    std::fill(out.begin(), out.end(), 1.0);
    return;
  }
  // The speech as intervals (adjacent non-SIL phones merged), in time order.
  std::vector<std::pair<double, double>> speech;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] == kSil) continue;
    if (!speech.empty() && speech.back().second >= bounds[i]) {
      speech.back().second = bounds[i + 1];
    } else {
      speech.emplace_back(bounds[i], bounds[i + 1]);
    }
  }
  const double inf = std::numeric_limits<double>::infinity();
  std::size_t j = 0;  // the first interval that ends at or after t
  for (std::int64_t f = f0; f < f1; ++f) {
    const double t = bounds[0] + static_cast<double>(f) / out_rate;
    while (j < speech.size() && speech[j].second < t) ++j;
    double d = inf;
    if (j < speech.size()) d = std::max(0.0, speech[j].first - t);
    if (j > 0) d = std::min(d, t - speech[j - 1].second);
    out[static_cast<std::size_t>(f - f0)] = d >= silence_ramp ? 0.0 : 0.5 * (1.0 + std::cos(kPi * d / silence_ramp));
  }
}

void SlidingWindowModel::PhoneWeight(Span<const double> bounds, Span<const double> phone_weights, double out_rate,
                                     double crossfade, std::int64_t f0, std::int64_t f1, Span<double> out) {
  need("phone weight", out.size(), static_cast<std::size_t>(f1 - f0));
  const std::size_t N = phone_weights.size();
  if (N == 0 || bounds.size() != N + 1) bad("phone_weights must have one value per phone");
  std::size_t j = 0;  // the phone holding t - crossfade (clamped)
  for (std::int64_t f = f0; f < f1; ++f) {
    const double t = bounds[0] + static_cast<double>(f) / out_rate;
    const double a = t - crossfade, b = t + crossfade;
    while (j + 1 < N && bounds[j + 1] <= a) ++j;
    if (!(crossfade > 0.0)) {
      out[static_cast<std::size_t>(f - f0)] = phone_weights[j];
      continue;
    }
    // The integral of the piecewise constant weight over [a, b], the edge phones extended.
    double sum = 0.0;
    for (std::size_t i = j; i < N; ++i) {
      const double lo = i == 0 ? a : std::max(a, bounds[i]);
      const double hi = i + 1 == N ? b : std::min(b, bounds[i + 1]);
      if (hi > lo) sum += (hi - lo) * phone_weights[i];
      if (i + 1 == N || bounds[i + 1] >= b) break;
    }
    out[static_cast<std::size_t>(f - f0)] = sum / (b - a);
  }
}

void SlidingWindowModel::BlendRange(Span<const std::uint8_t> ids, Span<const double> bounds, double out_rate,
                                    double weight, double silence_ramp, std::int64_t f0, std::int64_t f1,
                                    Span<float> inout, Span<const double> phone_weights, double crossfade) const {
  Check(ids, bounds);
  if (!(out_rate > 0.0) || !std::isfinite(out_rate)) bad("out_rate must be finite and > 0");
  if (!(weight >= 0.0 && weight <= 1.0)) bad("weight must be within 0..1");
  if (!std::isfinite(silence_ramp)) bad("silence_ramp must be finite");
  if (!phone_weights.empty()) {
    if (phone_weights.size() != ids.size()) bad("phone_weights must have one value per phone");
    for (double p : phone_weights) {
      if (!(p >= 0.0 && p <= 1.0)) bad("phone_weights must be within 0..1");
    }
    if (!(crossfade >= 0.0) || !std::isfinite(crossfade)) bad("crossfade must be finite and >= 0");
  }
  const double t0 = bounds[0], end = bounds[ids.size()];
  if (!(0 <= f0 && f0 <= f1 && f1 <= GridFrames(t0, end, out_rate))) bad("frames f0..f1 must lie within the grid");
  const int K = shape_.n_pcs;
  need("out", inout.size(), static_cast<std::size_t>(f1 - f0) * K);
  if (f1 == f0) return;
  std::vector<double> rel(static_cast<std::size_t>(f1 - f0));
  SilenceWeight(ids, bounds, out_rate, silence_ramp, f0, f1, rel);
  if (!phone_weights.empty()) {
    std::vector<double> gate(rel.size());
    PhoneWeight(bounds, phone_weights, out_rate, crossfade, f0, f1, gate);
    for (std::size_t f = 0; f < rel.size(); ++f) rel[f] *= gate[f];
  }
  const std::int64_t n_model = ModelFrames(t0, end);
  const std::int64_t k0 = grid_point(f0, shape_.frame_rate, out_rate, n_model).k;
  const std::int64_t k1 = grid_point(f1 - 1, shape_.frame_rate, out_rate, n_model).k + 2;
  // Only the model frames some frame of non-zero weight reads (silences skip the model).
  std::vector<char> used(static_cast<std::size_t>(k1 - k0), 0);
  for (std::int64_t f = f0; f < f1; ++f) {
    if (weight * rel[static_cast<std::size_t>(f - f0)] == 0.0) continue;
    const std::int64_t k = grid_point(f, shape_.frame_rate, out_rate, n_model).k - k0;
    used[static_cast<std::size_t>(k)] = used[static_cast<std::size_t>(k + 1)] = 1;
  }
  std::vector<float> frames(static_cast<std::size_t>(k1 - k0) * K);
  for (std::int64_t a = 0; a < k1 - k0;) {
    if (!used[static_cast<std::size_t>(a)]) {
      ++a;
      continue;
    }
    std::int64_t b = a;
    while (b < k1 - k0 && used[static_cast<std::size_t>(b)]) ++b;
    PredictFrames(ids, bounds, t0, n_model, k0 + a, k0 + b,
                  Span<float>(frames.data() + a * K, static_cast<std::size_t>(b - a) * K));
    a = b;
  }
  for (std::int64_t f = f0; f < f1; ++f) {
    const double wf = weight * rel[static_cast<std::size_t>(f - f0)];
    if (wf == 0.0) continue;
    const GridPoint g = grid_point(f, shape_.frame_rate, out_rate, n_model);
    const float a = static_cast<float>(1.0 - g.frac), c = static_cast<float>(g.frac);
    const float* m0 = frames.data() + (g.k - k0) * K;
    const float* m1 = m0 + K;
    float* dst = inout.data() + (f - f0) * K;
    const float w = static_cast<float>(wf);
    for (int k = 0; k < K; ++k) {
      const float model = a * m0[k] + c * m1[k];
      dst[k] = wf == 1.0 ? model : (1.0f - w) * dst[k] + w * model;
    }
  }
}

}  // namespace thinkhead
