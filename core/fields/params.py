"""Parameters of the layered-field growth, with the paper's coefficients as defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ..errors import ParameterError


@dataclass(frozen=True)
class GrowthParams:
    """Coefficients and numerics of the growth (SPEC section 1).

    mu, contact, gradient, penalty : the model's mu, e, a and w for (cell, base) pairs.
    target_edge : mean edge length the mesh is scaled to, in model units. The coefficients fix
        the band width at about pi*a/sqrt(2w) ~ 1 model unit, so 0.25 makes it about four edges
        wide on every mesh, whatever its size in mm.
    max_edge : edges longer than this (model units) are split before growing; fronts stall on
        triangles much wider than the band (0.4 slows them, 0.5 stops them).
    cfl : fraction of the explicit-Euler stability limit used for the time step.
    stiffness_quantile : the step is limited by this quantile of the vertices' stiffness, not
        by the stiffest vertex (see GrowthProblem).
    slots : fields kept per vertex (largest first); more cells meeting at a vertex are dropped.
    drop_below : field values below this are trimmed to zero after each step.
    base_tol, change_tol : converged when no base value exceeds base_tol and no field value
        changed by more than change_tol in a step (or when nothing can move any more).
    stall_base, stall_change : with frozen cells (active-area regrowth) a little base can be
        trapped where held cells meet (they cannot absorb it) and a vertex shared by several
        held cells can creep by tiny amounts forever; no base above stall_base and no change
        above stall_change count as converged there, and the editor hands the rest of the base
        to the regrown cells.
    max_steps : a growth that has not converged by then raises an error.
    check_every : steps between convergence checks (the OpenCL backend reads back only then).
    """

    mu: float = 0.25
    contact: float = 1.0 / 30.0
    gradient: float = 1.0 / 25.0
    penalty: float = 1.0 / 125.0
    target_edge: float = 0.25
    max_edge: float = 0.35
    cfl: float = 0.8
    stiffness_quantile: float = 0.99
    slots: int = 4
    drop_below: float = 1e-6
    base_tol: float = 1e-3
    change_tol: float = 1e-5
    stall_base: float = 0.05
    stall_change: float = 1e-3
    max_steps: int = 20000
    check_every: int = 10

    def __post_init__(self) -> None:
        positive = ("mu", "gradient", "penalty", "target_edge", "max_edge", "cfl", "base_tol", "change_tol")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ParameterError(f"growth parameter {name} must be > 0, got {getattr(self, name)}")
        if not 0 < self.cfl <= 1.0:
            raise ParameterError(f"growth parameter cfl must be in (0, 1], got {self.cfl}")
        if not 2 <= self.slots <= 8:
            raise ParameterError(f"growth parameter slots must be in [2, 8], got {self.slots}")
        if not 0.5 <= self.stiffness_quantile <= 1.0:
            raise ParameterError(f"growth parameter stiffness_quantile must be in [0.5, 1], got {self.stiffness_quantile}")
        if self.max_steps < 1 or self.check_every < 1:
            raise ParameterError("growth parameters max_steps and check_every must be >= 1")

    def to_dict(self) -> dict:
        return asdict(self)
