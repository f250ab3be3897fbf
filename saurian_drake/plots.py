"""Figures of a walk, like the paper's Figs. 6 and 7 and the Θ-Θ̇ portrait."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from saurian_drake.analysis import stance_forces, stick_points, theta_series  # noqa: E402

JOINT_LABELS = ("left hip $h_l$", "right hip $h_r$", "left knee $k_l$", "right knee $k_r$")


def _exchanges(ax, arrays):
    for t in arrays["t"][np.flatnonzero(np.diff(arrays["step_count"]) > 0) + 1]:
        ax.axvline(t, color="0.85", lw=0.6, zorder=0)


def tracking_figure(arrays, path):
    """Fig. 6: joint angles against their references, and the torques."""
    t = arrays["t"]
    fig, axes = plt.subplots(5, 1, figsize=(9, 11), sharex=True)
    for j, ax in enumerate(axes[:4]):
        _exchanges(ax, arrays)
        ax.plot(t, np.degrees(arrays["joints"][:, j]), label="measured")
        ax.plot(t, np.degrees(arrays["references"][:, j]), "--", label="reference $q_d$")
        ax.set_ylabel(f"{JOINT_LABELS[j]}\n(deg)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("Joint tracking by the GPI controller (grey lines: support-leg exchanges)")
    ax = axes[4]
    _exchanges(ax, arrays)
    for j in range(4):
        ax.plot(t, arrays["torques"][:, j], lw=0.8, label=JOINT_LABELS[j])
    ax.axhline(5, color="r", lw=0.8, ls=":")
    ax.axhline(-5, color="r", lw=0.8, ls=":", label="±5 N·m limit")
    ax.set_ylabel("torque (N·m)")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right", fontsize=7, ncol=5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def forces_figure(arrays, path, friction=0.6):
    """Fig. 7: reaction forces on the stance foot and their ratio."""
    t = arrays["t"]
    f = stance_forces(arrays)
    ratio = np.abs(f[:, 0]) / np.maximum(f[:, 1], 1e-9)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    _exchanges(axes[0], arrays)
    axes[0].plot(t, f[:, 1], label="normal $F_v$")
    axes[0].plot(t, f[:, 0], label="tangential $F_h$")
    axes[0].axhline(0, color="k", lw=0.6)
    axes[0].set_ylabel("force on the stance foot (N)")
    axes[0].set_title("Ground reaction on the stance foot")
    axes[0].legend(loc="upper right", fontsize=8)
    _exchanges(axes[1], arrays)
    axes[1].plot(t, ratio, label="$|F_h / F_v|$")
    axes[1].axhline(friction, color="r", ls=":", label=f"friction coefficient μ = {friction}")
    axes[1].set_ylim(0, max(1.0, friction * 1.5))
    axes[1].set_ylabel("friction ratio (-)")
    axes[1].set_xlabel("time (s)")
    axes[1].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def phase_portrait_figure(arrays, path, parameters=None, title=None):
    """Θ against Θ̇ over the walk: the limit cycle of the zero dynamics."""
    theta, theta_dot = theta_series(arrays, parameters)
    fig, ax = plt.subplots(figsize=(6.5, 5))
    sc = ax.scatter(np.degrees(theta), np.degrees(theta_dot), c=arrays["t"], s=1.5, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="time (s)")
    ax.set_xlabel("Θ, virtual-leg angle (deg)")
    ax.set_ylabel("Θ̇ (deg/s)")
    ax.set_title(title or "Zero-dynamics phase portrait")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def walk_plots(result, output_dir) -> None:
    arrays = result.logs
    if len(arrays["t"]) < 2:
        return
    tracking_figure(arrays, output_dir / "tracking_and_torques.png")
    forces_figure(arrays, output_dir / "reaction_forces.png")
    phase_portrait_figure(arrays, output_dir / "phase_portrait.png")


def envelope_figure(results, path):
    """The robustness envelope, one row per bisection (the range that passes)
    and per sweep (pass/fail marks), each on its own axis: the fields have
    different units."""
    limits, sweeps = results["limits"], results.get("sweep_summary", [])
    rows = [("limit", lim) for lim in limits] + [("sweep", sw) for sw in sweeps]
    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 0.75 * len(rows) + 1.0), squeeze=False)
    for ax, (kind, row) in zip(axes[:, 0], rows):
        if kind == "limit":
            for value, ok in row["tried"]:
                ax.plot(value, 0, "o", color="tab:green" if ok else "tab:red", ms=5)
            ax.plot([row["start"], row["largest_passing"]], [0, 0], color="tab:green", lw=5, alpha=0.5)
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
    plt.close(fig)


def stick_figure(run, path, title, terrain_height=None):
    """Fig. 8: the robot every 0.25 s over the walk (torso, legs, ground)."""
    fig, ax = plt.subplots(figsize=(11, 3.2))
    times, states = run["t"], run["states"]
    for k in range(0, len(times), 25):
        p = stick_points(states[k, :7])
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
    plt.close(fig)


def step_speed_figure(runs: dict, labels: dict, path):
    """Fig. 9: the average hip speed of each step against time."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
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
    plt.close(fig)


def phase_figure(runs: dict, labels: dict, path, title):
    """Figs. 10-11: Θ against Θ̇ for one or more runs."""
    fig, ax = plt.subplots(figsize=(6.5, 5))
    for key, label in labels.items():
        run = runs[key]
        ax.plot(np.degrees(run["theta"]), np.degrees(run["theta_dot"]), lw=0.7, label=label)
    ax.set_xlabel("Θ, virtual-leg angle (deg)")
    ax.set_ylabel("Θ̇ (deg/s)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report_figures(runs: dict, output) -> list[tuple[str, str]]:
    """The report's figures; returns (file name, caption) pairs."""
    from saurian_drake.scenario import load_scenario
    from saurian_drake.terrain import make_profile

    figures = []
    for key, name, caption in (
        ("slopes.yaml", "fig8a_slopes.png", "Fig. 8a: walking up +3°, flat and down -3°"),
        ("stairs.yaml", "fig8b_stairs.png", "Fig. 8b: steps of ±10 mm"),
    ):
        profile = make_profile(load_scenario(_diagram(key)).terrain)
        stick_figure(runs[key], output / name, caption, profile.height)
        figures.append((name, caption))
    step_speed_figure(
        runs,
        {
            "walk.yaml": "nominal",
            "push_forward.yaml": "+0.4 N on the hip",
            "push_backward.yaml": "-0.4 N on the hip",
            "torque_impulse.yaml": "±2 N·m impulses after 10 steps",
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
        "Fig. 11: Θ-Θ̇ with mismatched masses",
    )
    figures.append(("fig11_masses.png", "Fig. 11: Θ-Θ̇ for masses of 80, 100 and 120 %"))
    return figures


def _diagram(name):
    from pathlib import Path

    return Path(__file__).resolve().parent.parent / "diagrams" / name
