"""Landmark files.

User sets (``read_landmarks``): vertex indices or 3D points, as text/CSV or
JSON. Text and CSV: one landmark per line, either one integer (a vertex
index) or three numbers (x y z), separated by commas, semicolons or white
space; blank lines and lines starting with # are skipped, and so is a first
line of column names. JSON: a list of integers, a list of [x, y, z], or an
object with "vertices", "points" or "landmarks" holding one of those.

Missing points: in CSV/text a field that is empty (``1,,3``: between two
commas), ``nan``, ``null``, ``none`` or ``NA``; in JSON ``null``, for the
whole point or each of its coordinates; in ``.pts`` ``nan nan``; in
``.ljson`` ``null`` coordinates. A missing point is a row of NaN; a point
with some coordinates missing and others given is an error naming the file
and the row.

Registration and photo files (``read_scan_landmarks``, ``read_image_landmarks``)
hold the iBUG points in their order: all 68, or the 51 inner points (the 68
without the 17 jaw points, as FLAME tools write them), recognised by their
count or named with ``landmark_set="ibug68" | "ibug51"``; 51 points come back
as the 68 with NaN jaw rows.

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

import numpy as np

from ..errors import FacetensorError, FileError, InputError, MissingFileError
from .npz import atomic_file

BND_POINTS = 83


@dataclass(frozen=True)
class Landmarks:
    """The points of a landmark file, its labels (name -> point indices) and the file they came from."""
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


def _as_index(value) -> int | None:
    """A JSON or text value as a point or vertex index (a whole number 0..MAX_INDEX), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if isinstance(value, float) and not (math.isfinite(value) and value == int(value)):
        return None
    return int(value) if 0 <= value <= MAX_INDEX else None


def _as_float(value) -> float | None:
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
    _check_missing(path, points, "point", 1)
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
    _check_missing(path, points, "point", 0)
    return Landmarks(points, _ljson_labels(path, data.get("labels", []), len(points)), path)


def _ljson_labels(path: str, raw_labels, n_points: int) -> dict:
    """An .ljson file's labels: name -> point indices, each checked against the ``n_points``."""
    labels = {}
    if not isinstance(raw_labels, list):
        raise InputError(f"{path}: labels must be a list of {{\"label\": name, \"mask\": [point indices]}}, "
                         f"not {str(raw_labels)[:60]}", path)
    for lab in raw_labels:
        mask = lab.get("mask", []) if isinstance(lab, dict) else None
        indices = [_as_index(i) for i in mask] if isinstance(mask, list) else [None]
        if None in indices:
            raise InputError(f"{path}: a label is not {{\"label\": name, \"mask\": [point indices]}}: "
                             f"{str(lab)[:60]}", path)
        if any(i >= n_points for i in indices):
            raise InputError(f"{path}: label {str(lab.get('label'))[:60]!r} refers to a point the file does "
                             "not have", path)
        labels[str(lab.get("label"))] = indices
    return labels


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


MISSING = ("", "nan", "null", "none", "na")  # CSV/text fields that mark a missing coordinate or index


def _check_missing(path: str, points: np.ndarray, what: str, first: int, numbers=None) -> None:
    """Refuses infinite coordinates, and points with some coordinates missing (NaN) but not all; a
    point missing whole is a NaN row. ``numbers``: the rows' names (line numbers), else ``first`` + row."""
    def name(k):
        return f"{what} {numbers[k] if numbers is not None else first + k}"
    inf = np.flatnonzero(np.isinf(points).any(1))
    if inf.size:
        raise InputError(f"{path}: {name(inf[0])} has an infinite coordinate", path)
    nan = np.isnan(points)
    half = np.flatnonzero(nan.any(1) & ~nan.all(1))
    if half.size:
        k = int(nan[half[0]].sum())
        missing = "one coordinate" if k == 1 else f"{k} of its {points.shape[1]} coordinates"
        raise InputError(f"{path}: {name(half[0])} has {missing} missing (NaN, null or empty) and the "
                         "others given: give all or none", path)


@_file_errors
def read_landmarks(path: str | os.PathLike) -> np.ndarray:
    """(L,) int64 vertex indices or (L, 3) float64 points, NaN rows where missing; errors name the
    file and line. No landmark may be missing here (landmark transfer pairs every row with the
    others' rows); ``read_scan_landmarks`` and ``read_image_landmarks`` allow gaps."""
    _require_file(path, "landmark")
    rows, what = _user_rows(path)
    landmarks = _checked(path, rows, what)
    missing = np.flatnonzero(np.isnan(landmarks).all(1)) if landmarks.ndim == 2 else ()
    if len(missing):
        raise InputError(f"{path}: {what} {rows[missing[0]][0]} is a missing point (NaN, null or empty); "
                         "landmark transfer needs every landmark: give it, or leave that landmark out of "
                         "every file", path)
    return landmarks


def _user_rows(path: str):
    """The rows of a user landmark file, (row name, numbers or None for a whole missing entry), and
    what a row is called in messages."""
    if path.lower().endswith(".json"):
        return _json_rows(path), "entry"
    return list(_number_rows(path, lambda lineno, fields: lineno == 1 or all(
        re.match(r"^[A-Za-z_]", f) for f in fields))), "line"


def _number_rows(path: str, is_header):
    """(line number, numbers) for each non-blank line of a text/CSV landmark file ('#' starts a
    comment; fields split at commas or semicolons, or else at white space; one trailing delimiter
    after numbers is ignored; an empty field or nan, null, none, NA is NaN); a first unparsable
    line for which ``is_header(lineno, fields)`` holds is skipped, any other is an InputError
    naming the line."""
    first = True
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            fields = re.split(r"\s*[,;]\s*|\s+", text)
            if text[-1] in ",;" and any(fields[:-1]):
                fields.pop()  # a trailing delimiter after numbers, as spreadsheets write: not a missing value
            try:
                numbers = [math.nan if f.lower() in MISSING else float(f) for f in fields]
            except ValueError:
                if first and is_header(lineno, fields):
                    continue  # a header
                raise InputError(f"{path}: line {lineno} is not numbers: {text[:60]!r}", path) from None
            first = False
            yield lineno, numbers


def _json_rows(path: str):
    """(entry number from 1, numbers or None) for each landmark of a JSON file: a list of vertex
    indices or of points (lists of numbers), or an object with "vertices", "points" or "landmarks"
    holding one; ``null`` for a missing entry or coordinate."""
    data = _load_json(path)
    if isinstance(data, dict):
        data = next((data[k] for k in ("vertices", "points", "landmarks") if k in data), None)
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a list of vertex indices or of points (lists of numbers; null for "
                         "a missing one)", path)
    rows = []
    for i, item in enumerate(data):
        values = None if item is None else [math.nan if v is None else _as_float(v)
                                            for v in (item if isinstance(item, list) else [item])]
        if values is not None and None in values:
            raise InputError(f"{path}: landmark {i} is not numbers or null: {str(item)[:60]}", path)
        rows.append((i + 1, values))
    return rows


def _checked(path: str, rows, what: str = "line", dims: int = 3, missing_indices: bool = False) -> np.ndarray:
    """Rows of numbers (None: an entry missing whole) as (L,) int64 vertex indices (only when ``dims``
    is 3: a 3D file may hold indices into the scan) or (L, dims) float64 points with NaN rows where
    missing. With ``missing_indices``, indices come back as float64 with NaN where missing."""
    if not rows:
        raise InputError(f"{path}: no landmarks in the file", path)
    widths = {len(r) for _, r in rows if r is not None} or {dims}
    if widths == {1} and dims == 3:
        return _checked_indices(path, rows, what, missing_indices)
    if widths == {dims}:
        points = np.array([[math.nan] * dims if r is None else r for _, r in rows], np.float64)
        _check_missing(path, points, what, 0, [n for n, _ in rows])
        return points
    present = [(n, r) for n, r in rows if r is not None]
    allowed = (1, 3) if dims == 3 else (dims,)
    n, r = next(((n, r) for n, r in present if len(r) not in allowed or len(r) != len(present[0][1])), present[0])
    needs = "1 (a vertex index) or 3 (x y z)" if dims == 3 else "2 (x y)"
    raise InputError(f"{path}: {what} {n} has {len(r)} values; every landmark needs {needs}, like the first",
                     path)


def _checked_indices(path: str, rows, what: str, missing_indices: bool) -> np.ndarray:
    """``_checked``'s rows of one number each as vertex indices (see there)."""
    missing = [n for n, r in rows if r is None or math.isnan(r[0])]
    bad = [n for n, r in rows if r is not None and not math.isnan(r[0]) and _as_index(r[0]) is None]
    if bad:
        raise InputError(f"{path}: {what} {bad[0]} is not a vertex index (a whole number from 0 to "
                         f"{MAX_INDEX})", path)
    if missing and not missing_indices:
        raise InputError(f"{path}: {what} {missing[0]} is not a vertex index (it is missing: NaN, null or "
                         "empty); only a file of points may leave a landmark out here", path)
    indices = np.array([math.nan if r is None else r[0] for _, r in rows], np.float64)
    return indices if missing_indices else indices.astype(np.int64)


IBUG68_POINTS = 68  # the iBUG / Multi-PIE points a registration template knows
IBUG68_JAW = 17     # its first 17 points: the jaw outline
# The point sets a registration or photo landmark file may hold, by name: how many points, and what
# they are. ibug51 is ibug68 without its jaw points, in the same order (FLAME's fitting tools write it).
LANDMARK_FILE_SETS = {"ibug68": (IBUG68_POINTS, "the 68 iBUG points in their order"),
                      "ibug51": (IBUG68_POINTS - IBUG68_JAW, "the 51 without the 17 jaw points")}
LANDMARK_SET_CHOICES = ("auto",) + tuple(LANDMARK_FILE_SETS)  # the landmark_set values (auto: by the count)
REGISTRATION_MIN_LANDMARKS = 4  # register_scan's Procrustes start needs 4 present landmarks


# The iBUG 68 groups in index order, with their sizes; menpo names them jaw, left_eyebrow, ...
# ("left" is the image's left, the subject's right); some files use the short names.
IBUG68_GROUPS = (("jaw", 17, ("chin",)), ("left_eyebrow", 5, ("leyebrow",)), ("right_eyebrow", 5, ("reyebrow",)),
                 ("nose", 9, ()), ("left_eye", 6, ("leye",)), ("right_eye", 6, ("reye",)), ("mouth", 20, ()))


def ibug_order(labels: dict, n_points: int) -> np.ndarray:
    """Indices putting a labelled 68-point (or 51-point: no jaw) file's points in iBUG order.

    A menpo .ljson's labels name each point's group; most files store the
    groups in iBUG order (jaw, brows, nose, eyes, mouth), but some (menpo3d's
    james.ljson: chin, eyes, left brow, nose, right brow, mouth) do not. When
    all the set's groups are there with their iBUG sizes and cover its points
    once, the points are taken group by group in iBUG order; otherwise the
    file's order is kept."""
    keep = np.arange(n_points)
    groups = {IBUG68_POINTS: IBUG68_GROUPS, IBUG68_POINTS - IBUG68_JAW: IBUG68_GROUPS[1:]}.get(n_points)
    if groups is None:
        return keep
    lower = {str(k).lower(): v for k, v in labels.items()}
    parts = []
    for name, size, aliases in groups:
        mask = next((lower[a] for a in (name,) + aliases if a in lower), None)
        if mask is None or len(mask) != size:
            return keep
        parts.append(np.asarray(mask, np.int64))
    order = np.concatenate(parts)
    return order if np.array_equal(np.sort(order), keep) else keep


def ibug51_to_68(points: np.ndarray) -> np.ndarray:
    """(51, d) inner iBUG points as the (68, d) iBUG points, the 17 jaw rows NaN (missing)."""
    points = np.asarray(points, np.float64)
    out = np.full((IBUG68_POINTS,) + points.shape[1:], np.nan)
    out[IBUG68_JAW:] = points
    return out


def check_landmark_set(landmark_set: str) -> str:
    """``landmark_set`` if it is "auto" or a name in LANDMARK_FILE_SETS, else an InputError saying which are."""
    if landmark_set != "auto" and landmark_set not in LANDMARK_FILE_SETS:
        raise InputError(f"landmark_set={landmark_set!r}: use 'auto' (by the count), "
                         + " or ".join(repr(k) for k in LANDMARK_FILE_SETS))
    return landmark_set


def as_ibug68(path: str, points: np.ndarray, landmark_set: str = "auto", purpose: str = "registration") -> np.ndarray:
    """A file's (L, d) points as the (68, d) iBUG points: ``landmark_set`` "ibug68" (68 points),
    "ibug51" (51: NaN jaw rows added) or "auto" (either, by the count). Any other count is an
    InputError naming ``path``, the count and the sets accepted (``purpose`` needs them)."""
    check_landmark_set(landmark_set)
    n = len(points)
    name = landmark_set if landmark_set != "auto" else next(
        (k for k, (count, _) in LANDMARK_FILE_SETS.items() if count == n), None)
    if name is None:
        accepted = " or ".join(f"{what} (landmark set {k})" for k, (_, what) in LANDMARK_FILE_SETS.items())
        raise InputError(f"{path}: has {n} landmarks; {purpose} needs {accepted}; NaN or null for a missing one",
                         path)
    count, what = LANDMARK_FILE_SETS[name]
    if count != n:
        accepted = ", ".join(f"{k} ({c})" for k, (c, _) in LANDMARK_FILE_SETS.items())
        raise InputError(f"{path}: has {n} landmarks, but landmark set {name} is {what}; the sets accepted: "
                         f"{accepted}, or auto to tell them by the count", path)
    return points if name == "ibug68" else ibug51_to_68(points)


def read_scan_landmarks(path: str | os.PathLike, scan_vertices: np.ndarray | None = None,
                        landmark_set: str = "auto",
                        min_present: int = REGISTRATION_MIN_LANDMARKS) -> np.ndarray:
    """(68, 3) float64 iBUG landmark points from a file, in the scan's units, NaN rows where missing.

    ``.ljson`` (menpo; put in iBUG order by its labels, see ``ibug_order``), ``.bnd``
    (rejected: 83 BU-3DFE points, not the iBUG ones), else CSV / text / JSON (``read_landmarks``): rows
    of x y z, or vertex indices into ``scan_vertices``; a missing point (or index) as the module
    docstring says. The file holds the 68 iBUG points or the 51 without the jaw (``landmark_set``,
    see ``as_ibug68``); at least ``min_present`` must be present. Raises MissingFileError, FileError
    or InputError naming the file."""
    check_landmark_set(landmark_set)
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MissingFileError(f"{path}: no such landmark file", path)
    lower = path.lower()
    if lower.endswith(".ljson"):
        lms = read_ljson(path)
        pts = lms.points[ibug_order(lms.labels, len(lms.points))]
    elif lower.endswith(".bnd"):
        pts = read_bnd(path).points
    elif lower.endswith(".pts"):
        raise InputError(f"{path}: .pts files hold 2D image points; registration needs 3D points on the scan", path)
    else:
        pts = _scan_points(path, scan_vertices)
    pts = np.asarray(pts, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{path}: landmarks must be 3D points (x y z); got shape {pts.shape}", path)
    pts = as_ibug68(path, pts, landmark_set, "registration")
    present = int(np.isfinite(pts).all(1).sum())
    if present < min_present:
        raise InputError(f"{path}: {present} of the {IBUG68_POINTS} landmarks are present (the others missing); "
                         f"registration needs at least {min_present}", path)
    return pts


@_file_errors
def _scan_points(path: str, scan_vertices: np.ndarray | None) -> np.ndarray:
    """A CSV / text / JSON landmark file's (L, 3) points, vertex indices looked up in ``scan_vertices``
    (a missing index: a NaN row)."""
    _require_file(path, "landmark")
    rows, what = _user_rows(path)
    values = _checked(path, rows, what, missing_indices=True)
    if values.ndim == 2:
        return values
    if scan_vertices is None:
        raise InputError(f"{path}: holds vertex indices; give the scan to look them up", path)
    present = ~np.isnan(values)
    indices = values[present].astype(np.int64)
    if indices.size and indices.max() >= len(scan_vertices):
        raise InputError(f"{path}: vertex index {int(indices.max())} is outside the scan's "
                         f"{len(scan_vertices)} vertices", path)
    pts = np.full((len(values), 3), np.nan)
    pts[present] = np.asarray(scan_vertices, np.float64)[indices]
    return pts


@_file_errors
def read_image_landmarks(path: str | os.PathLike, landmark_set: str = "auto") -> np.ndarray:
    """(68, 2) float64 iBUG image landmarks in pixels (u right, v down), NaN rows where missing.

    ``.pts`` (iBUG; ``nan nan`` for a missing point), ``.ljson`` (menpo, 2D points, stored (y, x) as
    menpo's images are, put in iBUG order by its labels; ``null`` points are missing), ``.json`` (a
    list of ``[x, y]`` or ``null``, or an object with ``"points"`` holding one), else CSV / text: rows
    of ``x y`` (a missing point as the module docstring says; a first line of column names is
    skipped). The file holds the 68 iBUG points or the 51 without the jaw (``landmark_set``, see
    ``as_ibug68``). Raises MissingFileError, FileError or InputError naming the file."""
    check_landmark_set(landmark_set)
    _require_file(path, "landmark")
    lower = path.lower()
    if lower.endswith(".pts"):
        pts = read_pts(path).points
    elif lower.endswith(".ljson"):
        lms = read_ljson(path)
        pts = lms.points[ibug_order(lms.labels, len(lms.points))]
        if pts.ndim == 2 and pts.shape[1] == 2:
            pts = pts[:, ::-1].copy()  # menpo keeps image points as (row, column), i.e. (y, x)
    elif lower.endswith(".json"):
        pts = _checked(path, _json_rows(path), "entry", dims=2)
    else:
        pts = _checked(path, list(_number_rows(path, lambda lineno, fields: lineno == 1)), "line", dims=2)
    pts = np.asarray(pts, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InputError(f"{path}: image landmarks must be 2D points (x y), one per row; got shape {pts.shape}",
                         path)
    return as_ibug68(path, pts, landmark_set, "a photo")


def write_image_landmarks(path: str | os.PathLike, points: np.ndarray) -> None:
    """Write (68, 2) pixel landmarks (NaN rows: missing) to ``path``, atomically: an iBUG ``.pts``
    (which has no missing points: InputError when some are) or a ``.json`` list of ``[x, y]`` /
    ``null``. Coordinates are written as Python's repr, which reads back exactly."""
    path = os.fspath(path)
    pts = np.asarray(points, np.float64)
    if pts.shape != (IBUG68_POINTS, 2):
        raise InputError(f"{path}: need the {IBUG68_POINTS} iBUG landmarks as x y pixels, got shape {pts.shape}", path)
    missing = np.isnan(pts).any(1)
    if np.isinf(pts).any():
        raise InputError(f"{path}: a landmark is infinite", path)
    lower = path.lower()
    if lower.endswith(".pts"):
        if missing.any():
            raise InputError(f"{path}: {int(missing.sum())} of {IBUG68_POINTS} landmarks are missing (first "
                             f"{int(np.flatnonzero(missing)[0])}): other tools read a .pts as 68 points, "
                             f"none missing; save as .json, which keeps them as null", path)
        rows = "".join(f"{x!r} {y!r}\n" for x, y in pts.tolist())
        text = f"version: 1\nn_points: {IBUG68_POINTS}\n{{\n{rows}}}\n"
    elif lower.endswith(".json"):
        text = json.dumps([None if m else p for p, m in zip(pts.tolist(), missing, strict=True)]) + "\n"
    else:
        raise InputError(f"{path}: landmarks are saved as .pts (all {IBUG68_POINTS}) or .json (any)", path)
    with atomic_file(path) as fh:
        fh.write(text.encode("utf-8"))
