"""What the operators share: reporting a refused input, and opening the file browser first."""
from __future__ import annotations

import functools

# What the add-on's API raises for bad input (InputError, FileError, a refused file): each message names
# the file or object and the problem, and the API has left the scene as it was.
USER_ERRORS = (OSError, ValueError)


def cancels_on_error(execute):
    """An operator's ``execute`` whose user errors (``USER_ERRORS``) become its ERROR report and
    CANCELLED, instead of a traceback."""
    @functools.wraps(execute)
    def run(self, context):
        try:
            return execute(self, context)
        except USER_ERRORS as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
    return run


class PicksFile:
    """Operators that open the file browser first."""

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}
