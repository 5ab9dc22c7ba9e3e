"""Packing parts into build volumes (core.fabrication.packing) and writing them out (core.output.export)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

m3d = pytest.importorskip("manifold3d")
trimesh = pytest.importorskip("trimesh")

from core.errors import ParameterError  # noqa: E402
from core.output.export import write_3mf, write_build_3mf, write_stl  # noqa: E402
from core.fabrication.packing import Packing, Build, apply_transform, mesh_volume, pack  # noqa: E402
from core.fabrication.packing_check import check_packing  # noqa: E402

SPACING = 3.0
VOLUME = (100.0, 80.0, 25.0)  # the mixed parts need two of these


def _rotated(v: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    r = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
    return v @ r.T + rng.uniform(-50, 50, 3)


def _from_manifold(man) -> tuple[np.ndarray, np.ndarray]:
    mesh = man.to_mesh()
    return np.asarray(mesh.vert_properties[:, :3], dtype=np.float64), np.asarray(mesh.tri_verts, dtype=np.int64)


def bowl(radius: float, depth: float, thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """A spherical cap ``depth`` mm deep of a sphere of ``radius`` mm, ``thickness`` mm thick."""
    shell = m3d.Manifold.sphere(radius, 96) - m3d.Manifold.sphere(radius - thickness, 96)
    return _from_manifold(shell.trim_by_plane([0.0, 0.0, -1.0], radius - depth))


def three_arms(length: float, width: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A Y: three boxes from the centre at 120 degrees, unioned."""
    arm = m3d.Manifold.cube([length, width, height]).translate([0.0, -width / 2, 0.0])
    arms = [arm.rotate([0.0, 0.0, 120.0 * k + 7.0 * k * k]) for k in range(3)]
    return _from_manifold(m3d.Manifold.batch_boolean(arms, m3d.OpType.Add))


def box(x: float, y: float, z: float):
    m = trimesh.creation.box([x, y, z])
    return np.asarray(m.vertices), np.asarray(m.faces)


def cylinder(r: float, h: float):
    m = trimesh.creation.cylinder(radius=r, height=h, sections=32)
    return np.asarray(m.vertices), np.asarray(m.faces)


@pytest.fixture(scope="module")
def mixed():
    """Bowls, boxes, cylinders and Ys in random orientations."""
    rng = np.random.default_rng(7)
    shapes = ([bowl(30.0, 12.0, 1.5) for _ in range(4)] + [bowl(22.0, 8.0, 1.2) for _ in range(2)]
              + [box(*rng.uniform(8, 20, 3)) for _ in range(5)] + [cylinder(5.0, 18.0) for _ in range(3)]
              + [three_arms(18.0, 6.0, 4.0) for _ in range(4)])
    return [(_rotated(v, rng), f) for v, f in shapes]


@pytest.fixture(scope="module")
def mixed_packing(mixed):
    calls = []
    packing = pack(mixed, VOLUME, SPACING, progress=lambda f, msg: calls.append((f, msg)))
    return packing, calls


def test_every_part_placed_inside_and_apart(mixed, mixed_packing):
    packing, _ = mixed_packing
    assert len(packing.builds) >= 2
    assert sorted(i for b in packing.builds for i, _ in b.placements) == list(range(len(mixed)))
    assert np.all(packing.build_of >= 0)
    for b, build in enumerate(packing.builds):
        for i, t in build.placements:
            assert packing.build_of[i] == b
            assert np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-9)
            assert np.linalg.det(t[:3, :3]) == pytest.approx(1.0)  # turned, never mirrored
            v = apply_transform(mixed[i][0], t)
            assert v.min() >= -1e-9 and np.all(v.max(axis=0) <= np.array(build.volume) + 1e-9)
    check = check_packing(mixed, packing)
    assert check.pairs > 0
    assert check.min_gap >= SPACING - 0.01, check
    assert check.max_overlap < 1e-6 and check.max_outside < 1e-6 and check.ok


def test_densities_and_progress(mixed, mixed_packing):
    packing, calls = mixed_packing
    total = sum(abs(mesh_volume(v, f)) for v, f in mixed)
    assert sum(b.parts_volume for b in packing.builds) == pytest.approx(total)
    for b in packing.builds:
        assert b.density == pytest.approx(b.parts_volume / float(np.prod(VOLUME)))
        assert 0 < b.density <= b.packed_density < 1
    fractions = [f for f, _ in calls]
    assert len(calls) == len(mixed) and fractions == sorted(fractions) and fractions[-1] == pytest.approx(1.0)


def test_opens_more_builds_when_full():
    parts = [box(40.0, 40.0, 40.0) for _ in range(5)]  # two fit side by side, none on top
    packing = pack(parts, (90.0, 45.0, 60.0), SPACING)
    assert len(packing.builds) == 3
    assert sorted(len(b.placements) for b in packing.builds) == [1, 2, 2]
    assert check_packing(parts, packing).ok


def test_refuses_a_part_too_large_for_the_volume():
    parts = [box(10.0, 10.0, 10.0), box(200.0, 20.0, 20.0)]
    with pytest.raises(ParameterError, match=r"part 1 \(long\).*120 x 100 x 60 mm.*20\.0 x 20\.0 x 200\.0 mm"):
        pack(parts, (120.0, 100.0, 60.0), SPACING, names=["cube", "long"])


def test_stands_a_part_up_when_it_fits_only_so():
    v, f = box(10.0, 10.0, 170.0)
    packing = pack([(v @ trimesh.transformations.rotation_matrix(0.3, [1, 1, 0])[:3, :3].T, f)],
                   (120.0, 100.0, 200.0), SPACING)
    t = packing.transform_of(0)
    placed = apply_transform(v @ trimesh.transformations.rotation_matrix(0.3, [1, 1, 0])[:3, :3].T, t)
    assert np.ptp(placed[:, 2]) == pytest.approx(170.0)


def test_nested_bowls_beat_their_boxes():
    """Eight deep bowls nest in one narrow build; stacked as boxes they would need 1.4 times its height."""
    parts = [bowl(30.0, 15.0, 1.5) for _ in range(8)]
    volume = (60.0, 60.0, 100.0)
    packing = pack(parts, volume, SPACING)
    assert len(packing.builds) == 1
    ext = np.ptp(parts[0][0], axis=0)
    boxes_height = 8 * (np.min(ext) + SPACING)
    assert boxes_height > 1.4 * volume[2]
    build = packing.builds[0]
    total = sum(mesh_volume(v, f) for v, f in parts)
    box_bound = total / (8 * float(np.prod(np.sort(ext) + SPACING)))  # best density packing boxes can reach
    assert build.packed_density > 1.2 * box_bound
    assert check_packing(parts, packing).ok


def test_open_surfaces_and_named_parts():
    """Objects with vertices, faces and name (like core.geometry.part.Part) are taken as they are; an open
    surface (no inside) is packed by all its triangles, still ``spacing`` apart."""

    class Named:
        def __init__(self, name, mesh):
            self.name, self.vertices, self.faces = name, np.asarray(mesh.vertices), np.asarray(mesh.faces)

    sphere = trimesh.creation.icosphere(3, radius=20.0)
    cap = sphere.submesh([np.flatnonzero(sphere.triangles_center[:, 2] < -8.0)], append=True)
    assert not cap.is_watertight
    parts = [Named(f"cap_{k}", cap) for k in range(4)]
    packing = pack(parts, (60.0, 60.0, 60.0), SPACING)
    assert packing.names == ["cap_0", "cap_1", "cap_2", "cap_3"] and len(packing.builds) == 1
    placed = [trimesh.Trimesh(apply_transform(p.vertices, packing.transform_of(i)), p.faces, process=False)
              for i, p in enumerate(parts)]
    for a in range(4):
        for b in range(4):
            if a != b:  # vertices of one to the surface of the other
                _, dist, _ = trimesh.proximity.closest_point(placed[b], placed[a].vertices)
                assert dist.min() >= SPACING - 0.01


def test_check_packing_sees_gaps_and_overlaps():
    parts = [box(10.0, 10.0, 10.0), box(10.0, 10.0, 10.0)]
    at = lambda x: np.array([[1, 0, 0, 5 + x], [0, 1, 0, 5], [0, 0, 1, 5], [0, 0, 0, 1.0]])  # noqa: E731
    make = lambda x: Packing([Build([(0, at(0.0)), (1, at(x))], (50.0, 50.0, 50.0), 2000.0, 10.0)],  # noqa: E731
                             np.array([0, 0]), (50.0, 50.0, 50.0), SPACING)
    near = check_packing(parts, make(11.0))
    assert near.min_gap == pytest.approx(1.0) and not near.ok
    overlap = check_packing(parts, make(6.0))
    assert overlap.max_overlap == pytest.approx(400.0) and not overlap.ok
    outside = check_packing(parts, make(44.0))
    assert outside.max_outside == pytest.approx(4.0) and not outside.ok
    assert check_packing(parts, make(14.0)).ok


def test_bad_parameters_are_refused():
    parts = [box(10.0, 10.0, 10.0)]
    for kwargs, what in (({"spacing": -1.0}, "spacing"), ({"cell": 0.0}, "cell"), ({"rotations": 0}, "rotations"),
                         ({"volume": (10.0, 0.0, 10.0)}, "build volume"), ({"names": ["a", "b"]}, "names")):
        with pytest.raises(ParameterError, match=what):
            pack(parts, **kwargs)


def test_3mf_round_trip(tmp_path, mixed, mixed_packing):
    packing, _ = mixed_packing
    names = [f"part_{i:02d}" for i in range(len(mixed))]
    path = write_build_3mf(tmp_path / "build.3mf", mixed, packing, 0, names)
    scene = trimesh.load(path)
    build = packing.builds[0]
    assert isinstance(scene, trimesh.Scene)
    assert len(scene.geometry) == len(build.placements)
    assert set(scene.geometry) == {names[i] for i, _ in build.placements}
    meshes = scene.dump()
    assert sum(m.volume for m in meshes) == pytest.approx(build.parts_volume, rel=1e-6)
    lo = np.min([m.bounds[0] for m in meshes], axis=0)
    hi = np.max([m.bounds[1] for m in meshes], axis=0)
    assert np.all(lo >= -1e-5) and np.all(hi <= np.array(build.volume) + 1e-5)
    assert hi[2] == pytest.approx(build.height, abs=1e-5)
    assert not list(tmp_path.glob(".build.3mf.*"))  # written atomically: no temporary left behind


def test_3mf_transforms_and_errors(tmp_path):
    v, f = box(2.0, 4.0, 6.0)
    t = np.eye(4)
    t[:3, :3] = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])[:3, :3]
    t[:3, 3] = [10.0, 20.0, 30.0]
    path = write_3mf(tmp_path / "one.3mf", [("turned <&> box", v, f)], [t])
    scene = trimesh.load(path)
    assert list(scene.geometry) == ["turned <&> box"]
    (m,) = scene.dump()
    assert np.allclose(m.bounds, [[8.0, 19.0, 27.0], [12.0, 21.0, 33.0]])
    with pytest.raises(ParameterError, match="transforms"):
        write_3mf(tmp_path / "bad.3mf", [("a", v, f)], [t, t])
    with pytest.raises(ParameterError, match="outside"):
        write_3mf(tmp_path / "bad.3mf", [("a", v, f + 100)])
    assert not (tmp_path / "bad.3mf").exists()


def test_stl_round_trip(tmp_path):
    v, f = bowl(20.0, 6.0, 1.0)
    path = write_stl(tmp_path / "bowl.stl", v, f, name="solid bowl")
    data = path.read_bytes()
    assert not data.startswith(b"solid")
    assert struct.unpack("<I", data[80:84])[0] == len(f) and len(data) == 84 + 50 * len(f)
    m = trimesh.load(path)
    assert m.is_watertight
    assert m.volume == pytest.approx(mesh_volume(v, f), rel=1e-5)
