"""Operators: thin wrappers that check input, call the API, and report errors.

Every operator validates before it changes anything and the API rolls back
what it started, so a failed run leaves the scene as it was.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from itertools import combinations

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..controls.families import ASM_MODE, EXPRESSION, TRANSITION
from ..controls.specs import model_source
from ..io.mesh import describe_cleaning, read_mesh
from ..model import asm, load_model, tensor, two_class
from ..model.model_file import peek_kind
from ..model.two_class import TwoClassModel
from ..registration.colour import with_texture_colours
from . import registration
from .controls import add_controls_from_file, add_expression_control, key_controls, remove_controls, reset_controls
from .landmarks import add_landmark_groups, add_landmark_transfer_control
from .objects import cleaned_mesh_object, select_only
from .operator_base import PicksFile, cancels_on_error
from .registration import LANDMARK_SET_ITEMS

KIND_NAMES = {two_class.KIND: "two-class", tensor.KIND: "tensor", asm.KIND: "ASM"}


@contextmanager
def busy(context, text: str, total: int = 1):
    """Progress for a long step: the busy cursor (window_manager.progress_*) and ``text`` in
    the status bar, drawn before the step starts; both cleared after, whatever happens. Yields
    ``advance(done)`` for a step of ``total`` parts (the status bar then shows "done of total")."""
    wm = context.window_manager
    workspace = getattr(context, "workspace", None)
    wm.progress_begin(0, total)
    wm.progress_update(0)

    def show(status):
        if workspace is not None:
            workspace.status_text_set(status)
            if not bpy.app.background and context.window is not None:  # show it before the UI blocks
                bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=1)

    def advance(done: int) -> None:
        wm.progress_update(done)
        if done < total:
            show(f"{text} ({done} of {total} done)")

    show(text)
    try:
        yield advance
        wm.progress_update(total)
    finally:
        wm.progress_end()
        if workspace is not None:
            workspace.status_text_set(None)


class _OnFace:
    """Operators that work on the active mesh object."""

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH"



_AXES = [("X", "X", "Positive X axis"), ("Y", "Y", "Positive Y axis"), ("Z", "Z", "Positive Z axis"),
         ("-X", "-X", "Negative X axis"), ("-Y", "-Y", "Negative Y axis"), ("-Z", "-Z", "Negative Z axis")]


def axis_matrix(forward: str, up: str):
    """The rotation from a file whose front is ``forward`` and top is ``up`` into Blender's
    Z-up frame, the face looking to -Y (the front view), as Blender's own importers do it."""
    from bpy_extras.io_utils import axis_conversion
    if forward[-1] == up[-1]:
        raise ValueError(f"the forward axis ({forward}) and the up axis ({up}) must differ")
    return axis_conversion(from_forward=forward, from_up=up).to_4x4()


class FACETENSOR_OT_import_face(PicksFile, bpy.types.Operator):
    """Import a face mesh (vertex order and UVs kept, which the models need), standing upright; duplicate and degenerate faces and unused vertices are removed and reported"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.import_face"
    bl_label = "Import Face Mesh"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.obj;*.ply;*.off;*.stl;*.wrl", options={"HIDDEN"})
    scale: FloatProperty(name="Scale", default=0.01, min=1e-6,
                         description="Object scale: 0.01 shows a head in centimetres (ICT, the simulated set) "
                                     "at its real size in metres")
    forward_axis: EnumProperty(name="Forward", items=_AXES, default="-Z",
                               description="The file's axis that points into the screen in front view "
                                           "(-Z for a face looking along +Z, as ICT's)")
    up_axis: EnumProperty(name="Up", items=_AXES, default="Y",
                          description="The file's axis that points up (Y for ICT and most scanners)")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "scale")
        layout.prop(self, "forward_axis")
        layout.prop(self, "up_axis")

    @cancels_on_error
    def execute(self, context):
        from mathutils import Matrix
        rotation = axis_matrix(self.forward_axis, self.up_axis)
        mesh = read_mesh(self.filepath)
        mesh, colour_note = with_texture_colours(mesh)
        obj, removed = cleaned_mesh_object(mesh, os.path.splitext(os.path.basename(self.filepath))[0],
                                           context.collection, self.scale)
        # The vertices stay as in the file; the object's transform stands the head up.
        obj.matrix_world = rotation @ Matrix.Scale(self.scale, 4)
        select_only(context, obj)
        notes = [n for n in (describe_cleaning(removed), colour_note) if n]
        if notes:
            self.report({"WARNING"}, f"{obj.name}: {'; '.join(notes)} ({self.filepath})")
        return {"FINISHED"}


class FACETENSOR_OT_add_expression_control(_OnFace, PicksFile, bpy.types.Operator):
    """Add a shape key and a keyframable property, joined by a Python-free driver, for a two-class expression model"""
    bl_idname = "facetensor.add_expression_control"
    bl_label = "Add Expression Control"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH", description="A facetensor two-class model (.npz)")
    filter_glob: StringProperty(default="*.npz", options={"HIDDEN"})
    control_name: StringProperty(name="Name", default="",
                                 description="Control name (default: the model's target class)")
    replace: BoolProperty(name="Replace", default=False,
                          description="Overwrite a property or shape key of the same name that "
                                      "facetensor did not make")

    @cancels_on_error
    def execute(self, context):
        obj = context.active_object
        kind = peek_kind(self.filepath)
        if kind != two_class.KIND:
            raise ValueError(f"{self.filepath}: holds a {KIND_NAMES.get(kind, repr(kind))} model; "
                             f"this operator takes a two-class model, use "
                             f"{FACETENSOR_OT_add_model_controls.bl_label} (facetensor.add_model_controls)")
        model = TwoClassModel.load(self.filepath)
        control = add_expression_control(obj, model, self.control_name or None, self.replace,
                                         source=model_source(model, self.filepath))
        self.report({"INFO"}, f"{control.property_name} drives {control.shape_key_name}, "
                              f"range [{control.range[0]:.3g}, {control.range[1]:.3g}]")
        return {"FINISHED"}


_summaries: dict = {}  # model file -> what it holds, read once per file version


def model_summary(path: str) -> dict:
    """What a model file holds, for the file browser: kind, classes, neutral, levels,
    vertex count, modes, what it was learnt from; ``{"error": text}`` if it cannot be read."""
    path = bpy.path.abspath(path) if path else ""
    if not path or not os.path.isfile(path):
        return {"error": "Pick a model file (.npz)"}
    stat = os.stat(path)
    cache_key = (path, stat.st_mtime_ns, stat.st_size)
    if cache_key not in _summaries:
        try:
            model = load_model(path)
            summary = {"kind": KIND_NAMES.get(peek_kind(path), "?"), "vertex_count": int(model.vertex_count),
                       "learnt_from": getattr(model, "source", "") or ""}
            if isinstance(model, tensor.TensorModel):
                summary.update(classes=list(model.classes), neutral=model.neutral, levels=list(model.levels))
            elif isinstance(model, two_class.TwoClassModel):
                summary.update(classes=list(model.classes))
            elif isinstance(model, asm.ShapeModel):
                summary.update(modes=int(model.modes.shape[0]))
        except (OSError, ValueError) as e:
            summary = {"error": str(e)}
        _summaries.clear()  # one file at a time is all the browser shows
        _summaries[cache_key] = summary
    return _summaries[cache_key]


def _expressions_of(summary: dict) -> list[str]:
    return [c for c in summary.get("classes", []) if c != summary.get("neutral")] if "neutral" in summary else []


def _pairs_of(summary: dict) -> list[str]:
    """Every transition of a tensor model, "from:to", each pair from the earlier class to the later."""
    return [f"{a}:{b}" for a, b in combinations(_expressions_of(summary), 2)]


def _choice_label(name: str) -> str:
    return " \u2192 ".join(part.title() for part in name.split(":"))


def _in_order(names: list[str], order: list[str]) -> list[str]:
    """``names`` in the model's ``order``; names it does not have last (the API says what is wrong)."""
    return sorted(dict.fromkeys(names), key=lambda n: order.index(n) if n in order else len(order))


class FACETENSOR_PG_choice(bpy.types.PropertyGroup):
    """One of a model's expressions ("fear") or transitions ("anger:fear") in Add Controls, by
    ``name``, ticked or not; a list of these has no cap on its length (an enum flag holds 32 at
    most). From a script: ``chosen_transitions=[{"name": "anger:fear", "chosen": True}]``."""
    chosen: BoolProperty(name="Chosen", default=False, description="Add this slider")


def fill_choices(op) -> bool:
    """Fill ``op``'s expression and transition lists from its model file, every entry unticked,
    once per file (the lists stay as the user ticked them until another file is picked). Returns
    whether anything changed. A file that is not a tensor model leaves both lists empty."""
    path = bpy.path.abspath(op.filepath) if op.filepath else ""
    if op.choices_from == path:
        return False
    summary = model_summary(op.filepath)
    for collection, names in ((op.chosen_expressions, _expressions_of(summary)),
                              (op.chosen_transitions, _pairs_of(summary))):
        collection.clear()
        for name in names:
            item = collection.add()
            item.name, item.chosen = name, False
    op.choices_from = path
    return True


class FACETENSOR_OT_add_model_controls(_OnFace, PicksFile, bpy.types.Operator):
    """Add a model's sliders to the active head: an expression (two-class model), the expressions and chosen transitions (tensor model), or face-shape sliders (ASM)"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.add_model_controls"
    bl_label = "Add Controls from Model"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH", description="A facetensor model file (.npz): two-class, "
                                                              "tensor or ASM; the kind is read from the file")
    filter_glob: StringProperty(default="*.npz", options={"HIDDEN"})
    expressions: BoolProperty(name="Expressions", default=True,
                              description="A slider per expression: 0 neutral, 1 the full expression")
    chosen_expressions: CollectionProperty(type=FACETENSOR_PG_choice, name="Only", options={"SKIP_SAVE"},
                                           description="Only these expressions (none ticked: all of them)")
    transitions: StringProperty(name="Transitions", default="",
                                description="More transitions as text: 'all', or from:to pairs such as "
                                            "'surprise:sadness, anger:fear'")
    chosen_transitions: CollectionProperty(type=FACETENSOR_PG_choice, name="Transitions", options={"SKIP_SAVE"},
                                           description="Sliders that turn one expression into another")
    choices_from: StringProperty(options={"HIDDEN", "SKIP_SAVE"},
                                 description="The model file the two lists were filled from")
    transition_style: EnumProperty(
        name="Transition Style", default="direction",
        items=[("direction", "Walk", "Along the direction that best tells the two apart, added on top of "
                                     "the 'from' expression"),
               ("blend", "Blend", "From the 'from' expression to the 'to' one: with 'from' at 1, the "
                                  "transition at 1 is exactly 'to' at 1")],
        description="What a transition slider does")
    asm_modes: IntProperty(name="Shape Sliders", default=0, min=0,
                           description="ASM model: sliders for the largest face-shape variations (0 for all)")
    control_name: StringProperty(name="Name", default="",
                                 description="Two-class model: the slider's name (default: the expression); "
                                             "ASM: the start of its sliders' names (default: asm)")
    replace: BoolProperty(name="Replace", default=False,
                          description="Take over sliders or shape keys of the same names that facetensor did "
                                      "not make, or made from another model")

    def invoke(self, context, event):
        fill_choices(self)
        return super().invoke(context, event)

    def check(self, context):
        """The file browser calls this when the picked file changes: its lists follow the file."""
        return fill_choices(self)

    def draw(self, context):
        layout = self.layout
        fill_choices(self)
        summary = model_summary(self.filepath)
        box = layout.box()
        if "error" in summary:
            box.label(text=summary["error"], icon="INFO")
        else:
            box.label(text=f"{summary['kind'].title()} model, {summary['vertex_count']:,} vertices")
            if "classes" in summary:
                box.label(text=", ".join(summary["classes"]))
            if "modes" in summary:
                box.label(text=f"{summary['modes']} shape modes")
            obj = context.active_object
            if obj is not None and obj.type == "MESH" and len(obj.data.vertices) != summary["vertex_count"]:
                box.label(text=f"{obj.name} has {len(obj.data.vertices):,} vertices", icon="ERROR")
        if "neutral" in summary:
            box = layout.box()
            box.prop(self, "expressions")
            if self.expressions:
                column = box.column(align=True)
                for item in self.chosen_expressions:
                    column.prop(item, "chosen", text=_choice_label(item.name))
            box.label(text="Transitions")
            column = box.column_flow(columns=2, align=True)  # 36 pairs for 9 expressions
            for item in self.chosen_transitions:
                column.prop(item, "chosen", text=_choice_label(item.name))
            box.prop(self, "transitions", text="More")
            box.prop(self, "transition_style", text="Style")
        if summary.get("kind") == "ASM":
            layout.prop(self, "asm_modes")
        if summary.get("kind") in ("two-class", "ASM"):
            layout.prop(self, "control_name")
        layout.prop(self, "replace")

    def _choices(self):
        """(expressions, transitions) for the API, from the ticks (in the model's order) and the text."""
        summary = model_summary(self.filepath)
        ticked_expressions = _in_order([c.name for c in self.chosen_expressions if c.chosen],
                                       _expressions_of(summary))
        expressions = ticked_expressions if self.expressions and ticked_expressions else self.expressions
        ticked_transitions = _in_order([c.name for c in self.chosen_transitions if c.chosen], _pairs_of(summary))
        text = self.transitions.strip()
        if text.lower() == "all" or not ticked_transitions:
            return expressions, text
        return expressions, ", ".join(ticked_transitions + ([text] if text else []))

    @cancels_on_error
    def execute(self, context):
        obj = context.active_object
        expressions, transitions = self._choices()
        with busy(context, f"Adding controls from {os.path.basename(self.filepath)}..."):
            model, controls = add_controls_from_file(
                obj, self.filepath, name=self.control_name or None, expressions=expressions,
                transitions=transitions, transition_style=self.transition_style,
                asm_modes=self.asm_modes or None, replace=self.replace)
        counts = {g: sum(c.group == g for c in controls) for g in (EXPRESSION, TRANSITION, ASM_MODE)}
        what = ", ".join(f"{n} {label}" for n, label in
                         zip(counts.values(), ("expressions", "transitions", "ASM modes"), strict=True) if n)
        self.report({"INFO"}, f"{len(controls)} controls ({what}) from {os.path.basename(self.filepath)}")
        return {"FINISHED"}


_FAMILY = StringProperty(name="Family", default="", options={"SKIP_SAVE"},
                         description="Only the controls of this family (expression, transition, asm_mode, "
                                     "landmark); empty for all")


def _which(n: int, family: str) -> str:
    what = f"{family.replace('_', ' ')} control" if family else "control"
    return f"{n} {what}{'' if n == 1 else 's'}"


class FACETENSOR_OT_reset_controls(_OnFace, bpy.types.Operator):
    """Set the face's controls back to 0, its rest shape"""
    bl_idname = "facetensor.reset_controls"
    bl_label = "Reset All"
    bl_options = {"REGISTER", "UNDO"}

    family: _FAMILY

    @cancels_on_error
    def execute(self, context):
        props = reset_controls(context.active_object, self.family or None)
        self.report({"INFO"}, f"reset {_which(len(props), self.family)}")
        return {"FINISHED"}


class FACETENSOR_OT_key_controls(_OnFace, bpy.types.Operator):
    """Insert a keyframe on every control of the face at the current frame"""
    bl_idname = "facetensor.key_controls"
    bl_label = "Key All"
    bl_options = {"REGISTER", "UNDO"}

    family: _FAMILY

    @cancels_on_error
    def execute(self, context):
        props = key_controls(context.active_object, context.scene.frame_current, self.family or None)
        self.report({"INFO"}, f"keyed {_which(len(props), self.family)} at frame {context.scene.frame_current}")
        return {"FINISHED"}


class FACETENSOR_OT_remove_controls(_OnFace, bpy.types.Operator):
    """Remove a control (its slider, shape key and keyframes), or every control of a family"""
    bl_idname = "facetensor.remove_controls"
    bl_label = "Remove Controls"
    bl_options = {"REGISTER", "UNDO"}

    family: _FAMILY
    control: StringProperty(name="Control", default="", options={"SKIP_SAVE"},
                            description="The control to remove (e.g. facetensor_happiness); empty for "
                                        "the whole family")

    @cancels_on_error
    def execute(self, context):
        obj = context.active_object
        props = remove_controls(obj, self.family or None, [self.control] if self.control else None)
        self.report({"INFO"}, f"removed {', '.join(props) if len(props) < 4 else _which(len(props), self.family)}"
                    if props else "no controls to remove")
        return {"FINISHED"}


class FACETENSOR_OT_add_landmark_groups(_OnFace, bpy.types.Operator):
    """Show the 33- and 43-landmark sets on the active face as vertex groups (ft_landmarks_33, ft_landmarks_43) to see and edit; existing groups are kept"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.add_landmark_groups"
    bl_label = "Show Landmark Sets"
    bl_options = {"REGISTER", "UNDO"}

    @cancels_on_error
    def execute(self, context):
        made = add_landmark_groups(context.active_object)
        self.report({"INFO"}, f"added {', '.join(made)}" if made else "the landmark groups were there already")
        return {"FINISHED"}


class FACETENSOR_OT_add_landmark_transfer(_OnFace, bpy.types.Operator):
    """Move a source's neutral-to-expression change onto the active face through landmarks (thin-plate spline), as a shape key driven by an intensity property"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.add_landmark_transfer"
    bl_label = "Add Landmark Transfer"
    bl_options = {"REGISTER", "UNDO"}

    source_neutral: StringProperty(name="Source Neutral", description="Object: the source's neutral face")
    source_expression: StringProperty(name="Source Expression", description="Object: the source's expression")
    source_neutral_path: StringProperty(name="Neutral File", subtype="FILE_PATH",
                                        description="Or a mesh file (e.g. a data-set entry) for the neutral")
    source_expression_path: StringProperty(name="Expression File", subtype="FILE_PATH",
                                           description="Or a mesh file for the expression")
    control_name: StringProperty(name="Name", default="transfer", description="The control's name")
    landmarks: EnumProperty(name="Landmarks", default="43",
                            items=[("33", "33 landmarks", "Set 1 of the paper"),
                                   ("43", "43 landmarks", "Set 2: set 1 and more around mouth and cheeks")],
                            description="The set; the face's vertex group ft_landmarks_<set> wins if present")
    rim_anchors: BoolProperty(name="Rim Anchors", default=False,
                              description="Hold the rim of the face still (not in the paper; less distortion)")
    max_intensity: FloatProperty(name="Max Intensity", default=2.0, min=1.0, max=10.0,
                                 description="Upper bound of the control; above 1 exaggerates (caricature)")
    replace: BoolProperty(name="Replace", default=False,
                          description="Overwrite a property or shape key of the same name that facetensor "
                                      "did not make")


    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.prop_search(self, "source_neutral", context.scene, "objects")
        layout.prop_search(self, "source_expression", context.scene, "objects")
        layout.prop(self, "source_neutral_path")
        layout.prop(self, "source_expression_path")
        for name in ("control_name", "landmarks", "rim_anchors", "max_intensity", "replace"):
            layout.prop(self, name)

    def _source(self, object_name: str, path: str, what: str):
        if path:
            return bpy.path.abspath(path)  # read, and recorded with its sha256, by the transfer
        obj = bpy.data.objects.get(object_name)
        if obj is None or obj.type != "MESH":
            raise ValueError(f"the {what} must be a mesh object or a mesh file; got {object_name!r}")
        return obj

    @cancels_on_error
    def execute(self, context):
        neutral = self._source(self.source_neutral, self.source_neutral_path, "source neutral")
        expression = self._source(self.source_expression, self.source_expression_path, "source expression")
        control = add_landmark_transfer_control(
            context.active_object, neutral, expression, self.control_name, self.landmarks,
            anchors="rim" if self.rim_anchors else None, max_intensity=self.max_intensity,
            replace=self.replace)
        self.report({"INFO"}, f"{control.property_name} drives {control.shape_key_name}")
        return {"FINISHED"}


_SCAN_UNITS = [("AUTO", "Auto", "Detect the scan's length unit from its size"),
               ("mm", "Millimetres", "The scan's coordinates are millimetres"),
               ("cm", "Centimetres", "The scan's coordinates are centimetres"),
               ("m", "Metres", "The scan's coordinates are metres")]


class FACETENSOR_OT_register_scan(bpy.types.Operator):
    """Fit the face template to the active scan (rigid, model and non-rigid ICP) as a new object on the template's topology, with its residuals as attributes"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.register_scan"
    bl_label = "Register Template to Scan"
    bl_options = {"REGISTER", "UNDO"}

    landmarks_path: StringProperty(name="Landmarks", subtype="FILE_PATH", default="",
                                   description="Optional: the 68 iBUG landmarks (or the 51 inner ones) on the "
                                               "scan (.ljson, or CSV/text/JSON of x y z or scan vertex "
                                               "indices), in the scan "
                                               "object's local coordinates; empty to register without")
    landmark_set: EnumProperty(name="Landmark Set", default="auto", items=LANDMARK_SET_ITEMS,
                               description="The points in the landmark file")
    units: EnumProperty(name="Units", default="AUTO", items=_SCAN_UNITS,
                        description="The length unit of the scan object's local coordinates")
    result_name: StringProperty(name="Name", default="",
                                description="The new object's name (default: <scan>_registered)")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        for name in ("landmarks_path", "landmark_set", "units", "result_name"):
            self.layout.prop(self, name)

    @cancels_on_error
    def execute(self, context):
        scan = context.active_object
        # Check everything before changing anything.
        mesh = registration.scan_mesh(scan, context.evaluated_depsgraph_get())
        path = bpy.path.abspath(self.landmarks_path) if self.landmarks_path else ""
        if path:
            registration.read_scan_landmarks(path, mesh.vertices, self.landmark_set)
        try:
            with busy(context, f"Registering the template to {scan.name} (a few seconds)..."):
                obj = registration.register_scan_object(scan, path or None,
                                                        None if self.units == "AUTO" else self.units,
                                                        name=self.result_name or None,
                                                        landmark_set=self.landmark_set)
        except Exception as e:  # the API removed whatever it had made
            self.report({"ERROR"}, f"registration of {scan.name} failed: {e}")
            return {"CANCELLED"}
        select_only(context, obj)
        rep = registration.short_report_of(obj)
        lm = rep.get("landmark_error_mm", {}).get("mean")
        sd = rep.get("surface_distance_mm_inliers", {}).get("mean")
        parts = [f"surface distance {sd:.3g} mm (mean, inliers)" if sd is not None else "",
                 f"landmark error {lm:.3g} mm (mean)" if lm is not None else "",
                 f"units {rep.get('units', {}).get('name')}", f"{rep.get('seconds')} s"]
        self.report({"INFO"}, f"{obj.name}: " + ", ".join(p for p in parts if p))
        return {"FINISHED"}


class FACETENSOR_OT_register_subject(bpy.types.Operator):
    """Register one person's scans alike: the active scan is their neutral (it fixes their face and size), the other selected scans are their expressions; a new object on the template's topology for each"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.register_subject"
    bl_label = "Register a Person's Scans"
    bl_options = {"REGISTER", "UNDO"}

    units: EnumProperty(name="Units", default="AUTO", items=_SCAN_UNITS,
                        description="The length unit of the scan objects' local coordinates (one for all)")
    use_colour: BoolProperty(name="Use Scan Colours", default=False,
                             description="Match the skin's colour as well as its shape between the neutral "
                                         "and each expression (every scan needs colours: Import Face Mesh "
                                         "keeps a file's vertex colours or an OBJ's texture as 'scan_colour')")
    colour_weight: FloatProperty(name="Colour Weight", default=1.0, min=0.01, max=10.0,
                                 description="How much a colour difference counts against a distance, in "
                                             "centimetres per unit of colour (1: a full colour step weighs "
                                             "as 1 cm)")

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH"

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        scans = _person_scans(context)
        self.layout.label(text=f"Neutral: {context.active_object.name}; {len(scans) - 1} more selected")
        for name in ("units", "use_colour"):
            self.layout.prop(self, name)
        row = self.layout.row()
        row.enabled = self.use_colour
        row.prop(self, "colour_weight")

    def execute(self, context):
        neutral = context.active_object
        scans = _person_scans(context)
        units = None if self.units == "AUTO" else self.units
        weight = self.colour_weight if self.use_colour else 0.0
        try:
            with busy(context, f"Registering {len(scans)} scans of one person", total=len(scans)) as advance:
                made = registration.register_subject_objects(scans, neutral, units, colour_weight=weight,
                                                             progress=lambda done, total: advance(done))
        except Exception as e:  # bad input is refused before anything is made; a failure removes what was
            self.report({"ERROR"}, f"{self.bl_label} (neutral {neutral.name}): {e}")
            return {"CANCELLED"}
        for obj in context.view_layer.objects.selected:
            obj.select_set(False)
        for obj in made:
            obj.select_set(True)
        context.view_layer.objects.active = made[scans.index(neutral)]
        reports = [registration.short_report_of(o) for o in made]
        sd = [r.get("surface_distance_mm_inliers", {}).get("mean") for r in reports]
        sd = [v for v in sd if v is not None]
        scale = reports[0].get("pose", {}).get("scale")
        self.report({"INFO"}, f"{len(made)} scans registered as one person"
                              + (f", scale {scale:.4g} held" if scale is not None else "")
                              + (f", surface distance {min(sd):.3g}-{max(sd):.3g} mm (mean, inliers)" if sd else "")
                              + (", colour cue on" if weight > 0 else ""))
        return {"FINISHED"}


def _person_scans(context) -> list:
    """The selected mesh objects and the active one (the neutral), by name."""
    chosen = {o.name: o for o in context.selected_objects if o.type == "MESH"}
    if context.active_object is not None and context.active_object.type == "MESH":
        chosen[context.active_object.name] = context.active_object
    return [chosen[n] for n in sorted(chosen)]


classes = (FACETENSOR_OT_import_face, FACETENSOR_OT_add_expression_control, FACETENSOR_PG_choice,
           FACETENSOR_OT_add_model_controls,
           FACETENSOR_OT_reset_controls, FACETENSOR_OT_key_controls, FACETENSOR_OT_remove_controls,
           FACETENSOR_OT_add_landmark_groups, FACETENSOR_OT_add_landmark_transfer, FACETENSOR_OT_register_scan,
           FACETENSOR_OT_register_subject)
