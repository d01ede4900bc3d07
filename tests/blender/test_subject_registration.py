"""Register a Person's Scans in Blender: one SIMULATED person's neutral and two expressions, each
scanned on its own, registered alike (identity and scale from the neutral), with the colour cue
from their scan colours; bad input and failures leave the scene as it was. Import Face Mesh keeps
an OBJ's texture as the scan's colours."""
import importlib
import json
import math

import bpy
import numpy as np
import pytest

from .helpers import snapshot

N_TEMPLATE = 9409
EXPRESSIONS = ("smile", "surprise")


@pytest.fixture(scope="module")
def mods(ft, lab):
    class M:
        registration = importlib.import_module(f"{ft.name}.blender.registration")
        pipeline = importlib.import_module(f"{ft.name}.registration")
        ict = importlib.import_module(f"{ft.name}.data.ict")
        cons = importlib.import_module("facetensor_lab.consistency")
        colour = importlib.import_module(f"{ft.name}.registration.colour")
        sim = lab.scan_simulator
    return M


@pytest.fixture(scope="module")
def person(mods, ict_path):
    """The template (made the operators' default) and one simulated person's scans (cm), coloured
    by a SIMULATED skin that moves with it."""
    model = mods.ict.load_ict(ict_path)
    tmpl = mods.pipeline.ict_template(model)
    mods.registration.templates.put(tmpl)
    cons = mods.cons
    subject = cons.simulated_subject(model, tmpl.triangles(), tmpl.n_vertices, seed=3, expressions=EXPRESSIONS)
    params = mods.sim.ScanParams.scanner_like(target_vertices=12000, noise_iso_sd=0.01, scale_range=(1.0, 1.0))
    scans = cons.with_skin_colour(cons.simulated_scans(subject, tmpl.mesh, seed=3, params=params), subject)
    yield tmpl, scans
    mods.registration.templates.clear()


@pytest.fixture
def scene(ft, person):
    """The scans as objects in metres (scale 0.01), the neutral ("NE") active, all selected."""
    _, scans = person
    bpy.ops.wm.read_homefile(use_empty=True)
    objs = {}
    for k, (name, scan) in enumerate(scans.items()):
        obj = ft.objects.mesh_to_object(scan.mesh, name, bpy.context.scene.collection, scale=0.01)
        obj.rotation_euler = (math.radians(90), 0, math.radians(10 * k))
        obj.location = (0.3 * k, 0, 0)
        obj.select_set(True)
        objs[name] = obj
    bpy.context.view_layer.objects.active = objs["NE"]
    bpy.context.view_layer.update()
    return objs


def local_vertices(obj):
    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def test_the_scan_colours_are_an_attribute_of_the_scan_objects(ft, mods, person, scene):
    """Stored scene-linear, read back as the scan's own (sRGB) values; a byte colour attribute made by
    hand reads the same; the residual view is never taken for a scan's colours."""
    _, scans = person
    want = scans["smile"].mesh.colors
    got = mods.registration.scan_colours(scene["smile"])
    assert got.shape == (scans["smile"].mesh.n_vertices, 3)
    assert np.allclose(got, want, atol=1e-5)
    me = scene["smile"].data
    stored = np.empty(4 * len(me.vertices), np.float32)
    me.attributes["scan_colour"].data.foreach_get("color", stored)
    assert np.all(stored.reshape(-1, 4)[:, :3] <= want + 1e-6)  # linear is darker than sRGB in (0, 1)
    me.attributes.remove(me.attributes["scan_colour"])
    assert mods.registration.scan_colours(scene["smile"]) is None
    residual = me.color_attributes.new("ft_residual", "FLOAT_COLOR", "POINT")
    me.color_attributes.active_color = residual
    assert mods.registration.scan_colours(scene["smile"]) is None
    byte = me.color_attributes.new("Col", "BYTE_COLOR", "CORNER")
    corner_rgba = np.ones((len(me.loops), 4), np.float32)
    loop_vertex = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", loop_vertex)
    corner_rgba[:, :3] = mods.colour.srgb_to_linear(want[loop_vertex])
    byte.data.foreach_set("color", corner_rgba.ravel())
    me.color_attributes.active_color = byte
    assert np.allclose(mods.registration.scan_colours(scene["smile"]), want, atol=0.01)  # 8 bits a channel


@pytest.mark.parametrize("use_colour", [True, False])
def test_a_persons_scans_register_alike(ft, mods, person, scene, use_colour):
    _, scans = person
    before = {name: snapshot()["object:" + name] for name in scene}
    assert bpy.ops.facetensor.register_subject(units="cm", use_colour=use_colour) == {"FINISHED"}
    made = {name: bpy.data.objects[f"{name}_registered"] for name in scene}
    assert bpy.context.active_object == made["NE"]
    assert sorted(o.name for o in bpy.context.selected_objects) == sorted(o.name for o in made.values())
    reports = {name: json.loads(obj["facetensor_registration"]) for name, obj in made.items()}
    for name, obj in made.items():
        assert len(obj.data.vertices) == N_TEMPLATE
        assert np.allclose(np.array(obj.matrix_world), np.array(scene[name].matrix_world))
        assert reports[name]["surface_distance_mm_inliers"]["mean"] < 0.5
        assert snapshot()["object:" + name] == before[name]  # the scans are untouched
    assert reports["NE"]["subject"]["role"].startswith("neutral")
    scale = reports["NE"]["pose"]["scale"]
    for name in EXPRESSIONS:
        assert reports[name]["subject"]["role"].startswith("expression")
        assert reports[name]["pose"]["scale"] == pytest.approx(scale)
        assert any(c.startswith("colour:") for c in reports[name]["cues"]) == use_colour
        # where the expression's registration puts each material point, against where it truly went
        drift, motion, _ = mods.cons.simulated_drift_mm(local_vertices(made["NE"]), local_vertices(made[name]),
                                                        scans["NE"], scans[name])
        assert drift.mean() < 0.6 * motion.mean(), (name, drift.mean(), motion.mean())
        assert drift.mean() < 1.0, (name, drift.mean())


def expect_cancelled(message, **kwargs):
    before = snapshot()
    with pytest.raises(RuntimeError, match=message):  # an ERROR report: the operator returned CANCELLED
        bpy.ops.facetensor.register_subject(**kwargs)
    assert snapshot() == before


def test_one_scan_alone_is_refused(ft, scene):
    for name in EXPRESSIONS:
        scene[name].select_set(False)
    expect_cancelled("select at least two scan objects, got 1", units="cm")


def test_the_colour_cue_without_colours_is_refused(ft, scene):
    me = scene["surprise"].data
    me.attributes.remove(me.attributes["scan_colour"])
    expect_cancelled("surprise has no usable colour attribute", units="cm", use_colour=True)


def test_a_failure_part_way_removes_every_object_made(ft, mods, scene, monkeypatch):
    real = mods.registration._registered_object
    calls = []

    def fails_second(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise OSError("simulated failure on the second object")  # a user error: reported
        return real(*args, **kwargs)

    monkeypatch.setattr(mods.registration, "_registered_object", fails_second)
    expect_cancelled("simulated failure on the second object", units="cm")
    assert len(calls) == 2


def test_import_keeps_an_obj_texture_as_the_scan_colours(ft, mods, tmp_path):
    """A quad in two triangles, UV'd over a 2 x 2 texture (red, green / blue, mid-grey): the file's
    sRGB values are stored as Blender's scene-linear colours and read back as they were."""
    image = tmp_path / "skin.ppm"
    image.write_bytes(b"P6\n2 2\n255\n" + bytes([255, 0, 0, 0, 255, 0, 0, 0, 255, 128, 128, 128]))
    (tmp_path / "quad.mtl").write_text("newmtl skin\nmap_Kd skin.ppm\n")
    (tmp_path / "quad.obj").write_text(
        "mtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
        "vt 0.25 0.75\nvt 0.75 0.75\nvt 0.75 0.25\nvt 0.25 0.25\n"
        "usemtl skin\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    bpy.ops.wm.read_homefile(use_empty=True)
    assert bpy.ops.facetensor.import_face(filepath=str(tmp_path / "quad.obj")) == {"FINISHED"}
    me = bpy.context.active_object.data
    attr = me.attributes["scan_colour"]
    assert (attr.data_type, attr.domain) == ("FLOAT_COLOR", "POINT")
    rgba = np.empty(4 * len(me.vertices), np.float32)
    attr.data.foreach_get("color", rgba)
    rgb = rgba.reshape(-1, 4)[:, :3]
    # each vertex's texel (v = 1 is the image's top row): red, green, grey, blue; sRGB 128 is linear 0.216
    grey = ((128 / 255 + 0.055) / 1.055) ** 2.4
    assert np.allclose(rgb, [[1, 0, 0], [0, 1, 0], [grey] * 3, [0, 0, 1]], atol=1e-3), rgb
    got = mods.registration.scan_colours(bpy.context.active_object)
    assert np.allclose(got, [[1, 0, 0], [0, 1, 0], [128 / 255] * 3, [0, 0, 1]], atol=1e-4), got


def test_the_real_face_poses_person_through_the_operator(ft, mods, person):
    """REAL data (face-poses: one person, one topology, cm): neutral, smile and surprise as objects in
    metres, turned. The operator gives what ``register_subject`` gives on the same meshes, whatever the
    objects' transforms, and the same skin point lands within its expression's motion of where the
    data's own correspondence puts it (the docs' drift: smile 2.6 mm, surprise 4.3)."""
    from ..data_paths import shared_data
    cons = mods.cons
    root = shared_data()
    if not (root / cons.FACE_POSES).is_file():
        pytest.skip(f"face-poses not found under {root} (set FACETENSOR_DATA)")
    tmpl, _ = person
    names, V, F = cons.read_face_poses(str(root))
    chosen = [names.index(n) for n in ("reference", "smile", "surprise")]
    meshes = [cons.face_poses_mesh(V[k], F, names[k]) for k in chosen]
    bpy.ops.wm.read_homefile(use_empty=True)
    objs = []
    for i, m in enumerate(meshes):
        obj = ft.objects.mesh_to_object(m, f"fp_{names[chosen[i]]}", bpy.context.scene.collection, scale=0.01)
        obj.rotation_euler = (math.radians(90), 0, math.radians(15 * i))
        obj.select_set(True)
        objs.append(obj)
    bpy.context.view_layer.objects.active = objs[0]
    assert bpy.ops.facetensor.register_subject(units="cm") == {"FINISHED"}
    made = [bpy.data.objects[f"{o.name}_registered"] for o in objs]
    as_stored = [cons.face_poses_mesh(V[k].astype(np.float32).astype(np.float64), F, names[k]) for k in chosen]
    direct = mods.pipeline.register_subject(as_stored, tmpl, None, mods.pipeline.RegistrationOptions(units="cm"))
    for obj, r in zip(made, direct, strict=True):
        assert np.allclose(local_vertices(obj), r.vertices, atol=1e-4)  # float32 in Blender
    for k in (1, 2):
        drift, motion, _ = cons.carried_drift_mm(V[0], V[chosen[k]], local_vertices(made[0]),
                                                 local_vertices(made[k]), tmpl.triangles(), 0.1, 10.0)
        assert drift.mean() < motion.mean(), (names[chosen[k]], drift.mean(), motion.mean())
        assert drift.mean() < 5.0
