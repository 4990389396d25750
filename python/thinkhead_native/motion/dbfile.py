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

import contextlib
import json
import math
import stat
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import atomic_output, format_size, read_input

#: The largest container read (the shipped database is 4.4 MB; one with a texture a few more).
MAX_CONTAINER_BYTES = 1 << 30


@dataclass(frozen=True)
class ContainerFormat:
    """One file kind in this container layout: its magic, trailer, format name and version, the
    payload alignment, the header space (first try, then growth) and the words its errors use."""

    magic: bytes
    trailer: bytes
    name: str
    version: int
    align: int
    header_space: int
    header_growth: int
    what: str  # "no such {what}"
    title: str  # "not a {title} (bad magic)"
    short: str  # "truncated {short} (...)"
    noun: str  # "{noun} format version ...", "damaged {noun} header"
    rebuild: str  # what makes a file of the current version

    @property
    def trailer_len(self) -> int:
        return len(self.trailer) + 8 + 4

    def pad(self, n: int) -> int:
        return (-n) % self.align


#: The motion database (.thdb).
MOTION_DB = ContainerFormat(
    magic=b"THDB\x00\x01\r\n",
    trailer=b"THDBEND\x00",
    name="thinkhead-motion-db",
    version=1,
    align=64,
    header_space=4096,
    header_growth=4096,
    what="database file",
    title="thinkhead motion database",
    short="database file",
    noun="database",
    rebuild="build_db",
)
MAGIC = MOTION_DB.magic
TRAILER = MOTION_DB.trailer
FORMAT_NAME = MOTION_DB.name
FORMAT_VERSION = MOTION_DB.version


def write_container(path, arrays: dict[str, np.ndarray], meta: dict, fmt: ContainerFormat = MOTION_DB) -> None:
    """Write `arrays` and `meta` to `path` as a `fmt` file, atomically (temporary file, then rename)."""
    arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    for name, a in arrays.items():
        if a.dtype.kind not in "biuf" or a.dtype.byteorder == ">":
            raise ValueError(f"array {name!r}: unsupported dtype {a.dtype}")

    # The header holds the offsets, which depend on the header's own length: lay out
    # with a generous fixed header size, then pad the header to it.
    def layout(header_space: int):
        table, pos = {}, len(fmt.magic) + 8 + header_space
        pos += fmt.pad(pos)
        for name, a in arrays.items():
            table[name] = {
                "dtype": a.dtype.newbyteorder("<").str,
                "shape": list(a.shape),
                "offset": pos,
                "nbytes": int(a.nbytes),
            }
            pos += a.nbytes + fmt.pad(a.nbytes)
        return table

    header_space = fmt.header_space
    while True:
        table = layout(header_space)
        header = json.dumps(
            {"format": fmt.name, "version": fmt.version, "meta": meta, "arrays": table}, separators=(",", ":")
        ).encode()
        if len(header) <= header_space:
            break
        header_space = len(header) + fmt.header_growth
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

            put(fmt.magic + struct.pack("<II", fmt.version, header_space) + header)
            put(b"\0" * fmt.pad(total))
            for name, a in arrays.items():
                assert total == table[name]["offset"]
                put(a.data.cast("B") if a.nbytes else b"")  # .data: the array's memoryview
                put(b"\0" * fmt.pad(a.nbytes))
            length = total + fmt.trailer_len
            f.write(fmt.trailer + struct.pack("<QI", length, crc & 0xFFFFFFFF))


def read_container(path, fmt: ContainerFormat = MOTION_DB) -> tuple[dict[str, np.ndarray], dict]:
    """Read and verify a `fmt` file; arrays are read-only views of the file's bytes."""
    path = Path(path)
    with contextlib.suppress(OSError):  # a sparse 10 GB file is refused before reading
        st = path.stat()
        if stat.S_ISREG(st.st_mode) and st.st_size > MAX_CONTAINER_BYTES:
            raise InputError(
                f"{path}: {st.st_size} bytes; refusing a {fmt.what} larger than {format_size(MAX_CONTAINER_BYTES)}"
            )
    # Only regular files (a FIFO would hang, /dev/zero never end), bounded while reading.
    data = read_input(path, MAX_CONTAINER_BYTES, fmt.what)
    if data[: len(fmt.magic)] != fmt.magic:
        raise InputError(f"{path}: not a {fmt.title} (bad magic)")
    if len(data) < len(fmt.magic) + 8 + fmt.trailer_len:
        raise InputError(f"{path}: truncated {fmt.short} ({len(data)} bytes)")
    version, hlen = struct.unpack_from("<II", data, len(fmt.magic))
    if version != fmt.version:
        raise InputError(
            f"{path}: {fmt.noun} format version {version}; this thinkhead-native reads "
            f"version {fmt.version} (rebuild it with {fmt.rebuild})"
        )
    tail = data[-fmt.trailer_len :]
    if tail[: len(fmt.trailer)] != fmt.trailer:
        raise InputError(f"{path}: truncated or damaged {fmt.short} (no trailer)")
    length, crc = struct.unpack_from("<QI", tail, len(fmt.trailer))
    if length != len(data):
        raise InputError(f"{path}: truncated {fmt.short} ({len(data)} of {length} bytes)")
    if zlib.crc32(memoryview(data)[: len(data) - fmt.trailer_len]) & 0xFFFFFFFF != crc:
        raise InputError(f"{path}: damaged {fmt.short} (checksum mismatch)")
    start = len(fmt.magic) + 8
    try:
        if start + hlen > len(data) - fmt.trailer_len:
            raise ValueError("header length beyond the end of the file")
        header = json.loads(data[start : start + hlen].decode())
        if not isinstance(header, dict) or header.get("format") != fmt.name:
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
            if off < start + hlen or off + nbytes > len(data) - fmt.trailer_len:
                raise ValueError(f"array {name} out of bounds")
            count = math.prod(shape)  # Python integers: no overflow
            if count * dtype.itemsize != nbytes:
                raise ValueError(f"array {name} size")
            arrays[name] = np.frombuffer(data, dtype=dtype, count=count, offset=off).reshape(shape)
        meta = header["meta"]
    except (ValueError, KeyError, TypeError, AttributeError, OverflowError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: damaged {fmt.noun} header ({exc})") from None
    return arrays, meta
