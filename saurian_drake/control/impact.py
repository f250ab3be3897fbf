"""Detection of the support-leg exchange (the guard of eq. 10).

The swing foot lands when, after a minimum time in swing and ahead of the
stance foot, its normal contact force crosses a threshold (contact onset,
when foot forces are measured) or, from kinematics alone, it is at the
terrain while moving down. The minimum swing time and
the forward-step condition make the detector robust to chatter right after an
exchange and to scuffing as the swing foot passes the stance foot.
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from saurian_drake.dynamics import pinned_model, pinned_state
from saurian_drake.model import ModelParameters


@dataclasses.dataclass
class ImpactDetectorConfig:
    """Thresholds of the support-leg exchange detector."""

    # Shortest swing phase that can end in an exchange (s).
    min_swing_time_s: float = 0.12
    # The swing foot must be at least this far ahead of the stance foot (m).
    min_step_length_m: float = 0.04
    # Normal force on the swing foot that counts as contact onset (N).
    contact_force_N: float = 5.0
    # Height above the terrain that counts as touching, by kinematics (m).
    height_tolerance_m: float = 0.001


# Layout of the discrete state.
_STANCE, _T_LAST, _COUNT = 0, 1, 2
_PREVIOUS = slice(3, 17)  # measured state one tick ago (z⁻ comes from it)
_LAST_STEP = slice(17, 22)
STEP_RECORD_FIELDS = ("time_s", "eta1_minus", "theta_minus", "step_length_m", "duration_s")


class ImpactDetector(LeafSystem):
    """Tells the other systems which leg is in support.

    .. pydrake_system::

        name: ImpactDetector
        input_ports:
        - measured_state (14: station order)
        - contact_forces (4: [F_x, F_z] left, right, N; optional, simulation)
        output_ports:
        - gait_phase (3: [stance 0 left / 1 right, t of the last exchange s,
          step count])
        - last_step (5: [t of the exchange s, η₁⁻ kg·m²/s, Θ⁻ rad, step
          length m, step duration s] of the latest exchange)


    `gait_phase` already reflects an exchange detected at the current
    sample, so every system updated at that tick sees the new stance leg.
    `terrain_height` maps x (m) to the ground height; without it, the ground
    is level with the stance foot. z⁻ = [η₁, Θ] (eq. 36, A.10-A.11) is taken
    from the sample just before the exchange, with the internal model.
    """

    def __init__(
        self,
        *,
        period_s: float = 1e-3,
        config: ImpactDetectorConfig | None = None,
        terrain_height=None,
        internal_model: ModelParameters | None = None,
        initial_stance: int = 0,
    ):
        super().__init__()
        self._config = config or ImpactDetectorConfig()
        self._height = terrain_height
        self._model = pinned_model(internal_model)
        self._state_port = self.DeclareVectorInputPort("measured_state", 14)
        self._force_port = self.DeclareVectorInputPort("contact_forces", 4)
        initial = np.zeros(22)
        initial[_STANCE] = initial_stance
        self._x = self.DeclareDiscreteState(initial)
        self._phase_out = self.DeclareVectorOutputPort("gait_phase", 3, self._calc_phase)
        self.DeclareVectorOutputPort("last_step", 5, self._calc_last_step, {self.xd_ticket()})

        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period_s, offset_sec=0.0, update=self._update
        )

    def _landed(self, context, x) -> tuple[bool, float]:
        """(exchange now?, step length) for the current sample."""
        c = self._config
        stance = int(round(x[_STANCE]))
        if context.get_time() - x[_T_LAST] < c.min_swing_time_s:
            return False, 0.0
        y = self._state_port.Eval(context)
        p, pd = self._model.feet(y[:7], y[7:])
        swing = 1 - stance
        step = p[swing, 0] - p[stance, 0]
        if step < c.min_step_length_m:
            return False, step
        if self._force_port.HasValue(context):  # contact onset
            return self._force_port.Eval(context)[2 * swing + 1] > c.contact_force_N, step
        # Kinematics only (no foot sensors): the guard of eq. (10).
        ground = self._height(p[swing, 0]) if self._height else p[stance, 1]
        touching = p[swing, 1] - ground <= c.height_tolerance_m and pd[swing, 1] < 0
        return touching, step

    def latched_step_count(self, context) -> int:
        """Exchanges latched by the last update (what the logs have seen)."""
        return int(round(context.get_discrete_state(self._x).value()[_COUNT]))

    def _calc_phase(self, context, output: BasicVector):
        x = context.get_discrete_state(self._x).value()
        landed, _ = self._landed(context, x)
        stance, t_last, count = x[_STANCE], x[_T_LAST], x[_COUNT]
        if landed:
            stance, t_last, count = 1 - stance, context.get_time(), count + 1
        output.SetFromVector([stance, t_last, count])

    def _calc_last_step(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._x).value()[_LAST_STEP])

    def zero_dynamics_state(self, y: np.ndarray, stance: int) -> np.ndarray:
        """z = [η₁, Θ] of a measured state with `stance` in support."""
        q_s, v_s = pinned_state(y, stance)
        return np.array([self._model.angular_momentum(q_s, v_s), self._model.theta(q_s)])

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._x).value().copy()
        # The (cached) output already decided this sample's exchange.
        if self._phase_out.Eval(context)[2] > x[_COUNT]:
            _, step = self._landed(context, x)
            t = context.get_time()
            z_minus = self.zero_dynamics_state(x[_PREVIOUS], int(round(x[_STANCE])))
            x[_LAST_STEP] = [t, z_minus[0], z_minus[1], step, t - x[_T_LAST]]
            x[_STANCE] = 1 - x[_STANCE]
            x[_T_LAST] = t
            x[_COUNT] += 1
        x[_PREVIOUS] = self._state_port.Eval(context)
        discrete_state.set_value(self._x, x)
        return EventStatus.Succeeded()
