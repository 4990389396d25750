#include "detail/pipeline.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "detail/frames.h"
#include "selection.h"

namespace thinkhead::detail {

Context::Context(const SegmentIndex& ix, const GeneratorOptions& o, const std::uint8_t* restriction)
    : index(ix), db(ix.db()), options(o), restriction(restriction), K(ix.db().n_pcs), rate(ix.db().rate), inv_sd(K) {
  for (std::size_t c = 0; c < K; ++c) inv_sd[c] = 1.0 / std::sqrt(std::max(1e-12, static_cast<double>(db.variance[c])));
}

void check_phone(const SegmentIndex& index, const std::uint8_t* substitute, std::uint8_t phone, std::size_t i) {
  if (phone >= kNumPhones) {
    throw std::invalid_argument("phone " + std::to_string(i) + " has an unknown id " + std::to_string(phone));
  }
  const int q = substitute[phone];
  if (q >= kNumPhones || !index.present(q)) {
    throw std::invalid_argument("phone " + std::to_string(i) + " (" + phone_name(phone) +
                                ") has no entry in the database and no substitute");
  }
}

void check_context(Span<const std::uint8_t> viseme, Span<const float> distance, const GeneratorOptions& o) {
  if (!viseme.empty() && viseme.size() != kNumPhones) {
    throw std::invalid_argument("generator: the viseme table must have " + std::to_string(kNumPhones) +
                                " values, got " + std::to_string(viseme.size()));
  }
  constexpr std::size_t kPairs = static_cast<std::size_t>(kNumPhones) * kNumPhones;
  if (!distance.empty() && distance.size() != kPairs) {
    throw std::invalid_argument("generator: the distance table must have " + std::to_string(kPairs) +
                                " values (40 x 40), got " + std::to_string(distance.size()));
  }
  if (!context_on(o)) return;
  if (o.context_cost == ContextCost::kGraded) {
    if (distance.empty()) {
      throw std::invalid_argument(
          "generator: context_cost graded (w_context or w_context2 > 0) needs a distance table");
    }
    for (std::size_t i = 0; i < kPairs; ++i) {
      if (!(distance[i] >= 0.0f && distance[i] <= 1.0f)) {
        throw std::invalid_argument("generator: distance table value " + std::to_string(i) + " is not within 0..1");
      }
    }
    return;
  }
  if (viseme.empty()) throw std::invalid_argument("generator: w_context > 0 needs a viseme table");
  check_viseme_classes(viseme);
}

void check_viseme_classes(Span<const std::uint8_t> viseme) {
  for (int i = 0; i < kNumPhones; ++i) {
    if (viseme[i] >= kNumPhones)
      throw std::invalid_argument("viseme class out of range for phone " + std::to_string(i));
  }
}

void context_table(Span<const std::uint8_t> viseme, Span<const float> distance, const GeneratorOptions& o, float* out) {
  if (!context_on(o)) return;
  if (o.context_cost == ContextCost::kGraded) {
    std::copy(distance.begin(), distance.end(), out);
    return;
  }
  for (int a = 0; a < kNumPhones; ++a) {
    for (int b = 0; b < kNumPhones; ++b) out[a * kNumPhones + b] = viseme[a] == viseme[b] ? 0.0f : 1.0f;
  }
}

void CandidateStore::drop_before(std::size_t keep) {
  const auto d = static_cast<std::ptrdiff_t>(keep - base);
  entries.erase(entries.begin(), entries.begin() + d);
  costs.erase(costs.begin(), costs.begin() + d);
  base = keep;
}

void unit_codes(int L, std::uint8_t* codes) {
  if (L == 1) {
    codes[0] = kFlat;
  } else {
    codes[0] = kRise;
    codes[1] = L == 3 ? kFlat : kFall;
    codes[2] = kFall;
  }
}

std::size_t greedy_step(const Context& cx, const double* bounds, const WarpMap* prev, const Piece& pc,
                        const std::int32_t* cands, const std::int64_t* costs, double* scratch) {
  if (!prev) return 0;
  const std::size_t K = cx.K;
  double* y = scratch;
  double* x = scratch + K;
  const double t = bounds[pc.first + (pc.len >= 2 ? 1 : 0)];
  sample_normalised(cx, *prev, t, y);
  std::size_t best = 0;
  std::int64_t best_cost = 0;
  const double scale = cx.options.w_cont / static_cast<double>(K);
  for (std::size_t r = 0; r < pc.cand_count; ++r) {
    sample_normalised(cx, make_map(cx, bounds, pc, cands[r]), t, x);
    double d2 = 0.0;
    for (std::size_t c = 0; c < K; ++c) d2 += (x[c] - y[c]) * (x[c] - y[c]);
    const std::int64_t total = costs[r] + quantise_cost(scale * d2);
    if (r == 0 || total < best_cost) {
      best_cost = total;
      best = r;
    }
  }
  return best;
}

void join_times(const double* bounds, const Piece& a, const Piece& b, double* t) {
  const double lo = std::max(bounds[a.first], bounds[b.first]);
  const double hi = std::min(bounds[a.first + a.len], bounds[b.first + b.len]);
  for (int j = 0; j < kJoinPoints; ++j) t[j] = lo + kJoinFrac[j] * (hi - lo);
}

void join_samples(const Context& cx, const double* bounds, const Piece& pc, const std::int32_t* cands, const double* tl,
                  double* left, const double* tr, double* right, JoinScratch& js) {
  const std::size_t C = pc.cand_count, K = cx.K, D = kJoinPoints * K;
  const Warp kind = cx.options.warp;
  const int nk = pc.len + 1;
  double xk[4];
  for (int j = 0; j < nk; ++j) xk[j] = bounds[pc.first + j];
  WarpBasis bl[kJoinPoints], br[kJoinPoints];  // shared by the candidates (same target knots)
  for (int j = 0; j < kJoinPoints; ++j) {
    bl[j] = WarpBasis(kind, xk, nk, tl ? tl[j] : xk[0], -1);
    br[j] = WarpBasis(kind, xk, nk, tr ? tr[j] : xk[0], -1);
  }
  js.pos.resize(C * 2 * kJoinPoints);
  for (std::size_t r = 0; r < C; ++r) {
    const WarpMap w = make_map(cx, bounds, pc, cands[r]);
    SamplePos* pr = js.pos.data() + r * 2 * kJoinPoints;
    for (int j = 0; j < kJoinPoints; ++j) {
      if (tl) prefetch(cx, pr[j] = position_at(cx, w, bl[j].eval(kind, w.y, w.m, nk)));
      if (tr) prefetch(cx, pr[kJoinPoints + j] = position_at(cx, w, br[j].eval(kind, w.y, w.m, nk)));
    }
  }
  js.tmp.resize(K);
  double* tmp = js.tmp.data();
  for (std::size_t r = 0; r < C; ++r) {
    const SamplePos* pr = js.pos.data() + r * 2 * kJoinPoints;
    for (int j = 0; j < kJoinPoints; ++j) {
      if (tl) {
        gather(cx, pr[j], tmp);
        for (std::size_t c = 0; c < K; ++c) left[(j * K + c) * C + r] = tmp[c] * cx.inv_sd[c];  // transposed
      }
      if (tr) {
        double* o = right + r * D + j * K;
        gather(cx, pr[kJoinPoints + j], o);
        for (std::size_t c = 0; c < K; ++c) o[c] *= cx.inv_sd[c];
      }
    }
  }
}

void dp_link(const Context& cx, const std::int64_t* prev_cost, const double* right_prev, std::size_t Ca,
             const double* left, const std::int64_t* unary, std::size_t C, std::int64_t* cost, std::int32_t* back,
             JoinScratch& js) {
  const std::size_t D = kJoinPoints * cx.K;
  js.pair.resize(Ca * C);
  js.acc.resize(C);
  join_costs(right_prev, Ca, left, C, D, cx.options.w_join / static_cast<double>(D), js.pair.data(), js.acc.data());
  viterbi_step(prev_cost, Ca, js.pair.data(), unary, C, cost, back);
}

// GCC warns that a 32-byte vector passed by value changes the ABI without AVX: these helpers
// are internal and inlined.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace {

// The maps of blend_phones as arrays: knot q of map s at [q * n + s]; per map its sentence's
// first row, its last row as a double, and the largest first and second row of an
// interpolation (row_position's clamps).
struct MapsSoA {
  const double* y;
  const double* m;
  const float* const* base;
  const double* last;
  const std::int64_t* i0max;
  const std::int64_t* i1max;
  // The same as 32-bit row limits, and each base as an address (for 4 maps at a time); set
  // when every row offset of every map fits (rows x K < 2^31), else null.
  const std::int32_t* i0max32;
  const std::int32_t* i1max32;
  const std::int64_t* base_addr;
};

using V4d = double __attribute__((vector_size(32)));
using V4f = float __attribute__((vector_size(16)));
using V8f = float __attribute__((vector_size(32)));
using V4i = std::int32_t __attribute__((vector_size(16)));
using V4l = std::int64_t __attribute__((vector_size(32)));

template <class V, class T>
inline V loadv(const T* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V, class T>
inline void storev(T* p, V v) {
  std::memcpy(p, &v, sizeof v);
}

inline void store4(double* p, V4d v) { std::memcpy(p, &v, sizeof v); }
inline V4d load4d(const double* p) {
  V4d v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

namespace plain {
inline V4d cvt4(V4f x) { return __builtin_convertvector(x, V4d); }
inline V8f fma8(V8f x, V8f y, V8f z) { return x * y + z; }
inline V4f fma4(V4f x, V4f y, V4f z) { return x * y + z; }
inline float fma1(float x, float y, float z) { return x * y + z; }
#include "detail/blend_kernel.inc"
}  // namespace plain

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define THINKHEAD_BLEND_AVX2 1
// AVX2 + FMA: the same operations, 8 floats (4 doubles) a register, the blend's multiply-adds
// fused (and whatever else GCC contracts: the warp's Hermite sums, the accumulation).
#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace avx2 {
// One vcvtps2pd ymm (GCC's __builtin_convertvector converts the halves one at a time here).
inline V4d cvt4(V4f x) { return reinterpret_cast<V4d>(_mm256_cvtps_pd(reinterpret_cast<__m128>(x))); }
inline V8f fma8(V8f x, V8f y, V8f z) {
  return reinterpret_cast<V8f>(
      _mm256_fmadd_ps(reinterpret_cast<__m256>(x), reinterpret_cast<__m256>(y), reinterpret_cast<__m256>(z)));
}
inline V4f fma4(V4f x, V4f y, V4f z) {
  return reinterpret_cast<V4f>(
      _mm_fmadd_ps(reinterpret_cast<__m128>(x), reinterpret_cast<__m128>(y), reinterpret_cast<__m128>(z)));
}
inline float fma1(float x, float y, float z) { return __builtin_fmaf(x, y, z); }
#include "detail/blend_kernel.inc"
}  // namespace avx2
#pragma GCC pop_options
#else
#define THINKHEAD_BLEND_AVX2 0
#endif

}  // namespace

void blend_phones(const Context& cx, const double* bounds, const Piece& pc, const WarpMap* maps, std::size_t n_maps,
                  int j0, int j1, const int* codes, const std::size_t* lo, double* acc, double* wsum, std::size_t base,
                  BlendScratch& scratch, const double* cos_u) {
  BlendScratch& sc = scratch;
  sc.a.resize(n_maps);
  sc.b.resize(n_maps);
  sc.frac.resize(n_maps);
  sc.ff.resize(n_maps);
  sc.gg.resize(n_maps);
  const std::size_t nk = static_cast<std::size_t>(pc.len) + 1;
  sc.y.resize(nk * n_maps);
  sc.m.resize(nk * n_maps);
  sc.base.resize(n_maps);
  sc.last.resize(n_maps);
  sc.i0max.resize(n_maps);
  sc.i1max.resize(n_maps);
  sc.i0max32.resize(n_maps);
  sc.i1max32.resize(n_maps);
  sc.base_addr.resize(n_maps);
  bool small = true;                             // every row offset of every map fits 32 bits
  const bool c1 = cx.options.warp == Warp::kC1;  // C0 maps have no slopes
  for (std::size_t s = 0; s < n_maps; ++s) {
    const WarpMap& mp = maps[s];
    for (std::size_t q = 0; q < nk; ++q) {
      sc.y[q * n_maps + s] = mp.y[q];
      sc.m[q * n_maps + s] = c1 ? mp.m[q] : 0.0;
    }
    sc.base[s] = mp.base;
    sc.last[s] = static_cast<double>(mp.rows - 1);
    sc.i0max[s] = mp.rows - 2 > 0 ? mp.rows - 2 : 0;
    sc.i1max[s] = mp.rows - 1;
    small = small && mp.rows < (std::int64_t{1} << 30) / static_cast<std::int64_t>(cx.K + 1);
    sc.i0max32[s] = static_cast<std::int32_t>(small ? sc.i0max[s] : 0);
    sc.i1max32[s] = static_cast<std::int32_t>(small ? sc.i1max[s] : 0);
    sc.base_addr[s] = static_cast<std::int64_t>(reinterpret_cast<std::uintptr_t>(mp.base));
  }
  const MapsSoA sm{sc.y.data(),
                   sc.m.data(),
                   sc.base.data(),
                   sc.last.data(),
                   sc.i0max.data(),
                   sc.i1max.data(),
                   small ? sc.i0max32.data() : nullptr,
                   small ? sc.i1max32.data() : nullptr,
                   sc.base_addr.data()};
  const float** pa = sc.a.data();
  const float** pb = sc.b.data();
  double* fr = sc.frac.data();
  float* ff = sc.ff.data();
  float* gg = sc.gg.data();
#if THINKHEAD_BLEND_AVX2
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (avx2)
    return avx2::blend_body(cx, bounds, pc, maps, n_maps, j0, j1, codes, lo, acc, wsum, base, sm, pa, pb, fr, ff, gg,
                            cos_u);
#endif
  plain::blend_body(cx, bounds, pc, maps, n_maps, j0, j1, codes, lo, acc, wsum, base, sm, pa, pb, fr, ff, gg, cos_u);
}

namespace {

// The mean over maps of the segments' PCs at target time t, the warp continued beyond its
// knots with the edge phone's secant slope (the source sentence's neighbouring rows; clamped
// into the sentence), into out (K); tmp: K doubles.
void extended_mean(const Context& cx, const WarpMap* maps, std::size_t n, double t, double* out, double* tmp) {
  const std::size_t K = cx.K;
  std::fill(out, out + K, 0.0);
  if (n == 0) return;
  // The maps share their target knots (one piece's): inside them, the warp basis at t once
  // (warp_at's two halves: the same values).
  const WarpMap& w0 = maps[0];
  const int e0 = w0.n - 1;
  const bool inside = !(t > w0.x[e0]) && !(t < w0.x[0]);
  const WarpBasis wb = inside ? WarpBasis(cx.options.warp, w0.x, w0.n, t, -1) : WarpBasis();
  for (std::size_t s = 0; s < n; ++s) {
    const WarpMap& w = maps[s];
    const int e = w.n - 1;
    double src;
    if (t > w.x[e]) {
      src = w.y[e] + (w.y[e] - w.y[e - 1]) / (w.x[e] - w.x[e - 1]) * (t - w.x[e]);
    } else if (t < w.x[0]) {
      src = w.y[0] + (w.y[1] - w.y[0]) / (w.x[1] - w.x[0]) * (t - w.x[0]);
    } else {
      src = wb.eval(cx.options.warp, w.y, w.m, w.n);
    }
    gather(cx, position_at(cx, w, src), tmp);
    for (std::size_t c = 0; c < K; ++c) out[c] += tmp[c];
  }
  const double inv = 1.0 / static_cast<double>(n);
  for (std::size_t c = 0; c < K; ++c) out[c] *= inv;
}

}  // namespace

void join_correction(const Context& cx, const double* bounds, const Piece& a, const WarpMap* ma, std::size_t na,
                     const WarpMap* mb, std::size_t nb, bool a_side, int code, std::size_t f0, std::size_t f1,
                     double* acc, std::size_t base, double* tmp, double* step, bool step_known, const double* cos_u) {
  const GeneratorOptions& o = cx.options;
  if (o.join_mode == 0 || !(o.join_s > 0.0) || na == 0 || nb == 0) return;
  constexpr double kPi = 3.14159265358979323846;
  const std::size_t K = cx.K;
  const int i = a.first;
  const double jb = bounds[i + 1];
  const double ea = std::min(o.join_s, 0.5 * (jb - bounds[i])), eb = std::min(o.join_s, 0.5 * (bounds[i + 2] - jb));
  const double lo_t = jb - ea, hi_t = jb + eb;
  const int ph = a_side ? i : i + 1;
  const double p0 = bounds[ph], pinv = 1.0 / (bounds[ph + 1] - bounds[ph]);
  double* va = o.join_mode == 1 && step ? step : tmp;
  double* vb = va + K;
  double* t2 = tmp + 2 * K;
  if (o.join_mode == 1 && !(step && step_known)) {  // the step at the boundary, once
    extended_mean(cx, ma, na, jb, va, t2);
    extended_mean(cx, mb, nb, jb, vb, t2);
  }
  for (std::size_t f = f0; f < f1; ++f) {
    const double t = frame_time(bounds[0], f, cx.rate);
    if (a_side ? !(t > lo_t) : !(t < hi_t)) continue;
    const double w = cos_u ? window_of_cos(code, cos_u[f - base]) : window_weight(code, (t - p0) * pinv);
    if (w == 0.0) continue;
    double* out = acc + (f - base) * K;
    if (o.join_mode == 1) {
      // r: 1 at the boundary, 0 at the zone's edge; a's side moves up by d / 2, b's down.
      const double r = a_side ? 0.5 - 0.5 * std::cos(kPi * (t - lo_t) / ea) : 0.5 + 0.5 * std::cos(kPi * (t - jb) / eb);
      const double g = (a_side ? 0.5 : -0.5) * w * r;
      for (std::size_t c = 0; c < K; ++c) out[c] += g * (vb[c] - va[c]);
    } else {
      const double cw = 0.5 + 0.5 * std::cos(kPi * (t - lo_t) / (ea + eb));  // a's weight, 1 -> 0
      extended_mean(cx, ma, na, t, va, t2);
      extended_mean(cx, mb, nb, t, vb, t2);
      const double g = a_side ? w * (1.0 - cw) : w * cw;
      for (std::size_t c = 0; c < K; ++c) out[c] += a_side ? g * (vb[c] - va[c]) : g * (va[c] - vb[c]);
    }
  }
}

}  // namespace thinkhead::detail
