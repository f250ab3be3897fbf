"""The multivariable robust GPI controller of Sec. 3 (eqs. 16-33), one tick.

Partial feedback linearization from an internal model (eqs. 18-20) turns the
actuated joints into four chains q̈_b = u_GPI + γ (eq. 21), each closed by a
GPI compensator (eq. 29): an integral reconstructor of the error rate (eq. 25)
and m + 1 iterated integrals of the tracking error (eq. 28), m = 3. No state
observer and no measured velocity: only joint positions and the torso pitch.

Sampling. The paper designs the compensator in continuous time: the gains of
eq. (33) place the roots s_i of the error's closed loop. Run at a period T,
with the command applied one loop delay after the measurement it comes from
(one plant step in Drake's discrete simulation, two periods on real drives),
those gains put the loop's poles far from e^{s_i T} (at the paper's roots and
T = 1 ms, -33.7 ± 7.0j, -39.5 ± 28.4j, -90.7 ± 91.7j 1/s with one period of
delay). `gpi_design` therefore turns the roots into the gains of the sampled
loop: the error chain ë = e_u discretised exactly under the zero-order hold,
the delay as the compensator's memory of its latest commands, and the loop's
poles placed at e^{s_i T} (those of the delay at the origin). The
reconstructor then integrates the commands as the plant applies them, so it
stays an estimate of ė. The derivation is in docs/controller.md.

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

import functools
import math
import typing

import mpmath
import numpy as np

from saurian_drake.model.jit import jit
from saurian_drake.model.pinned import solve_in_place

# Closed-loop roots of the dominant polynomial (33), Sec. 6.
DEFAULT_ROOTS = (-40.0, -50.0, -60.0, -65.0, -70.0, -75.0)
DISTURBANCE_MODEL_ORDER = 3  # m of eq. (17)


# The compensator's memory of its latest commands (c_{k-1} .. c_{k-HELD}),
# which the sampled design needs for a loop delay below HELD periods (a
# design uses as many as its delay needs, `GpiDesign.held`).
HELD = 8
# Rows of the compensator's state (one column per joint): the reconstructor
# ê̇, the iterated integrals ∫e .. ∫∫∫∫e, then the held commands.
COMPENSATOR_ROWS = 5 + HELD
# The design's working precision (decimal digits): its poles cluster within
# 0.08 of z = 1, where a placement in double precision loses most digits.
_DIGITS = 50
# Designs: the sampled loop's (the default), or the paper's continuous
# gains run as they are, with forward-Euler integrators.
DESIGNS = ("sampled", "continuous")


def gpi_gains(roots) -> np.ndarray:
    """[k_{m+n}, ..., k_0] from the closed-loop roots (eq. 33), n = 2."""
    roots = np.asarray(roots, dtype=float)
    if len(roots) != DISTURBANCE_MODEL_ORDER + 3:
        raise ValueError(f"a GPI of order m = 3 needs 6 roots, got {len(roots)}")
    if np.any(np.real(roots) >= 0):
        raise ValueError(f"closed-loop roots must be stable, got {roots}")
    return np.real(np.poly(roots))[1:]


class GpiDesign(typing.NamedTuple):
    """The compensator's constants: e_u = -gains · [ê̇, e, ∫e, ∫∫e, ∫∫∫e,
    ∫∫∫∫e, c_{k-1}, .., c_{k-held}] and ê̇ += reconstructor · [c_k, ..,
    c_{k-held}] each period, c the commands e_u (rad/s²)."""

    gains: np.ndarray  # (COMPENSATOR_ROWS + 1,), zero beyond the held commands'
    reconstructor: np.ndarray  # (HELD + 1,), s
    held: int  # the latest commands the compensator holds (≤ HELD)


def delay_parts(period_s: float, delay_s: float):
    """(n, f) of a loop delay τ = n T + f, 0 ≤ f < T (f an mpmath number;
    a part below 1e-9 T is none); the commands in flight are n + (f > 0)."""
    T, tau = mpmath.mpf(period_s), mpmath.mpf(delay_s)
    n = int(mpmath.floor(tau / T + mpmath.mpf("1e-9")))
    f = max(tau - n * T, mpmath.mpf(0))
    return n, (f if f >= T * mpmath.mpf("1e-9") else mpmath.mpf(0))


def error_chain(period_s: float, delay_s: float, held: int = HELD):
    """The sampled error chain ë = c with its loop delay, exactly under the
    zero-order hold, with the compensator's integrals: x_{k+1} = A x_k + B c_k
    for x = [e, ė, ∫e, ∫∫e, ∫∫∫e, ∫∫∫∫e, c_{k-1}, .., c_{k-held}] (mpmath
    matrices), and the weights w_j (s) of ė_{k+1} = ė_k + Σ_j w_j c_{k-j}.

    A delay τ = n T + f (0 ≤ f < T) applies c_{k-n-1} over the first f of the
    period [t_k, t_k + T) and c_{k-n} over the rest, r = T - f."""
    T = mpmath.mpf(period_s)
    n, f = delay_parts(period_s, delay_s)
    r = T - f
    if n + (f > 0) > held:
        raise ValueError(f"a loop delay of {delay_s} s needs more than {held} held commands")
    size = 6 + held
    A, B = mpmath.zeros(size, size), mpmath.zeros(size, 1)
    A[0, 0] = A[1, 1] = 1
    A[0, 1] = T
    for i in range(2, 6):
        A[i, i] = 1
        A[i, i - 1 if i > 2 else 0] = T
    weights = [mpmath.mpf(0)] * (held + 1)
    # c_{k-n} over r, c_{k-n-1} over f (after which ė has moved by f c_{k-n-1}).
    for j, (on_e, on_rate) in ((n, (r**2 / 2, r)), (n + 1, (f**2 / 2 + f * r, f))):
        if on_rate == 0:
            continue
        weights[j] = on_rate
        column = B if j == 0 else A
        at = 0 if j == 0 else 5 + j
        column[0, at] += on_e
        column[1, at] += on_rate
    if held:
        B[6] = 1
        for j in range(1, held):
            A[6 + j, 5 + j] = 1
    return A, B, weights


@functools.lru_cache(maxsize=64)
def _sampled_design(roots: tuple, period_s: float, delay_s: float) -> GpiDesign:
    with mpmath.workdps(_DIGITS):
        T = mpmath.mpf(period_s)
        n, f = delay_parts(period_s, delay_s)
        held = n + (f > 0)
        A, B, weights = error_chain(period_s, delay_s, held)
        size = A.rows
        # Placement in the delta operator, δ = (z - 1)/T, where the sampled
        # loop looks like the continuous one (Ackermann's formula).
        identity = mpmath.eye(size)
        A_d, B_d = (A - identity) / T, B / T
        poles = [mpmath.expm1(mpmath.mpf(s) * T) / T for s in roots] + [-1 / T] * held
        reach = mpmath.zeros(size, size)
        column = B_d
        for j in range(size):
            for i in range(size):
                reach[i, j] = column[i]
            column = A_d * column
        polynomial = identity
        for p in poles:
            polynomial = polynomial * (A_d - p * identity)
        last = mpmath.zeros(1, size)
        last[0, size - 1] = 1
        K = last * mpmath.inverse(reach) * polynomial
        gains = np.zeros(COMPENSATOR_ROWS + 1)
        # x = [e, ė, ...]: ė is the reconstructor's ê̇, gains' first entry.
        gains[0], gains[1] = float(K[0, 1]), float(K[0, 0])
        for i in range(2, size):
            gains[i] = float(K[0, i])
        reconstructor = np.zeros(HELD + 1)
        reconstructor[: len(weights)] = [float(w) for w in weights]
    return GpiDesign(gains, reconstructor, held)


def gpi_design(roots, period_s: float, delay_s: float, design: str = "sampled") -> GpiDesign:
    """The compensator for the error roots `roots` (1/s, eq. 33) at the period
    `period_s`, the command applied `delay_s` after its measurement (s, less
    than HELD periods).

    "sampled": the sampled loop's poles at e^{s_i T}, the delay's at the
    origin. "continuous": the gains of eq. (33) and a reconstructor that
    integrates each command over the period it is computed in, by forward
    Euler, as the paper writes the compensator (the loop delay is then not
    seen)."""
    k = gpi_gains(roots)
    if design == "continuous":
        gains = np.zeros(COMPENSATOR_ROWS + 1)
        gains[:6] = k
        reconstructor = np.zeros(HELD + 1)
        reconstructor[0] = period_s
        return GpiDesign(gains, reconstructor, 0)
    if design != "sampled":
        raise ValueError(f"design {design!r} is not one of {DESIGNS}")
    if not 0.0 <= delay_s < HELD * period_s:
        raise ValueError(f"a loop delay of {delay_s} s is outside [0, {HELD} periods)")
    return _sampled_design(tuple(float(r) for r in roots), float(period_s), float(delay_s))


def sampled_loop(design: GpiDesign, period_s: float, delay_s: float) -> np.ndarray:
    """The map x_k -> x_{k+1} of one joint's sampled loop, as a matrix: the
    compiled compensator (`gpi_command`, `gpi_advance`) on the chain ë = c,
    integrated exactly over each period, where c_{k-n-1} acts over the first
    f and c_{k-n} over the rest of [t_k, t_k + T) for a delay τ = n T + f
    (less than HELD periods). x = [e, ė, the plant's c_{k-1} .. c_{k-HELD},
    the compensator's rows]."""
    n, f = delay_parts(period_s, delay_s)
    f = float(f)
    if n + (f > 0) > HELD:
        raise ValueError(f"a loop delay of {delay_s} s is beyond {HELD} periods")
    size = 2 + HELD + COMPENSATOR_ROWS

    def step(x):
        e, e_dot = x[0], x[1]
        compensator = x[2 + HELD :].reshape(COMPENSATOR_ROWS, 1).copy()
        c = gpi_command(design, compensator, np.array([e]))
        commands = np.r_[c, x[2 : 2 + HELD]]  # c_k, c_{k-1}, ...
        for duration, j in ((f, n + 1), (period_s - f, n)):
            if duration > 0:
                a = commands[j]
                e, e_dot = e + e_dot * duration + a * duration**2 / 2, e_dot + a * duration
        gpi_advance(design, compensator, np.array([x[0]]), c, True, period_s)
        return np.r_[e, e_dot, commands[:HELD], compensator.ravel()]

    return np.column_stack([step(column) for column in np.eye(size)])


def loop_poles(design: GpiDesign, period_s: float, delay_s: float) -> np.ndarray:
    """The poles of `sampled_loop` as s = ln(z)/T (1/s, sorted), leaving out
    those of the delays (|z| < 0.5: the commands in flight, at the origin by
    design) and the reconstructor's offset ê̇ - ė (z = 1, constant, which e
    does not see). Computed from (M - I)/T, where poles near z = 1 stay apart."""
    loop = sampled_loop(design, period_s, delay_s)
    delta = np.linalg.eigvals((loop - np.eye(len(loop))) / period_s)
    z = 1.0 + period_s * delta
    kept = z[(np.abs(z) > 0.5) & (np.abs(delta) > 1e-6)]
    return np.sort_complex(np.log(kept.astype(complex)) / period_s)


@jit
def gpi_command(design, compensator, e):
    """e_u = -k5 ê̇ - k4 e - k3 ∫e - k2 ∫∫e - k1 ∫∫∫e - k0 ∫∫∫∫e - Σ_j k_{d,j} c_{k-j}
    (eqs. 27-28; the held commands' terms are the sampled design's).

    `compensator` (COMPENSATOR_ROWS x 4, one column per joint): [ê̇, ∫e, ∫∫e,
    ∫∫∫e, ∫∫∫∫e, c_{k-1}, .., c_{k-HELD}]; `design` a `GpiDesign`.
    """
    out = np.empty(e.shape[0])
    gpi_command_into(design[0], design[2], compensator, e, out)
    return out


@jit
def gpi_command_into(gains, held, compensator, e, out):
    """`gpi_command` into `out` (as long as e), of a design's `gains` and `held`."""
    for j in range(e.shape[0]):
        s = gains[0] * compensator[0, j] + gains[1] * e[j]
        for i in range(1, 5 + held):
            s += gains[i + 1] * compensator[i, j]
        out[j] = -s


@jit
def gpi_advance(design, compensator, e, e_u_realised, integrate_errors, period_s):
    """The compensator's state one period later, in place (`gpi_advance_into`)."""
    gpi_advance_into(design[1], design[2], compensator, e, e_u_realised, integrate_errors,
                     period_s)  # fmt: skip


@jit
def gpi_advance_into(reconstructor, held, compensator, e, e_u_realised, integrate_errors,
                     period_s):  # fmt: skip
    """The compensator's state one period later, in place: the iterated
    integrals by forward Euler (the design's own definition of them), the
    reconstructor by the commands as the plant applies them (`reconstructor`,
    a `GpiDesign`'s), the `held` latest commands shifted by the realised one."""
    for j in range(e.shape[0]):
        if integrate_errors:
            for i in range(4, 1, -1):
                compensator[i, j] += period_s * compensator[i - 1, j]
            compensator[1, j] += period_s * e[j]
        applied = reconstructor[0] * e_u_realised[j]
        for i in range(1, held + 1):
            applied += reconstructor[i] * compensator[4 + i, j]
        compensator[0, j] += applied
        if held > 0:
            for i in range(4 + held, 5, -1):
                compensator[i, j] = compensator[i - 1, j]
            compensator[5, j] = e_u_realised[j]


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
def gpi_torques(design, period_s, limit, compensator, joints, q_d, a_d, theta_gain, theta_row, D,
                G):  # fmt: skip
    """One GPI tick in role order; returns (u (4, N·m), Θ̈ rad/s²) and advances the state.

    `design` is a `GpiDesign` (gains, reconstructor), `compensator` its state
    (`gpi_command`).
    `joints`, `q_d` are the measured joints and their references (rad), the
    references' q̈_d = a_d + theta_gain Θ̈ (`trajectory.references`);
    `theta_row` is (w, r₀) of Θ̈ = w·q̈_b + r₀; D, G the internal model's at
    the measured configuration.
    """
    u = np.empty(4)
    theta_ddot = gpi_torques_into(
        design[0], design[1], design[2], period_s, limit, compensator, joints, q_d, a_d,
        theta_gain, theta_row[0], theta_row[1], D, G, np.empty(GPI_SCRATCH_SIZE), u,
    )  # fmt: skip
    return u, theta_ddot


@jit
def gpi_torques_into(gains, reconstructor, held, period_s, limit, compensator, joints, q_d, a_d,
                     theta_gain, w_theta, r_theta, D, G, scratch, u):  # fmt: skip
    """`gpi_torques` with u written into `u` (4); returns Θ̈. `scratch` has
    `GPI_SCRATCH_SIZE` elements; (w_theta, r_theta) is `gpi_torques`' theta_row."""
    e = scratch[0:4]
    e_u = scratch[4:8]
    kappa_1 = scratch[8:24].reshape(4, 4)
    w = scratch[24:28]
    for j in range(4):
        e[j] = joints[j] - q_d[j]
    gpi_command_into(gains, held, compensator, e, e_u)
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
    gpi_advance_into(reconstructor, held, compensator, e, e_u, not saturated, period_s)
    return theta_ddot
