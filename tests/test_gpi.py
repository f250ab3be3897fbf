"""The GPI compensator alone, then the GpiController LeafSystem."""

import numpy as np
import pytest

from saurian_drake.control.gpi import DEFAULT_ROOTS, GpiController, GpiLaw, gpi_gains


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
    dut = GpiLaw(DEFAULT_ROOTS, period_s)
    h = period_s
    e, e_dot = 0.1, 0.5  # initial error and error rate (never measured)
    state = np.zeros(5)
    history = []
    for i in range(int(1.0 / h)):
        t = i * h
        e_u = dut.command(state, e)
        state = dut.advance(state, e, e_u)
        # The plant ë = e_u + γ with a ramp γ = 3 + 20 t, exact over the step
        # (its mean over the step is γ at mid-step).
        acc = e_u + 3.0 + 20.0 * (t + h / 2)
        e, e_dot = e + e_dot * h + acc * h * h / 2, e_dot + acc * h
        history.append(e)
    assert abs(history[-1]) < 1e-5
    assert max(abs(x) for x in history[: int(0.05 / h)]) > 0.05  # it had to work
    # Decay at the dominant rate: after 0.3 s the error is tiny already.
    assert abs(history[int(0.3 / h)]) < 1e-3


def test_controller_ports_and_saturation():
    dut = GpiController()
    assert dut.GetInputPort("measured_state").size() == 14
    assert dut.GetInputPort("references").size() == 12
    assert dut.GetInputPort("gait_phase").size() == 3
    assert dut.GetOutputPort("actuation").size() == 4
    context = dut.CreateDefaultContext()
    y = np.zeros(14)
    y[3:7] = [-0.2, 0.2, 0.1, 0.3]
    dut.GetInputPort("measured_state").FixValue(context, y)
    refs = np.zeros(12)
    refs[:4] = y[3:7] + np.array([0.5, 0, 0, 0])  # a large error on h_l
    dut.GetInputPort("references").FixValue(context, refs)
    dut.GetInputPort("gait_phase").FixValue(context, [0.0, 0.0, 0.0])
    state = dut.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(state)
    u = dut.GetOutputPort("actuation").Eval(context)
    assert np.all(np.abs(u) <= 5.0 + 1e-12)
    assert u[0] == pytest.approx(5.0)  # the error drives h_l to its limit
    # Saturated: iterated integrals frozen.
    assert np.all(state.get_vector().value()[4:20] == 0)


def test_controller_holds_gravity_with_zero_error():
    """With q = q_d and q̈_d = 0, u is the model's static holding torque."""
    dut = GpiController()
    context = dut.CreateDefaultContext()
    y = np.zeros(14)
    y[2:7] = [0.1, -0.2, 0.2, 0.1, 0.3]
    refs = np.zeros(12)
    refs[:4] = y[3:7]
    dut.GetInputPort("measured_state").FixValue(context, y)
    dut.GetInputPort("references").FixValue(context, refs)
    dut.GetInputPort("gait_phase").FixValue(context, [0.0, 0.0, 0.0])
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    u = dut.GetOutputPort("actuation").Eval(context)
    # Check against the pinned model: D q̈ + G = B u with q̈_b = 0 and q̈_T free.
    from saurian_drake.dynamics import pinned_model

    d = pinned_model().swing_dynamics(np.r_[y[3:7], y[2]], np.zeros(5))
    acc = d.acceleration(u)
    np.testing.assert_allclose(acc[:4], 0, atol=1e-9)
