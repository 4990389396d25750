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
//     approximation, counted in forced()). dp_lag = 0 means never force (exact, but the
//     latency is then unbounded in principle).
//   - Smoothing (minimum jerk) is a global solve and is not available here.
// Boundaries: phone i spans [b_i, b_{i+1}] with b_0 the first phone's start and b_{i+1} the end
// pushed with phone i (the one-call pipeline takes the next phone's start; the two agree when
// the timing is contiguous, as Festival's and the aligners' are).
// Memory: pieces, candidates and blend accumulators of emitted frames are dropped as the stream
// advances; the phone list (9 bytes a phone) is kept.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "generator.h"
#include "segment_index.h"

namespace thinkhead {

class GeneratorStream {
 public:
  // `substitute`: kNumPhones query ids (copied). options.smooth_hz must be 0. `viseme`:
  // kNumPhones viseme class ids (copied), needed when options.w_context > 0.
  GeneratorStream(const SegmentIndex* index, const std::uint8_t* substitute, const GeneratorOptions& options,
                  int dp_lag, const std::uint8_t* viseme = nullptr);

  // The first phone: its start (>= 0) and end. Later phones: their end only (they start where
  // the previous one ended). Throws std::invalid_argument on bad input (nothing changes then).
  void push(std::uint8_t phone, double start, double end);
  void push(std::uint8_t phone, double end);
  // No more phones: settles the rest (the last phone's window, the dp back-trace).
  void finish();

  // Newly final frames (rows of K floats) appended to `out`; returns how many.
  std::size_t take(std::vector<float>& out);

  std::size_t n_phones() const { return ids_.size(); }
  std::size_t frames_final() const { return final_frames_; }
  std::size_t frames_taken() const { return taken_; }
  std::size_t n_pcs() const { return K_; }
  double rate() const { return rate_; }
  bool finished() const { return finished_; }
  std::size_t forced() const { return forced_; }
  std::size_t pieces() const { return piece_base_ + pieces_.size(); }
  // Pieces, candidates and frames held right now (for memory checks).
  std::size_t held_pieces() const { return pieces_.size(); }
  std::size_t held_candidates() const { return cands_.size(); }
  std::size_t held_frames() const { return wsum_.size(); }

 private:
  struct Piece {
    int first, len, unit, level;
    std::uint8_t codes[3];
    std::size_t cand_begin, cand_count;  // global candidate indices
    int n_sel = 0;                       // chosen ranks: sel[0..n_sel) (kbest: 0..n_sel-1)
    int sel = -1;                        // original / dp: the chosen rank
    int next_phone = 0;                  // the next of its phones to blend (global phone index)
  };
  struct Map {
    int n = 0;
    double x[4], y[4], m[4];
    const float* base = nullptr;
    std::int64_t rows = 0;
  };

  std::size_t lo(std::size_t i) const;  // first frame of phone i (i <= n)
  double frame_time(std::size_t f) const { return b_[0] + static_cast<double>(f) / rate_; }
  Map make_map(const Piece& p, std::int32_t entry) const;
  void sample(const Map& w, double t, int k, double* out) const;
  void sample_normalised(const Map& w, double t, double* out) const;
  Piece& piece(std::size_t p) { return pieces_[p - piece_base_]; }
  std::int32_t cand(std::size_t c) const { return cands_[c - cand_base_]; }
  void check_phone(std::uint8_t phone, std::size_t i) const;
  void add_unit(int u);
  void request(int level, int first, const std::uint8_t* codes, int unit);
  void select(std::size_t p);  // selection of a new piece
  void dp_settle();
  void blend_ready();
  void emit();
  void trim();

  const SegmentIndex* index_;
  const MotionDbView* db_;
  std::uint8_t sub_[kNumPhones];
  std::uint8_t vis_[kNumPhones] = {};
  bool context_ = false;  // w_context > 0 (vis_ filled)
  GeneratorOptions opt_;
  int dp_lag_;
  std::size_t K_;
  double rate_;
  std::vector<double> inv_sd_;
  bool finished_ = false;

  std::vector<std::uint8_t> ids_, qids_;
  std::vector<double> b_;
  int units_ = 0;  // units built

  std::vector<Piece> pieces_;
  std::size_t piece_base_ = 0;
  std::vector<std::int32_t> cands_, exact_, back_;
  std::vector<std::int64_t> costs_;
  std::size_t cand_base_ = 0;
  std::vector<std::pair<std::int64_t, std::int32_t>> scratch_;

  // original: the previous piece's chosen map.
  Map prev_map_;
  // dp: accumulated costs of the newest piece's candidates; pieces decided so far.
  std::vector<std::int64_t> dcost_;
  std::size_t dp_final_ = 0;
  std::size_t forced_ = 0;

  std::size_t blend_p_ = 0;  // the first piece not fully blended
  std::vector<double> acc_, wsum_;  // frames frame_base_.. (rows of K)
  std::size_t frame_base_ = 0;
  std::size_t final_frames_ = 0, taken_ = 0;
  std::vector<float> ready_;  // final frames not yet taken
  std::size_t total_frames_ = 0;  // F, known at finish
  std::vector<double> tmp_, tmp2_;
};

}  // namespace thinkhead
