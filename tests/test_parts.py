"""Skeleton and shells: closed manifold parts, shells in their inlays with the clearance, the input
surface reproduced, bad parameters refused before work."""

import numpy as np
import pytest
import trimesh

from conftest import backend, load_context
from core.errors import ParameterError, TesseraError
from core.tessellation.tessellate import TessellationOptions, tessellate

m3d = pytest.importorskip("manifold3d", reason="manifold3d checks solids (pip install manifold3d)")

from core.decomposition.decompose import check_room, decompose  # noqa: E402
from core.decomposition.parts import DecomposeParams  # noqa: E402

PARAMS = DecomposeParams(border=4.0, shell=1.0, steps=2, rise=1.0, inlay=1.5, clearance=0.4)


@pytest.fixture(scope="module")
def tess():
    return tessellate(load_context("ico5"), TessellationOptions(cells=20, placement="voxel"), backend=backend("numpy"))


@pytest.fixture(scope="module")
def dec(tess):
    return decompose(tess, PARAMS, backend("numpy"))


def _manifold(part):
    return m3d.Manifold(m3d.Mesh(vert_properties=part.vertices.astype(np.float32), tri_verts=part.faces.astype(np.uint32)))


def test_one_closed_manifold_shell_per_cell(dec, tess):
    assert [p.cell for p in dec.shells] == list(range(tess.n_cells))
    for p in dec.shells:
        man = _manifold(p)
        assert man.status() == m3d.Error.NoError and man.genus() == 0, p.name
        assert man.volume() == pytest.approx(p.volume, rel=1e-6) and p.volume > 0


def test_shell_volume_is_its_area_times_thickness(dec):
    lay = dec.layout
    for p in dec.shells:
        patch = lay.faces[lay.beyond[:, 0] & (lay.cell == p.cell)]
        area = trimesh.Trimesh(lay.vertices, patch, process=False).area
        # on a sphere of radius 50 mm the inner face is (1 - 1/50)^2 of the outer one
        assert p.volume == pytest.approx(area * 1.0 * (1 - 1.0 / 50), rel=0.03), p.name


def test_skeleton_is_one_closed_solid_with_a_hole_per_cell(dec, tess):
    assert len(dec.skeleton) == 1
    man = _manifold(dec.skeleton[0])
    assert man.status() == m3d.Error.NoError
    assert man.genus() == tess.n_cells - 1, "every cell keeps an opening under its shell"


def test_shells_sit_in_their_inlays_with_the_clearance(dec):
    skeleton = _manifold(dec.skeleton[0])
    shells = [_manifold(p) for p in dec.shells]
    for p, man in zip(dec.shells, shells):
        assert (skeleton ^ man).volume() < 1e-6, p.name
        assert skeleton.min_gap(man, 2.0) >= PARAMS.clearance - 0.01, p.name
    for i in range(len(shells)):
        for j in range(i + 1, len(shells)):
            assert (shells[i] ^ shells[j]).volume() < 1e-6


def test_shells_rest_on_the_first_step(dec):
    """Each shell has skeleton under its rim, one clearance below (the inlay holds it)."""
    skeleton = trimesh.Trimesh(dec.skeleton[0].vertices, dec.skeleton[0].faces, process=False)
    for p in dec.shells[:5]:
        centre = p.vertices.mean(axis=0)
        rim = p.vertices[np.argsort(np.linalg.norm(p.vertices - centre, axis=1))[-20:]]
        origins = rim * (1 - 1.0 / 50)  # points just under the shell (sphere radius 50 mm)
        hits = skeleton.ray.intersects_any(origins, -origins / np.linalg.norm(origins, axis=1, keepdims=True))
        assert hits.mean() > 0.8, p.name


def test_outer_surfaces_reproduce_the_input(dec, tess):
    ctx = tess.context
    surface = trimesh.Trimesh(ctx.input_vertices, ctx.input_faces, process=False)
    samples, _ = trimesh.sample.sample_surface_even(surface, 3000, seed=1)
    parts = trimesh.util.concatenate([trimesh.Trimesh(p.vertices, p.faces, process=False) for p in dec.parts])
    _, distance, _ = trimesh.proximity.closest_point(parts, samples)
    assert distance.max() <= PARAMS.clearance + 0.05, distance.max()


def test_report_compares_with_a_solid_skin(dec):
    r = dec.report()
    v = r["volumes_mm3"]
    assert v["total"] == pytest.approx(v["skeleton"] + v["shells"])
    # a 1 mm skin of a 50 mm sphere: 4/3 pi (50^3 - 49^3)
    assert v["solid_skin"] == pytest.approx(4 / 3 * np.pi * (50**3 - 49**3), rel=0.01)
    assert len(r["parts"]) == 21 and all(p["watertight"] for p in r["parts"])
    assert r["side_gap_mm"] >= PARAMS.clearance - 0.002


def test_mould_variant_has_no_steps(tess):
    from core.decomposition.decompose import MOULD_NOT_HELD

    d = decompose(tess, DecomposeParams(mould=True), backend("numpy"))
    assert len(d.skeleton) == 1 and _manifold(d.skeleton[0]).genus() == tess.n_cells - 1
    stepped = decompose(tess, PARAMS, backend("numpy"))
    assert d.skeleton[0].volume < stepped.skeleton[0].volume
    assert d.report()["warnings"] == [MOULD_NOT_HELD] and stepped.report()["warnings"] == []  # its shells are loose


def test_bad_parameters_are_refused_before_any_work(tess, monkeypatch):
    for bad in ({"shell": 0}, {"border": -1}, {"steps": -1}, {"clearance": -0.1}, {"inlay": 0.3, "clearance": 0.4},
                {"rise": float("nan")}, {"steps": 1.5}):
        with pytest.raises(ParameterError):
            DecomposeParams(**bad)
    import core.decomposition.decompose as module

    monkeypatch.setattr(module, "retract", lambda *a, **k: pytest.fail("retraction ran before the check"))
    with pytest.raises(ParameterError, match="too small"):
        decompose(tess, DecomposeParams(border=80.0), backend("numpy"))
    # most cells have room for the border and an opening, not for ten steps reaching under the
    # shells (a few cells short would be adapted locally)
    from core.decomposition.reversal import border_distance, cell_depth

    border = 2 * (float(np.quantile(cell_depth(tess, border_distance(tess)), 0.8)) - 1.0 - 0.4 - 1.0)
    with pytest.raises(ParameterError, match="fewer --steps"):
        decompose(tess, DecomposeParams(border=border, steps=10), backend("numpy"))
    with pytest.raises(ParameterError, match="unknown cell"):
        check_room(tess, PARAMS, {99: 5.0})


def test_small_cells_get_narrower_steps(tess):
    """Cells too small for the steps' full inlay (here 9 mm, two steps) get steps that share
    what room there is: each cell's inlay is (its depth from the retracted border - 1 mm
    opening) / steps, its deepest step ends there, and the parts are sound."""
    params = DecomposeParams(inlay=9.0)
    d = decompose(tess, params, backend("numpy"))
    narrow = d.report()["narrow_steps_mm"]
    lay = d.layout
    depth = np.array([lay.distance[lay.vertex_cell == c].max() for c in range(tess.n_cells)])
    expected = np.minimum(params.inlay, (depth - 1.0) / params.steps)
    small = np.flatnonzero(expected < params.inlay)
    assert len(small) >= tess.n_cells // 2 and sorted(int(c) for c in narrow) == small.tolist()
    assert np.allclose([narrow[str(c)] for c in small], expected[small])
    for c in range(tess.n_cells):
        step = lay.faces[lay.footprint(2) & (lay.cell == c)]
        reach = lay.distance[step].max()
        assert abs(reach - 2 * expected[c]) <= 0.05, (c, reach, expected[c])  # within the cut's regula falsi
    skeleton = _manifold(d.skeleton[0])
    assert skeleton.status() == m3d.Error.NoError
    for p in d.shells:
        assert skeleton.min_gap(_manifold(p), 1.0) >= params.clearance - 0.01, p.name


def test_cells_too_small_for_an_opening_get_a_floor(tess):
    """A cell whose retracted depth holds its steps reaching under its shell but no opening
    below them is floored: its deepest step closes the cell (every face of it inside the last
    footprint), the steps above still reach 0.25 mm under the shell's edge, and the parts are
    closed solids keeping the clearance. (Three steps and a 0.8 mm clearance: the border leaves
    the smallest cell 3.5 mm from its retracted border to its centre, where 3 x 1.07 + 1 mm
    would be needed for an opening and 2 x 1.07 + 1 for a floor.)"""
    from core.decomposition.reversal import border_distance, cell_depth

    depth = cell_depth(tess, border_distance(tess))
    smallest = int(np.argmin(depth))
    params = DecomposeParams(border=2 * (float(depth[smallest]) - 4.7), steps=3, clearance=0.8)
    d = decompose(tess, params, backend("numpy"))
    floored = d.report()["floored_cells"]
    assert smallest in floored, floored
    lay = d.layout
    start = params.offsets()[0]
    last = params.n_steps
    for c in floored:
        cell_faces = lay.cell == c
        gone = lay.retreat[cell_faces] if lay.retreat is not None else False
        assert np.all(lay.footprint(last)[cell_faces] | gone), c
        above = lay.distance[lay.faces[lay.footprint(last - 1) & cell_faces]].max()
        assert above >= (last - 1) * (start + 0.25) - 0.05, (c, above)
    for c in set(range(tess.n_cells)) - set(floored):  # the others keep an opening
        assert not np.all(lay.footprint(last)[lay.cell == c]), c
    skeleton = _manifold(d.skeleton[0])
    assert skeleton.status() == m3d.Error.NoError
    for p in d.shells:
        assert skeleton.min_gap(_manifold(p), 1.0) >= params.clearance - 0.01, p.name


def test_too_curved_surfaces_are_reported_with_their_place(tess):
    with pytest.raises(TesseraError, match=r"at \(.*\) mm"):
        decompose(tess, DecomposeParams(shell=60.0, mould=True), backend("numpy"))


def test_depth_limit_tells_a_thin_wall_from_a_convex_crease():
    """A 3 mm plate limits a 2 mm offset to about half its thickness; on a 20 mm block the faces
    at an edge come nearer than 2 mm to the offset points too, but they face away: there only
    the fold depth limits, not the wall."""
    import trimesh

    from core.geometry.solids import depth_limit, fold_depth, offset_directions

    for thickness in (3.0, 20.0):
        box = trimesh.creation.box((40.0, 40.0, thickness))
        for _ in range(5):
            box = box.subdivide()
        v, f = np.asarray(box.vertices), np.asarray(box.faces)
        directions, _ = offset_directions(v, f)
        limit = depth_limit(v, f, directions, 2.0)
        fold = np.full(len(v), np.inf)
        for k in range(3):
            np.minimum.at(fold, f[:, k], 0.9 * fold_depth(v, f, directions))
        middle = (np.abs(v[:, 0]) < 10) & (np.abs(v[:, 1]) < 10)
        if thickness < 4:
            assert np.all(limit[middle] < 0.5 * thickness + 0.2), limit[middle].max()
        else:
            assert np.allclose(limit, fold), np.flatnonzero(~np.isclose(limit, fold))[:5]


def test_true_depth_scale_puts_leaning_offsets_at_their_depth():
    """On a sphere of radius 20 mm, directions leaning 30 degrees off the normal reach only
    cos(30) of the depth; the scale brings a 1 mm offset back to 1 mm from the surface."""
    from core.mesh.models import icosphere
    from core.geometry.distance import TriangleDistance
    from core.geometry.solids import true_depth_scale, vertex_normals

    v, f = icosphere(4)
    v = v * (20.0 / np.linalg.norm(v, axis=1).mean())
    n = vertex_normals(v, f)
    tangent = np.cross(n, [0.0, 0.0, 1.0])
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    lean = -(np.cos(np.radians(30)) * n + np.sin(np.radians(30)) * tangent)
    ok = np.abs(n[:, 2]) < 0.9
    scale = true_depth_scale(v, f, lean, 1.0)
    to_mesh = TriangleDistance(v[f])
    depth = to_mesh(v + scale[:, None] * lean)
    assert np.all(np.abs(depth[ok] - 1.0) < 0.01), np.abs(depth[ok] - 1.0).max()
    assert np.all(to_mesh(v + lean)[ok] < 0.9), "unscaled, the offset is only cos(30) deep"
    plain = true_depth_scale(v, f, -n, 1.0)
    assert np.allclose(plain, 1.0)


def test_a_shell_touching_the_skeleton_is_refused_by_name():
    """The last check on the parts is exact (manifold3d min_gap): a shell 0.1 mm from the
    skeleton is refused with its name; 0.45 mm away it passes and reads as the clearance."""
    import trimesh

    from core.decomposition.decompose import _exact_gap
    from core.errors import TesseraError
    from core.decomposition.parts import Part

    def box(name, x0):
        b = trimesh.creation.box((10.0, 10.0, 2.0))
        b.apply_translation((x0 + 5.0, 0.0, 0.0))
        return Part(name, np.asarray(b.vertices), np.asarray(b.faces), 0, float(b.volume))

    skeleton = box("skeleton", -10.0).manifold()
    with pytest.raises(TesseraError, match="shell_007 comes within 0.10 mm"):
        _exact_gap([box("shell_003", 5.0), box("shell_007", 0.1)], skeleton, PARAMS)
    assert _exact_gap([box("shell_003", 0.45)], skeleton, PARAMS) == pytest.approx(PARAMS.clearance)
