"""File plumbing shared by every writer and by the callers of external programs.

`atomic_output` is how the package writes any output: to a temporary file beside the
target, renamed onto it only when the write succeeded, so an error or an interruption
leaves the old file (or none), never half a file; inside `all_or_nothing` the renames wait
until the whole block has succeeded, so a command's outputs appear together or not at all.
`find_program` finds an external program
or names the Debian package that has it.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import InputError, ToolError, UsageError


def make_readable(path) -> None:
    """Give a file the permissions the umask allows (mkstemp makes temporary files 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    with contextlib.suppress(OSError):
        os.chmod(path, 0o666 & ~umask)


#: Input size limits, per kind of input, checked while reading (a file may grow, or lie in stat).
MAX_TEXT_BYTES = 16 * 1024 * 1024  # text files: face descriptions, id lists, marker tables
READ_CHUNK = 1 << 20


def file_kind(mode: int) -> str:
    """What a non-regular file is, in words ("a FIFO (named pipe)", "a character device", ...)."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def with_article(what: str) -> str:
    """`what` with its indefinite article: "a timing file", "an id list"."""
    return f"{'an' if what[:1].lower() in 'aeiou' else 'a'} {what}"


def read_input(path, limit: int, what: str = "file") -> bytes:
    """The bytes of an input file, read in chunks and refused past `limit` bytes.

    Only regular files are read: a directory, a FIFO, a device (/dev/zero, /dev/urandom) or a
    socket is refused in one line before any byte is read (a FIFO is opened non-blocking, so one
    without a writer does not hang). The limit is checked while reading, not only by `stat`, and
    a signal (SIGTERM through `cli.main_guard`) is handled between chunks.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected {with_article(what)}") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise InputError(f"{path}: is {file_kind(mode)}, expected {with_article(what)} (a regular file)")
        os.set_blocking(fd, True)
        chunks, total = [], 0
        while True:
            try:
                chunk = os.read(fd, min(READ_CHUNK, limit + 1 - total))
            except OSError as exc:
                raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise InputError(f"{path}: larger than {format_size(limit)}; refusing {with_article(what)} this big")
    finally:
        os.close(fd)
    return b"".join(chunks)


def format_size(n: int) -> str:
    """A byte count as the limits are stated: 64 MiB, 1 GiB, 512 kB."""
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size and n % size == 0:
            return f"{n // size} {unit}"
    return f"{n} bytes"


def read_text_input(path, what: str = "text file", limit: int = MAX_TEXT_BYTES) -> str:
    """A UTF-8 text input, bounded like `read_input`; the first bad byte is named."""
    data = read_input(path, limit, what)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(f"{path}:{line}: invalid UTF-8 (byte 0x{data[exc.start]:02x}); expected UTF-8 text") from None


def check_output_path(path) -> Path:
    """Refuse an output that exists and is not a regular file (a directory, a device such as
    /dev/null, a FIFO, a socket): the rename would replace it. A new path or a regular file is fine."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    if not stat.S_ISREG(mode):
        raise InputError(f"{path}: is {file_kind(mode)}; outputs are written only to regular files or new paths")
    return path


#: The outputs finished inside the innermost `all_or_nothing` block: (temporary, target) pairs.
_PENDING: contextvars.ContextVar[list[tuple[Path, Path]] | None] = contextvars.ContextVar(
    "thinkhead_pending_outputs", default=None
)


@contextlib.contextmanager
def all_or_nothing() -> Iterator[None]:
    """Hold back the renames of every `atomic_output` finished inside the block until it ends.

    If the block succeeds, all the outputs are renamed onto their targets; if it fails (or is
    interrupted), all their temporary files are removed and no target is touched, so a command
    whose last output fails leaves none of its earlier ones either. The renames at the end are
    the only step that can still fail half-way (an output path made a folder meanwhile); the
    ones not yet renamed are then removed too.
    """
    pending: list[tuple[Path, Path]] = []
    token = _PENDING.set(pending)
    try:
        yield
    except BaseException:
        _PENDING.reset(token)
        _discard(pending)
        raise
    _PENDING.reset(token)
    for i, (tmp, path) in enumerate(pending):
        try:
            os.replace(tmp, path)
        except BaseException as exc:
            _discard(pending[i:])
            if isinstance(exc, OSError):
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
            raise


def _discard(pending: list[tuple[Path, Path]]) -> None:
    for tmp, _ in pending:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def atomic_output(path, suffix: str | None = None):
    """Yield a temporary path beside `path`; rename it onto `path` only if the block succeeds.

    An interrupted or failed write leaves the old file intact and no partial one. An existing
    `path` that is not a regular file is refused (`check_output_path`). Inside `all_or_nothing`
    (of the thread that opens the output) the finished file waits there for the block's end.
    """
    group = _PENDING.get()  # read here: the block may be closed from another thread
    path = check_output_path(path)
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
            if group is not None:
                group.append((tmp, path))
                return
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


_TOOL_LINE_PREFIX = re.compile(r"^\[[^\]]*@ 0x[0-9a-f]+\]\s*")


def one_line_reason(stderr: str, limit: int = 200) -> str:
    """An external program's error output as one short line: its last non-empty line, without
    ffmpeg/libav's `[codec @ 0x...]` prefix (the line that says why it stopped)."""
    lines = [_TOOL_LINE_PREFIX.sub("", ln).strip() for ln in stderr.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines:
        return "no reason given"
    reason = lines[-1]
    return reason if len(reason) <= limit else reason[: limit - 3] + "..."


def _identity(path: Path):
    """What makes two paths one file: (device, inode) of an existing file (so symlinks and hard
    links match), else the resolved path of a file still to be made."""
    try:
        st = os.stat(path)
        return ("inode", st.st_dev, st.st_ino)
    except OSError:
        return ("path", os.path.realpath(path))


def check_distinct(inputs: dict, outputs: dict) -> None:
    """Refuse outputs that are one of the inputs or each other ({label: path}, None skipped).

    Compared by the file itself, so `-o utt.wav`, a symlink to it and a hard link all collide with
    `--audio utt.wav`. Raised before anything is written (a UsageError: the command line is wrong)."""
    seen: dict = {}
    for label, path in inputs.items():
        if path is not None:
            seen.setdefault(_identity(Path(path)), ("input", label, path))
    for label, path in outputs.items():
        if path is None:
            continue
        key = _identity(Path(path))
        if key in seen:
            role, other, other_path = seen[key]
            what = "is also the input" if role == "input" else "is also the output"
            same = "" if str(other_path) == str(path) else f" ({other_path})"
            raise UsageError(f"{path}: the {label} output {what} {other}{same}; choose another name")
        seen[key] = ("output", label, path)
