"""Connectors that join two skeleton pieces across a planar cut: bolts, snap-fits and pins.

Every connector is built in a local *cut frame* (all lengths in mm):

- origin : a point on the cut plane, on the *inner* edge of the cut face (where the skeleton band
  meets the hollow inside of the model);
- +z : the cut plane's normal, pointing from part A into part B;
- +y : in the cut plane, towards the outer (visible) surface of the model: the band occupies
  y in [0, depth] on the face, the inside of the model is y < 0;
- +x = y cross z, along the face's inner edge.

Connectors stay on the inner side: bolt lugs hang below the band (y < 0), the snap beam runs
under part B's inner face, pins sit in the band as low as their walls allow.

A builder returns a ``ConnectorGeometry``: triangle meshes to union into / subtract from each part
(``add_a``, ``cut_a``, ``add_b``, ``cut_b``), parts printed separately (``loose``), bought parts as
reference solids (``hardware``: bolt, nut), the region of the cut face it needs, the axes used for
the alignment check and metadata (bolt length, hole diameters, beam strain...). ``place`` moves it
into world coordinates with a 4x4 frame (columns x, y, z, origin: see ``cut_frame``),
``join_connector`` applies it to a part with manifold3d booleans and ``connector_checks.check_connector`` checks
alignment, wall to the outer surface and collisions. ``connector_breps`` exports the same solids
as BREP text for FreeCAD (``Part.Shape().importBrepFromString(text)``).

cadquery (solids) and manifold3d (booleans, checks) are imported inside the functions that use
them; ``parse_connector``, ``connector_dimensions`` and ``fits_on_face`` need neither.

Fits, MJF PA12 (see the project's CONVENTIONS.md): printed surfaces that mate keep a gap of at least 0.4 mm
(HP's guideline for assembled Multi Jet Fusion parts: about +-0.2 mm per part); a metal bolt in a
printed hole uses the ISO 273 clearance holes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Sequence

import numpy as np

from ..errors import ParameterError, TesseraError
from ..geometry.cad import EMPTY, TriMesh, box, brep_texts, check_frame, cylinder, from_manifold, fuse, move, require_manifold, tessellate_shape, to_manifold
from ..geometry.pa12 import HOOK_TOP, LEAD_IN_DEG, MIN_WALL, NUT_GAP, PERMISSIBLE_STRAIN, PRINTED_CLEARANCE, WALL, cantilever_length

# --- standard dimensions (mm) -------------------------------------------------------------------

#: ISO 273 clearance holes for metric bolts: (close = fine, normal = medium, loose = coarse).
ISO_273_CLEARANCE: dict[str, tuple[float, float, float]] = {
    "M2": (2.2, 2.4, 2.6),
    "M2.5": (2.7, 2.9, 3.1),
    "M3": (3.2, 3.4, 3.6),
    "M4": (4.3, 4.5, 4.8),
    "M5": (5.3, 5.5, 5.8),
}
#: ISO 4032 hexagon nuts (style 1): (width across flats s, maximum thickness m).
ISO_4032_NUT: dict[str, tuple[float, float]] = {
    "M2": (4.0, 1.6),
    "M2.5": (5.0, 2.0),
    "M3": (5.5, 2.4),
    "M4": (7.0, 3.2),
    "M5": (8.0, 4.7),
}
#: ISO 4762 socket head cap screws: (maximum head diameter dk, head height k).
ISO_4762_HEAD: dict[str, tuple[float, float]] = {
    "M2": (3.8, 2.0),
    "M2.5": (4.5, 2.5),
    "M3": (5.5, 3.0),
    "M4": (7.0, 4.0),
    "M5": (8.5, 5.0),
}
#: ISO 261 coarse thread pitch.
ISO_261_PITCH: dict[str, float] = {"M2": 0.4, "M2.5": 0.45, "M3": 0.5, "M4": 0.7, "M5": 0.8}
#: ISO 4762 preferred nominal lengths.
ISO_4762_LENGTHS: tuple[float, ...] = (3, 4, 5, 6, 8, 10, 12, 16, 20, 25, 30, 35, 40, 45, 50, 55, 60, 65, 70, 80)
#: Typical brass heat-set inserts, "standard" length (CNC Kitchen / ruthex class): (hole diameter,
#: insert length). Vendors differ: check the datasheet of the insert you buy.
HEAT_SET_INSERT: dict[str, tuple[float, float]] = {
    "M2": (3.2, 3.0),
    "M2.5": (3.6, 4.0),
    "M3": (4.0, 5.7),
    "M4": (5.6, 8.1),
    "M5": (6.4, 9.5),
}

# --- design figures of the connectors (the material's own: core.geometry.pa12) -----------------

#: How far lugs and snap roots reach into the band to fuse with it.
LUG_OVERLAP = 1.0
#: Crush ribs on printed pins: they reach this far into the hole wall, making a push fit despite
#: the printed clearance (the ribs deform on insertion).
RIB_INTERFERENCE = 0.2
RIB_WIDTH = 0.6
RIB_COUNT = 3
#: Length of the snap beam's root block under part A.
SNAP_ROOT = 3.0
_EXTRA = 0.5  # cutters reach past the faces they open, for clean booleans

KINDS = ("bolt", "snap", "pin", "none")
FITS = ("close", "normal", "loose")
RETENTIONS = ("nut", "insert")
PIN_MODES = ("boss", "separate")
PIN_DIAMETERS = (1.5, 6.0)


# --- specs ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ConnectorSpec:
    """What to put across a cut.

    kind : 'bolt' | 'snap' | 'pin' | 'none'.
    size : bolts 'M2', 'M2.5', 'M3', 'M4', 'M5' (default M3); pins the diameter in mm as text
        (default '2');
        empty for snap and none.
    fit : 'close' | 'normal' | 'loose'; bolts: ISO 273 fine/medium/coarse holes (default normal);
        snaps and pins: printed gap 0.4/0.5/0.6 mm per side (default close = HP's minimum).
    retention : bolts: 'nut' (ISO 4032 hex nut pocket in B) or 'insert' (heat-set insert hole).
    pin_mode : pins: 'boss' (printed on A) or 'separate' (printed apart, holes in A and B).
    beam_thickness, undercut, beam_width : snap beam thickness t >= 1, hook undercut y in
        [0.5, 1.5] and beam width (mm); the beam length follows from the strain rule.
    """

    kind: str
    size: str = ""
    fit: str = ""
    retention: str = "nut"
    pin_mode: str = "boss"
    beam_thickness: float = 1.2
    undercut: float = 0.8
    beam_width: float = 3.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParameterError(f"unknown connector kind {self.kind!r}: use one of {', '.join(KINDS)} "
                                 "(e.g. 'bolt:M3', 'snap', 'pin', 'none')")
        fit = self.fit or ("normal" if self.kind == "bolt" else "close")
        if fit not in FITS:
            raise ParameterError(f"unknown fit {self.fit!r}: use one of {', '.join(FITS)}")
        object.__setattr__(self, "fit", fit)
        if self.kind == "bolt":
            size = self.size or "M3"
            if size not in ISO_273_CLEARANCE:
                raise ParameterError(f"unsupported bolt size {self.size!r}: use one of "
                                     f"{', '.join(ISO_273_CLEARANCE)} (e.g. 'bolt:M3')")
            object.__setattr__(self, "size", size)
            if self.retention not in RETENTIONS:
                raise ParameterError(f"unknown bolt retention {self.retention!r}: use one of {', '.join(RETENTIONS)}")
        elif self.kind == "pin":
            text = self.size or "2"
            try:
                d = float(text)
            except ValueError:
                raise ParameterError(f"pin size must be a diameter in mm (e.g. 'pin:2'), got {self.size!r}") from None
            if not PIN_DIAMETERS[0] <= d <= PIN_DIAMETERS[1]:
                raise ParameterError(f"pin diameter {d:g} mm is out of range: use {PIN_DIAMETERS[0]:g} to "
                                     f"{PIN_DIAMETERS[1]:g} mm")
            object.__setattr__(self, "size", f"{d:g}")
            if self.pin_mode not in PIN_MODES:
                raise ParameterError(f"unknown pin mode {self.pin_mode!r}: use one of {', '.join(PIN_MODES)}")
        elif self.size:
            raise ParameterError(f"a {self.kind} connector takes no size, got {self.size!r}")
        if self.kind == "snap":
            if self.beam_thickness < 1.0:
                raise ParameterError(f"snap beam thickness {self.beam_thickness:g} mm is too thin: use >= 1 mm")
            if not 0.5 <= self.undercut <= 1.5:
                raise ParameterError(f"snap undercut {self.undercut:g} mm is out of range: use 0.5 to 1.5 mm")
            if self.beam_width < 1.0:
                raise ParameterError(f"snap beam width {self.beam_width:g} mm is too narrow: use >= 1 mm")

    @property
    def text(self) -> str:
        """The spec as parse_connector reads it, e.g. 'bolt:M3:normal:nut'."""
        if self.kind == "bolt":
            return f"bolt:{self.size}:{self.fit}:{self.retention}"
        if self.kind == "pin":
            return f"pin:{self.size}:{self.fit}:{self.pin_mode}"
        if self.kind == "snap":
            return f"snap:{self.fit}"
        return "none"


def parse_connector(text: str | ConnectorSpec) -> ConnectorSpec:
    """'kind[:size][:fit][:option]' -> ConnectorSpec, e.g. 'bolt:M3', 'bolt:M4:loose:insert',
    'snap', 'snap:normal', 'pin', 'pin:3:separate', 'none'. Raises ParameterError listing what is allowed."""
    if isinstance(text, ConnectorSpec):
        return text
    tokens = [t.strip() for t in str(text).strip().split(":")]
    kind = tokens[0].lower()
    if kind not in KINDS:
        raise ParameterError(f"unknown connector {text!r}: use one of {', '.join(KINDS)} "
                             "(e.g. 'bolt:M3', 'bolt:M5:loose:insert', 'snap', 'pin:2', 'none')")
    args: dict[str, str] = {}
    for tok in tokens[1:]:
        low = tok.lower()
        if low in FITS:
            args["fit"] = low
        elif kind == "bolt" and low in RETENTIONS:
            args["retention"] = low
        elif kind == "pin" and low in PIN_MODES:
            args["pin_mode"] = low
        elif kind in ("bolt", "pin") and "size" not in args and tok:
            args["size"] = tok.upper() if kind == "bolt" else tok
        else:
            options = list(FITS) + (list(RETENTIONS) if kind == "bolt" else list(PIN_MODES) if kind == "pin" else [])
            raise ParameterError(f"unknown option {tok!r} in connector {text!r}: a {kind} takes "
                                 + ("a size and " if kind in ("bolt", "pin") else "") + ", ".join(options))
    return ConnectorSpec(kind, **args)


# --- dimensions (pure arithmetic, no CAD) -------------------------------------------------------

def _standard_length(minimum: float) -> float:
    for length in ISO_4762_LENGTHS:
        if length >= minimum - 1e-9:
            return float(length)
    raise ParameterError(f"a bolt of {minimum:.1f} mm is longer than the table ({ISO_4762_LENGTHS[-1]} mm)")


def connector_dimensions(spec: ConnectorSpec | str) -> dict:
    """Every dimension of a connector (mm), in the cut frame; no CAD kernel needed.

    Always present: 'needs' (xmin, xmax, ymin, ymax), the part of the cut face that must be the
    part's own material (with walls); 'bbox' (xmin, xmax, ymin, ymax), everything the connector
    occupies on the cut plane; 'axis' (x, y) where the bolt / pin / insertion axis crosses the plane.
    """
    spec = parse_connector(spec)
    if spec.kind == "bolt":
        return _bolt_dimensions(spec)
    if spec.kind == "pin":
        return _pin_dimensions(spec)
    if spec.kind == "snap":
        return _snap_dimensions(spec)
    return {"needs": (0.0, 0.0, 0.0, 0.0), "bbox": (0.0, 0.0, 0.0, 0.0), "axis": (0.0, 0.0)}


def _bolt_dimensions(spec: ConnectorSpec) -> dict:
    size = spec.size
    d = float(size[1:])
    hole = ISO_273_CLEARANCE[size][FITS.index(spec.fit)]
    s, m = ISO_4032_NUT[size]
    dk, k = ISO_4762_HEAD[size]
    pitch = ISO_261_PITCH[size]
    plate = max(3.0, 1.2 * d)                       # lug plate under the head, and B's floor
    if spec.retention == "nut":
        pocket_s = s + 2 * NUT_GAP
        pocket_w, pocket_h = pocket_s, pocket_s / math.cos(math.pi / 6)   # flats parallel to y
        pocket_depth = m + 2 * NUT_GAP
        engage = m + 2 * pitch                      # through the nut and two threads beyond
    else:
        ins_d, ins_len = HEAT_SET_INSERT[size]
        pocket_s = ins_d
        pocket_w = pocket_h = ins_d
        pocket_depth = ins_len
        engage = ins_len
    half_x = max(dk, pocket_w) / 2 + WALL
    half_y = max(dk, pocket_h) / 2 + WALL
    y_axis = -half_y
    t_a, t_b = plate, plate + pocket_depth
    length_min = t_a + plate + engage
    length = _standard_length(length_min)
    return {
        "d": d, "hole_diameter": hole, "radial_clearance": (hole - d) / 2, "diametral_clearance": hole - d,
        "nut_s": s, "nut_m": m, "head_diameter": dk, "head_height": k, "pitch": pitch,
        "pocket_s": pocket_s, "pocket_height": pocket_h, "pocket_depth": pocket_depth,
        "lug_half_width": half_x, "lug_bottom": y_axis - half_y, "lug_a_thickness": t_a,
        "lug_b_thickness": t_b, "floor": plate, "y_axis": y_axis,
        "bolt_length_min": length_min, "bolt_length": length, "bolt_tip_z": length - t_a,
        "bolt_protrusion": length - t_a - t_b,
        "bolt": f"ISO 4762 {size}x{length:g} socket head cap screw",
        "nut": (f"ISO 4032 {size} hex nut" if spec.retention == "nut"
                else f"{size} heat-set insert, hole {HEAT_SET_INSERT[size][0]:g} x {HEAT_SET_INSERT[size][1]:g} mm"),
        "needs": (-half_x, half_x, 0.0, LUG_OVERLAP),
        "bbox": (-half_x, half_x, y_axis - half_y, LUG_OVERLAP),
        "axis": (0.0, y_axis),
    }


def _pin_dimensions(spec: ConnectorSpec) -> dict:
    d = float(spec.size)
    gap = PRINTED_CLEARANCE[spec.fit]
    r_hole = d / 2 + gap
    y_axis = r_hole + MIN_WALL
    engage = max(3.0, 1.5 * d)
    reach = r_hole + MIN_WALL
    rib_len = engage - 0.6
    return {
        "d": d, "hole_diameter": 2 * r_hole, "radial_clearance": gap, "engagement": engage,
        "hole_depth": engage + gap, "y_axis": y_axis, "pin_length": engage if spec.pin_mode == "boss" else 2 * engage,
        "rib_interference": RIB_INTERFERENCE, "rib_count": RIB_COUNT,
        # designed contact: the flat-tipped ribs' overlap with one hole wall (mm^3)
        "rib_contact_volume": RIB_COUNT * RIB_WIDTH * rib_len * (RIB_INTERFERENCE + (RIB_WIDTH / 2) ** 2 / (6 * r_hole)),
        "needs": (-reach, reach, 0.0, 2 * reach),
        "bbox": (-reach, reach, 0.0, 2 * reach),
        "axis": (0.0, y_axis),
    }


def _snap_dimensions(spec: ConnectorSpec) -> dict:
    t, y, b = spec.beam_thickness, spec.undercut, spec.beam_width
    gap = PRINTED_CLEARANCE[spec.fit]
    length, strain = cantilever_length(t, y)
    ramp = (y + gap) / math.tan(math.radians(LEAD_IN_DEG))
    hook_len = HOOK_TOP + ramp
    notch = (-(b / 2 + gap), b / 2 + gap, length - gap, length + hook_len + gap, y + gap)
    reach = b / 2 + gap + MIN_WALL
    return {
        "beam_thickness": t, "undercut": y, "deflection": y, "beam_width": b, "beam_length": length,
        "strain": strain, "permissible_strain": PERMISSIBLE_STRAIN, "clearance": gap, "hook_length": hook_len,
        "ramp_length": ramp, "notch": notch, "root_length": SNAP_ROOT,
        "release": "press the hook towards the inside of the model (-y) through the notch in B",
        "needs": (-reach, reach, 0.0, max(y + gap + MIN_WALL, LUG_OVERLAP)),
        "bbox": (-reach, reach, -(gap + t), y + gap + MIN_WALL),
        "axis": (0.0, 0.0),
    }


# --- the cut face ----------------------------------------------------------------------------------

def _inside_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule. points (n, 2), polygon (k, 2) -> (n,) bool."""
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.count_nonzero(crosses & (x < xc), axis=1) % 2) == 1


def fits_on_face(face, spec: ConnectorSpec | str) -> tuple[bool, str]:
    """Does the connector fit on this cut face?

    face : the face polygon (k, 2) in cut-frame (x, y) coordinates (the connector's origin at
        (0, 0), the band above y = 0), or (width, depth): a rectangle x in [-width/2, width/2],
        y in [0, depth].
    returns : (fits, reason); reason says what is missing and what to do.
    """
    spec = parse_connector(spec)
    if spec.kind == "none":
        return True, "no connector"
    arr = np.asarray(face, dtype=float)
    if arr.shape == (2,):
        w, h = arr
        polygon = np.array([[-w / 2, 0], [w / 2, 0], [w / 2, h], [-w / 2, h]])
    elif arr.ndim == 2 and arr.shape[1] == 2 and len(arr) >= 3:
        polygon = arr
    else:
        raise ParameterError(f"face must be a polygon (k, 2) or (width, depth), got shape {arr.shape}")
    x0, x1, y0, y1 = connector_dimensions(spec)["needs"]
    e = 1e-3
    x0, x1, y0, y1 = x0 + e, x1 - e, y0 + e, y1 - e
    n = max(2, int(max(x1 - x0, y1 - y0) / 0.05) + 1)
    tx, ty = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
    ring = np.concatenate([np.c_[tx, np.full(n, y0)], np.c_[tx, np.full(n, y1)],
                           np.c_[np.full(n, x0), ty], np.c_[np.full(n, x1), ty]])
    inside = _inside_polygon(ring, polygon).all()
    poked = ((polygon[:, 0] > x0) & (polygon[:, 0] < x1) & (polygon[:, 1] > y0) & (polygon[:, 1] < y1)).any()
    if inside and not poked:
        return True, f"{spec.text} fits"
    fw, fh = np.ptp(polygon[:, 0]), np.ptp(polygon[:, 1])
    return False, (f"{spec.text} needs {x1 - x0 + 2 * e:.1f} x {y1 - y0 + 2 * e:.1f} mm of the cut face "
                   f"(x {x0 - e:.2f}..{x1 + e:.2f}, y {y0 - e:.2f}..{y1 + e:.2f} mm in the cut frame) but the face "
                   f"is {fw:.1f} x {fh:.1f} mm there; use a smaller connector, move the connector or the cut "
                   "to a wider spot, or choose another kind")


# --- geometry --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ConnectorGeometry:
    """A connector's solids, in the cut frame (``frame`` = identity) or placed in world coordinates.

    add_a, cut_a, add_b, cut_b : solids to union into / subtract from part A and part B (any may
        be empty; apply the adds first, then the cuts).
    loose : parts printed separately, as assembled (a 'pin' in 'separate' mode).
    hardware : bought parts as reference solids, as assembled ('bolt' with its head, 'nut').
    face_bbox : (xmin, xmax, ymin, ymax) mm, what the connector occupies on the cut plane.
    face_needs : (xmin, xmax, ymin, ymax) mm, the part of the cut face that must be part material.
    axis_a, axis_b : (2, 3) point on the cut plane and unit direction of A's pin / bolt / hook
        axis and of B's hole / catch axis.
    frame : (4, 4) where the cut frame was placed.
    metadata : dimensions and notes (see connector_dimensions), e.g. 'bolt_length', 'hole_diameter'.
    """

    spec: ConnectorSpec
    add_a: TriMesh
    cut_a: TriMesh
    add_b: TriMesh
    cut_b: TriMesh
    loose: dict[str, TriMesh] = field(default_factory=dict)
    hardware: dict[str, TriMesh] = field(default_factory=dict)
    face_bbox: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    face_needs: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    axis_a: np.ndarray = field(default_factory=lambda: np.array([[0.0, 0, 0], [0, 0, 1]]))
    axis_b: np.ndarray = field(default_factory=lambda: np.array([[0.0, 0, 0], [0, 0, 1]]))
    frame: np.ndarray = field(default_factory=lambda: np.eye(4))
    metadata: dict = field(default_factory=dict)

    def solids(self) -> dict[str, TriMesh]:
        """All non-empty solids by name ('add_a', ..., 'loose:pin', 'hardware:bolt')."""
        out = {k: getattr(self, k) for k in ("add_a", "cut_a", "add_b", "cut_b")}
        out.update({f"loose:{k}": v for k, v in self.loose.items()})
        out.update({f"hardware:{k}": v for k, v in self.hardware.items()})
        return {k: v for k, v in out.items() if not v.empty}


def _bolt_shapes(spec: ConnectorSpec, dim: dict) -> dict:
    import cadquery as cq

    hx, yb, ya = dim["lug_half_width"], dim["lug_bottom"], dim["y_axis"]
    ta, tb, floor = dim["lug_a_thickness"], dim["lug_b_thickness"], dim["floor"]
    r = dim["hole_diameter"] / 2
    lug_a = box(-hx, hx, yb, LUG_OVERLAP, -ta, 0.0)
    lug_b = box(-hx, hx, yb, LUG_OVERLAP, 0.0, tb)
    hole_a = cylinder(r, ya, -ta - _EXTRA, _EXTRA)
    hole_b = cylinder(r, ya, -_EXTRA, tb + _EXTRA)
    top = tb + _EXTRA
    if spec.retention == "nut":
        rr = dim["pocket_height"] / 2                  # circumradius; vertices on +-y, flats parallel to y
        pts = [(rr * math.cos(math.radians(90 + 60 * i)), ya + rr * math.sin(math.radians(90 + 60 * i)))
               for i in range(6)]
        pocket = cq.Workplane("XY", origin=(0, 0, floor)).polyline(pts).close().extrude(top - floor).val()
    else:
        pocket = cylinder(dim["pocket_s"] / 2, ya, floor, top)
    d, dk, k, length = dim["d"], dim["head_diameter"], dim["head_height"], dim["bolt_length"]
    bolt = fuse(cylinder(d / 2, ya, -ta, length - ta), cylinder(dk / 2, ya, -ta - k, -ta))
    shapes = {"add_a": lug_a, "cut_a": hole_a, "add_b": lug_b, "cut_b": fuse(hole_b, pocket),
              "hardware:bolt": bolt}
    if spec.retention == "nut":
        s, m = dim["nut_s"], dim["nut_m"]
        rn = s / math.sqrt(3)
        pts = [(rn * math.cos(math.radians(90 + 60 * i)), ya + rn * math.sin(math.radians(90 + 60 * i)))
               for i in range(6)]
        hole = cylinder(d / 2, ya, floor - 1, floor + m + 1)
        shapes["hardware:nut"] = (cq.Workplane("XY", origin=(0, 0, floor)).polyline(pts).close()
                                  .extrude(m).val().cut(hole).clean())
    return shapes


def _pin_shapes(spec: ConnectorSpec, dim: dict) -> dict:
    import cadquery as cq

    r, ya, e = dim["d"] / 2, dim["y_axis"], dim["engagement"]
    r_hole = dim["hole_diameter"] / 2
    chamfer = min(0.3, r / 3)

    def ribs(z0: float, z1: float):
        out = []
        for i in range(RIB_COUNT):
            rib = box(r - 0.1, r_hole + RIB_INTERFERENCE, ya - RIB_WIDTH / 2, ya + RIB_WIDTH / 2, z0, z1)
            out.append(rib.rotate(cq.Vector(0, ya, 0), cq.Vector(0, ya, 1), 30 + 120 * i))
        return out

    if spec.pin_mode == "boss":
        core = (cq.Workplane("XY", origin=(0, ya, -_EXTRA)).circle(r).extrude(e + _EXTRA)
                .faces(">Z").chamfer(chamfer).val())
        pin = fuse(core, *ribs(0.0, e - 0.6))
        return {"add_a": pin, "cut_b": cylinder(r_hole, ya, -_EXTRA, dim["hole_depth"])}
    core = (cq.Workplane("XY", origin=(0, ya, -e)).circle(r).extrude(2 * e)
            .faces(">Z or <Z").chamfer(chamfer).val())
    pin = fuse(core, *ribs(-e + 0.6, e - 0.6))
    return {"cut_a": cylinder(r_hole, ya, -dim["hole_depth"], _EXTRA),
            "cut_b": cylinder(r_hole, ya, -_EXTRA, dim["hole_depth"]), "loose:pin": pin}


def _snap_shapes(spec: ConnectorSpec, dim: dict) -> dict:
    import cadquery as cq

    t, y, b, g = dim["beam_thickness"], dim["undercut"], dim["beam_width"], dim["clearance"]
    length, hook_len = dim["beam_length"], dim["hook_length"]
    end = length + hook_len
    root = box(-b / 2, b / 2, -g - t, LUG_OVERLAP, -SNAP_ROOT, 0.0)
    beam = box(-b / 2, b / 2, -g - t, -g, -SNAP_ROOT / 2, end)
    # hook profile in the (y, z) plane, extruded along x over the beam width
    yb = -g - t / 2
    profile = [(yb, length), (y, length), (y, length + HOOK_TOP), (-g, end), (yb, end)]
    hook = cq.Workplane("YZ", origin=(-b / 2, 0, 0)).polyline(profile).close().extrude(b).val()
    x0, x1, z0, z1, ytop = dim["notch"]
    notch = box(x0, x1, -1.0, ytop, z0, z1)
    return {"add_a": fuse(root, beam, hook), "cut_b": notch}


def _shapes(spec: ConnectorSpec) -> tuple[dict, dict]:
    """The cadquery solids of a connector in the cut frame, by name, and its dimensions."""
    dim = connector_dimensions(spec)
    if spec.kind == "none":
        return {}, dim
    try:
        import cadquery  # noqa: F401
    except ImportError as exc:
        raise TesseraError("building connectors needs cadquery: pip install cadquery") from exc
    builder = {"bolt": _bolt_shapes, "pin": _pin_shapes, "snap": _snap_shapes}[spec.kind]
    return builder(spec, dim), dim


@lru_cache(maxsize=64)
def _build_cached(spec: ConnectorSpec) -> ConnectorGeometry:
    shapes, dim = _shapes(spec)
    meshes = {name: tessellate_shape(s, name) for name, s in shapes.items()}
    for m in meshes.values():
        m.vertices.flags.writeable = False
        m.faces.flags.writeable = False
    ax, ay = dim["axis"]
    axis = np.array([[ax, ay, 0.0], [0.0, 0.0, 1.0]])
    axis.flags.writeable = False
    metadata = {k: v for k, v in dim.items() if k not in ("needs", "bbox", "axis")}
    metadata["spec"] = spec.text
    return ConnectorGeometry(
        spec=spec,
        add_a=meshes.get("add_a", EMPTY), cut_a=meshes.get("cut_a", EMPTY),
        add_b=meshes.get("add_b", EMPTY), cut_b=meshes.get("cut_b", EMPTY),
        loose={k[6:]: v for k, v in meshes.items() if k.startswith("loose:")},
        hardware={k[9:]: v for k, v in meshes.items() if k.startswith("hardware:")},
        face_bbox=tuple(dim["bbox"]), face_needs=tuple(dim["needs"]),
        axis_a=axis, axis_b=axis, metadata=metadata,
    )


def build_connector(spec: ConnectorSpec | str) -> ConnectorGeometry:
    """The connector's solids in the cut frame (cached per spec; arrays are read-only)."""
    return _build_cached(parse_connector(spec))


def cut_frame(origin, normal, up) -> np.ndarray:
    """(4, 4) cut frame: columns x, y, z, origin. normal : the cut plane's normal from A to B;
    up : towards the outer surface (projected into the plane)."""
    o, n, u = (np.asarray(a, dtype=float).reshape(3) for a in (origin, normal, up))
    nn = np.linalg.norm(n)
    if nn == 0:
        raise ParameterError("the cut normal is zero")
    z = n / nn
    y = u - (u @ z) * z
    if np.linalg.norm(y) < 1e-9 * max(1.0, np.linalg.norm(u)):
        raise ParameterError("the 'up' direction is parallel to the cut normal: give a direction in the cut plane")
    y /= np.linalg.norm(y)
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3] = np.cross(y, z), y, z, o
    return frame


def place(geometry: ConnectorGeometry, frame) -> ConnectorGeometry:
    """The connector moved by a rigid (4, 4) frame (columns x, y, z, origin in world mm)."""
    f = check_frame(frame)

    def axis(a: np.ndarray) -> np.ndarray:
        return np.array([f[:3, :3] @ a[0] + f[:3, 3], f[:3, :3] @ a[1]])

    return replace(
        geometry,
        add_a=move(geometry.add_a, f), cut_a=move(geometry.cut_a, f),
        add_b=move(geometry.add_b, f), cut_b=move(geometry.cut_b, f),
        loose={k: move(v, f) for k, v in geometry.loose.items()},
        hardware={k: move(v, f) for k, v in geometry.hardware.items()},
        axis_a=axis(geometry.axis_a), axis_b=axis(geometry.axis_b), frame=f @ geometry.frame,
    )


def join_connector(part_vertices: np.ndarray, part_faces: np.ndarray,
                   add_solids: Sequence[TriMesh | tuple] = (), cut_solids: Sequence[TriMesh | tuple] = ()
                   ) -> tuple[np.ndarray, np.ndarray]:
    """part + adds - cuts with manifold3d. part_vertices (n, 3) mm, part_faces (m, 3); solids as
    (vertices, faces) pairs (empty ones are skipped). Returns (vertices (k, 3), faces (f, 3)) of a
    closed manifold; raises TesseraError otherwise."""
    import manifold3d as m3d

    part = to_manifold(part_vertices, part_faces)
    require_manifold(part, "the part")
    adds = [to_manifold(*s) for s in add_solids if len(s[1])]
    cuts = [to_manifold(*s) for s in cut_solids if len(s[1])]
    for i, s in enumerate(adds + cuts):
        require_manifold(s, f"connector solid {i}")
    result = m3d.Manifold.batch_boolean([part, *adds], m3d.OpType.Add) if adds else part
    if cuts:
        result = m3d.Manifold.batch_boolean([result, *cuts], m3d.OpType.Subtract)
    require_manifold(result, "the part with its connector")
    if result.is_empty():
        raise TesseraError("the connector's cuts removed the whole part: check the connector's frame")
    v, f = from_manifold(result)
    return v, f


def join_side(part_vertices: np.ndarray, part_faces: np.ndarray, geometry: ConnectorGeometry,
              side: str) -> tuple[np.ndarray, np.ndarray]:
    """join_connector with the solids of one side ('a' or 'b') of a placed connector."""
    if side not in ("a", "b"):
        raise ParameterError(f"side must be 'a' or 'b', got {side!r}")
    return join_connector(part_vertices, part_faces, [getattr(geometry, f"add_{side}")],
                          [getattr(geometry, f"cut_{side}")])


# --- checks ------------------------------------------------------------------------------------------


# --- BREP for FreeCAD --------------------------------------------------------------------------------

def connector_breps(spec: ConnectorSpec | str, frame=None) -> dict[str, str]:
    """The connector's solids as BREP text, by name ('add_a', 'cut_b', 'loose:pin', 'hardware:bolt',
    ...), moved by the (4, 4) frame (default identity). FreeCAD reads each with
    ``Part.Shape().importBrepFromString(text)`` (never hand OCP objects to FreeCAD)."""
    spec = parse_connector(spec)
    shapes, _ = _shapes(spec)
    return brep_texts(shapes, frame)

