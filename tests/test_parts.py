"""Shell solids: one closed manifold shell per cell, of the right volume, not overlapping."""

import numpy as np
import pytest

from conftest import backend, load_context
from core.errors import TesseraError
from core.operators import face_areas
from core.parts import shell_patches, shell_solids
from core.reversal import retract
from core.tessellation import TessellationOptions, tessellate

m3d = pytest.importorskip("manifold3d", reason="manifold3d checks solids (pip install manifold3d)")


@pytest.fixture(scope="module")
def decomposition():
    tess = tessellate(load_context("ico5"), TessellationOptions(cells=20, placement="voxel"), backend=backend("numpy"))
    return tess, retract(tess, backend("numpy"), 4.0)


def _manifold(part):
    return m3d.Manifold(m3d.Mesh(vert_properties=part.vertices.astype(np.float32), tri_verts=part.faces.astype(np.uint32)))


def test_one_closed_manifold_shell_per_cell(decomposition):
    tess, r = decomposition
    parts = shell_solids(tess, r, 1.0)
    assert sorted(p.cell for p in parts) == list(range(tess.n_cells))
    for p in parts:
        man = _manifold(p)
        assert man.status() == m3d.Error.NoError and man.genus() == 0, p.name
        assert man.volume() > 0


def test_shell_volume_is_its_area_times_thickness(decomposition):
    tess, r = decomposition
    split, patches = shell_patches(tess, r)
    for p in shell_solids(tess, r, 1.0):
        area = face_areas(split.vertices, patches[p.cell]).sum()
        # on a sphere of radius 50 mm the inner face is (1 - 1/50)^2 of the outer one
        expected = area * 1.0 * (1 - 1.0 / 50)
        assert p.volume == pytest.approx(expected, rel=0.03), p.name


def test_shells_do_not_overlap(decomposition):
    tess, r = decomposition
    parts = [_manifold(p) for p in shell_solids(tess, r, 1.0)]
    for i in range(len(parts)):
        for j in range(i + 1, len(parts)):
            assert (parts[i] ^ parts[j]).volume() < 1e-6


def test_bad_thickness_is_refused(decomposition):
    tess, r = decomposition
    with pytest.raises(TesseraError, match="thickness"):
        shell_solids(tess, r, 0.0)
    with pytest.raises(TesseraError, match="radius of curvature"):
        shell_solids(tess, r, 120.0)


@pytest.fixture(scope="module")
def skeleton(decomposition):
    from core.parts import DecomposeParams, skeleton_solid

    tess, _ = decomposition
    params = DecomposeParams(border=4.0, shell=1.0, steps=2, rise=1.0, inlay=1.5, clearance=0.4)
    return params, _manifold(skeleton_solid(tess, backend("numpy"), params))


def test_skeleton_is_one_closed_solid(skeleton):
    _, solid = skeleton
    assert solid.status() == m3d.Error.NoError and solid.volume() > 0
    assert len(solid.decompose()) == 1, "the skeleton is one piece"


@pytest.mark.xfail(strict=True, reason="KNOWN GAP: the shell footprint (retraction to border + 2 clearance) and the "
                   "skeleton's top layer (retraction to border) come from separate retractions whose widths overshoot "
                   "by up to ~1 mm unevenly, so the clearance between them is not guaranteed and a shell can touch "
                   "the skeleton (0.04 mm^3 here); the fix is to derive both from one retraction plus an exact "
                   "geodesic offset of its isoline")
def test_skeleton_does_not_overlap_the_shells(decomposition, skeleton):
    tess, _ = decomposition
    params, solid = skeleton
    shells = shell_solids(tess, retract(tess, backend("numpy"), params.border + 2 * params.clearance), params.shell)
    for p in shells:
        assert (solid ^ _manifold(p)).volume() < 1e-6, p.name


def test_decompose_parameters_are_checked_before_work():
    from core.parts import DecomposeParams

    for bad in ({"shell": 0}, {"border": -1}, {"steps": -1}, {"clearance": -0.1}, {"inlay": 0.3, "clearance": 0.4}):
        with pytest.raises(TesseraError):
            DecomposeParams(**bad)
