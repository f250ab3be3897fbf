"""`saurian bench`: what our LeafSystems cost, measured in one run.

- `walk_realtime_factor`: the full walking diagram (station, detector,
  generator, GPI controller, loggers) over a walk of the given steps;
- `plant_only_realtime_factor`: the bare station with zero torque over the
  same simulated time, from the same initial state;
- `overhead_ratio`: their ratio (the cost of our systems; goal <= 1.3);
- `tick_us_median`, `tick_us_p99`: the time of one control tick (the
  detector's, generator's and controller's updates and the outputs they
  read) replayed on states recorded during the walk.
"""

import json
import logging
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from saurian_drake.analysis import station_states
from saurian_drake.gaits.library import load_library
from saurian_drake.scenario import load_scenario
from saurian_drake.station import MakeSaurianStation, set_station_state
from saurian_drake.walk import DEFAULT_SCENARIO, build_walking_diagram, walk

log = logging.getLogger(__name__)


def _plant_only_rtf(scenario, q0, v0, duration_s) -> float:
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeSaurianStation(scenario))
    for name, size in (("actuation", 4), ("hip_force", 2)):
        source = builder.AddSystem(ConstantVectorSource(np.zeros(size)))
        builder.Connect(source.get_output_port(), station.GetInputPort(name))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    set_station_state(station, station.GetMyMutableContextFromRoot(context), q0, v0)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    return duration_s / (time.perf_counter() - start)


def _tick_times_us(scenario, library, logs, samples: int) -> np.ndarray:
    """One control tick, replayed on recorded states (µs per tick)."""
    walking = build_walking_diagram(scenario, library=library)
    diagram = walking.diagram
    names = ("impact_detector", "trajectory_generator", "gpi_controller")
    systems = [diagram.GetSubsystemByName(n) for n in names]
    context = diagram.CreateDefaultContext()
    station = walking.station
    rows = np.linspace(0, len(logs["t"]) - 1, min(samples, len(logs["t"]))).astype(int)
    contexts = [system.GetMyMutableContextFromRoot(context) for system in systems]
    times = []
    states = station_states(logs)
    for i in rows:
        context.SetTime(logs["t"][i])
        set_station_state(
            station, station.GetMyMutableContextFromRoot(context), states[i, :7], states[i, 7:]
        )
        start = time.perf_counter()
        for system, sub in zip(systems, contexts):
            system.EvalUniquePeriodicDiscreteUpdate(sub)
        times.append(time.perf_counter() - start)
    return 1e6 * np.array(times)


def bench(scenario_path=DEFAULT_SCENARIO, steps: int = 10, samples: int = 2000) -> dict:
    scenario = load_scenario(scenario_path)
    library = load_library()
    result = walk(scenario=scenario, steps=steps, library=library)
    m = result.metrics
    walking = build_walking_diagram(scenario, library=library)
    plant_rtf = _plant_only_rtf(scenario, walking.initial_q, walking.initial_v, m["sim_time_s"])
    ticks = _tick_times_us(scenario, library, result.logs, samples)
    return {
        "scenario": str(scenario_path),
        "steps": m["steps"],
        "sim_time_s": m["sim_time_s"],
        "walk_realtime_factor": m["realtime_factor"],
        "plant_only_realtime_factor": plant_rtf,
        "overhead_ratio": plant_rtf / m["realtime_factor"],
        "tick_us_median": float(np.median(ticks)),
        "tick_us_p99": float(np.percentile(ticks, 99)),
    }


def _run(args) -> int:
    figures = bench(args.scenario, args.steps)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        for key, value in figures.items():
            print(f"{key:28s} {value:.3f}" if isinstance(value, float) else f"{key:28s} {value}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="measure the cost of the walking diagram against the bare plant",
        description=__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default=str(DEFAULT_SCENARIO),
        help="walking scenario (default: diagrams/walk.yaml)",
    )
    parser.add_argument("--steps", type=int, default=10, help="steps of the measured walk")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.set_defaults(func=_run)
