"""The physical robot's imperfections: each against the physics it models."""

import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from saurian_drake.experiments.campaign import passed
from saurian_drake.experiments.walk import walk
from saurian_drake.model.drives import FIELD_BITS, POSITION_BITS
from saurian_drake.model.robot import load_robot
from saurian_drake.systems.hardware.config import DriveRanges
from saurian_drake.systems.hardware.protocol import float_to_uint, uint_to_float
from saurian_drake.systems.scenario import Scenario, load_scenario
from saurian_drake.systems.station import MakeSaurianStation, set_station_state
from tests.test_scenario import DIAGRAMS, assert_one_line_naming

ACTUATED_JOINTS = load_robot().actuated_joints
STATION_JOINTS = load_robot().station_joints

# The station's systems today, with ideal drives.
IDEAL_SYSTEMS = [
    "plant",
    "scene_graph",
    "actuation_order",
    "state_order",
    "foot_contact",
    "contact_force_order",
    "hip_force",
]
# In the air, the legs bent: no contact for a few hundred ms of free fall.
Q_AIR = np.array([0.0, 2.0, 0.05, 0.4, -0.3, 0.5, 0.2])


def _station(text: str):
    return MakeSaurianStation(load_scenario(data=text))


def _plant_and_context(station, q=Q_AIR, v=np.zeros(7)):
    context = station.CreateDefaultContext()
    set_station_state(station, context, q, v)
    plant = station.GetSubsystemByName("plant")
    return plant, plant.GetMyMutableContextFromRoot(context), context


def test_ideal_station_is_todays():
    dut = MakeSaurianStation(Scenario())
    assert [s.get_name() for s in dut.GetSystems()] == IDEAL_SYSTEMS
    plant = dut.GetSubsystemByName("plant")
    assert plant.num_positions() == plant.num_velocities() == 7
    # Explicit zeros are the defaults: the same diagram.
    zeros = _station(
        "plant: {actuators: {rotor_inertia_kg_m2: 0, coulomb_Nm: 0, sensing: {}}}\n"
        "controller: {drive_damping_Nms_per_rad: 0}"
    )

    def wiring(station):  # the picture without the systems' ids
        return re.sub(r"\d+", "#", station.GetGraphvizString())

    assert wiring(zeros) == wiring(dut)
    np.testing.assert_array_equal(_measured_and_true(zeros)[0], _measured_and_true(dut)[0])


def test_reflected_inertia_adds_gear_squared_rotor_inertia_on_the_joints():
    rotor, gear = 6.07e-5, 9.0
    ideal, ideal_context, _ = _plant_and_context(MakeSaurianStation(Scenario()))
    dut, context, _ = _plant_and_context(
        _station(f"plant: {{actuators: {{rotor_inertia_kg_m2: {rotor}, gear_ratio: {gear}}}}}")
    )
    added = dut.CalcMassMatrix(context) - ideal.CalcMassMatrix(ideal_context)
    expected = np.zeros((7, 7))
    for name in ACTUATED_JOINTS:
        i = dut.GetJointByName(name).velocity_start()
        expected[i, i] = gear**2 * rotor
    np.testing.assert_allclose(added, expected, atol=1e-12)


def test_the_controllers_model_adds_the_plants_reflected_inertia():
    """`controller.reflected_inertia_kg_m2` adds to the compiled tick's M what
    the plant's JointActuator adds: G²·J on each actuated joint (station order
    [hip_x, hip_z, q_T, h_l, h_r, k_l, k_r])."""
    from saurian_drake.model import kernels
    from saurian_drake.systems.control import compound

    rotor, gear = 6.07e-5, 9.0
    ideal, ideal_context, _ = _plant_and_context(MakeSaurianStation(Scenario()))
    dut, context, _ = _plant_and_context(
        _station(f"plant: {{actuators: {{rotor_inertia_kg_m2: {rotor}, gear_ratio: {gear}}}}}")
    )
    plant_added = dut.CalcMassMatrix(context) - ideal.CalcMassMatrix(ideal_context)
    p = kernels.parameter_vector()
    model_added = (
        compound.model_terms(Q_AIR, p, gear**2 * rotor) - compound.model_terms(Q_AIR, p, 0.0)
    )[kernels.M].reshape(7, 7)
    np.testing.assert_allclose(model_added, np.diag([0, 0, 0] + 4 * [gear**2 * rotor]), atol=1e-15)
    v = [dut.GetJointByName(name).velocity_start() for name in STATION_JOINTS]
    np.testing.assert_allclose(model_added, plant_added[np.ix_(v, v)], atol=1e-12)


STEP_S = 1e-4  # a fine step: the scheme's own dissipation is small


def _energy_and_path(station, duration_s=0.25):
    """Mechanical energy change (J) over a free fall with the legs swinging,
    and the joints' rates at every step (station order, rad/s); the station's
    plant steps `STEP_S`."""
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    v0 = np.array([0, 0, 0, 3.0, -3.0, 1.5, 1.5])  # within the joints' limits
    set_station_state(station, context, Q_AIR, v0)
    station.GetInputPort("actuation").FixValue(context, np.zeros(4))
    station.GetInputPort("hip_force").FixValue(context, np.zeros(2))
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)

    def energy():
        return plant.CalcKineticEnergy(plant_context) + plant.CalcPotentialEnergy(plant_context)

    start = energy()
    rates = []
    for k in range(1, round(duration_s / STEP_S) + 1):
        joints = [plant.GetJointByName(n).get_angular_rate(plant_context) for n in ACTUATED_JOINTS]
        rates.append(joints)  # the rates the step's friction acts on
        simulator.AdvanceTo(k * STEP_S)
    return energy() - start, np.array(rates)


@pytest.mark.parametrize("coulomb, viscous", [(0.1, 0.0), (0.0, 0.02)])
def test_friction_dissipates_its_work_in_an_unforced_swing(coulomb, viscous):
    v_s = 0.05
    lossless, _ = _energy_and_path(_station(f"plant_config: {{time_step: {STEP_S}}}"))
    dut = _station(
        f"plant_config: {{time_step: {STEP_S}}}\nplant: {{actuators: {{coulomb_Nm: {coulomb}, "
        f"viscous_Nms_per_rad: {viscous}, coulomb_velocity_rad_per_s: {v_s}}}}}"
    )
    change, rates = _energy_and_path(dut)
    # The friction's power, -F_c·tanh(v/v_s)·v - c·v², summed over the steps.
    work = -np.sum(coulomb * np.tanh(rates / v_s) * rates + viscous * rates**2) * STEP_S
    assert work < -0.01  # the swing moved the joints
    assert change < lossless  # friction only takes energy
    # The energy lost is the friction's work (the step's own error aside).
    assert change - lossless == pytest.approx(work, rel=0.05)


def test_backlash_transmits_nothing_inside_the_dead_band():
    backlash, stiffness, damping = 0.01, 200.0, 0.2
    station = _station(
        "plant: {actuators: {rotor_inertia_kg_m2: 6e-5, gear_ratio: 9, "
        f"backlash_rad: {backlash}, stiffness_Nm_per_rad: {stiffness}, "
        f"damping_Nms_per_rad: {damping}}}}}"
    )
    plant, plant_context, context = _plant_and_context(station)
    forces = station.GetSubsystemByName("drive_forces")
    forces_context = forces.GetMyContextFromRoot(context)
    link, rotor = plant.GetJointByName("left_knee"), plant.GetJointByName("left_knee_rotor")
    for delta, expected in [
        (0.0, 0.0),
        (0.0049, 0.0),
        (-0.0049, 0.0),
        (0.008, stiffness * 0.003),
        (-0.008, -stiffness * 0.003),
    ]:
        rotor.set_angle(plant_context, link.get_angle(plant_context) + delta)
        rotor.set_angular_rate(plant_context, 0.5)  # the rotor turning toward the link
        out = forces.get_output_port().Eval(forces_context)
        on_link, on_rotor = out[link.velocity_start()], out[rotor.velocity_start()]
        engaged = expected != 0.0
        torque = expected + (damping * 0.5 if engaged else 0.0)
        assert on_link == pytest.approx(torque, abs=1e-12)
        assert on_rotor == pytest.approx(-torque, abs=1e-12)


def test_the_encoders_read_the_rotor_through_the_compliance():
    station = _station(
        "plant: {actuators: {rotor_inertia_kg_m2: 6e-5, gear_ratio: 9, stiffness_Nm_per_rad: 300}}"
    )
    plant, plant_context, context = _plant_and_context(station)
    measured = station.GetOutputPort("measured_state")
    np.testing.assert_allclose(measured.Eval(context)[:7], Q_AIR)  # settled: rotor on link
    plant.GetJointByName("right_hip_rotor").set_angle(plant_context, Q_AIR[4] + 0.01)
    assert measured.Eval(context)[4] == pytest.approx(Q_AIR[4] + 0.01)


def test_quantization_is_the_protocols_within_half_a_step():
    station = _station("plant: {actuators: {sensing: {quantize_encoders: true}}}")
    ranges = DriveRanges()
    p_lo, p_hi = ranges.position_rad
    v_lo, v_hi = ranges.velocity_rad_per_s
    rng = np.random.default_rng(1)
    context = station.CreateDefaultContext()
    for _ in range(20):
        q = Q_AIR + rng.uniform(-1, 1, 7)
        v = rng.uniform(-20, 20, 7)
        set_station_state(station, context, q, v)
        y = station.GetOutputPort("measured_state").Eval(context)
        for i in range(3, 7):
            lsb = (p_hi - p_lo) / (2**POSITION_BITS - 1)
            assert abs(y[i] - q[i]) <= lsb / 2 + 1e-12
            code = float_to_uint(q[i], p_lo, p_hi, POSITION_BITS)
            assert y[i] == pytest.approx(uint_to_float(code, p_lo, p_hi, POSITION_BITS), abs=1e-12)
            lsb = (v_hi - v_lo) / (2**FIELD_BITS - 1)
            assert abs(y[7 + i] - v[i]) <= lsb / 2 + 1e-12
        assert abs(y[0] - q[0]) <= 0.5e-5 + 1e-12  # the boom node's 10 µm
        np.testing.assert_array_equal(y[7:10], v[:3])  # the boom's rates: not its node's


def test_torque_command_quantization_within_half_a_step():
    station = _station("plant: {actuators: {sensing: {quantize_torque: true}}}")
    dut = station.GetSubsystemByName("torque_quantization")
    context = dut.CreateDefaultContext()
    lo, hi = DriveRanges().torque_Nm
    lsb = (hi - lo) / (2**FIELD_BITS - 1)
    for u in np.linspace(-5.0, 5.0, 41):
        dut.get_input_port().FixValue(context, np.full(4, u))
        out = dut.get_output_port().Eval(context)
        assert np.all(np.abs(out - u) <= lsb / 2 + 1e-12)
        assert out[0] == pytest.approx(uint_to_float(float_to_uint(u, lo, hi, 12), lo, hi, 12))


def _measured_and_true(station, ticks=30):
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    set_station_state(station, context, Q_AIR, np.array([0, 0, 0, 3.0, -3.0, 4.0, -4.0]))
    station.GetInputPort("actuation").FixValue(context, np.array([0.5, -0.5, 0.2, 0.1]))
    station.GetInputPort("hip_force").FixValue(context, np.zeros(2))
    state_order = station.GetSubsystemByName("state_order")
    state_context = state_order.GetMyContextFromRoot(context)
    measured, true = [], []
    for k in range(ticks):
        simulator.AdvanceTo(k * 1e-3)
        measured.append(station.GetOutputPort("measured_state").Eval(context).copy())
        true.append(state_order.get_output_port().Eval(state_context).copy())
    return np.array(measured), np.array(true)


def test_measurement_delay_is_exactly_one_control_period():
    measured, true = _measured_and_true(
        _station("plant: {actuators: {sensing: {delay_periods: 1}}}")
    )
    # Sample k is the state after k updates (0 and 1: the t = 0 update
    # done); the delay starts full of the initial state, then lags one.
    np.testing.assert_array_equal(measured[1][:7], Q_AIR)
    np.testing.assert_array_equal(measured[2:], true[1:-1])
    assert np.abs(true[1:] - true[:-1]).max() > 1e-3  # it moved, so a lag is visible


def test_noise_is_seeded_and_of_the_given_size():
    text = "plant: {actuators: {sensing: {position_noise_rad: 0.001, seed: %d}}}"
    a, true = _measured_and_true(_station(text % 1), ticks=200)
    b, _ = _measured_and_true(_station(text % 1), ticks=200)
    c, _ = _measured_and_true(_station(text % 2), ticks=200)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    error = a[1:, 2:7] - true[1:, 2:7]
    assert np.std(error) == pytest.approx(0.001, rel=0.15)
    np.testing.assert_array_equal(a[:, :2], true[:, :2])  # the boom's travel: no noise


def test_boom_mass_and_friction_act_on_the_hip():
    ideal, ideal_context, _ = _plant_and_context(MakeSaurianStation(Scenario()))
    station = _station("plant: {actuators: {boom: {mass_kg: 0.2, coulomb_N: 0.3}}}")
    dut, context, root = _plant_and_context(station, v=np.array([0.4, -0.2, 0, 0, 0, 0, 0]))
    added = dut.CalcMassMatrix(context) - ideal.CalcMassMatrix(ideal_context)
    for name in ("hip_x", "hip_z"):
        i = dut.GetJointByName(name).velocity_start()
        assert added[i, i] == pytest.approx(0.2)
    forces = station.GetSubsystemByName("drive_forces")
    out = forces.get_output_port().Eval(forces.GetMyContextFromRoot(root))
    x, z = (dut.GetJointByName(n).velocity_start() for n in ("hip_x", "hip_z"))
    assert out[x] == pytest.approx(-0.3 * np.tanh(0.4 / 0.01))
    assert out[z] == pytest.approx(0.3 * np.tanh(0.2 / 0.01))


@pytest.mark.parametrize(
    "text, field",
    [
        ("plant: {actuators: {coulomb_Nm: -0.1}}\n", "plant.actuators.coulomb_Nm"),
        ("plant: {actuators: {gear_ratio: 0}}\n", "plant.actuators.gear_ratio"),
        ("plant: {actuators: {backlash_rad: 0.01}}\n", "plant.actuators.backlash_rad"),
        (
            "plant: {actuators: {stiffness_Nm_per_rad: 300}}\n",
            "plant.actuators.stiffness_Nm_per_rad",
        ),
        (
            "plant: {actuators: {rotor_inertia_kg_m2: 6e-5, gear_ratio: 9, "
            "stiffness_Nm_per_rad: 1e5}}\n",
            "plant.actuators.stiffness_Nm_per_rad",
        ),
        (
            "plant: {actuators: {coulomb_Nm: 0.5, coulomb_velocity_rad_per_s: 0.001}}\n",
            "plant.actuators.coulomb_velocity_rad_per_s",
        ),
        (
            "plant: {actuators: {sensing: {delay_periods: 1.5}}}\n",
            "plant.actuators.sensing.delay_periods",
        ),
        (
            "plant: {actuators: {sensing: {quantize_torque: 1}}}\n",
            "plant.actuators.sensing.quantize_torque",
        ),
        (
            "plant: {actuators: {sensing: {position_noise_rad: -1}}}\n",
            "plant.actuators.sensing.position_noise_rad",
        ),
        ("plant: {actuators: {boom: {mass_kg: -0.1}}}\n", "plant.actuators.boom.mass_kg"),
        ("plant: {actuators: {boom: {frcition: 1}}}\n", "plant.actuators.boom.frcition"),
        ("station: !Rigid {}\nplant: {actuators: {coulomb_Nm: 0.1}}\n", "plant.actuators"),
        ("controller: {reflected_inertia_kg_m2: -1}\n", "controller.reflected_inertia_kg_m2"),
        ("controller: {drive_damping_Nms_per_rad: -1}\n", "controller.drive_damping_Nms_per_rad"),
        # Beyond what the sampled drive loop holds on the rotor at the 1 ms step.
        (
            "plant: {actuators: {rotor_inertia_kg_m2: 6e-5, gear_ratio: 9, "
            "stiffness_Nm_per_rad: 300}}\ncontroller: {drive_damping_Nms_per_rad: 5}\n",
            "controller.drive_damping_Nms_per_rad",
        ),
        # Beyond the MIT kd field of the drives (0-5 N·m·s/rad at gear 1).
        (
            "plant_config: {time_step: 0.0001}\ncontroller: {drive_damping_Nms_per_rad: 6}\n",
            "controller.drive_damping_Nms_per_rad",
        ),
        (
            "station: !Rigid {}\ncontroller: {drive_damping_Nms_per_rad: 1}\n",
            "controller.drive_damping_Nms_per_rad",
        ),
    ],
)
def test_bad_actuator_field_is_named_with_the_file(tmp_path, text, field):
    assert_one_line_naming(tmp_path, text, field)


DRIVE_KD = 2.0
DRIVE_TEXT = (
    "plant_config: {time_step: 0.000125}\n"
    "plant: {actuators: {rotor_inertia_kg_m2: 6e-5, gear_ratio: 9, "
    "stiffness_Nm_per_rad: 20000, damping_Nms_per_rad: 1}}\n"
    f"controller: {{drive_damping_Nms_per_rad: {DRIVE_KD}}}"
)


def test_the_drive_loop_adds_kd_times_the_rate_departure_since_the_tick():
    """Each drive applies clamp(τ + kd·(q̇_tick - q̇_rotor), ±5 N·m): the
    command at the state the controller measured, and kd against every
    departure of the rotor's rate from it within the period."""
    station = _station(DRIVE_TEXT)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    v0 = np.array([0, 0, 0, 3.0, -3.0, 1.5, 1.5])
    set_station_state(station, context, Q_AIR, v0)
    tau = np.array([0.5, -0.3, 0.2, 4.9])
    station.GetInputPort("actuation").FixValue(context, tau)
    station.GetInputPort("hip_force").FixValue(context, np.zeros(2))
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    rotors = [plant.GetJointByName(f"{n}_rotor") for n in ACTUATED_JOINTS]
    drive_torque = station.GetOutputPort("drive_torque")
    # Settled: the rotors at the links' rates, the tick's rates the same.
    np.testing.assert_allclose(drive_torque.Eval(context), tau, atol=1e-12)
    hold = station.GetSubsystemByName("measured_at_tick")
    hold_context = hold.GetMyContextFromRoot(context)
    held = []
    for t in (0.0005, 0.000875, 0.00125, 0.0015, 0.00175):
        simulator.AdvanceTo(t)  # the rates measured at the latest tick are held
        held.append(hold.get_output_port().Eval(hold_context)[10:14].copy())
        rates = np.array([r.get_angular_rate(plant_context) for r in rotors])
        assert np.max(np.abs(rates - held[-1])) > 0.01  # the rotors moved on
        expected = np.clip(tau + DRIVE_KD * (held[-1] - rates), -5.0, 5.0)
        np.testing.assert_allclose(drive_torque.Eval(context), expected, atol=1e-9)
    np.testing.assert_array_equal(held[0], held[1])  # one period: one sample
    np.testing.assert_array_equal(held[2], held[4])
    assert np.max(np.abs(held[2] - held[0])) > 0.01  # the next tick's
    rotors[3].set_angular_rate(plant_context, held[-1][3] - 1.0)  # 4.9 + 2 N·m asked
    assert drive_torque.Eval(context)[3] == 5.0  # the drive's torque limit
    # The rotors feel the loop's part as a generalized force, the links nothing of it.
    expected = drive_torque.Eval(context)
    forces = station.GetSubsystemByName("drive_forces")
    out = forces.GetOutputPort("generalized_forces").Eval(forces.GetMyContextFromRoot(context))
    no_loop = _station(DRIVE_TEXT.replace(f"drive_damping_Nms_per_rad: {DRIVE_KD}", ""))
    forces_0 = no_loop.GetSubsystemByName("drive_forces")
    context_0 = no_loop.CreateDefaultContext()
    no_loop.GetSubsystemByName("plant").SetPositionsAndVelocities(
        no_loop.GetSubsystemByName("plant").GetMyMutableContextFromRoot(context_0),
        plant.GetPositionsAndVelocities(plant_context),
    )
    base = forces_0.get_output_port().Eval(forces_0.GetMyContextFromRoot(context_0))
    index = [r.velocity_start() for r in rotors]
    np.testing.assert_allclose((out - base)[index], expected - tau, atol=1e-9)
    others = np.setdiff1d(np.arange(len(out)), index)
    np.testing.assert_allclose((out - base)[others], 0.0, atol=1e-12)


def test_the_hardware_command_carries_the_drive_loop():
    """The CAN command of a drive loop: v = the measured rate and kd, both
    on the motor side, and the torque; the drive's law t_ff + kd·(v - v_m),
    joint side, is the simulated drive's τ + kd·(q̇ - q̇_motor)."""
    from saurian_drake.systems.hardware.config import Drive
    from saurian_drake.systems.hardware.protocol import JointScale, decode_command

    drive = Drive(gear_ratio=3.0, direction=-1)
    dut = JointScale(drive)
    command = decode_command(dut.torque_command(1.2, 0.7, 9.0), drive.ranges)
    assert command.kp_Nm_per_rad == 0.0
    assert command.kd_Nms_per_rad == pytest.approx(1.0, abs=5 / 4095)  # 9 / 3²
    assert command.velocity_rad_per_s == pytest.approx(-2.1, abs=0.01)  # -3 · 0.7
    assert dut.joint_torque(command.torque_Nm) == pytest.approx(1.2, abs=0.03)
    for rate in (0.7, 0.2, -1.0):  # the motor's rate now, joint side
        motor = command.kd_Nms_per_rad * (command.velocity_rad_per_s - dut.motor_velocity(rate))
        law = dut.joint_torque(command.torque_Nm + motor)
        assert law == pytest.approx(1.2 + 9.0 * (0.7 - rate), abs=0.05)
    # Without the loop: the pure torque command, whatever the rate.
    assert dut.torque_command(1.2, 0.7, 0.0) == dut.torque_command(1.2)


def test_the_drive_loop_walks_a_compliant_robot_the_plain_one_cannot():
    """A stiff, lightly damped transmission (1 N·m·s/rad across 20000
    N·m/rad) on the nominal walk: with the drive loop it walks, without it
    the stance foot unloads or slips."""
    base = (
        "plant_config: {time_step: 0.000125}\n"
        "plant: {actuators: {rotor_inertia_kg_m2: 5.79e-5, gear_ratio: 9, "
        "stiffness_Nm_per_rad: 20000, damping_Nms_per_rad: 0.5}}\n"
    )
    with_loop = load_scenario(
        data=base + "controller: {drive_damping_Nms_per_rad: 5, reflected_inertia_kg_m2: 0.01219}"
    )
    m = walk(scenario=with_loop, steps=6).metrics
    assert m["steps"] == 6 and not m["fell"] and m["min_normal_force_N"] > 10
    plain = load_scenario(data=base + "controller: {reflected_inertia_kg_m2: 0.00469}")
    m = walk(scenario=plain, steps=6).metrics
    assert m["fell"] or not passed(m, plain.plant.contact.friction)


def test_physical_robot_walks_twenty_steps_within_the_constraints():
    scenario = load_scenario(DIAGRAMS / "physical.yaml")
    m = walk(scenario=scenario).metrics
    assert m["steps"] == 20 and not m["fell"]
    assert passed(m, scenario.plant.contact.friction)
    assert m["max_abs_torque_Nm"] <= 5.0 + 1e-9
    assert m["min_normal_force_N"] > 0
    assert m["max_friction_ratio"] <= 0.6
    assert abs(m["mean_step_length_m"] - 0.15) < 0.01


def test_the_backlash_needs_the_slower_gpi():
    """Within the 3.5 mrad play of `physical.yaml`'s drives the GPI's loop
    (conditionally stable: five integrators) loses gain; at the paper's
    roots its torques chatter through the play and the stance foot unloads
    and slides within 6 steps, where at the file's roots (0.3 of them) it
    stays loaded and inside the friction cone."""
    paper_roots = load_scenario(
        DIAGRAMS / "physical.yaml", data="controller: {roots: [-40, -50, -60, -65, -70, -75]}"
    )
    m = walk(scenario=paper_roots, steps=6).metrics
    assert m["fell"] or not passed(m, paper_roots.plant.contact.friction)
    dut = load_scenario(DIAGRAMS / "physical.yaml")
    m = walk(scenario=dut, steps=6).metrics
    assert m["steps"] == 6 and passed(m, dut.plant.contact.friction)
    assert m["min_normal_force_N"] > 20


def test_the_can_emulator_is_the_physical_robot(tmp_path):
    from tests.test_hardware_hil import hil_scenario, run_hil

    scenario = hil_scenario()
    physical = load_scenario(DIAGRAMS / "physical.yaml")
    scenario.plant_config = physical.plant_config
    scenario.plant = physical.plant
    scenario.gait = physical.gait
    for name in ("roots", "reflected_inertia_kg_m2", "drive_damping_Nms_per_rad",
                 "reversal_torque_Nm", "reversal_dwell_s"):  # fmt: skip
        setattr(scenario.controller, name, getattr(physical.controller, name))
    # Lockstep: wait for the emulator through a busy machine's stalls.
    scenario.hardware.watchdog.reply_deadline_s = 0.5
    hil, session, emulator = run_hil(scenario, tmp_path, steps=3)
    assert session.fault is None
    assert not hil.metrics["fell"] and hil.metrics["steps"] >= 3
    # The emulator's robot is the station's, which the boom and the drives
    # slow (0.398 against 0.415 m/s for the ideal robot on the same gaits
    # over three steps; through the emulator, where the exchange is found
    # from kinematics and the boom's rates through their filter, 0.411).
    direct = walk(scenario=scenario.simulated(), steps=3).metrics["mean_speed_mps"]
    ideal_scenario = hil_scenario().simulated()
    ideal_scenario.gait = physical.gait
    ideal = walk(scenario=ideal_scenario, steps=3).metrics["mean_speed_mps"]
    assert hil.metrics["mean_speed_mps"] == pytest.approx(direct, rel=0.05)
    assert direct < 0.97 * ideal
