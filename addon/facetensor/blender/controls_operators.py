"""Operators for the controls of any model kind (``controls.model_kinds``) and their management:
add them from a model file, reset, key and remove them, by family."""
from __future__ import annotations

import os
from itertools import combinations

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, IntProperty, StringProperty

from ..controls.families import FAMILIES, FAMILY_LABELS
from ..controls.model_kinds import label_of_kind, load_control_model, summary_of
from ..controls.specs import model_source
from ..errors import InputError
from ..model.model_file import peek_kind
from ..model.two_class import TwoClassModel
from .controls import add_controls_from_file, add_expression_control, key_controls, remove_controls, reset_controls
from .operator_base import OnMesh, PicksFile, active_mesh, busy, cancels_on_error
from .placement import through_binding


class FACETENSOR_OT_add_expression_control(OnMesh, PicksFile, bpy.types.Operator):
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
        if kind != TwoClassModel.kind:
            raise InputError(f"{self.filepath}: holds a {label_of_kind(kind)} model; "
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
    """What a model file holds, for the file browser (``controls.model_kinds.summary_of``: kind,
    vertex count, what it was learnt from, the options its kind reads, classes, neutral, levels,
    modes); ``{"error": text}`` if it cannot be read."""
    path = bpy.path.abspath(path) if path else ""
    if not path or not os.path.isfile(path):
        return {"error": "Pick a model file (.npz)"}
    stat = os.stat(path)
    cache_key = (path, stat.st_mtime_ns, stat.st_size)
    if cache_key not in _summaries:
        try:
            summary = summary_of(load_control_model(path))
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


def _draw_summary(box, summary: dict, obj) -> None:
    """What the picked file holds, and a warning when the active head can take none of it."""
    if "error" in summary:
        box.label(text=summary["error"], icon="INFO")
        return
    box.label(text=f"{summary['kind'].title()} model, {summary['vertex_count']:,} vertices")
    if "classes" in summary:
        box.label(text=", ".join(summary["classes"]))
    if "modes" in summary:
        box.label(text=f"{summary['modes']} shape modes")
    n = summary["vertex_count"]
    if obj is not None and len(obj.data.vertices) != n and not through_binding(obj, (n,)):
        box.label(text=f"{obj.name} has {len(obj.data.vertices):,} vertices", icon="ERROR")


def _draw_tensor_choices(op, box) -> None:
    """A tensor model's choices: its expressions and transitions as ticks, more as text, the style."""
    box.prop(op, "expressions")
    if op.expressions:
        column = box.column(align=True)
        for item in op.chosen_expressions:
            column.prop(item, "chosen", text=_choice_label(item.name))
    box.label(text="Transitions")
    column = box.column_flow(columns=2, align=True)  # 36 pairs for 9 expressions
    for item in op.chosen_transitions:
        column.prop(item, "chosen", text=_choice_label(item.name))
    box.prop(op, "transitions", text="More")
    box.prop(op, "transition_style", text="Style")


class FACETENSOR_OT_add_model_controls(OnMesh, PicksFile, bpy.types.Operator):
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
        fill_choices(self)
        summary = model_summary(self.filepath)
        _draw_summary(self.layout.box(), summary, active_mesh(context))
        options = summary.get("options", ())
        if "expressions" in options:
            _draw_tensor_choices(self, self.layout.box())
        if "asm_modes" in options:
            self.layout.prop(self, "asm_modes")
        if "name" in options:
            self.layout.prop(self, "control_name")
        self.layout.prop(self, "replace")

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
        counts = {f: sum(c.family == f for c in controls) for f in FAMILIES}
        what = ", ".join(f"{n} {FAMILY_LABELS[f]}" for f, n in counts.items() if n)
        self.report({"INFO"}, f"{len(controls)} controls ({what}) from {os.path.basename(self.filepath)}")
        return {"FINISHED"}


_FAMILY = StringProperty(name="Family", default="", options={"SKIP_SAVE"},
                         description=f"Only the controls of this family ({', '.join(FAMILIES)}); empty for all")


def _which(n: int, family: str) -> str:
    what = f"{family.replace('_', ' ')} control" if family else "control"
    return f"{n} {what}{'' if n == 1 else 's'}"


class FACETENSOR_OT_reset_controls(OnMesh, bpy.types.Operator):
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


class FACETENSOR_OT_key_controls(OnMesh, bpy.types.Operator):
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


class FACETENSOR_OT_remove_controls(OnMesh, bpy.types.Operator):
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



classes = (FACETENSOR_OT_add_expression_control, FACETENSOR_PG_choice, FACETENSOR_OT_add_model_controls,
           FACETENSOR_OT_reset_controls, FACETENSOR_OT_key_controls, FACETENSOR_OT_remove_controls)
