"""A ``PathsResult`` on disk (every file written atomically, mm, mm/s):

- ``paths.json``: layers -> polylines -> points (position, up vector, layer height, speed);
- ``paths.csv``: one row per point (layer, part, polyline, point, x, y, z, up, height, speed);
- ``paths.obj``: the polylines as OBJ lines (a closed one repeats its first vertex);
- ``segmentation.ply``: the surface (cut at the saddles) with a per-vertex ``part`` and ``field``
  and colours per part;
- ``report.json``: ``PathsResult.report()``;
- ``paths.png`` (on request): the paths from four sides, coloured by layer height.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..atomic import atomic_write, write_text
from ..output.colors import palette
from ..output.ply import write_ply
from ..output.render import BACKGROUND, camera_basis
from .slicer import PathsResult


def _rows(result: PathsResult):
    """(layer, part, polyline, point, position (3,), up (3,), height, speed) for every point."""
    for k, layer in enumerate(result.layers):
        for j, (pl, d) in enumerate(zip(layer.polylines, layer.data)):
            for i in range(len(pl.points)):
                yield k, layer.part, j, i, pl.points[i], d.up[i], float(d.height[i]), float(d.speed[i])


def paths_json(result: PathsResult) -> dict:
    """The paths as a JSON-ready dict (positions in mm, speed mm/s)."""
    layers = []
    for k, layer in enumerate(result.layers):
        polys = []
        for pl, d in zip(layer.polylines, layer.data):
            pts = [{"position": [round(float(x), 4) for x in p], "up": [round(float(x), 5) for x in up],
                    "layer_height": round(float(h), 4), "speed": round(float(v), 3)}
                   for p, up, h, v in zip(pl.points, d.up, d.height, d.speed)]
            polys.append({"closed": pl.closed, "length_mm": round(pl.length, 3), "points": pts})
        layers.append({"layer": k, "part": layer.part, "level": round(layer.level, 6), "polylines": polys})
    return {"units": "mm", "speed_units": "mm/s", "layers": layers}


def write_paths_json(result: PathsResult, path: str | os.PathLike) -> Path:
    return write_text(path, json.dumps(paths_json(result)))


def write_csv(result: PathsResult, path: str | os.PathLike) -> Path:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["layer", "part", "polyline", "point", "x", "y", "z", "up_x", "up_y", "up_z", "layer_height", "speed"])
    for k, part, j, i, p, up, h, v in _rows(result):
        w.writerow([k, part, j, i, *(f"{x:.4f}" for x in p), *(f"{x:.5f}" for x in up), f"{h:.4f}", f"{v:.3f}"])
    return write_text(path, buf.getvalue())


def write_obj(result: PathsResult, path: str | os.PathLike) -> Path:
    """The polylines as OBJ ``l`` elements, one ``o layer_K_P`` group per polyline."""
    lines = ["# Tessera paths: polylines in mm"]
    base = 1
    for k, layer in enumerate(result.layers):
        for j, pl in enumerate(layer.polylines):
            lines.append(f"o layer_{k}_{j}")
            lines += [f"v {p[0]:.4f} {p[1]:.4f} {p[2]:.4f}" for p in pl.points]
            idx = list(range(base, base + len(pl.points)))
            if pl.closed:
                idx.append(base)
            lines.append("l " + " ".join(map(str, idx)))
            base += len(pl.points)
    return write_text(path, "\n".join(lines) + "\n")


def write_segmentation(result: PathsResult, path: str | os.PathLike) -> Path:
    """The (cut) surface with per-vertex ``part`` (int) and ``field`` (float) and colours."""
    V, F = result.vertices, result.faces
    part_v = np.zeros(len(V), dtype=np.int32)
    part_v[F.ravel()] = np.repeat(result.face_part, 3)
    colors = palette(max(int(part_v.max()) + 1, 1))[part_v % max(int(part_v.max()) + 1, 1)]
    return write_ply(path, V, F, colors.astype(np.uint8),
                     {"part": part_v, "field": np.asarray(result.field, dtype=np.float32)})


def height_colors(h: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(k, 3) uint8: blue (lo) through green to red (hi) for layer heights h (k,) mm."""
    t = np.clip((h - lo) / max(hi - lo, 1e-9), 0, 1)
    r = np.clip(2 * t - 0.5, 0, 1) * 255
    g = (1 - np.abs(2 * t - 1)) * 215 + 20
    b = np.clip(1.5 - 2 * t, 0, 1) * 255
    return np.stack([r, g, b], 1).astype(np.uint8)


def write_png(result: PathsResult, path: str | os.PathLike, size: int = 480) -> Path:
    """Four orthographic views of the paths (front, side, top, iso), each segment coloured by
    the layer height at its start, far segments drawn first; a legend with the range used
    (--min-height to --max-height)."""
    segs, heights = [], []
    for layer in result.layers:
        for pl, d in zip(layer.polylines, layer.data):
            s = pl.segments()
            segs.append(s)
            heights.append(d.height[: len(s)])
    S = np.concatenate(segs) if segs else np.zeros((0, 2, 3))
    H = np.concatenate(heights) if heights else np.zeros(0)
    lo, hi = result.options.min_height, result.options.max_height
    col = height_colors(H, lo, hi)
    band = 40
    sheet = Image.new("RGB", (2 * size, 2 * size + band), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for k, view in enumerate(("front", "side", "top", "iso")):
        tile = Image.new("RGB", (2 * size, 2 * size), BACKGROUND)
        td = ImageDraw.Draw(tile)
        if len(S):
            B = camera_basis(view)
            P = S.reshape(-1, 3) @ B.T
            xy = P[:, :2]
            lo_xy, hi_xy = xy.min(0), xy.max(0)
            scale = 0.9 * 2 * size / max(float((hi_xy - lo_xy).max()), 1e-9)
            centre = 0.5 * (lo_xy + hi_xy)
            pix = (xy - centre) * scale + size
            pix[:, 1] = 2 * size - pix[:, 1]
            pix = pix.reshape(-1, 2, 2)
            depth = P[:, 2].reshape(-1, 2).mean(1)
            for i in np.argsort(depth):
                td.line([tuple(pix[i, 0]), tuple(pix[i, 1])], fill=tuple(int(c) for c in col[i]), width=2)
        tile = tile.resize((size, size), Image.Resampling.LANCZOS)
        x, y = (k % 2) * size, band + (k // 2) * size
        sheet.paste(tile, (x, y))
        draw.text((x + 6, y + 4), view, fill=(120, 120, 120))
    # legend
    ramp = height_colors(np.linspace(lo, hi, 200), lo, hi)
    for i, c in enumerate(ramp):
        draw.line([(20 + i, 12), (20 + i, 28)], fill=tuple(int(v) for v in c))
    rep = result.report()
    lh = rep["layer_height_mm"] or {"min": 0, "mean": 0, "max": 0}
    draw.text((230, 8), f"layer height {lo:g} .. {hi:g} mm; {rep['layers']} layers, {rep['parts']} part(s), "
              f"heights {lh['min']:.2f} / {lh['mean']:.2f} / {lh['max']:.2f} mm", fill=(40, 40, 40))
    with atomic_write(path, "wb") as fh:
        os.fchmod(fh.fileno(), 0o644)
        sheet.save(fh, format="PNG")
    return Path(path)


def write_all(result: PathsResult, folder: str | os.PathLike, png: bool = False) -> dict[str, str]:
    """Write every file into ``folder``; returns name -> path."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    files = {"paths_json": write_paths_json(result, out / "paths.json"),
             "csv": write_csv(result, out / "paths.csv"),
             "obj": write_obj(result, out / "paths.obj"),
             "segmentation": write_segmentation(result, out / "segmentation.ply")}
    if png:
        files["png"] = write_png(result, out / "paths.png")
    report = result.report()
    report["files"] = {k: str(v) for k, v in files.items()} | {"report": str(out / "report.json")}
    write_text(out / "report.json", json.dumps(report, indent=1))
    return {k: str(v) for k, v in files.items()} | {"report": str(out / "report.json")}
