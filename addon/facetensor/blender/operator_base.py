"""What every operator shares: the mesh check, reporting a refused input, opening the file
browser first, progress for a long step, and the length-unit menu.

The pattern (docs/architecture.md): an operator checks everything before it changes anything,
calls the API (which rolls back what it started) inside ``cancels_on_error``, and reports."""
from __future__ import annotations

import functools
from collections.abc import Callable
from contextlib import contextmanager

import bpy

# What the add-on's API raises for bad input (InputError, FileError, a refused file): each message names
# the file or object and the problem, and the API has left the scene as it was. Anything else is a bug
# and keeps its traceback.
USER_ERRORS = (OSError, ValueError)


def cancels_on_error(execute=None, *, message: Callable | None = None):
    """An operator's ``execute`` whose user errors (``USER_ERRORS``) become its ERROR report and
    CANCELLED, instead of a traceback. ``message(operator, context, error)``, if given, words the
    report (a prefix naming the object, a hint); by default it is the error's own text. Use as
    ``@cancels_on_error`` or ``@cancels_on_error(message=...)``."""
    def wrap(execute):
        @functools.wraps(execute)
        def run(self, context):
            try:
                return execute(self, context)
            except USER_ERRORS as e:
                self.report({"ERROR"}, message(self, context, e) if message else str(e))
                return {"CANCELLED"}
        return run
    return wrap(execute) if execute is not None else wrap


def active_mesh(context):
    """The active object if it is a mesh, else None."""
    obj = context.active_object
    return obj if obj is not None and obj.type == "MESH" else None


class OnMesh:
    """Operators that work on the active mesh object."""

    @classmethod
    def poll(cls, context):
        return active_mesh(context) is not None


class PicksFile:
    """Operators that open the file browser first."""

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


def unit_items(whose: str, auto: str) -> list[tuple[str, str, str]]:
    """The length-unit menu: Auto (``auto`` says how it is found), then mm, cm and m of ``whose``
    coordinates ("The scan's coordinates")."""
    return [("AUTO", "Auto", auto),
            ("mm", "Millimetres", f"{whose} are millimetres"),
            ("cm", "Centimetres", f"{whose} are centimetres"),
            ("m", "Metres", f"{whose} are metres (Blender's default)")]


def chosen_unit(value: str) -> str | None:
    """A unit menu's value for the API: None to detect."""
    return None if value == "AUTO" else value


@contextmanager
def busy(context, text: str, total: int = 1):
    """Progress for a long step: the busy cursor (window_manager.progress_*) and ``text`` in
    the status bar, drawn before the step starts; both cleared after, whatever happens. Yields
    ``advance(done)`` for a step of ``total`` parts (the status bar then shows "done of total")."""
    wm = context.window_manager
    workspace = getattr(context, "workspace", None)
    wm.progress_begin(0, total)
    wm.progress_update(0)

    def show(status):
        if workspace is not None:
            workspace.status_text_set(status)
            if not bpy.app.background and context.window is not None:  # show it before the UI blocks
                bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=1)

    def advance(done: int) -> None:
        wm.progress_update(done)
        if done < total:
            show(f"{text} ({done} of {total} done)")

    show(text)
    try:
        yield advance
        wm.progress_update(total)
    finally:
        wm.progress_end()
        if workspace is not None:
            workspace.status_text_set(None)
