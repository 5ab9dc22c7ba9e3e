"""Border retraction by field reversal: width reached, borders smoother than thresholds, no cell lost."""

import numpy as np
import pytest
import trimesh

from conftest import backend, load_context
from core.errors import ParameterError
from core.geometry.isolines import isoline_segments, split_by_level, turning_per_length
from core.decomposition.reversal import border_distance, retract
from core.tessellation.tessellate import TessellationOptions, tessellate


@pytest.fixture(scope="module")
def tess():
    return tessellate(load_context("ico5"), TessellationOptions(cells=20, placement="voxel"), backend=backend("numpy"))


@pytest.fixture(scope="module")
def retracted(tess):
    return retract(tess, backend("numpy"), 4.0, per_cell={3: 8.0})


def test_every_cell_reaches_its_width(retracted):
    w = retracted.width
    assert (w[np.arange(len(w)) != 3] >= 4.0).all() and w[3] >= 8.0
    assert w.max() < 4.0 + 2.0 + 4.0  # overshoot bounded (a few steps' worth)


def test_every_cell_keeps_one_simple_shell(tess, retracted):
    ctx = tess.context
    s = split_by_level(ctx.vertices, ctx.faces, retracted.state.base - 0.5)
    shells = trimesh.Trimesh(s.vertices, s.faces[~s.above], process=False).split(only_watertight=False)
    assert len(shells) == tess.n_cells, "one shell patch per cell, none vanished or split"
    for part in shells:
        assert part.euler_number == 1, "each shell patch is a disc: its border does not self-intersect"


def test_reversed_borders_are_smoother_than_thresholds(tess, retracted):
    ctx = tess.context
    reversed_ = turning_per_length(isoline_segments(ctx.vertices, ctx.faces, retracted.state.base - 0.5))
    band = turning_per_length(isoline_segments(ctx.vertices, ctx.faces, tess.state.vals[:, 0] - 0.9))
    dist = turning_per_length(isoline_segments(ctx.vertices, ctx.faces, border_distance(tess) - 2.0))
    assert reversed_ < 0.6 * band, (reversed_, band)
    assert reversed_ < 0.6 * dist, (reversed_, dist)


def test_bad_widths_are_refused_before_work(tess):
    with pytest.raises(ParameterError, match="border"):
        retract(tess, backend("numpy"), 0.0)
    with pytest.raises(ParameterError, match="too wide"):
        retract(tess, backend("numpy"), 500.0)
    with pytest.raises(ParameterError, match="unknown cell"):
        retract(tess, backend("numpy"), 4.0, per_cell={99: 5.0})


def test_a_border_that_stops_moving_keeps_what_it_reached():
    """16 random cells on the built-in vase: two borders stop at about 2.8 mm of the 4 asked
    (held where their cells meet frozen neighbours); the retraction ends at once instead of
    running out its step budget, and reports the widths reached."""
    from core.mesh.models import default_model
    from core.tessellation.tessellate import MeshContext

    v, f = default_model()
    t = tessellate(MeshContext(v, f), TessellationOptions(cells=16, placement="random"), backend=backend("numpy"))
    r = retract(t, backend("numpy"), 4.0, max_steps=2000)
    assert r.steps < 1000
    assert r.width.min() >= 0.6 * 4.0 and np.median(r.width) >= 4.0


def test_a_seed_near_its_border_does_not_hold_the_border(tess):
    """A random seed can end up nearer its border than the retreat (a neighbour crowded it): the
    retraction holds each cell at its deepest vertex instead, so the border still reaches its width."""
    import dataclasses

    dist = border_distance(tess)
    lab = tess.labels
    inner = np.flatnonzero((lab == 5) & (dist > 0.5) & (dist < 1.5))
    seeds = np.asarray(tess.seeds).copy()
    seeds[5] = inner[0]
    moved = dataclasses.replace(tess, seeds=seeds)
    assert moved.labels[inner[0]] == 5
    out = retract(moved, backend("numpy"), 4.0)
    assert (out.width >= 4.0).all(), out.width
