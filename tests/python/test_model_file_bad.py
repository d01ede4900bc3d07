"""Issue 13, F7 and F9: damaged model files raise InputError / FileError naming the file,
without allocating what a header claims; model files and registered sets are written
atomically, so a failed or interrupted write leaves the previous file intact and no temporary
file behind."""
import errno
import io
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

from facetensor.cli import main
from facetensor.errors import FileError, InputError, MissingFileError
from facetensor.model import load_model, model_file
from facetensor.registration.batch import RegisteredSet

ADDON = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "addon"))
FIELDS = {"mean": np.arange(3000, dtype=np.float64), "modes": np.ones((4, 3000))}


def good_model(path):
    model_file.save(path, "test-kind", FIELDS)
    return str(path)


def members(data: bytes):
    """(local header offset, central header offset) of every member."""
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        local = [i.header_offset for i in z.infolist()]
    central, start = [], 0
    while (k := data.find(b"PK\x01\x02", start)) >= 0:
        central.append(k)
        start = k + 4
    return list(zip(local, central, strict=False))


def patched(data: bytes, local_field: int, central_field: int, value: int, size=2) -> bytes:
    """Every member's local and central header field (offsets from their signatures) set to value."""
    out = bytearray(data)
    for local, central in members(data):
        for at in (local + local_field, central + central_field):
            out[at:at + size] = value.to_bytes(size, "little")
    return bytes(out)


def expect(path, error, *fragments, loader=None):
    with pytest.raises(error) as info:
        (loader or (lambda p: model_file.load(p, "test-kind")))(path)
    message = str(info.value)
    assert info.value.path == path and os.path.basename(path) in message, message
    for fragment in fragments:
        assert fragment in message, message
    assert "pickled" not in message or "Python objects" in message, message
    return message


def damaged(tmp_path, name, change):
    data = open(good_model(tmp_path / "good.npz"), "rb").read()
    path = tmp_path / name
    path.write_bytes(change(data))
    return str(path)


@pytest.mark.parametrize("name,change,fragments", [
    # zlib.error (or a bad CRC): the deflated bytes of the members damaged
    ("zlib.npz", lambda d: d[:200] + bytes(b ^ 0x5A for b in d[200:600]) + d[600:], ["not a readable model file"]),
    # NotImplementedError: an unknown compression method, a zip version from the future
    ("method.npz", lambda d: patched(d, 8, 10, 99), ["compression method 99"]),
    ("version.npz", lambda d: patched(d, 4, 6, 99), ["not a readable model file", "zip file version 9.9"]),
    # RuntimeError: an encrypted member
    ("encrypted.npz", lambda d: patched(d, 6, 8, 1), ["is encrypted"]),
    # BadZipFile and EOFError: truncated and empty files
    ("truncated.npz", lambda d: d[:len(d) // 2], ["not a readable model file"]),
    ("empty.npz", lambda d: b"", ["not an .npz archive"]),
    ("random.npz", lambda d: bytes(np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8)),
     ["not an .npz archive"]),
])
def test_damaged_model_file_is_input_error(tmp_path, name, change, fragments):
    path = damaged(tmp_path, name, change)
    for loader in (lambda p: model_file.load(p, "test-kind"), load_model, model_file.peek_kind):
        expect(path, InputError, *fragments, loader=loader)


def npz_with_member(path, header: dict, body: bytes, compression=zipfile.ZIP_DEFLATED):
    with zipfile.ZipFile(path, "w", compression) as z:
        with z.open("format.npy", "w") as m:
            np.lib.format.write_array(m, np.array("facetensor-model"))
        with z.open("mean.npy", "w") as m:
            np.lib.format.write_array_header_1_0(m, header)
            m.write(body)
    return str(path)


def test_npy_header_claiming_terabytes_is_refused_without_allocating(tmp_path):
    """An npy header claiming (10^12, 3) doubles: numpy's loader tried to allocate 21.8 TiB."""
    for compression in (zipfile.ZIP_DEFLATED, zipfile.ZIP_STORED):
        path = npz_with_member(tmp_path / f"huge{compression}.npz",
                               {"descr": "<f8", "fortran_order": False, "shape": (10**12, 3)}, b"\0" * 800, compression)
        expect(path, InputError, "claims shape (1000000000000, 3)", "more than its")


def test_member_data_shorter_than_its_header_says_is_refused(tmp_path):
    header = {"descr": "<f8", "fortran_order": False}
    path = npz_with_member(tmp_path / "claims.npz", {**header, "shape": (40,)}, b"\0" * 80)
    expect(path, InputError, "member 'mean.npy' claims shape (40,)")
    # within what the zip member says it holds, but the data stops short
    path = npz_with_member(tmp_path / "short.npz", {**header, "shape": (11,)}, b"\0" * 80)
    expect(path, InputError, "member 'mean.npy' ends after 80 of its 88 bytes")


class Marker:
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_pickled_member_is_refused_and_never_unpickled(tmp_path):
    marker = tmp_path / "unpickled"
    path = tmp_path / "pickled.npz"
    with zipfile.ZipFile(path, "w") as z:
        with z.open("format.npy", "w") as m:
            np.lib.format.write_array(m, np.array("facetensor-model"))
        with z.open("mean.npy", "w") as m:
            np.lib.format.write_array(m, np.array([Marker(str(marker))], dtype=object), allow_pickle=True)
    expect(str(path), InputError, "Python objects")
    assert not marker.exists()


def test_folder_and_missing_file(tmp_path):
    expect(str(tmp_path / "none.npz"), MissingFileError, "no such model file")
    (tmp_path / "folder.npz").mkdir()
    expect(str(tmp_path / "folder.npz"), FileError, "is a folder")


def test_info_on_random_bytes_says_what_is_wrong(tmp_path, capsys):
    path = tmp_path / "random.npz"
    path.write_bytes(os.urandom(4096))
    assert main(["info", str(path)]) == 1
    err = capsys.readouterr().err
    assert "pickled" not in err and "not an .npz archive" in err and str(path) in err
    assert len(err.strip().splitlines()) == 1, err


def test_good_model_round_trips_and_numpy_reads_it(tmp_path):
    path = good_model(tmp_path / "m.npz")
    f = model_file.load(path, "test-kind")
    for name, value in FIELDS.items():
        assert np.array_equal(f.array(name, np.float64), value)
    with np.load(path, allow_pickle=False) as z:
        assert np.array_equal(z["modes"], FIELDS["modes"]) and str(z["format"]) == "facetensor-model"
    assert sorted(os.listdir(tmp_path)) == ["m.npz"]  # no ….npz.partial.npz or temporary file left


# --- atomic writes (F9) ----------------------------------------------------------------

def registered_set():
    faces = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    return RegisteredSet(faces=faces, files=["a.obj", "b.obj"], subjects=["S1", "S2"], expressions=["NE", "HA"],
                         levels=[0, 2], residual_mm=np.zeros((2, 3), np.float32), template="t")


SAVERS = {
    "model": lambda path: model_file.save(path, "test-kind", FIELDS),
    "registered set": lambda path: registered_set().save(path),
}


def fail_on_second_member(monkeypatch, error):
    real = np.lib.format.write_array
    calls = []

    def write_array(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise error
        return real(*args, **kwargs)
    monkeypatch.setattr(np.lib.format, "write_array", write_array)


@pytest.mark.parametrize("what", SAVERS)
@pytest.mark.parametrize("error", [OSError(errno.ENOSPC, "No space left on device"), KeyboardInterrupt()],
                         ids=["disk-full", "ctrl-c"])
def test_failed_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path, monkeypatch, what, error):
    path = str(tmp_path / "out.npz")
    with open(path, "wb") as f:
        f.write(b"the previous file")
    fail_on_second_member(monkeypatch, error)
    with pytest.raises(FileError if isinstance(error, OSError) else KeyboardInterrupt) as info:
        SAVERS[what](path)
    if isinstance(error, OSError):
        message = str(info.value)
        assert info.value.path == path and message.startswith(path) and "No space left" in message, message
        assert ".tmp" not in message, message
    assert open(path, "rb").read() == b"the previous file"
    assert os.listdir(tmp_path) == ["out.npz"]


@pytest.mark.parametrize("what", SAVERS)
def test_unwritable_destination_is_file_error_naming_it(tmp_path, what):
    path = str(tmp_path / "missing_dir" / "out.npz")
    with pytest.raises(FileError) as info:
        SAVERS[what](path)
    assert info.value.path == path and str(info.value).startswith(path) and ".tmp" not in str(info.value)
    (tmp_path / "taken.npz").mkdir()  # a folder where the file should go
    with pytest.raises(FileError) as info:
        SAVERS[what](str(tmp_path / "taken.npz"))
    assert str(info.value).startswith(str(tmp_path / "taken.npz"))
    assert sorted(os.listdir(tmp_path)) == ["missing_dir", "taken.npz"] or sorted(os.listdir(tmp_path)) == [
        "taken.npz"]


def test_registered_set_round_trips_at_exactly_its_path(tmp_path):
    path = tmp_path / "noext"
    registered_set().save(path)
    assert sorted(os.listdir(tmp_path)) == ["noext"]  # numpy's savez wrote noext.npz
    back = RegisteredSet.load(path)
    assert np.array_equal(back.faces, registered_set().faces) and back.levels == [0, 2]
    assert back.subjects == ["S1", "S2"] and back.expressions == ["NE", "HA"]


KILLED = textwrap.dedent("""
    import sys, time
    import numpy as np
    from facetensor.model import model_file
    real = np.lib.format.write_array
    def slow(*args, **kwargs):
        real(*args, **kwargs)
        print("writing", flush=True)
        time.sleep(60)
    np.lib.format.write_array = slow
    model_file.save(sys.argv[1], "test-kind", {"mean": np.zeros(10)})
""")


def test_killed_write_keeps_the_previous_file(tmp_path):
    """kill -9 in the middle of a save: the previous model is still there, whole."""
    path = good_model(tmp_path / "model.npz")
    before = open(path, "rb").read()
    child = subprocess.Popen([sys.executable, "-c", KILLED, path], stdout=subprocess.PIPE, text=True,
                             env={**os.environ, "PYTHONPATH": ADDON})
    try:
        assert child.stdout.readline().strip() == "writing"
    finally:
        child.kill()
        child.wait(30)
    assert open(path, "rb").read() == before
    assert np.array_equal(model_file.load(path, "test-kind").array("mean", np.float64), FIELDS["mean"])
    assert [f for f in os.listdir(tmp_path) if not f.startswith(".")] == ["model.npz"]


def test_damaged_copies_of_a_model_raise_only_the_contract(tmp_path):
    """Seeded byte mutations of a small model (stored and deflated): only InputError/FileError
    naming the file come out, and never an allocation of what a damaged header claims."""
    import random
    rng = random.Random(13)
    sources = [open(good_model(tmp_path / "deflated.npz"), "rb").read()]
    registered_set().save(tmp_path / "stored.npz")
    sources.append(open(tmp_path / "stored.npz", "rb").read())
    path = str(tmp_path / "case.npz")
    for i in range(600):
        data = bytearray(rng.choice(sources))
        for _ in range(rng.randrange(1, 5)):
            op = rng.randrange(3)
            k = rng.randrange(len(data))
            if op == 0:
                data[k] = rng.randrange(256)
            elif op == 1:
                data[k:k + 4] = rng.choice([b"\xff\xff\xff\x7f", b"\0\0\0\0", b"(10", b"999999"])
            else:
                data = data[:k] if rng.random() < 0.3 else data
        with open(path, "wb") as f:
            f.write(data)
        for loader in (lambda p: model_file.load(p, "test-kind"), model_file.peek_kind):
            try:
                loader(path)
            except (InputError, FileError) as e:
                assert e.path == path and path in str(e), f"case {i}: {e!r}"
