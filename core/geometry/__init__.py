"""Shared geometry, used by several stages (never imports a stage): solids from surface patches
(``solids``), a closed part and its STL safety (``part``), point-to-triangle distances
(``distance``, numpy or OpenCL), exact isolines (``isolines``), CAD primitives shared by
connectors and snaps (``cad``) and the figures of the material, MJF PA12 (``pa12``). mm throughout.
"""
