#!/usr/bin/env python3
"""The transfer-quality paper's transfer qualities: milliseconds per grasp for all four TQ on one core, at
--points object points (the object's TransferScene, P_g with its OWS and Q_g, built once and
shared by every grasp, its seconds printed apart), and how close MBB-P_h is to minimal.

Target (the transfer issue): all four TQ of one grasp <= 50 ms at 5,000 points. The seed
gives no time. The box: trimesh's hull-face search against the best of --rotations random
orientations (each the axis box of the hand's vertices turned; a ratio below 1 means trimesh
found the smaller box), and against the axis box in the hand frame.

Usage: python scripts/bench_transfer.py [--hand allegro_right] [--object cookie_box] [--grasps 20]
       [--points 5000] [--db bench_transfer.db]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.db import GraspDatabase  # noqa: E402
from bimanual.geometry.objects import resolve_object  # noqa: E402
from bimanual.kinematics.hands import hand_model  # noqa: E402
from bimanual.progress import Progress  # noqa: E402
from bimanual.synthesis.build import build_grasps  # noqa: E402
from bimanual.transfer.clouds import minimum_box  # noqa: E402
from bimanual.transfer.quality import TransferScene  # noqa: E402


def random_search_volume(points: np.ndarray, rotations: int, rng) -> float:
    """The smallest axis-box volume of the points over random orientations."""
    from scipy.spatial.transform import Rotation

    best = np.inf
    for matrix in Rotation.random(rotations, random_state=rng.integers(1 << 31)).as_matrix():
        turned = points @ matrix
        best = min(best, float(np.prod(np.ptp(turned, axis=0))))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hand", default="allegro_right")
    parser.add_argument("--object", default="cookie_box")
    parser.add_argument("--grasps", type=int, default=20)
    parser.add_argument("--points", type=int, default=5000)
    parser.add_argument("--rotations", type=int, default=20000)
    parser.add_argument("--db", default="bench_transfer.db")
    args = parser.parse_args()
    with Progress(args.grasps, f"{args.hand} on {args.object}") as bar:      # not timed
        build_grasps(args.hand, args.object, args.db, args.grasps, progress=bar)
    hand = hand_model(args.hand)
    target = resolve_object(args.object)
    with GraspDatabase(args.db, create=False) as database:
        grasps = database.grasps(hand.spec.name, target.name)[:args.grasps]

    start = time.perf_counter()
    scene = TransferScene(target, args.points)
    print(f"{args.object}: P_g of {len(scene.points)} points, its OWS ({scene.wrenches.shape[0] * scene.wrenches.shape[1]} "
          f"wrenches) and Q_g = {scene.q_g:.4f}: {time.perf_counter() - start:.2f} s, once per object")
    times, results = [], []
    for grasp in grasps:
        start = time.perf_counter()
        results.append(scene.quality(hand, grasp))
        times.append(time.perf_counter() - start)
    times = np.array(times) * 1e3
    shortcut = sum(r.q_p == r.q_g for r in results)
    print(f"all four TQ of one grasp ({args.hand}, {len(grasps)} grasps, one core): median {np.median(times):.0f} ms, "
          f"mean {times.mean():.0f} ms, max {times.max():.0f} ms (target 50 ms: {np.median(times) / 50:.1f} x); "
          f"{shortcut} grasps kept Q_g's hull whole (Q_p = Q_g at once)")
    print(f"   TQ_MQ {np.mean([r.tq_mq for r in results]):.3f}, TQ_GQ {np.median([r.tq_gq for r in results]):.2f} "
          f"(median), TQ_SA {np.mean([r.tq_sa for r in results]):.3f}, TQ_NP {np.mean([r.tq_np for r in results]):.3f} (means)")

    rng = np.random.default_rng(0)
    ratios, axis_ratios = [], []
    for grasp in grasps[:5]:
        vertices = hand.surface_vertices(np.eye(4), hand.configuration(grasp.joints))
        box = minimum_box(vertices)
        ratios.append(box.volume / random_search_volume(vertices, args.rotations, rng))
        axis_ratios.append(box.volume / float(np.prod(np.ptp(vertices, axis=0))))
    print(f"MBB-P_h (trimesh oriented_bounds) / best of {args.rotations} random orientations: "
          f"{', '.join(f'{r:.3f}' for r in ratios)}; / the axis box in the hand frame: "
          f"{', '.join(f'{r:.3f}' for r in axis_ratios)}")


if __name__ == "__main__":
    main()
