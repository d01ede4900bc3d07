"""Issue 13, F12: ``python -m facetensor`` as a user runs it (a child process): --out refused before
the work, exit codes, one-line messages naming the user's files, Ctrl-C keeping the finished scans."""
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from facetensor.registration.batch import RegisteredSet

ROOT = Path(__file__).resolve().parents[2]


def facetensor(*args, **kwargs):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "addon"), str(ROOT / "lab")]))
    return subprocess.run([sys.executable, "-m", "facetensor", *map(str, args)], env=env, capture_output=True,
                          text=True, timeout=600, **kwargs)


def one_error_line(run):
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    return lines[0]


@pytest.fixture(scope="module")
def scans(tmp_path_factory, ict_path):
    """Two SIMULATED scans (the template's face re-tessellated, with holes and noise) and a broken
    one, last in the data set's order."""
    from facetensor.data.ict import load_ict
    from facetensor.io.mesh import write_mesh
    from facetensor.registration import ict_template
    from facetensor_lab.scan_simulator import corruption_presets, simulate_scan
    folder = tmp_path_factory.mktemp("scans")
    template = ict_template(load_ict(ict_path))
    for i, name in enumerate(("S0001_NE00", "S0002_NE00")):
        write_mesh(folder / f"{name}.ply", simulate_scan(template.mesh, corruption_presets(6000)["holes_noise"],
                                                         seed=i).mesh)
    (folder / "S0003_NE00.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\n")  # truncated
    return folder


@pytest.mark.parametrize("out, message", [
    ("missing/a.npz", "no such folder"),
    ("noext", "registered set files end in .npz (e.g. {tmp}/noext.npz)"),
    ("folder.npz", "is a folder")])
def test_register_refuses_a_bad_out_before_any_work(tmp_path, out, message):
    (tmp_path / "folder.npz").mkdir()
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "S0001_NE00.ply").write_text("not read: --out is checked first")
    run = facetensor("register", "--data", tmp_path / "data", "--out", tmp_path / out)
    assert run.returncode == 1
    line = one_error_line(run)
    assert line.startswith(f"error: --out {tmp_path / out}: ") and message.format(tmp=tmp_path) in line


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in a read-only folder")
def test_unwritable_out_folder_is_refused_first(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        run = facetensor("train-asm", "--data", tmp_path, "--out", locked / "m.npz")
    finally:
        locked.chmod(0o755)
    assert run.returncode == 1 and "cannot write in" in one_error_line(run)


def test_train_out_without_npz_is_refused_saying_the_name(tmp_path):
    run = facetensor("train-asm", "--data", tmp_path, "--out", tmp_path / "noext")
    assert run.returncode == 1
    assert one_error_line(run) == f"error: --out {tmp_path}/noext: model files end in .npz (e.g. {tmp_path}/noext.npz)"


@pytest.mark.parametrize("content", [os.urandom(64), None], ids=["random bytes", "a folder"])
def test_info_says_what_is_wrong(tmp_path, content):
    path = tmp_path / "m.npz"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(b"\x01" + content)
    run = facetensor("info", path)
    assert run.returncode == 1
    line = one_error_line(run)
    expected = "is a folder, not a model file" if content is None else "not a readable model file"
    assert line.startswith(f"error: {path}: ") and expected in line and "pickle" not in line


def test_train_errors_name_the_users_file(tmp_path):
    bad = tmp_path / "set.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    run = facetensor("train-tensor", "--data", bad, "--out", tmp_path / "m.npz")
    line = one_error_line(run)
    assert run.returncode == 1 and f"{bad}: not a readable registered set file" in line and ".tmp" not in line
    assert os.listdir(tmp_path) == ["set.npz"]  # nothing left behind


def test_ctrl_c_keeps_the_finished_scans_and_resume_goes_on(scans, tmp_path, ict_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "addon"), str(ROOT / "lab")]))
    out = tmp_path / "set.npz"
    child = subprocess.Popen([sys.executable, "-m", "facetensor", "register", "--data", str(scans), "--ict",
                              ict_path, "--workers", "1", "--out", str(out)], env=env, stderr=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True,
                             # a shell's background job inherits SIGINT ignored; Ctrl-C is what is tested
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    first = child.stderr.readline()
    assert first.startswith("registered 1/3 S0001_NE00.ply ok"), first
    child.send_signal(signal.SIGINT)  # while the second scan registers
    stdout, stderr = child.communicate(timeout=600)
    assert child.returncode == 130 and "Traceback" not in stderr, stderr
    partial = tmp_path / "set.partial.npz"
    assert stderr.strip() == (f"interrupted: kept the 1 of 3 scans registered so far in {partial} "
                              f"(go on with --resume {partial})")
    assert not out.exists() and RegisteredSet.load(partial).files == [str(scans / "S0001_NE00.ply")]

    # resumed: S0001 is kept, S0002 registered, S0003 fails: exit 3, unless failures are allowed
    resumed = facetensor("register", "--data", scans, "--ict", ict_path, "--workers", "1", "--out", out,
                         "--resume", partial)
    assert resumed.returncode == 3, resumed.stderr
    assert "S0001_NE00.ply" not in resumed.stderr and "registered 1/2 S0002_NE00.ply ok" in resumed.stderr
    assert "registered 2 of 3 scans" in resumed.stdout and f"wrote {out}" in resumed.stdout
    whole = RegisteredSet.load(out)
    assert whole.files == [str(scans / f"S000{i}_NE00.ply") for i in (1, 2)] and len(whole.failed) == 1
    np.testing.assert_array_equal(whole.faces[0], RegisteredSet.load(partial).faces[0])
    allowed = facetensor("register", "--data", scans, "--ict", ict_path, "--workers", "1",
                         "--out", tmp_path / "again.npz", "--resume", partial, "--allow-failures")
    assert allowed.returncode == 0, allowed.stderr
