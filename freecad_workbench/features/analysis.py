"""Analyse: a Decomposition (or a solid skin of its model) as a standard FreeCAD FEM Analysis.

Tessera meshes and solves with its own engine (``core.analysis``: gmsh C3D10 tetrahedra, the
shells bonded to the skeleton's treads by ``*TIE``, CalculiX), then builds what a FreeCAD FEM
user expects around the result, all made by FreeCAD's own ``ObjectsFem``:

=====================  ============================================================================
``Fem::FemAnalysis``   the analysis (``Tessera`` properties: load case, ``Status``, ``Report``)
``SolverCcxTools``     CalculiX solver, ``WorkingDir`` = the folder Tessera's deck and results are in
``PA12``               ``makeMaterialSolid``: E, nu, density from ``core.analysis.material.PA12``
``FEMMesh``            a ``Fem::FemMeshObject`` holding Tessera's C3D10 nodes and elements
``Fixed``, ``Force``   ``makeConstraintFixed`` / ``makeConstraintForce`` on the faces of
                       ``AnalysisGeometry``: Part solids of the meshed bodies (one face per
                       boundary triangle of the tetrahedra, so every FEM node lies on its face);
                       the force's direction is the edge ``LoadDirection``
``Tessera_Results``    ``Fem::FemResultObject`` read from Tessera's ``analysis.frd`` by FreeCAD's
                       own importer (``feminout.importCcxFrdResults``)
=====================  ============================================================================

FreeCAD's own solver (:func:`solve_with_freecad`, or Solver > Run in the GUI) writes its deck
from these objects. It reproduces a single body (a skin: the same mesh, material, fixed faces
and load patch) but not the decomposition's bonds: FreeCAD 0.20's tie constraint joins one face
to one face, Tessera ties every shell's underside node to the skeleton's treads. Headless
(``freecadcmd``, plain Python with ``import_freecad``); no GUI import.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from typing import Optional, Sequence

import FreeCAD

#: CalculiX's C3D10 node order -> FreeCAD's (SMESH) 10-node tetrahedron: corners 1 and 2 swap,
#: and the mid-edge pairs (12, 20) and (31, 32) swap (as ``feminout.importCcxFrdResults`` reads
#: them). The permutation is its own inverse.
C3D10_TO_FREECAD = (1, 0, 2, 3, 4, 6, 5, 8, 7, 9)
#: Tolerance given to the analysis solids' faces (mm): the deck's nodes are printed to 9 digits,
#: so a mid-edge node lies ~1e-7 mm off its face, beyond OCCT's default 1e-7.
FACE_TOLERANCE = 1e-4
#: What FreeCAD's own re-run can and cannot do, for ``Status`` and the report.
RERUN_SINGLE = ("FreeCAD's own solver (Solver > Run) re-solves this single body from the "
                "document's objects: same mesh, material, fixed faces and load patch")
RERUN_BONDED = ("FreeCAD's own solver cannot reproduce this analysis: the shells are bonded to "
                "the skeleton's treads by a CalculiX *TIE over many faces, which FreeCAD 0.20's "
                "tie constraint (one face to one face) cannot express, so the shells would float; "
                "Tessera's deck (analysis.inp in WorkingDir) runs as it is in CalculiX")


def fem_modules():
    """Import FreeCAD's FEM Python modules (``ObjectsFem``, ``femtools``, ``feminout``); outside
    ``freecadcmd`` their folders (``<resources>/Mod/Fem``, ``Ext``) are appended to ``sys.path``."""
    try:
        import ObjectsFem  # noqa: F401
    except ImportError:
        base = FreeCAD.getResourceDir()
        for folder in (os.path.join(base, "Mod", "Fem"), os.path.join(base, "Ext"),
                       "/usr/lib/python3/dist-packages"):
            if os.path.isdir(folder) and folder not in sys.path:
                sys.path.append(folder)   # at the end: never ahead of the venv's packages
        try:
            import ObjectsFem  # noqa: F401
        except ImportError as exc:
            from core.errors import TesseraError

            raise TesseraError(f"FreeCAD's FEM workbench is not available ({exc}); install it "
                               "(Debian: freecad-python3 includes it)") from exc
    import Fem
    import ObjectsFem

    return Fem, ObjectsFem


# --------------------------------------------------------------------------- the solved mesh


def read_deck_mesh(path: str):
    """Nodes and elements of a Tessera CalculiX deck (``analysis.inp``) as a
    ``core.analysis.tetmesh.TetMesh`` (mm, C3D10 order, 0-based); ``body`` numbers the
    connected pieces in node order (the bodies as Tessera meshed them)."""
    import numpy as np
    from scipy import sparse
    from scipy.sparse import csgraph

    from core.analysis.tetmesh import TetMesh

    text = open(path, encoding="ascii").read()

    def block(header: str) -> list:
        start = text.index("\n", text.index(header)) + 1
        return text[start:text.index("\n*", start)].splitlines()

    nodes = np.loadtxt(block("*NODE\n"), delimiter=",", ndmin=2)
    elements = np.loadtxt(block("*ELEMENT"), delimiter=",", dtype=np.int64, ndmin=2)[:, 1:] - 1
    n, m = len(nodes), len(elements)
    rows = np.repeat(np.arange(m), 10)
    graph = sparse.coo_matrix((np.ones(m * 10), (rows, elements.ravel())), shape=(m, n)).tocsr()
    _, label = csgraph.connected_components(graph @ graph.T, directed=False)
    first = np.full(label.max() + 1, n)
    np.minimum.at(first, label, elements.min(axis=1))
    order = np.argsort(np.argsort(first))                # pieces numbered by their first node
    return TetMesh(nodes[:, 1:4], elements, order[label], [])


def fem_mesh(mesh):
    """A ``Fem.FemMesh`` of a TetMesh: node k is id k + 1, element j is id j + 1 (FreeCAD's
    10-node order)."""
    import Fem

    out = Fem.FemMesh()
    for k, (x, y, z) in enumerate(mesh.nodes.tolist(), start=1):
        out.addNode(x, y, z, k)
    for j, element in enumerate(mesh.elements[:, list(C3D10_TO_FREECAD)].tolist(), start=1):
        out.addVolume([n + 1 for n in element], j)
    return out


def body_solid(mesh, triangles):
    """A Part solid of one meshed body bounded by ``triangles`` (k, 3) node ids (outward): one
    planar face per triangle, so that every node of the mesh on the boundary lies on its face."""
    import numpy as np
    import Part

    used, local = np.unique(triangles, return_inverse=True)
    points = [FreeCAD.Vector(*p) for p in mesh.nodes[used].tolist()]
    shape = Part.Shape()
    shape.makeShapeFromMesh((points, [tuple(t) for t in local.reshape(-1, 3).tolist()]), 1e-6)
    solid = Part.makeSolid(shape)
    solid.fixTolerance(FACE_TOLERANCE)
    return solid


def subelement_names(solid, kind: str, points) -> list:
    """The names (``Face3``, ``Edge7``, ``Vertex2``) of the ``kind`` ('Face', 'Edge', 'Vertex')
    sub-shapes of ``solid`` whose corners' mean lies nearest each of ``points`` (k, 3) mm."""
    import numpy as np
    from scipy.spatial import cKDTree

    if not len(points):
        return []
    shapes = getattr(solid, kind + "es" if kind == "Vertex" else kind + "s")
    centres = np.array([[sum(v.Point[i] for v in s.Vertexes) / len(s.Vertexes) for i in range(3)]
                        for s in shapes])
    _, index = cKDTree(centres).query(np.asarray(points, dtype=float).reshape(-1, 3))
    return [f"{kind}{i + 1}" for i in np.atleast_1d(index)]


# --------------------------------------------------------------------------- the analysis


def load_case(vertices, fix_below, load, at, radius, direction):
    """The ``core.analysis.loadcase.LoadCase`` of the API's arguments (mm, N) on a model with
    ``vertices`` (n, 3): ``fix_below`` None is 1 mm above its lowest point, ``at`` None its
    highest point. Raises ParameterError."""
    import numpy as np

    from core.analysis.loadcase import LoadCase

    fix = float(vertices[:, 2].min()) + 1.0 if fix_below is None else float(fix_below)
    point = vertices[int(np.argmax(vertices[:, 2]))] if at is None else at
    return LoadCase(fix, float(load), tuple(float(c) for c in point), float(radius),
                    tuple(float(c) for c in direction))


def bodies_to_solve(dec, skin: Optional[float], element_size: float):
    """(name, bodies, surface normal callable or None) of a decomposition, or of a solid skin
    ``skin`` mm thick of its model (as ``core.analysis.study.run_study`` makes it)."""
    import numpy as np

    from core.analysis.analyse import surface_normals
    from core.analysis.bodies import at_element_size
    from core.analysis.skins import solid_skin
    from core.analysis.study import bodies_of_parts

    ctx = dec.tessellation.context
    surface = (np.asarray(ctx.input_vertices), np.asarray(ctx.input_faces))
    if skin is None:
        return "decomposition", bodies_of_parts(dec.parts), surface_normals(*surface)
    sv, sf, _ = at_element_size(*surface, element_size)
    body = solid_skin(sv, sf, float(skin))
    return body.name, [body], None


def analyse(dec_obj, case, element_size: float, skin: Optional[float], workdir: str):
    """Solve with Tessera's engine in ``workdir`` (progress in the status bar and Report view).
    Returns (configuration name, ``core.analysis.analyse.Result``, seconds). Raises TesseraError."""
    from core.analysis.analyse import analyse_bodies
    from core.analysis.material import PA12

    from freecad_workbench.features.decomposition import StageProgress
    from freecad_workbench.features.feedback import install_console_logging

    install_console_logging()
    dec = dec_obj.Proxy.core(dec_obj)
    t0 = time.perf_counter()
    with StageProgress(f"Tessera: analysing {dec_obj.Label}") as progress:
        name, bodies, normal = bodies_to_solve(dec, skin, element_size)
        steps = iter((0.1, 0.3, 0.5, 0.7, 0.9))
        result = analyse_bodies(name, "skin" if skin is not None else "decomposition", bodies, case,
                                PA12, element_size, dec.params.clearance, normal, workdir,
                                progress=lambda message: progress(next(steps, 0.9), message))
        names = [b.name for b in bodies if not any(x.startswith(b.name + ":") for x in result.left_out)]
        progress(0.95, "building the FEM analysis")
    return name, result, names, time.perf_counter() - t0


def _material(doc, ObjectsFem):
    from core.analysis.material import PA12

    mat = ObjectsFem.makeMaterialSolid(doc, PA12.name)
    values = dict(mat.Material)
    values.update({"Name": PA12.name, "YoungsModulus": f"{PA12.modulus:g} MPa",
                   "PoissonRatio": f"{PA12.poisson:g}",
                   "Density": f"{PA12.density * 1000:g} kg/m^3", "Description": PA12.source})
    mat.Material = values
    return mat


def _constraints(mesh, case):
    """What the fixed and force constraints reference, per body: the boundary triangles (k, 3),
    their body (k,), the loaded ones (the patch ``core.analysis.loadcase.apply`` loads) and the
    fixed boundary nodes as faces (all corners fixed), edges (both ends) and vertices (the
    rest), so that FreeCAD holds what Tessera holds on the boundary; and counts for the report
    (Tessera also holds interior nodes at z <= fix_below, which no reference reaches)."""
    import numpy as np

    from core.analysis.loadcase import apply
    from core.analysis.tetmesh import TET_FACE_MIDS

    element, face = mesh.boundary_faces()
    load = apply(case, mesh, element, face)
    tri = mesh.face_triangles(element, face)
    held = np.zeros(len(mesh.nodes), dtype=bool)
    held[load.fixed] = True
    fixed = held[tri].all(axis=1)
    patch = {tuple(sorted(t)) for t in load.loaded_faces.tolist()}
    loaded = np.array([tuple(sorted(t)) in patch for t in tri.tolist()], dtype=bool)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    edges = np.unique(edges[held[edges].all(axis=1)], axis=0)
    in_faces = {tuple(e) for t in tri[fixed] for e in ((t[0], t[1]), (t[1], t[2]), (t[0], t[2]))}
    in_faces = {tuple(sorted(e)) for e in in_faces}
    edges = np.array([e for e in edges.tolist() if tuple(e) not in in_faces], dtype=np.int64).reshape(-1, 2)
    covered = np.zeros(len(mesh.nodes), dtype=bool)
    covered[tri[fixed]] = True
    covered[edges] = True
    vertices = np.setdiff1d(np.intersect1d(np.unique(tri), load.fixed), np.flatnonzero(covered))
    boundary = np.union1d(tri, mesh.elements[element[:, None], TET_FACE_MIDS[face]])
    notes = {"fixed_faces": int(fixed.sum()), "fixed_edges": int(len(edges)), "fixed_vertices": int(len(vertices)),
             "loaded_faces": int(loaded.sum()), "tessera_fixed_nodes": int(len(load.fixed)),
             "interior_fixed_nodes": int(len(np.setdiff1d(load.fixed, boundary)))}
    return tri, mesh.body[element], fixed, loaded, edges, vertices, notes


def build_fem(doc, name: str, mesh, body_names: Sequence[str], case, workdir: str, ObjectsFem):
    """The FEM objects around a solved deck; returns (analysis, created objects, notes)."""
    import numpy as np
    import Part

    from freecad_workbench.features.decomposition import set_color

    created = []

    def add(obj):
        created.append(obj)
        return obj

    analysis = add(ObjectsFem.makeAnalysis(doc, name))
    solver = add(ObjectsFem.makeSolverCalculixCcxTools(doc))
    solver.WorkingDir = workdir
    solver.AnalysisType = "static"
    material = add(_material(doc, ObjectsFem))
    mesh_obj = add(doc.addObject("Fem::FemMeshObject", "FEMMesh"))
    mesh_obj.FemMesh = fem_mesh(mesh)
    tri, owner, fixed, loaded, edges, vertices, notes = _constraints(mesh, case)
    geometry = add(doc.addObject("App::DocumentObjectGroup", "AnalysisGeometry"))
    node_body = np.zeros(len(mesh.nodes), dtype=np.int64)
    node_body[tri] = owner[:, None]
    fixed_refs, load_refs = [], []
    for b in np.unique(np.concatenate([owner[fixed | loaded], node_body[edges[:, 0]], node_body[vertices]])):
        mine = owner == b
        solid = body_solid(mesh, tri[mine])
        label = body_names[b] if b < len(body_names) else f"body_{b}"
        part = add(doc.addObject("Part::Feature", "Body_" + label))
        part.Label, part.Shape = label, solid
        set_color(part, (0.7, 0.7, 0.75))
        geometry.addObject(part)
        held = (subelement_names(solid, "Face", mesh.nodes[tri[mine & fixed]].mean(axis=1))
                + subelement_names(solid, "Edge", mesh.nodes[edges[node_body[edges[:, 0]] == b]].mean(axis=1))
                + subelement_names(solid, "Vertex", mesh.nodes[vertices[node_body[vertices] == b]]))
        if held:
            fixed_refs.append((part, held))
        if loaded[mine].any():
            load_refs.append((part, subelement_names(solid, "Face", mesh.nodes[tri[mine & loaded]].mean(axis=1))))
    fix = add(ObjectsFem.makeConstraintFixed(doc, "Fixed"))
    fix.References = fixed_refs
    force = add(ObjectsFem.makeConstraintForce(doc, "Force"))
    force.References = load_refs
    force.Force = float(case.force)
    arrow = add(doc.addObject("Part::Feature", "LoadDirection"))
    start = FreeCAD.Vector(*case.at)
    arrow.Shape = Part.LineSegment(start, start + FreeCAD.Vector(*(case.unit_direction * 2 * case.radius))).toShape()
    geometry.addObject(arrow)
    force.Direction = (arrow, ["Edge1"])
    force.Reversed = False
    for obj in (solver, material, mesh_obj, fix, force):
        analysis.addObject(obj)
    return analysis, created, notes


def import_results(analysis, frd: str):
    """Tessera's results (``analysis.frd``) as FreeCAD FEM results in ``analysis``, by FreeCAD's
    own importer; returns the ``Fem::FemResultObject``."""
    import feminout.importCcxFrdResults as frd_import

    result = frd_import.importFrd(frd, analysis, "Tessera_", "static")
    if result is None or not result.isDerivedFrom("Fem::FemResultObject"):
        from core.errors import TesseraError

        raise TesseraError(f"FreeCAD read no results from {frd}")
    return result


def make(dec_obj, fix_below=None, load=10.0, at=None, radius=10.0, direction=(0.0, 0.0, -1.0),
         element_size=2.5, skin=None, workdir=None, name="Analysis"):
    """Solve and build the FEM analysis (see the module docstring and ``api.make_analysis``).
    Raises ParameterError / TesseraError; then nothing is added to the document."""
    import numpy as np

    from core.errors import ParameterError

    from freecad_workbench.features.decomposition import set_info

    Fem, ObjectsFem = fem_modules()
    dec = dec_obj.Proxy.core(dec_obj)
    if skin is not None and not float(skin) > 0:
        raise ParameterError(f"skin must be a thickness > 0 mm or None, got {skin!r}")
    if not float(element_size) > 0:
        raise ParameterError(f"element_size must be > 0 mm, got {element_size!r}")
    vertices = np.concatenate([p.vertices for p in dec.parts])
    case = load_case(vertices, fix_below, load, at, radius, direction)
    workdir = os.path.abspath(workdir) if workdir else tempfile.mkdtemp(prefix="tessera-analysis-")
    os.makedirs(workdir, exist_ok=True)
    config, result, names, seconds = analyse(dec_obj, case, float(element_size), skin, workdir)
    mesh = read_deck_mesh(os.path.join(workdir, "analysis.inp"))
    doc = dec_obj.Document
    created = []
    try:
        analysis, created, notes = build_fem(doc, name, mesh, names, case, workdir, ObjectsFem)
        results = import_results(analysis, os.path.join(workdir, "analysis.frd"))
        created += [results] + ([results.Mesh] if results.Mesh is not None else [])
        single = len(names) == 1
        report = {"configuration": config, "result": result.to_dict(), "fem": notes,
                  "freecad_rerun": RERUN_SINGLE if single else RERUN_BONDED,
                  "freecad_rerun_reproduces": bool(single), "workdir": workdir}
        status = (f"ok: {config}, {len(names)} bod{'y' if single else 'ies'}, max displacement "
                  f"{result.max_displacement:.4g} mm, max von Mises {result.max_von_mises:.3g} MPa "
                  f"({result.nodes} nodes), in {seconds:.1f} s; "
                  + ("FreeCAD's own solver can re-run it" if single else
                     "FreeCAD's own solver cannot re-run the bonded shells (see Report)"))
        set_info(analysis, Status=status, Report=json.dumps(report, default=float),
                   Configuration=config, MaxDisplacement=float(result.max_displacement),
                   MaxVonMises=float(result.max_von_mises), FixBelow=float(case.fix_below),
                   LoadN=float(case.force), LoadAt=[float(c) for c in case.at],
                   LoadRadius=float(case.radius), LoadDirection=[float(c) for c in case.unit_direction],
                   ElementSize=float(element_size), Decomposition=dec_obj.Label)
        doc.recompute()
    except Exception:
        for obj in reversed(created):
            try:
                doc.removeObject(obj.Name)
            except Exception:
                pass
        raise
    FreeCAD.Console.PrintMessage(f"Tessera: {analysis.Label}: {status}\n")
    if not single:
        FreeCAD.Console.PrintWarning(f"Tessera: {analysis.Label}: {RERUN_BONDED}\n")
    return analysis


def solve_with_freecad(analysis, folder: Optional[str] = None):
    """Run FreeCAD's own CalculiX tools (``femtools.ccxtools.FemToolsCcx``) on ``analysis``: they
    write a deck from the document's objects into ``folder`` (default ``<WorkingDir>/freecad``),
    run ccx and add FreeCAD's results (``CCX_Results``). Returns that result object. Raises
    TesseraError with FreeCAD's message where a prerequisite is missing or ccx fails."""
    from core.errors import TesseraError

    fem_modules()
    from femtools import ccxtools

    solver = next((o for o in analysis.Group if o.isDerivedFrom("Fem::FemSolverObjectPython")), None)
    if solver is None:
        raise TesseraError(f"{analysis.Label} has no solver object; add one (ObjectsFem."
                           "makeSolverCalculixCcxTools)")
    folder = folder or os.path.join(str(solver.WorkingDir or tempfile.mkdtemp()), "freecad")
    os.makedirs(folder, exist_ok=True)
    before = {o.Name for o in analysis.Group}
    tools = ccxtools.FemToolsCcx(analysis, solver)
    tools.update_objects()
    tools.setup_working_dir(folder)
    problem = tools.check_prerequisites()
    if problem:
        raise TesseraError(f"FreeCAD's solver refuses {analysis.Label}: {' '.join(problem.split())}")
    tools.write_inp_file()
    if not tools.inp_file_name:
        raise TesseraError(f"FreeCAD could not write the deck of {analysis.Label} (see the Report view)")
    tools.setup_ccx()
    tools.ccx_run()
    tools.load_results()
    new = [o for o in analysis.Group if o.Name not in before and o.isDerivedFrom("Fem::FemResultObject")]
    if not new:
        raise TesseraError(f"FreeCAD's solver gave no results for {analysis.Label}; see "
                           f"{folder} and the Report view")
    return new[-1]


def is_analysis(obj) -> bool:
    """True for an FEM analysis Tessera made (it has Tessera's ``Report``)."""
    return getattr(obj, "TypeId", "") == "Fem::FemAnalysis" and "Report" in obj.PropertiesList \
        and "Configuration" in obj.PropertiesList
