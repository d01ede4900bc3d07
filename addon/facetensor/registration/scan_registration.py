"""One raw scan onto the template's topology: the paper's section 3 pipeline.

1. units: given or detected, the scan converted to the template's (cm);
2. cleaning: degenerate faces, spikes, small pieces, small holes (native core);
3. initial pose: Procrustes (with scale) of the template's landmark vertices onto
   the scan's landmarks, or without landmarks, the best of rigid ICPs started
   from a set of orientations around the scan's centroid and size;
4. crop: the scan beyond ``crop_radius`` of the posed template's nose tip goes
   (hair, shoulders, clothing);
5. rigid point-to-plane ICP with scale and outlier rejection;
6. with a morphable model in the template: the model-based ICP (pose + shape
   coefficients), so the vertices slide to where the model puts them;
7. optimal-step non-rigid ICP (Amberg 2007) with the landmark term.

The result is the template deformed onto the scan in the scan's frame and
units, the same face with pose (and scale) removed in the template's frame,
per-vertex residuals in mm, and a report (JSON-ready) of every step.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from .. import _native
from ..errors import FacetensorError, InputError
from ..io.landmarks import REGISTRATION_MIN_LANDMARKS
from ..io.mesh import Mesh
from ..units import MM_PER, mm_summary, to_mm
from . import colour
from .template import RegistrationTemplate
from .units import units_of

MM_PER_CM = MM_PER["cm"]


@dataclass(frozen=True)
class RegistrationOptions:
    """Lengths in the template's units (cm). ``crop_radius`` None: 1.15 x the
    template's largest distance from its nose tip; 0: no crop. ``crop_around``:
    "nose_tip" (the posed template's) or "landmarks" (their centroid; the radius
    then defaults to ``crop_margin`` x their largest distance from it). ``stages``:
    non-rigid ICP (stiffness, landmark weight, iterations), None for the default
    (a short soft schedule after a model fit, the full one without). ``tangential_weight`` (0..1):
    the non-rigid ICP's prior against sliding along the surface away from the model fit (0: off).
    ``start_rotation`` (3x3, nested tuples) with ``start_rms_mm``: the landmark-free start tries this
    orientation first and keeps it, skipping the other starts, when it is accepted with an RMS within
    ``HINT_RMS_FACTOR`` (5) x ``start_rms_mm`` (``register_subject`` passes the neutral's for the
    person's other scans). ``colour_weight`` (cm per unit colour, colours in [0, 1]; 0: off): the
    non-rigid ICP searches partners by |x - y|^2 + w^2 |c_x - c_y|^2 where the template has colours
    (``register_subject`` gives its expressions the neutral's) and the scan has vertex colours or a texture."""
    units: Optional[str] = None
    clean: bool = True
    crop_radius: Optional[float] = None
    crop_around: str = "nose_tip"
    crop_margin: float = 1.6
    rigid_iterations: int = 40
    reject_factor: float = 3.0
    reject_angle_degrees: float = 60.0
    morphable_model_fit: bool = True
    morphable_model_iterations: int = 12
    landmark_weight: float = 1.0
    stages: Optional[Tuple[Tuple[float, float, int], ...]] = None
    normalise_scale: bool = True
    with_scale: bool = True   # the pose has a uniform scale (Procrustes, ICP, model fit); False: rigid
    threads: int = 1
    tangential_weight: float = 0.0
    start_rotation: Optional[Tuple[Tuple[float, float, float], ...]] = None
    start_rms_mm: Optional[float] = None
    colour_weight: float = 0.0

    def validate(self) -> "RegistrationOptions":
        if self.crop_radius is not None and not self.crop_radius >= 0:
            raise ValueError(f"crop_radius={self.crop_radius!r} must be >= 0 or None")
        for name in ("rigid_iterations", "morphable_model_iterations"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1")
        if int(self.threads) < 0:
            raise ValueError("threads must be >= 0 (0: all this process may use)")
        if self.crop_around not in ("nose_tip", "landmarks"):
            raise ValueError(f"crop_around={self.crop_around!r}: use 'nose_tip' or 'landmarks'")
        if not self.crop_margin > 0:
            raise ValueError("crop_margin must be > 0")
        if self.start_rotation is not None and (np.shape(self.start_rotation) != (3, 3)
                                                or not np.isfinite(self.start_rotation).all()):
            raise ValueError("start_rotation must be a finite 3 x 3 rotation (nested tuples) or None")
        if not 0 <= self.tangential_weight <= 1:
            raise ValueError(f"tangential_weight={self.tangential_weight!r} must be in [0, 1]")
        if not (np.isfinite(self.colour_weight) and self.colour_weight >= 0):
            raise ValueError(f"colour_weight={self.colour_weight!r} must be finite and >= 0")
        if not self.reject_factor > 1:
            raise ValueError("reject_factor must be > 1")
        return self


# After a model fit the shape is already close: a short soft schedule refines it.
STAGES_AFTER_MODEL_FIT = ((5.0, 0.5, 3), (2.0, 0.2, 3), (1.0, 0.1, 3))
# The landmark-free start warns when fewer of its starting orientations than this survived.
FEW_STARTS = 5
# A landmark-free start hint (start_rotation) is kept alone when its RMS is within this factor of start_rms_mm
# (an expression scan fits the neutral-shaped template 1.3-3.1x worse than the neutral did, measured).
HINT_RMS_FACTOR = 5.0


@dataclass
class Registration:
    """vertices : (n, 3) the registered template in the scan's frame and units.
    normalised : (n, 3) the same face in the template's frame (cm): the pose (and,
    with ``normalise_scale``, the scale) removed; what the statistical models take.
    residuals_mm : (n,) distance of each vertex to the cleaned scan surface (mm).
    inlier_mask : (n,) bool, its correspondence passed the rejection rules.
    rotation, translation, scale : template frame (cm) -> scan frame (cm):
    x = scale R y + t (``pose``); divide by ``report['units']['cm_per_unit']`` for the scan's units.
    report : what each step did and measured (units, cleaning counts, errors in mm, times)."""
    vertices: np.ndarray
    normalised: np.ndarray
    residuals_mm: np.ndarray
    inlier_mask: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    report: Dict[str, object] = field(default_factory=dict)

    @property
    def pose(self) -> "_native.core.Similarity":
        """Template frame (cm) -> scan frame (cm)."""
        return _native.core.Similarity(self.rotation, self.translation, self.scale)


def _mm_summary(values_cm: np.ndarray) -> Dict[str, float]:
    return mm_summary(to_mm(values_cm, "cm"))


def _rigid_options(o: "RegistrationOptions", iterations: int) -> "_native.register.RigidIcpOptions":
    r = _native.register.RigidIcpOptions()
    r.max_iterations = iterations
    r.reject_factor = o.reject_factor
    r.reject_angle_degrees = o.reject_angle_degrees
    r.with_scale = o.with_scale
    r.threads = o.threads
    return r


def _landmark_free_pose(template_V, scan_V, scan_N, options) -> Tuple["_native.core.Similarity", List[Dict], Dict]:
    """The best rigid ICP (with scale) over starting orientations: the identity,
    +-30 degrees about each axis and the other 23 axis-aligned rotations, each with
    the template's centroid and RMS size moved
    onto the scan's. Best: the lowest inlier RMS over scale among starts keeping half the points
    at a scale within 2x of the size ratio."""
    tc = template_V.mean(0)
    def size(X):
        return np.sqrt(((X - X.mean(0)) ** 2).sum(1).mean())

    s0 = size(scan_V) / size(template_V) if options.with_scale else 1.0
    # Near the template's own orientation (scans usually face the same way), then the 23 other
    # axis-aligned orientations (a scan lying on its side or upside down).
    core = _native.core
    starts = ([np.eye(3)] + [core.axis_angle_rotation(np.eye(3)[a], d) for a in range(3) for d in (-30, 30)]
              + core.axis_aligned_rotations()[1:])
    sample = template_V[:: max(1, len(template_V) // 800)]  # the trials only rank the starts
    trial = _rigid_options(options, 15)  # without source normals: no angle rule
    tried, failures = [], {}
    def ok(c):
        return c["inlier_fraction"] >= 0.5 and 0.5 * s0 <= c["pose"].s <= 2 * s0

    if options.start_rotation is not None:  # a hint (the same person's neutral): tried first
        starts = [np.asarray(options.start_rotation, np.float64)] + starts
    for n_run, R0 in enumerate(starts, 1):
        t0 = scan_V.mean(0) - s0 * R0 @ tc
        try:
            r = _native.register.rigid_icp(sample, scan_V, scan_N, initial=core.Similarity(R0, t0, s0), options=trial)
        except ValueError as e:  # counted and reported, by reason
            reason = str(e).split(";")[0]
            failures[reason] = failures.get(reason, 0) + 1
            continue
        tried.append({"pose": r.transform, "rms": r.final_rms, "inlier_fraction": r.n_inliers / len(sample)})
        if n_run == 1 and options.start_rotation is not None and options.start_rms_mm is not None \
                and ok(tried[0]) and tried[0]["rms"] * MM_PER_CM <= HINT_RMS_FACTOR * options.start_rms_mm:
            starts = starts[:1]
            break
    # A scale ICP can shrink the template into a small patch of the scan (a cropped scan especially):
    # such starts are out, and the others are ranked by their RMS relative to the template's size.
    good = [c for c in tried if ok(c)]
    counts = {"ran": len(starts), "survived": len(tried), "accepted": len(good), "failed": failures}
    if not good:
        raise ValueError(f"no starting orientation aligned the template to the scan ({len(tried)} of "
                         f"{len(starts)} starts survived, none kept half the points at a plausible scale; "
                         f"failures: {failures or 'none'}); give landmarks, or check that the scan is a face")
    return min(good, key=lambda c: c["rms"] / c["pose"].s)["pose"], tried, counts


def _colours_kept(C: np.ndarray, before: np.ndarray, after: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """The colours of the cleaned vertices (``kept``: new -> old, -1 for a vertex cleaning added, which
    takes its nearest original vertex's colour)."""
    out = C[np.maximum(kept, 0)]
    added = np.flatnonzero(kept < 0)
    if added.size:
        nearest, _ = _native.register.NearestNeighbours(before).query(after[added])
        out[added] = C[nearest[:, 0]]
    return out


def _landmark_cues(template, landmark_set: str, present: np.ndarray) -> List[str]:
    """One cue per landmark set in ``landmark_set`` ("ibug68+mediapipe": the 68, then the dense points
    that ``dense_landmarks.registration_landmarks`` put after them), with how many were present."""
    parts = landmark_set.split("+")
    sizes = [len(template.landmarks.get(p, ())) for p in parts]
    if len(parts) == 1 or sum(sizes) != len(present):
        parts, sizes = [landmark_set], [len(present)]
    cues, start = [], 0
    for part, size in zip(parts, sizes, strict=True):
        used = int(present[start:start + size].sum())
        start += size
        cues.append(f"dense-mediapipe: {used} of {size} face-mesh points, lifted from renders of the scan"
                    if part == "mediapipe" else f"landmarks: {used} of {part}")
    return cues


def register_scan(scan: Mesh, template: RegistrationTemplate, scan_landmarks: Optional[np.ndarray] = None,
                  options: Optional[RegistrationOptions] = None, landmark_set: str = "ibug68",
                  template_colours: Optional[np.ndarray] = None) -> Registration:
    """Register ``template`` onto ``scan`` (any units; see ``options.units``).

    ``template_colours``: (n, 3) RGB in [0, 1] per template vertex; with ``options.colour_weight`` > 0
    the non-rigid ICP uses them against the scan's colours (``colour.vertex_colours``: its vertex
    colours or texture; a scan with neither is refused).

    ``scan_landmarks``: (L, 3) points on the scan, in the scan's units, matching
    ``template.landmarks[landmark_set]`` in order; rows of NaN mark landmarks
    that are missing. Raises ValueError naming the scan for an empty or
    non-finite mesh, a wrong landmark count, or a registration that cannot
    start (too little overlap)."""
    o = (options or RegistrationOptions()).validate()
    where = scan.source or "the scan"
    try:
        return _register(scan, template, scan_landmarks, o, landmark_set, where, template_colours)
    except ValueError as e:  # the native steps' messages, named after the scan
        if isinstance(e, FacetensorError) and e.path == where:
            raise
        raise InputError(f"{where}: {e}", path=where) from e


def _register(scan, template, scan_landmarks, o, landmark_set, where, template_colours=None) -> Registration:
    times: Dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name):
        nonlocal clock
        now = time.perf_counter()
        times[name] = round(now - clock, 4)
        clock = now

    if scan.n_vertices == 0 or scan.n_faces == 0:
        raise InputError(f"{where}: the scan mesh is empty", path=where)
    if not np.isfinite(scan.vertices).all():
        raise InputError(f"{where}: the scan has NaN or infinite vertex coordinates", path=where)
    report: Dict[str, object] = {"scan": where, "template": template.name,
                                 "scan_vertices": scan.n_vertices, "scan_faces": scan.n_faces}
    # The colour cue: the template's colours against the scan's, carried through cleaning and cropping.
    C = None
    if o.colour_weight > 0 and template_colours is not None:
        template_colours = colour.check_colours(template_colours, template.n_vertices,
                                                f"{where}: the template's colours")
        C = colour.vertex_colours(scan)
        if C is None:
            raise InputError(f"{where}: colour_weight > 0 but the scan has no vertex colours or texture",
                             path=where)

    # Landmarks: which template vertices they belong to, which are present.
    lm_idx = np.zeros(0, np.int64)
    lm_pts = np.zeros((0, 3))
    if scan_landmarks is not None:
        if landmark_set not in template.landmarks:
            raise InputError(f"{where}: the template has no landmark set {landmark_set!r} "
                             f"(it has {sorted(template.landmarks) or 'none'})", path=where)
        want = template.landmarks[landmark_set]
        pts = np.asarray(scan_landmarks, np.float64)
        if pts.ndim != 2 or pts.shape != (len(want), 3):
            raise InputError(f"{where}: {landmark_set} needs {len(want)} landmarks of 3 coordinates, got "
                             f"shape {pts.shape}", path=where)
        present = np.isfinite(pts).all(1)
        if present.sum() < REGISTRATION_MIN_LANDMARKS:
            raise InputError(f"{where}: only {int(present.sum())} of {len(want)} landmarks are finite "
                             f"(need {REGISTRATION_MIN_LANDMARKS})",
                             path=where)
        lm_idx, lm_pts = want[present], pts[present]
        report["landmarks"] = {"set": landmark_set, "given": int(len(want)), "used": int(present.sum())}

    # 1. Units.
    eye_corners = pts if scan_landmarks is not None and landmark_set.split("+")[0] == "ibug68" else None
    units = units_of(scan.vertices, o.units, eye_corners, where)
    f = units.cm_per_unit
    report["units"] = {"name": units.name, "cm_per_unit": f, "detected": units.detected, "reason": units.reason}
    V = scan.vertices * f
    lm_pts = lm_pts * f
    T = scan.triangles()

    # 2. Cleaning.
    if o.clean:
        cleaned = _native.preprocess.clean_mesh(V, T)
        V, T = cleaned.vertices, cleaned.triangles
        if C is not None:
            C = _colours_kept(C, scan.vertices * f, V, np.asarray(cleaned.kept_vertex))
        report["cleaning"] = {step.name: int(step.count) for step in cleaned.steps}
    lap("units_and_cleaning")

    tV = template.mesh.vertices
    tT = template.triangles()
    # 3. Initial pose.
    if len(lm_idx) >= REGISTRATION_MIN_LANDMARKS:
        p = _native.register.procrustes(tV[lm_idx], lm_pts, o.with_scale)
        pose = p.transform
        report["initial_pose"] = {"method": "landmark procrustes", "landmark_rms_mm": float(p.rms * MM_PER_CM)}
    else:
        pose, tried, counts = _landmark_free_pose(tV, V, _native.register.vertex_normals(V, T), o)
        report["initial_pose"] = {"method": f"landmark-free: best of rigid ICP from {counts['survived']} of "
                                            f"{counts['ran']} orientations ({counts['accepted']} accepted)",
                                  **{k: counts[k] for k in ("ran", "survived", "accepted")},
                                  "failed": counts["failed"],
                                  "starts": [{"rms_mm": c["rms"] * MM_PER_CM, "inliers": c["inlier_fraction"]}
                                             for c in tried]}
        if counts["accepted"] < FEW_STARTS and not (o.start_rotation is not None and counts["ran"] == 1):
            warn = (f"{where}: only {counts['accepted']} of {counts['ran']} landmark-free starts survived and were "
                    f"accepted ({counts['survived']} ran to the end); the initial pose may be wrong: give landmarks")
            report.setdefault("warnings", []).append(warn)
            warnings.warn(warn, stacklevel=3)
    lap("initial_pose")

    # 4. Crop around the posed template's nose tip, or around the landmarks.
    radius = o.crop_radius
    if o.crop_around == "landmarks":
        if len(lm_idx) < REGISTRATION_MIN_LANDMARKS:
            raise InputError(f"{where}: crop_around='landmarks' needs landmarks", path=where)
        centre = lm_pts.mean(0)
        if radius is None:
            radius = o.crop_margin * float(np.linalg.norm(lm_pts - centre, axis=1).max()) / pose.s
    else:
        centre = pose.apply(tV[template.nose_tip][None])[0]
        if radius is None:
            radius = 1.15 * float(np.linalg.norm(tV - tV[template.nose_tip], axis=1).max())
    if radius > 0:
        keep = np.linalg.norm(V - centre, axis=1) <= radius * pose.s
        if keep.sum() < 0.5 * len(V) and keep.sum() < len(tV) // 4:
            raise InputError(f"{where}: only {int(keep.sum())} scan vertices lie within the crop radius "
                             f"({radius:.3g} cm) of the crop centre ({o.crop_around}); is the pose right?",
                             path=where)
        if not keep.all():
            keep_face = keep[T].all(1)
            new_index = np.cumsum(keep) - 1
            V, T = V[keep], new_index[T[keep_face]].astype(np.int32)
            C = C[keep] if C is not None else None
        report["crop"] = {"around": o.crop_around, "radius_cm": radius, "removed_vertices": int((~keep).sum())}
    if len(T) == 0:
        raise InputError(f"{where}: no scan triangle is left after cleaning and cropping", path=where)
    surf = _native.register.Surface(V, T)  # once, on the cropped scan
    lap("crop")

    # 5. Rigid ICP.
    rigid = _native.register.rigid_icp(tV, V, surf.normals, _native.register.vertex_normals(tV, tT), pose,
                                       _rigid_options(o, o.rigid_iterations))
    pose = rigid.transform
    report["rigid_icp"] = {"iterations": int(rigid.iterations), "rms_mm": float(rigid.final_rms * MM_PER_CM),
                           "inlier_fraction": float(rigid.n_inliers / len(tV)), "scale": float(pose.s)}
    lap("rigid_icp")

    # 6. Model-based ICP.
    start = pose.apply(tV)
    lmv = lm_idx if len(lm_idx) else None
    lmp = lm_pts if len(lm_idx) else None
    fitted = o.morphable_model_fit and template.basis is not None
    if fitted:
        mo = _native.register.MorphableModelFitOptions()
        mo.iterations = o.morphable_model_iterations
        mo.landmark_weight = o.landmark_weight
        mo.with_scale = o.with_scale
        mo.rules.reject_factor = o.reject_factor
        mo.rules.reject_angle_degrees = o.reject_angle_degrees
        mo.rules.threads = o.threads
        fit = _native.register.fit_morphable_model(tV, template.basis, template.sd, tT, surf, lmv, lmp, pose, mo)
        pose = fit.pose
        start = fit.vertices
        report["morphable_model_fit"] = {"iterations": int(fit.iterations), "rms_mm": float(fit.rms[-1] * MM_PER_CM),
                                         "shapes": int(template.basis.shape[0])}
    lap("morphable_model_fit")

    # 7. Non-rigid ICP.
    stages = o.stages if o.stages is not None else (STAGES_AFTER_MODEL_FIT if fitted else None)
    no = _native.register.NonrigidIcpOptions()
    if stages is not None:
        no.stages = [_native.register.NonrigidStage(*s) for s in stages]
    no.rules.reject_angle_degrees = o.reject_angle_degrees
    no.rules.threads = o.threads
    no.tangential_weight = o.tangential_weight
    if C is not None:
        no.colour_weight = o.colour_weight
        no.template_colours = template_colours
        no.scan_colours = C
    nr = _native.register.nonrigid_icp(start, tT, surf, lmv, lmp, no)
    lap("nonrigid_icp")
    X = nr.vertices
    inlier_mask = nr.inlier_mask
    report["nonrigid_icp"] = {"iterations": int(nr.iterations), "factorisations": int(nr.factorisations),
                              "stages": [{"stiffness": s.stiffness, "landmark_weight": s.landmark_weight,
                                          "iterations": s.iterations, "rms_mm": s.rms * MM_PER_CM,
                                          "n_inliers": s.n_inliers} for s in nr.stages]}
    # Observed: the closest scan point is inside the scan; filled: it is on the scan's border, so the
    # vertex lies beyond the scan and the model (and the stiffness) put it there.
    beyond = np.asarray(surf.boundary)[T[np.asarray(surf.closest_points(X, threads=o.threads).triangles)]].any(1)
    # Which cues placed the correspondence.
    report["cues"] = (["geometry: closest points and normals"]
                      + (_landmark_cues(template, landmark_set, present) if len(lm_idx) else [])
                      + (["morphable-model fit"] if fitted else [])
                      + ([f"tangential prior {o.tangential_weight:g}"] if o.tangential_weight > 0 else [])
                      + ([f"colour: joint position + colour search, {o.colour_weight:g} cm per unit colour"]
                         if C is not None else []))
    report["surface_distance_mm"] = {"inliers": _mm_summary(nr.residuals[inlier_mask]),
                                     "all": _mm_summary(nr.residuals),
                                     "observed": _mm_summary(nr.residuals[~beyond]),
                                     "filled_beyond_scan": _mm_summary(nr.residuals[beyond])}
    report["filled_beyond_scan_fraction"] = float(beyond.mean())
    report["inlier_fraction"] = float(inlier_mask.mean())
    if len(lm_idx):
        report["landmark_error_mm"] = _mm_summary(np.linalg.norm(X[lm_idx] - lm_pts, axis=1))

    # Back to the scan's units, and into the template's frame (with the scale only if normalise_scale).
    R, t, s = np.array(pose.R), np.array(pose.t), float(pose.s)
    to_template = _native.core.Similarity(R, t, s if o.normalise_scale else 1.0).inverse()
    normalised = to_template.apply(X)
    report["pose"] = {"scale": s, "rotation": R.tolist(), "translation_cm": t.tolist(),
                      "normalise_scale": o.normalise_scale}
    report["seconds"] = times
    report["seconds_total"] = round(sum(times.values()), 4)
    return Registration(vertices=X / f, normalised=normalised, residuals_mm=nr.residuals * MM_PER_CM,
                        inlier_mask=inlier_mask, rotation=R, translation=t, scale=s, report=report)
