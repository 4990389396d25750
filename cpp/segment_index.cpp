#include "segment_index.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "detail/cost.h"

namespace thinkhead {

namespace {

constexpr std::uint32_t kEmpty = 0xFFFFFFFFu;

inline std::uint32_t hash_key(std::uint32_t key) { return key * 0x9E3779B1u; }

// The first i in [l, h) with pred(i), for a pred false then true over the range.
template <class Pred>
std::uint32_t first_where(std::uint32_t l, std::uint32_t h, Pred pred) {
  while (l < h) {
    const std::uint32_t m = l + (h - l) / 2;
    if (pred(m)) {
      h = m;
    } else {
      l = m + 1;
    }
  }
  return l;
}

// A finite float's bits as an unsigned integer in the float's order (-0 and +0 alike).
inline std::uint32_t ordered_bits(float v) {
  if (v == 0.0f) v = 0.0f;
  std::uint32_t u;
  std::memcpy(&u, &v, sizeof u);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}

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
  // The search order (segment_index.h): per group, its positions sorted by (distance-1
  // neighbours for levels 1 and 2, first vector component, entry), then the buckets.
  const std::size_t n_pos = entries_.size(), G = counts.size();
  std::vector<Neighbours> nb(n_pos);
  for (std::size_t i = 0; i < n_pos; ++i) nb[i] = neighbours_of(entries_[i]);
  // One 64-bit sort key per position, so the sort compares integers instead of chasing
  // entries: the context key (11 bits), the first vector component as an order-preserving
  // integer (32 bits) and the offset in the group (21 bits), the same order as comparing the
  // three in turn.
  static_assert(kNumPhones * kNumPhones <= (1 << 11), "the context key must fit in 11 bits");
  std::vector<std::uint64_t> sort_keys;
  sorted_.resize(n_pos);
  sorted_vectors_.resize(3 * n_pos);
  sorted_neighbours_.resize(n_pos);
  group_bucket_.assign(G + 1, 0);
  bucket_begin_.clear();
  for (std::size_t g = 0; g < G; ++g) {
    const std::uint32_t a = group_begin_[g], z = group_begin_[g + 1];
    if (z - a > (1u << 21)) fail("a segment group has more than 2^21 entries");
    const bool by_context = db_.seg_level[entries_[a]] <= 2;
    auto key = [&](std::uint32_t i) -> std::uint64_t {
      return by_context ? static_cast<std::uint64_t>(nb[i].left * kNumPhones + nb[i].right) : 0;
    };
    sort_keys.resize(z - a);
    for (std::uint32_t i = a; i < z; ++i) {
      sort_keys[i - a] =
          key(i) << 53 |
          static_cast<std::uint64_t>(ordered_bits(db_.seg_vector[3 * static_cast<std::size_t>(entries_[i])])) << 21 |
          (i - a);
    }
    std::sort(sort_keys.begin(), sort_keys.end());
    group_bucket_[g] = static_cast<std::uint32_t>(bucket_begin_.size());
    for (std::uint32_t i = a; i < z; ++i) {
      const std::uint64_t k = sort_keys[i - a];
      const std::uint32_t o = a + static_cast<std::uint32_t>(k & ((1u << 21) - 1));
      if (i == a || (k >> 53) != (sort_keys[i - a - 1] >> 53)) bucket_begin_.push_back(i);
      sorted_[i] = entries_[o];
      std::copy(db_.seg_vector + 3 * static_cast<std::size_t>(entries_[o]),
                db_.seg_vector + 3 * static_cast<std::size_t>(entries_[o]) + 3, sorted_vectors_.begin() + 3 * i);
      sorted_neighbours_[i] = nb[o];
    }
  }
  group_bucket_[G] = static_cast<std::uint32_t>(bucket_begin_.size());
  bucket_begin_.push_back(static_cast<std::uint32_t>(n_pos));
}

SegmentIndex::Neighbours SegmentIndex::neighbours_of(std::int32_t entry) const {
  const auto f = static_cast<std::int64_t>(db_.seg_first[entry]);
  const std::int64_t last = f + db_.seg_level[entry] - 1;
  const auto s = static_cast<std::size_t>(phone_sentence_[static_cast<std::size_t>(f)]);
  const std::int64_t lo = db_.phone_offsets[s], hi = db_.phone_offsets[s + 1];
  // The source phone at index q of the database (SIL outside the entry's sentence).
  auto src = [&](std::int64_t q) -> std::uint8_t { return q >= lo && q < hi ? db_.phone_id[q] : 0; };
  return {src(f - 1), src(last + 1), src(f - 2), src(last + 2)};
}

std::ptrdiff_t SegmentIndex::position_of(EntrySpan span) const {
  const std::int32_t* b = entries_.data();
  // Pointer comparison through integers: span may point into any array.
  const auto p = reinterpret_cast<std::uintptr_t>(span.data), lo = reinterpret_cast<std::uintptr_t>(b),
             hi = reinterpret_cast<std::uintptr_t>(b + entries_.size());
  if (span.size == 0 || p < lo || p + span.size * sizeof(std::int32_t) > hi) return -1;
  return static_cast<std::ptrdiff_t>((p - lo) / sizeof(std::int32_t));
}

std::ptrdiff_t SegmentIndex::group_of(EntrySpan span) const {
  const std::ptrdiff_t pos = position_of(span);
  if (pos < 0) return -1;
  const auto it = std::upper_bound(group_begin_.begin(), group_begin_.end(), static_cast<std::uint32_t>(pos));
  const std::ptrdiff_t g = (it - group_begin_.begin()) - 1;
  if (g < 0 || static_cast<std::size_t>(g) + 1 >= group_begin_.size()) return -1;
  const auto gi = static_cast<std::size_t>(g);
  if (group_begin_[gi] != static_cast<std::uint32_t>(pos) || group_begin_[gi + 1] - group_begin_[gi] != span.size)
    return -1;
  return g;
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
  auto near = [&](const float* ev) {
    bool ok = true;
    for (int j = 0; j < level; ++j) ok = ok && std::fabs(static_cast<double>(ev[j]) - tv[j]) <= tol;
    return ok;
  };
  const std::size_t start = out.size();
  const std::ptrdiff_t g = group_of(span);
  if (g < 0) {
    for (std::size_t i = 0; i < span.size; ++i) {
      if (near(db_.seg_vector + 3 * static_cast<std::size_t>(span.data[i]))) out.push_back(span.data[i]);
    }
    return out.size() - start;
  }
  // A group: in each bucket the entries whose first component d = v[0] - tv[0] has |d| <= tol
  // are one run (d is monotone in v[0], and so is its rounding), found by bisection; then the
  // other components, and the entries put back in span (entry) order.
  const float* V = sorted_vectors_.data();
  for (std::uint32_t b = group_bucket_[g]; b < group_bucket_[g + 1]; ++b) {
    const std::uint32_t lo = bucket_begin_[b], hi = bucket_begin_[b + 1];
    const std::uint32_t from =
        first_where(lo, hi, [&](std::uint32_t i) { return static_cast<double>(V[3 * i]) - tv[0] >= -tol; });
    const std::uint32_t to =
        first_where(from, hi, [&](std::uint32_t i) { return static_cast<double>(V[3 * i]) - tv[0] > tol; });
    for (std::uint32_t i = from; i < to; ++i) {
      if (near(V + 3 * i)) out.push_back(sorted_[i]);
    }
  }
  std::sort(out.begin() + static_cast<std::ptrdiff_t>(start), out.end());
  return out.size() - start;
}

namespace {

// The context term's table rows as doubles, one per target neighbour (all 0 for a side not
// counted), so that an entry's term is two lookups by its source neighbours: the same values
// context_cost adds (its `term`), in the same order.
struct ContextRows {
  double left[kNumPhones], right[kNumPhones], left2[kNumPhones], right2[kNumPhones];
  void fill(const ContextTerm& c) {
    auto row = [&](int target, double* out) {
      for (int s = 0; s < kNumPhones; ++s)
        out[s] = target >= 0 ? static_cast<double>(c.table[target * kNumPhones + s]) : 0.0;
    };
    row(c.left, left);
    row(c.right, right);
    row(c.left2, left2);
    row(c.right2, right2);
  }
};

}  // namespace

std::size_t SegmentIndex::nearest(int level, EntrySpan span, const double* tv, double tau, std::size_t cap,
                                  std::vector<std::int32_t>& out, std::vector<std::int64_t>& costs,
                                  std::vector<std::pair<std::int64_t, std::int32_t>>& scratch,
                                  const ContextTerm* context) const {
  using Pair = std::pair<std::int64_t, std::int32_t>;
  const std::size_t n = std::min(cap, span.size);
  if (n == 0) return 0;
  const bool ctx = context && context->table && (context->weight > 0.0 || context->weight2 > 0.0);
  const double w1 = ctx ? context->weight : 0.0, w2 = ctx ? context->weight2 : 0.0;
  // The n smallest (cost, entry) pairs, whatever the order the entries are scored in: a
  // buffer of the pairs that may still rank, cut back to its n smallest (nth_element) when it
  // first holds n, then whenever it holds 2n; `worst` is then the n-th smallest pair so far, and only a pair before it
  // can rank (it only improves, and the pairs are distinct, one per entry, so the n kept are the set a full sort's
  // first n would be). Every cost is a sum of terms >= 0, so a lower bound that already ranks after `worst` rules an
  // entry out.
  // The buffer: scratch's first m pairs (grown, never shrunk: no per-call initialisation).
  if (scratch.size() < (ctx ? 2 * n : span.size)) scratch.resize(ctx ? 2 * n : span.size);
  Pair* const buf = scratch.data();
  std::size_t m = 0;
  Pair worst{std::numeric_limits<std::int64_t>::max(), std::numeric_limits<std::int32_t>::max()};
  auto cut = [&] {
    std::nth_element(buf, buf + (n - 1), buf + m);
    m = n;
    worst = buf[n - 1];
  };
  auto offer = [&](std::int64_t q, std::int32_t e) {
    if (!(Pair{q, e} < worst)) return;
    buf[m++] = Pair{q, e};
    // the first cut at n (from then on `worst` bounds the search), the others at 2n
    if (m == (worst.first == std::numeric_limits<std::int64_t>::max() ? n : 2 * n)) cut();
  };
  std::ptrdiff_t g = group_of(span);
  // A triphone group's buckets are not split by neighbours: with a context term (which the
  // generator never gives a triphone) it is scored as any list.
  if (g >= 0 && ctx && db_.seg_level[span.data[0]] > 2) g = -1;
  if (g < 0 || !ctx) {
    // Without a context term (triphones; the cost off) every entry is scored, in one pass over
    // a group's contiguous vectors (the buckets' order: the kept set does not depend on it),
    // and so is any other list of entries (an exact match's, a restriction's).
    const auto a = g >= 0 ? group_begin_[static_cast<std::size_t>(g)] : 0u;
    for (std::size_t i = 0; i < span.size; ++i) {
      const std::int32_t e = g >= 0 ? sorted_[a + i] : span.data[i];
      const float* ev =
          g >= 0 ? sorted_vectors_.data() + 3 * (a + i) : db_.seg_vector + 3 * static_cast<std::size_t>(e);
      std::int64_t q = detail::quantise(target_cost(level, ev, tv, tau));
      if (!ctx) {  // every pair kept, cut once at the end: no branch a pair
        buf[m++] = Pair{q, e};
        continue;
      }
      if (!(Pair{q, e} < worst)) continue;
      q += context_cost(e, *context);
      offer(q, e);
    }
  } else {
    // A group: bucket by bucket (segment_index.h), each bucket's distance-1 context cost c1 the
    // same for all its entries, the buckets in increasing c1 (so that the heap fills with good
    // pairs first; once c1 alone ranks after the top, so does every later bucket). In a bucket,
    // outward from the target's first component: the target cost's first term, monotone in the
    // distance of v[0] from tv[0] on each side, bounds the rest of that side.
    ContextRows rows;
    if (ctx) rows.fill(*context);
    const std::uint32_t b0 = group_bucket_[g], b1 = group_bucket_[g + 1];
    Pair small[64];
    std::vector<Pair> large;
    Pair* order = small;
    if (b1 - b0 > 64) {
      large.resize(b1 - b0);
      order = large.data();
    }
    const std::size_t nb = b1 - b0;
    for (std::uint32_t b = b0; b < b1; ++b) {
      std::int64_t c1 = 0;
      if (w1 > 0.0) {
        const Neighbours& k = sorted_neighbours_[bucket_begin_[b]];
        c1 = detail::quantise(w1 * (rows.left[k.left] + rows.right[k.right]));
      }
      order[b - b0] = {c1, static_cast<std::int32_t>(b)};
    }
    if (w1 > 0.0) std::sort(order, order + nb);
    const float* V = sorted_vectors_.data();
    const double t0 = tv[0];
    for (std::size_t o = 0; o < nb; ++o) {
      const std::int64_t c1 = order[o].first;
      if (c1 > worst.first) break;
      const auto b = static_cast<std::uint32_t>(order[o].second);
      const std::uint32_t lo = bucket_begin_[b], hi = bucket_begin_[b + 1];
      const std::uint32_t split =
          first_where(lo, hi, [&](std::uint32_t i) { return static_cast<double>(V[3 * i]) >= t0; });
      // Outward from the split, the nearer side first (so that the heap fills with the
      // bucket's best): `first` is target_cost's first term alone, monotone on each side.
      auto bound = [&](std::uint32_t i) {
        const double d = (static_cast<double>(V[3 * i]) - t0) / tau;
        return detail::quantise(d * d);
      };
      constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::max();
      std::uint32_t r = split, l = split;  // the next on the right: r; on the left: l - 1
      std::int64_t br = r < hi ? bound(r) : kNone, bl = l > lo ? bound(l - 1) : kNone;
      for (;;) {
        const bool right = br <= bl;
        const std::int64_t first = right ? br : bl;
        if (first == kNone || first + c1 > worst.first) break;
        const std::uint32_t i = right ? r : l - 1;
        if (right) {
          ++r;
          br = r < hi ? bound(r) : kNone;
        } else {
          --l;
          bl = l > lo ? bound(l - 1) : kNone;
        }
        const std::int32_t e = sorted_[i];
        std::int64_t q = (level == 1 ? first : detail::quantise(target_cost(level, V + 3 * i, tv, tau))) + c1;
        if (!(Pair{q, e} < worst)) continue;
        if (w2 > 0.0) {
          const Neighbours& k = sorted_neighbours_[i];
          q += detail::quantise(w2 * (rows.left2[k.left2] + rows.right2[k.right2]));
        }
        offer(q, e);
      }
    }
  }
  if (m > n) cut();
  std::sort(buf, buf + m);
  for (std::size_t i = 0; i < n; ++i) {
    costs.push_back(buf[i].first);
    out.push_back(buf[i].second);
  }
  return n;
}

std::int64_t SegmentIndex::context_cost(std::int32_t entry, const ContextTerm& context) const {
  const Neighbours nb = neighbours_of(entry);
  const float* T = context.table;
  auto term = [&](int target, int source) -> double {
    return target >= 0 ? static_cast<double>(T[target * kNumPhones + source]) : 0.0;
  };
  std::int64_t cost = 0;
  if (context.weight > 0.0) {
    cost += detail::quantise(context.weight * (term(context.left, nb.left) + term(context.right, nb.right)));
  }
  if (context.weight2 > 0.0) {
    cost += detail::quantise(context.weight2 * (term(context.left2, nb.left2) + term(context.right2, nb.right2)));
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
