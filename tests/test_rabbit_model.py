"""RABBIT's model against its published parameters, independently of the project's code.

The published model (Westervelt, Grizzle et al. 2007, "Feedback Control of
Dynamic Bipedal Robot Locomotion"; FROST's example/rabbit) fixes each link's
mass, length, centre of mass and inertia about it. Three groups of checks:

- the URDF parsed by a plain pydrake MultibodyPlant carries those figures,
  and its floating-base dynamics (M, C v, gravity) equal an independent
  five-link model written here from the published parameters alone;
- that independent model (pinned stance foot, Kane's equations in closed form)
  conserves energy unforced, and its impact map conserves angular momentum
  about the impacting foot, measured on the plant;
- the project's public API (`_api()`: `load_robot`, `swing_dynamics`,
  `impact_map`, `theta`, `swing_foot_position`) gives the same D, C v, G, B,
  Δ and kinematics at random states.

Coordinates (docs/conventions.md): a positive angle rotates +z toward +x;
q_s = [h_stance, h_swing, k_stance, k_swing, q_T], the left leg in support.
"""

from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.integrate import solve_ivp

URDF = Path(__file__).resolve().parents[1] / "urdf" / "rabbit" / "rabbit.urdf"
GRAVITY = 9.81  # m/s²

# Published parameters: mass kg, length m, centre of mass m from the proximal
# joint (along the link, away from it), inertia kg·m² about the centre of mass.
TORSO = dict(mass=12.0, length=0.625, com=0.24, inertia=1.33)  # com above the hip
FEMUR = dict(mass=6.8, length=0.4, com=0.11, inertia=0.47)  # com below the hip
TIBIA = dict(mass=3.2, length=0.4, com=0.24, inertia=0.20)  # com below the knee
TOTAL_MASS = 32.0  # kg
TORQUE_LIMIT = 100.0  # N·m (FROST's example/rabbit/utils/setBounds.m)

# Δ_q: the relabelling that swaps stance and swing roles.
RELABEL = [1, 0, 3, 2, 4]


def _api():
    """The project's public API for robots (issue 23); imported here, so that the
    checks of the URDF and of the independent model run without it."""
    from saurian_drake import impact_map, load_robot, swing_dynamics, swing_foot_position, theta

    return dict(
        robot=load_robot("rabbit"),
        swing_dynamics=swing_dynamics,
        impact_map=impact_map,
        theta=theta,
        swing_foot_position=swing_foot_position,
    )


# ---- the independent five-link model -----------------------------------------------
#
# Absolute link angles phi = [stance tibia, stance femur, torso, swing femur,
# swing tibia] = A q_s. e(phi) = (sin phi, cos phi) points UP a link at angle
# phi, in [x, z]; a leg link runs from its proximal joint along -e. Every point
# is p = base + sum_j a_j e(phi_j), so ṗ = ḃase + sum a_j phi̇_j e'(phi_j) and
# p̈ = b̈ase + sum a_j (phï_j e'(phi_j) - phi̇_j² e(phi_j)), e' = (cos, -sin).
# Kane's equations: Q = sum_i m_i J_iᵀ (p̈_i + g ẑ) + I_i A_iᵀ phï_i, which is
# D a + C v + G; the joint torques do the work u·δq_joints, so B = [I; 0].

ANGLES = np.array(
    [
        [1, 0, 1, 0, 1],  # stance tibia: h_s + k_s + q_T
        [1, 0, 0, 0, 1],  # stance femur: h_s + q_T
        [0, 0, 0, 0, 1],  # torso: q_T
        [0, 1, 0, 0, 1],  # swing femur: h_w + q_T
        [0, 1, 0, 1, 1],  # swing tibia: h_w + k_w + q_T
    ],
    dtype=float,
)
LT, CT = FEMUR["length"], FEMUR["com"]
LS, CS = TIBIA["length"], TIBIA["com"]
# Coefficients a_j of the points relative to the hip, per absolute angle.
FROM_HIP = {
    "stance_tibia": [-CS, -LT, 0, 0, 0],
    "stance_femur": [0, -CT, 0, 0, 0],
    "torso": [0, 0, TORSO["com"], 0, 0],
    "swing_femur": [0, 0, 0, -CT, 0],
    "swing_tibia": [0, 0, 0, -LT, -CS],
    "stance_foot": [-LS, -LT, 0, 0, 0],
    "swing_foot": [0, 0, 0, -LT, -LS],
}
# The bodies: (point, mass, inertia about the centre of mass, angle row).
BODIES = [
    ("stance_tibia", TIBIA["mass"], TIBIA["inertia"], 0),
    ("stance_femur", FEMUR["mass"], FEMUR["inertia"], 1),
    ("torso", TORSO["mass"], TORSO["inertia"], 2),
    ("swing_femur", FEMUR["mass"], FEMUR["inertia"], 3),
    ("swing_tibia", TIBIA["mass"], TIBIA["inertia"], 4),
]


class FiveLink:
    """The five-link walker from the published parameters.

    pinned=True: coordinates q_s (5), the stance foot fixed at the origin.
    pinned=False: coordinates [x_hip, z_hip, q_s] (7), the robot free in the plane.
    """

    def __init__(self, pinned: bool):
        self.pinned = pinned
        n = 5 if pinned else 7
        self.n = n
        self.A = np.zeros((5, n))
        self.A[:, n - 5 :] = ANGLES
        self.base = np.zeros((2, n))  # ∂(base point)/∂q
        if not pinned:
            self.base[:, :2] = np.eye(2)
        # In the pinned model the base is the stance foot: shift every point by -stance_foot.
        foot = np.array(FROM_HIP["stance_foot"])
        self.coef = {k: np.array(a) - (foot if pinned else 0) for k, a in FROM_HIP.items()}
        self.coef["hip"] = -foot if pinned else np.zeros(5)

    def _angles(self, q, v, a):
        return self.A @ q, self.A @ v, self.A @ a

    def point(self, name, q):
        """[x, z] of a point (m)."""
        phi = self.A @ q
        e = np.array([np.sin(phi), np.cos(phi)])
        return self.base @ q + e @ self.coef[name]

    def jacobian(self, name, q):
        """∂p/∂q (2, n)."""
        phi = self.A @ q
        de = np.array([np.cos(phi), -np.sin(phi)])
        return self.base + (de * self.coef[name]) @ self.A

    def acceleration_of(self, name, q, v, a):
        phi, w, dw = self._angles(q, v, a)
        e = np.array([np.sin(phi), np.cos(phi)])
        de = np.array([np.cos(phi), -np.sin(phi)])
        return self.base @ a + (de * dw - e * w**2) @ self.coef[name]

    def generalized_force(self, q, v, a, gravity=GRAVITY):
        """Kane's Q(q, v, a) = D a + C v + G (n, N·m or N)."""
        _, _, dw = self._angles(q, v, a)
        Q = np.zeros(self.n)
        for name, m, inertia, row in BODIES:
            acc = self.acceleration_of(name, q, v, a) + np.array([0.0, gravity])
            Q += m * self.jacobian(name, q).T @ acc + inertia * self.A[row] * dw[row]
        return Q

    def mass_matrix(self, q):
        D = np.zeros((self.n, self.n))
        for name, m, inertia, row in BODIES:
            J = self.jacobian(name, q)
            D += m * J.T @ J + inertia * np.outer(self.A[row], self.A[row])
        return D

    def terms(self, q, v):
        """(D, C v, G, B) at (q, v)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        zero = np.zeros(self.n)
        G = self.generalized_force(q, zero, zero)
        C_v = self.generalized_force(q, v, zero) - G
        B = np.zeros((self.n, 4))
        B[self.n - 5 : self.n - 1] = np.eye(4)
        return self.mass_matrix(q), C_v, G, B

    def energy(self, q, v):
        """Kinetic + potential energy (J), z = 0 at the base (the stance foot if pinned)."""
        D = self.mass_matrix(q)
        potential = sum(m * GRAVITY * self.point(name, q)[1] for name, m, _, _ in BODIES)
        return 0.5 * v @ D @ v + potential


PINNED = FiveLink(pinned=True)
FREE = FiveLink(pinned=False)


def impact(q_s, v_s):
    """Δ: plastic impact of the swing foot on the free robot, then relabelling.

    Returns (q_s_plus, v_s_plus, impulse [horizontal, vertical] on the new
    stance foot, N·s), and the free robot's velocities before and after.
    """
    q_s, v_s = np.asarray(q_s, float), np.asarray(v_s, float)
    v_hip = PINNED.jacobian("hip", q_s) @ v_s
    q_e = np.concatenate([PINNED.point("hip", q_s), q_s])
    v_minus = np.concatenate([v_hip, v_s])
    M = FREE.mass_matrix(q_e)
    E = FREE.jacobian("swing_foot", q_e)
    K = np.block([[M, -E.T], [E, np.zeros((2, 2))]])
    sol = np.linalg.solve(K, np.concatenate([M @ v_minus, np.zeros(2)]))
    v_plus, impulse = sol[:7], sol[7:]
    return q_s[RELABEL], v_plus[2:][RELABEL], impulse, (q_e, v_minus, v_plus)


# ---- states -------------------------------------------------------------------------

RNG = np.random.default_rng(23)
LOW = np.array([-0.8, -0.8, 0.0, 0.0, -0.4])
HIGH = np.array([0.8, 0.8, 1.2, 1.2, 0.4])
STATES = [(RNG.uniform(LOW, HIGH), RNG.uniform(-3.0, 3.0, 5)) for _ in range(20)]


def _impact_state(rng):
    """A pre-impact state: both feet on the ground, stance foot behind the hip,
    swing foot ahead, and the swing foot moving down."""
    while True:
        q_T = rng.uniform(-0.3, 0.3)
        femur_s = rng.uniform(0.05, 0.5)
        tibia_s = femur_s + rng.uniform(0.0, 0.6)
        height = LT * np.cos(femur_s) + LS * np.cos(tibia_s)
        femur_w = rng.uniform(-0.7, -0.05)
        c = (height - LT * np.cos(femur_w)) / LS
        if abs(c) > 1:
            continue
        tibia_w = -np.arccos(c)
        k_w = tibia_w - femur_w
        if not 0.0 <= k_w <= 2.6:
            continue
        q = np.array([femur_s - q_T, femur_w - q_T, tibia_s - femur_s, k_w, q_T])
        v = rng.uniform(-2.0, 2.0, 5)
        if (PINNED.jacobian("swing_foot", q) @ v)[1] > 0:
            v = -v
        return q, v


IMPACT_STATES = [_impact_state(RNG) for _ in range(20)]
# Free-robot states [x_hip, z_hip, q_s], [ẋ_hip, ż_hip, v_s].
FREE_STATES = [
    (np.r_[RNG.uniform(-1, 1, 2), q], np.r_[RNG.uniform(-2, 2, 2), v]) for q, v in STATES[:10]
]


def _assert_close(actual, expected, rtol):
    """Max-norm difference within rtol of the expected value's max norm."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    assert actual.shape == expected.shape
    scale = max(np.max(np.abs(expected)), 1e-300)
    assert np.max(np.abs(actual - expected)) <= rtol * scale, (actual, expected)


# ---- the URDF in a plain plant ------------------------------------------------------


@pytest.fixture(scope="module")
def plant():
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModels(str(URDF))
    plant.Finalize()
    return plant


def test_links_carry_the_published_mass_centre_of_mass_and_inertia(plant):
    context = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(context) == pytest.approx(TOTAL_MASS, abs=1e-12)
    # Centres of mass in the link frames: our frames point DOWN the legs.
    table = {"torso": (TORSO, +1.0)}
    for side in ("left", "right"):
        table[f"{side}_femur"] = (FEMUR, -1.0)
        table[f"{side}_tibia"] = (TIBIA, -1.0)
    for name, (link, sign) in table.items():
        M = plant.GetBodyByName(name).CalcSpatialInertiaInBodyFrame(context)
        assert abs(M.get_mass() - link["mass"]) <= 1e-12
        np.testing.assert_allclose(M.get_com(), [0, 0, sign * link["com"]], rtol=0, atol=1e-12)
        I_com = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        assert abs(I_com[1, 1] - link["inertia"]) <= 1e-12
        # A physical inertia: i_xx = i_yy, 0 < i_zz, the triangle inequalities.
        assert I_com[0, 0] == pytest.approx(I_com[1, 1], abs=1e-12)
        assert 0 < I_com[2, 2] <= I_com[0, 0] + I_com[1, 1]
        np.testing.assert_allclose(I_com - np.diag(np.diag(I_com)), 0, atol=1e-12)
    for name in ("base_slider", "boom", "left_toe", "right_toe"):
        assert plant.GetBodyByName(name).default_mass() == 0


def test_joints_names_axes_limits_and_actuators(plant):
    boom = {"base_x": "prismatic", "base_z": "prismatic", "base_pitch": "revolute"}
    for name, kind in boom.items():
        assert plant.GetJointByName(name).type_name() == kind
    assert plant.GetJointByName("base_x").frame_on_parent().body().name() == "world"
    assert plant.GetJointByName("base_z").child_body().name() == "boom"
    assert plant.GetJointByName("base_pitch").child_body().name() == "torso"
    for side in ("left", "right"):
        hip, knee = plant.GetJointByName(f"q1_{side}"), plant.GetJointByName(f"q2_{side}")
        assert (hip.frame_on_parent().body().name(), hip.child_body().name()) == (
            "torso",
            f"{side}_femur",
        )
        assert knee.child_body().name() == f"{side}_tibia"
        np.testing.assert_allclose(hip.revolute_axis(), [0, 1, 0])
        np.testing.assert_allclose(knee.revolute_axis(), [0, 1, 0])
        np.testing.assert_allclose(hip.position_lower_limits(), [-2.5])
        np.testing.assert_allclose(hip.position_upper_limits(), [2.5])
        np.testing.assert_allclose(knee.position_lower_limits(), [-0.1])
        np.testing.assert_allclose(knee.position_upper_limits(), [2.6])
        np.testing.assert_allclose(knee.velocity_upper_limits(), [20.0])
        ankle = plant.GetJointByName(f"{side}_ankle")
        assert ankle.type_name() == "weld" and ankle.child_body().name() == f"{side}_toe"
        for joint in (hip, knee):
            actuator = plant.GetJointActuatorByName(f"{joint.name()}_motor")
            assert actuator.joint().name() == joint.name()
            assert actuator.effort_limit() == TORQUE_LIMIT
            # The drives are the robot file's: the URDF's mass matrix is the links'.
            assert actuator.default_gear_ratio() == 1.0
            assert actuator.default_rotor_inertia() == 0.0
    assert plant.num_actuators() == 4 and plant.num_velocities() == 7


def test_zero_configuration_and_sign_convention(plant):
    context = plant.CreateDefaultContext()

    def p(frame):
        return plant.CalcPointsPositions(
            context, plant.GetFrameByName(frame), np.zeros(3), plant.world_frame()
        )[[0, 2], 0]

    # Zero: legs straight down, the feet 0.8 m below the hip.
    np.testing.assert_allclose(p("left_toe"), [0, -0.8], atol=1e-12)
    np.testing.assert_allclose(p("right_tibia"), [0, -0.4], atol=1e-12)
    # A positive hip angle rotates the leg's -z toward -x: the foot goes back.
    plant.GetJointByName("q1_left").set_angle(context, 0.3)
    np.testing.assert_allclose(p("left_toe"), 0.8 * np.array([-np.sin(0.3), -np.cos(0.3)]))


def test_collision_sphere_sits_on_top_of_the_foot():
    scene_graph = SceneGraph()
    plant = MultibodyPlant(time_step=0.0)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    Parser(plant).AddModels(str(URDF))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    for side in ("left", "right"):
        (geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"{side}_toe"))
        assert inspector.GetShape(geometry).radius() == pytest.approx(0.02)
        centre = inspector.GetPoseInFrame(geometry).translation()
        np.testing.assert_allclose(centre, [0, 0, 0.02], atol=1e-12)


def _plant_order(plant):
    """Indices of the free model's [x_hip, z_hip, h_l, h_r, k_l, k_r, q_T] in the plant's v."""
    names = ("base_x", "base_z", "q1_left", "q1_right", "q2_left", "q2_right", "base_pitch")
    return np.array([plant.GetJointByName(n).velocity_start() for n in names])


@pytest.mark.parametrize("q_e, v_e", FREE_STATES)
def test_plant_dynamics_equal_the_published_free_model(plant, q_e, v_e):
    context = plant.CreateDefaultContext()
    index = _plant_order(plant)
    q, v = np.zeros(7), np.zeros(7)
    q[index], v[index] = q_e, v_e
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    D, C_v, G, _ = FREE.terms(q_e, v_e)
    M = plant.CalcMassMatrix(context)
    _assert_close(M[np.ix_(index, index)], D, 1e-12)
    _assert_close(plant.CalcBiasTerm(context)[index], C_v, 1e-12)
    _assert_close(-plant.CalcGravityGeneralizedForces(context)[index], G, 1e-12)
    for side, point in (("left", "stance_foot"), ("right", "swing_foot")):
        p = plant.CalcPointsPositions(
            context, plant.GetFrameByName(f"{side}_toe"), np.zeros(3), plant.world_frame()
        )
        _assert_close(p[[0, 2], 0], FREE.point(point, q_e), 1e-12)


# ---- the independent model's physics ------------------------------------------------


def test_unforced_pinned_model_conserves_energy():
    q0, v0 = STATES[0]

    def f(t, x):
        D, C_v, G, _ = PINNED.terms(x[:5], x[5:])
        return np.concatenate([x[5:], np.linalg.solve(D, -C_v - G)])

    sol = solve_ivp(f, (0, 0.4), np.concatenate([q0, v0]), method="DOP853", rtol=1e-10, atol=1e-12)
    energy = np.array([PINNED.energy(x[:5], x[5:]) for x in sol.y.T])
    assert np.max(np.abs(energy - energy[0])) <= 1e-8 * abs(energy[0])
    assert np.linalg.norm(sol.y[:5, -1] - q0) > 0.3  # it moved


@pytest.mark.parametrize("q_s, v_s", IMPACT_STATES[:5])
def test_impact_keeps_momentum_about_the_impacting_foot_in_the_plant(plant, q_s, v_s):
    # The plant, not the model, measures the momentum before and after.
    q_plus, v_plus, impulse, (q_e, v_minus, v_e_plus) = impact(q_s, v_s)
    np.testing.assert_allclose(FREE.point("swing_foot", q_e)[1], 0, atol=1e-12)
    context = plant.CreateDefaultContext()
    index = _plant_order(plant)
    q = np.zeros(7)
    q[index] = q_e
    plant.SetPositions(context, q)
    foot = plant.GetFrameByName("right_toe")
    p_foot = plant.CalcPointsPositions(context, foot, np.zeros(3), plant.world_frame())[:, 0]

    def momentum_and_foot_velocity(v_e):
        v = np.zeros(7)
        v[index] = v_e
        plant.SetVelocities(context, v)
        h = plant.CalcSpatialMomentumInWorldAboutPoint(context, p_foot)
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, foot, np.zeros(3), plant.world_frame(),
            plant.world_frame(),
        )  # fmt: skip
        return h, (J @ v)[[0, 2]]

    h_minus, foot_minus = momentum_and_foot_velocity(v_minus)
    h_plus, foot_plus = momentum_and_foot_velocity(v_e_plus)
    assert foot_minus[1] < 0
    np.testing.assert_allclose(foot_plus, 0, atol=1e-12)
    np.testing.assert_allclose(h_plus.rotational(), h_minus.rotational(), atol=1e-10)
    np.testing.assert_allclose(
        (h_plus.translational() - h_minus.translational())[[0, 2]], impulse, atol=1e-10
    )
    assert impulse[1] > 0
    # Relabelled: the old swing leg's joints are the new stance leg's.
    np.testing.assert_allclose(q_plus, q_s[RELABEL])
    np.testing.assert_allclose(v_plus[[1, 0, 3, 2, 4]], v_e_plus[2:])


# ---- the project's API against the independent model (issue 23) ---------------------


@pytest.fixture(scope="module")
def api():
    return _api()


@pytest.mark.parametrize("q_s, v_s", STATES)
def test_api_swing_dynamics_equal_the_published_model(api, q_s, v_s):
    dut = api["swing_dynamics"](q_s, v_s, robot=api["robot"])
    D, C_v, G, B = PINNED.terms(q_s, v_s)
    _assert_close(dut.D, D, 1e-9)
    _assert_close(dut.C_v, C_v, 1e-9)
    _assert_close(dut.G, G, 1e-9)
    _assert_close(dut.B, B, 1e-12)


@pytest.mark.parametrize("q_s, v_s", IMPACT_STATES)
def test_api_impact_map_equals_the_published_model(api, q_s, v_s):
    q_plus, v_plus, impulse = api["impact_map"](q_s, v_s, robot=api["robot"])
    expected_q, expected_v, expected_impulse, _ = impact(q_s, v_s)
    _assert_close(q_plus, expected_q, 1e-12)
    _assert_close(v_plus, expected_v, 1e-9)
    _assert_close(impulse, expected_impulse, 1e-9)


@pytest.mark.parametrize("q_s, v_s", STATES[:5])
def test_api_kinematics_equal_the_published_model(api, q_s, v_s):
    del v_s
    hip = PINNED.point("hip", q_s)
    swing = api["swing_foot_position"](q_s, robot=api["robot"])
    _assert_close(swing, PINNED.point("swing_foot", q_s), 1e-12)
    assert api["theta"](q_s, robot=api["robot"]) == pytest.approx(
        np.arctan2(hip[1], hip[0]), abs=1e-12
    )


def test_api_unforced_swing_conserves_the_published_energy(api):
    q0, v0 = STATES[1]

    def f(t, x):
        dut = api["swing_dynamics"](x[:5], x[5:], robot=api["robot"])
        return np.concatenate([x[5:], np.linalg.solve(dut.D, -dut.C_v - dut.G)])

    sol = solve_ivp(f, (0, 0.4), np.concatenate([q0, v0]), method="DOP853", rtol=1e-10, atol=1e-12)
    energy = np.array([PINNED.energy(x[:5], x[5:]) for x in sol.y.T])
    assert np.max(np.abs(energy - energy[0])) <= 1e-8 * abs(energy[0])
    assert np.linalg.norm(sol.y[:5, -1] - q0) > 0.3
