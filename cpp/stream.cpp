#include "stream.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include "selection.h"
#include "warp_blend.h"

namespace thinkhead {

namespace {

constexpr int kJoinPoints = 3;
constexpr double kJoinFrac[kJoinPoints] = {1.0 / 6.0, 0.5, 5.0 / 6.0};
// A dropped dp survivor (far above any real accumulated cost after renormalisation).
constexpr std::int64_t kDead = std::numeric_limits<std::int64_t>::max() / 4;
constexpr std::size_t kTrimPieces = 256, kTrimFrames = 8192;

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f", v);
  return buf;
}

}  // namespace

GeneratorStream::GeneratorStream(const SegmentIndex* index, const std::uint8_t* substitute,
                                 const GeneratorOptions& o, int dp_lag, const std::uint8_t* viseme)
    : index_(index), db_(index ? &index->db() : nullptr), opt_(o), dp_lag_(dp_lag) {
  if (!index_) throw std::invalid_argument("stream: no segment index");
  if (!substitute) throw std::invalid_argument("stream: no substitute table");
  std::copy(substitute, substitute + kNumPhones, sub_);
  validate_options(o);
  validate_viseme(viseme, o);
  context_ = o.w_context > 0.0;
  if (context_) std::copy(viseme, viseme + kNumPhones, vis_);
  if (o.smooth_hz != 0.0) {
    throw std::invalid_argument("the stream has no smoothing (minimum jerk is a whole-utterance solve)");
  }
  if (dp_lag < 0) throw std::invalid_argument("dp_lag must be >= 0");
  K_ = db_->n_pcs;
  rate_ = db_->rate;
  inv_sd_.resize(K_);
  for (std::size_t c = 0; c < K_; ++c) {
    inv_sd_[c] = 1.0 / std::sqrt(std::max(1e-12, static_cast<double>(db_->variance[c])));
  }
  tmp_.resize(K_);
  tmp2_.resize(K_);
}

// -- input -------------------------------------------------------------------------------------

void GeneratorStream::check_phone(std::uint8_t phone, std::size_t i) const {
  if (finished_) throw std::invalid_argument("the stream is finished: no more phones");
  if (phone >= kNumPhones) {
    throw std::invalid_argument("phone " + std::to_string(i) + " has an unknown id " + std::to_string(phone));
  }
  const int q = sub_[phone];
  if (q >= kNumPhones || !index_->present(q)) {
    throw std::invalid_argument("phone " + std::to_string(i) + " (" + phone_name(phone) +
                                ") has no entry in the database and no substitute");
  }
}

void GeneratorStream::push(std::uint8_t phone, double start, double end) {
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

void GeneratorStream::push(std::uint8_t phone, double end) {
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
  const std::size_t n = ids_.size();
  if (n >= 3) add_unit(static_cast<int>(n) - 3);
  blend_ready();
  emit();
  trim();
}

// -- units, query, selection (as GeneratorJob::Run) ------------------------------------------------

GeneratorStream::Map GeneratorStream::make_map(const Piece& p, std::int32_t entry) const {
  Map w;
  const auto f = static_cast<std::size_t>(db_->seg_first[entry]);
  w.n = p.len + 1;
  for (int j = 0; j <= p.len; ++j) w.x[j] = b_[static_cast<std::size_t>(p.first + j)];
  for (int j = 0; j < p.len; ++j) w.y[j] = db_->phone_start[f + static_cast<std::size_t>(j)];
  w.y[p.len] = db_->phone_end[f + static_cast<std::size_t>(p.len) - 1];
  if (opt_.warp == kWarpC1) fc_slopes(w.x, w.y, w.n, w.m);
  const auto s = static_cast<std::size_t>(index_->sentence_of_phone(f));
  w.base = db_->pcs + static_cast<std::size_t>(db_->offsets[s]) * K_;
  w.rows = db_->offsets[s + 1] - db_->offsets[s];
  return w;
}

void GeneratorStream::sample(const Map& w, double t, int k, double* out) const {
  const RowPos r = row_position(warp_at(opt_.warp, w.x, w.y, w.m, w.n, t, k), rate_, w.rows);
  const float* a = w.base + static_cast<std::size_t>(r.i0) * K_;
  const float* b = w.base + static_cast<std::size_t>(r.i1) * K_;
  for (std::size_t c = 0; c < K_; ++c) {
    const double x0 = a[c];
    out[c] = x0 + r.frac * (static_cast<double>(b[c]) - x0);
  }
}

void GeneratorStream::sample_normalised(const Map& w, double t, double* out) const {
  sample(w, t, -1, out);
  for (std::size_t c = 0; c < K_; ++c) out[c] *= inv_sd_[c];
}

void GeneratorStream::request(int level, int first, const std::uint8_t* codes, int unit) {
  query_cascade(*index_, qids_.data(), b_.data(), opt_.exact_tol, opt_.max_level, level, first, codes, exact_,
                [&](int lev, int fst, const std::uint8_t* cds, int level_code, EntrySpan pool, const double* tv) {
                  Piece p;
                  p.first = fst;
                  p.len = lev;
                  p.unit = unit;
                  p.level = level_code;
                  for (int j = 0; j < lev; ++j) p.codes[j] = cds[j];
                  p.cand_begin = cand_base_ + cands_.size();
                  const ContextTerm ctx =
                      piece_context(opt_, context_ ? vis_ : nullptr, qids_.data(), fst, lev, first + level);
                  p.cand_count = index_->nearest(lev, pool, tv, opt_.tau, static_cast<std::size_t>(opt_.cap),
                                                 cands_, costs_, scratch_, &ctx);
                  p.next_phone = fst;
                  back_.resize(cands_.size(), 0);
                  pieces_.push_back(p);
                  select(piece_base_ + pieces_.size() - 1);
                });
}

void GeneratorStream::add_unit(int u) {
  static const std::uint8_t codes[3] = {kRise, kFlat, kFall};
  request(3, u, codes, u);
  units_ = u + 1;
  if (opt_.selection == kSelectDp) dp_settle();
}

void GeneratorStream::select(std::size_t p) {
  Piece& pc = piece(p);
  const std::size_t C = pc.cand_count;
  if (opt_.selection == kSelectKBest) {
    pc.n_sel = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(opt_.k), C));
    return;
  }
  if (opt_.selection == kSelectOriginal) {
    std::size_t best = 0;
    if (p > 0) {
      const double t = b_[static_cast<std::size_t>(pc.first + (pc.len >= 2 ? 1 : 0))];
      sample_normalised(prev_map_, t, tmp_.data());
      std::int64_t best_cost = 0;
      const double scale = opt_.w_cont / static_cast<double>(K_);
      for (std::size_t r = 0; r < C; ++r) {
        const Map w = make_map(pc, cand(pc.cand_begin + r));
        sample_normalised(w, t, tmp2_.data());
        double d2 = 0.0;
        for (std::size_t c = 0; c < K_; ++c) d2 += (tmp2_[c] - tmp_[c]) * (tmp2_[c] - tmp_[c]);
        const std::int64_t total = costs_[pc.cand_begin - cand_base_ + r] + quantise_cost(scale * d2);
        if (r == 0 || total < best_cost) {
          best_cost = total;
          best = r;
        }
      }
    }
    prev_map_ = make_map(pc, cand(pc.cand_begin + best));
    pc.sel = static_cast<int>(best);
    pc.n_sel = 1;
    return;
  }
  // dp: one Viterbi step from the previous piece (the same samples as GeneratorJob::Run).
  const std::int64_t* unary = costs_.data() + (pc.cand_begin - cand_base_);
  if (p == 0) {
    dcost_.assign(unary, unary + C);
    return;
  }
  const Piece& pa = piece(p - 1);
  const std::size_t Ca = pa.cand_count, D = kJoinPoints * K_;
  double t[kJoinPoints];
  {
    const double lo_t = std::max(b_[static_cast<std::size_t>(pa.first)], b_[static_cast<std::size_t>(pc.first)]);
    const double hi_t = std::min(b_[static_cast<std::size_t>(pa.first + pa.len)],
                                 b_[static_cast<std::size_t>(pc.first + pc.len)]);
    for (int j = 0; j < kJoinPoints; ++j) t[j] = lo_t + kJoinFrac[j] * (hi_t - lo_t);
  }
  std::vector<double> right(Ca * D), left(D * C);
  for (std::size_t r = 0; r < Ca; ++r) {
    const Map w = make_map(pa, cand(pa.cand_begin + r));
    for (int j = 0; j < kJoinPoints; ++j) sample_normalised(w, t[j], right.data() + r * D + j * K_);
  }
  for (std::size_t r = 0; r < C; ++r) {
    const Map w = make_map(pc, cand(pc.cand_begin + r));
    for (int j = 0; j < kJoinPoints; ++j) {
      sample_normalised(w, t[j], tmp_.data());
      for (std::size_t c = 0; c < K_; ++c) left[(j * K_ + c) * C + r] = tmp_[c];
    }
  }
  std::vector<std::int64_t> pair(Ca * C), Dcur(C);
  std::vector<double> acc(C);
  join_costs(right.data(), Ca, left.data(), C, D, opt_.w_join / static_cast<double>(D), pair.data(), acc.data());
  viterbi_step(dcost_.data(), Ca, pair.data(), unary, C, Dcur.data(), back_.data() + (pc.cand_begin - cand_base_));
  // Shift so that the best is 0: every comparison is of sums with the same shift, so the
  // choices are the same as without it, and the costs cannot grow without bound.
  const std::int64_t m = *std::min_element(Dcur.begin(), Dcur.end());
  for (auto& v : Dcur) v = v >= kDead / 2 ? kDead : v - m;
  dcost_.swap(Dcur);
}

// Decides the dp pieces whose choice can no longer change (and forces the oldest beyond dp_lag).
void GeneratorStream::dp_settle() {
  const std::size_t P = pieces();
  if (P == 0) return;
  const std::size_t last = P - 1;
  auto back_of = [&](std::size_t q, std::size_t r) {
    return static_cast<std::size_t>(back_[piece(q).cand_begin - cand_base_ + r]);
  };
  auto decide_from = [&](std::size_t q, std::size_t r) {  // pieces q..dp_final_ along the chain from (q, r)
    for (std::size_t s = q + 1; s-- > dp_final_;) {
      piece(s).sel = static_cast<int>(r);
      piece(s).n_sel = 1;
      if (s > dp_final_) r = back_of(s, r);
    }
    dp_final_ = q + 1;
  };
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
      for (std::size_t r : S) next.push_back(back_of(q, r));
      std::sort(next.begin(), next.end());
      next.erase(std::unique(next.begin(), next.end()), next.end());
      S.swap(next);
      --q;
    }
    if (found && q >= dp_final_) decide_from(q, S[0]);
    if (dp_lag_ == 0 || P - dp_final_ <= static_cast<std::size_t>(dp_lag_)) return;
    // Force: the best path so far decides the pieces older than dp_lag; disagreeing survivors die.
    const std::size_t f = last - static_cast<std::size_t>(dp_lag_);
    std::size_t best = 0;
    for (std::size_t r = 1; r < dcost_.size(); ++r) {
      if (dcost_[r] < dcost_[best]) best = r;
    }
    auto trace = [&](std::size_t r) {
      for (std::size_t s = last; s > f; --s) r = back_of(s, r);
      return r;
    };
    const std::size_t cf = trace(best);
    for (std::size_t r = 0; r < dcost_.size(); ++r) {
      if (dcost_[r] < kDead && trace(r) != cf) dcost_[r] = kDead;
    }
    forced_ += f + 1 - dp_final_;
    decide_from(f, cf);
  }
}

// -- blend and output ----------------------------------------------------------------------------

std::size_t GeneratorStream::lo(std::size_t i) const {
  if (i == 0) return 0;
  if (finished_ && i == ids_.size()) return total_frames_;
  const double v = std::ceil((b_[i] - b_[0]) * rate_ - 1e-9);
  std::size_t f = v <= 0.0 ? 0 : static_cast<std::size_t>(v);
  if (finished_) f = std::min(f, total_frames_);
  return f;
}

void GeneratorStream::blend_ready() {
  const std::size_t P = pieces(), N = ids_.size();
  std::vector<Map> maps;
  std::vector<double> v(K_);
  for (std::size_t p = blend_p_; p < P; ++p) {
    Piece& pc = piece(p);
    if (pc.n_sel == 0) break;  // dp: not decided yet (nor is any later piece)
    maps.clear();
    for (int s = 0; s < pc.n_sel; ++s) {
      const int rank = opt_.selection == kSelectKBest ? s : pc.sel;
      maps.push_back(make_map(pc, cand(pc.cand_begin + static_cast<std::size_t>(rank))));
    }
    const double inv_n = 1.0 / static_cast<double>(pc.n_sel);
    for (; pc.next_phone < pc.first + pc.len; ++pc.next_phone) {
      const auto i = static_cast<std::size_t>(pc.next_phone);
      if (!finished_ && i + 1 >= N) break;  // the newest phone may be the last: its window waits
      const int j = pc.next_phone - pc.first;
      int code = pc.codes[j];
      if ((code == kRise && i == 0) || (code == kFall && finished_ && i + 1 == N)) code = kFlat;
      const std::size_t a = lo(i), e = lo(i + 1);
      if (e > frame_base_ + wsum_.size()) {
        wsum_.resize(e - frame_base_, 0.0);
        acc_.resize(wsum_.size() * K_, 0.0);
      }
      const double b0 = b_[i], inv = 1.0 / (b_[i + 1] - b_[i]);
      for (std::size_t f = a; f < e; ++f) {
        const double t = frame_time(f);
        const double w = window_weight(code, (t - b0) * inv);
        if (w == 0.0) continue;
        std::fill(v.begin(), v.end(), 0.0);
        for (const Map& mp : maps) {
          sample(mp, t, j, tmp_.data());
          for (std::size_t c = 0; c < K_; ++c) v[c] += tmp_[c];
        }
        if (pc.n_sel > 1) {
          for (double& x : v) x *= inv_n;
        }
        double* acc = acc_.data() + (f - frame_base_) * K_;
        for (std::size_t c = 0; c < K_; ++c) acc[c] += w * v[c];
        wsum_[f - frame_base_] += w;
      }
    }
  }
  while (blend_p_ < P && piece(blend_p_).next_phone == piece(blend_p_).first + piece(blend_p_).len) ++blend_p_;
}

void GeneratorStream::emit() {
  std::size_t c;  // phones 0..c-1 complete
  if (finished_) {
    c = ids_.size();
  } else {
    c = static_cast<std::size_t>(units_);
    for (std::size_t p = blend_p_; p < pieces(); ++p) {
      const Piece& pc = piece(p);
      if (pc.next_phone < pc.first + pc.len) c = std::min(c, static_cast<std::size_t>(pc.next_phone));
    }
  }
  const std::size_t hi = c == 0 ? 0 : lo(c);
  if (hi > frame_base_ + wsum_.size()) {  // frames no piece covers (cannot happen with full cover)
    wsum_.resize(hi - frame_base_, 0.0);
    acc_.resize(wsum_.size() * K_, 0.0);
  }
  for (std::size_t f = final_frames_; f < hi; ++f) {
    const double* a = acc_.data() + (f - frame_base_) * K_;
    const double w = wsum_[f - frame_base_];
    const std::size_t at = ready_.size();
    if (w > 0.0) {
      const double inv = 1.0 / w;
      for (std::size_t k = 0; k < K_; ++k) ready_.push_back(static_cast<float>(a[k] * inv));
    } else if (f > 0 && at >= K_) {
      for (std::size_t k = 0; k < K_; ++k) ready_.push_back(ready_[at - K_ + k]);
    } else {
      for (std::size_t k = 0; k < K_; ++k) ready_.push_back(0.0f);
    }
  }
  final_frames_ = std::max(final_frames_, hi);
}

void GeneratorStream::trim() {
  if (final_frames_ - frame_base_ > kTrimFrames) {
    const std::size_t drop = final_frames_ - frame_base_;
    wsum_.erase(wsum_.begin(), wsum_.begin() + static_cast<std::ptrdiff_t>(drop));
    acc_.erase(acc_.begin(), acc_.begin() + static_cast<std::ptrdiff_t>(drop * K_));
    frame_base_ = final_frames_;
  }
  const std::size_t P = pieces();
  if (P == 0) return;
  const std::size_t keep = std::min(blend_p_, P - 1);
  if (keep - piece_base_ > kTrimPieces) {
    const std::size_t new_cand_base = piece(keep).cand_begin;
    const auto dc = static_cast<std::ptrdiff_t>(new_cand_base - cand_base_);
    cands_.erase(cands_.begin(), cands_.begin() + dc);
    costs_.erase(costs_.begin(), costs_.begin() + dc);
    back_.erase(back_.begin(), back_.begin() + dc);
    cand_base_ = new_cand_base;
    pieces_.erase(pieces_.begin(), pieces_.begin() + static_cast<std::ptrdiff_t>(keep - piece_base_));
    piece_base_ = keep;
  }
}

void GeneratorStream::finish() {
  if (finished_) return;
  const std::size_t N = ids_.size();
  if (N == 0) throw std::invalid_argument("the phone sequence is empty");
  total_frames_ = output_frames(b_.data(), N, rate_);
  if (N < 3) {
    // A monophone or a diphone: the one-call pipeline (nothing was emitted before).
    std::vector<float> out(total_frames_ * K_);
    GeneratorJob job;
    job.index = index_;
    job.phones = ids_.data();
    job.n_phones = N;
    job.bounds = b_.data();
    job.substitute = sub_;
    job.viseme = context_ ? vis_ : nullptr;
    job.options = opt_;
    job.out = out.data();
    job.out_frames = total_frames_;
    job.Run();
    finished_ = true;
    ready_.insert(ready_.end(), out.begin(), out.end());
    final_frames_ = total_frames_;
    return;
  }
  finished_ = true;
  if (opt_.selection == kSelectDp && dp_final_ < pieces()) {
    std::size_t best = 0;
    for (std::size_t r = 1; r < dcost_.size(); ++r) {
      if (dcost_[r] < dcost_[best]) best = r;
    }
    std::size_t r = best;
    for (std::size_t s = pieces(); s-- > dp_final_;) {
      piece(s).sel = static_cast<int>(r);
      piece(s).n_sel = 1;
      if (s > dp_final_) r = static_cast<std::size_t>(back_[piece(s).cand_begin - cand_base_ + r]);
    }
    dp_final_ = pieces();
  }
  blend_ready();
  emit();
}

std::size_t GeneratorStream::take(std::vector<float>& out) {
  const std::size_t n = K_ ? ready_.size() / K_ : 0;
  out.insert(out.end(), ready_.begin(), ready_.end());
  ready_.clear();
  taken_ += n;
  return n;
}

}  // namespace thinkhead
