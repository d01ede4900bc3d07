"""The Own Head sub-panel: bind the active head, see its binding, add controls through it."""
from __future__ import annotations

import bpy

from ..controls.families import ARKIT
from . import binding
from .binding_operators import FACETENSOR_OT_add_arkit_controls, FACETENSOR_OT_bind_head
from .controls_operators import FACETENSOR_OT_add_model_controls
from .controls_panels import GroupPanel, SubPanel
from .operator_base import OnMesh


class FACETENSOR_PT_own_head(OnMesh, SubPanel, bpy.types.Panel):
    bl_label = "Own Head"
    bl_idname = "FACETENSOR_PT_own_head"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        layout.operator(FACETENSOR_OT_bind_head.bl_idname, icon="MOD_SHRINKWRAP")
        if binding.is_bound(obj):
            rep = binding.binding_report(obj)
            col = layout.column(align=True)
            col.label(text=f"Bound: {rep.get('region', '?')} template")
            col.label(text=f"{rep.get('moving', '?')} follow, {rep.get('still', '?')} still")
            layout.operator(FACETENSOR_OT_add_model_controls.bl_idname, text="Add Model Controls", icon="SHAPEKEY_DATA")
        else:
            layout.label(text="Not bound yet")
        layout.operator(FACETENSOR_OT_add_arkit_controls.bl_idname, icon="SHAPEKEY_DATA")


class FACETENSOR_PT_arkit(GroupPanel, bpy.types.Panel):
    """The ARKit shapes as sliders, by the names Apple gives them."""
    bl_label = "ARKit Shapes"
    bl_idname = "FACETENSOR_PT_arkit"
    bl_options = {"DEFAULT_CLOSED"}
    family = ARKIT


classes = (FACETENSOR_PT_own_head, FACETENSOR_PT_arkit)
