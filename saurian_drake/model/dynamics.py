"""Swing-phase and impact dynamics of eqs. (1), (7)-(8), derived from the plant.

Nothing here is retyped: a continuous MultibodyPlant is loaded from the same
URDF as the simulation (`Robot.add_to`), and the pinned model is obtained
by projecting its floating-base dynamics onto the stance-foot constraint.

Coordinates (eq. 2, conventions note): q_s = [h_stance, h_swing, k_stance,
k_swing, q_T]; the inputs u are in the same role order [u_h_stance,
u_h_swing, u_k_stance, u_k_swing] (N·m). Because the model is symmetric, the
pinned dynamics do not depend on which side is in support; they are computed
with the left leg as the stance leg.

Projection. With v the plant's generalized velocities and J the Jacobian of
the stance foot's (x, z), the constraint J v = 0 gives v = T v_s and
a = T a_s + H b, with b = -J̇v. Premultiplying M a + C v = τ_g + B u + Jᵀλ by
Tᵀ eliminates λ:  D = TᵀMT, C_v = Tᵀ(M H b + C v), G = -Tᵀτ_g, B_s = TᵀB.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from saurian_drake.model.robot import CoordinateMap, ModelParameters, Robot, load_robot

# Swapping the roles of the legs (the relabelling Δ_q of eq. 8).
RELABEL = np.array([1, 0, 3, 2, 4])


def relabel(q: np.ndarray) -> np.ndarray:
    """Δ_q: swaps stance and swing roles of q_s (5) or of the joints (4).

    Also maps station-order joints [h_l, h_r, k_l, k_r] to role order with the
    right leg in support, and back (it is its own inverse).
    """
    q = np.asarray(q)
    return q[..., RELABEL[: q.shape[-1]]]


def pinned_state(y: np.ndarray, stance: int):
    """(q_s, v_s) in role order from a station-order state y (14)."""
    joints, rates = y[3:7], y[10:14]
    if stance == 1:
        joints, rates = joints[[1, 0, 3, 2]], rates[[1, 0, 3, 2]]
    return np.append(joints, y[2]), np.append(rates, y[9])


@dataclasses.dataclass
class SwingDynamics:
    """D q̈ + C_v + G = B u for the stance foot pinned (eq. 1).

    D (5, 5) in kg·m², C_v = C(q, v) v and G (5) in N·m, B (5, 4)
    dimensionless, all in the role order of q_s; `acceleration(u)` returns q̈
    (5, rad/s²) under torques u (4, N·m).
    """

    D: np.ndarray  # (5, 5) kg·m²
    C_v: np.ndarray  # (5,) N·m, the term C(q, v) v
    G: np.ndarray  # (5,) N·m
    B: np.ndarray  # (5, 4)

    def acceleration(self, u: np.ndarray) -> np.ndarray:
        return np.linalg.solve(self.D, self.B @ u - self.C_v - self.G)


class PinnedDynamics:
    """The pinned five-link model of one parameter variant of a robot (the
    default robot unless `robot` names one, `model.robot.load_robot`). Its
    dynamics are the links' as the URDF defines them: the drives' reflected
    inertia is not in them (`Robot.reflected_inertia_kg_m2`)."""

    def __init__(self, parameters: ModelParameters | None = None, robot: Robot | str | None = None):
        self.parameters = parameters or ModelParameters()
        self.robot = load_robot(robot)
        plant = MultibodyPlant(time_step=0.0)
        self.robot.add_to(plant, self.parameters)
        plant.Finalize()
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.map = CoordinateMap(plant, self.robot)
        self.total_mass = plant.CalcTotalMass(self.context)
        nv = plant.num_velocities()
        self._frames = [plant.GetFrameByName(n) for n in self.robot.foot_bodies]
        self._world = plant.world_frame()
        # Role order of q_s in the robot's joints, with the left leg in
        # support: [h_l, h_r, k_l, k_r, q_T].
        roles = self.robot.actuated_joints + (self.robot.boom_joints[2],)
        # S: v_s (left stance role order) -> plant v; H: hip (x, z) rates -> v.
        self._S = np.zeros((nv, 5))
        for i, name in enumerate(roles):
            self._S[plant.GetJointByName(name).velocity_start(), i] = 1.0
        self._H = np.zeros((nv, 2))
        for i, name in enumerate(self.robot.boom_joints[:2]):
            self._H[plant.GetJointByName(name).velocity_start(), i] = 1.0
        self._Sq = np.zeros((plant.num_positions(), 5))
        for i, name in enumerate(roles):
            self._Sq[plant.GetJointByName(name).position_start(), i] = 1.0
        # Role-order u -> plant generalized forces (left stance).
        self._B_plant = plant.MakeActuationMatrix() @ self.map.actuation_matrix

    # ---- kinematics -------------------------------------------------------
    def _set_q(self, q_s):
        """Sets the plant to q_s (left stance) with the hip at the origin."""
        self.plant.SetPositions(self.context, self._Sq @ np.asarray(q_s, float))

    def _foot(self, i: int) -> np.ndarray:
        p = self.plant.CalcPointsPositions(self.context, self._frames[i], np.zeros(3), self._world)
        return p[[0, 2], 0]

    def _foot_jacobian(self, i: int) -> np.ndarray:
        J = self.plant.CalcJacobianTranslationalVelocity(
            self.context,
            JacobianWrtVariable.kV,
            self._frames[i],
            np.zeros(3),
            self._world,
            self._world,
        )
        return J[[0, 2], :]

    def hip_position(self, q_s) -> np.ndarray:
        """p of the hip relative to the stance foot, [x, z] (m)."""
        self._set_q(q_s)
        return -self._foot(0)

    def theta(self, q_s) -> float:
        """Θ(q_s): angle from the ground to the stance foot-hip line (rad)."""
        x, z = self.hip_position(q_s)
        return float(np.arctan2(z, x))

    def swing_foot_position(self, q_s) -> np.ndarray:
        """Swing foot relative to the stance foot, [x, z] (m)."""
        self._set_q(q_s)
        return self._foot(1) - self._foot(0)

    def _tangent(self, q_s):
        """T (nv x 5) with v = T v_s, for the plant already at q_s."""
        J = self._foot_jacobian(0)
        return self._S - self._H @ (J @ self._S)

    def swing_foot_velocity(self, q_s, v_s) -> np.ndarray:
        """Swing foot velocity [ẋ, ż] (m/s) with the stance foot pinned."""
        self._set_q(q_s)
        T = self._tangent(q_s)
        return self._foot_jacobian(1) @ (T @ np.asarray(v_s, float))

    def hip_velocity(self, q_s, v_s) -> np.ndarray:
        """Hip velocity [ẋ, ż] (m/s) with the stance foot pinned."""
        self._set_q(q_s)
        return -self._foot_jacobian(0) @ (self._S @ np.asarray(v_s, float))

    def theta_rate(self, q_s, v_s) -> tuple[float, float]:
        """(Θ, Θ̇) of a pinned state (rad, rad/s)."""
        x, z = self.hip_position(q_s)
        xd, zd = -self._foot_jacobian(0) @ (self._S @ np.asarray(v_s, float))
        return float(np.arctan2(z, x)), float((x * zd - z * xd) / (x * x + z * z))

    def feet(self, q_station, v_station):
        """World positions and velocities of the feet, rows [left, right], [x, z].

        Takes the station-order state (floating, no foot pinned).
        """
        plant, context = self.plant, self.context
        plant.SetPositions(context, self.map.plant_q(q_station))
        plant.SetVelocities(context, self.map.plant_v(v_station))
        v = plant.GetVelocities(context)
        p = np.array([self._foot(i) for i in (0, 1)])
        pd = np.array([self._foot_jacobian(i) @ v for i in (0, 1)])
        return p, pd

    def full_state(self, q_s, v_s, stance: int = 0, stance_foot=(0.0, 0.0)):
        """Station-order q (7) and v (7) for a pinned state.

        Station order: [hip_x, hip_z, q_T, h_l, h_r, k_l, k_r]. `stance` is 0
        for the left leg, 1 for the right; `stance_foot` its [x, z] (m).
        """
        q_s = np.asarray(q_s, float)
        v_s = np.asarray(v_s, float)
        self._set_q(q_s)
        hip = np.asarray(stance_foot, float) - self._foot(0)
        v_hip = -self._foot_jacobian(0) @ (self._S @ v_s)
        if stance == 1:
            q_s, v_s = relabel(q_s), relabel(v_s)
        q = np.concatenate([hip, [q_s[4]], q_s[:4]])
        v = np.concatenate([v_hip, [v_s[4]], v_s[:4]])
        return q, v

    # ---- dynamics ---------------------------------------------------------
    def _terms(self, q_s, v_s):
        self._set_q(q_s)
        T = self._tangent(q_s)
        plant, context = self.plant, self.context
        plant.SetVelocities(context, T @ np.asarray(v_s, float))
        M = plant.CalcMassMatrix(context)
        Cv = plant.CalcBiasTerm(context)
        tau_g = plant.CalcGravityGeneralizedForces(context)
        Jdv = plant.CalcBiasTranslationalAcceleration(
            context,
            JacobianWrtVariable.kV,
            self._frames[0],
            np.zeros(3),
            self._world,
            self._world,
        )[[0, 2], 0]
        b = self._H @ (-Jdv)
        return T, M, Cv, tau_g, b

    def swing_dynamics(self, q_s, v_s) -> SwingDynamics:
        T, M, Cv, tau_g, b = self._terms(q_s, v_s)
        return SwingDynamics(
            D=T.T @ M @ T,
            C_v=T.T @ (M @ b + Cv),
            G=-T.T @ tau_g,
            B=T.T @ self._B_plant,
        )

    def stance_foot_force(self, q_s, v_s, u) -> np.ndarray:
        """Ground reaction on the stance foot [F_h, F_v] (N) under torques u."""
        T, M, Cv, tau_g, b = self._terms(q_s, v_s)
        D = T.T @ M @ T
        a_s = np.linalg.solve(D, T.T @ (self._B_plant @ u - M @ b - Cv + tau_g))
        a = T @ a_s + b
        residual = M @ a + Cv - tau_g - self._B_plant @ np.asarray(u, float)
        # Jᵀλ = residual; the hip rows of J are the identity.
        return self._H.T @ residual

    def impact_map(self, q_s, v_s):
        """Δ of eq. (8): plastic impact of the swing foot, then relabelling.

        Returns (q_s_plus, v_s_plus, impulse), the impulse being the one on the
        new stance foot, [horizontal, vertical] (N·s).
        """
        q_s = np.asarray(q_s, float)
        self._set_q(q_s)
        T = self._tangent(q_s)
        v_minus = T @ np.asarray(v_s, float)
        self.plant.SetVelocities(self.context, v_minus)
        M = self.plant.CalcMassMatrix(self.context)
        J = self._foot_jacobian(1)
        nv = M.shape[0]
        K = np.block([[M, -J.T], [J, np.zeros((2, 2))]])
        sol = np.linalg.solve(K, np.concatenate([M @ v_minus, np.zeros(2)]))
        v_plus, impulse = sol[:nv], sol[nv:]
        v_s_plus = relabel(self._S.T @ v_plus)
        return relabel(q_s), v_s_plus, impulse

    def angular_momentum(self, q_s, v_s) -> float:
        """η₁ = ∂K/∂q̇_T, the angular momentum about the stance foot (kg·m²/s)."""
        return float(self.swing_dynamics(q_s, np.zeros(5)).D[4] @ np.asarray(v_s, float))

    def kinetic_energy(self, q_s, v_s) -> float:
        d = self.swing_dynamics(q_s, v_s)
        v_s = np.asarray(v_s, float)
        return 0.5 * float(v_s @ d.D @ v_s)

    def potential_energy(self, q_s) -> float:
        """Gravitational potential with the stance foot at height 0 (J)."""
        self._set_q(q_s)
        hip = -self._foot(0)
        q = self.plant.GetPositions(self.context)
        q[self.map.q_index[:2]] = hip
        self.plant.SetPositions(self.context, q)
        return float(self.plant.CalcPotentialEnergy(self.context))


@functools.lru_cache(maxsize=16)
def _model(robot: Robot, key: tuple) -> PinnedDynamics:
    return PinnedDynamics(ModelParameters.from_key(key), robot)


def pinned_model(
    parameters: ModelParameters | None = None, robot: Robot | str | None = None
) -> PinnedDynamics:
    """The (cached) pinned model of a parameter variant of a robot."""
    return _model(load_robot(robot), (parameters or ModelParameters()).key())


def swing_dynamics(q_s, v_s, parameters=None, robot=None) -> SwingDynamics:
    """Returns the SwingDynamics (D, C_v, G, B of eq. 1) at q_s (5, rad), v_s (5, rad/s).

    q_s = [h_stance, h_swing, k_stance, k_swing, q_T]; `parameters` is a
    ModelParameters variant (the nominal robot by default) and `robot` a
    robot (`load_robot`: a name, a folder or a Robot; the default robot by
    default), as for every function here. The dynamics are the links' as
    the URDF defines them, without the drives' reflected inertia.
    """
    return pinned_model(parameters, robot).swing_dynamics(q_s, v_s)


def impact_map(q_s, v_s, parameters=None, robot=None):
    """Δ of eq. (8) at the pre-impact q_s (5, rad), v_s (5, rad/s).

    Returns (q_s_plus (5, rad), v_s_plus (5, rad/s), impulse (2, N·s)): the
    state after the plastic impact and the relabelling of the legs, and the
    impulse [horizontal, vertical] on the new stance foot.
    """
    return pinned_model(parameters, robot).impact_map(q_s, v_s)


def theta(q_s, parameters=None, robot=None) -> float:
    """Returns Θ(q_s) (rad): the angle from the ground to the stance foot-hip line.

    It decreases through a forward step; π/2 is the hip straight above the foot.
    """
    return pinned_model(parameters, robot).theta(q_s)


def swing_foot_position(q_s, parameters=None, robot=None) -> np.ndarray:
    """Returns the swing foot relative to the stance foot, [x, z] (m), at q_s (5, rad)."""
    return pinned_model(parameters, robot).swing_foot_position(q_s)


def stance_foot_force(q_s, v_s, u, parameters=None, robot=None) -> np.ndarray:
    """Returns the ground reaction on the pinned stance foot, [F_h, F_v] (N).

    At q_s (5, rad), v_s (5, rad/s) under the torques u (4, N·m, role order
    [u_h_stance, u_h_swing, u_k_stance, u_k_swing]); F_v > 0 pushes the foot up.
    """
    return pinned_model(parameters, robot).stance_foot_force(q_s, v_s, u)
