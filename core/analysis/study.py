"""A stability study: a decomposition's parts against solid skins of the same model, under one load
case, each configuration solved in its own folder; the report and the colour maps."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..errors import MeshError, ParameterError
from ..geometry.part import Part
from .analyse import ELEMENT_SIZE, Result, analyse_bodies, surface_normals
from .bodies import Body, at_element_size
from .loadcase import LoadCase
from .material import Material
from .skins import solid_skin, thickness_for_volume


@dataclass(frozen=True)
class StudyOptions:
    """skins : thicknesses (mm) of the solid skins compared with; equal_volume_skin : also the skin
    whose volume is the decomposition's; element_size : mm; clearance : the decomposition's, mm."""

    skins: tuple[float, ...] = ()
    equal_volume_skin: bool = True
    element_size: float = ELEMENT_SIZE
    clearance: float = 0.4
    threads: int = 2

    def __post_init__(self) -> None:
        for t in self.skins:
            if not t > 0:
                raise ParameterError(f"--compare-skins takes thicknesses > 0 mm, got {t!r}")
        if not self.element_size > 0:
            raise ParameterError(f"--element-size must be > 0 mm, got {self.element_size!r}")


def parse_thicknesses(text: str) -> tuple[float, ...]:
    """'1,2' -> (1.0, 2.0); '' or 'none' -> (). ParameterError naming what is not a number."""
    if text.strip().lower() in ("", "none"):
        return ()
    try:
        return tuple(float(t) for t in text.split(","))
    except ValueError:
        raise ParameterError(f"--compare-skins takes thicknesses in mm separated by commas (e.g. 1,2), got {text!r}") from None


def bodies_of_parts(parts: Sequence[Part]) -> list[Body]:
    """Bodies of a decomposition's parts: skeleton pieces (cell -1, named skeleton*), shells, and
    other solid pieces."""
    out = []
    for p in parts:
        role = "skeleton" if p.name.startswith("skeleton") else "shell" if p.name.startswith("shell") else "part"
        out.append(Body(p.name, np.asarray(p.vertices, dtype=np.float64), np.asarray(p.faces, dtype=np.int64), role))
    return out


def run_study(parts: Sequence[Body] | None, surface: tuple[np.ndarray, np.ndarray] | None, case: LoadCase,
              material: Material, options: StudyOptions, folder: str | Path, label: str = "decomposition",
              progress: Callable[[str], None] | None = None) -> list[Result]:
    """Solve the decomposition (``parts``; None for skins only) and the skins of ``surface`` (the
    model's closed surface (n, 3) mm, (m, 3); needed for skins and for bonding only the faces
    along it) in ``folder``/<configuration>/. Returns the results in that order."""
    if parts is None and surface is None:
        raise ParameterError("nothing to analyse: give a decomposition's parts or a model")
    wants_skins = options.skins or (options.equal_volume_skin and parts is not None)
    if wants_skins and surface is None:
        raise ParameterError("solid skins are made from the model's surface, which a folder of parts does not "
                             "hold: give the mesh (or .tess) instead, or --compare-skins none")
    if wants_skins:
        from ..geometry.solids import boundary_edges

        open_edges = len(boundary_edges(np.asarray(surface[1])))
        if open_edges:
            raise ParameterError(f"the model's surface is open ({open_edges} open edges), and a solid skin needs a "
                                 "closed model: add --compare-skins none --no-equal-volume-skin to analyse the "
                                 "decomposition alone, or close the model first (MeshLab's 'Close Holes')")
    folder = Path(folder)
    normal = surface_normals(*surface) if surface is not None else None
    results = []
    if parts is not None:
        results.append(analyse_bodies(label, "decomposition", parts, case, material, options.element_size,
                                      options.clearance, normal, folder / label, options.threads, progress))
    if not wants_skins:
        return results
    # skins are offset from the model surface already at the element size, so both of their
    # sheets share its triangles (coarsening a thin skin afterwards would let its sheets cross)
    sv, sf, change = at_element_size(*surface, options.element_size)
    thicknesses = list(options.skins)
    if options.equal_volume_skin and parts is not None:
        thicknesses.append(round(thickness_for_volume(sv, sf, results[0].volume), 3))
    for t in thicknesses:
        results.append(_analyse_skin(sv, sf, t, change, case, material, options, folder, progress))
    return results


def _analyse_skin(vertices: np.ndarray, faces: np.ndarray, thickness: float, change: str | None, case: LoadCase,
                  material: Material, options: StudyOptions, folder: Path,
                  progress: Callable[[str], None] | None) -> Result:
    """One skin solved; where gmsh cannot fill it (the offset crowded its triangles at sharp
    concave edges), again with its inner sheet remeshed (listed in its changes)."""
    for remesh_inner in (None, options.element_size):
        skin = solid_skin(vertices, faces, thickness, remesh_inner)
        if change:
            skin = replace(skin, changes=[f"model {change}"] + skin.changes)
        try:
            return analyse_bodies(skin.name, "skin", [skin], case, material, options.element_size,
                                  options.clearance, None, folder / skin.name, options.threads, progress)
        except MeshError:
            if remesh_inner is not None:
                raise
            if progress:
                progress(f"{skin.name}: could not be meshed as offset; remeshing its inner sheet")
    raise AssertionError("unreachable")


def study_report(results: Sequence[Result], case: LoadCase, material: Material, options: StudyOptions) -> dict:
    """The report.json of a study: the load case, material, options and every configuration."""
    return {
        "load_case": {"fix_below_mm": case.fix_below, "force_n": case.force, "at_mm": list(case.at),
                      "radius_mm": case.radius, "direction": [float(c) for c in case.unit_direction]},
        "material": {"name": material.name, "modulus_mpa": material.modulus, "poisson": material.poisson,
                     "density_g_cm3": material.density, "source": material.source},
        "elements": "second-order tetrahedra (C3D10), gmsh; solver CalculiX (ccx), linear static",
        "element_size_mm": options.element_size,
        "configurations": [r.to_dict() for r in results],
    }


def write_report(report: dict, folder: str | Path) -> Path:
    return write_text(Path(folder) / "report.json", json.dumps(report, indent=1))
