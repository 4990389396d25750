// The generator: timed phones -> 300 Hz PC trajectories from a motion database, in one call.
//
// Pipeline (all in Run(), no allocation per frame, no std::map):
//  1. Units: with N phones and L = min(3, N), units u = 0..N-L cover phones u..u+L-1
//     (triphones pau-hh+aw, hh-aw+d, ...; one diphone or monophone for N = 2 or 1).
//     Query ids: each phone replaced by `substitute[id]` (the viseme-class stand-in of a phone
//     the database never saw; the identity otherwise).
//  2. Query cascade per unit, as the original: entries of the same phones whose onset-duration
//     vector is within `exact_tol` in every component ("exact"); else all entries of those
//     phones; else a triphone splits into its two diphones, a diphone into its two monophones,
//     each looked up the same way (spans longer than `max_level` phones split without a
//     lookup: the ablation of a database without triphones or diphones). Every piece keeps
//     the `cap` candidates of lowest target cost ((dv / tau)^2 summed over the vector), best first.
//     Context cost of diphone and monophone pieces (triphone pieces have none): for each outer
//     neighbour of the piece at distance 1 and 2, w_context (distance 1) or w_context2
//     (distance 2) times a phone-pair table's value for the target's neighbour and the entry's
//     source neighbour there (SIL beyond its sentence's edges). The table (context_cost):
//     viseme, 1 where the viseme classes of the target's query phone and the source phone
//     differ, else 0; graded, the caller's articulatory distance (0..1) of the target's own
//     phone and the source phone (thinkhead_native.articulation), so that a near neighbour
//     costs less than a far one and a phone the database lacks is compared by its features.
//     The neighbours: the phones before the piece (SIL before the utterance) and the phones
//     after it that lie inside the piece's unit (a split triphone's inner boundary); the phones
//     after the unit are not counted, so that a unit needs no phone beyond it (the stream's
//     look-ahead stays two phones).
//  3. Selection over the chain of pieces (in the order the units emit them):
//     original: greedy, left to right: target cost + w_cont * (mean over PCs of the
//               variance-normalised squared difference between the candidate's first frame of
//               its second phone (its first, for a monophone) and the previously selected
//               piece at that target time);
//     dp:       Viterbi minimising sum of target costs + w_join * join costs, the join cost of
//               consecutive pieces being the mean over PCs and 3 points of the variance-
//               normalised squared difference of their warped trajectories at 1/6, 1/2, 5/6
//               of their shared target interval;
//     kbest:    the k candidates of lowest target cost, averaged after warping.
//  4. Warp (C0 or C1, warp_blend.h) of each chosen segment onto the target boundaries, source
//     frames sampled by linear interpolation of the 300 Hz rows of its sentence.
//  5. Blend (warp_blend.h windows): a unit's pieces take the unit's windows (RISE, FLAT, FALL);
//     a split triphone's diphones get (RISE, FALL) each, so that they sum to the triphone's.
//  6. Optional minimum-jerk smoothing (smooth_hz > 0: the cutoff, see min_jerk_lambda).
// The options (and their defaults) are GeneratorOptions (generator_options.h). The steps are
// shared with the stream (stream.h) through cpp/detail/pipeline.h.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "generator_options.h"
#include "segment_index.h"
#include "span.h"

namespace thinkhead {

// Per piece / per phone: which query level served it.
enum LevelCode : std::int8_t {
  kTriphoneExact = 0,
  kTriphone = 1,
  kDiphoneExact = 2,
  kDiphone = 3,
  kMonophoneExact = 4,
  kMonophone = 5
};

const char* phone_name(int id);  // the canonical phone set (phones.PHONES)

// Per-phone restriction flags (GeneratorJob::restriction): what the database is to be treated
// as lacking around phone i, for the coverage-matched evaluation (evaluate/covmatch.py), which
// serves held-out sentences as a text's coverage report says that text is served.
enum RestrictFlag : std::uint8_t {
  kNoTriphone = 1,      // the triphone centred on phone i is not looked up (its unit splits)
  kCutAfter = 2,        // no piece spans phones i and i + 1 (no diphone or triphone across)
  kUnmatchedLeft = 4,   // a piece starting at i keeps only entries whose source phone before it
                        // is in another viseme class than phone i - 1 (SIL before the utterance)
  kUnmatchedRight = 8,  // the same on the right, for pieces ending at i; with both flags on a
                        // piece, the entries differing on the most sides stay (all, if none differs)
  kRestrictAll = 15
};

struct GeneratorResult {
  std::vector<std::int8_t> phone_level;  // (N,) LevelCode of the phone's own unit
  std::vector<std::int32_t> piece_first, piece_len, piece_unit, piece_level, piece_candidates;
  std::vector<std::int32_t> chosen, chosen_offsets;  // entries of piece p: chosen[off[p]:off[p+1]]
};

// The one-call generator as a job: every input and output is a span the caller owns, with the
// size rule stated beside it; N is phones.size().
struct GeneratorJob {
  const SegmentIndex* index = nullptr;  // the database's segment index
  Span<const std::uint8_t> phones;      // N >= 1 canonical phone ids
  Span<const double> bounds;            // N + 1 boundaries (s): finite, strictly increasing
  Span<const std::uint8_t> substitute;  // kNumPhones: the query id of each phone id
  Span<const std::uint8_t> viseme;      // kNumPhones viseme class ids (< kNumPhones); may be
                                        // empty unless the context cost is viseme and on
  Span<const float> distance;           // kNumPhones x kNumPhones (row-major) graded context
                                        // distances in 0..1; may be empty unless it is graded and on
  GeneratorOptions options;
  // Empty, or N RestrictFlag bit sets (at most kRestrictAll); kUnmatched* need `viseme`.
  Span<const std::uint8_t> restriction;
  Span<float> out;                    // stage 3: output_frames(bounds, rate) x K floats
                                      // (K = the database's PCs), row-major; else may be empty
  GeneratorResult* result = nullptr;  // optional
  // Stop after stage 1 (the query cascade: pieces and candidates) or 2 (selection) instead of
  // 3 (the output); for benchmarks and inspection.
  int last_stage = 3;

  // Throws std::invalid_argument naming the first broken rule, in this order: an index; N >= 1
  // phones; bounds of N + 1 values, finite and strictly increasing; substitute of kNumPhones;
  // every phone a canonical id whose query id the index holds; options.Validate(rate);
  // viseme empty or kNumPhones, distance empty or kNumPhones^2, and, when w_context or
  // w_context2 > 0, the table of options.context_cost given (viseme classes < kNumPhones,
  // distances in 0..1); restriction empty or of N flags <= kRestrictAll, with a viseme table of
  // kNumPhones classes when a flag is kUnmatched*; last_stage 1, 2 or 3; at stage 3 out of
  // output_frames(bounds, rate) x K.
  void Validate() const;
  // Validates, then runs the pipeline.
  void Run() const;
};

}  // namespace thinkhead
