"""The adaptive trajectory generator of Sec. 5.3 (eqs. 40, 55-65).

References come from the gait surfaces q_d_aux(Θ, sl_r) of the library,
evaluated at the measured Θ and at a step length sl_r that follows the target sl_d through the first-order
transition (56). At each support-leg exchange:

- the reset law (55) picks the step length whose surface best fits the
  post-impact joints, sl_r(0) = argmin Σ (q_d_aux(Θ⁺, sl) - q_b⁺)², over the
  library's range;
- the passive trend ϑ = q̇_b⁺ τ + q_b⁺ (61-62) is blended into q_d_aux with
  the cubic Bézier B_z(k_τ τ) (63-65), so each step starts with zero tracking
  error and zero error rate.

Outside the gaits' range [Θ⁻, Θ⁺] the references hold the posture at Θ⁺
(before it) and, past Θ⁻ with no touchdown yet, go on along the surfaces'
tangent for `extend_rad` before holding, so that the swing foot keeps
reaching for ground that is lower than designed.

The feed-forward q̈_d uses the measured Θ̇ and the sl_r dynamics; the term
in Θ̈ is left to the GPI's disturbance rejection (it is part of γ).
"""

import dataclasses
import logging

import numpy as np
from numpy.polynomial import polynomial
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem
from scipy.optimize import minimize_scalar

from saurian_drake.dynamics import pinned_model, pinned_state, relabel
from saurian_drake.model import ModelParameters

log = logging.getLogger(__name__)


@dataclasses.dataclass
class TrajectoryConfig:
    """Parameters of the adaptive trajectory generator."""

    # Time constant of the step-length transition (56) (s).
    tau_sl_s: float = 0.05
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


class SurfaceJet:
    """Fast evaluation of the gait surfaces and their partials at one point.

    The library's surfaces are q(Θ, sl) = Σ c_jab x^a y^b with x, y affine
    in Θ and sl; `__call__` returns q and ∂q/∂Θ, ∂²q/∂Θ², ∂q/∂sl, ∂²q/∂sl²,
    ∂²q/∂Θ∂sl, each (4,) in the role order of q_s.
    """

    def __init__(self, surfaces):
        self._c = np.asarray(surfaces.coefficients)
        self._x0, self._xs = surfaces.theta_center, surfaces.theta_scale
        self._y0, self._ys = surfaces.step_center, surfaces.step_scale
        self._theta_plus = np.asarray(surfaces.theta_plus_coefficients)
        self._theta_minus = np.asarray(surfaces.theta_minus_coefficients)
        self._n = n = self._c.shape[1]
        k = np.arange(n, dtype=float)
        self._d1, self._d2 = k[1:], (k * (k - 1))[2:]

    def _basis(self, u, scale):
        """[u^k], d/dx [u^k] and d²/dx² [u^k] for x = x0 + scale·u."""
        p = np.ones(self._n)
        p[1:] = np.cumprod(np.full(self._n - 1, u))
        dp = np.zeros(self._n)
        dp[1:] = self._d1 * p[:-1] / scale
        ddp = np.zeros(self._n)
        ddp[2:] = self._d2 * p[:-2] / (scale * scale)
        return p, dp, ddp

    def theta_range(self, sl) -> tuple[float, float]:
        """(Θ⁻, Θ⁺) of the gaits at step length sl (rad)."""
        y = (sl - self._y0) / self._ys
        return (float(polynomial.polyval(y, self._theta_minus)),
                float(polynomial.polyval(y, self._theta_plus)))

    def value(self, theta, sl) -> np.ndarray:
        px, _, _ = self._basis((theta - self._x0) / self._xs, self._xs)
        py, _, _ = self._basis((sl - self._y0) / self._ys, self._ys)
        return np.einsum("jab,a,b->j", self._c, px, py)

    def __call__(self, theta, sl):
        px, dpx, ddpx = self._basis((theta - self._x0) / self._xs, self._xs)
        py, dpy, ddpy = self._basis((sl - self._y0) / self._ys, self._ys)
        cy, dcy, ddcy = self._c @ py, self._c @ dpy, self._c @ ddpy  # (4, n)
        return (cy @ px, cy @ dpx, cy @ ddpx, dcy @ px, ddcy @ px, dcy @ dpx)


def blend(t_aux: float):
    """B_z of eq. (64) with b = [1, 1, 0, 0], and its first two derivatives."""
    if t_aux >= 1.0:
        return 0.0, 0.0, 0.0
    t = max(t_aux, 0.0)
    return (1 - t) ** 2 * (1 + 2 * t), -6 * t * (1 - t), -6 + 12 * t


# Layout of the discrete state.
_STANCE, _T0 = 0, 1
_Q_PLUS, _V_PLUS = slice(2, 6), slice(6, 10)
_SL_R = 10
_PREVIOUS = slice(11, 25)  # the measured state one sample ago


class TrajectoryGenerator(LeafSystem):
    """References for the four actuated joints.

    .. pydrake_system::

        name: TrajectoryGenerator
        input_ports:
        - measured_state (14: station order)
        - gait_phase (3: from the ImpactDetector)
        - step_length (1: target sl_d, m)
        output_ports:
        - references (12: q_d, q̇_d, q̈_d of [h_l, h_r, k_l, k_r]; rad, rad/s,
          rad/s²)
        - step_length_reference (1: sl_r, m)
    """

    def __init__(
        self,
        library,
        *,
        period_s: float = 1e-3,
        config: TrajectoryConfig | None = None,
        internal_model: ModelParameters | None = None,
        initial_state=None,
        initial_step_length_m: float | None = None,
    ):
        super().__init__()
        self._jet = SurfaceJet(library.surfaces)
        self._config = config or TrajectoryConfig()
        self._period = period_s
        self._model = pinned_model(internal_model)
        self._sl_bounds = tuple(library.surfaces.step_length_range_m)
        t_avg = float(np.mean([g.period_s for g in library.gaits]))
        if 5 * self._config.tau_sl_s > t_avg / 2:
            log.warning(
                "tau_sl = %.3f s breaks 5·tau_sl <= t_avg/2 = %.3f s (Sec. 5.3.1): "
                "sl_r will not settle within half a step",
                self._config.tau_sl_s,
                t_avg / 2,
            )
        self._state_port = self.DeclareVectorInputPort("measured_state", 14)
        self._phase_port = self.DeclareVectorInputPort("gait_phase", 3)
        self._sl_port = self.DeclareVectorInputPort("step_length", 1)
        initial = np.zeros(25)
        if initial_state is not None:
            initial[_Q_PLUS] = initial_state[3:7]
            initial[_V_PLUS] = initial_state[10:14]
            initial[_PREVIOUS] = initial_state
        initial[_SL_R] = initial_step_length_m or np.mean(self._sl_bounds)
        self._x = self.DeclareDiscreteState(initial)
        self.DeclareVectorOutputPort("references", 12, self._calc_references)
        self.DeclareVectorOutputPort("step_length_reference", 1, self._calc_sl, {self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period_s, offset_sec=0.0, update=self._update
        )

    # ---- the reset law ------------------------------------------------------
    def reset_step_length(self, theta_plus: float, q_b_plus: np.ndarray) -> float:
        """(sl_d⁺)* of eq. (55) over the library's step lengths."""
        lo, hi = self._sl_bounds

        def error(sl):
            theta = np.clip(theta_plus, *self._jet.theta_range(sl))
            return float(np.sum((self._jet.value(theta, sl) - q_b_plus) ** 2))

        return float(
            minimize_scalar(error, bounds=(lo, hi), method="bounded", options={"xatol": 1e-5}).x
        )

    def _current(self, context):
        """The state as it is after this sample's exchange, if any.

        The passive trend starts at the joints measured at the exchange
        (positions do not jump at an impact) with the rates predicted from the
        previous sample (just before the impact) through the internal model's
        impact map, as in eq. (62): during a compliant touchdown the measured
        rates are not yet the post-impact ones.
        """
        x = context.get_discrete_state(self._x).value().copy()
        stance = int(round(self._phase_port.Eval(context)[0]))
        if stance != int(round(x[_STANCE])):
            q_minus, v_minus = pinned_state(x[_PREVIOUS], int(round(x[_STANCE])))
            _, v_s, _ = self._model.impact_map(q_minus, v_minus)
            q_s, _ = pinned_state(self._state_port.Eval(context), stance)
            x[_STANCE] = stance
            x[_T0] = context.get_time()
            x[_Q_PLUS], x[_V_PLUS] = q_s[:4], v_s[:4]
            x[_SL_R] = self.reset_step_length(self._model.theta(q_s), q_s[:4])
        return x

    # ---- references -----------------------------------------------------------
    def references(self, context) -> np.ndarray:
        x = self._current(context)
        stance = int(round(x[_STANCE]))
        y = self._state_port.Eval(context)
        q_s, v_s = pinned_state(y, stance)
        theta, theta_dot = self._model.theta_rate(q_s, v_s)
        sl = x[_SL_R]
        # Outside the gaits' range of Θ the surfaces are not extrapolated:
        # before Θ⁺ the references hold the posture at Θ⁺; past Θ⁻ they go
        # on along the tangent at Θ⁻ for `extend_rad`, then hold.
        lo, hi = self._jet.theta_range(sl)
        past = 0.0
        if theta > hi:
            theta, theta_dot = hi, 0.0
        elif theta < lo:
            past = max(theta - lo, -self._config.extend_rad)
            if past == -self._config.extend_rad:
                theta_dot = 0.0
            theta = lo
        sl_dot = (self._sl_port.Eval(context)[0] - sl) / self._config.tau_sl_s
        sl_ddot = -sl_dot / self._config.tau_sl_s
        q, dq, ddq, q_sl, q_slsl, q_thsl = self._jet(theta, sl)
        if past:  # along the tangent: no curvature
            q, ddq = q + dq * past, np.zeros(4)
        v_aux = dq * theta_dot + q_sl * sl_dot
        a_aux = (
            ddq * theta_dot**2
            + 2 * q_thsl * theta_dot * sl_dot
            + q_slsl * sl_dot**2
            + q_sl * sl_ddot
        )
        k = self._config.k_tau_per_s
        tau = context.get_time() - x[_T0]
        b, db, ddb = blend(k * tau)
        trend, trend_dot = x[_V_PLUS] * tau + x[_Q_PLUS], x[_V_PLUS]
        q_d = q + (trend - q) * b
        v_d = v_aux + (trend_dot - v_aux) * b + (trend - q) * db * k
        a_d = a_aux * (1 - b) + 2 * (trend_dot - v_aux) * db * k + (trend - q) * ddb * k * k
        if stance == 1:  # role order -> station order
            q_d, v_d, a_d = relabel(q_d), relabel(v_d), relabel(a_d)
        return np.concatenate([q_d, v_d, a_d])

    def _calc_references(self, context, output: BasicVector):
        output.SetFromVector(self.references(context))

    def _calc_sl(self, context, output: BasicVector):
        output.SetFromVector([context.get_discrete_state(self._x).value()[_SL_R]])

    def _update(self, context, discrete_state):
        x = self._current(context)
        if context.get_time() > x[_T0]:  # not the sample of an exchange
            target = self._sl_port.Eval(context)[0]
            decay = np.exp(-self._period / self._config.tau_sl_s)
            x[_SL_R] = target + (x[_SL_R] - target) * decay
        x[_PREVIOUS] = self._state_port.Eval(context)
        discrete_state.set_value(self._x, x)
        return EventStatus.Succeeded()
