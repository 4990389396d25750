// Retargeting weights: a box-constrained convex quadratic program per frame, with opposed pairs.
//
// For each frame f, with G the (n, n) symmetric positive definite normal matrix and r_f its
// right-hand side (both from the least-squares fit of the Face Units to the frame's motion):
//
//     w_f = argmin  w^T G w - 2 w^T r_f   subject to  0 <= w_k <= upper_k
//
// solved exactly by a primal active-set method (each step a Cholesky solve over the free units).
// upper_k = 0 pins unit k at 0. Opposed pairs (i, j) are never both active: while some pair has
// w_i > 0 and w_j > 0, the weaker of each such pair (j if w_i >= w_j) is pinned and the frame
// refitted, at most n_pairs + 1 times (as `face/head/retarget.Retargeter.weights`).
#pragma once

#include <cstddef>
#include <cstdint>

namespace thinkhead {

// gram:  (n, n) row-major, symmetric positive definite; n <= 256.
// rhs:   (frames, n) row-major.
// upper: (n,) upper bounds >= 0 (0: pinned).
// pairs: (n_pairs, 2) unit numbers in [0, n).
// out:   (frames, n) the weights.
// Throws std::invalid_argument on bad sizes or values, std::runtime_error if G is not
// positive definite on some free set.
void bounded_weights(const double* gram, std::size_t n, const double* rhs, std::size_t frames, const double* upper,
                     const std::int32_t* pairs, std::size_t n_pairs, double* out);

}  // namespace thinkhead
