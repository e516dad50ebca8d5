import numpy as np
import pytest

from drive.data import Letterbox, Resize, make_transform
from drive.data.transforms import LetterboxGeometry

DADA = (330, 792)  # DADA-2000-small frames
NET = (480, 640)  # DRIVE's network input


def test_letterbox_geometry_of_dada_frames():
    geometry = LetterboxGeometry.of(DADA, NET)
    assert geometry.content_size == (266, 640)
    assert geometry.offset == (107, 0)


def test_letterbox_frames_have_content_rows_107_to_372_and_black_elsewhere():
    frames = np.full((2, *DADA, 3), 200, np.uint8)
    out = Letterbox(NET).frames(frames)
    assert out.shape == (2, 480, 640, 3) and out.dtype == np.uint8
    assert (out[:, :107] == 0).all() and (out[:, 373:] == 0).all()
    assert (out[:, 107:373] == 200).all()


@pytest.mark.parametrize("point, expected", [
    ((396, 165), (320, 240)),
    ((792, 330), (639, 372)),
    ((1, 1), (1, 108)),
    ((0, 0), (0, 107)),  # the mapping itself; masking of "no fixation" happens in the reader
])
def test_letterbox_point_mapping_matches_the_reference(point, expected):
    out = Letterbox(NET).points(np.array([point], float), DADA)
    np.testing.assert_array_equal(out[0], expected)


def test_letterbox_tall_images_pad_left_and_right():
    geometry = LetterboxGeometry.of((100, 50), (40, 40))
    assert geometry.content_size == (40, 20) and geometry.offset == (0, 10)
    out = Letterbox((40, 40)).frames(np.full((1, 100, 50, 3), 9, np.uint8))
    assert (out[0, :, :10] == 0).all() and (out[0, :, 30:] == 0).all() and (out[0, :, 10:30] == 9).all()
    np.testing.assert_array_equal(Letterbox((40, 40)).points(np.array([[25.0, 50.0]]), (100, 50))[0], (20, 20))


def test_letterbox_maps_use_the_same_geometry_at_another_size():
    maps = np.ones((1, *DADA), np.float32)
    out = Letterbox(NET).maps(maps, (60, 80))
    rows = np.flatnonzero(out[0, :, 40] > 0.5)
    geometry = LetterboxGeometry.of(DADA, (60, 80))
    assert rows[0] == geometry.offset[0] and rows[-1] == geometry.offset[0] + geometry.content_size[0] - 1


def test_resize_scales_points_with_the_frames():
    out = Resize((50, 100)).points(np.array([[20.0, 10.0]]), (25, 40))
    np.testing.assert_allclose(out, [[50.0, 20.0]])
    assert Resize((50, 100)).frames(np.zeros((3, 25, 40, 3), np.uint8)).shape == (3, 50, 100, 3)


def test_make_transform_from_config():
    assert make_transform(None, None) is None and make_transform("none", [1, 2]) is None
    assert make_transform("letterbox", [480, 640]) == Letterbox((480, 640))
    assert make_transform("resize", (8, 9)) == Resize((8, 9))
    with pytest.raises(ValueError, match="unknown transform"):
        make_transform("crop", [8, 8])
    with pytest.raises(ValueError, match="needs size"):
        make_transform("resize", None)
