"""The colour cue of registration (issue 11): scan colours from a texture, the joint position + colour
search in the native core, and the non-rigid ICP option that uses it (off by default)."""
import numpy as np
import pytest

from facetensor import _native
from facetensor.errors import InputError
from facetensor.io.mesh import read_mesh
from facetensor.registration import colour

reg = _native.register


def grid(n, size=10.0):
    """An n x n vertex grid in the z = 0 plane, triangulated."""
    x, y = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    V = np.c_[x.ravel(), y.ravel(), np.zeros(n * n)]
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return V, np.r_[np.c_[a, b, d], np.c_[a, d, c]].astype(np.int32)


def test_sample_texture_at_known_uvs():
    # 2 x 2 RGB: top row red, green; bottom row blue, white. v = 0 is the bottom (OBJ).
    image = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)
    uv = np.array([[0.25, 0.75], [0.75, 0.75], [0.25, 0.25], [0.75, 0.25], [0.5, 0.5], [-1.0, 2.0]])
    got = colour.sample_texture(image, uv)
    np.testing.assert_allclose(got[:4], [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    np.testing.assert_allclose(got[4], [0.5, 0.5, 0.5])  # the four pixels' mean
    np.testing.assert_allclose(got[5], [1, 0, 0])  # clamped to the top-left pixel
    grey = colour.sample_texture(np.full((3, 3), 51, np.uint8), uv[:1])
    np.testing.assert_allclose(grey, [[0.2, 0.2, 0.2]])


def test_vertex_colours_from_an_obj_texture(tmp_path):
    image = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)
    _native.reconstruct.write_png(str(tmp_path / "skin.png"), image)
    (tmp_path / "face.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd skin.png\n")
    # two triangles sharing vertices 1 and 2, whose UVs differ per corner (a seam): averaged per vertex
    (tmp_path / "face.obj").write_text(
        "mtllib face.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
        "vt 0.25 0.75\nvt 0.75 0.75\nvt 0.25 0.25\nvt 0.75 0.25\n"
        "usemtl m\nf 1/1 2/2 3/3\nf 2/4 4/4 3/1\n")
    mesh = read_mesh(str(tmp_path / "face.obj"))
    assert colour.texture_path(mesh.source) == str(tmp_path / "skin.png")
    C = colour.vertex_colours(mesh)
    np.testing.assert_allclose(C, [[1, 0, 0], [0.5, 1, 0.5], [0.5, 0, 0.5], [1, 1, 1]])
    (tmp_path / "face.mtl").write_text("newmtl m\nmap_Kd gone.png\n")
    with pytest.raises(FileNotFoundError, match="gone.png"):
        colour.vertex_colours(mesh)


def test_with_texture_colours_keeps_what_it_cannot_read_and_says_why(tmp_path):
    (tmp_path / "face.mtl").write_text("newmtl m\nmap_Kd gone.png\n")
    (tmp_path / "face.obj").write_text("mtllib face.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                                       "vt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    mesh = read_mesh(str(tmp_path / "face.obj"))
    same, note = colour.with_texture_colours(mesh)
    assert same is mesh and "its texture was not read" in note and "gone.png" in note
    _native.reconstruct.write_png(str(tmp_path / "gone.png"), np.full((2, 2, 3), 128, np.uint8))
    coloured, note = colour.with_texture_colours(mesh)
    assert note == "" and coloured.colors.dtype == np.float32
    np.testing.assert_allclose(coloured.colors, 128 / 255, atol=1e-6)
    kept, note = colour.with_texture_colours(coloured)  # colours already: kept as they are
    assert kept is coloured and note == ""
    (tmp_path / "face.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")  # no UVs: nothing to sample
    plain = read_mesh(str(tmp_path / "face.obj"))
    kept, note = colour.with_texture_colours(plain)
    assert kept is plain and note == ""


def test_joint_search_picks_the_partner_of_the_same_colour():
    # Two candidates; position alone prefers a (0.1 away) over b (0.3 away); b has the query's colour.
    points = np.array([[0.1, 0, 0], [-0.3, 0, 0], [5, 5, 5]])
    colours = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, 0, 1.0]])
    tree = reg.NearestNeighbours(points)
    query, query_colour = np.zeros((1, 3)), np.array([[0, 0, 1.0]])
    assert tree.query(query)[0][0, 0] == 0
    assert tree.query_with_colour(colours, query, query_colour, 0.0)[0][0, 0] == 0
    idx, d2 = tree.query_with_colour(colours, query, query_colour, 1.0)
    assert idx[0, 0] == 1 and d2[0, 0] == pytest.approx(0.09)


def test_joint_search_matches_brute_force():
    rng = np.random.default_rng(3)
    P, C = rng.normal(size=(700, 3)), rng.uniform(size=(700, 3))
    Q, QC = rng.normal(size=(90, 3)), rng.uniform(size=(90, 3))
    w = 0.8
    idx, d2 = reg.NearestNeighbours(P).query_with_colour(C, Q, QC, w, k=4, threads=2)
    full = ((Q[:, None] - P[None]) ** 2).sum(2) + w * w * ((QC[:, None] - C[None]) ** 2).sum(2)
    want = np.argsort(full, axis=1, kind="stable")[:, :4]
    np.testing.assert_array_equal(idx, want)
    np.testing.assert_allclose(d2, np.take_along_axis(full, want, 1), rtol=1e-12)


def stripes(V, shift=0.0):
    """A colour that varies along x (period 4) and not along y: it fixes where along x a point is."""
    phase = 2 * np.pi * (V[:, 0] - shift) / 4.0
    return np.c_[0.5 + 0.5 * np.sin(phase), 0.5 + 0.5 * np.cos(phase), np.full(len(V), 0.5)]


def nonrigid(V, T, surf, **values):
    o = reg.NonrigidIcpOptions()
    o.stages = [reg.NonrigidStage(10.0, 0.0, 10), reg.NonrigidStage(2.0, 0.0, 10)]
    for k, v in values.items():
        setattr(o, k, v)
    return reg.nonrigid_icp(V, T, surf, None, None, o)


def test_colour_cue_moves_the_template_along_a_flat_surface():
    # A flat scan with a pattern slid 0.6 along x: geometry says nothing (the template already lies on
    # it), the colour says where each vertex's skin went.
    V, T = grid(21, 10.0)
    S, ST = grid(81, 14.0)
    S = S - [2.0, 2.0, 0.0]
    surf = reg.Surface(S, ST)
    plain = nonrigid(V, T, surf)
    np.testing.assert_allclose(plain.vertices, V, atol=1e-6)
    cued = nonrigid(V, T, surf, colour_weight=5.0, template_colours=stripes(V), scan_colours=stripes(S, 0.6))
    inner = (V[:, 0] > 2) & (V[:, 0] < 8) & (V[:, 1] > 2) & (V[:, 1] < 8)
    shift = cued.vertices[inner] - V[inner]
    np.testing.assert_allclose(shift[:, 0], 0.6, atol=0.01)
    assert np.abs(shift[:, 1:]).max() < 1e-6


def test_colour_weight_zero_is_todays_result():
    V, T = grid(15, 10.0)
    S, ST = grid(40, 12.0)
    S = S - [1.0, 1.0, 0.0]
    S[:, 2] = 0.3 * np.sin(S[:, 0] / 2) * np.cos(S[:, 1] / 3)
    surf = reg.Surface(S, ST)
    today = nonrigid(V, T, surf)
    zero = nonrigid(V, T, surf, colour_weight=0.0)
    given = nonrigid(V, T, surf, colour_weight=0.0, template_colours=stripes(V), scan_colours=stripes(S))
    for r in (zero, given):
        np.testing.assert_array_equal(r.vertices, today.vertices)
        np.testing.assert_array_equal(r.inlier_mask, today.inlier_mask)


def test_bad_colours_are_refused():
    V, T = grid(6)
    surf = reg.Surface(V, T)
    good = stripes(V)
    bad_nan = good.copy()
    bad_nan[3, 1] = np.nan
    with pytest.raises(ValueError, match="template's colours must be 36 x c"):
        nonrigid(V, T, surf, colour_weight=1.0, template_colours=good[:5], scan_colours=good)
    with pytest.raises(ValueError, match="scan's colours.*not finite|scan's colours.*NaN|scan's colours"):
        nonrigid(V, T, surf, colour_weight=1.0, template_colours=good, scan_colours=bad_nan)
    with pytest.raises(ValueError, match="channels"):
        nonrigid(V, T, surf, colour_weight=1.0, template_colours=good, scan_colours=good[:, :2])
    with pytest.raises(ValueError, match="colour_weight"):
        nonrigid(V, T, surf, colour_weight=-1.0)
    tree = reg.NearestNeighbours(V)
    with pytest.raises(ValueError, match="queries' colours"):
        tree.query_with_colour(good, V[:2], good[:3], 1.0)
    with pytest.raises(InputError, match="row 3 is not finite"):
        colour.check_colours(bad_nan, 36, "the colours")
    with pytest.raises(InputError, match=r"must be 36 x 3"):
        colour.check_colours(good[:, :2], 36, "the colours")


@pytest.fixture(scope="module")
def coloured_person(ict_path):
    """A SIMULATED subject, neutral and smiling, scanned on its own each, with a skin texture that moves
    with the skin (facetensor_lab.consistency.with_skin_colour)."""
    from dataclasses import replace

    from facetensor.data import ict as ictmod
    from facetensor.registration import ict_template
    from facetensor_lab import consistency as cons
    model = ictmod.load_ict(ict_path)
    template = ict_template(model)
    subject = cons.simulated_subject(model, template.triangles(), template.n_vertices, seed=5, expressions=["smile"])
    params = replace(cons.SCAN_PARAMS, target_vertices=8000)
    scans = cons.with_skin_colour(cons.simulated_scans(subject, template.mesh, seed=5, params=params), subject)
    return template, scans


def test_register_subject_with_and_without_the_colour_cue(coloured_person):
    from dataclasses import replace

    from facetensor.registration import RegistrationOptions, register_scan, register_subject
    from facetensor_lab import consistency as cons
    template, scans = coloured_person
    meshes = [scans["NE"].mesh, scans["smile"].mesh]
    assert meshes[0].colors is not None and meshes[0].colors.shape == (meshes[0].n_vertices, 3)
    plain = register_subject([replace(m, colors=None) for m in meshes], template,
                             options=RegistrationOptions(units="cm"))
    zero = register_subject(meshes, template, options=RegistrationOptions(units="cm", colour_weight=0.0))
    np.testing.assert_array_equal(zero[1].vertices, plain[1].vertices)  # the cue off: today's result
    assert not any(c.startswith("colour") for c in zero[1].report["cues"])
    cued = register_subject(meshes, template, options=RegistrationOptions(units="cm", colour_weight=3.0))
    assert any(c.startswith("colour: joint position + colour") for c in cued[1].report["cues"])
    assert cued[0].report["subject"]["colour"].startswith("sampled onto the template")
    np.testing.assert_array_equal(cued[0].vertices, plain[0].vertices)  # the neutral is registered as before
    drift = {name: cons.simulated_drift_mm(r[0].vertices, r[1].vertices, scans["NE"], scans["smile"])[0].mean()
             for name, r in (("plain", plain), ("colour", cued))}
    assert drift["colour"] < 1.0 and not np.array_equal(cued[1].vertices, plain[1].vertices), drift
    # template colours against a scan without any: refused, naming the scan
    bare = replace(meshes[1], colors=None, source="bare-scan")
    with pytest.raises(InputError, match="bare-scan: colour_weight > 0 but the scan has no vertex colours"):
        register_scan(bare, template, options=RegistrationOptions(units="cm", colour_weight=3.0),
                      template_colours=np.full((template.n_vertices, 3), 0.5))
    with pytest.raises(InputError, match="the template's colours: row 0 is not finite"):
        register_scan(meshes[1], template, options=RegistrationOptions(units="cm", colour_weight=3.0),
                      template_colours=np.full((template.n_vertices, 3), np.nan))
