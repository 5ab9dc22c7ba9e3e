"""Part numbers as geometry: a stroke font, text solids, and debossing / embossing a surface.

Printability (MJF PA12, CONVENTIONS.md): lines at least 0.5 mm wide, relief 0.3-0.4 mm; the
defaults are 0.6 mm lines, 4 mm text height, 0.4 mm depth. Text lies in a local frame: x to the
right, y up, z out of the surface (the reader looks at the surface against its normal).

Text may run over several lines ('\n' between them), each centred, top line first.

Placing text on a part first measures the surface under the text's footprint (a height field
sampled every ~line_width/3 from the part's triangles): every sample must find the surface
facing along the normal. A flat relief needs the heights within ``flat_tol``; a relief that
*follows* the surface (``follow=True``, for curved faces) needs the surface tilted at most
``max_tilt`` from the normal and cuts its floor ``depth`` under the measured height field. The
cut (deboss) or the raised letters (emboss) are then one boolean (manifold3d), and the volume
it changed is checked against the volume predicted from the measured heights.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, TesseraError
from ..geometry.solids import WELD, float32_coincident

MIN_LINE_WIDTH = 0.5   # mm, narrowest printable embossed line (MJF PA12)
MIN_HEIGHT = 3.0       # mm, smallest text height
DEFAULT_HEIGHT = 4.0   # mm
DEFAULT_LINE_WIDTH = 0.6  # mm
DEFAULT_DEPTH = 0.4    # mm
_GRID_W, _GRID_H = 3.0, 6.0  # stroke font grid: glyph centre lines span [0, 3] x [0, 6]
_CIRCLE_SEGMENTS = 16
FOLLOW_MARGIN = 0.2    # mm beyond the strokes' edge that a relief following the surface measures
MAX_TILT = 30.0        # degrees: steepest surface under a relief that follows the surface

# Stroke font: each glyph is a tuple of polylines in grid units (x right, y up).
_BOX = ((0, 0), (3, 0), (3, 6), (0, 6), (0, 0))
FONT: dict[str, tuple[tuple[tuple[float, float], ...], ...]] = {
    "0": (_BOX,),
    "1": (((0.5, 5), (1.5, 6), (1.5, 0)), ((0.5, 0), (2.5, 0))),
    "2": (((0, 6), (3, 6), (3, 3), (0, 3), (0, 0), (3, 0)),),
    "3": (((0, 6), (3, 6), (3, 0), (0, 0)), ((0.75, 3), (3, 3))),
    "4": (((0, 6), (0, 3), (3, 3)), ((3, 6), (3, 0))),
    "5": (((3, 6), (0, 6), (0, 3), (3, 3), (3, 0), (0, 0)),),
    "6": (((3, 6), (0, 6), (0, 0), (3, 0), (3, 3), (0, 3)),),
    "7": (((0, 6), (3, 6), (1, 0)),),
    "8": (_BOX, ((0, 3), (3, 3))),
    "9": (((3, 3), (0, 3), (0, 6), (3, 6), (3, 0), (0, 0)),),
    "-": (((0.5, 3), (2.5, 3)),),
    " ": (),
    "A": (((0, 0), (0, 6), (3, 6), (3, 0)), ((0, 3), (3, 3))),
    "B": (((0, 0), (0, 6), (2, 6), (3, 5), (3, 4), (2, 3), (0, 3)), ((2, 3), (3, 2), (3, 1), (2, 0), (0, 0))),
    "C": (((3, 6), (0, 6), (0, 0), (3, 0)),),
    "D": (((0, 0), (0, 6), (2, 6), (3, 5), (3, 1), (2, 0), (0, 0)),),
    "E": (((3, 6), (0, 6), (0, 0), (3, 0)), ((0, 3), (2, 3))),
    "F": (((3, 6), (0, 6), (0, 0)), ((0, 3), (2, 3))),
    "G": (((3, 6), (0, 6), (0, 0), (3, 0), (3, 3), (1.5, 3)),),
    "H": (((0, 0), (0, 6)), ((3, 0), (3, 6)), ((0, 3), (3, 3))),
    "I": (((1.5, 0), (1.5, 6)), ((0.5, 6), (2.5, 6)), ((0.5, 0), (2.5, 0))),
    "J": (((3, 6), (3, 0), (0, 0), (0, 2)),),
    "K": (((0, 0), (0, 6)), ((3, 6), (0, 3), (3, 0))),
    "L": (((0, 6), (0, 0), (3, 0)),),
    "M": (((0, 0), (0, 6), (1.5, 3), (3, 6), (3, 0)),),
    "N": (((0, 0), (0, 6), (3, 0), (3, 6)),),
    "O": (_BOX,),
    "P": (((0, 0), (0, 6), (3, 6), (3, 3), (0, 3)),),
    "Q": (_BOX, ((1.5, 1.5), (3, 0))),
    "R": (((0, 0), (0, 6), (3, 6), (3, 3), (0, 3)), ((1, 3), (3, 0))),
    "S": (((3, 6), (0, 6), (0, 3), (3, 3), (3, 0), (0, 0)),),
    "T": (((0, 6), (3, 6)), ((1.5, 6), (1.5, 0))),
    "U": (((0, 6), (0, 0), (3, 0), (3, 6)),),
    "V": (((0, 6), (1.5, 0), (3, 6)),),
    "W": (((0, 6), (0.75, 0), (1.5, 3), (2.25, 0), (3, 6)),),
    "X": (((0, 0), (3, 6)), ((0, 6), (3, 0))),
    "Y": (((0, 6), (1.5, 3), (3, 6)), ((1.5, 3), (1.5, 0))),
    "Z": (((0, 6), (3, 6), (0, 0), (3, 0)),),
}


def _m3d():
    try:
        import manifold3d
    except ImportError as exc:
        raise TesseraError("embossed labels need manifold3d: pip install manifold3d") from exc
    return manifold3d


def _check_style(height: float, line_width: float, depth: float | None = None) -> None:
    if not (np.isfinite(line_width) and line_width >= MIN_LINE_WIDTH):
        raise ParameterError(f"line_width must be >= {MIN_LINE_WIDTH} mm (printable lines), got {line_width!r}")
    if not (np.isfinite(height) and height >= MIN_HEIGHT):
        raise ParameterError(f"text height must be >= {MIN_HEIGHT} mm, got {height!r}")
    if height < 5 * line_width:
        raise ParameterError(f"text height {height} mm is too small for line_width {line_width} mm: the gaps "
                             f"inside 0, 8, ... close up below height = 5 x line_width ({5 * line_width:.2f} mm)")
    if depth is not None and not (np.isfinite(depth) and depth > 0):
        raise ParameterError(f"depth must be a positive number of mm, got {depth!r}")


def _glyphs(text: str) -> str:
    text = str(text).upper()
    if not text.strip():
        raise ParameterError("the label text is empty")
    bad = sorted({c for c in text if c not in FONT and c != "\n"})
    if bad:
        raise ParameterError(f"the label font has no glyph for {''.join(bad)!r}; it has digits, '-', space and A-Z")
    return text


def _gap(height: float, line_width: float) -> float:
    """Space between neighbouring glyphs' outlines, mm."""
    return max(line_width, 0.2 * height)


def _layout(text: str, height: float, line_width: float) -> np.ndarray:
    """Stroke centre lines (k, 2, 2) in mm: the first line's glyph cells from x = 0 on baseline
    y = 0, each further line one line pitch (height + glyph gap) lower, all centred on the
    first line's cells."""
    _check_style(height, line_width)
    lines = _glyphs(text).split("\n")
    scale = (height - line_width) / _GRID_H
    gap = _gap(height, line_width)
    advance = _GRID_W * scale + line_width + gap
    widest = max(len(line) for line in lines)
    segs = []
    for row, line in enumerate(lines):
        shift = 0.5 * (widest - len(line)) * advance
        for i, ch in enumerate(line):
            for stroke in FONT[ch]:
                p = np.asarray(stroke, dtype=np.float64) * scale + (shift + i * advance, -row * (height + gap))
                segs.extend(zip(p[:-1], p[1:]))
    return np.asarray(segs, dtype=np.float64).reshape(-1, 2, 2)


def _ink_box(segs: np.ndarray, line_width: float) -> tuple[np.ndarray, np.ndarray]:
    pts = segs.reshape(-1, 2)
    return pts.min(0) - line_width / 2, pts.max(0) + line_width / 2


def text_size(text: str, height: float = DEFAULT_HEIGHT, line_width: float = DEFAULT_LINE_WIDTH) -> tuple[float, float]:
    """(width, height) in mm of the text's footprint: the bounding box of its strokes."""
    segs = _layout(text, height, line_width)
    if len(segs) == 0:
        raise ParameterError("the label text has no visible glyphs")
    lo, hi = _ink_box(segs, line_width)
    return float(hi[0] - lo[0]), float(hi[1] - lo[1])


def text_segments(text: str, height: float = DEFAULT_HEIGHT, line_width: float = DEFAULT_LINE_WIDTH) -> np.ndarray:
    """Stroke centre lines of the text, (k, 2, 2) float, mm, the footprint centred at the origin."""
    segs = _layout(text, height, line_width)
    if len(segs) == 0:
        raise ParameterError("the label text has no visible glyphs")
    lo, hi = _ink_box(segs, line_width)
    return segs - 0.5 * (lo + hi)


def text_outline(text: str, height: float = DEFAULT_HEIGHT, line_width: float = DEFAULT_LINE_WIDTH):
    """The text as a manifold3d CrossSection: the union of round-capped strokes (each stroke
    polygon contains the exact stroke, so lines are at least ``line_width`` wide; vertices
    within WELD of the line through their neighbours are dropped)."""
    m3d = _m3d()
    segs = text_segments(text, height, line_width)
    r = 0.5 * line_width / math.cos(math.pi / _CIRCLE_SEGMENTS)
    dot = m3d.CrossSection.circle(r, _CIRCLE_SEGMENTS)
    strokes = [m3d.CrossSection.batch_hull([dot.translate(tuple(a)), dot.translate(tuple(b))]) for a, b in segs]
    return m3d.CrossSection.batch_boolean(strokes, m3d.OpType.Add).simplify(WELD)


def text_solid(text: str, height: float = DEFAULT_HEIGHT, line_width: float = DEFAULT_LINE_WIDTH,
               depth: float = DEFAULT_DEPTH):
    """The text as a manifold3d Manifold: footprint centred at the origin in the XY plane,
    relief along +z from z = 0 to z = depth (mm)."""
    _check_style(height, line_width, depth)
    return text_outline(text, height, line_width).extrude(depth)


def fit_text_height(text: str, region_width: float, region_height: float, *,
                    line_width: float = DEFAULT_LINE_WIDTH, max_height: float = DEFAULT_HEIGHT) -> float:
    """Largest text height (<= max_height, mm) whose footprint fits a flat region_width x
    region_height mm; TesseraError if even the smallest printable height does not fit."""
    _check_style(max_height, line_width)
    lo = max(MIN_HEIGHT, 5 * line_width)

    def fits(h: float) -> bool:
        w, hh = text_size(text, h, line_width)
        return w <= region_width + 1e-9 and hh <= region_height + 1e-9

    if not fits(lo):
        w, h = text_size(text, lo, line_width)
        raise TesseraError(f"the label {text!r} needs at least {w:.1f} x {h:.1f} mm (height {lo} mm, line "
                           f"{line_width} mm) but the flat region is {region_width:.1f} x {region_height:.1f} mm; "
                           "use a shorter label or a larger flat spot")
    if fits(max_height):
        return float(max_height)
    hi = max_height
    for _ in range(50):  # the footprint grows monotonically with the height: bisect
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return float(lo)


# ----------------------------------------------------------------------------- surface measurement
def _frame(point, normal, up) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3, 3) with rows right, up, normal; origin (3,)."""
    p = np.asarray(point, dtype=np.float64).reshape(3)
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    u = np.asarray(up, dtype=np.float64).reshape(3)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n)) and np.all(np.isfinite(u))):
        raise ParameterError("point, normal and up must be finite 3-vectors")
    if np.linalg.norm(n) == 0:
        raise ParameterError("normal must not be the zero vector")
    n = n / np.linalg.norm(n)
    u = u - (u @ n) * n
    if np.linalg.norm(u) < 1e-6:
        raise ParameterError("up must not be parallel to the normal (it gives the text's reading direction)")
    u = u / np.linalg.norm(u)
    return np.stack([np.cross(u, n), u, n]), p


def _surface_hits(P: np.ndarray, faces: np.ndarray, x0: float, y0: float, dx: float, dy: float, nx: int, ny: int,
                  zlo: float, zhi: float, facing: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the triangles facing +z (facing=1) or -z (-1) cross the vertical lines through the
    sample grid x0 + i dx, y0 + j dy, with lo <= z <= hi. P : (n, 3) local coordinates.
    Returns (sample index j * nx + i, z) for every crossing."""
    tri = P[faces]
    x, y, z = tri[..., 0], tri[..., 1], tri[..., 2]
    det = (y[:, 1] - y[:, 2]) * (x[:, 0] - x[:, 2]) + (x[:, 2] - x[:, 1]) * (y[:, 0] - y[:, 2])
    scale = max(float(np.ptp(P[:, :2])) if len(P) else 1.0, 1e-9)
    keep = (facing * det > 1e-12 * scale * scale) & (z.max(1) >= zlo) & (z.min(1) <= zhi)
    keep &= (x.max(1) >= x0) & (x.min(1) <= x0 + (nx - 1) * dx) & (y.max(1) >= y0) & (y.min(1) <= y0 + (ny - 1) * dy)
    idx = np.flatnonzero(keep)
    ix0 = np.clip(np.ceil((x[idx].min(1) - x0) / dx - 1e-9), 0, nx).astype(np.int64)
    ix1 = np.clip(np.floor((x[idx].max(1) - x0) / dx + 1e-9), -1, nx - 1).astype(np.int64)
    iy0 = np.clip(np.ceil((y[idx].min(1) - y0) / dy - 1e-9), 0, ny).astype(np.int64)
    iy1 = np.clip(np.floor((y[idx].max(1) - y0) / dy + 1e-9), -1, ny - 1).astype(np.int64)
    wx, wy = np.maximum(ix1 - ix0 + 1, 0), np.maximum(iy1 - iy0 + 1, 0)
    count = wx * wy
    out_s, out_z = [], []
    start = 0
    while start < len(idx):  # chunks of about two million triangle-sample pairs
        cum = np.cumsum(count[start:])
        stop = start + max(1, int(np.searchsorted(cum, 2_000_000)))
        ch = np.arange(start, min(stop, len(idx)))
        start = ch[-1] + 1
        c = count[ch]
        if c.sum() == 0:
            continue
        t = np.repeat(ch, c)
        k = np.arange(int(c.sum())) - np.repeat(np.cumsum(c) - c, c)
        ix, iy = ix0[t] + k % wx[t], iy0[t] + k // wx[t]
        qx, qy = x0 + ix * dx, y0 + iy * dy
        f = idx[t]
        X, Y, Z = x[f], y[f], z[f]
        d = det[f]
        l0 = ((Y[:, 1] - Y[:, 2]) * (qx - X[:, 2]) + (X[:, 2] - X[:, 1]) * (qy - Y[:, 2])) / d
        l1 = ((Y[:, 2] - Y[:, 0]) * (qx - X[:, 2]) + (X[:, 0] - X[:, 2]) * (qy - Y[:, 2])) / d
        l2 = 1.0 - l0 - l1
        zz = l0 * Z[:, 0] + l1 * Z[:, 1] + l2 * Z[:, 2]
        ok = (l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9) & (zz >= zlo) & (zz <= zhi)
        out_s.append(iy[ok] * nx + ix[ok])
        out_z.append(zz[ok])
    if not out_s:
        return np.zeros(0, np.int64), np.zeros(0)
    return np.concatenate(out_s), np.concatenate(out_z)


@dataclass(frozen=True)
class SurfaceFit:
    """The surface under a label's footprint, measured in the label's frame (mm).

    width, height : footprint; spacing : sample spacing; samples : grid size;
    covered : share of samples that found the surface (facing along the normal, within the
    search band); z_min, z_max : surface heights over the footprint relative to the point
    (nan if none found); flatness : z_max - z_min; tilt : steepest slope of the surface under
    the footprint, degrees; text_mean : mean surface height under the strokes; clearance : the
    part's thickness under the relief, measured down to ``below`` (inf if thicker): from z_min
    for a flat relief, from each sample's height for one that follows the surface; reason : why
    it does not fit ('' if it does; a measure after the first that fails is nan); grid : (ny, nx) surface heights, sample (i, j) at
    (-width / 2 + i dx, -height / 2 + j dy).
    """

    width: float
    height: float
    spacing: float
    samples: int
    covered: float
    z_min: float
    z_max: float
    flatness: float
    tilt: float
    text_mean: float
    clearance: float
    reason: str
    grid: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def ok(self) -> bool:
        return not self.reason


def _check_part(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ParameterError("the part must be given as vertices (n, 3) and integer faces (m, 3)")
    if len(f) == 0 or f.min() < 0 or f.max() >= len(v):
        raise ParameterError("the part's faces must refer to its vertices")
    return v, f.astype(np.int64, copy=False)


def _tilt(grid: np.ndarray, dx: float, dy: float) -> float:
    """Steepest slope of a (ny, nx) height grid (nan where not measured), degrees."""
    gy, gx = np.gradient(grid, dy, dx)
    slope = np.sqrt(gx * gx + gy * gy)
    return float(np.degrees(np.arctan(np.nanmax(slope)))) if np.isfinite(slope).any() else 0.0


def _filled(grid: np.ndarray) -> np.ndarray:
    """The grid with each nan replaced by its nearest measured height."""
    from scipy.ndimage import distance_transform_edt

    missing = np.isnan(grid)
    if not missing.any():
        return grid
    idx = distance_transform_edt(missing, return_distances=False, return_indices=True)
    return grid[tuple(idx)]


def surface_fit(part_vertices: np.ndarray, part_faces: np.ndarray, text: str, point, normal, up, *,
                height: float = DEFAULT_HEIGHT, line_width: float = DEFAULT_LINE_WIDTH, depth: float = DEFAULT_DEPTH,
                flat_tol: float | None = None, below: float = 0.0, follow: bool = False,
                max_tilt: float = MAX_TILT) -> SurfaceFit:
    """Measure the part's surface under the footprint of ``text`` placed at ``point``.

    part_vertices : (n, 3) mm; part_faces : (m, 3) int; point : (3,) on the surface; normal :
    (3,) out of the surface there; up : (3,) reading direction (projected onto the plane)
    flat_tol : allowed height variation over the footprint, mm (default depth / 2), for a flat
    relief; follow : the relief follows the surface, which may then be tilted up to
    ``max_tilt`` degrees from the plane across the normal
    below : how thick the part must stay under the surface, mm (the cut's depth plus the wall
    to keep); 0 skips the thickness measurement
    """
    _check_style(height, line_width, depth)
    flat_tol = 0.5 * depth if flat_tol is None else float(flat_tol)
    if not (np.isfinite(flat_tol) and flat_tol >= 0):
        raise ParameterError(f"flat_tol must be a non-negative number of mm, got {flat_tol!r}")
    if not (np.isfinite(max_tilt) and 0 < max_tilt < 80):
        raise ParameterError(f"max_tilt must be between 0 and 80 degrees, got {max_tilt!r}")
    v, f = _check_part(part_vertices, part_faces)
    R, origin = _frame(point, normal, up)
    P = (v - origin) @ R.T
    width, h = text_size(text, height, line_width)
    spacing = line_width / 3.0
    spacing = max(spacing, math.sqrt(width * h / 40_000))  # at most about 40,000 samples
    nx, ny = max(2, math.ceil(width / spacing) + 1), max(2, math.ceil(h / spacing) + 1)
    dx, dy = width / (nx - 1), h / (ny - 1)
    x0, y0 = -width / 2, -h / 2
    if follow:
        band = math.tan(math.radians(max_tilt)) * 0.5 * math.hypot(width, h) + depth
    else:
        band = 2.0 * flat_tol + depth
    s, z = _surface_hits(P, f, x0, y0, dx, dy, nx, ny, -band, band, facing=1)
    # each sample's surface: the one nearest the point's level, or for a relief that follows a
    # (maybe tilted) surface the outermost one, which the reader sees and the cutter enters
    key = z if follow else -np.abs(z)
    heights = np.full(nx * ny, np.nan)
    if len(s):
        best = np.full(nx * ny, -np.inf)
        np.maximum.at(best, s, key)
        pick = key == best[s]
        heights[s[pick]] = z[pick]
    # a relief that follows the surface needs it only near the strokes; a flat one everywhere
    need = (_stroke_mask(text, height, line_width, 0.5 * line_width + FOLLOW_MARGIN, nx, ny) if follow
            else np.ones(nx * ny, dtype=bool))
    found = np.isfinite(heights)
    covered = float(found[need].mean())
    nan = math.nan
    if not found[need].all():
        return SurfaceFit(width, h, spacing, nx * ny, covered, nan, nan, nan, nan, nan, nan,
                          f"{100 * (1 - covered):.1f}% of its {width:.1f} x {h:.1f} mm footprint has no surface "
                          f"facing along the normal within {band:.2f} mm of the point (the text runs off the face, "
                          "or the point is not on the surface)")
    heights[~need] = np.nan
    z_min, z_max = float(np.nanmin(heights)), float(np.nanmax(heights))
    flatness = z_max - z_min
    grid = heights.reshape(ny, nx)
    tilt = _tilt(grid, dx, dy)
    reason, clearance, text_mean = "", nan, nan
    if follow and tilt > max_tilt:
        reason = (f"the surface under its {width:.1f} x {h:.1f} mm footprint is too steep: it tilts up to "
                  f"{tilt:.0f} degrees from the label's plane (allowed {max_tilt:g})")
    elif not follow and flatness > flat_tol + 1e-9:
        reason = (f"the surface under its {width:.1f} x {h:.1f} mm footprint is not flat: heights vary by "
                  f"{flatness:.2f} mm (allowed {flat_tol:.2f} mm)")
    else:
        clearance = math.inf
        if below > 0:  # the part's far side (surfaces facing away) within ``below`` under the surface
            sb, zb = _surface_hits(P, f, x0, y0, dx, dy, nx, ny, z_min - below, z_max, facing=-1)
            under = zb < heights[sb] - 1e-9  # False where the surface is not needed (nan)
            if under.any():
                top = heights[sb[under]] if follow else z_min
                clearance = float((top - zb[under]).min())
        if clearance < below:
            reason = (f"the part's far side lies only {clearance:.2f} mm under the surface there; it needs "
                      f"{below:.2f} mm (the relief plus the wall to keep)")
        else:
            on_text = _stroke_mask(text, height, line_width, 0.5 * line_width, nx, ny)
            text_mean = float(np.nanmean(heights[on_text])) if on_text.any() else float(np.nanmean(heights))
    return SurfaceFit(width, h, spacing, nx * ny, covered, z_min, z_max, flatness, tilt, text_mean, clearance,
                      reason, _filled(grid))


@functools.lru_cache(maxsize=256)
def _stroke_mask(text: str, height: float, line_width: float, radius: float, nx: int, ny: int) -> np.ndarray:
    """``_near_strokes`` on the footprint's nx x ny sample grid (the same for every placement of
    one text: kept for the next, read-only)."""
    width, h = text_size(text, height, line_width)
    mask = _near_strokes(text_segments(text, height, line_width), -width / 2, -h / 2, width / (nx - 1),
                         h / (ny - 1), nx, ny, radius)
    mask.flags.writeable = False
    return mask


def _near_strokes(segs: np.ndarray, x0: float, y0: float, dx: float, dy: float, nx: int, ny: int,
                  radius: float) -> np.ndarray:
    """(ny * nx,) bool: the grid samples (x0 + i dx, y0 + j dy), index j * nx + i, within
    ``radius`` of a stroke's centre line (segs (k, 2, 2), mm); each stroke tests only the
    samples of its own box."""
    near = np.zeros((ny, nx), dtype=bool)
    r2 = radius * radius
    for a, b in segs:
        lo, hi = np.minimum(a, b) - radius, np.maximum(a, b) + radius
        i0, i1 = max(0, math.ceil((lo[0] - x0) / dx)), min(nx - 1, math.floor((hi[0] - x0) / dx))
        j0, j1 = max(0, math.ceil((lo[1] - y0) / dy)), min(ny - 1, math.floor((hi[1] - y0) / dy))
        if i1 < i0 or j1 < j0:
            continue
        qx, qy = np.meshgrid(x0 + dx * np.arange(i0, i1 + 1), y0 + dy * np.arange(j0, j1 + 1))
        ab = b - a
        t = np.clip(((qx - a[0]) * ab[0] + (qy - a[1]) * ab[1]) / max(ab @ ab, 1e-30), 0.0, 1.0)
        ex, ey = qx - (a[0] + t * ab[0]), qy - (a[1] + t * ab[1])
        near[j0:j1 + 1, i0:i1 + 1] |= ex * ex + ey * ey <= r2
    return near.ravel()


# ----------------------------------------------------------------------------- deboss / emboss
def _to_manifold(vertices: np.ndarray, faces: np.ndarray):
    m3d = _m3d()
    # fresh, writable copies: manifold3d refuses read-only arrays
    mesh = m3d.Mesh64(vert_properties=np.array(vertices, dtype=np.float64, order="C"),
                      tri_verts=np.array(faces, dtype=np.uint64, order="C"))
    man = m3d.Manifold(mesh)
    if man.status() != m3d.Error.NoError or man.is_empty():
        raise TesseraError(f"the part is not a closed manifold solid ({man.status()}); labels can only be cut "
                           "into closed parts")
    return man


def _from_manifold(man) -> tuple[np.ndarray, np.ndarray]:
    """The mesh of a boolean's result; if two distinct vertices round to one float32 point (an STL
    keeps float32: a reader would merge them and break the solid), edges shorter than WELD are
    collapsed first, and TesseraError if that does not part them."""
    for welded in (False, True):
        mesh = (man.simplify(WELD) if welded else man).to_mesh64()
        v = np.array(mesh.vert_properties[:, :3], dtype=np.float64, order="C")
        if not float32_coincident(v).any():
            return v, np.array(mesh.tri_verts, dtype=np.int64, order="C")
    raise TesseraError("the relief left distinct vertices at one float32 point (an STL would merge them); "
                       "choose another spot")


FLOOR_SPACING = 0.4  # mm between the floor's grid points of a relief that follows the surface
GRID_SHIFT = (0.381966, 0.723607)  # of a sample along x, y: the relief's floor grid is offset from the
# measured one (differently along x and y, for its diagonals), so that its lines do not pass
# through the outline's corners, which lie at round offsets from the footprint's corner


def _height_field_solid(fit: SurfaceFit, offset: float, top: float) -> tuple[np.ndarray, np.ndarray]:
    """The closed solid between the measured surface moved by ``offset`` along z and the plane
    z = ``top`` (local frame, mm), over the footprint and a little beyond: the heights are
    interpolated on a grid of FLOOR_SPACING (or the samples' spacing if wider), shifted by
    GRID_SHIFT. Returns vertices (2 n, 3) and outward faces (k, 3)."""
    from scipy.interpolate import RegularGridInterpolator

    my, mx = fit.grid.shape
    xs = np.linspace(-fit.width / 2, fit.width / 2, mx)
    ys = np.linspace(-fit.height / 2, fit.height / 2, my)
    step = max(FLOOR_SPACING, fit.spacing)
    gx = xs[0] + step * (np.arange(math.ceil(fit.width / step) + 2) - 1 + GRID_SHIFT[0])
    gy = ys[0] + step * (np.arange(math.ceil(fit.height / step) + 2) - 1 + GRID_SHIFT[1])
    heights = RegularGridInterpolator((ys, xs), fit.grid, bounds_error=False, fill_value=None)
    X, Y = np.meshgrid(gx, gy)
    ny, nx = X.shape
    z = heights(np.column_stack([Y.ravel(), X.ravel()])) + offset
    vertices = np.vstack([np.column_stack([X.ravel(), Y.ravel(), z]),
                          np.column_stack([X.ravel(), Y.ravel(), np.full(nx * ny, top)])])
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    floor = np.concatenate([np.column_stack([a, c, b]), np.column_stack([a, d, c])])  # facing -z
    ring = np.concatenate([idx[0, :-1], idx[:-1, -1], idx[-1, :0:-1], idx[:0:-1, 0]])  # counter-clockwise
    nxt = np.roll(ring, -1)
    n = nx * ny
    sides = np.concatenate([np.column_stack([ring, nxt, nxt + n]), np.column_stack([ring, nxt + n, ring + n])])
    return vertices, np.vstack([floor, floor[:, ::-1] + n, sides])


def _place(part_vertices, part_faces, text, point, normal, up, height, line_width, depth, flat_tol, raised: bool,
           min_wall: float, vol_tol: float, follow: bool, max_tilt: float,
           measured: SurfaceFit | None) -> tuple[np.ndarray, np.ndarray]:
    m3d = _m3d()
    if not (0 < vol_tol < 1):
        raise ParameterError(f"vol_tol must be in (0, 1), got {vol_tol!r}")
    if not (np.isfinite(min_wall) and min_wall >= 0):
        raise ParameterError(f"min_wall must be a non-negative number of mm, got {min_wall!r}")
    sink = 0.25 * depth  # raised letters reach this far into the part, for a sound union
    below = sink if raised else depth + min_wall
    fit = measured or surface_fit(part_vertices, part_faces, text, point, normal, up, height=height,
                                  line_width=line_width, depth=depth, flat_tol=flat_tol, below=below, follow=follow,
                                  max_tilt=max_tilt)
    what = "emboss" if raised else "deboss"
    if not fit.ok:
        raise TesseraError(f"cannot {what} {text!r} at {np.round(np.asarray(point, float), 2).tolist()}: {fit.reason}; "
                           "use a smaller height (fit_text_height), a shorter label or another spot")
    part = _to_manifold(part_vertices, part_faces)
    outline = text_outline(text, height, line_width)
    if raised:  # flat top depth above the highest point (or depth above the surface); bottom just under
        bottom, top = fit.z_min - sink, fit.z_max + depth
        expected = outline.area() * (depth if follow else top - fit.text_mean)
    else:  # floor depth below the lowest point (or below the surface); the cutter clears the highest point
        bottom, top = fit.z_min - depth, fit.z_max + depth
        expected = outline.area() * (depth if follow else fit.text_mean - bottom)
    R, origin = _frame(point, normal, up)
    place = np.column_stack([R.T, origin])  # local (x, y, z) -> world
    tool = outline.extrude(top - bottom).translate((0.0, 0.0, bottom))
    if follow:  # the relief's far face is the surface moved by depth (emboss: its near face sinks)
        hv, hf = _height_field_solid(fit, -sink if raised else -depth, top + 1.0)
        field_solid = _to_manifold(hv, hf)
        if raised:
            tool = tool ^ (field_solid - _to_manifold(*_height_field_solid(fit, depth, top + 1.0)))
        else:
            tool = tool ^ field_solid
    tool = tool.transform(place)
    result = part + tool if raised else part - tool
    if result.status() != m3d.Error.NoError or result.is_empty():
        raise TesseraError(f"the {what} boolean failed ({result.status()})")
    changed = abs(result.volume() - part.volume())
    if abs(changed - expected) > vol_tol * expected:
        raise TesseraError(f"the {what} of {text!r} changed the part's volume by {changed:.2f} mm^3 where the measured "
                           f"surface predicts {expected:.2f} mm^3 (more than {100 * vol_tol:.0f}% off): the surface "
                           "near the text is not what was measured (thin wall, hole, overlapping geometry?); "
                           "choose another spot")
    return _from_manifold(result)


def deboss(part_vertices: np.ndarray, part_faces: np.ndarray, text: str, point, normal, up, *,
           height: float = DEFAULT_HEIGHT, line_width: float = DEFAULT_LINE_WIDTH, depth: float = DEFAULT_DEPTH,
           flat_tol: float | None = None, min_wall: float = 0.5, vol_tol: float = 0.1, follow: bool = False,
           max_tilt: float = MAX_TILT, measured: SurfaceFit | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cut ``text`` into the part's surface at ``point``: a closed manifold mesh (vertices (k, 3)
    float64 mm, faces (l, 3) int64).

    part_vertices : (n, 3) mm, part_faces : (m, 3) int, a closed manifold solid
    point : (3,) on the surface; normal : (3,) out of the part there; up : (3,) reading up
    height, line_width, depth : text height, stroke width and relief depth, mm
    flat_tol : allowed height variation of the surface under the footprint (default depth/2);
        the floor is flat, ``depth`` below the lowest point, so the relief is depth to
        depth + flatness deep
    follow : the floor follows the surface, ``depth`` under it everywhere (curved faces); the
        surface may then tilt up to ``max_tilt`` degrees instead of staying within flat_tol
    min_wall : material to keep under the floor, mm
    vol_tol : allowed relative difference between the volume removed and the volume the
        measured surface predicts
    measured : the ``surface_fit`` of this very placement (same text, frame, style and
        ``below``), if already made: it is not measured again
    Raises TesseraError when the text does not fit (footprint off the face, not flat, wall too
    thin) or the boolean does not remove the predicted volume.
    """
    return _place(part_vertices, part_faces, text, point, normal, up, height, line_width, depth, flat_tol,
                  False, min_wall, vol_tol, follow, max_tilt, measured)


def emboss(part_vertices: np.ndarray, part_faces: np.ndarray, text: str, point, normal, up, *,
           height: float = DEFAULT_HEIGHT, line_width: float = DEFAULT_LINE_WIDTH, depth: float = DEFAULT_DEPTH,
           flat_tol: float | None = None, vol_tol: float = 0.1, follow: bool = False,
           max_tilt: float = MAX_TILT) -> tuple[np.ndarray, np.ndarray]:
    """Raise ``text`` from the part's surface at ``point`` (flat top ``depth`` above the highest
    point under it, or ``depth`` above the surface with ``follow``): a closed manifold mesh;
    parameters and errors as for ``deboss``."""
    return _place(part_vertices, part_faces, text, point, normal, up, height, line_width, depth, flat_tol,
                  True, 0.0, vol_tol, follow, max_tilt, None)
