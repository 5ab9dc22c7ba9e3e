"""Tests for generated models, cell colours and the Pillow renderer."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image
from scipy.spatial import Delaunay

from core.output import colors
from core.mesh import models
from core.output import render
from core.errors import ParameterError


@pytest.fixture(scope="module")
def default_mesh() -> trimesh.Trimesh:
    vertices, faces = models.default_model()
    return trimesh.Trimesh(vertices, faces, process=False)


# --- models ---------------------------------------------------------------------------


@pytest.mark.parametrize("subdivisions, count", [(4, 2562), (5, 10242), (6, 40962)])
def test_icosphere_vertex_counts(subdivisions: int, count: int) -> None:
    vertices, faces = models.icosphere(subdivisions, radius=20.0)
    assert vertices.shape == (count, 3) and vertices.dtype == np.float64
    assert faces.shape == (2 * count - 4, 3) and faces.dtype == np.int64
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 20.0)


def test_icosphere_rejects_bad_arguments() -> None:
    with pytest.raises(ParameterError):
        models.icosphere(-1)
    with pytest.raises(ParameterError):
        models.icosphere(2, radius=0.0)


def test_geodesic_sphere_counts_and_orientation() -> None:
    vertices, faces = models.geodesic_sphere(7)
    assert len(vertices) == 10 * 7**2 + 2 and len(faces) == 20 * 7**2
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0


def test_default_model_is_a_clean_closed_surface(default_mesh: trimesh.Trimesh) -> None:
    mesh = default_mesh
    assert 15_000 <= len(mesh.vertices) <= 25_000
    assert mesh.is_watertight
    assert mesh.is_winding_consistent
    assert mesh.volume > 0  # outward oriented
    assert mesh.euler_number == 2  # genus 0
    assert len(mesh.split(only_watertight=False)) == 1
    height = np.ptp(mesh.vertices[:, 2])
    assert 140.0 <= height <= 160.0
    assert np.degrees(mesh.face_angles.min()) > 15.0


def test_default_model_is_deterministic(default_mesh: trimesh.Trimesh) -> None:
    vertices, faces = models.default_model()
    assert np.array_equal(vertices, default_mesh.vertices)
    assert np.array_equal(faces, default_mesh.faces)
    assert isinstance(models.DEFAULT_MODEL_NAME, str) and models.DEFAULT_MODEL_NAME


# --- colours --------------------------------------------------------------------------


def _planar_graph(n: int, seed: int) -> np.ndarray:
    points = np.random.default_rng(seed).uniform(0.0, 100.0, (n, 2))
    simplices = Delaunay(points).simplices
    return np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [2, 0]]])


def test_cell_colors_separate_neighbours_and_are_deterministic() -> None:
    pairs = _planar_graph(60, seed=3)
    result = colors.cell_colors(pairs, 60)
    assert result.shape == (60, 3) and result.dtype == np.uint8
    assert not np.any(np.all(result[pairs[:, 0]] == result[pairs[:, 1]], axis=1))
    assert np.array_equal(result, colors.cell_colors(pairs, 60))
    # Order and orientation of the pairs do not matter.
    shuffled = np.random.default_rng(1).permutation(pairs[:, ::-1])
    assert np.array_equal(result, colors.cell_colors(shuffled, 60))
    assert len(np.unique(result, axis=0)) >= 8  # the palette is spread over the cells


def test_cell_colors_grow_palette_for_dense_graphs() -> None:
    n = 24
    i, j = np.triu_indices(n, 1)
    result = colors.cell_colors(np.stack([i, j], 1), n)
    assert len(np.unique(result, axis=0)) == n


def test_cell_colors_edge_cases() -> None:
    assert colors.cell_colors(np.zeros((0, 2), int), 0).shape == (0, 3)
    lonely = colors.cell_colors(np.array([[0, 0]]), 3)  # a self pair is ignored
    assert lonely.shape == (3, 3)
    with pytest.raises(ParameterError):
        colors.cell_colors(np.array([[0, 5]]), 3)


def test_palette_is_distinct_and_prefix_stable() -> None:
    base = colors.palette()
    assert len(np.unique(base, axis=0)) == len(base) == 16
    assert np.array_equal(colors.palette(40)[:16], base)


def test_label_colors_maps_unlabelled_to_grey() -> None:
    table = np.array([[255, 0, 0], [0, 0, 255]], np.uint8)
    out = colors.label_colors(np.array([1, -1, 0]), table)
    assert out.dtype == np.uint8
    assert out.tolist() == [[0, 0, 255], list(colors.UNLABELLED_COLOR), [255, 0, 0]]
    with pytest.raises(ParameterError):
        colors.label_colors(np.array([2]), table)


# --- render ---------------------------------------------------------------------------


def _half_red_half_blue() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    vertices, faces = models.icosphere(3, radius=30.0)
    vertex_colors = np.where((vertices[:, 0] > 0)[:, None], [220, 30, 30], [30, 30, 220])
    return vertices, faces, vertex_colors.astype(np.uint8)


@pytest.mark.parametrize("view", ["front", "iso", (0.3, -1.0, 0.2)])
def test_render_to_array_shows_both_colours_on_background(view) -> None:
    vertices, faces, vertex_colors = _half_red_half_blue()
    image = render.render_to_array(vertices, faces, vertex_colors, view, size=96)
    assert image.shape == (96, 96, 3) and image.dtype == np.uint8
    rgb = image.astype(int)
    red = (rgb[..., 0] > rgb[..., 2] + 60) & (rgb[..., 0] > rgb[..., 1] + 60)
    blue = (rgb[..., 2] > rgb[..., 0] + 60) & (rgb[..., 2] > rgb[..., 1] + 60)
    assert red.sum() > 200 and blue.sum() > 200
    for corner in (image[0, 0], image[0, -1], image[-1, 0], image[-1, -1]):
        assert tuple(corner) == render.BACKGROUND
    # The sphere is centred and fills the tile: the centre row is covered edge to edge
    # apart from the margin.
    covered = np.any(image[48] != render.BACKGROUND, axis=1)
    assert 0.8 * 96 < covered.sum() < 96


def test_render_shading_and_open_meshes() -> None:
    vertices, faces = models.icosphere(3, radius=30.0)
    image = render.render_to_array(vertices, faces, None, "front", size=96).astype(int)
    centre, rim = image[48, 48].sum(), image[48, 8].sum()
    assert centre > rim  # Lambert shading darkens the silhouette
    # Keep only the back half (y > 0): seen from the front it is an open bowl.
    back = faces[vertices[faces].mean(axis=1)[:, 1] > 0]
    culled = render.render_to_array(vertices, back, None, "front", size=64)
    shown = render.render_to_array(vertices, back, None, "front", size=64, cull_backfaces=False)
    assert np.any(shown[32, 32] != render.BACKGROUND)
    assert np.any(np.abs(culled.astype(int) - shown.astype(int)).sum(axis=2) > 30)


def test_render_views_writes_png(tmp_path) -> None:
    vertices, faces, vertex_colors = _half_red_half_blue()
    path = render.render_views(vertices, faces, vertex_colors, tmp_path / "sub" / "views.png", size=64)
    assert path == tmp_path / "sub" / "views.png"
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size == (128, 128)
    titled = render.render_views(
        vertices, faces, vertex_colors, tmp_path / "titled.png", views=("front", "top", "iso"),
        size=64, title="half and half",
    )
    with Image.open(titled) as image:
        assert image.size == (128, 128 + render.title_height(64))
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["titled.png", "views.png"]


def test_render_rejects_bad_view() -> None:
    vertices, faces, vertex_colors = _half_red_half_blue()
    with pytest.raises(ParameterError):
        render.render_to_array(vertices, faces, vertex_colors, "diagonal", size=32)
