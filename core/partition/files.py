"""A partition on disk: DIR/parts/part_KK.stl (each placed in its print orientation on z = 0),
DIR/report.json, DIR/skeleton.obj (the skeleton as a polyline, one group per subgraph) and
DIR/preview.png (the parts in colour, the skeleton's subgraphs). Every file is written atomically."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..output.colors import palette
from ..output.export import write_stl
from .partition import Partition


def report(P: Partition) -> dict:
    """JSON-ready report: per part orientation, support area and share, volume, box; cuts;
    totals; the search's best count after each run, learned and plain random."""
    parts = []
    for p in P.parts:
        pl = p.placement
        parts.append({
            "name": f"part_{p.id:02d}", "subgraph": int(p.subgraph),
            "print_direction": np.round(p.direction, 5).tolist(),
            "transform": np.round(pl.transform, 6).tolist() if pl else None,
            "support_area_mm2": round(p.support_area, 3), "support_share": round(p.support_share, 6),
            "support_free": bool(p.support_area <= P.params.tolerance * p.area),
            "area_mm2": round(p.area, 2), "volume_mm3": round(p.volume, 3),
            "bbox_mm": np.round(pl.size, 3).tolist() if pl else None, "fits_build_volume": bool(pl.fits) if pl else None,
            "seam_mm": round(p.seam, 3), "faces": int(len(p.faces)), "note": p.note,
        })
    cuts = [{"point": np.round(c.point, 4).tolist(), "normal": np.round(c.normal, 5).tolist(),
             "perimeter_mm": round(c.perimeter, 3), "parent": f"part_{c.parent:02d}", "child": f"part_{c.child:02d}",
             "kind": c.kind, "crosses_other_subgraph": bool(c.crosses), "connector": c.connector} for c in P.cuts]
    dec = P.decomposition
    vol = sum(p.volume for p in P.parts)
    return {
        "parameters": {"overhang_deg": P.params.overhang, "build_volume_mm": P.params.build_volume,
                       "runs": P.params.runs, "seed": P.params.seed, "connector": P.params.connector,
                       "tolerance": P.params.tolerance},
        "parts": parts,
        "cuts": cuts,
        "totals": {
            "parts": len(P.parts), "cuts": len(P.cuts), "seam_length_mm": round(P.seam_length, 3),
            "support_free_parts": sum(x["support_free"] for x in parts),
            "support_area_mm2": round(sum(p.support_area for p in P.parts), 3),
            "model_volume_mm3": round(P.model_volume, 3), "parts_volume_mm3": round(vol, 3),
            "volume_difference": round((vol - P.model_volume) / P.model_volume, 8) if P.model_volume else 0.0,
            "runs": P.params.runs, "seconds": P.seconds, "holes_closed": P.holes_closed,
        },
        "single_orientation": {"print_direction": np.round(P.single_direction, 5).tolist(),
                               "support_area_mm2": round(P.single_support_area, 3),
                               "support_share": round(P.single_support_area / P.model_area, 6) if P.model_area else 0.0},
        "skeleton": {"nodes": P.skeleton.n_nodes, "arcs": int(len(P.skeleton.edges)), "loops": P.skeleton.loops(),
                     **P.skeleton.info},
        "search": {"subgraphs": dec.count, "seam_estimate_mm": round(dec.seam_estimate, 3),
                   "best_count_learned": dec.history[-1] if dec.history else None,
                   "best_count_random": dec.random_history[-1] if dec.random_history else None,
                   "history_learned": dec.history, "history_random": dec.random_history,
                   "seconds": dec.seconds},
    }


def write_skeleton_obj(P: Partition, path: Path) -> Path:
    """The skeleton as an OBJ polyline: 'v' per node, 'l' per arc, a group per subgraph."""
    s = P.skeleton
    lines = ["# tessera curve skeleton: nodes (mm) and arcs, grouped by support-free subgraph"]
    lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in s.nodes]
    used = np.zeros(len(s.edges), dtype=bool)
    for i, g in enumerate(P.decomposition.subgraphs):
        lines.append(f"g subgraph_{i:02d}")
        for e in g.edges:
            a, b = s.edges[e]
            lines.append(f"l {a + 1} {b + 1}")
            used[e] = True
    if (~used).any():
        lines.append("g unassigned")
        lines += [f"l {a + 1} {b + 1}" for a, b in s.edges[~used]]
    return write_text(path, "\n".join(lines) + "\n")


def _tubes(P: Partition) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thin square prisms along the skeleton's arcs, coloured by subgraph (for the preview)."""
    s = P.skeleton
    cols = palette(max(P.decomposition.count, 1))
    V, F, C = [], [], []
    r = 0.006 * float(np.linalg.norm(np.ptp(s.nodes, axis=0)) + 1e-9) + 0.1
    for i, g in enumerate(P.decomposition.subgraphs):
        for e in g.edges:
            a, b = s.nodes[s.edges[e]]
            d = b - a
            L = np.linalg.norm(d)
            if L < 1e-9:
                continue
            d /= L
            u = np.cross(d, [1.0, 0, 0] if abs(d[0]) < 0.9 else [0, 1.0, 0])
            u /= np.linalg.norm(u)
            w = np.cross(d, u)
            ring = np.array([u + w, -u + w, -u - w, u - w]) * r
            base = sum(len(x) for x in V)
            V.append(np.vstack([a + ring, b + ring]))
            q = [(0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7), (0, 3, 2, 1), (4, 5, 6, 7)]
            F.append(np.array([[base + x[0], base + x[1], base + x[2]] for x in q] + [[base + x[0], base + x[2], base + x[3]] for x in q]))
            C.append(np.tile(cols[i % len(cols)][:3], (12, 1)))
    if not V:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3))
    return np.vstack(V), np.vstack(F), np.vstack(C).astype(np.float64)


def render_preview(P: Partition, path: Path) -> Path:
    """Four tiles: the parts in colour (front, iso) and the skeleton's subgraphs (front, iso)."""
    from PIL import Image, ImageDraw

    from ..atomic import atomic_write
    from ..output.render import render_to_array

    cols = palette(max(len(P.parts), 1))
    V, F, C, off = [], [], [], 0
    for p in P.parts:
        V.append(p.vertices)
        F.append(p.faces + off)
        off += len(p.vertices)
        C.append(np.tile(np.asarray(cols[p.id % len(cols)][:3], dtype=np.float64), (len(p.faces), 1)))
    V, F, C = np.vstack(V), np.vstack(F), np.vstack(C)
    tv, tf, tc = _tubes(P)
    size = 400
    tiles = [render_to_array(V, F, view=view, size=size, face_colors=C) for view in ("front", "iso")]
    if len(tf):
        tiles += [render_to_array(tv, tf, view=view, size=size, face_colors=tc) for view in ("front", "iso")]
    sheet = Image.new("RGB", (2 * size, size * ((len(tiles) + 1) // 2)), (255, 255, 255))
    for k, t in enumerate(tiles):
        sheet.paste(Image.fromarray(t), ((k % 2) * size, (k // 2) * size))
    draw = ImageDraw.Draw(sheet)
    draw.text((6, 6), f"{len(P.parts)} parts, seams {P.seam_length:.0f} mm", fill=(40, 40, 40))
    if len(tf):
        draw.text((6, size + 6), f"skeleton: {P.decomposition.count} subgraphs", fill=(40, 40, 40))
    with atomic_write(path, "wb") as fh:
        sheet.save(fh, format="PNG")
    return Path(path)


def write_partition(P: Partition, folder: str | Path, png: bool = False) -> dict:
    """Write everything; returns the report with the files' paths."""
    out = Path(folder)
    rep = report(P)
    from ..geometry.part import Part, stl_safe

    for entry, p in zip(rep["parts"], P.parts):
        placed = p.placement.apply(p.vertices) if p.placement else p.vertices
        safe = stl_safe(Part(entry["name"], placed, p.faces, -1, p.volume))   # closed as its STL reads back
        entry["file"] = str(write_stl(out / "parts" / f"{entry['name']}.stl", safe.vertices, safe.faces, entry["name"]))
    rep["loose_files"] = [str(write_stl(out / "parts" / f"{name}.stl", v, f, name)) for name, v, f in P.loose]
    rep["skeleton_file"] = str(write_skeleton_obj(P, out / "skeleton.obj"))
    if png:
        rep["preview"] = str(render_preview(P, out / "preview.png"))
    write_text(out / "report.json", json.dumps(rep, indent=1))
    rep["report"] = str(out / "report.json")
    return rep
