"""End-to-end fabrication benchmark: the Stanford bunny scaled to 300 mm, about 90 voxel cells,
default decomposition, snap connectors, HP 5200 build volume, 3 mm spacing: seconds per stage and the
packing density. Goals: end-to-end <= 60 s on this CPU; density >= 30%.

    python -m bench.bench_fabricate [--size 300] [--cells 90] [--connector snap] [--write]
"""

from __future__ import annotations

import argparse
import datetime as dt
import sys
import tempfile
import time

import numpy as np

from bench.bench_decompose import _machine, bunny_context
from bench.bench_growth import wait_quiet
from bench.bench_packing import spacing_bound
from bench.common import replace_section
from core.decomposition.decompose import decompose
from core.output.fabfiles import write_fabrication
from core.fabrication.fabricate import FabricateParams, fabricate
from core.fields import get_backend
from core.decomposition.parts import DecomposeParams
from core.tessellation.tessellate import TessellationOptions, tessellate

SECTION = "## Fabrication (end to end)"
MOULD_SECTION = "## Fabrication, mould variant (end to end)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=float, default=300.0)
    ap.add_argument("--cells", type=int, default=90)
    ap.add_argument("--connector", default="snap")
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--mould", action="store_true", help="the mould variant (no steps; shells held by side snaps)")
    ap.add_argument("--bound-sample", type=int, default=0,
                    help="measure the spacing bound on this many parts of each kind (bench_packing.spacing_bound)")
    ap.add_argument("--write", action="store_true",
                    help=f"replace '{SECTION}' (with --mould: '{MOULD_SECTION}') in BENCHMARKS.md")
    args = ap.parse_args(argv)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    backend = get_backend(args.backend)
    ctx = bunny_context(args.size)
    ctx.problem  # noqa: B018 - operators built before timing
    wait_quiet(30, log)
    t0 = time.perf_counter()
    tess = tessellate(ctx, TessellationOptions(cells=args.cells, placement="voxel"), backend=backend)
    t1 = time.perf_counter()
    dec = decompose(tess, DecomposeParams(mould=args.mould), backend)
    t2 = time.perf_counter()
    fab = fabricate(dec, FabricateParams(connector=args.connector))
    t3 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        report = write_fabrication(fab, tmp, png=False)
    t4 = time.perf_counter()
    total = t4 - t0
    builds = report["builds"]
    best = max(b["packed_density"] for b in builds)
    section = MOULD_SECTION if args.mould else SECTION
    flags = (" --mould" if args.mould else "") + (f" --bound-sample {args.bound_sample}" if args.bound_sample else "")
    lines = [section, "",
             f"`python -m bench.bench_fabricate --size {args.size:g} --cells {args.cells} --connector {args.connector}"
             f"{flags}`, {dt.date.today()}, {_machine()}, backend {backend.name}.",
             f"Stanford bunny at {args.size:g} mm ({len(ctx.vertices)} growth vertices), {args.cells} voxel cells, "
             f"{'mould variant (no steps, ' + f'{dec.params.depth:.2f} mm deep)' if args.mould else 'default'} "
             "decomposition, HP 5200 volume (380 x 284 x 380 mm), 3 mm spacing.", "",
             "| stage | seconds |", "|---|---|",
             f"| tessellation | {t1 - t0:.1f} |", f"| decomposition | {t2 - t1:.1f} |"]
    lines += [f"| fabricate: {k} | {v:.1f} |" for k, v in fab.timings.items()]
    packed = ", ".join(f"{100 * b['packed_density']:.1f}%" for b in builds)
    whole = ", ".join(f"{100 * b['density']:.2f}%" for b in builds)
    lines += [f"| writing files | {t4 - t3:.1f} |", f"| **total** | **{total:.1f}** (goal <= 60 s: "
              f"{'met' if total <= 60 else 'NOT met'}) |", "",
              f"{report['shells']} shells, {report['junctions']} skeleton parts, {report['connectors_joined']} connectors "
              f"joined of {sum(c['enabled'] for c in report['cuts'])} cuts; {len(builds)} build(s); density of the parts "
              f"up to the build's height {packed} (goal >= 30%: "
              f"{'met' if best >= 0.30 else 'NOT met'}), of the whole volume "
              f"{whole}. Labels debossed: {len(fab.labels) - len(fab.label_notes)} of {len(fab.labels)} "
              f"({sum(k == 'shell' and lab not in fab.label_notes for lab, k in zip(fab.labels, fab.kinds))} of "
              f"{report['shells']} shells)."]
    if report["shell_snaps"] is not None:
        snaps = report["shell_snaps"]
        per_cell = np.bincount([s.cell for s in fab.shell_snaps], minlength=report["shells"])
        lines += ["", f"Shell snaps: {snaps['built']} of {snaps['per_shell'] * report['shells']} "
                  f"({', '.join(f'{np.sum(per_cell == k)} shells with {k}' for k in range(snaps['per_shell'] + 1))}); "
                  f"warnings: {report['warnings'] or 'none'}."]
    if args.bound_sample:
        volumes = np.array([p.volume for p in fab.parts])
        bound, ratio = spacing_bound([(p.vertices, p.faces) for p in fab.parts], [p.name for p in fab.parts],
                                     volumes, fab.params.spacing, args.bound_sample)
        kinds = ", ".join(f"{k}s {100 * r:.1f}%" for k, r in ratio.items())
        lines += ["", f"Bound for any packing of these parts at {fab.params.spacing:g} mm spacing in a deep build "
                  f"(bench_packing.spacing_bound, measured on {args.bound_sample} parts of each kind: {kinds}): "
                  f"{100 * bound:.1f}%."]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        replace_section(section, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
