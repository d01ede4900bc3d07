"""A new model family is one registry entry beside its model code (controls.model_kinds): a toy
kind registered here, in one call, loads from its file and gets its controls in Blender through
the ordinary Add Controls from Model operator, the file browser's summary and the panels."""
import dataclasses
import importlib
from typing import ClassVar

import bpy
import numpy as np
import pytest

from .helpers import addon_module, draw_panel


@pytest.fixture(scope="module")
def toy(ft):
    kinds = importlib.import_module(f"{ft.name}.controls.model_kinds")
    model_file = importlib.import_module(f"{ft.name}.model.model_file")
    specs = importlib.import_module(f"{ft.name}.controls.specs")
    families = importlib.import_module(f"{ft.name}.controls.families")

    @dataclasses.dataclass(frozen=True)
    class ToyModel:
        """One displacement per vertex, learnt from nothing: the smallest model with a file."""
        kind: ClassVar[str] = "toy_offset"
        mean: np.ndarray
        delta: np.ndarray
        source: str = "toy"

        @property
        def vertex_count(self) -> int:
            return len(self.mean)

        def save(self, path):
            model_file.save(path, self.kind, {"mean": self.mean, "delta": self.delta})

        @classmethod
        def load(cls, path):
            f = model_file.load(path, cls.kind)
            return cls(f.array("mean", np.float32, ndim=2), f.array("delta", np.float32, ndim=2))

    def toy_specs(model, source, request):
        return [specs.control_from_displacement(request.name or "toy", model.delta, (0.0, 2.0),
                                                families.EXPRESSION, source, "a toy offset")]

    entry = kinds.register_kind(kinds.ModelKind(ToyModel, "toy", toy_specs,
                                                summary=lambda m: {"offset_cm": float(np.abs(m.delta).max())},
                                                describe=lambda m: [f"toy model of {m.vertex_count} vertices"],
                                                options=("name",)))
    yield ToyModel, entry
    kinds._KINDS.pop(ToyModel.kind, None)  # the registry holds no test kind for the tests after
    importlib.import_module(f"{ft.name}.model")._LOADABLE.pop(ToyModel.kind, None)


def test_a_registered_kind_gets_its_controls_from_the_operator(ft, toy, tmp_path):
    ToyModel, entry = toy
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=5)
    obj = bpy.context.active_object
    rest = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", rest)
    rest = rest.reshape(-1, 3)
    delta = np.zeros_like(rest)
    delta[:, 2] = np.linspace(0.0, 0.5, len(rest))  # a ramp up along the vertex order
    path = str(tmp_path / "toy.npz")
    ToyModel(rest, delta).save(path)

    operators = addon_module(ft, "blender.controls_operators")
    summary = operators.model_summary(path)
    assert summary["kind"] == "toy" and summary["vertex_count"] == len(rest) and summary["offset_cm"] == 0.5
    assert bpy.ops.facetensor.add_model_controls(filepath=path, control_name="ramp") == {"FINISHED"}

    assert obj.id_properties_ui("facetensor_ramp").as_dict()["max"] == 2.0
    record = obj["_facetensor_controls"]["controls"]["facetensor_ramp"]
    assert record["family"] == "expression" and record["source"]["kind"] == "toy_offset"
    block = obj.data.shape_keys.key_blocks["ft_ramp"]
    co = np.empty(len(rest) * 3, np.float32)
    block.data.foreach_get("co", co)
    np.testing.assert_allclose(co.reshape(-1, 3) - rest, delta, atol=1e-6)
    panels = addon_module(ft, "blender.controls_panels")
    assert ("prop", '["facetensor_ramp"]') in [item[:2] for item in draw_panel(panels.FACETENSOR_PT_expressions,
                                                                                bpy.context)]


def test_a_kind_gives_its_controls_only_when_registered(ft, toy, tmp_path):
    ToyModel, _ = toy
    kinds = importlib.import_module(f"{ft.name}.controls.model_kinds")
    model = ToyModel(np.zeros((4, 3), np.float32), np.ones((4, 3), np.float32))
    assert kinds.kind_of(model).label == "toy"
    assert [s.name for s in kinds.model_specs(model)] == ["toy"]

    class Unregistered:
        kind = "not_registered"
    with pytest.raises(ValueError, match="a Unregistered has no controls"):
        kinds.kind_of(Unregistered())
