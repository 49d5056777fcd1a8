"""Seed 002's transfer qualities against independent computations."""

import numpy as np
import pytest
import trimesh
from scipy.spatial import Delaunay

from bimanual.db import StoredGrasp
from bimanual.geometry.objects import catalogue_object
from bimanual.grasp.epsilon import epsilon_qhull
from bimanual.kinematics.hands import hand_model
from bimanual.transfer.clouds import Box, area_outside, minimum_box, object_cloud
from bimanual.transfer.quality import TransferScene


@pytest.fixture(scope="module")
def scene():
    return TransferScene(catalogue_object("cookie_box"), points=800, seed=0)


def grasp_of(hand, object_T_hand, joints=None, contacts=None):
    joints = joints or hand.preshape(hand.spec.reference_posture)
    contacts = contacts or [{"position": [0.0275, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0]},
                            {"position": [-0.0275, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]},
                            {"position": [0.0, 0.0, 0.105], "normal": [0.0, 0.0, -1.0]},
                            {"position": [0.0, 0.08, 0.0], "normal": [0.0, -1.0, 0.0]}]
    return StoredGrasp(object_T_hand=object_T_hand.tolist(), joints=joints, contacts=contacts)


def test_the_object_cloud_is_even_and_on_the_surface():
    target = catalogue_object("cookie_box")
    points, normals = object_cloud(target.mesh, 1000, seed=0)
    assert len(points) == 1000
    _, gaps, _ = target.mesh.nearest.on_surface(points)
    assert gaps.max() < 1e-9 and np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    # even: the nearest-neighbour spacing varies little (a uniform random sample would not)
    spacing = np.sort(np.linalg.norm(points[:, None] - points[None], axis=2), axis=1)[:, 1]
    assert spacing.min() > 0.3 * np.median(spacing)


def test_the_minimum_box_holds_the_hand_and_beats_its_axis_box():
    hand = hand_model("allegro_right")
    vertices = hand.surface_vertices(np.eye(4), hand.configuration(hand.preshape("open")))
    box = minimum_box(vertices)
    assert box.contains(vertices, margin=1e-9).all()
    axis_box = np.ptp(vertices, axis=0).prod()                     # in the hand frame
    assert box.volume <= axis_box * (1 + 1e-9)
    rotation = box.object_T_box[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)


def test_tq_np_is_the_share_of_points_outside_the_box(scene):
    """Against a plain point-in-box test: the box's corners triangulated (Delaunay), every
    point located in it."""
    hand = hand_model("panda_gripper")
    object_T_hand = np.eye(4)
    object_T_hand[:3, 3] = [0.0, 0.0, 0.04]
    quality = scene.quality(hand, grasp_of(hand, object_T_hand))
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * quality.box.extents / 2
    corners = corners @ quality.box.object_T_box[:3, :3].T + quality.box.object_T_box[:3, 3]
    outside = Delaunay(corners).find_simplex(scene.points) < 0
    assert quality.tq_np == pytest.approx(outside.mean(), abs=1.5 / len(scene.points))   # boundary points aside
    assert 0 < quality.tq_np < 1


def test_tq_mq_is_one_far_away_and_falls_when_the_hand_envelops_the_object(scene):
    hand = hand_model("allegro_right")
    far = np.eye(4)
    far[:3, 3] = [1.0, 1.0, 1.0]
    distant = scene.quality(hand, grasp_of(hand, far))
    assert distant.tq_mq == pytest.approx(1.0) and distant.tq_np == 1.0 and distant.tq_sa == pytest.approx(1.0)
    joints = hand.preshape("wide")
    own_box = minimum_box(hand.surface_vertices(np.eye(4), hand.configuration(joints)))
    # turn and move the hand so that its box, shortest side along z, caps the box's bottom end
    # (an end: a box that left strips of the sides free would leave Q as it is)
    wanted = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], dtype=float)     # box axes -> z, x, y of the object
    around = np.eye(4)
    around[:3, :3] = wanted @ own_box.object_T_box[:3, :3].T
    around[:3, 3] = np.array([0.0, 0.0, -0.105]) - around[:3, :3] @ own_box.object_T_box[:3, 3]
    enveloped = scene.quality(hand, grasp_of(hand, around, joints))
    assert enveloped.tq_np < 0.8 and enveloped.tq_mq < 0.9 and enveloped.tq_sa < 0.8


def test_q_p_is_the_epsilon_of_the_free_points_hull():
    """Q of the free points' OWS equals qhull's epsilon of all their wrenches (independent);
    200 points, whose 1,600 wrenches qhull takes seconds for (800 points: 20 s)."""
    scene = TransferScene(catalogue_object("cookie_box"), points=200, seed=0)
    free = scene.points[:, 2] > 0.02                                 # a cut through the box
    reference = epsilon_qhull(np.vstack([scene.wrenches[free].reshape(-1, 6), np.zeros((1, 6))]))
    assert scene.q_of(free) == pytest.approx(reference, rel=1e-6)
    whole = epsilon_qhull(np.vstack([scene.wrenches.reshape(-1, 6), np.zeros((1, 6))]))
    assert scene.q_g == pytest.approx(whole, rel=1e-6) and scene.q_of(free) <= scene.q_g + 1e-12


def test_the_area_outside_a_box_is_the_analytic_one():
    """A 0.1 x 0.2 x 0.3 box cut by a box that holds its part with z > 0.05: the free area is
    that of the part z < 0.05 (sides and bottom)."""
    mesh = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    cutter = Box(np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.2], [0, 0, 0, 1.0]]), np.array([1.0, 1.0, 0.3]))
    height = 0.05 + 0.15
    expected = 0.1 * 0.2 + 2 * (0.1 + 0.2) * height
    assert area_outside(mesh, cutter) == pytest.approx(expected, rel=1e-9)
    tilted = Box(np.eye(4), np.array([0.05, 0.05, 0.05]))
    assert area_outside(mesh, tilted) == pytest.approx(mesh.area, rel=1e-12)      # wholly inside: nothing cut


@pytest.mark.slow
def test_transfer_quality_command_stores_and_exports_the_four_values(tmp_path):
    """`bimanual transfer quality --json` gives one record per grasp; a second run reads them
    from the database (the same values), and `grasps export` carries them."""
    import csv
    import json
    import subprocess
    import sys

    from bimanual.db import GraspDatabase
    from bimanual.synthesis.build import build_grasps

    db = tmp_path / "g.db"
    build_grasps("panda_gripper", "cylinder_193g", str(db), 3, seed=1, workers=1)
    command = [sys.executable, "-m", "bimanual.cli", "transfer", "quality", "--db", str(db), "--hand", "panda_gripper",
               "--object", "cylinder_193g", "--points", "400", "--workers", "1", "--json"]
    first = json.loads(subprocess.run(command, capture_output=True, text=True, check=True).stdout)
    with GraspDatabase(db, create=False) as database:
        ids = [g.id for g in database.grasps("panda_gripper", "cylinder_193g")]
    assert [r["id"] for r in first] == ids
    assert all(set(r) == {"id", "TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP"} for r in first)
    assert all(0 <= r["TQ_MQ"] <= 1 and 0 < r["TQ_NP"] < 1 and 0 < r["TQ_SA"] < 1 for r in first)
    assert json.loads(subprocess.run(command, capture_output=True, text=True, check=True).stdout) == first
    output = tmp_path / "g.csv"
    subprocess.run([sys.executable, "-m", "bimanual.cli", "grasps", "export", "--db", str(db), "--hand", "panda_gripper",
                    "--object", "cylinder_193g", "--output", str(output)], check=True, capture_output=True)
    rows = list(csv.DictReader(output.open()))
    assert [float(r["TQ_NP"]) for r in rows] == pytest.approx([r["TQ_NP"] for r in first])
    bad = subprocess.run([*command[:10], "no_such_object", "--json"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1
