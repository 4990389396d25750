#include "stream.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include "detail/frames.h"
#include "detail/pipeline.h"
#include "warp_blend.h"

namespace thinkhead {

namespace {

// A dropped dp survivor (far above any real accumulated cost after renormalisation).
constexpr std::int64_t kDead = std::numeric_limits<std::int64_t>::max() / 4;
constexpr std::size_t kTrimPieces = 256, kTrimFrames = 8192;

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f", v);
  return buf;
}

const SegmentIndex& need_index(const SegmentIndex* index) {
  if (!index) throw std::invalid_argument("stream: no segment index");
  return *index;
}

// A piece and how far the stream is with it.
struct StreamPiece : detail::Piece {
  int n_sel = 0;       // chosen ranks: sel[0..n_sel) (kbest: 0..n_sel-1)
  int sel = -1;        // original / dp: the chosen rank
  int next_phone = 0;  // the next of its phones to blend (global phone index)
};

}  // namespace

struct GeneratorStream::Impl {
  Impl(const SegmentIndex* index, Span<const std::uint8_t> substitute, const GeneratorOptions& options,
       Span<const std::uint8_t> viseme, Span<const float> distance);

  std::size_t lo(std::size_t i) const;  // first frame of phone i (i <= n)
  StreamPiece& piece(std::size_t p) { return pieces_[p - piece_base_]; }
  std::size_t pieces() const { return piece_base_ + pieces_.size(); }
  const std::int32_t* cands(const detail::Piece& p) const { return store_.entries_of(p); }
  std::int32_t* back_of(const detail::Piece& p) { return back_.data() + (p.cand_begin - store_.base); }
  void check_phone(std::uint8_t phone, std::size_t i) const;
  void push(std::uint8_t phone, double start, double end);
  void push(std::uint8_t phone, double end);
  void finish();
  std::size_t take(std::vector<float>& out);
  void add_unit(int u);
  void select(std::size_t p);  // selection of a new piece
  void dp_settle();
  void decide(std::size_t last, std::size_t r);  // dp pieces dp_final_..last along the chain from (last, r)
  void blend_ready();
  void emit();
  void trim();

  const SegmentIndex* index_;
  const detail::Context cx_;
  std::uint8_t sub_[kNumPhones];
  // The context cost's viseme classes (copied, for the one-call job of a short stream) and its
  // table (graded: the distance table itself, which that job then takes).
  std::uint8_t vis_[kNumPhones] = {};
  float table_[kNumPhones * kNumPhones] = {};
  bool context_ = false;  // the cost is on (table_, and vis_ if given, filled)
  int dp_lag_;
  std::size_t K_;
  double rate_;
  bool finished_ = false;

  std::vector<std::uint8_t> ids_, qids_;
  std::vector<double> b_;
  int units_ = 0;  // units built
  // Per phone: the LevelCode of its own unit (GeneratorResult::phone_level), -1 until known;
  // tail_level_: that of the newest unit's pieces over its last phone (the level of the last
  // phone if no phone follows, set by finish).
  std::vector<std::int8_t> level_;
  std::int8_t tail_level_ = -1;

  std::vector<StreamPiece> pieces_;
  std::size_t piece_base_ = 0;
  detail::CandidateStore store_;
  std::vector<std::int32_t> back_;  // dp back pointers, indexed as store_.entries

  // original: the previous piece's chosen map.
  detail::WarpMap prev_map_;
  // dp: accumulated costs of the newest piece's candidates; pieces decided so far.
  std::vector<std::int64_t> dcost_;
  std::size_t dp_final_ = 0;
  std::size_t forced_ = 0;
  detail::JoinScratch js_;

  std::size_t blend_p_ = 0;         // the first piece not fully blended
  std::vector<double> acc_, wsum_;  // frames frame_base_.. (rows of K)
  std::size_t frame_base_ = 0;
  std::size_t final_frames_ = 0, taken_ = 0;
  std::vector<float> ready_;      // final frames not yet taken
  std::size_t total_frames_ = 0;  // F, known at finish
  std::vector<double> tmp_, join_tmp_;
  detail::BlendScratch seg_;
};

GeneratorStream::Impl::Impl(const SegmentIndex* index, Span<const std::uint8_t> substitute, const GeneratorOptions& o,
                            Span<const std::uint8_t> viseme, Span<const float> distance)
    : index_(index), cx_(need_index(index), o), dp_lag_(o.dp_lag) {
  if (substitute.size() != kNumPhones) {
    throw std::invalid_argument("stream: substitute must have " + std::to_string(kNumPhones) + " values, got " +
                                std::to_string(substitute.size()));
  }
  std::copy(substitute.begin(), substitute.end(), sub_);
  o.Validate(cx_.rate);
  detail::check_context(viseme, distance, o);
  context_ = detail::context_on(o);
  if (context_) {
    if (!viseme.empty()) std::copy(viseme.begin(), viseme.end(), vis_);
    detail::context_table(viseme, distance, o, table_);
  }
  if (o.smooth_hz != 0.0) {
    throw std::invalid_argument(
        "the stream has no smoothing (minimum jerk is a whole-utterance solve): "
        "GeneratorOptions.smooth_hz must be 0");
  }
  K_ = cx_.K;
  rate_ = cx_.rate;
  tmp_.resize(2 * K_);
  join_tmp_.resize(4 * K_);
}

// -- input -------------------------------------------------------------------------------------

void GeneratorStream::Impl::check_phone(std::uint8_t phone, std::size_t i) const {
  if (finished_) throw std::invalid_argument("the stream is finished: no more phones");
  detail::check_phone(*index_, sub_, phone, i);
}

void GeneratorStream::Impl::push(std::uint8_t phone, double start, double end) {
  if (!ids_.empty()) {
    throw std::invalid_argument("only the first phone takes a start time; later phones start where the last ended");
  }
  check_phone(phone, 0);
  if (!std::isfinite(start) || !std::isfinite(end)) throw std::invalid_argument("phone 0: times must be finite");
  if (start < 0.0) throw std::invalid_argument("phone 0 starts at " + num(start) + " s, before time 0");
  if (!(end > start)) {
    throw std::invalid_argument("phone 0 ends at " + num(end) + " s, not after its start " + num(start) + " s");
  }
  b_.push_back(start);
  push(phone, end);
}

void GeneratorStream::Impl::push(std::uint8_t phone, double end) {
  const std::size_t i = ids_.size();
  if (b_.empty()) throw std::invalid_argument("the first phone needs its start time");
  check_phone(phone, i);
  if (!std::isfinite(end)) throw std::invalid_argument("phone " + std::to_string(i) + ": end time is not finite");
  if (!(end > b_.back())) {
    throw std::invalid_argument("phone " + std::to_string(i) + " ends at " + num(end) + " s, not after its start " +
                                num(b_.back()) + " s");
  }
  if ((end - b_[0]) * rate_ > 1e8) throw std::invalid_argument("the utterance is too long");
  ids_.push_back(phone);
  qids_.push_back(sub_[phone]);
  b_.push_back(end);
  level_.push_back(-1);
  const std::size_t n = ids_.size();
  if (n >= 3) add_unit(static_cast<int>(n) - 3);
  blend_ready();
  emit();
  trim();
}

// -- units, query, selection (the steps of GeneratorJob::Run, one piece at a time) --------------

void GeneratorStream::Impl::add_unit(int u) {
  std::uint8_t codes[3];
  detail::unit_codes(3, codes);
  const std::uint8_t* nb = cx_.options.context_cost == ContextCost::kGraded ? ids_.data() : qids_.data();
  tail_level_ = -1;
  detail::query_unit(cx_, qids_.data(), b_.data(), context_ ? table_ : nullptr, nb, 3, u, codes, u, store_,
                     [&](const detail::Piece& p) {
                       // The own unit of phone i is max(i - 1, 0), of the last phone N - 3.
                       for (int i = p.first; i < p.first + p.len; ++i) {
                         const auto lv = static_cast<std::int8_t>(p.level);
                         const auto at = static_cast<std::size_t>(i);
                         if (i == u + 1 || (u == 0 && i == 0)) level_[at] = std::max(level_[at], lv);
                         if (i == u + 2) tail_level_ = std::max(tail_level_, lv);
                       }
                       StreamPiece sp;
                       static_cast<detail::Piece&>(sp) = p;
                       sp.next_phone = p.first;
                       back_.resize(store_.entries.size(), 0);
                       pieces_.push_back(sp);
                       select(pieces() - 1);
                     });
  units_ = u + 1;
  if (cx_.options.selection == Selection::kDp) dp_settle();
}

void GeneratorStream::Impl::select(std::size_t p) {
  StreamPiece& pc = piece(p);
  const std::size_t C = pc.cand_count;
  const GeneratorOptions& o = cx_.options;
  const double* b = b_.data();
  if (o.selection == Selection::kKBest) {
    pc.n_sel = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(o.k), C));
    return;
  }
  if (o.selection == Selection::kOriginal) {
    const std::size_t best =
        detail::greedy_step(cx_, b, p > 0 ? &prev_map_ : nullptr, pc, cands(pc), store_.costs_of(pc), tmp_.data());
    prev_map_ = detail::make_map(cx_, b, pc, cands(pc)[best]);
    pc.sel = static_cast<int>(best);
    pc.n_sel = 1;
    return;
  }
  // dp: one Viterbi link from the previous piece: its samples towards this one (right), this
  // one's towards it (left).
  const std::int64_t* unary = store_.costs_of(pc);
  if (p == 0) {
    dcost_.assign(unary, unary + C);
    return;
  }
  const StreamPiece& pa = piece(p - 1);
  const std::size_t Ca = pa.cand_count, D = detail::kJoinPoints * K_;
  double t[detail::kJoinPoints];
  detail::join_times(b, pa, pc, t);
  std::vector<double> right(Ca * D), left(D * C);
  detail::join_samples(cx_, b, pa, cands(pa), nullptr, nullptr, t, right.data(), js_);
  detail::join_samples(cx_, b, pc, cands(pc), t, left.data(), nullptr, nullptr, js_);
  std::vector<std::int64_t> Dcur(C);
  detail::dp_link(cx_, dcost_.data(), right.data(), Ca, left.data(), unary, C, Dcur.data(), back_of(pc), js_);
  // Shift so that the best is 0: every comparison is of sums with the same shift, so the
  // choices are the same as without it, and the costs cannot grow without bound.
  const std::int64_t m = *std::min_element(Dcur.begin(), Dcur.end());
  for (auto& v : Dcur) v = v >= kDead / 2 ? kDead : v - m;
  dcost_.swap(Dcur);
}

void GeneratorStream::Impl::decide(std::size_t last, std::size_t r) {
  detail::trace_back(
      last, dp_final_, r, [&](std::size_t s, std::size_t rank) { return back_of(piece(s))[rank]; },
      [&](std::size_t s, std::size_t rank) {
        piece(s).sel = static_cast<int>(rank);
        piece(s).n_sel = 1;
      });
  dp_final_ = last + 1;
}

// Decides the dp pieces whose choice can no longer change (and forces the oldest beyond dp_lag).
void GeneratorStream::Impl::dp_settle() {
  const std::size_t P = pieces();
  if (P == 0) return;
  const std::size_t last = P - 1;
  auto back_at = [&](std::size_t q, std::size_t r) { return static_cast<std::size_t>(back_of(piece(q))[r]); };
  for (int round = 0; round < 2; ++round) {
    // Survivors: the live candidates of the newest piece, traced back until they coalesce.
    std::vector<std::size_t> S, next;
    for (std::size_t r = 0; r < dcost_.size(); ++r) {
      if (dcost_[r] < kDead) S.push_back(r);
    }
    std::size_t q = last;
    bool found = false;
    while (true) {
      if (S.size() == 1) {
        found = true;
        break;
      }
      if (q <= dp_final_) break;
      next.clear();
      for (std::size_t r : S) next.push_back(back_at(q, r));
      std::sort(next.begin(), next.end());
      next.erase(std::unique(next.begin(), next.end()), next.end());
      S.swap(next);
      --q;
    }
    if (found && q >= dp_final_) decide(q, S[0]);
    if (dp_lag_ == 0 || P - dp_final_ <= static_cast<std::size_t>(dp_lag_)) return;
    // Force: the best path so far decides the pieces older than dp_lag; disagreeing survivors die.
    const std::size_t f = last - static_cast<std::size_t>(dp_lag_);
    auto trace = [&](std::size_t r) {
      for (std::size_t s = last; s > f; --s) r = back_at(s, r);
      return r;
    };
    const std::size_t cf = trace(detail::argmin_cost(dcost_.data(), dcost_.size()));
    for (std::size_t r = 0; r < dcost_.size(); ++r) {
      if (dcost_[r] < kDead && trace(r) != cf) dcost_[r] = kDead;
    }
    forced_ += f + 1 - dp_final_;
    decide(f, cf);
  }
}

// -- blend and output ----------------------------------------------------------------------------

std::size_t GeneratorStream::Impl::lo(std::size_t i) const {
  if (i == 0) return 0;
  if (finished_ && i == ids_.size()) return total_frames_;
  const std::size_t f = detail::first_frame(b_[i], b_[0], rate_);
  return finished_ ? std::min(f, total_frames_) : f;
}

void GeneratorStream::Impl::blend_ready() {
  const std::size_t P = pieces(), N = ids_.size();
  const bool kbest = cx_.options.selection == Selection::kKBest;
  std::vector<detail::WarpMap> maps, partner;
  const bool joins = cx_.options.join_mode != 0 && cx_.options.join_s > 0.0;
  auto partner_maps = [&](std::size_t q) {
    const StreamPiece& pq = piece(q);
    partner.clear();
    for (int s = 0; s < pq.n_sel; ++s) {
      partner.push_back(detail::make_map(cx_, b_.data(), pq, cands(pq)[kbest ? s : pq.sel]));
    }
  };
  for (std::size_t p = blend_p_; p < P; ++p) {
    StreamPiece& pc = piece(p);
    if (pc.n_sel == 0) break;  // dp: not decided yet (nor is any later piece)
    // A monophone joined to the next one needs that one's choice too (dp decides in order).
    if (joins && pc.len == 1 && p + 1 < P && detail::mono_join(pc, piece(p + 1)) && piece(p + 1).n_sel == 0) break;
    maps.clear();
    for (int s = 0; s < pc.n_sel; ++s) {
      const std::int32_t entry = cands(pc)[kbest ? s : pc.sel];
      maps.push_back(detail::make_map(cx_, b_.data(), pc, entry));
    }
    for (; pc.next_phone < pc.first + pc.len; ++pc.next_phone) {
      const auto i = static_cast<std::size_t>(pc.next_phone);
      if (!finished_ && i + 1 >= N) break;  // the newest phone may be the last: its window waits
      const int code = detail::edge_code(pc.codes[pc.next_phone - pc.first], i == 0, finished_ && i + 1 == N);
      const std::size_t a = lo(i), e = lo(i + 1);
      if (e > frame_base_ + wsum_.size()) {
        wsum_.resize(e - frame_base_, 0.0);
        acc_.resize(wsum_.size() * K_, 0.0);
      }
      const std::size_t range[2] = {a, e};
      const int j = pc.next_phone - pc.first;
      detail::blend_phones(cx_, b_.data(), pc, maps.data(), maps.size(), j, j + 1, &code, range, acc_.data(),
                           wsum_.data(), frame_base_, seg_);
      if (joins && pc.len == 1) {  // GeneratorJob::Run's join corrections, in its order
        if (p + 1 < P && detail::mono_join(pc, piece(p + 1))) {
          partner_maps(p + 1);
          detail::join_correction(cx_, b_.data(), pc, maps.data(), maps.size(), partner.data(), partner.size(), true,
                                  code, a, e, acc_.data(), frame_base_, join_tmp_.data());
        }
        if (p > piece_base_ && detail::mono_join(piece(p - 1), pc)) {
          partner_maps(p - 1);
          detail::join_correction(cx_, b_.data(), piece(p - 1), partner.data(), partner.size(), maps.data(),
                                  maps.size(), false, code, a, e, acc_.data(), frame_base_, join_tmp_.data());
        }
      }
    }
  }
  while (blend_p_ < P && piece(blend_p_).next_phone == piece(blend_p_).first + piece(blend_p_).len) ++blend_p_;
}

void GeneratorStream::Impl::emit() {
  std::size_t c;  // phones 0..c-1 complete
  if (finished_) {
    c = ids_.size();
  } else {
    c = static_cast<std::size_t>(units_);
    for (std::size_t p = blend_p_; p < pieces(); ++p) {
      const StreamPiece& pc = piece(p);
      if (pc.next_phone < pc.first + pc.len) c = std::min(c, static_cast<std::size_t>(pc.next_phone));
    }
  }
  const std::size_t hi = c == 0 ? 0 : lo(c);
  if (hi > frame_base_ + wsum_.size()) {  // frames no piece covers (cannot happen with full cover)
    wsum_.resize(hi - frame_base_, 0.0);
    acc_.resize(wsum_.size() * K_, 0.0);
  }
  for (std::size_t f = final_frames_; f < hi; ++f) {
    const std::size_t at = ready_.size();
    ready_.resize(at + K_);
    const float* prev = f > 0 && at >= K_ ? ready_.data() + at - K_ : nullptr;  // an untaken previous frame
    detail::normalise_frame(acc_.data() + (f - frame_base_) * K_, wsum_[f - frame_base_], K_, prev, ready_.data() + at);
  }
  final_frames_ = std::max(final_frames_, hi);
}

void GeneratorStream::Impl::trim() {
  if (final_frames_ - frame_base_ > kTrimFrames) {
    const std::size_t drop = final_frames_ - frame_base_;
    wsum_.erase(wsum_.begin(), wsum_.begin() + static_cast<std::ptrdiff_t>(drop));
    acc_.erase(acc_.begin(), acc_.begin() + static_cast<std::ptrdiff_t>(drop * K_));
    frame_base_ = final_frames_;
  }
  const std::size_t P = pieces();
  if (P == 0) return;
  // The piece before the first unblended one stays: a monophone's join reads its partner.
  std::size_t keep = std::min(blend_p_, P - 1);
  keep = keep > piece_base_ ? keep - 1 : piece_base_;
  if (keep - piece_base_ > kTrimPieces) {
    const std::size_t new_base = piece(keep).cand_begin;
    back_.erase(back_.begin(), back_.begin() + static_cast<std::ptrdiff_t>(new_base - store_.base));
    store_.drop_before(new_base);
    pieces_.erase(pieces_.begin(), pieces_.begin() + static_cast<std::ptrdiff_t>(keep - piece_base_));
    piece_base_ = keep;
  }
}

void GeneratorStream::Impl::finish() {
  if (finished_) return;
  const std::size_t N = ids_.size();
  if (N == 0) throw std::invalid_argument("the phone sequence is empty");
  total_frames_ = output_frames(b_.data(), N, rate_);
  if (N < 3) {
    // A monophone or a diphone: the one-call pipeline (nothing was emitted before).
    std::vector<float> out(total_frames_ * K_);
    GeneratorJob job;
    job.index = index_;
    job.phones = ids_;
    job.bounds = b_;
    job.substitute = sub_;
    if (context_) {
      job.viseme = vis_;
      if (cx_.options.context_cost == ContextCost::kGraded) job.distance = table_;
    }
    job.options = cx_.options;
    job.out = out;
    GeneratorResult result;
    job.result = &result;
    job.Run();
    level_ = result.phone_level;
    finished_ = true;
    ready_.insert(ready_.end(), out.begin(), out.end());
    final_frames_ = total_frames_;
    return;
  }
  finished_ = true;
  level_[N - 1] = tail_level_;
  if (cx_.options.selection == Selection::kDp && dp_final_ < pieces()) {
    decide(pieces() - 1, detail::argmin_cost(dcost_.data(), dcost_.size()));
  }
  blend_ready();
  emit();
}

std::size_t GeneratorStream::Impl::take(std::vector<float>& out) {
  const std::size_t n = K_ ? ready_.size() / K_ : 0;
  out.insert(out.end(), ready_.begin(), ready_.end());
  ready_.clear();
  taken_ += n;
  return n;
}

// -- the public face -----------------------------------------------------------------------------

GeneratorStream::GeneratorStream(const SegmentIndex* index, Span<const std::uint8_t> substitute,
                                 const GeneratorOptions& options, Span<const std::uint8_t> viseme,
                                 Span<const float> distance)
    : impl_(std::make_unique<Impl>(index, substitute, options, viseme, distance)) {}
GeneratorStream::~GeneratorStream() = default;
GeneratorStream::GeneratorStream(GeneratorStream&&) noexcept = default;
GeneratorStream& GeneratorStream::operator=(GeneratorStream&&) noexcept = default;

void GeneratorStream::push(std::uint8_t phone, double start, double end) { impl_->push(phone, start, end); }
void GeneratorStream::push(std::uint8_t phone, double end) { impl_->push(phone, end); }
void GeneratorStream::finish() { impl_->finish(); }
std::size_t GeneratorStream::take(std::vector<float>& out) { return impl_->take(out); }
std::size_t GeneratorStream::n_phones() const { return impl_->ids_.size(); }
const std::vector<std::int8_t>& GeneratorStream::phone_levels() const { return impl_->level_; }
std::size_t GeneratorStream::frames_final() const { return impl_->final_frames_; }
std::size_t GeneratorStream::frames_taken() const { return impl_->taken_; }
std::size_t GeneratorStream::n_pcs() const { return impl_->K_; }
double GeneratorStream::rate() const { return impl_->rate_; }
bool GeneratorStream::finished() const { return impl_->finished_; }
std::size_t GeneratorStream::forced() const { return impl_->forced_; }
std::size_t GeneratorStream::pieces() const { return impl_->pieces(); }
std::size_t GeneratorStream::held_pieces() const { return impl_->pieces_.size(); }
std::size_t GeneratorStream::held_candidates() const { return impl_->store_.entries.size(); }
std::size_t GeneratorStream::held_frames() const { return impl_->wsum_.size(); }

}  // namespace thinkhead
