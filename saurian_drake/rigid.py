"""The paper's own numerical model: pinned dynamics with a rigid impact map.

`RigidWalker` integrates the swing phase (eq. 1, `dynamics.PinnedDynamics`)
in continuous time, and a witness function on the guard of eq. (10) (the
swing foot reaching the terrain ahead of the stance foot) triggers the impact
map Δ (eqs. 7-8) as an unrestricted update, the way Drake's compass-gait
example does. It exports the station's ports, so the same controller runs on
it; it separates controller effects from contact effects and gives the exact
closed-loop Poincaré map.
"""

import numpy as np
from pydrake.systems.framework import (
    BasicVector,
    DiagramBuilder,
    LeafSystem,
    UnrestrictedUpdateEvent,
    WitnessFunctionDirection,
)

from saurian_drake import kernels
from saurian_drake.dynamics import pinned_model, pinned_state, relabel
from saurian_drake.model import ModelParameters
from saurian_drake.pinned import foot_jacobian

# The swing foot must be this far ahead of the stance foot to land (m).
_MIN_STEP_M = 0.04


class RigidWalker(LeafSystem):
    """Pinned five-link walker with plastic impacts.

    .. pydrake_system::

        name: RigidWalker
        input_ports:
        - actuation (4: [h_l, h_r, k_l, k_r], N·m)
        - hip_force (2: [F_x, F_z] on the hip, N)
        output_ports:
        - measured_state (14: station order)
        - contact_forces (4: [F_x, F_z] left, right; the stance foot's
          reaction, the swing foot's zero, N)
        - nonfoot_contact (1: always 0; the pinned model has no other contact)
        - generalized_contact_forces (7: station order, N and N·m; the stance
          foot's reaction through its Jacobian)

    Continuous state: q_s, v_s (role order). Discrete state: [stance leg,
    stance foot x, stance foot z].
    """

    def __init__(self, parameters: ModelParameters | None = None, terrain_height=None):
        super().__init__()
        self._model = pinned_model(parameters)
        self._height = terrain_height or (lambda x: 0.0)
        self._u = self.DeclareVectorInputPort("actuation", 4)
        self._f = self.DeclareVectorInputPort("hip_force", 2)
        self.DeclareContinuousState(5, 5, 0)
        self._foot = self.DeclareDiscreteState(3)
        self.DeclareVectorOutputPort(
            "measured_state", 14, self._calc_state, {self.all_state_ticket()}
        )
        self._forces = self.DeclareVectorOutputPort("contact_forces", 4, self._calc_forces)
        self._state = self.GetOutputPort("measured_state")
        self._kernels = kernels.load_kernels()
        self._p = kernels.parameter_vector(parameters)
        self.DeclareVectorOutputPort("generalized_contact_forces", 7, self._calc_generalized_forces)
        self.DeclareVectorOutputPort(
            "nonfoot_contact",
            1,
            lambda context, out: out.SetFromVector([0.0]),
            {self.nothing_ticket()},
        )
        self._guard = self.MakeWitnessFunction(
            "swing foot reaches the terrain",
            WitnessFunctionDirection.kPositiveThenNonPositive,
            self._swing_height,
            UnrestrictedUpdateEvent(self._impact),
        )

    def set_station_state(self, context, q_station, v_station, stance: int) -> None:
        """Sets the walker from a station-order state pinned at `stance`."""
        q_s, v_s = pinned_state(np.concatenate([q_station, v_station]), stance)
        foot = np.asarray(q_station[:2]) - self._model.hip_position(q_s)
        context.SetContinuousState(np.concatenate([q_s, v_s]))
        context.SetDiscreteState(np.array([stance, *foot], float))

    def _split(self, context):
        x = context.get_continuous_state_vector().CopyToVector()
        foot = context.get_discrete_state(self._foot).value()
        return x[:5], x[5:], int(round(foot[0])), foot[1:]

    def _u_role(self, context, stance):
        u = self._u.Eval(context)
        return relabel(u) if stance == 1 else u

    def DoCalcTimeDerivatives(self, context, derivatives):
        q, v, stance, _ = self._split(context)
        d = self._model.swing_dynamics(q, v)
        force = d.B @ self._u_role(context, stance)
        if self._f.HasValue(context):
            force = force + self._hip_jacobian(q).T @ self._f.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(
            np.concatenate([v, np.linalg.solve(d.D, force - d.C_v - d.G)])
        )

    def _hip_jacobian(self, q) -> np.ndarray:
        return np.column_stack([self._model.hip_velocity(q, e) for e in np.eye(5)])

    def DoGetWitnessFunctions(self, context):
        return [self._guard]

    def _swing_height(self, context):
        q, _, _, foot = self._split(context)
        swing = foot + self._model.swing_foot_position(q)
        behind = max(0.0, foot[0] + _MIN_STEP_M - swing[0])
        return swing[1] - self._height(swing[0]) + behind

    def _impact(self, context, event, state):
        q, v, stance, foot = self._split(context)
        swing = foot + self._model.swing_foot_position(q)
        q_plus, v_plus, _ = self._model.impact_map(q, v)
        state.get_mutable_continuous_state().SetFromVector(np.concatenate([q_plus, v_plus]))
        state.get_mutable_discrete_state().set_value(
            self._foot, np.array([1 - stance, swing[0], swing[1]])
        )

    def _calc_state(self, context, output: BasicVector):
        q, v, stance, foot = self._split(context)
        q_station, v_station = self._model.full_state(q, v, stance=stance, stance_foot=foot)
        output.SetFromVector(np.concatenate([q_station, v_station]))

    def _calc_forces(self, context, output: BasicVector):
        q, v, stance, _ = self._split(context)
        forces = np.zeros(4)
        forces[2 * stance : 2 * stance + 2] = self._model.stance_foot_force(
            q, v, self._u_role(context, stance)
        )
        output.SetFromVector(forces)

    def _calc_generalized_forces(self, context, output: BasicVector):
        _, _, stance, _ = self._split(context)
        terms = np.empty(kernels.TERMS_SIZE)
        self._kernels.mass_terms(self._state.Eval(context)[:7], self._p, terms)
        force = self._forces.Eval(context)[2 * stance : 2 * stance + 2]
        output.SetFromVector(foot_jacobian(terms, stance).T @ force)


def make_rigid_station(scenario):
    """The rigid-model station, with the simulated station's port names."""
    from saurian_drake.terrain import make_profile

    builder = DiagramBuilder()
    walker = builder.AddNamedSystem(
        "rigid_walker",
        RigidWalker(scenario.plant.model, make_profile(scenario.terrain).height),
    )
    for name in ("actuation", "hip_force"):
        builder.ExportInput(walker.GetInputPort(name), name)
    for name in (
        "measured_state",
        "contact_forces",
        "nonfoot_contact",
        "generalized_contact_forces",
    ):
        builder.ExportOutput(walker.GetOutputPort(name), name)
    station = builder.Build()
    station.set_name("saurian_rigid_station")
    return station
