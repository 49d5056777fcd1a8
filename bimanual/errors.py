"""Project exceptions: errors a user can cause, with a message that says what to fix."""


class BimanualError(Exception):
    """Base class of every error a user can cause; the CLI prints it in one line.
    ``parameters``: the names of the Python parameters at fault (the CLI names its options
    for them; the library's message does not)."""

    def __init__(self, message: str = "", parameters: tuple[str, ...] = ()):
        super().__init__(message)
        self.parameters = tuple(parameters)


class InvalidInputError(BimanualError, ValueError):
    """A value is malformed: NaN, a zero vector, a negative friction, a wrong shape."""

