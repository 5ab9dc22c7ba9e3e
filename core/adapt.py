"""Local adaptation: where one place of a model lacks room for the design, change it there and go on.

A decomposition attempt that does not fit somewhere raises :class:`core.errors.Misfit` naming
the cells (or the point) concerned. :func:`adapt_until_it_fits` then changes the design at that
place only and tries again, until an attempt succeeds:

1. where a cell lacks room (too small for the border and the steps, a border that stopped
   short, a shell in pieces or none), the cell's border (its half of the skeleton between it and
   its neighbours) narrows to ``NARROWING`` of its width (for a border that stopped short: to a
   little less than it reached), down to ``MIN_BORDER`` mm;
2. a cell whose border is already that narrow, and a cell where the surface bends too sharply
   for the parts (a shell touching the skeleton, a clearance that cannot be kept, a part that is
   not closed, too little room for the skeleton), merges with its smallest neighbour (the merged
   cell's border is the default again): the bend then lies under one shell, away from the walls.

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

from .errors import Misfit
from .tessellation import Tessellation

MIN_BORDER = 1.2  # mm: the narrowest per-cell border (with a neighbour's, the wall stays >= 1.2 mm; MJF walls >= 0.6)
NARROWING = 0.7  # share of its width a cell's border keeps per narrowing
REACHED_SHARE = 0.9  # a border that stopped short narrows to this share of what it reached
GLOBAL_SHARE = 0.25  # more cells than this share too small for their border: refused as it is (not adapted)
MAX_ROUNDS = 40  # attempts before giving up
MERGE_SHARE = 0.2  # merges allowed, as a share of the cells: past it the model is refused (too coarse a result)
SMALL_CELL = 0.5  # a cell below this share of the mean cell area merges rather than narrowing again
ROOM_KINDS = ("cell_too_small", "border_stopped", "shell_pieces", "no_shell", "edge_beyond_steps")  # a border narrows


@dataclass(frozen=True)
class Adaptation:
    """One local change of the design.

    kind : ``border_narrowed``, ``cells_merged`` or ``shell_thinned``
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


Attempt = Callable[[Tessellation, dict[int, float]], object]


def adapt_until_it_fits(tess: Tessellation, border: float, attempt: Attempt, backend,
                        room: Callable[[Tessellation], np.ndarray], per_cell_border: dict[int, float] | None = None,
                        say: Callable[[str], None] | None = None) -> tuple[object, list[Adaptation], list[int]]:
    """Run ``attempt(tessellation, per_cell_border)`` until it raises no Misfit, adapting the
    design after each (see the module doc). ``border`` : the default border width, mm;
    ``backend`` : the growth backend (named in the merged tessellation); ``room(tessellation)``
    : (cells,) mm, the widest border each cell has room for (before any attempt, every cell
    with less room than its border narrows to it at once, or merges).

    Returns what the attempt returned, the adaptations made (in order) and, for each cell of
    the tessellation the attempt succeeded on, its index in ``tess``."""
    from .editor import TessellationEditor

    editor = TessellationEditor.from_tessellation(tess, backend)
    borders = {int(c): float(w) for c, w in (per_cell_border or {}).items()}   # by editor cell id
    widths = np.array([borders.get(c, border) for c in range(tess.n_cells)])
    if np.mean(room(tess) < widths) > GLOBAL_SHARE:   # the parameters do not suit the model: no local matter
        return attempt(tess, dict(borders)), [], list(range(tess.n_cells))
    done: list[Adaptation] = []
    current = _fit_borders(editor, tess, borders, border, room, done)
    for _ in range(MAX_ROUNDS):
        ids = editor.cell_ids
        try:
            return attempt(current, {ids.index(c): w for c, w in borders.items()}), done, ids
        except Misfit as misfit:
            cells = [ids[c] for c in misfit.cells if 0 <= c < len(ids)] or _cells_at(current, ids, misfit.point)
            if not cells:
                raise
            merges = sum(a.kind == "cells_merged" for a in done)
            change = _adapt(editor, borders, border, cells[0], misfit,
                            may_merge=merges < max(2, MERGE_SHARE * len(tess.seeds)))
            if change is None and _smallest_neighbour(editor, cells[0]) is None:
                seed = current.seeds[ids.index(cells[0])]
                raise Misfit(f"{misfit} (adapting locally: cell {cells[0]} is a separate piece of the model on its own, "
                             "with no neighbour to merge with)", "isolated", [ids.index(cells[0])],
                             current.context.vertices[seed], misfit.value) from misfit
            if change is None:
                raise Misfit(f"{misfit} (adapting locally: {_tried(done)}; nothing left to change in cell "
                             f"{cells[0]}: its border is {MIN_BORDER:g} mm and it has no neighbour to merge with, or "
                             f"{MERGE_SHARE:.0%} of the cells have merged already)", misfit.kind, misfit.cells,
                             misfit.point, misfit.value) from misfit
            done.append(change)
            if say:
                say(f"{change.change} ({misfit.kind.replace('_', ' ')})")
            if change.kind == "cells_merged":
                current = editor.to_tessellation()
    raise Misfit(f"no design fits after {MAX_ROUNDS} local adaptations ({_tried(done)}); use fewer cells or a larger "
                 "model", "cell_too_small")


def _fit_borders(editor, tess: Tessellation, borders: dict[int, float], default: float,
                 room: Callable[[Tessellation], np.ndarray], done: list[Adaptation]) -> Tessellation:
    """Narrow, before any attempt, every border wider than its cell has room for (at least
    MIN_BORDER); merge the cells without room for that, smallest first, until all fit."""
    current = tess
    for _ in range(len(editor.cell_ids)):
        ids = editor.cell_ids
        fits = room(current)
        short = [(fits[k], c) for k, c in enumerate(ids) if fits[k] < MIN_BORDER]
        if short:
            cell = min(short)[1]
            merges = sum(a.kind == "cells_merged" for a in done)
            neighbour = _smallest_neighbour(editor, cell) if merges < max(2, MERGE_SHARE * len(tess.seeds)) else None
            if neighbour is None:
                break   # the attempt refuses it, naming it
            done.append(_merge(editor, borders, cell, neighbour, None, f"cell {cell} has room for a border of "
                               f"{min(short)[0]:.2f} mm only, less than {MIN_BORDER:g} mm"))
            current = editor.to_tessellation()
            continue
        for k, c in enumerate(ids):
            width = borders.get(c, default)
            if fits[k] < width:
                narrower = max(MIN_BORDER, 0.98 * fits[k])
                borders[c] = narrower
                done.append(Adaptation("border_narrowed", (c,), None, f"cell {c}'s border narrowed from {width:.2f} "
                                       f"to {narrower:.2f} mm", width - narrower,
                                       f"cell {c} has room for a border of {fits[k]:.2f} mm with the steps under "
                                       "its shell"))
        break
    return current


def _merge(editor, borders: dict[int, float], cell: int, neighbour: int, where, why: str) -> Adaptation:
    """Merge two neighbouring cells (into the smaller id, with the default border)."""
    editor.merge([cell, neighbour])
    keep = min(cell, neighbour)
    for c in (cell, neighbour):   # the merged cell gets the default border again
        borders.pop(c, None)
    return Adaptation("cells_merged", (cell, neighbour), where, f"cell {cell} merged with its neighbour {neighbour} "
                      f"(into cell {keep})", None, why)


def _tried(done: list[Adaptation]) -> str:
    return f"{len(done)} changes made before" if done else "no change made before"


def _cells_at(tess: Tessellation, ids: list[int], point) -> list[int]:
    """The cell (editor id) at the growth-mesh vertex nearest ``point`` (mm), or none."""
    if point is None:
        return []
    _, v = cKDTree(tess.context.vertices).query(np.asarray(point, dtype=float))
    label = int(tess.labels[int(v)])
    return [ids[label]] if label >= 0 else []


def _adapt(editor, borders: dict[int, float], default: float, cell: int, misfit: Misfit,
           may_merge: bool = True) -> Adaptation | None:
    """Narrow ``cell``'s border or merge it with its smallest neighbour; None when neither can."""
    width = borders.get(cell, default)
    where = misfit.point
    why = str(misfit)
    small = _area(editor, cell) < SMALL_CELL * _area(editor, None) / len(editor.cell_ids)
    narrowed = cell in borders and borders[cell] < default
    if width > MIN_BORDER + 1e-9 and misfit.kind in ROOM_KINDS and not (small and narrowed) \
            and not (small and misfit.kind in ("no_shell", "shell_pieces")):
        narrower = width * NARROWING
        if misfit.kind == "border_stopped" and misfit.value:
            narrower = min(narrower, REACHED_SHARE * misfit.value)
        narrower = max(MIN_BORDER, narrower)
        borders[cell] = narrower
        return Adaptation("border_narrowed", (cell,), where, f"cell {cell}'s border narrowed from {width:.2f} to "
                          f"{narrower:.2f} mm", width - narrower, why)
    neighbour = _smallest_neighbour(editor, cell) if may_merge else None
    if neighbour is None:
        return None
    return _merge(editor, borders, cell, neighbour, where, why)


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
