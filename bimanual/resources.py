"""Where the data folders of the layout (robots/, objects/, maps/) are, and the user's cache folder.

An installed bimanual carries them as the packages bimanual.robot_data, .object_data and
.map_data (see pyproject.toml); run from a source checkout (python -m ..., pytest) they are
the top-level folders beside the bimanual/ package.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

PACKAGES = {"robots": "bimanual.robot_data", "objects": "bimanual.object_data", "maps": "bimanual.map_data"}


def data_folder(kind: str):
    """The folder (a Traversable / Path) of robots, objects or maps."""
    try:
        return resources.files(PACKAGES[kind])
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[1] / kind


def user_cache(*parts: str) -> Path:
    """A path in the user's cache folder of bimanual: ``$XDG_CACHE_HOME/bimanual`` (default
    ``~/.cache/bimanual``), then ``parts``. Nothing is created."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache", "bimanual", *parts)
