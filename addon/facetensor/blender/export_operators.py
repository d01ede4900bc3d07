"""Bake for Export (``blender/export.py``): the face's animated shape keys as an action."""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, IntProperty

from .export import bake_shape_keys, unbake_shape_keys
from .objects import fcurves_of
from .operator_base import active_mesh, cancels_on_error


class FACETENSOR_OT_bake_for_export(bpy.types.Operator):
    """Bake the face's animated shape keys into an action, so glTF and FBX carry the animation"""
    bl_idname = "facetensor.bake_for_export"
    bl_label = "Bake for Export"
    bl_options = {"REGISTER", "UNDO"}

    use_scene_range: BoolProperty(name="Scene Range", default=True,
                                  description="Bake the scene's frame range (else the frames below)")
    frame_start: IntProperty(name="Start", default=1, description="First frame to bake")
    frame_end: IntProperty(name="End", default=250, description="Last frame to bake")
    step: IntProperty(name="Step", default=1, min=1, description="Bake every n-th frame")
    remove: BoolProperty(name="Remove Bake", default=False, options={"SKIP_SAVE"},
                         description="Remove an earlier bake instead, giving the shape keys their "
                                     "previous animation back")

    @classmethod
    def poll(cls, context):
        obj = active_mesh(context)
        return obj is not None and obj.data.shape_keys is not None

    @cancels_on_error
    def execute(self, context):
        obj = context.active_object
        if self.remove:
            done = unbake_shape_keys(obj)
            self.report({"INFO"}, "bake removed" if done else "there was no bake to remove")
            return {"FINISHED"}
        if self.use_scene_range:
            action = bake_shape_keys(obj, step=self.step)
        else:
            action = bake_shape_keys(obj, self.frame_start, self.frame_end, self.step)
        self.report({"INFO"}, f"baked {len(fcurves_of(action))} shape keys into {action.name}")
        return {"FINISHED"}


classes = (FACETENSOR_OT_bake_for_export,)
