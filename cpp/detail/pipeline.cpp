#include "detail/pipeline.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "detail/frames.h"
#include "selection.h"

namespace thinkhead::detail {

Context::Context(const SegmentIndex& ix, const GeneratorOptions& o)
    : index(ix), db(ix.db()), options(o), K(ix.db().n_pcs), rate(ix.db().rate), inv_sd(K) {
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

void check_viseme(Span<const std::uint8_t> viseme, const GeneratorOptions& o) {
  if (!viseme.empty() && viseme.size() != kNumPhones) {
    throw std::invalid_argument("generator: the viseme table must have " + std::to_string(kNumPhones) +
                                " values, got " + std::to_string(viseme.size()));
  }
  if (!(o.w_context > 0.0)) return;
  if (viseme.empty()) throw std::invalid_argument("generator: w_context > 0 needs a viseme table");
  for (int i = 0; i < kNumPhones; ++i) {
    if (viseme[i] >= kNumPhones) throw std::invalid_argument("viseme class out of range for phone " + std::to_string(i));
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

void join_samples(const Context& cx, const double* bounds, const Piece& pc, const std::int32_t* cands,
                  const double* tl, double* left, const double* tr, double* right, JoinScratch& js) {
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

void prefetch_rows(const Context& cx, const Piece& pc, std::int32_t entry) {
  const MotionDbView& db = cx.db;
  const auto q = static_cast<std::size_t>(db.seg_first[entry]);
  const auto sent = static_cast<std::size_t>(cx.index.sentence_of_phone(q));
  const float* base = db.pcs + static_cast<std::size_t>(db.offsets[sent]) * cx.K;
  const std::int64_t rows = db.offsets[sent + 1] - db.offsets[sent];
  const auto r0 = std::clamp<std::int64_t>(static_cast<std::int64_t>(db.phone_start[q] * db.rate), 0, rows - 1);
  const auto r1 = std::clamp<std::int64_t>(
      static_cast<std::int64_t>(db.phone_end[q + static_cast<std::size_t>(pc.len) - 1] * db.rate) + 2, 0, rows);
  const char* c0 = reinterpret_cast<const char*>(base + static_cast<std::size_t>(r0) * cx.K);
  const char* c1 = reinterpret_cast<const char*>(base + static_cast<std::size_t>(r1) * cx.K);
  for (; c0 < c1; c0 += 64) __builtin_prefetch(c0);
}

void blend_phone(const Context& cx, const double* bounds, const Piece& pc, const WarpMap* maps, std::size_t n_maps,
                 int j, int code, std::size_t f0, std::size_t f1, double* acc, double* wsum, std::size_t base,
                 double* v) {
  const std::size_t K = cx.K;
  const Warp kind = cx.options.warp;
  const int nk = pc.len + 1;
  const int i = pc.first + j;
  const double b0 = bounds[i], inv = 1.0 / (bounds[i + 1] - bounds[i]);
  const double inv_n = 1.0 / static_cast<double>(n_maps);
  for (std::size_t f = f0; f < f1; ++f) {
    const double t = frame_time(bounds[0], f, cx.rate);
    const double w = window_weight(code, (t - b0) * inv);
    if (w == 0.0) continue;
    // sample() of every map and their mean, in map order: the same arithmetic, the basis shared.
    const WarpBasis wb(kind, maps[0].x, nk, t, j);
    std::fill(v, v + K, 0.0);
    for (std::size_t s = 0; s < n_maps; ++s) {
      const WarpMap& mp = maps[s];
      const SamplePos p = position_at(cx, mp, wb.eval(kind, mp.y, mp.m, nk));
      for (std::size_t c = 0; c < K; ++c) {
        const double x0 = p.a[c];
        v[c] += x0 + p.frac * (static_cast<double>(p.b[c]) - x0);
      }
    }
    if (n_maps > 1) {
      for (std::size_t c = 0; c < K; ++c) v[c] *= inv_n;
    }
    double* a = acc + (f - base) * K;
    for (std::size_t c = 0; c < K; ++c) a[c] += w * v[c];
    wsum[f - base] += w;
  }
}

}  // namespace thinkhead::detail
