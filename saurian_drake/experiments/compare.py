"""Two runs side by side: `saurian compare RUN_A RUN_B`.

Typically a hardware run and the simulated walk of the same scenario. The
time series (joint angles, tracking errors, torques, the boom's hip height,
the torso's pitch) are resampled onto a common time base (the coarser of
the two sample periods, over the time both runs cover) and their
differences summed up as RMS values in SI units; the steps (length, speed)
are paired step by step, so two runs of different step counts are refused
unless `steps` names how many of the first to compare.

The delay a real drive adds is measured within each run, where the gaits'
drift apart (a hardware gait a percent faster is 80 ms ahead after 20
steps) cannot hide it: the *response lag* is the lag L (in samples of the
run's controller period) at which the measured joint acceleration
a[k + L] = (v[k + L + 1] - v[k + L]) / dt is best explained, as a linear
function of the torques u[k] and the state at k, over the samples away
from the support-leg exchanges (their impacts are no response to a torque).
A simulated station answers a torque within the next sample (L = 0); a
drive that replies with the state at a command's arrival answers one period
later (L = 1).
"""

import dataclasses
import logging
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from saurian_drake.errors import SaurianError
from saurian_drake.experiments.outputs import strict_json
from saurian_drake.experiments.plots import JOINT_LABELS
from saurian_drake.experiments.runs import RunFolder

log = logging.getLogger(__name__)

# Lags tried for the response lag (samples of the run's controller period).
RESPONSE_LAGS = np.arange(-2, 6)
# Samples this close to a support-leg exchange (s, before and after) are
# left out of the response lag: the impact moves the joints, not a torque.
EXCHANGE_WINDOW_S = (0.005, 0.03)
# Points per step where the steps are compared by their phase (time since the
# step began over its duration).
PHASE_POINTS = 100
# The first samples of a run (its start: the drives' first replies) are left out too.
START_SAMPLES = 10

OUTPUT_FILES = (
    "compare.md",
    "compare.json",
    "joint_angles.png",
    "tracking_errors.png",
    "torques.png",
    "steps.png",
    "hip_height.png",
    "response_lag.png",
)


def _subplots(nrows, ncols, **kwargs):
    """(figure, axes) on the Agg canvas, without pyplot (as `plots` draws)."""
    figure_kwargs = {k: kwargs.pop(k) for k in ("figsize", "layout") if k in kwargs}
    fig = Figure(**figure_kwargs)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kwargs)


class CompareError(SaurianError):
    """Two runs that cannot be compared as asked."""


@dataclasses.dataclass
class Difference:
    """One row of the table: RMS of each run and of B − A, in `unit`."""

    quantity: str
    joint: str
    unit: str
    rms_a: float
    rms_b: float
    rms_difference: float


@dataclasses.dataclass
class ResponseLag:
    """`r2` (len(lags), 4): the fit of the joint accelerations at each lag
    (samples); `best` (4) the lag of the best fit per joint; `period_s`."""

    lags: np.ndarray
    r2: np.ndarray
    period_s: float

    @property
    def best(self) -> np.ndarray:
        """The lag of the best fit per joint (samples; NaN: too few samples to fit)."""
        fitted = ~np.isnan(self.r2).all(axis=0)
        best = self.lags[np.argmax(np.nan_to_num(self.r2, nan=-np.inf), axis=0)].astype(float)
        return np.where(fitted, best, np.nan)

    @property
    def best_ms(self) -> np.ndarray:
        return 1e3 * self.period_s * self.best

    @property
    def r2_best(self) -> np.ndarray:
        """The R² of the best fit, per joint."""
        return np.nanmax(self.r2, axis=0) if len(self.r2) else np.full(4, np.nan)


@dataclasses.dataclass
class Comparison:
    """What `compare_runs` returns: the two runs, the common time base `t`
    (s), the resampled `series` (name -> (A, B) arrays), the paired `steps`
    (name -> (A, B): step length m, step speed m/s, one per step), the
    `differences` table and each run's `response_lag`."""

    a: RunFolder
    b: RunFolder
    t: np.ndarray
    series: dict
    steps: dict
    differences: list
    response_lag: tuple


def _end_of_steps(run: RunFolder, steps: int) -> float:
    """The time of the run's `steps`-th exchange (its last sample for 0 steps
    or a count it reached at its end)."""
    records = run.step_records()
    return float(records[steps - 1, 0]) if 0 < steps <= len(records) else float(run.logs["t"][-1])


def paired_steps(a: RunFolder, b: RunFolder, steps: int | None) -> int:
    """How many steps to pair: both runs' count, or `steps` (raises
    CompareError for counts that differ without `steps`, or a run short of it)."""
    na, nb = len(a.step_records()), len(b.step_records())
    if steps is None:
        if na != nb:
            n = min(na, nb)
            raise CompareError(
                f"the runs took different numbers of steps ({a.path}: {na}, {b.path}: {nb}): "
                f"their steps cannot be paired; compare the first {n} with --steps {n}"
            )
        return na
    short = [(r, n) for r, n in ((a, na), (b, nb)) if n < steps]
    if short:
        run, n = short[0]
        raise CompareError(f"--steps {steps}: {run.path} took only {n} steps")
    return steps


def _series(run: RunFolder) -> dict:
    logs = run.logs
    return {
        "joint_angles": logs["joints"],
        "tracking_errors": logs["tracking_error"],
        "torques": logs["torques"],
        "hip_height": logs["hip_xz"][:, 1:2],
        "q_T": logs["q_T"][:, None],
    }


# (series, quantity in the table, unit, per joint)
_QUANTITIES = (
    ("joint_angles", "joint angle q", "rad", True),
    ("tracking_errors", "tracking error q − q_d", "rad", True),
    ("torques", "torque u", "N·m", True),
    ("hip_height", "hip height z_hip (boom)", "m", False),
    ("q_T", "torso pitch q_T", "rad", False),
)
_JOINTS = ("h_l", "h_r", "k_l", "k_r")


def by_step_phase(run: RunFolder, steps: int, x: np.ndarray) -> np.ndarray:
    """`x` (one row per sample) at PHASE_POINTS phases of each of the first
    `steps` steps (from the start, then each exchange, to the next exchange):
    (steps, PHASE_POINTS, columns)."""
    t = run.logs["t"]
    ends = run.step_records()[:steps, 0]
    starts = np.concatenate([[t[0]], ends[:-1]])
    phase = (np.arange(PHASE_POINTS) + 0.5) / PHASE_POINTS
    out = np.empty((len(ends), PHASE_POINTS, x.shape[1]))
    for i, (t0, t1) in enumerate(zip(starts, ends)):
        at = t0 + phase * (t1 - t0)
        out[i] = np.column_stack([np.interp(at, t, c) for c in x.T])
    return out


def _rms(x) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def response_lag(run: RunFolder, until_s: float | None = None, lags=RESPONSE_LAGS) -> ResponseLag:
    """The fit (R²) of each joint's measured acceleration a[k + L] by a
    linear function of u[k], the joint angles and rates, the torso's pitch
    and rate and a constant, for each lag L; over the samples up to
    `until_s`, away from the exchanges and the start (module docstring)."""
    logs = run.logs
    t = logs["t"]
    n = len(t) if until_s is None else int(np.searchsorted(t, until_s, side="right"))
    v = logs["joint_rates"][:n]
    a = np.diff(v, axis=0) / np.diff(t[:n])[:, None]  # a[k]: from v[k] to v[k + 1]
    k = np.arange(START_SAMPLES - min(lags.min(), 0), len(a) - max(lags.max(), 0))
    exchanges = run.step_records()[:, 0]
    before, after = EXCHANGE_WINDOW_S
    near = np.zeros(len(k), bool)
    for t0 in exchanges:
        for shift in (0, *lags):  # neither the torque's sample nor the response's
            tk = t[k + shift]
            near |= (tk > t0 - before) & (tk < t0 + after)
    k = k[~near]
    regressors = np.column_stack(
        [
            logs["torques"][k],
            logs["joints"][k],
            logs["joint_rates"][k],
            logs["q_T"][k],
            logs["q_T_rate"][k],
            np.ones(len(k)),
        ]
    )
    r2 = np.full((len(lags), 4), np.nan)
    if len(k) > 2 * regressors.shape[1]:
        for i, lag in enumerate(lags):
            y = a[k + lag]
            coefficients, *_ = np.linalg.lstsq(regressors, y, rcond=None)
            residual = y - regressors @ coefficients
            r2[i] = 1 - (residual**2).sum(axis=0) / ((y - y.mean(axis=0)) ** 2).sum(axis=0)
    return ResponseLag(lags=np.asarray(lags), r2=r2, period_s=run.period_s)


def compare_runs(a: RunFolder, b: RunFolder, steps: int | None = None) -> Comparison:
    """Lays `b` beside `a` (module docstring); raises CompareError for runs
    that cannot be compared as asked."""
    n = paired_steps(a, b, steps)
    start = max(a.logs["t"][0], b.logs["t"][0])
    end = min(_end_of_steps(a, n), _end_of_steps(b, n)) if steps else None
    if end is None:
        end = min(a.logs["t"][-1], b.logs["t"][-1])
    period = max(a.period_s, b.period_s)
    if not end - start >= period:
        raise CompareError(
            f"{a.path} and {b.path} share no stretch of time to compare "
            f"({a.logs['t'][0]:g}-{a.logs['t'][-1]:g} s and "
            f"{b.logs['t'][0]:g}-{b.logs['t'][-1]:g} s)"
        )
    t = start + period * np.arange(int(np.floor((end - start) / period + 1e-9)) + 1)
    resampled = {}
    for name in _series(a):
        pair = []
        for run in (a, b):
            x = _series(run)[name]
            pair.append(np.column_stack([np.interp(t, run.logs["t"], c) for c in x.T]))
        resampled[name] = tuple(pair)
    differences = []
    for name, quantity, unit, per_joint in _QUANTITIES:
        xa, xb = resampled[name]
        # A tick's tracking error is the controller's, from its first tick on.
        first = 1 if name == "tracking_errors" else 0
        for j in range(xa.shape[1]):
            da, db = xa[first:, j], xb[first:, j]
            differences.append(
                Difference(
                    quantity,
                    _JOINTS[j] if per_joint else "-",
                    unit,
                    _rms(da),
                    _rms(db),
                    _rms(db - da),
                )
            )
    for name, quantity, unit, per_joint in _QUANTITIES:
        if name == "tracking_errors" or n == 0:
            continue
        xa, xb = (by_step_phase(run, n, _series(run)[name]) for run in (a, b))
        for j in range(xa.shape[2]):
            differences.append(
                Difference(
                    f"{quantity}, by step phase",
                    _JOINTS[j] if per_joint else "-",
                    unit,
                    _rms(xa[..., j]),
                    _rms(xb[..., j]),
                    _rms(xb[..., j] - xa[..., j]),
                )
            )
    paired = {}
    for run in (a, b):
        records = run.step_records()[:n]
        speed = records[:, 3] / np.where(records[:, 4] > 0, records[:, 4], np.nan)
        paired.setdefault("step_length", []).append(records[:, 3])
        paired.setdefault("step_speed", []).append(speed)
    paired = {k: tuple(v) for k, v in paired.items()}
    for name, quantity, unit in (
        ("step_length", "step length", "m"),
        ("step_speed", "step speed (length / duration)", "m/s"),
    ):
        sa, sb = paired[name]
        differences.append(Difference(quantity, "-", unit, _rms(sa), _rms(sb), _rms(sb - sa)))
    lags = tuple(response_lag(run, _end_of_steps(run, n) if steps else None) for run in (a, b))
    return Comparison(a, b, t, resampled, paired, differences, lags)


# ---- figures --------------------------------------------------------------------


def _labels(c: Comparison) -> tuple[str, str]:
    return f"A: {c.a.label}", f"B: {c.b.label}"


def _per_joint_figure(c: Comparison, name: str, ylabel: str, scale, path: Path, title: str):
    fig, axes = _subplots(4, 1, figsize=(9, 10), sharex=True, layout="constrained")
    xa, xb = c.series[name]
    label_a, label_b = _labels(c)
    for j, ax in enumerate(axes):
        ax.plot(c.t, scale(xa[:, j]), color="k", lw=1.1, label=label_a)
        ax.plot(c.t, scale(xb[:, j]), "--", color="tab:red", lw=1.0, label=label_b)
        ax.set_ylabel(f"{JOINT_LABELS[j]}\n{ylabel}")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.savefig(path, dpi=110)
    return fig


def _steps_figure(c: Comparison, path: Path):
    fig, axes = _subplots(2, 1, figsize=(9, 6), sharex=True, layout="constrained")
    label_a, label_b = _labels(c)
    for ax, (name, ylabel) in zip(
        axes, (("step_length", "step length (m)"), ("step_speed", "step speed (m/s)"))
    ):
        sa, sb = c.steps[name]
        ax.plot(np.arange(1, len(sa) + 1), sa, "o-", color="k", label=label_a)
        ax.plot(np.arange(1, len(sb) + 1), sb, "s--", color="tab:red", label=label_b)
        ax.set_ylabel(ylabel)
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("Steps, paired by their number (speed: length over the step's duration)")
    axes[-1].set_xlabel("step")
    fig.savefig(path, dpi=110)
    return fig


def _hip_figure(c: Comparison, path: Path):
    fig, axes = _subplots(2, 1, figsize=(9, 5.5), sharex=True, layout="constrained")
    xa, xb = c.series["hip_height"]
    label_a, label_b = _labels(c)
    axes[0].plot(c.t, xa[:, 0], color="k", lw=1.1, label=label_a)
    axes[0].plot(c.t, xb[:, 0], "--", color="tab:red", lw=1.0, label=label_b)
    axes[0].set_ylabel("hip height $z_{hip}$ (m)")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("The boom's hip height")
    axes[1].plot(c.t, 1e3 * (xb[:, 0] - xa[:, 0]), color="tab:purple", lw=1.0)
    axes[1].axhline(0, color="k", lw=0.5)
    axes[1].set_ylabel("B − A (mm)")
    axes[1].set_xlabel("time (s)")
    fig.savefig(path, dpi=110)
    return fig


def _lag_figure(c: Comparison, path: Path):
    fig, axes = _subplots(1, 4, figsize=(12, 3.8), sharey=True, layout="constrained")
    label_a, label_b = _labels(c)
    for j, ax in enumerate(axes):
        for lag, color, style, label in (
            (c.response_lag[0], "k", "o-", label_a),
            (c.response_lag[1], "tab:red", "s--", label_b),
        ):
            ms = 1e3 * lag.period_s * lag.lags
            ax.plot(ms, lag.r2[:, j], style, color=color, label=label, ms=4)
            ax.axvline(lag.best_ms[j], color=color, lw=0.8, ls=":")
        ax.set_title(
            f"{JOINT_LABELS[j]}: A {c.response_lag[0].best_ms[j]:g} ms, "
            f"B {c.response_lag[1].best_ms[j]:g} ms",
            fontsize=9,
        )
    fig.supxlabel("lag of the measured acceleration behind the torque (ms)")
    axes[0].set_ylabel("fit of the joint acceleration (R²)")
    axes[0].legend(loc="lower left", fontsize=7)
    fig.suptitle("Response lag: when the measured joints answer a torque (best fit: dotted)")
    fig.savefig(path, dpi=110)
    return fig


# ---- the report -----------------------------------------------------------------


def _number(x: float) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.4g}"


def _metric(m: dict, key: str, spec: str) -> str:
    value = m.get(key)
    return "n/a" if not isinstance(value, (int, float)) else format(value, spec)


def compare_markdown(c: Comparison, command: str | None = None) -> str:
    """compare.md: the runs, their summaries, the differences and the delays."""
    a, b = c.a, c.b
    lines = [
        "# Two runs compared",
        "",
        f"- A: `{a.path}`, {a.kind}",
        f"- B: `{b.path}`, {b.kind}",
    ]
    if command:
        lines.append(f"- made by `{command}`")
    lines += [
        f"- time series resampled every {1e3 * (c.t[1] - c.t[0]) if len(c.t) > 1 else 0:g} ms "
        f"over {c.t[0]:g}-{c.t[-1]:.3f} s; {len(c.steps['step_length'][0])} steps paired",
        "",
        "## The runs",
        "",
        "| | A | B |",
        "| --- | --- | --- |",
    ]
    for title, key, spec in (
        ("steps", "steps", "d"),
        ("distance (m)", "distance_m", ".3f"),
        ("time (s)", "sim_time_s", ".3f"),
        ("mean speed (m/s)", "mean_speed_mps", ".4f"),
        ("mean step length (m)", "mean_step_length_m", ".4f"),
        ("mean step duration (s)", "mean_step_duration_s", ".4f"),
        ("max \\|u\\| (N·m)", "max_abs_torque_Nm", ".3f"),
    ):
        lines.append(
            f"| {title} | {_metric(a.metrics, key, spec)} | {_metric(b.metrics, key, spec)} |"
        )
    lines.append(f"| fell | {a.metrics.get('fell')} | {b.metrics.get('fell')} |")
    lines += [
        "",
        "## Differences (RMS, SI units; angles also in degrees)",
        "",
        "On the common time base, and by step phase: each of the paired steps "
        f"resampled at {PHASE_POINTS} points from its start to its end, so that a gait "
        "a little faster or slower is compared step with step rather than drifting "
        "apart in time.",
        "",
        "| quantity | joint | unit | RMS of A | RMS of B | RMS of B − A |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for d in c.differences:
        diff = _number(d.rms_difference)
        if d.unit == "rad" and np.isfinite(d.rms_difference):
            diff += f" ({np.degrees(d.rms_difference):.3g}°)"
        lines.append(
            f"| {d.quantity} | {d.joint} | {d.unit} | {_number(d.rms_a)} | {_number(d.rms_b)} "
            f"| {diff} |"
        )
    la, lb = c.response_lag
    lines += [
        "",
        "## The delay: response lag of the joints to the torques",
        "",
        "The lag at which each joint's measured acceleration is best fitted by a linear "
        "function of the torques and the state (R² over the samples away from the "
        "exchanges; `saurian_drake.experiments.compare`). A simulated station answers "
        "within the next sample (0 ms); a drive that replies with the state at a "
        "command's arrival answers one controller period later.",
        "",
        "| joint | A (ms) | R² of A | B (ms) | R² of B | B − A (ms) | B − A (periods of B) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for j, joint in enumerate(_JOINTS):
        delta = lb.best_ms[j] - la.best_ms[j]
        lines.append(
            f"| {joint} | {la.best_ms[j]:.3g} | {_number(la.r2_best[j])} | {lb.best_ms[j]:.3g} | "
            f"{_number(lb.r2_best[j])} | {delta:+.3g} | {delta / (1e3 * lb.period_s):+.3g} |"
        )
    lines += [
        "",
        "## Figures",
        "",
        "![joint angles](joint_angles.png)",
        "![tracking errors](tracking_errors.png)",
        "![torques](torques.png)",
        "![steps](steps.png)",
        "![hip height](hip_height.png)",
        "![response lag](response_lag.png)",
        "",
    ]
    return "\n".join(lines)


def compare_json(c: Comparison) -> dict:
    """The table and the delays as data (compare.json)."""
    la, lb = c.response_lag
    return {
        "a": str(c.a.path),
        "b": str(c.b.path),
        "steps_paired": len(c.steps["step_length"][0]),
        "time_base_s": [float(c.t[0]), float(c.t[-1]), float(c.t[1] - c.t[0])],
        "differences": [dataclasses.asdict(d) for d in c.differences],
        # Samples of each run's controller period, and in ms (to the ns).
        "response_lag_samples": {
            "a": dict(zip(_JOINTS, la.best.tolist())),
            "b": dict(zip(_JOINTS, lb.best.tolist())),
        },
        "response_lag_ms": {
            "a": dict(zip(_JOINTS, np.round(la.best_ms, 6).tolist())),
            "b": dict(zip(_JOINTS, np.round(lb.best_ms, 6).tolist())),
        },
    }


def write_comparison(c: Comparison, output: Path, command: str | None = None) -> None:
    """compare.md, compare.json and the figures (OUTPUT_FILES) into `output`."""
    output.mkdir(parents=True, exist_ok=True)
    _per_joint_figure(
        c, "joint_angles", "(deg)", np.degrees, output / "joint_angles.png", "Joint angles"
    )
    _per_joint_figure(
        c,
        "tracking_errors",
        "$q - q_d$ (deg)",
        np.degrees,
        output / "tracking_errors.png",
        "Tracking errors of the GPI controller",
    )
    _per_joint_figure(
        c, "torques", "$u$ (N·m)", lambda x: x, output / "torques.png", "Joint torques"
    )
    _steps_figure(c, output / "steps.png")
    _hip_figure(c, output / "hip_height.png")
    _lag_figure(c, output / "response_lag.png")
    (output / "compare.json").write_text(strict_json(compare_json(c), indent=2) + "\n")
    (output / "compare.md").write_text(compare_markdown(c, command))
