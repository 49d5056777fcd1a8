"""The bimanual planner end to end (Sundaram et al., Fig. 1, steps 2-7, and the IK check).

    grasps of each hand (database)  ->  2 pairs whose hands do not collide  ->  3 reachable by
    both arms (maps)  ->  4 clear of the table  ->  5 Q-alpha along the task wrench (both hands,
    block actuation)  ->  6 above the required wrench  ->  7 R^v and U^Q  ->  8 IK of both arms
    in U^Q order, the hands at their grasp joints, free of self-, arm-arm, arm-table and
    arm-object collision (only the grasping links touch it): the first that passes is the plan.

Every step records how many pairs went in and out and its seconds; a step that leaves no
pair raises NoPlanError naming it, with the counts so far.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.grasp.metrics import STANDARD_GRAVITY
from bimanual.planning.shared import (
    Steps,
    actuated_contacts,
    arm_plan,
    document_object_spec,
    hand_grasps,
    refuse_grippers_too_small,
    refuse_hands_without_grasps,
    resolved_inputs,
)

if TYPE_CHECKING:
    from bimanual.geometry.objects import ObjectModel
    from bimanual.kinematics.robots import RobotSetup


@dataclass
class PlanRequest:
    """What to plan: the setup (a RobotSetup), the object (an ObjectModel) and its pose
    (world_T_object), the grasp database and how many grasps per hand, the task wrench (N,
    N m, world frame; default the weight), the safety factor, the weights of U^Q, the fusion
    mode, how many ranked pairs to report, the hands and maps of the arms (default: the
    setup's hands and default maps), and how many pairs IK tries at most. A setup or object
    given by name (or spec) is resolved here, once: the planner's steps get the objects."""

    setup: RobotSetup
    object: ObjectModel
    world_T_object: np.ndarray
    db: str
    grasps: int = 200
    task_wrench: np.ndarray | None = None
    safety: float = 1.5
    weights: tuple[float, float] = (0.5, 0.5)
    fusion: str = "constrained"
    top: int = 10
    hands: dict = field(default_factory=dict)       # {arm: hand name, hand file or spec data}
    hand_limits: dict = field(default_factory=dict)  # the user's {joint: N m or N}, for either hand
    maps: dict = field(default_factory=dict)        # {arm: ReachabilityMap}
    seed: int = 0
    ik_attempts: int = 100                          # pairs tried by IK, best U^Q first
    obstacles: list = field(default_factory=list)   # python-fcl Bodies in the world frame

    def __post_init__(self):
        self.setup, self.object = resolved_inputs(self.setup, self.object)


def one_hand(left: float, right: float, required: float) -> str | None:
    """Which hand alone resists the required wrench (Sundaram et al.'s first question): "left",
    "right", "either", or None when both are needed."""
    enough = [arm for arm, value in (("left", left), ("right", right)) if value >= required]
    return "either" if len(enough) == 2 else (enough[0] if enough else None)


def plan(request: PlanRequest, progress=None) -> dict:
    """The plan document (see the README's `bimanual plan`)."""
    from bimanual.db import GraspDatabase
    from bimanual.grasp.ray_batch import PackedSpaces, pair_q_alphas, single_q_alphas
    from bimanual.planning.hands import arm_hand
    from bimanual.planning.pairs import PlacedHands, colliding_pairs
    from bimanual.planning.ranking import check_weights, unified_quality
    from bimanual.planning.scene import Table, hands_touch
    from bimanual.planning.task import PairQuality, hand_space, task_direction
    from bimanual.planning.verify import IKVerdict, verify_pair
    from bimanual.reachability.defaults import default_map
    from bimanual.reachability.fusion import FusionMaps
    from bimanual.spatial import rigid_pose

    setup, target = request.setup, request.object
    world_T_object = rigid_pose(request.world_T_object, "the object pose world_T_object")
    check_weights(request.weights)
    if request.fusion not in ("constrained", "unconstrained"):
        raise InvalidInputError("fusion must be constrained or unconstrained")
    if not request.safety > 0:
        raise InvalidInputError("the safety factor must be > 0")
    if request.top < 1 or request.grasps < 1 or request.ik_attempts < 1:
        raise InvalidInputError("the ranked pairs, the grasps per hand and the IK attempts must be at least 1",
                                ("top", "grasps"))
    arms = ("left", "right")
    if not set(arms) <= set(setup.arms):
        raise InvalidInputError(f"setup {setup.name} needs a left and a right arm")
    hands = {arm: arm_hand(setup, arm, request.hands.get(arm), request.hand_limits) for arm in arms}
    known = {j for hand, _ in hands.values() for j in (*hand.spec.joints, *(m for m, _ in hand.spec.motors.values()))}
    unknown = set(request.hand_limits) - known
    if unknown:
        raise InvalidInputError(f"hand limits for joints or motors neither hand has: {', '.join(sorted(unknown))}")
    wrench = np.array([0, 0, -STANDARD_GRAVITY * target.mass, 0, 0, 0]) if request.task_wrench is None \
        else np.asarray(request.task_wrench, dtype=float)
    direction, magnitude = task_direction(world_T_object, wrench, target.radius)
    required = request.safety * magnitude
    document = {"setup": setup.name, "object": target.name, "object_spec": document_object_spec(target),
                "world_T_object": world_T_object.tolist(),
                "task_wrench": wrench.tolist(), "required": required, "plan": None}
    steps = Steps()

    # 1. unimanual grasps, built where the database has too few
    refuse_grippers_too_small({arm: hands[arm].hand for arm in arms}, target, document)
    rows = hand_grasps({arm: hands[arm].hand for arm in arms}, target, request.db, request.grasps,
                       request.seed, progress)
    refuse_hands_without_grasps(rows, {arm: hands[arm].hand for arm in arms}, target.name, document)
    object_T_hands = {arm: np.array([g["object_T_hand"] for g in rows[arm]]).reshape(-1, 4, 4) for arm in arms}
    placed = {arm: PlacedHands.of(hands[arm].hand, object_T_hands[arm], [g["joints"] for g in rows[arm]])
              for arm in arms}

    # 2. pairs whose hands do not collide (stored in the database, computed once)
    steps.begin()
    ids = {arm: [g["id"] for g in rows[arm]] for arm in arms}
    with GraspDatabase(request.db, create=False) as database:
        collide = database.pair_collisions(ids["left"], ids["right"])
        if collide is None:
            collide = colliding_pairs(hands["left"].hand, placed["left"], hands["right"].hand, placed["right"])
            database.store_pair_collisions(ids["left"], ids["right"], collide)
    free = ~collide
    steps.end("pairs", free.size, free.sum(), document)

    # 3. both arms reach their grasps (the maps)
    steps.begin()
    maps = {arm: request.maps.get(arm) or default_map(setup, arm) for arm in arms}
    world_T_tcp = {arm: world_T_object @ object_T_hands[arm] @ hands[arm].hand_T_tcp for arm in arms}
    reach = {arm: maps[arm].query(world_T_tcp[arm]) for arm in arms}
    reachable = free & reach["left"].reachable[:, None] & reach["right"].reachable[None, :]
    steps.end("reachability", free.sum(), reachable.sum(), document)

    # 4. clear of the table
    steps.begin()
    table = Table.of(setup)
    obstacles = [table.body(), *request.obstacles]
    clear = {arm: ~hands_touch(hands[arm].hand, world_T_object @ placed[arm].poses, obstacles) for arm in arms}
    kept = reachable & clear["left"][:, None] & clear["right"][None, :]
    steps.end("environment", reachable.sum(), kept.sum(), document)

    # 5. Q-alpha along the task wrench, both hands and each alone
    steps.begin()
    pairs = np.argwhere(kept)
    packed, alone = {}, {}
    for arm, column in (("left", 0), ("right", 1)):
        if rows[arm] is rows["left"] and "left" in packed:       # one hand on both arms: packed once
            packed[arm] = packed["left"]
        else:
            packed[arm] = PackedSpaces.of([hand_space(actuated_contacts(grasp, target.friction, target.center_of_mass,
                                                                        target.radius)) for grasp in rows[arm]])
        used = np.unique(pairs[:, column])
        alone[arm] = dict(zip(used, single_q_alphas(packed[arm], used, direction)))
    both = pair_q_alphas(packed["left"], packed["right"], pairs, direction)
    qualities = [PairQuality(float(q), alone["left"][i], alone["right"][j]) for q, (i, j) in zip(both, pairs)]
    steps.end("task quality", len(pairs), len(pairs), document)

    # 6. above the required wrench
    steps.begin()
    strong = np.array([q.both >= required for q in qualities], dtype=bool)
    steps.end("quality filter", len(pairs), strong.sum(), document)

    # 7. R^v (the fused voxels above the table top; the seed's whole volume beside it) and U^Q,
    # normalised across the database's bimanual grasps in this scene (eq. 22: every pair of
    # step 5, so that the quality filter does not move the weights), ranked among the strong
    steps.begin()
    fusion = FusionMaps(maps["left"], maps["right"])
    left_tcp, right_tcp = world_T_tcp["left"][pairs[:, 0]], world_T_tcp["right"][pairs[:, 1]]
    fuse = fusion.constrained_volumes if request.fusion == "constrained" else fusion.unconstrained_volumes
    volumes = fuse(left_tcp, right_tcp, floor=table.height)
    q_all = np.array([q.both for q in qualities])
    u_q_all = unified_quality(q_all, volumes.above, request.weights)
    normalisation = {"pairs": int(len(pairs)), "over": "every pair of step 5, before the quality filter",
                     "weights": [float(w) for w in request.weights],
                     "q_alpha": [float(q_all.min()), float(q_all.max())],
                     "r_v": [float(volumes.above.min()), float(volumes.above.max())]}
    pairs, qualities = pairs[strong], [q for q, keep in zip(qualities, strong) if keep]
    left_tcp, right_tcp = left_tcp[strong], right_tcp[strong]
    r_v, r_v_seed, u_q = volumes.above[strong], volumes.total[strong], u_q_all[strong]
    order = np.argsort(-u_q, kind="stable")
    steps.end("ranking", len(pairs), len(pairs), document)

    # 8. IK of both arms in U^Q order; the first free of collision is the plan
    steps.begin()
    verdicts, chosen, checked = {}, None, 0
    held_body = target.collision_body()
    held_body.move(world_T_object)
    for rank in order[:request.ik_attempts]:
        checked += 1
        grasp_of = {"left": rows["left"][pairs[rank][0]], "right": rows["right"][pairs[rank][1]]}
        verdict, joints = verify_pair(setup, {"left": left_tcp[rank], "right": right_tcp[rank]},
                                      obstacles, np.random.default_rng(request.seed + int(rank)),
                                      grasps=grasp_of, held_body=held_body)
        verdicts[int(rank)] = verdict
        if verdict is IKVerdict.OK:
            chosen = (int(rank), joints)
            break
    ranked = []
    for rank in order[:request.top]:
        i, j = pairs[rank]
        quality = qualities[rank]
        ranked.append({"left": rows["left"][i]["id"], "right": rows["right"][j]["id"], "q_alpha": quality.both,
                       "q_alpha_left": quality.left, "q_alpha_right": quality.right, "r_v": float(r_v[rank]),
                       "r_v_unclipped": float(r_v_seed[rank]),
                       "index_left": float(reach["left"].index[i]), "index_right": float(reach["right"].index[j]),
                       "u_q": float(u_q[rank]), "ik": verdicts.get(int(rank))})
    document["ranked"] = ranked
    document["normalisation"] = normalisation
    steps.end("ik", checked, 0 if chosen is None else 1, document)
    document["steps"] = steps.records

    rank, joints = chosen
    i, j = pairs[rank]
    quality = qualities[rank]
    document["plan"] = {
        **{arm: arm_plan(setup, arm, hands[arm].hand, rows[arm][index], world_T_tcp[arm][index], joints[arm])
           for arm, index in (("left", i), ("right", j))},
        "q_alpha": quality.both, "q_alpha_left": quality.left, "q_alpha_right": quality.right,
        "r_v": float(r_v[rank]), "r_v_unclipped": float(r_v_seed[rank]), "u_q": float(u_q[rank]),
        "single_hand_sufficient": {"left": bool(quality.left >= required), "right": bool(quality.right >= required)},
        "one_hand": one_hand(quality.left, quality.right, required),
        "limits_source": {arm: hands[arm].hand.spec.limits_source for arm in arms},
        "limits": {arm: hands[arm].hand.spec.torque_source for arm in arms}}
    return document
