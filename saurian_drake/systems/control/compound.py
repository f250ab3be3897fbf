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

The tick's data are named records, numpy structured dtypes built from the
configs by name (`jit.record_dtype`, `jit.fill_record`): `WORKSPACE` holds
the `PARAMETERS` (the detector's, generator's and contact sensing's configs
as nested records of their own fields; the controller's fields under their
names; flags as bools) and the `SCRATCH`; `STATE`, the outputs then the
memory, is Drake's one discrete-state vector, which compiled code views as
that record (`x.view(STATE)[0]`), and whose output ports are its fields.
Arrays whose shapes vary (the surfaces', the terrain's) are arguments of
their own: in a dtype their shapes would make a new type, and a new
compilation, per library and terrain. Why a dtype, measured on the 2-core
machine of the bench (a call of an empty compiled function with the tick's
t, inputs and state and then): one float vector, 0.16 µs; a record array
and four arrays, 0.34 µs; a numba `structref` holding them, 0.49 µs (its
proxy has no fast path in numba's argument typing); a `jitclass`, 0.46 µs,
and a function that takes one never loads from numba's cache. The tick itself is about 5 µs of
a 27 µs plant step.

The robot's kernels are compiled into the tick (`tick_function`, one per
kernels' module, `kernels.load_kernels(urdf)`): a closure over the module's
`mass_terms` and `bias_terms`, which numba freezes at compilation, cached on
disk under the kernels' key (`jit.jit_keyed`); the rest of the tick
(`_tick`) is shared by every robot. A compiled function passed as an
argument instead costs 3.8 µs a call to type, and never loads from numba's
cache (it pickles with a random id per process).
"""

import functools
import logging
import math
import time

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, Multiplexer

from saurian_drake.model import kernels
from saurian_drake.model.jit import cache_dir, fill_record, jit, jit_keyed, record_dtype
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
from saurian_drake.systems.contact import ContactSensing
from saurian_drake.systems.control.config import ControllerConfig
from saurian_drake.systems.control.gpi import (
    COMPENSATOR_ROWS,
    GPI_SCRATCH_SIZE,
    HELD,
    gpi_design,
    gpi_torques_into,
)
from saurian_drake.systems.control.impact import DETECTOR_RECORD, ImpactDetectorConfig, landed
from saurian_drake.systems.control.trajectory import (
    GENERATOR_RECORD,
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

# The tick's state, Drake's one discrete-state vector, as a record of float64
# fields: the outputs (exported as ports of the same names, in this order),
# then the memory between ticks. Compiled code views the vector as this
# record (`x.view(STATE)[0]`); Python code may too.
OUTPUTS = np.dtype([
    ("gait_phase", "f8", 3),  # [stance 0 left / 1 right, t of the last exchange s, steps]
    ("actuation", "f8", 4),  # [h_l, h_r, k_l, k_r], N·m
    ("references", "f8", 12),  # q_d, q̇_d, q̈_d of [h_l, h_r, k_l, k_r]
    ("step_length_reference", "f8"),  # sl_r, m
    ("last_step", "f8", 5),  # the last exchange, `impact.STEP_RECORD_FIELDS`
    ("foot_forces", "f8", 4),  # [F_x, F_z] left, right, N (NaN unmeasured)
    ("tracking_error", "f8", 4),  # q - q_d of [h_l, h_r, k_l, k_r] at the tick, rad
])  # fmt: skip
MEMORY = np.dtype([
    ("compensator", "f8", (COMPENSATOR_ROWS, 4)),  # GPI: see gpi.gpi_command
    ("q_plus", "f8", 4),  # generator: joints after the exchange (role order)
    ("v_plus", "f8", 4),  # ... and their rates, from the impact map
    ("t0", "f8"),  # ... time of the exchange (s); NaN before the first tick
    ("previous_state", "f8", 14),  # the measured state one sample ago
    ("previous_terms", "f8", kernels.TERMS_SIZE),  # the kernels' there
    # The sign of each joint's latest command (0 before its first) and when
    # it last changed (s), station order, for the reversals' shaping.
    ("reversal_sign", "f8", 4),
    ("reversal_time", "f8", 4),
])  # fmt: skip
STATE = np.dtype([("outputs", OUTPUTS), ("memory", MEMORY)])


def _slices(record: np.dtype) -> dict:
    """Each field of a float64 record as the slice of the vector it views
    (an index for a scalar field)."""
    slices = {}
    for name in record.names:
        field, offset = record.fields[name][:2]
        start, size = offset // 8, field.itemsize // 8
        slices[name] = start if field.shape == () else slice(start, start + size)
    return slices


# The outputs' parts as slices of the `outputs` vector, for its readers.
_OUT = _slices(OUTPUTS)
PHASE, ACTUATION, REFERENCES = _OUT["gait_phase"], _OUT["actuation"], _OUT["references"]
SL_R, LAST_STEP = _OUT["step_length_reference"], _OUT["last_step"]
FOOT_FORCES, TRACKING_ERROR = _OUT["foot_forces"], _OUT["tracking_error"]
OUTPUTS_SIZE = OUTPUTS.itemsize // 8
MEMORY_SIZE = MEMORY.itemsize // 8
OUTPUT_PORTS = tuple(
    (name, part if isinstance(part, slice) else slice(part, part + 1))
    for name, part in _OUT.items()
)

# The tick's parameters, a record built by name from the configs, ...
PARAMETERS = np.dtype([
    ("detector", DETECTOR_RECORD),  # ImpactDetectorConfig
    ("generator", GENERATOR_RECORD),  # TrajectoryConfig
    ("contact", record_dtype(ContactSensing)),  # how the feet's forces are split
    # GPI: `gpi.gpi_design` of the controller's roots, period and loop delay.
    ("gains", "f8", COMPENSATOR_ROWS + 1),
    ("reconstructor", "f8", HELD + 1),
    ("held", "i8"),
    # ... and these of ControllerConfig, by the same names:
    ("period_s", "f8"),
    ("torque_limit_Nm", "f8"),
    ("reflected_inertia_kg_m2", "f8"),  # the drives' G²·J in the model
    ("reversal_torque_Nm", "f8"),  # `shape_reversals` (0: off)
    ("reversal_dwell_s", "f8"),
    ("link_scales", "f8", len(kernels.parameter_vector())),  # the kernels' p
    ("step_length_decay", "f8"),  # exp(-period / tau_sl), the transition (56)
    ("surface_scales", "f8", 6),  # `SurfaceArrays.scales`
    ("has_forces", "?"),  # `ContactSensing` given
], align=True)  # fmt: skip
# ... and the scratch that the tick's functions write into instead of
# allocating (its contents between ticks mean nothing).
SCRATCH = np.dtype([
    ("terms", "f8", kernels.TERMS_SIZE),
    ("bias", "f8", kernels.BIAS_SIZE),
    ("contact_a", "f8", (7, 4)),
    ("contact_n", "f8", (4, 4)),
    ("mt", "f8", (7, 5)),
    ("D", "f8", (5, 5)),
    ("G", "f8", 5),
    ("joints", "f8", 4),
    ("theta_row", "f8", 4),
    ("references", "f8", (4, 4)),
    ("jet", "f8", (6, 4)),
    ("gpi", "f8", GPI_SCRATCH_SIZE),
    ("u", "f8", 4),
], align=True)  # fmt: skip
# The tick's workspace: one record (an array of one), besides the inputs, the
# state and the arrays whose shapes vary (the surfaces', the terrain's).
WORKSPACE = np.dtype([("parameters", PARAMETERS), ("scratch", SCRATCH)], align=True)


@jit
def _copy(destination, source):
    """destination[: len(source)] = source, as a loop: an array's slice
    assignment makes numba compile its shape-mismatch error message (string
    formatting), seconds of a cold start."""
    for i in range(len(source)):
        destination[i] = source[i]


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


def model_terms(q, p, rotor_kg_m2, model_kernels=None) -> np.ndarray:
    """The kernels' mass terms at q (link scales p), with the drives'
    reflected inertia on each actuated joint's diagonal of M, as the plant's
    `JointActuator` adds it. `model_kernels`: the robot's
    (`kernels.load_kernels`), by default the nominal URDF's."""
    terms = np.empty(kernels.TERMS_SIZE)
    (model_kernels or kernels.load_kernels()).mass_terms(q, p, terms)
    _add_reflected_inertia(terms, rotor_kg_m2)
    return terms


@jit
def _add_reflected_inertia(terms, rotor_kg_m2):
    for i in range(3, 7):
        terms[kernels.M.start + i * (kernels.NUM_V + 1)] += rotor_kg_m2


@functools.lru_cache(maxsize=None)
def tick_function(model_kernels):
    """`control_tick(t, inputs, x, workspace, coefficients, theta_range,
    segments, powers)` compiled over one robot's kernels (a module of
    `kernels.load_kernels`), cached by their key.

    It evaluates the kernels at the measured state, with the workspace's link
    scales, into the workspace's scratch, then runs `_tick`. numba freezes
    the kernels into the compiled code, so each robot has its own tick.
    """
    mass_terms, bias_terms = model_kernels.mass_terms, model_kernels.bias_terms

    def control_tick(t, inputs, x, workspace, coefficients, theta_range, segments, powers):
        w = workspace[0]
        p, terms, bias = w.parameters.link_scales, w.scratch.terms, w.scratch.bias
        mass_terms(inputs, p, terms)
        _add_reflected_inertia(terms, w.parameters.reflected_inertia_kg_m2)
        bias_terms(inputs, inputs[7:14], p, bias)
        _tick(t, inputs, x, workspace, coefficients, theta_range, segments, powers)

    return jit_keyed(control_tick, model_kernels.KEY)


@jit
def _tick(t, inputs, x, workspace, c, theta_poly, segments, powers):
    """One control tick, in place on the state x (a `STATE` vector), the
    kernels' terms at the measured state already in the workspace's scratch.

    `inputs` is [measured state (14), generalized contact forces (7), target
    step length]; `workspace` the tick's parameters and scratch (a `WORKSPACE`
    array of one); c (4 x n x m) and theta_poly (2 x columns) the surfaces'
    (`SurfaceArrays`), segments the terrain's ([x0, z0, x1, z1] rows) and
    powers (2 x 3 x n) the scratch of the powers of Θ and sl. Outside an
    exchange nothing is allocated: the functions write into the scratch.
    """
    w = workspace[0]
    prm, scratch = w.parameters, w.scratch
    state = x.view(STATE)[0]
    out, memory = state.outputs, state.memory
    scales = prm.surface_scales
    theta_powers, sl_powers = powers[0], powers[1]
    terms, bias = scratch.terms, scratch.bias
    has_forces = prm.has_forces
    y, tau_c, sl_target = inputs[:14], inputs[14:21], inputs[21]
    previous_y = memory.previous_state
    previous_terms = memory.previous_terms
    phase = out.gait_phase
    stance = int(round(phase[0]))
    forces = out.foot_forces
    if has_forces:
        contact = prm.contact
        if contact.lagged:
            foot_forces_into(
                previous_terms, previous_y[:2], tau_c, contact.radius_m, contact.center_m,
                segments, scratch.contact_a, scratch.contact_n, forces,
            )  # fmt: skip
        else:
            foot_forces_into(terms, y[:2], tau_c, contact.radius_m, contact.center_m, segments,
                             scratch.contact_a, scratch.contact_n, forces)  # fmt: skip
    else:
        for i in range(4):
            forces[i] = np.nan
    compensator = memory.compensator

    # 1. The impact detector.
    exchange, step = landed(prm.detector, t, phase[1], stance, terms, y, forces, has_forces)
    if math.isnan(memory.t0):
        # The first tick starts the first step from what it measures: the
        # trend from the measured joints and rates, zero tracking error, so
        # nothing kicks. (The robot starts just after an exchange.)
        q_s = role_values(y[:7], stance)
        _copy(memory.q_plus, q_s[:4])
        _copy(memory.v_plus, role_values(y[7:], stance)[:4])
        memory.t0 = t
        compensator[:, :] = 0.0
    elif exchange:
        old = stance
        v_minus = previous_y[7:]
        theta_minus, _ = theta_rate(previous_terms, old, v_minus)
        eta_minus = angular_momentum(previous_terms, old, v_minus)
        record = out.last_step
        record[0], record[1], record[2], record[3], record[4] = (
            t,
            eta_minus,
            theta_minus,
            step,
            t - phase[1],
        )
        stance = 1 - old
        phase[0] = stance
        phase[1] = t
        phase[2] += 1
        # 2a. The generator's reset: the passive trend starts at the joints
        # measured now (positions do not jump) with the rates the internal
        # model's impact map predicts from the sample before (during a
        # compliant touchdown the measured rates are not yet post-impact).
        _, v_s_plus, _ = impact_map(previous_terms, old, v_minus)
        q_s = role_values(y[:7], stance)
        theta_plus, _ = theta_rate(terms, stance, y[7:])
        _copy(memory.q_plus, q_s[:4])
        _copy(memory.v_plus, v_s_plus[:4])
        memory.t0 = t
        out.step_length_reference = reset_step_length(c, scales, theta_poly, theta_plus, q_s[:4])
        compensator[:, :] = 0.0

    # 2b. The generator's references.
    theta, theta_dot = theta_rate(terms, stance, y[7:])
    references = scratch.references
    references_into(
        c, scales, theta_poly, prm.generator, theta, theta_dot, out.step_length_reference,
        sl_target, t - memory.t0, memory.q_plus, memory.v_plus, theta_powers, sl_powers,
        scratch.jet, references,
    )  # fmt: skip
    q_d, v_d, a_d, theta_gain = references[0], references[1], references[2], references[3]

    # 3. The GPI controller, with the whole feed-forward q̈_d = a_d + ∂q_d/∂Θ Θ̈.
    D, G = scratch.D, scratch.G
    pinned_mass_gravity_into(terms, stance, scratch.mt, D, G)
    joints = scratch.joints
    role_values_into(y[:7], stance, joints)
    w_theta = scratch.theta_row
    r_theta = theta_joint_acceleration_into(terms, bias, stance, y[7:], D, G, w_theta)
    u = scratch.u
    theta_ddot = gpi_torques_into(
        prm.gains, prm.reconstructor, prm.held, prm.period_s, prm.torque_limit_Nm, compensator,
        joints, q_d, a_d, theta_gain, w_theta, r_theta, D, G, scratch.gpi, u,
    )  # fmt: skip

    # The reversals' shaping, after the GPI: its reconstructor integrates the
    # unshaped command, and sees the shaping as a disturbance it rejects.
    if prm.reversal_torque_Nm > 0.0:
        shape_reversals(u, stance, t, memory.reversal_sign, memory.reversal_time,
                        prm.reversal_torque_Nm, prm.reversal_dwell_s)  # fmt: skip
    # Role order -> station order ([h_l, h_r, k_l, k_r]).
    actuation, station_references, error = out.actuation, out.references, out.tracking_error
    for i in range(4):
        j = i ^ stance  # the right leg in support swaps the legs' pairs
        actuation[j] = u[i]
        station_references[j] = q_d[i]
        station_references[4 + j] = v_d[i]
        station_references[8 + j] = a_d[i] + theta_gain[i] * theta_ddot
        error[j] = joints[i] - q_d[i]
    # The step-length transition (56), exact over the period.
    if t > memory.t0:
        out.step_length_reference = (
            sl_target + (out.step_length_reference - sl_target) * prm.step_length_decay
        )
    _copy(memory.previous_state, y)
    _copy(memory.previous_terms, terms)


class ControlTick(LeafSystem):
    """The compound controller's sampled computation (inside CompoundController).

    .. pydrake_system::

        name: ControlTick
        input_ports:
        - inputs (22: measured state 14, generalized contact forces 7 N and
          N·m, target step length 1 m)
        output_ports:
        - state (a `STATE` vector: the outputs, `OUTPUTS_SIZE`, then the
          memory, `MEMORY_SIZE`)

    One input and one state vector, so that a tick costs one port evaluation
    and one call of compiled code (`tick_function(model_kernels)`, the
    kernels included), with its workspace (a `WORKSPACE` record of its
    parameters and scratch) and the surfaces' and terrain's arrays: the
    scratch is shared by every context of the system, which is safe as the
    compiled call holds the interpreter lock and reads only what it wrote.
    `model_kernels` is the robot's compiled model (`kernels.load_kernels`
    of its URDF; by default the nominal robot's).
    """

    def __init__(self, library, *, controller, detector, trajectory, contact_sensing,
                 terrain_segments, initial_state, initial_step_length_m,
                 model_kernels=None, loop_delay_s=None):  # fmt: skip
        super().__init__()
        self._kernels = model_kernels or kernels.load_kernels()
        self._tick = tick_function(self._kernels)
        self._p = kernels.parameter_vector(controller.internal_model)
        surfaces = SurfaceArrays.from_surfaces(library.surfaces)
        if surfaces.coefficients.shape[0] != 4:
            raise ValueError(f"surfaces for 4 joints, got {surfaces.coefficients.shape[0]}")
        self._workspace = np.zeros(1, WORKSPACE)
        parameters = self._workspace[0]["parameters"]
        fill_record(parameters["detector"], detector)
        fill_record(parameters["generator"], trajectory)
        fill_record(parameters["contact"], contact_sensing or ContactSensing())
        parameters["has_forces"] = contact_sensing is not None
        for name in ("period_s", "torque_limit_Nm", "reflected_inertia_kg_m2",
                     "reversal_torque_Nm", "reversal_dwell_s"):  # fmt: skip
            parameters[name] = getattr(controller, name)
        delay = controller.loop_delay_s
        if delay is None:
            delay = controller.period_s if loop_delay_s is None else loop_delay_s
        self.design = gpi_design(controller.roots, controller.period_s, delay, controller.design)
        parameters["gains"], parameters["reconstructor"], parameters["held"] = self.design
        parameters["link_scales"] = self._p
        parameters["step_length_decay"] = np.exp(-controller.period_s / trajectory.tau_sl_s)
        parameters["surface_scales"] = surfaces.scales
        # The arrays of `control_tick` after the state, whose shapes vary.
        self._arguments = (
            self._workspace,
            surfaces.coefficients,
            surfaces.theta_range,
            np.ascontiguousarray(terrain_segments, dtype=float),
            np.zeros((2, 3, surfaces.coefficients.shape[1])),
        )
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
        """The tick's state (a `STATE` vector) for a start at y (14, station
        order), the left leg in support.

        By default the robot is just after an exchange: the first tick starts
        the step from what it measures (the passive trend from the measured
        joints and rates), at sl_r = `step_length_m`. With `step_ends` it is
        instead at the end of a step at sl_r = `step_length_m`, blend over and
        compensator zero, so that the detector makes the next exchange (the
        closed-loop Poincaré map starts there, `saurian_drake.experiments.stability`).
        The outputs are those of a tick at y with no contact force measured,
        held until the first tick: torques that hold the robot as it starts,
        the references at its posture.
        """
        y = np.asarray(y, float)
        rotor = self._workspace[0]["parameters"]["reflected_inertia_kg_m2"]
        terms = model_terms(y[:7], self._p, rotor, self._kernels)
        state = np.zeros(STATE.itemsize // 8)
        named = state.view(STATE)[0]
        outputs, memory = named["outputs"], named["memory"]
        outputs["step_length_reference"] = step_length_m
        memory["previous_state"] = y
        memory["previous_terms"] = terms
        if step_ends:  # the last exchange long ago (s)
            memory["t0"] = outputs["gait_phase"][1] = -1.0
        else:  # none yet: the first tick starts the step
            memory["t0"] = np.nan
        warm = state.copy()
        inputs = np.concatenate([y, np.zeros(7), [step_length_m]])
        self._tick(0.0, inputs, warm, *self._arguments)
        ticked = warm.view(STATE)[0]["outputs"]
        outputs["actuation"] = ticked["actuation"]
        outputs["references"] = ticked["references"]
        outputs["foot_forces"] = np.nan  # nothing measured yet
        return state

    def _update(self, context, discrete_state):
        # Every Python call here costs about 0.3-1 µs: this is all of them.
        self._tick(
            context.get_time(),
            self._inputs.Eval(context),
            discrete_state.get_mutable_value(0),
            *self._arguments,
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
    after an exchange with the left leg in support. `model_kernels` is the
    compiled model of the robot the controller's internal model is
    (`kernels.load_kernels(urdf)`; by default the nominal URDF's), whose
    link scales are `controller.internal_model`. `loop_delay_s` is how long
    after its measurement a command starts to act (s; the station's
    `loop_delay_s`), for which the sampled GPI is designed unless
    `controller.loop_delay_s` sets it; None: one period, as on a discrete
    plant stepped at the control period.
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
        model_kernels=None,
        loop_delay_s: float | None = None,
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
                model_kernels=model_kernels,
                loop_delay_s=loop_delay_s,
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
