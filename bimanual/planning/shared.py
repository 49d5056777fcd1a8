"""What the bimanual planner (bimanual.planning.pipeline) and the transfer planner
(bimanual.transfer.plan) share: the inputs resolved once, the per-step record and its
NoPlanError, the check that each gripper opens wide enough, each hand's grasps from the
database, a stored grasp's actuated contacts, and an arm's part of a plan document."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from bimanual.errors import BimanualError
from bimanual.grasp.contacts import ContactSet
from bimanual.planning.documents import ArmPlan, StepRecord

if TYPE_CHECKING:
    from bimanual.db import StoredGrasp
    from bimanual.geometry.objects import ObjectModel
    from bimanual.kinematics.robots import RobotSetup


class NoPlanError(BimanualError):
    """No grasp pair survives a step of the planner; ``document`` (a PlanDocument or
    TransferDocument) holds what was found."""

    def __init__(self, message: str, document):
        super().__init__(message)
        self.document = document


def resolved_inputs(setup, target) -> tuple[RobotSetup, ObjectModel]:
    """The setup and object of a request: as given when they are objects, else resolved once
    from a setup name and an object name or spec."""
    from bimanual.geometry.objects import ObjectModel, resolve_object
    from bimanual.kinematics.robots import RobotSetup, robot_setup

    return (setup if isinstance(setup, RobotSetup) else robot_setup(setup),
            target if isinstance(target, ObjectModel) else resolve_object(target))


def actuated_contacts(grasp: StoredGrasp, friction: float, center_of_mass, torque_scale: float) -> ContactSet:
    """The contacts of a stored grasp that carry actuated force (passive ones left out), with
    their realizable normal-force limits (N, per cone edge where stored), in the object frame."""
    active = [c for c in grasp.contacts if not c.get("passive", False)]
    edges = [c.get("edge_limits") for c in active]
    return ContactSet.create([c["position"] for c in active], [c["normal"] for c in active], friction,
                             force_limits=[c["force_limit"] for c in active],
                             actuators=np.array([c["actuator"] for c in active], dtype=int),
                             center_of_mass=center_of_mass, torque_scale=torque_scale,
                             links=[c["link"] for c in active],
                             edge_limits=None if any(e is None for e in edges) else np.array(edges, dtype=float))


def hand_grasps(hands: dict, target: ObjectModel, db: str, count: int, seed: int = 0, progress=None,
                one_worker: bool = False) -> dict:
    """{key: the first ``count`` stored grasps of hands[key] (a HandModel) on the object}, each
    hand's built into the database first where it has too few (once per hand; on every core,
    or with ``one_worker`` in one worker process beside this one's other work)."""
    from bimanual.db import GraspDatabase
    from bimanual.synthesis.build import build_grasps

    by_hand = {}
    for hand in hands.values():
        if hand.spec.name not in by_hand:
            build_grasps(hand.spec.data, target, db, count, seed=seed, progress=progress,
                         workers=1 if one_worker else None, apart=one_worker)
            with GraspDatabase(db, create=False) as database:
                by_hand[hand.spec.name] = database.grasps(hand.spec.name, target.name)[:count]
    return {key: by_hand[hand.spec.name] for key, hand in hands.items()}


def placed_at(hand, grasps: list[StoredGrasp]):
    """The grasps' object_T_hand (N, 4, 4) and the hand (a HandModel) placed at each with its
    joints (PlacedHands, object frame)."""
    from bimanual.planning.pairs import PlacedHands

    object_T_hands = np.array([g.object_T_hand for g in grasps], dtype=float).reshape(-1, 4, 4)
    return object_T_hands, PlacedHands.of(hand, object_T_hands, [g.joints for g in grasps])


def grasps_of_both_hands(hands: dict, target: ObjectModel, db: str, count: int, seed: int, progress,
                         document, maps_ahead=None) -> dict:
    """Both planners' step 'grasps': {key: the first ``count`` stored grasps of hands[key] (a
    HandModel)}, built where the database has too few; NoPlanError (exit 3) before anything is
    built when a gripper opens too little for the object, and after, when a hand has none.
    ``maps_ahead`` (a DefaultMapsAhead) is started once the request has passed the refusal, so
    that the default maps are built while the grasps are."""
    refuse_grippers_too_small(hands, target, document)
    if maps_ahead is not None:
        maps_ahead.start()
    beside_a_map_build = maps_ahead is not None and maps_ahead.building    # it takes every core
    rows = hand_grasps(hands, target, db, count, seed, progress, beside_a_map_build)
    refuse_hands_without_grasps(rows, hands, target.name, document)
    return rows


def refuse_grippers_too_small(hands: dict, target: ObjectModel, document) -> None:
    """NoPlanError (exit 3) before anything is built, naming the hand, when a parallel gripper
    of ``hands`` ({key: HandModel}) opens less than the object's narrowest antipodal width
    (ObjectModel.narrowest_width). Hands with no stated opening, and objects whose smallest
    box extent fits the opening (they fit between the jaws whole), are not measured."""
    for key, hand in hands.items():
        opening = hand.spec.opening
        if opening is None or opening >= min(target.size):
            continue
        width = target.narrowest_width()
        stated = "from its URDF" if hand.spec.opening_source.startswith("urdf") else "as its hand file states"
        if width > opening:
            raise NoPlanError(f"step 'grasps': the object's narrowest width {1000 * width:.1f} mm exceeds the "
                              f"{key} gripper's opening {1000 * opening:.1f} mm ({hand.spec.name}, {stated}; a hand "
                              "file may state your gripper's own opening)", document)


def refuse_hands_without_grasps(rows: dict, hands: dict, object_name: str, document) -> None:
    """NoPlanError (exit 3) naming the hand when one of the hands ({key: HandModel}) has no
    force-closure grasp of the object (rows: {key: its stored grasps}): its build went
    through every hypothesis and found none."""
    for key, grasps in rows.items():
        if not grasps:
            raise NoPlanError(f"step 'grasps': the {key} hand ({hands[key].spec.name}) has no force-closure "
                              f"grasp of {object_name} (every approach hypothesis was tried)", document)


def arm_plan(setup, arm: str, hand, grasp: StoredGrasp, world_T_tcp: np.ndarray, q_arm: np.ndarray) -> ArmPlan:
    """One arm's part of a plan: its grasp (id, hand, object_T_hand, hand joints, contacts in
    the object frame with their realizable normal force, N), world_T_tcp and arm joints
    ({name: rad})."""
    return ArmPlan(grasp=grasp.id, hand=hand.spec.name, object_T_hand=grasp.object_T_hand,
                  world_T_tcp=np.asarray(world_T_tcp).tolist(),
                  arm_joints={name: float(v) for name, v in zip(setup.arm(arm).joints, q_arm)},
                  hand_joints=grasp.joints,
                  contacts=[{"position": c["position"], "normal": c["normal"], "link": c["link"],
                             "force_limit": c.get("force_limit")} for c in grasp.contacts])


def document_object_spec(target: ObjectModel):
    """The object spec as a plan document keeps it, to be drawn again (bimanual view): a
    catalogue name or spec as given, a user mesh's spec with its file's absolute path."""
    return target.spec if target.spec is not None else target.name


class Steps:
    """The per-step record of a plan, kept in its document (``document.steps``): pairs in and
    out and seconds; a step that leaves none raises NoPlanError naming it."""

    def __init__(self, document):
        self.document, self.start = document, None

    def begin(self):
        self.start = time.perf_counter()

    def end(self, name: str, count_in: int, count_out: int) -> StepRecord:
        records = self.document.steps
        records.append(StepRecord(name, int(count_in), int(count_out), round(time.perf_counter() - self.start, 4)))
        if count_out == 0:
            raise NoPlanError(f"no grasp pair survives step '{name}' ({count_in} in, 0 out; "
                              + ", ".join(f"{r.step}: {r.count_in} -> {r.count_out}" for r in records[:-1])
                              + ")", self.document)
        return records[-1]
