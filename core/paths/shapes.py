"""Generated open surfaces for the paths tests and benchmark (mm, z up, base loop at z = 0).

``cylinder`` and ``vase`` are surfaces of revolution on a regular grid; ``y_branch`` (a trunk
forking into two arms) and ``handle`` (a trunk splitting into two arms that join again, genus
1) are the zero set of a smooth union of capsules, polygonised by surface nets (one vertex per
grid cell that the surface crosses, a quad per crossed grid edge), projected onto the surface and
cut open by planes at the base and at each end with ``core.geometry.isolines.split_by_level``.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..geometry.isolines import split_by_level

Mesh = tuple[np.ndarray, np.ndarray]


def _grid_tube(radius: np.ndarray, z: np.ndarray, around: int) -> Mesh:
    """A tube over rings at heights z (k,) with radii radius (k,), ``around`` vertices a ring;
    faces wound outwards."""
    th = np.linspace(0, 2 * np.pi, around, endpoint=False)
    k = len(z)
    shift = (np.arange(k) % 2)[:, None] * (np.pi / around)  # staggered rings: near-equilateral triangles
    T = th[None, :] + shift
    V = np.stack([radius[:, None] * np.cos(T), radius[:, None] * np.sin(T), np.repeat(z[:, None], around, 1)], -1)
    idx = np.arange(k * around).reshape(k, around)
    a, b = idx[:-1], np.roll(idx[:-1], -1, axis=1)
    c, d = idx[1:], np.roll(idx[1:], -1, axis=1)
    even = (np.arange(k - 1) % 2 == 0)[:, None]
    # split each quad along the diagonal that follows the stagger
    f1 = np.where(even[..., None], np.stack([a, b, c], -1), np.stack([a, b, d], -1))
    f2 = np.where(even[..., None], np.stack([b, d, c], -1), np.stack([a, d, c], -1))
    F = np.concatenate([f1.reshape(-1, 3), f2.reshape(-1, 3)])
    return V.reshape(-1, 3), F.astype(np.int64)


def cylinder(radius: float = 20.0, height: float = 60.0, edge: float = 1.0) -> Mesh:
    """An open cylinder (no caps), axis z from 0 to ``height`` mm, edges about ``edge`` mm."""
    around = max(12, int(round(2 * np.pi * radius / edge)))
    rings = max(2, int(round(height / (edge * np.sqrt(3) / 2))) + 1)
    z = np.linspace(0.0, height, rings)
    return _grid_tube(np.full(rings, float(radius)), z, around)


def vase(height: float = 100.0, edge: float = 1.5) -> Mesh:
    """An open vase (no caps): radius 25 + 8 sin(...) mm bulging over ``height`` mm."""
    rings = max(2, int(round(height / (edge * np.sqrt(3) / 2))) + 1)
    z = np.linspace(0.0, height, rings)
    r = 25.0 + 8.0 * np.sin(np.pi * z / height * 1.5) - 4.0 * (z / height) ** 2
    around = max(12, int(round(2 * np.pi * r.max() / edge)))
    return _grid_tube(r, z, around)


# ---------------------------------------------------------------------------------------------
# implicit tubes


def _capsules_sdf(points: np.ndarray, segments: np.ndarray, radii: np.ndarray, blend: float) -> np.ndarray:
    """Smooth union (quadratic smooth min, width ``blend`` mm) of capsule distances. points
    (p, 3); segments (s, 2, 3); radii (s,). Returns (p,) signed distance-like values, mm."""
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    out = np.full(len(points), np.inf)
    for i in range(len(segments)):
        ap = points - a[i]
        t = np.clip(ap @ ab[i] / (ab[i] @ ab[i]), 0.0, 1.0)
        d = np.linalg.norm(ap - t[:, None] * ab[i], axis=1) - radii[i]
        h = np.clip(blend - np.abs(out - d), 0.0, None) / blend
        out = np.minimum(out, d) - h * h * blend / 4
    return out


def _surface_nets(sdf, lo: np.ndarray, hi: np.ndarray, step: float) -> Mesh:
    """Polygonise ``sdf(points (p, 3)) -> (p,)``'s zero set in the box [lo, hi] at grid ``step``
    mm. Returns vertices (n, 3) and triangles (m, 3), outward (towards sdf > 0)."""
    shape = np.ceil((hi - lo) / step).astype(int) + 1
    axes = [lo[k] + step * np.arange(shape[k]) for k in range(3)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    val = sdf(G).reshape(shape)
    inside = val < 0
    nx, ny, nz = shape
    # cells crossed by the surface
    cell_shape = shape - 1
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    cin = np.stack([inside[i:i + nx - 1, j:j + ny - 1, k:k + nz - 1] for i, j, k in corners], -1)
    crossed = cin.any(-1) & ~cin.all(-1)
    cell_id = -np.ones(cell_shape, dtype=np.int64)
    cell_id[crossed] = np.arange(int(crossed.sum()))
    # vertex per crossed cell: the mean of its edges' zero crossings
    cidx = np.argwhere(crossed)
    acc = np.zeros((len(cidx), 3))
    cnt = np.zeros(len(cidx))
    edges = [(c0, c1) for c0 in range(8) for c1 in range(c0 + 1, 8)
             if np.abs(corners[c0] - corners[c1]).sum() == 1]
    for c0, c1 in edges:
        p0 = cidx + corners[c0]
        p1 = cidx + corners[c1]
        v0 = val[tuple(p0.T)]
        v1 = val[tuple(p1.T)]
        x = (v0 < 0) != (v1 < 0)
        t = v0[x] / (v0[x] - v1[x])
        acc[x] += (p0[x] + t[:, None] * (p1[x] - p0[x]))
        cnt[x] += 1
    verts = lo + step * acc / cnt[:, None]
    quads = []
    for axis in range(3):
        # grid edges along `axis` that cross: the four cells around each
        sl0 = [slice(None)] * 3
        sl1 = [slice(None)] * 3
        sl0[axis] = slice(0, shape[axis] - 1)
        sl1[axis] = slice(1, shape[axis])
        cross = inside[tuple(sl0)] != inside[tuple(sl1)]
        e = np.argwhere(cross)
        flip = inside[tuple(sl0)][cross]     # inside at the lower end: surface faces +axis
        o1, o2 = [k for k in range(3) if k != axis]
        ok = (e[:, o1] >= 1) & (e[:, o2] >= 1) & (e[:, o1] < shape[o1] - 1) & (e[:, o2] < shape[o2] - 1)
        e, flip = e[ok], flip[ok]
        def cell(d1: int, d2: int) -> np.ndarray:
            c = e.copy()
            c[:, o1] -= d1
            c[:, o2] -= d2
            return cell_id[tuple(c.T)]
        q = np.stack([cell(1, 1), cell(0, 1), cell(0, 0), cell(1, 0)], 1)
        if axis == 1:  # (o1, o2) = (x, z): counter-clockwise there faces -y
            flip = ~flip
        q = np.where(flip[:, None], q, q[:, ::-1])
        quads.append(q)
    Q = np.concatenate(quads)
    Q = Q[(Q >= 0).all(1)]
    # split each quad along its shorter diagonal
    d02 = np.linalg.norm(verts[Q[:, 0]] - verts[Q[:, 2]], axis=1)
    d13 = np.linalg.norm(verts[Q[:, 1]] - verts[Q[:, 3]], axis=1)
    s = d02 <= d13
    F = np.concatenate([np.where(s[:, None], Q[:, [0, 1, 2]], Q[:, [0, 1, 3]]),
                        np.where(s[:, None], Q[:, [0, 2, 3]], Q[:, [1, 2, 3]])])
    return verts, F.astype(np.int64)


def _project(sdf, vertices: np.ndarray, iterations: int = 4, h: float = 1e-4) -> np.ndarray:
    """Newton steps of the vertices onto sdf's zero set along its finite-difference gradient."""
    v = vertices.copy()
    for _ in range(iterations):
        f = sdf(v)
        g = np.stack([(sdf(v + h * e) - f) / h for e in np.eye(3)], 1)
        v -= (f / np.maximum((g * g).sum(1), 1e-12))[:, None] * g
    return v


def _relax(vertices: np.ndarray, faces: np.ndarray, sdf, iterations: int = 3) -> np.ndarray:
    """Uniform Laplacian relaxation of the vertices, projected back onto the surface each time."""
    n = len(vertices)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    A = coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)).tocsr()
    A.data[:] = 1.0
    deg = np.asarray(A.sum(1)).ravel()
    v = vertices
    for _ in range(iterations):
        v = _project(sdf, 0.5 * v + 0.5 * (A @ v) / deg[:, None])
    return v


def _keep(vertices: np.ndarray, faces: np.ndarray, keep_face: np.ndarray) -> Mesh:
    """The faces where keep_face, the largest connected piece, vertices renumbered."""
    f = faces[keep_face]
    n = len(vertices)
    m = len(f)
    # face connectivity through shared vertices: components by vertex-face graph
    rows = np.repeat(np.arange(m), 3)
    G = coo_matrix((np.ones(3 * m), (rows, f.ravel() + m)), shape=(m + n, m + n))
    _, lab = connected_components(G, directed=False)
    flab = lab[:m]
    big = np.bincount(flab).argmax()
    f = f[flab == big]
    used = np.unique(f)
    remap = -np.ones(n, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[f]


def _cut_open(vertices: np.ndarray, faces: np.ndarray, planes: list[tuple[np.ndarray, np.ndarray, float]]) -> Mesh:
    """Cut away what lies beyond each plane (point, outward normal, reach: only within ``reach``
    mm of the point counts), exactly along the plane."""
    v, f = vertices, faces
    for point, normal, reach in planes:
        normal = normal / np.linalg.norm(normal)
        s = (v - point) @ normal
        near = np.linalg.norm((v - point) - s[:, None] * normal, axis=1) < reach
        s = np.where(near | (s < 0), s, -1.0)
        split = split_by_level(v, f, s, 0.0, snap=0.1)
        v, f = _keep(split.vertices, split.faces, ~split.above)
    return v, f


def _implicit(segments: np.ndarray, radii: np.ndarray, blend: float, step: float,
              planes: list[tuple[np.ndarray, np.ndarray, float]]) -> Mesh:
    sdf = lambda p: _capsules_sdf(p, segments, radii, blend)  # noqa: E731
    pts = segments.reshape(-1, 3)
    pad = radii.max() + blend + 2 * step
    lo, hi = pts.min(0) - pad - 0.371 * step, pts.max(0) + pad  # off the grid's planes: no ties
    v, f = _surface_nets(sdf, lo, hi, step)
    v = _relax(v, f, sdf)
    return _cut_open(v, f, planes)


def y_branch(step: float = 1.4, radius: float = 10.0) -> Mesh:
    """A trunk of ``radius`` mm from z = 0 forking at z = 45 into two arms of unequal length and
    lean (tips at (-28, 0, 100) and (22, 0, 88) mm), all three ends open (cut by planes)."""
    fork = np.array([0.0, 0.0, 45.0])
    tips = [np.array([-28.0, 0.0, 100.0]), np.array([22.0, 0.0, 88.0])]
    segs = [[[0, 0, -10.0], fork]] + [[fork, fork + 1.25 * (t - fork)] for t in tips]
    planes = [(np.array([0, 0, 0.0]), np.array([0, 0, -1.0]), 3 * radius)]
    planes += [(t, (t - fork), 2 * radius) for t in tips]
    return _implicit(np.array(segs, dtype=float), np.full(3, radius), 0.8 * radius, step, planes)


def handle(step: float = 1.4, radius: float = 9.0) -> Mesh:
    """A trunk from z = 0 that splits at z = 35 into two arms of unequal span which join again at
    z = 85, then a neck to z = 110: open at both ends, one handle (genus 1)."""
    low, high = np.array([0, 0, 35.0]), np.array([0, 0, 85.0])
    left, right = np.array([-26.0, 0, 60.0]), np.array([16.0, 0, 60.0])
    segs = [[[0, 0, -10.0], low], [low, left], [left, high], [low, right], [right, high], [high, [0, 0, 125.0]]]
    planes = [(np.array([0, 0, 0.0]), np.array([0, 0, -1.0]), 3 * radius),
              (np.array([0, 0, 110.0]), np.array([0, 0, 1.0]), 3 * radius)]
    return _implicit(np.array(segs, dtype=float), np.full(6, radius), 0.8 * radius, step, planes)


SHAPES = {"cylinder": cylinder, "vase": vase, "y": y_branch, "handle": handle}
