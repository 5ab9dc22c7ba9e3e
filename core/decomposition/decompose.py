"""Decomposition: a tessellation becomes a staircase skeleton and one shell per cell (SPEC section 4).

Stages: check the parameters against the cells (before any work), retract the borders by field
reversal, cut the inlay layout, build the shells and the skeleton, and report volumes against a
solid skin of the same outer surface.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import numpy as np

from .adapt import Adaptation, adapt_until_it_fits
from ..errors import Misfit, ParameterError, TesseraError
from ..geometry.distance import measuring_on
from .clearance import (TARGET_SLACK, BelowGaps, LocalMargin, cut_shells_with_clearance, gaps_below_shells,
                        starting_miter, wall_gaps)
from .inlay import InlayLayout, SurfaceOffsets, inlay_layout
from ..geometry.part import Part, stl_safe
from .parts import DecomposeParams, shell_parts, skeleton_part, step_retreat, steps_misfit
from .reversal import MIN_REACHED, Retraction, border_distance, cell_depth, retract
from ..geometry.solids import check_solid, slab_between
from ..tessellation.tessellate import Tessellation

Progress = Callable[[float, str], None]
MIN_OPENING = 1.0  # mm: the opening left in a cell's skeleton under its shell, at the deepest step
# (a cell too small for it is floored: its deepest step closes the cell, and is at least this wide)
MIN_UNDER_SHELL = 0.25  # mm: how far the first step must reach under the shell's edge in a small cell
GAP_TOLERANCE = 0.01  # mm below the clearance that a measured gap may stay before the shells are refused
FINAL_ROUNDS = 2  # rounds of moving the shells' edge after measuring it against the finished skeleton (while short)
FINAL_GAIN = 1.5  # times the shortfall that such a round moves the edge (2 overshot at the bunny's ear: 0.38, then 0.37 mm)
KEEP_UNDER_STEP = 0.5  # share of a step's rise the skeleton keeps under the step below a shell, where room is short
SHORTEST_BORDER = 1.2  # mm: adapting, a border that stops short is kept down to this width (narrower: the cell merges)
MAX_OVERHANG = 0.5  # adapting, a shell's edge may pass its deepest step along this share of its rim at most
FLOOR_SHARE = 0.5  # a finished side gap below this share of the clearance is refused; above, reported


@dataclass
class Decomposition:
    """Parts of a decomposed tessellation.

    shells : one per cell, ordered by cell; skeleton : one per connected band (usually one)
    shell_offset : mm from the skeleton's border to the shells' edge (clearance plus what the
        straight edges between cut vertices and the converging walls need)
    timings : seconds per stage
    """

    tessellation: Tessellation
    params: DecomposeParams
    retraction: Retraction
    layout: InlayLayout
    shells: list[Part]
    skeleton: list[Part]
    shell_offset: float
    side_gap: float
    timings: dict[str, float] = field(default_factory=dict)
    below_gap: float = float("inf")
    below_point: np.ndarray | None = None
    side_point: np.ndarray | None = None
    exact_gap: float = float("inf")  # mm, manifold3d's min gap between shells and skeleton (up to the clearance)
    inlays: np.ndarray | None = None  # (cells,) mm, each cell's step inlay (narrower in small cells)
    floored: np.ndarray | None = None  # (cells,) bool: the deepest step closes the cell (too small for an opening)
    adaptations: list[Adaptation] = field(default_factory=list)  # local changes of the design (core.decomposition.adapt)
    source_cells: list[int] | None = None  # each cell's index in the tessellation given (differs after merges)
    mesh_report: dict | None = None  # what intake found and repaired (core.mesh.intake.MeshReport.to_dict()), when known
    solids: list[Part] = field(default_factory=list)  # separate pieces too small for a cell, printed whole
    set_aside: list[dict] = field(default_factory=list)  # what core.decomposition.pieces took out of the mesh (solids and dropped)
    folds: list[dict] = field(default_factory=list)  # where the skeleton's steps fold over ({cell, faces, where_mm}; parts.skeleton_part)

    def source_cell(self, cell: int) -> int:
        """The index in the tessellation given to ``decompose`` of this decomposition's ``cell``
        (they differ where cells were merged); -1 stays -1."""
        return -1 if cell < 0 else int(cell if self.source_cells is None else self.source_cells[cell])

    @property
    def parts(self) -> list[Part]:
        return self.skeleton + self.shells + self.solids

    def gap_below(self) -> float:
        """The smallest gap (mm) between a shell's bottom and the step under it, as measured
        between the two surfaces (``clearance.gaps_below_shells``); the clearance itself for the
        mould variant, which has no step under the shells."""
        return float(self.below_gap if self.params.n_steps else self.params.clearance)

    def steps_left_out(self) -> dict:
        """Where the steps retreated from under the shells (no room for them): the area (mm^2)
        of the surface above, and the cells it lies in."""
        lay = self.layout
        gone = lay.retreat if lay.retreat is not None else np.zeros(len(lay.faces), dtype=bool)
        tri = lay.vertices[lay.faces[gone]]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
        return {"area_mm2": float(area), "cells": sorted(int(c) for c in np.unique(lay.cell[gone]))}

    def solid_skin_volume(self) -> float:
        """mm^3 of a solid skin of the same outer surface and the shell's thickness."""
        layout = self.layout
        v, f = slab_between(layout.vertices, layout.faces, layout.displacement(0.0), layout.displacement(self.params.shell))
        check = check_solid(v, f)
        if not check.ok:
            raise TesseraError(f"the solid skin for comparison is not a closed solid ({check.status})")
        return check.volume

    def report(self) -> dict:
        """JSON-ready summary: parameters, volumes (mm^3), parts, measured gaps, timings."""
        skeleton = sum(p.volume for p in self.skeleton)
        shells = sum(p.volume for p in self.shells)
        skin = self.solid_skin_volume()
        return {
            "parameters": asdict(self.params),
            "cells": self.tessellation.n_cells,
            "volumes_mm3": {"skeleton": skeleton, "shells": shells, "total": skeleton + shells,
                            "solids": sum(p.volume for p in self.solids),
                            "solid_skin": skin, "saved": skin - (skeleton + shells)},
            "shell_offset_mm": self.shell_offset,
            "side_gap_mm": self.side_gap,
            "side_gap_at_mm": None if self.side_point is None else [float(x) for x in self.side_point],
            "min_gap_mm": self.exact_gap,
            "gap_below_mm": self.gap_below(),
            "gap_below_at_mm": None if self.below_point is None else [float(x) for x in self.below_point],
            "border_width_mm": _width_range(self.retraction.width),
            "steps_left_out": self.steps_left_out(),
            "narrow_steps_mm": {str(c): float(w) for c, w in enumerate(self.inlays if self.inlays is not None else [])
                                if w < self.params.inlay - 1e-9},
            "floored_cells": [] if self.floored is None else [int(c) for c in np.flatnonzero(self.floored)],
            "skeleton_folds": self.folds,
            "mesh": self.mesh_report,
            "pieces_set_aside": self.set_aside,
            "adaptations": [a.to_dict() for a in self.adaptations],
            "adapted_cells": sorted({c for a in self.adaptations for c in a.cells}),
            "source_cells": list(range(self.tessellation.n_cells)) if self.source_cells is None else self.source_cells,
            "warnings": params_warnings(self.params),
            "parts": [part_entry(p) for p in self.parts],
            "timings_s": dict(self.timings),
        }


def _width_range(width: np.ndarray) -> dict:
    """min and max border width (mm) of the cells that retracted (closed cells did not)."""
    w = width[np.isfinite(width)]
    return {"min": float(w.min()) if len(w) else 0.0, "max": float(w.max()) if len(w) else 0.0}


MOULD_NOT_HELD = ("no steps (the mould variant): nothing in these parts holds the shells in the skeleton; "
                  "`tessera fabricate` adds snaps on their sides and pockets in the skeleton's wall for them "
                  "(core.decomposition.shell_snaps); printed from these parts alone, the shells must be glued in")


def params_warnings(params: DecomposeParams) -> list[str]:
    """What a user must know before printing parts made with these parameters."""
    return [MOULD_NOT_HELD] if params.n_steps == 0 else []


def part_entry(part: Part) -> dict:
    """A part's line in a report: name, kind, cell, counts, volume, watertight flag."""
    import manifold3d as m3d

    man = part.manifold()
    ok = man.status() == m3d.Error.NoError and not man.is_empty()
    kind = "shell" if part.cell >= 0 else "solid" if part.name.startswith("solid") else "skeleton"
    return {"name": part.name, "kind": kind, "cell": part.cell,
            "vertices": int(len(part.vertices)), "faces": int(len(part.faces)), "volume_mm3": part.volume,
            "watertight": bool(ok), "genus": int(man.genus()) if ok else -1}


def check_room(tess: Tessellation, params: DecomposeParams, per_cell_border: dict[int, float] | None = None,
               closed=()) -> None:
    """Refuse, before any work, borders and steps that leave a cell no shell or no opening.

    A cell's depth is the largest distance from its border to a point inside it; it must hold half
    the border and the skeleton's steps under the shell. The steps may be narrower than the
    inlay: a cell too small for the full inlay gets narrower steps, down to ones that reach
    MIN_UNDER_SHELL mm under the shell's edge, and one too small for those and an opening of
    MIN_OPENING mm gets a floor: its deepest step closes the cell, at least MIN_OPENING mm wide
    (``_steps_layout``, on the retracted border); a cell smaller than that is refused.
    """
    widths = np.full(tess.n_cells, params.border)
    for c, w in (per_cell_border or {}).items():
        if not 0 <= int(c) < tess.n_cells:
            raise ParameterError(f"per-cell border for unknown cell {c}; cells are 0..{tess.n_cells - 1}")
        if not float(w) > 0:
            raise ParameterError(f"border of cell {c} must be > 0 mm, got {w}")
        widths[int(c)] = float(w)
    depth, reach = room_in_cells(tess, params)
    need = widths / 2 + reach + MIN_OPENING
    need[list(closed)] = 0.0   # closed cells (all skeleton) need no room
    short = np.flatnonzero(depth < need)
    if len(short):
        c = int(short[np.argmin(depth[short] - need[short])])
        raise Misfit(
            f"cell {c} is too small for these parameters: its centre is {depth[c]:.2f} mm from its border, but half "
            f"the border ({widths[c] / 2:g} mm) and the skeleton's steps under the shell (at least {reach + MIN_OPENING:.2f} "
            f"mm: {params.n_steps} steps, each reaching {MIN_UNDER_SHELL:g} mm under the shell's edge, the last a "
            f"{MIN_OPENING:g} mm floor) need {need[c]:.2f} mm; use fewer cells, a narrower --border or fewer --steps"
            f"{size_hint(tess)}", "cell_too_small", [c], tess.context.vertices[tess.seeds[c]], depth[c])


def size_hint(tess: Tessellation) -> str:
    """'; or scale the model up ...' when the model is small for the profile (under 100 mm)."""
    extent = float(np.ptp(tess.context.input_vertices, axis=0).max())
    return f"; or print the model larger (--size MM: it is {extent:.3g} mm across)" if extent < 100 else ""


def room_in_cells(tess: Tessellation, params: DecomposeParams) -> tuple[np.ndarray, float]:
    """(cells,) mm from each cell's border to its centre, and the mm the skeleton's steps need
    under a shell (with the MIN_OPENING floor, half the border must fit in what is left)."""
    depth = cell_depth(tess, border_distance(tess))
    narrowest = params.offsets()[0] + MIN_UNDER_SHELL if params.n_steps else 0.0
    return depth, max(narrowest * max(params.n_steps - 1, 0), params.clearance)


def decompose(tess: Tessellation, params: DecomposeParams | None = None, backend=None,
              per_cell_border: dict[int, float] | None = None, progress: Progress | None = None,
              strict: bool = False) -> Decomposition:
    """Decompose a tessellation (mm) into a skeleton and shells; see the module docstring.

    strict : refuse the whole model where one place lacks room (a ``Misfit``); by default the
        design adapts there (``core.decomposition.adapt``: narrower borders, merged cells, thinner shells) and
        each change is listed in ``Decomposition.adaptations``. With merges, the decomposition's
        ``tessellation`` has fewer cells than ``tess``; ``source_cells`` maps them back."""
    params = params or DecomposeParams()
    say = progress or (lambda fraction, message: None)
    if backend is None:
        from ..fields import get_backend

        backend = get_backend("auto")
    with measuring_on(backend):
        if strict:
            return _decompose_measured(tess, params, backend, per_cell_border, say)
        thinned: list[dict] = []
        overhang: list[dict] = []
        used: dict[int, float] = {}   # the borders of the last attempt (by cell index)

        def attempt(current: Tessellation, borders: dict[int, float], closed: set[int]) -> Decomposition:
            thinned.clear()
            used.clear()
            used.update(borders)
            return _decompose_measured(current, params, backend, borders, say, thinned, closed, overhang)

        def room(current: Tessellation) -> np.ndarray:
            depth, reach = room_in_cells(current, params)
            return 2 * (depth - reach - MIN_OPENING)

        dec, adaptations, ids = adapt_until_it_fits(tess, params.border, attempt, backend, room, per_cell_border,
                                                    say=lambda message: say(0.0, f"adapting: {message}"))
        for t in thinned:
            adaptations.append(Adaptation("shell_thinned", (ids[t["cell"]],), tuple(t["where_mm"]),
                                          f"cell {ids[t['cell']]}'s shell thinned to {t['thickness_mm']:.2f} mm at "
                                          f"{t['vertices']} vertices (the gap under it grows by as much)",
                                          params.shell - t["thickness_mm"],
                                          f"the surface leaves less room than {params.shell:g} mm there"))
        for o in overhang:
            adaptations.append(Adaptation("shell_overhangs", (ids[o["cell"]],), tuple(o["where_mm"]),
                                          f"cell {ids[o['cell']]}'s shell reaches past its deepest step along "
                                          f"{100 * o['share']:.0f}% of its rim (by up to {o['over_mm']:.2f} mm); it "
                                          "rests on the steps along the rest", o["over_mm"],
                                          "keeping the clearance moved the shell's edge past the steps there"))
        wanted = np.full(dec.tessellation.n_cells, params.border)
        for c, w in used.items():
            wanted[c] = w
        reached = dec.retraction.width
        for k in np.flatnonzero((reached < MIN_REACHED * wanted - 1e-9) & np.isfinite(reached)):
            adaptations.append(Adaptation("border_narrowed", (ids[k],), None,
                                          f"cell {ids[k]}'s border narrowed from {wanted[k]:.2f} to {reached[k]:.2f} mm "
                                          "where it stopped", float(wanted[k] - reached[k]),
                                          "the border stopped retreating where the cell meets its neighbours"))
        dec.adaptations, dec.source_cells = adaptations, ids
        return dec


def _decompose_measured(tess: Tessellation, params: DecomposeParams, backend,
                        per_cell_border: dict[int, float] | None, say: Progress,
                        thinned: list[dict] | None = None, closed=(), overhang: list[dict] | None = None
                        ) -> Decomposition:
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(stage: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[stage] = timings.get(stage, 0.0) + now - clock
        clock = now

    check_room(tess, params, per_cell_border, closed)
    lap("check")
    say(0.05, "retracting the borders")
    retraction = retract(tess, backend, params.border, per_cell_border,
                         shortest=None if thinned is None else SHORTEST_BORDER, closed=closed)
    lap("retraction")
    say(0.35, "cutting the inlay layout")
    steps, inlays, floored = _steps_layout(tess, retraction, params, closed)
    margin, crowded, miter, moved = None, None, None, None
    for final in range(FINAL_ROUNDS + 1):
        layout, offset, gap, margin = _layout_with_clearance(steps, params, inlays, floored, margin, moved, overhang)
        layout, below, crowded = _fit_steps(layout, params, crowded, miter)
        shared = len(steps.vertices)  # the vertices every round's cut keeps (with their numbers)
        crowded = None if crowded is None else crowded[:shared]
        miter = None if below is None else below.miter[:shared]
        lap("layout")
        say(0.6, "building the skeleton")
        folds: list[dict] = []
        whole = skeleton_part(layout, params, folds)
        if folds and thinned is None:   # strict: a fold is refused (adapting, it is reported)
            _refuse_fold(folds, params)
        walls = wall_gaps(layout, whole.vertices, whole.faces, params.shell)
        gap = min(walls.at_surface, walls.at_depth)
        lap("skeleton")
        short = walls.gap < params.clearance
        if walls.gap.min(initial=np.inf) >= params.clearance - GAP_TOLERANCE / 2 or final == FINAL_ROUNDS:
            break
        # the finished steps moved the wall: move the shells' edge in where they did, and again
        moved = walls.points[short]
        margin.add(moved, FINAL_GAIN * (params.clearance - walls.gap[short]) + 2 * TARGET_SLACK)
    _refuse_short(walls, params, floor=FLOOR_SHARE * params.clearance)  # a little short: reported, not refused
    say(0.8, "building the shells")
    shells = shell_parts(layout, params, tess.n_cells, thinned, closed)
    lap("shells")
    side_point = walls.points[int(np.argmin(walls.gap))] if len(walls.gap) else None
    frame = whole.manifold()
    skeleton = _split_components(whole, frame)
    say(0.9, "checking the gaps between the parts")
    exact = _exact_gap(shells, frame, params)
    lap("gap check")
    say(1.0, "done")
    return Decomposition(tess, params, retraction, layout, shells, skeleton, offset, gap, timings,
                         below_gap=below.gap if below is not None else float(params.clearance),
                         below_point=below.point if below is not None else None, side_point=side_point,
                         exact_gap=exact, inlays=inlays, floored=floored, folds=folds)


def _refuse_fold(folds: list[dict], params: DecomposeParams) -> None:
    """Misfit naming the cell where the skeleton's steps fold over most (``parts.skeleton_part``)."""
    worst = folds[0]
    x, y, z = worst["where_mm"]
    raise Misfit(f"the skeleton folds over itself in cell {worst['cell']} at ({x:.1f}, {y:.1f}, {z:.1f}) mm "
                 f"({worst['faces']} faces): the surface bends too sharply there for {params.depth:g} mm deep steps; "
                 "use fewer --steps, a smaller --rise or a larger model", "too_curved", [worst["cell"]], (x, y, z))


def _exact_gap(shells: list[Part], frame, params: DecomposeParams) -> float:
    """The smallest gap (mm) between any shell and the skeleton, exact (manifold3d ``min_gap``,
    searched up to the clearance: a larger gap reads as the clearance). A shell nearer the
    skeleton than FLOOR_SHARE of the clearance (touching or overlapping it: a crease the sampled
    measurements missed) is refused by name. ``frame``: the skeleton's Manifold."""
    import manifold3d as m3d

    search = float(params.clearance)
    gap = float(m3d.Manifold.compose([p.manifold() for p in shells]).min_gap(frame, search)) if shells else search
    if gap < FLOOR_SHARE * params.clearance:
        worst = min(shells, key=lambda p: p.manifold().min_gap(frame, search))
        lo, hi = worst.vertices.min(axis=0), worst.vertices.max(axis=0)
        raise Misfit(f"{worst.name} comes within {gap:.2f} mm of the skeleton (the clearance is "
                           f"{params.clearance:g} mm) somewhere in ({lo[0]:.0f}..{hi[0]:.0f}, {lo[1]:.0f}..{hi[1]:.0f}, "
                           f"{lo[2]:.0f}..{hi[2]:.0f}) mm, where the surface bends too sharply for the offsets; "
                     "smooth the model there, use fewer --steps or a thinner --shell", "touching", [worst.cell],
                     (lo + hi) / 2, gap)
    return gap


def _fit_steps(layout: InlayLayout, params: DecomposeParams, crowded: np.ndarray | None = None,
               miter: np.ndarray | None = None) -> tuple[InlayLayout, BelowGaps | None, np.ndarray | None]:
    """Fit the steps under the shells: leave them out where they do not fit (``parts.steps_misfit``,
    ``parts.step_retreat``), deepen the step under the shells until it keeps the clearance
    (``clearance.gaps_below_shells``) and leave it out too where, for want of room, it cannot.
    ``crowded``, ``miter``: what an earlier round found of the steps' distance to the shells and
    of the mitres under them (reused).
    Returns the layout (retreat and mitre set), the gaps under the shells (None for the mould
    variant) and what was found crowded."""
    if not params.n_steps:
        return layout, None, None
    keep = KEEP_UNDER_STEP * params.rise
    t, c = params.shell, params.clearance
    crowd, clear = t + FLOOR_SHARE * c, c - GAP_TOLERANCE
    fails = steps_misfit(layout, params, keep, crowd=crowd, clear=clear, known=crowded)
    layout = replace(layout, retreat=step_retreat(layout, params, fails))
    below = gaps_below_shells(layout, params.shell, params.clearance, keep=keep, start=miter)
    grown = below.miter > starting_miter(layout.miter, c) + 1e-9
    layout = replace(layout, miter=below.miter)  # the step under the shells, deepened where measured short
    # a deeper step moves the levels below it along converging directions: measured again there
    fails = fails | steps_misfit(layout, params, keep, crowd=crowd, clear=clear, only=grown)
    short = below.vertex_gap < params.clearance - GAP_TOLERANCE
    if short.any() or grown.any():
        layout = replace(layout, retreat=step_retreat(layout, params, fails | short))
        gone = np.ones(len(layout.vertices), dtype=bool)
        gone[np.unique(layout.faces[layout.footprint(1) & (layout.cell >= 0)])] = False
        below = below.without(gone, layout.vertices, params.clearance)
    return layout, below, fails


def _steps_layout(tess: Tessellation, retraction: Retraction, params: DecomposeParams, closed=()
                  ) -> tuple[InlayLayout, np.ndarray, np.ndarray]:
    """The growth mesh cut at the retracted border and the steps' offsets, its offset directions
    aligned to the border and lengthened to the true shell depth; each cell's step inlay (cells,)
    mm: the full one, or what the retracted cell leaves (its depth from the border less
    MIN_OPENING, shared by the steps); and which cells are floored (cells,) bool: where that
    falls below MIN_UNDER_SHELL under the shell's edge, the deepest step closes the cell instead
    of leaving an opening (the others share the depth less MIN_OPENING of floor), refused where
    even those fall short."""
    ctx = tess.context
    surface = SurfaceOffsets.of(ctx.vertices, ctx.faces, smoothing=2 * params.depth, depth=params.depth,
                                apart=params.clearance + 0.05)
    start = params.offsets()[0]
    layout = inlay_layout(tess, retraction, (), surface)
    inlays = np.full(tess.n_cells, float(params.inlay))
    floored = np.zeros(tess.n_cells, dtype=bool)
    if params.n_steps:
        k = params.n_steps
        depth = np.zeros(tess.n_cells)
        np.maximum.at(depth, layout.vertex_cell, layout.distance)
        depth[list(closed)] = np.inf   # all band: no steps to fit
        inlays = np.minimum(inlays, (depth - MIN_OPENING) / k)
        floored = inlays < start + MIN_UNDER_SHELL
        if k > 1:  # the steps above the floor share what the floor leaves
            inlays[floored] = np.minimum(params.inlay, (depth[floored] - MIN_OPENING) / (k - 1))
            c = int(np.argmin(np.where(floored, inlays, np.inf)))
            if floored[c] and inlays[c] < start + MIN_UNDER_SHELL:
                raise Misfit(f"cell {c} is too small for these parameters: its centre is {depth[c]:.2f} mm from "
                             f"the skeleton's border, too little for {k} steps, each reaching "
                             f"{MIN_UNDER_SHELL:g} mm under the shell's edge, the last a {MIN_OPENING:g} mm floor; "
                             f"use fewer cells, a narrower --border or fewer --steps{size_hint(tess)}",
                             "cell_too_small", [c], tess.context.vertices[tess.seeds[c]], depth[c])
        else:
            inlays[floored] = np.maximum(depth[floored], start + MIN_UNDER_SHELL)   # one step: the floor itself
        for j in range(1, k + 1):
            scale = inlays / params.inlay
            if j == k:
                scale = np.where(floored, FLOOR_SCALE, scale)   # past the cell's centre: the step covers it
            layout = layout.cut(j * params.inlay, scale=scale)
    layout = layout.aligned_to_border(reach=max(params.reach, start + params.clearance),
                                      blend=2 * params.depth).at_true_depth(params.shell)
    return layout, inlays, floored


FLOOR_SCALE = 1e6  # the factor on a floored cell's deepest offset (beyond any point of it)


def _layout_with_clearance(steps: InlayLayout, params: DecomposeParams, inlays: np.ndarray, floored: np.ndarray,
                           margin: LocalMargin | None = None, moved: np.ndarray | None = None,
                           overhang: list[dict] | None = None) -> tuple[InlayLayout, float, float, LocalMargin]:
    """Cut the shells' edge into the steps' layout with its clearance (``core.decomposition.clearance``),
    starting from ``margin`` (whose last addition moved the rim near the sites ``moved``). Returns the layout (shells' column first), the largest shell
    offset used (mm), the smallest gap measured between shells and skeleton wall (mm) and the
    margin; a gap that stays short of the clearance is refused, saying where. A shells' edge past
    the deepest step is refused too, or (``overhang``, a list, when adapting) accepted in a cell
    where it is past along at most MAX_OVERHANG of the rim (the shell rests on the steps along
    the rest), one entry per such cell (cell, share, where_mm, over_mm)."""
    start = params.offsets()[0]
    layout, gaps, margin = cut_shells_with_clearance(steps, params.clearance, params.shell, start, margin=margin,
                                                     moved=moved, bottom=params.depth)
    gap = min(gaps.at_surface, gaps.at_depth)
    _refuse_short(gaps, params, floor=FLOOR_SHARE * params.clearance)  # the finished parts are measured again
    rim = np.unique(layout.rim_edges(0))
    edge = start + margin(layout.vertices[rim]) if len(rim) else np.zeros(0)   # the shells' edge, mm from the border
    widest = float(edge.max()) if len(rim) else start
    if params.n_steps and len(rim):
        reach = np.where(floored, np.inf, params.n_steps * inlays)         # (cells,) mm: as far as the deepest step
        over = edge - reach[layout.vertex_cell[rim]]                      # past the deepest step: nothing holds it
        if overhang is not None:
            overhang.clear()
            rim_cell = layout.vertex_cell[rim]
            share = (np.bincount(rim_cell, weights=over >= 0, minlength=len(inlays))
                     / np.maximum(np.bincount(rim_cell, minlength=len(inlays)), 1))
            for c in np.flatnonzero((share > 0) & (share <= MAX_OVERHANG)):
                mine = np.flatnonzero(rim_cell == c)
                worst = mine[np.argmax(over[mine])]
                overhang.append({"cell": int(c), "share": float(share[c]), "over_mm": float(over[worst]),
                                 "where_mm": [float(x) for x in layout.vertices[rim[worst]]]})
            over = np.where(share[rim_cell] <= MAX_OVERHANG, -1.0, over)
        if over.max() >= 0:
            v = rim[int(np.argmax(over))]
            raise Misfit(f"the shells' edge needs {edge[int(np.argmax(over))]:.2f} mm from the skeleton's border to "
                         f"keep the clearance in cell {layout.vertex_cell[v]}, as far as its steps reach "
                         f"({params.n_steps * inlays[layout.vertex_cell[v]]:.2f} mm): nothing would hold the shell "
                         "there; use a larger --inlay or fewer cells", "edge_beyond_steps", [layout.vertex_cell[v]],
                         layout.vertices[v])
    return layout, widest, gap, margin


def _refuse_short(gaps, params: DecomposeParams, floor: float | None = None) -> None:
    """Refuse a shell side gap that stays short of the clearance (or of ``floor`` mm), saying where."""
    gap = min(gaps.at_surface, gaps.at_depth)
    if gap < (params.clearance - GAP_TOLERANCE if floor is None else floor):
        x, y, z = gaps.points[np.argmin(gaps.gap)]
        raise Misfit(f"the shells' clearance cannot be kept at ({x:.1f}, {y:.1f}, {z:.1f}) mm: {gap:.2f} mm "
                     f"instead of {params.clearance:g} mm, where the surface bends sharply; smooth the model there "
                     "or use a smaller --shell", "clearance", (), (x, y, z), gap)


def _split_components(skeleton: Part, man) -> list[Part]:
    """One part per connected piece of the skeleton (a model in several pieces has several);
    ``man``: its Manifold."""
    pieces = sorted(man.decompose(), key=lambda m: -m.volume())
    if len(pieces) <= 1:
        return [skeleton]
    out = []
    for k, piece in enumerate(pieces):
        mesh = piece.to_mesh()
        out.append(stl_safe(Part(f"skeleton_{k:02d}", np.asarray(mesh.vert_properties[:, :3], dtype=np.float64),
                                 np.asarray(mesh.tri_verts, dtype=np.int64), -1, float(piece.volume()))))
    return out
