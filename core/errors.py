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


class GrowthStalled(TesseraError):
    """Field growth did not reach its equilibrium within the step limit (very uneven triangles,
    or regions no seed reaches); tessellation starts again from a warm Voronoi state once."""


class BackendError(TesseraError):
    """A compute backend was asked for but cannot run here."""


class Misfit(ParameterError):
    """The design does not fit at one place of the model; a decomposition that adapts locally
    (``core.decomposition.adapt``) changes the design there and tries again.

    kind : what did not fit: ``cell_too_small``, ``border_stopped``, ``shell_pieces``,
        ``no_shell``, ``edge_beyond_steps``, ``too_curved``, ``clearance``, ``touching`` or
        ``not_closed``
    cells : the cells concerned (indices of the tessellation decomposed), may be empty
    point : (x, y, z) mm where, or None
    value : a measured amount in mm that says how far it fell short (the border width reached,
        the room left, the gap), or None
    """

    def __init__(self, message: str, kind: str, cells=(), point=None, value: float | None = None) -> None:
        super().__init__(message)
        self.kind = kind
        self.cells = tuple(int(c) for c in cells)
        self.point = None if point is None else tuple(float(x) for x in point)
        self.value = None if value is None else float(value)
