"""The exception types scripts tell apart: "the user gave us something we cannot use" and a
simulation that went wrong.

Scripts catch :class:`InputError`, print its message as one line and exit with status 2;
:class:`SimulationFault` ends an imitation with status 1 and its progress kept; every other
exception is a bug and keeps its traceback.
"""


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
