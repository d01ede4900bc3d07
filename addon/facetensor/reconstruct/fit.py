"""A face on the ICT topology from a photo's 68 iBUG landmarks (the shape half of issue 12's
reconstruction; the numerics are _native.reconstruct's: camera.h and fit_face.h).

``fit_photo(image_size, landmarks, model, options)`` checks the landmarks against the image (each
error naming the file), fits camera, identity and expression (the jaw outline 0-16 sliding along the
model's silhouette), and reports the reprojection error per iBUG group, in pixels and as a fraction
of the inter-ocular distance, the head's angles, the time of each step and warnings.
"""
from __future__ import annotations

import math
import time
import warnings as _warnings
from dataclasses import dataclass, field

import numpy as np

from .. import _native
from ..errors import InputError
from ..io.landmarks import IBUG68_GROUPS, IBUG68_JAW, IBUG68_POINTS

JAW = range(0, IBUG68_JAW)      # iBUG's face outline: slides along the silhouette
OUTER_EYE_CORNERS = (36, 45)    # the inter-ocular distance of 300-W's normalised error
MIN_LANDMARKS = 8               # fewer do not determine a camera and a shape with any margin
YAW_WARNING_DEGREES = 60.0

_R = _native.reconstruct


@dataclass
class PhotoFitOptions:
    """The fit's choices; the regularisation defaults were chosen by ``make eval-photo`` (docs/photo.md)."""
    identity_regularisation: float = _R.FaceFitOptions().identity_regularisation
    expression_regularisation: float = _R.FaceFitOptions().expression_regularisation
    iterations: int = _R.FaceFitOptions().iterations
    n_identity: int = -1                 # identity modes (-1: all)
    fit_expression: bool = True
    contour: bool = True                 # the jaw outline slides; False: fixed landmark vertices
    contour_weight: float = _R.FaceFitOptions().contour_weight
    perspective: bool = False            # refine to a pinhole camera
    focal: float | None = None        # pixels; None: EXIF's, else default_focal_length (50 mm equivalent)

    def native(self, image_size: tuple[int, int], focal: float | None) -> _R.FaceFitOptions:
        o = _R.FaceFitOptions()
        o.identity_regularisation = float(self.identity_regularisation)
        o.expression_regularisation = float(self.expression_regularisation)
        o.iterations = int(self.iterations)
        o.n_identity = int(self.n_identity)
        o.fit_expression = bool(self.fit_expression)
        o.contour_weight = float(self.contour_weight)
        if self.perspective:
            o.perspective = True
            o.focal = float(focal if focal else _R.default_focal_length(*image_size))
            o.principal_point = np.array([image_size[0] / 2.0, image_size[1] / 2.0])
        return o


@dataclass
class PhotoFit:
    """A face fitted to one photo: its cameras, identity and expression weights, vertices and errors."""
    camera: object                      # _native.reconstruct.Camera: perspective when options.perspective
    orthographic: object                # the scaled-orthographic Camera (always fitted first)
    identity: np.ndarray                # (n_identity,) N(0, 1) weights
    expression: np.ndarray              # (n_expression,) in [0, 1]
    expression_names: list[str]
    vertices: np.ndarray                # (n, 3) ICT topology, model frame (cm)
    landmarks: np.ndarray               # (68, 2) the input, NaN where missing
    projected: np.ndarray               # (68, 2) the fitted landmark vertices' projections, NaN where missing
    landmark_vertices: np.ndarray       # (68,) the vertex each landmark ended on (-1: missing)
    reprojection: dict[str, dict[str, float]]  # group -> {"rms_px", "max_px", "rms_iod", "n"}
    inter_ocular_px: float
    angles: dict[str, float]            # yaw, pitch, roll in degrees
    timings: dict[str, float]           # seconds per step
    warnings: list[str] = field(default_factory=list)
    focal: float | None = None
    source: str = ""

    def report(self) -> dict:
        """A JSON-ready summary (camera, coefficients, errors, timings, warnings)."""
        cam = {"kind": "perspective" if self.focal else "scaled_orthographic",
               "R": np.asarray(self.camera.R).tolist(), "t": np.asarray(self.camera.t).tolist()}
        if self.focal:
            cam.update(focal_px=float(self.camera.focal),
                       principal_point=np.asarray(self.camera.principal_point).tolist())
        else:
            cam["s"] = float(self.camera.s)
        return {"source": self.source, "camera": cam, "angles_degrees": self.angles,
                "reprojection": self.reprojection, "inter_ocular_px": self.inter_ocular_px,
                "identity": self.identity.tolist(),
                "expression": {n: float(w) for n, w in zip(self.expression_names, self.expression, strict=True)},
                "timings_s": self.timings, "warnings": self.warnings}


class PhotoModel:
    """The ICT model prepared for photo fits: the arrays the fit reads in place, the triangles, and
    the jaw outline's candidate rows (built once per set of present landmarks)."""

    def __init__(self, ict, contour_options: _R.ContourOptions | None = None):
        self.ict = ict
        self.mean = np.ascontiguousarray(ict.neutral.vertices, np.float64)
        self.identity = np.ascontiguousarray(ict.identity_deltas, np.float32)
        self.expression = np.ascontiguousarray(ict.expression_deltas, np.float32)
        self.triangles = ict.neutral.triangles()
        self.landmarks68 = np.asarray(ict.landmarks68, np.int64)
        if len(self.landmarks68) != IBUG68_POINTS:
            raise InputError(f"{ict.source}: the model has {len(self.landmarks68)} landmark vertices, not the "
                             f"{IBUG68_POINTS} iBUG ones", ict.source)
        self.contour_options = contour_options or _R.ContourOptions()
        self._contours: dict[bytes, object] = {}

    def contour(self, present: np.ndarray):
        key = present.tobytes()
        if key not in self._contours:
            idx = np.flatnonzero(present)
            self._contours[key] = _R.landmark_contour(self.mean, self.triangles, self.landmarks68[idx],
                                                      [bool(i in JAW) for i in idx], self.contour_options)
        return self._contours[key]


def check_landmarks(landmarks: np.ndarray, image_size: tuple[int, int] | None, source: str = "") -> np.ndarray:
    """The (68, 2) landmarks as float64, or InputError naming ``source``: wrong shape, infinite values,
    outside the image, fewer than MIN_LANDMARKS present, or present points (near) collinear."""
    where = source or "the landmarks"
    pts = np.asarray(landmarks, np.float64)
    if pts.ndim != 2 or pts.shape != (IBUG68_POINTS, 2):
        raise InputError(f"{where}: need the {IBUG68_POINTS} iBUG landmarks as x y pixels, got shape {pts.shape}",
                         source or None)
    if np.isinf(pts).any():
        raise InputError(f"{where}: landmark {int(np.flatnonzero(np.isinf(pts).any(1))[0])} is infinite",
                         source or None)
    present = ~np.isnan(pts).any(1)
    if present.sum() < MIN_LANDMARKS:
        raise InputError(f"{where}: {int(present.sum())} landmarks present; the fit needs at least "
                         f"{MIN_LANDMARKS}", source or None)
    if image_size is not None:
        w, h = image_size
        p = pts[present]
        outside = (p[:, 0] < 0) | (p[:, 0] > w) | (p[:, 1] < 0) | (p[:, 1] > h)
        if outside.any():
            k = int(np.flatnonzero(present)[np.flatnonzero(outside)[0]])
            raise InputError(f"{where}: landmark {k} at ({pts[k, 0]:.1f}, {pts[k, 1]:.1f}) lies outside the "
                             f"{w} x {h} image ({int(outside.sum())} landmarks outside)", source or None)
    centred = pts[present] - pts[present].mean(0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if not sv[0] > 0 or sv[1] < 1e-3 * sv[0]:
        raise InputError(f"{where}: the landmarks are collinear (or all at one point): no face to fit",
                         source or None)
    return pts


def fit_photo(image_size: tuple[int, int] | None, landmarks: np.ndarray, model: PhotoModel,
              options: PhotoFitOptions | None = None, *, source: str = "",
              focal_35mm: float | None = None) -> PhotoFit:
    """Fit ``model`` to (68, 2) landmark pixels (NaN rows: missing) of an image of ``image_size``
    (width, height; None skips the inside-the-image check and needs ``options.focal`` for a
    perspective fit). ``source`` names the landmark file in errors; ``focal_35mm`` (EXIF) sets the
    perspective focal length unless ``options.focal`` does."""
    options = options or PhotoFitOptions()
    timings = {}
    t0 = time.perf_counter()
    pts = check_landmarks(landmarks, image_size, source)
    present = ~np.isnan(pts).any(1)
    idx = np.flatnonzero(present)
    focal = options.focal
    if options.perspective and focal is None:
        if image_size is None:
            raise InputError("a perspective fit needs the image size or a focal length")
        if focal_35mm:
            focal = _R.focal_length_from_35mm(focal_35mm, *image_size)
    contour = model.contour(present) if options.contour else _R.LandmarkContour()
    native = options.native(image_size or (0, 0), focal)
    native.compose = False  # composed below, timed on its own: the fit is camera + shape + outline
    timings["checks"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fit = _R.fit_face(np.ascontiguousarray(pts[idx]), model.landmarks68[idx], model.mean, model.identity,
                      model.expression, contour, native)
    timings["fit"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    vertices = _R.compose_face(model.mean, model.identity, model.expression, fit.identity, fit.expression)
    timings["compose"] = time.perf_counter() - t0

    projected = np.full((IBUG68_POINTS, 2), np.nan)
    projected[idx] = fit.projected
    vertices68 = np.full(IBUG68_POINTS, -1, np.int64)
    vertices68[idx] = fit.landmark_vertices
    iod = float(np.linalg.norm(pts[OUTER_EYE_CORNERS[0]] - pts[OUTER_EYE_CORNERS[1]]))
    errors = np.linalg.norm(projected - pts, axis=1)
    reprojection = {}
    start = 0
    for name, size, _ in IBUG68_GROUPS + (("all", IBUG68_POINTS, ()),):
        sel = slice(0, IBUG68_POINTS) if name == "all" else slice(start, start + size)
        e = errors[sel][present[sel]]
        if name != "all":
            start += size
        if e.size:
            rms = float(np.sqrt(np.mean(e ** 2)))
            reprojection[name] = {"rms_px": rms, "max_px": float(e.max()), "n": int(e.size),
                                  "rms_iod": rms / iod if math.isfinite(iod) and iod > 0 else float("nan")}
    camera = fit.camera
    yaw, pitch, roll = (float(a) for a in _R.head_angles(np.asarray(camera.R)))
    warns = []
    if abs(yaw) > YAW_WARNING_DEGREES:
        warns.append(f"the head is turned {abs(yaw):.0f} degrees (yaw) from frontal, beyond "
                     f"{YAW_WARNING_DEGREES:.0f}: the far side's shape and the outline are guesses")
    if not present.all():
        warns.append(f"{int((~present).sum())} of {IBUG68_POINTS} landmarks missing")
    for w in warns:
        _warnings.warn(f"{source or 'fit_photo'}: {w}", stacklevel=2)
    return PhotoFit(camera=camera, orthographic=fit.orthographic, identity=np.array(fit.identity),
                    expression=np.array(fit.expression), expression_names=list(model.ict.expression_names),
                    vertices=vertices, landmarks=pts, projected=projected,
                    landmark_vertices=vertices68, reprojection=reprojection, inter_ocular_px=iod,
                    angles={"yaw": yaw, "pitch": pitch, "roll": roll}, timings=timings, warnings=warns,
                    focal=float(native.focal) if camera.perspective else None, source=source)
