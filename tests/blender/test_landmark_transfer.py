"""Landmark transfer in real Blender: visible, editable landmark groups, a
Python-free intensity control, and bad input leaving the scene unchanged."""
import hashlib
import importlib
import os

import bpy
import numpy as np
import pytest

from .helpers import evaluated, snapshot


@pytest.fixture(scope="module")
def mods(ft, lab):
    class M:
        landmarks = importlib.import_module(f"{ft.name}.blender.landmarks")
        transfer = importlib.import_module(f"{ft.name}.synthesise.landmark_transfer")
        simulate = lab.simulate
        ict = importlib.import_module(f"{ft.name}.data.ict")
    return M


@pytest.fixture(scope="module")
def faces(mods, ict_path):
    """Full heads of two simulated subjects: neutral and smile of the source, the target's neutral."""
    ict = mods.ict.load_ict(ict_path)
    f = mods.simulate.simulate(ict, n_subjects=2, seed=5, expressions=["HA"], levels=(4,))
    return ict.neutral, f.vertices[0], f.vertices[1], f.vertices[2]


@pytest.fixture
def scene(ft, faces, tmp_path):
    template, src_ne, src_ha, tgt = faces
    bpy.ops.wm.read_homefile(use_empty=True)
    path = str(tmp_path / "target.obj")
    ft.mesh.write_mesh(path, template.with_vertices(tgt))
    assert bpy.ops.facetensor.import_face(filepath=path, scale=0.01) == {"FINISHED"}
    target = bpy.context.active_object
    sources = [ft.objects.mesh_to_object(template.with_vertices(v), name) for v, name in
               [(src_ne, "SourceNeutral"), (src_ha, "SourceSmile")]]
    bpy.context.view_layer.objects.active = target
    return target, sources


def test_landmark_sets_as_editable_vertex_groups(ft, mods, scene):
    target, _ = scene
    assert bpy.ops.facetensor.add_landmark_groups() == {"FINISHED"}
    for name, count in (("33", 33), ("43", 43)):
        idx = mods.landmarks.group_indices(target, f"ft_landmarks_{name}")
        assert idx.size == count
        assert sorted(mods.landmarks.landmarks_of(target, name)) == sorted(
            importlib.import_module(f"{ft.name}.data.landmark_sets").landmark_indices(name))
    # the artist's edit survives a second run
    target.vertex_groups["ft_landmarks_33"].remove([268])
    assert bpy.ops.facetensor.add_landmark_groups() == {"FINISHED"}
    assert mods.landmarks.group_indices(target, "ft_landmarks_33").size == 32


def test_transfer_control_end_to_end(ft, mods, scene, faces, tmp_path):
    target, (sn, se) = scene
    _, src_ne, src_ha, tgt = faces
    assert bpy.ops.facetensor.add_landmark_transfer(source_neutral=sn.name, source_expression=se.name,
                                                    control_name="smile", landmarks="43") == {"FINISHED"}
    expected = mods.transfer.LandmarkTransfer(tgt, "43").field(src_ne, src_ha)
    key = target.data.shape_keys
    assert [b.name for b in key.key_blocks] == ["Basis", "ft_smile"]
    ui = target.id_properties_ui("facetensor_smile").as_dict()
    assert (ui["min"], ui["max"]) == (0.0, 2.0)
    (fc,) = key.animation_data.drivers
    assert fc.driver.type == "AVERAGE"
    def shape(name):
        return {"object": name, "file": "", "sha256": ""}

    record = {"family": "landmark", "shape_key": "ft_smile", "range": [0.0, 2.0],
              "source": {"type": "landmark_transfer", "neutral": shape("SourceNeutral"),
                         "expression": shape("SourceSmile"), "landmarks": "43", "n_landmarks": 43,
                         "align": "similarity", "anchors": ""}}
    assert target["_facetensor_controls"].to_dict()["controls"] == {"facetensor_smile": record}
    path = str(tmp_path / "transfer.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
    target = bpy.data.objects["target"]
    base = ft.objects.base_coordinates(target)
    for t in (0.0, 1.0, 2.0):  # 2: the paper's caricature
        target["facetensor_smile"] = t
        target.update_tag()
        np.testing.assert_allclose(evaluated(ft.objects, target), base + t * expected, atol=2e-4)
    panels = importlib.import_module(f"{ft.name}.blender.controls").controls_by_group(target)
    assert panels["landmark"] == ["facetensor_smile"]
    assert target["_facetensor_controls"].to_dict()["controls"] == {"facetensor_smile": record}


def test_editing_the_landmark_group_changes_the_result(ft, mods, scene):
    target, (sn, se) = scene
    a = mods.landmarks.add_landmark_transfer_control(target, sn, se, name="before", landmarks="33")
    mods.landmarks.add_landmark_groups(target, ("33",))
    target.vertex_groups["ft_landmarks_33"].remove([5708, 6213])  # drop the mouth corners
    b = mods.landmarks.add_landmark_transfer_control(target, sn, se, name="after", landmarks="33")
    key = target.data.shape_keys.key_blocks
    def co(name):
        return np.array([v.co[:] for v in key[name].data])

    corners = [5708, 6213]
    moved_before = np.linalg.norm(co(a.shape_key_name)[corners] - co("Basis")[corners], axis=1)
    moved_after = np.linalg.norm(co(b.shape_key_name)[corners] - co("Basis")[corners], axis=1)
    assert np.all(np.abs(moved_before - moved_after) > 1e-3)  # the corners are no longer pinned


def test_transfer_from_data_set_files(ft, mods, scene, faces, tmp_path):
    target, _ = scene
    template, src_ne, src_ha, _ = faces
    paths = []
    for v, name in ((src_ne, "S0001_NE00.ply"), (src_ha, "S0001_HA04.ply")):
        paths.append(str(tmp_path / name))
        ft.mesh.write_mesh(paths[-1], template.with_vertices(v))
    assert bpy.ops.facetensor.add_landmark_transfer(source_neutral_path=paths[0], source_expression_path=paths[1],
                                                    control_name="from_files", rim_anchors=True) == {"FINISHED"}
    assert "facetensor_from_files" in target.keys()
    source = target["_facetensor_controls"].to_dict()["controls"]["facetensor_from_files"]["source"]
    for role, path in zip(("neutral", "expression"), paths, strict=True):
        with open(path, "rb") as f:
            expected = {"object": "", "file": os.path.basename(path), "sha256": hashlib.sha256(f.read()).hexdigest()}
        assert source[role] == expected
    assert (source["landmarks"], source["n_landmarks"], source["anchors"]) == ("43", 43, "rim")
    description = target.id_properties_ui("facetensor_from_files").as_dict()["description"]
    assert "of S0001_NE00.ply -> S0001_HA04.ply through 43 landmarks" in description


def test_bad_input_changes_nothing(ft, mods, scene, tmp_path):
    target, (sn, se) = scene
    mods.landmarks.add_landmark_groups(target, ("43",))
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    bpy.context.view_layer.objects.active = target
    before = snapshot()
    cases = [
        (dict(source_neutral=cube.name, source_expression=se.name), "another topology"),
        (dict(source_neutral="nothing", source_expression=se.name), "must be a mesh object"),
        (dict(source_neutral_path=str(tmp_path / "missing.ply"), source_expression=se.name), "no such file"),
    ]
    for kwargs, message in cases:
        with pytest.raises(RuntimeError, match=message):
            bpy.ops.facetensor.add_landmark_transfer(**kwargs)
        assert snapshot() == before
    # too few landmarks left in the artist's group to fix the spline's affine part
    group = target.vertex_groups["ft_landmarks_43"]
    group.remove(list(range(len(target.data.vertices))))
    group.add([966, 964, 7], 1.0, "REPLACE")
    before = snapshot()
    with pytest.raises(RuntimeError, match="at least 4 landmarks"):
        bpy.ops.facetensor.add_landmark_transfer(source_neutral=sn.name, source_expression=se.name,
                                                 landmarks="43")
    assert snapshot() == before
    target["facetensor_taken"] = 1.0  # the artist's own property of the same name
    before = snapshot()
    with pytest.raises(ValueError, match="did not make"):
        mods.landmarks.add_landmark_transfer_control(target, sn, se, name="taken", landmarks="33")
    assert snapshot() == before
