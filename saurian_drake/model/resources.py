"""The files shipped with the package: the robots' folders and the scenarios.

The repository keeps them at its top level (`urdf/`, `diagrams/`); the wheel
carries them as the packages `saurian_drake.urdf` and `saurian_drake.diagrams`
(`pyproject.toml` maps the folders), so an installed copy finds them through
`importlib.resources` whether it is editable or not.
"""

from importlib import resources
from pathlib import Path


def _shipped(package: str, name: str) -> Path:
    return Path(str(resources.files(package).joinpath(name)))


def robot_folder(name: str) -> Path:
    """The shipped robot `name`'s folder (e.g. "saurian": `urdf/saurian/`)."""
    return _shipped("saurian_drake.urdf", name)


def shipped_robots() -> tuple[str, ...]:
    """The names of the shipped robots: the folders of `urdf/` with a robot file."""
    root = Path(str(resources.files("saurian_drake.urdf")))
    return tuple(sorted(p.parent.name for p in root.glob("*/robot.yaml")))


def scenario_path(name: str) -> Path:
    """The shipped scenario `name`, relative to `diagrams/` (e.g. "walk.yaml",
    "campaigns/limits.yaml")."""
    return _shipped("saurian_drake.diagrams", name)
