"""The forces of a human grasp: contact forces and muscle tensions that hold the object and
the hand in static equilibrium (León et al. §2.3), and the two measures that need them.

Unknowns: per contact the force on the object as a non-negative combination of its linearised
friction cone's unit edges (friction mu), and a torsional moment about its normal bounded by
the soft-finger model |tau_n| <= gamma f_n (León et al. §2.3.2: human fingertips conform, so a
contact also resists turning about its normal; gamma, m, a torsional friction length); and
the tensions F of the hand's muscles, 0 <= F <= F_max. Equations:

- the object: sum_i (f_i; (p_i - c) x f_i + tau_i n_i) + w = 0 (w: the external wrench on the
  object at its centre of mass c, e.g. its weight);
- the hand: R(q) F + s = sum_i J_i^T f_i + Jw_i^T tau_i n_i over the joints the muscles hold
  (MusculoskeletalHand.free_joints: thumb and fingers; the forearm and wrist are held by the
  arm), s the passive torque of a joint resting on a limit of its range (its ligaments and
  capsule), towards the inside of the range and at most ``stop_torque`` N m; zero for a
  joint inside its range. No cited figure for that torque is known here, so it is 0 by
  default: a joint at its limit gets nothing from it (STOP_TORQUE_SOURCE says so, and the
  measures' output carries it). The segments' own weight is left out (grams against the
  object's hundreds).

Q_C3 (León et al. eq. 9, min 1 / sum f_n over the forces that hold the load) takes the forces of
largest total normal force the muscles apply while they hold it (a linear program, HiGHS): the
formula read as written, and the reading the paper's Table 1 bears out (its Q_C3 at 464 g is
0.89-1.09 times that at 193 g; 1 / the least total normal force would scale as 1 / mass,
0.42 times). The least total normal force is kept beside it. Q_E1 (eq. 13) takes the tensions
of least sum (F_j / PCSA_j)^2 (a convex quadratic program, Clarabel), normalised as
Q_E1N = 1 - Q_E1 / (m S_max^2) with S_max the specific tension (the stress a muscle bears at
F_max, the same for all muscles as the seed assumes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.defaults import CONE_EDGES
from bimanual.errors import InvalidInputError

SKIN_FRICTION = 0.5            # skin on common objects; León et al. takes its value from its ref. [29]
TORSIONAL_LENGTH = 0.005       # m: gamma of |tau_n| <= gamma f_n for a fingertip pad (about its contact radius)
OBJECT_ROWS = 6                # the equations' first rows: the object's balance; then the hand's joints
LIMIT_TOLERANCE = 1e-3         # rad: a joint this near a limit of its range rests on it
STOP_TORQUE = 0.0              # N m: the largest passive torque at a joint's end of range (default: none)
STOP_TORQUE_SOURCE = ("none: no cited figure for the ligaments' torque at the end of a joint's range is known "
                      "here, so a joint at its limit takes no torque from it (stop_torque gives one, N m)")


def stop_torque_label(stop_torque: float) -> str:
    """What the output says of the passive stop torque."""
    return STOP_TORQUE_SOURCE if stop_torque == 0 else \
        f"given: at most {stop_torque:g} N m at each joint resting on a limit of its range"


@dataclass
class HumanContact:
    """A contact of a hand body on the object: its position (m) and inward unit normal (into
    the object), both in the hand model's world frame, and its gap (m: the signed distance of
    the two surfaces, < 0 penetrating)."""

    body: str
    position: np.ndarray
    normal: np.ndarray
    gap: float = 0.0


@dataclass
class GraspForces:
    """An equilibrium: contact forces on the object (contacts, 3) N, torsional moments
    (contacts,) N m, normal forces (contacts,) N, muscle tensions (muscles,) N and the torques
    of the joints resting on a limit (free joints,) N m."""

    forces: np.ndarray
    torsion: np.ndarray
    normal_forces: np.ndarray
    tensions: np.ndarray
    stop_torques: np.ndarray

    @property
    def total_normal_force(self) -> float:
        return float(self.normal_forces.sum())


class GraspEquations:
    """The linear equations and bounds of a grasp's equilibrium; variables
    x = (edge weights (k m), torsion plus and minus (2 k), joint-stop torques (stops),
    tensions (muscles))."""

    def __init__(self, hand, q: np.ndarray, contacts: list[HumanContact], center_of_mass, external_wrench,
                 friction: float = SKIN_FRICTION, torsional_length: float = TORSIONAL_LENGTH, edges: int = CONE_EDGES,
                 stop_torque: float = STOP_TORQUE):
        from bimanual.grasp.cones import linearized_cone_edges

        if not contacts:
            raise InvalidInputError("a grasp needs at least one contact")
        if not (np.isfinite(friction) and friction >= 0 and np.isfinite(torsional_length) and torsional_length >= 0):
            raise InvalidInputError("friction and the torsional friction length must be finite and >= 0")
        if not (np.isfinite(stop_torque) and stop_torque >= 0):
            raise InvalidInputError("the passive torque at a joint's end of range must be a finite number >= 0 (N m)")
        positions = np.array([c.position for c in contacts], dtype=float)
        normals = np.array([c.normal for c in contacts], dtype=float)
        lengths = np.linalg.norm(normals, axis=1)
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(normals)) and np.all(lengths > 1e-9)):
            raise InvalidInputError("contact positions and normals must be finite, the normals non-zero")
        normals /= lengths[:, None]
        wrench = np.asarray(external_wrench, dtype=float)
        centre = np.asarray(center_of_mass, dtype=float)
        if wrench.shape != (6,) or not np.all(np.isfinite(wrench)) or centre.shape != (3,):
            raise InvalidInputError("the external wrench is 6 finite numbers (N, N m), the centre of mass 3 (m)")
        self.hand, self.contacts, self.normals = hand, contacts, normals
        k, m, muscles = len(contacts), edges, len(hand.f_max)
        self.k, self.m, self.muscles = k, m, muscles
        self.edges = linearized_cone_edges(normals, np.full(k, friction), edges)            # (k, m, 3)
        self.cos_edge = np.einsum("kmj,kj->km", self.edges, normals)                        # normal share of each edge
        free = hand.free_joints
        moment_arms = hand.moment_arms(q)[free]                                              # (joints, muscles)
        # a joint at a limit of its range is held there by its ligaments: a passive torque
        # towards the inside of the range, up to stop_torque (none by default)
        limits = hand.joint_limits[free]
        angles = np.asarray(q, dtype=float)[free]
        self.stop_rows = [] if stop_torque == 0 else \
            [(j, 1.0) for j in np.flatnonzero(angles <= limits[:, 0] + LIMIT_TOLERANCE)] + \
            [(j, -1.0) for j in np.flatnonzero(angles >= limits[:, 1] - LIMIT_TOLERANCE)]
        # the columns: edge weights, then torsion (plus, minus) per contact, stops, tensions
        self.torsion_start = k * m
        self.stop_start = self.torsion_start + 2 * k
        self.muscle_start = self.stop_start + len(self.stop_rows)
        size = self.muscle_start + muscles
        object_rows = np.zeros((6, size))
        hand_rows = np.zeros((len(free), size))
        for i, contact in enumerate(contacts):
            linear, angular = hand.point_jacobian(q, contact.body, positions[i])
            columns = slice(i * m, (i + 1) * m)
            object_rows[:3, columns] = self.edges[i].T
            object_rows[3:, columns] = np.cross(positions[i] - centre, self.edges[i]).T
            hand_rows[:, columns] = -(linear[:, free].T @ self.edges[i].T)
            for sign, column in ((1.0, self.torsion_start + 2 * i), (-1.0, self.torsion_start + 2 * i + 1)):
                object_rows[3:, column] = sign * normals[i]
                hand_rows[:, column] = -sign * (angular[:, free].T @ normals[i])
        for column, (row, sign) in enumerate(self.stop_rows):
            hand_rows[row, self.stop_start + column] = sign
        hand_rows[:, self.muscle_start:] = moment_arms
        self.equality = np.vstack([object_rows, hand_rows])
        self.target = np.concatenate([-wrench, np.zeros(len(free))])
        # soft finger: tau+ + tau- - gamma f_n <= 0
        self.torsion_rows = np.zeros((k, size))
        for i in range(k):
            self.torsion_rows[i, i * m:(i + 1) * m] = -torsional_length * self.cos_edge[i]
            self.torsion_rows[i, self.torsion_start + 2 * i:self.torsion_start + 2 * i + 2] = 1.0
        self.upper = np.concatenate([np.full(self.stop_start, np.inf), np.full(len(self.stop_rows), stop_torque),
                                     hand.f_max])
        self.normal_cost = np.concatenate([self.cos_edge.reshape(-1), np.zeros(size - k * m)])

    def forces(self, x: np.ndarray) -> GraspForces:
        weights = x[:self.torsion_start].reshape(self.k, self.m)
        forces = np.einsum("km,kmj->kj", weights, self.edges)
        torsion = x[self.torsion_start:self.stop_start:2] - x[self.torsion_start + 1:self.stop_start:2]
        stops = np.zeros(len(self.hand.free_joints))
        for column, (row, sign) in enumerate(self.stop_rows):
            stops[row] += sign * x[self.stop_start + column]
        return GraspForces(forces, torsion, np.einsum("km,km->k", weights, self.cos_edge),
                           x[self.muscle_start:].copy(), stops)

    def residual(self, x: np.ndarray) -> float:
        """Largest violation of the equilibrium, relative to the largest term of its rows."""
        terms = np.abs(self.equality) * np.abs(x)
        scale = max(float(terms.max()), float(np.abs(self.target).max()), 1e-12)
        return float(np.abs(self.equality @ x - self.target).max() / scale)


def least_normal_forces(equations: GraspEquations) -> GraspForces | None:
    """The equilibrium of least total normal force, or None when the muscles cannot hold the
    object there."""
    return _normal_force_extreme(equations, 1.0)


def largest_normal_forces(equations: GraspEquations) -> GraspForces | None:
    """The equilibrium of largest total normal force (Q_C3's, León et al. eq. 9): the hardest
    the muscles press while they hold the object; None when they cannot hold it, or when
    nothing bounds the press (contacts no muscle loads, such as two palm bodies, pushing
    against each other)."""
    return _normal_force_extreme(equations, -1.0)


def _normal_force_extreme(equations: GraspEquations, sense: float) -> GraspForces | None:
    from scipy.optimize import linprog

    result = linprog(sense * equations.normal_cost, A_ub=equations.torsion_rows, b_ub=np.zeros(equations.k),
                     A_eq=equations.equality, b_eq=equations.target,
                     bounds=list(zip(np.zeros(len(equations.upper)), equations.upper)), method="highs")
    return equations.forces(result.x) if result.status == 0 else None


def least_fatigue(equations: GraspEquations) -> tuple[GraspForces, np.ndarray] | None:
    """The equilibrium of least sum (F_j / PCSA_j)^2 (León et al. eq. 13), a convex QP solved by
    Clarabel (an interior-point solver: the contact forces have no cost, a wide null space that
    first-order solvers such as OSQP crawl through), or None when the muscles cannot hold the
    object; also the solution vector x."""
    import clarabel
    from scipy import sparse

    size = equations.equality.shape[1]
    muscles = slice(equations.muscle_start, size)
    # stresses in MPa: the objective's entries near 1 for the solver
    weights = np.zeros(size)
    weights[muscles] = 1.0 / (equations.hand.pcsa * 1e6) ** 2
    bounded = np.flatnonzero(np.isfinite(equations.upper))
    rows = sparse.vstack([sparse.csc_matrix(equations.equality), sparse.csc_matrix(equations.torsion_rows),
                          -sparse.identity(size), sparse.identity(size).tocsr()[bounded]]).tocsc()
    bounds = np.concatenate([equations.target, np.zeros(equations.k + size), equations.upper[bounded]])
    cones = [clarabel.ZeroConeT(len(equations.target)), clarabel.NonnegativeConeT(equations.k + size + len(bounded))]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solution = clarabel.DefaultSolver(sparse.diags(2.0 * weights).tocsc(), np.zeros(size), rows, bounds, cones,
                                      settings).solve()
    if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
        return None
    x = np.clip(np.asarray(solution.x), 0.0, equations.upper)
    return equations.forces(x), x


def realizable_normal_force(equations, contact_index: int) -> float:
    """N: the largest normal force of one contact of ``equations`` that the muscles produce
    alone (no object balance, the hand's rows only); inf when nothing bounds it (the push
    loads no joint the muscles hold, as a palm contact's), 0 when the muscles cannot press it
    at all."""
    from scipy.optimize import linprog

    k, m = equations.k, equations.m
    cost = np.zeros(equations.equality.shape[1])
    cost[contact_index * m:(contact_index + 1) * m] = -equations.cos_edge[contact_index]
    keep = np.ones(len(cost), dtype=bool)                        # the other contacts push nothing
    for other in range(k):
        if other != contact_index:
            keep[other * m:(other + 1) * m] = False
            keep[equations.torsion_start + 2 * other:equations.torsion_start + 2 * other + 2] = False
    bounds = [(0.0, u if keep[j] else 0.0) for j, u in enumerate(equations.upper)]
    hand_rows = equations.equality[OBJECT_ROWS:]
    result = linprog(cost, A_ub=equations.torsion_rows, b_ub=np.zeros(k), A_eq=hand_rows,
                     b_eq=np.zeros(len(hand_rows)), bounds=bounds, method="highs")
    if result.status == 3:
        return float("inf")
    return max(0.0, -float(result.fun)) if result.status == 0 else 0.0


def fatigue_index(tensions: np.ndarray, pcsa: np.ndarray) -> float:
    """Q_E1 = sum (F_j / PCSA_j)^2, (N/m^2)^2 (eq. 13)."""
    return float(np.sum((np.asarray(tensions) / np.asarray(pcsa)) ** 2))


def normalised_fatigue(q_e1: float, muscles: int, maximum_stress: float) -> float:
    """Q_E1N = 1 - Q_E1 / (m S_max^2)."""
    return 1.0 - q_e1 / (muscles * maximum_stress**2)
