"""Project exceptions: errors a user can cause, with a message that says what to fix."""


class BimanualError(Exception):
    """Base class of every error a user can cause; the CLI prints it in one line."""


class InvalidInputError(BimanualError, ValueError):
    """A value is malformed: NaN, a zero vector, a negative friction, a wrong shape."""

