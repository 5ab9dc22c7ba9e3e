"""Seed placement: random and voxel seeds, sharing among components, Lloyd updates."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from conftest import backend, load_context, tessellation


def _mesh_arrays(vertices, faces):
    from core.mesh import operators as ops
    from core.tessellation import seeds as seeding

    mass = ops.lumped_mass(vertices, faces)
    comp = seeding.vertex_components(len(vertices), ops.edges_unique(faces))
    return mass, comp


@pytest.fixture(scope="module")
def sphere():
    """ico4, radius 50 mm: (vertices, mass, component)."""
    from core.mesh.models import icosphere

    v, f = icosphere(4)
    mass, comp = _mesh_arrays(v, f)
    return v, mass, comp


@pytest.fixture(scope="module")
def two_spheres():
    """Two disjoint ico3 spheres with the same vertex count, radii 50 and 25 (area 4 : 1)."""
    from core.mesh.models import icosphere

    v1, f1 = icosphere(3, radius=50.0)
    v2, f2 = icosphere(3, radius=25.0)
    v = np.r_[v1, v2 + [300.0, 0.0, 0.0]]
    f = np.r_[f1, f2 + len(v1)]
    mass, comp = _mesh_arrays(v, f)
    assert comp.max() == 1 and np.array_equal(comp, np.repeat([0, 1], len(v1)))
    return v, mass, comp


# ---------------------------------------------------------------------------------------------
# random seeds


def test_random_seeds_distinct_and_deterministic(sphere):
    from core.tessellation.seeds import random_seeds

    _, mass, comp = sphere
    one = random_seeds(mass, comp, 60, seed=11)
    assert one.dtype == np.int64 and one.shape == (60,)
    assert len(np.unique(one)) == 60
    assert one.min() >= 0 and one.max() < len(mass)
    assert np.array_equal(one, random_seeds(mass, comp, 60, seed=11))
    assert not np.array_equal(one, random_seeds(mass, comp, 60, seed=12))


def test_random_seeds_cover_every_vertex_when_asked(sphere):
    from core.tessellation.seeds import random_seeds

    _, mass, comp = sphere
    everything = random_seeds(mass, comp, len(mass), seed=0)
    assert np.array_equal(np.sort(everything), np.arange(len(mass)))


@pytest.mark.parametrize("cells", [2, 5, 21, 41, 100])
def test_random_seeds_shared_among_components_by_area(two_spheres, cells):
    from core.tessellation.seeds import random_seeds, seeds_per_component

    _, mass, comp = two_spheres
    s = random_seeds(mass, comp, cells, seed=3)
    assert len(s) == cells and len(np.unique(s)) == cells
    per = np.bincount(comp[s], minlength=2)
    assert (per >= 1).all(), f"a component got no seed: {per}"
    assert np.array_equal(per, seeds_per_component(cells, comp, mass))
    # the big sphere has 4/5 of the area (but only half of the vertices)
    big_share = 0.8 * (cells - 2) + 1
    assert abs(per[0] - big_share) <= 1.0, f"{per} for {cells} cells, expected about {big_share:.1f} on the big one"


def test_random_seeds_follow_vertex_area():
    """Seeds are drawn by area, not by vertex count: a densely meshed strip gets few seeds."""
    from core.tessellation.seeds import random_seeds

    xs = np.r_[np.linspace(0.0, 1.0, 21), np.linspace(1.5, 11.0, 20)]  # 21 columns over 1 mm, 20 over 10 mm
    ys = np.linspace(0.0, 1.0, 4)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    v = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    nx, ny = len(xs), len(ys)
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.r_[np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
    mass, comp = _mesh_arrays(v, f)
    dense = v[:, 0] <= 1.0
    area_share = mass[~dense].sum() / mass.sum()
    vertex_share = (~dense).mean()
    assert area_share > 0.85 and vertex_share < 0.55
    draws = np.array([random_seeds(mass, comp, 1, seed=k)[0] for k in range(600)])
    hit = float((~dense[draws]).mean())
    assert abs(hit - area_share) < 0.06, f"{hit:.3f} of seeds on the coarse part, area share {area_share:.3f}"


def test_fewer_cells_than_components_gives_each_component_one(two_spheres, caplog):
    from core.tessellation.seeds import random_seeds, voxel_seeds

    v, mass, comp = two_spheres
    with caplog.at_level("WARNING", logger="tessera"):
        seeds = random_seeds(mass, comp, 1, seed=0)
    assert sorted(comp[seeds].tolist()) == [0, 1]
    assert "fewer than the mesh's 2 separate pieces: each piece gets one cell (2 cells)" in caplog.text
    assert sorted(comp[voxel_seeds(v, mass, comp, 1)].tolist()) == [0, 1]


def test_pieces_too_small_for_a_cell_are_set_aside_closed_ones_kept():
    import trimesh

    from core.decomposition.pieces import set_aside_small_pieces

    body = trimesh.creation.icosphere(3, radius=50.0)
    eye = trimesh.creation.icosphere(1, radius=3.0).apply_translation([0, 0, 60])
    sheet = trimesh.Trimesh([[100, 0, 0], [104, 0, 0], [100, 4, 0]], [[0, 1, 2]])
    mesh = trimesh.util.concatenate([body, eye, sheet])
    v, f, aside = set_aside_small_pieces(mesh.vertices, mesh.faces, cells=30)
    assert len(f) == len(body.faces) and len(v) == len(body.vertices)
    assert [e["closed"] for e in sorted(aside.entries, key=lambda e: e["faces"])] == [False, True]
    assert len(aside.solids) == 1 and len(aside.solids[0][1]) == len(eye.faces)
    parts = aside.parts()
    assert parts[0].volume == pytest.approx(eye.volume, rel=1e-6) and parts[0].name == "solid_00"
    assert "1 closed" in aside.line() and "1 open, dropped" in aside.line()
    _, f_all, fine = set_aside_small_pieces(mesh.vertices, mesh.faces, cells=1000)   # cells of 16 mm^2: the eye fits
    assert len(f_all) == len(body.faces) + len(eye.faces) and len(fine.entries) == 1   # the sheet only


def test_more_cells_than_a_component_has_vertices(two_spheres):
    from core.errors import ParameterError
    from core.tessellation.seeds import random_seeds

    v, mass, comp = two_spheres
    # 642 vertices per sphere: 1000 cells would put about 800 on the big one
    with pytest.raises(ParameterError, match="more than a component has vertices"):
        random_seeds(mass, comp, 1000, seed=0)


def test_tessellate_seeds_every_component():
    from core.fields import get_backend
    from core.mesh.models import icosphere
    from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate

    v1, f1 = icosphere(2, radius=30.0)
    v2, f2 = icosphere(2, radius=15.0)
    ctx = MeshContext(np.r_[v1, v2 + [100.0, 0.0, 0.0]], np.r_[f1, f2 + len(v1)])
    tess = tessellate(ctx, TessellationOptions(cells=6, backend="numpy"), backend=get_backend("numpy"))
    assert (tess.labels >= 0).all()
    comp_of_seed = ctx.components[tess.seeds]
    assert set(comp_of_seed.tolist()) == {0, 1}
    # every cell stays inside its seed's sphere
    assert np.array_equal(comp_of_seed[tess.labels], ctx.components)


# ---------------------------------------------------------------------------------------------
# voxel seeds


def test_voxel_seeds_exact_count_distinct_deterministic(sphere, two_spheres):
    from core.tessellation.seeds import seeds_per_component, voxel_seeds

    for v, mass, comp in (sphere, two_spheres):
        for n in (2, 3, 7, 12, 25, 50, 97):
            s = voxel_seeds(v, mass, comp, n)
            assert s.shape == (n,), f"{n} cells gave {len(s)} seeds"
            assert len(np.unique(s)) == n
            assert np.array_equal(s, voxel_seeds(v, mass, comp, n))
            assert np.array_equal(np.bincount(comp[s], minlength=comp.max() + 1),
                                  seeds_per_component(n, comp, mass))


@pytest.mark.parametrize("cells", [8, 12, 20,
                                   30, 50])
def test_voxel_seeds_are_spread(sphere, cells):
    from core.tessellation.seeds import voxel_seeds

    v, mass, comp = sphere
    s = voxel_seeds(v, mass, comp, cells)
    spacing = np.sqrt(mass.sum() / cells)  # side of a cell-sized square, mm
    clustered = np.argsort(np.linalg.norm(v - v[0], axis=1))[:cells]  # the N vertices nearest one point
    d_voxel, d_cluster = pdist(v[s]).min(), pdist(v[clustered]).min()
    assert d_voxel > 4.0 * d_cluster, f"closest seeds {d_voxel:.2f} mm apart; clustered choice {d_cluster:.2f} mm"
    assert d_voxel > 0.3 * spacing, f"closest seeds {d_voxel:.2f} mm apart, cell size {spacing:.1f} mm"


# ---------------------------------------------------------------------------------------------
# Lloyd


def _cv(tess) -> float:
    return float(tess.areas.std() / tess.areas.mean())


def test_lloyd_evens_out_cell_areas():
    from core.tessellation.tessellate import TessellationOptions, tessellate

    ctx, be = load_context("ico4"), backend("numpy")
    run = {}
    for name, opts in {"random": TessellationOptions(cells=12, placement="random", backend="numpy"),
                       "voxel": TessellationOptions(cells=12, placement="voxel", backend="numpy"),
                       "lloyd1": TessellationOptions(cells=12, placement="lloyd", lloyd_iters=1, backend="numpy"),
                       "lloyd3": TessellationOptions(cells=12, placement="lloyd", lloyd_iters=3, backend="numpy")}.items():
        run[name] = tessellate(ctx, opts, backend=be)
    cv = {k: _cv(t) for k, t in run.items()}
    assert cv["lloyd3"] < 0.6 * min(cv["voxel"], cv["random"]), cv
    assert cv["lloyd3"] < cv["lloyd1"] < cv["voxel"], cv
    # Lloyd starts from the voxel seeds and moves them; every cell stays one piece with its seed
    assert not np.array_equal(run["lloyd3"].seeds, run["voxel"].seeds)
    for t in run.values():
        assert np.array_equal(t.labels[t.seeds], np.arange(12))
        assert (t.cell_pieces() == 1).all()
    assert run["lloyd3"].steps > run["voxel"].steps


def test_lloyd_with_zero_iterations_is_the_voxel_start():
    from core.tessellation.tessellate import TessellationOptions, tessellate

    ctx, be = load_context("ico3"), backend("numpy")
    a = tessellate(ctx, TessellationOptions(cells=10, placement="lloyd", lloyd_iters=0), backend=be)
    b = tessellate(ctx, TessellationOptions(cells=10, placement="voxel"), backend=be)
    assert np.array_equal(a.seeds, b.seeds) and np.array_equal(a.labels, b.labels)


def test_bad_placement_options():
    from core.errors import ParameterError
    from core.tessellation.tessellate import TessellationOptions

    with pytest.raises(ParameterError, match="--placement"):
        TessellationOptions(placement="hexagonal")
    with pytest.raises(ParameterError, match="--lloyd-iters"):
        TessellationOptions(placement="lloyd", lloyd_iters=-1)
    with pytest.raises(ParameterError, match="--cells"):
        TessellationOptions(cells=0)


# ---------------------------------------------------------------------------------------------
# centroid seeds


def test_centroid_seeds_stay_in_their_cells_on_a_tessellation():
    from core.tessellation.seeds import centroid_seeds

    tess = tessellation("ico4", "numpy", 20)
    ctx = tess.context
    moved = centroid_seeds(ctx.vertices, ctx.mass, tess.labels, tess.n_cells, tess.seeds, ctx.n_input)
    assert moved.shape == (20,) and len(np.unique(moved)) == 20
    assert np.array_equal(tess.labels[moved], np.arange(20)), "a seed left its cell"
    assert (moved < ctx.n_input).all()
    # the new seed is the cell's vertex nearest the area-weighted centroid
    for k in range(20):
        own = np.flatnonzero(tess.labels == k)
        d = np.linalg.norm(ctx.vertices[own] - tess.centroids[k], axis=1)
        assert np.isclose(np.linalg.norm(ctx.vertices[moved[k]] - tess.centroids[k]), d.min())


def test_centroid_seeds_of_a_curved_cell():
    """A C-shaped cell's centroid is nearest to another cell's vertex; its seed stays in the C."""
    from core.tessellation.seeds import centroid_seeds

    angles = np.radians(np.arange(0, 360, 10))
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    vertices = np.vstack([ring, [[0.0, 0.0, 0.0]], [[5.0, 5.0, 0.0]]])  # ring, centre, a far vertex
    n = len(vertices)
    mass = np.ones(n)
    labels = np.where(np.abs(np.degrees(angles) - 180.0) < 40.0, 1, 0)  # cell 0: the C, cell 1: the gap
    labels = np.r_[labels, 1, 2]  # the centre joins cell 1; cell 2 is only the far vertex
    previous = np.array([9, 19, n - 1])  # 90, 190 degrees and the far vertex
    # cell 0's centroid is (0.23, 0, 0): nearest to the centre vertex (cell 1), then to vertex 0
    centre0 = ring[labels[:36] == 0].mean(axis=0)
    assert np.argmin(np.linalg.norm(vertices - centre0, axis=1)) == n - 2
    out = centroid_seeds(vertices, mass, labels, 3, previous)
    assert labels[out[0]] == 0 and out[0] == 0, f"cell 0's seed went to vertex {out[0]}"
    assert out[1] == 18, "cell 1's seed moves to its ring vertex at 180 degrees"
    assert out[2] == n - 1
    # with the last vertex excluded from the candidates, cell 2 keeps its previous seed
    out = centroid_seeds(vertices, mass, labels, 3, previous, n_candidates=n - 1)
    assert out[2] == previous[2]
    # unlabelled vertices (-1) are ignored
    labels2 = labels.copy()
    labels2[0] = -1
    out = centroid_seeds(vertices, mass, labels2, 3, previous)
    assert labels2[out[0]] == 0 and out[0] in (1, 35)
