"""Shared plumbing of the command-line tools: one-line errors, interruption, progress, argument types.

File writing (atomic outputs) and external programs are in `files`.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading

from .errors import InputError, ThinkheadError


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


def main_guard(main):
    """Run `main(argv)`; print a ThinkheadError as one line and exit non-zero, no traceback.

    Ctrl-C and SIGTERM/SIGHUP print "error: interrupted" and exit 128 + the signal number,
    after the outputs' temporary files are removed (see `atomic_output`).
    """

    def wrapped(argv=None):
        try:
            with _terminate_as_interrupt():
                code = main(argv)
        except ThinkheadError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except Terminated as exc:
            print("error: interrupted (terminated)", file=sys.stderr)
            return 128 + exc.signum
        except KeyboardInterrupt:
            print("error: interrupted", file=sys.stderr)
            return 130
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
    """argparse with the tools' one-line error convention (exit 2 through `main_guard`)."""

    def error(self, message):
        raise InputError(f"{self.prog}: {message}")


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

