"""The Blender layer: converts between bpy data and arrays, nothing more."""
from . import operators, panels, photo_operators, photo_panels

_classes = operators.classes + panels.classes + photo_operators.classes + photo_panels.classes


def register():
    import bpy
    for cls in _classes:
        bpy.utils.register_class(cls)


def unregister():
    import bpy
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
