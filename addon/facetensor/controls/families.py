"""The families of controls, and how a control made by facetensor 0.1.0 names its family.

A family says what a control's 0 and 1 mean and which sub-panel lists it:

- ``expression``: neutral (0) to an expression's mean (1), from a two-class or a tensor model;
- ``transition``: one expression towards another, from a tensor model's pair;
- ``asm_mode``: one shape mode of an ASM in units of its sd √λ;
- ``landmark``: a source's expression moved onto the face through landmarks;
- ``arkit``: an ARKit blendshape of the ICT model (0 none, 1 full), its shape key named as
  Apple spells it (``eyeBlinkLeft``) so that mocap retargets by name.

New families (ARKit blendshapes, a user's own head) add a name here.
"""
from __future__ import annotations

from ..errors import InputError

EXPRESSION, TRANSITION, ASM_MODE, LANDMARK, ARKIT = "expression", "transition", "asm_mode", "landmark", "arkit"
FAMILIES = (EXPRESSION, TRANSITION, ASM_MODE, LANDMARK, ARKIT)
# How reports and panels name each family's controls, in the plural
FAMILY_LABELS = {EXPRESSION: "expressions", TRANSITION: "transitions", ASM_MODE: "ASM modes",
                 LANDMARK: "landmark transfers", ARKIT: "ARKit shapes"}
TRANSITION_STYLES = ("direction", "blend")


def check_family(family: str) -> str:
    """``family`` if it is one of ``FAMILIES``, else InputError."""
    if family not in FAMILIES:
        raise InputError(f"control family {family!r} is not one of {', '.join(FAMILIES)}")
    return family


def family_from_legacy_text(text: str) -> str:
    """The family of a control without a record (facetensor 0.1.0), read from its tooltip
    after "facetensor:": "transition ...", "ASM mode ...", "landmark ...", anything else is
    an expression (0.1.0 wrote "neutral (0) to happiness (1), ...")."""
    text = text.lstrip()
    if text.startswith("transition"):
        return TRANSITION
    if text.startswith("ASM mode"):
        return ASM_MODE
    if text.startswith("landmark"):
        return LANDMARK
    return EXPRESSION


def check_transition_style(style: str | None) -> str:
    """``style`` if it is one of ``TRANSITION_STYLES``, else InputError."""
    if style not in TRANSITION_STYLES:
        raise InputError(f"transition_style must be one of {', '.join(TRANSITION_STYLES)}, got {style!r}")
    return style
