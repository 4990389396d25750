#include "selection.h"

#include <stdexcept>
#include <vector>

#include "segment_index.h"

namespace thinkhead {

void viterbi_step(const std::int64_t* prev, std::size_t ca, const std::int64_t* pair,
                  const std::int64_t* unary, std::size_t cb, std::int64_t* D, std::int32_t* back) {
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

void viterbi(const std::int64_t* unary, const std::int32_t* counts, std::size_t n,
             const std::int64_t* pairwise, std::int32_t* choice) {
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

void join_costs(const double* A, std::size_t ca, const double* Bt, std::size_t cb, std::size_t dim,
                double scale, std::int64_t* out, double* acc) {
  for (std::size_t a = 0; a < ca; ++a) {
    for (std::size_t b = 0; b < cb; ++b) acc[b] = 0.0;
    const double* ar = A + a * dim;
    for (std::size_t d = 0; d < dim; ++d) {
      const double v = ar[d];
      const double* br = Bt + d * cb;
      for (std::size_t b = 0; b < cb; ++b) {
        const double diff = v - br[b];
        acc[b] += diff * diff;
      }
    }
    std::int64_t* o = out + a * cb;
    for (std::size_t b = 0; b < cb; ++b) o[b] = quantise_cost(scale * acc[b]);
  }
}

}  // namespace thinkhead
