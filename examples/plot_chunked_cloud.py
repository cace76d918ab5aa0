"""
A chunked cloud mapped on a local dask cluster
==============================================

Runs ``examples/chunked_cloud.py`` (the command-line example) small: 200,000
float32 points in chunks of 50,000 rows, written to a zarr store, mapped from
a lidar frame to a map frame in two worker processes, written to a second
store, and spot-checked against an in-memory map.  The full-size run is
``python examples/chunked_cloud.py`` (1e8 points, with progress bars).  Needs
the ``dask`` extra.
"""

import sys
from pathlib import Path

import matplotlib.pyplot as plt

try:
    here = Path(__file__).resolve().parent
except NameError:                       # run by the documentation build
    here = Path.cwd()
sys.path.insert(0, str(here))

import chunked_cloud  # noqa: E402

in_lidar, in_map = chunked_cloud.main(["--points", "2e5", "--chunk", "5e4", "--workers", "2",
                                       "--no-progress"])

# %%
# The spot-checked rows seen from above: the same points in the lidar's
# coordinates (around its origin) and in the map's (where the vehicle is).
fig, axes = plt.subplots(1, 2, figsize=(8, 4), constrained_layout=True)
for ax, pts, title in ((axes[0], in_lidar, "in the lidar frame"),
                       (axes[1], in_map, "in the map frame")):
    ax.scatter(pts[:, 0], pts[:, 1], s=3, c=pts[:, 2], cmap="viridis")
    ax.set_title(f"{len(pts)} of the points, {title}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
