"""The growth problem: a mesh's operators in normalised model units, ready for a backend."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..mesh import operators as ops
from .params import GrowthParams


@dataclass(frozen=True)
class GrowthProblem:
    """Operators of one mesh for field growth, in model units (mm times ``scale``).

    weights : (n, n) csr float64, cotangent edge weights (positive, zero diagonal)
    degree : (n,) float64, row sums of ``weights``
    implicit_degree : (n,) float64, the part of each vertex's own Laplacian term stepped
        implicitly: degree beyond lambda_ref * mass / 2 (zero on all but the stiffest vertices,
        which are therefore stepped exactly as explicit Euler)
    mass : (n,) float64, lumped vertex areas in model units^2
    scale : model units per mm, chosen so the mean edge length equals params.target_edge
    lambda_max : largest eigenvalue of mass^-1 (diag(degree) - weights)
    dt : time step; dt * (mu / 2) * a^2 * lambda_ref == params.cfl, where lambda_ref is
        lambda_max or, when smaller, the stiffness_quantile of the per-vertex bound
        2 degree / mass: a handful of sliver triangles then no longer dictate the step for the
        whole mesh (their vertices are stepped semi-implicitly, see numpy_backend)
    """

    weights: sp.csr_matrix
    degree: np.ndarray
    implicit_degree: np.ndarray
    mass: np.ndarray
    scale: float
    lambda_max: float
    dt: float
    params: GrowthParams

    @property
    def n_vertices(self) -> int:
        return self.weights.shape[0]

    @classmethod
    def build(cls, vertices: np.ndarray, faces: np.ndarray, params: GrowthParams | None = None,
              scale: float | None = None, step_from: np.ndarray | None = None) -> "GrowthProblem":
        """vertices : (n, 3) float, mm; faces : (m, 3) int; scale : model units per mm
        (default: target_edge / mean edge length); step_from : (n,) bool, the vertices whose
        stiffness quantile sets the time step (default all; a remesh's fixed rim, fine where the
        input's rim is fine, is left out so that it is stepped semi-implicitly instead)."""
        params = params or GrowthParams()
        if scale is None:
            scale = params.target_edge / ops.mean_edge_length(vertices, faces)
        v = np.asarray(vertices, dtype=np.float64) * scale
        W = ops.cotangent_weights(v, faces, clamp=True)
        W.sort_indices()
        degree = np.asarray(W.sum(axis=1)).ravel()
        mass = ops.lumped_mass(v, faces)
        mass = np.maximum(mass, 1e-12 * max(float(mass.mean()), 1e-30))
        lam = ops.largest_eigenvalue(ops.stiffness(W), mass)
        stiffness = 2.0 * degree / mass
        if step_from is not None and np.any(step_from):
            stiffness = stiffness[step_from]
        lam_ref = min(lam, float(np.quantile(stiffness, params.stiffness_quantile)))
        dt = params.cfl / (0.5 * params.mu * params.gradient**2 * lam_ref)
        implicit = np.maximum(degree - 0.5 * lam_ref * mass, 0.0)
        return cls(W, degree, implicit, mass, float(scale), lam, float(dt), params)

    def restrict(self, vertices: np.ndarray) -> "GrowthProblem":
        """The problem on a vertex subset (sorted (k,) int), same scale and time step.

        Degrees stay those of the whole mesh, so vertices whose neighbours are all in the
        subset step exactly as on the whole mesh; the others must be held fixed.
        """
        W = self.weights[vertices][:, vertices].tocsr()
        W.sort_indices()
        return GrowthProblem(W, self.degree[vertices], self.implicit_degree[vertices], self.mass[vertices], self.scale, self.lambda_max, self.dt,
                             self.params)

