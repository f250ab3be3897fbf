"""The paper's own numerical model: pinned dynamics with a rigid impact map.

`RigidWalker` integrates the swing phase (eq. 1) in continuous time, and a
witness function on the guard of eq. (10) (the swing foot reaching the
terrain ahead of the stance foot) triggers the impact map Δ (eqs. 7-8) as an
unrestricted update, the way Drake's compass-gait example does. It exports
the station's ports, so the same controller runs on it; it separates
controller effects from contact effects and gives the exact closed-loop
Poincaré map (`stability`), for which it records the state just before
each impact.

Its model is the compiled one of the control tick (`kernels`, `pinned`),
held to `dynamics.PinnedDynamics` by the tests: a derivative costs a few
µs instead of the plant queries' 50 µs.
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import (
    BasicVector,
    DiagramBuilder,
    LeafSystem,
    UnrestrictedUpdateEvent,
    WitnessFunctionDirection,
)

from saurian_drake.model import kernels
from saurian_drake.model.dynamics import pinned_state
from saurian_drake.model.pinned import (
    foot_jacobian,
    foot_position,
    impact_map,
    pinned_acceleration,
    pinned_velocity,
    role_values,
    stance_reaction,
    station_values,
)
from saurian_drake.model.robot import ModelParameters
from saurian_drake.systems.terrain import make_profile


@dataclasses.dataclass
class Rigid:
    """The station's rigid world (`station: !Rigid {}`): the pinned model with
    rigid impacts, with the masses of the scenario's `plant.model`, integrated
    with error control as its `simulator_config` says (`plant_config`,
    `plant.contact` and the drives do not apply)."""


# The swing foot must be this far ahead of the stance foot to land (m).
_MIN_STEP_M = 0.04
# Layout of the impact record: [impacts so far, stance before, q_s⁻ (5), v_s⁻ (5)].
IMPACT_RECORD_SIZE = 12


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
    stance foot x, stance foot z], and the impact record (`last_impact`).
    """

    def __init__(
        self, parameters: ModelParameters | None = None, terrain_height=None, robot=None
    ):
        super().__init__()
        self._height = terrain_height or (lambda x: 0.0)
        self._kernels = kernels.load_kernels(robot)
        self._p = kernels.parameter_vector(parameters)
        self._u = self.DeclareVectorInputPort("actuation", 4)
        self._f = self.DeclareVectorInputPort("hip_force", 2)
        self.DeclareContinuousState(5, 5, 0)
        self._foot = self.DeclareDiscreteState(3)
        self._record = self.DeclareDiscreteState(IMPACT_RECORD_SIZE)
        self.DeclareVectorOutputPort(
            "measured_state", 14, self._calc_state, {self.all_state_ticket()}
        )
        self.DeclareVectorOutputPort("contact_forces", 4, self._calc_forces)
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
        terms = self._terms(q_s, stance)
        foot = np.asarray(q_station[:2], float) + foot_position(terms, stance)
        context.SetContinuousState(np.concatenate([q_s, v_s]))
        context.SetDiscreteState(0, np.array([stance, *foot], float))
        context.SetDiscreteState(1, np.zeros(IMPACT_RECORD_SIZE))

    def last_impact(self, context):
        """(impacts so far, stance before the last, q_s⁻ (5), v_s⁻ (5) role order)."""
        r = context.get_discrete_state(self._record).value()
        return int(round(r[0])), int(round(r[1])), r[2:7].copy(), r[7:12].copy()

    def _split(self, context):
        x = context.get_continuous_state_vector().CopyToVector()
        foot = context.get_discrete_state(self._foot).value()
        return x[:5], x[5:], int(round(foot[0])), foot[1:]

    def _terms(self, q_s, stance):
        terms = np.empty(kernels.TERMS_SIZE)
        self._kernels.mass_terms(station_values(q_s, stance), self._p, terms)
        return terms

    def _model(self, context):
        """(q_s, v_s, stance, stance foot, terms, bias, station v) at the context."""
        q_s, v_s, stance, foot = self._split(context)
        q = station_values(q_s, stance)
        terms = np.empty(kernels.TERMS_SIZE)
        self._kernels.mass_terms(q, self._p, terms)
        v = pinned_velocity(terms, stance, station_values(v_s, stance))
        bias = np.empty(kernels.BIAS_SIZE)
        self._kernels.bias_terms(q, v, self._p, bias)
        return q_s, v_s, stance, foot, terms, bias, v

    def _inputs(self, context, stance):
        u = self._u.Eval(context)
        u = u[[1, 0, 3, 2]] if stance == 1 else u
        force = self._f.Eval(context) if self._f.HasValue(context) else np.zeros(2)
        return u, force

    def DoCalcTimeDerivatives(self, context, derivatives):
        _, v_s, stance, _, terms, bias, _ = self._model(context)
        u, force = self._inputs(context, stance)
        a_s = pinned_acceleration(terms, bias, stance, u, force)
        derivatives.get_mutable_vector().SetFromVector(np.concatenate([v_s, a_s]))

    def DoGetWitnessFunctions(self, context):
        return [self._guard]

    def _swing_height(self, context):
        q_s, _, stance, foot = self._split(context)
        terms = self._terms(q_s, stance)
        swing = foot + foot_position(terms, 1 - stance) - foot_position(terms, stance)
        behind = max(0.0, foot[0] + _MIN_STEP_M - swing[0])
        return swing[1] - self._height(swing[0]) + behind

    def _impact(self, context, event, state):
        q_s, v_s, stance, foot, terms, _, v = self._model(context)
        swing = foot + foot_position(terms, 1 - stance) - foot_position(terms, stance)
        _, v_plus, _ = impact_map(terms, stance, v)
        q_plus = role_values(station_values(q_s, stance), 1 - stance)
        state.get_mutable_continuous_state().SetFromVector(np.concatenate([q_plus, v_plus]))
        state.get_mutable_discrete_state().set_value(
            self._foot, np.array([1 - stance, swing[0], swing[1]])
        )
        count = context.get_discrete_state(self._record).value()[0]
        state.get_mutable_discrete_state().set_value(
            self._record, np.concatenate([[count + 1, stance], q_s, v_s])
        )

    def _calc_state(self, context, output: BasicVector):
        q_s, v_s, stance, foot = self._split(context)
        terms = self._terms(q_s, stance)
        q = station_values(q_s, stance)
        q[:2] = foot - foot_position(terms, stance)
        v = pinned_velocity(terms, stance, station_values(v_s, stance))
        output.SetFromVector(np.concatenate([q, v]))

    def _calc_forces(self, context, output: BasicVector):
        _, _, stance, _, terms, bias, _ = self._model(context)
        u, force = self._inputs(context, stance)
        a_s = pinned_acceleration(terms, bias, stance, u, force)
        forces = np.zeros(4)
        forces[2 * stance : 2 * stance + 2] = stance_reaction(terms, bias, stance, a_s, force)
        output.SetFromVector(forces)

    def _calc_generalized_forces(self, context, output: BasicVector):
        q_s, _, stance, _ = self._split(context)
        force = self.GetOutputPort("contact_forces").Eval(context)[2 * stance : 2 * stance + 2]
        output.SetFromVector(foot_jacobian(self._terms(q_s, stance), stance).T @ force)


def make_rigid_station(scenario):
    """The rigid-model station's builder, with the simulated station's port
    names exported, and its RigidWalker; `station.MakeSaurianStation` builds it."""
    builder = DiagramBuilder()
    walker = builder.AddNamedSystem(
        "rigid_walker",
        RigidWalker(
            scenario.plant.model, make_profile(scenario.terrain).height, robot=scenario.robot
        ),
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
    return builder, walker
