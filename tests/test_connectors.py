"""Connectors across a cut: a box beam split in two, joined by bolt, snap and pin connectors.

World: a beam x in [-30, 30] (length), y in [-w/2, w/2], z in [-4, 0] with the outer surface at
z = 0; cut at x = 0, part A at x < 0, part B at x > 0. The cut frame has its origin on the face's
inner edge (0, 0, -4), +z = +x (A to B), +y = +z (towards the outer surface).
"""

from __future__ import annotations

import io
from functools import lru_cache

import numpy as np
import pytest

m3d = pytest.importorskip("manifold3d")
pytest.importorskip("cadquery")

from core.fabrication import connectors as C  # noqa: E402
from core.fabrication.connector_checks import check_connector  # noqa: E402
from core.geometry import cad  # noqa: E402
from core.geometry.pa12 import PERMISSIBLE_STRAIN  # noqa: E402
from core.errors import ParameterError, TesseraError  # noqa: E402

DEPTH = 4.0
KINDS = ["bolt:M3", "bolt:M5", "snap", "pin"]
WIDTH = {"bolt:M5": 12.0}  # an M5 lug is 10.5 mm wide: a wider beam (fits_on_face refuses 8 mm)


def manifold(mesh) -> "m3d.Manifold":
    return cad.to_manifold(*mesh)


def mesh_of(man) -> cad.TriMesh:
    return cad.from_manifold(man)


def frame(origin=(0.0, 0.0, -DEPTH)) -> np.ndarray:
    return C.cut_frame(origin, normal=(1, 0, 0), up=(0, 0, 1))


def box(lo, hi) -> "m3d.Manifold":
    return m3d.Manifold.cube(list(np.subtract(hi, lo))).translate(list(lo))


def model_solid():
    """The whole model: the beam is the top 4 mm of it, its inside is below (z < -4)."""
    return mesh_of(box((-40, -15, -30), (40, 15, 0)))


@lru_cache(maxsize=None)
def assembled(kind: str) -> dict:
    """Both parts before and after joining one connector (cached: built once per kind)."""
    w = WIDTH.get(kind, 8.0)
    beam = box((-30, -w / 2, -DEPTH), (30, w / 2, 0))
    b0, a0 = beam.split_by_plane([1, 0, 0], 0.0)
    geom = C.place(C.build_connector(kind), frame())
    a1 = manifold(C.join_side(*mesh_of(a0), geom, "a"))
    b1 = manifold(C.join_side(*mesh_of(b0), geom, "b"))
    return {"geom": geom, "a0": a0, "b0": b0, "a1": a1, "b1": b1}


def cylinder_on_axis(geom: C.ConnectorGeometry, radius: float, z0: float, z1: float) -> "m3d.Manifold":
    """A test cylinder on the connector's axis, z0..z1 along it (cut-frame z), in world coordinates."""
    p, d = geom.axis_a
    cyl = m3d.Manifold.cylinder(z1 - z0, radius, circular_segments=128).translate([0, 0, z0])
    local = mesh_of(cyl)
    return manifold(cad.move(local, C.cut_frame(p, d, (0, 0, 1))))


# --- specs --------------------------------------------------------------------------------------

def test_parse_connector_specs():
    s = C.parse_connector("bolt:M3")
    assert (s.kind, s.size, s.fit, s.retention) == ("bolt", "M3", "normal", "nut")
    s = C.parse_connector("bolt:m4:loose:insert")
    assert (s.size, s.fit, s.retention) == ("M4", "loose", "insert")
    assert C.parse_connector("snap").fit == "close"
    assert C.parse_connector("pin").size == "2" and C.parse_connector("pin:3:separate").pin_mode == "separate"
    assert C.parse_connector("none").kind == "none"
    assert C.parse_connector(C.parse_connector("bolt:M5").text) == C.parse_connector("bolt:M5")


@pytest.mark.parametrize("text, words", [
    ("bolt:M7", ["M7", "M2, M2.5, M3, M4, M5"]),
    ("glue", ["glue", "bolt, snap, pin, none"]),
    ("bolt:M3:tight", ["tight", "close, normal, loose"]),
    ("pin:9", ["9", "1.5 to 6"]),
    ("snap:M3", ["M3", "close, normal, loose"]),
])
def test_bad_specs_are_refused_with_clear_messages(text, words):
    with pytest.raises(ParameterError) as err:
        C.parse_connector(text)
    for word in words:
        assert word in str(err.value)
    with pytest.raises(ParameterError, match="thin"):
        C.ConnectorSpec("snap", beam_thickness=0.8)


# --- solids and joins ---------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS + ["bolt:M3:insert", "pin:separate"])
def test_connector_solids_are_closed_manifolds(kind):
    geom = C.build_connector(kind)
    assert geom.solids()
    for name, mesh in geom.solids().items():
        man = manifold(mesh)
        assert man.status() == m3d.Error.NoError, name
        assert man.volume() > 0, name


@pytest.mark.parametrize("kind", KINDS)
def test_join_gives_closed_manifolds_and_expected_volume_change(kind):
    r = assembled(kind)
    for key in ("a1", "b1"):
        assert r[key].status() == m3d.Error.NoError
        assert r[key].num_tri() > 0
    da = r["a1"].volume() - r["a0"].volume()
    db = r["b1"].volume() - r["b0"].volume()
    # bolts: lugs added to both parts (minus hole, nut pocket); snap and pin: A gains, B loses
    assert da > 1.0
    assert (db > 1.0) if kind.startswith("bolt") else (db < -1.0)


@pytest.mark.parametrize("kind", KINDS)
def test_parts_do_not_intersect_after_assembly(kind):
    r, geom = assembled(kind), assembled(kind)["geom"]
    overlap = (r["a1"] ^ r["b1"]).volume()
    if kind == "pin":  # designed contact: the crush ribs press into B's hole wall
        assert overlap == pytest.approx(geom.metadata["rib_contact_volume"], rel=0.1)
    else:
        assert overlap < cad.VOLUME_TOL
    for name, hw in geom.hardware.items():
        assert (manifold(hw) ^ r["a1"]).volume() < cad.VOLUME_TOL, name
        assert (manifold(hw) ^ r["b1"]).volume() < cad.VOLUME_TOL, name


@pytest.mark.parametrize("kind", ["bolt:M3", "bolt:M5"])
def test_bolt_clearance(kind):
    r, md = assembled(kind), assembled(kind)["geom"].metadata
    size = C.parse_connector(kind).size
    assert md["hole_diameter"] == C.ISO_273_CLEARANCE[size][1]
    # normal fit (ISO 273 medium): at least the 0.4 mm mating gap across the diameter
    assert md["hole_diameter"] - md["d"] >= 0.4 - 0.01
    # measured: the shank inside A's lug keeps its radial clearance from A
    shank = manifold(r["geom"].hardware["bolt"]).trim_by_plane([1, 0, 0], -md["lug_a_thickness"] + 0.1)
    shank = shank.trim_by_plane([-1, 0, 0], 0.1)
    assert shank.min_gap(r["a1"], 1.0) >= md["radial_clearance"] - 0.01
    assert md["bolt_length"] in C.ISO_4762_LENGTHS and md["bolt_length"] >= md["bolt_length_min"]
    assert md["bolt"].startswith(f"ISO 4762 {size}x")


def test_pin_clearance():
    r = assembled("pin")
    geom, md = r["geom"], r["geom"].metadata
    assert md["hole_diameter"] / 2 - md["d"] / 2 >= 0.4 - 0.01
    # measured: a cylinder of pin radius + 0.39 mm fits in B's hole without touching B
    probe = cylinder_on_axis(geom, md["d"] / 2 + 0.39, 0.0, md["engagement"])
    assert (probe ^ r["b1"]).volume() < cad.VOLUME_TOL
    # and the boss stays inside that cylinder except for its ribs
    boss = r["a1"].trim_by_plane([1, 0, 0], 0.0)
    assert (boss - probe).volume() <= md["rib_count"] * C.RIB_WIDTH * (0.39 + C.RIB_INTERFERENCE + 0.1) * md["engagement"]


def test_snap_clearance_and_strain():
    r = assembled("snap")
    md = r["geom"].metadata
    across = manifold(r["geom"].add_a).trim_by_plane([1, 0, 0], 0.01)   # beam and hook, inside B's reach
    assert across.min_gap(r["b1"], 1.0) >= 0.4 - 0.01
    t, y, length = md["beam_thickness"], md["undercut"], md["beam_length"]
    assert md["strain"] == pytest.approx(1.5 * t * y / length**2)
    assert md["strain"] <= PERMISSIBLE_STRAIN
    assert 1.5 * t * y / (length - 0.5) ** 2 > PERMISSIBLE_STRAIN   # the shortest beam on a 0.5 mm step
    assert t >= 1.0 and 0.6 <= y <= 1.0


def test_snap_hook_catches():
    """Pulled back by more than its axial clearance, the hook runs into B's catch."""
    r = assembled("snap")
    gap = r["geom"].metadata["clearance"]
    across = manifold(r["geom"].add_a).trim_by_plane([1, 0, 0], 0.01)
    assert (across.translate([-(gap - 0.05), 0, 0]) ^ r["b1"]).volume() < cad.VOLUME_TOL
    assert (across.translate([-(gap + 0.05), 0, 0]) ^ r["b1"]).volume() > 0.01


def test_separate_pin():
    w = 8.0
    beam = box((-30, -w / 2, -DEPTH), (30, w / 2, 0))
    b0, a0 = beam.split_by_plane([1, 0, 0], 0.0)
    geom = C.place(C.build_connector("pin:separate"), frame())
    a1 = manifold(C.join_side(*mesh_of(a0), geom, "a"))
    b1 = manifold(C.join_side(*mesh_of(b0), geom, "b"))
    assert a1.status() == b1.status() == m3d.Error.NoError
    assert a1.volume() < a0.volume() and b1.volume() < b0.volume()
    pin = manifold(geom.loose["pin"])
    for part in (a1, b1):   # only the crush ribs touch the hole walls
        assert (pin ^ part).volume() == pytest.approx(geom.metadata["rib_contact_volume"], rel=0.1)


# --- checks -------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_alignment_check(kind):
    geom = C.build_connector(kind)
    at_a = C.place(geom, frame())
    assert check_connector(at_a).aligned
    near = C.place(geom, frame((0.0, 0.03, -DEPTH)))
    assert check_connector(at_a, near).aligned
    shifted = C.place(geom, frame((0.0, 0.5, -DEPTH)))
    check = check_connector(at_a, shifted)
    assert not check.aligned and not check.ok
    assert "0.50 mm apart" in check.problems[0]


@pytest.mark.parametrize("kind", KINDS)
def test_breaking_through_the_outer_surface(kind):
    model = model_solid()
    geom = C.build_connector(kind)
    inside = check_connector(C.place(geom, frame()), model=model)
    assert inside.inside and inside.ok, inside.problems
    poking = check_connector(C.place(geom, frame((0.0, 0.0, -1.0))), model=model)   # 3 mm too high
    assert poking.inside is False
    assert "outer surface" in poking.problems[0]


def test_collisions_between_connectors():
    geom = C.build_connector("bolt:M3")
    first = C.place(geom, frame())
    same_spot = C.place(C.build_connector("pin"), frame((0.0, 1.0, -DEPTH)))
    far = C.place(geom, frame((20.0, 0.0, -DEPTH)))
    assert check_connector(first, others=[far]).collision_free
    check = check_connector(first, others=[far, same_spot])
    assert check.collision_free is False and "#1" in check.problems[0]


def test_fits_on_face():
    assert C.fits_on_face((8, 4), "bolt:M3")[0]
    ok, reason = C.fits_on_face((8, 4), "bolt:M5")
    assert not ok and "bolt:M5" in reason and "10.5" in reason
    assert C.fits_on_face((12, 4), "bolt:M5")[0]
    assert C.fits_on_face((8, 4), "pin")[0] and C.fits_on_face((8, 4), "snap")[0]
    assert not C.fits_on_face((8, 4), "pin:loose")[0]      # 0.6 mm gap + walls need 4.2 mm of depth
    triangle = np.array([[-6.0, 0.0], [6.0, 0.0], [0.0, 4.0]])
    assert C.fits_on_face(triangle, "snap")[0] and not C.fits_on_face(triangle, "pin")[0]
    with pytest.raises(ParameterError):
        C.fits_on_face([1, 2, 3], "pin")


def test_none_and_bad_parts():
    geom = C.build_connector("none")
    assert not geom.solids()
    v, f = mesh_of(box((0, 0, 0), (1, 1, 1)))
    v2, f2 = C.join_side(v, f, C.place(geom, frame()), "a")
    assert manifold((v2, f2)).volume() == pytest.approx(1.0)
    with pytest.raises(TesseraError, match="not a closed manifold"):
        C.join_connector(v, f[:-1], [C.build_connector("pin").add_a], [])
    with pytest.raises(ParameterError, match="rigid"):
        C.place(geom, np.diag([2.0, 1, 1, 1]))


def test_breps_match_the_meshes():
    import cadquery as cq

    f = frame()
    breps = C.connector_breps("bolt:M3", f)
    placed = C.place(C.build_connector("bolt:M3"), f)
    assert set(breps) == set(placed.solids())
    for name, text in breps.items():
        assert text.lstrip().startswith("CASCADE Topology")
        shape = cq.Shape.importBrep(io.BytesIO(text.encode()))
        assert shape.Volume() == pytest.approx(manifold(placed.solids()[name]).volume(), rel=2e-3)
        bb = shape.BoundingBox()
        expected = manifold(placed.solids()[name]).bounding_box()
        assert np.allclose([bb.xmin, bb.ymin, bb.zmin, bb.xmax, bb.ymax, bb.zmax], expected, atol=0.05)
