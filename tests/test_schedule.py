"""The step-length schedule: the step length as the walk's control input
(Sec. 5.2-5.3). Bad schedules name the file and the field; the measured
steps follow each change of the target."""

import json

import numpy as np
import pytest

from saurian_drake.cli import main
from saurian_drake.errors import ScenarioError
from saurian_drake.experiments.analysis import station_states, step_records, stick_points
from saurian_drake.experiments.campaign import passed
from saurian_drake.experiments.plots import step_lengths_figure
from saurian_drake.experiments.walk import (
    DEFAULT_SCENARIO,
    build_walking_diagram,
    summary_line,
    walk,
)
from saurian_drake.systems.scenario import load_scenario
from saurian_drake.systems.schedule import (
    StepLengthChange,
    StepLengthSchedule,
    settling,
    step_length_targets,
)
from saurian_drake.systems.visualization import MeshcatControls, make_meshcat
from tests.test_cli import one_error_line
from tests.test_scenario import DIAGRAMS

SCHEDULE_WALK = DIAGRAMS / "step_length_changes.yaml"


@pytest.fixture(scope="module")
def schedule_walk():
    """The shipped schedule walk: 0.15 → 0.19 → 0.13 → 0.17 m."""
    scenario = load_scenario(SCHEDULE_WALK)
    return scenario, walk(scenario=scenario)


@pytest.mark.parametrize(
    "schedule, field, why",
    [
        ("[{after_step: -1, step_length_m: 0.17}]", "[0].after_step", "must not be negative"),
        ("[{after_step: 2.5, step_length_m: 0.17}]", "[0].after_step", "whole number"),
        (
            "[{after_step: 4, step_length_m: 0.17}, {after_step: 4, step_length_m: 0.19}]",
            "[1].after_step",
            "increase strictly",
        ),
        (
            "[{after_step: 6, step_length_m: 0.17}, {after_step: 3, step_length_m: 0.19}]",
            "[1].after_step",
            "increase strictly",
        ),
        ("[{after_step: 4, step_length_m: 0}]", "[0].step_length_m", "must be positive"),
        ("[{after_step: 4, step_lenght_m: 0.17}]", "[0].step_lenght_m", "unknown"),
        ("{after_step: 4, step_length_m: 0.17}", "", "expected a list"),
    ],
)
def test_a_bad_schedule_is_named_with_the_file(tmp_path, schedule, field, why):
    path = tmp_path / "broken.yaml"
    path.write_text(f"gait:\n  step_length_schedule: {schedule}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message and f"'gait.step_length_schedule{field}'" in message
    assert why in message and "\n" not in message


def test_a_schedule_from_the_start_loads():
    dut = load_scenario(
        data="gait: {step_length_schedule: [{after_step: 0, step_length_m: 0.17}]}"
    ).gait.step_length_schedule
    assert dut == [StepLengthChange(after_step=0, step_length_m=0.17)]


def test_a_scheduled_step_outside_the_library_names_the_file(tmp_path, capsys):
    path = tmp_path / "far.yaml"
    path.write_text(
        "gait:\n  step_length_schedule:\n"
        "    - {after_step: 2, step_length_m: 0.17}\n"
        "    - {after_step: 5, step_length_m: 0.25}\n"
    )
    out = tmp_path / "out"
    assert main(["walk", str(path), "--output", str(out)]) == 2
    one_error_line(capsys, path, "gait.step_length_schedule[1].step_length_m", "0.25", "range")
    assert not out.exists()


def test_the_schedule_is_compiled_primitives_giving_the_target_of_the_step_count():
    schedule = [StepLengthChange(0, 0.16), StepLengthChange(3, 0.19), StepLengthChange(7, 0.13)]
    dut = StepLengthSchedule(0.15, schedule)
    assert [dut.GetInputPort("gait_phase").size(), dut.GetOutputPort("step_length").size()] == [
        3,
        1,
    ]
    # No Python system: Drake's own, evaluated in C++ each tick.
    assert {type(s).__module__.split(".")[0] for s in dut.GetSystems()} == {"pydrake"}
    context = dut.CreateDefaultContext()
    counts = np.arange(12)
    got = []
    for n in counts:
        dut.GetInputPort("gait_phase").FixValue(context, [n % 2, 0.5 * n, n])
        got.append(dut.GetOutputPort("step_length").Eval(context)[0])
    expected = step_length_targets(0.15, schedule, counts)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-15)
    assert expected[[0, 2, 3, 6, 7, 11]].tolist() == [0.16, 0.16, 0.19, 0.19, 0.13, 0.13]


def test_without_a_schedule_the_walking_diagram_is_unchanged():
    plain = build_walking_diagram(load_scenario(DEFAULT_SCENARIO))
    assert plain.diagram.HasSubsystemNamed("target_step_length")
    assert not plain.diagram.HasSubsystemNamed("step_length_schedule")
    assert list(plain.loggers) == ["walk"]
    scheduled = build_walking_diagram(load_scenario(SCHEDULE_WALK))  # no algebraic loop
    assert scheduled.diagram.HasSubsystemNamed("step_length_schedule")
    assert not scheduled.diagram.HasSubsystemNamed("target_step_length")


def test_with_a_schedule_the_page_has_no_slider_but_keeps_push_and_stop():
    meshcat = make_meshcat(announce=False)
    dut = build_walking_diagram(load_scenario(SCHEDULE_WALK), meshcat=meshcat, live_controls=True)
    assert dut.diagram.HasSubsystemNamed("step_length_schedule")
    assert MeshcatControls.STEP_LENGTH not in meshcat.GetSliderNames()
    assert {MeshcatControls.PUSH, MeshcatControls.STOP} <= set(meshcat.GetButtonNames())


def test_settling_counts_the_steps_until_every_later_one_is_within_tolerance():
    lengths = [0.150, 0.151, 0.180, 0.187, 0.191, 0.189, 0.140, 0.150, 0.150, 0.140]
    records = np.zeros((len(lengths), 5))
    records[:, 3] = lengths
    schedule = [StepLengthChange(2, 0.19), StepLengthChange(6, 0.15)]
    dut = settling(records, 0.15, schedule)
    assert [c["steps_to_settle"] for c in dut] == [2, None]  # 0.180 is 10 mm short
    assert [c["steps"] for c in dut] == [4, 4]
    assert dut[0]["final_error_m"] == pytest.approx(-0.001)
    assert dut[0]["max_settled_error_m"] == pytest.approx(0.003)
    assert dut[1]["from_m"] == 0.19 and dut[1]["max_settled_error_m"] is None
    # A change the walk never reached has no steps.
    late = settling(records, 0.15, [StepLengthChange(20, 0.17)])[0]
    assert late["steps"] == 0 and late["steps_to_settle"] is None


def _footholds(logs) -> np.ndarray:
    """x of the stance foot in the middle of each step (m), from the plant's
    kinematics at the logged states: where the feet stood, not what the
    controller recorded."""
    states = station_states(logs)
    count = logs["step_count"]
    rows = []
    for k in range(int(count[-1])):
        i = np.flatnonzero(count == k)
        middle = i[len(i) // 2]
        foot = 3 if logs["stance"][middle] < 0.5 else 5  # left or right foot
        rows.append(stick_points(states[middle, :7])[foot, 0])
    return np.array(rows)


def test_measured_steps_settle_to_each_target_within_three_steps_and_5_mm(schedule_walk):
    scenario, result = schedule_walk
    m = result.metrics
    assert not m["fell"], m["fall_reason"]
    assert m["steps"] == scenario.steps
    assert passed(m, friction=scenario.plant.contact.friction)  # the contact constraints
    # Step k takes the foot from foothold k to k + 1, under the target of
    # step count k - 1 (the last step has no foothold after it).
    lengths = np.diff(_footholds(result.logs))
    targets = step_length_targets(
        scenario.gait.step_length_m, scenario.gait.step_length_schedule, np.arange(len(lengths))
    )
    error = lengths - targets
    changes = [c.after_step for c in scenario.gait.step_length_schedule]
    assert len(changes) == 3
    for start, stop in zip(changes, changes[1:] + [len(lengths)]):
        assert stop - start >= 6  # room to see it settle and stay
        settled = np.abs(error[start + 2 : stop])  # from the third step on
        assert settled.max() < 0.005, (start, error[start:stop])
    # The recorded figures say the same.
    for change in m["step_length_settling"]:
        assert change["steps_to_settle"] is not None, change  # settled at all
        assert change["steps_to_settle"] <= 3 and abs(change["final_error_m"]) < 0.005
    np.testing.assert_allclose(step_records(result.logs)[:-1, 3], lengths, atol=1e-3)


def test_the_logged_target_is_the_schedule_and_sl_r_follows_it(schedule_walk):
    scenario, result = schedule_walk
    logs = result.logs
    gait = scenario.gait
    np.testing.assert_array_equal(
        logs["step_length_target"],
        step_length_targets(gait.step_length_m, gait.step_length_schedule, logs["step_count"]),
    )
    # sl_r reaches each target before the step ends (5 τ_sl is 0.25 s of a
    # step of about 0.5 s): at the last sample before each exchange.
    before = np.flatnonzero(np.diff(logs["step_count"]) > 0)
    np.testing.assert_allclose(
        logs["step_length_reference"][before], logs["step_length_target"][before], atol=1e-4
    )


def test_the_figure_and_the_summary_show_the_changes(schedule_walk, tmp_path):
    scenario, result = schedule_walk
    dut = step_lengths_figure(result.logs, tmp_path / "step_lengths.png")
    lengths = dut.axes[0]
    labels = [t.get_text() for t in lengths.get_legend().get_texts()]
    assert any("sl_d" in label for label in labels) and any("sl_r" in label for label in labels)
    measured = [line for line in lengths.get_lines() if line.get_marker() == "o"][0]
    np.testing.assert_array_equal(measured.get_ydata(), step_records(result.logs)[:, 3])
    assert measured.get_xdata().tolist() == list(range(1, scenario.steps + 1))
    assert (tmp_path / "step_lengths.png").stat().st_size > 10_000
    line = summary_line(result.metrics, tmp_path)
    assert line.count("settled in") == 3 and "0.190→0.130 m" in line
    json.dumps(result.metrics["step_length_settling"], allow_nan=False)
