"""The offscreen face renderer: face points (N, 3) a frame -> RGB images.

    with Renderer(facemesh.triangles(), 640, 480, mean_points=mean) as r:
        img = np.empty((480, 640, 3), np.uint8)
        for pts in frames:            # (468, 3) float32, mm, x right, y up, z toward the viewer
            r.render(pts, out=img)    # glReadPixels straight into img, top row first

The drawing is done in C++ (`thinkhead_native._render`) in the GL context of the backend that
`context` chooses; the lighting, the caps of the mesh's holes and the anti-aliasing are
described in docs/rendering.md. Importing this module never needs a display, libGL or libOSMesa.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ... import _render
from ...errors import InputError, ToolError
from .caps import face_caps
from .context import choose_backend, make_context

#: Background of the rendered images (RGB bytes).
BACKGROUND = (26, 28, 33)
#: Colour of untextured skin (RGB, 0..1 before lighting).
SKIN = (0.86, 0.64, 0.53)


def as_points(points, n: int, what: str = "points") -> np.ndarray:
    """`points` as a C-contiguous float32 (n, 3) array of finite values, or an InputError."""
    p = np.ascontiguousarray(points, dtype=np.float32)
    if p.shape != (n, 3):
        raise InputError(f"{what} must have shape ({n}, 3) (face points in mm), got {np.shape(points)}")
    if not np.isfinite(p).all():
        raise InputError(f"{what} contain NaN or infinite values")
    return p


class GLRenderer:
    """What every renderer over a GL context shares: its C++ object (`_r`) and context, the check
    of a caller's output buffer, and closing both (idempotent; also as a context manager)."""

    what = "renderer"  # in "the ... is closed"
    width: int
    height: int
    _r: Any = None  # the C++ renderer, None once closed
    context: Any = None  # the backend's GLContext, None once freed

    def native(self):
        """The C++ renderer; InputError once it is closed."""
        if self._r is None:
            raise InputError(f"the {self.what} is closed")
        return self._r

    def open_context(self):
        """The GL context, made current; call after `native()`, which refuses a closed renderer
        (closing frees the context with the renderer)."""
        context = self.context
        assert context is not None, "the GL context is freed only with the renderer"
        context.make_current()
        return context

    def check_out(self, out):
        """`out` if it can take a frame (a writable C-contiguous (height, width, 3) uint8 array, or
        None); else an InputError."""
        if out is None:
            return None
        if (
            not isinstance(out, np.ndarray)
            or out.dtype != np.uint8
            or out.shape != (self.height, self.width, 3)
            or not out.flags.c_contiguous
            or not out.flags.writeable
        ):
            raise InputError(
                f"out must be a writable C-contiguous uint8 array of shape "
                f"({self.height}, {self.width}, 3), got "
                f"{getattr(out, 'shape', None)} {getattr(out, 'dtype', type(out).__name__)}"
            )
        return out

    def close(self) -> None:
        """Free the GL objects and the context (idempotent)."""
        if self._r is not None and self.context is not None:
            try:
                self.context.make_current()
                self._r.release()
            finally:
                self._r = None
        self._r = None
        if self.context is not None:
            self.context.free()
            self.context = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        # Best effort only: close() is the way.
        try:
            self.close()
        except Exception:
            pass


class Renderer(GLRenderer):
    """Offscreen face renderer: `render(points)` -> (height, width, 3) uint8 RGB, top row first.

    triangles: (M, 3) ints over the N face points. texture: (h, w, 3) uint8 RGB image (rows top
    first) with uv: (N, 2) per-point texture coordinates (u right, v down, 0..1, as MediaPipe's
    normalised landmarks); both or neither. mean_points: (N, 3) face the camera frames (default:
    the first frame rendered). backend: 'osmesa' or 'glfw' (default: $THINKHEAD_GL or 'osmesa').
    samples: MSAA samples (0 for none). caps: 'auto' closes the Face Mesh's mouth and eye holes,
    None leaves every hole open. edge_aa: anti-alias the mesh's boundary edges (default: on
    unless MSAA is used). new_context: a callable (width, height) -> GL context (see `context`),
    called once the arguments are checked, instead of making one of `backend` (a `Window` asks
    for a visible GLFW window this way).

    The GL context (`context`) is the renderer's own; it is made current on each call. Use
    `close()` or a `with` block to free it.
    """

    def __init__(
        self,
        triangles,
        width: int = 640,
        height: int = 480,
        backend: str | None = None,
        texture=None,
        uv=None,
        mean_points=None,
        *,
        samples: int = 0,
        background=BACKGROUND,
        skin=SKIN,
        caps="auto",
        edge_aa: bool | None = None,
        new_context=None,
    ):
        tri = np.asarray(triangles)
        if tri.ndim != 2 or tri.shape[1] != 3 or tri.shape[0] == 0 or not np.issubdtype(tri.dtype, np.integer):
            raise InputError(f"triangles must be a non-empty (M, 3) integer array, got {tri.shape} {tri.dtype}")
        tri = np.ascontiguousarray(tri, dtype=np.int32)
        if tri.min() < 0:
            raise InputError("triangles hold a negative point index")
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, (int, np.integer)) or not 1 <= v <= 8192:
                raise InputError(f"{name} must be an integer 1..8192, got {v!r}")
        if mean_points is not None:
            n = np.shape(mean_points)[0] if np.ndim(mean_points) == 2 else -1
        elif uv is not None:
            n = np.shape(uv)[0] if np.ndim(uv) == 2 else -1
        else:
            n = int(tri.max()) + 1
        if n < 1:
            raise InputError("mean_points must be (N, 3) and uv (N, 2)")
        if int(tri.max()) >= n:
            raise InputError(f"triangles index point {int(tri.max())} but there are only {n} points")
        self.n_points = n
        if (texture is None) != (uv is None):
            raise InputError("texture and uv go together: give both or neither")
        if texture is not None:
            texture = np.asarray(texture)
            if texture.ndim != 3 or texture.shape[2] != 3 or texture.dtype != np.uint8 or texture.size == 0:
                raise InputError(f"texture must be an (h, w, 3) uint8 RGB image, got {texture.shape} {texture.dtype}")
            uv = np.ascontiguousarray(uv, dtype=np.float32)
            if uv.shape != (n, 2) or not np.isfinite(uv).all():
                raise InputError(f"uv must be ({n}, 2) finite texture coordinates, got {uv.shape}")
        mean = None if mean_points is None else as_points(mean_points, n, "mean_points")
        bg = tuple(float(c) / 255.0 for c in background)
        if len(bg) != 3 or not all(0.0 <= c <= 1.0 for c in bg):
            raise InputError(f"background must be three bytes 0..255, got {background!r}")
        cap_list = face_caps(tri) if caps == "auto" else list(caps or [])

        self.width, self.height = int(width), int(height)
        self._r = None
        self.context = None
        if new_context is None:
            self.context = make_context(choose_backend(backend), self.width, self.height)
        else:
            self.context = new_context(self.width, self.height)
        self.backend = self.context.name
        try:
            self.context.make_current()
            self._r = _render.FaceRenderer(
                self.context.proc,
                tri,
                n,
                cap_list,
                self.width,
                self.height,
                int(samples),
                bg,
                tuple(float(c) for c in skin),
                bool(int(samples) <= 1 if edge_aa is None else edge_aa),
            )
            if mean is not None:
                self._r.fit_camera(mean)
            if texture is not None:
                self._r.set_texture(np.ascontiguousarray(texture), uv)
        except RuntimeError as exc:
            self.close()
            raise ToolError(f"OpenGL ({self.backend}) renderer set-up failed: {exc}") from None
        except BaseException:
            self.close()
            raise

    # -- information
    @property
    def samples(self) -> int:
        """MSAA samples in use (0: none)."""
        return self.native().samples

    @property
    def edge_aa(self) -> bool:
        """Whether the boundary edges are anti-aliased by a coverage fringe."""
        return self.native().edge_aa

    @property
    def gl_version(self) -> str:
        return self.native().gl_version

    @property
    def gl_renderer(self) -> str:
        return self.native().gl_renderer

    # -- drawing
    def fit_camera(self, points) -> None:
        """Frame these points (N, 3) from now on."""
        r = self.native()
        self.open_context()
        r.fit_camera(as_points(points, self.n_points))

    def render(self, points, out=None) -> np.ndarray:
        """Draw one frame of face points (N, 3) and return it as (height, width, 3) uint8 RGB.

        With `out` (a C-contiguous (height, width, 3) uint8 array) the pixels are read straight
        into it (no copy) and `out` is returned.
        """
        r = self.native()
        p = as_points(points, self.n_points)
        out = self.check_out(out)
        self.open_context()
        return r.render(p, out)

    def draw_flat(self, xy, rgb, out=None) -> np.ndarray:
        """Debug scene: flat triangles (K, 3, 2) in pixels (x right, y down, origin at the top-left
        corner of the image) in one colour `rgb` (three bytes) over the background."""
        r = self.native()
        xy = np.ascontiguousarray(xy, dtype=np.float32)
        if xy.ndim != 3 or xy.shape[1:] != (3, 2):
            raise InputError(f"xy must have shape (K, 3, 2), got {xy.shape}")
        out = self.check_out(out)
        self.open_context()
        return r.draw_flat(xy, tuple(float(c) / 255.0 for c in rgb), out)
