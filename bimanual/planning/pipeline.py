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

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from bimanual.errors import BimanualError, InvalidInputError
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.metrics import STANDARD_GRAVITY

if TYPE_CHECKING:
    from bimanual.geometry.objects import ObjectModel
    from bimanual.kinematics.robots import RobotSetup


class NoPlanError(BimanualError):
    """No grasp pair survives a step of the planner; ``document`` holds what was found."""

    def __init__(self, message: str, document: dict):
        super().__init__(message)
        self.document = document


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


def resolved_inputs(setup, target) -> tuple[RobotSetup, ObjectModel]:
    """The setup and object of a request: as given when they are objects, else resolved once
    from a setup name and an object name or spec."""
    from bimanual.geometry.objects import ObjectModel, resolve_object
    from bimanual.kinematics.robots import RobotSetup, robot_setup

    return (setup if isinstance(setup, RobotSetup) else robot_setup(setup),
            target if isinstance(target, ObjectModel) else resolve_object(target))


def actuated_contacts(grasp: dict, friction: float, center_of_mass, torque_scale: float) -> ContactSet:
    """The contacts of a stored grasp that carry actuated force (passive ones left out), with
    their realizable normal-force limits (N, per cone edge where stored), in the object frame."""
    active = [c for c in grasp["contacts"] if not c.get("passive", False)]
    edges = [c.get("edge_limits") for c in active]
    return ContactSet.create([c["position"] for c in active], [c["normal"] for c in active], friction,
                             force_limits=[c["force_limit"] for c in active],
                             actuators=np.array([c["actuator"] for c in active], dtype=int),
                             center_of_mass=center_of_mass, torque_scale=torque_scale,
                             links=[c["link"] for c in active],
                             edge_limits=None if any(e is None for e in edges) else np.array(edges, dtype=float))


def hand_grasps(hands: dict, target: ObjectModel, db: str, count: int, seed: int = 0, progress=None) -> dict:
    """{key: the first ``count`` stored grasps of hands[key] (a HandModel) on the object}, each
    hand's built into the database first where it has too few (once per hand)."""
    from bimanual.db import GraspDatabase
    from bimanual.synthesis.build import build_grasps

    by_hand = {}
    for hand in hands.values():
        if hand.spec.name not in by_hand:
            build_grasps(hand.spec.data, target, db, count, seed=seed, progress=progress)
            with GraspDatabase(db, create=False) as database:
                by_hand[hand.spec.name] = database.grasps(hand.spec.name, target.name)[:count]
    return {key: by_hand[hand.spec.name] for key, hand in hands.items()}


def refuse_hands_without_grasps(rows: dict, hands: dict, object_name: str, document: dict) -> None:
    """NoPlanError (exit 3) naming the hand when one of the hands ({key: HandModel}) has no
    force-closure grasp of the object (rows: {key: its stored grasps}): its build went
    through every hypothesis and found none."""
    for key, grasps in rows.items():
        if not grasps:
            document["steps"] = []
            raise NoPlanError(f"step 'grasps': the {key} hand ({hands[key].spec.name}) has no force-closure "
                              f"grasp of {object_name} (every approach hypothesis was tried)", document)


def arm_plan(setup, arm: str, hand, grasp: dict, world_T_tcp: np.ndarray, q_arm: np.ndarray) -> dict:
    """One arm's part of a plan: its grasp (id, hand, object_T_hand, hand joints, contacts in
    the object frame with their realizable normal force, N), world_T_tcp and arm joints
    ({name: rad})."""
    return {"grasp": grasp["id"], "hand": hand.spec.name, "object_T_hand": grasp["object_T_hand"],
            "world_T_tcp": np.asarray(world_T_tcp).tolist(),
            "arm_joints": {name: float(v) for name, v in zip(setup.arm(arm).joints, q_arm)},
            "hand_joints": grasp["joints"],
            "contacts": [{"position": c["position"], "normal": c["normal"], "link": c["link"],
                          "force_limit": c.get("force_limit")} for c in grasp["contacts"]]}


def document_object_spec(target: ObjectModel):
    """The object spec as a plan document keeps it, to be drawn again (bimanual view): a
    catalogue name or spec as given, a user mesh's spec with its file's absolute path."""
    return target.spec if target.spec is not None else target.name


def one_hand(left: float, right: float, required: float) -> str | None:
    """Which hand alone resists the required wrench (Sundaram et al.'s first question): "left",
    "right", "either", or None when both are needed."""
    enough = [arm for arm, value in (("left", left), ("right", right)) if value >= required]
    return "either" if len(enough) == 2 else (enough[0] if enough else None)


class Steps:
    """The per-step record of a plan: pairs in and out and seconds; a step that leaves none
    raises NoPlanError naming it."""

    def __init__(self):
        self.records, self.start = [], None

    def begin(self):
        self.start = time.perf_counter()

    def end(self, name: str, count_in: int, count_out: int, document: dict) -> None:
        self.records.append({"step": name, "in": int(count_in), "out": int(count_out),
                             "seconds": round(time.perf_counter() - self.start, 4)})
        if count_out == 0:
            document["steps"] = self.records
            raise NoPlanError(f"no grasp pair survives step '{name}' ({count_in} in, 0 out; "
                              + ", ".join(f"{r['step']}: {r['in']} -> {r['out']}" for r in self.records[:-1])
                              + ")", document)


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
                                ("top", "grasps", "ik_attempts"))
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
