"""Operators for a user's own head: bind it (``blender/binding.py``), and add the ARKit shapes.
Any model's controls then go on through its binding with Add Controls from Model
(``blender/controls_operators.py``), which routes bound heads (``blender/placement.py``). Each
checks first and changes nothing on failure."""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from ..registration import RegistrationOptions
from . import binding
from .controls import add_arkit_controls
from .operator_base import OnMesh, busy, cancels_on_error, chosen_unit, unit_items
from .registration import LANDMARK_SET_ITEMS

UNIT_ITEMS = unit_items("World-space coordinates", "Detect the length unit of the head in world space from its size")


class FACETENSOR_OT_bind_head(OnMesh, bpy.types.Operator):
    """Fit the face template to the active head (any topology, units and transform) and store a binding on it, so that every control can be added to this very mesh"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.bind_head"
    bl_label = "Bind Head"
    bl_options = {"REGISTER", "UNDO"}

    region: EnumProperty(name="Template", default="face",
                         items=[("face", "Face", "The face area of the template (9,409 vertices): faces, masks, "
                                             "scans cut at the ears"),
                                ("head", "Whole Head", "Face, head and neck (11,248 vertices): a full head")],
                         description="How much of the template to fit to the mesh")
    landmarks_path: StringProperty(name="Landmarks", subtype="FILE_PATH", default="",
                                   description="Optional: the 68 iBUG landmarks (or the 51 inner ones) on the "
                                               "head, in the object's local coordinates; empty to bind "
                                               "without")
    landmark_set: EnumProperty(name="Landmark Set", default="auto", items=LANDMARK_SET_ITEMS,
                               description="The points in the landmark file")
    units: EnumProperty(name="Units", default="AUTO", items=UNIT_ITEMS,
                        description="The length unit of the head in world space")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    @cancels_on_error(message=lambda op, context, e: f"binding {getattr(context.active_object, 'name', None)} "
                                                     f"failed: {e}")
    def execute(self, context):
        obj = context.active_object
        options = RegistrationOptions(threads=0, units=chosen_unit(self.units))
        path = bpy.path.abspath(self.landmarks_path) if self.landmarks_path else None
        with busy(context, f"Binding {obj.name} to the template (a few seconds)..."):
            report = binding.bind_object(obj, self.region, path, registration_options=options,
                                         progress=context.window_manager.progress_update,
                                         landmark_set=self.landmark_set)
        sd = report.get("registration_surface_distance_mm", {}).get("mean")
        self.report({"INFO"}, f"{obj.name}: bound ({report['moving']} vertices follow the template, "
                              f"{report['still']} stay still"
                              + (f", fit {sd:.2g} mm mean" if sd is not None else "") + ")")
        return {"FINISHED"}


class FACETENSOR_OT_add_arkit_controls(OnMesh, bpy.types.Operator):
    """Add the ARKit blendshapes of the ICT model (eyeBlinkLeft, jawOpen, ...) as controls from 0 to 1, with shape keys named as Apple spells them, for retargeting mocap by name"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.add_arkit_controls"
    bl_label = "Add ARKit Shapes"
    bl_options = {"REGISTER", "UNDO"}

    replace: BoolProperty(name="Replace", default=False,
                          description="Replace same-named properties and shape keys facetensor did not make")

    @cancels_on_error
    def execute(self, context):
        obj = context.active_object
        made = add_arkit_controls(obj, replace=self.replace)
        self.report({"INFO"}, f"{obj.name}: {len(made)} ARKit shapes")
        return {"FINISHED"}


classes = (FACETENSOR_OT_bind_head, FACETENSOR_OT_add_arkit_controls)
