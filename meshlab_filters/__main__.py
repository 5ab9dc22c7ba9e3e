"""``python -m meshlab_filters``: list Tessera's filters, or run a mixed filter script.

    python -m meshlab_filters --list [NAME]
    python -m meshlab_filters run SCRIPT.json MESH -o OUT.ply|OUT.mlp [--json]

MESH is any mesh pymeshlab reads, or ``default`` for Tessera's built-in model. OUT.ply is the
current layer when the script ends (colours, quality, the ``cell`` attribute as a property);
OUT.mlp a MeshLab project of every layer. A user error prints one line
``meshlab_filters: error: ...`` on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import sys
from pathlib import Path

PROG = "meshlab_filters"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        print(f"{PROG}: error: {message} (see 'python -m {PROG} --help')", file=sys.stderr)
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog=f"python -m {PROG}", description="Tessera's MeshLab filters.")
    ap.add_argument("--list", nargs="?", const="", metavar="NAME",
                    help="print the Tessera filters and their parameters (or one filter's; a native pymeshlab "
                         "name prints pymeshlab's list)")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)
    run = sub.add_parser("run", help="run a JSON script of Tessera and native filters on a mesh")
    run.add_argument("script", help='JSON list of steps: [{"filter": "tessellate", "params": {"cells": 30}}, ...]')
    run.add_argument("mesh", help="input mesh (any format pymeshlab reads), or 'default' for the built-in model")
    run.add_argument("-o", "--output", required=True, help="OUT.ply (the current layer) or OUT.mlp (every layer)")
    run.add_argument("--json", action="store_true", help="print every step's result as one JSON object")
    return ap


def _list(name: str) -> int:
    from .registry import FILTERS, close_matches, format_filter_list, load_all

    load_all()
    if not name or name in FILTERS:
        print(format_filter_list(name or None))
        return 0
    from .runner import native_filters

    native = native_filters()
    if name in native:
        import pymeshlab

        pymeshlab.print_filter_parameter_list(name)
        return 0
    near = close_matches(name, list(FILTERS) + native, n=4)
    hint = f"; did you mean {', '.join(near)}?" if near else ""
    print(f"{PROG}: error: no filter {name!r}{hint}", file=sys.stderr)
    return 2


def _load(ms, mesh: str) -> None:
    from core.errors import MeshError

    from .filters import pymeshlab

    if mesh == "default":
        from core.mesh.models import default_model

        v, f = default_model()
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype("int32")), "default")
        return
    path = Path(mesh)
    if not path.is_file():
        raise MeshError(f"{mesh}: no such mesh file")
    try:
        ms.load_new_mesh(str(path))
    except pymeshlab.PyMeshLabException as exc:
        raise MeshError(f"{mesh}: pymeshlab cannot read it ({' '.join(str(exc).split())})") from exc


def _run(args) -> int:
    from core.errors import ParameterError

    from .filters import pymeshlab
    from .project import export_project, save_layer_ply
    from .runner import read_script, run_script

    out = Path(args.output)
    suffix = out.suffix.lower()
    if suffix not in (".ply", ".mlp"):
        raise ParameterError(f"-o {args.output}: the output must end in .ply (the current layer) or .mlp "
                             "(a project of every layer)")
    if out.is_dir():
        raise ParameterError(f"-o {args.output}: is a folder; give a file name")
    steps = read_script(args.script)
    from .runner import check_script

    check_script(steps)  # unknown filters fail before the mesh is even read
    ms = pymeshlab.MeshSet()
    _load(ms, args.mesh)

    def progress(k: int, name: str, result: dict) -> None:
        if not args.json:
            extra = f": {result['cells']} cells (layer {result['layer']})" if "cells" in result else ""
            print(f"{PROG}: step {k} {name}{extra}")

    results = run_script(ms, steps, progress)
    if suffix == ".mlp":
        written = export_project(ms, str(out))
    else:
        save_layer_ply(ms, ms.current_mesh_id(), out)
        written = {"file": str(out), "layer": ms.current_mesh_id()}
    if args.json:
        print(json.dumps({"steps": results, "output": written}, default=str))
    else:
        print(f"{PROG}: wrote {out}")
    return 0


def _enable_faulthandler() -> None:
    """Tracebacks on a crash inside pymeshlab (they are segfaults, not exceptions)."""
    if not faulthandler.is_enabled():
        try:
            faulthandler.enable()
        except (AttributeError, ValueError, OSError):  # stderr without a file descriptor (captured)
            pass


def main(argv: list[str] | None = None) -> int:
    _enable_faulthandler()
    args = _parser().parse_args(None if argv is None else [str(a) for a in argv])
    from core.cli import run_reporting_errors

    def action() -> int:
        if args.list is not None:
            return _list(args.list)
        if args.command == "run":
            return _run(args)
        _parser().error("give --list or a command (run)")
        return 2

    return run_reporting_errors(PROG, action)


if __name__ == "__main__":
    sys.exit(main())
