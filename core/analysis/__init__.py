"""Stability analysis: linear-elastic FEM of a decomposition (skeleton and shells) and of solid
skins, with second-order tetrahedra (gmsh) solved by CalculiX (``ccx``).

Takes closed parts (``core.geometry.part.Part``, a decomposition's or a folder of STL parts) and
a ``LoadCase``; gives ``Result``s (displacement, von Mises stress, volume) and the files that show
them. ``material`` holds the PA12 figures, ``bodies`` readies each part's surface for meshing,
``tetmesh`` makes the tetrahedra, ``loadcase`` finds the fixed and loaded nodes, ``contacts``
bonds shells to the steps they rest on, ``skins`` builds the solid skins compared with, ``calculix``
writes the input deck, runs ``ccx`` and reads its results, and ``analyse`` puts them together.
"""
