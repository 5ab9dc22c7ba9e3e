"""A fabrication on disk: DIR/parts/*.stl, DIR/builds/build_K.3mf, DIR/parts.csv, DIR/parts.json,
DIR/assembly.md, DIR/cuts.json, DIR/report.json and previews. Every file is written atomically."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..fabrication.cuts import write_cuts
from .export import write_build_3mf, write_stl
from ..fabrication.fabricate import Fabrication, label_numbers
from ..fabrication.labels import bin_of

KIND_COLORS = {"shell": (90, 150, 210), "junction": (190, 190, 196)}


def part_rows(fab: Fabrication) -> list[dict]:
    """One row per part: name, label, kind, volume (mm^3), bounding box size (mm), neighbours,
    bin (shells by number; a junction goes in the bin of its largest shell), build."""
    rows = []
    for i, (part, label, kind) in enumerate(zip(fab.parts, fab.labels, fab.kinds)):
        size = np.ptp(part.vertices, axis=0)
        top = max(label_numbers(label))
        rows.append({"name": part.name, "label": label, "kind": kind, "cell": part.cell,
                     "volume_mm3": round(float(part.volume), 3), "bbox_mm": [round(float(s), 2) for s in size],
                     "neighbours": fab.neighbours[i], "bin": bin_of(top), "build": int(fab.packing.build_of[i]) + 1,
                     "file": f"parts/{part.name}.stl"})
    return rows


def assembly_order(fab: Fabrication) -> list[str]:
    """Labels in assembly order: shells by number, each followed by the junctions whose largest
    neighbouring shell it is (so a junction comes once all its shells are in)."""
    rows = part_rows(fab)
    shells = sorted((r for r in rows if r["kind"] == "shell"), key=lambda r: int(r["label"]))
    junctions = [r for r in rows if r["kind"] == "junction"]
    order = []
    for s in shells:
        order.append(s["label"])
        n = int(s["label"])
        for j in junctions:
            if max(label_numbers(j["label"])) == n:
                order.append(j["label"])
    return order


MIN_SNAPS = 2  # a shell held by fewer snaps than this can tilt out of its opening


def shell_snap_report(fab: Fabrication) -> dict | None:
    """The snaps holding the shells of a skeleton without steps (None where it has steps): their
    sizes, how many were built, and the shells (by label) with fewer than asked for, and why."""
    if fab.decomposition.params.n_steps:
        return None
    from ..decomposition.shell_snaps import SNAPS_PER_SHELL, dimensions

    dec = fab.decomposition
    label_of = {p.cell: lab for p, lab, kind in zip(fab.parts, fab.labels, fab.kinds) if kind == "shell"}
    junctions = [lab for lab, kind in zip(fab.labels, fab.kinds) if kind == "junction"]
    return {"per_shell": SNAPS_PER_SHELL, "built": len(fab.shell_snaps),
            "dimensions_mm": {k: v for k, v in dimensions(dec.params.shell, 0.0, dec.params.clearance).items()
                              if k not in ("gap", "reach")},   # each snap's own: its gap_mm, + undercut
            "short": {label_of[c]: why for c, why in sorted(fab.shell_snap_notes.items())},
            "snaps": [{"shell": label_of[s.cell], "junction": junctions[s.piece],
                       "gap_mm": round(s.gap, 3), "origin_mm": [round(float(x), 3) for x in s.frame[:3, 3]],
                       "along_rim": [round(float(x), 4) for x in s.frame[:3, 0]]} for s in fab.shell_snaps]}


def fabrication_warnings(fab: Fabrication) -> list[str]:
    """What a user must know before printing these parts: shells that too few snaps hold (where
    the skeleton has no steps)."""
    if fab.decomposition.params.n_steps:
        return []
    count: dict[int, int] = {}
    for snap in fab.shell_snaps:
        count[snap.cell] = count.get(snap.cell, 0) + 1
    loose = [lab for p, lab, kind in zip(fab.parts, fab.labels, fab.kinds)
             if kind == "shell" and count.get(p.cell, 0) < MIN_SNAPS]
    if not loose:
        return []
    return [f"{len(loose)} shell(s) held by fewer than {MIN_SNAPS} snaps ({', '.join(loose[:12])}"
            f"{', ...' if len(loose) > 12 else ''}): glue them in; report.json's shell_snaps says why"]


def fabrication_report(fab: Fabrication, builds: list[dict] | None = None) -> dict:
    """The report of a fabrication (JSON-ready): parameters, counts, every cut and its connector
    outcome, label notes, assembly wavefronts, builds (``builds``: their entries with files, else
    made here without), timings, the decomposition's report without its part list."""
    if builds is None:
        builds = [{"parts": len(b.placements), "density": round(b.density, 4),
                   "packed_density": round(b.packed_density, 4), "height_mm": round(b.height, 2)}
                  for b in fab.packing.builds]
    return {
        "parameters": {"build_volume": list(fab.params.build_volume), "cuts": fab.params.cuts,
                       "connector": fab.params.connector, "spacing": fab.params.spacing, "labels": fab.params.labels},
        "parts": len(fab.parts), "shells": fab.kinds.count("shell"), "junctions": fab.kinds.count("junction"),
        "cuts": [{"cells": list(c.plane.cells), "enabled": c.plane.enabled, "origin": list(c.plane.origin),
                  "parts": list(c.parts) if c.parts else None, "connector": c.connector} for c in fab.cuts],
        "connectors_joined": sum(1 for c in fab.cuts if c.connector == "joined"),
        "label_notes": fab.label_notes,
        "shell_snaps": shell_snap_report(fab),
        "warnings": fabrication_warnings(fab),
        "assembly_wavefront": fab.order_comparison,
        "builds": builds,
        "timings_s": fab.timings,
        "decomposition": {k: v for k, v in fab.decomposition.report().items() if k != "parts"},
    }


def write_fabrication(fab: Fabrication, folder: str | Path, png: bool = True) -> dict:
    """Write everything (see the module docstring); returns the report (also in report.json)."""
    out = Path(folder)
    for part in fab.parts:
        write_stl(out / "parts" / f"{part.name}.stl", part.vertices, part.faces, part.name)
    builds = []
    for k, build in enumerate(fab.packing.builds):
        path = write_build_3mf(out / "builds" / f"build_{k + 1}.3mf", fab.parts, fab.packing, k,
                               names=[p.name for p in fab.parts])
        builds.append({"file": str(path), "parts": len(build.placements), "density": round(build.density, 4),
                       "packed_density": round(build.packed_density, 4), "height_mm": round(build.height, 2)})
    rows = part_rows(fab)
    write_text(out / "parts.json", json.dumps(rows, indent=1))
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["label", "kind", "volume_mm3", "bbox_x_mm", "bbox_y_mm", "bbox_z_mm", "neighbours", "bin", "build", "file"])
    for r in rows:
        writer.writerow([r["label"], r["kind"], r["volume_mm3"], *r["bbox_mm"], " ".join(r["neighbours"]), r["bin"],
                         r["build"], r["file"]])
    write_text(out / "parts.csv", buf.getvalue())
    write_text(out / "assembly.md", _assembly_text(fab, rows))
    write_cuts(out / "cuts.json", [c.plane for c in fab.cuts])
    report = fabrication_report(fab, builds)
    if png:
        report["previews"] = [str(p) for p in _previews(fab, out)]
    write_text(out / "report.json", json.dumps(report, indent=1, default=float))
    return report


def _assembly_text(fab: Fabrication, rows: list[dict]) -> str:
    by_label = {r["label"]: r for r in rows}
    lines = ["# Assembly", "", "Parts in assembly order: each shell by its number, then the junctions that it",
             "completes. Numbers are debossed on the inner surfaces (see report.json for parts without).", "",
             "| step | part | kind | bin | build | neighbours |", "|---|---|---|---|---|---|"]
    for k, label in enumerate(assembly_order(fab), 1):
        r = by_label[label]
        lines.append(f"| {k} | {label} | {r['kind']} | {r['bin']} | {r['build']} | {' '.join(r['neighbours'])} |")
    bins: dict[str, list[str]] = {}
    for r in rows:
        bins.setdefault(r["bin"], []).append(r["label"])
    lines += ["", "## Bins", ""]
    for b in sorted(bins, key=lambda s: int(s.split("-")[0])):
        lines.append(f"- {b}: {', '.join(bins[b])}")
    return "\n".join(lines) + "\n"


def _previews(fab: Fabrication, out: Path) -> list[Path]:
    """parts.png (the assembled parts, shells blue, junctions grey) and one picture per build."""
    from ..fabrication.packing import apply_transform
    from .render import render_views

    paths = []
    verts, faces, colors, offset = [], [], [], 0
    for part, kind in zip(fab.parts, fab.kinds):
        verts.append(part.vertices)
        faces.append(part.faces + offset)
        offset += len(part.vertices)
        colors.append(np.tile(np.asarray(KIND_COLORS[kind], dtype=np.float64), (len(part.faces), 1)))
    paths.append(render_views(np.concatenate(verts), np.concatenate(faces), None, out / "parts.png",
                              title=f"{len(fab.parts)} parts", face_colors=np.concatenate(colors)))
    for k, build in enumerate(fab.packing.builds):
        verts, faces, colors, offset = [], [], [], 0
        for index, transform in build.placements:
            part = fab.parts[index]
            verts.append(apply_transform(part.vertices, transform))
            faces.append(part.faces + offset)
            offset += len(part.vertices)
            colors.append(np.tile(np.asarray(KIND_COLORS[fab.kinds[index]], dtype=np.float64), (len(part.faces), 1)))
        paths.append(render_views(np.concatenate(verts), np.concatenate(faces), None, out / f"build_{k + 1}.png",
                                  views=("iso", "top"), title=f"build {k + 1}: {len(build.placements)} parts, "
                                  f"density {100 * build.density:.1f}%", face_colors=np.concatenate(colors)))
    return paths
