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
