"""The gait library: one Bézier gait per step length and the surfaces of Sec. 5.2.

A robot's libraries ship in its folder, named in its robot file and chosen
by name (a scenario's `gait.library`): Saurian's `efficient`
(`urdf/saurian/efficient.json`), the least torque effort per metre at
whatever speed that gives, and `paper` (`urdf/saurian/paper.json`), the same
design with every gait walking at the paper's speed (Sec. 6.1); RABBIT's
`rabbit`. Each file holds, per gait, the
coefficients, the fixed point of the Poincaré map and its Jacobian, and the
figures a user checks (period, speed, torques, joint rates, forces, cost of
transport);
and four 5x5 polynomial surfaces q_d_aux(Θ, sl) (degree 4 in Θ and in sl)
fitted to all gaits, with fits of Θ⁺(sl) and Θ⁻(sl) so a controller can
normalise s for any sl in the library's range. Walking never optimizes.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import numpy as np
from numpy.polynomial import polynomial

from saurian_drake.errors import SaurianError
from saurian_drake.gaits.bezier import VirtualConstraints
from saurian_drake.model.robot import Robot, load_robot

# 2: gaits designed with a joint-rate bound, and max_joint_rate_radps stored.
FORMAT_VERSION = 2
JOINT_ORDER = ("h_stance", "h_swing", "k_stance", "k_swing")
# The surfaces' default degree in Θ and in sl: 5x5 coefficients per joint.
SURFACE_DEGREE = 4


class GaitLibraryError(SaurianError):
    """The gait library file is missing, of another version, or malformed."""


@dataclasses.dataclass
class Gait:
    """One periodic gait and its analysis."""

    step_length_m: float
    constraints: VirtualConstraints
    # Pre-impact fixed point z⁻* = [η₁ (kg·m²/s), Θ (rad)] of the return map.
    fixed_point: np.ndarray
    # Jacobian Φ of the restricted return map at z⁻* (eq. 37).
    poincare_jacobian: np.ndarray
    # |λ(Φ)|, largest first.
    poincare_eigenvalues_abs: np.ndarray
    # δ = η₁⁺/η₁⁻ at impact.
    momentum_ratio: float
    period_s: float
    speed_mps: float
    max_torque_Nm: float
    # Largest |q̇_j| of the actuated joints over the orbit, the post- and
    # pre-impact states included (rad/s).
    max_joint_rate_radps: float
    min_normal_force_N: float
    max_friction_ratio: float
    cost_of_transport: float
    # Lowest swing-foot height over s in [0.2, 0.8], and the highest (m).
    min_mid_step_clearance_m: float
    max_swing_foot_height_m: float
    # Margin of each constraint on the dense re-check (≥ 0 is met), SI units.
    margins: dict[str, float]

    def to_json(self) -> dict:
        vc = self.constraints
        return {
            "step_length_m": self.step_length_m,
            "period_s": self.period_s,
            "speed_mps": self.speed_mps,
            "max_torque_Nm": self.max_torque_Nm,
            "max_joint_rate_radps": self.max_joint_rate_radps,
            "min_normal_force_N": self.min_normal_force_N,
            "max_friction_ratio": self.max_friction_ratio,
            "cost_of_transport": self.cost_of_transport,
            "poincare_eigenvalues_abs": self.poincare_eigenvalues_abs.tolist(),
            "poincare_jacobian": self.poincare_jacobian.tolist(),
            "fixed_point": {
                "eta1_kgm2ps": float(self.fixed_point[0]),
                "theta_rad": float(self.fixed_point[1]),
            },
            "momentum_ratio": self.momentum_ratio,
            "min_mid_step_clearance_m": self.min_mid_step_clearance_m,
            "max_swing_foot_height_m": self.max_swing_foot_height_m,
            "margins": self.margins,
            "bezier": {
                "joint_order": list(JOINT_ORDER),
                "coefficients": np.asarray(vc.coefficients).tolist(),
                "theta_plus": vc.theta_plus,
                "theta_minus": vc.theta_minus,
            },
        }

    @classmethod
    def from_json(cls, d: dict) -> Gait:
        b = d["bezier"]
        return cls(
            step_length_m=d["step_length_m"],
            constraints=VirtualConstraints(
                np.array(b["coefficients"]), b["theta_plus"], b["theta_minus"]
            ),
            fixed_point=np.array([d["fixed_point"]["eta1_kgm2ps"], d["fixed_point"]["theta_rad"]]),
            poincare_jacobian=np.array(d["poincare_jacobian"]),
            poincare_eigenvalues_abs=np.array(d["poincare_eigenvalues_abs"]),
            momentum_ratio=d["momentum_ratio"],
            period_s=d["period_s"],
            speed_mps=d["speed_mps"],
            max_torque_Nm=d["max_torque_Nm"],
            max_joint_rate_radps=d["max_joint_rate_radps"],
            min_normal_force_N=d["min_normal_force_N"],
            max_friction_ratio=d["max_friction_ratio"],
            cost_of_transport=d["cost_of_transport"],
            min_mid_step_clearance_m=d["min_mid_step_clearance_m"],
            max_swing_foot_height_m=d["max_swing_foot_height_m"],
            margins=dict(d["margins"]),
        )


@dataclasses.dataclass
class GaitSurfaces:
    """q_d_aux(Θ, sl) = Σ c_ab x^a y^b, x = (Θ - Θ_c)/Θ_w, y = (sl - sl_c)/sl_w."""

    # c[j, a, b] for joint j (q_s order), powers a of x and b of y.
    coefficients: np.ndarray
    theta_center: float
    theta_scale: float
    step_center: float
    step_scale: float
    # Power coefficients in y of Θ⁺(sl) and Θ⁻(sl).
    theta_plus_coefficients: np.ndarray
    theta_minus_coefficients: np.ndarray
    # Range of step lengths fitted (m).
    step_length_range_m: tuple[float, float]
    # Largest |q_d_aux - h| over the library, per joint and overall (rad).
    max_error_per_joint_rad: np.ndarray
    max_error_rad: float
    # Largest error of the Θ⁺(sl), Θ⁻(sl) fits at the library's gaits (rad).
    max_theta_range_error_rad: float

    def _xy(self, theta, step_length_m):
        x = (np.asarray(theta, float) - self.theta_center) / self.theta_scale
        y = (np.asarray(step_length_m, float) - self.step_center) / self.step_scale
        return np.broadcast_arrays(x, y)

    def evaluate(self, theta, step_length_m, order: int = 0) -> np.ndarray:
        """∂^order q_d_aux/∂Θ^order (rad/rad^order), shape (4, *broadcast shape)."""
        x, y = self._xy(theta, step_length_m)
        out = np.empty((4,) + x.shape)
        for j in range(4):
            c = polynomial.polyder(
                self.coefficients[j], m=order, scl=1.0 / self.theta_scale, axis=0
            )
            out[j] = polynomial.polyval2d(x, y, c)
        return out

    def q_d(self, theta, step_length_m) -> np.ndarray:
        return self.evaluate(theta, step_length_m, 0)

    def dq_d(self, theta, step_length_m) -> np.ndarray:
        return self.evaluate(theta, step_length_m, 1)

    def ddq_d(self, theta, step_length_m) -> np.ndarray:
        return self.evaluate(theta, step_length_m, 2)

    def theta_plus(self, step_length_m):
        y = (np.asarray(step_length_m, float) - self.step_center) / self.step_scale
        return polynomial.polyval(y, self.theta_plus_coefficients)

    def theta_minus(self, step_length_m):
        y = (np.asarray(step_length_m, float) - self.step_center) / self.step_scale
        return polynomial.polyval(y, self.theta_minus_coefficients)

    def phase(self, theta, step_length_m):
        """s of eq. (40) with the fitted Θ⁺(sl), Θ⁻(sl)."""
        tp = self.theta_plus(step_length_m)
        return (np.asarray(theta, float) - tp) / (self.theta_minus(step_length_m) - tp)

    def to_json(self) -> dict:
        return {
            "form": "sum_ab c[j][a][b] x^a y^b, x=(theta-theta_center)/theta_scale, "
            "y=(sl-step_center)/step_scale",
            "joint_order": list(JOINT_ORDER),
            "coefficients": self.coefficients.tolist(),
            "theta_center": self.theta_center,
            "theta_scale": self.theta_scale,
            "step_center": self.step_center,
            "step_scale": self.step_scale,
            "theta_plus_coefficients": self.theta_plus_coefficients.tolist(),
            "theta_minus_coefficients": self.theta_minus_coefficients.tolist(),
            "step_length_range_m": list(self.step_length_range_m),
            "max_error_per_joint_rad": self.max_error_per_joint_rad.tolist(),
            "max_error_rad": self.max_error_rad,
            "max_theta_range_error_rad": self.max_theta_range_error_rad,
        }

    @classmethod
    def from_json(cls, d: dict) -> GaitSurfaces:
        return cls(
            coefficients=np.array(d["coefficients"]),
            theta_center=d["theta_center"],
            theta_scale=d["theta_scale"],
            step_center=d["step_center"],
            step_scale=d["step_scale"],
            theta_plus_coefficients=np.array(d["theta_plus_coefficients"]),
            theta_minus_coefficients=np.array(d["theta_minus_coefficients"]),
            step_length_range_m=tuple(d["step_length_range_m"]),
            max_error_per_joint_rad=np.array(d["max_error_per_joint_rad"]),
            max_error_rad=d["max_error_rad"],
            max_theta_range_error_rad=d["max_theta_range_error_rad"],
        )


def fit_surfaces(
    gaits: list[Gait],
    samples: int = 41,
    check_samples: int = 601,
    degree: int = SURFACE_DEGREE,
) -> GaitSurfaces:
    """Least-squares surfaces of `degree` in Θ and in sl ((degree + 1)² per
    joint, 5x5 by default) over (Θ, sl) samples of every gait; with
    len(gaits) - 1 they interpolate the gaits in sl.

    The stated errors are the maxima over `check_samples` evenly spaced Θ per
    gait (601: every 0.1-0.2 mrad of Θ, a superset of 301 and 201 samples).
    """
    sl = np.array([g.step_length_m for g in gaits])
    theta_plus = np.array([g.constraints.theta_plus for g in gaits])
    theta_minus = np.array([g.constraints.theta_minus for g in gaits])
    theta_lo, theta_hi = theta_minus.min(), theta_plus.max()
    scales = {
        "theta_center": 0.5 * (theta_lo + theta_hi),
        "theta_scale": 0.5 * (theta_hi - theta_lo),
        "step_center": 0.5 * (sl.min() + sl.max()),
        "step_scale": max(0.5 * (sl.max() - sl.min()), 1e-3),
    }

    def samples_of(n):
        thetas = [
            np.linspace(g.constraints.theta_plus, g.constraints.theta_minus, n) for g in gaits
        ]
        values = np.hstack([g.constraints.q_b(t) for g, t in zip(gaits, thetas)])
        x = (np.concatenate(thetas) - scales["theta_center"]) / scales["theta_scale"]
        y = (np.repeat(sl, n) - scales["step_center"]) / scales["step_scale"]
        return polynomial.polyvander2d(x, y, [degree, degree]), values

    deg = min(degree, len(gaits) - 1)
    vander, values = samples_of(samples)
    shape = (degree + 1, degree + 1)
    # With fewer gaits than degree + 1, drop the sl powers the data cannot fix.
    keep = (np.arange(vander.shape[1]) % (degree + 1)) <= deg
    coefficients = np.zeros((4,) + shape)
    for j in range(4):
        c = np.zeros(vander.shape[1])
        c[keep] = np.linalg.lstsq(vander[:, keep], values[j], rcond=None)[0]
        coefficients[j] = c.reshape(shape)
    check_vander, check_values = samples_of(check_samples)
    error = np.abs(np.einsum("nk,jk->jn", check_vander, coefficients.reshape(4, -1)) - check_values)
    y = (sl - scales["step_center"]) / scales["step_scale"]
    tp = polynomial.polyfit(y, theta_plus, deg)
    tm = polynomial.polyfit(y, theta_minus, deg)
    range_error = max(
        np.max(np.abs(polynomial.polyval(y, tp) - theta_plus)),
        np.max(np.abs(polynomial.polyval(y, tm) - theta_minus)),
    )
    per_joint = error.max(axis=1)
    return GaitSurfaces(
        coefficients=coefficients,
        theta_plus_coefficients=tp,
        theta_minus_coefficients=tm,
        step_length_range_m=(float(sl.min()), float(sl.max())),
        max_error_per_joint_rad=per_joint,
        max_error_rad=float(per_joint.max()),
        max_theta_range_error_rad=float(range_error),
        **{k: float(v) for k, v in scales.items()},
    )


@dataclasses.dataclass
class GaitLibrary:
    """All gaits, their surfaces, and the settings that designed them."""

    gaits: list[Gait]
    surfaces: GaitSurfaces
    # The DesignSettings used, as plain data.
    settings: dict
    format_version: int = FORMAT_VERSION

    def gait(self, step_length_m: float) -> Gait:
        """The gait of the nearest step length."""
        return min(self.gaits, key=lambda g: abs(g.step_length_m - step_length_m))

    def to_json(self) -> dict:
        return {
            "format_version": self.format_version,
            "settings": self.settings,
            "gaits": [g.to_json() for g in self.gaits],
            "surfaces": self.surfaces.to_json(),
        }

    @classmethod
    def from_json(cls, d: dict) -> GaitLibrary:
        version = d.get("format_version")
        if version != FORMAT_VERSION:
            raise GaitLibraryError(
                f"gait library format {version!r} is not the supported {FORMAT_VERSION}; "
                "regenerate it with `saurian design-gaits`"
            )
        return cls(
            gaits=[Gait.from_json(g) for g in d["gaits"]],
            surfaces=GaitSurfaces.from_json(d["surfaces"]),
            settings=dict(d["settings"]),
            format_version=version,
        )


# What each entry of a library file holds: a number (0), a list of numbers
# (1), a matrix (2), a stack of matrices (3), a mapping of these, or
# `MARGINS` (a mapping of names to numbers).
MARGINS = "margins"
_GAIT_FIELDS = {
    "step_length_m": 0,
    "period_s": 0,
    "speed_mps": 0,
    "max_torque_Nm": 0,
    "max_joint_rate_radps": 0,
    "min_normal_force_N": 0,
    "max_friction_ratio": 0,
    "cost_of_transport": 0,
    "poincare_eigenvalues_abs": 1,
    "poincare_jacobian": 2,
    "fixed_point": {"eta1_kgm2ps": 0, "theta_rad": 0},
    "momentum_ratio": 0,
    "min_mid_step_clearance_m": 0,
    "max_swing_foot_height_m": 0,
    "margins": MARGINS,
    "bezier": {"coefficients": 2, "theta_plus": 0, "theta_minus": 0},
}
_SURFACE_FIELDS = {
    "coefficients": 3,
    "theta_center": 0,
    "theta_scale": 0,
    "step_center": 0,
    "step_scale": 0,
    "theta_plus_coefficients": 1,
    "theta_minus_coefficients": 1,
    "step_length_range_m": 1,
    "max_error_per_joint_rad": 1,
    "max_error_rad": 0,
    "max_theta_range_error_rad": 0,
}


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _value_problem(value, kind, path: str) -> tuple[str, str] | None:
    """(field, why) of the first entry of `value` that is not of `kind`."""
    if isinstance(kind, dict) or kind == MARGINS:
        if not isinstance(value, dict):
            return path, f"expected a mapping, got {value!r}"
        fields = kind if isinstance(kind, dict) else dict.fromkeys(value, 0)
        for name, sub in fields.items():
            if name not in value:
                return f"{path}.{name}", "missing"
            problem = _value_problem(value[name], sub, f"{path}.{name}")
            if problem is not None:
                return problem
        return None
    if kind == 0:
        if not _is_number(value):
            return path, f"expected a number, got {value!r}"
        if not np.isfinite(value):
            return path, f"must be finite, got {value!r}"
        return None
    if not isinstance(value, list) or not value:
        return path, f"expected a non-empty list, got {value!r}"
    for i, entry in enumerate(value):
        problem = _value_problem(entry, kind - 1, f"{path}[{i}]")
        if problem is not None:
            return problem
    if kind > 1 and len({np.shape(entry) for entry in value}) > 1:
        return path, "its rows differ in length"
    return None


def library_data_problem(d) -> tuple[str, str] | None:
    """(field, why) of the first entry of a library file's data `d` (its
    parsed JSON) that the walk cannot use, or None: a missing or non-numeric
    entry, a NaN or an infinity, no gaits, a gait's Bézier coefficients not
    4 rows (one per joint, `JOINT_ORDER`) or its Θ⁺ = Θ⁻, surfaces that are
    not 4 square matrices."""
    if not isinstance(d, dict):
        return "", f"expected a mapping, got {type(d).__name__}"
    for name in ("format_version", "settings", "gaits", "surfaces"):
        if name not in d:
            return name, "missing"
    if not isinstance(d["settings"], dict):
        return "settings", f"expected a mapping, got {d['settings']!r}"
    gaits = d["gaits"]
    if not isinstance(gaits, list) or not gaits:
        return "gaits", f"expected a non-empty list of gaits, got {gaits!r}"
    for i, gait in enumerate(gaits):
        problem = _value_problem(gait, _GAIT_FIELDS, f"gaits[{i}]")
        if problem is not None:
            return problem
        bezier = gait["bezier"]
        if len(bezier["coefficients"]) != len(JOINT_ORDER):
            return (
                f"gaits[{i}].bezier.coefficients",
                f"expected {len(JOINT_ORDER)} rows ({', '.join(JOINT_ORDER)}), "
                f"got {len(bezier['coefficients'])}",
            )
        if bezier["theta_plus"] == bezier["theta_minus"]:
            return f"gaits[{i}].bezier.theta_minus", "equals theta_plus: the step has no span"
        if gait["step_length_m"] <= 0:
            return f"gaits[{i}].step_length_m", f"must be positive, got {gait['step_length_m']!r}"
    problem = _value_problem(d["surfaces"], _SURFACE_FIELDS, "surfaces")
    if problem is not None:
        return problem
    shape = np.shape(d["surfaces"]["coefficients"])
    if shape[0] != len(JOINT_ORDER) or shape[1] != shape[2]:
        return "surfaces.coefficients", f"expected 4 square matrices, got the shape {shape}"
    for name in ("theta_scale", "step_scale"):
        if d["surfaces"][name] == 0:
            return f"surfaces.{name}", "must not be 0 (it divides)"
    if len(d["surfaces"]["step_length_range_m"]) != 2:
        return "surfaces.step_length_range_m", "expected [shortest, longest] (m)"
    return None


def save_library(library: GaitLibrary, path: Path | str) -> Path:
    """Writes the library as JSON (atomically: a temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(library.to_json(), indent=1) + "\n")
    tmp.replace(path)
    return path


def library_path(library: Path | str | None = None, robot: Robot | str | None = None) -> Path:
    """The file of a library: one of the robot's by name (its robot file's
    `libraries`; None: its walks' default) or a path. `robot` is a name, a
    folder or a Robot (the default robot unless given)."""
    r = load_robot(robot)
    if library is None:
        library = r.file.walk.library
    if isinstance(library, str):
        shipped = r.library_path(library)
        if shipped is not None:
            return shipped
    return Path(library)


def _gait_named(data: dict, field: str) -> str:
    """For a field of a gait whose step length reads, e.g. " (the gait of 0.15 m)"; else ""."""
    index = field.removeprefix("gaits[").partition("]")[0]
    if not field.startswith("gaits[") or not index.isdigit():
        return ""
    length = data["gaits"][int(index)].get("step_length_m")
    return f" (the gait of {length:g} m)" if _is_number(length) else ""


def read_library(path: Path | str | None = None, robot: Robot | str | None = None) -> GaitLibrary:
    """Reads a library file, or one of the robot's libraries by name (not cached)."""
    path = library_path(path, robot)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise GaitLibraryError(f"no gait library at {path}") from None
    except json.JSONDecodeError as e:
        raise GaitLibraryError(f"{path} is not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise GaitLibraryError(
            f"{path}: not a gait library (a JSON object of format_version, settings, "
            "gaits and surfaces)"
        )
    # Another format's file is refused by its version (from_json), not its fields.
    problem = library_data_problem(data) if data.get("format_version") == FORMAT_VERSION else None
    if problem is not None:
        field, why = problem
        raise GaitLibraryError(f"{path}: field '{field}'{_gait_named(data, field)}: {why}")
    try:
        return GaitLibrary.from_json(data)
    except (KeyError, TypeError, ValueError) as e:
        raise GaitLibraryError(f"{path} is malformed: {e!r}") from None


def load_library(path: Path | str | None = None, robot: Robot | str | None = None) -> GaitLibrary:
    """Returns the (cached) GaitLibrary: `path` is a file or the name of one
    of the robot's libraries (None: the one its walks use; Saurian's are
    `efficient`, the default, and `paper`), `robot` a name, folder or Robot
    (the default robot unless given).

    `gaits` holds one Gait per step length (`gait(step_length_m)` picks the
    nearest), each with its Bézier virtual constraints (rad), fixed point
    z⁻* = [η₁ (kg·m²/s), Θ (rad)], period (s), speed (m/s), peak torque (N·m),
    forces (N) and the margin of every design constraint (SI); `surfaces` the
    q_d(Θ, sl) fits (rad, for Θ in rad and sl in m). Raises GaitLibraryError
    if the file is missing or of another format.
    """
    return _load_library(library_path(path, robot))


@functools.lru_cache(maxsize=8)
def _load_library(path: Path) -> GaitLibrary:
    return read_library(path)


# `experiments.gait_design` forgets the libraries it has replaced.
load_library.cache_clear = _load_library.cache_clear
