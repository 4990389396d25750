// Internal: the generator's pipeline in steps, shared by GeneratorJob (generator.cpp, every
// phone at once) and GeneratorStream (stream.cpp, phone by phone), so that both compute every
// value with the same code and their frames are equal by construction. The steps (see
// generator.h for the algorithm): the query cascade of a unit into pieces and candidates, the
// warp map of a candidate, sampling, the greedy step, the dp (Viterbi) link and back-trace,
// the blend of a piece's phone. What differs is only the order in which job and stream call
// them and what they keep.
//
// Bounds are passed to each step as a pointer (the stream's grow as phones arrive); every
// index into them is checked by the callers' validation, not here.
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "detail/frames.h"
#include "detail/warp_basis.h"
#include "generator.h"
#include "segment_index.h"
#include "warp_blend.h"

namespace thinkhead::detail {

constexpr int kJoinPoints = 3;
constexpr double kJoinFrac[kJoinPoints] = {1.0 / 6.0, 0.5, 5.0 / 6.0};

// What every step reads: the database, its index, the options, 1 / sd of each PC.
struct Context {
  Context(const SegmentIndex& index, const GeneratorOptions& options, const std::uint8_t* restriction = nullptr);
  const SegmentIndex& index;
  const MotionDbView& db;
  GeneratorOptions options;
  const std::uint8_t* restriction;  // (N,) RestrictFlag per phone (GeneratorJob), or null
  std::size_t K;
  double rate;
  std::vector<double> inv_sd;  // (K,)
};

// Throws std::invalid_argument unless phone `i` (id `phone`) is a canonical id whose query id
// (substitute[phone]) the index holds.
void check_phone(const SegmentIndex& index, const std::uint8_t* substitute, std::uint8_t phone, std::size_t i);
// Throws unless `viseme` is empty or of kNumPhones values and `distance` empty or of
// kNumPhones^2, and, when the context cost is on (w_context or w_context2 > 0), the table
// context_cost names is given: viseme of kNumPhones class ids < kNumPhones, or distance of
// finite values in 0..1.
void check_context(Span<const std::uint8_t> viseme, Span<const float> distance, const GeneratorOptions& options);
// Throws unless every class of `viseme` (kNumPhones values) is < kNumPhones.
void check_viseme_classes(Span<const std::uint8_t> viseme);
inline bool context_on(const GeneratorOptions& o) { return o.w_context > 0.0 || o.w_context2 > 0.0; }
// The context cost's phone-pair table (ContextTerm.table, kNumPhones^2 floats) into `out`:
// viseme, 1 where the classes differ (0 on the same class); graded, `distance` as it is.
// Inputs checked by check_context; nothing is written when the cost is off.
void context_table(Span<const std::uint8_t> viseme, Span<const float> distance, const GeneratorOptions& options,
                   float* out);

// -- units and the query cascade ---------------------------------------------------------------

// A piece: `len` phones from `first` looked up together (a unit, or a part of a split unit),
// one window code per phone, its candidates [cand_begin, cand_begin + cand_count) in the
// caller's CandidateStore (global indices: the stream drops old ones).
struct Piece {
  int first = 0, len = 0, unit = 0, level = 0;
  std::uint8_t codes[3] = {};
  std::size_t cand_begin = 0, cand_count = 0;
};

// Candidates of the pieces, best first per piece, with their quantised target costs.
struct CandidateStore {
  std::vector<std::int32_t> entries;
  std::vector<std::int64_t> costs;
  std::size_t base = 0;  // global index of entries[0]
  // Scratch of the cascade and the ranking.
  std::vector<std::int32_t> exact, restricted;
  std::vector<std::pair<std::int64_t, std::int32_t>> scratch;

  const std::int32_t* entries_of(const Piece& p) const { return entries.data() + (p.cand_begin - base); }
  const std::int64_t* costs_of(const Piece& p) const { return costs.data() + (p.cand_begin - base); }
  std::size_t end() const { return base + entries.size(); }
  // Drops the candidates before global index `keep`.
  void drop_before(std::size_t keep);
};

// The window codes of a unit of L phones: RISE FLAT FALL, RISE FALL, or FLAT.
void unit_codes(int L, std::uint8_t* codes);

// The ContextTerm of a piece of `len` phones starting at `first` of the phones `nb` (the query
// ids for the viseme table, the phones themselves for the graded one: generator.cpp), in the
// unit whose phones end before `unit_end`: the target's neighbours at distance 1 and 2 (SIL
// before the utterance; on the right -1, not counted, at or beyond unit_end); no term (table
// null) when the cost is off, the piece is a triphone or there is no table.
inline ContextTerm piece_context(const GeneratorOptions& o, const float* table, const std::uint8_t* nb, int first,
                                 int len, int unit_end) {
  ContextTerm c;
  if (!context_on(o) || !table || len >= 3) return c;
  c.table = table;
  c.weight = o.w_context;
  c.weight2 = o.w_context2;
  c.left = first > 0 ? nb[first - 1] : 0;
  c.left2 = first > 1 ? nb[first - 2] : 0;
  c.right = first + len < unit_end ? nb[first + len] : -1;
  c.right2 = first + len + 1 < unit_end ? nb[first + len + 1] : -1;
  return c;
}

// Whether the span of `level` phones from `first` may be looked up under `restriction`
// (RestrictFlag per phone, or null: always): no kCutAfter inside it, and for a triphone no
// kNoTriphone on its centre.
inline bool span_allowed(const std::uint8_t* restriction, int level, int first) {
  if (!restriction) return true;
  for (int j = 0; j + 1 < level; ++j) {
    if (restriction[first + j] & kCutAfter) return false;
  }
  return level < 3 || !(restriction[first + 1] & kNoTriphone);
}

// The entries of `all` that a piece of `len` phones from `first` keeps under `restriction`
// (kUnmatchedLeft on its first phone, kUnmatchedRight on its last): those with the most
// source neighbours, on the flagged sides, in another viseme class than the target's (query
// ids `qids` of N phones; SIL beyond the utterance), written to `out`; `all` itself when no
// flag applies or no entry differs on any flagged side.
inline EntrySpan restrict_entries(const SegmentIndex& index, const std::uint8_t* restriction,
                                  const std::uint8_t* viseme, const std::uint8_t* qids, int N, int len, int first,
                                  EntrySpan all, std::vector<std::int32_t>& out) {
  if (!restriction || !viseme) return all;
  const bool left = restriction[first] & kUnmatchedLeft, right = restriction[first + len - 1] & kUnmatchedRight;
  if (!left && !right) return all;
  const int lc = left ? viseme[first > 0 ? qids[first - 1] : 0] : -1;
  const int rc = right ? viseme[first + len < N ? qids[first + len] : 0] : -1;
  int most = 0;
  for (std::size_t i = 0; i < all.size; ++i)
    most = std::max(most, index.viseme_mismatches(all.data[i], viseme, lc, rc));
  if (most == 0) return all;
  out.clear();
  for (std::size_t i = 0; i < all.size; ++i) {
    if (index.viseme_mismatches(all.data[i], viseme, lc, rc) == most) out.push_back(all.data[i]);
  }
  return EntrySpan{out.data(), out.size()};
}

// The query cascade of one span: the `level` phones starting at `first` are looked up by
// their query ids; entries whose onset-duration vector is within exact_tol of the target's
// form the pool if there are any, else all entries do; found(level, first, codes, level_code,
// pool, tv) then gets the pool and the target vector tv. A span the index lacks (or longer
// than max_level) splits in two (a triphone into two diphones whose windows fall then rise,
// a diphone into monophones), down to a phone the index lacks, which throws. With a
// `restriction` (N: the utterance's phones), a span it forbids (span_allowed) splits as if
// absent, and restrict_entries (into `restricted`) narrows the entries of the others.
template <class Found>
void query_cascade(const SegmentIndex& index, const std::uint8_t* qids, const double* bounds, double exact_tol,
                   int max_level, int level, int first, const std::uint8_t* codes, std::vector<std::int32_t>& exact,
                   Found&& found, const std::uint8_t* restriction = nullptr, const std::uint8_t* viseme = nullptr,
                   int N = 0, std::vector<std::int32_t>* restricted = nullptr) {
  EntrySpan all = level <= max_level && span_allowed(restriction, level, first) ? index.lookup(level, qids + first)
                                                                                : EntrySpan{nullptr, 0};
  if (all.size > 0 && restricted)
    all = restrict_entries(index, restriction, viseme, qids, N, level, first, all, *restricted);
  if (all.size > 0) {
    double tv[3];
    for (int j = 1; j < level; ++j) tv[j - 1] = bounds[first + j] - bounds[first];
    tv[level - 1] = bounds[first + level] - bounds[first];
    exact.clear();
    const std::size_t n_exact = index.within(level, all, tv, exact_tol, exact);
    const EntrySpan pool = n_exact ? EntrySpan{exact.data(), exact.size()} : all;
    found(level, first, codes, 2 * (3 - level) + (n_exact ? 0 : 1), pool, tv);
    return;
  }
  if (level == 3) {
    const std::uint8_t left[2] = {codes[0], kFall}, right[2] = {kRise, codes[2]};
    query_cascade(index, qids, bounds, exact_tol, max_level, 2, first, left, exact, found, restriction, viseme, N,
                  restricted);
    query_cascade(index, qids, bounds, exact_tol, max_level, 2, first + 1, right, exact, found, restriction, viseme, N,
                  restricted);
  } else if (level == 2) {
    query_cascade(index, qids, bounds, exact_tol, max_level, 1, first, codes, exact, found, restriction, viseme, N,
                  restricted);
    query_cascade(index, qids, bounds, exact_tol, max_level, 1, first + 1, codes + 1, exact, found, restriction, viseme,
                  N, restricted);
  } else {
    throw std::invalid_argument(std::string("the database has no entry for phone ") + phone_name(qids[first]));
  }
}

// The pieces of unit `unit` (its `level` phones from `first`, window codes `codes`): each
// piece's `cap` best candidates (target cost plus the context term: `table` from context_table
// or null, `nb` the phones its neighbours are read from, see piece_context) are appended to
// `store`, then on_piece(const Piece&) is called, in the order of the phones. `viseme` (the query
// phones' classes) and N (the utterance's phones) are read only under cx.restriction.
template <class OnPiece>
void query_unit(const Context& cx, const std::uint8_t* qids, const double* bounds, const float* table,
                const std::uint8_t* nb, int level, int first, const std::uint8_t* codes, int unit,
                CandidateStore& store, OnPiece&& on_piece, const std::uint8_t* viseme = nullptr, int N = 0) {
  const GeneratorOptions& o = cx.options;
  // A split unit's middle phone is a piece of both its halves (the same phones, pool, target
  // vector and context term: the unit's): its second search is the first's copy.
  int prev_lev = 0, prev_fst = -1, prev_code = -1;
  std::size_t prev_begin = 0, prev_count = 0;
  query_cascade(
      cx.index, qids, bounds, o.exact_tol, o.max_level, level, first, codes, store.exact,
      [&](int lev, int fst, const std::uint8_t* cds, int level_code, EntrySpan pool, const double* tv) {
        Piece p;
        p.first = fst;
        p.len = lev;
        p.unit = unit;
        p.level = level_code;
        for (int j = 0; j < lev; ++j) p.codes[j] = cds[j];
        p.cand_begin = store.end();
        if (lev == prev_lev && fst == prev_fst && level_code == prev_code) {
          const std::size_t from = prev_begin - store.base;
          store.entries.reserve(store.entries.size() + prev_count);
          store.costs.reserve(store.costs.size() + prev_count);
          for (std::size_t r = 0; r < prev_count; ++r) {
            store.entries.push_back(store.entries[from + r]);
            store.costs.push_back(store.costs[from + r]);
          }
          p.cand_count = prev_count;
        } else {
          const ContextTerm ctx = piece_context(o, table, nb, fst, lev, first + level);
          p.cand_count = cx.index.nearest(lev, pool, tv, o.tau, static_cast<std::size_t>(o.cap), store.entries,
                                          store.costs, store.scratch, &ctx);
        }
        prev_lev = lev;
        prev_fst = fst;
        prev_code = level_code;
        prev_begin = p.cand_begin;
        prev_count = p.cand_count;
        on_piece(static_cast<const Piece&>(p));
      },
      cx.restriction, viseme, N, cx.restriction ? &store.restricted : nullptr);
}

// -- warp maps and sampling --------------------------------------------------------------------

// One candidate segment mapped onto a piece's target span.
struct WarpMap {
  int n = 0;  // knots
  double x[4], y[4], m[4];
  const float* base = nullptr;  // first 300 Hz row of its sentence
  std::int64_t rows = 0;
};

inline WarpMap make_map(const Context& cx, const double* bounds, const Piece& p, std::int32_t entry) {
  WarpMap w;
  const auto f = static_cast<std::size_t>(cx.db.seg_first[entry]);
  w.n = p.len + 1;
  for (int j = 0; j <= p.len; ++j) w.x[j] = bounds[p.first + j];
  for (int j = 0; j < p.len; ++j) w.y[j] = cx.db.phone_start[f + static_cast<std::size_t>(j)];
  w.y[p.len] = cx.db.phone_end[f + static_cast<std::size_t>(p.len) - 1];
  if (cx.options.warp == Warp::kC1) fc_slopes(w.x, w.y, w.n, w.m);
  const auto s = static_cast<std::size_t>(cx.index.sentence_of_phone(f));
  w.base = cx.db.pcs + static_cast<std::size_t>(cx.db.offsets[s]) * cx.K;
  w.rows = cx.db.offsets[s + 1] - cx.db.offsets[s];
  return w;
}

// Where a segment is sampled: rows a and b of its sentence, weight frac.
struct SamplePos {
  const float* a;
  const float* b;
  double frac;
};

// The position of source time s (clamped into the segment's sentence).
inline SamplePos position_at(const Context& cx, const WarpMap& w, double s) {
  const RowPos r = row_position(s, cx.rate, w.rows);
  return {w.base + static_cast<std::size_t>(r.i0) * cx.K, w.base + static_cast<std::size_t>(r.i1) * cx.K, r.frac};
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
  gather(cx, position_at(cx, w, warp_at(cx.options.warp, w.x, w.y, w.m, w.n, t, k)), out);
}

inline void sample_normalised(const Context& cx, const WarpMap& w, double t, double* out) {
  sample(cx, w, t, -1, out);
  for (std::size_t c = 0; c < cx.K; ++c) out[c] *= cx.inv_sd[c];
}

// -- selection -----------------------------------------------------------------------------------

// original (greedy): the rank of piece pc's candidate of lowest target cost + w_cont x (mean
// over PCs of the variance-normalised squared difference between the candidate and the
// previous piece's chosen map `prev` at the first frame of pc's second phone; its first, for
// a monophone); rank 0 without a previous piece (prev null). `scratch`: 2 K doubles.
std::size_t greedy_step(const Context& cx, const double* bounds, const WarpMap* prev, const Piece& pc,
                        const std::int32_t* cands, const std::int64_t* costs, double* scratch);

// dp: the join times of consecutive pieces a, b: 1/6, 1/2, 5/6 of their shared target interval.
void join_times(const double* bounds, const Piece& a, const Piece& b, double* t);

struct JoinScratch {
  std::vector<SamplePos> pos;
  std::vector<double> tmp, acc;
  std::vector<std::int64_t> pair;
};

// dp: variance-normalised samples of every candidate of pc at the join times `tl` (shared
// with the previous piece; written transposed, (kJoinPoints K) x C, to `left`) and `tr`
// (shared with the next; C x (kJoinPoints K), to `right`); either pair may be null. Two
// passes: every sample position first, its rows prefetched (the candidates lie all over the
// database), then the samples; the warp basis at each time is shared by the candidates.
void join_samples(const Context& cx, const double* bounds, const Piece& pc, const std::int32_t* cands, const double* tl,
                  double* left, const double* tr, double* right, JoinScratch& js);

// dp: one Viterbi link from a piece of Ca candidates (accumulated costs prev_cost, samples
// right_prev from join_samples) to the next of C (samples left, target costs unary):
// cost[b] = unary[b] + min_a (prev_cost[a] + w_join join(a, b)), back[b] = the lowest such a.
void dp_link(const Context& cx, const std::int64_t* prev_cost, const double* right_prev, std::size_t Ca,
             const double* left, const std::int64_t* unary, std::size_t C, std::int64_t* cost, std::int32_t* back,
             JoinScratch& js);

// dp: the candidate of lowest accumulated cost (the first on ties).
inline std::size_t argmin_cost(const std::int64_t* cost, std::size_t n) {
  std::size_t arg = 0;
  for (std::size_t r = 1; r < n; ++r) {
    if (cost[r] < cost[arg]) arg = r;
  }
  return arg;
}

// dp back-trace from candidate r of piece `last` down to piece `stop`: choose(s, rank) for
// s = last, last - 1, ..., stop, following back_of(s, rank) from each piece to the one before.
template <class BackOf, class Choose>
void trace_back(std::size_t last, std::size_t stop, std::size_t r, BackOf&& back_of, Choose&& choose) {
  for (std::size_t s = last + 1; s-- > stop;) {
    choose(s, r);
    if (s > stop) r = static_cast<std::size_t>(back_of(s, r));
  }
}

// -- blend ---------------------------------------------------------------------------------------

// Scratch of blend_phones: each map's two source rows and weight at the current frame, and
// the maps' knots and row limits as arrays.
struct BlendScratch {
  std::vector<const float*> a, b, base;
  std::vector<double> frac, y, m, last;
  std::vector<float> ff, gg;  // each map's frac as a float, and 1 - it
  std::vector<std::int64_t> i0max, i1max, base_addr;
  std::vector<std::int32_t> i0max32, i1max32;
};

// Adds phones j0..j1-1 of piece pc to the blend: phone j's frames are [lo[j - j0],
// lo[j - j0 + 1]) of the utterance starting at bounds[0], its window codes[j - j0] (after the
// edge rule). Each frame's mean of the maps' samples (the warp basis of a frame shared by the
// maps: the fused kbest warp and blend), weighted by the window, is added to acc (K a row) and
// the weight to wsum, both indexed from frame `base`; frames of weight 0 add nothing.
// The generator's hottest loop: per frame, every map's source rows are found first, then the
// mean is summed a block of PCs at a time in registers (in map order; each sample's
// interpolation and the sum over the maps in float32, as the rows are stored, the mean, weight
// and accumulation in double: within about 1e-7 of the PCs' range of sample()'s double, see
// blend_kernel.inc; a frame of one map in sample()'s double) and added once; an AVX2 + FMA build of the same code (its
// multiply-adds fused: the last bits differ from the baseline build's) runs where the CPU has both (pipeline.cpp).
// `cos_u` (optional, indexed from frame `base` like acc): each frame's window_cos of its place in its phone
// (window_cosines), shared by the pieces that cover the frame; without it each is computed here (the same values).
void blend_phones(const Context& cx, const double* bounds, const Piece& pc, const WarpMap* maps, std::size_t n_maps,
                  int j0, int j1, const int* codes, const std::size_t* lo, double* acc, double* wsum, std::size_t base,
                  BlendScratch& scratch, const double* cos_u = nullptr);

// -- joins of spliced monophones ------------------------------------------------------------------

// Whether pieces a, b (consecutive in the cascade's order) are the two monophones of one split
// diphone: nothing overlaps where they meet, at bounds[a.first + 1] (GeneratorOptions.join_mode).
inline bool mono_join(const Piece& a, const Piece& b) {
  return a.len == 1 && b.len == 1 && a.unit == b.unit && b.first == a.first + 1;
}

// The join correction of the monophone pair (a, b) (mono_join; their maps ma[na], mb[nb]) on one
// side of their boundary: a's phone (a_side) or b's, its frames [f0, f1) from frame `base` of
// acc, window `code` (after the edge rule) of that side's piece. Only frames within
// join_s (at most half the phone) of the boundary change:
//   join_mode 1 (offset): d = (b's mean - a's mean) at the boundary; a's side gets
//     + W r d / 2, b's - W r d / 2 (W the piece's window, r a raised cosine, 1 at the boundary,
//     0 join_s away);
//   join_mode 2 (crossfade): a and b extended beyond their phone by their source sentence's
//     neighbouring rows (the warp continued with its edge phone's secant slope), weight
//     c(t) of a (a raised cosine from 1 to 0 across the zone) and 1 - c of b; the side already
//     holds W x its own piece, so W (1 - c) (b - a) is added on a's side, W c (a - b) on b's.
// Nothing happens for join_mode 0 or join_s 0. `tmp`: 4 K doubles. `step` (optional, 2 K
// doubles): join_mode 1's two means at the boundary, computed into it (step_known false) or
// read from it (true: the other side's call of the same pair computed them, the same values).
// `cos_u` (optional, as blend_phones'): the frames' window cosines (the same values).
void join_correction(const Context& cx, const double* bounds, const Piece& a, const WarpMap* ma, std::size_t na,
                     const WarpMap* mb, std::size_t nb, bool a_side, int code, std::size_t f0, std::size_t f1,
                     double* acc, std::size_t base, double* tmp, double* step = nullptr, bool step_known = false,
                     const double* cos_u = nullptr);

// window_cos of every frame f in [lo[0], lo[n]) of phones 0..n-1 (lo: their first frames, the
// phones' bounds from bounds[0]; the utterance starts at t0) into out[f - lo[0]]: the frame's
// place u in its phone, as blend_phones computes it.
inline void window_cosines(const double* bounds, std::size_t n, const std::size_t* lo, double t0, double rate,
                           double* out) {
  for (std::size_t i = 0; i < n; ++i) {
    const double b0 = bounds[i], inv = 1.0 / (bounds[i + 1] - bounds[i]);
    for (std::size_t f = lo[i]; f < lo[i + 1]; ++f) out[f - lo[0]] = window_cos((frame_time(t0, f, rate) - b0) * inv);
  }
}

}  // namespace thinkhead::detail
