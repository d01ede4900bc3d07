"""The Own Head sub-panel: bind the active head, see its binding, add controls through it."""
from __future__ import annotations

import bpy

from ..controls.families import ARKIT
from ..controls.naming import name_of_property
from . import binding
from .binding_operators import (
    FACETENSOR_OT_add_arkit_controls,
    FACETENSOR_OT_add_bound_controls,
    FACETENSOR_OT_bind_head,
)
from .controls import controls_by_group
from .panels import SubPanel


class FACETENSOR_PT_own_head(SubPanel, bpy.types.Panel):
    bl_label = "Own Head"
    bl_idname = "FACETENSOR_PT_own_head"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        layout.operator(FACETENSOR_OT_bind_head.bl_idname, icon="MOD_SHRINKWRAP")
        if binding.is_bound(obj):
            rep = binding.binding_report(obj)
            col = layout.column(align=True)
            col.label(text=f"Bound: {rep.get('region', '?')} template")
            col.label(text=f"{rep.get('moving', '?')} follow, {rep.get('still', '?')} still")
            layout.operator(FACETENSOR_OT_add_bound_controls.bl_idname, icon="SHAPEKEY_DATA")
        else:
            layout.label(text="Not bound yet")
        layout.operator(FACETENSOR_OT_add_arkit_controls.bl_idname, icon="SHAPEKEY_DATA")


class FACETENSOR_PT_arkit(SubPanel, bpy.types.Panel):
    """The ARKit shapes as sliders, by the names Apple gives them."""
    bl_label = "ARKit Shapes"
    bl_idname = "FACETENSOR_PT_arkit"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and bool(controls_by_group(obj).get(ARKIT))

    def draw(self, context):
        obj = context.active_object
        col = self.layout.column(align=True)
        for prop in controls_by_group(obj).get(ARKIT, []):
            col.prop(obj, f'["{prop}"]', text=name_of_property(prop), slider=True)


classes = (FACETENSOR_PT_own_head, FACETENSOR_PT_arkit)
