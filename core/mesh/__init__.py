"""Stage 1, mesh intake: a file or arrays become a clean, manifold ``SurfaceMesh`` in mm.

Takes OBJ/STL/PLY/OFF/3MF files or (vertices, faces) arrays; gives a ``SurfaceMesh`` and its
``MeshReport`` (what was merged, removed, repaired). ``intake`` is the front door, ``clean`` and
``repair`` its middle steps; ``refine`` (long-edge splitting), ``operators`` (Laplacian, mass),
``geodesic`` (graph distances) and ``models`` (generated meshes) are what later stages compute on
a mesh.
"""
