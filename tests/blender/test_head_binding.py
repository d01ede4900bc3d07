"""A user's head of another topology in real Blender: bound once to the template, then controls
of every family through the binding, in the object's own units and frame; saved and reloaded
with scripts off; transforms applied, unapplied or rotated give the same world motion; heads
that are not bound are refused. The head is SIMULATED (the ICT face re-tessellated, in mm)."""
import dataclasses
import importlib
import math

import bpy
import numpy as np
import pytest

from .helpers import addon_module, asm_model, draw_panel, evaluated, snapshot, tensor_model, two_class_model

N_FACE = 9409


@pytest.fixture(scope="module")
def mods(ft, lab):
    class M:
        binding = importlib.import_module(f"{ft.name}.blender.binding")
        stage = importlib.import_module(f"{ft.name}.synthesise.binding")
        landmarks = importlib.import_module(f"{ft.name}.blender.landmarks")
        pipeline = importlib.import_module(f"{ft.name}.registration")
        ict = importlib.import_module(f"{ft.name}.data.ict")
        tensor = importlib.import_module(f"{ft.name}.model.tensor")
        asm = importlib.import_module(f"{ft.name}.model.asm")
        head_binding = importlib.import_module("facetensor_lab.head_binding")
    return M


@pytest.fixture(scope="module")
def data(ft, mods, ict_path, tmp_path_factory):
    """The ICT model and face template (made the binding's default), a simulated head of another
    topology (mm) with its truth, and small models on the face area saved to files."""
    model = mods.ict.load_ict(ict_path)
    template = mods.pipeline.ict_template(model)
    mods.binding.templates.put("face", template)
    mesh, scan, factor = mods.head_binding.simulated_head(model, template, target_vertices=5000, seed=3)
    base = template.mesh.vertices
    folder = tmp_path_factory.mktemp("bound")
    paths = {"two_class": str(folder / "two_class.npz"), "tensor": str(folder / "tensor.npz"),
             "asm": str(folder / "asm.npz")}
    two_class_model(ft.two_class, base, np.random.default_rng(1)).save(paths["two_class"])
    tensor_model(mods.tensor, base, np.random.default_rng(2), subjects=3, levels=(1,)).save(paths["tensor"])
    asm_model(mods.asm, base, np.random.default_rng(3)).save(paths["asm"])
    yield model, template, mesh, scan, factor, paths
    mods.binding.templates.clear()


def head_object(ft, mesh, name="Head", scale=0.001, rotation=(math.radians(90), 0, math.radians(20)),  # noqa: B008  (immutable tuple)
                location=(0.3, -0.1, 0.2)):
    """The simulated head (mm) as an object in metres: scale 0.001, stood up and turned, moved."""
    obj = ft.objects.mesh_to_object(mesh, name, bpy.context.scene.collection, scale=scale)
    obj.rotation_euler = rotation
    obj.location = location
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = obj
    return obj


def world_motion(ft, obj, prop, value=1.0):
    """The world-space displacement of every vertex with ``prop`` at ``value`` (others at 0)."""
    M = np.array(obj.matrix_world)
    obj[prop] = 0.0
    obj.update_tag()
    bpy.context.view_layer.update()
    rest = evaluated(ft.objects, obj).astype(np.float64)
    obj[prop] = value
    obj.update_tag()
    bpy.context.view_layer.update()
    moved = evaluated(ft.objects, obj).astype(np.float64)
    obj[prop] = 0.0
    obj.update_tag()
    return (moved - rest) @ M[:3, :3].T


def true_world_motion(model, template, scan, factor, obj, shape):
    """The ICT shape on the same surface, posed as the simulator posed it, in world space (m)."""
    T = template.triangles()
    D = model.expression_delta(shape)[: template.n_vertices]
    local = np.einsum("vc,vcd->vd", scan.source_barycentric, D[T[scan.source_triangle]]) @ (
        scan.scale * scan.rotation * factor).T
    return local @ np.array(obj.matrix_world)[:3, :3].T


def test_bind_then_every_family_then_reload(ft, mods, data, tmp_path):
    model, template, mesh, scan, factor, paths = data
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = head_object(ft, mesh)
    uv_before = len(obj.data.uv_layers)
    panels = addon_module(ft, "blender.binding_panels")
    assert ("label", "Not bound yet") in [item[:2] for item in draw_panel(panels.FACETENSOR_PT_own_head, bpy.context)]
    assert bpy.ops.facetensor.bind_head(region="face") == {"FINISHED"}
    assert mods.binding.is_bound(obj)
    shown = draw_panel(panels.FACETENSOR_PT_own_head, bpy.context)
    assert ("label", "Bound: face template") in [item[:2] for item in shown]
    assert ("operator", "facetensor.add_model_controls") in [item[:2] for item in shown]
    assert obj["_facetensor_binding"]["n_vertices"] == mesh.n_vertices
    assert len(obj.data.uv_layers) == uv_before and obj.data.shape_keys is None  # nothing of the user's changed

    # ARKit: Apple's names, 0..1; jawOpen at 1 moves the head as the true shape does (mm)
    assert bpy.ops.facetensor.add_arkit_controls() == {"FINISHED"}
    keys = obj.data.shape_keys.key_blocks
    assert {"eyeBlinkLeft", "eyeBlinkRight", "jawOpen", "mouthSmileLeft", "browInnerUp"} <= set(keys.keys())
    ui = obj.id_properties_ui("facetensor_jawOpen").as_dict()
    assert (ui["min"], ui["max"]) == (0.0, 1.0)
    got = world_motion(ft, obj, "facetensor_jawOpen")
    want = true_world_motion(model, template, scan, factor, obj, "jawOpen")
    err_mm = np.linalg.norm(got - want, axis=1) * 1000
    assert np.abs(want).max() * 1000 > 5  # the jaw opens by centimetres
    assert err_mm.mean() < 0.5 and np.percentile(err_mm, 95) < 2.0

    # every model family through the binding (the plain add-controls path routes bound heads)
    _, made = ft.controls.add_controls_from_file(obj, paths["two_class"])
    assert [c.property_name for c in made] == ["facetensor_happiness"]
    # the tensor model's happiness takes over the two-class one's only with replace (another model file)
    with pytest.raises(ValueError, match="another model"):
        ft.controls.add_controls_from_file(obj, paths["tensor"], transitions="anger:fear")
    _, made = ft.controls.add_controls_from_file(obj, paths["tensor"], transitions="anger:fear", replace=True)
    assert "facetensor_surprise" in [c.property_name for c in made] and "facetensor_anger_to_fear" in [
        c.property_name for c in made]
    _, made = ft.controls.add_controls_from_file(obj, paths["asm"], asm_modes=2)
    assert len(made) == 2
    mods.landmarks.add_landmark_groups(obj, ("43",))
    assert len(mods.landmarks.group_indices(obj, "ft_landmarks_43")) == 43
    src = template.mesh.vertices
    smile = src + model.expression_delta("mouthSmile_L")[:N_FACE]
    control = mods.landmarks.add_landmark_transfer_control(obj, src, smile, name="smile", landmarks="43")
    assert control.property_name == "facetensor_smile"
    # sources as objects on the full head's topology (26,719 vertices) work too
    sources = [ft.objects.mesh_to_object(model.neutral.with_vertices(v), n, bpy.context.scene.collection)
               for v, n in [(model.neutral.vertices, "SrcNeutral"),
                            (model.neutral.vertices + model.expression_delta("mouthSmile_L"), "SrcSmile")]]
    again = mods.landmarks.add_landmark_transfer_control(obj, *sources, name="smile_objects", landmarks="43")
    bpy.context.view_layer.objects.active = obj
    np.testing.assert_allclose(world_motion(ft, obj, again.property_name), world_motion(ft, obj, "facetensor_smile"),
                               atol=1e-6)
    groups = ft.controls.controls_by_group(obj)
    assert len(groups["arkit"]) == 51 and groups["landmark"] == ["facetensor_smile", "facetensor_smile_objects"]
    for fc in obj.data.shape_keys.animation_data.drivers:
        assert fc.driver.type == "AVERAGE"

    happy_before = world_motion(ft, obj, "facetensor_happiness")
    assert np.abs(happy_before).max() > 0
    path = str(tmp_path / "bound.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
    obj = bpy.data.objects["Head"]
    assert mods.binding.is_bound(obj)
    np.testing.assert_allclose(world_motion(ft, obj, "facetensor_jawOpen"), got, atol=1e-6)
    np.testing.assert_allclose(world_motion(ft, obj, "facetensor_happiness"), happy_before, atol=1e-6)
    # later controls need no new registration: the stored binding is read back
    b = mods.binding.read_binding(obj)
    assert b.n_vertices == mesh.n_vertices and b.n_template == N_FACE


def test_transforms_give_the_same_world_motion(ft, mods, data):
    """Bound with scale 0.001 unapplied and rotated; the same head with its transform applied;
    and the first one after applying its transform: jawOpen at 1 moves the world alike."""
    model, template, mesh, scan, factor, _ = data
    bpy.ops.wm.read_homefile(use_empty=True)
    a = head_object(ft, mesh, "Unapplied")
    mods.binding.bind_object(a)
    ft.controls.add_arkit_controls(a, model, names=["jawOpen", "eyeBlinkLeft"])
    motion_a = world_motion(ft, a, "facetensor_jawOpen")

    M = np.array(a.matrix_world)
    applied = mesh.with_vertices(mesh.vertices @ M[:3, :3].T + M[:3, 3])  # metres, identity transform
    b = head_object(ft, applied, "Applied", scale=1.0, rotation=(0, 0, 0), location=(0, 0, 0))
    mods.binding.bind_object(b)
    ft.controls.add_arkit_controls(b, model, names=["jawOpen"])
    motion_b = world_motion(ft, b, "facetensor_jawOpen")
    size = np.abs(motion_a).max()
    assert size > 0.005
    assert np.abs(motion_b - motion_a).max() < 0.05 * size  # two registrations, the same motion

    # apply a's transform after binding: the binding follows (same world shape, new local frame)
    bpy.ops.object.select_all(action="DESELECT")
    a.select_set(True)
    bpy.context.view_layer.objects.active = a
    a.shape_key_clear()
    for p in [k for k in a.keys() if k.startswith("facetensor_") or k == "_facetensor_controls"]:
        del a[p]
    bpy.ops.object.transform_apply(location=True, rotation=True, scale=True)
    ft.controls.add_arkit_controls(a, model, names=["jawOpen"])
    np.testing.assert_allclose(world_motion(ft, a, "facetensor_jawOpen"), motion_a, atol=1e-6)

    # the mesh itself changed since binding: refused, not silently wrong
    a.shape_key_clear()
    a.data.vertices[0].co.x += 0.05
    with pytest.raises(Exception, match="changed since it was bound"):
        ft.controls.add_arkit_controls(a, model, names=["jawOpen"], replace=True)


def test_unbound_heads_of_another_topology_are_refused(ft, mods, data, tmp_path):
    model, template, mesh, scan, factor, paths = data
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = head_object(ft, mesh)
    n = mesh.n_vertices
    with pytest.raises(Exception, match=f"has {n} vertices, not the ICT template's topology.*Bind the head"):
        mods.landmarks.add_landmark_groups(obj)
    src = template.mesh.vertices
    with pytest.raises(Exception, match="Bind the head first"):
        mods.landmarks.add_landmark_transfer_control(obj, src, src + 0.1)
    with pytest.raises(Exception, match="bind the head first"):
        ft.controls.add_controls_from_file(obj, paths["two_class"])
    with pytest.raises(Exception, match="bind it first"):
        ft.controls.add_arkit_controls(obj, model)
    assert obj.data.shape_keys is None and not obj.vertex_groups and "_facetensor_controls" not in obj.keys()
    # the operators say so too, and cancel
    with pytest.raises(RuntimeError, match="Bind the head"):
        bpy.ops.facetensor.add_landmark_groups()


def test_arkit_on_the_ict_head_itself(ft, mods, data):
    """Unbound, on the ICT topology: the shapes as they are, keys named as Apple spells them."""
    model = data[0]
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = ft.objects.mesh_to_object(model.neutral, "ICT", bpy.context.scene.collection, scale=0.01)
    made = ft.controls.add_arkit_controls(obj, model, names=["jawOpen", "eyeBlinkLeft", "browInnerUp"])
    assert [c.shape_key_name for c in made] == ["jawOpen", "eyeBlinkLeft", "browInnerUp"]
    record = obj["_facetensor_controls"]["controls"]
    assert record["facetensor_eyeBlinkLeft"]["family"] == "arkit"
    assert record["facetensor_eyeBlinkLeft"]["shape_key"] == "eyeBlinkLeft"
    block = obj.data.shape_keys.key_blocks["browInnerUp"]
    co = np.empty(len(block.data) * 3, np.float32)
    block.data.foreach_get("co", co)
    want = model.neutral.vertices + model.expression_delta("browInnerUp_L") + model.expression_delta("browInnerUp_R")
    np.testing.assert_allclose(co.reshape(-1, 3), want, atol=1e-4)
    # removing one takes its own key (named as Apple spells it) and driver with it
    ft.controls.remove_control(obj, "eyeBlinkLeft")
    assert "eyeBlinkLeft" not in obj.data.shape_keys.key_blocks and "facetensor_eyeBlinkLeft" not in obj.keys()
    assert all(fc.driver.is_valid for fc in obj.data.shape_keys.animation_data.drivers)


def test_a_full_head_model_on_the_face_area_says_what_to_do(ft, mods, data, tmp_path):
    model = data[0]
    bpy.ops.wm.read_homefile(use_empty=True)
    face = ft.objects.mesh_to_object(model.neutral.crop_prefix(N_FACE), "Face", bpy.context.scene.collection)
    path = str(tmp_path / "full_head.npz")
    two_class_model(ft.two_class, model.neutral.vertices, np.random.default_rng(4), n_per=4).save(path)
    with pytest.raises(Exception, match="This mesh is the ICT face area and the model is for the full ICT head: "
                                         "train the model on this region"):
        ft.controls.add_controls_from_file(face, path)
    assert face.data.shape_keys is None


def binding_state(obj):
    """Everything a re-bind may touch: every ft_ attribute (type, domain, values), the binding
    and controls records, the facetensor properties, every shape key's positions and the drivers."""
    me = obj.data
    attributes = {}
    for a in me.attributes:
        if a.name.startswith("ft_"):
            field, width = ("vector", 3) if a.data_type == "FLOAT_VECTOR" else ("value", 1)
            values = np.empty(len(a.data) * width, np.float32 if a.data_type.startswith("FLOAT") else np.int32)
            a.data.foreach_get(field, values)
            attributes[a.name] = (a.data_type, a.domain, values)
    keys = {}
    for b in me.shape_keys.key_blocks:
        co = np.empty(len(b.data) * 3, np.float32)
        b.data.foreach_get("co", co)
        keys[b.name] = (co, b.relative_key.name, b.slider_min, b.slider_max)
    drivers = [(fc.data_path, fc.driver.type, [(v.name, v.targets[0].data_path) for v in fc.driver.variables])
               for fc in me.shape_keys.animation_data.drivers]
    return {"attributes": attributes, "binding": obj["_facetensor_binding"].to_dict(),
            "controls": obj["_facetensor_controls"].to_dict(), "keys": keys, "drivers": drivers,
            "properties": {k: obj[k] for k in obj.keys() if k.startswith("facetensor_")}}


def assert_same_state(before, after):
    assert after["attributes"].keys() == before["attributes"].keys()  # nothing staged is left behind
    for name, (kind, domain, values) in before["attributes"].items():
        assert after["attributes"][name][:2] == (kind, domain), name
        np.testing.assert_array_equal(after["attributes"][name][2], values, err_msg=name)
    assert after["keys"].keys() == before["keys"].keys()
    for name, (co, *rest) in before["keys"].items():
        np.testing.assert_array_equal(after["keys"][name][0], co, err_msg=name)
        assert after["keys"][name][1:] == tuple(rest), name
    for part in ("binding", "controls", "drivers", "properties"):
        assert after[part] == before[part], part


def test_a_failed_rebind_keeps_the_earlier_binding(ft, mods, data, tmp_path, monkeypatch):
    """Bad landmarks, a registration that raises or gives NaN, a failure or an interruption half
    way through writing: the earlier attributes, records and controls are exactly as they were."""
    model = data[0]
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = head_object(ft, data[2])
    mods.binding.bind_object(obj)
    ft.controls.add_arkit_controls(obj, model, names=["jawOpen"])
    obj["facetensor_jawOpen"] = 0.4
    before = binding_state(obj)
    assert len(before["attributes"]) == 7

    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n4 5 6\n")  # two points, not 68
    with pytest.raises(RuntimeError, match="binding Head failed.*bad.txt"):  # reported, cancelled
        bpy.ops.facetensor.bind_head(region="face", landmarks_path=str(bad))
    assert_same_state(before, binding_state(obj))

    def refuse(*args, **kwargs):
        raise mods.binding.InputError("the registration did not converge (forced by the test)")
    monkeypatch.setattr(mods.stage, "bind_head", refuse)
    with pytest.raises(RuntimeError, match="did not converge"):
        bpy.ops.facetensor.bind_head(region="face")
    assert_same_state(before, binding_state(obj))

    # no second registration: the stored binding, its weights halved so that a partial write shows
    stored = mods.binding.read_binding(obj)
    changed = dataclasses.replace(stored, weight=stored.weight * 0.5)
    nan = dataclasses.replace(stored, offset=np.where(np.arange(stored.n_vertices) == 7, np.nan, stored.offset))
    monkeypatch.setattr(mods.stage, "bind_head", lambda *a, **k: nan)
    with pytest.raises(RuntimeError, match="NaN or infinite"):
        bpy.ops.facetensor.bind_head(region="face")
    assert_same_state(before, binding_state(obj))

    monkeypatch.setattr(mods.stage, "bind_head", lambda *a, **k: changed)
    write = mods.binding._write_point_attribute
    for fail_at, error in ((1, RuntimeError), (4, RuntimeError), (7, KeyboardInterrupt)):
        calls = []

        def failing(*args, calls=calls, fail_at=fail_at, error=error):
            calls.append(args[1])
            if len(calls) == fail_at:
                raise error("forced by the test")
            return write(*args)
        monkeypatch.setattr(mods.binding, "_write_point_attribute", failing)
        with pytest.raises(error):
            mods.binding.bind_object(obj)
        assert len(calls) == fail_at
        assert_same_state(before, binding_state(obj))

    monkeypatch.setattr(mods.binding, "_write_point_attribute", write)

    # a failure part way through the swap of names (the 1st, 6th and 11th of 14 renames)
    rename = mods.binding._rename_attribute
    for fail_at in (1, 6, 11):
        calls = []

        def failing_rename(*args, calls=calls, fail_at=fail_at):
            calls.append(args[1:])
            if len(calls) == fail_at:
                raise RuntimeError("forced by the test")
            return rename(*args)
        monkeypatch.setattr(mods.binding, "_rename_attribute", failing_rename)
        with pytest.raises(RuntimeError, match="forced"):
            mods.binding.bind_object(obj)
        assert_same_state(before, binding_state(obj))
    fresh = head_object(ft, data[2])  # a first bind failing in the swap leaves no binding at all
    renamed = []

    def fail_third(*args):
        renamed.append(args[1:])
        if len(renamed) == 3:
            raise RuntimeError("forced by the test")
        return rename(*args)
    monkeypatch.setattr(mods.binding, "_rename_attribute", fail_third)
    with pytest.raises(RuntimeError, match="forced"):
        mods.binding.bind_object(fresh)
    assert not [a.name for a in fresh.data.attributes if a.name.startswith("ft_")]
    assert "_facetensor_binding" not in fresh.keys()
    monkeypatch.setattr(mods.binding, "_rename_attribute", rename)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.facetensor.bind_head(region="face") == {"FINISHED"}  # the same forced binding, whole
    after = binding_state(obj)
    assert after["attributes"].keys() == before["attributes"].keys()
    weight = before["attributes"]["ft_bind_weight"][2]
    np.testing.assert_allclose(after["attributes"]["ft_bind_weight"][2], weight * 0.5)
    assert after["keys"].keys() == before["keys"].keys()  # the controls are left to the user


def vertex_normals(mesh):
    V, T = mesh.vertices.astype(np.float64), mesh.triangles()
    face = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    n = np.zeros_like(V)
    for k in range(3):
        np.add.at(n, T[:, k], face)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_the_offset_is_in_object_units(ft, mods, data):
    """ft_bind_offset beside the positions it belongs to: every 7th vertex of the head (mm) lifted
    2 mm off the surface reads about 2 on the head in mm at scale 0.001 and about 0.002 on the same
    head with its scale applied (m); after applying the first one's transform the binding read
    back gives the offsets in the new units, while the attribute keeps those of binding time."""
    mesh = data[2]
    lifted = np.arange(mesh.n_vertices) % 7 == 0
    spiky = mesh.with_vertices(mesh.vertices + 2.0 * lifted[:, None] * vertex_normals(mesh))
    bpy.ops.wm.read_homefile(use_empty=True)
    mm = head_object(ft, spiky, "Millimetres")
    mods.binding.bind_object(mm)
    M = np.array(mm.matrix_world)
    m = head_object(ft, spiky.with_vertices(spiky.vertices @ M[:3, :3].T + M[:3, 3]), "Metres", scale=1.0,
                    rotation=(0, 0, 0), location=(0, 0, 0))
    mods.binding.bind_object(m)

    def attribute(obj):
        values = np.empty(len(obj.data.vertices), np.float32)
        obj.data.attributes["ft_bind_offset"].data.foreach_get("value", values)
        return values.astype(np.float64)

    in_mm, in_m = attribute(mm), attribute(m)
    moving = lifted & (mods.binding.read_binding(mm).weight > 0) & (mods.binding.read_binding(m).weight > 0)
    assert moving.sum() > 0.8 * lifted.sum()
    assert 1.0 < np.median(np.abs(in_mm[moving])) < 3.0  # millimetres, the object's units
    assert 0.001 < np.median(np.abs(in_m[moving])) < 0.003  # metres
    # the same world geometry, two registrations: the same distances, in each object's units (but
    # for the odd vertex whose triangle the two fits chose differently)
    apart = np.abs(in_mm[moving] * 0.001 - in_m[moving])
    assert np.median(apart) < 1e-6 and np.mean(apart < 5e-5) > 0.95
    assert mm["_facetensor_binding"]["version"] == 2

    bpy.ops.object.select_all(action="DESELECT")
    mm.select_set(True)
    bpy.context.view_layer.objects.active = mm
    bpy.ops.object.transform_apply(location=True, rotation=True, scale=True)
    np.testing.assert_array_equal(attribute(mm), in_mm)  # Blender leaves attributes as they are
    np.testing.assert_allclose(mods.binding.read_binding(mm).offset, in_mm * 0.001, rtol=1e-5, atol=1e-9)

    # a binding of record version 1 (offsets in world units) reads the same
    record = mm["_facetensor_binding"].to_dict()
    scale = abs(np.linalg.det(np.array(record["matrix_world"]).reshape(4, 4)[:3, :3])) ** (1 / 3)
    mm.data.attributes["ft_bind_offset"].data.foreach_set("value", (in_mm * scale).astype(np.float32))
    mm["_facetensor_binding"] = dict(record, version=1)
    np.testing.assert_allclose(mods.binding.read_binding(mm).offset, in_mm * 0.001, rtol=1e-5, atol=1e-9)


def test_offsets_to_object_units_under_a_non_uniform_scale(mods):
    """World distance d along a triangle's normal n is d / |A^T n| in the object's frame (A: its
    3x3, here a turn about z and then scales 1, 2, 4 along world x, y, z): 2 world units along z
    are half an object unit, along x two, along y one."""
    M = np.diag([1.0, 2.0, 4.0, 1.0])
    M[:3, :3] = M[:3, :3] @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # turned about z
    normals = np.array([[0.0, 0.0, 3.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])  # not unit
    got = mods.binding.object_offset(np.array([2.0, 2.0, -2.0, 2.0]), normals, M)
    # a degenerate triangle falls back to the mean scale (the cube root of 8)
    np.testing.assert_allclose(got, [0.5, 2.0, -1.0, 1.0])


def test_bind_head_reads_the_landmark_file_as_its_landmark_set(ft, mods, data, tmp_path):
    """Bind Head's Landmark Set: a 51-point file named ibug68 is refused naming the file, and
    nothing is bound."""
    _, _, mesh, _, _, _ = data
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = head_object(ft, mesh)
    inner = tmp_path / "inner51.csv"
    inner.write_text("\n".join(f"{x} {y} {z}" for x, y, z in mesh.vertices[:51]) + "\n")
    before = snapshot()
    with pytest.raises(RuntimeError, match="inner51.csv: has 51 landmarks, but landmark set ibug68"):
        bpy.ops.facetensor.bind_head(region="face", landmarks_path=str(inner), landmark_set="ibug68")
    assert snapshot() == before and mods.binding.RECORD not in obj.keys()
