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
from bimanual.planning.documents import ChosenPair, PlanDocument, RankedPair
from bimanual.planning.shared import (
    Steps,
    actuated_contacts,
    arm_plan,
    document_object_spec,
    grasps_of_both_hands,
    placed_at,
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


@dataclass
class Scene:
    """What every step of one plan reads: the setup, the object and world_T_object (4x4), the
    arms ("left", "right") with their mounted hands, the grasps of each hand (stored grasps,
    database order) and their hands placed at them (object frame), world_T_tcp of each grasp
    ((N, 4, 4) per arm), the arms' maps, each grasp's packed wrench space and Q-alpha alone
    (N), the table and the obstacles (python-fcl bodies, world frame)."""

    setup: RobotSetup
    target: ObjectModel
    world_T_object: np.ndarray
    hands: dict
    rows: dict = field(default_factory=dict)
    placed: dict = field(default_factory=dict)
    world_T_tcp: dict = field(default_factory=dict)
    maps: dict = field(default_factory=dict)
    packed: dict = field(default_factory=dict)
    alone: dict = field(default_factory=dict)
    table: object = None
    obstacles: list = field(default_factory=list)
    arms: tuple = ("left", "right")

    def hands_only(self) -> dict:
        """{arm: HandModel}, without the mounts."""
        return {arm: mounted.hand for arm, mounted in self.hands.items()}


def plan(request: PlanRequest, progress=None) -> PlanDocument:
    """The plan document (bimanual.planning.documents.PlanDocument), step by step; a step that
    leaves no pair raises NoPlanError with the document so far."""
    from bimanual.reachability.defaults import DefaultMapsAhead

    scene, direction, document = checked_request(request)
    steps = Steps(document)
    with DefaultMapsAhead(scene.setup, [arm for arm in scene.arms if arm not in request.maps]) as maps_ahead:
        grasps_of_the_hands(scene, request, document, progress, maps_ahead)                 # 1
        free = pairs_whose_hands_do_not_collide(scene, request.db, steps)                  # 2
        each_hand_alone(scene, direction)               # step 5's part that needs no map, while they build
        reach, reachable = pairs_both_arms_reach(scene, request.maps, free, steps, maps_ahead)  # 3
    kept = pairs_clear_of_the_table(scene, request.obstacles, reachable, steps)  # 4
    pairs, qualities = task_qualities(scene, kept, direction, steps)          # 5
    strong = quality_filter(qualities, document.required, steps)              # 6
    ranking = ranked_pairs(scene, request, pairs, qualities, strong, document, steps)  # 7
    chosen = first_pair_ik_solves(scene, request, ranking, steps)            # 8
    document.ranked = [ranking.entry(rank, reach, chosen.verdicts.get(int(rank)))
                       for rank in ranking.order[:request.top]]
    steps.end("ik", chosen.checked, 0 if chosen.rank is None else 1)
    document.plan = chosen_pair(scene, ranking, chosen, document.required)
    return document


def checked_request(request: PlanRequest) -> tuple[Scene, np.ndarray, PlanDocument]:
    """The request's values checked (InvalidInputError naming what to fix), its hands mounted,
    and the task: the scene, the task wrench's unit direction in the object frame, and the
    document begun (the wrench, N and N m, world frame; required: its magnitude times the
    safety factor, N)."""
    from bimanual.planning.hands import arm_hand
    from bimanual.planning.ranking import check_weights
    from bimanual.planning.task import task_direction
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
    if not {"left", "right"} <= set(setup.arms):
        raise InvalidInputError(f"setup {setup.name} needs a left and a right arm")
    hands = {arm: arm_hand(setup, arm, request.hands.get(arm), request.hand_limits) for arm in ("left", "right")}
    known = {j for hand, _ in hands.values() for j in (*hand.spec.joints, *(m for m, _ in hand.spec.motors.values()))}
    unknown = set(request.hand_limits) - known
    if unknown:
        raise InvalidInputError(f"hand limits for joints or motors neither hand has: {', '.join(sorted(unknown))}")
    wrench = np.array([0, 0, -STANDARD_GRAVITY * target.mass, 0, 0, 0]) if request.task_wrench is None \
        else np.asarray(request.task_wrench, dtype=float)
    direction, magnitude = task_direction(world_T_object, wrench, target.radius)
    document = PlanDocument(setup=setup.name, object=target.name, object_spec=document_object_spec(target),
                            world_T_object=world_T_object.tolist(), task_wrench=wrench.tolist(),
                            required=request.safety * magnitude)
    return Scene(setup, target, world_T_object, hands), direction, document


def grasps_of_the_hands(scene: Scene, request: PlanRequest, document: PlanDocument, progress, maps_ahead) -> None:
    """Step 1: each hand's first ``request.grasps`` stored grasps, built where the database has
    too few (none built when a gripper opens too little for the object) while ``maps_ahead``
    (DefaultMapsAhead) loads the default maps; the hands placed at them and world_T_tcp of each."""
    hands = scene.hands_only()
    scene.rows = grasps_of_both_hands(hands, scene.target, request.db, request.grasps, request.seed, progress, document,
                                      maps_ahead)
    for arm in scene.arms:
        object_T_hands, scene.placed[arm] = placed_at(hands[arm], scene.rows[arm])
        scene.world_T_tcp[arm] = scene.world_T_object @ object_T_hands @ scene.hands[arm].hand_T_tcp


def pairs_whose_hands_do_not_collide(scene: Scene, db: str, steps: Steps) -> np.ndarray:
    """Step 2: (L, R) bool, the pairs whose hands do not collide (python-fcl, stored in the
    database and computed once)."""
    from bimanual.db import GraspDatabase
    from bimanual.planning.pairs import colliding_pairs

    steps.begin()
    ids = {arm: [g.id for g in scene.rows[arm]] for arm in scene.arms}
    with GraspDatabase(db, create=False) as database:
        collide = database.pair_collisions(ids["left"], ids["right"])
        if collide is None:
            collide = colliding_pairs(scene.hands["left"].hand, scene.placed["left"],
                                      scene.hands["right"].hand, scene.placed["right"])
            database.store_pair_collisions(ids["left"], ids["right"], collide)
    free = ~collide
    steps.end("pairs", free.size, free.sum())
    return free


def pairs_both_arms_reach(scene: Scene, maps: dict, free: np.ndarray, steps: Steps,
                          maps_ahead) -> tuple[dict, np.ndarray]:
    """Step 3: each arm's map answer at its grasps' TCPs ({arm: MapAnswer}; the default maps of
    ``maps_ahead`` where ``maps`` gives none) and the (L, R) pairs both arms reach."""
    steps.begin()
    scene.maps = {arm: maps.get(arm) or maps_ahead.get(arm) for arm in scene.arms}
    reach = {arm: scene.maps[arm].query(scene.world_T_tcp[arm]) for arm in scene.arms}
    reachable = free & reach["left"].reachable[:, None] & reach["right"].reachable[None, :]
    steps.end("reachability", free.sum(), reachable.sum())
    return reach, reachable


def pairs_clear_of_the_table(scene: Scene, obstacles: list, reachable: np.ndarray, steps: Steps) -> np.ndarray:
    """Step 4: the (L, R) pairs whose hands touch neither the table nor the obstacles."""
    from bimanual.planning.scene import Table, hands_touch

    steps.begin()
    scene.table = Table.of(scene.setup)
    scene.obstacles = [scene.table.body(), *obstacles]
    clear = {arm: ~hands_touch(scene.hands[arm].hand, scene.world_T_object @ scene.placed[arm].poses,
                               scene.obstacles) for arm in scene.arms}
    kept = reachable & clear["left"][:, None] & clear["right"][None, :]
    steps.end("environment", reachable.sum(), kept.sum())
    return kept


def each_hand_alone(scene: Scene, direction: np.ndarray) -> None:
    """The part of step 5 that needs no map: each grasp's wrench space (packed for ray
    shooting, ``scene.packed``) and its Q-alpha alone along the task wrench (``scene.alone``,
    (N,) per arm, N). The plan runs it while the default maps load or build, and with it the
    pair kernel's first call (its compilation, on a fresh install)."""
    from bimanual.grasp.ray_batch import PackedSpaces, pair_q_alphas, single_q_alphas
    from bimanual.planning.task import hand_space

    target, rows = scene.target, scene.rows
    for arm in scene.arms:
        if rows[arm] is rows["left"] and "left" in scene.packed:       # one hand on both arms: packed once
            scene.packed[arm], scene.alone[arm] = scene.packed["left"], scene.alone["left"]
            continue
        scene.packed[arm] = PackedSpaces.of([hand_space(actuated_contacts(grasp, target.friction,
                                                                          target.center_of_mass, target.radius))
                                             for grasp in rows[arm]])
        scene.alone[arm] = single_q_alphas(scene.packed[arm], np.arange(len(rows[arm])), direction)
    pair_q_alphas(scene.packed["left"], scene.packed["right"], np.zeros((1, 2), dtype=np.int64), direction)


def task_qualities(scene: Scene, kept: np.ndarray, direction: np.ndarray, steps: Steps) -> tuple[np.ndarray, list]:
    """Step 5: the kept pairs (P, 2) of grasp indices and their Q-alpha along the task wrench
    (PairQuality: both hands with block actuation, and each alone (each_hand_alone); N)."""
    from bimanual.grasp.ray_batch import pair_q_alphas
    from bimanual.planning.task import PairQuality

    steps.begin()
    pairs = np.argwhere(kept)
    both = pair_q_alphas(scene.packed["left"], scene.packed["right"], pairs, direction)
    left, right = scene.alone["left"], scene.alone["right"]
    qualities = [PairQuality(float(q), float(left[i]), float(right[j])) for q, (i, j) in zip(both, pairs)]
    steps.end("task quality", len(pairs), len(pairs))
    return pairs, qualities


def quality_filter(qualities: list, required: float, steps: Steps) -> np.ndarray:
    """Step 6: (P,) bool, the pairs whose Q-alpha reaches the required one (N)."""
    steps.begin()
    strong = np.array([q.both >= required for q in qualities], dtype=bool)
    steps.end("quality filter", len(qualities), strong.sum())
    return strong


@dataclass
class Ranking:
    """The strong pairs (S, 2) with their qualities (PairQuality, N), world_T_tcp of each arm
    ((S, 4, 4)), R^v above the table and unclipped (m^3), U^Q, and their order by U^Q, best
    first."""

    pairs: np.ndarray
    qualities: list
    left_tcp: np.ndarray
    right_tcp: np.ndarray
    r_v: np.ndarray
    r_v_unclipped: np.ndarray
    u_q: np.ndarray
    order: np.ndarray
    ids: dict

    def entry(self, rank: int, reach: dict, ik) -> RankedPair:
        i, j = self.pairs[rank]
        quality = self.qualities[rank]
        return RankedPair(left=self.ids["left"][i], right=self.ids["right"][j], q_alpha=quality.both,
                          q_alpha_left=quality.left, q_alpha_right=quality.right, r_v=float(self.r_v[rank]),
                          r_v_unclipped=float(self.r_v_unclipped[rank]), index_left=float(reach["left"].index[i]),
                          index_right=float(reach["right"].index[j]), u_q=float(self.u_q[rank]), ik=ik)


def ranked_pairs(scene: Scene, request: PlanRequest, pairs: np.ndarray, qualities: list, strong: np.ndarray,
                 document: PlanDocument, steps: Steps) -> Ranking:
    """Step 7: R^v (the fused voxels above the table top; the seed's whole volume beside it)
    and U^Q, normalised across the database's bimanual grasps in this scene (eq. 22: every
    pair of step 5, so that the quality filter does not move the weights), ranked among the
    strong pairs."""
    from bimanual.planning.ranking import unified_quality
    from bimanual.reachability.fusion import FusionMaps

    steps.begin()
    fusion = FusionMaps(scene.maps["left"], scene.maps["right"])
    left_tcp, right_tcp = scene.world_T_tcp["left"][pairs[:, 0]], scene.world_T_tcp["right"][pairs[:, 1]]
    fuse = fusion.constrained_volumes if request.fusion == "constrained" else fusion.unconstrained_volumes
    volumes = fuse(left_tcp, right_tcp, floor=scene.table.height)
    q_all = np.array([q.both for q in qualities])
    u_q_all = unified_quality(q_all, volumes.above, request.weights)
    document.normalisation = {"pairs": int(len(pairs)), "over": "every pair of step 5, before the quality filter",
                              "weights": [float(w) for w in request.weights],
                              "q_alpha": [float(q_all.min()), float(q_all.max())],
                              "r_v": [float(volumes.above.min()), float(volumes.above.max())]}
    u_q = u_q_all[strong]
    ranking = Ranking(pairs[strong], [q for q, keep in zip(qualities, strong) if keep], left_tcp[strong],
                      right_tcp[strong], volumes.above[strong], volumes.total[strong], u_q,
                      np.argsort(-u_q, kind="stable"),
                      {arm: [g.id for g in scene.rows[arm]] for arm in scene.arms})
    steps.end("ranking", len(ranking.pairs), len(ranking.pairs))
    return ranking


@dataclass
class IKOutcome:
    """Step 8's outcome: the rank of the first pair IK solves free of collision (None: none),
    its arm joints ({arm: (dof,) rad}), the verdicts of the pairs tried ({rank: IKVerdict})
    and how many were tried."""

    rank: int | None
    joints: dict
    verdicts: dict
    checked: int


def first_pair_ik_solves(scene: Scene, request: PlanRequest, ranking: Ranking, steps: Steps) -> IKOutcome:
    """Step 8 (its record is ended by the caller, after the ranked pairs are written): IK of
    both arms in U^Q order, the hands at their grasp joints, free of self-, arm-arm,
    arm-table and arm-object collision; the first that passes is the plan."""
    from bimanual.planning.verify import IKVerdict, verify_pair

    steps.begin()
    outcome = IKOutcome(None, {}, {}, 0)
    held_body = scene.target.collision_body()
    held_body.move(scene.world_T_object)
    for rank in ranking.order[:request.ik_attempts]:
        outcome.checked += 1
        i, j = ranking.pairs[rank]
        verdict, joints = verify_pair(scene.setup, {"left": ranking.left_tcp[rank], "right": ranking.right_tcp[rank]},
                                      scene.obstacles, np.random.default_rng(request.seed + int(rank)),
                                      grasps={"left": scene.rows["left"][i], "right": scene.rows["right"][j]},
                                      held_body=held_body)
        outcome.verdicts[int(rank)] = verdict
        if verdict is IKVerdict.OK:
            outcome.rank, outcome.joints = int(rank), joints
            break
    return outcome


def chosen_pair(scene: Scene, ranking: Ranking, chosen: IKOutcome, required: float) -> ChosenPair:
    """The plan: each arm's part at the pair IK solved, its qualities and the one-hand answer."""
    rank = chosen.rank
    i, j = ranking.pairs[rank]
    quality = ranking.qualities[rank]
    tcps = {"left": ranking.left_tcp[rank], "right": ranking.right_tcp[rank]}
    return ChosenPair(
        **{arm: arm_plan(scene.setup, arm, scene.hands[arm].hand, scene.rows[arm][index], tcps[arm], chosen.joints[arm])
           for arm, index in (("left", i), ("right", j))},
        q_alpha=quality.both, q_alpha_left=quality.left, q_alpha_right=quality.right,
        r_v=float(ranking.r_v[rank]), r_v_unclipped=float(ranking.r_v_unclipped[rank]), u_q=float(ranking.u_q[rank]),
        single_hand_sufficient={"left": bool(quality.left >= required), "right": bool(quality.right >= required)},
        one_hand=one_hand(quality.left, quality.right, required),
        limits_source={arm: scene.hands[arm].hand.spec.limits_source for arm in scene.arms},
        limits={arm: scene.hands[arm].hand.spec.torque_source for arm in scene.arms})
