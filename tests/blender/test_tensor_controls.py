"""Tensor and ASM controls inside real Blender: every expression of a tensor
model at once, pairwise transitions, ASM mode sliders; kind read from the file;
saved, reloaded with scripts disabled, evaluated; wrong topology, clashes and
failures leave the scene as it was; the panel groups them."""
import hashlib
import os
from itertools import combinations
from types import SimpleNamespace

import bpy
import numpy as np
import pytest

from .helpers import (
    EXPRESSIONS,
    addon_module,
    asm_model,
    draw_panel,
    driver_report,
    evaluated,
    expression_faces,
    snapshot,
    tensor_model,
    two_class_model,
)
from .test_controls import FIXTURE, fixture_head, import_ict_head

PYTHON_FREE = {"AVERAGE", "SUM", "MIN", "MAX"}
RECORD = "_facetensor_controls"


def check_record(record, model_path, kind, expected):
    """The object's record: format, and for each control of ``expected`` ({prop: (family, range)})
    its family, shape key, range, and the model file's name, kind and sha256."""
    assert (record["format"], record["format_version"]) == ("facetensor-controls", 1)
    assert set(record["controls"]) == set(expected)
    with open(model_path, "rb") as f:
        sha256 = hashlib.sha256(f.read()).hexdigest()
    for prop, (family, (lo, hi)) in expected.items():
        entry = record["controls"][prop]
        assert entry["family"] == family
        assert entry["shape_key"] == "ft_" + prop[len("facetensor_"):]
        assert list(entry["range"]) == pytest.approx([lo, hi])
        assert entry["source"] == {"type": "model", "kind": kind, "file": os.path.basename(model_path),
                                   "sha256": sha256, "learnt_from": "test faces"}


@pytest.fixture(scope="module")
def models(ft, tmp_path_factory):
    """A tensor model (neutral + six expressions) and an ASM, both on the artist head's topology."""
    obj = fixture_head()
    base = ft.objects.base_coordinates(obj).copy()
    folder = tmp_path_factory.mktemp("tensor_models")
    tensor = tensor_model(addon_module(ft, "model.tensor"), base, np.random.default_rng(10))
    asm = asm_model(addon_module(ft, "model.asm"), base, np.random.default_rng(11))
    paths = SimpleNamespace(tensor=str(folder / "tensor.npz"), asm=str(folder / "asm.npz"),
                            two_class=str(folder / "two_class.npz"))
    tensor.save(paths.tensor)
    asm.save(paths.asm)
    two_class_model(ft.two_class, base, np.random.default_rng(12)).save(paths.two_class)
    return SimpleNamespace(base=base, tensor=tensor, asm=asm, path=paths, folder=folder)


def artist_head_without_lookalike():
    """The artist fixture minus its own ``facetensor_surprise`` (the clash is tested on its own)."""
    obj = fixture_head()
    del obj["facetensor_surprise"]
    return obj


def key_co(obj, name):
    block = obj.data.shape_keys.key_blocks[name]
    co = np.empty(len(block.data) * 3, np.float32)
    block.data.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def artist_shape(obj, rest):
    """The artist's own keys' contribution at the current frame: brow = artist_brow * 0.5, jaw 0.25."""
    return (0.5 * obj["artist_brow"] * (key_co(obj, "artist_brow_up") - rest)
            + 0.25 * (key_co(obj, "artist_jaw") - rest))


def assert_python_free(obj, expected_count=None):
    drivers = driver_report(obj.data.shape_keys)
    ours = [d for d in drivers if d[0].startswith('key_blocks["ft_')]
    for path, kind, simple, use_self, valid in drivers:
        assert kind in PYTHON_FREE or (kind == "SCRIPTED" and simple), (path, kind)
        assert not use_self and valid, path
    assert all(d[1] == "AVERAGE" for d in ours)
    if expected_count is not None:
        assert len(ours) == expected_count
    return ours


def test_tensor_expressions_and_transition_end_to_end(ft, models, tmp_path):
    obj = artist_head_without_lookalike()
    before = snapshot()["object:ArtistHead"]
    rest = ft.objects.base_coordinates(obj).astype(np.float64)
    m = models.tensor
    assert bpy.ops.facetensor.add_model_controls(filepath=models.path.tensor,
                                                 transitions="surprise:sadness") == {"FINISHED"}

    names = [f"facetensor_{e}" for e in EXPRESSIONS] + ["facetensor_surprise_to_sadness"]
    assert ft.controls.controls_of(obj) == names
    groups = ft.controls.controls_by_group(obj)
    assert groups == {"expression": names[:6], "transition": names[6:], "asm_mode": [], "landmark": [], "arkit": []}
    specs = {s.property_name: s for s in ft.controls.tensor_control_specs(m, True, "surprise:sadness")}
    assert list(specs) == names
    for prop, spec in specs.items():
        pair = m.pair("surprise", "sadness") if "_to_" in prop else m.pair("neutral", prop[len("facetensor_"):])
        # the slider convention: expressions' 1 is the strongest training level, transitions' the
        # "to" class's mean; both keep the pair's ±3 sd range, expressed in the slider's units
        scale = 1.0 if "_to_" in prop else m.level_position("neutral", prop[len("facetensor_"):], max(m.levels))
        np.testing.assert_allclose(spec.delta, pair.delta * scale, rtol=1e-4, atol=1e-6)
        assert spec.range == pytest.approx(tuple(v / scale for v in pair.control_range))
        ui = obj.id_properties_ui(prop).as_dict()
        assert (ui["min"], ui["max"]) == pytest.approx(spec.range)
        assert ui["min"] < 0 < 1 < ui["max"]
        assert ui["description"].startswith("facetensor: ") and " sd" not in ui["description"]
        block = obj.data.shape_keys.key_blocks["ft_" + prop[len("facetensor_"):]]
        assert (block.slider_min, block.slider_max) == pytest.approx(spec.range)
        np.testing.assert_allclose(key_co(obj, block.name), rest + spec.delta, atol=1e-5)
    assert "1 the full expression" in obj.id_properties_ui("facetensor_anger").as_dict()["description"]
    assert_python_free(obj, expected_count=7)
    record = obj[RECORD].to_dict()
    check_record(record, models.path.tensor, "tensor_expression",
                 {prop: ("transition" if "_to_" in prop else "expression", spec.range)
                  for prop, spec in specs.items()})

    # the artist's keys, driver and properties are as they were
    after = snapshot()["object:ArtistHead"]
    assert after["blocks"][:3] == before["blocks"]
    assert set(before["key_drivers"]) < set(after["key_drivers"])
    for k in ("artist_brow", "artist_notes"):
        assert after["props"][k] == before["props"][k] and after.get("ui_" + k) == before.get("ui_" + k)

    # keyframe like an artist: surprise held at 1, the transition 0 -> 1, some anger on the way
    keys = {"facetensor_surprise": [(1, 1.0), (21, 1.0)],
            "facetensor_surprise_to_sadness": [(1, 0.0), (11, 0.5), (21, 1.0)],
            "facetensor_anger": [(1, 0.0), (11, 0.3), (21, 0.0)]}
    for prop, frames in keys.items():
        for frame, value in frames:
            obj[prop] = value
            obj.keyframe_insert(f'["{prop}"]', frame=frame)
    path = str(tmp_path / "tensor.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)

    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
    assert not bpy.context.preferences.filepaths.use_scripts_auto_execute
    obj = bpy.data.objects["ArtistHead"]
    assert_python_free(obj, expected_count=7)
    assert obj[RECORD].to_dict() == record  # saved with the file, read without running Python
    assert ft.controls.controls_by_group(obj) == groups
    for frame in (1, 6, 11, 16, 21):
        bpy.context.scene.frame_set(frame)
        expected = rest + artist_shape(obj, rest)
        for prop, spec in specs.items():
            expected += obj[prop] * spec.delta
        if frame in (1, 11, 21):
            assert obj["facetensor_surprise_to_sadness"] == pytest.approx((frame - 1) / 20, abs=1e-6)
        np.testing.assert_allclose(evaluated(ft.objects, obj), expected, atol=1e-4)


def test_transition_styles_compose_with_the_expressions(ft, models):
    """direction: surprise 1 + transition t adds t * pair(surprise, sadness).delta;
    blend: surprise 1 + transition 1 is exactly sadness 1."""
    m = models.tensor
    keys = {s.name: s.delta for s in ft.controls.tensor_control_specs(m, ["surprise", "sadness"])}
    d_su, d_sa = keys["surprise"], keys["sadness"]
    d_pair = m.pair("surprise", "sadness").delta
    for style in ("direction", "blend"):
        obj = artist_head_without_lookalike()
        rest = ft.objects.base_coordinates(obj).astype(np.float64)
        ft.controls.add_tensor_controls(obj, m, expressions=["surprise", "sadness"],
                                        transitions=[("surprise", "sadness")], transition_style=style)
        obj["facetensor_surprise"] = 1.0
        for t in (0.0, 0.5, 1.0):
            obj["facetensor_surprise_to_sadness"] = t
            obj.update_tag()
            got = evaluated(ft.objects, obj) - rest - artist_shape(obj, rest)
            step = d_pair if style == "direction" else d_sa.astype(np.float64) - d_su
            np.testing.assert_allclose(got, d_su + t * step, atol=1e-4)
        description = obj.id_properties_ui("facetensor_surprise_to_sadness").as_dict()["description"]
        if style == "blend":
            np.testing.assert_allclose(got, d_sa, atol=1e-4)
            assert "exactly sadness at 1" in description
        else:
            assert "best tells them apart" in description


def test_all_transitions(ft, models):
    obj = artist_head_without_lookalike()
    controls = ft.controls.add_tensor_controls(obj, models.tensor, expressions=False, transitions="all")
    assert len(controls) == 15 and {c.family for c in controls} == {"transition"}
    assert controls[0].group == controls[0].family  # the 0.1.0 name still reads
    assert controls[0].property_name == "facetensor_anger_to_disgust"
    assert controls[-1].property_name == "facetensor_sadness_to_surprise"
    assert_python_free(obj, expected_count=15)


def test_asm_mode_sliders(ft, models, tmp_path):
    obj = artist_head_without_lookalike()
    rest = ft.objects.base_coordinates(obj).astype(np.float64)
    asm = models.asm
    k = asm.modes.shape[0]
    assert k >= 2
    assert bpy.ops.facetensor.add_model_controls(filepath=models.path.asm) == {"FINISHED"}
    names = [f"facetensor_asm_mode_{i}" for i in range(1, k + 1)]
    assert ft.controls.controls_by_group(obj)["asm_mode"] == names
    for i, prop in enumerate(names):
        ui = obj.id_properties_ui(prop).as_dict()
        assert (ui["min"], ui["max"]) == (-3.0, 3.0)
        np.testing.assert_allclose(key_co(obj, f"ft_asm_mode_{i + 1}"),
                                   rest + np.sqrt(asm.variances[i]) * asm.modes[i], atol=1e-5)
    assert_python_free(obj, expected_count=k)
    check_record(obj[RECORD].to_dict(), models.path.asm, "asm", {p: ("asm_mode", (-3.0, 3.0)) for p in names})
    obj["facetensor_asm_mode_1"] = 3.0
    obj["facetensor_asm_mode_2"] = -1.5
    path = str(tmp_path / "asm.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
    obj = bpy.data.objects["ArtistHead"]
    assert ft.controls.controls_by_group(obj)["asm_mode"] == names
    bpy.context.scene.frame_set(20)
    sd = np.sqrt(asm.variances)
    expected = rest + artist_shape(obj, rest) + 3.0 * sd[0] * asm.modes[0] - 1.5 * sd[1] * asm.modes[1]
    np.testing.assert_allclose(evaluated(ft.objects, obj), expected, atol=1e-4)
    # the slider's end is the paper's +3 sqrt(lambda) limit: ASM synthesis clips there too
    b = np.zeros(k)
    b[0] = 10 * sd[0]
    np.testing.assert_allclose(asm.synthesise(b) - asm.mean, 3.0 * sd[0] * asm.modes[0], atol=1e-4)


def test_asm_leading_modes_only_and_prefix(ft, models):
    obj = artist_head_without_lookalike()
    assert bpy.ops.facetensor.add_model_controls(filepath=models.path.asm, asm_modes=1,
                                                 control_name="jaw_asm") == {"FINISHED"}
    assert ft.controls.controls_of(obj) == ["facetensor_jaw_asm_mode_1"]
    with pytest.raises(ValueError, match="modes are numbered 1 to"):
        ft.controls.add_asm_controls(obj, models.asm, modes=[0])


def test_two_class_file_through_the_same_operator(ft, models):
    obj = artist_head_without_lookalike()
    assert bpy.ops.facetensor.add_model_controls(filepath=models.path.two_class) == {"FINISHED"}
    assert ft.controls.controls_by_group(obj)["expression"] == ["facetensor_happiness"]
    model = ft.two_class.TwoClassModel.load(models.path.two_class)
    np.testing.assert_allclose(key_co(obj, "ft_happiness"),
                               ft.objects.base_coordinates(obj) + model.delta, atol=1e-5)


def run_expecting_error(message, operator="add_model_controls", **kwargs):
    before = snapshot()
    with pytest.raises(RuntimeError, match=message):
        getattr(bpy.ops.facetensor, operator)(**kwargs)
    assert snapshot() == before


def test_wrong_topology_changes_nothing(ft, models):
    fixture_head()
    bpy.ops.mesh.primitive_cube_add()
    for path in (models.path.tensor, models.path.asm):
        run_expecting_error("has 8 vertices; the model \\(test faces\\) was made for 162", filepath=path)


def test_reordered_models_are_refused(ft, models):
    import dataclasses
    artist_head_without_lookalike()
    perm = np.random.default_rng(0).permutation(162)
    t = models.tensor
    comps = t.components.reshape(len(t.components), 162, 3)[:, perm].reshape(len(t.components), -1)
    shuffled_tensor = dataclasses.replace(t, mean=t.mean[perm], components=np.ascontiguousarray(comps))
    shuffled_asm = dataclasses.replace(models.asm, mean=models.asm.mean[perm],
                                       modes=np.ascontiguousarray(models.asm.modes[:, perm]))
    for model in (shuffled_tensor, shuffled_asm):
        path = str(models.folder / f"shuffled_{type(model).__name__}.npz")
        model.save(path)
        run_expecting_error("not its vertex order", filepath=path)


def test_bad_files_change_nothing(ft, models, tmp_path):
    artist_head_without_lookalike()
    run_expecting_error("no such model file", filepath=str(tmp_path / "nope.npz"))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"\x00" * 100)
    run_expecting_error("bad.npz: not a readable", filepath=str(bad))
    other = str(tmp_path / "other.npz")
    np.savez(other, format=np.array("facetensor-model"), format_version=np.array(1), kind=np.array("puppet"))
    run_expecting_error("unknown model kind 'puppet'", filepath=other)
    plain = str(tmp_path / "plain.npz")
    np.savez(plain, x=np.zeros(3))
    run_expecting_error("not a facetensor model file", filepath=plain)
    # a tensor field corrupted with NaN
    fields = dict(np.load(models.path.tensor, allow_pickle=False))
    fields["pair_directions"] = fields["pair_directions"].copy()
    fields["pair_directions"][3, 0] = np.nan
    nan_path = str(tmp_path / "nan.npz")
    np.savez(nan_path, **fields)
    run_expecting_error("'pair_directions' has NaN", filepath=nan_path)
    # unknown expressions and malformed transitions
    run_expecting_error("class 'frown' is not in the model", filepath=models.path.tensor,
                        transitions="surprise:frown")
    run_expecting_error("should be written from:to", filepath=models.path.tensor, transitions="surprise-sadness")
    run_expecting_error("two different expressions", filepath=models.path.tensor, transitions="anger:anger")
    run_expecting_error("nothing to add", filepath=models.path.tensor, expressions=False)
    # the two-class operator points to the one that reads every kind
    run_expecting_error("holds a tensor model; .*Add Controls from Model", operator="add_expression_control",
                        filepath=models.path.tensor)


def test_artist_lookalike_property_is_refused_before_anything_changes(ft, models):
    obj = fixture_head()  # has the artist's own facetensor_surprise = 0.7
    before = snapshot()
    with pytest.raises(ValueError, match="already has a property 'facetensor_surprise' that facetensor did not"):
        ft.controls.add_tensor_controls(obj, models.tensor, transitions="all")
    assert snapshot() == before  # not even the other expressions were added
    run_expecting_error("facetensor_surprise", filepath=models.path.tensor)
    # asking for the others only works and leaves it alone
    ft.controls.add_tensor_controls(obj, models.tensor, expressions=["anger", "fear"])
    assert obj["facetensor_surprise"] == pytest.approx(0.7)
    assert not ft.controls.is_facetensor_property(obj, "facetensor_surprise")
    # replace takes it over
    assert bpy.ops.facetensor.add_model_controls(filepath=models.path.tensor, replace=True) == {"FINISHED"}
    assert ft.controls.is_facetensor_property(obj, "facetensor_surprise")
    assert obj.data.shape_keys.key_blocks["artist_jaw"].value == pytest.approx(0.25)


def test_running_again_duplicates_nothing(ft, models):
    obj = artist_head_without_lookalike()
    for _ in range(2):
        bpy.ops.facetensor.add_model_controls(filepath=models.path.tensor, transitions="all")
        bpy.ops.facetensor.add_model_controls(filepath=models.path.asm)
        obj["facetensor_anger"] = 0.4
        obj["facetensor_asm_mode_1"] = -2.0
        if _ == 0:
            first = snapshot()
    assert snapshot() == first
    k = models.asm.modes.shape[0]
    assert len(ft.controls.controls_of(obj)) == 6 + 15 + k
    assert len(obj.data.shape_keys.key_blocks) == 3 + 6 + 15 + k
    assert_python_free(obj, expected_count=6 + 15 + k)
    # a style change updates the transitions' keys in place
    ft.controls.add_tensor_controls(obj, models.tensor, expressions=False, transitions="surprise:sadness",
                                    transition_style="blend")
    assert len(obj.data.shape_keys.key_blocks) == 3 + 6 + 15 + k + 1  # surprise_to_sadness is new
    assert_python_free(obj, expected_count=6 + 15 + k + 1)


def test_failure_half_way_rolls_back_the_whole_batch(ft, models, monkeypatch):
    obj = artist_head_without_lookalike()
    obj.shape_key_clear()  # Basis would be added too
    before = snapshot()
    original = bpy.types.ShapeKey.driver_add
    calls = []

    def fails_on_the_fifth(self, *args, **kwargs):
        calls.append(self.name)
        if len(calls) == 5:
            raise RuntimeError("simulated failure on the fifth driver")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(bpy.types.ShapeKey, "driver_add", fails_on_the_fifth)
    with pytest.raises(RuntimeError, match="simulated failure"):
        ft.controls.add_tensor_controls(obj, models.tensor, transitions="all")
    monkeypatch.undo()
    assert len(calls) == 5
    assert snapshot() == before
    assert obj.data.shape_keys is None


def sliders(log):
    return [item for item in log if item[0] == "prop"]


def test_panel_groups_the_controls(ft, models):
    obj = artist_head_without_lookalike()
    panels = addon_module(ft, "blender.controls_panels")
    ctx = bpy.context
    main = draw_panel(panels.FACETENSOR_PT_controls, ctx)
    assert ("operator", "facetensor.add_model_controls") in main
    assert ("label", "No controls yet") in main
    assert ("label", "ArtistHead: 162 vertices") in main  # what it is, not "a face"
    assert ("operator", "facetensor.reset_controls") not in main
    for sub in (panels.FACETENSOR_PT_expressions, panels.FACETENSOR_PT_transitions, panels.FACETENSOR_PT_asm_modes):
        assert sub.bl_parent_id == "FACETENSOR_PT_controls"
        assert draw_panel(sub, ctx) is None  # hidden while the face has none
    ft.controls.add_tensor_controls(obj, models.tensor, transitions="surprise:sadness")
    ft.controls.add_asm_controls(obj, models.asm, modes=2)
    expressions = draw_panel(panels.FACETENSOR_PT_expressions, ctx)
    assert sliders(expressions) == [("prop", f'["facetensor_{e}"]', e.title()) for e in EXPRESSIONS]
    # Key, Reset and Remove for the family, and a remove button on each slider
    for op in ("key_controls", "reset_controls", "remove_controls"):
        assert ("option", f"facetensor.{op}", "family", "expression") in expressions
    assert [i[3] for i in expressions if i[:3] == ("option", "facetensor.remove_controls", "control")] == [
        f"facetensor_{e}" for e in EXPRESSIONS]
    transitions = draw_panel(panels.FACETENSOR_PT_transitions, ctx)
    assert sliders(transitions) == [("prop", '["facetensor_surprise_to_sadness"]', "")]  # a long label: two rows
    assert ("label", "Surprise \u2192 Sadness") in transitions
    assert sliders(draw_panel(panels.FACETENSOR_PT_asm_modes, ctx)) == [
        ("prop", '["facetensor_asm_mode_1"]', "Mode 1"), ("prop", '["facetensor_asm_mode_2"]', "Mode 2")]
    main = draw_panel(panels.FACETENSOR_PT_controls, ctx)
    assert ("label", "No controls yet") not in main
    for op in ("reset_controls", "key_controls", "bake_for_export"):
        assert ("operator", f"facetensor.{op}") in main
    assert hasattr(bpy.types, "FACETENSOR_PT_asm_modes")  # registered with the add-on


class Choices(list):
    """Stands in for the operator's lists of (name, chosen) entries."""

    def add(self):
        self.append(SimpleNamespace(name="", chosen=False))
        return self[-1]


def operator_stub(**settings):
    """Add Controls' properties as the file browser starts them (no file picked yet)."""
    from .helpers import RecordingLayout
    return SimpleNamespace(**{"expressions": True, "layout": RecordingLayout(), "choices_from": "",
                              "chosen_expressions": Choices(), "chosen_transitions": Choices(), **settings})


def draw_operator(ft, ctx, **settings):
    """What Add Controls shows in its file browser for ``settings`` (filepath, ...)."""
    stub = operator_stub(**settings)
    addon_module(ft, "blender.controls_operators").FACETENSOR_OT_add_model_controls.draw(stub, ctx)
    return stub.layout.log


def tick(name, chosen=True):
    """An entry of Add Controls' expression or transition list, as a script passes it."""
    return {"name": name, "chosen": chosen}


def ticks(log):
    """The labels of the tick boxes a draw showed, in order."""
    return [item[2] for item in log if item[:2] == ("prop", "chosen")]


def test_add_controls_shows_what_a_model_file_holds(ft, models):
    obj = artist_head_without_lookalike()
    ctx = bpy.context
    log = draw_operator(ft, ctx, filepath=models.path.tensor)
    assert ("label", "Tensor model, 162 vertices") in log
    assert ("label", ", ".join(models.tensor.classes)) in log
    assert [i[1] for i in log if i[0] == "prop"] == [
        "expressions", *["chosen"] * (6 + 15), "transitions", "transition_style", "replace"]
    assert ticks(log)[:7] == [e.title() for e in EXPRESSIONS] + ["Anger \u2192 Disgust"]
    assert ticks(draw_operator(ft, ctx, filepath=models.path.tensor, expressions=False))[0] == "Anger \u2192 Disgust"
    operators = addon_module(ft, "blender.controls_operators")
    stub = operator_stub(filepath=models.path.tensor)
    assert operators.fill_choices(stub) and not operators.fill_choices(stub)  # once per file
    assert [c.name for c in stub.chosen_expressions] == list(EXPRESSIONS)
    assert [c.name for c in stub.chosen_transitions] == [f"{a}:{b}" for a, b in combinations(EXPRESSIONS, 2)]
    assert not any(c.chosen for c in stub.chosen_expressions + stub.chosen_transitions)  # as today: none ticked
    stub.filepath = models.path.asm
    assert operators.fill_choices(stub) and not stub.chosen_expressions and not stub.chosen_transitions
    log = draw_operator(ft, ctx, filepath=models.path.asm)
    assert ("label", f"{models.asm.modes.shape[0]} shape modes") in log
    assert [i[1] for i in log if i[0] == "prop"] == ["asm_modes", "control_name", "replace"]
    assert ("label", "Pick a model file (.npz)") in draw_operator(ft, ctx, filepath="")
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.mesh.subdivide()
    bpy.ops.object.mode_set(mode="OBJECT")
    n = len(obj.data.vertices)
    assert ("label", f"ArtistHead has {n:,} vertices") in draw_operator(ft, ctx, filepath=models.path.tensor)


def test_add_controls_takes_the_ticked_expressions_and_transitions(ft, models):
    obj = artist_head_without_lookalike()
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.facetensor.add_model_controls(
        filepath=models.path.tensor, chosen_expressions=[tick("fear"), tick("anger"), tick("disgust", False)],
        chosen_transitions=[tick("anger:fear")], transitions="surprise:sadness") == {"FINISHED"}
    assert ft.controls.controls_of(obj) == ["facetensor_anger", "facetensor_fear", "facetensor_anger_to_fear",
                                            "facetensor_surprise_to_sadness"]


NINE = EXPRESSIONS + ("contempt", "pain", "boredom")  # 9 expressions: 36 transitions, past an enum flag's 32


def test_a_transition_past_the_32nd_can_be_chosen(ft, models):
    obj = artist_head_without_lookalike()
    faces, subj, expr, lev = expression_faces(models.base, np.random.default_rng(13), subjects=4, expressions=NINE)
    model = addon_module(ft, "model.tensor").fit_tensor(faces, subj, expr, lev, neutral="neutral", source="test")
    path = str(models.folder / "nine.npz")
    model.save(path)
    pairs = [f"{a}:{b}" for a, b in combinations(NINE, 2)]
    assert len(pairs) == 36
    operators = addon_module(ft, "blender.controls_operators")
    stub = operator_stub(filepath=path)
    operators.fill_choices(stub)
    assert [c.name for c in stub.chosen_transitions] == pairs
    assert ticks(draw_operator(ft, bpy.context, filepath=path))[-1] == "Pain \u2192 Boredom"

    # the real lists (Blender's own collection of the operator's entry type) take all 36
    class Lists(bpy.types.PropertyGroup):
        filepath: bpy.props.StringProperty()
        choices_from: bpy.props.StringProperty()
        chosen_expressions: bpy.props.CollectionProperty(type=operators.FACETENSOR_PG_choice)
        chosen_transitions: bpy.props.CollectionProperty(type=operators.FACETENSOR_PG_choice)
    bpy.utils.register_class(Lists)
    bpy.types.Scene.facetensor_test_lists = bpy.props.PointerProperty(type=Lists)
    try:
        lists = bpy.context.scene.facetensor_test_lists
        lists.filepath = path
        assert operators.fill_choices(lists)
        assert [c.name for c in lists.chosen_transitions] == pairs
        assert not any(c.chosen for c in lists.chosen_transitions)
        assert [c.name for c in lists.chosen_expressions] == list(NINE)
    finally:
        del bpy.types.Scene.facetensor_test_lists
        bpy.utils.unregister_class(Lists)

    # the 33rd and the 36th, ticked (in another order), are made, as the same pairs given as text make them
    assert bpy.ops.facetensor.add_model_controls(
        filepath=path, chosen_transitions=[tick(pairs[35]), tick(pairs[0], False), tick(pairs[32])]) == {"FINISHED"}
    assert ft.controls.controls_of(obj) == [f"facetensor_{e}" for e in NINE] + [
        f"facetensor_{p.replace(':', '_to_')}" for p in (pairs[32], pairs[35])]
    ticked = snapshot()
    obj = artist_head_without_lookalike()
    assert bpy.ops.facetensor.add_model_controls(filepath=path, transitions=f"{pairs[32]}, {pairs[35]}") == {"FINISHED"}
    assert snapshot() == ticked  # nothing else differs from asking for them as text


def test_21_controls_on_the_ict_head(ft, empty_scene, ict_path):
    """Six expressions + 15 transitions on the 26,719-vertex head, from a tensor model on its
    topology, and again in place (bench/bench_tensor_controls.py times it)."""
    obj = import_ict_head(ict_path)
    base = ft.objects.base_coordinates(obj).copy()
    shapes = np.load(os.path.join(ict_path, "shapes.npz"), allow_pickle=False)
    names = list(shapes["expression_names"])
    ict_neutral = base.astype(np.float64)
    blend = {"anger": ["browDown_L", "browDown_R"], "disgust": ["noseSneer_L", "noseSneer_R"],
             "fear": ["eyeWide_L", "eyeWide_R"], "happiness": ["mouthSmile_L", "mouthSmile_R"],
             "sadness": ["mouthFrown_L", "mouthFrown_R"], "surprise": ["jawOpen", "browInnerUp_L"]}
    offsets = {e: sum(shapes["expression"][names.index(s)] - ict_neutral for s in ss) for e, ss in blend.items()}
    faces, subj, expr, lev = expression_faces(base, np.random.default_rng(20), subjects=4, levels=(1,),
                                              identity=0.05, offsets=offsets, noise=0.005)
    model = addon_module(ft, "model.tensor").fit_tensor(faces, subj, expr, lev, neutral="neutral",
                                                        source="ICT test faces")
    controls = ft.controls.add_tensor_controls(obj, model, transitions="all")
    assert len(controls) == 21
    first = snapshot()
    assert len(ft.controls.add_tensor_controls(obj, model, transitions="all")) == 21  # in place
    assert snapshot() == first
    np.testing.assert_allclose(key_co(obj, "ft_sadness_to_surprise"),
                               base + model.pair("sadness", "surprise").delta, atol=1e-4)
    obj["facetensor_happiness"] = 1.0
    obj.update_tag()
    (happiness,) = ft.controls.tensor_control_specs(model, ["happiness"])
    np.testing.assert_allclose(evaluated(ft.objects, obj), base + happiness.delta, atol=1e-4)


def test_editing_a_tooltip_keeps_the_family(ft, models, tmp_path):
    obj = artist_head_without_lookalike()
    ft.controls.add_tensor_controls(obj, models.tensor, expressions=["anger"], transitions="anger:fear")
    ft.controls.add_asm_controls(obj, models.asm, modes=1)
    groups = ft.controls.controls_by_group(obj)
    # an artist's own words, and words that would have named another family in 0.1.0
    for prop, text in [("facetensor_anger", "facetensor: ASM mode 1, the anger I like"),
                       ("facetensor_anger_to_fear", "my notes: keep under 0.8"),
                       ("facetensor_asm_mode_1", "facetensor: transition, landmark ...")]:
        obj.id_properties_ui(prop).update(description=text)
    assert ft.controls.controls_by_group(obj) == groups
    assert ft.controls.control_group(obj, "facetensor_anger_to_fear") == "transition"
    assert ft.controls.is_facetensor_property(obj, "facetensor_anger_to_fear")
    path = str(tmp_path / "tooltips.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
    obj = bpy.data.objects["ArtistHead"]
    assert ft.controls.controls_by_group(obj) == groups
    panels = addon_module(ft, "blender.controls_panels")
    assert sliders(draw_panel(panels.FACETENSOR_PT_transitions, bpy.context)) == [
        ("prop", '["facetensor_anger_to_fear"]', "Anger \u2192 Fear")]
    # running again updates its own control in place, tooltip included
    ft.controls.add_tensor_controls(obj, models.tensor, expressions=False, transitions="anger:fear")
    assert obj.id_properties_ui("facetensor_anger_to_fear").as_dict()["description"].startswith(
        "facetensor: transition, anger (0) to fear (1)")


def without_record(obj):
    """``obj`` as facetensor 0.1.0 left it: its controls' families only in their tooltips."""
    del obj[RECORD]
    return obj


def test_controls_made_by_0_1_0_are_read_from_their_tooltips(ft, models):
    obj = artist_head_without_lookalike()
    model = ft.two_class.TwoClassModel.load(models.path.two_class)
    ft.controls.add_expression_control(obj, model)
    ft.controls.add_tensor_controls(obj, models.tensor, expressions=False, transitions="anger:fear")
    ft.controls.add_asm_controls(obj, models.asm, modes=1)
    without_record(obj)
    lo, hi = model.control_range
    obj.id_properties_ui("facetensor_happiness").update(  # the description 0.1.0 wrote
        description=f"facetensor: neutral (0) to happiness (1), ±3 sd range [{lo:.3g}, {hi:.3g}]")
    assert ft.controls.controls_by_group(obj) == {
        "expression": ["facetensor_happiness"], "transition": ["facetensor_anger_to_fear"],
        "asm_mode": ["facetensor_asm_mode_1"], "landmark": [], "arkit": []}
    ft.controls.add_tensor_controls(obj, models.tensor, expressions=["happiness"])
    assert ft.controls.controls_of(obj) == ["facetensor_happiness", "facetensor_anger_to_fear",
                                            "facetensor_asm_mode_1"]  # updated in place, not duplicated
    assert len(obj.data.shape_keys.key_blocks) == 6
    (happiness,) = ft.controls.tensor_control_specs(models.tensor, ["happiness"])
    np.testing.assert_allclose(key_co(obj, "ft_happiness"), ft.objects.base_coordinates(obj)
                               + happiness.delta, atol=1e-5)
    assert set(obj[RECORD]["controls"].keys()) == {"facetensor_happiness"}  # the one it wrote
    ft.controls.remove_control(obj, "anger_to_fear")  # one without a record entry
    assert ft.controls.controls_of(obj) == ["facetensor_happiness", "facetensor_asm_mode_1"]


def test_a_file_made_by_0_1_0(ft, models):
    """blend-fixtures/controls_0_1_0.blend: controls facetensor 0.1.0 made, families only in tooltips."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(os.path.dirname(FIXTURE), "controls_0_1_0.blend"),
                             load_ui=False)
    obj = bpy.data.objects["ArtistHead"]
    assert RECORD not in obj.keys()
    expected = {"expression": ["facetensor_happiness", "facetensor_anger", "facetensor_fear"],
                "transition": ["facetensor_anger_to_fear"],
                "asm_mode": ["facetensor_asm_mode_1", "facetensor_asm_mode_2"], "landmark": [], "arkit": []}
    assert ft.controls.controls_by_group(obj) == expected
    assert obj["facetensor_anger"] == pytest.approx(0.5)
    panels = addon_module(ft, "blender.controls_panels")
    assert sliders(draw_panel(panels.FACETENSOR_PT_asm_modes, bpy.context)) == [
        ("prop", '["facetensor_asm_mode_1"]', "Mode 1"), ("prop", '["facetensor_asm_mode_2"]', "Mode 2")]
    # the same controls again: updated in place, now with their record; the others as they were
    ft.controls.add_tensor_controls(obj, models.tensor, expressions=["anger", "fear"], transitions="anger:fear")
    assert ft.controls.controls_by_group(obj) == expected
    assert set(obj[RECORD]["controls"].keys()) == {"facetensor_anger", "facetensor_fear", "facetensor_anger_to_fear"}
    assert obj["facetensor_anger"] == pytest.approx(0.5)  # the artist's value is kept
    assert len(obj.data.shape_keys.key_blocks) == 3 + 6
    assert_python_free(obj, expected_count=6)


def test_the_record_follows_removal_and_rollback(ft, models, monkeypatch):
    obj = artist_head_without_lookalike()
    ft.controls.add_asm_controls(obj, models.asm, modes=2)
    before = snapshot()
    record = obj[RECORD].to_dict()
    original = bpy.types.ShapeKey.driver_add
    calls = []

    def fails_on_the_third(self, *args, **kwargs):
        calls.append(self.name)
        if len(calls) == 3:  # two entries are in the record by then
            raise RuntimeError("simulated failure on the third driver")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(bpy.types.ShapeKey, "driver_add", fails_on_the_third)
    with pytest.raises(RuntimeError, match="simulated failure"):
        ft.controls.add_tensor_controls(obj, models.tensor)
    monkeypatch.undo()
    assert snapshot() == before
    assert obj[RECORD].to_dict() == record
    ft.controls.remove_control(obj, "asm_mode_1")
    assert list(obj[RECORD]["controls"].keys()) == ["facetensor_asm_mode_2"]
    ft.controls.remove_control(obj, "asm_mode_2")
    assert RECORD not in obj.keys()  # the last entry takes the record with it


def test_a_record_facetensor_did_not_make_is_refused(ft, models):
    obj = artist_head_without_lookalike()
    obj[RECORD] = "the artist's own"
    run_expecting_error("a property '_facetensor_controls' that facetensor did not make", filepath=models.path.asm)


def test_unregister_removes_the_new_operator_and_panels(ft):
    ft.package.unregister()
    try:
        assert "add_model_controls" not in dir(bpy.ops.facetensor)
        for name in ("FACETENSOR_PT_expressions", "FACETENSOR_PT_transitions", "FACETENSOR_PT_asm_modes"):
            assert not hasattr(bpy.types, name)
    finally:
        ft.package.register()
    assert "add_model_controls" in dir(bpy.ops.facetensor)
    assert hasattr(bpy.types, "FACETENSOR_PT_transitions")


def test_absolute_shape_keys_are_refused(ft, models):
    obj = artist_head_without_lookalike()
    obj.data.shape_keys.use_relative = False
    run_expecting_error("absolute shape keys", filepath=models.path.asm)
