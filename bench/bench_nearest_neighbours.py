"""The kd-tree: build over 30,000 random points plus 10,000 nearest-neighbour queries, ours vs
scipy's cKDTree (the figure that used to be a timing assert in tests/native/test_rigid_icp.py;
about 10 ms here). Both build the tree inside the timed call; ours queries on its default threads,
scipy's with workers=-1 (every core)."""
import numpy as np
from common import median_time, report

from facetensor import _native

rng = np.random.default_rng(0)
points, queries = rng.random((30000, 3)), rng.random((10000, 3))
ours = median_time(lambda: _native.register.NearestNeighbours(points).query(queries))
try:
    from scipy.spatial import cKDTree

    peer = median_time(lambda: cKDTree(points).query(queries, workers=-1))
except ImportError:
    peer = None
    print("scipy not installed: `make bench` installs it")
report("kd-tree build (30,000 points) + 10,000 queries", ours, peer, "scipy cKDTree", target=0.05)
