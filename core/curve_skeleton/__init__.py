"""The curve skeleton of a closed surface mesh (the stage right after ``core.mesh``).

Takes a closed, manifold surface (vertices (n, 3) mm, faces (m, 3)); gives a ``CurveSkeleton``:
nodes (k, 3) mm, edges (m, 2), each surface vertex's node (n,) and each node's radius (k,) mm.
``contraction`` shrinks the surface by implicit Laplacian contraction (Au et al. 2008) on the
project's cotangent Laplacian; ``skeleton`` turns the contracted points into the graph. Nothing
in it knows what the skeleton is used for (partitioning, quad layouts, ...).
"""

from .contraction import Contraction, contract
from .skeleton import CurveSkeleton, curve_skeleton

__all__ = ["Contraction", "CurveSkeleton", "contract", "curve_skeleton"]
