"""Stability analysis (core/analysis): answers known in closed form (a cantilever, a block in
uniform tension), the C3D10 node order, bad input refused before meshing, and a decomposition of
a real mesh analysed end to end with its shells bonded to the skeleton."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from core.analysis.analyse import analyse_bodies
from core.analysis.bodies import Body, ready_for_meshing
from core.analysis.loadcase import LoadCase
from core.analysis.material import PA12, Material, material_named
from core.analysis.tetmesh import tet_mesh
from core.errors import MeshError, ParameterError

pytest.importorskip("gmsh")
if shutil.which("ccx") is None:
    pytest.skip("CalculiX (ccx) is not installed: apt install calculix-ccx", allow_module_level=True)


def _box(extents, corner=(0.0, 0.0, 0.0), name="box") -> Body:
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(np.asarray(extents) / 2 + np.asarray(corner))
    return Body(name, np.asarray(m.vertices, float), np.asarray(m.faces, np.int64), "part")


def test_cantilever_tip_matches_beam_theory(tmp_path):
    """A 10 x 10 x 100 mm PA12 column held at its foot, 10 N sideways on its top face: the tip
    moves F L^3 / (3 E I) (Euler-Bernoulli) plus the shear term F L / (k G A), within 3%."""
    column = _box((10.0, 10.0, 100.0))
    case = LoadCase(fix_below=0.0, force=10.0, at=(5.0, 5.0, 100.0), radius=4.0, direction=(1.0, 0.0, 0.0))
    r = analyse_bodies("column", "part", [column], case, PA12, element_size=2.5, workdir=tmp_path)
    E, nu, L, I, A = PA12.modulus, PA12.poisson, 100.0, 10.0**4 / 12, 100.0
    G = E / (2 * (1 + nu))
    expected = 10.0 * L**3 / (3 * E * I) + 10.0 * L / (5 / 6 * G * A)
    assert r.max_displacement == pytest.approx(expected, rel=0.03)
    assert r.max_displacement_at[2] == pytest.approx(100.0, abs=0.5)
    assert r.volume == pytest.approx(10_000.0, rel=1e-9)
    assert r.meshed_volume == pytest.approx(10_000.0, rel=1e-6)
    assert any("long edges split" in c for c in r.changes)   # a box of 12 triangles, edges up to 100 mm
    assert (tmp_path / "analysis.inp").is_file() and (tmp_path / "analysis.frd").is_file()


def test_block_in_uniform_tension_has_uniform_stress():
    """Patch test: with Poisson's ratio 0 a block pulled on its top face by a uniform traction has
    sigma_zz = F / A everywhere and stretches by sigma L / E."""
    material = Material("test", modulus=1000.0, poisson=0.0, density=1.0, source="test")
    block = _box((20.0, 20.0, 20.0))
    case = LoadCase(fix_below=0.0, force=100.0, at=(10.0, 10.0, 20.0), radius=40.0, direction=(0.0, 0.0, 1.0))
    r = analyse_bodies("block", "part", [block], case, material, element_size=5.0)
    sigma = 100.0 / 400.0
    assert r.loaded_area == pytest.approx(400.0, rel=1e-6)
    assert r.max_von_mises == pytest.approx(sigma, rel=0.01)
    assert r.max_displacement == pytest.approx(sigma * 20.0 / 1000.0, rel=0.01)


def test_c3d10_elements_have_their_edge_nodes_in_calculix_order():
    """Nodes 5..10 of every element lie at the middles of edges 1-2, 2-3, 3-1, 1-4, 2-4, 3-4 (the
    C3D10 order), and every element has positive volume."""
    mesh = tet_mesh([_box((10.0, 6.0, 4.0))], threads=1)
    p = mesh.nodes[mesh.elements]                                       # (m, 10, 3)
    pairs = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]
    for k, (a, b) in enumerate(pairs):
        assert np.abs(p[:, 4 + k] - (p[:, a] + p[:, b]) / 2).max() < 1e-9
    assert (mesh.volumes() > 0).all()
    assert mesh.volumes().sum() == pytest.approx(240.0, rel=1e-9)


def test_bad_load_cases_are_refused_before_meshing():
    column = _box((10.0, 10.0, 50.0))
    with pytest.raises(ParameterError, match="no fixed region"):
        analyse_bodies("c", "part", [column], LoadCase(-5.0, 10.0, (5.0, 5.0, 50.0)), PA12)
    with pytest.raises(ParameterError, match="holds the whole model"):
        analyse_bodies("c", "part", [column], LoadCase(60.0, 10.0, (5.0, 5.0, 50.0)), PA12)
    with pytest.raises(ParameterError, match="off the model"):
        analyse_bodies("c", "part", [column], LoadCase(1.0, 10.0, (5.0, 5.0, 90.0), radius=5.0), PA12)
    for bad in (dict(force=0.0), dict(radius=-1.0), dict(direction=(0.0, 0.0, 0.0))):
        with pytest.raises(ParameterError):
            replace(LoadCase(1.0, 10.0, (5.0, 5.0, 50.0)), **bad)
    with pytest.raises(ParameterError, match="--element-size"):
        analyse_bodies("c", "part", [column], LoadCase(1.0, 10.0, (5.0, 5.0, 50.0)), PA12, element_size=0.0)
    with pytest.raises(ParameterError, match="--material must be one of"):
        material_named("steel-ish")


def test_an_open_part_is_refused_by_name():
    column = _box((10.0, 10.0, 50.0))
    opened = replace(column, name="shell_007", faces=column.faces[1:])
    with pytest.raises(MeshError, match="shell_007 is not a closed solid"):
        ready_for_meshing(opened, 2.0)


def test_skins_of_an_open_model_are_refused_before_meshing(tmp_path):
    from core.analysis.study import StudyOptions, run_study

    column = _box((10.0, 10.0, 50.0))
    case = LoadCase(1.0, 10.0, (5.0, 5.0, 50.0))
    with pytest.raises(ParameterError, match="--compare-skins none"):
        run_study(None, (column.vertices, column.faces[1:]), case, PA12, StudyOptions(skins=(1.0,)), tmp_path)


def test_built_in_chair_is_a_closed_solid():
    from core.mesh.models import CHAIR_SEAT_TOP, chair_model

    v, f = chair_model()
    m = trimesh.Trimesh(v, f, process=False)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    top = v[np.hypot(v[:, 0], v[:, 1]) < 10.0, 2].max()
    assert top == pytest.approx(CHAIR_SEAT_TOP, abs=1.0)


def test_decomposition_of_a_real_mesh_against_skins(tmp_path):
    """``tessera analyse`` on Spot (a real mesh): the decomposition's shells are bonded to the
    skeleton (no shell left out), every configuration solved, the equal-volume skin as heavy as
    the decomposition, the thicker skin stiffer than the thinner one."""
    from conftest import model_path
    from core.cli import main
    from core.mesh.intake import load_mesh, rescale

    path = model_path("spot")
    v = rescale(load_mesh(path), 100.0).vertices
    top = v[np.argmax(v[:, 2])]
    out = tmp_path / "study"
    rc = main(["analyse", str(path), "--size", "100", "--cells", "10", "--preview", "--compare-skins", "1,2",
               "--at", *[f"{c:.3f}" for c in top], "-o", str(out), "-q"])
    assert rc == 0
    report = json.loads((out / "report.json").read_text())
    configs = {c["name"]: c for c in report["configurations"]}
    dec = configs["decomposition"]
    assert dec["contact"] and dec["bonded_faces"] > 0 and not dec["left_out"]
    skins = [c for c in report["configurations"] if c["kind"] == "skin"]
    assert len(skins) == 3
    equal = [c for c in skins if abs(c["volume_mm3"] - dec["volume_mm3"]) <= 0.02 * dec["volume_mm3"]]
    assert equal, (dec["volume_mm3"], [c["volume_mm3"] for c in skins])
    thin, thick = configs["skin_1mm"], configs["skin_2mm"]
    assert thick["max_displacement_mm"] < thin["max_displacement_mm"]
    assert all(c["max_displacement_mm"] > 0 and np.isfinite(c["max_von_mises_mpa"]) for c in skins)
    assert (out / "parts").is_dir() and (out / "decomposition" / "analysis.frd").is_file()
