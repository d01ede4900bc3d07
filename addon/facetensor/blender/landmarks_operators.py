"""Operators for the landmark sets (vertex groups) and landmark transfer (``blender/landmarks.py``)."""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty

from ..errors import InputError
from .landmarks import add_landmark_groups, add_landmark_transfer_control
from .operator_base import OnMesh, cancels_on_error


class FACETENSOR_OT_add_landmark_groups(OnMesh, bpy.types.Operator):
    """Show the 33- and 43-landmark sets on the active face as vertex groups (ft_landmarks_33, ft_landmarks_43) to see and edit; existing groups are kept"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.add_landmark_groups"
    bl_label = "Show Landmark Sets"
    bl_options = {"REGISTER", "UNDO"}

    @cancels_on_error
    def execute(self, context):
        made = add_landmark_groups(context.active_object)
        self.report({"INFO"}, f"added {', '.join(made)}" if made else "the landmark groups were there already")
        return {"FINISHED"}


class FACETENSOR_OT_add_landmark_transfer(OnMesh, bpy.types.Operator):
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
            raise InputError(f"the {what} must be a mesh object or a mesh file; got {object_name!r}")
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



classes = (FACETENSOR_OT_add_landmark_groups, FACETENSOR_OT_add_landmark_transfer)
