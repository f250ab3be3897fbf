"""The closed-loop Poincaré map of Sec. 4 (eqs. 36-38), for `saurian stability`.

The map acts on z⁻ = [η₁, Θ]⁻: η₁ the angular momentum about the stance foot
(kg·m²/s, A.10) and Θ the angle from the ground to the stance foot-hip line
(rad, A.11), just before the swing foot reaches the ground (the guard of
eq. 10). P(z⁻) runs one step of the whole closed loop, the station (rigid
model or contact plant) with the compound controller of Fig. 12 (detector,
generator with its reset law (55), transition (56) and blend (63-65), GPI),
from the closed-loop state at the guard that z⁻ defines, to the next guard:

- the robot, left leg in support: on the generator's surfaces, q_b =
  q_d_aux(Θ, sl) at the step length sl whose swing foot reaches the ground at
  this Θ (so a Θ⁻ off the nominal is the end of a longer or shorter step),
  the torso from Θ, the rates along the surfaces with Θ̇ from η₁;
- the controller at the end of that step: sl_r = sl, blend over, integrators
  zero (it tracks exactly); its detector makes the exchange at the first tick
  that sees the landing, the reset law and the passive trend follow;
- the clock: the state is taken half a control period before the guard
  (moved back along its velocity), so that the touchdown falls between two
  ticks, and two plant steps, alike for every evaluation.

P(z⁻) is z at the next guard: on the rigid model the state the walker
records just before its impact (a witness function); on the contact plant
the first touch of the swing foot's sphere on the ground, interpolated
(cubic Hermite) between the plant's samples; there the stance foot starts
at its static compression m g / k, the swing foot's sphere touching.

The fixed point z⁻* comes from Newton's method, the Jacobian Φ from central
differences with two step sizes. Each eigenvalue's uncertainty is the sum of
two spreads: the step-size spread (the two step sizes' disagreement) and the
tick-phase spread, the largest distance from it of the same eigenvalue of Φ
computed at z⁻* with the start taken at each of `PHASE_SAMPLES` leads spread
over one control period (the tick grid's phase against the touchdown, which
the map's own leads fix; a phase whose map jumps within the steps, its two
step sizes disagreeing by more than `PHASE_STEP_TOLERANCE`, is left out and
counted). An eigenvalue not larger than its uncertainty is below the
method's resolution and is reported as "< bound" (`resolved`).

What compares with the paper: its |λ(Φ)| = 0.7753, 0.2754 are of its closed
loop in the same coordinates (eq. 36), with its gaits, surfaces and a lift it
does not state. Φ of a 2-D section of a higher-dimensional closed loop
depends on how z⁻ is lifted to a whole state; with this lift the second
eigenvalue measures how much of a Θ⁻ off the nominal survives one step of
the reset law and the transition, not a property of the paper's robot. So
|λ| < 1 and the dominant eigenvalue's size compare; the second does not. The
restricted map of the hybrid zero dynamics (exact constraints, the gait
library's analysis) has eigenvalues δ² and 0.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import EventStatus
from scipy.optimize import brentq
from tqdm import tqdm

from saurian_drake.errors import SaurianError
from saurian_drake.experiments.analysis import PAPER
from saurian_drake.experiments.walk import build_walking_diagram
from saurian_drake.gaits.library import load_library
from saurian_drake.gaits.zero_dynamics import HybridZeroDynamics
from saurian_drake.model import kernels
from saurian_drake.model.dynamics import pinned_model
from saurian_drake.model.kernels import FOOT_AXIS, FOOT_P, M
from saurian_drake.model.pinned import feet, station_values, theta_rate
from saurian_drake.model.robot import GRAVITY, load_robot
from saurian_drake.systems.actuators import adds_state
from saurian_drake.systems.scenario import Flat, Rigid, Scenario, Simulated
from saurian_drake.systems.station import set_station_state
from saurian_drake.systems.terrain import make_profile

log = logging.getLogger(__name__)

# Central-difference steps [η₁ (kg·m²/s), Θ (rad)]: the coarse one and the
# fine one, whose Jacobians must agree. On the contact plant a touchdown that
# moves across a sample makes the map wiggle by about ±2 % in slope over
# 1e-3 kg·m²/s; these steps span several such periods.
COARSE_STEP = (4e-3, 8e-4)
FINE_STEP = (2e-3, 4e-4)
PAPER_EIGENVALUES_ABS = tuple(PAPER["closed_loop_eigenvalues_abs"])
# Samples of the contact plant the touchdown is interpolated from.
_STENCIL = 4
# Phases of the tick grid on the contact plant (leads of 1/10 to 5/10 of a period).
CONTACT_PHASES = 5
# Phases of the tick grid against the touchdown sampled for the phase spread:
# leads of (k + 1/2)/PHASE_SAMPLES of a control period, k = 0 .. PHASE_SAMPLES - 1.
PHASE_SAMPLES = 8
# A phase's Φ counts only where its coarse and fine steps give |λ| within this
# (a jump of its map within the steps gives them apart by half the jump's error).
PHASE_STEP_TOLERANCE = 1e-3


class StabilityError(SaurianError):
    """The closed loop has no step to analyse here (a fall, no periodic orbit)."""


@dataclasses.dataclass(frozen=True)
class SurfaceConstraints:
    """The generator's surfaces at one step length, as virtual constraints.

    Has what `HybridZeroDynamics` asks of `VirtualConstraints`: q_b(Θ) and
    its Θ-derivatives, and the range Θ⁺ to Θ⁻ of the fitted Θ⁺(sl), Θ⁻(sl).
    """

    surfaces: object
    step_length_m: float

    @property
    def theta_plus(self) -> float:
        return float(self.surfaces.theta_plus(self.step_length_m))

    @property
    def theta_minus(self) -> float:
        return float(self.surfaces.theta_minus(self.step_length_m))

    @property
    def theta_span(self) -> float:
        return self.theta_minus - self.theta_plus

    def phase(self, theta):
        return (np.asarray(theta, float) - self.theta_plus) / self.theta_span

    def derivatives(self, theta):
        theta = np.atleast_1d(np.asarray(theta, float))
        return tuple(self.surfaces.evaluate(theta, self.step_length_m, k) for k in range(3))


@dataclasses.dataclass
class Analysis:
    """What `analyse` finds for one map."""

    fixed_point: np.ndarray  # z⁻* (2)
    jacobian: np.ndarray  # Φ at z⁻* with the fine steps (2 x 2)
    coarse_jacobian: np.ndarray  # ... with the coarse steps
    eigenvalues_abs: np.ndarray  # |λ(Φ)|, largest first
    uncertainty: np.ndarray  # step_size_spread + phase_spread, per eigenvalue
    residual: float  # |P(z⁻*) - z⁻*|, each coordinate scaled by its step
    evaluations: int
    step_size_spread: np.ndarray = None  # | |λ| fine - |λ| coarse |
    # max over the phase maps of | |λ| of the phase's Φ - |λ| | (zeros without them)
    phase_spread: np.ndarray = None
    phase_eigenvalues_abs: np.ndarray = None  # |λ| of each phase's Φ (phases x 2)
    phases_discarded: int = 0  # phase maps whose two step sizes disagree (no slope)

    @property
    def resolved(self) -> np.ndarray:
        """Per eigenvalue: larger than its uncertainty (told apart from 0)."""
        return self.eigenvalues_abs > self.uncertainty


def central_jacobian(step_map, z, steps) -> np.ndarray:
    """Φ = ∂P/∂z at z by central differences with the steps (one per coordinate)."""
    z = np.asarray(z, float)
    phi = np.empty((len(z), len(z)))
    for j, h in enumerate(steps):
        e = np.zeros(len(z))
        e[j] = h
        phi[:, j] = (step_map(z + e) - step_map(z - e)) / (2 * h)
    return phi


def _abs_eigenvalues(phi) -> np.ndarray:
    return np.sort(np.abs(np.linalg.eigvals(phi)))[::-1]


def analyse(step_map, z0, *, coarse=COARSE_STEP, fine=FINE_STEP, tolerance=1e-3,
            max_iterations=10, phase_maps=()) -> Analysis:  # fmt: skip
    """Fixed point, Jacobian and eigenvalues of a return map z -> P(z).

    Newton's method from z0 with the coarse Jacobian at z0 (a chord method,
    renewed if it stalls), each step halved while it lands where the map
    fails (a fall) or the residual grows, until |P(z) - z| is below
    `tolerance` of the fine step in every coordinate; then Φ at z⁻* with
    both steps, and with the fine steps of each of `phase_maps` (the same
    map at other phases of its clock), whose eigenvalues' largest distance
    from Φ's is the phase spread. Raises StabilityError if no fixed point
    is found.
    """
    count = [0]

    def counted(z):
        count[0] += 1
        return np.asarray(step_map(z), float)

    scale = np.asarray(fine, float)
    z = np.asarray(z0, float)
    phi = central_jacobian(counted, z, coarse)
    residual = counted(z) - z
    for _ in range(max_iterations):
        if np.max(np.abs(residual) / scale) < tolerance:
            break
        try:
            step = -np.linalg.solve(phi - np.eye(len(z)), residual)
        except np.linalg.LinAlgError:
            raise StabilityError(
                f"no fixed point near z⁻ = {np.round(z, 6)}: Φ - I is singular"
            ) from None
        for _ in range(6):
            z_next = z + step
            try:
                residual_next = counted(z_next) - z_next
            except StabilityError:  # past where the loop walks
                step = step / 2
                continue
            if np.max(np.abs(residual_next)) < np.max(np.abs(residual)):
                break
            step = step / 2
        else:
            raise StabilityError(
                f"no fixed point: Newton's steps from z⁻ = {np.round(z, 4)} end where "
                "the loop stalls or falls"
            )
        if np.max(np.abs(residual_next)) > 0.5 * np.max(np.abs(residual)):
            phi = central_jacobian(counted, z_next, coarse)  # stalled: a fresh Jacobian
        z, residual = z_next, residual_next
    else:
        raise StabilityError(
            f"no fixed point within {max_iterations} Newton steps from z⁻ = {np.round(z0, 6)}: "
            f"|P(z) - z| = {np.abs(residual)}"
        )
    coarse_phi = central_jacobian(counted, z, coarse)
    fine_phi = central_jacobian(counted, z, fine)
    eig = _abs_eigenvalues(fine_phi)
    step_spread = np.abs(eig - _abs_eigenvalues(coarse_phi))
    phases, discarded = [], 0
    for phase_map in phase_maps:
        counted_phase = counted_by(phase_map, count)
        phase_fine = _abs_eigenvalues(central_jacobian(counted_phase, z, fine))
        phase_coarse = _abs_eigenvalues(central_jacobian(counted_phase, z, coarse))
        # A phase whose map jumps within the steps (the contact solver's first
        # contact step) has no slope there: its two steps disagree.
        if np.max(np.abs(phase_fine - phase_coarse)) <= PHASE_STEP_TOLERANCE:
            phases.append(phase_fine)
        else:
            discarded += 1
    phases = np.array(phases).reshape(-1, len(z))
    if len(phases):
        phase_spread = np.max(np.abs(phases - eig), axis=0)
    else:  # none sampled, or none resolved
        phase_spread = np.full(len(z), np.nan if phase_maps else 0.0)
    return Analysis(
        fixed_point=z,
        jacobian=fine_phi,
        coarse_jacobian=coarse_phi,
        eigenvalues_abs=eig,
        uncertainty=step_spread + phase_spread,
        residual=float(np.max(np.abs(residual) / scale)),
        evaluations=count[0],
        step_size_spread=step_spread,
        phase_spread=phase_spread,
        phase_eigenvalues_abs=phases,
        phases_discarded=discarded,
    )


def counted_by(step_map, count):
    """`step_map`, adding its calls to count[0]."""

    def counted(z):
        count[0] += 1
        return np.asarray(step_map(z), float)

    return counted


class ClosedLoopMap:
    """P(z⁻) of one scenario's closed loop (the module docstring says how).

    Call it with z⁻ = [η₁ (kg·m²/s), Θ (rad)]; it returns z⁻ of the next
    step. The scenario's plant (rigid or contact), controller, gait target
    and constant hip force are used; the ground must be level and nothing
    may change in time (no impulses), so that the loop has a periodic orbit.
    """

    def __init__(self, scenario: Scenario, library=None):
        self.check(scenario)
        self._library = library or load_library(scenario.gait.library, scenario.robot)
        self._scenario = scenario
        self._rigid = isinstance(scenario.station, Rigid)
        parameters = scenario.plant.model
        self._model = pinned_model(parameters, scenario.robot)
        self._kernels = kernels.load_kernels(scenario.robot)
        self._p = kernels.parameter_vector(parameters)
        if self._rigid:
            self._radius = self._center = self._depth = 0.0
        else:
            self._radius, self._center = load_robot(scenario.robot).foot_sphere(parameters)
            stiffness = scenario.plant.contact.stiffness_N_per_m
            self._depth = self._model.total_mass * GRAVITY / stiffness
        self._ground = make_profile(scenario.terrain).height(0.0)
        self._period = scenario.controller.period_s
        gait = self._library.gait(scenario.gait.step_length_m)
        self._max_time = 5.0 * gait.period_s
        self._min_swing = scenario.gait.detector.min_swing_time_s
        self._min_step = scenario.gait.detector.min_step_length_m
        self._walking = build_walking_diagram(scenario, library=self._library, steps=1000)
        self._simulator = Simulator(self._walking.diagram)
        context = self._simulator.get_mutable_context()
        if self._rigid:
            # Fixed steps at the control period, so that the map is smooth in
            # z⁻ (an error-controlled step size is not); the witness isolates
            # the impact to 1e-11 s.
            ApplySimulatorConfig(
                SimulatorConfig(
                    integration_scheme="runge_kutta3",
                    max_step_size=self._period,
                    use_error_control=False,
                ),
                self._simulator,
            )
            context.SetAccuracy(1e-6)
        self._pristine = context.Clone()  # time, accuracy, state, parameters
        self._station = self._walking.station
        self._tick = self._walking.controller.GetSubsystemByName("detector_generator_gpi")
        self._walker = self._station.walker if self._rigid else None
        self._simulator.set_monitor(self._watch)
        self._result = None
        # The leads before the guard (s) whose steps' median is P(z⁻): on the
        # contact plant where the touchdown falls between two samples moves
        # |λ| by ±1e-3, and Drake's TAMSI solves the first contact step
        # discontinuously in the state for some of them (the median keeps
        # out up to two); the rigid model's varies by 4e-5.
        if self._rigid:
            self.leads_s = (0.5 * self._period,)
        else:
            self.leads_s = tuple(
                (k + 1) / (2 * CONTACT_PHASES) * self._period for k in range(CONTACT_PHASES)
            )

    @staticmethod
    def check(scenario: Scenario) -> None:
        """Raises StabilityError if the scenario's loop has no periodic orbit."""
        if not isinstance(scenario.terrain, Flat):
            raise StabilityError("the Poincaré map needs level ground (a periodic orbit)")
        if scenario.disturbances.impulses:
            raise StabilityError("the Poincaré map needs a loop without torque impulses")
        if scenario.gait.step_length_schedule:
            raise StabilityError("the Poincaré map needs one target (no step-length schedule)")
        if adds_state(scenario.plant.actuators):
            raise StabilityError(
                "the Poincaré map needs a robot whose state is [q, v] (plant.actuators: a "
                "sensing delay, noise, quantization or a compliant drive add state it does "
                "not carry)"
            )

    # ---- the lift -------------------------------------------------------------
    def _soles(self, q_s):
        """Heights (2: stance, swing; m, relative to the hip) of the feet's
        lowest points, and the terms, for a left-stance q_s."""
        terms = np.empty(kernels.TERMS_SIZE)
        self._kernels.mass_terms(station_values(q_s, 0), self._p, terms)
        p = terms[FOOT_P].reshape(2, 2)
        axis = terms[FOOT_AXIS].reshape(2, 2)
        return p[:, 1] + self._center * axis[:, 1] - self._radius, terms

    def _hzd(self, step_length_m) -> HybridZeroDynamics:
        return HybridZeroDynamics(
            SurfaceConstraints(self._library.surfaces, step_length_m), self._model
        )

    def _landing_step_length(self, theta) -> float:
        """The surfaces' step length whose swing foot reaches the ground at Θ."""

        def gap(sl):
            q = self._hzd(sl).configuration(theta)[0][:, 0]
            soles, _ = self._soles(q)
            return soles[1] - soles[0] - self._depth

        # Near the library's shortest and longest gaits the lift may need the
        # surfaces up to 1 cm beyond their range.
        lo, hi = self._library.surfaces.step_length_range_m
        target = self._scenario.gait.step_length_m
        grid = np.linspace(max(lo - 0.01, target - 0.02), min(hi + 0.01, target + 0.02), 9)
        gaps = np.array([gap(sl) for sl in grid])
        change = np.flatnonzero(np.sign(gaps[:-1]) != np.sign(gaps[1:]))
        if not change.size:
            raise StabilityError(
                f"no step length of the surfaces lands at Θ = {theta:.4f} rad near {target} m"
            )
        i = change[np.argmin(np.abs(grid[change] - target))]
        return brentq(gap, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-14)

    def lift(self, z):
        """(q_s, v_s, sl): the pre-impact state of z⁻ (left stance, role order)."""
        sl = self._landing_step_length(z[1])
        q_s, v_s = self._hzd(sl).lift(np.asarray(z, float))
        return q_s, v_s, sl

    @property
    def phase_leads_s(self) -> tuple[float, ...]:
        """The leads before the guard (s) that sample the tick grid's phase
        against the touchdown over one control period, for the phase spread."""
        return tuple((k + 0.5) / PHASE_SAMPLES * self._period for k in range(PHASE_SAMPLES))

    def at_lead(self, lead_s: float):
        """P(z⁻) from the state taken `lead_s` before the guard alone: one
        phase of the tick grid against the touchdown."""

        def step(z):
            q_s, v_s, sl = self.lift(z)
            return self._step(z, q_s, v_s, sl, lead_s)

        return step

    # ---- one step ------------------------------------------------------------
    def __call__(self, z) -> np.ndarray:
        q_s, v_s, sl = self.lift(z)
        return np.median([self._step(z, q_s, v_s, sl, lead) for lead in self.leads_s], axis=0)

    def _step(self, z, q_s, v_s, sl, lead_s) -> np.ndarray:
        """z⁻ of the next step from the lifted state taken `lead_s` before the guard."""
        q_start = q_s - lead_s * v_s
        # The stance foot's frame where its sole is `depth` below the ground.
        _, terms = self._soles(q_start)
        axis_z = terms[FOOT_AXIS].reshape(2, 2)[0, 1]
        foot_z = self._ground - self._depth + self._radius - self._center * axis_z
        q, v = self._model.full_state(q_start, v_s, stance=0, stance_foot=(0.0, foot_z))
        y0 = np.concatenate([q, v])
        context = self._simulator.get_mutable_context()
        # Every evaluation from the same start: the plant's sampled outputs
        # (contact results, generalized contact forces) are state too.
        context.SetTimeStateAndParametersFrom(self._pristine)
        set_station_state(
            self._station, self._station.GetMyMutableContextFromRoot(context), q, v, stance=0
        )
        tick_context = self._tick.GetMyMutableContextFromRoot(context)
        tick_context.SetDiscreteState(0, self._tick.start_state(y0, sl, step_ends=True))
        for logger in self._walking.loggers.values():
            logger.FindMutableLog(context).Clear()
        self._result = None
        self._samples = []
        self._simulator.Initialize()
        try:
            status = self._simulator.AdvanceTo(self._max_time)
        except RuntimeError as e:  # the contact solver gave up: a violent fall
            if "failed to converge" not in str(e):
                raise
            why = str(e).split(". ")[0]
            raise StabilityError(f"one step from z⁻ = {np.round(z, 4)} does not land: {why}")
        if self._result is None:
            why = status.message() or f"it stalls (not there after {self._max_time:.1f} s)"
            raise StabilityError(f"one step from z⁻ = {np.round(z, 4)} does not land: {why}")
        return self._result

    # ---- the guard ------------------------------------------------------------
    def _sample(self, t, y, stance):
        """(t, height of the swing foot's lowest point above the ground (m),
        z = [η₁, Θ], step ahead (m)) of a station-order state y (14)."""
        terms = np.empty(kernels.TERMS_SIZE)
        self._kernels.mass_terms(y[:7], self._p, terms)
        p, _ = feet(terms, y)
        swing = 1 - stance
        axis_z = terms[FOOT_AXIS].reshape(2, 2)[swing, 1]
        height = p[swing, 1] + self._center * axis_z - self._radius - self._ground
        theta, _ = theta_rate(terms, stance, y[7:])
        z = np.array([momentum_about_foot(terms, stance, y[7:]), theta])
        return t, height, z, p[swing, 0] - p[stance, 0]

    def _watch(self, root_context):
        """The simulator's monitor: ends the step at the guard, recording z⁻."""
        if self._rigid:
            count, _, q_s, v_s = self._walker.last_impact(
                self._walker.GetMyContextFromRoot(root_context)
            )
            if count < 2:  # the first is the exchange that starts the step
                return EventStatus.DidNothing()
            height = self._model.swing_foot_position(q_s)[1]
            if abs(height) > 1e-9:  # the witness isolates the impact to 1e-11 s
                raise StabilityError(f"the impact was not isolated: foot at {height:.2e} m")
            self._result = np.array(
                [self._model.angular_momentum(q_s, v_s), self._model.theta(q_s)]
            )
            return EventStatus.ReachedTermination(self._walker, "guard")
        controller = self._walking.controller
        phase = controller.GetOutputPort("gait_phase").Eval(
            controller.GetMyContextFromRoot(root_context)
        )
        t = root_context.get_time()
        if phase[2] < 1 or t - phase[1] < self._min_swing:
            return EventStatus.DidNothing()
        y = self._station.GetOutputPort("measured_state").Eval(
            self._station.GetMyContextFromRoot(root_context)
        )
        sample = self._sample(t, y, int(round(phase[0])))
        self._samples = [*self._samples[-(_STENCIL - 1) :], sample]
        if sample[1] > 0 or sample[3] < self._min_step or len(self._samples) < _STENCIL:
            return EventStatus.DidNothing()
        if self._samples[-2][1] <= 0:
            raise StabilityError("the swing foot was on the ground before it landed ahead")
        self._result = self._touchdown(self._samples)
        return EventStatus.ReachedTermination(controller, "guard")

    @staticmethod
    def _touchdown(samples) -> np.ndarray:
        """z where the swing foot's height crosses 0 in the last interval, on
        the cubics through the last four samples (all before any contact of
        that foot: the plant steps from a configuration that does not touch)."""
        t = np.array([s[0] for s in samples])
        t = t - t[-1]
        heights = np.polyfit(t, [s[1] for s in samples], 3)
        z = np.polyfit(t, np.array([s[2] for s in samples]), 3)
        crossing = brentq(lambda x: np.polyval(heights, x), t[-2], 0.0, xtol=1e-15, rtol=1e-15)
        return np.array([np.polyval(z[:, i], crossing) for i in range(2)])


def momentum_about_foot(terms, stance, v) -> float:
    """The robot's angular momentum about the stance foot (kg·m²/s), from the
    whole floating state: the torso row of M v is the angular momentum about
    the hip, shifted to the foot with the linear momentum. For a pinned
    foot it is η₁ = D₅ v_s (A.10); on the contact plant, where the foot is
    not quite still, it changes only with the external forces' torques,
    while D₅ v_s also moves with the joint torques."""
    momentum = terms[M].reshape(7, 7) @ v
    x, z = -terms[FOOT_P].reshape(2, 2)[stance]  # the hip from the foot
    return float(momentum[2] + z * momentum[0] - x * momentum[1])


# ---- per gait ------------------------------------------------------------------


def surface_guard(
    library, step_length_m: float, parameters=None, robot=None
) -> tuple[float, float]:
    """(Θ at the guard, δ²) of the hybrid zero dynamics of the generator's
    surfaces at sl: the manifold the controller tracks once the blend is over
    (the library's δ² is of the exact Bézier gait, which the surfaces fit)."""
    hzd = HybridZeroDynamics(
        SurfaceConstraints(library.surfaces, step_length_m), pinned_model(parameters, robot)
    )
    z = np.array([1.0, hzd.guard_theta()])
    return float(z[1]), float((hzd.impact(z)[0] / z[0]) ** 2)


def for_gait(scenario: Scenario, step_length_m: float) -> Scenario:
    """The scenario walking the gait of `step_length_m` from its own fixed point."""
    gait = dataclasses.replace(
        scenario.gait, step_length_m=step_length_m, initial_step_length_m=step_length_m
    )
    return dataclasses.replace(scenario, gait=gait)


def gait_stability(scenario: Scenario, library=None) -> dict:
    """Returns the figures of Sec. 4 for the scenario's gait (`gait.step_length_m`).

    A JSON-ready dict: `step_length_m`, `plant`, the library gait's
    `hzd_eigenvalue` (δ² of its restricted map), `surface_hzd_eigenvalue`
    (the same for the generator's surfaces at this step length), the closed
    loop's `closed_loop_jacobian` Φ (2 x 2, fine steps; coordinates [η₁
    kg·m²/s, Θ rad]) and `closed_loop_jacobian_coarse`,
    `closed_loop_eigenvalues_abs` (largest first), their `uncertainty`
    (`step_size_spread` + `phase_spread`, the latter from the
    `phase_eigenvalues_abs` of Φ at each of the `phase_leads_s`), whether
    each is `resolved` (larger than its uncertainty) and
    `eigenvalues_stated` (`stated_eigenvalue`), `fixed_point` z⁻*, the
    finite-difference steps and the paper's figures. Raises StabilityError
    where the loop has no periodic orbit or falls.
    """
    library = library or load_library(scenario.gait.library, scenario.robot)
    sl = scenario.gait.step_length_m
    gait = library.gait(sl)
    # From the library gait's η₁⁻ at the surfaces' guard.
    theta_guard, surface_delta2 = surface_guard(library, sl, scenario.plant.model, scenario.robot)
    start = np.array([gait.fixed_point[0], theta_guard])
    step_map = ClosedLoopMap(scenario, library)
    phase_maps = [step_map.at_lead(lead) for lead in step_map.phase_leads_s]
    analysis = analyse(step_map, start, phase_maps=phase_maps)
    plant = "rigid" if isinstance(scenario.station, Rigid) else "contact"
    log.debug(
        "%.3f m on the %s plant: |λ| %s in %d steps of the loop",
        sl,
        plant,
        np.round(analysis.eigenvalues_abs, 6),
        analysis.evaluations,
    )
    return {
        "step_length_m": float(sl),
        "plant": plant,
        "hzd_eigenvalue": float(gait.poincare_eigenvalues_abs[0]),
        "surface_hzd_eigenvalue": surface_delta2,
        "closed_loop_jacobian": analysis.jacobian.tolist(),
        "closed_loop_jacobian_coarse": analysis.coarse_jacobian.tolist(),
        "closed_loop_eigenvalues_abs": analysis.eigenvalues_abs.tolist(),
        "uncertainty": analysis.uncertainty.tolist(),
        "step_size_spread": analysis.step_size_spread.tolist(),
        "phase_spread": analysis.phase_spread.tolist(),
        "phase_leads_s": list(step_map.phase_leads_s),
        "phase_eigenvalues_abs": analysis.phase_eigenvalues_abs.tolist(),
        "phases_discarded": analysis.phases_discarded,
        "resolved": analysis.resolved.tolist(),
        "eigenvalues_stated": [
            stated_eigenvalue(lam, unc)
            for lam, unc in zip(analysis.eigenvalues_abs, analysis.uncertainty)
        ],
        "fixed_point": {
            "eta1_kgm2ps": float(analysis.fixed_point[0]),
            "theta_rad": float(analysis.fixed_point[1]),
        },
        "coordinates": ["eta1_kgm2ps", "theta_rad"],
        "finite_difference_steps": {"coarse": list(COARSE_STEP), "fine": list(FINE_STEP)},
        "fixed_point_residual": analysis.residual,
        "map_evaluations": analysis.evaluations,
        "paper_eigenvalues_abs": list(PAPER_EIGENVALUES_ABS),
    }


def scenario_stability(scenario: Scenario, library=None) -> dict | None:
    """`gait_stability` of a walk's scenario; None (logged) where its loop has
    no periodic orbit (uneven ground, impulses), and {"analysed": False,
    "reason": ...} where the map has no fixed point it can find."""
    try:
        ClosedLoopMap.check(scenario)
    except StabilityError as e:
        log.info("no closed-loop Poincaré map: %s", e)
        return None
    log.info("the closed-loop Poincaré map of the gait (saurian walk --no-stability skips it)")
    try:
        return {"analysed": True, **gait_stability(scenario, library)}
    except StabilityError as e:
        log.warning("no closed-loop Poincaré map: %s", e)
        return {"analysed": False, "reason": str(e)}


def library_stability(scenario: Scenario, library=None, step_lengths=None, progress=False):
    """`gait_stability` for each gait of the library (or the step lengths
    given), each with `analysed` True; a gait whose step fails (a fall, no
    fixed point) is {"step_length_m", "analysed": False, "reason"} and the
    others go on."""
    library = library or load_library(scenario.gait.library, scenario.robot)
    lengths = step_lengths or [g.step_length_m for g in library.gaits]
    rows = []
    for sl in tqdm(lengths, desc="closed-loop Poincaré maps", unit="gait", disable=not progress):
        try:
            rows.append({"analysed": True, **gait_stability(for_gait(scenario, sl), library)})
        except StabilityError as e:
            log.warning("%.3f m: no closed-loop Poincaré map: %s", sl, e)
            rows.append({"step_length_m": float(sl), "analysed": False, "reason": str(e)})
    return rows


def _round_up(x: float, digits: int = 2) -> float:
    """x > 0 rounded up to `digits` significant digits."""
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(x / scale - 1e-9) * scale


def stated_eigenvalue(lam: float, uncertainty: float) -> str:
    """|λ| as the method resolves it: "0.6291 ± 2.6e-03" (its uncertainty
    to two digits, |λ| to the uncertainty's first digit), or "< 1.5e-04"
    (|λ| + uncertainty, rounded up) where |λ| is not larger than its
    uncertainty: below the resolution, not told apart from 0."""
    if not np.isfinite(uncertainty):
        return f"{lam:.4f} (uncertainty unknown)"
    if uncertainty <= 0:
        return f"{lam:.6g}"
    if lam <= uncertainty:
        return f"< {_round_up(lam + uncertainty):.1e}"
    decimals = max(0, -math.floor(math.log10(uncertainty)))
    text = f"{lam:.{decimals}f}" if lam >= 1e-3 else f"{lam:.1e}"
    return f"{text} ± {_round_up(uncertainty):.1e}"


def format_table(rows, robot=None) -> str:
    """The table `saurian stability` prints (the paper's figures beside the
    paper's robot's); a gait whose step failed is marked with the reason."""
    lines = [
        "step (m)  plant    HZD δ²  surfaces δ²  closed loop |λ₁|, |λ₂| (± step size + tick phase)"
        "   z⁻* [η₁ kg·m²/s, Θ rad]"
    ]
    for r in rows:
        if not r.get("analysed", True):
            lines.append(f"{r['step_length_m']:8.3f}  FAILS: {r['reason']}")
            continue
        fp = r["fixed_point"]
        stated = r.get("eigenvalues_stated") or [
            stated_eigenvalue(lam, unc)
            for lam, unc in zip(r["closed_loop_eigenvalues_abs"], r["uncertainty"])
        ]
        lines.append(
            f"{r['step_length_m']:8.3f}  {r['plant']:7s}  {r['hzd_eigenvalue']:6.4f}  "
            f"{r['surface_hzd_eigenvalue']:11.4f}  {', '.join(stated):42s}"
            f"   [{fp['eta1_kgm2ps']:.5f}, {fp['theta_rad']:.5f}]"
        )
    failed = [r for r in rows if not r.get("analysed", True)]
    if failed:
        lines.append(
            f"{len(failed)} of {len(rows)} gaits fail: their step falls or has no fixed point"
        )
    if load_robot(robot).file.is_the_papers:
        paper = ", ".join(map(str, PAPER_EIGENVALUES_ABS))
        lines.append(f"the paper's closed loop: |λ| = {paper}")
    return "\n".join(lines)


def with_plant(scenario: Scenario, kind: str) -> Scenario:
    """The scenario on another world: "rigid" (the rigid model) or "contact"
    (the simulated contact plant)."""
    return dataclasses.replace(scenario, station=Rigid() if kind == "rigid" else Simulated())


def check_step_lengths(scenario: Scenario, step_lengths) -> None:
    """Raises StabilityError (naming --step-lengths) for a step length outside
    the range of the scenario's gait library."""
    lo, hi = load_library(scenario.gait.library, scenario.robot).surfaces.step_length_range_m
    outside = [sl for sl in step_lengths if not lo - 1e-9 <= sl <= hi + 1e-9]
    if outside:
        raise StabilityError(
            f"--step-lengths {outside} m: outside the gait library's range [{lo}, {hi}] m"
        )
