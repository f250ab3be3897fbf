"""The multivariable robust GPI controller of Sec. 3 (eqs. 16-33), one tick.

Partial feedback linearization from an internal model (eqs. 18-20) turns the
actuated joints into four chains q̈_b = u_GPI + γ (eq. 21), each closed by a
GPI compensator (eq. 29): an integral reconstructor of the error rate (eq. 25)
and m + 1 iterated integrals of the tracking error (eq. 28), m = 3. No state
observer and no measured velocity: only joint positions and the torso pitch.

Feed-forward. u*_GPI = q̈_d (eq. 23) in whole: the references' q̈_d = a_d +
(∂q_d/∂Θ) Θ̈ has a term in Θ̈, which depends on the joints' accelerations
(Θ̈ = w·q̈_b + r₀, the internal model's unactuated row eliminating q̈_T,
`pinned.theta_joint_acceleration`). It is solved exactly with the feedback
linearization: with q̈_b = q̈_d + e_u, Θ̈ = (w·(a_d + e_u) + r₀)/(1 - w·∂q_d/∂Θ),
so that under the internal model the error obeys ë = e_u, the chain (22)
with the designed roots. (Θ̈ of the zero dynamics, which assumes e_u = 0,
would leave the loop gain along ∂q_d/∂Θ scaled by 1 - w·∂q_d/∂Θ, which is
0.83-1.35 over the nominal walk's steps.) Θ̈ needs the measured rates, as the generator's Θ̇ does; the
compensator itself still uses positions only.

Saturation. Torques are clamped at ±torque limit. The reconstructor then
integrates the *realised* input e_u (recomputed from the clamped torques
through the internal model), so that it stays an estimate of ė; the iterated
error integrals are frozen while any joint saturates (conditional integration),
so they do not wind up.

These are compiled functions over arrays; `control.compound.CompoundController`
runs them once per control tick after the detector and the generator.
"""

import math

import numpy as np

from saurian_drake.model.jit import jit
from saurian_drake.model.pinned import solve_in_place

# Closed-loop roots of the dominant polynomial (33), Sec. 6.
DEFAULT_ROOTS = (-40.0, -50.0, -60.0, -65.0, -70.0, -75.0)
DISTURBANCE_MODEL_ORDER = 3  # m of eq. (17)


def gpi_gains(roots) -> np.ndarray:
    """[k_{m+n}, ..., k_0] from the closed-loop roots (eq. 33), n = 2."""
    roots = np.asarray(roots, dtype=float)
    if len(roots) != DISTURBANCE_MODEL_ORDER + 3:
        raise ValueError(f"a GPI of order m = 3 needs 6 roots, got {len(roots)}")
    if np.any(np.real(roots) >= 0):
        raise ValueError(f"closed-loop roots must be stable, got {roots}")
    return np.real(np.poly(roots))[1:]


@jit
def gpi_command(gains, integrators, e):
    """e_u = -k5 ê̇ - k4 e - k3 ∫e - k2 ∫∫e - k1 ∫∫∫e - k0 ∫∫∫∫e (eqs. 27-28).

    `integrators` (5 x 4, one column per joint): [ê̇, ∫e, ∫∫e, ∫∫∫e, ∫∫∫∫e].
    """
    out = np.empty(e.shape[0])
    gpi_command_into(gains, integrators, e, out)
    return out


@jit
def gpi_command_into(gains, integrators, e, out):
    """`gpi_command` into `out` (as long as e)."""
    for j in range(e.shape[0]):
        s = gains[0] * integrators[0, j] + gains[1] * e[j]
        for i in range(1, 5):
            s += gains[i + 1] * integrators[i, j]
        out[j] = -s


@jit
def gpi_advance(integrators, e, e_u_realised, integrate_errors, period_s):
    """The compensator's state one period later, in place (forward Euler)."""
    for j in range(e.shape[0]):
        if integrate_errors:
            for i in range(4, 1, -1):
                integrators[i, j] += period_s * integrators[i - 1, j]
            integrators[1, j] += period_s * e[j]
        integrators[0, j] += period_s * e_u_realised[j]


@jit
def feedback_linearization_into(D, G, kappa_1, w):
    """κ₁ (4 x 4) and w (4), written in place, with u = κ₁ v + w for q̈_b = v
    (eqs. 16, 18-20, B₁ = I), from the pinned model's D and G in role order
    (the internal model)."""
    for i in range(4):
        coupling = D[i, 4] / D[4, 4]
        for j in range(4):
            kappa_1[i, j] = D[i, j] - coupling * D[4, j]
        w[i] = G[i] - coupling * G[4]


# The scratch of `gpi_torques_into` (one vector): e, e_u, κ₁ (row-major), w.
GPI_SCRATCH_SIZE = 28


@jit
def gpi_torques(gains, period_s, limit, integrators, joints, q_d, a_d, theta_gain, theta_row, D, G):
    """One GPI tick in role order; returns (u (4, N·m), Θ̈ rad/s²) and advances the state.

    `joints`, `q_d` are the measured joints and their references (rad), the
    references' q̈_d = a_d + theta_gain Θ̈ (`trajectory.references`);
    `theta_row` is (w, r₀) of Θ̈ = w·q̈_b + r₀; D, G the internal model's at
    the measured configuration.
    """
    u = np.empty(4)
    theta_ddot = gpi_torques_into(
        gains, period_s, limit, integrators, joints, q_d, a_d, theta_gain, theta_row[0],
        theta_row[1], D, G, np.empty(GPI_SCRATCH_SIZE), u,
    )  # fmt: skip
    return u, theta_ddot


@jit
def gpi_torques_into(gains, period_s, limit, integrators, joints, q_d, a_d, theta_gain, w_theta,
                     r_theta, D, G, scratch, u):  # fmt: skip
    """`gpi_torques` with u written into `u` (4); returns Θ̈. `scratch` has
    `GPI_SCRATCH_SIZE` elements; (w_theta, r_theta) is `gpi_torques`' theta_row."""
    e = scratch[0:4]
    e_u = scratch[4:8]
    kappa_1 = scratch[8:24].reshape(4, 4)
    w = scratch[24:28]
    for j in range(4):
        e[j] = joints[j] - q_d[j]
    gpi_command_into(gains, integrators, e, e_u)
    feedback_linearization_into(D, G, kappa_1, w)
    coupling = 1.0
    lead = r_theta
    for j in range(4):
        coupling -= w_theta[j] * theta_gain[j]
        lead += w_theta[j] * (a_d[j] + e_u[j])
    theta_ddot = lead / coupling
    finite = True
    for i in range(4):
        u[i] = w[i]
        for j in range(4):
            u[i] += kappa_1[i, j] * (a_d[j] + theta_gain[j] * theta_ddot + e_u[j])
        finite = finite and math.isfinite(u[i])
    saturated = False
    for i in range(4):
        if not finite:
            u[i] = 0.0
        elif u[i] > limit or u[i] < -limit:
            u[i] = min(max(u[i], -limit), limit)
            saturated = True
    if saturated:  # the input the clamped torques realise, and its Θ̈
        realised = e_u  # e_u is written again below from realised, element by element
        for i in range(4):
            realised[i] = u[i] - w[i]
        solve_in_place(kappa_1, realised)
        theta_ddot = r_theta
        for j in range(4):
            theta_ddot += w_theta[j] * realised[j]
        for j in range(4):
            e_u[j] = realised[j] - a_d[j] - theta_gain[j] * theta_ddot
    gpi_advance(integrators, e, e_u, not saturated, period_s)
    return theta_ddot
