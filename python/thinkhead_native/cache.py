"""The user cache of slow, repeatable results (face tracking, forced alignment of a corpus).

Directory ``$THINKHEAD_CACHE`` (default ``~/.cache/thinkhead-native``), one subdirectory per
kind of result (``capture/``, ``align/``). An entry is named after its source file and a key
over what it depends on (`cache_key`): a changed source file, or a new version of the code or
of the tool that made it, gives a new entry instead of a stale one. Entries are written
atomically; a damaged one is made again.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from .errors import InputError


def cache_dir() -> Path:
    """The cache root: $THINKHEAD_CACHE or ~/.cache/thinkhead-native."""
    env = os.environ.get("THINKHEAD_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "thinkhead-native"


def cache_key(path, *parts) -> str:
    """sha1 over a file's absolute path, size and mtime and `parts` (versions)."""
    p = Path(path).resolve()
    try:
        st = p.stat()
    except OSError as exc:
        raise InputError(f"{path}: cannot read the file ({exc.strerror})") from None
    h = hashlib.sha1()
    for item in (str(p), st.st_size, st.st_mtime_ns, *parts):
        h.update(repr(item).encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def cache_file(kind: str, source, key: str, suffix: str) -> Path:
    """The cache entry ``<cache>/<kind>/<source's stem>-<key><suffix>`` of one source file."""
    return cache_dir() / kind / f"{Path(source).stem}-{key}{suffix}"
