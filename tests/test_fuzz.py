"""Fuzzing (hypothesis): the file readers and the C++ kernels with hostile input.

- timing files (`timing.read_timing` and each format's reader): random bytes, and valid
  files rebuilt from random, partly wrong tokens -> a `PhoneTiming` or an `InputError`
  of one line, nothing else (test_timing.py also mutates its sample files);
- the database reader (`dbfile.read_container`, `MotionDatabase.load`): a small valid file
  with flipped bytes, truncations and splices, and with a damaged header or arrays whose
  checksum is made right again (so the checks behind the checksum are reached) -> a
  database or an `InputError`;
- the C++ kernels of `_core` (spline resampling, segment index and generator, warps,
  blend, smoothing, selection) and the renderer `_render`, with random shapes, dtypes,
  NaN/inf and empty arrays -> a result or `ValueError`/`TypeError`, never a crash.

Profiles (tests/conftest.py): a fixed, reproducible 200 cases per test by default;
THINKHEAD_FUZZ_EXAMPLES=N runs N random ones. The number of cases run is printed at the
end of the session. Run them under the sanitizers with scripts/sanitize.sh.
"""

from __future__ import annotations

import json
import math
import struct
import zlib

import numpy as np
import pytest
import synth
from conftest import FUZZ_CASES, fuzz_profile
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from thinkhead_native import _core, phones
from thinkhead_native.errors import InputError
from thinkhead_native.motion import dbfile
from thinkhead_native.motion import generator as G
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.speech import timing as tm

FUZZ = fuzz_profile()


def count(name: str) -> None:
    FUZZ_CASES[name] = FUZZ_CASES.get(name, 0) + 1


def one_line(exc: BaseException) -> None:
    msg = str(exc)
    assert msg and "\n" not in msg, repr(msg)


# ------------------------------------------------------------------------------ timing files

READERS = {
    "seg": tm.read_seg,
    "htk": tm.read_lab,
    "textgrid": tm.read_textgrid,
    "pho": tm.read_pho,
    "json": tm.read_json,
    "auto": tm.read_timing,
}
EXT = {"seg": ".seg", "htk": ".lab", "textgrid": ".TextGrid", "pho": ".pho", "json": ".json", "auto": ".dat"}


def _check_timing(reader, path):
    try:
        t = reader(path)
    except InputError as exc:
        one_line(exc)
        assert str(path) in str(exc)
        return None
    assert len(t) >= 1 and t.starts[0] == 0.0
    assert np.all(t.durations > 0) and np.all(np.isfinite(t.boundaries))
    assert t.end <= tm.MAX_TOTAL_S
    return t


@FUZZ
@given(data=st.binary(max_size=600), fmt=st.sampled_from(sorted(READERS)))
def test_timing_readers_on_random_bytes(tmp_path, data, fmt):
    count("timing readers, random bytes")
    p = tmp_path / f"f{EXT[fmt]}"
    p.write_bytes(data)
    _check_timing(READERS[fmt], p)


# Tokens that look like a timing file's: phones of several sets, numbers of every kind, separators.
_PHONE = st.sampled_from(["pau", "h#", "sil", "b", "AA1", "ih", "@", "Q", "zz", "", "\u00e9", "SIL", "ng", "x"])
_NUM = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    st.integers(-(10**12), 10**12).map(str),
    st.sampled_from(["0", "0.1", "-0", "1e400", "nan", "inf", "1e-320", "00.5", ".5", "5.", "1_0"]),
)


@st.composite
def _timing_text(draw):
    fmt = draw(st.sampled_from(["seg", "htk", "pho", "json", "textgrid"]))
    rows = draw(st.lists(st.tuples(_PHONE, _NUM, _NUM), max_size=12))
    if fmt == "seg":
        body = "\n".join(f"{b} 125 {p}" for p, _, b in rows)
        text = draw(st.sampled_from(["", "separator ;\nnfields 1\n"])) + "#\n" + body
    elif fmt == "htk":
        text = "\n".join(f"{a} {b} {p}" for p, a, b in rows)
    elif fmt == "pho":
        text = "\n".join(f"{p} {b} {draw(st.sampled_from(['', '50 120', '150 -1', '10']))}" for p, _, b in rows)
    elif fmt == "json":
        text = json.dumps({"phones": [{"phone": p, "start": a, "end": b} for p, a, b in rows]})
        text = text.replace('"', "") if draw(st.booleans()) and not rows else text
        # Numbers as raw tokens (nan, 1e400, ...), as a hand-written file could hold them.
        for _p, a, b in rows:
            text = text.replace(json.dumps(a), a, 1).replace(json.dumps(b), b, 1)
    else:
        n = draw(st.integers(-1, len(rows) + 2))
        ivs = "".join(f'{a} {b} "{p}"\n' for p, a, b in rows)
        text = (
            f'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n{draw(_NUM)}\n<exists>\n1\n'
            f'"IntervalTier"\n"phones"\n0\n{draw(_NUM)}\n{n}\n{ivs}'
        )
    return fmt, text


@FUZZ
@given(case=_timing_text(), auto=st.booleans())
def test_timing_readers_on_generated_files(tmp_path, case, auto):
    count("timing readers, generated files")
    fmt, text = case
    p = tmp_path / f"f{'.txt' if auto else EXT[fmt]}"
    p.write_text(text, encoding="utf-8")
    _check_timing(tm.read_timing, p)


# ------------------------------------------------------------------------------ database reader

_SENTENCES = [
    (["SIL", "B", "IH", "N", "SIL"], [0.2, 0.08, 0.1, 0.07, 0.25]),
    (["SIL", "L", "EY", "SIL"], [0.15, 0.06, 0.2, 0.3]),
]


@pytest.fixture(scope="module")
def small_db_bytes(tmp_path_factory):
    path = tmp_path_factory.mktemp("db") / "small.thdb"
    synth.make_db(_SENTENCES, k=3, points=4).save(path)
    data = path.read_bytes()
    assert len(data) < 20000
    return data


def _fix_checksum(data: bytearray) -> bytes:
    """Make the trailer's length and CRC right for `data` (whose last bytes are the trailer)."""
    n = dbfile.MOTION_DB.trailer_len
    if len(data) < n + len(dbfile.MAGIC) + 8:
        return bytes(data)
    body = bytes(data[:-n])
    return body + dbfile.TRAILER + struct.pack("<QI", len(data), zlib.crc32(body) & 0xFFFFFFFF)


def _load_or_input_error(path):
    try:
        db = MotionDatabase.load(path)
    except InputError as exc:
        one_line(exc)
        assert str(path) in str(exc)
        return None
    # What loads is usable: the generator's index accepts it and it can speak.
    gen = G.Generator(db)
    gen.generate([("SIL", 0.0, 0.2), ("B", 0.2, 0.3), ("SIL", 0.3, 0.5)])
    return db


@FUZZ
@given(
    ops=st.lists(
        st.tuples(
            st.sampled_from(["flip", "truncate", "splice", "zero", "dup"]), st.integers(0, 10**6), st.integers(0, 255)
        ),
        min_size=1,
        max_size=4,
    ),
    fix=st.booleans(),
)
def test_database_reader_on_mutated_files(tmp_path, small_db_bytes, ops, fix):
    count("database reader, mutated files")
    data = bytearray(small_db_bytes)
    for op, pos, val in ops:
        i = pos % max(len(data), 1)
        if op == "flip" and data:
            data[i] ^= val or 1
        elif op == "truncate":
            del data[i:]
        elif op == "splice":
            data[i:i] = small_db_bytes[val * 37 % len(small_db_bytes) :][:val]
        elif op == "zero":
            data[i : i + val] = bytes(len(data[i : i + val]))
        elif op == "dup":
            data[i:i] = data[i : i + val]
    if fix:
        data = bytearray(_fix_checksum(data))
    p = tmp_path / "db.thdb"
    p.write_bytes(bytes(data))
    _load_or_input_error(p)


def _split(data: bytes):
    start = len(dbfile.MAGIC) + 8
    version, hlen = struct.unpack_from("<II", data, len(dbfile.MAGIC))
    return json.loads(data[start : start + hlen].decode()), start, hlen


_JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-(2**70), 2**70), st.floats(), st.text(max_size=8)),
    lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.text(max_size=6), c, max_size=3)),
    max_leaves=8,
)


@st.composite
def _header_edit(draw, header):
    """A path into the header (arrays table or meta) and a new value for it."""
    where = draw(st.sampled_from(["array", "meta", "top"]))
    tables = header.get("arrays") if isinstance(header.get("arrays"), dict) else {}
    tables = sorted(k for k, v in tables.items() if isinstance(v, dict))
    if where == "array" and tables:
        name = draw(st.sampled_from(tables))
        key = draw(st.sampled_from(["dtype", "shape", "offset", "nbytes"]))
        special = {
            "dtype": st.sampled_from(["<f8", "<i2", "|u1", "<c8", "O", "|b1", "<U4", "x", "<f4", "<V3"]),
            "shape": st.lists(st.integers(-3, 10**12), max_size=4),
            "offset": st.integers(-(10**6), 10**7),
            "nbytes": st.integers(-10, 10**7),
        }[key]
        return ("arrays", name, key), draw(st.one_of(special, _JSON_VALUES))
    if where == "meta" and isinstance(header.get("meta"), dict):
        key = draw(st.sampled_from(sorted(header["meta"]) + ["phone_set", "rate", "source_rate"]))
        special = {
            "rate": st.sampled_from([0, -300, 1e-300, 1e300, float("nan"), "300", 25]),
            "source_rate": st.sampled_from([0, -25, 1e-300, 1e300, 300, "25", 1]),
            "sentence_ids": st.lists(st.text(max_size=3), max_size=4),
        }.get(key, _JSON_VALUES)
        return ("meta", key), draw(st.one_of(special, _JSON_VALUES))
    key = draw(st.sampled_from(["format", "version", "meta", "arrays", "extra"]))
    return (key,), draw(_JSON_VALUES)


@FUZZ
@given(data=st.data())
def test_database_reader_on_damaged_headers_with_good_checksums(tmp_path, small_db_bytes, data):
    count("database reader, damaged headers (valid checksum)")
    header, start, hlen = _split(small_db_bytes)
    for _ in range(data.draw(st.integers(1, 3))):
        path, value = data.draw(_header_edit(header))
        node = header
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    try:
        raw = json.dumps(header, separators=(",", ":"), allow_nan=True).encode()
    except (ValueError, OverflowError):
        return
    if len(raw) > hlen:
        raw = raw[:hlen]  # a header cut short
    raw += b" " * (hlen - len(raw))
    blob = bytearray(small_db_bytes[:start] + raw + small_db_bytes[start + hlen :])
    p = tmp_path / "db.thdb"
    p.write_bytes(_fix_checksum(blob))
    _load_or_input_error(p)


@FUZZ
@given(
    name=st.sampled_from(
        [
            "pcs_src",
            "src_offsets",
            "phone_id",
            "phone_start",
            "phone_end",
            "phone_offsets",
            "seg_level",
            "seg_first",
            "seg_vector",
            "triangles",
            "variance",
            "mean",
            "basis",
        ]
    ),
    index=st.integers(0, 10**6),
    value=st.one_of(st.floats(width=32), st.integers(-(2**40), 2**40), st.sampled_from([0, -1, 255, 2**31 - 1])),
)
def test_database_reader_on_damaged_arrays_with_good_checksums(tmp_path, small_db_bytes, name, index, value):
    count("database reader, damaged arrays (valid checksum)")
    header, _, _ = _split(small_db_bytes)
    d = header["arrays"][name]
    arr = np.frombuffer(
        small_db_bytes, np.dtype(d["dtype"]), count=d["nbytes"] // np.dtype(d["dtype"]).itemsize, offset=d["offset"]
    ).copy()
    if arr.size == 0:
        return
    with np.errstate(over="ignore", invalid="ignore"):
        if arr.dtype.kind == "f":
            arr[index % arr.size] = np.float64(value)
        else:
            info = np.iinfo(arr.dtype)
            v = int(value) if math.isfinite(value) else 0
            arr[index % arr.size] = min(max(v, info.min), info.max)
    blob = bytearray(small_db_bytes)
    blob[d["offset"] : d["offset"] + d["nbytes"]] = arr.tobytes()
    p = tmp_path / "db.thdb"
    p.write_bytes(_fix_checksum(blob))
    _load_or_input_error(p)


# ------------------------------------------------------------------------------ C++ kernels

_DTYPES = st.sampled_from([np.float32, np.float64, np.int32, np.int64, np.uint8, np.int8, np.bool_, np.float16])
_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=32, allow_subnormal=False)
_RATES = st.one_of(
    st.sampled_from([0.0, -1.0, 1.0, 25.0, 300.0, 1e-300, 1e300, math.nan, math.inf, -math.inf, 7.3]),
    st.floats(allow_nan=True, allow_infinity=True),
)


def _arrays(dtype=_DTYPES, max_dims=3, max_side=6, elements=None):
    def build(dt):
        dt = np.dtype(dt)
        if elements is not None and dt.kind == "f":
            el = elements
        elif dt.kind == "f":
            el = st.floats(allow_nan=True, allow_infinity=True, width=min(dt.itemsize * 8, 64))
        else:
            el = None
        return hnp.arrays(
            dt, hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=max_side), elements=el
        )

    return dtype.flatmap(build) if not isinstance(dtype, np.dtype) else build(dtype)


def kernel(name, fn, *args):
    """Call a kernel; it returns or raises ValueError/TypeError (a bad argument), nothing else."""
    count(name)
    try:
        return fn(*args)
    except (ValueError, TypeError) as exc:
        assert str(exc)
        return None


@FUZZ
@given(traj=_arrays(), rate_in=_RATES, rate_out=_RATES)
def test_spline_resample(traj, rate_in, rate_out):
    with np.errstate(all="ignore"):
        m = (traj.shape[0] - 1) * np.float64(rate_out) / np.float64(rate_in) if traj.ndim else 0
    if 1e6 < m < 1e8:  # legal, but too big for a test
        return
    out = kernel("_core.spline_resample", _core.spline_resample, traj, rate_in, rate_out)
    if out is not None:
        assert out.dtype == np.float32 and out.shape[1:] == traj.shape[1:]
        assert np.isfinite(out).all()


@FUZZ
@given(traj=_arrays(), rate_in=_RATES, times=_arrays(st.just(np.float64), max_dims=2, max_side=8))
def test_spline_at_times(traj, rate_in, times):
    out = kernel("_core.spline_at_times", _core.spline_at_times, traj, rate_in, times)
    if out is not None:
        assert len(out) == len(times) and np.isfinite(out).all()


@FUZZ
@given(
    y=_arrays(max_dims=2, max_side=12),
    src=st.lists(st.integers(-3, 20), max_size=5),
    dst=st.lists(st.integers(-3, 300), max_size=5),
    rate_in=_RATES,
    rate_out=_RATES,
    out_rows=st.integers(0, 300),
    out_ch=st.integers(0, 4),
)
def test_spline_resample_batch(y, src, dst, rate_in, rate_out, out_rows, out_ch):
    out = np.zeros((out_rows, out_ch), np.float32)
    kernel(
        "_core.spline_resample_batch",
        _core.spline_resample_batch,
        y,
        np.array(src, np.int64),
        rate_in,
        rate_out,
        out,
        np.array(dst, np.int64),
    )


@FUZZ
@given(n=st.integers(0, 2**40), rate_in=_RATES, rate_out=_RATES)
def test_resampled_length(n, rate_in, rate_out):
    m = kernel("_core.resampled_length", _core.resampled_length, n, rate_in, rate_out)
    if m is not None:
        assert m >= 0


@pytest.fixture(scope="module")
def fuzz_db():
    return synth.make_db(synth.grid_sentences(6, seed=5), k=3)


_DB_FIELDS = [
    "phone_id",
    "phone_start",
    "phone_end",
    "phone_offsets",
    "seg_level",
    "seg_first",
    "seg_vector",
    "pcs",
    "offsets",
    "variance",
]


@st.composite
def _index_args(draw, db):
    """The segment index's arguments from a valid database with some arrays spoilt."""
    args = {k: np.array(getattr(db, k)) for k in _DB_FIELDS}
    for _ in range(draw(st.integers(0, 3))):
        k = draw(st.sampled_from(_DB_FIELDS))
        a = args[k]
        how = draw(st.sampled_from(["value", "value", "shape", "empty", "dtype"]))
        if how == "value" and a.size:
            i = draw(st.integers(0, a.size - 1))
            flat = a.reshape(-1).copy()
            if a.dtype.kind == "f":
                with np.errstate(all="ignore"):
                    flat[i] = draw(st.one_of(_FLOATS, st.sampled_from([-1.0, 0.0, 1e9])))
            elif a.dtype.kind == "b":
                flat[i] = not flat[i]
            else:
                info = np.iinfo(a.dtype)
                special = [v for v in (0, -1, 1, 40, 63, 64, 255, info.max, info.min) if info.min <= v <= info.max]
                flat[i] = draw(st.one_of(st.sampled_from(special), st.integers(info.min, info.max)))
            args[k] = flat.reshape(a.shape)
        elif how == "shape":
            args[k] = draw(_arrays(st.just(a.dtype), max_dims=3, max_side=5))
        elif how == "empty":
            args[k] = a.reshape(-1)[:0]
        else:
            with np.errstate(all="ignore"):
                args[k] = a.astype(draw(_DTYPES))
    rate = draw(st.one_of(st.just(float(db.rate)), _RATES))
    exclude = draw(st.one_of(st.none(), st.lists(st.integers(0, 1), max_size=8).map(lambda v: np.array(v, np.uint8))))
    return [args[k] for k in _DB_FIELDS] + [rate, exclude]


@st.composite
def _generate_args(draw):
    n = draw(st.integers(0, 8))
    ids = draw(
        st.lists(st.one_of(st.integers(0, len(phones.PHONES) - 1), st.sampled_from([40, 255])), min_size=n, max_size=n)
    )
    steps = draw(st.lists(st.one_of(st.floats(0.01, 0.3), _FLOATS), min_size=n, max_size=n))
    with np.errstate(all="ignore"):
        bounds = np.concatenate([[draw(st.sampled_from([0.0, 0.5, -0.1]))], np.cumsum(np.array(steps, np.float64))])
    if draw(st.booleans()):
        bounds = draw(_arrays(st.just(np.float64), max_dims=1, max_side=10))
    sub = np.arange(len(phones.PHONES), dtype=np.uint8)
    if draw(st.booleans()):
        sub[draw(st.integers(0, len(sub) - 1))] = draw(st.sampled_from([0, 39, 40, 255]))
    return [
        np.array(ids, np.uint8),
        bounds,
        sub,
        draw(_generator_options()),
        draw(st.integers(0, 4)),
        draw(_viseme_tables()),
        draw(_distance_tables()),
    ]


@st.composite
def _generator_options(draw):
    """GeneratorOptions with every field possibly out of range (enums too: a cast makes those),
    or, half of the time, valid ones (so that the pipelines run)."""
    if draw(st.booleans()):
        return _core.GeneratorOptions(
            selection=draw(st.sampled_from(["original", "dp", "kbest"])),
            warp=draw(st.sampled_from(["c0", "c1"])),
            k=draw(st.integers(1, 5)),
            cap=draw(st.integers(1, 9)),
            max_level=draw(st.integers(1, 3)),
            exact_tol=draw(st.sampled_from([0.0, 0.01])),
            context_cost=draw(st.sampled_from(["viseme", "graded"])),
            w_context=draw(st.sampled_from([0.0, 4.0])),
            w_context2=draw(st.sampled_from([0.0, 1.0])),
            dp_lag=draw(st.integers(0, 3)),
        )
    return _core.GeneratorOptions(
        selection=_core.Selection(draw(st.integers(-1, 3))),
        warp=_core.Warp(draw(st.integers(-1, 2))),
        smooth_hz=draw(st.one_of(st.sampled_from([0.0, 12.0, 149.0, 150.0, -1.0]), _FLOATS.map(float))),
        k=draw(st.integers(-1, 8)),
        cap=draw(st.integers(-1, 50)),
        exact_tol=draw(st.sampled_from([0.0, 0.01, -1.0, math.nan, math.inf, 1e300])),
        tau=draw(st.sampled_from([0.02, 0.0, -0.02, math.nan, 1e-300, math.inf])),
        w_cont=draw(st.sampled_from([1.0, 0.0, -1.0, math.nan, 1e300])),
        w_join=draw(st.sampled_from([1.0, 0.0, -1.0, math.inf, 1e300])),
        max_level=draw(st.integers(0, 4)),
        context_cost=_core.ContextCost(draw(st.integers(-1, 2))),
        w_context=draw(st.sampled_from([0.0, 4.0, -1.0, math.nan, 1e300])),
        w_context2=draw(st.sampled_from([0.0, 1.0, -1.0, math.inf])),
        dp_lag=draw(st.integers(-1, 20)),
    )


def _viseme_tables():
    bad = G.VISEME_TABLE.copy()
    bad[5] = 40
    return st.sampled_from([None, G.VISEME_TABLE, G.VISEME_TABLE, G.VISEME_TABLE, bad, G.VISEME_TABLE[:7]])


def _distance_tables():
    nan, big = G.CONTEXT_DISTANCE.copy(), G.CONTEXT_DISTANCE.copy()
    nan[1, 2], big[3, 4] = np.nan, 2.0
    good = G.CONTEXT_DISTANCE
    return st.sampled_from([None, good, good, good, nan, big, good[:7], good.ravel()])


@FUZZ
@given(data=st.data())
def test_segment_index_and_generator(fuzz_db, data):
    args = data.draw(_index_args(fuzz_db))
    ix = kernel("_core.SegmentIndex", _core.SegmentIndex, *args)
    if ix is None:
        ix = G.build_index(fuzz_db)
    level = data.draw(st.integers(0, 4))
    ids = np.array(data.draw(st.lists(st.integers(0, 255), max_size=4)), np.uint8)
    vec = data.draw(_arrays(st.just(np.float64), max_dims=1, max_side=4))
    kernel("SegmentIndex.lookup", ix.lookup, level, ids)
    kernel("SegmentIndex.within", ix.within, level, ids, vec, data.draw(_FLOATS.map(float)))
    kernel(
        "SegmentIndex.nearest",
        ix.nearest,
        level,
        ids,
        vec,
        data.draw(_FLOATS.map(float)),
        data.draw(st.integers(-2, 50)),
    )
    gargs = data.draw(_generate_args())
    out = kernel("SegmentIndex.generate", ix.generate, *gargs)
    if out is not None and gargs[4] == 3:
        assert np.isfinite(out["pcs"]).all()


@FUZZ
@given(data=st.data())
def test_generator_stream(fuzz_db, data):
    """The stream with hostile options and phones: a result or ValueError/TypeError; what it
    delivers is finite and, once finished, as many frames as the timing has."""
    ix = G.segment_index(fuzz_db)
    good = G.substitute_table(ix.present())
    sub = data.draw(st.sampled_from([good, good, good, np.zeros(3, np.uint8)]))
    s = kernel(
        "_core.GeneratorStream",
        _core.GeneratorStream,
        ix,
        sub,
        data.draw(_generator_options()),
        data.draw(_viseme_tables()),
        data.draw(_distance_tables()),
    )
    if s is None:
        return
    n = data.draw(st.integers(0, 12))
    ids = data.draw(
        st.lists(st.one_of(st.integers(0, len(phones.PHONES) - 1), st.sampled_from([40, 255])), min_size=n, max_size=n)
    )
    steps = data.draw(st.lists(st.one_of(st.floats(0.01, 0.3), _FLOATS), min_size=n, max_size=n))
    start = data.draw(st.sampled_from([0.0, 0.3, -0.1]))
    end, frames = start, []
    for i, (p, d) in enumerate(zip(ids, steps)):
        with np.errstate(all="ignore"):
            end = float(np.float64(end) + np.float64(d))
        if i == 0:
            kernel("GeneratorStream.push_first", s.push_first, p, start, end)
        else:
            kernel("GeneratorStream.push", s.push, p, end)
        frames.append(s.take())
    if kernel("GeneratorStream.finish", s.finish) is None and s.finished:
        frames.append(s.take())
    out = np.concatenate(frames) if frames else np.zeros((0, fuzz_db.n_pcs), np.float32)
    assert np.isfinite(out).all() and len(out) == s.frames_taken


@FUZZ
@given(
    kind=st.integers(-1, 2),
    x=_arrays(st.just(np.float64), max_dims=2, max_side=70),
    y=_arrays(st.just(np.float64), max_dims=2, max_side=70),
    t=_arrays(st.just(np.float64), max_dims=2),
    sorted_=st.booleans(),
)
def test_warp_and_slopes(kind, x, y, t, sorted_):
    if sorted_ and x.ndim == 1 and y.shape == x.shape:
        with np.errstate(invalid="ignore"):
            x, y = np.sort(x), np.sort(y)
    kernel("_core.warp", _core.warp, kind, x, y, t)
    kernel("_core.fc_slopes", _core.fc_slopes, x, y)


@FUZZ
@given(
    bounds=_arrays(st.just(np.float64), max_dims=2, max_side=8),
    rate=_RATES,
    first=st.lists(st.integers(-2, 8), max_size=4),
    length=st.lists(st.integers(-1, 4), max_size=4),
    codes=_arrays(st.just(np.uint8), max_dims=2, max_side=4),
    rows=st.lists(st.integers(0, 40), max_size=4),
    ch=st.integers(0, 3),
    nan=st.booleans(),
)
def test_output_frames_and_blend(bounds, rate, first, length, codes, rows, ch, nan):
    kernel("_core.output_frames", _core.output_frames, bounds, rate)
    trajs = [np.full((r, ch), np.nan if nan else 1.0) for r in rows]
    kernel(
        "_core.blend", _core.blend, bounds, rate, np.array(first, np.int32), np.array(length, np.int32), codes, trajs
    )


@FUZZ
@given(
    bounds=st.lists(st.floats(0.02, 0.5), min_size=1, max_size=6), rate=st.sampled_from([25.0, 300.0]), data=st.data()
)
def test_blend_with_valid_layouts(bounds, rate, data):
    """Segments that fit the boundaries (the kernel's own frame layout), random values and codes."""
    b = np.concatenate([[0.0], np.cumsum(bounds)])
    n = len(bounds)
    lo = [0] + [max(0, math.ceil((v - b[0]) * rate - 1e-9)) for v in b[1:-1]] + [_core.output_frames(b, rate)]
    P = data.draw(st.integers(1, 4))
    first, length, trajs = [], [], []
    for _ in range(P):
        f = data.draw(st.integers(0, n - 1))
        ln = data.draw(st.integers(1, min(3, n - f)))
        first.append(f)
        length.append(ln)
        trajs.append(data.draw(hnp.arrays(np.float64, (lo[f + ln] - lo[f], 2), elements=_FLOATS)))
    codes = data.draw(hnp.arrays(np.uint8, (P, 3)))
    kernel(
        "_core.blend (valid layout)",
        _core.blend,
        b,
        rate,
        np.array(first, np.int32),
        np.array(length, np.int32),
        codes,
        trajs,
    )


@FUZZ
@given(x=_arrays(st.just(np.float64), max_dims=3, max_side=12), lam=_RATES, cut=_RATES, rate=_RATES)
def test_min_jerk(x, lam, cut, rate):
    kernel("_core.min_jerk", _core.min_jerk, x, lam)
    kernel("_core.min_jerk_lambda", _core.min_jerk_lambda, cut, rate)


_MAX_COST = int(_core.quantise_costs(np.array([1e300]))[0])  # quantise_cost(kCostClamp)
_COSTS = st.one_of(
    st.integers(0, _MAX_COST),
    st.integers(0, _MAX_COST),
    st.integers(-(2**63), 2**63 - 1),
    st.sampled_from([0, 1, -1, _MAX_COST, _MAX_COST + 1, 2**62, 2**63 - 1, -(2**63)]),
)


@FUZZ
@given(counts=st.lists(st.integers(-1, 4), max_size=5), data=st.data())
def test_viterbi(counts, data):
    total = sum(c for c in counts if c > 0)
    pairs = sum(a * b for a, b in zip(counts, counts[1:]) if a > 0 and b > 0)
    if data.draw(st.booleans()):
        total += data.draw(st.integers(-2, 2))
    unary = np.array(data.draw(st.lists(_COSTS, min_size=max(total, 0), max_size=max(total, 0))), np.int64)
    pairwise = np.array(data.draw(st.lists(_COSTS, min_size=pairs, max_size=pairs)), np.int64)
    out = kernel("_core.viterbi", _core.viterbi, unary, np.array(counts, np.int32), pairwise)
    if out is not None:
        assert ((0 <= out) & (out < np.array(counts))).all()


@FUZZ
@given(
    a=_arrays(st.just(np.float64), max_dims=3, max_side=5),
    b=_arrays(st.just(np.float64), max_dims=3, max_side=5),
    scale=_RATES,
    c=_arrays(st.just(np.float64)),
)
def test_join_and_quantise_costs(a, b, scale, c):
    out = kernel("_core.join_costs", _core.join_costs, a, b, scale)
    if out is not None:
        assert (out >= 0).all()
    q = kernel("_core.quantise_costs", _core.quantise_costs, c)
    if q is not None:
        assert (q >= 0).all()


# ------------------------------------------------------------------------------ renderer


@pytest.fixture(scope="module")
def small_renderer():
    from thinkhead_native.face import render

    tri = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    mean = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 1]], np.float32)
    try:
        r = render.Renderer(tri, 32, 24, backend="osmesa", mean_points=mean, caps=None, samples=0)
    except Exception as exc:
        pytest.skip(f"no OSMesa renderer: {exc}")
    yield r
    r.close()


_POINTS = st.one_of(
    st.floats(-1e3, 1e3, width=32, allow_subnormal=False),
    st.floats(width=32, allow_subnormal=False),
    st.sampled_from([float(np.float32(v)) for v in (3e38, -3e38, 0.0, 2e-38)]),
)


@FUZZ
@given(
    pts=_arrays(st.sampled_from([np.float32, np.float64, np.int32]), max_dims=3, max_side=5),
    good=hnp.arrays(np.float32, (4, 3), elements=_POINTS),
    use_good=st.booleans(),
    xy=_arrays(st.just(np.float32), max_dims=3, max_side=4, elements=_POINTS),
    rgb=st.tuples(_FLOATS, _FLOATS, _FLOATS),
)
def test_renderer_with_random_points(small_renderer, pts, good, use_good, xy, rgb):
    r = small_renderer.native()
    small_renderer.context.make_current()
    p = good if use_good else pts
    img = kernel("_render.FaceRenderer.render", r.render, p)
    if img is not None:
        assert img.shape == (24, 32, 3) and img.dtype == np.uint8
    kernel("_render.FaceRenderer.fit_camera", r.fit_camera, p)
    img = kernel("_render.FaceRenderer.draw_flat", r.draw_flat, xy, rgb)
    if img is not None:
        assert img.shape == (24, 32, 3)
    r.fit_camera(np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 1]], np.float32))


@FUZZ
@given(
    pts=_arrays(st.sampled_from([np.float32, np.float64]), max_dims=2, max_side=6),
    tri=_arrays(st.sampled_from([np.int32, np.int64, np.uint8]), max_dims=2, max_side=5),
    sign=_FLOATS,
)
def test_vertex_normals(pts, tri, sign):
    from thinkhead_native import _render

    out = kernel("_render.vertex_normals", _render.vertex_normals, pts, tri, sign)
    if out is not None:
        assert out.shape == (len(pts), 3)


@FUZZ
@given(
    tri=_arrays(st.just(np.int32), max_dims=2, max_side=4),
    n=st.integers(-1, 6),
    caps=st.lists(
        st.tuples(_arrays(st.just(np.int32), max_dims=2, max_side=5), st.integers(0, 3), st.floats(-1, 1)), max_size=2
    ),
    w=st.integers(-1, 40),
    h=st.sampled_from([0, 1, 16, 9000]),
    samples=st.integers(-1, 4),
)
def test_face_renderer_construction(small_renderer, tri, n, caps, w, h, samples):
    from thinkhead_native import _render

    ctx = small_renderer.context
    ctx.make_current()
    r = kernel("_render.FaceRenderer()", _render.FaceRenderer, ctx.proc, tri, n, caps, w, h, samples)
    if r is not None:
        r.release()


def test_a_phone_inside_the_overlap_tolerance_is_refused(tmp_path):
    """Found by the fuzzer: a phone starting within TOLERANCE_S before the previous end and
    ending before it had a negative (or zero) duration in the PhoneTiming."""
    p = tmp_path / "ov.lab"
    p.write_text("0 1000000 pau\n999500 999900 b\n999900 2000000 ih\n")
    with pytest.raises(InputError, match=r"ov.lab:2: ends at 0.09999 s, not after"):
        tm.read_timing(p)
    with pytest.raises(InputError, match="not after the previous segment's end"):
        tm.PhoneTiming([("SIL", 0.0, 1.3e-255), ("B", 0.0, 1.3e-255)])


def test_viterbi_refuses_costs_that_could_overflow():
    """Found by the fuzzer under UBSan: int64 costs outside the quantised range overflowed the sums."""
    counts = np.array([1, 1], np.int32)
    with pytest.raises(ValueError, match="quantised costs"):
        _core.viterbi(np.array([-(2**63), 0], np.int64), counts, np.array([-(2**31)], np.int64))
    with pytest.raises(ValueError, match="quantised costs"):
        _core.viterbi(np.array([0, 0], np.int64), counts, np.array([_MAX_COST + 1], np.int64))
    got = _core.viterbi(np.array([_MAX_COST, _MAX_COST], np.int64), counts, np.array([_MAX_COST], np.int64))
    assert list(got) == [0, 0]
