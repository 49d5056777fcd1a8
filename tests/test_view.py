"""The viewer in a real headless browser: a plan and a capability map rendered by Chromium
through viser, the pictures not blank, the scene's nodes on the server side."""

import json
import socket
import subprocess

import numpy as np

from bimanual.kinematics.robots import robot_setup
from bimanual.planning.pipeline import arm_plan


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _plan_document(setup) -> dict:
    """A plan document as `bimanual plan` writes it: both Panda arms at their reference joints,
    each hand at its TCP, the cookie box between them."""
    from bimanual.kinematics.hands import hand_model

    document = {"setup": setup.name, "object": "cookie_box", "task_wrench": [0, 0, -3.0, 0, 0, 0], "plan": {},
                "ranked": [{"left": 1, "right": 2, "q_alpha": 20.0, "q_alpha_left": 2.0, "q_alpha_right": 2.0,
                            "r_v": 1.0, "index_left": 0.8, "index_right": 0.8, "u_q": 0.9, "ik": "ok"}]}
    world_T_object = np.eye(4)
    world_T_object[:3, 3] = (0.5, 0.0, 0.2)
    document["world_T_object"] = world_T_object.tolist()
    for arm_name in ("left", "right"):
        arm = setup.arm(arm_name)
        q_arm = np.array([setup.instances[arm.robot].reference[i] for i in arm.q_indices])
        world_T_tcp = setup.tcp_poses(arm_name, q_arm)[0]
        hand = hand_model(arm.hand)
        grasp = {"id": 1 if arm_name == "left" else 2, "object_T_hand": (np.linalg.inv(world_T_object) @ world_T_tcp).tolist(),
                 "joints": hand.joint_values(hand.configuration({})),
                 "contacts": [{"position": [0.0, 0.0, 0.1], "normal": [0.0, 0.0, -1.0], "link": "x", "force_limit": 10.0}]}
        document["plan"][arm_name] = arm_plan(setup, arm_name, hand, grasp, world_T_tcp, q_arm)
    return document


def _check_picture(image: np.ndarray) -> None:
    assert image.ndim == 3 and image.shape[2] == 3
    assert image.std() > 10, "the rendered view is blank"
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50


def test_a_plan_is_rendered_in_headless_chromium_with_its_nodes(tmp_path):
    from bimanual.view.server import Viewer, show_plan

    setup = robot_setup("two_pandas")
    document = _plan_document(setup)
    viewer = Viewer(port=free_port())
    try:
        show_plan(viewer, document, None)
        image = viewer.screenshot(tmp_path / "plan.png", 640, 400)
        names = set(viewer.nodes)
    finally:
        viewer.stop()
    _check_picture(image)
    assert (tmp_path / "plan.png").stat().st_size > 1000
    for prefix in ("/plan/robot/", "/plan/hands/left/", "/plan/hands/right/", "/plan/contacts/left/",
                   "/plan/contacts/right/"):
        assert any(n.startswith(prefix) for n in names), prefix
    assert {"/plan/object", "/plan/table", "/plan/task_wrench"} <= names
    robot_links = [n for n in names if n.startswith("/plan/robot/")]
    assert len(robot_links) >= 2 * 8


def test_a_capability_map_is_rendered_with_its_voxels(tmp_path):
    from bimanual.reachability.build import build_map
    from bimanual.reachability.maps import ReachabilityMap
    from bimanual.view.server import Viewer, show_map

    small_map_file = tmp_path / "baxter_left.h5"
    build_map("baxter", "left", small_map_file, voxel=0.1, directions=40, rolls=8, samples=50_000,
              batch_size=50_000, workers=1, self_collision=False)
    viewer = Viewer(port=free_port())
    try:
        show_map(viewer, str(small_map_file))
        voxels = viewer.nodes["/map/voxels"]
        shown = len(voxels.points)
        image = viewer.screenshot(tmp_path / "map.png", 640, 400)
    finally:
        viewer.stop()
    _check_picture(image)
    # the reached voxels at or below the starting cut (y halfway), counted from the map itself
    reach = ReachabilityMap.load(small_map_file)
    centres = reach.grid.center_of(np.flatnonzero(reach.voxel_index() > 0))
    middle = (centres[:, 1].min() + centres[:, 1].max()) / 2
    assert shown == int((centres[:, 1] <= middle + 1e-9).sum()) > 0


def test_a_plan_of_another_setup_is_a_one_line_error(tmp_path):
    document = _plan_document(robot_setup("two_pandas"))
    document["setup"] = "baxter"
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(document))
    result = subprocess.run(["bimanual", "view", str(path), "--screenshot", str(tmp_path / "x.png"),
                             "--port", str(free_port())], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert "another setup" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()


def test_the_planner_does_not_import_viser():
    result = subprocess.run(["python", "-c", "import sys, bimanual.cli, bimanual.planning.pipeline, bimanual.viz; "
                             "print('viser' in sys.modules)"], capture_output=True, text=True, timeout=120)
    assert result.stdout.strip() == "False"
