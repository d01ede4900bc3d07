"""Measuring a head binding on heads of another topology with a known truth.

The head is the ICT template with another identity, re-tessellated by the scan simulator
(``facetensor_lab.scan_simulator``: every vertex lies on a known template triangle), posed and
given in millimetres. It is bound with ``facetensor.synthesise.binding.bind_head`` (the full
registration included); an ICT expression shape is carried through the binding and compared
with the same shape on the same surface (the true triangle's barycentric mix, posed), in mm.
Flips (``flip_mask``): the template's seam regions are ``binding.template_regions`` (each
opening's rim split at its corners, reached along the surface). A vertex's true side is the
region of its true source point (the labelled corner of largest barycentric weight of the
template triangle it was made from); it is flipped when the triangle it was bound to has a
corner of the opposite side (so that it follows that side, at least in part: upper lip to lower
lip, upper lid to lower lid). A vertex whose true point is also within ``CONTACT_MM`` of the
opposite side's true surface (where the lips touch: either side is true there) is a contact
vertex: counted apart, not as a flip. The peer is nearest-vertex copying: each vertex takes the
displacement of the nearest fitted template vertex (scipy's cKDTree), flipped when that vertex
is of the opposite side.

SIMULATED heads made from the ICT model, not real scans.
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from facetensor.io.mesh import Mesh
from facetensor.synthesise import binding as hb
from facetensor.units import ErrorStats

from .scan_simulator import ScanParams, simulate_scan

EXPRESSIONS = ("jawOpen", "mouthSmile_L", "eyeBlink_R", "mouthFunnel", "browInnerUp_L", "mouthRollUpper")
LIPS = (hb.UPPER_LIP, hb.LOWER_LIP)
EYELIDS = (hb.UPPER_LID_RIGHT, hb.LOWER_LID_RIGHT, hb.UPPER_LID_LEFT, hb.LOWER_LID_LEFT)
CONTACT_MM = 0.2


@dataclass
class BindingMeasurement:
    vertices: int
    seconds: float
    flips: int                 # lips and eyelids
    flips_joined: int          # of them, vertices whose own mesh has an edge to the opposite side
    flips_contact: int         # among the contact vertices (not counted above): bound to the other side
    flips_lips: int
    flips_eyelids: int
    flips_nearest_vertex: int  # the peer's, lips and eyelids
    flips_lips_nearest_vertex: int
    flips_eyelids_nearest_vertex: int
    seam_vertices: int         # counted: true side known, not in contact
    contact_vertices: int
    face_mm: ErrorStats
    lips_mm: ErrorStats
    face_mm_nearest_vertex: ErrorStats
    lips_mm_nearest_vertex: ErrorStats
    report: dict[str, object]


def simulated_head(model, template, target_vertices: int = 20000, seed: int = 0, identity_sd: float = 0.7,
                   mm: bool = True):
    """A head of another topology: ``template``'s region of the ICT model with a random identity,
    re-tessellated to about ``target_vertices``, posed (30 degrees, scale 1), in mm (``mm``)."""
    rng = np.random.default_rng([seed, 99])
    n = template.n_vertices
    person = model.compose(identity_weights=identity_sd * rng.standard_normal(model.n_identity), n_vertices=n)
    face = template.mesh.with_vertices(person)
    scan = simulate_scan(face, ScanParams(target_vertices=target_vertices), seed=seed)
    factor = 10.0 if mm else 1.0
    mesh = Mesh(scan.mesh.vertices * factor, scan.mesh.face_indices, scan.mesh.face_offsets,
                source=f"simulated head ({n}-vertex template, seed {seed})")
    return mesh, scan, factor


def subdivided_head(model, template, seed: int = 0, identity_sd: float = 0.7, mm: bool = True):
    """A head of another topology that keeps the template's openings, as an artist's head does (its
    lips and eyelids apart in the mesh, where a scan joins them): ``template``'s region of the ICT
    model with a random identity, every triangle split in four at its edge midpoints, posed (up to
    30 degrees, and up to 10 cm along each axis; scale 1), in mm (``mm``). Returns (mesh, truth, factor) as
    ``simulated_head`` does; the truth's scan-only fields (``template_truth``) are empty."""
    from .scan_simulator import SimulatedScan, _random_rotation
    rng = np.random.default_rng([seed, 98])
    n = template.n_vertices
    person = model.compose(identity_weights=identity_sd * rng.standard_normal(model.n_identity), n_vertices=n)
    T = template.triangles().astype(np.int64)
    m = len(T)
    edges = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)  # side j of triangle t: j*m+t
    unique, first_edge, inverse = np.unique(edges, axis=0, return_index=True, return_inverse=True)
    mid = n + inverse.reshape(3, m).T  # (m, 3): the vertices at the midpoints of sides 0-1, 1-2, 2-0
    a, b, c = T.T
    ab, bc, ca = mid.T
    F = np.concatenate([np.c_[a, ab, ca], np.c_[ab, b, bc], np.c_[ca, bc, c], np.c_[ab, bc, ca]]).astype(np.int32)
    q = n + len(unique)
    source = np.zeros(q, np.int32)
    bary = np.zeros((q, 3))
    used, first_corner = np.unique(T.ravel(), return_index=True)  # a template vertex: a corner of one triangle
    source[used], bary[used, first_corner % 3] = first_corner // 3, 1.0
    side, tri = first_edge // m, first_edge % m  # a midpoint: half of each end of one triangle's side
    source[n:] = tri
    bary[n + np.arange(len(unique)), side] = 0.5
    bary[n + np.arange(len(unique)), (side + 1) % 3] = 0.5
    R = _random_rotation(rng, 30.0)
    t = rng.uniform(-10.0, 10.0, 3)
    clean = np.einsum("kc,kcd->kd", bary, person[T[source]]) @ R.T + t
    face = template.mesh.with_vertices(person)
    truth = SimulatedScan(Mesh(clean, F.ravel(), np.arange(0, 3 * len(F) + 1, 3, dtype=np.int32)), clean, source,
                          bary, face, np.full((n, 3), np.nan), np.full(n, -1, np.int32), np.zeros((n, 3)), R, t, 1.0,
                          ScanParams(), seed)
    factor = 10.0 if mm else 1.0
    mesh = Mesh(clean * factor, F.ravel(), truth.mesh.face_offsets,
                source=f"subdivided head ({n}-vertex template, seed {seed})")
    return mesh, truth, factor


def true_regions(scan, labels: np.ndarray) -> np.ndarray:
    """Each scan vertex's true side: the label of its source triangle's labelled corner of largest
    barycentric weight (0: no corner with a weight is labelled, e.g. a point on an unlabelled
    vertex or edge, where the sides meet), as the binding reads a triangle's side."""
    corners = scan.template.triangles()[scan.source_triangle]
    L = labels[corners]
    sided = (L > 0) & (scan.source_barycentric > 0)
    w = np.where(sided, scan.source_barycentric, -1.0)
    return np.where(sided.any(1), L[np.arange(len(L)), w.argmax(1)], 0).astype(np.int32)


def flip_mask(corners: np.ndarray, labels: np.ndarray, true_region: np.ndarray, counted: np.ndarray) -> np.ndarray:
    """Counted vertices bound to a triangle (``corners``: (q, 3) template vertices, or (q, 1) for a
    nearest vertex) with a corner of the side opposite their true one."""
    return counted & (labels[corners] == hb.OPPOSITE[true_region][:, None]).any(1)


def _contact(scan, labels, true_region) -> np.ndarray:
    """Seam vertices whose true position lies within CONTACT_MM of the opposite side's true surface
    (its triangles: those with a corner of that side)."""
    from facetensor import _native
    T = scan.template.triangles()
    X = scan.to_template(scan.clean_vertices)  # true positions, template frame (cm)
    out = np.zeros(len(X), bool)
    for side in range(1, len(hb.OPPOSITE)):
        mine = np.flatnonzero(true_region == side)
        tri = T[(labels[T] == hb.OPPOSITE[side]).any(1)]
        if len(mine) == 0 or len(tri) == 0:
            continue
        d = _native.register.Surface(scan.template.vertices, tri.astype(np.int32)).closest_points(X[mine]).distances
        out[mine] = np.asarray(d) * 10.0 <= CONTACT_MM
    return out


def joined_to_other_side(mesh: Mesh, true_region: np.ndarray) -> np.ndarray:
    """(q,) bool: seam vertices with an edge of their own mesh to a vertex of the opposite side
    (a scan joins the lips where they touch; an artist's head keeps them apart)."""
    T = mesh.triangles()
    other = hb.OPPOSITE[true_region]
    out = np.zeros(len(true_region), bool)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        for u, v in ((T[:, i], T[:, j]), (T[:, j], T[:, i])):
            hit = (true_region[u] > 0) & (true_region[v] == other[u])
            out[u[hit]] = True
    return out


def measure(model, template, target_vertices: int = 20000, seed: int = 0,
            expressions: Sequence[str] = EXPRESSIONS, options=None, head: str = "retessellated") -> BindingMeasurement:
    """``head``: "retessellated" (``simulated_head``: a scan-like mesh of about ``target_vertices``)
    or "subdivided" (``subdivided_head``: the openings kept; ``target_vertices`` is not used)."""
    from scipy.spatial import cKDTree

    if head == "subdivided":
        mesh, scan, factor = subdivided_head(model, template, seed)
    else:
        mesh, scan, factor = simulated_head(model, template, target_vertices, seed)
    start = time.perf_counter()
    binding = hb.bind_head(mesh, template, options=options)
    seconds = time.perf_counter() - start
    T = template.triangles()
    labels = hb.template_regions(template.mesh.vertices, T, template.landmarks["ibug68"])
    true_corners = T[scan.source_triangle]
    true_region = true_regions(scan, labels)
    nearest = cKDTree(binding.fitted).query(mesh.vertices)[1]
    contact = _contact(scan, labels, true_region)
    counted = (true_region > 0) & ~contact
    flips = flip_mask(binding.corners, labels, true_region, counted)
    flips_nv = flip_mask(nearest[:, None], labels, true_region, counted)
    lips, lids = np.isin(true_region, LIPS), np.isin(true_region, EYELIDS)

    n = template.n_vertices
    D = np.stack([model.expression_delta(e)[:n] for e in expressions]).astype(np.float32)
    pose = scan.scale * scan.rotation * factor  # template cm -> the head's frame, mm
    truth = np.einsum("vc,kvcd->kvd", scan.source_barycentric, D[:, true_corners]) @ pose.T
    ours = binding.transfer(D)
    peer = D[:, nearest] @ binding.to_mesh.T

    def stats(pred, where):
        return ErrorStats.of(np.linalg.norm(pred - truth, axis=2)[:, where])

    joined = int((flips & joined_to_other_side(mesh, true_region)).sum())
    in_contact = int(flip_mask(binding.corners, labels, true_region, (true_region > 0) & contact).sum())
    return BindingMeasurement(mesh.n_vertices, seconds, int(flips.sum()), joined, in_contact,
                              int((flips & lips).sum()),
                              int((flips & lids).sum()), int(flips_nv.sum()), int((flips_nv & lips).sum()),
                              int((flips_nv & lids).sum()), int(counted.sum()), int(contact.sum()),
                              stats(ours, slice(None)), stats(ours, lips), stats(peer, slice(None)),
                              stats(peer, lips), binding.report)


def table(model, cases=((5000, 3), (8000, 2), (12000, 5), (20000, 0), (50000, 1)), region: str = "face",
          head: str = "retessellated") -> str:
    """Markdown rows of ``measure`` over simulated heads (target vertices, seed): time, errors (mm,
    mean / p95, face and lips), flips (lips + eyelids of the counted seam vertices; of them, those
    whose own mesh joins them to the other side), and the same for nearest-vertex copying."""
    template = hb.head_template(region, model)
    rows = []
    for target, seed in cases:
        m = measure(model, template, target, seed, head=head)
        kind = ("subdivided (its openings kept, as an artist's head)" if head == "subdivided"
                else "re-tessellated")
        joined = f", {m.flips_joined} joined" if m.flips else ""
        rows.append(f"| simulated, {region} template, {kind} to {m.vertices:,} vertices (seed {seed}) | "
                    f"{m.seconds:.1f} s | {m.face_mm.mean_mm:.3f} / {m.face_mm.p95_mm:.3f} | "
                    f"{m.lips_mm.mean_mm:.3f} / {m.lips_mm.p95_mm:.3f} | {m.flips_lips} + {m.flips_eyelids}{joined} "
                    f"of {m.seam_vertices:,} ({m.contact_vertices} in contact, {m.flips_contact} of them on the "
                    f"other side) | "
                    f"{m.face_mm_nearest_vertex.mean_mm:.3f} / "
                    f"{m.face_mm_nearest_vertex.p95_mm:.3f} | {m.lips_mm_nearest_vertex.mean_mm:.3f} / "
                    f"{m.lips_mm_nearest_vertex.p95_mm:.3f} | {m.flips_lips_nearest_vertex} + "
                    f"{m.flips_eyelids_nearest_vertex} |")
    return "\n".join(rows)


def real_rows(model, data_root: str) -> str:
    """Markdown rows for the real heads of another topology (no ground truth for the transfer):
    james (a raw scan, mm, with its 68 landmarks) and the face-poses reference (a 29,299-vertex
    face mask, cm). Binding time, the registration's fit, vertices that follow / stay still,
    vertices whose nearest triangle was across a seam (re-bound), and jawOpen's largest motion."""
    import os

    from facetensor.io.landmarks import read_scan_landmarks
    from facetensor.io.mesh import read_mesh

    template = hb.head_template("face", model)
    cases = [("james (real scan, mm, 68 landmarks)", os.path.join(data_root, "scans/james/james.obj"),
              os.path.join(data_root, "scans/james/james.ljson")),
             ("james (real scan, mm, no landmarks)", os.path.join(data_root, "scans/james/james.obj"), None),
             ("face-poses reference (real face mask, cm)",
              os.path.join(data_root, "expressions/face-poses/face-reference.ply"), None)]
    rows = []
    jaw = model.expression_delta("jawOpen")[: template.n_vertices]
    for label, path, lms in cases:
        mesh = read_mesh(path)
        points = read_scan_landmarks(lms, mesh.vertices) if lms else None
        start = time.perf_counter()
        b = hb.bind_head(mesh, template, points)
        seconds = time.perf_counter() - start
        fit = b.report["registration_surface_distance_mm"]
        units = b.report["registration"]["units"]
        motion = np.linalg.norm(b.transfer(jaw), axis=1).max() * units["cm_per_unit"] * 10
        rows.append(f"| {label}: {mesh.n_vertices:,} vertices | {seconds:.1f} s | {fit['mean']:.2f} / "
                    f"{fit['p95']:.2f} | {b.report['moving']:,} / {b.report['still']:,} | "
                    f"{b.report['region_constrained']} | {motion:.1f} mm |")
    return "\n".join(rows)


if __name__ == "__main__":  # python -m facetensor_lab.head_binding [data root]: the docs' tables
    import os
    import sys

    from facetensor.data.ict import load_ict

    ict = load_ict(os.environ.get("FACETENSOR_ICT"))
    print("| head | time | face mm | lips mm | flips lips + eyelids (seam vertices) | peer face mm | "
          "peer lips mm | peer flips |\n|---|---|---|---|---|---|---|---|", flush=True)
    print(table(ict), flush=True)
    print(table(ict, cases=((20000, 4),), region="head"), flush=True)
    print(table(ict, cases=((0, 0), (0, 1)), head="subdivided"), flush=True)
    print(table(ict, cases=((0, 2),), region="head", head="subdivided"), flush=True)
    if len(sys.argv) > 1:
        print("\n| head | time | fit mm | follow / still | re-bound at a seam | jawOpen max |\n"
              "|---|---|---|---|---|---|")
        print(real_rows(ict, sys.argv[1]))
