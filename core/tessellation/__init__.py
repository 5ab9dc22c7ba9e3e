"""Stage 3, tessellation: a surface mesh and a cell count become cells grown by layered fields.

Takes a ``SurfaceMesh`` (stage 1) and ``TessellationOptions``; places seeds (``seeds``), grows the
fields on the mesh's growth copy (``tessellate``: ``MeshContext``, ``tessellate``, using
``core.fields``) and derives the cells' adjacency, junctions and dual mesh (``topology``).
Gives a ``Tessellation``.
"""
