"""Figures of a walk, like the paper's Figs. 6 and 7 and the Θ-Θ̇ portrait."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from saurian_drake.analysis import stance_forces, theta_series  # noqa: E402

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
