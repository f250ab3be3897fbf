"""The GPI's sampled loop for a scenario: its poles against the design.

`pole_rows(scenario)` lists, for the scenario's roots and period, the poles of
the sampled loop of one joint (`control.gpi.loop_poles`: the compiled
compensator on the error chain ë = c, exact over each period) for the
scenario's design at the loop delay of its station, and beside it the
paper's gains by forward Euler and the design run at a period more or less
of delay than it was made for. `saurian poles` prints them.
"""

import numpy as np

from saurian_drake.systems.control.gpi import HELD, gpi_design, loop_poles
from saurian_drake.systems.hardware.config import CanHardware
from saurian_drake.systems.scenario import Scenario
from saurian_drake.systems.station import loop_delay_s


def _worlds(scenario: Scenario) -> list[tuple[str, float]]:
    """(world, its loop delay, s): the scenario's station, and on a CAN
    scenario its simulation too (what `saurian walk` runs)."""
    worlds = [("station", loop_delay_s(scenario))]
    if isinstance(scenario.station, CanHardware):
        worlds.append(("simulated", loop_delay_s(scenario.simulated())))
    return worlds


def pole_rows(scenario: Scenario) -> list[dict]:
    """One row per (world, design, delay run at): the poles (1/s) and the
    largest |z| (the slowest decay per period)."""
    control = scenario.controller
    T, roots = control.period_s, np.asarray(control.roots, float)
    rows = []
    for world, station_delay in _worlds(scenario):
        designed = station_delay if control.loop_delay_s is None else control.loop_delay_s
        cases = [("continuous", 0.0, station_delay)]
        for run_at in (designed, designed - T, designed + T):
            if 0.0 <= run_at < HELD * T - 1e-12:
                cases.append(("sampled", designed, run_at))
        for design, made_for, run_at in cases:
            poles = loop_poles(gpi_design(roots, T, made_for, design), T, run_at)
            rows.append({
                "world": world,
                "design": design,
                "designed_delay_s": made_for if design == "sampled" else None,
                "delay_s": run_at,
                "poles_per_s": [[float(p.real), float(p.imag)] for p in poles],
                "max_abs_z": float(np.exp(poles.real.max() * T)),
                "worst_root_error": _root_error(poles, roots),
            })  # fmt: skip
    return rows


def _root_error(poles, roots) -> float:
    """The largest distance of a pole from its nearest root, relative to that root."""
    return float(max(np.min(np.abs(p - roots) / np.abs(roots)) for p in poles))


def format_poles(poles) -> str:
    """Poles as '-75.0, -48.5 ± 49.6j, ...' (one of each conjugate pair)."""
    parts = []
    for re, im in poles:
        if im < -1e-6:
            continue
        parts.append(f"{re:.1f}" + (f" ± {abs(im):.1f}j" if im > 1e-6 else ""))
    return ", ".join(parts)


def format_pole_table(scenario: Scenario, rows: list[dict]) -> str:
    """The rows as a Markdown table."""
    control = scenario.controller
    lines = [
        f"roots {', '.join(f'{r:g}' for r in control.roots)} 1/s, period "
        f"{control.period_s * 1e3:g} ms, design {control.design}",
        "",
        "| world | design | designed for | run at | poles of the sampled loop (1/s) "
        "| worst pole vs root |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        designed = row["designed_delay_s"]
        lines.append(
            f"| {row['world']} | {row['design']} | "
            f"{'-' if designed is None else f'{designed * 1e3:g} ms'} | "
            f"{row['delay_s'] * 1e3:g} ms | {format_poles(row['poles_per_s'])} | "
            f"{100 * row['worst_root_error']:.1f} % |"
        )
    return "\n".join(lines)
