"""File plumbing shared by every writer and by the callers of external programs.

`atomic_output` is how the package writes any output: to a temporary file beside the
target, renamed onto it only when the write succeeded, so an error or an interruption
leaves the old file (or none), never half a file. `find_program` finds an external program
or names the Debian package that has it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from .errors import InputError, ToolError


def make_readable(path) -> None:
    """Give a file the permissions the umask allows (mkstemp makes temporary files 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    with contextlib.suppress(OSError):
        os.chmod(path, 0o666 & ~umask)


@contextlib.contextmanager
def atomic_output(path, suffix: str | None = None):
    """Yield a temporary path beside `path`; rename it onto `path` only if the block succeeds.

    An interrupted or failed write leaves the old file intact and no partial one.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a directory (expected a file to write)")
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{path.name}.", suffix=suffix or path.suffix or ".tmp", dir=path.parent
        )
    except OSError as exc:  # name the output the user asked for, not the temporary file
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
    os.close(fd)
    tmp = Path(tmp_name)
    make_readable(tmp)
    try:
        try:
            yield tmp
            os.replace(tmp, path)
        except OSError as exc:
            # A failed write (disk full, file too large) names no file, a failed rename names the
            # temporary one: say which output it was.
            if exc.filename is None or exc.filename == str(tmp):
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
            raise
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def find_program(name: str, package: str, why: str) -> str:
    """The path of an external program, or a ToolError naming the Debian package that has it."""
    exe = shutil.which(name)
    if not exe:
        raise ToolError(f"{name} not found on PATH ({why}); install the Debian package {package}")
    return exe
