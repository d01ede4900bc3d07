"""Data-set reader: BU-3DFE naming, CSV/JSON manifests, landmarks beside scans, errors."""
import json
import os

import numpy as np
import pytest

from facetensor.io.dataset import ScanRecord, read_dataset
from facetensor.io.mesh import Mesh, read_mesh, write_mesh

TRIANGLE = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float64),
                np.array([0, 1, 2], np.int32), np.array([0, 3], np.int32))
WRL = ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] }"
       " coordIndex [ 0 1 2 -1 ] } }\n")


def mesh_file(folder, name):
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    if name.endswith((".obj", ".ply")):
        write_mesh(path, TRIANGLE)
    elif name.endswith(".wrl"):
        path.write_text(WRL)
    else:
        path.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    return path


def test_bu3dfe_naming_parsed_recursively_and_sorted(tmp_path):
    for name in ["F0002/F0002_HA03WH_F3D.wrl", "F0001/F0001_NE00WH_F3D.wrl", "F0001/F0001_AN01WH_F3D.wrl",
                 "S0001_SU04.ply", "S0001_NE00.obj"]:
        mesh_file(tmp_path, name)
    mesh_file(tmp_path, "template.obj")  # does not parse: skipped, counted
    (tmp_path / "notes.txt").write_text("not a mesh")
    data = read_dataset(tmp_path)
    assert [(r.subject, r.expression, r.level) for r in data] == [
        ("F0001", "AN", 1), ("F0001", "NE", 0), ("F0002", "HA", 3), ("S0001", "NE", 0), ("S0001", "SU", 4)]
    assert all(isinstance(r, ScanRecord) and os.path.isfile(r.path) for r in data)
    assert all(r.landmarks_path is None and r.units is None for r in data)
    assert data.skipped == [str(tmp_path / "template.obj")]
    assert read_mesh(data[0].path).n_faces == 1


def test_strict_names_the_first_file_that_does_not_parse(tmp_path):
    mesh_file(tmp_path, "F0001_NE00WH_F3D.wrl")
    mesh_file(tmp_path, "scan_07.obj")
    with pytest.raises(ValueError, match="scan_07.obj: not a BU-3DFE-style name"):
        read_dataset(tmp_path, strict=True)
    mesh_file(tmp_path, "F0001_XX01WH_F3D.wrl")
    with pytest.raises(ValueError, match="F0001_XX01WH_F3D.wrl: unknown expression code 'XX'"):
        read_dataset(tmp_path, strict=True)


def test_pattern_picks_one_of_bu3dfe_file_kinds(tmp_path):
    mesh_file(tmp_path, "F0001_AN01WH_F3D.wrl")
    mesh_file(tmp_path, "F0001_AN01WH_RAW.wrl")
    with pytest.raises(ValueError, match="F0001_AN01WH_RAW.wrl: duplicate scan of subject F0001, AN level 1"
                                         ".*F0001_AN01WH_F3D.wrl"):
        read_dataset(tmp_path)
    data = read_dataset(tmp_path, pattern="*_F3D.wrl")
    assert [os.path.basename(r.path) for r in data] == ["F0001_AN01WH_F3D.wrl"]


def test_landmarks_found_beside_scans(tmp_path):
    mesh_file(tmp_path, "F0001_AN01WH_F3D.wrl")
    (tmp_path / "F0001_AN01WH_F3D.bnd").write_text("0 0 0\n" * 83)
    mesh_file(tmp_path, "S0001_HA04.ply")
    (tmp_path / "S0001_HA04.ljson").write_text("{}")
    (tmp_path / "S0001_HA04.csv").write_text("1\n2\n")  # .ljson comes first
    (tmp_path / "S0001_HA04.bnd").write_text("0 0 0\n" * 83)  # after the 3D point files
    mesh_file(tmp_path, "S0002_HA04.obj")
    (tmp_path / "S0002_HA04.pts").write_text("")
    mesh_file(tmp_path, "S0003_HA04.obj")
    (tmp_path / "S0003_HA04_F3D.bnd").write_text("")  # not the same stem: not found
    by_subject = {r.subject: r.landmarks_path for r in read_dataset(tmp_path)}
    assert by_subject == {"F0001": str(tmp_path / "F0001_AN01WH_F3D.bnd"), "S0001": str(tmp_path / "S0001_HA04.ljson"),
                          "S0002": str(tmp_path / "S0002_HA04.pts"), "S0003": None}


def test_manifest_csv(tmp_path):
    mesh_file(tmp_path, "scans/a.obj")
    mesh_file(tmp_path, "scans/b.off")
    mesh_file(tmp_path, "scans/F0009_SA02WH_F3D.wrl")
    (tmp_path / "scans" / "F0009_SA02WH_F3D.bnd").write_text("")
    (tmp_path / "lm").mkdir()
    (tmp_path / "lm" / "a.txt").write_text("1\n")
    (tmp_path / "manifest.csv").write_text(
        "file,subject,expression,level,landmarks,units\n"
        "scans/a.obj,P01,HA,2,lm/a.txt,mm\n"
        "scans/b.off,P01,neutral,0,,CM\n"
        "\n"
        "scans/F0009_SA02WH_F3D.wrl,,,,,\n")
    data = read_dataset(tmp_path)
    assert data == [
        ScanRecord(str(tmp_path / "scans" / "a.obj"), "P01", "HA", 2, str(tmp_path / "lm" / "a.txt"), "mm"),
        ScanRecord(str(tmp_path / "scans" / "b.off"), "P01", "NE", 0, None, "cm"),
        ScanRecord(str(tmp_path / "scans" / "F0009_SA02WH_F3D.wrl"), "F0009", "SA", 2,
                   str(tmp_path / "scans" / "F0009_SA02WH_F3D.bnd"), None)]
    # the same manifest passed explicitly, or as the path itself
    (tmp_path / "manifest.csv").rename(tmp_path / "other.csv")
    assert read_dataset(tmp_path, manifest="other.csv") == data
    assert read_dataset(tmp_path / "other.csv") == data


def test_manifest_json(tmp_path):
    mesh_file(tmp_path, "x.ply")
    mesh_file(tmp_path, "S0004_FE01.obj")
    (tmp_path / "manifest.json").write_text(json.dumps({
        "format": "facetensor-dataset", "version": 1,
        "scans": [{"file": "x.ply", "subject": "P7", "expression": "DI", "level": 3, "units": "m"},
                  {"file": "S0004_FE01.obj", "level": "1"}]}))
    data = read_dataset(tmp_path)
    assert data == [ScanRecord(str(tmp_path / "x.ply"), "P7", "DI", 3, None, "m"),
                    ScanRecord(str(tmp_path / "S0004_FE01.obj"), "S0004", "FE", 1, None, None)]


def csv_error(tmp_path, rows, *fragments, error=ValueError):
    mesh_file(tmp_path, "a.obj")
    mesh_file(tmp_path, "b.obj")
    (tmp_path / "manifest.csv").write_text("file,subject,expression,level\n" + "".join(r + "\n" for r in rows))
    with pytest.raises(error) as info:
        read_dataset(tmp_path)
    message = str(info.value)
    assert "manifest.csv" in message, message
    for f in fragments:
        assert f in message, message


def test_manifest_missing_file(tmp_path):
    csv_error(tmp_path, ["a.obj,P1,HA,1", "gone.obj,P1,HA,2"], "line 3", "no such file 'gone.obj'",
              error=FileNotFoundError)


def test_manifest_unknown_expression(tmp_path):
    csv_error(tmp_path, ["a.obj,P1,JOY,1"], "line 2", "unknown expression code 'JOY'", "a.obj")


@pytest.mark.parametrize("level,fragment", [("x", "bad level 'x'"), ("5", "bad level 5"), ("0", "bad level 0"),
                                            ("1.5", "bad level '1.5'")])
def test_manifest_bad_level(tmp_path, level, fragment):
    csv_error(tmp_path, [f"a.obj,P1,HA,{level}"], "line 2", fragment, "a.obj")


def test_manifest_duplicate(tmp_path):
    csv_error(tmp_path, ["a.obj,P1,HA,1", "b.obj,P1,ha,1"], "line 3", "duplicate scan of subject P1, HA level 1",
              "'b.obj'", "'a.obj' (line 2)")


def test_manifest_name_that_cannot_tell(tmp_path):
    csv_error(tmp_path, ["a.obj,P1,,"], "line 2", "no expression/level given", "a.obj: not a BU-3DFE-style name")


def test_manifest_empty(tmp_path):
    csv_error(tmp_path, [], "empty data set")


def test_manifest_header_and_units_checked(tmp_path):
    mesh_file(tmp_path, "a.obj")
    (tmp_path / "m.csv").write_text("path,subject\na.obj,P1\n")
    with pytest.raises(ValueError, match="m.csv: line 1: the header needs a 'file' column"):
        read_dataset(tmp_path, manifest="m.csv")
    (tmp_path / "m.csv").write_text("file,subject,expresion,level\na.obj,P1,HA,1\n")
    with pytest.raises(ValueError, match="m.csv: line 1: unknown column.*'expresion'"):
        read_dataset(tmp_path, manifest="m.csv")
    (tmp_path / "m.csv").write_text("file,subject,expression,level,units\na.obj,P1,HA,1,inch\n")
    with pytest.raises(ValueError, match="m.csv: line 2: unknown units 'inch'"):
        read_dataset(tmp_path, manifest="m.csv")
    (tmp_path / "m.csv").write_text("file,subject,expression,level,landmarks\na.obj,P1,HA,1,a.bnd\n")
    with pytest.raises(FileNotFoundError, match="m.csv: line 2: no such landmark file 'a.bnd'"):
        read_dataset(tmp_path, manifest="m.csv")
    with pytest.raises(FileNotFoundError, match="nope.csv: no such manifest file"):
        read_dataset(tmp_path, manifest="nope.csv")


@pytest.mark.parametrize("content,fragment", [
    ("{", "not valid JSON"),
    ('{"format": "other", "version": 1, "scans": []}', "not a data-set manifest"),
    ('{"format": "facetensor-dataset", "version": 2, "scans": []}', "manifest version 2"),
    ('{"format": "facetensor-dataset", "version": 1, "scans": {}}', "must be a list"),
    ('{"format": "facetensor-dataset", "version": 1, "scans": []}', "empty data set"),
    ('{"format": "facetensor-dataset", "version": 1, "scans": [{"file": "a.obj", "subject": "P", "expression": "HA",'
     ' "level": 1}, {"file": "missing.obj"}]}', "scans[1]: no such file 'missing.obj'"),
    ('{"format": "facetensor-dataset", "version": 1, "scans": [{"file": "a.obj", "subject": "P", "expression": "QQ",'
     ' "level": 1}]}', "scans[0]: unknown expression code 'QQ'"),
    ('{"format": "facetensor-dataset", "version": 1, "scans": [{"file": "a.obj", "subject": "P", "expression": "HA",'
     ' "level": true}]}', "scans[0]: bad level True"),
    ('{"format": "facetensor-dataset", "version": 1, "scans": [{"file": "a.obj", "subject": "P", "expression": "HA",'
     ' "level": 1}, {"file": "b.obj", "subject": "P", "expression": "HA", "level": 1}]}',
     "scans[1]: duplicate scan of subject P, HA level 1"),
    ('{"format": "facetensor-dataset", "version": 1, "scans": [{"file": "a.obj", "subj": "P"}]}',
     "scans[0]: unknown key(s) 'subj'"),
])
def test_manifest_json_errors(tmp_path, content, fragment):
    mesh_file(tmp_path, "a.obj")
    mesh_file(tmp_path, "b.obj")
    (tmp_path / "manifest.json").write_text(content)
    with pytest.raises((ValueError, FileNotFoundError)) as info:
        read_dataset(tmp_path)
    assert "manifest.json" in str(info.value) and fragment in str(info.value), str(info.value)


def test_folder_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere: no such data-set folder"):
        read_dataset(tmp_path / "nowhere")
    mesh_file(tmp_path, "face.obj")
    with pytest.raises(ValueError, match=f"{tmp_path}: empty data set.*1 mesh files skipped"):
        read_dataset(tmp_path)
    (tmp_path / "manifest.csv").write_text("file\n")
    (tmp_path / "manifest.json").write_text("{}")
    with pytest.raises(ValueError, match="both manifest.csv and manifest.json"):
        read_dataset(tmp_path)
