"""`saurian hardware --record` and `saurian replay`: the standalone page that
replays a run from its log, in a real browser; the run record a replay reads;
every bad input in one line."""

import json
import shutil

import numpy as np
import pytest
from PIL import Image

from saurian_drake.cli import main
from saurian_drake.experiments.browser import screenshots
from saurian_drake.experiments.runs import RUN_RECORD, load_run
from saurian_drake.experiments.walk import DEFAULT_SCENARIO, walk, write_outputs
from saurian_drake.systems.scenario import load_scenario
from tests.test_cli import one_error_line
from tests.test_scenario import DIAGRAMS

HIL = DIAGRAMS / "hil_virtual_can.yaml"


def _pixels(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=float)


def _plays_a_robot_that_moves(page, tmp_path):
    """The page, in Chromium: no JavaScript error, a robot drawn, and it
    moves (between some two of several moments: a loaded machine may load
    the page late)."""
    shots = {tmp_path / f"at_{ms}.png": ms for ms in (400, 1000, 1600, 2200)}
    assert screenshots(page.as_uri(), shots) == []
    images = [_pixels(p) for p in shots]
    for image in images:
        assert image.std() > 20
        assert (np.abs(image - 255).sum(axis=2) > 100).mean() > 0.02
    moved = [np.abs(a - b).sum(axis=2).astype(bool).mean() for a, b in zip(images, images[1:])]
    assert max(moved) > 0.005, moved


@pytest.fixture(scope="module")
def hardware_run(tmp_path_factory):
    """`saurian hardware --emulate --record` (lockstep over virtual buses), 4 steps."""
    root = tmp_path_factory.mktemp("hardware")
    code = main(
        [
            "hardware",
            str(HIL),
            "--emulate",
            "--steps",
            "4",
            "--output",
            str(root / "run"),
            "--record",
            str(root / "replay.html"),
        ]
    )
    return code, root


@pytest.fixture(scope="module")
def walk_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("walk") / "run"
    scenario = load_scenario(DEFAULT_SCENARIO)
    write_outputs(walk(scenario=scenario, steps=2), folder, scenario)
    return folder


def test_a_hardware_run_records_its_replay(hardware_run, tmp_path):
    code, root = hardware_run
    assert code == 0
    record = json.loads((root / "run" / RUN_RECORD).read_text())
    assert record["kind"] == "hardware" and record["robot"] == "saurian"
    # hil_virtual_can.yaml walks on level ground at z = 0.
    segments = np.asarray(record["terrain_segments"])
    assert segments.shape[1] == 4 and np.all(segments[:, [1, 3]] == 0)
    assert load_run(root / "run").metrics["steps"] == 4
    _plays_a_robot_that_moves(root / "replay.html", tmp_path)


def test_replay_of_a_hardware_run_written_earlier(hardware_run, tmp_path, capsys):
    _, root = hardware_run
    page = tmp_path / "again.html"
    assert main(["replay", str(root / "run"), "--record", str(page)]) == 0
    assert "4 steps" in capsys.readouterr().out
    _plays_a_robot_that_moves(page, tmp_path)


def test_replay_of_a_walk_folder_by_default_into_it(walk_folder, tmp_path, caplog):
    run = tmp_path / "walk"
    shutil.copytree(walk_folder, run)
    assert main(["replay", str(run)]) == 0
    assert (run / "replay.html").is_file()
    # A folder without a run record (the walk's outputs alone): the default
    # robot, and it says so.
    assert "no run.json" in caplog.text
    assert main(["replay", str(run), "--scenario", str(DEFAULT_SCENARIO)]) == 0


def test_saurian_walk_records_its_robot_and_terrain(tmp_path):
    out = tmp_path / "walk"
    args = ["walk", str(DIAGRAMS / "rabbit" / "walk.yaml"), "--steps", "1", "--no-stability"]
    assert main([*args, "--output", str(out)]) == 0
    record = json.loads((out / RUN_RECORD).read_text())
    assert record["kind"] == "walk" and record["robot"] == "rabbit"


def test_a_bad_record_is_refused_before_the_run(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["hardware", str(HIL), "--emulate", "--steps", "1", "--output", str(out)]
    assert main([*args, "--record", str(tmp_path)]) == 2
    one_error_line(capsys, "--record", tmp_path, "is a folder")
    assert not out.exists()


@pytest.mark.parametrize(
    "case, needle",
    [
        ("missing", "does not exist"),
        ("a file", "is a file"),
        ("empty", "not a run folder"),
        ("garbage", "log.npz"),
        ("no samples", "0 samples"),
    ],
)
def test_a_folder_that_is_not_a_run_is_one_line(walk_folder, tmp_path, capsys, case, needle):
    folder = tmp_path / "folder"
    if case == "a file":
        folder.write_text("x")
    elif case != "missing":
        folder.mkdir()
    if case in ("garbage", "no samples"):
        shutil.copy(walk_folder / "metrics.json", folder)
        with np.load(walk_folder / "log.npz") as data:
            logs = {k: data[k][:0] for k in data.files}
        if case == "garbage":
            (folder / "log.npz").write_bytes(b"PK not really")
        else:
            np.savez(folder / "log.npz", **logs)
    page = tmp_path / "page.html"
    assert main(["replay", str(folder), "--record", str(page)]) == 2
    one_error_line(capsys, "RUN_DIR", folder, needle)
    assert not page.exists()


def test_bad_record_and_scenario_options_are_one_line(walk_folder, tmp_path, capsys):
    assert main(["replay", str(walk_folder), "--record", str(tmp_path)]) == 2
    one_error_line(capsys, "--record", "is a folder")
    missing = tmp_path / "nowhere.yaml"
    assert (
        main(
            [
                "replay",
                str(walk_folder),
                "--record",
                str(tmp_path / "p.html"),
                "--scenario",
                str(missing),
            ]
        )
        == 2
    )
    one_error_line(capsys, missing)
    assert not (tmp_path / "p.html").exists()
