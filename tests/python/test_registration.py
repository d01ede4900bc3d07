"""Scan registration (facetensor.registration) on SIMULATED raw scans with known correspondence."""
import json

import numpy as np
import pytest

from facetensor.data import ict as ictmod
from facetensor.errors import InputError
from facetensor.io.dataset import read_dataset
from facetensor.io.mesh import Mesh, write_mesh
from facetensor.registration import RegistrationOptions, ict_template, register_scan, units_of
from facetensor.registration.batch import RegisteredSet, register_dataset
from facetensor_lab.scan_simulator import correspondence_error_mm, corruption_presets, simulate_scan

SCAN_VERTICES = 12000  # sparser than the template: fast, still a re-tessellation


@pytest.fixture(scope="module")
def model(ict_path):
    return ictmod.load_ict(ict_path)


@pytest.fixture(scope="module")
def template(model):
    return ict_template(model)


def subject_face(model, template, seed, smile=0.6):
    rng = np.random.default_rng(seed)
    e = model.expression_vector({"mouthSmile_L": smile, "mouthSmile_R": smile, "jawOpen": 0.2})
    V = model.compose(rng.normal(size=model.n_identity), e, n_vertices=template.n_vertices)
    return template.mesh.with_vertices(V)


@pytest.fixture(scope="module")
def scan(model, template):
    return simulate_scan(subject_face(model, template, 3), corruption_presets(SCAN_VERTICES)["holes_noise"], seed=4)


def test_units_detection():
    rng = np.random.default_rng(0)
    face_cm = rng.normal(scale=6.0, size=(500, 3))
    for name, per_cm in (("mm", 10.0), ("cm", 1.0), ("m", 0.01)):
        u = units_of(face_cm * per_cm)
        assert u.name == name and u.detected, u
    assert units_of(face_cm, "mm") == ("mm", 0.1, False, "given")
    with pytest.raises(ValueError, match="far from a face"):
        units_of(face_cm * 1e5)
    with pytest.raises(ValueError, match="unknown units"):
        units_of(face_cm, "inch")


def test_register_with_landmarks_meets_the_goal(scan, template):
    lm = template.landmarks["ibug68"]
    r = register_scan(scan.mesh, template, scan.template_truth[lm], RegistrationOptions(units="cm"))
    err, _ = correspondence_error_mm(r.vertices, scan)
    # the goal of the issue for holes + noise: mean <= 0.5 mm, p95 <= 2 mm (in the model's span: see docs)
    assert err.mean() < 0.5 and np.percentile(err, 95) < 2.0, (err.mean(), np.percentile(err, 95))
    rep = r.report
    assert rep["initial_pose"]["method"] == "landmark procrustes"
    assert rep["landmark_error_mm"]["mean"] < 1.0
    assert rep["surface_distance_mm"]["inliers"]["median"] < 0.3
    json.dumps(rep)  # JSON-ready
    # normalised: the pose removed, so it matches the true face up to a similarity near the identity
    truth = scan.template.vertices
    assert np.median(np.linalg.norm(r.normalised - truth, axis=1)) < 0.1 * 1.1 + 0.5  # cm, scale 0.95-1.05
    assert r.residuals_mm.shape == (template.n_vertices,) and r.inlier_mask.mean() > 0.6


def test_register_without_landmarks_and_in_millimetres(scan, template):
    mm = Mesh(scan.mesh.vertices * 10, scan.mesh.face_indices, scan.mesh.face_offsets, source="scan_mm.ply")
    r = register_scan(mm, template)
    assert r.report["units"]["name"] == "mm" and r.report["units"]["detected"]
    assert r.report["initial_pose"]["method"].startswith("landmark-free")
    err, _ = correspondence_error_mm(r.vertices / 10, scan)  # back to the scan's cm
    assert err.mean() < 1.0, err.mean()


def test_rigid_pose_without_scale(model, template):
    from dataclasses import replace
    params = replace(corruption_presets(SCAN_VERTICES)["noise"], scale_range=(1.0, 1.0))  # a scan at true size
    scan = simulate_scan(subject_face(model, template, 7), params, seed=1)
    lm = template.landmarks["ibug68"]
    r = register_scan(scan.mesh, template, scan.to_scan(scan.template.vertices[lm]),
                      RegistrationOptions(units="cm", with_scale=False))
    assert r.scale == 1.0 and r.report["rigid_icp"]["scale"] == 1.0
    err, _ = correspondence_error_mm(r.vertices, scan)
    assert err.mean() < 0.5


def test_register_bad_input(scan, template):
    lm = template.landmarks["ibug68"]
    with pytest.raises(ValueError, match="68 landmarks"):
        register_scan(scan.mesh, template, scan.template_truth[lm][:40])
    nan = scan.mesh.vertices.copy()
    nan[5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        register_scan(Mesh(nan, scan.mesh.face_indices, scan.mesh.face_offsets, source="bad.ply"), template)
    empty = Mesh(np.zeros((0, 3)), np.zeros(0, np.int32), np.zeros(1, np.int32), source="empty.ply")
    with pytest.raises(ValueError, match="empty.ply: the scan mesh is empty"):
        register_scan(empty, template)
    pts = np.full((68, 3), np.nan)
    with pytest.raises(ValueError, match="finite"):
        register_scan(scan.mesh, template, pts)


@pytest.fixture(scope="module")
def dataset_folder(tmp_path_factory, model, template):
    """Three SIMULATED scans with BU-3DFE-style names, landmarks beside them, and one broken file."""
    folder = tmp_path_factory.mktemp("scans")
    lm = template.landmarks["ibug68"]
    for i, (name, smile) in enumerate((("S0001_NE00", 0.0), ("S0001_HA04", 0.7), ("S0002_NE00", 0.0))):
        s = simulate_scan(subject_face(model, template, 10 + i // 2, smile),
                          corruption_presets(8000)["holes_noise"], seed=i)
        write_mesh(folder / f"{name}.ply", s.mesh)
        if name == "S0002_NE00":  # BU-3DFE's 83 points only: registered without landmarks
            (folder / f"{name}.bnd").write_text("".join("1 2 3\n" for _ in range(83)))
        else:
            np.savetxt(folder / f"{name}.csv", s.to_scan(s.template.vertices[lm]), delimiter=",")  # true positions
    (folder / "S0003_NE00.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\n")  # truncated
    return folder


def check_set(result, n_ok=3):
    assert result.faces.shape == (n_ok, 9409, 3) and result.faces.dtype == np.float32
    assert result.subjects == ["S0001", "S0001", "S0002"]
    assert result.expressions == ["HA", "NE", "NE"] and result.levels == [4, 0, 0]  # sorted by name
    assert len(result.failed) == 1 and "S0003_NE00.ply" in result.failed[0][0]
    assert np.isfinite(result.faces).all()
    # the .bnd beside S0002_NE00 cannot be used (83 BU-3DFE points): registered without, and said so
    assert "not used" in result.reports[2].get("landmarks_skipped", "")
    # the same subject's two scans agree away from the mouth far better than two subjects do
    same = np.linalg.norm(result.faces[0] - result.faces[1], axis=1)
    other = np.linalg.norm(result.faces[0] - result.faces[2], axis=1)
    assert np.median(same) < np.median(other)


def test_batch_over_processes_feeds_the_models(dataset_folder, template, tmp_path):
    records = read_dataset(dataset_folder)
    seen = []
    result = register_dataset(records, template, workers=2,
                              progress=lambda d, t, f, e: seen.append((d, t, e is None)))
    assert [d for d, _, _ in seen] == [1, 2, 3, 4] and sum(ok for *_, ok in seen) == 3
    check_set(result)
    path = tmp_path / "set.npz"
    result.save(path)
    back = RegisteredSet.load(path)
    np.testing.assert_array_equal(back.faces, result.faces)
    assert back.subjects == result.subjects and back.failed == result.failed
    # straight into a statistical model: neutral vs happy direction on the registered faces
    from facetensor.model.asm import fit_pca
    pca = fit_pca(back.faces)
    assert pca.variances[0] > 0 and np.isfinite(pca.variances).all()


def test_batch_on_a_local_dask_cluster(dataset_folder, template):
    distributed = pytest.importorskip("distributed")  # a listed test dependency: CI has it
    records = read_dataset(dataset_folder)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        result = register_dataset(records, template, scheduler=c.scheduler_address, progress=None)
    check_set(result)


def test_registered_set_bad_files(tmp_path):
    bad = tmp_path / "x.npz"
    np.savez(bad, faces=np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match="not a facetensor registered set"):
        RegisteredSet.load(bad)
    (tmp_path / "y.npz").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="y.npz"):
        RegisteredSet.load(tmp_path / "y.npz")


def test_the_real_james_scan(template):
    """menpo3d's james: a REAL raw scan (millimetres, holes, 68 landmarks in a non-iBUG group order)."""
    from facetensor.io.landmarks import read_scan_landmarks
    from facetensor.io.mesh import read_mesh
    from tests.data_paths import shared_data
    folder = shared_data() / "scans" / "james"
    scan = read_mesh(folder / "james.obj")
    lm = read_scan_landmarks(folder / "james.ljson")
    # iBUG order: the nose tip (30) is the landmark farthest in front of the eye corners (36, 45)
    assert lm[30, 2] > lm[[36, 45], 2].max()
    r = register_scan(scan, template, lm)
    rep = r.report
    assert rep["units"]["name"] == "mm" and rep["units"]["detected"]
    assert rep["landmark_error_mm"]["mean"] < 4.0, rep["landmark_error_mm"]
    assert rep["surface_distance_mm"]["inliers"]["median"] < 0.5, rep["surface_distance_mm"]
    assert rep["inlier_fraction"] > 0.6
    assert r.vertices.shape == (template.n_vertices, 3)


def test_command_line_register_then_train(dataset_folder, ict_path, tmp_path, capsys):
    """`python -m facetensor register` writes a registered set that `train-asm` reads as --data."""
    from facetensor.cli import main
    out = tmp_path / "registered.npz"
    assert main(["register", "--data", str(dataset_folder), "--ict", ict_path, "--workers", "1",
                 "--out", str(out)]) == 3  # S0003_NE00.ply failed (exit 0 with --allow-failures)
    text = capsys.readouterr()
    assert "registered 3 of 4 scans" in text.out and "S0003_NE00.ply" in text.err
    back = RegisteredSet.load(out)
    assert back.template_mesh is not None and back.template_mesh.n_vertices == 9409
    model = tmp_path / "asm.npz"
    assert main(["train-asm", "--data", str(out), "--out", str(model)]) == 0
    assert model.is_file()


def test_crop_around_landmarks_and_the_43_landmark_set(model, template):
    """A scan with a wide border (a 14 cm crop radius) cropped around its landmarks; the paper's
    43-landmark set drives the pose."""
    scan = simulate_scan(subject_face(model, template, 5), corruption_presets(SCAN_VERTICES)["noise"], seed=2)
    lm = template.landmarks["set43"]
    assert len(lm) == 43 and len(template.landmarks["set33"]) == 33
    pts = scan.to_scan(scan.template.vertices[lm])
    r = register_scan(scan.mesh, template, pts, RegistrationOptions(units="cm", crop_around="landmarks",
                                                                    crop_margin=1.2),
                      landmark_set="set43")
    assert r.report["crop"]["around"] == "landmarks" and r.report["crop"]["removed_vertices"] > 100
    assert r.report["landmarks"]["given"] == 43
    err, idx = correspondence_error_mm(r.vertices, scan)
    near = np.linalg.norm(template.mesh.vertices[idx] - template.mesh.vertices[template.nose_tip], axis=1) < 6
    assert err[near].mean() < 0.5, err[near].mean()  # the face inside the crop is registered
    with pytest.raises(ValueError, match="needs landmarks"):
        register_scan(scan.mesh, template, None, RegistrationOptions(crop_around="landmarks"))
    with pytest.raises(ValueError, match="no landmark set"):
        register_scan(scan.mesh, template, pts, landmark_set="set99")


def test_native_failures_name_the_scan(scan, template):
    # a rejection distance nothing survives: the native step's error, named after the scan file
    far = Mesh(scan.mesh.vertices + [500.0, 0, 0], scan.mesh.face_indices, scan.mesh.face_offsets,
               source="far_away.ply")
    lm = template.landmarks["ibug68"]
    with pytest.raises(InputError, match="far_away.ply: ") as caught:
        register_scan(far, template, template.mesh.vertices[lm],  # landmarks 5 m from the scan
                      RegistrationOptions(units="cm", crop_radius=0))
    assert caught.value.path == "far_away.ply" and str(caught.value).count("far_away.ply") == 1
    # and the Python steps' own errors, named once too
    tiny = Mesh(scan.mesh.vertices * 1e-6, scan.mesh.face_indices, scan.mesh.face_offsets, source="tiny.ply")
    with pytest.raises(InputError, match="tiny.ply: cannot detect units") as caught:
        register_scan(tiny, template)
    assert caught.value.path == "tiny.ply" and str(caught.value).count("tiny.ply") == 1


def test_landmark_free_registration_of_a_scan_in_any_orientation(model, template):
    """Without landmarks, a scan turned far from the template's orientation (more than 90
    degrees) still registers: the starts cover the 24 axis-aligned orientations."""
    from dataclasses import replace
    params = replace(corruption_presets(SCAN_VERTICES)["holes_noise"], max_rotation_deg=180)
    scan = simulate_scan(subject_face(model, template, 9), params, seed=0)
    angle = np.degrees(np.arccos(np.clip((np.trace(scan.rotation) - 1) / 2, -1, 1)))
    assert angle > 90, angle  # the case the near-identity starts alone got wrong
    r = register_scan(scan.mesh, template, options=RegistrationOptions(units="cm"))
    err, _ = correspondence_error_mm(r.vertices, scan)
    assert err.mean() < 1.0, err.mean()
