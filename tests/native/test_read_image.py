"""The image reader and PNG writer of _native.reconstruct (stb_image / stb_image_write)."""
import numpy as np
import pytest

from facetensor import _native
from facetensor.errors import FileError, InputError, MissingFileError

from ..data_paths import shared_data

rc = _native.reconstruct
PHOTOS = shared_data() / "photos"


def _pattern(h, w, c):
    y, x = np.mgrid[0:h, 0:w]
    return np.stack([(x * 7 + y * 3 + k * 50) % 256 for k in range(c)], axis=-1).astype(np.uint8)


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_png_round_trip(tmp_path, channels):
    pixels = _pattern(17, 23, channels)
    path = tmp_path / f"p{channels}.png"
    rc.write_png(str(path), pixels)
    back = rc.read_image(str(path))
    assert back.dtype == np.uint8 and back.shape == (17, 23, channels)
    assert np.array_equal(back, pixels)


@pytest.mark.parametrize("magic,channels", [(b"P6", 3), (b"P5", 1)])
def test_binary_ppm_and_pgm(tmp_path, magic, channels):
    pixels = _pattern(5, 9, channels)
    path = tmp_path / "p.ppm"
    path.write_bytes(magic + b"\n# a comment\n9 5\n255\n" + pixels.tobytes())
    assert np.array_equal(rc.read_image(str(path)), pixels.reshape(5, 9, channels))


def test_the_shared_photos_read_in_each_format():
    jpeg = rc.read_image(str(PHOTOS / "einstein.jpg"))
    png = rc.read_image(str(PHOTOS / "lenna.png"))
    ppm = rc.read_image(str(PHOTOS / "takeo.ppm"))
    for im in (jpeg, png, ppm):
        assert im.ndim == 3 and im.dtype == np.uint8 and im.shape[0] > 100 and im.shape[1] > 100
        assert im.std() > 10  # real content, not a grey fill
    assert png.shape[2] in (3, 4)


def test_grey_is_kept_grey(tmp_path):
    path = tmp_path / "g.png"
    rc.write_png(str(path), _pattern(8, 8, 1)[..., 0])
    assert rc.read_image(str(path)).shape == (8, 8, 1)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(MissingFileError) as e:
        rc.read_image(str(tmp_path / "nope.jpg"))
    assert e.value.path.endswith("nope.jpg")
    with pytest.raises(FileError):
        rc.read_image(str(tmp_path))


@pytest.mark.parametrize("content,words", [
    (b"", "empty"),
    (b"hello, not an image at all", "not a JPEG, PNG"),
    (b"P6\n100000 100000\n255\n" + bytes(64), "beyond the limit"),
    (b"P6\n4 4\n255\n" + bytes(10), "truncated"),
])
def test_bad_files_name_the_file(tmp_path, content, words):
    path = tmp_path / "bad.ppm"
    path.write_bytes(content)
    with pytest.raises(InputError) as e:
        rc.read_image(str(path))
    assert words in str(e.value) and str(path) in str(e.value) and e.value.path == str(path)


@pytest.mark.parametrize("name", ["einstein.jpg", "lenna.png"])
def test_truncated_jpeg_and_png(tmp_path, name):
    data = (PHOTOS / name).read_bytes()
    path = tmp_path / name
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError) as e:
        rc.read_image(str(path))
    assert str(path) in str(e.value)


def test_write_png_refuses_bad_arrays(tmp_path):
    with pytest.raises(InputError):
        rc.write_png(str(tmp_path / "x.png"), np.zeros((4, 4, 5), np.uint8))
    with pytest.raises(FileError):
        rc.write_png(str(tmp_path / "no" / "such" / "x.png"), np.zeros((4, 4, 3), np.uint8))
