// The generator, streaming: phones pushed one at a time, 300 Hz frames handed out as soon as
// they are final. Same units, query cascade, selection, warps and blend as GeneratorJob
// (generator.h), so that the frames equal the one-call pipeline's for the same phones.
//
// Look-ahead (what must be known before frames are final):
//   - A frame inside phone i is the blend of the units (triphones) u = i-2, i-1, i that
//     contain phone i; unit i needs phone i+2 and its end. So the frames of phone i are final
//     once phone i+2 has been pushed: a look-ahead of two phones. (The last two phones, and
//     whether the last one's FALL window becomes FLAT, are settled by finish().)
//   - original (greedy) and kbest selections are causal: nothing more.
//   - dp (Viterbi): a piece's choice is final once every surviving path through the newest
//     piece passes through one candidate of it (the survivors coalesce) -- exact, the offline
//     choice. If they have not coalesced within `dp_lag` pieces, the oldest open piece is
//     decided by the best path so far and the survivors that disagree are dropped (an
//     approximation, counted in forced()). dp_lag (GeneratorOptions) = 0 means never force
//     (exact, but the latency is then unbounded in principle).
//   - Smoothing (minimum jerk) is a global solve and is not available here.
// Boundaries: phone i spans [b_i, b_{i+1}] with b_0 the first phone's start and b_{i+1} the end
// pushed with phone i (the one-call pipeline takes the next phone's start; the two agree when
// the timing is contiguous, as Festival's and the aligners' are).
// Memory: pieces, candidates and blend accumulators of emitted frames are dropped as the stream
// advances; the phone list (9 bytes a phone) is kept.
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "generator.h"
#include "segment_index.h"

namespace thinkhead {

class GeneratorStream {
 public:
  // `substitute`: kNumPhones query ids (copied). `viseme`: kNumPhones viseme class ids,
  // `distance`: kNumPhones^2 graded distances (both copied; GeneratorJob's rules: the table of
  // options.context_cost is needed when the context cost is on). options.smooth_hz must be 0;
  // options.dp_lag is the dp look-ahead limit. Throws std::invalid_argument otherwise.
  GeneratorStream(const SegmentIndex* index, Span<const std::uint8_t> substitute, const GeneratorOptions& options,
                  Span<const std::uint8_t> viseme = {}, Span<const float> distance = {});

  // The first phone: its start (>= 0) and end. Later phones: their end only (they start where
  // the previous one ended). Throws std::invalid_argument on bad input (nothing changes then).
  void push(std::uint8_t phone, double start, double end);
  void push(std::uint8_t phone, double end);
  // No more phones: settles the rest (the last phone's window, the dp back-trace).
  void finish();

  // Newly final frames (rows of K floats) appended to `out`; returns how many.
  std::size_t take(std::vector<float>& out);

  std::size_t n_phones() const;
  // Per phone pushed: the LevelCode (generator.h) of its own unit, as GeneratorResult::phone_level
  // has it offline; -1 while unknown (a phone's is known once the next phone is pushed and at least
  // three are, the last one's at finish).
  const std::vector<std::int8_t>& phone_levels() const;
  std::size_t frames_final() const;
  std::size_t frames_taken() const;
  std::size_t n_pcs() const;
  double rate() const;
  bool finished() const;
  std::size_t forced() const;
  std::size_t pieces() const;
  // Pieces, candidates and frames held right now (for memory checks).
  std::size_t held_pieces() const;
  std::size_t held_candidates() const;
  std::size_t held_frames() const;

  ~GeneratorStream();
  GeneratorStream(GeneratorStream&&) noexcept;
  GeneratorStream& operator=(GeneratorStream&&) noexcept;

 private:
  struct Impl;  // stream.cpp: the state, over the pipeline steps shared with GeneratorJob
  std::unique_ptr<Impl> impl_;
};

}  // namespace thinkhead
