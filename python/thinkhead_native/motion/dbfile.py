"""The database container: a versioned, checksummed bundle of named numpy arrays and metadata.

Layout (little-endian)::

    magic     8 bytes   b"THDB\\x00\\x01\\r\\n"  (the CR LF catches text-mode mangling)
    version   u32       FORMAT_VERSION
    hlen      u32       length of the header
    header    hlen bytes of UTF-8 JSON: {"format", "version", "meta", "arrays": {name:
              {"dtype", "shape", "offset", "nbytes"}}}; offsets are from the file start
    payload   each array's raw bytes, 64-byte aligned
    trailer   b"THDBEND\\x00", u64 file length, u32 CRC-32 of every byte before the trailer

Reading maps the arrays straight from one `bytes` object (no copies) after checking the
magic, the version, the length and the checksum: a truncated, damaged, foreign or
newer file is refused with one line saying which.
"""

from __future__ import annotations

import json
import math
import struct
import zlib
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import atomic_output

MAGIC = b"THDB\x00\x01\r\n"
TRAILER = b"THDBEND\x00"
FORMAT_NAME = "thinkhead-motion-db"
FORMAT_VERSION = 1
_ALIGN = 64
_TRAILER_LEN = len(TRAILER) + 8 + 4


def _pad(n: int) -> int:
    return (-n) % _ALIGN


def write_container(path, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Write `arrays` and `meta` to `path` atomically (temporary file, then rename)."""
    arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    for name, a in arrays.items():
        if a.dtype.kind not in "biuf" or a.dtype.byteorder == ">":
            raise ValueError(f"array {name!r}: unsupported dtype {a.dtype}")

    # The header holds the offsets, which depend on the header's own length: lay out
    # with a generous fixed header size, then pad the header to it.
    def layout(header_space: int):
        table, pos = {}, len(MAGIC) + 8 + header_space
        pos += _pad(pos)
        for name, a in arrays.items():
            table[name] = {
                "dtype": a.dtype.newbyteorder("<").str,
                "shape": list(a.shape),
                "offset": pos,
                "nbytes": int(a.nbytes),
            }
            pos += a.nbytes + _pad(a.nbytes)
        return table

    header_space = 4096
    while True:
        table = layout(header_space)
        header = json.dumps(
            {"format": FORMAT_NAME, "version": FORMAT_VERSION, "meta": meta, "arrays": table}, separators=(",", ":")
        ).encode()
        if len(header) <= header_space:
            break
        header_space = len(header) + 4096
    header += b" " * (header_space - len(header))

    with atomic_output(path) as tmp:
        crc = 0
        total = 0
        with open(tmp, "wb") as f:

            def put(b: bytes | memoryview):
                nonlocal crc, total
                f.write(b)
                crc = zlib.crc32(b, crc)
                total += len(b)

            put(MAGIC + struct.pack("<II", FORMAT_VERSION, header_space) + header)
            put(b"\0" * _pad(total))
            for name, a in arrays.items():
                assert total == table[name]["offset"]
                put(a.data.cast("B") if a.nbytes else b"")  # .data: the array's memoryview
                put(b"\0" * _pad(a.nbytes))
            length = total + _TRAILER_LEN
            f.write(TRAILER + struct.pack("<QI", length, crc & 0xFFFFFFFF))


def read_container(path) -> tuple[dict[str, np.ndarray], dict]:
    """Read and verify a container; arrays are read-only views of the file's bytes."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such database file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not a database file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        raise InputError(f"{path}: not a thinkhead motion database (bad magic)")
    if len(data) < len(MAGIC) + 8 + _TRAILER_LEN:
        raise InputError(f"{path}: truncated database file ({len(data)} bytes)")
    version, hlen = struct.unpack_from("<II", data, len(MAGIC))
    if version != FORMAT_VERSION:
        raise InputError(
            f"{path}: database format version {version}; this thinkhead-native reads "
            f"version {FORMAT_VERSION} (rebuild it with build_db)"
        )
    tail = data[-_TRAILER_LEN:]
    if tail[: len(TRAILER)] != TRAILER:
        raise InputError(f"{path}: truncated or damaged database file (no trailer)")
    length, crc = struct.unpack_from("<QI", tail, len(TRAILER))
    if length != len(data):
        raise InputError(f"{path}: truncated database file ({len(data)} of {length} bytes)")
    if zlib.crc32(memoryview(data)[: len(data) - _TRAILER_LEN]) & 0xFFFFFFFF != crc:
        raise InputError(f"{path}: damaged database file (checksum mismatch)")
    start = len(MAGIC) + 8
    try:
        if start + hlen > len(data) - _TRAILER_LEN:
            raise ValueError("header length beyond the end of the file")
        header = json.loads(data[start : start + hlen].decode())
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise ValueError("format name")
        if not isinstance(header.get("arrays"), dict) or not isinstance(header.get("meta"), dict):
            raise ValueError("arrays and meta must be tables")
        arrays = {}
        for name, d in header["arrays"].items():
            dtype = np.dtype(d["dtype"])
            if dtype.kind not in "biuf" or dtype.byteorder == ">":
                raise ValueError(f"array {name} has an unsupported dtype {dtype}")
            shape = tuple(int(s) for s in d["shape"])
            off, nbytes = int(d["offset"]), int(d["nbytes"])
            if any(s < 0 for s in shape) or nbytes < 0:
                raise ValueError(f"array {name} has a negative size")
            if off < start + hlen or off + nbytes > len(data) - _TRAILER_LEN:
                raise ValueError(f"array {name} out of bounds")
            count = math.prod(shape)  # Python integers: no overflow
            if count * dtype.itemsize != nbytes:
                raise ValueError(f"array {name} size")
            arrays[name] = np.frombuffer(data, dtype=dtype, count=count, offset=off).reshape(shape)
        meta = header["meta"]
    except (ValueError, KeyError, TypeError, AttributeError, OverflowError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: damaged database header ({exc})") from None
    return arrays, meta
