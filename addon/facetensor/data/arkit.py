"""ARKit blendshape names for the ICT model's expression shapes.

The ICT Face Model's 53 expression shapes (``vertex_indices.json``) are ARKit's, named with
``_L``/``_R`` suffixes; Apple spells them ``...Left``/``...Right`` (``eyeBlink_L`` ->
``eyeBlinkLeft``). Sides: ICT's ``_L`` shapes move the vertices at +x of the ICT head, which
faces +z with y up, so +x is the subject's own left; that is ARKit's sense ("left" is the
face's own left, as ``ARFaceAnchor`` describes it), so ``_L`` maps to ``Left``.

Where ICT splits a shape that ARKit has once, the halves are summed: ``browInnerUp`` =
``browInnerUp_L`` + ``browInnerUp_R``, ``cheekPuff`` = ``cheekPuff_L`` + ``cheekPuff_R``.
ARKit's ``tongueOut`` has no ICT shape (the ICT tongue has no expression), so 51 of ARKit's 52
names are offered. ICT's extra ``cheekRaiser_*`` and ``PupilDilate_*`` are not ARKit names and
are left out. Apple's order (``ARFaceAnchor.BlendShapeLocation``) is kept in ``ARKIT_NAMES``.
"""
from __future__ import annotations

# ARKit's 52 blendshape locations, as Apple spells them.
ARKIT_NAMES = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft",
    "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight", "jawForward", "jawLeft", "jawRight", "jawOpen", "mouthClose",
    "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight", "mouthSmileLeft", "mouthSmileRight",
    "mouthFrownLeft", "mouthFrownRight", "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft",
    "mouthStretchRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft", "noseSneerRight", "tongueOut",
)
NOT_IN_ICT = ("tongueOut",)
SUMMED = {"browInnerUp": ("browInnerUp_L", "browInnerUp_R"), "cheekPuff": ("cheekPuff_L", "cheekPuff_R")}


def ict_name(arkit: str) -> tuple[str, ...]:
    """The ICT shape(s) of an ARKit name: ``eyeBlinkLeft`` -> ("eyeBlink_L",)."""
    if arkit in SUMMED:
        return SUMMED[arkit]
    for side, suffix in (("Left", "_L"), ("Right", "_R")):
        if arkit.endswith(side) and arkit not in ("jawLeft", "jawRight", "mouthLeft", "mouthRight"):
            return (arkit[: -len(side)] + suffix,)
    return (arkit,)


def arkit_shapes(expression_names) -> dict[str, tuple[str, ...]]:
    """Every ARKit name the model's expression shapes give, in Apple's order -> its ICT shape(s)."""
    have = set(expression_names)
    out = {}
    for name in ARKIT_NAMES:
        parts = ict_name(name)
        if all(p in have for p in parts):
            out[name] = parts
    return out


def mirror(arkit: str) -> str:
    """The other side's name (``eyeBlinkLeft`` <-> ``eyeBlinkRight``); unpaired names as they are."""
    for a, b in (("Left", "Right"), ("Right", "Left")):
        if arkit.endswith(a):
            other = arkit[: -len(a)] + b
            if other in ARKIT_NAMES:
                return other
    return arkit
