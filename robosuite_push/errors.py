"""The exception types scripts tell apart: "the user gave us something we cannot use" and a
simulation that went wrong.

Scripts catch :class:`InputError`, print its message as one line and exit with status 2;
:class:`SimulationFault` ends an imitation with status 1 and its progress kept; every other
exception is a bug and keeps its traceback.
"""

from __future__ import annotations

from typing import NoReturn

_interrupt_requested = False


def request_interrupt(signum: int | None = None, frame=None) -> NoReturn:
    """The scripts' SIGINT and SIGTERM handler: remember the request, then raise
    :class:`KeyboardInterrupt`.

    Python ignores an exception raised inside a finalizer (it prints "Exception ignored in ..."),
    and robosuite's MjSim wrappers have ``__del__`` methods: a signal whose handler runs there is
    lost. Long loops call :func:`check_interrupt`, which raises it again."""
    global _interrupt_requested
    _interrupt_requested = True
    raise KeyboardInterrupt


def check_interrupt() -> None:
    """Raise :class:`KeyboardInterrupt` if :func:`request_interrupt` ran and its exception was lost."""
    global _interrupt_requested
    if _interrupt_requested:
        _interrupt_requested = False
        raise KeyboardInterrupt


class InputError(Exception):
    """A user's input (file, option, value) cannot be used.

    The message names the file or option and the problem, in one line, e.g.
    ``"camera.json: missing field 'fx'"``.
    """


class SimulationFault(RuntimeError):
    """The execution env went somewhere it should not (box tipped, off the table, NaN), or no
    candidate could be simulated safely. ``step`` says where the run stopped."""

    def __init__(self, message: str, step: int) -> None:
        super().__init__(message)
        self.step = step
