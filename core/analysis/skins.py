"""Solid skins: the model's closed surface offset inward by a thickness, the hollow solid a
decomposition is compared with."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..geometry.solids import offset_directions, slab_between
from .bodies import Body, check_closed


def solid_skin(vertices: np.ndarray, faces: np.ndarray, thickness: float, remesh_inner: float | None = None) -> Body:
    """The hollow solid between a closed surface (n, 3) mm, (m, 3) and its inward offset by
    ``thickness`` mm (each vertex moved along its smoothed inward normal, mitred so that every face
    keeps the full thickness below its plane). ``remesh_inner`` (mm): the inner sheet remeshed
    isotropically to that edge length (where the offset crowds its triangles at sharp concave
    edges, as on CAD parts; the volume then moves a little, and is measured on the result)."""
    if not thickness > 0:
        raise ParameterError(f"a skin thickness must be > 0 mm, got {thickness!r}")
    check_closed("the model", faces)
    direction, miter = offset_directions(vertices, faces, smoothing=2.0 * thickness)
    inner = vertices + thickness * miter[:, None] * direction
    if remesh_inner is None:
        v, f = slab_between(vertices, faces, np.zeros_like(vertices), inner - vertices)
        return Body(f"skin_{thickness:g}mm", v, f, "skin")
    from ..mesh.growth_mesh import remesh

    iv, iff = remesh(inner, faces[:, ::-1], remesh_inner)
    v = np.vstack([vertices, iv])
    f = np.vstack([faces, iff + len(vertices)])
    return Body(f"skin_{thickness:g}mm", v, f, "skin",
                [f"inner sheet remeshed to {remesh_inner:g} mm edges (the offset crowded its triangles)"])


def skin_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Surface area, mm^2."""
    t = vertices[faces]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def thickness_for_volume(vertices: np.ndarray, faces: np.ndarray, volume: float) -> float:
    """The skin thickness (mm) whose solid has ``volume`` mm^3: the area's first guess, corrected
    twice by the volume the offset surface actually encloses."""
    t = volume / skin_area(vertices, faces)
    for _ in range(2):
        t *= volume / solid_skin(vertices, faces, t).volume
    return t
