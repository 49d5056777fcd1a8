"""Builds on a real Ray cluster: a head with two worker CPUs started by these tests on
127.0.0.1, with token authentication. The same grasps, the same map bit for bit and the same
transfer qualities as local builds; a worker killed during a build and a driver killed and
rerun lose nothing, duplicate nothing and leave no process behind. A join without the
cluster's token is refused in one line; the private instance's token is its own."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from bimanual.cluster import LocalHead, RayCluster

GRASP_COLUMNS = "hypothesis, hand, object, object_T_hand, joints, contacts, force_closure, metrics, parameters"


@pytest.fixture(scope="module")
def head():
    started = LocalHead(2)
    yield started
    started.stop()


@pytest.fixture
def with_head_token(head, monkeypatch):
    """This process and its subprocesses hold the head's token (RAY_AUTH_TOKEN_PATH), as a user would."""
    monkeypatch.setenv("RAY_AUTH_MODE", "token")
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", head.token_path)
    monkeypatch.delenv("RAY_AUTH_TOKEN", raising=False)


def user_environment(home: Path, token: str | None = None) -> dict[str, str]:
    """The environment of a user whose home is ``home``, with ``token`` in ~/.ray/auth_token
    (Ray's default place) or no token at all."""
    environment = {name: value for name, value in os.environ.items() if not name.startswith("RAY_AUTH")}
    home.mkdir(exist_ok=True)
    if token is not None:
        (home / ".ray").mkdir()
        (home / ".ray" / "auth_token").write_text(token)
    return environment | {"HOME": str(home), "RAY_AUTH_MODE": "token"}


def stored_rows(db) -> list[tuple]:
    with sqlite3.connect(db) as connection:
        return connection.execute(f"SELECT {GRASP_COLUMNS} FROM grasps ORDER BY hypothesis").fetchall()


@pytest.fixture(scope="module")
def local_grasps(tmp_path_factory):
    """A local build (one process) of 24 Panda grasps on the cookie box, seed 7."""
    from bimanual.synthesis.build import build_grasps

    db = tmp_path_factory.mktemp("local") / "grasps.db"
    build_grasps("panda_gripper", "cookie_box", str(db), 24, seed=7, workers=1, batch=4)
    return db


def grasps_command(db, *extra) -> list[str]:
    return [sys.executable, "-m", "bimanual.cli", "grasps", "build", "--hand", "panda_gripper", "--object", "cookie_box",
            "--grasps", "24",
            "--seed", "7", "--batch", "4", "--db", str(db), *extra]


def processes() -> dict[int, dict]:
    """Every live process: {pid: {ppid, session, name}} (zombies left out)."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as file:
                stat = file.read()
            with open(f"/proc/{entry}/cmdline", "rb") as file:
                name = file.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if fields[0] != "Z":
            found[int(entry)] = {"ppid": int(fields[1]), "session": int(fields[3]), "name": name}
    return found


def wait_for_hypotheses(db, count: int, process, timeout: float = 300.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.stderr.read()
        if os.path.exists(db):
            try:
                with sqlite3.connect(db) as connection:
                    done = connection.execute("SELECT SUM(hypotheses_done) FROM builds").fetchone()[0] or 0
                if done >= count:
                    return
            except sqlite3.OperationalError:
                pass
        time.sleep(0.2)
    raise AssertionError(f"no {count} hypotheses stored within {timeout} s")


@pytest.mark.slow
def test_the_private_instance_has_a_token_of_its_own_and_leaves_home_alone(tmp_path, monkeypatch):
    import ray

    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("RAY_AUTH_TOKEN", "the user's token, which the private instance must not use")
    before = {name: os.environ.get(name) for name in ("HOME", "RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")}
    with RayCluster(None, 1) as cluster:
        token = Path(cluster.head.token_path)
        assert token.parent.name.startswith("bimanual-ray-") and (token.stat().st_mode & 0o777) == 0o600
        assert len(token.read_text()) == 64
        assert ray.get(ray.remote(lambda: os.environ["RAY_AUTH_TOKEN_PATH"]).remote()) == str(token)
    assert not token.parent.exists()                     # the token went with its instance
    assert {name: os.environ.get(name) for name in before} == before
    assert not (tmp_path / ".ray").exists()


@pytest.mark.slow
def test_a_join_without_the_clusters_token_is_refused_in_one_line(head, tmp_path):
    for token in (None, "0" * 64):
        result = subprocess.run(grasps_command(tmp_path / "refused.db", "--ray", head.address),
                                env=user_environment(tmp_path / f"home-{token is None}", token),
                                capture_output=True, text=True, timeout=300)
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and "`ray get-auth-token`" in result.stderr, result.stderr


@pytest.mark.slow
def test_a_grasp_build_on_ray_stores_the_rows_of_a_local_build(head, local_grasps, tmp_path):
    """The user's token in ~/.ray/auth_token."""
    result = subprocess.run(grasps_command(tmp_path / "ray.db", "--ray", head.address, "--json"),
                            env=user_environment(tmp_path / "home", Path(head.token_path).read_text()),
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["force_closure"] == 24 and summary["ray_cpus"] == 2 and 1 <= summary["ray_workers"] <= 2
    assert stored_rows(tmp_path / "ray.db") == stored_rows(local_grasps)


@pytest.mark.slow
def test_transfer_qualities_on_ray_equal_the_local_ones(head, with_head_token, local_grasps):
    from bimanual.transfer.build import transfer_qualities

    with RayCluster(head.address) as cluster:
        on_ray, _ = transfer_qualities(str(local_grasps), "panda_gripper", "cookie_box", "allegro_left",
                                       points=800, seed=3, cluster=cluster)
        assert cluster.workers_seen
    local, _ = transfer_qualities(str(local_grasps), "panda_gripper", "cookie_box", "allegro_right",
                                  points=800, seed=3, workers=1)
    assert len(on_ray) == 24
    assert on_ray == local              # the second hand is not part of the four values


@pytest.mark.slow
def test_a_sensitivity_study_on_ray_equals_the_one_in_this_process(head, with_head_token, local_grasps, tmp_path):
    """The characterisation paper's perturbed variants of three references: each reference's
    draws are its own, so the cluster's workers give the study this process gives."""
    import shutil

    from bimanual.db import GraspDatabase
    from bimanual.synthesis.approach import ApproachParameters
    from bimanual.synthesis.sensitivity import study_references

    databases = {kind: shutil.copy(local_grasps, tmp_path / f"{kind}.db") for kind in ("ray", "local")}
    with GraspDatabase(local_grasps, create=False) as database:
        references = database.grasps()[:3]
    objects = {"cookie_box": "cookie_box"}
    with RayCluster(head.address) as cluster:
        on_ray = study_references(str(databases["ray"]), references, objects, ApproachParameters(), 4, seed=7,
                                  cluster=cluster)
        assert cluster.workers_seen
    local = study_references(str(databases["local"]), references, objects, ApproachParameters(), 4, seed=7, workers=1)
    assert all(len(study["variants"]) == 4 for study in local.values())
    assert json.dumps(on_ray, sort_keys=True) == json.dumps(local, sort_keys=True)


@pytest.mark.slow
def test_a_map_built_on_ray_is_bit_for_bit_the_local_map(head, with_head_token, tmp_path):
    """Baxter's left arm, self-collision filtered, plain batches and orbits, keys skipped after
    two colliding samples (a small build that still skips some)."""
    from bimanual.reachability.build import build_map

    plan = dict(voxel=0.1, directions=40, rolls=8, samples=100_000, batch_size=20_000, seed=2, self_collision=True,
                plain_batches=2, skip_after=2)
    local = build_map("baxter", "left", tmp_path / "local.h5", workers=1, **plan)
    with RayCluster(head.address) as cluster:
        on_ray = build_map("baxter", "left", tmp_path / "ray.h5", cluster=cluster, **plan)
        assert cluster.workers_seen
    assert on_ray.samples == local.samples and local.reached_cells() > 0
    np.testing.assert_array_equal(on_ray.reached, local.reached)
    np.testing.assert_array_equal(on_ray.frontier, local.frontier)
    assert local.skip_after > 0 and local.collided.max() == local.skip_after      # keys were skipped
    np.testing.assert_array_equal(on_ray.collided, local.collided)
    assert on_ray.coverage == local.coverage


@pytest.mark.slow
def test_a_worker_killed_during_a_build_loses_and_duplicates_nothing(head, with_head_token, local_grasps, tmp_path):
    db = tmp_path / "killed_worker.db"
    build = subprocess.Popen(grasps_command(db, "--ray", head.address, "--json"), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        wait_for_hypotheses(db, 200, build)
        head_session = processes()[head.guard.pid]["session"]
        deadline, victim = time.monotonic() + 120, None
        while victim is None and time.monotonic() < deadline:
            victim = next((pid for pid, p in processes().items()
                           if p["session"] == head_session and "_run_on_worker" in p["name"]), None)
            time.sleep(0.05)
        assert victim is not None, "no worker was running a batch"
        os.kill(victim, signal.SIGKILL)
        out, err = build.communicate(timeout=600)
    finally:
        build.kill()
    if build.returncode != 0 and "Check failed" in err:
        # Ray's own task manager sometimes aborts the driver when a worker is killed (a Ray bug:
        # "Tried to complete task that was not pending", seen with 2.61). Then the guarantee is
        # the killed driver's: the database is valid and the same command continues it.
        again = subprocess.run(grasps_command(db, "--ray", head.address, "--json"), capture_output=True, text=True,
                               timeout=600)
        assert again.returncode == 0, again.stderr
        out, err = again.stdout, again.stderr
    else:
        assert build.returncode == 0, err
    assert out.strip().startswith("{"), (out, err)
    assert json.loads(out)["force_closure"] == 24
    assert victim not in processes()
    assert stored_rows(db) == stored_rows(local_grasps)


def private_folders() -> set[str]:
    return {entry for entry in os.listdir(tempfile.gettempdir()) if entry.startswith("bimanual-ray-")}


@pytest.mark.slow
def test_a_killed_driver_leaves_no_ray_process_and_the_rerun_continues(local_grasps, tmp_path):
    """--ray without an address: the private instance ends with its driver, however it ends,
    its folder (its token) with it; nothing is written into the user's home."""
    db, home, folders = tmp_path / "killed_driver.db", tmp_path / "home", private_folders()
    build = subprocess.Popen(grasps_command(db, "--ray", "--workers", "2"), stdout=subprocess.PIPE,
                             env=user_environment(home), stderr=subprocess.PIPE, text=True)
    try:
        wait_for_hypotheses(db, 200, build)
        guards = [pid for pid, p in processes().items() if p["ppid"] == build.pid and "bimanual.cluster" in p["name"]]
        assert len(guards) == 1
        session = processes()[guards[0]]["session"]
        assert sum(p["session"] == session for p in processes().values()) >= 3       # head, raylet, workers
        os.kill(build.pid, signal.SIGKILL)
        build.wait()
    finally:
        build.kill()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(p["session"] == session for p in processes().values()):
        time.sleep(0.2)
    assert not [p["name"] for p in processes().values() if p["session"] == session]
    assert private_folders() <= folders
    partial = len(stored_rows(db))
    assert 0 < partial < 24
    result = subprocess.run(grasps_command(db, "--ray", "--workers", "2", "--json"), capture_output=True, text=True,
                            env=user_environment(home), timeout=600)
    assert result.returncode == 0, result.stderr
    assert stored_rows(db) == stored_rows(local_grasps)
    assert private_folders() <= folders and os.listdir(home) == []


@pytest.mark.slow
def test_without_ray_nothing_imports_it(tmp_path):
    """The local pool stays the default: a build without --ray does not import Ray."""
    result = subprocess.run([sys.executable, "-c", "import sys; from bimanual.cli import main; "
                             f"main(['grasps', 'build', '--hand', 'panda_gripper', '--object', 'cookie_box', '--grasps', "
                             f"'1', '--workers', '1', '--db', '{tmp_path / 'g.db'}']); print('ray' in sys.modules)"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "False"
