"""Reachability maps on real models: binning, vectorised FK, storage, queries, resume."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from conftest import EXAMPLE_SETUP

from bimanual.kinematics.robots import robot_setup
from bimanual.reachability.build import arm_identity, build_map
from bimanual.reachability.chain import ArmChain
from bimanual.reachability.grid import OrientationBins, VoxelGrid, fibonacci_sphere
from bimanual.reachability.maps import MapFileError, ReachabilityMap


@pytest.mark.parametrize("name", ["baxter", "talos", "pr2", "tiago_dual", "two_pandas", EXAMPLE_SETUP])
def test_vectorised_fk_matches_pinocchio(name):
    setup = robot_setup(name)
    for arm in setup.arms:
        chain = ArmChain.from_setup(setup, arm)
        q = chain.sample(np.random.default_rng(3), 40)
        np.testing.assert_allclose(chain.tcp_poses(q), setup.tcp_poses(arm, q), atol=1e-12)


def test_binning_round_trips_and_matches_brute_force():
    bins = OrientationBins(200, 50)
    vectors = np.random.default_rng(0).normal(size=(50000, 3))
    vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
    # the nearest direction, but within 0.2 degree of a bin border (a cube-map table): about 1 % differ
    assert np.mean(bins.direction_of(vectors) == np.argmax(vectors @ bins.vectors.T, axis=1)) > 0.98
    np.testing.assert_array_equal(bins.direction_of(bins.vectors), np.arange(200))
    every = np.arange(bins.count)
    np.testing.assert_array_equal(bins.bin_of(bins.rotation_of(every)), every)
    rotations = Rotation.random(20000, random_state=1).as_matrix()
    binned = bins.bin_of(rotations)
    # an independent roll: the angle of x about z measured from the bin's reference axis
    direction = binned // bins.rolls
    x = rotations[:, :, 0]
    angle = np.arctan2(np.einsum("nj,nj->n", x, bins.reference_y[direction]),
                       np.einsum("nj,nj->n", x, bins.reference_x[direction]))
    np.testing.assert_array_equal(binned % bins.rolls, np.floor((angle + np.pi) / (2 * np.pi) * bins.rolls).astype(int))
    grid = VoxelGrid.covering([-1, -1, 0], [1, 1, 2], 0.05)
    cells = np.random.default_rng(2).integers(0, grid.count, 1000)
    np.testing.assert_array_equal(grid.index_of(grid.center_of(cells)), cells)
    assert grid.index_of(np.array([[5.0, 0, 0]]))[0] == -1
    assert np.allclose(np.linalg.norm(fibonacci_sphere(77), axis=1), 1.0)


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    path = tmp_path_factory.mktemp("maps") / "baxter_left.h5"
    recorded = []
    reachability = build_map("baxter", "left", path, voxel=0.1, directions=40, rolls=8, samples=300_000,
                             batch_size=50_000, workers=1, self_collision=False, on_batch=recorded.append)
    reachability.sampled = np.vstack(recorded)        # the build's configurations, for the tests
    return path, reachability


def independent_cells(poses, reachability):
    """Cells of TCP poses by hand: voxel by floor division, roll by arctan2 (the direction bin
    from the bins' table, which the binning test checks against brute force)."""
    bins = reachability.bins
    grid = reachability.grid
    cells = np.floor((poses[:, :3, 3] - grid.lower) / grid.voxel).astype(int)
    inside = np.all((cells >= 0) & (cells < grid.shape), axis=1)
    voxels = np.where(inside, (cells[:, 0] * grid.shape[1] + cells[:, 1]) * grid.shape[2] + cells[:, 2], -1)
    directions = bins.direction_of(poses[:, :3, 2])
    x = poses[:, :3, 0]
    roll = np.arctan2(np.einsum("nj,nj->n", x, bins.reference_y[directions]),
                      np.einsum("nj,nj->n", x, bins.reference_x[directions]))
    rolls = np.floor((roll + np.pi) / (2 * np.pi) * bins.rolls).astype(int)
    return np.where(voxels >= 0, voxels * bins.count + directions * bins.rolls + rolls, -1)


def cell_set(reachability):
    bits = np.unpackbits(reachability.reached, axis=1, count=reachability.bins.count, bitorder="little")
    return set(np.flatnonzero(bits.ravel()).tolist())


def swept_cells(chain, q, reachability, steps=256, cover=None):
    """Cells of the configurations q with their last joint stepped finely over its range (the
    numpy chain, checked against pinocchio above), by the independent binning; with a sphere
    ``cover``, (the cells of the collision-free steps, the cells of all steps)."""
    from bimanual.reachability.self_collision import colliding

    stepped = np.repeat(q, steps, axis=0)
    stepped[:, -1] = np.tile(np.linspace(chain.lower[-1], chain.upper[-1], steps), len(q))
    frames, poses = chain.joint_frames(stepped)
    cells = independent_cells(poses, reachability)
    every = set(cells[cells >= 0].tolist())
    if cover is None:
        return every
    free = cells[~colliding(cover, frames)]
    return set(free[free >= 0].tolist()), every


def at_arc_ends(extra, expected, rolls):
    """Whether every cell of ``extra`` is a roll neighbour of an expected cell (an arc's end bin
    that the finite steps touched less than one step)."""
    def neighbours(cell):
        base, roll = cell - cell % rolls, cell % rolls
        return {base + (roll + 1) % rolls, base + (roll - 1) % rolls}
    return all(neighbours(cell) & expected for cell in extra)


@pytest.fixture(scope="module")
def swept_map(tmp_path_factory):
    recorded = []
    path = tmp_path_factory.mktemp("swept") / "baxter_right.h5"
    reachability = build_map("baxter", "right", path, voxel=0.1, directions=40, rolls=8, samples=6000,
                             batch_size=1000, workers=1, self_collision=False, plain_batches=1,
                             on_batch=recorded.append)          # plain and orbit batches
    return reachability, np.vstack(recorded)


@pytest.mark.slow
def test_the_map_holds_exactly_the_cells_its_samples_sweep(swept_map):
    reachability, q = swept_map
    chain = ArmChain.from_setup(robot_setup("baxter"), "right")
    expected = swept_cells(chain, q, reachability)
    held = cell_set(reachability)
    assert expected <= held
    assert len(held - expected) < 0.05 * len(held) and at_arc_ends(held - expected, expected, reachability.bins.rolls)
    # the exploration steps are from the configurations that found new cells, so not all uniform
    # (one row per orbit of the first joint: the other joints change)
    sampled = q[np.r_[True, np.any(np.diff(q[:, 1:], axis=0) != 0, axis=1)]]
    assert np.mean(np.all(np.abs(np.diff(sampled[:2000], axis=0)) < 1.0, axis=1)) < 0.5


def recorded_build(robot, path, samples, batch_size, self_collision):
    """A small left-arm map (0.1 m, 40 x 8 bins, one worker) and the configurations it sampled."""
    recorded = []
    built = build_map(robot, "left", path, voxel=0.1, directions=40, rolls=8, samples=samples, batch_size=batch_size,
                      workers=1, self_collision=self_collision, plain_batches=1, on_batch=recorded.append)
    return built, np.vstack(recorded)


@pytest.mark.slow
def test_a_map_without_the_roll_sweep_holds_the_cells_of_its_samples(tmp_path):
    """TIAGo++'s last joint turns its TCP about x, so each sample gives one cell."""
    from bimanual.reachability.sampling import sweeps_roll

    reachability, q = recorded_build("tiago_dual", tmp_path / "t.h5", 20_000, 5000, False)
    setup = robot_setup("tiago_dual")
    assert sweeps_roll(ArmChain.from_setup(setup, "left")) == 0
    cells = independent_cells(setup.tcp_poses("left", q), reachability)   # pinocchio
    assert cell_set(reachability) == set(cells[cells >= 0].tolist())


@pytest.mark.slow
def test_queries_agree_with_fk_of_sampled_configurations(small_map):
    path, reachability = small_map
    loaded = ReachabilityMap.load(path, arm_identity(robot_setup("baxter"), "left"))
    setup = robot_setup("baxter")
    chain = ArmChain.from_setup(setup, "left")
    seen = chain.tcp_poses(reachability.sampled[::150])                            # configurations of the build
    reachable, index = loaded.query(seen)
    assert reachable.all() and np.all(index > 0)
    fresh = setup.tcp_poses("left", chain.sample(np.random.default_rng(99), 2000))
    known = cell_set(reachability)
    np.testing.assert_array_equal(loaded.query(fresh)[0], [c in known for c in independent_cells(fresh, reachability)])
    far = fresh.copy()
    far[:, :3, 3] += [5.0, 0, 0]
    assert not loaded.query(far)[0].any()


@pytest.mark.slow
def test_a_mismatched_or_corrupt_map_is_refused(small_map, tmp_path):
    path, _ = small_map
    with pytest.raises(MapFileError, match="another arm"):
        ReachabilityMap.load(path, arm_identity(robot_setup("baxter"), "right"))
    broken = tmp_path / "broken.h5"
    broken.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(MapFileError, match="corrupt"):
        ReachabilityMap.load(broken)
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "maps", "info", str(broken)],
                            capture_output=True, text=True)
    assert result.returncode != 0 and len(result.stderr.strip().splitlines()) == 1
    # numbers no map can have: refused on load, not answered with
    import h5py

    for name, value in (("voxel", 0.0), ("voxel", np.nan), ("grid_lower", [np.nan, 0.0, 0.0]),
                        ("world_T_base", np.full((4, 4), np.nan)), ("world_T_base", 2 * np.eye(4))):
        damaged = tmp_path / f"damaged_{name}.h5"
        damaged.write_bytes(path.read_bytes())
        with h5py.File(damaged, "r+") as f:
            f.attrs[name] = value
        with pytest.raises(MapFileError, match="corrupt map file"):
            ReachabilityMap.load(damaged)
    misshapen = tmp_path / "misshapen.h5"
    misshapen.write_bytes(path.read_bytes())
    with h5py.File(misshapen, "r+") as f:
        del f["frontier"]
        f["frontier"] = np.zeros((3, 2))
    with pytest.raises(MapFileError, match="frontier"):
        ReachabilityMap.load(misshapen)


@pytest.mark.slow
def test_a_lazily_loaded_map_reads_its_bits_on_first_use_and_refuses_a_changed_file(small_map, tmp_path):
    """``load(lazy=True)`` leaves the bits in the file: a fusion from the cached columns never
    reads them, the first use of ``reached`` does (the same bits as an eager load), and a
    file rewritten in between is refused rather than read."""
    import shutil

    from bimanual.reachability.columns import BinColumns

    path, _ = small_map
    eager = ReachabilityMap.load(path)
    BinColumns.of(eager)                                  # writes the columns beside the file
    lazy = ReachabilityMap.load(path, lazy=True)
    columns = BinColumns.of(lazy)                         # from the cached columns: bits untouched
    assert not isinstance(lazy.__dict__["_reached"], np.ndarray)
    np.testing.assert_array_equal(columns.words, BinColumns.of(eager).words)
    np.testing.assert_array_equal(lazy.reached, eager.reached)
    copy = tmp_path / "copy.h5"
    shutil.copy(path, copy)
    changed = ReachabilityMap.load(copy, lazy=True)
    time.sleep(0.01)
    eager.save(copy)
    with pytest.raises(MapFileError, match="changed since"):
        changed.reached


@pytest.mark.slow
def test_a_killed_build_resumes_to_the_same_map(tmp_path):
    command = [sys.executable, "-m", "bimanual.cli", "maps", "build", "--robot", "baxter", "--arm", "right",
               "--voxel", "0.1", "--directions", "40", "--rolls", "8", "--samples", "2000000", "--batch", "20000",
               "--workers", "1", "--no-self-collision", "--plain-batches", "10"]
    reference, killed = tmp_path / "reference.h5", tmp_path / "killed.h5"
    subprocess.run(command + ["--output", str(reference)], check=True, capture_output=True)
    process = subprocess.Popen(command + ["--output", str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not killed.exists():
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    partial = ReachabilityMap.load(killed)
    assert 0 < partial.samples < 2_000_000
    result = subprocess.run(command + ["--output", str(killed), "--json"], check=True, capture_output=True, text=True)
    resumed, whole = ReachabilityMap.load(killed), ReachabilityMap.load(reference)
    assert json.loads(result.stdout)["samples"] == whole.samples >= 2_000_000
    np.testing.assert_array_equal(resumed.reached, whole.reached)


def facing_hands(distance=0.3, center=(0.7, 0.0, 0.2)):
    """Two TCP poses holding an object between them: approach axes facing each other along y."""
    from bimanual.spatial import pose, rotation_about

    left = pose(rotation_about([1, 0, 0], np.pi / 2), np.add(center, [0, distance / 2, 0]))     # z along -y
    right = pose(rotation_about([1, 0, 0], -np.pi / 2), np.add(center, [0, -distance / 2, 0]))  # z along +y
    return left, right


@pytest.fixture(scope="module")
def both_arms(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fusion")
    return [build_map("baxter", arm, folder / f"{arm}.h5", voxel=0.1, directions=40, rolls=8, samples=200_000,
                      batch_size=50_000, workers=1, self_collision=False) for arm in ("left", "right")]


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["constrained", "unconstrained"])
def test_the_maps_fuse_command_reports_the_per_voxel_volume(both_arms, mode, tmp_path):
    """`bimanual maps fuse --json` in its own process, from the map files (their bits left in
    the files): the voxels of the seeds' per-voxel fusion, and both runs' seconds."""
    from bimanual.reachability.fusion import fuse_per_voxel

    left, right = both_arms
    hand_1, hand_2 = facing_hands()
    grasps, files = [], []
    for name, hand, reachability in (("left", hand_1, left), ("right", hand_2, right)):
        grasps.append(tmp_path / f"{name}.json")
        grasps[-1].write_text(json.dumps({"world_T_tcp": hand.tolist()}))
        files.append(tmp_path / f"{name}.h5")
        reachability.save(files[-1])
    result = subprocess.run([sys.executable, "-m", "bimanual.cli", "maps", "fuse", str(files[0]), str(files[1]),
                             "--grasp-left", str(grasps[0]), "--grasp-right", str(grasps[1]), "--mode", mode, "--json"],
                            capture_output=True, text=True, check=True)
    report = json.loads(result.stdout)
    assert report["voxels"] == int(fuse_per_voxel(left, right, hand_1, hand_2, mode).sum()) > 0
    assert report["volume_m3"] == pytest.approx(report["voxels"] * 0.001)
    assert 0 < report["seconds"] and 0 < report["first_run_seconds"]


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["constrained", "unconstrained"])
def test_fusion_equals_the_per_voxel_algorithm(both_arms, mode):
    from bimanual.reachability.fusion import FusionMaps, fuse_per_voxel

    left, right = both_arms
    maps = FusionMaps(left, right)
    hand_1, hand_2 = facing_hands()
    fused = maps.constrained(hand_1, hand_2) if mode == "constrained" else maps.unconstrained(hand_1, hand_2)
    reference = fuse_per_voxel(left, right, hand_1, hand_2, mode)
    np.testing.assert_array_equal(fused.occupied, reference)
    assert fused.voxels > 0 and fused.volume == pytest.approx(fused.voxels * 0.001)
    if mode == "unconstrained":
        assert fused.voxels >= maps.constrained(hand_1, hand_2).voxels     # translations are one of the motions


def test_ik_solves_fk_targets_and_refuses_far_ones():
    from bimanual.reachability.ik_check import solve_ik

    setup = robot_setup("baxter")
    chain = ArmChain.from_setup(setup, "left")
    rng = np.random.default_rng(4)
    targets = chain.tcp_poses(chain.sample(rng, 5))
    for target in targets:
        solution = solve_ik(setup, "left", target, rng)
        assert solution is not None
        reached = chain.tcp_poses(solution[None])[0]
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 5e-3
    far = targets[0].copy()
    far[:3, 3] += [3.0, 0, 0]
    assert solve_ik(setup, "left", far, rng, restarts=2) is None


def assert_ik_check_is_right(result, reachability, setup, arm, exact=None, fk_in_map=0.0):
    """The check's verdicts against independent computations: the map's answers against the
    cells binned by hand, every IK 'reachable' against pinocchio's forward kinematics of the
    solution (and python-fcl, for a filtered map), the shares against the verdicts."""
    import pinocchio as pin

    held = cell_set(reachability)
    cells = independent_cells(result.targets, reachability)
    np.testing.assert_array_equal(result.answers, [c >= 0 and int(c) in held for c in cells])
    spec = setup.arm(arm)
    instance = setup.instances[spec.robot]
    data = instance.model.createData()
    solved = 0
    for target, reachable, solution in zip(result.targets, result.truth, result.solutions):
        if solution is None:
            continue
        assert reachable
        solved += 1
        pin.forwardKinematics(instance.model, data, setup.configuration(arm, solution))
        world_T_tcp = instance.world_T_base @ pin.updateFramePlacement(instance.model, data, spec.tcp_frame_id).homogeneous
        assert np.linalg.norm(world_T_tcp[:3, 3] - target[:3, 3]) < 5e-3
        assert np.linalg.norm(pin.log3(world_T_tcp[:3, :3].T @ target[:3, :3])) < 0.05
        assert exact is None or not exact.collides(solution)
    half = result.poses // 2
    assert result.truth[:half].all()                              # drawn from forward kinematics
    assert np.mean(result.answers[:half]) >= fk_in_map             # and, in a dense map, in its cells
    assert result.accuracy == pytest.approx(np.mean(result.answers == result.truth))
    assert result.false_positives == pytest.approx(np.mean(result.answers & ~result.truth))
    return solved


@pytest.mark.slow
def test_ik_check_verdicts_are_right(small_map):
    from bimanual.reachability.ik_check import ik_check

    _, reachability = small_map
    setup = robot_setup("baxter")
    result = ik_check(reachability, setup, "left", count=40, seed=1)
    assert_ik_check_is_right(result, reachability, setup, "left", fk_in_map=0.6)


@pytest.mark.slow
def test_reuleaux_export_and_capability_plot(small_map, tmp_path):
    import h5py

    from bimanual.reachability.plot import plot_capability_slices
    from bimanual.reachability.reuleaux import export_reuleaux

    _, reachability = small_map
    spheres, poses = export_reuleaux(reachability, tmp_path / "reuleaux.h5")
    with h5py.File(tmp_path / "reuleaux.h5") as f:
        sphere_data, pose_data = f["Spheres/sphere_dataset"][...], f["Poses/poses_dataset"][...]
        assert f["Spheres/sphere_dataset"].attrs["Resolution"] == pytest.approx(0.1)
    assert len(sphere_data) == int((reachability.reachability_index() > 0).sum()) == spheres
    assert len(pose_data) == reachability.reached_cells() == poses
    np.testing.assert_allclose(np.linalg.norm(pose_data[:, 6:], axis=1), 1.0)
    reached, _ = reachability.query(_poses_from_rows(pose_data[:200]))
    assert reached.all()                      # every exported pose is a reached cell
    plot_capability_slices(reachability, tmp_path / "slices.png")
    assert (tmp_path / "slices.png").stat().st_size > 5000


def _poses_from_rows(rows):
    from scipy.spatial.transform import Rotation

    poses = np.repeat(np.eye(4)[None], len(rows), axis=0)
    poses[:, :3, 3] = rows[:, 3:6]
    poses[:, :3, :3] = Rotation.from_quat(rows[:, 6:]).as_matrix()
    return poses


# TALOS: a shoulder beside the torso, covered finer (8 s: in the whole suite, not the fast tier)
@pytest.mark.parametrize("name", ["baxter", "two_pandas", pytest.param("talos", marks=pytest.mark.slow)])
def test_the_sphere_cover_misses_no_collision_fcl_sees(name):
    from bimanual.reachability.exact_bodies import ExactBodies
    from bimanual.reachability.self_collision import colliding, sphere_cover

    setup = robot_setup(name)
    cover = sphere_cover(setup, "left")
    chain = ArmChain.from_setup(setup, "left")
    q = chain.sample(np.random.default_rng(11), 300)
    frames, _ = chain.joint_frames(q)
    ours = colliding(cover, frames)
    exact = ExactBodies(setup, "left")
    kept = {tuple(p) for p in cover.pairs.tolist()}
    truth = np.zeros(len(q), dtype=bool)
    for n in range(len(q)):
        exact.place(q[n])
        truth[n] = any(exact.pair_collides(pair) for pair in setup.map_collision_pairs("left"))
    assert truth.any() and not (truth & ~ours).any()          # no collision missed
    assert np.mean(ours & ~truth) < 0.25                      # conservative, not absurdly so
    assert len(kept) > 0.9 * len(cover.pairs)
    # the distance fields only skip sphere loops: every pair's answer is the same without them
    from dataclasses import replace

    plain = replace(cover, body_field=np.full(len(cover.joint), -1))
    many = chain.sample(np.random.default_rng(12), 3000)
    many_frames, _ = chain.joint_frames(many)
    for p in range(0, len(cover.pairs), 7):
        one = cover.pairs[p:p + 1]
        np.testing.assert_array_equal(colliding(replace(cover, pairs=one), many_frames),
                                      colliding(replace(plain, pairs=one), many_frames))


@pytest.mark.slow
def test_a_self_collision_filtered_map_holds_only_cells_of_free_samples(tmp_path):
    from bimanual.reachability.self_collision import sphere_cover

    filtered, q = recorded_build("two_pandas", tmp_path / "f.h5", 3000, 1000, True)
    setup = robot_setup("two_pandas")
    chain = ArmChain.from_setup(setup, "left")
    free, everything = swept_cells(chain, q, filtered, cover=sphere_cover(setup, "left"))
    held = cell_set(filtered)
    assert len(everything - free) > 0.01 * len(everything)        # the samples do collide at times
    assert at_arc_ends(held - free, free, filtered.bins.rolls)     # no cell of a colliding sample only
    assert len(free - held) < 0.02 * len(free)                     # and few free ones are lost
    assert filtered.self_collision and ReachabilityMap.load(tmp_path / "f.h5").self_collision
    from bimanual.reachability.exact_bodies import ExactBodies
    from bimanual.reachability.ik_check import ik_check

    result = ik_check(filtered, setup, "left", count=8, seed=2)      # python-fcl decides what is free
    assert_ik_check_is_right(result, filtered, setup, "left", exact=ExactBodies(setup, "left"))


def test_the_roll_sweep_cores_and_rings_hold_what_they_claim_and_change_no_answer():
    """A hand sphere's core lies inside it and its ring holds it at every roll of the last joint;
    and the build loop answers as it does without them (cores far away, that never touch; rings
    that always do: every roll bin tested against every pair the hand's swept bodies may touch)."""
    from bimanual.reachability.build import workspace_grid
    from bimanual.reachability.configurations import configurations
    from bimanual.reachability.fk import axis_rotation
    from bimanual.reachability.sampling import CellSampler, SweepCovers
    from bimanual.reachability.self_collision import sphere_cover

    setup = robot_setup("baxter")
    chain = ArmChain.from_setup(setup, "left")
    cover = sphere_cover(setup, "left")
    covers = SweepCovers.of(cover, chain)
    turn = np.zeros((3, 3))
    for body in np.flatnonzero(cover.joint == chain.dof - 1):
        joint_T_body = cover.joint_T_body[body]
        spheres = slice(cover.offsets[body], cover.offsets[body + 1])
        in_joint = cover.centres[spheres] @ joint_T_body[:3, :3].T + joint_T_body[:3, 3]
        for name, holds in (("core", False), ("ring", True)):
            turned = getattr(covers, name)
            own = slice(turned.offsets[body], turned.offsets[body + 1])
            centres = turned.centres[own] @ joint_T_body[:3, :3].T + joint_T_body[:3, 3]
            for angle in np.linspace(0, 2 * np.pi, 13):
                axis_rotation(chain.axes[-1], angle, turn)
                rolled = in_joint @ turn.T           # the hand's spheres turned by the joint, joint frame
                if holds:      # each ring holds its sphere
                    gap = np.linalg.norm(rolled - centres, axis=1) + cover.radii[spheres] - turned.radii[own]
                else:          # each core lies in its sphere (cores only of spheres over the axis)
                    kept = cover.radii[spheres] > np.linalg.norm(in_joint - np.outer(in_joint @ chain.axes[-1],
                                                                                    chain.axes[-1]), axis=1)
                    gap = np.linalg.norm(rolled[kept] - centres, axis=1) + turned.radii[own] - cover.radii[spheres][kept]
                assert np.all(gap < 0)
            if holds:          # and the body's bound holds its rings
                bound = turned.bound_centres[body] @ joint_T_body[:3, :3].T + joint_T_body[:3, 3]
                assert np.all(np.linalg.norm(centres - bound, axis=1) + turned.radii[own] <= turned.bound_radii[body])
    reachability = ReachabilityMap.empty(arm_identity(setup, "left"), workspace_grid(chain, 0.1), OrientationBins(40, 8))
    fast = CellSampler(chain, reachability, cover)
    exhaustive = CellSampler(chain, reachability, cover)
    whole, proximal, swept, hand, core, ring = exhaustive._covers
    exhaustive._covers = (whole, proximal, swept, hand, core._replace(centres=np.full_like(core.centres, 1e6)),
                          ring._replace(radii=np.full_like(ring.radii, 10.0), bound_radii=np.full_like(ring.bound_radii, 20.0)))
    for sampler in (fast.plain(), fast):
        twin = exhaustive.plain() if sampler.steps == 1 else exhaustive
        q = configurations(chain, 3, 0, 60_000 // sampler.steps + 1, np.zeros((0, chain.dof)), 0.0, 0.3)
        answers, reference = sampler.new_cells(q), twin.new_cells(q)
        assert (answers[0] >= 0).sum() > 100 and (answers[2] >= 0).sum() > 100     # free and colliding poses
        for got, expected in zip(answers, reference):
            np.testing.assert_array_equal(got, expected)


@pytest.mark.slow
def test_a_build_that_skips_colliding_keys_loses_only_the_cells_of_keys_it_counted(tmp_path):
    """With uniform samples only (no exploration) two builds sample the same configurations
    whatever their maps hold, so skipping can only drop cells, and only those of the keys (voxel
    and approach direction) it counted skip_after self-colliding samples in."""
    from bimanual.reachability.build import MapPlanError

    plan = dict(voxel=0.1, directions=40, rolls=8, samples=200_000, batch_size=50_000, workers=1, explore=0.0,
                plain_batches=2)
    skipping = build_map("baxter", "left", tmp_path / "skip.h5", skip_after=2, **plan)
    testing = build_map("baxter", "left", tmp_path / "all.h5", skip_after=0, **plan)
    held, everything = cell_set(skipping), cell_set(testing)
    rolls = skipping.bins.rolls
    counted = set(np.flatnonzero(skipping.collided >= 2).tolist())
    assert counted and skipping.collided.max() == 2 and testing.collided is None
    assert held <= everything
    assert {cell // rolls for cell in everything - held} <= counted       # a cell's key: voxel * directions + direction
    assert not {cell // rolls for cell in held} & counted                 # a counted key was never reached
    reread = ReachabilityMap.load(tmp_path / "skip.h5")
    assert reread.skip_after == 2
    np.testing.assert_array_equal(reread.collided, skipping.collided)
    with pytest.raises(MapPlanError, match="skip_after"):
        build_map("baxter", "left", tmp_path / "skip.h5", skip_after=3, **{**plan, "samples": 300_000})
    from bimanual.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="skip_after"):
        build_map("baxter", "left", tmp_path / "other.h5", skip_after=256, **plan)


def packed_columns(cells: np.ndarray) -> np.ndarray:
    """Boolean voxels (bins, nx, ny, nz) as dense columns (bins, nx, ny, ceil(nz / 64)) uint64."""
    padded = np.zeros((*cells.shape[:3], -(-cells.shape[3] // 64) * 64), dtype=bool)
    padded[..., :cells.shape[3]] = cells
    return np.packbits(padded, axis=3, bitorder="little").view(np.uint64)


def random_maps_in_columns(rng, bins: int, first_shape: tuple, second_shape: tuple):
    """Two random maps' voxels, the first of ``bins`` orientation bins (bin 1 empty) and the
    second of 3, as booleans (bins, nx, ny, nz) and as their compact columns."""
    from bimanual.reachability.columns import BinColumns

    first = (rng.random((bins, *first_shape)) < 0.5) & (rng.random((bins, *first_shape[:2], 1)) < 0.4)
    second = (rng.random((3, *second_shape)) < 0.5) & (rng.random((3, *second_shape[:2], 1)) < 0.4)
    first[1] = False                                                       # an empty bin
    return first, second, [BinColumns.from_dense(packed_columns(first), first_shape),
                           BinColumns.from_dense(packed_columns(second), second_shape)]


@pytest.mark.parametrize("first_shape, second_shape", [((4, 70, 150), (6, 68, 130)), ((5, 40, 47), (4, 50, 60))])
def test_fusion_of_compact_columns_against_numpy(first_shape, second_shape):
    """The fusion kernel on compact columns (only the filled ones kept), with columns and rows
    of several words (nz, ny > 64) and of one word, shifted by every kind of offset, against
    boolean arrays shifted by numpy, bin by bin; and the compact columns round-trip."""
    from bimanual.reachability.columns import fuse_all_bins

    rng = np.random.default_rng(4)
    bins = 9
    first, second, columns = random_maps_in_columns(rng, bins, first_shape, second_shape)
    np.testing.assert_array_equal(columns[0].dense(), packed_columns(first))
    assert len(columns[0].words) == int(first.any(axis=3).sum())         # only the filled columns
    second_bins = rng.integers(0, 3, bins)
    shifts = np.array([[0, 0, 0], [1, -1, 5], [-2, 3, -70], [1, -66, 64], [-1, 2, -20], [0, 2, 64], [3, 0, -129],
                       [0, 0, 149], [5, 0, 0]], dtype=np.int64)
    occupied = np.zeros(columns[0].column_shape, dtype=np.uint64)
    kept = np.zeros((bins, *columns[0].column_shape), dtype=np.uint64)
    fuse_all_bins(columns[0].arrays, columns[1].arrays, second_bins, shifts, occupied, kept, True)
    expected = np.zeros(first_shape, dtype=bool)
    for j in range(bins):
        per_bin = np.zeros(first_shape, dtype=bool)
        for ix, iy, iz in np.argwhere(first[j]):
            jx, jy, jz = ix + shifts[j, 0], iy + shifts[j, 1], iz + shifts[j, 2]
            if 0 <= jx < second_shape[0] and 0 <= jy < second_shape[1] and 0 <= jz < second_shape[2]:
                per_bin[ix, iy, iz] = second[second_bins[j], jx, jy, jz]
        np.testing.assert_array_equal(columns[0].voxels(kept[j]), per_bin.reshape(-1))
        expected |= per_bin
    assert expected.any()
    np.testing.assert_array_equal(columns[0].voxels(occupied), expected.reshape(-1))


def _shifted(cells: np.ndarray, shift, shape) -> np.ndarray:
    """Boolean voxels (shape) whose voxel (i + shift) of ``cells`` is set (outside: unset)."""
    out = np.zeros(shape, dtype=bool)
    target, source = [], []
    for axis in range(3):
        low, high = max(0, -shift[axis]), min(shape[axis], cells.shape[axis] - shift[axis])
        if low >= high:
            return out
        target.append(slice(low, high))
        source.append(slice(low + shift[axis], high + shift[axis]))
    out[tuple(target)] = cells[tuple(source)]
    return out


@pytest.mark.parametrize("first_shape, second_shape", [((4, 70, 150), (6, 68, 130)), ((5, 40, 47), (4, 50, 60)),
                                                       ((6, 9, 30), (7, 13, 33))])
def test_batch_fusion_kernels_against_numpy(first_shape, second_shape):
    """Both batch kernels of unconstrained fusion, on compact columns (columns and rows of any
    number of words) and on the dense rows of one-word columns (vector operations over padded
    rows), for several pairs' plans: each pair a class of hand-2 bins and its own shift per bin,
    shifts of every kind (past either grid's end, by 64 levels and more along z, by a few
    columns along y so that a run's padding is read), against boolean arrays shifted by numpy;
    the voxel counts whole and within a z mask."""
    from bimanual.reachability.columns import fuse_many_bins
    from bimanual.reachability.dense import DenseBins, fuse_dense_pairs
    from bimanual.reachability.kernels import SHIFT_BIAS, SHIFT_BITS

    rng = np.random.default_rng(5)
    bins, pairs = 9, 6
    first, second, columns = random_maps_in_columns(rng, bins, first_shape, second_shape)
    classes = rng.integers(0, 2, pairs)
    class_bins = rng.integers(0, 3, (2, bins)).astype(np.int32)
    shifts = np.stack([rng.integers(-second_shape[a] - 1, first_shape[a] + 2, (pairs, bins)) for a in range(3)], axis=2)
    shifts[0, :, 1] = rng.integers(-3, 4, bins)                                     # runs that read the padding
    shifts[1, :, 2] = [0, 64, -64, 65, -129, 1, -1, 63, -63]
    shifts[2] = shifts[3]                                                           # two pairs of one plan
    keys = np.zeros((pairs, bins), dtype=np.int64)
    for axis in range(3):
        keys = (keys << SHIFT_BITS) | (shifts[:, :, axis] + SHIFT_BIAS)
    words = columns[0].column_shape[2]
    level = first_shape[2] // 3                                                      # a floor: levels above it
    mask_bits = np.zeros(64 * words, dtype=np.uint8)
    mask_bits[level:first_shape[2]] = 1
    above = np.packbits(mask_bits, bitorder="little").view("<u8").astype(np.uint64)
    expected = np.zeros((pairs, 2), dtype=np.int64)
    for p in range(pairs):
        fused = np.zeros(first_shape, dtype=bool)
        for j in range(bins):
            fused |= first[j] & _shifted(second[class_bins[classes[p], j]], shifts[p, j], first_shape)
        expected[p] = fused.sum(), fused[:, :, level:].sum()
    assert np.count_nonzero(expected[:, 0]) >= pairs // 2                         # not a trivial check
    compact = np.zeros((pairs, 2), dtype=np.int64)
    fuse_many_bins(0, pairs, columns[0].arrays, columns[1].arrays, classes, class_bins, keys,
                   columns[0].column_shape, above, compact)
    np.testing.assert_array_equal(compact, expected)
    dense = [DenseBins.of(c) for c in columns]
    if words > 1:
        assert dense[0] is None                                # the compact kernel's alone
        return
    found = np.zeros((pairs, 2), dtype=np.int64)
    fuse_dense_pairs(0, pairs, dense[0].arrays, dense[1].arrays, classes, class_bins, keys, above, found)
    np.testing.assert_array_equal(found, expected)


def test_unconstrained_plans_are_each_pairs_bins_and_shifts():
    """The plans of many pairs (hand 2's bins computed once per distinct relative rotation,
    kept once per distinct row; the shifts per pair) against each pair's bins of R_j r and
    shifts of (lower difference + R_j t) / voxel by numpy, pair by pair; pairs whose relative
    rotations are equal bit for bit share a class, and a rotation that differs only by the
    sign of a zero entry is computed on its own."""
    from bimanual.reachability.kernels import shifts_of_keys, unconstrained_plans

    bins = OrientationBins(40, 8)
    bin_rotations = bins.rotation_of(np.arange(bins.count))
    count = 12
    relatives = np.repeat(np.eye(4)[None], count, 0)
    relatives[:, :3, :3] = Rotation.random(count, random_state=6).as_matrix()
    relatives[:, :3, 3] = np.random.default_rng(6).uniform(-0.6, 0.6, (count, 3))
    relatives[5:9, :3, :3] = relatives[4, :3, :3]                         # one relative rotation, five shifts
    relatives[10, :3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    relatives[11, :3, :3] = [[1, -0.0, 0], [0, -1, 0], [0, 0, -1]]        # -0.0: the same bins, a separate rotation
    lower_difference, voxel = np.array([0.03, -0.8, 0.01]), 0.05
    plans = unconstrained_plans(bins, bin_rotations, relatives, lower_difference, voxel)
    for n in range(count):
        np.testing.assert_array_equal(plans.second_bins(n), bins.bin_of(bin_rotations @ relatives[n, :3, :3]))
        expected = np.floor((lower_difference + bin_rotations @ relatives[n, :3, 3]) / voxel + 0.5)
        np.testing.assert_array_equal(shifts_of_keys(plans.keys[n]), expected)
    assert len(set(plans.classes[4:9].tolist())) == 1 and plans.classes[10] == plans.classes[11]
    assert len(plans.class_bins) == count - 5
    assert len(set(plans.key_hashes.tolist())) == count                 # every pair's shifts are its own


@pytest.mark.slow
def test_packed_columns_round_trip_and_batch_fusion(both_arms):
    from bimanual.reachability.columns import BinColumns
    from bimanual.reachability.fusion import FusionMaps, fuse_per_voxel

    left, right = both_arms
    columns = BinColumns.of(left)
    np.testing.assert_array_equal(columns.to_reached(), left.reached)
    # the two-pass transposition against the bits unpacked by numpy, voxel by voxel
    nx, ny, nz = (int(v) for v in left.grid.shape)
    cells = np.unpackbits(left.reached, axis=1, count=left.bins.count, bitorder="little").astype(bool)
    along_z = np.zeros((left.bins.count, nx, ny, -(-nz // 64) * 64), dtype=bool)
    along_z[..., :nz] = cells.reshape(nx, ny, nz, -1).transpose(3, 0, 1, 2)
    reference = BinColumns.from_dense(np.packbits(along_z, axis=3, bitorder="little").view(np.uint64), (nx, ny, nz))
    for name in ("words", "starts", "rows", "x_ranges", "z_levels"):
        np.testing.assert_array_equal(getattr(columns, name), getattr(reference, name))
    maps = FusionMaps(left, right)
    rng = np.random.default_rng(0)
    pairs = []
    for _ in range(3):
        hand_1, hand_2 = facing_hands(distance=rng.uniform(0.2, 0.4), center=(0.7, rng.uniform(-0.1, 0.1), 0.2))
        pairs.append((hand_1, hand_2))
    floor = 0.15                                   # a table top: only voxels whose centre is above it
    volumes = maps.unconstrained_volumes(np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]), floor)
    translated = maps.constrained_volumes(np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]), floor)
    heights = left.grid.lower[2] + (np.arange(left.grid.count) % left.grid.shape[2] + 0.5) * 0.1
    for k, (hand_1, hand_2) in enumerate(pairs):
        for kind, found in (("unconstrained", volumes), ("constrained", translated)):
            reference = fuse_per_voxel(left, right, hand_1, hand_2, kind)
            assert found.total[k] == pytest.approx(reference.sum() * 0.1**3)
            assert found.above[k] == pytest.approx((reference & (heights > floor)).sum() * 0.1**3)
        assert 0 < translated.above[k] < translated.total[k]
    # the kept cells, written as a map, hold per bin what both arms reach
    hand_1, hand_2 = pairs[0]
    fused = maps.unconstrained(hand_1, hand_2, keep_cells=True)
    as_map = fused.to_map(left)
    bits = np.unpackbits(as_map.reached, axis=1, count=left.bins.count, bitorder="little").astype(bool)
    np.testing.assert_array_equal(bits.any(axis=1), fused.occupied)
    assert bits.sum() > fused.voxels


@pytest.mark.slow
def test_a_read_map_keeps_its_columns_beside_it(both_arms, tmp_path):
    """The columns of a map read from a file are stored beside it once and read from there
    after, equal to a fresh transposition of its bits; rewriting the file drops the stale ones."""
    from bimanual.reachability.columns import BinColumns

    left, right = both_arms
    path = tmp_path / "left.h5"
    left.save(path)
    first = BinColumns.of(ReachabilityMap.load(path))
    assert len(list(tmp_path.glob("left.h5.*.columns.npz"))) == 1
    again = BinColumns.of(ReachabilityMap.load(path))
    np.testing.assert_array_equal(again.words, BinColumns.of(left).words)
    np.testing.assert_array_equal(again.words, first.words)
    right.save(path)                                   # another map under the same name
    replaced = BinColumns.of(ReachabilityMap.load(path))
    np.testing.assert_array_equal(replaced.words, BinColumns.of(right).words)
    assert len(list(tmp_path.glob("left.h5.*.columns.npz"))) == 1


@pytest.mark.slow
def test_the_columns_beside_a_map_file_are_read_back_and_a_damaged_file_is_rebuilt(both_arms, tmp_path):
    """Compact columns read back from beside a lazily loaded map are the written ones (every
    array; the map's bits left in its file) and fuse as the per-voxel algorithm; a truncated
    or mismatched columns file is transposed again and rewritten, not trusted."""
    from bimanual.reachability.columns import BinColumns
    from bimanual.reachability.fusion import FusionMaps, fuse_per_voxel

    left, right = both_arms
    for name, reachability in (("left", left), ("right", right)):
        reachability.save(tmp_path / f"{name}.h5")
    written = BinColumns.of(ReachabilityMap.load(tmp_path / "left.h5"))
    (cache,) = tmp_path.glob("left.h5.*.columns.npz")
    lazy = ReachabilityMap.load(tmp_path / "left.h5", lazy=True)
    read = BinColumns.of(lazy)
    assert not isinstance(lazy.__dict__["_reached"], np.ndarray)             # the bits stayed in the file
    for name in ("words", "starts", "rows", "x_ranges", "z_levels"):
        np.testing.assert_array_equal(getattr(read, name), getattr(written, name))
    hand_1, hand_2 = facing_hands()
    maps = FusionMaps(lazy, ReachabilityMap.load(tmp_path / "right.h5", lazy=True))
    np.testing.assert_array_equal(maps.unconstrained(hand_1, hand_2).occupied,
                                  fuse_per_voxel(left, right, hand_1, hand_2, "unconstrained"))
    stored = dict(np.load(cache))
    for damage in ("truncated", "mismatched"):
        if damage == "truncated":
            cache.write_bytes(cache.read_bytes()[: cache.stat().st_size // 2])
        else:
            np.savez(cache, **{**stored, "words": stored["words"][:-1]})
        reloaded = ReachabilityMap.load(tmp_path / "left.h5", lazy=True)
        again = BinColumns.of(reloaded)
        np.testing.assert_array_equal(again.words, written.words)
        assert not isinstance(reloaded.__dict__["_reached"], np.ndarray)     # read for the transposition, not kept
        assert len(np.load(cache)["words"]) == len(written.words)           # rewritten whole


@pytest.mark.slow
def test_a_batch_of_distinct_pairs_fuses_as_each_pair_alone(both_arms):
    """More pairs than a block of the batch kernel (PAIR_BLOCK), in random relative poses (half
    of them sharing one relative rotation, so fused side by side, and one the same pair as
    another, so fused once for both): each batch volume equals the one-pair fusion's (itself
    the per-voxel algorithm's, above), and the first and the last against the per-voxel
    algorithm directly."""
    from scipy.spatial.transform import Rotation

    from bimanual.reachability.columns import PAIR_BLOCK
    from bimanual.reachability.fusion import FusionMaps, fuse_per_voxel

    left, right = both_arms
    maps = FusionMaps(left, right)
    count = PAIR_BLOCK + 5
    rng = np.random.default_rng(3)
    first, second = np.repeat(np.eye(4)[None], count, 0), np.repeat(np.eye(4)[None], count, 0)
    first[:, :3, :3] = Rotation.random(count, random_state=3).as_matrix()
    first[:, :3, 3] = [0.7, 0.0, 0.2]
    relative = Rotation.random(count, random_state=4).as_matrix()
    relative[count // 2:] = relative[count // 2]
    second[:, :3, :3] = first[:, :3, :3] @ relative
    second[:, :3, 3] = first[:, :3, 3] + rng.uniform(-0.2, 0.2, size=(count, 3))
    first[count - 2], second[count - 2] = first[1], second[1]
    volumes = maps.unconstrained_volumes(first, second).total
    alone = [maps.unconstrained(a, b).volume for a, b in zip(first, second)]
    np.testing.assert_allclose(volumes, alone, rtol=0, atol=1e-12)
    for k in (0, count - 1):
        assert volumes[k] == pytest.approx(fuse_per_voxel(left, right, first[k], second[k], "unconstrained").sum()
                                           * 0.1**3)
    assert np.count_nonzero(volumes) > count // 2


@pytest.mark.slow
def test_an_output_never_destroys_an_input_nor_writes_through_a_planted_link(both_arms, tmp_path):
    """`maps fuse A B --output A` and `maps export M --reuleaux M` are refused (exit 2, one line)
    with the map byte for byte as it was; a symlink planted at the old predictable temporary
    name OUT.partial is not written through."""
    left, right = both_arms
    files = [tmp_path / "left.h5", tmp_path / "right.h5"]
    left.save(files[0])
    right.save(files[1])
    grasps = []
    for name, hand in zip(("left", "right"), facing_hands()):
        grasps.append(tmp_path / f"{name}.json")
        grasps[-1].write_text(json.dumps({"world_T_tcp": hand.tolist()}))
    before = [f.read_bytes() for f in files]
    link = tmp_path / "alias.h5"
    link.symlink_to(files[0])
    commands = [["maps", "fuse", str(files[0]), str(files[1]), "--grasp-left", str(grasps[0]), "--grasp-right",
                 str(grasps[1]), "--output", str(files[0])],
                ["maps", "fuse", str(files[0]), str(files[1]), "--grasp-left", str(grasps[0]), "--grasp-right",
                 str(grasps[1]), "--output", str(link)],
                ["maps", "export", str(files[0]), "--reuleaux", str(files[0])]]
    for command in commands:
        result = subprocess.run([sys.executable, "-m", "bimanual.cli", *command], capture_output=True, text=True)
        assert result.returncode == 2 and "the output is the input" in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    assert [f.read_bytes() for f in files] == before
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"the user's own file\n")
    output = tmp_path / "reuleaux.h5"
    (tmp_path / "reuleaux.h5.partial").symlink_to(victim)
    subprocess.run([sys.executable, "-m", "bimanual.cli", "maps", "export", str(files[0]), "--reuleaux", str(output)],
                   capture_output=True, text=True, check=True)
    assert victim.read_bytes() == b"the user's own file\n"
    assert output.is_file() and not output.is_symlink() and output.stat().st_size > 0
    assert not list(tmp_path.glob(".reuleaux.h5.*.partial"))


@pytest.mark.slow
def test_a_build_checkpoints_by_time_as_well_as_by_batches(tmp_path):
    """With a batch checkpoint far away, a build stopped at its fourth batch has still saved
    the batches before it (checkpoint_seconds=0: after every batch), and resumes from them to
    the map of an uninterrupted build."""
    path, reference = tmp_path / "stopped.h5", tmp_path / "whole.h5"
    options = dict(voxel=0.2, directions=10, rolls=4, samples=60_000, batch_size=10_000, workers=1,
                   self_collision=False, checkpoint=10**6, checkpoint_seconds=0.0)
    seen = []

    def stop_at_the_fourth(q):
        seen.append(len(q))
        if len(seen) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_map("baxter", "left", path, on_batch=stop_at_the_fourth, **options)
    saved = ReachabilityMap.load(path)
    assert saved.samples > 0 and len(saved.coverage) == 3
    resumed = build_map("baxter", "left", path, **options)
    whole = build_map("baxter", "left", reference, **options)
    assert resumed.samples == whole.samples
    np.testing.assert_array_equal(resumed.reached, whole.reached)


@pytest.mark.slow
def test_a_damaged_cached_default_map_is_built_again(monkeypatch, capsys):
    """The default maps are a cache: a damaged one is rebuilt (saying so), not an error."""
    from bimanual.reachability import defaults

    small = {**defaults.default_spec(), "voxel": 0.2, "directions": 10, "rolls": 4, "samples": 20_000}
    monkeypatch.setattr(defaults, "default_spec", lambda: small)
    from bimanual.kinematics.robots import robot_setup

    path = defaults.default_map_path(robot_setup("baxter"), "left")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"not a map" * 100)
    rebuilt = defaults.default_map("baxter", "left")
    assert rebuilt.samples >= 20_000 and ReachabilityMap.load(path).samples == rebuilt.samples
    assert "building it again" in capsys.readouterr().err
    # its compact columns for fusion are written with it, and match the file's bits
    from bimanual.reachability.columns import BinColumns

    assert len(list(path.parent.glob(f"{path.name}.*.columns.npz"))) == 1
    loaded = ReachabilityMap.load(path)
    np.testing.assert_array_equal(BinColumns.of(loaded).to_reached(), loaded.reached)


@pytest.mark.slow
def test_twin_arms_share_one_default_map_moved_to_each_base(monkeypatch, tmp_path):
    """The two Pandas are twins: the right arm's default map is the left's moved by the bases'
    offset, built once. Against a map of the right arm built on its own (same seed, samples and
    bins): the same grid and the same cells. Baxter's mirror-image arms are no twins."""
    from bimanual.kinematics.robots import robot_setup
    from bimanual.reachability import defaults
    from bimanual.reachability.columns import BinColumns
    from bimanual.reachability.twins import twin_of

    small = {**defaults.default_spec(), "voxel": 0.2, "directions": 10, "rolls": 4, "samples": 20_000}
    monkeypatch.setattr(defaults, "default_spec", lambda: small)
    from bimanual.reachability import build as build_module

    builds, real_build = [], build_module.build_map
    monkeypatch.setattr(build_module, "build_map", lambda *a, **k: builds.append(a[1]) or real_build(*a, **k))
    setup = robot_setup("two_pandas")
    # a map filters its own robot's pairs; the other Panda's (checked by the IK step) are not its
    own = [pair for pair in setup.collision_pairs if pair[0] == pair[2] == "left_panda"]
    assert setup.map_collision_pairs("left") == own and len(own) < len(setup.collision_pairs) - 200
    assert twin_of(setup, "right") == "left" and twin_of(setup, "left") is None
    assert twin_of(robot_setup("baxter"), "right") is None
    right = defaults.default_map("two_pandas", "right")
    assert builds == ["left"]                                   # the right arm's map was not built
    left = defaults.default_map("two_pandas", "left")
    offset = setup.instances["right_panda"].world_T_base[:3, 3] - setup.instances["left_panda"].world_T_base[:3, 3]
    np.testing.assert_allclose(right.grid.lower - left.grid.lower, offset, atol=1e-12)
    on_its_own = real_build("two_pandas", "right", tmp_path / "right.h5", voxel=0.2, directions=10, rolls=4,
                            samples=20_000)
    np.testing.assert_allclose(on_its_own.grid.lower, right.grid.lower, atol=1e-9)
    assert on_its_own.grid.shape == right.grid.shape and on_its_own.reached_cells() > 1000
    np.testing.assert_array_equal(on_its_own.reached, right.reached)
    path = defaults.default_map_path(setup, "right")
    loaded = ReachabilityMap.load(path)
    assert loaded.identity.robot == "two_pandas" and loaded.identity.arm == "right"
    np.testing.assert_array_equal(BinColumns.of(loaded).to_reached(), loaded.reached)   # its columns, beside it


@pytest.mark.slow
def test_a_map_filtered_by_other_collision_pairs_is_refused(tmp_path):
    """A map file records the collision pairs it was filtered by. One without that record (made
    before the own-robot rule) is refused for an arm whose setup has other robots (the two
    Pandas: their maps also avoided the other one), taken for a one-robot setup (Baxter)."""
    import h5py

    for name, refused in (("two_pandas", True), ("baxter", False)):
        setup = robot_setup(name)
        path = tmp_path / f"{name}.h5"
        build_map(setup, "left", path, voxel=0.2, directions=10, rolls=4, samples=5_000)
        ReachabilityMap.load(path, arm_identity(setup, "left"))
        with h5py.File(path, "r+") as f:
            del f.attrs["collision_pairs"]
        if refused:
            with pytest.raises(MapFileError, match="filtered by other collision pairs"):
                ReachabilityMap.load(path, arm_identity(setup, "left"))
        else:
            ReachabilityMap.load(path, arm_identity(setup, "left"))
    from dataclasses import replace

    mine = arm_identity(robot_setup("two_pandas"), "left")
    with pytest.raises(MapFileError, match="filtered by other collision pairs"):
        mine.check(replace(mine, collision_pairs="another hash"), "F.h5")     # a marked file of other pairs


@pytest.mark.slow
def test_default_maps_load_on_a_thread_and_a_build_stops_when_asked(monkeypatch, tmp_path):
    """DefaultMapsAhead builds the missing default maps on a thread (the same map as a build in
    the caller's thread), raises a failure where the map is wanted, and leaves no thread behind;
    a build whose stop event is set ends before its next batch, writing nothing."""
    import threading

    from bimanual.errors import InvalidInputError
    from bimanual.reachability import defaults
    from bimanual.reachability.build import BuildStopped

    small = {**defaults.default_spec(), "voxel": 0.2, "directions": 10, "rolls": 4, "samples": 20_000}
    monkeypatch.setattr(defaults, "default_spec", lambda: small)
    setup = robot_setup("baxter")
    with defaults.DefaultMapsAhead(setup, ["left"]) as ahead:
        ahead.start()
        assert ahead.building or defaults.default_map_path(setup, "left").exists()
        ahead_map = ahead.get("left")
    assert not any(thread.name == "default-maps" for thread in threading.enumerate())
    direct = build_map(setup, "left", tmp_path / "left.h5", voxel=0.2, directions=10, rolls=4, samples=20_000)
    np.testing.assert_array_equal(ahead_map.reached, direct.reached)
    with defaults.DefaultMapsAhead(setup, ["middle"]) as failing:
        failing.start()
        with pytest.raises(InvalidInputError, match="no default map for baxter middle"):
            failing.get("middle")
    stop = threading.Event()
    stop.set()
    with pytest.raises(BuildStopped):
        build_map(setup, "right", tmp_path / "right.h5", voxel=0.2, directions=10, rolls=4, samples=20_000, stop=stop)
    assert not (tmp_path / "right.h5").exists()


@pytest.mark.slow
def test_two_commands_needing_one_missing_default_map_build_it_once(monkeypatch):
    """Two threads (each its own lock on the file, as two processes) ask for the same missing
    default map at once: one builds it, the other waits and reads it."""
    import threading

    from bimanual.reachability import defaults

    small = {**defaults.default_spec(), "voxel": 0.2, "directions": 10, "rolls": 4, "samples": 20_000}
    monkeypatch.setattr(defaults, "default_spec", lambda: small)
    builds, original = [], defaults._build_default

    def counted(*args):
        builds.append(args)
        return original(*args)

    monkeypatch.setattr(defaults, "_build_default", counted)
    results = []
    threads = [threading.Thread(target=lambda: results.append(defaults.default_map("baxter", "right")))
               for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(builds) == 1 and len(results) == 2
    np.testing.assert_array_equal(results[0].reached, results[1].reached)
