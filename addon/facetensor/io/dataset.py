"""A data set of face scans: which file is which subject, expression and level.

``read_dataset(folder)`` reads a manifest (``manifest.csv`` or
``manifest.json`` in the folder, or one given by path) or, without one,
finds every mesh file under the folder whose name follows BU-3DFE's naming
(``F0001_AN01WH_F3D.wrl``, ``S0001_HA04.ply``). Landmarks are found beside a
scan under the same stem. Formats: docs/dataset.md. bpy-free.
"""
from __future__ import annotations

import csv
import fnmatch
import json
import os
from collections.abc import Iterable
from dataclasses import dataclass

from ..errors import InputError
from ..units import UNITS
from . import bu3dfe
from .mesh import MESH_EXTENSIONS  # what read_mesh reads

# Searched beside a scan, in this order: 3D point files the registration can use first, then
# BU-3DFE's .bnd (83 points) and iBUG's 2D .pts, kept as the record's landmarks for other uses.
LANDMARK_EXTENSIONS = (".ljson", ".csv", ".json", ".bnd", ".pts")
MANIFEST_NAMES = ("manifest.csv", "manifest.json")
MANIFEST_FORMAT = "facetensor-dataset"
MANIFEST_VERSION = 1
COLUMNS = ("file", "subject", "expression", "level", "landmarks", "units")


@dataclass(frozen=True)
class ScanRecord:
    """One scan of a data set: its mesh file, labels, landmark file and units."""
    path: str                              # the mesh file
    subject: str
    expression: str                        # BU-3DFE code: NE AN DI FE HA SA SU
    level: int                             # 0 for neutral, 1-4
    landmarks_path: str | None = None
    units: str | None = None            # "mm", "cm", "m", or None: detect later
    landmark_set: str = "auto"             # the landmark file's points: "ibug68", "ibug51", or "auto" by their count


class Dataset(list):
    """A list of ScanRecord; ``skipped`` holds the mesh files (folder scans only)
    left out because their names do not parse, ``source`` the folder or manifest."""

    def __init__(self, records: Iterable[ScanRecord] = (), skipped: Iterable[str] = (), source: str = ""):
        super().__init__(records)
        self.skipped: list[str] = list(skipped)
        self.source = source


def read_dataset(path: str | os.PathLike, manifest: str | os.PathLike | None = None,
                 pattern: str | None = None, strict: bool = False) -> Dataset:
    """The scans of the data set in folder ``path``, sorted as listed (manifest) or by path.

    ``manifest``: a manifest file (CSV or JSON), relative to ``path`` or absolute; by
    default ``path``/manifest.csv or manifest.json when there is one. ``path`` may
    also be a manifest file itself. ``pattern``: keep only files whose name matches
    this glob pattern (e.g. ``"*_F3D.wrl"``). Without a manifest, files whose names do
    not parse are skipped (listed in ``.skipped``), or with ``strict`` raise.
    Raises FileNotFoundError / ValueError naming the file (and manifest line) at fault.
    """
    path = os.fspath(path)
    if os.path.isfile(path) and manifest is None and path.lower().endswith((".csv", ".json")):
        path, manifest = os.path.dirname(os.path.abspath(path)), path
    if not os.path.isdir(path):
        raise FileNotFoundError(f"{path}: no such data-set folder")
    folder = os.path.abspath(path)
    if manifest is None:
        found = [os.path.join(folder, n) for n in MANIFEST_NAMES if os.path.isfile(os.path.join(folder, n))]
        if len(found) > 1:
            raise InputError(f"{folder}: has both manifest.csv and manifest.json; pass manifest= to choose one",
                             path=folder)
        manifest = found[0] if found else None
    if manifest is not None:
        manifest = os.path.join(folder, os.fspath(manifest))
        if not os.path.isfile(manifest):
            raise FileNotFoundError(f"{manifest}: no such manifest file")
        return _from_manifest(folder, manifest, pattern)
    return _from_folder(folder, pattern, strict)


# --- without a manifest ----------------------------------------------------------

def _mesh_files(folder: str) -> list[str]:
    out = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        out += [os.path.join(root, f) for f in files
                if f.lower().endswith(MESH_EXTENSIONS) and not f.startswith(".")]
    return sorted(out, key=lambda p: os.path.relpath(p, folder))


def _from_folder(folder: str, pattern: str | None, strict: bool) -> Dataset:
    records, skipped, seen = [], [], {}
    for file in _mesh_files(folder):
        if pattern and not fnmatch.fnmatch(os.path.basename(file), pattern):
            continue
        try:
            name = bu3dfe.parse_face_name(file)
        except ValueError as e:
            if strict:
                raise InputError(f"{e} (strict=True: every mesh file in {folder} must have such a name)") from None
            skipped.append(file)
            continue
        key = tuple(name)
        if key in seen:
            raise InputError(f"{file}: duplicate scan of {_describe(key)}, already given by {seen[key]} "
                             f"(choose one with pattern=, e.g. '*_F3D.wrl', or a manifest)", path=file)
        seen[key] = file
        records.append(ScanRecord(file, name.subject, name.expression, name.level, _landmarks_beside(file)))
    if not records:
        why = f" ({len(skipped)} mesh files skipped: names not like F0001_AN01WH_F3D.wrl)" if skipped else ""
        raise InputError(f"{folder}: empty data set, no mesh files with BU-3DFE-style names"
                         f"{' matching ' + repr(pattern) if pattern else ''}{why}", path=folder)
    return Dataset(records, skipped, folder)


def _landmarks_beside(file: str) -> str | None:
    stem = os.path.splitext(file)[0]
    for ext in LANDMARK_EXTENSIONS:
        for candidate in (stem + ext, stem + ext.upper()):
            if os.path.isfile(candidate):
                return candidate
    return None


def _describe(key) -> str:
    subject, expression, level = key
    return f"subject {subject}, {expression} level {level}"


# --- manifests -------------------------------------------------------------------

class _RowFault:
    """Raises the error of one manifest row: "{manifest}: {where}: {problem}" (an InputError naming the
    manifest, or ``error``, e.g. FileNotFoundError for a listed file that is not there)."""

    def __init__(self, manifest: str, where: str):
        self.manifest, self.where = manifest, where

    def __call__(self, problem: str, error=InputError):
        message = f"{self.manifest}: {self.where}: {problem}"
        raise error(message, path=self.manifest) if error is InputError else error(message)


def _from_manifest(folder: str, manifest: str, pattern: str | None) -> Dataset:
    if manifest.lower().endswith(".json"):
        rows = _json_rows(manifest)
    elif manifest.lower().endswith(".csv"):
        rows = _csv_rows(manifest)
    else:
        raise InputError(f"{manifest}: a manifest must be .csv or .json", path=manifest)
    records, seen = [], {}
    for where, row in rows:
        fail = _RowFault(manifest, where)
        record = _manifest_record(folder, row, pattern, fail)
        if record is None:
            continue
        key = (record.subject, record.expression, record.level)
        if key in seen:
            fail(f"duplicate scan of {_describe(key)}: {row.get('file')!r} and {seen[key]}")
        seen[key] = f"{row.get('file')!r} ({where})"
        records.append(record)
    if not records:
        fail_where = f" matching {pattern!r}" if pattern else ""
        raise InputError(f"{manifest}: empty data set, the manifest lists no scans{fail_where}", path=manifest)
    return Dataset(records, (), manifest)


def _manifest_record(folder: str, row: dict, pattern: str | None, fail: _RowFault) -> ScanRecord | None:
    """The scan one manifest row lists, checked; None when its file does not match ``pattern``."""
    file = row.get("file")
    if not file:
        fail("no 'file' given")
    if pattern and not fnmatch.fnmatch(os.path.basename(file), pattern):
        return None
    full = os.path.normpath(os.path.join(folder, file))
    if not os.path.isfile(full):
        fail(f"no such file {file!r} (looked for {full})", FileNotFoundError)
    if not full.lower().endswith(MESH_EXTENSIONS):
        fail(f"{file!r} is not a mesh file read_mesh reads ({', '.join(MESH_EXTENSIONS)})")
    subject, code, level = _row_labels(file, row, fail)
    landmarks = row.get("landmarks")
    if landmarks:
        lm = os.path.normpath(os.path.join(folder, landmarks))
        if not os.path.isfile(lm):
            fail(f"no such landmark file {landmarks!r} (looked for {lm})", FileNotFoundError)
    else:
        lm = _landmarks_beside(full)
    units = row.get("units") or None
    if units is not None and str(units).strip().lower() not in UNITS:
        fail(f"unknown units {units!r} for {file!r} (use mm, cm or m, or leave it empty to detect)")
    units = None if units is None else str(units).strip().lower()
    return ScanRecord(full, subject, code, level, lm, units)


def _row_labels(file: str, row: dict, fail: _RowFault):
    """(subject, expression code, level) of a row: its columns, else what the file's name says."""
    subject, expression, level = row.get("subject"), row.get("expression"), row.get("level")
    if not subject or not expression or level in (None, ""):
        try:
            parsed = bu3dfe.parse_face_name(file)
        except ValueError as e:
            missing = [k for k, v in (("subject", subject), ("expression", expression), ("level", level))
                       if v in (None, "")]
            fail(f"no {'/'.join(missing)} given, and the file name cannot tell: {e}")
        subject = subject or parsed.subject
        expression = expression or parsed.expression
        level = parsed.level if level in (None, "") else level
    expression = str(expression).strip()
    try:
        code = bu3dfe.expression_code(expression)
    except ValueError:
        fail(f"unknown expression code {expression!r} for {file!r} "
             f"(known: {', '.join(bu3dfe.EXPRESSIONS)})")
    level = _row_level(level, file, fail)
    if (code == bu3dfe.NEUTRAL) != (level == 0) or not 0 <= level <= 4:
        fail(f"bad level {level} for {file!r}: {code} cannot be at level {level} "
             f"(neutral is 0, the others 1-4)")
    return str(subject).strip(), code, level


def _row_level(level, file: str, fail: _RowFault) -> int:
    """A manifest's level as a whole number (a CSV's text, a JSON number), or the row's error."""
    try:
        if isinstance(level, bool) or (isinstance(level, float) and level != int(level)):
            raise ValueError
        return int(str(level).strip()) if not isinstance(level, (int, float)) else int(level)
    except ValueError:
        fail(f"bad level {level!r} for {file!r} (a whole number: 0 for neutral, 1-4 for the others)")


def _csv_rows(manifest: str):
    with open(manifest, newline="", encoding="utf-8-sig") as fh:
        reader = csv.DictReader(fh)
        header = [h.strip().lower() for h in (reader.fieldnames or [])]
        if "file" not in header:
            raise InputError(f"{manifest}: line 1: the header needs a 'file' column "
                             f"(columns: {', '.join(COLUMNS)}), it has {reader.fieldnames}", path=manifest)
        unknown = [h for h in header if h not in COLUMNS]
        if unknown:
            raise InputError(f"{manifest}: line 1: unknown column(s) {', '.join(map(repr, unknown))} "
                             f"(known: {', '.join(COLUMNS)})", path=manifest)
        reader.fieldnames = header
        rows = []
        for row in reader:
            if None in row:
                raise InputError(f"{manifest}: line {reader.line_num}: more cells than the header has columns",
                                 path=manifest)
            values = {k: (v or "").strip() for k, v in row.items()}
            if not any(values.values()):
                continue  # a blank line
            rows.append((f"line {reader.line_num}", values))
    return rows


def _json_rows(manifest: str):
    try:
        with open(manifest, encoding="utf-8") as fh:
            data = json.load(fh)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{manifest}: not valid JSON ({e})", path=manifest) from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise InputError(f"{manifest}: not a data-set manifest (needs \"format\": \"{MANIFEST_FORMAT}\")",
                         path=manifest)
    if data.get("version") != MANIFEST_VERSION:
        raise InputError(f"{manifest}: manifest version {data.get('version')!r}; this reader knows version "
                         f"{MANIFEST_VERSION}", path=manifest)
    scans = data.get("scans")
    if not isinstance(scans, list):
        raise InputError(f"{manifest}: \"scans\" must be a list of {{\"file\": ...}} objects", path=manifest)
    rows = []
    for i, scan in enumerate(scans):
        if not isinstance(scan, dict):
            raise InputError(f"{manifest}: scans[{i}]: not an object with a \"file\"", path=manifest)
        unknown = [k for k in scan if k not in COLUMNS]
        if unknown:
            raise InputError(f"{manifest}: scans[{i}]: unknown key(s) {', '.join(map(repr, unknown))} "
                             f"(known: {', '.join(COLUMNS)})", path=manifest)
        rows.append((f"scans[{i}]", {k: ("" if v is None else v) for k, v in scan.items()}))
    return rows
