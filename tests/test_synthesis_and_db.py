"""Grasp synthesis on real models and meshes, and the SQLite grasp database."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import trimesh
from conftest import panda_side_squeeze

from bimanual.db import DatabaseError, GraspDatabase
from bimanual.geometry.collision import collide
from bimanual.geometry.objects import catalogue_object
from bimanual.kinematics.hands import hand_model
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet
from bimanual.synthesis.build import build_grasps
from bimanual.synthesis.closure import close_hand


def box_surface_points(half, pose, per_axis=7):
    """Points on the surface of a box (half sides, 4x4 pose), world frame."""
    grid = np.linspace(-1, 1, per_axis)
    faces = []
    for axis in range(3):
        u, v = np.meshgrid(grid, grid)
        for side in (-1.0, 1.0):
            local = np.zeros((u.size, 3))
            others = [a for a in range(3) if a != axis]
            local[:, others[0]], local[:, others[1]], local[:, axis] = u.ravel(), v.ravel(), side
            faces.append(local * half)
    local = np.vstack(faces)
    return local @ pose[:3, :3].T + pose[:3, 3]


def test_allegro_closure_on_a_cylinder_touches_without_sinking():
    hand, target = hand_model("allegro_right"), catalogue_object("cylinder_464g")
    body = target.collision_body()
    hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(alphas=(0.0,)), seed=3)
    for index in range(len(hypotheses)):
        closure = close_hand(hand, target, body, hypotheses[index].object_T_hand,
                             hand.preshape(hypotheses[index].preshape))
        if len({c.finger for c in closure.contacts if c.finger is not None}) >= 3:
            break
    else:
        pytest.fail("no three-finger closure found")
    hand.place(hypotheses[index].object_T_hand, hand.configuration(closure.joints))
    assert not any(collide(g.body, body) for g in hand.geometries)
    touching = {c.link for c in closure.contacts}
    for geometry, pose in zip(hand.geometries, hand.placed_poses):
        if geometry.box_half is None:
            continue
        signed = trimesh.proximity.signed_distance(target.mesh, box_surface_points(geometry.box_half, pose))
        assert signed.max() <= 1e-6, f"{geometry.name} sinks {signed.max()} m into the object"
        if geometry.link in touching:
            assert np.abs(signed).min() <= 1.5e-3, geometry.name
    positions = np.array([c.position for c in closure.contacts])
    assert np.abs(trimesh.proximity.signed_distance(target.mesh, positions)).max() <= 1e-6


def test_q_d1_measures_each_joint_from_the_middle_of_its_urdf_range():
    """The characterisation paper's Q_D1 = 1 - mean(((y - a) / (a - y_M))^2), a the middle of
    the joint's range: recomputed from the limits the URDF file itself states (read as XML,
    not through pinocchio) for Allegro grasps, whose joints sit all over their ranges."""
    import xml.etree.ElementTree as ElementTree

    from bimanual.synthesis.grasps import open_hand_area, synthesize

    hand, target = hand_model("allegro_right"), catalogue_object("tape_reel")
    limits = {joint.get("name"): (float(joint.find("limit").get("lower")), float(joint.find("limit").get("upper")))
              for joint in ElementTree.parse(hand.urdf).getroot().iter("joint") if joint.find("limit") is not None}
    body, area = target.collision_body(), open_hand_area(hand)
    hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), seed=5)
    checked = 0
    for index in range(200):
        grasp = synthesize(hand, target, body, hypotheses[index], area)
        if grasp is None or "Q_D1" not in grasp.metrics:         # evaluated: a force-closure grasp
            continue
        lower, upper = (np.array([limits[name][k] for name in hand.spec.joints]) for k in (0, 1))
        joints = np.array([grasp.joints[name] for name in hand.spec.joints])
        middle = (lower + upper) / 2
        assert grasp.metrics["Q_D1"] == pytest.approx(1 - np.mean(((joints - middle) / (upper - middle)) ** 2), abs=1e-12)
        checked += 1
    assert checked >= 10


@pytest.mark.parametrize("hand_name, object_name", [("panda_gripper", "cookie_box"), ("allegro_right", "coffee_mug")])
def test_a_contact_patch_holds_every_sample_inside_the_grown_body(hand_name, object_name):
    """patch_samples looks only at the samples near a body (a k-d tree query): for hand bodies
    placed across the object's surface, its patch equals the samples of all the object's
    that lie inside the grown box or cylinder, tested point by point here."""
    from scipy.spatial.transform import Rotation

    from bimanual.geometry.objects import resolve_object
    from bimanual.synthesis.closure import patch_samples

    hand, target = hand_model(hand_name), resolve_object(object_name)
    samples, _ = target.contact_samples()
    rng = np.random.default_rng(2)
    tolerance, patches = 1e-3, 0
    for geometry in [g for g in hand.geometries if g.box_half is not None or g.cylinder is not None]:
        for point in samples[rng.choice(len(samples), 6, replace=False)]:
            pose = np.eye(4)
            pose[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
            pose[:3, 3] = point - pose[:3, :3] @ geometry.bound_centre
            local = (samples - pose[:3, 3]) @ pose[:3, :3]
            if geometry.box_half is not None:
                inside = np.all(np.abs(local) <= geometry.box_half + tolerance, axis=1)
            else:
                radius, half_length = geometry.cylinder
                inside = (np.linalg.norm(local[:, :2], axis=1) <= radius + tolerance) \
                    & (np.abs(local[:, 2]) <= half_length + tolerance)
            found = patch_samples(geometry, pose, target, tolerance)
            np.testing.assert_array_equal(np.sort(found), np.flatnonzero(inside))
            patches += len(found) > 0
    assert patches > 10


@pytest.mark.parametrize("hand_name", ["panda_gripper", "allegro_right"])
def test_the_closing_volume_holds_the_hand_in_every_closing_posture(hand_name):
    """Postures with each closing joint anywhere between its preshape value and its limit in
    the closing direction (every posture a closure can pass through): every vertex of every
    moving body lies inside one of the closing volume's boxes."""
    from bimanual.synthesis.closing_volume import closing_volume

    hand = hand_model(hand_name)
    rng = np.random.default_rng(1)
    moving = hand.bodies_moved_by(list(hand.spec.closing_joints))
    for name in hand.spec.preshapes:
        preshape = hand.preshape(name)
        volume = closing_volume(hand, preshape, 0.0)
        for _ in range(30):
            q = hand.configuration(preshape)
            for joint in hand.spec.closing_joints:
                limit = hand.upper[joint] if hand.spec.closing_direction[joint] > 0 else hand.lower[joint]
                q[hand.q_index[joint]] = rng.uniform(*sorted((q[hand.q_index[joint]], limit)))
            for index, pose in zip(moving, hand.geometry_poses(q, moving)):
                vertices = hand.geometries[index].surface.vertices @ pose[:3, :3].T + pose[:3, 3]
                assert any(np.all(np.abs(vertices - box[:3, 3]) <= size / 2 + 1e-9)
                           for box, size in zip(volume.poses, volume.sizes)), hand.geometries[index].name


def test_the_closing_volume_prefilter_loses_no_grasp():
    """The first hypotheses of the enumeration, and the same hands pulled 0.15 m back from the
    object, closed with and without the closing-volume prefilter: the same grasps (or none)
    each time; the pulled-back hands are dropped before closing, and closing them anyway
    touches the object with no finger."""
    from dataclasses import replace

    from bimanual.geometry.objects import resolve_object
    from bimanual.synthesis.grasps import evaluate_grasp

    hand, target = hand_model("panda_gripper"), resolve_object("cookie_box")
    body = target.collision_body()
    hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), seed=0)
    dropped = grasps = 0
    for index in range(120):
        hypothesis = hypotheses[index]
        back = hypothesis.object_T_hand.copy()
        back[:3, 3] -= 0.15 * back[:3, :3] @ hand.spec.approach_axis
        for candidate in (hypothesis, replace(hypothesis, object_T_hand=back)):
            preshape = hand.preshape(candidate.preshape)
            filtered = close_hand(hand, target, body, candidate.object_T_hand, preshape)
            plain = close_hand(hand, target, body, candidate.object_T_hand, preshape, prefilter=False)
            first, second = (evaluate_grasp(hand, target, candidate, c) for c in (filtered, plain))
            assert (first is None) == (second is None)
            if first is not None:
                grasps += 1
                assert first.force_closure == second.force_closure and first.joints == second.joints
                np.testing.assert_array_equal([c.position for c in first.contacts],
                                              [c.position for c in second.contacts])
            if filtered.closing_volume_empty:
                dropped += 1
                assert not plain.initial_collision and all(c.finger is None for c in plain.contacts)
    assert grasps > 3 and dropped > 20


def test_with_the_tilts_in_turn_the_enumeration_holds_the_same_hypotheses_in_the_seeds_order():
    hand, target = hand_model("panda_gripper"), catalogue_object("cookie_box")
    shuffled = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), seed=4)
    in_turn = HypothesisSet(target.mesh, hand.spec, ApproachParameters(order="tilts_in_turn"), seed=4)
    np.testing.assert_array_equal(np.sort(shuffled.order), np.sort(in_turn.order))
    alphas = ApproachParameters().alphas
    assert [in_turn[k].alpha for k in range(30)] == [alpha for _ in range(10) for alpha in alphas]
    tilt_of = np.array([entry[0] for entry in shuffled.per_ray])
    for tilt in range(len(alphas)):                     # each tilt's hypotheses in the seed's order
        np.testing.assert_array_equal(in_turn.order[tilt_of[in_turn.order % len(tilt_of)] == tilt],
                                      shuffled.order[tilt_of[shuffled.order % len(tilt_of)] == tilt])
    with pytest.raises(Exception, match="unknown enumeration order"):
        ApproachParameters(order="best first")


def test_parallel_gripper_squeeze_gives_force_closure_with_the_hand_force():
    hand, target, object_T_hand, grasp = panda_side_squeeze()
    assert grasp is not None and grasp.force_closure
    # each jaw contact alone may take the jaw's whole 70 N: the worst force of its friction
    # cone at its limit loads the jaw's prismatic joint (along the hand's y axis) by exactly 70 N
    axis = object_T_hand[:3, 1]
    for finger in (0, 1):
        members = [i for i, c in enumerate(grasp.contacts) if c.finger == finger]
        assert len(members) >= 2
        for i in members:
            normal = grasp.contacts[i].normal
            worst = abs(axis @ normal) + target.friction * np.linalg.norm(axis - (axis @ normal) * normal)
            assert grasp.force_limits[i] * worst == pytest.approx(70.0, rel=1e-9)
    # the two jaws are two budgets (a limit per joint), each jaw's samples one
    jaws = {c.finger: set() for c in grasp.contacts}
    for contact, group in zip(grasp.contacts, grasp.actuators):
        jaws[contact.finger].add(int(group))
    assert all(len(groups) == 1 for groups in jaws.values()) and len(set.union(*jaws.values())) == 2
    # a jaw is one link and one joint: GWS_U is GWS_F of the patches
    assert grasp.metrics["epsilon_U_N"] == pytest.approx(grasp.metrics["epsilon_F_N"], rel=1e-6)


def build_command(db, target, *extra):
    return [sys.executable, "-m", "bimanual.cli", "grasps", "build", "--hand", "panda_gripper",
            "--object", "cylinder_193g", "--db", str(db), "--grasps", str(target), "--batch", "4", *extra]


def stored(db):
    with sqlite3.connect(db) as connection:
        return [row[0] for row in connection.execute("SELECT hypothesis FROM grasps ORDER BY hypothesis")]


def descendants(pid):
    """Process ids whose parent chain leads to pid (from /proc)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as handle:
                    parents[int(entry)] = int(handle.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pid):
    """True while the process exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
def test_a_killed_build_leaves_a_valid_database_and_resumes_without_loss(tmp_path):
    reference_db, killed_db = tmp_path / "reference.db", tmp_path / "killed.db"
    subprocess.run(build_command(reference_db, 40, "--workers", "1"), check=True, capture_output=True)
    process = subprocess.Popen(build_command(killed_db, 40, "--workers", "2"), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.2)
        if killed_db.exists():
            try:
                if 3 <= len(stored(killed_db)) < 40:
                    break
            except sqlite3.OperationalError:
                pass
    workers = descendants(process.pid)
    assert len(workers) >= 2                          # the pool's processes were running
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    deadline = time.time() + 5
    while time.time() < deadline and any(alive(pid) for pid in workers):
        time.sleep(0.1)
    assert not [pid for pid in workers if alive(pid)], "build workers outlived their killed parent"
    with sqlite3.connect(killed_db) as connection:
        assert connection.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        done = connection.execute("SELECT hypotheses_done, force_closure FROM builds").fetchone()
    partial = stored(killed_db)
    assert 0 < len(partial) < 40 and done[1] == len(partial)
    result = subprocess.run(build_command(killed_db, 40, "--json"), check=True, capture_output=True, text=True)
    summary = json.loads(result.stdout)
    assert summary["force_closure"] == 40
    resumed = stored(killed_db)
    assert resumed == stored(reference_db)            # the same grasps, none twice, none lost
    assert len(set(resumed)) == len(resumed) == 40


@pytest.mark.slow
def test_database_refuses_corrupt_and_mismatched_files(tmp_path):
    corrupt = tmp_path / "corrupt.db"
    corrupt.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(DatabaseError, match="not a grasp database"):
        GraspDatabase(corrupt)
    with GraspDatabase(tmp_path / "g.db") as database:
        database.register_object("cup", 0.3, [0, 0, 0], 0.5, 0.1, "abc")
        with pytest.raises(DatabaseError, match="another mesh"):
            database.register_object("cup", 0.4, [0, 0, 0], 0.5, 0.1, "abc")
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "grasps", "stats", "--db", str(corrupt)],
                            capture_output=True, text=True)
    assert result.returncode != 0 and len(result.stderr.strip().splitlines()) == 1
    assert corrupt.read_bytes() == b"this is not sqlite" * 100          # left as it was


@pytest.mark.slow
def test_export_formats_agree(tmp_path):
    db = tmp_path / "g.db"
    summary = build_grasps("panda_gripper", "cylinder_193g", str(db), 6, workers=1, batch=4)
    assert summary["force_closure"] == 6 and summary["hypotheses"] <= summary["hypotheses_total"]
    outputs = {}
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"the user's own file\n")
    for suffix in ("json", "h5", "csv"):
        path = tmp_path / f"grasps.{suffix}"
        (tmp_path / f"grasps.{suffix}.partial").symlink_to(victim)      # the old predictable temporary name
        subprocess.run([sys.executable, "-m", "bimanual.cli", "grasps", "export", "--db", str(db), "--hand",
                        "panda_gripper", "--object", "cylinder_193g", "--output", str(path)], check=True,
                       capture_output=True)
        outputs[suffix] = path
    assert victim.read_bytes() == b"the user's own file\n"          # never written through the link
    before = db.read_bytes()
    alias = tmp_path / "alias.json"                                     # the database under another name
    alias.symlink_to(db)
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "grasps", "export", "--db", str(db), "--hand",
                             "panda_gripper", "--object", "cylinder_193g", "--output", str(alias)],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "the output is the input" in result.stderr and db.read_bytes() == before
    document = json.loads(outputs["json"].read_text())
    assert document["friction"] == 0.5 and len(document["grasps"]) == 6
    first = document["grasps"][0]
    assert {"id", "hand", "object", "object_T_hand", "joints", "contacts", "force_closure", "metrics"} <= set(first)
    assert {"position", "normal", "link"} <= set(first["contacts"][0])
    # the point contacts behind Q_A1..Q_D2: one per touching link, as the database stores them
    with GraspDatabase(str(db), create=False) as database:
        stored = database.grasps("panda_gripper", "cylinder_193g")
    assert [g["point_contacts"] for g in document["grasps"]] == [g.point_contacts for g in stored]
    assert [c["link"] for c in first["point_contacts"]] == list(dict.fromkeys(c["link"] for c in first["contacts"]))
    with h5py.File(outputs["h5"]) as f:
        np.testing.assert_allclose(f["object_T_hand"][0], first["object_T_hand"])
        assert f["contacts/offsets"][-1] == sum(len(g["contacts"]) for g in document["grasps"])
        np.testing.assert_allclose(f["point_contacts/position"][:len(first["point_contacts"])],
                                   [c["position"] for c in first["point_contacts"]])
        assert f.attrs["friction"] == 0.5
    lines = outputs["csv"].read_text().splitlines()
    assert len(lines) == 7 and lines[0].startswith("id,hand,object,force_closure,T00")
    stats = subprocess.run([sys.executable, "-m", "bimanual.cli", "grasps", "stats", "--db", str(db), "--json",
                            "--plot", str(tmp_path / "m.png")], check=True, capture_output=True, text=True)
    report = json.loads(stats.stdout)
    values = [g["metrics"]["Q_A1"] for g in document["grasps"]]
    assert report["variability"]["Q_A1"]["median"] == pytest.approx(np.median(values))
    assert (tmp_path / "m.png").stat().st_size > 1000


@pytest.mark.slow
def test_a_database_of_the_old_schema_is_refused_and_left_intact(tmp_path):
    """Version 1 stored magnitude-limited forces and Q_D2 in mixed frames: never read it."""
    import hashlib

    old = tmp_path / "old.db"
    with sqlite3.connect(old) as connection:
        connection.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        connection.execute("INSERT INTO meta VALUES ('schema_version', '1')")
        connection.execute("CREATE TABLE grasps (id INTEGER PRIMARY KEY, hand TEXT, object TEXT, metrics TEXT)")
        connection.execute("INSERT INTO grasps VALUES (1, 'panda_gripper', 'cylinder_193g', '{}')")
    before = hashlib.sha256(old.read_bytes()).hexdigest()
    with pytest.raises(DatabaseError, match="schema version 1.*rebuild"):
        GraspDatabase(old)
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "grasps", "stats", "--db", str(old)],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "rebuild" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert hashlib.sha256(old.read_bytes()).hexdigest() == before
    with sqlite3.connect(old) as connection:
        assert {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")} == {"meta", "grasps"}


@pytest.mark.slow
def test_a_build_in_the_other_order_is_its_own_build_and_an_unknown_order_is_refused(tmp_path):
    """`grasps build --order tilts_in_turn` into a database that holds a build in the default
    order: a second build (the default one recorded its parameters without an order, as
    before the option), both kept; an unknown order: one line, exit 2, the database intact."""
    db = tmp_path / "g.db"
    subprocess.run(build_command(db, 3, "--workers", "1"), check=True, capture_output=True)
    subprocess.run(build_command(db, 3, "--workers", "1", "--order", "tilts_in_turn"), check=True,
                   capture_output=True)
    with sqlite3.connect(db) as connection:
        builds = [json.loads(row[0]) for row in connection.execute("SELECT parameters FROM builds ORDER BY id")]
        counts = [row[0] for row in connection.execute("SELECT force_closure FROM builds ORDER BY id")]
    assert "order" not in builds[0] and builds[1]["order"] == "tilts_in_turn" and counts == [3, 3]
    before = db.read_bytes()
    refused = subprocess.run(build_command(db, 3, "--order", "best_first"), capture_output=True, text=True)
    assert refused.returncode == 2 and "--order" in refused.stderr and db.read_bytes() == before


@pytest.mark.slow
def test_a_sqlite_file_that_is_not_a_grasp_database_is_refused_and_left_as_it_was(tmp_path):
    """A file of someone else's tables, a grasp database whose meta table was dropped, and one
    whose schema version is not a number: building into it, exporting and reading its
    statistics all refuse in one line, exit 2, and the file is byte for byte as it was."""
    from contextlib import closing

    foreign, dropped, garbled = tmp_path / "users.db", tmp_path / "dropped.db", tmp_path / "garbled.db"
    for path in (dropped, garbled):
        GraspDatabase(path).close()
    for path, statements in ((foreign, ["CREATE TABLE users (name TEXT)", "INSERT INTO users VALUES ('ada')"]),
                             (dropped, ["DROP TABLE meta"]),
                             (garbled, ["UPDATE meta SET value = 'three' WHERE key = 'schema_version'"])):
        with closing(sqlite3.connect(path)) as connection, connection:
            for statement in statements:
                connection.execute(statement)
    for path in (foreign, dropped, garbled):
        before = path.read_bytes()
        for command in (["grasps", "build", "--hand", "panda_gripper", "--object", "cylinder_193g", "--db", str(path),
                         "--grasps", "2", "--workers", "1"],
                        ["grasps", "export", "--db", str(path), "--hand", "panda_gripper", "--object",
                         "cylinder_193g", "--output", str(tmp_path / "out.json")],
                        ["grasps", "stats", "--db", str(path)]):
            result = subprocess.run([sys.executable, "-m", "bimanual.cli", *command], capture_output=True, text=True)
            assert result.returncode == 2, result.stderr
            assert "not a grasp database" in result.stderr and len(result.stderr.strip().splitlines()) == 1
            assert path.read_bytes() == before
        assert not (tmp_path / "out.json").exists()


@pytest.mark.slow
def test_a_read_only_database_is_read_and_never_written(tmp_path):
    """A database made read-only (file 0444 in a folder 0555: root too leaves it alone) is read
    by export and stats (its picture then goes into the working folder) and by a build that is
    complete; a build that needs new grasps is
    refused in one line, exit 2. The file is byte for byte as it was and nothing is created
    beside it (no -wal or -shm file)."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    db = folder / "g.db"
    build_grasps("panda_gripper", "cylinder_193g", str(db), 4, workers=1, batch=4)
    before, listing = db.read_bytes(), sorted(os.listdir(folder))
    db.chmod(0o444)
    folder.chmod(0o555)
    try:
        def run(*command):
            return subprocess.run([sys.executable, "-m", "bimanual.cli", *command], capture_output=True, text=True,
                                  cwd=tmp_path)

        exported = run("grasps", "export", "--db", str(db), "--hand", "panda_gripper", "--object", "cylinder_193g",
                       "--output", str(tmp_path / "out.json"))
        assert exported.returncode == 0, exported.stderr
        assert len(json.loads((tmp_path / "out.json").read_text())["grasps"]) == 4
        stats = run("grasps", "stats", "--db", str(db), "--json")
        assert stats.returncode == 0, stats.stderr
        assert json.loads(stats.stdout)["plot"] == "g.metrics.png" and (tmp_path / "g.metrics.png").exists()
        complete = run(*build_command(db, 4)[3:], "--workers", "1", "--json")
        assert complete.returncode == 0, complete.stderr
        assert json.loads(complete.stdout)["force_closure"] == 4
        more = run(*build_command(db, 8)[3:], "--workers", "1")
        assert more.returncode == 2 and len(more.stderr.strip().splitlines()) == 1
        assert "read-only" in more.stderr and "Traceback" not in more.stderr
        new = run(*build_command(folder / "new.db", 2)[3:], "--workers", "1")
        assert new.returncode == 2 and "read-only" in new.stderr and len(new.stderr.strip().splitlines()) == 1
        assert db.read_bytes() == before and sorted(os.listdir(folder)) == listing
    finally:
        folder.chmod(0o755)
        db.chmod(0o644)


@pytest.mark.slow
def test_more_grasps_than_hypotheses_stops_at_the_last_and_says_so(tmp_path):
    """--grasps 10**12 is accepted: the build ends when every hypothesis is tried and says how
    many there were."""
    db = tmp_path / "g.db"
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "grasps", "build", "--hand", "panda_gripper",
                             "--object", "cylinder_193g", "--db", str(db), "--grasps", str(10**12), "--delta", "0.05",
                             "--alphas", "0", "--rolls", "0", "--standoffs", "0.01", "--workers", "1", "--json"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["hypotheses"] == summary["hypotheses_total"] > 0
    assert f"{summary['hypotheses_total']:,} approach hypotheses" in result.stderr and "fewer than" in result.stderr
