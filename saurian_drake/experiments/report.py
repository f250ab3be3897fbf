"""Every experiment of Sec. 6 against the paper, one page (`saurian report`).

Runs the nominal walk and each scenario of `diagrams/` named in
EXPERIMENTS (in worker processes), then writes `report.md` and
`report.html` with a table (experiment, the paper's figure, ours, pass or
fail) and the figures like the paper's Figs. 8-11, plus the cost of
transport against Table 2. With `--campaign DIR` (repeatable) the page also
lists the limits and sweeps that `saurian campaign` wrote to DIR.

`--library NAME` walks every experiment on that gait library (`efficient`,
the default, or `paper`, the paper's 0.42 m/s); each run also leaves its
results in `experiments_NAME.json`, and the page puts every library run into
the same folder side by side.

`--robot NAME` runs another robot's experiments: the same files in its own
folder of `diagrams/` (`diagrams/rabbit/`, the disturbances scaled to it),
on its library, into `report_NAME.md` and `report_NAME.html` beside the
default robot's page; an experiment its folder has no file for is left out.
"""

import dataclasses
import functools
import html
import json
import logging
from pathlib import Path

import numpy as np

from saurian_drake.experiments.analysis import station_states, step_records, theta_series
from saurian_drake.experiments.campaign import (
    Engine,
    pass_criterion,
    passed,
    warnings_left_out,
)
from saurian_drake.experiments.plots import report_figures
from saurian_drake.experiments.stability import scenario_stability
from saurian_drake.experiments.walk import walk
from saurian_drake.model.resources import scenario_path
from saurian_drake.model.robot import load_robot
from saurian_drake.systems.scenario import load_scenario

# The report walks the default robot's experiments (diagrams/*.yaml): its
# libraries, and the paper's speed its `paper` library is designed for (m/s).
_ROBOT = load_robot()
LIBRARIES = _ROBOT.library_names
DEFAULT_LIBRARY = _ROBOT.file.walk.library
PAPER_SPEED_MPS = next(
    (lib.speed_target_mps for lib in _ROBOT.file.libraries if lib.name == "paper"), None
)

log = logging.getLogger(__name__)

DIAGRAMS = scenario_path("")

# Table 2 of the paper: specific mechanical cost of transport.
TABLE_2 = {"RABBIT": 0.380, "MABEL": 0.290, "Saurian (paper)": 0.129, "Cornell biped": 0.055}


@dataclasses.dataclass(frozen=True)
class Experiment:
    # What it is; {push}, {stairs}, {impulse} are the scenario's magnitudes.
    name: str
    scenario: str
    paper: str  # the paper's figure, as it states it

    def title(self, scenario) -> str:
        """The name with the scenario's own magnitudes (a robot's scaled ones)."""
        d, terrain = scenario.disturbances, scenario.terrain
        heights = [abs(s.height_m) for s in getattr(terrain, "steps", [])] or [
            abs(getattr(s, "height_m", 0.0)) for s in getattr(terrain, "segments", [])
        ]
        torques = [abs(t) for i in d.impulses for t in i.joint_torques_Nm]
        return self.name.format(
            push=f"{d.hip_force_N[0]:+g}",
            stairs=f"{1e3 * max(heights, default=0.0):g}",
            impulse=f"{max(torques, default=0.0):g}",
        )


EXPERIMENTS = (
    Experiment("nominal walking", "walk.yaml", "Sec. 6.1: 0.42 m/s, |λ| 0.7753, 0.2754"),
    Experiment("slopes ±3°", "slopes.yaml", "Fig. 8a: walks up, flat and down ±3°"),
    Experiment("stairs ±{stairs} mm", "stairs.yaml", "Fig. 8b: height changes within ±10 mm"),
    Experiment("push {push} N", "push_forward.yaml", "Fig. 9: 0.53 m/s"),
    Experiment("push {push} N", "push_backward.yaml", "Fig. 9: 0.20 m/s"),
    Experiment(
        "torque impulses ±{impulse} N·m",
        "torque_impulse.yaml",
        "Figs. 9-10: recovers the nominal speed",
    ),
    Experiment("masses 80 %", "mass_80.yaml", "Fig. 11: walks"),
    Experiment("masses 120 %", "mass_120.yaml", "Fig. 11: walks"),
    Experiment(
        "the physical robot: AK80-9 class drives, encoders, bus delay, the boom",
        "physical.yaml",
        "Sec. 6.5: the prototype walks (backlash, compliance, Coulomb friction, the bar)",
    ),
    Experiment(
        "all at once: slopes, stairs, push {push} N, impulses, masses 120 %",
        "everything.yaml",
        "— (not in the paper)",
    ),
)


# The nominal walk on the `paper` library passes only within this share of
# the paper's speed.
PAPER_SPEED_TOLERANCE = 0.03
# The nominal walk of a library, where it is not walk.yaml on that library
# (walk_paper.yaml: a shorter blend for the paper's shorter steps).
NOMINAL_SCENARIOS = {"paper": "walk_paper.yaml"}


def experiments_folder(robot: str | None = None) -> Path:
    """The folder of a robot's experiments: `diagrams/` for the default
    robot, `diagrams/NAME/` for another."""
    r = load_robot(robot)
    return DIAGRAMS if r is _ROBOT else DIAGRAMS / r.name


def scenario_file(experiment: Experiment, library: str, robot: str | None = None) -> Path:
    """The scenario an experiment walks on `library` (of `robot`)."""
    folder = experiments_folder(robot)
    if experiment.scenario == "walk.yaml":
        return folder / NOMINAL_SCENARIOS.get(library, experiment.scenario)
    return folder / experiment.scenario


def robot_experiments(robot: str | None = None) -> tuple:
    """The experiments the robot's folder has a scenario for."""
    folder = experiments_folder(robot)
    return tuple(e for e in EXPERIMENTS if (folder / e.scenario).is_file())


@warnings_left_out()
def run_experiment(scenario_path: str, library: str | None = None) -> dict:
    """Walks one scenario; returns its metrics, pass and thinned logs.

    With `library` (a gait library's name or file) the scenario walks on that
    library, with the trajectory generator of the library's nominal walk
    (`NOMINAL_SCENARIOS`; the experiments' files leave both at the defaults).
    Its warnings are left out.
    """
    scenario = load_scenario(scenario_path)
    if library is not None:
        nominal = load_scenario(DIAGRAMS / NOMINAL_SCENARIOS.get(library, "walk.yaml"))
        gait = dataclasses.replace(
            scenario.gait, library=library, trajectory=nominal.gait.trajectory
        )
        scenario = dataclasses.replace(scenario, gait=gait)
    result = walk(scenario=scenario)
    if not result.metrics["fell"]:
        result.metrics["closed_loop_stability"] = scenario_stability(scenario)
    logs = result.logs
    every = slice(None, None, 10)  # 10 ms
    theta, theta_dot = theta_series(logs, robot=scenario.robot)
    records = step_records(logs)
    ok = (
        passed(result.metrics, scenario.plant.contact.friction)
        and result.metrics["steps"] == scenario.steps
    )
    if library == "paper" and Path(scenario_path).name in ("walk.yaml", "walk_paper.yaml"):
        ok = ok and paper_speed_met(result.metrics["mean_speed_mps"])
    name = Path(scenario_path).name
    name = "walk.yaml" if name in NOMINAL_SCENARIOS.values() else name
    experiment = next((e for e in EXPERIMENTS if e.scenario == name), None)
    return {
        "title": experiment.title(scenario) if experiment else Path(scenario_path).stem,
        "metrics": result.metrics,
        "passed": bool(ok),
        "t": logs["t"][every],
        "states": station_states(logs)[every],
        "theta": theta[every],
        "theta_dot": theta_dot[every],
        "records": records,
    }


def paper_speed_met(speed_mps: float) -> bool:
    """The walk is within PAPER_SPEED_TOLERANCE of the paper's 0.42 m/s."""
    return abs(speed_mps - PAPER_SPEED_MPS) <= PAPER_SPEED_TOLERANCE * PAPER_SPEED_MPS


def _recovered(run: dict, before_step: int = 10) -> tuple[float, float]:
    """Mean step speed before the impulses and over the last four steps."""
    r = run["records"]
    speed = r[:, 3] / np.maximum(r[:, 4], 1e-9)
    return float(np.mean(speed[2:before_step])), float(np.mean(speed[-4:]))


def _ours(exp: Experiment, run: dict) -> str:
    m = run["metrics"]
    text = (
        f"{m['steps']} steps, {m['mean_speed_mps']:.2f} m/s, saturated "
        f"{100 * m['torque_saturated_fraction']:.1f} %, min F_v {m['min_normal_force_N']:.1f} N, "
        f"|F_h/F_v| ≤ {m['max_friction_ratio']:.2f}, impulse ≤ {m['max_impulse_ratio']:.2f}"
    )
    stability = m.get("closed_loop_stability")  # where the loop has a periodic orbit
    if stability and stability["analysed"]:
        # As the method resolves them: "λ ± its uncertainty", or "< bound".
        stated = stability.get("eigenvalues_stated") or [
            f"{lam:.4f}" for lam in stability["closed_loop_eigenvalues_abs"]
        ]
        text += (
            f", closed-loop |λ| {', '.join(stated)} (HZD δ² {stability['hzd_eigenvalue']:.3f})"
        )
    elif stability:
        text += f", closed-loop map not found ({stability['reason']})"
    if exp.scenario == "walk.yaml":
        text += f", C_T {m['cost_of_transport']:.3f}"
    if exp.scenario == "torque_impulse.yaml" and len(run["records"]) > 12:
        before, after = _recovered(run)
        text += f"; step speed {before:.3f} → {after:.3f} m/s after"
    if m["fell"]:
        text += f"; fell: {m['fall_reason']}"
    return text


PAPER_LIMITS = "height changes within ±10 mm, slopes ±3°, pushes ±0.4 N, masses ±20 %"


_LIMIT_HEAD = ("disturbance", "passes up to", "fails at")
_SWEEP_HEAD = ("sweep", "passing", "values (pass / FAIL)")


def campaign_limits(campaigns: list):
    """(limit rows, sweep rows, ρ or None) of campaigns' results.json."""
    limits, sweeps = [], []
    for results in campaigns:
        for lim in results["limits"]:
            fails = "beyond the search" if lim["beyond_search"] else f"{lim['first_failing']:g}"
            limits.append((lim["label"], f"{lim['largest_passing']:g}", fails))
        for sw in results.get("sweep_summary", []):
            marks = ", ".join(
                f"{v:g} {'pass' if ok else 'FAIL'}" for v, ok in zip(sw["values"], sw["passed"])
            )
            sweeps.append((sw["label"], f"{sw['pass_fraction']:.0%}", marks))
    rho = [r["ultimate_bound_rho"] for r in campaigns if r.get("ultimate_bound_rho") is not None]
    return limits, sweeps, (max(rho) if rho else None)


_LIMITS_TITLE = "Limits (saurian campaign)"
_LIMITS_INTRO = f"The paper's: {PAPER_LIMITS}. Ours, searched by bisection:"


def _rho_text(rho) -> str:
    return f"Ultimate bound ρ (Sec. 4) over the passing runs: {rho:.3f}."


def _md_table(head, rows) -> list:
    return [
        "| " + " | ".join(head) + " |",
        "| " + " | ".join("---" for _ in head) + " |",
        *["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows],
    ]


def _html_table(head, rows) -> str:
    cells = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><tr>{cells}</tr>{body}</table>"


def limits_lines(campaigns: list) -> list:
    """Markdown for the limits found by campaigns (their results.json)."""
    if not campaigns:
        return []
    limits, sweeps, rho = campaign_limits(campaigns)
    lines = [f"## {_LIMITS_TITLE}", "", _LIMITS_INTRO, "", *_md_table(_LIMIT_HEAD, limits)]
    if sweeps:
        lines += ["", *_md_table(_SWEEP_HEAD, sweeps)]
    if rho is not None:
        lines += ["", _rho_text(rho)]
    return lines + [""]


def limits_html(campaigns: list) -> str:
    """The same as `limits_lines`, as HTML."""
    if not campaigns:
        return ""
    limits, sweeps, rho = campaign_limits(campaigns)
    parts = [f"<h2>{html.escape(_LIMITS_TITLE)}</h2><p>{html.escape(_LIMITS_INTRO)}</p>"]
    parts.append(_html_table(_LIMIT_HEAD, limits))
    if sweeps:
        parts.append(_html_table(_SWEEP_HEAD, sweeps))
    if rho is not None:
        parts.append(f"<p>{html.escape(_rho_text(rho))}</p>")
    return "".join(parts)


def library_label(library: str) -> str:
    """A library's name, or its file's stem: what the report calls it."""
    return library if library in LIBRARIES else Path(library).stem


def summary_file(library: str) -> str:
    return f"experiments_{library_label(library)}.json"


def library_summary(runs: dict, library: str) -> dict:
    """One library's results as the side-by-side table shows them (JSON)."""
    nominal = runs["walk.yaml"]["metrics"]
    stability = nominal.get("closed_loop_stability") or {}
    return {
        "library": library_label(library),
        "experiments": {
            e.scenario: {
                "title": runs[e.scenario]["title"],
                "ours": _ours(e, runs[e.scenario]),
                "passed": runs[e.scenario]["passed"],
            }
            for e in EXPERIMENTS
            if e.scenario in runs
        },
        "nominal": {
            "mean_speed_mps": nominal["mean_speed_mps"],
            "cost_of_transport": nominal["cost_of_transport"],
            "closed_loop_eigenvalues_abs": stability.get("closed_loop_eigenvalues_abs"),
        },
    }


def side_by_side(summaries: list) -> tuple[tuple, list]:
    """(head, rows) of every library's result per experiment."""
    head = ("experiment", "the paper")
    for summary in summaries:
        head += (f"{summary['library']}: ours", f"{summary['library']}: result")
    rows = []
    for e in EXPERIMENTS:
        # Keyed by the file; an older summary by the default robot's title.
        legacy = e.title(load_scenario(scenario_file(e, "")))
        found = [
            x["experiments"].get(e.scenario) or x["experiments"].get(legacy) for x in summaries
        ]
        titles = sorted({got.get("title", legacy) for got in found if got})
        row = (" / ".join(titles) or legacy, e.paper)
        for got in found:
            row += (got["ours"], "pass" if got["passed"] else "FAIL") if got else ("—", "—")
        rows.append(row)
    return head, rows


_SIDE_TITLE = "The gait libraries side by side"
_SIDE_INTRO = (
    "Every library whose experiments were run into this folder (`saurian report "
    "--library NAME`, and another robot's, `--robot NAME`); `efficient` walks at its "
    "least-effort speed, `paper` at the paper's"
    f" {PAPER_SPEED_MPS} m/s (its nominal walk passes only within "
    f"{PAPER_SPEED_TOLERANCE:.0%} of it), every experiment with the trajectory "
    "generator of walk_paper.yaml (a blend of 1/8 s for its shorter steps)."
)


def _order(summary: dict) -> tuple:
    """The shipped libraries first, in their order, then files by name."""
    name = summary["library"]
    return (list(LIBRARIES).index(name) if name in LIBRARIES else len(LIBRARIES), name)


def write_report(
    runs: dict,
    output: Path,
    wall_s: float,
    campaigns: list = (),
    library: str = DEFAULT_LIBRARY,
    others: list = (),
    robot: str | None = None,
) -> Path:
    """report.md, report.html (`page_name(robot)`), the figures and this
    library's summary JSON into output; `others` are other libraries'
    summaries to set beside it."""
    output.mkdir(parents=True, exist_ok=True)
    label = library_label(library)
    r = load_robot(robot)
    titles = {scenario: run["title"] for scenario, run in runs.items()}
    criterion = pass_criterion(r.torque_limit_Nm, r.friction_coefficient)
    figures = report_figures(runs, output, experiments_folder(robot), titles, r.name)
    if label != DEFAULT_LIBRARY:  # each library's figures beside the others'
        for name, _ in figures:
            (output / name).replace(output / f"{label}_{name}")
        figures = [(f"{label}_{name}", caption) for name, caption in figures]
    rows = [
        (
            runs[e.scenario]["title"],
            e.paper,
            _ours(e, runs[e.scenario]),
            "pass" if runs[e.scenario]["passed"] else "FAIL",
        )
        for e in EXPERIMENTS
        if e.scenario in runs
    ]
    summary = library_summary(runs, library)
    (output / summary_file(library)).write_text(json.dumps(summary, indent=1) + "\n")
    summaries = sorted([summary, *[o for o in others if o["library"] != label]], key=_order)
    side_head, side_rows = side_by_side(summaries) if len(summaries) > 1 else ((), [])
    cot_rows = [(k, f"{v:.3f}") for k, v in TABLE_2.items()]
    for x in summaries:
        this = " (this run)" if x is summary else ""
        cot_rows.append(
            (
                f"Saurian in Drake, library {x['library']}{this}",
                f"{x['nominal']['cost_of_transport']:.3f}",
            )
        )
    title = (
        f"Saurian in Drake: the experiments of Sec. 6 against the paper ({r.name}, "
        f"library {label})"
    )
    lines = [
        f"# {title}",
        "",
        criterion,
        "",
        *_md_table(("experiment", "the paper", "ours", "result"), rows),
        "",
    ]
    if side_rows:
        lines += [f"## {_SIDE_TITLE}", "", _SIDE_INTRO, "", *_md_table(side_head, side_rows), ""]
    lines += [
        "## Cost of transport (Table 2)",
        "",
        *_md_table(("testbed", "C_T"), cot_rows),
        "",
        *limits_lines(list(campaigns)),
        "## Figures",
        "",
        *[f"![{caption}]({name})\n\n{caption}\n" for name, caption in figures],
        "",
        f"Generated by `saurian report` in {wall_s:.0f} s.",
    ]
    markdown = "\n".join(lines) + "\n"
    page = page_name(robot)
    (output / f"{page}.md").write_text(markdown)
    table = "".join(
        f"<tr><td>{html.escape(a)}</td><td>{html.escape(b)}</td><td>{html.escape(c)}</td>"
        f"<td class='{d.lower()}'>{d}</td></tr>"
        for a, b, c, d in rows
    )
    images = "".join(
        f"<figure><img src='{n}' alt='{html.escape(c)}'><figcaption>"
        f"{html.escape(c)}</figcaption></figure>"
        for n, c in figures
    )
    limits = limits_html(list(campaigns))
    side = (
        f"<h2>{html.escape(_SIDE_TITLE)}</h2><p>{html.escape(_SIDE_INTRO)}</p>"
        + _html_table(side_head, side_rows)
        if side_rows
        else ""
    )
    (output / f"{page}.html").write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>Saurian in Drake: report"
        "</title><style>body{font-family:sans-serif;max-width:1000px;margin:auto}"
        "td,th{border:1px solid #ccc;padding:4px}table{border-collapse:collapse}"
        ".pass{color:green}.fail{color:#b00}img{max-width:100%}</style></head><body>"
        f"<h1>{html.escape(title)}</h1>"
        f"<p>{html.escape(criterion)}</p>"
        f"<table><tr><th>experiment</th><th>the paper</th><th>ours</th><th>result</th></tr>"
        f"{table}</table>{side}<h2>Cost of transport (Table 2)</h2>"
        f"{_html_table(('testbed', 'C_T'), cot_rows)}"
        f"{limits}<h2>Figures</h2>{images}<p>Generated by <code>saurian report</code> in "
        f"{wall_s:.0f} s.</p></body></html>\n"
    )
    return output / f"{page}.html"


def page_name(robot: str | None = None) -> str:
    """The report page's file name (no suffix): `report` for the default
    robot, `report_NAME` for another."""
    r = load_robot(robot)
    return "report" if r is _ROBOT else f"report_{r.name}"


def earlier_summaries(output: Path, library: str) -> list:
    """The other libraries' summaries that earlier runs left in `output`
    (an unreadable one is logged and left out)."""
    others = []
    for path in sorted(output.glob("experiments_*.json")):
        if path.name != summary_file(library):
            try:
                others.append(json.loads(path.read_text()))
            except (OSError, json.JSONDecodeError):
                log.warning("%s: unreadable, left out of the side-by-side table", path)
    return others


def run_experiments(
    library: str | None = None, workers: int | None = None, robot: str | None = None
) -> dict:
    """Walks every experiment of the robot (the default robot unless named)
    on `library` (None: the robot's own); returns `run_experiment`'s results
    by scenario file name (worker processes, one per core by default; one
    worker runs in this process)."""
    r = load_robot(robot)
    library = library or r.file.walk.library
    experiments = robot_experiments(robot)
    engine = Engine(workers=workers, in_process=workers == 1)
    try:
        paths = [str(scenario_file(e, library, robot)) for e in experiments]
        experiment = functools.partial(
            run_experiment, library=None if library == r.file.walk.library else library
        )
        results = engine.map(experiment, paths, "experiments")
    finally:
        engine.close()
    return {e.scenario: r for e, r in zip(experiments, results)}


def failed_experiments(runs: dict) -> list[str]:
    """The titles of the experiments whose run did not pass."""
    return [run["title"] for run in runs.values() if not run["passed"]]
