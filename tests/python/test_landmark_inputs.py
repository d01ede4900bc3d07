"""Issue 11, real-scan input: partial landmarks in every format (a missing point is a NaN row, a
half-missing one an error naming the file and row), the 51-point inner iBUG set (by its count or
named), and too few present points refused with the file named."""
import json

import numpy as np
import pytest

from facetensor.errors import InputError
from facetensor.io import landmarks as lm

from ..data_paths import shared_data

RNG = np.random.default_rng(11)
POINTS = RNG.normal(size=(68, 3)) * 30       # 3D landmarks, mm
PIXELS = RNG.uniform(50, 400, size=(68, 2))  # image landmarks
MISSING = [3, 20, 40]


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def csv_text(points, missing_field):
    rows = [",".join(f"{v:.6f}" for v in p) for p in points]
    for k in MISSING:
        rows[k] = ",".join([missing_field] * points.shape[1])
    return "x,y,z\n" + "\n".join(rows) + "\n" if points.shape[1] == 3 else "x,y\n" + "\n".join(rows) + "\n"


def expect_error(path, reader, *fragments):
    with pytest.raises(InputError) as info:
        reader(path)
    message = str(info.value)
    assert info.value.path == path and path in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


def assert_missing_rows(got, want, missing=MISSING):
    present = np.setdiff1d(np.arange(len(want)), missing)
    assert np.isnan(got[missing]).all()
    np.testing.assert_allclose(got[present], want[present], atol=1e-6)


@pytest.mark.parametrize("field", ["", "nan", "NaN", "null", "NA", "None"])
def test_csv_missing_points_are_nan_rows_3d_and_2d(tmp_path, field):
    assert_missing_rows(lm.read_scan_landmarks(write(tmp_path, "s.csv", csv_text(POINTS, field))), POINTS)
    assert_missing_rows(lm.read_image_landmarks(write(tmp_path, "i.csv", csv_text(PIXELS, field))), PIXELS)


def test_a_trailing_delimiter_is_not_a_missing_coordinate(tmp_path):
    """Spreadsheets end rows with a delimiter: ``x,y,z,`` is the point (x, y, z)."""
    text = csv_text(POINTS, "nan").replace("\n", ",\n")
    assert_missing_rows(lm.read_scan_landmarks(write(tmp_path, "s.csv", text)), POINTS)
    rows = [";".join(f"{v:.6f}" for v in p) + ";" for p in PIXELS]
    np.testing.assert_allclose(lm.read_image_landmarks(write(tmp_path, "i.csv", "\n".join(rows))), PIXELS,
                               atol=1e-6)


def test_whitespace_text_and_semicolons(tmp_path):
    rows = [" ".join(f"{v:.6f}" for v in p) for p in POINTS]
    for k in MISSING:
        rows[k] = "nan nan nan"
    assert_missing_rows(lm.read_scan_landmarks(write(tmp_path, "s.txt", "\n".join(rows))), POINTS)
    rows = [";".join(f"{v:.6f}" for v in p) for p in POINTS]
    for k in MISSING:
        rows[k] = ";;"
    assert_missing_rows(lm.read_scan_landmarks(write(tmp_path, "s2.csv", "\n".join(rows))), POINTS)


def test_json_null_points_and_null_coordinates_3d_and_2d(tmp_path):
    for points, reader, ext in [(POINTS, lm.read_scan_landmarks, "json"), (PIXELS, lm.read_image_landmarks, "json")]:
        data = points.tolist()
        data[MISSING[0]] = None
        data[MISSING[1]] = [None] * points.shape[1]
        data[MISSING[2]] = None
        for wrap in (lambda d: d, lambda d: {"points": d}, lambda d: {"landmarks": d}):
            assert_missing_rows(reader(write(tmp_path, f"p.{ext}", json.dumps(wrap(data)))), points)


def test_pts_and_ljson_missing_points(tmp_path):
    body = "\n".join("nan nan" if k in MISSING else f"{x} {y}" for k, (x, y) in enumerate(PIXELS))
    pts = write(tmp_path, "a.pts", f"version: 1\nn_points: 68\n{{\n{body}\n}}\n")
    assert_missing_rows(lm.read_image_landmarks(pts), PIXELS)
    points = [None if k in MISSING else list(p) for k, p in enumerate(POINTS)]
    ljson = {"version": 2, "landmarks": {"points": [[None] * 3 if p is None else p for p in points]},
             "labels": []}
    assert_missing_rows(lm.read_scan_landmarks(write(tmp_path, "a.ljson", json.dumps(ljson))), POINTS)


def test_missing_vertex_indices_in_a_scan_file(tmp_path):
    scan = RNG.normal(size=(500, 3))
    idx = RNG.choice(500, 68, replace=False)
    lines = ["null" if k == MISSING[0] else "nan" if k == MISSING[1] else "NA" if k == MISSING[2] else str(i)
             for k, i in enumerate(idx)]
    path = write(tmp_path, "idx.txt", "\n".join(lines))
    assert_missing_rows(lm.read_scan_landmarks(path, scan), scan[idx])
    data = [None if k in MISSING else int(i) for k, i in enumerate(idx)]
    assert_missing_rows(lm.read_scan_landmarks(write(tmp_path, "idx.json", json.dumps(data)), scan), scan[idx])
    # template vertex indices (landmark transfer) cannot leave one out
    expect_error(path, lm.read_landmarks, f"line {MISSING[0] + 1} is not a vertex index", "missing")


def test_landmark_transfer_files_cannot_leave_a_point_out(tmp_path):
    """Transfer pairs every row with the other files' rows: a point missing whole (NaN, empty, null)
    is refused by ``read_landmarks``, which landmark transfer reads with, naming the file and row."""
    csv = write(tmp_path, "points.csv", csv_text(POINTS, ""))
    expect_error(csv, lm.read_landmarks, f"line {MISSING[0] + 2} is a missing point")  # line 1: the header
    js = write(tmp_path, "points.json", json.dumps([None if k in MISSING else p.tolist()
                                                    for k, p in enumerate(POINTS)]))
    expect_error(js, lm.read_landmarks, f"entry {MISSING[0] + 1} is a missing point")


def test_a_half_missing_point_names_the_file_and_row(tmp_path):
    rows = [",".join(f"{v:.3f}" for v in p) for p in POINTS]
    rows[9] = "1.0,,3.0"
    expect_error(write(tmp_path, "h.csv", "\n".join(rows)), lm.read_scan_landmarks, "line 10", "one coordinate missing",
                 "give all or none")
    data = POINTS.tolist()
    data[4] = [1.0, None, None]
    expect_error(write(tmp_path, "h.json", json.dumps(data)), lm.read_scan_landmarks, "entry 5", "2 of its 3")
    data = PIXELS.tolist()
    data[6] = [None, 2.0]
    expect_error(write(tmp_path, "h2.json", json.dumps(data)), lm.read_image_landmarks, "entry 7", "one coordinate")
    body = "\n".join("nan 5" if k == 2 else f"{x} {y}" for k, (x, y) in enumerate(PIXELS))
    expect_error(write(tmp_path, "h.pts", f"version: 1\nn_points: 68\n{{\n{body}\n}}\n"), lm.read_image_landmarks,
                 "point 3", "one coordinate")
    ljson = {"landmarks": {"points": [[1.0, None, 3.0]] + POINTS[1:].tolist()}}
    expect_error(write(tmp_path, "h.ljson", json.dumps(ljson)), lm.read_scan_landmarks, "point 0", "one coordinate")
    expect_error(write(tmp_path, "inf.csv", "\n".join(["1,2,inf"] + rows[1:])), lm.read_scan_landmarks,
                 "line 1 has an infinite coordinate")


def test_too_few_present_points_for_registration(tmp_path):
    keep = 3
    rows = [",".join(f"{v:.3f}" for v in p) if k < keep else ",," for k, p in enumerate(POINTS)]
    path = write(tmp_path, "few.csv", "\n".join(rows))
    expect_error(path, lm.read_scan_landmarks, f"{keep} of the 68 landmarks are present",
                 f"at least {lm.REGISTRATION_MIN_LANDMARKS}")
    rows[keep] = ",".join(f"{v:.3f}" for v in POINTS[keep])  # 4: enough
    assert np.isfinite(lm.read_scan_landmarks(write(tmp_path, "four.csv", "\n".join(rows)))).all(1).sum() == 4


def test_the_51_point_inner_set_is_mapped_into_the_68(tmp_path):
    inner3, inner2 = POINTS[17:], PIXELS[17:]
    csv = write(tmp_path, "flame.csv", "\n".join(",".join(map(str, p)) for p in inner3))
    for landmark_set in ("auto", "ibug51"):
        got = lm.read_scan_landmarks(csv, landmark_set=landmark_set)
        assert got.shape == (68, 3) and np.isnan(got[:17]).all()
        np.testing.assert_allclose(got[17:], inner3)
    body = "\n".join(f"{x} {y}" for x, y in inner2)
    pts = write(tmp_path, "flame.pts", f"version: 1\nn_points: 51\n{{\n{body}\n}}\n")
    got = lm.read_image_landmarks(pts)
    assert got.shape == (68, 2) and np.isnan(got[:17]).all()
    np.testing.assert_allclose(got[17:], inner2)
    # a labelled 51-point .ljson stored in another group order is put in iBUG order
    sizes = [(name, size) for name, size, _ in lm.IBUG68_GROUPS[1:]]
    starts = np.cumsum([0] + [s for _, s in sizes])
    shuffled = [5, 0, 3, 1, 4, 2]  # the groups' order in the file
    points, labels, at = [], [], 0
    for g in shuffled:
        name, size = sizes[g]
        points += inner3[starts[g]:starts[g] + size].tolist()
        labels.append({"label": name, "mask": list(range(at, at + size))})
        at += size
    ljson = write(tmp_path, "flame.ljson", json.dumps({"landmarks": {"points": points}, "labels": labels}))
    np.testing.assert_allclose(lm.read_scan_landmarks(ljson)[17:], inner3)


def test_wrong_counts_name_the_file_the_count_and_the_sets(tmp_path):
    csv = write(tmp_path, "sixty.csv", "\n".join(",".join(map(str, p)) for p in POINTS[:60]))
    expect_error(csv, lm.read_scan_landmarks, "has 60 landmarks", "registration needs the 68", "ibug68", "ibug51")
    full = write(tmp_path, "full.csv", "\n".join(",".join(map(str, p)) for p in POINTS))
    expect_error(full, lambda p: lm.read_scan_landmarks(p, landmark_set="ibug51"), "has 68 landmarks",
                 "landmark set ibug51 is the 51", "ibug68 (68)", "ibug51 (51)")
    inner = write(tmp_path, "inner.csv", "\n".join(",".join(map(str, p)) for p in POINTS[17:]))
    expect_error(inner, lambda p: lm.read_scan_landmarks(p, landmark_set="ibug68"), "has 51 landmarks",
                 "landmark set ibug68 is the 68")
    expect_error(write(tmp_path, "few.pts", "version: 1\nn_points: 2\n{\n1 2\n3 4\n}\n"), lm.read_image_landmarks,
                 "has 2 landmarks", "a photo needs the 68")
    with pytest.raises(InputError, match="landmark_set='flame'.*'ibug68' or 'ibug51'"):
        lm.read_scan_landmarks(full, landmark_set="flame")


def test_cli_register_passes_the_landmark_set_to_each_scan(tmp_path, ict_path, capsys):
    """``register --landmark-set``: a scan's 51-point file read as ibug68 fails naming the file and
    the sets; unknown names are a usage error."""
    from facetensor import cli
    data = tmp_path / "data"
    data.mkdir()
    (data / "S0001_NE00.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    landmarks = data / "S0001_NE00.csv"
    landmarks.write_text("\n".join(",".join(map(str, p)) for p in POINTS[17:]))
    out = tmp_path / "set.npz"
    assert cli.main(["register", "--data", str(data), "--ict", ict_path, "--workers", "1", "--out", str(out),
                     "--landmark-set", "ibug68"]) == 1
    err = capsys.readouterr().err
    assert f"{landmarks}: has 51 landmarks, but landmark set ibug68" in err and "ibug51 (51)" in err, err
    assert not out.exists()
    with pytest.raises(SystemExit):
        cli.register(["--data", str(data), "--out", str(out), "--landmark-set", "flame"])
    assert "ibug51" in capsys.readouterr().err


def test_reconstruct_takes_the_landmark_set(tmp_path):
    from facetensor.reconstruct.command import reconstruct_parser
    from facetensor.reconstruct.pipeline import read_landmarks_or_detect
    body = "\n".join(f"{x} {y}" for x, y in PIXELS[17:])
    pts = write(tmp_path, "inner.pts", f"version: 1\nn_points: 51\n{{\n{body}\n}}\n")
    assert np.isnan(read_landmarks_or_detect("photo.jpg", pts, "ibug51")[0][:17]).all()
    expect_error(pts, lambda p: read_landmarks_or_detect("photo.jpg", p, "ibug68"), "landmark set ibug68")
    args = reconstruct_parser().parse_args(["--image", "a.jpg", "--landmarks", "a.pts", "--out", "o",
                                            "--landmark-set", "ibug51"])
    assert args.landmark_set == "ibug51"
    assert reconstruct_parser().parse_args(["--image", "a.jpg", "--out", "o"]).landmark_set == "auto"


def test_a_photo_fits_from_its_51_inner_points(tmp_path, ict_path):
    """takeo's hand-placed landmarks without the jaw: the fit runs on the 51, says 17 are missing,
    and lands near the fit from all 68 (0.3 cm mean apart when measured; ICT is in cm)."""
    from facetensor.data.ict import load_ict
    from facetensor.reconstruct import PhotoModel, fit_photo
    from facetensor.reconstruct.photo_header import read_photo_header
    folder = shared_data() / "photos"
    header = read_photo_header(folder / "takeo.ppm")
    model = PhotoModel(load_ict(ict_path))
    full = fit_photo((header.width, header.height), lm.read_image_landmarks(folder / "takeo.pts"), model)
    body = "\n".join(f"{x} {y}" for x, y in lm.read_pts(folder / "takeo.pts").points[17:])
    inner = write(tmp_path, "takeo51.pts", f"version: 1\nn_points: 51\n{{\n{body}\n}}\n")
    with pytest.warns(UserWarning, match="17 of 68 landmarks missing"):
        fit = fit_photo((header.width, header.height), lm.read_image_landmarks(inner), model)
    assert fit.reprojection["all"]["n"] == 51
    assert np.linalg.norm(fit.vertices - full.vertices, axis=1).mean() < 1.0


def test_units_come_from_the_eye_corners_of_a_partial_or_51_point_set():
    """The eye corners (36, 45) tell the units whenever both are present, not only with all 68: a
    scan whose hair and shoulders make its RMS radius far from a face's is still read right."""
    from facetensor.registration.units import units_of
    scan = np.random.default_rng(0).normal(size=(2000, 3)) * 400  # mm, but an RMS radius of 69 cm
    with pytest.raises(InputError, match="RMS radius"):  # the radius alone cannot tell
        units_of(scan)
    corners = np.full((68, 3), np.nan)
    corners[17:] = RNG.normal(size=(51, 3))
    corners[36], corners[45] = [-47.0, 0.0, 0.0], [47.0, 0.0, 0.0]  # 9.4 cm apart, in mm
    units = units_of(scan, landmarks=corners)
    assert units.name == "mm" and "eye corners" in units.reason
    corners[45] = np.nan  # one corner missing: the radius again
    with pytest.raises(InputError, match="RMS radius"):
        units_of(scan, landmarks=corners)
