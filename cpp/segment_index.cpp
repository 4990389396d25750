#include "segment_index.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "detail/cost.h"

namespace thinkhead {

namespace {

constexpr std::uint32_t kEmpty = 0xFFFFFFFFu;

inline std::uint32_t hash_key(std::uint32_t key) { return key * 0x9E3779B1u; }

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("motion database: " + what); }

}  // namespace

std::int64_t quantise_cost(double c) { return detail::quantise(c); }

std::uint32_t pack_key(int level, const std::uint8_t* ids) {
  std::uint32_t key = static_cast<std::uint32_t>(level) << 18;
  for (int j = 0; j < level; ++j) key |= static_cast<std::uint32_t>(ids[j]) << (12 - 6 * j);
  return key;
}

void validate_db_view(const MotionDbView& db) {
  if (db.n_sentences == 0) fail("no sentences");
  if (!db.phone_offsets || !db.offsets || !db.variance || !db.pcs) fail("missing arrays");
  if (db.n_pcs == 0) fail("no PCs");
  if (!(db.rate > 0.0) || !std::isfinite(db.rate)) fail("rate must be positive");
  if (db.phone_offsets[0] != 0 || db.offsets[0] != 0) fail("offsets must start at 0");
  for (std::size_t s = 0; s < db.n_sentences; ++s) {
    if (db.phone_offsets[s + 1] <= db.phone_offsets[s]) {
      fail("sentence " + std::to_string(s) + " has no phones");
    }
    if (db.offsets[s + 1] <= db.offsets[s]) fail("sentence " + std::to_string(s) + " has no frames");
  }
  if (static_cast<std::size_t>(db.phone_offsets[db.n_sentences]) != db.n_phones) {
    fail("phone_offsets do not end at the number of phones");
  }
  if (static_cast<std::size_t>(db.offsets[db.n_sentences]) != db.n_frames) {
    fail("offsets do not end at the number of 300 Hz frames");
  }
  for (std::size_t q = 0; q < db.n_phones; ++q) {
    if (db.phone_id[q] >= kNumPhones) fail("phone id out of range at phone " + std::to_string(q));
  }
  for (std::size_t k = 0; k < db.n_pcs; ++k) {
    if (!std::isfinite(db.variance[k])) fail("non-finite PC variance");
  }
  for (std::size_t e = 0; e < db.n_entries; ++e) {
    const int level = db.seg_level[e];
    const std::int32_t first = db.seg_first[e];
    if (level < 1 || level > 3) fail("segment level out of 1..3 at entry " + std::to_string(e));
    if (first < 0 || static_cast<std::size_t>(first) + level > db.n_phones) {
      fail("segment phones out of range at entry " + std::to_string(e));
    }
    for (int j = 0; j < 3; ++j) {
      if (!std::isfinite(db.seg_vector[3 * e + j])) fail("non-finite segment vector at entry " + std::to_string(e));
    }
  }
}

SegmentIndex::SegmentIndex(const MotionDbView& db, const std::uint8_t* exclude) : db_(db) {
  validate_db_view(db_);
  const std::size_t Q = db_.n_phones, E = db_.n_entries, S = db_.n_sentences;
  phone_sentence_.resize(Q);
  for (std::size_t s = 0; s < S; ++s) {
    for (auto q = db_.phone_offsets[s]; q < db_.phone_offsets[s + 1]; ++q) {
      phone_sentence_[static_cast<std::size_t>(q)] = static_cast<std::int32_t>(s);
    }
  }
  // Hash table sized for the worst case (every entry its own key), load <= 1/2.
  std::size_t cap = 16;
  while (cap < 2 * E) cap <<= 1;
  mask_ = static_cast<std::uint32_t>(cap - 1);
  table_key_.assign(cap, kEmpty);
  table_group_.assign(cap, 0);
  std::vector<std::uint32_t> entry_group(E, kEmpty);
  std::vector<std::uint32_t> counts;
  counts.reserve(1024);
  for (std::size_t e = 0; e < E; ++e) {
    const int level = db_.seg_level[e];
    const auto first = static_cast<std::size_t>(db_.seg_first[e]);
    const std::int32_t s = phone_sentence_[first];
    if (phone_sentence_[first + level - 1] != s) {
      fail("segment crosses a sentence boundary at entry " + std::to_string(e));
    }
    if (exclude && exclude[s]) continue;
    // The warp needs strictly increasing source knots.
    bool ok = db_.phone_end[first + level - 1] > db_.phone_start[first + level - 1];
    for (int j = 1; j < level; ++j) ok = ok && db_.phone_start[first + j] > db_.phone_start[first + j - 1];
    if (!ok) {
      ++skipped_;
      continue;
    }
    const std::uint32_t key = pack_key(level, db_.phone_id + first);
    std::uint32_t slot = hash_key(key) & mask_;
    while (table_key_[slot] != kEmpty && table_key_[slot] != key) slot = (slot + 1) & mask_;
    if (table_key_[slot] == kEmpty) {
      table_key_[slot] = key;
      table_group_[slot] = static_cast<std::uint32_t>(counts.size());
      counts.push_back(0);
    }
    const std::uint32_t g = table_group_[slot];
    entry_group[e] = g;
    ++counts[g];
    if (level == 1) present_[db_.phone_id[first]] = true;
  }
  group_begin_.assign(counts.size() + 1, 0);
  for (std::size_t g = 0; g < counts.size(); ++g) group_begin_[g + 1] = group_begin_[g] + counts[g];
  entries_.resize(group_begin_.back());
  std::vector<std::uint32_t> fill(group_begin_.begin(), group_begin_.end() - 1);
  for (std::size_t e = 0; e < E; ++e) {
    if (entry_group[e] != kEmpty) entries_[fill[entry_group[e]]++] = static_cast<std::int32_t>(e);
  }
  vectors_.resize(3 * entries_.size());
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    std::copy(db_.seg_vector + 3 * static_cast<std::size_t>(entries_[i]),
              db_.seg_vector + 3 * static_cast<std::size_t>(entries_[i]) + 3, vectors_.begin() + 3 * i);
  }
}

const float* SegmentIndex::vectors_of(EntrySpan span) const {
  const std::int32_t* b = entries_.data();
  // Pointer comparison through integers: span may point into any array.
  const auto p = reinterpret_cast<std::uintptr_t>(span.data), lo = reinterpret_cast<std::uintptr_t>(b),
             hi = reinterpret_cast<std::uintptr_t>(b + entries_.size());
  if (span.size == 0 || p < lo || p + span.size * sizeof(std::int32_t) > hi) return nullptr;
  return vectors_.data() + 3 * static_cast<std::size_t>(span.data - b);
}

std::size_t SegmentIndex::find_group(std::uint32_t key) const {
  std::uint32_t slot = hash_key(key) & mask_;
  while (table_key_[slot] != kEmpty) {
    if (table_key_[slot] == key) return table_group_[slot];
    slot = (slot + 1) & mask_;
  }
  return static_cast<std::size_t>(-1);
}

EntrySpan SegmentIndex::lookup(int level, const std::uint8_t* ids) const {
  if (level < 1 || level > 3) throw std::invalid_argument("level must be 1, 2 or 3");
  for (int j = 0; j < level; ++j) {
    if (ids[j] >= kNumPhones) throw std::invalid_argument("phone id out of range");
  }
  const std::size_t g = find_group(pack_key(level, ids));
  if (g == static_cast<std::size_t>(-1)) return {};
  return {entries_.data() + group_begin_[g], group_begin_[g + 1] - group_begin_[g]};
}

std::size_t SegmentIndex::within(int level, EntrySpan span, const double* tv, double tol,
                                 std::vector<std::int32_t>& out) const {
  std::size_t n = 0;
  const float* gv = vectors_of(span);
  for (std::size_t i = 0; i < span.size; ++i) {
    const float* ev = gv ? gv + 3 * i : db_.seg_vector + 3 * static_cast<std::size_t>(span.data[i]);
    bool ok = true;
    for (int j = 0; j < level; ++j) ok = ok && std::fabs(static_cast<double>(ev[j]) - tv[j]) <= tol;
    if (ok) {
      out.push_back(span.data[i]);
      ++n;
    }
  }
  return n;
}

std::size_t SegmentIndex::nearest(int level, EntrySpan span, const double* tv, double tau, std::size_t cap,
                                  std::vector<std::int32_t>& out, std::vector<std::int64_t>& costs,
                                  std::vector<std::pair<std::int64_t, std::int32_t>>& scratch,
                                  const ContextTerm* context) const {
  scratch.resize(span.size);
  const bool ctx = context && context->table && (context->weight > 0.0 || context->weight2 > 0.0);
  const float* gv = vectors_of(span);
  for (std::size_t i = 0; i < span.size; ++i) {
    const std::int32_t e = span.data[i];
    const float* ev = gv ? gv + 3 * i : db_.seg_vector + 3 * static_cast<std::size_t>(e);
    std::int64_t q = detail::quantise(target_cost(level, ev, tv, tau));
    if (ctx) q += context_cost(e, *context);
    scratch[i] = {q, e};
  }
  // The cap smallest (cost, entry) pairs, sorted; the pairs are distinct (one per entry), so
  // selecting then sorting gives what a full sort's first cap would.
  const std::size_t n = std::min(cap, scratch.size());
  if (n < scratch.size()) {
    std::nth_element(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(n), scratch.end());
  }
  std::sort(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(n));
  for (std::size_t i = 0; i < n; ++i) {
    costs.push_back(scratch[i].first);
    out.push_back(scratch[i].second);
  }
  return n;
}

std::int64_t SegmentIndex::context_cost(std::int32_t entry, const ContextTerm& context) const {
  const auto f = static_cast<std::int64_t>(db_.seg_first[entry]);
  const std::int64_t last = f + db_.seg_level[entry] - 1;
  const auto s = static_cast<std::size_t>(phone_sentence_[static_cast<std::size_t>(f)]);
  const std::int64_t lo = db_.phone_offsets[s], hi = db_.phone_offsets[s + 1];
  // The source phone at index q of the database (SIL outside the entry's sentence).
  auto src = [&](std::int64_t q) -> int { return q >= lo && q < hi ? db_.phone_id[q] : 0; };
  const float* T = context.table;
  auto term = [&](int target, std::int64_t q) -> double {
    return target >= 0 ? static_cast<double>(T[target * kNumPhones + src(q)]) : 0.0;
  };
  std::int64_t cost = 0;
  if (context.weight > 0.0) {
    cost += detail::quantise(context.weight * (term(context.left, f - 1) + term(context.right, last + 1)));
  }
  if (context.weight2 > 0.0) {
    cost += detail::quantise(context.weight2 * (term(context.left2, f - 2) + term(context.right2, last + 2)));
  }
  return cost;
}

int SegmentIndex::viseme_mismatches(std::int32_t entry, const std::uint8_t* vis, int left, int right) const {
  const auto f = static_cast<std::int64_t>(db_.seg_first[entry]);
  const std::int64_t last = f + db_.seg_level[entry] - 1;
  const auto s = static_cast<std::size_t>(phone_sentence_[static_cast<std::size_t>(f)]);
  const int lc = f > db_.phone_offsets[s] ? vis[db_.phone_id[f - 1]] : vis[0];
  const int rc = last + 1 < db_.phone_offsets[s + 1] ? vis[db_.phone_id[last + 1]] : vis[0];
  return (left >= 0 && lc != left ? 1 : 0) + (right >= 0 && rc != right ? 1 : 0);
}

}  // namespace thinkhead
