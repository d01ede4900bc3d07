"""facetensor: realistic, animatable facial expressions from real 3D face data.

Importing this package needs no Blender: the data, model and I/O layers run
in plain Python. Blender calls ``register()``, which loads the bpy layer.
"""
bl_info = {
    "name": "facetensor",
    "author": "facetensor developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > facetensor",
    "description": "Data-driven facial expressions (PCA, mLDA, tensor models) as shape keys "
                   "driven by keyframable properties",
    "category": "Animation",
}

__version__ = "0.1.0"


def register():
    """Blender's add-on entry: register the classes, properties and handlers of ``facetensor.blender``."""
    from . import blender
    blender.register()


def unregister():
    """Blender's add-on exit: undo ``register``."""
    from . import blender
    blender.unregister()
