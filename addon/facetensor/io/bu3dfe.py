"""BU-3DFE's naming: its expression codes and intensity levels, and its file names.
``F0001_AN01WH_F3D.wrl`` is subject F0001 (female; M for
male), anger (AN) at level 01, ethnicity code WH, the 3D face model (F3D).
Neutral is ``NE00``. The simulated set's ``S0001_HA04`` names parse too.
The data-set reader (``io.dataset``) and the FACS tables (``data.facs``, which re-exports the codes)
share these."""
from __future__ import annotations

import os
import re
from typing import NamedTuple

from ..errors import InputError

# BU-3DFE expression codes, in BU-3DFE order (neutral, then the six emotions
# alphabetically by code, as in the data set's file names F0001_AN01...).
EXPRESSIONS: dict = {
    "NE": "neutral",
    "AN": "anger",
    "DI": "disgust",
    "FE": "fear",
    "HA": "happiness",
    "SA": "sadness",
    "SU": "surprise",
}
NEUTRAL = "NE"
EMOTIONS: tuple[str, ...] = ("AN", "DI", "FE", "HA", "SA", "SU")
LEVELS: tuple[int, ...] = (1, 2, 3, 4)  # BU-3DFE intensity levels; neutral is level 0
_CODE_OF_NAME = {name: code for code, name in EXPRESSIONS.items()}


def expression_code(text: str) -> str:
    """The BU-3DFE code of an expression given as a code (any case) or a name:
    ``"HA"``, ``"ha"`` and ``"happiness"`` are ``"HA"``; ValueError otherwise."""
    text = str(text).strip()
    code = _CODE_OF_NAME.get(text.lower(), text.upper())
    if code not in EXPRESSIONS:
        raise InputError(f"unknown expression {text!r}; use one of {', '.join(EXPRESSIONS)} "
                         f"or {', '.join(EXPRESSIONS.values())}")
    return code


def expression_name(code: str) -> str:
    """``"happiness"`` for ``"HA"`` (a BU-3DFE code)."""
    return EXPRESSIONS[code]


_NAME = re.compile(r"^(?P<subject>[FMS]\d{4})_(?P<expression>[A-Z]{2})(?P<level>\d{2})(?P<rest>[A-Za-z_0-9]*)$")


class FaceName(NamedTuple):
    """What a BU-3DFE-style file name says: subject, expression code and level."""
    subject: str
    expression: str  # BU-3DFE code: NE AN DI FE HA SA SU
    level: int       # 0 for neutral, 1-4


def parse_face_name(path: str | os.PathLike) -> FaceName:
    """Subject, expression and level from a BU-3DFE-style file name; ValueError naming the file otherwise."""
    stem = os.path.basename(os.fspath(path)).split(".", 1)[0]
    m = _NAME.match(stem)
    if not m:
        raise InputError(f"{path}: not a BU-3DFE-style name (like F0001_AN01WH_F3D.wrl or S0001_HA04.ply)", path=path)
    code, level = m["expression"], int(m["level"])
    if code not in EXPRESSIONS:
        raise InputError(f"{path}: unknown expression code {code!r} (known: {', '.join(EXPRESSIONS)})", path=path)
    if (code == NEUTRAL) != (level == 0) or level > 4:
        raise InputError(f"{path}: {code} cannot be at level {level} (neutral is 00, the others 01-04)", path=path)
    return FaceName(m["subject"], code, level)
