"""Analyse in FreeCAD (issue 22): ``api.make_analysis`` builds a standard FEM Analysis around
Tessera's own solve, and FreeCAD's own CalculiX tools re-run it.

One script (this venv's Python with ``import_freecad()``) decomposes the built-in vase at 100 mm
into 8 cells, analyses a 2 mm solid skin of it (4 mm elements), re-solves that with FreeCAD's
``femtools.ccxtools`` (FreeCAD writes its own deck from the document's objects), analyses the
decomposition itself (bonded shells), tries bad load cases, and saves; a second process reopens
the document.
"""

from __future__ import annotations

import json
import sys

import pytest

from test_freecad_addon import ROOT, _run
from test_freecad_tessellation import _env, _result

from freecad_workbench.freecad_import import find_freecad_lib

SCRIPT = r"""
import json, os, sys, traceback
sys.path.insert(0, os.environ["TESSERA_ROOT"])
from freecad_workbench.freecad_import import import_freecad
App = import_freecad()
from freecad_workbench import api
FCSTD, RESULT, WORK = sys.argv[1:4]
out = {}

def fem(analysis):
    kinds = {}
    for o in analysis.Group:
        kinds.setdefault(o.TypeId, []).append(o)
    return kinds

try:
    import numpy as np
    from core.errors import ParameterError
    from core.mesh.models import default_model
    from freecad_workbench.features.meshconv import freecad_mesh

    v, f = default_model()
    v = v * (100.0 / np.ptp(v, axis=0).max())
    doc = App.newDocument("Analyse")
    src = doc.addObject("Mesh::Feature", "Vase")
    src.Mesh = freecad_mesh(v, f)
    tess = api.make_tessellation(doc, src, cells=8, placement="voxel", backend="auto")
    dec = api.make_decomposition(tess)
    doc.recompute()
    out["dec_status"] = dec.Status
    z0 = float(v[:, 2].min())

    n = len(doc.Objects)
    bad = {}
    for what, kw in (("below", dict(fix_below=z0 - 5)), ("far", dict(at=(500, 0, 0))),
                     ("size", dict(element_size=0))):
        try:
            api.make_analysis(dec, skin=2.0, workdir=os.path.join(WORK, "bad"), **kw)
        except ParameterError as exc:
            bad[what] = str(exc)
    out["bad"], out["added_by_bad"] = bad, len(doc.Objects) - n

    skin_dir = os.path.join(WORK, "skin")
    an = api.make_analysis(dec, fix_below=z0 + 3.0, element_size=4.0, skin=2.0, workdir=skin_dir, name="SkinAnalysis")
    k = fem(an)
    solver = [o for o in an.Group if o.isDerivedFrom("Fem::FemSolverObjectPython")][0]
    mat = [o for o in an.Group if "Material" in o.PropertiesList][0]
    mesh = k["Fem::FemMeshObject"][0]
    res = k["Fem::FemResultObject"][0] if "Fem::FemResultObject" in k else \
        [o for o in an.Group if o.isDerivedFrom("Fem::FemResultObject")][0]
    report = json.loads(an.Report)
    fixed = [o for o in an.Group if o.Name.startswith("Fixed")][0]
    force = [o for o in an.Group if o.Name.startswith("Force")][0]
    out["skin"] = {
        "type": an.TypeId, "status": an.Status, "labels": sorted(o.Label for o in an.Group),
        "workdir": solver.WorkingDir, "files": sorted(os.listdir(skin_dir)),
        "material": {key: mat.Material.get(key) for key in ("YoungsModulus", "PoissonRatio", "Density")},
        "nodes": mesh.FemMesh.NodeCount, "volumes": mesh.FemMesh.VolumeCount,
        "result": report["result"], "fem": report["fem"], "reproduces": report["freecad_rerun_reproduces"],
        "tessera_max_u": an.MaxDisplacement, "imported_max_u": max(res.DisplacementLengths),
        "imported_nodes": len(res.NodeNumbers), "fixed_refs": sum(len(s) for _, s in fixed.References),
        "force_refs": sum(len(s) for _, s in force.References), "force_n": float(force.Force),
        "direction": [force.DirectionVector.x, force.DirectionVector.y, force.DirectionVector.z],
        "solid_valid": all(o.Shape.isValid() and o.Shape.Volume > 0 for o in doc.Objects
                           if o.Name.startswith("Body_")),
    }
    rerun = api.solve_with_freecad(an)
    fc_dir = os.path.join(skin_dir, "freecad")
    out["rerun"] = {"max_u": max(rerun.DisplacementLengths), "name": rerun.Name,
                    "decks": sorted(x for x in os.listdir(fc_dir) if x.endswith(".inp"))}
    decks = out["rerun"]["decks"]
    out["rerun"]["freecad_deck_has_cload"] = bool(decks) and "*CLOAD" in open(os.path.join(fc_dir, decks[0])).read()

    dan = api.make_analysis(dec, element_size=6.0, workdir=os.path.join(WORK, "dec"), name="DecAnalysis")
    drep = json.loads(dan.Report)
    out["dec"] = {"status": dan.Status, "result": drep["result"], "reproduces": drep["freecad_rerun_reproduces"],
                  "rerun_text": drep["freecad_rerun"], "tessera_max_u": dan.MaxDisplacement,
                  "imported_max_u": max([o for o in dan.Group if o.isDerivedFrom("Fem::FemResultObject")][0]
                                        .DisplacementLengths)}
    doc.saveAs(FCSTD)
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""

REOPEN = r"""
import json, os, sys, traceback
sys.path.insert(0, os.environ["TESSERA_ROOT"])
from freecad_workbench.freecad_import import import_freecad
App = import_freecad()
from freecad_workbench import api
FCSTD, RESULT = sys.argv[1:3]
out = {}
try:
    doc = App.openDocument(FCSTD)
    an = doc.getObject("SkinAnalysis")
    out["is_analysis"] = api.is_analysis(an)
    out["results"] = sorted(o.Label for o in an.Group if o.isDerivedFrom("Fem::FemResultObject"))
    out["max_u"] = max([o for o in an.Group if o.Label.startswith("Tessera_")][0].DisplacementLengths)
    out["nodes"] = [o for o in an.Group if o.TypeId == "Fem::FemMeshObject"][0].FemMesh.NodeCount
    out["status"] = an.Status
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed (Debian: apt-get install freecad-python3)")
    import shutil

    if shutil.which("ccx") is None:
        pytest.skip("CalculiX (ccx) is not installed (Debian: apt-get install calculix-ccx)")
    for module in ("gmsh", "manifold3d", "pymeshfix"):
        pytest.importorskip(module, reason=f"the analysis needs {module}")
    work = tmp_path_factory.mktemp("fc_analysis")
    (work / "home").mkdir()
    env = _env(work / "home", TESSERA_ROOT=str(ROOT))
    (work / "build.py").write_text(SCRIPT)
    (work / "reopen.py").write_text(REOPEN)
    fcstd = work / "analysis.FCStd"
    run = _run([sys.executable, str(work / "build.py"), str(fcstd), str(work / "build.json"), str(work)],
               env, work, timeout=400)
    built = _result(work / "build.json", run)
    run2 = _run([sys.executable, str(work / "reopen.py"), str(fcstd), str(work / "reopen.json")], env, work,
                timeout=120)
    return built, _result(work / "reopen.json", run2), run.stdout


def test_a_skin_becomes_a_standard_fem_analysis(analysed):
    built, _, _ = analysed
    assert built["dec_status"].startswith("ok: 8 shells"), built["dec_status"]
    s = built["skin"]
    assert s["type"] == "Fem::FemAnalysis" and s["status"].startswith("ok: skin_2mm, 1 body"), s["status"]
    assert {"SolverCcxTools", "PA12", "FEMMesh", "Fixed", "Force", "Tessera_Results"} <= set(s["labels"]), s["labels"]
    assert {"analysis.inp", "analysis.frd"} <= set(s["files"]) and s["workdir"].endswith("skin")
    assert s["material"] == {"YoungsModulus": "1700 MPa", "PoissonRatio": "0.4", "Density": "1010 kg/m^3"}
    assert s["nodes"] == s["result"]["nodes"] and s["volumes"] == s["result"]["elements"], \
        "the FEM mesh is Tessera's C3D10 mesh"
    assert s["imported_nodes"] == s["nodes"]
    assert s["imported_max_u"] == pytest.approx(s["tessera_max_u"], rel=1e-4), "results read from Tessera's .frd"
    assert s["fixed_refs"] == s["fem"]["fixed_faces"] + s["fem"]["fixed_edges"] + s["fem"]["fixed_vertices"] > 10
    assert s["force_refs"] == s["fem"]["loaded_faces"] > 3 and s["force_n"] == pytest.approx(10.0)
    assert s["direction"] == pytest.approx([0, 0, -1])
    assert s["solid_valid"] and s["reproduces"] is True


def test_freecads_own_solver_reproduces_the_skin(analysed):
    built, _, _ = analysed
    s, r = built["skin"], built["rerun"]
    assert r["name"].startswith("CCX_Results") and r["decks"] and r["freecad_deck_has_cload"], r
    # FreeCAD wrote its own deck from the objects (node order converted, loads from the faces):
    # a wrong element node order or a lost load face would move the result by far more
    assert r["max_u"] == pytest.approx(s["tessera_max_u"], rel=0.03), (r["max_u"], s["tessera_max_u"], s["fem"])


def test_the_decomposition_is_analysed_with_bonded_shells_and_says_what_freecad_cannot(analysed):
    built, _, out = analysed
    d = built["dec"]
    assert d["status"].startswith("ok: decomposition, 9 bodies"), d["status"]
    assert d["result"]["bonded_faces"] > 0 and not d["result"]["left_out"], d["result"]
    assert d["reproduces"] is False and "*TIE" in d["rerun_text"]
    assert "cannot re-run the bonded shells" in d["status"]
    assert d["imported_max_u"] == pytest.approx(d["tessera_max_u"], rel=1e-4)
    assert d["tessera_max_u"] > built["skin"]["tessera_max_u"] * 0.5


def test_bad_load_cases_raise_and_add_nothing(analysed):
    built, _, _ = analysed
    assert set(built["bad"]) == {"below", "far", "size"}, built["bad"]
    assert "fix_below" in built["bad"]["below"] and "element_size" in built["bad"]["size"]
    assert "radius" in built["bad"]["far"]
    assert built["added_by_bad"] == 0


def test_the_analysis_is_kept_in_the_document(analysed):
    built, reopened, _ = analysed
    assert reopened["is_analysis"] and reopened["status"] == built["skin"]["status"]
    assert "Tessera_Results" in reopened["results"] and any(r.startswith("CCX_Results") for r in reopened["results"])
    assert reopened["max_u"] == pytest.approx(built["skin"]["tessera_max_u"], rel=1e-4)
    assert reopened["nodes"] == built["skin"]["nodes"]
