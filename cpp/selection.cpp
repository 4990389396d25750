#include "selection.h"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "detail/cost.h"

namespace thinkhead {

void viterbi_step(const std::int64_t* prev, std::size_t ca, const std::int64_t* pair, const std::int64_t* unary,
                  std::size_t cb, std::int64_t* D, std::int32_t* back) {
  for (std::size_t b = 0; b < cb; ++b) {
    std::int64_t best = prev[0] + pair[b];
    std::int32_t arg = 0;
    for (std::size_t a = 1; a < ca; ++a) {
      const std::int64_t v = prev[a] + pair[a * cb + b];
      if (v < best) {
        best = v;
        arg = static_cast<std::int32_t>(a);
      }
    }
    D[b] = unary[b] + best;
    back[b] = arg;
  }
}

void viterbi(const std::int64_t* unary, const std::int32_t* counts, std::size_t n, const std::int64_t* pairwise,
             std::int32_t* choice) {
  if (n == 0) return;
  std::size_t total = 0;
  for (std::size_t j = 0; j < n; ++j) {
    if (counts[j] < 1) throw std::invalid_argument("every chain link needs at least one candidate");
    total += static_cast<std::size_t>(counts[j]);
  }
  std::vector<std::int64_t> D(total);
  std::vector<std::int32_t> back(total, 0);
  std::size_t off = 0, pair_off = 0;
  for (std::size_t b = 0; b < static_cast<std::size_t>(counts[0]); ++b) D[b] = unary[b];
  for (std::size_t j = 1; j < n; ++j) {
    const auto ca = static_cast<std::size_t>(counts[j - 1]), cb = static_cast<std::size_t>(counts[j]);
    viterbi_step(D.data() + off, ca, pairwise + pair_off, unary + off + ca, cb, D.data() + off + ca,
                 back.data() + off + ca);
    off += ca;
    pair_off += ca * cb;
  }
  const auto cl = static_cast<std::size_t>(counts[n - 1]);
  std::size_t arg = 0;
  for (std::size_t b = 1; b < cl; ++b) {
    if (D[off + b] < D[off + arg]) arg = b;
  }
  for (std::size_t j = n; j-- > 0;) {
    choice[j] = static_cast<std::int32_t>(arg);
    if (j > 0) {
      const std::size_t here = off + arg;
      off -= static_cast<std::size_t>(counts[j - 1]);
      arg = static_cast<std::size_t>(back[here]);
    }
  }
}

// GCC warns that a 32-byte vector passed by value changes the ABI without AVX: these helpers
// are internal and inlined.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace {

using V4d = double __attribute__((vector_size(32)));

inline V4d load4d(const double* p) {
  V4d v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

namespace plain {
#include "detail/join_kernel.inc"
}  // namespace plain

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define THINKHEAD_JOIN_AVX2 1
#pragma GCC push_options
#pragma GCC target("avx2")
namespace avx2 {
#include "detail/join_kernel.inc"
}  // namespace avx2
#pragma GCC pop_options
#else
#define THINKHEAD_JOIN_AVX2 0
#endif

}  // namespace

// The kernel in detail/join_kernel.inc; its AVX2 build where the CPU has it (the same values).
void join_costs(const double* A, std::size_t ca, const double* Bt, std::size_t cb, std::size_t dim, double scale,
                std::int64_t* out, double* acc) {
  (void)acc;
#if THINKHEAD_JOIN_AVX2
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2) return avx2::join_costs_body(A, ca, Bt, cb, dim, scale, out);
#endif
  plain::join_costs_body(A, ca, Bt, cb, dim, scale, out);
}

}  // namespace thinkhead
