"""The GL context a renderer draws in: one validated environment variable chooses the backend.

``THINKHEAD_GL`` (or a renderer's ``backend`` argument) names one of `BACKENDS`; each maps to
one backend module, imported only when a context of that kind is made:

- ``osmesa`` (`osmesa`, the default): software OpenGL 3.3 core (Mesa llvmpipe) offscreen; needs no
  display. libOSMesa is dlopen()ed by the C++ module when the first context is made.
- ``glfw`` (`glfw`): a GLFW window's context (hidden for `Renderer`, shown for `Window`); needs a
  display and the PyPI package glfw, which only this backend imports.

Every backend module has a class ``GLContext(width, height, ...)`` with the same small surface:
``name``, ``proc`` (what the C++ renderer takes GL entry points from), ``make_current()`` and
``free()``. The renderer sees only that.
"""

from __future__ import annotations

import importlib
import os

from ...errors import InputError

ENV_VAR = "THINKHEAD_GL"
#: Backend name -> the module (in this package) that makes its context.
BACKEND_MODULES = {"osmesa": "osmesa", "glfw": "glfw"}
BACKENDS = tuple(BACKEND_MODULES)
DEFAULT_BACKEND = "osmesa"


def choose_backend(backend: str | None = None) -> str:
    """The GL backend: `backend` if given, else $THINKHEAD_GL, else 'osmesa' (validated)."""
    if backend is None:
        value = os.environ.get(ENV_VAR, "")
        if not value.strip():
            return DEFAULT_BACKEND
        where = f"environment variable {ENV_VAR}={value!r}"
    else:
        value = backend
        where = f"backend={value!r}"
    name = str(value).strip().lower()
    if name not in BACKENDS:
        raise InputError(f"{where} is not a GL backend; expected one of: {', '.join(BACKENDS)}")
    return name


def make_context(backend: str, width: int, height: int, **window):
    """A new GL context of `backend` (a name `choose_backend` returned); `window` (visible,
    title) goes to the GLFW backend only."""
    # Imported here, on first use: the glfw backend loads a windowing toolkit.
    module = importlib.import_module(f"{__package__}.{BACKEND_MODULES[backend]}")
    if backend == "glfw":
        return module.GLContext(width, height, **window)
    return module.GLContext(width, height)
