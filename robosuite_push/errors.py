"""The one exception type that means "the user gave us something we cannot use".

Scripts catch :class:`InputError`, print its message as one line and exit with status 2; every
other exception is a bug and keeps its traceback.
"""


class InputError(Exception):
    """A user's input (file, option, value) cannot be used.

    The message names the file or option and the problem, in one line, e.g.
    ``"camera.json: missing field 'fx'"``.
    """
