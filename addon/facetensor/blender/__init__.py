"""The Blender layer: converts between bpy data and arrays, nothing more."""
from . import binding_operators, binding_panels, export, operators, panels, photo_operators, photo_panels, preferences

_classes = (preferences.classes + operators.classes + binding_operators.classes + export.classes
            + panels.classes + binding_panels.classes + photo_operators.classes + photo_panels.classes)


def register():
    import bpy
    for cls in _classes:
        bpy.utils.register_class(cls)
    preferences.register()


def unregister():
    import bpy
    preferences.unregister()
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
