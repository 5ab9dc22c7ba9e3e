"""MJF PA12, the material and process the parts are designed for (see the project's CONVENTIONS.md):
the figures a connector or a snap is sized from, and the cantilever rule for snap beams."""

from __future__ import annotations

import math

#: Elongation at break of HP 3D High Reusability PA 12 (HP datasheet, ISO 527): 20 % in XY,
#: 15 % in Z. A snap beam's print orientation is not known here, so the weaker Z value counts.
PA12_ELONGATION_AT_BREAK = 0.15
#: Permissible bending strain for snaps that are closed and opened repeatedly: a third of the Z
#: elongation at break (a quarter of the XY value), the usual safety factor for repeated snaps.
PERMISSIBLE_STRAIN = PA12_ELONGATION_AT_BREAK / 3
#: Gap between mating printed surfaces, per side, by fit (HP MJF: at least 0.4 mm for parts that
#: must fit together). A metal bolt uses ISO_273_CLEARANCE instead.
PRINTED_CLEARANCE: dict[str, float] = {"close": 0.4, "normal": 0.5, "loose": 0.6}
#: Gap per side between a metal nut / insert and its printed pocket (only the print's +-0.2 mm counts).
NUT_GAP = 0.2
#: Smallest wall (MJF PA12: 0.5 mm for short walls; 1 mm where loads are carried).
MIN_WALL = 0.5
#: Wall around load-carrying holes and pockets in the lugs.
WALL = 1.0

#: Snap-fit hook: flat top length and lead-in angle from the insertion direction.
HOOK_TOP = 0.8
LEAD_IN_DEG = 30.0


def cantilever_length(thickness: float, deflection: float) -> tuple[float, float]:
    """The shortest rectangular cantilever (mm, rounded up to 0.5 mm) of this thickness that bends
    ``deflection`` mm at its tip within PERMISSIBLE_STRAIN (eps = 1.5 t y / L^2), and its strain."""
    length = math.ceil(math.sqrt(1.5 * thickness * deflection / PERMISSIBLE_STRAIN) / 0.5 - 1e-9) * 0.5
    return length, 1.5 * thickness * deflection / length**2
