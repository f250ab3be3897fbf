"""The wheel carries every package, the robots' folders and the scenarios."""

from pathlib import Path

import tomllib

from saurian_drake.model.resources import robot_folder, scenario_path, shipped_robots

ROOT = Path(__file__).resolve().parent.parent


def _setuptools():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_the_package_list_is_the_tree():
    """The code's packages (with __init__.py), the mapped folders, and every
    data folder under them (a robot's folder, another robot's scenarios)."""
    config = _setuptools()
    mapped = config["package-dir"]
    code = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "saurian_drake").rglob("__init__.py")
    }
    data = {
        f"{package}.{sub.name}"
        for package, folder in mapped.items()
        for sub in (ROOT / folder).iterdir()
        if sub.is_dir() and not (sub / "__init__.py").exists() and not sub.name.startswith("_")
    }
    assert set(config["packages"]) == code | set(mapped) | data
    for package, folder in mapped.items():
        assert (ROOT / folder / "__init__.py").is_file(), package


def test_every_scenario_and_robot_file_is_package_data():
    """Every file of a robot's folder and every scenario is in its package's data."""
    config = _setuptools()
    patterns = config["package-data"]
    mapped = tuple(config["package-dir"])
    for package in config["packages"]:
        if not package.startswith(mapped):  # code, not data
            continue
        root = ROOT / _folder(config, package)
        shipped = {p for pattern in patterns.get(package, []) for p in root.glob(pattern)}
        wanted = {p for p in root.iterdir() if p.suffix in (".yaml", ".urdf", ".json", ".dbc")}
        assert wanted <= shipped, (package, wanted - shipped)


def _folder(config, package: str) -> Path:
    """The folder of a package, by the package-dir map or its name."""
    for name, folder in config["package-dir"].items():
        if package == name or package.startswith(name + "."):
            return Path(folder, *package[len(name) :].split(".")[1:])
    return Path(*package.split("."))


def test_resources_are_the_repository_files():
    assert shipped_robots() == ("rabbit", "saurian")
    for name in shipped_robots():
        assert robot_folder(name).resolve() == (ROOT / "urdf" / name).resolve()
    assert scenario_path("walk.yaml").read_text() == (ROOT / "diagrams/walk.yaml").read_text()
    assert scenario_path("campaigns/limits.yaml").is_file()
