"""How an operator tells the user that something is wrong: once, in one place.

The core raises CalibrationError subclasses with a sentence for the user; an operator whose
`execute` or `invoke` is decorated with `reports_errors` turns one into Blender's error report and
`{'CANCELLED'}`, as glTF-Blender-IO's operators do with their core's errors; the sentence names the
panel's controls, not the command line's flags (wording.py).
"""
from __future__ import annotations

import functools

from ..core.errors import CalibrationError
from .wording import panel_words


def reports_errors(method):
    """Decorate an operator's execute (self, context) or invoke/modal (self, context, event): a
    CalibrationError becomes an ERROR report and {'CANCELLED'}.

    Blender checks each callback's argument count when the class registers, so the wrapper takes
    exactly the arguments of the method it wraps (no *args).
    """

    def run(self, context, *event):
        try:
            return method(self, context, *event)
        except CalibrationError as error:
            self.report({"ERROR"}, panel_words(str(error)))
            return {"CANCELLED"}

    if method.__code__.co_argcount == 2:
        def wrapper(self, context):
            return run(self, context)
    else:
        def wrapper(self, context, event):
            return run(self, context, event)
    return functools.wraps(method)(wrapper)
