"""The Blender layer: converts between bpy data and arrays, nothing more."""
from . import binding_operators, binding_panels, operators, panels

_classes = operators.classes + binding_operators.classes + panels.classes + binding_panels.classes


def register():
    import bpy
    for cls in _classes:
        bpy.utils.register_class(cls)


def unregister():
    import bpy
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
