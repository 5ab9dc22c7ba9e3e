"""Parts of a decomposition: one shell per cell and the staircase skeleton, from an inlay layout.

Profile across a border (x: distance from the skeleton's border into the cell, z: depth below
the outer surface, T shell, C clearance, R rise, I inlay):

    shell        x >= C (+ margin)    0 <= z <= T
    top layer    x <= 0               0 <= z <= T + C
    step k       x <= k I             T + C + (k - 1) R <= z <= T + C + k R

so the shell sits in the top layer's inlay with C at its sides and C above step 1. The mould
variant has no steps: the top layer alone, T + R deep (at least ``shell_snaps.needed_depth``),
whose wall holds the pockets of the snaps on the shells' sides (``core.decomposition.shell_snaps``, built by
fabrication).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import Misfit, ParameterError
from .inlay import InlayLayout
from ..geometry.part import Part, stl_manifold, stl_safe
from ..geometry.solids import boundary_edges, face_components, slab_between, untangle


@dataclass(frozen=True)
class DecomposeParams:
    """Decomposition parameters, mm (defaults for MJF PA12: walls >= 0.6-0.9 mm, mating gap >= 0.4 mm).

    border : skeleton width between two shells at the surface
    shell : shell thickness
    steps : staircase steps under the top layer (0: a mould-like flat inlay)
    rise : thickness of each step
    inlay : how much further each step reaches under the shell
    clearance : gap between a shell and the skeleton, sideways and below
    mould : no steps (the mould-like variant: fabrication holds its shells by snaps on their sides)
    """

    border: float = 4.0
    shell: float = 1.0
    steps: int = 2
    rise: float = 1.0
    inlay: float = 1.5
    clearance: float = 0.4
    mould: bool = False

    def __post_init__(self) -> None:
        for name in ("border", "shell", "rise", "inlay", "clearance"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                    or not np.isfinite(value):
                raise ParameterError(f"--{name} must be a number of mm, got {value!r}")
        for name in ("border", "shell", "rise", "inlay"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"--{name} must be > 0 mm, got {getattr(self, name)}")
        if self.clearance < 0:
            raise ParameterError(f"--clearance must be >= 0 mm, got {self.clearance}")
        if isinstance(self.steps, bool) or not isinstance(self.steps, (int, np.integer)) or self.steps < 0:
            raise ParameterError(f"--steps must be an integer >= 0, got {self.steps!r}")
        if self.steps > 10:
            raise ParameterError(f"--steps must be at most 10, got {self.steps}")
        if self.n_steps and self.inlay <= self.clearance + SHELL_MARGIN:
            raise ParameterError(f"--inlay {self.inlay} mm must exceed --clearance {self.clearance} mm, or the steps "
                                 "would not reach under the shells")

    @property
    def n_steps(self) -> int:
        """Steps under the top layer: 0 for the mould variant."""
        return 0 if self.mould else int(self.steps)

    @property
    def depth(self) -> float:
        """The skeleton's depth below the outer surface, mm."""
        if self.n_steps == 0:   # the wall beside the shells holds their snaps' pockets (core.decomposition.shell_snaps)
            from .shell_snaps import needed_depth

            return max(self.shell + self.rise, needed_depth(self.clearance))
        return self.shell + self.clearance + self.n_steps * self.rise

    @property
    def reach(self) -> float:
        """How far (mm) the skeleton reaches into a cell from its border, at its deepest step."""
        return self.n_steps * self.inlay

    def offsets(self) -> list[float]:
        """The layout's offsets (mm from the border): the shell's edge, then each step's."""
        return [self.clearance + SHELL_MARGIN] + [k * self.inlay for k in range(1, self.n_steps + 1)]

    def profile(self) -> tuple[list[int], list[tuple[float, float]]]:
        """The staircase: the layout level bounding each layer (-1: the band) and the depth of each
        layer's top plus the skeleton's bottom, as (depth, mitred gap) in mm. The clearance under
        the shells is mitred, so it stays at least the clearance across every face."""
        if self.n_steps == 0:
            return [-1], [(0.0, 0.0), (self.depth, 0.0)]
        c, t, r = self.clearance, self.shell, self.rise
        depths = [(0.0, 0.0)] + [(t + k * r, c) for k in range(self.n_steps + 1)]
        return [-1] + list(range(1, self.n_steps + 1)), depths


SHELL_MARGIN = 0.04  # mm added to the clearance at the shell's edge, for the chords between cut vertices
# (0.02 left 30% of the rim short of the target at first, and the first round re-cut nearly all of it)


def _solid_part(name: str, vertices: np.ndarray, faces: np.ndarray, cell: int, what: str) -> Part:
    """A Part of a mesh that must be a closed solid (checked with its Manifold, which it keeps),
    also as its STL reads back (``stl_safe``)."""
    import manifold3d as m3d

    man = stl_manifold(vertices, faces)
    if man.status() != m3d.Error.NoError or man.is_empty():
        where = _open_place(vertices, faces)
        at = "" if where is None else f" at ({where[0]:.1f}, {where[1]:.1f}, {where[2]:.1f}) mm"
        raise Misfit(f"{what} is not a closed solid ({man.status()}){at}; it may be deeper than the surface's "
                     "radius of curvature there: use a thinner shell or fewer steps", "not_closed",
                     [cell] if cell >= 0 else [], where)
    part = Part(name, vertices, faces, cell, float(man.volume()))
    object.__setattr__(part, "_manifold", man)
    return stl_safe(part)


def _open_place(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
    """(3,) mm: the middle of an edge not shared by exactly two faces (float32 points merged, as
    an STL reader would), or None when every edge is."""
    _, index = np.unique(np.asarray(vertices, dtype=np.float32), axis=0, return_inverse=True)
    f = index.ravel()[faces]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    keys, first, uses = np.unique(edges, axis=0, return_index=True, return_counts=True)
    bad = np.flatnonzero(uses != 2)
    if not len(bad):
        return None
    face = first[bad[0]] % len(faces)
    return np.asarray(vertices, dtype=np.float64)[faces[face]].mean(axis=0)


def _too_curved(layout: InlayLayout, keep: np.ndarray, depth: float, what: str) -> None:
    """Refuse an inward offset of the faces ``keep`` (m,) bool by ``depth`` mm where the surface
    curves tighter, or the wall is thinner, than the depth allows (``InlayLayout.limit``), saying where."""
    used = np.unique(layout.faces[keep])
    worst = used[np.argmin(layout.limit[used])]
    if depth > layout.limit[worst]:
        x, y, z = layout.vertices[worst]
        raise Misfit(f"{what}: {depth:g} mm deep does not fit at ({x:.1f}, {y:.1f}, {z:.1f}) mm, where the "
                     f"surface is too curved or too thin (room for {layout.limit[worst]:.2f} mm); use a thinner "
                     "shell, a larger model or smooth the model there", "too_curved",
                     [int(layout.vertex_cell[worst])] if layout.vertex_cell[worst] >= 0 else [], (x, y, z),
                     layout.limit[worst])


MIN_SHELL = 0.6  # mm: the thinnest printable shell (MJF PA12 walls >= 0.6 mm) a shell thins to where it lacks room


def shell_parts(layout: InlayLayout, params: DecomposeParams, n_cells: int,
                thinned: list[dict] | None = None, closed=()) -> list[Part]:
    """One closed shell per cell: its patch beyond the clearance, from the surface down to the shell thickness.

    thinned : None refuses a shell where the surface leaves less room than its thickness; a list
        thins the shell there instead (to 0.95 of the room, down to MIN_SHELL mm: the gap under
        it grows by as much) and gets one entry per thinned shell (cell, where_mm, thickness_mm).
    closed : cells that are all skeleton: they have no shell."""
    rows = np.flatnonzero(layout.beyond[:, 0])
    faces = layout.faces[rows]
    cells = layout.cell[rows]
    piece = face_components(faces, len(layout.vertices))
    owner: dict[int, int] = {}
    for k in range(int(piece.max()) + 1 if len(piece) else 0):
        cell = int(np.bincount(cells[piece == k]).argmax())
        if cell in owner:
            raise Misfit(f"cell {cell}'s shell came out in several pieces; use a narrower border or fewer cells",
                         "shell_pieces", [cell])
        owner[cell] = k
    missing = sorted(set(range(n_cells)) - set(owner) - set(closed))
    if missing:
        raise Misfit(f"cells {missing[:5]} have no shell left inside the border; use a narrower border", "no_shell",
                     missing)
    parts = []
    top, bottom = layout.displacement(0.0), layout.displacement(params.shell)
    if thinned is not None:   # thinner where the room is short, never below MIN_SHELL (then refused below)
        depth = np.clip(0.95 * layout.limit, MIN_SHELL, params.shell)
        bottom = layout.directions * depth[:, None]
    for cell in sorted(owner):
        mine = piece == owner[cell]
        keep = np.zeros(len(layout.faces), dtype=bool)
        keep[rows[mine]] = True
        if thinned is None:
            _too_curved(layout, keep, params.shell, f"shell of cell {cell}")
        else:
            _too_curved(layout, keep, MIN_SHELL / 0.95, f"shell of cell {cell}")
            used = np.unique(layout.faces[keep])
            thin = used[depth[used] < params.shell - 1e-9]
            if len(thin):
                worst = thin[np.argmin(depth[thin])]
                thinned.append({"cell": cell, "where_mm": [float(x) for x in layout.vertices[worst]],
                                "thickness_mm": float(depth[worst]), "vertices": int(len(thin))})
        v, f = slab_between(layout.vertices, faces[mine], top, bottom)
        parts.append(_solid_part(f"shell_{cell:03d}", v, f, cell, f"shell of cell {cell}"))
    return parts


def skeleton_depths(layout: InlayLayout, params: DecomposeParams, squeeze: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's depth (mm) at each level of the profile, compressed where the surface is too
    curved or too thin for the skeleton's full depth (``InlayLayout.limit``), and at most
    ``squeeze`` (n,) of it where given (where the built skeleton folded): (n, j) depths and
    (n,) the share of the compressible depth each vertex keeps (1: all of it).

    In the band (nothing above it) the whole depth compresses; under a shell only the steps below
    the shell and its clearance do, so the clearance is never given up.
    """
    _, profile = params.profile()
    miter = layout.miter[:, None]
    full = np.stack([np.full(len(layout.vertices), d) for d, _ in profile], axis=1) + miter * \
        np.array([g for _, g in profile])[None, :]                   # (n, j), mitred gaps included
    deepest = full[:, -1]
    band = layout.distance < 0  # the border itself (distance 0) carries the inlay wall: never above the clearance
    pivot = np.where(band, 0.0, params.shell + layout.miter * params.clearance if params.n_steps else 0.0)
    # ... unless the surface leaves no room for the wall's mitred foot: it rises into what there is
    # (no shell lies above the border; the gaps to the shells' edge are measured on the parts)
    wall = layout.distance == 0
    pivot[wall] = np.minimum(pivot[wall], WALL_ROOM * layout.limit[wall])
    share = np.clip((layout.limit - pivot) / np.maximum(deepest - pivot, 1e-9), 0.0, 1.0)
    if squeeze is not None:
        share = np.minimum(share, squeeze)
    depths = np.where(full > pivot[:, None], pivot[:, None] + (full - pivot[:, None]) * share[:, None], full)
    return depths, share


def steps_misfit(layout: InlayLayout, params: DecomposeParams, keep: float, crowd: float, clear: float,
                 known: np.ndarray | None = None, only: np.ndarray | None = None) -> np.ndarray:
    """(n,) bool: the vertices inside a cell where the steps do not fit.

    A vertex holds the steps when the surface lets it be offset (``layout.limit``) past the
    shell, its mitred clearance and ``keep`` mm of step, and when its step copies stay clear of
    all shells' outer surface: the first step's top ``crowd`` mm (more than the shell's
    thickness; what comes nearer than the clearance there, ``clearance.gaps_below_shells``
    measures and mends), every level below it (the lower treads and the bottom) and the vertical
    edge up to the level above (RISER_SAMPLES) ``clear`` mm from all shells' bottom (where the
    directions converge, a deeper level can come nearer a shell than the first step's top).
    Across a convex crease inside one cell the steps under one face would otherwise run into
    the shell of the other. ``known`` (k,)
    bool: that last test's answer for the first k vertices, measured before (on a layout
    whose shells were no smaller: the vertices of a layout keep their numbers when it is cut).
    ``only`` (n,) bool: measure only these vertices (the others pass).
    """
    from ..geometry.distance import TriangleDistance

    t, c = params.shell, params.clearance
    inside = layout.distance >= 0
    fails = inside & (layout.limit < t + layout.miter * c + keep)
    depths, _ = skeleton_depths(layout, params)
    levels, _ = params.profile()
    under = np.unique(layout.faces[layout.within(levels[-1]) & (layout.cell >= 0)])
    check = under[~fails[under]]
    if known is not None:
        fails[:len(known)] |= known & inside[:len(known)]
        check = check[check >= len(known)]
    if only is not None:
        fails &= only
        check = check[only[check]]
    faces = layout.faces[layout.beyond[:, 0]]
    outer = TriangleDistance(layout.vertices[faces], k=8)
    bottom = TriangleDistance((layout.vertices + t * layout.directions)[faces], k=32)

    def at(depth: np.ndarray) -> np.ndarray:
        return layout.vertices[check] + layout.directions[check] * depth[:, None]

    fails[check[outer(at(depths[check, 1])) < crowd]] = True
    # each lower level, and on the way up to the one above (a riser's edge), against the triangles
    # nearest the middle of the vertex's span
    rows = bottom.nearest_rows(at(0.5 * (depths[check, 1] + depths[check, -1])))
    for j in range(2, depths.shape[1]):
        for share in RISER_SAMPLES:
            points = at(depths[check, j] + share * (depths[check, j - 1] - depths[check, j]))
            fails[check[bottom.among(points, rows) < clear]] = True
    return fails


RISER_SAMPLES = (0.0, 0.25, 0.5, 0.75)  # where steps_misfit measures a level's vertical edge up to the level above


def step_retreat(layout: InlayLayout, params: DecomposeParams, fails: np.ndarray) -> np.ndarray:
    """(m,) bool: the faces under a shell that the steps leave out: every face around a vertex
    where they do not fit (``fails`` (n,) bool, see :func:`steps_misfit`), and what that leaves
    pinched (footprints touching at a vertex) or cut off from the band. The shell rests on the
    steps elsewhere along its rim."""
    if not params.n_steps:
        return np.zeros(len(layout.faces), dtype=bool)
    levels, _ = params.profile()
    retreat = (layout.cell >= 0) & fails[layout.faces].any(axis=1)
    band = layout.cell < 0
    for _ in range(20):  # what the retreat pinches or cuts off goes too (it only grows)
        more = np.zeros(len(layout.faces), dtype=bool)
        for level in levels[1:]:
            region = layout.within(level) & ~retreat
            edges = boundary_edges(layout.faces[region])
            pinched = np.bincount(edges.ravel(), minlength=len(layout.vertices)) > 2
            more |= region & ~band & pinched[layout.faces].any(axis=1)
            piece = face_components(layout.faces[region], len(layout.vertices))
            held = np.unique(piece[band[region]])
            more[np.flatnonzero(region)[~np.isin(piece, held)]] = True
        if not more.any():
            break
        retreat |= more
    return retreat


WALL_ROOM = 0.95  # share of the room at the border that the inlay wall's foot may take
UNTANGLE_SHARE = 0.5  # share of a step's rise that mending a turned-over sliver may move a vertex (solids.untangle)
MIN_STEP_SCALE = 0.1  # below this share the skeleton is too compressed to print: refuse, saying where


FOLD_PLACES = 8  # the cells with most turned-over faces that a decomposition's report lists


def _mended_copies(layout: InlayLayout, params: DecomposeParams, regions: list[np.ndarray],
                   folds: list[dict] | None) -> tuple[list[np.ndarray], np.ndarray]:
    """The offset copies of the layout's vertices, one (n, 3) mm per level of the profile, and
    (n,) the share of the compressible depth each vertex kept. Below the first step (which keeps
    the clearance under the shells as measured) each level's treads, and the bottom, are mended
    where slivers beside an isoline turned over (``solids.untangle``). Faces still turned over
    (the steps fold where the surface bends more sharply than they are deep: the skeleton crosses
    itself there) are listed in ``folds`` by cell: {cell, faces, where_mm}."""
    depths, share = skeleton_depths(layout, params)
    shown = [regions[0]] + [regions[j] & ~regions[j - 1] for j in range(1, len(regions))] + [regions[-1]]
    copies = [layout.vertices + layout.directions * depths[:, [j]] for j in range(depths.shape[1])]
    turned, at = [], []
    for j in range(2, len(copies)):
        copies[j], left = untangle(copies[j], layout.vertices, layout.faces[shown[j]],
                                   most=UNTANGLE_SHARE * params.rise)
        turned.append(np.flatnonzero(shown[j])[left])
        at.append(copies[j][layout.faces[turned[-1]]].mean(axis=1))
    if folds is not None and turned and sum(map(len, turned)):
        faces, where = np.concatenate(turned), np.concatenate(at)
        cell = np.where(layout.cell >= 0, layout.cell, layout.vertex_cell[layout.faces[:, 0]])[faces]
        cells, count = np.unique(cell, return_counts=True)
        for c in cells[np.argsort(-count)][:FOLD_PLACES]:
            folds.append({"cell": int(c), "faces": int((cell == c).sum()),
                          "where_mm": [float(x) for x in where[cell == c].mean(axis=0)]})
    return copies, share


def skeleton_part(layout: InlayLayout, params: DecomposeParams, folds: list[dict] | None = None) -> Part:
    """The skeleton as one closed surface, built directly (no booleans): the band's top at the
    outer surface, each step's tread (its footprint less the one above) at the step's depth, a
    riser along each footprint's edge down to the next depth, and the last footprint's bottom.
    Where the surface curves tighter (or the wall is thinner) than the skeleton is deep, the
    skeleton is compressed (``skeleton_depths``); too little room is refused, saying where. Where
    its steps still fold over, the places go into ``folds`` (``_mended_copies``)."""
    levels, _ = params.profile()
    regions = [layout.footprint(level) for level in levels]          # nested footprints, (m,) bool each
    n = len(layout.vertices)
    copies, share = _mended_copies(layout, params, regions, folds)   # copy j of vertex v: j * n + v
    used = np.unique(layout.faces[regions[-1]])
    # the border carries the inlay wall down to the first step: it needs room for the wall only
    # (where the steps retreated beside it, its steps thin out to nothing); elsewhere each vertex
    # keeps MIN_STEP_SCALE of the steps
    need = np.where(layout.distance[used] == 0, 1e-3, MIN_STEP_SCALE)
    worst = used[np.argmin(share[used] - need)]
    if share[worst] < need[np.searchsorted(used, worst)]:
        x, y, z = layout.vertices[worst]
        raise Misfit(f"the skeleton: the surface at ({x:.1f}, {y:.1f}, {z:.1f}) mm is too curved or too thin "
                     f"for {params.depth:g} mm deep steps (room for {layout.limit[worst]:.2f} mm); use fewer "
                     "--steps, a smaller --rise or a larger model", "too_curved",
                     [int(layout.vertex_cell[worst])] if layout.vertex_cell[worst] >= 0 else [], (x, y, z),
                     layout.limit[worst])
    copies = np.concatenate(copies)
    faces = []
    previous = np.zeros(len(layout.faces), dtype=bool)
    for j, region in enumerate(regions):
        faces.append(layout.faces[region & ~previous] + j * n)     # tread j, facing out
        edge = boundary_edges(layout.faces[region])
        a, b = edge[:, 0], edge[:, 1]
        top, bottom = j * n, (j + 1) * n
        faces += [np.stack([a + top, a + bottom, b + bottom], 1), np.stack([a + top, b + bottom, b + top], 1)]
        previous = region
    faces.append(layout.faces[regions[-1]][:, ::-1] + len(regions) * n)   # bottom, facing in
    f = np.concatenate(faces)
    used, local = np.unique(f, return_inverse=True)
    return _solid_part("skeleton", copies[used], local.reshape(f.shape).astype(np.int64), -1, "the skeleton")
