#include "selection.h"

#include <cmath>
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

// Register-blocked: 2 rows of A x 4 columns of Bt at a time, each sum taken over d in order
// 0..dim-1 exactly as the plain loop does (so the results are bit-identical to it); the
// blocks keep the 8 sums in registers and use every loaded value 2 or 4 times.
void join_costs(const double* A, std::size_t ca, const double* Bt, std::size_t cb, std::size_t dim, double scale,
                std::int64_t* out, double* acc) {
  (void)acc;
  std::size_t a = 0;
  for (; a + 2 <= ca; a += 2) {
    const double* a0 = A + a * dim;
    const double* a1 = a0 + dim;
    std::int64_t* o0 = out + a * cb;
    std::int64_t* o1 = o0 + cb;
    std::size_t b = 0;
    for (; b + 4 <= cb; b += 4) {
      double s00 = 0, s01 = 0, s02 = 0, s03 = 0, s10 = 0, s11 = 0, s12 = 0, s13 = 0;
      const double* br = Bt + b;
      for (std::size_t d = 0; d < dim; ++d, br += cb) {
        const double v0 = a0[d], v1 = a1[d];
        const double b0 = br[0], b1 = br[1], b2 = br[2], b3 = br[3];
        double t;
        t = v0 - b0;
        s00 += t * t;
        t = v0 - b1;
        s01 += t * t;
        t = v0 - b2;
        s02 += t * t;
        t = v0 - b3;
        s03 += t * t;
        t = v1 - b0;
        s10 += t * t;
        t = v1 - b1;
        s11 += t * t;
        t = v1 - b2;
        s12 += t * t;
        t = v1 - b3;
        s13 += t * t;
      }
      o0[b] = detail::quantise(scale * s00);
      o0[b + 1] = detail::quantise(scale * s01);
      o0[b + 2] = detail::quantise(scale * s02);
      o0[b + 3] = detail::quantise(scale * s03);
      o1[b] = detail::quantise(scale * s10);
      o1[b + 1] = detail::quantise(scale * s11);
      o1[b + 2] = detail::quantise(scale * s12);
      o1[b + 3] = detail::quantise(scale * s13);
    }
    for (; b < cb; ++b) {
      double s0 = 0, s1 = 0;
      for (std::size_t d = 0; d < dim; ++d) {
        const double x = Bt[d * cb + b];
        double t = a0[d] - x;
        s0 += t * t;
        t = a1[d] - x;
        s1 += t * t;
      }
      o0[b] = detail::quantise(scale * s0);
      o1[b] = detail::quantise(scale * s1);
    }
  }
  for (; a < ca; ++a) {
    const double* ar = A + a * dim;
    std::int64_t* o = out + a * cb;
    for (std::size_t b = 0; b < cb; ++b) {
      double s0 = 0;
      for (std::size_t d = 0; d < dim; ++d) {
        const double t = ar[d] - Bt[d * cb + b];
        s0 += t * t;
      }
      o[b] = detail::quantise(scale * s0);
    }
  }
}

}  // namespace thinkhead
