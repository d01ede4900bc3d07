"""Landmark sets, Procrustes, the thin-plate spline and expression transfer."""
import numpy as np
import pytest

from facetensor import _native
from facetensor.data.ict import load_ict
from facetensor.data.landmark_sets import LANDMARK_SETS, RIM_ANCHORS, SET_33, SET_43, landmark_indices
from facetensor.synthesise.landmark_transfer import LandmarkTransfer, dense_transfer_field
from facetensor_lab.simulate import simulate

from ..data_paths import shared_data


def rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_landmark_sets_are_well_formed():
    assert len(SET_33) == 33 and len(SET_43) == 43 and SET_43[:33] == SET_33
    for lms in LANDMARK_SETS.values():
        assert len({lm.vertex for lm in lms}) == len(lms) and len({lm.name for lm in lms}) == len(lms)
        assert all(0 <= lm.vertex < 9409 and lm.reason for lm in lms)
    assert not set(RIM_ANCHORS) & set(landmark_indices("43"))
    with pytest.raises(ValueError, match="unknown landmark set"):
        landmark_indices("68")


def test_landmark_pairs_are_mirror_images(ict_path):
    V = load_ict(ict_path).neutral.vertices
    by_name = {lm.name: V[lm.vertex] for lm in SET_43}
    for name, p in by_name.items():
        if name.endswith("_r"):
            q = by_name[name[:-2] + "_l"]
            np.testing.assert_allclose(p * [-1, 1, 1], q, atol=0.05)  # cm
        elif not name.endswith("_l"):
            assert abs(p[0]) < 0.05  # on the midline


def test_procrustes_recovers_a_similarity():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(20, 3))
    R, s, t = rotation(rng), 1.7, np.array([1.0, -2.0, 0.5])
    dst = s * src @ R.T + t
    p = _native.register.procrustes(src, dst, True)
    np.testing.assert_allclose(p.transform.R, R, atol=1e-10)
    assert p.transform.s == pytest.approx(s) and p.rms < 1e-10
    np.testing.assert_allclose(p.transform.t, t, atol=1e-10)
    assert _native.register.procrustes(src, dst, False).transform.s == 1.0
    with pytest.raises(ValueError, match="collinear"):
        _native.register.procrustes(np.outer(np.arange(5.0), [1, 2, 3]), src[:5], True)
    with pytest.raises(ValueError, match="same size"):
        _native.register.procrustes(src, dst[:10], True)


def test_thin_plate_spline_interpolates_and_reproduces_affine_fields():
    rng = np.random.default_rng(1)
    C, Q = rng.normal(size=(12, 3)), rng.normal(size=(200, 3))
    tps = _native.synthesise.ThinPlateSpline(C, np.vstack([C, Q]), 0.0)
    values = rng.normal(size=(12, 3))
    out = tps.apply(values)
    assert out.dtype == np.float32 and out.shape == (212, 3)
    np.testing.assert_allclose(out[:12], values, atol=1e-5)  # exact at the landmarks
    A, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    affine = tps.apply(C @ A.T + b)  # an affine field is reproduced everywhere
    np.testing.assert_allclose(affine[12:], Q @ A.T + b, atol=1e-4)
    np.testing.assert_allclose(tps.apply(values, 2.5), 2.5 * out, rtol=1e-5)
    smooth = _native.synthesise.ThinPlateSpline(C, C, 10.0).apply(values)
    assert np.abs(smooth - values).max() > 1e-3  # regularised: no longer exact


@pytest.mark.parametrize("controls,message", [
    (np.r_[np.eye(3), [[0, 0, 0]], [[1, 0, 0]]], "same place"),
    (np.c_[np.arange(6.0), 2 * np.arange(6.0), np.zeros(6)] + [0, 0, 0], "collinear"),
    (np.c_[np.random.default_rng(2).normal(size=(8, 2)), np.zeros(8)], "coplanar"),
    (np.eye(3), "at least 4"),
])
def test_thin_plate_spline_bad_landmarks(controls, message):
    with pytest.raises(ValueError, match=message):
        _native.synthesise.ThinPlateSpline(controls, np.zeros((5, 3)), 0.0)
    nan = np.random.default_rng(3).normal(size=(6, 3))
    nan[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        _native.synthesise.ThinPlateSpline(nan, np.zeros((5, 3)), 0.0)


@pytest.fixture(scope="module")
def faces(ict_path):
    return simulate(load_ict(ict_path), n_subjects=3, seed=0, expressions=["HA"], levels=(4,), crop="face").vertices


def test_transfer_moves_landmarks_as_the_source_did(faces):
    src_ne, src_ha, tgt = faces[0], faces[1], faces[2]
    rng = np.random.default_rng(4)
    R = rotation(rng)
    turned = 1.3 * tgt @ R.T + 5.0  # a turned, larger target: displacements follow
    lt = LandmarkTransfer(turned, "33")
    field = lt.field(src_ne, src_ha)
    want = 1.3 * (src_ha - src_ne)[lt.indices] @ R.T
    sim = _native.register.procrustes(src_ne[lt.indices], turned[lt.indices], True)
    np.testing.assert_allclose(field[lt.indices], (src_ha - src_ne)[lt.indices] @ (sim.transform.s * sim.transform.R).T,
                               atol=1e-5)
    assert np.abs(field[lt.indices] - want).max() < 0.2 * np.abs(want).max()  # close to the true similarity
    np.testing.assert_allclose(lt.synthesise(field, 0.0), turned, atol=1e-4)
    np.testing.assert_allclose(lt.synthesise(field, 2.0) - turned, 2 * field, atol=1e-4)  # caricature


def test_rim_anchors_keep_the_field_local(faces):
    ne, ha = faces[0], faces[1]
    plain = LandmarkTransfer(ne, "43")
    anchored = LandmarkTransfer(ne, "43", anchors="rim")
    def err(lt):
        return np.linalg.norm(lt.synthesise(lt.field(ne, ha)) - ha, axis=1).mean()

    assert err(anchored) < 0.5 * err(plain)  # onto itself: the anchors remove the rim's drift
    np.testing.assert_allclose(anchored.field(ne, ha)[list(RIM_ANCHORS)], 0, atol=1e-5)


def test_dense_transfer_and_bad_input(faces):
    ne, ha, tgt = faces[0], faces[1], faces[2]
    np.testing.assert_allclose(dense_transfer_field(ne, ha, ne), ha - ne, atol=1e-5)
    with pytest.raises(ValueError, match="correspondence"):
        dense_transfer_field(ne, ha, tgt[:100])
    with pytest.raises(ValueError, match="outside the mesh"):
        LandmarkTransfer(tgt, [1, 2, 3, 99999])
    with pytest.raises(ValueError, match="more than one landmark"):
        LandmarkTransfer(tgt, [1, 2, 3, 3, 4])
    far = tgt[landmark_indices("33")] + [0, 0, 5.0]
    with pytest.raises(ValueError, match="outside the mesh"):
        LandmarkTransfer(tgt, far)
    lt = LandmarkTransfer(tgt, tgt[landmark_indices("33")] + 0.01)  # points near the surface are fine
    assert lt.n_landmarks == 33
    with pytest.raises(ValueError, match="33 landmarks"):
        lt.landmark_displacements(ne[:43], ha[:43])
    with pytest.raises(ValueError, match="alignment"):
        lt.field(ne, ha, align="affine")
    bad = ne.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        LandmarkTransfer(bad, "33")


def test_local_frames_follow_a_rigid_motion_exactly(faces):
    ne, ha = faces[0].astype(np.float64), faces[1].astype(np.float64)
    R = rotation(np.random.default_rng(7))
    lt = LandmarkTransfer(0.8 * ne @ R.T + 2.0, "43")
    local = lt.landmark_displacements(ne[lt.indices], ha[lt.indices], "local")
    np.testing.assert_allclose(local, 0.8 * (ha - ne)[lt.indices] @ R.T, atol=1e-6)


def test_landmark_files(tmp_path):
    from facetensor.io.landmarks import read_landmarks

    (tmp_path / "idx.txt").write_text("# my set\nvertex\n268\n1914\n\n1401 # inner brow\n")
    np.testing.assert_array_equal(read_landmarks(tmp_path / "idx.txt"), [268, 1914, 1401])
    (tmp_path / "pts.csv").write_text("x,y,z\n1,2,3\n4.5, 5, 6\n")
    np.testing.assert_allclose(read_landmarks(tmp_path / "pts.csv"), [[1, 2, 3], [4.5, 5, 6]])
    (tmp_path / "a.json").write_text('{"vertices": [1, 2, 3]}')
    np.testing.assert_array_equal(read_landmarks(tmp_path / "a.json"), [1, 2, 3])
    (tmp_path / "b.json").write_text("[[0, 0, 1], [0, 1, 0]]")
    assert read_landmarks(tmp_path / "b.json").shape == (2, 3)
    for name, text, message in [("mixed.txt", "1\n2 3 4\n", "line 2 has 3 values"),
                                ("words.txt", "1\n2\nthree\n", "line 3 is not numbers"),
                                ("neg.txt", "1\n-4\n", "line 2 is not a vertex index"),
                                ("nan.csv", "1,2,3\nnan,2,3\n", "line 2 has one coordinate missing"),
                                ("empty.txt", "# nothing\n", "no landmarks"),
                                ("bad.json", "{not json", "not valid JSON"),
                                ("obj.json", '{"names": ["a"]}', "expected a list")]:
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError, match=message) as err:
            read_landmarks(tmp_path / name)
        assert name in str(err.value)
    with pytest.raises(FileNotFoundError, match="no such landmark file"):
        read_landmarks(tmp_path / "none.txt")


def test_transfer_takes_a_landmark_file(faces, tmp_path):
    (tmp_path / "mine.txt").write_text("\n".join(map(str, landmark_indices("33"))))
    lt = LandmarkTransfer(faces[2], tmp_path / "mine.txt")
    np.testing.assert_array_equal(lt.indices, landmark_indices("33"))


def test_deformation_transfer(ict_path, faces):
    from facetensor.synthesise.landmark_transfer import DeformationTransfer

    tri = load_ict(ict_path).neutral.crop_prefix(9409).triangles()
    ne, ha, other = (faces[i].astype(np.float64) for i in range(3))
    dt = DeformationTransfer(ne, tri)
    np.testing.assert_allclose(dt.field(ne, ha), ha - ne, atol=1e-4)  # onto itself: exact
    np.testing.assert_allclose(dt.field(other, other), 0, atol=1e-5)  # no change, nothing moves
    onto_other = DeformationTransfer(other, tri).field(ne, ha)
    assert 0.3 < np.linalg.norm(onto_other) / np.linalg.norm(ha - ne) < 3  # a smile of about that size
    with pytest.raises(ValueError, match="correspondence"):
        dt.field(ne[:100], ha[:100])
    with pytest.raises(ValueError, match="outside the mesh"):
        DeformationTransfer(ne, np.array([[0, 1, 99999]]))
    with pytest.raises(ValueError, match="every triangle"):
        DeformationTransfer(np.zeros((3, 3)), np.array([[0, 1, 2]]))


SHARED = shared_data()


def test_data_set_landmark_formats(tmp_path):
    from facetensor.io.landmarks import read_bnd, read_ljson, read_pts

    pts = read_pts(SHARED / "photos" / "einstein.pts")
    assert pts.points.shape == (68, 2) and np.isfinite(pts.points).all()
    assert pts.points[0].tolist() == pytest.approx([357.417253, 308.455774])
    james = read_ljson(SHARED / "scans" / "james" / "james.ljson")
    assert james.points.shape == (68, 3) and len(james.labels["chin"]) == 17
    lenna = read_ljson(SHARED / "photos" / "lenna.ljson", group="pupils")
    assert lenna.points.shape == (2, 2) and set(lenna.labels) == {"left_pupil", "right_pupil"}
    rng = np.random.default_rng(0)
    bnd = tmp_path / "F0001_HA04WH_F3D.bnd"
    bnd.write_text("\n".join(f"{i} {x:.3f} {y:.3f} {z:.3f}" for i, (x, y, z) in
                             enumerate(rng.normal(size=(83, 3)))))
    assert read_bnd(bnd).points.shape == (83, 3)
    bad = [("short.bnd", "1 2 3\n" * 82, "83 points, this one 82"),
           ("count.pts", "version: 1\nn_points: 3\n{\n1 2\n3 4\n}\n", "says 3 points, the file has 2"),
           ("word.pts", "version: 1\nn_points: 1\n{\n1 x\n}\n", "point 1 is not two numbers"),
           ("nohead.pts", "1 2\n", "not an iBUG"),
           ("group.ljson", '{"version": 3, "groups": {"A": {"labels": [], "landmarks": {"points": [[1, 2]]}}}}',
            None)]
    for name, text, message in bad:
        (tmp_path / name).write_text(text)
        reader = {".bnd": read_bnd, ".pts": read_pts, ".ljson": read_ljson}[name[name.index("."):]]
        if message is None:
            with pytest.raises(ValueError, match="no landmark group 'B'"):
                read_ljson(tmp_path / name, group="B")
            continue
        with pytest.raises(ValueError, match=message) as err:
            reader(tmp_path / name)
        assert name in str(err.value)
