"""Face rendering at 640x480 on OSMesa with read-back: the C++ renderer against PyOpenGL.

Rows are per-frame times (s): 'cpp_s' is thinkhead_native.render.Renderer.render(points, out)
(normals recomputed in C++, shaders, MSAA resolve, glReadPixels into a numpy buffer); 'numpy_s'
is a straightforward PyOpenGL drawing of the same mesh: normals in numpy, fixed-function
two-light lighting, vertex arrays + glDrawElements, glReadPixels and a row flip. The baseline
runs in a subprocess (PYOPENGL_PLATFORM=osmesa; PyOpenGL and our module each drive their own
OSMesa context, which is easier to keep apart in two processes). Both draw the same frames
(the tracked face moving between mouth closed and open) on the same machine in the same run.
fps = 1 / time; the ratio column is how many times faster the C++ path is.

    python bench/run.py --only render        # or: python bench/bench_render.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "tests" / "data"
W, H = 640, 480


def frames(n: int = 16) -> np.ndarray:
    closed = np.load(DATA / "face_bbaf2n_closed.npy")
    opened = np.load(DATA / "face_bbaf2n_open.npy")
    a = (0.5 - 0.5 * np.cos(np.linspace(0, 2 * np.pi, n, endpoint=False)))[:, None, None]
    return ((1 - a) * closed + a * opened).astype(np.float32)


def _cycle(fn, seq):
    state = {"i": 0}

    def step():
        fn(seq[state["i"] % len(seq)])
        state["i"] += 1

    return step


def pyopengl_baseline() -> float:
    """Per-frame time of the PyOpenGL drawing (run with PYOPENGL_PLATFORM=osmesa)."""
    from OpenGL import GL as gl
    from OpenGL import arrays, osmesa

    from _util import best_time
    from thinkhead_native import facemesh

    ctx = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
    if not ctx:
        raise RuntimeError("OSMesaCreateContextExt failed")
    buf = arrays.GLubyteArray.zeros((H, W, 4))
    if not osmesa.OSMesaMakeCurrent(ctx, buf, gl.GL_UNSIGNED_BYTE, W, H):
        raise RuntimeError("OSMesaMakeCurrent failed")
    tri = facemesh.triangles().astype(np.uint32)
    seq = frames()
    mean = seq.mean(axis=0)
    lo, hi = mean.min(axis=0), mean.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    fovy = 24.0
    dist = half[2] + max(half[1] * 1.12 / np.tan(np.radians(fovy / 2)),
                         half[0] * 1.12 / (np.tan(np.radians(fovy / 2)) * W / H))

    gl.glViewport(0, 0, W, H)
    gl.glMatrixMode(gl.GL_PROJECTION)
    gl.glLoadIdentity()
    f = 1 / np.tan(np.radians(fovy / 2))
    near, far = dist * 0.25, dist + 6 * half[2]
    proj = np.array([[f * H / W, 0, 0, 0], [0, f, 0, 0],
                     [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)], [0, 0, -1, 0]], np.float32)
    gl.glLoadMatrixf(proj.T)
    gl.glMatrixMode(gl.GL_MODELVIEW)
    gl.glLoadIdentity()
    gl.glEnable(gl.GL_LIGHTING)
    for light, pos, col in ((gl.GL_LIGHT0, (-0.45, 0.55, 1.0, 0.0), (0.78, 0.76, 0.72, 1)),
                            (gl.GL_LIGHT1, (0.7, -0.15, 0.8, 0.0), (0.26, 0.28, 0.33, 1))):
        gl.glEnable(light)
        gl.glLightfv(light, gl.GL_POSITION, pos)
        gl.glLightfv(light, gl.GL_DIFFUSE, col)
        gl.glLightfv(light, gl.GL_SPECULAR, (0.1, 0.1, 0.1, 1))
    gl.glTranslatef(-centre[0], -centre[1], -centre[2] - dist)
    gl.glLightModelfv(gl.GL_LIGHT_MODEL_AMBIENT, (0.2, 0.2, 0.22, 1))
    gl.glLightModeli(gl.GL_LIGHT_MODEL_TWO_SIDE, gl.GL_TRUE)
    gl.glMaterialfv(gl.GL_FRONT_AND_BACK, gl.GL_AMBIENT_AND_DIFFUSE, (0.86, 0.64, 0.53, 1))
    gl.glShadeModel(gl.GL_SMOOTH)
    gl.glEnable(gl.GL_DEPTH_TEST)
    gl.glClearColor(26 / 255, 28 / 255, 33 / 255, 1)
    gl.glEnableClientState(gl.GL_VERTEX_ARRAY)
    gl.glEnableClientState(gl.GL_NORMAL_ARRAY)
    gl.glPixelStorei(gl.GL_PACK_ALIGNMENT, 1)

    def draw(p):
        a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
        fn = np.cross(b - a, c - a)
        n = np.zeros_like(p)
        for k in range(3):
            np.add.at(n, tri[:, k], fn)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        n *= -1 if n[:, 2].sum() < 0 else 1
        gl.glClear(gl.GL_COLOR_BUFFER_BIT | gl.GL_DEPTH_BUFFER_BIT)
        gl.glVertexPointer(3, gl.GL_FLOAT, 0, p)
        gl.glNormalPointer(gl.GL_FLOAT, 0, n)
        gl.glDrawElements(gl.GL_TRIANGLES, tri.size, gl.GL_UNSIGNED_INT, tri)
        img = gl.glReadPixels(0, 0, W, H, gl.GL_RGB, gl.GL_UNSIGNED_BYTE)
        return np.frombuffer(img, np.uint8).reshape(H, W, 3)[::-1].copy()

    img = draw(seq[0])
    assert (img != img[0, 0]).any(), "the baseline drew nothing"
    t = best_time(_cycle(draw, seq), repeat=5, min_time=0.3)
    osmesa.OSMesaDestroyContext(ctx)
    return t


def run() -> list[dict]:
    from _util import best_time
    from thinkhead_native import facemesh, render

    seq = frames()
    out = np.empty((H, W, 3), np.uint8)
    rows_cpp = {}
    for samples in (4, 0):
        with render.Renderer(facemesh.triangles(), W, H, backend="osmesa", mean_points=seq.mean(axis=0),
                             samples=samples) as r:
            rows_cpp[r.samples] = best_time(_cycle(lambda p: r.render(p, out=out), seq), repeat=5, min_time=0.3)

    env = dict(os.environ, PYOPENGL_PLATFORM="osmesa")
    env.pop("DISPLAY", None)
    res = subprocess.run([sys.executable, __file__, "--pyopengl-baseline"], env=env, capture_output=True, text=True,
                         cwd=HERE)
    if res.returncode != 0:
        print(f"PyOpenGL baseline failed: {res.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        base = None
    else:
        base = json.loads(res.stdout.strip().splitlines()[-1])["frame_s"]
    rows = []
    for samples, t in rows_cpp.items():
        aa = f"MSAA {samples}x" if samples else "no MSAA"
        fps_b = f"{1 / base:.0f}" if base else "-"
        rows.append({"name": f"render+readback 640x480 ({aa}): fps {1 / t:.0f} vs PyOpenGL {fps_b}",
                     "cpp_s": t, "numpy_s": base, "cpp_fps": 1 / t, "pyopengl_fps": (1 / base) if base else None})
    return rows


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    if "--pyopengl-baseline" in sys.argv:
        print(json.dumps({"frame_s": pyopengl_baseline()}))
    else:
        from _util import report

        report(run())
