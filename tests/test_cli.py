"""The `bimanual quality` command, run as a user runs it (a real subprocess)."""

import json
import subprocess
import sys

import pytest

from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.epsilon import epsilon_qhull
from bimanual.grasp.wrench_space import GraspWrenchSpace
from conftest import q_alpha_linear_program


def run(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", *args], capture_output=True, text=True)
    if check:
        assert result.returncode == 0, result.stderr
    return result


def write(tmp_path, payload, name="grasp.json"):
    path = tmp_path / name
    path.write_text(payload if isinstance(payload, str) else json.dumps(payload))
    return str(path)


TRIPOD = {
    "contacts": [
        {"position": [0.03, 0.0, 0.0], "normal": [-1, 0, 0.1], "actuator": 0},
        {"position": [-0.015, 0.026, 0.0], "normal": [0.5, -0.866, 0.1], "actuator": 1},
        {"position": [-0.015, -0.026, 0.0], "normal": [0.5, 0.866, -0.1], "actuator": 1},
        {"position": [0.0, 0.0, -0.03], "normal": [0, 0.1, 1], "actuator": 2},
    ],
    "friction": 0.5, "torque_scale": 0.04, "cone_edges": 6,
    "force_limits": [2.0, 1.0, 1.0, 3.0], "direction": [0, 0, 1, 0, 0, 0],
}


def tripod_contacts():
    return ContactSet.create([c["position"] for c in TRIPOD["contacts"]], [c["normal"] for c in TRIPOD["contacts"]],
                             0.5, force_limits=TRIPOD["force_limits"], actuators=[0, 1, 1, 2], torque_scale=0.04)


@pytest.mark.slow
def test_json_report_against_independent_references(tmp_path):
    report = json.loads(run("quality", write(tmp_path, TRIPOD), "--json").stdout)
    contacts = tripod_contacts()
    for kind in "SFU":
        space = GraspWrenchSpace(contacts, kind, 6)
        assert report["epsilon"][kind] == pytest.approx(epsilon_qhull(space.explicit_points()), abs=1e-9)
        assert report["q_alpha"][kind] == pytest.approx(q_alpha_linear_program(space, [0, 0, 1, 0, 0, 0]), rel=1e-7)
    assert report["force_closure"] is True
    assert {"Q_A1", "Q_A2", "Q_A3", "Q_B1", "Q_B3", "Q_C1", "Q_C2"} <= set(report["metrics"])
    assert report["torque_scale"] == 0.04


@pytest.mark.slow
def test_q_c3_with_a_wrench_and_the_ows_relative_quality_with_an_object(tmp_path):
    """Q_C3 of a side pinch is mu / (m g) (friction carries the weight; the vertical is a cone
    edge of the 4-edge cones here); Q-alpha - Q-alpha_OWS against an LP over the object's
    surface wrenches written out in the test."""
    import numpy as np

    from bimanual.geometry.objects import catalogue_object
    from conftest import point_set_q_alpha_linear_program

    weight = 0.193 * 9.80665
    pinch = {"contacts": [{"position": [-0.025, 0, 0], "normal": [1, 0, 0]},
                          {"position": [0.025, 0, 0], "normal": [-1, 0, 0]}],
             "friction": 0.5, "cone_edges": 4, "wrench": [0, 0, -weight, 0, 0, 0]}
    report = json.loads(run("quality", write(tmp_path, pinch), "--json").stdout)
    assert report["metrics"]["Q_C3"] == pytest.approx(0.5 / weight, rel=1e-9)
    with_object = {**TRIPOD, "object": "cylinder_464g"}
    report = json.loads(run("quality", write(tmp_path, with_object), "--json").stdout)
    target = catalogue_object("cylinder_464g")
    points, normals = target.surface_samples(2000)
    lever = points - np.zeros(3)
    wrenches = np.hstack([normals, np.cross(lever, normals) / 0.04])
    ows = point_set_q_alpha_linear_program(wrenches, [0, 0, 1, 0, 0, 0])
    assert report["q_alpha_ows"] == pytest.approx(ows, rel=1e-7)
    for kind in "SFU":
        assert report["q_alpha_relative"][kind] == pytest.approx(report["q_alpha"][kind] - ows, rel=1e-7)
    assert "- Q-a_OWS" in run("quality", write(tmp_path, with_object)).stdout


@pytest.mark.slow
def test_a_list_gives_a_list_in_order_and_one_contact_is_valid(tmp_path):
    one = {"contacts": [{"position": [0, 0, -0.05], "normal": [0, 0, 1]}], "friction": 0.3}
    reports = json.loads(run("quality", write(tmp_path, [TRIPOD, one]), "--json").stdout)
    assert len(reports) == 2 and reports[0]["force_closure"] and not reports[1]["force_closure"]
    assert reports[1]["epsilon"] == {"S": 0.0, "F": 0.0, "U": 0.0}
    assert reports[1]["torque_scale"] == pytest.approx(0.05)


@pytest.mark.slow
def test_the_bundled_example_and_the_table(tmp_path):
    table = run("quality").stdout
    assert "force closure: yes" in table and "GWS_U" in table and "Q-alpha" in table
    assert "Q_A1" in run("quality", write(tmp_path, TRIPOD)).stdout


@pytest.mark.slow
@pytest.mark.parametrize("payload, message", [
    ("{not json", "not valid JSON"),
    ({"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 0]}], "friction": 0.5}, "zero vector"),
    ({"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 1]}], "friction": -0.5}, "friction"),
    ('{"contacts": [{"position": [0, NaN, 0], "normal": [0, 0, 1]}], "friction": 0.5}', "NaN"),
    ({"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 1]}]}, "friction"),
    ({"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 1]}], "friction": 0.5, "direction": [0] * 6}, "zero"),
    ({"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 1]}], "friction": 0.5, "frictoin": 1}, "unknown key"),
    ({"contacts": [], "friction": 0.5}, "non-empty"),
    ([], "empty list"),
])
def test_bad_input_gives_one_line_and_a_non_zero_exit(tmp_path, payload, message):
    result = run("quality", write(tmp_path, payload), check=False)
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.stderr


@pytest.mark.slow
def test_missing_file(tmp_path):
    result = run("quality", str(tmp_path / "nope.json"), check=False)
    assert result.returncode != 0 and "no such file" in result.stderr


@pytest.mark.slow
def test_help_states_the_default_torque_scale_and_heavy_libraries_stay_unloaded():
    assert "torque_scale rho = the largest" in run("quality", "--help").stdout
    probe = ("import sys; from bimanual.cli import main; main(['quality', '--json']); "
             "print([m for m in ('pinocchio', 'open3d', 'fcl', 'trimesh', 'h5py') if m in sys.modules])")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.strip().endswith("[]")


def test_every_subpackage_is_packaged():
    """An installed bimanual has every package of the source tree (a missing entry in
    pyproject.toml passes the tests run from the repository but breaks `pip install .`)."""
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(path.parent.relative_to(root).parts) for path in (root / "bimanual").rglob("__init__.py")}
    assert found <= listed, f"add {sorted(found - listed)} to [tool.setuptools] packages"


@pytest.mark.parametrize("command", [
    ["grasps", "export", "--db", "g.db", "--hand", "h", "--object", "o", "--output", "{missing}/g.json"],
    ["grasps", "export", "--db", "g.db", "--hand", "h", "--object", "o", "--output", "{folder}"],
    ["grasps", "export", "--db", "g.db", "--hand", "h", "--object", "o", "--output", "{folder}/g.txt"],
    ["grasps", "stats", "--db", "g.db", "--plot", "{folder}/m.gif"],
    ["grasps", "stats", "--db", "g.db", "--plot", "{missing}/m.png"],
    ["maps", "build", "--setup", "baxter", "--arm", "left", "--output", "{missing}/m.h5"],
    ["maps", "build", "--robot", "baxter", "--arm", "left", "--output", "{folder}/m.txt"],
    ["maps", "query", "m.h5", "p.npy", "--output", "{folder}/q.csv"],
    ["maps", "fuse", "a.h5", "b.h5", "--grasp-left", "l.json", "--grasp-right", "r.json", "--output", "{folder}"],
    ["maps", "plot", "m.h5", "--output", "{folder}/m.h5"],
    ["maps", "export", "m.h5", "--reuleaux", "{missing}/r.h5"],
    ["plan", "--setup", "two_pandas", "--object", "cookie_box", "--output", "{missing}/p.json"],
    ["plan", "--setup", "two_pandas", "--object", "cookie_box", "--picture", "{folder}/p.bmpx"],
    ["transfer", "plan", "--setup", "two_pandas", "--object", "cookie_box", "--from", "left", "--output",
     "{folder}/t.png"],
])
def test_an_output_that_cannot_be_written_is_refused_before_any_work(command, tmp_path, capsys):
    """A missing folder, a folder, a suffix the command does not write: one line and exit 2
    from the command line's check, before the command opens anything (its inputs here do not
    even exist), and nothing written."""
    from bimanual.cli import main

    arguments = [part.format(missing=tmp_path / "no such folder", folder=tmp_path) for part in command]
    assert main(arguments) == 2
    message = capsys.readouterr().err.strip()
    assert message.startswith("bimanual: error: --") and len(message.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", [
    ["grasps", "build", "--hand", "panda_gripper", "--object", "cookie_box", "--db", "g.db", "--grasps", "5",
     "--batch", "0"],
    ["grasps", "build", "--hand", "panda_gripper", "--object", "cookie_box", "--db", "g.db", "--grasps", "5",
     "--batch", "-5"],
    ["grasps", "build", "--hand", "panda_gripper", "--object", "cookie_box", "--db", "g.db", "--grasps", "5",
     "--seed", "-1"],
    ["grasps", "build", "--hand", "panda_gripper", "--object", "cookie_box", "--db", "g.db", "--grasps", "5",
     "--delta", "inf"],
    ["maps", "build", "--robot", "baxter", "--arm", "left", "--output", "m.h5", "--voxel", "inf"],
    ["maps", "build", "--robot", "baxter", "--arm", "left", "--output", "m.h5", "--voxel", "0.0005"],
    ["maps", "build", "--robot", "baxter", "--arm", "left", "--output", "m.h5", "--directions", "1000000"],
    ["maps", "build", "--robot", "baxter", "--arm", "left", "--output", "m.h5", "--plain-batches", "-1"],
    ["maps", "plot", "m.h5", "--slices", "0"],
    ["maps", "check", "m.h5", "--poses", "0"],
    ["transfer", "quality", "--db", "g.db", "--hand", "h", "--object", "o", "--points", str(10**12)],
    ["plan", "--setup", "two_pandas", "--object", "cookie_box", "--safety", "nan"],
    ["view", "--port", "-1"],
    ["view", "--port", "99999"],
])
def test_a_number_out_of_range_is_refused_in_one_line(command, tmp_path, capsys, monkeypatch):
    from bimanual.cli import main

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as stopped:
        main(command)
    assert stopped.value.code == 2
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1 and "error: argument --" in message and "must be" in message
    assert list(tmp_path.iterdir()) == []


def test_a_negative_first_value_is_a_value_not_an_option():
    from bimanual.cli import _negative_values_joined, build_parser

    argv = ["plan", "--setup", "two_pandas", "--object", "cookie_box", "--object-pose", "-0.5,0,0.1,0,0,0",
            "--task-wrench", "-1,0,-29.4,0,0,0"]
    args = build_parser().parse_args(_negative_values_joined(argv))
    assert args.object_pose == "-0.5,0,0.1,0,0,0" and args.task_wrench == "-1,0,-29.4,0,0,0"


def test_a_map_the_machine_cannot_hold_is_refused_with_its_size(tmp_path, capsys):
    from bimanual.cli import main

    output = tmp_path / "m.h5"
    assert main(["maps", "build", "--robot", "baxter", "--arm", "left", "--output", str(output), "--voxel", "0.002",
                 "--directions", "5000"]) == 2
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1 and "GiB" in message and not output.exists()


@pytest.mark.parametrize("content", [b"\xff\xfe{\"contacts\": []}", b"[" * 100_000 + b"]" * 100_000,
                                     b'{"contacts": [{"position": "a", "normal": [0, 0, 1]}]}'])
def test_undecodable_or_hostile_json_is_refused_in_one_line(content, tmp_path, capsys):
    """Not UTF-8, nested 100,000 deep, strings for numbers: as a contact set, as a hand's
    limits and as an object pose (read before any model is loaded), one line and exit 2."""
    from bimanual.cli import main

    path = tmp_path / "hostile.json"
    path.write_bytes(content)
    for command in (["quality", str(path)],
                    ["plan", "--setup", "two_pandas", "--object", "cookie_box", "--hand-limits", str(path)],
                    ["plan", "--setup", "two_pandas", "--object", "cookie_box", "--object-pose", str(path)],
                    ["plan", "--setup", "two_pandas", "--object", "cookie_box", "--hand-left", str(path)]):
        assert main(command) == 2, command
        message = capsys.readouterr().err.strip()
        assert message.startswith("bimanual: error:") and len(message.splitlines()) == 1, message


@pytest.mark.parametrize("host", ["256.1.1.1", "10.255.255.254"])
def test_a_viewer_address_that_cannot_be_served_is_refused_at_once(host, tmp_path, capsys):
    from bimanual.cli import main

    plan = tmp_path / "plan.json"
    plan.write_text("{}")
    assert main(["view", str(plan), "--host", host, "--port", "8765"]) == 2
    message = capsys.readouterr().err.strip()
    assert "cannot serve on" in message and len(message.splitlines()) == 1


def test_the_readmes_analysis_example_runs_as_written(capsys):
    """The README's first Python example, run as it is written there."""
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    example = re.findall(r"```python\n(.*?)```", readme, re.S)[0]
    exec(compile(example, "README.md", "exec"), {})
    printed = capsys.readouterr().out
    assert printed.startswith("Q-epsilon") and "holds" in printed


def test_a_file_system_refusal_is_one_line(tmp_path, capsys, monkeypatch):
    """The disk says no while an output is written (here: no room for its temporary file):
    one line naming the file, exit 2, no traceback, and no output left behind."""
    import errno
    import tempfile

    import numpy as np

    from bimanual.cli import main
    from bimanual.kinematics.robots import robot_setup
    from bimanual.reachability.build import arm_identity
    from bimanual.reachability.grid import OrientationBins, VoxelGrid
    from bimanual.reachability.maps import ReachabilityMap

    source = tmp_path / "tiny.h5"
    ReachabilityMap.empty(arm_identity(robot_setup("baxter"), "left"), VoxelGrid(np.zeros(3), 0.5, (2, 2, 2)),
                          OrientationBins(4, 2)).save(source)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "out.h5"))

    monkeypatch.setattr(tempfile, "mkstemp", full)
    assert main(["maps", "export", str(source), "--reuleaux", str(tmp_path / "out.h5")]) == 2
    message = capsys.readouterr().err.strip()
    assert message == f"bimanual: error: {tmp_path / 'out.h5'}: No space left on device"
    assert not (tmp_path / "out.h5").exists()
