"""Decomposition of scanned and machined models at the issue's sizes: the Stanford bunny (open at
its base, tests/data) and a genus-1 arm (tests/shapes.py, in place of the rocker arm) at 150 mm.
Every part a closed solid, one shell per cell, no shell overlapping the skeleton, the gaps
measured exactly, the input surface reproduced; where the base's crease leaves no room for the
steps under a shell they retreat there instead of refusing."""

import numpy as np
import pytest
import trimesh

from conftest import backend, model_path, self_crossing_faces

m3d = pytest.importorskip("manifold3d", reason="manifold3d checks solids (pip install manifold3d)")

from core.decomposition.decompose import decompose  # noqa: E402
from core.mesh.intake import load_mesh  # noqa: E402
from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate  # noqa: E402


def _model(name: str, size: float, cells: int):
    mesh = load_mesh(model_path(name))
    v = mesh.vertices
    ctx = MeshContext((v - v.min(axis=0)) * (size / float(np.ptp(v, axis=0).max())), mesh.faces)
    return tessellate(ctx, TessellationOptions(cells=cells, placement="voxel"), backend=backend("auto"))


def _manifold(part):
    return m3d.Manifold(m3d.Mesh(vert_properties=part.vertices.astype(np.float32), tri_verts=part.faces.astype(np.uint32)))


@pytest.fixture(scope="module")
def bunny150():
    tess = _model("stanford-bunny", 150.0, 50)
    return tess, decompose(tess, None, backend("auto"))


@pytest.fixture(scope="module")
def bunny150_200():
    """The issue's benchmark case: 200 cells on the bunny at 150 mm (small cells, an ear's base
    where the offsets converge: refused until the clearance rounds took secant steps, and short of
    the clearance until the levels below the first step were measured against the shells)."""
    tess = _model("stanford-bunny", 150.0, 200)
    return tess, decompose(tess, None, backend("auto"))


@pytest.fixture(scope="module")
def ring150():
    tess = _model("ring-arm", 150.0, 30)
    return tess, decompose(tess, None, backend("auto"))


@pytest.mark.parametrize("model", ["bunny150", "ring150"])
def test_parts_are_closed_solids_one_shell_per_cell(model, request):
    tess, dec = request.getfixturevalue(model)
    assert sorted(p.cell for p in dec.shells) == list(range(tess.n_cells))
    for p in dec.parts:
        man = _manifold(p)
        assert man.status() == m3d.Error.NoError and man.volume() > 0, p.name


@pytest.mark.parametrize("model", ["bunny150", "ring150", "bunny150_200"])
def test_shells_keep_their_gap_to_the_skeleton(model, request):
    """No shell overlaps the skeleton; manifold3d's exact minimum gap between all shells and the
    skeleton is at least the clearance less 0.01 mm (the issue's bound; 0.396 mm on the bunny,
    0.400 mm on the ring arm, 0.394 mm on the bunny with 200 cells), as are the engine's own
    measurements (side walls, under the shells)."""
    _, dec = request.getfixturevalue(model)
    c = dec.params.clearance
    skeleton = m3d.Manifold.compose([_manifold(p) for p in dec.skeleton])
    for p in dec.shells:
        assert (skeleton ^ _manifold(p)).volume() < 1e-3, p.name
    assert dec.side_gap >= c - 0.01 and dec.gap_below() >= c - 0.01, (dec.side_gap, dec.gap_below())
    shells = m3d.Manifold.compose([_manifold(p) for p in dec.shells])
    assert shells.min_gap(skeleton, 1.0) >= c - 0.01
    assert dec.exact_gap == pytest.approx(shells.min_gap(skeleton, c), abs=1e-6)


def test_bunny_steps_retreat_at_the_base_crease(bunny150):
    """The base's rim bends tighter (radius about 1.9 mm) than the 3.4 mm deep skeleton: there
    (and at the tips of the ears) the steps leave the faces under the shells out (the model was
    refused before), and nowhere else."""
    tess, dec = bunny150
    lay = dec.layout
    assert lay.retreat is not None and lay.retreat.any()
    retreat_y = lay.vertices[lay.faces[lay.retreat]].mean(axis=1)[:, 1]
    height = np.ptp(lay.vertices[:, 1])
    assert np.mean((retreat_y < 0.1 * height) | (retreat_y > 0.7 * height)) > 0.9, "the base and the ears"
    under = lay.beyond[:, 0] & lay.within(1)
    assert lay.retreat[under].mean() < 0.1, "the steps stay under most of the shells' rims"
    left = dec.report()["steps_left_out"]
    assert left["area_mm2"] > 0 and set(left["cells"]) == set(np.unique(lay.cell[lay.retreat]).tolist())


def test_bunny_outer_surfaces_reproduce_the_input(bunny150):
    tess, dec = bunny150
    ctx = tess.context
    surface = trimesh.Trimesh(ctx.input_vertices, ctx.input_faces, process=False)
    samples, _ = trimesh.sample.sample_surface_even(surface, 3000, seed=1)
    parts = trimesh.util.concatenate([trimesh.Trimesh(p.vertices, p.faces, process=False) for p in dec.parts])
    _, distance, _ = trimesh.proximity.closest_point(parts, samples)
    assert distance.max() <= dec.params.clearance + 0.05, distance.max()



def test_skeleton_crosses_itself_at_fewer_places(ring150):
    """Slivers beside a step's edge that turned over made the skeleton cross itself
    (``solids.untangle`` mends them; 364 faces of this skeleton crossed another before, 178 after).
    What is left: folds wider than a sliver at sharp creases (the issue notes count them)."""
    _, dec = ring150
    crossing = sum(self_crossing_faces(p.vertices, p.faces) for p in dec.skeleton)
    faces = sum(len(p.faces) for p in dec.skeleton)
    assert crossing <= 0.002 * faces, f"{crossing} of {faces} skeleton faces cross another"
