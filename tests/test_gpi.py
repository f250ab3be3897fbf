"""The GPI compensator and one GPI tick, alone."""

import numpy as np
import pytest

from saurian_drake.model import kernels
from saurian_drake.model.dynamics import pinned_model, pinned_state
from saurian_drake.model.pinned import pinned_mass_gravity
from saurian_drake.systems.control.gpi import (
    COMPENSATOR_ROWS,
    DEFAULT_ROOTS,
    gpi_advance,
    gpi_command,
    gpi_design,
    gpi_gains,
    gpi_torques,
    loop_poles,
)

# The paper's continuous gains, run by forward Euler (`gpi_design`'s "continuous").
EULER = gpi_design(DEFAULT_ROOTS, 1e-3, 0.0, "continuous")


def test_gains_place_the_roots_of_the_dominant_polynomial():
    k = gpi_gains(DEFAULT_ROOTS)
    np.testing.assert_allclose(
        np.sort(np.roots(np.r_[1.0, k]).real), np.sort(DEFAULT_ROOTS), rtol=1e-6
    )


def test_closed_loop_on_a_double_integrator_has_the_chosen_roots():
    """State [e, ė, ê̇, ∫e, ∫∫e, ∫∫∫e, ∫∫∫∫e] of ë = e_u: roots plus one zero."""
    k = gpi_gains(DEFAULT_ROOTS)
    A = np.zeros((7, 7))
    e_u = -np.array([k[1], 0, k[0], k[2], k[3], k[4], k[5]])
    A[0, 1] = 1
    A[1] = e_u
    A[2] = e_u
    A[3, 0] = A[4, 3] = A[5, 4] = A[6, 5] = 1
    eig = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(eig, np.sort(np.r_[DEFAULT_ROOTS, 0.0]), atol=1e-4)


@pytest.mark.parametrize("period_s", [1e-3, 2e-4])
def test_ramp_disturbance_is_rejected_without_velocity_measurement(period_s):
    h = period_s
    design = gpi_design(DEFAULT_ROOTS, h, 0.0)
    e, e_dot = 0.1, 0.5  # initial error and error rate (never measured)
    state = np.zeros((COMPENSATOR_ROWS, 1))
    history = []
    for i in range(int(1.0 / h)):
        t = i * h
        e_u = gpi_command(design, state, np.array([e]))
        gpi_advance(design, state, np.array([e]), e_u, True, h)
        # The plant ë = e_u + γ with a ramp γ = 3 + 20 t, exact over the step
        # (its mean over the step is γ at mid-step).
        acc = e_u[0] + 3.0 + 20.0 * (t + h / 2)
        e, e_dot = e + e_dot * h + acc * h * h / 2, e_dot + acc * h
        history.append(e)
    assert abs(history[-1]) < 1e-5
    assert max(abs(x) for x in history[: int(0.05 / h)]) > 0.05  # it had to work
    # Decay at the dominant rate: after 0.3 s the error is tiny already.
    assert abs(history[int(0.3 / h)]) < 1e-3


@pytest.mark.parametrize("scale", [1.0, 0.5])
@pytest.mark.parametrize("delay_periods", [0.0, 1.0, 1.125, 2.0])
def test_the_sampled_loop_has_the_designed_poles(scale, delay_periods):
    """The sampled design's loop (`gpi.loop_poles`: the compiled compensator
    on the exactly integrated chain ë = c), with its delay (none, a plant step of the
    period as in the simulation, the physical robot's 0.125 ms plant step and
    a period of sensing, two periods as on real drives), has its poles at
    e^{s_i T}, within 2 % of each root; the paper's gains run by forward Euler
    do not (with the delay, poles 15 % and more off, some complex)."""
    T = 1e-3
    roots = scale * np.array(DEFAULT_ROOTS)
    sampled = gpi_design(roots, T, delay_periods * T)
    poles = loop_poles(sampled, T, delay_periods * T)
    assert len(poles) == 6
    np.testing.assert_allclose(poles.imag, 0.0, atol=1e-6 * abs(roots).max())
    assert np.all(np.abs(np.sort(poles.real) - np.sort(roots)) <= 0.02 * np.abs(np.sort(roots)))
    euler = gpi_design(roots, T, 0.0, "continuous")
    poles = loop_poles(euler, T, delay_periods * T)
    if delay_periods > 0:
        assert len(poles) == 6
        assert np.abs(poles.imag).max() > 0.1 * abs(roots).min()
    nearest = [np.min(np.abs(p - roots)) / abs(roots[np.argmin(np.abs(p - roots))])
               for p in poles]  # fmt: skip
    assert max(nearest) > 0.15


# References that do not move with Θ: no Θ̈ term.
NO_THETA = (np.zeros(4), 0.0)


def _internal_model(y, stance=0):
    terms = np.empty(kernels.TERMS_SIZE)
    kernels.load_kernels().mass_terms(y[:7], kernels.parameter_vector(), terms)
    return pinned_mass_gravity(terms, stance)


def test_saturation_clamps_and_freezes_the_error_integrals():
    y = np.zeros(14)
    y[3:7] = [-0.2, 0.2, 0.1, 0.3]
    joints = y[3:7]
    compensator = np.zeros((COMPENSATOR_ROWS, 4))
    D, G = _internal_model(y)
    q_d = joints + np.array([0.5, 0, 0, 0])  # a large error on h_stance
    # A loop delay of half a period: the command acts over the second half.
    design = gpi_design(DEFAULT_ROOTS, 1e-3, 0.5e-3)
    u, _ = gpi_torques(design, 1e-3, 5.0, compensator, joints, q_d,
                       np.zeros(4), np.zeros(4), NO_THETA, D, G)  # fmt: skip
    assert np.all(np.abs(u) <= 5.0 + 1e-12)
    assert u[0] == pytest.approx(5.0)  # the error drives h_stance to its limit
    assert np.all(compensator[1:5] == 0)  # saturated: iterated integrals frozen
    # The reconstructor integrated the realised input, which the model maps
    # back to the clamped torques, and holds it as the latest command.
    assert np.any(compensator[0] != 0)
    kappa = D[:4, :4] - np.outer(D[:4, 4], D[4, :4]) / D[4, 4]
    w = G[:4] - D[:4, 4] * G[4] / D[4, 4]
    np.testing.assert_allclose(kappa @ compensator[5] + w, u, atol=1e-9)
    np.testing.assert_allclose(compensator[0], 0.5e-3 * compensator[5], rtol=1e-12)


@pytest.mark.parametrize("stance", [0, 1])
def test_zero_error_gives_the_models_holding_torque(stance):
    """With q = q_d and q̈_d = 0, q̈_b = 0 under the pinned model's dynamics."""
    y = np.zeros(14)
    y[2:7] = [0.1, -0.2, 0.2, 0.1, 0.3]
    q_s, _ = pinned_state(y, stance)
    D, G = _internal_model(y, stance)
    u, _ = gpi_torques(EULER, 1e-3, 5.0, np.zeros((COMPENSATOR_ROWS, 4)), q_s[:4],
                       q_s[:4], np.zeros(4), np.zeros(4), NO_THETA, D, G)  # fmt: skip
    d = pinned_model().swing_dynamics(q_s, np.zeros(5))
    np.testing.assert_allclose(d.acceleration(u)[:4], 0, atol=1e-9)


@pytest.mark.parametrize("stance", [0, 1])
def test_whole_feed_forward_leaves_the_designed_error_dynamics(stance):
    """References that move with Θ, the robot at rest (C_v = 0, so the internal
    model D q̈ + G = B u is the plant): the error's acceleration is the GPI's
    command, ë = e_u of eq. (22), with Θ̈ solved with the feedback
    linearization; dropping the Θ̈ term would not give it."""
    from saurian_drake.model.pinned import theta_acceleration, theta_joint_acceleration

    rng = np.random.default_rng(stance)
    design = gpi_design(DEFAULT_ROOTS, 1e-3, 1e-3)
    module, p = kernels.load_kernels(), kernels.parameter_vector()
    model = pinned_model()
    for _ in range(5):
        y = np.zeros(14)
        y[2:7] = rng.uniform(-0.4, 0.4, 5)
        D, G = _internal_model(y, stance)
        terms = np.empty(kernels.TERMS_SIZE)
        module.mass_terms(y[:7], p, terms)
        bias = np.empty(kernels.BIAS_SIZE)
        module.bias_terms(y[:7], y[7:], p, bias)
        q_s, v_s = pinned_state(y, stance)
        compensator = np.zeros((COMPENSATOR_ROWS, 4))
        compensator[0] = rng.normal(size=4) * 1e-2  # ê̇ (rad/s)
        compensator[5] = rng.normal(size=4)  # the latest command (rad/s²)
        q_d = q_s[:4] + rng.normal(size=4) * 1e-4
        a_d, theta_gain = rng.normal(size=4), rng.normal(size=4) * 0.5
        e_u = gpi_command(design, compensator, q_s[:4] - q_d)
        row = theta_joint_acceleration(terms, bias, stance, y[7:], D, G)
        g, r = theta_acceleration(terms, bias, stance, y[7:])
        for gain in (theta_gain, np.zeros(4)):
            u, theta_ddot = gpi_torques(design, 1e-3, 1e3, compensator.copy(), q_s[:4], q_d,
                                        a_d, gain, row, D, G)  # fmt: skip
            a_s = model.swing_dynamics(q_s, v_s).acceleration(u)
            assert theta_ddot == pytest.approx(g @ a_s + r, rel=1e-9, abs=1e-9)
        error_acceleration = a_s[:4] - (a_d + theta_gain * (g @ a_s + r))
        assert np.abs(error_acceleration - e_u).max() > 1e-2  # without the Θ̈ term
        u, _ = gpi_torques(design, 1e-3, 1e3, compensator.copy(), q_s[:4], q_d, a_d,
                           theta_gain, row, D, G)  # fmt: skip
        a_s = model.swing_dynamics(q_s, v_s).acceleration(u)
        error_acceleration = a_s[:4] - (a_d + theta_gain * (g @ a_s + r))
        np.testing.assert_allclose(error_acceleration, e_u, atol=1e-9)


def test_a_reversed_command_is_capped_for_the_dwell_then_released():
    """`shape_reversals`: the first sign of a joint is its own (no reversal),
    a change of sign holds the magnitude at the cap for the dwell only, and
    commands that keep their sign pass unchanged."""
    from saurian_drake.systems.control.compound import shape_reversals

    signs, times = np.zeros(4), np.zeros(4)
    dut = np.array([1.0, -2.0, 0.5, 3.0])
    shape_reversals(dut, 0, 0.0, signs, times, 0.2, 0.02)
    np.testing.assert_array_equal(dut, [1.0, -2.0, 0.5, 3.0])
    # Hip of role 0 and knee of role 3 reverse at t = 0.1 s.
    for t, expected in [(0.1, -0.2), (0.119, -0.2), (0.121, -1.5)]:
        dut = np.array([-1.5, -2.0, 0.5, -1.5])
        shape_reversals(dut, 0, t, signs, times, 0.2, 0.02)
        np.testing.assert_allclose(dut, [expected, -2.0, 0.5, expected])
    # With the right leg in support the roles swap the legs' pairs: role 1
    # is the left hip (station 0), negative since 0.1 s, now positive: a
    # reversal; the others keep their stations' signs.
    dut = np.array([-2.0, 1.0, -0.5, 0.5])
    shape_reversals(dut, 1, 0.13, signs, times, 0.2, 0.02)
    np.testing.assert_allclose(dut, [-2.0, 0.2, -0.5, 0.5])


def test_saurian_poles_gives_each_worlds_delay_and_the_designed_poles(capsys):
    """`saurian poles` on a CAN scenario: its station's loop delay is two
    periods, its simulation's one, and the sampled design at each has the
    scenario's roots as its poles; forward Euler and a period of delay more
    or less than designed do not."""
    import json

    from saurian_drake.cli import main
    from saurian_drake.model.resources import scenario_path

    assert main(["poles", str(scenario_path("hil_realtime.yaml")), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    delays = {r["world"]: r["delay_s"] for r in rows if r["design"] == "continuous"}
    assert delays == {"station": pytest.approx(2e-3), "simulated": pytest.approx(1e-3)}
    for row in rows:
        matched = row["design"] == "sampled" and row["delay_s"] == row["designed_delay_s"]
        if matched:
            assert row["worst_root_error"] < 0.02
        else:
            assert row["worst_root_error"] > 0.15
