"""A user's head of another topology in real Blender: bound once to the template, then controls
of every family through the binding, in the object's own units and frame; saved and reloaded
with scripts off; transforms applied, unapplied or rotated give the same world motion; heads
that are not bound are refused. The head is SIMULATED (the ICT face re-tessellated, in mm)."""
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
    assert ("operator", "facetensor.add_bound_controls") in [item[:2] for item in shown]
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
    mods.binding.add_arkit_controls(a, model, names=["jawOpen", "eyeBlinkLeft"])
    motion_a = world_motion(ft, a, "facetensor_jawOpen")

    M = np.array(a.matrix_world)
    applied = mesh.with_vertices(mesh.vertices @ M[:3, :3].T + M[:3, 3])  # metres, identity transform
    b = head_object(ft, applied, "Applied", scale=1.0, rotation=(0, 0, 0), location=(0, 0, 0))
    mods.binding.bind_object(b)
    mods.binding.add_arkit_controls(b, model, names=["jawOpen"])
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
    mods.binding.add_arkit_controls(a, model, names=["jawOpen"])
    np.testing.assert_allclose(world_motion(ft, a, "facetensor_jawOpen"), motion_a, atol=1e-6)

    # the mesh itself changed since binding: refused, not silently wrong
    a.shape_key_clear()
    a.data.vertices[0].co.x += 0.05
    with pytest.raises(Exception, match="changed since it was bound"):
        mods.binding.add_arkit_controls(a, model, names=["jawOpen"], replace=True)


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
        mods.binding.add_arkit_controls(obj, model)
    assert obj.data.shape_keys is None and not obj.vertex_groups and "_facetensor_controls" not in obj.keys()
    # the operators say so too, and cancel
    with pytest.raises(RuntimeError, match="Bind the head"):
        bpy.ops.facetensor.add_landmark_groups()


def test_arkit_on_the_ict_head_itself(ft, mods, data):
    """Unbound, on the ICT topology: the shapes as they are, keys named as Apple spells them."""
    model = data[0]
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = ft.objects.mesh_to_object(model.neutral, "ICT", bpy.context.scene.collection, scale=0.01)
    made = mods.binding.add_arkit_controls(obj, model, names=["jawOpen", "eyeBlinkLeft", "browInnerUp"])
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
    with pytest.raises(Exception, match="full heads and this is the face area: train the model on the face area"):
        ft.controls.add_controls_from_file(face, path)
    assert face.data.shape_keys is None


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
