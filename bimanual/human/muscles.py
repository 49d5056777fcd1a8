"""The musculoskeletal right hand of MyoSuite (MyoHand, from the ``myo-sim`` package's own
model files: no download), through MuJoCo: 23 joints (forearm, wrist, thumb, four fingers),
39 muscle-tendon units, bodies for contacts.

- ``f_max`` (N): each muscle's maximum isometric force, as the model gives it (the actuator's
  force parameter; Holzbaur et al. 2005's MoBL model and the 2nd-Hand model).
- ``pcsa`` (m^2): the physiological cross-sectional area, F_max / specific tension. The model
  gives no PCSA; the specific tension is SPECIFIC_TENSION unless the user gives another.
- ``moment_arms(q)`` (nv, muscles) m: the joint torque per newton of muscle tension at the
  posture q, R = -dL/dq (L the muscle-tendon length; a shortening muscle turns the joint the
  way its moment arm is positive). Joint torques of tensions F are R @ F.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from functools import cached_property

import numpy as np

from bimanual.defaults import SPECIFIC_TENSION
from bimanual.errors import InvalidInputError

MODEL_NAME = "myohand_r"
# the joints the hand's equilibrium is taken over: thumb and fingers; the forearm and wrist are
# held by the arm (their torques are not asked of the hand's muscles)
HELD_JOINTS = ("pro_sup_r", "deviation_r", "flexion_r")
FINGERTIPS = {"thumb": "distal_thumb_r", "index": "distph2_r", "middle": "distph3_r", "ring": "distph4_r",
              "little": "distph5_r"}


@contextmanager
def _mujoco_warnings_kept():
    """MuJoCo's warnings collected here instead of printed and appended to MUJOCO_LOG.TXT in
    the working folder (myo-sim's model attaches a spec with an empty prefix, which warns)."""
    import mujoco

    previous = mujoco.get_mju_user_warning()
    kept: list[str] = []
    mujoco.set_mju_user_warning(kept.append)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # the same note, raised again as a Python warning
            yield kept
    finally:
        mujoco.set_mju_user_warning(previous)


class MusculoskeletalHand:
    """MyoHand's model and data (MuJoCo), its muscles and joints."""

    def __init__(self, specific_tension: float = SPECIFIC_TENSION, object_mesh=None):
        try:
            import mujoco
            import myo_sim
        except ImportError:
            raise InvalidInputError("the human hand needs MyoSuite's models: pip install myo-sim") from None
        if not (np.isfinite(specific_tension) and specific_tension > 0):
            raise InvalidInputError("the specific tension must be a positive number of N/m^2")
        with _mujoco_warnings_kept():
            spec = myo_sim.load_spec(MODEL_NAME)
            if object_mesh is not None:              # a mocap body: moved by place_object, touched by the hand
                spec.add_mesh(name="object_mesh", uservert=np.asarray(object_mesh.vertices, np.float32).ravel(),
                              userface=np.asarray(object_mesh.faces, np.int32).ravel())
                spec.worldbody.add_body(name="object", mocap=True).add_geom(
                    type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object_mesh", contype=0, conaffinity=1)
            self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._posture = None                         # the q the data was last computed at
        self.specific_tension = float(specific_tension)
        model = self.model
        self.joint_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
        self.muscle_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(model.nu)]
        if model.nq != model.nv or model.nq != len(self.joint_names):
            raise InvalidInputError(f"{MODEL_NAME}: expected one hinge per joint")

    @cached_property
    def f_max(self) -> np.ndarray:
        """(muscles,) N."""
        forces = np.asarray(self.model.actuator_gainprm[:, 2], dtype=float).copy()
        if np.any(forces <= 0):
            raise InvalidInputError(f"{MODEL_NAME}: a muscle without a maximum isometric force")
        return forces

    @property
    def pcsa(self) -> np.ndarray:
        """(muscles,) m^2: F_max / specific tension."""
        return self.f_max / self.specific_tension

    @property
    def joint_limits(self) -> np.ndarray:
        """(joints, 2) rad."""
        return np.asarray(self.model.jnt_range, dtype=float).copy()

    @property
    def free_joints(self) -> np.ndarray:
        """Indices of the joints the hand's own muscles must hold (all but HELD_JOINTS)."""
        return np.array([k for k, name in enumerate(self.joint_names) if name not in HELD_JOINTS])

    def posture(self, joints: dict[str, float] | None = None) -> np.ndarray:
        """q (joints,) rad: the given joints {name: rad}, the others 0; unknown names refused."""
        joints = joints or {}
        unknown = sorted(set(joints) - set(self.joint_names))
        if unknown:
            raise InvalidInputError(f"MyoHand has no joints {unknown} (its joints: {', '.join(self.joint_names)})")
        q = np.zeros(self.model.nq)
        for name, value in joints.items():
            q[self.joint_names.index(name)] = float(value)
        return q

    def joint_indices(self, names) -> list[int]:
        """The indices of joints by name."""
        return [self.joint_names.index(name) for name in names]

    def set_posture(self, q: np.ndarray) -> None:
        """Compute the model at q (positions, tendons, contacts), unless it is there already."""
        import mujoco

        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,) or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"a MyoHand posture is {self.model.nq} finite joint angles")
        if self._posture is not None and np.array_equal(q, self._posture):
            return
        self.data.qpos[:] = q
        mujoco.mj_fwdPosition(self.model, self.data)
        self._posture = q.copy()

    # -- the body tree ---------------------------------------------------------------------
    def _chain(self, body: str) -> list[int]:
        """Body ids from ``body`` up to the world (excluded)."""
        index, chain = self._body(body), []
        while index > 0:
            chain.append(index)
            index = int(self.model.body_parentid[index])
        return chain

    def depth(self, body: str) -> int:
        """How many bodies lie between ``body`` and the world (more: more distal)."""
        return len(self._chain(body))

    def carrying_joints(self, body: str) -> set[int]:
        """The joints between the world and ``body`` (those that move it)."""
        chain = set(self._chain(body))
        return {j for j in range(self.model.njnt) if int(self.model.jnt_bodyid[j]) in chain}

    def bodies_below(self, roots: set[str]) -> set[str]:
        """The bodies ``roots`` and every body below them, by name."""
        import mujoco

        ids = {self._body(name) for name in roots}
        names = (mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, self.model.nbody))
        return {name for name in names if name and ids & set(self._chain(name))}

    def bodies_moved_by(self, joints: list[int]) -> set[str]:
        """The bodies the joints (indices) move: theirs and every body below them."""
        import mujoco

        body_of = (int(self.model.jnt_bodyid[j]) for j in joints)
        return self.bodies_below({mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in body_of})

    def place_object(self, world_T_object: np.ndarray) -> None:
        """Put the object (given at construction) at world_T_object (4, 4)."""
        from scipy.spatial.transform import Rotation

        if self.model.nmocap != 1:
            raise InvalidInputError("this hand was loaded without an object")
        x, y, z, w = Rotation.from_matrix(np.asarray(world_T_object)[:3, :3]).as_quat()
        self.data.mocap_pos[0] = np.asarray(world_T_object)[:3, 3]
        self.data.mocap_quat[0] = (w, x, y, z)
        self._posture = None                          # the contacts change with the object

    def object_contacts(self, q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
        """The hand's contacts with the object at q: (hand body, position (m, world), inward
        normal (into the object), signed distance (m, < 0 penetrating)), by MuJoCo's collision
        of the hand's contact geoms with the object mesh (its convex hull)."""
        import mujoco

        self.set_posture(q)
        model, data = self.model, self.data
        object_body = model.nbody - 1
        found = []
        for contact in data.contact[:data.ncon]:
            first, second = model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2]
            if object_body not in (first, second) or first == second:
                continue
            normal = np.array(contact.frame[:3])                 # from geom1 towards geom2
            hand_body, inward = (first, normal) if second == object_body else (second, -normal)
            found.append((mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, hand_body), np.array(contact.pos),
                          inward, float(contact.dist)))
        return found

    def muscle_lengths(self, q: np.ndarray) -> np.ndarray:
        """(muscles,) m: the muscle-tendon lengths at q."""
        self.set_posture(q)
        return np.asarray(self.data.actuator_length, dtype=float).copy()

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """R (joints, muscles) m at q: joint torques (N m) = R @ tensions (N)."""
        import mujoco

        self.set_posture(q)
        moment = np.zeros((self.model.nu, self.model.nv))
        mujoco.mju_sparse2dense(moment, self.data.actuator_moment, self.data.moment_rownnz,
                                self.data.moment_rowadr, self.data.moment_colind)
        return -moment.T

    def body_pose(self, q: np.ndarray, body: str) -> np.ndarray:
        """world_T_body (4, 4) at q (the model's world frame, m)."""
        self.set_posture(q)
        index = self._body(body)
        pose = np.eye(4)
        pose[:3, :3] = np.asarray(self.data.xmat[index]).reshape(3, 3)
        pose[:3, 3] = self.data.xpos[index]
        return pose

    def body_centre(self, q: np.ndarray, body: str) -> np.ndarray:
        """The body's centre of mass (3,) at q (world frame, m): a point of the phalanx itself,
        which its own joint moves (the body's origin sits on that joint)."""
        self.set_posture(q)
        return np.asarray(self.data.xipos[self._body(body)], dtype=float).copy()

    def tip_point(self, q: np.ndarray, digit: str, samples: int = 400) -> np.ndarray:
        """The tip of a digit (3,) at q (world frame, m): the point of its distal phalanx's
        contact geoms (the pads) farthest from the phalanx's joint (the body's origin), on
        the geoms' surfaces (sampled: ``samples`` directions per geom)."""
        import mujoco

        self.set_posture(q)
        body = self._body(FINGERTIPS[digit])
        origin = np.asarray(self.data.xpos[body])
        directions = np.random.default_rng(0).normal(size=(samples, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        best, farthest = origin, -1.0
        for geom in np.flatnonzero((self.model.geom_bodyid == body) & (self.model.geom_contype > 0)):
            centre, axes = np.asarray(self.data.geom_xpos[geom]), np.asarray(self.data.geom_xmat[geom]).reshape(3, 3)
            size = np.asarray(self.model.geom_size[geom])
            kind = self.model.geom_type[geom]
            if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
                local = directions * size
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:          # radius size[0], half-length size[1] along z
                local = directions * size[0] + np.sign(directions[:, 2:3]) * np.array([0.0, 0.0, size[1]])
            else:
                local = directions * np.max(size)
            points = centre + local @ axes.T
            distances = np.linalg.norm(points - origin, axis=1)
            if distances.max() > farthest:
                best, farthest = points[np.argmax(distances)], float(distances.max())
        return np.asarray(best, dtype=float).copy()

    def point_jacobian(self, q: np.ndarray, body: str, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(3, joints) each: the linear velocity of a point fixed to ``body`` (world
        coordinates at q, m) and the body's angular velocity, per joint velocity."""
        import mujoco

        self.set_posture(q)
        linear, angular = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        mujoco.mj_jac(self.model, self.data, linear, angular, np.asarray(point, dtype=float), self._body(body))
        return linear, angular

    def _body(self, name: str) -> int:
        import mujoco

        index = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if index < 0:
            raise InvalidInputError(f"MyoHand has no body {name!r}")
        return index
