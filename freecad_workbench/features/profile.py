"""The inlay-step profile: the staircase's cross-section as cadquery solids (FreeCAD adapter).

A Decomposition shows, next to its model, a short extrusion of the section across a border that
its parameters make: the skeleton band (``Border`` wide at the surface) with its steps reaching
``Inlay`` further under the shells on each side and going ``Rise`` deeper each, and the shell on
either side (``Shell`` thick, ``Clearance`` away). It is the profile every border of the model
gets (where the surface is tight the engine compresses the steps; the part meshes show that);
changing a parameter and recomputing updates it.

Section coordinates: x across the border from its middle, y up (0 at the outer surface, depths
negative), mm. Built with cadquery (no FreeCAD import here), returned as BREP text.
"""

from __future__ import annotations

import io
from typing import Dict, List, Tuple

EXTRUSION = 10.0  # mm: how long a piece of border the profile shows
SHELL_SHOWN = 4.0  # mm of shell shown beyond the deepest step


def section(params) -> Tuple[List[Tuple[float, float]], List[Tuple[float, float, float, float]]]:
    """The skeleton's section polygon (x, y mm; its last point joins its first) and the shells'
    rectangles (x0, x1, y0, y1) for ``core.decomposition.parts.DecomposeParams`` ``params``."""
    from core.decomposition.parts import SHELL_MARGIN

    half = params.border / 2
    t, c, r, inlay, k = params.shell, params.clearance, params.rise, params.inlay, params.n_steps
    if k == 0:  # the mould variant: a plain band, shells beside it
        right = [(half, 0.0), (half, -params.depth)]
        reach = half
    else:
        right = [(half, 0.0), (half, -(t + c))]
        for step in range(1, k + 1):
            x = half + step * inlay
            right += [(x, -(t + (step - 1) * r + c)), (x, -(t + step * r + c))]
        reach = half + k * inlay
    polygon = right + [(-x, y) for x, y in reversed(right)]  # down the right, back up the left
    edge = half + c + SHELL_MARGIN
    shells = [(edge, reach + SHELL_SHOWN, -t, 0.0), (-(reach + SHELL_SHOWN), -edge, -t, 0.0)]
    return polygon, shells


def profile_breps(params) -> Dict[str, str]:
    """BREP text of the profile's solids, ``skeleton`` and ``shell_left`` / ``shell_right``,
    extruded ``EXTRUSION`` mm along z from z = 0 (section in the xy plane)."""
    import cadquery as cq

    polygon, shells = section(params)
    out = {"skeleton": _brep(cq.Workplane("XY").polyline(polygon).close().extrude(EXTRUSION).val())}
    for name, (x0, x1, y0, y1) in zip(("shell_right", "shell_left"), shells):
        box = cq.Solid.makeBox(x1 - x0, y1 - y0, EXTRUSION, pnt=cq.Vector(x0, y0, 0.0))
        out[name] = _brep(box)
    return out


def _brep(shape) -> str:
    buf = io.BytesIO()
    shape.exportBrep(buf)
    return buf.getvalue().decode("utf-8")
