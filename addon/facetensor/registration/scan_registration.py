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
_reg = _native.register
# The defaults the C++ core chose, read from its default-constructed options (one home per number).
_RULES = _reg.CorrespondenceRules()
_MODEL_FIT = _reg.MorphableModelFitOptions()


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
    units: str | None = None
    clean: bool = True
    crop_radius: float | None = None
    crop_around: str = "nose_tip"
    crop_margin: float = 1.6
    rigid_iterations: int = 40
    reject_factor: float = _MODEL_FIT.rules.reject_factor   # x the median pair distance (C++: 3)
    reject_angle_degrees: float = _RULES.reject_angle_degrees  # between normals (C++: 60)
    morphable_model_fit: bool = True
    morphable_model_iterations: int = _MODEL_FIT.iterations
    landmark_weight: float = _MODEL_FIT.landmark_weight
    stages: tuple[tuple[float, float, int], ...] | None = None
    normalise_scale: bool = True
    with_scale: bool = True   # the pose has a uniform scale (Procrustes, ICP, model fit); False: rigid
    threads: int = 1
    tangential_weight: float = 0.0
    start_rotation: tuple[tuple[float, float, float], ...] | None = None
    start_rms_mm: float | None = None
    colour_weight: float = 0.0

    def validate(self) -> RegistrationOptions:
        """These options, or InputError naming the first one out of its range."""
        self._check_steps()
        self._check_weights()
        return self

    def _check_steps(self) -> None:
        if self.crop_radius is not None and not self.crop_radius >= 0:
            raise InputError(f"crop_radius={self.crop_radius!r} must be >= 0 or None")
        for name in ("rigid_iterations", "morphable_model_iterations"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} must be >= 1")
        if int(self.threads) < 0:
            raise InputError("threads must be >= 0 (0: all this process may use)")
        if self.crop_around not in ("nose_tip", "landmarks"):
            raise InputError(f"crop_around={self.crop_around!r}: use 'nose_tip' or 'landmarks'")
        if not self.crop_margin > 0:
            raise InputError("crop_margin must be > 0")

    def _check_weights(self) -> None:
        if self.start_rotation is not None and (np.shape(self.start_rotation) != (3, 3)
                                                or not np.isfinite(self.start_rotation).all()):
            raise InputError("start_rotation must be a finite 3 x 3 rotation (nested tuples) or None")
        if not 0 <= self.tangential_weight <= 1:
            raise InputError(f"tangential_weight={self.tangential_weight!r} must be in [0, 1]")
        if not (np.isfinite(self.colour_weight) and self.colour_weight >= 0):
            raise InputError(f"colour_weight={self.colour_weight!r} must be finite and >= 0")
        if not self.reject_factor > 1:
            raise InputError("reject_factor must be > 1")

    def rigid_icp_native(self, iterations: int) -> _native.register.RigidIcpOptions:
        """The rigid ICP's C++ options: these rejection rules, scale and threads, ``iterations`` steps."""
        r = _reg.RigidIcpOptions()
        r.max_iterations = iterations
        r.reject_factor = self.reject_factor
        r.reject_angle_degrees = self.reject_angle_degrees
        r.with_scale = self.with_scale
        r.threads = self.threads
        return r

    def morphable_model_fit_native(self) -> _native.register.MorphableModelFitOptions:
        """The model-based ICP's C++ options."""
        mo = _reg.MorphableModelFitOptions()
        mo.iterations = self.morphable_model_iterations
        mo.landmark_weight = self.landmark_weight
        mo.with_scale = self.with_scale
        mo.rules.reject_factor = self.reject_factor
        mo.rules.reject_angle_degrees = self.reject_angle_degrees
        mo.rules.threads = self.threads
        return mo

    def nonrigid_icp_native(self, stages) -> _native.register.NonrigidIcpOptions:
        """The non-rigid ICP's C++ options with ``stages`` ((stiffness, landmark weight, iterations)
        tuples; None: the C++ default schedule); the colour cue is the caller's (it needs the colours)."""
        no = _reg.NonrigidIcpOptions()
        if stages is not None:
            no.stages = [_reg.NonrigidStage(*s) for s in stages]
        no.rules.reject_angle_degrees = self.reject_angle_degrees
        no.rules.threads = self.threads
        no.tangential_weight = self.tangential_weight
        return no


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
    report: dict[str, object] = field(default_factory=dict)

    @property
    def pose(self) -> _native.core.Similarity:
        """Template frame (cm) -> scan frame (cm)."""
        return _native.core.Similarity(self.rotation, self.translation, self.scale)


def _mm_summary(values_cm: np.ndarray) -> dict[str, float]:
    return mm_summary(to_mm(values_cm, "cm"))


def _landmark_free_pose(template_V, scan_V, scan_N, options) -> tuple[_native.core.Similarity, list[dict], dict]:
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
    trial = options.rigid_icp_native(15)  # without source normals: no angle rule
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
        raise InputError(f"no starting orientation aligned the template to the scan ({len(tried)} of "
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


def _landmark_cues(template, landmark_set: str, present: np.ndarray) -> list[str]:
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


def register_scan(scan: Mesh, template: RegistrationTemplate, scan_landmarks: np.ndarray | None = None,
                  options: RegistrationOptions | None = None, landmark_set: str = "ibug68",
                  template_colours: np.ndarray | None = None) -> Registration:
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


class _Laps:
    """Seconds per step, each from the end of the one before (the report's ``seconds``)."""

    def __init__(self):
        self.times: dict[str, float] = {}
        self._clock = time.perf_counter()

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        self.times[name] = round(now - self._clock, 4)
        self._clock = now


@dataclass
class _Landmarks:
    """The scan's landmarks in use: template vertices ``idx`` (k,), scan points ``pts`` (k, 3; the
    template's units once converted), ``present`` (L,) which of the given rows were finite, ``given``
    the (L, 3) rows as given (scan units; None without landmarks)."""
    idx: np.ndarray
    pts: np.ndarray
    present: np.ndarray | None = None
    given: np.ndarray | None = None


@dataclass
class _WorkingScan:
    """The scan as the steps change it: vertices V (cm), triangles T, colours C (or None)."""
    V: np.ndarray
    T: np.ndarray
    C: np.ndarray | None


def _check_scan(scan: Mesh, where: str) -> None:
    if scan.n_vertices == 0 or scan.n_faces == 0:
        raise InputError(f"{where}: the scan mesh is empty", path=where)
    if not np.isfinite(scan.vertices).all():
        raise InputError(f"{where}: the scan has NaN or infinite vertex coordinates", path=where)


def _colour_cue(scan: Mesh, template, o, template_colours, where: str):
    """(template colours, scan colours) for the colour cue, or (given, None) when it is off."""
    if not (o.colour_weight > 0 and template_colours is not None):
        return template_colours, None
    template_colours = colour.check_colours(template_colours, template.n_vertices, f"{where}: the template's colours")
    C = colour.vertex_colours(scan)
    if C is None:
        raise InputError(f"{where}: colour_weight > 0 but the scan has no vertex colours or texture", path=where)
    return template_colours, C


def _scan_landmarks(template, scan_landmarks, landmark_set: str, where: str, report: dict) -> _Landmarks:
    """Which template vertices the landmarks belong to, and which are present."""
    if scan_landmarks is None:
        return _Landmarks(np.zeros(0, np.int64), np.zeros((0, 3)))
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
    report["landmarks"] = {"set": landmark_set, "given": int(len(want)), "used": int(present.sum())}
    return _Landmarks(want[present], pts[present], present, pts)


def _units_and_cleaning(scan: Mesh, o, lm: _Landmarks, landmark_set: str, C, where: str,
                        report: dict) -> tuple[_WorkingScan, float]:
    """Steps 1 and 2: the scan (and ``lm.pts``, in place) in cm, cleaned; and cm per scan unit."""
    eye_corners = lm.given if lm.given is not None and landmark_set.split("+")[0] == "ibug68" else None
    units = units_of(scan.vertices, o.units, eye_corners, where)
    f = units.cm_per_unit
    report["units"] = {"name": units.name, "cm_per_unit": f, "detected": units.detected, "reason": units.reason}
    V = scan.vertices * f
    lm.pts = lm.pts * f
    T = scan.triangles()
    if o.clean:
        cleaned = _native.preprocess.clean_mesh(V, T)
        V, T = cleaned.vertices, cleaned.triangles
        if C is not None:
            C = _colours_kept(C, scan.vertices * f, V, np.asarray(cleaned.kept_vertex))
        report["cleaning"] = {step.name: int(step.count) for step in cleaned.steps}
    return _WorkingScan(V, T, C), f


def _initial_pose(tV: np.ndarray, scan: _WorkingScan, lm: _Landmarks, o, where: str, report: dict):
    """Step 3: Procrustes on the landmarks, or the landmark-free search."""
    if len(lm.idx) >= REGISTRATION_MIN_LANDMARKS:
        p = _native.register.procrustes(tV[lm.idx], lm.pts, o.with_scale)
        report["initial_pose"] = {"method": "landmark procrustes", "landmark_rms_mm": float(p.rms * MM_PER_CM)}
        return p.transform
    pose, tried, counts = _landmark_free_pose(tV, scan.V, _native.register.vertex_normals(scan.V, scan.T), o)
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
        warnings.warn(warn, stacklevel=4)  # the caller of register_scan
    return pose


def _crop(scan: _WorkingScan, template, pose, lm: _Landmarks, o, where: str, report: dict) -> _WorkingScan:
    """Step 4: the scan within the crop radius of the posed template's nose tip, or of the landmarks."""
    tV = template.mesh.vertices
    V, T, C = scan.V, scan.T, scan.C
    radius = o.crop_radius
    if o.crop_around == "landmarks":
        if len(lm.idx) < REGISTRATION_MIN_LANDMARKS:
            raise InputError(f"{where}: crop_around='landmarks' needs landmarks", path=where)
        centre = lm.pts.mean(0)
        if radius is None:
            radius = o.crop_margin * float(np.linalg.norm(lm.pts - centre, axis=1).max()) / pose.s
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
    return _WorkingScan(V, T, C)


def _rigid_icp(tV, tT, scan: _WorkingScan, surf, pose, o, report: dict):
    """Step 5: rigid point-to-plane ICP (with scale) from ``pose``."""
    rigid = _native.register.rigid_icp(tV, scan.V, surf.normals, _native.register.vertex_normals(tV, tT), pose,
                                       o.rigid_icp_native(o.rigid_iterations))
    report["rigid_icp"] = {"iterations": int(rigid.iterations), "rms_mm": float(rigid.final_rms * MM_PER_CM),
                           "inlier_fraction": float(rigid.n_inliers / len(tV)), "scale": float(rigid.transform.s)}
    return rigid.transform


def _model_fit(template, tT, surf, lm: _Landmarks, pose, o, report: dict):
    """Step 6: (pose, start vertices, fitted): the model-based ICP when the template has a model."""
    tV = template.mesh.vertices
    if not (o.morphable_model_fit and template.basis is not None):
        return pose, pose.apply(tV), False
    lmv, lmp = (lm.idx, lm.pts) if len(lm.idx) else (None, None)
    fit = _native.register.fit_morphable_model(tV, template.basis, template.sd, tT, surf, lmv, lmp, pose,
                                               o.morphable_model_fit_native())
    report["morphable_model_fit"] = {"iterations": int(fit.iterations), "rms_mm": float(fit.rms[-1] * MM_PER_CM),
                                     "shapes": int(template.basis.shape[0])}
    return fit.pose, fit.vertices, True


def _nonrigid_icp(start, tT, surf, scan: _WorkingScan, lm: _Landmarks, fitted: bool, o, template_colours,
                  report: dict):
    """Step 7: optimal-step non-rigid ICP from ``start``, with the landmark and colour terms."""
    stages = o.stages if o.stages is not None else (STAGES_AFTER_MODEL_FIT if fitted else None)
    no = o.nonrigid_icp_native(stages)
    if scan.C is not None:
        no.colour_weight = o.colour_weight
        no.template_colours = template_colours
        no.scan_colours = scan.C
    lmv, lmp = (lm.idx, lm.pts) if len(lm.idx) else (None, None)
    nr = _native.register.nonrigid_icp(start, tT, surf, lmv, lmp, no)
    report["nonrigid_icp"] = {"iterations": int(nr.iterations), "factorisations": int(nr.factorisations),
                              "stages": [{"stiffness": s.stiffness, "landmark_weight": s.landmark_weight,
                                          "iterations": s.iterations, "rms_mm": s.rms * MM_PER_CM,
                                          "n_inliers": s.n_inliers} for s in nr.stages]}
    return nr


def _report_fit(report: dict, nr, surf, scan: _WorkingScan, template, landmark_set: str, lm: _Landmarks,
                fitted: bool, o) -> None:
    """The cues that placed the correspondence and the fit's distances (mm) to the scan."""
    X, inlier_mask = nr.vertices, nr.inlier_mask
    # Observed: the closest scan point is inside the scan; filled: it is on the scan's border, so the
    # vertex lies beyond the scan and the model (and the stiffness) put it there.
    beyond = np.asarray(surf.boundary)[scan.T[np.asarray(surf.closest_points(X, threads=o.threads).triangles)]].any(1)
    report["cues"] = (["geometry: closest points and normals"]
                      + (_landmark_cues(template, landmark_set, lm.present) if len(lm.idx) else [])
                      + (["morphable-model fit"] if fitted else [])
                      + ([f"tangential prior {o.tangential_weight:g}"] if o.tangential_weight > 0 else [])
                      + ([f"colour: joint position + colour search, {o.colour_weight:g} cm per unit colour"]
                         if scan.C is not None else []))
    report["surface_distance_mm"] = {"inliers": _mm_summary(nr.residuals[inlier_mask]),
                                     "all": _mm_summary(nr.residuals),
                                     "observed": _mm_summary(nr.residuals[~beyond]),
                                     "filled_beyond_scan": _mm_summary(nr.residuals[beyond])}
    report["filled_beyond_scan_fraction"] = float(beyond.mean())
    report["inlier_fraction"] = float(inlier_mask.mean())
    if len(lm.idx):
        report["landmark_error_mm"] = _mm_summary(np.linalg.norm(X[lm.idx] - lm.pts, axis=1))


def _register(scan, template, scan_landmarks, o, landmark_set, where, template_colours=None) -> Registration:
    lap = _Laps()
    _check_scan(scan, where)
    report: dict[str, object] = {"scan": where, "template": template.name,
                                 "scan_vertices": scan.n_vertices, "scan_faces": scan.n_faces}
    # The colour cue: the template's colours against the scan's, carried through cleaning and cropping.
    template_colours, C = _colour_cue(scan, template, o, template_colours, where)
    lm = _scan_landmarks(template, scan_landmarks, landmark_set, where, report)
    work, f = _units_and_cleaning(scan, o, lm, landmark_set, C, where, report)
    lap("units_and_cleaning")
    tV, tT = template.mesh.vertices, template.triangles()
    pose = _initial_pose(tV, work, lm, o, where, report)
    lap("initial_pose")
    work = _crop(work, template, pose, lm, o, where, report)
    surf = _native.register.Surface(work.V, work.T)  # once, on the cropped scan
    lap("crop")
    pose = _rigid_icp(tV, tT, work, surf, pose, o, report)
    lap("rigid_icp")
    pose, start, fitted = _model_fit(template, tT, surf, lm, pose, o, report)
    lap("morphable_model_fit")
    nr = _nonrigid_icp(start, tT, surf, work, lm, fitted, o, template_colours, report)
    lap("nonrigid_icp")
    _report_fit(report, nr, surf, work, template, landmark_set, lm, fitted, o)

    # Back to the scan's units, and into the template's frame (with the scale only if normalise_scale).
    X = nr.vertices
    R, t, s = np.array(pose.R), np.array(pose.t), float(pose.s)
    to_template = _native.core.Similarity(R, t, s if o.normalise_scale else 1.0).inverse()
    normalised = to_template.apply(X)
    report["pose"] = {"scale": s, "rotation": R.tolist(), "translation_cm": t.tolist(),
                      "normalise_scale": o.normalise_scale}
    report["seconds"] = lap.times
    report["seconds_total"] = round(sum(lap.times.values()), 4)
    return Registration(vertices=X / f, normalised=normalised, residuals_mm=nr.residuals * MM_PER_CM,
                        inlier_mask=nr.inlier_mask, rotation=R, translation=t, scale=s, report=report)
