"""Tessera's engine: layered-field tessellation of surface meshes and everything built on it.

Pure Python/numpy/scipy/pyopencl/trimesh; never imports FreeCAD or pymeshlab.
"""

__version__ = "0.1.0"
