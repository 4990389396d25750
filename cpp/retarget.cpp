#include "retarget.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace thinkhead {
namespace {

// Workspace of one solver: the free set's Cholesky factor and vectors, reused across frames.
struct BoxQp {
  std::size_t n;
  const double* g;
  std::vector<double> chol, rhs_free, x, grad;
  std::vector<int> free_idx;
  std::vector<char> state;  // 0 at the lower bound, 1 at the upper bound, 2 free

  BoxQp(const double* gram, std::size_t size)
      : n(size), g(gram), chol(size * size), rhs_free(size), x(size), grad(size), free_idx(size), state(size) {}

  // x_F = G_FF^-1 (r_F - G_FB w_B) for the free set; false if G_FF is not positive definite.
  bool solve_free(const double* r, const double* w, std::size_t nf) {
    for (std::size_t a = 0; a < nf; ++a) {
      const std::size_t i = static_cast<std::size_t>(free_idx[a]);
      double s = r[i];
      for (std::size_t k = 0; k < n; ++k)
        if (state[k] != 2 && w[k] != 0.0) s -= g[i * n + k] * w[k];
      rhs_free[a] = s;
      for (std::size_t b = 0; b <= a; ++b) chol[a * nf + b] = g[i * n + static_cast<std::size_t>(free_idx[b])];
    }
    for (std::size_t a = 0; a < nf; ++a) {  // in-place Cholesky (lower triangle)
      for (std::size_t b = 0; b <= a; ++b) {
        double s = chol[a * nf + b];
        for (std::size_t k = 0; k < b; ++k) s -= chol[a * nf + k] * chol[b * nf + k];
        if (a == b) {
          if (!(s > 0.0)) return false;
          chol[a * nf + a] = std::sqrt(s);
        } else {
          chol[a * nf + b] = s / chol[b * nf + b];
        }
      }
    }
    for (std::size_t a = 0; a < nf; ++a) {  // forward, then back substitution
      double s = rhs_free[a];
      for (std::size_t k = 0; k < a; ++k) s -= chol[a * nf + k] * x[k];
      x[a] = s / chol[a * nf + a];
    }
    for (std::size_t a = nf; a-- > 0;) {
      double s = x[a];
      for (std::size_t k = a + 1; k < nf; ++k) s -= chol[k * nf + a] * x[k];
      x[a] = s / chol[a * nf + a];
    }
    return true;
  }

  // Minimise w^T G w - 2 w^T r over 0 <= w <= upper, from w = 0 (all at the lower bound).
  void solve(const double* r, const double* upper, double* w) {
    for (std::size_t k = 0; k < n; ++k) w[k] = 0.0, state[k] = 0;
    const std::size_t max_steps = 10 * n + 10;
    for (std::size_t step = 0; step < max_steps; ++step) {
      std::size_t nf = 0;
      for (std::size_t k = 0; k < n; ++k)
        if (state[k] == 2) free_idx[nf++] = static_cast<int>(k);
      if (nf > 0) {
        if (!solve_free(r, w, nf))
          throw std::runtime_error("bounded_weights: the normal matrix is not positive definite");
        // The longest step from w toward x_F that stays inside the box.
        double alpha = 1.0;
        std::size_t hit = n;
        for (std::size_t a = 0; a < nf; ++a) {
          const std::size_t i = static_cast<std::size_t>(free_idx[a]);
          const double d = x[a] - w[i];
          if (x[a] < 0.0 && d < 0.0) {
            const double t = -w[i] / d;
            if (t < alpha) alpha = t, hit = a;
          } else if (x[a] > upper[i] && d > 0.0) {
            const double t = (upper[i] - w[i]) / d;
            if (t < alpha) alpha = t, hit = a;
          }
        }
        if (hit < n) {
          for (std::size_t a = 0; a < nf; ++a) {
            const std::size_t i = static_cast<std::size_t>(free_idx[a]);
            w[i] += alpha * (x[a] - w[i]);
          }
          // The blocking unit joins the bound it reached, and so does any other that reached one.
          for (std::size_t a = 0; a < nf; ++a) {
            const std::size_t i = static_cast<std::size_t>(free_idx[a]);
            const bool to_upper = a == hit ? x[a] > upper[i] : w[i] >= upper[i];
            const bool to_lower = a == hit ? !to_upper : w[i] <= 0.0;
            if (to_upper)
              w[i] = upper[i], state[i] = 1;
            else if (to_lower)
              w[i] = 0.0, state[i] = 0;
          }
          continue;
        }
        for (std::size_t a = 0; a < nf; ++a) w[static_cast<std::size_t>(free_idx[a])] = x[a];
      }
      // At the minimum over the free set: free the bound unit that most violates optimality.
      double worst = 0.0;
      std::size_t pick = n;
      for (std::size_t k = 0; k < n; ++k) {
        if (state[k] == 2 || upper[k] <= 0.0) continue;
        double gk = -r[k];
        for (std::size_t j = 0; j < n; ++j) gk += g[k * n + j] * w[j];
        // Half the gradient of the objective: >= 0 at the lower bound, <= 0 at the upper one.
        const double violation = state[k] == 0 ? -gk : gk;
        const double tol = 1e-12 * (1.0 + std::fabs(r[k]));
        if (violation > tol && violation > worst) worst = violation, pick = k;
      }
      if (pick == n) return;
      state[pick] = 2;
    }
    throw std::runtime_error("bounded_weights: the active-set method did not converge");
  }
};

}  // namespace

void bounded_weights(const double* gram, std::size_t n, const double* rhs, std::size_t frames, const double* upper,
                     const std::int32_t* pairs, std::size_t n_pairs, double* out) {
  if (n == 0 || n > 256) throw std::invalid_argument("bounded_weights: 1..256 units, got " + std::to_string(n));
  for (std::size_t k = 0; k < n; ++k)
    if (!(upper[k] >= 0.0) || !std::isfinite(upper[k]))
      throw std::invalid_argument("bounded_weights: upper bounds must be finite and >= 0");
  for (std::size_t p = 0; p < 2 * n_pairs; ++p)
    if (pairs[p] < 0 || static_cast<std::size_t>(pairs[p]) >= n)
      throw std::invalid_argument("bounded_weights: pair unit " + std::to_string(pairs[p]) + " out of range");
  for (std::size_t i = 0; i < n * n; ++i)
    if (!std::isfinite(gram[i])) throw std::invalid_argument("bounded_weights: the normal matrix is not finite");
  for (std::size_t i = 0; i < frames * n; ++i)
    if (!std::isfinite(rhs[i])) throw std::invalid_argument("bounded_weights: the right-hand side is not finite");
  BoxQp qp(gram, n);
  std::vector<double> up(n);
  std::vector<char> pin(n);
  for (std::size_t f = 0; f < frames; ++f) {
    const double* r = rhs + f * n;
    double* w = out + f * n;
    up.assign(upper, upper + n);
    for (std::size_t round = 0; round <= n_pairs; ++round) {
      qp.solve(r, up.data(), w);
      bool clash = false;
      std::fill(pin.begin(), pin.end(), 0);
      for (std::size_t p = 0; p < n_pairs; ++p) {
        const auto i = static_cast<std::size_t>(pairs[2 * p]), j = static_cast<std::size_t>(pairs[2 * p + 1]);
        if (w[i] > 0.0 && w[j] > 0.0) clash = true, pin[w[i] >= w[j] ? j : i] = 1;
      }
      if (!clash) break;
      for (std::size_t k = 0; k < n; ++k)
        if (pin[k]) up[k] = 0.0;
    }
  }
}

}  // namespace thinkhead
