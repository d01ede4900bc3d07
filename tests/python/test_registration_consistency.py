"""One person's scans registered consistently (register_subject, register_dataset by subject), the drift
measure of facetensor_lab.consistency, the tangential prior, and the real-scan report fields.
All scans here are SIMULATED (facetensor_lab.scan_simulator), small so the tests take seconds."""
from dataclasses import replace

import numpy as np
import pytest

from facetensor import _native
from facetensor.data import ict as ictmod
from facetensor.io.dataset import ScanRecord
from facetensor.io.mesh import write_mesh
from facetensor.registration import (
    RegistrationOptions,
    ict_template,
    register_scan,
    register_subject,
    scan_registration,
)
from facetensor.registration.batch import register_dataset
from facetensor_lab import consistency as cons

PARAMS = replace(cons.SCAN_PARAMS, target_vertices=8000)  # one scale: one person, one scanner


@pytest.fixture(scope="module")
def model(ict_path):
    return ictmod.load_ict(ict_path)


@pytest.fixture(scope="module")
def template(model):
    return ict_template(model)


@pytest.fixture(scope="module")
def person(model, template):
    """A SIMULATED subject outside the model's span, neutral and smiling, each scanned on its own."""
    subject = cons.simulated_subject(model, template.triangles(), template.n_vertices, seed=5, expressions=["smile"])
    return subject, cons.simulated_scans(subject, template.mesh, seed=5, params=PARAMS)


def test_simulated_subject_is_outside_the_span_and_moves(model, template, person):
    subject, scans = person
    assert list(scans) == ["NE", "smile"]
    # the per-subject detail is not in the reduced model: the face differs from its identity-only part
    motion = np.linalg.norm(subject.expressions["smile"] - subject.neutral, axis=1) * 10
    assert motion.max() > 3.0  # mm: a real smile's size
    # true correspondence: drift of the truth itself is zero
    ne, sm = scans["NE"], scans["smile"]
    drift, true_motion, idx = cons.simulated_drift_mm(ne.to_scan(subject.neutral),
                                                      sm.to_scan(subject.expressions["smile"]), ne, sm)
    assert idx.size > 1000 and drift.max() < 1e-6 and true_motion.max() > 3.0


def test_register_subject_holds_identity_and_scale(template, person):
    subject, scans = person
    lm = template.landmarks["ibug68"]
    meshes = [scans[n].mesh for n in scans]
    landmarks = [cons.true_landmarks(scans[n], lm) for n in scans]
    regs = register_subject(meshes, template, landmarks, RegistrationOptions(units="cm"))
    ne, ex = regs
    assert ex.scale == ne.scale  # one scale per person
    assert ex.report["subject"]["neutral"] == ne.report["scan"] and "neutral" in ne.report["subject"]["role"]
    assert ne.report["cues"][1] == "landmarks: 68 of ibug68" and "identity and scale" in ex.report["cues"][-1]
    # normalised by the one subject scale: pose it back with (scale, R, t) and it is the registration
    back = _native.core.Similarity(ex.rotation, ex.translation, ex.scale).apply(ex.normalised)
    np.testing.assert_allclose(back, ex.vertices, atol=1e-6)
    # the same material point lands where it truly moved (the goal for the mean is 0.5 mm)
    drift, motion, _ = cons.simulated_drift_mm(ne.vertices, ex.vertices, scans["NE"], scans["smile"])
    assert drift.mean() < 0.6 and drift.mean() < 0.5 * motion.mean(), (drift.mean(), motion.mean())
    with pytest.raises(ValueError, match="neutral=2"):
        register_subject(meshes, template, landmarks, neutral=2)
    with pytest.raises(ValueError, match="1 landmark entries for 2 scans"):
        register_subject(meshes, template, landmarks[:1])


def test_register_dataset_groups_scans_by_subject(template, person, tmp_path):
    _, scans = person
    records = []
    for name, code, level in (("NE", "NE", 0), ("smile", "HA", 4)):
        path = tmp_path / f"S0007_{code}0{level}.ply"
        write_mesh(path, scans[name].mesh)
        records.append(ScanRecord(str(path), "S0007", code, level, units="cm"))
    records.reverse()  # the neutral is found by its expression, not its place
    out = register_dataset(records, template, workers=1, progress=None)
    roles = [r["subject"]["role"] for r in out.reports]
    assert roles[0].startswith("expression") and roles[1].startswith("neutral")
    assert out.reports[0]["pose"]["scale"] == out.reports[1]["pose"]["scale"]
    # landmark-free: the neutral's orientation is tried first, alone when it fits (else all 30 after it)
    assert out.reports[0]["initial_pose"]["ran"] in (1, 31) and out.reports[1]["initial_pose"]["ran"] == 30
    alone = register_dataset(records, template, workers=1, progress=None, by_subject=False)
    assert "subject" not in alone.reports[0]
    assert alone.reports[0]["pose"]["scale"] != alone.reports[1]["pose"]["scale"]


def test_tangential_prior_keeps_vertices_on_their_start_normals(template, person):
    _, scans = person
    scan = scans["smile"]
    start = scan.to_scan(template.mesh.vertices)
    surf = _native.register.Surface(scan.mesh.vertices, scan.mesh.triangles())
    o = _native.register.NonrigidIcpOptions()
    assert o.tangential_weight == 0
    o.stages = [_native.register.NonrigidStage(5.0, 0.0, 3)]
    N = _native.register.vertex_normals(start, template.triangles())

    def sliding(weight):
        o.tangential_weight = weight
        d = _native.register.nonrigid_icp(start, template.triangles(), surf, None, None, o).vertices - start
        return np.median(np.linalg.norm(d - (d * N).sum(1, keepdims=True) * N, axis=1))

    assert sliding(1.0) < 0.7 * sliding(0.0)  # the stiffness still couples neighbours: not zero
    o.tangential_weight = 1.5
    with pytest.raises(ValueError, match="tangential_weight"):
        _native.register.nonrigid_icp(start, template.triangles(), surf, None, None, o)
    with pytest.raises(ValueError, match="tangential_weight"):
        RegistrationOptions(tangential_weight=-0.1).validate()


def test_report_separates_observed_from_filled_and_counts_the_starts(template, person, monkeypatch):
    _, scans = person
    monkeypatch.setattr(scan_registration, "FEW_STARTS", 1000)  # every start count is "few" now
    with pytest.warns(UserWarning, match="landmark-free starts survived"):
        r = register_scan(scans["NE"].mesh, template, None, RegistrationOptions(units="cm"))
    start = r.report["initial_pose"]
    assert start["ran"] == 30 and 0 < start["accepted"] <= start["survived"] <= start["ran"]
    assert sum(start["failed"].values()) == start["ran"] - start["survived"]
    assert r.report["warnings"] and "give landmarks" in r.report["warnings"][0]
    sd = r.report["surface_distance_mm"]
    # the scan is cropped at 10 cm and holed: part of the template lies beyond it, filled by the model
    assert sd["observed"]["n"] + sd["filled_beyond_scan"]["n"] == template.n_vertices
    assert 0.2 < r.report["filled_beyond_scan_fraction"] < 0.9  # the face area reaches past the ears
    assert sd["observed"]["median"] < sd["filled_beyond_scan"]["median"]


def test_a_stuck_expression_fit_is_tried_again_from_an_open_mouth(template, person, monkeypatch):
    from facetensor.registration import subject as subject_module
    _, scans = person
    monkeypatch.setattr(subject_module, "RETRY_FIT_RMS", 0.0)  # every fit counts as stuck now
    ne, ex = register_subject([scans["NE"].mesh, scans["smile"].mesh], template, None,
                              RegistrationOptions(units="cm"))
    retry = ex.report["retried_from_open_shape"]
    assert retry["kept"] in ("first", "retry") and len(retry["fit_rms_mm"]) == 2
    assert ex.report["morphable_model_fit"]["rms_mm"] == pytest.approx(min(retry["fit_rms_mm"]))
    assert "retried_from_open_shape" not in ne.report and ex.scale == ne.scale


def test_nose_non_rigidity_is_zero_for_rigid_poses_and_sees_a_bent_nose():
    rng = np.random.default_rng(0)
    neutral = rng.normal(size=(400, 3)) * [3.0, 4.0, 1.0]
    neutral[0] = [0, 0, 9.0]  # the most forward vertex: the nose tip
    neutral[1:60] = neutral[0] + rng.normal(size=(59, 3)) * 0.5  # the nose around it
    turn = _native.core.Similarity(_rotation_y(0.2), np.array([0.3, -0.1, 0.5]), 1.0)
    bent = turn.apply(neutral)
    bent[1:30, 1] += 0.1  # 1 mm of non-rigid motion on half the nose
    got = cons.nose_non_rigidity_mm(np.stack([neutral, turn.apply(neutral), bent]), radius=2.0)
    assert got.shape == (2,)
    assert got[0] < 1e-9
    assert 0.2 < got[1] < 1.0


def _rotation_y(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
