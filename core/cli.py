"""The ``tessera`` command line. Every user error becomes one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .errors import TesseraError
from .analysis.analyse import ELEMENT_SIZE, PREVIEW_ELEMENT_SIZE
from .fields import BACKENDS
from .partition import command as partition_command
from .paths import command as paths_command
from .tessellation.seeds import PLACEMENTS

log = logging.getLogger("tessera")


class _Progress:
    """Growth progress on stderr, at most once a second, after the first two seconds."""

    def __init__(self, enabled: bool, label: str = "growing") -> None:
        self.enabled, self.label = enabled, label
        self.t0 = self.last = time.perf_counter()

    def __call__(self, step: int, active: int, max_base: float) -> None:
        now = time.perf_counter()
        if self.enabled and now - self.t0 > 2.0 and now - self.last > 1.0:
            self.last = now
            print(f"tessera: {self.label}: step {step}, {now - self.t0:.0f} s", file=sys.stderr, flush=True)


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one 'tessera: error:' line (exit 2)."""

    def error(self, message: str):
        print(f"tessera: error: {self.prog}: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def _add_tessellation_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cells", type=int, default=50, help="number of cells (default 50)")
    p.add_argument("--placement", choices=PLACEMENTS, default="random", help="seed placement (default random)")
    p.add_argument("--lloyd-iters", type=int, default=5, help="Lloyd iterations for --placement lloyd (default 5)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--backend", choices=BACKENDS, default="auto", help="compute backend (default auto)")
    p.add_argument("--growth-mesh", choices=("auto", "uniform", "input"), default="auto",
                   help="where the fields grow: uniform (an isotropic remesh, results carried back to the mesh), "
                        "input (the mesh itself), auto (default: uniform where its triangles are uneven)")
    p.add_argument("--start", choices=("seeds", "voronoi"), default="seeds",
                   help="seeds (default): the fields grow from the seeds; voronoi: they start from a geodesic "
                        "Voronoi of the seeds and relax (a few steps instead of hundreds; other borders within "
                        "the growth's own error)")
    p.add_argument("--units", default="mm", help="units of the input file: mm, cm, m or in (default mm)")
    p.add_argument("--size", type=float, help="scale the model so its largest extent is this many mm")
    p.add_argument("--repair", choices=("auto", "off"), default="auto",
                   help="auto (default): repair non-manifold edges and vertices and drop tiny pieces, listed in the "
                        "report; off: refuse such meshes")


def _add_decompose_options(p: argparse.ArgumentParser) -> None:
    from .decomposition.parts import DecomposeParams

    d = DecomposeParams()
    p.add_argument("--border", type=float, default=d.border, help=f"skeleton width between shells, mm (default {d.border:g})")
    p.add_argument("--shell", type=float, default=d.shell, help=f"shell thickness, mm (default {d.shell:g})")
    p.add_argument("--steps", type=int, default=d.steps, help=f"steps under the top layer (default {d.steps})")
    p.add_argument("--rise", type=float, default=d.rise, help=f"thickness of each step, mm (default {d.rise:g})")
    p.add_argument("--inlay", type=float, default=d.inlay, help=f"how much further each step reaches, mm (default {d.inlay:g})")
    p.add_argument("--clearance", type=float, default=d.clearance,
                   help=f"gap between shell and skeleton, mm (default {d.clearance:g}, MJF PA12)")
    p.add_argument("--strict", action="store_true",
                   help="refuse the whole model where one place lacks room, instead of adapting the design there "
                        "(narrower border, merged cells, thinner shell; listed in report.json's adaptations)")
    p.add_argument("--mould", action="store_true", help="mould variant: no steps; fabricate holds the shells by snaps on their sides (the skeleton is then at least 3.34 mm deep)")


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="log details (backend, device) to stderr")
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="no progress lines on stderr")
    ap = _Parser(prog="tessera", description="Cellular structures on surface meshes.", parents=[common])
    ap.add_argument("--version", action="version", version=f"tessera {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add = sub.add_parser

    def add_parser(name, **kw):
        return _add(name, parents=[common], **kw)

    sub.add_parser = add_parser

    t = sub.add_parser("tessellate", help="grow cells on a mesh and write the labelled mesh")
    t.add_argument("mesh", help="input mesh (OBJ, STL, PLY, OFF, 3MF), or 'default' for the built-in model")
    _add_tessellation_options(t)
    t.add_argument("-o", "--output", required=True, help="output PLY with per-vertex 'cell' and colours")
    t.add_argument("--png", help="also render the coloured mesh to this PNG")
    t.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    t.add_argument("--save", help="also write the editing state to this .tess file")

    e = sub.add_parser("edit", help="apply a list of edits to a .tess file")
    e.add_argument("tess", help="a .tess file written by 'tessera tessellate --save'")
    e.add_argument("--ops", required=True, help="JSON file: a list of edits, e.g. [{\"op\": \"insert\", \"vertex\": 12}]")
    e.add_argument("-o", "--output", help="write the edited labelled mesh (PLY)")
    e.add_argument("--png", help="also render the edited mesh to this PNG")
    e.add_argument("--save", help="write the edited state to this .tess file")
    e.add_argument("--backend", choices=BACKENDS, default="auto", help="compute backend (default auto)")
    e.add_argument("--json", action="store_true", help="print a JSON report of every edit on stdout")

    dc = sub.add_parser("decompose", help="turn cells into a staircase skeleton and one shell per cell (STL parts)")
    dc.add_argument("mesh", help="input mesh, 'default' for the built-in model, or a .tess file")
    _add_tessellation_options(dc)
    _add_decompose_options(dc)
    dc.add_argument("-o", "--output", required=True, help="output folder")
    dc.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    dc.add_argument("--png", action="store_true", help="also render DIR/preview.png")

    fb = sub.add_parser("fabricate", help="cut, connect, label and pack the parts of a decomposition")
    fb.add_argument("mesh", help="input mesh, 'default' for the built-in model, or a .tess file")
    _add_tessellation_options(fb)
    _add_decompose_options(fb)
    fb.add_argument("--build-volume", type=float, nargs=3, default=[380.0, 284.0, 380.0], metavar=("X", "Y", "Z"),
                    help="printer build volume, mm (default HP 5200: 380 284 380)")
    fb.add_argument("--cuts", default="all", help="which arms to cut: all, fit, or a cuts.json file (default all)")
    fb.add_argument("--connector", default="snap", help="snap (default: printed PA12 snap-fit), bolt:M2..M5[:fit], pin or none")
    fb.add_argument("--spacing", type=float, default=3.0, help="gap between packed parts, mm (default 3)")
    fb.add_argument("--no-labels", action="store_true", help="do not deboss the numbers")
    fb.add_argument("--label-height", type=float, default=4.0,
                    help="height of the debossed numbers, mm (>= 3; 3 where the larger does not fit; default 4)")
    fb.add_argument("-o", "--output", required=True, help="output folder")
    fb.add_argument("--json", action="store_true", help="print the report as JSON on stdout")

    an = sub.add_parser("analyse", help="stability analysis (FEM, CalculiX) of a decomposition against solid skins")
    an.add_argument("mesh", help="input mesh, 'chair' (the built-in chair of the paper's Table 2) or 'default', a .tess "
                                 "file, or a folder written by 'tessera decompose'")
    _add_tessellation_options(an)
    _add_decompose_options(an)
    an.add_argument("--fix-below", type=float, metavar="Z",
                    help="hold the model where z <= Z, mm (default: 1 mm above its lowest point)")
    an.add_argument("--load", type=float, default=10.0, help="the force, N (default 10)")
    an.add_argument("--at", type=float, nargs=3, metavar=("X", "Y", "Z"),
                    help="where the force acts, mm (default for 'chair': the middle of the seat)")
    an.add_argument("--radius", type=float, default=10.0, help="radius of the loaded patch, mm (default 10)")
    an.add_argument("--direction", type=float, nargs=3, default=[0.0, 0.0, -1.0], metavar=("X", "Y", "Z"),
                    help="direction of the force (default 0 0 -1: down)")
    an.add_argument("--material", default="pa12", help="material (default pa12: MJF PA12)")
    an.add_argument("--compare-skins", metavar="T1,T2",
                    help="solid skins to compare with, mm (default: the shell thickness and twice it; 'none')")
    an.add_argument("--no-equal-volume-skin", action="store_true",
                    help="leave out the skin whose volume is the decomposition's")
    an.add_argument("--element-size", type=float, default=ELEMENT_SIZE,
                    help=f"tetrahedra about this size, mm (default {ELEMENT_SIZE:g})")
    an.add_argument("--preview", action="store_true",
                    help=f"coarse tetrahedra ({PREVIEW_ELEMENT_SIZE:g} mm) for a quick look at a large model")
    an.add_argument("-o", "--output", required=True, help="output folder")
    an.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    an.add_argument("--png", action="store_true", help="also render DIR/displacement.png (every configuration, one scale)")

    paths = sub.add_parser("paths", help="nonplanar print paths over a surface, for single-shell printing")
    paths_command.add_arguments(paths, lambda p: (_add_tessellation_options(p), _add_decompose_options(p)))

    pt = sub.add_parser("partition", help="split a closed model into parts that print without support")
    partition_command.add_arguments(pt)

    d = sub.add_parser("demo", help="run the pipeline on the built-in default model")
    d.add_argument("-o", "--output", default="tessera-demo", help="output folder (default ./tessera-demo)")
    d.add_argument("--cells", type=int, default=40)
    d.add_argument("--backend", choices=BACKENDS, default="auto")

    i = sub.add_parser("info", help="validate a mesh and print its report")
    i.add_argument("mesh")
    i.add_argument("--units", default="mm")
    i.add_argument("--repair", choices=("auto", "off"), default="auto")

    sub.add_parser("devices", help="list OpenCL devices and the backend 'auto' picks")
    return ap


def _load(path: str, units: str = "mm", size: float | None = None, repair: str = "auto"):
    from .mesh.intake import open_model

    return open_model(path, units, size, repair)


def _write_outputs(tess, output: str, png: str | None) -> None:
    from .output.colors import cell_colors, label_colors
    from .output.ply import write_ply

    ctx = tess.context
    colors = label_colors(tess.input_labels, cell_colors(tess.adjacency, tess.n_cells))
    top = tess.state.vals[: ctx.n_input, 0].astype(np.float32)
    write_ply(output, ctx.input_vertices, ctx.input_faces, colors,
              {"cell": tess.input_labels.astype(np.int32), "field": top})
    if png:
        from .output.render import render_views

        render_views(ctx.input_vertices, ctx.input_faces, colors, png, title=f"{tess.n_cells} cells")


def _tessellate(args, mesh, progress: bool):
    from .tessellation.tessellate import MeshContext, TessellationOptions, tessellate

    options = TessellationOptions(cells=args.cells, placement=args.placement, lloyd_iters=args.lloyd_iters,
                                  seed=args.seed, backend=args.backend, growth_mesh=args.growth_mesh,
                                  start=args.start)
    context = MeshContext(mesh.vertices, mesh.faces)
    return tessellate(context, options, progress=_Progress(progress))


def _check_writable(*paths: str | None) -> None:
    """Fail before any long work when an output cannot be written."""
    import os

    for p in paths:
        if not p:
            continue
        path = Path(p)
        if path.is_dir():
            raise TesseraError(f"{path}: is a folder; give a file name for the output")
        parent = path.parent if str(path.parent) else Path(".")
        if parent.exists() and not os.access(parent, os.W_OK):
            raise TesseraError(f"{parent}: cannot write here")


def cmd_tessellate(args) -> int:
    _check_writable(args.output, args.png, args.save)
    mesh = _load(args.mesh, args.units, args.size, args.repair)
    for w in mesh.report.warnings:
        log.info("mesh: %s", w)
    tess = _tessellate(args, mesh, not args.quiet)
    _write_outputs(tess, args.output, args.png)
    if args.save:
        from .editing.editor import TessellationEditor
        from .editing.tessfile import save_tess

        save_tess(TessellationEditor.from_tessellation(tess, None), args.save)
    if args.json:
        out = tess.summary()
        out["mesh"] = mesh.report.to_dict()
        out["output"] = str(args.output)
        print(json.dumps(out))
    return 0


def _read_ops(path: str) -> list:
    try:
        ops = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise TesseraError(f"{path}: no such ops file") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise TesseraError(f"{path}: not valid JSON ({exc})") from exc
    if isinstance(ops, dict) and "ops" in ops:
        ops = ops["ops"]
    if not isinstance(ops, list):
        raise TesseraError(f"{path}: expected a JSON list of edits")
    return ops


def cmd_edit(args) -> int:
    from .fields import get_backend
    from .editing.tessfile import load_tess, save_tess

    _check_writable(args.output, args.png, args.save)
    ops = _read_ops(args.ops)
    editor = load_tess(args.tess, get_backend(args.backend))
    reports = [r.to_dict() for r in editor.apply_all(ops)]
    if args.output:
        _write_outputs(editor.to_tessellation(), args.output, args.png)
    if args.save:
        save_tess(editor, args.save)
    if args.json:
        print(json.dumps({"ops": reports, "cells": len(editor.cells), "cell_ids": editor.cell_ids}))
    return 0


def _decompose_cli(args, params):
    """Tessellate (or load) and decompose as the command line asks; says what was adapted."""
    from .decomposition.adapt import summary_line
    from .decomposition.decompose import decompose
    from .fields import get_backend

    from .mesh.intake import from_arrays
    from .decomposition.pieces import decompose_pieces

    backend = get_backend(args.backend)
    stages = _StageProgress(not args.quiet, "decompose")
    if str(args.mesh).endswith(".tess"):
        from .editing.tessfile import load_tess

        mesh_report = None
        dec = decompose(load_tess(args.mesh, backend).to_tessellation(), params, backend, progress=stages,
                        strict=args.strict)
    else:
        mesh = _load(args.mesh, args.units, args.size, args.repair)
        for w in mesh.report.warnings:
            log.info("mesh: %s", w)
        mesh_report = mesh.report.to_dict()

        def grow(v, f):
            return _tessellate(args, from_arrays(v, f, source=mesh.report.source) if len(f) != len(mesh.faces)
                               else mesh, not args.quiet)

        dec = decompose_pieces(mesh.vertices, mesh.faces, args.cells, grow,
                               lambda t: decompose(t, params, backend, progress=stages, strict=args.strict),
                               say=lambda line: log.warning("%s", line))
    dec.mesh_report = mesh_report
    if dec.adaptations:
        log.warning("%s", summary_line(dec.adaptations, len(dec.source_cells or dec.shells)))
    return dec


def _decompose_params(args):
    from .decomposition.parts import DecomposeParams

    return DecomposeParams(border=args.border, shell=args.shell, steps=args.steps, rise=args.rise,
                           inlay=args.inlay, clearance=args.clearance, mould=args.mould)


class _StageProgress:
    """Stage messages on stderr for long work (silent with -q)."""

    def __init__(self, enabled: bool, label: str) -> None:
        self.enabled, self.label = enabled, label

    def __call__(self, fraction: float, message: str) -> None:
        if self.enabled:
            print(f"{self.label}: {100 * fraction:3.0f}% {message}", file=sys.stderr, flush=True)


def cmd_decompose(args) -> int:
    from .output.partfiles import write_decomposition

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise TesseraError(f"{out}: exists and is not a folder; give a folder for the parts")
    params = _decompose_params(args)  # parameters are checked before any work
    dec = _decompose_cli(args, params)
    report = write_decomposition(dec, out, png=args.png)
    for warning in report["warnings"]:
        log.warning("%s", warning)
    if report["border_width_mm"]["min"] < params.border - 0.05:
        log.warning("the skeleton is only %.2f mm wide in places (not %g mm): a border stopped retreating where its "
                    "cell meets its neighbours (see border_width_mm in report.json)", report["border_width_mm"]["min"],
                    params.border)
    if report["min_gap_mm"] < params.clearance - 0.01:
        log.warning("the smallest gap between a shell and the skeleton is %.2f mm, not %g mm (measured exactly on "
                    "the parts; see report.json)", report["min_gap_mm"], params.clearance)
    for key, where in (("side_gap", "beside"), ("gap_below", "under")):
        gap, at = report[f"{key}_mm"], report.get(f"{key}_at_mm")
        if gap < params.clearance - 0.01:
            place = f" at ({at[0]:.1f}, {at[1]:.1f}, {at[2]:.1f}) mm" if at else ""
            log.warning("the gap %s some shells is %.2f mm, not %g mm%s: the surface bends there more sharply than "
                        "the inlay can follow (see report.json)", where, gap, params.clearance, place)
    left = report["steps_left_out"]
    if left["cells"]:
        log.warning("no room for the steps under parts of %d shell(s) (cells %s; %.0f mm^2 of surface): they rest on "
                    "the steps along the rest of their rim (see steps_left_out in report.json)", len(left["cells"]),
                    ", ".join(map(str, left["cells"][:8])) + (", ..." if len(left["cells"]) > 8 else ""),
                    left["area_mm2"])
    folds = report["skeleton_folds"]
    if folds:
        at = folds[0]["where_mm"]
        log.warning("the skeleton folds over itself at %d faces in %d cell(s), most in cell %d at (%.1f, %.1f, %.1f) mm: "
                    "the surface bends there more sharply than the steps are deep; a slicer may print it wrongly "
                    "there (use fewer --steps, a smaller --rise or a larger model; see skeleton_folds in report.json)",
                    sum(f["faces"] for f in folds), len(folds), folds[0]["cell"], *at)
    if report["floored_cells"]:
        log.warning("%d cell(s) too small for an opening under the shell got a floor: the deepest step closes them "
                    "(see floored_cells in report.json)", len(report["floored_cells"]))
    if report["narrow_steps_mm"]:
        log.warning("%d cell(s) too small for --inlay %g mm got narrower steps (see narrow_steps_mm in report.json)",
                    len(report["narrow_steps_mm"]), params.inlay)
    if args.json:
        print(json.dumps(report))
    else:
        v = report["volumes_mm3"]
        print(f"tessera decompose: {len(dec.shells)} shells and {len(dec.skeleton)} skeleton part(s) in {out}; "
              f"volume {v['total'] / 1000:.1f} cm^3 (solid {params.shell:g} mm skin: {v['solid_skin'] / 1000:.1f} cm^3)")
    return 0


def _parts_in_folder(folder: Path) -> list:
    """The closed parts a 'tessera decompose' folder holds: skeleton*.stl and shells/*.stl."""
    import trimesh

    from .analysis.bodies import Body

    files = sorted(folder.glob("skeleton*.stl")) + sorted((folder / "shells").glob("*.stl"))
    if not files:
        raise TesseraError(f"{folder}: holds no skeleton*.stl or shells/*.stl; give a folder written by "
                           "'tessera decompose', or a mesh")
    out = []
    for f in files:
        m = trimesh.load(f, process=True, force="mesh")
        out.append(Body(f.stem, np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64),
                        "skeleton" if f.stem.startswith("skeleton") else "shell"))
    return out


def cmd_analyse(args) -> int:
    from .analysis.loadcase import LoadCase
    from .analysis.material import material_named
    from .analysis.pictures import render_displacements
    from .analysis.study import StudyOptions, bodies_of_parts, parse_thicknesses, run_study, study_report, write_report
    from .mesh.models import CHAIR_SEAT_TOP
    from .output.partfiles import write_decomposition

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise TesseraError(f"{out}: exists and is not a folder; give a folder for the results")
    params = _decompose_params(args)
    material = material_named(args.material)
    at = args.at if args.at is not None else (0.0, 0.0, CHAIR_SEAT_TOP) if args.mesh == "chair" else None
    if at is None:
        raise TesseraError("--at X Y Z is needed: the point (mm) where the force acts, on the model's surface")
    skins = parse_thicknesses(args.compare_skins) if args.compare_skins is not None else (params.shell, 2 * params.shell)
    options = StudyOptions(skins, not args.no_equal_volume_skin,
                           PREVIEW_ELEMENT_SIZE if args.preview else args.element_size, params.clearance)
    LoadCase(0.0 if args.fix_below is None else args.fix_below, args.load, tuple(at), args.radius, tuple(args.direction))
    say = (lambda message: None) if args.quiet else (lambda message: print(f"analyse: {message}", file=sys.stderr, flush=True))
    source = Path(args.mesh)
    if source.is_dir():
        parts, surface = _parts_in_folder(source), None
    else:
        dec = _decompose_cli(args, params)
        write_decomposition(dec, out / "parts", png=False)
        parts = bodies_of_parts(dec.parts)
        ctx = dec.tessellation.context
        surface = (np.asarray(ctx.input_vertices), np.asarray(ctx.input_faces))
    lowest = min(float(b.vertices[:, 2].min()) for b in parts)
    case = LoadCase(lowest + 1.0 if args.fix_below is None else args.fix_below, args.load, tuple(at), args.radius,
                    tuple(args.direction))
    results = run_study(parts, surface, case, material, options, out, progress=say)
    report = study_report(results, case, material, options)
    if args.png:
        report["picture"] = str(render_displacements(results, out / "displacement.png"))
    write_report(report, out)
    for r in results:
        for line in r.left_out:
            log.warning("%s", line)
    if args.json:
        print(json.dumps(report))
    else:
        for r in results:
            print(f"{r.name}: volume {r.volume / 1000:.1f} cm^3, max displacement {r.max_displacement:.3f} mm, "
                  f"max von Mises {r.max_von_mises:.1f} MPa ({r.nodes} nodes)")
        print(f"tessera analyse: report in {out / 'report.json'}")
    return 0


def cmd_paths(args) -> int:
    return paths_command.run(args, lambda a: _decompose_cli(a, _decompose_params(a)))


def cmd_fabricate(args) -> int:
    from .output.fabfiles import write_fabrication
    from .fabrication.fabricate import FabricateParams, fabricate

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise TesseraError(f"{out}: exists and is not a folder; give a folder for the parts")
    params = _decompose_params(args)
    fparams = FabricateParams(build_volume=tuple(args.build_volume), cuts=args.cuts, connector=args.connector,
                              spacing=args.spacing, labels=not args.no_labels, label_height=args.label_height)
    if fparams.cuts not in ("all", "fit") and not Path(fparams.cuts).is_file():
        raise TesseraError(f"--cuts {fparams.cuts}: not 'all', 'fit' or an existing cuts file")
    progress = _StageProgress(not args.quiet, "fabricate")
    dec = _decompose_cli(args, params)
    fab = fabricate(dec, fparams, progress=progress)
    report = write_fabrication(fab, out)
    if args.json:
        print(json.dumps(report, default=float))
    else:
        _print_fabrication(report, out)
    return 0


def _print_fabrication(report: dict, out: Path) -> None:
    builds = report["builds"]
    dense = ", ".join(f"{100 * b['packed_density']:.1f}%" for b in builds)
    print(f"tessera fabricate: {report['shells']} shells + {report['junctions']} junctions in {len(builds)} build(s) "
          f"({dense} dense up to their height); "
          f"{report['connectors_joined']} connectors joined; see {out / 'assembly.md'}")
    for name in ("parts", "builds", "parts.csv", "parts.json", "assembly.md", "cuts.json", "report.json"):
        print(f"  {out / name}")
    for warning in report.get("warnings", []):
        log.warning("%s", warning)


def cmd_demo(args) -> int:
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise TesseraError(f"{out}: exists and is not a folder; give a folder for the demo's results")
    out.mkdir(parents=True, exist_ok=True)
    mesh = _load("default")
    ns = argparse.Namespace(cells=args.cells, placement="lloyd", lloyd_iters=3, seed=0, backend=args.backend,
                            growth_mesh="auto", start="seeds")
    tess = _tessellate(ns, mesh, not args.quiet)
    ply, png = out / "tessellation.ply", out / "tessellation.png"
    _write_outputs(tess, str(ply), str(png))
    from .atomic import write_text

    write_text(out / "tessellation.json", json.dumps(tess.summary(), indent=1))
    print(f"tessera demo: {tess.n_cells} cells on the built-in model ({len(mesh.vertices)} vertices) "
          f"in {tess.seconds_growth:.2f} s on {tess.backend} [{tess.device}]")
    for p in (ply, png, out / "tessellation.json"):
        print(f"  {p}")
    from .decomposition.decompose import decompose
    from .fields import get_backend
    from .output.partfiles import write_decomposition
    from .decomposition.parts import DecomposeParams

    dec = decompose(tess, DecomposeParams(), get_backend(args.backend),
                    progress=_StageProgress(not args.quiet, "decompose"))
    report = write_decomposition(dec, out / "decomposition", png=True)
    v = report["volumes_mm3"]
    print(f"tessera demo: {len(dec.shells)} shells + skeleton, {v['total'] / 1000:.1f} cm^3 "
          f"(a solid 1 mm skin: {v['solid_skin'] / 1000:.1f} cm^3), in {sum(dec.timings.values()):.1f} s")
    for p in (out / "decomposition" / "skeleton.stl", out / "decomposition" / "shells",
              out / "decomposition" / "report.json", out / "decomposition" / "preview.png"):
        print(f"  {p}")
    from .output.fabfiles import write_fabrication
    from .fabrication.fabricate import fabricate

    fab = fabricate(dec, progress=_StageProgress(not args.quiet, "fabricate"))
    _print_fabrication(write_fabrication(fab, out / "fabrication"), out / "fabrication")
    return 0


def cmd_info(args) -> int:
    mesh = _load(args.mesh, args.units, repair=args.repair)
    print(json.dumps(mesh.report.to_dict(), indent=1))
    return 0


def cmd_devices(args) -> int:
    from .fields import get_backend
    from .opencl import list_devices

    for plat, dev in list_devices():
        print(f"opencl: {dev.strip()} ({plat.strip()})")
    b = get_backend("auto")
    print(f"auto: {b.name} [{b.device}]")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(None if argv is None else [str(a) for a in argv])
    args.verbose = getattr(args, "verbose", False)
    args.quiet = getattr(args, "quiet", False)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="tessera: %(message)s", stream=sys.stderr)
    commands = {"tessellate": cmd_tessellate, "edit": cmd_edit, "decompose": cmd_decompose,
                "fabricate": cmd_fabricate, "analyse": cmd_analyse, "paths": cmd_paths, "partition": partition_command.run, "demo": cmd_demo,
                "info": cmd_info, "devices": cmd_devices}
    return run_reporting_errors("tessera", lambda: commands[args.command](args))


def run_reporting_errors(prog: str, action) -> int:
    """Run ``action() -> int``; a user's error (TesseraError, a missing optional package, a file
    that cannot be written) becomes one line ``PROG: error: ...`` on stderr and exit code 2."""
    try:
        return action()
    except (TesseraError, ImportError) as exc:
        print(f"{prog}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{prog}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
