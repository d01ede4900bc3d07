"""The photo baked into the face's UV layout, lit and unlit, and the textured OBJ it makes.

    layout = ict_layout(mesh, model.landmarks68)           # once per topology
    result = texture_face(vertices, layout, camera, image)  # bake + lighting
    files = write_textured_face(out, "einstein", vertices, mesh, result)

``camera`` is the photo fit's ``_native.reconstruct.Camera`` (``PhotoFit.camera``),
or one made as ``Camera(R, s, t)`` (scaled orthographic: ``p = s * (R @ X)[:2] + t``,
image y down) or ``Camera(R, t=t, perspective=True, focal=f, principal_point=c)``
(``Xc = R @ X + t``, ``p = f * Xc[:2] / Xc[2] + c``).

The baking, visibility, mirror fill and the SH fit are the C++ core's
(``_native.reconstruct``); this module picks ICT's triangles and skin, and
writes the files.  ICT's face tile (UDIM 1001: u and v in [0, 1]) is
left-right symmetric: a vertex's mirror image (x -> -x) carries the UV
(1 - u, v), so the mirror map in texture space is u -> 1 - u (checked by
``mirror_uv_error``).
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _native
from ..data.ict import FACE_AREA as ICT_FACE_VERTICES
from ..data.ict import HEAD_SKIN as ICT_SKIN_VERTICES
from ..errors import InputError
from ..io.mesh import Mesh
from ..io.npz import atomic_file
from . import lighting as _lighting

_rc = _native.reconstruct

# ICT's vertex ranges (ICT-FaceKit README): the face and the head and neck are skin; eyeballs
# and the rest hide what is behind them, but the eye occlusion shells and eyelashes
# (25351 on) are see-through.
ICT_SEE_THROUGH_FROM = 25351

DEFAULT_SIZE = 1024
# An evenly spaced subset of the skin texels is plenty for 27 coefficients (and keeps the fit fast).
MAX_LIGHTING_SAMPLES = 30_000


@dataclass(frozen=True)
class TextureLayout:
    """The triangles a texture is baked on (with their corner UVs), the ones that can hide
    them, and the skin vertices the lighting fit may use."""
    triangles: np.ndarray  # m x 3 int32, vertex indices
    triangle_uvs: np.ndarray  # m x 6 float64, u v of each corner
    occluders: np.ndarray  # o x 3 int32
    skin: np.ndarray  # (n,) bool
    textured_faces: np.ndarray  # (polygons,) bool: the mesh faces the texture covers
    n_vertices: int


def _fan_corners(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Corner indices (t x 3) of the mesh's fan triangles and the polygon of each."""
    sizes = mesh.face_sizes()
    starts = np.repeat(mesh.face_offsets[:-1], sizes - 2)
    step = np.arange(starts.size) - np.repeat(np.cumsum(sizes - 2) - (sizes - 2), sizes - 2)
    corners = np.stack([starts, starts + step + 1, starts + step + 2], axis=1)
    return corners, np.repeat(np.arange(mesh.n_faces), sizes - 2)


def texture_layout(mesh: Mesh, bake_faces: np.ndarray, occluder_faces: np.ndarray, skin: np.ndarray) -> TextureLayout:
    """A layout from per-polygon masks (what is baked, what occludes) and a per-vertex skin mask."""
    if mesh.uvs is None:
        raise InputError(f"{mesh.source or 'the mesh'} has no UVs to bake a texture into", mesh.source or None)
    corners, polygon = _fan_corners(mesh)
    tri = mesh.face_indices[corners].astype(np.int32)
    baked = bake_faces[polygon]
    uvs = mesh.uvs[corners[baked]].reshape(-1, 6).astype(np.float64)
    return TextureLayout(np.ascontiguousarray(tri[baked]), uvs, np.ascontiguousarray(tri[occluder_faces[polygon]]),
                         np.asarray(skin, bool), np.asarray(bake_faces, bool), mesh.n_vertices)


def ict_layout(mesh: Mesh, landmarks68: np.ndarray) -> TextureLayout:
    """ICT's face tile: skin polygons (vertices < 11248) whose UVs lie in [0, 1]; occluders: all
    but the see-through eye shells and lashes; skin for lighting: the face area less eyes,
    brows, lips and nostrils. Works on the full head or on a prefix crop of it."""
    sizes = mesh.face_sizes()
    polygon_of_corner = np.repeat(np.arange(mesh.n_faces), sizes)

    def all_corners(flags: np.ndarray) -> np.ndarray:
        bad = np.zeros(mesh.n_faces, bool)
        np.logical_or.at(bad, polygon_of_corner, ~flags)
        return ~bad

    uvs = mesh.uvs if mesh.uvs is not None else np.full((mesh.face_indices.size, 2), -1.0)
    in_tile = (uvs[:, 0] >= 0) & (uvs[:, 0] <= 1) & (uvs[:, 1] >= 0) & (uvs[:, 1] <= 1)
    bake = all_corners(in_tile & (mesh.face_indices < ICT_SKIN_VERTICES))
    occlude = all_corners(mesh.face_indices < ICT_SEE_THROUGH_FROM)
    skin = _lighting.skin_vertex_mask(mesh.vertices, landmarks68, min(ICT_FACE_VERTICES, mesh.n_vertices))
    return texture_layout(mesh, bake, occlude, skin)


def mirror_uv_error(mesh: Mesh, layout: TextureLayout) -> np.ndarray:
    """For every baked corner, |UV of the mirror vertex - (1 - u, v)| (the smallest over the mirror
    vertex's corners in the tile): how far the u -> 1 - u mirror map is from the mesh's own."""
    from .._native import register as _register
    tree = _register.NearestNeighbours(mesh.vertices)
    mirror = np.asarray(tree.query(mesh.vertices * [-1.0, 1.0, 1.0])[0]).reshape(-1)
    corner_vertex = layout.triangles.reshape(-1)
    corner_uv = layout.triangle_uvs.reshape(-1, 2)
    order = np.argsort(corner_vertex, kind="stable")
    starts = np.searchsorted(corner_vertex[order], np.arange(mesh.n_vertices))
    ends = np.searchsorted(corner_vertex[order], np.arange(mesh.n_vertices), side="right")
    error = np.full(corner_vertex.size, np.inf)
    want = np.c_[1 - corner_uv[:, 0], corner_uv[:, 1]]
    m = mirror[corner_vertex]
    for k in range(int((ends - starts).max(initial=0))):  # a vertex has a handful of corners
        has = starts[m] + k < ends[m]
        idx = order[np.minimum(starts[m] + k, order.size - 1)]
        d = np.abs(corner_uv[idx] - want).max(axis=1)
        error = np.where(has, np.minimum(error, d), error)
    return error


@dataclass
class FaceTexture:
    """texture_face's result: sRGB float textures (size x size x 3, row 0 at v = 1)."""
    albedo: np.ndarray  # the lighting divided out (the photo's colours where no lighting fit)
    colour: np.ndarray  # the baked photo, as lit
    alpha: np.ndarray  # size x size confidence in [0, 1]
    lighting: _lighting.LightingFit | None
    baked: Any  # _native.reconstruct.BakedTexture
    fill_albedo: np.ndarray
    seconds: dict = field(default_factory=dict)
    image_size: tuple = ()  # (width, height) of the photo baked

    def report(self) -> dict:
        b = self.baked
        return {
            "size": int(b.size),
            "texels": int(b.n_texels),
            "observed": int(b.n_observed),
            "mirrored": int(b.n_mirrored),
            "filled": int(b.n_filled),
            "fill_colour_srgb": np.round(np.asarray(b.fill_colour), 4).tolist(),
            "seconds": {k: round(v, 4) for k, v in self.seconds.items()},
        }


def texture_face(vertices: np.ndarray, layout: TextureLayout, camera: _rc.Camera, image: np.ndarray, *,
                 size: int = DEFAULT_SIZE, lighting: bool = True, mirror: bool = True,
                 options: _rc.TextureBakeOptions | None = None, threads: int = 0) -> FaceTexture:
    """Bake ``image`` (H x W x C uint8) onto ``vertices`` (n x 3, the layout's topology) seen by
    ``camera``; with ``lighting``, fit SH lighting on the skin and divide it out."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape != (layout.n_vertices, 3):
        raise InputError(f"vertices must be {layout.n_vertices} x 3 (the layout's topology), got {vertices.shape}")
    opts = options if options is not None else _rc.TextureBakeOptions()
    if options is None:
        opts.size = int(size)
        opts.mirror_fill = bool(mirror)
        opts.threads = int(threads)
    seconds = {}
    start = time.perf_counter()
    baked = _rc.bake_texture(vertices, layout.triangles, layout.triangle_uvs, layout.occluders, camera,
                             np.ascontiguousarray(image, dtype=np.uint8), opts)
    seconds["bake"] = time.perf_counter() - start
    colour = np.asarray(baked.colour)
    alpha = np.asarray(baked.confidence)
    n = baked.size
    flat_normal = np.asarray(baked.normal).reshape(-1, 3)
    fit = None
    albedo = colour.copy()
    fill_albedo = np.asarray(baked.fill_colour, np.float32)
    if lighting:
        start = time.perf_counter()
        skin = baked.texel_values(layout.triangles, layout.skin.astype(np.float32)[:, None]).reshape(-1) > 0.999
        samples = skin & (np.asarray(baked.observed).reshape(-1) >= 0.5)
        if samples.sum() < 50:
            raise InputError(f"the photo shows too little skin to fit its lighting ({int(samples.sum())} texels)")
        chosen = np.flatnonzero(samples)[:: max(1, int(samples.sum()) // MAX_LIGHTING_SAMPLES)]
        seen = np.asarray(baked.seen).reshape(-1, 3)
        fit = _lighting.fit_lighting(seen[chosen], flat_normal[chosen])
        # the shading comes out of each texel's own view, with its own normal, before mirroring:
        # a mirrored cheek then carries its twin's albedo, not its twin's light
        unlit = _lighting.remove_lighting(seen, flat_normal, fit.coefficients)
        fill_albedo = np.median(unlit[samples], axis=0).astype(np.float32)
        albedo = baked.compose(unlit.reshape(n, n, 3), fill_albedo.astype(np.float64), opts.mirror_fill,
                               opts.dilate)
        seconds["lighting"] = time.perf_counter() - start
    return FaceTexture(albedo, colour, alpha, fit, baked, fill_albedo, seconds, (image.shape[1], image.shape[0]))


def relit(texture: FaceTexture, coefficients: np.ndarray | None = None) -> np.ndarray:
    """The albedo re-lit by any SH lighting (9 x 3), or neutral light when None: size x size x 3."""
    n = texture.albedo.shape[0]
    normals = np.asarray(texture.baked.normal).reshape(-1, 3)
    out = _lighting.relight(texture.albedo.reshape(-1, 3), normals, coefficients)
    return out.reshape(n, n, 3)


def to_bytes(image: np.ndarray) -> np.ndarray:
    """A [0, 1] float image as 8-bit values, rounded to nearest."""
    return np.clip(np.rint(np.asarray(image, np.float32) * 255.0), 0, 255).astype(np.uint8)


def write_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """float [0, 1] or uint8 pixels (H x W or H x W x C) as a PNG."""
    image = np.asarray(image)
    _rc.write_png(os.fspath(path), image if image.dtype == np.uint8 else to_bytes(image))


def write_textured_obj(path: str | os.PathLike, vertices: np.ndarray, mesh: Mesh, textured_faces: np.ndarray,
                       texture_file: str, rest_colour: np.ndarray) -> Path:
    """An OBJ (with its MTL beside it) whose textured faces use ``texture_file`` (material
    ``face``) and the rest a plain colour (material ``rest``). The OBJ is the C++ core's
    ``write_obj``; the MTL is written here."""
    path = Path(path)
    mtl = path.with_suffix(".mtl")
    vertices = np.asarray(vertices, np.float64)
    rest = np.clip(np.asarray(rest_colour, float), 0, 1)
    with atomic_file(mtl) as fh:
        fh.write((f"# facetensor: a face textured from a photo\nnewmtl face\nKa 0 0 0\nKd 1 1 1\nKs 0 0 0\nillum 1\n"
                  f"map_Kd {texture_file}\n\nnewmtl rest\nKa 0 0 0\nKd {rest[0]:.4f} {rest[1]:.4f} {rest[2]:.4f}\n"
                  f"Ks 0 0 0\nillum 1\n").encode())
    uvs = mesh.uvs if mesh.uvs is not None else np.zeros((0, 2), np.float32)
    _native.io.write_obj(os.fspath(path), vertices, mesh.face_indices, mesh.face_offsets, uvs, mtllib=mtl.name,
                         materials=["face", "rest"],
                         face_materials=np.where(np.asarray(textured_faces, bool), 0, 1).astype(np.int32))
    return path


def write_textured_face(out: str | os.PathLike, name: str, vertices: np.ndarray, mesh: Mesh, layout: TextureLayout,
                        texture: FaceTexture) -> dict:
    """``<out>/<name>.obj``, ``.mtl``, ``<name>.png`` (the albedo) and ``<name>_alpha.png``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"{name}.png"
    alpha_png = out / f"{name}_alpha.png"
    write_png(png, texture.albedo)
    write_png(alpha_png, texture.alpha)
    obj = write_textured_obj(out / f"{name}.obj", vertices, mesh, layout.textured_faces, png.name, texture.fill_albedo)
    return {"obj": str(obj), "mtl": str(obj.with_suffix(".mtl")), "texture": str(png), "alpha": str(alpha_png)}


_ICT_CACHE: dict = {}


def ict_mesh_and_layout(n_vertices: int, ict_path: str | None = None) -> tuple[Mesh, TextureLayout]:
    """ICT's neutral mesh (cropped to ``n_vertices`` when fewer) and its layout, made once."""
    key = (n_vertices, ict_path)
    if key not in _ICT_CACHE:
        from ..data.ict import load_ict
        model = load_ict(ict_path)
        mesh = model.neutral if n_vertices == model.neutral.n_vertices else model.neutral.crop_prefix(n_vertices)
        _ICT_CACHE[key] = (mesh, ict_layout(mesh, model.landmarks68))
    return _ICT_CACHE[key]


def texture_step(out: str | os.PathLike, name: str, vertices: np.ndarray, camera: _rc.Camera, image: Any, *,
                 size: int = DEFAULT_SIZE, lighting: bool = True, ict_path: str | None = None,
                 mesh: Mesh | None = None, layout: TextureLayout | None = None) -> dict:
    """The texture step of ``python -m facetensor reconstruct``: bake, fit the lighting, write
    ``<out>/<name>.obj/.mtl/.png/_alpha.png``; returns the report's ``texture`` and ``lighting``
    fields (and ``files``). ``image``: a path or H x W x C uint8 pixels."""
    if isinstance(image, (str, os.PathLike)):
        image = _rc.read_image(os.fspath(image))
    vertices = np.asarray(vertices, np.float64)
    if mesh is None or layout is None:
        mesh, layout = ict_mesh_and_layout(len(vertices), ict_path)
    texture = texture_face(vertices, layout, camera, image, size=size, lighting=lighting)
    files = write_textured_face(out, name, vertices, mesh, layout, texture)
    return {"texture": {**texture.report(), "files": files},
            "lighting": texture.lighting.report() if texture.lighting is not None else None}


def write_report(path: str | os.PathLike, report: dict) -> None:
    """``report`` as indented JSON at ``path``, written atomically."""
    with atomic_file(path) as fh:
        fh.write(json.dumps(report, indent=2).encode())
