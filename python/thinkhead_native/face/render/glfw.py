"""The GLFW backend: a window with an OpenGL 3.3 core context (hidden unless visible); needs a display.

The window comes from the PyPI package glfw, imported with this module, which is imported only
when a GLFW context is asked for. Its ``get_proc_address`` is handed to C++, which fills its
own table of GL entry points.
"""

from __future__ import annotations

import os
from typing import TypedDict

from ...errors import ToolError

try:
    import glfw
except ImportError as exc:
    raise ToolError(
        f"the GLFW window backend needs the Python package glfw ({exc}); "
        "pip install glfw (extra 'window'), or the Debian package libglfw3 "
        "with PYGLFW_LIBRARY pointing at it"
    ) from None


# GLFW is initialised once for all the windows alive, and terminated with the last one.
class _GlfwState(TypedDict):
    users: int
    errors: list[str]


_state: _GlfwState = {"users": 0, "errors": []}


class GLContext:
    """A GLFW window and its OpenGL 3.3 core context."""

    name = "glfw"

    def __init__(self, width: int, height: int, visible: bool = False, title: str = "thinkhead"):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ToolError(
                "no display for a GLFW window (DISPLAY is not set); use THINKHEAD_GL=osmesa "
                "for offscreen rendering, or run under xvfb-run"
            )
        errors = _state["errors"]
        if _state["users"] == 0:
            # Our own error callback: failures are reported by return values and raised as
            # ToolError with GLFW's message, instead of pyGLFW's default warnings.
            glfw.set_error_callback(
                lambda code, text: errors.append(
                    f"{text.decode(errors='replace') if isinstance(text, bytes) else text} ({code})"
                )
            )
            errors.clear()
            if not glfw.init():
                raise ToolError(f"GLFW cannot start: {errors[-1] if errors else 'glfw.init() failed'}")
        _state["users"] += 1
        glfw.default_window_hints()
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.VISIBLE, bool(visible))
        glfw.window_hint(glfw.RESIZABLE, bool(visible))
        glfw.window_hint(glfw.DOUBLEBUFFER, True)
        # None once freed (should_close reports it).
        self.window: glfw._GLFWwindowPointerT | None = glfw.create_window(width, height, title, None, None)
        if not self.window:
            self._release_glfw()
            raise ToolError(f"GLFW cannot open an OpenGL 3.3 window: {errors[-1] if errors else 'unknown error'}")
        glfw.make_context_current(self.window)
        glfw.swap_interval(0)  # pacing is ours (play), not the monitor's
        self.proc = glfw.get_proc_address

    def _open_window(self) -> glfw._GLFWwindowPointerT:
        assert self.window is not None, "the GLFW window was used after free()"
        return self.window

    def make_current(self) -> None:
        if glfw.get_current_context() != self.window:
            glfw.make_context_current(self._open_window())

    # -- what a visible window needs beyond drawing
    @property
    def should_close(self) -> bool:
        """True once the user closed the window or pressed Escape (or it is freed)."""
        return self.window is None or bool(glfw.window_should_close(self.window))

    def framebuffer_size(self) -> tuple[int, int]:
        fw, fh = glfw.get_framebuffer_size(self._open_window())
        return int(fw), int(fh)

    def swap_buffers(self) -> None:
        """Show what was drawn, and handle the window's events (Escape asks it to close)."""
        glfw.swap_buffers(self._open_window())
        self.poll_events()

    def poll_events(self) -> None:
        glfw.poll_events()
        window = self._open_window()
        if glfw.get_key(window, glfw.KEY_ESCAPE) == glfw.PRESS:
            glfw.set_window_should_close(window, True)

    def _release_glfw(self) -> None:
        _state["users"] -= 1
        if _state["users"] == 0:
            glfw.terminate()

    def free(self) -> None:
        if self.window is not None:
            glfw.destroy_window(self.window)
            self.window = None
            self._release_glfw()
