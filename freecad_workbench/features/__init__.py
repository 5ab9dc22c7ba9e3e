"""FeaturePython proxies of the Tessera workbench (headless: never import FreeCADGui here).

One module per pipeline stage, each a thin feature over an engine stage in ``core``:

- ``tessellation``: :class:`~freecad_workbench.features.tessellation.Tessellation`, a
  ``Mesh::FeaturePython`` that grows cells on a source mesh and keeps the editing state
  (``.tess``) inside the document.
- later stages (decomposition, cuts, connectors) follow the same pattern: parameters and results
  in properties (``base.PropertySpec``), a parameter hash so that a recompute only redoes work
  whose inputs changed, and one-line errors in ``Status`` and the Report view.

Proxy modules and classes are named in every saved document: never rename or move one.
"""
