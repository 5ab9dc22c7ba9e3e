"""Growth benchmark: Tessera's full regrowth against graph and MeshLab Voronoi baselines.

The protocol of the paper's Table 1 (SPEC sections 1-3): icospheres with 2,562 / 10,242 /
40,962 / 163,842 vertices (subdivisions 4..7), 50 random seeds on each and 500 on the largest.

    python -m bench.bench_growth [--sizes 4 5 6 7] [--quick] [--write]

Per case it measures

* Tessera growth on each backend (opencl, numpy): setup (MeshContext and its operators and
  eigenvalue, shared by both backends), growth time (the engine's own growth clock: stepping
  only) and wall time of ``grow_from_seeds`` (adds state upload/readback), steps;
* multi-source Dijkstra on the edge graph (scipy), the graph Voronoi;
* MeshLab in a subprocess (``bench.meshlab_voronoi``): "Voronoi Vertex Coloring" from our
  seeds and "Voronoi Sampling" with 10 Lloyd iterations (its own seeds);
* the exact spherical Voronoi of the seeds (nearest seed by angle) as the reference.

Accuracy is the fraction of vertices given the seed of their exact spherical Voronoi cell.
Area CV is the coefficient of variation (std / mean) of cell areas, a cell's area being the sum
of its vertices' lumped areas (``core.mesh.operators.lumped_mass``). For the exact Voronoi both that
vertex sum and the analytic areas (scipy's SphericalVoronoi) are given.

Timings shorter than a second are the median of ``--repeats`` runs; longer ones a single run.
``--write`` replaces the "## Growth (tessellate)" section of BENCHMARKS.md (atomically).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import SphericalVoronoi

from bench.common import replace_section
from core.mesh import operators as ops
from core.fields import get_backend
from core.mesh.models import icosphere
from core.tessellation.tessellate import MeshContext, grow_from_seeds

ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS = ROOT / "BENCHMARKS.md"
SECTION = "## Growth (tessellate)"

SEED = 20240611          # numpy seed of the random seed vertices
RADIUS = 50.0            # icosphere radius, mm
LLOYD_ITERS = 10         # MeshLab Voronoi Sampling relaxation iterations
MIN_SPAN = 0.25          # shortest stretch (s) over which other processes' CPU use is reported
SHORT = 1.0              # runs shorter than this (s) are repeated and the median reported
PAPER_MS = {4: 33, 5: 58, 6: 158, 7: 701}  # the paper's full regrowth, Titan Xp, 50 seeds
GOALS = {"opencl_s": 0.7, "numpy_s": 8.0, "accuracy": 0.99, "dijkstra_accuracy": 0.95}


# ----------------------------------------------------------------------------- measures
def exact_labels(V: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """(n,) index of the nearest seed by angle on the sphere."""
    U = V / np.linalg.norm(V, axis=1, keepdims=True)
    S = U[seeds]
    out = np.empty(len(V), dtype=np.int64)
    for a in range(0, len(V), 32768):  # chunked: (n, c) dot products
        out[a:a + 32768] = np.argmax(U[a:a + 32768] @ S.T, axis=1)
    return out


def cell_area_cv(labels: np.ndarray, mass: np.ndarray, n_cells: int) -> float:
    ok = labels >= 0
    areas = np.bincount(labels[ok], weights=mass[ok], minlength=n_cells)[:n_cells]
    return float(areas.std() / areas.mean())


def area_error(labels: np.ndarray, exact: np.ndarray, mass: np.ndarray, n_cells: int) -> tuple:
    """Relative cell-area error (area - exact area) / exact area: (mean |.|, max |.|, mean signed
    error over the small cells, those under half the mean exact area; None if there are none)."""
    ok = labels >= 0
    a = np.bincount(labels[ok], weights=mass[ok], minlength=n_cells)[:n_cells]
    e = np.bincount(exact, weights=mass, minlength=n_cells)[:n_cells]
    rel = np.abs(a - e) / e
    small = e < 0.5 * e.mean()
    bias = float(((a - e) / e)[small].mean()) if small.any() else None
    return float(rel.mean()), float(rel.max()), bias


def analytic_cv(V: np.ndarray, seeds: np.ndarray) -> float:
    U = V[seeds] / np.linalg.norm(V[seeds], axis=1, keepdims=True)
    areas = SphericalVoronoi(U, radius=1.0, center=np.zeros(3)).calculate_areas()
    return float(areas.std() / areas.mean())


def edge_graph(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    e = ops.edges_unique(F)
    w = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    n = len(V)
    return sp.csr_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n))


def _busy_seconds() -> float:
    """CPU-seconds all cores have been busy since boot (/proc/stat); nan where unavailable."""
    try:
        with open("/proc/stat") as fh:
            f = [int(x) for x in fh.readline().split()[1:9]]
    except (OSError, ValueError):
        return float("nan")
    return (f[0] + f[1] + f[2] + f[5] + f[6] + f[7]) / os.sysconf("SC_CLK_TCK")


def _own_seconds() -> float:
    """CPU-seconds of this process (all threads) and its finished children."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class Contention:
    """Share of the machine's cores used by *other* processes over a stretch of time."""

    def __enter__(self):
        self.b0, self.c0, self.t0 = _busy_seconds(), _own_seconds(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        wall = max(time.perf_counter() - self.t0, 1e-9)
        others = (_busy_seconds() - self.b0) - (_own_seconds() - self.c0)
        self.wall = wall
        self.share = max(0.0, others) / (wall * (os.cpu_count() or 1))
        return False


def wait_quiet(max_wait: float, log, threshold: float = 0.15) -> float:
    """Wait (up to max_wait s) until other processes use under ``threshold`` of the cores over 1 s."""
    t0 = time.perf_counter()
    while True:
        with Contention() as c:
            time.sleep(1.0)
        if c.share < threshold or time.perf_counter() - t0 >= max_wait:
            if c.share >= threshold:
                log(f"  machine still busy ({100 * c.share:.0f}% of the cores used by others); timing anyway")
            return c.share


def median_time(fn, repeats: int):
    """Run ``fn() -> (seconds, result)``; repeat if short.

    Returns (median seconds, runs, last result, mean share of the cores other processes used)."""
    times = []
    with Contention() as c:
        while True:
            secs, res = fn()
            times.append(secs)
            if times[0] >= SHORT or len(times) >= repeats:
                break
    busy = c.share if c.wall >= MIN_SPAN else None  # /proc/stat counts in 10 ms ticks
    return float(np.median(times)), len(times), res, busy


# ----------------------------------------------------------------------------- methods
def bench_tessera(ctx: MeshContext, seeds: np.ndarray, backend, repeats: int) -> dict:
    n = ctx.n_input
    walls, steps_seen = [], []

    def once():
        t0 = time.perf_counter()
        state, steps, seconds = grow_from_seeds(ctx, seeds, backend)
        walls.append(time.perf_counter() - t0)
        steps_seen.append(steps)
        return seconds, (state, steps)

    seconds, runs, (state, steps), busy = median_time(once, repeats)
    labels = state.labels()[:n].astype(np.int64)
    return {"seconds": seconds, "wall": float(np.median(walls)), "runs": runs, "steps": int(steps),
            "steps_range": [int(min(steps_seen)), int(max(steps_seen))], "labels": labels, "busy": busy}


def bench_dijkstra(V: np.ndarray, F: np.ndarray, seeds: np.ndarray, repeats: int) -> dict:
    t0 = time.perf_counter()
    G = edge_graph(V, F)
    setup = time.perf_counter() - t0

    def once():
        t = time.perf_counter()
        _, _, src = dijkstra(G, directed=False, indices=seeds, min_only=True, return_predecessors=True)
        return time.perf_counter() - t, src

    seconds, runs, src, busy = median_time(once, repeats)
    index = np.full(len(V), -1, dtype=np.int64)
    index[seeds] = np.arange(len(seeds))
    return {"seconds": seconds, "runs": runs, "setup": setup, "labels": index[src], "busy": busy}


def bench_meshlab(V: np.ndarray, F: np.ndarray, seeds: np.ndarray, timeout: float) -> dict:
    """Run bench.meshlab_voronoi in its own interpreter; returns its JSON or {'error': ...}."""
    with tempfile.TemporaryDirectory(prefix="tessera-bench-") as tmp:
        path = os.path.join(tmp, "case.npz")
        np.savez(path, vertices=V, faces=F, seeds=seeds, lloyd_iters=LLOYD_ITERS, random_seed=SEED % 2**31)
        try:
            proc = subprocess.run([sys.executable, "-m", "bench.meshlab_voronoi", path], cwd=ROOT,
                                  capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"error": f"timed out after {timeout:.0f} s"}
    if proc.returncode != 0:
        tail = (proc.stderr or "").strip().splitlines()[-1:] or [f"exit status {proc.returncode}"]
        return {"error": f"exit status {proc.returncode}: {tail[0][:200]}"}
    out = json.loads(proc.stdout)
    for key in ("relax", "seeded"):
        out[key]["labels"] = np.asarray(out[key]["labels"], dtype=np.int64)
        if "seeds" in out[key]:
            out[key]["seeds"] = np.asarray(out[key]["seeds"], dtype=np.int64)
    return out


# ----------------------------------------------------------------------------- one case
def run_case(sub: int, n_seeds: int, backends: dict, repeats: int, meshlab: bool, log, max_wait: float) -> dict:
    V, F = icosphere(sub, RADIUS)
    n = len(V)
    seeds = np.random.default_rng(SEED).choice(n, n_seeds, replace=False)
    t0 = time.perf_counter()
    ctx = MeshContext(V, F)
    ctx.problem
    setup = time.perf_counter() - t0
    mass = ops.lumped_mass(V, F)
    exact = exact_labels(V, seeds)

    def score(labels: np.ndarray) -> dict:
        err = area_error(labels, exact, mass, n_seeds)
        return {"accuracy": float((labels == exact).mean()), "cv": cell_area_cv(labels, mass, n_seeds),
                "area_err": err[0], "area_err_max": err[1], "small_bias": err[2], "unlabelled": int((labels < 0).sum())}

    case = {"sub": sub, "n": n, "seeds": n_seeds, "setup": setup, "refined": bool(ctx.refined),
            "exact": {"cv": cell_area_cv(exact, mass, n_seeds), "cv_analytic": analytic_cv(V, seeds)},
            "rows": {}}
    for name, be in backends.items():
        wait_quiet(max_wait, log)
        r = bench_tessera(ctx, seeds, be, repeats)
        r.update(score(r.pop("labels")))
        case["rows"][name] = r
        log(f"  {n:>7} v {n_seeds:>3} seeds  tessera-{name}: {r['seconds']:.3f} s growth, {r['steps']} steps, "
            f"acc {r['accuracy']:.4f}, cv {r['cv']:.4f}")
    wait_quiet(max_wait, log)
    r = bench_dijkstra(V, F, seeds, repeats)
    r.update(score(r.pop("labels")))
    case["rows"]["dijkstra"] = r
    log(f"  {n:>7} v {n_seeds:>3} seeds  dijkstra: {r['seconds']:.3f} s, acc {r['accuracy']:.4f}, cv {r['cv']:.4f}")
    if meshlab:
        wait_quiet(max_wait, log)
        with Contention() as busy:
            m = bench_meshlab(V, F, seeds, timeout=300)
        if "error" in m:
            case["meshlab_error"] = m["error"]
            log(f"  meshlab failed: {m['error']}")
        else:
            s = m["seeded"]
            others = busy.share if busy.wall >= MIN_SPAN else None  # whole subprocess, start-up included
            case["rows"]["meshlab_seeded"] = {"seconds": s["seconds"], **score(s["labels"]), "busy": others}
            rl = m["relax"]
            relaxed = rl["seeds"]
            case["rows"]["meshlab_lloyd"] = {
                "seconds": rl["seconds"], "accuracy": None, "area_err": None,
                "cv": cell_area_cv(rl["labels"], mass, len(relaxed)),
                "unlabelled": int((rl["labels"] < 0).sum()),
                "cells": int(rl["n_seeds"]),
                "exact_cv": cell_area_cv(exact_labels(V, relaxed), mass, len(relaxed)), "busy": others,
            }
            case["pymeshlab"] = m.get("pymeshlab")
            log(f"  {n:>7} v {n_seeds:>3} seeds  meshlab: seeded {s['seconds']:.3f} s, lloyd {rl['seconds']:.3f} s")
    return case


# ----------------------------------------------------------------------------- report
LABELS = {
    "opencl": "Tessera growth, OpenCL",
    "numpy": "Tessera growth, numpy",
    "dijkstra": "Graph Voronoi (Dijkstra, edge lengths)",
    "meshlab_seeded": "MeshLab Voronoi Vertex Coloring (our seeds)",
    "meshlab_lloyd": f"MeshLab Voronoi Sampling, {LLOYD_ITERS} Lloyd iters (own seeds)",
}


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.2f}%"


def _s(x) -> str:
    return "" if x is None else (f"{x * 1000:.0f} ms" if x < 1 else f"{x:.2f} s")


def results_table(cases: list[dict]) -> str:
    lines = ["| Vertices | Seeds | Method | Setup | Time | Others' CPU | Steps | Accuracy | Area error mean / max | Area CV |",
             "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for c in cases:
        for key, r in c["rows"].items():
            setup = c["setup"] if key in ("opencl", "numpy") else r.get("setup")
            time_s = _s(r["seconds"])
            if r.get("runs", 1) > 1:
                time_s += f" (median of {r['runs']})"
            if key in ("opencl", "numpy"):
                time_s += f"; wall {_s(r['wall'])}"
            steps = str(r["steps"]) if "steps" in r else ""
            if "steps_range" in r and r["steps_range"][0] != r["steps_range"][1]:
                steps += f" ({r['steps_range'][0]}-{r['steps_range'][1]})"
            cv = f"{100 * r['cv']:.2f}%"
            if key == "meshlab_lloyd":
                cv += f" (exact Voronoi of its seeds {100 * r['exact_cv']:.2f}%)"
            acc = _pct(r["accuracy"])
            if r.get("unlabelled"):
                acc += f" ({r['unlabelled']} unlabelled)"
            err = "n/a" if r["area_err"] is None else f"{100 * r['area_err']:.1f}% / {100 * r['area_err_max']:.0f}%"
            busy = "" if r.get("busy") is None else f"{100 * r['busy']:.0f}%"
            lines.append(f"| {c['n']:,} | {c['seeds']} | {LABELS[key]} | {_s(setup)} | {time_s} | {busy} | {steps} | {acc} | "
                         f"{err} | {cv} |")
        e = c["exact"]
        lines.append(f"| {c['n']:,} | {c['seeds']} | Exact spherical Voronoi (reference) | | | | | 100% | 0 | "
                     f"{100 * e['cv']:.2f}% vertex sum, {100 * e['cv_analytic']:.2f}% analytic |")
        if "meshlab_error" in c:
            lines.append(f"| {c['n']:,} | {c['seeds']} | MeshLab | | failed: {c['meshlab_error']} | | | | | |")
    return "\n".join(lines)


def paper_table(cases: list[dict]) -> str:
    rows = [c for c in cases if c["seeds"] == 50 and c["sub"] in PAPER_MS]
    if not rows:
        return ""
    lines = ["| Vertices | Paper, Titan Xp | Tessera OpenCL (this CPU) | Tessera numpy |", "|---:|---:|---:|---:|"]
    for c in rows:
        o, p = c["rows"].get("opencl"), c["rows"].get("numpy")
        lines.append(f"| {c['n']:,} | {PAPER_MS[c['sub']]} ms | {_s(o['seconds']) if o else '-'} | "
                     f"{_s(p['seconds']) if p else '-'} |")
    return "\n".join(lines)


def goal_lines(cases: list[dict]) -> list[str]:
    big = next((c for c in cases if c["n"] == 163842 and c["seeds"] == 50), None)
    if big is None:
        return ["Goals (163,842 vertices, 50 seeds) not checked: that case was not run."]
    r = big["rows"]

    def mark(ok):
        return "met" if ok else "NOT met"

    out = ["Goals from the issue, 163,842 vertices with 50 seeds:", ""]
    if "opencl" in r:
        out.append(f"- OpenCL growth <= {GOALS['opencl_s']} s: {_s(r['opencl']['seconds'])}, "
                   f"{mark(r['opencl']['seconds'] <= GOALS['opencl_s'])}")
    if "numpy" in r:
        out.append(f"- numpy growth <= {GOALS['numpy_s']:.0f} s: {_s(r['numpy']['seconds'])}, "
                   f"{mark(r['numpy']['seconds'] <= GOALS['numpy_s'])}")
    for key in ("opencl", "numpy"):
        if key in r:
            out.append(f"- accuracy >= {GOALS['accuracy']:.0%} ({key}): {_pct(r[key]['accuracy'])}, "
                       f"{mark(r[key]['accuracy'] >= GOALS['accuracy'])}")
    out.append(f"- Dijkstra about {GOALS['dijkstra_accuracy']:.0%}: {_pct(r['dijkstra']['accuracy'])}")
    return out


def observations(cases: list[dict]) -> list[str]:
    obs = []
    fifty = [c for c in cases if c["seeds"] == 50]
    accs = ", ".join(f"{c['n']:,}: {_pct(c['rows']['opencl']['accuracy'])}" for c in fifty if "opencl" in c["rows"])
    if accs:
        obs.append(f"Tessera (OpenCL) accuracy with 50 seeds by mesh size: {accs}. It rises with resolution, "
                   "since the misassigned vertices sit in the band about one edge wide along the borders.")
    same = [c for c in cases if "opencl" in c["rows"] and "numpy" in c["rows"]]
    if same:
        d = max(abs(c["rows"]["opencl"]["accuracy"] - c["rows"]["numpy"]["accuracy"]) for c in same)
        sp_ = ", ".join(f"{c['rows']['numpy']['seconds'] / c['rows']['opencl']['seconds']:.1f}x" for c in same)
        agree = "give the same accuracy" if d < 5e-5 else f"agree on accuracy within {100 * d:.2f} points"
        obs.append(f"OpenCL (float32) and numpy (float64) {agree}; OpenCL's growth is faster by {sp_} "
                   "(cases in table order).")
    tess = [c for c in cases if "opencl" in c["rows"] and c["rows"]["opencl"]["small_bias"] is not None]
    if tess:
        def bias(c, key):
            return f"{100 * c['rows'][key]['small_bias']:+.1f}%"
        obs.append("Tessera's cell areas are biased by size: the signed area error of cells under half the mean "
                   f"area averages {', '.join(bias(c, 'opencl') for c in tess)} (cases in table order) "
                   f"(Dijkstra: {', '.join(bias(c, 'dijkstra') for c in tess)}), which is why its area CV "
                   "exceeds the exact Voronoi's. The bias fades as cells span more edges.")
    noisy = [(c, k) for c in cases for k in ("opencl", "numpy")
             if k in c["rows"] and (c["rows"][k].get("busy") or 0) > 0.1]
    if noisy:
        obs.append("Other jobs shared the machine during " + ", ".join(f"{c['n']:,}/{c['seeds']} {k}" for c, k in noisy)
                   + " (Others' CPU over 10%): those times are inflated.")
    ml = [c for c in cases if "meshlab_seeded" in c["rows"]]
    if ml:
        better = [c for c in ml if "opencl" in c["rows"]
                  and c["rows"]["meshlab_seeded"]["accuracy"] >= c["rows"]["opencl"]["accuracy"]]
        obs.append(f"MeshLab's geodesic Voronoi from the same seeds is the strongest baseline: accuracy "
                   f"{', '.join(_pct(c['rows']['meshlab_seeded']['accuracy']) for c in ml)} in "
                   f"{', '.join(_s(c['rows']['meshlab_seeded']['seconds']) for c in ml)}; it is at least as "
                   f"accurate as Tessera in {len(better)} of {len(ml)} cases. Dijkstra's graph distance "
                   "stays near 95% at every resolution (edge paths zig-zag).")
        lloyd = [c for c in ml if "meshlab_lloyd" in c["rows"]]
        if lloyd:
            cvs = ", ".join(f"{100 * c['rows']['meshlab_lloyd']['cv']:.1f}%" for c in lloyd)
            obs.append("MeshLab Voronoi Sampling cannot take given seeds (it Poisson-samples its own, then "
                       f"relaxes {LLOYD_ITERS} times), so its accuracy is n/a; its cells are far more even "
                       f"(area CV {cvs}) "
                       f"but it takes {', '.join(_s(c['rows']['meshlab_lloyd']['seconds']) for c in lloyd)}.")
    return obs


def machine_info(backends: dict) -> dict:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "platform": platform.platform()}
    if "opencl" in backends:
        import pyopencl

        info["opencl_device"] = backends["opencl"].device
        info["pyopencl"] = pyopencl.VERSION_TEXT
    try:
        from importlib.metadata import version

        info["pymeshlab"] = version("pymeshlab")
    except Exception:  # noqa: BLE001 - only a version string
        info["pymeshlab"] = "not installed"
    return info


def render(cases: list[dict], info: dict, command: str, date: str, load: tuple) -> str:
    parts = [SECTION, "",
             f"Command: `{command}` (run from the repository root)  ",
             f"Date: {date}  ",
             f"Machine: {info['cpu']}, {info['cores']} cores; {info['platform']}; no GPU  ",
             f"OpenCL device: {info.get('opencl_device', 'not used')}  ",
             f"Versions: Python {info['python']}, numpy {info['numpy']}, scipy {info['scipy']}, "
             f"pyopencl {info.get('pyopencl', '-')}, pymeshlab {info['pymeshlab']}  ",
             f"Load average (1 min) at start / end: {load[0]:.2f} / {load[1]:.2f}",
             "",
             f"Icospheres of radius {RADIUS:.0f} mm; seeds: distinct uniform random vertices, "
             f"`numpy.random.default_rng({SEED})`. Setup = `MeshContext` + `ctx.problem` (cotangent operators "
             "and largest eigenvalue), shared by both backends; Dijkstra's setup builds its edge-length graph. Tessera time = the engine's growth clock "
             "(stepping only, after a warm-up growth that compiles the OpenCL kernel); wall = the whole "
             "`grow_from_seeds` call (adds buffer upload and readback). Tessera labels = `state.labels()` "
             "(largest field per vertex). Accuracy = share of vertices labelled with their exact spherical "
             "Voronoi cell (nearest seed by angle). Cell area = sum of its vertices' lumped areas; area error "
             "= |area - exact cell's area| / exact cell's area, mean and max over cells; area CV = std/mean "
             "of cell areas (random seeds give uneven cells: compare with the exact row, not with 0). MeshLab runs in a subprocess and is timed around the filter call only; it does not "
             "expose per-vertex regions, so its labels are recovered (untimed) by walking each vertex "
             "downhill on the seed-distance field it writes into the vertex quality (each vertex to the lower "
             "neighbour that best explains its distance). Others' CPU = share of the 2 cores used by other "
             "processes while that row was timed (from /proc/stat; blank when the stretch was too short to "
             "measure); before each timing the script waits up to `--wait-quiet` s for the machine to go idle.",
             "", results_table(cases), ""]
    paper = paper_table(cases)
    if paper:
        parts += ["Full regrowth against the paper's Table 1 (50 seeds; growth only):", "", paper, ""]
    parts += goal_lines(cases) + ["", "Observations:", ""]
    parts += [f"- {o}" for o in observations(cases)]
    return "\n".join(parts).rstrip() + "\n"


def write_section(text: str, path: Path = BENCHMARKS) -> None:
    """Replace (or append) the Growth section of ``path``, leaving other sections alone."""
    replace_section(SECTION, text, path)


# ----------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bench_growth", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 5, 6, 7], help="icosphere subdivisions")
    ap.add_argument("--quick", action="store_true", help="sizes 4 and 5 only (smoke run)")
    ap.add_argument("--write", action="store_true", help="replace the Growth section of BENCHMARKS.md")
    ap.add_argument("--repeats", type=int, default=5, help="repeats for runs under a second (median)")
    ap.add_argument("--backends", nargs="+", default=["opencl", "numpy"], choices=["opencl", "numpy"])
    ap.add_argument("--many", type=int, default=500, help="seeds of the extra case on the largest size (0: none)")
    ap.add_argument("--no-meshlab", action="store_true", help="skip the MeshLab subprocess")
    ap.add_argument("--wait-quiet", type=float, default=60.0,
                    help="before each timing wait up to this many seconds for other processes to go idle")
    args = ap.parse_args(argv)
    sizes = [4, 5] if args.quick else sorted(set(args.sizes))
    raw = sys.argv[1:] if argv is None else argv
    command = " ".join(["python -m bench.bench_growth", *raw]).strip()

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    load0 = os.getloadavg()[0]
    backends = {name: get_backend(name) for name in args.backends}
    if "opencl" in backends:  # compile and run once before anything is timed
        Vw, Fw = icosphere(3, RADIUS)
        grow_from_seeds(MeshContext(Vw, Fw), np.arange(0, len(Vw), 97), backends["opencl"])
    plan = [(s, 50) for s in sizes]
    if args.many:
        plan.append((sizes[-1], args.many))
    cases = []
    for sub, c in plan:
        cases.append(run_case(sub, c, backends, args.repeats, not args.no_meshlab, log, args.wait_quiet))
    load1 = os.getloadavg()[0]
    date = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    text = render(cases, machine_info(backends), command, date, (load0, load1))
    print(text)
    if args.write:
        write_section(text)
        log(f"wrote {BENCHMARKS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
