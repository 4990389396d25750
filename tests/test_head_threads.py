"""One TalkingHead shared by several threads, and its temporary files over many utterances."""

from __future__ import annotations

import gc
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from thinkhead_native import TalkingHead

pytestmark = pytest.mark.festival

TEXTS = ["Bin blue at f two now.", "Place red by g nine soon.", "Lay white with k one again.", "Set green in m zero."]
FPS, SIZE = 10.0, (64, 48)


def _work(head, text, face):
    utt = head.say(text)
    frames = np.stack([f.copy() for f in head.frames(utt, fps=FPS, size=SIZE, face=face)])
    return utt.samples.copy(), utt.motion.at_fps(FPS).copy(), frames


@pytest.mark.parametrize("face", ["mask", "head"])
def test_threads_sharing_one_head_get_what_a_serial_run_gets(face, tmp_path):
    with TalkingHead() as head:
        serial = [_work(head, t, face) for t in TEXTS]
        jobs = [TEXTS[i % len(TEXTS)] for i in range(12)]
        with ThreadPoolExecutor(max_workers=4) as pool:
            threaded = list(pool.map(lambda t: _work(head, t, face), jobs))
        videos = []

        def write(i):  # whole videos too, from four threads at once
            utt = head.say(TEXTS[i])
            videos.append(head.write_video(utt, tmp_path / f"v{i}.mp4", fps=FPS, size=SIZE, face=face))

        threads = [threading.Thread(target=write, args=(i,)) for i in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    for i, (samples, pcs, frames) in enumerate(threaded):
        want = serial[i % len(TEXTS)]
        np.testing.assert_array_equal(samples, want[0])
        np.testing.assert_array_equal(pcs, want[1])
        np.testing.assert_array_equal(frames, want[2])
    assert sorted(p.name for p in videos) == [f"v{i}.mp4" for i in range(4)]
    assert all(p.stat().st_size > 0 for p in videos)


def test_temporary_files_stay_bounded_and_go_on_close():
    head = TalkingHead()
    folder = Path(head._tmp.name)
    kept = head.say("Bin blue.")
    for _ in range(30):
        head.say("Bin blue.")  # dropped at once, as a long-running agent drops its utterances
        gc.collect()
        assert len(list(folder.iterdir())) <= 2
    assert kept.wav_path.is_file()  # a live utterance keeps its sound
    del kept
    gc.collect()
    assert list(folder.iterdir()) == []
    head.close()
    assert not folder.exists()
