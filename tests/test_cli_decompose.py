"""`tessera decompose`: parts on disk, closed and manifold, with a report; bad input refused early."""

import json
import re
import logging

import pytest
import trimesh

from conftest import self_crossing_faces
from test_cli import run_cli

pytest.importorskip("manifold3d", reason="decomposition needs manifold3d (pip install manifold3d)")


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("decompose")
    warnings = _Records()
    logging.getLogger("tessera").addHandler(warnings)  # (basicConfig's handler keeps the first stderr it saw)
    # an inlay of 11 mm (two steps) is more than most cells hold: they get narrower steps
    code, stdout, stderr = run_cli(["-q", "decompose", "default", "--cells", "16", "--placement", "voxel",
                                    "--inlay", "11", "--backend", "numpy", "-o", str(out), "--json", "--png"])
    logging.getLogger("tessera").removeHandler(warnings)
    assert code == 0, stderr
    return out, json.loads(stdout), "\n".join(warnings.lines)


class _Records(logging.Handler):
    """The messages logged while it is attached."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(record.getMessage())


def test_writes_every_part_as_a_closed_solid(result):
    out, report, _ = result
    shells = sorted((out / "shells").glob("shell_*.stl"))
    assert len(shells) == report["cells"] == 16
    assert (out / "skeleton.stl").exists() and (out / "preview.png").exists()
    for entry in report["parts"]:
        mesh = trimesh.load(entry["file"], force="mesh")
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, entry["name"]
        assert mesh.volume == pytest.approx(entry["volume_mm3"], rel=1e-3)
        assert entry["watertight"]


def test_the_default_skeleton_does_not_cross_itself(tmp_path):
    """Slivers beside the steps' edges turned over at their depth: 43 faces of the default
    model's skeleton crossed another before ``solids.untangle`` mended them."""
    code, _, stderr = run_cli(["-q", "decompose", "default", "--cells", "20", "-o", str(tmp_path)])
    assert code == 0, stderr
    mesh = trimesh.load(tmp_path / "skeleton.stl", force="mesh")
    assert self_crossing_faces(mesh.vertices, mesh.faces) == 0


def test_report_holds_parameters_volumes_and_the_skin_comparison(result):
    out, report, _ = result
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk["volumes_mm3"] == report["volumes_mm3"]
    assert report["parameters"]["clearance"] == 0.4 and report["parameters"]["steps"] == 2
    v = report["volumes_mm3"]
    assert v["saved"] == pytest.approx(v["solid_skin"] - v["total"])
    assert set(report["timings_s"]) >= {"retraction", "layout", "shells", "skeleton"}


def test_cells_too_small_for_the_inlay_get_narrower_steps_and_a_warning(result):
    _, report, warnings = result
    narrow = report["narrow_steps_mm"]
    assert 0 < len(narrow) < report["cells"] and all(0.6 < w < 11.0 for w in narrow.values()), narrow
    assert f"{len(narrow)} cell(s) too small for --inlay 11 mm got narrower steps" in warnings, warnings
    left = report["steps_left_out"]
    assert ("no room for the steps" in warnings) == bool(left["cells"]), (left, warnings)


def test_bad_parameters_fail_before_work(tmp_path):
    for argv, word in ((["--shell", "0"], "shell"), (["--steps", "-2"], "steps"), (["--clearance", "-1"], "clearance")):
        code, _, stderr = run_cli(["-q", "decompose", "default", "--cells", "8", "-o", str(tmp_path / "x"), *argv])
        assert code == 2 and word in stderr and stderr.count("\n") == 1, stderr
        assert not (tmp_path / "x").exists()


def test_a_model_too_curved_for_the_skeleton_is_reported_or_with_strict_refused_with_the_place(tmp_path):
    """The vase at 30 mm with 3 mm shells: its neck bends more sharply than the steps are deep and
    they fold over there. Adapting, the parts are made and the folds listed with their place;
    --strict refuses, saying where."""
    args = ["-q", "decompose", "default", "--size", "30", "--cells", "8", "--shell", "3", "--backend", "numpy"]
    code, _, stderr = run_cli(args + ["--strict", "-o", str(tmp_path / "y")])
    assert code == 2 and re.search(r"(at|in) \(.*\) mm.*(too curved|too sharply)", stderr), stderr
    code, out, stderr = run_cli(args + ["--json", "-o", str(tmp_path / "z")])
    assert code == 0, stderr
    report = json.loads(out)
    folds = report["skeleton_folds"]
    assert folds and all(len(f["where_mm"]) == 3 and f["faces"] > 0 for f in folds)
    assert folds[0]["faces"] == max(f["faces"] for f in folds)
    assert all(p["watertight"] for p in report["parts"])