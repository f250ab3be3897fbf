"""The whole walking diagram: the paper's nominal experiment (Sec. 6.1)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from saurian_drake.experiments.analysis import stance_forces, step_records, touchdown_comparison
from saurian_drake.experiments.campaign import passed
from saurian_drake.experiments.walk import DEFAULT_SCENARIO, build_walking_diagram, walk
from saurian_drake.gaits.library import load_library
from saurian_drake.gaits.zero_dynamics import HybridZeroDynamics
from saurian_drake.systems.scenario import load_scenario
from saurian_drake.systems.station import set_station_state
from tests.test_scenario import DIAGRAMS


@pytest.fixture(scope="module")
def contact_walk():
    return walk(scenario=load_scenario(DEFAULT_SCENARIO), steps=20)


@pytest.fixture(scope="module")
def rigid_walk():
    return walk(scenario=load_scenario(DIAGRAMS / "walk_rigid.yaml"), steps=8)


def test_diagram_names_its_systems():
    dut = build_walking_diagram(load_scenario(DEFAULT_SCENARIO)).diagram
    for name in ("station", "compound_controller", "walk_monitor"):
        assert dut.HasSubsystemNamed(name)


@pytest.mark.parametrize("name", ["walk.yaml", "hil_virtual_can.yaml"])
def test_the_walking_diagram_exports_its_stations_and_controllers_ports(name):
    scenario = load_scenario(DIAGRAMS / name)
    walking = build_walking_diagram(scenario)
    dut = walking.diagram
    outputs = [dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())]
    expected = [
        system.get_output_port(i).get_name()
        for system in (walking.station, walking.controller)
        for i in range(system.num_output_ports())
    ]
    assert outputs == expected and "measured_state" in outputs and "gait_phase" in outputs
    assert dut.num_input_ports() == 0  # every input is wired inside
    with pytest.raises(ValueError, match="no such input"):
        build_walking_diagram(scenario, open_inputs=("hip_forces",))


def _hip_x_after(walking, seconds, push_N=None):
    builder = DiagramBuilder()
    robot = builder.AddNamedSystem("walking", walking.diagram)
    if push_N is not None:  # the user's own push on the open input
        push = builder.AddNamedSystem("push", ConstantVectorSource(push_N))
        builder.Connect(push.get_output_port(), robot.GetInputPort("hip_force"))
    simulator = Simulator(builder.Build())
    context = walking.station.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    set_station_state(walking.station, context, walking.initial_q, walking.initial_v)
    simulator.AdvanceTo(seconds)
    return walking.station.GetOutputPort("measured_state").Eval(context)[0]


def test_a_push_of_ones_own_on_the_open_hip_force_is_the_scenarios_push():
    pushed = load_scenario(DEFAULT_SCENARIO, data="disturbances: {hip_force_N: [0.4, 0.0]}")
    by_scenario = _hip_x_after(build_walking_diagram(pushed), 1.0)
    nominal = load_scenario(DEFAULT_SCENARIO)
    opened = build_walking_diagram(nominal, open_inputs=("hip_force",))
    assert opened.diagram.GetInputPort("hip_force").size() == 2
    by_user = _hip_x_after(opened, 1.0, push_N=[0.4, 0.0])
    unpushed = _hip_x_after(build_walking_diagram(nominal), 1.0)
    assert by_user == by_scenario  # the same walk, to the bit
    assert by_user - unpushed > 1e-3  # and the forward push carried the hip further


def test_twenty_steps_on_flat_ground_within_the_constraints(contact_walk):
    m = contact_walk.metrics
    assert not m["fell"], m["fall_reason"]
    assert m["steps"] == 20
    # The controller clamps at 5 N·m; on flat ground it never needs to.
    assert m["max_abs_torque_Nm"] < 5.0 and m["torque_saturated_fraction"] == 0.0
    # Stance-foot contact after the first step: pushing, and inside the cone
    # with the margins of the pass criterion (single support, touchdowns).
    assert m["min_normal_force_N"] > 10.0
    assert passed(m, friction=0.6)
    assert m["touchdown_max_friction_ratio"] < 0.5  # level touchdowns do not slip
    # The least-squares fit over the walk's steps is only a diagnostic: an
    # unperturbed walk barely moves z⁻, its regressor is ill-conditioned.
    fit = m["poincare_least_squares"]
    assert fit["steps"] == 19 and fit["condition_number"] > 100
    assert m["closed_loop_stability"] is None  # `saurian walk` fills it in
    # The tracking error after the first step, as the ticks measured it.
    assert max(m["tracking_error_rms_rad"]) < 1e-3 and max(m["tracking_error_max_rad"]) < 5e-3
    np.testing.assert_allclose(
        m["tracking_error_max_mrad"], 1e3 * np.array(m["tracking_error_max_rad"])
    )
    np.testing.assert_allclose(
        m["tracking_error_rms_mrad"], 1e3 * np.array(m["tracking_error_rms_rad"])
    )
    # Walking forward, a step a leg.
    assert m["distance_m"] > 0.1 * 20
    stance = contact_walk.logs["stance"]
    assert set(np.unique(stance)) == {0.0, 1.0}


def test_the_settled_speed_leaves_out_the_first_two_steps(contact_walk, tmp_path):
    """The hip's speed from the second exchange to the last: the steps'
    lengths over their durations there (a step a leg, the hip's advance a
    step is its step length), beside the mean over the whole walk; both in
    the summary, with the tracking error per joint in mrad and the
    simulation's real-time factor beside the command's wall time."""
    from saurian_drake.experiments.walk import summary_line

    m = contact_walk.metrics
    records = step_records(contact_walk.logs)
    assert m["settled_steps"] == len(records) - 2 == 18
    by_steps = records[2:, 3].sum() / records[2:, 4].sum()
    assert m["settled_speed_mps"] == pytest.approx(by_steps, rel=5e-3)
    line = summary_line({**m, "command_wall_time_s": 12.34}, tmp_path)
    assert (
        f"{m['mean_speed_mps']:.3f} m/s mean, {m['settled_speed_mps']:.3f} over steps 3-20" in line
    )
    rms = "/".join(f"{e:.2g}" for e in m["tracking_error_rms_mrad"])
    assert f"tracking error [h_l, h_r, k_l, k_r] RMS {rms}, max " in line and " mrad" in line
    assert f"simulation {m['realtime_factor']:.1f}x real time" in line and "command 12.3 s" in line


def test_the_paper_library_walks_at_the_paper_speed_within_the_constraints():
    """diagrams/walk_paper.yaml: the nominal walk on the `paper` library, on
    the contact plant, at 0.42 m/s ± 3 % with every contact constraint."""
    scenario = load_scenario(DIAGRAMS / "walk_paper.yaml")
    m = walk(scenario=scenario).metrics
    assert not m["fell"], m["fall_reason"]
    assert m["steps"] == scenario.steps == 20
    assert m["library_gait"]["speed_mps"] == pytest.approx(0.42, abs=1e-3)
    assert m["mean_speed_mps"] == pytest.approx(0.42, rel=0.03)
    assert m["min_normal_force_N"] > 0
    assert m["max_friction_ratio"] <= scenario.plant.contact.friction
    assert m["max_abs_torque_Nm"] <= scenario.controller.torque_limit_Nm
    assert passed(m, friction=scenario.plant.contact.friction)


def test_contact_walk_matches_the_library_gait(contact_walk):
    m = contact_walk.metrics
    gait = load_library().gait(0.15)
    records = step_records(contact_walk.logs)[5:]  # the settled steps
    speed = np.sum(records[:, 3]) / np.sum(records[:, 4])
    assert speed == pytest.approx(gait.speed_mps, rel=0.10)
    assert np.mean(records[:, 3]) == pytest.approx(gait.step_length_m, rel=0.10)
    assert m["cost_of_transport"] > 0


def test_tracking_errors_are_small_in_mid_step(contact_walk):
    logs = contact_walk.logs
    t = logs["t"]
    exchanges = t[np.flatnonzero(np.diff(logs["step_count"]) > 0) + 1]
    since = t - exchanges[np.searchsorted(exchanges, t, side="right") - 1].clip(min=0)
    mid = (since > 0.1) & (logs["step_count"] >= 1)
    error = np.abs(logs["joints"] - logs["references"])[mid]
    assert error.max() < 0.02  # rad


def test_rigid_model_walks_with_the_same_controller(rigid_walk):
    m = rigid_walk.metrics
    assert not m["fell"], m["fall_reason"]
    assert m["steps"] == 8
    f = stance_forces(rigid_walk.logs)[rigid_walk.logs["step_count"] >= 1]
    assert f[:, 1].min() > 0
    gait = load_library().gait(0.15)
    records = step_records(rigid_walk.logs)[3:]
    assert np.sum(records[:, 3]) / np.sum(records[:, 4]) == pytest.approx(gait.speed_mps, rel=0.10)


def test_contact_touchdown_is_close_to_the_rigid_impact():
    gait = load_library().gait(0.15)
    q, v = HybridZeroDynamics(gait.constraints).lift(gait.fixed_point)
    r = touchdown_comparison(load_scenario(DEFAULT_SCENARIO), q, v)
    assert r["relative_difference"] < 0.05


def test_walk_cli_writes_its_outputs_and_reports_a_fall(tmp_path):
    # A fall: the torque limit far too low to hold the robot up.
    path = tmp_path / "weak.yaml"
    path.write_text("steps: 5\ncontroller: {torque_limit_Nm: 0.2}\n")
    out = tmp_path / "out"
    run = subprocess.run(
        [sys.executable, "-m", "saurian_drake.cli", "walk", str(path), "--output", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 1, run.stderr
    assert "Traceback" not in run.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["fell"] and metrics["fall_reason"]
    for name in (
        "log.npz",
        "tracking_and_torques.png",
        "reaction_forces.png",
        "phase_portrait.png",
    ):
        assert (out / name).is_file()
    log = np.load(out / "log.npz")
    n = len(log["t"])
    assert log["hip_xz"].shape == (n, 2) and log["foot_forces"].shape == (n, 2, 2)
    assert log["joints"].shape == log["torques"].shape == log["references"].shape == (n, 4)


@pytest.mark.parametrize("touching, expected", [(1.0, "fall: a link other than a foot"), (0.0, "")])
def test_the_monitor_ends_the_walk_when_a_link_other_than_a_foot_touches(touching, expected):
    """A non-foot body on the ground (the station's count) is a fall, seen
    within the monitor's contact period; none, and the walk goes on."""
    from pydrake.systems.analysis import Simulator

    from saurian_drake.experiments.walk import WalkMonitor
    from saurian_drake.systems.terrain import make_profile

    scenario = load_scenario(DEFAULT_SCENARIO)
    dut = WalkMonitor(
        steps=20, limits=scenario.fall, profile=make_profile(scenario.terrain), check_nonfoot=True
    )
    context = dut.CreateDefaultContext()
    upright = np.zeros(14)
    upright[1] = 0.8  # the hip well above the ground, the torso upright
    dut.GetInputPort("measured_state").FixValue(context, upright)
    dut.GetInputPort("gait_phase").FixValue(context, [0.0, 0.0, 3.0])
    dut.GetInputPort("nonfoot_contact").FixValue(context, [touching])
    simulator = Simulator(dut, context)
    simulator.Initialize()
    status = simulator.AdvanceTo(0.35)
    assert status.message().startswith(expected)
    if touching:
        assert context.get_time() <= WalkMonitor.CONTACT_PERIOD_S + 1e-9
    else:
        assert context.get_time() == pytest.approx(0.35)


@pytest.mark.parametrize(
    "change, expected",
    [
        ({}, None),
        ({1: np.nan}, "the simulation diverged"),
        ({9: np.inf}, "the simulation diverged"),
        ({2: 1.2}, "torso pitch 1.20 rad beyond the limit"),
        ({2: -1.2}, "torso pitch -1.20 rad beyond the limit"),
        ({0: 0.95}, None),  # on the lower step, the hip 0.50 m above it
        ({0: 1.05}, "hip 0.400 m above the ground"),  # on the upper step
    ],
)
def test_the_monitors_state_checks_read_the_ground_under_the_hip(change, expected):
    """The compiled check against the terrain profile's own height: a 0.1 m
    stair at x = 1 m, the hip at 0.5 m, the fall limits of the scenario."""
    from saurian_drake.model.falls import fall_code, fall_message
    from saurian_drake.systems.scenario import FallLimits, Stairs, Step
    from saurian_drake.systems.terrain import make_profile

    limits = FallLimits(min_hip_height_m=0.45, max_torso_pitch_rad=1.0)
    profile = make_profile(Stairs(steps=[Step(height_m=0.1, length_m=5.0)], start_x_m=1.0))
    y = np.zeros(14)
    y[1] = 0.5
    for i, value in change.items():
        y[i] = value
    code = fall_code(y, profile.segments, limits.min_hip_height_m, limits.max_torso_pitch_rad)
    message = fall_message(code, y, profile.segments)
    assert (message is None) if expected is None else message.startswith(expected), message
    if np.isfinite(y).all():  # the compiled ground is the profile's
        assert (y[1] - profile.height(float(y[0])) < 0.45) == (message or "").startswith("hip")
