import numpy as np
import pytest
from synth import GRIDLIKE, make_db

from thinkhead_native import phones
from thinkhead_native.errors import InputError
from thinkhead_native.motion import dbfile
from thinkhead_native.motion.database import MotionDatabase, segment_table


def test_segment_vectors_follow_the_original_definition():
    pid = np.array([0, 5, 6, 0], np.uint8)
    st = np.array([0.0, 0.5, 0.6, 0.8], np.float32)
    en = np.array([0.5, 0.6, 0.8, 1.2], np.float32)
    lev, first, vec = segment_table(pid, st, en, np.array([0, 4]))
    assert list(np.bincount(lev)[1:]) == [4, 3, 2]
    tri = vec[(lev == 3) & (first == 1)][0]
    np.testing.assert_allclose(tri, [0.1, 0.3, 0.7], atol=1e-6)  # onsets of 2nd, 3rd; duration
    di = vec[(lev == 2) & (first == 0)][0]
    np.testing.assert_allclose(di, [0.5, 0.6, 0.0], atol=1e-6)
    mono = vec[(lev == 1) & (first == 3)][0]
    np.testing.assert_allclose(mono, [0.4, 0, 0], atol=1e-6)


def test_save_load_round_trip(tmp_path):
    db = make_db(GRIDLIKE, with_texture=True)
    path = tmp_path / "x.thdb"
    db.save(path)
    back = MotionDatabase.load(path)
    for k in ("mean", "basis", "pcs_src", "phone_id", "seg_vector", "texture", "uv"):
        np.testing.assert_array_equal(getattr(back, k), getattr(db, k))
    np.testing.assert_array_equal(back.pcs, db.pcs)
    assert back.sentence_ids == db.sentence_ids
    assert back.level_counts() == db.level_counts()
    s = back.summary()
    assert s["sentences"] == 3 and "SIL" in s["phones_covered"]


def test_upsampled_motion_passes_through_the_tracked_frames():
    db = make_db(GRIDLIKE)
    a, b = db.offsets[0], db.offsets[1]
    np.testing.assert_allclose(db.pcs[a:b:12], db.pcs_src[: db.src_offsets[1]], atol=1e-5)


def test_phone_frames_lie_inside_their_sentence():
    db = make_db(GRIDLIKE)
    start, end = db.phone_frames()
    sent = db.phone_sentence()
    assert (start >= db.offsets[sent]).all() and (end <= db.offsets[sent + 1]).all()
    assert (end > start).all()


@pytest.fixture
def saved(tmp_path):
    path = tmp_path / "db.thdb"
    make_db(GRIDLIKE).save(path)
    return path


def test_truncated_file_is_refused(saved):
    data = saved.read_bytes()
    saved.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="truncated"):
        MotionDatabase.load(saved)


def test_flipped_byte_is_refused(saved):
    data = bytearray(saved.read_bytes())
    data[len(data) // 2] ^= 0x40
    saved.write_bytes(bytes(data))
    with pytest.raises(InputError, match="checksum"):
        MotionDatabase.load(saved)


def test_wrong_version_is_refused(saved):
    data = bytearray(saved.read_bytes())
    data[len(dbfile.MAGIC)] = 99
    saved.write_bytes(bytes(data))
    with pytest.raises(InputError, match="version 99"):
        MotionDatabase.load(saved)


def test_foreign_file_is_refused(tmp_path):
    p = tmp_path / "x.thdb"
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 100)
    with pytest.raises(InputError, match="not a thinkhead motion database"):
        MotionDatabase.load(p)
    with pytest.raises(InputError, match="no such database"):
        MotionDatabase.load(tmp_path / "missing.thdb")


def test_inconsistent_arrays_are_refused(tmp_path):
    db = make_db(GRIDLIKE)
    db.phone_offsets = db.phone_offsets.copy()
    db.phone_offsets[-1] += 1
    p = tmp_path / "bad.thdb"
    db.save(p)
    with pytest.raises(InputError, match="inconsistent database"):
        MotionDatabase.load(p)


def test_interrupted_save_leaves_old_file(saved, monkeypatch):
    before = saved.read_bytes()
    calls = []

    def crc_then_fail(data, crc=0):
        calls.append(1)
        if len(calls) > 2:
            raise KeyboardInterrupt  # as if the user pressed ^C half-way through the write
        return 0

    monkeypatch.setattr(dbfile.zlib, "crc32", crc_then_fail)
    with pytest.raises(KeyboardInterrupt):
        make_db(GRIDLIKE).save(saved)
    assert saved.read_bytes() == before
    assert [p.name for p in saved.parent.iterdir()] == [saved.name]


def test_points_and_project_are_inverse():
    db = make_db(GRIDLIKE)
    pcs = db.pcs[:50]
    np.testing.assert_allclose(db.project(db.points(pcs)), pcs, atol=1e-4)
    assert phones.PHONES[0] == "SIL"


def test_rest_points_are_the_face_of_the_silences():
    db = make_db(GRIDLIKE)
    start, end = db.phone_frames()
    sil = db.phone_id == phones.PHONE_ID[phones.SIL]
    rows = np.concatenate(
        [db.pcs[a + (b - a) // 3 : b - (b - a) // 3] for a, b in zip(start[sil], end[sil]) if b - a >= 3]
    )
    want = db.mean.reshape(-1, 3) + (rows.mean(0) @ db.basis).reshape(-1, 3)
    rest = db.rest_points()
    assert rest.shape == (db.n_points, 3)
    np.testing.assert_allclose(rest, want, atol=1e-4)
    assert np.abs(rest - db.mean.reshape(-1, 3)).max() > 1e-3  # not just the mean face


def test_the_300hz_motion_is_kept_in_the_cache_and_a_damaged_entry_made_again(tmp_path, monkeypatch):
    from thinkhead_native import cache
    from thinkhead_native.motion.database import UPSAMPLED_VERSION

    monkeypatch.setenv("THINKHEAD_CACHE", str(tmp_path / "cache"))
    first = MotionDatabase.load()
    entry = cache.cache_file(
        "motion300", first.path, cache.cache_key(first.path, UPSAMPLED_VERSION, first.rate), ".npy"
    )
    assert entry.is_file()
    mapped = MotionDatabase.load()
    assert type(mapped.pcs) is np.ndarray and not mapped.pcs.flags.writeable  # the mapped file
    np.testing.assert_array_equal(mapped.pcs, first.pcs)
    fresh = MotionDatabase.load()
    fresh.upsample()
    np.testing.assert_array_equal(mapped.pcs, fresh.pcs)
    entry.write_bytes(b"damaged")
    again = MotionDatabase.load()
    np.testing.assert_array_equal(again.pcs, first.pcs)
    assert np.load(entry).shape == first.pcs.shape  # made again
