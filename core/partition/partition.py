"""``partition()``: a closed model split into the fewest parts that print without support.

Stages: the curve skeleton (``core.curve_skeleton``), its Monte Carlo Trim-BFS decomposition
(``trim_bfs``), one cut per subgraph after the first (``cuts``: a plane at the node it grew from,
its normal in the subgraph's cone, so the cut face becomes the part's base on the plate), the
plane splits with manifold3d (``pieces``), then each part checked on its own mesh in its print
orientation (``overhang``): a part whose support area exceeds the tolerance is re-oriented (the
best of 250 directions) and, where that is not enough, split again (``baselines.greedy_split``).
Parts larger than the build volume are split across their print direction (both halves keep it:
the upper one stands on the new face). Connectors go across the cuts (``connect``); ``placement``
puts each part in its print orientation on z = 0.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..curve_skeleton import CurveSkeleton, curve_skeleton
from ..errors import ParameterError
from ..mesh.operators import edges_unique, face_areas
from .cuts import Cut, CutSearch
from .overhang import best_direction, overhang_areas, sphere_directions
from .params import PartitionParams
from .pieces import Piece, Workshop, join, seam_length, section_after_cut
from .placement import Placement, place
from .trim_bfs import Decomposition, decompose_skeleton


#: Directions tried when a part is re-oriented or two parts are merged back.
REORIENT_DIRECTIONS = 250


@dataclass
class PartResult:
    """A finished part: mesh (model coordinates, mm), print direction (3,) unit, support area
    (mm^2) and its share of the part's area, volume (mm^3), subgraph, placement, note, seam (mm:
    the length of its edges between the model's surface and its cut faces)."""

    id: int
    vertices: np.ndarray
    faces: np.ndarray
    direction: np.ndarray
    support_area: float
    area: float
    volume: float
    subgraph: int
    placement: Placement | None = None
    note: str = ""
    seam: float = 0.0

    @property
    def support_share(self) -> float:
        return self.support_area / self.area if self.area > 0 else 0.0


@dataclass
class Partition:
    """Everything a partition found: the parts, cuts, the skeleton and its decomposition, the
    model's volume and best single-orientation support area, timings (s)."""

    parts: list[PartResult]
    cuts: list[Cut]
    skeleton: CurveSkeleton
    decomposition: Decomposition
    params: PartitionParams
    model_volume: float
    model_area: float
    single_direction: np.ndarray
    single_support_area: float
    vertex_subgraph: np.ndarray
    seconds: dict = field(default_factory=dict)
    holes_closed: int = 0
    loose: list = field(default_factory=list)        # [(name, vertices, faces)] printed apart (pins)

    @property
    def seam_length(self) -> float:
        """mm: the seams measured on the parts (half the sum of each part's edges between the
        model's surface and a cut face, since each seam borders two parts)."""
        return float(sum(p.seam for p in self.parts) / 2.0)


def _subgraphs_at_nodes(skel: CurveSkeleton, dec: Decomposition) -> np.ndarray:
    """(k, S) bool: the subgraphs at each skeleton node (nodes without edges go to subgraph 0)."""
    S = max(dec.count, 1)
    at = np.zeros((skel.n_nodes, S), dtype=bool)
    for i, g in enumerate(dec.subgraphs):
        at[g.nodes, i] = True
    at[~at.any(axis=1), 0] = True
    return at


def _descendants(dec: Decomposition) -> list[set[int]]:
    kids: list[list[int]] = [[] for _ in dec.subgraphs]
    for i, g in enumerate(dec.subgraphs):
        if g.parent >= 0:
            kids[g.parent].append(i)
    out = []
    for i in range(dec.count):
        seen, stack = {i}, [i]
        while stack:
            for c in kids[stack.pop()]:
                if c not in seen:
                    seen.add(c)
                    stack.append(c)
        out.append(seen)
    return out


def _forward_points(skel: CurveSkeleton, sub, depth: int = 8) -> np.ndarray:
    """The root's position, then the nodes along the subgraph's arcs by hops from the root."""
    adj: dict[int, list[int]] = {}
    for a, b in skel.edges[sub.edges].tolist():
        adj.setdefault(a, []).append(b)
        adj.setdefault(b, []).append(a)
    order, seen, level = [sub.root], {sub.root}, [sub.root]
    for _ in range(depth):
        nxt = []
        for x in level:
            for y in adj.get(x, []):
                if y not in seen:
                    seen.add(y)
                    nxt.append(y)
        order.extend(nxt)
        level = nxt
    return skel.nodes[order]


def _cone_normals(dec: Decomposition, sub, parent_dir: np.ndarray | None, overhang: float, rng, count: int = 16) -> np.ndarray:
    axes = dec.axes[sub.axes]
    if parent_dir is not None:
        ok = axes @ parent_dir >= -np.cos(np.radians(overhang)) + 1e-3
        if ok.any():
            axes = axes[ok]
    pick = [sub.direction] if parent_dir is None or sub.direction @ parent_dir >= -np.cos(np.radians(overhang)) else []
    if len(axes) > count:
        axes = axes[rng.choice(len(axes), count, replace=False)]
    return np.vstack(pick + [axes]) if pick else axes


def partition(vertices: np.ndarray, faces: np.ndarray, params: PartitionParams | None = None,
              skeleton: CurveSkeleton | None = None, log=None) -> Partition:
    """Partition a closed model. vertices (n, 3) mm, faces (m, 3); see the module docstring."""
    params = params or PartitionParams()
    say = log or (lambda *_: None)
    times: dict[str, float] = {}
    t = time.perf_counter()
    from .pieces import close_holes

    V, F, holes = close_holes(vertices, faces)
    if holes:
        say(f"closed {holes} hole(s) of the surface with fans (the parts are solids)")
    work = Workshop(V, F)
    model_volume = work.pieces[0].volume
    model_area = float(face_areas(V, F).sum())
    single_dir, single_area = best_direction(V, F, params.overhang)
    times["setup"] = time.perf_counter() - t

    t = time.perf_counter()
    skel = skeleton if skeleton is not None else curve_skeleton(V, F)
    times["skeleton"] = time.perf_counter() - t
    say(f"skeleton: {skel.n_nodes} nodes, {len(skel.edges)} arcs ({times['skeleton']:.1f} s)")

    t = time.perf_counter()
    dec = decompose_skeleton(skel, params.overhang, params.build_volume, params.runs, params.seed,
                             compare=params.compare)
    times["decomposition"] = time.perf_counter() - t
    say(f"skeleton decomposition: {dec.count} subgraphs after {params.runs} runs ({times['decomposition']:.1f} s)")

    t = time.perf_counter()
    at = _subgraphs_at_nodes(skel, dec)
    vsub = at[skel.vertex_node]                                  # (n, S)
    vertex_subgraph = np.argmax(vsub, axis=1)
    search = CutSearch(V, F, edges_unique(F), vsub, params.overhang)
    desc = _descendants(dec)
    rng = np.random.default_rng(params.seed)
    cuts: list[Cut] = []
    base_of: dict[int, np.ndarray] = {}              # piece id -> print direction (its base cut)
    free: dict[int, bool] = {}                       # piece id -> prints without support as it is
    sub_dir = {0: dec.subgraphs[0].direction if dec.subgraphs else np.array([0.0, 0, 1])}
    from .placement import fits

    whole_ok = single_area <= params.tolerance * model_area and (
        params.build_volume is None or fits(V, single_dir, params.build_volume))
    if whole_ok:                                   # already support-free as it is: one part, no cuts
        base_of[0] = single_dir
        say("the model prints without support in one orientation: one part")
    for j in range(1, 0 if whole_ok else dec.count):
        sub = dec.subgraphs[j]
        parent = sub.parent
        if parent < 0:                                # a new start: share a node with an earlier one?
            earlier = np.flatnonzero(at[sub.nodes, :j].any(axis=0))
            parent = int(earlier[0]) if len(earlier) else -1
        sub_dir[j] = sub.direction
        if parent < 0:
            continue
        child_vertices = np.flatnonzero(vsub[:, j])
        pid = work.holder(child_vertices)
        piece = work.pieces[pid]
        if pid not in free:                           # a piece that already prints without support needs no cut
            pv, pf = piece.mesh()
            _, pa = best_direction(pv, pf, params.overhang, count=REORIENT_DIRECTIONS)
            free[pid] = pa <= params.tolerance * float(face_areas(pv, pf).sum())
        if free[pid]:
            continue
        in_piece = np.zeros(len(V), dtype=bool)
        in_piece[piece.vertices] = True
        child_side = np.zeros(dec.count, dtype=bool)
        child_side[list(desc[j])] = True
        crossing_ok = child_side.copy()
        crossing_ok[parent] = True
        normals = _cone_normals(dec, sub, sub_dir.get(parent), params.overhang, rng)
        res, plane = None, None
        for plane in search.best(_forward_points(skel, sub), normals, in_piece, j, child_side, crossing_ok):
            res = work.cut(pid, plane.normal, plane.offset, plane.child_vertices, pieces=2)
            if res is not None:
                break
        if res is None:
            say(f"subgraph {j}: no plane separates it in two; it stays with its parent")
            continue
        cid, rest = res
        for q in (cid, *rest):
            free.pop(q, None)
        base_of[cid] = plane.normal
        cuts.append(Cut(plane.point, plane.normal, plane.perimeter, rest[0], cid, "skeleton", plane.crosses))
    times["cuts"] = time.perf_counter() - t
    say(f"cuts: {len(cuts)} ({times['cuts']:.1f} s)")

    t = time.perf_counter()
    parts = _finish(work, base_of, cuts, vsub, dec, params, say)
    times["check"] = time.perf_counter() - t

    t = time.perf_counter()
    loose = connect_and_place(parts, cuts, params, say)
    times["connectors_placement"] = time.perf_counter() - t
    times["total"] = sum(times.values())
    return Partition(parts, cuts, skel, dec, params, model_volume, model_area, single_dir, single_area,
                     vertex_subgraph[: len(vertices)], {k: round(v, 3) for k, v in times.items()}, holes, loose)


def _measure(piece: Piece, direction: np.ndarray, overhang: float) -> tuple[float, float, np.ndarray, np.ndarray]:
    v, f = piece.mesh()
    a = float(overhang_areas(v, f, direction[None], overhang)[0])
    return a, float(face_areas(v, f).sum()), v, f


def connect_and_place(parts: list[PartResult], cuts: list, params: PartitionParams, say) -> list:
    """The connectors of ``params.connector`` across the cuts (each part's support and area
    measured again on its new mesh), then every part placed in the build volume. Returns the
    loose connector pieces."""
    loose: list = []
    if params.connector != "none" and cuts:
        from .connect import add_connectors

        loose = add_connectors(parts, cuts, params.connector, say)
        for p in parts:
            p.support_area = float(overhang_areas(p.vertices, p.faces, p.direction[None], params.overhang)[0])
            p.area = float(face_areas(p.vertices, p.faces).sum())
    for p in parts:
        p.placement = place(p.vertices, p.direction, params.build_volume)
    return loose


def _finish(work: Workshop, base_of: dict, cuts: list[Cut], vsub: np.ndarray, dec: Decomposition,
            params: PartitionParams, say) -> list[PartResult]:
    """Orient, check, re-orient or re-split, fit the build volume; the parts numbered 0.."""
    from .baselines import greedy_split
    from .placement import fits

    dirs_all = sphere_directions(REORIENT_DIRECTIONS)
    queue = list(work.pieces.keys())
    done: dict[int, tuple] = {}
    splits_left = 8
    fit_splits_left = FIT_SPLITS
    while queue:
        pid = queue.pop(0)
        piece = work.pieces[pid]
        sub = int(np.argmax(vsub[piece.vertices].sum(axis=0))) if len(piece.vertices) else 0
        if pid in base_of:
            d = base_of[pid] / np.linalg.norm(base_of[pid])
        else:
            cand = dec.axes[dec.subgraphs[sub].axes] if dec.subgraphs else dirs_all
            v, f = piece.mesh()
            d, _ = best_direction(v, f, params.overhang, candidates=cand)
        a, area, v, f = _measure(piece, d, params.overhang)
        note = ""
        if a > params.tolerance * area:
            d2, a2 = best_direction(v, f, params.overhang, candidates=np.vstack([d, dirs_all]))
            if a2 < a:
                note = f"re-oriented: support {a:.1f} -> {a2:.1f} mm^2"
                d, a = d2, a2
        if a > params.tolerance * area and splits_left > 0:
            res = greedy_split(work, pid, d, params.overhang)
            if res is not None:
                splits_left -= 1
                new_ids, cut = res
                cuts.append(cut)
                for q in new_ids:
                    base_of.pop(q, None)
                base_of[cut.child] = cut.normal
                say(f"part {pid}: the skeleton's prediction left {a:.1f} mm^2 of support; split again")
                queue.extend(i for i in new_ids if i not in queue)
                continue
        if params.build_volume is not None and not fits(v, d, params.build_volume):
            if fit_splits_left == 0:
                raise ParameterError(
                    f"the build volume {' x '.join(f'{x:g}' for x in params.build_volume)} mm is too small for this "
                    f"model: after {FIT_SPLITS} cuts to fit it, parts still do not fit; give a larger --build-volume "
                    "or a smaller --size")
            n = _fit_cut_normal(v, d, params.build_volume)
            h = v @ n
            mid = float(0.5 * (h.min() + h.max()))
            upper = piece.vertices[work.V[piece.vertices] @ n > mid]
            r = work.cut(pid, n, mid, upper)
            if r is not None:
                fit_splits_left -= 1
                cid, rest = r
                for q in [cid, *rest]:
                    base_of[q] = d               # both halves keep the direction; across it the upper stands on the cut
                c0 = v.mean(axis=0)
                point = c0 + (mid - c0 @ n) * n
                cuts.append(Cut(point, n, section_after_cut(work, cid, n, mid), rest[0], cid, "build_volume"))
                queue.extend(q for q in [cid, *rest] if q not in queue)
                continue
        done[pid] = (d, a, area, v, f, sub, note)
    _merge(work, done, cuts, params, dirs_all)
    ids = sorted(done)
    renum = {pid: i for i, pid in enumerate(ids)}
    for c in cuts:
        c.parent, c.child = renum.get(c.parent, -1), renum.get(c.child, -1)
    out = []
    for pid in ids:
        d, a, area, v, f, sub, note = done[pid]
        out.append(PartResult(renum[pid], v, f, d, a, area, float(work.pieces[pid].volume), sub, None, note,
                              seam_length(work.pieces[pid], work.surface_id)))
    return out


#: Most cuts made to fit the build volume before the model is refused as too large for it.
FIT_SPLITS = 64


def _fit_cut_normal(vertices: np.ndarray, direction: np.ndarray, build_volume) -> np.ndarray:
    """The normal of the plane that halves a part printed along ``direction`` where it is most too
    large for the build volume: across the print direction where it is too tall, else across its
    longest horizontal extent (a vertical cut face needs no support)."""
    if np.ptp(vertices @ direction) > build_volume[2]:
        return direction
    flat = vertices - np.outer(vertices @ direction, direction)
    flat = flat - flat.mean(axis=0)
    _, _, vt = np.linalg.svd(flat, full_matrices=False)
    n = vt[0] - (vt[0] @ direction) * direction
    return n / np.linalg.norm(n)


#: Most pairs of parts tried for merging back, and the directions tried for a union (besides
#: the two parts' own and the union's flat faces).
MERGE_TRIES = 60
MERGE_DIRECTIONS = 120


def _merge(work: Workshop, done: dict, cuts: list[Cut], params: PartitionParams, dirs_all: np.ndarray) -> None:
    """Undo cuts that were not needed: two touching parts whose union prints without support in
    some direction (and fits the build volume) become one part again; the smallest pairs first,
    again after every merge, at most MERGE_TRIES unions tried."""
    from .placement import fits

    tried: set[tuple[int, int]] = set()
    tries = 0
    merge_dirs = sphere_directions(MERGE_DIRECTIONS)
    while tries < MERGE_TRIES:
        ids = sorted(done)
        boxes = {i: (done[i][3].min(axis=0), done[i][3].max(axis=0)) for i in ids}
        pairs = []
        for x in range(len(ids)):
            for y in range(x + 1, len(ids)):
                a, b = ids[x], ids[y]
                (la, ha), (lb, hb) = boxes[a], boxes[b]
                if (a, b) in tried or np.any(la > hb + 1e-6) or np.any(lb > ha + 1e-6):
                    continue
                pairs.append((done[a][2] + done[b][2], a, b))
        if not pairs:
            return
        pairs.sort()
        merged = False
        for _, a, b in pairs:
            if tries >= MERGE_TRIES:
                return
            tries += 1
            tried.add((a, b))
            u = join([work.pieces[a], work.pieces[b]])
            if len(u.manifold.decompose()) != 1:
                continue
            v, f = u.mesh()
            area = float(face_areas(v, f).sum())
            d, sup = best_direction(v, f, params.overhang, candidates=np.vstack([done[a][0], done[b][0], merge_dirs]))
            if sup > params.tolerance * area or (params.build_volume is not None and not fits(v, d, params.build_volume)):
                continue
            work.pieces[a] = u
            del work.pieces[b]
            done[a] = (d, sup, area, v, f, done[a][5], "merged back across an unneeded cut")
            del done[b]
            cuts[:] = [c for c in cuts if {c.parent, c.child} != {a, b}]
            for c in cuts:
                c.parent = a if c.parent == b else c.parent
                c.child = a if c.child == b else c.child
            merged = True
            break
        if not merged:
            return
