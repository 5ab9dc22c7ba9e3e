"""The growth loop shared by all backends: step until converged, with progress and errors."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ..errors import GrowthStalled
from .problem import GrowthProblem
from .state import FieldState, Pins


@dataclass(frozen=True)
class StepStats:
    """What one step did: vertices updated and the largest value change."""

    active: int
    change: float


@dataclass(frozen=True)
class GrowthRun:
    """Outcome of growing fields to equilibrium."""

    state: FieldState
    steps: int
    seconds: float
    converged: bool


ProgressFn = Callable[[int, int, float], None]  # (step, active vertices, max base)


class FieldBackend(Protocol):
    """What a backend offers: a name, a device description, a state conversion, a step."""

    name: str
    device: str

    def to_native(self, state: FieldState) -> FieldState: ...

    def step(self, problem: GrowthProblem, st: FieldState, n_cells: int, movable: np.ndarray | None,
             frozen_cells: np.ndarray | None = None, measure: bool = True) -> StepStats: ...


def grow_fields(
    backend,
    problem: GrowthProblem,
    state: FieldState,
    pins: Pins,
    movable: np.ndarray | None = None,
    progress: ProgressFn | None = None,
    frozen_cells: np.ndarray | None = None,
    steps: int | None = None,
) -> GrowthRun:
    """Grow ``state`` (not modified) to equilibrium on ``backend``; seeds pinned at 1.

    movable : (n,) bool or None; vertices outside it keep their values (active-area editing).
    frozen_cells : (c,) bool or None, indexed by cell id; those cells keep their values
        everywhere while the others and the base share the rest of each vertex.
    steps : run at most this many steps and return without the convergence requirement
        (field reversal advances borders by a chosen distance this way).
    Converged when nothing can move (no vertex sees both a cell and the base), or when the
    base layer is below ``base_tol`` everywhere and no value changes by ``change_tol``.
    """
    p = problem.params
    if hasattr(backend, "grow"):
        return backend.grow(problem, state, pins, movable, progress, frozen_cells, steps)
    st = backend.to_native(state)
    st.pin(pins)
    n_cells = max(pins.n_cells, int(st.ids.max()) + 1, 0 if frozen_cells is None else len(frozen_cells))
    if frozen_cells is not None and len(frozen_cells) < n_cells:
        frozen_cells = np.r_[frozen_cells, np.zeros(n_cells - len(frozen_cells), dtype=bool)]
    t0 = time.perf_counter()
    limit = p.max_steps if steps is None else steps
    fixed = steps is not None
    steps = 0
    converged = False
    while steps < limit:
        stats = backend.step(problem, st, n_cells, movable, frozen_cells,
                             measure=(steps + 1) % p.check_every == 0)
        if stats.active == 0:
            converged = True
            break
        st.pin(pins)
        steps += 1
        if steps % p.check_every == 0:
            max_base = float(st.base.max()) if movable is None else float(st.base[movable].max())
            if progress is not None:
                progress(steps, stats.active, max_base)
            held = frozen_cells is not None and frozen_cells.any()
            base_limit, change_limit = (p.stall_base, p.stall_change) if held else (p.base_tol, p.change_tol)
            if max_base <= base_limit and stats.change < change_limit:
                converged = True
                break
    seconds = time.perf_counter() - t0
    if not converged and not fixed:
        raise GrowthStalled(
            f"field growth did not converge in {p.max_steps} steps; the mesh may have regions no "
            "seed can reach (add seeds there) or very uneven triangles (remesh it)"
        )
    return GrowthRun(st, steps, seconds, converged)
