#include "generator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "selection.h"
#include "warp_blend.h"

namespace thinkhead {

namespace {

const char* const kPhoneNames[kNumPhones] = {
    "SIL", "AA", "AE", "AH", "AO", "AW", "AY", "B",  "CH", "D",  "DH", "EH", "ER", "EY",
    "F",   "G",  "HH", "IH", "IY", "JH", "K",  "L",  "M",  "N",  "NG", "OW", "OY", "P",
    "R",   "S",  "SH", "T",  "TH", "UH", "UW", "V",  "W",  "Y",  "Z",  "ZH"};

constexpr int kJoinPoints = 3;
constexpr double kJoinFrac[kJoinPoints] = {1.0 / 6.0, 0.5, 5.0 / 6.0};

struct Piece {
  int first, len, unit, level;
  std::uint8_t codes[3];
  std::size_t cand_begin, cand_count;
};

// One candidate segment mapped onto a piece's target span.
struct WarpMap {
  int n = 0;  // knots
  double x[4], y[4], m[4];
  const float* base = nullptr;  // first 300 Hz row of its sentence
  std::int64_t rows = 0;
};

struct Context {
  const MotionDbView& db;
  const SegmentIndex& index;
  const double* bounds;
  int warp;
  std::size_t K;
  std::vector<double> inv_sd;  // 1 / sqrt(variance)
};

WarpMap make_map(const Context& cx, const Piece& p, std::int32_t entry) {
  WarpMap w;
  const auto f = static_cast<std::size_t>(cx.db.seg_first[entry]);
  w.n = p.len + 1;
  for (int j = 0; j <= p.len; ++j) w.x[j] = cx.bounds[p.first + j];
  for (int j = 0; j < p.len; ++j) w.y[j] = cx.db.phone_start[f + j];
  w.y[p.len] = cx.db.phone_end[f + p.len - 1];
  if (cx.warp == kWarpC1) fc_slopes(w.x, w.y, w.n, w.m);
  const auto s = static_cast<std::size_t>(cx.index.sentence_of_phone(f));
  w.base = cx.db.pcs + static_cast<std::size_t>(cx.db.offsets[s]) * cx.K;
  w.rows = cx.db.offsets[s + 1] - cx.db.offsets[s];
  return w;
}

// warp_at (warp_blend.cpp) split in two: what depends only on the target knots x and the
// time t (the clamping, the knot interval, the Hermite basis) is computed once per frame and
// shared by every candidate of a piece (they differ only in y and m). eval() then does the
// very operations of warp_at, in its order, so the values are identical.
struct WarpBasis {
  int mode = 0;  // 0: before the first knot (y[0]); 1: after the last (y[n-1]); 2: inside interval k
  int k = 0;
  double u = 0, h10h = 0, h11h = 0, h00 = 0, h01 = 0;

  WarpBasis() = default;
  WarpBasis(int kind, const double* x, int n, double t, int k_hint) {
    k = 0;
    u = h10h = h11h = h00 = h01 = 0.0;
    if (!(t > x[0])) {
      mode = 0;
      return;
    }
    if (!(t < x[n - 1])) {
      mode = 1;
      return;
    }
    mode = 2;
    k = k_hint;
    if (k < 0 || k > n - 2 || t < x[k] || t > x[k + 1]) {
      k = 0;
      while (k < n - 2 && t >= x[k + 1]) ++k;
    }
    const double h = x[k + 1] - x[k];
    u = (t - x[k]) / h;
    if (kind == kWarpC0) return;
    const double u2 = u * u, u3 = u2 * u;
    h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
    h10h = (u3 - 2.0 * u2 + u) * h;
    h01 = -2.0 * u3 + 3.0 * u2;
    h11h = (u3 - u2) * h;
  }

  double eval(int kind, const double* y, const double* m, int n) const {
    if (mode == 0) return y[0];
    if (mode == 1) return y[n - 1];
    if (kind == kWarpC0) return y[k] + u * (y[k + 1] - y[k]);
    return h00 * y[k] + h10h * m[k] + h01 * y[k + 1] + h11h * m[k + 1];
  }
};

// Where the segment is sampled at target time t: rows i0, i1 of its sentence, weight frac.
struct SamplePos {
  const float* a;
  const float* b;
  double frac;
};

inline SamplePos position_at(const Context& cx, const WarpMap& w, double s) {
  const RowPos r = row_position(s, cx.db.rate, w.rows);
  return {w.base + static_cast<std::size_t>(r.i0) * cx.K, w.base + static_cast<std::size_t>(r.i1) * cx.K, r.frac};
}

inline SamplePos position(const Context& cx, const WarpMap& w, double t, int k) {
  return position_at(cx, w, warp_at(cx.warp, w.x, w.y, w.m, w.n, t, k));
}

inline void gather(const Context& cx, const SamplePos& p, double* out) {
  for (std::size_t c = 0; c < cx.K; ++c) {
    const double x0 = p.a[c];
    out[c] = x0 + p.frac * (static_cast<double>(p.b[c]) - x0);
  }
}

inline void prefetch(const Context& cx, const SamplePos& p) {
  __builtin_prefetch(p.a);
  __builtin_prefetch(p.b + cx.K - 1);
}

// The segment's PCs at target time t (clamped into its span); `k` = knot interval hint or -1.
inline void sample(const Context& cx, const WarpMap& w, double t, int k, double* out) {
  gather(cx, position(cx, w, t, k), out);
}

inline void sample_normalised(const Context& cx, const WarpMap& w, double t, double* out) {
  sample(cx, w, t, -1, out);
  for (std::size_t c = 0; c < cx.K; ++c) out[c] *= cx.inv_sd[c];
}

struct Builder {
  const Context& cx;
  const GeneratorOptions& opt;
  const std::uint8_t* qids;
  const std::uint8_t* viseme;
  std::vector<Piece> pieces;
  std::vector<std::int32_t> cands, exact;
  std::vector<std::int64_t> costs;
  std::vector<std::pair<std::int64_t, std::int32_t>> scratch;

  void request(int level, int first, const std::uint8_t* codes, int unit) {
    query_cascade(cx.index, qids, cx.bounds, opt.exact_tol, opt.max_level, level, first, codes, exact,
                  [&](int lev, int fst, const std::uint8_t* cds, int level_code, EntrySpan pool, const double* tv) {
                    Piece p;
                    p.first = fst;
                    p.len = lev;
                    p.unit = unit;
                    p.level = level_code;
                    for (int j = 0; j < lev; ++j) p.codes[j] = cds[j];
                    p.cand_begin = cands.size();
                    const ContextTerm ctx = piece_context(opt, viseme, qids, fst, lev, first + level);
                    p.cand_count = cx.index.nearest(lev, pool, tv, opt.tau, static_cast<std::size_t>(opt.cap),
                                                    cands, costs, scratch, &ctx);
                    pieces.push_back(p);
                  });
  }
};

}  // namespace

const char* phone_name(int id) { return (id >= 0 && id < kNumPhones) ? kPhoneNames[id] : "?"; }

void validate_options(const GeneratorOptions& o) {
  if (o.selection < kSelectOriginal || o.selection > kSelectKBest) {
    throw std::invalid_argument("selection must be 0 (original), 1 (dp) or 2 (kbest)");
  }
  if (o.warp != kWarpC0 && o.warp != kWarpC1) throw std::invalid_argument("warp must be 0 (C0) or 1 (C1)");
  if (o.k < 1) throw std::invalid_argument("k must be at least 1");
  if (o.cap < 1) throw std::invalid_argument("cap must be at least 1");
  if (!(o.exact_tol >= 0.0) || !std::isfinite(o.exact_tol)) throw std::invalid_argument("exact_tol must be >= 0");
  if (!(o.tau > 0.0) || !std::isfinite(o.tau)) throw std::invalid_argument("tau must be > 0");
  if (!(o.w_cont >= 0.0) || !std::isfinite(o.w_cont) || !(o.w_join >= 0.0) || !std::isfinite(o.w_join)) {
    throw std::invalid_argument("cost weights must be finite and >= 0");
  }
  if (o.max_level < 1 || o.max_level > 3) throw std::invalid_argument("max_level must be 1, 2 or 3");
  if (!(o.w_context >= 0.0) || !std::isfinite(o.w_context)) {
    throw std::invalid_argument("w_context must be finite and >= 0");
  }
}

void validate_viseme(const std::uint8_t* viseme, const GeneratorOptions& o) {
  if (!(o.w_context > 0.0)) return;
  if (!viseme) throw std::invalid_argument("generator: w_context > 0 needs a viseme table");
  for (int i = 0; i < kNumPhones; ++i) {
    if (viseme[i] >= kNumPhones) throw std::invalid_argument("viseme class out of range for phone " + std::to_string(i));
  }
}

void GeneratorJob::Validate() const {
  if (!index) throw std::invalid_argument("generator: no segment index");
  if (!phones || !bounds || n_phones == 0) throw std::invalid_argument("the phone sequence is empty");
  if (!substitute) throw std::invalid_argument("generator: no substitute table");
  check_bounds(bounds, n_phones);
  for (std::size_t i = 0; i < n_phones; ++i) {
    if (phones[i] >= kNumPhones) {
      throw std::invalid_argument("phone " + std::to_string(i) + " has an unknown id " + std::to_string(phones[i]));
    }
    const int q = substitute[phones[i]];
    if (q >= kNumPhones || !index->present(q)) {
      throw std::invalid_argument("phone " + std::to_string(i) + " (" + kPhoneNames[phones[i]] +
                                  ") has no entry in the database and no substitute");
    }
  }
  const GeneratorOptions& o = options;
  validate_options(o);
  validate_viseme(viseme, o);
  const double rate = index->db().rate;
  if (!(o.smooth_hz >= 0.0)) throw std::invalid_argument("smooth_hz must be >= 0");
  if (o.smooth_hz > 0.0) min_jerk_lambda(o.smooth_hz, rate);  // throws when out of range
  if (last_stage < 1 || last_stage > 3) throw std::invalid_argument("last_stage must be 1, 2 or 3");
  if (last_stage < 3) return;
  if (!out) throw std::invalid_argument("generator: no output buffer");
  if (out_frames != output_frames(bounds, n_phones, rate)) {
    throw std::invalid_argument("generator: output buffer has " + std::to_string(out_frames) + " frames, needs " +
                                std::to_string(output_frames(bounds, n_phones, rate)));
  }
}

void GeneratorJob::Run() const {
  Validate();
  const MotionDbView& db = index->db();
  const std::size_t N = n_phones, K = db.n_pcs;
  const GeneratorOptions& opt = options;
  Context cx{db, *index, bounds, opt.warp, K, std::vector<double>(K)};
  for (std::size_t c = 0; c < K; ++c) cx.inv_sd[c] = 1.0 / std::sqrt(std::max(1e-12, static_cast<double>(db.variance[c])));

  // 1-2. Units and the query cascade.
  std::vector<std::uint8_t> qids(N);
  for (std::size_t i = 0; i < N; ++i) qids[i] = substitute[phones[i]];
  const int L = static_cast<int>(std::min<std::size_t>(3, N));
  const int units = static_cast<int>(N) - L + 1;
  Builder bld{cx, opt, qids.data(), viseme, {}, {}, {}, {}, {}};
  bld.pieces.reserve(static_cast<std::size_t>(units) * 2 + 4);
  bld.cands.reserve(static_cast<std::size_t>(units) * static_cast<std::size_t>(opt.cap));
  bld.costs.reserve(bld.cands.capacity());
  std::uint8_t unit_codes[3];
  if (L == 1) {
    unit_codes[0] = kFlat;
  } else {
    unit_codes[0] = kRise;
    unit_codes[1] = L == 3 ? kFlat : kFall;
    unit_codes[2] = kFall;
  }
  for (int u = 0; u < units; ++u) bld.request(L, u, unit_codes, u);
  const std::vector<Piece>& pieces = bld.pieces;
  const std::size_t P = pieces.size();
  // The result tables (ranks: chosen candidate ranks per piece, empty after stage 1).
  auto fill_result = [&](const std::vector<std::int32_t>& rank_off, const std::vector<std::int32_t>& ranks) {
    if (!result) return;
    GeneratorResult& R = *result;
    R.phone_level.assign(N, -1);
    R.piece_first.resize(P);
    R.piece_len.resize(P);
    R.piece_unit.resize(P);
    R.piece_level.resize(P);
    R.piece_candidates.resize(P);
    R.chosen.resize(ranks.size());
    R.chosen_offsets.assign(rank_off.begin(), rank_off.end());
    for (std::size_t p = 0; p < P; ++p) {
      const Piece& pc = pieces[p];
      R.piece_first[p] = pc.first;
      R.piece_len[p] = pc.len;
      R.piece_unit[p] = pc.unit;
      R.piece_level[p] = pc.level;
      R.piece_candidates[p] = static_cast<std::int32_t>(pc.cand_count);
      for (std::int32_t s = rank_off[p]; s < rank_off[p + 1]; ++s) {
        R.chosen[static_cast<std::size_t>(s)] = bld.cands[pc.cand_begin + static_cast<std::size_t>(ranks[s])];
      }
      for (int j = 0; j < pc.len; ++j) {
        const int i = pc.first + j;
        const int own = L == 3 ? std::min(std::max(i - 1, 0), static_cast<int>(N) - 3) : 0;
        if (own == pc.unit) R.phone_level[i] = std::max<std::int8_t>(R.phone_level[i], static_cast<std::int8_t>(pc.level));
      }
    }
  };
  if (last_stage == 1) {
    fill_result(std::vector<std::int32_t>(P + 1, 0), {});
    return;
  }

  // 3. Selection: chosen[off[p]..off[p+1]) are candidate ranks within piece p.
  std::vector<std::int32_t> rank_off(P + 1, 0), ranks;
  ranks.reserve(P * static_cast<std::size_t>(opt.selection == kSelectKBest ? opt.k : 1));
  auto span_of = [&](const Piece& p, double& a, double& b) {
    a = bounds[p.first];
    b = bounds[p.first + p.len];
  };
  if (opt.selection == kSelectKBest) {
    for (std::size_t p = 0; p < P; ++p) {
      const std::size_t n = std::min<std::size_t>(static_cast<std::size_t>(opt.k), pieces[p].cand_count);
      for (std::size_t r = 0; r < n; ++r) ranks.push_back(static_cast<std::int32_t>(r));
      rank_off[p + 1] = static_cast<std::int32_t>(ranks.size());
    }
  } else if (opt.selection == kSelectOriginal) {
    std::vector<double> y(K), x(K);
    WarpMap prev;
    for (std::size_t p = 0; p < P; ++p) {
      const Piece& pc = pieces[p];
      std::size_t best = 0;
      if (p > 0) {
        const double t = bounds[pc.first + (pc.len >= 2 ? 1 : 0)];
        sample_normalised(cx, prev, t, y.data());
        std::int64_t best_cost = 0;
        const double scale = opt.w_cont / static_cast<double>(K);
        for (std::size_t r = 0; r < pc.cand_count; ++r) {
          const WarpMap w = make_map(cx, pc, bld.cands[pc.cand_begin + r]);
          sample_normalised(cx, w, t, x.data());
          double d2 = 0.0;
          for (std::size_t c = 0; c < K; ++c) d2 += (x[c] - y[c]) * (x[c] - y[c]);
          const std::int64_t total = bld.costs[pc.cand_begin + r] + quantise_cost(scale * d2);
          if (r == 0 || total < best_cost) {
            best_cost = total;
            best = r;
          }
        }
      }
      prev = make_map(cx, pc, bld.cands[pc.cand_begin + best]);
      ranks.push_back(static_cast<std::int32_t>(best));
      rank_off[p + 1] = static_cast<std::int32_t>(ranks.size());
    }
  } else {
    // Viterbi, one link at a time: samples of each candidate at the points it shares with
    // the previous piece (left) and the next (right), variance-normalised.
    const std::size_t D = kJoinPoints * K;
    std::vector<double> left, right_prev, right_cur, acc;
    std::vector<std::int64_t> cost_prev, cost_cur, pair;
    std::vector<std::int32_t> back(bld.cands.size(), 0);
    std::vector<double> tmp(K);
    std::vector<SamplePos> pos;
    const double scale = opt.w_join / static_cast<double>(D);
    auto join_times = [&](const Piece& a, const Piece& b, double* t) {
      double a0, a1, b0, b1;
      span_of(a, a0, a1);
      span_of(b, b0, b1);
      const double lo = std::max(a0, b0), hi = std::min(a1, b1);
      for (int j = 0; j < kJoinPoints; ++j) t[j] = lo + kJoinFrac[j] * (hi - lo);
    };
    for (std::size_t p = 0; p < P; ++p) {
      const Piece& pc = pieces[p];
      const std::size_t C = pc.cand_count;
      cost_cur.assign(bld.costs.begin() + static_cast<std::ptrdiff_t>(pc.cand_begin),
                      bld.costs.begin() + static_cast<std::ptrdiff_t>(pc.cand_begin + C));
      double tl[kJoinPoints], tr[kJoinPoints];
      const bool has_prev = p > 0, has_next = p + 1 < P;
      if (has_prev) join_times(pieces[p - 1], pc, tl);
      if (has_next) join_times(pc, pieces[p + 1], tr);
      left.assign(has_prev ? D * C : 0, 0.0);
      right_cur.assign(has_next ? C * D : 0, 0.0);
      // Two passes: every candidate's sample positions first, their rows prefetched (they lie
      // all over the database), then the samples (the same arithmetic as sample_normalised).
      pos.resize(C * 2 * kJoinPoints);
      const int nk = pc.len + 1;
      double xk[4];
      for (int j = 0; j < nk; ++j) xk[j] = bounds[pc.first + j];
      WarpBasis bl[kJoinPoints], br[kJoinPoints];  // shared by the candidates (same target knots)
      for (int j = 0; j < kJoinPoints; ++j) {
        bl[j] = WarpBasis(opt.warp, xk, nk, has_prev ? tl[j] : xk[0], -1);
        br[j] = WarpBasis(opt.warp, xk, nk, has_next ? tr[j] : xk[0], -1);
      }
      for (std::size_t r = 0; r < C; ++r) {
        const WarpMap w = make_map(cx, pc, bld.cands[pc.cand_begin + r]);
        SamplePos* pr = pos.data() + r * 2 * kJoinPoints;
        for (int j = 0; j < kJoinPoints; ++j) {
          if (has_prev) prefetch(cx, pr[j] = position_at(cx, w, bl[j].eval(opt.warp, w.y, w.m, nk)));
          if (has_next) prefetch(cx, pr[kJoinPoints + j] = position_at(cx, w, br[j].eval(opt.warp, w.y, w.m, nk)));
        }
      }
      for (std::size_t r = 0; r < C; ++r) {
        const SamplePos* pr = pos.data() + r * 2 * kJoinPoints;
        for (int j = 0; j < kJoinPoints; ++j) {
          if (has_prev) {
            gather(cx, pr[j], tmp.data());
            for (std::size_t c = 0; c < K; ++c) left[(j * K + c) * C + r] = tmp[c] * cx.inv_sd[c];  // transposed
          }
          if (has_next) {
            double* o = right_cur.data() + r * D + j * K;
            gather(cx, pr[kJoinPoints + j], o);
            for (std::size_t c = 0; c < K; ++c) o[c] *= cx.inv_sd[c];
          }
        }
      }
      if (has_prev) {
        const std::size_t Ca = pieces[p - 1].cand_count;
        pair.resize(Ca * C);
        acc.resize(C);
        join_costs(right_prev.data(), Ca, left.data(), C, D, scale, pair.data(), acc.data());
        std::vector<std::int64_t> Dcur(C);
        viterbi_step(cost_prev.data(), Ca, pair.data(), cost_cur.data(), C, Dcur.data(),
                     back.data() + pc.cand_begin);
        cost_cur.swap(Dcur);
      }
      cost_prev.swap(cost_cur);
      right_prev.swap(right_cur);
    }
    std::vector<std::int32_t> choice(P);
    std::size_t arg = 0;
    for (std::size_t r = 1; r < pieces[P - 1].cand_count; ++r) {
      if (cost_prev[r] < cost_prev[arg]) arg = r;
    }
    for (std::size_t p = P; p-- > 0;) {
      choice[p] = static_cast<std::int32_t>(arg);
      arg = static_cast<std::size_t>(back[pieces[p].cand_begin + arg]);
    }
    for (std::size_t p = 0; p < P; ++p) {
      ranks.push_back(choice[p]);
      rank_off[p + 1] = static_cast<std::int32_t>(ranks.size());
    }
  }

  if (last_stage == 2) {
    fill_result(rank_off, ranks);
    return;
  }

  // 4-5. Warp and blend.
  Blender blend(bounds, N, db.rate, K);
  std::vector<double> seg;
  std::vector<WarpMap> maps;
  for (std::size_t p = 0; p < P; ++p) {
    const Piece& pc = pieces[p];
    const std::size_t f0 = blend.lo(static_cast<std::size_t>(pc.first));
    const std::size_t f1 = blend.lo(static_cast<std::size_t>(pc.first + pc.len));
    seg.assign((f1 - f0) * K, 0.0);
    const std::int32_t n_sel = rank_off[p + 1] - rank_off[p];
    // The source rows of the selections are prefetched first (kbest reads k segments from all
    // over the database for every frame).
    auto prefetch_rows = [&](std::int32_t s) {
      const auto e = bld.cands[pc.cand_begin + static_cast<std::size_t>(ranks[s])];
      const auto q = static_cast<std::size_t>(db.seg_first[e]);
      const auto sent = static_cast<std::size_t>(index->sentence_of_phone(q));
      const float* base = db.pcs + static_cast<std::size_t>(db.offsets[sent]) * K;
      const std::int64_t rows = db.offsets[sent + 1] - db.offsets[sent];
      const auto r0 = std::clamp<std::int64_t>(static_cast<std::int64_t>(db.phone_start[q] * db.rate), 0, rows - 1);
      const auto r1 = std::clamp<std::int64_t>(
          static_cast<std::int64_t>(db.phone_end[q + static_cast<std::size_t>(pc.len) - 1] * db.rate) + 2, 0, rows);
      const char* c0 = reinterpret_cast<const char*>(base + static_cast<std::size_t>(r0) * K);
      const char* c1 = reinterpret_cast<const char*>(base + static_cast<std::size_t>(r1) * K);
      for (; c0 < c1; c0 += 64) __builtin_prefetch(c0);
    };
    for (std::int32_t s = rank_off[p]; s < rank_off[p + 1]; ++s) prefetch_rows(s);
    maps.clear();
    for (std::int32_t s = rank_off[p]; s < rank_off[p + 1]; ++s) {
      maps.push_back(make_map(cx, pc, bld.cands[pc.cand_begin + static_cast<std::size_t>(ranks[s])]));
    }
    const int nk = pc.len + 1;
    for (int j = 0; j < pc.len; ++j) {
      const std::size_t a = blend.lo(static_cast<std::size_t>(pc.first + j));
      const std::size_t b = blend.lo(static_cast<std::size_t>(pc.first + j + 1));
      for (std::size_t f = a; f < b; ++f) {
        // sample() for every selection and their sum, in selection order: the same arithmetic
        // (the basis shared, no FMA contraction on the x86-64 baseline).
        const WarpBasis wb(cx.warp, maps[0].x, nk, blend.frame_time(f), j);
        double* o = seg.data() + (f - f0) * K;
        for (const WarpMap& w : maps) {
          double r = wb.eval(cx.warp, w.y, w.m, nk) * db.rate;
          const double last = static_cast<double>(w.rows - 1);
          if (!(r > 0.0)) r = 0.0;
          if (r > last) r = last;
          std::int64_t i0 = static_cast<std::int64_t>(r);
          if (i0 > w.rows - 2) i0 = std::max<std::int64_t>(w.rows - 2, 0);
          const double frac = r - static_cast<double>(i0);
          const std::int64_t i1 = std::min<std::int64_t>(i0 + 1, w.rows - 1);
          const float* ra = w.base + static_cast<std::size_t>(i0) * K;
          const float* rb = w.base + static_cast<std::size_t>(i1) * K;
          for (std::size_t c = 0; c < K; ++c) {
            const double x0 = ra[c];
            o[c] += x0 + frac * (static_cast<double>(rb[c]) - x0);
          }
        }
      }
    }
    if (n_sel > 1) {
      const double inv = 1.0 / static_cast<double>(n_sel);
      for (double& v : seg) v *= inv;
    }
    blend.add(static_cast<std::size_t>(pc.first), static_cast<std::size_t>(pc.len), pc.codes, seg.data());
  }
  std::vector<double> res(blend.frames() * K);
  blend.finish(res.data());

  // 6. Smoothing.
  if (opt.smooth_hz > 0.0) {
    min_jerk_smooth(res.data(), blend.frames(), K, min_jerk_lambda(opt.smooth_hz, db.rate), res.data());
  }
  for (std::size_t i = 0; i < res.size(); ++i) out[i] = static_cast<float>(res[i]);

  fill_result(rank_off, ranks);
}

}  // namespace thinkhead
