"""Scenario files: every shipped one loads; bad ones name the file and field."""

import subprocess
import sys
from pathlib import Path

import pytest

from saurian_drake.errors import ScenarioError
from saurian_drake.systems.scenario import Rough, Scenario, Stairs, load_scenario

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"


@pytest.mark.parametrize("path", sorted(DIAGRAMS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path):
    assert isinstance(load_scenario(path), Scenario)


def test_override_merges_into_the_file():
    dut = load_scenario(DIAGRAMS / "drop.yaml", data="terrain: !Stairs {steps: [{height_m: 0.01}]}")
    assert isinstance(dut.terrain, Stairs)
    assert dut.terrain.steps[0].height_m == 0.01
    assert dut.initial.clearance_m == 0.05  # kept from the file


@pytest.mark.parametrize(
    "text, field",
    [
        ("duration_s: 2\nbogus: 1\n", "bogus"),
        ("plant: {model: {torso: {mass: -0.5}}}\n", "plant.model.torso.mass"),
        ("plant_config: {time_step: fast}\n", "plant_config.time_step"),
        ("plant_config: {time_step: 0}\n", "plant_config.time_step"),
        ("simulator_config: {integration_scheme: rk9}\n", "simulator_config.integration_scheme"),
        ("station: !Moon {}\n", "station"),
        ("controller: {roots: [-40, -50, -60, -65, -70, 75]}\n", "controller.roots[5]"),
        ("gait: {trajectory: {tau_sl_s: 0}}\n", "gait.trajectory.tau_sl_s"),
        ("fall: {max_torso_pitch_rad: 0}\n", "fall.max_torso_pitch_rad"),
        ("station: !CanHardware {boom: {period_s: 0}}\n", "station.boom.period_s"),
        ("initial: {joints_rad: [0, 0]}\n", "initial.joints_rad"),
        (
            "terrain: !Stairs {steps: [{height_m: 0.01}, {lenght_m: 0.2}]}\n",
            "terrain.steps[1].lenght_m",
        ),
        ("terrain: !Moon {}\n", "terrain"),
        ("terrain: !Rough {seed: 1.5}\n", "terrain.seed"),
        (
            "plant_config: {discrete_contact_approximation: magic}\n",
            "plant_config.discrete_contact_approximation",
        ),
        ("plant: {contact: {friction: 0}}\n", "plant.contact.friction"),
    ],
)
def test_bad_field_is_named_with_the_file(tmp_path, text, field):
    assert_one_line_naming(tmp_path, text, field)


def assert_one_line_naming(tmp_path, text, field):
    """Loading `text` from a file fails in one line naming the file and `field`."""
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message and f"'{field}'" in message
    assert "\n" not in message


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.yaml")


def test_rough_terrain_is_seeded():
    from saurian_drake.systems.terrain import make_profile

    a = make_profile(Rough(seed=3)).segments
    b = make_profile(Rough(seed=3)).segments
    c = make_profile(Rough(seed=4)).segments
    assert (a == b).all() and not (a == c).all()


def test_cli_reports_a_broken_scenario_in_one_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("initial: {clearance_m: -1}\n")
    run = subprocess.run(
        [sys.executable, "-m", "saurian_drake.cli", "simulate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0
    assert "initial.clearance_m" in run.stderr and str(path) in run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize(
    "override, field",
    [
        ("{controller: {reversal_torque_Nm: 0.2}}", "controller.reversal_dwell_s"),
        ("{controller: {reversal_dwell_s: 0.02}}", "controller.reversal_torque_Nm"),
    ],
)
def test_the_reversals_shaping_needs_both_its_cap_and_its_dwell(override, field):
    with pytest.raises(ScenarioError, match=f"field '{field}'"):
        load_scenario(DIAGRAMS / "walk.yaml", data=override)


@pytest.mark.parametrize(
    "text, field, instead",
    [
        ("plant: {time_step_s: 0.001}\n", "plant.time_step_s", "plant_config: {time_step"),
        (
            "plant: {discrete_contact_approximation: sap}\n",
            "plant.discrete_contact_approximation",
            "plant_config: {discrete_contact_approximation",
        ),
        ("plant: {kind: rigid}\n", "plant.kind", "station: !Rigid {}"),
        ("hardware: {host_id: 0}\n", "hardware", "station: !CanHardware {...}"),
    ],
)
def test_an_older_layout_is_refused_in_one_line_saying_what_to_write(
    tmp_path, text, field, instead
):
    assert_one_line_naming(tmp_path, text, field)
    with pytest.raises(ScenarioError, match="moved") as info:
        load_scenario(tmp_path / "broken.yaml")
    assert instead in str(info.value)


def test_the_station_is_declared_once_and_a_can_scenario_simulates_its_plant():
    from saurian_drake.systems.scenario import CanHardware, Rigid, Simulated

    assert isinstance(load_scenario(DIAGRAMS / "walk.yaml").station, Simulated)
    assert isinstance(load_scenario(DIAGRAMS / "walk_rigid.yaml").station, Rigid)
    can = load_scenario(DIAGRAMS / "hil_virtual_can.yaml")
    assert isinstance(can.station, CanHardware) and can.hardware is can.station
    assert isinstance(can.simulated().station, Simulated)
    assert can.simulated().plant == can.plant
    with pytest.raises(ScenarioError, match="the station is !Simulated"):
        load_scenario(DIAGRAMS / "walk.yaml").hardware


def test_drakes_own_configs_are_the_plant_and_the_integrator():
    from pydrake.multibody.plant import MultibodyPlantConfig
    from pydrake.systems.analysis import SimulatorConfig

    dut = load_scenario(data="plant_config: {discrete_contact_approximation: sap}")
    assert isinstance(dut.plant_config, MultibodyPlantConfig)
    assert dut.plant_config.discrete_contact_approximation == "sap"
    assert dut.plant_config.time_step == 1e-3  # the default kept
    assert isinstance(dut.simulator_config, SimulatorConfig)
    assert (dut.simulator_config.integration_scheme, dut.simulator_config.accuracy) == (
        "runge_kutta3",
        1e-6,
    )
    assert load_scenario(DIAGRAMS / "physical.yaml").plant_config.time_step == 0.000125


def test_rules_between_fields_hold_for_configs_made_in_python():
    from saurian_drake.systems.scenario import ControllerConfig

    with pytest.raises(ScenarioError, match="field 'reversal_dwell_s'"):
        ControllerConfig(reversal_torque_Nm=0.2)


def test_loading_warns_where_the_transition_breaks_the_papers_timing(caplog):
    """5·τ_sl ≤ t_avg/2 (Sec. 5.3.1) for the gait library's mean step: a
    breach is named with its file and both figures; every shipped scenario
    meets it and loads quietly."""
    import logging

    from saurian_drake.gaits.library import load_library
    from saurian_drake.systems.scenario import transition_timing

    def warnings():
        return [
            r.getMessage() for r in caplog.records if r.name == "saurian_drake.systems.scenario"
        ]

    with caplog.at_level(logging.WARNING):  # the paper's own τ_sl on its gaits
        paper = load_scenario(
            DIAGRAMS / "walk_paper.yaml", data="gait: {trajectory: {tau_sl_s: 0.05}}"
        )
    steps = [g.period_s for g in load_library("paper").gaits]
    five_tau, half_step = transition_timing(paper)
    assert five_tau == pytest.approx(5 * paper.gait.trajectory.tau_sl_s)
    assert half_step == pytest.approx(sum(steps) / len(steps) / 2) and five_tau > half_step
    (warning,) = warnings()
    assert "walk_paper.yaml" in warning
    assert f"{five_tau:.3f} s" in warning and f"{half_step:.3f} s" in warning
    shipped = sorted(DIAGRAMS.glob("*.yaml")) + sorted((DIAGRAMS / "rabbit").glob("*.yaml"))
    for path, data in [(path, None) for path in shipped]:
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            within = load_scenario(path, data=data)
        assert not warnings(), (path, data)
        assert transition_timing(within)[0] <= transition_timing(within)[1]
