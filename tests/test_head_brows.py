"""The eyebrows painted into the head's skin texture: there, on both sides, and moving with the brows."""

import numpy as np
import pytest

from thinkhead_native.face.head.build_asset import BROW_LINE

W, H = 640, 480


def _on_skin(head, x, y):
    """The frontmost skin point at (x, y) mm: where the line of sight along z meets the skin."""
    c = head.vertices[head.triangles[head.part("skin").triangle_slice]].astype(np.float64)  # (T, 3, 3)
    a, b, d = c[:, 0, :2], c[:, 1, :2], c[:, 2, :2]
    det = (b[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1]) - (d[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = ((x - a[:, 0]) * (d[:, 1] - a[:, 1]) - (d[:, 0] - a[:, 0]) * (y - a[:, 1])) / det
        v = ((b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (x - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        hit = (u >= 0) & (v >= 0) & (u + v <= 1)
        z = (1 - u - v) * c[:, 0, 2] + u * c[:, 1, 2] + v * c[:, 2, 2]
    return np.array([x, y, z[hit].max()])


def _brow_point(head, side, along):
    """The brow's centre line `along` mm from its eye's centre toward the side (BROW_LINE)."""
    ctrl = np.asarray(BROW_LINE)
    eye = head.joints[f"eye_{side}"]
    sign = 1.0 if side == "left" else -1.0
    dy = np.interp(along, ctrl[:, 0], ctrl[:, 1])
    return _on_skin(head, eye[0] + sign * along, eye[1] + dy)


def _luma(img, xy, r=1):
    x, y = (int(round(c)) for c in xy)
    return float((img[y - r : y + r + 1, x - r : x + r + 1].astype(np.float64) @ [0.299, 0.587, 0.114]).mean())


def _band_row(img, xy, reach=25):
    """The row of the dark band's centre in the image column through `xy` (three columns wide)."""
    x, y = (int(round(c)) for c in xy)
    col = img[y - reach : y + reach + 1, x - 1 : x + 2].astype(np.float64) @ [0.299, 0.587, 0.114]
    col = col.mean(axis=1)
    dark = np.clip(np.median(col) - col, 0, None)
    dark[dark < 0.5 * dark.max()] = 0  # the band, not the shading round it
    return y - reach + float((dark * np.arange(len(col))).sum() / dark.sum())


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_brows_are_darker_than_the_forehead_above_and_the_lid_below(renderer, head, side):
    img = renderer.render(head.vertices)
    for along in (-12.0, 0.0, 12.0):  # inner, middle and outer part
        p = _brow_point(head, side, along)
        brow = _luma(img, renderer.project([p])[0])
        above = _luma(img, renderer.project([_on_skin(head, p[0], p[1] + 12.0)])[0])
        assert brow < 0.6 * above, (along, brow, above)
        r, g, b = img[tuple(np.round(renderer.project([p])[0][::-1]).astype(int))].astype(int)
        assert r >= g >= b and r < 140  # dark brown, not the skin's pink
    # No brow on the forehead's middle, between the two.
    glabella = _on_skin(head, 0.0, head.joints["eye_left"][1] + 15.0)
    assert _luma(img, renderer.project([glabella])[0]) > 0.85 * above


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_brows_move_with_the_brow_shapes(renderer, head, side):
    rest = renderer.render(head.vertices).copy()
    raised = renderer.render(head.deform({"browInnerUp": 1.0})).copy()
    lowered = renderer.render(head.deform({f"browDown{side.title()}": 1.0})).copy()
    inner = renderer.project([_brow_point(head, side, -10.0)])[0]
    outer = renderer.project([_brow_point(head, side, 18.0)])[0]
    px_per_mm = abs(renderer.project([[0, 0, 120.0], [0, 10, 120.0]])[:, 1] @ [1, -1]) / 10
    # browInnerUp lifts the inner brow (its Face Unit: about 4 mm there) and leaves the tail.
    up = _band_row(rest, inner) - _band_row(raised, inner)
    assert up > 2.0 * px_per_mm, up / px_per_mm
    assert abs(_band_row(rest, outer) - _band_row(raised, outer)) < 0.4 * up
    # browDown pulls the brow down.
    assert _band_row(lowered, inner) - _band_row(rest, inner) > 1.5 * px_per_mm
