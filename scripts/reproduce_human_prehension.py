#!/usr/bin/env python3
"""León et al.'s experiment on the MyoHand: the 50 mm x 200 mm cylinder at 193 g and 464 g,
twelve grasps, the twelve measures, their correlations next to the paper's Tables 2 and 3,
and the five aspects of its Fig. 8.

The paper's twelve grasps are three grasp types (cylindrical, claw, lateral, postures from a
subject's motion capture) x the cylinder vertical or horizontal x grasped at its centre or an
extreme. There is no motion capture here: the hand closes on its own (bimanual.human.closure),
so our twelve are three placements of the cylinder's axis across the palm (turned 0, +20 and
-20 degrees about the palm's normal) x the weight along the cylinder's axis ("vertical") or
across it ("horizontal") x centred or 70 mm towards an end ("extreme"). The paper's hand had
25 degrees of freedom and 34 muscles (tendons as straight lines, Landsmeer's model for the
extensors); the MyoHand has 20 thumb and finger joints (plus 3 of the wrist, held) and 39
muscle-tendon units with MuJoCo's wrapping paths, so the forces and Q_E1 differ in scale.

Usage: python scripts/reproduce_human_prehension.py [--picture seed000_aspects.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.geometry.objects import catalogue_object  # noqa: E402
from bimanual.human.closure import close_hand, palm_pose  # noqa: E402
from bimanual.human.measures import human_grasp_measures  # noqa: E402
from bimanual.human.muscles import MusculoskeletalHand  # noqa: E402

MEASURES = ("Q_A1", "Q_A2", "Q_A3", "Q_B1", "Q_B2", "Q_B3", "Q_C1", "Q_C2", "Q_C3", "Q_D1", "Q_D2", "Q_E1N")
TILTS = (0.0, np.radians(20), np.radians(-20))
EXTREME = 0.07                       # m from the centre along the axis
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


def grasps(name: str) -> list[dict]:
    target = catalogue_object(name)
    hand = MusculoskeletalHand(object_mesh=target.mesh)
    axis = np.eye(3)[int(np.argmax(target.mesh.extents))]
    rows = []
    for k, tilt in enumerate(TILTS):
        for position, offset in (("centre", 0.0), ("extreme", EXTREME)):
            grasp = close_hand(hand, palm_pose(hand, axis, offset, tilt))
            world_axis = grasp.world_T_object[:3, :3] @ axis
            down = np.array([0.0, 0.0, -1.0])
            across = down - (down @ world_axis) * world_axis           # the weight across the axis
            for orientation, gravity in (("vertical", -world_axis), ("horizontal", across)):
                result = human_grasp_measures(hand, grasp, target, gravity=gravity)
                rows.append({"label": f"tilt {np.degrees(tilt):+.0f} {orientation} {position}", "position": position,
                             **{m: result["metrics"].get(m) for m in MEASURES}, "held": result["held"]})
    return rows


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--picture", default="seed000_aspects.png")
    args = parser.parse_args()
    light, heavy = grasps("cylinder_193g"), grasps("cylinder_464g")
    print_table(light, "Table 1 (ours), object 1 = 193 g")
    print_table(heavy, "\nTable 1 (ours), object 2 = 464 g")
    print()
    print_correlations(correlations(light), PAPER_TABLE_2, "Table 2: Pearson correlations, 193 g")
    ours = correlations(heavy)
    print("\nTable 3: Pearson correlations of Q_C3 and Q_E1N, 464 g (ours / paper)")
    for name, paper in PAPER_TABLE_3.items():
        i = MEASURES.index(name)
        print(f"{name:7s}" + "".join(f"{('nan' if np.isnan(v) else f'{v:+.1f}'):>6s}/{p:+.1f}" for v, p in zip(ours[i], paper)))
    held = sum(r["held"] for r in light), sum(r["held"] for r in heavy)
    print(f"\nheld by the muscles: {held[0]} of {len(light)} grasps at 193 g, {held[1]} of {len(heavy)} at 464 g "
          "(the others: Q_C3 = 0 and no Q_E1N)")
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
