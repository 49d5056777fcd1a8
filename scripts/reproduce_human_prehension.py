#!/usr/bin/env python3
"""León et al.'s experiment on the MyoHand: the 50 mm x 200 mm cylinder at 193 g and 464 g,
the paper's grasps with the distal phalanges, the twelve measures beside the paper's Table 1
ranges, their correlations next to its Tables 2 and 3, and the five aspects of its Fig. 8.

The paper's twelve grasps are three grasp types (cylindrical, claw, lateral, postures from a
subject's motion capture) x the cylinder vertical or horizontal x grasped at its centre or an
extreme. Here the postures are synthesised (bimanual.human.postures), all twelve, each with
the weight along the cylinder's axis (vertical) or across it (horizontal), each searched to
be held at 464 g (a posture that holds it holds the 193 g one) and measured at both weights.
The paper's hand had 25 degrees of freedom and 34 muscles; the MyoHand has 20 thumb and finger
joints (plus 3 of the wrist, held) and 39 muscle-tendon units with MuJoCo's wrapping paths.

Usage: python scripts/reproduce_human_prehension.py [--picture human_aspects.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.geometry.objects import catalogue_object  # noqa: E402
from bimanual.human.measures import human_grasp_measures  # noqa: E402
from bimanual.human.muscles import MusculoskeletalHand  # noqa: E402
from bimanual.human.kinds import GRASP_TYPES, ORIENTATIONS, POSITIONS  # noqa: E402
from bimanual.human.postures import load_direction, paper_grasp  # noqa: E402

OBJECTS = ("cylinder_193g", "cylinder_464g")
MEASURES = ("Q_A1", "Q_A2", "Q_A3", "Q_B1", "Q_B2", "Q_B3", "Q_C1", "Q_C2", "Q_C3", "Q_D1", "Q_D2", "Q_E1N")
# the paper's Table 1: each measure's range over its twelve grasps (Q_C3 and Q_E1N: 193 g, 464 g)
PAPER_RANGES = {"Q_A1": (0.0435, 0.3000), "Q_A2": (0.0675, 4.4394), "Q_A3": (0.0190, 0.1327),
                "Q_B1": (0.3591, 0.8720), "Q_B2": (0.1007, 0.1921), "Q_B3": (0.3419, 0.4257),
                "Q_C1": (0.0082, 0.0521), "Q_C2": (0.0043, 0.0115), "Q_D1": (0.7124, 0.8979),
                "Q_D2": (0.0006, 0.0061)}
PAPER_RANGES_BY_MASS = {"cylinder_193g": {"Q_C3": (0.0225, 0.0617), "Q_E1N": (0.9767, 0.9992)},
                        "cylinder_464g": {"Q_C3": (0.0218, 0.0555), "Q_E1N": (0.9169, 0.9960)}}
# the paper's Table 2 (193 g), lower triangle, rows and columns in MEASURES' order
PAPER_TABLE_2 = [
    [1.0], [1.0, 1.0], [1.0, 1.0, 1.0], [0.1, 0.2, 0.1, 1.0], [0.7, 0.5, 0.7, 0.0, 1.0],
    [0.1, 0.1, 0.1, 0.0, -0.1, 1.0], [0.2, 0.1, 0.2, 0.0, 0.7, -0.3, 1.0], [0.7, 0.7, 0.7, 0.1, 0.8, 0.3, 0.6, 1.0],
    [0.5, 0.5, 0.5, 0.0, 0.2, -0.1, 0.0, 0.3, 1.0], [0.0, -0.1, 0.0, 0.3, 0.2, -0.7, 0.4, -0.1, -0.4, 1.0],
    [-0.3, -0.3, -0.3, -0.7, -0.1, 0.2, 0.0, -0.2, 0.1, -0.4, 1.0],
    [0.4, 0.4, 0.4, 0.4, 0.2, 0.2, -0.2, 0.2, -0.2, 0.1, -0.5, 1.0]]
PAPER_TABLE_3 = {"Q_C3": [0.6, 0.5, 0.6, 0.0, 0.3, -0.1, 0.0, 0.3, 1.0, -0.4, 0.1, -0.1],
                 "Q_E1N": [0.4, 0.4, 0.4, 0.4, 0.2, 0.2, -0.2, 0.3, -0.1, 0.0, -0.4, 1.0]}
ASPECTS = (("restriction", "Q_A3"), ("force", "Q_C1"), ("manipulability", "Q_D2"), ("comfort", "Q_D1"),
           ("fatigue", "Q_E1N"))


def postures(hand, target, mass: float) -> list[tuple[str, str, str, object]]:
    """(type, orientation, position, grasp) of the 12 synthesised grasps, each searched to hold
    ``mass`` kg as its orientation loads it (the heavier cylinder's: a grasp that holds it
    holds the lighter one, so both objects are measured in the same postures, as in the paper)."""
    return [(grasp_type, orientation, position, paper_grasp(hand, target, grasp_type, position, orientation, mass))
            for grasp_type in GRASP_TYPES for position in POSITIONS for orientation in ORIENTATIONS]


def measured(hand, grasps: list, name: str) -> list[dict]:
    target = catalogue_object(name)
    rows = []
    for grasp_type, orientation, position, grasp in grasps:
        down = load_direction(grasp.world_T_object, target, orientation, hand)
        result = human_grasp_measures(hand, grasp, target, gravity=down)
        row = {"label": f"{grasp_type} {orientation} {position}", "position": position,
               **{m: result["metrics"].get(m) for m in MEASURES}, "held": result["held"]}
        if not row["held"]:             # Q_C3 is 0 by definition there: not a value of the paper's
            row["Q_C3"] = row["Q_E1N"] = None
        rows.append(row)
    return rows


def print_ranges(rows: list[dict], name: str) -> int:
    """Our range of each measure beside the paper's Table 1 range; returns how many overlap."""
    paper = {**PAPER_RANGES, **PAPER_RANGES_BY_MASS[name]}
    overlapping = 0
    print(f"Table 1 ranges, {name}: ours [min, max] / the paper's")
    for m in MEASURES:
        values = [float(r[m]) for r in rows if r[m] is not None]
        low, high = paper[m]
        if values:
            meets = min(values) <= high and max(values) >= low
            overlapping += meets
            print(f"  {m:6s} [{min(values):.4g}, {max(values):.4g}] / [{low}, {high}]  {'overlap' if meets else '-'}")
        else:
            print(f"  {m:6s} none (no grasp held) / [{low}, {high}]  -")
    print(f"  {overlapping} of {len(MEASURES)} measures overlap")
    return overlapping


def correlations(rows: list[dict]) -> np.ndarray:
    values = np.array([[np.nan if r[m] is None else float(r[m]) for m in MEASURES] for r in rows])
    matrix = np.full((len(MEASURES), len(MEASURES)), np.nan)
    for i in range(len(MEASURES)):
        for j in range(len(MEASURES)):
            pair = values[:, [i, j]]
            pair = pair[np.all(np.isfinite(pair), axis=1)]
            if len(pair) > 2 and pair[:, 0].std() > 0 and pair[:, 1].std() > 0:
                matrix[i, j] = np.corrcoef(pair.T)[0, 1]
    return matrix


def print_table(rows: list[dict], title: str) -> None:
    print(title)
    print(f"{'grasp':32s}" + "".join(f"{m:>9s}" for m in MEASURES))
    for r in rows:
        print(f"{r['label']:32s}" + "".join("        -" if r[m] is None else f" {float(r[m]):8.3g}" for m in MEASURES))


def print_correlations(ours: np.ndarray, paper_rows, title: str) -> None:
    print(title + "  (each cell: ours / paper)")
    print(f"{'':7s}" + "".join(f"{m:>12s}" for m in MEASURES))
    for i, m in enumerate(MEASURES):
        cells = []
        for j in range(i + 1):
            mine = "  nan" if np.isnan(ours[i, j]) else f"{ours[i, j]:+.1f}"
            cells.append(f"{mine:>6s}/{paper_rows[i][j]:+.1f}")
        print(f"{m:7s}" + "".join(f"{c:>12s}" for c in cells))


def agreement(ours: np.ndarray, paper_rows) -> tuple[int, int, int, int]:
    """Of the lower triangle's cells off the diagonal, on the one-decimal values the tables print:
    how many are within 0.3 of the paper's, of how many; and where the paper's is at least
    0.2 in size, how many have its sign, of how many."""
    within = cells = signed = sized = 0
    for i in range(len(paper_rows)):
        for j in range(i):
            mine, theirs = round(float(ours[i, j]), 1), paper_rows[i][j]
            if np.isnan(mine):
                continue
            cells += 1
            within += round(abs(mine - theirs), 1) <= 0.3
            if abs(theirs) >= 0.2:
                sized += 1
                signed += mine * theirs > 0
    return within, cells, signed, sized


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--picture", default="human_aspects.png")
    args = parser.parse_args()
    objects = [catalogue_object(name) for name in OBJECTS]
    if len({o.mesh.extents.tobytes() for o in objects}) != 1:
        raise SystemExit("the two cylinders must have the same shape")
    hand = MusculoskeletalHand(object_mesh=objects[0].mesh)
    grasps = postures(hand, objects[0], max(o.mass for o in objects))
    light, heavy = (measured(hand, grasps, name) for name in OBJECTS)
    print_table(light, "Table 1 (ours), object 1 = 193 g")
    print_table(heavy, "\nTable 1 (ours), object 2 = 464 g")
    print()
    print_ranges(light, "cylinder_193g")
    print_ranges(heavy, "cylinder_464g")
    print()
    table_2 = correlations(light)
    print_correlations(table_2, PAPER_TABLE_2, "Table 2: Pearson correlations, 193 g")
    within, cells, signed, sized = agreement(table_2, PAPER_TABLE_2)
    print(f"Table 2: {within} of {cells} cells within 0.3 of the paper's; where the paper's is at least 0.2 in "
          f"size, {signed} of {sized} have its sign")
    ours = correlations(heavy)
    print("\nTable 3: Pearson correlations of Q_C3 and Q_E1N, 464 g (ours / paper)")
    for name, paper in PAPER_TABLE_3.items():
        i = MEASURES.index(name)
        print(f"{name:7s}" + "".join(f"{('nan' if np.isnan(v) else f'{v:+.1f}'):>6s}/{p:+.1f}" for v, p in zip(ours[i], paper)))
    held = sum(r["held"] for r in light), sum(r["held"] for r in heavy)
    print(f"\nheld by the muscles: {held[0]} of {len(light)} grasps at 193 g, {held[1]} of {len(heavy)} at 464 g "
          "(the others: no Q_C3 or Q_E1N, left out of the ranges and correlations)")
    plot_aspects(light, args.picture)
    print(f"Fig. 8 (ours): {args.picture}")


def plot_aspects(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(ASPECTS), figsize=(16, 4), sharey=True)
    for axis, (aspect, measure) in zip(axes, ASPECTS):
        values = [0.0 if r[measure] is None else float(r[measure]) for r in rows]
        colours = ["tab:blue" if r["position"] == "centre" else "tab:red" for r in rows]
        axis.bar(range(len(rows)), values, color=colours)
        axis.set_title(f"{aspect} ({measure})")
        axis.set_xticks(range(len(rows)))
        axis.set_xticklabels([r["label"].replace(" centre", "").replace(" extreme", "") for r in rows], rotation=90,
                             fontsize=6)
        axis.set_ylim(0, 1)
    figure.suptitle("León et al. Fig. 8 on the MyoHand, 193 g cylinder (blue: centred, red: extreme)")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
