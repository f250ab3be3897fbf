"""The wheel carries every package, the robots' folders and the scenarios."""

from pathlib import Path

import tomllib

from saurian_drake.model.resources import robot_folder, scenario_path, shipped_robots

ROOT = Path(__file__).resolve().parent.parent


def _setuptools():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_the_package_list_is_the_tree():
    config = _setuptools()
    mapped = config["package-dir"]
    code = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "saurian_drake").rglob("__init__.py")
    }
    assert set(config["packages"]) == code | set(mapped)
    for package, folder in mapped.items():
        assert (ROOT / folder / "__init__.py").is_file(), package


def test_every_scenario_and_robot_file_is_package_data():
    """Every file of a robot's folder and every scenario, in subfolders too
    (a subfolder with an __init__.py is a package of its own)."""
    config = _setuptools()
    patterns = config["package-data"]
    for package, folder in config["package-dir"].items():
        root = ROOT / folder
        shipped = {p for pattern in patterns[package] for p in root.glob(pattern)}
        wanted = {
            p
            for p in root.rglob("*")
            if p.suffix in (".yaml", ".urdf", ".json", ".dbc")
            and not (p.parent != root and (p.parent / "__init__.py").is_file())
        }
        assert wanted <= shipped, (package, wanted - shipped)


def test_resources_are_the_repository_files():
    assert shipped_robots() == ("rabbit", "saurian")
    for name in shipped_robots():
        assert robot_folder(name).resolve() == (ROOT / "urdf" / name).resolve()
    assert scenario_path("walk.yaml").read_text() == (ROOT / "diagrams/walk.yaml").read_text()
    assert scenario_path("campaigns/limits.yaml").is_file()
