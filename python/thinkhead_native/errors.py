"""The package's exceptions.

Every error a user can cause (bad file, bad text, damaged database, missing tool)
is an `InputError` or `ToolError` whose message is one line that names the thing
at fault. The command-line tools print that line and exit non-zero, without a
traceback (see `cli.main_guard`).
"""


class ThinkheadError(Exception):
    """Base class of the errors this package raises on purpose."""


class InputError(ThinkheadError, ValueError):
    """Bad input: a malformed file, an unknown phone, empty text, a damaged database."""


class ToolError(ThinkheadError, RuntimeError):
    """An external program (Festival, ffmpeg, espeak-ng) is missing or failed."""
