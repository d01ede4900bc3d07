"""Landmark files.

User sets (``read_landmarks``): vertex indices or 3D points, as text/CSV or
JSON. Text and CSV: one landmark per line, either one integer (a vertex
index) or three numbers (x y z), separated by commas or white space; blank
lines and lines starting with # are skipped, and so is a first line of
column names. JSON: a list of integers, a list of [x, y, z], or an object
with "vertices" or "points" holding one of those.

Data-set formats (``read_pts``, ``read_ljson``, ``read_bnd``): named points
with their label groups.
- iBUG ``.pts``: a ``version``/``n_points`` header, then ``{``, one ``x y``
  per line (pixels), ``}``.
- menpo ``.ljson``, versions 2 and 3: ``labels`` (each a name and a
  ``mask`` of point indices) and ``landmarks.points`` (2D or 3D; ``null``
  for a missing point, read as NaN), in a ``groups`` object for version 3.
- BU-3DFE ``.bnd``: 83 lines of ``x y z``, each optionally preceded by
  the index of the scan's vertex.
"""
from __future__ import annotations

import functools
import json
import math
import os
import re
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..errors import FacetensorError, FileError, InputError, MissingFileError

BND_POINTS = 83


@dataclass(frozen=True)
class Landmarks:
    points: np.ndarray                            # (L, 2) or (L, 3) float64; NaN where missing
    labels: dict = field(default_factory=dict)   # label -> point indices
    source: str = ""


MAX_BYTES = 64 * 2**20  # far more than any landmark file; a bigger one is not landmarks
MAX_INDEX = 2**31 - 1  # meshes index their vertices with int32
MAX_COUNT_DIGITS = 9   # a point count with more digits is not a landmark file's


def _file_errors(reader):
    """Only InputError (bad content) and FileError (unreadable) leave a reader, each naming the
    file: whatever Python raises on a malformed file that the checks below did not foresee
    (OverflowError, TypeError, IndexError, MemoryError...) is turned into one of those."""
    @functools.wraps(reader)
    def read(path, *args, **kwargs):
        path = os.fspath(path)
        try:
            return reader(path, *args, **kwargs)
        except FacetensorError:
            raise
        except OSError as e:
            raise FileError(f"{path}: cannot be read ({e.strerror or e})", path) from None
        except MemoryError:
            raise FileError(f"{path}: cannot be read: not enough memory for its contents", path) from None
        except (ValueError, ArithmeticError, LookupError, TypeError, AttributeError, StopIteration,
                RecursionError) as e:
            raise InputError(f"{path}: not a readable landmark file ({type(e).__name__}: {str(e)[:200]})",
                             path) from None
    return read


def _require_file(path: str, what: str) -> None:
    """The file exists and looks like text: a landmark file is small, and never holds NUL bytes
    (checked on its start, so that a huge or all-zero file fails at once)."""
    if not os.path.isfile(path):
        raise MissingFileError(f"{path}: no such {what} file", path)
    size = os.path.getsize(path)
    if size > MAX_BYTES:
        raise InputError(f"{path}: {size} bytes, too large for a {what} file (at most {MAX_BYTES})", path)
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    nul = head.find(b"\0")
    if nul >= 0:
        raise InputError(f"{path}: binary data (a NUL byte at byte {nul}), not a text {what} file", path)


def _load_json(path: str):
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except (ValueError, RecursionError) as e:  # JSONDecodeError, UnicodeDecodeError, Python's digit limit
        raise InputError(f"{path}: not valid JSON ({str(e)[:200]})", path) from None


def _as_index(value) -> Optional[int]:
    """A JSON or text value as a point or vertex index (a whole number 0..MAX_INDEX), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if isinstance(value, float) and not (math.isfinite(value) and value == int(value)):
        return None
    return int(value) if 0 <= value <= MAX_INDEX else None


def _as_float(value) -> Optional[float]:
    """A JSON number as a float (None for booleans, non-numbers and integers beyond float's range)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


@_file_errors
def read_pts(path: str | os.PathLike) -> Landmarks:
    """An iBUG .pts file: (n_points, 2) pixel coordinates."""
    _require_file(path, "landmark")
    with open(path, encoding="utf-8", errors="replace") as fh:
        text = fh.read()
    m = re.search(r"n_points\s*:\s*(\d+)", text)
    body = re.search(r"\{(.*)\}", text, re.S)
    if not m or not body:
        raise InputError(f"{path}: not an iBUG .pts file (needs an n_points header and a {{ }} block)", path)
    if len(m.group(1)) > MAX_COUNT_DIGITS:
        raise InputError(f"{path}: n_points has {len(m.group(1))} digits, not a number of points", path)
    rows = []
    for i, line in enumerate(body.group(1).strip().splitlines(), 1):
        fields = line.split()
        try:
            if len(fields) != 2:
                raise ValueError
            rows.append([float(fields[0]), float(fields[1])])
        except ValueError:
            raise InputError(f"{path}: point {i} is not two numbers: {line.strip()[:60]!r}", path) from None
    if len(rows) != int(m.group(1)):
        raise InputError(f"{path}: the header says {m.group(1)} points, the file has {len(rows)}", path)
    points = np.array(rows, np.float64).reshape(-1, 2)
    if not np.isfinite(points).all():
        raise InputError(f"{path}: a point has a NaN or infinite coordinate", path)
    return Landmarks(points, {}, path)


@_file_errors
def read_ljson(path: str | os.PathLike, group: str | None = None) -> Landmarks:
    """A menpo .ljson file (version 2 or 3); ``group`` picks one of a version-3 file's groups."""
    _require_file(path, "landmark")
    data = _load_json(path)
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a menpo .ljson file", path)
    if isinstance(data.get("groups"), dict):  # version 3
        groups = data["groups"]
        name = group or ("LJSON" if "LJSON" in groups else next(iter(groups), None))
        if name not in groups:
            raise InputError(f"{path}: no landmark group {name!r} (groups: {', '.join(groups)})", path)
        data = groups[name]
    landmarks = data.get("landmarks") if isinstance(data, dict) else None
    raw = landmarks.get("points") if isinstance(landmarks, dict) else None
    rows = []
    for p in raw if isinstance(raw, list) else [None]:
        row = [np.nan if v is None else _as_float(v) for v in p] if isinstance(p, list) else [None]
        if None in row:
            raise InputError(f"{path}: no readable landmarks.points list (each point a list of numbers or "
                             f"nulls; found {str(p)[:60]})", path)
        rows.append(row)
    points = np.array(rows, np.float64) if len({len(r) for r in rows}) == 1 else np.zeros(0)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise InputError(f"{path}: points must all be 2D or all 3D", path)
    labels = {}
    raw_labels = data.get("labels", [])
    if not isinstance(raw_labels, list):
        raise InputError(f"{path}: labels must be a list of {{\"label\": name, \"mask\": [point indices]}}, "
                         f"not {str(raw_labels)[:60]}", path)
    for lab in raw_labels:
        mask = lab.get("mask", []) if isinstance(lab, dict) else None
        indices = [_as_index(i) for i in mask] if isinstance(mask, list) else [None]
        if None in indices:
            raise InputError(f"{path}: a label is not {{\"label\": name, \"mask\": [point indices]}}: "
                             f"{str(lab)[:60]}", path)
        if any(i >= len(points) for i in indices):
            raise InputError(f"{path}: label {str(lab.get('label'))[:60]!r} refers to a point the file does "
                             "not have", path)
        labels[str(lab.get("label"))] = indices
    return Landmarks(points, labels, path)


@_file_errors
def read_bnd(path: str | os.PathLike) -> Landmarks:
    """A BU-3DFE .bnd file: the 83 feature points, (83, 3)."""
    _require_file(path, "landmark")
    rows = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            fields = line.split()
            if not fields:
                continue
            try:
                values = [float(f) for f in fields]
            except ValueError:
                raise InputError(f"{path}: line {lineno} is not numbers: {line.strip()[:60]!r}", path) from None
            if len(values) not in (3, 4):
                raise InputError(f"{path}: line {lineno} has {len(values)} numbers; expected x y z "
                                 "(optionally after a vertex index)", path)
            rows.append(values[-3:])
    if len(rows) != BND_POINTS:
        raise InputError(f"{path}: a .bnd file has {BND_POINTS} points, this one {len(rows)}", path)
    points = np.array(rows, np.float64)
    if not np.isfinite(points).all():
        raise InputError(f"{path}: a point has a NaN or infinite coordinate", path)
    return Landmarks(points, {}, path)


@_file_errors
def read_landmarks(path: str | os.PathLike) -> np.ndarray:
    """(L,) int64 vertex indices or (L, 3) float64 points; errors name the file and line."""
    _require_file(path, "landmark")
    if path.lower().endswith(".json"):
        return _from_json(path)
    return _checked(path, list(_number_rows(path, lambda lineno, fields: lineno == 1 or all(
        re.match(r"^[A-Za-z_]", f) for f in fields))))


def _number_rows(path: str, is_header):
    """(line number, numbers) for each non-blank line of a text/CSV landmark file ('#' starts a
    comment; fields split at commas, blanks and semicolons); a first unparsable line for which
    ``is_header(lineno, fields)`` holds is skipped, any other is an InputError naming the line."""
    first = True
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            fields = [f for f in re.split(r"[,\s;]+", text) if f]
            try:
                numbers = [float(f) for f in fields]
            except ValueError:
                if first and is_header(lineno, fields):
                    continue  # a header
                raise InputError(f"{path}: line {lineno} is not numbers: {text[:60]!r}", path) from None
            first = False
            yield lineno, numbers


def _from_json(path: str) -> np.ndarray:
    data = _load_json(path)
    if isinstance(data, dict):
        data = data.get("vertices", data.get("points"))
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a list of vertex indices or of [x, y, z] points", path)
    rows = []
    for i, item in enumerate(data):
        values = [_as_float(v) for v in (item if isinstance(item, list) else [item])]
        if None in values:
            raise InputError(f"{path}: landmark {i} is not numbers: {str(item)[:60]}", path)
        rows.append((i + 1, values))
    return _checked(path, rows, what="entry")


def _checked(path: str, rows, what: str = "line") -> np.ndarray:
    if not rows:
        raise InputError(f"{path}: no landmarks in the file", path)
    widths = {len(r) for _, r in rows}
    if widths == {1}:
        bad = [n for (n, r) in rows if _as_index(r[0]) is None]
        if bad:
            raise InputError(f"{path}: {what} {bad[0]} is not a vertex index (a whole number from 0 to "
                             f"{MAX_INDEX})", path)
        return np.array([int(r[0]) for _, r in rows], np.int64)
    if widths == {3}:
        points = np.array([r for _, r in rows], np.float64)
        bad = np.flatnonzero(~np.isfinite(points).all(1))
        if bad.size:
            raise InputError(f"{path}: {what} {rows[bad[0]][0]} has a NaN or infinite coordinate", path)
        return points
    n, r = next(((n, r) for n, r in rows if len(r) not in (1, 3) or len(r) != len(rows[0][1])), rows[0])
    raise InputError(f"{path}: {what} {n} has {len(r)} values; every landmark needs 1 (a vertex index) "
                     f"or 3 (x y z), like the first", path)


IBUG68_POINTS = 68  # the iBUG / Multi-PIE points a registration template knows


# The iBUG 68 groups in index order, with their sizes; menpo names them jaw, left_eyebrow, ...
# ("left" is the image's left, the subject's right); some files use the short names.
IBUG68_GROUPS = (("jaw", 17, ("chin",)), ("left_eyebrow", 5, ("leyebrow",)), ("right_eyebrow", 5, ("reyebrow",)),
                 ("nose", 9, ()), ("left_eye", 6, ("leye",)), ("right_eye", 6, ("reye",)), ("mouth", 20, ()))


def ibug68_order(labels: dict, n_points: int) -> np.ndarray:
    """Indices putting a labelled 68-point file's points in iBUG order.

    A menpo .ljson's labels name each point's group; most files store the
    groups in iBUG order (jaw, brows, nose, eyes, mouth), but some (menpo3d's
    james.ljson: chin, eyes, left brow, nose, right brow, mouth) do not. When
    all seven groups are there with their iBUG sizes and cover the 68 points
    once, the points are taken group by group in iBUG order; otherwise the
    file's order is kept."""
    keep = np.arange(n_points)
    if n_points != IBUG68_POINTS:
        return keep
    lower = {str(k).lower(): v for k, v in labels.items()}
    parts = []
    for name, size, aliases in IBUG68_GROUPS:
        mask = next((lower[a] for a in (name,) + aliases if a in lower), None)
        if mask is None or len(mask) != size:
            return keep
        parts.append(np.asarray(mask, np.int64))
    order = np.concatenate(parts)
    return order if np.array_equal(np.sort(order), keep) else keep


def read_scan_landmarks(path: str | os.PathLike, scan_vertices: Optional[np.ndarray] = None) -> np.ndarray:
    """(68, 3) float64 landmark points from a file, in the scan's units.

    ``.ljson`` (menpo; put in iBUG order by its labels, see ``ibug68_order``), ``.bnd``
    (rejected: 83 BU-3DFE points, not the 68 iBUG ones), else CSV / text / JSON (``read_landmarks``): 68 rows of x y z,
    or 68 vertex indices into ``scan_vertices``. Raises MissingFileError,
    FileError or InputError naming the file."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MissingFileError(f"{path}: no such landmark file", path)
    lower = path.lower()
    if lower.endswith(".ljson"):
        lms = read_ljson(path)
        pts = lms.points[ibug68_order(lms.labels, len(lms.points))]
    elif lower.endswith(".bnd"):
        pts = read_bnd(path).points
    elif lower.endswith(".pts"):
        raise InputError(f"{path}: .pts files hold 2D image points; registration needs 3D points on the scan", path)
    else:
        pts = read_landmarks(path)
        if pts.ndim == 1:  # vertex indices into the scan
            if scan_vertices is None:
                raise InputError(f"{path}: holds vertex indices; give the scan to look them up", path)
            if pts.size and pts.max() >= len(scan_vertices):
                raise InputError(f"{path}: vertex index {int(pts.max())} is outside the scan's "
                                 f"{len(scan_vertices)} vertices", path)
            pts = np.asarray(scan_vertices, np.float64)[pts]
    pts = np.asarray(pts, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{path}: landmarks must be 3D points (x y z); got shape {pts.shape}", path)
    if len(pts) != IBUG68_POINTS:
        raise InputError(f"{path}: has {len(pts)} landmarks; registration needs the {IBUG68_POINTS} "
                         f"iBUG points, in their order", path)
    return pts


@_file_errors
def read_image_landmarks(path: str | os.PathLike) -> np.ndarray:
    """(68, 2) float64 iBUG-68 image landmarks in pixels (u right, v down), NaN rows where missing.

    ``.pts`` (iBUG), ``.ljson`` (menpo, 2D points, stored (y, x) as menpo's images are, put in iBUG
    order by its labels; ``null`` points are missing), ``.json`` (a list of 68 ``[x, y]`` or ``null``, or
    an object with ``"points"`` holding one), else CSV / text: 68 rows of ``x y`` (``nan nan`` for a
    missing point; a first line of column names is skipped). Raises MissingFileError, FileError or
    InputError naming the file."""
    _require_file(path, "landmark")
    lower = path.lower()
    if lower.endswith(".pts"):
        pts = read_pts(path).points
    elif lower.endswith(".ljson"):
        lms = read_ljson(path)
        pts = lms.points[ibug68_order(lms.labels, len(lms.points))]
        if pts.ndim == 2 and pts.shape[1] == 2:
            pts = pts[:, ::-1].copy()  # menpo keeps image points as (row, column), i.e. (y, x)
    elif lower.endswith(".json"):
        data = _load_json(path)
        if isinstance(data, dict):
            data = data.get("points", data.get("landmarks"))
        if not isinstance(data, list):
            raise InputError(f"{path}: expected a list of [x, y] points (null for a missing one)", path)
        rows = []
        for i, item in enumerate(data):
            row = [np.nan, np.nan] if item is None else (
                [np.nan if v is None else _as_float(v) for v in item] if isinstance(item, list) else [None])
            if None in row:
                raise InputError(f"{path}: landmark {i} is not [x, y] numbers or null: {str(item)[:60]}", path)
            rows.append(row)
        pts = np.array(rows, np.float64) if rows and len({len(r) for r in rows}) == 1 else np.zeros((0, 0))
    else:
        rows = [numbers for _, numbers in _number_rows(path, lambda lineno, fields: lineno == 1)]
        pts = np.array(rows, np.float64) if rows and len({len(r) for r in rows}) == 1 else np.zeros((0, 0))
    pts = np.asarray(pts, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InputError(f"{path}: image landmarks must be 2D points (x y), one per row; got "
                         f"{'rows of differing lengths' if pts.size == 0 else f'shape {pts.shape}'}", path)
    if len(pts) != IBUG68_POINTS:
        raise InputError(f"{path}: has {len(pts)} landmarks; a photo needs the {IBUG68_POINTS} iBUG points in "
                         f"their order (NaN or null for a missing one)", path)
    if np.isinf(pts).any():
        raise InputError(f"{path}: landmark {int(np.flatnonzero(np.isinf(pts).any(1))[0])} has an infinite "
                         "coordinate", path)
    half = np.isnan(pts).any(1) & ~np.isnan(pts).all(1)
    if half.any():
        raise InputError(f"{path}: landmark {int(np.flatnonzero(half)[0])} has one coordinate missing (NaN): "
                         "give both or neither", path)
    return pts
