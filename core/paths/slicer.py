"""``slice_paths``: the whole method, from a surface to layers of print paths (mm).

1. geodesic distance from the base (``heat``), its critical points and band Reeb graph
   (``critical``), the upper targets (``targets``: a file, or suggested near the maxima);
2. the interpolating field u between base and targets with the chosen union (``field``,
   ``unions``) and its saddles;
3. with ``partition_saddles``, the surface cut at the isolines through the saddles
   (``partition``) and, on each part, a new field between its lower boundary (base or cut) and
   its upper one (cuts or targets): the distance to a cut is a true distance, so the layers stay
   evenly spaced around the saddle instead of opening a gap where u is flat;
4. per part, levels at the requested mean layer height (one correction of the count after
   measuring), isolines chained into polylines (``layers``), per-point data (``printdata``);
5. warnings where the layer height leaves [min, max] and the coverage (the largest distance from
   the surface to the paths, the base counted as the first support).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import ParameterError
from .critical import SMOOTHING, CriticalPoint, ReebGraph, critical_points, reeb_graph, smooth
from .field import interpolate, layer_values
from .heat import HeatGeodesics
from .layers import Polyline, isolines
from .partition import partition
from .printdata import PointData, coverage, stack_data
from .targets import Source, boundary_edges, choose_base, read_sources, suggest_targets
from .unions import UNIONS

#: polylines shorter than this (mm) are dropped (the vanishing loop at a point target)
MIN_PATH = 0.1
#: the last level of a part sits this far (in u) below its upper boundary
TOP_GAP = 1e-4
#: saddles nearer the base or a target than this many layer heights, or than this fraction of
#: the field, are not cut (the parts they make would be slivers of a layer or two)
SADDLE_CLEARANCE = 3.0
SADDLE_SPAN = 0.1


@dataclass(frozen=True)
class PathsOptions:
    """What ``tessera paths`` takes (mm). radius None: a fifth of the largest mean base distance
    of the upper sources."""

    base: str = "auto"
    targets: str | None = None
    layer_height: float = 1.4
    min_height: float = 0.6
    max_height: float = 2.0
    union: str = "min"
    radius: float | None = None
    partition_saddles: bool = False

    def check(self) -> None:
        """Raise ParameterError for values that cannot work, saying which and what to give."""
        for name in ("layer_height", "min_height", "max_height"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ParameterError(f"--{name.replace('_', '-')} must be a number of mm > 0, got {v!r}")
        if self.min_height > self.max_height:
            raise ParameterError(f"--min-height ({self.min_height:g} mm) is above --max-height "
                                 f"({self.max_height:g} mm); give min <= max")
        if not self.min_height <= self.layer_height <= self.max_height:
            raise ParameterError(f"--layer-height {self.layer_height:g} mm lies outside [--min-height, --max-height] = "
                                 f"[{self.min_height:g}, {self.max_height:g}] mm; give a layer height between them")
        if self.union not in UNIONS:
            raise ParameterError(f"--union must be one of {', '.join(UNIONS)}, got {self.union!r}")
        if self.radius is not None and not (np.isfinite(self.radius) and self.radius > 0):
            raise ParameterError(f"--radius must be > 0 mm, got {self.radius!r}")


@dataclass
class Layer:
    """One layer of one part: level (its value of the part's field), polylines and their data."""

    part: int
    index: int
    level: float
    polylines: list[Polyline]
    data: list[PointData]

    @property
    def heights(self) -> np.ndarray:
        return np.concatenate([d.height for d in self.data]) if self.data else np.zeros(0)

    @property
    def length(self) -> float:
        return float(sum(p.length for p in self.polylines))


@dataclass
class PathsResult:
    """Everything ``slice_paths`` found; ``report()`` is report.json."""

    options: PathsOptions
    layers: list[Layer]
    vertices: np.ndarray          # (n', 3) the (cut) mesh, mm
    faces: np.ndarray             # (m', 3)
    face_part: np.ndarray         # (m',) part of each face
    field: np.ndarray             # (n',) the interpolating field
    base: Source
    targets: list[Source]
    critical: list[CriticalPoint]  # of the base distance
    saddles: list[CriticalPoint]   # of the interpolating field
    reeb: ReebGraph
    cuts: int
    parts: int
    coverage_mm: float
    coverage_p99_mm: float
    coverage_at: np.ndarray
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    union_radius: float = 0.0
    source_values: list[float] = field(default_factory=list)
    source_offsets: list[float] = field(default_factory=list)

    def all_heights(self) -> np.ndarray:
        return np.concatenate([l.heights for l in self.layers]) if self.layers else np.zeros(0)

    def segments(self) -> np.ndarray:
        """(s, 2, 3) every path segment, mm."""
        segs = [p.segments() for l in self.layers for p in l.polylines]
        return np.concatenate(segs) if segs else np.zeros((0, 2, 3))

    def spread(self) -> np.ndarray:
        """(layers,) max / min layer height within each layer (min floored at 1 micron)."""
        return np.array([h.max() / max(h.min(), 1e-3) for h in (l.heights for l in self.layers) if len(h)])

    def report(self) -> dict:
        h = self.all_heights()
        o = self.options
        sp = self.spread()
        per_layer = []
        for k, l in enumerate(self.layers):
            lh = l.heights
            per_layer.append({"layer": k, "part": l.part, "index_in_part": l.index, "polylines": len(l.polylines),
                              "points": int(len(lh)), "length_mm": round(l.length, 3),
                              "height_mm": {"min": round(float(lh.min()), 4), "mean": round(float(lh.mean()), 4),
                                            "max": round(float(lh.max()), 4)} if len(lh) else None})
        return {
            "options": {"base": o.base, "targets": o.targets, "layer_height_mm": o.layer_height,
                        "min_height_mm": o.min_height, "max_height_mm": o.max_height, "union": o.union,
                        "radius_mm": round(self.union_radius, 4), "partition_saddles": o.partition_saddles},
            "mesh": {"vertices": int(len(self.vertices)), "faces": int(len(self.faces))},
            "layers": len(self.layers),
            "parts": self.parts,
            "cuts": self.cuts,
            "path_length_mm": round(float(sum(l.length for l in self.layers)), 3),
            "points": int(len(h)),
            "layer_height_mm": {"min": round(float(h.min()), 4), "mean": round(float(h.mean()), 4),
                                "max": round(float(h.max()), 4)} if len(h) else None,
            "spread": {"worst": round(float(sp.max()), 4), "median": round(float(np.median(sp)), 4)} if len(sp) else None,
            "coverage_mm": {"max": round(self.coverage_mm, 4), "p99": round(self.coverage_p99_mm, 4),
                            "max_at_mm": [round(float(x), 3) for x in self.coverage_at],
                            "half_max_height_mm": o.max_height / 2,
                            "ok": bool(self.coverage_mm <= o.max_height / 2)},
            "base": {"name": self.base.name, "kind": self.base.kind, "vertices": int(len(self.base.vertices))},
            "targets": [{"name": t.name, "kind": t.kind, "vertices": int(len(t.vertices)),
                         "value": round(v, 4), "offset_mm": round(off, 4)}
                        for t, v, off in zip(self.targets, self.source_values, self.source_offsets)],
            "critical_points": [c.to_dict() for c in self.critical],
            "saddles": [c.to_dict() for c in self.saddles],
            "reeb_graph": self.reeb.to_dict(),
            "per_layer": per_layer,
            "warnings": self.warnings,
            "notes": self.notes,
            "seconds": {k: round(v, 3) for k, v in self.seconds.items()},
        }


def _mean_edge(vertices: np.ndarray, faces: np.ndarray) -> float:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    return float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).mean())


def _edges_within(faces: np.ndarray, members: np.ndarray) -> np.ndarray:
    """(k, 2) the edges of faces whose two ends are both members (bool (n,))."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    e = e[members[e[:, 0]] & members[e[:, 1]]]
    return np.unique(e, axis=0) if len(e) else e


def print_order(lower: list[list[int]], upper: list[list[int]], start: np.ndarray) -> np.ndarray:
    """Parts in print order (k,): every part after the parts below the cuts it lies above
    (a topological order of the cuts' relation), the lowest start value first among those free."""
    k = len(start)
    before = [set() for _ in range(k)]
    for p in range(k):
        for q in range(k):
            if p != q and set(upper[q]) & set(lower[p]):
                before[p].add(q)
    done: list[int] = []
    left = set(range(k))
    while left:
        free = [p for p in left if before[p] <= set(done)] or list(left)  # a cycle: by start value
        p = min(free, key=lambda x: (start[x], x))
        done.append(p)
        left.remove(p)
    return np.array(done, dtype=np.int64)


def _layers_of_part(vertices: np.ndarray, faces: np.ndarray, u: np.ndarray, below: np.ndarray, part: int,
                    h: float, hg: HeatGeodesics | None = None, breaks: list[float] | None = None) -> list[Layer]:
    """Levels, isolines and point data of one part: u (n,) in [0, 1] on its own mesh; below (s, 2, 3)
    mm the part's lower boundary; one correction of the layer count after measuring. ``breaks``:
    values that must be levels (the values of sources reached before the end: their rim is
    printed), each stretch between them evenly spaced."""
    if hg is not None:
        areas, grad = hg.areas, np.linalg.norm(hg.gradient(u), axis=1)
    else:
        from .heat import face_gradient_operator

        G, areas = face_gradient_operator(vertices, faces)
        grad = np.linalg.norm((G @ u).reshape(-1, 3), axis=1)
    count = None
    layers: list[Layer] = []
    for attempt in range(2):
        levels = layer_values(u, faces, areas, grad, h, count=count, breaks=breaks)
        levels[-1] = min(levels[-1], 1.0 - TOP_GAP)
        lines = isolines(vertices, faces, u, levels)
        kept = [(float(level), [p for p in pls if p.length >= MIN_PATH and len(p.points) >= 2])
                for level, pls in zip(levels, lines)]
        kept = [(level, pls) for level, pls in kept if pls]
        data = stack_data([pls for _, pls in kept], below) if kept else []
        layers = [Layer(part, k, level, pls, d) for k, ((level, pls), d) in enumerate(zip(kept, data))]
        heights = np.concatenate([l.heights for l in layers]) if layers else np.zeros(0)
        if attempt or not len(heights):
            break
        K = len(levels)
        better = max(1, int(round(K * float(heights.mean()) / h)))
        if better == K:
            break
        count = better
    return layers


def slice_paths(vertices: np.ndarray, faces: np.ndarray, options: PathsOptions,
                progress: Callable[[str], None] | None = None) -> PathsResult:
    """Layers of print paths over the surface (vertices (n, 3) mm, faces (m, 3), consistently
    wound, every vertex used). See the module doc for the steps."""
    options.check()
    say = progress or (lambda _msg: None)
    t_all = time.perf_counter()
    seconds: dict[str, float] = {}
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    n = len(V)
    h = float(options.layer_height)

    t = time.perf_counter()
    hg = HeatGeodesics(V, F)
    base, notes = choose_base(V, F, options.base, band=0.5 * h)
    d_base = hg.distance(base.vertices, base.segments)
    seconds["base_distance"] = time.perf_counter() - t
    top = float(d_base.max())
    if top <= 0:
        raise ParameterError("every vertex lies on the base: nothing to print above it; choose another --base")
    radius_cp = max(3.0 * h, 0.03 * top, 2.0 * _mean_edge(V, F))
    boundary = np.zeros(n, dtype=bool)
    boundary[boundary_edges(F, n).ravel()] = True

    t = time.perf_counter()
    critical = critical_points(V, F, d_base, boundary, radius_cp)
    reeb = reeb_graph(V, F, d_base)
    seconds["critical_points"] = time.perf_counter() - t
    say(f"base distance up to {top:.1f} mm; {sum(c.kind == 'saddle' for c in critical)} saddles, "
        f"{reeb.cycles} cycles in the Reeb graph")

    t = time.perf_counter()
    if options.targets:
        targets = read_sources(options.targets, V, F)
    else:
        targets = suggest_targets(V, F, d_base, base, radius_cp)
        notes.append(f"upper targets suggested near the maxima of the base distance: {len(targets)} "
                     f"({', '.join(s.name for s in targets)})")
    base_set = np.zeros(n, dtype=bool)
    base_set[base.vertices] = True
    for s in targets:
        if base_set[s.vertices].all():
            raise ParameterError(f"upper target {s.name!r} lies on the base; give targets above the base")
    d_targets = [hg.distance(s.vertices, s.segments) for s in targets]
    D = [float(d_base[s.vertices].mean()) for s in targets]
    radius = options.radius if options.radius is not None else 0.2 * max(D, default=top)
    interp = interpolate(d_base, d_targets, [s.vertices for s in targets], options.union, radius,
                         [s.value for s in targets])
    seconds["targets_and_field"] = time.perf_counter() - t

    t = time.perf_counter()
    saddles = [c for c in critical_points(V, F, interp.u, boundary, radius_cp) if c.kind == "saddle"]
    seconds["field_saddles"] = time.perf_counter() - t
    say(f"{len(targets)} upper targets, {options.union} union; {len(saddles)} saddles of the field")

    warnings: list[str] = []
    t = time.perf_counter()
    layers: list[Layer] = []
    if options.partition_saddles and any(SADDLE_SPAN <= interp.u[s.vertex] <= 1 - SADDLE_SPAN for s in saddles):
        # cut along the field the saddles were found on (smoothed as for their detection), so the
        # isoline through each saddle is its figure eight
        # a saddle within a few layers of the base or a target makes a sliver of a part: not cut
        top = np.min(np.stack(d_targets), axis=0) if d_targets else np.full(n, np.inf)
        cut_at = [s for s in saddles if d_base[s.vertex] >= SADDLE_CLEARANCE * h and top[s.vertex] >= SADDLE_CLEARANCE * h
                  and SADDLE_SPAN <= interp.u[s.vertex] <= 1 - SADDLE_SPAN]
        if len(cut_at) < len(saddles):
            notes.append(f"{len(saddles) - len(cut_at)} saddles lie within {SADDLE_CLEARANCE:g} layer heights or "
                         f"{SADDLE_SPAN:.0%} of the field of the base or a target: not cut (they would make slivers)")
        P = partition(V, F, smooth(interp.u, F, SMOOTHING, fixed=boundary), [s.vertex for s in cut_at])
        seconds["partition"] = time.perf_counter() - t
        t = time.perf_counter()
        cut_mesh_v, cut_mesh_f, face_part, field_u = P.vertices, P.faces, P.part, P.u
        # parts in print order: by the field value where they start
        start = np.array([float(P.u[P.faces[P.part == p]].min()) for p in range(P.parts)])
        order = print_order(P.lower, P.upper, start)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        face_part = rank[P.part]
        sub_v_all, sub_f_all = [], []
        for p in order:
            fp = P.faces[P.part == p]
            used = np.unique(fp)
            local = -np.ones(len(P.vertices), dtype=np.int64)
            local[used] = np.arange(len(used))
            sv, sf = P.vertices[used], local[fp]
            lower = np.zeros(len(P.vertices), dtype=bool)
            lower[base.vertices] = True
            for ci in P.lower[p]:
                lower[P.cuts[ci][0].ravel()] = True
            lower &= local >= 0
            sources: list[np.ndarray] = []
            curves: list[np.ndarray] = []
            for ci in P.upper[p]:
                mask = np.zeros(len(P.vertices), dtype=bool)
                mask[P.cuts[ci][0].ravel()] = True
                mask &= local >= 0
                sources.append(local[np.flatnonzero(mask)])
                curves.append(P.vertices[P.cuts[ci][0]])
            for s in targets:
                inside = s.vertices[local[s.vertices] >= 0]
                if len(inside):
                    sources.append(local[inside])
                    curves.append(s.segments)
            if not lower.any():
                warnings.append(f"part {int(rank[p])} has neither base nor a cut below it: left unprinted")
                continue
            below_edges = _edges_within(fp, lower)
            below = P.vertices[below_edges] if len(below_edges) else np.repeat(P.vertices[np.flatnonzero(lower)][:, None], 2, 1)
            hp = HeatGeodesics(sv, sf)
            d_low = hp.distance(local[np.flatnonzero(lower)], below)
            d_up = [hp.distance(s, c) for s, c in zip(sources, curves)]
            D_p = [float(d_low[s].mean()) for s in sources]
            r_p = options.radius if options.radius is not None else 0.2 * max(D_p, default=1.0)
            ip = interpolate(d_low, d_up, sources, options.union, r_p)
            layers += _layers_of_part(sv, sf, ip.u, below, int(rank[p]), h, hp,
                                      [k - TOP_GAP for k, src in zip(ip.values, sources) if k < 1 - 1e-3 and len(src) > 2])
            sub_v_all.append(sv)
            sub_f_all.append(sf)
        cuts, parts = len(P.cuts), P.parts
        # the segmentation: each part's own vertex copies, so every vertex has one part
        offs = np.cumsum([0] + [len(v) for v in sub_v_all])
        cut_mesh_v = np.concatenate(sub_v_all) if sub_v_all else P.vertices
        cut_mesh_f = np.concatenate([f + o for f, o in zip(sub_f_all, offs)]) if sub_f_all else P.faces
        face_part = np.concatenate([np.full(len(f), int(rank[p])) for f, p in zip(sub_f_all, order)]) if sub_f_all else face_part
        field_u = np.zeros(len(cut_mesh_v))
        notes.append(f"cut at {cuts} saddle isolines into {parts} parts, each with its own field")
    else:
        if options.partition_saddles:
            notes.append("--partition-saddles: the field has no saddle; nothing to cut")
        seconds["partition"] = 0.0
        t = time.perf_counter()
        breaks = [k - TOP_GAP for k, t in zip(interp.values, targets) if k < 1 - 1e-3 and len(t.vertices) > 2]
        layers = _layers_of_part(V, F, interp.u, base.segments, 0, h, hg, breaks)
        cut_mesh_v, cut_mesh_f, face_part, field_u = V, F, np.zeros(len(F), dtype=np.int64), interp.u
        cuts, parts = 0, 1
    seconds["layers"] = time.perf_counter() - t
    say(f"{len(layers)} layers in {parts} part(s)")

    t = time.perf_counter()
    for k, layer in enumerate(layers):
        hh = layer.heights
        for bad, word, limit in ((hh > options.max_height, "above --max-height", options.max_height),
                                 (hh < options.min_height, "below --min-height", options.min_height)):
            if bad.any():
                pts = np.concatenate([p.points for p in layer.polylines])
                worst = int(np.flatnonzero(bad)[np.argmax(np.abs(hh[bad] - limit))])
                x = pts[worst]
                warnings.append(f"layer {k} (part {layer.part}): {int(bad.sum())} of {len(hh)} points {word} "
                                f"{limit:g} mm (worst {hh[worst]:.3g} mm at ({x[0]:.1f}, {x[1]:.1f}, {x[2]:.1f}) mm)")
    segs = [l.polylines for l in layers]
    all_segs = np.concatenate([p.segments() for pls in segs for p in pls] + [base.segments]) if layers else base.segments
    cov, cov99, at = coverage(V, F, all_segs)
    seconds["coverage"] = time.perf_counter() - t
    if cov > options.max_height / 2:
        warnings.append(f"a gap: the surface at ({at[0]:.1f}, {at[1]:.1f}, {at[2]:.1f}) mm is {cov:.3g} mm from "
                        f"the nearest path (more than half --max-height, {options.max_height / 2:g} mm)"
                        + ("" if options.partition_saddles or not saddles else "; try --partition-saddles"))
    seconds["total"] = time.perf_counter() - t_all
    return PathsResult(options, layers, cut_mesh_v, cut_mesh_f, face_part, field_u, base, targets, critical,
                       saddles, reeb, cuts, parts, cov, cov99, at, warnings, notes, seconds, float(radius),
                       [float(x) for x in interp.values], [float(x) for x in interp.offsets])
