"""The compound controller of Fig. 12: detector, generator and GPI in one pass.

Each control tick runs, in one compiled call over arrays, the three blocks of
the paper's Fig. 12 in their causal order:

1. the impact detector (`control.impact`) decides whether the support legs
   exchange at this sample and records z⁻ of the step that ends;
2. the trajectory generator (`control.trajectory`) applies the reset law and
   the passive trend at an exchange, then gives q_d, q̇_d, q̈_d;
3. the GPI controller (`control.gpi`) tracks them with the feedback
   linearization of the internal model.

The model quantities of the tick come from the compiled kernels at the
measured state (`kernels.mass_terms`, and `bias_terms` for the Θ̈ of the
feed-forward), each used by every block; those of the sample before are kept
in the state for the impact map and z⁻.
One Python callback per tick is what a 1 kHz loop can afford (see the style
note, item 11): the blocks are functions, not systems.
"""

import dataclasses
import logging
import math
import time

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, Multiplexer

from saurian_drake.model import kernels
from saurian_drake.model.jit import cache_dir, jit
from saurian_drake.model.pinned import (
    angular_momentum,
    foot_forces_into,
    impact_map,
    pinned_mass_gravity_into,
    role_values,
    role_values_into,
    theta_joint_acceleration_into,
    theta_rate,
)
from saurian_drake.systems.control.config import ControllerConfig
from saurian_drake.systems.control.gpi import GPI_SCRATCH_SIZE, gpi_gains, gpi_torques_into
from saurian_drake.systems.control.impact import ImpactDetectorConfig, landed
from saurian_drake.systems.control.trajectory import (
    SurfaceArrays,
    TrajectoryConfig,
    references_into,
    reset_step_length,
)

log = logging.getLogger(__name__)

# The blocks of Fig. 12 that one tick runs, in order, for the diagram's picture.
STAGES = (
    ("ImpactDetector", "guard (10)"),
    ("TrajectoryGenerator", "Sec. 5.3"),
    ("GpiController", "Sec. 3"),
)

# The outputs (one vector, split into ports by `OUTPUT_PORTS`).
PHASE = slice(0, 3)  # [stance 0 left / 1 right, t of the last exchange s, steps]
ACTUATION = slice(3, 7)  # [h_l, h_r, k_l, k_r], N·m
REFERENCES = slice(7, 19)  # q_d, q̇_d, q̈_d of [h_l, h_r, k_l, k_r]
SL_R = 19  # sl_r, m
LAST_STEP = slice(20, 25)  # the last exchange, `impact.STEP_RECORD_FIELDS`
FOOT_FORCES = slice(25, 29)  # [F_x, F_z] left, right, N (NaN unmeasured)
TRACKING_ERROR = slice(29, 33)  # q - q_d of [h_l, h_r, k_l, k_r] at the tick, rad
OUTPUTS_SIZE = 33
OUTPUT_PORTS = (
    ("gait_phase", PHASE),
    ("actuation", ACTUATION),
    ("references", REFERENCES),
    ("step_length_reference", slice(SL_R, SL_R + 1)),
    ("last_step", LAST_STEP),
    ("foot_forces", FOOT_FORCES),
    ("tracking_error", TRACKING_ERROR),
)
# The memory between ticks.
INTEGRATORS = slice(0, 20)  # GPI: 5 x 4, row-major (see gpi.gpi_command)
Q_PLUS = slice(20, 24)  # generator: joints after the exchange (role order)
V_PLUS = slice(24, 28)  # ... and their rates, from the impact map
T0 = 28  # ... time of the exchange (s); NaN before the first tick
PREVIOUS_STATE = slice(29, 43)  # the measured state one sample ago
PREVIOUS_TERMS = slice(43, 43 + kernels.TERMS_SIZE)  # the kernels' there
# ... the sign of each joint's latest command (0 before its first) and when
# it last changed (s), station order, for the reversals' shaping.
REVERSAL_SIGN = slice(PREVIOUS_TERMS.stop, PREVIOUS_TERMS.stop + 4)
REVERSAL_TIME = slice(REVERSAL_SIGN.stop, REVERSAL_SIGN.stop + 4)
MEMORY_SIZE = REVERSAL_TIME.stop

# Layout of the tick's workspace, its one vector besides the inputs and the
# state (each array argument of a compiled call costs its own allocation):
# the parameters, ...
_DETECTOR = slice(0, 4)
_GENERATOR = slice(4, 8)
_GAINS = slice(8, 14)
_PERIOD, _LIMIT, _RADIUS, _CENTER, _DECAY = 14, 15, 16, 17, 18
_ROTOR = 19  # the drives' reflected inertia G²·J in the model (kg·m²)
_HAS_FORCES, _LAGGED = 20, 21  # 1.0 or 0.0: `ContactSensing` given, and its `lagged`
_SURFACE_SHAPE = slice(22, 24)  # (n, m) of `SurfaceArrays.coefficients` (4 x n x m)
_RANGE_TERMS, _SEGMENT_COUNT = 24, 25  # columns of theta_range, rows of the terrain's
_REVERSAL_TORQUE, _REVERSAL_DWELL = 26, 27  # `shape_reversals` (0: off), N·m and s
_LINK_SCALES = slice(28, 28 + len(kernels.parameter_vector()))  # the kernels' p
_SCALES = slice(_LINK_SCALES.stop, _LINK_SCALES.stop + 6)  # `SurfaceArrays.scales`
_PARAMETERS_SIZE = _SCALES.stop


def _scratch(*sizes):
    """Consecutive slices of the given sizes after the parameters."""
    start = _PARAMETERS_SIZE
    slices = []
    for size in sizes:
        slices.append(slice(start, start + size))
        start += size
    return slices


# ... scratch that the tick's functions write into instead of allocating
# (its contents between ticks mean nothing), ...
(_TERMS, _BIAS, _CONTACT_A, _CONTACT_N, _MT, _D, _G, _JOINTS, _THETA_ROW, _REFERENCES, _JET,
 _GPI, _U) = _scratch(kernels.TERMS_SIZE, kernels.BIAS_SIZE, 28, 16, 35, 25, 5, 4, 4, 16, 24,
                      GPI_SCRATCH_SIZE, 4)  # fmt: skip
# ... and from here the surfaces' coefficients (4 x n x m), theta_range (2 x
# columns), the terrain's segments (rows x 4), and the scratch of the
# powers of Θ and sl (2 x 3 x n), see `_surfaces_and_terrain`.
_VARIABLE = _U.stop


@dataclasses.dataclass(frozen=True)
class ContactSensing:
    """How a station's `generalized_contact_forces` arise, for the feet's split.

    Each foot is a sphere of `radius_m` whose centre is `center_m` above the
    foot frame along its +z axis (both 0: a point foot). `lagged`: the forces
    are those of the plant step that produced the measured state (a discrete
    plant), so they are split at the configuration one sample before.
    """

    radius_m: float = 0.0
    center_m: float = 0.0
    lagged: bool = False


@jit
def _put(destination, start, source):
    """destination[start : start + len(source)] = source, as a loop: an
    array's slice assignment makes numba compile its shape-mismatch error
    message (string formatting), seconds of a cold start."""
    for i in range(len(source)):
        destination[start + i] = source[i]


@jit
def shape_reversals(u, stance, t, signs, times, cap_Nm, dwell_s):
    """Torque reversals through a backlashed drive, in place on u (role order).

    When a joint's command changes sign (`signs`, `times`: each joint's
    latest sign, 0 before its first, and when it changed, station order),
    its magnitude is held at most `cap_Nm` for `dwell_s`: within the play
    the rotor is free of its link, and a reversal at full torque throws it
    across the play into the other flank (an impact through the mesh's
    stiffness, felt at the stance foot as a spike of horizontal force).
    """
    for i in range(4):
        j = i ^ stance
        sign = 1.0 if u[i] > 0.0 else -1.0
        held = signs[j]
        if held != sign:
            if held != 0.0:
                times[j] = t
            signs[j] = sign
        if held != 0.0 and t - times[j] < dwell_s:
            u[i] = sign * min(abs(u[i]), cap_Nm)


# The robot's kernels, which `control_tick` calls: bound (before its first
# compilation) by the first ControlTick, see `_bind_kernels`.
_mass_terms = _bias_terms = None


def _bind_kernels() -> None:
    """The robot's kernels, bound for `control_tick`."""
    global _mass_terms, _bias_terms
    module = kernels.load_kernels()
    _mass_terms, _bias_terms = module.mass_terms, module.bias_terms


@jit
def model_terms(q, p, rotor_kg_m2):
    """The kernels' mass terms at q (link scales p), with the drives'
    reflected inertia on each actuated joint's diagonal of M, as the plant's
    `JointActuator` adds it."""
    terms = np.empty(kernels.TERMS_SIZE)
    model_terms_into(q, p, rotor_kg_m2, terms)
    return terms


@jit
def model_terms_into(q, p, rotor_kg_m2, terms):
    """`model_terms` into `terms`."""
    _mass_terms(q, p, terms)
    for i in range(3, 7):
        terms[kernels.M.start + i * (kernels.NUM_V + 1)] += rotor_kg_m2


@jit
def _surfaces_and_terrain(w):
    """Views of the workspace w past its fixed part: the surfaces'
    coefficients, scales and theta_range, the terrain's segments, and the
    scratch of the powers of Θ and sl (3 x n each)."""
    n, m = int(w[_SURFACE_SHAPE.start]), int(w[_SURFACE_SHAPE.start + 1])
    columns, rows = int(w[_RANGE_TERMS]), int(w[_SEGMENT_COUNT])
    at = _VARIABLE
    c = w[at : at + 4 * n * m].reshape(4, n, m)
    at += 4 * n * m
    theta_poly = w[at : at + 2 * columns].reshape(2, columns)
    at += 2 * columns
    segments = w[at : at + 4 * rows].reshape(rows, 4)
    at += 4 * rows
    theta_powers = w[at : at + 3 * n].reshape(3, n)
    sl_powers = w[at + 3 * n : at + 6 * n].reshape(3, n)
    return c, w[_SCALES], theta_poly, segments, theta_powers, sl_powers


def _workspace(parameters, surfaces, segments) -> np.ndarray:
    """The tick's workspace (see its layout above) from its parameters (up to
    `_LINK_SCALES` set), the library's `SurfaceArrays` and the terrain's
    segments ([x0, z0, x1, z1] rows)."""
    c, theta_poly = surfaces.coefficients, surfaces.theta_range
    if c.shape[0] != 4:
        raise ValueError(f"surfaces for 4 joints, got {c.shape[0]}")
    head = np.zeros(_VARIABLE)
    head[:_PARAMETERS_SIZE] = parameters
    head[_SURFACE_SHAPE] = c.shape[1:]
    head[_RANGE_TERMS], head[_SEGMENT_COUNT] = theta_poly.shape[1], segments.shape[0]
    head[_SCALES] = surfaces.scales
    parts = [head, c.ravel(), theta_poly.ravel(), segments.ravel(), np.zeros(6 * c.shape[1])]
    return np.concatenate(parts).astype(float)


@jit
def control_tick(t, inputs, x, w):
    """One control tick, in place on the state x (outputs, then memory).

    `inputs` is [measured state (14), generalized contact forces (7), target
    step length]; `w` the tick's workspace (parameters, surfaces, terrain and
    scratch, see `_workspace`). The kernels are evaluated here, at the
    measured state with the workspace's link scales (one call of compiled
    code a tick: a wrapper around it would cost its own link of every
    callee, about 1 s of a cold start). Outside an exchange nothing is
    allocated: the functions write into the workspace's scratch.
    """
    c, scales, theta_poly, segments, theta_powers, sl_powers = _surfaces_and_terrain(w)
    p = w[_LINK_SCALES]
    terms = w[_TERMS]
    model_terms_into(inputs, p, w[_ROTOR], terms)
    bias = w[_BIAS]
    _bias_terms(inputs, inputs[7:14], p, bias)
    has_forces = w[_HAS_FORCES] != 0.0
    y, tau_c, sl_target = inputs[:14], inputs[14:21], inputs[21]
    out, memory = x[:OUTPUTS_SIZE], x[OUTPUTS_SIZE:]
    previous_y = memory[PREVIOUS_STATE]
    previous_terms = memory[PREVIOUS_TERMS]
    stance = int(round(out[0]))
    forces = out[FOOT_FORCES]
    if has_forces:
        contact_a = w[_CONTACT_A].reshape(7, 4)
        contact_n = w[_CONTACT_N].reshape(4, 4)
        if w[_LAGGED] != 0.0:
            foot_forces_into(
                previous_terms, previous_y[:2], tau_c, w[_RADIUS], w[_CENTER], segments,
                contact_a, contact_n, forces,
            )  # fmt: skip
        else:
            foot_forces_into(terms, y[:2], tau_c, w[_RADIUS], w[_CENTER], segments, contact_a,
                             contact_n, forces)  # fmt: skip
    else:
        for i in range(4):
            forces[i] = np.nan
    integrators = memory[INTEGRATORS].reshape(5, 4)

    # 1. The impact detector.
    exchange, step = landed(w[_DETECTOR], t, out[1], stance, terms, y, forces, has_forces)
    if math.isnan(memory[T0]):
        # The first tick starts the first step from what it measures: the
        # trend from the measured joints and rates, zero tracking error, so
        # nothing kicks. (The robot starts just after an exchange.)
        q_s = role_values(y[:7], stance)
        _put(memory, Q_PLUS.start, q_s[:4])
        _put(memory, V_PLUS.start, role_values(y[7:], stance)[:4])
        memory[T0] = t
        integrators[:, :] = 0.0
    elif exchange:
        old = stance
        v_minus = previous_y[7:]
        theta_minus, _ = theta_rate(previous_terms, old, v_minus)
        eta_minus = angular_momentum(previous_terms, old, v_minus)
        record = out[LAST_STEP]
        record[0], record[1], record[2], record[3], record[4] = (
            t,
            eta_minus,
            theta_minus,
            step,
            t - out[1],
        )
        stance = 1 - old
        out[0] = stance
        out[1] = t
        out[2] += 1
        # 2a. The generator's reset: the passive trend starts at the joints
        # measured now (positions do not jump) with the rates the internal
        # model's impact map predicts from the sample before (during a
        # compliant touchdown the measured rates are not yet post-impact).
        _, v_s_plus, _ = impact_map(previous_terms, old, v_minus)
        q_s = role_values(y[:7], stance)
        theta_plus, _ = theta_rate(terms, stance, y[7:])
        _put(memory, Q_PLUS.start, q_s[:4])
        _put(memory, V_PLUS.start, v_s_plus[:4])
        memory[T0] = t
        out[SL_R] = reset_step_length(c, scales, theta_poly, theta_plus, q_s[:4])
        integrators[:, :] = 0.0

    # 2b. The generator's references.
    theta, theta_dot = theta_rate(terms, stance, y[7:])
    references = w[_REFERENCES].reshape(4, 4)
    references_into(
        c, scales, theta_poly, w[_GENERATOR], theta, theta_dot, out[SL_R], sl_target,
        t - memory[T0], memory[Q_PLUS], memory[V_PLUS], theta_powers, sl_powers,
        w[_JET].reshape(6, 4), references,
    )  # fmt: skip
    q_d, v_d, a_d, theta_gain = references[0], references[1], references[2], references[3]

    # 3. The GPI controller, with the whole feed-forward q̈_d = a_d + ∂q_d/∂Θ Θ̈.
    D, G = w[_D].reshape(5, 5), w[_G]
    pinned_mass_gravity_into(terms, stance, w[_MT].reshape(7, 5), D, G)
    joints = w[_JOINTS]
    role_values_into(y[:7], stance, joints)
    w_theta = w[_THETA_ROW]
    r_theta = theta_joint_acceleration_into(terms, bias, stance, y[7:], D, G, w_theta)
    u = w[_U]
    theta_ddot = gpi_torques_into(
        w[_GAINS], w[_PERIOD], w[_LIMIT], integrators, joints, q_d, a_d, theta_gain, w_theta,
        r_theta, D, G, w[_GPI], u,
    )  # fmt: skip

    # The reversals' shaping, after the GPI: its reconstructor integrates the
    # unshaped command, and sees the shaping as a disturbance it rejects.
    if w[_REVERSAL_TORQUE] > 0.0:
        shape_reversals(u, stance, t, memory[REVERSAL_SIGN], memory[REVERSAL_TIME],
                        w[_REVERSAL_TORQUE], w[_REVERSAL_DWELL])  # fmt: skip
    # Role order -> station order ([h_l, h_r, k_l, k_r]).
    for i in range(4):
        j = i ^ stance  # the right leg in support swaps the legs' pairs
        out[ACTUATION.start + j] = u[i]
        out[REFERENCES.start + j] = q_d[i]
        out[REFERENCES.start + 4 + j] = v_d[i]
        out[REFERENCES.start + 8 + j] = a_d[i] + theta_gain[i] * theta_ddot
        out[TRACKING_ERROR.start + j] = joints[i] - q_d[i]
    # The step-length transition (56), exact over the period.
    if t > memory[T0]:
        out[SL_R] = sl_target + (out[SL_R] - sl_target) * w[_DECAY]
    _put(memory, PREVIOUS_STATE.start, y)
    _put(memory, PREVIOUS_TERMS.start, terms)


class ControlTick(LeafSystem):
    """The compound controller's sampled computation (inside CompoundController).

    .. pydrake_system::

        name: ControlTick
        input_ports:
        - inputs (22: measured state 14, generalized contact forces 7 N and
          N·m, target step length 1 m)
        output_ports:
        - state (the outputs, `OUTPUTS_SIZE`, then the memory, `MEMORY_SIZE`)

    One input and one state vector, so that a tick costs one port evaluation
    and one call of compiled code (`control_tick`, the kernels included),
    with one more array, the workspace of its parameters and scratch: the
    scratch is shared by every context of the system, which is safe as the
    compiled call holds the interpreter lock and reads only what it wrote.
    """

    def __init__(self, library, *, controller, detector, trajectory, contact_sensing,
                 terrain_segments, initial_state, initial_step_length_m):  # fmt: skip
        super().__init__()
        _bind_kernels()
        self._p = kernels.parameter_vector(controller.internal_model)
        self._surfaces = SurfaceArrays.from_surfaces(library.surfaces)
        self._segments = np.ascontiguousarray(terrain_segments, dtype=float)
        self._has_forces = contact_sensing is not None
        sensing = contact_sensing or ContactSensing()
        self._lagged = bool(sensing.lagged)
        parameters = np.zeros(_PARAMETERS_SIZE)
        parameters[_DETECTOR] = detector.as_array()
        parameters[_GENERATOR] = trajectory.as_array()
        parameters[_GAINS] = gpi_gains(controller.roots)
        parameters[_PERIOD] = controller.period_s
        parameters[_LIMIT] = controller.torque_limit_Nm
        parameters[_RADIUS] = sensing.radius_m
        parameters[_CENTER] = sensing.center_m
        parameters[_DECAY] = np.exp(-controller.period_s / trajectory.tau_sl_s)
        parameters[_ROTOR] = controller.reflected_inertia_kg_m2
        parameters[_REVERSAL_TORQUE] = controller.reversal_torque_Nm
        parameters[_REVERSAL_DWELL] = controller.reversal_dwell_s
        parameters[_HAS_FORCES] = float(self._has_forces)
        parameters[_LAGGED] = float(self._lagged)
        parameters[_LINK_SCALES] = self._p
        self._workspace = _workspace(parameters, self._surfaces, self._segments)
        y0 = np.zeros(14) if initial_state is None else np.asarray(initial_state, float)
        start = time.perf_counter()
        state = self.start_state(y0, initial_step_length_m)  # compiles, or loads, the tick
        if time.perf_counter() - start > 1.0:  # compiled, not loaded from the cache
            log.info(
                "compiled the control tick in %.1f s (cached for later runs in %s)",
                time.perf_counter() - start,
                cache_dir() / "numba",
            )
        self._succeeded = EventStatus.Succeeded()
        self._state = self.DeclareDiscreteState(state)
        self._inputs = self.DeclareVectorInputPort("inputs", 22)
        self.DeclareStateOutputPort("state", self._state)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=controller.period_s, offset_sec=0.0, update=self._update
        )

    def start_state(self, y, step_length_m: float, *, step_ends: bool = False) -> np.ndarray:
        """The tick's state (outputs, then memory) for a start at y (14, station
        order), the left leg in support.

        By default the robot is just after an exchange: the first tick starts
        the step from what it measures (the passive trend from the measured
        joints and rates), at sl_r = `step_length_m`. With `step_ends` it is
        instead at the end of a step at sl_r = `step_length_m`, blend over and
        integrators zero, so that the detector makes the next exchange (the
        closed-loop Poincaré map starts there, `saurian_drake.experiments.stability`).
        The outputs are those of a tick at y with no contact force measured,
        held until the first tick: torques that hold the robot as it starts,
        the references at its posture.
        """
        y = np.asarray(y, float)
        terms = model_terms(y[:7], self._p, self._workspace[_ROTOR])
        state = np.zeros(OUTPUTS_SIZE + MEMORY_SIZE)
        outputs, memory = state[:OUTPUTS_SIZE], state[OUTPUTS_SIZE:]
        outputs[SL_R] = step_length_m
        memory[PREVIOUS_STATE] = y
        memory[PREVIOUS_TERMS] = terms
        if step_ends:  # the last exchange long ago (s)
            memory[T0] = outputs[1] = -1.0
        else:  # none yet: the first tick starts the step
            memory[T0] = np.nan
        warm = state.copy()
        control_tick(0.0, np.concatenate([y, np.zeros(7), [step_length_m]]), warm, self._workspace)
        outputs[ACTUATION] = warm[ACTUATION]
        outputs[REFERENCES] = warm[REFERENCES]
        outputs[FOOT_FORCES] = np.nan  # nothing measured yet
        return state

    def _update(self, context, discrete_state):
        # Every Python call here costs about 0.3-1 µs: this is all of them.
        control_tick(
            context.get_time(),
            self._inputs.Eval(context),
            discrete_state.get_mutable_value(0),
            self._workspace,
        )
        return self._succeeded


class CompoundController(Diagram):
    """The GPI controller with the adaptive trajectory generator (Fig. 12).

    .. pydrake_system::

        name: CompoundController
        input_ports:
        - measured_state (14: station order; the joints' and torso's
          positions feed the GPI, their rates Θ̇ and the impact map)
        - generalized_contact_forces (7: station order, N and N·m; only with
          `contact_sensing`: without it the exchange is detected by
          kinematics)
        - step_length (1: target sl_d, m)
        output_ports:
        - actuation (4: [h_l, h_r, k_l, k_r], N·m, held between ticks)
        - gait_phase (3: [stance 0 left / 1 right, t of the last exchange s,
          step count])
        - references (12: q_d, q̇_d, q̈_d of [h_l, h_r, k_l, k_r]; rad,
          rad/s, rad/s²)
        - step_length_reference (1: sl_r, m)
        - last_step (5: [t of the exchange s, η₁⁻ kg·m²/s, Θ⁻ rad, step
          length m, step duration s] of the latest exchange)
        - foot_forces (4: [F_x, F_z] on the left foot, then the right, N, as
          the tick split them; NaN without forces)
        - tracking_error (4: q - q_d of [h_l, h_r, k_l, k_r] as the tick
          measured and computed them, rad)
        - outputs (33: all of the above in one vector, for logging)

    Every output holds the values of the last tick (sampled at `period_s`).
    `library` gives the gait surfaces; `controller` is a scenario's
    `ControllerConfig` (roots, period, torque limit, internal model);
    `contact_sensing` says how to split the station's generalized contact
    forces into the feet's (None: no force is measured, as on the robot) and
    `terrain_segments` ([x0, z0, x1, z1] rows, m) where the ground is.
    `initial_state` (station order, 14) is where the robot starts, just
    after an exchange with the left leg in support.
    """

    def __init__(
        self,
        library,
        *,
        controller=None,
        detector: ImpactDetectorConfig | None = None,
        trajectory: TrajectoryConfig | None = None,
        contact_sensing: ContactSensing | None = None,
        terrain_segments=None,
        initial_state=None,
        initial_step_length_m: float | None = None,
    ):
        super().__init__()
        builder = DiagramBuilder()
        tick = builder.AddNamedSystem(
            "detector_generator_gpi",
            ControlTick(
                library,
                controller=controller or ControllerConfig(),
                detector=detector or ImpactDetectorConfig(),
                trajectory=trajectory or TrajectoryConfig(),
                contact_sensing=contact_sensing,
                terrain_segments=(
                    np.array([[-1e3, 0.0, 1e3, 0.0]])
                    if terrain_segments is None
                    else terrain_segments
                ),
                initial_state=initial_state,
                initial_step_length_m=(
                    initial_step_length_m or float(np.mean(library.surfaces.step_length_range_m))
                ),
            ),
        )
        inputs = builder.AddNamedSystem("inputs", Multiplexer([14, 7, 1]))
        builder.Connect(inputs.get_output_port(), tick.get_input_port())
        builder.ExportInput(inputs.get_input_port(0), "measured_state")
        if contact_sensing is not None:
            builder.ExportInput(inputs.get_input_port(1), "generalized_contact_forces")
        else:
            none = builder.AddNamedSystem("no_forces", ConstantVectorSource(np.zeros(7)))
            builder.Connect(none.get_output_port(), inputs.get_input_port(1))
        builder.ExportInput(inputs.get_input_port(2), "step_length")
        state = builder.AddNamedSystem("state", Demultiplexer([OUTPUTS_SIZE, MEMORY_SIZE]))
        builder.Connect(tick.get_output_port(), state.get_input_port())
        sizes = [s.stop - s.start for _, s in OUTPUT_PORTS]
        split = builder.AddNamedSystem("outputs", Demultiplexer(sizes))
        builder.Connect(state.get_output_port(0), split.get_input_port())
        for i, (name, _) in enumerate(OUTPUT_PORTS):
            builder.ExportOutput(split.get_output_port(i), name)
        builder.ExportOutput(state.get_output_port(0), "outputs")
        builder.BuildInto(self)
