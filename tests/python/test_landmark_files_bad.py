"""Issue 13, F6: malformed landmark files raise only InputError / FileError (ValueError /
OSError subclasses), each naming the file, never StopIteration, IndexError, OverflowError,
TypeError or a message without the file's name."""
import json
import os
import random

import numpy as np
import pytest

from facetensor.errors import FileError, InputError, MissingFileError
from facetensor.io import landmarks as lm

BIG = "1" * 400  # an integer beyond float's range


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def expect_input_error(path, reader, *fragments):
    with pytest.raises(InputError) as info:
        reader(path)
    message = str(info.value)
    assert info.value.path == path and os.path.basename(path) in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


CASES = [
    # (file name, content, reader, fragments)
    ("pairs.csv", "1 2\n3 4\n", lm.read_landmarks, ["line 1 has 2 values"]),          # was StopIteration
    ("pair_then_triple.csv", "1 2\n3 4 5\n", lm.read_landmarks, ["line 1 has 2 values"]),
    ("index_1e19.csv", "1e19\n", lm.read_landmarks, ["line 1 is not a vertex index"]),  # was IndexError later
    ("index_inf.csv", "inf\n", lm.read_landmarks, ["line 1 is not a vertex index"]),    # was OverflowError
    ("index_nan.csv", "0\nnan\n", lm.read_landmarks, ["line 2 is not a vertex index"]),  # NaN message had no name
    ("index_400_digits.csv", BIG + "\n", lm.read_landmarks, ["line 1 is not a vertex index"]),
    ("index_negative.csv", "-1\n", lm.read_landmarks, ["not a vertex index"]),
    ("index_inf.json", "[Infinity]", lm.read_landmarks, ["entry 1 is not a vertex index"]),
    ("index_400_digits.json", f"[{BIG}]", lm.read_landmarks, ["landmark 0 is not numbers"]),
    ("point_400_digits.json", f"[[{BIG}, 0, 0]]", lm.read_landmarks, ["landmark 0 is not numbers"]),
    ("nested.json", "[[[1]]]", lm.read_landmarks, ["landmark 0 is not numbers"]),
    ("digits_5000.json", "[" + "1" * 5000 + "]", lm.read_landmarks, ["not valid JSON"]),
    ("pairs.json", "[[1, 2], [3, 4]]", lm.read_landmarks, ["entry 1 has 2 values"]),
    ("mask_inf.ljson", json.dumps({"landmarks": {"points": [[0, 0, 0]]}, "labels": [{"label": "a", "mask": [1e999]}]})
     .replace("1e999", "Infinity"), lm.read_ljson, ["a label is not"]),
    ("mask_400_digits.ljson", '{"landmarks": {"points": [[0, 0, 0]]}, "labels": [{"label": "a", "mask": [%s]}]}'
     % BIG, lm.read_ljson, ["a label is not"]),
    ("mask_float.ljson", '{"landmarks": {"points": [[0, 0, 0]]}, "labels": [{"label": "a", "mask": [0.5]}]}',
     lm.read_ljson, ["a label is not"]),
    ("labels_5.ljson", '{"landmarks": {"points": [[0, 0, 0]]}, "labels": 5}', lm.read_ljson,  # was TypeError
     ["labels must be a list"]),
    ("mask_5.ljson", '{"landmarks": {"points": [[0, 0, 0]]}, "labels": [{"label": "a", "mask": 5}]}', lm.read_ljson,
     ["a label is not"]),
    ("point_400_digits.ljson", '{"landmarks": {"points": [[%s, 0, 0]]}}' % BIG, lm.read_ljson,
     ["no readable landmarks.points"]),
    ("point_string.ljson", '{"landmarks": {"points": ["123"]}}', lm.read_ljson, ["no readable landmarks.points"]),
    ("points_dict.ljson", '{"landmarks": {"points": {"a": 1}}}', lm.read_ljson, ["no readable landmarks.points"]),
    ("landmarks_list.ljson", '{"landmarks": [1, 2]}', lm.read_ljson, ["no readable landmarks.points"]),
    ("group_list.ljson", '{"groups": {"LJSON": [1]}}', lm.read_ljson, ["no readable landmarks.points"]),
    ("ragged.ljson", '{"landmarks": {"points": [[0, 0, 0], [1, 2]]}}', lm.read_ljson, ["2D or all 3D"]),
    ("digits_5000.ljson", '{"landmarks": {"points": [[' + "1" * 5000 + ', 0, 0]]}}', lm.read_ljson,
     ["not valid JSON"]),
    ("n_points_5000_digits.pts", "version: 1\nn_points: " + "9" * 5000 + "\n{\n1 2\n}\n", lm.read_pts,
     ["n_points has 5000 digits"]),                                                   # the 4300-digit limit
    ("point_inf.pts", "version: 1\nn_points: 1\n{\ninf 2\n}\n", lm.read_pts, ["point 1 has an infinite coordinate"]),
    ("point_400_digits.bnd", (BIG + " 0 0\n") * 83, lm.read_bnd, ["NaN or infinite"]),
]


@pytest.mark.parametrize("name,text,reader,fragments", CASES, ids=[c[0] for c in CASES])
def test_bad_landmark_file_raises_input_error_naming_it(tmp_path, name, text, reader, fragments):
    expect_input_error(write(tmp_path, name, text), reader, *fragments)


def test_registration_landmarks_of_f5_reproducer(tmp_path):
    """F5's S0002_NE00.csv = "inf" beside a scan: an InputError the batch can record."""
    path = write(tmp_path, "S0002_NE00.csv", "inf\n")
    with pytest.raises(InputError) as info:
        lm.read_scan_landmarks(path, np.zeros((10, 3)))
    assert info.value.path == path and "not a vertex index" in str(info.value)


def test_missing_file_is_missing_file_error(tmp_path):
    for reader in (lm.read_pts, lm.read_ljson, lm.read_bnd, lm.read_landmarks, lm.read_scan_landmarks):
        path = str(tmp_path / "missing.csv")
        with pytest.raises(MissingFileError) as info:
            reader(path)
        assert info.value.path == path and isinstance(info.value, FileNotFoundError)


def test_unforeseen_errors_become_input_error_naming_the_file(tmp_path):
    """The readers' safety net: whatever Python raises on an unforeseen malformed file comes out
    as an InputError naming it; an OSError as a FileError."""
    path = write(tmp_path, "x.csv", "0\n")
    for raised, expected in [(OverflowError("too big"), InputError), (TypeError("bad"), InputError),
                             (IndexError("out"), InputError), (StopIteration(), InputError),
                             (ValueError("Exceeds the limit (4300 digits)"), InputError),
                             (PermissionError(13, "Permission denied"), FileError)]:
        def reader(p):
            raise raised  # noqa: B023  (only called in this iteration)
        with pytest.raises(expected) as info:
            lm._file_errors(reader)(path)
        assert info.value.path == path and path in str(info.value), str(info.value)


def test_good_files_still_read(tmp_path):
    assert lm.read_landmarks(write(tmp_path, "i.csv", "index\n0\n5\n")).tolist() == [0, 5]
    assert lm.read_landmarks(write(tmp_path, "p.csv", "x,y,z\n1,2,3\n")).tolist() == [[1, 2, 3]]
    assert lm.read_landmarks(write(tmp_path, "i.json", "[0, 2.0, 7]")).tolist() == [0, 2, 7]
    lms = lm.read_ljson(write(tmp_path, "a.ljson", json.dumps(
        {"landmarks": {"points": [[0, 0, 0], [1, 2, 3]]},
         "labels": [{"label": "a", "mask": [0, 1]}]})))
    assert lms.points.tolist() == [[0, 0, 0], [1, 2, 3]] and lms.labels == {"a": [0, 1]}
    nulls = lm.read_ljson(write(tmp_path, "n.ljson", '{"landmarks": {"points": [[null, null, null], [1, 2, 3]]}}'))
    assert np.isnan(nulls.points[0]).all()


GOOD = [
    (".csv", "x,y,z\n1,2,3\n4,5,6\n"),
    (".csv", "0\n5\n9\n"),
    (".json", '{"points": [[1, 2, 3], [4, 5, 6]]}'),
    (".json", "[0, 5, 9]"),
    (".ljson", '{"version": 2, "landmarks": {"points": [[0, 0, 0], [1, 2, 3]]}, '
               '"labels": [{"label": "jaw", "mask": [0, 1]}]}'),
    (".ljson", '{"groups": {"LJSON": {"landmarks": {"points": [[0, 0], [1, 2]]}, '
               '"labels": [{"label": "a", "mask": [1]}]}}}'),
    (".pts", "version: 1\nn_points: 2\n{\n1 2\n3 4\n}\n"),
    (".bnd", "1 0.5 0.25 0.125\n" * 83),
]
SNIPPETS = ["-1", "1e19", "inf", "nan", "Infinity", "NaN", "null", "[", "]", "{", "}", ",", ":", '"', "5",
            BIG, "true", "\n", " ", "\x00", "\xff"]


def test_damaged_landmark_files_raise_only_the_contract(tmp_path):
    """Seeded mutations of small good files (pure Python: no crash possible, so in-process)."""
    rng = random.Random(13)
    readers = {".csv": lm.read_landmarks, ".json": lm.read_landmarks, ".ljson": lm.read_ljson,
               ".pts": lm.read_pts, ".bnd": lm.read_bnd}
    for i in range(3000):
        ext, text = rng.choice(GOOD)
        text = list(text)
        for _ in range(rng.randrange(1, 4)):
            k = rng.randrange(len(text) + 1)
            op = rng.randrange(3)
            if op == 0:
                text[k:k] = [rng.choice(SNIPPETS)]
            elif op == 1:
                del text[k:k + rng.randrange(1, 6)]
            else:
                text = text[:k] or text
        path = tmp_path / f"case{ext}"
        path.write_text("".join(text), encoding="utf-8", errors="surrogateescape")
        try:
            readers[ext](str(path))
        except (InputError, FileError) as e:
            assert e.path == str(path) and str(path) in str(e), f"case {i}: {e!r}"
