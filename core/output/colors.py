"""Per-cell colours: a qualitative palette and a graph colouring that keeps neighbours apart.

Colours are RGB ``uint8``. The palette is built in CIE LCh(ab) (perceptual lightness,
chroma, hue), so its entries are evenly distinct to the eye.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

#: Colour of unlabelled elements (label -1), RGB.
UNLABELLED_COLOR = (128, 128, 128)

# Base palette in LCh: a light and a dark ring of 8 hues each, hues picked by eye so
# that no two colours read as the same name; saturated but not neon.
_BASE_LCH = (
    (74.0, 42.0, 25.0), (78.0, 50.0, 70.0), (84.0, 60.0, 100.0), (76.0, 48.0, 140.0),
    (76.0, 34.0, 200.0), (72.0, 36.0, 250.0), (70.0, 40.0, 305.0), (74.0, 42.0, 350.0),
    (50.0, 58.0, 35.0), (60.0, 58.0, 75.0), (56.0, 46.0, 115.0), (52.0, 45.0, 155.0),
    (50.0, 34.0, 205.0), (46.0, 48.0, 265.0), (44.0, 50.0, 310.0), (48.0, 58.0, 0.0),
)


def lch_to_rgb(lch: np.ndarray) -> np.ndarray:
    """CIE LCh(ab), D65 -> sRGB: ``(n, 3)`` (L 0..100, C, h degrees) -> ``(n, 3) uint8``.

    Out-of-gamut colours lose chroma until they fit.
    """
    lch = np.asarray(lch, dtype=np.float64).reshape(-1, 3)
    out = np.empty((len(lch), 3))
    for k, (lightness, chroma, hue) in enumerate(lch):
        for shrink in np.linspace(1.0, 0.0, 41):
            rgb = _lab_to_linear_rgb(lightness, chroma * shrink, hue)
            if np.all((rgb >= 0.0) & (rgb <= 1.0)):
                break
        out[k] = np.clip(rgb, 0.0, 1.0)
    srgb = np.where(out <= 0.0031308, 12.92 * out, 1.055 * out ** (1 / 2.4) - 0.055)
    return np.clip(np.round(srgb * 255.0), 0, 255).astype(np.uint8)


def _lab_to_linear_rgb(lightness: float, chroma: float, hue: float) -> np.ndarray:
    """One CIE Lab colour given in polar form -> linear sRGB ``(3,)`` (may leave 0..1)."""
    a = chroma * np.cos(np.radians(hue))
    b = chroma * np.sin(np.radians(hue))
    fy = (lightness + 16.0) / 116.0
    f = np.array([fy + a / 500.0, fy, fy - b / 200.0])
    xyz = np.where(f > 6.0 / 29.0, f**3, 3.0 * (6.0 / 29.0) ** 2 * (f - 4.0 / 29.0))
    xyz *= np.array([0.95047, 1.0, 1.08883])
    to_rgb = np.array(
        [[3.2404542, -1.5371385, -0.4985314], [-0.9692660, 1.8760108, 0.0415560], [0.0556434, -0.2040259, 1.0572252]]
    )
    return to_rgb @ xyz


def palette(n: int = 16) -> np.ndarray:
    """``n`` distinct qualitative colours -> ``(n, 3) uint8`` RGB, deterministic.

    The first 16 are Tessera's base palette, ordered so that every prefix is spread
    out; further colours are drawn from a fixed pool (golden-angle hues at several
    lightness levels), each the one farthest in Lab from all colours chosen so far.
    """
    if n < 0:
        raise ParameterError(f"palette size must be >= 0, got {n}")
    base = np.asarray(_BASE_LCH)
    lch = base[_spread_order(base)]
    if n > len(lch):
        k = np.arange(1024 * -(-n // 1024))  # fixed pool, so palettes are prefixes
        pool = np.stack(
            [(40.0 + 45.0 * ((k * 0.618034) % 1.0)), np.full(k.size, 40.0), (137.508 * k) % 360.0], 1
        )
        both = np.vstack([lch, pool])
        lch = both[_spread_order(both, keep=len(lch), count=n)]
    return lch_to_rgb(lch[:n])


def _lab(lch: np.ndarray) -> np.ndarray:
    """LCh ``(n, 3)`` -> Lab ``(n, 3)``."""
    hue = np.radians(lch[:, 2])
    return np.stack([lch[:, 0], lch[:, 1] * np.cos(hue), lch[:, 1] * np.sin(hue)], 1)


def _spread_order(lch: np.ndarray, keep: int = 1, count: int | None = None) -> np.ndarray:
    """Indices of ``count`` colours of ``lch : (n, 3)``, by farthest-point sampling in Lab.

    The first ``keep`` colours come first, in their order; each next one is the colour
    farthest from all chosen so far (lowest index on ties).
    """
    lab = _lab(lch)
    count = len(lab) if count is None else count
    order = list(range(keep))
    dist = np.min(np.linalg.norm(lab[:, None, :] - lab[None, :keep, :], axis=2), axis=1)
    while len(order) < count:
        nxt = int(np.argmax(dist))
        order.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(lab - lab[nxt], axis=1))
    return np.asarray(order, dtype=np.int64)


def cell_colors(adjacency_pairs: np.ndarray, n_cells: int) -> np.ndarray:
    """A colour per cell such that adjacent cells differ -> ``(n_cells, 3) uint8`` RGB.

    ``adjacency_pairs : (k, 2) int`` lists neighbouring cells (either order, repeats
    and self-pairs ignored). Greedy colouring, largest degree first (ties: lower
    index); each cell takes the least-used palette colour that none of its coloured
    neighbours has, so the whole palette gets used. The palette grows when a cell's
    neighbours have used every colour. Deterministic.
    """
    n = int(n_cells)
    if n < 0:
        raise ParameterError(f"n_cells must be >= 0, got {n_cells}")
    pairs = np.asarray(adjacency_pairs, dtype=np.int64).reshape(-1, 2)
    if pairs.size and (pairs.min() < 0 or pairs.max() >= n):
        raise ParameterError(f"adjacency_pairs must hold cell indices in [0, {n - 1}]")
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    pairs = np.unique(np.sort(pairs, axis=1), axis=0)
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for a, b in pairs.tolist():
        neighbours[a].append(b)
        neighbours[b].append(a)
    degree = np.array([len(x) for x in neighbours], dtype=np.int64)
    order = np.lexsort((np.arange(n), -degree))

    colors = palette()
    usage = np.zeros(len(colors), dtype=np.int64)
    choice = np.full(n, -1, dtype=np.int64)
    for cell in order.tolist():
        taken = {int(choice[m]) for m in neighbours[cell] if choice[m] >= 0}
        if len(taken) >= len(colors):
            grow = len(taken) + 1 - len(colors)
            colors = palette(len(colors) + grow)
            usage = np.concatenate([usage, np.zeros(grow, dtype=np.int64)])
        free = np.array([k for k in range(len(colors)) if k not in taken])
        pick = int(free[np.argmin(usage[free])])  # argmin: first (lowest) on ties
        choice[cell] = pick
        usage[pick] += 1
    return colors[choice] if n else np.zeros((0, 3), dtype=np.uint8)


def label_colors(labels: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """Colour of each element's cell: ``labels : (n,) int`` -> ``(n, 3) uint8`` RGB.

    ``colors : (n_cells, 3)`` as from :func:`cell_colors`; label -1 (unlabelled) is
    mid grey.
    """
    labels = np.asarray(labels).reshape(-1)
    if labels.size and not np.issubdtype(labels.dtype, np.integer):
        raise ParameterError(f"labels must be integers, got dtype {labels.dtype}")
    labels = labels.astype(np.int64)
    colors = np.asarray(colors, dtype=np.uint8).reshape(-1, 3)
    if labels.size and (labels.min() < -1 or labels.max() >= len(colors)):
        raise ParameterError(f"labels must be -1 or in [0, {len(colors) - 1}]")
    table = np.vstack([colors, np.asarray(UNLABELLED_COLOR, dtype=np.uint8)])
    return table[labels].copy()  # -1 picks the last row: grey
