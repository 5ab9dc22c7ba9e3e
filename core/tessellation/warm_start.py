"""A warm start for the growth: fields built from a geodesic Voronoi of the seeds, the band
across each border already shaped, so the growth only relaxes what is left.

Cold growth starts with the base everywhere and each seed at 1, and every front crosses its whole
cell. The layered fields' borders are neutral once two cells meet (the model has no force that
moves a border between two full cells), so the cells growth reaches are those of the fronts'
arrival: a geodesic Voronoi of the seeds up to the fronts' own metric error. A warm start gives
each vertex to its nearest seeds by graph geodesics on the unfolded edge graph
(``core.mesh.geodesic.unfolded_graph``) and sets the two nearest cells by the measured profile of
a converged border, P(s) = (1 + tanh(s / 0.2)) / 2 at a signed distance s (model units) from the
Voronoi border. Its cells are therefore a geodesic Voronoi too, with the graph's error in place
of the fronts' (BENCHMARKS.md measures both against a heat-method reference).
"""

from __future__ import annotations

import numpy as np

from ..fields import FieldState
from ..mesh.geodesic import two_nearest_seeds, unfolded_graph

#: The border profile's length (model units) and where it is cut to 0 or 1 (compact band).
PROFILE_LENGTH = 0.2
PROFILE_CUT = 1e-3
STARTS = ("seeds", "voronoi")


def band_profile(s: np.ndarray) -> np.ndarray:
    """Field value of a cell at signed distance s (model units, > 0 inside) from its border:
    (1 + tanh(s / PROFILE_LENGTH)) / 2, snapped to 0 or 1 within PROFILE_CUT. (...) float."""
    p = 0.5 * (1.0 + np.tanh(np.asarray(s, dtype=np.float64) / PROFILE_LENGTH))
    p[p < PROFILE_CUT] = 0.0
    p[p > 1.0 - PROFILE_CUT] = 1.0
    return p


def voronoi_state(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray, seeds: np.ndarray,
                  slots: int) -> FieldState:
    """The warm state: vertices (n, 3) in model units, faces (m, 3), edges (e, 2), seeds (c,)
    vertex of each cell. Each vertex holds its nearest and second-nearest cell at P(+-s), s half
    the difference of their distances; where the two sum over 1 they are scaled to 1, the rest
    is base. Seeds hold their own cell at 1."""
    near, dist = two_nearest_seeds(unfolded_graph(vertices, faces, edges), seeds)
    n = len(vertices)
    valid = near >= 0
    d = np.where(valid, dist, np.inf)
    with np.errstate(invalid="ignore"):
        half = np.where(valid[:, ::-1], (d[:, ::-1] - d) / 2.0, np.inf)   # (n, 2) distance to the border
    vals = band_profile(np.where(np.isfinite(half), half, 1e3))
    vals[~valid] = 0.0
    total = vals.sum(axis=1)
    over = total > 1.0
    vals[over] /= total[over, None]
    state = FieldState.empty(n, slots)
    order = np.argsort(-vals, axis=1, kind="stable")                   # nearest first on ties
    ids = np.take_along_axis(np.where(vals > 0, near, -1), order, axis=1)
    state.ids[:, :2] = ids
    state.vals[:, :2] = np.where(ids >= 0, np.take_along_axis(vals, order, axis=1), 0.0)
    state.base[:] = np.clip(1.0 - state.vals.sum(axis=1), 0.0, 1.0)
    state.base[state.base < 1e-12] = 0.0
    return state
