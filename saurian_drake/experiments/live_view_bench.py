"""What the live view costs the loop: runs with the page open against runs without.

`live_view_bench(scenario, repeats, steps)` runs `saurian hardware SCENARIO
--emulate --steps N` `repeats` times without the live view and `repeats`
times with `--meshcat` and its page open in a real headless browser
(`experiments.browser`, Debian's Chromium), in turn (without, with,
without, ...), each in a fresh process, and returns each run's figures from
its metrics.json: the deadline misses, the command period's p99 (the
capture's, worst joint, and the loop's own record) and, with the page, the
viewer's frame rate. The browser runs off the loop's CPUs
(`hardware.scheduling.cpus`), as a lab machine keeps everything else off
them (`isolcpus`); `browser_anywhere` lets it run on them too.
`table_lines` prints them with each group's median and
range. `snapshot_cost()` measures, in isolation, what the live view adds to
each tick. `saurian bench SCENARIO --live-view` is their command line.
"""

import contextlib
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import timeit
from pathlib import Path

import numpy as np
from pydrake.systems.framework import LeafSystem

from saurian_drake.experiments.browser import browser_page
from saurian_drake.systems.hardware.snapshot import LiveSnapshot
from saurian_drake.systems.scenario import load_scenario

# The page is given this long to load before the run is waited for (ms).
_LOAD_MS = 500
# A run gets this long (s).
_RUN_S = 300.0


class _TickValues(LeafSystem):
    """The interface's shape where the watched tick reads it: a 4-input, 14 states."""

    def __init__(self):
        super().__init__()
        self.actuation = self.DeclareVectorInputPort("actuation", 4)
        self.measured = self.DeclareDiscreteState(14)


def snapshot_cost(number: int = 100_000, repeat: int = 5) -> dict:
    """ns per tick (best of `repeat` rounds of `number`) of what the live view adds
    to a tick: the stop flag's poll, the snapshot's write, the two reads of the
    tick's values from Drake (its measured state, its torques), and all of it."""
    dut = _TickValues()
    context = dut.CreateDefaultContext()
    dut.actuation.FixValue(context, np.ones(4))
    state = context.get_mutable_discrete_state()
    snapshot = LiveSnapshot()
    y, u = np.zeros(14), np.zeros(4)
    parts = {
        "poll": snapshot.stop_requested,
        "write": lambda: snapshot.write(0.1, y, u),
        "read_measured": lambda: state.get_value(dut.measured),
        "read_torques": lambda: dut.actuation.Eval(context),
        "watched_tick_extra": lambda: (
            snapshot.stop_requested(),
            snapshot.write(
                context.get_time(), state.get_value(dut.measured), dut.actuation.Eval(context)
            ),
        ),
    }
    try:
        return {
            name: min(timeit.repeat(f, number=number, repeat=repeat)) / number * 1e9
            for name, f in parts.items()
        }
    finally:
        del parts
        snapshot.close()


def _figures(output: Path, returncode: int, page: bool) -> dict:
    m = json.loads((output / "metrics.json").read_text())
    hardware = m["hardware"]
    timing = hardware["timing"]
    periods = [p["p99"] for p in (hardware["capture_command_period_us"] or {}).values()]
    return {
        "page": page,
        "exit_code": returncode,
        "steps": m["steps"],
        "ticks": timing["ticks"],
        "deadline_misses": timing["deadline_misses"],
        "capture_command_period_p99_us": max(periods) if periods else None,
        "loop_command_period_p99_us": timing["command_period_us"]["p99"],
        "viewer_fps": hardware.get("viewer_fps"),
        "stop_reason": hardware.get("safe_stop_reason"),
    }


@contextlib.contextmanager
def _off_cpus(cpus):
    """This process (and what it starts meanwhile: the browser) off `cpus`."""
    before = os.sched_getaffinity(0)
    others = before - set(cpus)
    if others and cpus:
        os.sched_setaffinity(0, others)
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def one_run(scenario: str, steps: int, output: Path, *, page: bool,
            browser_anywhere: bool = False) -> dict:  # fmt: skip
    """One `saurian hardware SCENARIO --emulate` run (with the page open in a
    browser if `page`, off the loop's CPUs unless `browser_anywhere`); its
    figures."""
    command = [sys.executable, "-m", "saurian_drake.cli", "hardware", str(scenario)]
    command += ["--emulate", "--steps", str(steps), "--output", str(output)]
    if not page:
        done = subprocess.run(command, capture_output=True, text=True, timeout=_RUN_S)
        if not (output / "metrics.json").is_file():
            raise RuntimeError(f"{' '.join(command)} wrote no metrics:\n{done.stderr}")
        return _figures(output, done.returncode, page)
    run = subprocess.Popen(
        command + ["--meshcat"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    lines, url = [], None
    for line in run.stderr:
        lines.append(line)
        found = re.search(r"live view at (\S+)", line)
        if found:
            url = found.group(1)
            break
    if url is None:
        run.wait(timeout=_RUN_S)
        raise RuntimeError(f"no live view in {' '.join(command)}:\n{''.join(lines)}")
    # The rest of its stderr, read so that the run never blocks on the pipe.
    rest = threading.Thread(target=lambda: lines.extend(run.stderr), daemon=True)
    rest.start()
    loop_cpus = () if browser_anywhere else load_scenario(scenario).hardware.scheduling.cpus
    with _off_cpus(loop_cpus), browser_page(url) as (view, _errors):
        view.wait_for_timeout(_LOAD_MS)
        returncode = run.wait(timeout=_RUN_S)
    rest.join(timeout=5)
    if not (output / "metrics.json").is_file():
        raise RuntimeError(f"{' '.join(command)} --meshcat wrote no metrics:\n{''.join(lines)}")
    return _figures(output, returncode, page)


def live_view_bench(scenario: str, repeats: int = 5, steps: int = 20, progress=None,
                    browser_anywhere: bool = False) -> list:  # fmt: skip
    """`repeats` runs without the page and `repeats` with it, in turn; their figures."""
    runs = []
    with tempfile.TemporaryDirectory() as folder:
        for i in range(repeats):
            for page in (False, True):
                figures = one_run(
                    scenario, steps, Path(folder) / f"run{i}{'_page' * page}", page=page,
                    browser_anywhere=browser_anywhere,
                )
                runs.append(figures)
                if progress is not None:
                    progress(figures)
    return runs


def _number(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def table_lines(runs: list, command: str) -> list[str]:
    """A markdown table of the runs, then each group's median [min, max]."""
    lines = [
        f"`{command}`",
        "",
        "| run | page | exit | steps | deadline misses | command period p99, capture (µs) "
        "| command period p99, loop (µs) | viewer fps | safe stop |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i, r in enumerate(runs):
        lines.append(
            f"| {i + 1} | {'open' if r['page'] else 'none'} | {r['exit_code']} | {r['steps']} "
            f"| {_number(r['deadline_misses'], 'd')} "
            f"| {_number(r['capture_command_period_p99_us'], '.0f')} "
            f"| {_number(r['loop_command_period_p99_us'], '.0f')} "
            f"| {_number(r['viewer_fps'], '.1f')} | {r.get('stop_reason') or '-'} |"
        )
    lines += [
        "",
        "| page | deadline misses | command period p99, capture (µs) "
        "| command period p99, loop (µs) | viewer fps |",
        "| --- | --- | --- | --- | --- |",
    ]
    for page in (False, True):
        group = [r for r in runs if r["page"] == page]

        def spread(key, spec):
            values = [r[key] for r in group if r[key] is not None]
            if not values:
                return "-"
            low, mid, high = min(values), float(np.median(values)), max(values)
            return f"{format(mid, spec)} [{format(low, spec)}, {format(high, spec)}]"

        lines.append(
            f"| {'open' if page else 'none'} | {spread('deadline_misses', '.0f')} "
            f"| {spread('capture_command_period_p99_us', '.0f')} "
            f"| {spread('loop_command_period_p99_us', '.0f')} | {spread('viewer_fps', '.1f')} |"
        )
    return lines
