"""Registration in Blender: the template fitted to a simulated scan object, as a
new object with its residuals; bad input and failures leave the scene as it was."""
import importlib
import json
import math

import bpy
import numpy as np
import pytest

from .helpers import snapshot

N_TEMPLATE = 9409


@pytest.fixture(scope="module")
def mods(ft, lab):
    class M:
        registration = importlib.import_module(f"{ft.name}.blender.registration")
        pipeline = importlib.import_module(f"{ft.name}.registration")
        sim = lab.scan_simulator
        ict = importlib.import_module(f"{ft.name}.data.ict")
    return M


@pytest.fixture(scope="module")
def data(mods, ict_path, tmp_path_factory):
    """The ICT template (made the operator's default, so it is not loaded twice), a simulated
    scan with holes and noise (cm, posed), and a CSV of its 68 true landmark positions."""
    model = mods.ict.load_ict(ict_path)
    tmpl = mods.pipeline.ict_template(model)
    mods.registration.templates.put(tmpl)
    rng = np.random.default_rng(21)
    V = model.compose(0.7 * rng.normal(size=model.n_identity),
                      model.expression_vector({"mouthSmile_L": 0.3, "mouthSmile_R": 0.3}),
                      n_vertices=mods.ict.FACE_AREA)
    scan = mods.sim.simulate_scan(tmpl.mesh.with_vertices(V),
                                  mods.sim.corruption_presets(target_vertices=12000)["holes_noise"], seed=8)
    lm = tmpl.landmarks["ibug68"]
    points = scan.template_truth[lm].copy()
    missing = ~np.isfinite(points).all(1)  # in the eye holes: the posed true vertex instead
    points[missing] = scan.to_scan(V[lm[missing]])
    folder = tmp_path_factory.mktemp("registration")
    csv = folder / "landmarks.csv"
    csv.write_text("x,y,z\n" + "".join(f"{x:.6f},{y:.6f},{z:.6f}\n" for x, y, z in points))
    short = folder / "landmarks67.csv"
    short.write_text("".join(f"{x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in points[:67]))
    yield tmpl, scan, str(csv), str(short)
    mods.registration.templates.clear()


@pytest.fixture
def scan_obj(ft, data):
    """The scan as an object placed in metres: scale 0.01 (cm), turned and moved."""
    _, scan, _, _ = data
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = ft.objects.mesh_to_object(scan.mesh, "Scan", bpy.context.scene.collection, scale=0.01)
    obj.rotation_euler = (math.radians(90), 0, math.radians(20))
    obj.location = (0.3, -0.1, 0.2)
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


def local_vertices(obj):
    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def check_result(mods, data, scan_obj, before_scan, expect_landmarks):
    tmpl, scan, _, _ = data
    obj = bpy.data.objects["Scan_registered"]
    assert bpy.context.active_object == obj
    me = obj.data
    assert len(me.vertices) == N_TEMPLATE
    assert len(me.polygons) == tmpl.mesh.n_faces
    assert len(me.uv_layers) == 1
    assert set(obj.users_collection) == set(scan_obj.users_collection)
    assert np.allclose(np.array(obj.matrix_world), np.array(scan_obj.matrix_world))
    res = me.attributes["ft_residual_mm"]
    assert (res.data_type, res.domain) == ("FLOAT", "POINT")
    values = np.empty(N_TEMPLATE, np.float32)
    res.data.foreach_get("value", values)
    assert np.isfinite(values).all() and values.min() >= 0
    col = me.attributes["ft_residual"]
    assert (col.data_type, col.domain) == ("FLOAT_COLOR", "POINT")
    rgba = np.empty(N_TEMPLATE * 4, np.float32)
    col.data.foreach_get("color", rgba)
    rgba = rgba.reshape(-1, 4)
    small, large = values < 0.1, values > 2.5
    assert small.any() and large.any()
    assert (rgba[small, 2] > rgba[small, 0]).all() and (rgba[large, 0] > rgba[large, 2]).all()
    report = json.loads(obj["facetensor_registration"])
    assert isinstance(obj["facetensor_registration"], str) and len(obj["facetensor_registration"]) < 1500
    assert report["units"]["name"] == "cm"
    assert report["surface_distance_mm_inliers"]["mean"] < 0.5
    assert ("landmark_error_mm" in report) == expect_landmarks
    err, _ = mods.sim.correspondence_error_mm(local_vertices(obj), scan, "cm")
    assert err.mean() < 1.0, err.mean()
    # the scan is untouched
    assert snapshot()["object:Scan"] == before_scan
    return err.mean()


def test_register_with_landmarks(ft, mods, data, scan_obj):
    _, _, csv, _ = data
    before = snapshot()
    result = bpy.ops.facetensor.register_scan(landmarks_path=csv, units="cm")
    assert result == {"FINISHED"}
    after = snapshot()
    assert after["objects"] == sorted(before["objects"] + ["Scan_registered"])
    assert after["meshes"] == sorted(before["meshes"] + ["Scan_registered"])
    check_result(mods, data, scan_obj, before["object:Scan"], expect_landmarks=True)
    report = json.loads(bpy.data.objects["Scan_registered"]["facetensor_registration"])
    assert report["landmark_error_mm"]["mean"] < 2.0


def test_register_without_landmarks_units_detected(ft, mods, data, scan_obj):
    before = snapshot()
    assert bpy.ops.facetensor.register_scan() == {"FINISHED"}
    check_result(mods, data, scan_obj, before["object:Scan"], expect_landmarks=False)
    report = json.loads(bpy.data.objects["Scan_registered"]["facetensor_registration"])
    assert report["units"]["detected"] is True


def expect_cancelled(message, **kwargs):
    before = snapshot()
    with pytest.raises(RuntimeError, match=message):  # an ERROR report: the operator returned CANCELLED
        bpy.ops.facetensor.register_scan(**kwargs)
    assert snapshot() == before


def test_bad_landmark_files(ft, data, scan_obj, tmp_path):
    _, _, _, short = data
    expect_cancelled("has 67 landmarks; registration needs the 68", landmarks_path=short)
    expect_cancelled("no such landmark file", landmarks_path=str(tmp_path / "missing.csv"))
    bad = tmp_path / "bad.csv"
    bad.write_text("1 2 3\n4 5 oops\n")
    expect_cancelled("bad.csv: line 2 is not numbers", landmarks_path=str(bad))


def test_the_51_inner_points_register_and_the_landmark_set_is_checked(ft, data, scan_obj, tmp_path):
    _, _, csv, _ = data
    inner = tmp_path / "inner51.csv"
    inner.write_text("\n".join(open(csv).read().splitlines()[1 + 17:]) + "\n")  # no header, no jaw
    expect_cancelled("inner51.csv: has 51 landmarks, but landmark set ibug68", landmarks_path=str(inner),
                     landmark_set="ibug68")
    assert bpy.ops.facetensor.register_scan(landmarks_path=str(inner), landmark_set="ibug51") == {"FINISHED"}
    report = json.loads(bpy.data.objects["Scan_registered"]["facetensor_registration"])
    assert report["initial_pose"] == "landmark procrustes" and report["landmark_error_mm"]["n"] == 51


def test_not_a_mesh_and_empty_mesh(ft, data, scan_obj):
    bpy.ops.object.empty_add()
    expect_cancelled("need a mesh object, got 'Empty'")
    me = bpy.data.meshes.new("NoFaces")
    me.vertices.add(3)
    empty = bpy.data.objects.new("NoFaces", me)
    bpy.context.scene.collection.objects.link(empty)
    bpy.context.view_layer.objects.active = empty
    expect_cancelled("NoFaces: the mesh has 3 vertices and 0 faces")
    bpy.context.view_layer.objects.active = None
    expect_cancelled("need a mesh object, got nothing")


def test_failure_after_the_object_exists_rolls_back(ft, mods, data, scan_obj, monkeypatch):
    def broken(*args, **kwargs):
        raise OSError("simulated failure while adding the attributes")  # a user error: reported

    monkeypatch.setattr(mods.registration, "_add_attributes", broken)
    expect_cancelled("registration of Scan failed: simulated failure")
    assert "Scan_registered" not in bpy.data.meshes and "Scan_registered" not in bpy.data.objects


def test_failure_inside_registration_changes_nothing(ft, mods, data, scan_obj, monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("Scan: only 3 scan vertices lie within the crop radius")

    monkeypatch.setattr(mods.pipeline, "register_scan", broken)
    expect_cancelled("registration of Scan failed: Scan: only 3 scan vertices")


def test_landmark_files_in_ibug_order(ft, mods, data, tmp_path):
    """A .ljson's labels put its points in iBUG order (menpo3d's james.ljson stores the
    groups as chin, eyes, left brow, nose, right brow, mouth); vertex indices look up the scan."""
    _, scan, csv, _ = data
    points = mods.registration.read_scan_landmarks(csv)
    groups = {"jaw": range(0, 17), "left_eyebrow": range(17, 22), "right_eyebrow": range(22, 27),
              "nose": range(27, 36), "left_eye": range(36, 42), "right_eye": range(42, 48),
              "mouth": range(48, 68)}
    file_order = [("chin", "jaw"), ("leye", "left_eye"), ("reye", "right_eye"), ("leyebrow", "left_eyebrow"),
                  ("nose", "nose"), ("reyebrow", "right_eyebrow"), ("mouth", "mouth")]

    def ljson(path, named):
        rows, labels = [], []
        for label, group in named:
            labels.append({"label": label, "mask": list(range(len(rows), len(rows) + len(groups[group])))})
            rows += [list(points[i]) for i in groups[group]]
        path.write_text(json.dumps({"version": 3, "groups": {"LJSON": {
            "landmarks": {"points": rows}, "labels": labels}}}))
        return str(path)

    shuffled = ljson(tmp_path / "james_style.ljson", file_order)
    np.testing.assert_allclose(mods.registration.read_scan_landmarks(shuffled), points)
    menpo = ljson(tmp_path / "menpo.ljson", [(g, g) for g in groups])
    np.testing.assert_allclose(mods.registration.read_scan_landmarks(menpo), points)
    idx = tmp_path / "indices.txt"
    idx.write_text("".join(f"{i}\n" for i in range(0, 680, 10)))
    np.testing.assert_allclose(mods.registration.read_scan_landmarks(str(idx), scan.mesh.vertices),
                               scan.mesh.vertices[:680:10])


def test_the_addon_register_function_survives_the_registration_subpackage(ft, mods):
    """The add-on's register(), which Blender calls when the add-on is enabled again, is
    not hidden by a subpackage of that name (the pipeline lives in <addon>.registration)."""
    import types
    assert callable(ft.package.register) and not isinstance(ft.package.register, types.ModuleType)
    assert mods.pipeline.register_scan is mods.registration._register.register_scan


def test_panel_offers_the_operator(ft, scan_obj):
    from .helpers import addon_module, draw_panel
    panels = addon_module(ft, "blender.controls_panels")
    assert ("operator", "facetensor.register_scan") in draw_panel(panels.FACETENSOR_PT_controls, bpy.context)
    options = draw_panel(addon_module(ft, "blender.registration_operators").FACETENSOR_OT_register_scan, bpy.context)
    assert [item[1] for item in options] == ["landmarks_path", "landmark_set", "units", "result_name"]


def test_dataset_batch_from_blender(ft, mods, data, ict_path, tmp_path, monkeypatch):
    """The headless batch: a folder of scans -> a registered set and one object per face."""
    _, scan, _, _ = data
    mesh_io = importlib.import_module(f"{ft.name}.io.mesh")
    folder = tmp_path / "scans"
    folder.mkdir()
    for name in ("S0001_NE00", "S0002_NE00"):
        mesh_io.write_mesh(str(folder / f"{name}.ply"), scan.mesh)
    monkeypatch.setenv("FACETENSOR_ICT", ict_path)
    bpy.ops.wm.read_homefile(use_empty=True)
    lines = []
    objects = mods.registration.register_dataset_objects(str(folder), str(tmp_path / "set.npz"), workers=1,
                                                         log=lines.append)
    assert [o.name for o in objects] == ["S0001_NE00", "S0002_NE00"]
    assert all(len(o.data.vertices) == 9409 for o in objects)
    assert objects[0].data.attributes.get(mods.registration.RESIDUAL_ATTRIBUTE) is not None
    assert (tmp_path / "set.npz").is_file() and any("registered 2 of 2 scans" in l for l in lines)
    with pytest.raises(RuntimeError, match="failed"):
        mods.registration.register_dataset_objects(str(tmp_path / "missing"), str(tmp_path / "x.npz"), workers=1,
                                                   log=lines.append)
    assert "facetensor_registered.001" not in bpy.data.collections
