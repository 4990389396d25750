"""The streaming server: protocol, streaming, barge-in, sessions, backpressure, limits, the mesh."""

from __future__ import annotations

import asyncio
import json
import re
import socket
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from conftest import have
from websockets.asyncio.client import connect
from websockets.exceptions import InvalidStatus

from thinkhead_native.serve import protocol as P
from thinkhead_native.serve.client import Client

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.festival, pytest.mark.skipif(not have("festival"), reason="needs festival")]
TWO = "Bin blue at f two now. Place red by g nine soon."
VALIDATORS = {
    kind: jsonschema.Draft202012Validator(schema, format_checker=jsonschema.FormatChecker())
    for kind, schema in P.SCHEMAS["server"].items()
}


class ServerProcess:
    """`python -m thinkhead_native.serve --port 0 ...` in a child process."""

    def __init__(self, *args):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "thinkhead_native.serve", "--port", "0", "-q", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = self.proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        if not m:
            self.proc.kill()
            raise RuntimeError(f"server did not start: {line!r} {self.proc.stderr.read()[-2000:]}")
        self.port = int(m.group(1))
        self.http = f"http://127.0.0.1:{self.port}"
        self.ws = f"ws://127.0.0.1:{self.port}/ws"

    def get(self, path: str) -> bytes:
        with urllib.request.urlopen(self.http + path, timeout=30) as r:
            return r.read()

    def stats(self) -> dict:
        return json.loads(self.get("/stats"))

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc.stdout.close()
        self.proc.stderr.close()


@pytest.fixture(scope="module")
def server():
    s = ServerProcess()
    yield s
    s.close()


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 180))


def check_schema(msg: dict) -> None:
    VALIDATORS[msg["type"]].validate(msg)


# -- the protocol, without a server ----------------------------------------------------------------
def test_schemas_are_valid_json_schemas_and_documented():
    doc = (ROOT / "docs" / "protocol.md").read_text()
    assert f"version {P.PROTOCOL_VERSION}" in doc
    for direction, table in P.SCHEMAS.items():
        for kind, schema in table.items():
            jsonschema.Draft202012Validator.check_schema(schema)
            block = f"```json\n{json.dumps(schema, indent=2)}\n```"
            assert block in doc, f"docs/protocol.md lacks the current schema of the {direction} message {kind!r}"


@pytest.mark.parametrize(
    "raw, code",
    [
        ("not json", "bad_json"),
        ("[1, 2]", "bad_message"),
        ('{"type": "dance"}', "bad_message"),
        ('{"type": "say", "id": "a"}', "bad_message"),
        ('{"type": "say", "id": 5, "text": "hi"}', "bad_message"),
        ('{"type": "say", "id": "a", "text": "hi", "voice": "../../etc/passwd"}', "bad_message"),
        ('{"type": "say", "id": "' + "x" * 65 + '", "text": "hi"}', "bad_message"),
        (json.dumps({"type": "say", "id": "a", "text": "a" * (P.MAX_TEXT_CHARS + 1)}), "bad_message"),
        ('{"type": "say", "id": "a", "text": "hi", "motion": ["video"]}', "bad_message"),
        ('{"type": "hello", "version": 2}', "bad_message"),
        ('{"type": "hello", "version": 1, "fps": 1000}', "bad_message"),
        ('{"type": "hello", "version": 1, "fps": NaN}', "bad_message"),
        ('{"type": "timing", "id": "a", "phones": [["ZZ", 0, 0.1]]}', "bad_input"),
        ('{"type": "timing", "id": "a", "phones": [["AA", 0.2, 0.1]]}', "bad_input"),
        ('{"type": "timing", "id": "a", "phones": [["AA", 0, "x"]]}', "bad_message"),
        ('{"type": "timing", "id": "a", "phones": []}', "bad_message"),
        ("[" * 100000 + "]" * 100000, "bad_json"),
        (" " * (P.MAX_MESSAGE_BYTES + 1), "too_large"),
        (b"\x00\x01", "bad_message"),
    ],
)
def test_malformed_client_messages_are_refused_with_a_code(raw, code):
    with pytest.raises(P.ProtocolError) as e:
        P.parse_client_message(raw)
    assert e.value.code == code
    assert "\n" not in e.value.message


def test_well_formed_client_messages_parse():
    assert P.parse_client_message('{"type": "say", "id": "a", "text": "Hi."}') == P.Say("a", "Hi.", None)
    t = P.parse_client_message('{"type": "timing", "id": "b", "phones": [["pau", 0, 0.2], ["aa1", 0.2, 0.5]]}')
    assert t.phones == (("SIL", 0.0, 0.2), ("AA", 0.2, 0.5))
    assert P.parse_client_message('{"type": "stop"}') == P.Stop(None)
    h = P.parse_client_message('{"type": "hello", "version": 1, "motion": ["pcs", "arkit"], "fps": 30}')
    assert h == P.Hello(("pcs", "arkit"), 30.0)


# -- streaming ---------------------------------------------------------------------------------------
def test_say_streams_each_sentence_with_its_audio_and_frames(server):
    from thinkhead_native import TalkingHead

    async def go():
        async with await Client.connect(server.ws, motion=["arkit", "pcs"]) as c:
            check_schema(c.ready)
            return c.ready, await c.speak(TWO)

    ready, res = run(go())
    for m in res.messages:
        check_schema(m)
    assert res.end["reason"] == "done" and res.end["sentences"] == 2 and not res.errors
    sentences = res.sentences
    assert [s["index"] for s in sentences] == [0, 1]
    assert sentences[0]["words"] == ["bin", "blue", "at", "f", "two", "now"]
    for s in sentences:
        # each word timed, in order, within the sentence and on its phones' boundaries
        times = s["word_times"]
        assert [w["word"].lower() for w in times] == s["words"]
        bounds = np.array([p["start"] for p in s["phones"]] + [s["phones"][-1]["end"]])
        assert all(0 <= w["start"] < w["end"] <= s["duration_s"] + 1e-4 for w in times)
        assert all(a["end"] <= b["start"] + 1e-4 for a, b in zip(times, times[1:]))
        assert all(np.abs(bounds - w[k]).min() < 1e-3 for w in times for k in ("start", "end"))
    assert sentences[0]["word_times"][0]["start"] == pytest.approx(sentences[0]["phones"][1]["start"], abs=1e-4)
    assert sentences[1]["offset_s"] == pytest.approx(sentences[0]["duration_s"], abs=1e-5)
    assert {p["viseme"] for p in sentences[0]["phones"]} >= {"bilabial", "open", "silence"}
    # Each sentence: its audio first, then frames, the audio in time order without gaps.
    first = [m["type"] for m in res.messages if m["type"] in ("audio", "frames")][:2]
    assert first == ["audio", "frames"]
    for s in sentences:
        chunks = [m for m in res.of("audio") if m["index"] == s["index"]]
        starts = [m["start_s"] for m in chunks]
        ends = [m["start_s"] + m["samples"] / m["rate"] for m in chunks]
        assert starts[0] == pytest.approx(s["offset_s"], abs=1e-6)
        np.testing.assert_allclose(starts[1:], ends[:-1], atol=1e-6)
    # The same sound and motion as the head in this process makes (Festival is deterministic).
    with TalkingHead() as head:
        local = list(head.stream(TWO, fps=ready["fps"]))
    audio = res.audio()
    np.testing.assert_array_equal(audio, np.concatenate([f.utterance.samples for f in local]))
    frames = res.frames
    assert len(frames) == sum(len(f.frames) for f in local) == sum(s["frames"] for s in sentences)
    pcs = np.array([f["pcs"] for f in frames])
    np.testing.assert_allclose(pcs, np.concatenate([f.frames for f in local]), atol=1e-4)
    t = np.array([f["t"] for f in frames])
    expect = np.concatenate([f.offset_s + np.arange(len(f.frames)) / f.fps for f in local])
    np.testing.assert_allclose(t, expect, atol=1e-6)
    arkit = np.array([f["arkit"] for f in frames])
    assert arkit.shape == (len(frames), len(ready["arkit"])) and arkit.min() >= 0 and arkit.max() <= 1
    jaw = arkit[:, ready["arkit"].index("jawOpen")]
    assert jaw.max() > 0.2 and jaw[0] < jaw.max() / 4  # opens in speech, not in the lead-in silence
    # The head pose is the utterances' life track (on by default, deterministic per seed).
    head_pose = np.array([f["head"] for f in frames])
    life = np.concatenate([np.hstack([f.life.head_rotation, f.life.head_translation]) for f in local])
    np.testing.assert_allclose(head_pose, life, atol=1e-4)
    assert np.ptp(head_pose[:, :3], axis=0).max() > 0  # the head moves


def test_timing_only_gives_frames_without_audio(server):
    phones = [["pau", 0.0, 0.2], ["hh", 0.2, 0.3], ["aa", 0.3, 0.6], ["pau", 0.6, 0.8]]

    async def go():
        async with await Client.connect(server.ws) as c:
            uid = await c.timing(phones)
            return await c.collect(uid)

    res = run(go())
    for m in res.messages:
        check_schema(m)
    assert res.end["reason"] == "done" and not res.of("audio")
    (s,) = res.sentences
    assert s["rate"] is None and s["text"] is None and len(res.frames) == s["frames"] == 20
    assert s["words"] == s["word_times"] == []
    assert "pcs" not in res.frames[0] and len(res.frames[0]["arkit"]) > 0  # the session's default


def test_barge_in_stops_the_utterance_and_the_session_goes_on(server):
    text = " ".join([TWO] * 4)  # eight sentences

    async def go():
        async with await Client.connect(server.ws) as c:
            uid = await c.say(text)
            seen = []

            async def on_message(m):
                seen.append(m)
                if m["type"] == "audio" and len([x for x in seen if x["type"] == "audio"]) == 1:
                    await c.stop(uid)

            res = await c.collect(uid, on_message=on_message)
            # Nothing of the stopped utterance comes after its end; the next one plays in full.
            nxt = await c.speak("Bin blue at f two now.")
            return res, nxt, c._backlog

    res, nxt, backlog = run(go())
    assert res.end["reason"] == "stopped"
    assert res.messages[-1]["type"] == "end"
    assert len(res.sentences) < 8
    assert all(m.get("id") != res.id for m in nxt.messages + backlog)
    assert nxt.end["reason"] == "done" and nxt.end["sentences"] == 1


def test_errors_answer_malformed_messages_and_the_connection_goes_on(server):
    bad = ["not json", '{"type": "dance"}', '{"type": "say", "id": "a"}', b"\x00binary"]

    async def go():
        async with await Client.connect(server.ws) as c, await Client.connect(server.ws) as other:
            other_uid = await other.say("Bin blue at f two now.")
            errors = []
            for raw in bad:
                await c.send(raw)
                errors.append(await c.recv())
            uid = await c.say("!!!")  # nothing speakable: an error and an end, not a crash
            empty = await c.collect(uid)
            ok = await c.speak("Bin blue at f two now.")
            return errors, empty, ok, await other.collect(other_uid)

    errors, empty, ok, other = run(go())
    for e in errors:
        check_schema(e)
    assert [e["code"] for e in errors] == ["bad_json", "bad_message", "bad_message", "bad_message"]
    assert errors[2]["id"] == "a"
    assert empty.errors and empty.errors[0]["code"] == "bad_input" and empty.end["reason"] == "error"
    assert ok.end["reason"] == "done" and other.end["reason"] == "done"


def test_rate_limit_answers_a_flood_and_then_serves_again(server):
    async def go():
        async with await Client.connect(server.ws) as c:
            for i in range(100):
                await c.send({"type": "ping", "nonce": str(i)})
            await asyncio.sleep(0.5)  # the bucket refills
            await c.send({"type": "ping", "nonce": "after"})
            got = []
            while not got or got[-1] != {"type": "pong", "nonce": "after"}:
                got.append(await c.recv())
            return got

    got = run(go())
    kinds = [m["type"] for m in got]
    # The burst is answered (pongs beyond the outgoing queue are dropped, never buffered without
    # bound), the rest refused with one error, and the session serves again once the rate is kept.
    assert kinds.count("pong") >= 30
    assert [m["code"] for m in got if m["type"] == "error"] == ["rate_limited"]
    assert len(got) <= 100


def test_several_sessions_at_once_each_get_their_whole_utterance(server):
    async def one(text):
        async with await Client.connect(server.ws, motion=["pcs"]) as c:
            return await c.speak(text)

    async def go():
        return await asyncio.gather(*(one(TWO if i % 2 else "Set white with p four please.") for i in range(4)))

    results = run(go())
    assert all(r.end["reason"] == "done" for r in results)
    np.testing.assert_array_equal(results[1].audio(), results[3].audio())
    assert [f["pcs"] for f in results[0].frames] == [f["pcs"] for f in results[2].frames]
    assert len(results[0].audio()) != len(results[1].audio())


def test_a_client_that_does_not_read_holds_the_server_back(server):
    """Backpressure: the server stops making sentences for a client whose socket is full."""
    n = 60
    text = " ".join(["Bin blue at f two now."] * n)

    async def go():
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect(("127.0.0.1", server.port))
        sock.setblocking(False)
        async with connect(server.ws, sock=sock, max_queue=1, compression=None, max_size=None) as ws:
            await ws.recv()  # ready
            before = server.stats()["sentences"]
            await ws.send(json.dumps({"type": "say", "id": "slow", "text": text}))
            made, last = [], -1
            while True:  # until the server has stopped making sentences for us
                await asyncio.sleep(0.5)
                now = (await asyncio.to_thread(server.stats))["sentences"] - before
                made.append(now)
                if now == last and now > 0:
                    break
                last = now
            held = made[-1]
            count = 0
            while True:  # now read everything: the rest is made and arrives in full
                m = json.loads(await ws.recv())
                count += m["type"] == "sentence"
                if m["type"] == "end":
                    return held, count, m

    held, count, end = run(go())
    print(f"\nbackpressure: {held} of {n} sentences made while the client read nothing")
    # The outgoing queue, the write buffer and the fixed kernel send buffer: a few sentences.
    assert held <= 10, f"{held} of {n} sentences were made for a client that read nothing"
    assert count == n and end["reason"] == "done"


# -- security -----------------------------------------------------------------------------------------
def test_token_origin_and_session_limit_are_checked():
    s = ServerProcess("--token", "sesame-open-42", "--max-sessions", "1")
    try:

        async def go():
            out = {}
            for name, url, headers in [
                ("none", s.ws, None),
                ("wrong", s.ws + "?token=nope", None),
                ("origin", s.ws + "?token=sesame-open-42", {"Origin": "http://evil.example"}),
            ]:
                try:
                    async with connect(url, additional_headers=headers):
                        out[name] = "open"
                except InvalidStatus as exc:
                    out[name] = exc.response.status_code
            async with await Client.connect(s.ws, token="sesame-open-42") as c:
                out["token"] = (await c.speak("Bin blue.")).end["reason"]
                try:  # one session at most: a second one is turned away while the first is open
                    async with connect(s.ws + "?token=sesame-open-42"):
                        out["second"] = "open"
                except InvalidStatus as exc:
                    out["second"] = exc.response.status_code
            return out

        out = run(go())
        assert out == {"none": 401, "wrong": 401, "origin": 403, "token": "done", "second": 503}
        with pytest.raises(urllib.error.HTTPError) as e:
            s.get("/mesh.bin")
        assert e.value.code == 401
        e.value.close()
        assert b"<canvas" in s.get("/")  # the page itself is public
        with pytest.raises(urllib.error.HTTPError) as e:
            s.get("/../../etc/passwd")
        assert e.value.code == 404
        e.value.close()
    finally:
        s.close()


def test_off_loopback_needs_a_token():
    from thinkhead_native.errors import InputError
    from thinkhead_native.serve.server import check_bind

    check_bind("127.0.0.1", None)
    check_bind("::1", None)
    with pytest.raises(InputError):
        check_bind("0.0.0.0", None)
    check_bind("0.0.0.0", "a-long-secret")


# -- the viewer's mesh ----------------------------------------------------------------------------------
def test_viewer_mesh_morphs_are_the_direct_retargeting(server):
    """The page's morph targets, summed with a frame's PC weights, give the head the retargeter's
    direct deformation gives those PCs' face points."""
    from thinkhead_native.face.head.asset import load_head_asset
    from thinkhead_native.face.head.retarget import Retargeter
    from thinkhead_native.motion.database import MotionDatabase
    from thinkhead_native.serve.viewer_mesh import read_viewer_mesh

    header, arrays = read_viewer_mesh(server.get("/mesh.bin"))
    db = MotionDatabase.load()
    head = load_head_asset()
    rt = Retargeter(head)
    rest_pcs = db.rest_pcs()
    assert header["pcs"] == db.n_pcs and header["rest_pcs"] == pytest.approx(rest_pcs.tolist())
    rng = np.random.default_rng(3)
    pcs = rest_pcs + rng.normal(0, 1, db.n_pcs) * np.sqrt(db.variance)
    delta = rt.displacements(db.points(pcs[None]), db.points(rest_pcs[None])[0])[0]
    expect = head.vertices + rt.direct(delta)
    skin = next(m for m in header["meshes"] if m["name"] == "skin")
    rows = slice(skin["first_vertex"], skin["first_vertex"] + skin["vertex_count"])
    w = np.zeros(header["morphs"])
    w[: db.n_pcs] = pcs - rest_pcs
    got = arrays["position"][rows] + np.einsum("m,mvd->vd", w, arrays["morph"][:, rows])
    np.testing.assert_allclose(got, expect[head.part("skin").vertex_slice], atol=2e-3)
    assert np.abs(got - arrays["position"][rows]).max() > 1.0  # the frame does move the face
    from thinkhead_native.face.head.renderer import TONGUE_POSES

    tongue = next(m for m in header["meshes"] if m["name"] == "tongue")
    at = np.zeros(header["vertices"], bool)
    at[tongue["first_vertex"] : tongue["first_vertex"] + tongue["vertex_count"]] = True
    assert not arrays["tongue"][~at].any() and arrays["tongue"][at].max(axis=0) == pytest.approx([1, 1])
    assert header["tongue_poses"] == {k: list(v) for k, v in TONGUE_POSES.items()}
    assert arrays["index"].max() < header["vertices"]
    # The teeth's shade is baked into the skin texture: the page draws them textured, at their UVs.
    for name in ("teeth_upper", "teeth_lower"):
        teeth = next(m for m in header["meshes"] if m["name"] == name)
        rows = slice(teeth["first_vertex"], teeth["first_vertex"] + teeth["vertex_count"])
        assert teeth["kind"] == "skin"
        np.testing.assert_allclose(arrays["uv"][rows], head.uvs[head.part(name).vertex_slice], atol=1e-6)
    total = sum(m["index_count"] for m in header["meshes"])
    assert total == arrays["index"].size


def test_life_track_fills_the_head_pose_blinks_and_gaze():
    """A frame carries the utterance's life track when it has one (here at twice the frame rate)."""
    from thinkhead_native import TalkingHead
    from thinkhead_native.motion.life import LifeTrack
    from thinkhead_native.serve.worker import HeadWorker

    with TalkingHead() as head:
        worker = HeadWorker(head)
        try:
            utt = head.from_timing([("SIL", 0.0, 0.2), ("AA", 0.2, 0.6), ("SIL", 0.6, 0.8)])
            utt.life = None  # a still face first
            still = worker.payload(utt, 0, 0.0, 25.0, arkit=True)
            n = 40  # 0.8 s at 50 fps
            ramp = np.linspace(0, 0.1, n, dtype=np.float32)[:, None]
            utt.life = LifeTrack(
                50.0, ramp * [1, 2, 3], ramp * [10, 20, 30], np.clip(ramp * [5, 6], 0, 1), ramp * [1, -1]
            )
            p = worker.payload(utt, 0, 0.0, 25.0, arkit=True)
        finally:
            worker.close()
    assert not still.head_pose.any() and not still.blink.any()
    k = np.arange(len(p.pcs))
    idx = np.minimum(2 * k, n - 1)
    np.testing.assert_allclose(p.head_pose[:, :3], utt.life.head_rotation[idx])
    np.testing.assert_allclose(p.head_pose[:, 3:], utt.life.head_translation[idx])
    np.testing.assert_allclose(p.blink, utt.life.blink[idx])
    np.testing.assert_allclose(p.gaze, utt.life.gaze[idx])
    np.testing.assert_array_equal(p.pcs, still.pcs)


def test_text_never_reaches_scheme_or_a_shell(server, tmp_path):
    """Text shaped like Scheme or shell code is spoken (or refused) as text, never run."""
    marker = tmp_path / "pwned"
    texts = [
        f'") (system "touch {marker}") ("',
        f"'; touch {marker}; echo '",
        f"$(touch {marker}) `touch {marker}`",
        "\u00e9\u00e8 \U0001f600 Bin blue \x00\x07 now.",
    ]

    async def go():
        async with await Client.connect(server.ws) as c:
            return [await c.speak(t) for t in texts]

    results = run(go())
    assert not marker.exists()
    assert all(r.end["reason"] in ("done", "error") for r in results)
    assert results[-1].end["reason"] == "done" and len(results[-1].audio()) > 0
