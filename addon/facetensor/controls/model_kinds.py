"""The model kinds that give controls: one entry each, the only place a kind is told apart.

An entry (``ModelKind``) names the kind's model class (which carries its file's ``kind`` and
``load``), a label for people, what the file browser shows of a file, the lines of
``python -m facetensor info``, which options of a ``ControlRequest`` it reads, and its spec
builder. Everything that adds controls from a model, in Blender (*Add Controls from Model*,
``blender.controls``), on a bound head or from the command line, goes through ``kind_of`` and
``model_specs``; a new family is one ``register_kind`` call beside its model code
(docs/architecture.md, "Where does my change go").
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..model import load_model, register_model_class
from ..model.asm import ShapeModel
from ..model.tensor import TensorModel
from ..model.two_class import TwoClassModel
from .records import ModelSource
from .specs import ControlSpec, asm_control_specs, model_source, tensor_control_specs, two_class_spec


@dataclass(frozen=True)
class ControlRequest:
    """Which controls to make of a model; each kind reads the fields it lists in ``options``.

    ``name``: a two-class control's name, or the start of ASM sliders' names; ``expressions``,
    ``transitions``, ``transition_style``: a tensor model's (``controls.specs.tensor_control_specs``);
    ``asm_modes``: None for all, a count, or mode numbers."""
    name: str | None = None
    expressions: object = True
    transitions: object = ()
    transition_style: str = "direction"
    asm_modes: object = None


@dataclass(frozen=True)
class ModelKind:
    """One kind of model file that gives controls."""
    model_class: type
    label: str  # for people: "two-class", "tensor", "ASM"
    specs: Callable[[object, ModelSource, ControlRequest], list[ControlSpec]]
    summary: Callable[[object], dict] = lambda model: {}  # what the file browser shows, beside the count
    describe: Callable[[object], list[str]] | None = None  # `info`'s lines (default: label, size, source)
    options: tuple[str, ...] = field(default=())  # the ControlRequest fields this kind reads
    nothing: str = "nothing to add: the request selects no control of this model"  # when specs come out empty

    @property
    def kind(self) -> str:
        return self.model_class.kind


_KINDS: dict[str, ModelKind] = {}


def register_kind(entry: ModelKind) -> ModelKind:
    """Add (or replace) a kind: its files load (``model.load_model``) and give controls everywhere."""
    register_model_class(entry.model_class)
    _KINDS[entry.kind] = entry
    return entry


def kinds() -> dict[str, ModelKind]:
    """Every kind that gives controls, by its file's kind."""
    return dict(_KINDS)


def kind_of(model) -> ModelKind:
    """The entry of a model object; InputError for a model that gives no controls."""
    entry = _KINDS.get(getattr(type(model), "kind", None))
    if entry is None or not isinstance(model, entry.model_class):
        raise InputError(f"a {type(model).__name__} has no controls")
    return entry


def label_of_kind(kind: str) -> str:
    """A file kind for people ("two-class"); the raw name for a kind without controls."""
    return _KINDS[kind].label if kind in _KINDS else repr(kind)


def load_control_model(path):
    """Load a model file whose kind gives controls; InputError naming the file otherwise."""
    model = load_model(path)
    if getattr(type(model), "kind", None) not in _KINDS:
        raise InputError(f"{path}: a {type(model).__name__} has no Blender controls", path)
    return model


def model_specs(model, source: ModelSource | None = None, request: ControlRequest | None = None) \
        -> list[ControlSpec]:
    """The specs of any model kind, on the model's own topology; InputError if there are none."""
    entry = kind_of(model)
    specs = entry.specs(model, source or model_source(model), request or ControlRequest())
    if not specs:
        raise InputError(entry.nothing)
    return specs


def describe(model) -> list[str]:
    """The lines ``python -m facetensor info`` prints of a model (its kind's, or label, size and source)."""
    entry = kind_of(model)
    if entry.describe is not None:
        return entry.describe(model)
    return [f"{entry.label} model, {model.vertex_count} vertices, from {getattr(model, 'source', '') or '?'}"]


def summary_of(model) -> dict:
    """What a file of this model holds, for the file browser: kind, vertex count, source, and
    the kind's own (classes, neutral, levels, modes)."""
    entry = kind_of(model)
    return {"kind": entry.label, "vertex_count": int(model.vertex_count),
            "learnt_from": getattr(model, "source", "") or "", "options": entry.options, **entry.summary(model)}


# --- the kinds facetensor has --------------------------------------------------------------


def _describe_two_class(m) -> list[str]:
    lo, hi = m.control_range
    return [f"two-class direction {m.classes[0]} -> {m.classes[1]}, {m.vertex_count} vertices ({m.units})",
            f"  trained on {m.class_sizes[0]} + {m.class_sizes[1]} faces from {m.source}",
            f"  class means {m.class_means[0]:.3f} / {m.class_means[1]:.3f}, sd {m.class_sds[0]:.3f} / "
            f"{m.class_sds[1]:.3f}; control range [{lo:.3f}, {hi:.3f}]",
            f"  largest displacement at t = 1: {np.linalg.norm(m.delta, axis=1).max():.3f} {m.units}"]


def _describe_tensor(m) -> list[str]:
    return [f"tensor model, {len(m.subjects)} subjects x {len(m.classes)} expressions x "
            f"{len(m.levels)} levels x {m.vertex_count} vertices ({m.units}), from {m.source}",
            f"  classes {', '.join(m.classes)}; levels {', '.join(map(str, m.levels))}; core "
            f"{'x'.join(map(str, m.core.shape))}; points basis keeps {m.points_energy * 100:.3f}% of the variance",
            f"  relative reconstruction error {m.relative_error:.2e}; {len(m.pairs)} pairwise directions"]


def _describe_asm(m) -> list[str]:
    return [f"active shape model, {m.modes.shape[0]} modes of {m.vertex_count} vertices "
            f"({m.explained.sum() * 100:.1f}% of the variance), from {m.source}"]


register_kind(ModelKind(
    TwoClassModel, "two-class", lambda m, source, r: [two_class_spec(m, r.name, source)],
    summary=lambda m: {"classes": list(m.classes)}, describe=_describe_two_class, options=("name",)))
register_kind(ModelKind(
    TensorModel, "tensor",
    lambda m, source, r: tensor_control_specs(m, r.expressions, r.transitions, r.transition_style, source),
    summary=lambda m: {"classes": list(m.classes), "neutral": m.neutral, "levels": list(m.levels)},
    describe=_describe_tensor, options=("expressions", "transitions", "transition_style"),
    nothing="nothing to add: ask for expressions, transitions or both"))
register_kind(ModelKind(
    ShapeModel, "ASM", lambda m, source, r: asm_control_specs(m, r.asm_modes, r.name or "asm", source),
    summary=lambda m: {"modes": int(m.modes.shape[0])}, describe=_describe_asm, options=("asm_modes", "name"),
    nothing="nothing to add: the model has no modes"))
