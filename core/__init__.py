"""Tessera's engine: layered-field tessellation of surface meshes and everything built on it.

Pure Python/numpy/scipy/pyopencl/trimesh; never imports FreeCAD or pymeshlab. The stages, in
data-flow order (each imports only from the stages before it and from the shared modules):

1. ``core.mesh``          a file or arrays -> a clean, manifold SurfaceMesh in mm (and its report)
2. ``core.fields``        a mesh's operators and seeds -> layered fields at equilibrium
3. ``core.tessellation``  a SurfaceMesh and a cell count -> a Tessellation (cells, adjacency, dual)
4. ``core.editing``       a Tessellation and edits -> a Tessellation again (and the .tess file)
5. ``core.decomposition`` a Tessellation and DecomposeParams -> skeleton and shell parts
6. ``core.fabrication``   a Decomposition -> cut, connected, labelled, packed parts
7. ``core.output``        any of the above -> files (PLY, STL, 3MF, reports, pictures)

Shared by all stages: ``core.errors`` (errors a user can act on), ``core.atomic`` (atomic file
writes), ``core.opencl`` (device choice) and ``core.geometry`` (solids, distances, isolines,
CAD primitives, the material's figures). ``core.cli`` is the ``tessera`` command on top.
"""

__version__ = "0.1.0"
