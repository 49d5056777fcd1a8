#!/usr/bin/env python3
"""Sundaram et al.'s fusion experiment (Figs. 10-11) on Baxter: a two-hand grasp of the tape reel.

The reel (130 mm across) stands in front of Baxter; the left hand holds its rim on the +y
side and the right hand on the -y side, both approaching horizontally towards its axis. The
two arms' default maps (5 cm, 200 directions, 50 rolls; built on first use into the cache)
are fused constrained (R_nt: the reel only translates) and unconstrained (R_n: any rotation),
and the volumes are printed next to the seed's (SpaceJustin: 1.233 and 2.149 m^3). Front and
side views are written as PNGs.

Usage: python scripts/reproduce_bimanual_fusion.py [--center 0.75 0 0.15] [--output seed003_fusion]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.geometry.objects import catalogue_object  # noqa: E402
from bimanual.reachability.defaults import default_map  # noqa: E402
from bimanual.reachability.fusion import FusionMaps  # noqa: E402
from bimanual.reachability.maps import ReachabilityMap  # noqa: E402
from bimanual.reachability.plot import plot_fused_views  # noqa: E402
from bimanual.spatial import pose, rotation_about  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--center", type=float, nargs=3, default=[0.75, 0.0, 0.15], help="reel centre, world, m")
    parser.add_argument("--output", default="seed003_fusion", help="prefix of the PNG files")
    parser.add_argument("--maps", nargs=2, default=None, metavar=("LEFT.h5", "RIGHT.h5"),
                        help="use these Baxter maps instead of the default ones")
    args = parser.parse_args()
    reel = catalogue_object("tape_reel")
    radius = float(reel.size[0]) / 2.0
    center = np.asarray(args.center)
    # TCP z axes (approach) point at the reel's axis, horizontally along -y and +y
    left = pose(rotation_about([1, 0, 0], np.pi / 2), center + [0, radius, 0])
    right = pose(rotation_about([1, 0, 0], -np.pi / 2), center - [0, radius, 0])
    if args.maps:
        maps = [ReachabilityMap.load(path) for path in args.maps]
    else:
        maps = [default_map("baxter", "left"), default_map("baxter", "right")]
    fusion = FusionMaps(*maps)
    start = time.perf_counter()
    constrained = fusion.constrained(left, right)
    constrained_ms = (time.perf_counter() - start) * 1e3
    start = time.perf_counter()
    unconstrained = fusion.unconstrained(left, right)
    unconstrained_s = time.perf_counter() - start
    print(f"Baxter, tape reel ({2 * radius * 1000:.0f} mm) held at {center.tolist()} m, hands {2 * radius:.3f} m apart; "
          f"maps of {maps[0].samples:,} samples each")
    print(f"R_nt (translation only): {constrained.volume:.3f} m^3 ({constrained.voxels} voxels, {constrained_ms:.2f} ms)"
          f"   seed (SpaceJustin): 1.233 m^3")
    print(f"R_n  (any rotation):     {unconstrained.volume:.3f} m^3 ({unconstrained.voxels} voxels, {unconstrained_s:.2f} s)"
          f"   seed (SpaceJustin): 2.149 m^3")
    for name, fused in (("R_nt", constrained), ("R_n", unconstrained)):
        output = f"{args.output}_{name}.png"
        plot_fused_views(fused.grid, fused.occupied, maps, output,
                         title=f"{name}: {fused.volume:.3f} m^3, left hand locations (Baxter, tape reel)")
        print(f"   {output}")


if __name__ == "__main__":
    main()
