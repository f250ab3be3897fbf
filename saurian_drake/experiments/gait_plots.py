"""Figures of a gait library (`saurian gaits --plot`): the q_d_aux(Θ, sl)
surfaces, the joint references of its gaits and their hybrid zero dynamics."""

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from saurian_drake.gaits.library import GaitLibrary
from saurian_drake.gaits.zero_dynamics import HybridZeroDynamics

PLOT_FILES = (
    "gait_surfaces.png",
    "gait_joint_trajectories.png",
    "zero_dynamics_phase_portrait.png",
)


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def plot_library(library: GaitLibrary, directory: Path) -> list[Path]:
    """Draws the surfaces, the joint trajectories and the phase portrait."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    figures = (_surfaces_figure, _joints_figure, _phase_portrait_figure)
    return [_save(figure(library), directory / name) for figure, name in zip(figures, PLOT_FILES)]


_JOINT_TITLES = (
    "stance hip h_st",
    "swing hip h_sw",
    "stance knee k_st",
    "swing knee k_sw",
)


def _surfaces_figure(library: GaitLibrary) -> Figure:
    surf = library.surfaces
    sl_lo, sl_hi = surf.step_length_range_m
    s, sl = np.meshgrid(np.linspace(0, 1, 30), np.linspace(sl_lo, sl_hi, 30))
    theta = surf.theta_plus(sl) + s * (surf.theta_minus(sl) - surf.theta_plus(sl))
    values = surf.q_d(theta, sl)
    fig = Figure(figsize=(11, 9))
    fig.suptitle(
        "Virtual-constraint surfaces q_d_aux(Θ, sl) (Sec. 5.2); black: library gaits; "
        f"fit error ≤ {np.degrees(surf.max_error_rad):.2f}°\n"
        "drawn over Θ⁻(sl) ≤ Θ ≤ Θ⁺(sl) only (grey on the floor), the range the controller "
        "evaluates them in"
    )
    edge_sl = np.linspace(sl_lo, sl_hi, 30)
    edge_theta = np.degrees(
        np.concatenate([surf.theta_plus(edge_sl), surf.theta_minus(edge_sl)[::-1]])
    )
    edge_sl = np.concatenate([edge_sl, edge_sl[::-1]])
    for j in range(4):
        ax = fig.add_subplot(2, 2, j + 1, projection="3d")
        ax.plot_surface(np.degrees(theta), sl, np.degrees(values[j]), cmap="viridis", alpha=0.8)
        floor = np.degrees(values[j]).min()
        ax.plot(
            np.append(edge_theta, edge_theta[0]),
            np.append(edge_sl, edge_sl[0]),
            np.full(edge_sl.size + 1, floor),
            color="0.5",
            lw=1,
        )
        for g in library.gaits:
            th = np.linspace(g.constraints.theta_plus, g.constraints.theta_minus, 50)
            ax.plot(
                np.degrees(th),
                np.full_like(th, g.step_length_m),
                np.degrees(g.constraints.q_b(th)[j]),
                color="k",
                lw=1,
            )
        ax.set_title(_JOINT_TITLES[j])
        ax.set_xlabel("Θ (deg)")
        ax.set_ylabel("step length sl (m)")
        ax.set_zlabel("angle (deg)")
    return fig


def _joints_figure(library: GaitLibrary) -> Figure:
    fig = Figure(figsize=(13, 7.5), layout="constrained")
    fig.suptitle("Joint references of the library gaits over one step (phase s of eq. 40)")
    axes = fig.subplots(2, 3)
    titles = _JOINT_TITLES + ("torso pitch q_T (unactuated)",)
    s = np.linspace(0, 1, 101)
    colors = [f"C{i % 10}" for i in range(len(library.gaits))]
    for g, color in zip(library.gaits, colors):
        hzd = HybridZeroDynamics(g.constraints)
        theta = g.constraints.theta_plus + s * g.constraints.theta_span
        q, _, _ = hzd.configuration(theta)
        label = f"sl = {g.step_length_m:.2f} m"
        for j in range(5):
            axes.flat[j].plot(s, np.degrees(q[j]), color=color, label=label)
        foot = np.array([hzd.model.swing_foot_position(q[:, i]) for i in range(s.size)])
        axes.flat[5].plot(foot[:, 0], foot[:, 1] * 100, color=color)
    for ax, title in zip(axes.flat[:5], titles):
        ax.set_title(title)
        ax.set_xlabel("phase s (-)")
        ax.set_ylabel("angle (deg)")
        ax.grid(True, alpha=0.3)
    axes.flat[5].set_title("swing foot path (relative to the stance foot)")
    axes.flat[5].set_xlabel("x (m)")
    axes.flat[5].set_ylabel("height (cm)")
    axes.flat[5].grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize=7)
    return fig


def _phase_portrait_figure(library: GaitLibrary) -> Figure:
    fig = Figure(figsize=(12, 5), layout="constrained")
    fig.suptitle("Hybrid zero dynamics z = [η₁, Θ] (A.10-A.11)")
    left, right = fig.subplots(1, 2)
    for i, g in enumerate(library.gaits):
        hzd = HybridZeroDynamics(g.constraints)
        z_plus = hzd.impact(g.fixed_point)
        step = hzd.integrate_step(z_plus)
        color = f"C{i % 10}"
        left.plot(
            np.degrees(step.z[1]),
            step.z[0],
            color=color,
            label=f"sl = {g.step_length_m:.2f} m",
        )
        left.plot(
            np.degrees([g.fixed_point[1], z_plus[1]]),
            [g.fixed_point[0], z_plus[0]],
            color=color,
            ls=":",
        )
        left.annotate(
            f"{g.step_length_m:.2f}",
            (np.degrees(z_plus[1]), z_plus[0]),
            xytext=(4, 0),
            textcoords="offset points",
            va="center",
            fontsize=7,
            color=color,
        )
    left.set_title("periodic orbits, one per step length sl in m (dotted: impact Δ_z)")
    left.set_xlabel("Θ (deg)")
    left.set_ylabel("η₁, angular momentum about the stance foot (kg·m²/s)")
    left.grid(True, alpha=0.3)
    left.legend(fontsize=7)
    # Convergence from perturbed pre-impact states, for the middle gait.
    g = library.gaits[len(library.gaits) // 2]
    hzd = HybridZeroDynamics(g.constraints)
    for factor, color in ((0.9, "C3"), (1.2, "C2")):
        z = np.array([factor * g.fixed_point[0], g.fixed_point[1]])
        for k in range(4):
            step = hzd.integrate_step(hzd.impact(z))
            shade = 1 - 0.2 * k
            right.plot(np.degrees(step.z[1]), step.z[0], color=color, alpha=shade)
            # Each step's number at its start (Θ⁺, right), where the curves part.
            right.annotate(
                f"{k + 1}",
                (np.degrees(step.z[1][0]), step.z[0][0]),
                xytext=(4, 0),
                textcoords="offset points",
                va="center",
                fontsize=8,
                color=color,
                alpha=shade,
            )
            z = step.z_minus
        right.plot([], [], color=color, label=f"η₁⁻(0) = {factor}·η₁⁻*")
    for k in range(4):
        right.plot([], [], color="0.3", alpha=1 - 0.2 * k, label=f"step {k + 1}")
    step = hzd.integrate_step(hzd.impact(g.fixed_point))
    right.plot(np.degrees(step.z[1]), step.z[0], "k--", label="periodic orbit")
    right.set_title(
        f"sl = {g.step_length_m:.2f} m: four steps from perturbed states "
        f"(|λ| = {g.poincare_eigenvalues_abs[0]:.3f});\nstep 1 darkest, 4 lightest, "
        "numbered at Θ⁺"
    )
    right.set_xlabel("Θ (deg)")
    right.set_ylabel("η₁ (kg·m²/s)")
    right.grid(True, alpha=0.3)
    right.legend(fontsize=8)
    return fig
