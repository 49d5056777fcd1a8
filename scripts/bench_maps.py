#!/usr/bin/env python3
"""Reachability map benchmark at the seed's resolution (5 cm voxels, 200 directions, 50 rolls),
every figure next to the Sundaram et al. figure or the issue's target, from one run.

1. Build time and coverage curve of Baxter's arms (cells reached against samples), both arms
   self-collision filtered (as `bimanual maps build` does by default) and the left one
   unfiltered. Converged means a run four times longer adds under 1 % of the cells: the build
   stops once the samples after its first quarter added under 1 % (target: converged in <= 10
   min), and the map's size on disk.
2. Queries per millisecond in batches of 100,000 poses (seed: about 3,500; target >= 10,000).
3. R_nt (constrained) and R_n (unconstrained) fusion times for a two-hand grasp, one core,
   maps loaded (seed: 10 ms and 7 s; targets <= 1 ms and <= 20 ms); R_n also in a batch of
   distinct pairs, as the planner runs it.
4. `bimanual maps fuse` in a fresh process: wall time, peak memory and the seconds it reports
   (targets: <= 2 s, <= 500 MB; constrained <= 1 ms, unconstrained <= 20 ms reported).

Parts 2-4 use the filtered maps (or the ones given with --maps). The IK check of a map is
`bimanual maps check MAP.h5 --poses 2000`.

Usage: python scripts/bench_maps.py [--samples 2000000000] [--folder bench_maps] [--skip-after 8]
                                   [--filtered-only] [--maps LEFT.h5 RIGHT.h5]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.progress import Progress  # noqa: E402
from bimanual.defaults import MAP_BATCH_SIZE, MAP_SAMPLES, MAP_SKIP_AFTER  # noqa: E402
from bimanual.reachability.build import added_after_first_quarter, build_map, converged  # noqa: E402
from bimanual.reachability.fusion import FusionMaps  # noqa: E402
from bimanual.reachability.maps import ReachabilityMap  # noqa: E402
from bimanual.spatial import pose, rotation_about  # noqa: E402


def distinct_pairs(hand_1: np.ndarray, count: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``count`` grasp pairs at hand_1's position: hand 1 in random orientations, hand 2 in a
    random orientation relative to it, 0.2 m away in a random direction (no two pairs share
    their relative pose, so nothing of one pair's fusion serves another's)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    first, second = np.repeat(np.eye(4)[None], count, 0), np.repeat(np.eye(4)[None], count, 0)
    first[:, :3, :3] = Rotation.random(count, random_state=seed).as_matrix()
    first[:, :3, 3] = hand_1[:3, 3]
    second[:, :3, :3] = first[:, :3, :3] @ Rotation.random(count, random_state=seed + 1).as_matrix()
    directions = rng.normal(size=(count, 3))
    second[:, :3, 3] = first[:, :3, 3] + 0.2 * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    return first, second


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=MAP_SAMPLES,
                        help="at most this many configurations per arm (the build stops when converged)")
    parser.add_argument("--folder", default="bench_maps", help="where the maps are written (kept)")
    parser.add_argument("--skip-after", type=int, default=MAP_SKIP_AFTER,
                        help=f"the filtered builds' skip (default {MAP_SKIP_AFTER}; 0: test every sample, as before)")
    parser.add_argument("--filtered-only", action="store_true", help="leave out the unfiltered build of the left arm")
    parser.add_argument("--maps", nargs=2, metavar=("LEFT.h5", "RIGHT.h5"), default=None,
                        help="time queries and fusion on these Baxter maps (e.g. the default ones in the cache "
                             "folder) instead of building new ones")
    args = parser.parse_args()
    folder = Path(args.folder)
    folder.mkdir(exist_ok=True)
    if args.maps:
        print(f"1. Build: skipped, maps given ({args.maps[0]}, {args.maps[1]})")
    else:
        print("1. Build, Baxter, 5 cm / 200 directions / 50 rolls, all cores; self-collision filtered (the default, "
              f"keys skipped after {args.skip_after} colliding samples) and, for the left arm, unfiltered")
        builds = [("left", True), ("right", True)] + ([] if args.filtered_only else [("left", False)])
        for arm, filtered in builds:
            timed_build(arm, filtered, args, folder)
    paths = args.maps or (folder / "baxter_left.h5", folder / "baxter_right.h5")     # the filtered maps
    left, right = (ReachabilityMap.load(path) for path in paths)
    rng = np.random.default_rng(0)
    poses = np.repeat(np.eye(4)[None], 100_000, axis=0)
    poses[:, :3, 3] = rng.uniform(left.grid.lower, left.grid.upper, (100_000, 3))
    poses[:, :3, :3] = left.bins.rotation_of(rng.integers(0, left.bins.count, 100_000))
    left.query(poses[:10])
    rates = {}
    for threads in (1, os.cpu_count() or 1):
        numba.set_num_threads(threads)
        rates[threads] = len(poses) / (fastest(lambda: left.query(poses), 5)[0] * 1e3)
    print("\n2. Queries in batches of 100,000: " + ", ".join(f"{rate:,.0f} per ms on {threads} core(s)"
                                                           for threads, rate in rates.items())
          + " (seed: about 3,500; target >= 10,000)")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})      # one core from here on
    numba.set_num_threads(1)
    hand_1 = pose(rotation_about([1, 0, 0], np.pi / 2), [0.75, 0.12, 0.15])
    hand_2 = pose(rotation_about([1, 0, 0], -np.pi / 2), [0.75, -0.12, 0.15])
    FusionMaps(left, right)              # compiles the kernels (cached on disk after the first run)
    start = time.perf_counter()
    fusion = FusionMaps(left, right)
    prepare_s = time.perf_counter() - start
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    fusion.constrained(hand_1, hand_2)
    start = time.perf_counter()
    for _ in range(20):
        constrained = fusion.constrained(hand_1, hand_2)
    constrained_ms = (time.perf_counter() - start) / 20 * 1e3
    # the first call also compiles the binning loop
    unconstrained_s, unconstrained = fastest(lambda: fusion.unconstrained(hand_1, hand_2), 3)
    batch = 64
    batch_1, batch_2 = distinct_pairs(hand_1, batch)
    fusion.unconstrained_volumes(batch_1[:2], batch_2[:2])
    start = time.perf_counter()
    fusion.unconstrained_volumes(batch_1, batch_2)
    batch_ms = (time.perf_counter() - start) / batch * 1e3
    print(f"\n3. Fusion, hands 0.24 m apart facing each other, one core: preparing the two maps "
          f"{prepare_s:.2f} s (their compact columns read from beside the files; before: 32.5 s), peak memory of this process {peak_mb:,.0f} MB (it holds both maps' bits for "
          f"part 2; `maps fuse`'s is in part 4); R_nt {constrained_ms:.3f} ms (seed 10 ms, target <= 1 ms), {constrained.volume:.3f} m^3; "
          f"R_n {unconstrained_s * 1e3:.1f} ms (seed 7 s, before 480-850 ms, then 47 ms, target <= 20 ms), "
          f"{unconstrained.volume:.3f} m^3; R_n in a batch of {batch} distinct pairs (random orientations, "
          f"hands 0.2 m apart) {batch_ms:.1f} ms per pair (then 41 ms)")
    print("\n4. `bimanual maps fuse` in a fresh process, the same hands (targets: wall <= 2 s, peak <= 500 MB; "
          "reported seconds: constrained <= 1 ms, unconstrained <= 20 ms)")
    for mode, before in (("constrained", "2.49 s, 453 MB, reported 0.30 s; then 1.28 s, 215 MB, 0.22 ms"),
                         ("unconstrained", "2.88 s, 890 MB, reported 1.44 s; then 1.39 s, 309 MB, 70 ms")):
        wall, peak_mb, report = fuse_in_fresh_process(paths, hand_1, hand_2, mode, folder)
        print(f"   {mode}: wall {wall:.2f} s, peak {peak_mb:,.0f} MB, reported {report['seconds'] * 1e3:.2f} ms "
              f"(the first run {report['first_run_seconds']:.2f} s, loading the compiled kernels); "
              f"before: {before}")


def timed_build(arm: str, filtered: bool, args, folder: Path) -> None:
    """Build one of Baxter's maps (from nothing) and print its time, its convergence and its
    coverage curve, next to the issue's target and the figures before."""
    path = folder / (f"baxter_{arm}.h5" if filtered else f"baxter_{arm}_unfiltered.h5")
    path.unlink(missing_ok=True)
    start = time.perf_counter()
    with Progress(-(-args.samples // MAP_BATCH_SIZE), f"baxter {arm}{'' if filtered else ' unfiltered'}") as bar:
        built = build_map("baxter", arm, path, samples=args.samples, self_collision=filtered,
                          skip_after=args.skip_after, progress=bar)
    seconds = time.perf_counter() - start
    total_samples, total_cells = built.coverage[-1]
    added = added_after_first_quarter(built.coverage)
    state = "converged" if converged(built.coverage) else "not converged"
    before = ("before: not converged in 10 min (300 M samples, 137.9 M cells in 15.5 min, 3.6 % after the first "
              "quarter)") if filtered else "before: 457-500 s"
    print(f"   {arm}, {'filtered' if filtered else 'unfiltered'}: {total_samples:,} samples in {seconds:.0f} s "
          f"({total_samples / seconds:,.0f} per s); {total_cells:,} cells; the last 3/4 of the samples added "
          f"{100 * added:.2f} % ({state}; target < 1 % within 600 s; "
          f"{before}); {path.stat().st_size / 1e6:.1f} MB on disk")
    print("   coverage curve (samples: cells):", ", ".join(f"{s // 1_000_000}M: {c:,}"
                                                     for s, c in built.coverage[:: max(1, len(built.coverage) // 8)]))


def fastest(call, repeats: int):
    """The shortest wall seconds of ``repeats`` calls, and the last call's result."""
    best, result = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = call()
        best = min(best, time.perf_counter() - start)
    return best, result


def fuse_in_fresh_process(paths, hand_1, hand_2, mode: str, folder: Path) -> tuple[float, float, dict]:
    """Wall seconds, peak resident MB and the JSON report of one `bimanual maps fuse` run."""
    import json
    import subprocess

    grasps = []
    for name, hand in (("left", hand_1), ("right", hand_2)):
        grasps.append(folder / f"fuse_{name}.json")
        grasps[-1].write_text(json.dumps({"world_T_tcp": hand.tolist()}))
    arguments = ["maps", "fuse", str(paths[0]), str(paths[1]), "--grasp-left", str(grasps[0]),
                 "--grasp-right", str(grasps[1]), "--mode", mode, "--json"]
    # the CLI run as `python -m bimanual.cli`, printing its peak resident memory (VmHWM: of this
    # program alone; a child's ru_maxrss would count the bench's own memory, copied at fork)
    script = ("import atexit, runpy, sys\n"
              "atexit.register(lambda: print(*(line.split()[1] for line in open('/proc/self/status') "
              "if line.startswith('VmHWM')), file=sys.stderr))\n"
              f"sys.argv = ['bimanual'] + {arguments!r}\n"
              "runpy.run_module('bimanual.cli', run_name='__main__')\n")
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            cwd=Path(__file__).resolve().parents[1])
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"maps fuse failed: {result.stderr}")
    peak_kb = float(result.stderr.strip().splitlines()[-1])
    return wall, peak_kb / 1024, json.loads(result.stdout)


if __name__ == "__main__":
    main()
