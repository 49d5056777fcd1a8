"""The musculoskeletal hand (MyoSuite's MyoHand through MuJoCo) and the forces of a human
grasp: moment arms against finite differences of the muscle-tendon lengths, the fatigue
index's quadratic program against a second solver, the equilibrium's residual."""

import sys

import numpy as np
import pytest

from bimanual.errors import InvalidInputError
from bimanual.human.equilibrium import TORSIONAL_LENGTH

# a thumb-index pinch posture (rad) at which the muscles can hold a small object between the pads
PINCH = {"cmc_flexion_r": -0.524, "cmc_abduction_r": 0.251, "mp_flexion_r": 0.636, "ip_flexion_r": -0.058,
         "mcp2_flexion_r": 1.54, "mcp2_abduction_r": 0.039, "pm2_flexion_r": 1.545, "md2_flexion_r": 1.315}
PADS = (("distal_thumb_r", "distal_thumb_coll_2_r"), ("distph2_r", "distph2_coll_2_r"))


@pytest.fixture(scope="module")
def hand():
    from bimanual.human.muscles import MusculoskeletalHand

    return MusculoskeletalHand()


def pinch(hand, mass: float, joints: dict = PINCH, torsional_length: float = TORSIONAL_LENGTH):
    """The equations of the pinch (the posture ``joints``) holding ``mass`` kg between the two
    finger pads, their normals along the line between them."""
    import mujoco

    from bimanual.human.equilibrium import GraspEquations, HumanContact

    q = hand.posture(joints)
    hand.set_posture(q)
    pads = [hand.data.geom_xpos[mujoco.mj_name2id(hand.model, mujoco.mjtObj.mjOBJ_GEOM, g)].copy() for _, g in PADS]
    towards_index = (pads[1] - pads[0]) / np.linalg.norm(pads[1] - pads[0])
    contacts = [HumanContact(PADS[0][0], pads[0], towards_index), HumanContact(PADS[1][0], pads[1], -towards_index)]
    return GraspEquations(hand, q, contacts, (pads[0] + pads[1]) / 2, [0, 0, -9.81 * mass, 0, 0, 0],
                          torsional_length=torsional_length)


def test_the_hand_has_its_muscles_and_joints(hand):
    assert len(hand.joint_names) == 23 and len(hand.muscle_names) == 39
    assert np.all(hand.f_max > 0) and np.allclose(hand.pcsa * hand.specific_tension, hand.f_max)
    with pytest.raises(InvalidInputError, match="no joints"):
        hand.posture({"elbow": 0.3})


def test_moment_arms_are_finite_differences_of_the_tendon_lengths(hand):
    q = hand.posture(PINCH)
    moment_arms = hand.moment_arms(q)
    step = 1e-6
    for j in range(len(q)):
        dq = np.zeros_like(q)
        dq[j] = step
        shortening = -(hand.muscle_lengths(q + dq) - hand.muscle_lengths(q - dq)) / (2 * step)
        np.testing.assert_allclose(moment_arms[j], shortening, atol=1e-7)
    assert np.abs(moment_arms).max() > 0.005                     # some muscle has a centimetre-scale arm


def test_the_muscle_forces_balance_the_joint_torques_the_contacts_need(hand):
    from bimanual.human.equilibrium import least_fatigue

    equations = pinch(hand, 0.1)
    forces, x = least_fatigue(equations)
    assert equations.residual(x) <= 1e-6
    assert np.all(forces.tensions >= 0) and np.all(forces.tensions <= hand.f_max + 1e-9)
    # the hand's joints: R F = J^T f + Jw^T tau n, recomputed here from the hand model
    q = hand.posture(PINCH)
    needed = np.zeros(len(q))
    for contact, force, torsion, normal in zip(equations.contacts, forces.forces, forces.torsion, equations.normals):
        linear, angular = hand.point_jacobian(q, contact.body, contact.position)
        needed += linear.T @ force + angular.T @ (torsion * normal)
    free = hand.free_joints
    produced = (hand.moment_arms(q) @ forces.tensions)[free] + forces.stop_torques     # muscles and joint stops
    assert np.abs(produced - needed[free]).max() <= 1e-6 * max(np.abs(needed[free]).max(), 1e-9)
    limits = hand.joint_limits[free]
    inside = (q[free] > limits[:, 0] + 1e-3) & (q[free] < limits[:, 1] - 1e-3)
    assert np.all(forces.stop_torques[inside] == 0)                # only joints on a limit rest on it
    # the object's weight is held
    assert forces.forces.sum(axis=0) == pytest.approx([0, 0, 9.81 * 0.1], abs=1e-6)


def test_the_fatigue_index_grows_with_the_load_and_is_zero_without_one(hand):
    from bimanual.human.equilibrium import fatigue_index, least_fatigue, normalised_fatigue

    values = []
    for mass in (0.0, 0.05, 0.1, 0.2):
        forces, _ = least_fatigue(pinch(hand, mass))
        values.append(fatigue_index(forces.tensions, hand.pcsa))
    full_scale = len(hand.pcsa) * hand.specific_tension**2          # Q_E1 with every muscle at F_max
    assert values[0] <= 1e-9 * full_scale                           # zero but for the solver's tolerance
    assert values[1] < values[2] < values[3]
    normalised = normalised_fatigue(values[3], len(hand.pcsa), hand.specific_tension)
    assert 0.0 < normalised < 1.0


def test_the_fatigue_quadratic_program_agrees_with_a_second_solver(hand):
    """OSQP's answer against scipy's SLSQP on the same problem (from a feasible start: the
    least-normal-force equilibrium of HiGHS)."""
    from scipy.optimize import minimize

    from bimanual.human.equilibrium import fatigue_index, least_fatigue, least_normal_forces

    equations = pinch(hand, 0.1)
    forces, x = least_fatigue(equations)
    size = equations.equality.shape[1]
    muscles = slice(size - equations.muscles, size)
    scale = 1.0 / (hand.pcsa * 1e6) ** 2
    start = least_normal_forces(equations)
    assert start is not None
    x0 = np.concatenate([np.zeros(size - equations.muscles), start.tensions])
    result = minimize(lambda v: float(np.sum(scale * v[muscles] ** 2)), x0, jac=lambda v: np.concatenate(
        [np.zeros(size - equations.muscles), 2 * scale * v[muscles]]), method="SLSQP",
        constraints=[{"type": "eq", "fun": lambda v: equations.equality @ v - equations.target,
                      "jac": lambda v: equations.equality},
                     {"type": "ineq", "fun": lambda v: -equations.torsion_rows @ v, "jac": lambda v: -equations.torsion_rows}],
        bounds=list(zip(np.zeros(size), equations.upper)), options={"maxiter": 2000, "ftol": 1e-14})
    assert result.success, result.message
    other = fatigue_index(result.x[muscles], hand.pcsa)
    ours = fatigue_index(forces.tensions, hand.pcsa)
    assert ours == pytest.approx(other, rel=1e-3)


def test_q_c3s_largest_press_of_a_pinch_is_twice_the_weaker_pads(hand):
    """Q_C3's equilibrium (the largest total normal force) of a weightless object between the
    two opposed pads, without torsional friction: the object's balance leaves an equal and
    opposite push along the pads' line only, so the total is twice the weaker pad's largest
    pure push, each found here by a linear program of its own (R F = J^T n f over the free
    joints, 0 <= F <= F_max), from MuJoCo's Jacobians and moment arms."""
    from scipy.optimize import linprog

    from bimanual.human.equilibrium import largest_normal_forces, least_normal_forces

    joints = {**PINCH, "ip_flexion_r": -0.873, "mp_flexion_r": 0.698}      # a thumb posture that presses
    equations = pinch(hand, 0.0, joints, torsional_length=0.0)
    q = hand.posture(joints)
    free = hand.free_joints
    arms = hand.moment_arms(q)[free]
    pushes = []
    for contact in equations.contacts:
        linear, _ = hand.point_jacobian(q, contact.body, contact.position)
        column = -(linear[:, free].T @ contact.normal)[:, None]            # R F - J^T n f = 0
        cost = np.zeros(arms.shape[1] + 1)
        cost[-1] = -1.0
        result = linprog(cost, A_eq=np.hstack([arms, column]), b_eq=np.zeros(len(free)),
                         bounds=[*zip(np.zeros(arms.shape[1]), hand.f_max), (0, None)], method="highs")
        assert result.status == 0
        pushes.append(-result.fun)
    largest = largest_normal_forces(equations)
    assert min(pushes) > 0.5                                                   # newtons, not a rounding
    assert largest.total_normal_force == pytest.approx(2 * min(pushes), rel=1e-6)
    held = pinch(hand, 0.05)
    assert largest_normal_forces(held).total_normal_force >= least_normal_forces(held).total_normal_force


def test_least_normal_forces_need_no_more_than_the_least_fatigue_forces(hand):
    from bimanual.human.equilibrium import least_fatigue, least_normal_forces

    equations = pinch(hand, 0.1)
    least = least_normal_forces(equations)
    fatigue, _ = least_fatigue(equations)
    assert 0 < least.total_normal_force <= fatigue.total_normal_force + 1e-6


@pytest.fixture(scope="module")
def cylinder_grasp():
    """León et al.'s 50 mm x 200 mm cylinder (193 g) closed on by the MyoHand, the hand near one end."""
    from bimanual.geometry.objects import catalogue_object
    from bimanual.human.closure import close_hand, palm_pose
    from bimanual.human.muscles import MusculoskeletalHand

    target = catalogue_object("cylinder_193g")
    hand = MusculoskeletalHand(object_mesh=target.mesh)
    axis = np.eye(3)[int(np.argmax(target.mesh.extents))]
    return hand, target, close_hand(hand, palm_pose(hand, axis, 0.07))


@pytest.mark.parametrize("offset", [0.07, 0.0, -0.07])
def test_the_closed_hand_keeps_every_joint_within_its_range(offset):
    """A digit that closes on after a link touches goes on from where it is, never past its
    joints' limits: every joint of the closed hand within the model file's range."""
    from bimanual.geometry.objects import catalogue_object
    from bimanual.human.closure import close_hand, palm_pose
    from bimanual.human.muscles import MusculoskeletalHand

    target = catalogue_object("cylinder_193g")
    hand = MusculoskeletalHand(object_mesh=target.mesh)
    grasp = close_hand(hand, palm_pose(hand, np.eye(3)[int(np.argmax(target.mesh.extents))], offset))
    ranges = myohand_joint_ranges()
    outside = {name: float(value) for name, value in zip(hand.joint_names, grasp.q)
               if not ranges[name][0] - 1e-9 <= value <= ranges[name][1] + 1e-9}
    assert not outside, outside


def test_every_digit_closes_its_joints_the_way_its_long_flexor_pulls():
    """The closing direction of each flexion joint is the one in which the digit's long flexor
    (FPL for the thumb, FDP2-5 for the fingers) shortens: the MuJoCo tendon lengths, apart
    from the tip-distance rule that chooses it (the thumb's IP once closed into extension)."""
    from bimanual.geometry.objects import catalogue_object
    from bimanual.human.closure import DIGITS, PRESHAPE, _closing_limits, _thumb_preshape, palm_pose
    from bimanual.human.muscles import MusculoskeletalHand

    target = catalogue_object("cylinder_193g")
    hand = MusculoskeletalHand(object_mesh=target.mesh)
    hand.place_object(palm_pose(hand, np.eye(3)[int(np.argmax(target.mesh.extents))], 0.07))
    q = _thumb_preshape(hand, hand.posture(PRESHAPE))
    flexors = {"thumb": "FPL_r", "index": "FDP2_r", "middle": "FDP3_r", "ring": "FDP4_r", "little": "FDP5_r"}
    for digit, joints in DIGITS.items():
        flexor = hand.muscle_names.index(flexors[digit])
        indices = hand.joint_indices(joints)
        for j, limit in zip(indices, _closing_limits(hand, q, indices, digit)):
            if "cmc" in hand.joint_names[j]:
                continue                                  # the thumb's base positions it, FPL barely crosses it
            trial = q.copy()
            trial[j] += 0.02 * np.sign(limit - q[j])
            assert hand.muscle_lengths(trial)[flexor] < hand.muscle_lengths(q)[flexor], hand.joint_names[j]


def test_the_closed_hand_touches_the_cylinder_on_its_surface(cylinder_grasp):
    """Every touching contact on the mesh's surface (trimesh's distance), its normal the
    surface's inward normal there; each closed digit stopped at its first touch."""
    import trimesh

    from bimanual.human.closure import DIGITS, STEP, _closing_limits
    from bimanual.human.measures import human_contacts

    hand, target, grasp = cylinder_grasp
    contacts = human_contacts(hand, grasp)
    assert len(contacts) >= 4
    object_T_world = np.linalg.inv(grasp.world_T_object)
    points = np.array([c.position for c in contacts]) @ object_T_world[:3, :3].T + object_T_world[:3, 3]
    closest, distance, faces = trimesh.proximity.closest_point(target.mesh, points)
    assert distance.max() < 2e-3
    normals = np.array([c.normal for c in contacts]) @ object_T_world[:3, :3].T
    radial = -points[:, :2] / np.linalg.norm(points[:, :2], axis=1, keepdims=True)     # side of the cylinder
    on_side = np.abs(points[:, 2]) < 0.1 - 2e-3
    assert np.all(np.einsum("ij,ij->i", normals[on_side, :2], radial[on_side]) > 0.95)
    for digit, share in grasp.closed.items():
        if share >= 1.0 or share <= STEP:
            continue
        indices = [hand.joint_names.index(j) for j in DIGITS[digit]]
        further = grasp.q.copy()
        start = grasp.q[indices].copy()
        further[indices] = start + 0.2 * (_closing_limits(hand, grasp.q, indices, digit) - start)
        assert min(d for *_, d in hand.object_contacts(further)) < 0           # closing on would press in


def test_the_twelve_measures_of_a_human_grasp(cylinder_grasp):
    """Every measure of the palm wrap is a number; only bodies within 0.1 mm of the cylinder
    are contacts; the muscles' answer (held or not) agrees with the equilibria the output
    carries, and with no passive stop torque none is claimed."""
    from bimanual.human.measures import TOUCH, human_grasp_measures

    hand, target, grasp = cylinder_grasp
    result = human_grasp_measures(hand, grasp, target)
    metrics = result["metrics"]
    for name in ("Q_A1", "Q_A2", "Q_A3", "Q_B1", "Q_B2", "Q_B3", "Q_C1", "Q_C2", "Q_C3", "Q_D1", "Q_D2"):
        assert name in metrics and metrics[name] is not None and np.isfinite(metrics[name]), name
    assert 0.0 <= metrics["Q_D1"] <= 1.0 and 0.0 <= metrics["Q_D2"] <= 1.0 and 0.0 < metrics["Q_B2"] < 1.0
    assert TOUCH <= 1e-4 and all(c["gap_m"] <= TOUCH for c in result["contacts"])
    assert result["stop_torque"].startswith("none")
    if result["held"]:
        assert 0.0 < metrics["Q_E1N"] <= 1.0 and len(result["equilibria"]) == 3
        largest = result["total_normal_force_N"]["largest"]
        assert metrics["Q_C3"] == (0.0 if largest is None else pytest.approx(1.0 / largest))
    else:
        assert metrics["Q_C3"] == 0 and metrics["Q_E1"] is None and result["equilibria"] == []


def test_an_equilibrium_record_balances_the_object_and_every_joint(hand):
    """The record of a held pinch: the contact forces and the weight sum to nothing on the
    object, and each free joint's muscle torque plus its passive torque is what the contact
    forces (and torsional moments) ask of it, J^T f + Jw^T tau n; tensions within 0..F_max."""
    from bimanual.human.equilibrium import least_fatigue
    from bimanual.human.measures import equilibrium_record

    weight = 9.81 * 0.02
    equations = pinch(hand, 0.02)
    solved = least_fatigue(equations)
    assert solved is not None
    q = hand.posture(PINCH)
    record = equilibrium_record(hand, q, equations.contacts, solved[0], np.eye(4), "least fatigue")
    assert_record_balances(hand, q, equations.contacts, record, np.array([0.0, 0.0, -weight]), np.eye(4))


def test_area_max_is_the_largest_spread_of_the_tips(hand):
    """Area_max is no smaller than the tips' polygon at 200 random abduction postures of the
    open hand (sampled, not at the limits' corners) and than the neutral hand's; each tip lies
    beyond every vertex of its distal phalanx's bone mesh, seen from the joint (the pad covers
    the bone)."""
    import mujoco

    from bimanual.grasp.metrics import grasp_polygon, polygon_area
    from bimanual.human.measures import ABDUCTION_JOINTS, spread_hand_area
    from bimanual.human.muscles import FINGERTIPS

    area_max = spread_hand_area(hand)
    limits = hand.joint_limits[hand.joint_indices(ABDUCTION_JOINTS)]
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = hand.posture(dict(zip(ABDUCTION_JOINTS, rng.uniform(limits[:, 0], limits[:, 1]))))
        assert polygon_area(grasp_polygon(np.array([hand.tip_point(q, d) for d in FINGERTIPS]))) <= area_max + 1e-12
    q = hand.posture({})
    model, data = hand.model, hand.data
    for digit, body_name in FINGERTIPS.items():
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
        origin = data.xpos[body]
        reach = np.linalg.norm(hand.tip_point(q, digit) - origin)
        for geom in np.flatnonzero((model.geom_bodyid == body) & (model.geom_type == mujoco.mjtGeom.mjGEOM_MESH)):
            mesh = model.geom_dataid[geom]
            start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            local = model.mesh_vert[start:start + count]
            world = data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T
            assert reach >= np.linalg.norm(world - origin, axis=1).max(), digit


@pytest.mark.slow
def test_the_papers_grasps_touch_with_the_distal_phalanges_alone_and_are_held():
    """A claw grasp of the 193 g cylinder near an extreme, the weight along its axis (the
    centred and cylindrical grasps take the same code, longer): every touching body is a
    distal phalanx, within 1 mm of the surface by trimesh's distance (MuJoCo's contact point
    lies between the two surfaces); the contacts are in force closure (Q_C1 > 0); every joint
    is within the model file's ranges; each finger moved the way its long flexor pulls (its
    tendon is shorter) and the thumb's MP the way FPL pulls it. The muscles hold it: the
    least-normal-force equilibrium balances the weight and every joint, tensions within
    0..F_max, and the thumb presses."""
    import trimesh

    from bimanual.geometry.objects import catalogue_object
    from bimanual.grasp.metrics import STANDARD_GRAVITY
    from bimanual.human.closure import DIGITS
    from bimanual.human.measures import human_contacts, human_grasp_measures
    from bimanual.human.muscles import FINGERTIPS, MusculoskeletalHand
    from bimanual.human.postures import FINGERS, LONG_FLEXORS, TYPES, load_direction, paper_grasp

    target = catalogue_object("cylinder_193g")
    hand = MusculoskeletalHand(object_mesh=target.mesh)
    grasp_type = "claw"
    grasp = paper_grasp(hand, target, grasp_type, "extreme", "vertical")
    contacts = human_contacts(hand, grasp)
    assert {c.body for c in contacts} <= set(FINGERTIPS.values()) and len(contacts) >= 4
    assert FINGERTIPS["thumb"] in {c.body for c in contacts}
    object_T_world = np.linalg.inv(grasp.world_T_object)
    points = np.array([c.position for c in contacts]) @ object_T_world[:3, :3].T + object_T_world[:3, 3]
    _, distance, _ = trimesh.proximity.closest_point(target.mesh, points)
    assert distance.max() < 1e-3
    down = load_direction(grasp.world_T_object, target, "vertical", hand)
    result = human_grasp_measures(hand, grasp, target, gravity=down)
    assert result["metrics"]["Q_C1"] > 0 and result["held"]
    ranges = myohand_joint_ranges()
    for name, value in zip(hand.joint_names, grasp.q):
        low, high = ranges[name]
        assert low - 1e-9 <= value <= high + 1e-9, name
    open_q = hand.posture(TYPES[grasp_type].open_posture)
    for digit in FINGERS:
        k = hand.muscle_names.index(LONG_FLEXORS[digit])
        assert hand.muscle_lengths(grasp.q)[k] < hand.muscle_lengths(open_q)[k], digit
    mp = hand.joint_names.index(DIGITS["thumb"][2])
    fpl = hand.muscle_names.index(LONG_FLEXORS["thumb"])
    limits = hand.joint_limits[mp]
    pull = np.sign(hand.moment_arms(open_q)[mp, fpl])                   # FPL's pull on the MP, open hand
    opened = limits[1] if pull < 0 else limits[0]
    assert pull != 0 and (grasp.q[mp] - opened) * pull > 0.05            # the MP closed from open, FPL's way
    least = result["equilibria"][0]
    weight = STANDARD_GRAVITY * target.mass * (object_T_world[:3, :3] @ down)
    assert_record_balances(hand, grasp.q, contacts, least, weight, object_T_world)
    thumb = next(c for c in least["contacts"] if c["body"] == FINGERTIPS["thumb"])
    assert thumb["normal_force_N"] > 0


@pytest.mark.slow
def test_the_lateral_pinch_touches_with_two_distal_phalanges_within_the_joints_ranges():
    """The lateral pinch of the 193 g cylinder at its centre, the weight along its axis: only
    the thumb's and the index's distal phalanges touch, within 1 mm of the surface by trimesh's
    distance; every joint is within the model file's ranges; the thumb's MP closed from open
    the way FPL pulls it. Whether the muscles hold it, the linear program (HiGHS) and the
    quadratic program (Clarabel) answer alike."""
    import trimesh

    from bimanual.geometry.objects import catalogue_object
    from bimanual.grasp.metrics import STANDARD_GRAVITY
    from bimanual.human.closure import DIGITS
    from bimanual.human.equilibrium import GraspEquations, least_fatigue
    from bimanual.human.measures import human_contacts, human_grasp_measures
    from bimanual.human.muscles import FINGERTIPS, MusculoskeletalHand
    from bimanual.human.postures import LATERAL_CURL, LONG_FLEXORS, load_direction, paper_grasp

    target = catalogue_object("cylinder_193g")
    hand = MusculoskeletalHand(object_mesh=target.mesh)
    grasp = paper_grasp(hand, target, "lateral", "centre", "vertical")
    contacts = human_contacts(hand, grasp)
    assert {c.body for c in contacts} == {FINGERTIPS["thumb"], FINGERTIPS["index"]}
    object_T_world = np.linalg.inv(grasp.world_T_object)
    points = np.array([c.position for c in contacts]) @ object_T_world[:3, :3].T + object_T_world[:3, 3]
    assert trimesh.proximity.closest_point(target.mesh, points)[1].max() < 1e-3
    ranges = myohand_joint_ranges()
    for name, value in zip(hand.joint_names, grasp.q):
        low, high = ranges[name]
        assert low - 1e-9 <= value <= high + 1e-9, name
    mp = hand.joint_names.index(DIGITS["thumb"][2])
    curled = hand.posture(LATERAL_CURL)
    pull = np.sign(hand.moment_arms(curled)[mp, hand.muscle_names.index(LONG_FLEXORS["thumb"])])
    opened = hand.joint_limits[mp, 1] if pull < 0 else hand.joint_limits[mp, 0]
    assert pull != 0 and (grasp.q[mp] - opened) * pull > 0.05
    down = load_direction(grasp.world_T_object, target, "vertical", hand)
    result = human_grasp_measures(hand, grasp, target, gravity=down)
    centre = grasp.world_T_object[:3, :3] @ target.center_of_mass + grasp.world_T_object[:3, 3]
    load = np.concatenate([STANDARD_GRAVITY * target.mass * down, np.zeros(3)])
    assert result["held"] == (least_fatigue(GraspEquations(hand, grasp.q, contacts, centre, load)) is not None)


def assert_record_balances(hand, q, contacts, record, weight, object_T_world):
    """An equilibrium record's contact forces (object frame) and the weight (N, object frame)
    sum to nothing; each free joint's muscle plus passive torque is J^T f + Jw^T tau n of the
    contacts (world frame); activations within 0..1."""
    forces = np.array([c["force_N"] for c in record["contacts"]])
    assert np.allclose(forces.sum(axis=0) + weight, 0.0, atol=1e-6 * max(1.0, np.abs(forces).max()))
    world_R_object = object_T_world[:3, :3].T
    asked = np.zeros(len(hand.free_joints))
    for contact, entry in zip(contacts, record["contacts"]):
        linear, angular = hand.point_jacobian(q, contact.body, contact.position)
        asked += linear[:, hand.free_joints].T @ (world_R_object @ entry["force_N"])
        unit_normal = contact.normal / np.linalg.norm(contact.normal)
        asked += angular[:, hand.free_joints].T @ (entry["torsion_Nm"] * unit_normal)
    given = np.array([j["muscle_torque_Nm"] + j["passive_Nm"] for j in record["joints"]])
    assert np.allclose(given, asked, atol=1e-6 * max(1e-3, np.abs(asked).max()))
    assert all(0.0 <= m["activation"] <= 1.0 + 1e-9 for m in record["muscles"])


@pytest.mark.slow
def test_human_grasps_go_into_the_database_and_the_build_resumes(tmp_path):
    """grasps build --hand myohand: force-closure grasps with the twelve measures; the same
    command again adds nothing, a larger target continues where the build stopped."""
    import json
    import subprocess

    from bimanual.db import GraspDatabase

    db = tmp_path / "human.db"
    command = [sys.executable, "-m", "bimanual.cli", "grasps", "build", "--hand", "myohand", "--object", "cylinder_193g", "--db", str(db),
               "--json", "--grasps"]
    first = json.loads(subprocess.run(command + ["2"], check=True, capture_output=True, text=True).stdout)
    again = json.loads(subprocess.run(command + ["2"], check=True, capture_output=True, text=True).stdout)
    assert first == again and first["force_closure"] == 2
    more = json.loads(subprocess.run(command + ["4"], check=True, capture_output=True, text=True).stdout)
    assert more["force_closure"] == 4 and more["hypotheses"] > first["hypotheses"]
    with GraspDatabase(str(db), create=False) as database:
        grasps = database.grasps("myohand", "cylinder_193g")
    assert len(grasps) == 4 and len({g.hypothesis for g in grasps}) == 4
    ranges = myohand_joint_ranges()
    for grasp in grasps:
        assert grasp.force_closure and grasp.metrics["Q_C1"] > 0 and len(grasp.joints) == 23
        assert {"Q_A1", "Q_B1", "Q_C2", "Q_D1", "Q_D2"} <= set(grasp.metrics)
        outside = {name: value for name, value in grasp.joints.items()
                   if not ranges[name][0] - 1e-9 <= value <= ranges[name][1] + 1e-9}
        assert not outside, outside                       # every joint within the model file's range


def myohand_joint_ranges() -> dict[str, tuple[float, float]]:
    """{joint: (lower, upper) rad} of MyoHand as its model file gives them (MuJoCo compiles the
    file here, apart from the project's hand model)."""
    import mujoco
    import myo_sim

    model = myo_sim.load_spec("myohand_r").compile()
    return {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j): tuple(map(float, model.jnt_range[j]))
            for j in range(model.njnt)}


def test_a_realizable_normal_force_is_the_edge_of_what_the_muscles_hold(hand):
    """The largest normal force of the index pad alone: a slightly smaller one is producible
    (a feasibility LP with that force fixed), a slightly larger one is not."""
    from scipy.optimize import linprog

    from bimanual.human.equilibrium import realizable_normal_force

    equations = pinch(hand, 0.0)
    limit = realizable_normal_force(equations, 1)
    assert 1.0 < limit < 500.0
    k, m = equations.k, equations.m
    for factor, feasible in ((0.99, True), (1.01, False)):
        normal_row = np.zeros(equations.equality.shape[1])
        normal_row[m:2 * m] = equations.cos_edge[1]
        bounds = [(0.0, 0.0) if j < m or k * m <= j < k * m + 2 else (0.0, u) for j, u in enumerate(equations.upper)]
        result = linprog(np.zeros(len(normal_row)), A_ub=equations.torsion_rows, b_ub=np.zeros(k),
                         A_eq=np.vstack([equations.equality[6:], normal_row]),
                         b_eq=np.concatenate([np.zeros(len(equations.equality) - 6), [factor * limit]]),
                         bounds=bounds, method="highs")
        assert (result.status == 0) == feasible, factor


def test_a_realizable_force_is_pycapacitys_force_polytope_within_the_friction_cone(hand):
    """pycapacity's force polytope of a finger pad, {f | J^T f = R F, 0 <= F <= F_max} over the
    thumb's and fingers' joints (its iterative convex hull method, from the same moment arms
    and F_max), cut by the contact's friction cone as the project linearises it: its largest
    normal force is ours (and, friction 0, its largest force along the normal alone). The
    joints have no passive stop torque (none is given), so the two problems are the same."""
    import pycapacity.human
    from scipy.optimize import linprog

    from bimanual.grasp.cones import linearized_cone_edges
    from bimanual.human.equilibrium import GraspEquations, realizable_normal_force

    q, free = hand.posture(PINCH), hand.free_joints
    contacts = pinch(hand, 0.0).contacts
    pad = 1                                                            # the index finger's
    contact = contacts[pad]
    jacobian = hand.point_jacobian(q, contact.body, contact.position)[0][:, free]
    polytope = pycapacity.human.force_polytope(jacobian, hand.moment_arms(q)[free], np.zeros(len(hand.f_max)),
                                               hand.f_max, 1e-3)
    vertices = polytope.vertices                                       # (3, V) N
    normal = contact.normal / np.linalg.norm(contact.normal)
    for friction in (0.0, 0.5):
        edges = linearized_cone_edges(normal[None], np.array([friction]), 8)[0]          # (8, 3)
        count = vertices.shape[1]
        # f = vertices @ lambda (sum lambda = 1) = edges^T w, w >= 0: the largest normal force n . f
        result = linprog(np.r_[np.zeros(count), -(edges @ normal)],
                         A_eq=np.vstack([np.hstack([vertices, -edges.T]), np.r_[np.ones(count), np.zeros(8)]]),
                         b_eq=np.r_[np.zeros(3), 1.0], bounds=[(0, None)] * (count + 8), method="highs")
        assert result.status == 0
        theirs = -result.fun
        equations = GraspEquations(hand, q, contacts, np.zeros(3), np.zeros(6), friction=friction,
                                   torsional_length=0.0)
        ours = realizable_normal_force(equations, pad)
        assert ours > 1.0
        assert theirs - 1e-6 <= ours <= theirs + 1e-2, (friction, ours, theirs)  # an inner hull within 1e-3 N


@pytest.mark.parametrize("arguments", [["--type", "claw", "--offset", "0.1"],
                                       ["--type", "cylindrical", "--posture", "p.json"],
                                       ["--orientation", "horizontal"], ["--position", "extreme"]])
def test_options_of_the_other_kind_of_grasp_are_refused_in_one_line(arguments, capsys):
    """--offset, --axis and --posture shape the wrap; --orientation and --position the paper's
    grasps: given to the other kind, they would be ignored, so they are refused (exit 2)."""
    from bimanual.cli import main

    assert main(["human", "grasp", "--object", "cylinder_193g", *arguments]) == 2
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1 and "go with" in message
