"""The closed-loop Poincaré map of Sec. 4: the tool on known maps, then the
robot's closed loop, whose finite differences converge and which tends to
the hybrid zero dynamics as the controller enforces the constraints faster."""

import json

import numpy as np
import pytest

from saurian_drake.cli import main
from saurian_drake.experiments.stability import (
    COARSE_STEP,
    FINE_STEP,
    PAPER_EIGENVALUES_ABS,
    PHASE_SAMPLES,
    ClosedLoopMap,
    StabilityError,
    analyse,
    central_jacobian,
    format_table,
    gait_stability,
    library_stability,
    stated_eigenvalue,
    surface_guard,
)
from saurian_drake.experiments.walk import DEFAULT_SCENARIO
from saurian_drake.gaits.library import load_library
from saurian_drake.systems.scenario import load_scenario
from tests.test_cli import one_error_line
from tests.test_scenario import DIAGRAMS

# The paper's Φ (Sec. 6.1), |λ| = 0.2754, 0.7753.
PAPER_PHI = np.array([[-0.2719, -0.0065], [-0.5637, 0.7718]])


def _rigid(data=""):
    return load_scenario(DEFAULT_SCENARIO, data="station: !Rigid {}\n" + data)


@pytest.mark.parametrize(
    "phi",
    [PAPER_PHI, np.array([[0.5, -0.4], [0.3, 0.6]])],  # the second: a complex pair
    ids=["paper", "complex"],
)
def test_on_a_linear_map_the_tool_returns_its_eigenvalues(phi):
    z_star = np.array([0.95, 1.37])

    def step(z):
        return z_star + phi @ (z - z_star)

    dut = analyse(step, z_star + [0.02, -0.01])
    np.testing.assert_allclose(dut.fixed_point, z_star, atol=1e-12)
    np.testing.assert_allclose(dut.jacobian, phi, atol=1e-10)
    np.testing.assert_allclose(
        dut.eigenvalues_abs, np.sort(np.abs(np.linalg.eigvals(phi)))[::-1], atol=1e-10
    )
    assert np.all(dut.uncertainty < 1e-10)
    if phi is PAPER_PHI:
        np.testing.assert_allclose(dut.eigenvalues_abs, PAPER_EIGENVALUES_ABS, atol=1e-4)


def test_the_phase_maps_spread_is_added_to_the_uncertainty():
    """Phase maps whose Φ differ from the map's give each eigenvalue their
    largest distance as its phase spread, added to the step-size spread; a
    phase map that jumps within the steps (no slope) is left out."""
    z_star = np.array([0.95, 1.37])
    phi = np.diag([0.63, 0.2])

    def linear(matrix):
        return lambda z: z_star + matrix @ (z - z_star)

    def jumping(z):  # a step of 1e-4 at z⁻* + 1e-3 in η₁: its slope is no Φ
        return linear(phi)(z) + (1e-4 if z[0] > z_star[0] + 1e-3 else 0.0)

    shifted = [np.diag([0.63 + d, 0.2 - d / 2]) for d in (-2e-3, 1e-3, 3e-3)]
    dut = analyse(linear(phi), z_star + [0.01, 0.0], phase_maps=[*map(linear, shifted), jumping])
    np.testing.assert_allclose(dut.phase_spread, [3e-3, 1.5e-3], atol=1e-9)
    np.testing.assert_allclose(dut.uncertainty, dut.step_size_spread + dut.phase_spread)
    assert dut.phases_discarded == 1 and dut.phase_eigenvalues_abs.shape == (3, 2)


def test_an_eigenvalue_below_the_resolution_is_stated_as_a_bound():
    assert stated_eigenvalue(0.629095, 2.58e-3) == "0.629 ± 2.6e-03"
    assert stated_eigenvalue(6.38e-5, 7.98e-5) == "< 1.5e-04"
    assert stated_eigenvalue(5.46e-4, 7.7e-5) == "5.5e-04 ± 7.7e-05"
    row = {
        "step_length_m": 0.15,
        "plant": "contact",
        "hzd_eigenvalue": 0.6533,
        "surface_hzd_eigenvalue": 0.6533,
        "closed_loop_eigenvalues_abs": [0.629095, 6.38e-5],
        "uncertainty": [2.58e-3, 7.98e-5],
        "fixed_point": {"eta1_kgm2ps": 0.928, "theta_rad": 1.3696},
    }
    table = format_table([row])
    assert "0.629 ± 2.6e-03, < 1.5e-04" in table and "6.4e-05" not in table


def test_a_map_without_a_fixed_point_is_refused():
    from saurian_drake.experiments.stability import StabilityError

    with pytest.raises(StabilityError, match="no fixed point"):  # a drift: Φ = I
        analyse(lambda z: z + np.array([1e-3, 0.0]), np.zeros(2))
    with pytest.raises(StabilityError, match="no fixed point"):  # it escapes
        analyse(lambda z: z + 1e-3 * np.sin(1e3 * z[0]) + 1e-3, np.zeros(2))


def test_the_lift_is_a_pre_impact_state_with_the_given_z():
    """On the guard (swing foot on the ground, ahead, moving down), on the
    surfaces at the step length it returns, with η₁ and Θ as asked."""
    library = load_library()
    dut = ClosedLoopMap(_rigid(), library)
    model = dut._model
    for z in ([0.94, 1.3711], [0.98, 1.3690], [0.90, 1.3730]):
        q_s, v_s, sl = dut.lift(np.array(z))
        foot = model.swing_foot_position(q_s)
        assert abs(foot[1]) < 1e-12 and foot[0] > 0.1
        assert model.swing_foot_velocity(q_s, v_s)[1] < 0
        assert model.theta(q_s) == pytest.approx(z[1], abs=1e-12)
        assert model.angular_momentum(q_s, v_s) == pytest.approx(z[0], abs=1e-12)
        surface = library.surfaces.q_d(np.array([z[1]]), sl)[:, 0]
        np.testing.assert_allclose(q_s[:4], surface, atol=1e-12)
    # A longer step lands at a smaller Θ.
    assert dut.lift(np.array([0.94, 1.3690]))[2] > dut.lift(np.array([0.94, 1.3730]))[2]


@pytest.fixture(scope="module")
def rigid_fixed_point():
    """The rigid closed loop's fixed point at 0.15 m, and its map."""
    dut = ClosedLoopMap(_rigid())
    gait = load_library().gait(0.15)
    return dut, analyse(dut, gait.fixed_point)


def test_finite_differences_converge_on_the_rigid_closed_loop(rigid_fixed_point):
    """Halving the steps three times moves Φ by < 1e-3, |λ₁| by < 1e-5 and
    |λ₂| (7e-5) by < 2e-5, the map's own error over the finest step; the map
    returns its fixed point."""
    dut, analysis = rigid_fixed_point
    z = analysis.fixed_point
    np.testing.assert_allclose(dut(z), z, atol=1e-6)
    steps = np.array(COARSE_STEP) * 2.0 ** -np.arange(4)[:, None]
    jacobians = [central_jacobian(dut, z, h) for h in steps]
    changes = [np.abs(b - a).max() for a, b in zip(jacobians, jacobians[1:])]
    assert max(changes) < 1e-3, changes
    eigenvalues = [np.sort(np.abs(np.linalg.eigvals(j)))[::-1] for j in jacobians]
    spread = np.ptp(np.array(eigenvalues), axis=0)
    assert spread[0] < 1e-5 and spread[1] < 2e-5, eigenvalues
    # Two non-zero eigenvalues inside the unit circle, told apart from zero.
    assert 0.5 < analysis.eigenvalues_abs[0] < 1.0
    assert analysis.eigenvalues_abs[1] > 10 * analysis.uncertainty[1]
    assert np.all(analysis.uncertainty < 1e-4)


def test_closed_loop_tends_to_the_hzd_as_the_roots_move_left():
    """With the blend and the step-length transition short (the references on
    the surfaces' manifold from just after the impact), faster GPI roots
    bring the dominant eigenvalue to the δ² of that manifold's zero
    dynamics, and the fixed point's Θ⁻ to its guard."""
    library = load_library()
    theta_guard, delta2 = surface_guard(library, 0.15)
    base = np.array([-40.0, -50.0, -60.0, -65.0, -70.0, -75.0])
    gaps, thetas = [], []
    for scale in (1, 2, 4):
        roots = [float(r) for r in base * scale]
        scenario = _rigid(
            f"controller: {{roots: {roots}, torque_limit_Nm: 50}}\n"
            "gait: {trajectory: {k_tau_per_s: 50, tau_sl_s: 0.005}}"
        )
        analysis = analyse(ClosedLoopMap(scenario, library), [0.95, theta_guard])
        gaps.append(abs(analysis.eigenvalues_abs[0] - delta2))
        thetas.append(abs(analysis.fixed_point[1] - theta_guard))
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 3e-4, gaps
    assert thetas[2] < thetas[0] and thetas[2] < 1e-5, thetas


@pytest.fixture(scope="module")
def contact_stability():
    return gait_stability(load_scenario(DEFAULT_SCENARIO))


def test_contact_plant_gives_the_figures_within_their_uncertainty(
    contact_stability, rigid_fixed_point
):
    """The same method on the contact plant: two eigenvalues inside the unit
    circle, the dominant one within 2e-3 of the rigid model's."""
    dut = contact_stability
    assert dut["plant"] == "contact"
    _, rigid = rigid_fixed_point
    lam_rigid = rigid.eigenvalues_abs[0]
    assert dut["closed_loop_eigenvalues_abs"][0] == pytest.approx(lam_rigid, abs=2e-3)
    lam, uncertainty = dut["closed_loop_eigenvalues_abs"], dut["uncertainty"]
    assert max(uncertainty) < 5e-3 and 0.5 < lam[0] < 1.0 and 0 <= lam[1] < lam[0]
    # The tick's phase against the touchdown, sampled over a period, moves
    # |λ₁| by more than the step size does; the uncertainty holds both.
    assert len(dut["phase_leads_s"]) == PHASE_SAMPLES and dut["phases_discarded"] <= 2
    np.testing.assert_allclose(
        uncertainty, np.add(dut["step_size_spread"], dut["phase_spread"]), rtol=1e-12
    )
    assert dut["phase_spread"][0] > dut["step_size_spread"][0] > 0
    assert len(dut["eigenvalues_stated"]) == 2 and len(dut["resolved"]) == 2
    assert dut["hzd_eigenvalue"] == pytest.approx(0.6533, abs=1e-4)
    assert dut["finite_difference_steps"] == {"coarse": list(COARSE_STEP), "fine": list(FINE_STEP)}


def test_the_uncertainty_holds_a_phase_it_did_not_sample(contact_stability):
    """An independent phase of the tick grid (a lead between the sampled
    ones): its Φ at z⁻* has |λ₁| within the stated uncertainty."""
    dut = ClosedLoopMap(load_scenario(DEFAULT_SCENARIO))
    leads = dut.phase_leads_s
    z = [contact_stability["fixed_point"][k] for k in ("eta1_kgm2ps", "theta_rad")]
    lam, unc = contact_stability["closed_loop_eigenvalues_abs"], contact_stability["uncertainty"]
    for lead in (0.5 * (leads[2] + leads[3]), 0.5 * (leads[5] + leads[6])):
        phi = central_jacobian(dut.at_lead(lead), np.array(z), FINE_STEP)
        assert np.max(np.abs(np.linalg.eigvals(phi))) == pytest.approx(lam[0], abs=unc[0])


def test_a_gait_whose_step_fails_is_marked_and_the_table_goes_on(capsys, monkeypatch):
    """A falling gait (here a robot whose torques cannot hold it) is a row
    with its reason; with the CLI, the other gaits are reported beside it."""
    weak = _rigid("controller: {torque_limit_Nm: 0.2}")
    (row,) = library_stability(weak, step_lengths=[0.15])
    assert row["analysed"] is False and row["step_length_m"] == 0.15
    assert "does not land" in row["reason"]

    from saurian_drake.experiments import stability

    real = stability.gait_stability

    def failing_at_014(scenario, library=None):
        if scenario.gait.step_length_m == 0.14:
            raise StabilityError("one step from z⁻ = [1 1.4] does not land: fall")
        return real(scenario, library)

    monkeypatch.setattr(stability, "gait_stability", failing_at_014)
    argv = ["stability", "--plant", "rigid", "--step-lengths", "0.14,0.15"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "   0.140  FAILS: one step from z⁻ = [1 1.4] does not land: fall" in out
    assert "   0.150  rigid" in out and "1 of 2 gaits fail" in out


def test_stability_json_per_gait(capsys, rigid_fixed_point):
    assert main(["stability", "--plant", "rigid", "--step-lengths", "0.15", "--json"]) == 0
    (dut,) = json.loads(capsys.readouterr().out)
    for key in (
        "step_length_m",
        "hzd_eigenvalue",
        "closed_loop_jacobian",
        "closed_loop_eigenvalues_abs",
        "uncertainty",
        "step_size_spread",
        "phase_spread",
        "phase_eigenvalues_abs",
        "fixed_point",
    ):
        assert key in dut
    assert dut["analysed"] is True and len(dut["phase_spread"]) == 2
    _, analysis = rigid_fixed_point
    # Newton from elsewhere (the surfaces' guard) to the same fixed point.
    np.testing.assert_allclose(
        dut["closed_loop_eigenvalues_abs"], analysis.eigenvalues_abs, rtol=0, atol=1e-6
    )
    assert np.shape(dut["closed_loop_jacobian"]) == (2, 2)
    assert dut["fixed_point"]["theta_rad"] == pytest.approx(analysis.fixed_point[1], abs=1e-7)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["stability", str(DIAGRAMS / "slopes.yaml")], "level ground"),
        (["stability", str(DIAGRAMS / "torque_impulse.yaml")], "impulses"),
        (["stability", str(DIAGRAMS / "step_length_changes.yaml")], "step-length schedule"),
        (["stability", str(DIAGRAMS / "physical.yaml")], "plant.actuators"),
        (["stability", "--step-lengths", "0.3"], "outside the gait library's range"),
        (["stability", "--plant", "soft"], "--plant"),
    ],
)
def test_stability_refuses_what_it_cannot_analyse_in_one_line(capsys, argv, needle):
    assert main(argv) == 2
    one_error_line(capsys, needle)


def test_walk_writes_the_closed_loop_map_beside_the_papers(
    tmp_path, capsys, monkeypatch, contact_stability
):
    """`saurian walk` puts its gait's closed-loop map into metrics.json (here
    the one computed above, not again) and its |λ| into the summary."""
    import importlib

    from saurian_drake.experiments import stability
    from saurian_drake.experiments.walk import walk

    walk_command = importlib.import_module("saurian_drake.cli.walk")
    short = walk(scenario=load_scenario(DEFAULT_SCENARIO), steps=3)
    monkeypatch.setattr(walk_command, "walk", lambda **kwargs: short)
    asked = []

    def known(scenario, library=None):
        asked.append(scenario.gait.step_length_m)
        return contact_stability

    monkeypatch.setattr(stability, "gait_stability", known)
    assert main(["walk", "--output", str(tmp_path / "out")]) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert asked == [0.15]
    assert m["closed_loop_stability"] == {"analysed": True, **contact_stability}
    assert m["paper"]["closed_loop_eigenvalues_abs"] == list(PAPER_EIGENVALUES_ABS)
    stated = ", ".join(contact_stability["eigenvalues_stated"])
    out = capsys.readouterr().out
    assert f"closed-loop |λ(Φ)| {stated}" in out
    # The command's wall time beside the simulation loop's (which it holds).
    assert m["command_wall_time_s"] > m["wall_time_s"] > 0
    assert f"command {m['command_wall_time_s']:.1f} s" in out
    asked.clear()
    assert main(["walk", "--output", str(tmp_path / "out"), "--no-stability"]) == 0
    assert not asked
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["closed_loop_stability"] is None
