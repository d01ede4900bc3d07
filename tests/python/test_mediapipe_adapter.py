"""The one mediapipe adapter: without mediapipe, its users raise MediapipeMissing, which callers catch
as an InputError (a user can fix it) or an ImportError (a missing package)."""
import importlib.util

import numpy as np
import pytest

from facetensor import mediapipe_adapter
from facetensor.errors import InputError, MediapipeMissing
from facetensor.reconstruct.detect import detect_landmarks
from facetensor.registration import dense_landmarks

pytestmark = pytest.mark.skipif(importlib.util.find_spec("mediapipe") is not None, reason="mediapipe is installed")


def test_missing_mediapipe_is_one_error_type_naming_the_requirement(tmp_path):
    with pytest.raises(MediapipeMissing, match=r"automatic landmarks need mediapipe, which is not installed: "
                                               r"pip install mediapipe==0\.10\.21 .*or give a landmark file"):
        detect_landmarks(tmp_path / "photo.png")
    with pytest.raises(MediapipeMissing, match=r"^dense landmarks need mediapipe, which is not installed"):
        dense_landmarks.detect_face_mesh(np.zeros((8, 8, 3), np.uint8))
    assert issubclass(MediapipeMissing, InputError) and issubclass(MediapipeMissing, ImportError)
    assert issubclass(MediapipeMissing, ValueError)
    assert dense_landmarks.N_POINTS == mediapipe_adapter.N_POINTS == 468
