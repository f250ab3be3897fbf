"""The walking diagram and `saurian walk`, the main job.

`build_walking_diagram(scenario)` wires the station to the ImpactDetector,
the TrajectoryGenerator and the GpiController (Fig. 12 of the paper), plus
loggers; `walk(scenario=...)` runs it from the gait's fixed point until the
requested number of support-leg exchanges or a fall, and returns a
`WalkResult` (logs and metrics) that `write_outputs` saves with plots.
"""

import dataclasses
import json
import logging
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    Simulator,
    SimulatorConfig,
    SimulatorStatus,
)
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput

from saurian_drake.analysis import walk_metrics
from saurian_drake.control.gpi import GpiController
from saurian_drake.control.impact import ImpactDetector
from saurian_drake.control.trajectory import TrajectoryGenerator
from saurian_drake.disturbances import DisturbanceSource
from saurian_drake.dynamics import pinned_model
from saurian_drake.errors import ScenarioError
from saurian_drake.gaits.library import load_library
from saurian_drake.gaits.zero_dynamics import HybridZeroDynamics, post_impact_state
from saurian_drake.scenario import Scenario, load_scenario
from saurian_drake.station import MakeSaurianStation, set_station_state
from saurian_drake.terrain import make_profile
from saurian_drake.visualization import MeshcatControls

log = logging.getLogger(__name__)

DEFAULT_SCENARIO = Path(__file__).resolve().parent.parent / "diagrams" / "walk.yaml"


def initial_walking_state(scenario: Scenario, library):
    """Station-order (q, v) just after an impact on the initial gait's orbit.

    The left leg is in support, its foot at x = 0 on the ground.
    """
    gait = library.gait(scenario.gait.initial_step_length_m)
    model = pinned_model(scenario.controller.internal_model)
    hzd = HybridZeroDynamics(gait.constraints, model)
    q_s, v_s, _ = post_impact_state(hzd, gait.fixed_point)
    ground = make_profile(scenario.terrain).height(0.0)
    return model.full_state(q_s, v_s, stance=0, stance_foot=(0.0, ground))


@dataclasses.dataclass
class WalkingDiagram:
    diagram: object
    station: object
    loggers: dict
    initial_q: np.ndarray
    initial_v: np.ndarray


def build_walking_diagram(
    scenario: Scenario,
    *,
    library=None,
    meshcat=None,
    live_controls: bool = False,
    hardware: bool = False,
) -> WalkingDiagram:
    """The station and the compound controller, wired as in Fig. 12.

    The target step length is the scenario's constant or, with a `meshcat`
    and `live_controls`, the page's slider (which also has push and stop
    buttons). With `hardware`, the station is the CAN hardware branch: the
    controller is the same, the detector then works from kinematics alone (no
    foot forces are measured) and nothing pushes the hip.
    """
    library = library or load_library()
    lo, hi = library.surfaces.step_length_range_m
    for name in ("step_length_m", "initial_step_length_m"):
        value = getattr(scenario.gait, name)
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise ScenarioError(
                f"field 'gait.{name}': {value} m is outside the gait library's range [{lo}, {hi}] m"
            )
    builder = DiagramBuilder()
    station = builder.AddNamedSystem(
        "station", MakeSaurianStation(scenario, meshcat, hardware=hardware)
    )
    control = scenario.controller
    q0, v0 = initial_walking_state(scenario, library)
    try:
        controller = GpiController(
            roots=control.roots,
            period_s=control.period_s,
            internal_model=control.internal_model,
            torque_limit_Nm=control.torque_limit_Nm,
        )
    except ValueError as e:
        raise ScenarioError(f"field 'controller.roots': {e}") from None
    builder.AddNamedSystem("gpi_controller", controller)
    detector = builder.AddNamedSystem(
        "impact_detector",
        ImpactDetector(
            period_s=control.period_s,
            config=scenario.gait.detector,
            internal_model=control.internal_model,
        ),
    )
    generator = builder.AddNamedSystem(
        "trajectory_generator",
        TrajectoryGenerator(
            library,
            period_s=control.period_s,
            config=scenario.gait.trajectory,
            internal_model=control.internal_model,
            initial_state=np.concatenate([q0, v0]),
            initial_step_length_m=scenario.gait.initial_step_length_m,
        ),
    )
    state = station.GetOutputPort("measured_state")
    for system in (detector, generator, controller):
        builder.Connect(state, system.GetInputPort("measured_state"))
    simulated = station.HasOutputPort("contact_forces")
    if simulated:
        builder.Connect(
            station.GetOutputPort("contact_forces"), detector.GetInputPort("contact_forces")
        )
    phase = detector.GetOutputPort("gait_phase")
    builder.Connect(phase, generator.GetInputPort("gait_phase"))
    builder.Connect(phase, controller.GetInputPort("gait_phase"))
    builder.Connect(generator.GetOutputPort("references"), controller.GetInputPort("references"))
    disturbances = builder.AddNamedSystem(
        "disturbances", DisturbanceSource(scenario.disturbances, control.period_s)
    )
    builder.Connect(phase, disturbances.GetInputPort("gait_phase"))
    # Disturbance torques add to the motor torques (Sec. 6.3).
    torques = builder.AddNamedSystem("applied_torques", Adder(2, 4))
    builder.Connect(controller.GetOutputPort("actuation"), torques.get_input_port(0))
    builder.Connect(disturbances.GetOutputPort("joint_torques"), torques.get_input_port(1))
    builder.Connect(torques.get_output_port(), station.GetInputPort("actuation"))
    if meshcat is not None and live_controls:
        controls = builder.AddNamedSystem(
            "meshcat_controls",
            MeshcatControls(
                meshcat, step_length_m=scenario.gait.step_length_m, step_length_range_m=(lo, hi)
            ),
        )
        builder.Connect(
            controls.GetOutputPort("step_length"), generator.GetInputPort("step_length")
        )
    else:
        controls = None
        target = builder.AddNamedSystem(
            "target_step_length", ConstantVectorSource([scenario.gait.step_length_m])
        )
        builder.Connect(target.get_output_port(), generator.GetInputPort("step_length"))
    if simulated:
        builder.Connect(disturbances.GetOutputPort("hip_force"), station.GetInputPort("hip_force"))
    if controls is not None:
        builder.Connect(controls.GetOutputPort("push"), disturbances.GetInputPort("push"))

    period = control.period_s
    ports = {
        "state": state,
        "torques": controller.GetOutputPort("actuation"),
        "references": controller.GetOutputPort("tracked_position"),
        "step_length_reference": generator.GetOutputPort("step_length_reference"),
        # The live phase: consistent with the logged (post-update) state.
        "gait_phase": phase,
        "last_step": detector.GetOutputPort("last_step"),
    }
    if simulated:
        ports["foot_forces"] = station.GetOutputPort("contact_forces")
        ports["nonfoot_contact"] = station.GetOutputPort("nonfoot_contact")
    loggers = {k: LogVectorOutput(p, builder, period) for k, p in ports.items()}
    for name, logger in loggers.items():
        logger.set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name("saurian_walking")
    return WalkingDiagram(diagram, station, loggers, q0, v0)


@dataclasses.dataclass
class WalkResult:
    """Logs (arrays, one row per controller sample) and metrics of a walk."""

    logs: dict
    metrics: dict


class _Monitor:
    """Ends the walk after the requested exchanges, or at a fall."""

    def __init__(self, walking: WalkingDiagram, scenario: Scenario, steps: int):
        self._root = walking.diagram
        self._station = walking.station
        self._detector = walking.diagram.GetSubsystemByName("impact_detector")
        self._profile = make_profile(scenario.terrain)
        self._limits = scenario.fall
        self._steps = steps
        self.fall_reason = None
        self.completed = 0

    def __call__(self, root_context):
        station_context = self._station.GetMyContextFromRoot(root_context)
        y = self._station.GetOutputPort("measured_state").Eval(station_context)
        hip_height = y[1] - self._profile.height(y[0])
        if not np.all(np.isfinite(y)):
            self.fall_reason = "the simulation diverged (non-finite state)"
        elif hip_height < self._limits.min_hip_height_m:
            self.fall_reason = f"hip {hip_height:.3f} m above the ground, below the limit"
        elif abs(y[2]) > self._limits.max_torso_pitch_rad:
            self.fall_reason = f"torso pitch {y[2]:.2f} rad beyond the limit"
        elif (
            self._station.HasOutputPort("nonfoot_contact")
            and self._station.GetOutputPort("nonfoot_contact").Eval(station_context)[0] > 0
        ):
            self.fall_reason = "a link other than a foot touched the ground"
        if self.fall_reason is not None:
            return EventStatus.ReachedTermination(self._station, self.fall_reason)
        detector_context = self._detector.GetMyContextFromRoot(root_context)
        self.completed = self._detector.latched_step_count(detector_context)
        if self.completed >= self._steps:
            return EventStatus.ReachedTermination(self._detector, "steps done")
        return EventStatus.DidNothing()


def walk(
    *,
    scenario: Scenario,
    steps: int | None = None,
    library=None,
    meshcat=None,
    live_controls: bool = False,
    record_html: Path | None = None,
    realtime_rate: float = 0.0,
    hardware: bool = False,
) -> WalkResult:
    """Walks the scenario; never raises for a fall (see `metrics['fell']`).

    With a `meshcat`, the walk is shown there (with the page's controls if
    `live_controls`) and, with `record_html`, recorded into a standalone page.
    With `hardware`, the station is the CAN branch (see build_walking_diagram);
    its robot is not set to the initial state (it is where it is).
    """
    library = library or load_library()
    steps = steps if steps is not None else scenario.steps
    walking = build_walking_diagram(
        scenario, library=library, meshcat=meshcat, live_controls=live_controls, hardware=hardware
    )
    simulator = Simulator(walking.diagram)
    if walking.diagram.CreateDefaultContext().num_continuous_states():
        # The rigid model: error-controlled integration between events.
        ApplySimulatorConfig(
            SimulatorConfig(
                integration_scheme="runge_kutta3",
                accuracy=1e-6,
                max_step_size=scenario.controller.period_s,
            ),
            simulator,
        )
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    context.SetAccuracy(1e-6)
    if not hardware:
        station_context = walking.station.GetMyMutableContextFromRoot(context)
        set_station_state(
            walking.station, station_context, walking.initial_q, walking.initial_v, stance=0
        )
    monitor = _Monitor(walking, scenario, steps)
    simulator.set_monitor(monitor)
    # A walk that stalls (the hip stops moving forward) ends by time.
    nominal_period = library.gait(scenario.gait.step_length_m).period_s
    max_time = 2.0 * steps * nominal_period + 1.0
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
    if hardware:  # the robot stops with the loop, before the results are computed
        from saurian_drake.hardware.station import stop_robot

        stop_robot(walking.station, monitor.fall_reason)
    if record_html is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        record_html.parent.mkdir(parents=True, exist_ok=True)
        record_html.write_text(meshcat.StaticHtml())
    logs = {
        k: (v.FindLog(context).sample_times(), v.FindLog(context).data().T)
        for k, v in walking.loggers.items()
    }
    fall_reason = monitor.fall_reason or solver_failure
    completed = monitor.completed
    # A system other than the monitor ended the run (the page's Stop button,
    # a hardware safe stop): not a fall, but its reason is kept.
    ended_by_system = (
        status is not None
        and status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition
        and fall_reason is None
        and completed < steps
    )
    stop_reason = status.message() if ended_by_system else None
    if fall_reason is None and completed < steps and not ended_by_system:
        fall_reason = f"stopped walking: {completed} of {steps} steps in {max_time:.1f} s"
    arrays = _arrays(logs)
    metrics = walk_metrics(
        arrays,
        library=library,
        scenario=scenario,
        fall_reason=fall_reason,
        wall_time_s=wall,
        steps=completed,
    )
    metrics["stop_reason"] = stop_reason
    metrics["stopped_by_user"] = bool(stop_reason) and MeshcatControls.STOPPED in stop_reason
    return WalkResult(logs=arrays, metrics=metrics)


def _arrays(logs) -> dict:
    t, y = logs["state"]
    n = len(t)

    def data(name):
        return logs[name][1][:n]

    return {
        "t": t,
        "hip_xz": y[:, :2],
        "q_T": y[:, 2],
        "joints": y[:, 3:7],
        "hip_rates": y[:, 7:9],
        "q_T_rate": y[:, 9],
        "joint_rates": y[:, 10:14],
        "torques": data("torques"),
        "references": data("references"),
        "step_length_reference": data("step_length_reference")[:, 0],
        "stance": data("gait_phase")[:, 0],
        "step_count": data("gait_phase")[:, 2],
        "last_step": data("last_step"),
        # Not measured on hardware: NaN there.
        "foot_forces": (
            data("foot_forces").reshape(-1, 2, 2)
            if "foot_forces" in logs
            else np.full((n, 2, 2), np.nan)
        ),
        "nonfoot_contact": (
            data("nonfoot_contact")[:, 0] if "nonfoot_contact" in logs else np.zeros(n)
        ),
    }


def write_outputs(result: WalkResult, output_dir: Path) -> None:
    """metrics.json, log.npz and the plots (PNG) into output_dir."""
    from saurian_drake.plots import walk_plots

    output_dir.mkdir(parents=True, exist_ok=True)
    (output_dir / "metrics.json").write_text(json.dumps(result.metrics, indent=2) + "\n")
    np.savez_compressed(output_dir / "log.npz", **result.logs)
    walk_plots(result, output_dir)


def _run(args) -> int:
    scenario = load_scenario(args.scenario)
    output = Path(args.output)
    log.info("walking %s (%s steps) -> %s", args.scenario, args.steps or scenario.steps, output)
    meshcat = None
    if args.meshcat or args.record:
        from saurian_drake.visualization import make_meshcat

        meshcat = make_meshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    result = walk(
        scenario=scenario,
        steps=args.steps,
        meshcat=meshcat,
        live_controls=args.meshcat,
        realtime_rate=args.realtime,
        record_html=Path(args.record) if args.record else None,
    )
    write_outputs(result, output)
    if args.screenshots:
        _screenshots(meshcat, args, output)
    m = result.metrics
    if m["fell"]:
        log.error("fell after %d steps: %s", m["steps"], m["fall_reason"])
    print(
        f"{m['steps']} steps, {m['distance_m']:.2f} m in {m['sim_time_s']:.2f} s "
        f"({m['mean_speed_mps']:.3f} m/s, step {m['mean_step_length_m']:.3f} m); "
        f"max |u| {m['max_abs_torque_Nm']:.2f} N·m, min F_v "
        f"{m['min_normal_force_N']:.1f} N, max |F_h/F_v| {m['max_friction_ratio']:.2f}, "
        f"C_T {m['cost_of_transport']:.3f}, |λ(Φ)| "
        f"{', '.join(f'{x:.3f}' for x in m['poincare_eigenvalues_abs'])}; "
        f"{m['realtime_factor']:.1f}x real time. Results in {output}/"
    )
    return 1 if m["fell"] else 0


def _screenshots(meshcat, args, output: Path) -> None:
    """Pictures of the live view (its final frame) and of the recording."""
    from saurian_drake.browser import screenshots

    shots = {}
    if meshcat is not None:
        shots[meshcat.web_url()] = {output / "live_view.png": 1500}
    if args.record:
        shots[Path(args.record).resolve().as_uri()] = {
            output / "recording_start.png": 800,
            output / "recording_later.png": 2500,
        }
    for url, paths in shots.items():
        for error in screenshots(url, paths):
            log.warning("%s: %s", url, error)
        log.info("screenshots: %s", ", ".join(str(p) for p in paths))


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "walk",
        help="walk a scenario with the compound controller (the main job)",
        description=(
            "Simulate the robot walking under the GPI controller and the "
            "adaptive trajectory generator, starting on the gait's periodic "
            "orbit, until it has taken the requested steps or falls. Writes "
            "metrics.json, log.npz and plots into the output folder; exits "
            "with 1 after a fall."
        ),
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default=str(DEFAULT_SCENARIO),
        help="scenario YAML (default: diagrams/walk.yaml, flat ground)",
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        metavar="N",
        help="support-leg exchanges to take (default: the scenario's, 20)",
    )
    parser.add_argument(
        "--output",
        default="results/walk",
        metavar="DIR",
        help="folder for the results (default: results/walk)",
    )
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="show the walk in Meshcat (prints the localhost URL), with a "
        "step-length slider, a push button and a stop button",
    )
    parser.add_argument(
        "--realtime",
        type=float,
        default=0.0,
        metavar="RATE",
        help="pace the simulation at RATE x real time (default: as fast as possible)",
    )
    parser.add_argument(
        "--screenshots",
        action="store_true",
        help="save PNG screenshots of the live view and the recording into the output "
        "folder (needs Chromium and playwright)",
    )
    parser.add_argument(
        "--record",
        metavar="FILE.html",
        help="write a standalone page that replays the walk offline",
    )
    parser.set_defaults(func=_run)
