"""Planning a hand-to-hand transfer: which grasp the giver takes, where the object is passed,
and which grasp the receiver takes there, checked by IK and collision.

    1 giver grasps reachable at the object's pose (the giver's map), clear of the table and
      strong enough alone (Q-alpha along the weight, N, at least the weight times the safety
      factor, as the planner's), ranked by U^Q of their own Q-alpha and a transfer measure of
      the transfer-quality paper (--measure; default TQ_SA, the share of the object's surface
      the giver leaves free: not a ratio to the giver's own quality): good for the giver, and
      room for the receiver  ->  2 receiver grasps as strong, whose hand does not
      meet the giver's (python-fcl, all links)  ->  3 a hand-over pose per pair: constrained
      fusion of the two arms' maps gives every translation of the object at which both arms
      reach their grasps; the one whose smaller reachability index of the two arms is highest,
      with the object and both hands clear of the table; for the first giver grasp with such
      poses, its receivers ranked by U^Q of their Q-alpha and that index  ->  4 IK of both arms
      there (the scene as the planner's IK check sees it), receivers in U^Q order.

A step that leaves nothing raises NoPlanError naming it (exit 3).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.planning.documents import HandPlan, RankedReceiver, TransferDocument, TriedPair
from bimanual.planning.shared import Steps, resolved_inputs

if TYPE_CHECKING:
    from bimanual.geometry.objects import ObjectModel
    from bimanual.kinematics.robots import RobotSetup

MEASURES = {"MQ": "TQ_MQ", "GQ": "TQ_GQ", "SA": "TQ_SA", "NP": "TQ_NP"}


@dataclass
class TransferRequest:
    """What to plan: setup (a RobotSetup), object (an ObjectModel) and its pose
    (world_T_object), the giving arm, the grasp database and grasps per hand, the TQ measure
    ranking the giver's grasps, the object points of the TQ, how many pairs get a hand-over
    search and IK at most, and the arms' maps. A setup or object given by name (or spec) is
    resolved here, once."""

    setup: RobotSetup
    object: ObjectModel
    world_T_object: np.ndarray
    giver: str
    db: str
    grasps: int = 200
    measure: str = "SA"
    points: int = 5000
    seed: int = 0
    attempts: int = 30
    handover_candidates: int = 5
    maps: dict = field(default_factory=dict)        # {arm: ReachabilityMap}; default: the default maps
    safety: float = 1.5                             # the weight times this: what each hand must hold alone
    weights: tuple[float, float] = (0.5, 0.5)       # U^Q of a receiver: its Q-alpha, the reachability there
    ik_attempts: int = 100                          # receivers tried by IK at most
    top: int = 10                                   # ranked receivers in the document

    def __post_init__(self):
        self.setup, self.object = resolved_inputs(self.setup, self.object)


def plan_transfer(request: TransferRequest, progress=None) -> TransferDocument:
    """The transfer plan document (bimanual.planning.documents.TransferDocument); a step that
    leaves nothing raises NoPlanError with the document so far."""
    from bimanual.grasp.ray_batch import PackedSpaces, single_q_alphas
    from bimanual.planning.hands import arm_hand
    from bimanual.planning.pairs import colliding_pairs
    from bimanual.planning.ranking import unified_quality
    from bimanual.planning.scene import Table, hands_touch
    from bimanual.planning.shared import (
        actuated_contacts,
        arm_plan,
        document_object_spec,
        grasps_of_both_hands,
        placed_at,
    )
    from bimanual.planning.task import hand_space, task_direction
    from bimanual.planning.verify import IKVerdict, verify_pair
    from bimanual.reachability.defaults import DefaultMapsAhead
    from bimanual.reachability.fusion import FusionMaps
    from bimanual.spatial import rigid_pose
    from bimanual.synthesis.grasps import (
        weight_wrench,  # (0, 0, -m g): here in the world frame
    )
    from bimanual.transfer.build import transfer_qualities

    setup, target = request.setup, request.object
    world_T_object = rigid_pose(request.world_T_object, "the object pose world_T_object")
    if request.giver not in ("left", "right"):
        raise InvalidInputError("the giver is left or right (the arm that gives)", ("giver",))
    if request.measure not in MEASURES:
        raise InvalidInputError(f"the measure is one of {', '.join(MEASURES)}", ("measure",))
    if request.grasps < 1 or request.attempts < 1:
        raise InvalidInputError("the grasps per hand and the attempts must be at least 1", ("grasps",))
    receiver = "right" if request.giver == "left" else "left"
    arms = {"giver": request.giver, "receiver": receiver}
    hands = {role: arm_hand(setup, arm) for role, arm in arms.items()}
    table = Table.of(setup)
    obstacles = [table.body()]
    document = TransferDocument(setup=setup.name, object=target.name, object_spec=document_object_spec(target),
                                giver_arm=request.giver, receiver_arm=receiver, measure=MEASURES[request.measure],
                                world_T_object=world_T_object.tolist())
    steps = Steps(document)

    with DefaultMapsAhead(setup, [arm for arm in arms.values() if arm not in request.maps]) as maps_ahead:
        rows = grasps_of_both_hands({role: mounted.hand for role, mounted in hands.items()}, target, request.db,
                                    request.grasps, request.seed, progress, document, maps_ahead)
        beside_a_map_build = maps_ahead.building                  # it takes every core: one worker beside it
        values, _ = transfer_qualities(request.db, hands["giver"].hand.spec.data, target,
                                       hands["receiver"].hand.spec.name, request.points, request.seed,
                                       workers=1 if beside_a_map_build else None, apart=beside_a_map_build)
        tq = {v["id"]: v for v in values}

        # 1. the giver's grasps: reachable where the object is, clear of the table, strong enough
        # alone (Q-alpha along the weight, as the planner's), ranked by the transfer measure
        steps.begin()
        maps = {role: request.maps.get(arm) or maps_ahead.get(arm) for role, arm in arms.items()}
    object_T_hands, placed = {}, {}
    for role in rows:
        object_T_hands[role], placed[role] = placed_at(hands[role].hand, rows[role])
    giver_tcp = world_T_object @ object_T_hands["giver"] @ hands["giver"].hand_T_tcp
    touching = hands_touch(hands["giver"].hand, world_T_object @ placed["giver"].poses, obstacles)
    direction, magnitude = task_direction(world_T_object, weight_wrench(target.mass), target.radius)
    required = request.safety * magnitude
    alone = {role: single_q_alphas(PackedSpaces.of([hand_space(actuated_contacts(
        g, target.friction, target.center_of_mass, target.radius)) for g in rows[role]]),
        np.arange(len(rows[role])), direction) for role in rows}
    document.required = required
    usable = np.flatnonzero(maps["giver"].query(giver_tcp).reachable & ~touching & (alone["giver"] >= required))
    measure = np.array([_score(tq[g.id][MEASURES[request.measure]]) for g in rows["giver"]])
    finite = np.where(np.isfinite(measure), measure, np.max(measure[np.isfinite(measure)], initial=0.0))
    score = unified_quality(alone["giver"][usable], finite[usable], request.weights) if len(usable) else usable
    givers = [int(k) for k in usable[np.argsort(-score, kind="stable")]]
    steps.end("giver grasps", len(rows["giver"]), len(givers))

    # 2. receiver grasps strong enough alone whose hand does not meet the giver's
    steps.begin()
    collide = colliding_pairs(hands["giver"].hand, placed["giver"], hands["receiver"].hand, placed["receiver"])
    strong = alone["receiver"] >= required
    receivers = {i: [int(j) for j in np.flatnonzero(strong & ~collide[i])] for i in givers}
    steps.end("receiver grasps", len(givers) * len(rows["receiver"]), sum(map(len, receivers.values())))

    # 3. hand-over poses: per giver grasp in measure order, each receiver's best pose from the
    # fused maps; the receivers ranked by U^Q of their own Q-alpha and the smaller reachability
    # index of the two arms there (the planner's weights)  ->  4. IK in that order
    steps.begin()
    fusion = FusionMaps(maps["giver"], maps["receiver"])
    rng = np.random.default_rng(request.seed)
    examined, with_pose, tried, chosen, ik_seconds = 0, 0, [], None, 0.0
    for i in givers[:request.attempts]:
        found = {}
        for j in receivers[i]:
            grasp = {"giver": i, "receiver": j}
            poses = handover_poses(fusion, hands, {role: placed[role].poses[k] for role, k in grasp.items()},
                                   {role: object_T_hands[role][k] for role, k in grasp.items()}, world_T_object,
                                   target.mesh, table, obstacles, request.handover_candidates)
            examined += 1
            if poses:
                found[j] = poses
        with_pose += len(found)
        if not found:
            continue
        candidates = list(found)
        index = np.array([min(found[j][0][1]) for j in candidates])
        u_q = unified_quality(alone["receiver"][candidates], index, request.weights)
        order = np.argsort(-u_q, kind="stable")
        ranked = [RankedReceiver(grasp=rows["receiver"][candidates[k]].id,
                                 q_alpha=float(alone["receiver"][candidates[k]]),
                                 reachability_index=float(index[k]), u_q=float(u_q[k])) for k in order]
        started = time.perf_counter()
        for entry, k in zip(ranked, order):
            j = candidates[k]
            grasp = {"giver": i, "receiver": j}
            grasps = {arms[role]: rows[role][g] for role, g in grasp.items()}
            for world_T_handover, indices in found[j]:
                tcps = {arms[role]: world_T_handover @ object_T_hands[role][g] @ hands[role].hand_T_tcp
                        for role, g in grasp.items()}
                held = target.collision_body()
                held.move(world_T_handover)
                verdict, joints = verify_pair(setup, tcps, obstacles, rng, grasps=grasps, held_body=held)
                if verdict is IKVerdict.OK:
                    chosen = Handover(i, j, world_T_handover, indices, tcps, joints)
                    break
            entry.ik = verdict
            tried.append(TriedPair(giver=rows["giver"][i].id, receiver=entry.grasp, result=verdict))
            if chosen is not None or len(tried) >= request.ik_attempts:
                break
        ik_seconds += time.perf_counter() - started
        document.receivers = ranked[:request.top]
        if chosen is not None or len(tried) >= request.ik_attempts:
            break
    document.tried = tried
    document.pairs_with_handover_pose = with_pose
    record = steps.end("hand-over pose", examined, with_pose)
    record.seconds = round(record.seconds - ik_seconds, 4)
    steps.begin()
    steps.end("ik", len(tried), int(chosen is not None)).seconds = round(ik_seconds, 4)

    document.world_T_object_handover = chosen.world_T_object.tolist()
    document.reachability_index = {"giver": chosen.indices[0], "receiver": chosen.indices[1]}
    for role, k in (("giver", chosen.giver), ("receiver", chosen.receiver)):
        arm = arms[role]
        part = arm_plan(setup, arm, hands[role].hand, rows[role][k], chosen.world_T_tcp[arm], chosen.joints[arm])
        setattr(document, role, HandPlan(**vars(part), arm=arm, q_alpha=float(alone[role][k])))
    document.giver.transfer_quality = {m: tq[rows["giver"][chosen.giver].id][m] for m in MEASURES.values()}
    return document


@dataclass
class Handover:
    """The transfer IK solved: the giver's and receiver's grasp indices, where the object is
    passed (world_T_object, 4x4), each arm's reachability index there, the TCPs ({arm:
    world_T_tcp}) and arm joints ({arm: (dof,) rad})."""

    giver: int
    receiver: int
    world_T_object: np.ndarray
    indices: tuple
    world_T_tcp: dict
    joints: dict


def _score(value) -> float:
    """A TQ value for ranking (TQ_GQ None: infinite)."""
    return np.inf if value is None else float(value)


def handover_poses(fusion, hands: dict, hand_bodies: dict, object_T_hands: dict, world_T_object: np.ndarray, mesh,
                   table, obstacles: list, count: int) -> list[tuple[np.ndarray, tuple[float, float]]]:
    """Up to ``count`` object poses (world_T_object, translated from the given one) where both
    arms reach their grasps, best first by the smaller of the two reachability indices, with
    the object and both hands clear of the table (ties: the least moved from the given pose):
    [(world_T_object, (index giver, index receiver))].

    ``fusion``: FusionMaps of the giver's and the receiver's maps; per role ("giver",
    "receiver"): ``hands`` (MountedHand), ``hand_bodies`` (G, 4, 4) the hand's bodies
    in the object frame at its grasp, ``object_T_hands`` (4, 4) the grasp."""
    from bimanual.planning.scene import hands_touch

    roles = ("giver", "receiver")
    tcp = {role: world_T_object @ object_T_hands[role] @ hands[role].hand_T_tcp for role in roles}
    voxels = np.flatnonzero(fusion.constrained(tcp["giver"], tcp["receiver"]).occupied)
    shifts = fusion.first.grid.center_of(voxels) - tcp["giver"][:3, 3]            # object translations
    lowest = (mesh.vertices @ world_T_object[:3, :3].T + world_T_object[:3, 3])[:, 2].min()
    shifts = shifts[lowest + shifts[:, 2] >= table.height + 0.02]                    # the object above the table
    if len(shifts) == 0:
        return []
    maps = {"giver": fusion.first, "receiver": fusion.second}
    moved = {role: np.repeat(tcp[role][None], len(shifts), axis=0) for role in roles}
    for role in roles:
        moved[role][:, :3, 3] += shifts
    indices = np.stack([maps[role].query(moved[role]).index for role in roles], axis=1)
    order = np.lexsort((np.linalg.norm(shifts, axis=1), -indices.min(axis=1)))   # ties: the nearest the start
    found = []
    for k in order:
        pose = world_T_object.copy()
        pose[:3, 3] += shifts[k]
        if not any(hands_touch(hands[role].hand, (pose @ hand_bodies[role])[None], obstacles)[0] for role in roles):
            found.append((pose, (float(indices[k, 0]), float(indices[k, 1]))))
            if len(found) == count:
                break
    return found
