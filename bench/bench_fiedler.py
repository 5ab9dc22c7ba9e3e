"""Fiedler-vector benchmark: core.fabrication.labels.fiedler (LOBPCG + pyamg smoothed aggregation).

Meshes are generated with numpy: a closed capsule (a tube with rounded ends closed by two
poles), ``nv`` vertices around and ``nu = 2 nv`` rings along, so it is about twice as long as
its circumference and its Fiedler vector runs along the axis (an elongated, Lucy-like shape; a
torus grid is avoided because its graph Laplacian has a double Fiedler eigenvalue). Sizes are
vertex counts: ``100k``, ``1m``, ``4m``, ``14m`` (the Lucy statue has about 14M vertices).

    python -m bench.bench_fiedler [--sizes 100k,1m,14m] [--repeats 3] [--write]

Each size runs in its own process so its peak memory is measured; a size is skipped when the
memory it would need (extrapolated from the last size of 1M or more, else 600 bytes a vertex)
exceeds what /proc/meminfo says is available. Time = the whole ``fiedler`` call (Laplacian
assembly, AMG setup, cascade and LOBPCG), median of ``--repeats`` runs for cases under 10 s;
accuracy = agreement with a vector solved to a relative residual of 1e-6 (sizes up to 1M).
``--write`` replaces the "## Fiedler vector" section of BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import resource
import subprocess
import sys
import time

import numpy as np
import scipy

from bench.bench_growth import Contention, wait_quiet
from bench.common import replace_section

SECTION = "## Fiedler vector"
GOALS = {1_000_000: 5.0, 14_000_000: 42.0}  # seconds, from the issue
BYTES_PER_VERTEX = 600  # fallback estimate of peak memory per vertex (measured: about 400 at 14M)
LONG = 10.0  # runs longer than this are not repeated


def parse_size(text: str) -> int:
    t = text.strip().lower()
    mult = {"k": 1_000, "m": 1_000_000}.get(t[-1:], 1)
    return int(float(t[:-1] if t[-1:] in "km" else t) * mult)


def capsule(n: int, radius: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """Closed capsule with about n vertices: (n, 3) float64 mm, (m, 3) int32 faces, outward."""
    nv = max(3, int(round(np.sqrt(n / 2.0))))
    nu = max(2, int(round((n - 2) / nv)))
    h = 2 * np.pi * radius / nv
    half = (nu + 1) * h / 2
    z = (np.arange(1, nu + 1) / (nu + 1) - 0.5) * (nu + 1) * h
    end = np.abs(z) - (half - radius)
    r = np.where(end > 0, np.sqrt(np.maximum(radius**2 - end**2, 0.0)), radius)
    ang = np.arange(nv) * (2 * np.pi / nv)
    v = np.empty((nu * nv + 2, 3))
    v[:-2, 0] = (r[:, None] * np.cos(ang)).ravel()
    v[:-2, 1] = (r[:, None] * np.sin(ang)).ravel()
    v[:-2, 2] = np.repeat(z, nv)
    v[-2], v[-1] = (0, 0, -half), (0, 0, half)
    i = np.arange(nu - 1, dtype=np.int32)[:, None] * nv
    j = np.arange(nv, dtype=np.int32)[None, :]
    jn = (j + 1) % nv
    a, b, c, d = i + j, i + jn, i + nv + jn, i + nv + j
    f = np.empty((2 * (nu - 1) * nv + 2 * nv, 3), dtype=np.int32)
    k = (nu - 1) * nv
    f[:k] = np.stack([a, b, c], -1).reshape(-1, 3)
    f[k:2 * k] = np.stack([a, c, d], -1).reshape(-1, 3)
    j = j.ravel()
    f[2 * k:2 * k + nv] = np.stack([np.full(nv, nu * nv), (j + 1) % nv, j], -1)
    f[2 * k + nv:] = np.stack([np.full(nv, nu * nv + 1), (nu - 1) * nv + j, (nu - 1) * nv + (j + 1) % nv], -1)
    return v, f


def peak_rss_bytes() -> int:
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def available_bytes() -> int:
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def run_case(n: int, repeats: int, reference: bool, wait: float) -> dict:
    """One size, in this process: mesh, timed fiedler runs, accuracy."""
    from scipy.stats import spearmanr

    from core.fabrication import labels

    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    v, f = capsule(n)
    gen = time.perf_counter() - t0
    base = peak_rss_bytes()
    times, others, res = [], [], None
    while True:
        wait_quiet(wait, log)
        with Contention() as c:
            t = time.perf_counter()
            res = labels.fiedler(v, f)
            times.append(time.perf_counter() - t)
        others.append(c.share)
        if len(times) >= repeats or times[0] >= LONG:
            break
    peak = peak_rss_bytes()
    out = {"n": len(v), "faces": len(f), "gen_s": gen, "times": times, "time_s": float(np.median(times)),
           "others": float(np.mean(others)), "iterations": res.iterations, "residual": res.residual,
           "eigenvalue": res.eigenvalue, "peak_bytes": peak, "base_bytes": base, "spearman": None}
    if reference:
        ref = labels.fiedler(v, f, tol=1e-6, maxiter=500)
        out["spearman"] = float(abs(spearmanr(res.values, ref.values)[0]))
        out["ref_residual"] = ref.residual
        out["spearman_axis"] = float(abs(spearmanr(res.values, v[:, 2])[0]))
        cos = abs(res.values @ ref.values) / (np.linalg.norm(res.values) * np.linalg.norm(ref.values))
        out["one_minus_cos"] = float(max(1.0 - cos, 0.0))
    return out


def machine() -> dict:
    cpu = platform.processor() or "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import pyamg

    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "pyamg": pyamg.__version__,
            "memory_gib": os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30}


def fmt_s(s: float) -> str:
    return f"{s * 1000:.0f} ms" if s < 1 else f"{s:.2f} s"


def render(cases: list[dict], skipped: list[str], info: dict, command: str, date: str, load: tuple) -> str:
    lines = [SECTION, "",
             f"Command: `{command}` (run from the repository root)  ",
             f"Date: {date}  ",
             f"Machine: {info['cpu']}, {info['cores']} cores, {info['memory_gib']:.0f} GiB; "
             f"{info['platform']}; no GPU  ",
             f"Versions: Python {info['python']}, numpy {info['numpy']}, scipy {info['scipy']}, "
             f"pyamg {info['pyamg']}  ",
             f"Load average (1 min) at start / end: {load[0]:.2f} / {load[1]:.2f}", "",
             "`core.fabrication.labels.fiedler(vertices, faces)` with its defaults: graph Laplacian, relative residual "
             "||Lx - lam x|| / (lam ||x||) <= 0.1. Method: pyamg smoothed-aggregation hierarchy (assembled from "
             "pyamg's steps in CSR, theta 0, Gershgorin-weighted Jacobi prolongation smoothing, no candidate "
             "improvement), a cascade from the coarsest level's dense Fiedler vector up the levels (LOBPCG on each), "
             "then scipy's LOBPCG on the input mesh preconditioned by a W-cycle of the hierarchy (2 forward / 2 "
             "backward Gauss-Seidel sweeps), constant vector deflated; glibc keeps freed memory for reuse during "
             "the call (fresh pages are slow to fault in on this VM). Meshes: closed capsules generated with "
             "numpy (a tube twice as long as its circumference, rounded ends closed by two poles). Time = the "
             "whole call (Laplacian assembly included), "
             "median of the runs listed, after waiting for the machine to go quiet; Others' CPU = share of the "
             "2 cores other processes used meanwhile (their load inflates the times). Accuracy = Spearman rank "
             "correlation, and 1 - |cos| of the angle, with the same mesh's Fiedler vector solved to a relative "
             "residual of 1e-6 (ranks of vertices on one ring tie, so Spearman stays a little under 1); Spearman "
             "with the axis coordinate z for orientation. Peak memory = the process's peak resident size.", "",
             "| Vertices | Faces | Time | Runs | Others' CPU | Iterations | Rel. residual | 1 - cos vs converged | "
             "Spearman vs converged | Spearman vs axis | Peak memory |",
             "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for c in cases:
        runs = ", ".join(f"{t:.2f}" for t in c["times"])
        sp_ref = f"{c['spearman']:.7f}" if c.get("spearman") is not None else "not measured"
        sp_axis = f"{c['spearman_axis']:.4f}" if c.get("spearman_axis") is not None else ""
        cos = f"{c['one_minus_cos']:.1e}" if c.get("one_minus_cos") is not None else ""
        lines.append(f"| {c['n']:,} | {c['faces']:,} | {fmt_s(c['time_s'])} | {runs} s | {100 * c['others']:.0f}% | "
                     f"{c['iterations']} | {c['residual']:.3f} | {cos} | {sp_ref} | {sp_axis} | "
                     f"{c['peak_bytes'] / 2**30:.2f} GiB |")
    refs = [f"{c['n']:,}: {c['ref_residual']:.1e}" for c in cases if c.get("ref_residual") is not None]
    if refs:
        lines += ["", "Relative residual of the reference vectors: " + ", ".join(refs) + "."]
    lines += ["", "Goals from the issue (this CPU):", ""]
    by_n = {c["target"]: c for c in cases}
    for target, goal in GOALS.items():
        label = f"{target / 1e6:.0f}M vertices <= {goal:.0f} s"
        c = by_n.get(target)
        if c is not None:
            lines.append(f"- {label}: {fmt_s(c['time_s'])}, {'met' if c['time_s'] <= goal else 'NOT met'}")
        else:
            why = next((s for s in skipped if s.startswith(f"{target:,}")), None)
            lines.append(f"- {label}: not measured" + (f" ({why})" if why else " (size not requested)"))
    if skipped:
        lines += ["", "Skipped:", ""] + [f"- {s}" for s in skipped]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="100k,1m,14m", help="comma-separated vertex counts (k, m suffixes)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--wait-quiet", type=float, default=30.0, help="seconds to wait for an idle machine per run")
    ap.add_argument("--write", action="store_true", help="replace the section in BENCHMARKS.md")
    ap.add_argument("--case", type=int, help=argparse.SUPPRESS)  # child process: one size, JSON on stdout
    ap.add_argument("--reference", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.case:
        print(json.dumps(run_case(args.case, args.repeats, args.reference, args.wait_quiet)))
        return 0
    sizes = [parse_size(s) for s in args.sizes.split(",") if s.strip()]
    load0 = os.getloadavg()[0]
    cases, skipped = [], []
    per_vertex = BYTES_PER_VERTEX
    for n in sorted(sizes):
        need = int(per_vertex * n * 1.2)
        avail = available_bytes()
        if avail and need > avail:
            msg = (f"{n:,} vertices: would need about {need / 2**30:.1f} GiB, {avail / 2**30:.1f} GiB available")
            print("skip " + msg, file=sys.stderr)
            skipped.append(msg)
            continue
        print(f"{n:,} vertices ...", file=sys.stderr, flush=True)
        cmd = [sys.executable, "-m", "bench.bench_fiedler", "--case", str(n), "--repeats", str(args.repeats),
               "--wait-quiet", str(args.wait_quiet)] + (["--reference"] if n <= 1_000_000 else [])
        proc = subprocess.run(cmd, capture_output=True, text=True)
        sys.stderr.write(proc.stderr)
        if proc.returncode != 0:
            msg = f"{n:,} vertices: the run failed (exit {proc.returncode}; killed for memory?)"
            print(msg, file=sys.stderr)
            skipped.append(msg)
            continue
        c = json.loads(proc.stdout.strip().splitlines()[-1])
        c["target"] = n
        cases.append(c)
        if c["n"] >= 1_000_000:  # smaller runs are dominated by fixed costs
            per_vertex = (c["peak_bytes"] - c["base_bytes"]) / c["n"]
        print(f"  {fmt_s(c['time_s'])} (runs {c['times']}), {c['iterations']} iterations, residual "
              f"{c['residual']:.3f}, spearman {c.get('spearman')}, peak {c['peak_bytes'] / 2**30:.2f} GiB, "
              f"others {100 * c['others']:.0f}%", file=sys.stderr, flush=True)
    load1 = os.getloadavg()[0]
    text = render(cases, skipped, machine(), "python -m bench.bench_fiedler " + " ".join(argv or sys.argv[1:]),
                  dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), (load0, load1))
    print(text)
    if args.write:
        replace_section(SECTION, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
