"""Paths, a system on top of the stages (after output): continuous nonplanar print paths over a surface for single-shell printing
(robotic FDM, pellets, clay). Takes a ``SurfaceMesh``; gives ``PathsResult`` (layers of
polylines with per-point print data) and its files.

Modules, one concept each (mm throughout):

- ``shapes``: generated test and benchmark surfaces (cylinder, vase, Y branch, a handle).
- ``heat``: geodesic distance by the heat method on the cotan operators, factored once.
- ``targets``: the base (boundary loop, z-min band or a file) and the upper targets (a file, or
  suggested from the base distance's maxima and the upper boundary loops).
- ``unions``: union operations on distance fields (min, quadratic smooth min, chamfer, stairs)
  with per-source offsets.
- ``field``: the interpolating field between base and targets and the layer values that give
  the requested mean layer height.
- ``critical``: critical points by sign changes around each vertex's link, and a band Reeb graph.
- ``partition``: cuts at the isolines through saddles into parts printable with one path each.
- ``layers``: many isolines at once, chained into oriented polylines.
- ``printdata``: per-point up vector, layer height, speed; warnings; coverage.
- ``slicer``: ``slice_paths()``, the whole method.
- ``files``: paths.json, CSV, OBJ polylines, segmentation PLY, report.json, the PNG picture.
- ``command``: the ``tessera paths`` subcommand (``add_arguments``, ``run``).
"""
