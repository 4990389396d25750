"""Caps for the holes of the face mesh: the mouth and the eyes are closed by dark cones set back
into the head, so that an open mouth reads as open; the face's outline stays open."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from ... import facemesh

#: How far the caps' apexes sit behind their hole (mm): deep for the mouth, shallow for the eyes.
MOUTH_DEPTH_MM = 14.0
EYE_DEPTH_MM = 3.0
#: The cap kinds the C++ renderer knows.
MOUTH, EYE = 1, 2


def boundary_loops(triangles: np.ndarray) -> list[list[int]]:
    """The closed boundary loops of a triangle mesh (edges used by one triangle), longest first."""
    count: dict[tuple[int, int], int] = defaultdict(int)
    for a, b, c in np.asarray(triangles, dtype=np.int64).tolist():
        for e in ((a, b), (b, c), (c, a)):
            count[(min(e), max(e))] += 1
    adj: dict[int, list[int]] = defaultdict(list)
    for (a, b), n in count.items():
        if n == 1:
            adj[a].append(b)
            adj[b].append(a)
    loops, seen = [], set()
    for start in sorted(adj):
        if start in seen or len(adj[start]) != 2:
            continue  # vertices where boundaries touch are left out: no simple loop there
        loop, prev, cur = [start], start, adj[start][0]
        seen.add(start)
        simple = True
        while cur != start:
            if cur in seen or len(adj[cur]) != 2:
                simple = False
                break
            loop.append(cur)
            seen.add(cur)
            a, b = adj[cur]
            prev, cur = cur, (b if a == prev else a)
        if simple and len(loop) >= 3:
            loops.append(loop)
    return sorted(loops, key=len, reverse=True)


def face_caps(triangles: np.ndarray) -> list[tuple[np.ndarray, int, float]]:
    """Caps for the Face Mesh's holes: the inner-lip loop (mouth) and the two eye loops.

    A loop is the mouth if it holds both inner-lip mid points (13, 14), an eye if it holds an
    inner eye corner (133 or 362); other loops (the outline of the face) stay open.
    """
    caps = []
    for loop in boundary_loops(triangles):
        s = set(loop)
        if {facemesh.UPPER_LIP_INNER, facemesh.LOWER_LIP_INNER} <= s:
            caps.append((np.asarray(loop, np.int32), MOUTH, MOUTH_DEPTH_MM))
        elif facemesh.EYE_INNER_RIGHT in s or facemesh.EYE_INNER_LEFT in s:
            caps.append((np.asarray(loop, np.int32), EYE, EYE_DEPTH_MM))
    return caps
