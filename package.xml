<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>Tessera</name>
  <description>Voronoi-like cellular structures on surface meshes: layered fields, cell patterns and printable parts. Needs numpy, scipy and trimesh; OpenCL acceleration (pyopencl) and CAD parts (cadquery) are optional and must be installed by hand with pip, as must pymeshlab for the MeshLab filters, which run outside FreeCAD.</description>
  <version>0.1.0</version>
  <date>2026-12-15</date>
  <maintainer email="tessera@example.org">Tessera team</maintainer>
  <license>LGPL-2.1-or-later</license>
  <url type="repository" branch="main">https://example.org/tessera/tessera</url>
  <icon>freecad_workbench/resources/icons/Tessera.svg</icon>
  <freecadmin>0.20.0</freecadmin>

  <!-- Python packages the Addon Manager can install (they are on its allow-list). -->
  <depend type="python">numpy</depend>
  <depend type="python">scipy</depend>
  <depend type="python">trimesh</depend>
  <depend type="python">networkx</depend>
  <!-- Optional and NOT on the Addon Manager's allow-list: install manually into the Python
       FreeCAD uses, e.g. `python3 -m pip install pyopencl cadquery` (or use a venv and set
       TESSERA_VENV, see Init.py). Tessera reports a clear error only when they are used.
       pymeshlab is deliberately not declared: it must never be imported inside FreeCAD (its
       bundled Qt clashes with FreeCAD's); `pip install pymeshlab` for the MeshLab filters,
       which run in their own process. -->
  <depend type="python" optional="true">pyopencl</depend>
  <depend type="python" optional="true">cadquery</depend>

  <tag>mesh</tag>
  <tag>voronoi</tag>
  <tag>lattice</tag>
  <tag>3D printing</tag>

  <content>
    <workbench>
      <name>Tessera</name>
      <classname>TesseraWorkbench</classname>
      <description>Cellular structures on surface meshes.</description>
      <subdirectory>./</subdirectory>
      <icon>freecad_workbench/resources/icons/Tessera.svg</icon>
      <freecadmin>0.20.0</freecadmin>
    </workbench>
  </content>
</package>
