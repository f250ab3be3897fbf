"""The compiled kernels and the compiled pinned model, held to the plant.

The reference is the plant itself: MultibodyPlant queries for the floating
quantities, `dynamics.PinnedDynamics` for the pinned ones.
"""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator

from saurian_drake.experiments.walk import DEFAULT_SCENARIO, build_walking_diagram
from saurian_drake.model import kernels, pinned
from saurian_drake.model.dynamics import PinnedDynamics, pinned_state
from saurian_drake.model.robot import CoordinateMap, LinkScale, ModelParameters, load_robot
from saurian_drake.systems.scenario import load_scenario
from saurian_drake.systems.station import set_station_state

VARIANTS = [
    ModelParameters(),
    ModelParameters(torso=LinkScale(1.2, 0.8), thigh=LinkScale(0.9, 1.3), shin=LinkScale(1.1, 0.7)),
    ModelParameters(torso=LinkScale(0.8, 1.0), thigh=LinkScale(1.2, 1.0), shin=LinkScale(1.2, 1.2)),
]


def _random_states(seed, n=25):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.concatenate([rng.normal(size=2), rng.uniform(-1.2, 1.2, 5)])
        yield np.concatenate([q, 2 * rng.normal(size=7)])


def _plant_terms(urdf, y):
    """The kernels' quantities from plant queries, in the kernels' layout."""
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.Finalize()
    context = plant.CreateDefaultContext()
    order = CoordinateMap(plant)
    plant.SetPositions(context, order.plant_q(y[:7]))
    plant.SetVelocities(context, order.plant_v(y[7:]))
    v = order.v_index
    world = plant.world_frame()
    kV = JacobianWrtVariable.kV
    hip = y[:2]
    terms = [plant.CalcMassMatrix(context)[np.ix_(v, v)].ravel()]
    terms.append(plant.CalcGravityGeneralizedForces(context)[v])
    feet = [plant.GetFrameByName(n) for n in load_robot().foot_bodies]
    for f in feet:
        p = plant.CalcPointsPositions(context, f, np.zeros(3), world)[[0, 2], 0]
        terms.append(p - hip)
    for f in feet:
        J = plant.CalcJacobianTranslationalVelocity(context, kV, f, np.zeros(3), world, world)
        terms.append(J[[0, 2]][:, v].ravel())
    for f in feet:
        R = plant.CalcRelativeRotationMatrix(context, world, f).matrix()
        terms.append(R[[0, 2], 2])
    for f in feet:
        terms.append(plant.CalcJacobianAngularVelocity(context, kV, f, world, world)[1][v])
    bias = [plant.CalcBiasTerm(context)[v]]
    for f in feet:
        a = plant.CalcBiasTranslationalAcceleration(context, kV, f, np.zeros(3), world, world)
        bias.append(a[[0, 2], 0])
    return np.concatenate(terms), np.concatenate(bias)


def _kernel_terms(module, y, parameters=None):
    p = kernels.parameter_vector(parameters)
    terms, bias = np.empty(kernels.TERMS_SIZE), np.empty(kernels.BIAS_SIZE)
    module.mass_terms(y[:7], p, terms)
    module.bias_terms(y[:7], y[7:], p, bias)
    return terms, bias


@pytest.mark.parametrize("variant", range(len(VARIANTS)))
def test_kernels_are_the_plants_quantities(variant):
    parameters = VARIANTS[variant]
    module = kernels.load_kernels()
    for y in _random_states(variant, n=10):
        expected_terms, expected_bias = _plant_terms(load_robot().urdf_text(parameters), y)
        terms, bias = _kernel_terms(module, y, parameters)
        np.testing.assert_allclose(terms, expected_terms, rtol=0, atol=1e-9)
        np.testing.assert_allclose(bias, expected_bias, rtol=0, atol=1e-9)


@pytest.mark.parametrize("variant", range(len(VARIANTS)))
def test_compiled_pinned_model_is_the_reference(variant):
    parameters = VARIANTS[variant]
    reference = PinnedDynamics(parameters)
    module = kernels.load_kernels()
    for y in _random_states(10 + variant):
        terms, _ = _kernel_terms(module, y, parameters)
        for stance in (0, 1):
            q_s, v_s = pinned_state(y, stance)
            d = reference.swing_dynamics(q_s, v_s)
            D, G = pinned.pinned_mass_gravity(terms, stance)
            np.testing.assert_allclose(D, d.D, atol=1e-9)
            np.testing.assert_allclose(G, d.G, atol=1e-9)
            np.testing.assert_allclose(
                pinned.theta_rate(terms, stance, y[7:]), reference.theta_rate(q_s, v_s), atol=1e-9
            )
            assert pinned.angular_momentum(terms, stance, y[7:]) == pytest.approx(
                reference.angular_momentum(q_s, v_s), abs=1e-9
            )
            _, v_plus, impulse = pinned.impact_map(terms, stance, y[7:])
            _, v_plus_ref, impulse_ref = reference.impact_map(q_s, v_s)
            np.testing.assert_allclose(v_plus, v_plus_ref, atol=1e-9)
            np.testing.assert_allclose(impulse, impulse_ref, atol=1e-9)
        p, pd = pinned.feet(terms, y)
        p_ref, pd_ref = reference.feet(y[:7], y[7:])
        np.testing.assert_allclose(p, p_ref, atol=1e-9)
        np.testing.assert_allclose(pd, pd_ref, atol=1e-9)


@pytest.mark.parametrize("variant", range(len(VARIANTS)))
def test_compiled_pinned_dynamics_is_the_reference(variant):
    """C_v, q̈_s under torques and a hip force, and the stance foot's reaction."""
    parameters = VARIANTS[variant]
    reference = PinnedDynamics(parameters)
    module = kernels.load_kernels()
    p = kernels.parameter_vector(parameters)
    rng = np.random.default_rng(20 + variant)
    for y in _random_states(20 + variant, n=10):
        terms, _ = _kernel_terms(module, y, parameters)
        for stance in (0, 1):
            q_s, v_s = pinned_state(y, stance)
            v = pinned.pinned_velocity(terms, stance, y[7:])
            bias = np.empty(kernels.BIAS_SIZE)
            module.bias_terms(y[:7], v, p, bias)
            d = reference.swing_dynamics(q_s, v_s)
            np.testing.assert_allclose(pinned.pinned_bias(terms, bias, stance), d.C_v, atol=1e-9)
            u, force = rng.normal(size=4), rng.normal(size=2)
            hip = np.column_stack([reference.hip_velocity(q_s, e) for e in np.eye(5)])
            expected = np.linalg.solve(d.D, d.B @ u + hip.T @ force - d.C_v - d.G)
            a_s = pinned.pinned_acceleration(terms, bias, stance, u, np.zeros(2) + force)
            np.testing.assert_allclose(a_s, expected, atol=1e-8)
            a_s = pinned.pinned_acceleration(terms, bias, stance, u, np.zeros(2))
            np.testing.assert_allclose(
                pinned.stance_reaction(terms, bias, stance, a_s, np.zeros(2)),
                reference.stance_foot_force(q_s, v_s, u),
                atol=1e-8,
            )


@pytest.mark.parametrize("stance", [0, 1])
def test_theta_acceleration_is_the_rate_of_theta_rate(stance):
    """Θ̈ = g·q̈_s + r against a central difference of Θ̇ along the motion, and
    with q̈_T eliminated by the unactuated row of eq. (1)."""
    reference = PinnedDynamics()
    module = kernels.load_kernels()
    p = kernels.parameter_vector()
    rng = np.random.default_rng(stance)
    h = 1e-5
    for y in _random_states(30 + stance, n=10):
        terms, _ = _kernel_terms(module, y)
        v = pinned.pinned_velocity(terms, stance, y[7:])
        bias = np.empty(kernels.BIAS_SIZE)
        module.bias_terms(y[:7], v, p, bias)
        q_s, v_s = pinned_state(y, stance)
        u = rng.normal(size=4)
        a_s = reference.swing_dynamics(q_s, v_s).acceleration(u)
        rates = [
            reference.theta_rate(q_s + s * h * v_s + 0.5 * h * h * a_s, v_s + s * h * a_s)[1]
            for s in (1, -1)
        ]
        expected = (rates[0] - rates[1]) / (2 * h)
        g, r = pinned.theta_acceleration(terms, bias, stance, v)
        assert g @ a_s + r == pytest.approx(expected, rel=1e-6, abs=1e-6)
        D, G = pinned.pinned_mass_gravity(terms, stance)
        w, r0 = pinned.theta_joint_acceleration(terms, bias, stance, v, D, G)
        assert w @ a_s[:4] + r0 == pytest.approx(expected, rel=1e-6, abs=1e-6)


def test_a_changed_urdf_gets_its_own_kernels():
    """Generated code is keyed by the URDF: a change can never load stale code."""
    nominal = load_robot().urdf_text()
    longer = nominal.replace('xyz="0 0 -0.185"', 'xyz="0 0 -0.21"')  # longer shins
    assert longer != nominal
    assert kernels.kernel_key(urdf=longer) != kernels.kernel_key(urdf=nominal)
    module = kernels.load_kernels(urdf=longer)
    for y in _random_states(99, n=5):
        terms, bias = _kernel_terms(module, y)
        expected_terms, expected_bias = _plant_terms(longer, y)
        np.testing.assert_allclose(terms, expected_terms, atol=1e-9)
        np.testing.assert_allclose(bias, expected_bias, atol=1e-9)
        # ... and they are not the nominal robot's.
        assert np.abs(terms - _kernel_terms(kernels.load_kernels(), y)[0]).max() > 1e-3


def test_solve_matches_numpy():
    rng = np.random.default_rng(3)
    for n in (2, 4, 9):
        A = rng.normal(size=(n, n)) + n * np.eye(n)
        b = rng.normal(size=n)
        np.testing.assert_allclose(pinned.solve(A, b), np.linalg.solve(A, b), rtol=1e-12)


def test_feet_force_split_is_the_contact_results():
    """On the contact plant the tick's split of the generalized contact forces
    is what Drake's contact results say each foot carries, in single support
    and through touchdowns."""
    walking = build_walking_diagram(load_scenario(DEFAULT_SCENARIO))
    simulator = Simulator(walking.diagram)
    context = simulator.get_mutable_context()
    station_context = walking.station.GetMyMutableContextFromRoot(context)
    set_station_state(walking.station, station_context, walking.initial_q, walking.initial_v)
    forces = walking.controller.GetOutputPort("foot_forces")
    controller_context = walking.controller.GetMyContextFromRoot(context)
    simulator.Initialize()
    worst, loaded = 0.0, np.zeros(2)
    for t in np.arange(0.001, 1.2, 0.001):
        simulator.AdvanceTo(t)
        expected = walking.station.GetOutputPort("contact_forces").Eval(station_context)
        worst = max(worst, np.abs(forces.Eval(controller_context) - expected).max())
        loaded = np.maximum(loaded, expected[[1, 3]])
    assert loaded.min() > 100.0  # both feet took touchdowns in the window
    assert worst < 1e-6, worst


def test_rigid_walker_is_the_pinned_model():
    """The rigid station's derivatives and reaction are PinnedDynamics', on
    either stance leg, with the torques in station order and a hip force."""
    from saurian_drake.model.dynamics import relabel
    from saurian_drake.systems.rigid import RigidWalker

    reference = PinnedDynamics()
    dut = RigidWalker()
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(7)
    for stance in (0, 1):
        for _ in range(5):
            q_s, v_s = rng.uniform(-1, 1, 5), 2 * rng.normal(size=5)
            u, force = rng.normal(size=4), rng.normal(size=2)
            context.SetContinuousState(np.r_[q_s, v_s])
            context.SetDiscreteState(0, np.array([stance, 0.3, 0.0]))
            dut.GetInputPort("actuation").FixValue(context, relabel(u) if stance else u)
            dut.GetInputPort("hip_force").FixValue(context, force)
            d = reference.swing_dynamics(q_s, v_s)
            hip = np.column_stack([reference.hip_velocity(q_s, e) for e in np.eye(5)])
            expected = np.linalg.solve(d.D, d.B @ u + hip.T @ force - d.C_v - d.G)
            derivatives = dut.EvalTimeDerivatives(context).CopyToVector()
            np.testing.assert_allclose(derivatives, np.r_[v_s, expected], atol=1e-9)
            dut.GetInputPort("hip_force").FixValue(context, np.zeros(2))
            forces = dut.GetOutputPort("contact_forces").Eval(context)
            np.testing.assert_allclose(
                forces[2 * stance : 2 * stance + 2],
                reference.stance_foot_force(q_s, v_s, u),
                atol=1e-9,
            )
            assert not forces[2 - 2 * stance : 4 - 2 * stance].any()
