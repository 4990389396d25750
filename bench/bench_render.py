"""Face rendering at 640x480 on OSMesa (llvmpipe) with read-back: the C++ renderer against PyOpenGL.

Rows are per-frame times (s) of drawing a frame and reading it into a numpy array:

- 'cpp_s': thinkhead_native.face.render.Renderer.render(points, out) (normals recomputed in C++,
  per-pixel Blinn-Phong, mouth and eye caps, glReadPixels into the caller's buffer);
- 'numpy_s': a straightforward PyOpenGL drawing of the same mesh: normals in numpy,
  fixed-function two-light per-vertex lighting (less work per pixel than ours, no caps),
  vertex arrays + glDrawElements, glReadPixels into a new numpy array and a row flip; with
  MSAA into a 4x multisample framebuffer object resolved by glBlitFramebuffer.

Matching settings are on one row: no anti-aliasing against no anti-aliasing, 4x MSAA against
4x MSAA (llvmpipe offers no other sample count); the C++ default (edge anti-aliasing, about
as good as 4x MSAA at the edges) is compared with the baseline's no-AA drawing, which is the
cheapest picture the baseline can make. The textured row is what text-to-video draws (the
shipped database's texture); it has no baseline. The baseline runs in a subprocess
(PYOPENGL_PLATFORM=osmesa; PyOpenGL and our module each drive their own OSMesa context).

bench/run.py pins the process (and the baseline's) to one core; llvmpipe's rasteriser
threads (LP_NUM_THREADS, default one per CPU) then share that core. The 'unpinned' rows run
the C++ renderer in a subprocess allowed every CPU of the machine, LP_NUM_THREADS as set.

The whole-head rows draw the CC0 head (skin with its texture, eyes, teeth, tongue, lashes, the
oral cavity and the hair cap, about 7,000 triangles with the video's level of detail of the skin,
8,600 with lod='full', against the mask's 900) with no anti-aliasing, beside the mask's no-AA
row; the retargeting of a frame (the head's vertices from the face points) is measured on its own.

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


def pyopengl_baseline(samples: int = 0) -> float:
    """Per-frame time of the PyOpenGL drawing (run with PYOPENGL_PLATFORM=osmesa)."""
    from _util import best_time
    from OpenGL import GL as gl
    from OpenGL import arrays, osmesa

    from thinkhead_native import facemesh

    ctx = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
    if not ctx:
        raise RuntimeError("OSMesaCreateContextExt failed")
    buf = arrays.GLubyteArray.zeros((H, W, 4))
    if not osmesa.OSMesaMakeCurrent(ctx, buf, gl.GL_UNSIGNED_BYTE, W, H):
        raise RuntimeError("OSMesaMakeCurrent failed")
    if samples:
        ms, resolved = gl.glGenFramebuffers(2)
        rbs = gl.glGenRenderbuffers(3)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, ms)
        for rb, fmt, att in (
            (rbs[0], gl.GL_RGBA8, gl.GL_COLOR_ATTACHMENT0),
            (rbs[1], gl.GL_DEPTH_COMPONENT24, gl.GL_DEPTH_ATTACHMENT),
        ):
            gl.glBindRenderbuffer(gl.GL_RENDERBUFFER, rb)
            gl.glRenderbufferStorageMultisample(gl.GL_RENDERBUFFER, samples, fmt, W, H)
            gl.glFramebufferRenderbuffer(gl.GL_FRAMEBUFFER, att, gl.GL_RENDERBUFFER, rb)
        assert gl.glCheckFramebufferStatus(gl.GL_FRAMEBUFFER) == gl.GL_FRAMEBUFFER_COMPLETE
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, resolved)
        gl.glBindRenderbuffer(gl.GL_RENDERBUFFER, rbs[2])
        gl.glRenderbufferStorage(gl.GL_RENDERBUFFER, gl.GL_RGBA8, W, H)
        gl.glFramebufferRenderbuffer(gl.GL_FRAMEBUFFER, gl.GL_COLOR_ATTACHMENT0, gl.GL_RENDERBUFFER, rbs[2])
        assert gl.glCheckFramebufferStatus(gl.GL_FRAMEBUFFER) == gl.GL_FRAMEBUFFER_COMPLETE
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, ms)
    tri = facemesh.triangles().astype(np.uint32)
    seq = frames()
    mean = seq.mean(axis=0)
    lo, hi = mean.min(axis=0), mean.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    fovy = 24.0
    dist = half[2] + max(
        half[1] * 1.12 / np.tan(np.radians(fovy / 2)), half[0] * 1.12 / (np.tan(np.radians(fovy / 2)) * W / H)
    )

    gl.glViewport(0, 0, W, H)
    gl.glMatrixMode(gl.GL_PROJECTION)
    gl.glLoadIdentity()
    f = 1 / np.tan(np.radians(fovy / 2))
    near, far = dist * 0.25, dist + 6 * half[2]
    proj = np.array(
        [
            [f * H / W, 0, 0, 0],
            [0, f, 0, 0],
            [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
            [0, 0, -1, 0],
        ],
        np.float32,
    )
    gl.glLoadMatrixf(proj.T)
    gl.glMatrixMode(gl.GL_MODELVIEW)
    gl.glLoadIdentity()
    gl.glEnable(gl.GL_LIGHTING)
    for light, pos, col in (
        (gl.GL_LIGHT0, (-0.45, 0.55, 1.0, 0.0), (0.78, 0.76, 0.72, 1)),
        (gl.GL_LIGHT1, (0.7, -0.15, 0.8, 0.0), (0.26, 0.28, 0.33, 1)),
    ):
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
        if samples:
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, ms)
            gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, resolved)
            gl.glBlitFramebuffer(0, 0, W, H, 0, 0, W, H, gl.GL_COLOR_BUFFER_BIT, gl.GL_NEAREST)
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, resolved)
        img = gl.glReadPixels(0, 0, W, H, gl.GL_RGB, gl.GL_UNSIGNED_BYTE)
        if samples:
            gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, ms)
        return np.frombuffer(img, np.uint8).reshape(H, W, 3)[::-1].copy()

    img = draw(seq[0])
    assert (img != img[0, 0]).any(), "the baseline drew nothing"
    t = best_time(_cycle(draw, seq), repeat=5, min_time=0.3)
    osmesa.OSMesaDestroyContext(ctx)
    return t


#: (label, Renderer keywords, textured, baseline samples or None)
CONFIGS = [
    ("no AA", dict(samples=0, edge_aa=False), False, 0),
    ("edge AA, the default", dict(samples=0), False, 0),
    ("MSAA 4x", dict(samples=4), False, 4),
    ("textured, edge AA (text-to-video)", dict(samples=0), True, None),
]


def cpp_times(configs=CONFIGS) -> dict:
    """Per-frame time of each configuration of the C++ renderer (in this process)."""
    from _util import best_time

    from thinkhead_native import facemesh
    from thinkhead_native.face import render
    from thinkhead_native.motion.database import MotionDatabase

    seq = frames()
    out = np.empty((H, W, 3), np.uint8)
    db = None
    times = {}
    for label, kw, textured, _ in configs:
        tex = {}
        if textured:
            db = db or MotionDatabase.load(None)
            if db.texture is None or len(db.triangles) != len(facemesh.triangles()):
                continue
            tex = dict(texture=db.texture, uv=db.uv)
        with render.Renderer(
            facemesh.triangles(), W, H, backend="osmesa", mean_points=seq.mean(axis=0), **kw, **tex
        ) as r:
            times[label] = best_time(_cycle(lambda p: r.render(p, out=out), seq), repeat=5, min_time=0.3)
    return times


def head_times(n: int = 16) -> dict:
    """Per-frame times of the whole head (the CC0 head asset, its own materials) at 640x480:
    drawing with read-back through HeadRenderer.render (the parts placed in Python, then one
    C++ call), the C++ call alone, the drawing's CPU time in turns with the mask's and with the
    full skin's (lod='full'), with the hidden skin drawn too (hidden=True) and with every mesh
    drawn by GL (software=False: the renderer before its CPU rasteriser), and the
    combined retargeting of one frame of motion."""
    import time

    from _util import best_time

    from thinkhead_native import facemesh
    from thinkhead_native.face.head import load_head_asset
    from thinkhead_native.face.head.renderer import MESHES, HeadRenderer
    from thinkhead_native.face.head.retarget import Retargeter
    from thinkhead_native.face.render import Renderer
    from thinkhead_native.motion.database import MotionDatabase

    head = load_head_asset()
    a = 0.5 - 0.5 * np.cos(np.linspace(0, 2 * np.pi, n, endpoint=False))
    rest, opened = head.vertices, head.deform({"jawOpen": 0.6})
    seq = [((1 - k) * rest + k * opened).astype(np.float32) for k in a]
    out = np.empty((H, W, 3), np.uint8)
    times = {}
    cpu = time.thread_time
    with HeadRenderer(head, W, H, backend="osmesa") as r:
        times["head"] = best_time(_cycle(lambda v: r.render(v, out=out), seq), repeat=5, min_time=0.3)
        placed = [[r.parts(v)[k] for k in MESHES] for v in seq]
        times["head, C++ call only"] = best_time(
            _cycle(lambda p: r.native().render(p, out), placed), repeat=5, min_time=0.3
        )
        # CPU time of this thread, in turns with the mask's: pinned to one CPU, llvmpipe draws on
        # the calling thread (no rasteriser threads), so this is the whole frame's work and holds
        # on a busy machine, where the wall-clock rows above mostly measure the wait for the core.
        mask_pts = frames()
        with (
            Renderer(
                facemesh.triangles(),
                W,
                H,
                backend="osmesa",
                mean_points=mask_pts.mean(axis=0),
                samples=0,
                edge_aa=False,
            ) as m,
            HeadRenderer(head, W, H, backend="osmesa", lod="full") as f,
            HeadRenderer(head, W, H, backend="osmesa", hidden=True) as hid,
            HeadRenderer(head, W, H, backend="osmesa", software=False) as gl,
        ):
            head_cpu = mask_cpu = full_cpu = hidden_cpu = gl_cpu = float("inf")
            for _ in range(4):
                r.open_context()
                head_cpu = min(head_cpu, best_time(_cycle(lambda v: r.render(v, out=out), seq), 3, 0.2, cpu))
                m.open_context()
                mask_cpu = min(mask_cpu, best_time(_cycle(lambda p: m.render(p, out=out), mask_pts), 3, 0.2, cpu))
                f.open_context()
                full_cpu = min(full_cpu, best_time(_cycle(lambda v: f.render(v, out=out), seq), 3, 0.2, cpu))
                hid.open_context()
                hidden_cpu = min(hidden_cpu, best_time(_cycle(lambda v: hid.render(v, out=out), seq), 3, 0.2, cpu))
                gl.open_context()
                gl_cpu = min(gl_cpu, best_time(_cycle(lambda v: gl.render(v, out=out), seq), 3, 0.2, cpu))
        ratio, load = mask_cpu / head_cpu, os.getloadavg()[0]
        times[f"head, CPU time (the mask's, no AA: {1 / mask_cpu:.0f}; head/mask {ratio:.2f}; load {load:.1f})"] = (
            head_cpu
        )
        times[f"head, lod='full', CPU time (head/mask {mask_cpu / full_cpu:.2f})"] = full_cpu
        times[f"head, the hidden skin drawn too, CPU time (head/mask {mask_cpu / hidden_cpu:.2f})"] = hidden_cpu
        times[f"head, all on GL (software=False), CPU time (head/mask {mask_cpu / gl_cpu:.2f})"] = gl_cpu
    db = MotionDatabase.load(None)
    rt = Retargeter(head)
    db_rest = db.points(db.rest_pcs()[None])[0]
    pts = db.points(db.pcs[: 10 * n : 10])
    deltas = rt.displacements(pts, db_rest)
    times["retargeting (combined), frame by frame (the oracle)"] = best_time(
        _cycle(lambda d: rt.frame(d, "combined"), deltas), repeat=3, min_time=0.3
    )
    # The video path: the same frames together (C++ weights, precomputed linear maps).
    times["retargeting (combined), the video path"] = best_time(lambda: rt.combined_frames(deltas)) / len(deltas)
    return times


def _subprocess(flag: str, env=None) -> dict | None:
    res = subprocess.run([sys.executable, __file__, flag], env=env, capture_output=True, text=True, cwd=HERE)
    if res.returncode != 0:
        print(f"{flag} failed: {res.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        return None
    return json.loads(res.stdout.strip().splitlines()[-1])


def run() -> list[dict]:
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    lp = os.environ.get("LP_NUM_THREADS", "default")
    cpp = cpp_times()
    env = dict(os.environ, PYOPENGL_PLATFORM="osmesa")
    env.pop("DISPLAY", None)
    base = {}
    for samples in (0, 4):
        got = _subprocess(f"--pyopengl-baseline={samples}", env)
        base[samples] = got["frame_s"] if got else None
    unpinned = _subprocess("--unpinned") if cpus == 1 else None
    head = head_times()

    rows = []
    where = f"{cpus} CPU{'s' if cpus != 1 else ''}, LP_NUM_THREADS={lp}"
    for label, _, _, bs in CONFIGS:
        t = cpp.get(label)
        if t is None:
            continue
        b = base.get(bs) if bs is not None else None
        vs = f" vs PyOpenGL {'MSAA 4x' if bs else 'no AA'} {1 / b:.0f}" if b else ""
        rows.append(
            {
                "name": f"render+readback 640x480 {label}: fps {1 / t:.0f}{vs}",
                "cpp_s": t,
                "numpy_s": b,
                "cpp_fps": 1 / t,
                "pyopengl_fps": (1 / b) if b else None,
                "cpus": cpus,
            }
        )
    mask = cpp.get("no AA")
    for label, t in head.items():
        if label.startswith("retargeting"):
            rows.append({"name": f"whole head: {label}, per frame", "value": t * 1e3, "unit": "ms"})
            continue
        beside = f" (the mask, no AA: {1 / mask:.0f})" if mask and "CPU time" not in label else ""
        rows.append({"name": f"render+readback 640x480 {label}{beside}", "value": 1 / t, "unit": "fps"})
    if unpinned:
        for label, t in unpinned["times"].items():
            rows.append({"name": f"unpinned ({unpinned['cpus']} CPUs) C++ {label}", "value": 1 / t, "unit": "fps"})
    rows.append({"name": f"set-up of the rows above: {where}", "value": None, "unit": ""})
    return rows


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    flag = sys.argv[1] if len(sys.argv) > 1 else ""
    if flag.startswith("--pyopengl-baseline"):
        print(json.dumps({"frame_s": pyopengl_baseline(int(flag.partition("=")[2] or 0))}))
    elif flag == "--unpinned":
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
        print(json.dumps({"cpus": len(os.sched_getaffinity(0)), "times": cpp_times()}))
    else:
        from _util import report

        report(run())
