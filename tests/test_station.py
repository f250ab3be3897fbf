"""The simulated station: ports, coordinate order, terrain, drop physics."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from saurian_drake.experiments.simulate import simulate
from saurian_drake.model.dynamics import pinned_model
from saurian_drake.systems.scenario import Scenario, Slope, Slopes, Stairs, Step, load_scenario
from saurian_drake.systems.station import MakeSaurianStation, set_station_state
from saurian_drake.systems.terrain import make_profile
from tests.test_scenario import DIAGRAMS


@pytest.fixture(scope="module")
def dut():
    return MakeSaurianStation(Scenario())


def test_ports_and_sizes(dut):
    sizes = {"actuation": 4, "hip_force": 2}
    for name, size in sizes.items():
        assert dut.GetInputPort(name).size() == size
    sizes = {"measured_state": 14, "contact_forces": 4, "nonfoot_contact": 1}
    for name, size in sizes.items():
        assert dut.GetOutputPort(name).size() == size
    assert dut.HasOutputPort("contact_results")
    assert dut.HasSubsystemNamed("plant")


def test_measured_state_is_in_station_order(dut):
    context = dut.CreateDefaultContext()
    q = np.array([0.1, 0.5, 0.05, -0.2, 0.3, 0.4, 0.6])
    v = np.arange(7) * 0.1
    set_station_state(dut, context, q, v)
    np.testing.assert_allclose(
        dut.GetOutputPort("measured_state").Eval(context), np.concatenate([q, v])
    )


def _accelerations(station, actuation, hip_force, q):
    """Mean acceleration over the first plant steps from rest, station order."""
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    set_station_state(station, context, q, np.zeros(7))
    station.GetInputPort("actuation").FixValue(context, actuation)
    station.GetInputPort("hip_force").FixValue(context, hip_force)
    port = station.GetOutputPort("measured_state")
    simulator.AdvanceTo(0.0055)
    v_before = port.Eval(context)[7:].copy()
    simulator.AdvanceTo(0.0105)  # five more plant steps of 1 ms
    return (port.Eval(context)[7:] - v_before) / 0.005


def test_actuation_reaches_the_named_joint(dut):
    q = np.array([0, 1.0, 0, 0, 0, 0.2, 0.2])  # in the air
    for j in range(4):
        u = np.zeros(4)
        u[j] = 1.0
        a = _accelerations(dut, u, np.zeros(2), q) - _accelerations(
            dut, np.zeros(4), np.zeros(2), q
        )
        # The driven joint moves most among the four joints.
        assert np.argmax(np.abs(a[3:])) == j


def test_hip_force_accelerates_the_centre_of_mass(dut):
    """In free fall, m a_com = F + m g (the hip is not the centre of mass)."""
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    set_station_state(dut, context, np.array([0, 1.0, 0, 0, 0, 0, 0]), np.zeros(7))
    dut.GetInputPort("actuation").FixValue(context, np.zeros(4))
    dut.GetInputPort("hip_force").FixValue(context, np.array([5.3, 2.0]))
    plant = dut.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)

    def com_velocity():
        return plant.CalcCenterOfMassTranslationalVelocityInWorld(plant_context)[[0, 2]]

    simulator.AdvanceTo(0.0055)
    before = com_velocity()
    simulator.AdvanceTo(0.0105)
    a_com = (com_velocity() - before) / 0.005
    np.testing.assert_allclose(a_com, [1.0, 2.0 / 5.3 - 9.81], rtol=1e-4)


def test_mass_scaling_from_the_scenario():
    scenario = load_scenario(data="plant: {model: {torso: {mass: 1.2}, shin: {mass: 0.8}}}")
    plant = MakeSaurianStation(scenario).GetSubsystemByName("plant")
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(3.0 + 2.0 + 0.64)


@pytest.mark.parametrize(
    "terrain",
    [
        Stairs(steps=[Step(0.02, 0.3), Step(-0.05, 0.3)], start_x_m=0.2),
        Slopes(segments=[Slope(0.05, 0.5), Slope(-0.05, 0.5)], start_x_m=0.2),
        # A slope, then a 15 mm step up onto a level stretch (both at once).
        Slopes(segments=[Slope(0.05, 0.5), Slope(0.0, 0.5, height_m=0.015)], start_x_m=0.2),
    ],
)
def test_terrain_geometry_matches_its_height_profile(terrain):
    """A foot held over the terrain touches it exactly where height(x) says."""
    profile = make_profile(terrain)
    station = MakeSaurianStation(Scenario(terrain=terrain))
    context = station.CreateDefaultContext()
    model = pinned_model()
    q_s = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    for x in (0.1, 0.35, 0.55, 0.8, 1.1):
        z_ground = profile.height(x)
        for gap, touching in ((0.002, False), (-0.001, True)):
            q, v = model.full_state(q_s, np.zeros(5), stance_foot=(x, z_ground + gap))
            q[4] = 0.6  # right leg lifted away
            set_station_state(station, context, q, v)
            plant = station.GetSubsystemByName("plant")
            query = plant.get_geometry_query_input_port().Eval(plant.GetMyContextFromRoot(context))
            assert bool(query.ComputePointPairPenetration()) == touching, (x, gap)


def test_drop_with_joints_held_comes_to_rest_on_both_feet():
    tape = simulate(scenario=load_scenario(DIAGRAMS / "drop.yaml"))
    final = tape.state[-1]
    weight = pinned_model().total_mass * 9.81
    assert np.abs(final[7:]).max() < 1e-3  # at rest
    left, right = tape.contact_forces[-1, 1], tape.contact_forces[-1, 3]
    assert left > 0.2 * weight and right > 0.2 * weight
    assert left + right == pytest.approx(weight, rel=1e-3)
    assert tape.max_penetration_m < 2e-3
    assert tape.nonfoot_contact.max() == 0
    assert final[1] > 0.3  # standing tall


def test_drop_with_zero_torque_collapses():
    scenario = load_scenario(DIAGRAMS / "drop.yaml")
    scenario.joint_hold = None
    tape = simulate(scenario=scenario)
    assert tape.nonfoot_contact[-1] > 0
    assert tape.state[-1, 1] < 0.2


def test_slopes_with_a_stair_edge_make_one_profile():
    profile = make_profile(
        Slopes(
            segments=[Slope(0.05236, 0.6), Slope(0.0, 0.45, height_m=-0.01)],
            start_x_m=0.5,
        )
    )
    top = 0.6 * np.tan(0.05236)
    assert profile.height(0.5) == pytest.approx(0.0)
    assert profile.height(1.1 - 1e-9) == pytest.approx(top)
    assert profile.height(1.1) == pytest.approx(top - 0.01)  # the edge: the height after it
    assert profile.height(1.3) == pytest.approx(top - 0.01)
    assert profile.slope(0.8) == pytest.approx(0.05236) and profile.slope(1.3) == 0.0
