"""Hybrid zero dynamics of a Bézier gait, its return map and Poincaré analysis.

On the zero-dynamics manifold q_b = h(s(Θ)) the whole configuration is a
function of Θ: rotating the robot about the stance foot changes Θ and q_T by
opposite amounts, so (with the stance leg's thigh l₁ and shin l₂ measured
from the plant)

    Θ = π/2 - h_st - ψ(k_st) - q_T,   ψ(k) = atan2(l₂ sin k, l₁ + l₂ cos k).

The zero-dynamics state is z = [η₁, η₂] = [D₅(q) q̇, Θ] (A.10)-(A.11); η₁ is
the momentum conjugate to q_T, i.e. the angular momentum about the stance
foot. Because ∂K/∂q_T = 0 (A.4): η̇₁ = -G₅(q), Θ̇ = η₁ / (D₅ q'(Θ)) (A.18)-(A.19).

The restricted Poincaré map (36) samples z just before impact: apply the
impact map Δ to the lifted state, project onto z⁺ = [D₅(q⁺) q̇⁺, Θ(q⁺)],
integrate the zero dynamics (an ODE, `solve_ivp`) to the guard (swing foot
reaching the ground while moving down). With exact virtual constraints the
guard is a fixed Θ (the one at s = 1), so Θ⁻ after one step does not depend
on z⁻: one eigenvalue of the Jacobian Φ is 0, the other is δ² = (η₁⁺/η₁⁻)²
(the squared momentum ratio at impact). The paper's Φ (|λ| = 0.2754, 0.7753)
comes from the full closed loop under its GPI controller, so only the
order of magnitude of the second eigenvalue is comparable.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from saurian_drake.gaits.bezier import VirtualConstraints
from saurian_drake.model.dynamics import PinnedDynamics, pinned_model, relabel
from saurian_drake.model.robot import GRAVITY


class ZeroDynamicsError(RuntimeError):
    """The zero dynamics do not complete a step (stall, or miss the ground)."""


class StanceLegGeometry:
    """Θ(q_s) in closed form, with the leg lengths measured on the plant."""

    def __init__(self, model: PinnedDynamics):
        # With the stance knee at 90° and the rest at zero, the hip sits at
        # (shin, thigh) from the foot.
        self.shin_m, self.thigh_m = model.hip_position([0, 0, np.pi / 2, 0, 0])

    def leg_length_squared(self, k):
        """|hip - foot|² of a leg with knee angle k (m²)."""
        l1, l2 = self.thigh_m, self.shin_m
        return l1**2 + l2**2 + 2 * l1 * l2 * np.cos(k)

    def psi(self, k):
        l1, l2 = self.thigh_m, self.shin_m
        return np.arctan2(l2 * np.sin(k), l1 + l2 * np.cos(k))

    def dpsi(self, k):
        l1, l2 = self.thigh_m, self.shin_m
        return l2 * (l2 + l1 * np.cos(k)) / self.leg_length_squared(k)

    def ddpsi(self, k):
        l1, l2 = self.thigh_m, self.shin_m
        return l1 * l2 * np.sin(k) * (l2**2 - l1**2) / self.leg_length_squared(k) ** 2

    def theta(self, q_s) -> np.ndarray:
        """Θ(q_s) (rad); q_s may be (5,) or (5, n)."""
        q_s = np.asarray(q_s, float)
        return np.pi / 2 - q_s[0] - self.psi(q_s[2]) - q_s[4]

    def theta_gradient(self, q_s) -> np.ndarray:
        """∂Θ/∂q_s (5,)."""
        return np.array([-1.0, 0.0, -float(self.dpsi(q_s[2])), 0.0, -1.0])

    def lift(self, q_b, dq_b, ddq_b, theta):
        """q, q', q'' (each (5, n)) on the manifold from q_b(Θ) and its Θ-derivatives."""
        h, k = q_b[0], q_b[2]
        dh, dk = dq_b[0], dq_b[2]
        q_t = np.pi / 2 - h - self.psi(k) - theta
        dq_t = -dh - self.dpsi(k) * dk - 1.0
        ddq_t = -ddq_b[0] - self.ddpsi(k) * dk**2 - self.dpsi(k) * ddq_b[2]
        return (
            np.vstack([q_b, q_t]),
            np.vstack([dq_b, dq_t]),
            np.vstack([ddq_b, ddq_t]),
        )


@dataclasses.dataclass
class StepSolution:
    """One swing phase of the zero dynamics, from z⁺ to the guard."""

    # Time stamps of the dense samples (s), from 0 at z⁺.
    t: np.ndarray
    # z = [η₁ (kg·m²/s), Θ (rad)] at the samples, shape (2, n).
    z: np.ndarray
    # z⁻ at the guard.
    z_minus: np.ndarray
    # Duration of the step (s).
    duration_s: float


class HybridZeroDynamics:
    """The hybrid zero dynamics (34) induced by one set of virtual constraints."""

    def __init__(self, constraints: VirtualConstraints, model: PinnedDynamics | None = None):
        self.constraints = constraints
        self.model = model or pinned_model()
        self.geometry = StanceLegGeometry(self.model)

    # ---- the manifold ------------------------------------------------------
    def configuration(self, theta):
        """q(Θ), q'(Θ), q''(Θ) on the manifold, each (5, len(Θ))."""
        theta = np.atleast_1d(np.asarray(theta, float))
        return self.geometry.lift(*self.constraints.derivatives(theta), theta)

    def lift(self, z):
        """The full state (q, q̇) on the manifold at z = [η₁, Θ]."""
        q, dq, _ = self.configuration(z[1])
        q, dq = q[:, 0], dq[:, 0]
        d = self.model.swing_dynamics(q, dq)
        return q, dq * (z[0] / float(d.D[4] @ dq))

    def project(self, q, v) -> np.ndarray:
        """z = [D₅(q) q̇, Θ(q)] of any pinned state."""
        d = self.model.swing_dynamics(q, v)
        return np.array([float(d.D[4] @ v), float(self.geometry.theta(q))])

    def swing_foot_height(self, theta) -> float:
        """Height of the swing foot above the stance foot on the manifold (m)."""
        q, _, _ = self.configuration(theta)
        return float(self.model.swing_foot_position(q[:, 0])[1])

    def vector_field(self, _t, z) -> np.ndarray:
        """ż = f_z(z) of (A.18)-(A.19)."""
        q, dq, _ = self.configuration(z[1])
        d = self.model.swing_dynamics(q[:, 0], dq[:, 0])
        return np.array([-d.G[4], z[0] / float(d.D[4] @ dq[:, 0])])

    # ---- the hybrid map ----------------------------------------------------
    def impact(self, z_minus) -> np.ndarray:
        """z⁺: the impact map Δ of the lifted z⁻, projected onto z."""
        q, v = self.lift(z_minus)
        q_plus, v_plus, _ = self.model.impact_map(q, v)
        return self.project(q_plus, v_plus)

    def guard_theta(self) -> float:
        """The Θ at which the swing foot reaches the ground, near s = 1."""
        vc = self.constraints
        theta = vc.theta_plus + vc.theta_span * np.linspace(0.9, 1.1, 41)
        height = np.array([self.swing_foot_height(t) for t in theta])
        down = np.flatnonzero((height[:-1] > 0) & (height[1:] <= 0))
        if down.size == 0:
            raise ZeroDynamicsError("the swing foot does not reach the ground near s = 1")
        i = down[np.argmin(np.abs(down - 20))]
        return brentq(self.swing_foot_height, theta[i], theta[i + 1], xtol=1e-15, rtol=1e-15)

    def integrate_step(
        self, z_plus, max_time_s: float = 5.0, rtol: float = 1e-11, atol: float = 1e-12
    ) -> StepSolution:
        """Integrates the zero dynamics from z⁺ to the guard (eq. 10).

        The guard is the swing foot reaching the ground while moving down. Past
        s = 1 the extrapolated Bézier curves may lift the foot again, so a
        crossing can fall between two solver steps; if the solution reaches
        s = 1.1 (or the solver stops) without the event, the dense output is
        scanned for the first downward crossing after mid-step.
        """
        phase = self.constraints.phase

        def guard(t, z):
            return self.swing_foot_height(z[1])

        guard.terminal, guard.direction = True, -1.0

        def overshoot(t, z):
            return 1.1 - phase(z[1])

        overshoot.terminal = True

        def stalls(t, z):
            return z[0]

        stalls.terminal = True
        sol = solve_ivp(
            self.vector_field,
            (0.0, max_time_s),
            np.asarray(z_plus, float),
            method="DOP853",
            events=[guard, overshoot, stalls],
            rtol=rtol,
            atol=atol,
            max_step=0.004,
            dense_output=True,
        )
        if sol.t_events[0].size:
            t_end = float(sol.t_events[0][0])
        elif sol.t_events[2].size:
            raise ZeroDynamicsError("the zero dynamics stalled before the guard")
        else:
            t_end = self._missed_guard(sol)
        t = np.linspace(0.0, t_end, 201)
        return StepSolution(t=t, z=sol.sol(t), z_minus=sol.sol(t_end), duration_s=t_end)

    def _missed_guard(self, sol) -> float:
        def height(t):
            return self.swing_foot_height(sol.sol(t)[1])

        t = np.linspace(0.0, sol.t[-1], 2001)
        h = np.array([height(ti) for ti in t])
        late = self.constraints.phase(sol.sol(t)[1]) > 0.5
        down = np.flatnonzero(late[1:] & (h[:-1] > 0) & (h[1:] <= 0))
        if down.size == 0:
            raise ZeroDynamicsError("the swing foot never reached the ground")
        i = down[0]
        return brentq(height, t[i], t[i + 1], xtol=1e-14, rtol=1e-14)

    def return_map(self, z_minus) -> np.ndarray:
        """P(z⁻) of eq. (36)."""
        return self.integrate_step(self.impact(z_minus)).z_minus

    def fixed_point(self, eta1_guess: float | None = None) -> np.ndarray:
        """z⁻* = P(z⁻*); Θ⁻* is the guard angle, η₁⁻* solves a scalar equation."""
        theta_g = self.guard_theta()
        if eta1_guess is None:
            eta1_guess = self._eta1_minus_by_quadrature(theta_g)

        def residual(eta1):
            return self.return_map(np.array([eta1, theta_g]))[0] - eta1

        # The map of η₁ is nearly affine in η₁²: a few secant steps suffice.
        x0, x1 = eta1_guess, 1.001 * eta1_guess
        f0, f1 = residual(x0), residual(x1)
        for _ in range(20):
            if abs(f1) < 1e-11 or f1 == f0:
                break
            x0, x1, f0 = x1, x1 - f1 * (x1 - x0) / (f1 - f0), f1
            f1 = residual(x1)
        if not abs(f1) < 1e-9:
            raise ZeroDynamicsError(f"no fixed point: residual {f1:.3g} kg·m²/s")
        return np.array([x1, theta_g])

    def _eta1_minus_by_quadrature(self, theta_g: float) -> float:
        """A starting η₁⁻ from ζ⁻ = -V_z(Θ⁻)/(1 - δ²) on a fine grid."""
        vc = self.constraints
        theta = np.linspace(vc.theta_plus, theta_g, 401)
        q, dq, _ = self.configuration(theta)
        kg = np.empty(theta.size)
        for i in range(theta.size):
            d = self.model.swing_dynamics(q[:, i], dq[:, i])
            kg[i] = d.G[4] * float(d.D[4] @ dq[:, i])
        v_z = np.trapezoid(kg, theta)
        z_unit = np.array([1.0, theta_g])
        delta = self.impact(z_unit)[0]
        zeta_minus = -v_z / (1.0 - delta**2)
        return float(np.sqrt(max(zeta_minus, 1e-6) * 2.0))

    def poincare_jacobian(self, z_star, relative_step: float = 1e-5) -> np.ndarray:
        """Φ = ∂P/∂z⁻ at the fixed point (37), by central differences."""
        phi = np.empty((2, 2))
        for j in range(2):
            h = relative_step * max(1.0, abs(z_star[j]))
            e = np.zeros(2)
            e[j] = h
            phi[:, j] = (self.return_map(z_star + e) - self.return_map(z_star - e)) / (2 * h)
        return phi


@dataclasses.dataclass
class OrbitProfile:
    """The periodic orbit sampled in time, with the torques that enforce it."""

    t: np.ndarray  # (n,) s
    theta: np.ndarray  # (n,) rad
    eta1: np.ndarray  # (n,) kg·m²/s
    q: np.ndarray  # (5, n) rad
    v: np.ndarray  # (5, n) rad/s
    u: np.ndarray  # (4, n) N·m
    stance_force: np.ndarray  # (2, n) [F_h, F_v] N
    swing_foot: np.ndarray  # (2, n) [x, z] m, relative to the stance foot
    hip: np.ndarray  # (2, n) [x, z] m, relative to the stance foot


def enforcing_torques(model: PinnedDynamics, q, dq, ddq, theta_dot):
    """u making q(Θ(t)) exact, with Θ̈ from the unactuated row of eq. (1).

    Returns (u, q̇, q̈) for one point of the manifold moving at rate Θ̇.
    """
    d = model.swing_dynamics(q, dq)  # C_v is quadratic in the rate
    theta_ddot = -(float(d.D[4] @ ddq) * theta_dot**2 + d.C_v[4] * theta_dot**2 + d.G[4]) / float(
        d.D[4] @ dq
    )
    a = dq * theta_ddot + ddq * theta_dot**2
    u = (d.D @ a + d.C_v * theta_dot**2 + d.G)[:4]
    return u, dq * theta_dot, a


def orbit_profile(hzd: HybridZeroDynamics, step: StepSolution) -> OrbitProfile:
    """Samples one step of the orbit with torques, forces and foot positions."""
    model = hzd.model
    eta1, theta = step.z
    q, dq, ddq = hzd.configuration(theta)
    n = theta.size
    v = np.empty((5, n))
    u = np.empty((4, n))
    force = np.empty((2, n))
    foot = np.empty((2, n))
    hip = np.empty((2, n))
    for i in range(n):
        k = float(model.swing_dynamics(q[:, i], dq[:, i]).D[4] @ dq[:, i])
        u[:, i], v[:, i], _ = enforcing_torques(model, q[:, i], dq[:, i], ddq[:, i], eta1[i] / k)
        force[:, i] = model.stance_foot_force(q[:, i], v[:, i], u[:, i])
        foot[:, i] = model.swing_foot_position(q[:, i])
        hip[:, i] = model.hip_position(q[:, i])
    return OrbitProfile(step.t, theta, eta1, q, v, u, force, foot, hip)


def cost_of_transport(profile: OrbitProfile, total_mass_kg: float) -> float:
    """Specific mechanical cost of transport, eqs. (66)-(67)."""
    power = np.maximum(np.sum(profile.v[:4] * profile.u, axis=0), 0.0)
    work = np.trapezoid(power, profile.t)
    distance = abs(profile.hip[0, -1] - profile.hip[0, 0])
    return float(work / (total_mass_kg * GRAVITY * distance))


def post_impact_state(hzd: HybridZeroDynamics, z_minus):
    """(q⁺, q̇⁺, impulse) of the impact at z⁻, before projection onto z."""
    q, v = hzd.lift(z_minus)
    return hzd.model.impact_map(q, v)


@dataclasses.dataclass
class ImpactClosure:
    """A gait closed by eq. (41), with its impact quantities per unit Θ̇⁻."""

    constraints: VirtualConstraints
    # δ = η₁⁺/η₁⁻, the momentum ratio at impact.
    delta: float
    q_minus: np.ndarray  # (5,) rad
    dq_minus: np.ndarray  # (5,) q'(Θ⁻), rad/rad
    q_plus: np.ndarray  # (5,) rad
    v_plus: np.ndarray  # (5,) post-impact rates for Θ̇⁻ = 1, rad/rad
    impulse: np.ndarray  # (2,) on the new stance foot for Θ̇⁻ = 1, N·s/(rad/s)


def close_by_impact(
    geometry: StanceLegGeometry,
    model: PinnedDynamics,
    free_coefficients: np.ndarray,
    theta_minus: float,
) -> ImpactClosure:
    """Closes a gait by eq. (41): β₀ and β₁ from β_{M-1}, β_M through Δ.

    `free_coefficients` is β₂..β_M, shape (4, M - 1). β₀ is the relabelled
    pre-impact configuration and β₁ makes the post-impact velocity tangent to
    the manifold, so the gait is periodic by construction.
    """
    free = np.asarray(free_coefficients, float)
    degree = free.shape[1] + 1
    q_b_minus = free[:, -1]
    q_t = np.pi / 2 - q_b_minus[0] - geometry.psi(q_b_minus[2]) - theta_minus
    q_minus = np.append(q_b_minus, q_t)
    q_plus = relabel(q_minus)
    theta_plus = float(geometry.theta(q_plus))
    span = theta_minus - theta_plus
    dq_b = degree * (free[:, -1] - free[:, -2]) / span
    dq_t = -dq_b[0] - geometry.dpsi(q_b_minus[2]) * dq_b[2] - 1.0
    dq_minus = np.append(dq_b, dq_t)
    # Δ is linear in the rate: use Θ̇⁻ = 1.
    _, v_plus, impulse = model.impact_map(q_minus, dq_minus)
    theta_dot_plus = float(geometry.theta_gradient(q_plus) @ v_plus)
    beta0 = q_plus[:4]
    beta1 = beta0 + v_plus[:4] * span / (degree * theta_dot_plus)
    coefficients = np.column_stack([beta0, beta1, free])
    eta_minus = float(model.swing_dynamics(q_minus, dq_minus).D[4] @ dq_minus)
    eta_plus = float(model.swing_dynamics(q_plus, v_plus).D[4] @ v_plus)
    return ImpactClosure(
        constraints=VirtualConstraints(coefficients, theta_plus, float(theta_minus)),
        delta=eta_plus / eta_minus,
        q_minus=q_minus,
        dq_minus=dq_minus,
        q_plus=q_plus,
        v_plus=v_plus,
        impulse=impulse,
    )
