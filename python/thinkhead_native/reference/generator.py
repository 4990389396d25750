"""The generator in numpy: reference of cpp/segment_index, cpp/warp_blend, cpp/selection and
cpp/generator (same algorithm, same constants, written for clarity; see those headers and
thinkhead_native.motion.generator for the documentation of each step). It takes the same options
object as the C++ generator (GeneratorOptions, cpp/generator_options.h)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._core import ContextCost, GeneratorOptions, Selection, Warp

N_PHONES = 40
COST_CLAMP = 1e4
COST_QUANTUM = 2.0**-30
JOIN_FRAC = (1.0 / 6.0, 0.5, 5.0 / 6.0)
FLAT, RISE, FALL = 0, 1, 2
C0, C1 = int(Warp.c0), int(Warp.c1)


def quantise(c) -> np.ndarray:
    c = np.asarray(c, np.float64)
    c = np.where(np.isnan(c), COST_CLAMP, np.clip(c, 0.0, COST_CLAMP))
    return np.floor(c / COST_QUANTUM + 0.5).astype(np.int64)


def pack_key(level: int, ids) -> int:
    key = level << 18
    for j in range(level):
        key |= int(ids[j]) << (12 - 6 * j)
    return key


def target_costs(level: int, ev: np.ndarray, tv, tau: float) -> np.ndarray:
    """Sum over the first `level` components of ((ev - tv) / tau)^2; ev (n, 3) float32."""
    c = np.zeros(len(ev))
    for j in range(level):
        d = (ev[:, j].astype(np.float64) - tv[j]) / tau
        c = c + d * d
    return c


# -- index ----------------------------------------------------------------------------------


class Index:
    """Entries of a database grouped by phone key (a dict), as SegmentIndex builds them."""

    def __init__(self, db, exclude=None):
        self.db = db
        self.rate = float(db.rate)
        self.pcs = np.asarray(db.pcs, np.float32)
        self.offsets = np.asarray(db.offsets, np.int64)
        self.phone_start = np.asarray(db.phone_start, np.float32)
        self.phone_end = np.asarray(db.phone_end, np.float32)
        self.seg_vector = np.asarray(db.seg_vector, np.float32)
        self.seg_first = np.asarray(db.seg_first, np.int64)
        self.seg_level = np.asarray(db.seg_level, np.int64)
        pid = np.asarray(db.phone_id, np.int64)
        off = np.asarray(db.phone_offsets, np.int64)
        self.phone_sentence = np.repeat(np.arange(len(off) - 1), np.diff(off))
        self.variance = np.asarray(db.variance, np.float32)
        ex = np.zeros(len(off) - 1, bool) if exclude is None else np.asarray(exclude, bool)
        groups: dict[int, list[int]] = {}  # packed key -> entries
        self.present = np.zeros(N_PHONES, bool)
        self.skipped = 0
        for e in range(len(self.seg_level)):
            level, first = int(self.seg_level[e]), int(self.seg_first[e])
            if ex[self.phone_sentence[first]]:
                continue
            knots = self.source_knots(e)
            if not (np.diff(knots) > 0).all():
                self.skipped += 1
                continue
            ids = pid[first : first + level]
            groups.setdefault(pack_key(level, ids), []).append(e)
            if level == 1:
                self.present[ids[0]] = True
        self.groups = {k: np.array(v, np.int32) for k, v in groups.items()}

    def source_knots(self, e: int) -> np.ndarray:
        level, first = int(self.seg_level[e]), int(self.seg_first[e])
        y = np.empty(level + 1)
        y[:level] = self.phone_start[first : first + level]
        y[level] = self.phone_end[first + level - 1]
        return y

    def lookup(self, level: int, ids) -> np.ndarray:
        return self.groups.get(pack_key(level, ids), np.zeros(0, np.int32))

    def within(self, level: int, entries: np.ndarray, tv, tol: float) -> np.ndarray:
        ev = self.seg_vector[entries].astype(np.float64)
        ok = np.ones(len(entries), bool)
        for j in range(level):
            ok &= np.abs(ev[:, j] - tv[j]) <= tol
        return entries[ok]

    def source_neighbours(self, entries: np.ndarray, distance: int) -> tuple[np.ndarray, np.ndarray]:
        """Per entry: the phone ids `distance` phones before its first and after its last phone
        in its source sentence, SIL (0) beyond the sentence's edges."""
        pid = np.asarray(self.db.phone_id, np.int64)
        off = np.asarray(self.db.phone_offsets, np.int64)
        f = self.seg_first[entries].astype(np.int64)
        last = f + self.seg_level[entries] - 1
        s = self.phone_sentence[f]

        def at(q):
            inside = (q >= off[s]) & (q < off[s + 1])
            return np.where(inside, pid[np.clip(q, 0, len(pid) - 1)], 0)

        return at(f - distance), at(last + distance)

    def context_mismatches(self, entries: np.ndarray, viseme, left: int, right: int) -> np.ndarray:
        """Per entry: how many of its source outer neighbours (SIL at a sentence edge) are in
        another viseme class than the target's `left` / `right` (-1: that side not counted);
        the coverage-matched restriction's test (cpp SegmentIndex::viseme_mismatches)."""
        vis = np.asarray(viseme, np.int64)
        lc, rc = self.source_neighbours(entries, 1)
        return (left >= 0) * (vis[lc] != left).astype(np.int64) + (right >= 0) * (vis[rc] != right).astype(np.int64)

    def context_costs(self, entries: np.ndarray, context) -> np.ndarray:
        """Per entry: the quantised context cost (cpp ContextTerm). context: (table (40, 40),
        weight, weight2, (left, right), (left2, right2)), the target's neighbour phone ids at
        distance 1 and 2 (-1: that side not counted); the entry's source neighbours are SIL
        beyond its sentence's edges."""
        table, w1, w2, near, far = context
        T = np.asarray(table, np.float32).astype(np.float64)

        def term(target, source):
            return T[target, source] if target >= 0 else np.zeros(len(entries))

        out = np.zeros(len(entries), np.int64)
        for weight, (left, right), distance in ((w1, near, 1), (w2, far, 2)):
            if weight > 0:
                lc, rc = self.source_neighbours(entries, distance)
                out += quantise(weight * (term(left, lc) + term(right, rc)))
        return out

    def nearest(self, level: int, entries: np.ndarray, tv, tau: float, cap: int, context=None):
        """context: None or the context term of context_costs."""
        q = quantise(target_costs(level, self.seg_vector[entries], tv, tau))
        if context is not None:
            q = q + self.context_costs(entries, context)
        order = np.lexsort((entries, q))[:cap]
        return entries[order].astype(np.int32), q[order]


def context_table(options: GeneratorOptions, viseme=None, distance=None) -> np.ndarray | None:
    """The context cost's (40, 40) phone-pair table (cpp detail::context_table), None when the
    cost is off: viseme, 1 where the classes differ; graded, `distance`. Missing tables raise."""
    if not (options.w_context > 0 or options.w_context2 > 0):
        return None
    if options.context_cost == ContextCost.graded:
        if distance is None:
            raise ValueError("generator: context_cost graded (w_context or w_context2 > 0) needs a distance table")
        return np.asarray(distance, np.float32)
    if viseme is None:
        raise ValueError("generator: w_context > 0 needs a viseme table")
    vis = np.asarray(viseme, np.int64)
    return (vis[:, None] != vis[None, :]).astype(np.float32)


# -- warps ------------------------------------------------------------------------------------


def fc_slopes(x, y) -> np.ndarray:
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    n = len(x)
    d = np.diff(y) / np.diff(x)
    m = np.empty(n)
    m[0], m[-1] = d[0], d[-1]
    m[1:-1] = 0.5 * (d[:-1] + d[1:])
    for i in range(n - 1):
        a, b = m[i] / d[i], m[i + 1] / d[i]
        r = a * a + b * b
        if r > 9.0:
            t = 3.0 / np.sqrt(r)
            m[i], m[i + 1] = t * a * d[i], t * b * d[i]
    return m


def warp(kind: int, x, y, t, m=None) -> np.ndarray:
    """Target time t -> source time through knots x -> y: C0 piecewise linear, C1 monotone cubic."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    t = np.asarray(t, np.float64)
    n = len(x)
    k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, n - 2)
    h = x[k + 1] - x[k]
    u = (t - x[k]) / h
    if kind == C0:
        s = y[k] + u * (y[k + 1] - y[k])
    else:
        m = fc_slopes(x, y) if m is None else m
        u2 = u * u
        u3 = u2 * u
        s = (
            (2 * u3 - 3 * u2 + 1) * y[k]
            + (u3 - 2 * u2 + u) * h * m[k]
            + (-2 * u3 + 3 * u2) * y[k + 1]
            + (u3 - u2) * h * m[k + 1]
        )
    s = np.where(t <= x[0], y[0], s)
    return np.where(t >= x[-1], y[-1], s)


# -- blend ------------------------------------------------------------------------------------


def output_frames(bounds, rate: float) -> int:
    b = np.asarray(bounds, np.float64)
    return int(np.floor((b[-1] - b[0]) * rate + 1e-9)) + 1


def frame_ranges(bounds, rate: float) -> np.ndarray:
    """lo (N+1,): phone i owns output frames lo[i]:lo[i+1]."""
    b = np.asarray(bounds, np.float64)
    F = output_frames(b, rate)
    lo = np.empty(len(b), np.int64)
    lo[0], lo[-1] = 0, F
    lo[1:-1] = np.clip(np.ceil((b[1:-1] - b[0]) * rate - 1e-9), 0, F)
    return lo


def window(code: int, u) -> np.ndarray:
    u = np.clip(np.asarray(u, np.float64), 0.0, 1.0)
    if code == FLAT:
        return np.ones_like(u)
    c = np.cos(np.pi * u)
    return 0.5 - 0.5 * c if code == RISE else 0.5 + 0.5 * c


def blend(bounds, rate: float, first, length, codes, trajs, extra=None) -> np.ndarray:
    """Weight-normalised sum of segments; trajs[p] holds segment p at its phones' frames;
    `extra` (F, K), if given, is added to the weighted sum before the normalisation (the join
    corrections)."""
    b = np.asarray(bounds, np.float64)
    n = len(b) - 1
    lo = frame_ranges(b, rate)
    F = int(lo[-1])
    K = np.asarray(trajs[0]).shape[1]
    t = b[0] + np.arange(F) / rate
    acc = np.zeros((F, K))
    wsum = np.zeros(F)
    for p in range(len(first)):
        f0 = lo[first[p]]
        tr = np.asarray(trajs[p], np.float64)
        for j in range(length[p]):
            i = first[p] + j
            code = int(codes[p][j])
            if (code == RISE and i == 0) or (code == FALL and i == n - 1):
                code = FLAT
            fr = np.arange(lo[i], lo[i + 1])
            w = window(code, (t[fr] - b[i]) * (1.0 / (b[i + 1] - b[i])))
            acc[fr] += w[:, None] * tr[fr - f0]
            wsum[fr] += w
    if extra is not None:
        acc += extra
    out = np.zeros((F, K))
    for f in range(F):  # an uncovered frame repeats the previous one
        out[f] = acc[f] / wsum[f] if wsum[f] > 0 else (out[f - 1] if f else 0.0)
    return out


# -- smoothing ----------------------------------------------------------------------------------


def min_jerk_lambda(cutoff_hz: float, rate: float) -> float:
    return float((2.0 * np.sin(np.pi * cutoff_hz / rate)) ** -6.0)


def jerk_matrix_bands(F: int, lam: float) -> np.ndarray:
    """band[i, d] = A(i, i + d) of A = I + lam D3^T D3."""
    c = np.array([-1.0, 3.0, -3.0, 1.0])
    band = np.zeros((F, 4))
    for r in range(F - 3):
        for a in range(4):
            for bb in range(a, 4):
                band[r + a, bb - a] += lam * c[a] * c[bb]
    band[:, 0] += 1.0
    return band


def min_jerk(x, lam: float) -> np.ndarray:
    """(I + lam D3^T D3)^-1 x per channel, by banded Cholesky (bandwidth 3)."""
    x = np.asarray(x, np.float64)
    F = x.shape[0]
    if F < 4 or lam == 0:
        return x.copy()
    band = jerk_matrix_bands(F, lam)
    L = np.zeros((F, 4))  # L[i, d] = L(i, i - d)
    for i in range(F):
        dmax = min(3, i)
        for d in range(dmax, -1, -1):
            j = i - d
            s = band[j, d]
            for k in range(i - dmax, j):
                s -= L[i, i - k] * L[j, j - k]
            L[i, d] = np.sqrt(s) if d == 0 else s / L[j, 0]
    y = np.zeros_like(x)
    for i in range(F):
        s = x[i].copy()
        for d in range(1, min(3, i) + 1):
            s -= L[i, d] * y[i - d]
        y[i] = s / L[i, 0]
    for i in range(F - 1, -1, -1):
        s = y[i].copy()
        for d in range(1, 4):
            if i + d < F:
                s -= L[i + d, d] * y[i + d]
        y[i] = s / L[i, 0]
    return y


def min_jerk_dense(x, lam: float) -> np.ndarray:
    x = np.asarray(x, np.float64)
    F = x.shape[0]
    if F < 4:
        return x.copy()
    D = np.zeros((F - 3, F))
    for r in range(F - 3):
        D[r, r : r + 4] = [-1, 3, -3, 1]
    return np.linalg.solve(np.eye(F) + lam * D.T @ D, x)


# -- selection ----------------------------------------------------------------------------------


def join_costs(a, b, scale: float) -> np.ndarray:
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    return quantise(scale * ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))


def viterbi_step(prev, pair, unary):
    tot = prev[:, None] + pair
    back = np.argmin(tot, axis=0)
    return unary + tot[back, np.arange(tot.shape[1])], back


def viterbi(unary_list, pair_list) -> np.ndarray:
    """unary_list[j] (C_j,) int64, pair_list[j-1] (C_{j-1}, C_j) int64 -> chosen index per link."""
    D = np.asarray(unary_list[0], np.int64)
    backs = []
    for j in range(1, len(unary_list)):
        D, back = viterbi_step(D, np.asarray(pair_list[j - 1], np.int64), np.asarray(unary_list[j], np.int64))
        backs.append(back)
    choice = np.zeros(len(unary_list), np.int64)
    choice[-1] = int(np.argmin(D))
    for j in range(len(unary_list) - 1, 0, -1):
        choice[j - 1] = backs[j - 1][choice[j]]
    return choice


# -- the generator --------------------------------------------------------------------------------


@dataclass
class Piece:
    first: int
    len: int
    unit: int
    level: int
    codes: tuple
    cands: np.ndarray
    costs: np.ndarray


@dataclass
class Map:
    x: np.ndarray
    y: np.ndarray
    m: np.ndarray | None
    base: int
    rows: int


def make_map(ix: Index, bounds, piece: Piece, e: int, kind: int) -> Map:
    x = np.asarray(bounds[piece.first : piece.first + piece.len + 1], np.float64)
    y = ix.source_knots(int(e))
    s = ix.phone_sentence[ix.seg_first[e]]
    return Map(
        x, y, fc_slopes(x, y) if kind == C1 else None, int(ix.offsets[s]), int(ix.offsets[s + 1] - ix.offsets[s])
    )


def _rows_at(ix: Index, mp: Map, s: np.ndarray) -> np.ndarray:
    """(len(s), K) PCs of the mapped segment's rows at source times s (s), linearly
    interpolated, clamped into the segment."""
    r = np.clip(s * ix.rate, 0.0, mp.rows - 1)
    i0 = np.minimum(np.floor(r), max(mp.rows - 2, 0)).astype(np.int64)
    frac = r - i0
    i1 = np.minimum(i0 + 1, mp.rows - 1)
    x0 = ix.pcs[mp.base + i0].astype(np.float64)
    x1 = ix.pcs[mp.base + i1].astype(np.float64)
    return x0 + frac[:, None] * (x1 - x0)


def sample(ix: Index, mp: Map, t, kind: int) -> np.ndarray:
    """(len(t), K) PCs of the mapped segment at target times t (clamped into its span)."""
    s = warp(kind, mp.x, mp.y, np.atleast_1d(t), mp.m)
    return _rows_at(ix, mp, s)


def sample_extended(ix: Index, mp: Map, t, kind: int) -> np.ndarray:
    """sample(), but beyond its knots the warp continues with its edge phone's secant slope
    (the source sentence's neighbouring rows, clamped into the sentence)."""
    t = np.atleast_1d(np.asarray(t, np.float64))
    s = warp(kind, mp.x, mp.y, t, mp.m)
    after = mp.y[-1] + (mp.y[-1] - mp.y[-2]) / (mp.x[-1] - mp.x[-2]) * (t - mp.x[-1])
    before = mp.y[0] + (mp.y[1] - mp.y[0]) / (mp.x[1] - mp.x[0]) * (t - mp.x[0])
    s = np.where(t > mp.x[-1], after, np.where(t < mp.x[0], before, s))
    return _rows_at(ix, mp, s)


def mono_join(a: Piece, b: Piece) -> bool:
    """The two monophones of one split diphone (cpp detail::mono_join): nothing overlaps there."""
    return a.len == 1 and b.len == 1 and a.unit == b.unit and b.first == a.first + 1


def join_corrections(ix: Index, bounds, pieces, ranks, options: GeneratorOptions, kind: int) -> np.ndarray | None:
    """(F, K): what the joins of spliced monophones add to the blend's weighted sum
    (GeneratorOptions.join_mode, cpp detail::join_correction), None when off."""
    mode, js = int(options.join_mode), float(options.join_s)
    if mode == 0 or js <= 0:
        return None
    b = np.asarray(bounds, np.float64)
    n = len(b) - 1
    lo = frame_ranges(b, ix.rate)
    F = int(lo[-1])
    t_all = b[0] + np.arange(F) / ix.rate
    extra = np.zeros((F, ix.pcs.shape[1]))

    def mean(p, rk, t):
        return np.mean([sample_extended(ix, make_map(ix, b, p, p.cands[r], kind), t, kind) for r in rk], axis=0)

    for q in range(len(pieces) - 1):
        pa, pb = pieces[q], pieces[q + 1]
        if not mono_join(pa, pb):
            continue
        i = pa.first
        jb = b[i + 1]
        ea, eb = min(js, 0.5 * (jb - b[i])), min(js, 0.5 * (b[i + 2] - jb))
        lo_t = jb - ea
        for side, ph, piece in ((True, i, pa), (False, i + 1, pb)):
            code = int(piece.codes[0])
            if (code == RISE and ph == 0) or (code == FALL and ph == n - 1):
                code = FLAT
            fr = np.arange(lo[ph], lo[ph + 1])
            t = t_all[fr]
            keep = t > lo_t if side else t < jb + eb
            fr, t = fr[keep], t[keep]
            if not len(fr):
                continue
            w = window(code, (t - b[ph]) * (1.0 / (b[ph + 1] - b[ph])))
            if mode == 1:
                d = mean(pb, ranks[q + 1], [jb])[0] - mean(pa, ranks[q], [jb])[0]
                r = 0.5 - 0.5 * np.cos(np.pi * (t - lo_t) / ea) if side else 0.5 + 0.5 * np.cos(np.pi * (t - jb) / eb)
                extra[fr] += ((0.5 if side else -0.5) * w * r)[:, None] * d
            else:
                c = 0.5 + 0.5 * np.cos(np.pi * (t - lo_t) / (ea + eb))
                va, vb = mean(pa, ranks[q], t), mean(pb, ranks[q + 1], t)
                g = w * (1.0 - c) if side else w * c
                extra[fr] += g[:, None] * ((vb - va) if side else (va - vb))
    return extra


#: Per-phone restriction flags (cpp/generator.h RestrictFlag).
NO_TRIPHONE, CUT_AFTER, UNMATCHED_LEFT, UNMATCHED_RIGHT = 1, 2, 4, 8


def _allowed(restriction, level: int, first: int) -> bool:
    if restriction is None:
        return True
    if any(restriction[first + j] & CUT_AFTER for j in range(level - 1)):
        return False
    return level < 3 or not restriction[first + 1] & NO_TRIPHONE


def _restricted(ix: Index, restriction, viseme, qids, level: int, first: int, entries: np.ndarray) -> np.ndarray:
    """The entries a piece keeps under the unmatched-side flags: those differing from the
    target's neighbours on the most flagged sides (all when none differs)."""
    if restriction is None or viseme is None:
        return entries
    left = bool(restriction[first] & UNMATCHED_LEFT)
    right = bool(restriction[first + level - 1] & UNMATCHED_RIGHT)
    if not (left or right):
        return entries
    vis = np.asarray(viseme, np.int64)
    n = len(qids)
    lc = int(vis[qids[first - 1] if first > 0 else 0]) if left else -1
    rc = int(vis[qids[first + level] if first + level < n else 0]) if right else -1
    miss = ix.context_mismatches(entries, vis, lc, rc)
    return entries[miss == miss.max()] if len(entries) and miss.max() > 0 else entries


def context_neighbours(nb, level: int, first: int, unit_end: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """((left, right), (left2, right2)): the target's neighbour phone ids of the piece
    [first, first + level) at distance 1 and 2, SIL (0) before the utterance's start, -1 (not
    counted) from `unit_end` on: the right neighbours count only inside the piece's unit
    (generator.h, w_context)."""
    left = int(nb[first - 1]) if first > 0 else 0
    left2 = int(nb[first - 2]) if first > 1 else 0
    right = int(nb[first + level]) if first + level < unit_end else -1
    right2 = int(nb[first + level + 1]) if first + level + 1 < unit_end else -1
    return (left, right), (left2, right2)


def run_cascade(qids, serve) -> None:
    """The query cascade's order (generator.h): every unit of min(3, N) phones asks
    `serve(level, first, codes, unit)` for one piece; a triphone it does not serve falls back
    to two diphones, a diphone to two monophones; a monophone it does not serve raises."""
    N = len(qids)
    L = min(3, N)

    def request(level, first, codes, unit):
        if serve(level, first, codes, unit):
            return
        if level == 3:
            request(2, first, (codes[0], FALL), unit)
            request(2, first + 1, (RISE, codes[2]), unit)
        elif level == 2:
            request(1, first, (codes[0],), unit)
            request(1, first + 1, (codes[1],), unit)
        else:
            raise ValueError(f"the database has no entry for phone id {qids[first]}")

    codes = (FLAT,) if L == 1 else ((RISE, FLAT, FALL) if L == 3 else (RISE, FALL))
    for u in range(N - L + 1):
        request(L, u, codes, u)


def _pieces(
    ix: Index, qids, bounds, options: GeneratorOptions, viseme=None, distance=None, phones=None, restriction=None
) -> list[Piece]:
    """The query cascade: every unit's pieces and their candidates (the context cost, when on,
    needs the table options.context_cost names: viseme, the (40,) class table, or distance,
    the (40, 40) graded one; graded reads the neighbours from `phones`, default the query ids;
    restriction: (N,) flags, NO_TRIPHONE ..., or None, whose unmatched sides need `viseme`)."""
    N = len(qids)
    cap, exact_tol, tau = options.cap, options.exact_tol, options.tau
    max_level = options.max_level
    table = context_table(options, viseme, distance)
    graded = options.context_cost == ContextCost.graded
    nb = np.asarray(phones if graded and phones is not None else qids, np.int64)

    def context(level, first, unit_end):
        if table is None or level >= 3:
            return None
        return (table, options.w_context, options.w_context2, *context_neighbours(nb, level, first, unit_end))

    L = min(3, N)
    out: list[Piece] = []

    def serve(level, first, codes, unit) -> bool:
        ids = qids[first : first + level]
        looked = level <= max_level and _allowed(restriction, level, first)
        allv = ix.lookup(level, ids) if looked else np.zeros(0, np.int32)
        allv = _restricted(ix, restriction, viseme, qids, level, first, np.asarray(allv, np.int32))
        if len(allv):
            tv = [bounds[first + j] - bounds[first] for j in range(1, level)]
            tv.append(bounds[first + level] - bounds[first])
            ex = ix.within(level, allv, tv, exact_tol)
            pool = ex if len(ex) else allv
            cands, costs = ix.nearest(level, pool, tv, tau, cap, context(level, first, unit + L))
            out.append(Piece(first, level, unit, 2 * (3 - level) + (0 if len(ex) else 1), tuple(codes), cands, costs))
        return bool(len(allv))

    run_cascade(qids, serve)
    return out


def _result(pieces: list[Piece], ranks, N: int) -> dict:
    L = min(3, N)
    level = np.full(N, -1, np.int8)
    for p in pieces:
        for i in range(p.first, p.first + p.len):
            own = min(max(i - 1, 0), N - 3) if L == 3 else 0
            if own == p.unit:
                level[i] = max(level[i], p.level)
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


def generate(
    ix: Index,
    phones,
    bounds,
    substitute,
    options: GeneratorOptions | None = None,
    last_stage=3,
    viseme=None,
    distance=None,
    restriction=None,
) -> dict:
    """The whole generator with `options` (default GeneratorOptions()); returns the same dict
    as _core.SegmentIndex.generate (stopping after the query (last_stage 1) or the selection
    (2) as it does; spans longer than max_level phones split without a lookup; w_context or
    w_context2 > 0: the context cost of diphone and monophone pieces with the table that
    options.context_cost names, which it then needs, as the C++ generator does: `viseme`, the
    (40,) class table (phones.VISEME_CLASS_IDS), or `distance`, the (40, 40) graded one
    (articulation.CONTEXT_DISTANCE); restriction: (N,) per-phone flags as the C++ generator's,
    or None)."""
    options = GeneratorOptions() if options is None else options
    options.validate()
    phones = np.asarray(phones, np.int64)
    bounds = np.asarray(bounds, np.float64)
    N = len(phones)
    K = ix.pcs.shape[1]
    qids = np.asarray(substitute, np.int64)[phones]
    selection, warp_kind, smooth_hz = options.selection, int(options.warp), options.smooth_hz
    k, w_cont, w_join = options.k, options.w_cont, options.w_join
    if restriction is not None:
        restriction = np.asarray(restriction, np.int64)
        if restriction.shape != (N,) or (restriction < 0).any() or (restriction > 15).any():
            raise ValueError(f"generator: restriction must be {N} flags 0..15")
        if (restriction & (UNMATCHED_LEFT | UNMATCHED_RIGHT)).any() and viseme is None:
            raise ValueError("generator: an unmatched-side restriction needs a viseme table")
    pieces = _pieces(ix, qids, bounds, options, viseme, distance, phones, restriction)
    P = len(pieces)
    if last_stage == 1:
        return _result(pieces, [[] for _ in pieces], N)
    inv_sd = 1.0 / np.sqrt(np.maximum(1e-12, ix.variance.astype(np.float64)))

    def maps(p):
        return [make_map(ix, bounds, p, e, warp_kind) for e in p.cands]

    def norm_sample(mp, t):
        return sample(ix, mp, t, warp_kind) * inv_sd

    if selection == Selection.kbest:
        ranks = [list(range(min(k, len(p.cands)))) for p in pieces]
    elif selection == Selection.original:
        ranks = [[0]]
        prev = make_map(ix, bounds, pieces[0], pieces[0].cands[0], warp_kind)
        for p in pieces[1:]:
            t = bounds[p.first + (1 if p.len >= 2 else 0)]
            y = norm_sample(prev, [t])[0]
            ms = maps(p)
            xs = np.stack([norm_sample(mp, [t])[0] for mp in ms])
            total = p.costs + quantise((w_cont / K) * ((xs - y) ** 2).sum(1))
            best = int(np.argmin(total))
            ranks.append([best])
            prev = ms[best]
    else:
        D = len(JOIN_FRAC) * K

        def join_times(a, b):
            lo = max(bounds[a.first], bounds[b.first])
            hi = min(bounds[a.first + a.len], bounds[b.first + b.len])
            return np.array([lo + f * (hi - lo) for f in JOIN_FRAC])

        unary = [p.costs for p in pieces]
        pairs = []
        for j in range(1, P):
            t = join_times(pieces[j - 1], pieces[j])
            A = np.stack([norm_sample(mp, t).reshape(-1) for mp in maps(pieces[j - 1])])
            B = np.stack([norm_sample(mp, t).reshape(-1) for mp in maps(pieces[j])])
            pairs.append(join_costs(A, B, w_join / D))
        ranks = [[int(c)] for c in viterbi(unary, pairs)]
    if last_stage == 2:
        return _result(pieces, ranks, N)

    lo = frame_ranges(bounds, ix.rate)
    F = int(lo[-1])
    t_all = bounds[0] + np.arange(F) / ix.rate
    trajs = []
    for p, rk in zip(pieces, ranks):
        fr = np.arange(lo[p.first], lo[p.first + p.len])
        segs = [sample(ix, make_map(ix, bounds, p, p.cands[r], warp_kind), t_all[fr], warp_kind) for r in rk]
        trajs.append(np.sum(segs, axis=0) / len(segs) if len(segs) > 1 else segs[0])
    codes = np.array([list(p.codes) + [0] * (3 - p.len) for p in pieces], np.uint8)
    extra = join_corrections(ix, bounds, pieces, ranks, options, warp_kind)
    out = blend(bounds, ix.rate, [p.first for p in pieces], [p.len for p in pieces], codes, trajs, extra)
    if smooth_hz and smooth_hz > 0:
        out = min_jerk(out, min_jerk_lambda(smooth_hz, ix.rate))
    return {"pcs": out.astype(np.float32), **_result(pieces, ranks, N)}
