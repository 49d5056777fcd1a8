"""What every command group shares: reading JSON files, printing a result as JSON or a table,
running a planner."""

from __future__ import annotations

import argparse
import json
import math
import sys
from contextlib import contextmanager, redirect_stdout
from pathlib import Path

from bimanual.files import atomic_output

RAY_HELP = ("run the batches on a Ray cluster: HOST:PORT or auto joins one, no address starts a local "
            "instance (--workers: its CPUs); this process alone writes the file")


def object_spec(name: str, scale: float = 1.0, mass=None, density=None, friction=None):
    """The object spec of resolve_object for a command's --object: a catalogue name (with
    another ``friction`` if given), or for a mesh file the user mesh with its scale, mass or
    density and friction (default 0.5)."""
    from bimanual.errors import InvalidInputError
    from bimanual.geometry.objects import MESH_SUFFIXES

    if Path(name).suffix.lower() in MESH_SUFFIXES:
        return {"mesh": name, "scale": scale, "mass": mass, "density": density,
                "friction": 0.5 if friction is None else friction, "name": Path(name).stem}
    if mass is not None or density is not None:
        raise InvalidInputError("--mass and --density are for mesh files; catalogue objects have their own")
    return name if friction is None else {"catalogue": name, "friction": friction}


def add_object_options(parser, what: str = "the object", required: bool = True) -> None:
    """--object (a catalogue name or a mesh file) and the mesh file's --scale, --mass,
    --density and --friction; read them with :func:`object_of`."""
    parser.add_argument("--object", required=required, default=None,
                        help=f"{what}: an object of 'bimanual objects list', or a mesh file (STL, OBJ, PLY, GLB, DAE)")
    parser.add_argument("--scale", type=number(0, above=True), default=1.0,
                        help="mesh file units to metres (e.g. 0.001 for mm)")
    parser.add_argument("--mass", type=number(0, above=True), default=None, help="mesh file: the object's mass, kg")
    parser.add_argument("--density", type=number(0, above=True), default=None,
                        help="mesh file: density, kg/m^3 (instead of --mass)")
    parser.add_argument("--friction", type=number(0), default=None,
                        help="friction coefficient: a mesh file's (default 0.5), or another one for a catalogue "
                             "object (e.g. 0.4, the characterisation paper's setting)")


def object_of(args):
    """The object spec of the --object options of :func:`add_object_options`."""
    return object_spec(args.object, args.scale, args.mass, args.density, args.friction)


def add_ray_option(parser) -> None:
    parser.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS", help=RAY_HELP)


@contextmanager
def ray_cluster(args):
    """The bimanual.cluster.RayCluster of ``--ray`` for the command's run, None without it
    (Ray is then not imported). Ray's messages to the driver (a worker died, ...) go to
    standard error: standard output stays the command's answer."""
    if getattr(args, "ray", None) is None:
        yield None
        return
    from bimanual.cluster import RayCluster

    with RayCluster(None if args.ray == "local" else args.ray, args.workers) as cluster, redirect_stdout(sys.stderr):
        yield cluster


def ray_summary(summary: dict, cluster) -> dict:
    """A build's summary with, on a cluster, the Ray workers that ran its batches and the cluster's CPUs."""
    if cluster is not None:
        summary.update(ray_workers=len(cluster.workers_seen), ray_cpus=cluster.cpus)
    return summary


def read_json(path: Path):
    """The JSON document of a file; InvalidInputError saying what is wrong with it."""
    from bimanual.files import read_json_file

    return read_json_file(path)


def pose_file(path: Path, key: str):
    """A 4x4 rigid pose from a JSON file: {key: 4x4}, {"pose": 4x4} or a 4x4 list."""
    from bimanual.spatial import rigid_pose

    data = read_json(path)
    if isinstance(data, dict):
        data = data.get(key, data.get("pose"))
    return rigid_pose(data, f"{path}: the pose (a 4x4 list, or its \"{key}\")")


def emit(value, as_json: bool, table=None) -> None:
    """Print ``value`` as JSON, or through ``table(value) -> str`` when given and not as_json."""
    if as_json or table is None:
        print(json.dumps(value, indent=2))
    else:
        print(table(value))


def integer(low: int | None = None, high: int | None = None):
    """An argparse type: an integer within [low, high] (either bound optional)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if (low is not None and value < low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"must be {_range(low, high)}, got {value}")
        return value
    return parse


def number(low: float | None = None, high: float | None = None, above: bool = False):
    """An argparse type: a finite number within [low, high] (> low with ``above``)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not math.isfinite(value) or (low is not None and (value <= low if above else value < low)) \
                or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"must be a finite number {_range(low, high, above)}, got {text}")
        return value
    return parse


def _range(low, high, above: bool = False) -> str:
    if low is not None and high is not None:
        return f"from {low} to {high}" if not above else f"above {low} and at most {high}"
    if low is not None:
        return f"{'>' if above else '>='} {low}"
    return f"<= {high}" if high is not None else ""


def number_list(text: str, what: str) -> tuple[float, ...]:
    """Comma-separated finite numbers."""
    from bimanual.errors import InvalidInputError

    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InvalidInputError(f"{what} must be numbers separated by commas, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise InvalidInputError(f"{what} must be finite numbers")
    return values


def run_planner(make_plan, total: int, label: str, args, draw, summary, failure: str) -> int:
    """Run a planner with a progress bar (``make_plan(bar) -> document``, a record with
    ``to_json``), write ``args.output`` and ``args.picture`` (``draw(document's JSON, path)``),
    print the document (JSON with ``args.json``, else ``summary`` of its JSON); exit status
    0, or 3 when no plan is found (the one-line message starts with ``failure``, the document
    still written)."""
    import sys

    from bimanual.planning.shared import NoPlanError
    from bimanual.progress import Progress

    status = 0
    with Progress(total, label) as bar:
        try:
            document = make_plan(bar)
        except NoPlanError as error:
            print(f"bimanual: {failure}: {error}", file=sys.stderr)
            document, status = error.document, 3
    document = document.to_json()
    if args.output:
        with atomic_output(args.output) as temporary:
            temporary.write_text(json.dumps(document, indent=1))
    if args.picture:
        draw(document, args.picture)
    emit(document, args.json, summary)
    return status


def default_db() -> str:
    """The grasp database of plans: in the user's cache folder (built once, then reused)."""
    from bimanual.db import SCHEMA_VERSION
    from bimanual.resources import user_cache

    folder = user_cache()
    folder.mkdir(parents=True, exist_ok=True)
    return str(folder / f"grasps-v{SCHEMA_VERSION}.db")     # an older bimanual's database stays as it was


def pose_from_text(text: str):
    """A world pose from x,y,z,roll,pitch,yaw (m, rad; R = Rz(yaw) Ry(pitch) Rx(roll)) or a JSON
    file ({"world_T_object": 4x4}, {"pose": 4x4} or a 4x4 list)."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from bimanual.errors import InvalidInputError

    if text.endswith(".json"):
        return pose_file(Path(text), "world_T_object")
    values = number_list(text, "a pose")
    if len(values) != 6:
        raise InvalidInputError("a pose is x,y,z,roll,pitch,yaw (m, rad) or a JSON file")
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("xyz", values[3:]).as_matrix()
    pose[:3, 3] = values[:3]
    return pose


def object_pose(text: str | None, setup, target):
    """world_T_object from --object-pose (see :func:`pose_from_text`), or by default resting on
    the setup's table in front."""
    from bimanual.planning.scene import Table, resting_pose

    if text is None:
        return resting_pose(Table.of(setup), target.mesh)
    return pose_from_text(text)


def arm_maps(setup, args) -> dict:
    """{arm: ReachabilityMap} of --map-left and --map-right (a map of another robot or arm is
    refused, naming the mismatch); an arm without one gets the setup's default map."""
    from bimanual.reachability.build import arm_identity
    from bimanual.reachability.maps import ReachabilityMap

    return {arm: ReachabilityMap.load(path, arm_identity(setup, arm))
            for arm, path in (("left", args.map_left), ("right", args.map_right)) if path is not None}


def add_map_options(parser) -> None:
    parser.add_argument("--map-left", default=None, help="the left arm's map (default: the setup's default map)")
    parser.add_argument("--map-right", default=None, help="the right arm's map (default: the setup's default map)")
