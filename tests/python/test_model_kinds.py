"""The registry of model kinds without Blender: a kind registered in one call loads, describes itself
for `info` (its own lines, or label, size and source), and names what is missing when a request
selects nothing."""
import dataclasses
from typing import ClassVar

import numpy as np
import pytest

from facetensor import cli, model
from facetensor.controls import model_kinds
from facetensor.controls.families import EXPRESSION
from facetensor.controls.specs import control_from_displacement
from facetensor.errors import InputError
from facetensor.model import load_model, model_file


@dataclasses.dataclass(frozen=True)
class Offsets:
    kind: ClassVar[str] = "test_offsets"
    mean: np.ndarray
    deltas: np.ndarray  # (k, n, 3)
    source: str = "test"

    @property
    def vertex_count(self) -> int:
        return len(self.mean)

    def save(self, path):
        model_file.save(path, self.kind, {"mean": self.mean, "deltas": self.deltas})

    @classmethod
    def load(cls, path):
        f = model_file.load(path, cls.kind)
        return cls(f.array("mean", np.float32, ndim=2), f.array("deltas", np.float32, ndim=3))


def offset_specs(model, source, request):
    return [control_from_displacement(f"offset_{i}", d, (0.0, 1.0), EXPRESSION, source)
            for i, d in enumerate(model.deltas)]


@pytest.fixture
def registered():
    entry = model_kinds.register_kind(model_kinds.ModelKind(Offsets, "offsets", offset_specs,
                                                            nothing="nothing to add: the file has no offsets"))
    yield entry
    model_kinds._KINDS.pop(Offsets.kind, None)  # the registry holds no test kind for the tests after
    model._LOADABLE.pop(Offsets.kind, None)


def test_a_registered_kind_loads_describes_itself_and_says_when_there_is_nothing(registered, tmp_path, capsys):
    path = tmp_path / "offsets.npz"
    Offsets(np.zeros((5, 3), np.float32), np.ones((2, 5, 3), np.float32)).save(path)
    model = load_model(path)
    assert isinstance(model, Offsets) and model_kinds.kind_of(model) is registered
    assert [s.name for s in model_kinds.model_specs(model)] == ["offset_0", "offset_1"]
    assert cli.info([str(path)]) == 0  # no describer of its own: label, size and source
    assert capsys.readouterr().out.strip() == f"{path}: offsets model, 5 vertices, from test"
    empty = Offsets(np.zeros((5, 3), np.float32), np.zeros((0, 5, 3), np.float32))
    with pytest.raises(InputError, match="nothing to add: the file has no offsets"):
        model_kinds.model_specs(empty)


def test_an_unregistered_kind_is_named_when_loaded(tmp_path):
    path = tmp_path / "offsets.npz"
    Offsets(np.zeros((5, 3), np.float32), np.ones((1, 5, 3), np.float32)).save(path)
    with pytest.raises(InputError, match="unknown model kind 'test_offsets'"):
        load_model(path)
