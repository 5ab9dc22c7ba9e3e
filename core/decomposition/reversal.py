"""Border retraction by field reversal (SPEC section 4).

The growth runs backwards: with the contact coefficient's sign flipped the base layer, seeded
in the narrow bands, invades the cells from their borders at the fronts' speed while the
gradient term keeps the retreating borders smooth. Each cell stops (is frozen) once its border
has retreated by its share of the border width: half the width, since the skeleton between
two cells is made of both cells' retreat. Per-cell widths give one cell a wider inlay.

Distances are measured along the surface (graph distance on the growth mesh, mm) from the
tessellation's borders, the midlines of the bands.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from ..errors import Misfit, ParameterError
from ..fields import FieldState, Pins, grow_fields
from ..mesh.geodesic import edge_graph
from ..tessellation.tessellate import Tessellation

CHUNK = 2  # steps between width checks
STALL_STEPS = 200  # steps without STALL_GAIN mm of retreat after which a border counts as stopped
STALL_GAIN = 0.01
MIN_REACHED = 0.6  # a stopped border keeps its cell if it reached this share of the width


@dataclass(frozen=True)
class Retraction:
    """Fields after retraction. state : growth-mesh fields whose base is the skeleton band;
    width : (c,) border width reached per cell (mm, twice its retreat); steps : reversed steps."""

    state: FieldState
    width: np.ndarray
    steps: int


def border_distance(tess: Tessellation) -> np.ndarray:
    """(n',) graph distance (mm) of each growth-mesh vertex to the nearest cell border.

    A border vertex is one with a neighbour in another cell; its distance is half its shortest
    edge to that neighbour (the border runs between them).
    """
    ctx = tess.context
    lab = tess.labels
    e = ctx.edges
    cross = lab[e[:, 0]] != lab[e[:, 1]]
    graph = edge_graph(ctx.vertices, e)
    n = len(ctx.vertices)
    half = np.full(n, np.inf)
    length = np.linalg.norm(ctx.vertices[e[cross, 0]] - ctx.vertices[e[cross, 1]], axis=1) / 2
    np.minimum.at(half, e[cross, 0], length)
    np.minimum.at(half, e[cross, 1], length)
    sources = np.flatnonzero(np.isfinite(half))
    if len(sources) == 0:
        return np.full(n, np.inf)
    # a virtual source linked to every border vertex by its half edge
    import scipy.sparse as sp

    k = len(sources)
    g = sp.bmat([[graph, sp.csr_matrix((half[sources], (sources, np.zeros(k, int))), shape=(n, 1))],
                 [sp.csr_matrix((half[sources], (np.zeros(k, int), sources)), shape=(1, n)), None]]).tocsr()
    return dijkstra(g, directed=False, indices=n)[:n]


def cell_depth(tess: Tessellation, distance: np.ndarray) -> np.ndarray:
    """(c,) the largest border distance inside each cell (mm): how deep it can retreat."""
    depth = np.zeros(tess.n_cells)
    np.maximum.at(depth, tess.labels, np.where(np.isfinite(distance), distance, 0.0))
    return depth


def deepest_vertices(tess: Tessellation, distance: np.ndarray) -> np.ndarray:
    """(c,) the growth-mesh vertex of each cell farthest from its border (its seed if none)."""
    d = np.where(np.isfinite(distance), distance, 0.0)
    order = np.lexsort((d, tess.labels))  # by cell, then by distance: each cell's last is deepest
    last = np.r_[np.flatnonzero(np.diff(tess.labels[order])), len(order) - 1]
    out = np.asarray(tess.seeds, dtype=np.int64).copy()
    out[tess.labels[order[last]]] = order[last]
    return out


def retract(tess: Tessellation, backend, width: float, per_cell: dict[int, float] | None = None,
            max_steps: int = 20000, shortest: float | None = None, closed=()) -> Retraction:
    """Retract every border by ``width / 2`` (mm) on each side; per_cell overrides a cell's width.

    A border that stops short keeps what it reached when that is MIN_REACHED of its width, or
    (``shortest``, mm, when given) at least ``shortest``: the border then narrows there
    (``Retraction.width`` says how far each got); shorter ones are refused. ``closed`` cells
    do not retract: the whole cell joins the band (a closed piece of skeleton, no shell).

    Raises ParameterError before any work when a width is not positive or is wider than a cell
    can give (its centre lies nearer its border than half the width).
    """
    widths = np.full(tess.n_cells, float(width))
    for c, w in (per_cell or {}).items():
        if not 0 <= int(c) < tess.n_cells:
            raise ParameterError(f"per-cell border for unknown cell {c}; cells are 0..{tess.n_cells - 1}")
        widths[int(c)] = float(w)
    if not np.all(widths > 0) or not np.all(np.isfinite(widths)):
        raise ParameterError(f"--border must be > 0 mm, got {widths[~(widths > 0)][0] if (widths <= 0).any() else width}")
    dist = border_distance(tess)
    depth = cell_depth(tess, dist)
    closed = np.asarray(sorted(int(c) for c in closed), dtype=np.int64)
    too_wide = np.flatnonzero((widths / 2 >= 0.8 * depth) & ~np.isin(np.arange(tess.n_cells), closed))
    if len(too_wide):
        c = int(too_wide[0])
        raise Misfit(f"border {widths[c]:g} mm is too wide for cell {c}: its centre is only {depth[c]:.2f} mm "
                     f"from its border, so the border may be at most {1.6 * depth[c]:.2f} mm wide there "
                     "(use fewer cells or a narrower border)", "cell_too_small", [c], None, 1.6 * depth[c])

    ctx = tess.context
    st = tess.state.copy()
    # the base starts as a strip along the borders (the vertices next to another cell): a weak
    # seeding of the whole band dies out except at junctions, since the penalty term keeps a
    # minority phase from nucleating
    lab = tess.labels
    e = ctx.edges
    strip = np.zeros(len(lab), dtype=bool)
    cross = lab[e[:, 0]] != lab[e[:, 1]]
    strip[e[cross].ravel()] = True
    strip[tess.seeds] = False
    st.vals[strip] *= 0.4
    st.base[strip] = 1.0 - st.vals[strip].sum(axis=1)
    p = ctx.params
    problem = dataclasses.replace(ctx.problem, params=dataclasses.replace(p, contact=-p.contact))
    # each cell is held at its deepest vertex, not at its seed: a seed can lie nearer its
    # border than the retreat (random seeds crowded by a neighbour) and would pin the border
    pins = Pins.from_seeds(deepest_vertices(tess, dist))
    frozen = np.zeros(tess.n_cells, dtype=bool)
    frozen[closed] = True
    reached = np.zeros(tess.n_cells)
    best = np.zeros(tess.n_cells)
    last_gain = np.zeros(tess.n_cells, dtype=np.int64)
    steps = 0
    while not frozen.all():
        if steps >= max_steps:
            raise ParameterError(f"border retraction did not reach {width:g} mm in {max_steps} steps")
        run = grow_fields(backend, problem, st, pins, frozen_cells=frozen.copy(), steps=CHUNK)
        st = run.state.astype(np.float64)
        steps += CHUNK
        retreat = _retreat(st, e, dist, tess.n_cells)
        gained = retreat > best + STALL_GAIN
        best = np.maximum(best, retreat)
        last_gain[gained] = steps
        done = ~frozen & (retreat >= widths / 2)
        # a border that has stopped moving (held where its cell meets frozen neighbours) keeps
        # what it reached, if that is most of its width; otherwise the width is refused
        stalled = ~frozen & ~done & (steps - last_gain >= STALL_STEPS)
        floor = MIN_REACHED * widths if shortest is None else np.minimum(MIN_REACHED * widths, shortest)
        short = stalled & (2 * retreat < floor)
        if short.any():
            c = int(np.flatnonzero(short)[0])
            raise Misfit(f"border {widths[c]:g} mm: cell {c}'s border stopped at {2 * retreat[c]:.2f} mm; "
                         "use a narrower --border or fewer cells", "border_stopped", [c], None, 2 * retreat[c])
        done |= stalled
        reached[done] = 2 * np.minimum(retreat[done], widths[done] / 2 + 10.0)
        frozen |= done
    if len(closed):   # a closed cell is band through and through
        gone = np.isin(tess.labels, closed)
        st.vals[gone] = 0.0
        st.base[gone] = 1.0
        reached[closed] = widths[closed]   # its neighbours' borders are where they were asked to be
    return Retraction(st, reached, steps)


def _retreat(st: FieldState, edges: np.ndarray, dist: np.ndarray, n_cells: int) -> np.ndarray:
    """(c,) how far (mm) each cell's border (its isoline field = base) lies from the original
    border: the nearest crossing, interpolated along the crossed edges."""
    g = st.vals[:, 0] - st.base
    a, b = edges[:, 0], edges[:, 1]
    cross = (g[a] > 0) != (g[b] > 0)
    a, b = a[cross], b[cross]
    t = g[a] / (g[a] - g[b])
    at = (1 - t) * dist[a] + t * dist[b]
    inside = np.where(g[a] > 0, a, b)
    out = np.full(n_cells, np.inf)
    np.minimum.at(out, st.ids[inside, 0], at)
    return out
