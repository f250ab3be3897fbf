"""The physical robot's imperfections (Sec. 6.5): drives, sensing, the boom.

`plant.actuators` of a scenario; every effect is off by default, and with
all of them off the station is built exactly as without this module.

- Drives: the rotor's inertia reflected through the gear (`JointActuator`
  rotor inertia and gear ratio, G²·J on the joint's diagonal of the mass
  matrix), viscous friction (Drake's joint damping, implicit in the step)
  and Coulomb friction, regularised as F_c·tanh(v / v_s); a compliant or
  backlashed transmission makes the rotor a body of its own on the link's
  axis, joined to the link by a series spring k and damper c with a dead
  band of the backlash's width, in which nothing is transmitted. The
  friction then acts on the rotor, and the encoder reads the rotor.
- Sensing: the MIT protocol's quantization of positions (16 bits) and rates
  (12 bits) over the AK80-9's ranges, the boom node's units (`model.drives`), measurement delay of
  whole control periods, white noise with a seed; the torque command's 12
  bits.
- The boom: its mass felt at the hip and friction on the hip's travel.
- The drives' own rate loop (`controller.drive_damping_Nms_per_rad` > 0):
  the MIT command's kd at the drive's rate, every plant step, on the motor's
  own rate, with v_des the rates the controller measured at its latest tick
  (held over the period): each drive applies τ + kd·(q̇_measured - q̇_motor)
  (the MIT law of `model.drives`, joint side, with kp = 0), the
  controller's torque at the state it measured, and resists every
  departure from that state's rate within the period. To the controller
  that is an inertia of about kd·(delay + T/2) on each joint, which its
  model may add (`controller.reflected_inertia_kg_m2`).

The forces (friction, transmission) are one Python system of the plant's
state and each quantization another, vectorized (Drake's primitives have no
tanh, dead band or rounding; its SymbolicVectorSystem aborts the process in
a diagram with continuous state, as `saurian simulate`'s joint hold has);
the delay is Drake's `DiscreteTimeDelay`, the viscous friction Drake's
joint damping; the noise updates once a control period.
"""

import dataclasses
import functools
import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia, UnitInertia
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import (
    Adder,
    DiscreteTimeDelay,
    MatrixGain,
    PassThrough,
    ZeroOrderHold,
)

from saurian_drake.errors import ScenarioError
from saurian_drake.model.drives import (
    BOOM_HEIGHT_M,
    BOOM_PITCH_RAD,
    BOOM_TRAVEL_M,
    FIELD_BITS,
    POSITION_BITS,
    POSITION_RANGE_RAD,
    TORQUE_RANGE_NM,
    VELOCITY_RANGE_RAD_PER_S,
    MitCommand,
    mit_torque,
)
from saurian_drake.model.robot import ModelParameters, Robot, load_robot
from saurian_drake.systems.fields import non_negative, positive


@dataclasses.dataclass
class Sensing:
    """What the encoders, the bus and the boom node do to the measurement."""

    # Quantize joint angles and rates as the MIT protocol does (16 and 12
    # bits over the AK80-9's ranges, `model.drives`), the boom's angles and
    # travel to its node's units.
    quantize_encoders: bool = False
    # Quantize the torque command to the protocol's 12 bits over ±18 N·m.
    quantize_torque: bool = False
    # Whole control periods by which `measured_state` lags the robot.
    delay_periods: int = non_negative(0)
    # Standard deviation of white noise on each measured angle (rad) and
    # rate (rad/s) of the joints and the torso, drawn once a control period.
    position_noise_rad: float = non_negative(0.0)
    velocity_noise_rad_per_s: float = non_negative(0.0)
    # Seed of the noise (the same seed gives the same noise).
    seed: int = 0


@dataclasses.dataclass
class Boom:
    """The central bar the hip rides on."""

    # The boom's mass felt at the hip (kg): its inertia along x and z and
    # its weight.
    mass_kg: float = non_negative(0.0)
    # Viscous friction on the hip's travel and height (N·s/m).
    viscous_Ns_per_m: float = non_negative(0.0)
    # Coulomb friction on the hip's travel and height (N), regularised
    # below `coulomb_velocity_m_per_s`.
    coulomb_N: float = non_negative(0.0)
    coulomb_velocity_m_per_s: float = positive(0.01)


@dataclasses.dataclass
class Actuators:
    """The four drives, alike, and what the station measures (all off by default)."""

    # The motor's rotor inertia, motor side (kg·m²), and the gear ratio
    # (motor turns per joint turn): the joint feels G²·J.
    rotor_inertia_kg_m2: float = non_negative(0.0)
    gear_ratio: float = positive(1.0)
    # Viscous friction (N·m·s/rad) and Coulomb friction (N·m), joint side.
    viscous_Nms_per_rad: float = non_negative(0.0)
    coulomb_Nm: float = non_negative(0.0)
    # Coulomb friction is F_c·tanh(v / v_s) with this v_s (rad/s).
    coulomb_velocity_rad_per_s: float = positive(0.05)
    # Total play between rotor and link (rad); needs a stiffness.
    backlash_rad: float = non_negative(0.0)
    # Series stiffness (N·m/rad) and damping (N·m·s/rad) between rotor and
    # link; 0 is a rigid transmission.
    stiffness_Nm_per_rad: float = non_negative(0.0)
    damping_Nms_per_rad: float = non_negative(0.0)
    sensing: Sensing = dataclasses.field(default_factory=Sensing)
    boom: Boom = dataclasses.field(default_factory=Boom)


NON_NEGATIVE_FIELDS = {
    "rotor_inertia_kg_m2",
    "reflected_inertia_kg_m2",
    "viscous_Nms_per_rad",
    "coulomb_Nm",
    "backlash_rad",
    "stiffness_Nm_per_rad",
    "damping_Nms_per_rad",
    "delay_periods",
    "position_noise_rad",
    "velocity_noise_rad_per_s",
    "mass_kg",
    "viscous_Ns_per_m",
    "coulomb_N",
    "drive_damping_Nms_per_rad",
}

# Explicit forces are stable at the step h while their stiffness (or slope)
# K against the inertia J they act on keeps ω·h = sqrt(K/J)·h below this.
_MAX_OMEGA_H = 0.5
# And a damping (or slope of a velocity force) C below C·h/J of this.
_MAX_DAMPING_H = 1.0

_FIELD = "plant.actuators"


def has_transmission(a: Actuators) -> bool:
    """A compliant or backlashed drive: the rotor is a body of its own."""
    return a.stiffness_Nm_per_rad > 0 or a.backlash_rad > 0


def _has_forces(a: Actuators) -> bool:
    return has_transmission(a) or a.coulomb_Nm > 0 or a.boom.coulomb_N > 0


def drive_damping(scenario) -> float:
    """The drives' own loop's kd (joint side, N·m·s/rad); 0: pure torque."""
    return scenario.controller.drive_damping_Nms_per_rad


def _has_sensing(s: Sensing) -> bool:
    return (
        s.quantize_encoders
        or s.delay_periods > 0
        or s.position_noise_rad > 0
        or s.velocity_noise_rad_per_s > 0
    )


def adds_state(a: Actuators) -> bool:
    """Whether the effects add state that a robot's [q, v] does not carry: a
    sensing delay, noise, quantization, or a rotor body of its own."""
    return has_transmission(a) or _has_sensing(a.sensing) or a.sensing.quantize_torque


def is_ideal(a: Actuators) -> bool:
    """True when no effect is on (the station is then today's)."""
    return not (
        _has_forces(a)
        or _has_sensing(a.sensing)
        or a.sensing.quantize_torque
        or a.rotor_inertia_kg_m2 > 0
        or a.viscous_Nms_per_rad > 0
        or a.boom.mass_kg > 0
        or a.boom.viscous_Ns_per_m > 0
    )


@functools.lru_cache(maxsize=16)
def _inertias(robot: Robot, model_key: tuple) -> tuple[float, float]:
    """(smallest diagonal of the actuated joints' mass matrix, robot mass)."""
    plant = MultibodyPlant(0.0)
    robot.add_to(plant, ModelParameters.from_key(model_key))
    plant.Finalize()
    mass = plant.CalcMassMatrix(plant.CreateDefaultContext())
    joints = [plant.GetJointByName(n).velocity_start() for n in robot.actuated_joints]
    hip_x = plant.GetJointByName(robot.boom_joints[0]).velocity_start()
    return float(min(mass[j, j] for j in joints)), float(mass[hip_x, hip_x])


def check_actuators(a: Actuators, model, time_step_s: float, robot=None) -> None:
    """Raises ScenarioError("field 'plant.actuators.…': why") for a bad combination.

    `model` is the simulated robot's ModelParameters (of `robot`, the
    default robot unless named), `time_step_s` the
    plant's step (s). Checks what one field cannot say alone: the backlash
    needs a stiffness, a compliant drive a rotor, and the explicit forces
    (spring, damper, Coulomb slopes) must be stable at the plant's time step.
    """
    if is_ideal(a):
        return
    h = time_step_s
    reflected = a.gear_ratio**2 * a.rotor_inertia_kg_m2
    if a.backlash_rad > 0 and a.stiffness_Nm_per_rad == 0:
        raise ScenarioError(
            f"field '{_FIELD}.backlash_rad': needs stiffness_Nm_per_rad > 0 "
            "(the gear mesh's, once the play is taken up)"
        )
    if has_transmission(a) and reflected == 0:
        raise ScenarioError(
            f"field '{_FIELD}.stiffness_Nm_per_rad': a compliant drive needs "
            "rotor_inertia_kg_m2 > 0 (the motor side of the spring)"
        )
    link, robot_mass = _inertias(load_robot(robot), model.key())
    # What the explicit forces act on: the rotor with a transmission, else
    # the lightest joint (with the rotor's reflected inertia).
    inertia = reflected if has_transmission(a) else link + reflected
    if has_transmission(a):
        # The spring acts on the rotor and the lightest link in series.
        pair = reflected * link / (reflected + link)
        omega_h = math.sqrt(a.stiffness_Nm_per_rad / pair) * h
        if omega_h > _MAX_OMEGA_H:
            raise ScenarioError(
                f"field '{_FIELD}.stiffness_Nm_per_rad': {a.stiffness_Nm_per_rad:g} N·m/rad "
                f"between rotor and link ({pair:.3g} kg·m² in series) rings at ω·h = "
                f"{omega_h:.2f} with the {h:g} s step (at most {_MAX_OMEGA_H}): lower it or "
                "the time step"
            )
        damping_h = a.damping_Nms_per_rad * h / pair
        if damping_h > _MAX_DAMPING_H:
            raise ScenarioError(
                f"field '{_FIELD}.damping_Nms_per_rad': {a.damping_Nms_per_rad:g} N·m·s/rad "
                f"between rotor and link ({pair:.3g} kg·m² in series) gives c·h/J = "
                f"{damping_h:.2f} (at most {_MAX_DAMPING_H}): lower it or the time step"
            )
    slope_h = a.coulomb_Nm / a.coulomb_velocity_rad_per_s * h / inertia
    if slope_h > _MAX_DAMPING_H:
        raise ScenarioError(
            f"field '{_FIELD}.coulomb_velocity_rad_per_s': {a.coulomb_velocity_rad_per_s:g} "
            f"rad/s makes the friction's slope F_c/v_s·h/J = {slope_h:.2f} (at most "
            f"{_MAX_DAMPING_H}) against {inertia:.3g} kg·m²: raise it"
        )
    boom = a.boom
    boom_h = boom.coulomb_N / boom.coulomb_velocity_m_per_s * h / (robot_mass + boom.mass_kg)
    if boom_h > _MAX_DAMPING_H:
        raise ScenarioError(
            f"field '{_FIELD}.boom.coulomb_velocity_m_per_s': {boom.coulomb_velocity_m_per_s:g} "
            f"m/s makes the friction's slope F_c/v_s·h/m = {boom_h:.2f} (at most "
            f"{_MAX_DAMPING_H}): raise it"
        )


def check_drive_loop(kd: float, a: Actuators, model, time_step_s: float, robot=None) -> None:
    """Raises ScenarioError("field 'controller.drive_damping_Nms_per_rad': why")
    when the drives' loop (its kd, joint side, N·m·s/rad) cannot be held by
    the drive's sampled loop (one plant step of `time_step_s`) on what it
    drives, the rotor of a compliant drive or the lightest joint (kd·h/J at
    most 1; a sampled rate loop on an inertia diverges at 2)."""
    if kd == 0:
        return
    field = "field 'controller.drive_damping_Nms_per_rad'"
    reflected = a.gear_ratio**2 * a.rotor_inertia_kg_m2
    link, _ = _inertias(load_robot(robot), model.key())
    inertia = reflected if has_transmission(a) else link + reflected
    h = time_step_s
    if kd * h / inertia > _MAX_DAMPING_H:
        raise ScenarioError(
            f"{field}: {kd:g} N·m·s/rad on {inertia:.3g} kg·m² gives kd·h/J = "
            f"{kd * h / inertia:.2f} with the drive's {h:g} s step (at most "
            f"{_MAX_DAMPING_H}): lower it or plant_config.time_step"
        )


def quantized(x, lo: float, hi: float, bits: int):
    """x on the grid of an n-bit field over [lo, hi], as the CAN protocol's
    `float_to_uint` then `uint_to_float` (numbers or arrays)."""
    top = (1 << bits) - 1
    scale = (hi - lo) / top
    return lo + np.clip(np.floor((np.asarray(x) - lo) / scale + 0.5), 0, top) * scale


def _on_grid(x, unit: float, bits: int):
    """x in whole units of a signed n-bit integer field (the boom node's)."""
    top = (1 << (bits - 1)) - 1
    return unit * np.clip(np.floor(np.asarray(x) / unit + 0.5), -top - 1, top)


class Quantizer(LeafSystem):
    """Each entry of a vector on the grid of its field (others pass through).

    .. pydrake_system::

        name: Quantizer
        input_ports:
        - u (n)
        output_ports:
        - y (n: the same units)

    `fields` maps index arrays to `(lo, hi, bits)` (an unsigned field over
    [lo, hi]) or `(unit, bits)` (a signed integer count of `unit`).
    """

    def __init__(self, size: int, fields: list):
        super().__init__()
        self._fields = [(np.asarray(index), grid) for index, grid in fields]
        self._input = self.DeclareVectorInputPort("u", size)
        self.DeclareVectorOutputPort("y", size, self._calc)

    def _calc(self, context, output):
        y = np.array(self._input.Eval(context))
        for index, grid in self._fields:
            y[index] = quantized(y[index], *grid) if len(grid) == 3 else _on_grid(y[index], *grid)
        output.SetFromVector(y)


class DriveForces(LeafSystem):
    """Coulomb friction, the transmissions' torques and the drives' own loop,
    from the plant's state.

    .. pydrake_system::

        name: DriveForces
        input_ports:
        - state (the plant's q, v)
        - torque_command (4: [h_l, h_r, k_l, k_r], N·m; with a drive loop)
        - drive_velocity (4: the MIT command's v_des of the same, the rates
          measured at the latest tick, rad/s; with a drive loop)
        output_ports:
        - generalized_forces (the plant's velocities: N·m on joints, N on
          the boom's travel and height)
        - drive_torque (4: the torque each drive applies, N·m; with a
          drive loop)

    Coulomb friction -F_c·tanh(v/v_s) on `coulomb` (velocity indices); each
    transmission (link and rotor indices) passes τ = k·d + c·ḋ to the link
    and -τ to the rotor, with d the rotor-link angle beyond half the
    backlash (and no damping within it). The drive loop (`drive`: the
    velocity indices of the drives' motor joints in station order, kd and
    the torque limit) is the MIT law (`model.drives.mit_torque`, joint side,
    kp = 0) evaluated at every plant step on the motor's own rate: each
    drive applies clamp(kd·(q̇_cmd - q̇_motor) + τ_cmd, ±limit), of which
    the plant's actuation input carries τ_cmd and this system the rest.
    """

    def __init__(
        self, *, num_positions, num_velocities, coulomb, transmission, a: Actuators, drive=None
    ):
        super().__init__()
        self._nq = num_positions
        self._nv = num_velocities
        self._coulomb = [(np.asarray(i, dtype=int), force, v_s) for i, force, v_s in coulomb]
        self._pairs = [np.asarray(i, dtype=int) for i in transmission]  # q_r, q_l, v_r, v_l
        self._a = a
        self._input = self.DeclareVectorInputPort("state", num_positions + num_velocities)
        self._drive = None
        if drive is not None:
            index, kd, limit = drive
            self._drive = (np.asarray(index, dtype=int), float(kd), float(limit))
            self._torque_range = (-float(limit), float(limit))
            self._torque = self.DeclareVectorInputPort("torque_command", 4)
            self._velocity = self.DeclareVectorInputPort("drive_velocity", 4)
        self.DeclareVectorOutputPort("generalized_forces", num_velocities, self._calc)
        if drive is not None:
            self.DeclareVectorOutputPort("drive_torque", 4, self._calc_drive_torque)

    def drive_torques(self, context):
        """(applied, commanded) drive torques (4 each, N·m)."""
        index, kd, _ = self._drive
        v = self._input.Eval(context)[self._nq :]
        commanded = self._torque.Eval(context)
        command = MitCommand(
            velocity_rad_per_s=self._velocity.Eval(context), kd_Nms_per_rad=kd, torque_Nm=commanded
        )
        # kp = 0: a rate loop, in which the position does not enter.
        return mit_torque(command, 0.0, v[index], self._torque_range), commanded

    def _calc_drive_torque(self, context, output):
        output.SetFromVector(self.drive_torques(context)[0])

    def _calc(self, context, output):
        x = self._input.Eval(context)
        v = x[self._nq :]
        forces = np.zeros(self._nv)
        for index, force, v_s in self._coulomb:
            forces[index] -= force * np.tanh(v[index] / v_s)
        if self._pairs:
            q_r, q_l, v_r, v_l = self._pairs
            a, half = self._a, self._a.backlash_rad / 2
            delta, rate = x[q_r] - x[q_l], v[v_r] - v[v_l]
            play = delta - np.clip(delta, -half, half)
            engaged = np.abs(delta) > half if half > 0 else True
            torque = a.stiffness_Nm_per_rad * play + a.damping_Nms_per_rad * rate * engaged
            forces[v_l] += torque
            forces[v_r] -= torque
        if self._drive is not None:
            applied, commanded = self.drive_torques(context)
            forces[self._drive[0]] += applied - commanded
        output.SetFromVector(forces)


class MeasurementNoise(LeafSystem):
    """White noise, drawn once a period; a function of (seed, tick) only.

    .. pydrake_system::

        name: MeasurementNoise
        output_ports:
        - noise (n: the noise of the current period, in the units of the
          standard deviations)
    """

    _BLOCK = 1000  # ticks drawn at once

    def __init__(self, std: np.ndarray, *, period_s: float, seed: int):
        super().__init__()
        self._std = np.asarray(std, dtype=float)
        self._period = period_s
        self._seed = seed
        self._block = (-1, None)
        state = self.DeclareDiscreteState(len(self._std))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._draw)
        self.DeclareStateOutputPort("noise", state)

    def _draw(self, context, discrete_state):
        tick = round(context.get_time() / self._period)
        block, row = divmod(tick, self._BLOCK)
        if self._block[0] != block:
            rng = np.random.default_rng([self._seed, block])
            self._block = (block, rng.standard_normal((self._BLOCK, len(self._std))))
        discrete_state.set_value(self._block[1][row] * self._std)


@dataclasses.dataclass
class Drives:
    """What `add_drives` added to the plant, to wire after Finalize.

    `rotor_joints` are the rotors' joints by actuated joint name (empty for
    a rigid transmission). With a drive loop (`drive_damping` > 0, the
    scenario's `controller.drive_damping_Nms_per_rad`), the wiring leaves
    `torque_output` (4, N·m: the torques the drives apply) to export.
    """

    config: Actuators
    robot: Robot
    period_s: float
    rotor_joints: dict
    drive_damping: float = 0.0
    torque_limit_Nm: float = math.inf
    torque_output: object = None
    _torque_command: object = None
    _velocity_command: object = None

    def _encoder_joints(self, plant):
        """The plant joints the station measures, in station order."""
        joints = self.robot.station_joints
        return [self.rotor_joints.get(n) or plant.GetJointByName(n) for n in joints]

    def forces(self, builder, plant, hip_generalized):
        """The generalized forces to apply: `hip_generalized` plus friction
        and transmission (returns an output port)."""
        a = self.config
        if not (_has_forces(a) or self.drive_damping > 0):
            return hip_generalized
        coulomb, pairs = [], [[], [], [], []]
        joints = self.robot.actuated_joints
        rubbing = [self.rotor_joints.get(n) or plant.GetJointByName(n) for n in joints]
        if a.coulomb_Nm > 0:
            index = [j.velocity_start() for j in rubbing]
            coulomb.append((index, a.coulomb_Nm, a.coulomb_velocity_rad_per_s))
        if a.boom.coulomb_N > 0:
            index = [plant.GetJointByName(n).velocity_start() for n in self.robot.boom_joints[:2]]
            coulomb.append((index, a.boom.coulomb_N, a.boom.coulomb_velocity_m_per_s))
        for name, rotor in self.rotor_joints.items():
            link = plant.GetJointByName(name)
            starts = (rotor.position_start(), link.position_start())
            starts += (rotor.velocity_start(), link.velocity_start())
            for row, value in zip(pairs, starts):
                row.append(value)
        drive = None
        if self.drive_damping > 0:
            index = [j.velocity_start() for j in self._encoder_joints(plant)[3:]]
            drive = (index, self.drive_damping, self.torque_limit_Nm)
        system = builder.AddNamedSystem(
            "drive_forces",
            DriveForces(
                num_positions=plant.num_positions(),
                num_velocities=plant.num_velocities(),
                coulomb=coulomb,
                transmission=pairs if self.rotor_joints else [],
                a=a,
                drive=drive,
            ),
        )
        builder.Connect(plant.get_state_output_port(), system.GetInputPort("state"))
        if drive is not None:
            builder.Connect(self._torque_command, system.GetInputPort("torque_command"))
            builder.Connect(self._velocity_command, system.GetInputPort("drive_velocity"))
            self.torque_output = system.GetOutputPort("drive_torque")
        total = builder.AddNamedSystem("applied_forces", Adder(2, plant.num_velocities()))
        builder.Connect(hip_generalized, total.get_input_port(0))
        builder.Connect(system.GetOutputPort("generalized_forces"), total.get_input_port(1))
        return total.get_output_port()

    def command(self, builder, actuation_input):
        """The station's actuation input: `actuation_input` behind the
        torque command's quantization, if on (returns an input port); with a
        drive loop, the command is also kept for it."""
        if self.drive_damping > 0:
            tap = builder.AddNamedSystem("torque_command", PassThrough(4))
            builder.Connect(tap.get_output_port(), actuation_input)
            actuation_input = tap.get_input_port()
            self._torque_command = tap.get_output_port()
        if not self.config.sensing.quantize_torque:
            return actuation_input
        lo, hi = TORQUE_RANGE_NM
        system = builder.AddNamedSystem(
            "torque_quantization", Quantizer(4, [(np.arange(4), (lo, hi, FIELD_BITS))])
        )
        builder.Connect(system.get_output_port(), actuation_input)
        return system.get_input_port()

    def measurement(self, builder, plant, true_state):
        """`measured_state` (14, station order): `true_state` (the links'),
        or the encoders' through noise, quantization and delay."""
        s = self.config.sensing
        port = true_state
        if self.rotor_joints or _has_sensing(s):
            port = self._encoders(builder, plant, true_state)
        if self.drive_damping > 0:
            # The MIT command's v_des: the joint rates the controller
            # measured at its latest tick, held over the period.
            hold = builder.AddNamedSystem(
                "measured_at_tick", ZeroOrderHold(self.period_s, 14)
            )
            builder.Connect(port, hold.get_input_port())
            rates = builder.AddNamedSystem(
                "velocity_command", MatrixGain(np.eye(14)[10:14])
            )
            builder.Connect(hold.get_output_port(), rates.get_input_port())
            self._velocity_command = rates.get_output_port()
        return port

    def _encoders(self, builder, plant, true_state):
        """What the encoders read, through noise, quantization and delay."""
        s = self.config.sensing
        port = true_state
        if self.rotor_joints:
            n = len(self.robot.station_joints)
            order = np.zeros((2 * n, plant.num_multibody_states()))
            for i, joint in enumerate(self._encoder_joints(plant)):
                order[i, joint.position_start()] = 1.0
                order[n + i, plant.num_positions() + joint.velocity_start()] = 1.0
            encoders = builder.AddNamedSystem("encoder_order", MatrixGain(order))
            builder.Connect(plant.get_state_output_port(), encoders.get_input_port())
            port = encoders.get_output_port()
        if s.position_noise_rad > 0 or s.velocity_noise_rad_per_s > 0:
            std = np.zeros(14)
            std[2:7] = s.position_noise_rad
            std[9:14] = s.velocity_noise_rad_per_s
            noise = builder.AddNamedSystem(
                "measurement_noise", MeasurementNoise(std, period_s=self.period_s, seed=s.seed)
            )
            noisy = builder.AddNamedSystem("noisy_state", Adder(2, 14))
            builder.Connect(port, noisy.get_input_port(0))
            builder.Connect(noise.get_output_port(), noisy.get_input_port(1))
            port = noisy.get_output_port()
        if s.quantize_encoders:
            joints, rates = np.arange(3, 7), np.arange(10, 14)
            fields = [
                ([0], (BOOM_TRAVEL_M, 32)),
                ([1], (BOOM_HEIGHT_M, 16)),
                ([2], (BOOM_PITCH_RAD, 16)),
                (joints, (*POSITION_RANGE_RAD, POSITION_BITS)),
                (rates, (*VELOCITY_RANGE_RAD_PER_S, FIELD_BITS)),
            ]
            system = builder.AddNamedSystem("encoder_quantization", Quantizer(14, fields))
            builder.Connect(port, system.get_input_port())
            port = system.get_output_port()
        if s.delay_periods > 0:
            delay = builder.AddNamedSystem(
                "measurement_delay", DiscreteTimeDelay(self.period_s, s.delay_periods, 14)
            )
            builder.Connect(port, delay.get_input_port())
            port = delay.get_output_port()
        return port


def settle_drives(station, station_context) -> None:
    """After the links' state is set: the rotors (if any) on the links, the
    measurement delay's memory (if any) full of the present measurement."""
    plant = station.plant
    plant_context = station.GetMutableSubsystemContext(plant, station_context)
    for name in station.robot.actuated_joints:
        if plant.HasJointNamed(f"{name}_rotor"):
            rotor, link = plant.GetJointByName(f"{name}_rotor"), plant.GetJointByName(name)
            rotor.set_angle(plant_context, link.get_angle(plant_context))
            rotor.set_angular_rate(plant_context, link.get_angular_rate(plant_context))
    if station.HasSubsystemNamed("measurement_delay"):
        delay = station.GetSubsystemByName("measurement_delay")
        context = station.GetMutableSubsystemContext(delay, station_context)
        now = delay.get_input_port().Eval(context)
        periods = len(context.get_discrete_state_vector().value()) // len(now)
        context.SetDiscreteState(np.tile(now, periods))
    if station.HasSubsystemNamed("measured_at_tick"):
        hold = station.GetSubsystemByName("measured_at_tick")
        context = station.GetMutableSubsystemContext(hold, station_context)
        context.SetDiscreteState(hold.get_input_port().Eval(context))


def add_drives(plant: MultibodyPlant, instance, scenario) -> Drives | None:
    """Adds the drives' and the boom's imperfections to an unfinalized plant.

    Returns None when `scenario.plant.actuators` is ideal and the drives
    run no loop of their own (nothing added), else the Drives to wire once
    the plant is finalized.
    """
    config = scenario.plant
    a: Actuators = config.actuators
    if is_ideal(a) and drive_damping(scenario) == 0:
        return None
    time_step_s = scenario.plant_config.time_step
    robot = load_robot(scenario.robot)
    check_actuators(a, config.model, time_step_s, robot)
    check_drive_loop(drive_damping(scenario), a, config.model, time_step_s, robot)
    rotor_joints = {}
    for name, motor in zip(robot.actuated_joints, robot.actuator_names):
        link = plant.GetJointByName(name)
        actuator = plant.GetJointActuatorByName(motor)
        damped = link
        if has_transmission(a):
            limit = actuator.effort_limit()
            plant.RemoveJointActuator(actuator)
            rotor = plant.AddRigidBody(f"{name}_rotor", instance, SpatialInertia.Zero())
            damped = plant.AddJoint(
                RevoluteJoint(
                    f"{name}_rotor", link.frame_on_parent(), rotor.body_frame(), [0.0, 1.0, 0.0]
                )
            )
            actuator = plant.AddJointActuator(motor, damped, limit)
            rotor_joints[name] = damped
        actuator.set_default_rotor_inertia(a.rotor_inertia_kg_m2)
        actuator.set_default_gear_ratio(a.gear_ratio)
        damped.set_default_damping(a.viscous_Nms_per_rad)
    boom = a.boom
    if boom.mass_kg > 0:
        body = plant.AddRigidBody(
            "boom_mass",
            instance,
            SpatialInertia(boom.mass_kg, np.zeros(3), UnitInertia(0.0, 0.0, 0.0)),
        )
        boom_link = plant.GetBodyByName(robot.file.links.boom)
        plant.WeldFrames(boom_link.body_frame(), body.body_frame())
    for name in robot.boom_joints[:2]:
        plant.GetJointByName(name).set_default_damping(boom.viscous_Ns_per_m)
    return Drives(
        config=a,
        robot=robot,
        period_s=scenario.controller.period_s,
        rotor_joints=rotor_joints,
        drive_damping=drive_damping(scenario),
        torque_limit_Nm=scenario.controller.torque_limit_Nm,
    )
