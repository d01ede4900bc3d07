"""How a control is named on the object: ``facetensor_<name>`` drives the shape key ``ft_<name>``."""
from __future__ import annotations

import re

from ..errors import InputError

PROPERTY_PREFIX = "facetensor_"
SHAPE_KEY_PREFIX = "ft_"
MARK = "facetensor:"  # starts every control's tooltip (facetensor 0.1.0 read its family from there)
_NAME = re.compile(r"[0-9A-Za-z_]+")


def safe_name(text) -> str:
    """``text`` with every character but letters, digits and _ turned into _."""
    return re.sub(r"[^0-9A-Za-z_]", "_", str(text))


def check_name(name: str) -> str:
    """``name`` if it can name a control (a property, a shape key and a driver variable), else InputError."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InputError(f"control name {name!r} may hold only letters, digits and _")
    return name


def property_name(name: str) -> str:
    """The control property of control ``name``: ``facetensor_<name>``."""
    return PROPERTY_PREFIX + name


def shape_key_name(name: str) -> str:
    """The shape key of control ``name``: ``ft_<name>``."""
    return SHAPE_KEY_PREFIX + name


def control_name(model) -> str:
    """A two-class model's control name: its target class from the neutral, else ``<from>_to_<to>``."""
    a, b = model.classes
    return safe_name(b if a == "neutral" else f"{a}_to_{b}")


def name_of_property(prop: str) -> str:
    """``facetensor_happiness`` -> ``happiness``."""
    return prop[len(PROPERTY_PREFIX):] if prop.startswith(PROPERTY_PREFIX) else prop
