"""Tests for core.mesh.intake: reading, cleaning and validating triangle surface meshes.

Bad meshes are written to tmp_path by the tests themselves; the test models come from conftest's
model_path (Spot and the bunny from tests/data, the generated shapes of tests/shapes.py as OBJ).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from conftest import model_path
from core.errors import MeshError, ParameterError, TesseraError
from core.mesh.intake import (
    DEFAULT_MAX_VERTICES,
    SUPPORTED_SUFFIXES,
    UNIT_SCALE,
    MeshReport,
    SurfaceMesh,
    from_arrays,
    load_mesh,
)

# a tetrahedron wound outwards: vertices (4, 3) mm, faces (4, 3)
TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


# --------------------------------------------------------------------------------------------
# helpers: tiny writers, so each test states its mesh in a few lines


def write_obj(path: Path, vertices, faces) -> Path:
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(vertices, dtype=float)]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_off(path: Path, vertices, faces) -> Path:
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"]
    lines += [f"{x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(vertices, dtype=float)]
    lines += ["3 " + " ".join(str(i) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_ply(path: Path, vertices, faces) -> Path:
    header = [
        "ply", "format ascii 1.0", f"element vertex {len(vertices)}",
        "property float64 x", "property float64 y", "property float64 z",
        f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header",
    ]
    body = [f"{x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(vertices, dtype=float)]
    body += ["3 " + " ".join(str(i) for i in face) for face in faces]
    path.write_text("\n".join(header + body) + "\n")
    return path


def signed_volume(mesh: SurfaceMesh) -> float:
    v, f = mesh.vertices, mesh.faces
    return float(np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])) / 6.0)


def assert_consistent_winding(faces: np.ndarray) -> None:
    """Every directed edge appears at most once: neighbours run a shared edge opposite ways."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed)


def needs_lxml() -> None:
    pytest.importorskip("lxml", reason="trimesh reads and writes 3MF through lxml")


# --------------------------------------------------------------------------------------------
# file-level errors


def test_missing_file(tmp_path):
    with pytest.raises(MeshError, match="file not found"):
        load_mesh(tmp_path / "nope.obj")


def test_unsupported_suffix_lists_supported(tmp_path):
    path = tmp_path / "model.fbx"
    path.write_text("whatever")
    with pytest.raises(MeshError, match="unsupported file type") as info:
        load_mesh(path)
    for suffix in SUPPORTED_SUFFIXES:
        assert suffix in str(info.value)


@pytest.mark.parametrize("name, content", [
    ("broken.ply", "ply\nformat nonsense\n"),
    ("broken.off", "OFF\n3 x\n"),
    ("broken.3mf", "this is not a zip archive"),
])
def test_corrupt_file_is_wrapped(tmp_path, name, content):
    if name.endswith(".3mf"):
        needs_lxml()
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(MeshError, match="could not read the file") as info:
        load_mesh(path)
    assert info.value.__cause__ is not None  # trimesh's own exception kept as the cause


def test_empty_file(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_bytes(b"")
    with pytest.raises(MeshError, match="empty"):
        load_mesh(path)


def test_file_without_geometry(tmp_path):
    path = tmp_path / "comments.obj"
    path.write_text("# nothing but a comment\n")
    with pytest.raises(MeshError, match="no vertices"):
        load_mesh(path)


def test_point_cloud_has_no_faces(tmp_path):
    path = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((20, 3))).export(path)
    with pytest.raises(MeshError, match="no faces"):
        load_mesh(path)
    path = write_obj(tmp_path / "points.obj", TETRA_V, [])
    with pytest.raises(MeshError, match="no faces.*point cloud"):
        load_mesh(path)


# --------------------------------------------------------------------------------------------
# parameters


@pytest.mark.parametrize("units", ["km", "MM", "", None])
def test_unknown_units(units):
    with pytest.raises(ParameterError, match="units=.*'mm', 'cm', 'm', 'in'"):
        from_arrays(TETRA_V, TETRA_F, units=units)


@pytest.mark.parametrize("limit", [0, -5, 2.5, True])
def test_bad_max_vertices(tmp_path, limit):
    with pytest.raises(ParameterError, match="max_vertices.*positive integer"):
        from_arrays(TETRA_V, TETRA_F, max_vertices=limit)
    with pytest.raises(ParameterError, match="max_vertices"):
        load_mesh(write_obj(tmp_path / "t.obj", TETRA_V, TETRA_F), max_vertices=limit)


def test_parameter_error_is_a_tessera_error():
    with pytest.raises(TesseraError):
        from_arrays(TETRA_V, TETRA_F, units="furlong")


# --------------------------------------------------------------------------------------------
# array-level errors


def test_nan_coordinates(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nv 0 0 inf\nf 1 2 3\nf 1 3 4\n")
    with pytest.raises(MeshError, match=r"2 vertices have NaN or infinite.*first: vertex 1\b"):
        load_mesh(path)
    vertices = TETRA_V.copy()
    vertices[3, 0] = np.inf
    with pytest.raises(MeshError, match="1 vertices have NaN or infinite.*vertex 3"):
        from_arrays(vertices, TETRA_F)


def test_too_many_vertices_suggests_decimation(tmp_path):
    path = write_ply(tmp_path / "t.ply", TETRA_V, TETRA_F)
    with pytest.raises(MeshError, match="4 vertices, more than max_vertices=3.*Quadric Edge "
                                        "Collapse.*raise max_vertices"):
        load_mesh(path, max_vertices=3)
    assert load_mesh(path, max_vertices=4).report.vertices == 4


def test_vertex_limit_counts_merged_vertices(tmp_path):
    # an STL stores three vertices per facet; the limit applies after they are merged
    ico = trimesh.creation.icosphere(2)
    path = tmp_path / "ico.stl"
    ico.export(path)
    mesh = load_mesh(path, max_vertices=len(ico.vertices))
    assert mesh.report.vertices_in == 3 * len(ico.faces)
    assert mesh.report.vertices == len(ico.vertices)


def test_face_index_out_of_range(tmp_path):
    path = write_ply(tmp_path / "bad.ply", TETRA_V[:3], [[0, 1, 7]])
    with pytest.raises(MeshError, match=r"1 faces use vertex indices out of range.*face 0.*"
                                        r"\[0, 1, 7\].*0 to 2"):
        load_mesh(path)
    with pytest.raises(MeshError, match="out of range.*face 2"):
        from_arrays(TETRA_V, [[0, 2, 1], [0, 1, 3], [0, 3, -1]])


@pytest.mark.parametrize("faces, match", [
    ([[0, 1, 2, 3]], "triangles"),
    ([[0.0, 1.5, 2.0]], "whole numbers"),
])
def test_bad_face_arrays(faces, match):
    with pytest.raises(MeshError, match=match):
        from_arrays(TETRA_V, faces)


def test_bad_vertex_shape():
    with pytest.raises(MeshError, match=r"\(n, 3\)"):
        from_arrays(TETRA_V[:, :2], TETRA_F)


# --------------------------------------------------------------------------------------------
# cleaning: what is removed or merged, and how it is counted


def test_degenerate_faces_removed(tmp_path):
    vertices = np.vstack([TETRA_V, [[0.5, 0.0, 0.0]]])  # 4: midpoint of edge 0-1
    faces = np.vstack([TETRA_F, [[0, 0, 2], [0, 1, 4]]])  # repeated index, zero area
    mesh = load_mesh(write_obj(tmp_path / "deg.obj", vertices, faces))
    report = mesh.report
    assert report.degenerate_faces_removed == 2
    assert report.unreferenced_vertices_removed == 1  # the midpoint, left unused
    assert (report.faces, report.vertices, report.boundary_loops) == (4, 4, 0)
    assert any("degenerate" in w for w in report.warnings)


def test_tiny_but_valid_faces_are_kept():
    # tolerances scale with the model: the same tetrahedron at 1e-4 mm stays intact
    mesh = from_arrays(TETRA_V * 1e-4, TETRA_F)
    assert mesh.report.degenerate_faces_removed == 0 and mesh.report.faces == 4


def test_duplicate_faces_removed():
    faces = np.vstack([TETRA_F, [[1, 0, 2], [3, 2, 1]]])  # same sets, other order and winding
    mesh = from_arrays(TETRA_V, faces)
    assert mesh.report.duplicate_faces_removed == 2
    assert mesh.report.faces == 4 and mesh.report.genus == 0
    np.testing.assert_array_equal(mesh.faces, TETRA_F)  # the first occurrences are kept


def test_seam_vertices_merged(tmp_path):
    # every face has its own three vertices, like an STL or a textured OBJ; one copy is
    # off by far less than the 1e-9 * diagonal tolerance, one copy has -0.0 for 0.0
    vertices = TETRA_V[TETRA_F.ravel()].copy()
    vertices[5, 0] += 1e-12
    vertices[3] = -vertices[3]
    faces = np.arange(12).reshape(4, 3)
    mesh = load_mesh(write_off(tmp_path / "split.off", vertices, faces))
    report = mesh.report
    assert report.merged_vertices == 8
    assert (report.vertices, report.boundary_loops, report.components, report.genus) == (4, 0, 1, 0)
    # the lowest input index of each group is kept, in input order
    np.testing.assert_array_equal(mesh.source_index, [0, 1, 2, 5])
    np.testing.assert_array_equal(mesh.vertices, vertices[[0, 1, 2, 5]])
    assert any("merged" in w for w in report.warnings)


def test_distinct_close_vertices_are_not_merged():
    vertices = np.vstack([TETRA_V, TETRA_V + [1e-6, 0, 0]])  # 1e-6 mm apart: far above tolerance
    faces = np.vstack([TETRA_F, TETRA_F + 4])
    mesh = from_arrays(vertices, faces)
    assert mesh.report.merged_vertices == 0 and mesh.report.components == 2


def test_unreferenced_vertices_removed(tmp_path):
    vertices = np.vstack([[[9, 9, 9]], TETRA_V, [[7, 7, 7]]])
    mesh = load_mesh(write_off(tmp_path / "extra.off", vertices, TETRA_F + 1))
    assert mesh.report.unreferenced_vertices_removed == 2
    assert mesh.report.vertices == 4
    np.testing.assert_array_equal(mesh.source_index, [1, 2, 3, 4])
    np.testing.assert_array_equal(mesh.faces, TETRA_F)  # indices shift down, order kept


def test_obj_keeps_file_vertex_order(tmp_path):
    # an unused vertex before the used ones is counted, not silently dropped
    vertices = np.vstack([[[9, 9, 9]], TETRA_V[::-1]])
    faces = (3 - TETRA_F) + 1
    mesh = load_mesh(write_obj(tmp_path / "order.obj", vertices, faces))
    assert mesh.report.unreferenced_vertices_removed == 1
    np.testing.assert_array_equal(mesh.vertices, TETRA_V[::-1])


def test_nothing_left_after_cleaning():
    vertices = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]  # all on a line
    with pytest.raises(MeshError, match="no faces left after removing 2 degenerate"):
        from_arrays(vertices, [[0, 1, 2], [1, 2, 3]])


def test_report_counts_add_up(tmp_path):
    vertices = np.vstack([TETRA_V[TETRA_F.ravel()], [[5, 5, 5]]])
    faces = np.vstack([np.arange(12).reshape(4, 3), [[0, 0, 1]], [[2, 1, 0]]])
    report = from_arrays(vertices, faces).report
    assert report.vertices_in - report.merged_vertices - report.unreferenced_vertices_removed \
        == report.vertices == 4
    assert report.faces_in - report.degenerate_faces_removed - report.duplicate_faces_removed \
        == report.faces == 4


# --------------------------------------------------------------------------------------------
# topology


def test_non_manifold_edge(tmp_path):
    vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]]
    faces = [[0, 1, 2], [1, 0, 3], [0, 1, 4]]  # three faces on edge 0-1
    with pytest.raises(MeshError, match=r"1 non-manifold edges.*used by 3 faces.*\(0, 0, 0\) mm"
                                        r".*\(1, 0, 0\) mm.*--repair auto.*Repair non Manifold Edges"):
        load_mesh(write_obj(tmp_path / "book.obj", vertices, faces), repair="off")


def test_non_manifold_vertex_two_cones(tmp_path):
    # two tetrahedra touching at one tip: vertex 0 has two separate closed fans
    other = -TETRA_V[1:] * [1, 1, 1]
    vertices = np.vstack([TETRA_V, other])
    second = np.where(TETRA_F == 0, 0, TETRA_F + 3)[:, [0, 2, 1]]
    faces = np.vstack([TETRA_F, second])
    with pytest.raises(MeshError, match=r"1 non-manifold vertices.*\(0, 0, 0\) mm.*2 separate "
                                        r"fans.*--repair auto.*Repair non Manifold Vertices"):
        load_mesh(write_off(tmp_path / "cones.off", vertices, faces), repair="off")


def test_non_manifold_vertex_bowtie():
    vertices = [[0, 0, 0], [1, 1, 0], [1, -1, 0], [-1, 1, 0], [-1, -1, 0]]
    with pytest.raises(MeshError, match="1 non-manifold vertices"):
        from_arrays(vertices, [[0, 2, 1], [0, 3, 4]], repair="off")


def test_non_manifold_vertex_check_passes_a_clean_sphere_unchanged():
    mesh = trimesh.creation.icosphere(5)  # 10K vertices, 20K faces
    clean = from_arrays(mesh.vertices, mesh.faces)
    assert len(clean.vertices) == len(mesh.vertices) and not clean.report.repairs


def test_inconsistent_winding_is_fixed():
    ico = trimesh.creation.icosphere(1)
    faces = ico.faces.copy()
    faces[[0, 5, 7]] = faces[[0, 5, 7]][:, [0, 2, 1]]
    mesh = from_arrays(ico.vertices, faces)
    assert mesh.report.flipped_faces == 3
    np.testing.assert_array_equal(mesh.faces, ico.faces)
    assert any("flipped" in w for w in mesh.report.warnings)


def test_inside_out_closed_mesh_is_turned_outwards():
    ico = trimesh.creation.icosphere(1)
    mesh = from_arrays(ico.vertices, ico.faces[:, ::-1])
    assert mesh.report.flipped_faces == len(ico.faces)
    assert signed_volume(mesh) > 0
    assert_consistent_winding(mesh.faces)


def test_open_mesh_keeps_majority_winding():
    grid = trimesh.creation.box().subdivide().subdivide()
    keep = grid.triangles_center[:, 2] < 0.4  # open the top: one hole
    faces = grid.faces[keep].copy()
    faces[3] = faces[3][::-1]
    mesh = from_arrays(grid.vertices, faces)
    assert mesh.report.flipped_faces == 1 and mesh.report.boundary_loops == 1
    assert_consistent_winding(mesh.faces)


def test_non_orientable_moebius_strip():
    n, radius, half = 24, 10.0, 2.0
    t = 2 * np.pi * np.arange(n) / n
    rails = []
    for w in (half, -half):
        r = radius + w * np.cos(t / 2)
        rails.append(np.stack([r * np.cos(t), r * np.sin(t), w * np.sin(t / 2)], axis=1))
    vertices = np.vstack(rails)  # a_i = i, b_i = n + i
    faces = []
    for i in range(n):
        a, b = i, n + i
        a2, b2 = (i + 1, n + i + 1) if i < n - 1 else (n, 0)  # the half twist swaps the rails
        faces += [[a, b, a2], [b, b2, a2]]
    with pytest.raises(MeshError, match="non-orientable"):
        from_arrays(vertices, faces)


def test_holes_and_pieces_are_allowed_and_reported():
    square_v = np.array([[5, 0, 0], [6, 0, 0], [6, 1, 0], [5, 1, 0]], dtype=float)
    vertices = np.vstack([TETRA_V, square_v])
    faces = np.vstack([TETRA_F, [[4, 5, 6], [4, 6, 7]]])
    report = from_arrays(vertices, faces).report
    assert (report.components, report.boundary_loops, report.genus) == (2, 1, None)
    assert any("1 open boundary (holes)" in w for w in report.warnings)
    assert any("2 separate pieces" in w for w in report.warnings)


def test_genus_of_a_torus():
    torus = trimesh.creation.torus(major_radius=10, minor_radius=3)
    assert from_arrays(torus.vertices, torus.faces).report.genus == 1


# --------------------------------------------------------------------------------------------
# units, fingerprint, conversions


def test_units_inch_scales_by_25_4(tmp_path):
    path = write_obj(tmp_path / "t.obj", TETRA_V, TETRA_F)
    mesh = load_mesh(path, units="in")
    np.testing.assert_allclose(mesh.vertices, TETRA_V * 25.4)
    assert mesh.report.scale == 25.4 == UNIT_SCALE["in"]
    assert UNIT_SCALE == {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}


def test_declared_file_units_that_disagree_are_noted(tmp_path):
    needs_lxml()
    path = tmp_path / "t.3mf"
    trimesh.Trimesh(TETRA_V * 20, TETRA_F, process=False).export(path)  # declares millimetres
    assert load_mesh(path).report.warnings == ()
    assert any("declares its units as 'mm'" in w for w in load_mesh(path, units="in").report.warnings)


def test_fingerprint(tmp_path):
    path = write_obj(tmp_path / "t.obj", TETRA_V, TETRA_F)
    first, second = load_mesh(path), load_mesh(path)
    assert first.fingerprint == second.fingerprint == from_arrays(TETRA_V, TETRA_F).fingerprint
    expected = hashlib.sha256(first.vertices.astype("<f8").tobytes()
                              + first.faces.astype("<i8").tobytes()).hexdigest()
    assert first.fingerprint == expected
    moved = TETRA_V.copy()
    moved[2, 1] += 1e-9
    assert from_arrays(moved, TETRA_F).fingerprint != first.fingerprint


def test_surface_mesh_arrays():
    vertices = TETRA_V.astype(np.float32)
    faces = TETRA_F.astype(np.int32)
    mesh = from_arrays(vertices, faces)
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert mesh.vertices.flags.c_contiguous and mesh.faces.flags.c_contiguous
    assert not mesh.vertices.flags.writeable and not mesh.faces.flags.writeable
    assert vertices.flags.writeable  # the caller's arrays are not frozen
    with pytest.raises(dataclasses.FrozenInstanceError):
        mesh.report = None  # frozen


def test_to_trimesh_and_to_dict():
    mesh = from_arrays(TETRA_V * 20, TETRA_F, source="tetra")
    tm = mesh.to_trimesh()
    assert isinstance(tm, trimesh.Trimesh) and tm.is_watertight
    np.testing.assert_array_equal(tm.faces, mesh.faces)
    data = json.loads(json.dumps(mesh.report.to_dict()))
    assert data["source"] == "tetra" and data["genus"] == 0 and data["warnings"] == []
    assert isinstance(mesh.report, MeshReport)
    assert DEFAULT_MAX_VERTICES == 5_000_000


@pytest.mark.parametrize("suffix", SUPPORTED_SUFFIXES)
def test_icosphere_round_trip(tmp_path, suffix):
    if suffix == ".3mf":
        needs_lxml()
    ico = trimesh.creation.icosphere(3)
    path = tmp_path / f"ico{suffix}"
    ico.export(path)
    mesh = load_mesh(path)
    assert (mesh.report.vertices, mesh.report.faces) == (len(ico.vertices), len(ico.faces))
    assert (mesh.report.genus, mesh.report.boundary_loops, mesh.report.flipped_faces) == (0, 0, 0)
    if suffix != ".stl":  # an STL has no shared vertices, so no vertex order to keep
        np.testing.assert_allclose(mesh.vertices, ico.vertices, atol=1e-6)
        np.testing.assert_array_equal(mesh.faces, ico.faces)


def test_3mf_with_several_objects_is_joined(tmp_path):
    needs_lxml()
    box = trimesh.creation.box()
    ball = trimesh.creation.icosphere(1)
    ball.apply_translation([5, 0, 0])
    path = tmp_path / "two.3mf"
    trimesh.Scene([box, ball]).export(path)
    report = load_mesh(path).report
    assert report.components == 2
    assert report.vertices == len(box.vertices) + len(ball.vertices)


# --------------------------------------------------------------------------------------------
# the test models


@pytest.mark.parametrize("name", ["cad-part", "figure", "ring-arm", "spot", "stanford-bunny"])
def test_model_loads(name):
    mesh = load_mesh(model_path(name))
    assert mesh.report.faces > 1000
    assert_consistent_winding(mesh.faces)
    if name == "stanford-bunny":
        assert mesh.report.boundary_loops > 0 and mesh.report.genus is None
    if name == "ring-arm":
        assert mesh.report.genus == 1
    if name in ("cad-part", "figure"):
        assert (mesh.report.boundary_loops, mesh.report.components, mesh.report.genus) == (0, 1, 0)
    if mesh.report.boundary_loops == 0:
        assert signed_volume(mesh) > 0


def test_spot_texture_seams_are_merged():
    path = model_path("spot")
    # trimesh's default OBJ reader splits vertices at texture seams; merging must close them
    split = trimesh.load(path, process=False)
    mesh = from_arrays(split.vertices, split.faces, source="spot")
    report = mesh.report
    assert report.merged_vertices > 0
    assert (report.boundary_loops, report.components, report.genus) == (0, 1, 0)
    # load_mesh reads OBJ in file order: the same closed mesh, vertices as the file's v lines
    loaded = load_mesh(path)
    file_vertices = np.array([line.split()[1:4] for line in path.read_text().splitlines()
                              if line.startswith("v ")], dtype=float)
    np.testing.assert_array_equal(loaded.vertices, file_vertices)
    assert (loaded.report.boundary_loops, loaded.report.components) == (0, 1)
    assert loaded.fingerprint == mesh.fingerprint


def test_bunny_validates_from_arrays_as_from_its_file():
    """Intake's speed is measured in bench/ (performance claims live there, not in tests)."""
    path = model_path("stanford-bunny")
    split = trimesh.load(path, process=False)
    mesh = from_arrays(split.vertices, split.faces)
    assert mesh.fingerprint == load_mesh(path).fingerprint
