"""Streaming motion (thinkhead_native.motion.stream): equal to the offline generator, look-ahead
respected, bounded memory, sentence-by-sentence text."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
import synth

from thinkhead_native.errors import InputError
from thinkhead_native.motion import generator as G
from thinkhead_native.motion.stream import LOOKAHEAD_PHONES, MotionStream, stream_utterances


@pytest.fixture(scope="module")
def db():
    return synth.make_db(synth.grid_sentences(40, seed=4), k=6, noise=0.02)


def _speech(n_sentences: int, seed: int, t0: float = 0.0, odd: bool = True):
    """Several GRID-like sentences back to back (a pause between), plus phones the database
    lacks (viseme substitutes) and an unseen triphone context, as one contiguous timing."""
    seq, durs = ["SIL"], [0.3]
    for s, d in synth.grid_sentences(n_sentences, seed=seed):
        seq += s[1:-1] + ["SIL"]
        durs += d[1:-1] + [0.25]
    if odd:
        seq[3:3] = ["ZH", "OY", "NG"]
        durs[3:3] = [0.07, 0.12, 0.06]
    # Exactly contiguous: each start the previous end, bit for bit. The offline generator takes
    # the phones' starts as the boundaries and the stream their ends; timing_of's starts
    # (end - duration) differ from the previous ends in the last bits (1e-16 s), which moves the
    # blend's float32 sums (cpp/detail/blend_kernel.inc) by a float ulp here and there: these
    # tests compare the two on the same boundaries.
    timing = synth.timing_of(seq, durs, t0)
    return [(p, timing[i - 1][2] if i else a, b) for i, (p, a, b) in enumerate(timing)]


def _stream_all(stream, timing, one_by_one=True):
    chunks = [stream.push(*p) for p in timing] if one_by_one else [stream.push_timing(timing)]
    chunks.append(stream.finish())
    starts = [c.start for c in chunks]
    frames = np.concatenate([c.frames for c in chunks])
    return chunks, starts, frames


def _lo(timing, rate=300.0):
    _, b = G.parse_timing(timing)
    return np.ceil((b - b[0]) * rate - 1e-9).astype(int)


# -- equal to the offline generator --------------------------------------------------------------


def _stream_300hz(gen, timing, lag):
    """Push `timing` phone by phone into a 300 Hz stream: (the stream, all its frames)."""
    s = MotionStream(gen, fps=300.0, dp_lag=lag)
    got = []
    for p in timing:
        s._push_one(*p)
        got.append(s._s.take())
    s._s.finish()
    got.append(s._s.take())
    return s, np.concatenate(got)


@pytest.mark.parametrize("selection,lag", [("original", 16), ("kbest", 16), ("dp", 0), ("dp", 16)])
@pytest.mark.parametrize("warp", ["c0", "c1"])
def test_300hz_frames_equal_the_offline_generator(db, selection, lag, warp):
    gen = G.Generator(db, selection=selection, warp=warp, k=3, cap=7)
    timing = _speech(4, seed=11, t0=0.05)
    off = gen.generate(timing)
    s, frames = _stream_300hz(gen, timing, lag)
    np.testing.assert_array_equal(frames, off.pcs300)
    if lag == 0:
        assert s.forced == 0


@pytest.mark.parametrize("selection,lag", [("original", 16), ("kbest", 16), ("dp", 0), ("dp", 16)])
@pytest.mark.parametrize("warp", ["c0", "c1"])
@pytest.mark.parametrize("max_level", [3, 2, 1])
@pytest.mark.parametrize("w_context", [0.0, 4.0])
def test_300hz_frames_equal_the_offline_generator_for_every_option(db, selection, lag, warp, max_level, w_context):
    # The job and the stream run the same pipeline steps (cpp/detail/pipeline.h); here every
    # selection x warp x max_level x context cost, with the other knobs off their defaults too.
    gen = G.Generator(
        db,
        selection=selection,
        warp=warp,
        max_level=max_level,
        w_context=w_context,
        k=4,
        cap=9,
        exact_tol=0.01,
        tau=0.03,
        w_cont=0.5,
        w_join=2.0,
    )
    for t0, seed in ((0.0, 21), (0.137, 22)):
        timing = _speech(3, seed=seed, t0=t0)
        off = gen.generate(timing)
        s, frames = _stream_300hz(gen, timing, lag)
        np.testing.assert_array_equal(frames, off.pcs300)
        assert s.options == gen.options.replace(dp_lag=lag) and s.forced == 0  # forced dp would be approximate


@pytest.mark.parametrize("selection,lag", [("original", 16), ("kbest", 16), ("dp", 0)])
@pytest.mark.parametrize("max_level", [2, 1])
@pytest.mark.parametrize("cost, w2", [("viseme", 0.0), ("graded", 0.0), ("graded", 1.0)])
def test_300hz_frames_equal_the_offline_generator_with_the_context_cost(db, selection, lag, max_level, cost, w2):
    kw = dict(selection=selection, k=3, cap=7, max_level=max_level, context_cost=cost)
    gen = G.Generator(db, **kw, w_context=1.0, w_context2=w2)
    timing = _speech(4, seed=11, t0=0.05)
    off = gen.generate(timing)
    assert not np.array_equal(off.pcs300, G.Generator(db, **kw, w_context=0.0, w_context2=0.0).generate(timing).pcs300)
    s, frames = _stream_300hz(gen, timing, lag)
    np.testing.assert_array_equal(frames, off.pcs300)


@pytest.mark.parametrize("selection", ["original", "kbest", "dp"])
@pytest.mark.parametrize("fps", [25.0, 29.97, 60.0])
def test_frames_at_fps_match_offline_within_tolerance(db, selection, fps):
    gen = G.Generator(db, selection=selection, k=3, cap=7)
    timing = _speech(3, seed=5, t0=0.12)
    ref = gen.generate(timing).at_fps(fps)
    chunks, starts, got = _stream_all(MotionStream(gen, fps=fps, dp_lag=0), timing)
    assert got.shape == ref.shape
    # consecutive chunks, no gaps, no repeats
    assert starts == list(np.cumsum([0] + [len(c) for c in chunks[:-1]]))
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-5)


def test_push_timing_equals_phone_by_phone_and_points(db):
    gen = G.Generator(db, selection="original")
    timing = _speech(2, seed=8)
    _, _, a = _stream_all(MotionStream(gen, fps=25.0), timing)
    _, _, b = _stream_all(MotionStream(gen, fps=25.0), timing, one_by_one=False)
    np.testing.assert_array_equal(a, b)
    _, _, pts = _stream_all(MotionStream(gen, fps=25.0, points=True), timing)
    np.testing.assert_allclose(pts, gen.generate(timing).points(25.0), rtol=1e-5, atol=1e-4)
    assert pts.shape[1:] == (6, 3)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_short_sequences(db, n):
    gen = G.Generator(db)
    timing = synth.timing_of(["SIL", "B", "IH", "N"][:n], [0.2, 0.07, 0.11, 0.3][:n])
    s = MotionStream(gen, fps=300.0)
    for p in timing:
        s._push_one(*p)
    s._s.finish()
    np.testing.assert_array_equal(s._s.take(), gen.generate(timing).pcs300)


def test_a_forced_dp_stream_is_complete_and_close(db):
    gen = G.Generator(db, selection="dp", cap=7)
    timing = _speech(6, seed=5)  # (a timing where the lag limit forces pieces: not every one does)
    ref = gen.generate(timing).at_fps(25.0)
    s = MotionStream(gen, fps=25.0, dp_lag=1)
    _, _, got = _stream_all(s, timing)
    assert got.shape == ref.shape and np.isfinite(got).all()
    assert s.forced > 0  # the lag limit did decide some segments
    # where the forced choices agree with the offline ones (most frames) the frames are equal
    same = np.abs(got - ref).max(axis=1) < 1e-4
    assert same.mean() > 0.5


# -- look-ahead -------------------------------------------------------------------------------------


@pytest.mark.parametrize("selection", ["original", "kbest"])
def test_frames_of_phone_i_are_final_once_phone_i_plus_2_is_known(db, selection):
    gen = G.Generator(db, selection=selection)
    timing = _speech(3, seed=2)
    lo = _lo(timing)
    s = MotionStream(gen, fps=300.0)
    for n, p in enumerate(timing, start=1):
        s._push_one(*p)
        s._s.take()
        complete = max(0, n - LOOKAHEAD_PHONES)  # phones 0 .. n-3 are final
        assert s._s.frames_final == (lo[complete] if complete else 0)


def test_dp_frames_wait_at_most_the_lag(db):
    gen = G.Generator(db, selection="dp", cap=7)
    timing = _speech(3, seed=2)
    lo = _lo(timing)
    lag = 4
    s = MotionStream(gen, fps=300.0, dp_lag=lag)
    for n, p in enumerate(timing, start=1):
        s._push_one(*p)
        done = s._s.frames_final
        assert done <= (lo[n - LOOKAHEAD_PHONES] if n > LOOKAHEAD_PHONES else 0)
        # a segment covers at most 3 phones and a unit makes at most 6 segments (all monophones),
        # so `lag` open segments span fewer than lag + 3 phones
        if n > lag + 6:
            assert done >= lo[n - LOOKAHEAD_PHONES - lag - 3]


def test_first_frames_come_before_the_last_phone(db):
    gen = G.Generator(db)
    timing = _speech(2, seed=9)
    s = MotionStream(gen, fps=25.0)
    first = next(i for i, p in enumerate(timing) if len(s.push(*p)))
    assert first <= len(timing) // 2
    assert s.frames_out > 0 and not s.finished
    # what was delivered early is what the offline generator makes
    ref = gen.generate(timing).at_fps(25.0)
    s2 = MotionStream(gen, fps=25.0)
    early = np.concatenate([s2.push(*p).frames for p in timing[: first + 1]])
    np.testing.assert_allclose(early, ref[: len(early)], rtol=1e-5, atol=1e-5)


# -- memory --------------------------------------------------------------------------------------


def test_a_long_stream_holds_bounded_state(db):
    gen = G.Generator(db, selection="dp", cap=7)
    timing = _speech(120, seed=1, odd=False)  # ~2,400 phones, ~4 minutes
    ref = gen.generate(timing).at_fps(25.0)
    s = MotionStream(gen, fps=25.0)
    out, peak = [], {"segments": 0, "frames_open": 0, "frames_buffered": 0}
    for p in timing:
        out.append(s.push(*p).frames)
        peak = {k: max(v, s.held()[k]) for k, v in peak.items()}
    out.append(s.finish().frames)
    np.testing.assert_allclose(np.concatenate(out), ref, rtol=1e-5, atol=1e-5)
    assert len(timing) > 2000
    assert peak["segments"] < 400  # trimmed at 256 decided segments
    assert peak["frames_open"] < 12000  # trimmed at 8192 final frames (of ~70,000)
    assert peak["frames_buffered"] < 100  # 300 Hz rows kept for the output spline


def test_sentences_are_made_one_at_a_time(db):
    made = []

    class Utt:
        def __init__(self, i):
            timing = _speech(1, seed=i, odd=False)
            self.motion = G.Generator(db).generate(timing)
            self.duration = self.motion.end

    def utterances():
        for i in range(5):
            made.append(i)
            yield Utt(i)

    parts = stream_utterances(utterances(), fps=25.0)
    first = next(parts)
    assert made == [0] and first.index == 0 and first.offset_s == 0.0
    ref = weakref.ref(first.utterance)
    offset = first.utterance.duration
    del first
    second = next(parts)
    gc.collect()
    assert made == [0, 1] and ref() is None  # the first sentence is gone
    assert second.offset_s == pytest.approx(offset)
    assert second.frames.shape == (second.utterance.motion.n_frames(25.0), 6)


def test_talking_head_stream_is_lazy(db):
    from thinkhead_native.head import TalkingHead
    from thinkhead_native.speech.timing import PhoneTiming
    from thinkhead_native.speech.tts import Speech

    asked = []

    class SentenceTTS:  # stands in for Festival: one Speech per sentence, lazily
        def synthesize_sentences(self, text):
            for i, sentence in enumerate(text.split(". ")):
                asked.append(sentence)
                timing = PhoneTiming(_speech(1, seed=i, odd=False))
                yield Speech(np.zeros(int(round(timing.end * 16000)), np.int16), 16000, timing, sentence)

    with TalkingHead(db) as head:
        head._tts = SentenceTTS()
        parts = head.stream("one. two. three", fps=25.0, points=True)
        first = next(parts)
        assert asked == ["one"]
        assert first.frames.shape[1:] == (6, 3)
        rest = list(parts)
        assert [p.index for p in rest] == [1, 2] and len(asked) == 3
        np.testing.assert_allclose(rest[0].frames, rest[0].utterance.motion.points(25.0))
        live = head.motion_stream(fps=25.0)
        assert isinstance(live, MotionStream) and live.generator is head.generator
        assert live.options == head.generator.options
        assert head.motion_stream(dp_lag=3).options == head.generator.options.replace(dp_lag=3)
        head._tts = None


# -- bad input -------------------------------------------------------------------------------------


def test_bad_input_raises_input_error(db):
    gen = G.Generator(db)
    with pytest.raises(InputError, match="smooth"):
        MotionStream(G.Generator(db, smooth_hz=12.0))
    with pytest.raises(InputError, match="smooth"):
        MotionStream(gen, options=gen.options.replace(smooth_hz=12.0))
    with pytest.raises(InputError, match="GeneratorOptions.dp_lag must be >= 0, got -1"):
        MotionStream(gen, dp_lag=-1)
    with pytest.raises(InputError, match="options must be a GeneratorOptions"):
        MotionStream(gen, options="dp")
    with pytest.raises(InputError, match="fps"):
        MotionStream(gen, fps=0)
    with pytest.raises(InputError, match="Generator or a TalkingHead"):
        MotionStream(object())
    s = MotionStream(gen)
    with pytest.raises(InputError, match="empty"):
        s.finish()
    with pytest.raises(InputError, match="before time 0"):
        s.push("SIL", -0.1, 0.2)
    s.push("SIL", 0.0, 0.3)
    with pytest.raises(InputError, match="contiguous"):
        s.push("B", 0.35, 0.4)
    with pytest.raises(InputError, match="unknown phone"):
        s.push("QQ", 0.3, 0.4)
    with pytest.raises(InputError, match="not after its start"):
        s.push("B", 0.3, 0.3)
    with pytest.raises(InputError, match=r"phone 2 \(IH\).*contiguous"):
        s.push_timing([("B", 0.3, 0.37), ("IH", 0.5, 0.6)])
    assert s.n_phones == 1  # nothing of a refused push is kept
    s.push("b", 0.3, 0.37)  # aliases are canonicalised
    s.finish()
    with pytest.raises(InputError, match="finished"):
        s.push("IH", 0.37, 0.45)
    assert s.n_phones == 2 and s._s.n_phones == 2 and s.finished


@pytest.mark.parametrize("selection,lag", [("original", 16), ("kbest", 16), ("dp", 0), ("dp", 16)])
@pytest.mark.parametrize("mode", [1, 2])
@pytest.mark.parametrize("max_level", [1, 2])
def test_300hz_frames_equal_the_offline_generator_with_joins(db, selection, lag, mode, max_level):
    # The joins of spliced monophones need no phone beyond the unit: the same frames, bit for bit.
    gen = G.Generator(db, selection=selection, k=3, cap=7, max_level=max_level, join_mode=mode, join_s=0.05)
    timing = _speech(4, seed=11, t0=0.05)
    off = gen.generate(timing)
    base = G.Generator(db, selection=selection, k=3, cap=7, max_level=max_level, join_mode=0).generate(timing)
    assert not np.array_equal(off.pcs300, base.pcs300)
    s, frames = _stream_300hz(gen, timing, lag)
    np.testing.assert_array_equal(frames, off.pcs300)
