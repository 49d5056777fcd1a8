"""The forces of a human grasp: contact forces and muscle tensions that hold the object and
the hand in static equilibrium (seed 000 §2.3), and the two measures that need them.

Unknowns: per contact the force on the object as a non-negative combination of its linearised
friction cone's unit edges (friction mu), and a torsional moment about its normal bounded by
the soft-finger model |tau_n| <= gamma f_n (seed 000 §2.3.2: human fingertips conform, so a
contact also resists turning about its normal; gamma, m, a torsional friction length); and
the tensions F of the hand's muscles, 0 <= F <= F_max. Equations:

- the object: sum_i (f_i; (p_i - c) x f_i + tau_i n_i) + w = 0 (w: the external wrench on the
  object at its centre of mass c, e.g. its weight);
- the hand: R(q) F + s = sum_i J_i^T f_i + Jw_i^T tau_i n_i over the joints the muscles hold
  (MusculoskeletalHand.free_joints: thumb and fingers; the forearm and wrist are held by the
  arm), s the passive torque of a joint resting on a limit of its range (its ligaments: any
  size, towards the inside of the range; zero for a joint inside its range). The segments'
  own weight is left out (grams against the object's hundreds).

Q_C3 (seed 000 eq. 9) takes the forces of least total normal force (a linear program, HiGHS);
Q_E1 (eq. 13) the tensions of least sum (F_j / PCSA_j)^2 (a convex quadratic program, Clarabel),
normalised as Q_E1N = 1 - Q_E1 / (m S_max^2) with S_max the specific tension (the stress a
muscle bears at F_max, the same for all muscles as the seed assumes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError

CONE_EDGES = 8
SKIN_FRICTION = 0.5            # skin on common objects; seed 000 takes its value from its ref. [29]
TORSIONAL_LENGTH = 0.005       # m: gamma of |tau_n| <= gamma f_n for a fingertip pad (about its contact radius)
LIMIT_TOLERANCE = 1e-3         # rad: a joint this near a limit of its range rests on it


@dataclass
class HumanContact:
    """A contact of a hand body on the object: its position (m) and inward unit normal (into
    the object), both in the hand model's world frame."""

    body: str
    position: np.ndarray
    normal: np.ndarray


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
                 friction: float = SKIN_FRICTION, torsional_length: float = TORSIONAL_LENGTH, edges: int = CONE_EDGES):
        from bimanual.grasp.cones import linearized_cone_edges

        if not contacts:
            raise InvalidInputError("a grasp needs at least one contact")
        if not (np.isfinite(friction) and friction >= 0 and np.isfinite(torsional_length) and torsional_length >= 0):
            raise InvalidInputError("friction and the torsional friction length must be finite and >= 0")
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
        # towards the inside of the range, as large as needed
        limits = hand.joint_limits[free]
        angles = np.asarray(q, dtype=float)[free]
        at_lower = np.flatnonzero(angles <= limits[:, 0] + LIMIT_TOLERANCE)
        at_upper = np.flatnonzero(angles >= limits[:, 1] - LIMIT_TOLERANCE)
        self.stops = len(at_lower) + len(at_upper)
        size = k * m + 2 * k + self.stops + muscles
        object_rows = np.zeros((6, size))
        hand_rows = np.zeros((len(free), size))
        for i, contact in enumerate(contacts):
            linear, angular = hand.point_jacobian(q, contact.body, positions[i])
            columns = slice(i * m, (i + 1) * m)
            object_rows[:3, columns] = self.edges[i].T
            object_rows[3:, columns] = np.cross(positions[i] - centre, self.edges[i]).T
            hand_rows[:, columns] = -(linear[:, free].T @ self.edges[i].T)
            for sign, column in ((1.0, k * m + 2 * i), (-1.0, k * m + 2 * i + 1)):
                object_rows[3:, column] = sign * normals[i]
                hand_rows[:, column] = -sign * (angular[:, free].T @ normals[i])
        self.stop_rows = [(j, 1.0) for j in at_lower] + [(j, -1.0) for j in at_upper]
        for column, (row, sign) in enumerate(self.stop_rows):
            hand_rows[row, k * m + 2 * k + column] = sign
        hand_rows[:, size - muscles:] = moment_arms
        self.equality = np.vstack([object_rows, hand_rows])
        self.target = np.concatenate([-wrench, np.zeros(len(free))])
        # soft finger: tau+ + tau- - gamma f_n <= 0
        self.torsion_rows = np.zeros((k, size))
        for i in range(k):
            self.torsion_rows[i, i * m:(i + 1) * m] = -torsional_length * self.cos_edge[i]
            self.torsion_rows[i, k * m + 2 * i:k * m + 2 * i + 2] = 1.0
        self.upper = np.concatenate([np.full(k * m + 2 * k + self.stops, np.inf), hand.f_max])
        self.normal_cost = np.concatenate([self.cos_edge.reshape(-1), np.zeros(2 * k + self.stops + muscles)])

    def forces(self, x: np.ndarray) -> GraspForces:
        k, m = self.k, self.m
        weights = x[:k * m].reshape(k, m)
        forces = np.einsum("km,kmj->kj", weights, self.edges)
        torsion = x[k * m:k * m + 2 * k:2] - x[k * m + 1:k * m + 2 * k:2]
        stops = np.zeros(len(self.hand.free_joints))
        for column, (row, sign) in enumerate(self.stop_rows):
            stops[row] += sign * x[k * m + 2 * k + column]
        return GraspForces(forces, torsion, np.einsum("km,km->k", weights, self.cos_edge), x[-self.muscles:].copy(),
                           stops)

    def residual(self, x: np.ndarray) -> float:
        """Largest violation of the equilibrium, relative to the largest term of its rows."""
        terms = np.abs(self.equality) * np.abs(x)
        scale = max(float(terms.max()), float(np.abs(self.target).max()), 1e-12)
        return float(np.abs(self.equality @ x - self.target).max() / scale)


def least_normal_forces(equations: GraspEquations) -> GraspForces | None:
    """The equilibrium of least total normal force (seed 000 eq. 9), or None when the muscles
    cannot hold the object there."""
    from scipy.optimize import linprog

    result = linprog(equations.normal_cost, A_ub=equations.torsion_rows, b_ub=np.zeros(equations.k),
                     A_eq=equations.equality, b_eq=equations.target,
                     bounds=list(zip(np.zeros(len(equations.upper)), equations.upper)), method="highs")
    return equations.forces(result.x) if result.status == 0 else None


def least_fatigue(equations: GraspEquations) -> tuple[GraspForces, np.ndarray] | None:
    """The equilibrium of least sum (F_j / PCSA_j)^2 (seed 000 eq. 13), a convex QP solved by
    Clarabel (an interior-point solver: the contact forces have no cost, a wide null space that
    first-order solvers such as OSQP crawl through), or None when the muscles cannot hold the
    object; also the solution vector x."""
    import clarabel
    from scipy import sparse

    size = equations.equality.shape[1]
    muscles = slice(size - equations.muscles, size)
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


def fatigue_index(tensions: np.ndarray, pcsa: np.ndarray) -> float:
    """Q_E1 = sum (F_j / PCSA_j)^2, (N/m^2)^2 (eq. 13)."""
    return float(np.sum((np.asarray(tensions) / np.asarray(pcsa)) ** 2))


def normalised_fatigue(q_e1: float, muscles: int, maximum_stress: float) -> float:
    """Q_E1N = 1 - Q_E1 / (m S_max^2)."""
    return 1.0 - q_e1 / (muscles * maximum_stress**2)
