"""A visible GLFW window showing the face, and real-time playback with the sound."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

from ...errors import InputError
from .context import make_context
from .renderer import BACKGROUND, SKIN, Renderer, as_points


class Window(Renderer):
    """A visible GLFW window showing the face: `show(points)` one frame, `play(frames, fps)`."""

    def __init__(
        self,
        triangles,
        width: int = 640,
        height: int = 480,
        texture=None,
        uv=None,
        mean_points=None,
        *,
        title: str = "thinkhead",
        samples: int = 0,
        background=BACKGROUND,
        skin=SKIN,
        caps="auto",
        edge_aa: bool | None = None,
    ):
        super().__init__(
            triangles,
            width,
            height,
            texture=texture,
            uv=uv,
            mean_points=mean_points,
            samples=samples,
            background=background,
            skin=skin,
            caps=caps,
            edge_aa=edge_aa,
            new_context=lambda w, h: make_context("glfw", w, h, visible=True, title=title),
        )

    @property
    def should_close(self) -> bool:
        """True once the user closed the window (or pressed Escape)."""
        return self.context is None or self.context.should_close

    def show(self, points, out=None) -> np.ndarray | None:
        """Draw a frame, put it on the screen; with `out`, also read it back into `out`."""
        r = self.native()
        p = as_points(points, self.n_points)
        out = self.check_out(out)
        context = self.open_context()
        if out is not None:
            r.render(p, out)
        else:
            r.render_only(p)
        r.present(*context.framebuffer_size())
        context.swap_buffers()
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
        return run_realtime(self, frames, fps, audio)


def run_realtime(win, frames, fps: float, audio=None) -> dict:
    """Show `frames` (a sequence of whatever `win.show` takes) in real time at `fps` with the
    sound of `audio` (see `Window.play`); `win` has show(frame), should_close and context."""
    player = None
    if audio is not None:
        audio = Path(audio)
        if not audio.is_file():
            raise InputError(f"{audio}: no such audio file")
    if len(frames) == 0:
        return {"shown": 0, "dropped": 0, "audio": False}
    win.show(frames[0])  # warm up (first-draw costs) before the clock starts
    if audio is not None:
        player = start_audio(audio)
    shown = dropped = 0
    period = 1.0 / float(fps)
    t0 = time.monotonic()
    try:
        for i, pts in enumerate(frames):
            if win.should_close:
                break
            due = t0 + i * period
            now = time.monotonic()
            if now > due + period and i + 1 < len(frames):
                dropped += 1  # late by more than a frame: skip it to catch up
                continue
            if due > now:
                time.sleep(due - now)
            win.show(pts)
            shown += 1
        # Hold the last frame until the sound (or the last frame's period) is over.
        end = t0 + len(frames) * period
        while time.monotonic() < end and not win.should_close:
            time.sleep(min(0.01, max(0.0, end - time.monotonic())))
            win.context.poll_events()
        if player is not None and not win.should_close:
            try:
                player.wait(timeout=max(0.5, 2 * period))
            except subprocess.TimeoutExpired:
                pass
    finally:
        if player is not None and player.poll() is None:
            player.terminate()
            player.wait()
    return {"shown": shown, "dropped": dropped, "audio": player is not None}


def start_audio(path: Path):
    """Start playing a wav file (ffplay, else aplay); None if neither is installed."""
    if shutil.which("ffplay"):
        cmd = ["ffplay", "-nodisp", "-autoexit", "-loglevel", "quiet", str(path)]
    elif shutil.which("aplay"):
        cmd = ["aplay", "-q", str(path)]
    else:
        return None
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def play(
    triangles,
    frames_points,
    fps: float,
    audio=None,
    width: int = 640,
    height: int = 480,
    mean_points=None,
    texture=None,
    uv=None,
    title: str = "thinkhead",
) -> dict:
    """Play face frames (F, N, 3) in a window in real time (see `Window.play`)."""
    frames = np.asarray(frames_points, dtype=np.float32)
    if mean_points is None and frames.ndim == 3 and len(frames):
        mean_points = frames.mean(axis=0)
    with Window(triangles, width, height, texture=texture, uv=uv, mean_points=mean_points, title=title) as win:
        return win.play(frames, fps, audio)
