"""The one exception type that reaches users as a one-line message and exit code 1."""


class PlmdError(Exception):
    """A problem with the user's input or data.

    The message is one sentence that names the file (or argument) and says what to do.
    The CLI prints it without a traceback and exits with status 1.
    """
