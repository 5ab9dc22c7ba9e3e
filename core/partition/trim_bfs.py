"""Monte Carlo Trim-BFS: the curve skeleton split into the fewest subgraphs that each print
without support along one direction, and whose parts fit the build volume.

A subgraph grows breadth-first from a root node. An arc x -> y joins it when some print
direction keeps every arc taken so far, each directed away from the root, within the cone of
half-angle ``90 - overhang`` around it, and the part's extent (the nodes' spheres) fits the build
volume printed along it. The feasible directions are a fixed set of axes (a Fibonacci lattice):
taking an arc intersects the set with the arc's cone, so the test costs O(axes) however large
the subgraph. Arcs refused stay for later subgraphs; the next root is a node where earlier
subgraphs end (so each new part starts at a cut, which becomes its base on the plate), or any
node when none is left.

Each run is random: the first root (half the time a leaf: a branch's end is where a part can
grow from), the next roots among the frontier, and at each visited node
the order in which its arcs are tried (the first tried is the *exit arc*). The first
``train_share`` of the runs are plain random; the exit arcs (and roots) chosen in the runs that
reached the best count among them are counted, and later runs draw each node's exit arc with
probability proportional to its count (plus a small floor so that every arc stays possible).
A run stops as soon as its count reaches the best found (it cannot win). Among equal counts the
smaller seam estimate wins (the circumference 2 pi r of each separating node).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..curve_skeleton import CurveSkeleton
from .overhang import sphere_directions

#: In-plane directions per axis for the build volume footprint test (spread over 180 degrees).
FOOTPRINT_TURNS = 6


@dataclass(frozen=True)
class Subgraph:
    """One support-free piece of the skeleton.

    edges : (e,) int, indices into the skeleton's edges; nodes : (k,) int, its nodes
    root : the node it grew from; parent : the subgraph whose node the root was (-1 for the first)
    axes : (a,) int, indices of the feasible print directions in ``Decomposition.axes``
    direction : (3,) unit, the feasible direction farthest from the cone's edge
    """

    edges: np.ndarray
    nodes: np.ndarray
    root: int
    parent: int
    axes: np.ndarray
    direction: np.ndarray


@dataclass(frozen=True)
class Decomposition:
    """The best decomposition found and how the search went.

    subgraphs : the subgraphs in the order they grew; axes : (K, 3) the candidate directions
    seam_estimate : mm, sum of 2 pi r over separating node occurrences
    history : best count after each run (learned search), random_history : the same for plain
        random runs when asked for (``compare=True``)
    """

    subgraphs: list[Subgraph]
    axes: np.ndarray
    seam_estimate: float
    runs: int
    history: list[int]
    random_history: list[int] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def count(self) -> int:
        return len(self.subgraphs)


def _simplify(points: np.ndarray, tol: float) -> list[int]:
    """Douglas-Peucker on a polyline (p, 3): the indices of the kept points."""
    keep = {0, len(points) - 1}
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        L = np.linalg.norm(ab)
        seg = points[i + 1:j] - a
        if L < 1e-12:
            d = np.linalg.norm(seg, axis=1)
        else:
            d = np.linalg.norm(np.cross(seg, ab / L), axis=1)
        k = int(np.argmax(d))
        if d[k] > tol:
            keep.add(i + 1 + k)
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return sorted(keep)


def chain_directions(skel: CurveSkeleton) -> np.ndarray:
    """(E, 3) the direction of each skeleton edge (from its first node to its second) at the
    scale of the branch: chains between junctions and leaves are simplified (Douglas-Peucker,
    tolerance 1.5 node spacings) and each edge takes its
    segment's direction, so that a junction node pulled off the axis does not bend the arcs
    next to it."""
    E = skel.edges
    k = skel.n_nodes
    vec = skel.nodes[E[:, 1]] - skel.nodes[E[:, 0]]
    if len(E) == 0:
        return vec
    deg = np.bincount(E.ravel(), minlength=k)
    inc: list[list[int]] = [[] for _ in range(k)]
    for i, (a, b) in enumerate(E.tolist()):
        inc[a].append(i)
        inc[b].append(i)
    spacing = float(skel.info.get("spacing_mm", 0.0) or 0.0)
    seen = np.zeros(len(E), dtype=bool)
    starts = [v for v in range(k) if deg[v] != 2] or [int(E[0, 0])]
    for s0 in starts:
        for e0 in inc[s0]:
            if seen[e0]:
                continue
            nodes, edges, cur, e = [s0], [], s0, e0
            while True:
                seen[e] = True
                edges.append(e)
                a, b = E[e]
                nxt = int(b) if a == cur else int(a)
                nodes.append(nxt)
                cur = nxt
                if deg[cur] != 2:
                    break
                rest = [x for x in inc[cur] if not seen[x]]
                if not rest:
                    break
                e = rest[0]
            pts = skel.nodes[nodes]
            tol = 1.5 * spacing if spacing > 0 else 0.25 * float(skel.radius[nodes].mean())
            kept = _simplify(pts, tol)
            for i0, i1 in zip(kept[:-1], kept[1:]):
                d = pts[i1] - pts[i0]
                for t in range(i0, i1):
                    e = edges[t]
                    vec[e] = d if E[e, 0] == nodes[t] else -d
    return vec


class _Problem:
    """Precomputed tables for the runs on one skeleton."""

    def __init__(self, skel: CurveSkeleton, overhang_deg: float, build_volume, n_axes: int, slack_deg: float):
        self.skel = skel
        self.k = skel.n_nodes
        self.edges = skel.edges
        self.axes = sphere_directions(n_axes)
        half = np.radians(90.0 - overhang_deg + slack_deg)
        vec = chain_directions(skel)
        length = np.linalg.norm(vec, axis=1)
        unit = vec / np.maximum(length, 1e-12)[:, None]
        dots = unit @ self.axes.T                                   # (E, K): edge a->b
        c = np.cos(half)
        short = length < 1e-9
        self.ok_fwd = (dots >= c) | short[:, None]                  # arc taken a -> b
        self.ok_bwd = (-dots >= c) | short[:, None]                 # arc taken b -> a
        self.incident: list[list[int]] = [[] for _ in range(self.k)]
        for i, (a, b) in enumerate(self.edges.tolist()):
            self.incident[a].append(i)
            self.incident[b].append(i)
        self.bv = None if build_volume is None else np.sort(np.asarray(build_volume, dtype=np.float64))
        if self.bv is not None:
            # per axis: the axis itself and FOOTPRINT_TURNS in-plane directions
            ref = np.where(np.abs(self.axes[:, 2:3]) < 0.9, np.array([[0.0, 0, 1]]), np.array([[1.0, 0, 0]]))
            u = np.cross(self.axes, ref)
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            w = np.cross(self.axes, u)
            ang = np.pi * np.arange(FOOTPRINT_TURNS) / FOOTPRINT_TURNS
            dirs = [self.axes] + [np.cos(t) * u + np.sin(t) * w for t in ang]
            frame = np.stack(dirs, axis=1)                          # (K, 1 + T, 3)
            self.proj = np.einsum("ktd,nd->nkt", frame, skel.nodes)  # (nodes, K, 1 + T)
            self.r = skel.radius
        self.seam_weight = 2.0 * np.pi * skel.radius
        self.leaf = np.bincount(self.edges.ravel(), minlength=self.k) == 1 if len(self.edges) else np.zeros(self.k, bool)

    def fits(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(K,) bool: the extents (K, 1 + T) fit the build volume along each axis."""
        ext = hi - lo
        height_ok = ext[:, 0] <= self.bv_height
        t = FOOTPRINT_TURNS
        a = ext[:, 1:]
        b = np.roll(a, -t // 2, axis=1)
        foot = ((a <= self.bv_x) & (b <= self.bv_y)) | ((a <= self.bv_y) & (b <= self.bv_x))
        return height_ok & foot.any(axis=1)


def decompose_skeleton(skel: CurveSkeleton, overhang_deg: float = 45.0, build_volume=None, runs: int = 200,
                       seed: int = 0, learn: bool = True, train_share: float = 0.3, n_axes: int = 400,
                       slack_deg: float = -2.0, compare: bool = False) -> Decomposition:
    """Monte Carlo Trim-BFS over ``runs`` runs (see the module docstring).

    build_volume : (X, Y, Z) mm or None; learn : draw exit arcs from the training runs' counts
    after the first ``train_share`` of the runs; compare : also run the same number of plain
    random runs (same seed) and keep their best-count history in ``random_history``."""
    t0 = time.perf_counter()
    prob = _Problem(skel, overhang_deg, build_volume, n_axes, slack_deg)
    if prob.bv is not None:
        bx, by, bz = np.asarray(build_volume, dtype=np.float64)
        prob.bv_x, prob.bv_y, prob.bv_height = bx, by, bz
    best, history = _search(prob, runs, seed, learn, train_share)
    random_history: list[int] = []
    if compare:
        _, random_history = _search(prob, runs, seed, False, train_share)
    subgraphs = [_subgraph(prob, g) for g in best["groups"]]
    return Decomposition(subgraphs, prob.axes, float(best["seam"]), runs, history, random_history,
                         round(time.perf_counter() - t0, 3))


def _subgraph(prob: _Problem, g: dict) -> Subgraph:
    axes = np.flatnonzero(g["mask"])
    if len(axes) == 0:
        axes = np.arange(len(prob.axes))
    vec = prob.axes[axes]
    centre = vec.mean(axis=0)
    if np.linalg.norm(centre) < 1e-9:
        centre = vec[0]
    centre /= np.linalg.norm(centre)
    # the feasible axis nearest the centre of the feasible set: the most room on every side
    direction = vec[int(np.argmax(vec @ centre))]
    nodes = np.unique(np.r_[[g["root"]], prob.edges[g["edges"]].ravel()]) if g["edges"] else np.array([g["root"]])
    return Subgraph(np.asarray(g["edges"], dtype=np.int64), nodes.astype(np.int64), int(g["root"]), int(g["parent"]),
                    axes.astype(np.int64), direction)


def _search(prob: _Problem, runs: int, seed: int, learn: bool, train_share: float) -> tuple[dict, list[int]]:
    rng = np.random.default_rng(seed)
    n_train = max(1, int(round(train_share * runs))) if learn else runs
    best: dict | None = None
    train_results: list[dict] = []
    history = []
    probs = None
    for run in range(runs):
        if learn and run == n_train:
            probs = _learned(prob, train_results)
        res = _run(prob, rng, best["count"] if best else None, probs, record=learn and run < n_train)
        if res is not None:
            if best is None or (res["count"], res["seam"]) < (best["count"], best["seam"]):
                best = res
            if learn and run < n_train:
                train_results.append(res)
        history.append(best["count"] if best else -1)
    assert best is not None
    return best, history


def _learned(prob: _Problem, results: list[dict]) -> dict:
    """Exit-arc and root probabilities from the training runs that reached the best count."""
    if not results:
        return {}
    top = min(r["count"] for r in results)
    elite = [r for r in results if r["count"] == top]
    exit_counts = [np.full(len(inc), 0.2) for inc in prob.incident]
    root_counts = np.full(prob.k, 0.2)
    for r in elite:
        root_counts[r["groups"][0]["root"]] += 1.0
        for node, slot in r["exits"]:
            exit_counts[node][slot] += 1.0
    return {"exit": [c / c.sum() if len(c) else c for c in exit_counts], "root": root_counts / root_counts.sum()}


def _run(prob: _Problem, rng: np.random.Generator, bound: int | None, probs: dict | None, record: bool) -> dict | None:
    """One randomized Trim-BFS decomposition; None when cut short by ``bound``."""
    E = len(prob.edges)
    remaining = np.ones(E, dtype=bool)
    owner = -np.ones(prob.k, dtype=np.int64)          # first subgraph that reached each node
    groups: list[dict] = []
    exits: list[tuple[int, int]] = []
    touched = np.zeros(prob.k, dtype=np.int64)        # subgraphs at each node
    all_axes = np.ones(len(prob.axes), dtype=bool)
    n_left = E
    first = True
    while n_left > 0 or first:
        if bound is not None and len(groups) + 1 > bound:
            return None
        live = np.flatnonzero(np.bincount(prob.edges[remaining].ravel(), minlength=prob.k) > 0) if n_left else np.array([0])
        frontier = live[owner[live] >= 0]
        if len(frontier):
            root = int(rng.choice(frontier))
        elif probs and first:
            p = probs["root"][live]
            root = int(rng.choice(live, p=p / p.sum()))
        else:
            ends = live[prob.leaf[live]]
            root = int(rng.choice(ends)) if len(ends) and rng.random() < 0.5 else int(rng.choice(live))
        first = False
        mask = all_axes.copy()
        if prob.bv is not None:
            lo = prob.proj[root] - prob.r[root]
            hi = prob.proj[root] + prob.r[root]
            mask &= prob.fits(lo, hi)
            if not mask.any():
                mask = all_axes.copy()          # a node alone does not fit: nothing smarter to do
        taken: list[int] = []
        in_h = {root}
        queue = [root]
        while queue:
            x = queue.pop(0)
            inc = prob.incident[x]
            slots = [s for s, e in enumerate(inc) if remaining[e]]
            if not slots:
                continue
            if probs and len(slots) > 1:
                p = probs["exit"][x][slots]
                order = list(rng.choice(slots, size=len(slots), replace=False, p=p / p.sum()))
            else:
                order = list(rng.permutation(slots)) if len(slots) > 1 else slots
            if record:
                exits.append((x, int(order[0])))
            for s in order:
                e = inc[s]
                a, b = prob.edges[e]
                y = int(b) if a == x else int(a)
                ok = prob.ok_fwd[e] if a == x else prob.ok_bwd[e]
                m2 = mask & ok
                if prob.bv is not None and m2.any():
                    lo2 = np.minimum(lo, prob.proj[y] - prob.r[y])
                    hi2 = np.maximum(hi, prob.proj[y] + prob.r[y])
                    m2 &= prob.fits(lo2, hi2)
                if not m2.any():
                    continue
                mask = m2
                if prob.bv is not None:
                    lo, hi = lo2, hi2
                remaining[e] = False
                n_left -= 1
                taken.append(e)
                if y not in in_h:
                    in_h.add(y)
                    queue.append(y)
        if not taken and n_left:
            # nothing fits the build volume from this root: take one arc anyway, so the run ends
            e = next(e for e in prob.incident[root] if remaining[e])
            remaining[e] = False
            n_left -= 1
            taken.append(e)
            a, b = prob.edges[e]
            in_h.add(int(b) if a == root else int(a))
        gi = len(groups)
        nodes = np.fromiter(in_h, dtype=np.int64)
        parent = int(owner[root]) if owner[root] >= 0 else -1
        touched[nodes] += 1
        owner[nodes[owner[nodes] < 0]] = gi
        groups.append({"edges": taken, "root": root, "parent": parent, "mask": mask})
    seam = float(np.sum(np.maximum(touched - 1, 0) * prob.seam_weight))
    return {"count": len(groups), "seam": seam, "groups": groups, "exits": exits}
