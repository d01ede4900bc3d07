"""Correspondence consistency across one person's expressions: the drift benchmark.

Drift is where a subject's neutral and expression registrations put the same
material point, minus that point's true motion. A registration can fit the
surface well and still slide its vertices along it from one scan to the next;
drift measures that sliding, which the surface distance cannot see.

Two sources of truth:

- SIMULATED subjects OUTSIDE the model's span (``simulated_subject``): a face
  from a reduced ICT model (its first ``REDUCED_IDENTITY`` identity modes) plus
  per-subject detail no mode holds (smooth bumps along the normal), and
  expressions not in the basis (a few ICT blendshapes, their displacement
  modulated by a smooth random field, plus a local bump field of their own).
  Every scan is re-tessellated independently, holed, cropped, spiked and noised
  by ``scan_simulator`` (``SCAN_PARAMS``), which keeps the true correspondence.
  For a registered template vertex j: its material point is the closest point
  of the TRUE neutral face to the neutral registration's vertex j (both mapped
  back by the scan's true pose); its true position in the expression is that
  point on the true expression face; drift_j = | expression registration's
  vertex j (mapped back) - that position |. Points where the true neutral touches
  itself (closed lips) are left out: which lip a position belongs to is ambiguous.
- The REAL face-poses person (``face_poses_drift``): ten registered poses of one
  person in one topology. Each pose is registered on its own; every face-poses
  vertex is located on the neutral registration (closest point: triangle and
  barycentric coordinates), carried to the expression registration with the
  same coordinates, and compared with the same face-poses vertex in that pose.

The colour cue (issue 11) is measured on the simulated subjects with a skin
texture that moves with the material point (``skin_albedo``, ``with_skin_colour``):
a smooth procedural albedo with freckle-like spots, defined on the true neutral
face and carried by each scan vertex's true material point. Real skin texture
changes with expression (wrinkles, blood flow, shading); this one does not, so it
flatters the cue. face-poses has no texture.

These simulated subjects are made from a model; they are not real people.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from facetensor import _native
from facetensor.io.mesh import Mesh
from facetensor.units import MM_PER

from .scan_simulator import ScanParams, SimulatedScan, simulate_scan

MM_PER_CM = MM_PER["cm"]
REDUCED_IDENTITY = 40  # identity modes of the reduced model the faces come from
DETAIL_BUMPS = 14      # per-subject detail: Gaussian bumps along the normal
DETAIL_AMPLITUDE = 0.12  # cm (1.2 mm), each bump's peak
DETAIL_RADIUS = (0.8, 2.0)  # cm
EXPRESSIONS_PER_SUBJECT = 3
# Eyes, nostrils, patches, a crop, spikes and noise, a random pose; one scale (one person, one scanner).
SCAN_PARAMS = ScanParams.scanner_like(noise_iso_sd=0.01, scale_range=(1.0, 1.0))
GOAL_MEAN_MM, GOAL_P95_MM = 0.5, 1.5

# The expressions, as ICT blendshape mixes (weights); the simulator modulates them out of the basis.
EXPRESSION_MIXES = {
    "smile": {"mouthSmile_L": 0.8, "mouthSmile_R": 0.8, "cheekSquint_L": 0.4, "cheekSquint_R": 0.4},
    "open": {"jawOpen": 0.6, "mouthFunnel": 0.3, "mouthLowerDown_L": 0.3, "mouthLowerDown_R": 0.3},
    "surprise": {"browInnerUp_L": 0.8, "browInnerUp_R": 0.8, "browOuterUp_L": 0.7, "browOuterUp_R": 0.7,
                 "jawOpen": 0.3, "eyeWide_L": 0.5, "eyeWide_R": 0.5},
    "frown": {"browDown_L": 0.7, "browDown_R": 0.7, "mouthFrown_L": 0.7, "mouthFrown_R": 0.7,
              "mouthPress_L": 0.4, "mouthPress_R": 0.4},
}


def _normals(V, T):
    return _native.register.vertex_normals(np.ascontiguousarray(V, np.float64), T)


def _bump_field(V, centres, radii, amplitudes):
    """sum_b a_b exp(-|x - c_b|^2 / (2 r_b^2)), per vertex."""
    d2 = ((V[:, None, :] - centres[None]) ** 2).sum(2)
    return (amplitudes[None] * np.exp(-d2 / (2 * radii[None] ** 2))).sum(1)


@dataclass
class SimulatedSubject:
    """neutral : (n, 3) the true neutral face (ICT face-area topology, cm);
    expressions : name -> (n, 3) the true expression faces (same topology)."""
    neutral: np.ndarray
    expressions: dict[str, np.ndarray]
    seed: int


def simulated_subject(model, triangles: np.ndarray, n_vertices: int, seed: int,
                      expressions: Sequence[str] | None = None) -> SimulatedSubject:
    """One subject outside the model's span (see the module note). Same seed, same subject."""
    rng = np.random.default_rng([seed, 11])
    identity = np.zeros(model.n_identity)
    identity[:REDUCED_IDENTITY] = rng.normal(size=REDUCED_IDENTITY)
    base = model.compose(identity, n_vertices=n_vertices)
    # per-subject detail: bumps centred on random face vertices, along the normal
    N = _normals(base, triangles)
    centres = base[rng.choice(n_vertices, DETAIL_BUMPS, replace=False)]
    radii = rng.uniform(*DETAIL_RADIUS, DETAIL_BUMPS)
    amp = DETAIL_AMPLITUDE * rng.choice([-1.0, 1.0], DETAIL_BUMPS) * rng.uniform(0.5, 1.0, DETAIL_BUMPS)
    neutral = base + _bump_field(base, centres, radii, amp)[:, None] * N
    names = list(expressions) if expressions is not None else \
        list(rng.choice(sorted(EXPRESSION_MIXES), EXPRESSIONS_PER_SUBJECT, replace=False))
    out = {}
    for k, name in enumerate(names):
        er = np.random.default_rng([seed, 12, k])
        delta = model.compose(None, model.expression_vector(EXPRESSION_MIXES[name]),
                              n_vertices=n_vertices) - model.neutral.vertices[:n_vertices]
        # out of the basis: the displacement modulated by a smooth field (0.6-1.4) ...
        mc = neutral[er.choice(n_vertices, 6, replace=False)]
        gain = 1.0 + np.clip(_bump_field(neutral, mc, er.uniform(1.5, 3.0, 6), er.uniform(-0.4, 0.4, 6)), -0.4, 0.4)
        moved = neutral + gain[:, None] * delta
        # ... plus a local bump field of its own where the expression moves the face
        active = np.flatnonzero(np.linalg.norm(delta, axis=1) > 0.1)
        if active.size:
            bc = neutral[er.choice(active, 4)]
            Nm = _normals(moved, triangles)
            moved = moved + _bump_field(neutral, bc, er.uniform(0.6, 1.2, 4),
                                        er.uniform(-0.1, 0.1, 4))[:, None] * Nm
        out[name] = moved
    return SimulatedSubject(neutral, out, seed)


def simulated_scans(subject: SimulatedSubject, template: Mesh, seed: int,
                    params: ScanParams = SCAN_PARAMS) -> dict[str, SimulatedScan]:
    """The neutral ("NE") and each expression, each scanned on its own (own tessellation, pose, holes)."""
    faces = {"NE": subject.neutral, **subject.expressions}
    return {name: simulate_scan(template.with_vertices(V), params, seed=1000 * seed + k)
            for k, (name, V) in enumerate(faces.items())}


FRECKLES = 400                # spots per subject
FRECKLE_RADIUS = (0.08, 0.25)  # cm
COLOUR_NOISE_SD = 0.01         # per channel, per scan vertex (the camera's noise)


def skin_albedo(points: np.ndarray, anchors: np.ndarray, seed: int) -> np.ndarray:
    """(k, 3) RGB in [0, 1] of a SIMULATED skin at ``points`` (k, 3, material positions on the subject's
    true neutral, cm): a skin tone, smooth blotches (a few sinusoids of 3-8 cm wavelength) and
    ``FRECKLES`` darker spots centred on random ``anchors`` (the neutral's vertices). Same seed, same skin."""
    rng = np.random.default_rng([seed, 21])
    tone = np.array([0.78, 0.58, 0.48]) * rng.uniform(0.85, 1.1)
    out = np.tile(tone, (len(points), 1))
    for _ in range(4):  # blotches: redness and brightness varying slowly over the face
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        wave = np.sin(2 * np.pi * points @ d / rng.uniform(3.0, 8.0) + rng.uniform(0, 2 * np.pi))
        out += 0.04 * wave[:, None] * np.array([1.0, 0.4, 0.3])
    centres = anchors[rng.choice(len(anchors), FRECKLES)]
    spots = _bump_field(points, centres, rng.uniform(*FRECKLE_RADIUS, FRECKLES), rng.uniform(0.2, 0.45, FRECKLES))
    out *= 1 - np.clip(spots, 0, 0.6)[:, None] * np.array([0.8, 1.0, 1.1])
    return np.clip(out, 0, 1)


def with_skin_colour(scans: dict[str, SimulatedScan], subject: SimulatedSubject) -> dict[str, SimulatedScan]:
    """The scans with vertex colours from ``skin_albedo`` at each vertex's true material point (its source
    triangle and barycentric coordinates on the true neutral), plus camera noise: the texture moves
    exactly with the skin."""
    out = {}
    for k, (name, scan) in enumerate(scans.items()):
        T = scan.template.triangles()
        material = np.einsum("kc,kcd->kd", scan.source_barycentric, subject.neutral[T[scan.source_triangle]])
        rgb = skin_albedo(material, subject.neutral, subject.seed)
        rgb += np.random.default_rng([subject.seed, 22, k]).normal(0, COLOUR_NOISE_SD, rgb.shape)
        out[name] = replace(scan, mesh=replace(scan.mesh, colors=np.clip(rgb, 0, 1).astype(np.float32)))
    return out


def true_landmarks(scan: SimulatedScan, landmark_vertices: np.ndarray) -> np.ndarray:
    """The template's landmark vertices of the true face, posed into the scan's frame."""
    return scan.to_scan(scan.template.vertices[landmark_vertices])


def simulated_drift_mm(neutral_vertices: np.ndarray, expression_vertices: np.ndarray,
                       neutral_scan: SimulatedScan, expression_scan: SimulatedScan):
    """Per template vertex seen on both scans: (drift mm, true motion mm, vertex indices).

    ``*_vertices``: (n, 3) the registrations in their scans' frames (the scans' units, cm)."""
    T = neutral_scan.template.triangles()
    true_n = neutral_scan.template.vertices
    true_e = expression_scan.template.vertices
    Yn = neutral_scan.to_template(np.asarray(neutral_vertices, np.float64))
    Ye = expression_scan.to_template(np.asarray(expression_vertices, np.float64))
    surface = _native.register.Surface(true_n, T)
    tri, bary, _ = locate(surface, T, Yn)
    moved = np.einsum("kc,kcd->kd", bary, true_e[T[tri]])
    start = np.einsum("kc,kcd->kd", bary, true_n[T[tri]])
    touching = self_contact(surface, true_n)
    idx = np.flatnonzero(neutral_scan.has_truth & expression_scan.has_truth & ~touching[T[tri]].any(1))
    drift = np.linalg.norm(Ye[idx] - moved[idx], axis=1) * MM_PER_CM
    motion = np.linalg.norm(moved[idx] - start[idx], axis=1) * MM_PER_CM
    return drift, motion, idx


def locate(surface, triangles: np.ndarray, points: np.ndarray):
    """(triangle (k,), barycentric (k, 3)) of each point's closest point on the surface. A point found
    exactly at a vertex may come back without a triangle (-1): it gets one of that vertex's, one-hot."""
    cp = surface.closest_points(np.ascontiguousarray(points, np.float64))
    tri, bary = np.array(cp.triangles), np.array(cp.barycentric)
    lost = np.flatnonzero(tri < 0)
    if lost.size:
        v = np.asarray(cp.nearest_vertices)[lost]
        home, corner = np.full(surface.n_vertices, -1), np.zeros(surface.n_vertices, np.int64)
        for k in range(3):
            home[triangles[:, k]], corner[triangles[:, k]] = np.arange(len(triangles)), k
        tri[lost] = home[v]
        bary[lost] = np.eye(3)[corner[v]]
    return tri, bary, np.asarray(cp.distances).ravel()


def self_contact(surface, V: np.ndarray, gap: float = 0.05) -> np.ndarray:
    """(n,) bool: vertices with another sheet of the surface within ``gap`` (cm) in front of them
    (closed lips, closed eyelids). There the material point of a position is ambiguous (which lip),
    so the drift measure leaves them out."""
    ahead = V + gap * np.asarray(surface.normals)
    return np.asarray(surface.closest_points(ahead).distances).ravel() < 0.9 * gap


def carried_drift_mm(points_neutral: np.ndarray, points_expression: np.ndarray,
                     registered_neutral: np.ndarray, registered_expression: np.ndarray,
                     triangles: np.ndarray, max_distance: float, mm_per_unit: float):
    """The real-data measure: points (k, 3) of one mesh in two poses, located on the neutral
    registration (closest point within ``max_distance``, not on its boundary), carried to the
    expression registration by the same triangle and barycentric coordinates.
    Returns (drift mm, the expression's motion mm with the head's rigid motion removed, point indices used)."""
    surf = _native.register.Surface(np.ascontiguousarray(registered_neutral, np.float64), triangles)
    tri, bary, dist = locate(surf, triangles, points_neutral)
    on_rim = np.asarray(surf.boundary)[triangles[tri]].any(1)
    idx = np.flatnonzero((dist <= max_distance) & ~on_rim)
    carried = np.einsum("kc,kcd->kd", bary[idx], np.asarray(registered_expression)[triangles[tri[idx]]])
    drift = np.linalg.norm(carried - points_expression[idx], axis=1) * mm_per_unit
    # the expression's own motion, without the head's: the neutral rigidly aligned onto the pose first
    aligned = _native.register.procrustes(points_neutral, points_expression, False).transform.apply(points_neutral)
    motion = np.linalg.norm(points_expression[idx] - aligned[idx], axis=1) * mm_per_unit
    return drift, motion, idx


def summary(values: np.ndarray) -> dict[str, float]:
    v = np.asarray(values, np.float64)
    return {"mean": float(v.mean()), "p95": float(np.percentile(v, 95)), "n": int(v.size)} if v.size else \
        {"mean": float("nan"), "p95": float("nan"), "n": 0}


# --- face-poses -----------------------------------------------------------------------------

FACE_POSES = os.path.join("expressions", "face-poses", "face-poses.npz")


def read_face_poses(data_root: str):
    """(names (10,), vertices (10, n, 3) in roughly cm, faces (m, 3) int32) of the face-poses person."""
    path = os.path.join(data_root, FACE_POSES)
    with np.load(path, allow_pickle=False) as z:
        return [str(s) for s in z["names"]], np.asarray(z["vertices"], np.float64), np.asarray(z["faces"], np.int32)


def face_poses_mesh(vertices: np.ndarray, faces: np.ndarray, name: str) -> Mesh:
    k = len(faces)
    return Mesh(vertices=vertices, face_indices=faces.astype(np.int32).ravel(),
                face_offsets=np.arange(0, 3 * k + 1, 3, dtype=np.int32), uvs=None, source=f"face-poses {name}")


def nose_non_rigidity_mm(vertices: np.ndarray, radius: float = 2.0, mm_per_unit: float = 10.0) -> np.ndarray:
    """(poses - 1,) mean mm: how far the data's own correspondence is from rigid on the face's least
    moving part. ``vertices`` (poses, n, 3), pose 0 the neutral, one topology, facing +z: the
    vertices within ``radius`` of the neutral's most forward vertex (the nose tip), each pose fitted
    rigidly onto the neutral's by their shared vertex order, the mean residual. A registration that
    found the true skin motion exactly would still drift this much against the data there, unless
    the nose really deforms that much (it moves a little with the upper lip)."""
    V = np.asarray(vertices, np.float64)
    nose = np.flatnonzero(np.linalg.norm(V[0] - V[0][np.argmax(V[0][:, 2])], axis=1) <= radius)
    out = []
    for k in range(1, len(V)):
        fit = _native.register.procrustes(V[0][nose], V[k][nose], False).transform
        out.append(np.linalg.norm(fit.apply(V[0][nose]) - V[k][nose], axis=1).mean() * mm_per_unit)
    return np.asarray(out)


RegisterSubject = Callable[[list[Mesh], list[np.ndarray | None]], list[np.ndarray]]


# --- the dense-landmark cue ------------------------------------------------------------------

DENSE_CACHE_VERSION = 1


def dense_points(meshes: Sequence[Mesh], cm_per_unit: float, cache: str | None = None,
                 yaws: Sequence[float] = (0.0,), size: int = 512, progress=None,
                 fronts: Sequence[np.ndarray] | None = None) -> list[np.ndarray]:
    """mediapipe's 468 points lifted onto each mesh (``facetensor.registration.dense_landmarks``):
    (468, 3) each, NaN where missing. ``fronts``: each mesh's camera rows (right, down, forward) for a
    front view; default ``FRONT``, a face towards +z with +y up, as the face-poses person and the ICT.
    ``cache``: an .npz read when it holds these meshes (a hash of their vertices, the views and the
    size), else written, so that the registrations can run where mediapipe is not installed.
    ``cm_per_unit``: the meshes' units (1: cm, as the simulated scans and face-poses here)."""
    import hashlib

    from facetensor.io.npz import read_npz, write_npz
    from facetensor.registration import dense_landmarks as dl
    h = hashlib.sha256(f"v{DENSE_CACHE_VERSION} {tuple(yaws)} {size}".encode())
    fronts = [dl.FRONT] * len(meshes) if fronts is None else list(fronts)
    for m, front in zip(meshes, fronts, strict=True):
        h.update(np.ascontiguousarray(m.vertices, np.float64).tobytes())
        h.update(np.ascontiguousarray(front, np.float64).tobytes())
    key = h.hexdigest()[:16]
    if cache is not None and os.path.isfile(cache):
        c = read_npz(cache, what="dense landmark cache")
        if str(c["key"]) == key:
            return list(c["points"])
    out = []
    for m, front in zip(meshes, fronts, strict=True):
        found = dl.dense_landmarks(m.vertices, m.triangles(), front=front, yaws=yaws, size=size,
                                   cm_per_unit=cm_per_unit)
        if progress:
            progress(f"{m.source}: {found.n_found} of {dl.N_POINTS} mediapipe points lifted (per view {found.found})")
        out.append(found.points)
    if cache is not None:
        os.makedirs(os.path.dirname(os.path.abspath(cache)), exist_ok=True)
        write_npz(cache, {"key": np.array(key), "points": np.stack(out)})
    return out


def detector_drift_mm(points_neutral: np.ndarray, points_expression: np.ndarray, neutral: np.ndarray,
                      expression: np.ndarray, triangles: np.ndarray, mm_per_unit: float) -> np.ndarray:
    """The dense cue's own drift on a set with true correspondence (face-poses: one topology): each
    point found on the neutral mesh is located there (triangle, barycentric), carried by the mesh's own
    correspondence to the expression mesh, and compared with the point found on the expression.
    (k,) mm over the points found on both; what the cue can at best give registration."""
    ok = np.isfinite(points_neutral).all(1) & np.isfinite(points_expression).all(1)
    surface = _native.register.Surface(np.ascontiguousarray(neutral, np.float64), triangles)
    tri, bary, _ = locate(surface, triangles, points_neutral[ok])
    truth = np.einsum("kc,kcd->kd", bary, np.asarray(expression, np.float64)[triangles[tri]])
    return np.linalg.norm(points_expression[ok] - truth, axis=1) * mm_per_unit
