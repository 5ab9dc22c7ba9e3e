"""Peer side of bench/bench_paths.py: run compas_slicer 0.7.0's interpolation slicer on one case.

Runs in compas_slicer's own venv (bench/peers/compas_slicer_setup.sh), never in Tessera's.
Usage: python compas_slicer_run.py CASE.json OUT.json
CASE.json: {"vertices": [[x, y, z], ...], "faces": [[i, j, k], ...], "base": [vertex ids],
            "targets": [vertex ids], "layer_height": mm, "min_height": mm, "max_height": mm,
            "union": "min" | "smooth", "radius": mm}
OUT.json: {"seconds": {...}, "layers": [[path, ...] per vertical layer], path = [[x, y, z], ...]
           in print order, "base": [[x, y, z], ...] the base boundary points, "saddles": count,
           "support_distance": [per point of each path, compas_slicer's own distance_to_support],
           "failure": null, or why the print organizer failed (then "layers" are the slicer's
           vertical layers in the slicer's order, and the print-point time is to the failure)}
"""

import json
import sys
import tempfile
import time

from compas.datastructures import Mesh
from compas_slicer.pre_processing import InterpolationSlicingPreprocessor
from compas_slicer.print_organization import InterpolationPrintOrganizer
from compas_slicer.slicers import InterpolationSlicer


def main(case_path, out_path):
    with open(case_path) as fh:
        case = json.load(fh)
    mesh = Mesh.from_vertices_and_faces(case["vertices"], case["faces"])
    mesh.update_default_vertex_attributes({"boundary": 0})
    for v in case["base"]:
        mesh.vertex_attribute(v, "boundary", 1)
    for v in case["targets"]:
        mesh.vertex_attribute(v, "boundary", 2)
    parameters = {"avg_layer_height": case["layer_height"], "min_layer_height": case["min_height"],
                  "max_layer_height": case["max_height"]}
    if case.get("union") == "smooth":
        parameters["target_HIGH_smooth_union"] = [True, [case["radius"]]]
    data_path = tempfile.mkdtemp(prefix="compas_slicer_")
    seconds = {}
    t0 = time.perf_counter()
    pre = InterpolationSlicingPreprocessor(mesh, parameters, data_path)
    pre.create_compound_targets()
    seconds["targets"] = time.perf_counter() - t0
    t = time.perf_counter()
    g_eval = pre.create_gradient_evaluation(target_1=pre.target_LOW, target_2=pre.target_HIGH)
    pre.find_critical_points(g_eval, output_filenames=["minima.json", "maxima.json", "saddles.json"])
    saddles = len(getattr(g_eval, "saddles", []) or [])
    seconds["critical_points"] = time.perf_counter() - t
    t = time.perf_counter()
    slicer = InterpolationSlicer(mesh, pre, parameters)
    slicer.slice_model()
    seconds["slicing"] = time.perf_counter() - t
    t = time.perf_counter()
    layers, support, failure = [], [], None
    try:
        organizer = InterpolationPrintOrganizer(slicer, parameters, data_path)
        organizer.create_printpoints()
    except Exception as exc:  # noqa: BLE001 - the print organizer fails on some models: keep the paths
        failure = f"print organizer failed: {type(exc).__name__}: {exc}"
        organizer = None
    seconds["print_points"] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t0
    if organizer is not None:
        for lkey in sorted(organizer.printpoints_dict, key=lambda k: int(k.split("_")[1])):
            paths = organizer.printpoints_dict[lkey]
            layer, sup = [], []
            for pkey in sorted(paths, key=lambda k: int(k.split("_")[1])):
                layer.append([[float(c) for c in ppt.pt] for ppt in paths[pkey]])
                sup.append([float(getattr(ppt, "distance_to_support", 0.0) or 0.0) for ppt in paths[pkey]])
            layers.append(layer)
            support.append(sup)
    else:  # the slicer's vertical layers in their own order, without print points
        for vl in slicer.vertical_layers:
            layers.append([[[float(c) for c in p] for p in path.points] for path in vl.paths])
    base = [[float(c) for c in mesh.vertex_coordinates(v)] for v in case["base"]]
    with open(out_path, "w") as fh:
        json.dump({"seconds": seconds, "layers": layers, "base": base, "saddles": saddles,
                   "support_distance": support, "vertical_layers": len(slicer.vertical_layers),
                   "failure": failure}, fh)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
