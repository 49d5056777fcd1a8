#!/usr/bin/env python3
"""The same grasp build through the local process pool and through Ray, side by side.

Panda gripper on the cookie box, --grasps force-closure grasps (default 200), seed 0, into a
fresh database each time, on --workers processes / Ray CPUs (default all cores). Ray runs on a
private local instance started before the clock starts (its start-up is printed apart: a
cluster is started once, not per build). Prints:

- wall seconds of each build and Ray's overhead against the pool (target <= 15 %);
- batches per second per worker (how fast one worker eats batches) and the driver's write
  time per batch, so the number of workers one driver can feed is known:
  workers_fed = 1 / (write seconds per batch x batches per second per worker);
- that both builds stored the same rows.

Usage: python scripts/bench_ray.py [--grasps 200] [--workers 2] [--batch 16]
"""

from __future__ import annotations

import argparse
import os
import sqlite3
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.cluster import RayCluster  # noqa: E402
from bimanual.defaults import GRASP_BATCH  # noqa: E402
from bimanual.synthesis.build import build_grasps  # noqa: E402

COLUMNS = "hypothesis, object_T_hand, joints, contacts, metrics"


def rows(db: Path) -> list[tuple]:
    with sqlite3.connect(db) as connection:
        return connection.execute(f"SELECT {COLUMNS} FROM grasps ORDER BY hypothesis").fetchall()


def build(folder: Path, name: str, grasps: int, workers: int, batch: int, cluster=None) -> tuple[float, dict, list]:
    db = folder / f"{name}.db"
    start = time.perf_counter()
    summary = build_grasps("panda_gripper", "cookie_box", str(db), grasps, seed=0, workers=workers, batch=batch,
                           cluster=cluster)
    return time.perf_counter() - start, summary, rows(db)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--grasps", type=int, default=200)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--batch", type=int, default=GRASP_BATCH)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(temporary)
        pool_seconds, pool, pool_rows = build(folder, "pool", args.grasps, args.workers, args.batch)
        started = time.perf_counter()
        with RayCluster(None, args.workers) as cluster:
            startup = time.perf_counter() - started
            ray_seconds, on_ray, ray_rows = build(folder, "ray", args.grasps, args.workers, args.batch, cluster)
            workers = len(cluster.workers_seen)
    overhead = ray_seconds / pool_seconds - 1
    per_worker = on_ray["batches"] / ray_seconds / max(workers, 1)
    write = on_ray["write_seconds"] / max(on_ray["batches"], 1)
    print(f"Panda gripper on the cookie box, {args.grasps} force-closure grasps, batches of {args.batch} "
          f"hypotheses, {args.workers} workers")
    print(f"  local pool : {pool_seconds:7.2f} s wall, {pool['batches']} batches, {pool['hypotheses']} hypotheses")
    print(f"  Ray        : {ray_seconds:7.2f} s wall, {on_ray['batches']} batches, {workers} Ray workers "
          f"(instance start-up {startup:.1f} s, not counted)")
    print(f"  Ray overhead: {100 * overhead:+.1f} % (target <= 15 %)")
    print(f"  scaling: {per_worker:.2f} batches/s per worker, driver write {1000 * write:.2f} ms per batch "
          f"-> one driver feeds about {1 / (write * per_worker):.0f} workers")
    print(f"  same rows: {pool_rows == ray_rows} ({len(ray_rows)} grasps)")


if __name__ == "__main__":
    main()
