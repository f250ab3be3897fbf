"""Gait optimization of Sec. 5.1 (eqs. 42-54), with the zero dynamics as the
behavioural constraint.

Decision variables: Θ⁻ and β₂..β_M of the four joints. β₀, β₁ follow from
eq. (41) (`close_by_impact`), so the pre-impact state maps exactly onto the
start of the next step and eq. (42) is identically zero. What is minimised
instead is the torque effort per metre,

    J = ∫ ‖u‖² dt / (sl · τ_N²),

u being the torques that enforce the virtual constraints exactly.

The zero dynamics are integrated by quadrature in Θ on a Chebyshev grid of s:
with ζ = η₁²/2, dζ/dΘ = -G₅ K(Θ) where K = D₅ q'(Θ), and the impact gives
ζ⁺ = δ² ζ⁻, so the periodic orbit has ζ⁻* = -V_z(Θ⁻)/(1 - δ²) with
V_z(Θ) = ∫_{Θ⁺}^{Θ} G₅ K dΘ. No ODE solver runs inside the optimizer; the
chosen gait is then re-analysed with one (`analyse_gait`).

Constraints, all on the grid (g ≥ 0 unless equality):
  step_length, foot_height        swing foot at (sl, 0) at s = 1 (46)-(49);
                                  at s = 0 it is at (-sl, 0) by symmetry
  speed                           sl / T = v_target, the average forward speed
                                  over the step (only with a speed target)
  normal_force                    F_v ≥ F_min (50)
  friction                        |F_h| ≤ μ F_v (51)
  torque                          |u| ≤ τ_N (52)
  joint_rate                      |q̇_j| = |h_j'(Θ) Θ̇| ≤ q̇_max on every actuated
                                  joint, s = 0 (post-impact) and s = 1
                                  (pre-impact) included
  joint_bounds                    q_lb ≤ h(s) ≤ q_ub (53)-(54)
  swing_clearance                 z_sw(s) ≥ 4 c s (1 - s), peak c at mid-step
  swing_height                    z_sw(s) ≤ z_max (no high-stepping gait)
  liftoff, touchdown              old stance foot rises after impact, swing
                                  foot descends before it, but lands no
                                  faster than a ceiling (a gentle impact)
  impact_impulse                  the impact pushes into the ground, inside
                                  the friction cone
  forward_step                    Θ⁺ - Θ⁻ ≥ 0.05 rad (Θ falls, hip advances)
  momentum_map                    K(Θ) ≤ -K_min (Θ̇ = η₁/K is defined)
  orbit                           |Θ̇| ≥ Θ̇_min: the robot never stalls
  stability                       0 < δ, δ² ≤ 1 - margin (Poincaré |λ| < 1)
Inequalities are imposed with design margins (torque 2 %, friction 3 %,
joint rates 3 %, joint bounds 0.01 rad, clearance 10 %, foot height 2 mm,
touchdown-speed ceiling 3 %) so that the gait,
re-checked on a dense grid with the ODE zero dynamics (`analyse_gait`), meets
the real limits.

SLSQP is local: a request it cannot solve goes through an elastic phase (least
total violation, `GaitProblem.find_feasible`); the constraint groups that keep
a slack there are the ones InfeasibleGaitError names. That is "no feasible
gait found from this start", not a proof that none exists.
"""

from __future__ import annotations

import dataclasses
import functools
import logging

import numpy as np
from numpy.polynomial import chebyshev
from scipy.optimize import minimize
from tqdm import tqdm

from saurian_drake.errors import InfeasibleGaitError
from saurian_drake.gaits.bezier import bezier
from saurian_drake.gaits.library import (
    Gait,
    GaitLibrary,
    GaitLibraryError,
    fit_surfaces,
    read_library,
)
from saurian_drake.gaits.zero_dynamics import (
    HybridZeroDynamics,
    StanceLegGeometry,
    ZeroDynamicsError,
    close_by_impact,
    cost_of_transport,
    orbit_profile,
    post_impact_state,
)
from saurian_drake.model.dynamics import PinnedDynamics, pinned_model
from saurian_drake.model.robot import DEFAULT_ROBOT, load_robot

log = logging.getLogger(__name__)

# How far the ODE re-analysis may put a gait's speed from its target (m/s).
SPEED_TOLERANCE_MPS = 1e-3


@dataclasses.dataclass
class DesignSettings:
    """The requirements and numerics of one gait design (SI units, as named).

    A requirement left None is the robot's (its robot file's torque limit,
    friction and `gait_design`; `resolved()` fills them in); the numerics'
    defaults are those of the shipped libraries (`settings` of
    `load_library()`). The comments argue Saurian's values.
    """

    # Bézier degree M. 4: each gait is then exactly a degree-4 polynomial in
    # Θ, what the 5x5 surfaces (degree 4 in Θ) represent, so their fit error
    # comes from the sl direction only (0.0014 rad for the shipped library),
    # and the library designs in ~25 s. (Before the joint-rate and touchdown
    # bounds: 0.018 rad; 0.09 or 0.07 rad with M = 5 or 6, which took ~65 s
    # and lowered the max torque from 2.2 to 1.3 N·m, within limits anyway.)
    degree: int = 4
    # Friction coefficient μ of eq. (51).
    friction_coefficient: float | None = None
    # Actuator limit τ_N of eq. (52) (N·m).
    torque_limit_Nm: float | None = None
    # Smallest normal force on the stance foot, eq. (50) (N).
    min_normal_force_N: float | None = None
    # Peak of the swing-foot clearance profile 4 c s (1 - s) (m).
    clearance_m: float | None = None
    # Highest the swing foot may rise above the stance foot (m).
    max_swing_foot_height_m: float | None = None
    # Joint bounds of the gait, inside the URDF limits (rad).
    hip_bounds_rad: tuple[float, float] | None = None
    knee_bounds_rad: tuple[float, float] | None = None
    # Smallest admissible Poincaré margin 1 - δ².
    stability_margin: float = 0.05
    # Smallest |Θ̇| anywhere on the step (rad/s). 0.8 keeps enough momentum
    # over mid-stance for the walking robot to survive a persistent backward
    # push of 0.4 N (Sec. 6.3): at 0.1 the gaits (0.25-0.33 m/s) stall under
    # it and fall backward; at 0.8 they walk at 0.31-0.37 m/s. It costs
    # surface fit (0.027 rad against 0.0011 at 0.6) and 10-15 % more effort.
    min_theta_rate: float | None = None
    # Vertical foot speeds at lift-off and touchdown (m/s).
    min_foot_speed_mps: float | None = None
    # Fastest the swing foot may come down at touchdown (m/s). 0.3 binds over
    # 0.13-0.20 m (with 0.5 it does not: the feet land at 0.34-0.39 m/s) and,
    # compared with 0.5 under the same rate bound, makes the gaits gentler on
    # the ground: vertical impact impulse -10-16 %,
    # friction ratio 0.37-0.41 instead of riding the design limit 0.582 all
    # through 0.13-0.20 m, min normal force 19-29 N instead of 15-20 N, peak
    # torque -6 %, CoT -16-24 %; it costs speed (-11-14 %, T 0.52-0.60 s)
    # and effort J (+8-15 %, the steps take longer).
    max_touchdown_speed_mps: float | None = None
    # Bound on every actuated joint rate |q̇_j| = |h_j'(Θ) Θ̇| along the whole
    # step, pre- and post-impact included (rad/s). Without it the optimum
    # swept the swing knee straight at 27-36 rad/s just before touchdown. The
    # drives' speed range is ±25.64 rad/s (CAN protocol; 25 in the URDF), but
    # that is the range of the command, not a budget for the reference: the
    # walking controller adds its corrections (tracking errors, the impact's
    # rate jump, the surfaces' interpolation between gaits) on top of it.
    # 6 rad/s keeps the reference under a quarter of the range and of the
    # order of the paper's gaits (Fig. 6, a few rad/s). It costs little:
    # (measured with the touchdown ceiling at 0.5, where that is inactive)
    # effort J within 2 % of the 8 rad/s gaits' (+6-49 % over the unbounded
    # ones, most at short steps), while at 5 rad/s the post-impact rates,
    # which the impact sets (~5.8 rad/s at 0.13 m), bind too and J rises by
    # up to 21 %. And it keeps the library one family of gaits: at 8 rad/s
    # the short-step gaits fall onto other local optima (with the 0.5
    # ceiling a swing knee flexed to ~1 rad and snapped straight at the
    # bound), which breaks the family in sl (surface fit error 0.09 rad with
    # the 0.5 ceiling, 0.13 rad with 0.3); 5.5-6.5 rad/s all fit within
    # 0.0022 rad.
    max_joint_rate_radps: float | None = None
    # Chebyshev points in s.
    grid_points: int = 33
    # SLSQP iterations.
    max_iterations: int = 200
    # Average forward speed over a step, sl / T (m/s), imposed like the step
    # length; None leaves it free (the shipped `efficient` library). Where
    # the other constraints do not allow it, `design_library` takes the
    # nearest speed they allow (`closest_speed`).
    speed_target_mps: float | None = None
    # Degree of the q_d_aux(Θ, sl) surfaces in Θ and in sl. 4 (5x5) for the
    # `efficient` library. The walking robot tracks the surfaces, not the
    # gaits, and its speed is that of the surfaces' zero dynamics: at the
    # paper's 0.42 m/s the 5x5 fit (error 0.036 rad) walks at 0.38-0.47 m/s
    # across 0.13-0.20 m (0.393 m/s at 0.15 m, and so did the walk), while
    # 7 (8x8, interpolating the eight gaits in sl) walks at 0.417-0.422 m/s,
    # between the gaits too. The `paper` library uses 7.
    surface_degree: int = 4
    # The robot (`load_robot`: a shipped robot's name or a robot folder).
    robot: str = DEFAULT_ROBOT

    def resolved(self) -> DesignSettings:
        """These settings with every requirement left None taken from the robot."""
        r = load_robot(self.robot)
        robot_values = dataclasses.asdict(r.file.gait_design)
        robot_values["friction_coefficient"] = r.friction_coefficient
        robot_values["torque_limit_Nm"] = r.torque_limit_Nm
        chosen = {
            name: tuple(value) if isinstance(value, list) else value
            for name, value in robot_values.items()
            if hasattr(self, name) and getattr(self, name) is None
        }
        return dataclasses.replace(self, **chosen)


# Units in which the elastic phase weighs each constraint's violation.
_VIOLATION_SCALE = {
    "step_length": 0.01,  # m
    "foot_height": 0.01,  # m
    "speed": 0.01,  # m/s
    "normal_force": 10.0,  # N
    "friction": 10.0,  # N
    "torque": 1.0,  # N·m
    "joint_rate": 1.0,  # rad/s
    "joint_bounds": 0.1,  # rad
    "swing_clearance": 0.01,  # m
    "swing_height": 0.01,  # m
    "liftoff": 0.1,  # m/s
    "touchdown": 0.1,  # m/s
    "impact_impulse": 0.1,  # N·s
    "forward_step": 0.1,  # rad
    "momentum_map": 0.1,  # kg·m²
    "orbit": 0.01,  # ζ = η₁²/2, (kg·m²/s)²
    "stability": 0.1,  # -
}


class _Grid:
    """Chebyshev-Lobatto points in s with a cumulative integration matrix."""

    def __init__(self, n: int):
        x = -np.cos(np.pi * np.arange(n) / (n - 1))
        self.s = (x + 1.0) / 2.0
        vander = chebyshev.chebvander(x, n - 1)
        integrals = np.empty((n, n))
        for j in range(n):
            c = np.zeros(n)
            c[j] = 1.0
            integrals[:, j] = chebyshev.chebval(x, chebyshev.chebint(c, lbnd=-1.0))
        # ∫_0^{s_k} f ds = ½ ∫_{-1}^{x_k} f dx.
        self.cumulative = 0.5 * integrals @ np.linalg.inv(vander)


@dataclasses.dataclass
class Evaluation:
    """Everything the optimizer needs about one candidate."""

    objective: float
    equalities: dict[str, np.ndarray]
    inequalities: dict[str, np.ndarray]
    # Physical quantities behind the constraints, for reports.
    details: dict[str, float | np.ndarray]


class GaitProblem:
    """One step length's optimization problem."""

    def __init__(
        self,
        step_length_m: float,
        settings: DesignSettings,
        model: PinnedDynamics | None = None,
    ):
        self.step_length_m = float(step_length_m)
        self.settings = settings = settings.resolved()
        self.model = model or pinned_model(robot=settings.robot)
        self.geometry = StanceLegGeometry(self.model)
        self.grid = _Grid(settings.grid_points)
        self._cache: tuple[bytes, Evaluation] | None = None
        self._jacobian_cache: tuple[bytes, np.ndarray] | None = None
        lb = np.array([settings.hip_bounds_rad[0]] * 2 + [settings.knee_bounds_rad[0]] * 2)
        ub = np.array([settings.hip_bounds_rad[1]] * 2 + [settings.knee_bounds_rad[1]] * 2)
        self.lower, self.upper = lb, ub
        # Joint bounds are imposed 0.01 rad inside, as they hold only on the grid.
        self._design_lower, self._design_upper = lb + 0.01, ub - 0.01

    # ---- variables ---------------------------------------------------------
    def pack(self, theta_minus: float, free: np.ndarray) -> np.ndarray:
        return np.concatenate([[theta_minus], np.asarray(free).ravel()])

    def unpack(self, x) -> tuple[float, np.ndarray]:
        return float(x[0]), np.asarray(x[1:]).reshape(4, self.settings.degree - 1)

    def initial_guess(self) -> np.ndarray:
        """A symmetric straight-ish-legged step with a bent swing knee."""
        m = self.settings.degree
        knee, pitch = 0.2, 0.1
        g = self.geometry
        leg = float(np.sqrt(g.leg_length_squared(knee)))
        alpha = np.arcsin(self.step_length_m / (2 * leg))
        # Virtual legs at ±alpha from the vertical: the feet on the ground.
        shift = float(g.psi(knee)) + pitch
        end = np.array([alpha - shift, -alpha - shift, knee, knee])
        start = end[[1, 0, 3, 2]]
        i = np.arange(m + 1) / m
        beta = start[:, None] + (end - start)[:, None] * i[None, :]
        beta[3] += 0.6 * np.sin(np.pi * i)
        return self.pack(np.pi / 2 - alpha, beta[:, 2:])

    # ---- evaluation --------------------------------------------------------
    def evaluate(self, x) -> Evaluation:
        key = np.asarray(x, float).tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        ev = self._evaluate(np.asarray(x, float))
        self._cache = (key, ev)
        return ev

    def _evaluate(self, x) -> Evaluation:
        st, model, geometry = self.settings, self.model, self.geometry
        theta_minus, free = self.unpack(x)
        closure = close_by_impact(geometry, model, free, theta_minus)
        vc = closure.constraints
        span = vc.theta_span
        s = self.grid.s
        theta = vc.theta_plus + span * s
        q_b = bezier(vc.coefficients, s)
        q, dq, ddq = geometry.lift(
            q_b,
            bezier(vc.coefficients, s, 1) / span,
            bezier(vc.coefficients, s, 2) / span**2,
            theta,
        )
        n = s.size
        D = np.empty((n, 5, 5))
        Cv = np.empty((n, 5))
        G = np.empty((n, 5))
        foot = np.empty((n, 2))
        for i in range(n):
            d = model.swing_dynamics(q[:, i], dq[:, i])
            D[i], Cv[i], G[i] = d.D, d.C_v, d.G
            foot[i] = model.swing_foot_position(q[:, i])
        K = np.einsum("ij,ji->i", D[:, 4, :], dq)
        # V_z(Θ) = ∫_{Θ⁺}^{Θ} G₅ K dΘ, dΘ = span ds.
        v_z = span * (self.grid.cumulative @ (G[:, 4] * K))
        delta2 = closure.delta**2
        one_minus = max(1.0 - delta2, 1e-3)
        zeta_minus = -v_z[-1] / one_minus
        zeta = delta2 * zeta_minus - v_z
        zeta_pos = np.maximum(zeta, 1e-9)
        # Θ̇ < 0: the step goes forward.
        theta_dot = -np.sqrt(2.0 * zeta_pos) / np.abs(K)
        theta_ddot = (
            -(
                np.einsum("ij,ji->i", D[:, 4, :], ddq) * theta_dot**2
                + Cv[:, 4] * theta_dot**2
                + G[:, 4]
            )
            / K
        )
        acc = dq * theta_ddot + ddq * theta_dot**2
        u = (np.einsum("ijk,ki->ji", D, acc) + Cv.T * theta_dot**2 + G.T)[:4]
        force = np.empty((n, 2))
        for i in range(n):
            force[i] = model.stance_foot_force(q[:, i], dq[:, i] * theta_dot[i], u[:, i])
        # Time along the step: dt = dΘ/Θ̇ = span ds/Θ̇ (both negative).
        dt_ds = span / theta_dot
        effort = self.grid.cumulative[-1] @ (np.sum(u**2, axis=0) * dt_ds)
        # The step's duration; over a periodic step the hip advances by sl.
        speed = self.step_length_m / (self.grid.cumulative[-1] @ dt_ds)
        rate_minus = theta_dot[-1]
        v_minus = closure.dq_minus * rate_minus
        v_plus = closure.v_plus * rate_minus
        impulse = closure.impulse * rate_minus
        z_dot_minus = model.swing_foot_velocity(closure.q_minus, v_minus)[1]
        z_dot_plus = model.swing_foot_velocity(closure.q_plus, v_plus)[1]
        lim = self.limits
        mu = lim["friction"]
        tau = lim["torque"]
        # Actuated joint rates on the orbit; s = 0 is the post-impact state
        # (the closure puts it on the manifold), s = 1 the pre-impact one.
        rates = dq[:4] * theta_dot
        q_dot_max = lim["joint_rate"]
        inner = s[1:-1]
        clearance = foot[1:-1, 1] - lim["clearance"] * 4 * inner * (1 - inner)
        equalities = {
            "step_length": np.array([foot[-1, 0] - self.step_length_m]),
            "foot_height": np.array([foot[-1, 1]]),
        }
        if st.speed_target_mps is not None:
            equalities["speed"] = np.array([speed - st.speed_target_mps])
        inequalities = {
            "normal_force": force[:, 1] - lim["normal_force"],
            "friction": np.concatenate(
                [mu * force[:, 1] - force[:, 0], mu * force[:, 1] + force[:, 0]]
            ),
            "torque": np.concatenate([(tau - u).ravel(), (tau + u).ravel()]),
            "joint_rate": np.concatenate(
                [(q_dot_max - rates).ravel(), (q_dot_max + rates).ravel()]
            ),
            "joint_bounds": np.concatenate(
                [
                    (self._design_upper[:, None] - q_b).ravel(),
                    (q_b - self._design_lower[:, None]).ravel(),
                ]
            ),
            "swing_clearance": clearance,
            "swing_height": lim["swing_height"] - foot[:, 1],
            "liftoff": np.array([z_dot_plus - lim["foot_speed"]]),
            "touchdown": np.array(
                [
                    -z_dot_minus - lim["foot_speed"],
                    lim["touchdown_speed"] + z_dot_minus,
                ]
            ),
            "impact_impulse": np.array(
                [impulse[1], mu * impulse[1] - impulse[0], mu * impulse[1] + impulse[0]]
            ),
            "forward_step": np.array([-span - lim["forward_step"]]),
            "momentum_map": -K - lim["momentum_map"],
            "orbit": zeta - 0.5 * (K * lim["theta_rate"]) ** 2,
            "stability": np.array([closure.delta - 0.05, lim["delta2"] - delta2]),
        }
        for g in inequalities.values():
            g[~np.isfinite(g)] = -1e3
        details = {
            "u": np.abs(u).max(),
            "joint_rate": np.abs(rates).max(),
            "normal_force": force[:, 1].min(),
            "friction": np.max(np.abs(force[:, 0]) / np.maximum(force[:, 1], 1e-9)),
            "step_length": foot[-1, 0],
            "foot_height": foot[-1, 1],
            "speed": speed,
            "joint_bounds": -min(inequalities["joint_bounds"].min(), 0.0),
            "swing_clearance": -min(clearance.min(), 0.0),
            "swing_height": foot[:, 1].max(),
            "liftoff": z_dot_plus,
            "touchdown": z_dot_minus,
            "impact_impulse": impulse,
            "forward_step": -span,
            "momentum_map": K.max(),
            "orbit": np.abs(theta_dot).min() if zeta.min() > 0 else 0.0,
            "stability": closure.delta,
        }
        objective = effort / (self.step_length_m * st.torque_limit_Nm**2)
        return Evaluation(objective, equalities, inequalities, details)

    @functools.cached_property
    def limits(self) -> dict[str, float]:
        """The limits imposed in the optimization, design margins included."""
        st = self.settings
        return {
            "friction": 0.97 * st.friction_coefficient,
            "torque": 0.98 * st.torque_limit_Nm,
            "normal_force": st.min_normal_force_N,
            "clearance": 1.1 * st.clearance_m,
            "swing_height": st.max_swing_foot_height_m - 0.002,
            "foot_speed": st.min_foot_speed_mps,
            "touchdown_speed": 0.97 * st.max_touchdown_speed_mps,
            "joint_rate": 0.97 * st.max_joint_rate_radps,
            "forward_step": 0.05,
            "momentum_map": 0.05,
            "theta_rate": st.min_theta_rate,
            "delta2": 1.0 - st.stability_margin,
        }

    def describe(self, name: str, ev: Evaluation) -> str:
        """One failing constraint in words, with its value and limit."""
        d, lim, st = ev.details, self.limits, self.settings
        text = {
            "step_length": f"swing foot lands at x = {d['step_length']:.4f} m, "
            f"not at the step length {self.step_length_m:.4f} m (46)-(47)",
            "foot_height": f"swing foot lands at z = {d['foot_height']:.4f} m, not 0 (48)-(49)",
            "speed": f"average speed {d['speed']:.4f} m/s, not the target "
            f"{st.speed_target_mps} m/s",
            "normal_force": f"min normal force {d['normal_force']:.2f} N < "
            f"{lim['normal_force']:.2f} N (50)",
            "friction": (
                f"max friction ratio |F_h/F_v| {d['friction']:.3f} > "
                f"{lim['friction']:.3f} (51, with a 3 % margin)"
                if d["normal_force"] > 0
                else "the normal force reaches 0: no friction cone (51)"
            ),
            "torque": f"max |u| {d['u']:.2f} N·m > {lim['torque']:.2f} N·m (52, with 2 % margin)",
            "joint_rate": f"max joint rate |q̇| {d['joint_rate']:.2f} rad/s > "
            f"{lim['joint_rate']:.2f} rad/s (with a 3 % margin)",
            "joint_bounds": f"joint references leave their bounds by "
            f"{d['joint_bounds']:.3f} rad (53)-(54)",
            "swing_clearance": f"swing foot {d['swing_clearance'] * 1e3:.1f} mm below "
            f"the clearance profile 4·{lim['clearance']:.3f} m·s(1-s)",
            "swing_height": f"swing foot rises to {d['swing_height']:.3f} m > "
            f"{lim['swing_height']:.3f} m",
            "liftoff": f"old stance foot leaves the ground at {d['liftoff']:.3f} m/s "
            f"< {lim['foot_speed']:.3f} m/s",
            "touchdown": f"swing foot lands at {d['touchdown']:.3f} m/s vertical, "
            f"wants between -{lim['touchdown_speed']:.3f} and "
            f"-{lim['foot_speed']:.3f} m/s",
            "impact_impulse": f"impact impulse [h, v] = {np.round(d['impact_impulse'], 4)} N·s "
            f"not inside the friction cone μ = {lim['friction']:.3f}",
            "forward_step": f"Θ⁺ - Θ⁻ = {d['forward_step']:.3f} rad < "
            f"{lim['forward_step']:.3f} rad: not a forward step",
            "momentum_map": f"K = D₅ q'(Θ) reaches {d['momentum_map']:.3f} > "
            f"-{lim['momentum_map']:.3f} kg·m²: Θ̇ undefined",
            "orbit": f"min |Θ̇| {d['orbit']:.3f} rad/s < {lim['theta_rate']:.3f} rad/s: "
            "the robot stalls or falls back",
            "stability": f"impact momentum ratio δ = {d['stability']:.3f}, needs "
            f"0.05 <= δ and δ² <= {lim['delta2']:.3f} (Poincaré |λ| < 1)",
        }
        return f"{name}: {text[name]}"

    # ---- solving -----------------------------------------------------------
    def _stacked(self, x) -> np.ndarray:
        """[objective, equalities..., inequalities...] at x."""
        ev = self.evaluate(x)
        return np.concatenate([[ev.objective], *ev.equalities.values(), *ev.inequalities.values()])

    def _stacked_jacobian(self, x, step: float = 1e-7) -> np.ndarray:
        """Forward differences of `_stacked`, cached for the last x."""
        key = np.asarray(x, float).tobytes()
        if self._jacobian_cache is None or self._jacobian_cache[0] != key:
            f0 = self._stacked(x)
            jac = np.empty((f0.size, len(x)))
            for j in range(len(x)):
                xj = np.array(x, float)
                xj[j] += step
                jac[:, j] = (self._stacked(xj) - f0) / step
            self._jacobian_cache = (key, jac)
        return self._jacobian_cache[1]

    def solve(self, x0=None):
        """SLSQP from x0 (default: `initial_guess`); returns (x, result)."""
        x0 = self.initial_guess() if x0 is None else np.asarray(x0, float)
        n_eq = sum(v.size for v in self.evaluate(x0).equalities.values())
        result = minimize(
            lambda x: self.evaluate(x).objective,
            x0,
            jac=lambda x: self._stacked_jacobian(x)[0],
            method="SLSQP",
            constraints=[
                {
                    "type": "eq",
                    "fun": lambda x: self._stacked(x)[1 : 1 + n_eq],
                    "jac": lambda x: self._stacked_jacobian(x)[1 : 1 + n_eq],
                },
                {
                    "type": "ineq",
                    "fun": lambda x: self._stacked(x)[1 + n_eq :],
                    "jac": lambda x: self._stacked_jacobian(x)[1 + n_eq :],
                },
            ],
            options={"maxiter": self.settings.max_iterations, "ftol": 1e-10},
        )
        return result.x, result

    def find_feasible(self, x0) -> tuple[np.ndarray, dict[str, float]]:
        """Least violation: min Σ t_c with g_c/scale_c + t_c ≥ 0, t ≥ 0 (elastic).

        Returns x and the slack t_c of each constraint group (0 where met);
        the groups left with slack are the ones that cannot be met.
        """
        ev = self.evaluate(x0)
        names = list(ev.equalities) + list(ev.inequalities)
        sizes = [v.size for v in (*ev.equalities.values(), *ev.inequalities.values())]
        n_eq_groups = len(ev.equalities)
        group = np.repeat(np.arange(len(names)), sizes)
        scale = np.array([_VIOLATION_SCALE[n] for n in names])[group]
        is_eq = group < n_eq_groups
        n_x, n_t = len(x0), len(names)
        select = np.zeros((group.size, n_t))
        select[np.arange(group.size), group] = 1.0

        def split(y):
            return y[:n_x], y[n_x:]

        def fun(y):
            x, t = split(y)
            g = self._stacked(x)[1:] / scale
            return np.concatenate([g + select @ t, (select @ t - g)[is_eq]])

        def jac(y):
            x, _ = split(y)
            j = self._stacked_jacobian(x)[1:] / scale[:, None]
            return np.vstack([np.hstack([j, select]), np.hstack([-j, select])[is_eq]])

        g0 = self._stacked(x0)[1:] / scale
        t0 = np.zeros(n_t)
        np.maximum.at(t0, group, np.where(is_eq, np.abs(g0), -g0))
        result = minimize(
            lambda y: y[n_x:].sum(),
            np.concatenate([x0, t0 + 1e-3]),
            jac=lambda y: np.concatenate([np.zeros(n_x), np.ones(n_t)]),
            method="SLSQP",
            bounds=[(None, None)] * n_x + [(0.0, None)] * n_t,
            constraints=[{"type": "ineq", "fun": fun, "jac": jac}],
            options={"maxiter": self.settings.max_iterations, "ftol": 1e-10},
        )
        x, t = split(result.x)
        return x, dict(zip(names, t))

    def violations(self, x, tolerance: float = 1e-7) -> list[str]:
        """Each failing constraint at x, in words."""
        ev = self.evaluate(x)
        failing = [n for n, g in ev.equalities.items() if np.max(np.abs(g)) > tolerance]
        failing += [n for n, g in ev.inequalities.items() if np.min(g) < -tolerance]
        return [self.describe(n, ev) for n in failing]


def _infeasible(step_length_m: float, reasons: list[str], note: str = "") -> InfeasibleGaitError:
    head = f"no gait with step length {step_length_m:.3f} m meets the constraints"
    if note:
        head += f" ({note})"
    return InfeasibleGaitError(head + ": " + "; ".join(reasons))


def design_gait(
    step_length_m: float,
    settings: DesignSettings | None = None,
    x0: np.ndarray | None = None,
    model: PinnedDynamics | None = None,
):
    """Optimizes one gait of `step_length_m` (m); returns (x, problem).

    x is the optimum [Θ⁻ (rad), then the free Bézier coefficients β₂..β_M of
    the four joints (rad)] and problem its GaitProblem; `analyse_gait(problem,
    x)` turns them into a Gait. `x0` warm-starts the optimizer, `model` is
    the robot (the nominal one by default). Raises InfeasibleGaitError naming
    the constraints no candidate met.
    """
    settings = (settings or DesignSettings()).resolved()
    if settings.degree < 3:
        raise InfeasibleGaitError(f"Bézier degree {settings.degree} < 3 leaves no free shape")
    problem = GaitProblem(step_length_m, settings, model)
    reach = 2 * (problem.geometry.thigh_m + problem.geometry.shin_m)
    if not 0.0 < step_length_m < 0.9 * reach:
        raise _infeasible(
            step_length_m,
            [f"step_length: outside (0, {0.9 * reach:.3f}) m, what the legs reach"],
        )
    x, result = problem.solve(x0)
    log.debug(
        "sl %.3f m: %s, %d iterations, J = %.5f",
        step_length_m,
        result.message,
        result.nit,
        result.fun,
    )
    if result.success and not problem.violations(x):
        return x, problem
    # Phase 1: the least-violating point; if it is feasible, optimize from it.
    x_feasible, slack = problem.find_feasible(problem.initial_guess() if x0 is None else x0)
    failing = [name for name, t in slack.items() if t > 1e-5]
    log.debug("sl %.3f m: elastic slacks %s", step_length_m, slack)
    if failing:
        ev = problem.evaluate(x_feasible)
        raise _infeasible(
            step_length_m,
            [
                f"{problem.describe(name, ev)} [elastic slack {slack[name]:.2g}, scaled]"
                for name in failing
            ],
            note="least violation found",
        )
    x, result = problem.solve(x_feasible)
    reasons = problem.violations(x)
    if reasons or not result.success:
        raise _infeasible(
            step_length_m,
            reasons or ["optimizer did not converge"],
            note=f"SLSQP: {result.message}",
        )
    return x, problem


def analyse_gait(problem: GaitProblem, x) -> Gait:
    """Re-analyses a designed gait with the ODE zero dynamics and checks it densely.

    Returns the Gait: its virtual constraints (rad), fixed point z⁻* = [η₁
    (kg·m²/s), Θ (rad)], Poincaré Jacobian and |λ|, period (s), speed (m/s),
    peak torque (N·m) and joint rate (rad/s), minimum normal force (N),
    friction ratio, cost of transport, swing-foot heights (m) and the margin
    of each constraint (SI units, ≥ 0 is met). Raises InfeasibleGaitError if
    the dense re-check fails a constraint.
    """
    st, model = problem.settings, problem.model
    theta_minus, free = problem.unpack(x)
    closure = close_by_impact(problem.geometry, model, free, theta_minus)
    hzd = HybridZeroDynamics(closure.constraints, model)
    try:
        z_star = hzd.fixed_point()
        step = hzd.integrate_step(hzd.impact(z_star))
        phi = hzd.poincare_jacobian(z_star)
    except ZeroDynamicsError as e:
        raise _infeasible(problem.step_length_m, [f"orbit: {e}"]) from None
    residual = np.abs(step.z_minus - z_star).max()
    eig = np.sort(np.abs(np.linalg.eigvals(phi)))[::-1]
    profile = orbit_profile(hzd, step)
    q_plus, v_plus, impulse = post_impact_state(hzd, z_star)
    s = closure.constraints.phase(profile.theta)
    foot_z = profile.swing_foot[1]
    mid = (s >= 0.2) & (s <= 0.8)
    inner = (s > 1e-6) & (s < 1 - 1e-6)
    profile_z = 4 * st.clearance_m * s * (1 - s)
    q_b = profile.q[:4]
    max_torque = float(np.abs(profile.u).max())
    # profile.v starts at the post-impact state and ends at the pre-impact one.
    max_rate = float(np.abs(profile.v[:4]).max())
    min_fv = float(profile.stance_force[1].min())
    friction = float(np.max(np.abs(profile.stance_force[0] / profile.stance_force[1])))
    z_dot_minus = model.swing_foot_velocity(*hzd.lift(z_star))[1]
    z_dot_plus = model.swing_foot_velocity(q_plus, v_plus)[1]
    speed = float((profile.hip[0, -1] - profile.hip[0, 0]) / step.duration_s)
    margins = {
        "fixed_point_residual": 1e-8 - residual,
        "step_length_m": 1e-6 - abs(profile.swing_foot[0, -1] - problem.step_length_m),
        **(
            {}
            if st.speed_target_mps is None
            else {"speed_mps": SPEED_TOLERANCE_MPS - abs(speed - st.speed_target_mps)}
        ),
        "foot_height_m": 1e-6 - max(abs(foot_z[0]), abs(foot_z[-1])),
        "torque_Nm": st.torque_limit_Nm - max_torque,
        "joint_rate_radps": st.max_joint_rate_radps - max_rate,
        "normal_force_N": min_fv - st.min_normal_force_N,
        "friction_ratio": st.friction_coefficient - friction,
        "joint_bounds_rad": float(
            min(
                (problem.upper[:, None] - q_b).min(),
                (q_b - problem.lower[:, None]).min(),
            )
        ),
        "swing_clearance_m": float((foot_z - profile_z)[inner].min()),
        "swing_height_m": st.max_swing_foot_height_m - float(foot_z.max()),
        "liftoff_mps": z_dot_plus - st.min_foot_speed_mps,
        "touchdown_mps": min(
            -z_dot_minus - st.min_foot_speed_mps,
            st.max_touchdown_speed_mps + z_dot_minus,
        ),
        "impact_impulse_N_s": float(
            min(impulse[1], st.friction_coefficient * impulse[1] - abs(impulse[0]))
        ),
        "stability": 1.0 - float(eig.max()),
    }
    failing = {k: v for k, v in margins.items() if not v >= 0.0}
    if failing:
        raise _infeasible(
            problem.step_length_m,
            [f"{k}: margin {v:.3g} on the dense re-check" for k, v in failing.items()],
        )
    return Gait(
        step_length_m=problem.step_length_m,
        constraints=closure.constraints,
        fixed_point=z_star,
        poincare_jacobian=phi,
        poincare_eigenvalues_abs=eig,
        momentum_ratio=closure.delta,
        period_s=step.duration_s,
        speed_mps=speed,
        max_torque_Nm=max_torque,
        max_joint_rate_radps=max_rate,
        min_normal_force_N=min_fv,
        max_friction_ratio=friction,
        cost_of_transport=cost_of_transport(profile, model.total_mass),
        min_mid_step_clearance_m=float(foot_z[mid].min()),
        max_swing_foot_height_m=float(foot_z.max()),
        margins={k: float(v) for k, v in margins.items()},
    )


def starting_point(problem: GaitProblem) -> np.ndarray:
    """Where a request's first gait starts.

    The symmetric guess of `GaitProblem.initial_guess` converges over the
    robot's range of step lengths (its robot file's `gait_design`; Saurian's
    is the paper's), so regenerating the library never depends on the
    shipped file. Outside that range it may not, and the nearest gait of the
    robot's default library (if of the same degree) is the start instead.
    """
    sl = problem.step_length_m
    robot = problem.settings.robot
    lo, hi = load_robot(robot).file.gait_design.step_lengths_m
    if lo - 1e-9 <= sl <= hi + 1e-9:
        return problem.initial_guess()
    try:
        gait = read_library(robot=robot).gait(sl)
    except GaitLibraryError:
        return problem.initial_guess()
    vc = gait.constraints
    if vc.degree != problem.settings.degree:
        return problem.initial_guess()
    log.debug("sl %.3f m starts from the shipped %.3f m gait", sl, gait.step_length_m)
    return problem.pack(vc.theta_minus, vc.coefficients[:, 2:])


def closest_speed(
    step_length_m: float,
    settings: DesignSettings,
    x0: np.ndarray | None = None,
    tolerance_mps: float = 0.002,
):
    """`design_gait` at the settings' speed target, or as near to it as the
    other constraints allow; returns (x, problem).

    If the target is infeasible, the gait with a free speed is designed and
    the speed bisected between its speed and the target to within
    `tolerance_mps` (m/s); the problem returned carries the speed reached
    (`problem.settings.speed_target_mps`). Raises InfeasibleGaitError if even
    the free-speed gait is infeasible.
    """
    target = settings.speed_target_mps
    try:
        return design_gait(step_length_m, settings, x0=x0)
    except InfeasibleGaitError as e:
        if target is None:
            raise
        reason = str(e)
    free = dataclasses.replace(settings, speed_target_mps=None)
    best = design_gait(step_length_m, free, x0=x0)
    reached = float(best[1].evaluate(best[0]).details["speed"])
    try:  # the free gait's own speed, as a constraint: feasible at its solution
        best = design_gait(
            step_length_m, dataclasses.replace(settings, speed_target_mps=reached), best[0]
        )
    except InfeasibleGaitError as e:
        raise InfeasibleGaitError(
            f"sl {step_length_m:.3f} m: {target:.3f} m/s is out of reach ({reason}), and the "
            f"free gait's {reached:.3f} m/s failed as a target from its own solution ({e})"
        ) from e
    near, far = reached, target
    while abs(far - near) > tolerance_mps:
        middle = 0.5 * (near + far)
        try:
            best = design_gait(
                step_length_m, dataclasses.replace(settings, speed_target_mps=middle), best[0]
            )
            near = middle
        except InfeasibleGaitError:
            far = middle
    log.warning(
        "sl %.3f m: %.3f m/s is out of reach, %.3f m/s is the nearest (%s)",
        step_length_m,
        target,
        near,
        reason,
    )
    return best


def design_library(
    step_lengths_m,
    settings: DesignSettings | None = None,
    progress: bool = False,
) -> GaitLibrary:
    """Designs one gait per step length, warm-starting each from its neighbour.

    With a speed target, each gait walks at it or at the nearest speed the
    constraints allow (`closest_speed`; the gait's `speed_mps` says which).
    Every gait is designed and checked before anything is returned, so an
    infeasible request raises InfeasibleGaitError and nothing is written.
    """
    settings = (settings or DesignSettings()).resolved()
    step_lengths_m = sorted(float(v) for v in step_lengths_m)
    gaits = []
    x = None
    for sl in tqdm(step_lengths_m, desc="designing gaits", unit="gait", disable=not progress):
        if x is None:
            x = starting_point(GaitProblem(sl, settings))
        x, problem = closest_speed(sl, settings, x0=x)
        gaits.append(analyse_gait(problem, x))
    return GaitLibrary(
        gaits=gaits,
        surfaces=fit_surfaces(gaits, degree=settings.surface_degree),
        settings=dataclasses.asdict(settings),
    )
