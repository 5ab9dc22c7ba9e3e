"""Solids from surface patches: a patch offset inward between two depths, closed by side walls.

A *slab* is the region between a surface patch moved inward along the vertex normals by
``top`` and by ``bottom`` millimetres: the top and bottom copies of the patch plus a wall
along each boundary loop. On a closed, outward-oriented mesh the slab is a closed, oriented
solid as long as the depth stays below the local radius of curvature (checked afterwards by
``check_solid``, which uses manifold3d).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .distance import TriangleDistance
from ..errors import TesseraError


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (m, 3) of the faces (m, 3) by their winding, and their areas (m,) mm^2."""
    cross = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    double = np.linalg.norm(cross, axis=1)
    return cross / np.maximum(double, 1e-300)[:, None], 0.5 * double


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals. vertices : (n, 3) mm; faces : (m, 3); returns (n, 3)."""
    fn = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(length, 1e-300)


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Directed edges (a, b) used by one face only, in that face's orientation. (k, 2)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    if len(e) == 0:
        return e.reshape(0, 2)
    n = int(e.max()) + 1
    key = np.minimum(e[:, 0], e[:, 1]).astype(np.int64) * n + np.maximum(e[:, 0], e[:, 1])
    order = np.argsort(key)
    same = key[order][1:] == key[order][:-1]           # neighbours in sorted order: a shared edge
    shared = np.zeros(len(key), dtype=bool)
    shared[order[1:][same]] = True
    shared[order[:-1][same]] = True
    return e[~shared]


WELD = 1e-4  # mm: shorter edges are collapsed after a boolean (an STL would merge their ends)
SEPARATE = 1e-3  # mm a vertex moves off another at the same float32 point (far above float32's 3e-5 at 300 mm)


def _float32_points(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's (k, 3) float32 point, numbered: (k,) its point's number, (points,) how many
    vertices share each point (an STL keeps float32: a reader merges them)."""
    rows = np.ascontiguousarray(vertices, dtype=np.float32).view(np.dtype((np.void, 12))).ravel()
    _, inverse, counts = np.unique(rows, return_inverse=True, return_counts=True)
    return inverse.ravel(), counts


def float32_coincident(vertices: np.ndarray) -> np.ndarray:
    """(k,) bool: the vertices (k, 3) mm that share their float32 point with another one."""
    inverse, counts = _float32_points(vertices)
    return counts[inverse] > 1


def reads_closed_as_stl(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Whether the mesh (k, 3) mm, (f, 3) stays closed and consistently oriented once its vertices
    are merged by float32 position, as an STL reader merges them (faces left with a repeated
    vertex dropped): every directed edge once, and its reverse once."""
    f = _float32_points(vertices)[0][faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]).astype(np.int64)
    n = int(e.max(initial=0)) + 1
    key, back = np.sort(e[:, 0] * n + e[:, 1]), np.sort(e[:, 1] * n + e[:, 0])
    return bool(len(f)) and bool(np.all(key[1:] != key[:-1])) and np.array_equal(key, back)


def separate_coincident(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The vertices (k, 3) mm of a closed mesh (faces (f, 3)) with every vertex that shares its
    float32 point with another moved SEPARATE mm (at most a quarter of its shortest edge) towards
    the centre of its own faces: where a boolean left two sheets touching at a point or along an
    edge (distinct vertices, one position), the sheets part by a micrometre instead of fusing into
    a non-manifold vertex or edge when the STL is read. Returns the input where none coincide."""
    shared = np.flatnonzero(float32_coincident(vertices))
    if len(shared) == 0:
        return vertices
    v = np.asarray(vertices, dtype=np.float64)
    corners = v[faces]
    centre, count = np.zeros_like(v), np.zeros(len(v))
    shortest = np.full(len(v), np.inf)
    lengths = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2)       # (f, 3): edge k ends at corner k
    face_centre = corners.mean(axis=1)
    for k in range(3):
        np.add.at(centre, faces[:, k], face_centre)
        np.add.at(count, faces[:, k], 1.0)
        np.minimum.at(shortest, faces[:, k], np.minimum(lengths[:, k], lengths[:, (k + 1) % 3]))
    towards = centre[shared] / np.maximum(count[shared], 1.0)[:, None] - v[shared]
    step = np.minimum(SEPARATE, 0.25 * shortest[shared])
    out = v.copy()
    out[shared] += towards / np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-300) * step[:, None]
    return out


def slab(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, top: float, bottom: float) -> tuple[np.ndarray, np.ndarray]:
    """The solid between the patch ``faces`` offset inward by ``top`` and by ``bottom`` (mm, top < bottom).

    vertices, normals : (n, 3) of the whole mesh (the patch uses a subset); faces : (m, 3).
    returns : vertices (2k, 3) mm and faces (f, 3) of a closed solid, outward oriented.
    """
    if not bottom > top:
        raise TesseraError(f"a slab needs bottom depth > top depth, got {top} and {bottom}")
    return slab_between(vertices, faces, -top * normals, -bottom * normals)


def slab_between(vertices: np.ndarray, faces: np.ndarray, top: np.ndarray, bottom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The solid between two displaced copies of the patch ``faces``: ``vertices + top`` (its outer
    side) and ``vertices + bottom`` (its inner side), closed by a wall along each boundary loop.

    vertices, top, bottom : (n, 3) mm of the whole mesh; faces : (m, 3) outward oriented.
    returns : vertices (2k, 3) mm and faces (f, 3) of a closed solid, outward oriented.
    """
    used, local = np.unique(faces, return_inverse=True)
    local = local.reshape(faces.shape)
    k = len(used)
    p = vertices[used]
    v = np.concatenate([p + top[used], p + bottom[used]])
    walls = boundary_edges(local)
    a, b = walls[:, 0], walls[:, 1]
    f = np.concatenate([
        local,                                   # top: as the surface, facing out
        local[:, ::-1] + k,                      # bottom: reversed, facing in
        np.stack([a, a + k, b + k], axis=1),     # walls, facing away from the patch
        np.stack([a, b + k, b], axis=1),
    ])
    return v, f.astype(np.int64)


def convex_radius(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(n,) smallest radius of curvature (mm) over each vertex's edges where the surface bends away
    from its normal (inf where it does not): an inward offset deeper than this folds over itself.

    For an edge e from v the sphere tangent at v through the neighbour has radius |e|^2 / (2 |n.e|).
    """
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    d = vertices[e[:, 1]] - vertices[e[:, 0]]
    drop = -np.einsum("ij,ij->i", normals[e[:, 0]], d)
    radius = np.where(drop > 0, np.einsum("ij,ij->i", d, d) / (2 * np.maximum(drop, 1e-300)), np.inf)
    out = np.full(len(vertices), np.inf)
    np.minimum.at(out, e[:, 0], radius)
    return out


MAX_MITER = 2.0  # the clearance below a shell is lengthened by at most this factor at sharp vertices


def offset_directions(vertices: np.ndarray, faces: np.ndarray, smoothing: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Inward offset directions: unit (n, 3) and the mitre (n,) >= 1.

    A vertex moved by ``depth * miter * direction`` keeps every incident face at least ``depth``
    below its plane (miter = 1 / min over the faces of d . n_f, capped at MAX_MITER); offsetting
    a whole depth by the mitre would fold noisy surfaces, so callers mitre only the gaps they need
    to guarantee. ``smoothing`` (mm): the normals are averaged over about that radius first, so
    that bumps smaller than the depth (scan noise) do not fold the offset over. vertices (n, 3) mm.
    """
    n = vertex_normals(vertices, faces)
    if smoothing > 0:
        h = float(np.median(np.linalg.norm(vertices[faces[:, 0]] - vertices[faces[:, 1]], axis=1)))
        n = _unit(_average(_averaging(len(vertices), faces), n, int(min(200, np.ceil((smoothing / max(h, 1e-12)) ** 2)))))
    fn = _unit(np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]))
    cos = np.ones(len(vertices))
    for k in range(3):
        np.minimum.at(cos, faces[:, k], np.einsum("ij,ij->i", n[faces[:, k]], fn))
    return -n, 1.0 / np.clip(cos, 1.0 / MAX_MITER, 1.0)


def face_components(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(m,) the connected piece of each face (faces sharing a vertex are connected), numbered 0, 1, ..."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    if not len(faces):
        return np.zeros(0, dtype=np.int64)
    graph = sp.coo_matrix((np.ones(2 * len(faces)), (faces[:, :2].ravel(), faces[:, 1:].ravel())),
                          shape=(n_vertices, n_vertices))   # two edges join a face's three corners
    return np.unique(connected_components(graph, directed=False)[1][faces[:, 0]], return_inverse=True)[1].ravel()


UNTANGLE_ROUNDS = 4  # rounds of untangle (a patch grows by a ring of faces per round) before it gives up


def untangle(points: np.ndarray, reference: np.ndarray, faces: np.ndarray, most: float = 0.1
             ) -> tuple[np.ndarray, np.ndarray]:
    """``points`` (n, 3) mm, an offset copy of ``reference`` (n, 3) mm, with every face of ``faces``
    (k, 3) that turned over (its normal reversed against the reference's) mended. Each connected
    patch of such faces, seen along its mean normal m, takes one common offset across m (the
    mean of its corners'), so its outline keeps the reference's; along m each corner takes the
    patch's mean depth, or its own where deeper (the room under a shell is not given up). A patch
    grows by the faces that turn over beside it until none does; a patch whose mend would move a
    corner more than ``most`` mm (a fold wider than a sliver) is left as it was. Per-vertex offsets (mitres,
    compression, directions aligned to a border) are not affine across a face, so a sliver beside
    an isoline can turn over although its parent face does not. Returns the points and (k,) bool
    the faces still turned over (the points as given where mending would turn more)."""
    if not len(faces):
        return points, np.zeros(0, dtype=bool)
    offset = points - reference
    r0, r1, r2 = (reference[faces[:, k]] for k in range(3))
    n0 = np.cross(r1 - r0, r2 - r0)

    def turned(p: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]]), n0) < 0

    def per_group(groups: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.stack([np.bincount(groups, weights=values[:, k]) for k in range(values.shape[1])], axis=1)

    bad = turned(points)
    patch = np.zeros(len(faces), dtype=bool)
    out, n = points, len(points)
    given_up = np.zeros(n, dtype=bool)
    for _ in range(UNTANGLE_ROUNDS):
        if not bad.any():
            break
        patch |= bad
        f = faces[patch]
        face_group = face_components(f, n)
        corners, first = np.unique(f.ravel(), return_index=True)
        groups = np.repeat(face_group, 3)[first]                     # each corner's patch
        m = _unit(per_group(face_group, n0[patch]))[groups]         # (c, 3) each corner's patch normal
        depth = np.einsum("ij,ij->i", offset[corners], m)
        across = offset[corners] - depth[:, None] * m
        count = np.bincount(groups)
        level = np.maximum(depth, (np.bincount(groups, weights=depth) / count)[groups])
        mended = reference[corners] + (per_group(groups, across) / count[:, None])[groups] + level[:, None] * m
        far = np.zeros(len(count), dtype=bool)
        np.logical_or.at(far, groups, np.linalg.norm(mended - points[corners], axis=1) > most)
        keep = ~far[groups]
        out = points.copy()
        out[corners[keep]] = mended[keep]
        bad = turned(out)
        given_up[corners[~keep]] = True
        bad &= ~given_up[faces].any(axis=1)
        patch &= ~given_up[faces].any(axis=1)
    left, first = turned(out), turned(points)
    return (out, left) if left.sum() <= first.sum() else (points, first)


def _averaging(nv: int, faces: np.ndarray):
    """(nv, nv) sparse operator: each vertex's value -> the mean over it and its edge neighbours."""
    import scipy.sparse as sp

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    adj = sp.csr_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(nv, nv))
    adj.data[:] = 1.0
    return sp.diags(1.0 / (np.asarray(adj.sum(axis=1)).ravel() + 1.0)) @ (adj + sp.identity(nv))


def _average(step, values: np.ndarray, times: int, mask: np.ndarray | None = None) -> np.ndarray:
    """``values`` (n, k) averaged ``times`` times by ``step``; only the ``mask``ed rows change."""
    for _ in range(times):
        moved = step @ values
        values = moved if mask is None else np.where(mask[:, None], moved, values)
    return values


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300)


def fold_depth(vertices: np.ndarray, faces: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(m,) the depth (mm) at which each face, offset along ``directions`` (n, 3) per mm, turns over
    (its normal reverses; inf if never): an offset must stay shallower. On a sphere of radius R
    offset along its normals it is R, so it also serves as a local radius of curvature.

    With e1, e2 the face's edges and d1, d2 their directions' differences, the normal at depth z is
    (e1 + z d1) x (e2 + z d2); its product with the original normal is a + b z + c z^2.
    """
    p0, p1, p2 = (vertices[faces[:, k]] for k in range(3))
    w0, w1, w2 = (directions[faces[:, k]] for k in range(3))
    e1, e2, d1, d2 = p1 - p0, p2 - p0, w1 - w0, w2 - w0
    n0 = np.cross(e1, e2)
    a = np.einsum("ij,ij->i", n0, n0)
    b = np.einsum("ij,ij->i", n0, np.cross(e1, d2) + np.cross(d1, e2))
    c = np.einsum("ij,ij->i", n0, np.cross(d1, d2))
    out = np.full(len(faces), np.inf)
    disc = b * b - 4 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0))
        roots = np.stack([(-b - sq) / (2 * c), (-b + sq) / (2 * c)], axis=1)
        linear = np.abs(c) < 1e-12 * np.maximum(a, 1e-300)
        roots[linear] = np.stack([-a[linear] / b[linear]] * 2, axis=1)
    roots[(disc < 0) & ~linear] = np.inf
    roots[~np.isfinite(roots) | (roots <= 0)] = np.inf
    out = np.minimum(out, roots.min(axis=1))
    return out


OPPOSITE_CANDIDATES = 12  # nearest surface samples examined for an opposite wall


def depth_limit(vertices: np.ndarray, faces: np.ndarray, directions: np.ndarray, depth: float,
                apart: float = 0.0) -> np.ndarray:
    """(n,) mm: how deep each vertex may be offset along ``directions`` (n, 3, unit, inward) before
    the offset folds over (0.9 of the fold depth of its faces) or comes within ``apart`` mm of
    the offset from the opposite side of a thin wall (each side takes at most half of what is
    left, and at most 0.45 of the wall, where another side of the model comes nearer than
    ``depth``).

    The thickness is estimated from the point at ``depth``: if an opposite wall (a face whose
    outward normal points along the direction of travel) lies at s < depth from it (measured to
    the triangle), the wall is about depth + s thick there. The faces next to a convex crease
    come nearer than ``depth`` too, but they face away: the mitred offsets keep them clear, so
    they do not limit the depth. Slivers (faces narrower than a quarter of the median edge) do
    not count: a sliver turns over at a depth of about its width, but what it folds is no wider
    than itself.
    """
    fold = fold_depth(vertices, faces, directions)
    edges = np.linalg.norm(vertices[faces] - vertices[np.roll(faces, 1, axis=1)], axis=2)  # (m, 3)
    cross = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    area2 = np.linalg.norm(cross, axis=1)
    width = area2 / np.maximum(edges.max(axis=1), 1e-300)
    fold[width < 0.25 * np.median(edges)] = np.inf
    limit = np.full(len(vertices), np.inf)
    for k in range(3):
        np.minimum.at(limit, faces[:, k], 0.9 * fold)
    probes = vertices + depth * directions
    surface = TriangleDistance(vertices[faces], k=OPPOSITE_CANDIDATES)
    near = surface(probes, directions, facing=lambda cos: cos > 0.3)   # opposite walls only
    thin = near < 0.95 * depth
    wall = depth + near[thin]
    limit[thin] = np.minimum(limit[thin], np.minimum(0.45 * wall, 0.5 * (wall - apart)))
    return limit


@dataclass(frozen=True)
class SolidCheck:
    """What manifold3d says of a triangle mesh: closed and manifold (ok), volume mm^3, genus."""

    ok: bool
    status: str
    volume: float
    genus: int


def check_solid(vertices: np.ndarray, faces: np.ndarray) -> SolidCheck:
    """Is this a closed, oriented, manifold solid? (manifold3d imported here: optional dependency)."""
    try:
        import manifold3d as m3d
    except ImportError as exc:
        raise TesseraError("checking solids needs manifold3d: pip install manifold3d") from exc
    mesh = m3d.Mesh(vert_properties=np.ascontiguousarray(vertices, dtype=np.float32),
                    tri_verts=np.ascontiguousarray(faces, dtype=np.uint32))
    man = m3d.Manifold(mesh)
    status = man.status()
    ok = status == m3d.Error.NoError and not man.is_empty()
    return SolidCheck(bool(ok), str(status), float(man.volume()) if ok else 0.0, int(man.genus()) if ok else -1)


DEPTH_ROUNDS = 3  # Newton-like rounds of true_depth_scale
LEAN_COS = np.cos(np.radians(3.0))  # directions nearer the normal than this are taken as true


def true_depth_scale(vertices: np.ndarray, faces: np.ndarray, directions: np.ndarray, depth: float,
                     cap: float = 2.0) -> np.ndarray:
    """(n,) the factor on each offset direction (n, 3, per mm) that puts the point ``depth`` mm
    along it at a true distance of ``depth`` from the surface (vertices (n, 3), faces (m, 3) mm).

    Smoothed directions lean away from the normal where the surface bends, so a point offset by
    ``depth`` lies nearer the surface than ``depth`` (a shell would come out thinner, a gap
    narrower). The distance is measured to the triangles of the same side (whose outward normal
    does not point along the direction: not the opposite wall of a thin part) and the factor
    corrected ``DEPTH_ROUNDS`` times, within [1, cap].
    """
    surface = TriangleDistance(vertices[faces], k=OPPOSITE_CANDIDATES)
    scale = np.ones(len(vertices))
    unit = directions / np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-300)
    # where the direction is the normal (within 3 degrees) the offset is true already
    lean = np.flatnonzero(np.einsum("ij,ij->i", -unit, vertex_normals(vertices, faces)) < LEAN_COS)
    rows = None  # each probe's candidate triangles, found once (the probes move along their direction only)
    for _ in range(DEPTH_ROUNDS):
        if len(lean) == 0:
            break
        probes = vertices[lean] + (scale[lean] * depth)[:, None] * directions[lean]
        if rows is None:
            rows = surface.candidates(probes, directions[lean], facing=lambda cos: cos < 0.3)  # the same side only
        dist = surface.among(probes, rows)
        ok = np.isfinite(dist) & (dist > 1e-9)
        scale[lean[ok]] = np.clip(scale[lean[ok]] * depth / dist[ok], 1.0, cap)
    return scale
