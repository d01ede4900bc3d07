"""Scene snapshots and small models for the Blender tests."""
import hashlib

import bpy
import numpy as np


def _digest(array) -> str:
    return hashlib.sha1(np.ascontiguousarray(array).tobytes()).hexdigest()


def _coords(collection, n) -> np.ndarray:
    co = np.empty(n * 3, np.float32)
    collection.foreach_get("co", co)
    return co


def _plain(value):
    return value.to_dict() if hasattr(value, "to_dict") else (
        list(value) if hasattr(value, "__len__") and not isinstance(value, str) else value)


def _drivers(anim):
    if not anim:
        return []
    return sorted(
        (fc.data_path, fc.driver.type, fc.driver.expression if fc.driver.type == "SCRIPTED" else "",
         tuple((v.name, v.type, tuple((t.id.name if t.id else None, t.data_path) for t in v.targets))
               for v in fc.driver.variables))
        for fc in anim.drivers)


def snapshot(frames=(1, 10, 20)):
    """Everything a user could lose: objects, meshes, shape keys, drivers, properties,
    their UI ranges, and animated values at a few frames."""
    scene = bpy.context.scene
    for o in bpy.data.objects:  # driven values as the user would see them now
        o.update_tag()
    bpy.context.view_layer.update()
    state = {"objects": sorted(o.name for o in bpy.data.objects),
             "meshes": sorted(m.name for m in bpy.data.meshes),
             "keys": sorted(k.name for k in bpy.data.shape_keys)}
    for o in bpy.data.objects:
        entry = {"props": {k: _plain(o[k]) for k in o.keys()}, "drivers": _drivers(o.animation_data)}
        for k in o.keys():
            try:
                entry["ui_" + k] = o.id_properties_ui(k).as_dict()
            except TypeError:
                pass
        if o.type == "MESH":
            me = o.data
            n = len(me.vertices)
            entry["co"] = _digest(_coords(me.vertices, n))
            if me.shape_keys:
                entry["blocks"] = [(b.name, round(b.value, 6), b.slider_min, b.slider_max, b.mute,
                                    b.relative_key.name, _digest(_coords(b.data, n)))
                                   for b in me.shape_keys.key_blocks]
                entry["key_drivers"] = _drivers(me.shape_keys.animation_data)
        state["object:" + o.name] = entry
    current = scene.frame_current
    for f in frames:
        scene.frame_set(f)
        state[f"frame{f}"] = {o.name: {k: _plain(o[k]) for k in o.keys()} for o in bpy.data.objects}
    scene.frame_set(current)
    return state


def two_class_model(two_class, base, rng, n_per=10, shift=None, noise=0.02):
    """A neutral->happiness model on ``base``'s topology from noisy copies of it."""
    base = np.asarray(base, np.float64)
    shift = rng.normal(size=base.shape) * 0.3 if shift is None else shift
    neutral = base + noise * rng.normal(size=(n_per,) + base.shape)
    happy = base + shift + noise * rng.normal(size=(n_per,) + base.shape)
    faces = np.concatenate([neutral, happy]).astype(np.float32)
    return two_class.fit_two_class(faces, ["neutral"] * n_per + ["happiness"] * n_per,
                                   ("neutral", "happiness"), source="test")


def evaluated(objects_module, obj):
    return objects_module.evaluated_coordinates(obj, bpy.context.evaluated_depsgraph_get())


def addon_module(ft, sub: str):
    """A module of the installed add-on, e.g. ``addon_module(ft, "model.tensor")``."""
    import importlib
    return importlib.import_module(f"{ft.name}.{sub}")


EXPRESSIONS = ("anger", "disgust", "fear", "happiness", "sadness", "surprise")


def expression_faces(base, rng, subjects=5, levels=(1, 2), identity=0.2, offsets=None, noise=0.02,
                     expressions=EXPRESSIONS):
    """Faces on ``base``'s topology for a tensor model: base + subject identity offset
    + level/L * the class's expression offset (scaled a little per subject) + noise.
    Returns (faces float32 (N, n, 3), subjects, expressions, levels) with the neutral as "neutral"."""
    base = np.asarray(base, np.float64)
    if offsets is None:
        offsets = {e: rng.normal(size=base.shape) * 0.5 for e in expressions}
    faces, subj, expr, lev = [], [], [], []
    for s in range(subjects):
        ident = identity * rng.normal(size=base.shape)
        style = 1.0 + 0.1 * rng.normal()
        faces.append(base + ident + noise * rng.normal(size=base.shape))
        subj.append(f"S{s}"), expr.append("neutral"), lev.append(0)
        for e in expressions:
            for l in levels:
                faces.append(base + ident + style * l / max(levels) * offsets[e]
                             + noise * rng.normal(size=base.shape))
                subj.append(f"S{s}"), expr.append(e), lev.append(l)
    return np.array(faces, np.float32), subj, expr, lev


def tensor_model(tensor, base, rng, **kwargs):
    """A TensorModel (neutral + six expressions, two levels) fitted on ``base``'s topology."""
    faces, subj, expr, lev = expression_faces(base, rng, **kwargs)
    return tensor.fit_tensor(faces, subj, expr, lev, neutral="neutral", source="test faces")


def asm_model(asm, base, rng, n_faces=16, scales=(1.0, 0.5, 0.25), noise=0.01):
    """A ShapeModel fitted on ``base``'s topology from faces varying along a few random modes."""
    base = np.asarray(base, np.float64)
    modes = rng.normal(size=(len(scales),) + base.shape)
    coeff = rng.normal(size=(n_faces, len(scales))) * np.array(scales)
    faces = base + np.tensordot(coeff, modes, axes=1) + noise * rng.normal(size=(n_faces,) + base.shape)
    return asm.fit_asm(faces.astype(np.float32), energy=0.95, source="test faces")


def driver_report(id_data):
    """(data_path, type, is_simple_expression, use_self, is_valid) for every driver of an ID."""
    anim = id_data.animation_data if id_data is not None else None
    return [(fc.data_path, fc.driver.type, fc.driver.is_simple_expression, fc.driver.use_self,
             fc.driver.is_valid) for fc in (anim.drivers if anim else [])]


class RecordingLayout:
    """Stands in for a panel's ``layout``: records what ``draw`` puts in it."""

    def __init__(self, log=None):
        self.log = [] if log is None else log

    def _child(self, *args, **kwargs):
        return RecordingLayout(self.log)

    column = row = box = split = column_flow = grid_flow = _child

    def label(self, text="", **kwargs):
        self.log.append(("label", text))

    def operator(self, idname, text=None, **kwargs):
        self.log.append(("operator", idname))
        log = self.log

        class Options:  # what the panel sets on the button, e.g. the family it acts on
            def __setattr__(self, name, value):
                log.append(("option", idname, name, value))
        return Options()

    def prop(self, data, path, text=None, **kwargs):
        self.log.append(("prop", path, text))

    def separator(self, **kwargs):
        pass


def draw_panel(panel_class, context):
    """What ``panel_class`` shows in ``context``: None if its poll hides it, else the recorded items."""
    if hasattr(panel_class, "poll") and not panel_class.poll(context):
        return None
    stub = type("PanelStub", (), {})()
    for name in dir(panel_class):  # the class's own settings (e.g. which group it lists)
        if not name.startswith("_") and not callable(getattr(panel_class, name, None)):
            try:
                setattr(stub, name, getattr(panel_class, name))
            except AttributeError:
                pass
    stub.layout = RecordingLayout()
    panel_class.draw(stub, context)
    return stub.layout.log
