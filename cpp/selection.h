// Candidate selection over a chain of segments: integer (quantised) costs, Viterbi, join costs.
//
// Every cost here is an int64 from quantise_cost (segment_index.h), so sums are exact and
// ties are broken the same way everywhere: the lowest candidate rank wins.
#pragma once
#include <cstddef>
#include <cstdint>

namespace thinkhead {

// One Viterbi step from a chain link with `ca` candidates to the next with `cb`:
//   D[b] = unary[b] + min_a (prev[a] + pair[a * cb + b]),  back[b] = the lowest minimising a.
void viterbi_step(const std::int64_t* prev, std::size_t ca, const std::int64_t* pair, const std::int64_t* unary,
                  std::size_t cb, std::int64_t* D, std::int32_t* back);

// The whole chain: n links with counts[j] candidates, unary costs concatenated, pairwise
// matrices (counts[j-1] x counts[j], row-major) concatenated for j = 1..n-1. Writes the chosen
// candidate of every link to choice (the lowest total; ties to the lowest rank at the end).
void viterbi(const std::int64_t* unary, const std::int32_t* counts, std::size_t n, const std::int64_t* pairwise,
             std::int32_t* choice);

// Join costs between the candidates of two links from their samples at the shared points:
//   out[a * cb + b] = quantise_cost(scale * sum_d (A[a * dim + d] - Bt[d * cb + b])^2)
// A (ca x dim) and Bt (dim x cb, transposed so that the inner loop runs over b) hold
// variance-normalised PC values. `acc` is cb doubles of scratch.
void join_costs(const double* A, std::size_t ca, const double* Bt, std::size_t cb, std::size_t dim, double scale,
                std::int64_t* out, double* acc);

}  // namespace thinkhead
