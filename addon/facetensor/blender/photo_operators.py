"""The Face from Photo operators: photo + landmarks (a file, a detector, or markers placed by hand
on the photo) -> textured face, matched camera with the photo behind it, and controls from a
model file; and the markers' own: place, load, save."""
from __future__ import annotations

import os

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..errors import MediapipeMissing, NoFaceFound
from . import photo, photo_marks
from .objects import select_only
from .operator_base import PicksFile, cancels_on_error
from .registration import LANDMARK_SET_ITEMS

PHOTO_GLOB = "*.jpg;*.jpeg;*.png;*.ppm;*.pgm"


class FACETENSOR_OT_face_from_photo(PicksFile, bpy.types.Operator):
    """Reconstruct a textured face from one photo and its landmarks, with a camera matched to the photo and, optionally, expression controls"""  # noqa: E501 (the tooltip)
    bl_idname = "facetensor.face_from_photo"
    bl_label = "Face from Photo"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Photo", subtype="FILE_PATH", description="A JPEG, PNG or PPM photo of a face")
    filter_glob: StringProperty(default=PHOTO_GLOB, options={"HIDDEN"})
    landmarks_path: StringProperty(name="Landmarks", subtype="FILE_PATH", default="",
                                   description="The photo's iBUG-68 landmarks (.pts, .ljson, CSV or JSON); "
                                               "empty to detect them")
    landmark_set: EnumProperty(name="Landmark Set", default="auto", items=LANDMARK_SET_ITEMS,
                               description="The points in the landmark file")
    model_path: StringProperty(name="Model", subtype="FILE_PATH", default="",
                               description="Optional: a model file whose controls to add to the face")
    texture_size: IntProperty(name="Texture Size", default=1024, min=64, max=8192)
    set_render_size: BoolProperty(name="Render at Photo Size", default=True,
                                  description="Set the scene's render resolution to the photo's")

    @cancels_on_error(message=lambda op, context, e: _with_hand_hint(op, e))
    def execute(self, context):
        image = bpy.path.abspath(self.filepath)
        landmarks = bpy.path.abspath(self.landmarks_path) if self.landmarks_path else None
        face, cam, fit, report = photo.face_from_photo(
            context, image, landmarks, model_path=self.model_path or None, size=self.texture_size,
            set_render_size=self.set_render_size, landmark_set=self.landmark_set)
        select_only(context, face)
        self.report({"INFO"}, _summary(face, fit, report))
        return {"FINISHED"}


def _with_hand_hint(op, e) -> str:
    """A failed detection (mediapipe not installed, or no face found) points to placing them by hand."""
    detecting = not op.landmarks_path and isinstance(e, (MediapipeMissing, NoFaceFound))
    return f"{e}; or place them by hand: By Hand > Place Landmarks" if detecting else str(e)


class FACETENSOR_OT_add_photo_marks(PicksFile, bpy.types.Operator):
    """Show a photo facing the front view, with the 68 iBUG landmarks on it as markers to move (started from mediapipe's detection when it is installed, else from the mean face); delete the markers of points that cannot be seen"""  # noqa: E501 (the tooltip)
    bl_idname = "facetensor.add_photo_marks"
    bl_label = "Place Landmarks"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Photo", subtype="FILE_PATH", description="A JPEG, PNG or PPM photo of a face")
    filter_glob: StringProperty(default=PHOTO_GLOB, options={"HIDDEN"})
    start: EnumProperty(name="Start From", default=photo_marks.START_DETECT, items=(
        (photo_marks.START_DETECT, "Detection", "mediapipe's landmarks when it is installed and finds the face, "
                                                "else the mean face"),
        (photo_marks.START_MEAN_FACE, "Mean Face", "The model's mean face, frontal, in the middle of the photo")))

    @cancels_on_error
    def execute(self, context):
        board, source = photo_marks.add_photo_marks(context, self.filepath, self.start)
        select_only(context, board)
        self.report({"INFO"}, f"{board.name}: {len(photo_marks.markers(board))} markers from {source}; move them "
                              "in the front view (numpad 1) and delete those not seen")
        return {"FINISHED"}


class _OnPhotoMarks:
    @classmethod
    def poll(cls, context):
        return photo_marks.photo_of(context.active_object) is not None


class FACETENSOR_OT_load_photo_marks(_OnPhotoMarks, PicksFile, bpy.types.Operator):
    """Put the active photo's markers at a landmark file's points (.pts, .ljson, CSV or JSON); its missing points remove their markers"""  # noqa: E501 (the tooltip)
    bl_idname = "facetensor.load_photo_marks"
    bl_label = "Load Landmarks"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Landmarks", subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.pts;*.ljson;*.json;*.csv;*.txt", options={"HIDDEN"})

    @cancels_on_error
    def execute(self, context):
        board = photo_marks.photo_of(context.active_object)
        n = photo_marks.load_marks(board, self.filepath)
        self.report({"INFO"}, f"{board.name}: {n} markers from {bpy.path.basename(self.filepath)}")
        return {"FINISHED"}


class FACETENSOR_OT_restore_photo_marks(_OnPhotoMarks, bpy.types.Operator):
    """Put the active photo's deleted markers back where they started; the others stay where they are"""
    bl_idname = "facetensor.restore_photo_marks"
    bl_label = "Restore Deleted Markers"
    bl_options = {"REGISTER", "UNDO"}

    @cancels_on_error
    def execute(self, context):
        board = photo_marks.photo_of(context.active_object)
        n = photo_marks.restore_marks(board)
        self.report({"INFO"}, f"{board.name}: {n} markers put back")
        return {"FINISHED"}


class FACETENSOR_OT_save_photo_marks(_OnPhotoMarks, bpy.types.Operator):
    """Save the active photo's markers as landmarks: .pts (all 68 placed) or .json (missing points as null)"""
    bl_idname = "facetensor.save_photo_marks"
    bl_label = "Save Landmarks"

    filepath: StringProperty(name="Landmarks", subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.pts;*.json", options={"HIDDEN"})
    check_existing: BoolProperty(default=True, options={"HIDDEN"})

    def invoke(self, context, event):
        if not self.filepath:
            board = photo_marks.photo_of(context.active_object)
            stem = os.path.splitext(bpy.path.abspath(board[photo_marks.PHOTO_KEY]))[0]
            self.filepath = f"{stem}_by_hand.pts"  # beside the photo, never its own landmark file by default
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @cancels_on_error
    def execute(self, context):
        board = photo_marks.photo_of(context.active_object)
        photo_marks.save_marks(board, bpy.path.abspath(self.filepath))
        self.report({"INFO"}, f"{board.name}: landmarks saved to {self.filepath}")
        return {"FINISHED"}


class FACETENSOR_OT_face_from_marks(_OnPhotoMarks, bpy.types.Operator):
    """Reconstruct a textured face from the active photo and its markers (a deleted marker is a missing point), with a camera matched to the photo and, optionally, expression controls"""  # noqa: E501 (the tooltip)
    bl_idname = "facetensor.face_from_marks"
    bl_label = "Face from Landmarks"
    bl_options = {"REGISTER", "UNDO"}

    model_path: StringProperty(name="Model", subtype="FILE_PATH", default="",
                               description="Optional: a model file whose controls to add to the face")
    texture_size: IntProperty(name="Texture Size", default=1024, min=64, max=8192)
    set_render_size: BoolProperty(name="Render at Photo Size", default=True,
                                  description="Set the scene's render resolution to the photo's")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    @cancels_on_error
    def execute(self, context):
        board = photo_marks.photo_of(context.active_object)
        face, cam, fit, report = photo_marks.face_from_marks(
            context, board, model_path=self.model_path or None, size=self.texture_size,
            set_render_size=self.set_render_size)
        select_only(context, face)
        self.report({"INFO"}, _summary(face, fit, report))
        return {"FINISHED"}


def _summary(face, fit, report) -> str:
    light = report.get("lighting") or {}
    rms = fit.reprojection["all"]["rms_px"]
    return (f"{face.name}: reprojection {rms:.2f} px, texture {report['size']} px, "
            f"{report['observed']} of {report['texels']} texels seen; "
            f"lighting R^2 {light.get('r2', float('nan')):.3f}")


classes = (FACETENSOR_OT_face_from_photo, FACETENSOR_OT_add_photo_marks, FACETENSOR_OT_load_photo_marks,
           FACETENSOR_OT_restore_photo_marks, FACETENSOR_OT_save_photo_marks, FACETENSOR_OT_face_from_marks)
