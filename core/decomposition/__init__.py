"""Stage 5, decomposition: a tessellation becomes a staircase skeleton and one shell per cell.

Takes a ``Tessellation`` (stages 3-4) and ``DecomposeParams``; gives a ``Decomposition`` of closed
parts. ``decompose`` runs it: border retraction by field reversal (``reversal``), the inlay
layout (``inlay``), the parts (``parts``), the shells' clearance (``clearance``), snaps for the
mould variant (``shell_snaps``), local adaptation where a place lacks room (``adapt``) and pieces
too small for a cell set aside as solids (``pieces``).
"""
