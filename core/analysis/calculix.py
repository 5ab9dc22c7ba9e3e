"""CalculiX (``ccx``) for a linear static step: the input deck, the run, and its results.

The deck uses C3D10 elements, one isotropic material, fixed nodes, nodal forces and, where
bodies are bonded, ``*TIE`` constraints (slave nodes tied to master element faces within a
position tolerance, without moving them). Results are read from the ``.dat`` file
(``*NODE PRINT`` of U, ``*EL PRINT`` of S at the integration points); the ``.frd`` file gets the
same (``*NODE FILE``, ``*EL FILE``: FreeCAD FEM and cgx read it). Units: mm, N, MPa.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import TesseraError
from .material import Material
from .tetmesh import TetMesh

#: The CalculiX executable (Debian: apt install calculix-ccx); TESSERA_CCX overrides.
CCX_NAMES = ("ccx", "ccx_2.20", "ccx2.20")


class SolverError(TesseraError):
    """CalculiX is missing, failed or gave no results."""


@dataclass(frozen=True)
class Tie:
    """Bonded contact: ``slave_nodes`` (k,) tied to the element faces (``master_elements`` (j,),
    ``master_faces`` (j,) numbered 0..3) within ``tolerance`` mm."""

    slave_nodes: np.ndarray
    master_elements: np.ndarray
    master_faces: np.ndarray
    tolerance: float


@dataclass(frozen=True)
class Solution:
    """displacement : (n, 3) mm per node; stress : (m, 4, 6) MPa per element and integration point
    (xx, yy, zz, xy, xz, yz); seconds : the solver's wall time."""

    displacement: np.ndarray
    stress: np.ndarray
    seconds: float


def find_ccx() -> str:
    """Path of the ccx executable; SolverError saying how to install it when there is none."""
    for name in ((os.environ.get("TESSERA_CCX"),) if os.environ.get("TESSERA_CCX") else CCX_NAMES):
        path = shutil.which(name)
        if path:
            return path
    raise SolverError("CalculiX (ccx) was not found: install it (Debian/Ubuntu: apt install calculix-ccx) "
                      "or set TESSERA_CCX to its path")


def _rows(values: np.ndarray, per_line: int = 16) -> str:
    return "\n".join(", ".join(str(int(v)) for v in values[i:i + per_line]) for i in range(0, len(values), per_line))


def write_deck(path: Path, mesh: TetMesh, material: Material, fixed: np.ndarray,
               forces: np.ndarray, ties: list[Tie] = (), solver: str = "SPOOLES") -> Path:
    """Write the input deck. fixed : (k,) node ids held in x, y and z; forces : (n, 3) N per node
    (zero rows are left out)."""
    lines = ["*HEADING", "Tessera stability analysis", "*NODE"]
    ids = np.arange(1, len(mesh.nodes) + 1)
    lines += [f"{i}, {x:.9g}, {y:.9g}, {z:.9g}" for i, (x, y, z) in zip(ids, mesh.nodes)]
    lines.append("*ELEMENT, TYPE=C3D10, ELSET=EALL")
    elements = mesh.elements + 1
    lines += [f"{k}, " + ", ".join(map(str, e)) for k, e in enumerate(elements, start=1)]
    lines += ["*NSET, NSET=NALL, GENERATE", f"1, {len(mesh.nodes)}, 1",
              "*NSET, NSET=FIXED", _rows(np.unique(fixed) + 1)]
    for k, tie in enumerate(ties):
        lines += [f"*NSET, NSET=TIES{k}", _rows(np.unique(tie.slave_nodes) + 1),
                  f"*SURFACE, NAME=SLAVE{k}, TYPE=NODE", f"TIES{k}", f"*SURFACE, NAME=MASTER{k}"]
        lines += [f"{e + 1}, S{s + 1}" for e, s in zip(tie.master_elements, tie.master_faces)]
        lines += [f"*TIE, NAME=BOND{k}, POSITION TOLERANCE={tie.tolerance:.6g}, ADJUST=NO", f"SLAVE{k}, MASTER{k}"]
    lines += [f"*MATERIAL, NAME={material.name}", "*ELASTIC", f"{material.modulus:.9g}, {material.poisson:.9g}",
              "*DENSITY", f"{material.density * 1e-9:.9g}",          # t/mm^3, the mm-N-s system's mass unit
              f"*SOLID SECTION, ELSET=EALL, MATERIAL={material.name}",
              "*STEP", f"*STATIC, SOLVER={solver}", "*BOUNDARY", "FIXED, 1, 3", "*CLOAD"]
    loaded = np.flatnonzero(np.abs(forces).sum(axis=1) > 0)
    lines += [f"{n + 1}, {d + 1}, {forces[n, d]:.9g}" for n in loaded for d in range(3) if forces[n, d] != 0.0]
    lines += ["*NODE PRINT, NSET=NALL", "U", "*EL PRINT, ELSET=EALL", "S",
              "*NODE FILE", "U", "*EL FILE", "S", "*END STEP", ""]   # .frd: for FreeCAD FEM and cgx
    path.write_text("\n".join(lines))
    return path


def _blocks(text: str, header: str) -> list[str]:
    """The numeric lines under every header line that starts with ``header``."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        if lines[i].strip().startswith(header):
            i += 1
            while i < len(lines) and not lines[i].strip():
                i += 1
            while i < len(lines) and lines[i].strip():
                out.append(lines[i])
                i += 1
        else:
            i += 1
    return out


def read_results(dat: Path, n_nodes: int, n_elements: int) -> tuple[np.ndarray, np.ndarray]:
    """Displacements (n, 3) and integration-point stresses (m, 4, 6) from a ``.dat`` file."""
    text = dat.read_text()
    u_rows = _blocks(text, "displacements")
    s_rows = _blocks(text, "stresses")
    if not u_rows or not s_rows:
        raise SolverError(f"CalculiX wrote no results to {dat}; see the solver's log beside it")
    u = np.loadtxt(u_rows, ndmin=2)
    displacement = np.zeros((n_nodes, 3))
    displacement[u[:, 0].astype(np.int64) - 1] = u[:, 1:4]
    s = np.loadtxt(s_rows, ndmin=2)
    stress = np.zeros((n_elements, 4, 6))
    stress[s[:, 0].astype(np.int64) - 1, s[:, 1].astype(np.int64) - 1] = s[:, 2:8]
    return displacement, stress


def solve(mesh: TetMesh, material: Material, fixed: np.ndarray, forces: np.ndarray, ties: list[Tie] = (),
          workdir: str | os.PathLike | None = None, threads: int = 2, keep: bool = False,
          solver: str = "SPOOLES") -> Solution:
    """Write the deck, run ccx in ``workdir`` (a temporary folder unless given) and read the results.
    SolverError with the tail of ccx's output where it fails."""
    import tempfile

    ccx = find_ccx()
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="tessera-ccx-")
        workdir = tmp.name
    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    try:
        write_deck(work / "analysis.inp", mesh, material, fixed, forces, ties, solver)
        env = dict(os.environ, OMP_NUM_THREADS=str(threads), CCX_NPROC_EQUATION_SOLVER=str(threads))
        start = time.perf_counter()
        run = subprocess.run([ccx, "-i", "analysis"], cwd=work, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - start
        (work / "ccx.log").write_text(run.stdout + run.stderr)
        tail = " ".join((run.stdout + run.stderr).strip().splitlines()[-6:])
        if run.returncode != 0 or "*ERROR" in run.stdout:
            raise SolverError(f"CalculiX failed (exit {run.returncode}): {tail}")
        displacement, stress = read_results(work / "analysis.dat", len(mesh.nodes), len(mesh.elements))
        if not np.isfinite(displacement).all():
            raise SolverError("CalculiX's displacements are not finite: a part may not be held (check the fixed "
                              "region and that every part touches a fixed or bonded one)")
        return Solution(displacement, stress, seconds)
    finally:
        if tmp is not None and not keep:
            tmp.cleanup()


def von_mises(stress: np.ndarray) -> np.ndarray:
    """von Mises stress (MPa) of stresses (..., 6) ordered xx, yy, zz, xy, xz, yz."""
    xx, yy, zz, xy, xz, yz = np.moveaxis(stress, -1, 0)
    return np.sqrt(0.5 * ((xx - yy) ** 2 + (yy - zz) ** 2 + (zz - xx) ** 2) + 3.0 * (xy**2 + xz**2 + yz**2))
