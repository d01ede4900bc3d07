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

import numpy as np

from .. import _native
from ..errors import InputError

# The suffixes read_mesh reads, lower case with the dot; the native reader's dispatch table is their one home.
MESH_EXTENSIONS: tuple[str, ...] = tuple(_native.io.mesh_extensions())


@dataclass(frozen=True)
class Mesh:
    """A polygon mesh as flat arrays (any face sizes), with optional per-corner UVs and vertex colours."""
    vertices: np.ndarray  # (n, 3) float64
    face_indices: np.ndarray  # (k,) int32, vertex index of every face corner
    face_offsets: np.ndarray  # (m + 1,) int32, face f is corners [off[f], off[f+1])
    uvs: np.ndarray | None = None  # (k, 2) float32 per corner, or None
    source: str = ""  # the file it came from, for error messages
    colors: np.ndarray | None = None  # (n, 3) float32 per vertex (VRML files), or None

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

    def with_vertices(self, vertices: np.ndarray, source: str = "") -> Mesh:
        """The same topology and UVs with other vertex positions."""
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        if vertices.shape != self.vertices.shape:
            raise InputError(
                f"vertex array has shape {vertices.shape}, mesh "
                f"{self.source or '(in memory)'} needs {self.vertices.shape}")
        return replace(self, vertices=vertices, source=source)

    def crop_prefix(self, n_vertices: int) -> Mesh:
        """Keep vertices [0, n_vertices) and the faces made only of them.

        The ICT regions are index ranges starting at 0 (face area 0-9408),
        so a prefix crop needs no re-indexing.
        """
        if not 0 < n_vertices <= self.n_vertices:
            raise InputError(f"cannot crop {self.n_vertices} vertices to {n_vertices}")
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
    """Read an OBJ, PLY, OFF or STL file (PLY and STL through OpenMesh) or a VRML 2.0
    ``.wrl``/``.vrml`` file (its IndexedFaceSets), vertices in file order.

    Quads and n-gons are kept unless ``triangulate``. Faces are read as the file
    has them, duplicate faces and faces with a repeated vertex included: the
    import (``clean_faces``) and the registration's cleaning remove them; other
    callers that need a valid surface should clean too. ``colors`` is set when a
    VRML file has per-vertex colours. Raises FileNotFoundError
    for a missing file and ValueError, naming the file, for malformed content.
    """
    path = os.fspath(path)
    V, idx, off, uv, colors = _native.io.read_mesh(path, triangulate)
    return Mesh(V, idx, off, uv if uv.size else None, path, colors if colors.size else None)


read_obj = read_mesh


def clean_faces(mesh: Mesh, relative_area: float = 1e-8) -> tuple[Mesh, dict[str, int]]:
    """``mesh`` without the faces Blender refuses as invalid geometry or that bound no surface, and
    the counts of what was removed: ``degenerate_faces`` (a repeated vertex, or an area below
    ``relative_area`` x the mean edge length squared), ``duplicate_faces`` (the same vertices as an
    earlier face, in any order; the first is kept) and ``unused_vertices`` (used only by
    faces removed; a vertex the file leaves loose stays, so the vertex order of a clean mesh holds).
    Quads and n-gons stay; what is kept keeps its order, UVs and colours; with nothing removed the
    mesh is returned as it is. Raises ValueError, naming the mesh's file, when no face is left."""
    empty_uvs, empty_colors = np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32)
    try:
        c = _native.preprocess.clean_faces(mesh.vertices, mesh.face_indices, mesh.face_offsets,
                                           empty_uvs if mesh.uvs is None else mesh.uvs,
                                           empty_colors if mesh.colors is None else mesh.colors, relative_area)
    except ValueError as e:
        raise InputError(f"{mesh.source or '(mesh in memory)'}: {e}", mesh.source or None) from None
    removed = {"degenerate_faces": int(c.degenerate_faces), "duplicate_faces": int(c.duplicate_faces),
               "unused_vertices": int(c.unused_vertices)}
    if not any(removed.values()):
        return mesh, removed
    return Mesh(np.array(c.vertices), np.array(c.face_indices), np.array(c.face_offsets),
                None if mesh.uvs is None else np.array(c.uvs), mesh.source,
                None if mesh.colors is None else np.array(c.colors)), removed


def describe_cleaning(removed: dict[str, int]) -> str:
    """'4 duplicate faces, 1 degenerate face and 2 unused vertices removed', or '' for nothing."""
    parts = [f"{n} {one if n == 1 else many}" for key, one, many in (
        ("duplicate_faces", "duplicate face", "duplicate faces"),
        ("degenerate_faces", "degenerate face", "degenerate faces"),
        ("unused_vertices", "unused vertex", "unused vertices")) if (n := removed.get(key, 0))]
    if not parts:
        return ""
    return (", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]) + " removed"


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
        raise InputError(f"{path}: unknown mesh format {ext!r} (use .obj or .ply)", path=path)
