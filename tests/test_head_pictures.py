"""The head pictures command draws the whole head through the multi-mesh renderer."""

import numpy as np

from thinkhead_native.face.head.pictures import make_pictures
from thinkhead_native.face.render.renderer import BACKGROUND


def test_the_pictures_show_a_head_in_skin_colour_and_an_open_mouth(tmp_path):
    paths = make_pictures(tmp_path, 160, 120)
    assert sorted(p.name for p in paths) == [
        "head_front_closed.png",
        "head_front_open.png",
        "head_front_th.png",
        "head_front_vowel.png",
        "head_three_quarter_closed.png",
        "head_three_quarter_open.png",
        "head_three_quarter_vowel.png",
    ]
    from PIL import Image

    def load(name):
        return np.asarray(Image.open(tmp_path / name).convert("RGB")).astype(int)

    img = load("head_front_closed.png")
    assert img.shape == (120, 160, 3)
    background = np.all(img == BACKGROUND, axis=2)
    assert background[:, :10].all() and not background[40:80, 60:100].any()  # a head in the middle
    centre = img[55:65, 75:85].reshape(-1, 3)
    assert np.all(centre[:, 0] > centre[:, 2] + 30)  # skin: red over blue
    # The open vowel differs from the closed mouth below the nose, not above the eyes.
    vowel = load("head_front_vowel.png")
    assert np.abs(vowel[:40] - img[:40]).max() == 0
    assert np.abs(vowel[75:100, 65:95] - img[75:100, 65:95]).max() > 60
