"""Vectorised numpy/scipy versions of the kernels: what a competent numpy user would write.

The twins in `reference.generator` and `reference.spline` follow the C++ loop by loop (they are
the test oracles); the benchmark's ratios are taken against these instead, each using the
library routine where one exists (`scipy.linalg.solve_banded`, `solveh_banded`) and whole-array
operations elsewhere. Each is tested against its oracle (tests/test_baselines.py).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded, solveh_banded
from scipy.sparse import csr_matrix

from .._core import ContextCost, GeneratorOptions, Selection, Warp
from .generator import (
    FALL,
    FLAT,
    RISE,
    Piece,
    context_neighbours,
    context_table,
    frame_ranges,
    join_corrections,
    run_cascade,
)
from .spline import resampled_length, spline_eval  # the evaluation is vectorised already

# -- spline resampling ------------------------------------------------------------------------


def spline_coefficients(y) -> np.ndarray:
    """c with (c[i-1] + 6 c[i] + c[i+1]) / 8 = y[i], mirrored ends, all channels in one banded solve."""
    y = np.asarray(y, np.float64)
    n = y.shape[0]
    if n == 1:  # the mirrored neighbours fall off: 6 c = 8 y, as the oracle
        return 8.0 * y / 6.0
    ab = np.empty((3, n))
    ab[0], ab[1], ab[2] = 1.0, 6.0, 1.0  # super-, main and sub-diagonal
    ab[0, 1] = 2.0  # mirrored ends: c[-1] = c[1], c[n] = c[n-2]
    ab[2, -2] = 2.0
    return solve_banded((1, 1), ab, 8.0 * y.reshape(n, -1), check_finite=False).reshape(y.shape)


def spline_resample(traj, rate_in: float, rate_out: float = 300.0) -> np.ndarray:
    y = np.asarray(traj, dtype=np.float32)
    m = resampled_length(y.shape[0], rate_in, rate_out)
    return spline_eval(spline_coefficients(y), np.arange(m) * (rate_in / rate_out)).astype(np.float32)


# -- minimum-jerk smoothing -------------------------------------------------------------------


def min_jerk(x, lam: float) -> np.ndarray:
    """(I + lam D3^T D3)^-1 x per channel: the banded matrix built from its stencil, one
    `solveh_banded` call (LAPACK's banded Cholesky) for all channels."""
    x = np.asarray(x, np.float64)
    f = x.shape[0]
    if f < 4 or lam == 0:
        return x.copy()
    c = np.array([-1.0, 3.0, -3.0, 1.0])
    upper = np.zeros((4, f))  # LAPACK's upper form: upper[3 - d, j] = A(j - d, j)
    i = np.arange(f)
    for d in range(4):
        # Row r = i - k of D3 covers i (coefficient c[k]) and i + d (c[k + d]), for 0 <= r <= f - 4.
        band = np.zeros(f - d)
        for k in range(4 - d):
            r = i[: f - d] - k
            band += np.where((r >= 0) & (r <= f - 4), lam * c[k] * c[k + d], 0.0)
        upper[3 - d, d:] = band + (1.0 if d == 0 else 0.0)
    return solveh_banded(upper, x, check_finite=False)


# -- blending -----------------------------------------------------------------------------------


def blend(bounds, rate: float, first, length, codes, trajs) -> np.ndarray:
    """Weight-normalised sum of segments: a loop over the segments' phones, whole frame ranges
    at a time, and the uncovered frames filled by index arithmetic."""
    b = np.asarray(bounds, np.float64)
    n = len(b) - 1
    lo = frame_ranges(b, rate)
    frames = int(lo[-1])
    t = b[0] + np.arange(frames) / rate
    acc = np.zeros((frames, np.asarray(trajs[0]).shape[1]))
    wsum = np.zeros(frames)
    for p in range(len(first)):
        f0, tr = lo[first[p]], np.asarray(trajs[p], np.float64)
        for j in range(length[p]):
            i = first[p] + j
            code = int(codes[p][j])
            if (code == RISE and i == 0) or (code == FALL and i == n - 1):
                code = FLAT
            a, e = lo[i], lo[i + 1]
            if code == FLAT:
                acc[a:e] += tr[a - f0 : e - f0]
                wsum[a:e] += 1.0
                continue
            u = np.clip((t[a:e] - b[i]) / (b[i + 1] - b[i]), 0.0, 1.0)
            w = 0.5 - 0.5 * np.cos(np.pi * u) if code == RISE else 0.5 + 0.5 * np.cos(np.pi * u)
            acc[a:e] += w[:, None] * tr[a - f0 : e - f0]
            wsum[a:e] += w
    covered = wsum > 0
    out = np.zeros_like(acc)
    out[covered] = acc[covered] / wsum[covered, None]
    # An uncovered frame repeats the last covered one before it (or stays 0).
    last = np.maximum.accumulate(np.where(covered, np.arange(frames), -1))
    fill = ~covered & (last >= 0)
    out[fill] = out[last[fill]]
    return out


# -- the whole generator --------------------------------------------------------------------------


class Tables:
    """What a numpy user precomputes once per index for the vectorised generator: each entry's
    source knots (E, 4; NaN beyond its level), its sentence's first 300 Hz row and row count,
    and the phone ids of its source outer neighbours (SIL at a sentence edge) for the context
    cost. Built from a reference Index (its groups are the lookup)."""

    def __init__(self, ix):
        self.ix = ix
        E = len(ix.seg_level)
        level, first = ix.seg_level, ix.seg_first
        j = np.arange(4)
        q = np.minimum(first[:, None] + j, len(ix.phone_start) - 1)
        y = np.where(j < level[:, None], ix.phone_start[q], np.nan).astype(np.float64)
        y[np.arange(E), level] = ix.phone_end[first + level - 1]
        self.knots = y
        s = ix.phone_sentence[first]
        self.base = ix.offsets[s]
        self.rows = ix.offsets[s + 1] - ix.offsets[s]
        pid = np.asarray(ix.db.phone_id, np.int64)
        off = np.asarray(ix.db.phone_offsets, np.int64)
        last = first + level - 1
        self.left_phone = np.where(first > off[s], pid[np.maximum(first - 1, 0)], 0)
        self.right_phone = np.where(last + 1 < off[s + 1], pid[np.minimum(last + 1, len(pid) - 1)], 0)
        # the neighbours at distance 2 (the graded context cost's w_context2), SIL beyond the sentence
        self.left2_phone = np.where(first - 1 > off[s], pid[np.maximum(first - 2, 0)], 0)
        self.right2_phone = np.where(last + 2 < off[s + 1], pid[np.minimum(last + 2, len(pid) - 1)], 0)
        self.pcs = ix.pcs
        self.pcs64 = ix.pcs.astype(np.float64)  # the operand of the sparse blend (scipy keeps one dtype)
        self.empty = np.zeros(0, np.int32)


def tables(ix) -> Tables:
    """The Tables of a reference Index, made on first use and kept on it."""
    t = getattr(ix, "_baseline_tables", None)
    if t is None:
        t = ix._baseline_tables = Tables(ix)
    return t


def _context_cost(tb: Tables, pool, ctx) -> np.ndarray:
    """The context term of every entry of `pool` (quantised, as cpp SegmentIndex::context_cost):
    ctx = (table (40, 40) float64, w_context, w_context2, (left, right), (left2, right2)), the
    target's neighbour phones at distance 1 and 2 (-1: that side not counted) against the
    entry's source neighbours."""
    T, w1, w2, (left, right), (left2, right2) = ctx
    out = np.zeros(len(pool), np.int64)

    def term(target, src):
        return T[target, src[pool]] if target >= 0 else 0.0

    if w1 > 0:
        out += _quantise(w1 * (term(left, tb.left_phone) + term(right, tb.right_phone)))
    if w2 > 0:
        out += _quantise(w2 * (term(left2, tb.left2_phone) + term(right2, tb.right2_phone)))
    return out


def _quantise(c) -> np.ndarray:
    """The costs' quantisation (segment_index.h) of costs >= 0 (sums of squares; NaN the worst)."""
    c = np.fmin(np.asarray(c, np.float64), _COST_CLAMP)
    return np.floor(c * (1.0 / _COST_QUANTUM) + 0.5).astype(np.int64)


_COST_CLAMP = 1e4
_COST_QUANTUM = 2.0**-30


def _pieces(tb: Tables, qids, b, o, table, nb):
    """The query cascade (one Python call per unit and split; each pool's costs, exact match
    and ranking as whole-array operations). Returns a list of (first, len, unit, level code,
    codes, candidates, costs)."""
    ix, N = tb.ix, len(qids)
    cap, tol, tau, max_level = o.cap, o.exact_tol, o.tau, o.max_level
    T = None if table is None else np.asarray(table, np.float32).astype(np.float64)
    L = min(3, N)
    out = []
    sv = ix.seg_vector

    def serve(level, first, codes, unit) -> bool:
        pool = ix.groups.get(_key(level, qids, first), tb.empty) if level <= max_level else tb.empty
        if len(pool):
            tv = b[first + 1 : first + level + 1] - b[first]
            ev = sv[pool, :level].astype(np.float64)
            ok = (np.abs(ev - tv) <= tol).all(1)
            exact = ok.any()
            if exact:
                pool, ev = pool[ok], ev[ok]
            q = _quantise((((ev - tv) / tau) ** 2).sum(1))
            if T is not None and level < 3:  # the right neighbours count only inside the unit
                near, far = context_neighbours(nb, level, first, unit + L)
                q = q + _context_cost(tb, pool, (T, o.w_context, o.w_context2, near, far))
            order = np.argsort(q, kind="stable")[:cap]  # pools are in entry order: ties to the lower entry
            out.append((first, level, unit, 2 * (3 - level) + (0 if exact else 1), codes, pool[order], q[order]))
        return bool(len(pool))

    run_cascade(qids, serve)
    return out


def _key(level, qids, first) -> int:
    key = level << 18
    for j in range(level):
        key |= int(qids[first + j]) << (12 - 6 * j)
    return key


def _slopes(x, y) -> np.ndarray:
    """Fritsch-Carlson slopes of many warps of n knots at once: x, y (M, n) -> (M, n)."""
    d = np.diff(y, axis=1) / np.diff(x, axis=1)
    n = x.shape[1]
    m = np.empty_like(y)
    m[:, 0], m[:, -1] = d[:, 0], d[:, -1]
    m[:, 1:-1] = 0.5 * (d[:, :-1] + d[:, 1:])
    for i in range(n - 1):  # in order: a limited slope feeds the next interval's test
        a, bb = m[:, i] / d[:, i], m[:, i + 1] / d[:, i]
        r = a * a + bb * bb
        big = r > 9.0
        if big.any():
            t = 3.0 / np.sqrt(r[big])
            m[big, i] = t * a[big] * d[big, i]
            m[big, i + 1] = t * bb[big] * d[big, i]
    return m


def _maps(tb, b, kind, first, length, entries):
    """The warp knots of many (piece, entry) maps: x (M, 4) target, y (M, 4) source, slopes m,
    NaN beyond each map's knots."""
    j = np.arange(4)
    x = np.where(j <= length[:, None], b[np.minimum(first[:, None] + j, len(b) - 1)], np.nan)
    y = tb.knots[entries]
    m = np.full_like(y, np.nan)
    if kind == int(Warp.c1):
        for n in (2, 3, 4):
            g = np.flatnonzero(length == n - 1)
            if len(g):
                m[g, :n] = _slopes(x[g, :n], y[g, :n])
    return x, y, m


def generate(ix, phones, bounds, substitute, options=None, last_stage=3, viseme=None, distance=None) -> dict:
    """The whole generator as a competent numpy/scipy user would write it: the same algorithm
    and output as the C++ generator (and its loop oracle reference.generator.generate, whose
    arguments and result this takes and returns; pcs to rtol = atol = 1e-5, everything else
    equal), with the per-candidate work as whole-array operations: the query cascade one call
    per unit, each pool's target and context costs and ranking vectorised; the selections'
    samples of every candidate of a piece at once (original: its continuity costs, dp: its join
    cost matrix and a Viterbi step per link); the warp, the 300 Hz sampling, the kbest average
    and the windowed blend of every (piece, candidate, frame) at once in chunks of a few
    hundred thousand samples; minimum-jerk smoothing by `solveh_banded`."""
    o = GeneratorOptions() if options is None else options
    o.validate()
    tb = tables(ix)
    b = np.asarray(bounds, np.float64)
    phones = np.asarray(phones, np.int64)
    N = len(phones)
    qids = np.asarray(substitute, np.int64)[phones]
    table = context_table(o, viseme, distance)  # the tables it needs, as the C++ generator does
    nb = phones if o.context_cost == ContextCost.graded else qids  # where the neighbours are read
    pieces = _pieces(tb, qids, b, o, table, nb)
    P = len(pieces)
    rp = [Piece(*p) for p in pieces]
    if last_stage == 1:
        return _result(rp, [[] for _ in rp], N)
    kind, rate = int(o.warp), ix.rate
    K = tb.pcs.shape[1]
    inv_sd = 1.0 / np.sqrt(np.maximum(1e-12, ix.variance.astype(np.float64)))

    def samples(which, times):
        """Normalised samples of every candidate of pieces `which` at their `times` (one array
        call for all): a list of (C_p, len(t) K) arrays."""
        if not len(which):
            return []
        C = np.array([len(pieces[p][5]) for p in which])
        nt = np.array([len(t) for t in times])
        cnt = C * nt
        first = np.repeat([pieces[p][0] for p in which], cnt)
        length = np.repeat([pieces[p][1] for p in which], cnt)
        ent = np.concatenate([np.repeat(pieces[p][5], len(t)) for p, t in zip(which, times)])
        tt = np.concatenate([np.tile(t, len(pieces[p][5])) for p, t in zip(which, times)])
        v = _sample_many(tb, b, rate, kind, first, length, ent, tt) * inv_sd
        return [a.reshape(c, n * K) for a, c, n in zip(np.split(v, np.cumsum(cnt)[:-1]), C, nt)]

    if o.selection == Selection.kbest:
        ranks = [np.arange(min(o.k, len(p[5]))) for p in pieces]
    elif o.selection == Selection.original:
        # Every candidate of piece j and of piece j - 1 at piece j's continuity time, at once;
        # then the greedy chain, one piece at a time.
        tj = [np.array([b[p[0] + (1 if p[1] >= 2 else 0)]]) for p in pieces]
        xs = samples(range(1, P), tj[1:])
        ys = samples(range(P - 1), tj[1:])
        ranks = [np.zeros(1, np.int64)]
        best = 0
        for j in range(1, P):
            y = ys[j - 1][best]
            total = pieces[j][6] + _quantise((o.w_cont / K) * ((xs[j - 1] - y) ** 2).sum(1))
            best = int(np.argmin(total))
            ranks.append(np.array([best]))
    else:
        D = 3 * K
        frac = np.array([1.0 / 6.0, 0.5, 5.0 / 6.0])
        tl = []
        for j in range(1, P):
            a, p = pieces[j - 1], pieces[j]
            lo_t, hi_t = max(b[a[0]], b[p[0]]), min(b[a[0] + a[1]], b[p[0] + p[1]])
            tl.append(lo_t + frac * (hi_t - lo_t))
        right = samples(range(P - 1), tl)  # piece j - 1 at its join with j
        left = samples(range(1, P), tl)  # piece j at its join with j - 1
        cost = pieces[0][6]
        backs = []
        for j in range(1, P):
            A, B = right[j - 1], left[j - 1]
            pair = _quantise((o.w_join / D) * ((A[:, None, :] - B[None, :, :]) ** 2).sum(-1))
            tot = cost[:, None] + pair
            back = np.argmin(tot, axis=0)
            cost = pieces[j][6] + tot[back, np.arange(len(back))]
            backs.append(back)
        choice = np.zeros(P, np.int64)
        choice[-1] = int(np.argmin(cost))
        for j in range(P - 1, 0, -1):
            choice[j - 1] = backs[j - 1][choice[j]]
        ranks = [choice[j : j + 1] for j in range(P)]
    if last_stage == 2:
        return _result(rp, [list(r) for r in ranks], N)

    # The joins of spliced monophones: a few frames each, the reference's loop (join_mode > 0).
    extra = join_corrections(ix, b, rp, [list(r) for r in ranks], o, kind)
    out = _render(tb, b, rate, kind, pieces, ranks, K, extra)
    if o.smooth_hz > 0:
        out = min_jerk(out, float((2.0 * np.sin(np.pi * o.smooth_hz / rate)) ** -6.0))
    return {"pcs": out.astype(np.float32), **_result(rp, [list(r) for r in ranks], N)}


def _basis(kind, x, length, t):
    """The warp basis at times t of warps whose target knots are the rows of x (NaN padded;
    `length` intervals): the knot interval k and the weights of (y_k, m_k, y_k+1, m_k+1),
    t clamped into the knots (before the first: y_0; after the last: y_n)."""
    rows = np.arange(len(t))
    j = np.arange(1, 4)
    k = np.minimum(((t[:, None] >= x[:, 1:]) & (j < length[:, None])).sum(1), length - 1)
    x0, x1 = x[rows, k], x[rows, k + 1]
    h = x1 - x0
    u = (t - x0) / h
    wts = np.empty((len(t), 4))
    if kind == int(Warp.c0):
        wts[:, 0], wts[:, 1], wts[:, 2], wts[:, 3] = 1.0 - u, 0.0, u, 0.0
    else:
        u2 = u * u
        u3 = u2 * u
        wts[:, 0] = 2 * u3 - 3 * u2 + 1
        wts[:, 1] = (u3 - 2 * u2 + u) * h
        wts[:, 2] = -2 * u3 + 3 * u2
        wts[:, 3] = (u3 - u2) * h
    before, after = ~(t > x[:, 0]), ~(t < x[rows, length])
    k = np.where(before, 0, np.where(after, length - 1, k))
    wts[before] = (1.0, 0.0, 0.0, 0.0)
    wts[after] = (0.0, 0.0, 1.0, 0.0)
    return k, wts


def _coefs(x, y, m, length) -> np.ndarray:
    """Per map and knot interval k: (y_k, m_k, y_k+1, m_k+1), (M, 3, 4)."""
    M = len(y)
    c = np.zeros((M, 3, 4))
    mm = np.nan_to_num(m)
    for k in range(3):
        c[:, k, 0], c[:, k, 1] = y[:, k], mm[:, k]
        k1 = np.minimum(k + 1, 3)
        c[:, k, 2], c[:, k, 3] = y[:, k1], mm[:, k1]
    return np.nan_to_num(c)


def _rows(tb, rate, s, base, rows, out=None) -> np.ndarray:
    """PCs at source times s of sentences (base, rows): linear interpolation of 300 Hz rows."""
    r = np.clip(s * rate, 0.0, rows - 1)
    i0 = np.minimum(r.astype(np.int64), np.maximum(rows - 2, 0))
    i1 = np.minimum(i0 + 1, rows - 1)
    x0 = tb.pcs[base + i0].astype(np.float64)
    x1 = tb.pcs[base + i1]
    return np.add(x0, (r - i0)[:, None] * (x1 - x0), out=out)


def _render(tb, b, rate, kind, pieces, ranks, K, extra=None) -> np.ndarray:
    """Warp, sample, average and blend every piece's chosen candidates at its frames: the warp
    basis per piece frame (shared by the piece's candidates), the source time per (piece frame,
    candidate), then one sparse matrix product; `extra` (F, K) or None is added to the weighted
    sum before the normalisation (the join corrections)."""
    n = len(b) - 1
    lo = frame_ranges(b, rate)
    F = int(lo[-1])
    first = np.array([p[0] for p in pieces])
    length = np.array([p[1] for p in pieces])
    nsel = np.array([len(r) for r in ranks])
    entries = np.concatenate([p[5][r] for p, r in zip(pieces, ranks)])
    map_first, map_len = np.repeat(first, nsel), np.repeat(length, nsel)
    x, y, m = _maps(tb, b, kind, map_first, map_len, entries)
    coefs = _coefs(x, y, m, map_len).reshape(-1, 4)
    base, rows = tb.base[entries], tb.rows[entries]
    # Piece frames: every frame of every piece.
    f0, f1 = lo[first], lo[first + length]
    nf = f1 - f0
    pf_piece = np.repeat(np.arange(len(pieces)), nf)
    pf_start = np.cumsum(nf) - nf
    pf_frame = np.arange(len(pf_piece)) - np.repeat(pf_start - f0, nf)
    phone = np.searchsorted(lo, pf_frame, side="right") - 1  # the phone owning each frame
    t_pf = b[0] + pf_frame / rate
    j = np.arange(4)
    xp = np.where(j <= length[:, None], b[np.minimum(first[:, None] + j, n)], np.nan)
    k_pf, w_pf = _basis(kind, xp[pf_piece], length[pf_piece], t_pf)
    # Window weights per piece frame (the edge rule: no RISE first, no FALL last).
    codes = np.array([list(p[4]) + [FLAT] * (3 - p[1]) for p in pieces])
    code = codes[pf_piece, phone - first[pf_piece]]
    code = np.where(((code == RISE) & (phone == 0)) | ((code == FALL) & (phone == n - 1)), FLAT, code)
    u = np.clip((t_pf - b[phone]) / (b[phone + 1] - b[phone]), 0.0, 1.0)
    c = np.cos(np.pi * u)
    w = np.where(code == FLAT, 1.0, np.where(code == RISE, 0.5 - 0.5 * c, 0.5 + 0.5 * c))
    # (piece frame, candidate) pairs, the candidates of a piece frame contiguous.
    reps = nsel[pf_piece]
    pair_pf = np.repeat(np.arange(len(pf_piece)), reps)
    pair_start = np.cumsum(reps) - reps
    map_start = np.cumsum(nsel) - nsel
    pair_map = map_start[pf_piece][pair_pf] + np.arange(len(pair_pf)) - pair_start[pair_pf]
    s = np.einsum("ij,ij->i", w_pf[pair_pf], coefs[pair_map * 3 + k_pf[pair_pf]])
    # The source rows and weights of every sample: 1 / the number of candidates, split between
    # the two rows it interpolates. The warped samples' means per piece frame are then one
    # sparse (piece frames x database rows) matrix times the database's rows.
    bm, nm = base[pair_map], rows[pair_map]
    r = np.clip(s * rate, 0.0, nm - 1)
    i0 = np.minimum(r.astype(np.int64), np.maximum(nm - 2, 0))
    i1 = np.minimum(i0 + 1, nm - 1)
    frac = r - i0
    wp = (1.0 / reps)[pair_pf]
    data = np.empty((len(pair_pf), 2))
    data[:, 0], data[:, 1] = wp * (1.0 - frac), wp * frac
    cols = np.empty((len(pair_pf), 2), np.int64)
    cols[:, 0], cols[:, 1] = bm + i0, bm + i1
    # Rows: piece frames (the pairs are in their order), so the matrix is CSR as built.
    indptr = np.r_[0, np.cumsum(2 * reps)]
    S = csr_matrix((data.ravel(), cols.ravel(), indptr), shape=(len(pf_piece), len(tb.pcs64)))
    mean = S @ tb.pcs64
    acc = np.zeros((F, K))
    np.add.at(acc, pf_frame, w[:, None] * mean)
    wsum = np.bincount(pf_frame, weights=w, minlength=F)
    if extra is not None:
        acc += extra
    covered = wsum > 0
    out = np.zeros((F, K))
    out[covered] = acc[covered] / wsum[covered, None]
    last = np.maximum.accumulate(np.where(covered, np.arange(F), -1))
    fill = ~covered & (last >= 0)
    out[fill] = out[last[fill]]
    return out


def _sample_many(tb, b, rate, kind, first, length, entries, t) -> np.ndarray:
    """(n, K) PCs of entry e[i] mapped onto the piece (first[i], length[i]) at target time t[i]."""
    x, y, m = _maps(tb, b, kind, first, length, entries)
    k, wts = _basis(kind, x, length, t)
    c = _coefs(x, y, m, length)[np.arange(len(t)), k]
    return _rows(tb, rate, np.einsum("ij,ij->i", wts, c), tb.base[entries], tb.rows[entries])


def _result(pieces: list[Piece], ranks, N: int) -> dict:
    """The result tables (as reference.generator's): levels per phone, pieces, chosen entries."""
    L = min(3, N)
    level = np.full(N, -1, np.int8)
    i = np.arange(N)
    own = np.clip(i - 1, 0, N - 3) if L == 3 else np.zeros(N, np.int64)
    for p in pieces:
        j = i[p.first : p.first + p.len]
        mine = j[own[j] == p.unit]
        level[mine] = np.maximum(level[mine], p.level)
    chosen = [int(p.cands[r]) for p, rk in zip(pieces, ranks) for r in rk]
    return {
        "phone_level": level,
        "piece_first": np.array([p.first for p in pieces], np.int32),
        "piece_len": np.array([p.len for p in pieces], np.int32),
        "piece_unit": np.array([p.unit for p in pieces], np.int32),
        "piece_level": np.array([p.level for p in pieces], np.int32),
        "piece_candidates": np.array([len(p.cands) for p in pieces], np.int32),
        "chosen": np.array(chosen, np.int32),
        "chosen_offsets": np.concatenate([[0], np.cumsum([len(r) for r in ranks])]).astype(np.int32),
    }
