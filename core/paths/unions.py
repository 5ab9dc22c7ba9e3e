"""Union operations on distance fields (mm), for an upper target made of several sources.

Each takes two fields ``a, b`` (n,) and a radius ``r`` mm and returns their union (n,); a union
of many is the left fold from a value far above every distance. The smooth, chamfer and stairs
forms follow the implicit-modelling operators they are named after (Quilez's quadratic smooth
minimum; hg_sdf's chamfer and stairs unions), written here from their formulas.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import ParameterError

#: steps of the stairs union
STAIRS = 3


def union_min(a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """The plain union: min(a, b) (r unused)."""
    return np.minimum(a, b)


def union_smooth(a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Quadratic smooth minimum: min(a, b) - r h^2 / 4 with h = max(r - |a - b|, 0) / r; equal to
    min(a, b) wherever the two fields differ by r or more, and C1 across a = b."""
    h = np.clip(r - np.abs(a - b), 0.0, None) / r
    return np.minimum(a, b) - 0.25 * r * h * h


def union_chamfer(a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Chamfered union: the min, cut by the 45-degree line (a + b - r) / sqrt(2) near a = b."""
    return np.minimum(np.minimum(a, b), (a + b - r) * np.sqrt(0.5))


def union_stairs(a: np.ndarray, b: np.ndarray, r: float, steps: int = STAIRS) -> np.ndarray:
    """Stairs union: ``steps`` steps of size r / steps between the two fields near a = b."""
    s = r / steps
    u = b - r
    return np.minimum(np.minimum(a, b), 0.5 * (u + a + np.abs(np.mod(u - a + s, 2 * s) - s)))


UNIONS: dict[str, Callable[[np.ndarray, np.ndarray, float], np.ndarray]] = {
    "min": union_min, "smooth": union_smooth, "chamfer": union_chamfer, "stairs": union_stairs}


def union_all(fields: np.ndarray, kind: str = "min", radius: float | np.ndarray = 1.0) -> np.ndarray:
    """Union of the rows of ``fields`` (s, n) mm by ``kind`` (one of UNIONS) with radius mm (a
    number, or one per column (n,))."""
    if kind not in UNIONS:
        raise ParameterError(f"--union must be one of {', '.join(UNIONS)}, got {kind!r}")
    r = np.asarray(radius, dtype=np.float64)
    if kind != "min" and not (np.all(np.isfinite(r)) and np.all(r > 0)):
        raise ParameterError(f"--radius must be > 0 mm for the {kind} union, got {radius!r}")
    fields = np.atleast_2d(np.asarray(fields, dtype=np.float64))
    op = UNIONS[kind]
    out = np.full(fields.shape[1], 1e3 * max(float(np.abs(fields).max(initial=0.0)), 1.0)) + 10 * r
    for row in fields:
        out = op(out, row, r)
    return out
