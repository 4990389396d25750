"""The user cache of slow, repeatable results (face tracking, forced alignment of a corpus).

Directory ``$THINKHEAD_CACHE`` (default ``~/.cache/thinkhead-native``), one subdirectory per
kind of result (``capture/``, ``align/``). An entry is named after its source file and a key
over what it depends on (`cache_key`): a changed source file, or a new version of the code or
of the tool that made it, gives a new entry instead of a stale one. Entries are written
atomically; a damaged one is made again.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .errors import InputError
from .files import atomic_output

log = logging.getLogger("thinkhead_native")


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


def cached_arrays(
    path: Path, build: Callable[[], dict[str, np.ndarray]], valid: Callable[[dict], bool], what: str
) -> dict[str, np.ndarray]:
    """The arrays of the .npz entry `path` if it holds what `valid` accepts, else `build()`'s,
    kept there for next time (written atomically; an unwritable cache only costs the time next
    run). Building takes seconds, once per machine: a notice names `what` while it runs
    (logged as a warning, so that it shows on stderr by default, as matplotlib's font cache does)."""
    try:
        with open(path, "rb") as src, np.load(src) as z:  # our handle: np.load leaks its own on a bad zip
            arrays = {k: z[k] for k in z.files}
        if valid(arrays):
            return arrays
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        pass  # missing or damaged: made again
    log.warning("thinkhead-native: %s (once; kept in %s)", what, path.parent)
    arrays = build()
    with contextlib.suppress(OSError):
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_output(path, suffix=".npz") as tmp, open(tmp, "wb") as out:
            np.savez(out, **arrays)
    return arrays
