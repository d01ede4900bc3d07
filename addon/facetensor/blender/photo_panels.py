"""The Face from Photo sub-panel of the facetensor sidebar."""
from __future__ import annotations

import bpy

from .panels import SubPanel
from .photo_operators import FACETENSOR_OT_face_from_photo


class FACETENSOR_PT_face_from_photo(SubPanel, bpy.types.Panel):
    bl_label = "Face from Photo"
    bl_idname = "FACETENSOR_PT_face_from_photo"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        self.layout.operator(FACETENSOR_OT_face_from_photo.bl_idname, icon="IMAGE_DATA")


classes = (FACETENSOR_PT_face_from_photo,)
