"""TalkingHead.prepare: the TTS starts in the background while the renderer is set up."""

import shutil

import pytest

from thinkhead_native.errors import ToolError
from thinkhead_native.head import TalkingHead
from thinkhead_native.speech import tts

needs_festival = pytest.mark.skipif(shutil.which("festival") is None, reason="festival is not installed")


@pytest.mark.festival
@needs_festival
def test_prepare_starts_festival_and_the_renderer_then_say_uses_them(tmp_path):
    with TalkingHead() as head:
        head.prepare("mask", (160, 120))
        assert ("head", (160, 120), None) not in head._renderers and len(head._renderers) == 1
        utt = head.say("Bin blue at f two now.")
        assert head.tts.starts == 1 and utt.seconds["tts"] > 0
        head.write_video(utt, tmp_path / "a.mp4", size=(160, 120), face="mask")
        assert (tmp_path / "a.mp4").stat().st_size > 0
        assert {"render", "encode"} <= set(utt.seconds)


@pytest.mark.festival
@needs_festival
def test_a_tts_start_that_fails_is_raised_at_first_use_and_close_is_clean(monkeypatch):
    monkeypatch.setitem(tts.FESTIVAL_VOICES, "nope", ("voice_not_there_diphone", "festvox-nope"))
    head = TalkingHead(voice="nope")
    head.prepare(None)
    with pytest.raises(ToolError, match="festvox-nope"):
        head.say("Hello.")
    head.close()
    started = TalkingHead()
    started.prepare(None)
    started.close()  # never used: the started process is closed too


@pytest.mark.festival
@needs_festival
def test_the_ffmpeg_started_ahead_is_used_and_the_next_one_started(tmp_path):
    with TalkingHead() as head:
        head.prepare("mask", (160, 120))
        first = head._encoder
        assert first is not None and first.alive  # started by prepare, for the first video
        utt = head.say("Bin blue at f two now.")
        head.write_video(utt, tmp_path / "a.mp4", size=(160, 120), face="mask")
        assert not first.alive and not first.output.parent.exists()  # it wrote a.mp4
        second = head._encoder
        assert second is not None and second.alive and second is not first  # for the next one
        head.encoder_ahead = False
        head.write_video(utt, tmp_path / "b.mp4", size=(160, 120), face="mask", encoding="small")
        assert not second.alive and head._encoder is None  # other settings: replaced, none after
        head.encoder_ahead = True
        head.write_video(utt, tmp_path / "c.mp4", size=(160, 120), face="mask")
        third = head._encoder
        assert third is not None and third.alive
    assert not third.alive and not third.output.parent.exists()  # close() stopped it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mp4", "b.mp4", "c.mp4"]
    assert all((tmp_path / n).stat().st_size > 0 for n in ("a.mp4", "b.mp4", "c.mp4"))
