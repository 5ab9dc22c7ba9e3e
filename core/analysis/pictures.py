"""Displacement colour maps: one view per configuration, all on the same scale, with a colour bar."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..output.render import render_to_array, save_png, text_font, title_height
from .analyse import Result

#: Colour map stops from no displacement to the scale's maximum (blue, cyan, green, yellow, red).
STOPS = np.array([[40, 60, 200], [40, 190, 230], [60, 200, 90], [240, 220, 50], [220, 50, 40]], dtype=float)


def colour_map(values: np.ndarray, top: float) -> np.ndarray:
    """(k,) values -> (k, 3) uint8 RGB, 0 -> blue, ``top`` and above -> red."""
    t = np.clip(np.asarray(values, dtype=float) / max(top, 1e-300), 0.0, 1.0) * (len(STOPS) - 1)
    i = np.minimum(t.astype(int), len(STOPS) - 2)
    w = (t - i)[:, None]
    return ((1 - w) * STOPS[i] + w * STOPS[i + 1]).astype(np.uint8)


def render_displacements(results: Sequence[Result], path: str | Path, view: str = "iso", size: int = 420) -> Path:
    """One tile per result (its meshed surface coloured by |u|, one shared scale), titled with its
    name, volume and largest displacement, and a colour bar in mm; written atomically as PNG."""
    top = max(r.max_displacement for r in results)
    band = title_height(size)
    bar = 60
    sheet = Image.new("RGB", (size * len(results), band + size + bar), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    font = text_font(max(11, size // 26))
    for k, r in enumerate(results):
        vertices, triangles, u = r.surface
        tile = render_to_array(vertices, triangles, colour_map(u, top), view, size)
        sheet.paste(Image.fromarray(tile), (k * size, band))
        draw.text((k * size + 8, 6), f"{r.name}", fill=(30, 30, 30), font=font)
        draw.text((k * size + 8, 6 + band // 2), f"{r.volume / 1000:.1f} cm3, max {r.max_displacement:.3f} mm",
                  fill=(90, 90, 90), font=font)
    x0, x1, y = 20, sheet.width - 20, band + size + 12
    ramp = colour_map(np.linspace(0.0, top, x1 - x0), top)
    for i, c in enumerate(ramp):
        draw.line([(x0 + i, y), (x0 + i, y + 16)], fill=tuple(int(v) for v in c))
    draw.text((x0, y + 20), "0 mm", fill=(60, 60, 60), font=font)
    label = f"{top:.3f} mm  |u|"
    width = draw.textbbox((0, 0), label, font=font)[2]
    draw.text((x1 - width, y + 20), label, fill=(60, 60, 60), font=font)
    path = Path(path)
    save_png(sheet, path)
    return path
