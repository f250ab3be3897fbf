"""The command line as a user meets it: bad input ends in one line on stderr
and exit code 2 before anything runs, with nothing written; outputs are
whole, strict and in the folder the user names; the help texts are true."""

import importlib
import json
import logging
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from saurian_drake.cli import gaits as gait_commands
from saurian_drake.cli import main
from saurian_drake.errors import SaurianError
from saurian_drake.experiments.analysis import step_records
from saurian_drake.experiments.walk import DEFAULT_SCENARIO, OUTPUT_FILES, walk
from saurian_drake.gaits.library import library_path, read_library
from saurian_drake.model.robot import load_robot
from saurian_drake.systems import scenario as scenario_module
from saurian_drake.systems.scenario import load_scenario
from tests.test_scenario import DIAGRAMS

# The package's `walk` is the function; the module is reached by name.
walk_module = importlib.import_module("saurian_drake.experiments.walk")
# `saurian walk`'s module, which binds `walk`, `scenario_stability` and `make_meshcat`.
walk_command = importlib.import_module("saurian_drake.cli.walk")
# Every module that binds the walk a command starts.
WALK_CALLERS = (
    walk_command,
    importlib.import_module("saurian_drake.experiments.campaign"),
    importlib.import_module("saurian_drake.experiments.report"),
    importlib.import_module("saurian_drake.experiments.hardware_run"),
    importlib.import_module("saurian_drake.experiments.bench"),
)

REPO = DIAGRAMS.parent


def one_error_line(capsys, *needles) -> str:
    """The captured stderr: exactly one line, naming every needle."""
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert "error:" in err and "Traceback" not in err, err
    for needle in needles:
        assert str(needle) in err, err
    return err


@pytest.fixture
def no_simulation(monkeypatch):
    """Fails the test if a walk starts."""

    def refuse(**kwargs):
        raise AssertionError("a walk started despite the bad input")

    for module in WALK_CALLERS:
        monkeypatch.setattr(module, "walk", refuse)


@pytest.fixture(scope="module")
def short_walk():
    """One real walk of three steps, replayed by the tests that need one."""
    return walk(scenario=load_scenario(DEFAULT_SCENARIO), steps=3)


@pytest.fixture
def replay(monkeypatch, short_walk):
    """`saurian walk` returns the short walk instead of simulating again, and
    leaves out the closed-loop Poincaré map (tests/test_stability.py has it)."""
    monkeypatch.setattr(walk_command, "walk", lambda **kwargs: short_walk)
    monkeypatch.setattr(walk_command, "scenario_stability", lambda scenario, library=None: None)
    return short_walk


def _writable(folder: Path) -> bool:
    try:
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


@pytest.fixture
def read_only(tmp_path):
    """A folder this process cannot write in (root writes in a 0o555 folder,
    so then a sysfs folder stands in)."""
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o555)
    candidates = [folder, Path("/sys/kernel")]
    usable = [c for c in candidates if c.is_dir() and not _writable(c)]
    if not usable:
        folder.chmod(0o755)
        pytest.skip("no read-only folder on this machine")
    yield usable[0]
    folder.chmod(0o755)


# ---- bad scenario files ------------------------------------------------------


def _binary(tmp_path):
    path = tmp_path / "binary.yaml"
    path.write_bytes(bytes(range(256)) * 4)
    return path


def _empty(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    return path


def _comments_only(tmp_path):
    path = tmp_path / "comments.yaml"
    path.write_text("# nothing but a comment\n")
    return path


def _folder(tmp_path):
    path = tmp_path / "a_folder.yaml"
    path.mkdir()
    return path


def _missing(tmp_path):
    return tmp_path / "missing.yaml"


@pytest.mark.parametrize(
    "make, why",
    [
        (_binary, "not a text file"),
        (_empty, "empty"),
        (_comments_only, "empty"),
        (_folder, "is a folder"),
        (_missing, "no such scenario file"),
    ],
    ids=["binary", "empty", "comments only", "folder", "missing"],
)
def test_a_bad_scenario_file_is_one_line_before_any_walk(
    make, why, tmp_path, capsys, no_simulation
):
    path = make(tmp_path)
    out = tmp_path / "out"
    assert main(["walk", str(path), "--output", str(out)]) == 2
    one_error_line(capsys, path, why)
    assert not out.exists()


@pytest.mark.parametrize(
    "library, why",
    [
        ("fast", "neither one of saurian's libraries (efficient, paper) nor a library file"),
        ("nowhere/gaits.json", "neither one of saurian's libraries"),
        ("{scenario}", "not valid JSON"),
    ],
    ids=["unknown name", "missing file", "not a library"],
)
def test_a_bad_gait_library_is_one_line_naming_field_and_file(
    library, why, tmp_path, capsys, no_simulation
):
    path = tmp_path / "library.yaml"
    library = library.format(scenario=path)
    path.write_text(f"gait: {{library: '{library}'}}\n")
    out = tmp_path / "out"
    assert main(["walk", str(path), "--output", str(out)]) == 2
    one_error_line(capsys, path, "field 'gait.library'", library, why)
    assert not out.exists()


def test_a_scenario_chooses_its_gait_library_by_name_or_file(tmp_path):
    assert load_scenario().gait.library == "efficient"
    assert load_scenario(DIAGRAMS / "walk_paper.yaml").gait.library == "paper"
    copy = tmp_path / "mine.json"
    copy.write_bytes(library_path("paper").read_bytes())
    dut = load_scenario(data=f"gait: {{library: '{copy}'}}")
    # The walk's own gait (its first step's orbit and its target) is the file's.
    gait = walk_module.load_library(dut.gait.library).gait(dut.gait.step_length_m)
    assert gait.speed_mps == pytest.approx(0.42, abs=1e-3)
    q_paper, _ = walk_module.initial_walking_state(
        load_scenario(DIAGRAMS / "walk_paper.yaml"), walk_module.load_library("paper")
    )
    q_file, _ = walk_module.initial_walking_state(dut, walk_module.load_library(dut.gait.library))
    q_efficient, _ = walk_module.initial_walking_state(
        load_scenario(), walk_module.load_library("efficient")
    )
    np.testing.assert_allclose(q_file, q_paper)
    assert np.abs(q_file - q_efficient).max() > 1e-3


def test_gaits_shows_either_library_by_name_or_file(capsys):
    assert main(["gaits", "--library", "paper", "--json"]) == 0
    by_name = json.loads(capsys.readouterr().out)
    assert [g["step_length_m"] for g in by_name] == pytest.approx(
        [0.13, 0.14, 0.15, 0.16, 0.17, 0.18, 0.19, 0.20]
    )
    assert all(g["speed_mps"] == pytest.approx(0.42, abs=1e-3) for g in by_name)
    assert main(["gaits", "--library", str(library_path("paper")), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == by_name
    assert main(["gaits", "--json"]) == 0
    efficient = json.loads(capsys.readouterr().out)
    assert efficient[0].keys() == by_name[0].keys()
    assert all(g["speed_mps"] < 0.4 for g in efficient)
    assert main(["gaits", "--library", "paper"]) == 0
    assert "speed target 0.42 m/s: every gait walks at it" in capsys.readouterr().out
    assert main(["gaits", "--library", "quick"]) == 2
    one_error_line(capsys, "--library", "quick", "efficient, paper")


def test_report_on_an_unknown_library_is_one_line_before_any_walk(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["report", "--library", "fast", "--output", str(out)]) == 2
    one_error_line(capsys, "--library", "fast", "efficient, paper")
    assert not out.exists()


def test_a_step_length_outside_the_library_names_the_file(tmp_path, capsys):
    path = tmp_path / "far.yaml"
    path.write_text("gait: {step_length_m: 0.30}\n")
    out = tmp_path / "out"
    assert main(["walk", str(path), "--output", str(out)]) == 2
    one_error_line(capsys, path, "gait.step_length_m", "0.3")
    assert not out.exists()


# ---- bad numbers: refused by argparse ----------------------------------------


@pytest.mark.parametrize(
    "argv, option",
    [
        (["walk", "--steps", "0"], "--steps"),
        (["walk", "--steps", "-3"], "--steps"),
        (["walk", "--steps", "two"], "--steps"),
        (["walk", "--realtime", "-1"], "--realtime"),
        (["walk", "--realtime", "nan"], "--realtime"),
        (["simulate", str(DIAGRAMS / "drop.yaml"), "--duration", "-1"], "--duration"),
        (["simulate", str(DIAGRAMS / "drop.yaml"), "--duration", "0"], "--duration"),
        (["diagram", str(DEFAULT_SCENARIO), "--output", "x.svg", "--depth", "-1"], "--depth"),
        (["design-gaits", "--degree", "0"], "--degree"),
        (["design-gaits", "--friction", "-0.6"], "--friction"),
        (["campaign", "spec.yaml", "--workers", "0"], "--workers"),
        (["report", "--workers", "-2"], "--workers"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else None,
)
def test_an_out_of_range_number_is_one_line_and_exit_2(argv, option, capsys, no_simulation):
    assert main(argv) == 2
    one_error_line(capsys, option, "must be")


def test_a_usage_error_is_one_line(capsys):
    assert main(["walk", "--no-such-option"]) == 2
    one_error_line(capsys, "--no-such-option", "--help")


# ---- output paths: checked before the run ------------------------------------


def test_an_output_that_is_a_file_is_refused_before_the_walk(tmp_path, capsys, no_simulation):
    taken = tmp_path / "results"
    taken.write_text("not a folder\n")
    assert main(["walk", "--output", str(taken)]) == 2
    one_error_line(capsys, "--output", taken, "is a file")
    assert main(["walk", "--output", str(taken / "below")]) == 2
    one_error_line(capsys, "--output", "is under the file")
    assert taken.read_text() == "not a folder\n"


def test_a_folder_where_a_file_is_wanted_is_refused(tmp_path, capsys, no_simulation):
    assert main(["walk", "--output", str(tmp_path / "out"), "--record", str(tmp_path)]) == 2
    one_error_line(capsys, "--record", "is a folder")
    assert main(["diagram", str(DEFAULT_SCENARIO), "--output", str(tmp_path)]) == 2
    one_error_line(capsys, "--output", "is a folder")
    assert main(["design-gaits", "--output", str(tmp_path)]) == 2
    one_error_line(capsys, "--output", "is a folder")
    assert not (tmp_path / "out").exists()


def test_gaits_plot_into_a_file_is_refused(tmp_path, capsys):
    taken = tmp_path / "figures"
    taken.write_text("")
    assert main(["gaits", "--plot", str(taken)]) == 2
    one_error_line(capsys, "--plot", "is a file")
    assert capsys.readouterr().out == ""  # refused before the table


@pytest.mark.parametrize(
    "argv, option",
    [
        (["walk", "--output", "{ro}/walk"], "--output"),
        (["walk", "--output", "{tmp}/walk", "--record", "{ro}/walk.html"], "--record"),
        (["gaits", "--plot", "{ro}/figures"], "--plot"),
        (["diagram", str(DEFAULT_SCENARIO), "--output", "{ro}/walking.svg"], "--output"),
        (["design-gaits", "--output", "{ro}/library.json"], "--output"),
        (["campaign", "spec.yaml", "--output", "{ro}/campaign"], "--output"),
        (["report", "--output", "{ro}/report"], "--output"),
    ],
    ids=lambda v: v[0] if isinstance(v, list) else None,
)
def test_a_read_only_target_is_refused_before_the_run(
    argv, option, read_only, tmp_path, capsys, no_simulation
):
    argv = [a.format(ro=read_only, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    one_error_line(capsys, option, read_only, "cannot write")
    assert not (tmp_path / "walk").exists()


def test_screenshots_need_something_to_photograph(tmp_path, capsys, no_simulation):
    assert main(["walk", "--output", str(tmp_path / "out"), "--screenshots"]) == 2
    one_error_line(capsys, "--screenshots", "--meshcat or --record")


# ---- outputs -----------------------------------------------------------------


def _refuse_nan(constant):
    raise ValueError(f"bare {constant} in metrics.json")


def test_metrics_json_is_strict_and_the_summary_says_n_a(tmp_path, capsys, replay):
    # Three steps are too few for ρ and the least-squares fit: NaN and none.
    assert np.isnan(replay.metrics["ultimate_bound_rho"])
    out = tmp_path / "out"
    assert main(["walk", "--output", str(out)]) == 0
    dut = json.loads((out / "metrics.json").read_text(), parse_constant=_refuse_nan)
    assert dut["ultimate_bound_rho"] is None
    assert dut["poincare_least_squares"] is None and dut["closed_loop_stability"] is None
    assert "|λ(Φ)| n/a" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES[:7])  # no screenshots


def test_max_torque_after_the_first_step_is_the_walk_without_its_start(short_walk):
    logs, m = short_walk.logs, short_walk.metrics
    first_exchange = step_records(logs)[0, 0]
    after = np.abs(logs["torques"][logs["t"] >= first_exchange])
    assert m["max_abs_torque_after_first_step_Nm"] == pytest.approx(after.max())
    assert m["max_abs_torque_after_first_step_Nm"] <= m["max_abs_torque_Nm"]


def test_a_failed_write_leaves_the_earlier_results_whole(tmp_path, capsys, replay, monkeypatch):
    out = tmp_path / "out"
    assert main(["walk", "--output", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", disk_full)
    capsys.readouterr()
    assert main(["walk", "--output", str(out)]) == 2
    one_error_line(capsys, "No space left on device")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no staging left


def test_a_rerun_replaces_the_earlier_files_and_keeps_the_users(tmp_path, replay):
    out = tmp_path / "out"
    out.mkdir()
    (out / "live_view.png").write_bytes(b"a screenshot of an earlier run")
    (out / "notes.txt").write_text("mine\n")
    (out / "metrics.json").write_text("{}\n")
    assert main(["walk", "--output", str(out)]) == 0
    assert not (out / "live_view.png").exists()  # not taken this time
    assert (out / "notes.txt").read_text() == "mine\n"
    assert json.loads((out / "metrics.json").read_text())["steps"] == replay.metrics["steps"]


def test_record_without_meshcat_announces_no_live_url(tmp_path, capsys, replay, monkeypatch):
    asked = []

    class FakeMeshcat:
        def __init__(self, announce=True):
            asked.append(announce)

        def web_url(self):
            return "http://localhost:7000"

    monkeypatch.setattr(walk_command, "make_meshcat", FakeMeshcat)
    argv = ["walk", "--output", str(tmp_path / "out"), "--record", str(tmp_path / "w.html")]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "localhost:7000" not in captured.out + captured.err
    assert main([*argv, "--meshcat"]) == 0
    assert "Meshcat: http://localhost:7000" in capsys.readouterr().out
    assert asked == [False, True]


def test_a_meshcat_that_only_records_is_not_announced(caplog):
    from saurian_drake.systems.visualization import make_meshcat

    with caplog.at_level(logging.INFO):
        make_meshcat(announce=False)
    assert "localhost" not in caplog.text
    with caplog.at_level(logging.INFO):
        make_meshcat()  # Drake announces a live view
    assert "localhost" in caplog.text


def test_design_gaits_writes_to_output_and_the_shipped_library_only_on_request(
    tmp_path, monkeypatch, capsys
):
    import saurian_drake.experiments.gait_design as design

    library = read_library("efficient")
    requested = []

    def design_library(step_lengths, settings, **kwargs):
        requested.append(settings)
        return library

    # The design itself is tested in test_gaits.py; here it returns the library.
    monkeypatch.setattr(design, "design_library", design_library)
    # A copy of Saurian's folder stands in for the shipped robot.
    robot = tmp_path / "robot"
    shutil.copytree(load_robot().folder, robot)
    shipped, paper = robot / "efficient.json", robot / "paper.json"
    shipped.write_text("placeholder\n")
    paper.unlink()
    real_shipped = library_path("efficient").read_bytes(), library_path("paper").read_bytes()
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)

    assert main(["design-gaits", "--robot", str(robot)]) == 0
    assert read_library(work / gait_commands.DEFAULT_OUTPUT).gaits
    assert shipped.read_text() == "placeholder\n"
    assert main(["design-gaits", "--robot", str(robot), "--update-shipped"]) == 0
    assert len(read_library(shipped).gaits) == len(library.gaits)
    assert main(["design-gaits", "--update-shipped", "--output", "x.json"]) == 2
    one_error_line(capsys, "--output", "--update-shipped")
    assert requested[-1].speed_target_mps is None and requested[-1].surface_degree == 4
    # The paper library: designed at 0.42 m/s, with the surfaces that keep it.
    assert main(["design-gaits", "--robot", str(robot), "--update-shipped", "paper"]) == 0
    assert requested[-1].speed_target_mps == 0.42 and requested[-1].surface_degree == 7
    assert read_library(paper).gaits
    assert main(["design-gaits", "--speed-target", "0.4", "--output", "fast.json"]) == 0
    assert requested[-1].speed_target_mps == 0.4
    count = len(requested)
    assert main(["design-gaits", "--update-shipped", "paper", "--speed-target", "0.3"]) == 2
    one_error_line(capsys, "--update-shipped paper", "--speed-target 0.42", "0.3")
    assert len(requested) == count
    assert (library_path("efficient").read_bytes(), library_path("paper").read_bytes()) == (
        real_shipped
    )


# ---- help texts --------------------------------------------------------------


def help_text(capsys, *command) -> str:
    assert main([*command, "--help"]) == 0
    return capsys.readouterr().out


def test_help_texts_name_files_that_exist(capsys):
    text = help_text(capsys, "campaign")
    named = re.findall(r"diagrams/[\w/]+\.yaml", text)
    assert named and all((REPO / path).is_file() for path in named), named
    assert "diagrams/campaigns" in text


def test_help_keeps_lists_on_their_own_lines(capsys):
    lines = help_text(capsys, "bench").splitlines()
    for figure in ("walk_realtime_factor", "plant_only_realtime_factor", "overhead_ratio"):
        assert any(line.startswith(f"- `{figure}`") for line in lines), figure
    paragraphs = help_text(capsys, "campaign").split("\n\n")
    assert any(p.startswith("Runs are pure functions") for p in paragraphs)


def test_design_gaits_help_says_where_it_writes(capsys):
    text = " ".join(help_text(capsys, "design-gaits").split())
    assert str(gait_commands.DEFAULT_OUTPUT) in text and "--update-shipped" in text
    assert "robot file" in text


def test_simulate_summary_prints_what_its_help_promises(capsys):
    from saurian_drake.experiments.simulate import simulate, summary

    text = " ".join(help_text(capsys, "simulate").split())
    assert "speed" not in text
    tape = simulate(scenario=load_scenario(DIAGRAMS / "drop.yaml"), duration_s=0.02)
    printed = summary(tape)
    for promised, shown in (
        ("real-time factor", "x real time"),
        ("final pose", "final hip"),
        ("final foot forces", "final foot normal forces"),
        ("deepest penetration", "deepest foot penetration"),
        ("non-foot bodies", "non-foot bodies"),
    ):
        assert promised in text and shown in printed, promised


def test_gaits_json_is_the_array_its_help_names(capsys):
    assert "one JSON array" in " ".join(help_text(capsys, "gaits").split())
    assert main(["gaits", "--json"]) == 0
    assert isinstance(json.loads(capsys.readouterr().out), list)


def test_gaits_json_into_a_closed_pipe_ends_quietly():
    dut = subprocess.Popen(
        [sys.executable, "-m", "saurian_drake.cli", "gaits", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=REPO,
    )
    dut.stdout.close()  # the reader has gone before the first line (`| head -0`)
    err = dut.stderr.read().decode()
    assert dut.wait(timeout=120) == 141
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


# ---- malformed gait libraries: the file and the field, before any walk ------


def _drop_bezier(d):
    del d["gaits"][2]["bezier"]


def _drop_surfaces(d):
    del d["surfaces"]


def _text_step_length(d):
    d["gaits"][2]["step_length_m"] = "0.15"


def _no_gaits(d):
    d["gaits"] = []


def _nan_coefficient(d):
    d["gaits"][2]["bezier"]["coefficients"][1][2] = float("nan")


@pytest.mark.parametrize(
    "spoil, field, why",
    [
        (_drop_bezier, "gaits[2].bezier", "missing"),
        (_drop_surfaces, "surfaces", "missing"),
        (_text_step_length, "gaits[2].step_length_m", "expected a number"),
        (_no_gaits, "gaits", "non-empty"),
        (_nan_coefficient, "gaits[2].bezier.coefficients[1][2]", "finite"),
    ],
    ids=["no bezier", "no surfaces", "text step length", "no gaits", "NaN coefficient"],
)
def test_a_malformed_gait_library_names_its_file_and_field(
    spoil, field, why, tmp_path, capsys, no_simulation
):
    data = json.loads(library_path("efficient").read_text())
    spoil(data)
    library = tmp_path / "spoilt.json"
    library.write_text(json.dumps(data))  # NaN is written as JSON's NaN
    assert main(["gaits", "--library", str(library)]) == 2
    one_error_line(capsys, library, f"field '{field}'", why)
    assert capsys.readouterr().out == ""  # no table
    scenario = tmp_path / "spoilt.yaml"
    scenario.write_text(f"gait: {{library: '{library}'}}\n")
    assert main(["walk", str(scenario), "--output", str(tmp_path / "out")]) == 2
    one_error_line(capsys, scenario, "gait.library", library, f"field '{field}'")
    assert not (tmp_path / "out").exists()


# ---- campaign specs: refused before the nominal run --------------------------


@pytest.mark.parametrize(
    "body, field, why",
    [
        (
            "bisections: [{fields: ['terrain.steps[0].height_m'], limit: 0.04, tolerance: 0}]",
            "bisections[0].tolerance",
            "must be positive",
        ),
        (
            "bisections: [{fields: ['terrain.steps[0].height_m'], limit: 0.04, tolerance: -0.01}]",
            "bisections[0].tolerance",
            "must be positive",
        ),
        (
            "bisections: [{fields: ['terrain.steps[0].height_m'], limit: 0.04, tolerance: 1e-300}]",
            "bisections[0].tolerance",
            "rounds",
        ),
        (
            "bisections: [{fields: ['terrain.steps[0].height_m'], start: 0.01, limit: 0.01}]",
            "bisections[0].limit",
            "nothing to search",
        ),
        ("sweeps: [{fields: [terrain.start_x_m], values: []}]", "sweeps[0].values", "empty"),
        ("sweeps: [{fields: [terrain.start_x_m]}]", "sweeps[0].values", "empty"),
        ("sweeps: [{values: [0.5]}]", "sweeps[0].fields", "names no field"),
        ("", "sweeps", "neither sweeps nor bisections"),
    ],
    ids=[
        "tolerance 0",
        "negative tolerance",
        "tolerance too fine",
        "limit at start",
        "values []",
        "no values",
        "no fields",
        "nothing to run",
    ],
)
def test_a_campaign_spec_that_cannot_run_is_one_line(
    body, field, why, tmp_path, capsys, no_simulation
):
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"scenario: {DIAGRAMS / 'step.yaml'}\nsteps: 2\n{body}\n")
    out = tmp_path / "campaign"
    assert main(["campaign", str(spec), "--output", str(out), "--in-process"]) == 2
    one_error_line(capsys, spec, f"field '{field}'", why)
    assert not out.exists()


def test_a_search_the_walk_never_meets_is_reported_as_no_effect(tmp_path, capsys):
    # Two steps end near x = 0.3 m; step.yaml's edge is at 0.53 m. A push
    # acts from the first tick: it is searched, and reported as such.
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"scenario: {DIAGRAMS / 'step.yaml'}\nsteps: 2\nbisections:\n"
        "  - {label: up, fields: ['terrain.steps[0].height_m'], limit: 0.04, tolerance: 0.05}\n"
        "  - {label: push, fields: ['disturbances.hip_force_N[0]'], limit: 0.1, tolerance: 0.5}\n"
        "sweeps:\n"
        "  - {label: edge, fields: [terrain.start_x_m], values: [0.5, 0.6],\n"
        "     holding: {'terrain.steps[0].height_m': 0.01}}\n"
    )
    out = tmp_path / "campaign"
    assert main(["campaign", str(spec), "--output", str(out), "--in-process"]) == 0
    lines = capsys.readouterr().out.splitlines()
    up, push, edge = (
        next(ln for ln in lines if ln.startswith(f"{k}: ")) for k in ("up", "push", "edge")
    )
    assert "no effect up to 0.04" in up and "beyond the search" not in up, up
    assert "in 2 steps" in up
    assert "passes up to 0.1 (beyond the search)" in push, push
    assert edge.startswith("edge: no effect"), edge
    results = json.loads((out / "results.json").read_text())
    assert [lim["no_effect"] for lim in results["limits"]] == [True, False]


# ---- scenario fields no run can use ------------------------------------------


@pytest.mark.parametrize(
    "text, field, why",
    [
        ("controller: {period_s: 0.5}\n", "controller.period_s", "shortest step"),
        ("fall: {min_hip_height_m: 5}\n", "fall.min_hip_height_m", "standing hip height"),
        ("steps: 3\nsteps: 4\n", "steps", "given twice (lines 1 and 2)"),
        (
            "terrain: !Stairs\n  steps:\n    - {height_m: 0.0, height_m: 0.1}\n",
            "terrain.steps[0].height_m",
            "given twice",
        ),
    ],
    ids=["controller period", "fall height", "duplicate key", "duplicate nested key"],
)
def test_a_field_no_run_can_use_is_one_line(text, field, why, tmp_path, capsys, no_simulation):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["walk", str(path), "--output", str(out)]) == 2
    one_error_line(capsys, path, f"field '{field}'", why)
    assert not out.exists()


def test_the_fall_height_is_bounded_by_the_models_standing_height(tmp_path, capsys):
    # Legs straight down, the hip is a thigh and a shin above the ground
    # (Table 1: 0.185 m each); the point feet's spheres touch at the foot.
    standing = scenario_module.standing_hip_height_m()
    assert standing == pytest.approx(0.185 + 0.185, abs=1e-9)
    load_scenario(data=f"fall: {{min_hip_height_m: {standing - 1e-3}}}")
    with pytest.raises(SaurianError, match="fall.min_hip_height_m"):
        load_scenario(data=f"fall: {{min_hip_height_m: {standing}}}")


def test_a_yaml_syntax_error_names_the_file_and_line(tmp_path, capsys, no_simulation):
    path = tmp_path / "broken.yaml"
    path.write_text("steps: 3\nterrain: [1\n")
    assert main(["walk", str(path), "--output", str(tmp_path / "out")]) == 2
    err = one_error_line(capsys, path, "not valid YAML at line 3")
    assert "<unicode string>" not in err


def test_a_realtime_rate_that_takes_hours_is_warned_about(monkeypatch, caplog, tmp_path):
    def stop(**kwargs):
        raise KeyboardInterrupt  # the warning is due before the walk starts

    monkeypatch.setattr(walk_command, "walk", stop)
    with caplog.at_level(logging.WARNING):
        assert main(["walk", "--realtime", "0.0001", "--output", str(tmp_path / "a")]) == 130
    # The command's own warnings (loading the scenario may warn of its own).
    (warning,) = [r for r in caplog.records if r.name == "saurian_drake.cli.walk"]
    assert "--realtime 0.0001" in warning.getMessage() and "h) of wall time" in warning.getMessage()
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        assert main(["walk", "--realtime", "1", "--output", str(tmp_path / "b")]) == 130
    assert not [r for r in caplog.records if r.name == "saurian_drake.cli.walk"]


@pytest.mark.parametrize(
    "argv, why",
    [
        (["stability", "--step-lengths", ""], "names no step length"),
        (["stability", "--step-lengths", "0.2:0.13:0.01"], "runs backwards"),
        (["design-gaits", "--step-lengths", "0.2:0.13:0.01"], "write 0.13:0.2:0.01"),
        (["design-gaits", "--step-lengths", "0.13:0.2:0"], "the step must be positive"),
    ],
    ids=["empty", "backwards", "backwards design", "zero step"],
)
def test_step_lengths_that_name_no_gait_are_one_line(argv, why, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # design-gaits would write here
    assert main(argv) == 2
    one_error_line(capsys, "--step-lengths", why)
    assert list(tmp_path.iterdir()) == []


def test_diagram_draws_the_format_its_suffix_names(tmp_path, capsys):
    png = tmp_path / "d.png"
    assert main(["diagram", str(DEFAULT_SCENARIO), "--output", str(png)]) == 0
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert main(["diagram", str(DEFAULT_SCENARIO), "--output", str(tmp_path / "d.jpg")]) == 2
    one_error_line(capsys, "--output", "d.jpg", ".svg, .png, .pdf")
    assert not (tmp_path / "d.jpg").exists()


def test_a_cache_that_cannot_be_written_names_the_variable(read_only, tmp_path):
    # A fresh process: this one has its kernels loaded already.
    cache = read_only / "saurian_cache"
    run = subprocess.run(
        [sys.executable, "-m", "saurian_drake.cli", "diagram", str(DEFAULT_SCENARIO)]
        + ["--output", str(tmp_path / "d.svg")],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "SAURIAN_CACHE_DIR": str(cache)},
    )
    assert run.returncode == 2, run.stderr
    (error,) = [line for line in run.stderr.splitlines() if "error:" in line]
    assert f"$SAURIAN_CACHE_DIR={cache}" in error and "Traceback" not in run.stderr
    assert not (tmp_path / "d.svg").exists()
