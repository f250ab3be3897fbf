"""Every robot is a folder of data: the shipped ones, and one a user adds.

The physics checks of the pinned model run on every shipped robot in
test_dynamics.py (`EVERY_ROBOT`); RABBIT's model against its published one in
test_rabbit_model.py. Here: each robot's compiled kernels and controller in
one process, each robot's gaits returning to their fixed points, RABBIT's
walk, a robot added as a folder alone, and no robot's figures in the code.
"""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from saurian_drake import load_robot, load_scenario, swing_dynamics, walk
from saurian_drake.cli import main
from saurian_drake.errors import SaurianError
from saurian_drake.gaits.library import load_library
from saurian_drake.gaits.zero_dynamics import HybridZeroDynamics
from saurian_drake.model import kernels, pinned
from saurian_drake.model.dynamics import PinnedDynamics, pinned_model, pinned_state
from saurian_drake.model.resources import scenario_path, shipped_robots

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = shipped_robots()


def _states(robot, seed, n=4):
    """Station-order states [q (7), v (7)] with the legs near the walking range."""
    rng = np.random.default_rng(seed)
    leg = float(pinned_model(robot=robot).hip_position(np.zeros(5))[1])
    out = []
    for _ in range(n):
        q = np.r_[rng.uniform(-1, 1), leg, rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5, 2),
                  rng.uniform(0.0, 1.0, 2)]  # fmt: skip
        out.append(np.r_[q, rng.normal(size=7)])
    return out


def test_the_shipped_robots_are_saurian_and_rabbit():
    assert ROBOTS == ("rabbit", "saurian")
    assert pinned_model(robot="saurian").total_mass == pytest.approx(5.3, abs=1e-12)
    assert pinned_model(robot="rabbit").total_mass == pytest.approx(32.0, abs=1e-12)


def test_both_robots_in_one_process_each_get_their_own_kernels():
    """Each robot's compiled model, loaded one after the other in one process,
    is its own `PinnedDynamics`, and a controller of each evaluates its own."""
    modules = {name: kernels.load_kernels(name) for name in ROBOTS}
    assert len({m.KEY for m in modules.values()}) == len(ROBOTS)
    for name in (*ROBOTS, ROBOTS[0]):
        module, reference = modules[name], PinnedDynamics(robot=name)
        p = kernels.parameter_vector()
        for y in _states(name, seed=len(name)):
            terms = np.empty(kernels.TERMS_SIZE)
            module.mass_terms(y[:7], p, terms)
            for stance in (0, 1):
                q_s, v_s = pinned_state(y, stance)
                d = reference.swing_dynamics(q_s, v_s)
                D, G = pinned.pinned_mass_gravity(terms, stance)
                np.testing.assert_allclose(D, d.D, atol=1e-9 * np.abs(d.D).max())
                np.testing.assert_allclose(G, d.G, atol=1e-9 * np.abs(d.G).max())


def test_a_controller_of_each_robot_runs_its_own_model():
    from saurian_drake.systems.control import compound
    from saurian_drake.systems.control.compound import CompoundController

    for name in (*ROBOTS, ROBOTS[0]):
        library = load_library(robot=name)
        module = kernels.load_kernels(name)
        y = _states(name, seed=5, n=1)[0]
        dut = CompoundController(library, initial_state=y, model_kernels=module,
                                 initial_step_length_m=library.gaits[0].step_length_m)  # fmt: skip
        tick = dut.GetSubsystemByName("detector_generator_gpi")
        context = dut.CreateDefaultContext()
        dut.GetInputPort("measured_state").FixValue(context, y)
        dut.GetInputPort("step_length").FixValue(context, [library.gaits[0].step_length_m])
        tick_context = tick.GetMyMutableContextFromRoot(context)
        tick_context.SetDiscreteState(tick.EvalUniquePeriodicDiscreteUpdate(tick_context))
        state = tick_context.get_discrete_state(0).get_value().view(compound.STATE)[0]
        expected = np.empty(kernels.TERMS_SIZE)
        module.mass_terms(y[:7], kernels.parameter_vector(), expected)
        np.testing.assert_array_equal(state["memory"]["previous_terms"], expected)


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_gait_of_every_robot_returns_to_its_fixed_point(robot):
    library = load_library(robot=robot)
    model = pinned_model(robot=robot)
    for gait in library.gaits:
        hzd = HybridZeroDynamics(gait.constraints, model)
        z = gait.fixed_point
        np.testing.assert_allclose(hzd.return_map(z), z, rtol=1e-6, atol=1e-8)
        assert max(gait.poincare_eigenvalues_abs) < 1
        assert gait.max_torque_Nm < load_robot(robot).torque_limit_Nm


def test_rabbit_walks_within_its_limits():
    """RABBIT's walk on the contact plant, under the same controller: no
    fall, every exchange, within its torque limit and friction cone."""
    scenario = load_scenario(scenario_path("rabbit/walk.yaml"))
    assert scenario.robot == "rabbit"
    assert scenario.controller.torque_limit_Nm == 100.0
    assert scenario.gait.library == "rabbit"
    m = walk(scenario=scenario, steps=6).metrics
    assert not m["fell"] and m["steps"] == 6
    assert m["max_abs_torque_Nm"] < 0.8 * 100.0
    assert m["max_friction_ratio"] < 0.9 * 0.6
    assert m["min_normal_force_N"] > 0.1 * 32.0 * 9.81
    assert 0.30 < m["mean_step_length_m"] < 0.38


def test_a_robot_is_a_folder_alone(tmp_path, monkeypatch):
    """A robot added as a new user would: a folder with a URDF and a robot
    file, named by its path in the API and in a scenario."""
    folder = tmp_path / "walker"
    shutil.copytree(load_robot("rabbit").folder, folder)
    text = (folder / "robot.yaml").read_text()
    (folder / "robot.yaml").write_text(text.replace("name: rabbit\n", "name: walker\n", 1))
    robot = load_robot(folder)
    assert robot.name == "walker" and robot.folder == folder.resolve()
    q, v = np.array([0.2, -0.3, 0.1, 0.4, 0.05]), np.array([0.5, -1.0, 0.2, 1.5, -0.3])
    np.testing.assert_array_equal(
        swing_dynamics(q, v, robot=folder).D, swing_dynamics(q, v, robot="rabbit").D
    )
    monkeypatch.chdir(tmp_path)
    scenario = load_scenario(data="robot: walker\ngait: {step_length_m: 0.34}")
    assert scenario.gait.library == "rabbit" and scenario.controller.torque_limit_Nm == 100.0


@pytest.mark.parametrize(
    "change, needle",
    [
        (("q1_left", "q1_leftt"), "joints.left_hip"),
        (("left_toe", "left_toes"), "links.left_foot"),
        (("torque_limit_Nm: 100.0", ""), "torque_limit_Nm"),
    ],
)
def test_a_bad_robot_file_names_the_field(tmp_path, change, needle):
    folder = tmp_path / "walker"
    shutil.copytree(load_robot("rabbit").folder, folder)
    text = (folder / "robot.yaml").read_text()
    (folder / "robot.yaml").write_text(text.replace(*change, 1))
    with pytest.raises(SaurianError, match=re.escape(needle)):
        load_robot(folder)


def test_a_robot_that_is_not_there_is_one_line(tmp_path, capsys):
    path = tmp_path / "nobody.yaml"
    path.write_text("robot: no-such-robot\n")
    assert main(["walk", str(path), "--steps", "1", "--no-stability"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "field 'robot'" in err[0] and str(path) in err[0], err
    assert "neither a shipped robot" in err[0]


def test_rabbit_on_can_hardware_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "rabbit_can.yaml"
    path.write_text("robot: rabbit\nstation: !CanHardware {}\n")
    assert main(["hardware", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no CAN map" in err[0] and str(path) in err[0], err


# Saurian's Table 1 figures (lengths, centres of mass, inertias) and its link
# names: they live in its folder (urdf/saurian/) and nowhere in the code.
SAURIAN_ONLY = [r"0\.291\b", r"0\.185\b", r"0\.086\b", r"0\.062\b", r"\b0\.014\b"] + [
    rf"[\"']{name}[\"']" for name in ("left_thigh", "right_shin", "left_foot", "right_foot",
                                     "torso_pitch", "hip_x", "hip_z", "boom", "left_knee")
]  # fmt: skip


def test_no_robots_figures_or_names_in_the_code():
    found = []
    for path in (ROOT / "saurian_drake").rglob("*.py"):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            for pattern in SAURIAN_ONLY:
                if re.search(pattern, code):
                    found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not found, "\n".join(found)


def test_a_can_station_takes_its_robots_can_map(tmp_path, monkeypatch):
    """A `station: !CanHardware` that names no drives has its robot's, from
    the CAN map in the robot's folder; one that names them keeps its own."""
    from saurian_drake.systems.hardware.config import robot_drives

    saurian = load_scenario(data="station: !CanHardware {}")
    assert [(d.joint, d.drive_id) for d in saurian.station.drives] == [
        ("h_l", 1), ("h_r", 2), ("k_l", 3), ("k_r", 4)
    ]
    assert saurian.station.drives == robot_drives("saurian")
    folder = tmp_path / "walker"
    shutil.copytree(load_robot("saurian").folder, folder)
    can = (folder / "can.yaml").read_text()
    (folder / "can.yaml").write_text(can.replace("drive_id: 4", "drive_id: 9"))
    monkeypatch.chdir(tmp_path)
    mine = load_scenario(data="robot: walker\nstation: !CanHardware {}")
    assert [d.drive_id for d in mine.station.drives] == [1, 2, 3, 9]
    named = load_scenario(
        data="robot: walker\nstation: !CanHardware {drives: [{joint: h_l, drive_id: 7}, "
        "{joint: h_r, drive_id: 8}, {joint: k_l, drive_id: 5}, {joint: k_r, drive_id: 6}]}"
    )
    assert [d.drive_id for d in named.station.drives] == [7, 8, 5, 6]


def test_a_scenarios_robot_fields_are_its_robot_files():
    """The configs' own defaults (the default robot's file) and
    `Scenario.for_robot` (any robot's) read the same fields: for the default
    robot they agree, and for RABBIT every robot field is its file's."""
    from saurian_drake.systems.scenario import ROBOT_DEFAULTS, Scenario

    def get(scenario, field):
        for name in field.split("."):
            scenario = getattr(scenario, name)
        return scenario

    default, rabbit, robot = Scenario(), Scenario.for_robot("rabbit"), load_robot("rabbit")
    for field, source in ROBOT_DEFAULTS.items():
        assert get(Scenario.for_robot("saurian"), field) == get(default, field), field
        assert get(default, field) == load_robot().value(source), field
        assert get(rabbit, field) == robot.value(source), field
    assert rabbit.controller.torque_limit_Nm == 100.0 and rabbit.fall.min_hip_height_m == 0.43
