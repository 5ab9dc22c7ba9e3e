"""``tessera paths``: nonplanar print paths for single-shell printing (see docs/paths.md).

The CLI adds ``-v``/``-q``; this module adds the rest (``add_arguments``) and runs it (``run``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path
from typing import Callable

from ..errors import ParameterError
from .sources import SURFACES
from .unions import UNIONS

log = logging.getLogger("tessera")

#: warnings logged; report.json has them all
LOGGED_WARNINGS = 8


def add_arguments(parser: argparse.ArgumentParser,
                  decomposition_options: Callable[[argparse.ArgumentParser], None] | None = None) -> None:
    """The options of ``tessera paths MESH ... -o DIR``.

    ``decomposition_options``: adds the tessellation and decomposition options (``--cells``,
    ``--border``, ..., and ``--units``, ``--size``, ``--repair``) for ``--surface shells`` and
    ``skeleton-top``; without it, only ``--units``, ``--size`` and ``--repair`` are added here."""
    parser.add_argument("mesh", help="input mesh (OBJ, STL, PLY, OFF, 3MF), or 'default' for the built-in model")
    parser.add_argument("--surface", choices=SURFACES, default="input",
                        help="what to print: input (the mesh, default), shells (each shell's outer face of a "
                             "decomposition, one folder each; --base auto starts at its rim), skeleton-top (the "
                             "skeleton's top surface as a single-wall lattice); shells and skeleton-top decompose "
                             "the mesh first (--cells ...)")
    parser.add_argument("--base", default="auto",
                        help="where the paths start: auto (the lowest boundary loop; on a closed mesh the "
                             "vertices near z-min), zmin, or a JSON file of points/polylines (mm) or vertex ids")
    parser.add_argument("--targets",
                        help="JSON file of upper targets (points or polylines in mm, or vertex ids); default: "
                             "suggested near the maxima of the distance from the base")
    parser.add_argument("--layer-height", type=float, default=1.4, help="mean layer height, mm (default 1.4)")
    parser.add_argument("--min-height", type=float, default=0.6, help="smallest layer height without a warning, mm (default 0.6)")
    parser.add_argument("--max-height", type=float, default=2.0, help="largest layer height without a warning, mm (default 2.0)")
    parser.add_argument("--union", choices=tuple(UNIONS), default="min",
                        help="how the distances of several upper sources combine (default min)")
    parser.add_argument("--radius", type=float,
                        help="blend radius of the smooth, chamfer and stairs unions, mm (default: a fifth of the "
                             "largest mean distance of a source from the base)")
    parser.add_argument("--partition-saddles", action="store_true",
                        help="cut the surface at the isolines through saddles into parts printed one after the "
                             "other, each with its own evenly spaced layers (no gaps at saddles)")
    if decomposition_options is not None:
        decomposition_options(parser)
    else:
        parser.add_argument("--units", default="mm", help="units of the input file: mm, cm, m or in (default mm)")
        parser.add_argument("--size", type=float, help="scale the model so its largest extent is this many mm")
        parser.add_argument("--repair", choices=("auto", "off"), default="auto",
                            help="repair non-manifold meshes on intake (default auto)")
    parser.add_argument("-o", "--output", required=True, help="output folder")
    parser.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    parser.add_argument("--png", action="store_true", help="also render DIR/paths.png (paths coloured by layer height)")


def _check_output(folder: str) -> None:
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"-o {folder}: exists and is not a folder; give a folder for the output files")
    parent = out if out.exists() else out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise ParameterError(f"-o {folder}: cannot write there ({parent} is not writable); choose another folder")


def _log_warnings(warnings: list[str], prefix: str = "") -> None:
    for w in warnings[:LOGGED_WARNINGS]:
        log.warning("paths: %s%s", prefix, w)
    if len(warnings) > LOGGED_WARNINGS:
        log.warning("paths: %s... and %d more warnings (report.json lists them all)", prefix,
                    len(warnings) - LOGGED_WARNINGS)


def run_on_decomposition(args: argparse.Namespace, options, dec) -> int:
    """``--surface shells|skeleton-top|input`` on a decomposition ``dec`` (already made)."""
    from .sources import slice_decomposition, write_surfaces

    quiet = getattr(args, "quiet", False)
    pairs = slice_decomposition(dec, args.surface, options,
                                progress=None if quiet else (lambda m: log.info("paths: %s", m)))
    for s, r in pairs:
        _log_warnings(r.warnings, f"{s.name}: " if len(pairs) > 1 else "")
    report = write_surfaces(pairs, args.surface, args.output, png=args.png)
    if args.json:
        if len(pairs) == 1 and args.surface != "shells":
            full = pairs[0][1].report()
            full["surface"] = args.surface
            full["files"] = report["files"]
            report = full
        print(json.dumps(report))
    return 0


def run(args: argparse.Namespace, decompose: Callable[[argparse.Namespace], object] | None = None) -> int:
    """Run ``tessera paths`` with parsed arguments; returns the exit status (0).

    ``decompose(args) -> core.decomposition.decompose.Decomposition``: how the command line
    tessellates and decomposes (the CLI passes its own), needed for ``--surface shells`` and
    ``skeleton-top``."""
    from ..mesh.intake import open_model
    from .files import write_all
    from .slicer import PathsOptions, slice_paths

    options = PathsOptions(base=args.base, targets=args.targets, layer_height=args.layer_height,
                           min_height=args.min_height, max_height=args.max_height, union=args.union,
                           radius=args.radius, partition_saddles=args.partition_saddles)
    options.check()
    if args.base not in ("auto", "zmin") and not Path(args.base).is_file():
        raise ParameterError(f"--base {args.base}: neither auto, zmin nor an existing file; give one of them")
    _check_output(args.output)
    surface = getattr(args, "surface", "input")
    if surface != "input":
        if decompose is None:
            raise ParameterError(f"--surface {surface} needs a decomposition of the mesh, and this caller gave no way "
                                 "to make one; run it as 'tessera paths MESH --surface ... --cells N'")
        return run_on_decomposition(args, options, decompose(args))
    mesh = open_model(args.mesh, args.units, args.size, args.repair)
    for w in mesh.report.warnings:
        log.info("mesh: %s", w)
    quiet = getattr(args, "quiet", False)
    result = slice_paths(mesh.vertices, mesh.faces, options, progress=None if quiet else (lambda m: log.info("paths: %s", m)))
    _log_warnings(result.warnings)
    files = write_all(result, args.output, png=args.png)
    if args.json:
        report = result.report()
        report["mesh_report"] = mesh.report.to_dict()
        report["files"] = files
        print(json.dumps(report))
    return 0
