"""A raw-scan simulator: template faces made to look like scanner output, with the truth kept.

From a face on the ICT topology (a ``Mesh``; e.g. ``load_ict().neutral.with_vertices(V)``,
cropped to the face area with ``crop_prefix(9409)``) it makes a SIMULATED scan:

1. a new tessellation: every template triangle is subdivided regularly, then the
   dense surface is decimated by vertex clustering on a randomly rotated and
   offset voxel grid whose size is searched so that the scan has about
   ``target_vertices`` vertices.  Every scan vertex is one of the dense points,
   so it lies exactly on the template surface, at a known template triangle and
   barycentric coordinates;
2. holes (eyes, nostrils, random patches) and a crop beyond a radius from the
   nose tip, removing scan vertices by the template region they came from;
3. a random similarity pose ``x_scan = scale * R @ x + t``;
4. spikes (a few vertices pushed far along their normal) and Gaussian noise
   (along the normal and/or isotropic).

The ground truth kept is, per scan vertex, its source template triangle and
barycentric coordinates (the noise-free position is their interpolation,
posed), and per template vertex its true position on the noise-free scan
surface in the scan's frame (the closest point of the scan surface to the
posed template vertex, with the scan triangle and barycentric coordinates),
or NaN where that part of the face was holed or cropped away.

These are simulated scans made from a model, for measuring registration; they
are not real scans.  See docs/scan-simulator.md.
"""
from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from facetensor import _native
from facetensor.data.landmark_sets import NOSE_TIP
from facetensor.io.mesh import Mesh
from facetensor.units import check_units, to_mm

EYE_LANDMARKS = ((36, 37, 38, 39, 40, 41), (42, 43, 44, 45, 46, 47))  # Multi-PIE 68, 0-based
NOSTRIL_LANDMARKS = (32, 34)  # the two nostril points of the nose bottom (31-35)

TRUTH_FORMAT = "facetensor-simulated-scan-truth"
TRUTH_VERSION = 1
SIMULATED_NOTE = ("SIMULATED scan: made by facetensor_lab.scan_simulator from a model face "
                  "(re-tessellated, posed, holed, cropped, spiked, noised); not a real scan.")

# independent random streams, so that switching one corruption on or off does
# not change the others: default_rng([seed, stream])
_STREAMS = {"tessellation": 0, "pose": 1, "patches": 2, "spikes": 3, "noise": 4}


@dataclass(frozen=True)
class ScanParams:
    """What the simulator does.  Lengths in centimetres (the template's units).

    Tessellation: ``target_vertices`` (before holes and crop; within about 3 %),
    ``subdivision`` (template triangles split into subdivision**2 before
    clustering; 0 = chosen so the dense surface has >= 4x the target).
    Pose: rotation of at most ``max_rotation_deg`` about a uniform random axis,
    translation uniform in [-max_translation, max_translation] per axis (cm),
    scale uniform in ``scale_range``.
    Holes (measured on the template, before pose): ``eye_holes`` (template
    vertices within ``eye_hole_scale`` x the eye's landmark radius from the
    centroid of its six landmarks), ``nostril_holes`` (within
    ``nostril_radius`` of Multi-PIE landmarks 32 and 34), ``n_patches``
    random patches of radius ``patch_radius`` centred on random template
    vertices.  ``crop_radius``: drop the surface farther than this from the
    nose tip (None: no crop).
    Spikes and noise (in the scan's frame, after pose): ``n_spikes`` vertices
    moved ``spike_length`` along their normal (outwards or inwards at random),
    Gaussian noise of sd ``noise_normal_sd`` along the normal plus
    ``noise_iso_sd`` per axis.
    ``truth_tolerance``: None, or a distance (cm): a template vertex then gets a
    truth only if the remaining scan surface passes within it (besides the
    rules in docs/scan-simulator.md).
    """
    target_vertices: int = 30000
    subdivision: int = 0
    max_rotation_deg: float = 30.0
    max_translation: float = 10.0
    scale_range: tuple[float, float] = (1.0, 1.0)
    eye_holes: bool = False
    eye_hole_scale: float = 1.2
    nostril_holes: bool = False
    nostril_radius: float = 0.35
    n_patches: int = 0
    patch_radius: float = 1.0
    crop_radius: float | None = None
    n_spikes: int = 0
    spike_length: float = 2.0
    noise_normal_sd: float = 0.0
    noise_iso_sd: float = 0.0
    truth_tolerance: float | None = None

    def validate(self) -> ScanParams:
        def bad(msg):
            raise ValueError(f"ScanParams: {msg}")
        if int(self.target_vertices) != self.target_vertices or self.target_vertices < 100:
            bad(f"target_vertices={self.target_vertices!r} must be an integer >= 100")
        if int(self.subdivision) != self.subdivision or not 0 <= self.subdivision <= 8:
            bad(f"subdivision={self.subdivision!r} must be an integer in 0..8 (0 = automatic)")
        if not 0 <= self.max_rotation_deg <= 180:
            bad(f"max_rotation_deg={self.max_rotation_deg!r} must be in [0, 180]")
        if not self.max_translation >= 0:
            bad(f"max_translation={self.max_translation!r} must be >= 0")
        lo_hi = tuple(self.scale_range)
        if len(lo_hi) != 2 or not 0 < lo_hi[0] <= lo_hi[1] or not np.isfinite(lo_hi[1]):
            bad(f"scale_range={self.scale_range!r} must be (low, high) with 0 < low <= high")
        for name in ("eye_hole_scale", "nostril_radius", "patch_radius", "spike_length"):
            if not getattr(self, name) > 0:
                bad(f"{name}={getattr(self, name)!r} must be > 0")
        if self.truth_tolerance is not None and not self.truth_tolerance > 0:
            bad(f"truth_tolerance={self.truth_tolerance!r} must be > 0 or None")
        for name in ("noise_normal_sd", "noise_iso_sd"):
            if not getattr(self, name) >= 0:
                bad(f"{name}={getattr(self, name)!r} must be >= 0")
        for name in ("n_patches", "n_spikes"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                bad(f"{name}={v!r} must be an integer >= 0")
        if self.crop_radius is not None and not self.crop_radius > 0:
            bad(f"crop_radius={self.crop_radius!r} must be > 0 or None")
        return self

    @classmethod
    def scanner_like(cls, **overrides) -> ScanParams:
        """A plausible raw scan: eye and nostril holes, two patches, a crop at 10 cm,
        three spikes, 0.02 cm normal noise, pose and scale within 5 %."""
        base = dict(eye_holes=True, nostril_holes=True, n_patches=2, patch_radius=0.8,
                    crop_radius=10.0, n_spikes=3, noise_normal_sd=0.02, scale_range=(0.95, 1.05))
        base.update(overrides)
        return cls(**base)


def corruption_presets(target_vertices: int = 30000) -> dict[str, ScanParams]:
    """One ScanParams per kind of corruption, for reporting errors per kind.

    Every preset re-tessellates to ``target_vertices`` and applies a random pose
    (rotation up to 30 degrees, translation up to 10 cm, scale 0.95-1.05); then
    "clean": nothing more; "noise": 0.02 cm along the normal + 0.01 cm isotropic;
    "eyes", "nostrils": those holes; "patches": three of radius 0.8 cm;
    "spikes": ten of 2 cm; "crop": beyond 10 cm from the nose tip; "holes_noise":
    eyes, nostrils, two patches and the noise (the issue's goal case);
    "all": everything together.
    """
    base = dict(target_vertices=target_vertices, scale_range=(0.95, 1.05))
    noise = dict(noise_normal_sd=0.02, noise_iso_sd=0.01)
    holes = dict(eye_holes=True, nostril_holes=True, n_patches=2, patch_radius=0.8)
    kinds = {
        "clean": {}, "noise": noise, "eyes": dict(eye_holes=True),
        "nostrils": dict(nostril_holes=True), "patches": dict(n_patches=3, patch_radius=0.8),
        "spikes": dict(n_spikes=10, spike_length=2.0), "crop": dict(crop_radius=10.0),
        "holes_noise": {**holes, **noise},
        "all": {**holes, **noise, "n_spikes": 10, "crop_radius": 10.0},
    }
    return {name: ScanParams(**base, **kw).validate() for name, kw in kinds.items()}


@dataclass(frozen=True)
class SimulatedScan:
    """A simulated scan and its ground truth.

    mesh : the scan, in its frame (noisy; triangles, face_offsets step 3).
    clean_vertices : (n, 3) the scan's vertices before spikes and noise (scan frame).
    source_triangle : (n,) int32, index into ``template.triangles()``.
    source_barycentric : (n, 3) float64; ``clean_vertices`` = pose(sum_k b_k V[T[tri, k]]).
    template : the template Mesh the scan was made from (template frame).
    template_truth : (m, 3) float64, per template vertex its true position on the
        noise-free scan surface in the scan's frame; NaN where it has none.
    truth_triangle : (m,) int32, the scan triangle (row of ``mesh.triangles()``) the truth
        lies on, -1 where none; truth_barycentric : (m, 3) its barycentric coordinates.
    rotation (3, 3), translation (3,), scale: x_scan = scale * rotation @ x + translation.
    params : the ScanParams used; seed : the seed.
    removed_template : per corruption ("eyes", "nostrils", "patches", "crop", and
        "uncovered" for vertices left with no scan surface within tolerance),
        the template vertices whose truth is NaN because of it (a vertex may be
        in more than one).
    spike_vertices : scan vertex indices moved by spikes.
    """
    mesh: Mesh
    clean_vertices: np.ndarray
    source_triangle: np.ndarray
    source_barycentric: np.ndarray
    template: Mesh
    template_truth: np.ndarray
    truth_triangle: np.ndarray
    truth_barycentric: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    params: ScanParams
    seed: int
    removed_template: dict[str, np.ndarray] = field(default_factory=dict)
    spike_vertices: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def has_truth(self) -> np.ndarray:
        """(m,) bool: template vertices with a true position on the scan."""
        return np.isfinite(self.template_truth[:, 0])

    @property
    def pose(self) -> _native.core.Similarity:
        """Template frame -> scan frame."""
        return _native.core.Similarity(self.rotation, self.translation, self.scale)

    def to_scan(self, points: np.ndarray) -> np.ndarray:
        """Template-frame points (k, 3) into the scan's frame."""
        return self.pose.apply(points)

    def to_template(self, points: np.ndarray) -> np.ndarray:
        """Scan-frame points (k, 3) back into the template's frame."""
        return self.pose.inverse().apply(points)


# --- geometry helpers -----------------------------------------------------------------

def _vertex_normals(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    fn = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])  # area-weighted
    n = np.zeros_like(V)
    for k in range(3):
        np.add.at(n, T[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


def _random_rotation(rng, max_deg: float) -> np.ndarray:
    """About a uniform random axis, by a uniform angle in [-max_deg, max_deg]."""
    axis = rng.normal(size=3)
    return _native.core.axis_angle_rotation(axis, max_deg * rng.uniform(-1.0, 1.0))


def _uniform_rotation(rng) -> np.ndarray:
    """Uniform over all rotations (a normalised Gaussian quaternion)."""
    return _native.core.quaternion_rotation(rng.normal(size=4))


def _subdivide(T: np.ndarray, n_template: int, level: int):
    """Regular subdivision of every triangle into level**2, shared points merged.

    Returns (points' source triangle (k,), barycentric (k, 3), faces (f, 3) into the
    points, fine index of every template vertex (n_template,), -1 if unused).
    """
    n = level
    ij = [(i, j) for j in range(n + 1) for i in range(n + 1 - j)]
    local = {p: q for q, p in enumerate(ij)}
    L = len(ij)
    W = np.array([(n - i - j, i, j) for i, j in ij], np.int64)  # (L, 3) integer weights
    up = [(local[i, j], local[i + 1, j], local[i, j + 1]) for i, j in ij if i + j <= n - 1]
    down = [(local[i + 1, j], local[i + 1, j + 1], local[i, j + 1]) for i, j in ij if i + j <= n - 2]
    local_faces = np.array(up + down, np.int64).reshape(-1, 3)

    t = T.shape[0]
    vid = T.astype(np.int64)[:, None, :]  # (t, 1, 3)
    w = W[None, :, :]  # (1, L, 3)
    code = np.where(w > 0, (vid + 1) * (n + 1) + w, 0)  # (t, L, 3): a point's (vertex, weight) set
    code = np.sort(code, axis=2).reshape(-1, 3)
    top = int(code.max()) + 1
    if top ** 3 < 2 ** 62:
        key = (code[:, 0] * top + code[:, 1]) * top + code[:, 2]
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    else:
        _, first, inverse = np.unique(code, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    src_tri = (first // L).astype(np.int64)
    bary = W[first % L].astype(np.float64) / n
    faces = inverse.reshape(t, L)[:, local_faces].reshape(-1, 3)
    fine_of_template = np.full(n_template, -1, np.int64)
    grid = inverse.reshape(t, L)
    for k, corner in enumerate((local[0, 0], local[n, 0], local[0, n])):
        fine_of_template[T[:, k]] = grid[:, corner]
    return src_tri, bary, faces, fine_of_template


def _cluster(P: np.ndarray, size: float, R: np.ndarray, offset: np.ndarray):
    cell = np.floor((P @ R.T) / size + offset).astype(np.int64)
    cell -= cell.min(axis=0)
    span = cell.max(axis=0) + 1
    key = (cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2]
    _, inverse = np.unique(key, return_inverse=True)
    return inverse.reshape(-1)


def _decimate(P, faces, target, rng, area):
    """Vertex clustering of the dense points P to about ``target`` clusters.

    Returns (representative dense point per scan vertex, scan faces, cluster of every
    dense point as a scan vertex index or -1)."""
    R = _uniform_rotation(rng)
    offset = rng.uniform(0.0, 1.0, 3)
    size = np.sqrt(area / target)
    for _ in range(12):
        inverse = _cluster(P, size, R, offset)
        count = int(inverse.max()) + 1
        if abs(count - target) <= 0.01 * target:
            break
        size *= (count / target) ** 0.5
    k = int(inverse.max()) + 1
    centroid = np.stack([np.bincount(inverse, weights=P[:, c], minlength=k) for c in range(3)], 1)
    centroid /= np.bincount(inverse, minlength=k)[:, None]
    d2 = ((P - centroid[inverse]) ** 2).sum(1)
    order = np.lexsort((d2, inverse))
    starts = np.r_[0, np.flatnonzero(np.diff(inverse[order])) + 1]
    rep = order[starts]  # dense point nearest each cluster's centroid

    F = inverse[faces]
    ok = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    F = F[ok]
    s = np.sort(F, axis=1)
    _, first = np.unique((s[:, 0] * k + s[:, 1]) * k + s[:, 2], return_index=True)
    F = F[np.sort(first)]
    used = np.zeros(k, bool)
    used[F.ravel()] = True
    new = np.full(k, -1, np.int64)
    new[used] = np.arange(int(used.sum()))
    return rep[used], new[F], new[inverse]


def _keep_vertices(faces: np.ndarray, keep: np.ndarray):
    """Faces whose corners are all kept, then drop vertices no face uses.

    Returns (kept vertex indices (old), new faces, old -> new index map (-1 = gone),
    kept face indices (old))."""
    fkeep = np.flatnonzero(keep[faces].all(axis=1))
    F = faces[fkeep]
    used = np.zeros(keep.size, bool)
    used[F.ravel()] = True
    new = np.full(keep.size, -1, np.int64)
    new[used] = np.arange(int(used.sum()))
    return np.flatnonzero(used), new[F], new, fkeep


def _csr(owner: np.ndarray, values: np.ndarray, n: int):
    order = np.argsort(owner, kind="stable")
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(owner, minlength=n), out=offsets[1:])
    return offsets, values[order]


def _gather(offsets, values, ids):
    """For each entry of ids, all values of its CSR row: (position in ids, value)."""
    counts = offsets[ids + 1] - offsets[ids]
    who = np.repeat(np.arange(ids.size), counts)
    start = np.repeat(offsets[ids] - np.cumsum(counts) + counts, counts)
    return who, values[start + np.arange(who.size)]


def _dot(x, y):
    return np.einsum("ij,ij->i", x, y)


def _closest_on_triangles(p, tri, X, S):
    """Closest points of p (k, 3) on the triangles S[tri] of vertices X, with barycentrics."""
    A, B, C = X[S[:, 0]], X[S[:, 1]], X[S[:, 2]]
    AB, AC = B - A, C - A  # per-triangle quantities, computed once
    D00, D01, D11 = _dot(AB, AB), _dot(AB, AC), _dot(AC, AC)
    DEN = D00 * D11 - D01 * D01
    FLAT = ~(DEN > 1e-12 * np.maximum(D00 * D11, 1e-300))
    a, ab, ac = A[tri], AB[tri], AC[tri]
    d01, den, flat = D01[tri], np.where(FLAT, 1.0, DEN)[tri], FLAT[tri]
    ap = p - a
    d20, d21 = _dot(ap, ab), _dot(ap, ac)
    v = (D11[tri] * d20 - d01 * d21) / den
    w = (D00[tri] * d21 - d01 * d20) / den
    bary = np.stack([1.0 - v - w, v, w], 1)
    inside = ~flat & (bary >= 0).all(1)
    if not inside.all():
        out = np.flatnonzero(~inside)
        po = p[out]
        corners = (A[tri[out]], B[tri[out]], C[tri[out]])
        best = np.full(out.size, np.inf)
        bo = np.zeros((out.size, 3))
        for i, j in ((0, 1), (1, 2), (2, 0)):
            q0 = corners[i]
            e = corners[j] - q0
            ee = _dot(e, e)
            s = np.clip(_dot(po - q0, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
            r = po - q0 - s[:, None] * e
            d = _dot(r, r)
            better = d < best
            best = np.where(better, d, best)
            bo[better] = 0.0
            bo[better, i] = 1.0 - s[better]
            bo[better, j] = s[better]
        bary[out] = bo
    point = np.einsum("kc,kcd->kd", bary, X[S[tri]])
    return point, bary


def _region(V: np.ndarray, centres: np.ndarray, radii) -> np.ndarray:
    mask = np.zeros(V.shape[0], bool)
    for centre, r in zip(np.atleast_2d(centres), np.broadcast_to(radii, (len(np.atleast_2d(centres)),)), strict=True):
        mask |= ((V - centre) ** 2).sum(1) <= r * r
    return mask


# --- the simulator ----------------------------------------------------------------------

def simulate_scan(template: Mesh, params: ScanParams | None = None, seed: int = 0, *,
                  landmarks68: Sequence[int] | None = None, nose_tip: int = NOSE_TIP,
                  **overrides) -> SimulatedScan:
    """Make a simulated raw scan of ``template`` (a face on the ICT topology, in cm).

    ``params`` (default ``ScanParams()``: re-tessellation to 30,000 vertices and a random
    pose, no other corruption) may be adjusted by keyword, e.g.
    ``simulate_scan(face, seed=3, eye_holes=True, noise_normal_sd=0.02)``.
    ``landmarks68`` (default the ICT's Multi-PIE 68) locate the eye and nostril holes;
    ``nose_tip`` centres the crop.  Same template, parameters and seed: same scan.
    """
    if not isinstance(template, Mesh):
        raise ValueError(f"template must be a facetensor Mesh, not {type(template).__name__}")
    params, seed = _checked_params(params, seed, overrides)
    V, T, lms = _checked_template(template, params, landmarks68, nose_tip)
    rngs = {k: np.random.default_rng([seed, s]) for k, s in _STREAMS.items()}

    # 1. tessellation; 2. holes and crop, decided on the template
    tess = _retessellate(V, T, params, rngs["tessellation"])
    removed: dict[str, np.ndarray] = {}
    drop = np.zeros(tess.vertices.shape[0], bool)
    for name, mask in (_landmark_holes(V, lms, params) + _patch_holes(V, params, rngs["patches"])):
        removed[name] = np.flatnonzero(mask)
        drop |= mask[T[tess.source_triangle]].any(axis=1)  # source triangle touches the region
    if params.crop_radius is not None:
        removed["crop"], cropped = _crop(V, tess.vertices, V[nose_tip], params.crop_radius)
        drop |= cropped
    kept, kept_triangles, new_index, kept_faces = _keep_vertices(tess.triangles, ~drop)

    # 3. truth per template vertex: closest point of the remaining surface near it
    truth_t, truth_tri, truth_bary = _template_truth(V, tess, new_index, kept_faces, params.truth_tolerance)
    holed = np.zeros(V.shape[0], bool)
    for idx in removed.values():
        holed[idx] = True
    truth_t[holed], truth_tri[holed], truth_bary[holed] = np.nan, -1, np.nan
    removed["uncovered"] = np.flatnonzero(~holed & (truth_tri < 0))

    # 4. pose
    R, t, s = _random_pose(params, rngs["pose"])
    pose = _native.core.Similarity(R, t, s)
    src_tri, src_bary = tess.source_triangle[kept], tess.source_barycentric[kept]
    clean = pose.apply(tess.vertices[kept])
    truth_scan = pose.apply(truth_t)  # NaN stays NaN
    normals = _scan_normals(V, T, src_tri, src_bary, R)

    # 5. spikes and noise
    spikes, sign = _spikes(clean.shape[0], params, rngs["spikes"])
    rest = np.ones(clean.shape[0], bool)
    rest[spikes] = False
    noisy = _with_noise(clean, normals, rest, params, rngs["noise"])
    noisy[spikes] += (sign * params.spike_length)[:, None] * normals[spikes]

    k = kept_triangles.shape[0]
    mesh = Mesh(vertices=noisy, face_indices=kept_triangles.astype(np.int32).ravel(),
                face_offsets=np.arange(0, 3 * k + 1, 3, dtype=np.int32), uvs=None,
                source=f"simulated scan (seed {seed})")
    return SimulatedScan(
        mesh=mesh, clean_vertices=clean, source_triangle=src_tri.astype(np.int32),
        source_barycentric=src_bary, template=template, template_truth=truth_scan,
        truth_triangle=truth_tri, truth_barycentric=truth_bary, rotation=R, translation=t,
        scale=s, params=params, seed=seed, removed_template=removed, spike_vertices=spikes)


def _checked_params(params: ScanParams | None, seed, overrides: dict) -> tuple[ScanParams, int]:
    """``params`` (or the defaults) with the keyword overrides applied and validated, and the seed."""
    known = {f.name for f in fields(ScanParams)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"unknown scan parameter(s) {', '.join(unknown)}; "
                         f"ScanParams has {', '.join(sorted(known))}")
    if params is not None and not isinstance(params, ScanParams):
        raise ValueError(f"params must be a ScanParams, not {type(params).__name__}")
    params = replace(params or ScanParams(), **overrides)
    params.validate()
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed={seed!r} must be an integer >= 0")
    return params, int(seed)


def _checked_template(template: Mesh, params: ScanParams, landmarks68, nose_tip: int):
    """The template's vertices (m, 3) float64 and triangles, and the 68 landmarks, checked for
    what ``params`` asks of them."""
    from facetensor.data.ict import LANDMARKS68

    V = np.asarray(template.vertices, np.float64)
    m = V.shape[0]
    if V.ndim != 2 or V.shape[1] != 3 or m < 3 or not np.isfinite(V).all():
        raise ValueError("template vertices must be a finite (n, 3) array with n >= 3")
    T = template.triangles()
    if T.shape[0] == 0:
        raise ValueError("template has no faces")
    lms = np.asarray(LANDMARKS68 if landmarks68 is None else landmarks68, np.int64)
    need_lms = params.eye_holes or params.nostril_holes
    if need_lms and (lms.shape != (68,) or lms.min() < 0 or lms.max() >= m):
        raise ValueError(f"landmarks68 must be 68 vertex indices < {m} for eye/nostril holes")
    if params.crop_radius is not None and not 0 <= nose_tip < m:
        raise ValueError(f"nose_tip={nose_tip} is not a vertex of the {m}-vertex template")
    return V, T, lms


@dataclass(frozen=True)
class _Tessellation:
    """The scan's new tessellation, in the template's frame, and how it came from the dense surface."""
    vertices: np.ndarray            # (n0, 3) scan vertices, each one of the dense points
    triangles: np.ndarray           # (f, 3) scan triangles
    source_triangle: np.ndarray     # (n0,) template triangle of each scan vertex
    source_barycentric: np.ndarray  # (n0, 3) its barycentric coordinates there
    dense_faces: np.ndarray         # the subdivided template's faces, into the dense points
    dense_of_template: np.ndarray   # (m,) dense point of each template vertex, -1 if unused
    scan_of_dense: np.ndarray       # scan vertex of each dense point's cluster, -1 if it lost its faces


def _retessellate(V: np.ndarray, T: np.ndarray, params: ScanParams, rng) -> _Tessellation:
    """Subdivide every template triangle, then cluster the dense points down to about
    ``target_vertices`` (the grid's rotation and offset drawn from ``rng``)."""
    m = V.shape[0]
    tri_area = 0.5 * np.linalg.norm(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]), axis=1)
    area = float(tri_area.sum())
    level = params.subdivision or int(np.clip(np.ceil(np.sqrt(4 * params.target_vertices / m)), 1, 8))
    fine_tri, fine_bary, fine_faces, fine_of_template = _subdivide(T, m, level)
    if params.target_vertices > 0.7 * fine_tri.size:
        raise ValueError(f"target_vertices={params.target_vertices} is too many for subdivision "
                         f"{level} ({fine_tri.size} dense points); raise subdivision")
    P = np.einsum("kc,kcd->kd", fine_bary, V[T[fine_tri]])
    rep, S, scan_of_fine = _decimate(P, fine_faces, params.target_vertices, rng, area)
    return _Tessellation(vertices=P[rep], triangles=S, source_triangle=fine_tri[rep],
                         source_barycentric=fine_bary[rep], dense_faces=fine_faces,
                         dense_of_template=fine_of_template, scan_of_dense=scan_of_fine)


def _landmark_holes(V: np.ndarray, lms: np.ndarray, params: ScanParams):
    """The eye and nostril holes, as asked: [(name, template vertex mask)], located by the 68 landmarks."""
    regions = []
    if params.eye_holes:
        centres, radii = [], []
        for eye in EYE_LANDMARKS:
            pts = V[lms[list(eye)]]
            centres.append(pts.mean(0))
            radii.append(params.eye_hole_scale * np.linalg.norm(pts - pts.mean(0), axis=1).max())
        regions.append(("eyes", _region(V, np.array(centres), np.array(radii))))
    if params.nostril_holes:
        regions.append(("nostrils", _region(V, V[lms[list(NOSTRIL_LANDMARKS)]], params.nostril_radius)))
    return regions


def _patch_holes(V: np.ndarray, params: ScanParams, rng):
    """``n_patches`` holes centred on template vertices drawn from ``rng``: [("patches", mask)] or []."""
    if not params.n_patches:
        return []
    centres = V[rng.choice(V.shape[0], size=params.n_patches, replace=False)]
    return [("patches", _region(V, centres, params.patch_radius))]


def _crop(V: np.ndarray, X: np.ndarray, tip: np.ndarray, radius: float):
    """Beyond ``radius`` from the nose tip: (the template vertices removed, the scan vertices (mask) dropped)."""
    return (np.flatnonzero(((V - tip) ** 2).sum(1) > radius ** 2),
            ((X - tip) ** 2).sum(1) > radius ** 2)


def _template_homes(tess: _Tessellation) -> np.ndarray:
    """Per template vertex, its home scan vertex (-1 if it has none): the scan vertex of its dense
    point's cluster or, when that cluster lost all its faces (a sliver), of a neighbouring dense
    point's cluster (spread over the dense faces until every dense point has one)."""
    faces = tess.dense_faces
    home_fine = tess.scan_of_dense.copy()
    for _ in range(64):
        fc = home_fine[faces]
        if (fc >= 0).all():
            break
        for k in range(3):
            for j in ((k + 1) % 3, (k + 2) % 3):
                rows = (fc[:, k] < 0) & (fc[:, j] >= 0)
                home_fine[faces[rows, k]] = fc[rows, j]
    of_template = tess.dense_of_template
    return np.where(of_template >= 0, home_fine[np.maximum(of_template, 0)], -1)


def _template_truth(V: np.ndarray, tess: _Tessellation, new_index: np.ndarray, kept_faces: np.ndarray,
                    tolerance: float | None):
    """Per template vertex, the closest point of the remaining (kept) scan surface among the
    triangles around its home scan vertex: (points (m, 3) in the template frame, kept triangle
    (m,), barycentric (m, 3)), NaN / -1 where its home vertex is gone or, with ``tolerance``,
    the surface is farther."""
    X, S = tess.vertices, tess.triangles
    m, n0 = V.shape[0], X.shape[0]
    vt_off, vt_val = _csr(S.ravel(), np.repeat(np.arange(S.shape[0]), 3), n0)
    edges = np.concatenate([S[:, [0, 1]], S[:, [1, 2]], S[:, [2, 0]]])
    edges = np.concatenate([edges, edges[:, ::-1], np.stack([np.arange(n0)] * 2, 1)])
    vv_off, vv_val = _csr(edges[:, 0], edges[:, 1], n0)
    home = _template_homes(tess)
    vs = np.flatnonzero(home >= 0)
    who, ring = _gather(vv_off, vv_val, home[vs])
    who2, tri = _gather(vt_off, vt_val, ring)
    owner = vs[who[who2]]
    face_new = np.full(S.shape[0], -1, np.int64)
    face_new[kept_faces] = np.arange(kept_faces.size)
    alive = face_new[tri] >= 0
    owner, tri = owner[alive], tri[alive]
    # prune: a triangle whose bounding sphere is farther than the vertex's own scan
    # vertex (a point of the surface, so an upper bound) cannot hold the closest point
    centre = X[S].mean(axis=1)
    radius = np.sqrt(((X[S] - centre[:, None, :]) ** 2).sum(2).max(1))
    bound = np.sqrt(((V - X[np.maximum(home, 0)]) ** 2).sum(1))
    near = np.sqrt(((V[owner] - centre[tri]) ** 2).sum(1)) - radius[tri] <= bound[owner] * (1 + 1e-9) + 1e-12
    pair = np.unique(owner[near] * S.shape[0] + tri[near])
    owner, tri = pair // S.shape[0], pair % S.shape[0]
    q, qb = _closest_on_triangles(V[owner], tri, X, S)
    d2 = ((q - V[owner]) ** 2).sum(1)
    order = np.lexsort((d2, owner))
    firsts = order[np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]] if order.size else order
    truth_t = np.full((m, 3), np.nan)
    truth_tri = np.full(m, -1, np.int32)
    truth_bary = np.full((m, 3), np.nan)
    # covered: its own dense point's scan vertex survived (and, if asked, close enough)
    good = firsts[new_index[home[owner[firsts]]] >= 0]
    if tolerance is not None:
        good = good[d2[good] <= tolerance ** 2]
    truth_t[owner[good]] = q[good]
    truth_tri[owner[good]] = face_new[tri[good]]
    truth_bary[owner[good]] = qb[good]
    return truth_t, truth_tri, truth_bary


def _random_pose(params: ScanParams, rng) -> tuple[np.ndarray, np.ndarray, float]:
    """(rotation about a random axis, translation per axis, scale), drawn from ``rng`` in that order."""
    R = _random_rotation(rng, params.max_rotation_deg)
    t = rng.uniform(-params.max_translation, params.max_translation, 3)
    s = float(rng.uniform(*params.scale_range))
    return R, t, s


def _scan_normals(V: np.ndarray, T: np.ndarray, src_tri: np.ndarray, src_bary: np.ndarray,
                  R: np.ndarray) -> np.ndarray:
    """Unit normals of the scan vertices in the scan's frame: the template's vertex normals
    interpolated at their source points, rotated by R."""
    Nt = _vertex_normals(V, T)
    normals = _native.core.Similarity(R).apply(np.einsum("kc,kcd->kd", src_bary, Nt[T[src_tri]]))
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    return normals


def _spikes(n_vertices: int, params: ScanParams, rng):
    """``n_spikes`` distinct scan vertices (sorted) and a sign each, drawn from ``rng``."""
    if params.n_spikes > n_vertices:
        raise ValueError(f"n_spikes={params.n_spikes} exceeds the scan's {n_vertices} vertices")
    spikes = np.sort(rng.choice(n_vertices, size=params.n_spikes, replace=False)).astype(np.int64)
    sign = rng.choice([-1.0, 1.0], size=spikes.size)
    return spikes, sign


def _with_noise(clean: np.ndarray, normals: np.ndarray, rest: np.ndarray, params: ScanParams,
                rng) -> np.ndarray:
    """A copy of ``clean`` with Gaussian noise on the ``rest`` vertices: along the normal, then
    isotropic, each drawn from ``rng`` only when its sd is not 0."""
    noisy = clean.copy()
    if params.noise_normal_sd > 0:
        noisy[rest] += rng.normal(0.0, params.noise_normal_sd, (int(rest.sum()), 1)) * normals[rest]
    if params.noise_iso_sd > 0:
        noisy[rest] += rng.normal(0.0, params.noise_iso_sd, (int(rest.sum()), 3))
    return noisy


# --- measurement ------------------------------------------------------------------------

def correspondence_error_mm(predicted: np.ndarray, scan: SimulatedScan, units: str = "cm"):
    """Per-vertex correspondence error in mm over the template vertices that have truth.

    ``predicted``: (m, 3) the registered template's vertex positions in the scan's
    frame; ``units``: the scan frame's length unit ("cm" as simulated, or "mm", "m").
    Returns (errors (k,) in mm, the template vertex indices (k,) they belong to).
    """
    check_units(units)
    predicted = np.asarray(predicted, np.float64)
    m = scan.template_truth.shape[0]
    if predicted.shape != (m, 3):
        raise ValueError(f"predicted has shape {predicted.shape}; the template needs ({m}, 3)")
    idx = np.flatnonzero(scan.has_truth)
    err = to_mm(np.linalg.norm(predicted[idx] - scan.template_truth[idx], axis=1), units)
    return err, idx


# --- files --------------------------------------------------------------------------------

def _params_json(params: ScanParams) -> str:
    return json.dumps(asdict(params), sort_keys=True)


def write_scan(scan: SimulatedScan, mesh_path: str | os.PathLike,
               truth_path: str | os.PathLike | None = None) -> None:
    """Write the scan mesh (.ply or .obj, by its ending) and, if asked, its truth (.npz)."""
    from facetensor.io.mesh import write_mesh
    write_mesh(mesh_path, scan.mesh)
    if truth_path is not None:
        write_truth(scan, truth_path)


def write_truth(scan: SimulatedScan, path: str | os.PathLike) -> None:
    """The ground truth as a .npz of plain arrays (read with ``np.load(path)``, no pickle)."""
    removed = {f"removed_{k}": v.astype(np.int64) for k, v in scan.removed_template.items()}
    np.savez_compressed(
        os.fspath(path),
        format=np.array(TRUTH_FORMAT), version=np.array(TRUTH_VERSION), note=np.array(SIMULATED_NOTE),
        params_json=np.array(_params_json(scan.params)), seed=np.array(scan.seed),
        scan_vertices=scan.mesh.vertices, scan_triangles=scan.mesh.triangles(),
        clean_vertices=scan.clean_vertices, source_triangle=scan.source_triangle,
        source_barycentric=scan.source_barycentric, template_triangles=scan.template.triangles(),
        template_truth=scan.template_truth, truth_triangle=scan.truth_triangle,
        truth_barycentric=scan.truth_barycentric, rotation=scan.rotation,
        translation=scan.translation, scale=np.array(scan.scale),
        spike_vertices=scan.spike_vertices, **removed)


def read_truth(path: str | os.PathLike) -> dict[str, object]:
    """A truth .npz back as a dict of arrays (``params`` parsed to a ScanParams)."""
    with np.load(os.fspath(path), allow_pickle=False) as z:
        if "format" not in z.files or str(z["format"]) != TRUTH_FORMAT:
            raise ValueError(f"{path}: not a {TRUTH_FORMAT} file")
        out = {k: z[k] for k in z.files}
    p = json.loads(str(out.pop("params_json")))
    p["scale_range"] = tuple(p["scale_range"])
    out["params"] = ScanParams(**{f.name: p[f.name] for f in fields(ScanParams) if f.name in p})
    return out
