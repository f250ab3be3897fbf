"""Physics checks of the pinned dynamics derived from the MultibodyPlant."""

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.integrate import solve_ivp

from saurian_drake.model.dynamics import PinnedDynamics, pinned_model, relabel
from saurian_drake.model.resources import shipped_robots
from saurian_drake.model.robot import CoordinateMap, LinkScale, ModelParameters

RNG = np.random.default_rng(7)
# A few generic swing-phase states (q_s, v_s), away from singular postures.
STATES = [
    (np.array([-0.3, 0.35, 0.15, 0.6, 0.05]), np.array([0.8, -1.5, 0.3, 2.0, -0.4])),
    (np.array([0.2, -0.25, 0.3, 0.2, -0.1]), np.array([-0.5, 1.0, -0.7, 0.4, 0.3])),
] + [
    (RNG.uniform([-0.6, -0.6, 0.0, 0.0, -0.3], [0.6, 0.6, 1.0, 1.0, 0.3]), RNG.uniform(-2, 2, 5))
    for _ in range(3)
]


@pytest.fixture(scope="module")
def dut(request):
    """The default robot's pinned model, or (with EVERY_ROBOT) each shipped robot's."""
    return pinned_model(robot=getattr(request, "param", None))


# The physics checks hold for every robot: each runs on every shipped robot's folder.
EVERY_ROBOT = pytest.mark.parametrize("dut", shipped_robots(), indirect=True)


def test_table1_figures_read_back_from_the_plant(dut):
    plant, context = dut.plant, dut.context
    assert dut.total_mass == pytest.approx(5.3, abs=1e-12)
    table = {
        "torso": (2.5, 0.014, +0.062),
        "thigh": (1.0, 0.010, -0.086),
        "shin": (0.4, 0.002, -0.055),
    }
    for side in ("left", "right"):
        for link, (mass, inertia, com_z) in table.items():
            body = plant.GetBodyByName(link if link == "torso" else f"{side}_{link}")
            M = body.CalcSpatialInertiaInBodyFrame(context)
            assert M.get_mass() == pytest.approx(mass)
            np.testing.assert_allclose(M.get_com(), [0, 0, com_z], atol=1e-12)
            I_com = M.Shift(M.get_com()).CalcRotationalInertia()
            assert I_com.get_moments()[1] == pytest.approx(inertia)
        # Link lengths: knee below the hip, foot below the knee.
        knee = plant.GetJointByName(f"{side}_knee").frame_on_parent()
        assert knee.GetFixedPoseInBodyFrame().translation()[2] == pytest.approx(-0.185)
        ankle = plant.GetJointByName(f"{side}_ankle").frame_on_parent()
        assert ankle.GetFixedPoseInBodyFrame().translation()[2] == pytest.approx(-0.185)
        limit = plant.GetJointActuatorByName(f"{side}_hip_motor").effort_limit()
        assert limit == pytest.approx(5.0)


def test_torso_length_from_its_geometry(dut):
    from pydrake.geometry import SceneGraph
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from saurian_drake.model.robot import load_robot

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    load_robot().add_to(plant)
    plant.Finalize()
    (geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("torso"))
    box = scene_graph.model_inspector().GetShape(geometry)
    assert box.height() == pytest.approx(0.291)
    assert isinstance(scene_graph, SceneGraph)


def test_mass_scaling_changes_the_model():
    variant = PinnedDynamics(ModelParameters(torso=LinkScale(1.2, 1.2), thigh=LinkScale(0.8, 0.8)))
    assert variant.total_mass == pytest.approx(2.5 * 1.2 + 2 * 0.8 + 0.8)
    q, v = STATES[0]
    assert not np.allclose(variant.swing_dynamics(q, v).D, pinned_model().swing_dynamics(q, v).D)


@EVERY_ROBOT
@pytest.mark.parametrize("q, v", STATES)
def test_mass_matrix_symmetric_positive_definite(dut, q, v):
    d = dut.swing_dynamics(q, v)
    np.testing.assert_allclose(d.D, d.D.T, atol=1e-12)
    assert np.linalg.eigvalsh(d.D).min() > 1e-4
    np.testing.assert_allclose(d.B, np.vstack([np.eye(4), np.zeros((1, 4))]), atol=1e-12)


@EVERY_ROBOT
@pytest.mark.parametrize("q, v", STATES)
def test_gravity_is_the_gradient_of_the_potential(dut, q, v):
    h = 1e-6
    grad = np.array(
        [
            (dut.potential_energy(q + h * e) - dut.potential_energy(q - h * e)) / (2 * h)
            for e in np.eye(5)
        ]
    )
    np.testing.assert_allclose(dut.swing_dynamics(q, v).G, grad, atol=1e-7)


@EVERY_ROBOT
@pytest.mark.parametrize("q, v", STATES)
def test_coriolis_consistent_with_mass_matrix_derivative(dut, q, v):
    # Lagrange: C(q, v) v = Ḋ v - ½ ∂(vᵀ D v)/∂q.
    h = 1e-6
    D = lambda x: dut.swing_dynamics(x, v).D  # noqa: E731
    dD = [(D(q + h * e) - D(q - h * e)) / (2 * h) for e in np.eye(5)]
    D_dot = sum(vi * dDi for vi, dDi in zip(v, dD))
    expected = D_dot @ v - 0.5 * np.array([v @ dDi @ v for dDi in dD])
    np.testing.assert_allclose(dut.swing_dynamics(q, v).C_v, expected, atol=1e-6)


@EVERY_ROBOT
def test_energy_conserved_in_unforced_swing(dut):
    q0, v0 = STATES[0]

    def f(t, x):
        return np.concatenate([x[5:], dut.swing_dynamics(x[:5], x[5:]).acceleration(np.zeros(4))])

    sol = solve_ivp(
        f,
        (0, 1.0),
        np.concatenate([q0, v0]),
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
        dense_output=False,
        t_eval=np.linspace(0, 1, 21),
    )
    energy = [dut.kinetic_energy(x[:5], x[5:]) + dut.potential_energy(x[:5]) for x in sol.y.T]
    drift = np.max(np.abs(np.array(energy) - energy[0])) / abs(energy[0])
    assert drift < 1e-6
    # It really moved: the check is not trivially satisfied.
    assert np.linalg.norm(sol.y[:5, -1] - q0) > 0.5


@EVERY_ROBOT
@pytest.mark.parametrize("q, v", STATES)
def test_stance_force_obeys_newton_for_the_centre_of_mass(dut, q, v):
    # F_ground + m g = m a_com, with a_com from the plant's own kinematics.
    u = RNG.uniform(-5, 5, 4)
    d = dut.swing_dynamics(q, v)
    a = d.acceleration(u)
    h = 1e-5

    def com(x):
        qf, _ = dut.full_state(x, np.zeros(5))
        dut.plant.SetPositions(dut.context, dut.map.plant_q(qf))
        return dut.plant.CalcCenterOfMassPositionInWorld(dut.context)[[0, 2]]

    # Second derivative along q(t) = q + v t + a t²/2 at t = 0.
    path = lambda t: q + v * t + 0.5 * a * t * t  # noqa: E731
    a_com = (com(path(h)) - 2 * com(path(0)) + com(path(-h))) / h**2
    force = dut.stance_foot_force(q, v, u)
    np.testing.assert_allclose(
        force + dut.total_mass * np.array([0, -9.81]), dut.total_mass * a_com, atol=2e-3
    )


def _downward_swing_state(dut):
    """A pre-impact-like state: swing foot on the ground ahead, moving down."""
    q = np.array([0.25, -0.25, 0.05, 0.05, 0.0])
    # Lower the swing foot to the ground by adjusting the swing knee.
    from scipy.optimize import brentq

    q[3] = brentq(lambda k: dut.swing_foot_position(np.r_[q[:3], k, q[4]])[1], 0.0, 1.0)
    v = np.array([-1.0, 1.2, 0.0, -0.5, -0.3])
    if dut.swing_foot_velocity(q, v)[1] > 0:
        v = -v
    assert dut.swing_foot_velocity(q, v)[1] < -0.05
    return q, v


def _set_pinned_state(dut, q, v, foot: str) -> np.ndarray:
    """Sets dut's plant to the pinned state (left foot in support); returns
    the world position of `foot`."""
    plant, context = dut.plant, dut.context
    qf, vf = dut.full_state(q, v)
    plant.SetPositions(context, dut.map.plant_q(qf))
    plant.SetVelocities(context, dut.map.plant_v(vf))
    return plant.CalcPointsPositions(
        context, plant.GetFrameByName(foot), np.zeros(3), plant.world_frame()
    )[:, 0]


@EVERY_ROBOT
def test_impact_conserves_momentum_about_the_new_contact(dut):
    q, v = _downward_swing_state(dut)
    plant, context = dut.plant, dut.context
    qf, _ = dut.full_state(q, v)
    p_contact = _set_pinned_state(dut, q, v, dut.robot.foot_bodies[1])
    h_minus = plant.CalcSpatialMomentumInWorldAboutPoint(context, p_contact)
    L_minus, P_minus = h_minus.rotational(), h_minus.translational()
    ke_minus = plant.CalcKineticEnergy(context)

    q_plus, v_plus, impulse = dut.impact_map(q, v)
    np.testing.assert_allclose(q_plus, relabel(q))
    # Rebuild the full post-impact state about the new stance (right) foot.
    qf2, vf2 = dut.full_state(q_plus, v_plus, stance=1, stance_foot=p_contact[[0, 2]])
    np.testing.assert_allclose(qf2[:3], qf[:3], atol=1e-12)  # same pose
    plant.SetPositions(context, dut.map.plant_q(qf2))
    plant.SetVelocities(context, dut.map.plant_v(vf2))
    h_plus = plant.CalcSpatialMomentumInWorldAboutPoint(context, p_contact)
    np.testing.assert_allclose(h_plus.rotational(), L_minus, atol=1e-10)
    # The impulse is the change of linear momentum (the only external one).
    np.testing.assert_allclose(
        h_plus.translational()[[0, 2]] - P_minus[[0, 2]], impulse, atol=1e-10
    )
    assert np.linalg.norm(impulse) > 0.05
    # New stance foot at rest; kinetic energy lost, not gained.
    J = plant.CalcJacobianTranslationalVelocity(
        context,
        JacobianWrtVariable.kV,
        plant.GetFrameByName(dut.robot.foot_bodies[1]),
        np.zeros(3),
        plant.world_frame(),
        plant.world_frame(),
    )
    np.testing.assert_allclose(J @ plant.GetVelocities(context), 0, atol=1e-12)
    assert plant.CalcKineticEnergy(context) < ke_minus


@EVERY_ROBOT
def test_eta1_is_the_angular_momentum_about_the_stance_foot(dut):
    """η₁ of z = [η₁, Θ] (eq. 36) is the robot's angular momentum about the
    stance foot, as the plant computes it from every body's momentum."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = rng.normal(size=5) * 0.3, rng.normal(size=5)
        foot = _set_pinned_state(dut, q, v, dut.robot.foot_bodies[0])
        L = dut.plant.CalcSpatialMomentumInWorldAboutPoint(dut.context, foot).rotational()
        assert dut.angular_momentum(q, v) == pytest.approx(L[1], abs=1e-12)


def test_theta_and_swing_foot_agree_with_a_separate_plant(dut):
    from pydrake.multibody.plant import MultibodyPlant

    from saurian_drake.model.robot import load_robot

    other = MultibodyPlant(0.001)
    load_robot().add_to(other)
    other.Finalize()
    ctx = other.CreateDefaultContext()
    cmap = CoordinateMap(other)
    for q, v in STATES:
        for stance, foot in ((0, (0.3, -0.02)), (1, (-1.0, 0.1))):
            qf, _ = dut.full_state(q, v, stance=stance, stance_foot=foot)
            other.SetPositions(ctx, cmap.plant_q(qf))
            names = ("left_foot", "right_foot")
            p = [
                other.CalcPointsPositions(
                    ctx, other.GetFrameByName(n), np.zeros(3), other.world_frame()
                )[[0, 2], 0]
                for n in names
            ]
            p_stance, p_swing = p[stance], p[1 - stance]
            np.testing.assert_allclose(p_stance, foot, atol=1e-12)
            hip = qf[:2]
            assert dut.theta(q) == pytest.approx(
                np.arctan2(hip[1] - p_stance[1], hip[0] - p_stance[0]), abs=1e-12
            )
            np.testing.assert_allclose(dut.swing_foot_position(q), p_swing - p_stance, atol=1e-12)


def test_module_api_uses_the_parameter_variant():
    from saurian_drake.model import dynamics

    q, v = STATES[1]
    heavy = ModelParameters(torso=LinkScale(1.2, 1.2))
    np.testing.assert_allclose(
        dynamics.swing_dynamics(q, v).D, pinned_model().swing_dynamics(q, v).D
    )
    assert not np.allclose(dynamics.swing_dynamics(q, v, heavy).D, dynamics.swing_dynamics(q, v).D)
    q_plus, v_plus, impulse = dynamics.impact_map(q, v, heavy)
    assert q_plus.shape == v_plus.shape == (5,) and impulse.shape == (2,)
    assert dynamics.theta(q) == pytest.approx(pinned_model().theta(q))
    np.testing.assert_allclose(
        dynamics.swing_foot_position(q), pinned_model().swing_foot_position(q)
    )
    assert dynamics.stance_foot_force(q, v, np.zeros(4), heavy)[1] != pytest.approx(
        dynamics.stance_foot_force(q, v, np.zeros(4))[1]
    )
