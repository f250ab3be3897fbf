"""The wheel carries every package, the robots' URDFs and the scenarios."""

from pathlib import Path

import tomllib

from saurian_drake.model.resources import scenario_path, urdf_path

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
    data = {"saurian_drake.data"}
    assert set(config["packages"]) == code | data | set(mapped)
    for package, folder in mapped.items():
        assert (ROOT / folder / "__init__.py").is_file(), package


def test_every_scenario_and_urdf_is_package_data():
    config = _setuptools()
    patterns = config["package-data"]
    for package, folder in config["package-dir"].items():
        shipped = {
            p.name
            for pattern in patterns[package]
            for p in (ROOT / folder).glob(pattern)
        }
        wanted = {p.name for p in (ROOT / folder).iterdir() if p.suffix in (".yaml", ".urdf")}
        assert wanted <= shipped, (package, wanted - shipped)


def test_resources_are_the_repository_files():
    assert urdf_path("saurian.urdf").read_bytes() == (ROOT / "urdf/saurian.urdf").read_bytes()
    assert scenario_path("walk.yaml").read_text() == (ROOT / "diagrams/walk.yaml").read_text()
    assert scenario_path("campaigns/limits.yaml").is_file()
