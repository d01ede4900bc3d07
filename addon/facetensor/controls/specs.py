"""Control specs: what a control holds before Blender sees it.

A spec is a name, one control unit's per-vertex displacement, a range, a family,
the tooltip text and the source record. ``control_from_displacement`` is the one
way to make one, whatever the displacement came from; the functions below make
the specs of each model kind with it. ``blender/controls.py`` writes them.
"""
from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import combinations

import numpy as np

from .. import _native
from ..data.ict import N_VERTICES, REGIONS
from ..errors import InputError
from ..model.limits import LIMIT_SD
from .families import ASM_MODE, EXPRESSION, LANDMARK, TRANSITION, check_family, check_transition_style
from .naming import MARK, check_name, control_name, property_name, safe_name, shape_key_name
from .records import ControlRecord, ModelSource, Source, TransferSource

SLIDER_LIMIT = 10.0  # Blender's shape-key slider range is [-10, 10]


@dataclass(frozen=True)
class ControlSpec:
    """One control to add: its name, one unit's displacement, range, family, tooltip text and source."""
    name: str
    delta: np.ndarray  # (n, 3) float32
    range: tuple[float, float]
    family: str
    text: str          # the tooltip after "facetensor: "
    source: Source

    @property
    def property_name(self) -> str:
        return property_name(self.name)

    @property
    def shape_key_name(self) -> str:
        return shape_key_name(self.name)

    @property
    def description(self) -> str:
        return f"{MARK} {self.text}"

    @property
    def record(self) -> ControlRecord:
        return ControlRecord(self.family, self.shape_key_name, self.range, self.source)


def control_from_displacement(name: str, displacement, range: tuple[float, float], family: str,
                              source: Source, text: str = "") -> ControlSpec:
    """The spec of a control ``facetensor_<name>`` whose value 1 moves every vertex by
    ``displacement`` ((n, 3), model units), bounded to ``range`` (within Blender's
    ±10 slider limit), of ``family``, made from ``source`` (a ModelSource or a
    TransferSource). ``text`` is the tooltip after "facetensor: " (default: the family).
    Raises InputError naming the control for a bad name, shape, value or range."""
    check_name(name)
    check_family(family)
    if not isinstance(source, (ModelSource, TransferSource)):
        raise InputError(f"control {name!r}: the source must be a ModelSource or TransferSource, "
                         f"got {type(source).__name__}")
    delta = np.asarray(displacement)
    if delta.ndim != 2 or delta.shape[1] != 3 or delta.shape[0] == 0:
        raise InputError(f"control {name!r}: the displacement must be an (n, 3) array, got shape {delta.shape}")
    delta = np.ascontiguousarray(delta, np.float32)
    if not np.isfinite(delta).all():
        raise InputError(f"the displacement of control {name!r} has NaN or infinite values")
    try:
        lo, hi = (float(v) for v in range)
    except (TypeError, ValueError):
        raise InputError(f"control {name!r}: the range must be two numbers, got {range!r}") from None
    if not lo < hi:
        raise InputError(f"control {name!r} has an empty range {(lo, hi)}")
    if lo < -SLIDER_LIMIT or hi > SLIDER_LIMIT:
        raise InputError(f"control {name!r}: the range {(lo, hi)} is outside Blender's shape-key slider "
                         f"limits ±{SLIDER_LIMIT:g}")
    return ControlSpec(name, delta, (lo, hi), family, text or family, source)


def check_batch(specs: Sequence[ControlSpec], n_vertices: int) -> None:
    """The checks of a batch that need no Blender: one displacement per vertex, no name twice."""
    seen = set()
    for s in specs:
        if s.delta.shape != (n_vertices, 3):
            raise InputError(f"control {s.name!r} has {s.delta.shape[0]} displacements for {n_vertices} vertices")
        if s.name in seen:
            raise InputError(f"two controls would be called {s.name!r}")
        seen.add(s.name)


SNAP_SCALE = 0.15     # a fitted scale this close (relative) to a power of ten is a change of length unit
SNAP_DEGREES = 10.0   # a fitted rotation this close to an axis-aligned one is an axis convention


def _centred(points) -> np.ndarray:
    p = np.asarray(points, np.float64)
    return p - p.mean(0)


def _snapped_scale(s: float) -> float:
    unit = 10.0 ** round(np.log10(s))
    return unit if abs(s / unit - 1.0) <= SNAP_SCALE else s


def _snapped_rotation(R: np.ndarray) -> np.ndarray:
    def angle(Q):  # degrees between R and Q
        return np.degrees(np.arccos(np.clip((np.trace(Q.T @ R) - 1.0) / 2.0, -1.0, 1.0)))
    best = min(_native.core.axis_aligned_rotations(), key=angle)
    return np.asarray(best, np.float64) if angle(best) <= SNAP_DEGREES else R


def rest_frame(rest: np.ndarray, mean: np.ndarray) -> tuple[float, np.ndarray]:
    """How a model's shapes sit in a rest shape in vertex correspondence with its mean:
    (similarity, A) with A = s R (3 x 3) taking a model displacement into the rest shape's
    frame and units. The similarity is the cosine of the two centred shapes after the best
    similarity alignment (Procrustes): near 1 for the same vertex order whatever the
    rotation, scale or position, far from it for a reordered mesh. A scale within
    ``SNAP_SCALE`` of a power of ten is taken as exactly that unit change (cm -> m is 0.01),
    a rotation within ``SNAP_DEGREES`` of an axis-aligned one as exactly that (Y-up -> Z-up):
    another person's head on the same topology is not a change of frame."""
    a, b = _centred(mean), _centred(rest)
    fit = _native.register.procrustes(a, b, True)
    s, R = float(fit.transform.s), np.asarray(fit.transform.R, np.float64)
    aligned = a @ R.T
    similarity = float(np.sum(aligned * b) / (np.linalg.norm(aligned) * np.linalg.norm(b) + 1e-30))
    return similarity, _snapped_scale(s) * _snapped_rotation(R)


def correspondence_similarity(rest: np.ndarray, mean: np.ndarray) -> float:
    """The similarity of ``rest_frame``: invariant to rotation, scale and position."""
    return rest_frame(rest, mean)[0]


def check_correspondence(rest: np.ndarray, model, what: str, min_similarity: float = 0.9,
                         path: str | None = None) -> np.ndarray:
    """Raise unless the rest shape ``rest`` ((n, 3), of ``what``, e.g. "object 'Head'") can be in
    vertex correspondence with ``model`` (anything with ``vertex_count``, ``mean``, ``source``),
    in any rotation, scale and position; returns the 3 x 3 map of ``rest_frame`` from the
    model's displacements to the rest shape's frame and units (``in_frame``)."""
    n = len(rest)
    if n != model.vertex_count:
        raise InputError(f"{what} has {n} vertices; the model ({model.source or 'file'}) was made for "
                         f"{model.vertex_count}. {_what_to_do(n, model.vertex_count)}", path)
    sim, frame = rest_frame(rest, model.mean)
    if not sim >= min_similarity:
        raise InputError(f"{what} has the model's vertex count but not its vertex order "
                         f"(shape similarity {sim:.2f} < {min_similarity}); use a face on the model's "
                         "template topology, its vertices in the template's order", path)
    return frame


def _what_to_do(n_mesh: int, n_model: int) -> str:
    """The way forward for a vertex-count mismatch, naming the ICT regions when they are the cause."""
    regions = {N_VERTICES: "the full ICT head", **{v: f"the ICT {k} area" for k, v in REGIONS.items()}}
    if n_mesh in regions and n_model in regions:
        crop = next((k for k, v in REGIONS.items() if v == n_mesh), None)
        how = f"--crop {crop}" if crop else "no --crop"
        return (f"This mesh is {regions[n_mesh]} and the model is for {regions[n_model]}: train the "
                f"model on this region (faces made with {how}, then train-*; docs/simulated-dataset.md), "
                "bind this head to the template (Own Head > Bind Head), or use a mesh of the model's region")
    return ("A model is made for one topology: bind the head first (facetensor > Own Head > Bind Head), "
            "then add the controls, or train on faces of this topology")


def in_frame(specs: Sequence[ControlSpec], frame: np.ndarray) -> list[ControlSpec]:
    """``specs`` with every displacement taken through ``frame`` (3 x 3, from ``check_correspondence``)
    into the object's local frame and units; unchanged where ``frame`` is the identity."""
    frame = np.asarray(frame, np.float64)
    if np.array_equal(frame, np.eye(3)):
        return list(specs)
    return [replace(s, delta=np.ascontiguousarray(s.delta.astype(np.float64) @ frame.T, np.float32))
            for s in specs]


def model_source(model, path=None) -> ModelSource:
    """The source record of ``model``, read from the file ``path`` (None: not from a file)."""
    kind = getattr(type(model), "kind", None)  # the model file's kind (controls.model_kinds)
    if kind is None:
        raise InputError(f"a {type(model).__name__} has no controls")
    if path is None:
        return ModelSource(kind, learnt_from=model.source)
    return ModelSource.of_file(path, kind, model.source)


# --- the families of the models -------------------------------------------------------


def slider_range(lo: float, hi: float) -> tuple[float, float]:
    """A model's range clipped into Blender's slider limits."""
    return (float(np.clip(lo, -SLIDER_LIMIT, SLIDER_LIMIT)), float(np.clip(hi, -SLIDER_LIMIT, SLIDER_LIMIT)))


def _walk_text(a: str, b: str) -> str:
    return f"{a} (0) to {b} (1)"


def two_class_spec(model, name: str | None = None, source: Source | None = None,
                   family: str | None = None, extra: str = "") -> ControlSpec:
    """A two-class model's control: ``model.delta`` (0 the first class's mean face, 1 the
    second's) over its ±3 sd range. From the neutral it is an expression, between two other
    classes a transition (unless ``family`` says otherwise). ``extra`` ends the tooltip."""
    lo, hi = slider_range(*model.control_range)
    a, b = model.classes
    family = family or (EXPRESSION if a == "neutral" else TRANSITION)
    if family == EXPRESSION and a == "neutral":
        text = f"expression, {b}: 0 neutral, 1 the typical {b} of the training faces{extra}"
    else:
        text = f"{family}, {_walk_text(a, b)}{extra}"
    return control_from_displacement(name or control_name(model), model.delta, (lo, hi), family,
                                     source or model_source(model), text)


def strongest_level_spec(model, pair, e: str, source: Source) -> ControlSpec:
    """A tensor model's expression control for class ``e`` in the slider convention: 0 is
    neutral and 1 the model's strongest training level of ``e`` (its full expression); the
    range is still the pair's ±3 sd range, expressed in those units. The key holds
    ``scale · pair.delta`` where ``scale`` is where that level sits on the pair's class-mean
    scale (``level_positions``), so evaluated = base + value · key exactly."""
    positions = level_positions(model, pair, e)
    scale = float(positions[int(np.argmax(model.levels))])
    if not (np.isfinite(scale) and scale > 1e-6):  # degenerate: keep the class-mean scale
        scale = 1.0
    lo, hi = pair.control_range
    lo, hi = slider_range(lo / scale, hi / scale)
    delta = (pair.delta.astype(np.float64) * scale).astype(np.float32)
    text = (f"expression, {e}: 0 neutral, 1 the full expression (the strongest seen in training), "
            f"beyond exaggerates")
    return control_from_displacement(safe_name(e), delta, (lo, hi), EXPRESSION, source, text)


def _expression_names(model, expressions) -> list[str]:
    if expressions is True:
        return list(model.classes[1:])
    if expressions is False or expressions is None:
        return []
    names = [expressions] if isinstance(expressions, str) else list(expressions)
    for e in names:
        model.class_index(e)  # raises naming the model's classes
        if e == model.neutral:
            raise InputError(f"{e!r} is the model's neutral, the rest shape: it has no control")
    return names


def parse_pairs(text: str) -> list[tuple[str, str]]:
    """``"surprise:sadness, anger:fear"`` -> [("surprise", "sadness"), ("anger", "fear")]."""
    pairs = []
    for item in re.split(r"[,;\s]+", text.strip()):
        if not item:
            continue
        parts = item.split(":")
        if len(parts) != 2 or not all(parts):
            raise InputError(f"transition {item!r} should be written from:to, e.g. surprise:sadness")
        pairs.append((parts[0], parts[1]))
    return pairs


def transition_pairs(model, transitions) -> list[tuple[str, str]]:
    """None/False/"" for none, "all" for every pair of expressions (earlier class first), text
    ``"a:b, c:d"``, or a sequence of (from, to) pairs."""
    if transitions is None or transitions is False or (isinstance(transitions, str) and not transitions.strip()):
        return []
    if isinstance(transitions, str):
        if transitions.strip().lower() == "all":
            return list(combinations(model.classes[1:], 2))
        return parse_pairs(transitions)
    pairs = []
    for p in transitions:
        if isinstance(p, str) or len(p) != 2:
            raise InputError(f"a transition is a pair of expression names (from, to), got {p!r}")
        pairs.append((str(p[0]), str(p[1])))
    return pairs


def level_positions(model, pair, e: str) -> np.ndarray:
    """Where class ``e``'s training levels sit on the neutral -> e control: ``model.level_position``
    for every level at the cost of one product (the basis is orthonormal, so the direction
    in it is ``components @ direction``)."""
    u = model.components @ pair.direction.reshape(-1)
    z = model.feature_cell_means[model.class_index(e)] @ u.astype(np.float64)
    return (z - pair.class_means[0]) / pair.separation


def tensor_control_specs(model, expressions=True, transitions=(), transition_style: str = "direction",
                         source: Source | None = None) -> list[ControlSpec]:
    """The controls of a tensor model: one expression control per class (``expressions`` True,
    False or a list of names; ``strongest_level_spec``: 1 is the strongest training level),
    then the ``transitions`` (see ``transition_pairs``), each ``model.pair(from, to).delta``
    ("direction", 0 the from class's mean, 1 the to class's) or the difference of the two
    expression keys ("blend"). Every range is its direction's ±3 sd range."""
    check_transition_style(transition_style)
    source = source or model_source(model)
    neutral = model.neutral
    expression_specs = {}

    def expression_spec(e):  # each direction is formed once
        if e not in expression_specs:
            expression_specs[e] = strongest_level_spec(model, model.pair(neutral, e), e, source)
        return expression_specs[e]

    def expression_delta(e):  # the expression control's key, float64; none for the neutral
        return np.zeros(model.mean.shape) if e == neutral else expression_spec(e).delta.astype(np.float64)

    specs = [expression_spec(e) for e in _expression_names(model, expressions)]
    for a, b in transition_pairs(model, transitions):
        if a == b:
            raise InputError(f"a transition needs two different expressions, got {a!r} twice")
        m = model.pair(a, b)  # raises for unknown classes
        lo, hi = slider_range(*m.control_range)
        if transition_style == "direction":
            delta = m.delta
            how = f"along the direction that best tells them apart; add to {a} at 1 for the walk"
        else:
            delta = (expression_delta(b) - expression_delta(a)).astype(np.float32)
            how = f"blend: with {a} at 1, 1 here is exactly {b} at 1"
        specs.append(control_from_displacement(safe_name(f"{a}_to_{b}"), delta, (lo, hi), TRANSITION, source,
                                               f"transition, {_walk_text(a, b)}, {how}"))
    return specs


def asm_control_specs(model, modes=None, name: str = "asm", source: Source | None = None) -> list[ControlSpec]:
    """ASM mode sliders ``<name>_mode_<m>`` (m from 1, the largest): the key holds √λ_m · mode_m,
    the range is ±3 (the paper's ±3√λ). ``modes``: None for all, a count, or mode numbers."""
    k = model.modes.shape[0]
    if modes is None:
        numbers = list(range(1, k + 1))
    elif isinstance(modes, (int, np.integer)):
        if not 1 <= modes <= k:
            raise InputError(f"the model has {k} modes; asked for the first {modes}")
        numbers = list(range(1, int(modes) + 1))
    else:
        numbers = [int(m) for m in modes]
        bad = [m for m in numbers if not 1 <= m <= k]
        if bad:
            raise InputError(f"modes are numbered 1 to {k}; got {bad}")
    source = source or model_source(model)
    specs = []
    for m in numbers:
        sd = float(np.sqrt(model.variances[m - 1]))
        specs.append(control_from_displacement(
            safe_name(f"{name}_mode_{m}"), (model.modes[m - 1] * np.float32(sd)).astype(np.float32),
            (-LIMIT_SD, LIMIT_SD), ASM_MODE, source,
            f"ASM mode {m} of {k}: 0 the average face, ±{LIMIT_SD:g} the limits of a plausible face "
            f"({float(model.explained[m - 1]):.1%} of the variety of the training faces)"))
    return specs


def landmark_transfer_spec(name: str, field, max_intensity: float, source: TransferSource) -> ControlSpec:
    """A landmark transfer's control: 0 the face as it is, 1 the source's expression
    (``field``, (n, 3)), up to ``max_intensity`` (1 to 10; above 1 a caricature)."""
    if not 1 <= max_intensity <= SLIDER_LIMIT:
        raise InputError(f"max_intensity must be between 1 and {SLIDER_LIMIT:g}, got {max_intensity}")
    return control_from_displacement(
        safe_name(name), field, (0.0, float(max_intensity)), LANDMARK, source,
        f"landmark transfer of {source.neutral.label} -> {source.expression.label} through "
        f"{source.n_landmarks} landmarks ({source.landmarks}); 0 this face, 1 the source's expression, "
        f"more a caricature")
