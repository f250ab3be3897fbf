"""Analysis of a walk: contact constraints, cost of transport (eqs. 66-67),
tracking, and the spread of the pre-impact states z⁻ (Sec. 4).

Contact constraints are judged as in the paper's hybrid model: the stance
force in single support (F_v > 0, |F_h/F_v| <= μ) and, at each touchdown,
the impact's impulse (|∫F_h| / ∫F_v <= μ). The compliant touchdown takes the
first `TOUCHDOWN_WINDOW_S` after each exchange (the rigid model's
instantaneous impact); the force there is reported too, not judged.

The Poincaré map's Jacobian Φ is `saurian_drake.experiments.stability`'s: finite
differences of the closed loop, step by step. A walk only adds, as a
diagnostic, the least-squares affine fit z⁻(k+1) = Φ z⁻(k) + c over its
steps, with the condition number of its regressor: an unperturbed walk
barely moves z⁻ (the Θ⁻ direction least), so the fit is poorly determined.
"""

import numpy as np
from pydrake.systems.analysis import Simulator
from scipy.integrate import solve_ivp

from saurian_drake.model.dynamics import pinned_model, pinned_state, relabel
from saurian_drake.model.robot import GRAVITY, load_robot
from saurian_drake.systems.station import MakeSaurianStation, set_station_state
from saurian_drake.systems.terrain import make_profile

# Duration of the compliant touchdown (s): at 10⁶ N/m the new stance foot's
# force settles within 10-15 ms (tests/test_walk.py compares the rates 20 ms
# after touchdown with the rigid impact map).
TOUCHDOWN_WINDOW_S = 0.02

# The friction ratio must stay this far inside the cone: with Coulomb
# friction a foot that slides sits exactly on the cone (|F_h/F_v| = μ), so
# "<= μ" would pass a sliding stance foot.
FRICTION_MARGIN = 0.95

PAPER = {
    "speed_mps": 0.42,
    # |λ(Φ)| of its closed loop's Poincaré map (Sec. 6.1).
    "closed_loop_eigenvalues_abs": [0.7753, 0.2754],
    "cost_of_transport": 0.129,
}


def step_records(arrays) -> np.ndarray:
    """One row per exchange: [t, η₁⁻, Θ⁻, step length, duration].

    A row is taken where the record's own time changes (the step count of a
    sample can change one tick before the record is latched).
    """
    times = arrays["last_step"][:, 0]
    changed = np.flatnonzero(np.diff(times) != 0) + 1
    return arrays["last_step"][changed]


def touchdown_mask(arrays) -> np.ndarray:
    """True at the samples within TOUCHDOWN_WINDOW_S after an exchange."""
    t = arrays["t"]
    exchanges = step_records(arrays)[:, 0]
    if not len(exchanges):
        return np.zeros(len(t), bool)
    latest = np.searchsorted(exchanges, t, side="right") - 1
    since = t - exchanges[np.maximum(latest, 0)]
    return (latest >= 0) & (since < TOUCHDOWN_WINDOW_S)


def touchdown_impulses(arrays, forces) -> np.ndarray:
    """[∫F_h, ∫F_v] on the new stance foot over each touchdown window (N·s).

    `forces` are the stance forces of every sample (see `stance_forces`). A
    window the log ends in (a walk ends at its last exchange) is left out:
    its first samples are not an impulse.
    """
    t = arrays["t"]
    dt = np.diff(t, append=t[-1]) if len(t) else t
    rows = []
    for t0 in step_records(arrays)[:, 0]:
        if t0 + TOUCHDOWN_WINDOW_S > t[-1]:
            continue
        window = (t >= t0) & (t < t0 + TOUCHDOWN_WINDOW_S)
        rows.append((forces[window] * dt[window, None]).sum(axis=0))
    return np.array(rows).reshape(-1, 2)


def station_states(arrays) -> np.ndarray:
    """The logged station-order states (N, 14)."""
    return np.column_stack(
        [
            arrays["hip_xz"],
            arrays["q_T"],
            arrays["joints"],
            arrays["hip_rates"],
            arrays["q_T_rate"],
            arrays["joint_rates"],
        ]
    )


def theta_series(arrays, parameters=None, robot=None):
    """Θ and Θ̇ at every sample, with the stance leg of that sample."""
    model = pinned_model(parameters, robot)
    theta = np.empty(len(arrays["t"]))
    theta_dot = np.empty_like(theta)
    states = station_states(arrays)
    for i, y in enumerate(states):
        theta[i], theta_dot[i] = model.theta_rate(*pinned_state(y, int(arrays["stance"][i] > 0.5)))
    return theta, theta_dot


def stance_forces(arrays, terrain=None, robot=None) -> np.ndarray:
    """[F_h, F_v] on the stance foot at every sample (N).

    With a terrain profile, tangential and normal to the ground under the
    stance foot (the friction cone is the ground's), else horizontal and
    vertical.
    """
    stance = arrays["stance"].round().astype(int)
    forces = arrays["foot_forces"][np.arange(len(stance)), stance]
    level = terrain is None or np.all(terrain.segments[:, 1] == terrain.segments[:, 3])
    if level:
        return forces
    model = pinned_model(robot=robot)
    states = station_states(arrays)
    slope = np.array(
        [terrain.slope(model.feet(y[:7], y[7:])[0][k, 0]) for y, k in zip(states, stance)]
    )
    c, s = np.cos(slope), np.sin(slope)
    return np.column_stack(
        [c * forces[:, 0] + s * forces[:, 1], -s * forces[:, 0] + c * forces[:, 1]]
    )


def poincare_least_squares(z_minus: np.ndarray) -> dict | None:
    """The affine fit z⁻(k+1) = Φ z⁻(k) + c over a walk's steps, a diagnostic.

    Returns None below four steps, else `jacobian`, `eigenvalues_abs`
    (largest first), `fixed_point` (None if I - Φ is singular),
    `condition_number` (2-norm, of the regressor [z⁻(k), 1]) and `steps`.
    """
    if len(z_minus) < 4:
        return None
    X = np.column_stack([z_minus[:-1], np.ones(len(z_minus) - 1)])
    coefficients, *_ = np.linalg.lstsq(X, z_minus[1:], rcond=None)
    phi, c = coefficients[:2].T, coefficients[2]
    try:
        fixed = np.linalg.solve(np.eye(2) - phi, c).tolist()
    except np.linalg.LinAlgError:
        fixed = None
    return {
        "jacobian": phi.tolist(),
        "eigenvalues_abs": sorted(np.abs(np.linalg.eigvals(phi)).tolist(), reverse=True),
        "fixed_point": fixed,
        "condition_number": float(np.linalg.cond(X)),
        "steps": len(z_minus),
    }


def walk_metrics(arrays, *, library, scenario, fall_reason, wall_time_s, steps) -> dict:
    t = arrays["t"]
    gait = library.gait(scenario.gait.step_length_m)
    records = step_records(arrays)
    after_first = arrays["step_count"] >= 1
    forces = stance_forces(arrays, make_profile(scenario.terrain), scenario.robot)
    touchdown = touchdown_mask(arrays) & after_first
    single = after_first & ~touchdown
    normal = forces[single, 1]
    ratio = np.abs(forces[single, 0]) / np.maximum(normal, 1e-9)
    td_normal = forces[touchdown, 1]
    td_ratio = np.abs(forces[touchdown, 0]) / np.maximum(td_normal, 1e-9)
    impulses = touchdown_impulses(arrays, forces)
    power = np.sum(arrays["torques"] * arrays["joint_rates"], axis=1)
    hip_x = arrays["hip_xz"][:, 0]
    mass = pinned_model(scenario.plant.model, scenario.robot).total_mass
    if after_first.any():
        window = np.flatnonzero(after_first)
        dt = np.diff(t[window[0] : window[-1] + 1])
        work = float(np.sum(np.maximum(power[window[:-1]], 0.0) * dt))
        span = hip_x[window[-1]] - hip_x[window[0]]
        cot = work / (mass * GRAVITY * abs(span)) if abs(span) > 1e-6 else float("nan")
    else:
        cot = float("nan")
    # z⁻ after the first step (which starts on the library gait's orbit, not
    # the closed loop's); ρ is their largest distance from the settled z⁻,
    # the mean of the last four.
    z_minus = records[1:, 1:3]
    rho = (
        float(np.max(np.linalg.norm(z_minus - z_minus[-4:].mean(axis=0), axis=1)))
        if len(z_minus) >= 4
        else float("nan")
    )
    # Tracking error q - q_d of [h_l, h_r, k_l, k_r], as each tick saw it,
    # after the first exchange.
    error = arrays["tracking_error"][after_first]
    sim_time = float(t[-1]) if len(t) else 0.0
    distance = float(hip_x[-1] - hip_x[0]) if len(t) else 0.0
    return {
        "steps": steps,
        "fell": fall_reason is not None,
        "fall_reason": fall_reason,
        "sim_time_s": sim_time,
        "distance_m": distance,
        "mean_speed_mps": distance / sim_time if sim_time > 0 else 0.0,
        "mean_step_length_m": float(np.mean(records[:, 3])) if len(records) else 0.0,
        "mean_step_duration_s": float(np.mean(records[:, 4])) if len(records) else 0.0,
        "max_abs_torque_Nm": float(np.max(np.abs(arrays["torques"]))) if len(t) else 0.0,
        # After the first support-leg exchange: the walk without its start.
        "max_abs_torque_after_first_step_Nm": float(np.max(np.abs(arrays["torques"][after_first])))
        if after_first.any()
        else float("nan"),
        # Share of ticks with a joint at the torque limit (the controller clamps).
        "torque_saturated_fraction": float(
            np.mean(
                np.any(
                    np.abs(arrays["torques"]) >= scenario.controller.torque_limit_Nm - 1e-9, axis=1
                )
            )
        )
        if len(t)
        else 0.0,
        # Single support after the first step (touchdown windows left out).
        "min_normal_force_N": float(normal.min()) if len(normal) else float("nan"),
        "max_friction_ratio": float(ratio.max()) if len(ratio) else float("nan"),
        # Touchdowns: the impulse is judged, the force only reported.
        "max_impulse_ratio": float(
            np.max(np.abs(impulses[:, 0]) / np.maximum(impulses[:, 1], 1e-12))
        )
        if len(impulses)
        else float("nan"),
        "touchdown_min_normal_force_N": float(td_normal.min()) if len(td_normal) else float("nan"),
        "touchdown_max_friction_ratio": float(td_ratio.max()) if len(td_ratio) else float("nan"),
        "cost_of_transport": cot,
        # Per joint [h_l, h_r, k_l, k_r], after the first step (rad).
        "tracking_error_rms_rad": np.sqrt(np.mean(error**2, axis=0)).tolist() if len(error) else [],
        "tracking_error_max_rad": np.abs(error).max(axis=0).tolist() if len(error) else [],
        # Sec. 4: `saurian walk` fills in the closed loop's Poincaré map
        # (`stability.gait_stability`); the least-squares fit over the
        # walk's own steps is a diagnostic only.
        "closed_loop_stability": None,
        "poincare_least_squares": poincare_least_squares(z_minus),
        "ultimate_bound_rho": rho,
        "wall_time_s": wall_time_s,
        "realtime_factor": sim_time / wall_time_s if wall_time_s > 0 else 0.0,
        "library_gait": {
            "step_length_m": gait.step_length_m,
            "speed_mps": gait.speed_mps,
            "period_s": gait.period_s,
            "poincare_eigenvalues_abs": list(gait.poincare_eigenvalues_abs),
        },
        "paper": PAPER if load_robot(scenario.robot).file.is_the_papers else None,
    }


def touchdown_comparison(scenario, q_minus, v_minus, window_s: float = 0.02) -> dict:
    """Contact touchdown against the rigid impact map, both unactuated.

    From the pre-impact state (q_s⁻, v_s⁻, left leg in support, the swing
    foot at the ground), the contact station runs `window_s` with zero
    torque; the rigid model applies `impact_map` and then the pinned swing
    dynamics for the same time. Returns the joint and torso rates of both
    (new role order) and their largest difference.
    """
    model = pinned_model(scenario.plant.model, scenario.robot)
    station = MakeSaurianStation(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    q, v = model.full_state(q_minus, v_minus, stance=0)
    set_station_state(station, context, q, v)
    station.GetInputPort("actuation").FixValue(context, np.zeros(4))
    station.GetInputPort("hip_force").FixValue(context, np.zeros(2))
    simulator.AdvanceTo(window_s)
    y = station.GetOutputPort("measured_state").Eval(context)
    contact_rates = pinned_state(y, 1)[1]

    q_plus, v_plus, _ = model.impact_map(q_minus, v_minus)

    def f(t, x):
        return np.concatenate([x[5:], model.swing_dynamics(x[:5], x[5:]).acceleration(np.zeros(4))])

    x = solve_ivp(f, (0, window_s), np.concatenate([q_plus, v_plus]), rtol=1e-9, atol=1e-10).y[
        :, -1
    ]
    rigid_rates = x[5:]
    jump = np.max(np.abs(v_plus - relabel(v_minus)))
    difference = np.max(np.abs(contact_rates - rigid_rates))
    return {
        "contact_rates": contact_rates.tolist(),
        "rigid_rates": rigid_rates.tolist(),
        "max_rate_difference_radps": float(difference),
        "impact_rate_jump_radps": float(jump),
        "relative_difference": float(difference / jump),
    }


def stick_points(q_station, parameters=None, robot=None) -> np.ndarray:
    """[x, z] of torso top, hip, knees and feet: rows top, hip, knee_l, foot_l,
    knee_r, foot_r (m), for stick diagrams."""
    model = pinned_model(parameters, robot)
    plant, context = model.plant, model.context
    plant.SetPositions(context, model.map.plant_q(q_station))
    world = plant.world_frame()

    def point(frame, offset=(0.0, 0.0, 0.0)):
        p = plant.CalcPointsPositions(context, plant.GetFrameByName(frame), np.array(offset), world)
        return p[[0, 2], 0]

    hip, knee_l, foot_l, knee_r, foot_r = model.robot.stick_links()
    top = (0.0, 0.0, model.robot.torso_top_m)
    return np.array(
        [point(hip, top), point(hip), point(knee_l), point(foot_l), point(knee_r), point(foot_r)]
    )
