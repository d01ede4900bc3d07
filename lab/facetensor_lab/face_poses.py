"""One real person's expressions on the ICT face area: the face-poses set.

The face-poses set (Sumner & Popović, *Deformation Transfer for Triangle
Meshes*, ACM TOG 23(3), 2004; scans by Vlasic, Brand, Pfister & Popović,
*Multilinear Models for Facial Synthesis*, SIGGRAPH 2004 sketch) is a neutral
reference and nine expressions of one real person, registrations of real
scans in one topology of their own (29,299 vertices, roughly cm). It is not in
this repository: it is found under ``$FACETENSOR_DATA`` (default
``../shared/data`` beside the checkout) as ``expressions/face-poses``.

Route (one registration, the set's own correspondence):

1. ``register_scan`` (defaults, no landmarks, units cm) puts the ICT face area
   onto the reference (neutral) mask;
2. each template vertex is bound to the reference surface (its closest
   triangle and barycentric coordinates). Vertices more than ``COVER_CM`` from
   the mask, or bound to a triangle on its border, are beyond the mask: the
   registration filled them in from the model, so they are "not covered" and
   left out of every measurement;
3. the binding is evaluated on each pose (the ten poses share the topology),
   moved into the template frame by the neutral's pose (scale removed, as
   ``Registration.normalised``), and each expression is aligned rigidly to the
   neutral on the template's stable vertices (``stable_vertices``), because the
   poses carry rigid head motion, then again on the 30 % of covered vertices
   the expression moved least (``align_rigidly``).

So the expressions are carried by the real data's own correspondence, not by
nine more registrations (which drift: issue 11, deliverable 1-3). The result
is cached as ``out/face-poses/registered.npz`` (never in the repository).
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DATA_ENV = "FACETENSOR_DATA"
FOLDER = Path("expressions") / "face-poses"
NPZ = "face-poses.npz"
REFERENCE_PLY = "face-reference.ply"
CACHE_VERSION = 2
COVER_CM = 0.1  # a template vertex within 1 mm of the real mask (and off its border) is covered
STABLE_FRACTION = 0.25  # the covered vertices the ICT's expression shapes move least start the alignment
ALIGN_KEEP, ALIGN_ROUNDS = 0.3, 5  # then the 30% of covered vertices the expression moved least, 5 times

# The nine expressions onto BU-3DFE's emotions, where the name and the face agree (docs/evaluation.md).
EMOTION_OF = {"smile": "HA", "grin": "HA", "laugh": "HA", "anger": "AN", "fury": "AN", "rage": "AN",
              "sad": "SA", "cry": "SA", "surprise": "SU"}

REPO_ROOT = Path(__file__).resolve().parents[2]


def data_root() -> Path:
    """``$FACETENSOR_DATA``, or ``../shared/data`` beside the checkout."""
    env = os.environ.get(DATA_ENV)
    return Path(env) if env else (REPO_ROOT.parent / "shared" / "data")


def find_face_poses(root: os.PathLike | None = None) -> Path | None:
    """The face-poses folder, or None when it is not there."""
    base = Path(root) if root is not None else data_root()
    folder = base / FOLDER if (base / FOLDER).is_dir() else base
    return folder if (folder / NPZ).is_file() else None


@dataclass(frozen=True)
class FacePoses:
    """The real set on the ICT face area, in the template frame (cm, scale removed).

    names : (10,) 'reference' then the nine expressions; faces : (10, n, 3), the
    bound template vertices on each pose, each expression rigidly aligned to the
    reference; covered : (n,) bool, the template vertices on the real mask;
    scale : the neutral registration's scale; source : the folder read."""
    names: tuple
    faces: np.ndarray
    covered: np.ndarray
    scale: float
    source: str

    @property
    def neutral(self) -> np.ndarray:
        return self.faces[0]

    def expression(self, name: str) -> np.ndarray:
        return self.faces[self.names.index(name)]

    @property
    def expressions(self) -> tuple:
        return self.names[1:]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def stable_vertices(ict, covered: np.ndarray, fraction: float = STABLE_FRACTION) -> np.ndarray:
    """The covered face-area vertices that the ICT's expression shapes move least
    (largest displacement over all its shapes): where the alignment of a pose starts."""
    n = covered.shape[0]
    motion = np.linalg.norm(ict.expression_deltas[:, :n], axis=2).max(axis=0)
    idx = np.flatnonzero(covered)
    keep = idx[np.argsort(motion[idx])[: max(10, int(fraction * len(idx)))]]
    return np.sort(keep)


def align_rigidly(face: np.ndarray, neutral: np.ndarray, covered: np.ndarray, start: np.ndarray,
                  keep: float = ALIGN_KEEP, rounds: int = ALIGN_ROUNDS) -> np.ndarray:
    """``face`` moved rigidly onto ``neutral``: first on the ``start`` vertices, then
    ``rounds`` times on the ``keep`` fraction of covered vertices that moved least
    (a trimmed fit: the skin this expression left in place, wherever it is)."""
    from facetensor import _native
    idx = np.flatnonzero(covered)
    sel = start
    for _ in range(rounds + 1):
        face = _native.register.procrustes(face[sel], neutral[sel], False).transform.apply(face)
        moved = np.linalg.norm(face[idx] - neutral[idx], axis=1)
        sel = idx[np.argsort(moved)[: max(10, int(keep * len(idx)))]]
    return face


def register_face_poses(ict, folder: os.PathLike, cache: os.PathLike | None = None,
                        progress=None) -> FacePoses:
    """Register the reference once, carry the template through the poses (module doc).
    ``cache``: an .npz to read when it matches the data and the template, else to write."""
    from facetensor import _native
    from facetensor.data.ict import FACE_AREA
    from facetensor.io.mesh import read_mesh
    from facetensor.io.npz import read_npz, write_npz
    from facetensor.registration import RegistrationOptions, ict_template, register_scan

    folder = Path(folder)
    key = f"v{CACHE_VERSION} {_sha(folder / NPZ)} {FACE_AREA}"
    if cache is not None and Path(cache).is_file():
        c = read_npz(cache, what="face-poses cache")
        if str(c["key"]) == key:
            return FacePoses(tuple(str(s) for s in c["names"]), c["faces"], c["covered"].astype(bool),
                             float(c["scale"]), str(folder))
    data = np.load(folder / NPZ, allow_pickle=False)
    names = tuple(str(s) for s in data["names"])
    poses, tris = np.asarray(data["vertices"], np.float64), np.asarray(data["faces"], np.int32)
    if progress:
        progress(f"registering the ICT face area onto {folder / REFERENCE_PLY} (no landmarks)")
    reg = register_scan(read_mesh(folder / REFERENCE_PLY), ict_template(ict),
                        options=RegistrationOptions(units="cm"))
    surface = _native.register.Surface(poses[0], tris)
    hit = surface.closest_points(reg.vertices, k=3)
    tri = tris[np.asarray(hit.triangles)]
    bary = np.asarray(hit.barycentric)
    border = np.asarray(surface.boundary)[tri].any(axis=1)
    covered = (np.asarray(hit.distances).ravel() < COVER_CM) & ~border
    # The binding on every pose, then into the template frame (the neutral's pose, scale removed).
    to_template = _native.core.Similarity(reg.rotation, reg.translation, reg.scale).inverse()
    bound = np.stack([np.einsum("tk,tkd->td", bary, p[tri]) for p in poses])
    faces = np.stack([to_template.apply(b) for b in bound])
    for i in range(1, len(faces)):
        faces[i] = align_rigidly(faces[i], faces[0], covered, stable_vertices(ict, covered))
    out = FacePoses(names, faces, covered, float(reg.scale), str(folder))
    if cache is not None:
        Path(cache).parent.mkdir(parents=True, exist_ok=True)
        write_npz(cache, {"key": np.array(key), "names": np.array(names), "faces": faces,
                          "covered": covered, "scale": np.array(reg.scale)})
    return out
