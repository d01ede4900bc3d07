"""The sidebar panel (3D View > N > facetensor): import, register the template
to a scan, add controls, landmark sets and transfer, and the active face's
controls in sub-panels by family (expressions, transitions, ASM modes,
landmark transfers; ARKit shapes in binding_panels.py), each a ``GroupPanel``
with Key, Reset and Remove.

Labels are short (``text=`` overrides, two buttons a row at most) so that
nothing is cut off at the sidebar's default width; the operators' tooltips say
the rest."""
from __future__ import annotations

import bpy

from ..controls.families import ARKIT, ASM_MODE, EXPRESSION, LANDMARK, TRANSITION
from ..controls.naming import name_of_property
from .controls import controls_by_family
from .controls_operators import (
    FACETENSOR_OT_add_model_controls,
    FACETENSOR_OT_key_controls,
    FACETENSOR_OT_remove_controls,
    FACETENSOR_OT_reset_controls,
)
from .export_operators import FACETENSOR_OT_bake_for_export
from .import_operators import FACETENSOR_OT_import_face
from .landmarks_operators import FACETENSOR_OT_add_landmark_groups, FACETENSOR_OT_add_landmark_transfer
from .operator_base import active_mesh
from .registration_operators import FACETENSOR_OT_register_scan, FACETENSOR_OT_register_subject

SLIDER_LABEL_MAX = 13  # characters a slider shows beside its value at the default sidebar width


def label_of(prop: str, family: str) -> str:
    """The slider label of a control property: "Happiness", "Surprise → Sadness", "Mode 3"."""
    name = name_of_property(prop)
    if family == ASM_MODE:
        prefix, _, number = name.rpartition("_mode_")
        return f"Mode {number}" if prefix == "asm" else f"{prefix.replace('_', ' ').title()} Mode {number}"
    if family == ARKIT:
        return name  # as Apple spells it: eyeBlinkLeft
    if family == TRANSITION and "_to_" in name:
        a, b = name.split("_to_", 1)
        return f"{a.replace('_', ' ').title()} \u2192 {b.replace('_', ' ').title()}"
    return name.replace("_", " ").title()


def what_is_missing(context) -> str:
    """Why there is nothing to control: no active object, or not a mesh (say what it is)."""
    obj = context.active_object
    if obj is None:
        return "Select a head (a mesh)"
    return f"{obj.name} is a {obj.type.lower()}, not a mesh"


class FACETENSOR_PT_controls(bpy.types.Panel):
    bl_label = "Face Controls"
    bl_idname = "FACETENSOR_PT_controls"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "facetensor"

    def draw(self, context):
        layout = self.layout
        layout.operator(FACETENSOR_OT_import_face.bl_idname, text="Import Head", icon="IMPORT")
        obj = active_mesh(context)
        if obj is None:
            layout.label(text=what_is_missing(context), icon="INFO")
            return
        layout.label(text=f"{obj.name}: {len(obj.data.vertices):,} vertices", icon="MESH_DATA")
        col = layout.column(align=True)
        col.operator(FACETENSOR_OT_add_model_controls.bl_idname, text="Add Controls", icon="SHAPEKEY_DATA")
        col.operator(FACETENSOR_OT_register_scan.bl_idname, text="Register to Scan", icon="MOD_SHRINKWRAP")
        if len([o for o in context.selected_objects if o.type == "MESH"]) > 1:  # a person's scans
            col.operator(FACETENSOR_OT_register_subject.bl_idname, text="Register Person", icon="COMMUNITY")
        row = layout.row(align=True)
        row.operator(FACETENSOR_OT_add_landmark_groups.bl_idname, text="Landmarks", icon="GROUP_VERTEX")
        row.operator(FACETENSOR_OT_add_landmark_transfer.bl_idname, text="Transfer", icon="MOD_MESHDEFORM")
        if not any(controls_by_family(obj).values()):
            layout.label(text="No controls yet")
            return
        row = layout.row(align=True)
        row.operator(FACETENSOR_OT_reset_controls.bl_idname, text="Reset All", icon="LOOP_BACK")
        row.operator(FACETENSOR_OT_key_controls.bl_idname, text="Key All", icon="KEY_HLT")
        layout.operator(FACETENSOR_OT_bake_for_export.bl_idname, text="Bake for Export", icon="EXPORT")


class SubPanel:
    """Where every facetensor sub-panel sits: under Face Controls in the 3D View's sidebar."""
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "facetensor"
    bl_parent_id = "FACETENSOR_PT_controls"


class GroupPanel(SubPanel):
    """A sub-panel listing one family of controls as sliders, each with a remove button, and
    Key / Reset / Remove for the family; hidden when the face has none."""
    family = EXPRESSION

    @classmethod
    def poll(cls, context):
        obj = active_mesh(context)
        return obj is not None and bool(controls_by_family(obj)[cls.family])

    def draw(self, context):
        obj = active_mesh(context)
        layout = self.layout
        row = layout.row(align=True)
        row.operator(FACETENSOR_OT_key_controls.bl_idname, text="Key", icon="KEY_HLT").family = self.family
        row.operator(FACETENSOR_OT_reset_controls.bl_idname, text="Reset", icon="LOOP_BACK").family = self.family
        row.operator(FACETENSOR_OT_remove_controls.bl_idname, text="", icon="TRASH").family = self.family
        col = layout.column(align=True)
        for prop in controls_by_family(obj)[self.family]:
            label = label_of(prop, self.family)
            if len(label) > SLIDER_LABEL_MAX:  # two rows, or the default sidebar cuts it
                col.label(text=label)
                label = ""
            row = col.row(align=True)
            row.prop(obj, f'["{prop}"]', text=label, slider=True)
            op = row.operator(FACETENSOR_OT_remove_controls.bl_idname, text="", icon="X")
            op.control = prop


class FACETENSOR_PT_expressions(GroupPanel, bpy.types.Panel):
    bl_label = "Expressions"
    bl_idname = "FACETENSOR_PT_expressions"
    family = EXPRESSION


class FACETENSOR_PT_transitions(GroupPanel, bpy.types.Panel):
    bl_label = "Transitions"
    bl_idname = "FACETENSOR_PT_transitions"
    family = TRANSITION


class FACETENSOR_PT_asm_modes(GroupPanel, bpy.types.Panel):
    bl_label = "ASM Modes"
    bl_idname = "FACETENSOR_PT_asm_modes"
    bl_options = {"DEFAULT_CLOSED"}
    family = ASM_MODE


class FACETENSOR_PT_landmark_transfers(GroupPanel, bpy.types.Panel):
    bl_label = "Landmark Transfers"
    bl_idname = "FACETENSOR_PT_landmark_transfers"
    family = LANDMARK


classes = (FACETENSOR_PT_controls, FACETENSOR_PT_expressions, FACETENSOR_PT_transitions, FACETENSOR_PT_asm_modes,
           FACETENSOR_PT_landmark_transfers)
