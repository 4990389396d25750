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

}  // namespace thinkhead::detail
