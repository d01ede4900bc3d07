"""Polygon meshes as plain numpy arrays, read and written by the native core.

A mesh is stored the way Blender stores one: vertex positions, a flat list of
face corners (``face_indices``) and where each face starts in it
(``face_offsets``, length faces + 1), so quads, triangles and n-gons coexist
without padding.  UVs, when present, are per corner (Blender's loop UVs),
because a vertex on a UV seam has more than one.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from .. import _native


@dataclass(frozen=True)
class Mesh:
    vertices: np.ndarray  # (n, 3) float64
    face_indices: np.ndarray  # (k,) int32, vertex index of every face corner
    face_offsets: np.ndarray  # (m + 1,) int32, face f is corners [off[f], off[f+1])
    uvs: Optional[np.ndarray] = None  # (k, 2) float32 per corner, or None
    source: str = ""  # the file it came from, for error messages
    colors: Optional[np.ndarray] = None  # (n, 3) float32 per vertex (VRML files), or None

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.face_offsets.shape[0] - 1)

    def face_sizes(self) -> np.ndarray:
        return np.diff(self.face_offsets)

    def triangles(self) -> np.ndarray:
        """(t, 3) int32: every face split into a fan (corner 0, i, i + 1)."""
        sizes = self.face_sizes()
        starts = np.repeat(self.face_offsets[:-1], sizes - 2)
        step = np.arange(starts.size) - np.repeat(np.cumsum(sizes - 2) - (sizes - 2), sizes - 2)
        first = self.face_indices[starts]
        return np.stack([first, self.face_indices[starts + step + 1], self.face_indices[starts + step + 2]],
                        axis=1).astype(np.int32)

    def with_vertices(self, vertices: np.ndarray, source: str = "") -> "Mesh":
        """The same topology and UVs with other vertex positions."""
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        if vertices.shape != self.vertices.shape:
            raise ValueError(
                f"vertex array has shape {vertices.shape}, mesh "
                f"{self.source or '(in memory)'} needs {self.vertices.shape}")
        return replace(self, vertices=vertices, source=source)

    def crop_prefix(self, n_vertices: int) -> "Mesh":
        """Keep vertices [0, n_vertices) and the faces made only of them.

        The ICT regions are index ranges starting at 0 (face area 0-9408),
        so a prefix crop needs no re-indexing.
        """
        if not 0 < n_vertices <= self.n_vertices:
            raise ValueError(f"cannot crop {self.n_vertices} vertices to {n_vertices}")
        sizes = self.face_sizes()
        face_of_corner = np.repeat(np.arange(self.n_faces), sizes)
        bad = np.zeros(self.n_faces, bool)
        np.logical_or.at(bad, face_of_corner, self.face_indices >= n_vertices)
        keep_corner = ~bad[face_of_corner]
        new_sizes = sizes[~bad]
        offsets = np.zeros(new_sizes.size + 1, np.int32)
        np.cumsum(new_sizes, out=offsets[1:])
        return Mesh(
            vertices=self.vertices[:n_vertices].copy(),
            face_indices=self.face_indices[keep_corner].copy(),
            face_offsets=offsets,
            uvs=None if self.uvs is None else self.uvs[keep_corner].copy(),
            source=self.source,
            colors=None if self.colors is None else self.colors[:n_vertices].copy(),
        )


def read_mesh(path: str | os.PathLike, triangulate: bool = False) -> Mesh:
    """Read an OBJ, PLY, OFF or STL file (through OpenMesh) or a VRML 2.0
    ``.wrl``/``.vrml`` file (its IndexedFaceSets), vertices in file order.

    Quads and n-gons are kept unless ``triangulate``. ``colors`` is set when a
    VRML file has per-vertex colours. Raises FileNotFoundError
    for a missing file and ValueError, naming the file, for malformed content.
    """
    path = os.fspath(path)
    V, idx, off, uv, colors = _native.io.read_mesh(path, triangulate)
    return Mesh(V, idx, off, uv if uv.size else None, path, colors if colors.size else None)


read_obj = read_mesh


def write_mesh(path: str | os.PathLike, mesh: Mesh) -> None:
    """Write ``mesh`` as OBJ (text, with UVs) or PLY (binary), by the file's ending."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    uvs = mesh.uvs if mesh.uvs is not None else np.zeros((0, 2), np.float32)
    if ext == ".obj":
        _native.io.write_obj(path, mesh.vertices, mesh.face_indices, mesh.face_offsets, uvs)
    elif ext == ".ply":
        _native.io.write_ply(path, mesh.vertices, mesh.face_indices, mesh.face_offsets)
    else:
        raise ValueError(f"{path}: unknown mesh format {ext!r} (use .obj or .ply)")
