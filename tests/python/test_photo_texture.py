"""Texture baking, mirror fill and SH lighting (facetensor.reconstruct.texture / lighting) on
synthetic projections of ICT's neutral face with known cameras."""
import json

import numpy as np
import pytest

from facetensor import _native
from facetensor.data.ict import load_ict
from facetensor.errors import InputError
from facetensor.reconstruct import lighting, texture

rc = _native.reconstruct
SIZE = 512  # texels; the default is 1024, half keeps the tests quick
W = H = 400


@pytest.fixture(scope="module")
def ict(ict_path):
    model = load_ict(ict_path)
    mesh = model.neutral
    return model, mesh, texture.ict_layout(mesh, model.landmarks68)


def yaw_camera(degrees, scale=11.0):
    a = np.radians(degrees)
    yaw = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return rc.Camera(np.diag([1.0, -1.0, -1.0]) @ yaw, scale, [W / 2, H / 2 - 20])


def smooth_photo():
    """A smooth colour field over the pixels: what any texel should read back is its value
    at the texel's projection."""
    y, x = np.mgrid[0:H, 0:W] + 0.5
    rgb = np.stack([128 + 100 * np.sin(x / 40), 128 + 100 * np.cos(y / 35), 40 + 0.4 * x], axis=-1)
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8), rgb / 255.0


def expected_colour(field, pixels):
    """Bilinear sample of the float field at pixel positions (pixel centres at + 0.5)."""
    x = np.clip(pixels[:, 0] - 0.5, 0, W - 1)
    y = np.clip(pixels[:, 1] - 0.5, 0, H - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, W - 1), np.minimum(y0 + 1, H - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    return ((1 - fy) * ((1 - fx) * field[y0, x0] + fx * field[y0, x1])
            + fy * ((1 - fx) * field[y1, x0] + fx * field[y1, x1]))


def vertex_texels(layout):
    """The texel under each baked corner's UV, and that corner's vertex."""
    uv = layout.triangle_uvs.reshape(-1, 2)
    col = np.clip((uv[:, 0] * SIZE).astype(int), 0, SIZE - 1)
    row = np.clip(((1 - uv[:, 1]) * SIZE).astype(int), 0, SIZE - 1)
    return row, col, layout.triangles.reshape(-1)


def test_the_face_tile_mirrors_as_u_to_one_minus_u(ict):
    _, mesh, layout = ict
    error = texture.mirror_uv_error(mesh, layout)
    assert np.mean(error < 1e-4) > 0.99  # 99.75 %: the rest sit on UV seams


def test_bake_reads_the_photo_at_each_visible_texel(ict):
    _, mesh, layout = ict
    photo, field = smooth_photo()
    camera = yaw_camera(0)
    result = texture.texture_face(mesh.vertices, layout, camera, photo, size=SIZE, lighting=False)
    baked = result.baked
    row, col, vertex = vertex_texels(layout)
    seen = np.asarray(baked.observed)[row, col] >= 0.999
    assert seen.sum() > 5000
    pixels = camera.project(mesh.vertices[vertex[seen]])
    want = expected_colour(field, pixels)
    got = np.asarray(baked.colour)[row[seen], col[seen]]
    # a texel centre is within half a texel (a fraction of a pixel here) of the corner's UV
    assert np.percentile(np.abs(got - want).max(axis=1), 95) < 4 / 255
    assert baked.n_observed > 0.5 * baked.n_texels
    assert result.alpha.shape == (SIZE, SIZE) and result.alpha.max() <= 1.0
    report = result.report()
    assert report["size"] == SIZE and report["observed"] == baked.n_observed
    json.dumps(report)


def test_the_z_buffer_hides_what_the_nose_covers(ict):
    _, mesh, layout = ict
    photo, _ = smooth_photo()
    camera = yaw_camera(30)
    R = np.asarray(camera.R)

    def facing_but_unseen(tolerance):
        options = rc.TextureBakeOptions()
        options.size, options.depth_tolerance, options.mirror_fill = SIZE, tolerance, False
        baked = texture.texture_face(mesh.vertices, layout, camera, photo, lighting=False, options=options).baked
        normal = np.asarray(baked.normal).reshape(-1, 3)
        facing = -(normal @ R.T)[:, 2] > 0.5  # would count fully without the visibility test
        return int((facing & (np.asarray(baked.observed).reshape(-1) == 0)).sum())

    hidden, without_test = facing_but_unseen(0.004), facing_but_unseen(1e3)
    assert hidden > 400 and hidden > 3 * without_test  # the rest: the feathered edges


def test_unseen_side_is_filled_from_its_mirror(ict):
    _, mesh, layout = ict
    photo, _ = smooth_photo()
    result = texture.texture_face(mesh.vertices, layout, yaw_camera(70), photo, size=SIZE, lighting=False)
    baked = result.baked
    observed = np.asarray(baked.observed)
    inside = np.asarray(baked.triangle) >= 0
    mirror_inside = inside[:, ::-1]
    taken = inside & mirror_inside & (observed == 0) & (observed[:, ::-1] >= 0.999)
    assert taken.sum() > 2000 and baked.n_mirrored >= taken.sum()
    colour = np.asarray(baked.colour)
    assert np.abs(colour[taken] - colour[:, ::-1][taken]).max() < 1e-5
    assert np.asarray(baked.confidence)[taken].min() > 0.999
    # the albedo is mirrored after the shading came out with each texel's own normal
    lit = texture.texture_face(mesh.vertices, layout, yaw_camera(70), photo, size=SIZE)
    assert np.abs(lit.albedo[taken] - lit.albedo[:, ::-1][taken]).max() < 1e-5
    assert not np.allclose(lit.albedo[taken], lit.colour[taken], atol=1e-3)
    # where neither side saw anything, the skin's median colour
    neither = inside & (observed == 0) & (~mirror_inside | (observed[:, ::-1] == 0))
    if neither.any():
        assert np.allclose(colour[neither], np.asarray(baked.fill_colour), atol=1e-5)
    # without the mirror, those texels are the fill colour too
    options = rc.TextureBakeOptions()
    options.size, options.mirror_fill = SIZE, False
    plain = texture.texture_face(mesh.vertices, layout, yaw_camera(70), photo, lighting=False, options=options).baked
    assert plain.n_mirrored == 0 and plain.n_filled > baked.n_filled


def test_bake_refuses_bad_input(ict):
    _, mesh, layout = ict
    photo, _ = smooth_photo()
    with pytest.raises(InputError, match="vertices must be"):
        texture.texture_face(mesh.vertices[:100], layout, yaw_camera(0), photo, size=SIZE)
    with pytest.raises(InputError, match="rotation"):
        rc.Camera(np.ones((3, 3)), 1.0, [0, 0])
    with pytest.raises(InputError, match="shows none"):  # the face is off the image
        far = yaw_camera(0)
        far.t = [1e5, 1e5]
        texture.texture_face(mesh.vertices, layout, far, photo, size=SIZE,
                             lighting=False)


def random_lighting(rng, second_order=0.0):
    """An ambient term plus one directional light's first-order part, and optionally a
    second-order (3z^2 - 1) term, as SH per unit albedo (9 x 3)."""
    direction = rng.normal(size=3)
    direction[2] = abs(direction[2]) + 0.5  # light from the front half, where the face is
    direction /= np.linalg.norm(direction)
    l = np.zeros((9, 3))
    l[0] = 0.55 / 0.2820948 * np.array([1.0, 0.95, 0.9])
    first = 0.35 / 0.4886025 * np.array([direction[1], direction[2], direction[0]])
    l[1:4] = first[:, None]
    l[6] = second_order
    return l, direction


def test_sh_fit_recovers_known_lighting_with_outliers():
    rng = np.random.default_rng(3)
    normals = rng.normal(size=(20000, 3))
    normals[:, 2] = np.abs(normals[:, 2])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    albedo = np.array([0.6, 0.42, 0.33])

    def with_outliers(l):
        colours = albedo * rc.sh_shading(l, normals.astype(np.float32))
        colours[:600] += 0.4  # highlights
        colours[600:1000] *= 0.2  # cast shadows
        return colours

    l, direction = random_lighting(rng)
    fit = lighting.fit_lighting(with_outliers(l).astype(np.float32), normals, linear=True)
    assert lighting.direction_error_degrees(fit.direction, direction) < 0.5
    l, direction = random_lighting(rng, second_order=0.05)
    colours = with_outliers(l)
    fit = lighting.fit_lighting(colours.astype(np.float32), normals, linear=True)
    assert fit.r2 > 0.9999 and fit.n_used < 20000 - 900
    # the lighting up to the albedo scale the fit cannot tell apart
    scaled = fit.coefficients * fit.albedo / albedo
    assert np.allclose(scaled, l, atol=2e-3 * np.abs(l).max())
    # dividing it out gives the one albedo back; re-lighting gives the colours back
    clean = slice(1000, None)
    unlit = rc.remove_shading(colours[clean].astype(np.float32), normals[clean].astype(np.float32), fit.coefficients)
    assert np.allclose(unlit, fit.albedo, rtol=1e-3)
    lit = rc.apply_lighting(unlit, normals[clean].astype(np.float32), fit.coefficients)
    assert np.allclose(lit, colours[clean], atol=1e-4)
    neutral = rc.apply_lighting(unlit, normals[clean].astype(np.float32), rc.neutral_lighting())
    assert np.allclose(neutral, unlit, atol=1e-6)


def test_sh_fit_on_the_face_normals_of_a_baked_texture(ict):
    """The skin texels' own normals (one face's spread of directions, not a whole sphere)."""
    _, mesh, layout = ict
    photo, _ = smooth_photo()
    baked = texture.texture_face(mesh.vertices, layout, yaw_camera(0), photo, size=SIZE, lighting=False).baked
    skin = baked.texel_values(layout.triangles, layout.skin.astype(np.float32)[:, None]).reshape(-1) > 0.999
    normals = np.asarray(baked.normal).reshape(-1, 3)[skin]
    assert skin.sum() > 10000
    rng = np.random.default_rng(5)
    for _ in range(3):
        l, direction = random_lighting(rng)
        linear = np.array([0.5, 0.35, 0.28]) * rc.sh_shading(l, normals)
        fit = lighting.fit_lighting(lighting.linear_to_srgb(linear), normals)
        assert fit.r2 > 0.999
        assert lighting.direction_error_degrees(fit.direction, direction) < 2.0


def test_skin_mask_leaves_out_eyes_and_lips(ict):
    model, mesh, layout = ict
    lm = model.landmarks68
    assert not layout.skin[lm[36:48]].any() and not layout.skin[lm[48:68]].any()
    assert not layout.skin[lm[17:27]].any() and not layout.skin[lm[31:36]].any()
    assert layout.skin[lm[0:17]].sum() >= 10  # the jaw line is skin
    assert not layout.skin[9409:].any()


def test_texture_step_writes_obj_mtl_and_pngs(ict, tmp_path):
    model, mesh, layout = ict
    photo, _ = smooth_photo()
    report = texture.texture_step(tmp_path, "face", mesh.vertices, yaw_camera(10), photo, size=256,
                                  mesh=mesh, layout=layout)
    files = report["texture"]["files"]
    for key in ("obj", "mtl", "texture", "alpha"):
        assert (tmp_path / files[key].split("/")[-1]).is_file()
    assert rc.read_image(files["texture"]).shape == (256, 256, 3)
    assert rc.read_image(files["alpha"]).shape == (256, 256, 1)
    text = (tmp_path / "face.obj").read_text()
    assert "mtllib face.mtl" in text and "usemtl face" in text
    assert text.count("\nv ") == mesh.n_vertices
    assert "map_Kd face.png" in (tmp_path / "face.mtl").read_text()
    from facetensor.io.mesh import read_mesh
    back = read_mesh(tmp_path / "face.obj")
    assert back.n_vertices == mesh.n_vertices and back.n_faces == mesh.n_faces
    assert report["lighting"]["r2"] > 0 and len(report["lighting"]["coefficients"]) == 9
    json.dumps(report)
