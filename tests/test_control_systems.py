"""The compound controller's blocks alone (detector, generator), then one tick."""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from saurian_drake.gaits.library import load_library
from saurian_drake.model import kernels
from saurian_drake.model.dynamics import pinned_model
from saurian_drake.model.jit import as_record
from saurian_drake.model.robot import load_robot
from saurian_drake.systems.contact import ContactSensing
from saurian_drake.systems.control import compound
from saurian_drake.systems.control.compound import CompoundController
from saurian_drake.systems.control.gpi import gpi_design
from saurian_drake.systems.control.impact import ImpactDetectorConfig, landed
from saurian_drake.systems.control.trajectory import (
    SurfaceArrays,
    TrajectoryConfig,
    blend,
    references,
    reset_step_length,
    surface_jet,
    surface_value,
    theta_range,
)


def _terms(y):
    terms = np.empty(kernels.TERMS_SIZE)
    kernels.load_kernels().mass_terms(np.asarray(y[:7], float), kernels.parameter_vector(), terms)
    return terms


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
        self.step_length_range_m = (0.13, 0.20)

    def value(self, theta, sl):
        from numpy.polynomial import polynomial

        x = (theta - self.theta_center) / self.theta_scale
        y = (sl - self.step_center) / self.step_scale
        return np.array([polynomial.polyval2d(x, y, c) for c in self.coefficients])


def test_surface_jet_partials_match_finite_differences():
    surfaces = _Surfaces()
    s = SurfaceArrays.from_surfaces(surfaces)
    theta, sl, h = 1.62, 0.151, 1e-5
    q, q_t, q_tt, q_s, q_ss, q_ts = surface_jet(s.coefficients, s.scales, theta, sl)
    f = surfaces.value
    np.testing.assert_allclose(q, f(theta, sl), atol=1e-12)
    np.testing.assert_allclose(surface_value(s.coefficients, s.scales, theta, sl), q, atol=1e-14)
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


@pytest.mark.parametrize("seed", range(5))
def test_reset_law_is_scipys_bounded_minimisation(seed):
    """The compiled Brent search returns what scipy's does, to its tolerance."""
    library = load_library()
    s = SurfaceArrays.from_surfaces(library.surfaces)
    rng = np.random.default_rng(seed)
    sl_true = rng.uniform(0.13, 0.20)
    lo, hi = theta_range(s.theta_range, s.scales, sl_true)
    theta_plus = rng.uniform(lo, hi)
    q_b = surface_value(s.coefficients, s.scales, theta_plus, sl_true) + rng.normal(0, 0.01, 4)

    def error(sl):
        lo, hi = theta_range(s.theta_range, s.scales, sl)
        d = surface_value(s.coefficients, s.scales, np.clip(theta_plus, lo, hi), sl) - q_b
        return float(d @ d)

    expected = minimize_scalar(error, bounds=library.surfaces.step_length_range_m,
                               method="bounded", options={"xatol": 1e-5}).x  # fmt: skip
    dut = reset_step_length(s.coefficients, s.scales, s.theta_range, theta_plus, q_b)
    assert dut == pytest.approx(expected, abs=1e-12)


def _landing_state(swing_ahead, stance=0, v_s=np.zeros(5)):
    sign = 1.0 if swing_ahead else -1.0
    q_s = np.array([0.25 * sign, -0.25 * sign, 0.05, 0.05, 0.0])
    q, v = pinned_model().full_state(q_s, v_s, stance=stance)
    return np.r_[q, v]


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
    y = _landing_state(ahead)
    forces = np.zeros(4)
    forces[3] = force  # the right (swing) foot's normal force
    config = as_record(ImpactDetectorConfig())
    dut, step = landed(config, t, 0.0, 0, _terms(y), y, forces, True)
    assert dut == exchanged
    if t > 0.12:
        expected = pinned_model().swing_foot_position([0.25 * (1 if ahead else -1),
                                                       -0.25 * (1 if ahead else -1),
                                                       0.05, 0.05, 0.0])[0]  # fmt: skip
        assert step == pytest.approx(expected, abs=1e-12)


def test_detector_by_kinematics_without_foot_forces():
    # Right foot ahead on the ground, pitching forward: the foot goes down.
    y = _landing_state(True, v_s=np.array([0.0, 0.0, 0.0, 0.0, 1.0]))
    config = as_record(ImpactDetectorConfig())
    assert landed(config, 0.3, 0.0, 0, _terms(y), y, np.full(4, np.nan), False)[0]
    y = _landing_state(True, v_s=np.array([0.0, 0.0, 0.0, 0.0, -1.0]))  # foot going up
    assert not landed(config, 0.3, 0.0, 0, _terms(y), y, np.full(4, np.nan), False)[0]


def test_generator_follows_the_surfaces_then_reaches_on_past_theta_minus():
    library = load_library()
    s = SurfaceArrays.from_surfaces(library.surfaces)
    c, scales, poly = s.coefficients, s.scales, s.theta_range
    # No curvature fade: past Θ⁻ straight along the tangent (the fade has its
    # own test). A scenario cannot ask for a fade of 0 (TrajectoryConfig
    # refuses it), so the tick's record is given one directly.
    config = as_record(TrajectoryConfig(tau_sl_s=0.05, k_tau_per_s=5.0, extend_rad=0.1))
    config["curvature_fade_rad"] = 0.0
    lo, hi = theta_range(poly, scales, 0.15)
    rate = -1.0

    def refs(theta):  # past the blend (tau = 1 s), at the target step length
        return references(c, scales, poly, config, theta, rate, 0.15, 0.15, 1.0,
                          np.zeros(4), np.zeros(4))  # fmt: skip

    # Inside the range: the surfaces, with q̇_d = ∂q/∂Θ Θ̇.
    theta = 0.5 * (lo + hi)
    q, dq, *_ = surface_jet(c, scales, theta, 0.15)
    q_d, v_d, _, gain = refs(theta)
    np.testing.assert_allclose(q_d, q, atol=1e-12)
    np.testing.assert_allclose(v_d, dq * rate, atol=1e-12)
    np.testing.assert_allclose(gain, dq, atol=1e-12)  # q̈_d's term in Θ̈
    # 0.05 rad past Θ⁻ (no touchdown yet): on along the tangent at Θ⁻, so the
    # swing foot keeps going down and forward instead of hanging.
    q, dq, *_ = surface_jet(c, scales, lo, 0.15)
    q_d, v_d, a_d, gain = refs(lo - 0.05)
    np.testing.assert_allclose(q_d, q - dq * 0.05, atol=1e-12)
    np.testing.assert_allclose(v_d, dq * rate, atol=1e-12)
    np.testing.assert_allclose(a_d, 0.0, atol=1e-12)
    np.testing.assert_allclose(gain, dq, atol=1e-12)
    model = pinned_model()

    def swing_foot(joints, theta):
        from scipy.optimize import brentq

        pitch = brentq(lambda p: model.theta(np.r_[joints, p]) - theta, -1.2, 1.2)
        return model.swing_foot_position(np.r_[joints, pitch])

    at_end, past = swing_foot(q, lo), swing_foot(q_d, lo - 0.05)
    assert past[1] < at_end[1] - 1e-3 and past[0] > at_end[0]  # lower, further ahead
    # Beyond extend_rad: the posture at the end of the extension, held still.
    q_d, v_d, a_d, gain = refs(lo - 0.15)
    np.testing.assert_allclose(q_d, q - dq * 0.1, atol=1e-12)
    np.testing.assert_allclose(np.r_[v_d, a_d, gain], 0.0, atol=1e-12)
    # Before Θ⁺: the posture at Θ⁺, held still.
    q_d, v_d, a_d, gain = refs(hi + 0.05)
    np.testing.assert_allclose(q_d, surface_value(c, scales, hi, 0.15), atol=1e-12)
    np.testing.assert_allclose(np.r_[v_d, a_d, gain], 0.0, atol=1e-12)


def test_compound_controller_ports():
    library = load_library()
    dut = CompoundController(library, contact_sensing=ContactSensing())
    sizes = {"measured_state": 14, "generalized_contact_forces": 7, "step_length": 1}
    for name, size in sizes.items():
        assert dut.GetInputPort(name).size() == size
    for name, part in compound.OUTPUT_PORTS:
        assert dut.GetOutputPort(name).size() == part.stop - part.start
    assert dut.GetOutputPort("outputs").size() == compound.OUTPUTS_SIZE
    # Without contact sensing (the robot) there is no force input.
    assert not CompoundController(library).HasInputPort("generalized_contact_forces")


def test_one_tick_at_an_exchange_swaps_the_legs_and_starts_on_the_measurement():
    """At the exchange sample every block sees the new stance leg at once."""
    library = load_library()
    v_s = np.array([0.3, -0.5, 0.2, -1.0, 0.8])
    y = _landing_state(True, v_s=v_s)
    dut = CompoundController(library, contact_sensing=ContactSensing(), initial_state=y,
                             initial_step_length_m=0.15)  # fmt: skip
    context = dut.CreateDefaultContext()
    # The swing (right) foot carries 20 N, the stance foot the rest of the
    # weight, as generalized forces through the two feet's Jacobians.
    terms = _terms(y)
    from saurian_drake.model.pinned import foot_jacobian

    f = np.array([1.0, 30.0, -0.5, 20.0])
    tau = foot_jacobian(terms, 0).T @ f[:2] + foot_jacobian(terms, 1).T @ f[2:]
    tick = dut.GetSubsystemByName("detector_generator_gpi")
    tick_context = tick.GetMyMutableContextFromRoot(context)
    dut.GetInputPort("measured_state").FixValue(context, y)
    dut.GetInputPort("step_length").FixValue(context, [0.15])
    # The first tick starts the walk (the swing foot still in the air), ...
    no_touchdown = foot_jacobian(terms, 0).T @ (f[:2] + f[2:])
    dut.GetInputPort("generalized_contact_forces").FixValue(context, no_touchdown)
    context.SetTime(0.299)
    tick_context.SetDiscreteState(tick.EvalUniquePeriodicDiscreteUpdate(tick_context))
    assert dut.GetOutputPort("gait_phase").Eval(context)[2] == 0.0
    # ... the next one has it land.
    context.SetTime(0.3)
    dut.GetInputPort("generalized_contact_forces").FixValue(context, tau)
    tick_context.SetDiscreteState(tick.EvalUniquePeriodicDiscreteUpdate(tick_context))
    # Point feet, forces of this configuration: the split is exact.
    np.testing.assert_allclose(dut.GetOutputPort("foot_forces").Eval(context), f, atol=1e-9)
    phase = dut.GetOutputPort("gait_phase").Eval(context)
    np.testing.assert_array_equal(phase, [1.0, 0.3, 1.0])
    last = dut.GetOutputPort("last_step").Eval(context)
    model = pinned_model()
    q_s = np.array([0.25, -0.25, 0.05, 0.05, 0.0])
    assert last[1] == pytest.approx(model.angular_momentum(q_s, v_s), rel=1e-12)
    assert last[2] == pytest.approx(model.theta(q_s), rel=1e-12)
    # The new step's references start on the measured joints with the rates
    # of the impact map (the passive trend): zero error, station order.
    refs = dut.GetOutputPort("references").Eval(context)
    np.testing.assert_allclose(refs[:4], y[3:7], atol=1e-12)
    _, v_plus, _ = model.impact_map(q_s, v_s)  # the new stance's role order
    np.testing.assert_allclose(refs[4:8], v_plus[[1, 0, 3, 2]], atol=1e-9)
    assert (
        library.surfaces.step_length_range_m[0]
        <= (dut.GetOutputPort("step_length_reference").Eval(context)[0])
        <= library.surfaces.step_length_range_m[1]
    )
    assert np.all(np.abs(dut.GetOutputPort("actuation").Eval(context)) <= 5.0)


def _one_tick(dut, y):
    """The controller's tick state (a `compound.STATE` record) after one tick at y."""
    context = dut.CreateDefaultContext()
    dut.GetInputPort("measured_state").FixValue(context, y)
    dut.GetInputPort("step_length").FixValue(context, [0.15])
    tick = dut.GetSubsystemByName("detector_generator_gpi")
    tick_context = tick.GetMyMutableContextFromRoot(context)
    tick_context.SetDiscreteState(tick.EvalUniquePeriodicDiscreteUpdate(tick_context))
    return tick_context.get_discrete_state(0).get_value().view(compound.STATE)[0].copy()


def test_controllers_of_two_robots_in_one_process_each_run_their_own_model():
    """Controllers of different robots (another URDF, longer shins; the
    nominal one with a heavier torso) built one after the other in one
    process: each tick evaluates its own robot's kernels at its own link
    scales (numba freezes what a compiled function calls at its first
    compilation: one shared tick would run the first robot's model)."""
    from saurian_drake.model.robot import LinkScale, ModelParameters
    from saurian_drake.systems.scenario import ControllerConfig

    library = load_library()
    longer = load_robot().urdf_text().replace('xyz="0 0 -0.185"', 'xyz="0 0 -0.21"')
    heavy = ModelParameters(torso=LinkScale(mass=1.5))
    robots = {
        "nominal": (kernels.load_kernels(), ModelParameters()),
        "longer shins": (kernels.load_kernels(urdf=longer), ModelParameters()),
        "heavier torso": (kernels.load_kernels(), heavy),
    }
    y = _landing_state(True, v_s=np.array([0.3, -0.5, 0.2, -1.0, 0.8]))
    torques = {}
    for name in ("nominal", "longer shins", "heavier torso", "nominal"):
        module, model = robots[name]
        dut = CompoundController(library, controller=ControllerConfig(internal_model=model),
                                 initial_state=y, initial_step_length_m=0.15,
                                 model_kernels=module)  # fmt: skip
        state = _one_tick(dut, y)
        expected = np.empty(kernels.TERMS_SIZE)
        module.mass_terms(y[:7], kernels.parameter_vector(model), expected)
        np.testing.assert_array_equal(state["memory"]["previous_terms"], expected)
        torques.setdefault(name, state["outputs"]["actuation"])
        np.testing.assert_array_equal(state["outputs"]["actuation"], torques[name])
    assert np.abs(torques["longer shins"] - torques["nominal"]).max() > 1e-3
    assert np.abs(torques["heavier torso"] - torques["nominal"]).max() > 1e-3


def test_the_ticks_parameters_are_the_configs_by_name():
    """The workspace's parameters record holds each config's fields under
    their own names (no positional layout to get wrong)."""
    from saurian_drake.systems.control.config import ControllerConfig

    detector = ImpactDetectorConfig(min_swing_time_s=0.2, contact_force_N=7.0)
    trajectory = TrajectoryConfig(extend_rad=0.2)
    sensing = ContactSensing(radius_m=0.01, center_m=0.02, lagged=True)
    controller = ControllerConfig(period_s=2e-3, reversal_torque_Nm=1.5, reversal_dwell_s=0.02)
    dut = CompoundController(load_library(), controller=controller, detector=detector,
                             trajectory=trajectory, contact_sensing=sensing)  # fmt: skip
    tick = dut.GetSubsystemByName("detector_generator_gpi")
    parameters = tick._workspace[0]["parameters"]
    assert parameters["detector"]["min_swing_time_s"] == 0.2
    assert parameters["detector"]["contact_force_N"] == 7.0
    assert parameters["generator"]["extend_rad"] == 0.2
    assert parameters["contact"]["center_m"] == 0.02 and parameters["contact"]["lagged"]
    assert parameters["has_forces"]
    assert parameters["period_s"] == 2e-3 and parameters["reversal_torque_Nm"] == 1.5
    assert parameters["step_length_decay"] == np.exp(-2e-3 / trajectory.tau_sl_s)
    design = gpi_design(controller.roots, 2e-3, 2e-3)  # the default delay: one period
    np.testing.assert_array_equal(parameters["gains"], design.gains)
    np.testing.assert_array_equal(parameters["reconstructor"], design.reconstructor)
    assert parameters["held"] == design.held == 1
    assert not CompoundController(load_library()).GetSubsystemByName(
        "detector_generator_gpi"
    )._workspace[0]["parameters"]["has_forces"]


def test_config_defaults_are_the_scenarios():
    from saurian_drake.systems.scenario import GaitConfig

    assert GaitConfig().trajectory == TrajectoryConfig()
    assert GaitConfig().detector == ImpactDetectorConfig()


def test_past_theta_minus_the_curvature_fades_and_q_ddot_stays_continuous():
    """The fade's F, F', F'' are each other's derivatives (and continuous
    where it ends), so q_d is C² across Θ⁻; at Θ⁻ the references' q̈_d is the
    surfaces', and beyond the fade the swing leg goes straight on."""
    from saurian_drake.systems.control.trajectory import fade

    length, h = 0.01, 1e-6
    for past in (-0.002, -0.006, -0.0099, -0.013, -0.05):
        _, f1, f2 = fade(past, length)
        ahead, behind = fade(past + h, length), fade(past - h, length)
        assert f1 == pytest.approx((ahead[0] - behind[0]) / (2 * h))
        assert f2 == pytest.approx((ahead[1] - behind[1]) / (2 * h), abs=1e-6)
    assert fade(-length - 1e-12, length) == pytest.approx(fade(-length, length))
    assert fade(0.0, length) == (0.0, 0.0, 1.0)
    library = load_library()
    s = SurfaceArrays.from_surfaces(library.surfaces)
    config = as_record(TrajectoryConfig())
    lo, _ = theta_range(s.theta_range, s.scales, 0.15)
    rate = -1.3

    def a_d(theta):
        return references(s.coefficients, s.scales, s.theta_range, config, theta, rate, 0.15,
                          0.15, 1.0, np.zeros(4), np.zeros(4))[2]  # fmt: skip

    np.testing.assert_allclose(a_d(lo - 1e-9), a_d(lo + 1e-9), atol=1e-5)
    _, _, ddq, *_ = surface_jet(s.coefficients, s.scales, lo, 0.15)
    np.testing.assert_allclose(a_d(lo + 1e-9), ddq * rate**2, rtol=1e-6)
    np.testing.assert_allclose(a_d(lo - 0.05), 0.0, atol=1e-12)  # straight on
