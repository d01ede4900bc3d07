"""The Blender layer: converts between bpy data and arrays, nothing more.

Each feature is ``<feature>.py`` (bpy data <-> arrays, the feature's API), ``<feature>_operators.py``
and ``<feature>_panels.py``; ``operator_base.py`` holds what every operator shares and
``controls_panels.py`` the sidebar panel the others hang under."""
from . import (
    binding_operators,
    binding_panels,
    controls_operators,
    controls_panels,
    export_operators,
    import_operators,
    landmarks_operators,
    photo_operators,
    photo_panels,
    preferences,
    registration_operators,
)

_classes = (preferences.classes + import_operators.classes + controls_operators.classes
            + landmarks_operators.classes + registration_operators.classes + binding_operators.classes
            + export_operators.classes + controls_panels.classes + binding_panels.classes + photo_operators.classes
            + photo_panels.classes)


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
