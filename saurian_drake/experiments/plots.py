"""Figures of a walk, like the paper's Figs. 6 and 7 and the Θ-Θ̇ portrait.

Drawn on Figures of their own on the Agg canvas, without pyplot: importing
this module leaves the user's matplotlib backend alone, and nothing has to
be closed.
"""

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from saurian_drake.experiments.analysis import (
    FRICTION_MARGIN,
    TOUCHDOWN_WINDOW_S,
    stance_forces,
    step_records,
    stick_points,
    theta_series,
    touchdown_mask,
)
from saurian_drake.model.robot import load_robot
from saurian_drake.systems.scenario import load_scenario
from saurian_drake.systems.schedule import SETTLED_TOLERANCE_M
from saurian_drake.systems.terrain import make_profile

JOINT_LABELS = ("left hip $h_l$", "right hip $h_r$", "left knee $k_l$", "right knee $k_r$")
# The time derivative as a label that renders (DejaVu has no combining dot).
THETA_RATE_LABEL = "dΘ/dt (deg/s)"


def _subplots(nrows=1, ncols=1, *, figsize=None, layout=None, **kwargs):
    """`pyplot.subplots` without pyplot: (figure, axes) on the Agg canvas."""
    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def _exchange_times(arrays) -> np.ndarray:
    return arrays["t"][np.flatnonzero(np.diff(arrays["step_count"]) > 0) + 1]


def _exchanges(ax, arrays, label=None):
    for k, t in enumerate(_exchange_times(arrays)):
        ax.axvline(t, color="0.8", lw=0.7, zorder=0, label=label if k == 0 else None)


def tracking_figure(arrays, path, torque_limit_Nm=None, robot=None):
    """Fig. 6: joint angles against their references, the tracking error of
    each joint on its own scale, and the torques against their limit.

    Saves the figure to path and returns it (pyplot never holds it).
    """
    if torque_limit_Nm is None:
        torque_limit_Nm = load_robot(robot).torque_limit_Nm
    t = arrays["t"]
    fig, axes = _subplots(
        6,
        1,
        figsize=(9, 13),
        sharex=True,
        layout="constrained",
        gridspec_kw={"height_ratios": [1, 1, 1, 1, 1.2, 1.3]},
    )
    for j, ax in enumerate(axes[:4]):
        _exchanges(ax, arrays)
        ax.plot(t, np.degrees(arrays["joints"][:, j]), color="k", lw=1.2, label="measured")
        ax.plot(
            t,
            np.degrees(arrays["references"][:, j]),
            "--",
            color="tab:orange",
            label="reference $q_d$",
        )
        ax.set_ylabel(f"{JOINT_LABELS[j]}\n(deg)")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("Joint tracking by the GPI controller (grey lines: support-leg exchanges)")
    # The error each tick measured (a log's row holds the state at its time
    # and the controller's outputs of the tick before), from the first
    # control update on: the sample at t = 0 is logged before it.
    ax = axes[4]
    _exchanges(ax, arrays)
    error = np.degrees(arrays["tracking_error"])[1:]
    for j in range(4):
        ax.plot(t[1:], error[:, j], lw=0.9, color=f"C{j}", label=JOINT_LABELS[j])
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel("tracking error\n$q - q_d$ (deg)")
    ax.set_title(
        f"Tracking error on its own scale: largest {np.abs(error).max():.2f}° "
        "(from the first control tick on)"
        if len(error)
        else "Tracking error",
        fontsize=9,
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    ax = axes[5]
    _exchanges(ax, arrays)
    for j in range(4):
        ax.plot(t, arrays["torques"][:, j], lw=0.9, color=f"C{j}", label=JOINT_LABELS[j])
    for sign in (1, -1):
        ax.axhline(
            sign * torque_limit_Nm,
            color="r",
            lw=1.0,
            ls=":",
            label=f"±{torque_limit_Nm:g} N·m limit" if sign > 0 else None,
        )
    ax.set_ylim(-1.25 * torque_limit_Nm, 1.25 * torque_limit_Nm)
    ax.set_ylabel("torque $u$ (N·m)")
    ax.set_xlabel("time (s)")
    # Beside the axes, so that it never hides the limit lines.
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    fig.savefig(path, dpi=110)
    return fig


def forces_figure(arrays, path, friction=None, terrain=None, robot=None):
    """Fig. 7: reaction forces on the stance foot and their ratio.

    The touchdowns (the TOUCHDOWN_WINDOW_S after each exchange, shaded) carry
    peaks ten times the single-support force, so single support has its own
    panel, and the ratio is drawn in single support, where it is judged (the
    first step faintly: it is not judged). With a terrain profile the forces
    are normal and tangential to the ground, as the metrics take them.
    """
    t = arrays["t"]
    friction = load_robot(robot).friction_coefficient if friction is None else friction
    f = stance_forces(arrays, terrain, robot)
    touchdown = touchdown_mask(arrays)
    first = arrays["step_count"] < 1
    single = ~touchdown & ~first
    ratio = np.abs(f[:, 0]) / np.maximum(f[:, 1], 1e-9)
    threshold = FRICTION_MARGIN * friction
    fig, axes = _subplots(
        3,
        1,
        figsize=(9, 9.5),
        sharex=True,
        layout="constrained",
        gridspec_kw={"height_ratios": [1, 1.3, 1.3]},
    )

    def background(ax, legend=False):
        _exchanges(ax, arrays, label="touchdown (support-leg exchange)" if legend else None)
        if first.any():
            ax.axvspan(
                t[0],
                t[first][-1],
                color="0.93",
                zorder=0,
                label="first step (not judged)" if legend else None,
            )
        for k, t0 in enumerate(_exchange_times(arrays)):
            ax.axvspan(
                t0,
                t0 + TOUCHDOWN_WINDOW_S,
                color="tab:purple",
                alpha=0.15,
                lw=0,
                zorder=0,
                label=f"touchdown window ({1e3 * TOUCHDOWN_WINDOW_S:.0f} ms)"
                if legend and k == 0
                else None,
            )

    ax = axes[0]
    background(ax, legend=True)
    ax.plot(t, f[:, 1], color="tab:blue", lw=0.9, label="normal $F_v$")
    ax.plot(t, f[:, 0], color="tab:orange", lw=0.9, label="tangential $F_h$")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel("force (N)")
    ax.set_title("Ground reaction on the stance foot: whole walk (touchdown peaks)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)

    ax = axes[1]
    background(ax)
    ax.plot(t, np.where(first & ~touchdown, f[:, 1], np.nan), color="tab:blue", lw=0.8, alpha=0.35)
    ax.plot(
        t, np.where(first & ~touchdown, f[:, 0], np.nan), color="tab:orange", lw=0.8, alpha=0.35
    )
    ax.plot(t, np.where(single, f[:, 1], np.nan), color="tab:blue", lw=1.0, label="normal $F_v$")
    ax.plot(
        t,
        np.where(single, f[:, 0], np.nan),
        color="tab:orange",
        lw=1.0,
        label="tangential $F_h$",
    )
    ax.axhline(0, color="k", lw=0.5)
    if single.any():
        i = np.flatnonzero(single)[np.argmin(f[single, 1])]
        ax.plot(t[i], f[i, 1], "v", color="tab:blue", ms=7, label=f"min $F_v$ = {f[i, 1]:.1f} N")
    ax.set_ylabel("force (N)")
    ax.set_title("Single support after the first step (its own scale)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)

    ax = axes[2]
    background(ax)
    ax.plot(t, np.where(first & ~touchdown, ratio, np.nan), color="tab:green", lw=0.8, alpha=0.35)
    ax.plot(
        t,
        np.where(single, ratio, np.nan),
        color="tab:green",
        lw=1.0,
        label="$|F_h / F_v|$ (single support)",
    )
    ax.axhline(friction, color="r", ls=":", label=f"friction coefficient μ = {friction:g}")
    ax.axhline(
        threshold,
        color="r",
        ls="--",
        lw=0.8,
        label=f"pass threshold {FRICTION_MARGIN:g} μ = {threshold:.2f}",
    )
    if single.any():
        i = np.flatnonzero(single)[np.argmax(ratio[single])]
        ax.plot(t[i], ratio[i], "^", color="tab:green", ms=7, label=f"max = {ratio[i]:.2f}")
    ax.set_ylim(0, max(1.0, friction * 1.5))
    ax.set_ylabel("friction ratio (-)")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    fig.text(
        0.01,
        0.0,
        "The metrics (min F_v, max |F_h/F_v|) are taken in single support after the first "
        "step: the first step and the touchdown windows are excluded.",
        fontsize=8,
        va="bottom",
    )
    fig.get_layout_engine().set(rect=(0, 0.03, 1, 0.97))
    fig.savefig(path, dpi=110)
    return fig


def phase_portrait_figure(arrays, path, parameters=None, title=None, robot=None):
    """Θ against dΘ/dt over the walk: the limit cycle of the zero dynamics,
    with the flow's direction and the impacts (Θ⁻ to Θ⁺) marked."""
    theta, theta_rate = (np.degrees(x) for x in theta_series(arrays, parameters, robot))
    t = arrays["t"]
    fig, ax = _subplots(figsize=(7.5, 5.5), layout="constrained")
    # One line per step, so the jump at an impact is not drawn as flow.
    starts = np.concatenate([[0], np.flatnonzero(np.diff(arrays["stance"]) != 0) + 1, [len(t)]])
    norm = Normalize(t[0], t[-1])
    for a, b in zip(starts[:-1], starts[1:]):
        ax.plot(theta[a:b], theta_rate[a:b], color=colormaps["viridis"](norm(t[a])), lw=1.2)
        # The flow's direction, at a quarter, half and three quarters of the step.
        for m in (a + (b - a) * np.array([1, 2, 3]) // 4) if b - a > 8 else ():
            ax.annotate(
                "",
                xy=(theta[m + 1], theta_rate[m + 1]),
                xytext=(theta[m - 1], theta_rate[m - 1]),
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": colormaps["viridis"](norm(t[a])),
                    "lw": 1.2,
                    "mutation_scale": 20,
                },
            )
    for k, b in enumerate(starts[1:-1]):
        ax.plot(
            theta[[b - 1, b]],
            theta_rate[[b - 1, b]],
            ":",
            color="0.4",
            lw=1.0,
            label="impact: Θ⁻ → Θ⁺ (support-leg exchange)" if k == 0 else None,
        )
        ax.plot(
            theta[b - 1],
            theta_rate[b - 1],
            "x",
            color="tab:red",
            ms=6,
            label="pre-impact state" if k == 0 else None,
        )
    fig.colorbar(ScalarMappable(norm=norm, cmap="viridis"), ax=ax, label="time (s)")
    ax.set_xlabel("Θ, virtual-leg angle (deg)")
    ax.set_ylabel(THETA_RATE_LABEL)
    ax.set_title(title or "Zero-dynamics phase portrait (arrows: direction of motion)")
    if len(starts) > 2:
        ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    return fig


def step_axis(arrays) -> np.ndarray:
    """The time of every sample as a step count: n at the n-th exchange,
    linear in time between exchanges (the last step's duration past the last)."""
    t = arrays["t"]
    exchanges = np.concatenate([[t[0]], step_records(arrays)[:, 0]])
    last = exchanges[-1] - exchanges[-2] if len(exchanges) > 1 else max(t[-1] - t[0], 1e-9)
    exchanges = np.append(exchanges, exchanges[-1] + last)
    count = np.interp(t, exchanges, np.arange(len(exchanges)))
    beyond = t > exchanges[-1]  # a log that goes on (a fall) runs on at the last rate
    count[beyond] = len(exchanges) - 1 + (t[beyond] - exchanges[-1]) / last
    return count


def step_lengths_figure(arrays, path, tolerance_m=SETTLED_TOLERANCE_M):
    """The step length as the control input (Sec. 5.3, Fig. 4): the target
    sl_d, the generator's sl_r and the measured step lengths against the step
    count; each step's error against its target; the mean speed of each step.

    Saves the figure to path and returns it (closed).
    """
    records = step_records(arrays)
    x = step_axis(arrays)
    steps = np.arange(1, len(records) + 1)
    # Step k is taken under the target of step count k - 1 (sl_d of its start).
    starts = np.searchsorted(arrays["step_count"], steps - 1, side="left")
    starts = np.minimum(starts, len(x) - 1)
    targets = arrays["step_length_target"][starts]
    fig, axes = _subplots(
        3,
        1,
        figsize=(9, 9),
        sharex=True,
        layout="constrained",
        gridspec_kw={"height_ratios": [1.6, 1, 1]},
    )
    ax = axes[0]
    ax.plot(x, arrays["step_length_target"], color="k", lw=1.6, label="target $sl_d$")
    ax.plot(
        x,
        arrays["step_length_reference"],
        color="tab:orange",
        lw=1.0,
        label="generator's $sl_r$ (reset law (55), then (56))",
    )
    ax.plot(steps, records[:, 3], "o", color="tab:blue", ms=5, label="measured step (at touchdown)")
    ax.set_ylabel("step length (m)")
    ax.set_title("The step length as the control input: target, reference and measured steps")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    ax.grid(True, alpha=0.3)
    ax = axes[1]
    ax.axhspan(
        -1e3 * tolerance_m,
        1e3 * tolerance_m,
        color="tab:green",
        alpha=0.15,
        lw=0,
        label=f"±{1e3 * tolerance_m:g} mm: settled",
    )
    ax.plot(steps, 1e3 * (records[:, 3] - targets), "o-", color="tab:blue", ms=4, lw=0.8)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel("measured − target\n(mm)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    ax.grid(True, alpha=0.3)
    ax = axes[2]
    ax.plot(steps, records[:, 3] / np.maximum(records[:, 4], 1e-9), "o-", color="tab:purple", ms=4)
    ax.set_ylabel("mean hip speed\nover the step (m/s)")
    ax.set_xlabel("step count (completed support-leg exchanges)")
    ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    return fig


def walk_plots(result, output_dir, scenario=None) -> None:
    """The walk's figures; the limits drawn are the scenario's (or nominal)."""
    arrays = result.logs
    if len(arrays["t"]) < 2:
        return
    torque_limit = scenario.controller.torque_limit_Nm if scenario else None
    friction = scenario.plant.contact.friction if scenario else None
    robot = scenario.robot if scenario else None
    tracking_figure(arrays, output_dir / "tracking_and_torques.png", torque_limit)
    terrain = make_profile(scenario.terrain) if scenario else None
    forces = output_dir / "reaction_forces.png"
    if np.isfinite(arrays["foot_forces"]).any():
        forces_figure(arrays, forces, friction, terrain, robot)
    else:  # not measured (on hardware: no foot sensors): nothing to draw
        forces.unlink(missing_ok=True)
    phase_portrait_figure(arrays, output_dir / "phase_portrait.png", robot=robot)
    step_lengths_figure(arrays, output_dir / "step_lengths.png")


def envelope_figure(results, path):
    """The robustness envelope, one row per bisection (the range that passes)
    and per sweep (pass/fail marks), each on its own axis: the fields have
    different units."""
    limits, sweeps = results["limits"], results.get("sweep_summary", [])
    rows = [("limit", lim) for lim in limits] + [("sweep", sw) for sw in sweeps]
    fig, axes = _subplots(len(rows), 1, figsize=(8, 0.75 * len(rows) + 1.0), squeeze=False)
    for ax, (kind, row) in zip(axes[:, 0], rows):
        if kind == "limit":
            for value, ok in row["tried"]:
                ax.plot(value, 0, "o", color="tab:green" if ok else "tab:red", ms=5)
            ax.plot(
                [row["start"], row["largest_passing"]], [0, 0], color="tab:green", lw=5, alpha=0.5
            )
            ax.axvline(row["start"], color="k", lw=0.6)
        else:
            for value, ok in zip(row["values"], row["passed"]):
                ax.plot(value, 0, "s", color="tab:green" if ok else "tab:red", ms=6)
        ax.set_yticks([])
        ax.set_ylabel(row["label"], rotation=0, ha="right", va="center", fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
    axes[0, 0].set_title(
        "Robustness envelope: green passes, red fails (bar: nominal to largest passing)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def stick_figure(run, path, title, terrain_height=None, robot=None):
    """Fig. 8: the robot every 0.25 s over the walk (torso, legs, ground)."""
    fig, ax = _subplots(figsize=(11, 3.2))
    times, states = run["t"], run["states"]
    for k in range(0, len(times), 25):
        p = stick_points(states[k, :7], robot=robot)
        ax.plot(p[:2, 0], p[:2, 1], color="tab:blue", lw=1.2)
        ax.plot(p[[1, 2, 3], 0], p[[1, 2, 3], 1], color="tab:red", lw=0.9)
        ax.plot(p[[1, 4, 5], 0], p[[1, 4, 5], 1], color="tab:green", lw=0.9)
    if terrain_height is not None:
        x = np.linspace(states[0, 0] - 0.3, states[-1, 0] + 0.3, 600)
        ax.fill_between(x, terrain_height(x), -0.05, color="0.75", step="post")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def step_speed_figure(runs: dict, labels: dict, path):
    """Fig. 9: the average hip speed of each step against time."""
    fig, ax = _subplots(figsize=(8, 4.2))
    for key, label in labels.items():
        r = runs[key]["records"]
        if len(r):
            ax.plot(r[:, 0], r[:, 3] / np.maximum(r[:, 4], 1e-9), "o-", ms=3, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("mean hip speed over the step (m/s)")
    ax.set_title("Average forward speed under persistent and impulsive disturbances")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def phase_figure(runs: dict, labels: dict, path, title):
    """Figs. 10-11: Θ against Θ̇ for one or more runs."""
    fig, ax = _subplots(figsize=(6.5, 5))
    for key, label in labels.items():
        run = runs[key]
        ax.plot(np.degrees(run["theta"]), np.degrees(run["theta_dot"]), lw=0.7, label=label)
    ax.set_xlabel("Θ, virtual-leg angle (deg)")
    ax.set_ylabel(THETA_RATE_LABEL)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def report_figures(runs: dict, output, folder, titles: dict, robot=None) -> list[tuple[str, str]]:
    """The report's figures of a robot's runs (scenarios of `folder`, their
    `titles` by file name); returns (file name, caption) pairs."""
    figures = []
    for key, name, caption in (
        ("slopes.yaml", "fig8a_slopes.png", "Fig. 8a: walking up +3°, flat and down -3°"),
        ("stairs.yaml", "fig8b_stairs.png", f"Fig. 8b: {titles.get('stairs.yaml')}"),
    ):
        profile = make_profile(load_scenario(folder / key).terrain)
        stick_figure(runs[key], output / name, caption, profile.height, robot)
        figures.append((name, caption))
    step_speed_figure(
        runs,
        {
            "walk.yaml": "nominal",
            "push_forward.yaml": f"{titles.get('push_forward.yaml')} on the hip",
            "push_backward.yaml": f"{titles.get('push_backward.yaml')} on the hip",
            "torque_impulse.yaml": f"{titles.get('torque_impulse.yaml')} after 10 steps",
        },
        output / "fig9_speed.png",
    )
    figures.append(("fig9_speed.png", "Fig. 9: average hip speed under disturbances"))
    phase_figure(
        runs,
        {"torque_impulse.yaml": "torque impulses", "walk.yaml": "nominal"},
        output / "fig10_phase.png",
        "Fig. 10: back to the limit cycle after impulses",
    )
    figures.append(("fig10_phase.png", "Fig. 10: phase portrait after the impulses"))
    phase_figure(
        runs,
        {"mass_80.yaml": "masses 80 %", "walk.yaml": "100 %", "mass_120.yaml": "masses 120 %"},
        output / "fig11_masses.png",
        "Fig. 11: Θ against dΘ/dt with mismatched masses",
    )
    figures.append(("fig11_masses.png", "Fig. 11: Θ-Θ̇ for masses of 80, 100 and 120 %"))
    return figures
