"""Import Face Mesh: a mesh file as an object, its vertex order and UVs kept, standing upright."""
from __future__ import annotations

import os

import bpy
from bpy.props import EnumProperty, FloatProperty, StringProperty

from ..errors import InputError
from ..io.mesh import MESH_EXTENSIONS, describe_cleaning, read_mesh
from ..registration.colour import with_texture_colours
from .objects import cleaned_mesh_object, select_only
from .operator_base import PicksFile, cancels_on_error

_AXES = [("X", "X", "Positive X axis"), ("Y", "Y", "Positive Y axis"), ("Z", "Z", "Positive Z axis"),
         ("-X", "-X", "Negative X axis"), ("-Y", "-Y", "Negative Y axis"), ("-Z", "-Z", "Negative Z axis")]


def axis_matrix(forward: str, up: str):
    """The rotation from a file whose front is ``forward`` and top is ``up`` into Blender's
    Z-up frame, the face looking to -Y (the front view), as Blender's own importers do it."""
    from bpy_extras.io_utils import axis_conversion
    if forward[-1] == up[-1]:
        raise InputError(f"the forward axis ({forward}) and the up axis ({up}) must differ")
    return axis_conversion(from_forward=forward, from_up=up).to_4x4()


class FACETENSOR_OT_import_face(PicksFile, bpy.types.Operator):
    """Import a face mesh (vertex order and UVs kept, which the models need), standing upright; duplicate and degenerate faces and unused vertices are removed and reported"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.import_face"
    bl_label = "Import Face Mesh"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default=";".join(f"*{e}" for e in MESH_EXTENSIONS), options={"HIDDEN"})
    scale: FloatProperty(name="Scale", default=0.01, min=1e-6,
                         description="Object scale: 0.01 shows a head in centimetres (ICT, the simulated set) "
                                     "at its real size in metres")
    forward_axis: EnumProperty(name="Forward", items=_AXES, default="-Z",
                               description="The file's axis that points into the screen in front view "
                                           "(-Z for a face looking along +Z, as ICT's)")
    up_axis: EnumProperty(name="Up", items=_AXES, default="Y",
                          description="The file's axis that points up (Y for ICT and most scanners)")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "scale")
        layout.prop(self, "forward_axis")
        layout.prop(self, "up_axis")

    @cancels_on_error
    def execute(self, context):
        from mathutils import Matrix
        rotation = axis_matrix(self.forward_axis, self.up_axis)
        mesh = read_mesh(self.filepath)
        mesh, colour_note = with_texture_colours(mesh)
        obj, removed = cleaned_mesh_object(mesh, os.path.splitext(os.path.basename(self.filepath))[0],
                                           context.collection, self.scale)
        # The vertices stay as in the file; the object's transform stands the head up.
        obj.matrix_world = rotation @ Matrix.Scale(self.scale, 4)
        select_only(context, obj)
        notes = [n for n in (describe_cleaning(removed), colour_note) if n]
        if notes:
            self.report({"WARNING"}, f"{obj.name}: {'; '.join(notes)} ({self.filepath})")
        return {"FINISHED"}



classes = (FACETENSOR_OT_import_face,)
