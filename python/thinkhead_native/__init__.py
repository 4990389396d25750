"""thinkhead-native: text to a talking face (speech plus 3D face motion), C++ core.

This module only re-exports the public API; the work is done in the submodules
and the C++ extension `_core`. Nothing here imports a windowing toolkit or GL.
"""

from .errors import InputError, ThinkheadError, ToolError
from .resample import spline_at_times, spline_resample

__version__ = "0.1.0"

__all__ = [
    "InputError",
    "ThinkheadError",
    "ToolError",
    "spline_at_times",
    "spline_resample",
    "__version__",
]
