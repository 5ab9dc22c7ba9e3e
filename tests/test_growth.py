"""Layered-field growth: convergence, backend agreement, determinism, accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import load_context, requires_opencl, sphere_voronoi_labels, tessellation

# the in-repo scans (tests/data), the generated shapes (tests/shapes.py: genus 1, sharp edges, limbs), a sphere
MODELS = ["stanford-bunny", "spot", "ring-arm", "cad-part", "figure", "ico6"]


@pytest.mark.parametrize("model", MODELS)
def test_numpy_growth_converges_to_connected_cells(model):
    tess = tessellation(model, "numpy")
    p = tess.context.params
    assert tess.state.base.max() <= p.base_tol, "base layer left after convergence"
    assert (tess.labels >= 0).all(), "every vertex labelled"
    assert len(np.unique(tess.labels)) == 50, "exactly N cells"
    assert (tess.cell_pieces() == 1).all(), f"split cells: {np.flatnonzero(tess.cell_pieces() != 1)}"
    sums = tess.state.base + tess.state.vals.sum(axis=1)
    assert np.allclose(sums, 1.0, atol=1e-9), "partition of unity"
    assert np.array_equal(tess.labels[tess.seeds], np.arange(50)), "each seed lies in its own cell"


@requires_opencl
@pytest.mark.parametrize("model", MODELS)
def test_backends_agree(model):
    a = tessellation(model, "numpy")
    b = tessellation(model, "opencl")
    assert np.array_equal(a.seeds, b.seeds)
    agreement = float((a.labels == b.labels).mean())
    assert agreement >= 0.999, f"{model}: backends agree on {agreement:.5f} of vertices"
    assert (b.cell_pieces() == 1).all()


@requires_opencl
def test_opencl_is_deterministic():
    from conftest import backend
    from core.tessellation.tessellate import TessellationOptions, tessellate

    ctx = load_context("ring-arm")
    opts = TessellationOptions(cells=30, seed=7, backend="opencl")
    one = tessellate(ctx, opts, backend=backend("opencl"))
    two = tessellate(ctx, opts, backend=backend("opencl"))
    assert np.array_equal(one.labels, two.labels)
    assert np.array_equal(one.state.vals, two.state.vals)


def test_numpy_is_deterministic_and_seed_dependent():
    from core.fields import get_backend
    from core.tessellation.tessellate import TessellationOptions, tessellate

    ctx = load_context("cad-part")
    be = get_backend("numpy")
    one = tessellate(ctx, TessellationOptions(cells=20, seed=3), backend=be)
    two = tessellate(ctx, TessellationOptions(cells=20, seed=3), backend=be)
    other = tessellate(ctx, TessellationOptions(cells=20, seed=4), backend=be)
    assert np.array_equal(one.seeds, two.seeds) and np.array_equal(one.labels, two.labels)
    assert not np.array_equal(one.seeds, other.seeds)


@pytest.mark.parametrize("backend_name", ["numpy", pytest.param("opencl", marks=requires_opencl)])
def test_sphere_matches_spherical_voronoi(backend_name):
    tess = tessellation("ico6", backend_name)
    exact = sphere_voronoi_labels(tess.context.vertices, tess.seeds)
    accuracy = float((exact == tess.labels).mean())
    assert accuracy >= 0.98, f"{accuracy:.4f} of vertices in the nearest seed's cell"


def test_band_is_narrow():
    tess = tessellation("ico6", "numpy")
    in_band = (tess.state.vals[:, 0] < 0.99).mean()
    assert 0.0 < in_band < 0.35, f"band covers {in_band:.3f} of the sphere"


def test_time_step_is_scale_invariant():
    from core.fields import GrowthProblem
    from core.mesh.models import icosphere

    v, f = icosphere(4)
    small = GrowthProblem.build(v * 0.01, f)
    large = GrowthProblem.build(v * 1000.0, f)
    assert small.dt == pytest.approx(large.dt, rel=1e-6)
    assert small.scale == pytest.approx(large.scale * 1e5, rel=1e-6)


def test_frozen_vertices_keep_their_values():
    """The growth respects a movable mask (the hook active-area editing builds on)."""
    from core.fields import FieldState, Pins, get_backend, grow_fields

    ctx = load_context("ico4")
    n = len(ctx.vertices)
    z = ctx.vertices[:, 2]
    movable = z > 0
    top = np.argsort(-z)[:2]
    start = FieldState.empty(n, ctx.params.slots)
    start.ids[~movable, 0], start.vals[~movable, 0], start.base[~movable] = 2, 1.0, 0.0
    pins = Pins.from_seeds(np.r_[top, np.argmin(z)])
    run = grow_fields(get_backend("numpy"), ctx.problem, start, pins, movable=movable)
    assert np.array_equal(run.state.base[~movable], start.base[~movable])
    assert np.array_equal(run.state.ids[~movable], start.ids[~movable])
    assert run.state.base[movable].max() <= ctx.params.base_tol, "the movable cap is filled"
