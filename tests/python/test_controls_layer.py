"""The controls layer without Blender: specs of every family against the models' own
numbers, names, transitions, the checks of a batch, and the record's round trip."""
import hashlib
import json
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from facetensor import controls
from facetensor.controls import families, records, specs
from facetensor.errors import InputError, MissingFileError
from facetensor.model.asm import fit_asm
from facetensor.model.limits import LIMIT_SD
from facetensor.model.tensor import fit_tensor
from facetensor.model.two_class import fit_two_class

ADDON = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "addon")

N = 40
EXPRESSIONS = ("anger", "disgust", "fear", "happiness", "sadness", "surprise")


@pytest.fixture(scope="module")
def base():
    return np.random.default_rng(0).normal(size=(N, 3)) * 5.0


@pytest.fixture(scope="module")
def two_class(base):
    rng = np.random.default_rng(1)
    shift = rng.normal(size=base.shape) * 0.3
    faces = np.concatenate([base + 0.02 * rng.normal(size=(10, N, 3)),
                            base + shift + 0.02 * rng.normal(size=(10, N, 3))]).astype(np.float32)
    return fit_two_class(faces, ["neutral"] * 10 + ["happiness"] * 10, ("neutral", "happiness"), source="test")


@pytest.fixture(scope="module")
def tensor(base):
    """Neutral + six expressions at two levels, five subjects, on ``base``'s topology."""
    rng = np.random.default_rng(2)
    offsets = {e: rng.normal(size=base.shape) * 0.5 for e in EXPRESSIONS}
    faces, subj, expr, lev = [], [], [], []
    for s in range(5):
        ident = 0.2 * rng.normal(size=base.shape)
        faces.append(base + ident + 0.02 * rng.normal(size=base.shape))
        subj.append(f"S{s}"), expr.append("neutral"), lev.append(0)
        for e in EXPRESSIONS:
            for level in (1, 2):
                faces.append(base + ident + level / 2 * offsets[e] + 0.02 * rng.normal(size=base.shape))
                subj.append(f"S{s}"), expr.append(e), lev.append(level)
    return fit_tensor(np.array(faces, np.float32), subj, expr, lev, neutral="neutral", source="test faces")


@pytest.fixture(scope="module")
def asm(base):
    rng = np.random.default_rng(3)
    modes = rng.normal(size=(3,) + base.shape)
    coeff = rng.normal(size=(16, 3)) * np.array([1.0, 0.5, 0.25])
    faces = base + np.tensordot(coeff, modes, axes=1) + 0.01 * rng.normal(size=(16,) + base.shape)
    return fit_asm(faces.astype(np.float32), energy=0.95, source="test faces")


def model_record(kind="two_class_direction"):
    return records.ModelSource(kind, "m.npz", "ab" * 32, "test")


# --- names and families ------------------------------------------------------------------


def test_names():
    assert controls.property_name("happiness") == "facetensor_happiness"
    assert controls.shape_key_name("happiness") == "ft_happiness"
    assert controls.safe_name("surprise to-sadness") == "surprise_to_sadness"
    assert controls.control_name(SimpleNamespace(classes=("neutral", "happiness"))) == "happiness"
    assert controls.control_name(SimpleNamespace(classes=("surprise", "sadness"))) == "surprise_to_sadness"


def test_the_layer_needs_no_blender():
    code = "import sys, facetensor.controls; assert 'bpy' not in sys.modules, 'bpy was imported'"
    subprocess.run([sys.executable, "-c", code], check=True, env={**os.environ, "PYTHONPATH": ADDON})


def test_families_and_the_0_1_0_tooltips():
    assert controls.FAMILIES == ("expression", "transition", "asm_mode", "landmark", "arkit")
    legacy = {"neutral (0) to happiness (1), ±3 sd range [-0.5, 1.5]": "expression",
              "expression, neutral (0) to happiness (1)": "expression",
              " transition, surprise (0) to sadness (1)": "transition",
              "ASM mode 1 of 4 in units of its sd": "asm_mode",
              "landmark transfer of a -> b": "landmark"}
    for text, family in legacy.items():
        assert families.family_from_legacy_text(text) == family
    with pytest.raises(InputError, match="'mocap' is not one of"):
        families.check_family("mocap")


@pytest.mark.parametrize("text, pairs", [
    ("surprise:sadness, anger:fear", [("surprise", "sadness"), ("anger", "fear")]),
    ("  a:b;c:d  e:f ", [("a", "b"), ("c", "d"), ("e", "f")]),
    ("", []),
])
def test_parse_pairs(text, pairs):
    assert controls.parse_pairs(text) == pairs


@pytest.mark.parametrize("text", ["surprise-sadness", "surprise:", ":sadness", "a:b:c", "a:b, c"])
def test_parse_pairs_errors_name_the_item(text):
    with pytest.raises(InputError, match="should be written from:to"):
        controls.parse_pairs(text)


# --- control_from_displacement and the batch ---------------------------------------------


def test_control_from_displacement(base):
    d = np.random.default_rng(4).normal(size=base.shape)  # float64 in, float32 out
    s = controls.control_from_displacement("smile", d, (0, 2), "landmark", model_record())
    assert (s.name, s.property_name, s.shape_key_name, s.range, s.family) == (
        "smile", "facetensor_smile", "ft_smile", (0.0, 2.0), "landmark")
    assert s.delta.dtype == np.float32 and s.delta.flags.c_contiguous
    np.testing.assert_array_equal(s.delta, d.astype(np.float32))
    assert s.text == "landmark" and s.description == "facetensor: landmark"
    assert s.record == records.ControlRecord("landmark", "ft_smile", (0.0, 2.0), model_record())


@pytest.mark.parametrize("kwargs, message", [
    (dict(name="a b"), "may hold only letters, digits and _"),
    (dict(displacement=np.zeros((N, 2))), r"must be an \(n, 3\) array, got shape \(40, 2\)"),
    (dict(displacement=np.full((N, 3), np.nan)), "'c' has NaN or infinite"),
    (dict(range=(1.0, 1.0)), "empty range"),
    (dict(range=(0.0, 12.0)), "outside Blender's shape-key slider limits"),
    (dict(range="x"), "two numbers"),
    (dict(family="mocap"), "'mocap' is not one of"),
    (dict(source="file.npz"), "ModelSource or TransferSource"),
])
def test_control_from_displacement_refuses_bad_input(kwargs, message):
    args = dict(name="c", displacement=np.zeros((N, 3)), range=(-1.0, 1.0), family="expression",
                source=model_record())
    args.update(kwargs)
    with pytest.raises(InputError, match=message):
        controls.control_from_displacement(**args)


def test_check_batch():
    def spec(name, n=N):
        return controls.control_from_displacement(name, np.zeros((n, 3)), (0, 1), "expression", model_record())

    controls.check_batch([spec("a"), spec("b")], N)
    with pytest.raises(InputError, match="two controls would be called 'a'"):
        controls.check_batch([spec("a"), spec("a")], N)
    with pytest.raises(InputError, match="'b' has 39 displacements for 40 vertices"):
        controls.check_batch([spec("a"), spec("b", N - 1)], N)


def test_correspondence(two_class):
    mean = two_class.mean.astype(np.float64)
    specs.check_correspondence(mean + 0.01, two_class, "object 'Head'")  # moved: still the same order
    with pytest.raises(InputError, match=r"object 'Head' has 39 vertices; the model \(test\) was made for 40"):
        specs.check_correspondence(mean[1:], two_class, "object 'Head'")
    perm = np.random.default_rng(5).permutation(N)
    with pytest.raises(InputError, match="not its vertex order"):
        specs.check_correspondence(mean[perm], two_class, "object 'Head'")


# --- the families of the models -----------------------------------------------------------


def test_two_class_spec(two_class):
    s = controls.two_class_spec(two_class)
    assert (s.name, s.family) == ("happiness", "expression")
    assert s.range == pytest.approx(two_class.control_range)
    np.testing.assert_array_equal(s.delta, two_class.delta)
    lo, hi = two_class.control_range
    assert s.text == "expression, happiness: 0 neutral, 1 the typical happiness of the training faces"
    assert "sd" not in s.text  # the statistics are in the docs, not in an artist's tooltip
    assert s.source == records.ModelSource("two_class_direction", "", "", "test")
    other = controls.two_class_spec(two_class, name="smile", family="transition")
    assert (other.name, other.family) == ("smile", "transition")


def test_tensor_expressions(tensor):
    got = controls.tensor_control_specs(tensor)
    assert [s.name for s in got] == list(EXPRESSIONS)
    assert {s.family for s in got} == {"expression"}
    for s in got:
        pair = tensor.pair("neutral", s.name)
        np.testing.assert_allclose(controls.level_positions(tensor, pair, s.name),
                                   [tensor.level_position("neutral", s.name, level) for level in tensor.levels],
                                   atol=1e-9)
        # the slider convention: 1 is the strongest training level, the range still ±3 sd
        strongest = tensor.level_position("neutral", s.name, max(tensor.levels))
        assert strongest > 0.5
        np.testing.assert_allclose(s.delta, pair.delta * strongest, rtol=1e-5, atol=1e-7)
        lo, hi = pair.control_range
        assert s.range == pytest.approx((lo / strongest, hi / strongest))
        # base + 1 * key is the strongest level's mean face on the pair's axis; the ends are ±3 sd
        np.testing.assert_allclose(s.range[1] * s.delta, hi * pair.delta, rtol=1e-4, atol=1e-6)
        assert s.text.startswith(f"expression, {s.name}: 0 neutral, 1 the full expression")
    assert [s.name for s in controls.tensor_control_specs(tensor, expressions=["fear"])] == ["fear"]
    assert controls.tensor_control_specs(tensor, expressions=False) == []


def test_tensor_transitions_in_both_styles(tensor):
    pair = tensor.pair("surprise", "sadness")
    (direction,) = controls.tensor_control_specs(tensor, False, "surprise:sadness")
    (blend,) = controls.tensor_control_specs(tensor, False, [("surprise", "sadness")], "blend")
    for s in (direction, blend):
        assert (s.name, s.family) == ("surprise_to_sadness", "transition")
        assert s.range == pytest.approx(pair.control_range)
    np.testing.assert_array_equal(direction.delta, pair.delta)
    keys = {s.name: s.delta for s in controls.tensor_control_specs(tensor, ["surprise", "sadness"])}
    su, sa = keys["surprise"], keys["sadness"]
    np.testing.assert_allclose(blend.delta, sa.astype(np.float64) - su, atol=1e-6)
    np.testing.assert_allclose(su + blend.delta, sa, atol=1e-5)  # surprise 1 + blend 1 is sadness 1
    assert "best tells them apart" in direction.text and "exactly sadness at 1" in blend.text
    every = controls.tensor_control_specs(tensor, expressions=False, transitions="all")
    assert len(every) == 15
    assert (every[0].name, every[-1].name) == ("anger_to_disgust", "sadness_to_surprise")


@pytest.mark.parametrize("kwargs, message", [
    (dict(transitions="surprise:frown"), "class 'frown' is not in the model"),
    (dict(transitions="anger:anger"), "two different expressions"),
    (dict(transitions=["anger"]), "a pair of expression names"),
    (dict(expressions=["neutral"]), "the model's neutral"),
    (dict(transitions="anger:fear", transition_style="morph"), "transition_style must be one of"),
])
def test_tensor_specs_refuse_bad_requests(tensor, kwargs, message):
    with pytest.raises(ValueError, match=message):
        controls.tensor_control_specs(tensor, **kwargs)


def test_asm_modes(asm):
    k = asm.modes.shape[0]
    got = controls.asm_control_specs(asm)
    assert [s.name for s in got] == [f"asm_mode_{m}" for m in range(1, k + 1)]
    for m, s in enumerate(got):
        assert (s.family, s.range) == ("asm_mode", (-LIMIT_SD, LIMIT_SD))
        np.testing.assert_allclose(s.delta, np.sqrt(asm.variances[m]) * asm.modes[m], rtol=1e-6)
        assert s.text.startswith(f"ASM mode {m + 1} of {k}: 0 the average face")
    assert [s.name for s in controls.asm_control_specs(asm, 1, name="jaw")] == ["jaw_mode_1"]
    assert [s.name for s in controls.asm_control_specs(asm, [2])] == ["asm_mode_2"]
    with pytest.raises(InputError, match="modes are numbered 1 to"):
        controls.asm_control_specs(asm, [0])
    with pytest.raises(InputError, match="asked for the first 99"):
        controls.asm_control_specs(asm, 99)


def test_landmark_transfer_spec(base):
    field = np.random.default_rng(6).normal(size=base.shape).astype(np.float32)
    source = records.TransferSource(records.SourceShape(object="SourceNeutral"),
                                    records.SourceShape(file="S0001_HA04.ply", sha256="cd" * 32), "43", 43)
    s = controls.landmark_transfer_spec("smile", field, 2.5, source)
    assert (s.name, s.family, s.range, s.source) == ("smile", "landmark", (0.0, 2.5), source)
    np.testing.assert_array_equal(s.delta, field)
    assert s.text.startswith("landmark transfer of SourceNeutral -> S0001_HA04.ply through 43 landmarks (43)")
    with pytest.raises(InputError, match="max_intensity must be between 1 and 10"):
        controls.landmark_transfer_spec("smile", field, 11, source)


# --- the record ----------------------------------------------------------------------------


def test_model_source_names_the_file_and_its_hash(two_class, tmp_path):
    path = tmp_path / "happiness.npz"
    two_class.save(path)
    source = controls.model_source(two_class, path)
    assert source == records.ModelSource("two_class_direction", "happiness.npz",
                                         hashlib.sha256(path.read_bytes()).hexdigest(), "test")
    assert controls.two_class_spec(two_class, source=source).record.source.sha256 == source.sha256
    with pytest.raises(MissingFileError, match="no such file") as e:
        controls.model_source(two_class, tmp_path / "gone.npz")
    assert e.value.path == str(tmp_path / "gone.npz")


def test_specs_of_every_kind_carry_their_kind(tensor, asm):
    assert {s.source.kind for s in controls.tensor_control_specs(tensor, transitions="all")} == {"tensor_expression"}
    assert {s.source.kind for s in controls.asm_control_specs(asm)} == {"asm"}


def stored(value):
    """What Blender's ID properties hand back: plain dicts, lists for arrays (JSON is as strict)."""
    return json.loads(json.dumps(value))


def test_record_round_trip(tensor):
    transfer = records.TransferSource(records.SourceShape(object="A"), records.SourceShape(file="b.ply", sha256="0f"),
                                      "33", 32, "similarity", "rim")
    entries = {s.property_name: s.record for s in controls.tensor_control_specs(tensor, ["anger"], "anger:fear")}
    entries["facetensor_smile"] = records.ControlRecord("landmark", "ft_smile", (0.0, 2.0), transfer)
    value = records.empty_record()
    value["controls"] = {prop: r.to_dict() for prop, r in entries.items()}
    assert value["format"] == "facetensor-controls" and value["format_version"] == records.FORMAT_VERSION == 1
    back = records.read_records(stored(value))
    assert back == entries
    assert back["facetensor_anger_to_fear"].family == "transition"
    assert back["facetensor_anger"].shape_key == "ft_anger"
    records.check_writable(stored(value))


def test_reading_a_damaged_record_skips_what_does_not_parse():
    good = records.ControlRecord("asm_mode", "ft_asm_mode_1", (-3.0, 3.0), model_record("asm"))
    value = records.empty_record()
    value["controls"] = {"facetensor_asm_mode_1": good.to_dict(),
                         "facetensor_x": {"family": "puppet", "shape_key": "ft_x", "range": [0, 1]},
                         "facetensor_y": {**good.to_dict(), "range": "wide"},
                         "facetensor_z": {**good.to_dict(), "source": {"type": "photo"}},
                         "facetensor_w": "not a dict"}
    assert records.read_records(stored(value)) == {"facetensor_asm_mode_1": good}
    assert records.read_records(None) == {}
    assert records.read_records({"format": "someone else's", "controls": value["controls"]}) == {}
    with pytest.raises(InputError, match="unknown type 'photo'"):
        records.ControlRecord.from_dict(value["controls"]["facetensor_z"])


def test_a_record_facetensor_cannot_write_is_refused():
    records.check_writable(None)
    with pytest.raises(InputError, match="that facetensor did not make"):
        records.check_writable("the artist's notes")
    newer = {**records.empty_record(), "format_version": 2}
    with pytest.raises(InputError, match="format version 2; this facetensor writes version 1"):
        records.check_writable(newer)


def test_a_region_mismatch_says_what_to_do():
    from types import SimpleNamespace
    full_head = SimpleNamespace(vertex_count=26719, mean=np.zeros((26719, 3)), source="full heads")
    with pytest.raises(InputError, match=r"has 9409 vertices.*This mesh is the ICT face area and the model is "
                                         r"for the full ICT head: train the model on this region \(.*--crop face"):
        specs.check_correspondence(np.zeros((9409, 3)), full_head, "object 'Mask'")
    with pytest.raises(InputError, match="bind the head first"):
        specs.check_correspondence(np.zeros((5000, 3)), full_head, "object 'Scan'")


def test_the_rest_frame_is_similarity_invariant(two_class):
    from scipy.spatial.transform import Rotation
    mean = two_class.mean.astype(np.float64)
    for R, s in ((np.eye(3), 1.0), (Rotation.from_euler("x", 90, degrees=True).as_matrix(), 0.01),
                 (Rotation.from_euler("xyz", (30, -20, 5), degrees=True).as_matrix(), 0.37)):
        rest = s * mean @ R.T + np.array([1.0, -2.0, 3.0])
        sim, frame = specs.rest_frame(rest, mean)
        assert sim == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(frame, s * R, atol=1e-9)
        (moved,) = specs.in_frame([controls.two_class_spec(two_class)], frame)
        np.testing.assert_allclose(moved.delta, s * two_class.delta @ R.T, rtol=1e-5, atol=1e-7)
