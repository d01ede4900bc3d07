"""The Face from Photo operator: photo + landmarks (or a detector) -> textured face, matched
camera with the photo behind it, and controls from a model file."""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty

from . import photo


class FACETENSOR_OT_face_from_photo(bpy.types.Operator):
    """Reconstruct a textured face from one photo and its landmarks, with a camera matched to the photo and, optionally, expression controls"""  # noqa: E501 (the tooltip)
    bl_idname = "facetensor.face_from_photo"
    bl_label = "Face from Photo"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Photo", subtype="FILE_PATH", description="A JPEG, PNG or PPM photo of a face")
    filter_glob: StringProperty(default="*.jpg;*.jpeg;*.png;*.ppm;*.pgm", options={"HIDDEN"})
    landmarks_path: StringProperty(name="Landmarks", subtype="FILE_PATH", default="",
                                   description="The photo's iBUG-68 landmarks (.pts, .ljson, CSV or JSON); "
                                               "empty to detect them")
    model_path: StringProperty(name="Model", subtype="FILE_PATH", default="",
                               description="Optional: a model file whose controls to add to the face")
    texture_size: IntProperty(name="Texture Size", default=1024, min=64, max=8192)
    set_render_size: BoolProperty(name="Render at Photo Size", default=True,
                                  description="Set the scene's render resolution to the photo's")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        image = bpy.path.abspath(self.filepath)
        landmarks = bpy.path.abspath(self.landmarks_path) if self.landmarks_path else None
        try:
            face, cam, fit, report = photo.face_from_photo(
                context, image, landmarks, model_path=self.model_path or None, size=self.texture_size,
                set_render_size=self.set_render_size)
        except (OSError, ValueError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        for o in context.view_layer.objects.selected:
            o.select_set(False)
        face.select_set(True)
        context.view_layer.objects.active = face
        light = report.get("lighting") or {}
        rms = fit.reprojection["all"]["rms_px"]
        self.report({"INFO"}, f"{face.name}: reprojection {rms:.2f} px, texture {report['size']} px, "
                              f"{report['observed']} of {report['texels']} texels seen; "
                              f"lighting R^2 {light.get('r2', float('nan')):.3f}")
        return {"FINISHED"}


classes = (FACETENSOR_OT_face_from_photo,)
