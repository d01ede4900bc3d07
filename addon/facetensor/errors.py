"""facetensor's error types: every reader, loader and check raises one of these.

They subclass the built-in types callers already catch (``ValueError`` for bad
content or arguments, ``OSError`` for files that cannot be opened, read or
written), and carry the file or argument at fault as ``.path`` (``None`` when
the problem is not about a file), so that callers never match message strings.
The C++ core's ``InputError`` and ``FileError`` arrive as these same classes.
"""
from __future__ import annotations

import os


class FacetensorError(Exception):
    """Base of facetensor's errors; ``path`` names the file at fault, if any."""

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        super().__init__(message)
        self.path = None if path is None else os.fspath(path)


class InputError(FacetensorError, ValueError):
    """Bad arguments or data: wrong shapes, NaN, too few samples, malformed file content."""


class FileError(FacetensorError, OSError):
    """A file that cannot be opened, read or written."""

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        FacetensorError.__init__(self, message, path)

    def __str__(self) -> str:  # OSError's own __str__ would print its errno fields
        return str(self.args[0]) if self.args else ""


class MissingFileError(FileError, FileNotFoundError):
    """A file or folder that does not exist."""


class MediapipeMissing(InputError, ImportError):
    """mediapipe, the optional face-mesh detector, is not installed. An InputError, as every error a
    user can fix is (the CLI and the Blender operators report it), and an ImportError, as a missing
    package is, so that ``except ImportError`` keeps telling it from a photo with no face in it."""


class NoFaceFound(InputError):
    """A face detector found no face in a photo: give its landmarks, or place them by hand."""
