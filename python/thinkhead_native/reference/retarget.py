"""The retargeting weights in numpy: reference of cpp/retarget (`_core.bounded_weights`).

Per frame, argmin w^T G w - 2 w^T r over 0 <= w <= upper by the same primal active-set method
(a Cholesky solve over the free units per step), and the same rule for opposed pairs: while a
pair has both units above 0, the weaker one (the second if the first is at least as strong) is
pinned to 0 and the frame refitted, at most len(pairs) + 1 times. Written for clarity, one frame
at a time; `face/head/retarget.Retargeter.weights` (scipy's bounded least squares) is the
independent oracle both are tested against.
"""

from __future__ import annotations

import numpy as np

LOWER, UPPER, FREE = 0, 1, 2


def box_qp(g: np.ndarray, r: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """argmin w^T g w - 2 w^T r over 0 <= w <= upper (g symmetric positive definite)."""
    n = len(r)
    w = np.zeros(n)
    state = np.full(n, LOWER)
    for _ in range(10 * n + 10):
        free = np.flatnonzero(state == FREE)
        if len(free):
            bound = state != FREE
            rhs = r[free] - g[np.ix_(free, bound)] @ w[bound]
            low = np.linalg.cholesky(g[np.ix_(free, free)])
            x = np.linalg.solve(low.T, np.linalg.solve(low, rhs))
            d = x - w[free]
            alpha, hit = 1.0, -1
            for a, i in enumerate(free):
                if x[a] < 0.0 and d[a] < 0.0 and -w[i] / d[a] < alpha:
                    alpha, hit = -w[i] / d[a], a
                elif x[a] > upper[i] and d[a] > 0.0 and (upper[i] - w[i]) / d[a] < alpha:
                    alpha, hit = (upper[i] - w[i]) / d[a], a
            if hit >= 0:
                w[free] += alpha * d
                for a, i in enumerate(free):
                    to_upper = x[a] > upper[i] if a == hit else w[i] >= upper[i]
                    to_lower = (not to_upper) if a == hit else w[i] <= 0.0
                    if to_upper:
                        w[i], state[i] = upper[i], UPPER
                    elif to_lower:
                        w[i], state[i] = 0.0, LOWER
                continue
            w[free] = x
        grad = g @ w - r  # half the objective's gradient
        violation = np.where(state == LOWER, -grad, grad)
        tol = 1e-12 * (1.0 + np.abs(r))
        candidates = (state != FREE) & (upper > 0.0) & (violation > tol)
        if not candidates.any():
            return w
        state[int(np.argmax(np.where(candidates, violation, -np.inf)))] = FREE
    raise RuntimeError("box_qp did not converge")


def bounded_weights(gram, rhs, upper, pairs) -> np.ndarray:
    """(frames, n) weights for (frames, n) right-hand sides (see the module docstring)."""
    g = np.asarray(gram, np.float64)
    rhs = np.atleast_2d(np.asarray(rhs, np.float64))
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    out = np.zeros(rhs.shape)
    for f, r in enumerate(rhs):
        up = np.asarray(upper, np.float64).copy()
        for _ in range(len(pairs) + 1):
            w = box_qp(g, r, up)
            clash = [(i, j) for i, j in pairs if w[i] > 0 and w[j] > 0]
            if not clash:
                break
            for i, j in clash:
                up[j if w[i] >= w[j] else i] = 0.0
        out[f] = w
    return out
