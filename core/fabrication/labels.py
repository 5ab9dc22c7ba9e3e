"""Assembly labels: number the shells along the shape so the assembly front stays small.

SPEC section 6. The shells are numbered in the order of the Fiedler vector (the eigenvector of
the second-smallest eigenvalue of the mesh Laplacian) at their seed vertices; a skeleton
junction is labelled with the numbers of the shells beside it ("12-13-17"); parts are binned
in tens ("11-20").

The Fiedler vector is computed on the input mesh itself: LOBPCG (scipy) preconditioned by a
W-cycle of a smoothed-aggregation algebraic multigrid hierarchy (pyamg) built from the Laplacian,
the constant vector deflated, started from the coarsest level's Fiedler vector refined level by
level on the way up.

Wavefront (SPEC): for a matrix whose rows are taken in a given order, the columns *active* at
row i are those with a nonzero both at or before row i and after it; the row wavefront is the
largest count over i. For the cell-border incidence (cells x borders) this is the assembly
front: the number of borders between placed and not yet placed cells, at its worst.
"""

from __future__ import annotations

import contextlib
import ctypes
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, reverse_cuthill_mckee

from ..mesh import operators as ops
from ..errors import ParameterError, TesseraError

#: Components with fewer vertices than this are solved densely (scipy.linalg.eigh).
DENSE_LIMIT = 500
#: Default relative residual ||L x - lam B x|| / (lam ||B x||) the Fiedler vector is solved to.
DEFAULT_TOL = 1e-1
#: Relative residual and iterations on the coarser levels of the cascade.
CASCADE_TOL, CASCADE_ITER = 1e-1, 20
#: AMG smoothers (pre, post): two forward, then two backward Gauss-Seidel sweeps (a symmetric
#: cycle, as LOBPCG needs; two sweeps save more iterations than they cost).
SMOOTHERS = (("gauss_seidel", {"sweep": "forward", "iterations": 2}),
             ("gauss_seidel", {"sweep": "backward", "iterations": 2}))
#: lobpcg's absolute tolerance is tol * SAFETY * (eigenvalue estimate from the coarser level,
#: which overestimates the fine one by some 20%): stopping late is cheaper than restarting.
SAFETY = 0.6
#: Cycles on each coarse problem: 2 is a W-cycle, 1 a V-cycle.
CYCLE_REPEATS = 2
LAPLACIANS = ("graph", "cotan")


# ----------------------------------------------------------------------------- Laplacian
def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ParameterError(f"vertices must be an (n, 3) array, got shape {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise ParameterError(f"faces must be an (m, 3) integer array, got shape {faces.shape} of {faces.dtype}")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ParameterError(f"faces refer to vertex {int(faces.max())} but there are only {len(vertices)} vertices")
    return vertices, faces


def _adjacency_pattern(n_vertices: int, faces: np.ndarray) -> sp.csr_matrix:
    """(n, n) boolean csr: True where two vertices share an edge; sorted indices."""
    idx = np.int32 if n_vertices < 2**31 else np.int64
    a = faces.astype(idx, copy=False).ravel()
    b = faces[:, [1, 2, 0]].astype(idx, copy=False).ravel()
    rows = np.concatenate([a, b])
    cols = np.concatenate([b, a])
    del a, b
    if np.any((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])):
        keep = rows != cols  # degenerate faces: no vertex is its own neighbour
        rows, cols = rows[keep], cols[keep]
    # boolean entries: duplicates merge by "or", and the conversion moves 1 byte an entry, not 8
    A = sp.csr_matrix((np.ones(len(rows), dtype=bool), (rows, cols)), shape=(n_vertices, n_vertices))
    A.sum_duplicates()
    return A


def mesh_adjacency(n_vertices: int, faces: np.ndarray) -> sp.csr_matrix:
    """Binary vertex adjacency of a triangle mesh: 1 where two vertices share an edge.

    faces : (m, 3) int; returns (n, n) csr float64, symmetric, zero diagonal, sorted indices.
    """
    A = _adjacency_pattern(n_vertices, faces)
    return sp.csr_matrix((np.ones(A.nnz), A.indices, A.indptr), shape=A.shape)


def _graph_laplacian(A: sp.csr_matrix) -> sp.csr_matrix:
    """Degree minus adjacency, written straight into CSR arrays from the sorted adjacency
    pattern A (twice as fast as ``diags(d) - W`` at 14M vertices, and no float copy of A)."""
    n = A.shape[0]
    deg = np.diff(A.indptr)
    row = np.repeat(np.arange(n, dtype=A.indices.dtype), deg)
    after = A.indices > row  # entries right of the diagonal move one further
    pos = np.arange(A.nnz, dtype=np.int64)
    pos += row
    pos += after
    diag = A.indptr[:-1].astype(np.int64) + np.arange(n) + (deg - np.bincount(row[after], minlength=n))
    del row, after
    indices = np.empty(A.nnz + n, dtype=A.indices.dtype)
    data = np.empty(A.nnz + n)
    indices[pos] = A.indices
    data[pos] = -1.0
    del pos
    indices[diag] = np.arange(n)
    data[diag] = deg
    return sp.csr_matrix((data, indices, A.indptr.astype(np.int64) + np.arange(n + 1)), shape=(n, n))


def mesh_laplacian(vertices: np.ndarray, faces: np.ndarray, kind: str = "graph") -> sp.csr_matrix:
    """Positive semi-definite Laplacian of a triangle mesh, ``L @ ones == 0``.

    vertices : (n, 3) float, mm; faces : (m, 3) int
    kind : 'graph' (combinatorial: degree minus adjacency; fast, what wavefront ordering is
        about) or 'cotan' (clamped cotangent weights of core.mesh.operators; geometric, pair it with
        the lumped mass matrix)
    returns : (n, n) csr float64, sorted indices
    """
    vertices, faces = _check_mesh(vertices, faces)
    if kind == "graph":
        return _graph_laplacian(_adjacency_pattern(len(vertices), faces))
    if kind == "cotan":
        return ops.stiffness(ops.cotangent_weights(vertices, faces))
    raise ParameterError(f"Laplacian kind must be one of {', '.join(LAPLACIANS)}, got {kind!r}")


BIG_MESH = 2_000_000  # vertices from which fiedler() tunes glibc's allocator for its run


@contextlib.contextmanager
def _reuse_freed_memory():
    """While the block runs, glibc keeps freed memory for reuse instead of unmapping it.

    LOBPCG and the multigrid cycle allocate fresh n-vectors every iteration; glibc serves
    blocks over 32 MB with new mappings, and faulting their pages in costs more than the
    arithmetic on them (measured: 14M vertices, 56 s -> 43 s on the 2-core VM). Afterwards the settings go
    back to glibc's defaults and the freed memory is returned. No-op where glibc is absent.
    """
    try:
        libc = ctypes.CDLL("libc.so.6")
        mallopt, malloc_trim = libc.mallopt, libc.malloc_trim
    except (OSError, AttributeError):
        yield
        return
    m_trim_threshold, m_mmap_max = -1, -4
    mallopt(m_mmap_max, 0)
    mallopt(m_trim_threshold, 2**31 - 1)
    try:
        yield
    finally:
        mallopt(m_mmap_max, 65536)
        mallopt(m_trim_threshold, 128 * 1024)
        malloc_trim(0)


# ----------------------------------------------------------------------------- Fiedler vector
@dataclass(frozen=True)
class FiedlerResult:
    """The Fiedler vector and how well it was solved.

    values : (n,) float; eigenvalue : of the largest component; residual : its relative
    residual ||L x - lam B x|| / (lam ||B x||); iterations : LOBPCG iterations (0 if dense);
    components : number of connected components of the mesh; tol : the residual asked for.
    """

    values: np.ndarray
    eigenvalue: float
    residual: float
    iterations: int
    components: int
    tol: float

    @property
    def converged(self) -> bool:
        return bool(self.residual <= self.tol)


def _require_pyamg():
    try:
        import pyamg
    except ImportError as exc:
        raise TesseraError("the Fiedler vector (assembly numbering) needs pyamg: pip install pyamg") from exc
    return pyamg


def _hierarchy(L: sp.csr_matrix, max_coarse: int = 400):
    """pyamg's smoothed-aggregation hierarchy for L, assembled from pyamg's own steps (what
    ``smoothed_aggregation_solver(L, strength=('symmetric', {'theta': 0}),
    improve_candidates=None, smooth=('jacobi', {'weighting': 'local'}))`` builds) but kept in
    CSR: pyamg forms its prolongators as 1x1-block BSR matrices whose products cost about a
    second per million vertices. With theta = 0 every connection is strong, so the matrix
    itself is the aggregation graph. Deterministic (Gershgorin-weighted Jacobi smoothing of the
    prolongator, no random spectral-radius estimate); ``_cycle`` applies it."""
    _require_pyamg()
    from pyamg.aggregation.aggregate import standard_aggregation
    from pyamg.aggregation.tentative import fit_candidates
    from pyamg.multilevel import MultilevelSolver
    from pyamg.relaxation.smoothing import change_smoothers

    omega = 4.0 / 3.0
    levels = []
    A, B = L.tocsr(), np.ones((L.shape[0], 1))
    while A.shape[0] > max_coarse and len(levels) < 20:
        agg, _ = standard_aggregation(A)
        if agg.shape[1] >= A.shape[0]:  # no coarsening possible
            break
        T, B_coarse = fit_candidates(agg, B)
        T = T.tocsr()
        gershgorin = abs(A) @ np.ones(A.shape[0])
        weight = np.divide(omega, gershgorin, out=np.zeros_like(gershgorin), where=gershgorin > 0)
        AT = (A @ T).tocsr()
        AT.data *= np.repeat(weight, np.diff(AT.indptr))  # rows scaled: omega D^-1 A T
        P = (T - AT).tocsr()
        del AT
        level = MultilevelSolver.Level()
        level.A, level.B, level.P, level.R = A, B, P, P.T.tocsr()
        levels.append(level)
        A, B = (level.R @ (A @ P)).tocsr(), B_coarse
    last = MultilevelSolver.Level()
    last.A, last.B = A, B
    levels.append(last)
    ml = MultilevelSolver(levels, coarse_solver="pinv")
    change_smoothers(ml, *SMOOTHERS)
    return ml


def _cycle(ml, start: int):
    """The preconditioner: one multigrid cycle of the hierarchy from level ``start`` down, as a
    LinearOperator. A W-cycle (each coarse problem gets two cycles: at 4M vertices 6 LOBPCG
    iterations instead of 11 for a V-cycle, for about a quarter more work per cycle), written
    out instead of ``ml.aspreconditioner('W')`` to skip the two residual norms pyamg's
    ``solve`` computes around every cycle (two extra fine-level products per iteration)."""
    from scipy.sparse.linalg import LinearOperator

    levels = ml.levels

    def cycle(k: int, b: np.ndarray, x: np.ndarray) -> None:  # improves x for A_k x = b in place
        lv = levels[k]
        if k == len(levels) - 1:
            x[:] = np.asarray(ml.coarse_solver(lv.A, b)).reshape(b.shape)
            return
        lv.presmoother(lv.A, x, b)
        coarse_b = lv.R @ (b - lv.A @ x)
        coarse_x = np.zeros_like(coarse_b)
        for _ in range(CYCLE_REPEATS):
            cycle(k + 1, coarse_b, coarse_x)
        x += lv.P @ coarse_x
        lv.postsmoother(lv.A, x, b)

    def apply(b: np.ndarray) -> np.ndarray:
        b = np.asarray(b, dtype=np.float64).ravel()
        x = np.zeros_like(b)
        cycle(start, b, x)
        return x

    n = levels[start].A.shape[0]
    return LinearOperator((n, n), matvec=apply, dtype=np.float64)


def _level_masses(ml, mass: np.ndarray) -> list[np.ndarray]:
    """Lumped mass of every level: the Galerkin mass P^T M P lumped so that it keeps the coarse
    constant (the aggregation candidate B) exact: m_coarse * B_coarse = P^T (m * B)."""
    masses = [mass]
    for lv, nxt in zip(ml.levels[:-1], ml.levels[1:]):
        masses.append(np.maximum(lv.P.T @ (masses[-1] * lv.B[:, 0]), 1e-300) / nxt.B[:, 0])
    return masses


def _relative_residual(L: sp.csr_matrix, mass: np.ndarray | None, x: np.ndarray, lam: float) -> float:
    Bx = x if mass is None else mass * x
    return float(np.linalg.norm(L @ x - lam * Bx) / max(abs(lam) * np.linalg.norm(Bx), 1e-300))


def _fiedler_dense(L: sp.csr_matrix, mass: np.ndarray | None) -> tuple[np.ndarray, float]:
    n = L.shape[0]
    if n == 1:
        return np.zeros(1), 0.0
    B = None if mass is None else np.diag(mass)
    lam, vec = sla.eigh(L.toarray(), B)
    return vec[:, 1], float(lam[1])


def _lobpcg(A: sp.csr_matrix, mass: np.ndarray | None, X: np.ndarray, lam: float | None, M, Y: np.ndarray,
            tol: float, maxiter: int) -> tuple[np.ndarray, float, float, int]:
    """LOBPCG on A x = lam B x (B = diag(mass), or I), x B-orthogonal to Y, until the relative
    residual is <= tol or maxiter iterations. lam : estimate of the eigenvalue (scales lobpcg's
    absolute tolerance) or None. Returns (X (n, 1), lam, relative residual, iterations)."""
    from scipy.sparse.linalg import lobpcg

    B = None if mass is None else sp.diags(mass)
    done, res = 0, np.inf
    while done < maxiter:
        # lobpcg's tol is absolute on B-normalised vectors: scale it by the eigenvalue estimate
        abs_tol = tol * SAFETY * lam if lam else 1e-8
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # non-convergence is checked below
            vals, X, hist = lobpcg(A, X, B=B, M=M, Y=Y, tol=abs_tol, maxiter=maxiter - done, largest=False,
                                   retResidualNormsHistory=True)
        done += max(len(hist) - 1, 1)
        lam = float(vals[0])
        res = _relative_residual(A, mass, X[:, 0], lam)
        if res <= tol:
            break
    return X, lam, res, done


def _smooth(A: sp.csr_matrix, mass: np.ndarray | None, X: np.ndarray, lam: float, steps: int = 2) -> np.ndarray:
    """Damped Jacobi steps on (A - lam B) x = 0: remove the roughness interpolation leaves."""
    d = (2.0 / 3.0) / A.diagonal()
    x = X[:, 0]
    for _ in range(steps):
        x = x - d * (A @ x - lam * (x if mass is None else mass * x))
    return x[:, None]


def _fiedler_amg(L: sp.csr_matrix, mass: np.ndarray | None, tol: float, maxiter: int,
                 seed: int) -> tuple[np.ndarray, float, float, int]:
    """Cascade up the AMG hierarchy: the coarsest level's Fiedler vector (dense), interpolated
    and refined by LOBPCG level by level (each preconditioned by the cycle below it), to the
    finest level where it is solved to ``tol``."""
    ml = _hierarchy(L)
    levels = ml.levels
    n = L.shape[0]
    masses = _level_masses(ml, np.ones(n) if mass is None else mass)
    if len(levels) == 1 or levels[-1].A.shape[0] < 3:  # no useful coarse level: random start
        X = np.random.default_rng(seed).standard_normal((n, 1))
        X, lam, res, its = _lobpcg(L, mass, X, None, _cycle(ml, 0), np.ones((n, 1)), tol, maxiter)
        return X[:, 0], lam, res, its
    x, lam = _fiedler_dense(levels[-1].A.tocsr(), masses[-1])
    X = x[:, None]
    for k in range(len(levels) - 2, -1, -1):
        B = mass if k == 0 else masses[k]
        X = _smooth(levels[k].A, B, levels[k].P @ X, lam)
        level_tol, level_iter = (tol, maxiter) if k == 0 else (max(tol, CASCADE_TOL), CASCADE_ITER)
        M = _cycle(ml, k)
        X, lam, res, its = _lobpcg(levels[k].A, B, X, lam, M, levels[k].B, level_tol, level_iter)
    return X[:, 0], lam, res, its


def _normalise(x: np.ndarray, mass: np.ndarray | None) -> np.ndarray:
    """Unit B-norm, and a sign that does not depend on the solver: negative at the first vertex
    (lowest index) whose magnitude is at least half the largest."""
    norm = np.sqrt(x @ (x if mass is None else mass * x))
    if norm > 0:
        x = x / norm
    big = np.abs(x) >= 0.5 * np.abs(x).max() if len(x) else np.zeros(0, bool)
    if big.any() and x[np.argmax(big)] > 0:
        x = -x
    return x


def fiedler(vertices: np.ndarray, faces: np.ndarray, *, kind: str = "graph", tol: float = DEFAULT_TOL,
            maxiter: int = 200, seed: int = 0) -> FiedlerResult:
    """The Fiedler vector of the mesh Laplacian, with its eigenvalue and residual.

    vertices : (n, 3) float, mm; faces : (m, 3) int
    kind : Laplacian, 'graph' (B = I) or 'cotan' (generalised problem L x = lam M x with the
        lumped mass M, normalised to mean 1)
    tol : relative residual ||L x - lam B x|| / (lam ||B x||) to reach; the default 0.1 gives,
        on a 1M-vertex capsule, 1 - cos = 2e-9 against a vector solved to 1e-6 (BENCHMARKS.md)
    maxiter : LOBPCG iterations per component at most; seed : random start where the AMG
        hierarchy has a single level
    returns : FiedlerResult; ``values`` is B-orthogonal to the constant vector (mass-weighted
        mean 0) with unit B-norm when the mesh is connected. On a mesh with several connected
        components each component's Fiedler vector is mapped affinely onto [k, k + 0.5], k the
        component's rank by vertex count (largest first, ties by lowest vertex index), so that
        sorting the values orders the components one after another; isolated vertices count
        as components of one vertex.
    """
    vertices, faces = _check_mesh(vertices, faces)
    if not (0 < tol < 1):
        raise ParameterError(f"tol must be in (0, 1), got {tol!r}")
    if maxiter < 1:
        raise ParameterError(f"maxiter must be >= 1, got {maxiter!r}")
    if len(vertices) == 0:
        raise ParameterError("the mesh has no vertices")
    # glibc's tuning is process-wide: only worth it (and only done) for the biggest meshes
    with _reuse_freed_memory() if len(vertices) >= BIG_MESH else contextlib.nullcontext():
        return _fiedler_mesh(vertices, faces, kind, tol, maxiter, seed)


def _fiedler_mesh(vertices: np.ndarray, faces: np.ndarray, kind: str, tol: float, maxiter: int,
                  seed: int) -> FiedlerResult:
    n = len(vertices)
    L = mesh_laplacian(vertices, faces, kind)
    mass = None
    if kind == "cotan":
        mass = ops.lumped_mass(vertices, faces)
        mass = np.maximum(mass, 1e-12 * max(mass.max(), 1e-300))  # isolated vertices
        mass = mass / mass.mean()
    n_comp, comp = connected_components(L, directed=False)
    if n_comp == 1:
        x, lam, res, its = _fiedler_component(L, mass, tol, maxiter, seed)
        return FiedlerResult(_normalise(x, mass), lam, res, its, 1, tol)
    sizes = np.bincount(comp, minlength=n_comp)
    first = np.full(n_comp, n, dtype=np.int64)
    np.minimum.at(first, comp, np.arange(n))
    rank = np.empty(n_comp, dtype=np.int64)
    rank[np.lexsort((first, -sizes))] = np.arange(n_comp)
    by_comp = np.argsort(comp, kind="stable")  # vertex indices grouped by component, ascending
    starts = np.concatenate([[0], np.cumsum(sizes)])
    values = np.empty(n)
    out = (np.nan, np.nan, 0)
    for c in np.argsort(rank):
        idx = by_comp[starts[c]:starts[c + 1]]
        sub = L[idx][:, idx].tocsr()
        sub_mass = None if mass is None else mass[idx]
        x, lam, res, its = _fiedler_component(sub, sub_mass, tol, maxiter, seed)
        x = _normalise(x, sub_mass)
        span = x.max() - x.min()
        values[idx] = rank[c] + (0.5 * (x - x.min()) / span if span > 0 else 0.0)
        if rank[c] == 0:
            out = (lam, res, its)
    return FiedlerResult(values, out[0], out[1], out[2], int(n_comp), tol)


def _fiedler_component(L: sp.csr_matrix, mass: np.ndarray | None, tol: float, maxiter: int,
                       seed: int) -> tuple[np.ndarray, float, float, int]:
    """(x, eigenvalue, relative residual, iterations) on one connected component."""
    if L.shape[0] < DENSE_LIMIT:
        x, lam = _fiedler_dense(L, mass)
        res = _relative_residual(L, mass, x, lam) if L.shape[0] > 1 else 0.0
        return x, lam, res, 0
    x, lam, res, its = _fiedler_amg(L, mass, tol, maxiter, seed)
    if res > tol:
        warnings.warn(f"Fiedler vector: relative residual {res:.2g} after {its} iterations (asked {tol:.2g}); "
                      "the numbering is still usable, raise maxiter for a tighter vector", RuntimeWarning,
                      stacklevel=3)
    return x, lam, res, its


def fiedler_vector(vertices: np.ndarray, faces: np.ndarray, *, kind: str = "graph", tol: float = DEFAULT_TOL,
                   maxiter: int = 200, seed: int = 0) -> np.ndarray:
    """(n,) float Fiedler vector of the mesh Laplacian; see ``fiedler`` for the parameters and
    for meshes with several connected components."""
    return fiedler(vertices, faces, kind=kind, tol=tol, maxiter=maxiter, seed=seed).values


# ----------------------------------------------------------------------------- orders and numbers
def spectral_order(values: np.ndarray) -> np.ndarray:
    """(c,) int permutation sorting ``values`` ascending (stable: ties keep index order);
    ``order[k]`` is the item placed k-th."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or not np.all(np.isfinite(values)):
        raise ParameterError("values must be a 1-D array of finite numbers")
    return np.argsort(values, kind="stable")


def seed_values(values: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """(c,) the per-vertex ``values`` (n,) at the seed vertices ``seeds`` (c,) int."""
    seeds = np.asarray(seeds)
    if seeds.ndim != 1 or not np.issubdtype(seeds.dtype, np.integer):
        raise ParameterError(f"seeds must be a 1-D array of vertex indices, got shape {seeds.shape} of {seeds.dtype}")
    if len(seeds) and (seeds.min() < 0 or seeds.max() >= len(values)):
        raise ParameterError(f"seed vertex {int(seeds.max())} is out of range: the mesh has {len(values)} vertices")
    return np.asarray(values)[seeds]


def numbers_from_order(order: np.ndarray) -> np.ndarray:
    """(c,) int shell numbers 1..c: the item ``order[k]`` gets number k + 1."""
    order = np.asarray(order)
    numbers = np.empty(len(order), dtype=np.int64)
    numbers[order] = np.arange(1, len(order) + 1)
    return numbers


def shell_numbers(values: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """(c,) int: shell number (1..c) of each cell, in the order of the per-vertex Fiedler
    ``values`` (n,) at the cells' seed vertices ``seeds`` (c,) int; ties by cell index."""
    return numbers_from_order(spectral_order(seed_values(values, seeds)))


# ----------------------------------------------------------------------------- wavefront
def wavefront(matrix) -> int:
    """Row wavefront of a matrix (rows in their given order): max over rows i of the number of
    columns with a nonzero both in some row <= i and in some row > i. Dense or scipy sparse."""
    A = sp.csc_matrix(matrix)
    A.eliminate_zeros()
    n_rows = A.shape[0]
    if A.nnz == 0 or n_rows < 2:
        return 0
    A.sort_indices()
    counts = np.diff(A.indptr)
    has = counts > 0
    starts = A.indptr[:-1][has]
    first = A.indices[starts]
    last = A.indices[starts + counts[has] - 1]
    # column j is active for rows first[j] <= i < last[j]
    delta = np.bincount(first, minlength=n_rows + 1) - np.bincount(last, minlength=n_rows + 1)
    return int(np.cumsum(delta)[:n_rows].max())


def column_wavefront(matrix) -> int:
    """Column wavefront: the row wavefront of the transpose."""
    return wavefront(sp.csr_matrix(matrix).T)


def border_incidence(pairs: np.ndarray, n_cells: int) -> sp.csr_matrix:
    """(n_cells, k) binary incidence of cells and their borders (adjacent pairs (k, 2) int)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= n_cells):
        raise ParameterError(f"adjacent pairs refer to cell {int(pairs.max())} but there are {n_cells} cells")
    k = len(pairs)
    return sp.csr_matrix((np.ones(2 * k), (pairs.T.ravel(), np.tile(np.arange(k), 2))), shape=(n_cells, k))


def pairs_of(adjacency) -> np.ndarray:
    """(k, 2) int pairs i < j of a symmetric adjacency matrix (dense or sparse)."""
    A = sp.triu(sp.coo_matrix(adjacency), k=1).tocoo()
    A.eliminate_zeros()
    return np.stack([A.row, A.col], axis=1).astype(np.int64)


def wavefront_of_order(incidence, order: np.ndarray) -> int:
    """Row wavefront of ``incidence`` (rows = items, e.g. border_incidence or the mesh's vertex-
    face incidence) with its rows taken in ``order`` ((r,) permutation, order[k] placed k-th)."""
    A = sp.csr_matrix(incidence)
    order = np.asarray(order)
    if sorted(order.tolist()) != list(range(A.shape[0])):
        raise ParameterError(f"order must be a permutation of 0..{A.shape[0] - 1}")
    return wavefront(A[order])


@dataclass(frozen=True)
class OrderComparison:
    """Assembly-front wavefronts of three orders of the same cells (smaller is better)."""

    spectral: int
    random: int
    rcm: int

    def to_dict(self) -> dict:
        return {"spectral": self.spectral, "random": self.random, "rcm": self.rcm}


def compare_orders(pairs: np.ndarray, values: np.ndarray, *, seed: int = 0) -> OrderComparison:
    """Wavefront of the cell-border incidence in the spectral order (sorted ``values`` (c,),
    e.g. seed_values of the Fiedler vector), a random order (numpy default_rng(seed)) and the
    reverse Cuthill-McKee order (scipy) of the cell adjacency ``pairs`` (k, 2)."""
    values = np.asarray(values, dtype=np.float64)
    c = len(values)
    inc = border_incidence(pairs, c)
    adj = (inc @ inc.T).tocsr()
    rcm = reverse_cuthill_mckee(adj, symmetric_mode=True)
    rnd = np.random.default_rng(seed).permutation(c)
    return OrderComparison(wavefront_of_order(inc, spectral_order(values)), wavefront_of_order(inc, rnd),
                           wavefront_of_order(inc, rcm))


# ----------------------------------------------------------------------------- label text
def junction_label(numbers) -> str:
    """Label of a skeleton junction from the shell numbers beside it: distinct numbers
    ascending, joined by '-' (``[17, 12, 13] -> "12-13-17"``)."""
    nums = sorted({int(x) for x in np.asarray(numbers).ravel()})
    if not nums:
        raise ParameterError("a junction label needs at least one shell number")
    if nums[0] < 1:
        raise ParameterError(f"shell numbers start at 1, got {nums[0]}")
    return "-".join(str(x) for x in nums)


def junction_labels(junctions, numbers: np.ndarray) -> list[str]:
    """Labels of junctions given as tuples of cell indices (core.tessellation.topology.junctions), with
    ``numbers`` (c,) the shell number of each cell."""
    numbers = np.asarray(numbers)
    return [junction_label(numbers[list(j)]) for j in junctions]


def bin_of(number: int, size: int = 10) -> str:
    """Bin of a part number: parts go in bins of ``size`` ("1-10", "11-20", ...)."""
    if size < 1:
        raise ParameterError(f"bin size must be >= 1, got {size}")
    if int(number) != number or number < 1:
        raise ParameterError(f"part numbers start at 1, got {number!r}")
    lo = (int(number) - 1) // size * size + 1
    return f"{lo}-{lo + size - 1}"
