"""Graph-metric baseline: multi-source Voronoi and bounded insertion agree with recomputation."""

import numpy as np

from core.mesh.geodesic import edge_graph, graph_voronoi, insert_seed_bounded
from core.mesh.models import icosphere
from core.mesh.operators import edges_unique


def test_bounded_insert_equals_recomputed_voronoi():
    v, f = icosphere(4)
    g = edge_graph(v, edges_unique(f))
    rng = np.random.default_rng(0)
    seeds = list(rng.choice(len(v), 20, replace=False))
    labels, dist = graph_voronoi(g, np.array(seeds))
    for new in rng.choice(len(v), 5, replace=False):
        if new in seeds:
            continue
        changed = insert_seed_bounded(g, labels, dist, int(new), len(seeds))
        seeds.append(int(new))
        ref_labels, ref_dist = graph_voronoi(g, np.array(seeds))
        assert np.allclose(dist, ref_dist)
        assert (labels == ref_labels).mean() > 0.999  # ties may go either way
        assert 0 < changed < len(v)
