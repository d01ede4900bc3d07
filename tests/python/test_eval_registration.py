"""scripts/eval_registration.py in-process on one face and two kinds, the pipeline with landmarks only."""
import csv
import importlib.util
import math
import os

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _script():
    spec = importlib.util.spec_from_file_location("eval_registration",
                                                  os.path.join(ROOT, "scripts", "eval_registration.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_eval_registration_writes_finite_tables(ict_path, tmp_path, capsys):
    out = tmp_path / "registration"
    rc = _script().main(["--subjects", "1", "--kinds", "clean", "holes_noise", "--methods", "landmarks",
                         "--seed", "2", "--out", str(out), "--ict", ict_path])
    assert rc == 0
    md = (out / "registration.md").read_text()
    assert "| holes_noise | pipeline, landmarks |" in md and "Goal (holes_noise" in md
    assert "pipeline, landmarks" in capsys.readouterr().out
    with open(out / "registration.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["kind"], r["method"]) for r in rows] == [("clean", "landmarks"), ("holes_noise", "landmarks")]
    for r in rows:
        assert r["failed"] == "0" and r["subjects"] == "1"
        for key in ("mean_mm", "p95_mm", "worst_mean_mm", "seconds"):
            assert math.isfinite(float(r[key])) and float(r[key]) >= 0
        assert float(r["mean_mm"]) <= float(r["p95_mm"])
        assert float(r["mean_mm"]) < 2.0  # a registration, not a rigid guess
    with open(out / "registration_subjects.csv") as f:
        assert len(list(csv.DictReader(f))) == 2
