"""The head's looks in pixels: the lower teeth's inner side in the mouth's shade, the brows as hairs."""

import importlib

import numpy as np
import pytest
from conftest import render_with_hidden

from thinkhead_native.face.head.renderer import CAVITY_COLOR, HeadRenderer

# The package's `build_asset` name is its function; the module holds the brows' centre line.
build = importlib.import_module("thinkhead_native.face.head.build_asset")

W, H = 640, 480
LUMA = np.array([0.299, 0.587, 0.114])


def _view_depth(renderer, points):
    p = np.c_[np.asarray(points, np.float64), np.ones(len(points))]
    return -(p @ renderer.view.T)[:, 2]


def lower_teeth_sides(renderer, head, vertices):
    """(luma of the lower teeth's seen pixels on their inner side, on their outer side's crown, the
    frame) for head `vertices`. A pixel is the lower teeth's where hiding them changes it; its side
    is that of the nearest lower-teeth triangle under it, by the triangle's normal against the
    arch's outward direction (the rest shape's: inner < -0.3 < outer); the crown is the outer
    side's triangles within 8 mm of the biting edge (the helper's top within 12 mm across),
    not the gum below."""
    img = renderer.render(vertices).copy()
    seen = np.any(img != render_with_hidden(renderer, "teeth_lower", vertices), axis=2)
    p = head.part("teeth_lower")
    tri = head.triangles[p.triangle_slice] - p.vertex_start
    rest = head.vertices[p.vertex_slice].astype(np.float64)
    c = rest[tri]
    normal = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    centre = c.mean(1)
    outward = np.c_[centre[:, 0], np.zeros(len(c)), centre[:, 2] - rest[:, 2].min()]
    side = (normal * outward).sum(1) / np.linalg.norm(normal, axis=1) / np.linalg.norm(outward, axis=1)
    now = renderer.parts(vertices)["teeth_lower"].astype(np.float64)
    xy, depth = renderer.project(now)[tri], _view_depth(renderer, now)[tri]
    ys, xs = np.nonzero(seen)
    q = np.stack([xs + 0.5, ys + 0.5], axis=1)
    a, b, d = xy[:, 0], xy[:, 1], xy[:, 2]
    det = (b[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1]) - (d[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = ((q[:, None, 0] - a[:, 0]) * (d[:, 1] - a[:, 1]) - (d[:, 0] - a[:, 0]) * (q[:, None, 1] - a[:, 1])) / det
        v = ((b[:, 0] - a[:, 0]) * (q[:, None, 1] - a[:, 1]) - (q[:, None, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        z = (1 - u - v) * depth[:, 0] + u * depth[:, 1] + v * depth[:, 2]
    inside = (u >= 0) & (v >= 0) & (u + v <= 1)
    z = np.where(inside, z, np.inf)
    hit = inside.any(1)
    front = np.argmin(z, axis=1)
    luma = img[ys, xs].astype(np.float64) @ LUMA
    inner = hit & (side[front] < -0.3)
    near = np.linalg.norm(centre[:, None, [0, 2]] - rest[None, :, [0, 2]], axis=2) < 12.0
    crown = centre[:, 1] > np.where(near, rest[None, :, 1], -np.inf).max(axis=1) - 8.0
    outer = hit & (side[front] > 0.3) & crown[front]
    return luma[inner], luma[outer], img


def test_the_lower_teeth_inner_side_is_in_the_mouths_shade_and_their_front_bright(renderer, head):
    """MakeHuman's lower teeth lit flat showed their inner side as a pale arch in the three-quarter
    view of an open mouth, as bright as the incisors' front. It must lie nearer the dark cavity
    than the lit front, which stays white."""
    opened = head.deform({"jawOpen": 0.7})
    try:
        renderer.set_view(35.0)
        inner, _, img = lower_teeth_sides(renderer, head, opened)
        renderer.set_view(0.0)
        _, outer, _ = lower_teeth_sides(renderer, head, opened)
    finally:
        renderer.set_view(0.0)
    assert len(inner) > 150 and len(outer) > 150, (len(inner), len(outer))
    cavity = 255 * float(np.asarray(CAVITY_COLOR) @ LUMA)  # unlit: its colour as drawn
    front = float(np.median(outer))
    assert front > 150, front  # the incisors' front: white teeth (175 lit flat, 165 with the shade)
    # The inner side's mean lies 0.24 of the way from the cavity to the front; lit flat, 0.92.
    assert float(inner.mean()) < cavity + 0.5 * (front - cavity), (float(inner.mean()), cavity, front)


def _on_skin(head, xy):
    """The frontmost skin points at head-frame (x, y) mm points (K, 2): (K, 3)."""
    c = head.vertices[head.triangles[head.part("skin").triangle_slice]].astype(np.float64)
    a, b, d = c[:, 0, :2], c[:, 1, :2], c[:, 2, :2]
    det = (b[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1]) - (d[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    out = []
    for x, y in xy:
        with np.errstate(divide="ignore", invalid="ignore"):
            u = ((x - a[:, 0]) * (d[:, 1] - a[:, 1]) - (d[:, 0] - a[:, 0]) * (y - a[:, 1])) / det
            v = ((b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (x - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
            z = (1 - u - v) * c[:, 0, 2] + u * c[:, 1, 2] + v * c[:, 2, 2]
            out.append([x, y, z[(u >= 0) & (v >= 0) & (u + v <= 1)].max()])
    return np.asarray(out)


def _bilinear(img, xy):
    x, y = xy[:, 0] - 0.5, xy[:, 1] - 0.5  # pixel centres at half-integers
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    return (
        img[y0, x0] * (1 - fx) * (1 - fy)
        + img[y0, x0 + 1] * fx * (1 - fy)
        + img[y0 + 1, x0] * (1 - fx) * fy
        + img[y0 + 1, x0 + 1] * fx * fy
    )


def brow_structure(renderer, head, side):
    """The brow's fine structure in the front view at rest: (the RMS of the luma's high-pass
    along lines inside the brow, the same along a line over the forehead above it, the strokes'
    mean direction and its coherence in the brow's inner and outer fifths). The lines run along
    the brow's centre line (BROW_LINE) at 0, +-0.4 of its half height, sampled every 0.25 mm; the
    high-pass is the luma less its running mean over 3 mm. A flat brow is smooth along them; hairs
    cross them. Direction: of the structure tensor of the luma's gradients at the inner fifth's
    (outer fifth's) samples, a quarter turn from the gradients', degrees from the head's side,
    up positive."""
    img = renderer.render(head.vertices).astype(np.float64) @ LUMA
    eye = np.asarray(head.joints[f"eye_{side}"], np.float64)
    t, line, half = build._brow_line(eye)
    tangent = np.gradient(line, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    normal *= np.sign(normal[:, 1:2])
    frac = t / t[-1]
    gy, gx = np.gradient(img)

    def along(offset_mm):
        px = renderer.project(_on_skin(head, line + offset_mm[:, None] * normal))
        return _bilinear(img, px), px

    def highpass(profile):
        k = 12  # 3 mm of 0.25 mm steps
        mean = np.convolve(profile, np.ones(k) / k, mode="same")
        return (profile - mean)[k:-k]

    hp, pts = [], []
    for s in (-0.4, 0.0, 0.4):
        profile, px = along(s * half)
        hp.append(highpass(profile))
        pts.append(px)
    above, _ = along(half + 8.0)
    pts = np.concatenate(pts)
    fr = np.tile(frac, 3)

    def direction(p):
        q = np.round(p - 0.5).astype(int)
        ex, ey = gx[q[:, 1], q[:, 0]], gy[q[:, 1], q[:, 0]]
        jxx, jyy, jxy = (ex**2).sum(), (ey**2).sum(), (ex * ey).sum()
        grad = 0.5 * np.degrees(np.arctan2(2 * jxy, jxx - jyy))  # image axes, y down
        stroke = -(grad + 90.0)  # y up
        a = stroke if side == "left" else 180.0 - stroke  # from the head's side
        return float((a + 90.0) % 180.0 - 90.0), float(np.hypot(jxx - jyy, 2 * jxy) / (jxx + jyy))

    rms = float(np.sqrt(np.mean(np.concatenate(hp) ** 2)))
    return rms, float(np.sqrt(np.mean(highpass(above) ** 2))), direction(pts[fr < 0.2]), direction(pts[fr > 0.8])


@pytest.fixture(scope="module")
def big_renderer(head):
    """Twice the video's size, bilinear: the brow's texels (0.5 mm) about a pixel."""
    with HeadRenderer(head, 2 * W, 2 * H, nearest_texture=False) as r:
        yield r


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_brows_are_hair_strokes_up_at_the_inner_end_and_sideways_at_the_tail(big_renderer, head, side):
    """A flat brow is smooth along its length; hair strokes cross it, many thin dark lines, laid
    up and out at the inner end and sideways or down at the tail. Measured at 1280 x 960: the flat
    brow's high-pass 1.5-1.8 grey levels (the forehead's 0.8-1.0), its inner end's direction 9
    degrees (its edges', along the brow), its tail's -22; the hairs' 3.4-4.2, 54-74 and -28 to -30."""
    brow, forehead, (inner_angle, inner_coh), (outer_angle, outer_coh) = brow_structure(big_renderer, head, side)
    assert brow > 2.5 and brow > 2.5 * forehead, (brow, forehead)
    assert inner_angle > 30.0 and inner_coh > 0.2, (inner_angle, inner_coh)
    assert -60.0 < outer_angle < 5.0 and outer_coh > 0.2, (outer_angle, outer_coh)
    assert inner_angle - outer_angle > 50.0, (inner_angle, outer_angle)
