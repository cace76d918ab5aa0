"""
A chunked cloud mapped on a local dask cluster
==============================================

Runs ``examples/chunked_cloud.py`` (the command-line example) small: 200,000
float32 points in chunks of 50,000 rows, written to a zarr store, mapped from
a lidar frame to a map frame in two worker processes, written to a second
store, and spot-checked against an in-memory map.  The full-size run is
``python examples/chunked_cloud.py`` (1e8 points).  Needs the ``dask`` extra.
"""

import sys
from pathlib import Path

try:
    here = Path(__file__).resolve().parent
except NameError:                       # run by the documentation build
    here = Path.cwd()
sys.path.insert(0, str(here))

import chunked_cloud  # noqa: E402

chunked_cloud.main(["--points", "2e5", "--chunk", "5e4", "--workers", "2"])
