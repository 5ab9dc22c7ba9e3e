"""Errors a user can act on.

Every exception raised for a user's mistake (bad file, bad mesh, bad parameter) is a
``TesseraError``; the CLI prints its message as one line on stderr and exits non-zero.
"""


class TesseraError(Exception):
    """A problem with the user's input, stated so that the user can fix it."""


class MeshError(TesseraError):
    """The mesh cannot be used as given (unreadable, empty, non-manifold, ...)."""


class ParameterError(TesseraError, ValueError):
    """A parameter is out of its allowed range; the message names it and the range."""


class BackendError(TesseraError):
    """A compute backend was asked for but cannot run here."""
