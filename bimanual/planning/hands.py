"""Hands on arms: which hand an arm carries and where (the mount).

A setup names each arm's hand (``"hand"`` in its file). The mount is hand_T_tcp, the TCP frame
in the hand's root frame, so that world_T_tcp = world_T_object object_T_hand hand_T_tcp. When
the hand is the arm's own (its root frame is a frame of the arm's robot model) the mount is
read from the model; another hand needs ``"mounts": {hand: tcp_T_hand}`` in the setup.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from bimanual.errors import InvalidInputError

if TYPE_CHECKING:
    from bimanual.kinematics.hands import HandModel


class MountedHand(NamedTuple):
    """A hand on an arm: its model (joints and bodies in its root frame) and the mount
    hand_T_tcp (4, 4; the arm's TCP frame in the hand's root frame, m), so that
    world_T_tcp = world_T_object object_T_hand hand_T_tcp."""

    hand: HandModel
    hand_T_tcp: np.ndarray


def arm_hand(setup, arm_name: str, hand=None, limits: dict | None = None) -> MountedHand:
    """The MountedHand of an arm: its setup's hand, or ``hand`` (a bundled
    hand's name, a hand file, or spec data), with the user's ``limits`` ({joint: N m or N})
    where given. Each call gives a hand model of its own (its bodies move independently)."""
    import pinocchio as pin

    from bimanual.kinematics.hands import HandModel, HandSpec, hand_data, with_limits

    arm = setup.arm(arm_name)
    source = hand or arm.hand
    if source is None:
        raise InvalidInputError(f"setup {setup.name}, arm {arm_name}: no hand; give it one", (f"hand_{arm_name}",))
    data = hand_data(source) if isinstance(source, str) else dict(source)
    name = data["name"]                   # the mount is the hand's, whatever limits it is given
    hand = HandModel(HandSpec.from_dict(with_limits(data, limits or {})))
    mounts = setup.spec.get("mounts", {})
    if name in mounts:
        tcp_T_hand = np.asarray(mounts[name], dtype=float)
        return MountedHand(hand, np.linalg.inv(tcp_T_hand))
    instance = setup.instances[arm.robot]
    model = instance.model
    if not model.existFrame(hand.spec.root_frame):
        raise InvalidInputError(f"setup {setup.name}, arm {arm_name}: hand {name} is not the arm's own; "
                                "declare its mount (\"mounts\": {hand: tcp_T_hand}) in the setup")
    placements = model.createData()
    pin.forwardKinematics(model, placements, instance.reference)
    pin.updateFramePlacements(model, placements)
    world_T_root = placements.oMf[model.getFrameId(hand.spec.root_frame)].homogeneous
    world_T_tcp = placements.oMf[arm.tcp_frame_id].homogeneous
    return MountedHand(hand, np.linalg.inv(world_T_root) @ world_T_tcp)
