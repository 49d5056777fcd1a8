"""The documents the planners return: records of what a plan found, each with ``to_json``
giving the JSON that ``bimanual plan`` / ``bimanual transfer plan`` write and that
``bimanual/data/plan.schema.json`` and ``transfer.schema.json`` describe.

Units: lengths m, forces N, torques N m, angles rad (m for a prismatic joint), volumes m^3.
Frames: poses are 4x4 homogeneous matrices ``a_T_b``, in the world frame unless named
otherwise (``object_T_hand``: the hand's root frame in the object frame; contacts are in the
object frame). Optional parts a plan that stopped early has not reached are None and left
out of the JSON.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import Enum

import numpy as np


def as_json(value):
    """``value`` as JSON types: records by their fields (a field's ``json`` metadata renames
    it; None left out where ``optional``), arrays as lists, enums as their values."""
    if dataclasses.is_dataclass(value):
        out = {}
        for item in dataclasses.fields(value):
            content = getattr(value, item.name)
            if content is None and item.metadata.get("optional"):
                continue
            out[item.metadata.get("json", item.name)] = as_json(content)
        return out
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, dict):
        return {key: as_json(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [as_json(item) for item in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def optional(json_name: str | None = None):
    """A field that is None until the planner gets there, left out of the JSON while None."""
    return field(default=None, metadata={"optional": True, **({"json": json_name} if json_name else {})})


class Record:
    def to_json(self) -> dict:
        return as_json(self)


@dataclass
class StepRecord(Record):
    """One step of a planner: grasps or pairs in and out, and its seconds."""

    step: str
    count_in: int = field(metadata={"json": "in"})
    count_out: int = field(metadata={"json": "out"})
    seconds: float


@dataclass
class ArmPlan(Record):
    """One arm's part of a plan: its grasp (database id, hand), object_T_hand (4x4), the TCP
    it reaches, world_T_tcp (4x4), the arm's joints and the hand's ({name: rad or m}), and
    the grasp's contacts in the object frame ({position (m), normal (inward), link,
    force_limit: its realizable normal force, N, None for a passive one})."""

    grasp: int
    hand: str
    object_T_hand: list
    world_T_tcp: list
    arm_joints: dict
    hand_joints: dict
    contacts: list


@dataclass
class RankedPair(Record):
    """A pair of the ranking: the grasp ids, Q-alpha of both hands and of each alone along
    the task wrench (N), R^v above the table and unclipped (m^3), each arm's reachability
    index at its grasp (0..1), U^Q, and the IK verdict (None: not tried)."""

    left: int
    right: int
    q_alpha: float
    q_alpha_left: float
    q_alpha_right: float
    r_v: float
    r_v_unclipped: float
    index_left: float
    index_right: float
    u_q: float
    ik: object = None


@dataclass
class ChosenPair(Record):
    """The plan: each arm's part, the pair's Q-alpha (N) both and alone, R^v (m^3), U^Q,
    whether each hand alone resists the required wrench, which one does ("left", "right",
    "either" or None), and where the hands' force limits come from."""

    left: ArmPlan
    right: ArmPlan
    q_alpha: float
    q_alpha_left: float
    q_alpha_right: float
    r_v: float
    r_v_unclipped: float
    u_q: float
    single_hand_sufficient: dict
    one_hand: str | None
    limits_source: dict
    limits: dict


@dataclass
class PlanDocument(Record):
    """What ``plan`` found: the setup and object (name, and the spec to draw it again),
    world_T_object, the task wrench (N, N m, world frame), the required Q-alpha (N), the plan
    (None when a step left no pair: exit 3), the steps, the best pairs and what U^Q was
    normalised over."""

    setup: str
    object: str
    object_spec: object
    world_T_object: list
    task_wrench: list
    required: float
    plan: ChosenPair | None = None
    steps: list = field(default_factory=list)
    ranked: list | None = optional()
    normalisation: dict | None = optional()


@dataclass
class HandPlan(ArmPlan):
    """An arm's part of a transfer: as ArmPlan, with the arm and its hand's Q-alpha alone
    along the weight (N); the giver's also with its transfer qualities (TQ_GQ None:
    infinite)."""

    arm: str = ""
    q_alpha: float = 0.0
    transfer_quality: dict | None = optional()


@dataclass
class RankedReceiver(Record):
    """A receiver grasp of the transfer's ranking: its id, Q-alpha alone along the weight (N),
    the smaller reachability index of the two arms at its hand-over pose, U^Q, and the IK
    verdict (None: not tried)."""

    grasp: int
    q_alpha: float
    reachability_index: float
    u_q: float
    ik: object = None


@dataclass
class TriedPair(Record):
    """A giver and receiver grasp pair the transfer's IK check tried, and its verdict."""

    giver: int
    receiver: int
    result: object


@dataclass
class TransferDocument(Record):
    """What ``plan_transfer`` found: the setup and object, the giving and receiving arms, the
    measure ranking the giver's grasps, world_T_object, where the object is passed
    (world_T_object_handover) and the two hands' parts (None when a step left nothing: exit
    3), the required Q-alpha of each hand alone (N), the steps, the ranked receivers, the pairs
    IK tried, how many pairs had a hand-over pose and each arm's reachability index there."""

    setup: str
    object: str
    object_spec: object
    giver_arm: str = field(metadata={"json": "from"})
    receiver_arm: str = field(metadata={"json": "to"})
    measure: str
    world_T_object: list
    world_T_object_handover: list | None = None
    giver: HandPlan | None = None
    receiver: HandPlan | None = None
    required: float | None = optional()
    steps: list = field(default_factory=list)
    receivers: list | None = optional()
    tried: list | None = optional()
    pairs_with_handover_pose: int | None = optional()
    reachability_index: dict | None = optional()
