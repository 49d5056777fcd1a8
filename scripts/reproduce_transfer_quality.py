#!/usr/bin/env python3
"""The transfer-quality paper, section 6 (Tables 1 and 2, Fig. 7): do the transfer qualities of a right-hand
grasp predict how good a left-hand grasp can still be made?

Per object (detergent bottle, coffee mug, cookie box, feeding bottle, milk box): 30 grasps of
the right Allegro hand and 500 of the left (force closure, our synthesis, where the paper used
Simox's random grasps); the four TQ of each right grasp; and the paper's auxiliary TQ*
(eqs. 10-12): the left grasps compatible with right grasp j are those whose hand (every
collision body, python-fcl) does not meet MBB-P_h of j; Q_pmax is the best quality Q among them,
Q_gmax the best of all 500, so TQ*_MQ = Q_pmax / Q_gmax, TQ*_GQ = Q_pmax / Q_j (Q_j: right grasp
j's quality), TQ*_RS = (compatible) / 500. Q is eq. 1 on unit frictional forces, the scale of
the TQ (bimanual.transfer.quality). Printed: Table 1 for the detergent bottle (10 grasps), the
Pearson correlations TQ-TQ* next to the paper's Table 2 (with 95 % bootstrap intervals over the
30 grasps; and again as eq. 13 prints it, without the means), and a scatter PNG like Fig. 7.
First, what the paper's own Table 1 says of its equations (paper_table_1_check).

With --simox, every Q is computed again as Simox's GraspStudio computes it, the tool whose
quality the paper used (GraspQualityMeasureWrenchSpace::minOffset): qhull ("QJ") of the wrenches
alone, and the distance from the mean of the hull's vertices, not from the origin, to its nearest
facet; the OWS from --simox-points object points (Simox's own default is 300). It is printed as a
second Table 1 and 2. It is not eq. 1 (a hull that misses the origin still has an offset), so the
project's TQ do not use it; it shows how much of the gap to the paper's figures the measure makes.

--compatible reads "compatible" otherwise: the left grasp's contacts outside the right hand's box
(contacts), their centroid outside it (centroid), the two hands' boxes apart (boxes), or the two
hands' bodies apart (hands).

Usage: python scripts/reproduce_transfer_quality.py [--db seed002.db] [--right 30] [--left 500] [--points 5000]
       [--objects detergent_bottle,...] [--picture seed002.png] [--compatible box] [--simox]
       [--simox-points 300]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.db import GraspDatabase  # noqa: E402
from bimanual.geometry.objects import resolve_object  # noqa: E402
from bimanual.kinematics.hands import hand_model  # noqa: E402
from bimanual.progress import Progress  # noqa: E402
from bimanual.synthesis.build import build_grasps  # noqa: E402
from bimanual.transfer.build import transfer_qualities  # noqa: E402
from bimanual.transfer.clouds import hand_box  # noqa: E402
from bimanual.transfer.quality import (  # noqa: E402
    CONE_EDGES,
    TransferScene,
    unit_contacts,
    unit_grasp_quality,
)

OBJECTS = ("detergent_bottle", "coffee_mug", "cookie_box", "feeding_bottle", "milk_box")
PAPER_TABLE_2 = {"detergent_bottle": (76.09, 80.00, 81.86, 81.31), "coffee_mug": (85.81, 72.52, 66.98, 64.50),
                 "cookie_box": (55.39, 95.69, 77.52, 78.34), "feeding_bottle": (97.94, 91.16, 60.47, 57.57),
                 "milk_box": (80.66, 81.70, 76.01, 77.21)}
PAIRS = (("TQ_MQ", "TQ*_MQ"), ("TQ_GQ", "TQ*_GQ"), ("TQ_SA", "TQ*_RS"), ("TQ_NP", "TQ*_RS"))
# the paper's Table 1 (detergent bottle, 10 grasps): TQ_MQ, TQ_GQ, TQ_SA, TQ_NP, TQ*_MQ, TQ*_GQ, TQ*_RS
PAPER_TABLE_1 = np.array([[0.991, 3.901, 0.767, 0.761, 0.91, 3.28, 0.76],
                          [0.986, 3.772, 0.705, 0.743, 0.9, 3.48, 0.73],
                          [0.984, 3.168, 0.69, 0.719, 0.93, 2.99, 0.71],
                          [0.983, 3.57, 0.662, 0.495, 0.9, 3.52, 0.608],
                          [0.976, 3.549, 0.644, 0.601, 0.9, 3.49, 0.73],
                          [0.975, 3.294, 0.639, 0.675, 0.85, 3.19, 0.51],
                          [0.975, 2.944, 0.633, 0.617, 0.78, 2.792, 0.708],
                          [0.973, 3.6, 0.631, 0.566, 0.68, 3.546, 0.756],
                          [0.973, 2.438, 0.629, 0.394, 0.83, 3.25, 0.704],
                          [0.972, 3.122, 0.628, 0.61, 0.73, 2.21, 0.706]])
TABLE_1_COLUMNS = ("TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP", "TQ*_MQ", "TQ*_GQ", "TQ*_RS")


COMPATIBLE = {"box": "no collision body of the left hand meets the right hand's box (the paper's words)",
              "contacts": "no contact of the left grasp lies in the right hand's box",
              "centroid": "the centroid of the left grasp's contacts lies outside the right hand's box",
              "boxes": "the left hand's box and the right hand's box are apart",
              "hands": "no collision body of the left hand meets one of the right hand"}


def compatibility(reading: str, right_hand, left_hand, left_grasps: list[dict]):
    """The test of a reading of "compatible" (COMPATIBLE): a function (right grasp, its box)
    -> (len(left_grasps),) bool, which left grasps are compatible with it (python-fcl)."""
    from bimanual.geometry.collision import Body, box_geometry, collide

    def body_of(box) -> Body:
        return Body(box_geometry(box.extents), box.object_T_box)

    def placed(hand, grasp) -> list:
        hand.place(np.asarray(grasp["object_T_hand"]), hand.configuration(grasp["joints"]))
        return [g.body for g in hand.geometries]

    if reading in ("contacts", "centroid"):
        contacts = [np.array([c["position"] for c in g["contacts"]]) for g in left_grasps]
        if reading == "centroid":
            centroids = np.array([points.mean(axis=0) for points in contacts])
            return lambda grasp, box: ~box.contains(centroids)
        return lambda grasp, box: np.array([not box.contains(points).any() for points in contacts])
    if reading == "boxes":
        left_boxes = [body_of(hand_box(left_hand, g)) for g in left_grasps]

        def boxes_apart(grasp, box):
            right_box = body_of(box)
            return np.array([not collide(right_box, other) for other in left_boxes])
        return boxes_apart
    if reading == "hands":
        def hands_apart(grasp, box):
            right_bodies = placed(right_hand, grasp)
            return np.array([not any(collide(a, b) for a in placed(left_hand, g) for b in right_bodies)
                             for g in left_grasps])
        return hands_apart

    def off_the_box(grasp, box):
        right_box = body_of(box)
        return np.array([not any(collide(a, right_box) for a in placed(left_hand, g)) for g in left_grasps])
    return off_the_box


def pearson(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.std() == 0 or y.std() == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


def printed_correlation(x, y) -> float:
    """Eq. 13 exactly as the paper prints it: sum(xy) / sqrt(sum(x^2) sum(y^2)), without the
    means (the cosine of the two columns, near 1 for any two columns of positive values)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    norm = np.sqrt((x * x).sum() * (y * y).sum())
    return float((x * y).sum() / norm) if norm > 0 else float("nan")


def paper_table_1_check() -> None:
    """What the paper's own Table 1 says of its equations. By eqs. 2, 3, 10 and 11,
    TQ_GQ / TQ_MQ = Q_g / Q_j and TQ*_GQ / TQ*_MQ = Q_gmax / Q_j, so the ratio of the two is
    Q_gmax / Q_g: one number for the object, and at most 1 when the grasps' Q and the OWS's
    are on one scale. And the correlations of its ten rows, centred and as eq. 13 prints them."""
    column = {name: PAPER_TABLE_1[:, k] for k, name in enumerate(TABLE_1_COLUMNS)}
    implied = (column["TQ*_GQ"] / column["TQ*_MQ"]) / (column["TQ_GQ"] / column["TQ_MQ"])
    print("\nThe paper's Table 1 (detergent bottle) against its equations: Q_gmax / Q_g implied by each row "
          "(TQ*_GQ TQ_MQ) / (TQ*_MQ TQ_GQ), one constant by eqs. 2, 3, 10, 11:")
    print("  " + " ".join(f"{v:.3f}" for v in implied) + f"  (range {implied.min():.2f}-{implied.max():.2f})")
    print("  its ten rows' correlations in %, centred (Pearson) / as eq. 13 prints them / its Table 2 for 30 grasps:")
    for (a, b), paper in zip(PAIRS, PAPER_TABLE_2["detergent_bottle"]):
        x, y = column[a], column[b]
        print(f"  {a + '-' + b:14} {100 * pearson(x, y):6.1f} / {100 * printed_correlation(x, y):5.1f} / {paper:5.1f}")


def bootstrap_interval(x: np.ndarray, y: np.ndarray, draws: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of the Pearson correlation over grasps drawn with replacement."""
    if len(x) < 2:
        return np.nan, np.nan
    picks = np.random.default_rng(seed).integers(0, len(x), size=(draws, len(x)))
    values = np.array([pearson(x[k], y[k]) for k in picks])
    values = values[np.isfinite(values)]
    return (float(np.percentile(values, 2.5)), float(np.percentile(values, 97.5))) if len(values) else (np.nan, np.nan)


def simox_offset(wrenches: np.ndarray) -> float:
    """Simox's minOffset of a wrench set (N, 6): qhull "QJ" of the points alone, the distance
    from the mean of the hull's vertices to the nearest facet plane (0 if no full-dimensional hull)."""
    from scipy.spatial import ConvexHull, QhullError

    if len(wrenches) < 7:
        return 0.0
    try:
        hull = ConvexHull(wrenches, qhull_options="QJ")
    except (QhullError, ValueError):
        return 0.0
    center = wrenches[hull.vertices].mean(axis=0)
    return float(np.min(-(hull.equations[:, :6] @ center + hull.equations[:, 6])))


def grasp_wrenches(target, contacts: list[dict]) -> np.ndarray:
    """The primitive wrenches (N, 6) of a stored grasp's contacts on the TQ's scale (unit
    forces, the object's friction, the TQ's cone edges, torques over its radius)."""
    from bimanual.grasp.wrench_space import contact_wrench_generators

    return contact_wrench_generators(unit_contacts(target, contacts), CONE_EDGES).reshape(-1, 6)


def auxiliary(left_q: np.ndarray, keep: np.ndarray, q_j: float) -> dict:
    """TQ*_MQ and TQ*_GQ (eqs. 10, 11) of one right grasp: left qualities (500,), which left
    grasps are compatible (500,) bool, the right grasp's own quality Q_j."""
    q_pmax = float(left_q[keep].max()) if keep.any() else 0.0
    return {"TQ*_MQ": q_pmax / left_q.max(), "TQ*_GQ": q_pmax / q_j if q_j > 0 else np.nan}


def simox_rows(target, right_grasps: list[dict], boxes: list, keeps: list, left: list[dict], rows: list[dict],
               points: int) -> list[dict]:
    """The rows again with every Q as Simox's minOffset (see the module doc); TQ_SA, TQ_NP and
    TQ*_RS do not involve Q and stay."""
    scene = TransferScene(target, points)
    with Progress(len(right_grasps) + 1, f"Simox's measure on {target.name}") as bar:
        q_g = simox_offset(scene.wrenches.reshape(-1, 6))
        bar.update(1)
        left_q = np.array([simox_offset(grasp_wrenches(target, g["contacts"])) for g in left])
        result = []
        for grasp, box, keep, row in zip(right_grasps, boxes, keeps, rows):
            q_p = simox_offset(scene.wrenches[~box.contains(scene.points)].reshape(-1, 6))
            q_i = simox_offset(grasp_wrenches(target, grasp["contacts"]))
            result.append({**row, "TQ_MQ": q_p / q_g, "TQ_GQ": q_p / q_i if q_i > 0 else None,
                           **auxiliary(left_q, keep, q_i)})
            bar.update(1)
    return result


def correlations(rows: list[dict]) -> dict:
    """Pearson correlation and its bootstrap interval per pair of PAIRS."""
    result = {}
    for a, b in PAIRS:
        x = np.array([r[a] if r[a] is not None else np.nan for r in rows], dtype=float)
        y = np.array([r[b] for r in rows], dtype=float)
        finite = np.isfinite(x) & np.isfinite(y)
        result[f"{a}-{b}"] = (pearson(x[finite], y[finite]), *bootstrap_interval(x[finite], y[finite]),
                              printed_correlation(x[finite], y[finite]))
    return result


def study(object_name: str, args) -> dict:
    for hand, count in (("allegro_right", args.right), ("allegro_left", args.left)):
        with Progress(count, f"{hand} on {object_name}") as bar:
            build_grasps(hand, object_name, args.db, count, progress=bar)
    with Progress(1, f"TQ of the right grasps on {object_name}") as bar:
        values, _ = transfer_qualities(args.db, "allegro_right", object_name, "allegro_left", args.points, progress=bar)
    values = values[:args.right]
    target = resolve_object(object_name)
    right_hand, left_hand = hand_model("allegro_right"), hand_model("allegro_left")
    with GraspDatabase(args.db, create=False) as database:
        right = {g["id"]: g for g in database.grasps("allegro_right", target.name)}
        left = database.grasps("allegro_left", target.name)[:args.left]
        stored = database.transfer_qualities([v["id"] for v in values])
    left_q = np.array([unit_grasp_quality(target, g["contacts"]) for g in left])
    right_grasps = [right[value["id"]] for value in values]
    boxes = [hand_box(right_hand, grasp) for grasp in right_grasps]
    test = compatibility(args.compatible, right_hand, left_hand, left)
    keeps = [test(grasp, box) for grasp, box in zip(right_grasps, boxes)]
    rows = [{**value, **auxiliary(left_q, keep, stored[value["id"]]["Q_i"]), "TQ*_RS": float(keep.mean())}
            for value, keep in zip(values, keeps)]
    result = {"eq. 1": {"rows": rows, "correlations": correlations(rows)}}
    if args.simox:
        simox = simox_rows(target, right_grasps, boxes, keeps, left, rows, args.simox_points)
        result["Simox"] = {"rows": simox, "correlations": correlations(simox)}
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--db", default="seed002.db")
    parser.add_argument("--right", type=int, default=30)
    parser.add_argument("--left", type=int, default=500)
    parser.add_argument("--points", type=int, default=5000)
    parser.add_argument("--objects", default=",".join(OBJECTS))
    parser.add_argument("--picture", default="seed002.png")
    parser.add_argument("--compatible", choices=tuple(COMPATIBLE), default="box",
                        help="when a left grasp is compatible with a right one: " +
                             "; ".join(f"{k}: {v}" for k, v in COMPATIBLE.items()))
    parser.add_argument("--simox", action="store_true", help="also every Q as Simox's minOffset (see above)")
    parser.add_argument("--simox-points", type=int, default=300, help="object points of the OWS under --simox")
    args = parser.parse_args()
    paper_table_1_check()
    studies = {name: study(name, args) for name in args.objects.split(",")}
    for measure in ("eq. 1", "Simox") if args.simox else ("eq. 1",):
        _report({name: result[measure] for name, result in studies.items()}, measure)
    _scatter({name: result["eq. 1"] for name, result in studies.items()}, args.picture)
    print(f"scatter plot (like the paper's Fig. 7, Q by eq. 1): {args.picture}")


def _report(results: dict, measure: str) -> None:
    if "detergent_bottle" in results:
        paper = ", ".join(f"{name} {PAPER_TABLE_1[:, k].min():.2g}-{PAPER_TABLE_1[:, k].max():.2g}"
                          for k, name in enumerate(TABLE_1_COLUMNS))
        print(f"\nTable 1, detergent bottle, Q by {measure} (ours; the paper's: {paper})")
        print(f"{'grasp':>5} {'TQ_MQ':>7} {'TQ_GQ':>7} {'TQ_SA':>7} {'TQ_NP':>7} {'TQ*_MQ':>7} {'TQ*_GQ':>7} {'TQ*_RS':>7}")
        for k, r in enumerate(results["detergent_bottle"]["rows"][:10], 1):
            print(f"{k:>5} {r['TQ_MQ']:7.3f} {r['TQ_GQ'] or float('inf'):7.3f} {r['TQ_SA']:7.3f} {r['TQ_NP']:7.3f} "
                  f"{r['TQ*_MQ']:7.3f} {r['TQ*_GQ']:7.3f} {r['TQ*_RS']:7.3f}")
    print(f"\nTable 2, Q by {measure}: Pearson correlations TQ-TQ* in %, [95 % bootstrap interval] | the paper's")
    print(f"{'object':18}" + "".join(f"{a + '-' + b:>28}" for a, b in PAIRS))
    strong = 0
    for name, result in results.items():
        ours = [result["correlations"][f"{a}-{b}"] for a, b in PAIRS]
        paper = PAPER_TABLE_2.get(name, (np.nan,) * 4)
        print(f"{name:18}" + "".join(f"{100 * r:>6.1f} [{100 * lo:4.0f},{100 * hi:4.0f}] | {p:>5.1f}"
                                     for (r, lo, hi, _), p in zip(ours, paper)))
        strong += ours[0][0] >= 0.6 and ours[1][0] >= 0.6
    print(f"objects with TQ_MQ and TQ_GQ correlations >= 60 % (Q by {measure}): {strong} of {len(results)} "
          "(target: 4 of 5)")
    print(f"\nThe same, as eq. 13 prints it (no means; Q by {measure}):")
    printed = 0
    for name, result in results.items():
        ours = [result["correlations"][f"{a}-{b}"][3] for a, b in PAIRS]
        print(f"{name:18}" + "".join(f"{100 * r:>28.1f}" for r in ours))
        printed += ours[0] >= 0.6 and ours[1] >= 0.6
    print(f"objects with both >= 60 % as printed: {printed} of {len(results)}")


def _scatter(results: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 4, figsize=(16, 4))
    for axis, (a, b) in zip(axes, PAIRS):
        for name, result in results.items():
            rows = result["rows"]
            axis.scatter([r[a] if r[a] is not None else np.nan for r in rows], [r[b] for r in rows], s=12,
                         label=f"{name} ({100 * result['correlations'][f'{a}-{b}'][0]:.0f} %)")
        axis.set_xlabel(a)
        axis.set_ylabel(b)
        if a == "TQ_GQ":                        # ratios over two orders of magnitude
            axis.set_xscale("log")
            axis.set_yscale("log")
        axis.legend(fontsize=6)
    figure.suptitle("Transfer qualities of right-hand grasps against the best compatible left-hand grasp (TQ*)")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
