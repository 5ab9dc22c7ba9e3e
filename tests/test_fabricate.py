"""Fabrication: numbered closed parts, connectors at every cut or a reason, spectral labels, packed
builds without overlaps; the CLI's files; bad parameters refused before work."""

import csv
import json

import numpy as np
import pytest
import trimesh

from conftest import backend
from test_cli import run_cli

m3d = pytest.importorskip("manifold3d", reason="fabrication needs manifold3d (pip install manifold3d)")
pytest.importorskip("pyamg", reason="spectral labels need pyamg (pip install pyamg)")
pytest.importorskip("cadquery", reason="connectors are built with cadquery (pip install cadquery)")

from core.fabrication.cuts import CUT_GAP, read_cuts  # noqa: E402
from core.decomposition.decompose import decompose  # noqa: E402
from core.errors import ParameterError  # noqa: E402
from core.fabrication.fabricate import WIDEN, WIDEN_GAP, FabricateParams, fabricate, label_numbers  # noqa: E402
from core.mesh.models import default_model  # noqa: E402
from core.fabrication.packing_check import check_packing  # noqa: E402
from core.geometry.solids import check_solid  # noqa: E402
from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate  # noqa: E402


@pytest.fixture(scope="module")
def dec():
    v, f = default_model()
    tess = tessellate(MeshContext(v, f), TessellationOptions(cells=16, placement="voxel"), backend=backend("numpy"))
    return decompose(tess, None, backend("numpy"))


@pytest.fixture(scope="module")
def fab(dec):
    return fabricate(dec, FabricateParams(build_volume=(200.0, 200.0, 120.0), connector="bolt:M3", spacing=3.0))


def test_every_part_is_a_closed_solid(fab):
    import trimesh as tm

    from core.geometry.solids import reads_closed_as_stl

    assert len(fab.parts) > len(fab.decomposition.shells)
    for p in fab.parts:
        check = check_solid(p.vertices, p.faces)
        assert check.ok and check.volume > 0, p.name
        assert reads_closed_as_stl(p.vertices, p.faces), p.name       # as its STL reads back
        read = tm.Trimesh(p.vertices.astype(np.float32), p.faces)
        assert read.is_watertight and read.is_winding_consistent, p.name


def test_every_cut_has_its_connector_or_a_reason(fab):
    enabled = [c for c in fab.cuts if c.plane.enabled]
    assert enabled
    assert all(c.connector for c in fab.cuts)
    joined = [c for c in enabled if c.connector == "joined"]
    assert joined, [c.connector for c in enabled][:5]
    for c in joined:
        assert c.parts and c.parts[0] != c.parts[1]
    first = fab.cut_half_width   # every enabled cut says which slab it took: the first or a wider one
    assert all(c.slab in ((first, CUT_GAP), (WIDEN * first, CUT_GAP + WIDEN_GAP)) for c in enabled)


def test_a_cut_on_a_loop_of_whole_arms_says_so():
    """A cut that leaves its arm joined is a loop (its junctions joined through other whole arms:
    no cut there can part them) or a cut that failed; the report tells which."""
    from types import SimpleNamespace

    from core.fabrication.fabricate import _loop_around

    arms = [SimpleNamespace(ends=e) for e in [(0, 1), (1, 2), (2, 0), (2, 3), (3, 3), (3, -1)]]
    separated = np.zeros(len(arms), dtype=bool)
    assert _loop_around(arms, separated, 0) == 2          # 0-1, closed by 1-2 and 2-0
    assert _loop_around(arms, separated, 3) is None       # 2-3 is the only way between them
    assert _loop_around(arms, separated, 4) == 0          # back to its own junction
    assert _loop_around(arms, separated, 5) is None       # an open end
    separated[1] = True
    assert _loop_around(arms, separated, 0) is None       # the loop is parted at 1-2


def test_labels_are_unique_and_neighbours_match(fab):
    assert len(set(fab.labels)) == len(fab.labels)
    shells = [lab for lab, k in zip(fab.labels, fab.kinds) if k == "shell"]
    assert sorted(int(s) for s in shells) == list(range(1, len(shells) + 1))
    index = {lab: i for i, lab in enumerate(fab.labels)}
    for i, near in enumerate(fab.neighbours):
        for lab in near:
            assert fab.labels[i] in fab.neighbours[index[lab]], (fab.labels[i], lab)
    for lab, kind in zip(fab.labels, fab.kinds):
        if kind == "junction":
            numbers = label_numbers(lab)
            assert numbers == sorted(numbers) and (len(numbers) >= 2 or lab.startswith("J"))


def test_every_label_is_debossed(fab):
    # shells take theirs on their underside, junctions along an arm, on up to three lines
    assert not fab.label_notes, fab.label_notes


def test_spectral_order_beats_a_random_one(fab):
    w = fab.order_comparison
    assert w["spectral"] < w["random"], w


def test_builds_hold_every_part_without_overlaps(fab):
    check = check_packing(fab.parts, fab.packing, 3.0)
    assert check.ok, check
    assert check.min_gap >= 3.0 - 0.01 and check.max_overlap < 1e-3
    assert sorted(i for b in fab.packing.builds for i, _ in b.placements) == list(range(len(fab.parts)))


def test_fit_cuts_make_parts_that_fit_a_small_printer(dec):
    small = (90.0, 90.0, 90.0)
    fab = fabricate(dec, FabricateParams(build_volume=small, cuts="fit", connector="none", labels=False))
    assert sum(c.plane.enabled for c in fab.cuts) < len(fab.cuts), "fit cuts fewer arms than all"
    check = check_packing(fab.parts, fab.packing, 3.0)
    assert check.ok and check.max_outside <= 1e-3, check
    every = fabricate(dec, FabricateParams(build_volume=small, cuts="all", connector="none", labels=False))
    assert len(fab.parts) < len(every.parts)


def test_cuts_moved_and_switched_off_by_hand(dec, fab):
    cut = [c for c in fab.cuts if c.plane.enabled]
    moved, off = cut[0].plane, cut[1].plane
    adjust = ({"cells": list(moved.cells), "offset": 2.0, "tilt": 10.0}, {"cells": list(off.cells), "enabled": False})
    again = fabricate(dec, FabricateParams(build_volume=(200.0, 200.0, 120.0), connector="none", labels=False,
                                           adjust=adjust))
    by_cells = {tuple(c.plane.cells): c for c in again.cuts}
    m = by_cells[tuple(moved.cells)].plane
    shift = np.asarray(m.origin) - np.asarray(moved.origin)
    assert 1.0 < np.linalg.norm(shift) < 3.0, "the cut moved about 2 mm along its arm"
    assert abs(float(np.dot(m.normal, moved.normal))) < np.cos(np.radians(5)), "and turned"
    assert not by_cells[tuple(off.cells)].plane.enabled
    assert "by hand" in by_cells[tuple(off.cells)].connector
    with pytest.raises(ParameterError, match="cells"):
        FabricateParams(adjust=({"offset": 1.0},))


def test_bad_parameters_are_refused():
    for bad in ({"build_volume": (0, 10, 10)}, {"spacing": -1}, {"connector": "glue"}, {"connector": "bolt:M7"},
                {"label_height": 1.0}):
        with pytest.raises(ParameterError):
            FabricateParams(**bad)


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fabricate")
    code, stdout, stderr = run_cli(["-q", "fabricate", "default", "--cells", "12", "--placement", "voxel",
                                    "--backend", "numpy", "--build-volume", "200", "200", "150",
                                    "--connector", "pin", "-o", str(out), "--json"])
    assert code == 0, stderr
    return out, json.loads(stdout)


def test_cli_writes_parts_builds_lists_and_assembly(cli_run):
    out, report = cli_run
    rows = list(csv.DictReader((out / "parts.csv").open()))
    assert len(rows) == report["parts"] == len(list((out / "parts").glob("*.stl")))
    for r in rows:
        mesh = trimesh.load(out / r["file"], force="mesh")
        assert mesh.is_watertight, r["label"]
    scene = trimesh.load(out / "builds" / "build_1.3mf")
    assert len(scene.geometry) == report["builds"][0]["parts"]
    assembly = (out / "assembly.md").read_text()
    for r in rows:
        assert f"| {r['label']} |" in assembly
    assert json.loads((out / "report.json").read_text())["parts"] == report["parts"]


def test_cli_reads_back_its_cuts_file_with_a_cut_switched_off(cli_run, tmp_path):
    out, report = cli_run
    data = json.loads((out / "cuts.json").read_text())
    enabled = [c for c in data["cuts"] if c["enabled"]]
    enabled[0]["enabled"] = False
    cuts = tmp_path / "cuts.json"
    cuts.write_text(json.dumps(data))
    assert len(read_cuts(cuts)) == len(data["cuts"])
    code, stdout, stderr = run_cli(["-q", "fabricate", "default", "--cells", "12", "--placement", "voxel",
                                    "--backend", "numpy", "--build-volume", "200", "200", "150", "--connector", "none",
                                    "--no-labels", "--cuts", str(cuts), "-o", str(tmp_path / "again"), "--json"])
    assert code == 0, stderr
    again = json.loads(stdout)
    assert sum(c["enabled"] for c in again["cuts"]) == sum(c["enabled"] for c in report["cuts"]) - 1


def test_cli_refuses_bad_input_before_work(tmp_path):
    for argv, word in ((["--connector", "glue"], "connector"), (["--build-volume", "0", "1", "1"], "build-volume"),
                       (["--cuts", str(tmp_path / "missing.json")], "cuts"), (["--label-height", "2"], "label height")):
        code, _, stderr = run_cli(["-q", "fabricate", "default", "--cells", "8", "-o", str(tmp_path / "x"), *argv])
        assert code == 2 and word in stderr, stderr


def test_a_cut_too_narrow_for_its_arm_is_widened_on_that_piece_only():
    """A bar 24 mm wide and a slab 8 mm to each side of the cut leave it joined; the second try,
    1.5x wider on the joined piece only, splits it into two closed pieces (no slivers where the
    two slabs meet), and a piece the first slab did not touch is kept as it was."""
    import trimesh as tm

    from core.fabrication.cuts import CutPlane, split_skeleton
    from core.fabrication.fabricate import WIDEN, _joined_across, _sides, _widen_cuts
    from core.decomposition.parts import DecomposeParams
    from core.geometry.part import Part

    def bar(x0: float) -> Part:
        box = tm.creation.box(extents=[24.0, 3.0, 40.0])
        box.apply_translation([x0, -1.5, 0.0])
        return Part("skeleton", np.asarray(box.vertices, float), np.asarray(box.faces), -1, float(box.volume))

    plane = CutPlane(arm=0, cells=(0, 1), origin=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0))
    dp = DecomposeParams()
    pieces = split_skeleton([bar(0.0), bar(100.0)], [plane], half_width=8.0, depth=3.0)
    mans = [p.manifold() for p in pieces]
    sides = [_sides(mans, plane, dp)]
    assert len(pieces) == 2 and _joined_across([plane], sides).all()
    joined = sides[0][0]
    untouched = pieces[1 - joined]
    pieces, mans = _widen_cuts(pieces, mans, [joined], [plane], WIDEN * 8.0, 3.0)
    assert len(pieces) == 3 and not _joined_across([plane], [_sides(mans, plane, dp)]).any()
    for p in pieces:
        assert check_solid(p.vertices, p.faces).ok, p.name
        mesh = tm.Trimesh(p.vertices.astype(np.float32), p.faces)   # as an STL reader sees it
        assert mesh.is_watertight and mesh.is_winding_consistent, p.name
    assert any(np.array_equal(p.vertices, untouched.vertices) for p in pieces)
    assert sum(p.volume for p in pieces) == pytest.approx(2 * 24 * 3 * 40 - 24 * 3 * 0.14, rel=1e-3)


@pytest.fixture(scope="module")
def mould_fab(dec):
    from core.decomposition.parts import DecomposeParams

    mould = decompose(dec.tessellation, DecomposeParams(mould=True), backend("numpy"))
    return fabricate(mould, FabricateParams(build_volume=(200.0, 200.0, 120.0), connector="snap", spacing=3.0))


def test_the_mould_variants_shells_are_held_by_snaps_in_pockets(fab, mould_fab):
    """Without steps, snaps on the shells' sides catch in pockets of the skeleton's wall: each nub
    reaches into where the wall was (so pulling the shell out meets it), is clear of the
    skeleton as built (its pocket took the wall there), and its beam is cut free of the shell."""
    from core.geometry.pa12 import MIN_WALL
    from core.output.fabfiles import MIN_SNAPS, fabrication_report
    from core.geometry.part import stl_manifold
    from core.decomposition.shell_snaps import snap_solids

    assert fabrication_report(fab)["shell_snaps"] is None and fabrication_report(fab)["warnings"] == []  # steps
    dec = mould_fab.decomposition
    report = fabrication_report(mould_fab)["shell_snaps"]
    dims = report["dimensions_mm"]
    assert dims["strain"] <= dims["permissible_strain"]
    assert dims["pocket"][0] >= MIN_WALL and dims["needed_depth"] <= dec.params.depth   # wall above and below
    snaps = mould_fab.shell_snaps
    per_cell = np.bincount([s.cell for s in snaps], minlength=len(dec.shells))
    assert report["built"] == len(snaps) and np.mean(per_cell >= MIN_SNAPS) >= 0.75, per_cell
    short = {lab for p, lab in zip(mould_fab.parts, mould_fab.labels) if p.cell >= 0 and per_cell[p.cell] < 3}
    assert set(report["short"]) == short
    loose = [lab for p, lab in zip(mould_fab.parts, mould_fab.labels) if p.cell >= 0 and per_cell[p.cell] < MIN_SNAPS]
    assert bool(loose) == bool(fabrication_report(mould_fab)["warnings"])
    def placed(mesh, frame):
        return stl_manifold(mesh.vertices @ frame[:3, :3].T + frame[:3, 3], mesh.faces)

    skeleton = dec.skeleton[0].manifold()
    pieces = [p.manifold() for p, k in zip(mould_fab.parts, mould_fab.kinds) if k == "junction"]
    shell_of = {p.cell: p.manifold() for p in mould_fab.parts if p.cell >= 0}
    for snap in snaps:
        solids = snap_solids(dec.params.shell, snap.gap, dec.params.clearance)
        nub, slot = placed(solids.add_shell, snap.frame), placed(solids.cut_shell, snap.frame)
        assert (nub ^ skeleton).volume() > 0.5, snap.cell               # the catch: into the wall as decomposed
        assert all((nub ^ p).volume() < 1e-3 for p in pieces), snap.cell  # clear of the pockets' walls
        assert (nub ^ shell_of[snap.cell]).volume() == pytest.approx(nub.volume(), rel=1e-3)   # part of its shell
        assert (slot ^ shell_of[snap.cell]).volume() < 1e-3                # the beam is free
    for p in mould_fab.parts:
        assert check_solid(p.vertices, p.faces).ok and trimesh.Trimesh(p.vertices.astype(np.float32),
                                                                      p.faces).is_watertight, p.name
    assert [e["shell"] for e in report["snaps"]] == [
        lab for s in snaps for p, lab in zip(mould_fab.parts, mould_fab.labels) if p.cell == s.cell]


def test_shell_snap_breps_are_the_solids_built(mould_fab, tmp_path):
    """What FreeCAD shows of a shell snap (BREP text) is the solid joined to the parts."""
    import cadquery as cq

    from core.decomposition.shell_snaps import snap_breps, snap_solids

    dec, snap = mould_fab.decomposition, mould_fab.shell_snaps[0]
    args = (dec.params.shell, snap.gap, dec.params.clearance)
    meshes = snap_solids(*args)
    for name, text in snap_breps(*args, snap.frame).items():
        (tmp_path / f"{name}.brep").write_text(text)
        shape = cq.importers.importBrep(str(tmp_path / f"{name}.brep")).val()
        mesh = {"nub": meshes.add_shell, "slot": meshes.cut_shell, "pocket": meshes.cut_skeleton}[name]
        placed = trimesh.Trimesh(mesh.vertices @ snap.frame[:3, :3].T + snap.frame[:3, 3], mesh.faces)
        assert shape.Volume() == pytest.approx(placed.volume, rel=1e-3), name
        assert np.allclose(shape.Center().toTuple(), placed.center_mass, atol=1e-3), name


def test_parts_touching_themselves_are_parted_for_their_stl():
    """Two cubes that a union leaves touching along an edge (distinct vertices at one point, as
    the connectors' booleans sometimes leave a part): an STL of it would fuse them into a
    non-manifold edge. Fabrication moves those vertices a micrometre apart: its
    float32 vertices are distinct, it reads back as a closed solid, its volume is kept."""
    import manifold3d as m3d
    import trimesh as tm

    from core.geometry.part import Part, stl_safe
    from core.geometry.solids import float32_coincident, reads_closed_as_stl

    man = m3d.Manifold.cube([10.0, 10.0, 10.0]) + m3d.Manifold.cube([10.0, 10.0, 10.0]).translate([10.0, 10.0, 0.0])
    mesh = man.to_mesh64()
    part = Part("junction_1-2", np.array(mesh.vert_properties[:, :3], dtype=np.float64),
                np.array(mesh.tri_verts, dtype=np.int64), -1, float(man.volume()))
    assert float32_coincident(part.vertices).sum() == 4                                   # the edge's two ends, twice
    assert not tm.Trimesh(part.vertices.astype(np.float32), part.faces).is_watertight    # as an STL reader sees it
    assert not reads_closed_as_stl(part.vertices, part.faces)
    safe = stl_safe(part)
    assert not float32_coincident(safe.vertices).any() and reads_closed_as_stl(safe.vertices, safe.faces)
    read = tm.Trimesh(safe.vertices.astype(np.float32), safe.faces)
    assert read.is_watertight and read.is_winding_consistent
    assert check_solid(safe.vertices, safe.faces).ok and abs(read.volume - 2000.0) < 1e-4 * 2000.0
    assert np.abs(safe.vertices - part.vertices).max() <= 1e-3 + 1e-12
    assert stl_safe(safe) is safe                                                        # nothing left to part
