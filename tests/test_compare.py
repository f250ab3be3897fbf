"""`saurian compare`: two runs side by side, the response lag that shows a
drive's delay, the common time base, and every bad input in one line."""

import json
import shutil

import numpy as np
import pytest

from saurian_drake.cli import main
from saurian_drake.experiments.compare import OUTPUT_FILES, compare_runs, response_lag
from saurian_drake.experiments.runs import load_run
from saurian_drake.experiments.walk import DEFAULT_SCENARIO, walk, write_outputs
from saurian_drake.systems.scenario import load_scenario
from tests.test_cli import one_error_line

# The measured state in a walk's log (what a drive's delay holds back).
MEASURED = ("hip_xz", "q_T", "joints", "hip_rates", "q_T_rate", "joint_rates")


def _write(folder, logs, metrics):
    folder.mkdir(parents=True)
    np.savez_compressed(folder / "log.npz", **logs)
    (folder / "metrics.json").write_text(json.dumps(metrics))
    return folder


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Walks of 3 and 2 steps; the 3-step walk with its measurement one
    sample late (as a drive that replies with the state at a command's
    arrival), and sampled every other tick."""
    root = tmp_path_factory.mktemp("runs")
    scenario = load_scenario(DEFAULT_SCENARIO)
    folders = {}
    for name, steps in (("three", 3), ("two", 2)):
        result = walk(scenario=scenario, steps=steps)
        write_outputs(result, root / name, scenario)
        folders[name] = root / name
    three = load_run(folders["three"])
    late = dict(three.logs)
    for key in MEASURED:
        late[key] = np.concatenate([late[key][:1], late[key][:-1]])
    folders["late"] = _write(root / "late", late, three.metrics)
    n = len(three.logs["t"])
    every_other = np.unique(np.r_[0:n:2, n - 1])  # to the last exchange's sample
    coarse = {key: value[every_other] for key, value in three.logs.items()}
    folders["coarse"] = _write(root / "coarse", coarse, three.metrics)
    return folders


def test_a_run_against_itself_differs_by_nothing(runs):
    run = load_run(runs["three"])
    c = compare_runs(run, run)
    assert len(c.t) == len(run.logs["t"])
    assert all(d.rms_difference == 0 for d in c.differences)
    assert any(d.rms_a > 0 for d in c.differences)
    assert len(c.steps["step_length"][0]) == 3
    a, b = c.response_lag
    assert np.array_equal(a.best, b.best)


def test_the_response_lag_finds_a_delay_of_one_period(runs):
    """A simulated station answers a torque within the next sample; the same
    walk with its measurement one sample late answers one period later."""
    direct = response_lag(load_run(runs["three"]))
    late = response_lag(load_run(runs["late"]))
    assert np.all(direct.best == 0), direct.r2
    assert np.all(late.best == 1), late.r2
    assert np.allclose(late.best_ms - direct.best_ms, 1.0)  # walk.yaml: 1 ms period
    # The best fits are good fits, not the least bad of poor ones.
    assert np.all(direct.r2.max(axis=0) > 0.9) and np.all(late.r2.max(axis=0) > 0.9)


def test_runs_of_different_periods_share_the_coarser_time_base(runs):
    fine, coarse = load_run(runs["three"]), load_run(runs["coarse"])
    c = compare_runs(fine, coarse)
    assert np.isclose(c.t[1] - c.t[0], 2 * fine.period_s)
    angles = [d for d in c.differences if d.quantity == "joint angle q"]
    assert len(angles) == 4 and all(d.rms_difference < 1e-6 for d in angles)


def test_the_cli_writes_the_comparison(runs, tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", str(runs["three"]), str(runs["late"]), "--output", str(out)])
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES)
    text = (out / "compare.md").read_text()
    assert str(runs["three"]) in text and str(runs["late"]) in text
    for joint in ("h_l", "h_r", "k_l", "k_r"):
        assert f"| joint angle q | {joint} | rad |" in text
    data = json.loads((out / "compare.json").read_text())
    assert data["response_lag_ms"]["a"] == {j: 0.0 for j in ("h_l", "h_r", "k_l", "k_r")}
    assert data["response_lag_ms"]["b"] == {j: 1.0 for j in ("h_l", "h_r", "k_l", "k_r")}
    assert "1, 1, 1, 1 ms" in capsys.readouterr().out


def test_the_default_output_folder(runs, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["compare", str(runs["three"]), str(runs["three"])]) == 0
    assert (tmp_path / "results" / "compare" / "compare.md").is_file()


def test_runs_of_different_step_counts_need_steps(runs, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", str(runs["three"]), str(runs["two"]), "--output", str(out)]) == 2
    one_error_line(capsys, "3", "2", "--steps 2")
    assert not out.exists()
    assert (
        main(
            ["compare", str(runs["three"]), str(runs["two"]), "--steps", "2", "--output", str(out)]
        )
        == 0
    )
    c = compare_runs(load_run(runs["three"]), load_run(runs["two"]), steps=2)
    assert len(c.steps["step_length"][0]) == 2
    # The same first two steps (the walks are deterministic).
    assert all(d.rms_difference < 1e-9 for d in c.differences if d.quantity == "step length")


def _bad_folders(tmp_path, good):
    empty = tmp_path / "empty"
    empty.mkdir()
    garbage = tmp_path / "garbage"
    shutil.copytree(good, garbage)
    (garbage / "log.npz").write_bytes(b"not a zip file")
    partial = tmp_path / "partial"
    shutil.copytree(good, partial)
    with np.load(good / "log.npz") as data:
        np.savez(partial / "log.npz", t=data["t"])
    bad_json = tmp_path / "bad_json"
    shutil.copytree(good, bad_json)
    (bad_json / "metrics.json").write_text("{")
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    return {
        "missing": (tmp_path / "nowhere", "does not exist"),
        "a file": (a_file, "is a file"),
        "empty": (empty, "not a run folder"),
        "garbage": (garbage, "log.npz"),
        "partial": (partial, "no hip_xz"),
        "bad json": (bad_json, "metrics.json"),
    }


@pytest.mark.parametrize("case", ["missing", "a file", "empty", "garbage", "partial", "bad json"])
def test_a_folder_that_is_not_a_run_is_one_line(runs, tmp_path, capsys, case):
    folder, needle = _bad_folders(tmp_path, runs["three"])[case]
    out = tmp_path / "cmp"
    assert main(["compare", str(runs["three"]), str(folder), "--output", str(out)]) == 2
    one_error_line(capsys, "RUN_B", folder, needle)
    assert main(["compare", str(folder), str(runs["three"]), "--output", str(out)]) == 2
    one_error_line(capsys, "RUN_A", folder, needle)
    assert not out.exists()


@pytest.mark.parametrize(
    "extra, needles",
    [
        (["--steps", "0"], ["--steps", "0"]),
        (["--steps", "x"], ["--steps"]),
        (["--steps", "4"], ["--steps 4", "only 3 steps"]),
    ],
)
def test_bad_options_are_one_line(runs, tmp_path, capsys, extra, needles):
    out = tmp_path / "cmp"
    assert (
        main(["compare", str(runs["three"]), str(runs["three"]), "--output", str(out), *extra]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "error" in err, err
    assert all(n in err for n in needles), err
    assert not out.exists()


def test_an_output_that_is_a_file_is_one_line(runs, tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("x")
    assert main(["compare", str(runs["three"]), str(runs["three"]), "--output", str(target)]) == 2
    one_error_line(capsys, "--output", target, "is a file")
