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

import json
import os
import re
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

BND_POINTS = 83


@dataclass(frozen=True)
class Landmarks:
    points: np.ndarray                            # (L, 2) or (L, 3) float64; NaN where missing
    labels: dict = field(default_factory=dict)   # label -> point indices
    source: str = ""


MAX_BYTES = 64 * 2**20  # far more than any landmark file; a bigger one is not landmarks


def _require_file(path: str, what: str) -> None:
    """The file exists and looks like text: a landmark file is small, and never holds NUL bytes
    (checked on its start, so that a huge or all-zero file fails at once)."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no such {what} file")
    size = os.path.getsize(path)
    if size > MAX_BYTES:
        raise ValueError(f"{path}: {size} bytes, too large for a {what} file (at most {MAX_BYTES})")
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    nul = head.find(b"\0")
    if nul >= 0:
        raise ValueError(f"{path}: binary data (a NUL byte at byte {nul}), not a text {what} file")


def read_pts(path: str | os.PathLike) -> Landmarks:
    """An iBUG .pts file: (n_points, 2) pixel coordinates."""
    path = os.fspath(path)
    _require_file(path, "landmark")
    with open(path, encoding="utf-8", errors="replace") as fh:
        text = fh.read()
    m = re.search(r"n_points\s*:\s*(\d+)", text)
    body = re.search(r"\{(.*)\}", text, re.S)
    if not m or not body:
        raise ValueError(f"{path}: not an iBUG .pts file (needs an n_points header and a {{ }} block)")
    rows = []
    for i, line in enumerate(body.group(1).strip().splitlines(), 1):
        fields = line.split()
        try:
            if len(fields) != 2:
                raise ValueError
            rows.append([float(fields[0]), float(fields[1])])
        except ValueError:
            raise ValueError(f"{path}: point {i} is not two numbers: {line.strip()[:60]!r}") from None
    if len(rows) != int(m.group(1)):
        raise ValueError(f"{path}: the header says {m.group(1)} points, the file has {len(rows)}")
    points = np.array(rows, np.float64).reshape(-1, 2)
    if not np.isfinite(points).all():
        raise ValueError(f"{path}: a point has a NaN or infinite coordinate")
    return Landmarks(points, {}, path)


def read_ljson(path: str | os.PathLike, group: str | None = None) -> Landmarks:
    """A menpo .ljson file (version 2 or 3); ``group`` picks one of a version-3 file's groups."""
    path = os.fspath(path)
    _require_file(path, "landmark")
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a menpo .ljson file")
    if isinstance(data.get("groups"), dict):  # version 3
        groups = data["groups"]
        name = group or ("LJSON" if "LJSON" in groups else next(iter(groups), None))
        if name not in groups:
            raise ValueError(f"{path}: no landmark group {name!r} (groups: {', '.join(groups)})")
        data = groups[name]
    try:
        raw = data["landmarks"]["points"]
        points = np.array([[np.nan if v is None else float(v) for v in p] for p in raw], np.float64)
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{path}: no readable landmarks.points list") from None
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"{path}: points must all be 2D or all 3D")
    labels = {}
    for lab in data.get("labels", []):
        try:
            mask = [int(i) for i in lab.get("mask", [])]
        except (AttributeError, TypeError, ValueError):
            raise ValueError(f"{path}: a label is not {{\"label\": name, \"mask\": [point indices]}}: "
                             f"{str(lab)[:60]}") from None
        if any(i < 0 or i >= len(points) for i in mask):
            raise ValueError(f"{path}: label {lab.get('label')!r} refers to a point the file does not have")
        labels[str(lab.get("label"))] = mask
    return Landmarks(points, labels, path)


def read_bnd(path: str | os.PathLike) -> Landmarks:
    """A BU-3DFE .bnd file: the 83 feature points, (83, 3)."""
    path = os.fspath(path)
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
                raise ValueError(f"{path}: line {lineno} is not numbers: {line.strip()[:60]!r}") from None
            if len(values) not in (3, 4):
                raise ValueError(f"{path}: line {lineno} has {len(values)} numbers; expected x y z "
                                 "(optionally after a vertex index)")
            rows.append(values[-3:])
    if len(rows) != BND_POINTS:
        raise ValueError(f"{path}: a .bnd file has {BND_POINTS} points, this one {len(rows)}")
    points = np.array(rows, np.float64)
    if not np.isfinite(points).all():
        raise ValueError(f"{path}: a point has a NaN or infinite coordinate")
    return Landmarks(points, {}, path)


def read_landmarks(path: str | os.PathLike) -> np.ndarray:
    """(L,) int64 vertex indices or (L, 3) float64 points; errors name the file and line."""
    path = os.fspath(path)
    _require_file(path, "landmark")
    if path.lower().endswith(".json"):
        return _from_json(path)
    rows = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            fields = [f for f in re.split(r"[,\s;]+", text) if f]
            try:
                rows.append((lineno, [float(f) for f in fields]))
            except ValueError:
                if not rows and (lineno == 1 or all(re.match(r"^[A-Za-z_]", f) for f in fields)):
                    continue  # a header
                raise ValueError(f"{path}: line {lineno} is not numbers: {text[:60]!r}") from None
    return _checked(path, rows)


def _from_json(path: str) -> np.ndarray:
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    if isinstance(data, dict):
        data = data.get("vertices", data.get("points"))
    if not isinstance(data, list):
        raise ValueError(f"{path}: expected a list of vertex indices or of [x, y, z] points")
    rows = []
    for i, item in enumerate(data):
        values = item if isinstance(item, list) else [item]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            raise ValueError(f"{path}: landmark {i} is not numbers: {item!r}")
        rows.append((i + 1, [float(v) for v in values]))
    return _checked(path, rows, what="entry")


def _checked(path: str, rows, what: str = "line") -> np.ndarray:
    if not rows:
        raise ValueError(f"{path}: no landmarks in the file")
    widths = {len(r) for _, r in rows}
    if widths == {1}:
        values = np.array([r[0] for _, r in rows])
        bad = [n for (n, r) in rows if r[0] != int(r[0]) or r[0] < 0]
        if bad:
            raise ValueError(f"{path}: {what} {bad[0]} is not a vertex index (a whole number >= 0)")
        return values.astype(np.int64)
    if widths == {3}:
        points = np.array([r for _, r in rows], np.float64)
        bad = np.flatnonzero(~np.isfinite(points).all(1))
        if bad.size:
            raise ValueError(f"{path}: {what} {rows[bad[0]][0]} has a NaN or infinite coordinate")
        return points
    n, r = next((n, r) for n, r in rows if len(r) != len(rows[0][1]))
    raise ValueError(f"{path}: {what} {n} has {len(r)} values; every landmark needs 1 (a vertex index) "
                     f"or 3 (x y z), like the first")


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

    ``.ljson`` (menpo; put in iBUG order by its labels, see ``ibug68_order``), ``.bnd`` (rejected: 83 BU-3DFE points, not the 68
    iBUG ones), else CSV / text / JSON (``read_landmarks``): 68 rows of x y z,
    or 68 vertex indices into ``scan_vertices``. Raises FileNotFoundError or
    ValueError naming the file."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no such landmark file")
    lower = path.lower()
    if lower.endswith(".ljson"):
        lms = read_ljson(path)
        pts = lms.points[ibug68_order(lms.labels, len(lms.points))]
    elif lower.endswith(".bnd"):
        pts = read_bnd(path).points
    elif lower.endswith(".pts"):
        raise ValueError(f"{path}: .pts files hold 2D image points; registration needs 3D points on the scan")
    else:
        pts = read_landmarks(path)
        if pts.ndim == 1:  # vertex indices into the scan
            if scan_vertices is None:
                raise ValueError(f"{path}: holds vertex indices; give the scan to look them up")
            if pts.size and pts.max() >= len(scan_vertices):
                raise ValueError(f"{path}: vertex index {int(pts.max())} is outside the scan's "
                                 f"{len(scan_vertices)} vertices")
            pts = np.asarray(scan_vertices, np.float64)[pts]
    pts = np.asarray(pts, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{path}: landmarks must be 3D points (x y z); got shape {pts.shape}")
    if len(pts) != IBUG68_POINTS:
        raise ValueError(f"{path}: has {len(pts)} landmarks; registration needs the {IBUG68_POINTS} "
                         f"iBUG points, in their order")
    return pts
