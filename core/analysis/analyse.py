"""One configuration's analysis (bodies -> tetrahedra -> bonds -> load -> CalculiX -> result) and
the configurations a decomposition is compared with."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from ..errors import ParameterError
from ..geometry.solids import vertex_normals
from .bodies import Body, ready_for_meshing
from .calculix import solve, von_mises
from .contacts import shell_ties
from .loadcase import LoadCase, apply
from .material import Material
from .tetmesh import TetMesh, joined, keep_bodies, mesh_body

#: Element size (mm) by default and for a quick preview.
ELEMENT_SIZE = 2.5
PREVIEW_ELEMENT_SIZE = 4.0
#: Bonds reach this far beyond the decomposition's clearance (the coarsened surfaces move by
#: up to a few tenths of a mm).
BOND_MARGIN = 0.3

Progress = Callable[[str], None]


@dataclass
class Result:
    """One configuration's analysis. Displacements in mm, stresses in MPa, volumes in mm^3.

    surface : (vertices (k, 3) mm, triangles (j, 3), |u| per vertex (k,) mm) of the meshed
        boundary, for pictures; not in ``to_dict``."""

    name: str
    kind: str
    volume: float
    meshed_volume: float
    max_displacement: float
    max_displacement_at: list[float]
    mean_displacement: float
    max_von_mises: float
    max_von_mises_at: list[float]
    nodes: int
    elements: int
    loaded_area: float
    fixed_nodes: int
    contact: str | None = None
    bonded_faces: int = 0
    left_out: list[str] = field(default_factory=list)
    changes: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)
    surface: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def to_dict(self) -> dict:
        out = {k: v for k, v in self.__dict__.items() if k != "surface"}
        return {"name": out.pop("name"), "kind": out.pop("kind"), "volume_mm3": out.pop("volume"),
                "meshed_volume_mm3": out.pop("meshed_volume"),
                "max_displacement_mm": out.pop("max_displacement"),
                "max_displacement_at_mm": out.pop("max_displacement_at"),
                "mean_displacement_mm": out.pop("mean_displacement"),
                "max_von_mises_mpa": out.pop("max_von_mises"), "max_von_mises_at_mm": out.pop("max_von_mises_at"),
                "loaded_area_mm2": out.pop("loaded_area"), **out}


def surface_normals(vertices: np.ndarray, faces: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """points (k, 3) -> the unit normal (k, 3) of the surface's vertex nearest each point."""
    normals = vertex_normals(vertices, faces)
    tree = cKDTree(vertices)
    return lambda points: normals[tree.query(points)[1]]


def _held(mesh: TetMesh, fixed: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """(bodies,) bool: the bodies held, directly (a fixed node) or through bonds to a held body."""
    n = len(mesh.names)
    held = np.zeros(n, dtype=bool)
    held[np.unique(mesh.body[np.isin(mesh.elements, fixed).any(axis=1)])] = True
    _, label = csgraph.connected_components(pairs > 0, directed=False)
    return np.isin(label, label[held])


def analyse_bodies(name: str, kind: str, bodies: Sequence[Body], case: LoadCase, material: Material,
                   element_size: float = ELEMENT_SIZE, clearance: float = 0.4,
                   surface_normal: Callable[[np.ndarray], np.ndarray] | None = None,
                   workdir: str | Path | None = None, threads: int = 2,
                   progress: Progress | None = None) -> Result:
    """Mesh ``bodies`` with second-order tetrahedra of about ``element_size`` mm, bond shells to the
    skeleton (within ``clearance`` + BOND_MARGIN), hold and load them as ``case`` says and solve
    with CalculiX in ``workdir`` (kept there: analysis.inp, .dat, .frd, ccx.log). Bodies held
    neither by the fixed region nor through bonds are left out (listed in ``left_out``)."""
    if not element_size > 0:
        raise ParameterError(f"--element-size must be > 0 mm, got {element_size!r}")
    say = progress or (lambda message: None)
    seconds: dict[str, float] = {}
    case.check_against(np.concatenate([b.vertices[b.faces] for b in bodies]))
    start = time.perf_counter()
    say(f"{name}: meshing {len(bodies)} part(s) with second-order tetrahedra")
    done = [ready_for_meshing(b, element_size, resize=b.role != "skin",   # skins: see run_study
                              mesher=lambda body: mesh_body(body, threads)) for b in bodies]
    ready = [b for b, _ in done]
    mesh = joined([b.name for b in ready], [m for _, m in done])
    seconds["mesh"] = time.perf_counter() - start
    roles = [b.role for b in ready]
    tolerance = clearance + BOND_MARGIN
    _, pairs, rule = shell_ties(mesh, roles, tolerance, surface_normal)
    fixed = np.flatnonzero(mesh.nodes[:, 2] <= case.fix_below)
    held = _held(mesh, fixed, pairs)
    left_out = [f"{n}: held neither by the fixed region nor by a bond to a held part" for n, h in zip(mesh.names, held) if not h]
    if not held.any():
        raise ParameterError(f"no part of {name} reaches the fixed region z <= {case.fix_below:g} mm")
    if not held.all():
        mesh = keep_bodies(mesh, held)
    tie, pairs, _ = shell_ties(mesh, roles, tolerance, surface_normal)
    element, face = mesh.boundary_faces()
    load = apply(case, mesh, element, face)
    say(f"{name}: solving {len(mesh.nodes)} nodes, {len(mesh.elements)} elements with CalculiX")
    solution = solve(mesh, material, load.fixed, load.forces, [tie] if tie is not None else [],
                     workdir=workdir, threads=threads, keep=workdir is not None)
    seconds["solve"] = solution.seconds
    u = np.linalg.norm(solution.displacement, axis=1)
    vm = von_mises(solution.stress)                                   # (m, 4)
    worst = np.unravel_index(int(np.argmax(vm)), vm.shape)[0]
    tri = mesh.face_triangles(element, face)
    used, local = np.unique(tri, return_inverse=True)
    files = {}
    if workdir is not None:
        files = {"deck": str(Path(workdir) / "analysis.inp"), "results": str(Path(workdir) / "analysis.frd")}
    return Result(
        name=name, kind=kind, volume=float(sum(b.volume for b in bodies)),
        meshed_volume=float(mesh.volumes().sum()),
        max_displacement=float(u.max()), max_displacement_at=[round(float(c), 3) for c in mesh.nodes[int(np.argmax(u))]],
        mean_displacement=float(u.mean()), max_von_mises=float(vm.max()),
        max_von_mises_at=[round(float(c), 3) for c in mesh.nodes[mesh.elements[worst, :4]].mean(axis=0)],
        nodes=len(mesh.nodes), elements=len(mesh.elements), loaded_area=load.area, fixed_nodes=len(load.fixed),
        contact=rule if "shell" in roles else None, bonded_faces=int(pairs.sum() // 2),
        left_out=left_out, changes=[f"{b.name}: {c}" for b in ready for c in b.changes],
        seconds={k: round(v, 2) for k, v in seconds.items()}, files=files,
        surface=(mesh.nodes[used], local.reshape(-1, 3), u[used]))
