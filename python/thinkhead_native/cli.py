"""Shared plumbing of the command-line tools: one-line errors, interruption, progress, argument types.

File writing (atomic outputs) and external programs are in `files`.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import signal
import sys
import threading

from .errors import ThinkheadError, UsageError
from .version import __version__


class Terminated(KeyboardInterrupt):
    """SIGTERM (or SIGHUP) arrived: raised like Ctrl-C so that `atomic_output` and the `with`
    blocks clean up (temporary files removed, ffmpeg and Festival stopped) before exiting."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_terminated(signum, frame):
    raise Terminated(signum)


@contextlib.contextmanager
def _terminate_as_interrupt():
    """While the block runs, SIGTERM and SIGHUP raise `Terminated` (only where Python's default
    action would kill the process without cleanup, and only in the main thread)."""
    saved = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
            if sig is not None and signal.getsignal(sig) == signal.SIG_DFL:
                saved[sig] = signal.signal(sig, _raise_terminated)
    try:
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)


#: Exit statuses: a runtime error (bad input file, failed tool, file-system fault) and a wrong
#: command line (argparse's own status), as Unix tools keep them apart.
EXIT_ERROR = 1
EXIT_USAGE = 2


def describe_os_error(exc: OSError) -> str:
    """One line for an OSError: the path(s) it names and the reason, e.g.
    "out/x.mp4: Permission denied" or "a -> b: Is a directory"."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
    return f"{' -> '.join(names)}: {reason}" if names else reason


def _stdout_closed() -> bool:
    """True if standard output is a pipe or socket whose reading end has gone (`| head -c0`)."""
    try:
        fd = sys.__stdout__.fileno() if sys.__stdout__ is not None else 1
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


def _silence_stdout() -> None:
    """Point standard output at /dev/null so that the interpreter's final flush does not fail
    again on the closed pipe (Python's documented remedy for SIGPIPE)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        fd = sys.__stdout__.fileno() if sys.__stdout__ is not None else 1
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)


def main_guard(main):
    """Run `main(argv)`; print any error as one line on stderr, no traceback, and exit non-zero.

    - a `UsageError` (the command line is wrong, also from `ArgumentParser`) exits 2;
    - any other ThinkheadError and any OSError (permission denied, disk full, a folder where a
      file was expected) exit 1, the OSError's line naming the path and the reason;
    - a closed standard output (the reader of the pipe left, `| head`) exits quietly with
      128 + SIGPIPE, as Unix tools do;
    - Ctrl-C and SIGTERM/SIGHUP print "error: interrupted" and exit 128 + the signal number,
      after the outputs' temporary files are removed (see `atomic_output`).

    The commands import their heavy modules inside `main`, so an interruption while Python
    loads them is caught here too.
    """

    def wrapped(argv=None):
        try:
            with _terminate_as_interrupt():
                code = main(argv)
            if sys.stdout is not None:
                sys.stdout.flush()  # a closed pipe shows here, inside the guard, not at exit
        except UsageError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except ThinkheadError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_ERROR
        except Terminated as exc:
            print("error: interrupted (terminated)", file=sys.stderr)
            return 128 + exc.signum
        except KeyboardInterrupt:
            print("error: interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError as exc:
            if _stdout_closed():
                _silence_stdout()
                return 128 + signal.SIGPIPE
            print(f"error: {describe_os_error(exc)}", file=sys.stderr)
            return EXIT_ERROR
        except OSError as exc:
            print(f"error: {describe_os_error(exc)}", file=sys.stderr)
            return EXIT_ERROR
        return 0 if code is None else int(code)

    return wrapped


class Progress:
    """A minimal progress bar on stderr (only drawn when stderr is a terminal or forced)."""

    def __init__(self, total: int, label: str, stream=None, enabled: bool | None = None):
        self.total = max(int(total), 1)
        self.label = label
        self.done = 0
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self._last = -1

    def update(self, n: int = 1, note: str = "") -> None:
        self.done += n
        pct = int(100 * self.done / self.total)
        if self.enabled and (pct != self._last or self.done == self.total):
            self._last = pct
            width = 30
            fill = int(width * self.done / self.total)
            bar = "#" * fill + "-" * (width - fill)
            self.stream.write(f"\r{self.label} [{bar}] {self.done}/{self.total} {note[:30]:<30}")
            if self.done >= self.total:
                self.stream.write("\n")
            self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.done < self.total:
            self.stream.write("\n")
            self.stream.flush()


# -- argument types and parsers ----------------------------------------------------------------


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the tools' conventions: a usage error is one line (a `UsageError`, exit 2
    through `main_guard`) and every command has `--version`."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.add_argument("--version", action="version", version=f"thinkhead-native {__version__}")

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")


def video_size(text: str) -> tuple[int, int]:
    """WIDTHxHEIGHT of a video: even (H.264 yuv420p) and 16..4096 pixels."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096) or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"size must be even and between 16 and 4096 pixels, got {text!r}")
    return w, h


def image_size(text: str) -> tuple[int, int]:
    """WIDTHxHEIGHT of a picture (any size the renderer takes)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def frame_rate(text: str) -> float:
    """Frames per second of a video, 1..240."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"fps must be a number, got {text!r}") from None
    if not 1 <= v <= 240:
        raise argparse.ArgumentTypeError(f"fps must be between 1 and 240, got {text!r}")
    return v


def positive(kind):
    """An argument type: a number of `kind` (int or float) greater than 0."""

    def parse(s):
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None
        if not v > 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {s!r}")
        return v

    return parse


def non_negative(s) -> float:
    """An argument type: a number >= 0."""
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {s!r}")
    return v
