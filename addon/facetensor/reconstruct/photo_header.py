"""What the shape fit needs from a photo file without decoding it: its size in pixels and, for a
JPEG with EXIF, the lens's 35 mm-equivalent focal length.

A minimal header parse of PNG (IHDR), JPEG (the first SOFn marker; EXIF in APP1) and binary or
text PPM/PGM (P3/P5/P6/P2): the fit checks the landmarks against the image and centres the
perspective camera on it. Decoding the pixels is the texture step's (the image reader in
_native.reconstruct, built on stb_image).
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass

from ..errors import FileError, InputError, MissingFileError

MAX_SIDE = 1 << 16  # stb_image's own limit on a side


@dataclass(frozen=True)
class PhotoHeader:
    """An image's size and format (and EXIF 35 mm focal length), from its header alone."""
    width: int
    height: int
    format: str                           # "png", "jpeg" or "ppm"
    focal_35mm: float | None = None    # EXIF FocalLengthIn35mmFilm, mm, when the file has it


def read_photo_header(path: str | os.PathLike) -> PhotoHeader:
    """The size (and EXIF focal length) of a PNG, JPEG or PPM/PGM file; InputError or FileError naming
    the file for anything else."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MissingFileError(f"{path}: no such image file", path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 20)  # headers (and EXIF, at most 64 kB) sit in the first bytes
    except OSError as e:
        raise FileError(f"{path}: cannot be read ({e.strerror or e})", path) from None
    try:
        header = _parse_header(path, head)
    except (struct.error, ValueError, IndexError) as e:
        if isinstance(e, InputError):
            raise
        raise InputError(f"{path}: a damaged image header ({type(e).__name__})", path) from None
    if not (0 < header.width <= MAX_SIDE and 0 < header.height <= MAX_SIDE):
        raise InputError(f"{path}: image size {header.width} x {header.height} is not a usable size", path)
    return header


def _parse_header(path: str, head: bytes) -> PhotoHeader:
    """The header of the file's first bytes, by its signature; ValueError, struct.error or IndexError
    for a damaged one (``read_photo_header`` names it), InputError for an unknown signature."""
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        w, h = struct.unpack(">II", head[16:24])
        return PhotoHeader(w, h, "png")
    if head.startswith(b"\xff\xd8"):
        return _jpeg(head)
    if head[:2] in (b"P2", b"P3", b"P5", b"P6"):
        fields = []
        for line in head.split(b"\n", 8)[:8]:
            fields += line.split(b"#", 1)[0].split()
            if len(fields) >= 3:
                break
        return PhotoHeader(int(fields[1]), int(fields[2]), "ppm")
    raise InputError(f"{path}: not a PNG, JPEG or PPM image (unknown file signature)", path)


def _jpeg(data: bytes) -> PhotoHeader:
    i, focal = 2, None
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            raise ValueError("bad marker")
        marker = data[i + 1]
        if marker == 0xFF:
            i += 1
            continue
        length = struct.unpack(">H", data[i + 2:i + 4])[0]
        if marker == 0xE1 and data[i + 4:i + 10] == b"Exif\0\0":
            focal = _exif_focal_35mm(data[i + 10:i + 2 + length])
        if marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF):
            h, w = struct.unpack(">HH", data[i + 5:i + 9])
            return PhotoHeader(w, h, "jpeg", focal)
        i += 2 + length
    raise ValueError("no frame header")


def _exif_focal_35mm(tiff: bytes) -> float | None:
    """FocalLengthIn35mmFilm (tag 0xA405) of the EXIF sub-IFD, or None."""
    try:
        order = {b"II": "<", b"MM": ">"}[tiff[:2]]

        def ifd(offset):
            n = struct.unpack(order + "H", tiff[offset:offset + 2])[0]
            for k in range(n):
                tag, kind, count, value = struct.unpack(order + "HHII", tiff[offset + 2 + 12 * k:offset + 14 + 12 * k])
                if kind == 3:  # SHORT: stored in the first two bytes of the value field
                    value = struct.unpack(order + "H", tiff[offset + 10 + 12 * k:offset + 12 + 12 * k])[0]
                yield tag, value

        for tag, value in ifd(struct.unpack(order + "I", tiff[4:8])[0]):
            if tag == 0x8769:  # the EXIF sub-IFD
                for sub, v in ifd(value):
                    if sub == 0xA405 and v > 0:
                        return float(v)
    except (KeyError, struct.error):
        return None
    return None
