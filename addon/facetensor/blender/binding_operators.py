"""Operators for a user's own head: bind it, then add any model's controls or the ARKit shapes
through the binding (``blender/binding.py``). Each checks first and changes nothing on failure."""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from ..registration import RegistrationOptions
from . import binding
from .operator_base import USER_ERRORS, PicksFile, cancels_on_error
from .registration import LANDMARK_SET_ITEMS

UNIT_ITEMS = [("AUTO", "Auto", "Detect the length unit of the head in world space from its size"),
              ("mm", "Millimetres", "World-space coordinates are millimetres"),
              ("cm", "Centimetres", "World-space coordinates are centimetres"),
              ("m", "Metres", "World-space coordinates are metres (Blender's default)")]


class _OnMesh:
    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH"


class FACETENSOR_OT_bind_head(_OnMesh, bpy.types.Operator):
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

    def execute(self, context):
        obj = context.active_object
        wm = context.window_manager
        options = RegistrationOptions(threads=0, units=None if self.units == "AUTO" else self.units)
        path = bpy.path.abspath(self.landmarks_path) if self.landmarks_path else None
        wm.progress_begin(0, 1)
        try:
            report = binding.bind_object(obj, self.region, path, registration_options=options,
                                         progress=wm.progress_update, landmark_set=self.landmark_set)
        except USER_ERRORS as e:
            self.report({"ERROR"}, f"binding {obj.name} failed: {e}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        sd = report.get("registration_surface_distance_mm", {}).get("mean")
        self.report({"INFO"}, f"{obj.name}: bound ({report['moving']} vertices follow the template, "
                              f"{report['still']} stay still"
                              + (f", fit {sd:.2g} mm mean" if sd is not None else "") + ")")
        return {"FINISHED"}


class FACETENSOR_OT_add_bound_controls(_OnMesh, PicksFile, bpy.types.Operator):
    """Add the controls of a facetensor model file (tensor, two-class or ASM) to the active bound head"""
    bl_idname = "facetensor.add_bound_controls"
    bl_label = "Add Model Controls"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH", description="A facetensor model (.npz)")
    filter_glob: StringProperty(default="*.npz", options={"HIDDEN"})
    transitions: StringProperty(name="Transitions", default="",
                                description="Tensor model: pairs from:to (e.g. surprise:sadness), or all")
    replace: BoolProperty(name="Replace", default=False,
                          description="Replace same-named properties and shape keys facetensor did not make")

    @classmethod
    def poll(cls, context):
        return binding.is_bound(context.active_object)

    @cancels_on_error
    def execute(self, context):
        obj = context.active_object
        _, made = binding.add_bound_controls_from_file(obj, bpy.path.abspath(self.filepath), self.replace,
                                                       transitions=self.transitions)
        self.report({"INFO"}, f"{obj.name}: {len(made)} controls")
        return {"FINISHED"}


class FACETENSOR_OT_add_arkit_controls(_OnMesh, bpy.types.Operator):
    """Add the ARKit blendshapes of the ICT model (eyeBlinkLeft, jawOpen, ...) as controls from 0 to 1, with shape keys named as Apple spells them, for retargeting mocap by name"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.add_arkit_controls"
    bl_label = "Add ARKit Shapes"
    bl_options = {"REGISTER", "UNDO"}

    replace: BoolProperty(name="Replace", default=False,
                          description="Replace same-named properties and shape keys facetensor did not make")

    @cancels_on_error
    def execute(self, context):
        obj = context.active_object
        made = binding.add_arkit_controls(obj, replace=self.replace)
        self.report({"INFO"}, f"{obj.name}: {len(made)} ARKit shapes")
        return {"FINISHED"}


classes = (FACETENSOR_OT_bind_head, FACETENSOR_OT_add_bound_controls, FACETENSOR_OT_add_arkit_controls)
