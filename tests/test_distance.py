"""Point-to-triangle distances: exact against brute force, and the OpenCL kernel against the
numpy reference."""

import numpy as np

from core.geometry.distance import TriangleDistance, measuring_on, nearest_of_candidates, triangle_distance
from core.fields import get_backend


def test_triangle_distance_is_exact():
    """Point-triangle distances against a dense barycentric grid (random triangles)."""
    rng = np.random.default_rng(0)
    a, b, c = rng.normal(size=(3, 300, 3))
    p = rng.normal(size=(300, 3)) * 2
    d = triangle_distance(p, a, b, c)
    u = np.linspace(0, 1, 121)
    uu, vv = np.meshgrid(u, u)
    inside = uu + vv <= 1
    uu, vv = uu[inside], vv[inside]
    grid = a[:, None] + uu[None, :, None] * (b - a)[:, None] + vv[None, :, None] * (c - a)[:, None]
    brute = np.linalg.norm(grid - p[:, None], axis=2).min(axis=1)
    assert np.all(d <= brute + 1e-12) and np.all(brute - d < 0.03)
    tri = np.stack([a, b, c], axis=1)
    nearest = TriangleDistance(tri, k=300)(p[:20])
    assert np.allclose(nearest, [triangle_distance(q, a, b, c).min() for q in p[:20]])


def test_opencl_distances_agree_with_numpy():
    """The kernel and the numpy reference give the same nearest distances, with candidates left
    out (-1), points whose every candidate is left out (inf) and the facing filter."""
    rng = np.random.default_rng(3)
    tri = rng.normal(size=(2000, 3, 3)) * 5 + rng.normal(size=(2000, 1, 3)) * 30
    points = rng.normal(size=(5000, 3)) * 30
    candidates = rng.integers(0, len(tri), size=(len(points), 10))
    candidates[rng.random(candidates.shape) < 0.3] = -1
    candidates[:7] = -1
    backend = get_backend("opencl")
    reference = nearest_of_candidates(points, tri, candidates)
    with measuring_on(backend):
        from core.geometry.distance import _ENGINE

        engine = _ENGINE.get()
        assert engine is not None, "the OpenCL backend measures on its device"
        on_device = engine(points, tri, candidates)
        directions = rng.normal(size=points.shape)
        query = TriangleDistance(tri, k=12)
        facing_device = query(points, directions, facing=lambda cos: cos > 0.3)
        rows = rng.integers(0, len(points), size=3000)
        shared_device = query.among(points[:3000], candidates, rows=rows)
    assert np.all(np.isinf(on_device[:7])) and np.all(np.isinf(reference[:7]))
    assert np.allclose(on_device[7:], reference[7:], rtol=0, atol=1e-9)
    shared_numpy = query.among(points[:3000], candidates, rows=rows)   # numpy: bounded search
    assert np.allclose(shared_device, shared_numpy, rtol=0, atol=1e-9)
    assert np.allclose(shared_numpy, nearest_of_candidates(points[:3000], tri, candidates, rows), rtol=0, atol=1e-12)
    facing_numpy = query(points, directions, facing=lambda cos: cos > 0.3)
    assert np.isinf(facing_numpy).any() and np.isfinite(facing_numpy).any()
    assert np.array_equal(np.isinf(facing_device), np.isinf(facing_numpy))
    finite = np.isfinite(facing_numpy)
    assert np.allclose(facing_device[finite], facing_numpy[finite], rtol=0, atol=1e-9)
