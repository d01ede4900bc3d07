""".npz files of plain arrays, read with bounded memory and written atomically.

``read_npz`` checks every member before reading it: not encrypted, stored or
deflated, an .npy header without Python objects whose shape the member's bytes
can hold; then it reads exactly those bytes. numpy's own loader would allocate
whatever a header claims (10^12 x 3 doubles: 24 TB) and lets zlib.error,
NotImplementedError, RuntimeError, BadZipFile and EOFError through. Here every
problem is an InputError (bad content) or a FileError (unreadable), naming the
file.

``write_npz`` writes to a temporary file in the same folder and renames it
onto the path once complete: a failed or interrupted write leaves the previous
file as it was and removes the temporary one (a process killed outright leaves
its hidden ``.<name>.<pid>.<random>.tmp``, never a truncated file under the
real name). Errors name the user's path, never the temporary one.
"""
from __future__ import annotations

import math
import os
import secrets
import zipfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import BinaryIO

import numpy as np

from ..errors import FacetensorError, FileError, InputError, MissingFileError

ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a local file header, or an empty archive
DEFLATE_MAX_RATIO = 1032  # deflate cannot expand a byte into more than this many
CHUNK = 1 << 24


def read_npz(path: str | os.PathLike, keys: Iterable[str] | None = None, what: str = "model") -> dict:
    """The arrays of an .npz file, by name (only those in ``keys`` when given, the others are not
    read). ``what`` names the kind of file in messages."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise FileError(f"{path}: is a folder, not a {what} file", path)
    if not os.path.isfile(path):
        raise MissingFileError(f"{path}: no such {what} file", path)
    wanted = None if keys is None else set(keys)
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fh:
            if fh.read(4) not in ZIP_MAGIC:
                raise InputError(f"{path}: not a readable {what} file (not an .npz archive)", path)
            fh.seek(0)
            with zipfile.ZipFile(fh) as archive:
                arrays = {}
                for info in archive.infolist():
                    key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                    if wanted is None or key in wanted:
                        arrays[key] = _read_member(path, archive, info, size)
                return arrays
    except FacetensorError:
        raise
    except MemoryError:
        raise FileError(f"{path}: cannot be read: not enough memory for its arrays", path) from None
    except OSError as e:
        raise FileError(f"{path}: cannot be read ({e.strerror or e})", path) from None
    except Exception as e:  # zlib.error, BadZipFile, EOFError, NotImplementedError, RuntimeError, ...
        raise InputError(f"{path}: not a readable {what} file ({type(e).__name__}: {str(e)[:200]})", path) from None


def _read_member(path: str, archive: zipfile.ZipFile, info: zipfile.ZipInfo, file_size: int) -> np.ndarray:
    name = info.filename
    if info.flag_bits & 0x1:
        raise InputError(f"{path}: member {name!r} is encrypted", path)
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise InputError(f"{path}: member {name!r} uses compression method {info.compress_type} "
                         "(readable: stored, deflated)", path)
    # What the member can hold: its compressed bytes are in the file, and expand at most so far.
    ratio = 1 if info.compress_type == zipfile.ZIP_STORED else DEFLATE_MAX_RATIO
    if info.compress_size > file_size or info.file_size > info.compress_size * ratio + 64:
        raise InputError(f"{path}: member {name!r} claims {info.file_size} bytes from {info.compress_size} "
                         f"compressed ones in a {file_size}-byte file (damaged archive)", path)
    with archive.open(info) as member:
        version = np.lib.format.read_magic(member)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(member)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(member)
        else:
            raise InputError(f"{path}: member {name!r} is .npy version {version[0]}.{version[1]} (readable: 1.0, 2.0)",
                             path)
        if dtype.hasobject:
            raise InputError(f"{path}: member {name!r} holds Python objects (pickled data), which are never "
                             "loaded", path)
        count = math.prod(shape)
        nbytes = count * dtype.itemsize
        if nbytes > info.file_size:
            raise InputError(f"{path}: member {name!r} claims shape {shape} of {dtype} ({nbytes} bytes), more "
                             f"than its {info.file_size} bytes hold", path)
        array = np.empty(count, dtype)
        view = memoryview(array.view(np.uint8))
        done = 0
        while done < nbytes:
            got = member.readinto(view[done:min(nbytes, done + CHUNK)])
            if not got:
                raise InputError(f"{path}: member {name!r} ends after {done} of its {nbytes} bytes "
                                 "(truncated file)", path)
            done += got
    return array.reshape(shape, order="F" if fortran else "C")


@contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """A binary file object on a temporary file beside ``path``, renamed onto ``path`` when the
    block completes; on any failure (an exception, Ctrl-C) the temporary file is removed and
    ``path`` is left as it was. OSErrors become a FileError naming ``path``."""
    path = os.fspath(path)
    folder, base = os.path.split(os.path.abspath(path))
    tmp = os.path.join(folder, f".{base}.{os.getpid()}.{secrets.token_hex(4)}.tmp")

    def failed(e: OSError) -> FileError:
        return FileError(f"{path}: cannot be written ({e.strerror or e})", path)

    try:  # created like any new file (mode 0666 less the umask), never over an existing one
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    except OSError as e:
        raise failed(e) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError):
            raise failed(e) from None
        raise


def write_npz(path: str | os.PathLike, arrays: dict, compressed: bool = True) -> None:
    """``arrays`` as an .npz at exactly ``path`` (numpy's savez would append .npz to a name without
    it), atomically (``atomic_file``); object arrays are refused, as loading never unpickles."""
    compression = zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED
    with atomic_file(path) as fh:
        with zipfile.ZipFile(fh, "w", compression=compression, allowZip64=True) as archive:
            for key, value in arrays.items():
                with archive.open(key + ".npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
