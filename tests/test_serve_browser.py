"""The viewer in a real browser: Debian's chromium, headless (SwiftShader GL), driven through its
DevTools protocol on loopback. The page connects, speaks, the face moves in step with the sound,
and a screenshot shows the mouth open at an open vowel."""

from __future__ import annotations

import asyncio
import io
import json

import numpy as np
import pytest
from conftest import have
from test_serve import ServerProcess

from thinkhead_native.serve.cdp import Browser, find_chromium
from thinkhead_native.serve.client import Client

pytestmark = [
    pytest.mark.festival,
    pytest.mark.slow,
    pytest.mark.skipif(not have("festival"), reason="needs festival"),
    pytest.mark.skipif(find_chromium() is None, reason="needs chromium (Debian package chromium)"),
]
TEXT = "Bin blue at f two now. Place red by g nine soon."
ANALYSER_SAMPLES = 512  # viewer.js: the AnalyserNode's fftSize


def level(samples: np.ndarray, rate: int, t: np.ndarray, window_s: float) -> np.ndarray:
    """RMS (full scale 1) of `samples` over the window ending at each time t (s)."""
    x = samples.astype(np.float64) / 32768.0
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    hi = np.clip(np.round(t * rate).astype(int), 0, len(x))
    lo = np.clip(hi - max(1, round(window_s * rate)), 0, len(x))
    return np.sqrt((c[hi] - c[lo]) / np.maximum(hi - lo, 1))


def best_shift(stats: list, samples: np.ndarray, rate: int, ctx_rate: float) -> tuple[float, float]:
    """The shift s (s) that best aligns the sound level the page measured at each drawn frame with
    the server's audio at (motion time shown + s); and the alignment's residual."""
    shown = np.array([r["shown"] for r in stats])
    heard = np.log(np.array([r["rms"] for r in stats]) + 1e-3)
    window = ANALYSER_SAMPLES / ctx_rate
    shifts = np.arange(-0.2, 0.2, 0.001)
    cost = [np.mean((heard - np.log(level(samples, rate, shown + s, window) + 1e-3)) ** 2) for s in shifts]
    i = int(np.argmin(cost))
    return float(shifts[i]), float(cost[i])


def widest_open_vowel(res) -> float:
    """The frame time, inside an open vowel (AA AH AE AY), where the inner lips are farthest apart."""
    from thinkhead_native import facemesh
    from thinkhead_native.motion.database import MotionDatabase

    db = MotionDatabase.load()
    frames = res.frames
    pts = db.points(np.array([f["pcs"] for f in frames]))
    gap = np.linalg.norm(pts[:, facemesh.UPPER_LIP_INNER] - pts[:, facemesh.LOWER_LIP_INNER], axis=1)
    t = np.array([f["t"] for f in frames])
    inside = np.zeros(len(t), bool)
    for s in res.sentences:
        for p in s["phones"]:
            if p["viseme"] == "open":
                inside |= (t >= s["offset_s"] + p["start"]) & (t < s["offset_s"] + p["end"])
    return float(t[np.flatnonzero(inside)[np.argmax(gap[inside])]])


@pytest.fixture(scope="module")
def server():
    # A still head: the mouth is measured in a fixed box of the canvas, which a turning head
    # would move out of (the life track in the frames is tested in test_serve.py).
    s = ServerProcess("--life", "off")
    yield s
    s.close()


def test_browser_plays_a_sentence_in_step_and_opens_the_mouth(server, tmp_path):
    from PIL import Image

    async def go():
        async with await Client.connect(server.ws, motion=["pcs"]) as c:
            ref = await c.speak(TEXT)
        async with await Browser.launch() as browser:
            page = await browser.new_page(server.http + "/")
            try:
                await page.wait_for("window.thinkhead && (window.thinkhead.error || window.thinkhead.connected)", 60)
            except TimeoutError:
                raise AssertionError(f"page never connected; console: {browser.console[-10:]}") from None
            assert await page.evaluate("window.thinkhead.error") is None, browser.console[-10:]
            renderer = await page.evaluate(
                "(() => { const gl = document.createElement('canvas').getContext('webgl2');"
                " return gl ? gl.getParameter(gl.VERSION) : null; })()"
            )
            assert renderer and "WebGL 2" in renderer
            uid = await page.evaluate(f"window.thinkhead.speak({json.dumps(TEXT)})")
            await page.wait_for(f"window.thinkhead.utterances['{uid}'].ended", 60)
            await page.wait_for("window.thinkhead.current === null", 60)  # played to the end
            out = {
                "stats": await page.evaluate("window.thinkhead.stats"),
                "late": await page.evaluate("window.thinkhead.late"),
                "rate": await page.evaluate("window.thinkhead.audio.ctx.sampleRate"),
                "sentences": await page.evaluate(f"window.thinkhead.utterances['{uid}'].sentences"),
                "canvas": await page.evaluate(
                    "(() => { const r = document.getElementById('view').getBoundingClientRect();"
                    " return [r.left, r.top]; })()"
                ),
                "mouth": await page.evaluate("window.thinkhead.mouthPixel()"),
            }
            # Stills: the rest face, and the open vowel where the lips are farthest apart.
            out["vowel_t"] = widest_open_vowel(ref)
            await page.evaluate(f"window.thinkhead.showAt('{uid}', 0.0)")
            out["closed_png"] = await page.screenshot()
            out["jaw_open"] = await page.evaluate(f"window.thinkhead.showAt('{uid}', {out['vowel_t']})")
            out["open_png"] = await page.screenshot()
            return ref, out

    ref, out = asyncio.run(asyncio.wait_for(go(), 240))
    (tmp_path / "closed.png").write_bytes(out["closed_png"])
    (tmp_path / "open.png").write_bytes(out["open_png"])

    # In step: the page drew frames all through the speech, none of its audio chunks came late.
    stats = [r for r in out["stats"] if r["shown"] is not None and r["audio"] > 0.05]
    # (How many frames headless Chromium draws depends on the machine's load: 16-20 of about 60
    # were seen with other builds running; enough for the shift below is asked, from start to end.)
    assert len(stats) >= 12, f"only {len(stats)} frames drawn"
    assert out["late"] == 0
    duration = ref.end["duration_s"]
    assert stats[0]["audio"] < 0.6 and stats[-1]["audio"] > duration - 0.5
    jaw = np.array([r["jaw"] for r in stats])
    assert np.ptp(jaw) > np.radians(3)  # the jaw moved
    # The A/V offset, measured from the signal: the shift that aligns the sound the page's
    # analyser saw at each drawn frame with the server's audio at the motion time shown is how
    # far the rendered sound runs ahead of the face; minus the output latency the browser reports
    # (rendered -> heard), what remains is heard minus shown.
    shift, residual = best_shift(stats, ref.audio(), ref.sentences[0]["rate"], out["rate"])
    latency = float(np.median([(r["ctx"] - r["start"]) - r["audio"] for r in stats]))
    offset = shift - latency
    frame_s = 1.0 / 25.0
    print(
        f"\nA/V: {len(stats)} frames drawn; sound-to-shown shift {shift * 1000:+.0f} ms, "
        f"reported output latency {latency * 1000:.0f} ms, offset heard - shown {offset * 1000:+.0f} ms "
        f"(one frame {frame_s * 1000:.0f} ms); alignment residual {residual:.3f}"
    )
    assert residual < 0.5, "the page's sound level does not follow the server's audio"
    assert abs(offset) < frame_s

    # The mouth: opened, it shows what rest hides, the tongue and the dark cavity, whose red is
    # deeper than the lips' and the skin's (green / red under 0.5; the lips are above 0.6), or
    # near black.
    x0, y0 = out["canvas"]
    mx, my = out["mouth"][0] + x0, out["mouth"][1] + y0

    def inside(png: bytes) -> int:
        img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.float64)
        box = img[int(my) - 25 : int(my) + 25, int(mx) - 40 : int(mx) + 40].reshape(-1, 3)
        deep_red = box[:, 1] / np.maximum(box[:, 0], 1.0) < 0.5
        return int((deep_red | (box.sum(axis=1) < 120)).sum())

    closed, opened = inside(out["closed_png"]), inside(out["open_png"])
    print(f"mouth: {opened} pixels of its inside at the open vowel (t {out['vowel_t']:.2f} s), {closed} at rest")
    assert out["jaw_open"] > np.radians(2)
    assert closed < 20 and opened > 100
