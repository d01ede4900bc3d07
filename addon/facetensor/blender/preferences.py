"""The add-on's preferences: where the ICT Face Model data is, for an artist who starts
Blender from the desktop (no FACETENSOR_ICT in the environment).

The bpy-free layer never imports bpy: the preference is handed to
``facetensor.data.ict.fallback_path``, which ``find_ict`` uses when FACETENSOR_ICT is unset.
"""
from __future__ import annotations

import os

import bpy
from bpy.props import StringProperty

from ..data import ict
from . import registration

ADDON = __package__.rpartition(".")[0]  # "facetensor", or "bl_ext.<repo>.facetensor" for an extension


def _apply(path: str) -> None:
    """Hand the folder to the data layer and forget a template loaded from elsewhere."""
    ict.fallback_path = bpy.path.abspath(path) if path else None
    registration.templates.clear()


def _changed(self, context):
    _apply(self.ict_path)


class FACETENSOR_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    ict_path: StringProperty(
        name="ICT Data", subtype="DIR_PATH", default="", update=_changed,
        description="The ICT Face Model folder (a clone of github.com/ICT-VGL/ICT-FaceKit), used when the "
                    "FACETENSOR_ICT environment variable is not set")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "ict_path")
        if os.environ.get(ict.ENV_VAR):
            layout.label(text=f"{ict.ENV_VAR} is set and wins: {os.environ[ict.ENV_VAR]}", icon="INFO")


def preferences(context=None):
    """This add-on's preferences (None if Blender has not registered them)."""
    addon = (context or bpy.context).preferences.addons.get(ADDON)
    return addon.preferences if addon is not None else None


def register() -> None:
    prefs = preferences()
    if prefs is not None and prefs.ict_path:
        _apply(prefs.ict_path)


def unregister() -> None:
    ict.fallback_path = None


classes = (FACETENSOR_AP_preferences,)
