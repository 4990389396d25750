"""The OSMesa backend: software OpenGL 3.3 core offscreen (Mesa llvmpipe), no display needed.

libOSMesa is not linked: the C++ module dlopen()s it when the first context is made, so a
machine without it can still import the package (and gets a ToolError naming the Debian
package here).
"""

from __future__ import annotations

from ... import _render
from ...errors import ToolError


class GLContext:
    """An OSMesa context; the C++ side takes the context itself as its get-proc-address."""

    name = "osmesa"

    def __init__(self, width: int, height: int):
        err = _render.osmesa_load_error()
        if err:
            raise ToolError(f"OSMesa (software OpenGL) is not available ({err}); install the Debian package libosmesa6")
        # Both None once freed.
        self._ctx: _render.OSMesaContext | None
        self.proc: _render.OSMesaContext | None
        try:
            self._ctx = _render.OSMesaContext()
        except RuntimeError as exc:
            raise ToolError(f"cannot create an OSMesa OpenGL context: {exc}") from None
        self.proc = self._ctx

    def make_current(self) -> None:
        assert self._ctx is not None, "the OSMesa context was used after free()"
        if not self._ctx.is_current():
            self._ctx.make_current()

    def free(self) -> None:
        self._ctx = None
        self.proc = None
