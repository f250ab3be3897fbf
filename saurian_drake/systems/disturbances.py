"""External disturbances of a walk (Sec. 6.3): a persistent hip force and
impulses timed by the gait (e.g. joint torques in mid-swing after ten steps).
"""

import dataclasses
import typing

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from saurian_drake.systems.fields import listed, non_negative, positive


@dataclasses.dataclass
class Impulse:
    """A rectangular pulse, started a fixed time into a given step."""

    # Start in the step that begins with this support-leg exchange (1 = the
    # first exchange).
    after_step: int = positive(10)
    # Delay after that exchange (s); half a step is mid-swing.
    delay_s: float = non_negative(0.2)
    # Length of the pulse (s).
    duration_s: float = positive(0.02)
    # Extra joint torques [h_l, h_r, k_l, k_r] (N·m) during the pulse.
    joint_torques_Nm: typing.List[float] = listed(lambda: [0.0, 0.0, 0.0, 0.0], lengths=(4,))
    # Extra hip force [F_x, F_z] (N) during the pulse.
    hip_force_N: typing.List[float] = listed(lambda: [0.0, 0.0], lengths=(2,))


@dataclasses.dataclass
class Disturbances:
    """External disturbances during a walk."""

    # A persistent force on the hip [F_x, F_z] (N), Sec. 6.3.
    hip_force_N: typing.List[float] = listed(lambda: [0.0, 0.0], lengths=(2,))
    impulses: typing.List[Impulse] = dataclasses.field(default_factory=list)


class DisturbanceSource(LeafSystem):
    """The disturbances of a scenario, as signals.

    .. pydrake_system::

        name: DisturbanceSource
        input_ports:
        - gait_phase (3: from the ImpactDetector, sampled each period)
        - push (2: an extra hip force [F_x, F_z], N; optional, live controls)
        output_ports:
        - hip_force (2: [F_x, F_z] on the hip, N)
        - joint_torques (4: added to the motor torques [h_l, h_r, k_l, k_r], N·m)
    """

    def __init__(self, disturbances: Disturbances, period_s: float = 1e-3):
        super().__init__()
        self._constant = np.asarray(disturbances.hip_force_N, float)
        self._impulses = list(disturbances.impulses)
        self._phase = self.DeclareVectorInputPort("gait_phase", 3)
        self._push = self.DeclareVectorInputPort("push", 2)
        # The gait phase, sampled each period (no feedthrough from it).
        self._sampled = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._sample)
        self.DeclareVectorOutputPort(
            "hip_force",
            2,
            self._calc_force,
            {self.time_ticket(), self.xd_ticket(), self._push.ticket()},
        )
        self.DeclareVectorOutputPort(
            "joint_torques", 4, self._calc_torques, {self.time_ticket(), self.xd_ticket()}
        )

    def _sample(self, context, discrete_state):
        discrete_state.set_value(self._sampled, self._phase.Eval(context))

    def _active(self, context):
        if not self._impulses:
            return []
        _, t_exchange, count = context.get_discrete_state(self._sampled).value()
        t = context.get_time() - t_exchange
        return [
            p
            for p in self._impulses
            if int(round(count)) == p.after_step and p.delay_s <= t < p.delay_s + p.duration_s
        ]

    def _calc_force(self, context, output: BasicVector):
        force = self._constant.copy()
        for pulse in self._active(context):
            force += pulse.hip_force_N
        if self._push.HasValue(context):
            force += self._push.Eval(context)
        output.SetFromVector(force)

    def _calc_torques(self, context, output: BasicVector):
        torques = np.zeros(4)
        for pulse in self._active(context):
            torques += pulse.joint_torques_Nm
        output.SetFromVector(torques)
