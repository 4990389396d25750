"""The face renderer: face points -> RGB images, offscreen (OSMesa) or in a window (GLFW).

- `context`: the GL backend ($THINKHEAD_GL, validated) and the backend modules `osmesa` and
  `glfw`, each with the same small GLContext (make_current, free), imported only when used;
- `renderer`: `Renderer`, offscreen drawing of face points in any backend's context;
- `caps`: the caps that close the mesh's mouth and eye holes;
- `window`: `Window` and `play`, real-time playback in a visible GLFW window with the sound;
- `pictures`: PNG pictures of a database's face, mouth closed and open.
"""

from .caps import boundary_loops, face_caps
from .context import BACKENDS, DEFAULT_BACKEND, ENV_VAR, choose_backend, make_context
from .pictures import database_faces, render_pictures, write_png
from .renderer import BACKGROUND, SKIN, Renderer, as_points
from .window import Window, play, start_audio

__all__ = [
    "BACKENDS",
    "BACKGROUND",
    "DEFAULT_BACKEND",
    "ENV_VAR",
    "SKIN",
    "Renderer",
    "Window",
    "as_points",
    "boundary_loops",
    "choose_backend",
    "database_faces",
    "face_caps",
    "make_context",
    "play",
    "render_pictures",
    "start_audio",
    "write_png",
]
