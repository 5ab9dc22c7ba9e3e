"""The suite's own test models: the generated shapes have the properties the tests that use them
rely on (genus 1, sharp edges and flat faces, limbs), the meshes in tests/data are the documented
ones, and missing test data skips a test, or fails it when CI is set."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import conftest
import shapes
from conftest import DATA, model_path
from core.mesh.intake import from_arrays, load_mesh

# ------------------------------------------------------------------------------------ helpers


def _dihedral(vertices: np.ndarray, faces: np.ndarray):
    """Per interior edge: (angle between the two faces' normals in degrees, edge length mm,
    whether the edge is convex)."""
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    e = mesh.face_adjacency_edges
    length = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    return np.degrees(mesh.face_adjacency_angles), length, mesh.face_adjacency_convex


def _loops(vertices: np.ndarray, faces: np.ndarray, axis: int, value: float) -> int:
    """How many closed curves the plane ``x[axis] == value`` cuts out of the surface: the
    connected groups (across shared edges) of the faces the plane crosses."""
    side = vertices[:, axis] > value
    crossed = np.flatnonzero(side[faces].any(axis=1) & ~side[faces].all(axis=1))
    if len(crossed) == 0:
        return 0
    f = faces[crossed]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(f)), 3)
    _, key = np.unique(edges, axis=0, return_inverse=True)
    key = key.ravel()
    order = np.argsort(key, kind="stable")
    same = key[order][1:] == key[order][:-1]  # an edge shared by two crossed faces
    a, b = owner[order][:-1][same], owner[order][1:][same]
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(f), len(f)))
    return connected_components(graph, directed=False)[0]


# ------------------------------------------------------------------------------------ generated


@pytest.mark.parametrize("name", sorted(shapes.SHAPES))
def test_generated_shapes_are_closed_clean_and_of_their_genus(name):
    v, f = shapes.make(name)  # make() checks closed, two-manifold, outward, Euler characteristic
    report = from_arrays(v, f, source=name).report
    assert (report.boundary_loops, report.components, report.genus) == (0, 1, shapes.SHAPES[name][1])
    assert (report.vertices, report.faces) == (report.vertices_in, report.faces_in), "intake changed nothing"
    assert report.faces > 10000, "as fine as the models they replace (12,000 to 20,000 faces)"
    v2, f2 = shapes.make(name)
    assert np.array_equal(v, v2) and np.array_equal(f, f2), "deterministic"


def test_cad_part_has_sharp_edges_and_flat_faces():
    """The stand-in for fandisk: creases (normals 29 to 112 degrees apart) along the block's
    twelve edges and across its top (about 1,000 mm in all), a concave one among them, and most
    of the area on flat faces."""
    v, f = shapes.make("cad-part")
    angle, length, convex = _dihedral(v, f)
    sharp = angle > 20.0
    assert length[sharp].sum() > 900.0, length[sharp].sum()
    assert length[sharp & ~convex].sum() > 50.0, "a concave crease (the chamfer's foot)"
    assert angle[~sharp].max() < 5.0, "away from the creases the faces meet almost flat"
    mesh = trimesh.Trimesh(v, f, process=False)
    _, plane = np.unique(np.round(mesh.face_normals, 6), axis=0, return_inverse=True)
    area = np.bincount(plane.ravel(), weights=mesh.area_faces)
    flat = area[area > 300.0]
    assert len(flat) >= 8 and flat.sum() > 0.8 * mesh.area, (len(flat), flat.sum() / mesh.area)


def test_ring_arm_is_rounded_with_a_hole_through_it():
    v, f = shapes.make("ring-arm")
    angle, _, _ = _dihedral(v, f)
    assert angle.max() < 20.0, "no sharp edge anywhere (14 degrees at most)"
    assert _loops(v, f, 2, 0.3) == 2, "the mid-plane cuts an outer and an inner outline"
    assert _loops(v, f, 0, 35.3) == 2, "across the middle: the two sides of the loop"


def test_figure_has_a_head_two_arms_and_two_legs():
    v, f = shapes.make("figure")
    assert _loops(v, f, 2, -20.0) == 2, "two legs"
    assert _loops(v, f, 2, 20.0) == 1, "the torso"
    assert _loops(v, f, 2, 65.0) == 1, "the head"
    assert _loops(v, f, 0, 35.0) == 1 and _loops(v, f, 0, -35.0) == 1, "an arm each side"


# ------------------------------------------------------------------------------------ tests/data


@pytest.mark.parametrize("name, vertices, faces", [("spot", 2002, 4000), ("stanford-bunny", 35947, 69451)])
def test_data_models_are_the_documented_ones(name, vertices, faces):
    path = model_path(name)
    mesh = load_mesh(path)
    assert (mesh.report.vertices_in, mesh.report.faces_in) == (vertices, faces)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert digest in (DATA / "README.md").read_text(), f"{path.name}: SHA-256 {digest} not in tests/data/README.md"


def test_every_data_file_is_documented():
    readme = (DATA / "README.md").read_text()
    files = sorted(p.name for p in DATA.iterdir() if p.name != "README.md")
    assert files == sorted(conftest.DATA_MODELS.values())
    for name in files:
        assert f"`{name}`" in readme, f"tests/data/{name} is not described in tests/data/README.md"


# ------------------------------------------------------------------------------------ CI


@pytest.mark.parametrize("value", [None, "", "0", "false"])
def test_missing_test_data_skips_outside_ci(monkeypatch, value):
    if value is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", value)
    with pytest.raises(pytest.skip.Exception, match="not here"):
        conftest.missing_test_data("not here")


@pytest.mark.parametrize("value", ["true", "1", "yes"])
def test_missing_test_data_fails_under_ci(monkeypatch, tmp_path, value):
    monkeypatch.setenv("CI", value)
    with pytest.raises(pytest.fail.Exception, match="CI is set"):
        conftest.missing_test_data("not here")
    monkeypatch.setattr(conftest, "SHARED_MODELS", tmp_path)
    with pytest.raises(pytest.fail.Exception, match="no-such-model"):
        model_path("no-such-model")
