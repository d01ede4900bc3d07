"""Per-vertex colour of a scan, for the registration's colour cue (issue 11).

A scan's colour comes from its vertex colours (VRML/PLY ``Mesh.colors``) or from
its texture sampled at its UVs (OBJ + MTL ``map_Kd`` + a JPEG/PNG/PPM image;
OBJ UVs are per corner, averaged per vertex). ``colours_at`` carries colours
from a surface to points near it (the registered neutral's template vertices).
Colours are RGB in [0, 1]; the cue's search is in C++
(``NonrigidIcpOptions.colour_weight``, ``NearestNeighbours.query_with_colour``).
"""
from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from .. import _native
from ..colour_space import linear_to_srgb, srgb_to_linear  # noqa: F401 (blender/objects.py, registration.py import them here)
from ..errors import InputError, MissingFileError
from ..io.mesh import Mesh


def texture_path(obj_path: str) -> str | None:
    """The diffuse texture (``map_Kd``) of an OBJ's first material library, or None when the OBJ names
    no library or the library no texture. Raises MissingFileError naming a library or image that the
    files name but that does not exist."""
    library = None
    with open(obj_path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith("mtllib"):
                library = line.split(None, 1)[1].strip() if len(line.split(None, 1)) > 1 else None
                break
    if not library:
        return None
    library = os.path.join(os.path.dirname(obj_path), library)
    if not os.path.isfile(library):
        raise MissingFileError(f"{obj_path}: its material library {library} does not exist", path=library)
    with open(library, encoding="utf-8", errors="replace") as f:
        for line in f:
            parts = line.split(None, 1)
            if len(parts) == 2 and parts[0] == "map_Kd":
                image = os.path.join(os.path.dirname(library), parts[1].strip().split()[-1])
                if not os.path.isfile(image):
                    raise MissingFileError(f"{library}: its texture {image} does not exist", path=image)
                return image
    return None


def sample_texture(image: np.ndarray, uvs: np.ndarray) -> np.ndarray:
    """(k, 3) RGB in [0, 1]: ``image`` (H x W x C uint8, top row first, as ``read_image`` gives) sampled
    bilinearly at ``uvs`` (k, 2; OBJ convention: v = 0 at the bottom; clamped to the image's edge).
    Grey images give equal channels; alpha is dropped."""
    img = np.asarray(image)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[0] < 1 or img.shape[1] < 1:
        raise InputError(f"sample_texture: the image must be H x W (x C), got shape {np.shape(image)}")
    rgb = img[:, :, :3] if img.shape[2] >= 3 else np.repeat(img[:, :, :1], 3, axis=2)
    uv = np.asarray(uvs, np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2 or not np.isfinite(uv).all():
        raise InputError(f"sample_texture: the UVs must be finite k x 2, got shape {uv.shape}")
    h, w = rgb.shape[:2]
    # pixel centres at (i + 0.5) / w: u = 0 is the left edge, v = 0 the bottom one
    x = np.clip(uv[:, 0] * w - 0.5, 0, w - 1)
    y = np.clip((1 - uv[:, 1]) * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    px = rgb.astype(np.float64) / 255.0
    top = px[y0, x0] * (1 - fx) + px[y0, x1] * fx
    bottom = px[y1, x0] * (1 - fx) + px[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def vertex_colours(mesh: Mesh, texture: str | None = None) -> np.ndarray | None:
    """(n, 3) float64 RGB in [0, 1] per vertex of ``mesh``: its vertex colours when it has them, else its
    texture (``texture``, default the OBJ's ``map_Kd``) sampled at its per-corner UVs and averaged per
    vertex (a vertex no UV'd face uses gets the mean colour). None when the mesh has neither."""
    if mesh.colors is not None and texture is None:
        return check_colours(mesh.colors, mesh.n_vertices, f"{mesh.source or 'the mesh'}: its vertex colours")
    if mesh.uvs is None:
        return None
    if texture is None and mesh.source.lower().endswith(".obj") and os.path.isfile(mesh.source):
        texture = texture_path(mesh.source)
    if texture is None:
        return None
    corner = sample_texture(_native.reconstruct.read_image(str(texture)), mesh.uvs)
    index = np.asarray(mesh.face_indices, np.int64)
    if len(index) != len(corner):
        raise InputError(f"{mesh.source or 'the mesh'}: {len(corner)} UVs for {len(index)} face corners",
                         path=mesh.source or None)
    return corners_to_vertices(corner, index, mesh.n_vertices)


def corners_to_vertices(corner: np.ndarray, corner_vertex: np.ndarray, n_vertices: int) -> np.ndarray:
    """(n, 3) float64: per-corner colours (k, 3) averaged over each vertex's corners (``corner_vertex``:
    (k,) vertex indices); a vertex no face uses gets the mean colour."""
    total = np.zeros((n_vertices, 3))
    count = np.bincount(corner_vertex, minlength=n_vertices).astype(np.float64)
    np.add.at(total, corner_vertex, corner)
    used = count > 0
    out = np.empty_like(total)
    out[used] = total[used] / count[used, None]
    out[~used] = np.asarray(corner, np.float64).mean(0)
    return out


def with_texture_colours(mesh: Mesh) -> tuple[Mesh, str]:
    """(mesh, note): a mesh without vertex colours but with UVs and a texture (an OBJ's ``map_Kd``)
    gets the texture sampled per vertex as its colours (``vertex_colours``); ``note`` says why a
    texture that is named was not read (the mesh comes back without colours then)."""
    if mesh.colors is not None or mesh.uvs is None:
        return mesh, ""
    try:
        rgb = vertex_colours(mesh)
    except (OSError, ValueError) as e:
        return mesh, f"its texture was not read, so it has no scan colours: {e}"
    return (mesh if rgb is None else replace(mesh, colors=rgb.astype(np.float32))), ""


def check_colours(colours, n: int, what: str) -> np.ndarray:
    """colours as (n, 3) float64, or InputError naming ``what``: a wrong shape or a non-finite value."""
    c = np.asarray(colours, np.float64)
    if c.shape != (n, 3):
        raise InputError(f"{what} must be {n} x 3 (RGB per vertex), got shape {c.shape}")
    if not np.isfinite(c).all():
        bad = int(np.flatnonzero(~np.isfinite(c).all(1))[0])
        raise InputError(f"{what}: row {bad} is not finite ({c[bad].tolist()})")
    return c


def colours_at(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray, colours: np.ndarray,
               threads: int = 1) -> np.ndarray:
    """(k, 3): ``colours`` (n, 3, per vertex of the surface ``vertices``, ``triangles``) interpolated at
    the closest surface point to each of ``points`` (k, 3, the surface's frame and units)."""
    surface = _native.register.Surface(np.ascontiguousarray(vertices, np.float64),
                                       np.ascontiguousarray(triangles, np.int32))
    cp = surface.closest_points(np.ascontiguousarray(points, np.float64), threads=threads)
    tri, bary = np.asarray(cp.triangles), np.asarray(cp.barycentric)
    c = np.asarray(colours, np.float64)
    near = np.asarray(cp.nearest_vertices).ravel()
    out = c[near].copy()  # a point whose nearest vertex is on no triangle: that vertex's colour
    on = tri >= 0
    out[on] = np.einsum("kc,kcd->kd", bary[on], c[np.asarray(triangles)[tri[on]]])
    return out
