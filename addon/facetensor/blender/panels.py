"""The sidebar panel (3D View > N > facetensor): import, register the template
to a scan, add controls, landmark sets and transfer, and the active face's
controls in sub-panels: expressions, transitions, ASM modes, landmark transfers."""
from __future__ import annotations

import bpy

from ..controls.families import ASM_MODE, EXPRESSION, LANDMARK, TRANSITION
from ..controls.naming import name_of_property
from .controls import controls_by_group
from .operators import (FACETENSOR_OT_add_landmark_groups, FACETENSOR_OT_add_landmark_transfer,
                        FACETENSOR_OT_add_model_controls, FACETENSOR_OT_import_face, FACETENSOR_OT_register_scan)


def _face(context):
    obj = context.active_object
    return obj if obj is not None and obj.type == "MESH" else None


def label_of(prop: str, group: str) -> str:
    """The slider label of a control property: "Happiness", "Surprise → Sadness", "Mode 3"."""
    name = name_of_property(prop)
    if group == ASM_MODE:
        prefix, _, number = name.rpartition("_mode_")
        return f"Mode {number}" if prefix == "asm" else f"{prefix.replace('_', ' ').title()} Mode {number}"
    if group == TRANSITION and "_to_" in name:
        a, b = name.split("_to_", 1)
        return f"{a.replace('_', ' ').title()} \u2192 {b.replace('_', ' ').title()}"
    return name.replace("_", " ").title()


class FACETENSOR_PT_controls(bpy.types.Panel):
    bl_label = "Face Controls"
    bl_idname = "FACETENSOR_PT_controls"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "facetensor"

    def draw(self, context):
        layout = self.layout
        layout.operator(FACETENSOR_OT_import_face.bl_idname, icon="IMPORT")
        obj = _face(context)
        if obj is None:
            layout.label(text="Select a face mesh")
            return
        layout.operator(FACETENSOR_OT_register_scan.bl_idname, icon="MOD_SHRINKWRAP")
        layout.operator(FACETENSOR_OT_add_model_controls.bl_idname, icon="SHAPEKEY_DATA")
        row = layout.row(align=True)
        row.operator(FACETENSOR_OT_add_landmark_groups.bl_idname, icon="GROUP_VERTEX")
        row.operator(FACETENSOR_OT_add_landmark_transfer.bl_idname, icon="MOD_MESHDEFORM")
        if not any(controls_by_group(obj).values()):
            layout.label(text="No controls on this face yet")


class _GroupPanel:
    """A sub-panel listing one family of controls as sliders; hidden when the face has none."""
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "facetensor"
    bl_parent_id = "FACETENSOR_PT_controls"
    group = EXPRESSION

    @classmethod
    def poll(cls, context):
        obj = _face(context)
        return obj is not None and bool(controls_by_group(obj)[cls.group])

    def draw(self, context):
        obj = _face(context)
        col = self.layout.column(align=True)
        for prop in controls_by_group(obj)[self.group]:
            col.prop(obj, f'["{prop}"]', text=label_of(prop, self.group), slider=True)


class FACETENSOR_PT_expressions(_GroupPanel, bpy.types.Panel):
    bl_label = "Expressions"
    bl_idname = "FACETENSOR_PT_expressions"
    group = EXPRESSION


class FACETENSOR_PT_transitions(_GroupPanel, bpy.types.Panel):
    bl_label = "Transitions"
    bl_idname = "FACETENSOR_PT_transitions"
    group = TRANSITION


class FACETENSOR_PT_asm_modes(_GroupPanel, bpy.types.Panel):
    bl_label = "ASM Modes"
    bl_idname = "FACETENSOR_PT_asm_modes"
    bl_options = {"DEFAULT_CLOSED"}
    group = ASM_MODE


class FACETENSOR_PT_landmark_transfers(_GroupPanel, bpy.types.Panel):
    bl_label = "Landmark Transfers"
    bl_idname = "FACETENSOR_PT_landmark_transfers"
    group = LANDMARK


classes = (FACETENSOR_PT_controls, FACETENSOR_PT_expressions, FACETENSOR_PT_transitions, FACETENSOR_PT_asm_modes,
           FACETENSOR_PT_landmark_transfers)
