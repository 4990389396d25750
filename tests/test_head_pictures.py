"""The head pictures command draws a head through today's one-mesh renderer."""

import numpy as np

from thinkhead_native.face.head import load_head_asset
from thinkhead_native.face.head.pictures import atlas, make_pictures
from thinkhead_native.face.render.renderer import BACKGROUND


def test_the_atlas_keeps_the_skin_texture_and_maps_every_part_inside_it():
    head = load_head_asset()
    tex, uvs = atlas(head)
    h = head.texture.shape[0]
    np.testing.assert_array_equal(tex[:h], head.texture)
    assert uvs.shape == head.uvs.shape and uvs.min() >= 0 and uvs.max() <= 1
    teeth = head.part("teeth_upper").vertex_slice
    px = np.rint(uvs[teeth][0] * [tex.shape[1] - 1, tex.shape[0] - 1]).astype(int)
    np.testing.assert_array_equal(tex[px[1], px[0]], np.rint(np.asarray(head.materials["teeth"]["color"]) * 255))


def test_the_pictures_show_a_head_in_skin_colour(tmp_path):
    paths = make_pictures(tmp_path, 160, 120)
    assert sorted(p.name for p in paths) == ["head_front_closed.png", "head_front_jaw_open.png",
                                             "head_front_open.png",
                                             "head_three_quarter_closed.png", "head_three_quarter_open.png"]
    from PIL import Image

    img = np.asarray(Image.open(tmp_path / "head_front_closed.png").convert("RGB")).astype(int)
    assert img.shape == (120, 160, 3)
    background = np.all(img == BACKGROUND, axis=2)
    assert background[:, :10].all() and not background[40:80, 60:100].any()   # a head in the middle
    # Skin-coloured (red over blue) at the centre of the face.
    centre = img[55:65, 75:85].reshape(-1, 3)
    assert np.all(centre[:, 0] > centre[:, 2] + 30)
