"""The adaptive trajectory generator of Sec. 5.3 (eqs. 40, 55-65), one tick.

References come from the gait surfaces q_d_aux(Θ, sl_r) of the library,
evaluated at the measured Θ and at a step length sl_r that follows the target
sl_d through the first-order transition (56). At each support-leg exchange:

- the reset law (55) picks the step length whose surface best fits the
  post-impact joints, sl_r(0) = argmin Σ (q_d_aux(Θ⁺, sl) - q_b⁺)², over the
  library's range (Brent's bounded search, compiled; scipy's `fminbound`
  step for step);
- the passive trend ϑ = q̇_b⁺ τ + q_b⁺ (61-62) is blended into q_d_aux with
  the cubic Bézier B_z(k_τ τ) (63-65), so each step starts with zero tracking
  error and zero error rate.

Outside the gaits' range [Θ⁻, Θ⁺] the references hold the posture at Θ⁺
(before it) and, past Θ⁻ with no touchdown yet, go on for `extend_rad`
before holding, so that the swing foot keeps reaching for ground that is
lower than designed: along the surfaces at Θ⁻ with their curvature fading
to zero over `curvature_fade_rad` (a smoothstep), then straight on. The
fade keeps q̈_d and its rate continuous at Θ⁻, which the nominal touchdown
follows by a few mrad: dropping the curvature at once stepped the swing
knee's q̈_d by about 90 rad/s² (a 0.7 N·m torque step) in the last tick or
two before every touchdown, and made the closed-loop Poincaré map jump with
the tick that fell on.

The feed-forward q̈_d of eq. (23) is whole: q̈_d = a_d + (∂q_d/∂Θ) Θ̈, with
a_d the terms in the measured Θ̇ and in the sl_r dynamics that `references`
returns, and ∂q_d/∂Θ beside it; Θ̈ depends on the joints' accelerations, so
the GPI (`gpi.gpi_torques`) solves it together with its own command.

These are compiled functions over arrays; `control.compound` runs them once
per control tick between the detector and the GPI controller.
"""

import dataclasses
import math

import numpy as np

from saurian_drake.model.jit import jit, record_dtype
from saurian_drake.systems.fields import NON_NEGATIVE, POSITIVE, require


@dataclasses.dataclass
class TrajectoryConfig:
    """Parameters of the adaptive trajectory generator (s, 1/s, rad), under a
    scenario's `gait.trajectory`."""

    # Time constant of the step-length transition (56) (s). The paper's
    # condition 5·τ_sl ≤ t_avg/2 (Sec. 5.3.1; checked when a scenario loads)
    # on Saurian's efficient gaits (mean step 0.478 s): its own 0.05 s breaks
    # it by 5 %, 0.045 s meets it.
    tau_sl_s: float = 0.045
    # Rate of the blend from the passive trend (65); it lasts 1/k_tau (s).
    # 5 (0.2 s, under half a step): B_z's second derivative at the exchange
    # is -6 k_tau² times the gap between the trend and the surfaces, a
    # feed-forward step that saturated the torques and lifted the new stance
    # foot at 12 after uneven touchdowns.
    k_tau_per_s: float = 5.0
    # Past Θ⁻ with no touchdown yet (a step down, a downhill), the swing leg
    # goes on along the surfaces' tangent at Θ⁻ for this much more Θ, and
    # only then holds its posture (rad). Holding at Θ⁻ left the foot hanging
    # above lower ground while the robot fell forward over the stance leg,
    # gaining speed it could not shed.
    extend_rad: float = 0.1
    # Over this much Θ past Θ⁻ the surfaces' curvature fades to zero (rad),
    # so that q̈_d and its rate are continuous there.
    curvature_fade_rad: float = 0.01

    def __post_init__(self):
        require(self, POSITIVE, "tau_sl_s", "k_tau_per_s", "curvature_fade_rad")
        require(self, NON_NEGATIVE, "extend_rad")


# `TrajectoryConfig` as `references` takes it (`jit.as_record`).
GENERATOR_RECORD = record_dtype(TrajectoryConfig)


@dataclasses.dataclass(frozen=True)
class SurfaceArrays:
    """The library's surfaces as the compiled functions take them.

    `coefficients[j, a, b]` multiplies x^a y^b for joint j (role order), with
    x = (Θ - Θ_c)/Θ_w and y = (sl - sl_c)/sl_w; `scales` is [Θ_c, Θ_w, sl_c,
    sl_w, sl_min, sl_max]; `theta_range` holds the power coefficients in y of
    Θ⁻(sl) (row 0) and Θ⁺(sl) (row 1).
    """

    coefficients: np.ndarray
    scales: np.ndarray
    theta_range: np.ndarray

    @classmethod
    def from_surfaces(cls, surfaces) -> "SurfaceArrays":
        minus = np.asarray(surfaces.theta_minus_coefficients, float)
        plus = np.asarray(surfaces.theta_plus_coefficients, float)
        n = max(len(minus), len(plus))
        theta_range = np.zeros((2, n))
        theta_range[0, : len(minus)] = minus
        theta_range[1, : len(plus)] = plus
        lo, hi = getattr(surfaces, "step_length_range_m", (np.nan, np.nan))
        scales = [surfaces.theta_center, surfaces.theta_scale]
        scales += [surfaces.step_center, surfaces.step_scale, lo, hi]
        return cls(
            np.ascontiguousarray(surfaces.coefficients, dtype=float),
            np.array(scales, dtype=float),
            theta_range,
        )


@jit
def _powers_into(u, n, scale, p):
    """Rows [u^k], d/dx [u^k] and d²/dx² [u^k] into p (3 x n), for x = x0 + scale·u."""
    for r in range(3):
        for k in range(n):
            p[r, k] = 0.0
    p[0, 0] = 1.0
    for k in range(1, n):
        p[0, k] = p[0, k - 1] * u
        p[1, k] = k * p[0, k - 1] / scale
        if k >= 2:
            p[2, k] = k * (k - 1) * p[0, k - 2] / (scale * scale)


@jit
def theta_range(theta_poly, scales, sl):
    """(Θ⁻, Θ⁺) of the gaits at step length sl (rad)."""
    y = (sl - scales[2]) / scales[3]
    lo = 0.0
    hi = 0.0
    for k in range(theta_poly.shape[1] - 1, -1, -1):
        lo = lo * y + theta_poly[0, k]
        hi = hi * y + theta_poly[1, k]
    return lo, hi


@jit
def surface_value(c, scales, theta, sl):
    """q_d_aux(Θ, sl) (4, role order, rad)."""
    q = np.empty(4)
    for j in range(4):
        q[j] = _surface_joint_value(c, scales, theta, sl, j)
    return q


@jit
def _surface_joint_value(c, scales, theta, sl, j):
    """q_d_aux(Θ, sl) of joint j (rad), the powers formed as it goes (as
    `_powers_into` forms them): the reset law's search calls it, allocating nothing."""
    n = c.shape[1]
    u = (theta - scales[0]) / scales[1]
    v = (sl - scales[2]) / scales[3]
    q = 0.0
    u_a = 1.0
    for a in range(n):
        s = 0.0
        v_b = 1.0
        for b in range(n):
            s += c[j, a, b] * v_b
            v_b = v_b * v
        q += s * u_a
        u_a = u_a * u
    return q


@jit
def surface_jet(c, scales, theta, sl):
    """q and ∂q/∂Θ, ∂²q/∂Θ², ∂q/∂sl, ∂²q/∂sl², ∂²q/∂Θ∂sl, each (4,)."""
    n = c.shape[1]
    jet = np.empty((6, 4))
    surface_jet_into(c, scales, theta, sl, np.empty((3, n)), np.empty((3, n)), jet)
    return jet[0], jet[1], jet[2], jet[3], jet[4], jet[5]


@jit
def surface_jet_into(c, scales, theta, sl, x, y, jet):
    """`surface_jet` into the rows of jet (6 x 4); x and y (3 x c.shape[1])
    are scratch for the powers of Θ and sl."""
    n = c.shape[1]
    _powers_into((theta - scales[0]) / scales[1], n, scales[1], x)
    _powers_into((sl - scales[2]) / scales[3], n, scales[3], y)
    px, dpx, ddpx, py, dpy, ddpy = x[0], x[1], x[2], y[0], y[1], y[2]
    for r in range(6):
        for j in range(4):
            jet[r, j] = 0.0
    for j in range(4):
        for a in range(n):
            cy = 0.0
            dcy = 0.0
            ddcy = 0.0
            for b in range(n):
                cy += c[j, a, b] * py[b]
                dcy += c[j, a, b] * dpy[b]
                ddcy += c[j, a, b] * ddpy[b]
            jet[0, j] += cy * px[a]
            jet[1, j] += cy * dpx[a]
            jet[2, j] += cy * ddpx[a]
            jet[3, j] += dcy * px[a]
            jet[4, j] += ddcy * px[a]
            jet[5, j] += dcy * dpx[a]


@jit
def blend(t_aux):
    """B_z of eq. (64) with b = [1, 1, 0, 0], and its first two derivatives."""
    if t_aux >= 1.0:
        return 0.0, 0.0, 0.0
    t = max(t_aux, 0.0)
    return (1 - t) ** 2 * (1 + 2 * t), -6 * t * (1 - t), -6 + 12 * t


@jit
def _fit_error(c, scales, theta_poly, theta_plus, q_b_plus, sl):
    lo, hi = theta_range(theta_poly, scales, sl)
    theta = min(max(theta_plus, lo), hi)
    error = 0.0
    for j in range(4):
        error += (_surface_joint_value(c, scales, theta, sl, j) - q_b_plus[j]) ** 2
    return error


@jit
def reset_step_length(c, scales, theta_poly, theta_plus, q_b_plus):
    """(sl_d⁺)* of eq. (55) over the library's step lengths (m).

    Brent's bounded minimization as scipy's `minimize_scalar(method=
    "bounded", options={"xatol": 1e-5})` does it, step for step.
    """
    xatol = 1e-5
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = scales[4], scales[5]
    fulc = a + golden_mean * (b - a)
    nfc = fulc
    xf = fulc
    rat = 0.0
    e = 0.0
    x = xf
    fx = _fit_error(c, scales, theta_poly, theta_plus, q_b_plus, x)
    num = 1
    ffulc = fx
    fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if (abs(p) < abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = (p + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    si = 1.0 if xm - xf >= 0 else -1.0  # sign, 1 at 0
                    rat = tol1 * si
            else:
                golden = True
        if golden:
            e = a - xf if xf >= xm else b - xf
            rat = golden_mean * e
        si = 1.0 if rat >= 0 else -1.0  # sign, 1 at 0
        x = xf + si * max(abs(rat), tol1)
        fu = _fit_error(c, scales, theta_poly, theta_plus, q_b_plus, x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= 500:
            break
    return xf


@jit
def fade(past, length):
    """(F, F', F''): past Θ⁻ by `past` (≤ 0), the share of the surfaces'
    curvature ∂²q/∂Θ² in the references. F'' falls from 1 to 0 over
    `length` as a smoothstep, so that q̈_d and its rate stay continuous."""
    u = min(-past / length, 1.0)
    f = length * length * (u * u / 2 - u**4 / 4 + u**5 / 10)
    df = -length * (u - u**3 + u**4 / 2)
    if past < -length:  # straight on
        f += df * (past + length)
    return f, df, 1 - 3 * u * u + 2 * u**3


@jit
def references(c, scales, theta_poly, config, theta, theta_dot, sl, sl_target, tau, q_plus, v_plus):
    """q_d, q̇_d, a_d and ∂q_d/∂Θ (each 4, role order) of one tick, as
    `references_into` gives them."""
    n = c.shape[1]
    out = np.empty((4, 4))
    references_into(
        c, scales, theta_poly, config, theta, theta_dot, sl, sl_target, tau, q_plus, v_plus,
        np.empty((3, n)), np.empty((3, n)), np.empty((6, 4)), out,
    )  # fmt: skip
    return out[0], out[1], out[2], out[3]


@jit
def references_into(c, scales, theta_poly, config, theta, theta_dot, sl, sl_target, tau, q_plus,
                    v_plus, x, y, jet, out):  # fmt: skip
    """q_d, q̇_d, a_d and ∂q_d/∂Θ (4, role order) of one tick, into the rows
    of out (4 x 4); x, y and jet are `surface_jet_into`'s scratch.

    The references' second derivative is q̈_d = a_d + (∂q_d/∂Θ) Θ̈. `config`
    is a `TrajectoryConfig` as a `GENERATOR_RECORD`; Θ and Θ̇ are measured, sl
    is sl_r, τ the time since the exchange, q_plus and v_plus the joints and
    their rates after it (the passive trend's start).
    """
    tau_sl, k = config.tau_sl_s, config.k_tau_per_s
    extend, fade_length = config.extend_rad, config.curvature_fade_rad
    # Outside the gaits' range of Θ the surfaces are not extrapolated:
    # before Θ⁺ the references hold the posture at Θ⁺; past Θ⁻ they go
    # on from Θ⁻, the curvature fading, for `extend_rad`, then hold.
    lo, hi = theta_range(theta_poly, scales, sl)
    past = 0.0
    follows = 1.0  # 0 where the references hold still: they do not move with Θ
    if theta > hi:
        theta, theta_dot, follows = hi, 0.0, 0.0
    elif theta < lo:
        past = max(theta - lo, -extend)
        if past == -extend:
            theta_dot, follows = 0.0, 0.0
        theta = lo
    sl_dot = (sl_target - sl) / tau_sl
    sl_ddot = -sl_dot / tau_sl
    surface_jet_into(c, scales, theta, sl, x, y, jet)
    q, dq, ddq, q_sl, q_slsl, q_thsl = jet[0], jet[1], jet[2], jet[3], jet[4], jet[5]
    b, db, ddb = blend(k * tau)
    f0, f1, f2 = fade(past, fade_length)
    q_d, v_d, a_d, gain = out[0], out[1], out[2], out[3]
    for j in range(4):
        qj, slope, curvature = q[j], dq[j], ddq[j]
        if past != 0.0:  # on from Θ⁻, the curvature fading
            qj += dq[j] * past + ddq[j] * f0
            slope = dq[j] + ddq[j] * f1
            curvature = ddq[j] * f2
        gain[j] = follows * slope * (1 - b)
        v_aux = slope * theta_dot + q_sl[j] * sl_dot
        a_aux = (
            curvature * theta_dot**2
            + 2 * q_thsl[j] * theta_dot * sl_dot
            + q_slsl[j] * sl_dot**2
            + q_sl[j] * sl_ddot
        )
        gap = v_plus[j] * tau + q_plus[j] - qj  # the passive trend less the surface
        q_d[j] = qj + gap * b
        v_d[j] = v_aux + (v_plus[j] - v_aux) * b + gap * db * k
        a_d[j] = a_aux * (1 - b) + 2 * (v_plus[j] - v_aux) * db * k + gap * ddb * k * k
