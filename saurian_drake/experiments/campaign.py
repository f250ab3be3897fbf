"""`saurian campaign`: robustness limits, searched rather than guessed.

A campaign spec names a base scenario and the scenario fields to sweep or to
bisect. Every run is a walk judged by the same criterion (`passed`: no fall
over the steps and, after the first step, the stance normal force > 0 and
friction ratio <= 0.95 μ in single support, and every touchdown's impulse
ratio <= 0.95 μ). A bisection starts from a value that
passes and searches toward `limit`, halving the bracket until it is narrower
than `tolerance`; it reports the largest value that passed. A sweep or a
bisection may hold other fields at fixed values for its runs (`holding:`,
e.g. a push while the step height is searched). See
`diagrams/campaigns/*.yaml`.

Runs are pure functions of (scenario, overrides, steps), so results do not
depend on the engine: in this process, in worker processes (default), or on
a Dask distributed cluster (`--scheduler tcp://host:port`).
"""

import concurrent.futures
import contextlib
import csv
import dataclasses
import json
import logging
import os
import re
import typing
from pathlib import Path

import numpy as np
from tqdm import tqdm

from saurian_drake.errors import ScenarioError
from saurian_drake.experiments.analysis import FRICTION_MARGIN, step_records
from saurian_drake.experiments.outputs import strict_json
from saurian_drake.experiments.plots import envelope_figure
from saurian_drake.experiments.walk import walk
from saurian_drake.systems.fields import positive
from saurian_drake.systems.scenario import load_scenario

log = logging.getLogger(__name__)


@dataclasses.dataclass
class Sweep:
    """Runs at each value of the fields (all set to the same value)."""

    fields: typing.List[str] = dataclasses.field(default_factory=list)
    values: typing.List[float] = dataclasses.field(default_factory=list)
    # Other fields held at these values in these runs.
    holding: typing.Dict[str, float] = dataclasses.field(default_factory=dict)
    # A name for the report, e.g. "edge position, 10 mm up (m)".
    label: str = ""


@dataclasses.dataclass
class Bisection:
    """The largest value of the fields, from `start` toward `limit`, that passes."""

    fields: typing.List[str] = dataclasses.field(default_factory=list)
    # A value that passes (the nominal one).
    start: float = 0.0
    # The furthest value to try; its sign gives the direction.
    limit: float = 0.05
    # Stop when the bracket is narrower than this (> 0).
    tolerance: float = positive(0.001)
    # A name for the report, e.g. "step up (m)".
    label: str = ""
    # Other fields held at these values in these runs.
    holding: typing.Dict[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class CampaignSpec:
    """A robustness campaign."""

    # The base scenario, relative to the spec file.
    scenario: str = "walk.yaml"
    # Support-leg exchanges of every run.
    steps: int = 12
    sweeps: typing.List[Sweep] = dataclasses.field(default_factory=list)
    bisections: typing.List[Bisection] = dataclasses.field(default_factory=list)


# A bisection halves its bracket once a round of walks: at most this many
# rounds (2^30 is a billion-fold narrowing; float midpoints stall near 2^52).
MAX_BISECTION_ROUNDS = 30


def spec_problem(spec: CampaignSpec) -> tuple[str, str] | None:
    """(field, why) of the first part of a loaded spec that cannot run, or
    None: nothing to search, a sweep or bisection without fields, a sweep
    without values, a bisection whose limit is its start or whose tolerance
    would take more than MAX_BISECTION_ROUNDS rounds."""
    if not spec.sweeps and not spec.bisections:
        return "sweeps", "the spec has neither sweeps nor bisections: nothing to run"
    for kind, items in (("sweeps", spec.sweeps), ("bisections", spec.bisections)):
        for i, item in enumerate(items):
            if not item.fields:
                return f"{kind}[{i}].fields", "names no field to set"
    for i, sweep in enumerate(spec.sweeps):
        if not sweep.values:
            return f"sweeps[{i}].values", "is empty; a sweep needs at least one value"
    for i, b in enumerate(spec.bisections):
        span = abs(b.limit - b.start)
        if span == 0:
            return f"bisections[{i}].limit", f"equals start ({b.start:g}): nothing to search"
        if b.tolerance <= 0:
            return f"bisections[{i}].tolerance", f"must be positive, got {b.tolerance!r}"
        if span / b.tolerance > 2.0**MAX_BISECTION_ROUNDS:
            return (
                f"bisections[{i}].tolerance",
                f"{b.tolerance:g} would take more than {MAX_BISECTION_ROUNDS} rounds of walks "
                f"to narrow the bracket of {span:g}",
            )
    return None


# Runs that differ by less than this (relative) are the same walk: a terrain
# moved where the robot never steps changes its figures by round-off only
# (about 1e-13), anything it meets by far more.
SAME_WALK_RTOL = 1e-9


def same_walk(a: dict, b: dict) -> bool:
    """Whether two runs' figures (run_job's, not their overrides) agree to
    round-off (SAME_WALK_RTOL): the overrides changed nothing the walk met."""
    for key in a.keys() - {"overrides"}:
        x, y = a[key], b.get(key)
        if isinstance(x, (bool, str)) or x is None or y is None:
            if x != y:
                return False
        elif np.shape(x) != np.shape(y) or not np.allclose(
            x, y, rtol=SAME_WALK_RTOL, atol=1e-12, equal_nan=True
        ):
            return False
    return True


_INDEX = re.compile(r"^(\w+)(?:\[(\d+)\])?$")


def set_field(scenario, path: str, value: float) -> None:
    """Sets a dotted field of a scenario, e.g. `terrain.steps[0].height_m`."""
    target, parts = scenario, path.split(".")
    for i, part in enumerate(parts):
        match = _INDEX.match(part)
        if match is None:
            raise ScenarioError(f"field '{path}': cannot read '{part}'")
        name, index = match.group(1), match.group(2)
        if not hasattr(target, name):
            raise ScenarioError(f"field '{path}': the scenario has no '{name}' here")
        last = i == len(parts) - 1
        if index is None:
            if last:
                setattr(target, name, type(getattr(target, name))(value))
            else:
                target = getattr(target, name)
            continue
        sequence = getattr(target, name)
        if int(index) >= len(sequence):
            raise ScenarioError(f"field '{path}': index {index} is beyond its {len(sequence)}")
        if last:
            sequence[int(index)] = float(value)
        else:
            target = sequence[int(index)]


@dataclasses.dataclass(frozen=True)
class Job:
    """One walk: the base scenario file, overrides, steps."""

    scenario_path: str
    overrides: tuple  # ((field, value), ...)
    steps: int


def pass_criterion(torque_limit_Nm: float, friction: float) -> str:
    """What `passed` checks, in words, for a robot's torque limit (N·m) and
    friction coefficient."""
    return (
        "Pass: every requested step without a fall and, after the first step, the "
        f"stance foot loaded (F_v > 0) and sticking (|F_h/F_v| ≤ 0.95 μ = {0.95 * friction:.2f})"
        " in single support, and each touchdown's impulse inside the same cone. The torques "
        f"are clamped at ±{torque_limit_Nm:g} N·m; 'saturated' is the share of ticks with a "
        "joint at the limit."
    )


def passed(metrics: dict, friction: float) -> bool:
    """No fall, and the contact constraints after the first step.

    In single support the stance foot stays loaded (F_v > 0) and sticks,
    |F_h/F_v| <= 0.95 μ; each touchdown's impulse is inside the same cone
    (see `analysis`). (The torques are clamped at the limit by the controller, so |u| <= 5 N·m
    always holds; how often they saturate is reported instead.)
    """
    return (
        not metrics["fell"]
        and metrics["min_normal_force_N"] > 0
        and metrics["max_friction_ratio"] <= FRICTION_MARGIN * friction
        and metrics["max_impulse_ratio"] <= FRICTION_MARGIN * friction
    )


@contextlib.contextmanager
def warnings_left_out():
    """Logging up to warnings off while it lasts (a run whose results speak),
    as it was afterwards (in the caller's own process too)."""
    before = logging.root.manager.disable
    logging.disable(logging.WARNING)
    try:
        yield
    finally:
        logging.disable(before)


@warnings_left_out()
def run_job(job: Job) -> dict:
    """Walks one job; returns its figures (plain data, picklable), its
    warnings left out."""
    scenario = load_scenario(job.scenario_path)
    for field, value in job.overrides:
        set_field(scenario, field, value)
    result = walk(scenario=scenario, steps=job.steps)
    m = result.metrics
    records = step_records(result.logs)
    return {
        "overrides": dict(job.overrides),
        "passed": passed(m, scenario.plant.contact.friction),
        "steps": m["steps"],
        "fell": m["fell"],
        "fall_reason": m["fall_reason"],
        "mean_speed_mps": m["mean_speed_mps"],
        "max_abs_torque_Nm": m["max_abs_torque_Nm"],
        "min_normal_force_N": m["min_normal_force_N"],
        "max_friction_ratio": m["max_friction_ratio"],
        "max_impulse_ratio": m["max_impulse_ratio"],
        "z_minus": records[:, 1:3].tolist(),
    }


class Engine:
    """Runs jobs in this process, in local worker processes, or on Dask."""

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        in_process: bool = False,
        progress: bool = True,
    ):
        self._progress = progress
        self._client = None
        self._pool = None
        if scheduler is not None:
            from distributed import Client  # deferred: Dask's, heavy, only with a scheduler

            self._client = Client(scheduler)
        elif not in_process:
            self._pool = concurrent.futures.ProcessPoolExecutor(workers or os.cpu_count())

    def map(self, function, items: list, description: str) -> list:
        """[function(item) for item in items], in order, with a progress bar."""
        bar = tqdm(total=len(items), desc=description, disable=not self._progress)
        if self._client is not None:
            results = (f.result() for f in self._client.map(function, items, pure=True))
        elif self._pool is not None:
            results = self._pool.map(function, items)
        else:
            results = map(function, items)
        try:
            collected = []
            for result in results:
                collected.append(result)
                bar.update()
            return collected
        finally:
            bar.close()

    def close(self):
        if self._pool is not None:
            self._pool.shutdown()
        if self._client is not None:
            self._client.close()


def bisect_all(bisections: list[Bisection], evaluate) -> list[dict]:
    """Bisects every search at once: each round evaluates one value per
    unfinished search (`evaluate(list of (bisection, value)) -> list of bool`).
    """
    state = [{"lo": b.start, "hi": b.limit, "tried": [], "open_top": False} for b in bisections]
    # First the far end: if it passes, the limit is beyond what was asked.
    outcomes = evaluate([(b, b.limit) for b in bisections])
    for s, b, ok in zip(state, bisections, outcomes):
        s["tried"].append((b.limit, ok))
        if ok:
            s["lo"], s["open_top"] = b.limit, True
    while True:
        pending = [
            i
            for i, (s, b) in enumerate(zip(state, bisections))
            if not s["open_top"] and abs(s["hi"] - s["lo"]) > b.tolerance
        ]
        if not pending:
            break
        values = [(bisections[i], 0.5 * (state[i]["lo"] + state[i]["hi"])) for i in pending]
        for i, (b, value), ok in zip(pending, values, evaluate(values)):
            state[i]["tried"].append((value, ok))
            state[i]["lo" if ok else "hi"] = value
    return [
        {
            "label": b.label or ",".join(b.fields),
            "fields": list(b.fields),
            "holding": dict(b.holding),
            "start": b.start,
            "largest_passing": s["lo"],
            "first_failing": None if s["open_top"] else s["hi"],
            "beyond_search": s["open_top"],
            "tried": s["tried"],
        }
        for b, s in zip(bisections, state)
    ]


def run_campaign(spec_path: Path, engine: Engine) -> dict:
    """Runs a campaign spec; returns the nominal run, sweeps and limits."""
    spec_path = Path(spec_path)
    spec = load_scenario(spec_path, schema=CampaignSpec)
    scenario_path = str((spec_path.parent / spec.scenario).resolve())
    problem = spec_problem(spec)
    if problem is not None:
        raise ScenarioError(f"{spec_path}: field '{problem[0]}': {problem[1]}")
    probe = load_scenario(scenario_path)
    for item in [*spec.sweeps, *spec.bisections]:
        for field in [*item.fields, *item.holding]:
            try:
                set_field(probe, field, 0.0)  # the path exists
            except ScenarioError as e:
                raise ScenarioError(f"{spec_path}: {e}") from None

    def job(overrides) -> Job:
        return Job(scenario_path, tuple(overrides), spec.steps)

    (nominal,) = engine.map(run_job, [job(())], "nominal")
    sweep_jobs = [
        job([*s.holding.items(), *((f, v) for f in s.fields)])
        for s in spec.sweeps
        for v in s.values
    ]
    sweeps = engine.map(run_job, sweep_jobs, "sweeps") if sweep_jobs else []
    sweep_summary, k = [], 0
    for s in spec.sweeps:
        runs_of = sweeps[k : k + len(s.values)]
        k += len(s.values)
        sweep_summary.append(
            {
                "label": s.label or ",".join(s.fields),
                "fields": list(s.fields),
                "holding": dict(s.holding),
                "values": list(s.values),
                "passed": [r["passed"] for r in runs_of],
                "pass_fraction": float(np.mean([r["passed"] for r in runs_of])),
                # Every run is the nominal walk: the fields changed nothing it met.
                "no_effect": all(same_walk(r, nominal) for r in runs_of),
            }
        )

    runs = []

    def evaluate(pairs):
        results = engine.map(
            run_job,
            [job([*b.holding.items(), *((f, v) for f in b.fields)]) for b, v in pairs],
            "bisection",
        )
        runs.extend(results)
        return [r["passed"] for r in results]

    limits = bisect_all(spec.bisections, evaluate)
    # bisect_all's first round tries every limit, in order. A limit that
    # passes with the nominal walk's figures (to round-off) changed nothing
    # the walk met (an edge beyond its last step): its search says nothing.
    for limit, at_limit in zip(limits, runs):
        limit["no_effect"] = limit["beyond_search"] and same_walk(at_limit, nominal)
    # The ultimate bound ρ (Sec. 4): the largest distance of z⁻ from the
    # nominal fixed point over every disturbed run that passed.
    fixed = np.mean(np.array(nominal["z_minus"])[-4:], axis=0)
    distances = [
        np.max(np.linalg.norm(np.array(r["z_minus"]) - fixed, axis=1))
        for r in [*sweeps, *runs]
        if r["passed"] and r["z_minus"]
    ]
    return {
        "spec": str(spec_path),
        "scenario": scenario_path,
        "steps": spec.steps,
        "nominal": nominal,
        "sweeps": sweeps,
        "sweep_summary": sweep_summary,
        "bisection_runs": runs,
        "limits": limits,
        "nominal_fixed_point": fixed.tolist(),
        "ultimate_bound_rho": float(max(distances)) if distances else None,
    }


# What `write_campaign` writes (an earlier run's are replaced as a whole).
CAMPAIGN_FILES = ("results.json", "results.csv", "envelope.png")


def write_campaign(results: dict, output: Path) -> None:
    """results.json, results.csv (one row per run) and the envelope plot."""
    output.mkdir(parents=True, exist_ok=True)
    (output / "results.json").write_text(strict_json(results, indent=1) + "\n")
    rows = (
        [("nominal", results["nominal"])]
        + [("sweep", r) for r in results["sweeps"]]
        + [("bisection", r) for r in results["bisection_runs"]]
    )
    with open(output / "results.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(
            [
                "kind",
                "overrides",
                "passed",
                "steps",
                "fall_reason",
                "mean_speed_mps",
                "max_abs_torque_Nm",
                "min_normal_force_N",
                "max_friction_ratio",
                "max_impulse_ratio",
            ]
        )
        for kind, r in rows:
            writer.writerow(
                [
                    kind,
                    json.dumps(r["overrides"]),
                    r["passed"],
                    r["steps"],
                    r["fall_reason"] or "",
                    r["mean_speed_mps"],
                    r["max_abs_torque_Nm"],
                    r["min_normal_force_N"],
                    r["max_friction_ratio"],
                    r["max_impulse_ratio"],
                ]
            )
    envelope_figure(results, output / "envelope.png")
