"""The TrajectoryGenerator and ImpactDetector LeafSystems, each alone."""

import numpy as np
import pytest

from saurian_drake.control.impact import ImpactDetector
from saurian_drake.control.trajectory import SurfaceJet, blend
from saurian_drake.dynamics import pinned_model


def test_blend_boundary_conditions_of_eq_64():
    b0, db0, _ = blend(0.0)
    b1, db1, _ = blend(1.0 - 1e-12)
    assert (b0, db0) == (1.0, 0.0)
    assert abs(b1) < 1e-9 and abs(db1) < 1e-9
    h = 1e-6
    for t in (0.2, 0.5, 0.8):
        assert blend(t)[1] == pytest.approx((blend(t + h)[0] - blend(t - h)[0]) / (2 * h), rel=1e-6)
        assert blend(t)[2] == pytest.approx((blend(t + h)[1] - blend(t - h)[1]) / (2 * h), abs=1e-6)
    assert blend(1.5) == (0.0, 0.0, 0.0)


class _Surfaces:
    """A stand-in with the fields of gaits.library.GaitSurfaces."""

    def __init__(self, seed=1):
        rng = np.random.default_rng(seed)
        self.coefficients = rng.normal(size=(4, 5, 5)) * 0.1
        self.theta_center, self.theta_scale = 1.57, 0.3
        self.step_center, self.step_scale = 0.165, 0.035
        self.theta_plus_coefficients = np.array([1.78, 0.02])
        self.theta_minus_coefficients = np.array([1.36, -0.02])

    def value(self, theta, sl):
        from numpy.polynomial import polynomial

        x = (theta - self.theta_center) / self.theta_scale
        y = (sl - self.step_center) / self.step_scale
        return np.array([polynomial.polyval2d(x, y, c) for c in self.coefficients])


def test_surface_jet_partials_match_finite_differences():
    surfaces = _Surfaces()
    dut = SurfaceJet(surfaces)
    theta, sl, h = 1.62, 0.151, 1e-5
    q, q_t, q_tt, q_s, q_ss, q_ts = dut(theta, sl)
    f = surfaces.value
    np.testing.assert_allclose(q, f(theta, sl), atol=1e-12)
    np.testing.assert_allclose(
        q_t, (f(theta + h, sl) - f(theta - h, sl)) / (2 * h), rtol=1e-6, atol=1e-8
    )
    np.testing.assert_allclose(
        q_tt, (f(theta + h, sl) - 2 * q + f(theta - h, sl)) / h**2, rtol=1e-3, atol=1e-4
    )
    np.testing.assert_allclose(
        q_s, (f(theta, sl + h) - f(theta, sl - h)) / (2 * h), rtol=1e-6, atol=1e-8
    )
    np.testing.assert_allclose(
        q_ss, (f(theta, sl + h) - 2 * q + f(theta, sl - h)) / h**2, rtol=1e-3, atol=1e-2
    )
    mixed = (
        f(theta + h, sl + h) - f(theta + h, sl - h) - f(theta - h, sl + h) + f(theta - h, sl - h)
    ) / (4 * h * h)
    np.testing.assert_allclose(q_ts, mixed, rtol=1e-3, atol=1e-3)


def _detector_context(dut, *, t, swing_ahead, swing_force, stance=0):
    """A state with the left foot in support and the right foot ahead or behind."""
    context = dut.CreateDefaultContext()
    context.SetTime(t)
    sign = 1.0 if swing_ahead else -1.0
    q_s = np.array([0.25 * sign, -0.25 * sign, 0.05, 0.05, 0.0])
    q, v = pinned_model().full_state(q_s, np.zeros(5), stance=stance)
    dut.GetInputPort("measured_state").FixValue(context, np.r_[q, v])
    forces = np.zeros(4)
    forces[2 * (1 - stance) + 1] = swing_force
    dut.GetInputPort("contact_forces").FixValue(context, forces)
    return context


@pytest.mark.parametrize(
    "t, ahead, force, exchanged",
    [
        (0.3, True, 20.0, True),  # lands ahead, after the minimum swing time
        (0.05, True, 20.0, False),  # chatter right after the last exchange
        (0.3, False, 20.0, False),  # scuffing behind the stance foot
        (0.3, True, 1.0, False),  # a graze below the force threshold
    ],
)
def test_detector_exchanges_only_on_a_real_landing(t, ahead, force, exchanged):
    dut = ImpactDetector()
    context = _detector_context(dut, t=t, swing_ahead=ahead, swing_force=force)
    phase = dut.GetOutputPort("gait_phase").Eval(context)
    assert phase[0] == (1.0 if exchanged else 0.0)
    assert phase[2] == (1.0 if exchanged else 0.0)
    # The update latches the same decision (no double flip), and records it.
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_array_equal(dut.GetOutputPort("gait_phase").Eval(context), phase)
    if exchanged:
        last = dut.GetOutputPort("last_step").Eval(context)
        assert last[0] == pytest.approx(t) and last[4] == pytest.approx(t)
        expected = pinned_model().swing_foot_position([0.25, -0.25, 0.05, 0.05, 0.0])[0]
        assert last[3] == pytest.approx(expected, abs=1e-12) and expected > 0.1


def test_detector_by_kinematics_without_foot_forces():
    dut = ImpactDetector()
    context = dut.CreateDefaultContext()
    context.SetTime(0.3)
    q_s = np.array([0.25, -0.25, 0.05, 0.05, 0.0])  # right foot ahead, on the ground
    v_s = np.array([0.0, 0.0, 0.0, 0.0, 1.0])  # pitching forward: the foot ahead goes down
    q, v = pinned_model().full_state(q_s, v_s)
    dut.GetInputPort("measured_state").FixValue(context, np.r_[q, v])
    assert dut.GetOutputPort("gait_phase").Eval(context)[0] == 1.0


def _pitch_for(joints, theta):
    """The torso pitch that puts the posture `joints` at Θ = theta."""
    from scipy.optimize import brentq

    model = pinned_model()
    return brentq(lambda p: model.theta(np.r_[joints, p]) - theta, -1.2, 1.2)


def _generator_at(dut, theta, theta_rate=-1.0, t=1.0):
    """The generator's context with the left leg in support at Θ = theta.

    The joints are those of an arbitrary posture; the torso pitch turns the
    whole robot about the stance foot until Θ is as asked. t is past the
    blend, so the references are the surfaces' (or their continuation).
    """
    model = pinned_model()
    joints = np.array([-0.4, 0.1, 0.2, 0.3])
    q_s = np.r_[joints, _pitch_for(joints, theta)]
    _, rate = model.theta_rate(q_s, np.r_[0, 0, 0, 0, 1.0])
    v_s = np.r_[0, 0, 0, 0, theta_rate / rate]
    context = dut.CreateDefaultContext()
    context.SetTime(t)
    q, v = model.full_state(q_s, v_s)
    dut.GetInputPort("measured_state").FixValue(context, np.r_[q, v])
    dut.GetInputPort("gait_phase").FixValue(context, [0.0, 0.0, 0.0])
    dut.GetInputPort("step_length").FixValue(context, [0.15])
    return context, model.theta_rate(q_s, v_s)


def test_generator_follows_the_surfaces_then_reaches_on_past_theta_minus():
    from saurian_drake.control.trajectory import TrajectoryConfig, TrajectoryGenerator
    from saurian_drake.gaits.library import load_library

    library = load_library()
    jet = SurfaceJet(library.surfaces)
    config = TrajectoryConfig(extend_rad=0.1)
    dut = TrajectoryGenerator(library, config=config, initial_step_length_m=0.15)
    lo, hi = jet.theta_range(0.15)
    port = dut.GetOutputPort("references")
    # Inside the range: the surfaces, with q̇_d = ∂q/∂Θ Θ̇.
    context, (theta, rate) = _generator_at(dut, 0.5 * (lo + hi))
    q, dq, *_ = jet(theta, 0.15)
    ref = port.Eval(context)
    np.testing.assert_allclose(ref[:4], q, atol=1e-9)
    np.testing.assert_allclose(ref[4:8], dq * rate, atol=1e-9)
    # 0.05 rad past Θ⁻ (no touchdown yet): on along the tangent at Θ⁻, so the
    # swing foot keeps going down and forward instead of hanging.
    context, (theta, rate) = _generator_at(dut, lo - 0.05)
    q, dq, *_ = jet(lo, 0.15)
    ref = port.Eval(context)
    np.testing.assert_allclose(ref[:4], q + dq * (theta - lo), atol=1e-9)
    np.testing.assert_allclose(ref[4:8], dq * rate, atol=1e-9)
    np.testing.assert_allclose(ref[8:], 0.0, atol=1e-9)
    at_end, past = (
        pinned_model().swing_foot_position(np.r_[joints, _pitch_for(joints, th)])
        for joints, th in ((q, lo), (ref[:4], theta))
    )
    assert past[1] < at_end[1] - 1e-3 and past[0] > at_end[0]  # lower, further ahead
    # Beyond extend_rad: the posture at the end of the extension, held still.
    context, _ = _generator_at(dut, lo - 0.15)
    ref = port.Eval(context)
    np.testing.assert_allclose(ref[:4], q - dq * 0.1, atol=1e-9)
    np.testing.assert_allclose(ref[4:], 0.0, atol=1e-9)
    # Before Θ⁺: the posture at Θ⁺, held still.
    context, _ = _generator_at(dut, hi + 0.05)
    ref = port.Eval(context)
    np.testing.assert_allclose(ref[:4], jet.value(hi, 0.15), atol=1e-9)
    np.testing.assert_allclose(ref[4:], 0.0, atol=1e-9)
