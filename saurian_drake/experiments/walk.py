"""The walking diagram and the walk, the main job (`saurian walk`).

`build_walking_diagram(scenario)` wires the station to the CompoundController
(impact detector, trajectory generator and GPI controller, Fig. 12 of the
paper), a monitor and loggers; `walk(scenario=...)` runs it from the gait's fixed point until the
requested number of support-leg exchanges or a fall, and returns a
`WalkResult` (logs and metrics) that `write_outputs` saves with plots.
"""

import dataclasses
import logging
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    Simulator,
    SimulatorStatus,
)
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput, Multiplexer

from saurian_drake.errors import ScenarioError
from saurian_drake.experiments.analysis import step_records, walk_metrics
from saurian_drake.experiments.browser import screenshots
from saurian_drake.experiments.outputs import strict_json
from saurian_drake.experiments.plots import walk_plots
from saurian_drake.gaits.library import load_library
from saurian_drake.model import kernels
from saurian_drake.model.falls import FALL_PREFIX, fall_code, fall_message
from saurian_drake.model.resources import scenario_path
from saurian_drake.systems.control import compound
from saurian_drake.systems.control.compound import CompoundController
from saurian_drake.systems.control.gpi import HELD
from saurian_drake.systems.disturbances import DisturbanceSource
from saurian_drake.systems.hardware.config import CanHardware
from saurian_drake.systems.hardware.station import stop_robot
from saurian_drake.systems.initial import initial_walking_state
from saurian_drake.systems.scenario import Scenario
from saurian_drake.systems.schedule import StepLengthSchedule, settling
from saurian_drake.systems.station import (
    MakeSaurianStation,
    contact_sensing,
    loop_delay_s,
    set_station_state,
)
from saurian_drake.systems.terrain import make_profile
from saurian_drake.systems.visualization import MeshcatControls

log = logging.getLogger(__name__)

DEFAULT_SCENARIO = scenario_path("walk.yaml")


@dataclasses.dataclass
class WalkingDiagram:
    """What build_walking_diagram returns.

    `diagram` is the Diagram to simulate; `station` its "station" subsystem
    (for `set_station_state` and its ports); `controller` the
    CompoundController and `monitor` the WalkMonitor; `loggers["walk"]` the
    VectorLogSink of the station's measured state (14) then the controller's
    `outputs` (`compound.OUTPUT_PORTS`), sampled at the controller's period;
    `initial_q` (7: m, rad) and `initial_v` (7: m/s, rad/s) the
    station-order state that starts the walk on the initial gait's orbit, the
    left foot at x = 0 on the ground.
    """

    diagram: object
    station: object
    controller: object
    monitor: object
    loggers: dict
    initial_q: np.ndarray
    initial_v: np.ndarray


class WalkMonitor(LeafSystem):
    """Ends a walk after the requested exchanges, or at a fall.

    .. pydrake_system::

        name: WalkMonitor
        input_ports:
        - measured_state (14: station order)
        - gait_phase (3: from the controller)
        - nonfoot_contact (1: robot bodies other than the feet on the
          ground; read only with `check_nonfoot`)

    Checks the state every `period_s` and the non-foot contact every
    `contact_period_s` (a fall is seen within that time) and returns
    `EventStatus.ReachedTermination` with the reason: "steps done", or a
    message starting with `FALL_PREFIX`.
    """

    FALL_PREFIX = FALL_PREFIX
    # Falls take hundreds of ms; checking every tick would cost a Python
    # callback per tick (on hardware the interface checks every tick, in
    # its own). The state check (`falls.fall_code`, compiled) costs
    # a few µs; the non-foot check sorts the contact results (about 60 µs in
    # a walk): at 10 Hz it costs 0.6 µs per 1 ms step.
    PERIOD_S = 0.02
    CONTACT_PERIOD_S = 0.1

    def __init__(
        self,
        *,
        steps: int,
        limits,
        profile,
        check_nonfoot: bool,
        period_s: float = PERIOD_S,
        contact_period_s: float = CONTACT_PERIOD_S,
    ):
        super().__init__()
        self._steps = steps
        self._segments = np.ascontiguousarray(profile.segments, dtype=float)
        self._min_hip_height = float(limits.min_hip_height_m)
        self._max_torso_pitch = float(limits.max_torso_pitch_rad)
        self._state = self.DeclareVectorInputPort("measured_state", 14)
        self._phase = self.DeclareVectorInputPort("gait_phase", 3)
        self._nonfoot = self.DeclareVectorInputPort("nonfoot_contact", 1)
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._check)
        if check_nonfoot:
            self.DeclarePeriodicPublishEvent(contact_period_s, 0.0, self._check_contact)
        self._nothing = EventStatus.DidNothing()

    def fall_reason(self, context) -> str | None:
        """Why the robot at this context has fallen, or None."""
        y = self._state.Eval(context)
        code = fall_code(y, self._segments, self._min_hip_height, self._max_torso_pitch)
        return fall_message(code, y, self._segments)

    def _check(self, context):
        reason = self.fall_reason(context)
        if reason is not None:
            return EventStatus.ReachedTermination(self, self.FALL_PREFIX + reason)
        if self._phase.Eval(context)[2] >= self._steps:
            return EventStatus.ReachedTermination(self, "steps done")
        return self._nothing

    def _check_contact(self, context):
        if self._nonfoot.Eval(context)[0] > 0:
            return EventStatus.ReachedTermination(
                self, self.FALL_PREFIX + "a link other than a foot touched the ground"
            )
        return self._nothing


def build_walking_diagram(
    scenario: Scenario,
    *,
    library=None,
    meshcat=None,
    live_controls: bool = False,
    steps: int | None = None,
    open_inputs: tuple[str, ...] = (),
) -> WalkingDiagram:
    """The station and the compound controller, wired as in Fig. 12.

    Returns a WalkingDiagram; the robot's state is not set yet (use
    `set_station_state` with its `initial_q`, `initial_v`).

    The diagram exports the station's and the controller's output ports by
    their own names (`measured_state`, `contact_forces`, ... of the station;
    `gait_phase`, `actuation`, `references`, ... of the controller), as
    manipulation's MakeHardwareStation exports its plant's, so that a system
    of one's own can read them from a DiagramBuilder the diagram is added
    to. Their inputs are wired inside; `open_inputs` names those (of either)
    to leave open and export by their names instead: `hip_force` for a push
    of one's own, `measured_state` for an estimator between the station and
    the controller, `step_length` for a target, `actuation` for torques. An
    open input must then be connected (or fixed) before the diagram runs.

    The target step length is the scenario's constant, its
    `gait.step_length_schedule` (a StepLengthSchedule on the step count) or,
    with a `meshcat` and `live_controls` and no schedule, the page's slider
    (the page also has push and stop buttons). The station is the world
    `scenario.station` declares; on `!CanHardware` the controller is the
    same, the detector then works from kinematics alone (no foot forces are
    measured) and nothing pushes the hip. The monitor ends the run after
    `steps` exchanges (default: the scenario's) or a fall.
    """
    library = library or load_library(scenario.gait.library, scenario.robot)
    lo, hi = library.surfaces.step_length_range_m
    schedule = scenario.gait.step_length_schedule
    targets = [(n, getattr(scenario.gait, n)) for n in ("step_length_m", "initial_step_length_m")]
    targets += [
        (f"step_length_schedule[{i}].step_length_m", c.step_length_m)
        for i, c in enumerate(schedule)
    ]
    for name, value in targets:
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise ScenarioError(
                f"field 'gait.{name}': {value} m is outside the gait library's range [{lo}, {hi}] m"
            )
    # Only the simulated worlds push the hip and report their contacts.
    simulated = not isinstance(scenario.station, CanHardware)
    sensing = contact_sensing(scenario)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeSaurianStation(scenario, meshcat))
    control = scenario.controller
    q0, v0 = initial_walking_state(scenario, library)
    profile = make_profile(scenario.terrain)
    delay = loop_delay_s(scenario)
    held = HELD * control.period_s
    if control.design == "sampled" and control.loop_delay_s is None and delay >= held:
        raise ScenarioError(
            f"field 'plant.actuators.sensing.delay_periods': the loop's delay of {delay:g} s "
            f"is {HELD} periods or more, beyond what the sampled GPI compensates "
            "(set controller.loop_delay_s, or controller.design: continuous)"
        )
    try:
        controller = CompoundController(
            library,
            controller=control,
            detector=scenario.gait.detector,
            trajectory=scenario.gait.trajectory,
            contact_sensing=sensing,
            terrain_segments=profile.segments,
            initial_state=np.concatenate([q0, v0]),
            initial_step_length_m=scenario.gait.initial_step_length_m,
            model_kernels=kernels.load_kernels(scenario.robot),
            loop_delay_s=delay,
        )
    except ValueError as e:
        raise ScenarioError(f"field 'controller.roots': {e}") from None
    builder.AddNamedSystem("compound_controller", controller)
    state = station.GetOutputPort("measured_state")
    builder.Connect(state, controller.GetInputPort("measured_state"))
    if sensing is not None:
        builder.Connect(
            station.GetOutputPort("generalized_contact_forces"),
            controller.GetInputPort("generalized_contact_forces"),
        )
    phase = controller.GetOutputPort("gait_phase")
    disturbances = scenario.disturbances
    if disturbances.impulses or live_controls:
        source = builder.AddNamedSystem(
            "disturbances", DisturbanceSource(disturbances, control.period_s)
        )
        builder.Connect(phase, source.GetInputPort("gait_phase"))
        # Disturbance torques add to the motor torques (Sec. 6.3).
        torques = builder.AddNamedSystem("applied_torques", Adder(2, 4))
        builder.Connect(controller.GetOutputPort("actuation"), torques.get_input_port(0))
        builder.Connect(source.GetOutputPort("joint_torques"), torques.get_input_port(1))
        builder.Connect(torques.get_output_port(), station.GetInputPort("actuation"))
        hip_force = source.GetOutputPort("hip_force")
    else:  # nothing that changes: no Python system on the way
        builder.Connect(controller.GetOutputPort("actuation"), station.GetInputPort("actuation"))
        hip_force = builder.AddNamedSystem(
            "hip_force", ConstantVectorSource(np.asarray(disturbances.hip_force_N, float))
        ).get_output_port()
    slider = meshcat is not None and live_controls and not schedule
    if meshcat is not None and live_controls:
        controls = builder.AddNamedSystem(
            "meshcat_controls",
            MeshcatControls(
                meshcat,
                step_length_m=scenario.gait.step_length_m,
                step_length_range_m=(lo, hi) if slider else None,
            ),
        )
        builder.Connect(controls.GetOutputPort("push"), source.GetInputPort("push"))
    target = None  # the port of a target that changes, logged
    if slider:
        target = controls.GetOutputPort("step_length")
    elif schedule:  # sl_d from the step count: compiled primitives, no loop
        scheduler = builder.AddNamedSystem(
            "step_length_schedule", StepLengthSchedule(scenario.gait.step_length_m, schedule)
        )
        builder.Connect(phase, scheduler.GetInputPort("gait_phase"))
        target = scheduler.GetOutputPort("step_length")
    else:
        constant = builder.AddNamedSystem(
            "target_step_length", ConstantVectorSource([scenario.gait.step_length_m])
        )
        builder.Connect(constant.get_output_port(), controller.GetInputPort("step_length"))
    if target is not None:
        builder.Connect(target, controller.GetInputPort("step_length"))
    if simulated:
        builder.Connect(hip_force, station.GetInputPort("hip_force"))

    monitor = builder.AddNamedSystem(
        "walk_monitor",
        WalkMonitor(
            steps=steps if steps is not None else scenario.steps,
            limits=scenario.fall,
            profile=profile,
            check_nonfoot=simulated,
        ),
    )
    builder.Connect(state, monitor.GetInputPort("measured_state"))
    builder.Connect(phase, monitor.GetInputPort("gait_phase"))
    if simulated:
        builder.Connect(
            station.GetOutputPort("nonfoot_contact"), monitor.GetInputPort("nonfoot_contact")
        )
    # One logger, sampled with the controller: the plant's state (14), then
    # everything the controller's tick computed (`compound.OUTPUT_PORTS`).
    logged = builder.AddNamedSystem("logged", Multiplexer([14, compound.OUTPUTS_SIZE]))
    builder.Connect(state, logged.get_input_port(0))
    builder.Connect(controller.GetOutputPort("outputs"), logged.get_input_port(1))
    loggers = {"walk": LogVectorOutput(logged.get_output_port(), builder, control.period_s)}
    loggers["walk"].set_name("log_walk")
    if target is not None:
        loggers["step_length_target"] = LogVectorOutput(target, builder, control.period_s)
        loggers["step_length_target"].set_name("log_step_length_target")
    export_ports(builder, (station, controller), open_inputs)
    diagram = builder.Build()
    diagram.set_name("saurian_walking")
    return WalkingDiagram(diagram, station, controller, monitor, loggers, q0, v0)


def export_ports(builder: DiagramBuilder, systems, open_inputs=()) -> None:
    """Exports every output port of `systems` under its own name, and each
    input port that `open_inputs` names: disconnected from what drives it
    inside, then exported under its name. Raises ValueError for a name that
    is no input of `systems`."""
    inputs = {}
    for system in systems:
        for i in range(system.num_input_ports()):
            inputs.setdefault(system.get_input_port(i).get_name(), system.get_input_port(i))
    unknown = [name for name in open_inputs if name not in inputs]
    if unknown:
        raise ValueError(
            f"open_inputs {unknown}: no such input; the inputs are {', '.join(sorted(inputs))}"
        )
    connections = builder.connection_map()
    for name in open_inputs:
        port = inputs[name]
        source = connections.get((port.get_system(), port.get_index()))
        if source is not None:
            builder.Disconnect(source[0].get_output_port(source[1]), port)
        builder.ExportInput(port, name)
    for system in systems:
        for i in range(system.num_output_ports()):
            builder.ExportOutput(system.get_output_port(i), system.get_output_port(i).get_name())


@dataclasses.dataclass
class WalkResult:
    """Logs and metrics of a walk: what `walk` returns.

    `logs` maps names to arrays with one row per controller sample: `t` (s),
    `hip_xz` (m), `q_T` (rad), `joints` ([h_l, h_r, k_l, k_r], rad),
    `hip_rates` (m/s), `q_T_rate` and `joint_rates` (rad/s), `torques` (N·m),
    `references` (the tracked joint positions, rad), `tracking_error` (q -
    q_d of the joints at each tick, rad), `step_length_reference` (sl_r, m),
    `step_length_target` (sl_d, m), `stance` (0 left, 1 right),
    `step_count`, `last_step` ([t (s), η₁⁻ (kg·m²/s), Θ⁻ (rad), step length
    (m), duration (s)] of the latest exchange), `foot_forces` ((n, 2, 2):
    [F_x, F_z] on [left, right], N; NaN on hardware) and `nonfoot_contact`
    (count). `metrics` is a JSON-ready dict whose keys carry their units:
    `steps`, `fell`, `fall_reason`, `distance_m`, `mean_speed_mps`,
    `mean_step_length_m`, `max_abs_torque_Nm`, `min_normal_force_N`,
    `max_friction_ratio`, `cost_of_transport`, `tracking_error_rms_rad`,
    `realtime_factor`, `step_length_settling` (with a schedule,
    `schedule.settling`'s), ...
    (`closed_loop_stability` is None: `saurian walk` fills it in).
    """

    logs: dict
    metrics: dict


def walking_simulator(
    walking: WalkingDiagram,
    scenario: Scenario,
    *,
    realtime_rate: float | None = None,
) -> Simulator:
    """The walk's Simulator, configured by `scenario.simulator_config` (its
    `target_realtime_rate` unless `realtime_rate` is given), its robot at the
    initial state (not on CAN hardware: the robot is where it is); not
    initialized."""
    simulator = Simulator(walking.diagram)
    config = scenario.simulator_config
    ApplySimulatorConfig(config, simulator)
    if realtime_rate is not None:
        simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    context.SetAccuracy(config.accuracy)
    if not isinstance(scenario.station, CanHardware):
        station_context = walking.station.GetMyMutableContextFromRoot(context)
        set_station_state(
            walking.station, station_context, walking.initial_q, walking.initial_v, stance=0
        )
    return simulator


def walk_time_limit(scenario: Scenario, library, steps: int) -> float:
    """When a walk that stalls (the hip stops moving forward) ends (s)."""
    return 2.0 * steps * library.gait(scenario.gait.step_length_m).period_s + 1.0


def walk(
    *,
    scenario: Scenario,
    steps: int | None = None,
    library=None,
    meshcat=None,
    live_controls: bool = False,
    record_html: Path | None = None,
    realtime_rate: float | None = None,
) -> WalkResult:
    """Walks the scenario; returns a WalkResult (logs and metrics).

    It starts on the initial gait's orbit and ends after `steps` support-leg
    exchanges (default: the scenario's), at a fall or at a stall; it never
    raises for a fall (see `metrics['fell']` and `metrics['fall_reason']`).

    With a `meshcat`, the walk is shown there (with the page's controls if
    `live_controls`) and, with `record_html`, recorded into a standalone page.
    `realtime_rate` paces it (default: `scenario.simulator_config`'s). It
    runs in the world `scenario.station` declares: on `!CanHardware` its
    robot is not set to the initial state (it is where it is) and is stopped
    at the end; `scenario.simulated()` walks a CAN scenario's robot in
    simulation.
    """
    library = library or load_library(scenario.gait.library, scenario.robot)
    steps = steps if steps is not None else scenario.steps
    walking = build_walking_diagram(
        scenario,
        library=library,
        meshcat=meshcat,
        live_controls=live_controls,
        steps=steps,
    )
    simulator = walking_simulator(walking, scenario, realtime_rate=realtime_rate)
    context = simulator.get_mutable_context()
    max_time = walk_time_limit(scenario, library, steps)
    if record_html is not None:
        meshcat.StartRecording()
    simulator.Initialize()
    start = time.perf_counter()
    try:
        status = simulator.AdvanceTo(max_time)
        solver_failure = None
    except RuntimeError as e:  # the contact solver gave up: a violent fall
        if "failed to converge" not in str(e):
            raise
        status, solver_failure = None, str(e).split(".")[0]
    wall = time.perf_counter() - start
    if isinstance(scenario.station, CanHardware):
        # The robot stops with the loop, before the results are computed.
        ended = status.message() if status is not None else ""
        fell = ended.startswith(WalkMonitor.FALL_PREFIX)
        stop_robot(walking.station, ended[len(WalkMonitor.FALL_PREFIX) :] if fell else None)
    if record_html is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        record_html.parent.mkdir(parents=True, exist_ok=True)
        record_html.write_text(meshcat.StaticHtml())
    log = walking.loggers["walk"].FindLog(context)
    if "step_length_target" in walking.loggers:
        targets = walking.loggers["step_length_target"].FindLog(context).data()[0]
    else:
        targets = np.full(log.num_samples(), scenario.gait.step_length_m)
    arrays = _arrays(log.sample_times(), log.data().T, targets, steps)
    completed = int(arrays["step_count"][-1]) if len(arrays["t"]) else 0
    terminated = (
        status is not None
        and status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition
    )
    message = status.message() if terminated else ""
    fall_reason = solver_failure
    stop_reason = None
    if message.startswith(WalkMonitor.FALL_PREFIX):
        fall_reason = message[len(WalkMonitor.FALL_PREFIX) :]
    elif terminated and completed < steps:
        # A system other than the monitor ended the run (the page's Stop
        # button, a hardware safe stop): not a fall, but its reason is kept.
        stop_reason = message
    if fall_reason is None and completed < steps and stop_reason is None:
        fall_reason = f"stopped walking: {completed} of {steps} steps in {max_time:.1f} s"
    metrics = walk_metrics(
        arrays,
        library=library,
        scenario=scenario,
        fall_reason=fall_reason,
        wall_time_s=wall,
        steps=completed,
    )
    metrics["stop_reason"] = stop_reason
    schedule = scenario.gait.step_length_schedule
    # How the measured steps followed each change of the target.
    metrics["step_length_settling"] = (
        settling(step_records(arrays), scenario.gait.step_length_m, schedule) if schedule else None
    )
    metrics["stopped_by_user"] = bool(stop_reason) and MeshcatControls.STOPPED in stop_reason
    metrics.update(stated_figures(arrays, metrics))
    return WalkResult(logs=arrays, metrics=metrics)


# The steps a walk's settled speed leaves out: the first starts on the
# library gait's orbit, not the closed loop's, and the second still carries
# that start.
TRANSIENT_STEPS = 2


def settled_speed(arrays, skip: int = TRANSIENT_STEPS) -> tuple[float, int]:
    """(the hip's mean forward speed (m/s) over the steps after the first
    `skip`, from the `skip`-th exchange to the last; how many steps that is).
    NaN and 0 without such a step."""
    records = step_records(arrays)
    if len(records) <= skip or skip < 1:
        return float("nan"), 0
    t0, t1 = records[skip - 1, 0], records[-1, 0]
    x0, x1 = np.interp([t0, t1], arrays["t"], arrays["hip_xz"][:, 0])
    return float((x1 - x0) / (t1 - t0)), len(records) - skip


def stated_figures(arrays, metrics: dict) -> dict:
    """The figures the summary states beside the means: the settled speed
    (`settled_speed_mps` over `settled_steps`, the first TRANSIENT_STEPS left
    out), the tracking error q - q_d per joint [h_l, h_r, k_l, k_r] in mrad
    (RMS and max, after the first step, as `tracking_error_*_rad`) and
    `command_wall_time_s` (None here: the command fills it in; `wall_time_s`
    and `realtime_factor` are of the simulation loop alone)."""
    speed, settled = settled_speed(arrays)
    return {
        "settled_speed_mps": speed,
        "settled_steps": settled,
        "tracking_error_rms_mrad": [1e3 * e for e in metrics["tracking_error_rms_rad"]],
        "tracking_error_max_mrad": [1e3 * e for e in metrics["tracking_error_max_rad"]],
        "command_wall_time_s": None,
    }


def _arrays(t, data, targets, steps: int) -> dict:
    """The log as named arrays, up to the sample of the `steps`-th exchange
    (`targets`: sl_d at each sample, m)."""
    y, c = data[:, :14], data[:, 14:]
    count = c[:, compound.PHASE][:, 2]
    reached = np.flatnonzero(count >= steps)
    n = reached[0] + 1 if len(reached) else len(t)
    t, y, c, targets = t[:n], y[:n], c[:n], targets[:n]
    return {
        "t": t,
        "hip_xz": y[:, :2],
        "q_T": y[:, 2],
        "joints": y[:, 3:7],
        "hip_rates": y[:, 7:9],
        "q_T_rate": y[:, 9],
        "joint_rates": y[:, 10:14],
        "torques": c[:, compound.ACTUATION],
        "references": c[:, compound.REFERENCES][:, :4],
        "tracking_error": c[:, compound.TRACKING_ERROR],
        "step_length_reference": c[:, compound.SL_R],
        "step_length_target": targets,
        "stance": c[:, compound.PHASE][:, 0],
        "step_count": c[:, compound.PHASE][:, 2],
        "last_step": c[:, compound.LAST_STEP],
        # Not measured on hardware: NaN there.
        "foot_forces": c[:, compound.FOOT_FORCES].reshape(-1, 2, 2),
    }


# The files `saurian walk` writes into its output folder (screenshots only
# with --screenshots): a rerun removes those it does not write again.
OUTPUT_FILES = (
    "metrics.json",
    "log.npz",
    "tracking_and_torques.png",
    "reaction_forces.png",
    "phase_portrait.png",
    "step_lengths.png",
    "run.json",  # the robot and the terrain, for `saurian replay` (`runs.write_run_record`)
    "live_view.png",
    "recording_start.png",
    "recording_later.png",
)


def write_outputs(result: WalkResult, output_dir: Path, scenario: Scenario | None = None) -> None:
    """metrics.json (strict JSON: NaN is null), log.npz and the plots (PNG)
    into output_dir; the plots draw the scenario's limits (or the nominal)."""
    output_dir.mkdir(parents=True, exist_ok=True)
    write_metrics(result, output_dir)
    np.savez_compressed(output_dir / "log.npz", **result.logs)
    walk_plots(result, output_dir, scenario)


def write_metrics(result: WalkResult, output_dir: Path) -> None:
    """metrics.json (strict JSON: NaN is null) into output_dir."""
    (output_dir / "metrics.json").write_text(strict_json(result.metrics, indent=2) + "\n")


def summary_line(m: dict, output: Path) -> str:
    """The one-line summary `saurian walk` prints."""

    def number(key, spec):
        value = m.get(key)
        return "n/a" if value is None or not np.isfinite(value) else format(value, spec)

    stability = m.get("closed_loop_stability") or {}
    eigenvalues = "n/a"
    if stability.get("analysed"):  # as the method resolves them, where it says
        eigenvalues = ", ".join(
            stability.get("eigenvalues_stated")
            or [f"{x:.3g}" for x in stability["closed_loop_eigenvalues_abs"]]
        )
    changes = m.get("step_length_settling") or []
    settled = (
        "; step-length changes "
        + ", ".join(
            f"{c['from_m']:.3f}→{c['to_m']:.3f} m "
            + (f"settled in {c['steps_to_settle']}" if c["steps_to_settle"] else "not settled")
            + (f" (last step {1e3 * c['final_error_m']:+.1f} mm)" if c["steps"] else "")
            for c in changes
        )
        if changes
        else ""
    )
    theirs = m.get("paper")  # the paper's figures, beside ours
    paper = (
        f" (the paper: {theirs['speed_mps']} m/s, C_T {theirs['cost_of_transport']}, |λ(Φ)| "
        + ", ".join(map(str, theirs["closed_loop_eigenvalues_abs"]))
        + ")"
        if theirs
        else ""
    )
    settled_steps = m.get("settled_steps") or 0
    speed = f"{m['mean_speed_mps']:.3f} m/s mean"
    if settled_steps:
        first = m["steps"] - settled_steps + 1
        speed += f", {number('settled_speed_mps', '.3f')} over steps {first}-{m['steps']}"
    rms, top = m.get("tracking_error_rms_mrad") or [], m.get("tracking_error_max_mrad") or []
    tracking = (
        "; tracking error [h_l, h_r, k_l, k_r] RMS "
        + "/".join(f"{e:.2g}" for e in rms)
        + ", max "
        + "/".join(f"{e:.2g}" for e in top)
        + " mrad"
        if rms
        else ""
    )
    command = m.get("command_wall_time_s")
    timing = f"simulation {m['realtime_factor']:.1f}x real time ({m['wall_time_s']:.2f} s)" + (
        f", command {command:.1f} s" if command is not None else ""
    )
    return (
        f"{m['steps']} steps, {m['distance_m']:.2f} m in {m['sim_time_s']:.2f} s "
        f"({speed}, step {m['mean_step_length_m']:.3f} m); "
        f"max |u| {m['max_abs_torque_Nm']:.2f} N·m "
        f"({number('max_abs_torque_after_first_step_Nm', '.2f')} after the first step), "
        f"min F_v {number('min_normal_force_N', '.1f')} N, "
        f"max |F_h/F_v| {number('max_friction_ratio', '.2f')}, "
        f"C_T {number('cost_of_transport', '.3f')}, closed-loop |λ(Φ)| {eigenvalues}{paper}"
        f"{tracking}{settled}; {timing}. Results in {output}/"
    )


def write_screenshots(meshcat, record: Path | None, output: Path) -> None:
    """Pictures of the live view (its final frame, if `meshcat`) and of the
    recording (if `record`) into `output`; a picture that fails is logged."""
    shots = {}
    if meshcat is not None:
        shots[meshcat.web_url()] = {output / "live_view.png": 1500}
    if record is not None:
        shots[record.resolve().as_uri()] = {
            output / "recording_start.png": 800,
            output / "recording_later.png": 2500,
        }
    for url, paths in shots.items():
        for error in screenshots(url, paths):
            log.warning("%s: %s", url, error)
        log.info("screenshots: %s", ", ".join(p.name for p in paths))
