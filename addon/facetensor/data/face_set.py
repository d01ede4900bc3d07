"""A set of faces in correspondence with their labels: the hand-off to the models.

A ``FaceSet`` holds faces on one topology with, per face, its subject,
expression (BU-3DFE code) and intensity level. The simulated set
(the lab's simulator, lab/ in a checkout) produces one; so does a registered set of real
scans (``RegisteredSet.face_set``). The ``train-*`` commands read a written
one back with ``read_face_set``.

A written set is a folder: one mesh per face, ``manifest.csv`` in the data-set
manifest schema that ``facetensor.io.dataset.read_dataset`` reads (columns
``MANIFEST_COLUMNS``), and optionally ``simulation.json`` (how it was made)
and ``weights.npz`` (the simulation's weights). Formats: docs/dataset.md.
"""
from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.dataset import read_dataset
from . import facs

MANIFEST = "manifest.csv"
MANIFEST_COLUMNS = ("file", "subject", "expression", "level", "units")  # read_dataset's columns
PARAMS_JSON = "simulation.json"
WEIGHTS_NPZ = "weights.npz"


@dataclass
class FaceSet:
    """Faces in correspondence plus their labels.

    ``vertices`` float32 (n_faces, n_vertices, 3), in ``params['units']``
    (centimetres for the ICT topology); ``subject``, ``expression`` (str
    arrays, BU-3DFE codes), ``level`` (int, 0 for neutral) and
    ``subject_index`` (into ``subjects``) per face; ``mesh`` the topology;
    ``params`` how the set was made (``params['simulated']`` True for the
    simulated set).  A simulated set also has ``identity_weights``
    (n_subjects, n_identity); ``au_weights`` float32 (n_faces, n_au, 2)
    left/right weights of the AUs ``au_names``; ``shape_weights`` float32
    (n_faces, n_shapes) the ICT expression weights of ``shape_names``;
    ``style`` per-subject arrays (``log_gain``, ``asymmetry`` (n_subjects,
    n_au), ``ramp_exponent``).  Other sets lack them (None, empty).
    """

    vertices: np.ndarray | None
    subject: np.ndarray
    expression: np.ndarray
    level: np.ndarray
    subjects: list[str]
    subject_index: np.ndarray
    mesh: object
    identity_weights: np.ndarray | None = None
    au_names: list[str] = field(default_factory=list)
    au_weights: np.ndarray | None = None
    shape_names: list[str] = field(default_factory=list)
    shape_weights: np.ndarray | None = None
    params: dict = field(default_factory=dict)
    style: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.subject.shape[0])

    @property
    def n_faces(self) -> int:
        return len(self)

    @property
    def n_vertices(self) -> int:
        return int(self.mesh.n_vertices)

    def __repr__(self) -> str:
        kind = ", SIMULATED" if self.params.get("simulated") else ""
        return (f"FaceSet({len(self)} faces, {len(self.subjects)} subjects, "
                f"{self.n_vertices} vertices{kind})")

    def names(self) -> list[str]:
        """BU-3DFE-style names: ``S0001_HA04``, neutral ``S0001_NE00``."""
        return [f"{s}_{e}{int(l):02d}" for s, e, l in zip(self.subject, self.expression, self.level, strict=False)]

    def select(self, expression=None, level=None, subjects=None) -> np.ndarray:
        """Indices of the faces matching all the given criteria, in order.

        Each criterion is one value or several: ``expression`` codes
        (``"HA"``), ``level`` ints, ``subjects`` ids (``"S0001"``) or
        subject indices (ints).
        """
        keep = np.ones(len(self), bool)
        if expression is not None:
            codes = [expression] if isinstance(expression, str) else list(expression)
            unknown = [c for c in codes if c not in facs.EXPRESSIONS]
            if unknown:
                raise KeyError(f"unknown expression codes {unknown}; known: "
                               f"{', '.join(facs.EXPRESSIONS)}")
            keep &= np.isin(self.expression, codes)
        if level is not None:
            levels = [level] if np.ndim(level) == 0 else list(level)
            keep &= np.isin(self.level, levels)
        if subjects is not None:
            subs = [subjects] if isinstance(subjects, (str, int, np.integer)) else list(subjects)
            ids = []
            for s in subs:
                if isinstance(s, (int, np.integer)):
                    if not 0 <= s < len(self.subjects):
                        raise IndexError(f"subject index {s} outside 0..{len(self.subjects) - 1}")
                    ids.append(self.subjects[s])
                elif s in self.subjects:
                    ids.append(s)
                else:
                    raise KeyError(f"no subject {s!r} in this set")
            keep &= np.isin(self.subject, ids)
        return np.flatnonzero(keep)

    def subset(self, indices) -> FaceSet:
        """The faces ``indices`` (e.g. from ``select``), as a new set."""
        idx = np.asarray(indices)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        used = sorted(set(self.subject_index[idx].tolist()))
        remap = {old: new for new, old in enumerate(used)}

        def rows(a, i):
            return None if a is None else a[i]

        return replace(
            self,
            vertices=rows(self.vertices, idx),
            subject=self.subject[idx], expression=self.expression[idx], level=self.level[idx],
            subjects=[self.subjects[i] for i in used],
            subject_index=np.array([remap[i] for i in self.subject_index[idx].tolist()], np.int64),
            identity_weights=rows(self.identity_weights, used),
            au_weights=rows(self.au_weights, idx), shape_weights=rows(self.shape_weights, idx),
            style={k: v[used] for k, v in self.style.items()},
            params=dict(self.params),
        )

    def write(self, folder: str | os.PathLike, format: str = "ply",
              overwrite: bool = False) -> Path:
        """Write one mesh per face, ``manifest.csv``, ``simulation.json`` and
        ``weights.npz`` into ``folder``; returns the manifest's path.

        Meshes go to ``<folder>/<subject>/<name>.<format>`` (``ply``: binary,
        no UVs; ``obj``: text with UVs, about 2.5 MB per full head).
        """
        folder = prepare_folder(folder, overwrite)
        rows = write_meshes(self, folder, format)
        return write_index(folder, self, rows, format)


# --- writing ---------------------------------------------------------------------

def prepare_folder(folder, overwrite: bool) -> Path:
    """The folder to write a set into, made if needed; FileExistsError when it holds a set and not ``overwrite``."""
    folder = Path(os.fspath(folder))
    if (folder / MANIFEST).exists() and not overwrite:
        raise FileExistsError(f"{folder / MANIFEST} exists; pass overwrite=True (--overwrite) "
                              f"to write over it")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def write_meshes(faces: FaceSet, folder: Path, format: str) -> list[tuple]:
    """One mesh file per face; returns the manifest rows (``MANIFEST_COLUMNS``)."""
    from ..io.mesh import write_mesh  # needs the native core

    if format not in ("ply", "obj"):
        raise InputError(f"format must be 'ply' or 'obj', not {format!r}")
    if faces.vertices is None:
        raise InputError("this set has no vertices to write")
    units = faces.params.get("units", "")
    rows = []
    for i, name in enumerate(faces.names()):
        rel = f"{faces.subject[i]}/{name}.{format}"
        path = folder / rel
        path.parent.mkdir(exist_ok=True)
        write_mesh(path, faces.mesh.with_vertices(faces.vertices[i], source=str(path)))
        rows.append((rel, str(faces.subject[i]), str(faces.expression[i]), int(faces.level[i]), units))
    return rows


def write_index(folder: Path, faces: FaceSet, rows, format: str) -> Path:
    """``manifest.csv`` of ``rows``, ``simulation.json`` (the params) and ``weights.npz``."""
    manifest = folder / MANIFEST
    with open(manifest, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(MANIFEST_COLUMNS)
        w.writerows(rows)
    params = dict(faces.params, mesh_format=format, n_faces=len(rows),
                  manifest=MANIFEST, weights=WEIGHTS_NPZ)
    with open(folder / PARAMS_JSON, "w", encoding="utf-8") as f:
        json.dump(params, f, indent=2)
        f.write("\n")
    arrays = {
        "subjects": np.array(faces.subjects, dtype="<U5"),
        "identity_weights": faces.identity_weights,
        "au_names": np.array(faces.au_names), "au_weights": faces.au_weights,
        "shape_names": np.array(faces.shape_names), "shape_weights": faces.shape_weights,
    }
    arrays.update({f"style_{k}": v for k, v in faces.style.items()})
    np.savez(folder / WEIGHTS_NPZ, **{k: v for k, v in arrays.items() if v is not None})
    return manifest


# --- reading back ------------------------------------------------------------------

def read_face_set(folder: str | os.PathLike) -> FaceSet:
    """Read a written set (``FaceSet.write``, the lab's ``simulate`` command) back.

    The manifest is read by ``read_dataset`` (its errors name the manifest
    line); every listed file must exist and have the same vertex count.
    ``mesh`` is the topology of the first file (PLY files carry no UVs). The
    weights come from ``weights.npz`` when it is present and matches the
    manifest.
    """
    folder = Path(os.fspath(folder))
    manifest = folder / MANIFEST
    if not manifest.is_file():
        raise FileNotFoundError(f"{manifest} not found: not a folder of a written face set")
    records = read_dataset(folder, manifest=MANIFEST)
    template, vertices = _read_meshes(records, manifest)
    subject = np.array([r.subject for r in records])
    subjects = list(dict.fromkeys(subject.tolist()))
    index = {s: i for i, s in enumerate(subjects)}
    faces = FaceSet(
        vertices=vertices, subject=subject, expression=np.array([r.expression for r in records]),
        level=np.array([r.level for r in records], np.int64), subjects=subjects,
        subject_index=np.array([index[s] for s in subject.tolist()], np.int64),
        mesh=template, params=_read_params(folder))
    if (folder / WEIGHTS_NPZ).is_file():
        _read_weights(faces, folder / WEIGHTS_NPZ, manifest)
    return faces


def _read_meshes(records, manifest: Path):
    """(the first mesh, float32 (n_faces, n_vertices, 3)): every listed mesh, all of one vertex count."""
    from ..io.mesh import read_mesh  # needs the native core

    template = None
    vertices = None
    for i, record in enumerate(records):
        try:
            m = read_mesh(record.path)
        except Exception as e:
            raise InputError(f"{record.path} (listed in {manifest}): cannot read mesh: {e}", path=record.path) from e
        if template is None:
            template = m
            vertices = np.empty((len(records), m.n_vertices, 3), np.float32)
        elif m.n_vertices != template.n_vertices:
            raise InputError(f"{record.path} (listed in {manifest}) has {m.n_vertices} vertices, "
                             f"{records[0].path} has {template.n_vertices}", path=record.path)
        vertices[i] = m.vertices
    return template, vertices


def _read_params(folder: Path) -> dict:
    """``simulation.json``, or {} without one."""
    if not (folder / PARAMS_JSON).is_file():
        return {}
    with open(folder / PARAMS_JSON, encoding="utf-8") as f:
        try:
            return json.load(f)
        except json.JSONDecodeError as e:
            raise InputError(f"{folder / PARAMS_JSON}: not valid JSON ({e})", path=folder / PARAMS_JSON) from None


def _read_weights(faces: FaceSet, wpath: Path, manifest: Path) -> None:
    """The simulation's weights from ``weights.npz`` into ``faces``, checked against the manifest."""
    with np.load(wpath, allow_pickle=False) as z:
        w = {k: z[k] for k in z.files}
    if [str(s) for s in w.get("subjects", [])] != faces.subjects:
        raise InputError(f"{wpath}: its subjects do not match {manifest}", path=wpath)
    for k in ("au_weights", "shape_weights"):
        if k in w and w[k].shape[0] != len(faces.subject):
            raise InputError(f"{wpath}: {k} has {w[k].shape[0]} rows, {manifest} lists "
                             f"{len(faces.subject)} faces", path=wpath)
    faces.identity_weights = w.get("identity_weights")
    faces.au_weights = w.get("au_weights")
    faces.shape_weights = w.get("shape_weights")
    if "au_names" in w:
        faces.au_names = [str(s) for s in w["au_names"]]
    if "shape_names" in w:
        faces.shape_names = [str(s) for s in w["shape_names"]]
    faces.style = {k[len("style_"):]: v for k, v in w.items() if k.startswith("style_")}
