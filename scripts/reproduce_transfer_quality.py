#!/usr/bin/env python3
"""The transfer-quality paper, section 6 (Tables 1 and 2, Fig. 7), run as Simox runs it: do the
transfer qualities of a right-hand grasp predict how good a left-hand grasp can still be made?

One run per object (detergent bottle, coffee mug, cookie box, feeding bottle, milk box), with
the settings of Simox's GraspStudio, the tool the paper used, fixed before any result was seen:

- **grasps** from a Simox-like planner (GraspStudio's GenericGraspPlanner with its surface-normal
  approach): a random point of the surface (area-weighted), the hand's approach axis along the
  inward normal there, a random roll about it, one fixed preshape (the hand's "open"), moved
  back along the normal in 3 mm steps until the preshaped hand clears the object, then closed
  (the project's closure); a grasp is kept when its wrench hull holds the origin (Simox's
  isGraspForceClosure). 30 grasps of the right Allegro hand, 500 of the left.
- **quality** Q as GraspStudio's GraspQualityMeasureWrenchSpace: mu 0.35, 8 friction-cone edges,
  unit forces; a wrench (f, (p - c) x f / (L / 2)) with c the mean of the mesh's vertices and L
  the largest side of its axis-aligned box; minOffset, the distance from the mean of the hull's
  vertices to its nearest facet (qhull "QJ"); Q = minOffset(GWS) / minOffset(OWS).
- **the OWS** from at most 300 face centroids picked at random, face by face, with the faces'
  normals. P_g are those points, P_p those outside the right hand's minimum box.
- **TQ** (eqs. 2-5) on that scale: TQ_MQ = minOffset(OWS of P_p) / minOffset(OWS of P_g),
  TQ_GQ = Q_p / Q_j, TQ_SA (surface area outside the box), TQ_NP (share of P_g outside it).
- **TQ*** (eqs. 10-12): a left grasp is compatible with right grasp j when no collision body of
  the left hand meets j's box (the paper's words); Q_pmax is the best Q among them, Q_gmax the
  best of all, TQ*_MQ = Q_pmax / Q_gmax, TQ*_GQ = Q_pmax / Q_j, TQ*_RS = compatible / 500.

Printed per object and pair: the centred Pearson coefficient with its 95 % bootstrap interval
over the right grasps, Spearman's beside it, and for TQ_GQ-TQ*_GQ the partial correlation with
Q_j held fixed (both are ratios to Q_j, so their raw correlation says little). The paper's
target, TQ_MQ and TQ_GQ both >= 60 % on 4 of the 5 objects, is then said to be met or not.
First, what the paper's own Table 1 says of its equations.

Usage: python scripts/reproduce_transfer_quality.py [--right 30] [--left 500] [--objects a,b]
       [--seed 0] [--picture transfer.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.db import StoredGrasp  # noqa: E402
from bimanual.geometry.collision import Body, box_geometry, collide  # noqa: E402
from bimanual.geometry.objects import resolve_object  # noqa: E402
from bimanual.kinematics.hands import hand_model  # noqa: E402
from bimanual.progress import Progress  # noqa: E402
from bimanual.spatial import rotation_about, rotation_between  # noqa: E402
from bimanual.synthesis.closure import close_hand  # noqa: E402
from bimanual.transfer.clouds import area_outside, hand_box  # noqa: E402

OBJECTS = ("detergent_bottle", "coffee_mug", "cookie_box", "feeding_bottle", "milk_box")
FRICTION, CONE_SAMPLES, OWS_FACES = 0.35, 8, 300          # GraspStudio's defaults
PRESHAPE, BACK_STEP, BACK_STEPS = "open", 0.003, 150      # the planner's preshape; 3 mm steps back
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


# -- Simox's measure ---------------------------------------------------------------------
class SimoxMeasure:
    """GraspStudio's wrench-space quality of one object (see the module doc)."""

    def __init__(self, target, rng: np.random.Generator):
        mesh = target.mesh
        self.center = np.asarray(mesh.vertices).mean(axis=0)            # TriMeshModel::getCOM
        self.torque_factor = 2.0 / float(np.max(mesh.extents))          # 1 / (L / 2)
        faces = rng.permutation(len(mesh.faces))[:OWS_FACES]            # picked at random, face by face
        self.points = np.asarray(mesh.triangles_center)[faces]
        self.normals = -np.asarray(mesh.face_normals)[faces]            # inward: a push into the object
        self.ows_wrenches = self.wrenches(self.points, self.normals)    # (n, edges, 6)
        self.ows_offset = min_offset(self.ows_wrenches.reshape(-1, 6))

    def wrenches(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(n, edges, 6): unit forces along the friction cone's edges at each point."""
        normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
        helper = np.where((np.abs(normals[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        u = np.cross(normals, helper)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        v = np.cross(normals, u)
        angles = 2 * np.pi * np.arange(CONE_SAMPLES) / CONE_SAMPLES
        edges = normals[:, None] + FRICTION * (np.cos(angles)[None, :, None] * u[:, None]
                                               + np.sin(angles)[None, :, None] * v[:, None])
        edges /= np.linalg.norm(edges, axis=2, keepdims=True)
        torques = np.cross((points - self.center)[:, None], edges) * self.torque_factor
        return np.concatenate([edges, torques], axis=2)

    def quality(self, points: np.ndarray, normals: np.ndarray) -> float:
        return min_offset(self.wrenches(points, normals).reshape(-1, 6)) / self.ows_offset


def min_offset(wrenches: np.ndarray) -> float:
    """GraspStudio's minOffset: qhull ("QJ") of the wrenches alone, the distance from the mean of
    the hull's vertices to its nearest facet plane; 0 without a full-dimensional hull."""
    from scipy.spatial import ConvexHull, QhullError

    if len(wrenches) < 7:
        return 0.0
    try:
        hull = ConvexHull(wrenches, qhull_options="QJ")
    except (QhullError, ValueError):
        return 0.0
    center = wrenches[hull.vertices].mean(axis=0)
    return float(max(0.0, np.min(-(hull.equations[:, :6] @ center + hull.equations[:, 6]))))


def holds_origin(wrenches: np.ndarray) -> bool:
    """Simox's isGraspForceClosure: every facet of the wrench hull has the origin on its inner side."""
    from scipy.spatial import ConvexHull, QhullError

    if len(wrenches) < 7:
        return False
    try:
        hull = ConvexHull(wrenches, qhull_options="QJ")
    except (QhullError, ValueError):
        return False
    return bool(np.all(hull.equations[:, 6] <= 1e-4))


# -- a Simox-like planner ----------------------------------------------------------------
def simox_grasps(hand, target, measure: SimoxMeasure, count: int, rng: np.random.Generator, label: str) -> list[dict]:
    """``count`` force-closure grasps of the planner of the module doc, each {object_T_hand,
    joints, contacts [{position, normal}], Q}."""
    import trimesh

    body = target.collision_body()
    preshape = hand.preshape(PRESHAPE)
    q_open = hand.configuration(preshape)
    spec = hand.spec
    found, attempts = [], 0
    with Progress(count, f"{hand.spec.name} on {target.name} ({label})") as bar:
        while len(found) < count:
            attempts += 1
            if attempts > 200 * count:
                raise SystemExit(f"{hand.spec.name} on {target.name}: {len(found)} force-closure grasps "
                                 f"in {attempts} attempts")
            point, face = trimesh.sample.sample_surface(target.mesh, 1, seed=int(rng.integers(2**31)))
            inward = -target.mesh.face_normals[face[0]]
            rotation = rotation_about(inward, rng.uniform(0, 2 * np.pi)) @ rotation_between(spec.approach_axis, inward)
            object_T_hand = np.eye(4)
            object_T_hand[:3, :3] = rotation
            for back in range(BACK_STEPS):
                object_T_hand[:3, 3] = point[0] - back * BACK_STEP * inward - rotation @ spec.palm_point
                hand.place(object_T_hand, q_open)
                if not any(collide(g.body, body) for g in hand.geometries):
                    break
            else:
                continue
            closure = close_hand(hand, target, body, object_T_hand.copy(), preshape)
            if closure.initial_collision or not closure.contacts:
                continue
            points = np.array([c.position for c in closure.contacts])
            normals = np.array([c.normal for c in closure.contacts])
            # the quality builds its hull again: qhull's "QJ" joggle draws from a generator that
            # every hull advances, and the published figures come from that second hull
            if not holds_origin(measure.wrenches(points, normals).reshape(-1, 6)):
                continue
            found.append({"object_T_hand": object_T_hand.copy(), "joints": closure.joints,
                          "contacts": [{"position": p, "normal": n} for p, n in zip(points, normals)],
                          "Q": measure.quality(points, normals)})
            bar.update(1)
    print(f"  {len(found)} force-closure grasps in {attempts} attempts ({100 * len(found) / attempts:.1f} %)")
    return found


# -- the study ---------------------------------------------------------------------------
def study(object_name: str, args) -> list[dict]:
    """The rows (one per right grasp) of TQ and TQ* for one object."""
    rng = np.random.default_rng(args.seed)
    target = resolve_object(object_name)
    measure = SimoxMeasure(target, rng)
    right_hand, left_hand = hand_model("allegro_right"), hand_model("allegro_left")
    right = simox_grasps(right_hand, target, measure, args.right, rng, "right, the giver")
    left = simox_grasps(left_hand, target, measure, args.left, rng, "left, the receiver")
    left_q = np.array([g["Q"] for g in left])
    left_poses = [g["object_T_hand"] @ left_hand.geometry_poses(left_hand.configuration(g["joints"])) for g in left]

    def left_meets(poses, box_body) -> bool:
        for geometry, pose in zip(left_hand.geometries, poses):
            geometry.body.move(pose)
            if collide(geometry.body, box_body):
                return True
        return False
    rows = []
    with Progress(len(right), f"TQ and TQ* on {object_name}") as bar:
        for grasp in right:
            box = hand_box(right_hand, StoredGrasp(object_T_hand=grasp["object_T_hand"], joints=grasp["joints"],
                                                   contacts=grasp["contacts"]))
            free = ~box.contains(measure.points)
            q_p = min_offset(measure.ows_wrenches[free].reshape(-1, 6)) / measure.ows_offset if free.any() else 0.0
            box_body = Body(box_geometry(box.extents), box.object_T_box)
            keep = np.array([not left_meets(poses, box_body) for poses in left_poses])
            q_pmax = float(left_q[keep].max()) if keep.any() else 0.0
            q_j = grasp["Q"]
            rows.append({"TQ_MQ": q_p, "TQ_GQ": q_p / q_j if q_j > 0 else np.nan,
                         "TQ_SA": area_outside(target.mesh, box) / float(target.mesh.area), "TQ_NP": float(free.mean()),
                         "TQ*_MQ": q_pmax / float(left_q.max()), "TQ*_GQ": q_pmax / q_j if q_j > 0 else np.nan,
                         "TQ*_RS": float(keep.mean()), "Q_j": q_j})
            bar.update(1)
    return rows


# -- statistics --------------------------------------------------------------------------
def pearson(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    return float(np.corrcoef(x, y)[0, 1]) if x.std() > 0 and y.std() > 0 else float("nan")


def spearman(x, y) -> float:
    from scipy.stats import rankdata

    return pearson(rankdata(x), rankdata(y))


def partial(x, y, z) -> float:
    """Pearson of x and y with z held fixed: of their residuals after a line in z each."""
    design = np.column_stack([np.ones(len(z)), z])

    def residual(values):
        return values - design @ np.linalg.lstsq(design, values, rcond=None)[0]
    return pearson(residual(np.asarray(x, float)), residual(np.asarray(y, float)))


def bootstrap_interval(x: np.ndarray, y: np.ndarray, draws: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of the Pearson coefficient over right grasps drawn with replacement."""
    picks = np.random.default_rng(seed).integers(0, len(x), size=(draws, len(x)))
    values = np.array([pearson(x[k], y[k]) for k in picks])
    values = values[np.isfinite(values)]
    return (float(np.percentile(values, 2.5)), float(np.percentile(values, 97.5))) if len(values) else (np.nan, np.nan)


def paper_table_1_check() -> None:
    """By eqs. 2, 3, 10 and 11, TQ_GQ / TQ_MQ = Q_g / Q_j and TQ*_GQ / TQ*_MQ = Q_gmax / Q_j, so
    (TQ*_GQ TQ_MQ) / (TQ*_MQ TQ_GQ) = Q_gmax / Q_g: one number per object."""
    column = {name: PAPER_TABLE_1[:, k] for k, name in enumerate(TABLE_1_COLUMNS)}
    implied = (column["TQ*_GQ"] / column["TQ*_MQ"]) / (column["TQ_GQ"] / column["TQ_MQ"])
    print("The paper's Table 1 (detergent bottle) against its equations: Q_gmax / Q_g implied by each row, "
          "one constant by eqs. 2, 3, 10, 11:")
    print("  " + " ".join(f"{v:.3f}" for v in implied) + f"  (range {implied.min():.2f}-{implied.max():.2f})")


def report(studies: dict[str, list[dict]]) -> None:
    if "detergent_bottle" in studies:
        print("\nTable 1, detergent bottle, the first 10 right grasps (the paper's ranges: " +
              ", ".join(f"{n} {PAPER_TABLE_1[:, k].min():.2g}-{PAPER_TABLE_1[:, k].max():.2g}"
                        for k, n in enumerate(TABLE_1_COLUMNS)) + ")")
        print("grasp " + "".join(f"{n:>8}" for n in TABLE_1_COLUMNS))
        for k, row in enumerate(studies["detergent_bottle"][:10], 1):
            print(f"{k:5} " + "".join(f"{row[n]:8.3f}" for n in TABLE_1_COLUMNS))
    print("\nTable 2: Pearson TQ-TQ* in % [95 % bootstrap interval], Spearman in %, and the paper's Pearson")
    met = 0
    for name, rows in studies.items():
        print(f"{name}:")
        strong = []
        for (a, b), paper in zip(PAIRS, PAPER_TABLE_2.get(name, (np.nan,) * 4)):
            x, y = np.array([r[a] for r in rows]), np.array([r[b] for r in rows])
            finite = np.isfinite(x) & np.isfinite(y)
            x, y = x[finite], y[finite]
            r = pearson(x, y)
            low, high = bootstrap_interval(x, y)
            extra = ""
            if a == "TQ_GQ":
                q_j = np.array([row["Q_j"] for row in rows])[finite]
                extra = f"   partial, Q_j fixed {100 * partial(x, y, q_j):6.1f}"
            print(f"  {a + '-' + b:14} {100 * r:6.1f} [{100 * low:5.1f}, {100 * high:5.1f}]   "
                  f"Spearman {100 * spearman(x, y):6.1f}   paper {paper:5.1f}{extra}")
            if a in ("TQ_MQ", "TQ_GQ"):
                strong.append(r >= 0.6)
        met += all(strong)
    verdict = "met" if met >= 4 else "not met"
    print(f"\nThe paper's target, TQ_MQ and TQ_GQ both >= 60 % on 4 of the 5 objects: {verdict} "
          f"({met} of {len(studies)} objects)")


def scatter(studies: dict[str, list[dict]], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 4, figsize=(16, 4))
    for axis, (a, b) in zip(axes, PAIRS):
        for name, rows in studies.items():
            axis.scatter([r[a] for r in rows], [r[b] for r in rows], s=12, label=name)
        axis.set_xlabel(a)
        axis.set_ylabel(b)
        if a == "TQ_GQ":                        # ratios over orders of magnitude
            axis.set_xscale("log")
            axis.set_yscale("log")
        axis.legend(fontsize=6)
    figure.suptitle("Simox's way: transfer qualities of right-hand grasps against TQ* of the left-hand grasps")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--right", type=int, default=30, help="right-hand (giver) grasps per object")
    parser.add_argument("--left", type=int, default=500, help="left-hand (receiver) grasps per object")
    parser.add_argument("--objects", default=",".join(OBJECTS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--picture", default="transfer.png")
    args = parser.parse_args()
    paper_table_1_check()
    studies = {name: study(name, args) for name in args.objects.split(",")}
    report(studies)
    scatter(studies, args.picture)
    print(f"scatter plot (like the paper's Fig. 7): {args.picture}")


if __name__ == "__main__":
    main()
