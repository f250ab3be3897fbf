"""`saurian report`: every experiment of Sec. 6 against the paper, one page.

Runs the nominal walk and each scenario of `diagrams/` named in
EXPERIMENTS (in worker processes), then writes `report.md` and
`report.html` with a table (experiment, the paper's figure, ours, pass or
fail) and the figures like the paper's Figs. 8-11, plus the cost of
transport against Table 2. With `--campaign DIR` (repeatable) the page also
lists the limits and sweeps that `saurian campaign` wrote to DIR.
"""

import dataclasses
import html
import json
import logging
import time
from pathlib import Path

import numpy as np

from saurian_drake.arguments import positive_int
from saurian_drake.campaign import PASS_CRITERION, Engine, passed
from saurian_drake.errors import ScenarioError
from saurian_drake.outputs import check_output_folder, staged_folder

log = logging.getLogger(__name__)

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"

# Table 2 of the paper: specific mechanical cost of transport.
TABLE_2 = {"RABBIT": 0.380, "MABEL": 0.290, "Saurian (paper)": 0.129, "Cornell biped": 0.055}


@dataclasses.dataclass(frozen=True)
class Experiment:
    name: str
    scenario: str
    paper: str  # the paper's figure, as it states it


EXPERIMENTS = (
    Experiment("nominal walking", "walk.yaml", "Sec. 6.1: 0.42 m/s, |λ| 0.7753, 0.2754"),
    Experiment("slopes ±3°", "slopes.yaml", "Fig. 8a: walks up, flat and down ±3°"),
    Experiment("stairs ±10 mm", "stairs.yaml", "Fig. 8b: height changes within ±10 mm"),
    Experiment("push +0.4 N", "push_forward.yaml", "Fig. 9: 0.53 m/s"),
    Experiment("push -0.4 N", "push_backward.yaml", "Fig. 9: 0.20 m/s"),
    Experiment(
        "torque impulses ±2 N·m", "torque_impulse.yaml", "Figs. 9-10: recovers the nominal speed"
    ),
    Experiment("masses 80 %", "mass_80.yaml", "Fig. 11: walks"),
    Experiment("masses 120 %", "mass_120.yaml", "Fig. 11: walks"),
    Experiment(
        "the physical robot: AK80-9 class drives, encoders, bus delay, the boom",
        "physical.yaml",
        "Sec. 6.5: the prototype walks (backlash, compliance, Coulomb friction, the bar)",
    ),
    Experiment(
        "all at once: slopes, stairs, push +0.4 N, impulses, masses 120 %",
        "everything.yaml",
        "— (not in the paper)",
    ),
)


def run_experiment(scenario_path: str) -> dict:
    """Walks one scenario; returns its metrics, pass and thinned logs."""
    logging.disable(logging.WARNING)
    from saurian_drake.analysis import station_states, step_records, theta_series
    from saurian_drake.scenario import load_scenario
    from saurian_drake.stability import scenario_stability
    from saurian_drake.walk import walk

    scenario = load_scenario(scenario_path)
    result = walk(scenario=scenario)
    if not result.metrics["fell"]:
        result.metrics["closed_loop_stability"] = scenario_stability(scenario)
    logs = result.logs
    every = slice(None, None, 10)  # 10 ms
    theta, theta_dot = theta_series(logs)
    records = step_records(logs)
    ok = (
        passed(result.metrics, scenario.plant.contact.friction)
        and result.metrics["steps"] == scenario.steps
    )
    return {
        "metrics": result.metrics,
        "passed": bool(ok),
        "t": logs["t"][every],
        "states": station_states(logs)[every],
        "theta": theta[every],
        "theta_dot": theta_dot[every],
        "records": records,
    }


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
        lam, unc = stability["closed_loop_eigenvalues_abs"], stability["uncertainty"]
        text += (
            f", closed-loop |λ| {lam[0]:.4f} ± {unc[0]:.0e}, {lam[1]:.1e} "
            f"(HZD δ² {stability['hzd_eigenvalue']:.3f})"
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


def write_report(runs: dict, output: Path, wall_s: float, campaigns: list = ()) -> Path:
    from saurian_drake.plots import report_figures

    output.mkdir(parents=True, exist_ok=True)
    figures = report_figures(runs, output)
    nominal = runs["walk.yaml"]["metrics"]
    rows = [
        (
            e.name,
            e.paper,
            _ours(e, runs[e.scenario]),
            "pass" if runs[e.scenario]["passed"] else "FAIL",
        )
        for e in EXPERIMENTS
    ]
    cot_rows = [(k, f"{v:.3f}") for k, v in TABLE_2.items()]
    cot_rows.append(("Saurian in Drake (this run)", f"{nominal['cost_of_transport']:.3f}"))
    lines = [
        "# Saurian in Drake: the experiments of Sec. 6 against the paper",
        "",
        PASS_CRITERION,
        "",
        *_md_table(("experiment", "the paper", "ours", "result"), rows),
        "",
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
    (output / "report.md").write_text(markdown)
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
    (output / "report.html").write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>Saurian in Drake: report"
        "</title><style>body{font-family:sans-serif;max-width:1000px;margin:auto}"
        "td,th{border:1px solid #ccc;padding:4px}table{border-collapse:collapse}"
        ".pass{color:green}.fail{color:#b00}img{max-width:100%}</style></head><body>"
        "<h1>Saurian in Drake: the experiments of Sec. 6 against the paper</h1>"
        f"<p>{html.escape(PASS_CRITERION)}</p>"
        f"<table><tr><th>experiment</th><th>the paper</th><th>ours</th><th>result</th></tr>"
        f"{table}</table><h2>Cost of transport (Table 2)</h2>"
        f"{_html_table(('testbed', 'C_T'), cot_rows)}"
        f"{limits}<h2>Figures</h2>{images}<p>Generated by <code>saurian report</code> in "
        f"{wall_s:.0f} s.</p></body></html>\n"
    )
    return output / "report.html"


def _run(args) -> int:
    check_output_folder(args.output)
    start = time.perf_counter()
    campaigns = []
    for folder in args.campaign or []:
        path = Path(folder) / "results.json"
        if not path.is_file():
            raise ScenarioError(
                f"--campaign {folder}: no results.json there (run saurian campaign)"
            )
        campaigns.append(json.loads(path.read_text()))
    engine = Engine(workers=args.workers, in_process=args.workers == 1)
    try:
        paths = [str(DIAGRAMS / e.scenario) for e in EXPERIMENTS]
        results = engine.map(run_experiment, paths, "experiments")
    finally:
        engine.close()
    runs = {e.scenario: r for e, r in zip(EXPERIMENTS, results)}
    output = Path(args.output)
    with staged_folder(output, ("report.md", "report.html")) as staging:
        write_report(runs, staging, time.perf_counter() - start, campaigns)
    page = output / "report.html"
    failed = [e.name for e in EXPERIMENTS if not runs[e.scenario]["passed"]]
    print(
        f"{len(EXPERIMENTS) - len(failed)} of {len(EXPERIMENTS)} experiments pass"
        + (f" (failing: {', '.join(failed)})" if failed else "")
        + f"; report in {page}"
    )
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report",
        help="run every experiment of Sec. 6 and write one page against the paper",
        description=__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument(
        "--output",
        default="results/report",
        metavar="DIR",
        help="folder for report.md, report.html and the figures",
    )
    parser.add_argument(
        "--campaign",
        action="append",
        metavar="DIR",
        help="a `saurian campaign` output folder whose limits the report lists (repeatable)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes (default: one per core; 1 runs in this process)",
    )
    parser.set_defaults(func=_run)
