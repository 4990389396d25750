import numpy as np
import pytest

from thinkhead_native import facemesh
from thinkhead_native.build import capture
from thinkhead_native.build.capture import tracking
from thinkhead_native.errors import InputError

cv2 = pytest.importorskip("cv2")


@pytest.fixture(autouse=True)
def tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("THINKHEAD_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def random_rotation(rng, max_deg=20.0):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    ang = np.radians(rng.uniform(-max_deg, max_deg))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * k @ k


def synthetic_face(rng):
    """468 points (mm, y up) shaped roughly like a face: eye corners 90 mm apart."""
    pts = rng.normal(scale=30.0, size=(facemesh.N_POINTS, 3))
    pts[facemesh.EYE_OUTER_RIGHT] = (-45.0, 0.0, 0.0)
    pts[facemesh.EYE_OUTER_LEFT] = (45.0, 0.0, 0.0)
    return pts


def test_kabsch_recovers_rotation_and_translation(rng):
    src = rng.normal(size=(24, 3)) * 40
    rot = random_rotation(rng, 40)
    t = np.array([3.0, -7.0, 12.0])
    r2, t2 = capture.kabsch(src, src @ rot.T + t)
    np.testing.assert_allclose(r2, rot, atol=1e-10)
    np.testing.assert_allclose(t2, t, atol=1e-9)
    assert np.linalg.det(r2) == pytest.approx(1.0)


def test_rigid_remove_recovers_the_face_under_known_head_motion(rng):
    face = synthetic_face(rng)
    frames, truth = [], []
    for _ in range(10):
        local = face.copy()
        local[list(facemesh.LIPS)] += rng.normal(scale=3.0, size=(len(facemesh.LIPS), 3))  # speech
        rot, t = random_rotation(rng, 15), rng.normal(scale=20, size=3)
        frames.append(local @ rot.T + t)
        truth.append(local)
    ref = face[list(facemesh.STABLE)]
    out, rots, trans, res = capture.rigid_remove(np.array(frames), ref)
    np.testing.assert_allclose(out, np.array(truth), atol=1e-8)
    np.testing.assert_allclose(res, 0.0, atol=1e-8)


def to_pixels(points_mm, px_per_mm):
    """Face points (mm, y up, z toward viewer) -> MediaPipe-like pixels (y down, z away)."""
    p = points_mm * px_per_mm
    p[..., 1] *= -1
    p[..., 2] *= -1
    return (p + np.array([180.0, 144.0, 0.0])).astype(np.float32)


def test_motion_from_tracking_removes_head_motion_and_scales_to_mm(rng):
    face = synthetic_face(rng)
    f = 20
    frames = np.array([face @ random_rotation(rng, 10).T + rng.normal(scale=5, size=3) for _ in range(f)])
    tr = capture.Tracking("synthetic.mp4", 25.0, 360, 288, np.ones(f, bool), to_pixels(frames, 0.7))
    m = capture.motion_from_tracking(tr)
    assert m.ok and m.n_interpolated == 0 and m.valid.all()
    assert m.points.shape == (f, facemesh.N_POINTS, 3) and m.points.dtype == np.float32
    # every frame is the same face (head motion gone), at 90 mm biocular width
    np.testing.assert_allclose(m.points, np.broadcast_to(m.points[0], m.points.shape), atol=1e-3)
    eye = np.linalg.norm(m.points[:, facemesh.EYE_OUTER_LEFT] - m.points[:, facemesh.EYE_OUTER_RIGHT], axis=1)
    np.testing.assert_allclose(eye, facemesh.BIOCULAR_WIDTH_MM, rtol=1e-4)
    assert m.mm_per_px == pytest.approx(1 / 0.7, rel=1e-4)
    # face-local axes: the eye line is x (left eye corner at +x), origin at the stable centroid
    d = m.points[0, facemesh.EYE_OUTER_LEFT] - m.points[0, facemesh.EYE_OUTER_RIGHT]
    assert d[0] == pytest.approx(facemesh.BIOCULAR_WIDTH_MM, rel=1e-4)
    np.testing.assert_allclose(m.points[0, list(facemesh.STABLE)].mean(0), 0.0, atol=1e-3)


def test_one_reference_two_camera_distances(rng):
    """Sentences filmed at different distances come out the same size (one scale each)."""
    face = synthetic_face(rng)
    trs = [
        capture.Tracking(f"s{k}.mp4", 25.0, 360, 288, np.ones(8, bool), to_pixels(np.array([face] * 8), s))
        for k, s in enumerate((0.7, 0.8))
    ]
    ref = capture.speaker_reference(trs)
    a, b = (capture.motion_from_tracking(t, ref) for t in trs)
    np.testing.assert_allclose(a.points, b.points, atol=1e-3)


def test_fill_gaps_interpolates_short_interior_gaps():
    f = 12
    pts = np.zeros((f, 2, 3))
    pts[:, 0, 0] = np.arange(f, dtype=float)
    valid = np.ones(f, bool)
    valid[4:7] = False
    broken = pts.copy()
    broken[4:7] = np.nan
    out, n, reason = capture.fill_gaps(broken, valid, 25.0)
    assert reason is None and n == 3
    np.testing.assert_allclose(out, pts)


def test_fill_gaps_rejects_long_gap_and_speech_in_leading_gap():
    f = 30
    pts = np.ones((f, 2, 3))
    valid = np.ones(f, bool)
    valid[10:18] = False
    _, _, reason = capture.fill_gaps(pts, valid, 25.0)
    assert "gap of 8 frames" in reason and "frames 10-17" in reason
    valid = np.ones(f, bool)
    valid[:10] = False  # 0.40 s without a face
    out, n, reason = capture.fill_gaps(pts * np.arange(f)[:, None, None], valid, 25.0, speech=(0.5, 1.0))
    assert reason is None and n == 10
    np.testing.assert_allclose(out[:10], np.broadcast_to(out[10], out[:10].shape))
    _, _, reason = capture.fill_gaps(pts, valid, 25.0, speech=(0.3, 1.0))
    assert "no face in the first 10 frames" in reason and "first word starts at 0.30 s" in reason
    valid = np.ones(f, bool)
    valid[-3:] = False
    _, n, reason = capture.fill_gaps(pts, valid, 25.0, speech=(0.3, 1.0))
    assert reason is None and n == 3
    _, _, reason = capture.fill_gaps(pts, valid, 25.0, speech=(0.3, 1.15))
    assert "no face in the last 3 frames" in reason


def test_a_smeared_frame_is_detected_and_interpolated(rng):
    face = synthetic_face(rng)
    f = 25
    frames = np.array([face] * f)
    frames[:, list(facemesh.LIPS), 1] += np.sin(np.arange(f) / 3.0)[:, None] * 2  # smooth speech
    broken = frames.copy()
    broken[12, list(facemesh.LIPS)] += (0.0, 15.0, 0.0)  # a garbage mouth in one frame
    tr = capture.Tracking("s.mp4", 25.0, 360, 288, np.ones(f, bool), to_pixels(broken, 1.0))
    ref = capture.speaker_reference(
        [capture.Tracking("r.mp4", 25.0, 360, 288, np.ones(f, bool), to_pixels(frames, 1.0))]
    )
    m = capture.motion_from_tracking(tr, ref)
    assert m.ok and not m.valid[12] and m.valid.sum() == f - 1 and m.n_interpolated == 1
    clean = capture.motion_from_tracking(
        capture.Tracking("c.mp4", 25.0, 360, 288, np.ones(f, bool), to_pixels(frames, 1.0)), ref
    )
    assert clean.valid.all()
    lip = facemesh.LOWER_LIP_OUTER
    expect = 0.5 * (clean.points[11, lip] + clean.points[13, lip])
    np.testing.assert_allclose(m.points[12, lip], expect, atol=1e-3)


# ---- marker CSV


def test_load_marker_csv_with_and_without_header(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("time,x0,y0,z0,x1,y1,z1\n0.0,1,2,3,4,5,6\n0.01,1.5,2,3,4,5,6.5\n")
    t, pts = capture.load_marker_csv(p)
    np.testing.assert_allclose(t, [0.0, 0.01])
    assert pts.shape == (2, 2, 3) and pts.dtype == np.float32
    np.testing.assert_allclose(pts[1, 1], [4, 5, 6.5])
    p.write_text("# exported\n0.0,1,2,3\n\n0.5,4,5,6\n")
    t, pts = capture.load_marker_csv(p)
    assert pts.shape == (2, 1, 3) and t[1] == 0.5


@pytest.mark.parametrize(
    "text, line, what",
    [
        ("0.0,1,2,3\n0.1,1,2\n", 2, "3 columns; expected 4"),
        ("time,x0,y0,z0\n0.0,1,2,3\n0.1,1,abc,3\n", 3, "'abc' is not a number"),
        ("0.0,1,2,3\n0.2,1,2,3\n0.2,1,2,3\n", 3, "not after the previous"),
        ("0.0,1,2,3,4\n", 1, "expected time then x,y,z"),
        ("0.0,1,nan,3\n", 1, "non-finite"),
    ],
)
def test_load_marker_csv_bad_rows_name_file_and_line(tmp_path, text, line, what):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=f"bad.csv:{line}: .*{what}"):
        capture.load_marker_csv(p)


def test_load_marker_csv_empty(tmp_path):
    p = tmp_path / "e.csv"
    p.write_text("time,x0,y0,z0\n")
    with pytest.raises(InputError, match="no marker rows"):
        capture.load_marker_csv(p)


# ---- video


def grey_video(path, n=8):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, (64, 48))
    assert w.isOpened()
    for _ in range(n):
        w.write(np.full((48, 64, 3), 128, np.uint8))
    w.release()
    return path


def test_video_without_a_face_is_left_out_with_a_reason(tmp_path, tmp_cache):
    pytest.importorskip("mediapipe")
    v = grey_video(tmp_path / "grey.mp4")
    tr = capture.track_video(v)
    assert tr.n_frames == 8 and not tr.found.any() and np.isnan(tr.points).all()
    m = capture.motion_from_tracking(tr)
    assert not m.ok and "no face found in 8 of 8 frames" in m.left_out_reason
    assert len(list((tmp_cache / "capture").glob("grey-*.npz"))) == 1
    with pytest.raises(InputError, match="no sentence has a face"):
        capture.speaker_reference([tr])
    with pytest.raises(InputError, match="no face found in frame 2"):
        capture.texture_frame(v, 2)
    with pytest.raises(InputError, match="frame 20 does not exist"):
        capture.texture_frame(v, 20)


def test_tracking_cache_is_used(tmp_path, monkeypatch):
    v = tmp_path / "v.mp4"
    v.write_bytes(b"not really a video")
    tr = capture.Tracking(
        str(v), 25.0, 10, 10, np.array([True, False]), np.zeros((2, facemesh.N_POINTS, 3), np.float32)
    )
    monkeypatch.setattr(tracking, "track_uncached", lambda p: tr)
    capture.track_video(v)

    def boom(p):
        raise AssertionError("tracked again")

    monkeypatch.setattr(tracking, "track_uncached", boom)
    again = capture.track_video(v)
    np.testing.assert_array_equal(again.found, tr.found)
    assert again.fps == 25.0
    v.write_bytes(b"changed contents, other size")  # a changed file is tracked again
    with pytest.raises(AssertionError, match="tracked again"):
        capture.track_video(v)


def test_not_a_video_is_an_input_error(tmp_path):
    p = tmp_path / "x.mp4"
    p.write_text("hello")
    with pytest.raises(InputError, match="x.mp4"):
        capture.track_video(p, use_cache=False)
    with pytest.raises(InputError, match="no such video"):
        capture.track_video(tmp_path / "missing.mp4", use_cache=False)


@pytest.mark.corpus
def test_corpus_sentence_tracks_and_gives_a_texture(corpus_dir):
    pytest.importorskip("mediapipe")
    res = capture.track_corpus(corpus_dir, ["bbaf2n", "lgbf8n"], jobs=1, progress=False)
    m = res.motions["bbaf2n"]
    assert m.ok and m.n_frames == 75 and m.fps == pytest.approx(25.0)
    assert np.isfinite(m.points).all()
    assert np.nanmedian(m.residual_mm) < 1.5
    eye = np.linalg.norm(m.points[:, facemesh.EYE_OUTER_LEFT] - m.points[:, facemesh.EYE_OUTER_RIGHT], axis=1)
    assert abs(np.median(eye) - facemesh.BIOCULAR_WIDTH_MM) < 3
    # the nose tip is in front of (z) and below (y) the stable points' centroid
    assert m.points[:, facemesh.NOSE_TIP, 2].mean() > 10 and m.points[:, facemesh.NOSE_TIP, 1].mean() < -20
    # lgbf8n begins with 12 grey frames, but GRID's first word starts at 0.38 s: left out
    assert "lgbf8n" in res.left_out and "no face in the first 12 frames" in res.left_out["lgbf8n"]
    k = capture.pick_texture_frame(m)
    img, uv = capture.texture_frame(m.video, k)
    assert img.shape == (288, 360, 3) and img.dtype == np.uint8
    assert uv.shape == (facemesh.N_POINTS, 2) and (uv >= 0).all() and (uv <= 1).all()
    assert uv[facemesh.UPPER_LIP_INNER, 1] > uv[facemesh.NOSE_TIP, 1]  # mouth below the nose in the image
