"""The Saurian model: its URDF, its parameters, and the coordinate maps.

Everything that simulates, controls or designs gaits loads the robot through
`add_saurian`, so there is one model. Parameter variants (scaled masses and
inertias, for model-mismatch studies) are applied to the parsed URDF text, so
that they become the plant's *default* parameters and every context sees them.
"""

import dataclasses
import functools
import xml.etree.ElementTree as ET

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from saurian_drake.model.resources import urdf_path

URDF_PATH = urdf_path("saurian.urdf")

# The station's coordinate order (conventions note): boom, then the joints.
BOOM_JOINTS = ("hip_x", "hip_z", "torso_pitch")
ACTUATED_JOINTS = ("left_hip", "right_hip", "left_knee", "right_knee")
STATION_JOINTS = BOOM_JOINTS + ACTUATED_JOINTS
FOOT_BODIES = ("left_foot", "right_foot")

GRAVITY = 9.81  # m/s²
TORQUE_LIMIT_NM = 5.0  # eq. (52)
FRICTION_COEFFICIENT = 0.6  # eq. (51)


@dataclasses.dataclass
class LinkScale:
    """Factors on one link's Table 1 figures (1.0 is the nominal robot)."""

    # Factor on the link's mass.
    mass: float = 1.0
    # Factor on the link's rotational inertia about its centre of mass.
    inertia: float = 1.0


@dataclasses.dataclass
class ModelParameters:
    """A parameter variant of the robot; both legs are scaled alike.

    Each link's LinkScale holds dimensionless factors on its Table 1 mass
    (kg) and rotational inertia (kg·m²); the default is the nominal robot.
    """

    torso: LinkScale = dataclasses.field(default_factory=LinkScale)
    thigh: LinkScale = dataclasses.field(default_factory=LinkScale)
    shin: LinkScale = dataclasses.field(default_factory=LinkScale)

    def scale_of(self, link_name: str) -> LinkScale | None:
        """The scale that applies to a URDF link, or None for massless links."""
        for part in ("torso", "thigh", "shin"):
            if link_name.endswith(part):
                return getattr(self, part)
        return None

    def key(self) -> tuple:
        """A hashable key, for caching models per variant."""
        return tuple((s.mass, s.inertia) for s in (self.torso, self.thigh, self.shin))


# Keep the `drake:` prefix when the URDF is written back (Drake's parser
# matches it literally).
ET.register_namespace("drake", "http://drake.mit.edu")


@functools.lru_cache(maxsize=16)
def _urdf_text(key: tuple) -> str:
    torso, thigh, shin = (LinkScale(*k) for k in key)
    parameters = ModelParameters(torso=torso, thigh=thigh, shin=shin)
    tree = ET.parse(URDF_PATH)
    for link in tree.getroot().iter("link"):
        scale = parameters.scale_of(link.get("name"))
        inertial = link.find("inertial")
        if scale is None or inertial is None:
            continue
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * scale.mass))
        inertia = inertial.find("inertia")
        for name in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
            inertia.set(name, repr(float(inertia.get(name)) * scale.inertia))
    return ET.tostring(tree.getroot(), encoding="unicode")


def urdf_text(parameters: ModelParameters | None = None) -> str:
    """The robot's URDF with the variant's masses and inertias."""
    return _urdf_text((parameters or ModelParameters()).key())


def foot_sphere(parameters: ModelParameters | None = None) -> tuple[float, float]:
    """(radius, height of its centre above the foot frame) of the feet's
    collision spheres (m), from the URDF; both feet must agree."""
    root = ET.fromstring(urdf_text(parameters))
    found = set()
    for link in root.iter("link"):
        if link.get("name") not in FOOT_BODIES:
            continue
        sphere = link.find("collision/geometry/sphere")
        origin = link.find("collision/origin")
        offset = [float(x) for x in (origin.get("xyz") if origin is not None else "0 0 0").split()]
        if sphere is None or offset[0] != 0 or offset[1] != 0:
            raise ValueError(f"{link.get('name')}: expected a sphere on the foot frame's z axis")
        found.add((float(sphere.get("radius")), offset[2]))
    if len(found) != 1:
        raise ValueError(f"the feet's collision spheres differ or are missing: {found}")
    return found.pop()


def add_saurian(plant: MultibodyPlant, parameters: ModelParameters | None = None):
    """Adds the robot to an unfinalized plant; returns its model instance."""
    for scale in dataclasses.astuple(parameters or ModelParameters()):
        if not all(np.isfinite(scale)) or min(scale) <= 0:
            raise ValueError(f"mass and inertia scales must be positive, got {scale}")
    (instance,) = Parser(plant).AddModelsFromString(urdf_text(parameters), "urdf")
    return instance


class CoordinateMap:
    """Index maps between a finalized plant's q, v and the station's order.

    The station order is `STATION_JOINTS`: [hip_x, hip_z, q_T, h_l, h_r, k_l,
    k_r]. The plant may number its coordinates differently; these maps never
    assume it does not.
    """

    def __init__(self, plant: MultibodyPlant):
        self.q_index = np.array([plant.GetJointByName(n).position_start() for n in STATION_JOINTS])
        self.v_index = np.array([plant.GetJointByName(n).velocity_start() for n in STATION_JOINTS])
        self.num_positions = plant.num_positions()
        self.num_velocities = plant.num_velocities()
        # Permutation P with x_station = P @ x_plant, for x = [q; v].
        n = len(STATION_JOINTS)
        self.state_permutation = np.zeros((2 * n, plant.num_multibody_states()))
        for i, (iq, iv) in enumerate(zip(self.q_index, self.v_index)):
            self.state_permutation[i, iq] = 1.0
            self.state_permutation[n + i, self.num_positions + iv] = 1.0
        # Actuation: u_plant = A @ u_station, u_station = [h_l, h_r, k_l, k_r].
        self.actuation_matrix = np.zeros((plant.num_actuators(), 4))
        for j, name in enumerate(ACTUATED_JOINTS):
            actuator = plant.GetJointActuatorByName(f"{name}_motor")
            self.actuation_matrix[int(actuator.input_start()), j] = 1.0

        # Hip force [F_x, F_z] -> generalized forces (on hip_x and hip_z).
        self.hip_force_matrix = np.zeros((self.num_velocities, 2))
        self.hip_force_matrix[self.v_index[0], 0] = 1.0
        self.hip_force_matrix[self.v_index[1], 1] = 1.0

    def plant_q(self, q_station: np.ndarray) -> np.ndarray:
        q = np.zeros(self.num_positions)
        q[self.q_index] = q_station
        return q

    def plant_v(self, v_station: np.ndarray) -> np.ndarray:
        v = np.zeros(self.num_velocities)
        v[self.v_index] = v_station
        return v
