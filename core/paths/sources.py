"""Paths for Tessera's own outputs: the surface to slice, taken from a ``Decomposition`` (mm).

- ``input``: the decomposed surface itself (the decomposition's cut surface, as one patch);
- ``shells``: each shell's outer face, an open patch whose rim is its boundary: ``--base auto``
  starts at the whole rim (concentric layers up to the patch's far point, a cap printed rim
  down), ``--base zmin`` at its lowest points; each shell is sliced on its own;
- ``skeleton-top``: the skeleton's top surface (the band between the cells) as a single-wall
  lattice: the whole surface is sliced, so every strip of the band shares the layers, and each
  path is clipped to the band; the layer heights, up vectors and speeds are then measured again
  on what is printed (a strip that runs level over a cell's opening bridges it: its first layer
  lies far above the nearest printed path, and the warnings say where).

``slice_decomposition`` gives one ``(PathSurface, PathsResult)`` per surface (one per shell);
``write_surfaces`` writes them (one folder per shell, a summary ``report.json``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..atomic import write_text
from ..errors import ParameterError
from .layers import Polyline
from .printdata import coverage, stack_data
from .slicer import MIN_PATH, Layer, PathsOptions, PathsResult, slice_paths

#: the surfaces ``--surface`` names
SURFACES = ("input", "shells", "skeleton-top")
#: a path segment belongs to the band when its midpoint lies this close to a band face
#: (a fraction of the model's diagonal; the midpoints lie on the surface exactly)
ON_BAND = 1e-7


@dataclass(frozen=True)
class PathSurface:
    """A surface to slice: vertices (n, 3) mm, faces (m, 3) outward wound; ``printed`` (m,) bool
    the faces that are printed (the band, for the skeleton's top) or None (all); ``cell`` the
    shell's cell (-1 otherwise); ``kind`` one of ``input``, ``shell``, ``skeleton-top``."""

    name: str
    kind: str
    vertices: np.ndarray
    faces: np.ndarray
    cell: int = -1
    printed: np.ndarray | None = None


def _compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    used, local = np.unique(faces, return_inverse=True)
    return vertices[used], local.reshape(faces.shape).astype(np.int64)


def _largest_piece(faces: np.ndarray, n: int) -> np.ndarray:
    """(m,) bool: the faces of the largest edge-connected piece (most faces)."""
    if len(faces) == 0:
        return np.zeros(0, dtype=bool)
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    key = e[:, 0] * n + e[:, 1]
    _, edge_id = np.unique(key, return_inverse=True)
    face = np.tile(np.arange(len(faces)), 3)
    A = sp.coo_matrix((np.ones(len(face)), (face, edge_id)), shape=(len(faces), edge_id.max() + 1)).tocsr()
    _, lab = connected_components(A @ A.T, directed=False)
    return lab == np.bincount(lab).argmax()


def input_surface(dec) -> PathSurface:
    """The decomposed surface as one patch (the layout's cut surface: the input's points, plus
    the border and offset cuts)."""
    L = dec.layout
    return PathSurface("input", "input", np.asarray(L.vertices, float), np.asarray(L.faces, np.int64))


def shell_surfaces(dec, cells: list[int] | None = None) -> list[PathSurface]:
    """The outer face of each shell (or of ``cells``, by cell index), in cell order: the
    layout's faces beyond the shells' edge in that cell, the largest piece if several, as the
    shell's part has them (its top sheet lies on the surface itself)."""
    L = dec.layout
    beyond = np.asarray(L.beyond[:, 0], dtype=bool)
    have = {int(s.cell) for s in dec.shells}
    wanted = sorted(have) if cells is None else list(cells)
    missing = [c for c in wanted if c not in have]
    if missing:
        raise ParameterError(f"cells {missing[:5]} have no shell (the decomposition has shells for cells "
                             f"{sorted(have)[:10]}{' ...' if len(have) > 10 else ''}); give cells that have one")
    out = []
    for c in wanted:
        faces = np.asarray(L.faces[beyond & (L.cell == c)], dtype=np.int64)
        faces = faces[_largest_piece(faces, len(L.vertices))]
        v, f = _compact(np.asarray(L.vertices, float), faces)
        out.append(PathSurface(f"shell_{c:03d}", "shell", v, f, cell=c))
    return out


def skeleton_top_surface(dec) -> PathSurface:
    """The whole cut surface with ``printed`` = the skeleton's band (its top surface)."""
    L = dec.layout
    band = np.asarray(L.cell) < 0
    if not band.any():
        raise ParameterError("the decomposition has no skeleton band on its surface; nothing to print as a lattice")
    return PathSurface("skeleton_top", "skeleton-top", np.asarray(L.vertices, float), np.asarray(L.faces, np.int64),
                       printed=band)


def surfaces(dec, which: str) -> list[PathSurface]:
    """The surfaces ``--surface which`` slices (one per shell for ``shells``)."""
    if which == "input":
        return [input_surface(dec)]
    if which == "shells":
        return shell_surfaces(dec)
    if which == "skeleton-top":
        return [skeleton_top_surface(dec)]
    raise ParameterError(f"--surface must be one of {', '.join(SURFACES)}, got {which!r}")


def _on(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, tol: float) -> np.ndarray:
    """(p,) bool: points (p, 3) within ``tol`` mm of the triangles (vertices, faces)."""
    from ..geometry.distance import TriangleDistance

    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    return TriangleDistance(vertices[faces], k=8)(points) <= tol


def clip_polyline(pl: Polyline, inside: np.ndarray) -> list[Polyline]:
    """The runs of a polyline whose segments are ``inside`` (s,) bool, as open polylines (the
    whole polyline, closed as it was, when every segment is inside)."""
    k = len(pl.points)
    s = len(inside)
    if s == 0 or not inside.any():
        return []
    if inside.all():
        return [pl]
    if pl.closed and s == k:  # start just after an outside segment so no run wraps around
        shift = (int(np.flatnonzero(~inside)[0]) + 1) % s
        order = np.r_[np.arange(shift, k), np.arange(0, shift)]
        pts, edges, w = pl.points[order], pl.edges[order], pl.weights[order]
        inside = np.r_[inside[shift:], inside[:shift]]
        pts, edges, w = np.vstack([pts, pts[:1]]), np.vstack([edges, edges[:1]]), np.r_[w, w[:1]]
    else:
        pts, edges, w = pl.points, pl.edges, pl.weights
    out = []
    padded = np.r_[False, inside, False].astype(np.int8)
    starts = np.flatnonzero(np.diff(padded) == 1)
    ends = np.flatnonzero(np.diff(padded) == -1)   # segment runs [a, b) cover points a .. b
    for a, b in zip(starts, ends):
        piece = Polyline(pts[a:b + 1], False, pl.level, edges[a:b + 1], w[a:b + 1])
        if piece.length >= MIN_PATH:
            out.append(piece)
    return out


def height_warnings(layers: list[Layer], options: PathsOptions) -> list[str]:
    """One line per layer with points outside [min_height, max_height]: how many, the worst and where."""
    out = []
    for k, layer in enumerate(layers):
        hh = layer.heights
        if not len(hh):
            continue
        pts = np.concatenate([p.points for p in layer.polylines])
        for bad, word, limit in ((hh > options.max_height, "above --max-height", options.max_height),
                                 (hh < options.min_height, "below --min-height", options.min_height)):
            if bad.any():
                i = int(np.flatnonzero(bad)[np.argmax(np.abs(hh[bad] - limit))])
                x = pts[i]
                out.append(f"layer {k} (part {layer.part}): {int(bad.sum())} of {len(hh)} points {word} {limit:g} mm "
                           f"(worst {hh[i]:.3g} mm at ({x[0]:.1f}, {x[1]:.1f}, {x[2]:.1f}) mm)")
    return out


def clip_to_printed(result: PathsResult, surface: PathSurface) -> PathsResult:
    """The result with every path clipped to ``surface.printed`` and the print data measured
    again on what is left: each layer on the printed pieces of the layer before it in its part
    (a part's first layer on the base and on the last printed layer of each earlier part), the
    coverage over the printed faces only; the segmentation keeps the printed faces."""
    if surface.printed is None:
        return result
    V, F = surface.vertices, surface.faces[surface.printed]
    tol = ON_BAND * float(np.linalg.norm(np.ptp(surface.vertices, axis=0)))
    clipped: list[tuple[Layer, list[Polyline]]] = []
    for layer in result.layers:
        pieces: list[Polyline] = []
        for pl in layer.polylines:
            seg = pl.segments()
            pieces += clip_polyline(pl, _on(seg.mean(axis=1), V, F, tol))
        if pieces:
            clipped.append((layer, pieces))
    layers: list[Layer] = []
    last_of_part: dict[int, np.ndarray] = {}
    k = 0
    while k < len(clipped):
        part = clipped[k][0].part
        run = [clipped[k]]
        while k + len(run) < len(clipped) and clipped[k + len(run)][0].part == part:
            run.append(clipped[k + len(run)])
        below = np.concatenate([result.base.segments] + list(last_of_part.values()))
        data = stack_data([pieces for _, pieces in run], below)
        for j, ((layer, pieces), d) in enumerate(zip(run, data)):
            layers.append(Layer(part, j, layer.level, pieces, d))
        last_of_part[part] = np.concatenate([p.segments() for p in run[-1][1]])
        k += len(run)
    warnings = [w for w in result.warnings if not w.startswith("layer ") and not w.startswith("a gap")]
    warnings += height_warnings(layers, result.options)
    segs = [p.segments() for l in layers for p in l.polylines] + [result.base.segments]
    cov, cov99, at = coverage(V, F, np.concatenate(segs))
    if cov > result.options.max_height / 2:
        warnings.append(f"a gap: the printed surface at ({at[0]:.1f}, {at[1]:.1f}, {at[2]:.1f}) mm is {cov:.3g} mm "
                        f"from the nearest path (more than half --max-height, {result.options.max_height / 2:g} mm)")
    # the segmentation: the result's faces that lie on the printed faces
    rv, rf = result.vertices, result.faces
    keep = _on(rv[rf].mean(axis=1), V, F, tol)
    sv, sf = _compact(rv, rf[keep]) if keep.any() else (rv, rf)
    used = np.unique(rf[keep]) if keep.any() else np.arange(len(rv))
    notes = result.notes + [f"clipped to the {surface.name.replace('_', ' ')} ({int(surface.printed.sum())} of "
                            f"{len(surface.faces)} faces): {len(layers)} of {len(result.layers)} layers print there"]
    return dataclasses.replace(result, layers=layers, vertices=sv, faces=sf,
                               face_part=result.face_part[keep] if keep.any() else result.face_part,
                               field=np.asarray(result.field)[used], coverage_mm=cov, coverage_p99_mm=cov99,
                               coverage_at=at, warnings=warnings, notes=notes)


def slice_surface(surface: PathSurface, options: PathsOptions,
                  progress: Callable[[str], None] | None = None) -> PathsResult:
    """``slice_paths`` on one surface; for the skeleton's top, clipped to the band."""
    t = time.perf_counter()
    result = slice_paths(surface.vertices, surface.faces, options, progress)
    if surface.printed is not None:
        result = clip_to_printed(result, surface)
        result.seconds["clip"] = time.perf_counter() - t - result.seconds.get("total", 0.0)
        result.seconds["total"] = time.perf_counter() - t
    return result


def slice_decomposition(dec, which: str, options: PathsOptions,
                        progress: Callable[[str], None] | None = None) -> list[tuple[PathSurface, PathsResult]]:
    """Paths on a decomposition's ``which`` surface (``SURFACES``): one (surface, result) per
    shell for ``shells``, one pair otherwise. A shell that cannot be sliced (too small for a
    layer, say) raises ParameterError naming it."""
    options.check()
    if which == "shells" and options.targets:
        raise ParameterError("--targets with --surface shells: each shell is sliced on its own and a targets file "
                             "names points of one surface; leave --targets out (each shell's targets are suggested) "
                             "or slice one surface (--surface input)")
    out = []
    for s in surfaces(dec, which):
        say = None if progress is None else (lambda m, name=s.name: progress(f"{name}: {m}"))
        try:
            out.append((s, slice_surface(s, options, say)))
        except ParameterError as exc:
            if which != "shells":
                raise
            raise ParameterError(f"{s.name} (cell {s.cell}): {exc}") from None
    return out


def summary(pairs: list[tuple[PathSurface, PathsResult]], which: str) -> dict:
    """A short JSON-ready report over several sliced surfaces (one row each)."""
    rows = []
    for s, r in pairs:
        rep = r.report()
        rows.append({"name": s.name, "kind": s.kind, "cell": s.cell, "layers": rep["layers"], "parts": rep["parts"],
                     "path_length_mm": rep["path_length_mm"], "layer_height_mm": rep["layer_height_mm"],
                     "spread": rep["spread"], "coverage_mm": rep["coverage_mm"]["max"],
                     "warnings": len(rep["warnings"]), "seconds": rep["seconds"].get("total")})
    return {"surface": which, "surfaces": rows, "layers": int(sum(r["layers"] for r in rows)),
            "path_length_mm": round(float(sum(r["path_length_mm"] for r in rows)), 3),
            "warnings": int(sum(r["warnings"] for r in rows))}


def write_surfaces(pairs: list[tuple[PathSurface, PathsResult]], which: str, folder: str | os.PathLike,
                   png: bool = False) -> dict:
    """Write the paths of each surface: with one surface, its files in ``folder`` (report.json
    gains ``surface``); with several (shells), one folder each (``folder/shell_003/``) and a
    summary ``folder/report.json``. Returns the summary (with ``files``)."""
    from .files import write_all

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    rep = summary(pairs, which)
    if len(pairs) == 1 and which != "shells":
        s, r = pairs[0]
        files = write_all(r, out, png=png)
        full = r.report()
        full["surface"] = {"kind": s.kind, "name": s.name, "printed_faces": None if s.printed is None
                           else int(s.printed.sum()), "faces": int(len(s.faces))}
        full["files"] = files
        write_text(out / "report.json", json.dumps(full, indent=1))
        rep["files"] = files
        return rep
    rep["files"] = {}
    for s, r in pairs:
        files = write_all(r, out / s.name, png=png)
        rep["files"][s.name] = files
        for row in rep["surfaces"]:
            if row["name"] == s.name:
                row["folder"] = str(out / s.name)
    rep["files"]["report"] = str(out / "report.json")
    write_text(out / "report.json", json.dumps(rep, indent=1))
    return rep
