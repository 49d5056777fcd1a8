"""The viewer in a real headless browser: a plan and a capability map rendered by Chromium
through viser, the pictures not blank, the scene's nodes on the server side."""

import json
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bimanual.db import StoredGrasp
from bimanual.kinematics.robots import robot_setup
from bimanual.planning.shared import arm_plan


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
        grasp = StoredGrasp(id=1 if arm_name == "left" else 2,
                            object_T_hand=(np.linalg.inv(world_T_object) @ world_T_tcp).tolist(),
                            joints=hand.joint_values(hand.configuration({})),
                            contacts=[{"position": [0.0, 0.0, 0.1], "normal": [0.0, 0.0, -1.0], "link": "x",
                                       "force_limit": 10.0}])
        document["plan"][arm_name] = arm_plan(setup, arm_name, hand, grasp, world_T_tcp, q_arm).to_json()
    return document


def _check_picture(image: np.ndarray) -> None:
    assert image.ndim == 3 and image.shape[2] == 3
    assert image.std() > 10, "the rendered view is blank"
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50


@pytest.mark.slow
def test_a_plan_is_rendered_in_headless_chromium_with_its_nodes(tmp_path):
    from bimanual.view.server import Viewer, show_plan

    import tempfile

    setup = robot_setup("two_pandas")
    document = _plan_document(setup)
    browser_folders = set(Path(tempfile.gettempdir()).glob("org.chromium.Chromium.*"))
    viewer = Viewer(port=free_port())
    try:
        show_plan(viewer, document, None)
        image = viewer.screenshot(tmp_path / "plan.png", 640, 400)
        names = set(viewer.nodes)
    finally:
        viewer.stop()
    assert set(Path(tempfile.gettempdir()).glob("org.chromium.Chromium.*")) <= browser_folders   # none left behind
    _check_picture(image)
    assert (tmp_path / "plan.png").stat().st_size > 1000
    for prefix in ("/plan/robot/", "/plan/hands/left/", "/plan/hands/right/", "/plan/contacts/left/",
                   "/plan/contacts/right/"):
        assert any(n.startswith(prefix) for n in names), prefix
    assert {"/plan/object", "/plan/table", "/plan/task_wrench"} <= names
    robot_links = [n for n in names if n.startswith("/plan/robot/")]
    assert len(robot_links) >= 2 * 8


@pytest.mark.slow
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


@pytest.mark.slow
def test_a_plan_of_another_setup_is_a_one_line_error(tmp_path):
    document = _plan_document(robot_setup("two_pandas"))
    document["setup"] = "baxter"
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(document))
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "view", str(path), "--screenshot", str(tmp_path / "x.png"),
                             "--port", str(free_port())], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert "another setup" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()


@pytest.mark.slow
def test_the_planner_does_not_import_viser():
    result = subprocess.run([sys.executable, "-c", "import sys, bimanual.cli, bimanual.planning.pipeline, bimanual.viz; "
                             "print('viser' in sys.modules)"], capture_output=True, text=True, timeout=120)
    assert result.stdout.strip() == "False"


def _urdf_link_poses(urdf: str, joints: dict[str, float]) -> dict[str, tuple[np.ndarray, list]]:
    """Forward kinematics read from the URDF's XML alone (not pinocchio): {link: (base_T_link,
    [(visual origin, mesh file, scale)])} for the links reached from the root through fixed and
    revolute joints (values {joint: rad}, absent ones 0)."""
    import xml.etree.ElementTree as ElementTree

    from scipy.spatial.transform import Rotation

    def origin(element) -> np.ndarray:
        pose = np.eye(4)
        if element is not None:
            pose[:3, :3] = Rotation.from_euler("xyz", [float(v) for v in element.get("rpy", "0 0 0").split()]).as_matrix()
            pose[:3, 3] = [float(v) for v in element.get("xyz", "0 0 0").split()]
        return pose

    root = ElementTree.parse(urdf).getroot()
    visuals = {}
    for link in root.findall("link"):
        visuals[link.get("name")] = [(origin(v.find("origin")), v.find("geometry/mesh").get("filename"),
                                      [float(s) for s in (v.find("geometry/mesh").get("scale") or "1 1 1").split()])
                                     for v in link.findall("visual") if v.find("geometry/mesh") is not None]
    children = {}
    for joint in root.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(joint)
    base = (set(visuals) - {j.find("child").get("link") for j in root.findall("joint")}).pop()
    poses, stack = {base: (np.eye(4), visuals[base])}, [base]
    while stack:
        parent = stack.pop()
        for joint in children.get(parent, []):
            if joint.get("type") not in ("fixed", "revolute", "continuous"):
                continue
            motion = np.eye(4)
            if joint.get("type") != "fixed":
                axis = np.array([float(v) for v in joint.find("axis").get("xyz").split()])
                motion[:3, :3] = Rotation.from_rotvec(axis * joints.get(joint.get("name"), 0.0)).as_matrix()
            child = joint.find("child").get("link")
            poses[child] = (poses[parent][0] @ origin(joint.find("origin")) @ motion, visuals.get(child, []))
            stack.append(child)
    return poses


def test_the_drawn_robot_links_are_where_the_urdf_puts_them():
    """Each drawn Panda link (pinocchio FK of the plan's joints) against the link's mesh placed
    by a forward kinematics computed from the URDF's XML in this test."""
    import trimesh

    from bimanual.kinematics.models import load_robot
    from bimanual.view.scene import plan_parts

    setup = robot_setup("two_pandas")
    document = _plan_document(setup)
    drawn = {p.name: p for p in plan_parts(document)}
    share = load_robot("panda").urdf.split("/robots/")[0]
    checked = 0
    for arm_name in ("left", "right"):
        instance_name = setup.arm(arm_name).robot
        instance = setup.instances[instance_name]
        joints = document["plan"][arm_name]["arm_joints"]
        assert any(abs(v) > 0.1 for v in joints.values())
        for link, (base_T_link, visuals) in _urdf_link_poses(load_robot("panda").urdf, joints).items():
            for k, (link_T_visual, filename, scale) in enumerate(visuals):
                mesh = trimesh.load(filename.replace("package://example-robot-data", share), force="mesh")
                mesh.apply_scale(scale)
                world_T_visual = instance.world_T_base @ base_T_link @ link_T_visual
                expected = np.asarray(mesh.vertices) @ world_T_visual[:3, :3].T + world_T_visual[:3, 3]
                np.testing.assert_allclose(drawn[f"robot/{instance_name}/{link}_{k}"].vertices, expected, atol=1e-9)
                checked += 1
    assert checked >= 2 * 9                                  # links 0-7 and the hand of each arm


@pytest.mark.slow
def test_a_fused_map_is_drawn_over_the_first_map(tmp_path):
    """--fused-with: the red cells are the voxels of the seeds' per-voxel constrained fusion."""
    from bimanual.reachability.build import build_map
    from bimanual.reachability.fusion import fuse_per_voxel
    from bimanual.view.server import Viewer, show_map

    from test_reachability import facing_hands

    maps = [build_map("baxter", arm, tmp_path / f"{arm}.h5", voxel=0.1, directions=40, rolls=8, samples=200_000,
                      batch_size=50_000, workers=1, self_collision=False) for arm in ("left", "right")]
    hands = facing_hands()
    reference = fuse_per_voxel(*maps, *hands, "constrained")
    viewer = Viewer(port=free_port())
    try:
        show_map(viewer, str(tmp_path / "left.h5"), str(tmp_path / "right.h5"), hands)
        fused = np.asarray(viewer.nodes["/map/fused"].points, dtype=float)
        image = viewer.screenshot(tmp_path / "fused.png", 640, 400)
        everything = len(viewer.nodes["/map/voxels"].points)
        for axis in "xyz":                                   # the cuts opened fully: every reached voxel
            viewer.controls[f"cut {axis} (m)"].value = viewer.controls[f"cut {axis} (m)"].max
        opened = len(viewer.nodes["/map/voxels"].points)
    finally:
        viewer.stop()
    _check_picture(image)
    expected = maps[0].grid.center_of(np.flatnonzero(reference))
    assert len(expected) > 0
    np.testing.assert_allclose(fused[np.lexsort(fused.T)], expected[np.lexsort(expected.T)], atol=1e-3)  # viser sends float16
    assert opened == int((maps[0].voxel_index() > 0).sum()) > everything


@pytest.mark.slow
def test_a_grasp_database_is_browsed_grasp_by_grasp(tmp_path):
    """--db: the chosen grasp's hand and one cone per stored contact; the slider moves to the next."""
    from bimanual.db import GraspDatabase
    from bimanual.kinematics.hands import hand_model
    from bimanual.synthesis.build import build_grasps
    from bimanual.view.server import Viewer, show_database

    db = tmp_path / "grasps.db"
    build_grasps("panda_gripper", "cookie_box", str(db), 3, seed=1, workers=1)
    with GraspDatabase(str(db), create=False) as database:
        grasps = database.grasps("panda_gripper", "cookie_box")
    assert len(grasps) >= 2
    hand_geometries = len(hand_model("panda_gripper").geometries)
    viewer = Viewer(port=free_port())
    try:
        show_database(viewer, str(db), "panda_gripper", "cookie_box")
        image = viewer.screenshot(tmp_path / "db.png", 640, 400)
        seen = []
        for k, grasp in enumerate(grasps):
            viewer.controls["grasp"].value = k
            names = set(viewer.nodes)
            seen.append(names)
            assert sum(n.startswith("/grasps/contacts/") for n in names) == len(grasp.contacts)
            assert sum(n.startswith("/grasps/hand/") for n in names) == hand_geometries
            assert "/grasps/object" in names
    finally:
        viewer.stop()
    _check_picture(image)


@pytest.mark.slow
def test_ctrl_c_ends_the_viewer_cleanly(tmp_path):
    """SIGINT once the page is served: exit 0, the port free again."""
    import signal
    import urllib.request

    from bimanual.reachability.build import build_map

    build_map("baxter", "left", tmp_path / "left.h5", voxel=0.1, directions=40, rolls=8, samples=20_000,
              batch_size=20_000, workers=1, self_collision=False)
    port = free_port()
    # SIGINT at its default in the viewer even when the suite itself runs with it ignored (a
    # job started with `&` by a non-interactive shell inherits SIG_IGN, and Python keeps it)
    process = subprocess.Popen([sys.executable, "-m", "bimanual.cli", "view", "--map", str(tmp_path / "left.h5"), "--port", str(port)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert process.stdout.readline().startswith(f"viewer at http://127.0.0.1:{port}")
        assert urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30).status == 200
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert "viewer stopped" in out
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))                          # nothing listens there any more


@pytest.mark.slow
def test_human_grasps_of_a_database_are_drawn_with_the_myohand_bones(tmp_path):
    from bimanual.human.build import build_human_grasps
    from bimanual.view.server import Viewer, show_database

    db = tmp_path / "human.db"
    build_human_grasps("cylinder_193g", str(db), 1)
    viewer = Viewer(port=free_port())
    try:
        show_database(viewer, str(db), "myohand", "cylinder_193g")
        names = set(viewer.nodes)
        image = viewer.screenshot(tmp_path / "human.png", 640, 400)
    finally:
        viewer.stop()
    _check_picture(image)
    assert sum(n.startswith("/grasps/hand/") for n in names) >= 19          # carpals, metacarpals, phalanges
    assert any(n.startswith("/grasps/contacts/") for n in names) and "/grasps/object" in names
