"""BU-3DFE file names."""
import pytest

from facetensor.io.bu3dfe import FaceName, parse_face_name


@pytest.mark.parametrize("name,expected", [
    ("F0001_AN01WH_F3D.wrl", FaceName("F0001", "AN", 1)),
    ("/data/M0044_NE00AE_F3D.wrl", FaceName("M0044", "NE", 0)),
    ("S0012_SU04.ply", FaceName("S0012", "SU", 4)),
])
def test_names_parse(name, expected):
    assert parse_face_name(name) == expected


@pytest.mark.parametrize("name,message", [
    ("face.obj", "not a BU-3DFE-style name"),
    ("F0001_XX01WH_F3D.wrl", "unknown expression code 'XX'"),
    ("F0001_NE02WH_F3D.wrl", "NE cannot be at level 2"),
    ("F0001_HA00WH_F3D.wrl", "HA cannot be at level 0"),
    ("F0001_HA07WH_F3D.wrl", "HA cannot be at level 7"),
])
def test_bad_names(name, message):
    with pytest.raises(ValueError, match=message) as err:
        parse_face_name(name)
    assert name in str(err.value)
