"""Operators that register the template to scans (``blender/registration.py``): one scan, or one
person's scans alike."""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty

from . import registration
from .objects import select_only
from .operator_base import OnMesh, busy, cancels_on_error, chosen_unit, unit_items
from .registration import LANDMARK_SET_ITEMS

SCAN_UNITS = unit_items("The scan's coordinates", "Detect the scan's length unit from its size")


class FACETENSOR_OT_register_scan(bpy.types.Operator):  # no poll: a non-mesh is reported, naming it
    """Fit the face template to the active scan (rigid, model and non-rigid ICP) as a new object on the template's topology, with its residuals as attributes"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.register_scan"
    bl_label = "Register Template to Scan"
    bl_options = {"REGISTER", "UNDO"}

    landmarks_path: StringProperty(name="Landmarks", subtype="FILE_PATH", default="",
                                   description="Optional: the 68 iBUG landmarks (or the 51 inner ones) on the "
                                               "scan (.ljson, or CSV/text/JSON of x y z or scan vertex "
                                               "indices), in the scan "
                                               "object's local coordinates; empty to register without")
    landmark_set: EnumProperty(name="Landmark Set", default="auto", items=LANDMARK_SET_ITEMS,
                               description="The points in the landmark file")
    units: EnumProperty(name="Units", default="AUTO", items=SCAN_UNITS,
                        description="The length unit of the scan object's local coordinates")
    result_name: StringProperty(name="Name", default="",
                                description="The new object's name (default: <scan>_registered)")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        for name in ("landmarks_path", "landmark_set", "units", "result_name"):
            self.layout.prop(self, name)

    @cancels_on_error(message=lambda op, context, e: f"registration of {_name(context.active_object)} failed: {e}")
    def execute(self, context):
        scan = context.active_object
        # Check everything before changing anything; the API removes whatever it had made on failure.
        mesh = registration.scan_mesh(scan, context.evaluated_depsgraph_get())
        path = bpy.path.abspath(self.landmarks_path) if self.landmarks_path else ""
        if path:
            registration.read_scan_landmarks(path, mesh.vertices, self.landmark_set)
        with busy(context, f"Registering the template to {scan.name} (a few seconds)..."):
            obj = registration.register_scan_object(scan, path or None, chosen_unit(self.units),
                                                    name=self.result_name or None, landmark_set=self.landmark_set)
        select_only(context, obj)
        rep = registration.short_report_of(obj)
        lm = rep.get("landmark_error_mm", {}).get("mean")
        sd = rep.get("surface_distance_mm_inliers", {}).get("mean")
        parts = [f"surface distance {sd:.3g} mm (mean, inliers)" if sd is not None else "",
                 f"landmark error {lm:.3g} mm (mean)" if lm is not None else "",
                 f"units {rep.get('units', {}).get('name')}", f"{rep.get('seconds')} s"]
        self.report({"INFO"}, f"{obj.name}: " + ", ".join(p for p in parts if p))
        return {"FINISHED"}


class FACETENSOR_OT_register_subject(OnMesh, bpy.types.Operator):
    """Register one person's scans alike: the active scan is their neutral (it fixes their face and size), the other selected scans are their expressions; a new object on the template's topology for each"""  # noqa: E501  (the docstring is the Blender tooltip: one line)
    bl_idname = "facetensor.register_subject"
    bl_label = "Register a Person's Scans"
    bl_options = {"REGISTER", "UNDO"}

    units: EnumProperty(name="Units", default="AUTO", items=SCAN_UNITS,
                        description="The length unit of the scan objects' local coordinates (one for all)")
    use_colour: BoolProperty(name="Use Scan Colours", default=False,
                             description="Match the skin's colour as well as its shape between the neutral "
                                         "and each expression (every scan needs colours: Import Face Mesh "
                                         "keeps a file's vertex colours or an OBJ's texture as 'scan_colour')")
    neutral_name: StringProperty(options={"HIDDEN", "SKIP_SAVE"}, description="The neutral scan, for the report")
    colour_weight: FloatProperty(name="Colour Weight", default=1.0, min=0.01, max=10.0,
                                 description="How much a colour difference counts against a distance, in "
                                             "centimetres per unit of colour (1: a full colour step weighs "
                                             "as 1 cm)")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        scans = _person_scans(context)
        self.layout.label(text=f"Neutral: {context.active_object.name}; {len(scans) - 1} more selected")
        for name in ("units", "use_colour"):
            self.layout.prop(self, name)
        row = self.layout.row()
        row.enabled = self.use_colour
        row.prop(self, "colour_weight")

    @cancels_on_error(message=lambda op, context, e: f"{op.bl_label} (neutral {op.neutral_name}): {e}")
    def execute(self, context):
        neutral = context.active_object
        self.neutral_name = neutral.name  # the report's, whatever is active when a scan fails
        scans = _person_scans(context)
        weight = self.colour_weight if self.use_colour else 0.0
        # bad input is refused before anything is made; a failure removes what was
        with busy(context, f"Registering {len(scans)} scans of one person", total=len(scans)) as advance:
            made = registration.register_subject_objects(scans, neutral, chosen_unit(self.units), colour_weight=weight,
                                                         progress=lambda done, total: advance(done))
        for obj in context.view_layer.objects.selected:
            obj.select_set(False)
        for obj in made:
            obj.select_set(True)
        context.view_layer.objects.active = made[scans.index(neutral)]
        reports = [registration.short_report_of(o) for o in made]
        sd = [r.get("surface_distance_mm_inliers", {}).get("mean") for r in reports]
        sd = [v for v in sd if v is not None]
        scale = reports[0].get("pose", {}).get("scale")
        self.report({"INFO"}, f"{len(made)} scans registered as one person"
                              + (f", scale {scale:.4g} held" if scale is not None else "")
                              + (f", surface distance {min(sd):.3g}-{max(sd):.3g} mm (mean, inliers)" if sd else "")
                              + (", colour cue on" if weight > 0 else ""))
        return {"FINISHED"}


def _name(obj) -> str:
    return obj.name if obj is not None else "nothing"


def _person_scans(context) -> list:
    """The selected mesh objects and the active one (the neutral), by name."""
    chosen = {o.name: o for o in context.selected_objects if o.type == "MESH"}
    if context.active_object is not None and context.active_object.type == "MESH":
        chosen[context.active_object.name] = context.active_object
    return [chosen[n] for n in sorted(chosen)]



classes = (FACETENSOR_OT_register_scan, FACETENSOR_OT_register_subject)
