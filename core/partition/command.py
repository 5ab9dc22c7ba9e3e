"""``tessera partition MESH ...``: the options and the run (the CLI wires ``add_arguments`` and
``run`` into its sub-command)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from ..errors import TesseraError

log = logging.getLogger("tessera.partition")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The partition command's options (-v/-q come from the CLI)."""
    parser.add_argument("mesh", help="OBJ, STL, PLY, OFF or 3MF in mm (see --units), or 'default'")
    parser.add_argument("--overhang", type=float, default=45.0,
                        help="smallest angle (degrees) between a downward surface and the build plate that "
                             "prints without support (default 45)")
    parser.add_argument("--build-volume", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="printer build volume in mm; every part is made to fit it (default: no limit)")
    parser.add_argument("--runs", type=int, default=200, help="Monte Carlo runs of the skeleton decomposition (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--connector", default="none",
                        help="connector across each cut: pin, snap, bolt:M3, ... or none (default none)")
    parser.add_argument("--units", default="mm", help="units of the input file: mm, cm, m or in (default mm)")
    parser.add_argument("--size", type=float, help="scale the model so its largest extent is this many mm")
    parser.add_argument("--repair", choices=("auto", "off"), default="auto",
                        help="repair non-manifold edges and vertices on intake (default auto)")
    parser.add_argument("-o", "--output", required=True, help="output folder (parts/, report.json, skeleton.obj)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    parser.add_argument("--png", action="store_true", help="also write DIR/preview.png")


def run(args) -> int:
    """Partition, write DIR, print a summary (or the JSON report). Returns 0."""
    import os

    from .files import write_partition
    from .params import PartitionParams
    from .partition import partition

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise TesseraError(f"{out}: is a file; -o takes a folder for the parts and the report")
    parent = out if out.exists() else out.parent if str(out.parent) else Path(".")
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise TesseraError(f"{parent}: cannot write here; give -o a folder you can write to")
    params = PartitionParams(overhang=args.overhang,
                             build_volume=tuple(args.build_volume) if args.build_volume else None,
                             runs=args.runs, seed=args.seed, connector=args.connector)
    from ..mesh.intake import open_model

    mesh = open_model(args.mesh, getattr(args, "units", "mm"), getattr(args, "size", None),
                      getattr(args, "repair", "auto"))
    for w in mesh.report.warnings:
        log.info("mesh: %s", w)
    quiet = bool(getattr(args, "quiet", False))
    say = (lambda m: None) if quiet else (lambda m: print(m, file=sys.stderr))
    P = partition(mesh.vertices, mesh.faces, params, log=say)
    rep = write_partition(P, out, png=bool(args.png))
    if args.json:
        print(json.dumps(rep, indent=1))
    elif not quiet:
        t = rep["totals"]
        print(f"{t['parts']} parts ({t['support_free_parts']} support-free), {t['cuts']} cuts, seams "
              f"{t['seam_length_mm']:.1f} mm, {t['seconds']['total']:.1f} s -> {out}")
    return 0
