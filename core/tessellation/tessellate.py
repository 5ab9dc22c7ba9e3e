"""Tessellate a surface mesh: place seeds, grow layered fields, derive cells and their dual.

``tessellate`` is the engine's front door used by the CLI, the MeshLab filters and FreeCAD.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..mesh import operators as ops
from ..mesh.growth_mesh import (GROWTH_MESHES, IRREGULAR_EDGES, UniformMesh, boundary_vertices, edge_irregularity,
                               uniform_mesh)
from . import seeds as seeding
from . import topology
from ..errors import GrowthStalled, ParameterError, TesseraError
from ..fields import FieldState, GrowthParams, GrowthProblem, Pins, get_backend, grow_fields
from ..fields.stepping import ProgressFn
from ..mesh.refine import refine_long_edges
from .warm_start import STARTS, voronoi_state

log = logging.getLogger("tessera")


@dataclass(frozen=True)
class TessellationOptions:
    """Tessellation parameters shared by the CLI, the MeshLab filters and FreeCAD properties.

    cells : number of cells (>= 1)
    placement : 'random', 'voxel' or 'lloyd' (voxel start, then Lloyd iterations)
    lloyd_iters : Lloyd iterations for placement 'lloyd'
    seed : random seed (placement 'random'); results are deterministic given it
    backend : 'auto', 'opencl' or 'numpy'
    growth_mesh : where the fields grow: 'uniform' (an isotropic remesh sized from the cell
        count, results carried back to the mesh), 'input' (the mesh with its long edges split),
        or 'auto' (uniform where the mesh's edge lengths vary more than IRREGULAR_EDGES)
    start : 'seeds' (the fields grow from the seeds) or 'voronoi' (they start from a graph
        geodesic Voronoi of the seeds with shaped bands and relax: core.tessellation.warm_start)
    """

    cells: int = 50
    placement: str = "random"
    lloyd_iters: int = 5
    seed: int = 0
    backend: str = "auto"
    growth_mesh: str = "auto"
    start: str = "seeds"

    def __post_init__(self) -> None:
        if not isinstance(self.cells, (int, np.integer)) or self.cells < 1:
            raise ParameterError(f"--cells must be an integer >= 1, got {self.cells!r}")
        if self.placement not in seeding.PLACEMENTS:
            raise ParameterError(f"--placement must be one of {', '.join(seeding.PLACEMENTS)}, got {self.placement!r}")
        if self.lloyd_iters < 0:
            raise ParameterError(f"--lloyd-iters must be >= 0, got {self.lloyd_iters}")
        if self.growth_mesh not in GROWTH_MESHES:
            raise ParameterError(f"--growth-mesh must be one of {', '.join(GROWTH_MESHES)}, got {self.growth_mesh!r}")
        if self.start not in STARTS:
            raise ParameterError(f"--start must be one of {', '.join(STARTS)}, got {self.start!r}")


class MeshContext:
    """Per-mesh data every stage reuses: the growth mesh, edges, areas, components, operators.

    The fields live on the *growth mesh*: the input mesh with edges longer than
    ``params.max_edge`` model units split (core.mesh.refine). Its first ``n_input`` vertices are the
    input vertices, in order, so per-vertex results restrict to the input by ``[:n_input]``.

    input_vertices : (n, 3) float64, mm; input_faces : (m, 3) int64
    vertices, faces : the growth mesh, (n', 3) mm and (m', 3), n' >= n
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, params: GrowthParams | None = None) -> None:
        self.input_vertices = np.asarray(vertices, dtype=np.float64)
        self.input_faces = np.asarray(faces, dtype=np.int64)
        self.params = params or GrowthParams()
        self.n_input = len(self.input_vertices)
        self.scale = self.params.target_edge / ops.mean_edge_length(self.input_vertices, self.input_faces,
                                                                    self.input_edges)
        self.vertices, self.faces = refine_long_edges(self.input_vertices, self.input_faces,
                                                      self.params.max_edge / self.scale)

    @property
    def refined(self) -> bool:
        return len(self.vertices) > self.n_input

    @cached_property
    def edges(self) -> np.ndarray:
        return self.input_edges if not self.refined else ops.edges_unique(self.faces)

    @cached_property
    def mass(self) -> np.ndarray:
        """(n,) lumped vertex areas, mm^2."""
        return ops.lumped_mass(self.vertices, self.faces)

    @cached_property
    def components(self) -> np.ndarray:
        """(n',) connected component of each growth-mesh vertex."""
        return seeding.vertex_components(len(self.vertices), self.edges)

    @cached_property
    def input_mass(self) -> np.ndarray:
        """(n,) lumped vertex areas of the input mesh, mm^2."""
        return ops.lumped_mass(self.input_vertices, self.input_faces)

    @cached_property
    def input_edges(self) -> np.ndarray:
        return ops.edges_unique(self.input_faces)

    @cached_property
    def problem(self) -> GrowthProblem:
        return GrowthProblem.build(self.vertices, self.faces, self.params, scale=self.scale)

    @cached_property
    def edge_irregularity(self) -> float:
        """std / mean of the input's edge lengths (0.07 on an icosphere, 0.4-0.9 on scans)."""
        return edge_irregularity(self.input_vertices, self.input_faces, self.input_edges)

    def uniform(self, cells: int) -> tuple[UniformMesh | None, GrowthProblem | None, str]:
        """The uniform growth mesh for ``cells`` cells, its growth problem, and why there is none
        (cached per cell count)."""
        cache = self.__dict__.setdefault("_uniform", {})
        if cells not in cache:
            mesh, why = uniform_mesh(self.input_vertices, self.input_faces, cells, self.vertices)
            problem = None if mesh is None else GrowthProblem.build(
                mesh.vertices, mesh.faces, self.params, step_from=~boundary_vertices(len(mesh.vertices), mesh.faces))
            cache[cells] = (mesh, problem, why)
        return cache[cells]


@dataclass
class Tessellation:
    """A converged tessellation and everything derived from it.

    seeds : (c,) int, the seed vertex of each cell, in cell order
    state : the fields (slot layout, see core.fields.state)
    labels : (n,) int32 cell of each vertex
    """

    context: MeshContext
    seeds: np.ndarray
    state: FieldState
    steps: int
    seconds_growth: float
    backend: str
    device: str
    growth_mesh: dict = field(default_factory=dict)

    @property
    def n_cells(self) -> int:
        return int(len(self.seeds))

    @cached_property
    def labels(self) -> np.ndarray:
        """(n',) int32 cell of each growth-mesh vertex; each cell one connected piece."""
        return topology.connected_labels(self.state.labels(), self.context.edges, self.seeds,
                                         np.arange(self.n_cells), self.state.ids, self.state.vals)

    @property
    def input_labels(self) -> np.ndarray:
        """(n,) int32 cell of each input vertex."""
        return self.labels[: self.context.n_input]

    @cached_property
    def phi(self):
        """SPEC's Phi without the base row: (c, n) csr."""
        return self.state.to_sparse(self.n_cells)

    @cached_property
    def adjacency(self) -> np.ndarray:
        """(k, 2) int adjacent cell pairs i < j."""
        return topology.cell_adjacency(self.phi, self.labels, self.context.faces, self.context.edges)

    @cached_property
    def areas(self) -> np.ndarray:
        """(c,) cell areas, mm^2."""
        return topology.cell_areas(self.labels, self.context.mass, self.n_cells)

    @cached_property
    def centroids(self) -> np.ndarray:
        """(c, 3) area-weighted cell centroids, mm."""
        return topology.cell_centroids(self.context.vertices, self.labels, self.context.mass, self.n_cells)

    @cached_property
    def dual(self) -> topology.DualMesh:
        centre = seeding.centroid_seeds(self.context.vertices, self.context.mass, self.labels, self.n_cells,
                                        self.seeds, self.context.n_input)
        return topology.DualMesh(self.context.vertices[centre], self.adjacency,
                                 topology.junctions(self.labels, self.context.faces))

    def cell_pieces(self, on_input: bool = False) -> np.ndarray:
        """(c,) connected pieces per cell (on the growth or the input mesh); all ones when valid."""
        if on_input:
            return topology.cell_components(self.input_labels, self.context.input_edges, self.n_cells)
        return topology.cell_components(self.labels, self.context.edges, self.n_cells)

    def summary(self) -> dict:
        """The CLI's JSON fields (see README)."""
        return {
            "cells": self.n_cells,
            "vertices": int(self.context.n_input),
            "faces": int(len(self.context.input_faces)),
            "growth_vertices": int(self.growth_mesh.get("vertices", len(self.context.vertices))),
            "growth_mesh": self.growth_mesh or {"kind": "input", "vertices": int(len(self.context.vertices))},
            "seeds": self.seeds.tolist(),
            "steps": int(self.steps),
            "seconds_growth": round(float(self.seconds_growth), 4),
            "backend": self.backend,
            "device": self.device,
            "adjacency": self.adjacency.tolist(),
            "junctions": len(self.dual.faces),
            "unlabelled_vertices": int((self.labels < 0).sum()),
            "cell_area_mm2": {"min": float(self.areas.min()), "max": float(self.areas.max()),
                              "cv": float(self.areas.std() / max(self.areas.mean(), 1e-300))},
        }


def _start_state(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray | None, scale: float, seeds: np.ndarray,
                 slots: int, start: str) -> tuple[FieldState, float]:
    """The state growth starts from, and the seconds it took to build (0 for 'seeds'); edges :
    the mesh's unique edges, or None to compute them (only a warm start needs them)."""
    if start != "voronoi":
        return FieldState.empty(len(vertices), slots), 0.0
    t0 = time.perf_counter()
    edges = ops.edges_unique(faces) if edges is None else edges
    state = voronoi_state(vertices * scale, faces, edges, seeds, slots)
    return state, time.perf_counter() - t0


def grow_from_seeds(context: MeshContext, seed_vertices: np.ndarray, backend,
                    progress: ProgressFn | None = None, uniform: UniformMesh | None = None,
                    uniform_problem: GrowthProblem | None = None, start: str = "seeds"
                    ) -> tuple[FieldState, int, float]:
    """Grow fields: one cell per seed vertex, on the context's growth mesh or, given ``uniform``
    (and its problem), on that mesh with the fields carried back by its barycentric transfer;
    from the seeds or (start 'voronoi') from a warm Voronoi state. Returns (state on the
    context's growth mesh, steps, seconds; building a warm state counts as growth)."""
    slots = context.params.slots
    seeds = np.asarray(seed_vertices, dtype=np.int64)
    if uniform is None:
        state, prep = _start_state(context.vertices, context.faces, context.edges, context.scale, seeds, slots, start)
        run = grow_fields(backend, context.problem, state, Pins.from_seeds(seeds), progress=progress)
        return run.state, run.steps, run.seconds + prep
    on_uniform = _nearest_distinct(uniform.vertices, context.vertices[seeds])
    state, prep = _start_state(uniform.vertices, uniform.faces, None, uniform_problem.scale,
                               on_uniform, slots, start)
    run = grow_fields(backend, uniform_problem, state, Pins.from_seeds(on_uniform), progress=progress)
    phi = (uniform.transfer @ run.state.to_sparse(len(seeds)).T).T
    carried = FieldState.from_sparse(phi, slots)
    carried.pin(Pins.from_seeds(seeds))
    return carried, run.steps, run.seconds + prep


def _nearest_distinct(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(s,) a distinct vertex (n, 3) for each point (s, 3) mm: its nearest, or for a point whose
    nearest an earlier point took (two seeds closer than an edge), the nearest one still free."""
    from scipy.spatial import cKDTree

    tree = cKDTree(vertices)
    _, near = tree.query(points)
    out = np.asarray(near, dtype=np.int64).reshape(-1)
    taken: set[int] = set()
    for i, v in enumerate(out):
        if int(v) in taken:
            k = 8
            while True:
                _, cand = tree.query(points[i], k=min(k, len(vertices)))
                free = [int(c) for c in np.atleast_1d(cand) if int(c) not in taken]
                if free or k >= len(vertices):
                    break
                k *= 4
            out[i] = free[0]
        taken.add(int(out[i]))
    return out


def choose_growth_mesh(context: MeshContext, options: "TessellationOptions"
                       ) -> tuple[UniformMesh | None, GrowthProblem | None, dict]:
    """Where the fields grow for these options, and what the report says about it."""
    wanted = options.growth_mesh == "uniform" or (
        options.growth_mesh == "auto" and context.edge_irregularity > IRREGULAR_EDGES)
    info = {"kind": "input", "vertices": int(len(context.vertices)),
            "edge_irregularity": round(context.edge_irregularity, 3)}
    if not wanted:
        return None, None, info
    mesh, problem, why = context.uniform(options.cells)
    if mesh is None:
        info["note"] = f"grown on the mesh itself: {why}"
        log.warning("Tessera: the fields grow on the mesh itself (its uneven triangles make growth slow): %s", why)
        return None, None, info
    info.update(kind="uniform", vertices=int(len(mesh.vertices)), edge_mm=round(mesh.edge_mm, 4),
                seconds_remesh=round(mesh.seconds, 3))
    log.info("growing on a uniform remesh: %d vertices, edges %.3g mm (%.2f s)", len(mesh.vertices),
             mesh.edge_mm, mesh.seconds)
    return mesh, problem, info


def initial_seeds(context: MeshContext, options: TessellationOptions) -> np.ndarray:
    """Seed vertices for the placement (before any Lloyd iteration). (c,) int."""
    n = context.n_input
    if options.cells > n:
        raise ParameterError(f"--cells {options.cells} exceeds the mesh's {n} vertices")
    comp = context.components[:n]
    if options.placement == "random":
        return seeding.random_seeds(context.input_mass, comp, options.cells, options.seed)
    return seeding.voxel_seeds(context.input_vertices, context.input_mass, comp, options.cells)


def tessellate(context: MeshContext, options: TessellationOptions, backend=None,
               progress: ProgressFn | None = None) -> Tessellation:
    """Place seeds, grow fields to equilibrium (with Lloyd iterations for placement 'lloyd')."""
    backend = backend or get_backend(options.backend)
    seeds = initial_seeds(context, options)
    uniform, uniform_problem, growth_info = choose_growth_mesh(context, options)

    start = options.start

    def grow(seed_vertices: np.ndarray) -> tuple[FieldState, int, float]:
        nonlocal start
        try:
            return grow_from_seeds(context, seed_vertices, backend, progress, uniform, uniform_problem, start)
        except GrowthStalled as stalled:
            if start == "voronoi":
                raise
            # the fronts from the seeds crawl over the mesh's smallest triangles: start where
            # they would end (a geodesic Voronoi of the seeds) and let the fields settle from there
            start = "voronoi"
            growth_info["start"] = "voronoi"
            growth_info["note_start"] = (f"started again from a geodesic Voronoi of the seeds: growth from the seeds "
                                         f"stalled ({stalled})")
            log.warning("Tessera: %s", growth_info["note_start"])
            return grow_from_seeds(context, seed_vertices, backend, progress, uniform, uniform_problem, start)

    iters = options.lloyd_iters if options.placement == "lloyd" else 0
    state, steps_total, t_total = grow(seeds)
    for _ in range(iters):
        labels = Tessellation(context, seeds, state, 0, 0.0, "", "").labels
        moved = seeding.centroid_seeds(context.vertices, context.mass, labels, len(seeds), seeds, context.n_input)
        if np.array_equal(moved, seeds):
            break
        seeds = moved
        state, steps, secs = grow(seeds)
        steps_total, t_total = steps_total + steps, t_total + secs
    tess = Tessellation(context, seeds, state, steps_total, t_total, backend.name, backend.device, growth_info)
    if (tess.labels < 0).any():
        raise TesseraError(f"{int((tess.labels < 0).sum())} vertices were left without a cell after growth")
    return tess
