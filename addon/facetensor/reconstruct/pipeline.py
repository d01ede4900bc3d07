"""The whole 2D -> 3D reconstruction of one photo, as the command line and Blender's *Face from
Photo* both run it: read the photo (``_native.reconstruct.read_image``; the EXIF focal length from
its header), check and fit the landmarks (fit.py), then bake the photo into ICT's UV layout and
divide its lighting out (texture.py), with the fit's camera (``_native.reconstruct.Camera``, the
one camera type) handed to the bake as it is."""
from __future__ import annotations

import os
import weakref

import numpy as np

from .. import _native
from ..errors import InputError
from . import texture as _texture
from .fit import PhotoFit, PhotoFitOptions, PhotoModel, fit_photo
from .photo_header import read_photo_header


def read_landmarks_or_detect(image_path: str, landmarks_path: str | None,
                             landmark_set: str = "auto") -> tuple[np.ndarray, str]:
    """(68 x 2 landmarks, their source): from the file (its points: ``landmark_set``, see
    ``io.landmarks.read_image_landmarks``), or found by mediapipe when it is None."""
    if landmarks_path:
        from ..io.landmarks import read_image_landmarks
        return read_image_landmarks(landmarks_path, landmark_set), os.fspath(landmarks_path)
    from .detect import detect_landmarks
    return detect_landmarks(image_path), f"{image_path} (mediapipe)"  # MediapipeMissing is an InputError


_MODELS: dict = {}  # ICT folder -> PhotoModel, for callers that fit many photos (Blender, the evaluation)


def photo_model(ict_path: str | None = None) -> PhotoModel:
    """The ICT model prepared for photo fits, loaded once per folder (None: $FACETENSOR_ICT)."""
    key = os.fspath(ict_path) if ict_path else os.environ.get("FACETENSOR_ICT", "")
    if key not in _MODELS:
        from ..data.ict import load_ict
        _MODELS[key] = PhotoModel(load_ict(ict_path))
    return _MODELS[key]


_LAYOUTS: weakref.WeakKeyDictionary[PhotoModel, _texture.TextureLayout] = weakref.WeakKeyDictionary()


def texture_layout_of(model: PhotoModel) -> _texture.TextureLayout:
    """ICT's texture layout for ``model``'s mesh, made on first use and kept while the model lives
    (fits alone never need it: the evaluation fits hundreds of photos without a bake)."""
    if model not in _LAYOUTS:
        _LAYOUTS[model] = _texture.ict_layout(model.ict.neutral, model.ict.landmarks68)
    return _LAYOUTS[model]


def reconstruct_photo(image_path: str | os.PathLike, landmarks_path: str | os.PathLike | None = None,
                      options: PhotoFitOptions | None = None, *, landmarks: np.ndarray | None = None,
                      landmarks_source: str = "", model: PhotoModel | None = None,
                      ict_path: str | None = None, texture_size: int = _texture.DEFAULT_SIZE,
                      lighting: bool = True, landmark_set: str = "auto") -> tuple[PhotoFit, _texture.FaceTexture]:
    """Fit the photo at ``image_path`` from its landmark file (``landmark_set``: the file's points,
    "ibug68", "ibug51" or "auto" by their count), or from ``landmarks`` ((68, 2) pixels, NaN rows
    missing: markers placed by hand, named ``landmarks_source`` in errors), or else detected, and
    bake its texture: (fit, texture). ``model``: a PhotoModel, else ``photo_model(ict_path)``,
    loaded after the photo and the landmarks are read. Errors name the file; nothing is written."""
    if landmarks is not None and landmarks_path:
        raise InputError(f"give a landmark file ({os.fspath(landmarks_path)}) or landmark points, not both")
    image_path = os.fspath(image_path)
    photo = _native.reconstruct.read_image(image_path)  # an unreadable photo fails here, named
    height, width = photo.shape[:2]
    options = options or PhotoFitOptions()
    focal_35mm = None
    if options.perspective and options.focal is None:
        focal_35mm = read_photo_header(image_path).focal_35mm  # EXIF: the pixels' reader has no metadata
    if landmarks is not None:
        source = landmarks_source
    else:
        landmarks, source = read_landmarks_or_detect(
            image_path, os.fspath(landmarks_path) if landmarks_path else None, landmark_set)
    if model is None:
        model = photo_model(ict_path)
    fit = fit_photo((width, height), landmarks, model, options, source=source, focal_35mm=focal_35mm)
    texture = _texture.texture_face(fit.vertices, texture_layout_of(model), fit.camera, photo,
                                    size=texture_size, lighting=lighting)
    return fit, texture
