"""The Face from Photo sub-panel of the facetensor sidebar: from a landmark file or detection, or
from landmarks placed by hand on the photo (its *By Hand* section)."""
from __future__ import annotations

import bpy

from ..errors import InputError
from ..io.landmarks import IBUG68_POINTS
from . import photo_marks
from .controls_panels import SubPanel
from .photo_operators import (
    FACETENSOR_OT_add_photo_marks,
    FACETENSOR_OT_face_from_marks,
    FACETENSOR_OT_face_from_photo,
    FACETENSOR_OT_load_photo_marks,
    FACETENSOR_OT_restore_photo_marks,
    FACETENSOR_OT_save_photo_marks,
)


class FACETENSOR_PT_face_from_photo(SubPanel, bpy.types.Panel):
    bl_label = "Face from Photo"
    bl_idname = "FACETENSOR_PT_face_from_photo"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.operator(FACETENSOR_OT_face_from_photo.bl_idname, icon="IMAGE_DATA")
        box = layout.box()
        box.label(text="By Hand", icon="EMPTY_AXIS")
        board = photo_marks.photo_of(context.active_object)
        if board is None:
            box.operator(FACETENSOR_OT_add_photo_marks.bl_idname, icon="IMAGE_REFERENCE")
            return
        try:
            placed = f"{len(photo_marks.markers(board))} of {IBUG68_POINTS} placed"
        except InputError as e:  # two markers of one landmark: say which
            placed = str(e).partition(": ")[2]
        box.label(text=f"{board.name}: {placed}")
        row = box.row(align=True)
        row.operator(FACETENSOR_OT_load_photo_marks.bl_idname, text="Load", icon="IMPORT")
        row.operator(FACETENSOR_OT_save_photo_marks.bl_idname, text="Save", icon="EXPORT")
        box.operator(FACETENSOR_OT_restore_photo_marks.bl_idname, text="Restore Deleted", icon="LOOP_BACK")
        box.operator(FACETENSOR_OT_face_from_marks.bl_idname, icon="USER")
        box.operator(FACETENSOR_OT_add_photo_marks.bl_idname, text="Another Photo", icon="IMAGE_REFERENCE")


classes = (FACETENSOR_PT_face_from_photo,)
