"""`saurian design-gaits` and `saurian gaits`: build and inspect the gait library."""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from saurian_drake.cli.arguments import positive_float, positive_int
from saurian_drake.errors import SaurianError
from saurian_drake.experiments.outputs import check_output_file, check_output_folder, staged_folder
from saurian_drake.gaits.library import (
    DEFAULT_LIBRARY,
    LIBRARIES,
    LIBRARY_PATH,
    PAPER_SPEED_MPS,
    GaitLibrary,
    library_path,
    load_library,
    read_library,
    save_library,
)
from saurian_drake.model.robot import FRICTION_COEFFICIENT, TORQUE_LIMIT_NM

log = logging.getLogger(__name__)

DEFAULT_STEP_LENGTHS = "0.13:0.20:0.01"
# Sec. 6.1 of the paper: |λ(Φ)| of its gait under the GPI controller.
PAPER_EIGENVALUES_ABS = (0.2754, 0.7753)


class StepLengthError(SaurianError):
    """--step-lengths is not a list or a start:stop:step range."""


# What each shipped library is designed with, beyond the defaults: the speed
# target (m/s; None: free) and the surfaces' degree.
SHIPPED_SETTINGS = {
    "efficient": {"speed_target": None, "surface_degree": 4},
    "paper": {"speed_target": PAPER_SPEED_MPS, "surface_degree": 7},
}


def parse_step_lengths(text: str) -> list[float]:
    """'0.13:0.20:0.01' (inclusive) or '0.13,0.15,0.2' -> step lengths (m)."""
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            n = round((stop - start) / step) + 1
            values = [round(start + i * step, 10) for i in range(n)]
        else:
            values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise StepLengthError(
            f"--step-lengths {text!r}: use start:stop:step or a comma list (m)"
        ) from None
    if not values or min(values) <= 0:
        raise StepLengthError(f"--step-lengths {text!r}: needs positive lengths (m)")
    return values


DEFAULT_OUTPUT = Path("results/gait_library.json")


def register(subparsers) -> None:
    design = subparsers.add_parser(
        "design-gaits",
        help="optimize the Bézier gait library and its surfaces (Sec. 5.1-5.2)",
        description="Designs one gait per step length with the zero dynamics as "
        "the behavioural constraint, checks each with the ODE zero dynamics, fits "
        "the q_d_aux(Θ, sl) surfaces and writes the library file: to --output "
        f"({DEFAULT_OUTPUT} by default; `saurian gaits --library FILE` shows it). "
        "The shipped libraries that the walks use (`efficient`, "
        "saurian_drake/data/gait_library.json, and `paper`, every gait at 0.42 m/s, "
        "saurian_drake/data/gait_library_paper.json) are replaced only with "
        "--update-shipped [NAME].",
    )
    target = design.add_mutually_exclusive_group()
    target.add_argument(
        "--output",
        type=Path,
        default=DEFAULT_OUTPUT,
        metavar="FILE.json",
        help=f"library file to write (default: {DEFAULT_OUTPUT})",
    )
    target.add_argument(
        "--update-shipped",
        nargs="?",
        const=DEFAULT_LIBRARY,
        choices=sorted(LIBRARIES),
        metavar="NAME",
        help="overwrite a shipped library instead, which the walks use: "
        f"{DEFAULT_LIBRARY} (the default, {LIBRARY_PATH.name}) or paper (designed "
        f"with --speed-target {PAPER_SPEED_MPS} --surface-degree 7)",
    )
    design.add_argument(
        "--degree", type=positive_int, help="Bézier degree M (default: DesignSettings.degree, 4)"
    )
    design.add_argument(
        "--step-lengths",
        default=DEFAULT_STEP_LENGTHS,
        help="start:stop:step (inclusive) or a comma list, m",
    )
    design.add_argument(
        "--speed-target",
        type=positive_float,
        metavar="MPS",
        help="average forward speed over a step, m/s, a constraint like the step length "
        "(where the constraints do not allow it, each gait takes the nearest they do); "
        "default: free, the least effort",
    )
    design.add_argument(
        "--surface-degree",
        type=positive_int,
        help="degree of the q_d_aux(Θ, sl) surfaces in Θ and in sl "
        "(default: DesignSettings.surface_degree, 4)",
    )
    design.add_argument(
        "--friction",
        type=positive_float,
        default=FRICTION_COEFFICIENT,
        help="friction coefficient μ",
    )
    design.add_argument(
        "--torque-limit",
        type=positive_float,
        default=TORQUE_LIMIT_NM,
        help="actuator limit, N·m",
    )
    design.set_defaults(func=design_gaits_command)

    show = subparsers.add_parser(
        "gaits",
        help="show the gait library",
        description="Prints the gait library's table, or its JSON, or draws it.",
    )
    show.add_argument(
        "--json",
        action="store_true",
        help="print the gaits as one JSON array, an object per gait",
    )
    show.add_argument("--plot", type=Path, metavar="DIR", help="draw the figures into DIR")
    show.add_argument(
        "--library",
        default=DEFAULT_LIBRARY,
        metavar="NAME|FILE.json",
        help=f"a shipped library ({', '.join(LIBRARIES)}; default {DEFAULT_LIBRARY}) "
        "or a library file",
    )
    show.set_defaults(func=gaits_command)


def design_gaits_command(args: argparse.Namespace) -> int:
    from saurian_drake.gaits.design import DesignSettings, design_library

    chosen = {"speed_target": args.speed_target, "surface_degree": args.surface_degree}
    if args.update_shipped is not None:
        shipped = SHIPPED_SETTINGS[args.update_shipped]
        for name, value in chosen.items():
            if value is not None and value != shipped[name]:
                option = "--" + name.replace("_", "-")
                raise SaurianError(
                    f"--update-shipped {args.update_shipped}: that library is designed with "
                    f"{option} {shipped[name]}, not {value}"
                )
        chosen = shipped
    settings = DesignSettings(
        degree=args.degree or DesignSettings.degree,
        friction_coefficient=args.friction,
        torque_limit_Nm=args.torque_limit,
        speed_target_mps=chosen["speed_target"],
        surface_degree=chosen["surface_degree"] or DesignSettings.surface_degree,
    )
    step_lengths = parse_step_lengths(args.step_lengths)
    shipped_path = None if args.update_shipped is None else LIBRARIES[args.update_shipped]
    output = check_output_file(shipped_path or args.output)
    start = time.perf_counter()
    library = design_library(step_lengths, settings, progress=True)
    path = save_library(library, output)
    load_library.cache_clear()
    wall = time.perf_counter() - start
    log.info("wrote %s (%.1f kB)", path, path.stat().st_size / 1e3)
    print(format_table(library))
    print(f"design wall time: {wall:.1f} s")
    if args.update_shipped is None:
        log.info("the walks still use the shipped libraries (--update-shipped [NAME] replaces one)")
    return 0


PLOT_FILES = (
    "gait_surfaces.png",
    "gait_joint_trajectories.png",
    "zero_dynamics_phase_portrait.png",
)


def gaits_command(args: argparse.Namespace) -> int:
    path = library_path(args.library)
    if args.library not in LIBRARIES and not path.is_file():
        raise SaurianError(
            f"--library {args.library!r}: neither a shipped library "
            f"({', '.join(LIBRARIES)}) nor a file"
        )
    library = read_library(path)
    if args.plot is not None:
        check_output_folder(args.plot, "--plot")
    if args.json:
        print(json.dumps([g.to_json() for g in library.gaits], indent=1))
    else:
        print(format_table(library))
    if args.plot is not None:
        with staged_folder(args.plot, PLOT_FILES) as staging:
            plot_library(library, staging)
        for name in PLOT_FILES:
            log.info("wrote %s", args.plot / name)
    return 0


def format_table(library: GaitLibrary) -> str:
    """The per-gait table, the surface fit error and the paper's eigenvalues."""
    head = (
        f"{'sl m':>5} {'T s':>6} {'v m/s':>6} {'|u| N·m':>8} {'min Fv N':>8} "
        f"{'|Fh/Fv|':>7} {'CoT':>6} {'|λ1|':>7} {'|λ2|':>9} {'|q̇| rad/s':>10}"
    )
    rows = [head]
    target = library.settings.get("speed_target_mps")
    for g in library.gaits:
        lam = g.poincare_eigenvalues_abs
        rows.append(
            f"{g.step_length_m:5.3f} {g.period_s:6.3f} {g.speed_mps:6.3f} "
            f"{g.max_torque_Nm:8.2f} {g.min_normal_force_N:8.1f} "
            f"{g.max_friction_ratio:7.3f} {g.cost_of_transport:6.3f} "
            f"{lam[0]:7.4f} {lam[1]:9.2e} {g.max_joint_rate_radps:10.2f}"
        )
    if target is not None:
        short = [g for g in library.gaits if abs(g.speed_mps - target) > 1e-3]
        rows.append(
            f"speed target {target} m/s: "
            + (
                "every gait walks at it"
                if not short
                else "not reached at "
                + ", ".join(f"{g.step_length_m:.3f} m ({g.speed_mps:.3f} m/s)" for g in short)
            )
        )
    s = library.surfaces
    rows.append(
        f"paper (Sec. 6.1, full closed loop): |λ| = "
        f"{PAPER_EIGENVALUES_ABS[0]}, {PAPER_EIGENVALUES_ABS[1]}; ours are of the "
        "restricted map on z⁻, whose guard is a fixed Θ (one eigenvalue 0)"
    )
    rows.append(
        f"surface fit error (max over the library): {s.max_error_rad:.4f} rad "
        f"(per joint {np.array2string(s.max_error_per_joint_rad, precision=4)}); "
        f"Θ± fits {s.max_theta_range_error_rad:.1e} rad"
        + (
            "; the surfaces interpolate the gaits in sl (0 there by construction)"
            if s.coefficients.shape[-1] >= len(library.gaits)
            else ""
        )
    )
    return "\n".join(rows)


# ---- figures ----------------------------------------------------------------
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
    from saurian_drake.gaits.zero_dynamics import HybridZeroDynamics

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
    from saurian_drake.gaits.zero_dynamics import HybridZeroDynamics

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
