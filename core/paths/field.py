"""The interpolating field between a base and upper sources, and the layer values on it.

With d_B the distance from the base and d_i from source i (mm), source i is reached at the
value k_i = D_i / max_j D_j (D_i: the mean of d_B over source i, or the value the user gave):
the layer at t in (0, 1] is the zero set of

    F_t = U(g_1, ..., g_s),    g_i = (t / k_i) (d_i + d_B) - d_B,

U a union (``unions``) of blend radius r t and g_i the interpolation between the base and
source i run at the speed 1 / k_i, so that it reaches source i at t = k_i and sources at uneven
heights keep an even spacing. The g_i differ by about t (d_i / k_i - d_j / k_j), so a radius
growing with t blends where the scaled distances d_i / k_i lie within r of each other, as a
union of the distances would; a fixed radius would blend everywhere near the base (where every
g_i is about -d_B) and lift the base off u = 0. Every g_i grows with t and every union is non-decreasing in its arguments, so
each vertex has one t where F_t = 0: the field u (n,) in [0, 1], found by bisection for all
vertices at once; the layers are its level sets. (With the min union, u = max_i k_i d_B /
(d_B + d_i).) Layer values are spaced so that the mean distance between consecutive layers (the
co-area estimate: area between two levels over their length) is the requested layer height.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .unions import union_all

#: value bins for the co-area estimate of the layer spacing
BINS = 512
#: bisection steps for the field (2^-40 of the value range)
BISECTIONS = 40


@dataclass(frozen=True)
class Interpolation:
    """u (n,) in [0, 1]; offsets (s,) mm: how much nearer the base each source lies than the
    farthest (max D - D_i); values (s,) the k_i; mean_base (s,) the D_i mm."""

    u: np.ndarray
    offsets: np.ndarray
    values: np.ndarray
    mean_base: np.ndarray


def interpolate(d_base: np.ndarray, d_sources: list[np.ndarray], source_vertices: list[np.ndarray],
                union: str = "min", radius: float = 1.0, given: list[float | None] | None = None) -> Interpolation:
    """The interpolating field (module doc). d_base (n,) mm; d_sources: s arrays (n,) mm;
    source_vertices: each source's vertex ids; given: per source value k_i or None."""
    if not d_sources:  # nothing above: the normalised base distance (geodesic slicing)
        top = max(float(d_base.max()), 1e-12)
        return Interpolation(np.clip(d_base / top, 0, 1), np.zeros(0), np.zeros(0), np.zeros(0))
    D = np.array([max(float(d_base[v].mean()), 1e-9) for v in source_vertices])
    k = D / D.max()
    if given is not None:
        k = np.array([k[i] if g is None else float(g) for i, g in enumerate(given)])
    d = np.stack(d_sources)                                   # (s, n)
    total = (d + d_base[None]) / k[:, None]                   # g_i = t * total_i - d_B
    lo = np.zeros(len(d_base))
    hi = np.ones(len(d_base))
    for _ in range(BISECTIONS):
        t = 0.5 * (lo + hi)
        F = union_all(t[None] * total - d_base[None], union, radius * t)
        below = F < 0                                          # the layer at t has not reached it
        lo = np.where(below, t, lo)
        hi = np.where(below, hi, t)
    u = 0.5 * (lo + hi)
    u[d_base <= 0] = 0.0
    return Interpolation(np.clip(u, 0.0, 1.0), D.max() - D, k, D)


def _ramp_sum(t: np.ndarray, lo: np.ndarray, hi: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """sum_f weight_f * clip((t - lo_f) / (hi_f - lo_f), 0, 1) at each t (B,): each face's weight
    spread evenly over its value range (a step where the range is empty), by sorted prefix sums."""
    w = hi - lo
    flat = w <= 1e-15
    out = np.zeros(len(t))
    if flat.any():
        o = np.argsort(lo[flat])
        c = np.concatenate([[0.0], np.cumsum(weight[flat][o])])
        out += c[np.searchsorted(lo[flat][o], t, side="left")]
    r = ~flat
    if r.any():
        a = weight[r] / w[r]
        for ends, sign in ((lo[r], 1.0), (hi[r], -1.0)):
            o = np.argsort(ends)
            s1 = np.concatenate([[0.0], np.cumsum(a[o])])
            s2 = np.concatenate([[0.0], np.cumsum(a[o] * ends[o])])
            k = np.searchsorted(ends[o], t, side="left")
            out += sign * (t * s1[k] - s2[k])
    return out


def spacing_curve(u: np.ndarray, faces: np.ndarray, areas: np.ndarray, grad_norm: np.ndarray,
                  lo: float = 0.0, hi: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The mean distance travelled from level lo as a function of the level: (t (B+1,), s (B+1,)
    mm), from each face's area (m,) mm^2 and gradient norm (m,) 1/mm, each face's share spread
    over its value range (faces where u is constant left out). Between two levels the mean spacing is (area between them) / (their
    mean length), and by the co-area formula the length is d/dt of the integral of |grad u|."""
    fv = u[faces]
    # a face on which u is constant (the base itself, a flat top) carries no isoline: left out
    live = np.ptp(fv, axis=1) > 1e-12
    fmin, fmax, a, g = fv.min(1)[live], fv.max(1)[live], areas[live], grad_norm[live]
    edges = np.linspace(lo, hi, BINS + 1)
    A = np.diff(_ramp_sum(edges, fmin, fmax, a))
    G = np.diff(_ramp_sum(edges, fmin, fmax, a * g))
    dt = (hi - lo) / BINS
    ok = G > 1e-12 * max(float(G.max(initial=0.0)), 1e-300)
    step = np.where(ok, dt * A / np.where(ok, G, 1.0), 0.0)
    # a bin with area but no gradient (a flat spot) would add nothing: give it its neighbours' rate
    return edges, np.concatenate([[0.0], np.cumsum(step)])


def layer_values(u: np.ndarray, faces: np.ndarray, areas: np.ndarray, grad_norm: np.ndarray,
                 layer_height: float, lo: float = 0.0, hi: float = 1.0, count: int | None = None,
                 breaks: list[float] | None = None) -> np.ndarray:
    """Levels (K,) in (lo, hi], the last at hi, spaced by equal steps of the mean distance so
    that it is ``layer_height`` mm on average (``count`` forces K, scaling every segment's
    count). ``breaks``: values in (lo, hi) that must be levels (a source reached before the
    end): each stretch between two of them gets its own whole number of equal steps (a break
    within half a layer of another or of an end is dropped)."""
    t, s = spacing_curve(u, faces, areas, grad_norm, lo, hi)
    total = float(s[-1])
    s_strict = s + np.arange(len(s)) * 1e-12 * max(total, 1.0)   # strictly increasing for the inverse
    cuts = sorted(b for b in (breaks or []) if lo < b < hi)
    ends = [0.0]
    for e in list(np.interp(cuts, t, s_strict)):  # a break nearer than half a layer to the last one or the end: dropped
        if e - ends[-1] >= 0.5 * layer_height and s_strict[-1] - e >= 0.5 * layer_height:
            ends.append(float(e))
    ends = np.array(ends + [float(s_strict[-1])])
    K = max(1, int(round(total / layer_height))) if count is None else max(1, int(count))
    scale = K / max(total / layer_height, 1e-12)
    targets = []
    for a, b in zip(ends[:-1], ends[1:]):
        k = max(1, int(round((b - a) / layer_height * scale)))
        targets.append(a + (b - a) * np.arange(1, k + 1) / k)
    levels = np.interp(np.concatenate(targets), s_strict, t)
    levels[-1] = hi
    return levels
