#!/usr/bin/env python3
"""The characterisation paper's analyses on our hands and objects, printed next to the paper's values.

1. Variability (Table 7): median, mean, sd, 10th/90th percentiles per metric.
2. Correlations (Table 8): Pearson and Spearman between every pair of metrics.
3. Sensitivity (section 6, Table 10): GSI_N per metric from reference grasps perturbed by
   1 cm / 0.1 rad and closed again, and the share of variants that stay force closure
   (the paper: about 20 %).

Each of our values comes with a 95 % bootstrap interval over the hand-object pairs (their
grasps, or their sensitivity indices, drawn as a whole), and each table ends with a line that
counts the paper's values the intervals hold: Table 7's median, p10 and p90 (30 cells),
Table 8's 45 pairs, Table 10's 10 metrics.

The grasps and the reference grasps' variants are built into --db (kept, so a rerun reuses
them and a killed one continues where it stopped), on every core (--workers) or on a Ray
cluster (--ray [ADDRESS]). The paper used 7 hands, 126 objects, 1,000 grasps per hand and
object, 20 references per pair and 50 variations per reference, with mu = 0.4 for every
object (section 3.3; --friction; the catalogue's own values stay for planning).
A grasp or variant counts as the paper's do: in force closure on the point contacts its
metrics see (one per touching link); the database keeps every grasp in force closure on its
contact patches, and --closure patches counts those.
The defaults (the Allegro and the Hey5, 5 objects, 60 grasps) take a few minutes on two cores; --hands all
--objects all takes every bundled robot hand (one of each left/right pair) and catalogue
object, skipping a pair where the hand cannot grasp the object; --paper is the paper's sizes
over all of them, with its variable approach angle (hours on two cores).

The paper's Fig. 9 (GSI_N against the number of variations, which settles from 50 on) comes
from one run of the largest set: --variations 300 --figure-9 fig9.png.

Usage: python scripts/reproduce_characterisation.py [--db seed001_uniform.db] [--grasps 60] [--references 5] [--variations 20]
                                           [--friction 0.4] [--hands all|H,H] [--objects all|O,O] [--figure-9 PNG]
                                           [--alpha-sampling uniform|grid] [--paper] [--workers N] [--ray [ADDRESS]]
"""

from __future__ import annotations

import argparse
import sys
import zlib
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.cli.common import add_ray_option, ray_cluster  # noqa: E402
from bimanual.db import GraspDatabase  # noqa: E402
from bimanual.errors import BimanualError, InvalidInputError  # noqa: E402
from bimanual.geometry.objects import catalogue, resolve_object  # noqa: E402
from bimanual.grasp.analysis import (  # noqa: E402
    correlation_matrices,
    global_sensitivity_index,
    normalized_gsi,
)
from bimanual.grasp.normalization import TABLE_7, Statistics  # noqa: E402
from bimanual.kinematics.hands import hand_spec_names  # noqa: E402
from bimanual.progress import Progress  # noqa: E402
from bimanual.synthesis.approach import ApproachParameters  # noqa: E402
from bimanual.synthesis.build import build_grasps, mesh_sha256  # noqa: E402
from bimanual.synthesis.sensitivity import SensitivityResult, study_references  # noqa: E402

# the multi-fingered hands: a parallel gripper's grasps touch with two links, two point contacts,
# which are never in force closure (Baxter's: 2 of 1,284 grasps under --paper)
HANDS = ("allegro_right", "hey5_right")
OBJECTS = ("cylinder_193g", "coffee_mug", "milk_box", "feeding_bottle", "tape_reel")
PAPER_GSI_N = {"Q_A1": 23.19, "Q_A2": 30.12, "Q_A3": 25.39, "Q_B1": 12.76, "Q_B2": 33.23, "Q_B3": 35.91,
               "Q_C1": 31.76, "Q_C2": 27.98, "Q_D1": 15.25, "Q_D2": 25.88}
METRICS = tuple(TABLE_7)
# the paper's Table 8, lower triangles in METRICS' order (Q_A1 .. Q_D2)
PAPER_TABLE_8 = {
    "Pearson": [[], [0.65], [0.86, 0.31], [-0.13, 0.07, -0.36], [0.21, 0.26, 0.16, 0.07],
                [-0.12, -0.15, -0.06, 0.03, 0.01], [0.34, 0.43, 0.24, 0.23, 0.22, -0.04],
                [0.38, 0.35, 0.33, 0.23, 0.22, -0.02, 0.66], [-0.20, -0.16, -0.09, -0.05, 0.17, 0.16, 0.16, 0.22],
                [-0.30, -0.17, -0.24, 0.00, 0.15, 0.18, -0.07, -0.01, 0.40]],
    "Spearman": [[], [0.86], [0.98, 0.79], [-0.04, 0.09, -0.05], [0.26, 0.34, 0.21, 0.08],
                 [-0.13, -0.22, -0.07, 0.03, 0.00], [0.34, 0.46, 0.26, 0.19, 0.27, -0.02],
                 [0.49, 0.56, 0.44, 0.23, 0.39, -0.02, 0.59], [-0.22, -0.31, -0.19, -0.01, 0.18, 0.11, 0.19, 0.31],
                 [-0.28, -0.24, -0.28, 0.05, 0.08, -0.06, 0.06, 0.32, 0.48]]}
PAPER_SIZES = {"grasps": 1000, "references": 20, "variations": 50, "hands": "all", "objects": "all",
               "alpha_sampling": "uniform"}                # section 4 and 6
TABLE_7_CELLS = {"median": 0, "p10": 5, "p90": 6}      # the cells of Table 7 compared (its thresholds' values)
DRAWS = 400                                            # bootstrap draws over hand-object pairs


def pair_bootstrap(groups: list[np.ndarray], statistic, rng) -> np.ndarray:
    """The 2.5 and 97.5 % points (2, ...) of ``statistic`` (of the pooled rows of a draw) over
    DRAWS draws of the hand-object pairs' row groups with replacement."""
    draws = [statistic(np.concatenate([groups[k] for k in rng.integers(0, len(groups), len(groups))]))
             for _ in range(DRAWS)]
    return np.nanpercentile(np.array(draws, dtype=float), [2.5, 97.5], axis=0)


def covered(interval, value) -> bool:
    return bool(interval[0] <= value <= interval[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--db", default=None,
                        help="the grasp database (default seed001_uniform.db; seed001.db with --alpha-sampling grid, "
                             "seed001_paper.db with --paper)")
    parser.add_argument("--grasps", type=int, default=60, help="force-closure grasps per hand and object")
    parser.add_argument("--references", type=int, default=5, help="reference grasps per hand and object")
    parser.add_argument("--variations", type=int, default=20, help="perturbed variants per reference (paper: 50)")
    parser.add_argument("--friction", type=float, default=0.4, help="friction of every object (paper: 0.4)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hands", default=",".join(HANDS),
                        help="comma-separated hands, or all (every bundled robot hand, one of each left/right pair)")
    parser.add_argument("--objects", default=",".join(OBJECTS), help="comma-separated catalogue objects, or all")
    parser.add_argument("--figure-9", default=None, metavar="PNG",
                        help="also GSI_N against the number of variations (the paper's Fig. 9: 10 to --variations, "
                             "from the first n generated of each reference), drawn into PNG")
    parser.add_argument("--alpha-sampling", choices=("grid", "uniform"), default="uniform",
                        help="the approach tilts: each ray's drawn from (0, pi/3] (uniform, default: the paper's "
                             "variable angle), or 0, pi/6 and pi/3 (grid: grasps build's default); give each kind its "
                             "own --db")
    parser.add_argument("--closure", choices=("points", "patches"), default="points",
                        help="the force closure a grasp or variant must have to count: on the metrics' point contacts "
                             "(points, default: the paper's, whose metrics see the contacts it tests; Q_C1 > 0) or on "
                             "the contact patches (patches: every grasp the database stores)")
    parser.add_argument("--paper", action="store_true",
                        help="the paper's sizes: " + ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in PAPER_SIZES.items())
                        + " (in place of any of those given; default --db seed001_paper.db)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    add_ray_option(parser)
    args = parser.parse_args()
    if args.paper:
        vars(args).update(PAPER_SIZES)
    args.db = args.db or ("seed001_paper.db" if args.paper else
                          "seed001.db" if args.alpha_sampling == "grid" else "seed001_uniform.db")
    try:
        with ray_cluster(args) as cluster:
            built, grasps, stored_per_hand, chosen, studies = build_and_study(args, cluster)
    except BimanualError as error:                             # one line, the database as it was
        sys.exit(f"reproduce_characterisation: {error}")
    report(args, built, grasps, stored_per_hand, chosen, studies)


def build_and_study(args, cluster) -> tuple:
    """Build the grasps of every hand and object, choose each pair's references and study
    them: (the pairs built, their grasps that count, {hand: its grasps stored}, {pair: its
    references}, {reference id: its study})."""
    approach = ApproachParameters(alpha_sampling=args.alpha_sampling)
    hand_names = [h for h in hand_spec_names() if not h.endswith("_left")] if args.hands == "all" \
        else args.hands.split(",")
    object_names = distinct_shapes(list(catalogue()) if args.objects == "all" else args.objects.split(","))
    objects = {name: {"catalogue": name, "friction": args.friction} for name in object_names}

    built = []
    for hand in hand_names:
        for name in object_names:
            try:
                with Progress(args.grasps, f"{hand} on {name} (mu {args.friction})") as bar:
                    build_grasps(hand, objects[name], args.db, args.grasps, seed=args.seed, progress=bar,
                                 parameters=approach, workers=args.workers, cluster=cluster)
                built.append((hand, name))
            except InvalidInputError as error:                # the hand cannot grasp this object
                print(f"skipped {hand} on {name}: {error}")
    if not built:
        raise InvalidInputError("no hand could grasp any of the objects (the reasons are above)")
    with GraspDatabase(args.db, create=False) as database:
        stored = [g for g in database.grasps() if (g.hand, g.object) in built]
    grasps = [g for g in stored if counts(g.metrics, args.closure)]
    stored_per_hand = Counter(g.hand for g in stored)
    chosen = {}
    for pair in dict.fromkeys(built):
        candidates = [g for g in grasps if (g.hand, g.object) == pair]
        if candidates:                                       # each pair's references drawn on their own
            choices = np.random.default_rng([args.seed, zlib.crc32(" on ".join(pair).encode())])
            picks = choices.choice(len(candidates), size=min(args.references, len(candidates)), replace=False)
            chosen[pair] = [candidates[k] for k in picks]
    references = [g for pair in chosen.values() for g in pair]
    with Progress(len(references), f"{len(references)} references x {args.variations} variants") as bar:
        studies = study_references(args.db, references, objects, approach, args.variations, args.seed, args.workers,
                                   cluster, bar)
    return built, grasps, stored_per_hand, chosen, studies


def distinct_shapes(object_names: list[str]) -> list[str]:
    """The objects of distinct meshes: of those that share one (the two cylinders, which differ
    only in mass, and no metric here sees the mass), the first."""
    first_of = {}
    for name in object_names:
        first = first_of.setdefault(mesh_sha256(resolve_object(name).mesh), name)
        if first != name:
            print(f"left out {name}: the mesh of {first} (only its mass differs, which none of these metrics sees)")
    return list(first_of.values())


def counts(metrics: dict | None, closure: str) -> bool:
    """Whether a grasp or variant (its metrics, None: not in force closure on its patches)
    counts: in force closure on its point contacts (``closure`` "points": Q_C1 > 0, epsilon
    of their wrench space) or on its patches."""
    return metrics is not None and (closure == "patches" or metrics.get("Q_C1", 0.0) > 0.0)


def report(args, built: list, grasps: list, stored_per_hand: Counter, chosen: dict, studies: dict) -> None:
    """Print the grasps per hand, Tables 7, 8 and 10 (and draw Fig. 9) beside the paper's."""
    print(f"Grasps per hand: those counted (in force closure on their {args.closure}) of those stored, their median "
          "number of point contacts, and each metric's median")
    print(f"{'hand':22}{'counted':>17}{'contacts':>9}" + "".join(f"{m:>9}" for m in METRICS))
    for hand, stored in stored_per_hand.items():
        own = [g for g in grasps if g.hand == hand]
        medians = [np.nanmedian([g.metrics.get(m, np.nan) for g in own]) if own and any(m in g.metrics for g in own)
                   else np.nan for m in METRICS]
        contacts = np.median([len(g.point_contacts) for g in own]) if own else np.nan
        print(f"{hand:22}{f'{len(own)} of {stored}':>17}{contacts:>9.1f}" + "".join(f"{v:>9.3g}" for v in medians))
    table = {m: np.array([g.metrics.get(m, np.nan) for g in grasps]) for m in METRICS}

    pairs = sorted({(g.hand, g.object) for g in grasps})
    groups = [np.flatnonzero([(g.hand, g.object) == pair for g in grasps]) for pair in pairs]
    rng = np.random.default_rng(args.seed + 1)                 # the bootstrap's draws
    print(f"\n1. Variability over {len(grasps)} force-closure grasps ({len(pairs)} hand-object pairs); "
          "paper's values in brackets (882,000 grasps); median, p10 and p90 with a 95 % bootstrap interval over "
          "the pairs, * where it holds the paper's value")
    print(f"{'metric':8}{'median':>37}{'p10':>37}{'p90':>37}{'mean':>18}{'sd':>18}{'n':>6}")
    ours, cells_covered, cells = {}, 0, 0
    for metric in METRICS:
        values = table[metric][np.isfinite(table[metric])]
        if len(values) < 2:
            print(f"{metric:8}  (not defined for these hands)")
            continue
        stats = ours[metric] = Statistics.of(values)
        paper = TABLE_7[metric]
        column = table[metric]
        interval = pair_bootstrap([column[g] for g in groups],
                                  lambda v: np.nanpercentile(v, [50, 10, 90]) if np.isfinite(v).any() else
                                  np.full(3, np.nan), rng)
        line = f"{metric:8}"
        for k, (cell, index) in enumerate(TABLE_7_CELLS.items()):
            hit = covered(interval[:, k], paper[index])
            cells_covered, cells = cells_covered + hit, cells + 1
            value = (stats.median, stats.p10, stats.p90)[k]
            line += f"{value:>9.4g} [{paper[index]:>6.4g}] {interval[0, k]:>7.3g} to {interval[1, k]:<7.3g}{'*' if hit else ' '}"
        line += "".join(f"{a:>9.4g} [{b:>6.4g}]" for a, b in ((stats.mean, paper[1]), (stats.sd, paper[2])))
        print(line + f"{stats.count:>6}")
    print(f"   Table 7: {cells_covered} of {cells} cells (median, p10, p90) within our interval")

    print("\n2. Correlations (Table 8), each pair of metrics over the grasps that have both (Q_B2 and Q_B3 are "
          "not defined for two-finger grippers), with a 95 % bootstrap interval over the hand-object pairs")
    names = [m for m in METRICS if m in ours]
    for kind in ("Spearman", "Pearson"):
        hits, total = 0, 0
        print(f"{'pair':16}{kind:>10}{'paper':>8}{'interval':>16}")
        for i, first in enumerate(METRICS):
            for j, second in enumerate(METRICS[:i]):
                if first not in names or second not in names:
                    continue
                paired = np.column_stack([table[second], table[first]])

                def coefficient(rows, kind=kind):
                    data = paired[rows]
                    data = data[np.all(np.isfinite(data), axis=1)]
                    if len(data) < 3 or np.ptp(data[:, 0]) == 0 or np.ptp(data[:, 1]) == 0:
                        return np.nan
                    matrices = correlation_matrices({second: data[:, 0], first: data[:, 1]})
                    return (matrices.spearman if kind == "Spearman" else matrices.pearson)[0, 1]

                value = coefficient(np.arange(len(grasps)))
                interval = pair_bootstrap(groups, coefficient, rng)
                paper = PAPER_TABLE_8[kind][i][j]
                hit = covered(interval, paper)
                hits, total = hits + hit, total + 1
                print(f"{second + '-' + first:16}{value:>10.2f}{paper:>8.2f}  {interval[0]:>6.2f} to {interval[1]:<6.2f}"
                      f"{'*' if hit else ''}")
        print(f"   Table 8 ({kind}): {hits} of {total} pairs within our interval")

    print(f"\n3. Sensitivity: {args.references} references x {args.variations} variants per hand and object "
          "(1 cm, 0.1 rad)")
    si_per_object = {m: [] for m in METRICS}
    printed_per_object = {m: [] for m in METRICS}
    results = []
    for pair in chosen.values():
        held = [studies[g.id] for g in pair if studies[g.id] is not None]
        if not held:
            continue
        result = SensitivityResult.of([s["reference"] for s in held],
                                      [[v if counts(v, args.closure) else None for v in s["variants"]] for s in held])
        results.append(result)
        for metric, value in result.si.items():
            if metric in si_per_object:
                si_per_object[metric].append(value)
                printed_per_object[metric].append(result.si_printed[metric])
    generated, kept = sum(r.generated for r in results), sum(r.kept for r in results)
    print(f"   variants kept (force closure on their {args.closure}, no initial collision): {100 * kept / max(generated, 1):.1f} % of "
          f"{generated}   paper: 20.06 %")
    print(f"{'metric':8}{'GSI_N %':>10}{'interval':>18}{'printed':>9}{'paper':>8}   (GSI_N: root-mean-square "
          "sigma_x, a 95 % bootstrap interval over the hand-object pairs; printed: the paper's formula, which shrinks "
          "with the number of variants)")
    hits = total = 0
    for metric in METRICS:
        if si_per_object[metric] and metric in ours:
            thresholds = ours[metric].thresholds("percentiles")
            if thresholds[1] > thresholds[0]:
                si = np.array(si_per_object[metric], dtype=float)
                gsi = normalized_gsi(global_sensitivity_index(si), thresholds)
                interval = pair_bootstrap([si[[k]] for k in range(len(si))],
                                          lambda v: normalized_gsi(global_sensitivity_index(v), thresholds), rng)
                printed = normalized_gsi(global_sensitivity_index(printed_per_object[metric]), thresholds)
                hit = covered(interval, PAPER_GSI_N[metric])
                hits, total = hits + hit, total + 1
                print(f"{metric:8}{gsi:>10.2f}{interval[0]:>9.2f} to {interval[1]:<6.2f}{printed:>9.2f}"
                      f"{PAPER_GSI_N[metric]:>8.2f}{'*' if hit else ''}")
    print(f"   Table 10: GSI_N of {hits} of {total} metrics within our interval")
    if args.figure_9:
        figure_9(results, ours, args.variations, args.figure_9)


def figure_9(results: list, ours: dict, variations: int, path: str) -> None:
    """GSI_N of each metric over the first n variations generated of each reference (the
    paper's set sizes: 10 to 50 by 10, then by 50), printed and drawn into ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = [n for n in (10, 20, 30, 40, 50, *range(100, variations + 1, 50)) if n <= variations]
    names = [m for m in METRICS if m in ours and np.ptp(ours[m].thresholds("percentiles")) > 0]
    curves = {m: [] for m in names}
    for size in sizes:
        per_pair = [result.si_of_first(size) for result in results]
        for m in names:
            values = [si[m] for si in per_pair if m in si]
            curves[m].append(normalized_gsi(global_sensitivity_index(values), ours[m].thresholds("percentiles"))
                             if values else np.nan)
    print(f"\nFig. 9: GSI_N % against the variations generated per reference (rms sigma_x)")
    print(f"{'metric':8}" + "".join(f"{n:>7}" for n in sizes))
    for m in names:
        print(f"{m:8}" + "".join(f"{v:>7.1f}" for v in curves[m]))
    figure, axis = plt.subplots(figsize=(7, 4.5))
    for m in names:
        axis.plot(sizes, curves[m], marker="o", label=m)
    axis.set_xlabel("variations generated per reference grasp")
    axis.set_ylabel("GSI_N (%)")
    axis.set_title("GSI_N against the number of variations (the characterisation paper's Fig. 9)")
    axis.legend(ncol=2, fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    print(f"Fig. 9 (ours): {path}")


if __name__ == "__main__":
    main()
