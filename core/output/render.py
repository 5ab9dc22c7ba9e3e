"""Headless rendering of a coloured triangle mesh to PNG, with Pillow only.

Orthographic cameras, painter's algorithm (faces drawn far to near with
``ImageDraw.polygon``), Lambert shading from a head light, 2x supersampling.
Everything except the polygon loop is vectorised. Lengths are millimetres; the
camera fits the mesh to each tile, so absolute size does not matter.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..atomic import atomic_write
from ..errors import ParameterError

#: Colour of the empty parts of an image, RGB.
BACKGROUND = (248, 248, 246)
#: Colour of faces when no colours are given, RGB.
DEFAULT_FACE_COLOR = (200, 200, 196)
#: Fraction of light that reaches faces turned away from the light.
AMBIENT = 0.35
#: Brightness factor of back faces drawn when ``cull_backfaces=False``.
BACK_FACE_DIM = 0.55

# Light direction in camera coordinates (right, up, towards camera), unit length.
_LIGHT = np.array([-0.25, 0.35, 1.0]) / np.linalg.norm([-0.25, 0.35, 1.0])

TITLE_COLOR = (40, 40, 40)
CAPTION_COLOR = (120, 120, 120)
RULE_COLOR = (222, 222, 218)

# Named views: the direction from the target towards the camera. Front, side and top
# follow FreeCAD: front looks at the XZ plane from -Y (X right, Z up), side ("right")
# looks at the YZ plane from +X (Y right, Z up), top looks down from +Z (X right, Y up).
VIEWS: dict[str, tuple[float, float, float]] = {
    "front": (0.0, -1.0, 0.0),
    "back": (0.0, 1.0, 0.0),
    "side": (1.0, 0.0, 0.0),
    "right": (1.0, 0.0, 0.0),
    "left": (-1.0, 0.0, 0.0),
    "top": (0.0, 0.0, 1.0),
    "bottom": (0.0, 0.0, -1.0),
    "iso": (1.0, -1.0, 1.0),
}

View = str | Sequence[float]


def camera_basis(view: View) -> np.ndarray:
    """Orthonormal camera frame ``(3, 3)``: rows right, up, towards-camera.

    ``view`` is a name from :data:`VIEWS` or a direction ``(3,)`` from the target
    towards the camera. Up is +Z projected onto the image plane (+Y when looking
    along Z).
    """
    if isinstance(view, str):
        if view not in VIEWS:
            raise ParameterError(f"unknown view {view!r}; choose one of {sorted(VIEWS)}")
        direction = np.asarray(VIEWS[view], dtype=np.float64)
    else:
        direction = np.asarray(view, dtype=np.float64).reshape(-1)
        if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not direction.any():
            raise ParameterError(f"a view direction must be 3 finite numbers, not all 0; got {view!r}")
    towards = direction / np.linalg.norm(direction)
    up = np.array([0.0, 0.0, 1.0])
    if abs(towards @ up) > 0.999:
        up = np.array([0.0, 1.0, 0.0]) * np.sign(towards[2])
    up = up - (up @ towards) * towards
    up /= np.linalg.norm(up)
    right = np.cross(up, towards)
    return np.stack([right, up, towards])


def _face_colors(
    faces: np.ndarray, vertex_colors: np.ndarray | None, face_colors: np.ndarray | None
) -> np.ndarray:
    """Colour of each face, ``(m, 3) float64`` in 0..255.

    A face takes the colour shared by at least two of its vertices, else their mean,
    so that cell boundaries stay crisp.
    """
    m = len(faces)
    if face_colors is not None:
        colors = np.asarray(face_colors, dtype=np.float64)[:, :3]
        if colors.shape != (m, 3):
            raise ParameterError(f"face_colors must have shape ({m}, 3), got {colors.shape}")
        return colors
    if vertex_colors is None:
        return np.broadcast_to(np.asarray(DEFAULT_FACE_COLOR, dtype=np.float64), (m, 3))
    c = np.asarray(vertex_colors, dtype=np.float64)[:, :3][faces]  # (m, 3, 3)
    same01 = np.all(c[:, 0] == c[:, 1], axis=1)
    same12 = np.all(c[:, 1] == c[:, 2], axis=1)
    same02 = np.all(c[:, 0] == c[:, 2], axis=1)
    out = c.mean(axis=1)
    out[same12] = c[same12, 1]
    out[same01 | same02] = c[same01 | same02, 0]
    return out


def render_to_array(
    vertices: np.ndarray,
    faces: np.ndarray,
    vertex_colors: np.ndarray | None = None,
    view: View = "iso",
    size: int = 512,
    *,
    face_colors: np.ndarray | None = None,
    cull_backfaces: bool = True,
    background: tuple[int, int, int] = BACKGROUND,
    margin: float = 0.05,
    supersample: int = 2,
) -> np.ndarray:
    """Render one orthographic view of a mesh -> ``(size, size, 3) uint8`` RGB.

    ``vertices : (n, 3) float64, mm``; ``faces : (m, 3) int``; ``vertex_colors :
    (n, 3)`` RGB 0..255 (or ``face_colors : (m, 3)``, which wins). The camera looks
    at the centre of the mesh's bounding box and fits its projection into the
    square with ``margin`` (fraction of ``size``) on each side. With
    ``cull_backfaces=False`` faces seen from behind are drawn, dimmed (open meshes).
    """
    if int(size) != size or size < 8:
        raise ParameterError(f"size must be an integer >= 8 pixels, got {size!r}")
    if int(supersample) != supersample or not 1 <= supersample <= 4:
        raise ParameterError(f"supersample must be 1..4, got {supersample!r}")
    if not 0.0 <= margin < 0.5:
        raise ParameterError(f"margin must be in [0, 0.5), got {margin!r}")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ParameterError(f"vertices must have shape (n, 3), got {vertices.shape}")
    if vertex_colors is not None and len(vertex_colors) != len(vertices):
        raise ParameterError(
            f"vertex_colors must have one row per vertex ({len(vertices)}), got {len(vertex_colors)}"
        )
    big = int(size) * int(supersample)
    image = Image.new("RGB", (big, big), tuple(int(c) for c in background))
    if len(faces) and len(vertices):
        colors = _face_colors(faces, vertex_colors, face_colors)
        _draw_faces(ImageDraw.Draw(image), vertices, faces, colors, view, big, margin, cull_backfaces)
    if supersample > 1:
        image = image.resize((int(size), int(size)), Image.Resampling.LANCZOS)
    return np.asarray(image, dtype=np.uint8).copy()


def _draw_faces(
    draw: ImageDraw.ImageDraw,
    vertices: np.ndarray,
    faces: np.ndarray,
    colors: np.ndarray,
    view: View,
    pixels: int,
    margin: float,
    cull_backfaces: bool,
) -> None:
    """Project, shade, depth-sort and draw ``faces`` on a ``pixels``-square image."""
    basis = camera_basis(view)
    used = np.unique(faces)
    centre = 0.5 * (vertices[used].min(axis=0) + vertices[used].max(axis=0))
    cam = (vertices - centre) @ basis.T  # (n, 3): right, up, towards camera
    lo, hi = cam[used, :2].min(axis=0), cam[used, :2].max(axis=0)
    extent = max(float((hi - lo).max()), 1e-12)
    scale = pixels * (1.0 - 2.0 * margin) / extent
    mid = 0.5 * (lo + hi)
    # Pixel coordinates: x to the right, y downwards; (0, 0) is a pixel's corner.
    px = np.empty((len(vertices), 2))
    px[:, 0] = pixels / 2 + (cam[:, 0] - mid[0]) * scale
    px[:, 1] = pixels / 2 - (cam[:, 1] - mid[1]) * scale

    tri = cam[faces]  # (m, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    facing = normal[:, 2] / np.where(length > 0, length, 1.0)  # cos(angle to camera)
    keep = length > 0
    if cull_backfaces:
        keep &= facing > 0
    # Lambert term plus ambient; the light sits near the camera, a little above and to
    # the left, so that relief reads. Back faces (open meshes) are lit as seen, dimmed.
    unit = normal / np.where(length > 0, length, 1.0)[:, None]
    lambert = unit @ _LIGHT
    lambert = np.where(facing < 0, -lambert, lambert)
    light = AMBIENT + (1.0 - AMBIENT) * np.clip(lambert, 0.0, 1.0)
    light = np.where(facing < 0, light * BACK_FACE_DIM, light)

    index = np.flatnonzero(keep)
    depth = tri[index, :, 2].mean(axis=1)
    index = index[np.argsort(depth, kind="stable")]  # far to near
    shaded = np.clip(colors[index] * light[index, None], 0, 255).round().astype(np.int64)
    # Packed 0xBBGGRR ints: Pillow takes them as RGB ink, and they are cheap to pass.
    ink = (shaded[:, 0] | (shaded[:, 1] << 8) | (shaded[:, 2] << 16)).tolist()
    xy = px[faces[index]].reshape(-1, 6).tolist()
    polygon = draw.polygon
    for corners, fill in zip(xy, ink):
        polygon(corners, fill=fill)


def _grid(n: int) -> tuple[int, int]:
    """Columns and rows of a near-square grid for ``n`` tiles."""
    cols = max(1, math.ceil(math.sqrt(n)))
    return cols, max(1, math.ceil(n / cols))


def text_font(pixels: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    """Pillow's built-in font at about ``pixels`` high (bitmap fallback without FreeType)."""
    try:
        return ImageFont.load_default(size=pixels)
    except (TypeError, OSError, ImportError):  # Pillow < 10.1 or no FreeType
        return ImageFont.load_default()


def title_height(size: int) -> int:
    """Height in pixels of the title band of a sheet of ``size``-pixel tiles."""
    return max(16, int(round(size * 0.09)))


def render_views(
    vertices: np.ndarray,
    faces: np.ndarray,
    vertex_colors: np.ndarray | None,
    path: str | os.PathLike[str],
    views: Sequence[View] = ("front", "side", "top", "iso"),
    size: int = 512,
    title: str | None = None,
    *,
    face_colors: np.ndarray | None = None,
    cull_backfaces: bool = True,
    captions: bool = True,
) -> pathlib.Path:
    """Render ``views`` of a mesh as ``size``-pixel tiles in a grid and save a PNG.

    Tiles abut in a near-square grid (four views: 2x2, so ``2*size`` square); a
    ``title`` adds a band of :func:`title_height` pixels along the top. Arrays as in
    :func:`render_to_array`. The file is written atomically (temporary file in the
    same folder, then ``os.replace``). Returns the path written.
    """
    views = list(views)
    if not views:
        raise ParameterError("views must name at least one view")
    path = pathlib.Path(path)
    cols, rows = _grid(len(views))
    band = title_height(size) if title else 0
    width, height = cols * size, band + rows * size
    sheet = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    caption_font = text_font(max(10, size // 28))
    for k, view in enumerate(views):
        tile = render_to_array(
            vertices, faces, vertex_colors, view, size,
            face_colors=face_colors, cull_backfaces=cull_backfaces,
        )
        x, y = (k % cols) * size, band + (k // cols) * size
        sheet.paste(Image.fromarray(tile), (x, y))
        if captions:
            name = view if isinstance(view, str) else "(" + ", ".join(f"{c:g}" for c in view) + ")"
            draw.text((x + size // 40, y + size // 50), name, fill=CAPTION_COLOR, font=caption_font)
    for c in range(1, cols):  # thin rules between tiles
        draw.line([(c * size, band), (c * size, height)], fill=RULE_COLOR, width=1)
    for r in range(rows + (1 if band else 0)):
        if r or band:
            draw.line([(0, band + r * size), (width, band + r * size)], fill=RULE_COLOR, width=1)
    if title:
        font = text_font(max(12, int(band * 0.55)))
        left, top, right, bottom = draw.textbbox((0, 0), title, font=font)
        draw.text(
            ((width - (right - left)) / 2 - left, (band - (bottom - top)) / 2 - top),
            title, fill=TITLE_COLOR, font=font,
        )
    save_png(sheet, path)
    return path


def save_png(image: Image.Image, path: pathlib.Path) -> None:
    """Write ``image`` as PNG to ``path`` via a temporary file in the same folder."""
    with atomic_write(path, "wb") as handle:
        os.fchmod(handle.fileno(), 0o644)  # mkstemp creates 0600
        image.save(handle, format="PNG")
