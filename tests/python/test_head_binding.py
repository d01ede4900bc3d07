"""Binding a head of another topology to the ICT template (facetensor.synthesise.binding), on the
template itself and on SIMULATED re-tessellated heads with known correspondence."""
import numpy as np
import pytest

from facetensor.data import arkit
from facetensor.data import ict as ictmod
from facetensor.errors import InputError
from facetensor.io.mesh import Mesh
from facetensor.registration import ict_template
from facetensor.synthesise import binding as hb
from facetensor_lab import head_binding as lab


@pytest.fixture(scope="module")
def model(ict_path):
    return ictmod.load_ict(ict_path)


@pytest.fixture(scope="module")
def template(model):
    return ict_template(model)


def test_binding_is_exact_on_the_template_itself(model, template):
    """Each template vertex binds to itself (one barycentric weight 1): the transfer is the model's."""
    V, T = template.mesh.vertices, template.triangles()
    regions = hb.template_regions(V, T, template.landmarks["ibug68"])
    sb = hb.bind_to_fitted(V, T, V, T, regions, 1.0)
    corners = T[np.asarray(sb.triangles)]
    b = hb.HeadBinding(corners, sb.barycentric, sb.weight, sb.offset, sb.region, template.n_vertices, np.eye(3))
    D = np.stack([model.expression_delta(e)[: template.n_vertices] for e in ("jawOpen", "eyeBlink_L")])
    np.testing.assert_allclose(b.transfer(D), D, atol=1e-6)
    assert (b.weight == 1).all() and np.abs(b.offset).max() < 1e-9
    # the full-head displacement (26,719 vertices) is read for the first 9,409 only
    np.testing.assert_allclose(b.transfer(model.expression_delta("jawOpen")), D[0], atol=1e-6)


def test_regions_label_lips_and_eyelids(template):
    labels = hb.template_regions(template.mesh.vertices, template.triangles(), template.landmarks["ibug68"])
    lm = template.landmarks["ibug68"]
    assert labels[lm[62]] == hb.UPPER_LIP and labels[lm[66]] == hb.LOWER_LIP  # inner lip midpoints
    assert labels[lm[51]] == hb.UPPER_LIP and labels[lm[57]] == hb.LOWER_LIP  # outer lip midpoints
    assert labels[lm[37]] == hb.UPPER_LID_RIGHT and labels[lm[41]] == hb.LOWER_LID_RIGHT
    assert labels[lm[44]] == hb.UPPER_LID_LEFT and labels[lm[46]] == hb.LOWER_LID_LEFT
    assert labels[lm[30]] == hb.NO_REGION  # the nose tip
    assert (hb.OPPOSITE[hb.OPPOSITE[1:]] == np.arange(1, 7)).all()
    # reached along the surface from each opening's rim: no triangle has corners on both sides,
    # though the lips touch in space
    L = labels[template.triangles()]
    for upper in (hb.UPPER_LIP, hb.UPPER_LID_RIGHT, hb.UPPER_LID_LEFT):
        assert not ((L == upper).any(1) & (L == hb.OPPOSITE[upper]).any(1)).any()
        assert (labels == upper).sum() > 150 and (labels == hb.OPPOSITE[upper]).sum() > 150


def test_no_flips_on_a_retessellated_head(model, template):
    """A head of another topology (re-tessellated, posed, in mm), one on which the binding of
    before (side from the normal-preferred triangle, lips labelled above/below a line) flipped a
    lip vertex (2 as it counted flips then): no vertex follows the opposite lip or eyelid; errors
    against the truth in mm."""
    m = lab.measure(model, template, target_vertices=5000, seed=6)
    assert m.seam_vertices > 150
    assert m.flips == 0 and m.flips_lips == 0 and m.flips_eyelids == 0
    assert m.contact_vertices > 0  # where the lips touch: either side is true, counted apart
    assert m.lips_mm.mean_mm < m.lips_mm_nearest_vertex.mean_mm
    assert m.face_mm.p95_mm < 1.0 and m.lips_mm.p95_mm < 2.0


def test_pressed_lips_follow_their_own_side_where_the_mesh_keeps_them_apart(model, template):
    """An artist-like head (the template subdivided: its openings kept, another identity, posed, mm)
    whose closed lips touch: where the fit cannot tell the sides (both within 0.5 mm), the head's own
    mesh does. No seam vertex follows the other side, the pressed-together ones included; without
    that rule (side_reach_cm=0) some did."""
    m = lab.measure(model, template, seed=0, head="subdivided")
    assert m.contact_vertices > 1000 and m.seam_vertices > 3000
    assert m.flips == 0 and m.flips_contact == 0
    assert m.report["seam_side_from_mesh"] > 0
    fit_only = lab.measure(model, template, seed=0, head="subdivided", options=hb.BindingOptions(side_reach_cm=0))
    assert fit_only.flips_contact > 0 and fit_only.report["seam_side_from_mesh"] == 0
    assert m.lips_mm.mean_mm <= fit_only.lips_mm.mean_mm + 1e-6


def test_falloff_and_still_pieces(model, template):
    """A separate piece far from the face (an accessory) stays still; a vertex between near and far
    gets a weight between 0 and 1; vertices on the face move fully."""
    V, T = template.mesh.vertices, template.triangles()
    face = V[:2000]
    keep = (T < 2000).all(1)
    tri = T[keep]
    far_piece = V[tri[:50].ravel()] + np.array([0.0, 0.0, 20.0])  # 20 cm in front: its own piece
    P = np.concatenate([face, far_piece])
    PT = np.concatenate([tri, 2000 + np.arange(150).reshape(50, 3)]).astype(np.int32)
    lifted = P.copy()
    normal = hb._native.register.vertex_normals(V, T)[10]
    lifted[10] = V[10] + normal * 1.0  # 1 cm off the surface, between near 0.5 and far 1.5
    sb = hb.bind_to_fitted(lifted, PT, V, T, None, 1.0)
    w = np.asarray(sb.weight)
    assert (w[2000:] == 0).all() and sb.n_still_pieces == 50  # 50 separate triangles
    assert 0 < w[10] < 1
    assert (np.delete(w[:2000], 10) == 1).sum() > 1990


def test_bad_input_is_refused(template):
    empty = Mesh(np.zeros((0, 3)), np.zeros(0, np.int32), np.zeros(1, np.int32), source="empty.obj")
    with pytest.raises(InputError, match="empty.obj: the mesh is empty"):
        hb.bind_head(empty, template)
    V = template.mesh.vertices.copy()
    V[3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        hb.bind_head(template.mesh.with_vertices(V, source="nan.obj"), template)
    # no overlap: a small flat patch is not a face
    g = np.stack(np.meshgrid(np.arange(6.0), np.arange(6.0)), -1).reshape(-1, 2) * 0.01
    P = np.c_[g, np.zeros(len(g))]
    quads = [(i * 6 + j, i * 6 + j + 1, (i + 1) * 6 + j + 1, (i + 1) * 6 + j) for i in range(5) for j in range(5)]
    patch = Mesh(P, np.array(quads, np.int32).ravel(), np.arange(0, 4 * 25 + 1, 4, dtype=np.int32),
                 source="patch.obj")
    with pytest.raises(InputError, match="patch.obj"):
        hb.bind_head(patch, template)
    with pytest.raises(InputError, match="near_cm < far_cm"):
        hb.BindingOptions(near_cm=2, far_cm=1).native(1.0)


def test_arkit_names(model):
    shapes = arkit.arkit_shapes(model.expression_names)
    assert len(shapes) == 51 and "tongueOut" not in shapes
    assert shapes["eyeBlinkLeft"] == ("eyeBlink_L",) and shapes["jawOpen"] == ("jawOpen",)
    assert shapes["mouthLeft"] == ("mouthLeft",) and shapes["browInnerUp"] == ("browInnerUp_L", "browInnerUp_R")
    assert all(n in arkit.ARKIT_NAMES for n in shapes)
    assert arkit.mirror("eyeBlinkLeft") == "eyeBlinkRight" and arkit.mirror("jawOpen") == "jawOpen"
    # ICT's _L is the subject's left, +x on the ICT head (facing +z, y up): ARKit's "Left"
    N = model.neutral.vertices
    for name in ("eyeBlink_L", "mouthSmile_L", "browDown_L"):
        motion = np.linalg.norm(model.expression_delta(name), axis=1)
        assert (N[:, 0] * motion).sum() / motion.sum() > 1.0


def test_bind_head_on_the_template_topology_itself(model, template):
    """The ICT face mesh itself (quads, another identity, metres, rotated and moved) through the whole
    pipeline: every vertex follows, and an expression comes back as the model has it, in metres."""
    rng = np.random.default_rng(7)
    V = model.compose(0.5 * rng.standard_normal(model.n_identity), n_vertices=template.n_vertices)
    c, s = np.cos(0.4), np.sin(0.4)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    head = template.mesh.with_vertices(V @ R.T * 0.01 + [0.2, 0.0, 1.5], source="quad head")
    assert (head.face_sizes() == 4).any()
    b = hb.bind_head(head, template)
    assert b.report["still"] == 0 and b.report["registration"]["units"]["name"] == "m"
    D = model.expression_delta("jawOpen")[: template.n_vertices]
    err_mm = np.linalg.norm(b.transfer(D) - D @ R.T * 0.01, axis=1) * 1000
    assert err_mm.mean() < 0.2 and np.percentile(err_mm, 95) < 0.5


def test_the_binding_is_the_same_for_any_thread_count(model, template):
    mesh, _, _ = lab.simulated_head(model, template, target_vertices=6000, seed=6)
    V, T = template.mesh.vertices, template.triangles()
    surface = hb._native.register.Surface(V * 10.0, T)  # the template as "fitted", mm like the head
    labels = hb.template_regions(V, T, template.landmarks["ibug68"])
    out = []
    for threads in (1, 2, 3):
        o = hb.BindingOptions().native(0.1)
        o.threads = threads
        out.append(hb._native.synthesise.bind_to_surface(surface, mesh.vertices, mesh.triangles(), labels,
                                                         hb.OPPOSITE, o))
    for b in out[1:]:
        assert np.array_equal(np.asarray(b.triangles), np.asarray(out[0].triangles))
        assert np.array_equal(b.barycentric, out[0].barycentric) and np.array_equal(b.weight, out[0].weight)
