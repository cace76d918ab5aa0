"""Map a large float32 cloud held in a zarr store between two frames, on a
local dask cluster, with a progress bar.

    python examples/chunked_cloud.py                  # 1e8 points (1.2 GB each way)
    python examples/chunked_cloud.py --points 1e6     # small: seconds

The cloud is written to a zarr store (in a temporary folder unless
``--store`` is given), read back lazily with ``dask.array.from_zarr``, mapped
from the lidar frame to the map frame by ``CoordCloud(...).array_in`` (each
block by ninpos's C kernel, in the worker processes, through a snapshot of
the transform that pickles to a few hundred bytes), and written to a second
store with ``to_zarr``.  The client never holds more than a few rows.
Needs the ``dask`` extra: ``pip install ninpos[dask]``.
"""

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import dask.array as da
import numpy as np
from distributed import Client, LocalCluster, progress

from ninpos import WCS, CoordCloud, Coordsys, mapCS, transforms


def main(argv=None):
    """Run the example with command-line arguments ``argv``; returns the
    spot-checked rows, in the lidar frame and in the map frame."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=float, default=1e8, help="number of points (default 1e8)")
    ap.add_argument("--chunk", type=float, default=1e6, help="rows per chunk (default 1e6)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--store", type=Path, default=None,
                    help="folder for the two zarr stores (default: a temporary one, removed)")
    ap.add_argument("--no-progress", action="store_true",
                    help="no progress bars (for a log, or a page that shows the output)")
    args = ap.parse_args(argv)
    n, chunk = int(args.points), int(args.chunk)

    # Two frames: a lidar on a vehicle, and the map the vehicle drives in.
    vehicle = Coordsys(WCS, transforms.from_euler("z", 30.0, [120.0, -40.0, 0.0], degrees=True),
                       name="vehicle")
    lidar = Coordsys(vehicle, transforms.from_euler("xyz", [0.0, 2.0, 90.0], [1.2, 0.0, 1.8],
                                                    degrees=True), name="lidar")
    world_map = Coordsys(WCS, transforms.translation([100.0, -50.0, 0.0]), name="map")

    show = (lambda job: None) if args.no_progress else progress
    folder = args.store or Path(tempfile.mkdtemp(prefix="ninpos-cloud-"))
    src, dst = str(folder / "lidar.zarr"), str(folder / "map.zarr")
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, dashboard_address=None)
    try:
        with Client(cluster) as client:
            print(f"{n:,} float32 points, chunks of {chunk:,} rows, {args.workers} workers")
            # 1. A synthetic scan in the lidar frame, written chunk by chunk.
            rng = da.random.default_rng(0)
            scan = rng.standard_normal((n, 3), dtype=np.float32, chunks=(chunk, 3)) * 20
            job = client.compute(scan.to_zarr(src, overwrite=True, compute=False))
            show(job)
            job.result()
            if not args.no_progress:
                print()

            # 2. Read it lazily, map it into the map frame, write it out.
            cloud = CoordCloud(lidar, da.from_zarr(src))
            in_map = cloud.array_in(world_map)            # lazy: nothing computed yet
            t0 = time.perf_counter()
            job = client.compute(in_map.to_zarr(dst, overwrite=True, compute=False))
            show(job)
            job.result()
            dt = time.perf_counter() - t0
            if not args.no_progress:
                print()
            print(f"mapped {n:,} points in {dt:.2f} s ({n / dt / 1e6:.3g} M points/s)")

            # 3. Spot check a few rows against an in-memory map.
            rows = np.random.default_rng(1).integers(0, n, size=min(n, 1000))
            rows.sort()
            a = da.from_zarr(src)[rows].compute()
            b = da.from_zarr(dst)[rows].compute()
            ref = mapCS(lidar, world_map)(a)
            np.testing.assert_array_equal(b, ref)
            print(f"spot check of {len(rows)} rows: identical to the in-memory map")
            return a, b
    finally:
        cluster.close()
        if args.store is None:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
