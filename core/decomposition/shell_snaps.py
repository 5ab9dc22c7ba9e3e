"""Snap-fits that hold the shells of a skeleton without steps (the mould variant, SPEC section 4):
a cantilever on each shell's side and its counterpart, a pocket, in the skeleton's wall.

Each snap is built in a local *rim frame* (mm):

- origin : a point of the shell's rim on the outer surface, at the beam's root;
- +x : along the rim; +z : the outer surface's normal (out of the model);
- +y = z cross x : across the rim, out of the shell towards the skeleton's wall.

The shell fills y <= 0 and -T <= z <= 0 (T its thickness); the wall's face stands at y = gap
(measured at each site, ``_wall_gap``) and reaches down to the skeleton's depth. The snap:

- the *beam* is the shell's own rim, x in [0, L], y in [-BEAM, 0]: an L-shaped slot through the
  shell (``SLOT`` wide, along the beam's inner side and across its free end) frees it, so it
  bends inwards, into the slot, as the shell is pressed in. L is the shortest beam that bends
  UNDERCUT within the permissible strain of PA12 (``core.geometry.pa12.cantilever_length``);
- the *nub* hangs from the beam's free end below the shell: its top is a flat catch at depth
  MIN_WALL + clearance, reaching UNDERCUT into the wall; below it a ramp at LEAD_IN_DEG to the
  insertion direction deflects the beam as the nub passes the wall's top edge;
- the *pocket* in the wall takes the nub with the clearance all round and leaves MIN_WALL of
  wall above and below it. Pulling the shell out meets the catch; pushing it further in must
  deflect the beam again on the pocket's floor (the same force as putting it in).

So the skeleton must reach ``needed_depth`` below the outer surface (``DecomposeParams.depth``
gives the mould variant that much). Sites are straight runs of the rim (within STRAIGHT mm of a
line over the snap's length), SNAPS_PER_SHELL of them spread along the rim (one per share of
it first, then anywhere away from those built; a failed site rules out its neighbourhood). Each
is checked on the real parts before it is built: the beam lies in the shell, the pocket with
its walls in one skeleton piece (not across a cut, not through the surface or into a
neighbour's pocket), and the nub clear of the skeleton outside its pocket. The solids are
cadquery solids (cached per size) moved into place; shells and pieces are joined with
manifold3d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..geometry.cad import VOLUME_TOL, TriMesh, box, brep_texts, from_manifold, fuse, move, tessellate_shape, to_manifold
from ..geometry.part import stl_safe
from ..geometry.pa12 import LEAD_IN_DEG, MIN_WALL, PERMISSIBLE_STRAIN, cantilever_length
from ..errors import TesseraError

BEAM = 1.0  # mm: the beam's thickness across the rim (as the cut snaps' beams: >= 1 mm)
UNDERCUT = 0.5  # mm: how far the nub reaches into the wall (the beam's deflection)
SLOT = UNDERCUT + 0.2  # mm: the slot behind the beam leaves it 0.2 mm more than its deflection
NUB_WIDTH = 2.0  # mm along the rim
CATCH = 0.5  # mm: the nub's flat at full reach, below the catch
RAMP_START = 0.1  # mm: the ramp starts this far inside the wall's face
END_MARGIN = 0.5  # mm of straight rim kept beyond each end of the snap
STRAIGHT = 0.25  # mm: the rim's largest distance from the snap's line over its length (the checks on the
# parts then say whether the beam is whole; 0.15 left 13 of the bunny's 90 shells at 300 mm with one snap)
SNAPS_PER_SHELL = 3
TRIES = 6  # candidate sites tried per share of the rim, at least a snap's length apart
IN_MATERIAL = 0.97  # share of a check region that must be part material
MAX_GAP = 2.0  # mm: the widest gap from the rim to the wall that a snap bridges
GAP_STEP = 0.05  # mm: snaps are sized for the measured gap rounded up to this (their reach into the wall
# is then the undercut plus at most this; the ramp starts RAMP_START inside the wall face, more than this)
_EXTRA = 0.5  # cutters reach past the faces they open


def dimensions(shell: float, gap: float, clearance: float) -> dict:
    """The snap's sizes (mm) for shells ``shell`` thick with ``gap`` to the wall at their sides;
    ``clearance`` is kept around the nub in its pocket. Depths are positive downwards."""
    length, strain = cantilever_length(BEAM, UNDERCUT)
    catch = MIN_WALL + clearance                      # the catch's depth: wall and clearance above it
    ramp = (UNDERCUT + RAMP_START) / math.tan(math.radians(LEAD_IN_DEG))
    bottom = catch + CATCH + ramp                     # the nub's lowest point
    return {"beam_thickness": BEAM, "beam_length": length, "undercut": UNDERCUT, "strain": strain,
            "permissible_strain": PERMISSIBLE_STRAIN, "slot": SLOT, "nub_width": NUB_WIDTH, "gap": gap,
            "reach": gap + UNDERCUT, "catch_depth": catch, "nub_bottom": bottom, "ramp_length": ramp,
            "clearance": clearance, "shell": shell, "pocket": (catch - clearance, bottom + clearance),
            "needed_depth": bottom + clearance + MIN_WALL, "run": length + SLOT + 2 * END_MARGIN}


def needed_depth(clearance: float) -> float:
    """How deep (mm) the skeleton's wall must reach for the snaps' pockets (their walls included)."""
    return dimensions(1.0, 0.0, clearance)["needed_depth"]


@dataclass(frozen=True)
class SnapSolids:
    """A snap's solids in its rim frame. add_shell (nub), cut_shell (slot), cut_skeleton (pocket);
    the check regions beam (must lie in the shell) and wall (in one skeleton piece)."""

    add_shell: TriMesh
    cut_shell: TriMesh
    cut_skeleton: TriMesh
    beam: TriMesh
    wall: TriMesh


def snap_shapes(shell: float, gap: float, clearance: float) -> dict:
    """The cadquery solids of ``dimensions(shell, gap, clearance)`` in the rim frame, by name: 'nub',
    'slot', 'pocket' and the check regions 'beam' and 'wall' (see SnapSolids)."""
    import cadquery as cq

    d = dimensions(shell, gap, clearance)
    length, reach, catch, bottom = d["beam_length"], d["reach"], d["catch_depth"], d["nub_bottom"]
    x0 = length - NUB_WIDTH
    foot = box(x0, length, -BEAM, 0.0, -bottom, -shell / 2)
    profile = [(-BEAM / 2, -catch), (reach, -catch), (reach, -catch - CATCH), (gap - RAMP_START, -bottom),
               (-BEAM / 2, -bottom)]                                    # (y, z), extruded along x
    prism = cq.Workplane("YZ", origin=(x0, 0, 0)).polyline(profile).close().extrude(NUB_WIDTH).val()
    z0, z1 = -shell - _EXTRA, _EXTRA
    slot = fuse(box(0.0, length + SLOT, -BEAM - SLOT, -BEAM, z0, z1),
                 box(length, length + SLOT, -BEAM - SLOT, _EXTRA, z0, z1))
    top, low = d["pocket"]
    c = clearance
    pocket = box(x0 - c, length + c, gap - 0.3, reach + c, -low, -top)
    beam = box(0.0, length + SLOT, -BEAM - SLOT - 0.2, -0.2, -0.75 * shell, -0.25 * shell)  # the shell's middle
    wall = box(x0 - c - MIN_WALL, length + c + MIN_WALL, gap + 0.1, reach + c + MIN_WALL,
                -low - 0.6 * MIN_WALL, -top + 0.6 * MIN_WALL)   # room for the surfaces' curvature
    return {"nub": fuse(foot, prism), "slot": slot, "pocket": pocket, "beam": beam, "wall": wall}


@lru_cache(maxsize=128)
def snap_solids(shell: float, gap: float, clearance: float) -> SnapSolids:
    """The solids of ``snap_shapes``, tessellated (cached)."""
    mesh = {name: tessellate_shape(s, f"shell snap {name}") for name, s in snap_shapes(shell, gap, clearance).items()}
    return SnapSolids(mesh["nub"], mesh["slot"], mesh["pocket"], mesh["beam"], mesh["wall"])


def snap_breps(shell: float, gap: float, clearance: float, frame: np.ndarray) -> dict[str, str]:
    """A placed snap's solids as BREP text for FreeCAD: 'nub' (joined to the shell), 'slot' (cut
    from the shell), 'pocket' (cut from the skeleton)."""
    shapes = snap_shapes(shell, gap, clearance)
    return brep_texts({k: shapes[k] for k in ("nub", "slot", "pocket")}, frame)


@dataclass(frozen=True)
class ShellSnap:
    """A snap built: the shell's cell, its (4, 4) rim frame (columns x, y, z, origin; world mm),
    the skeleton piece (index) whose wall holds its pocket and the gap (mm) from the rim to that
    wall there, for which it was sized (``snap_solids(shell, gap, clearance)``)."""

    cell: int
    frame: np.ndarray
    piece: int
    gap: float


# -- sites ---------------------------------------------------------------------------------------

def rim_loops(layout, cell: int) -> list[np.ndarray]:
    """The boundary loops of a cell's shell on the layout's surface, as vertex indices in order
    (the shell on the left seen from outside), longest first."""
    from ..geometry.solids import boundary_edges

    edges = boundary_edges(layout.faces[layout.beyond[:, 0] & (layout.cell == cell)])
    following = dict(zip(edges[:, 0].tolist(), edges[:, 1].tolist()))
    seen: set[int] = set()
    loops = []
    for start in following:
        if start in seen:
            continue
        loop, v = [], start
        while v in following and v not in seen:
            seen.add(v)
            loop.append(v)
            v = following[v]
        if v == start and len(loop) >= 3:
            loops.append(np.array(loop))
    return sorted(loops, key=len, reverse=True)


def rim_sites(layout, cell: int, run: float) -> list[tuple[float, float, np.ndarray]]:
    """Candidate snap frames along the cell's longest rim loop: (position along the rim as a share
    of its length, largest distance of the rim from the snap's line (mm), (4, 4) frame), for runs
    ``run`` mm long that are straight within STRAIGHT."""
    loops = rim_loops(layout, cell)
    if not loops:
        return []
    loop = loops[0]
    p = layout.vertices[loop]
    normal = -layout.directions[loop]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    step = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
    total = float(step.sum())
    if total < 2 * run:
        return []
    s = np.concatenate([[0.0], np.cumsum(np.concatenate([step, step]))])   # arc length, twice round
    pp = np.concatenate([p, p, p[:1]])
    nn = np.concatenate([normal, normal, normal[:1]])
    sites = []
    for i in range(len(loop)):
        j = int(np.searchsorted(s, s[i] + run))
        share = (s[i] + run - s[j - 1]) / max(s[j] - s[j - 1], 1e-12)
        end = pp[j - 1] + share * (pp[j] - pp[j - 1])
        chord = end - pp[i]
        along = chord / np.linalg.norm(chord)
        inside = pp[i:j] - pp[i]
        off = inside - np.outer(inside @ along, along)
        deviation = float(np.linalg.norm(off, axis=1).max()) if len(off) else 0.0
        if deviation > STRAIGHT:
            continue
        x = -along                                     # against the loop: y = z x x points out of the shell
        z = nn[i:j].sum(axis=0)
        z -= (z @ x) * x
        z /= np.linalg.norm(z)
        frame = np.eye(4)
        frame[:3, 0], frame[:3, 1], frame[:3, 2] = x, np.cross(z, x), z
        frame[:3, 3] = end + END_MARGIN * x
        sites.append((s[i] / total, deviation, frame))
    return sites


# -- building ------------------------------------------------------------------------------------

def _placed(mesh: TriMesh, frame: np.ndarray):
    return to_manifold(*move(mesh, frame))


def _near(boxes: list, lo: np.ndarray, hi: np.ndarray, margin: float = 0.0) -> list[int]:
    """Indices of the (2, 3) boxes that come within ``margin`` mm of the box lo..hi."""
    return [i for i, b in enumerate(boxes) if np.all(b[0] <= hi + margin) and np.all(lo - margin <= b[1])]


def _box_of(man) -> np.ndarray:
    return np.array(man.bounding_box()).reshape(2, 3)


def _share_inside(region, solid) -> float:
    return (region ^ solid).volume() / max(region.volume(), 1e-12)


def hold_shells(shells: list, pieces: list, dec, per_shell: int = SNAPS_PER_SHELL
                ) -> tuple[list, list, list[ShellSnap], dict[int, str]]:
    """Snaps on the sides of every shell of a decomposition without steps, their pockets in the
    skeleton pieces. shells, pieces : Parts (closed solids); dec : the Decomposition (its layout
    and parameters). Returns the shells and pieces with the snaps joined, the snaps built, and
    per cell that got fewer than ``per_shell`` snaps, why."""
    import manifold3d as m3d

    dp = dec.params
    d = dimensions(dp.shell, dec.shell_offset, dp.clearance)
    probe = _probe(d)
    piece_mans = [p.manifold() for p in pieces]
    boxes = [_box_of(m) for m in piece_mans]
    snaps: list[ShellSnap] = []
    pockets: list[tuple[int, object, np.ndarray]] = []   # (piece, pocket Manifold, its box) of the snaps built
    notes: dict[int, str] = {}
    out_shells = []
    for shell in shells:
        sites = rim_sites(dec.layout, shell.cell, d["run"])
        shell_man = shell.manifold()
        built: list[tuple[float, np.ndarray, SnapSolids]] = []   # (share of the rim, frame, solids)
        reasons: set[str] = set()
        tried: list[np.ndarray] = []
        # one snap per share of the rim first; then anywhere, away from those built
        groups = [[s for s in sites if k / per_shell <= s[0] < (k + 1) / per_shell] for k in range(per_shell)]
        for group in groups + [sites] * per_shell:
            if len(built) == per_shell:
                break
            attempts = 0
            for share, _, frame in sorted(group, key=lambda site: site[1]):
                if attempts == TRIES:
                    break
                if any(np.linalg.norm(frame[:3, 3] - t) < d["run"] for t in tried) or any(
                        min(abs(share - b), 1 - abs(share - b)) < 0.5 / per_shell for b, _, _ in built):
                    continue              # what failed there (a cut, a thin wall) would fail again
                tried.append(frame[:3, 3])
                attempts += 1
                gap = _wall_gap(_placed(probe, frame), piece_mans, boxes)
                if gap > MAX_GAP:
                    reasons.add(f"no wall within {MAX_GAP:g} mm of the rim")
                    continue
                solids = snap_solids(dp.shell, gap, dp.clearance)
                why = _fits(frame, shell_man, piece_mans, boxes, solids, pockets)
                if isinstance(why, str):
                    reasons.add(why)
                    continue
                piece, pocket = why
                pockets.append((piece, pocket, _box_of(pocket)))
                snaps.append(ShellSnap(shell.cell, frame, piece, gap))
                built.append((share, frame, solids))
                break
        if len(built) < per_shell:
            notes[shell.cell] = (f"{len(built)} of {per_shell} snaps: " + ("; ".join(sorted(reasons)) if reasons else
                                 f"the rim has too few straight runs {d['run']:.1f} mm long"))
        if built:
            man = m3d.Manifold.batch_boolean([shell_man] + [_placed(s.add_shell, f) for _, f, s in built],
                                             m3d.OpType.Add)
            man = m3d.Manifold.batch_boolean([man] + [_placed(s.cut_shell, f) for _, f, s in built],
                                             m3d.OpType.Subtract)
            shell = _from_manifold(shell, man)
        out_shells.append(shell)
    out_pieces = list(pieces)
    for i in sorted({i for i, _, _ in pockets}):     # each piece's pockets cut in one boolean
        man = m3d.Manifold.batch_boolean([piece_mans[i]] + [m for j, m, _ in pockets if j == i], m3d.OpType.Subtract)
        out_pieces[i] = _from_manifold(pieces[i], man)
    return out_shells, out_pieces, snaps, notes


def _probe(d: dict) -> TriMesh:
    """A thin plate on the beam's outer face where the nub reaches out (rim frame): its gap to the
    skeleton is the gap the snap bridges."""
    import manifold3d as m3d

    x0, z0, z1 = d["beam_length"] - NUB_WIDTH, -d["nub_bottom"], -d["catch_depth"]
    return from_manifold(m3d.Manifold.cube([NUB_WIDTH, 0.01, z1 - z0]).translate([x0, -0.01, z0]))


def _wall_gap(probe, piece_mans: list, boxes: list) -> float:
    """The smallest distance (mm) from the placed probe to the skeleton pieces near it, rounded
    up to GAP_STEP (the snaps are sized per step); inf beyond MAX_GAP."""
    gap = min((probe.min_gap(piece_mans[i], MAX_GAP + 1.0) for i in _near(boxes, *_box_of(probe), MAX_GAP)),
              default=math.inf)
    return math.ceil(gap / GAP_STEP - 1e-9) * GAP_STEP if gap <= MAX_GAP else math.inf


def _fits(frame: np.ndarray, shell_man, piece_mans: list, boxes: list, solids: SnapSolids,
          pockets: list) -> tuple[int, object] | str:
    """(index of the skeleton piece that holds a snap at ``frame``, its placed pocket), or why no
    piece does. pockets : (piece, Manifold, (2, 3) box) of the snaps built so far (their pockets
    are not cut yet)."""
    if _share_inside(_placed(solids.beam, frame), shell_man) < IN_MATERIAL:
        return "the rim is not straight enough or the shell too thin for the beam"
    wall = _placed(solids.wall, frame)
    wall_box = _box_of(wall)
    near = _near(boxes, *wall_box)
    shares = {i: _share_inside(wall, piece_mans[i]) for i in near}
    best = max(shares, key=shares.get, default=None)
    if best is None or shares[best] < IN_MATERIAL:
        return "no wall around the pocket (a cut or a thin skeleton there)"
    others = [m for _, m, _ in pockets]
    if any((wall ^ others[i]).volume() > VOLUME_TOL for i in _near([b for _, _, b in pockets], *wall_box)):
        return "a neighbour's pocket takes the wall there"
    pocket = _placed(solids.cut_skeleton, frame)
    nub = _placed(solids.add_shell, frame) - pocket
    if any((nub ^ piece_mans[i]).volume() > VOLUME_TOL for i in near):
        return "the nub would run into the skeleton"
    return best, pocket


def _from_manifold(part, man):
    """The part with the mesh of a Manifold (checked closed, and as its STL reads back)."""
    import manifold3d as m3d


    if man.status() != m3d.Error.NoError or man.is_empty():
        raise TesseraError(f"{part.name} with its shell snaps is not a closed solid ({man.status()})")
    v, f = from_manifold(man)
    return stl_safe(replace(part, vertices=v, faces=f, volume=float(man.volume())))
