"""The Saurian station: the robot behind the ports every controller uses.

`MakeSaurianStation(scenario)` builds the station of the world the
scenario declares (`scenario.station`): `!Simulated` (the default), a Diagram
around a discrete MultibodyPlant with point contact on the scenario's
terrain; `!Rigid`, the pinned model with rigid impacts (`rigid`); or
`!CanHardware`, the robot over CAN (`hardware.station`). The configs of the
simulated robot (`PlantConfig`: its masses, contact and drives) live here.

.. pydrake_system::

    name: SaurianStation
    input_ports:
    - actuation      (4: [h_l, h_r, k_l, k_r], N·m)
    - hip_force      (2: [F_x, F_z] on the hip, N; simulated only)
    output_ports:
    - measured_state (14: [hip_x, hip_z, q_T, h_l, h_r, k_l, k_r] in m and
                      rad, then their rates)
    - contact_forces (4: [F_x, F_z] on the left foot, then the right, N;
                      simulated only)
    - nonfoot_contact (1: number of robot bodies other than the feet that
                      touch the terrain; simulated only)
    - generalized_contact_forces (7: station order, N and N·m; the contact
                      forces' generalized forces, of the plant step that
                      produced the state; simulated only)
    - contact_results (Drake's ContactResults; simulated only)
    - drive_torque   (4: the torque each drive applies, N·m: the command
                      plus its own rate loop; simulated, with
                      `controller.drive_damping_Nms_per_rad` > 0 only)

`contact_forces` sorts the contact results in Python: fine for a look, too
slow for every tick, where the controller splits `generalized_contact_forces`
itself (`contact_sensing` says how).
"""

import dataclasses
import typing

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Meshcat,
    ProximityProperties,
    RoleAssign,
)
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ContactResults,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain

from saurian_drake.model.robot import CoordinateMap, ModelParameters, default_value, load_robot
from saurian_drake.systems.actuators import Actuators, add_drives, settle_drives
from saurian_drake.systems.contact import ContactSensing
from saurian_drake.systems.fields import listed, non_negative, positive
from saurian_drake.systems.hardware.config import CanHardware
from saurian_drake.systems.hardware.station import MakeCanHardwareStation
from saurian_drake.systems.rigid import Rigid, make_rigid_station
from saurian_drake.systems.terrain import add_terrain, make_profile
from saurian_drake.systems.visualization import add_visualization

if typing.TYPE_CHECKING:
    from saurian_drake.systems.scenario import Scenario


@dataclasses.dataclass
class ContactParameters:
    """Point contact between the robot and the terrain (effective values)."""

    # Effective normal stiffness of a foot on the ground (N/m).
    stiffness_N_per_m: float = positive(1.0e6)
    # Hunt-Crossley dissipation (s/m).
    dissipation_s_per_m: float = non_negative(20.0)
    # Coulomb friction coefficient (static and dynamic).
    friction: float = positive(factory=lambda: default_value("friction_coefficient"))


@dataclasses.dataclass
class PlantConfig:
    """The simulated robot: what it is, beside how Drake steps it.

    A scenario's `plant`; Drake's MultibodyPlantConfig (`plant_config`: time
    step, contact approximation) says how the plant steps. The rigid model
    uses the masses only; a CAN scenario's emulator (and `saurian walk` on
    it) simulates all of it.
    """

    # Masses and inertias of the simulated robot (the real one, in studies).
    model: ModelParameters = dataclasses.field(default_factory=ModelParameters)
    contact: ContactParameters = dataclasses.field(default_factory=ContactParameters)
    # The physical robot's imperfections (Sec. 6.5), all off by default.
    actuators: Actuators = dataclasses.field(default_factory=Actuators)


@dataclasses.dataclass
class Simulated:
    """The station's simulated world: the MultibodyPlant with point contact on
    the terrain (`station: !Simulated {}`, the default), stepped as
    `plant_config` says, the robot `plant` describes."""


@dataclasses.dataclass
class InitialState:
    """The robot at rest at t = 0 (`saurian simulate`)."""

    # Hip position along the walk (m).
    hip_x_m: float = 0.0
    # Height of the lowest foot above the terrain below it (m).
    clearance_m: float = non_negative(0.0)
    # Torso pitch q_T (rad).
    torso_pitch_rad: float = 0.0
    # Joint angles [h_l, h_r, k_l, k_r] (rad).
    joints_rad: typing.List[float] = listed(lambda: [0.0, 0.0, 0.0, 0.0], lengths=(4,))


def contact_properties(contact: ContactParameters, *, side_stiffness_factor=2.0):
    """Point-contact material for one side of a robot-terrain pair.

    Drake combines two point stiffnesses in series, so each side gets twice
    the effective stiffness; dissipation and friction combine to themselves.
    """
    properties = ProximityProperties()
    AddContactMaterial(
        dissipation=contact.dissipation_s_per_m,
        point_stiffness=side_stiffness_factor * contact.stiffness_N_per_m,
        friction=CoulombFriction(contact.friction, contact.friction),
        properties=properties,
    )
    return properties


class FootContact(LeafSystem):
    """Sorts the plant's contact results into foot forces and other contacts.

    .. pydrake_system::

        name: FootContact
        input_ports:
        - contact_results
        output_ports:
        - contact_forces (4: [F_x, F_z] on the left foot, then the right, N)
        - nonfoot_contact (1: count of other robot bodies on the ground)
    """

    def __init__(self, plant: MultibodyPlant, instance, foot_bodies):
        super().__init__()
        self._foot_bodies = [int(plant.GetBodyByName(n).index()) for n in foot_bodies]
        self._robot_bodies = {int(i) for i in plant.GetBodyIndices(instance)} - set(
            self._foot_bodies
        )
        self._results = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self.DeclareVectorOutputPort("contact_forces", 4, self._calc_forces)
        self.DeclareVectorOutputPort("nonfoot_contact", 1, self._calc_other)

    def _calc_forces(self, context, output):
        results: ContactResults = self._results.Eval(context)
        forces = np.zeros(4)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            f = info.contact_force()  # on B, in World
            for k, foot in enumerate(self._foot_bodies):
                if b == foot:
                    forces[2 * k : 2 * k + 2] += f[[0, 2]]
                elif a == foot:
                    forces[2 * k : 2 * k + 2] -= f[[0, 2]]
        output.SetFromVector(forces)

    def _calc_other(self, context, output):
        results: ContactResults = self._results.Eval(context)
        touching = set()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            for body in (int(info.bodyA_index()), int(info.bodyB_index())):
                if body in self._robot_bodies:
                    touching.add(body)
        output.SetFromVector([float(len(touching))])


def _assign_robot_contact(plant, scene_graph, instance, properties):
    """Replaces the URDF's contact material with the scenario's."""
    for index in plant.GetBodyIndices(instance):
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(index)):
            scene_graph.AssignRole(
                plant.get_source_id(),
                geometry,
                ProximityProperties(properties),
                RoleAssign.kReplace,
            )


class SaurianStation(Diagram):
    """A simulated station: the Diagram, and the world it was built for.

    `world` is the scenario's declared station (Simulated or Rigid), which
    `set_station_state` follows; `robot` the robot (`model.robot.Robot`);
    `plant` is the MultibodyPlant (Simulated), `walker` the RigidWalker (Rigid).
    """

    def __init__(self, builder: DiagramBuilder, world, robot, *, plant=None, walker=None):
        super().__init__()
        builder.BuildInto(self)
        self.world = world
        self.robot = robot
        self.plant = plant
        self.walker = walker


def MakeSaurianStation(scenario: "Scenario", meshcat: Meshcat | None = None):
    """Builds the station of the world `scenario.station` declares; returns a
    Diagram named "saurian_station" (simulated), "saurian_rigid_station" or
    the CAN station.

    Ports (the module docstring has the full list): `actuation` in (4: [h_l,
    h_r, k_l, k_r], N·m); `measured_state` out (14: [hip_x, hip_z, q_T, h_l,
    h_r, k_l, k_r] in m and rad, then their rates in m/s and rad/s). The
    simulated branch also has `hip_force` in (2: [F_x, F_z], N; it must be
    connected or fixed) and `contact_forces` (4, N), `nonfoot_contact` (1) and
    `contact_results` out. With a `meshcat`, the robot is drawn there.

    `scenario.plant.actuators` adds the physical robot's imperfections
    (`saurian_drake.systems.actuators`: drives, sensing, the boom) behind the same
    ports; `measured_state` is then what the encoders read.

    `!CanHardware`: the robot over CAN (`hardware.station`), with the ports
    `actuation` and `measured_state` only. `!Rigid`: the pinned model with
    rigid impacts (`rigid.RigidWalker`), with the same ports but for
    `contact_results`, and no visualization. To simulate a CAN scenario's
    robot, build `scenario.simulated()`'s station.
    """
    world = scenario.station
    if isinstance(world, CanHardware):
        return MakeCanHardwareStation(scenario, meshcat=meshcat)
    if isinstance(world, Rigid):
        builder, walker = make_rigid_station(scenario)
        station = SaurianStation(builder, world, load_robot(scenario.robot), walker=walker)
        station.set_name("saurian_rigid_station")
        return station
    builder = DiagramBuilder()
    config = scenario.plant
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    plant.set_name("plant")
    robot = load_robot(scenario.robot)
    instance = robot.add_to(plant, config.model)
    drives = add_drives(plant, instance, scenario)
    properties = contact_properties(config.contact)
    _assign_robot_contact(plant, scene_graph, instance, properties)
    add_terrain(plant, make_profile(scenario.terrain), properties)
    plant.Finalize()
    coordinates = CoordinateMap(plant, robot)
    actuation = builder.AddNamedSystem("actuation_order", MatrixGain(coordinates.actuation_matrix))
    builder.Connect(actuation.get_output_port(), plant.get_actuation_input_port())
    actuation_input = actuation.get_input_port()
    state = builder.AddNamedSystem("state_order", MatrixGain(coordinates.state_permutation))
    builder.Connect(plant.get_state_output_port(), state.get_input_port())
    measured = state.get_output_port()
    if drives is not None:
        actuation_input = drives.command(builder, actuation_input)
        measured = drives.measurement(builder, plant, measured)
    builder.ExportInput(actuation_input, "actuation")
    builder.ExportOutput(measured, "measured_state")

    contact = builder.AddNamedSystem(
        "foot_contact", FootContact(plant, instance, robot.foot_bodies)
    )
    builder.Connect(plant.get_contact_results_output_port(), contact.get_input_port())
    builder.ExportOutput(contact.GetOutputPort("contact_forces"), "contact_forces")
    builder.ExportOutput(contact.GetOutputPort("nonfoot_contact"), "nonfoot_contact")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    # The instance's velocities, in station order.
    instance_v = list(plant.GetVelocitiesFromArray(instance, np.arange(plant.num_velocities())))
    order = np.zeros((len(robot.station_joints), len(instance_v)))
    for i, index in enumerate(coordinates.v_index):
        order[i, instance_v.index(index)] = 1.0
    generalized = builder.AddNamedSystem("contact_force_order", MatrixGain(order))
    builder.Connect(
        plant.get_generalized_contact_forces_output_port(instance), generalized.get_input_port()
    )
    builder.ExportOutput(generalized.get_output_port(), "generalized_contact_forces")

    # The boom's prismatic joints hip_x, hip_z act at the hip, so a hip force
    # [F_x, F_z] is exactly their generalized force.
    hip = builder.AddNamedSystem("hip_force", MatrixGain(coordinates.hip_force_matrix))
    applied = hip.get_output_port()
    if drives is not None:
        applied = drives.forces(builder, plant, applied)
        if drives.torque_output is not None:
            builder.ExportOutput(drives.torque_output, "drive_torque")
    builder.Connect(applied, plant.get_applied_generalized_force_input_port())
    builder.ExportInput(hip.get_input_port(), "hip_force")

    if meshcat is not None:
        add_visualization(
            builder, plant, scene_graph, meshcat, state.get_output_port(), robot=robot
        )

    station = SaurianStation(builder, world, robot, plant=plant)
    station.set_name("saurian_station")
    return station


def loop_delay_s(scenario: "Scenario") -> float:
    """How long after its measurement a command starts to act (s), in the
    world `scenario.station` declares: the delay the sampled GPI is designed
    for (`control.gpi.gpi_design`).

    A discrete plant steps from the command held before the tick's update,
    one plant step (`plant_config.time_step`, at most the period); the rigid
    model's continuous integration takes the new command at once; a sensing
    delay adds its periods. On CAN hardware the command goes out at the tick
    after the one that computed it, from the replies of the tick before, and
    real drives answer with the state at a command's arrival: a period more
    than the simulation of the scenario's `plant` (two periods for the
    default plant). In lockstep (`realtime_rate: 0`) the emulator steps that
    plant with a command before it answers: the simulation's delay.
    """
    period = scenario.controller.period_s
    world = scenario.station
    if isinstance(world, CanHardware):
        simulated = loop_delay_s(scenario.simulated())
        return simulated if world.realtime_rate == 0 else period + simulated
    sensing = scenario.plant.actuators.sensing.delay_periods * period
    if isinstance(world, Rigid):
        return sensing
    return min(scenario.plant_config.time_step, period) + sensing


def contact_sensing(scenario: "Scenario") -> ContactSensing | None:
    """Returns how the station's `generalized_contact_forces` arise, or None
    on CAN hardware (no foot forces are measured).

    The contact plant: forces on the URDF's foot spheres, of the discrete
    step that produced the state. The rigid model: point feet, at the state.
    """
    if isinstance(scenario.station, CanHardware):
        return None
    if isinstance(scenario.station, Rigid):
        return ContactSensing()
    radius, center = load_robot(scenario.robot).foot_sphere(scenario.plant.model)
    return ContactSensing(radius_m=radius, center_m=center, lagged=True)


def set_station_state(
    station: SaurianStation, station_context, q_station, v_station, stance=0
) -> None:
    """Sets the simulated robot from station-order q (7) and v (7); returns None.

    q is [hip_x, hip_z, q_T, h_l, h_r, k_l, k_r] (m, m, then rad) and v its
    rates (m/s, rad/s); `station_context` is the station's own context
    (`station.GetMyMutableContextFromRoot(root_context)`).

    `stance` (0 left, 1 right) only matters for the rigid model, whose state
    is pinned at that foot.
    """
    if isinstance(station.world, Rigid):
        walker = station.walker
        walker.set_station_state(
            station.GetMutableSubsystemContext(walker, station_context),
            q_station,
            v_station,
            stance,
        )
        return
    plant = station.plant
    coordinates = CoordinateMap(plant, station.robot)
    plant_context = station.GetMutableSubsystemContext(plant, station_context)
    plant.SetPositions(plant_context, coordinates.plant_q(q_station))
    plant.SetVelocities(plant_context, coordinates.plant_v(v_station))
    settle_drives(station, station_context)
