"""The planner's steps against independent computations."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import normal_force_limited_q_alpha, random_contacts

from bimanual.db import SCHEMA_VERSION
from bimanual.errors import InvalidInputError
from bimanual.grasp.contacts import ContactSet
from bimanual.planning.ranking import normalised, unified_quality
from bimanual.planning.task import pair_contacts, pair_q_alpha, task_direction
from bimanual.spatial import pose, rotation_about


def two_hands(rng):
    """A left hand of three contacts on two actuators and a right hand of two on one, on one
    object, with their own normal-force limits (N)."""
    both = random_contacts(rng, 5, 0.5, radius=0.04, torque_scale=0.05,
                           force_limits=[6.0, 4.0, 4.0, 9.0, 9.0], actuators=[0, 1, 1, 0, 0])
    left = ContactSet.create(both.positions[:3], both.normals[:3], 0.5, force_limits=both.force_limits[:3],
                             actuators=[0, 1, 1], torque_scale=0.05)
    right = ContactSet.create(both.positions[3:], both.normals[3:], 0.5, force_limits=both.force_limits[3:],
                              actuators=[0, 0], torque_scale=0.05)
    return left, right


def test_pair_q_alpha_is_the_block_actuation_gws_and_at_least_each_hand(rng):
    for _ in range(3):
        left, right = two_hands(rng)
        direction = rng.normal(size=6)
        direction /= np.linalg.norm(direction)
        quality = pair_q_alpha(left, right, direction, edges=None)
        # the right hand's two contacts share its one actuator, the left's 1 and 2 theirs
        reference = normal_force_limited_q_alpha(pair_contacts(left, right), direction, "U",
                                                 groups=[[0], [1, 2], [3, 4]])
        # 256 edges inside the exact cones: the LP is below, and within 0.1 %
        assert reference <= quality.both + 1e-7 and quality.both * (1 - 1e-3) <= reference
        assert quality.both >= max(quality.left, quality.right) - 1e-9
    assert pair_contacts(left, right).actuation_matrix.shape == (3, 5)


def test_task_direction_of_the_weight_is_up_in_the_object_frame():
    upright = pose(np.eye(3), [0.5, 0.0, 0.8])
    direction, magnitude = task_direction(upright, [0, 0, -9.81, 0, 0, 0], 0.05)
    np.testing.assert_allclose(direction, [0, 0, 1, 0, 0, 0], atol=1e-15)
    assert magnitude == pytest.approx(9.81)
    tipped = pose(rotation_about([1, 0, 0], np.pi / 2), [0.5, 0.0, 0.8])      # object z along world -y
    direction, _ = task_direction(tipped, [0, 0, -9.81, 0, 0, 0], 0.05)
    np.testing.assert_allclose(direction[:3], tipped[:3, :3].T @ [0, 0, 1.0], atol=1e-15)
    twist = task_direction(upright, [0, 0, 0, 0, 0, 0.2], 0.05)
    np.testing.assert_allclose(twist[0], [0, 0, 0, 0, 0, -1.0]) and pytest.approx(4.0) == twist[1]
    with pytest.raises(InvalidInputError, match="zero"):
        task_direction(upright, [0] * 6, 0.05)


def test_unified_quality_follows_eq_22_and_orders_pairs():
    q_alpha = np.array([12.0, 30.0, 18.0, 30.0])
    r_v = np.array([0.02, 0.001, 0.015, 0.004])
    u = unified_quality(q_alpha, r_v, (0.75, 0.25))
    by_hand = 0.75 * (q_alpha - 12) / 18 + 0.25 * (r_v - 0.001) / 0.019
    np.testing.assert_allclose(u, by_hand)
    assert list(np.argsort(-u)) == list(np.argsort(-by_hand))
    assert np.argmax(unified_quality(q_alpha, r_v, (1, 0))) == 1 and np.argmax(unified_quality(q_alpha, r_v, (0, 1))) == 0
    np.testing.assert_array_equal(normalised([3.0, 3.0]), [1.0, 1.0])
    for bad in ((0, 0), (-1, 2), (np.nan, 1)):
        with pytest.raises(InvalidInputError):
            unified_quality(q_alpha, r_v, bad)


@pytest.fixture(scope="module")
def panda_grasps(tmp_path_factory):
    """Force-closure Panda grasps on the 193 g cylinder, from a real build."""
    from bimanual.db import GraspDatabase
    from bimanual.synthesis.build import build_grasps

    path = tmp_path_factory.mktemp("pairs") / "g.db"
    build_grasps("panda_gripper", "cylinder_193g", str(path), 24, seed=2, workers=1)
    with GraspDatabase(path, create=False) as database:
        return database.grasps("panda_gripper", "cylinder_193g")


@pytest.mark.slow
def test_pairs_collide_exactly_when_fcl_finds_two_bodies_overlapping(panda_grasps):
    from bimanual.geometry.collision import collide
    from bimanual.kinematics.hands import HandModel, hand_spec
    from bimanual.planning.pairs import PlacedHands, colliding_pairs

    left_hand, right_hand = HandModel(hand_spec("panda_gripper")), HandModel(hand_spec("panda_gripper"))
    poses = np.array([g.object_T_hand for g in panda_grasps])
    joints = [g.joints for g in panda_grasps]
    left, right = PlacedHands.of(left_hand, poses, joints), PlacedHands.of(right_hand, poses, joints)
    result = colliding_pairs(left_hand, left, right_hand, right)
    brute = np.zeros_like(result)
    for i in range(len(poses)):                    # every body pair, no bounding spheres
        left_hand.place(poses[i], left_hand.configuration(joints[i]))
        for j in range(len(poses)):
            right_hand.place(poses[j], right_hand.configuration(joints[j]))
            brute[i, j] = any(collide(a.body, b.body) for a in left_hand.geometries for b in right_hand.geometries)
    np.testing.assert_array_equal(result, brute)
    assert result.diagonal().all()                 # a hand always meets itself
    assert 0 < result.sum() < result.size          # some pairs collide on a small cylinder, some do not


@pytest.fixture(scope="module")
def pandas_plan(tmp_path_factory):
    """A plan of the two Pandas for the cookie box on small maps built here."""
    from bimanual.geometry.objects import catalogue_object
    from bimanual.kinematics.robots import robot_setup
    from bimanual.planning.pipeline import PlanRequest, plan
    from bimanual.planning.scene import Table, resting_pose
    from bimanual.reachability.build import build_map

    folder = tmp_path_factory.mktemp("plan")
    maps = {arm: build_map("two_pandas", arm, folder / f"{arm}.h5", voxel=0.1, directions=40, rolls=8,
                           samples=400_000, batch_size=100_000, workers=1, self_collision=False)
            for arm in ("left", "right")}
    setup = robot_setup("two_pandas")
    world_T_object = resting_pose(Table.of(setup), catalogue_object("cookie_box").mesh)
    request = PlanRequest("two_pandas", "cookie_box", world_T_object, str(folder / "g.db"), grasps=30, maps=maps, top=15)
    return setup, request, plan(request).to_json(), folder


@pytest.mark.slow
def test_the_plan_puts_both_tcps_on_their_grasps_free_of_collision(pandas_plan):
    import pinocchio as pin

    from bimanual.geometry.collision import Body, collide, pinocchio_geometry_fcl
    from bimanual.geometry.objects import catalogue_object
    from bimanual.planning.scene import Table

    setup, request, document, _ = pandas_plan
    assert [s["step"] for s in document["steps"]] == ["pairs", "reachability", "environment", "task quality",
                                                       "quality filter", "ranking", "ik"]
    plan = document["plan"]
    q_arms = {}
    for arm in ("left", "right"):
        q_arm = np.array([plan[arm]["arm_joints"][j] for j in setup.arm(arm).joints])
        q_arms[arm] = q_arm
        reached = setup.tcp_poses(arm, q_arm[None])[0]
        target = np.asarray(plan[arm]["world_T_tcp"])
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-3
        assert np.linalg.norm(pin.log3(reached[:3, :3].T @ target[:3, :3])) <= 0.01
        arm_spec = setup.arm(arm)
        assert np.all(q_arm >= arm_spec.lower - 1e-9) and np.all(q_arm <= arm_spec.upper + 1e-9)
    # python-fcl on bodies made here from pinocchio's placements (not the planner's), the
    # hands at their grasp joints (the fingers where the grasp closed them)
    q = setup.robot_configurations(q_arms)
    for arm in ("left", "right"):
        model = setup.instances[setup.arm(arm).robot].model
        for joint, value in plan[arm]["hand_joints"].items():
            q[setup.arm(arm).robot][model.joints[model.getJointId(joint)].idx_q] = value
    bodies = {}
    for name, instance in setup.instances.items():
        data, geometry_data = instance.model.createData(), pin.GeometryData(instance.collision_model)
        pin.updateGeometryPlacements(instance.model, data, instance.collision_model, geometry_data, q[name])
        for number, (item, placement) in enumerate(zip(instance.collision_model.geometryObjects, geometry_data.oMg)):
            bodies[(name, number)] = (Body(pinocchio_geometry_fcl(item.geometry, item.meshPath, item.meshScale),
                                           instance.world_T_base @ placement.homogeneous), item.parentJoint,
                                      instance.model.frames[item.parentFrame].name)
    for first_robot, first, second_robot, second in setup.collision_pairs:
        assert not collide(bodies[(first_robot, first)][0], bodies[(second_robot, second)][0])
    table = Table.of(setup).body()
    assert not any(collide(body, table) for body, joint, _ in bodies.values() if joint != 0)
    # the object touches the grasping links alone
    target = catalogue_object("cookie_box")
    held = target.collision_body()
    held.move(request.world_T_object)
    grasping = {c["link"] for arm in ("left", "right") for c in plan[arm]["contacts"]}
    touching = {link for body, _, link in bodies.values() if collide(body, held)}
    assert touching and touching <= grasping


@pytest.mark.slow
def test_ranked_pairs_follow_eq_22_and_never_interpenetrate(pandas_plan):
    from bimanual.db import GraspDatabase
    from bimanual.geometry.collision import collide
    from bimanual.kinematics.hands import HandModel, hand_spec

    setup, request, document, _ = pandas_plan
    ranked, norm = document["ranked"], document["normalisation"]
    quality_step = next(s for s in document["steps"] if s["step"] == "task quality")
    assert norm["pairs"] == quality_step["in"]          # normalised over step 5's pairs, before the filter
    x1, x2 = norm["weights"]
    (q_low, q_high), (r_low, r_high) = norm["q_alpha"], norm["r_v"]
    for pair in ranked:
        expected = x1 * (pair["q_alpha"] - q_low) / (q_high - q_low) + x2 * (pair["r_v"] - r_low) / (r_high - r_low)
        assert pair["u_q"] == pytest.approx(expected, abs=1e-12)
        assert pair["q_alpha"] >= max(pair["q_alpha_left"], pair["q_alpha_right"]) - 1e-9
        assert pair["q_alpha"] >= document["required"]
    assert [p["u_q"] for p in ranked] == sorted((p["u_q"] for p in ranked), reverse=True)
    with GraspDatabase(request.db, create=False) as database:
        by_id = {g.id: g for g in database.grasps()}
    left_hand, right_hand = HandModel(hand_spec("panda_gripper")), HandModel(hand_spec("panda_gripper"))
    for pair in ranked:
        left, right = by_id[pair["left"]], by_id[pair["right"]]
        left_hand.place(np.asarray(left.object_T_hand), left_hand.configuration(left.joints))
        right_hand.place(np.asarray(right.object_T_hand), right_hand.configuration(right.joints))
        assert not any(collide(a.body, b.body) for a in left_hand.geometries for b in right_hand.geometries)


@pytest.mark.slow
def test_a_wrench_no_pair_resists_exits_3_naming_the_step(pandas_plan, tmp_path):
    import json
    import subprocess
    import sys

    setup, request, _, folder = pandas_plan
    command = [sys.executable, "-m", "bimanual.cli", "plan", "--setup", "two_pandas", "--object", "cookie_box",
               "--db", request.db, "--grasps", "30", "--map-left", str(folder / "left.h5"),
               "--map-right", str(folder / "right.h5"), "--task-wrench", "0,0,-5000,0,0,0", "--json"]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 3, result.stderr
    assert "quality filter" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    document = json.loads(result.stdout)
    assert document["plan"] is None and document["steps"][-1]["step"] == "quality filter"
    bad = subprocess.run(command[:-3] + ["--weights", "0,0"], capture_output=True, text=True)
    assert bad.returncode == 2 and "weights" in bad.stderr


@pytest.mark.slow
def test_a_plan_on_the_default_database_writes_into_the_cache_folder_alone(pandas_plan, own_cache_folder, tmp_path):
    """XDG_CACHE_HOME (each test's own, conftest) holds all a run writes: the home and the
    working folder stay empty."""
    import subprocess
    import sys

    _, _, _, folder = pandas_plan
    home, work = tmp_path / "home", tmp_path / "work"
    home.mkdir()
    work.mkdir()
    command = [sys.executable, "-m", "bimanual.cli", "plan", "--setup", "two_pandas", "--object", "cookie_box",
               "--grasps", "30", "--map-left", str(folder / "left.h5"), "--map-right", str(folder / "right.h5"), "--json"]
    result = subprocess.run(command, capture_output=True, text=True, cwd=work, env={**os.environ, "HOME": str(home)})
    assert result.returncode == 0, result.stderr
    assert os.listdir(home) == [] and os.listdir(work) == []
    assert (own_cache_folder / "bimanual" / f"grasps-v{SCHEMA_VERSION}.db").exists()


@pytest.mark.slow
def test_pairs_are_stored_and_reused(pandas_plan):
    import sqlite3

    from bimanual.db import GraspDatabase

    setup, request, document, _ = pandas_plan
    with GraspDatabase(request.db, create=False) as database:
        ids = [g.id for g in database.grasps("panda_gripper", "cookie_box")][:request.grasps]
        stored = database.pair_collisions(ids, ids)
        assert stored is not None and stored.shape == (len(ids), len(ids))
        assert (~stored).sum() == document["steps"][0]["out"]
        assert database.pair_collisions(ids, ids + [10**9]) is None        # an unknown grasp: not all stored
    with sqlite3.connect(request.db) as connection:
        assert connection.execute("SELECT COUNT(*) FROM pairs").fetchone()[0] == len(ids) ** 2


@pytest.mark.slow
def test_a_plan_reads_a_read_only_database_and_writes_nothing(pandas_plan, tmp_path):
    """A plan that needs no new grasps runs on a read-only database (file 0444, folder 0555)
    and gives the same plan; the file is as it was and nothing is created beside it."""
    import dataclasses
    import shutil

    from bimanual.planning.pipeline import plan

    _, request, document, _ = pandas_plan
    folder = tmp_path / "read-only"
    folder.mkdir()
    db = folder / "g.db"
    shutil.copyfile(request.db, db)
    before = db.read_bytes()
    db.chmod(0o444)
    folder.chmod(0o555)
    try:
        again = plan(dataclasses.replace(request, db=str(db)))
        assert again.to_json()["plan"] == document["plan"]
        assert db.read_bytes() == before and os.listdir(folder) == ["g.db"]
    finally:
        folder.chmod(0o755)
        db.chmod(0o644)


@pytest.mark.slow
def test_one_plan_and_one_transfer_plan_load_the_setup_and_the_object_once(pandas_plan, monkeypatch, capsys):
    """Inputs are resolved once, at the edge: in one `plan` and in one `transfer plan` (run
    as the CLI runs them, in this process) the setup is loaded by name once and the object
    once, counted at the loaders themselves (their caches would hide repeated loads)."""
    import bimanual.geometry.objects as objects
    import bimanual.kinematics.robots as robots
    from bimanual.cli import main

    loads = []

    def counted(kind, loader):
        def load(*args, **kwargs):
            loads.append(kind)
            return loader(*args, **kwargs)
        return load

    monkeypatch.setattr(robots, "robot_setup", counted("setup", robots.robot_setup))
    monkeypatch.setattr(objects, "catalogue_object", counted("object", objects.catalogue_object))
    monkeypatch.setattr(objects, "load_mesh_object", counted("object", objects.load_mesh_object))
    _, request, _, folder = pandas_plan
    common = ["--setup", "two_pandas", "--object", "cookie_box", "--grasps", "30", "--db", request.db,
              "--map-left", str(folder / "left.h5"), "--map-right", str(folder / "right.h5"), "--json"]
    assert main(["plan", *common]) == 0
    assert json.loads(capsys.readouterr().out)["plan"] is not None
    assert sorted(loads) == ["object", "setup"]
    loads.clear()
    assert main(["transfer", "plan", *common, "--from", "left", "--points", "800"]) == 0
    assert json.loads(capsys.readouterr().out)["receiver"] is not None
    assert sorted(loads) == ["object", "setup"]


def document_validator(kind: str):
    """A validator of the package's shipped JSON Schema of a ``kind`` ("plan", "transfer")
    document, the schemas' shared definitions resolved between them."""
    from importlib import resources

    import jsonschema
    from referencing import Registry, Resource

    schemas = {name: json.loads(resources.files("bimanual.data").joinpath(f"{name}.schema.json").read_text())
               for name in ("plan", "transfer")}
    registry = Registry().with_resources([(schema["$id"], Resource.from_contents(schema))
                                          for schema in schemas.values()])
    validator = jsonschema.Draft202012Validator(schemas[kind], registry=registry)
    validator.check_schema(schemas[kind])
    return validator


@pytest.mark.slow
def test_plan_and_transfer_documents_validate_against_the_shipped_schema(pandas_plan):
    """A plan, a plan that ends at a step (exit 3) and a transfer plan, as JSON, are valid
    documents of the schemas in the package; a document with a misshapen pose or an unknown
    IK verdict is not (the check can fail)."""
    import dataclasses

    import jsonschema

    from bimanual.planning.pipeline import plan
    from bimanual.planning.shared import NoPlanError
    from bimanual.transfer.plan import TransferRequest, plan_transfer

    _, request, document, _ = pandas_plan
    plans = document_validator("plan")
    plans.validate(json.loads(json.dumps(document)))
    with pytest.raises(NoPlanError) as failed:
        plan(dataclasses.replace(request, task_wrench=np.array([0.0, 0.0, -1e6, 0.0, 0.0, 0.0])))
    assert failed.value.document.plan is None
    plans.validate(json.loads(json.dumps(failed.value.document.to_json())))
    broken = json.loads(json.dumps(document))
    broken["plan"]["left"]["world_T_tcp"] = broken["plan"]["left"]["world_T_tcp"][:3]
    with pytest.raises(jsonschema.ValidationError):
        plans.validate(broken)
    broken = json.loads(json.dumps(document))
    broken["ranked"][0]["ik"] = "fine"
    with pytest.raises(jsonschema.ValidationError):
        plans.validate(broken)
    transfer = plan_transfer(TransferRequest("two_pandas", "cookie_box", request.world_T_object, "left", request.db,
                                             grasps=30, points=800, maps=request.maps))
    document_validator("transfer").validate(json.loads(json.dumps(transfer.to_json())))


def pandas_by_file(folder: Path, **changes) -> Path:
    """The bundled two_pandas setup written as a user's setup file whose robots are
    example-robot-data's Panda URDF and SRDF given by path (relative to the file), with
    ``changes`` to its arms ({arm: {key: value}}) or robots ({"robots": {key: value}})."""
    import shutil

    from bimanual.kinematics.models import load_robot
    from bimanual.resources import data_folder

    spec = json.loads(data_folder("robots").joinpath("setups", "two_pandas.json").read_text())
    panda = load_robot("panda")
    description = Path(panda.urdf).parents[1]                 # panda_description/
    local = folder / "panda_description"
    if not local.exists():
        shutil.copytree(description, local)
    for robot in spec["robots"]:
        del robot["model"]
        robot.update({"urdf": "panda_description/urdf/panda.urdf", "srdf": "panda_description/srdf/panda.srdf",
                      "package_dirs": [str(Path(panda.urdf).parents[4])], **changes.get("robots", {})})
    for arm, values in changes.items():
        if arm != "robots":
            spec["arms"][arm].update(values)
    path = folder / f"setup-{len(list(folder.glob('setup-*.json')))}.json"
    path.write_text(json.dumps(spec))
    return path


@pytest.mark.slow
def test_a_setup_file_of_the_pandas_by_path_plans_as_the_bundled_setup(pandas_plan, tmp_path, capsys):
    """The user's own robot: a setup file pointing at the Panda's URDF and SRDF by path plans
    what the bundled two_pandas plans (the same maps are accepted: the same URDF, arms and
    bases), and `robots list --setup` shows it as it shows the bundled one."""
    from bimanual.cli import main
    from bimanual.kinematics.robots import robot_setup

    _, request, document, folder = pandas_plan
    setup_file = pandas_by_file(tmp_path)
    mine, bundled = robot_setup(str(setup_file)), robot_setup("two_pandas")
    assert len(mine.collision_pairs) == len(bundled.collision_pairs) > 0        # the SRDF's pairs
    assert mine.cache_key != "two_pandas" and mine.cache_key.startswith("two_pandas-")
    assert main(["plan", "--setup", str(setup_file), "--object", "cookie_box", "--grasps", "30", "--top", "15",
                 "--db", request.db, "--map-left", str(folder / "left.h5"), "--map-right", str(folder / "right.h5"),
                 "--json"]) == 0
    by_file = json.loads(capsys.readouterr().out)
    assert by_file["plan"] == json.loads(json.dumps(document["plan"]))
    assert by_file["ranked"] == json.loads(json.dumps(document["ranked"]))
    assert main(["robots", "list", "--setup", str(setup_file), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    def but_urdf(arms):
        return {arm: {key: value for key, value in entry.items() if key != "urdf"} for arm, entry in arms.items()}

    assert len(listed) == 1 and but_urdf(listed[0]["arms"]) == but_urdf(bundled.describe()["arms"])
    assert listed[0]["robots"][0]["urdf"] == str((tmp_path / "panda_description/urdf/panda.urdf").resolve())
    # its map is checked against IK through the setup file too
    assert main(["maps", "check", str(folder / "left.h5"), "--setup", str(setup_file), "--poses", "20", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["poses"] == 20


@pytest.mark.parametrize("case", ["missing URDF", "unknown TCP frame", "unknown joint", "not a chain",
                                  "unreadable mesh", "not JSON", "unknown not_bodies link", "bad example"])
def test_a_bad_setup_file_is_one_line_and_exit_2(case, tmp_path, capsys):
    """A missing URDF, a TCP frame or joint the URDF does not have, arm joints that are not one
    chain, a collision mesh that cannot be read, a file that is not JSON: one line, exit 2."""
    from bimanual.cli import main

    joints = [f"panda_joint{k}" for k in range(1, 8)]
    changes = {"missing URDF": {"robots": {"urdf": "nowhere/panda.urdf"}},
               "unknown TCP frame": {"left": {"tcp_frame": "no_such_frame"}},
               "unknown joint": {"right": {"joints": joints[:6] + ["panda_joint9"]}},
               "not a chain": {"left": {"joints": [joints[1], joints[0], *joints[2:]]}},
               "unreadable mesh": {"robots": {"package_dirs": [str(tmp_path / "empty")]}},
               "not JSON": {}, "unknown not_bodies link": {"robots": {"not_bodies": ["panda_nowhere"]}}, "bad example": {}}[case]
    path = pandas_by_file(tmp_path, **changes)
    if case == "unreadable mesh":       # the copied URDF's meshes are found through package_dirs alone
        (tmp_path / "empty").mkdir()
    if case == "not JSON":
        path.write_text("{not json")
    if case == "bad example":
        path.write_text(json.dumps({**json.loads(path.read_text()), "example": {"object_pose": "0,0,0,0,0,0"}}))
    assert main(["robots", "list", "--setup", str(path)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and error.startswith("bimanual: error: ") and "Traceback" not in error
    expected = {"missing URDF": "no such URDF file", "unknown TCP frame": "no frame 'no_such_frame'",
                "unknown joint": "no joint panda_joint9", "not a chain": "not one chain",
                "unreadable mesh": "could not be found", "not JSON": "not valid JSON",
                "unknown not_bodies link": "a link the model does not have",
                "bad example": '"example" must be'}[case]
    assert expected in error, error


@pytest.mark.slow
def test_user_hand_limits_scale_the_realizable_forces(tmp_path):
    """Halving the Panda gripper's finger limits halves every realizable normal force (they are
    linear in the torque limits), under a hand name of its own, with limits_source user."""
    from bimanual.db import DatabaseError, GraspDatabase
    from bimanual.kinematics.hands import hand_data, with_limits
    from bimanual.kinematics.robots import robot_setup
    from bimanual.planning.hands import arm_hand
    from bimanual.synthesis.build import build_grasps

    halved = with_limits(hand_data("panda_gripper"), {"panda_finger_joint1": 35.0, "panda_finger_joint2": 35.0})
    assert halved["name"].startswith("panda_gripper+limits-") and halved["limits_source"] == "user"
    db = str(tmp_path / "g.db")
    build_grasps("panda_gripper", "cylinder_193g", db, 4, seed=5, workers=1)
    build_grasps(halved, "cylinder_193g", db, 4, seed=5, workers=1)
    with GraspDatabase(db, create=False) as database:
        full, half = database.grasps("panda_gripper"), database.grasps(halved["name"])
        urdf, urdf_sha256 = database.connection.execute(
            "SELECT urdf, urdf_sha256 FROM hands WHERE name = 'panda_gripper'").fetchone()
        with pytest.raises(DatabaseError, match="torque or motor limits"):   # one name, other limits: refused
            database.register_hand("panda_gripper", "panda", urdf, urdf_sha256,
                                   {"torque_limits": halved["torque_limits"]})
    assert [g.hypothesis for g in full] == [g.hypothesis for g in half]
    for a, b in zip(full, half):
        np.testing.assert_allclose([c["force_limit"] for c in b.contacts],
                                   [c["force_limit"] / 2 for c in a.contacts], rtol=1e-12)
    hand, _ = arm_hand(robot_setup("two_pandas"), "left", limits={"panda_finger_joint1": 35.0})
    assert hand.spec.limits_source == "user" and hand.spec.torque_limits["panda_finger_joint1"] == 35.0


def test_a_users_hand_file_and_a_bad_one(tmp_path):
    import json

    from bimanual.kinematics.hands import hand_data
    from bimanual.kinematics.robots import robot_setup
    from bimanual.planning.hands import arm_hand

    data = hand_data("panda_gripper")
    data.pop("limits_source")
    data["name"] = "my_panda_gripper"
    (tmp_path / "mine.json").write_text(json.dumps(data))
    hand, hand_T_tcp = arm_hand(robot_setup("two_pandas"), "right", str(tmp_path / "mine.json"))
    assert hand.spec.name == "my_panda_gripper" and hand.spec.limits_source == "user"
    np.testing.assert_allclose(hand_T_tcp[:3, 3], [0, 0, 0.1034], atol=1e-4)     # the Panda's TCP
    without_joints = {key: value for key, value in data.items() if key != "joints"}
    for bad, message in (({**data, "opening": {"value": -0.01, "source": "mine"}}, "opening must be a number > 0"),
                         ({**data, "opening": 0.08}, "a field has the wrong type"), (without_joints, "lacks")):
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(InvalidInputError, match=message):
            hand_data(str(tmp_path / "bad.json"))
    with pytest.raises(InvalidInputError, match="unknown hand"):
        hand_data("no_such_hand")


@pytest.mark.slow
def test_an_obstacle_around_the_object_leaves_no_pair(pandas_plan, tmp_path):
    """A shell 10 % larger than the box, around it: every grasping hand crosses its surface
    (python-fcl meshes are surfaces); the same shell far away changes nothing."""
    import subprocess
    import sys

    from bimanual.geometry.objects import catalogue_object

    setup, request, document, folder = pandas_plan
    shell = catalogue_object("cookie_box").mesh.copy()
    shell.apply_translation(-shell.center_mass)
    shell.apply_scale(1.1)
    shell.export(tmp_path / "crate.stl")
    world_T_object = np.asarray(document["world_T_object"])
    centre = world_T_object[:3, :3] @ catalogue_object("cookie_box").center_of_mass + world_T_object[:3, 3]
    command = [sys.executable, "-m", "bimanual.cli", "plan", "--setup", "two_pandas", "--object", "cookie_box",
               "--db", request.db, "--grasps", "30", "--map-left", str(folder / "left.h5"),
               "--map-right", str(folder / "right.h5"), "--obstacle", str(tmp_path / "crate.stl")]
    around = subprocess.run(command + ["--obstacle-pose", ",".join(map(str, [*centre, 0, 0, 0]))],
                            capture_output=True, text=True)
    assert around.returncode == 3 and "'environment'" in around.stderr, around.stderr
    far = subprocess.run(command + ["--obstacle-pose", "3,3,0,0,0,0", "--json"], capture_output=True, text=True)
    assert far.returncode == 0, far.stderr
    import json

    assert json.loads(far.stdout)["plan"]["left"]["grasp"] == document["plan"]["left"]["grasp"]


@pytest.mark.slow
def test_a_transfer_plan_passes_between_hands_that_do_not_meet(pandas_plan):
    """The hand-over: a translation of the object from where it was, both arms' FK on their
    grasps there (<= 1 mm, 0.01 rad), and the receiver's hand clear of the giver's (python-fcl
    on every pair of their bodies, not the box)."""
    import pinocchio as pin

    from bimanual.db import GraspDatabase
    from bimanual.geometry.collision import collide
    from bimanual.kinematics.hands import HandModel, hand_spec
    from bimanual.planning.hands import arm_hand
    from bimanual.transfer.plan import TransferRequest, plan_transfer

    setup, request, _, folder = pandas_plan
    maps = request.maps
    document = plan_transfer(TransferRequest("two_pandas", "cookie_box", request.world_T_object, "left",
                                             request.db, grasps=30, points=800, maps=maps)).to_json()
    assert [s["step"] for s in document["steps"]] == ["giver grasps", "receiver grasps", "hand-over pose", "ik"]
    # the giver holds the box alone, as the receiver does; the receiver is the top of a ranking
    # by U^Q of its Q-alpha and the reachability index (eq. 22 recomputed here)
    assert document["giver"]["q_alpha"] >= document["required"] and document["receiver"]["q_alpha"] >= document["required"]
    ranked = document["receivers"]
    # the giver's grasp is among the stronger half of its hand's grasps (U^Q of Q-alpha and TQ_SA)
    from bimanual.geometry.objects import resolve_object
    from bimanual.grasp.ray_batch import PackedSpaces, single_q_alphas
    from bimanual.planning.shared import actuated_contacts
    from bimanual.planning.task import hand_space, task_direction

    box = resolve_object("cookie_box")
    with GraspDatabase(request.db, create=False) as database:
        grasps = database.grasps("panda_gripper", "cookie_box")[:30]
    direction, _ = task_direction(request.world_T_object, [0, 0, -9.80665 * box.mass, 0, 0, 0], box.radius)
    packed = PackedSpaces.of([hand_space(actuated_contacts(g, box.friction, box.center_of_mass, box.radius))
                              for g in grasps])
    assert document["giver"]["q_alpha"] >= np.median(single_q_alphas(packed, np.arange(len(grasps)), direction))
    passed = next(k for k, r in enumerate(ranked) if r["ik"] == "ok")     # the first the IK check lets through
    assert ranked[passed]["grasp"] == document["receiver"]["grasp"]
    assert all(r["ik"] in ("no solution", "collision") for r in ranked[:passed])
    assert [r["u_q"] for r in ranked] == sorted((r["u_q"] for r in ranked), reverse=True)
    start, handover = np.asarray(document["world_T_object"]), np.asarray(document["world_T_object_handover"])
    np.testing.assert_allclose(handover[:3, :3], start[:3, :3], atol=1e-12)
    assert document["giver"]["arm"] == "left" and document["receiver"]["arm"] == "right"
    for role in ("giver", "receiver"):
        entry = document[role]
        _, hand_T_tcp = arm_hand(setup, entry["arm"])
        target = handover @ np.asarray(entry["object_T_hand"]) @ hand_T_tcp
        q_arm = np.array([entry["arm_joints"][j] for j in setup.arm(entry["arm"]).joints])
        reached = setup.tcp_poses(entry["arm"], q_arm[None])[0]
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-3
        assert np.linalg.norm(pin.log3(reached[:3, :3].T @ target[:3, :3])) <= 0.01
    with GraspDatabase(request.db, create=False) as database:
        by_id = {g.id: g for g in database.grasps("panda_gripper", "cookie_box")}
    hands = [HandModel(hand_spec("panda_gripper")), HandModel(hand_spec("panda_gripper"))]
    for hand, role in zip(hands, ("giver", "receiver")):
        grasp = by_id[document[role]["grasp"]]
        hand.place(np.asarray(grasp.object_T_hand), hand.configuration(grasp.joints))
    assert not any(collide(a.body, b.body) for a in hands[0].geometries for b in hands[1].geometries)
    assert set(document["giver"]["transfer_quality"]) == {"TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP"}
    assert min(document["reachability_index"].values()) > 0


def test_the_ik_check_sees_every_arm_against_arm_collision_an_srdf_leaves_out():
    """Baxter's SRDF disables pairs of the two arms it never saw collide (the elbow covers);
    crossed arms do. Over random configurations, every overlap python-fcl finds here between a
    body of the left arm and one of the right (bodies made from pinocchio's placements) is
    seen by the IK check, and some overlapping pairs are no SRDF pair."""
    import pinocchio as pin

    from bimanual.geometry.collision import Body, collide, pinocchio_geometry_fcl
    from bimanual.kinematics.robots import robot_setup
    from bimanual.reachability.exact_bodies import ExactBodies

    setup = robot_setup("baxter")
    instance = setup.instances["baxter"]
    items = instance.collision_model.geometryObjects
    side = {number: instance.model.frames[item.parentFrame].name.split("_")[0] for number, item in enumerate(items)}
    sides = {"left": {n for n, s in side.items() if s in ("left", "l")},
             "right": {n for n, s in side.items() if s in ("right", "r")}}
    shapes = [pinocchio_geometry_fcl(item.geometry, item.meshPath, item.meshScale) for item in items]
    checker = ExactBodies(setup, "left")
    rng = np.random.default_rng(0)
    missed_by_srdf = 0
    for _ in range(200):
        q_arms = {arm: rng.uniform(setup.arm(arm).lower, setup.arm(arm).upper) for arm in ("left", "right")}
        q = setup.robot_configurations(q_arms)["baxter"]
        data, geometry_data = instance.model.createData(), pin.GeometryData(instance.collision_model)
        pin.updateGeometryPlacements(instance.model, data, instance.collision_model, geometry_data, q)
        placed = [Body(shape, placement.homogeneous) for shape, placement in zip(shapes, geometry_data.oMg)]
        crossing = any(collide(placed[a], placed[b]) for a in sides["left"] for b in sides["right"]
                       if items[a].parentJoint and items[b].parentJoint)
        seen = checker.colliding_pairs(q_arms, arm_against_arm=True)
        assert bool(seen) >= crossing
        missed_by_srdf += any(pair not in setup.collision_pairs for pair in seen)
    assert missed_by_srdf >= 1


@pytest.mark.slow
def test_a_map_of_the_other_arm_is_refused_naming_the_mismatch(pandas_plan, tmp_path):
    import subprocess
    import sys

    _, request, _, folder = pandas_plan
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "plan", "--setup", "two_pandas", "--object",
                             "cookie_box", "--db", request.db, "--grasps", "30", "--map-left", str(folder / "right.h5"),
                             "--map-right", str(folder / "left.h5")], capture_output=True, text=True)
    assert result.returncode == 2 and "another arm" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "transfer", "plan", "--setup", "two_pandas",
                             "--object", "cookie_box", "--from", "left", "--db", request.db, "--map-left",
                             str(folder / "right.h5")], capture_output=True, text=True)
    assert result.returncode == 2 and "another arm" in result.stderr


@pytest.mark.slow
def test_the_users_mesh_plans_as_the_catalogue_object_does(pandas_plan, tmp_path):
    """The cookie box as the user's STL (its mass given): `plan` builds its grasps and plans,
    the object named after the file."""
    import json
    import subprocess
    import sys

    from bimanual.geometry.objects import catalogue_object

    _, _, _, folder = pandas_plan
    box = catalogue_object("cookie_box")
    mesh = tmp_path / "my_box.stl"
    box.mesh.export(mesh)
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "plan", "--setup", "two_pandas", "--object", str(mesh),
                             "--mass", str(box.mass), "--db", str(tmp_path / "g.db"), "--grasps", "30", "--map-left",
                             str(folder / "left.h5"), "--map-right", str(folder / "right.h5"), "--json"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    assert document["object"] == "my_box" and document["plan"]["q_alpha"] >= document["required"] > 0
    # the document keeps the mesh (its absolute path) so that the viewer can draw it again
    from bimanual.geometry.objects import resolve_object

    assert Path(document["object_spec"]["mesh"]).is_absolute()
    assert resolve_object(document["object_spec"]).name == "my_box"


@pytest.mark.parametrize("command", [["plan"], ["transfer", "plan", "--from", "left"]])
def test_a_gripper_that_opens_less_than_the_object_is_refused_before_anything_is_built(command, tmp_path):
    """Baxter's grippers open 41.7 mm (twice the finger joints' travel in the URDF) and the
    cookie box is 55 mm at its thinnest: both planners exit 3 at step 'grasps' saying so, with
    no database and no map written."""
    import subprocess
    import sys

    from bimanual.kinematics.hands import hand_spec
    from bimanual.kinematics.models import load_robot

    model = load_robot("baxter").model
    for side in ("left", "right"):
        joints = [model.getJointId(f"{side[0]}_gripper_{finger}_finger_joint") for finger in ("l", "r")]
        travel = sum(model.upperPositionLimit[model.idx_qs[j]] - model.lowerPositionLimit[model.idx_qs[j]]
                     for j in joints)
        assert hand_spec(f"baxter_gripper_{side}").opening == pytest.approx(travel, abs=1e-6)
    database = tmp_path / "grasps.db"
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", *command, "--setup", "baxter", "--object",
                             "cookie_box", "--db", str(database)], capture_output=True, text=True,
                            env={**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")})
    assert result.returncode == 3, result.stderr
    assert result.stderr.strip().count("\n") == 0
    assert "step 'grasps': the object's narrowest width 55.0 mm exceeds the" in result.stderr
    assert "gripper's opening 41.7 mm (baxter_gripper_" in result.stderr
    assert not database.exists() and not (tmp_path / "cache").exists()


def test_a_hand_without_grasps_is_named_at_the_grasps_step():
    """The planners stop at step 'grasps' (exit 3) naming the hand that cannot hold the object,
    not later with a message about pairs or a hand spec printed whole."""
    from bimanual.kinematics.hands import hand_model
    from bimanual.planning.documents import PlanDocument
    from bimanual.planning.shared import NoPlanError, refuse_hands_without_grasps

    hand = hand_model("baxter_gripper_left")
    document = PlanDocument("baxter", "cookie_box", "cookie_box", np.eye(4).tolist(), [0.0] * 6, 4.41)
    with pytest.raises(NoPlanError, match=r"step 'grasps': the giver hand \(baxter_gripper_left\) has no "
                                          r"force-closure grasp of cookie_box"):
        refuse_hands_without_grasps({"giver": [], "receiver": [{"id": 1}]}, {"giver": hand, "receiver": hand},
                                    "cookie_box", document)
    assert document.steps == [] and document.plan is None
    refuse_hands_without_grasps({"left": [{"id": 1}]}, {"left": hand}, "cookie_box", document)     # grasps: no error


@pytest.mark.slow
def test_ctrl_c_while_the_default_map_builds_ends_the_plan_and_leaves_nothing_running(tmp_path):
    """SIGINT while `bimanual plan` builds its grasps (a worker process) and, on its thread, a
    default map: the one line 'interrupted', exit 130 within seconds, no worker left, and no map
    file but a whole one in the cache."""
    import signal
    import subprocess
    import sys
    import time

    from test_synthesis_and_db import alive, descendants

    from bimanual.reachability.maps import ReachabilityMap

    child = ("import sys\nimport bimanual.reachability.defaults as d\n"
             "spec = {**d.default_spec(), 'voxel': 0.1, 'directions': 40, 'rolls': 8, 'samples': 500_000_000}\n"
             "d.default_spec = lambda: spec\nfrom bimanual.cli import main\nsys.exit(main(sys.argv[1:]))")
    cache = tmp_path / "cache"
    process = subprocess.Popen([sys.executable, "-c", child, "plan", "--setup", "two_pandas", "--object", "cookie_box",
                                "--db", str(tmp_path / "g.db")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env={**os.environ, "XDG_CACHE_HOME": str(cache)},
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    maps = cache / "bimanual" / "maps"
    deadline = time.time() + 120
    while time.time() < deadline and not (list(maps.glob("*.lock")) and descendants(process.pid)):
        time.sleep(0.2)
    workers = descendants(process.pid)
    assert workers and list(maps.glob("*.lock")), "the map thread and the grasp worker never ran together"
    time.sleep(2)
    process.send_signal(signal.SIGINT)
    started = time.time()
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and err.strip().splitlines()[-1] == "bimanual: interrupted"
    assert time.time() - started < 15
    deadline = time.time() + 5
    while time.time() < deadline and any(alive(pid) for pid in workers):
        time.sleep(0.1)
    assert not [pid for pid in workers if alive(pid)], "a grasp worker outlived the interrupted plan"
    for path in maps.glob("*.h5"):
        ReachabilityMap.load(path)                     # a checkpoint, whole
