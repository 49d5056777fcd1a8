"""The transfer qualities of a grasp (the transfer-quality paper, sections 3 and 4): how much of the object, and
how good a grasp on it, the first hand leaves to a second one.

For a grasp g of the first hand, P_p are the points of the object cloud P_g outside the hand's
minimum box (:mod:`bimanual.transfer.clouds`), and

    TQ_MQ = Q_p / Q_g     TQ_GQ = Q_p / Q_i     TQ_SA = S_p / S_g     TQ_NP = m / n      (eqs. 2-5)

Q is eq. 1, the radius of the largest ball about the origin in a wrench space, computed by the
project's epsilon (:func:`bimanual.grasp.epsilon.epsilon_incremental`) on the Object Wrench
Space of eqs. 6-7 (:func:`bimanual.grasp.ows.object_wrench_space`) of P_g (Q_g) and of P_p
(Q_p). The transfer-quality paper (after Simox, whose quality it uses) lets each point push with a unit force
anywhere in its friction cone, so its OWS is that of all the points as contacts, GWS_S with
unit forces; Q_i, the grasp's own quality, is the same construction on the grasp's contacts
(unit force magnitudes, the object's friction, the same cone edges and torque scale rho), so
the three share one scale and Q_i <= Q_g. A grasp with Q_i = 0 (no force closure with
linearised cones) has TQ_GQ = infinity (None in JSON).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.defaults import CONE_EDGES
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.epsilon import epsilon_incremental
from bimanual.grasp.ows import object_wrenches
from bimanual.grasp.wrench_space import GraspWrenchSpace, PointSet
from bimanual.transfer.clouds import Box, area_outside, hand_box, object_cloud

MEASURES = ("TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP")


def unit_contacts(target, contacts: list[dict]) -> ContactSet:
    """A stored grasp's contacts ([{position, normal}], object frame) on the OWS's scale: unit
    force magnitudes, the object's friction, torques about its centre of mass over its radius."""
    return ContactSet.create([c["position"] for c in contacts], [c["normal"] for c in contacts], target.friction,
                             center_of_mass=target.center_of_mass, torque_scale=target.radius, limit_kind="magnitude")


def unit_grasp_quality(target, contacts: list[dict], edges: int = CONE_EDGES) -> float:
    """Q (eq. 1) of a stored grasp's contacts in GWS_S on the OWS's scale (:func:`unit_contacts`)."""
    return epsilon_incremental(GraspWrenchSpace(unit_contacts(target, contacts), "S", edges)).value


@dataclass(frozen=True)
class TransferQuality:
    """The four measures of one grasp and what they are made of (Q in N per unit force, the
    OWS's scale; areas m^2)."""

    tq_mq: float
    tq_gq: float
    tq_sa: float
    tq_np: float
    q_p: float
    q_g: float
    q_i: float
    box: Box

    def as_dict(self) -> dict:
        return {"TQ_MQ": self.tq_mq, "TQ_GQ": None if not np.isfinite(self.tq_gq) else self.tq_gq,
                "TQ_SA": self.tq_sa, "TQ_NP": self.tq_np, "Q_p": self.q_p, "Q_g": self.q_g, "Q_i": self.q_i}


class TransferScene:
    """What every grasp of one object shares: P_g with its normals, the OWS's primitive
    wrenches per point, Q_g and S_g (computed once)."""

    def __init__(self, target, points: int = 5000, seed: int = 0, edges: int = CONE_EDGES):
        self.target, self.edges, self.seed = target, edges, seed
        self.points, self.normals = object_cloud(target.mesh, points, seed)
        self.wrenches = object_wrenches(self.points, self.normals, target.center_of_mass, target.radius,
                                        friction=target.friction, edges=edges)          # (n, edges, 6)
        whole = epsilon_incremental(PointSet(self.wrenches.reshape(-1, 6), include_origin=True))
        self.q_g = whole.value
        # the hull's vertices that came from the points (not the origin), by their point: a grasp's
        # P_p keeps those outside its box, and Q_p's hull starts from them
        row_of = {row.tobytes(): k // edges for k, row in enumerate(self.wrenches.reshape(-1, 6))}
        known = [(row_of[v.tobytes()], v) for v in whole.vertices if v.tobytes() in row_of]
        self.hull_points = np.array([k for k, _ in known], dtype=np.int64)
        self.hull_wrenches = np.array([v for _, v in known]).reshape(-1, 6)
        self.area = float(target.mesh.area)

    def q_of(self, mask: np.ndarray) -> float:
        """Q (eq. 1) of the OWS of the points ``mask`` selects (its hull started from the
        whole OWS's hull vertices among them)."""
        if not mask.any():
            return 0.0
        if self.q_g > 0 and mask[self.hull_points].all():
            # the whole OWS's final inner hull survives: its weakest facet, offset Q_g, bounds
            # Q_p from below, and Q_p <= Q_g since P_p is part of P_g, so Q_p = Q_g
            return self.q_g
        return epsilon_incremental(PointSet(self.wrenches[mask].reshape(-1, 6), include_origin=True),
                                   start=self.hull_wrenches[mask[self.hull_points]]).value

    def grasp_quality(self, contacts: list[dict]) -> float:
        """Q_i of a grasp's contacts (see :func:`unit_grasp_quality`)."""
        return unit_grasp_quality(self.target, contacts, self.edges)

    def quality(self, hand, grasp) -> TransferQuality:
        """The four TQ of a stored grasp (a row of the database) of the HandModel ``hand``."""
        box = hand_box(hand, grasp)
        free = ~box.contains(self.points)
        q_p, q_i = min(self.q_of(free), self.q_g), self.grasp_quality(grasp.contacts)   # P_p is part of P_g
        return TransferQuality(q_p / self.q_g if self.q_g > 0 else 0.0, q_p / q_i if q_i > 0 else np.inf,
                               area_outside(self.target.mesh, box) / self.area, float(free.mean()), q_p, self.q_g,
                               q_i, box)
