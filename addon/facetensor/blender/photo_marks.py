"""Landmarks placed by hand on the photo (issue 12's primary path): the photo as an image empty,
the 68 iBUG points as empties on it, and *Face from Photo* from where they are.

``add_photo_marks`` makes the photo's image empty (upright, facing the front view, at the 3D
cursor) with one child empty per landmark, named ``<photo>_<index>_<group>`` and tagged with its
iBUG index (``facetensor_ibug``), started from mediapipe's detection when it is installed and
finds the face, else from the mean face, so that they only need nudging. The artist moves them in
the photo's plane (their local z is locked) and deletes those that cannot be seen: a deleted
marker is a missing point (``restore_marks`` puts deleted ones back where they started).
``read_marks`` gives their pixels through ``reconstruct.marks.ImagePlane``
(the image drawn as Blender's overlay draws it: display size, offset, pixel aspect, y up from the
bottom edge). Blender keeps locations in single precision, so each marker also keeps the pixel it
was placed at (a double), which is its pixel for as long as it stays at that place.
"""
from __future__ import annotations

import math
import os

import bpy
import numpy as np

from .. import _native
from ..errors import InputError, MediapipeMissing, NoFaceFound
from ..io.landmarks import IBUG68_POINTS, read_image_landmarks, write_image_landmarks
from ..reconstruct.detect import detect_landmarks
from ..reconstruct.fit import check_landmarks
from ..reconstruct.marks import ImagePlane, marker_name, mean_face_landmarks
from ..reconstruct.pipeline import photo_model
from .objects import remove_made
from .photo import _image_datablock, face_from_photo

PHOTO_KEY = "facetensor_marks_photo"   # on the image empty: the photo's file, as the fit reads it
SIZE_KEY = "facetensor_marks_size"     # on the image empty: (width, height) in pixels
INDEX_KEY = "facetensor_ibug"          # on a marker: its iBUG index
PIXEL_KEY = "facetensor_pixel"         # on a marker: the pixel it was placed at (double precision)
START_KEY = "facetensor_marks_start"   # on the image empty: the 68 x 2 pixels the markers started at
DISPLAY_SIZE = 1.0                     # the photo's longer side, in scene units
MARKER_SIZE = 0.08                     # a marker's arms, as a fraction of the start's inter-ocular distance
START_MEAN_FACE = "MEAN_FACE"
START_DETECT = "AUTO"                  # mediapipe when it is installed and finds the face, else the mean face


def photo_of(obj) -> bpy.types.Object | None:
    """The photo's image empty that ``obj`` is, or whose marker it is; else None."""
    for candidate in (obj, getattr(obj, "parent", None)):
        if candidate is not None and candidate.type == "EMPTY" and PHOTO_KEY in candidate.keys():
            return candidate
    return None


def _require_photo(photo) -> bpy.types.Object:
    found = photo_of(photo)
    if found is None or found != photo:
        raise InputError(f"{getattr(photo, 'name', photo)!r} is not a photo with landmark markers: "
                         "use Place Landmarks first")
    return photo


def image_plane(photo) -> ImagePlane:
    """Where ``photo``'s pixels lie in its image empty's frame, as Blender draws them now."""
    if photo.data is None:  # Blender would draw an empty square, not the photo the markers are on
        raise InputError(f"{photo.name}: the image empty has lost its image; give it the photo again", photo.name)
    width, height = (int(v) for v in photo[SIZE_KEY])
    return ImagePlane(width, height, float(photo.empty_display_size), tuple(photo.empty_image_offset),
                      tuple(photo.data.display_aspect))


def markers(photo) -> dict[int, bpy.types.Object]:
    """iBUG index -> marker, for the markers on ``photo`` (its children with an index)."""
    found: dict[int, bpy.types.Object] = {}
    for child in _require_photo(photo).children:
        index = child.get(INDEX_KEY)
        if not isinstance(index, int) or not 0 <= index < IBUG68_POINTS:
            continue
        if index in found:
            raise InputError(f"{photo.name}: landmark {index} has two markers, {found[index].name!r} and "
                             f"{child.name!r}: delete one", photo.name)
        found[index] = child
    return found


def _local_xy(marker) -> tuple[float, float]:
    """The marker's position in its parent's (the photo's) frame; exact for a marker placed here."""
    local = (marker.matrix_parent_inverse @ marker.matrix_basis).translation
    return local.x, local.y


def read_marks(photo) -> np.ndarray:
    """(68, 2) pixels of ``photo``'s markers (x right, y down, as the fit reads them), NaN rows
    where a marker is missing. A marker still where it was placed gives the pixel it was placed at
    exactly; a moved one, the pixel under it."""
    plane = image_plane(photo)
    points = np.full((IBUG68_POINTS, 2), np.nan)
    for index, marker in markers(photo).items():
        xy = np.array(_local_xy(marker), np.float64)
        placed = marker.get(PIXEL_KEY)
        if placed is not None and len(placed) == 2:
            placed = np.array(placed[:], np.float64)
            if np.array_equal(plane.to_plane(placed)[0].astype(np.float32), xy.astype(np.float32)):
                points[index] = placed
                continue
        points[index] = plane.to_pixels(xy)[0]
    return points


def _new_marker(photo, index: int, size: float, collection) -> bpy.types.Object:
    marker = bpy.data.objects.new(f"{photo.name}_{marker_name(index)}", None)
    marker.empty_display_type = "PLAIN_AXES"
    marker.empty_display_size = size
    marker.show_in_front = True
    marker.lock_location[2] = True  # stays on the photo
    marker[INDEX_KEY] = index
    collection.objects.link(marker)
    marker.parent = photo  # a new object's parent inverse is the identity: location is on the photo
    return marker


def _marker_size(photo, pixels: np.ndarray) -> float:
    plane = image_plane(photo)
    eyes = plane.to_plane(pixels[[36, 45]])
    iod = float(np.linalg.norm(eyes[0] - eyes[1])) if np.isfinite(eyes).all() else 0.0
    return MARKER_SIZE * iod if iod > 0 else 0.01 * float(photo.empty_display_size)


def place_marks(photo, pixels: np.ndarray, collection=None) -> None:
    """Put ``photo``'s markers at (68, 2) ``pixels``: moved there, made where missing, and removed
    where a row is NaN (a missing point)."""
    pixels = np.asarray(pixels, np.float64)
    if pixels.shape != (IBUG68_POINTS, 2):
        raise InputError(f"{photo.name}: need the {IBUG68_POINTS} iBUG landmarks as x y pixels, got shape "
                         f"{pixels.shape}", photo.name)
    present = ~np.isnan(pixels).any(1)
    existing = markers(photo)
    collection = collection or _collection_of(photo)
    plane = image_plane(photo)
    size = _marker_size(photo, pixels)
    for index in range(IBUG68_POINTS):
        marker = existing.get(index)
        if not present[index]:
            if marker is not None:
                bpy.data.objects.remove(marker)
            continue
        if marker is None:
            marker = _new_marker(photo, index, size, collection)
        _put(marker, plane, pixels[index])


def _collection_of(photo):
    return photo.users_collection[0] if photo.users_collection else bpy.context.collection


def _put(marker, plane: ImagePlane, pixel: np.ndarray) -> None:
    """The marker at ``pixel``, which it keeps in double precision (see ``read_marks``)."""
    x, y = plane.to_plane(pixel)[0]
    marker.location = (float(x), float(y), 0.0)
    marker[PIXEL_KEY] = [float(v) for v in pixel]


def restore_marks(photo) -> int:
    """Put the markers missing from ``photo`` back where they started (``add_photo_marks``' start);
    the others stay as they are. Returns how many were put back."""
    start = np.array(_require_photo(photo)[START_KEY][:], np.float64).reshape(IBUG68_POINTS, 2)
    existing = markers(photo)
    missing = [i for i in range(IBUG68_POINTS) if i not in existing and not np.isnan(start[i]).any()]
    if missing:
        plane = image_plane(photo)
        size = next(iter(existing.values())).empty_display_size if existing else _marker_size(photo, start)
        for index in missing:
            _put(_new_marker(photo, index, size, _collection_of(photo)), plane, start[index])
    return len(missing)


def load_marks(photo, path: str) -> int:
    """Put ``photo``'s markers at a landmark file's points (``io.landmarks.read_image_landmarks``:
    .pts, .ljson, CSV or JSON; its missing points remove their markers); the file is checked
    against the photo (``reconstruct.check_landmarks``, errors naming it) before any marker moves.
    Returns the number of markers placed."""
    path = bpy.path.abspath(path)
    plane = image_plane(_require_photo(photo))
    points = check_landmarks(read_image_landmarks(path), (plane.width, plane.height), path)
    place_marks(photo, points)
    return int((~np.isnan(points).any(1)).sum())


def save_marks(photo, path: str) -> None:
    """``photo``'s markers as a landmark file: .pts (all 68 placed) or .json (missing as null)."""
    write_image_landmarks(bpy.path.abspath(path), read_marks(photo))


def _start_points(image_path: str, size: tuple[int, int], start, ict_path: str | None) -> tuple[np.ndarray, str]:
    """(68, 2) pixels to start from and what they are: given points, mediapipe's, or the mean face."""
    if not isinstance(start, str):
        points = np.asarray(start, np.float64)
        if points.shape != (IBUG68_POINTS, 2):
            raise InputError(f"need the {IBUG68_POINTS} iBUG landmarks as x y pixels to start from, got shape "
                             f"{points.shape}")
        return points, "the given points"
    if start not in (START_DETECT, START_MEAN_FACE):
        raise InputError(f"start must be {START_DETECT!r} or {START_MEAN_FACE!r}, or points; got {start!r}")
    why = ""
    if start == START_DETECT:
        try:
            return detect_landmarks(image_path), "mediapipe's detection"
        except MediapipeMissing:
            why = " (mediapipe is not installed)"
        except NoFaceFound:
            why = " (mediapipe found no face)"
        except (RuntimeError, OSError) as e:  # mediapipe's own failures (its graph, its model files)
            why = f" (mediapipe failed: {str(e)[:80]})"
    return mean_face_landmarks(photo_model(ict_path), size), "the mean face" + why


def _photo_image(image_path: str, pixels: np.ndarray, name: str):
    """(Blender image of the photo, whether it was made here): the file itself, or, for a format
    Blender cannot read (PPM/PGM), a packed copy of the decoded pixels."""
    existing = set(bpy.data.images)
    image = None
    try:
        image = bpy.data.images.load(image_path, check_existing=True)
        if image.size[0] > 0:
            return image, image not in existing
    except RuntimeError:
        pass
    if image is not None and image not in existing:
        bpy.data.images.remove(image)
    rgb = pixels if pixels.ndim == 3 else pixels[:, :, None]
    if rgb.shape[2] == 1:
        rgb = np.repeat(rgb, 3, axis=2)
    return _image_datablock(name, rgb[:, :, :3].astype(np.float32) / 255.0), True


def add_photo_marks(context, image_path: str, start=START_DETECT, *, name: str | None = None,
                    ict_path: str | None = None) -> tuple[bpy.types.Object, str]:
    """The photo at ``image_path`` as an image empty at the 3D cursor, upright and facing the front
    view, with the 68 markers on it started from ``start`` (START_DETECT, START_MEAN_FACE, or
    (68, 2) pixels, NaN rows left out). Returns (the image empty, what the markers started from).
    Errors name the file; the scene is untouched on failure."""
    image_path = bpy.path.abspath(image_path)
    pixels = _native.reconstruct.read_image(image_path)  # an unreadable photo fails here, named
    height, width = pixels.shape[:2]
    points, source = _start_points(image_path, (width, height), start, ict_path)
    name = name or os.path.splitext(os.path.basename(image_path))[0]
    made = []
    try:
        image, new = _photo_image(image_path, pixels, f"{name}_photo")
        if new:
            made.append((bpy.data.images, image))
        if tuple(image.size) != (width, height):
            raise InputError(f"{image_path}: Blender reads it as {image.size[0]} x {image.size[1]} pixels, the "
                             f"fit as {width} x {height}", image_path)
        photo = bpy.data.objects.new(f"{name}_photo", None)
        made.insert(0, (bpy.data.objects, photo))
        photo.empty_display_type = "IMAGE"
        photo.data = image
        photo.empty_display_size = DISPLAY_SIZE
        photo.empty_image_depth = "BACK"  # drawn behind everything: it never hides the face made from it
        photo.location = context.scene.cursor.location
        photo.rotation_euler = (math.pi / 2, 0.0, 0.0)  # the image's x right, y up = the front view's
        photo[PHOTO_KEY] = image_path
        photo[SIZE_KEY] = [width, height]
        photo[START_KEY] = [float(v) for v in np.asarray(points, np.float64).ravel()]
        context.collection.objects.link(photo)
        before = set(bpy.data.objects)
        try:
            place_marks(photo, points, context.collection)
        finally:
            made[:0] = [(bpy.data.objects, o) for o in set(bpy.data.objects) - before]
    except BaseException:
        remove_made(made)
        raise
    return photo, source


def face_from_marks(context, photo, **options):
    """*Face from Photo* from ``photo``'s markers (``photo.face_from_photo``'s options): (face,
    camera, fit, texture report). Too few markers, or one outside the photo, fail before anything
    is made."""
    _require_photo(photo)
    return face_from_photo(context, photo[PHOTO_KEY], landmarks=read_marks(photo),
                           landmarks_source=f"{photo.name} (markers)", **options)
