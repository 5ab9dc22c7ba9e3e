"""Test meshes generated in code, standing in for models whose licence does not allow shipping
them in the repository (the rocker arm, fandisk, homer). Every shape is a deterministic function
of its arguments, closed, two-manifold, consistently wound outwards, lengths in mm:

- ``ring_arm`` ("ring-arm", for the rocker arm): a genus-1 lever, a rounded-rectangle section
  swept around a loop made of two circles of different radii and their common tangents, 10,500
  vertices;
- ``cad_part`` ("cad-part", for fandisk): a genus-0 block with sharp creases between flat and
  curved faces (a plateau, a chamfer, a concave crease, a cylindrical face, a bevel along one
  side, vertical walls, a flat bottom), 6,350 vertices;
- ``figure`` ("figure", for homer): a genus-0 figure with a head, two arms and two legs,
  box-modelled and smoothed by Loop subdivision, 7,042 vertices.

``SHAPES`` maps the names the tests use to these functions and their genus; ``make`` builds one
and checks it; ``write_obj`` writes one to a file for the tests that read files (the CLI,
pymeshlab, FreeCAD). Spheres come from ``core.mesh.models.icosphere`` (conftest's 'ico<k>').
tests/test_test_models.py checks the properties the tests rely on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

# --------------------------------------------------------------------------------------------
# helpers


def _grid_quads(rows: int, cols: int) -> np.ndarray:
    """Quads (k, 4) of a (rows, cols) vertex grid numbered row-major, wrapped both ways (a torus)."""
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    i, j = i.ravel(), j.ravel()
    i1, j1 = (i + 1) % rows, (j + 1) % cols
    return np.stack([i * cols + j, i1 * cols + j, i1 * cols + j1, i * cols + j1], 1).astype(np.int64)


def _triangulate(vertices: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Two triangles per quad (k, 4), split along the shorter diagonal, wound like the quad."""
    q = np.asarray(quads, dtype=np.int64)
    ac = np.linalg.norm(vertices[q[:, 0]] - vertices[q[:, 2]], axis=1)
    bd = np.linalg.norm(vertices[q[:, 1]] - vertices[q[:, 3]], axis=1)
    along_ac = (ac <= bd)[:, None]
    first = np.where(along_ac, q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    second = np.where(along_ac, q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return np.concatenate([first, second])


def _outwards(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Faces flipped if the signed volume is negative (the mesh must be consistently wound)."""
    v = vertices[faces]
    volume = np.einsum("ij,ij->", v[:, 0], np.cross(v[:, 1], v[:, 2])) / 6.0
    return faces if volume > 0 else faces[:, ::-1].copy()


def _arc_resample(points: np.ndarray, n: int, closed: bool) -> np.ndarray:
    """``n`` points evenly spaced by arc length along a dense polyline ``points : (m, d)``."""
    pts = np.vstack([points, points[:1]]) if closed else points
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    t = np.linspace(0.0, s[-1], n, endpoint=not closed)
    return np.stack([np.interp(t, s, pts[:, k]) for k in range(pts.shape[1])], axis=1)


def check_closed(vertices: np.ndarray, faces: np.ndarray, genus: int) -> None:
    """Raise if the mesh is not closed, two-manifold, outward and of the given genus."""
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent, "not a closed, consistently wound mesh"
    assert mesh.volume > 0, "wound inwards"
    assert mesh.euler_number == 2 - 2 * genus, f"Euler characteristic {mesh.euler_number}, want genus {genus}"
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed), "an edge used twice the same way"


# --------------------------------------------------------------------------------------------
# genus 1: the ring arm


def _loop_centreline(r_big: float, r_small: float, distance: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The arm's centre loop in the xy plane: the circle (0, 0, r_big), the circle
    (distance, 0, r_small) and their two outer common tangents, counter-clockwise, ``n`` points
    evenly spaced by arc length -> (points (n, 2), unit outward normals (n, 2))."""
    nx = (r_big - r_small) / distance
    ny = np.sqrt(1.0 - nx * nx)
    up = np.arctan2(ny, nx)  # angle of the upper tangent's normal
    big = np.linspace(up, 2.0 * np.pi - up, 4000)  # the far side of the big circle, through pi
    small = np.linspace(-up, up, 4000)  # the far side of the small circle, through 0
    dense = np.concatenate([
        np.stack([r_big * np.cos(big), r_big * np.sin(big)], 1),
        np.stack([distance + r_small * np.cos(small), r_small * np.sin(small)], 1),
    ])
    points = _arc_resample(dense, n, closed=True)
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return points, np.stack([tangent[:, 1], -tangent[:, 0]], 1)


def ring_arm(n_loop: int = 150, n_section: int = 70, width=(21.0, 16.0), height=(25.0, 19.0),
             loop=(40.0, 29.0, 70.0)) -> tuple[np.ndarray, np.ndarray]:
    """A genus-1 lever (about 176 x 122 x 50 mm, proportioned like the rocker arm): a
    rounded-rectangle section (superellipse, exponent 4) swept around a loop made of two circles,
    ``loop = (big radius, small radius, distance between their centres)``, and their outer common
    tangents. The section's half-width and half-height blend smoothly from ``width[0]``,
    ``height[0]`` at the big end to ``width[1]``, ``height[1]`` at the small end; the holes keep
    19 and 13 mm radius. ``n_loop * n_section`` vertices (default 10,500), twice that in faces."""
    r_big, r_small, distance = loop
    centre, normal = _loop_centreline(r_big, r_small, distance, n_loop)
    # the section, evenly spaced by arc length on the unit superellipse
    theta = np.linspace(0.0, 2.0 * np.pi, 4000, endpoint=False)
    c, s = np.cos(theta), np.sin(theta)
    p = 4.0
    dense = np.stack([np.sign(c) * np.abs(c) ** (2 / p), np.sign(s) * np.abs(s) ** (2 / p)], 1)
    section = _arc_resample(dense, n_section, closed=True)  # (n_section, 2): (across, up)
    # half-width and half-height blend smoothly from the big end (x <= 0) to the small one
    t = np.clip(centre[:, 0] / distance, 0.0, 1.0)
    t = t * t * (3.0 - 2.0 * t)
    half_w = width[0] + (width[1] - width[0]) * t
    half_h = height[0] + (height[1] - height[0]) * t
    vertices = np.empty((n_loop, n_section, 3))
    vertices[:, :, :2] = centre[:, None, :] + (half_w[:, None] * section[None, :, 0])[:, :, None] * normal[:, None, :]
    vertices[:, :, 2] = half_h[:, None] * section[None, :, 1]
    vertices = vertices.reshape(-1, 3)
    faces = _triangulate(vertices, _grid_quads(n_loop, n_section))
    return np.ascontiguousarray(vertices), _outwards(vertices, faces)


# --------------------------------------------------------------------------------------------
# sharp edges: the CAD part


def _pieces(breaks: list[float], counts: list[int]) -> np.ndarray:
    """Samples in [breaks[0], breaks[-1]], uniform on each piece, every break a sample."""
    parts = [np.linspace(a, b, n + 1)[:-1] for a, b, n in zip(breaks[:-1], breaks[1:], counts)]
    return np.r_[np.concatenate(parts), breaks[-1]]


def _box_surface(xs: np.ndarray, ys: np.ndarray, zs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The surface of the lattice box xs x ys x zs (sorted samples): vertices (n, 3) on the
    lattice and its quads (m, 4), wound outwards."""
    nx, ny, nz = len(xs), len(ys), len(zs)
    index = -np.ones((nx, ny, nz), dtype=np.int64)
    shell = np.zeros((nx, ny, nz), dtype=bool)
    shell[[0, -1], :, :] = shell[:, [0, -1], :] = shell[:, :, [0, -1]] = True
    index[shell] = np.arange(shell.sum())
    ii, jj, kk = np.nonzero(shell)
    vertices = np.stack([xs[ii], ys[jj], zs[kk]], 1)
    quads = []

    def face(grid: np.ndarray, flip: bool) -> None:  # grid: (a, b) lattice indices of one side
        a, b = grid[:-1, :-1], grid[1:, :-1]
        c, d = grid[1:, 1:], grid[:-1, 1:]
        q = np.stack([a.ravel(), b.ravel(), c.ravel(), d.ravel()], 1)
        quads.append(q[:, ::-1] if flip else q)

    # each side: (u, v) with u x v along the outward normal, else flipped
    face(index[-1, :, :], False)  # +x: (y, z)
    face(index[0, :, :], True)
    face(index[:, 0, :], False)  # -y: (x, z) gives -y
    face(index[:, -1, :], True)
    face(index[:, :, -1], False)  # +z: (x, y)
    face(index[:, :, 0], True)
    return vertices, np.concatenate(quads)


def cad_part() -> tuple[np.ndarray, np.ndarray]:
    """A machined block, 100 x 60 mm, 20 to 40 mm tall, standing on z = 0: 6,350 vertices,
    12,696 faces, two per lattice quad, each quad split along its shorter diagonal.

    The top, along x: a flat plateau 40 mm high (x < 35), a flat chamfer down to 28 mm
    (x < 50, a 39 degree crease at each end), then a cylindrical face rising again to 38 mm
    (x = 100) from a concave crease; along y a flat 45 degree bevel takes 8 mm off the last
    8 mm (y > 52). Walls vertical, bottom flat: sharp 90 degree edges all round."""
    xs = _pieces([0.0, 35.0, 50.0, 100.0], [19, 8, 27])
    ys = _pieces([0.0, 52.0, 60.0], [28, 5])
    zs = np.linspace(0.0, 1.0, 17)
    vertices, quads = _box_surface(xs, ys, zs)
    x, y, z = vertices.T
    top = np.where(x <= 35.0, 40.0, np.where(x <= 50.0, 40.0 - 12.0 * (x - 35.0) / 15.0, 0.0))
    # a circular arc (radius 130 mm, level at x = 50: the concave crease) rising to (100, 38)
    radius = 130.0
    u = np.clip(x - 50.0, 0.0, None)
    arc = 28.0 + radius - np.sqrt(radius**2 - u**2)
    top = np.where(x > 50.0, arc, top)
    top = top - np.clip(y - 52.0, 0.0, None)  # the 45 degree bevel
    vertices = np.ascontiguousarray(np.stack([x, y, z * top], 1))
    return vertices, _outwards(vertices, _triangulate(vertices, quads))


# --------------------------------------------------------------------------------------------
# limbs: the figure


def _extrude(vertices: list, quads: list, quad: int, offset, scale) -> None:
    """Extrude quad ``quad`` (replacing it by the new cap) by ``offset`` (3,), its new ring
    scaled by ``scale`` (a number or per axis, (3,)) about the ring's centre."""
    ring = list(quads[quad])
    pts = np.array([vertices[k] for k in ring])
    centre = pts.mean(axis=0)
    new = [len(vertices) + k for k in range(4)]
    vertices.extend(centre + np.asarray(offset, dtype=float) + np.asarray(scale, dtype=float) * (pts - centre))
    for k in range(4):  # side quads, wound like the quad they replace
        quads.append([ring[k], ring[(k + 1) % 4], new[(k + 1) % 4], new[k]])
    quads[quad] = new


def figure(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A figure with a head, two arms and two legs: a torso (a 36 x 22 x 44 mm box of 3 x 1 x 4
    quads) with a neck and head extruded from its top, an arm from each side's top quad and a leg
    from each outer bottom quad (220 triangles), then ``subdivisions`` Loop subdivisions (default
    3: 7,042 vertices, 14,080 faces; 118 mm tall, 106 mm across the arms, 22 mm deep)."""
    xs, ys, zs = np.array([-18.0, -6.0, 6.0, 18.0]), np.array([-11.0, 11.0]), np.linspace(0.0, 44.0, 5)
    v, q = _box_surface(xs, ys, zs)
    vertices, quads = list(v), q.tolist()

    def find(normal, where) -> int:
        """The quad facing ``normal`` whose centre is nearest ``where``."""
        best, pick = np.inf, -1
        for k, q in enumerate(quads):
            p = np.array([vertices[i] for i in q])
            n = np.cross(p[1] - p[0], p[2] - p[0])
            if np.dot(n, normal) <= 0.9 * np.linalg.norm(n):
                continue
            d = np.linalg.norm(p.mean(axis=0) - where)
            if d < best:
                best, pick = d, k
        return pick

    head = find([0, 0, 1], [0, 0, 44])
    for offset, scale in (([0, 0, 5], [0.6, 0.4, 1]), ([0, 0, 8], [2.0, 1.8, 1]), ([0, 0, 14], 1.0),
                          ([0, 0, 6], 0.6)):
        _extrude(vertices, quads, head, offset, scale)
    for side in (-1, 1):
        arm = find([side, 0, 0], [18 * side, 0, 38])
        for offset, scale in (([8 * side, 0, 0], [1, 0.6, 1]), ([14 * side, 0, -3], 0.9),
                              ([14 * side, 0, -6], 0.85)):
            _extrude(vertices, quads, arm, offset, scale)
        leg = find([0, 0, -1], [12 * side, 0, 0])
        for offset, scale in (([0, 0, -4], [1, 0.6, 1]), ([2 * side, 0, -14], 0.95), ([side, 0, -14], 0.9),
                              ([0, 0, -10], 0.85)):
            _extrude(vertices, quads, leg, offset, scale)
    coarse = np.array(vertices)
    coarse_faces = _triangulate(coarse, np.array(quads))
    verts, faces = trimesh.remesh.subdivide_loop(coarse, coarse_faces, iterations=subdivisions)
    verts = np.ascontiguousarray(verts, dtype=np.float64)
    return verts, _outwards(verts, np.ascontiguousarray(faces, dtype=np.int64))


# --------------------------------------------------------------------------------------------

#: the generated models by the names the tests use: name -> (function, genus)
SHAPES = {
    "ring-arm": (ring_arm, 1),
    "cad-part": (cad_part, 0),
    "figure": (figure, 0),
}


def make(name: str) -> tuple[np.ndarray, np.ndarray]:
    """The generated model ``name`` (a key of ``SHAPES``), checked closed and of its genus."""
    function, genus = SHAPES[name]
    vertices, faces = function()
    check_closed(vertices, faces, genus)
    return vertices, faces


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Write an OBJ (``v`` lines at full precision, 1-based ``f`` lines)."""
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist()]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)
