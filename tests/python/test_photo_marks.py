"""Landmarks placed by hand (issue 12), the bpy-free half: the map between an image empty's plane
and pixels, the mean-face start, and landmark files written so that they read back exactly."""
import json

import numpy as np
import pytest

from facetensor.data.ict import load_ict
from facetensor.errors import InputError
from facetensor.io.landmarks import read_image_landmarks, write_image_landmarks
from facetensor.reconstruct import PhotoModel
from facetensor.reconstruct.marks import (
    ImagePlane,
    landmark_group,
    marker_name,
    mean_face_landmarks,
)

from ..data_paths import shared_data


def test_names_carry_the_index_and_the_group():
    assert marker_name(0) == "00_jaw" and marker_name(30) == "30_nose" and marker_name(67) == "67_mouth"
    assert landmark_group(17) == "left_eyebrow" and landmark_group(42) == "right_eye"


def test_the_plane_is_the_drawn_image_with_y_up_from_the_bottom():
    plane = ImagePlane(800, 400, display_size=2.0)  # wider than high: 2 x 1, centred
    assert np.allclose(plane.extent(), [2.0, 1.0])
    corners = plane.to_pixels([[-1.0, 0.5], [1.0, -0.5], [0.0, 0.0]])
    assert np.allclose(corners, [[0, 0], [800, 400], [400, 200]])  # top-left, bottom-right, centre
    moved = ImagePlane(800, 400, display_size=2.0, offset=(0.0, -1.0))  # lower-left corner at (0, -1)
    assert np.allclose(moved.to_pixels([[0.0, -1.0], [2.0, 0.0]]), [[0, 400], [800, 0]])
    tall = ImagePlane(300, 600, display_size=3.0, pixel_aspect=(4.0, 1.0))  # pixels 4 times wider than high
    assert np.allclose(tall.extent(), [3.0, 1.5])  # 1200 x 600 as drawn


def test_to_plane_inverts_to_pixels():
    rng = np.random.default_rng(3)
    plane = ImagePlane(817, 1024, display_size=1.7, offset=(-0.2, -0.9), pixel_aspect=(1.0, 1.3))
    pixels = rng.uniform(0, 800, (50, 2))
    assert np.allclose(plane.to_pixels(plane.to_plane(pixels)), pixels, atol=1e-9, rtol=0)
    with pytest.raises(InputError, match="positive"):
        ImagePlane(0, 10)


def test_mean_face_starts_centred_inside_the_photo(ict_path):
    model = PhotoModel(load_ict(ict_path))
    for size in ((817, 1024), (1920, 1080), (150, 225)):
        pts = mean_face_landmarks(model, size)
        assert pts.shape == (68, 2) and np.isfinite(pts).all()
        span = pts.max(0) - pts.min(0)
        assert np.allclose((pts.max(0) + pts.min(0)) / 2, np.array(size) / 2)
        assert np.isclose(span[0] / size[0], 0.6) or np.isclose(span[1] / size[1], 0.5)
        assert pts[8, 1] > pts[30, 1] > pts[27, 1]  # chin below the nose tip below its root: y down
        assert pts[36, 0] < pts[45, 0]  # iBUG 36 (the subject's right eye) on the image's left


def test_written_landmarks_read_back_exactly(tmp_path):
    pts = read_image_landmarks(str(shared_data() / "photos" / "einstein.pts")) + np.pi * 1e-7
    write_image_landmarks(tmp_path / "a.pts", pts)
    assert np.array_equal(read_image_landmarks(str(tmp_path / "a.pts")), pts)
    pts[8] = np.nan
    write_image_landmarks(tmp_path / "a.json", pts)
    back = read_image_landmarks(str(tmp_path / "a.json"))
    assert np.isnan(back[8]).all() and np.array_equal(np.delete(back, 8, 0), np.delete(pts, 8, 0))
    assert json.loads((tmp_path / "a.json").read_text())[8] is None


def test_a_pts_file_with_missing_points_is_refused_and_nothing_written(tmp_path):
    pts = np.zeros((68, 2))
    pts[3] = np.nan
    with pytest.raises(InputError, match=r"b\.pts: 1 of 68 landmarks are missing.*\.json"):
        write_image_landmarks(tmp_path / "b.pts", pts)
    with pytest.raises(InputError, match="shape"):
        write_image_landmarks(tmp_path / "b.json", pts[:60])
    with pytest.raises(InputError, match=r"\.pts .* or \.json"):
        write_image_landmarks(tmp_path / "b.csv", np.zeros((68, 2)))
    assert list(tmp_path.iterdir()) == []
