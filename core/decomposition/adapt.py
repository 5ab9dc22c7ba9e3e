"""Local adaptation: where one place of a model lacks room for the design, change it there and go on.

A decomposition attempt that does not fit somewhere raises :class:`core.errors.Misfit` naming
the cells (or the point) concerned. :func:`adapt_until_it_fits` then changes the design at that
place only and tries again, until an attempt succeeds:

1. where a cell lacks room (too small for the border and the steps, a border that stopped
   short, a shell in pieces or none), the cell's border (its half of the skeleton between it and
   its neighbours) narrows to ``NARROWING`` of its width (for a border that stopped short: to a
   little less than it reached), down to ``MIN_BORDER`` mm;
2. a cell whose border is already that narrow, or where the surface bends too sharply for the
   parts (a shell touching the skeleton, a clearance that cannot be kept, a part that is not
   closed, too little room), merges with its smallest neighbour when it is small (under
   ``SMALL_CELL`` of the mean cell area; at most ``MERGE_SHARE`` of the cells merge), and
   otherwise is *closed*: the whole cell becomes skeleton (the band's full depth), with no shell.

Shells that lack room for their thickness are thinned in place (``parts.shell_parts``), not
here. Every change is an :class:`Adaptation` in the decomposition's report; cells are named by
their index in the tessellation given (a merged cell keeps the smaller index). An attempt that
cannot be adapted (no neighbour to merge with, a misfit with no cell) is refused with the
original message and what was tried.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from ..errors import Misfit
from ..tessellation.tessellate import Tessellation

MIN_BORDER = 1.2  # mm: the narrowest per-cell border (with a neighbour's, the wall stays >= 1.2 mm; MJF walls >= 0.6)
NARROWING = 0.7  # share of its width a cell's border keeps per narrowing
REACHED_SHARE = 0.9  # a border that stopped short narrows to this share of what it reached
GLOBAL_SHARE = 0.6  # more cells than this share too small for their border, or closed and merged: refused
# (at 0.25, 10 of the 32 corpus runs were refused; at 0.6, 8 of those 10 adapt to a result, more cells closed)
MAX_ROUNDS = 40  # attempts before giving up
MERGE_SHARE = 0.2  # merges allowed, as a share of the cells: past it the model is refused (too coarse a result)
SMALL_CELL = 0.5  # a cell below this share of the mean cell area merges rather than narrowing again
ROOM_KINDS = ("cell_too_small", "border_stopped", "shell_pieces", "no_shell", "edge_beyond_steps")  # a border narrows


@dataclass(frozen=True)
class Adaptation:
    """One local change of the design.

    kind : ``border_narrowed``, ``cells_merged``, ``cell_closed``, ``shell_thinned`` or ``shell_overhangs``
    cells : cells of the tessellation given
    where_mm : (x, y, z) mm or None
    change : what was changed, in words; amount_mm : by how much (mm) or None
    why : the misfit it answers
    """

    kind: str
    cells: tuple[int, ...]
    where_mm: tuple[float, ...] | None
    change: str
    amount_mm: float | None
    why: str

    def to_dict(self) -> dict:
        out = asdict(self)
        out["cells"] = list(self.cells)
        out["where_mm"] = None if self.where_mm is None else list(self.where_mm)
        return out


def summary_line(adaptations: list[Adaptation] | list[dict], n_cells: int) -> str:
    """One line for stderr: how many adaptations of each kind, over how many cells."""
    rows = [a.to_dict() if isinstance(a, Adaptation) else a for a in adaptations]
    kinds: dict[str, int] = {}
    for a in rows:
        kinds[a["kind"]] = kinds.get(a["kind"], 0) + 1
    touched = {c for a in rows for c in a["cells"]}
    what = ", ".join(f"{k} {kind.replace('_', ' ')}" for kind, k in sorted(kinds.items()))
    return (f"adapted locally: {what} ({len(touched)} of {n_cells} cells); see adaptations in report.json, "
            "--strict refuses instead")


Attempt = Callable[[Tessellation, dict[int, float], set[int]], object]


class _Design:
    """The adapted design: the tessellation (through an editor, for merges), each cell's border
    and the closed cells, all by editor cell id (the index in the tessellation given)."""

    def __init__(self, tess: Tessellation, backend, border: float, per_cell_border) -> None:
        from ..editing.editor import TessellationEditor

        self.editor = TessellationEditor.from_tessellation(tess, backend)
        self.default = border
        self.borders = {int(c): float(w) for c, w in (per_cell_border or {}).items()}
        self.closed: set[int] = set()
        self.done: list[Adaptation] = []
        self.current = tess
        self.cells_given = tess.n_cells

    @property
    def ids(self) -> list[int]:
        return self.editor.cell_ids

    def run(self, attempt: Attempt):
        ids = self.ids
        return attempt(self.current, {ids.index(c): w for c, w in self.borders.items()},
                       {ids.index(c) for c in self.closed})

    def width(self, cell: int) -> float:
        return self.borders.get(cell, self.default)

    def small(self, cell: int) -> bool:
        return _area(self.editor, cell) < SMALL_CELL * _area(self.editor, None) / len(self.ids)

    def may_merge(self) -> bool:
        return sum(a.kind == "cells_merged" for a in self.done) < max(2, MERGE_SHARE * self.cells_given)

    def coarse(self) -> bool:
        """Whether more than GLOBAL_SHARE of the cells given are closed or merged away."""
        merged = sum(a.kind == "cells_merged" for a in self.done)
        return len(self.closed) + merged > GLOBAL_SHARE * self.cells_given

    def narrow(self, cell: int, to: float, where, why: str) -> Adaptation:
        width = self.width(cell)
        self.borders[cell] = to
        return self._note(Adaptation("border_narrowed", (cell,), where, f"cell {cell}'s border narrowed from "
                                     f"{width:.2f} to {to:.2f} mm", width - to, why))

    def merge(self, cell: int, neighbour: int, where, why: str) -> Adaptation:
        """Merge two neighbouring cells (into the smaller id, with the default border)."""
        self.editor.merge([cell, neighbour])
        keep = min(cell, neighbour)
        for c in (cell, neighbour):
            self.borders.pop(c, None)
        self.closed.discard(max(cell, neighbour))
        self.current = self.editor.to_tessellation()
        return self._note(Adaptation("cells_merged", (cell, neighbour), where, f"cell {cell} merged with its "
                                     f"neighbour {neighbour} (into cell {keep})", None, why))

    def close(self, cell: int, where, why: str) -> Adaptation:
        self.closed.add(cell)
        return self._note(Adaptation("cell_closed", (cell,), where, f"cell {cell} closed: all skeleton, no shell",
                                     None, why))

    def _note(self, change: Adaptation) -> Adaptation:
        self.done.append(change)
        return change


def adapt_until_it_fits(tess: Tessellation, border: float, attempt: Attempt, backend,
                        room: Callable[[Tessellation], np.ndarray], per_cell_border: dict[int, float] | None = None,
                        say: Callable[[str], None] | None = None) -> tuple[object, list[Adaptation], list[int]]:
    """Run ``attempt(tessellation, per_cell_border, closed_cells)`` until it raises no Misfit,
    adapting the design after each (see the module doc). ``border`` : the default border width,
    mm; ``backend`` : the growth backend (named in the merged tessellation); ``room(tessellation)``
    : (cells,) mm, the widest border each cell has room for (before any attempt, every cell
    with less room than its border narrows to it at once, or merges, or closes).

    Returns what the attempt returned, the adaptations made (in order) and, for each cell of
    the tessellation the attempt succeeded on, its index in ``tess``."""
    design = _Design(tess, backend, border, per_cell_border)
    widths = np.array([design.width(c) for c in range(tess.n_cells)])
    if np.mean(room(tess) < widths) > GLOBAL_SHARE:   # the parameters do not suit the model: no local matter
        return attempt(tess, dict(design.borders), set()), [], list(range(tess.n_cells))
    _fit_borders(design, room)
    for _ in range(MAX_ROUNDS):
        ids = design.ids
        try:
            return design.run(attempt), design.done, ids
        except Misfit as misfit:
            cells = [ids[c] for c in misfit.cells if 0 <= c < len(ids)] or _cells_at(design.current, ids, misfit.point)
            open_cells = [c for c in cells if c not in design.closed]
            if not open_cells:
                raise Misfit(f"{misfit} (adapting locally: {_tried(design.done)}; no open cell left to change "
                             "there)", misfit.kind, misfit.cells, misfit.point, misfit.value) from misfit
            change = _adapt(design, open_cells[0], misfit)
            if design.coarse():
                raise Misfit(f"{misfit} (adapting locally would close or merge more than {GLOBAL_SHARE:.0%} of the "
                             "cells: these parameters do not suit this model; use a thinner --shell, fewer --steps, "
                             "fewer cells or a larger model)", misfit.kind, misfit.cells, misfit.point,
                             misfit.value) from misfit
            if say:
                say(f"{change.change} ({misfit.kind.replace('_', ' ')})")
    raise Misfit(f"no design fits after {MAX_ROUNDS} local adaptations ({_tried(design.done)}); use fewer cells or a "
                 "larger model", "cell_too_small")


def _fit_borders(design: _Design, room: Callable[[Tessellation], np.ndarray]) -> None:
    """Before any attempt: narrow every border wider than its cell has room for (to at least
    MIN_BORDER); a cell without room for that merges (when small) or closes."""
    fits = dict(zip(design.ids, room(design.current)))   # by cell id; measured again after a merge
    for c in list(design.ids):
        if c not in fits or c in design.closed:
            continue   # merged away
        fits_k = fits[c]
        why = f"cell {c} has room for a border of {fits_k:.2f} mm with the steps under its shell"
        if fits_k >= design.width(c):
            continue
        if fits_k >= MIN_BORDER:
            design.narrow(c, max(MIN_BORDER, 0.98 * fits_k), None, why)
            continue
        neighbour = _smallest_neighbour(design.editor, c) if design.small(c) and design.may_merge() else None
        if neighbour is not None:
            design.merge(c, neighbour, None, why)
            fits = dict(zip(design.ids, room(design.current)))
        else:
            design.close(c, None, why)


def _tried(done: list[Adaptation]) -> str:
    return f"{len(done)} changes made before" if done else "no change made before"


NEAR_VERTICES = 64  # growth-mesh vertices searched around a misfit's place for the cells there


def _cells_at(tess: Tessellation, ids: list[int], point) -> list[int]:
    """The cells (editor ids) around ``point`` (mm), nearest first: those of the growth-mesh
    vertices nearest it (a place on a closed cell's skeleton names the open cells beside it too)."""
    if point is None:
        return []
    k = min(NEAR_VERTICES, len(tess.context.vertices))
    _, near = cKDTree(tess.context.vertices).query(np.asarray(point, dtype=float), k=k)
    labels = tess.labels[np.atleast_1d(near)]
    order = [int(c) for c in dict.fromkeys(labels.tolist()) if c >= 0]
    return [ids[c] for c in order]


def _adapt(design: _Design, cell: int, misfit: Misfit) -> Adaptation:
    """One step of the ladder for ``cell``: narrow its border (a misfit of room), merge it (a
    small cell), or close it (all skeleton, no shell)."""
    width = design.width(cell)
    where, why = misfit.point, str(misfit)
    small = design.small(cell)
    if width > MIN_BORDER + 1e-9 and misfit.kind in ROOM_KINDS \
            and not (small and misfit.kind in ("no_shell", "shell_pieces")):
        narrower = width * NARROWING if misfit.kind not in ("no_shell", "shell_pieces") else MIN_BORDER
        if misfit.kind == "border_stopped" and misfit.value:
            narrower = min(narrower, REACHED_SHARE * misfit.value)
        return design.narrow(cell, max(MIN_BORDER, narrower), where, why)
    neighbour = _smallest_neighbour(design.editor, cell) if small and design.may_merge() else None
    if neighbour is not None:
        return design.merge(cell, neighbour, where, why)
    return design.close(cell, where, why)


def _area(editor, cell: int | None) -> float:
    """mm^2 of a cell (of the whole surface for None)."""
    mass = editor.context.input_mass
    return float(mass.sum() if cell is None else mass[editor.input_labels == cell].sum())


def _smallest_neighbour(editor, cell: int) -> int | None:
    pairs = editor.adjacency()
    mine = [int(b if a == cell else a) for a, b in pairs if cell in (a, b)]
    if not mine:
        return None
    return min(mine, key=lambda c: (_area(editor, c), c))
