"""The Decomposition and Fabrication features in FreeCAD: build, recompute the chain, save, reopen.

As in ``test_freecad_tessellation.py``, FreeCAD runs only in subprocesses with ``HOME`` in a
temporary folder:

- the build step (this venv's Python with ``import_freecad()``) grows 12 cells on the built-in
  vase, decomposes and fabricates them, checks what the features made (closed part meshes, valid
  cut and connector solids, connectors seated in their parts, builds inside their volumes),
  changes the decomposition's ``Shell`` (the chain recomputes, the volumes change), checks that
  touching the tessellation reaches both features without rerunning the engine, and saves;
- the reopen step runs in ``freecadcmd`` (the addon linked into its Mod folder, ``TESSERA_VENV``
  set): identical part volumes without any engine run, an export that computes the fabrication
  again and matches the document, and a failing parameter that gives exactly one line in the
  Report view and leaves the parts alone.

Each subprocess writes a JSON result; the assertions are made here.
"""

from __future__ import annotations

import ast
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from test_freecad_addon import ROOT, _isolated_env, _run, _skip_unless, _tessera_errors
from test_freecad_tessellation import GUI_EPILOGUE, GUI_PRELUDE, VENV, _env, _linked_home, _result

from freecad_workbench.freecad_import import find_freecad_lib

BUILD_VOLUME = (120.0, 120.0, 60.0)  # small enough for more than one build

COMMON = r"""
import json, sys, traceback
import numpy as np

def mesh_state(obj):
    m = obj.Mesh
    return {"name": obj.PartName, "label": obj.Label, "type": obj.TypeId,
            "solid": bool(m.isSolid()), "nonmanifold": bool(m.hasNonManifolds()),
            "facets": m.CountFacets, "volume": m.Volume, "part_volume": obj.PartVolume}

def children(group):
    return {getattr(c, "TesseraKey", c.Name): c for c in group.Group}

def dec_state(dec):
    return {"status": dec.Status, "runs": dec.Runs, "shells": dec.ShellCount,
            "skeletons": dec.SkeletonCount, "total": float(dec.TotalVolume),
            "shell_volume": float(dec.ShellVolume), "skeleton_volume": float(dec.SkeletonVolume),
            "skin": float(dec.SolidSkinVolume), "report": json.loads(dec.Report or "{}"),
            "parts": [mesh_state(c) for c in dec.Group if c.TypeId == "Mesh::Feature"],
            "profile": profile_state(dec), "state": list(dec.State)}

def profile_state(dec):
    groups = [c for c in dec.Group if getattr(c, "TesseraKey", "") == "inlay_profile"]
    return {c.Label: {"valid": c.Shape.isValid(), "volume": c.Shape.Volume,
                      "z": [c.Shape.BoundBox.ZMin, c.Shape.BoundBox.ZMax]}
            for g in groups for c in g.Group}

def fab_state(fab, shapes=True):
    groups = children(fab)
    out = {"status": fab.Status, "runs": fab.Runs, "parts_count": fab.PartCount,
           "shells": fab.ShellCount, "junctions": fab.JunctionCount, "builds": fab.BuildCount,
           "cut_count": fab.CutCount, "joined": fab.ConnectorsJoined, "density": fab.Density,
           "report": json.loads(fab.Report or "{}"), "groups": sorted(groups),
           "parts": [mesh_state(c) for c in groups["parts"].Group], "state": list(fab.State)}
    if shapes:
        out["cuts"] = [{"valid": c.Shape.isValid(), "volume": c.Shape.Volume,
                        "type": c.Shape.ShapeType, "outcome": c.Outcome}
                       for c in groups["cuts"].Group]
        out["connectors"] = [{"valid": c.Shape.isValid(), "volume": c.Shape.Volume,
                              "solid": c.Solid, "cut": c.CutIndex, "parts": c.Parts,
                              "visible": c.Visibility} for c in groups["connectors"].Group]
    return out
"""

BUILD_SCRIPT = COMMON + r"""
ROOT, FCSTD, RESULT = sys.argv[1:4]
BUILD_VOLUME = tuple(json.loads(sys.argv[4]))
sys.path.insert(0, ROOT)
out = {}
try:
    from freecad_workbench.freecad_import import import_freecad
    App = import_freecad()
    import Mesh, Part
    import manifold3d as m3d
    from core.errors import ParameterError
    from core.mesh.models import default_model
    from freecad_workbench import api
    from freecad_workbench.features.fabrication import placed_mesh
    from freecad_workbench.features.meshconv import freecad_mesh

    def manifold(points, facets):
        return m3d.Manifold(m3d.Mesh(
            vert_properties=np.array([(p.x, p.y, p.z) for p in points], dtype=np.float32),
            tri_verts=np.array(facets, dtype=np.uint32)))

    doc = App.newDocument("Fab")
    tess = api.make_tessellation(doc, freecad_mesh(*default_model()), cells=12, backend="numpy")
    n_objects = len(doc.Objects)
    try:
        api.make_decomposition(tess, border=-1.0)
    except ParameterError as exc:
        out["bad_border"] = str(exc)
    try:
        api.make_decomposition(doc.Objects[0])
    except ParameterError as exc:
        out["not_a_tessellation"] = str(exc)
    dec = api.make_decomposition(tess)
    try:
        api.make_fabrication(dec, connector="glue")
    except ParameterError as exc:
        out["bad_connector"] = str(exc)
    out["objects_added_by_bad_calls"] = len(doc.Objects) - n_objects - 1
    fab = api.make_fabrication(dec, build_volume=BUILD_VOLUME, cuts="all", connector="bolt:M3",
                               spacing=3.0, labels=True)
    out["first_recompute"] = doc.recompute()
    out["tess_status"] = tess.Status
    out["dec"] = dec_state(dec)
    out["fab"] = fab_state(fab)
    out["touched_after"] = [o.Name for o in doc.Objects if "Touched" in o.State]
    out["second_recompute"] = doc.recompute()

    # every connector's own solids sit in its parts: (add - cut) inside, the holes outside
    groups = children(fab)
    parts = {c.PartName: c for c in groups["parts"].Group}
    by_cut = {}
    for c in groups["connectors"].Group:
        by_cut.setdefault(c.CutIndex, {})[c.Solid] = c
    seats = []
    for index, solids in sorted(by_cut.items())[:2]:
        name_a, name_b = solids["add_a"].Parts.split()
        for side, name in (("a", name_a), ("b", name_b)):
            part = manifold(*parts[name].Mesh.Topology)
            add = manifold(*solids["add_" + side].Shape.tessellate(0.01))
            hole = manifold(*solids["cut_" + side].Shape.tessellate(0.01))
            keep = add - hole
            seats.append({"cut": index, "side": side,
                          "inside": (keep ^ part).volume() / keep.volume(),
                          "hole_overlap": (hole ^ part).volume()})
    out["seats"] = seats

    # placed copies: every part once, inside its build volume (shifted along x)
    bx, by, bz = BUILD_VOLUME
    builds = []
    for build in groups["builds"].Group:
        placed = {c.PartName: placed_mesh(c) for c in build.Group}
        pts = np.vstack([np.array([(p.x, p.y, p.z) for p in m.Topology[0]]) for m in placed.values()])
        builds.append({"label": build.Label, "copies": sorted(placed),
                       "types": sorted({c.TypeId for c in build.Group}),
                       "linked_to_parts": all(c.LinkedObject in groups["parts"].Group for c in build.Group),
                       "lo": pts.min(axis=0).tolist(), "hi": pts.max(axis=0).tolist(),
                       "linked_names": {c.PartName: c.LinkedObject.PartName for c in build.Group},
                       "rigid": all(abs(c.LinkPlacement.toMatrix().submatrix(3).determinant() - 1) < 1e-6
                                    for c in build.Group)})
    out["builds"] = builds

    # the tessellation touched: the chain recomputes, nothing changed, so no engine run
    tess.touch()
    out["touch_recompute"] = doc.recompute()
    out["runs_after_touch"] = [tess.GrowthRuns, dec.Runs, fab.Runs]

    # an upstream parameter: decomposition and fabrication run again, the volumes change
    dec.Shell = 1.2
    out["dec_touched_by_shell"] = "Touched" in dec.State
    out["shell_recompute"] = doc.recompute()
    out["dec2"] = dec_state(dec)
    out["fab2"] = fab_state(fab, shapes=False)
    out["growth_runs"] = tess.GrowthRuns
    out["second_recompute2"] = doc.recompute()

    # a cut moved and one switched off by hand (the property editor's CutAdjustments)
    enabled = [c for c in json.loads(fab.Report)["cuts"] if c["enabled"]]
    out["cut_before"] = enabled[0]
    api.adjust_cut(fab, enabled[0]["cells"], offset=2.0)
    api.adjust_cut(fab, enabled[1]["cells"], enabled=False)
    out["adjustments"] = list(fab.CutAdjustments)
    after = {tuple(c["cells"]): c for c in json.loads(fab.Report)["cuts"]}
    out["cut_moved"] = after[tuple(enabled[0]["cells"])]
    out["cut_off"] = after[tuple(enabled[1]["cells"])]
    out["fab3_status"] = fab.Status
    try:
        fab.CutAdjustments = ["3-x 1"]
        doc.recompute()
        out["bad_adjustment_status"] = fab.Status
    finally:
        fab.CutAdjustments = out["adjustments"]
        doc.recompute()
    out["fab3"] = fab_state(fab, shapes=False)
    doc.saveAs(FCSTD)

    # without steps: each shell snap's solids among the connectors, its nub part of its shell
    dec.Mould = True
    out["mould_recompute"] = doc.recompute()
    out["mould_status"] = fab.Status
    groups = children(fab)
    parts = {c.PartName: c for c in groups["parts"].Group}
    nubs = [c for c in groups["connectors"].Group if "Shell" in c.PropertiesList and c.Solid == "nub"]
    out["mould_snaps"] = {"nubs": len(nubs), "built": json.loads(fab.Report)["shell_snaps"]["built"],
                          "hidden": sorted({c.Solid for c in groups["connectors"].Group
                                            if "Shell" in c.PropertiesList and not c.Visibility}),
                          "inside": [(manifold(*c.Shape.tessellate(0.01)) ^ manifold(*parts[c.Shell].Mesh.Topology))
                                     .volume() / manifold(*c.Shape.tessellate(0.01)).volume() for c in nubs[:3]]}
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""

REOPEN_SCRIPT = COMMON + r"""
import os
FCSTD, RESULT, EXPORT = (os.environ[k] for k in
                         ("TESSERA_TEST_FCSTD", "TESSERA_TEST_RESULT", "TESSERA_TEST_EXPORT"))
out = {}
try:
    import FreeCAD as App
    doc = App.openDocument(FCSTD)
    dec, fab = doc.getObject("Decomposition"), doc.getObject("Fabrication")
    out["proxies"] = [type(o.Proxy).__module__ + "." + type(o.Proxy).__name__ for o in (dec, fab)]
    out["dec"] = dec_state(dec)
    out["fab"] = fab_state(fab)
    out["recompute"] = doc.recompute()
    out["runs_after_recompute"] = [dec.Runs, fab.Runs]

    from freecad_workbench import api
    report = api.export_fabrication(fab, EXPORT)
    out["export"] = {"parts": report["parts"], "shells": report["shells"],
                     "junctions": report["junctions"], "builds": len(report["builds"])}
    rows = json.load(open(os.path.join(EXPORT, "parts.json")))
    out["export_volumes"] = {r["name"]: r["volume_mm3"] for r in rows}
    out["export_files"] = sorted(os.listdir(EXPORT))
    out["export_stls"] = len(os.listdir(os.path.join(EXPORT, "parts")))
    out["runs_after_export"] = [dec.Runs, fab.Runs]
    out["fab_after_export"] = fab_state(fab, shapes=False)

    print("TESSERA-ERROR-CHECK-BEGIN", flush=True)
    dec.Clearance = 2.0
    doc.recompute()
    print("TESSERA-ERROR-CHECK-END", flush=True)
    out["error_dec"] = dec_state(dec)
    out["error_fab_status"] = fab.Status
    dec.Clearance = 0.4
    doc.recompute()
    out["back"] = {"dec_status": dec.Status, "fab_status": fab.Status,
                   "runs": [dec.Runs, fab.Runs]}
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The build step's results and its saved document."""
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed (Debian: apt-get install "
                    "freecad-python3), or set FREECAD_LIB")
    for module in ("manifold3d", "cadquery", "pyamg"):
        pytest.importorskip(module, reason=f"fabrication needs {module}")
    work = tmp_path_factory.mktemp("fc_fab")
    (work / "home").mkdir()
    script = work / "build.py"
    script.write_text(BUILD_SCRIPT)
    fcstd, result = work / "fab.FCStd", work / "build.json"
    run = _run([sys.executable, str(script), str(ROOT), str(fcstd), str(result),
                json.dumps(BUILD_VOLUME)], _env(work / "home"), work, timeout=400)
    data = _result(result, run)
    assert run.returncode == 0, run.stdout
    return data, fcstd


def _check_parts(parts: list, what: str) -> None:
    assert parts, f"{what}: no parts"
    for p in parts:
        assert p["type"] == "Mesh::Feature"
        assert p["solid"] and not p["nonmanifold"], f"{what}: {p['name']} is not a closed solid"
        assert p["volume"] > 0
        assert abs(p["volume"] - p["part_volume"]) <= 1e-3 * p["part_volume"] + 1e-3, \
            f"{what}: {p['name']}: mesh volume {p['volume']} != engine volume {p['part_volume']}"
    assert len({p["name"] for p in parts}) == len(parts)


def test_static_commands_and_choices():
    from core.fabrication.fabricate import FabricateParams
    from core.decomposition.parts import DecomposeParams

    tree = ast.parse((ROOT / "freecad_workbench" / "gui" / "commands.py").read_text())
    values = {t.id: node.value for node in tree.body if isinstance(node, (ast.Assign, ast.AnnAssign))
              for t in ([node.target] if isinstance(node, ast.AnnAssign) else node.targets)
              if isinstance(t, ast.Name)}
    commands = {k.value for k in values["COMMANDS"].keys}
    toolbar = ast.literal_eval(values["TOOLBAR"])
    for name in ("Tessera_Decompose", "Tessera_Fabricate", "Tessera_MoveCut", "Tessera_ExportParts"):
        assert name in commands and name in toolbar and name in ast.literal_eval(values["MENU"])
    # the features' defaults are the engine's
    feat = (ROOT / "freecad_workbench" / "features" / "decomposition.py").read_text()
    d = DecomposeParams()
    for prop, value in (("Border", d.border), ("Shell", d.shell), ("Rise", d.rise),
                        ("Inlay", d.inlay), ("Clearance", d.clearance), ("Steps", d.steps)):
        assert f'"{prop}", GROUP' in feat and f"{value}" in feat
    f = FabricateParams()
    fab = (ROOT / "freecad_workbench" / "features" / "fabrication.py").read_text()
    assert "FreeCAD.Vector({}, {}, {})".format(*f.build_volume) in fab
    assert f"{f.spacing}" in fab and f'"{f.connector}")' in fab


def test_decompose_and_fabricate_headless(built):
    data, _ = built
    assert data["bad_border"].startswith("border must be > 0 mm"), data["bad_border"]
    assert "not a Tessera tessellation" in data["not_a_tessellation"]
    assert "glue" in data["bad_connector"]
    assert data["objects_added_by_bad_calls"] == 0, "a refused make_* call left an object"

    assert data["first_recompute"] >= 3 and data["tess_status"].startswith("ok: 12 cells")
    dec, fab = data["dec"], data["fab"]
    assert dec["status"].startswith("ok: 12 shells"), dec["status"]
    assert dec["runs"] == 1 and fab["runs"] == 1
    _check_parts(dec["parts"], "decomposition")
    # the inlay-step profile: cadquery solids; the section's area x 10 mm, as the parameters make it
    profile = dec["profile"]
    assert set(profile) == {"profile_skeleton", "profile_shell_left", "profile_shell_right"}, profile
    assert all(p["valid"] for p in profile.values())
    h, t, c, r, i = 2.0, 1.0, 0.4, 1.0, 1.5  # the defaults: border 4, shell 1, clearance 0.4, rise 1, inlay 1.5
    assert profile["profile_skeleton"]["volume"] == pytest.approx(10 * 2 * (h * (t + c) + (h + i) * r + (h + 2 * i) * r))
    z0, z1 = profile["profile_skeleton"]["z"]
    assert z1 - z0 == pytest.approx(t + c + 2 * r) and profile["profile_shell_left"]["z"][1] == pytest.approx(z1)
    assert len(dec["parts"]) == dec["shells"] + dec["skeletons"] == 12 + dec["skeletons"]
    assert sorted(p["name"] for p in dec["parts"] if p["name"].startswith("shell_")) == \
        [f"shell_{k:03d}" for k in range(12)]
    volumes = dec["report"]["volumes_mm3"]
    assert dec["total"] == pytest.approx(volumes["total"]) and dec["total"] > 0
    assert dec["total"] == pytest.approx(dec["shell_volume"] + dec["skeleton_volume"])
    assert dec["shell_volume"] == pytest.approx(sum(p["part_volume"] for p in dec["parts"]
                                                    if p["name"].startswith("shell_")))
    assert dec["skin"] == pytest.approx(volumes["solid_skin"]) and dec["skin"] > 0

    assert fab["status"].startswith("ok: "), fab["status"]
    assert fab["groups"] == ["builds", "connectors", "cuts", "parts"]
    _check_parts(fab["parts"], "fabrication")
    assert fab["shells"] == dec["shells"] == 12 and fab["junctions"] >= 1
    assert len(fab["parts"]) == fab["parts_count"] == fab["shells"] + fab["junctions"]
    assert fab["report"]["parts"] == fab["parts_count"]
    labels = {p["name"] for p in fab["parts"]}
    assert labels == {p["label"] for p in fab["parts"]}, "part objects are labelled by name"
    assert {f"shell_{k}" for k in range(1, 13)} <= labels

    assert len(fab["cuts"]) == fab["cut_count"] > 0
    for cut in fab["cuts"]:
        assert cut["valid"] and cut["volume"] > 0 and cut["type"] == "Solid", cut
    assert fab["joined"] >= 1, [c["outcome"] for c in fab["cuts"]]
    solids = {"add_a", "cut_a", "add_b", "cut_b", "hardware:bolt", "hardware:nut"}
    assert len(fab["connectors"]) == fab["joined"] * len(solids)
    for c in fab["connectors"]:
        assert c["valid"] and c["volume"] > 0, c
        assert c["solid"] in solids and c["visible"] == (not c["solid"].startswith("cut_"))
    for seat in data["seats"]:  # the connector solids where the engine joined them
        assert seat["inside"] > 0.995 and seat["hole_overlap"] < 0.5, seat

    assert fab["builds"] == len(data["builds"]) >= 2 and 0 < fab["density"] < 1
    copies = sorted(n for b in data["builds"] for n in b["copies"])
    assert copies == sorted(labels), "every part is packed exactly once"
    bx, by, bz = BUILD_VOLUME
    spans = []
    for b in data["builds"]:
        lo, hi = b["lo"], b["hi"]
        spans.append((lo[0], hi[0]))
        assert hi[0] - lo[0] <= bx + 0.01 and -0.01 <= lo[1] and hi[1] <= by + 0.01
        assert -0.01 <= lo[2] and hi[2] <= bz + 0.01, b
        assert b["types"] == ["App::Link"] and b["linked_to_parts"], "copies link to the parts"
        assert all(k == v for k, v in b["linked_names"].items()) and b["rigid"], \
            "each copy is its part, moved rigidly"
    assert all(a[1] < b[0] for a, b in zip(spans, spans[1:])), f"builds side by side: {spans}"

    assert not data["touched_after"], data["touched_after"]
    assert data["second_recompute"] == 0, "a recompute with nothing changed must do nothing"


def test_upstream_changes_recompute_the_chain(built):
    data, _ = built
    # touching the tessellation reaches both features, which see that nothing changed
    assert data["touch_recompute"] >= 3
    assert data["runs_after_touch"] == [1, 1, 1]
    assert data["dec_touched_by_shell"]
    assert data["shell_recompute"] >= 2
    dec, dec2, fab2 = data["dec"], data["dec2"], data["fab2"]
    assert dec2["runs"] == 2 and fab2["runs"] == 2 and data["growth_runs"] == 1
    assert dec2["status"].startswith("ok: 12 shells"), dec2["status"]
    assert fab2["status"].startswith("ok: "), fab2["status"]
    assert dec2["report"]["parameters"]["shell"] == pytest.approx(1.2)
    assert dec2["shell_volume"] > 1.1 * dec["shell_volume"]
    assert dec2["skin"] > 1.1 * dec["skin"]
    _check_parts(dec2["parts"], "decomposition after Shell = 1.2")
    z0, z1 = dec2["profile"]["profile_skeleton"]["z"]
    assert z1 - z0 == pytest.approx(1.2 + 0.4 + 2 * 1.0), "the inlay profile follows Shell"
    _check_parts(fab2["parts"], "fabrication after Shell = 1.2")
    old = {p["name"]: p["volume"] for p in data["fab"]["parts"]}
    new = {p["name"]: p["volume"] for p in fab2["parts"]}
    assert new["shell_1"] != pytest.approx(old["shell_1"], rel=1e-3)
    assert len(fab2["parts"]) == fab2["parts_count"] == fab2["shells"] + fab2["junctions"]
    assert data["second_recompute2"] == 0


def test_cuts_are_moved_and_switched_off_in_the_property_editor(built):
    data, _ = built
    assert data["fab3_status"].startswith("ok: "), data["fab3_status"]
    moved = np.asarray(data["cut_moved"]["origin"]) - np.asarray(data["cut_before"]["origin"])
    assert 1.0 < np.linalg.norm(moved) < 3.0
    assert not data["cut_off"]["enabled"] and "by hand" in data["cut_off"]["connector"]
    assert len(data["adjustments"]) == 2
    assert "CutAdjustments" in data["bad_adjustment_status"], data["bad_adjustment_status"]


def test_the_mould_variant_shows_its_shell_snaps(built):
    data, _ = built
    assert data["mould_recompute"] and data["mould_status"].startswith("ok: "), data["mould_status"]
    snaps = data["mould_snaps"]
    assert snaps["nubs"] == snaps["built"] > 0 and snaps["hidden"] == ["pocket", "slot"]
    assert all(share > 0.999 for share in snaps["inside"]), snaps["inside"]   # each nub is part of its shell


def test_reopen_in_fresh_freecadcmd_keeps_the_parts(built, tmp_path: Path):
    freecadcmd = _skip_unless("freecadcmd")
    data, fcstd = built
    home = _linked_home(tmp_path)
    script, result, export = tmp_path / "reopen.py", tmp_path / "reopen.json", tmp_path / "out"
    script.write_text(REOPEN_SCRIPT)
    env = _isolated_env(home, TESSERA_VENV=str(VENV), TESSERA_TEST_FCSTD=str(fcstd),
                        TESSERA_TEST_RESULT=str(result), TESSERA_TEST_EXPORT=str(export))
    run = _run([freecadcmd, str(script)], env, tmp_path, timeout=300)
    out = _result(result, run)
    assert run.returncode == 0, run.stdout
    assert out["proxies"] == ["freecad_workbench.features.decomposition.Decomposition",
                              "freecad_workbench.features.fabrication.Fabrication"]

    saved_dec, saved_fab = data["dec2"], data["fab3"]
    dec, fab = out["dec"], out["fab"]
    assert [(p["name"], p["volume"]) for p in dec["parts"]] == \
        [(p["name"], p["volume"]) for p in saved_dec["parts"]]
    assert [(p["name"], p["volume"]) for p in fab["parts"]] == \
        [(p["name"], p["volume"]) for p in saved_fab["parts"]]
    assert dec["total"] == saved_dec["total"] and dec["status"] == saved_dec["status"]
    assert fab["status"] == saved_fab["status"] and fab["builds"] == saved_fab["builds"]
    for item in fab["cuts"] + fab["connectors"]:
        assert item["valid"] and item["volume"] > 0
    runs = [saved_dec["runs"], saved_fab["runs"]]
    assert out["recompute"] == 0 and out["runs_after_recompute"] == runs, \
        "opening a document must not run the engine"

    # the export computes the fabrication again (no cache after reopening) and matches
    assert all(a > b for a, b in zip(out["runs_after_export"], out["runs_after_recompute"]))
    assert out["export"] == {"parts": fab["parts_count"], "shells": fab["shells"],
                             "junctions": fab["junctions"], "builds": fab["builds"]}
    for name in ("parts", "builds", "parts.csv", "parts.json", "assembly.md", "cuts.json",
                 "report.json"):
        assert name in out["export_files"], out["export_files"]
    assert out["export_stls"] == fab["parts_count"]
    stored = {p["name"]: p["part_volume"] for p in fab["parts"]}
    assert set(out["export_volumes"]) == set(stored)
    for name, volume in out["export_volumes"].items():
        assert volume == pytest.approx(stored[name], abs=2e-3), name
    assert [p["volume"] for p in out["fab_after_export"]["parts"]] == \
        [p["volume"] for p in fab["parts"]]

    # an engine error: Status, exactly one line in the Report view, the parts kept
    err = out["error_dec"]
    assert err["status"].startswith("error: Inlay 1.5 mm must exceed Clearance 2"), err["status"]
    assert [p["volume"] for p in err["parts"]] == [p["volume"] for p in dec["parts"]]
    assert out["error_fab_status"].startswith("error: Decomposition failed")
    window = run.stdout.split("TESSERA-ERROR-CHECK-BEGIN", 1)[1].split("TESSERA-ERROR-CHECK-END")[0]
    lines = [line for line in window.splitlines() if "Tessera" in line or "rror" in line]
    errors = [line for line in lines if line.startswith("Tessera: Decomposition: Inlay 1.5")]
    assert len(errors) == 1, window
    back = out["back"]  # the stored parameters again: no engine run, ok again
    assert back["runs"] == out["runs_after_export"], "the stored parameters again: no engine run"
    assert back["dec_status"].startswith("ok: 12 shells") and back["fab_status"].startswith("ok:")
    assert "Traceback" not in run.stdout, run.stdout
    assert not _tessera_errors(run.stdout), run.stdout


# --------------------------------------------------------------------------- GUI


GUI_MACRO = GUI_PRELUDE + r"""


def run():
    try:
        FreeCADGui.activateWorkbench("TesseraWorkbench")
        from core.mesh.models import default_model
        from freecad_workbench import api
        from freecad_workbench.features.meshconv import freecad_mesh

        doc = FreeCAD.newDocument("GuiFab")
        tess = api.make_tessellation(doc, freecad_mesh(*default_model()), cells=12,
                                     backend="numpy")
        doc.recompute()
        FreeCADGui.Selection.clearSelection()
        result["decompose_active_without_selection"] = active("Tessera_Decompose")
        FreeCADGui.Selection.addSelection(tess)
        result["decompose_active"] = active("Tessera_Decompose")
        result["fabricate_active_on_tessellation"] = active("Tessera_Fabricate")
        FreeCADGui.runCommand("Tessera_Decompose")
        [dec] = api.find_decompositions(doc)
        result["dec_status"] = dec.Status
        result["dec_children"] = len(dec.Group)
        result["selected"] = [o.Name for o in FreeCADGui.Selection.getSelection()]
        result["fabricate_active"] = active("Tessera_Fabricate")
        FreeCADGui.runCommand("Tessera_Fabricate")
        [fab] = api.find_fabrications(doc)
        result["fab_status"] = fab.Status
        result["fab_parts"] = fab.PartCount
        result["dec_children_visible"] = [c.ViewObject.Visibility for c in dec.Group]
        result["tess_visible"] = tess.ViewObject.Visibility
        parts = [g for g in fab.Group if g.TesseraKey == "parts"][0]
        result["part_colours"] = sorted({tuple(round(x, 2) for x in c.ViewObject.ShapeColor[:3])
                                         for c in parts.Group})
        result["undo"] = list(doc.UndoNames)
        QtGui.QFileDialog.getExistingDirectory = staticmethod(lambda *a, **k: EXPORT_DIR)
        result["export_active"] = active("Tessera_ExportParts")
        FreeCADGui.runCommand("Tessera_ExportParts")
        result["export_files"] = sorted(os.listdir(EXPORT_DIR)) if os.path.isdir(EXPORT_DIR) else []
        view = FreeCADGui.ActiveDocument.ActiveView
        view.viewIsometric()
        view.fitAll()
        FreeCADGui.updateGui()
        view.saveImage(IMAGE_PATH, 800, 600, "White")
        result["image"] = os.path.isfile(IMAGE_PATH)

        # drag a cut plane along its arm (the panel's dragger, as a mouse drag moves it)
        import numpy as np
        from freecad_workbench.gui import task_cut
        cuts_group = [g for g in fab.Group if g.TesseraKey == "cuts"][0]
        slab = [c for c in cuts_group.Group if c.Outcome == "joined"][0]
        cells, frame0 = slab.Cells, list(slab.CutFrame)
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(slab)
        result["move_active"] = active("Tessera_MoveCut")
        FreeCADGui.runCommand("Tessera_MoveCut")
        panel = task_cut.current()
        result["move_panel"] = panel is not None and panel._dragger is not None
        runs_before = fab.Runs
        panel._dragger.translation.setValue(2.0 / panel.scale, 0.0, 0.0)  # what a drag does
        FreeCADGui.updateGui()
        result["dragged"] = [panel.moved, panel.offset.value(),
                             (slab.Placement.Base - panel.original_placement.Base).Length]
        panel.accept()
        FreeCADGui.updateGui()
        result["after_move"] = {"adjustments": list(fab.CutAdjustments), "status": fab.Status,
                                "runs": fab.Runs - runs_before, "panel_closed": task_cut.current() is None}
        moved = [c for c in cuts_group.Group if c.Cells == cells]
        if moved:
            f0, f1 = np.array(frame0).reshape(4, 4), np.array(moved[0].CutFrame).reshape(4, 4)
            step = f1[:3, 3] - f0[:3, 3]   # (a curved arm turns the plane: its distance, and forward)
            result["after_move"]["shift"] = float(np.linalg.norm(step))
            result["after_move"]["forward"] = float(np.dot(step, f0[:3, 2]))
        result["undo_after_move"] = list(doc.UndoNames)

        # delete the fabrication in the tree: its generated parts go with it
        prefix = fab.Name
        before = len(doc.Objects)
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(fab)
        FreeCADGui.runCommand("Std_Delete")
        FreeCADGui.updateGui()
        result["after_delete"] = {"objects": [before, len(doc.Objects)],
                                  "fab_left": doc.getObject(prefix) is not None,
                                  "generated_left": sum(1 for o in doc.Objects if o.Name.startswith(prefix)),
                                  "decomposition_kept": doc.getObject(dec.Name) is not None}

        # cancel a long growth from FreeCAD's progress indicator: Esc, then Yes to "Abort?"
        import time
        closer.stop()  # it would answer No
        seen = {"polls": 0}

        def answer_yes():
            box = QtGui.QApplication.activeModalWidget()
            if box is None:
                seen["polls"] += 1
                if seen["polls"] < 300:
                    QtCore.QTimer.singleShot(50, answer_yes)
                return
            seen["question"] = [box.windowTitle(), box.text() if hasattr(box, "text") else ""]
            yes = box.button(QtGui.QMessageBox.Yes) if hasattr(box, "button") else None
            yes.click() if yes is not None else box.accept()

        def press_escape():
            seen["escape_at"] = time.time() - t0
            target = QtGui.QApplication.focusWidget() or FreeCADGui.getMainWindow()
            QtGui.QApplication.postEvent(target, QtGui.QKeyEvent(QtCore.QEvent.KeyPress, QtCore.Qt.Key_Escape,
                                                                 QtCore.Qt.NoModifier))
            QtCore.QTimer.singleShot(50, answer_yes)

        cells_before = tess.CellCount
        tess.Backend = "numpy"
        tess.Cells = 200
        t0 = time.time()
        QtCore.QTimer.singleShot(1500, press_escape)
        doc.recompute()
        seen.update(seconds=time.time() - t0, status=tess.Status, cells=[cells_before, tess.CellCount])
        result["cancel"] = seen
        closer.start(200)
""" + GUI_EPILOGUE


def test_gui_commands_decompose_fabricate_export(tmp_path: Path):
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed")
    freecad = _skip_unless("freecad")
    xvfb_run = _skip_unless("xvfb-run")
    home = _linked_home(tmp_path)
    result_path, image, export = tmp_path / "gui.json", tmp_path / "fabrication.png", tmp_path / "out"
    macro = tmp_path / "tessera_gui_fabricate.py"
    macro.write_text(f"RESULT_PATH = {str(result_path)!r}\nIMAGE_PATH = {str(image)!r}\n"
                     f"EXPORT_DIR = {str(export)!r}\nWATCHDOG_S = 240\n" + GUI_MACRO)
    run = _run([xvfb_run, "-a", "-s", "-screen 0 1280x1024x24", freecad, str(macro)],
               _isolated_env(home, TESSERA_VENV=str(VENV)), tmp_path, timeout=300)
    result = _result(result_path, run)
    assert run.returncode == 0, f"FreeCAD exited with {run.returncode}:\n{run.stdout}"
    assert result["decompose_active_without_selection"] is not True
    assert result["decompose_active"] is not False
    assert result["fabricate_active_on_tessellation"] is not True
    assert result["dec_status"].startswith("ok: 12 shells"), result["dec_status"]
    assert result["dec_children"] >= 13
    assert result["fabricate_active"] is not False
    assert result["fab_status"].startswith("ok: "), result["fab_status"]
    assert result["fab_parts"] > 12
    assert not any(result["dec_children_visible"]) and result["tess_visible"] is False
    assert len(result["part_colours"]) == 2, "shells and junctions in their own colours"
    assert "Tessera Decompose" in result["undo"] and "Tessera Fabricate" in result["undo"]
    for name in ("parts", "builds", "parts.csv", "report.json", "assembly.md"):
        assert name in result["export_files"], result["export_files"]
    assert result["image"]

    # the cut plane dragged 2 mm along its arm: the preview moves, OK stores and recomputes
    assert result["move_active"] is not False and result["move_panel"], result
    moved, offset, shown = result["dragged"]
    assert moved == pytest.approx(2.0, abs=1e-4) and offset == pytest.approx(2.0, abs=0.01)
    assert shown == pytest.approx(2.0, abs=1e-4), "the slab's preview moved with the dragger"
    after = result["after_move"]
    assert after["panel_closed"] and after["runs"] == 1 and after["status"].startswith("ok: "), after
    assert len(after["adjustments"]) == 1 and float(after["adjustments"][0].split()[1]) == pytest.approx(2.0), after
    assert 1.0 <= after["shift"] <= 3.0 and after["forward"] > 0, f"the cut moved {after['shift']} mm along its arm"
    assert "Tessera Move cut plane" in result["undo_after_move"]

    # Delete in the GUI takes the generated parts along, keeps the decomposition
    gone = result["after_delete"]
    assert not gone["fab_left"] and gone["generated_left"] == 0 and gone["decomposition_kept"], gone

    # Esc during a long growth, Yes to FreeCAD's question: cancelled, the last cells kept
    cancel = result["cancel"]
    assert "question" in cancel and "Cancel" in cancel["question"][1], cancel
    assert cancel["status"].startswith("error: cancelled by the user"), cancel
    assert cancel["cells"][1] == cancel["cells"][0], "the tessellation keeps its last cells"

    assert not _tessera_errors(run.stdout), run.stdout
    assert not [line for line in run.stdout.splitlines()
                if line.startswith("Tessera: ") and "failed" in line], run.stdout
