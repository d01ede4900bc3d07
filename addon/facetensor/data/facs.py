"""Emotions as FACS action units, and action units as ICT Face Model shapes.

Three tables, kept as data so that other modules (the simulator, the Blender
controls, the documentation) read the same numbers:

``EXPRESSIONS``
    The BU-3DFE expression codes in BU-3DFE order, neutral first.

``ACTION_UNITS``
    FACS action unit -> the ICT Face Model Light expression shapes that
    realise it, with a gain per shape.  This is the table of the ICT-FaceKit
    README ("Our expression shapes closest relation to FACS units"), copied
    as given, plus one derived entry: AU26 *jaw drop*, which the ICT table
    does not list.  The ICT ``jawOpen`` shape is its AU27 *mouth stretch*
    (a wide-open jaw); a jaw drop is the same motion, smaller, so AU26 is
    ``jawOpen`` at gain ``AU26_JAW_GAIN`` (0.4).  That gain is our choice,
    not a measurement.

``EMOTION_PROTOTYPES``
    The six basic emotions as action-unit prototypes, each AU with a default
    apex weight in [0, 1] (the ICT weight range).  The combinations are the
    EMFACS prototypes of Ekman & Friesen (FACS Investigator's Guide, Ekman,
    Friesen & Hager 2002, the table of AU combinations per emotion, "Table
    11-1" in the 1978 manual), as they are usually reproduced (e.g. in the
    table of the Wikipedia article on FACS).  We worked from those
    reproductions, not from the printed Guide.  Where sources give variants
    we take one and say which:

    - happiness HA: AU6 + AU12
    - sadness   SA: AU1 + AU4 + AU15
    - surprise  SU: AU1 + AU2 + AU5B + AU26 (5B: "slight", hence a low weight)
    - fear      FE: AU1 + AU2 + AU4 + AU5 + AU7 + AU20 + AU26.  Some
      reproductions omit AU7; we keep it at a low weight.
    - anger     AN: AU4 + AU5 + AU7 + AU24.  The usual prototype is 4+5+7+23,
      with 4+5+7+24 as a listed variant; the ICT model has no lip
      *tightener* (AU23) shape, so we use the variant with AU24 lip pressor
      (``mouthPress``).
    - disgust   DI: AU9 + AU15 + AU16, with AU10 added at a lower weight
      (the prototype tables also list AU10-based disgust variants; we mix
      a little AU10 in rather than pick one).

    The default weights are ours: chosen so that a level-4 face is a clear
    but not saturated expression, with headroom below 1 for subjects who
    express more strongly.  They are not measured from any data set.

Side convention: a shape ending in ``_L`` / ``_R`` is the ICT model's left /
right shape (ARKit convention: the subject's own left / right).  Shapes with
no side (``mouthShrugUpper``, ``jawOpen``, ...) are driven by the mean of the
left and right AU weights.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

# The BU-3DFE codes live with the data set's file names (io/bu3dfe.py); facs re-exports them.
from ..io.bu3dfe import EMOTIONS, EXPRESSIONS, LEVELS, NEUTRAL, expression_code, expression_name  # noqa: F401

# AU26 jaw drop is realised as jawOpen (AU27 mouth stretch in the ICT table)
# at this reduced gain.
AU26_JAW_GAIN = 0.4


@dataclass(frozen=True)
class ActionUnit:
    """A FACS action unit and the ICT expression shapes (with gains) that realise it."""
    code: str  # "AU12"
    name: str  # "Lip corner puller"
    shapes: tuple[tuple[str, float], ...]  # (ICT shape name, weight per unit AU)
    note: str = ""


def _au(code: str, name: str, *shapes: str, gain: float = 1.0, note: str = "") -> ActionUnit:
    return ActionUnit(code, name, tuple((s, gain) for s in shapes), note)


# The ICT-FaceKit README table, in its order, plus the derived AU26.
ACTION_UNITS: dict = {au.code: au for au in (
    _au("AU1", "Inner brow raiser", "browInnerUp_L", "browInnerUp_R"),
    _au("AU2", "Outer brow raiser", "browOuterUp_L", "browOuterUp_R"),
    _au("AU4", "Brow lowerer", "browDown_L", "browDown_R"),
    _au("AU6", "Cheek raiser", "cheekSquint_L", "cheekSquint_R"),
    _au("AU5", "Upper lid raiser", "eyeWide_L", "eyeWide_R"),
    _au("AU7", "Lid tightener", "eyeSquint_L", "eyeSquint_R"),
    _au("AU9", "Nose wrinkler", "noseSneer_L", "noseSneer_R"),
    _au("AU10", "Upper lip raiser", "mouthShrugUpper"),
    _au("AU11", "Nasolabial deepener", "mouthUpperUp_L", "mouthUpperUp_R"),
    _au("AU12", "Lip corner puller", "mouthSmile_L", "mouthSmile_R"),
    _au("AU14", "Dimpler", "mouthDimple_L", "mouthDimple_R"),
    _au("AU15", "Lip corner depressor", "mouthFrown_L", "mouthFrown_R"),
    _au("AU16", "Lower lip depressor", "mouthLowerDown_L", "mouthLowerDown_R"),
    _au("AU17", "Chin raiser", "mouthShrugLower"),
    _au("AU18", "Lip pucker", "mouthPucker"),
    _au("AU20", "Lip stretcher", "mouthStretch_L", "mouthStretch_R"),
    _au("AU22", "Lip funneler", "mouthFunnel"),
    _au("AU24", "Lip pressor", "mouthPress_L", "mouthPress_R"),
    _au("AU26", "Jaw drop", "jawOpen", gain=AU26_JAW_GAIN,
        note="not in the ICT table: jawOpen (the ICT's AU27) at a reduced gain"),
    _au("AU27", "Mouth stretch", "jawOpen"),
    _au("AU28", "Lip suck", "mouthRollLower", "mouthRollUpper"),
    _au("AU29", "Jaw thrust", "jawForward"),
    _au("AU30L", "Jaw sideways (left)", "jawLeft"),
    _au("AU30R", "Jaw sideways (right)", "jawRight"),
    _au("AU33", "Cheek blow", "cheekPuff_L", "cheekPuff_R"),
    _au("AU45", "Blink", "eyeBlink_L", "eyeBlink_R"),
    _au("AU61", "Eyes turn left", "eyeLookOut_L", "eyeLookIn_R"),
    _au("AU62", "Eyes turn right", "eyeLookOut_R", "eyeLookIn_L"),
    _au("AU63", "Eyes up", "eyeLookUp_L", "eyeLookUp_R"),
    _au("AU64", "Eyes down", "eyeLookDown_L", "eyeLookDown_R"),
)}

# Emotion -> ((AU, default apex weight), ...).  See the module docstring for
# the sources and the variants chosen.
EMOTION_PROTOTYPES: dict = {
    "AN": (("AU4", 0.80), ("AU5", 0.40), ("AU7", 0.60), ("AU24", 0.55)),
    "DI": (("AU9", 0.75), ("AU10", 0.35), ("AU15", 0.50), ("AU16", 0.35)),
    "FE": (("AU1", 0.65), ("AU2", 0.45), ("AU4", 0.45), ("AU5", 0.70),
           ("AU7", 0.35), ("AU20", 0.60), ("AU26", 0.55)),
    "HA": (("AU6", 0.60), ("AU12", 0.75)),
    "SA": (("AU1", 0.65), ("AU4", 0.45), ("AU15", 0.65)),
    "SU": (("AU1", 0.75), ("AU2", 0.75), ("AU5", 0.35), ("AU26", 0.80)),
}

# Every AU used by some emotion prototype, by AU number.
EMOTION_AUS: tuple[str, ...] = tuple(sorted(
    {au for proto in EMOTION_PROTOTYPES.values() for au, _ in proto}, key=lambda c: int(c[2:])))


def side_of(shape: str) -> str:
    """``"L"``, ``"R"`` or ``""`` (no side) from an ICT shape name."""
    if shape.endswith("_L"):
        return "L"
    if shape.endswith("_R"):
        return "R"
    return ""


def prototype_matrix(emotions: Sequence[str] = EMOTIONS,
                     aus: Sequence[str] = EMOTION_AUS) -> np.ndarray:
    """(len(emotions), len(aus)) default apex AU weights, 0 where unused."""
    P = np.zeros((len(emotions), len(aus)))
    col = {a: j for j, a in enumerate(aus)}
    for i, e in enumerate(emotions):
        if e not in EMOTION_PROTOTYPES:
            raise KeyError(f"unknown emotion code {e!r}; known: {', '.join(EMOTIONS)}")
        for au, w in EMOTION_PROTOTYPES[e]:
            if au not in col:
                raise KeyError(f"{e} uses {au}, which is not in the AU list {list(aus)}")
            P[i, col[au]] = w
    return P


def side_matrices(aus: Sequence[str], expression_names: Sequence[str]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Linear maps from left / right AU weights to ICT shape weights.

    Returns ``(ML, MR)``, each (len(aus), len(expression_names)), such that
    the shape weights of a face are ``aL @ ML + aR @ MR`` (before clipping to
    [0, 1]).  A ``_L`` shape takes the left AU weight, a ``_R`` shape the
    right one, a shape without side half of each.
    """
    index = {n: j for j, n in enumerate(expression_names)}
    ML = np.zeros((len(aus), len(expression_names)))
    MR = np.zeros_like(ML)
    for i, code in enumerate(aus):
        if code not in ACTION_UNITS:
            raise KeyError(f"unknown action unit {code!r}")
        for shape, gain in ACTION_UNITS[code].shapes:
            if shape not in index:
                raise KeyError(f"{code} needs the ICT shape {shape!r}, which the loaded "
                               f"model does not have")
            j = index[shape]
            side = side_of(shape)
            if side == "L":
                ML[i, j] += gain
            elif side == "R":
                MR[i, j] += gain
            else:
                ML[i, j] += 0.5 * gain
                MR[i, j] += 0.5 * gain
    return ML, MR


AUWeight = float | tuple[float, float]


def shape_weights(au_weights: Mapping[str, AUWeight],
                  expression_names: Sequence[str]) -> np.ndarray:
    """ICT shape weights (E,) for AU weights ``{"AU12": 0.8, "AU6": (0.5, 0.4)}``.

    A number applies to both sides, a pair is (left, right).  The result is
    clipped to [0, 1], the range of ICT expression weights.
    """
    aus = list(au_weights)
    left = np.empty(len(aus))
    right = np.empty(len(aus))
    for i, code in enumerate(aus):
        w = au_weights[code]
        if np.ndim(w) == 0:
            left[i] = right[i] = float(w)
        else:
            left[i], right[i] = (float(x) for x in w)
    ML, MR = side_matrices(aus, expression_names)
    return np.clip(left @ ML + right @ MR, 0.0, 1.0)


def prototype_shape_weights(emotion: str, expression_names: Sequence[str],
                            intensity: float = 1.0) -> np.ndarray:
    """ICT shape weights (E,) of an emotion's prototype, scaled by ``intensity``."""
    if emotion == NEUTRAL:
        return np.zeros(len(expression_names))
    if emotion not in EMOTION_PROTOTYPES:
        raise KeyError(f"unknown expression code {emotion!r}; known: {', '.join(EXPRESSIONS)}")
    return shape_weights({au: intensity * w for au, w in EMOTION_PROTOTYPES[emotion]},
                         expression_names)
