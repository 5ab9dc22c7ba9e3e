"""Connectors across the cut faces, with ``core.fabrication.connectors``: one per cut, at the
point of the cut face farthest from its edge, its axis along the cut's normal. Part B (holes) is
the part that stands on the cut face when printed, part A (a pin's boss, a bolt's head side) the
other, so that nothing sticks out of a part's base; where both parts stand on the face, a pin is
printed separately (holes in both, ``loose``) and other kinds are left out. A connector that does
not fit the face is left out too; the cut says why."""

from __future__ import annotations

import numpy as np

from ..errors import TesseraError
from dataclasses import replace

from ..fabrication.connectors import build_connector, connector_dimensions, cut_frame, fits_on_face, join_side, place, parse_connector
from ..geometry.cad import to_manifold
from .overhang import rotation_to_z


def _inside(points: np.ndarray, polygons: list[np.ndarray]) -> np.ndarray:
    """Even-odd rule over all rings. points (p, 2) -> (p,) bool."""
    inside = np.zeros(len(points), dtype=bool)
    x, y = points[:, 0:1], points[:, 1:2]
    for poly in polygons:
        a, b = poly, np.roll(poly, -1, axis=0)
        crosses = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        inside ^= (np.count_nonzero(crosses & (x < xc), axis=1) % 2) == 1
    return inside


def _edge_distance(points: np.ndarray, polygons: list[np.ndarray]) -> np.ndarray:
    best = np.full(len(points), np.inf)
    for poly in polygons:
        a, b = poly, np.roll(poly, -1, axis=0)
        ab = b - a
        t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-30)[None], 0, 1)
        q = a[None] + t[..., None] * ab[None]
        best = np.minimum(best, np.linalg.norm(points[:, None, :] - q, axis=-1).min(axis=1))
    return best


def face_section(vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray, offset: float
                 ) -> tuple[np.ndarray, list[np.ndarray], float]:
    """The part's section just beyond the plane x . normal = offset, in a frame whose z is the
    normal: (rotation (3, 3) model -> frame, rings (k, 2) mm, the section's height in the frame)."""
    R = rotation_to_z(normal)
    man = to_manifold(vertices @ R.T, faces)
    eps = 1e-3
    z0 = float(offset) + eps
    rings = [np.asarray(p, dtype=np.float64) for p in man.slice(z0).to_polygons()]
    if not rings:
        z0 = float(offset) - eps
        rings = [np.asarray(p, dtype=np.float64) for p in man.slice(z0).to_polygons()]
    return R, rings, z0


def add_connectors(parts: list, cuts: list, spec_text: str, say=lambda *_: None) -> list:
    """Join a connector into the two parts of each cut (in place: parts' meshes and volumes; each
    cut's ``connector`` says what was placed or why not). Returns the loose pieces printed apart
    [(name, vertices (k, 3) mm, faces (f, 3))] (pins in 'separate' mode)."""
    import manifold3d as m3d

    base_spec = parse_connector(spec_text)
    loose_out: list = []
    for c in cuts:
        if c.parent < 0 or c.child < 0:
            c.connector = {"kind": base_spec.text, "placed": False, "reason": "the cut's parts were not found"}
            continue
        A, B = parts[c.parent], parts[c.child]
        n = c.normal / np.linalg.norm(c.normal)
        a_base = float(A.direction @ n) < -0.99          # A's face (outward +n) lies on A's plate
        b_base = float(B.direction @ n) > 0.99           # B's face (outward -n) lies on B's plate
        spec = base_spec
        if a_base and b_base:
            if base_spec.kind != "pin":
                c.connector = {"kind": base_spec.text, "placed": False,
                               "reason": "both parts stand on this cut face; use --connector pin (printed separately)"}
                continue
            spec = replace(base_spec, pin_mode="separate")
        elif a_base:
            A, B, n = B, A, -n                           # the holes go into the part standing on the face
        dim = connector_dimensions(spec)
        y_axis = float(dim["axis"][1])
        geometry = build_connector(spec)
        R, rings, z0 = face_section(B.vertices, B.faces, n, float(n @ c.point))
        if not rings:
            c.connector = {"kind": spec.text, "placed": False, "reason": "no cut face found on the child part"}
            continue
        allp = np.vstack(rings)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 40), np.linspace(lo[1], hi[1], 40)), -1).reshape(-1, 2)
        g = g[_inside(g, rings)]
        if not len(g):
            c.connector = {"kind": spec.text, "placed": False, "reason": "the cut face is too thin"}
            continue
        p2 = g[int(np.argmax(_edge_distance(g, rings)))]
        poly = max(rings, key=lambda r: abs(float(np.sum(r[:, 0] * np.roll(r[:, 1], -1) - np.roll(r[:, 0], -1) * r[:, 1]))))
        local = poly - p2 + np.array([0.0, y_axis])
        ok, reason = fits_on_face(local, spec)
        if not ok:
            c.connector = {"kind": spec.text, "placed": False, "reason": reason}
            continue
        y_dir = R.T @ np.array([0.0, 1, 0])
        point = R.T @ np.array([p2[0], p2[1], z0 - 1e-3])
        frame = cut_frame(point - y_axis * y_dir, n, y_dir)
        placed = place(geometry, frame)
        try:
            va, fa = join_side(A.vertices, A.faces, placed, "a")
            vb, fb = join_side(B.vertices, B.faces, placed, "b")
        except TesseraError as e:
            c.connector = {"kind": spec.text, "placed": False, "reason": str(e)}
            continue
        for part, v, f in ((A, va, fa), (B, vb, fb)):
            part.vertices, part.faces = np.asarray(v), np.asarray(f)
            part.volume = float(m3d.Manifold(m3d.Mesh64(vert_properties=np.array(v, dtype=np.float64, order="C"),
                                                        tri_verts=np.array(f, dtype=np.uint64, order="C"))).volume())
        names = []
        for k, mesh in placed.loose.items():
            names.append(f"{k}_{len(loose_out):02d}")
            loose_out.append((names[-1], np.asarray(mesh.vertices), np.asarray(mesh.faces)))
        c.connector = {"kind": spec.text, "placed": True, "axis_point": np.round(point, 4).tolist(),
                       "frame": np.round(frame, 6).tolist(), "hole_side": f"part_{B.id:02d}", "loose": names}
        say(f"connector {spec.text} across the cut between part {c.parent} and part {c.child}")
    return loose_out
