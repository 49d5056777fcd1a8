#!/usr/bin/env python3
"""The characterisation paper's analyses on our hands and objects, printed next to the paper's values.

1. Variability (Table 7): median, mean, sd, min, max, 10th/90th percentiles per metric.
2. Correlations (Table 8): Pearson and Spearman between the metrics.
3. Sensitivity (section 6, Table 10): GSI_N per metric from reference grasps perturbed by
   1 cm / 0.1 rad and closed again, and the share of variants that stay force closure
   (the paper: about 20 %).

The grasps are built into --db (kept, so a rerun reuses them). The paper used 7 hands,
126 objects and 882,000 grasps, with mu = 0.4 for every object (section 3.3): so do the
defaults here (--friction; the catalogue's own values stay for planning). They take a few
minutes on two cores.

Usage: python scripts/reproduce_characterisation.py [--db seed001.db] [--grasps 60] [--references 5] [--variations 20]
                                           [--friction 0.4]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.db import GraspDatabase  # noqa: E402
from bimanual.geometry.objects import resolve_object  # noqa: E402
from bimanual.grasp.analysis import (  # noqa: E402
    correlation_matrices,
    global_sensitivity_index,
    normalized_gsi,
)
from bimanual.grasp.normalization import TABLE_7, Statistics  # noqa: E402
from bimanual.kinematics.hands import hand_model  # noqa: E402
from bimanual.progress import Progress  # noqa: E402
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet  # noqa: E402
from bimanual.synthesis.build import build_grasps  # noqa: E402
from bimanual.synthesis.grasps import open_hand_area, synthesize  # noqa: E402
from bimanual.synthesis.sensitivity import sensitivity_study  # noqa: E402

HANDS = ("panda_gripper", "allegro_right")
OBJECTS = ("cylinder_193g", "coffee_mug", "milk_box", "feeding_bottle", "tape_reel")
PAPER_GSI_N = {"Q_A1": 23.19, "Q_A2": 30.12, "Q_A3": 25.39, "Q_B1": 12.76, "Q_B2": 33.23, "Q_B3": 35.91,
               "Q_C1": 31.76, "Q_C2": 27.98, "Q_D1": 15.25, "Q_D2": 25.88}
PAPER_SPEARMAN = {("Q_A1", "Q_A2"): 0.86, ("Q_A1", "Q_A3"): 0.98, ("Q_A2", "Q_A3"): 0.79, ("Q_C1", "Q_C2"): 0.59,
                  ("Q_A1", "Q_C2"): 0.49, ("Q_D1", "Q_D2"): 0.48, ("Q_B1", "Q_B3"): 0.03}
PAPER_PEARSON = {("Q_A1", "Q_A2"): 0.65, ("Q_A1", "Q_A3"): 0.86, ("Q_A2", "Q_A3"): 0.31, ("Q_C1", "Q_C2"): 0.66,
                 ("Q_A1", "Q_C2"): 0.38, ("Q_D1", "Q_D2"): 0.40, ("Q_B1", "Q_B3"): 0.03}
METRICS = tuple(TABLE_7)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--db", default="seed001.db")
    parser.add_argument("--grasps", type=int, default=60, help="force-closure grasps per hand and object")
    parser.add_argument("--references", type=int, default=5, help="reference grasps per hand and object")
    parser.add_argument("--variations", type=int, default=20, help="perturbed variants per reference (paper: 50)")
    parser.add_argument("--friction", type=float, default=0.4, help="friction of every object (paper: 0.4)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    objects = {name: {"catalogue": name, "friction": args.friction} for name in OBJECTS}

    for hand in HANDS:
        for name in OBJECTS:
            with Progress(args.grasps, f"{hand} on {name} (mu {args.friction})") as bar:
                build_grasps(hand, objects[name], args.db, args.grasps, seed=args.seed, progress=bar)
    with GraspDatabase(args.db, create=False) as database:
        grasps = [g for g in database.grasps() if g.hand in HANDS and g.object in OBJECTS]
    table = {m: np.array([g.metrics.get(m, np.nan) for g in grasps]) for m in METRICS}

    print(f"\n1. Variability over {len(grasps)} force-closure grasps ({len(HANDS)} hands x {len(OBJECTS)} objects); "
          "paper's values in brackets (882,000 grasps)")
    print(f"{'metric':8}{'median':>18}{'mean':>18}{'sd':>18}{'p10':>18}{'p90':>18}{'n':>6}")
    ours = {}
    for metric in METRICS:
        values = table[metric][np.isfinite(table[metric])]
        if len(values) < 2:
            print(f"{metric:8}  (not defined for these hands)")
            continue
        stats = ours[metric] = Statistics.of(values)
        paper = TABLE_7[metric]
        cells = [(stats.median, paper[0]), (stats.mean, paper[1]), (stats.sd, paper[2]), (stats.p10, paper[5]),
                 (stats.p90, paper[6])]
        print(f"{metric:8}" + "".join(f"{a:>9.4f} [{b:>6.3f}]" for a, b in cells) + f"{stats.count:>6}")

    print("\n2. Correlations, each pair over the grasps that have both (Q_B2 and Q_B3 are not defined for the "
          "two-finger gripper)")
    print(f"{'pair':16}{'Pearson':>10}{'paper':>8}{'Spearman':>10}{'paper':>8}{'grasps':>8}")
    for pair in PAPER_SPEARMAN:
        if all(p in ours for p in pair):
            correlations = correlation_matrices({name: table[name] for name in pair})
            print(f"{pair[0] + '-' + pair[1]:16}{correlations.pearson[0, 1]:>10.2f}{PAPER_PEARSON[pair]:>8.2f}"
                  f"{correlations.spearman[0, 1]:>10.2f}{PAPER_SPEARMAN[pair]:>8.2f}{correlations.samples:>8}")

    print(f"\n3. Sensitivity: {args.references} references x {args.variations} variants per hand and object "
          "(1 cm, 0.1 rad)")
    si_per_object = {m: [] for m in METRICS}
    printed_per_object = {m: [] for m in METRICS}
    generated = kept = 0
    rng = np.random.default_rng(args.seed)
    for hand_name in HANDS:
        hand = hand_model(hand_name)
        area = open_hand_area(hand)
        for name in OBJECTS:
            target = resolve_object(objects[name])
            body = target.collision_body()
            pair = [g for g in grasps if g.hand == hand_name and g.object == name]
            chosen = rng.choice(len(pair), size=min(args.references, len(pair)), replace=False)
            hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), args.seed)
            references = [synthesize(hand, target, body, hypotheses[pair[k].hypothesis], area) for k in chosen]
            result = sensitivity_study(hand, target, body, [r for r in references if r and r.force_closure],
                                       args.variations, seed=args.seed, area_max=area)
            generated, kept = generated + result.generated, kept + result.kept
            for metric, value in result.si.items():
                if metric in si_per_object:
                    si_per_object[metric].append(value)
                    printed_per_object[metric].append(result.si_printed[metric])
    print(f"   variants kept (force closure, no initial collision): {100 * kept / max(generated, 1):.1f} % of "
          f"{generated}   paper: 20.06 %")
    print(f"{'metric':8}{'GSI_N %':>10}{'printed':>9}{'paper':>8}   (GSI_N: root-mean-square sigma_x; printed: "
          "the paper's formula, which shrinks with the number of variants)")
    for metric in METRICS:
        if si_per_object[metric] and metric in ours:
            thresholds = ours[metric].thresholds("percentiles")
            if thresholds[1] > thresholds[0]:
                gsi = normalized_gsi(global_sensitivity_index(si_per_object[metric]), thresholds)
                printed = normalized_gsi(global_sensitivity_index(printed_per_object[metric]), thresholds)
                print(f"{metric:8}{gsi:>10.2f}{printed:>9.2f}{PAPER_GSI_N[metric]:>8.2f}")


if __name__ == "__main__":
    main()
