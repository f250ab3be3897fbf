"""What our systems cost, measured in one run (`saurian bench`).

- `walk_realtime_factor`: the full walking diagram (station, compound
  controller, monitor, loggers) over a walk of the given steps (its fastest
  run);
- `plant_only_realtime_factor`: the bare station with zero torque over the
  same simulated time, from the same initial state (its fastest run);
- `overhead_ratio`: their ratio of wall-clock times, the cost of our
  systems (goal <= 1.5): the median of `--repeats` runs
  (`overhead_ratio_each_run`), in each of which the walk and the bare
  station advance in turn by 50 ms of simulated time, so that both see the
  same machine (a shared machine's speed drifts by tens of % within
  seconds: runs one after the other gave pairs from 1.03 to 2.35);
- `plant_step_us`: the bare station's µs per 1 ms step (its fastest run);
- `tick_us_median`, `tick_us_p99`, `tick_us_max`: one control tick (the
  controller's whole discrete update), timed where the simulator calls it,
  over every tick of a second walk; `tick_us_exchange_max` the slowest tick
  of a support-leg exchange (impact map and reset law);
- `tick_per_plant_step`: tick median / plant_step_us (goal <= 0.5);
- `tick_us_parts`: the compiled parts of a tick, each timed alone from
  Python (so with the ~0.3 µs of a call): kernels (mass and bias terms),
  detector, generator, controller (with the Θ̈ of the feed-forward);
- `compile_s`: generating and compiling the kernels and the tick in a fresh
  process, cold (empty caches) and cached.

The ratios are the figures to compare across machines.

With `--hardware` it measures the hardware loop by the wall clock instead
(saurian_drake/experiments/realtime_bench.py): the CAN station held at 1 kHz
against the emulator's process, and the time from each fault of the
table in docs/hardware.md to the last "exit motor mode" (goal <= 20 ms); run it on a
quiet machine.
"""

import datetime
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator, SimulatorStatus
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from saurian_drake.experiments.analysis import station_states
from saurian_drake.experiments.walk import (
    DEFAULT_SCENARIO,
    build_walking_diagram,
    walk,
    walk_time_limit,
    walking_simulator,
)
from saurian_drake.gaits.library import load_library
from saurian_drake.model import kernels
from saurian_drake.model.jit import as_record
from saurian_drake.model.pinned import (
    foot_forces,
    pinned_mass_gravity,
    role_values,
    theta_joint_acceleration,
    theta_rate,
)
from saurian_drake.systems.control import compound
from saurian_drake.systems.control.compound import ControlTick
from saurian_drake.systems.control.gpi import COMPENSATOR_ROWS, gpi_design, gpi_torques
from saurian_drake.systems.control.impact import landed
from saurian_drake.systems.control.trajectory import SurfaceArrays, references
from saurian_drake.systems.scenario import load_scenario
from saurian_drake.systems.station import MakeSaurianStation, set_station_state

# How far the walk and the bare station advance in turn (s of simulated time).
_SLICE_S = 0.05

# Run in a fresh interpreter to time a first compilation (argv[1]: the robot).
_COMPILE_SCRIPT = """
import sys, time
start = time.perf_counter()
import numpy as np
from saurian_drake.systems.control.compound import CompoundController
from saurian_drake.gaits.library import load_library
from saurian_drake.model import kernels
library = load_library(robot=sys.argv[1])
dut = CompoundController(library, model_kernels=kernels.load_kernels(sys.argv[1]))
context = dut.CreateDefaultContext()
dut.GetInputPort("measured_state").FixValue(context, np.zeros(14))
dut.GetInputPort("step_length").FixValue(context, [library.gaits[0].step_length_m])
tick = dut.GetSubsystemByName("detector_generator_gpi")
tick.EvalUniquePeriodicDiscreteUpdate(tick.GetMyContextFromRoot(context))
print(time.perf_counter() - start)
"""


def _bare_station_simulator(scenario, q0, v0) -> Simulator:
    """The bare station with zero torque and no hip force, at (q0, v0)."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeSaurianStation(scenario))
    for name, size in (("actuation", 4), ("hip_force", 2)):
        source = builder.AddSystem(ConstantVectorSource(np.zeros(size)))
        builder.Connect(source.get_output_port(), station.GetInputPort(name))
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    set_station_state(station, station.GetMyMutableContextFromRoot(context), q0, v0)
    return simulator


def _interleaved_seconds(scenario, library, steps: int) -> tuple[float, float, float]:
    """A walk and the bare station from the same initial state, advanced in
    turn by `_SLICE_S` of simulated time until the walk ends: the wall-clock
    seconds of each and the simulated time (s)."""
    walking = build_walking_diagram(scenario, library=library, steps=steps)
    walk_sim = walking_simulator(walking, scenario)
    bare_sim = _bare_station_simulator(scenario, walking.initial_q, walking.initial_v)
    walk_sim.Initialize()
    bare_sim.Initialize()
    end = walk_time_limit(scenario, library, steps)
    walk_s = bare_s = 0.0
    t = 0.0
    while t < end:
        target = min(t + _SLICE_S, end)
        start = time.perf_counter()
        status = walk_sim.AdvanceTo(target)
        middle = time.perf_counter()
        t = walk_sim.get_context().get_time()  # earlier if the walk ended
        bare_sim.AdvanceTo(t)
        walk_s += middle - start
        bare_s += time.perf_counter() - middle
        if status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition:
            break
    return walk_s, bare_s, t


def _replayed_rows(logs, samples: int) -> np.ndarray:
    return np.linspace(0, len(logs["t"]) - 1, min(samples, len(logs["t"]))).astype(int)


def _tick_times_us(scenario, library, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Every control tick of a walk, timed where the simulator calls it (µs),
    and whether each was a support-leg exchange (the reset law's tick)."""
    times, exchanges = [], []
    update = ControlTick._update

    def timed(self, context, discrete_state):
        before = context.get_discrete_state(0).get_value()[compound.PHASE][2]
        start = time.perf_counter()
        status = update(self, context, discrete_state)
        times.append(time.perf_counter() - start)
        exchanges.append(discrete_state.get_value(0)[compound.PHASE][2] != before)
        return status

    ControlTick._update = timed  # before the walk's systems bind it
    try:
        walk(scenario=scenario, steps=steps, library=library)
    finally:
        ControlTick._update = update
    return 1e6 * np.array(times), np.array(exchanges)


def _median_us(function, arguments, rows) -> float:
    times = []
    for args in (arguments(i) for i in rows):
        start = time.perf_counter()
        function(*args)
        times.append(time.perf_counter() - start)
    return float(1e6 * np.median(times))


def _tick_parts_us(scenario, library, logs, samples: int) -> dict:
    """Each compiled part of the tick alone, on the recorded states (µs)."""
    module = kernels.load_kernels(scenario.robot)
    p = kernels.parameter_vector(scenario.controller.internal_model)
    states = station_states(logs)
    rows = _replayed_rows(logs, samples)
    terms = np.empty((len(states), kernels.TERMS_SIZE))
    bias = np.empty((len(states), kernels.BIAS_SIZE))
    for i in rows:
        module.mass_terms(states[i, :7], p, terms[i])
        module.bias_terms(states[i, :7], states[i, 7:], p, bias[i])
    stance = logs["stance"].round().astype(int)
    forces = logs["foot_forces"].reshape(-1, 4)
    detector = as_record(scenario.gait.detector)
    surfaces = SurfaceArrays.from_surfaces(library.surfaces)
    trajectory = scenario.gait.trajectory
    generator = as_record(trajectory)
    design = gpi_design(scenario.controller.roots, scenario.controller.period_s,
                        scenario.controller.period_s)  # fmt: skip
    segments = np.array([[-1e3, 0.0, 1e3, 0.0]])
    tau_c = np.zeros(7)
    period, limit = scenario.controller.period_s, scenario.controller.torque_limit_Nm

    def detect(i):
        foot_forces(terms[i], states[i, :2], tau_c, 0.008, 0.008, segments)
        return landed(detector, 1.0, 0.0, stance[i], terms[i], states[i], forces[i], True)

    def generate(i):
        theta, theta_dot = theta_rate(terms[i], stance[i], states[i, 7:])
        q = role_values(states[i, :7], stance[i])[:4]
        return references(
            surfaces.coefficients, surfaces.scales, surfaces.theta_range, generator, theta,
            theta_dot, 0.15, 0.15, 0.1, q, np.zeros(4),
        )  # fmt: skip

    def control(i):
        D, G = pinned_mass_gravity(terms[i], stance[i])
        q = role_values(states[i, :7], stance[i])[:4]
        row = theta_joint_acceleration(terms[i], bias[i], stance[i], states[i, 7:], D, G)
        return gpi_torques(design, period, limit, np.zeros((COMPENSATOR_ROWS, 4)), q, q,
                           np.zeros(4), np.ones(4), row, D, G)  # fmt: skip

    def model(i):
        module.mass_terms(states[i, :7], p, terms[i])
        module.bias_terms(states[i, :7], states[i, 7:], p, bias[i])

    parts = {"kernels": (model, lambda i: (i,))}
    parts["detector"] = (detect, lambda i: (i,))
    parts["generator"] = (generate, lambda i: (i,))
    parts["controller"] = (control, lambda i: (i,))
    for function, arguments in parts.values():  # compile before timing
        function(*arguments(0))
    return {name: _median_us(f, a, rows) for name, (f, a) in parts.items()}


def _compile_seconds(robot: str) -> dict:
    """First construction and tick in a fresh process, cold then cached (s)."""
    with tempfile.TemporaryDirectory() as folder:
        env = dict(os.environ, SAURIAN_CACHE_DIR=folder)
        figures = {}
        for name in ("cold", "cached"):
            run = subprocess.run(
                [sys.executable, "-c", _COMPILE_SCRIPT, robot],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            figures[name] = float(run.stdout.split()[-1])
    return figures


def bench(
    scenario_path=DEFAULT_SCENARIO, steps: int = 10, samples: int = 2000, repeats: int = 3
) -> dict:
    scenario = load_scenario(scenario_path)
    library = load_library(scenario.gait.library, scenario.robot)
    result = walk(scenario=scenario, steps=steps, library=library)  # metrics, logs, warm-up
    m = result.metrics
    runs = [_interleaved_seconds(scenario, library, steps) for _ in range(repeats)]
    ratios = [walk_s / bare_s for walk_s, bare_s, _ in runs]
    ticks, exchanges = _tick_times_us(scenario, library, steps)
    plant_step_us = 1e6 * scenario.plant_config.time_step * min(b / t for _, b, t in runs)
    return {
        "scenario": str(scenario_path),
        "steps": m["steps"],
        "sim_time_s": m["sim_time_s"],
        "repeats": repeats,
        "walk_realtime_factor": max(t / w for w, _, t in runs),
        "plant_only_realtime_factor": max(t / b for _, b, t in runs),
        "overhead_ratio": float(np.median(ratios)),
        "overhead_ratio_each_run": ratios,
        "plant_step_us": plant_step_us,
        "tick_us_median": float(np.median(ticks)),
        "tick_us_p99": float(np.percentile(ticks, 99)),
        "tick_us_max": float(ticks.max()),
        "tick_us_exchange_max": float(ticks[exchanges].max()),
        "tick_per_plant_step": float(np.median(ticks)) / plant_step_us,
        "tick_us_parts": _tick_parts_us(scenario, library, result.logs, samples),
        "compile_s": _compile_seconds(scenario.robot),
    }


# ---- the performance page's table (`--markdown FILE`) ---------------------------


def _git(folder: Path, *arguments: str) -> str:
    return subprocess.run(
        ["git", *arguments], cwd=folder, capture_output=True, text=True, check=True
    ).stdout.strip()


def commit_id(folder: Path = Path(__file__).resolve().parent) -> str:
    """The short commit of the checkout holding this package, "+ changes"
    when tracked files differ from it; "unknown" outside a git checkout."""
    try:
        commit = _git(folder, "rev-parse", "--short", "HEAD")
        changed = _git(folder, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"{commit} + changes" if changed else commit


def machine_description() -> str:
    """The machine, as a person compares two: CPU model, cores, OS, Python."""
    cpu = platform.processor() or platform.machine()
    try:  # Linux names the model; platform.processor() often gives only "x86_64"
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    u = platform.uname()
    return (
        f"{cpu}, {os.cpu_count()} CPUs, {u.system} {u.release} ({u.machine}), "
        f"Python {platform.python_version()}"
    )


def markdown_table(figures: dict, *, command: str, commit: str, date: str, machine: str) -> str:
    """`bench`'s figures as one Markdown table, stamped with the command that
    measured them, the commit, the date and the machine. Returns the text."""
    f = figures
    step = f["plant_step_us"]
    parts = f["tick_us_parts"]
    compile_s = f["compile_s"]
    rows = [
        (
            "`overhead_ratio`: walk / bare station, median of the runs in turn",
            f"{f['overhead_ratio']:.2f}",
            "≤ 1.5",
        ),
        ("the same, each run", ", ".join(f"{r:.2f}" for r in f["overhead_ratio_each_run"]), ""),
        (
            "`tick_per_plant_step`: tick median / bare station step",
            f"{f['tick_per_plant_step']:.2f} ({f['tick_us_median']:.1f} µs / {step:.1f} µs)",
            "≤ 0.5",
        ),
        (
            "tick p99, in bare station steps",
            f"{f['tick_us_p99'] / step:.2f} ({f['tick_us_p99']:.1f} µs)",
            "≤ 1.0",
        ),
        (
            "slowest tick, and slowest exchange tick (impact map, reset law)",
            f"{f['tick_us_max']:.0f} µs, {f['tick_us_exchange_max']:.0f} µs",
            "within the 1 ms period",
        ),
        (
            "the tick's compiled parts alone (µs)",
            ", ".join(f"{k} {v:.1f}" for k, v in parts.items()),
            "",
        ),
        ("walk, × real time (its fastest run)", f"{f['walk_realtime_factor']:.1f}", ""),
        (
            "bare station, × real time (its fastest run)",
            f"{f['plant_only_realtime_factor']:.1f}",
            "",
        ),
        (
            "`compile_s`: cold / cached",
            f"{compile_s['cold']:.1f} s / {compile_s['cached']:.1f} s",
            "≤ 15 s cold",
        ),
    ]
    lines = [
        f"Measured by `{command}` ({f['steps']} steps, {f['sim_time_s']:.2f} s simulated, "
        f"{f['repeats']} runs in turn) on commit {commit}, {date}, on {machine}.",
        "",
        "| figure | measured | goal |",
        "| --- | --- | --- |",
        *[f"| {a} | {b} | {c} |" for a, b, c in rows],
    ]
    return "\n".join(lines) + "\n"


def write_markdown(figures: dict, path, command: str) -> Path:
    """Writes `markdown_table` of the figures, stamped with this checkout's
    commit, today's date and this machine, to path. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    load = ""
    if hasattr(os, "getloadavg"):
        load = f" (load average {os.getloadavg()[0]:.2f} when it ended)"
    text = markdown_table(
        figures,
        command=command,
        commit=commit_id(),
        date=datetime.date.today().isoformat(),
        machine=machine_description() + load,
    )
    path.write_text(text)
    return path
