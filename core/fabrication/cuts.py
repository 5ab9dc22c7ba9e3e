"""Cut planes: splitting the skeleton into parts that fit the build volume (SPEC section 5).

The skeleton is a graph: junctions (where three or more cells meet) joined by *arms* (the border
between two cells). Its dual edges are these arms; a cut plane is orthogonal to an arm, through
its midpoint, so that cutting every arm leaves three-armed junctions. Where the surface is too
curved at the midpoint the plane slides along the arm (within its middle half) to a flatter
place, which also keeps it away from the junctions and leaves room for connectors. A cut removes
a thin slab (``CUT_GAP``) local to the arm, so the two parts stay apart by that much.

Choosing which arms to cut: ``all`` (every arm, as the paper), or ``fit`` (recursive spectral
bisection of the junction graph until every piece's oriented box fits the build volume: few
cuts, not provably the fewest). A cuts file (JSON) lists every plane with the user's offset along
its arm (mm), tilt about the surface normal (degrees) and whether it is cut.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..atomic import write_text
from ..errors import ParameterError, TesseraError
from ..decomposition.parts import Part
from ..geometry.solids import vertex_normals
from ..tessellation.tessellate import Tessellation
from ..tessellation.topology import junctions

CUT_GAP = 0.1  # mm of material a cut removes between its two parts
CUTS_FORMAT = "tessera-cuts/1"


@dataclass(frozen=True)
class Arm:
    """The border between two cells: cells (a, b), a < b; points (k, 3) mm ordered along it (on
    the surface); normals (k, 3) outward surface normals there; ends: the junction index at each
    end (-1 where none)."""

    cells: tuple[int, int]
    points: np.ndarray
    normals: np.ndarray
    ends: tuple[int, int]

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


@dataclass(frozen=True)
class CutPlane:
    """A cut across one arm. origin (3,) mm on the outer surface; normal (3,) unit, along the arm
    (from its first end towards its second); up (3,) unit, the outward surface normal in the
    plane; offset (mm along the arm) and tilt (degrees about ``up``) are the user's adjustments;
    enabled: whether the arm is cut."""

    arm: int
    cells: tuple[int, int]
    origin: tuple[float, float, float]
    normal: tuple[float, float, float]
    up: tuple[float, float, float]
    offset: float = 0.0
    tilt: float = 0.0
    enabled: bool = True

    def frame(self) -> np.ndarray:
        """(4, 4) the cut's frame: x across the arm, y = up, z = normal, origin (mm)."""
        z = np.asarray(self.normal, dtype=np.float64)
        y = np.asarray(self.up, dtype=np.float64)
        x = np.cross(y, z)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, self.origin
        return m

    def to_dict(self) -> dict:
        d = asdict(self)
        d["cells"] = list(self.cells)
        for k in ("origin", "normal", "up"):
            d[k] = [round(float(c), 6) for c in d[k]]
        return d


def skeleton_arms(tess: Tessellation) -> tuple[list[Arm], np.ndarray]:
    """The arms of a tessellation's skeleton and its junction points (j, 3) mm.

    An arm is a connected run of growth-mesh edges whose ends lie in two given cells (runs of
    the same pair connect through shared faces); its points are those edges' midpoints, ordered
    along the run's main direction.
    """
    ctx = tess.context
    lab = tess.labels
    verts, faces = ctx.vertices, ctx.faces
    normals = vertex_normals(verts, faces)
    fe = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1).reshape(-1, 2)
    key = np.sort(fe, axis=1)
    cross = lab[key[:, 0]] != lab[key[:, 1]]
    edges, inverse = np.unique(key[cross], axis=0, return_inverse=True)
    inverse = inverse.ravel()
    face_of = np.repeat(np.arange(len(faces)), 3)[cross]
    pair = np.sort(lab[edges], axis=1)
    # two cross edges of one face with the same cell pair belong to one arm
    order = np.lexsort((pair[inverse, 1], pair[inverse, 0], face_of))
    f_sorted, e_sorted = face_of[order], inverse[order]
    same = (f_sorted[1:] == f_sorted[:-1]) & np.all(pair[e_sorted[1:]] == pair[e_sorted[:-1]], axis=1)
    link = sp.csr_matrix((np.ones(int(same.sum())), (e_sorted[:-1][same], e_sorted[1:][same])),
                         shape=(len(edges), len(edges)))
    n_runs, run = connected_components(link, directed=False)

    junction_cells, junction_points = _junction_points(tess)
    arms: list[Arm] = []
    for r in range(n_runs):
        members = np.flatnonzero(run == r)
        if len(members) < 2:
            continue
        a, b = (int(c) for c in pair[members[0]])
        pts = verts[edges[members]].mean(axis=1)
        nrm = normals[edges[members]].sum(axis=1)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        centred = pts - pts.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        o = np.argsort(centred @ axis)
        pts, nrm = pts[o], nrm[o]
        ends = tuple(_nearest_junction(p, a, b, junction_cells, junction_points) for p in (pts[0], pts[-1]))
        arms.append(Arm((a, b), pts, nrm, ends))
    return arms, junction_points


def _junction_points(tess: Tessellation) -> tuple[list[frozenset], np.ndarray]:
    """Cells and a surface point (mm) of each junction (the centroid of its faces)."""
    ctx = tess.context
    lab = tess.labels[ctx.faces]
    mixed = (lab[:, 0] != lab[:, 1]) & (lab[:, 1] != lab[:, 2]) & (lab[:, 0] != lab[:, 2])
    cells: list[frozenset] = []
    points = []
    groups: dict[frozenset, list[int]] = {}
    for f in np.flatnonzero(mixed):
        groups.setdefault(frozenset(int(c) for c in lab[f]), []).append(int(f))
    for key in junctions(tess.labels, ctx.faces):
        k = frozenset(key)
        fs = groups.get(k)
        if not fs:
            continue
        cells.append(k)
        points.append(ctx.vertices[ctx.faces[fs]].mean(axis=(0, 1)))
    return cells, np.asarray(points).reshape(-1, 3)


def _nearest_junction(p: np.ndarray, a: int, b: int, cells: list[frozenset], points: np.ndarray) -> int:
    best, index = np.inf, -1
    for j, c in enumerate(cells):
        if a in c and b in c:
            d = float(np.linalg.norm(points[j] - p))
            if d < best:
                best, index = d, j
    return index


def cut_planes(tess: Tessellation, arms: list[Arm], reach: float) -> list[CutPlane]:
    """One plane per arm, orthogonal to it, at the flattest place of its middle half: the place
    whose surface normals within ``reach`` mm spread least (ties go to the middle)."""
    ctx = tess.context
    normals = vertex_normals(ctx.vertices, ctx.faces)
    tree = cKDTree(ctx.vertices)
    planes = []
    for k, arm in enumerate(arms):
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(arm.points, axis=0), axis=1))])
        total = max(s[-1], 1e-9)
        middle = np.flatnonzero((s >= 0.25 * total) & (s <= 0.75 * total))
        if len(middle) == 0:
            middle = np.array([len(s) // 2])
        spread = np.array([_normal_spread(tree, normals, arm.points[i], arm.normals[i], reach) for i in middle])
        score = spread + 0.05 * np.abs(s[middle] / total - 0.5)
        i = int(middle[np.argmin(score)])
        planes.append(_plane_at(k, arm, i, s))
    return planes


def _normal_spread(tree: cKDTree, normals: np.ndarray, point: np.ndarray, normal: np.ndarray, reach: float) -> float:
    near = tree.query_ball_point(point, reach)
    return float(1.0 - (normals[near] @ normal).min()) if near else 0.0


def _plane_at(k: int, arm: Arm, i: int, s: np.ndarray, offset: float = 0.0, tilt: float = 0.0,
              enabled: bool = True) -> CutPlane:
    """The plane across ``arm`` at point i moved ``offset`` mm along it and tilted ``tilt``
    degrees about the surface normal."""
    target = np.clip(s[i] + offset, 0.0, s[-1])
    j = int(np.clip(np.searchsorted(s, target), 0, len(s) - 1))
    lo, hi = max(j - 2, 0), min(j + 2, len(s) - 1)
    tangent = arm.points[hi] - arm.points[lo]
    up = arm.normals[j]
    tangent = tangent - (tangent @ up) * up
    if np.linalg.norm(tangent) < 1e-9:
        tangent = np.cross(up, [1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.cross(up, [0.0, 1.0, 0.0])
    tangent /= np.linalg.norm(tangent)
    if tilt:
        t = np.radians(tilt)
        side = np.cross(up, tangent)
        tangent = np.cos(t) * tangent + np.sin(t) * side
    return CutPlane(k, arm.cells, tuple(arm.points[j]), tuple(tangent), tuple(up), float(offset), float(tilt),
                    bool(enabled))


def adjust(tess: Tessellation, arms: list[Arm], plane: CutPlane, offset: float, tilt: float,
           enabled: bool = True) -> CutPlane:
    """The plane of ``plane``'s arm at the user's offset (mm, from the automatic place) and tilt."""
    if not np.isfinite(offset) or not np.isfinite(tilt) or abs(tilt) >= 60:
        raise ParameterError(f"cut {plane.arm}: offset must be a number of mm and tilt within +-60 degrees, got "
                             f"{offset}, {tilt}")
    arm = arms[plane.arm]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(arm.points, axis=0), axis=1))])
    i = int(np.argmin(np.linalg.norm(arm.points - np.asarray(plane.origin), axis=1)))
    base = _plane_at(plane.arm, arm, i, s)
    if offset == 0 and tilt == 0:
        return replace(base, enabled=enabled)
    return _plane_at(plane.arm, arm, i, s, offset, tilt, enabled)


def choose_cuts(arms: list[Arm], n_junctions: int, mode: str, build_volume: np.ndarray,
                cuttable: np.ndarray | None = None, margin: float = 2.0) -> np.ndarray:
    """(a,) bool: which arms to cut (only ``cuttable`` ones, default all). ``all`` cuts every arm;
    ``fit`` bisects the junction graph until every piece's oriented bounding box (of its arm
    points, grown by ``margin`` mm: the band's width and depth) fits ``build_volume`` (3,) mm."""
    cuttable = np.ones(len(arms), dtype=bool) if cuttable is None else np.asarray(cuttable, dtype=bool)
    if mode == "all":
        return cuttable.copy()
    if mode != "fit":
        raise ParameterError(f"--cuts must be 'all', 'fit' or a cuts file, got {mode!r}")
    cut = np.zeros(len(arms), dtype=bool)
    for _ in range(4 * max(len(arms), 1)):
        pieces = _pieces(arms, n_junctions, cut)
        too_big = [p for p in pieces if not _fits(_piece_points(arms, p, cut), build_volume, margin)]
        if not too_big:
            return cut
        grew = False
        for piece in too_big:
            more = _bisect(arms, piece, cut) & cuttable
            if not more.any():
                more = np.zeros(len(arms), dtype=bool)
                left = [k for k in piece if cuttable[k] and not cut[k]]
                if left:
                    more[left[len(left) // 2]] = True
            grew |= bool((more & ~cut).any())
            cut |= more
        if not grew:
            break
    raise TesseraError("could not split the skeleton into pieces that fit the build volume: the remaining pieces "
                       "have no arm long enough to cut; use a larger build volume or more cells")


def _pieces(arms: list[Arm], n_junctions: int, cut: np.ndarray) -> list[np.ndarray]:
    """Arms (indices) of each connected piece of the skeleton when ``cut`` arms are severed."""
    n = n_junctions + len(arms)  # nodes: junctions, then one per arm
    rows, cols = [], []
    for k, arm in enumerate(arms):
        ends = [e for e in arm.ends if e >= 0]
        if cut[k] and len(ends) == 2:
            continue  # a cut arm joins nothing (its halves go with their junctions)
        for e in ends:
            rows.append(n_junctions + k)
            cols.append(e)
    g = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    pieces: dict[int, list[int]] = {}
    for k in range(len(arms)):
        pieces.setdefault(int(comp[n_junctions + k]), []).append(k)
    return [np.asarray(v) for v in pieces.values()]


def _piece_points(arms: list[Arm], piece: np.ndarray, cut: np.ndarray) -> np.ndarray:
    return np.concatenate([arms[k].points for k in piece])


def _fits(points: np.ndarray, volume: np.ndarray, margin: float) -> bool:
    import trimesh

    if len(points) < 4:
        return True
    try:
        _, extents = trimesh.bounds.oriented_bounds(points)
    except Exception:  # noqa: BLE001 - degenerate point sets: fall back to the axis box
        extents = np.ptp(points, axis=0)
    return bool(np.all(np.sort(extents) + margin <= np.sort(volume)))


def _bisect(arms: list[Arm], piece: np.ndarray, cut: np.ndarray) -> np.ndarray:
    """Arms of ``piece`` to cut so that it falls in two about equal halves (the sign of the
    Fiedler vector of its arm graph); a single arm is cut itself."""
    out = np.zeros(len(arms), dtype=bool)
    if len(piece) == 1:
        out[piece[0]] = True
        return out
    index = {int(k): i for i, k in enumerate(piece)}
    by_junction: dict[int, list[int]] = {}
    for k in piece:
        for e in arms[k].ends:
            if e >= 0:
                by_junction.setdefault(e, []).append(index[int(k)])
    rows, cols = [], []
    for members in by_junction.values():
        for i in members:
            for j in members:
                if i != j:
                    rows.append(i)
                    cols.append(j)
    m = len(piece)
    adj = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(m, m)).toarray()
    lap = np.diag(adj.sum(axis=1)) - adj
    _, vecs = np.linalg.eigh(lap)
    f = vecs[:, 1] if m > 1 else np.zeros(m)
    side = f > np.median(f)
    # cut the arms at the frontier: an arm on one side that shares a junction with the other
    for members in by_junction.values():
        sides = {bool(side[i]) for i in members}
        if len(sides) == 2:
            for i in members:
                if side[i]:
                    out[piece[i]] = True
    if not out.any():
        out[piece[m // 2]] = True
    return out


def write_cuts(path: str | Path, planes: list[CutPlane]) -> Path:
    """The cuts file: every plane with its adjustments, as JSON (atomic)."""
    return write_text(path, json.dumps({"format": CUTS_FORMAT, "cuts": [p.to_dict() for p in planes]}, indent=1))


def read_cuts(path: str | Path) -> list[dict]:
    """The entries of a cuts file: each {arm, cells, offset, tilt, enabled} (other keys ignored)."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ParameterError(f"{path}: no such cuts file") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ParameterError(f"{path}: not a cuts file ({exc})") from exc
    if not isinstance(data, dict) or data.get("format") != CUTS_FORMAT or not isinstance(data.get("cuts"), list):
        raise ParameterError(f"{path}: not a Tessera cuts file (expected format {CUTS_FORMAT!r} and a 'cuts' list)")
    return data["cuts"]


def apply_cuts_file(tess: Tessellation, arms: list[Arm], planes: list[CutPlane], entries: list[dict]) -> list[CutPlane]:
    """Planes with the file's adjustments, matched by the arm's two cells (a file written for
    another tessellation is refused)."""
    by_cells = {tuple(p.cells): p for p in planes}
    out = list(planes)
    for e in entries:
        cells = tuple(int(c) for c in e.get("cells", ()))
        if cells not in by_cells:
            raise ParameterError(f"cuts file: no arm between cells {cells} in this skeleton; was it written for "
                                 "another tessellation?")
        p = by_cells[cells]
        out[p.arm] = adjust(tess, arms, p, float(e.get("offset", 0.0)), float(e.get("tilt", 0.0)),
                            bool(e.get("enabled", True)))
    return out


def split_skeleton(skeleton: list[Part], planes: list[CutPlane], half_width: float, depth: float,
                   gap: float = CUT_GAP) -> list[Part]:
    """Cut the skeleton at the enabled planes: each removes a slab ``gap`` mm thick, ``half_width``
    mm to each side of the arm and from above the surface to below ``depth`` mm, and the pieces
    become parts (largest first)."""
    import manifold3d as m3d

    tools = []
    for p in planes:
        if not p.enabled:
            continue
        box = m3d.Manifold.cube([2 * half_width, depth + 4.0, gap], center=True)
        box = box.translate([0.0, -depth / 2, 0.0])  # from 2 mm above the surface to 2 mm below the depth
        frame = p.frame()
        tools.append(box.transform(frame[:3, :4]))
    out = []
    for part in skeleton:
        man = part.manifold()
        if tools:
            man = man - m3d.Manifold.batch_boolean(tools, m3d.OpType.Add)
        for piece in sorted(man.decompose(), key=lambda m: -m.volume()):
            if piece.volume() < 1e-3:
                continue
            mesh = piece.to_mesh()
            out.append(Part(f"junction_{len(out):03d}", np.asarray(mesh.vert_properties[:, :3], dtype=np.float64),
                            np.asarray(mesh.tri_verts, dtype=np.int64), -1, float(piece.volume())))
    return out
