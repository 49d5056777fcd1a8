"""Shared helpers: random contact sets and independent references (linear programs, qhull);
every test's own cache folder."""

import os
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from bimanual.grasp.contacts import ContactSet

# docs/own-robot.md's example: a setup file of two arms that are not example-robot-data's
EXAMPLE_SETUP = str(Path(__file__).resolve().parents[1] / "docs" / "examples" / "two_arm_cell" / "setup.json")


def random_contacts(rng, count, friction=0.5, radius=0.05, tilt=0.4, actuators=None, **kwargs):
    """Contacts on a sphere-like object with inward normals tilted by up to ``tilt`` rad."""
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    positions = directions * radius * rng.uniform(0.8, 1.2, size=(count, 1))
    normals = -directions + tilt * rng.normal(size=(count, 3)) / np.sqrt(3)
    return ContactSet.create(positions, normals, friction, actuators=actuators, **kwargs)


def force_closure_contacts(rng, count, friction=0.5, **kwargs):
    """random_contacts drawn again until GWS_S holds a ball (eps > 0 by qhull, independent)."""
    from bimanual.grasp.epsilon import epsilon_qhull
    from bimanual.grasp.wrench_space import GraspWrenchSpace

    for _ in range(200):
        contacts = random_contacts(rng, count, friction, **kwargs)
        if epsilon_qhull(GraspWrenchSpace(contacts, "S", 6).explicit_points()) > 1e-3:
            return contacts
    raise AssertionError("no force-closure contact set drawn")


def q_alpha_linear_program(space, direction):
    """max s with s d in the linearised GWS, written as a primal LP over the explicit
    primitive wrenches (independent of the support-function code): each contact (GWS_F),
    actuator (GWS_U) or the whole grasp (GWS_S) picks a sub-convex combination of its wrenches."""
    generators = space._generators
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    if space.kind == "S":
        groups = [generators.reshape(-1, 6)]
    elif space.kind == "F":
        groups = list(generators)
    else:
        groups = [generators[row].reshape(-1, 6) for row in space.actuation_matrix if row.any()]
    columns = np.vstack(groups)
    count = len(columns)
    cost = np.zeros(count + 1)
    cost[0] = -1.0
    equality = np.hstack([direction[:, None], -columns.T])
    budget = np.zeros((len(groups), count + 1))
    start = 1
    for row, group in enumerate(groups):
        budget[row, start:start + len(group)] = 1.0
        start += len(group)
    result = linprog(cost, A_ub=budget, b_ub=np.ones(len(groups)), A_eq=equality, b_eq=np.zeros(6),
                     bounds=[(0, None)] * (count + 1), method="highs")
    assert result.status == 0
    return result.x[0]


def point_set_q_alpha_linear_program(points, direction):
    """max s with s d in conv(points and the origin), by a primal LP."""
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    count = len(points)
    cost = np.zeros(count + 1)
    cost[0] = -1.0
    equality = np.hstack([direction[:, None], -np.asarray(points).T])
    budget = np.hstack([[0.0], np.ones(count)])[None]
    result = linprog(cost, A_ub=budget, b_ub=[1.0], A_eq=equality, b_eq=np.zeros(len(direction)),
                     bounds=[(0, None)] * (count + 1), method="highs")
    assert result.status == 0
    return result.x[0]


def normal_force_limited_q_alpha(contacts, direction, kind, edges=256, groups=None):
    """max s with s d a sum of contact wrenches whose *normal* forces obey the limits, by an LP
    over cone edges built here (edge n + mu (cos a u + sin a v): normal component exactly 1),
    independent of the package's cones and support functions. Per contact the normal forces
    sum to at most L_i (GWS_F); per actuator sum_i f_n,i / L_i <= 1 (GWS_U; ``groups``, lists
    of contact indices, default the contacts' actuators)."""
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    columns, owners = [], []
    for index, (p, n, mu) in enumerate(zip(contacts.positions, contacts.normals, contacts.friction)):
        u = np.cross(n, [0.3, 0.5, 0.8])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        for angle in 2 * np.pi * np.arange(edges) / edges + 0.123:
            force = n + mu * (np.cos(angle) * u + np.sin(angle) * v)
            columns.append(np.concatenate([force, np.cross(p - contacts.center_of_mass, force) / contacts.torque_scale]))
            owners.append(index)
    columns, owners = np.array(columns).T, np.array(owners)
    if groups is None:
        groups = [[i] for i in range(contacts.count)] if kind == "F" else \
            [list(np.flatnonzero(row)) for row in contacts.actuation_matrix > 0.5]
    budget = np.zeros((len(groups), len(owners) + 1))
    for row, members in enumerate(groups):
        for i in members:
            budget[row, 1:][owners == i] = 1.0 / contacts.force_limits[i]
    cost = np.zeros(len(owners) + 1)
    cost[0] = -1.0
    result = linprog(cost, A_ub=budget, b_ub=np.ones(len(groups)), A_eq=np.hstack([direction[:, None], -columns]),
                     b_eq=np.zeros(6), bounds=[(0, None)] * (len(owners) + 1), method="highs")
    assert result.status == 0
    return result.x[0]


# numba compiles the map build's kernels once per install (then its cache on disk serves every
# process), in about half a minute. On two workers, one runs the test files that build maps
# (the viewer's last) and the other every other file, the planner's last: it builds maps too,
# and by then they are compiled (no kernel is compiled twice at once). The two workers end
# about together (cold: 168 + 129 + 39 s of map files against 331 s of the others).
MAP_FILES = ["test_reachability", "test_ray", "test_view"]
LAST_FILES = ["test_planning"]


def pytest_collection_modifyitems(config, items):
    """A test file's tests share a worker (pytest-xdist's --dist loadgroup), and so its
    fixtures; the map files go first (--no-loadscope-reorder). On more than two workers, and
    in the fast tier (-m "not slow", which builds no map), every other file is a group of its
    own."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    fast_tier = "not slow" in (config.getoption("markexpr") or "")     # no map builds: every file its own group

    def module(item):
        return item.module.__name__.rpartition(".")[2]

    def group(item):
        if fast_tier:
            return module(item)
        if module(item) in MAP_FILES:
            return "map_files"
        return "other_files" if workers <= 2 else module(item)

    def order(item):
        name = module(item)
        return (name not in MAP_FILES, LAST_FILES.index(name) if name in LAST_FILES else -1,
                MAP_FILES.index(name) if name in MAP_FILES else 0)

    for item in items:
        item.add_marker(pytest.mark.xdist_group(group(item)))
    items.sort(key=order)


@pytest.fixture(scope="session", autouse=True)
def session_cache_folder(tmp_path_factory):
    """The session's fixtures write into a cache folder of the session, never the user's. Every
    subprocess (a CLI run in another working folder, a Ray worker) imports the bimanual this
    session tests (``PYTHONPATH``), and so shares its compiled kernels (numba caches them
    beside the source: another copy, such as the installed one, would compile them again)."""
    import bimanual

    package_parent = str(Path(bimanual.__file__).resolve().parent.parent)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("session-cache")))
        patch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [package_parent, os.environ.get("PYTHONPATH")])))
        yield


@pytest.fixture(autouse=True)
def own_cache_folder(tmp_path_factory, monkeypatch):
    """Every test has a cache folder of its own (``XDG_CACHE_HOME``, which its subprocesses inherit)."""
    folder = tmp_path_factory.mktemp("cache")
    monkeypatch.setenv("XDG_CACHE_HOME", str(folder))
    return folder


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def panda_side_squeeze():
    """The Panda gripper squeezing the 193 g cylinder's side: approach along -x, jaws closing
    along the object's y axis. Returns (hand, target, object_T_hand, grasp)."""
    from bimanual.geometry.objects import catalogue_object
    from bimanual.kinematics.hands import hand_model
    from bimanual.synthesis.approach import Hypothesis, hand_pose
    from bimanual.synthesis.grasps import synthesize

    hand, target = hand_model("panda_gripper"), catalogue_object("cylinder_193g")
    object_T_hand = hand_pose(np.array([0.025, 0, 0]), np.array([-1.0, 0, 0]), 0.0, 0.01,
                              hand.spec.approach_axis, hand.spec.palm_point)
    hypothesis = Hypothesis(0, object_T_hand, "open", 0, 0.0, 0.01, 0.0)
    return hand, target, object_T_hand, synthesize(hand, target, target.collision_body(), hypothesis)
