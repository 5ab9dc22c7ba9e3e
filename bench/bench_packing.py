"""Packing benchmark: shells and three-armed junctions into HP 5200 build volumes.

The parts stand in for a decomposition of a model about 300 mm across: shells are caps of a
sphere of radius 150 mm, 1 mm thick, with convex polygonal outlines 30-50 mm across;
junctions are three arms (12-25 mm long) with the default two-step staircase profile
(4 / 7 / 10 mm wide, 1.4 + 1 + 1 mm deep) bent to the same sphere. Every part starts in a
random orientation. Reported: time of ``core.fabrication.packing.pack`` and, per build, parts, height,
density over the whole volume and over the height used; then ``check_packing``.

    python -m bench.bench_packing [--shells 90] [--junctions 120] [--write]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

from bench.bench_growth import Contention, wait_quiet
from bench.common import replace_section
from core.fabrication.packing import HP5200, mesh_volume, pack
from core.fabrication.packing_check import check_packing
from core.geometry.solids import slab

SECTION = "## Packing"
SPHERE = 150.0  # mm
GOAL_SECONDS = 30.0
GOAL_DENSITY = 0.30


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _polygon_radius(corners: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Distance from the origin to a star-shaped polygon (corners (k, 2), by angle) along phi."""
    ang = np.arctan2(corners[:, 1], corners[:, 0])
    order = np.argsort(ang)
    corners, ang = corners[order], ang[order]
    k = np.searchsorted(ang, np.arctan2(np.sin(phi), np.cos(phi))) % len(corners)
    a, b = corners[k - 1], corners[k]
    d = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    e = b - a
    # a + t e = s d  ->  s = cross(a, e) / cross(d, e)
    return (a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]) / (d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0])


def shell_part(rng: np.random.Generator, across: float, thickness: float = 1.0, radius: float = SPHERE):
    """A shell: a cap of a sphere (radius mm) inside a convex polygon about ``across`` mm wide,
    ``thickness`` mm thick. Returns (vertices (k, 3) mm, faces (f, 3))."""
    sides = int(rng.integers(5, 8))
    corner_angles = np.sort(rng.uniform(0, 2 * np.pi / sides, sides) * 0.5 + np.arange(sides) * 2 * np.pi / sides)
    corners = (across / 2) * rng.uniform(0.85, 1.0, sides)[:, None] * np.stack(
        [np.cos(corner_angles), np.sin(corner_angles)], axis=1)
    n_ang, n_rad = 72, max(4, int(across / 4))
    phi = np.arange(n_ang) * 2 * np.pi / n_ang
    rho = _polygon_radius(corners, phi)
    t = np.arange(1, n_rad + 1) / n_rad
    xy = np.concatenate([[[0.0, 0.0]], (t[:, None, None] * rho[None, :, None]
                                         * np.stack([np.cos(phi), np.sin(phi)], axis=1)[None]).reshape(-1, 2)])
    ring = lambda r, a: 1 + r * n_ang + (a % n_ang)  # noqa: E731
    a = np.arange(n_ang)
    faces = [np.stack([np.zeros(n_ang, int), ring(0, a), ring(0, a + 1)], axis=1)]
    for r in range(n_rad - 1):
        faces.append(np.stack([ring(r, a), ring(r + 1, a), ring(r + 1, a + 1)], axis=1))
        faces.append(np.stack([ring(r, a), ring(r + 1, a + 1), ring(r, a + 1)], axis=1))
    d = np.column_stack([xy, np.full(len(xy), radius)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    v, f = slab(radius * d, np.concatenate(faces), d, 0.0, thickness)
    return v @ _random_rotation(rng).T, f


def junction_part(rng: np.random.Generator, radius: float = SPHERE,
                  layers=((4.0, 0.0, 1.4), (7.0, 1.4, 2.4), (10.0, 2.4, 3.4))):
    """A three-armed skeleton junction: per layer (width, top depth, bottom depth) mm three arms
    12-25 mm long and a hub, unioned with manifold3d and bent onto a sphere (radius mm)."""
    import manifold3d as m3d

    angles = np.arange(3) * 2 * np.pi / 3 + rng.uniform(-0.35, 0.35, 3)
    lengths = rng.uniform(12.0, 25.0, 3)
    pieces = []
    for width, top, bottom in layers:
        h = bottom - top + 0.05  # layers overlap a little so that their union is one solid
        for ang, length in zip(angles, lengths):
            arm = m3d.Manifold.cube([length, width, h]).translate([0.0, -width / 2, -bottom])
            pieces.append(arm.rotate([0.0, 0.0, float(np.degrees(ang))]))
        pieces.append(m3d.Manifold.cylinder(h, width / 2, width / 2, 24).translate([0.0, 0.0, -bottom]))
    solid = m3d.Manifold.batch_boolean(pieces, m3d.OpType.Add).refine_to_length(2.0)

    def bend(p: np.ndarray) -> np.ndarray:
        d = np.column_stack([p[:, 0], p[:, 1], np.full(len(p), radius)])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return (radius + p[:, 2:3]) * d

    mesh = solid.warp_batch(bend).to_mesh()
    v = np.asarray(mesh.vert_properties[:, :3], dtype=np.float64)
    return v @ _random_rotation(rng).T, np.asarray(mesh.tri_verts, dtype=np.int64)


def bench_parts(shells: int = 90, junctions: int = 120, seed: int = 0):
    """(parts, names): ``shells`` shells 30-50 mm across and ``junctions`` junctions."""
    rng = np.random.default_rng(seed)
    parts = [shell_part(rng, float(rng.uniform(30.0, 50.0))) for _ in range(shells)]
    parts += [junction_part(rng) for _ in range(junctions)]
    names = [f"shell_{k + 1:03d}" for k in range(shells)] + [f"junction_{k + 1:03d}" for k in range(junctions)]
    return parts, names


def spacing_bound(parts, names, volumes: np.ndarray, spacing: float, sample: int) -> tuple[float, dict]:
    """An upper bound on the density any packing with this spacing can reach in a deep build:
    parts at least ``spacing`` apart keep disjoint (spacing / 2)-neighbourhoods, so the density
    is at most sum(volume) / sum(volume of the part grown by a ball of radius spacing / 2).
    The grown volume (manifold3d Minkowski sum with an inscribed polyhedral ball, so a little
    small: the bound stays a bound) is measured on ``sample`` parts of each kind and the ratio
    of each kind applied to all its parts. Returns (bound, {kind: ratio})."""
    import manifold3d as m3d

    from core.fabrication.packing import _manifold

    ball = m3d.Manifold.sphere(spacing / 2, 24)
    ratio, grown = {}, 0.0
    for kind in ("shell", "junction"):
        idx = [i for i, n in enumerate(names) if n.startswith(kind)]
        if not idx:
            continue
        pick = idx[:sample]
        dilated = sum(_manifold(*parts[i], names[i]).minkowski_sum(ball).volume() for i in pick)
        ratio[kind] = float(volumes[pick].sum() / dilated)
        grown += volumes[idx].sum() / ratio[kind]
    return float(volumes.sum() / grown), ratio


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bench_packing", description=__doc__.split("\n\n")[0])
    ap.add_argument("--shells", type=int, default=90)
    ap.add_argument("--junctions", type=int, default=120)
    ap.add_argument("--spacing", type=float, default=3.0)
    ap.add_argument("--cell", type=float, default=2.0)
    ap.add_argument("--rotations", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bound-sample", type=int, default=4,
                    help="parts of each kind whose spacing-ball dilation is measured for the density bound (0: skip)")
    ap.add_argument("--wait-quiet", type=float, default=30.0,
                    help="wait up to this many seconds for other processes to go idle before timing")
    ap.add_argument("--write", action="store_true", help="replace the Packing section of BENCHMARKS.md")
    args = ap.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    parts, names = bench_parts(args.shells, args.junctions, args.seed)
    gen_s = time.perf_counter() - t0
    volumes = np.array([mesh_volume(v, f) for v, f in parts])
    load = os.getloadavg()[0]
    wait_quiet(args.wait_quiet, log)
    cpu0 = time.process_time()
    with Contention() as busy:
        packing = pack(parts, HP5200, args.spacing, cell=args.cell, rotations=args.rotations, names=names)
    cpu = time.process_time() - cpu0
    log(f"packed {len(parts)} parts in {packing.seconds:.1f} s (CPU {cpu:.1f} s, others used "
        f"{100 * busy.share:.0f}% of the cores)")
    t1 = time.perf_counter()
    check = check_packing(parts, packing)
    check_s = time.perf_counter() - t1
    load_end = os.getloadavg()[0]

    # what packing bounding boxes could reach at best: parts' volume / their (box + spacing) volume
    box = sum(float(np.prod(np.asarray(trimesh.bounds.oriented_bounds(v)[1]) + args.spacing)) for v, _ in parts)
    box_bound = volumes.sum() / box
    x, y, z = HP5200
    rows = ["| build | parts | shells | junctions | height mm | density (whole volume) | density (up to height) |",
            "|---:|---:|---:|---:|---:|---:|---:|"]
    for b, build in enumerate(packing.builds):
        idx = [i for i, _ in build.placements]
        n_sh = sum(1 for i in idx if names[i].startswith("shell"))
        rows.append(f"| {b + 1} | {len(idx)} | {n_sh} | {len(idx) - n_sh} | {build.height:.1f} | "
                    f"{100 * build.density:.2f}% | {100 * build.packed_density:.1f}% |")
    best = max(b.packed_density for b in packing.builds)
    command = "python -m bench.bench_packing " + " ".join(argv if argv is not None else sys.argv[1:])
    shell_bound = 1.0 / (1.0 + args.spacing)
    bound_line = []
    if args.bound_sample > 0:
        t2 = time.perf_counter()
        bound, ratio = spacing_bound(parts, names, volumes, args.spacing, args.bound_sample)
        log(f"spacing bound {100 * bound:.1f}% in {time.perf_counter() - t2:.0f} s")
        kinds = ", ".join(f"{k}s {100 * r:.1f}%" for k, r in ratio.items())
        bound_line = [f"- Bound for any packing at {args.spacing:g} mm spacing in a deep build: parts' volume / their "
                      f"volume grown by a ball of radius {args.spacing / 2:g} mm (these neighbourhoods cannot overlap), "
                      f"measured on {args.bound_sample} parts of each kind ({kinds}): {100 * bound:.1f}%"]
    text = "\n".join([
        SECTION, "",
        f"Command: `{command.strip()}`  ",
        f"Date: {dt.datetime.now(dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}  ",
        f"Machine: {cpu_name()}, {os.cpu_count()} cores; {platform.platform()}; Python {platform.python_version()}, "
        f"numpy {np.__version__}  ",
        f"Load average (1 min) at start / end: {load:.2f} / {load_end:.2f}",
        "",
        f"{args.shells} shells (caps of a {SPHERE:g} mm sphere, 1 mm thick, 30-50 mm across, polygonal) and "
        f"{args.junctions} three-armed junctions (arms 12-25 mm, staircase 4 / 7 / 10 mm wide, 3.4 mm deep, bent "
        f"to the same sphere), random orientations; {len(parts)} parts, {volumes.sum() / 1000:.0f} cm^3 in all. "
        f"Build volume {x:g} x {y:g} x {z:g} mm (HP 5200), spacing {args.spacing:g} mm, cell {args.cell:g} mm, "
        f"{args.rotations} turns per side. Time = wall time of `pack()` (laying flat, rasterising, searching, "
        f"placing; generating the parts took {gen_s:.1f} s, not counted), with its CPU time and the share of the "
        f"cores other processes used meanwhile. Density (whole volume) = parts' volume / (x * y * z); density (up "
        f"to height) = parts' volume / (x * y * highest point), the density of a build filled to that height.",
        "",
        *rows,
        "",
        f"- Time: {packing.seconds:.1f} s wall, {cpu:.1f} s CPU, others used {100 * busy.share:.0f}% of the cores "
        f"(goal < {GOAL_SECONDS:g} s: {'met' if packing.seconds < GOAL_SECONDS else 'NOT met'})",
        f"- Density up to the height used, best build: {100 * best:.1f}% (goal >= {100 * GOAL_DENSITY:.0f}%: "
        f"{'met' if best >= GOAL_DENSITY else 'NOT met'})",
        f"- Bound for packing boxes: parts' volume / sum of (oriented box + spacing) volumes = {100 * box_bound:.1f}%",
        f"- Bound for 1 mm shells at {args.spacing:g} mm spacing (each shell keeps a slab of 1 + spacing): "
        f"{100 * shell_bound:.0f}%",
        *bound_line,
        "- These parts are nearly flat (shells 2-3 mm high, junctions about 5 mm), so the parts lie in a few layers; "
        "each layer pays the spacing once more, which bounds the density more than the parts' shapes do.",
        f"- check_packing ({check_s:.1f} s, {check.pairs} near pairs): smallest gap {check.min_gap:.3f} mm "
        f"(spacing {args.spacing:g}), largest overlap {check.max_overlap:.2g} mm^3, farthest outside "
        f"{check.max_outside:.2g} mm: {'ok' if check.ok else 'FAILED'}",
        ""])
    print(text)
    if args.write:
        replace_section(SECTION, text)
    return 0 if check.ok else 1


if __name__ == "__main__":
    sys.exit(main())
