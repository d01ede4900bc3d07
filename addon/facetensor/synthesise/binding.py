"""A user's head of any topology bound to the ICT template, so that every control carries over.

``bind_head(mesh, template)`` registers the template onto the user's mesh with the project's
pipeline (``facetensor.registration.register_scan``), then binds every user vertex to the
fitted template surface (native ``bind_to_surface``): the template vertices of its triangle
(``corners``), barycentric coordinates, a signed normal offset and a weight. A displacement of
the template's vertices (a model's, centimetres, template frame) then moves each user vertex by

    linear @ (weight * sum_c b_c D[corners_c])

where ``linear`` maps the template frame (cm) to the mesh's frame and units: the registration's
scale and rotation divided by the mesh's cm per unit (``HeadBinding.to_mesh``); the Blender
layer adds the object's transform.

Seams: the template's lips and eyelids are labelled (``template_regions``: each opening's rim,
a hole of the template's mesh, split at its corner landmarks and reached along the surface, so
no template triangle has corners on both sides). A user vertex takes the side of its nearest
fitted triangle (normals aside) and never binds to a triangle with a corner of the opposite
side (upper lip never to lower lip); among the rest, triangles whose normal disagrees with the
vertex's are passed over while another is near. Where closed lips press together and both sides
are about as near (``contact_cm``), the head's own mesh may tell: a vertex with no edge to its
nearest side's clear vertices, whose other side's clear vertices are far nearer along its mesh
(an artist's head keeps the lips apart; ``side_reach_cm``), takes that side.

Falloff (parts the template does not cover: hair, eyeballs, teeth, accessories): weight 1 up to
``near_cm`` from the fitted surface, 0 beyond ``far_cm``, a smoothstep between; and a connected
piece of the user's mesh with less than half its vertices within ``near_cm`` stays still.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _native
from ..data.ict import FACE_AREA, HEAD_SKIN
from ..errors import InputError
from ..io.landmarks import IBUG68_POINTS
from ..io.mesh import Mesh

# Region labels of the template's seams; OPPOSITE[r] is the label r never binds to.
NO_REGION, UPPER_LIP, LOWER_LIP, UPPER_LID_RIGHT, LOWER_LID_RIGHT, UPPER_LID_LEFT, LOWER_LID_LEFT = range(7)
REGION_NAMES = ("none", "upper lip", "lower lip", "upper eyelid (right)", "lower eyelid (right)",
                "upper eyelid (left)", "lower eyelid (left)")
OPPOSITE = np.array([-1, LOWER_LIP, UPPER_LIP, LOWER_LID_RIGHT, UPPER_LID_RIGHT, LOWER_LID_LEFT, UPPER_LID_LEFT],
                    np.int32)

# Multi-PIE 68 (0-based) of each opening: its two corners, a landmark on its upper rim, its
# labels and how far along the surface from the rim its sides reach (cm). "Right" is the
# subject's right (ICT's -x side).
_OPENINGS = ((60, 64, 62, UPPER_LIP, 2.5), (36, 39, 37, UPPER_LID_RIGHT, 1.2), (42, 45, 44, UPPER_LID_LEFT, 1.2))
_CORNER_MARGIN = 0.04  # of each rim's length at either corner, where both sides meet: no side


def template_regions(vertices: np.ndarray, triangles: np.ndarray, landmarks68: np.ndarray) -> np.ndarray:
    """(n,) int32 region labels of the ICT template's vertices (its own frame, cm): the upper and
    lower lip around the mouth opening, the upper and lower lid of each eye; 0 elsewhere. Each
    opening is a hole of the template's mesh; its rim is split at the corner landmarks, and a vertex
    takes the side of the rim nearest it along the surface (native ``seam_regions``), so the two
    lips never share a triangle however close they come in space."""
    V = np.ascontiguousarray(vertices, np.float64)
    lm = np.asarray(landmarks68, np.int64)
    if lm.shape != (68,) or lm.min() < 0 or lm.max() >= len(V):
        raise InputError(f"the template needs its 68 landmark vertices for the seam regions, got {lm.shape}")
    openings = np.array([(lm[a], lm[b], lm[u], upper, upper + 1) for a, b, u, upper, _ in _OPENINGS], np.int32)
    radii = np.array([r for *_, r in _OPENINGS], np.float64)
    return _native.synthesise.seam_regions(V, np.ascontiguousarray(triangles, np.int32), openings, radii,
                                           _CORNER_MARGIN)


_NATIVE_DEFAULTS = _native.synthesise.SurfaceBindingOptions()


@dataclass(frozen=True)
class BindingOptions:
    """``near_cm``/``far_cm``: the falloff from the fitted surface (centimetres, the template's
    units); ``max_normal_angle_degrees``, ``neighbours``, ``region_rings``, ``trust_cm``,
    ``contact_cm``, ``side_reach_cm`` (0: the pressed-lips rule off): how each vertex chooses its
    triangle and side (native ``SurfaceBindingOptions``); ``still_piece_fraction``: a piece of
    the mesh with fewer of its vertices within ``near_cm`` stays still (0: off)."""
    # The falloff is this module's choice (C++'s own default, 1 to 2 units, is for any data); the rest
    # are the C++ defaults, whose distances are in the template's units, cm.
    near_cm: float = 0.5
    far_cm: float = 1.5
    max_normal_angle_degrees: float = _NATIVE_DEFAULTS.max_normal_angle_degrees
    neighbours: int = _NATIVE_DEFAULTS.neighbours
    region_rings: int = _NATIVE_DEFAULTS.region_rings
    trust_cm: float = _NATIVE_DEFAULTS.trust_distance
    contact_cm: float = _NATIVE_DEFAULTS.contact_distance
    side_reach_cm: float = _NATIVE_DEFAULTS.side_reach
    still_piece_fraction: float = _NATIVE_DEFAULTS.still_piece_fraction
    seams: bool = True

    def native(self, cm_per_unit: float) -> _native.synthesise.SurfaceBindingOptions:
        """The C++ options for a mesh of ``cm_per_unit`` (the distances converted to its units)."""
        if not 0 <= self.near_cm < self.far_cm:
            raise InputError(f"binding falloff: need 0 <= near_cm < far_cm, got {self.near_cm}, {self.far_cm}")
        o = _native.synthesise.SurfaceBindingOptions()
        o.near_distance = self.near_cm / cm_per_unit
        o.far_distance = self.far_cm / cm_per_unit
        o.max_normal_angle_degrees = self.max_normal_angle_degrees
        o.neighbours = self.neighbours
        o.region_rings = self.region_rings
        o.trust_distance = self.trust_cm / cm_per_unit
        o.contact_distance = self.contact_cm / cm_per_unit
        o.side_reach = self.side_reach_cm / cm_per_unit
        o.still_piece_fraction = self.still_piece_fraction
        return o


@dataclass
class HeadBinding:
    """corners : (q, 3) int32 template vertices of each user vertex's triangle; barycentric :
    (q, 3); weight : (q,) in [0, 1]; offset : (q,) signed normal distance to the fitted
    surface (mesh units); region : (q,) the seam label each vertex took (``REGION_NAMES``);
    n_template : the template's vertex count (9,409 face area, 11,248 skin of the full head);
    to_mesh : (3, 3) template frame (cm) -> the mesh's frame and units, for displacements;
    report : the registration's and the binding's numbers; fitted : the registered template's
    vertices in the mesh's frame and units (kept in memory only, for measurements)."""
    corners: np.ndarray
    barycentric: np.ndarray
    weight: np.ndarray
    offset: np.ndarray
    region: np.ndarray
    n_template: int
    to_mesh: np.ndarray
    report: dict[str, object] = field(default_factory=dict)
    fitted: np.ndarray | None = field(default=None, repr=False)

    @property
    def n_vertices(self) -> int:
        return len(self.corners)

    def __post_init__(self):
        q = len(self.corners)
        self.corners = np.ascontiguousarray(self.corners, np.int32)
        self.barycentric = np.ascontiguousarray(self.barycentric, np.float64)
        self.weight = np.ascontiguousarray(self.weight, np.float64)
        self.offset = np.ascontiguousarray(self.offset, np.float64)
        self.region = np.ascontiguousarray(self.region, np.int32)
        self.to_mesh = np.ascontiguousarray(self.to_mesh, np.float64)
        shapes = {"corners": (self.corners.shape, (q, 3)), "barycentric": (self.barycentric.shape, (q, 3)),
                  "weight": (self.weight.shape, (q,)), "offset": (self.offset.shape, (q,)),
                  "region": (self.region.shape, (q,)), "to_mesh": (self.to_mesh.shape, (3, 3))}
        for name, (got, want) in shapes.items():
            if got != want:
                raise InputError(f"a head binding's {name} has shape {got}, expected {want}")
        if q and (self.corners.min() < 0 or self.corners.max() >= self.n_template):
            raise InputError(f"a head binding's corners index outside the template's {self.n_template} vertices")
        if not (np.isfinite(self.barycentric).all() and np.isfinite(self.weight).all()
                and np.isfinite(self.to_mesh).all()):
            raise InputError("a head binding has NaN or infinite values")

    def transfer(self, displacements: np.ndarray, linear: np.ndarray | None = None) -> np.ndarray:
        """(K, q, 3) float32: the user vertices' displacements for ``displacements`` of the template's
        vertices ((K, n, 3) or (n, 3), cm, template frame; n may be the face area's 9,409 or the
        full head's 26,719: a model covering fewer vertices than the template leaves the rest
        still, more are ignored). ``linear``: (3, 3) applied after ``to_mesh`` (e.g. world ->
        object), default none."""
        D = np.asarray(displacements, np.float32)
        single = D.ndim == 2
        if single:
            D = D[None]
        if D.ndim != 3 or D.shape[2] != 3 or D.shape[1] == 0:
            raise InputError(f"displacements must be (K, n, 3) or (n, 3), got shape {np.shape(displacements)}")
        if D.shape[1] > self.n_template:
            D = D[:, :self.n_template]
        L = self.to_mesh if linear is None else np.asarray(linear, np.float64) @ self.to_mesh
        out = _native.synthesise.transfer_through_binding(
            self.corners, self.barycentric, self.weight,
            np.ascontiguousarray(D.reshape(D.shape[0], -1)), np.ascontiguousarray(L))
        out = out.reshape(D.shape[0], self.n_vertices, 3)
        return out[0] if single else out


def bind_to_fitted(mesh_vertices: np.ndarray, mesh_triangles: np.ndarray, fitted_vertices: np.ndarray,
                   template_triangles: np.ndarray, regions: np.ndarray | None, cm_per_unit: float,
                   options: BindingOptions | None = None):
    """The native binding of a mesh's vertices to a fitted template surface (both in the mesh's
    frame and units). Returns the native SurfaceBinding."""
    o = options or BindingOptions()
    surface = _native.register.Surface(np.ascontiguousarray(fitted_vertices, np.float64),
                                       np.ascontiguousarray(template_triangles, np.int32))
    labels = np.zeros(0, np.int32) if regions is None or not o.seams else np.ascontiguousarray(regions, np.int32)
    return _native.synthesise.bind_to_surface(surface, np.ascontiguousarray(mesh_vertices, np.float64),
                                             np.ascontiguousarray(mesh_triangles, np.int32), labels, OPPOSITE,
                                             o.native(cm_per_unit))


def bind_head(mesh: Mesh, template, landmarks: np.ndarray | None = None, registration_options=None,
              options: BindingOptions | None = None) -> HeadBinding:
    """Register ``template`` (a RegistrationTemplate with the ICT 68 landmarks) onto ``mesh`` (any
    topology and units, e.g. a Blender object's vertices in world space) and bind every vertex of
    ``mesh`` to the fitted surface. ``landmarks``: optional (68, 3) points on the mesh (its units),
    NaN rows for missing ones. ``registration_options``: RegistrationOptions (default: its defaults
    with ``threads=0``). Raises InputError naming the mesh for an empty or non-finite mesh,
    or a registration that cannot start."""
    from ..registration import RegistrationOptions, register_scan
    where = mesh.source or "the mesh"
    if mesh.n_vertices == 0 or mesh.n_faces == 0:
        raise InputError(f"{where}: the mesh is empty; a head to bind needs vertices and faces", path=where)
    if not np.isfinite(mesh.vertices).all():
        raise InputError(f"{where}: the mesh has NaN or infinite vertex coordinates", path=where)
    # One interactive registration: all the cores this process may use (results do not depend on it).
    reg = register_scan(mesh, template, landmarks, registration_options or RegistrationOptions(threads=0))
    cm_per_unit = float(reg.report["units"]["cm_per_unit"])
    lm = template.landmarks.get("ibug68")
    regions = (template_regions(template.mesh.vertices, template.triangles(), lm)
               if lm is not None and len(lm) == IBUG68_POINTS else None)
    try:
        sb = bind_to_fitted(mesh.vertices, mesh.triangles(), reg.vertices, template.triangles(), regions,
                            cm_per_unit, options)
    except ValueError as e:
        raise InputError(f"{where}: {e}", path=where) from e
    corners = template.triangles()[np.asarray(sb.triangles)]
    weight = np.asarray(sb.weight)
    inlier = reg.report.get("surface_distance_mm", {}).get("inliers", {})
    report = {"registration": {k: reg.report[k] for k in ("units", "initial_pose", "seconds_total", "pose")
                               if k in reg.report},
              "registration_surface_distance_mm": inlier,
              "template": getattr(template, "name", ""), "template_vertices": int(template.n_vertices),
              "vertices": int(mesh.n_vertices), "moving": int((weight > 0).sum()),
              "still": int((weight == 0).sum()), "region_constrained": int(sb.n_region_constrained),
              "seam_ambiguous": int(sb.n_ambiguous), "seam_side_from_mesh": int(sb.n_side_from_mesh),
              "still_pieces": int(sb.n_still_pieces),
              "normal_compatible": float(np.asarray(sb.normal_compatible).mean())}
    return HeadBinding(corners, sb.barycentric, weight, sb.offset, sb.region, int(template.n_vertices),
                       reg.scale * reg.rotation / cm_per_unit, report, fitted=reg.vertices)


def head_template(region: str = "face", model=None):
    """The registration template of a bound head: ``"face"`` the ICT face area (9,409 vertices),
    ``"head"`` the face with the head and neck (11,248: the skin of the full head, without the
    mouth and eye sockets, teeth or eyeballs)."""
    from ..registration import ict_template
    sizes = {"face": FACE_AREA, "head": HEAD_SKIN}
    if region not in sizes:
        raise InputError(f"template region {region!r}: use one of {', '.join(sizes)}")
    return ict_template(model, n_vertices=sizes[region])
