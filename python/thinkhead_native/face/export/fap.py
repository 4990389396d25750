"""MPEG-4 facial animation parameters (FAPs) as a classic ASCII .fap file.

File layout (MPEG-4 FBA, FAP file version 2.1):

    # comment lines (FAPU values in mm, the FAPs written, sign conventions)
    2.1 <name> <fps> <nframes>
    <68 mask values 0/1>            one pair of lines per frame
    <frame> <value of each FAP whose mask is 1, in FAP order>

FAP 1 (viseme) and 2 (expression) are never set. Values are integers in FAPU: the feature
point's displacement from the neutral face along the FAP's axis, times its sign, divided by
the FAPU (a distance on the neutral face / 1024). The description's `faps` table says which
feature point, axis, sign and unit each FAP uses, and which FAPs are relative to the jaw.
"""

from __future__ import annotations

import numpy as np

from ...errors import InputError
from ...files import atomic_output

N_FAPS = 68


def _fp_positions(motion, description, arr):
    """{fp: (..., 3)} for the feature points whose points the motion has."""
    where = {int(p): j for j, p in enumerate(motion.point_ids)}
    out = {}
    for key, pts in description.feature_points.items():
        if all(p in where for p in pts):
            out[key] = arr[..., [where[p] for p in pts], :].mean(axis=-2)
    return out


def fapu_mm(motion, description) -> dict:
    """{unit: distance in mm on the motion's neutral face} (FAPU = distance / 1024)."""
    fp = _fp_positions(motion, description, motion.rest)
    out = {}
    for unit, (a, b, axis) in description.fapu.items():
        if a in fp and b in fp:
            d = abs(float(fp[a][axis] - fp[b][axis]))
            if d <= 1e-6:
                raise InputError(
                    f"{description.path}: key 'fapu.{unit}': feature points {a} and {b} "
                    "coincide on the neutral face (zero unit)"
                )
            out[unit] = d
    return out


def fap_values(motion, description):
    """(faps: list of FapDef written, values (F, len(faps)) float in FAPU, fapu_mm dict)."""
    units = fapu_mm(motion, description)
    rest = _fp_positions(motion, description, motion.rest)
    now = _fp_positions(motion, description, motion.points.astype(np.float64))
    faps, cols = [], []
    for f in description.faps:
        need = [f.feature_point] + ([f.relative_to] if f.relative_to else [])
        if f.fapu not in units or any(k not in now for k in need):
            continue  # the motion lacks the points: FAP masked out
        d = now[f.feature_point][:, f.axis] - rest[f.feature_point][f.axis]
        if f.relative_to:
            d = d - (now[f.relative_to][:, f.axis] - rest[f.relative_to][f.axis])
        faps.append(f)
        cols.append(f.sign * d / units[f.fapu] * 1024.0)
    if not faps:
        raise InputError(f"{description.path}: none of its FAPs can be computed from the motion's points")
    return faps, np.stack(cols, axis=1), units


def write_fap(path, motion, description, name: str | None = None, comments: bool = True):
    """Write the .fap file; returns the path. `comments=False` leaves out the '#' lines (for
    readers that expect the header on the first line)."""
    faps, values, units = fap_values(motion, description)
    ints = np.rint(values).astype(np.int64)
    mask = np.zeros(N_FAPS, dtype=int)
    mask[[f.fap - 1 for f in faps]] = 1
    mask_line = " ".join(map(str, mask))
    name = name or motion.name
    with atomic_output(path) as tmp, open(tmp, "w", encoding="ascii", newline="\n") as f:
        if comments:
            _comments(f, motion, faps, units)
        f.write(f"2.1 {name.replace(' ', '_')} {motion.fps:g} {motion.n_frames}\n")
        for k in range(motion.n_frames):
            f.write(mask_line + "\n")
            f.write(f"{k} " + " ".join(map(str, ints[k])) + "\n")
    return path


def _comments(f, motion, faps, units):
    """The '#' lines before the header: frame rate, FAPU in mm, the FAPs and their signs."""
    f.write(f"# thinkhead-native MPEG-4 FAP file; fps {motion.fps:g}; frames {motion.n_frames}\n")
    f.write(
        "# units: FAPU = distance on the neutral face / 1024; "
        + ", ".join(f"{u} = {mm:.3f} mm/1024" for u, mm in units.items())
        + "\n"
    )
    f.write(
        "# FAPs (number name feature-point axis sign unit): value = sign * displacement / FAPU"
        + "; 'rel' = minus the jaw's (2.1) displacement\n"
    )
    for fd in faps:
        rel = f" rel {fd.relative_to}" if fd.relative_to else ""
        f.write(f"#   {fd.fap} {fd.name} {fd.feature_point} {'xyz'[fd.axis]} {fd.sign:+d} {fd.fapu}{rel}\n")


def read_fap(path):
    """(name, fps, mask (F, 68) bool, values (F, 68) int with 0 where masked out) of a .fap file."""
    with open(path, encoding="ascii") as f:
        lines = [(n, ln.split()) for n, ln in enumerate(f, 1) if ln.strip() and not ln.startswith("#")]
    if not lines or len(lines[0][1]) != 4 or lines[0][1][0] not in ("2.1", "2.0"):
        raise InputError(f"{path}:1: expected the header '2.1 <name> <fps> <nframes>'")
    _, (ver, name, fps, nframes) = lines[0]
    nframes = int(nframes)
    body = lines[1:]
    if len(body) != 2 * nframes:
        raise InputError(f"{path}: header says {nframes} frames, file has {len(body) / 2:g}")
    mask = np.zeros((nframes, N_FAPS), dtype=bool)
    vals = np.zeros((nframes, N_FAPS), dtype=np.int64)
    for k in range(nframes):
        (nm, m), (nv, v) = body[2 * k], body[2 * k + 1]
        if len(m) != N_FAPS:
            raise InputError(f"{path}:{nm}: expected {N_FAPS} mask values, got {len(m)}")
        mask[k] = [x == "1" for x in m]
        if int(v[0]) != k or len(v) - 1 != mask[k].sum():
            raise InputError(f"{path}:{nv}: expected frame {k} and {mask[k].sum()} values")
        vals[k, mask[k]] = [int(x) for x in v[1:]]
    return name, float(fps), mask, vals
