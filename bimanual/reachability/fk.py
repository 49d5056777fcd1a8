"""Compiled forward kinematics of an arm's chain for the map build: rigid transforms without
allocation (rows 0..2 of 4 x 4 arrays), rotations about an axis (Rodrigues' formula: a kernel
needs its own, scipy's cannot be called from it) and the frames of one configuration.

The chain is :class:`bimanual.reachability.chain.ArmChain`: ``constants`` (n + 1, 4, 4), the
fixed transforms before each joint and to the TCP, ``axes`` (n, 3), each joint's unit axis in
its own frame.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def place(frame, transform, out):
    """out = frame @ transform for rigid 4 x 4 transforms (rows 0..2), no allocation."""
    for i in range(3):
        for j in range(4):
            value = frame[i, 0] * transform[0, j] + frame[i, 1] * transform[1, j] + frame[i, 2] * transform[2, j]
            out[i, j] = value + frame[i, 3] if j == 3 else value


@njit(cache=True, nogil=True)
def axis_rotation(axis, angle, out):
    """out (3 x 3) = the rotation by angle (rad) about the unit axis."""
    x, y, z = axis[0], axis[1], axis[2]
    cosine, sine = np.cos(angle), np.sin(angle)
    versine = 1.0 - cosine
    out[0, 0], out[0, 1], out[0, 2] = cosine + versine * x * x, versine * x * y - sine * z, versine * x * z + sine * y
    out[1, 0], out[1, 1], out[1, 2] = versine * x * y + sine * z, cosine + versine * y * y, versine * y * z - sine * x
    out[2, 0], out[2, 1], out[2, 2] = versine * x * z - sine * y, versine * y * z + sine * x, cosine + versine * z * z


@njit(cache=True, nogil=True)
def rotate_into(pose, axis, angle, frame, rotation):
    """frame = pose @ (rotation by angle about the unit axis), rows 0..2; rotation: 3 x 3 work."""
    axis_rotation(axis, angle, rotation)
    for i in range(3):
        a, b, c = pose[i, 0], pose[i, 1], pose[i, 2]
        for j in range(3):
            frame[i, j] = a * rotation[0, j] + b * rotation[1, j] + c * rotation[2, j]
        frame[i, 3] = pose[i, 3]


@njit(cache=True, nogil=True)
def forward_frames(q, n, first_angle, last_angle, constants, axes, frames, pose, before_last, rotation):
    """Forward kinematics of configuration q[n] with its first joint at ``first_angle`` and
    its last at ``last_angle`` (unless that is NaN).

    Parameters
    ----------
    q : (N, n) float
        Configurations, rad.
    constants : (n + 1, 4, 4) float; axes : (n, 3) float
        The chain (see the module doc).
    frames : (n, 4, 4) float
        Out: the world frame of each joint after its motion.
    pose : (4, 4) float
        Out: world_T_tcp.
    before_last : (4, 4) float
        Out: the frame of the last joint before its motion.
    rotation : (3, 3) float
        Work.

    Rows 0..2 of each output are written."""
    dof = axes.shape[0]
    for i in range(3):
        for j in range(4):
            pose[i, j] = constants[0, i, j]
    for k in range(dof):
        angle = q[n, k]
        if k == 0:
            angle = first_angle
        elif k == dof - 1 and not np.isnan(last_angle):
            angle = last_angle
        if k == dof - 1:
            for i in range(3):
                for j in range(4):
                    before_last[i, j] = pose[i, j]
        rotate_into(pose, axes[k], angle, frames[k], rotation)
        place(frames[k], constants[k + 1], pose)


@njit(cache=True, nogil=True)
def turn_about(pose, rotation, origin):
    """pose = (rotation about the line through origin) @ pose, in place (rows 0..2)."""
    for j in range(4):
        a, b, c = pose[0, j], pose[1, j], pose[2, j]
        if j == 3:
            a, b, c = a - origin[0], b - origin[1], c - origin[2]
        for i in range(3):
            value = rotation[i, 0] * a + rotation[i, 1] * b + rotation[i, 2] * c
            pose[i, j] = value + origin[i] if j == 3 else value
