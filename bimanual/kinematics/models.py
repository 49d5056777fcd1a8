"""Loading models of example-robot-data with pinocchio: robots, their collision geometry, SRDFs."""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

from bimanual.errors import InvalidInputError


def _loaders():
    import example_robot_data

    return example_robot_data


def robot_names() -> list[str]:
    """The model names example-robot-data's loaders know."""
    return sorted(_loaders().ROBOTS)


@lru_cache(maxsize=16)
def load_robot(name: str, visual: bool = False):
    """The RobotWrapper of an example-robot-data model (model, collision_model, q0, urdf, srdf;
    visual_model, with ``visual``, else an empty one).

    The visual meshes are most of a load's time (0.46 of 0.53 s for the Panda) and only the
    viewer draws them, so by default the loader builds the collision geometry alone.
    Raises InvalidInputError for an unknown name, listing the known ones.
    """
    loaders = _loaders()
    if name not in loaders.ROBOTS:
        raise InvalidInputError(f"unknown example-robot-data model {name!r}; known: {', '.join(robot_names())}")
    if visual:
        loader = loaders.ROBOTS[name]()
    else:
        from example_robot_data import utils

        wrapper = utils.RobotWrapper             # the loaders build through this name
        utils.RobotWrapper = _CollisionOnlyWrapper
        try:
            loader = loaders.ROBOTS[name]()
        finally:
            utils.RobotWrapper = wrapper
    robot = loader.robot
    robot.urdf = str(Path(loader.df_path).resolve())
    srdf = getattr(loader, "srdf_path", None)
    robot.srdf = str(Path(srdf).resolve()) if srdf and Path(srdf).exists() else None
    robot.q0 = getattr(loader.robot, "q0", None)
    return robot


class _CollisionOnlyWrapper:
    """pinocchio's RobotWrapper as example-robot-data's loaders call it, building a URDF's
    model and collision geometry only (an empty visual model); SDF models as usual."""

    @staticmethod
    def BuildFromURDF(filename, package_dirs=None, root_joint=None, *args, **kwargs):  # noqa: N802 (pinocchio's name)
        import pinocchio as pin
        from pinocchio.robot_wrapper import RobotWrapper

        model, collision = pin.buildModelsFromUrdf(filename, package_dirs, root_joint,
                                                   geometry_types=[pin.GeometryType.COLLISION])
        return RobotWrapper(model, collision, pin.GeometryModel())

    @staticmethod
    def BuildFromSDF(*args, **kwargs):  # noqa: N802
        from pinocchio.robot_wrapper import RobotWrapper

        return RobotWrapper.BuildFromSDF(*args, **kwargs)


def file_sha256(path: str) -> str:
    """SHA-256 of a file (to pin a URDF to the maps and grasps built with it)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class UrdfRobot:
    """A robot of the user's URDF, as :func:`load_robot` gives an example-robot-data one: its
    pinocchio model and collision geometry (with the SRDF's self-collision pairs, when an SRDF
    is given), its reference posture ``q0`` (the SRDF's "default", else "half_sitting", else
    first reference configuration; None without one: neutral), and the resolved ``urdf`` and ``srdf`` paths."""

    def __init__(self, model, collision_model, q0, urdf: str, srdf: str | None):
        self.model, self.collision_model, self.q0, self.urdf, self.srdf = model, collision_model, q0, urdf, srdf


@lru_cache(maxsize=8)
def load_urdf_robot(urdf: str, srdf: str | None = None, package_dirs: tuple[str, ...] = (),
                    stamp: str = "") -> UrdfRobot:
    """The robot of a URDF file (and SRDF, and the folders ``package://`` meshes are found in;
    ``stamp``: the files' content hash, so that a changed file is read again). A file that is
    missing or cannot be read, or a collision mesh that cannot be, is one InvalidInputError."""
    import pinocchio as pin

    for path, what in ((urdf, "URDF"), (srdf, "SRDF")):
        if path is not None and not Path(path).is_file():
            raise InvalidInputError(f"{path}: no such {what} file")
    try:
        model, collision = pin.buildModelsFromUrdf(urdf, list(package_dirs), geometry_types=[pin.GeometryType.COLLISION])
    except (RuntimeError, ValueError, OSError) as error:
        raise InvalidInputError(f"{urdf}: cannot build the robot ({' '.join(str(error).split())[:300]})") from None
    q0 = None
    if srdf is not None:
        try:
            collision.addAllCollisionPairs()
            pin.removeCollisionPairs(model, collision, srdf)
            pin.loadReferenceConfigurations(model, srdf)
        except (RuntimeError, ValueError, OSError) as error:
            raise InvalidInputError(f"{srdf}: cannot read the SRDF ({' '.join(str(error).split())[:300]})") from None
        references = {item.key(): item.data() for item in model.referenceConfigurations}
        q0 = next((references[name] for name in ("default", "half_sitting") if name in references),
                  next(iter(references.values()), None))
    return UrdfRobot(model, collision, None if q0 is None else q0.copy(), str(Path(urdf).resolve()),
                     None if srdf is None else str(Path(srdf).resolve()))
