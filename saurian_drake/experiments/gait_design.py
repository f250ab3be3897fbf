"""Designing and showing the gait library (`saurian design-gaits`, `saurian gaits`).

`design_and_save` designs a library at the given step lengths and writes it;
`format_table` is its per-gait table; `parse_step_lengths` reads the step
lengths' list or range.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from saurian_drake.errors import SaurianError
from saurian_drake.gaits.design import DesignSettings, design_library
from saurian_drake.gaits.library import GaitLibrary, load_library, save_library
from saurian_drake.model.robot import load_robot

# Sec. 6.1 of the paper: |λ(Φ)| of its gait under the GPI controller.
PAPER_EIGENVALUES_ABS = (0.2754, 0.7753)


class StepLengthError(SaurianError):
    """--step-lengths is not a list or a start:stop:step range."""


def shipped_settings(robot=None) -> dict:
    """What each of the robot's libraries is designed with, beyond the
    defaults (its robot file's `libraries`): by name, the speed target (m/s;
    None: free) and the surfaces' degree."""
    return {
        library.name: {
            "speed_target": library.speed_target_mps,
            "surface_degree": library.surface_degree,
        }
        for library in load_robot(robot).file.libraries
    }


def default_step_lengths(robot=None) -> str:
    """The robot's range of step lengths, as `--step-lengths` writes it."""
    design = load_robot(robot).file.gait_design
    lo, hi = design.step_lengths_m
    return f"{lo:g}:{hi:g}:{design.step_length_spacing_m:g}"


def parse_step_lengths(text: str) -> list[float]:
    """'0.13:0.20:0.01' (inclusive) or '0.13,0.15,0.2' -> step lengths (m)."""
    option = f"--step-lengths {text!r}"
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
        else:
            values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise StepLengthError(f"{option}: use start:stop:step or a comma list (m)") from None
    if ":" in text:
        if not all(np.isfinite([start, stop, step])):
            raise StepLengthError(f"{option}: start, stop and step must be finite (m)")
        if step <= 0:
            raise StepLengthError(f"{option}: the step must be positive, got {step:g} m")
        if stop < start:
            raise StepLengthError(
                f"{option}: the range runs backwards ({start:g} > {stop:g}); "
                f"write {stop:g}:{start:g}:{step:g}"
            )
        n = round((stop - start) / step) + 1
        values = [round(start + i * step, 10) for i in range(n)]
    if not values:
        raise StepLengthError(f"{option}: names no step length (m)")
    if not all(np.isfinite(values)) or min(values) <= 0:
        raise StepLengthError(f"{option}: needs positive lengths (m)")
    return values


def design_and_save(
    step_lengths: list[float], settings: DesignSettings, output: Path
) -> tuple[GaitLibrary, Path]:
    """Designs one gait per step length (m) and the surfaces, writes the
    library to `output` and forgets the libraries loaded before; returns the
    library and the file written."""
    library = design_library(step_lengths, settings, progress=True)
    path = save_library(library, output)
    load_library.cache_clear()
    return library, path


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
    if load_robot(library.settings.get("robot")).file.is_the_papers:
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
