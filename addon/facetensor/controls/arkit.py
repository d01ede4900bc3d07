"""The ARKit blendshapes of the ICT model as control specs (family ``arkit``).

Each spec's shape key is named as Apple spells the shape (``eyeBlinkLeft``), not ``ft_<name>``,
so that mocap retargets by name; ``data.arkit`` maps the names to ICT's shapes.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..data import arkit as _arkit
from ..errors import InputError
from .families import ARKIT
from .records import ModelSource
from .specs import ControlSpec, control_from_displacement

KIND = "ict_arkit"  # the source record's kind: the shapes come from the ICT model, not a model file


@dataclass(frozen=True)
class NamedKeySpec(ControlSpec):
    """A spec whose shape key has a name of its own (ARKit's, for retargeting by name) instead of
    ``ft_<name>``."""
    key: str = ""

    @property
    def shape_key_name(self) -> str:
        return self.key or super().shape_key_name


def arkit_specs(ict_model, names: Sequence[str] | None = None) -> list[NamedKeySpec]:
    """One spec per ARKit blendshape the ICT model gives (``data.arkit``), on the ICT topology
    (cm): property ``facetensor_<arkitName>``, shape key ``<arkitName>``, range 0..1."""
    shapes = _arkit.arkit_shapes(ict_model.expression_names)
    if names is not None:
        unknown = [n for n in names if n not in shapes]
        if unknown:
            raise InputError(f"no ARKit shape {', '.join(map(repr, unknown))} in the ICT model; it has "
                             f"{', '.join(shapes)}")
        shapes = {n: shapes[n] for n in names}
    source = ModelSource(KIND, learnt_from=str(getattr(ict_model, "source", "")))
    out = []
    for name, parts in shapes.items():
        delta = sum(ict_model.expression_delta(p).astype(np.float32) for p in parts)
        spec = control_from_displacement(name, delta, (0.0, 1.0), ARKIT, source,
                                         f"ARKit {name} (ICT {' + '.join(parts)}): 0 none, 1 full")
        out.append(NamedKeySpec(**{f: getattr(spec, f) for f in spec.__dataclass_fields__}, key=name))
    return out
