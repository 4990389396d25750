#include "generator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "detail/frames.h"
#include "detail/pipeline.h"
#include "warp_blend.h"

namespace thinkhead {

namespace {

const char* const kPhoneNames[kNumPhones] = {"SIL", "AA", "AE", "AH", "AO", "AW", "AY", "B",  "CH", "D",
                                             "DH",  "EH", "ER", "EY", "F",  "G",  "HH", "IH", "IY", "JH",
                                             "K",   "L",  "M",  "N",  "NG", "OW", "OY", "P",  "R",  "S",
                                             "SH",  "T",  "TH", "UH", "UW", "V",  "W",  "Y",  "Z",  "ZH"};

}  // namespace

const char* phone_name(int id) { return (id >= 0 && id < kNumPhones) ? kPhoneNames[id] : "?"; }

void GeneratorJob::Validate() const {
  if (!index) throw std::invalid_argument("generator: no segment index");
  const std::size_t N = phones.size();
  if (N == 0) throw std::invalid_argument("the phone sequence is empty");
  if (bounds.size() != N + 1) {
    throw std::invalid_argument("generator: bounds must have " + std::to_string(N + 1) + " values (N + 1), got " +
                                std::to_string(bounds.size()));
  }
  check_bounds(bounds.data(), N);
  if (substitute.size() != kNumPhones) {
    throw std::invalid_argument("generator: substitute must have " + std::to_string(kNumPhones) + " values, got " +
                                std::to_string(substitute.size()));
  }
  for (std::size_t i = 0; i < N; ++i) detail::check_phone(*index, substitute.data(), phones[i], i);
  const double rate = index->db().rate;
  options.Validate(rate);
  detail::check_context(viseme, distance, options);
  if (!restriction.empty()) {
    if (restriction.size() != N) {
      throw std::invalid_argument("generator: restriction must have " + std::to_string(N) + " values (N), got " +
                                  std::to_string(restriction.size()));
    }
    for (std::size_t i = 0; i < N; ++i) {
      if (restriction[i] > kRestrictAll) {
        throw std::invalid_argument("generator: restriction of phone " + std::to_string(i) + " is " +
                                    std::to_string(restriction[i]) + ", expected flags 0.." +
                                    std::to_string(kRestrictAll));
      }
      if ((restriction[i] & (kUnmatchedLeft | kUnmatchedRight)) && viseme.size() != kNumPhones) {
        throw std::invalid_argument("generator: an unmatched-side restriction needs a viseme table");
      }
    }
    if (viseme.size() == kNumPhones) detail::check_viseme_classes(viseme);
  }
  if (last_stage < 1 || last_stage > 3) throw std::invalid_argument("last_stage must be 1, 2 or 3");
  if (last_stage < 3) return;
  const std::size_t need = output_frames(bounds.data(), N, rate) * index->db().n_pcs;
  if (out.size() != need) {
    throw std::invalid_argument("generator: the output needs " + std::to_string(need) + " floats (frames x PCs), got " +
                                std::to_string(out.size()));
  }
}

void GeneratorJob::Run() const {
  Validate();
  const detail::Context cx(*index, options, restriction.empty() ? nullptr : restriction.data());
  const GeneratorOptions& opt = cx.options;
  const std::size_t N = phones.size(), K = cx.K;
  const double* b = bounds.data();
  using detail::Piece;

  // 1-2. Units and the query cascade.
  std::vector<std::uint8_t> qids(N);
  for (std::size_t i = 0; i < N; ++i) qids[i] = substitute[phones[i]];
  const int L = static_cast<int>(std::min<std::size_t>(3, N));
  const int units = static_cast<int>(N) - L + 1;
  detail::CandidateStore store;
  std::vector<Piece> pieces;
  pieces.reserve(static_cast<std::size_t>(units) * 2 + 4);
  store.entries.reserve(static_cast<std::size_t>(units) * static_cast<std::size_t>(opt.cap));
  store.costs.reserve(store.entries.capacity());
  std::uint8_t codes[3];
  detail::unit_codes(L, codes);
  // The context cost's table; its neighbours: query ids (viseme) or the phones (graded).
  float table[kNumPhones * kNumPhones];
  detail::context_table(viseme, distance, opt, table);
  const float* tab = detail::context_on(opt) ? table : nullptr;
  const std::uint8_t* nb = opt.context_cost == ContextCost::kGraded ? phones.data() : qids.data();
  for (int u = 0; u < units; ++u) {
    detail::query_unit(
        cx, qids.data(), b, tab, nb, L, u, codes, u, store, [&](const Piece& p) { pieces.push_back(p); },
        viseme.empty() ? nullptr : viseme.data(), static_cast<int>(N));
  }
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
        R.chosen[static_cast<std::size_t>(s)] = store.entries_of(pc)[ranks[s]];
      }
      for (int j = 0; j < pc.len; ++j) {
        const int i = pc.first + j;
        const int own = L == 3 ? std::min(std::max(i - 1, 0), static_cast<int>(N) - 3) : 0;
        if (own == pc.unit)
          R.phone_level[i] = std::max<std::int8_t>(R.phone_level[i], static_cast<std::int8_t>(pc.level));
      }
    }
  };
  if (last_stage == 1) {
    fill_result(std::vector<std::int32_t>(P + 1, 0), {});
    return;
  }

  // 3. Selection: ranks[off[p]..off[p+1]) are candidate ranks within piece p.
  std::vector<std::int32_t> rank_off(P + 1, 0), ranks;
  ranks.reserve(P * static_cast<std::size_t>(opt.selection == Selection::kKBest ? opt.k : 1));
  if (opt.selection == Selection::kKBest) {
    for (std::size_t p = 0; p < P; ++p) {
      const std::size_t n = std::min<std::size_t>(static_cast<std::size_t>(opt.k), pieces[p].cand_count);
      for (std::size_t r = 0; r < n; ++r) ranks.push_back(static_cast<std::int32_t>(r));
      rank_off[p + 1] = static_cast<std::int32_t>(ranks.size());
    }
  } else if (opt.selection == Selection::kOriginal) {
    std::vector<double> scratch(2 * K);
    detail::WarpMap prev;
    for (std::size_t p = 0; p < P; ++p) {
      const Piece& pc = pieces[p];
      const std::size_t best = detail::greedy_step(cx, b, p > 0 ? &prev : nullptr, pc, store.entries_of(pc),
                                                   store.costs_of(pc), scratch.data());
      prev = detail::make_map(cx, b, pc, store.entries_of(pc)[best]);
      ranks.push_back(static_cast<std::int32_t>(best));
      rank_off[p + 1] = static_cast<std::int32_t>(ranks.size());
    }
  } else {
    // Viterbi, one link at a time; each piece's samples at the points it shares with the
    // previous piece (left) and the next (right) in one pass over its candidates.
    const std::size_t D = detail::kJoinPoints * K;
    std::vector<double> left, right_prev, right_cur;
    std::vector<std::int64_t> cost_prev, cost_cur;
    std::vector<std::int32_t> back(store.entries.size(), 0);
    detail::JoinScratch js;
    for (std::size_t p = 0; p < P; ++p) {
      const Piece& pc = pieces[p];
      const std::size_t C = pc.cand_count;
      double tl[detail::kJoinPoints], tr[detail::kJoinPoints];
      const bool has_prev = p > 0, has_next = p + 1 < P;
      if (has_prev) detail::join_times(b, pieces[p - 1], pc, tl);
      if (has_next) detail::join_times(b, pc, pieces[p + 1], tr);
      left.resize(has_prev ? D * C : 0);
      right_cur.resize(has_next ? C * D : 0);
      detail::join_samples(cx, b, pc, store.entries_of(pc), has_prev ? tl : nullptr, left.data(),
                           has_next ? tr : nullptr, right_cur.data(), js);
      const std::int64_t* unary = store.costs_of(pc);
      cost_cur.resize(C);
      if (has_prev) {
        detail::dp_link(cx, cost_prev.data(), right_prev.data(), pieces[p - 1].cand_count, left.data(), unary, C,
                        cost_cur.data(), back.data() + pc.cand_begin, js);
      } else {
        std::copy(unary, unary + C, cost_cur.begin());
      }
      cost_prev.swap(cost_cur);
      right_prev.swap(right_cur);
    }
    std::vector<std::int32_t> choice(P);
    detail::trace_back(
        P - 1, 0, detail::argmin_cost(cost_prev.data(), pieces[P - 1].cand_count),
        [&](std::size_t s, std::size_t r) { return back[pieces[s].cand_begin + r]; },
        [&](std::size_t s, std::size_t r) { choice[s] = static_cast<std::int32_t>(r); });
    for (std::size_t p = 0; p < P; ++p) {
      ranks.push_back(choice[p]);
      rank_off[p + 1] = static_cast<std::int32_t>(ranks.size());
    }
  }

  if (last_stage == 2) {
    fill_result(rank_off, ranks);
    return;
  }

  // 4-5. Warp and blend, one phone of a piece at a time.
  const double rate = cx.rate;
  const std::size_t F = out.size() / K;
  std::vector<std::size_t> lo(N + 1);
  lo[0] = 0;
  lo[N] = F;
  for (std::size_t i = 1; i < N; ++i) lo[i] = std::min(F, detail::first_frame(b[i], b[0], rate));
  std::vector<double> acc(F * K, 0.0), wsum(F, 0.0), cos_u(F);
  detail::window_cosines(b, N, lo.data(), b[0], rate, cos_u.data());
  detail::BlendScratch seg;
  // The maps of the previous, this and (for a join) the next piece: each piece's maps are made
  // once (make_map is a function of the piece and its entry: the same maps either way).
  std::vector<detail::WarpMap> prev_maps, maps, next_maps;
  bool next_ready = false;
  auto build_maps = [&](std::size_t q, std::vector<detail::WarpMap>& into) {
    into.clear();
    const std::int32_t* cq = store.entries_of(pieces[q]);
    for (std::int32_t s = rank_off[q]; s < rank_off[q + 1]; ++s)
      into.push_back(detail::make_map(cx, b, pieces[q], cq[ranks[s]]));
  };
  // join_mode 1's steps: at the boundary before this piece (computed by the previous piece's
  // call) and after it (computed by this one's, read by the next piece's).
  std::vector<double> join_tmp(4 * K), step_prev(2 * K), step_next(2 * K);
  for (std::size_t p = 0; p < P; ++p) {
    const Piece& pc = pieces[p];
    prev_maps.swap(maps);
    if (next_ready) {
      maps.swap(next_maps);
    } else {
      build_maps(p, maps);
    }
    next_ready = false;
    int codes[3];
    for (int j = 0; j < pc.len; ++j) {
      const auto i = static_cast<std::size_t>(pc.first + j);
      codes[j] = detail::edge_code(pc.codes[j], i == 0, i + 1 == N);
    }
    detail::blend_phones(cx, b, pc, maps.data(), maps.size(), 0, pc.len, codes, lo.data() + pc.first, acc.data(),
                         wsum.data(), 0, seg, cos_u.data());
    // Joins of spliced monophones: this piece's side of its join with the next piece and with
    // the previous one (after its own blend, as the stream does it).
    if (opt.join_mode != 0 && opt.join_s > 0.0 && pc.len == 1) {
      const std::size_t f0 = lo[pc.first], f1 = lo[pc.first + 1];
      if (p + 1 < P && detail::mono_join(pc, pieces[p + 1])) {
        build_maps(p + 1, next_maps);
        next_ready = true;
        detail::join_correction(cx, b, pc, maps.data(), maps.size(), next_maps.data(), next_maps.size(), true, codes[0],
                                f0, f1, acc.data(), 0, join_tmp.data(), step_next.data(), false, cos_u.data());
      }
      if (p > 0 && detail::mono_join(pieces[p - 1], pc)) {
        detail::join_correction(cx, b, pieces[p - 1], prev_maps.data(), prev_maps.size(), maps.data(), maps.size(),
                                false, codes[0], f0, f1, acc.data(), 0, join_tmp.data(), step_prev.data(), true,
                                cos_u.data());
      }
    }
    step_prev.swap(step_next);  // the step of (p, p + 1), if any, for the next piece's side
  }
  // 6. Normalised (and optionally smoothed, in place in acc) into the caller's floats.
  if (opt.smooth_hz > 0.0) {
    for (std::size_t f = 0; f < F; ++f) {
      detail::normalise_frame(acc.data() + f * K, wsum[f], K, f ? acc.data() + (f - 1) * K : nullptr,
                              acc.data() + f * K);
    }
    min_jerk_smooth(acc.data(), F, K, min_jerk_lambda(opt.smooth_hz, rate), acc.data());
    for (std::size_t i = 0; i < F * K; ++i) out[i] = static_cast<float>(acc[i]);
  } else {
    float* o = out.data();
    for (std::size_t f = 0; f < F; ++f) {
      detail::normalise_frame(acc.data() + f * K, wsum[f], K, f ? o + (f - 1) * K : nullptr, o + f * K);
    }
  }

  fill_result(rank_off, ranks);
}

}  // namespace thinkhead
