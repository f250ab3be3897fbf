"""Tests of the gait library: each shipped gait re-verified from its stored
coefficients, independently of the optimizer, and the commands' contracts."""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from saurian_drake.cli import gaits as commands
from saurian_drake.errors import InfeasibleGaitError
from saurian_drake.experiments.stability import SurfaceConstraints
from saurian_drake.gaits.bezier import VirtualConstraints, bezier
from saurian_drake.gaits.design import (
    DesignSettings,
    GaitProblem,
    analyse_gait,
    design_gait,
)
from saurian_drake.gaits.library import (
    FORMAT_VERSION,
    GaitLibraryError,
    library_path,
    load_library,
    read_library,
)
from saurian_drake.gaits.zero_dynamics import (
    HybridZeroDynamics,
    StanceLegGeometry,
)
from saurian_drake.model.dynamics import pinned_model
from saurian_drake.model.robot import GRAVITY

LIBRARY = load_library()


def settings_of(library) -> DesignSettings:
    """The DesignSettings that designed a library, from its file."""
    return DesignSettings(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in library.settings.items()}
    )


SETTINGS = settings_of(LIBRARY)
GAIT_IDS = [f"sl={g.step_length_m:.2f}" for g in LIBRARY.gaits]
# The `paper` library: every gait at the paper's 0.42 m/s.
PAPER = load_library("paper")
PAPER_SETTINGS = settings_of(PAPER)
PAPER_IDS = [f"paper-sl={g.step_length_m:.2f}" for g in PAPER.gaits]
# Both libraries' gaits, each with its library's settings.
BOTH = [(g, SETTINGS) for g in LIBRARY.gaits] + [(g, PAPER_SETTINGS) for g in PAPER.gaits]
BOTH_IDS = GAIT_IDS + PAPER_IDS


def run_command(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


# ---- building blocks ---------------------------------------------------------
def test_bezier_endpoints_and_derivatives():
    rng = np.random.default_rng(0)
    dut = VirtualConstraints(rng.normal(size=(4, 6)), theta_plus=1.75, theta_minus=1.40)
    q_b, dq_b, _ddq_b = dut.derivatives([1.75, 1.40])
    np.testing.assert_allclose(q_b[:, 0], dut.coefficients[:, 0], atol=1e-12)
    np.testing.assert_allclose(q_b[:, 1], dut.coefficients[:, -1], atol=1e-12)
    # dh/ds at s = 0 is M (β₁ - β₀); dΘ = span ds.
    np.testing.assert_allclose(
        dq_b[:, 0] * dut.theta_span,
        5 * np.diff(dut.coefficients[:, :2])[:, 0],
        atol=1e-10,
    )
    theta, h = 1.6, 1e-5
    fd = (dut.q_b(theta + h) - dut.q_b(theta - h)) / (2 * h)
    np.testing.assert_allclose(dut.derivatives(theta)[1], fd, atol=1e-7)
    fd2 = (dut.derivatives(theta + h)[1] - dut.derivatives(theta - h)[1]) / (2 * h)
    np.testing.assert_allclose(dut.derivatives(theta)[2], fd2, atol=1e-5)
    s = np.linspace(0, 1, 7)
    np.testing.assert_allclose(bezier(dut.coefficients, s), dut.q_b(1.75 + s * -0.35), atol=1e-12)


def test_theta_closed_form_matches_plant():
    model = pinned_model()
    dut = StanceLegGeometry(model)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform([-1, -1, 0, 0, -0.5], [1, 1, 2, 2, 0.5])
        assert dut.theta(q) == pytest.approx(model.theta(q), abs=1e-12)


def test_impact_conserves_angular_momentum_about_the_new_stance_foot():
    """η₁⁺ is the angular momentum about the impact point, kept by the impact."""
    model = pinned_model()
    gait = LIBRARY.gaits[0]
    dut = HybridZeroDynamics(gait.constraints, model)
    q, v = dut.lift(gait.fixed_point)
    foot = model.swing_foot_position(q)
    plant, context = model.plant, model.context
    q_full, v_full = model.full_state(q, v)
    plant.SetPositions(context, model.map.plant_q(q_full))
    plant.SetVelocities(context, model.map.plant_v(v_full))
    momentum = plant.CalcSpatialMomentumInWorldAboutPoint(
        context, np.array([foot[0], 0.0, foot[1]])
    ).rotational()[1]
    z_plus = dut.impact(gait.fixed_point)
    assert z_plus[0] == pytest.approx(momentum, rel=1e-10)
    assert z_plus[0] == pytest.approx(gait.momentum_ratio * gait.fixed_point[0], rel=1e-9)


# ---- each shipped gait, from its coefficients ---------------------------------
def closed_loop_step(gait, model):
    """The full five-DOF pinned model under computed torque that enforces
    y = q_b - h(Θ) = 0, from the impact of the stored pre-impact state to the
    next touchdown. Nothing of the optimizer or of the zero-dynamics reduction
    is used: only h, Θ(q) and the plant's dynamics."""
    vc = gait.constraints
    geometry = StanceLegGeometry(model)
    kp, kd = 400.0, 40.0

    def theta_terms(q, v):
        c = np.array([-1.0, 0.0, -geometry.dpsi(q[2]), 0.0, -1.0])
        return (
            float(geometry.theta(q)),
            c,
            float(c @ v),
            -geometry.ddpsi(q[2]) * v[2] ** 2,
        )

    def control(q, v):
        theta, c, theta_dot, theta_bias = theta_terms(q, v)
        h, dh, ddh = (a[:, 0] for a in vc.derivatives(theta))
        y, y_dot = q[:4] - h, v[:4] - dh * theta_dot
        d = model.swing_dynamics(q, v)
        L = np.hstack([np.eye(4), np.zeros((4, 1))]) - np.outer(dh, c)
        bias = -ddh * theta_dot**2 - dh * theta_bias
        d_inv = np.linalg.inv(d.D)
        u = np.linalg.solve(
            L @ d_inv @ d.B, -kp * y - kd * y_dot - bias + L @ d_inv @ (d.C_v + d.G)
        )
        return u, d, y

    def rhs(_t, x):
        q, v = x[:5], x[5:]
        u, d, _ = control(q, v)
        return np.concatenate([v, d.acceleration(u)])

    def touchdown(_t, x):
        if vc.phase(geometry.theta(x[:5])) < 0.5:
            return 1.0
        return model.swing_foot_position(x[:5])[1]

    touchdown.terminal, touchdown.direction = True, -1.0
    hzd = HybridZeroDynamics(vc, model)
    q_minus, v_minus = hzd.lift(gait.fixed_point)
    q_plus, v_plus, impulse = model.impact_map(q_minus, v_minus)
    sol = solve_ivp(
        rhs,
        (0.0, 3.0),
        np.concatenate([q_plus, v_plus]),
        method="DOP853",
        events=touchdown,
        rtol=1e-11,
        atol=1e-12,
        max_step=0.002,
        dense_output=True,
    )
    assert sol.t_events[0].size == 1, "the closed loop never touched down"
    t = np.linspace(0.0, sol.t_events[0][0], 301)
    x = sol.sol(t)
    return t, x, control, (q_minus, v_minus, q_plus, v_plus, impulse)


def feet_by_plant(model, q, v):
    """Both feet's [x, z] from the MultibodyPlant, with the stance foot at the origin."""
    plant, context = model.plant, model.context
    q_full, _v_full = model.full_state(q, v)
    plant.SetPositions(context, model.map.plant_q(q_full))
    return [
        plant.CalcPointsPositions(
            context, plant.GetFrameByName(name), np.zeros(3), plant.world_frame()
        )[[0, 2], 0]
        for name in ("left_foot", "right_foot")
    ]


@pytest.mark.parametrize("gait", LIBRARY.gaits + PAPER.gaits, ids=BOTH_IDS)
def test_gait_returns_to_its_fixed_point(gait):
    """The zero dynamics, integrated by an ODE solver from the stored
    coefficients, close the orbit: impact, one step, and back to z⁻*."""
    dut = HybridZeroDynamics(gait.constraints)
    z_plus = dut.impact(gait.fixed_point)
    # Impact consistency (41): the post-impact state is on the manifold.
    q_plus, v_plus, _ = pinned_model().impact_map(*dut.lift(gait.fixed_point))
    q_on, v_on = dut.lift(z_plus)
    np.testing.assert_allclose(q_plus, q_on, atol=1e-9)
    np.testing.assert_allclose(v_plus, v_on, atol=1e-8)
    step = dut.integrate_step(z_plus)
    np.testing.assert_allclose(step.z_minus, gait.fixed_point, atol=1e-6)
    assert step.duration_s == pytest.approx(gait.period_s, abs=1e-6)


@pytest.mark.parametrize("gait, settings", BOTH, ids=BOTH_IDS)
def test_gait_meets_its_constraints_in_the_full_closed_loop(gait, settings):
    """The full closed loop over one step, ODE-integrated from the stored
    coefficients, meets every constraint of its library's design (eqs. 46-54),
    at the library's speed target if it has one."""
    model = pinned_model()
    dut = gait
    t, x, control, (q_minus, v_minus, q_plus, v_plus, impulse) = closed_loop_step(dut, model)
    geometry = StanceLegGeometry(model)
    u = np.empty((4, t.size))
    force = np.empty((2, t.size))
    tracking = np.empty(t.size)
    swing_z = np.empty(t.size)
    for i in range(t.size):
        q, v = x[:5, i], x[5:, i]
        u[:, i], _d, y = control(q, v)
        tracking[i] = np.abs(y).max()
        force[:, i] = model.stance_foot_force(q, v, u[:, i])
        swing_z[i] = model.swing_foot_position(q)[1]
    # The virtual constraints hold exactly along the whole step.
    assert tracking.max() < 1e-8
    # Back to the stored pre-impact state: z⁻ = [D₅ q̇, Θ].
    q_end, v_end = x[:5, -1], x[5:, -1]
    eta1 = float(model.swing_dynamics(q_end, v_end).D[4] @ v_end)
    np.testing.assert_allclose([eta1, geometry.theta(q_end)], dut.fixed_point, atol=1e-6)
    np.testing.assert_allclose(x[:, -1], np.concatenate([q_minus, v_minus]), atol=1e-6)
    assert t[-1] == pytest.approx(dut.period_s, abs=1e-6)
    # (52) torques, (50) normal force, (51) friction, with the stored figures.
    assert np.abs(u).max() <= settings.torque_limit_Nm
    assert np.abs(u).max() == pytest.approx(dut.max_torque_Nm, abs=0.02)
    assert force[1].min() >= settings.min_normal_force_N
    assert force[1].min() == pytest.approx(dut.min_normal_force_N, abs=0.1)
    ratio = np.abs(force[0] / force[1]).max()
    assert ratio <= settings.friction_coefficient
    assert ratio == pytest.approx(dut.max_friction_ratio, abs=2e-3)
    # (53)-(54) joint bounds.
    lower = [settings.hip_bounds_rad[0]] * 2 + [settings.knee_bounds_rad[0]] * 2
    upper = [settings.hip_bounds_rad[1]] * 2 + [settings.knee_bounds_rad[1]] * 2
    assert np.all(x[:4].min(axis=1) >= lower) and np.all(x[:4].max(axis=1) <= upper)
    # The swing foot clears the ground inside the step, under its ceiling.
    s = dut.constraints.phase(geometry.theta(x[:5]))
    inner = (s > 0.02) & (s < 0.98)
    clearance = 4 * settings.clearance_m * s * (1 - s)
    assert np.all(swing_z[inner] >= clearance[inner])
    assert swing_z.max() <= settings.max_swing_foot_height_m
    # The old stance foot lifts off, the swing foot comes down, and the impact
    # pushes into the ground inside the friction cone.
    assert model.swing_foot_velocity(q_plus, v_plus)[1] >= settings.min_foot_speed_mps
    touchdown_speed = model.swing_foot_velocity(q_minus, v_minus)[1]
    assert -settings.max_touchdown_speed_mps <= touchdown_speed
    assert touchdown_speed <= -settings.min_foot_speed_mps
    assert impulse[1] > 0
    assert abs(impulse[0]) <= settings.friction_coefficient * impulse[1]
    # Every stored margin is met.
    assert all(m >= 0 for m in dut.margins.values()), dut.margins
    # Cost of transport (66)-(67) and the speed, from this trajectory.
    power = np.maximum(np.sum(x[5:9] * u, axis=0), 0.0)
    hip = np.array([model.hip_position(x[:5, i]) for i in (0, -1)])
    cot = np.trapezoid(power, t) / (model.total_mass * GRAVITY * (hip[1, 0] - hip[0, 0]))
    assert cot == pytest.approx(dut.cost_of_transport, rel=0.02)
    assert (hip[1, 0] - hip[0, 0]) / t[-1] == pytest.approx(dut.speed_mps, rel=1e-6)
    # The hip advances by one step length over the step.
    assert hip[1, 0] - hip[0, 0] == pytest.approx(dut.step_length_m, abs=1e-6)
    if settings.speed_target_mps is not None:
        assert (hip[1, 0] - hip[0, 0]) / t[-1] == pytest.approx(settings.speed_target_mps, abs=1e-3)


def closed_loop_joint_rates(gait, model):
    """Actuated joint rates (4, n) of the full closed loop over one step, from
    the post-impact state to the pre-impact one, with both impact states."""
    _t, x, _control, (_q_minus, v_minus, _q_plus, v_plus, _) = closed_loop_step(gait, model)
    return np.column_stack([v_plus[:4], x[5:9], v_minus[:4]])


@pytest.mark.parametrize("gait", LIBRARY.gaits, ids=GAIT_IDS)
def test_joint_rates_stay_within_the_bound(gait):
    """|q̇_j| ≤ max_joint_rate on the whole orbit, impact states included,
    from the stored coefficients through the ODE-integrated closed loop (no
    rate read from the file but the one compared with), and the same from
    h'(Θ) Θ̇ along the ODE-integrated zero dynamics."""
    model = pinned_model()
    rates = closed_loop_joint_rates(gait, model)
    assert np.abs(rates).max() <= SETTINGS.max_joint_rate_radps
    assert np.abs(rates).max() == pytest.approx(gait.max_joint_rate_radps, abs=0.02)
    hzd = HybridZeroDynamics(gait.constraints, model)
    step = hzd.integrate_step(hzd.impact(gait.fixed_point))
    eta1, theta = step.z
    _q, dq, _ = hzd.configuration(theta)
    k = np.array(
        [float(model.swing_dynamics(_q[:, i], dq[:, i]).D[4] @ dq[:, i]) for i in range(theta.size)]
    )
    dh = gait.constraints.derivatives(theta)[1]
    rates_zd = dh * (eta1 / k)
    np.testing.assert_allclose(rates_zd[:, 0], rates[:, 0], atol=1e-6)
    np.testing.assert_allclose(rates_zd[:, -1], rates[:, -1], atol=1e-6)
    assert np.abs(rates_zd).max() <= SETTINGS.max_joint_rate_radps
    # The knee no longer snaps straight before touchdown (it did at 27-36 rad/s).
    assert abs(rates[3, -1]) <= SETTINGS.max_joint_rate_radps


def test_joint_rate_bound_shapes_the_design_and_is_reported():
    """A tighter bound is met (checked in the closed loop), and an unmet one
    is named among the failing constraints."""
    settings = DesignSettings(max_joint_rate_radps=4.0, max_iterations=100)
    x, problem = design_gait(0.15, settings)
    dut = analyse_gait(problem, x)
    rates = closed_loop_joint_rates(dut, pinned_model())
    assert np.abs(rates).max() <= 4.0
    assert dut.margins["joint_rate_radps"] >= 0
    tight = GaitProblem(0.15, DesignSettings(max_joint_rate_radps=0.5))
    reasons = tight.violations(tight.initial_guess())
    assert any(r.startswith("joint_rate: max joint rate") for r in reasons), reasons


def test_the_shortest_gait_is_one_optimum_shaped_by_the_momentum_floor():
    """The 0.13 m gait (swing knee near 50°, where 0.15-0.20 m have 41°) is
    what the optimizer finds from the symmetric guess and from its
    neighbours' shapes alike; with a lower momentum floor |Θ̇| ≥ 0.6 rad/s it
    rejoins the family, at a lower effort."""

    def design_from(gait, settings=SETTINGS):
        problem = GaitProblem(0.13, settings)
        vc = gait.constraints
        x, problem = design_gait(
            0.13, settings, x0=problem.pack(vc.theta_minus, vc.coefficients[:, 2:])
        )
        return analyse_gait(problem, x), problem.evaluate(x).objective

    def swing_knee_peak_deg(gait):
        hzd = HybridZeroDynamics(gait.constraints)
        theta = gait.constraints.theta_plus + np.linspace(0, 1, 201) * gait.constraints.theta_span
        return np.degrees(hzd.configuration(theta)[0][3].max())

    shipped = LIBRARY.gait(0.13)
    x, problem = design_gait(0.13, SETTINGS)
    cold = problem.evaluate(x).objective
    for neighbour in (0.14, 0.16):
        dut, effort = design_from(LIBRARY.gait(neighbour))
        assert effort == pytest.approx(cold, rel=1e-6)
        assert swing_knee_peak_deg(dut) == pytest.approx(swing_knee_peak_deg(shipped), abs=0.1)
    relaxed, effort = design_from(shipped, dataclasses.replace(SETTINGS, min_theta_rate=0.6))
    assert effort < 0.8 * cold
    assert swing_knee_peak_deg(relaxed) == pytest.approx(
        swing_knee_peak_deg(LIBRARY.gait(0.15)), abs=1.5
    )


@pytest.mark.parametrize("gait", LIBRARY.gaits, ids=GAIT_IDS)
def test_feet_and_step_length_by_the_plant_kinematics(gait):
    model = pinned_model()
    dut = HybridZeroDynamics(gait.constraints, model)
    vc = gait.constraints
    for theta, sign in ((vc.theta_plus, -1.0), (vc.theta_minus, 1.0)):
        q, v = dut.lift(np.array([gait.fixed_point[0], theta]))
        stance, swing = feet_by_plant(model, q, v)
        np.testing.assert_allclose(stance, [0.0, 0.0], atol=1e-12)
        # At s = 0 the old stance foot is sl behind; at s = 1 the swing foot sl ahead.
        assert swing[0] == pytest.approx(sign * gait.step_length_m, abs=1e-6)
        assert swing[1] == pytest.approx(0.0, abs=1e-6)
    # A forward step: the hip passes over the stance foot.
    hip = [
        model.hip_position(dut.configuration(t)[0][:, 0]) for t in (vc.theta_plus, vc.theta_minus)
    ]
    assert hip[0][0] < 0 < hip[1][0]


@pytest.mark.parametrize(
    "gait", LIBRARY.gaits[::3] + PAPER.gaits[::3], ids=GAIT_IDS[::3] + PAPER_IDS[::3]
)
def test_poincare_jacobian_and_eigenvalues(gait):
    dut = HybridZeroDynamics(gait.constraints)
    phi = dut.poincare_jacobian(gait.fixed_point)
    np.testing.assert_allclose(phi, gait.poincare_jacobian, atol=1e-4)
    eig = np.sort(np.abs(np.linalg.eigvals(phi)))[::-1]
    assert np.all(eig < 1.0)
    # With exact constraints the guard is a fixed Θ: |λ| = {δ², 0}.
    assert eig[0] == pytest.approx(gait.momentum_ratio**2, abs=1e-5)
    assert eig[1] < 1e-5
    np.testing.assert_allclose(eig, gait.poincare_eigenvalues_abs, atol=1e-5)


# ---- surfaces ------------------------------------------------------------------
@pytest.mark.parametrize(
    "library, gait",
    [(LIBRARY, g) for g in LIBRARY.gaits] + [(PAPER, g) for g in PAPER.gaits],
    ids=BOTH_IDS,
)
def test_surfaces_reproduce_each_gait(library, gait):
    dut = library.surfaces
    vc = gait.constraints
    theta = np.linspace(vc.theta_plus, vc.theta_minus, 301)
    error = np.abs(dut.q_d(theta, gait.step_length_m) - vc.q_b(theta))
    assert error.max() <= dut.max_error_rad + 1e-12
    assert np.all(error.max(axis=1) <= dut.max_error_per_joint_rad + 1e-12)
    tol = dut.max_theta_range_error_rad + 1e-12
    assert abs(dut.theta_plus(gait.step_length_m) - vc.theta_plus) <= tol
    assert abs(dut.theta_minus(gait.step_length_m) - vc.theta_minus) <= tol


def test_surface_derivatives_in_theta():
    dut = LIBRARY.surfaces
    theta = np.linspace(1.3, 1.8, 11)[:, None]
    sl = np.linspace(0.13, 0.2, 4)[None, :]
    assert dut.q_d(theta, sl).shape == (4, 11, 4)
    h = 1e-5
    fd = (dut.q_d(theta + h, sl) - dut.q_d(theta - h, sl)) / (2 * h)
    np.testing.assert_allclose(dut.dq_d(theta, sl), fd, atol=1e-6)
    fd2 = (dut.dq_d(theta + h, sl) - dut.dq_d(theta - h, sl)) / (2 * h)
    np.testing.assert_allclose(dut.ddq_d(theta, sl), fd2, atol=1e-5)
    assert dut.max_error_rad < 0.05


def test_the_paper_library_walks_at_the_paper_speed_between_its_gaits_too():
    """The robot tracks the surfaces, not the gaits: the zero dynamics of the
    paper library's surfaces halfway between two gaits, ODE-integrated to
    their own periodic orbit, walk at 0.42 m/s too (the 5x5 fit of the same
    gaits walked at 0.43 m/s there, and at 0.38-0.47 m/s across the range)."""
    assert PAPER_SETTINGS.speed_target_mps == 0.42
    assert all(g.speed_mps == pytest.approx(0.42, abs=1e-3) for g in PAPER.gaits)
    sl = 0.145
    dut = HybridZeroDynamics(SurfaceConstraints(PAPER.surfaces, sl))
    z_minus = dut.fixed_point(eta1_guess=PAPER.gait(0.14).fixed_point[0])
    step = dut.integrate_step(dut.impact(z_minus))
    np.testing.assert_allclose(step.z_minus, z_minus, atol=1e-6)
    q_start, q_end = (dut.configuration(theta)[0][:, 0] for theta in step.z[1][[0, -1]])
    advance = dut.model.hip_position(q_end)[0] - dut.model.hip_position(q_start)[0]
    assert advance == pytest.approx(sl, abs=2e-3)
    assert advance / step.duration_s == pytest.approx(0.42, rel=0.01)


# ---- the file and the commands -------------------------------------------------
def test_library_file_is_small_versioned_and_checked(tmp_path):
    assert library_path("efficient").stat().st_size < 200_000
    data = json.loads(library_path("efficient").read_text())
    assert data["format_version"] == FORMAT_VERSION
    data["format_version"] = FORMAT_VERSION + 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(GaitLibraryError, match="format"):
        read_library(bad)
    steps = [g.step_length_m for g in LIBRARY.gaits]
    np.testing.assert_allclose(steps, np.arange(0.13, 0.2001, 0.01), atol=1e-9)


def test_gaits_json_lists_every_gait(capsys):
    assert run_command(["gaits", "--json"]) == 0
    dut = json.loads(capsys.readouterr().out)
    assert len(dut) == len(LIBRARY.gaits)
    keys = {
        "step_length_m",
        "period_s",
        "speed_mps",
        "max_torque_Nm",
        "max_joint_rate_radps",
        "min_normal_force_N",
        "max_friction_ratio",
        "cost_of_transport",
        "poincare_eigenvalues_abs",
        "bezier",
    }
    for item in dut:
        assert keys <= item.keys()
        coefficients = np.array(item["bezier"]["coefficients"])
        assert coefficients.shape == (4, SETTINGS.degree + 1)
        assert item["bezier"]["theta_plus"] > item["bezier"]["theta_minus"]
        assert all(0 <= lam < 1 for lam in item["poincare_eigenvalues_abs"])
        assert 0 < item["max_joint_rate_radps"] <= SETTINGS.max_joint_rate_radps


def test_gaits_plot_draws_three_figures(tmp_path):
    assert run_command(["gaits", "--plot", str(tmp_path)]) == 0
    dut = sorted(p.name for p in tmp_path.iterdir())
    assert dut == [
        "gait_joint_trajectories.png",
        "gait_surfaces.png",
        "zero_dynamics_phase_portrait.png",
    ]
    assert all((tmp_path / name).stat().st_size > 10_000 for name in dut)


@pytest.mark.parametrize(
    "argv, failing",
    [
        (["--step-lengths", "0.40"], ("liftoff", "swing_clearance", "torque")),
        (["--step-lengths", "0.40", "--friction", "0.05"], ("friction",)),
    ],
    ids=["sl=0.40", "sl=0.40,mu=0.05"],
)
def test_infeasible_request_names_its_constraints_and_writes_nothing(tmp_path, argv, failing):
    output = tmp_path / "library.json"
    with pytest.raises(InfeasibleGaitError) as dut:
        run_command(["design-gaits", "--output", str(output), *argv])
    message = str(dut.value)
    assert "0.400 m" in message
    assert any(f"{name}:" in message for name in failing), message
    assert not output.exists()


def test_low_friction_alone_is_infeasible():
    """μ = 0.05 has no gait that keeps the momentum floor over mid-stance
    (DesignSettings.min_theta_rate): the request is refused."""
    settings = DesignSettings(friction_coefficient=0.05, max_iterations=100)
    with pytest.raises(InfeasibleGaitError, match="no gait with step length 0.150 m"):
        design_gait(0.15, settings)


def test_regeneration_reproduces_the_shipped_library(tmp_path):
    """`saurian design-gaits` from scratch gives the shipped gaits again, by
    what a gait is: every constraint met, the same period, speed, effort,
    fixed point and |λ(Φ)|. A nonlinear optimiser's answer is not the same to
    the last digits on another CPU (its coefficients move by a few 1e-6 between
    an Intel and an AMD machine), so they are compared within 1e-4 rad, far
    inside what moves a figure of the gait.

    (Its wall time is the benchmark: the command prints it.)"""
    output = tmp_path / "library.json"
    run_command(["design-gaits", "--output", str(output)])
    fresh, shipped = read_library(output), read_library("efficient")
    assert [g.step_length_m for g in fresh.gaits] == [g.step_length_m for g in shipped.gaits]
    for a, b in zip(fresh.gaits, shipped.gaits):
        assert min(a.margins.values()) >= -1e-7, a.margins
        assert a.margins.keys() == b.margins.keys()
        for name in ("period_s", "speed_mps", "cost_of_transport", "max_torque_Nm"):
            assert getattr(a, name) == pytest.approx(getattr(b, name), rel=1e-3), name
        np.testing.assert_allclose(a.fixed_point, b.fixed_point, rtol=1e-3)
        np.testing.assert_allclose(
            a.poincare_eigenvalues_abs, b.poincare_eigenvalues_abs, atol=1e-3
        )
        np.testing.assert_allclose(
            a.constraints.coefficients, b.constraints.coefficients, atol=1e-4
        )
    np.testing.assert_allclose(
        fresh.surfaces.coefficients, shipped.surfaces.coefficients, atol=1e-4
    )


def test_a_speed_out_of_reach_whose_free_gait_cannot_be_pinned_says_so(monkeypatch):
    """closest_speed: the target fails, the free gait (0.30 m/s) solves, and
    pinning the speed at 0.30 m/s fails too: one error naming both."""
    from saurian_drake.gaits import design

    class Free:
        def evaluate(self, x):
            return argparse.Namespace(details={"speed": 0.30})

    def fake_design(step_length_m, settings, x0=None):
        if settings.speed_target_mps is None:
            return np.zeros(3), Free()
        raise InfeasibleGaitError(f"speed {settings.speed_target_mps} m/s: KKT failure")

    monkeypatch.setattr(design, "design_gait", fake_design)
    settings = design.DesignSettings(speed_target_mps=0.42)
    with pytest.raises(InfeasibleGaitError) as raised:
        design.closest_speed(0.15, settings)
    message = str(raised.value)
    assert "0.420 m/s is out of reach (speed 0.42 m/s" in message
    assert "free gait's 0.300 m/s failed as a target" in message
