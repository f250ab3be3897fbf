"""The multivariable robust GPI controller of Sec. 3 (eqs. 16-33).

Partial feedback linearization from an internal model (eqs. 18-20) turns the
actuated joints into four chains q̈_b = u_GPI + γ (eq. 21), each closed by a
GPI compensator (eq. 29): an integral reconstructor of the error rate (eq. 25)
and m + 1 iterated integrals of the tracking error (eq. 28), m = 3. No state
observer and no measured velocity: only joint positions and the torso pitch.

Saturation. Torques are clamped at ±torque limit. The reconstructor then
integrates the *realised* input e_u (recomputed from the clamped torques
through the internal model), so that it stays an estimate of ė; the iterated
error integrals are frozen while any joint saturates (conditional integration),
so they do not wind up.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from saurian_drake.dynamics import pinned_model, relabel
from saurian_drake.model import TORQUE_LIMIT_NM, ModelParameters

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


class GpiLaw:
    """The per-joint GPI compensator on chains ë = e_u + γ, vectorised.

    State per joint (columns): [ê̇, ∫e, ∫∫e, ∫∫∫e, ∫∫∫∫e]. `command(e)` is
    e_u = -k5 ê̇ - k4 e - k3 ∫e - k2 ∫∫e - k1 ∫∫∫e - k0 ∫∫∫∫e (eqs. 27-28).
    """

    def __init__(self, roots=DEFAULT_ROOTS, period_s: float = 1e-3):
        self.gains = gpi_gains(roots)
        self.period_s = period_s

    def command(self, state: np.ndarray, e: np.ndarray) -> np.ndarray:
        k = self.gains
        return -(k[0] * state[0] + k[1] * e + k[2:] @ state[1:])

    def advance(self, state, e, e_u_realised, integrate_errors=True) -> np.ndarray:
        """The state one period later (forward Euler, as on a microcontroller)."""
        h = self.period_s
        new = state.copy()
        new[0] = state[0] + h * e_u_realised
        if integrate_errors:
            new[1] = state[1] + h * e
            new[2:] = state[2:] + h * state[1:-1]
        return new


class GpiController(LeafSystem):
    """GPI tracking controller with partial feedback linearization.

    .. pydrake_system::

        name: GpiController
        input_ports:
        - measured_state (14: station order; only the positions are used)
        - references (12: q_d, q̇_d, q̈_d of [h_l, h_r, k_l, k_r]; rad,
          rad/s, rad/s²; q̇_d is not used)
        - gait_phase (3: [stance leg 0 left / 1 right, t of the last
          exchange s, step count])
        output_ports:
        - actuation (4: [h_l, h_r, k_l, k_r], N·m, held between ticks)
        - tracked_position (4: the q_d of the last tick, rad; for logs)

    Internal model: its own PinnedDynamics of `internal_model` parameters,
    which may differ from the simulated plant's. At each support-leg
    exchange the integrators are reset to zero, which is consistent because
    the trajectory generator starts each step with zero tracking error.
    """

    def __init__(
        self,
        *,
        roots=DEFAULT_ROOTS,
        period_s: float = 1e-3,
        internal_model: ModelParameters | None = None,
        torque_limit_Nm: float = TORQUE_LIMIT_NM,
    ):
        super().__init__()
        self._law = GpiLaw(roots, period_s)
        self._model = pinned_model(internal_model)
        self._limit = torque_limit_Nm
        self._state_port = self.DeclareVectorInputPort("measured_state", 14)
        self._references_port = self.DeclareVectorInputPort("references", 12)
        self._phase_port = self.DeclareVectorInputPort("gait_phase", 3)
        # Discrete state: [20 integrators (5 x 4, row-major), stance, u (4),
        # q_d (4)], u and q_d in station order.
        self._x = self.DeclareDiscreteState(29)
        self.DeclareVectorOutputPort("actuation", 4, self._calc_actuation, {self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "tracked_position",
            4,
            lambda context, out: out.SetFromVector(
                context.get_discrete_state(self._x).value()[25:]
            ),
            {self.xd_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period_s, offset_sec=0.0, update=self._update
        )

    def _calc_actuation(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._x).value()[21:25])

    def feedback_linearization(self, q_s: np.ndarray):
        """(κ₁, w) with u = κ₁ v + w for q̈_b = v (eqs. 16, 18-20, B₁ = I)."""
        d = self._model.swing_dynamics(q_s, np.zeros(5))
        D, G = d.D, d.G
        coupling = D[:4, 4] / D[4, 4]
        kappa_1 = D[:4, :4] - np.outer(coupling, D[4, :4])
        return kappa_1, G[:4] - coupling * G[4]

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._x).value()
        integrators = x[:20].reshape(5, 4)
        stance = int(round(self._phase_port.Eval(context)[0]))
        if stance != int(round(x[20])):
            integrators = np.zeros((5, 4))
        y = self._state_port.Eval(context)
        joints = y[3:7]
        references = self._references_port.Eval(context)
        q_d_station, q_d, a_d = references[:4], references[:4], references[8:]
        if stance == 1:  # station order -> role order (eq. 2)
            joints, q_d, a_d = relabel(joints), relabel(q_d), relabel(a_d)
        q_s = np.concatenate([joints, [y[2]]])
        e = joints - q_d
        e_u = self._law.command(integrators, e)
        kappa_1, w = self.feedback_linearization(q_s)
        u = kappa_1 @ (a_d + e_u) + w
        if not np.all(np.isfinite(u)):
            u = np.zeros(4)
        u_sat = np.clip(u, -self._limit, self._limit)
        saturated = bool(np.any(u_sat != u))
        e_u_realised = np.linalg.solve(kappa_1, u_sat - w) - a_d if saturated else e_u
        integrators = self._law.advance(integrators, e, e_u_realised, not saturated)
        u_out = relabel(u_sat) if stance == 1 else u_sat
        discrete_state.set_value(
            self._x, np.concatenate([integrators.ravel(), [stance], u_out, q_d_station])
        )
        return EventStatus.Succeeded()
