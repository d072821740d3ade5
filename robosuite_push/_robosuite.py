"""Import robosuite without its import-time noise.

robosuite 1.5.2 logs, at every import, that it has no private macro file and that optional
packages (robosuite_models, mink) are missing — none of which matters here, and all of which
would break the one-line error messages of this project's scripts. This module imports it with
stderr captured, passes on any *other* output, points robosuite's console log handler back at
the real stderr, and keeps only its warnings and errors (not its INFO lines) from then on.
"""

from __future__ import annotations

import contextlib
import io
import logging
import sys

_BENIGN = ("private macro file", "macros.py", "setup_macros.py", "robosuite_models", "mink-based whole-body IK")


def import_robosuite():
    """``import robosuite``, quietly; returns the module."""
    if "robosuite" in sys.modules:
        return sys.modules["robosuite"]
    captured = io.StringIO()
    with contextlib.redirect_stderr(captured):
        import robosuite
    for line in captured.getvalue().splitlines():
        if line.strip() and not any(key in line for key in _BENIGN):
            print(line, file=sys.stderr)
    logger = logging.getLogger("robosuite_logs")
    for handler in logger.handlers:
        if type(handler) is logging.StreamHandler:
            handler.setStream(sys.stderr)
            handler.setLevel(logging.WARNING)
    return robosuite
