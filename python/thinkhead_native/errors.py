"""The package's exceptions.

Every error a user can cause (bad file, bad text, damaged database, missing tool)
is an `InputError` or `ToolError` whose message is one line that names the thing
at fault. The command-line tools print that line and exit 1 (2 for a `UsageError`, a
wrong command line), without a traceback (see `cli.main_guard`).
"""


class ThinkheadError(Exception):
    """Base class of the errors this package raises on purpose."""


class InputError(ThinkheadError, ValueError):
    """Bad input: a malformed file, an unknown phone, empty text, a damaged database."""


class UsageError(InputError):
    """The command line itself is wrong: an unknown flag, a bad value, arguments that exclude each
    other. The commands exit 2 for it (1 for every other error), as argparse and Unix tools do."""


class ToolError(ThinkheadError, RuntimeError):
    """An external program (Festival, ffmpeg, espeak-ng) is missing or failed."""
