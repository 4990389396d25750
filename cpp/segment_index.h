// The segment index of a motion database: lookup of mono-, di- and triphone entries by
// phone names, and search of an entry list by onset-duration vector.
//
// The index does not own or copy the database: it keeps pointers into the caller's arrays
// (the bindings keep the numpy arrays alive). Building it is O(entries): one pass packs
// each entry's phone ids into a key, an open-addressing hash map (power-of-two capacity,
// linear probing) maps key -> group, and a counting scatter lays every group's entries out
// contiguously in entry order. Lookups are one hash probe; no std::map anywhere.
//
// Keys: level << 18 | p0 << 12 | p1 << 6 | p2 (6 bits a phone: 40 canonical phones),
// unused phone slots 0.
//
// Searches (nearest, within) of a lookup's group do not score every entry: the index keeps each
// group in a search order (buckets of equal source neighbours at distance 1 for mono- and
// diphones, sorted by the first vector component inside a bucket; built once, O(E log E)).
// nearest visits the buckets in increasing distance-1 context cost and each outward from the
// target's first component, and stops where a lower bound of the cost (that context cost plus
// the target cost's first term, both exact parts of the sum) already ranks after the cap-th
// best so far: the same cap candidates, in the same order, as ranking every entry (ties
// included: a bound equal to the cap-th cost does not stop the search). within bisects each
// bucket for the run within tol of the first component. Free text, where most phones are
// served by monophone groups of hundreds to thousands of entries, scores about a third of
// them (docs/performance.md, "Free text").
//
// Costs are compared as integers: a cost c >= 0 (double) is clamped to kCostClamp and
// rounded to multiples of kCostQuantum (quantise_cost). Sums of quantised costs are exact,
// so the C++ kernels and their numpy twins make the same choices (ties go to the lower
// candidate rank, then the lower entry index) although their floating-point sums differ in
// the last bits.
#pragma once
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace thinkhead {

constexpr int kNumPhones = 40;  // thinkhead_native.phones.PHONES (SIL + 39 ARPAbet)
constexpr double kCostClamp = 1e4;
constexpr double kCostQuantum = 1.0 / 1073741824.0;  // 2^-30

std::int64_t quantise_cost(double c);

// Non-owning view of a MotionDatabase's arrays (all C-contiguous).
struct MotionDbView {
  const std::uint8_t* phone_id = nullptr;  // (Q,)
  const float* phone_start = nullptr;      // (Q,) s from the start of its sentence
  const float* phone_end = nullptr;        // (Q,)
  std::size_t n_phones = 0;
  const std::int64_t* phone_offsets = nullptr;  // (S+1,)
  std::size_t n_sentences = 0;
  const std::uint8_t* seg_level = nullptr;  // (E,) 1..3
  const std::int32_t* seg_first = nullptr;  // (E,)
  const float* seg_vector = nullptr;        // (E, 3)
  std::size_t n_entries = 0;
  const float* pcs = nullptr;  // (F, K) at `rate`
  std::size_t n_frames = 0, n_pcs = 0;
  const std::int64_t* offsets = nullptr;  // (S+1,) rows of pcs
  const float* variance = nullptr;        // (K,)
  double rate = 300.0;
};

// Throws std::invalid_argument naming the first inconsistency.
void validate_db_view(const MotionDbView& db);

std::uint32_t pack_key(int level, const std::uint8_t* ids);

// Target cost of entry vector `ev` against target vector `tv`: sum over the first `level`
// components of ((ev[j] - tv[j]) / tau)^2.
// Inline: nearest() calls it for every candidate of every piece.
inline double target_cost(int level, const float* ev, const double* tv, double tau) {
  double c = 0.0;
  for (int j = 0; j < level; ++j) {
    const double d = (static_cast<double>(ev[j]) - tv[j]) / tau;
    c += d * d;
  }
  return c;
}

// The context term of the target cost (unit selection's "context" cost): each outer
// neighbour of an entry in its source sentence (the phones before its first and after its
// last, at distance 1 and 2; SIL beyond a sentence's edge) is compared with the target's
// neighbour there by a phone-pair table (kNumPhones x kNumPhones, target phone a row, source
// phone b column: 0 for a match, up to 1); the entry costs `weight` times the sum of the
// distance-1 values plus `weight2` times the sum of the distance-2 values, each sum
// quantised on its own and added to the quantised vector cost before the ranking.
struct ContextTerm {
  const float* table = nullptr;  // (kNumPhones * kNumPhones,) row-major
  double weight = 0.0, weight2 = 0.0;
  // The target's neighbours (phone ids) at distance 1 and 2 on each side; -1: not counted.
  int left = 0, right = 0, left2 = -1, right2 = -1;
};

struct EntrySpan {
  const std::int32_t* data = nullptr;
  std::size_t size = 0;
};

class SegmentIndex {
 public:
  // `exclude` (n_sentences flags, or null): sentences whose entries are left out.
  SegmentIndex(const MotionDbView& db, const std::uint8_t* exclude);

  const MotionDbView& db() const { return db_; }
  // All indexed entries with these phone ids, in entry order (empty span when none).
  EntrySpan lookup(int level, const std::uint8_t* ids) const;
  // Whether the phone has a monophone entry (i.e. the indexed sentences contain it).
  bool present(int phone) const { return phone >= 0 && phone < kNumPhones && present_[phone]; }
  std::int32_t sentence_of_phone(std::size_t q) const { return phone_sentence_[q]; }
  std::size_t n_keys() const { return group_begin_.size() ? group_begin_.size() - 1 : 0; }
  std::size_t n_indexed() const { return entries_.size(); }
  std::size_t n_skipped() const { return skipped_; }

  // Entries of `span` whose vector is within `tol` of `tv` in each of the first `level`
  // components, in span order, appended to `out`. Returns the number appended.
  std::size_t within(int level, EntrySpan span, const double* tv, double tol, std::vector<std::int32_t>& out) const;
  // The `cap` entries of `span` with the lowest quantised target cost (ties: lower entry
  // index), best first, appended to `out` (and their costs to `costs`). Returns the number.
  // `scratch` is the caller's (so that one index serves several threads). `context`
  // (optional): the context term added to each entry's cost.
  std::size_t nearest(int level, EntrySpan span, const double* tv, double tau, std::size_t cap,
                      std::vector<std::int32_t>& out, std::vector<std::int64_t>& costs,
                      std::vector<std::pair<std::int64_t, std::int32_t>>& scratch,
                      const ContextTerm* context = nullptr) const;
  // The entry's quantised context cost (ContextTerm).
  std::int64_t context_cost(std::int32_t entry, const ContextTerm& context) const;
  // Number (0..2) of the entry's source outer neighbours whose viseme class (`viseme`, kNumPhones
  // classes) differs from the target's `left` / `right` class (-1: that side not counted); the
  // coverage-matched evaluation's restriction reads it (detail::restrict_entries).
  int viseme_mismatches(std::int32_t entry, const std::uint8_t* viseme, int left, int right) const;

 private:
  std::size_t find_group(std::uint32_t key) const;
  // The position of a span inside entries_ (a lookup's), else -1; the group whose entries the
  // span is exactly (a lookup's), else -1.
  std::ptrdiff_t position_of(EntrySpan span) const;
  std::ptrdiff_t group_of(EntrySpan span) const;

  // An entry's source outer neighbours (phone ids; SIL beyond its sentence's edges).
  struct Neighbours {
    std::uint8_t left, right, left2, right2;
  };
  Neighbours neighbours_of(std::int32_t entry) const;

  // The search order of a group (nearest, within): its entries sorted by their source
  // neighbours at distance 1 (mono- and diphone groups: the part of the context cost that
  // needs no more than them) and, within one pair of those (a bucket), by the first component
  // of the onset-duration vector, then by entry. Beside each entry of that order its vector
  // and its neighbours, so that a search reads contiguous runs. Buckets are numbered over all
  // groups in order: group g has buckets group_bucket_[g] .. group_bucket_[g + 1] - 1, bucket
  // b the positions bucket_begin_[b] .. bucket_begin_[b + 1] - 1 (positions as in entries_).
  std::vector<std::int32_t> sorted_;
  std::vector<float> sorted_vectors_;  // 3 a position
  std::vector<Neighbours> sorted_neighbours_;
  std::vector<std::uint32_t> bucket_begin_;  // buckets + 1
  std::vector<std::uint32_t> group_bucket_;  // groups + 1

  MotionDbView db_;
  std::vector<std::int32_t> phone_sentence_;
  std::vector<std::uint32_t> table_key_;  // hash slots: key or kEmpty
  std::vector<std::uint32_t> table_group_;
  std::uint32_t mask_ = 0;
  std::vector<std::uint32_t> group_begin_;  // groups + 1
  std::vector<std::int32_t> entries_;
  bool present_[kNumPhones] = {};
  std::size_t skipped_ = 0;
};

}  // namespace thinkhead
