"""One person's scans onto the template, consistently: identity and scale once per subject.

Registering each scan on its own lets every scan choose its own identity
coefficients, scale and non-rigid detail, so the same skin point lands on
different template vertices from one expression to the next (drift), and the
scale follows the expression. Here the subject's neutral (or first) scan is
registered as usual; its result, in the template's frame at its own scale,
becomes the subject's template: the person's shape, detail included, with the
template's expression shapes (scaled to the person) as the only model. Every
other scan of the subject is registered onto that template with the scale held
(a rigid pose), so only the pose, the expression coefficients and the non-rigid
residual are fitted per scan, and all of them are normalised by the one
subject scale. An expression whose model fit stays far worse than the
neutral's (a wide-open mouth the closed template cannot reach by closest
points) is fitted again from the largest expression shape half on, and the
better fit is kept.

With ``options.colour_weight`` > 0 and a neutral scan that has colour (vertex
colours or a texture), the neutral's colour is sampled onto the registered
template's vertices (closest point on the neutral scan) and every expression's
non-rigid correspondence search is by position and colour together: the same
skin keeps its colour from one expression to the next where geometry alone
lets a vertex slide.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from .. import _native
from ..errors import InputError
from ..io.mesh import Mesh
from . import colour
from .scan_registration import Registration, RegistrationOptions, register_scan
from .template import RegistrationTemplate

# An expression's model fit whose RMS exceeds this many times its neutral's is tried again (below).
RETRY_FIT_RMS = 2.0


def subject_template(template: RegistrationTemplate, neutral: Registration) -> RegistrationTemplate:
    """The subject's template from its neutral registration: that face in the template's frame at the
    subject's scale (pose rotation and translation removed), with the template's expression shapes
    (``template.n_identity`` onwards) scaled by the subject's scale as its morphable model."""
    f = float(neutral.report["units"]["cm_per_unit"])
    s = float(neutral.scale)
    rigid = _native.core.Similarity(neutral.rotation, neutral.translation, 1.0).inverse()
    person = rigid.apply(neutral.vertices * f)  # template frame, the subject's size (cm)
    basis = sd = None
    if template.basis is not None and template.basis.shape[0] > template.n_identity:
        basis = np.ascontiguousarray(template.basis[template.n_identity:] * np.float32(s))
        sd = template.sd[template.n_identity:]
    return RegistrationTemplate(template.mesh.with_vertices(person), template.landmarks, template.nose_tip,
                                basis, sd, template.units, f"{template.name}, subject of {neutral.report['scan']}",
                                n_identity=0)


def register_subject(scans: Sequence[Mesh], template: RegistrationTemplate,
                     landmarks: Sequence[np.ndarray | None] | None = None,
                     options: RegistrationOptions | None = None, neutral: int = 0,
                     landmark_set: str = "ibug68",
                     progress: Callable[[int, int], None] | None = None) -> list[Registration]:
    """Register one person's ``scans`` (the same person, any expressions) consistently.

    ``neutral``: the index of the scan whose registration fixes the person's identity and scale
    (their neutral expression where there is one). ``landmarks``: one entry per scan (None for none),
    as in ``register_scan``. ``progress(done, total)``: called after each scan (the neutral first).
    Returns the registrations in the order of ``scans``; each has the
    subject's scale, and ``normalised`` divides by that one scale (with ``normalise_scale``).
    Raises what ``register_scan`` raises, naming the scan."""
    scans = list(scans)
    if not scans:
        raise InputError("register_subject: no scans")
    if not 0 <= neutral < len(scans):
        raise InputError(f"register_subject: neutral={neutral} outside 0..{len(scans) - 1}")
    lms = list(landmarks) if landmarks is not None else [None] * len(scans)
    if len(lms) != len(scans):
        raise InputError(f"register_subject: {len(lms)} landmark entries for {len(scans)} scans")
    o = (options or RegistrationOptions()).validate()
    first = register_neutral(scans[neutral], template, lms[neutral], o, landmark_set)
    person = subject_template(template, first)
    colours = neutral_colours(scans[neutral], first, o.threads) if o.colour_weight > 0 else None
    if o.colour_weight > 0:
        first.report["subject"]["colour"] = ("sampled onto the template for the expressions" if colours is not None
                                             else "the neutral scan has no colour: the colour cue is not used")
    out: list[Registration | None] = [None] * len(scans)
    out[neutral] = first
    done = 1
    if progress is not None:
        progress(done, len(scans))
    for k, scan in enumerate(scans):
        if k != neutral:
            out[k] = register_expression(scan, person, first, lms[k], o, landmark_set, colours)
            done += 1
            if progress is not None:
                progress(done, len(scans))
    return out


def neutral_colours(scan: Mesh, neutral: Registration, threads: int = 1) -> np.ndarray | None:
    """(n, 3) the neutral scan's colour at each registered template vertex (its closest point on the
    scan, both in the scan's units), or None when the scan has no vertex colours or texture."""
    C = colour.vertex_colours(scan)
    if C is None:
        return None
    return colour.colours_at(neutral.vertices, scan.vertices, scan.triangles(), C, threads)


def register_neutral(scan: Mesh, template: RegistrationTemplate, landmarks: np.ndarray | None,
                     options: RegistrationOptions, landmark_set: str = "ibug68") -> Registration:
    """The scan that fixes a subject's identity and scale: registered as ``register_scan`` does."""
    r = register_scan(scan, template, landmarks, options, landmark_set)
    r.report["subject"] = {"role": "neutral: fixes the identity and scale", "scale": float(r.scale)}
    return r


def register_expression(scan: Mesh, person: RegistrationTemplate, neutral: Registration,
                        landmarks: np.ndarray | None, options: RegistrationOptions,
                        landmark_set: str = "ibug68", colours: np.ndarray | None = None) -> Registration:
    """Another scan of the subject onto ``person`` (``subject_template``), the person's size held
    (a rigid pose), in the neutral's units unless ``options.units`` says otherwise. ``colours``:
    the person's per-vertex colour (``neutral_colours``) for the colour cue, or None."""
    held = replace(options, with_scale=False, units=options.units or neutral.report["units"]["name"])
    if landmarks is None and "starts" in neutral.report.get("initial_pose", {}):
        # Landmark-free: the person in one session mostly faces the same way, so the neutral's
        # orientation is tried first, and kept when it fits about as well as the neutral's best start.
        held = replace(held, start_rotation=tuple(map(tuple, np.asarray(neutral.rotation, float))),
                       start_rms_mm=min(c["rms_mm"] for c in neutral.report["initial_pose"]["starts"]))
    r = register_scan(scan, person, landmarks, held, landmark_set, colours)
    base, fit = _fit_rms(neutral), _fit_rms(r)
    if person.basis is not None and base and fit and fit > RETRY_FIT_RMS * base:
        # A model fit stuck far above the neutral's: most often a wide-open mouth whose chin the closed
        # template slid onto. Start again from the largest expression shape half on (the ICT's jawOpen)
        # and keep whichever fits the scan better.
        k = int(np.argmax(np.linalg.norm(person.basis, axis=1)))
        start = person.mesh.vertices + 0.5 * person.basis[k].reshape(-1, 3)
        again = register_scan(scan, replace(person, mesh=person.mesh.with_vertices(start)), landmarks, held,
                              landmark_set, colours)
        retry = {"shape": k, "fit_rms_mm": [fit, _fit_rms(again)],
                 "kept": "retry" if _fit_rms(again) < fit else "first"}
        if _fit_rms(again) < fit:
            r = again
        r.report["retried_from_open_shape"] = retry
    return _held(r, neutral, options.normalise_scale)


def _fit_rms(r: Registration) -> float | None:
    return r.report.get("morphable_model_fit", {}).get("rms_mm")


def _held(r: Registration, neutral: Registration, normalise_scale: bool) -> Registration:
    """A registration onto the subject's template, expressed with the subject's scale: the pose
    becomes (s R, t) from the template's frame, and ``normalised`` divides by s (when asked)."""
    s = float(neutral.scale)
    if normalise_scale:
        r.normalised = r.normalised / s
    r.scale = s
    r.report["pose"]["scale"] = s
    r.report["subject"] = {"role": "expression: identity and scale held from the neutral",
                           "neutral": neutral.report["scan"], "scale": s}
    r.report["cues"] = r.report.get("cues", []) + ["the subject's identity and scale (from the neutral)"]
    return r
