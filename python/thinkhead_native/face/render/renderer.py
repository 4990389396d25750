"""The face renderer: face points (N, 3) a frame -> RGB images, offscreen or in a window.

    with Renderer(facemesh.triangles(), 640, 480, mean_points=mean) as r:
        img = np.empty((480, 640, 3), np.uint8)
        for pts in frames:            # (468, 3) float32, mm, x right, y up, z toward the viewer
            r.render(pts, out=img)    # glReadPixels straight into img, top row first

The drawing is done in C++ (`thinkhead_native._render`): the mesh is deformed per frame with
its vertex normals recomputed, lit by a key and a fill light (per-pixel Blinn-Phong) in a skin
colour or an RGB texture (the speaker's own face, per-point uv) modulated by the lighting; the
mouth and eye holes of the mesh are closed by dark caps set back into the head, so an open mouth
reads as open. The camera frames the bounding box of `mean_points` (else of the first frame drawn).

Anti-aliasing (default: edge anti-aliasing, no MSAA): the picture's only hard edges are the
mesh's boundary loops (the outline, the lips against the mouth, the lids against the eyes), so a
fringe of a pixel drawn across each boundary edge with its box-filter coverage smooths them as
well as 4x MSAA does (mean error against a 64-sample reference at the edges: 6.7-7.6 levels, MSAA
7.5-7.7, none 22), at a twentieth of MSAA's extra cost on llvmpipe. ``samples=4`` gives MSAA
instead (llvmpipe offers 4x only), confined to the face's bounding box.

GL backends (one validated environment variable, THINKHEAD_GL, or the `backend` argument):

- ``osmesa`` (default): software OpenGL 3.3 core (Mesa llvmpipe) offscreen; needs no display.
  libOSMesa is dlopen()ed by the C++ module when the first renderer is made.
- ``glfw``: a GLFW window's context (hidden for `Renderer`, shown for `Window`); needs a display.
  The window comes from the PyPI `glfw` package, imported only here and only when asked for;
  its ``get_proc_address`` is handed to C++, which fills its own table of GL entry points.

Importing this module never needs a display, libGL or libOSMesa.

Pictures of a rendered frame (mouth closed and open), e.g. for docs/pictures:

    python -m thinkhead_native.render --pictures docs/pictures
"""

from __future__ import annotations

import argparse
import os
import shutil
import struct
import subprocess
import time
import zlib
from collections import defaultdict
from pathlib import Path

import numpy as np

from ... import facemesh
from ...errors import InputError, ToolError

ENV_VAR = "THINKHEAD_GL"
BACKENDS = ("osmesa", "glfw")
DEFAULT_BACKEND = "osmesa"

#: Background of the rendered images (RGB bytes).
BACKGROUND = (26, 28, 33)
#: Colour of untextured skin (RGB, 0..1 before lighting).
SKIN = (0.86, 0.64, 0.53)
#: How far the caps' apexes sit behind their hole (mm): deep for the mouth, shallow for the eyes.
MOUTH_DEPTH_MM = 14.0
EYE_DEPTH_MM = 3.0

_MOUTH, _EYE = 1, 2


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


# ---------------------------------------------------------------------------------------------
# Mesh holes: which boundary loops get a cap.


def boundary_loops(triangles: np.ndarray) -> list[list[int]]:
    """The closed boundary loops of a triangle mesh (edges used by one triangle), longest first."""
    count: dict[tuple[int, int], int] = defaultdict(int)
    for a, b, c in np.asarray(triangles, dtype=np.int64).tolist():
        for e in ((a, b), (b, c), (c, a)):
            count[(min(e), max(e))] += 1
    adj: dict[int, list[int]] = defaultdict(list)
    for (a, b), n in count.items():
        if n == 1:
            adj[a].append(b)
            adj[b].append(a)
    loops, seen = [], set()
    for start in sorted(adj):
        if start in seen or len(adj[start]) != 2:
            continue  # vertices where boundaries touch are left out: no simple loop there
        loop, prev, cur = [start], start, adj[start][0]
        seen.add(start)
        while cur != start:
            if cur in seen or len(adj[cur]) != 2:
                loop = None
                break
            loop.append(cur)
            seen.add(cur)
            a, b = adj[cur]
            prev, cur = cur, (b if a == prev else a)
        if loop and len(loop) >= 3:
            loops.append(loop)
    return sorted(loops, key=len, reverse=True)


def face_caps(triangles: np.ndarray) -> list[tuple[np.ndarray, int, float]]:
    """Caps for the Face Mesh's holes: the inner-lip loop (mouth) and the two eye loops.

    A loop is the mouth if it holds both inner-lip mid points (13, 14), an eye if it holds an
    inner eye corner (133 or 362); other loops (the outline of the face) stay open.
    """
    caps = []
    for loop in boundary_loops(triangles):
        s = set(loop)
        if {facemesh.UPPER_LIP_INNER, facemesh.LOWER_LIP_INNER} <= s:
            caps.append((np.asarray(loop, np.int32), _MOUTH, MOUTH_DEPTH_MM))
        elif facemesh.EYE_INNER_RIGHT in s or facemesh.EYE_INNER_LEFT in s:
            caps.append((np.asarray(loop, np.int32), _EYE, EYE_DEPTH_MM))
    return caps


# ---------------------------------------------------------------------------------------------
# Contexts.


def _render_module():
    from ... import _render

    return _render


class _OSMesaContext:
    name = "osmesa"

    def __init__(self):
        _render = _render_module()
        err = _render.osmesa_load_error()
        if err:
            raise ToolError(f"OSMesa (software OpenGL) is not available ({err}); "
                            "install the Debian package libosmesa6")
        try:
            self._ctx = _render.OSMesaContext()
        except RuntimeError as exc:
            raise ToolError(f"cannot create an OSMesa OpenGL context: {exc}") from None
        self.proc = self._ctx  # the C++ side takes the context itself as get-proc-address

    def make_current(self) -> None:
        if not self._ctx.is_current():
            self._ctx.make_current()

    def close(self) -> None:
        self._ctx = None
        self.proc = None


_glfw_state = {"users": 0, "errors": []}


def _import_glfw():
    try:
        import glfw
    except ImportError as exc:
        raise ToolError(f"the GLFW window backend needs the Python package glfw ({exc}); "
                        "pip install glfw (extra 'window'), or the Debian package libglfw3 "
                        "with PYGLFW_LIBRARY pointing at it") from None
    return glfw


class _GLFWContext:
    """A GLFW window with an OpenGL 3.3 core context (hidden unless `visible`)."""

    name = "glfw"

    def __init__(self, width: int, height: int, visible: bool, title: str = "thinkhead"):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ToolError("no display for a GLFW window (DISPLAY is not set); use THINKHEAD_GL=osmesa "
                            "for offscreen rendering, or run under xvfb-run")
        glfw = self.glfw = _import_glfw()
        errors = _glfw_state["errors"]
        if _glfw_state["users"] == 0:
            # Our own error callback: failures are reported by return values and raised as
            # ToolError with GLFW's message, instead of pyGLFW's default warnings.
            glfw.set_error_callback(lambda code, text: errors.append(f"{text.decode(errors='replace') if isinstance(text, bytes) else text} ({code})"))
            errors.clear()
            if not glfw.init():
                raise ToolError(f"GLFW cannot start: {errors[-1] if errors else 'glfw.init() failed'}")
        _glfw_state["users"] += 1
        glfw.default_window_hints()
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.VISIBLE, bool(visible))
        glfw.window_hint(glfw.RESIZABLE, bool(visible))
        glfw.window_hint(glfw.DOUBLEBUFFER, True)
        self.window = glfw.create_window(width, height, title, None, None)
        if not self.window:
            self._release_glfw()
            raise ToolError(f"GLFW cannot open an OpenGL 3.3 window: {errors[-1] if errors else 'unknown error'}")
        glfw.make_context_current(self.window)
        glfw.swap_interval(0)  # pacing is ours (play), not the monitor's

        def proc(name: str):
            return glfw.get_proc_address(name)

        self.proc = proc

    def make_current(self) -> None:
        if self.glfw.get_current_context() != self.window:
            self.glfw.make_context_current(self.window)

    def _release_glfw(self) -> None:
        _glfw_state["users"] -= 1
        if _glfw_state["users"] == 0:
            self.glfw.terminate()

    def close(self) -> None:
        if self.window is not None:
            self.glfw.destroy_window(self.window)
            self.window = None
            self._release_glfw()


# ---------------------------------------------------------------------------------------------
# Renderer.


def _as_points(points, n: int, what: str = "points") -> np.ndarray:
    p = np.ascontiguousarray(points, dtype=np.float32)
    if p.shape != (n, 3):
        raise InputError(f"{what} must have shape ({n}, 3) (face points in mm), got {np.shape(points)}")
    if not np.isfinite(p).all():
        raise InputError(f"{what} contain NaN or infinite values")
    return p


class Renderer:
    """Offscreen face renderer: `render(points)` -> (height, width, 3) uint8 RGB, top row first.

    triangles: (M, 3) ints over the N face points. texture: (h, w, 3) uint8 RGB image (rows top
    first) with uv: (N, 2) per-point texture coordinates (u right, v down, 0..1, as MediaPipe's
    normalised landmarks); both or neither. mean_points: (N, 3) face the camera frames (default:
    the first frame rendered). backend: 'osmesa' or 'glfw' (default: $THINKHEAD_GL or 'osmesa').
    samples: MSAA samples (0 for none). caps: 'auto' closes the Face Mesh's mouth and eye holes,
    None leaves every hole open. edge_aa: anti-alias the mesh's boundary edges (default: on
    unless MSAA is used).

    The GL context is the renderer's own; it is made current on each call. Use `close()` or a
    `with` block to free it.
    """

    def __init__(self, triangles, width: int = 640, height: int = 480, backend: str | None = None,
                 texture=None, uv=None, mean_points=None, *, samples: int = 0,
                 background=BACKGROUND, skin=SKIN, caps="auto", edge_aa: bool | None = None,
                 _visible: bool = False, _title: str = "thinkhead"):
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
        mean = None if mean_points is None else _as_points(mean_points, n, "mean_points")
        bg = tuple(float(c) / 255.0 for c in background)
        if len(bg) != 3 or not all(0.0 <= c <= 1.0 for c in bg):
            raise InputError(f"background must be three bytes 0..255, got {background!r}")
        cap_list = face_caps(tri) if caps == "auto" else list(caps or [])

        self.width, self.height = int(width), int(height)
        self.backend = choose_backend(backend)
        self._ctx = None
        self._r = None
        if self.backend == "osmesa":
            self._ctx = _OSMesaContext()
        else:
            self._ctx = _GLFWContext(self.width, self.height, visible=_visible, title=_title)
        try:
            self._ctx.make_current()
            self._r = _render_module().FaceRenderer(self._ctx.proc, tri, n, cap_list, self.width, self.height,
                                                    int(samples), bg, tuple(float(c) for c in skin),
                                                    bool(int(samples) <= 1 if edge_aa is None else edge_aa))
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
        return self._live().samples

    @property
    def edge_aa(self) -> bool:
        """Whether the boundary edges are anti-aliased by a coverage fringe."""
        return self._live().edge_aa

    @property
    def gl_version(self) -> str:
        return self._live().gl_version

    @property
    def gl_renderer(self) -> str:
        return self._live().gl_renderer

    def _live(self):
        if self._r is None:
            raise InputError("the renderer is closed")
        return self._r

    def _out(self, out):
        if out is None:
            return None
        if not isinstance(out, np.ndarray) or out.dtype != np.uint8 or out.shape != (self.height, self.width, 3) \
                or not out.flags.c_contiguous or not out.flags.writeable:
            raise InputError(f"out must be a writable C-contiguous uint8 array of shape "
                             f"({self.height}, {self.width}, 3), got "
                             f"{getattr(out, 'shape', None)} {getattr(out, 'dtype', type(out).__name__)}")
        return out

    # -- drawing
    def fit_camera(self, points) -> None:
        """Frame these points (N, 3) from now on."""
        r = self._live()
        self._ctx.make_current()
        r.fit_camera(_as_points(points, self.n_points))

    def render(self, points, out=None) -> np.ndarray:
        """Draw one frame of face points (N, 3) and return it as (height, width, 3) uint8 RGB.

        With `out` (a C-contiguous (height, width, 3) uint8 array) the pixels are read straight
        into it (no copy) and `out` is returned.
        """
        r = self._live()
        p = _as_points(points, self.n_points)
        out = self._out(out)
        self._ctx.make_current()
        return r.render(p, out)

    def draw_flat(self, xy, rgb, out=None) -> np.ndarray:
        """Debug scene: flat triangles (K, 3, 2) in pixels (x right, y down, origin at the top-left
        corner of the image) in one colour `rgb` (three bytes) over the background."""
        r = self._live()
        xy = np.ascontiguousarray(xy, dtype=np.float32)
        if xy.ndim != 3 or xy.shape[1:] != (3, 2):
            raise InputError(f"xy must have shape (K, 3, 2), got {xy.shape}")
        out = self._out(out)
        self._ctx.make_current()
        return r.draw_flat(xy, tuple(float(c) / 255.0 for c in rgb), out)

    def close(self) -> None:
        """Free the GL objects and the context (idempotent)."""
        if self._r is not None and self._ctx is not None:
            try:
                self._ctx.make_current()
                self._r.release()
            finally:
                self._r = None
        self._r = None
        if self._ctx is not None:
            self._ctx.close()
            self._ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        # Best effort only: close() is the way.
        try:
            self.close()
        except Exception:  # noqa: BLE001 - never raise from a finaliser
            pass


class Window(Renderer):
    """A visible GLFW window showing the face: `show(points)` one frame, `play(frames, fps)`."""

    def __init__(self, triangles, width: int = 640, height: int = 480, texture=None, uv=None, mean_points=None,
                 *, title: str = "thinkhead", samples: int = 0, background=BACKGROUND, skin=SKIN, caps="auto",
                 edge_aa: bool | None = None):
        super().__init__(triangles, width, height, backend="glfw", texture=texture, uv=uv,
                         mean_points=mean_points, samples=samples, background=background, skin=skin, caps=caps,
                         edge_aa=edge_aa, _visible=True, _title=title)

    @property
    def should_close(self) -> bool:
        """True once the user closed the window (or pressed Escape)."""
        if self._ctx is None:
            return True
        return bool(self._ctx.glfw.window_should_close(self._ctx.window))

    def show(self, points, out=None) -> np.ndarray | None:
        """Draw a frame, put it on the screen; with `out`, also read it back into `out`."""
        r = self._live()
        p = _as_points(points, self.n_points)
        out = self._out(out)
        glfw = self._ctx.glfw
        self._ctx.make_current()
        if out is not None:
            r.render(p, out)
        else:
            r.render_only(p)
        fw, fh = glfw.get_framebuffer_size(self._ctx.window)
        r.present(int(fw), int(fh))
        glfw.swap_buffers(self._ctx.window)
        glfw.poll_events()
        if glfw.get_key(self._ctx.window, glfw.KEY_ESCAPE) == glfw.PRESS:
            glfw.set_window_should_close(self._ctx.window, True)
        return out

    def play(self, frames_points, fps: float, audio=None) -> dict:
        """Show the frames (F, N, 3) in real time at `fps`; frame i is due at i / fps seconds.

        With `audio` (a wav file) the sound is played by ffplay (or aplay) started just before
        frame 0; frames that fall behind the clock are dropped so the face stays in sync.
        Returns {'shown', 'dropped', 'audio'}; stops early if the window is closed.
        """
        frames = np.asarray(frames_points, dtype=np.float32)
        if frames.ndim != 3 or frames.shape[1:] != (self.n_points, 3):
            raise InputError(f"frames must have shape (F, {self.n_points}, 3), got {frames.shape}")
        if not (np.isfinite(fps) and fps > 0):
            raise InputError(f"fps must be positive, got {fps!r}")
        player = None
        if audio is not None:
            audio = Path(audio)
            if not audio.is_file():
                raise InputError(f"{audio}: no such audio file")
        if len(frames) == 0:
            return {"shown": 0, "dropped": 0, "audio": False}
        self.show(frames[0])  # warm up (first-draw costs) before the clock starts
        if audio is not None:
            player = _start_audio(audio)
        shown = dropped = 0
        period = 1.0 / float(fps)
        t0 = time.monotonic()
        try:
            for i, pts in enumerate(frames):
                if self.should_close:
                    break
                due = t0 + i * period
                now = time.monotonic()
                if now > due + period and i + 1 < len(frames):
                    dropped += 1  # late by more than a frame: skip it to catch up
                    continue
                if due > now:
                    time.sleep(due - now)
                self.show(pts)
                shown += 1
            # Hold the last frame until the sound (or the last frame's period) is over.
            end = t0 + len(frames) * period
            while time.monotonic() < end and not self.should_close:
                time.sleep(min(0.01, max(0.0, end - time.monotonic())))
                self._ctx.glfw.poll_events()
            if player is not None and not self.should_close:
                try:
                    player.wait(timeout=max(0.5, 2 * period))
                except subprocess.TimeoutExpired:
                    pass
        finally:
            if player is not None and player.poll() is None:
                player.terminate()
                player.wait()
        return {"shown": shown, "dropped": dropped, "audio": player is not None}


def _start_audio(path: Path):
    """Start playing a wav file (ffplay, else aplay); None if neither is installed."""
    if shutil.which("ffplay"):
        cmd = ["ffplay", "-nodisp", "-autoexit", "-loglevel", "quiet", str(path)]
    elif shutil.which("aplay"):
        cmd = ["aplay", "-q", str(path)]
    else:
        return None
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def play(triangles, frames_points, fps: float, audio=None, width: int = 640, height: int = 480,
         mean_points=None, texture=None, uv=None, title: str = "thinkhead") -> dict:
    """Play face frames (F, N, 3) in a window in real time (see `Window.play`)."""
    frames = np.asarray(frames_points, dtype=np.float32)
    if mean_points is None and frames.ndim == 3 and len(frames):
        mean_points = frames.mean(axis=0)
    with Window(triangles, width, height, texture=texture, uv=uv, mean_points=mean_points, title=title) as win:
        return win.play(frames, fps, audio)


# ---------------------------------------------------------------------------------------------
# PNG writing and the pictures command.


def write_png(path, image: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 RGB image as a PNG (zlib only), atomically."""
    from ...files import atomic_output

    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"a PNG image must be (H, W, 3) uint8, got {img.shape}")
    h, w = img.shape[:2]
    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))
    with atomic_output(path) as tmp:
        Path(tmp).write_bytes(png)


def database_faces(db) -> tuple[np.ndarray, np.ndarray]:
    """A closed-mouth and an open-mouth face (P, 3) of a motion database: its rest pose (the
    mean of its silences) and the frame at the 99.5th percentile of lip aperture."""
    pts = db.points(db.pcs_src)
    ids = {int(p): i for i, p in enumerate(db.point_ids)}
    gap = np.linalg.norm(pts[:, ids[facemesh.UPPER_LIP_INNER]] - pts[:, ids[facemesh.LOWER_LIP_INNER]], axis=1)
    target = np.percentile(gap, 99.5)
    return db.rest_points(), pts[int(np.argmin(np.abs(gap - target)))]


def render_pictures(out_dir, width: int = 640, height: int = 480, db=None, closed=None, opened=None,
                    backend: str | None = None) -> list[Path]:
    """Render the face with the mouth closed and open: face_closed.png, face_open.png, and,
    where the database carries the speaker's texture, face_textured_closed/open.png.

    db: a MotionDatabase or its path (default: the shipped one). closed/opened: (P, 3)
    points (or .npy paths) to draw instead of the database's rest and open-mouth faces.
    """
    from ...motion.database import MotionDatabase

    if not isinstance(db, MotionDatabase):
        db = MotionDatabase.load(db)
    if len(db.triangles) == 0:
        raise InputError(f"{db.path}: this database has no face mesh to render")
    d_closed, d_open = database_faces(db)

    def load(p, default, what):
        if p is None:
            return default
        return _as_points(np.load(p) if isinstance(p, (str, Path)) else p, db.n_points, what)

    closed = load(closed, d_closed, "closed-mouth points")
    opened = load(opened, d_open, "open-mouth points")
    mean = db.mean.reshape(-1, 3)
    out_dir = Path(out_dir)
    written = []
    looks = [("face", None, None)]
    if db.texture is not None:
        looks.append(("face_textured", db.texture, db.uv))
    for stem, tex, uv in looks:
        with Renderer(db.triangles, width, height, backend=backend, texture=tex, uv=uv, mean_points=mean) as r:
            for name, pts in ((f"{stem}_closed.png", closed), (f"{stem}_open.png", opened)):
                write_png(out_dir / name, r.render(pts))
                written.append(out_dir / name)
    return written


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m thinkhead_native.render",
                                 description="Render pictures of the face (mouth closed and open).")
    ap.add_argument("--pictures", metavar="DIR", required=True, help="write the PNGs here")
    ap.add_argument("--db", help="motion database (default: the shipped one)")
    ap.add_argument("--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)")
    ap.add_argument("--closed", help="(P, 3) .npy of closed-mouth points (default: the database's rest pose)")
    ap.add_argument("--open", dest="opened", help="(P, 3) .npy of open-mouth points (default: from the database)")
    ap.add_argument("--backend", choices=BACKENDS, help=f"GL backend (default: ${ENV_VAR} or osmesa)")
    args = ap.parse_args(argv)
    for p in render_pictures(args.pictures, *args.size, db=args.db, closed=args.closed, opened=args.opened,
                             backend=args.backend):
        print(p)
    return 0


if __name__ == "__main__":
    import sys

    from ...cli import main_guard

    sys.exit(main_guard(main)())
