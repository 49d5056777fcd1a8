"""Random bytes, random JSON, random numbers and random command lines (1,000 draws in all):
every one ends as an answer or as a one-line error (exit 2), never as a traceback."""

import json
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bimanual.errors import BimanualError

JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(
                        st.sampled_from(["contacts", "position", "normal", "friction", "cone_edges", "actuator",
                                         "force_limit", "direction", "center_of_mass", "torque_scale", "x"]),
                        inner, max_size=5), max_leaves=30)
CONTACT = st.fixed_dictionaries({"position": st.lists(st.floats(), min_size=3, max_size=3),
                                 "normal": st.lists(st.floats(), min_size=3, max_size=3)},
                                optional={"actuator": st.integers(), "friction": st.floats(),
                                          "force_limit": st.floats()})
CONTACT_SET = st.fixed_dictionaries({"contacts": st.lists(CONTACT, min_size=1, max_size=4)},
                                    optional={"friction": st.floats(), "cone_edges": st.integers(),
                                              "direction": st.lists(st.floats(), min_size=6, max_size=6)})


def quality_of(content: bytes, capsys) -> None:
    from bimanual.cli import main

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "set.json"
        path.write_bytes(content)
        code = main(["quality", str(path), "--json"])
    captured = capsys.readouterr()
    assert code in (0, 2)
    if code == 2:
        assert len(captured.err.strip().splitlines()) == 1 and captured.err.startswith("bimanual: error:")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(content=st.binary(max_size=200))
def test_random_bytes_as_a_contact_set(content, capsys):
    quality_of(content, capsys)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(document=JSON | CONTACT_SET)
def test_random_json_as_a_contact_set(document, capsys):
    quality_of(json.dumps(document, allow_nan=True).encode(), capsys)


@settings(max_examples=250, deadline=None)
@given(st.text(max_size=40) | st.lists(st.floats() | st.integers(), max_size=8).map(
    lambda values: ",".join(str(v) for v in values)))
def test_random_text_as_an_object_pose(text):
    from bimanual.cli.common import pose_from_text

    try:
        pose = pose_from_text(text)
    except BimanualError as error:
        assert "\n" not in str(error)
    else:
        assert pose.shape == (4, 4)


COMMANDS = [["quality"], ["grasps", "build"], ["grasps", "export"], ["maps", "build"], ["maps", "query"],
            ["maps", "fuse"], ["plan"], ["transfer", "plan"], ["view"], ["human", "grasp"]]
OPTIONS = ["--voxel", "--batch", "--seed", "--grasps", "--points", "--port", "--safety", "--top", "--directions",
           "--object-pose", "--task-wrench", "--weights", "--output", "--json", "--setup", "--object", "--hand"]


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(COMMANDS), st.lists(st.sampled_from(OPTIONS) | st.text(max_size=6) | st.floats().map(str)
                                           | st.integers().map(str), max_size=8))
def test_random_command_lines_parse_or_exit_2(command, tokens):
    from bimanual.cli import _negative_values_joined, build_parser

    try:
        build_parser().parse_args(_negative_values_joined([*command, *tokens]))
    except SystemExit as stop:
        assert stop.code in (0, 2)


@pytest.fixture(scope="module")
def tiny_map(tmp_path_factory):
    """An empty map of Baxter's left arm, 2 x 2 x 2 voxels (nothing built)."""
    import numpy as np

    from bimanual.kinematics.robots import robot_setup
    from bimanual.reachability.build import arm_identity
    from bimanual.reachability.grid import OrientationBins, VoxelGrid
    from bimanual.reachability.maps import ReachabilityMap

    path = tmp_path_factory.mktemp("map") / "tiny.h5"
    ReachabilityMap.empty(arm_identity(robot_setup("baxter"), "left"), VoxelGrid(np.zeros(3), 0.5, (2, 2, 2)),
                          OrientationBins(4, 2)).save(path)
    return path


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(document=JSON | st.lists(st.lists(st.lists(st.floats(), min_size=4, max_size=4), min_size=4, max_size=4),
                                max_size=3))
def test_random_json_as_the_poses_of_a_map_query(document, tiny_map, capsys):
    from bimanual.cli import main

    with tempfile.TemporaryDirectory() as folder:
        poses = Path(folder) / "poses.json"
        poses.write_text(json.dumps(document))
        code = main(["maps", "query", str(tiny_map), str(poses), "--output", str(Path(folder) / "q.json")])
    captured = capsys.readouterr()
    assert code in (0, 2)
    if code == 2:
        assert len(captured.err.strip().splitlines()) == 1
