"""The connected parts of the geometry's rectangles (agvcoord.solve.conflicts.components)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from agvcoord.solve.conflicts import components


@pytest.mark.parametrize("seed", range(20))
def test_components_are_scipys_connected_components(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    edges = int(rng.integers(0, 2 * n))
    src, dst = rng.integers(0, n, edges), rng.integers(0, n, edges)
    if seed % 2:  # chains of neighbours, as rectangles of consecutive rows
        dst = np.minimum(src + rng.integers(0, 3, edges), n - 1)
    graph = coo_matrix((np.ones(edges), (src, dst)), shape=(n, n))
    _, want = connected_components(graph, directed=False)
    np.testing.assert_array_equal(components(n, src, dst), want)


def test_components_without_edges_are_the_nodes():
    np.testing.assert_array_equal(components(3, np.zeros(0, int), np.zeros(0, int)), [0, 1, 2])
