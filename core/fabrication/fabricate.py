"""Fabrication: a decomposition becomes numbered parts that fit the printer (SPEC sections 5-7).

Stages: cut planes across the skeleton's arms (``core.fabrication.cuts``), the skeleton split into parts,
connectors joined across every cut (``core.fabrication.connectors``), spectral labels (``core.fabrication.labels``)
debossed on the inner surfaces (``core.fabrication.emboss``), and the parts packed into build volumes
(``core.fabrication.packing``). Every stage that cannot do its job for a part says so in the report.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from .cuts import (CUT_GAP, CutPlane, apply_cuts_file, choose_cuts, cut_planes, read_cuts, skeleton_arms,
                   split_skeleton)
from ..decomposition.decompose import Decomposition
from ..errors import ParameterError, TesseraError
from ..geometry.part import Part, stl_safe

Progress = Callable[[float, str], None]
HP5200 = (380.0, 284.0, 380.0)
LABEL_DEPTH = 0.3  # mm: MJF relief 0.3-0.4 mm; 0.3 leaves 0.7 mm of a 1 mm shell


@dataclass(frozen=True)
class FabricateParams:
    """build_volume : x, y, z mm (default HP 5200); cuts : 'all', 'fit' or a cuts file path;
    connector : 'snap' (default: printed PA12 snap-fit), 'bolt:M3', 'pin', 'none' (core.fabrication.connectors);
    spacing : mm between packed parts; labels : deboss numbers on the inner surfaces;
    label_height : mm (>= 3); adjust : cuts moved by hand, entries as in a cuts file
    ({"cells": [a, b], "offset": mm, "tilt": degrees, "enabled": bool}), applied after ``cuts``
    chose the arms."""

    build_volume: tuple[float, float, float] = HP5200
    cuts: str = "all"
    connector: str = "snap"
    spacing: float = 3.0
    labels: bool = True
    label_height: float = 4.0
    adjust: tuple = ()

    def __post_init__(self) -> None:
        vol = tuple(float(v) for v in self.build_volume)
        if len(vol) != 3 or not all(np.isfinite(v) and v > 0 for v in vol):
            raise ParameterError(f"--build-volume must be three sizes > 0 mm, got {self.build_volume}")
        object.__setattr__(self, "build_volume", vol)
        if not (np.isfinite(self.spacing) and self.spacing >= 0):
            raise ParameterError(f"--spacing must be >= 0 mm, got {self.spacing}")
        if not self.label_height >= 3:
            raise ParameterError(f"label height must be >= 3 mm (MJF text), got {self.label_height}")
        from .connectors import parse_connector

        parse_connector(self.connector)
        for e in self.adjust:
            if not isinstance(e, dict) or len(e.get("cells", ())) != 2:
                raise ParameterError(f"a cut adjustment needs 'cells': [a, b] (and offset, tilt, enabled), got {e!r}")


@dataclass
class CutRecord:
    """What became of one cut: its plane, the two parts it separates (names), the connector's
    outcome ('joined', or why not) and, when joined, the connector's (4, 4) frame (its seat on
    the cut face's inner edge; see core.fabrication.connectors.cut_frame); slab: (half width, thickness) mm
    of the slab an enabled cut removed (wider where the first one left the arm joined)."""

    plane: CutPlane
    parts: tuple[str, str] | None = None
    connector: str = ""
    connector_frame: np.ndarray | None = None
    slab: tuple[float, float] | None = None


@dataclass
class Fabrication:
    """Numbered parts and their builds. parts : every part (shells and skeleton pieces) with its
    label; kinds: 'shell' or 'junction'; neighbours : labels of the parts each touches;
    cut_half_width : mm, half the width of the slab each cut removes."""

    decomposition: Decomposition
    params: FabricateParams
    parts: list[Part]
    labels: list[str]
    kinds: list[str]
    neighbours: list[list[str]]
    cuts: list[CutRecord]
    cut_half_width: float
    packing: object
    label_notes: dict[str, str]
    order_comparison: dict
    timings: dict[str, float] = field(default_factory=dict)
    shell_snaps: list = field(default_factory=list)
    shell_snap_notes: dict[int, str] = field(default_factory=dict)


@dataclass
class CutSkeleton:
    """The skeleton cut into pieces (stage 1), or those pieces with their connectors joined
    (stage 2). pieces : closed skeleton parts; cuts : one record per arm (records of enabled cuts
    name the two pieces they separate, by index into pieces); cut_half_width : mm; shells : the
    shells (None: the decomposition's, as they are); shell_snaps, shell_snap_notes : the snaps
    holding shells without steps (``core.decomposition.shell_snaps``) and, per cell with fewer, why."""

    decomposition: Decomposition
    pieces: list[Part]
    cuts: list[CutRecord]
    cut_half_width: float
    timings: dict[str, float] = field(default_factory=dict)
    shells: list[Part] | None = None
    shell_snaps: list = field(default_factory=list)
    shell_snap_notes: dict[int, str] = field(default_factory=dict)


@dataclass
class LabelledParts:
    """Shells and skeleton pieces numbered (stage 3): parts in order (shells first), their
    labels, kinds, neighbours' labels, label notes, the assembly order's comparison; cuts name
    their parts by name."""

    connected: CutSkeleton
    parts: list[Part]
    labels: list[str]
    kinds: list[str]
    neighbours: list[list[str]]
    cuts: list[CutRecord]
    label_notes: dict[str, str]
    order_comparison: dict
    timings: dict[str, float] = field(default_factory=dict)


def fabricate(dec: Decomposition, params: FabricateParams | None = None,
              progress: Progress | None = None) -> Fabrication:
    """Cut, connect, label and pack a decomposition; see the module docstring. The same as
    ``pack_parts(label_parts(join_connectors(cut_skeleton(dec))))``, stage by stage."""
    params = params or FabricateParams()
    say = progress or (lambda fraction, message: None)
    say(0.02, "placing and cutting the cut planes")
    cut = cut_skeleton(dec, params)
    say(0.3, "joining connectors")
    connected = join_connectors(cut, params)
    say(0.5, "numbering the parts")
    labelled = label_parts(connected, params, say)
    say(0.7, "packing the builds")
    fab = pack_parts(labelled, params)
    say(1.0, "done")
    return fab


class _Clock:
    """Stage timings: ``lap(name)`` records the seconds since the last lap."""

    def __init__(self, timings: dict[str, float]) -> None:
        self.timings, self.last = timings, time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.timings[stage] = now - self.last
        self.last = now


WIDEN = 1.5  # a cut's slab that leaves its arm joined (it crosses the arm obliquely, or the steps under
# the shells widen the arm near a junction) is tried again this much wider, and WIDEN_GAP mm thicker
WIDEN_GAP = 0.04  # (the first slab's faces are then not coplanar with the second's: no slivers)


def _joined_across(planes: list[CutPlane], sides: list) -> np.ndarray:
    """(planes,) bool: enabled cuts whose two sides are not two different pieces."""
    return np.array([p.enabled and (s is None or s[0] < 0 or s[0] == s[1]) for p, s in zip(planes, sides)], dtype=bool)


def _loop_around(arms: list, separated: np.ndarray, k: int) -> int | None:
    """Arm ``k`` lies on a loop of arms that no cut separates: 0 if it joins a junction to itself,
    else the fewest other such arms that join its two junctions; None if none do (or it has an
    open end). separated : (arms,) bool, the arms whose cut parted them."""
    a, b = arms[k].ends
    if a < 0 or b < 0:
        return None
    if a == b:
        return 0
    whole = [arm.ends for i, arm in enumerate(arms) if i != k and not separated[i] and min(arm.ends) >= 0]
    neighbours: dict[int, list[int]] = {}
    for u, v in whole:
        neighbours.setdefault(u, []).append(v)
        neighbours.setdefault(v, []).append(u)
    depth, frontier = {a: 0}, [a]
    while frontier:                                    # breadth first, from one end to the other
        nxt = []
        for u in frontier:
            for v in neighbours.get(u, []):
                if v not in depth:
                    depth[v] = depth[u] + 1
                    nxt.append(v)
        frontier = nxt
    return depth.get(b)


def _widen_cuts(pieces: list[Part], mans: list, joined: list[int], planes: list[CutPlane], half_width: float,
                depth: float) -> tuple[list[Part], list]:
    """The pieces with those numbered ``joined`` cut again at ``planes`` (the cuts that left them
    joined) with slabs ``half_width`` mm to each side (only those pieces: a wider slab must not
    notch a neighbour it does not split), each slab WIDEN_GAP thicker than the first; pieces
    renumbered, largest first, with their manifolds."""
    again = sorted(set(joined))
    kept = [(p, m) for j, (p, m) in enumerate(zip(pieces, mans)) if j not in again]
    recut = split_skeleton([pieces[j] for j in again], planes, half_width, depth, CUT_GAP + WIDEN_GAP)
    both = sorted(kept + [(p, p.manifold()) for p in recut], key=lambda pm: -pm[0].volume)
    return [replace(p, name=f"junction_{k:03d}") for k, (p, _) in enumerate(both)], [m for _, m in both]


def cut_skeleton(dec: Decomposition, params: FabricateParams) -> CutSkeleton:
    """Stage 1: cut planes across the skeleton's arms, chosen by ``params.cuts`` (and adjusted by
    ``params.adjust``), and the skeleton split at the enabled ones. Uses cuts, adjust and (for
    'fit') build_volume."""
    timings: dict[str, float] = {}
    clock = _Clock(timings)
    tess, dp = dec.tessellation, dec.params
    arms, junction_points = skeleton_arms(tess)
    half_width = float(dec.retraction.width.max()) / 2 + dp.reach + 2.0
    planes = cut_planes(tess, arms, reach=half_width)
    cuttable = np.array([arm.length >= 2 * half_width for arm in arms], dtype=bool)
    if params.cuts not in ("all", "fit"):
        planes = apply_cuts_file(tess, arms, planes, read_cuts(params.cuts))
    base = list(planes)
    failed = np.zeros(len(arms), dtype=bool)
    for _ in range(3):  # a cut that fails to separate its arm is left out and others are chosen
        if params.cuts in ("all", "fit"):
            chosen = choose_cuts(arms, len(junction_points), params.cuts, np.asarray(params.build_volume),
                                 cuttable & ~failed, margin=2 * half_width + 2 * dp.depth)
            planes = [replace(p, enabled=bool(c)) for p, c in zip(base, chosen)]
        if params.adjust:
            planes = apply_cuts_file(tess, arms, planes, list(params.adjust))
        enabled = [replace(p, enabled=bool(p.enabled and ok)) for p, ok in zip(planes, cuttable)]
        pieces = split_skeleton(dec.skeleton, enabled, half_width, dp.depth)
        mans = [q.manifold() for q in pieces]
        sides = [_sides(mans, p, dp) if p.enabled else None for p in enabled]
        newly = _joined_across(enabled, sides)
        widened = newly.copy()
        if newly.any():  # once more, WIDEN times wider, on the pieces those cuts left joined
            pieces, mans = _widen_cuts(pieces, mans, [s[0] for s, bad in zip(sides, newly) if bad and s[0] >= 0],
                                       [replace(p, enabled=bool(bad)) for p, bad in zip(enabled, newly)],
                                       WIDEN * half_width, dp.depth)
            sides = [_sides(mans, p, dp) if p.enabled else None for p in enabled]
            newly = _joined_across(enabled, sides)
        if params.cuts != "fit" or not (newly & ~failed).any():
            break
        failed |= newly
    separated = np.array([p.enabled and not bad for p, bad in zip(enabled, _joined_across(enabled, sides))])
    records = []
    for k, (p, arm, ok, side, wide) in enumerate(zip(enabled, arms, cuttable, sides, widened)):
        rec = CutRecord(p, slab=((WIDEN * half_width, CUT_GAP + WIDEN_GAP) if wide else (half_width, CUT_GAP))
                        if p.enabled else None)
        if not ok:
            rec.connector = (f"not cut: the arm is {arm.length:.1f} mm long, shorter than the {2 * half_width:.1f} mm "
                             "a cut and its connectors need")
        elif not p.enabled:
            by_hand = params.cuts not in ("all", "fit") or any(
                tuple(int(c) for c in e["cells"]) == tuple(p.cells) for e in params.adjust)
            rec.connector = "not cut: " + ("switched off by hand (cuts file or adjustment)" if by_hand
                                           else "not needed to fit the build volume")
        elif side is None or side[0] < 0 or side[1] < 0 or side[0] == side[1]:
            around = _loop_around(arms, separated, k)
            rec.connector = "the cut did not separate two parts here: " + (
                "the arm loops back to its own junction, and one cut cannot part a loop" if around == 0 else
                f"its two junctions stay joined through {around} other arm(s) left whole (uncut, or cut without "
                "parting them), so one cut cannot part them" if around else
                "the slab did not cut through the arm (too wide or too curved for it there)")
        else:
            rec.parts = side
        records.append(rec)
    clock.lap("cuts")
    return CutSkeleton(dec, pieces, records, half_width, timings)


def join_connectors(cut: CutSkeleton, params: FabricateParams) -> CutSkeleton:
    """Stage 2: the connector of ``params.connector`` joined across every enabled cut, and where
    the skeleton has no steps, the snaps that hold the shells at their sides (a new CutSkeleton;
    ``cut`` is left as it was)."""
    from ..decomposition.shell_snaps import hold_shells

    timings = dict(cut.timings)
    clock = _Clock(timings)
    records = [replace(rec) for rec in cut.cuts]
    dec = cut.decomposition
    pieces = _join_connectors(list(cut.pieces), records, params, dec.params, dec.tessellation.context)
    pieces = [stl_safe(p) for p in pieces]
    clock.lap("connectors")
    shells, snaps, notes = list(dec.shells), [], {}
    if dec.params.n_steps == 0:
        shells, pieces, snaps, notes = hold_shells(shells, pieces, dec)
        clock.lap("shell snaps")
    return CutSkeleton(dec, pieces, records, cut.cut_half_width, timings, shells, snaps, notes)


def label_parts(connected: CutSkeleton, params: FabricateParams,
                progress: Progress | None = None) -> LabelledParts:
    """Stage 3: shells numbered in the Fiedler order, skeleton pieces by the shells they border,
    and (``params.labels``) the numbers debossed on the inner surfaces (``params.label_height``)."""
    say = progress or (lambda fraction, message: None)
    timings = dict(connected.timings)
    clock = _Clock(timings)
    dec = connected.decomposition
    tess = dec.tessellation
    pieces = connected.pieces
    numbers, comparison = _shell_numbers(tess)
    shells = list(dec.shells if connected.shells is None else connected.shells)
    piece_cells = [_cells_touched(tess, p) for p in pieces]
    labels = [f"{numbers[s.cell]}" for s in shells] + [_junction_label(c, numbers) for c in piece_cells]
    labels = _unique(labels)
    parts = shells + pieces
    kinds = ["shell"] * len(shells) + ["junction"] * len(pieces)
    names = [f"{k}_{lab}" for k, lab in zip(kinds, labels)]
    parts = [replace(p, name=n) for p, n in zip(parts, names)]
    records = [replace(rec) for rec in connected.cuts]
    for rec in records:
        if rec.parts:
            rec.parts = tuple(names[len(shells) + i] for i in rec.parts)
    neighbours = _neighbours(parts, [{s.cell} for s in shells] + piece_cells, labels)
    clock.lap("labels")
    notes: dict[str, str] = {}
    if params.labels:
        say(0.6, "debossing the numbers")
        parts = _deboss_labels(parts, labels, dec, params, notes)
    for k, solid in enumerate(dec.solids):   # pieces too small for a cell, printed whole (core.decomposition.pieces)
        parts.append(replace(solid, name=f"solid_S{k + 1}"))
        labels.append(f"S{k + 1}")
        kinds.append("solid")
        neighbours.append([])
    clock.lap("emboss")
    return LabelledParts(connected, parts, labels, kinds, neighbours, records, notes, comparison, timings)


def pack_parts(labelled: LabelledParts, params: FabricateParams) -> Fabrication:
    """Stage 4: the parts packed into builds of ``params.build_volume`` at ``params.spacing``."""
    from .packing import pack

    timings = dict(labelled.timings)
    clock = _Clock(timings)
    packing = pack(labelled.parts, params.build_volume, params.spacing, names=labelled.labels)
    clock.lap("packing")
    connected = labelled.connected
    return Fabrication(connected.decomposition, params, labelled.parts, labelled.labels, labelled.kinds,
                       labelled.neighbours, labelled.cuts, connected.cut_half_width, packing, labelled.label_notes,
                       labelled.order_comparison, timings, connected.shell_snaps, connected.shell_snap_notes)


def _containing(pieces: list, point: np.ndarray) -> int:
    """Index of the piece (Manifold) containing ``point`` (mm), or -1."""
    import manifold3d as m3d

    probe = m3d.Manifold.cube([0.05, 0.05, 0.05], center=True).translate(list(map(float, point)))
    for i, m in enumerate(pieces):
        if (m ^ probe).volume() > 1e-6:
            return i
    return -1


def _sides(mans: list, plane: CutPlane, dp) -> tuple[int, int]:
    """The pieces on either side of a cut (indices, -1 where none): probed half a shell deep,
    just off the cut's slab."""
    frame = plane.frame()
    n, up = frame[:3, 2], frame[:3, 1]
    probe = np.asarray(plane.origin) - (dp.shell / 2) * up
    return (_containing(mans, probe - (CUT_GAP + 0.4) * n), _containing(mans, probe + (CUT_GAP + 0.4) * n))


def _closed_model(ctx) -> tuple[np.ndarray, np.ndarray] | None:
    """The input surface as a solid for the connectors' through-the-surface check, if it is closed
    (an open scan has no inside to check against; its report says so)."""
    from ..geometry.solids import boundary_edges

    return None if len(boundary_edges(ctx.input_faces)) else (ctx.input_vertices, ctx.input_faces)


def _join_connectors(pieces: list[Part], records: list[CutRecord], params: FabricateParams, dp,
                     dec_context) -> list[Part]:
    """Find each enabled cut's two parts and join the connector to both (in place of the parts);
    each is checked for alignment, for staying inside the model (closed models) and against the
    connectors already on its parts."""
    from .connector_checks import check_connector
    from .connectors import build_connector, cut_frame, fits_on_face, join_side, parse_connector, place

    spec = parse_connector(params.connector)
    model = _closed_model(dec_context)
    mans = [p.manifold() for p in pieces]
    verts = [p.vertices for p in pieces]
    faces = [p.faces for p in pieces]
    placed_on: dict[int, list] = {}
    for rec in records:
        p = rec.plane
        if not rec.parts:
            continue
        frame = p.frame()
        n, up = frame[:3, 2], frame[:3, 1]
        ia, ib = rec.parts
        if spec.kind == "none":
            rec.connector = "none requested"
            continue
        face = _face_polygon(mans[ia], frame)
        if face is None:
            rec.connector = "no cut face found"
            continue
        bottom = _inner_edge(face, spec)  # the connector sits on the face's inner edge
        ok, why = fits_on_face(face - np.array([0.0, bottom]), spec)
        if not ok:
            rec.connector = f"not joined: {why}"
            continue
        origin = np.asarray(p.origin) + bottom * up
        seat = cut_frame(origin, n, up)
        geometry = place(build_connector(spec), seat)
        check = check_connector(geometry, model=model, others=placed_on.get(ia, []) + placed_on.get(ib, []))
        if not check.ok:
            rec.connector = "not joined: " + "; ".join(check.problems)
            continue
        try:
            va, fa = join_side(verts[ia], faces[ia], geometry, "a")
            vb, fb = join_side(verts[ib], faces[ib], geometry, "b")
        except TesseraError as exc:
            rec.connector = f"not joined: {exc}"
            continue
        verts[ia], faces[ia], verts[ib], faces[ib] = va, fa, vb, fb
        placed_on.setdefault(ia, []).append(geometry)
        placed_on.setdefault(ib, []).append(geometry)
        rec.connector = "joined"
        rec.connector_frame = seat
    out = []
    for i, part in enumerate(pieces):
        from ..geometry.solids import check_solid

        check = check_solid(verts[i], faces[i])
        out.append(replace(part, vertices=verts[i], faces=faces[i], volume=check.volume))
    return out


def _inner_edge(face: np.ndarray, spec) -> float:
    """Height (frame y, mm) of the cut face's inner edge under the connector: the highest point of
    the face's bottom within the connector's width, so that the edge's bends stay below it."""
    from .connectors import connector_dimensions

    x0, x1, _, _ = connector_dimensions(spec)["needs"]
    ymin = float(face[:, 1].min())
    under = face[(face[:, 0] >= x0 - 0.5) & (face[:, 0] <= x1 + 0.5) & (face[:, 1] < ymin + 0.8)]
    return float(under[:, 1].max()) + 1e-3 if len(under) else ymin


def _face_polygon(piece, frame: np.ndarray) -> np.ndarray | None:
    """The cut face of ``piece`` (a Manifold) on the plane of ``frame``, in frame (x, y) mm: the
    polygon of the cross-section just inside the piece, nearest the frame's origin."""
    inverse = np.linalg.inv(frame)
    local = piece.transform(inverse[:3, :4])
    section = local.slice(-(CUT_GAP / 2 + 0.05))
    polys = [np.asarray(p) for p in section.to_polygons()]
    if not polys:
        polys = [np.asarray(p) for p in local.slice(CUT_GAP / 2 + 0.05).to_polygons()]
    if not polys:
        return None
    return min(polys, key=lambda q: float(np.linalg.norm(q.mean(axis=0))))


def _shell_numbers(tess) -> tuple[np.ndarray, dict]:
    """Shell number (1..c) of each cell in the Fiedler order of the input mesh, and the assembly
    wavefront of that order against a random order and reverse Cuthill-McKee."""
    from .labels import compare_orders, fiedler_vector, seed_values, shell_numbers

    from scipy.spatial import cKDTree

    ctx = tess.context
    values = fiedler_vector(ctx.input_vertices, ctx.input_faces)
    seeds = np.asarray(tess.seeds)
    off = seeds >= ctx.n_input  # a seed on a refinement vertex takes its nearest input vertex's value
    if off.any():
        seeds = seeds.copy()
        seeds[off] = cKDTree(ctx.input_vertices).query(ctx.vertices[seeds[off]])[1]
    numbers = shell_numbers(values, seeds)
    cmp = compare_orders(np.asarray(tess.adjacency), seed_values(values, seeds))
    return numbers, cmp.to_dict() if hasattr(cmp, "to_dict") else dict(vars(cmp))


def _cells_touched(tess, piece: Part) -> set[int]:
    """The cells whose borders a skeleton piece carries: the labels found under its top surface
    (each under at least 5% of its vertices; at least the most frequent one: a piece spread over
    many cells, such as a closed cell's skeleton with its arms, still borders one)."""
    from scipy.spatial import cKDTree

    ctx = tess.context
    tree = cKDTree(ctx.vertices)
    _, idx = tree.query(piece.vertices)
    cells, counts = np.unique(tess.labels[idx], return_counts=True)
    touched = {int(c) for c, k in zip(cells, counts) if k >= 0.05 * len(piece.vertices)}
    return touched or {int(cells[np.argmax(counts)])}


def _junction_label(cells: set[int], numbers: np.ndarray) -> str:
    """'12-13-17' from the shell numbers of the cells a piece borders; a piece beside one shell
    only (an island of skeleton inside a cell) is 'J12', so it never reads as a shell's number."""
    from .labels import junction_label

    label = junction_label(sorted(int(numbers[c]) for c in cells)) if cells else "J0"
    return label if "-" in label or label.startswith("J") else f"J{label}"


def label_numbers(label: str) -> list[int]:
    """The shell numbers in a label ('12-13-17b' -> [12, 13, 17], 'J12' -> [12], '7' -> [7])."""
    return [int(x) for x in re.findall(r"\d+", label)]


def _unique(labels: list[str]) -> list[str]:
    """Labels made unique by a letter suffix where two parts share the same cells (12-13a, 12-13b)."""
    seen: dict[str, int] = {}
    for lab in labels:
        seen[lab] = seen.get(lab, 0) + 1
    count: dict[str, int] = {}
    out = []
    for lab in labels:
        if seen[lab] == 1:
            out.append(lab)
            continue
        k = count.get(lab, 0)
        count[lab] = k + 1
        out.append(f"{lab}{chr(ord('a') + k)}")
    return out


def _neighbours(parts: list[Part], cells: list[set[int]], labels: list[str]) -> list[list[str]]:
    """For each part, the labels of the parts it borders: a shell borders the skeleton pieces that
    carry its cell's border; a piece borders its shells and the pieces sharing two of its cells."""
    out = []
    for i, ci in enumerate(cells):
        near = []
        for j, cj in enumerate(cells):
            if i == j:
                continue
            shared = len(ci & cj)
            if (len(ci) == 1 or len(cj) == 1) and shared:
                near.append(labels[j])
            elif len(ci) > 1 and len(cj) > 1 and shared >= 2:
                near.append(labels[j])
        out.append(sorted(near))
    return out


DEBOSS_TRIES = 3  # spots tried per label
INNER_COS = 0.7  # a face carries a label if its normal turns this far from the outer surface's (cos)


def _deboss_labels(parts: list[Part], labels: list[str], dec: Decomposition,
                   params: FabricateParams, notes: dict[str, str]) -> list[Part]:
    """Deboss each part's label on its inner side (faces turned away from the nearest outer
    surface face), at the first of ``label_spot.label_spots`` (up to DEBOSS_TRIES of them) where
    the relief, following the surface, cuts as measured; a part without room keeps no label and
    says why in ``notes``."""
    from scipy.spatial import cKDTree

    from .emboss import deboss
    from .label_spot import label_spots
    from .packing import mesh_volume
    from ..geometry.solids import face_normals

    layout = dec.layout
    outer_tree = cKDTree(layout.vertices[layout.faces].mean(1))
    heights = tuple(sorted({params.label_height, 3.0}, reverse=True))
    out = []
    for part, label in zip(parts, labels):
        v, f = part.vertices, part.faces
        outer = layout.face_normal[outer_tree.query(v[f].mean(1), workers=-1)[1]]
        inner = np.einsum("ij,ij->i", face_normals(v, f)[0], outer) < -INNER_COS
        done, failed = None, ""
        try:
            for tries, spot in enumerate(label_spots(v, f, label, inner, heights=heights, depth=LABEL_DEPTH), 1):
                if tries > DEBOSS_TRIES:
                    raise TesseraError(f"{DEBOSS_TRIES} spots were tried")
                try:  # deboss's result is a closed solid whose float32 vertices are distinct (an STL's)
                    nv, nf = deboss(v, f, spot.text, spot.point, spot.normal, spot.up, height=spot.height,
                                    depth=LABEL_DEPTH, follow=True, measured=spot.fit)
                except TesseraError as exc:
                    failed = f"{exc}; "
                    continue
                done = replace(part, vertices=nv, faces=nf, volume=mesh_volume(nv, nf))
                break
        except TesseraError as exc:
            notes[label] = f"label not debossed: {failed}{exc}"
        out.append(done or part)
    return out
