"""A robot: its folder of data, its URDF, its parameter variants and coordinate maps.

A robot is a folder (`urdf/<name>/` in the repository, shipped in the wheel,
or any folder of a user's) holding a URDF in the project's conventions
(`docs/conventions.md`) and a robot file, `robot.yaml`, loaded with
`yaml_load_typed` into `RobotFile`: which URDF joints and links play which
role, the robot's limits, its drives, the bounds of its gait design, when it
has fallen, its gait libraries and, if it has one, its CAN map. No robot's
name or number lives in the code: `load_robot(name or folder)` reads them.

Everything that simulates, controls or designs gaits loads a robot through
`Robot.add_to`, so there is one model per robot. Parameter variants (scaled
masses and inertias, for model-mismatch studies) are applied to the parsed
URDF text, so that they become the plant's *default* parameters and every
context sees them.
"""

import dataclasses
import functools
import hashlib
import typing
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from saurian_drake.errors import FieldError, SaurianError
from saurian_drake.model.resources import robot_folder, shipped_robots

GRAVITY = 9.81  # m/s²

# The robot the API means when none is named.
DEFAULT_ROBOT = "saurian"
ROBOT_FILE = "robot.yaml"


class RobotError(SaurianError):
    """A robot that cannot be loaded: no such robot, or a bad robot file or URDF."""


@functools.lru_cache(maxsize=1)
def _default_file() -> dict:
    path = robot_folder(DEFAULT_ROBOT) / ROBOT_FILE
    return yaml.safe_load(path.read_text(encoding="utf-8"))


def default_can_drive(field: str):
    """A field of the default robot's first CAN drive (its CAN map read as
    plain YAML): the default of `hardware.config.Drive`'s robot fields."""
    path = robot_folder(DEFAULT_ROBOT) / _default_file()["can_map"]
    return yaml.safe_load(path.read_text(encoding="utf-8"))["drives"][0][field]


def default_value(path: str):
    """A value of the default robot's file by its dotted path (e.g.
    "fall.min_hip_height_m"): the default of a config field that is the
    robot's, so that the number lives in the robot's folder only. (Read as
    plain YAML: the typed robot file's own defaults come from here.)"""
    value = _default_file()
    for key in path.split("."):
        value = value[key]
    return value


@dataclasses.dataclass
class JointNames:
    """The URDF's joint for each role (station order: the boom's three, then
    the actuated four, `docs/conventions.md`)."""

    # The boom: prismatic along x, prismatic along z, the torso's pitch q_T.
    hip_x: str = ""
    hip_z: str = ""
    torso_pitch: str = ""
    # The actuated joints: thigh relative to torso (hip), shin to thigh (knee).
    left_hip: str = ""
    right_hip: str = ""
    left_knee: str = ""
    right_knee: str = ""


@dataclasses.dataclass
class LinkNames:
    """The URDF's link for each role."""

    # The link the torso pitches on (the drives' rotors ride on it).
    boom: str = ""
    torso: str = ""
    left_thigh: str = ""
    right_thigh: str = ""
    left_shin: str = ""
    right_shin: str = ""
    # Massless links whose frames are the point feet.
    left_foot: str = ""
    right_foot: str = ""


@dataclasses.dataclass
class DriveFacts:
    """The robot's joint drives (all four alike)."""

    # Motor turns per joint turn.
    gear_ratio: float = 1.0
    # The rotor's inertia, motor side (kg·m²); the joint feels gear_ratio² times it.
    rotor_inertia_kg_m2: float = 0.0


@dataclasses.dataclass
class GaitLimits:
    """The robot's bounds for gait design (eqs. 46-54), in `DesignSettings`'
    names; `saurian design-gaits` may override each."""

    # Smallest normal force on the stance foot, eq. (50) (N).
    min_normal_force_N: float = 0.0
    # Peak of the swing-foot clearance profile 4 c s (1 - s) (m).
    clearance_m: float = 0.0
    # Highest the swing foot may rise above the stance foot (m).
    max_swing_foot_height_m: float = 0.0
    # Joint bounds of the gait, inside the URDF's limits (rad).
    hip_bounds_rad: typing.List[float] = dataclasses.field(default_factory=list)
    knee_bounds_rad: typing.List[float] = dataclasses.field(default_factory=list)
    # Smallest |Θ̇| anywhere on the step (rad/s).
    min_theta_rate: float = 0.0
    # Vertical foot speed at lift-off and touchdown at least (m/s).
    min_foot_speed_mps: float = 0.0
    # Fastest the swing foot may come down at touchdown (m/s).
    max_touchdown_speed_mps: float = 0.0
    # Bound on every actuated joint rate along the step (rad/s).
    max_joint_rate_radps: float = 0.0
    # The step lengths of the robot's library, [first, last] (m), and their
    # spacing (m).
    step_lengths_m: typing.List[float] = dataclasses.field(default_factory=list)
    step_length_spacing_m: float = 0.0


@dataclasses.dataclass
class GaitLibraryFile:
    """One of the robot's gait libraries: a file `saurian design-gaits` wrote."""

    # Its name, as a scenario's `gait.library` names it.
    name: str = ""
    # The file, relative to the robot's folder.
    file: str = ""
    # What it is, for `saurian gaits` and the docs.
    description: str = ""
    # What `saurian design-gaits --update-shipped NAME` designs it with: the
    # average speed over a step (m/s; none: free, the least effort) and the
    # surfaces' degree in Θ and in sl.
    speed_target_mps: typing.Optional[float] = None
    surface_degree: int = 4


@dataclasses.dataclass
class WalkDefaults:
    """What a scenario of this robot takes unless it says otherwise."""

    # The gait library (one of `libraries`' names).
    library: str = ""
    # Target and initial step length (m).
    step_length_m: float = 0.0


@dataclasses.dataclass
class FallLimits:
    """When a walk counts as a fall (it then ends): a scenario's `fall`."""

    # Lowest hip height above the ground below it (m).
    min_hip_height_m: float = dataclasses.field(
        default_factory=lambda: default_value("fall.min_hip_height_m")
    )
    # Largest |torso pitch| (rad).
    max_torso_pitch_rad: float = dataclasses.field(
        default_factory=lambda: default_value("fall.max_torso_pitch_rad")
    )

    def __post_init__(self):
        for name in ("min_hip_height_m", "max_torso_pitch_rad"):
            if getattr(self, name) <= 0:
                raise FieldError(name, f"must be positive, got {getattr(self, name)!r}")


@dataclasses.dataclass
class RobotFile:
    """A robot's `robot.yaml`. Units SI, as the names say."""

    # The robot's name (shown in reports).
    name: str = ""
    # Its URDF, relative to the folder.
    urdf: str = ""
    joints: JointNames = dataclasses.field(default_factory=JointNames)
    links: LinkNames = dataclasses.field(default_factory=LinkNames)
    # Largest torque of any joint, eq. (52) (N·m).
    torque_limit_Nm: float = 0.0
    # Friction coefficient of the feet on the ground, eq. (51).
    friction_coefficient: float = 0.0
    drives: DriveFacts = dataclasses.field(default_factory=DriveFacts)
    gait_design: GaitLimits = dataclasses.field(default_factory=GaitLimits)
    fall: FallLimits = dataclasses.field(default_factory=FallLimits)
    libraries: typing.List[GaitLibraryFile] = dataclasses.field(default_factory=list)
    walk: WalkDefaults = dataclasses.field(default_factory=WalkDefaults)
    # The robot is the paper's: its walks report the paper's figures beside theirs.
    is_the_papers: bool = False
    # Its CAN map, relative to the folder: the `drives` of a `station:
    # !CanHardware {...}` that names none (ids, directions, gears, limits).
    can_map: str = ""
    # Why the robot has no CAN map, in one line for `saurian hardware`
    # (exactly one of can_map and this is given).
    no_can_map_reason: str = ""


@dataclasses.dataclass
class LinkScale:
    """Factors on one link's mass and rotational inertia (1.0 is the nominal robot)."""

    # Factor on the link's mass.
    mass: float = 1.0
    # Factor on the link's rotational inertia about its centre of mass.
    inertia: float = 1.0


@dataclasses.dataclass
class ModelParameters:
    """A parameter variant of a robot; both legs are scaled alike.

    Each part's LinkScale holds dimensionless factors on its links' URDF
    mass (kg) and rotational inertia (kg·m²); the default is the nominal robot.
    """

    torso: LinkScale = dataclasses.field(default_factory=LinkScale)
    thigh: LinkScale = dataclasses.field(default_factory=LinkScale)
    shin: LinkScale = dataclasses.field(default_factory=LinkScale)

    def key(self) -> tuple:
        """A hashable key, for caching models per variant."""
        return tuple((s.mass, s.inertia) for s in (self.torso, self.thigh, self.shin))

    @classmethod
    def from_key(cls, key: tuple) -> "ModelParameters":
        torso, thigh, shin = (LinkScale(*k) for k in key)
        return cls(torso=torso, thigh=thigh, shin=shin)


# The parts a ModelParameters scales, in field order.
PARTS = tuple(f.name for f in dataclasses.fields(ModelParameters))

# Keep the `drake:` prefix when the URDF is written back (Drake's parser
# matches it literally).
ET.register_namespace("drake", "http://drake.mit.edu")


def _missing(config, path: str) -> list[str]:
    """The text and number fields of a robot file left at their empty default."""
    out = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            out += _missing(value, f"{path}{f.name}.")
        elif value == "" and f.name not in ("can_map", "no_can_map_reason"):
            out.append(path + f.name)
    return out


def _problem(f: RobotFile) -> str | None:
    """What is wrong between a robot file's fields, as "field 'x': why", or None."""
    for name in ("torque_limit_Nm", "friction_coefficient"):
        if not getattr(f, name) > 0:
            return f"field '{name}': must be positive, got {getattr(f, name)!r}"
    design = f.gait_design
    lengths = design.step_lengths_m
    if len(lengths) != 2 or not 0 < lengths[0] <= lengths[1]:
        return f"field 'gait_design.step_lengths_m': needs [first, last] > 0, got {lengths!r}"
    for name in ("hip_bounds_rad", "knee_bounds_rad"):
        bounds = getattr(design, name)
        if len(bounds) != 2 or not bounds[0] < bounds[1]:
            return f"field 'gait_design.{name}': needs [lo, hi] with lo < hi, got {bounds!r}"
    if bool(f.can_map) == bool(f.no_can_map_reason):
        return "field 'can_map': give either it or no_can_map_reason (why there is none)"
    names = [library.name for library in f.libraries]
    if f.walk.library not in names:
        return f"field 'walk.library': {f.walk.library!r} is not one of `libraries` ({names})"
    return None


class Robot:
    """A loaded robot (`load_robot`): its file, its URDF and what derives from them.

    Station order (`station_joints`): [hip_x, hip_z, q_T, h_l, h_r, k_l, k_r]
    by role, the URDF's names of those joints.
    """

    def __init__(self, folder: Path):
        self.folder = Path(folder).resolve()
        path = self.folder / ROBOT_FILE
        if not path.is_file():
            raise RobotError(
                f"{self.folder}: no {ROBOT_FILE} (a robot folder holds its URDF and it)"
            )
        try:
            self.file = yaml_load_typed(schema=RobotFile, filename=str(path))
        except (RuntimeError, ValueError) as e:
            raise RobotError(f"{path}: {e}") from None
        missing = _missing(self.file, "")
        if missing:
            raise RobotError(f"{path}: field '{missing[0]}': needs a value")
        why = _problem(self.file)
        if why is not None:
            raise RobotError(f"{path}: {why}")
        self.path = path
        self.name = self.file.name
        self.urdf_path = self.folder / self.file.urdf
        if not self.urdf_path.is_file():
            raise RobotError(f"{path}: field 'urdf': no such file {self.urdf_path}")
        j, links = self.file.joints, self.file.links
        self.boom_joints = (j.hip_x, j.hip_z, j.torso_pitch)
        self.actuated_joints = (j.left_hip, j.right_hip, j.left_knee, j.right_knee)
        self.station_joints = self.boom_joints + self.actuated_joints
        self.foot_bodies = (links.left_foot, links.right_foot)
        # The links each part of a ModelParameters scales.
        self.part_links = {
            "torso": (links.torso,),
            "thigh": (links.left_thigh, links.right_thigh),
            "shin": (links.left_shin, links.right_shin),
        }
        self.torque_limit_Nm = self.file.torque_limit_Nm
        self.friction_coefficient = self.file.friction_coefficient
        # The drives' inertia as the joint feels it, G²·J (kg·m²).
        self.reflected_inertia_kg_m2 = self.file.drives.gear_ratio**2 * (
            self.file.drives.rotor_inertia_kg_m2
        )
        self.key = hashlib.sha256(path.read_bytes() + self.urdf_path.read_bytes()).hexdigest()[:16]
        self._check_urdf()

    def __repr__(self):
        return f"Robot({self.name!r}, {str(self.folder)!r})"

    def __reduce__(self):  # by its folder: a robot travels by pickle as its name
        return load_robot, (str(self.folder),)

    def _check_urdf(self):
        plant = MultibodyPlant(time_step=0.0)
        try:
            Parser(plant).AddModelsFromString(self.urdf_text(), "urdf")
        except RuntimeError as e:
            raise RobotError(f"{self.urdf_path}: {e}") from None
        for role, name in dataclasses.asdict(self.file.joints).items():
            if not plant.HasJointNamed(name):
                raise RobotError(
                    f"{self.path}: field 'joints.{role}': no joint {name!r} in the URDF"
                )
        for role, name in dataclasses.asdict(self.file.links).items():
            if not plant.HasBodyNamed(name):
                raise RobotError(f"{self.path}: field 'links.{role}': no link {name!r} in the URDF")
        names = [self.actuator_name(plant, name) for name in self.actuated_joints]
        for joint, name in zip(self.actuated_joints, names):
            if name is None:
                raise RobotError(f"{self.urdf_path}: joint {joint!r} has no actuator")
        # The actuators of the actuated joints, in station order.
        self.actuator_names = tuple(names)

    @staticmethod
    def actuator_name(plant: MultibodyPlant, joint_name: str) -> str | None:
        """The name of the actuator of a joint of `plant`, or None."""
        for index in plant.GetJointActuatorIndices():
            actuator = plant.get_joint_actuator(index)
            if actuator.joint().name() == joint_name:
                return actuator.name()
        return None

    def part_of(self, link_name: str) -> str | None:
        """The ModelParameters part that scales a link, or None."""
        for part, names in self.part_links.items():
            if link_name in names:
                return part
        return None

    @property
    def can_map_path(self) -> Path | None:
        """The robot's CAN map file, or None if it has none."""
        return self.folder / self.file.can_map if self.file.can_map else None

    def library_path(self, name: str) -> Path | None:
        """The file of the robot's library `name`, or None if it has none of that name."""
        for library in self.file.libraries:
            if library.name == name:
                return self.folder / library.file
        return None

    @property
    def library_names(self) -> tuple[str, ...]:
        return tuple(library.name for library in self.file.libraries)

    def urdf_text(self, parameters: ModelParameters | None = None) -> str:
        """The robot's URDF with the variant's masses and inertias."""
        return _urdf_text(self, (parameters or ModelParameters()).key())

    def foot_sphere(self, parameters: ModelParameters | None = None) -> tuple[float, float]:
        """(radius, height of its centre above the foot frame) of the feet's
        collision spheres (m), from the URDF; both feet must agree."""
        root = ET.fromstring(self.urdf_text(parameters))
        found = set()
        for link in root.iter("link"):
            if link.get("name") not in self.foot_bodies:
                continue
            sphere = link.find("collision/geometry/sphere")
            origin = link.find("collision/origin")
            xyz = origin.get("xyz") if origin is not None else "0 0 0"
            offset = [float(x) for x in xyz.split()]
            if sphere is None or offset[0] != 0 or offset[1] != 0:
                raise RobotError(
                    f"{self.urdf_path}: {link.get('name')}: expected a sphere on the foot "
                    "frame's z axis"
                )
            found.add((float(sphere.get("radius")), offset[2]))
        if len(found) != 1:
            raise RobotError(
                f"{self.urdf_path}: the feet's collision spheres differ or are missing"
            )
        return found.pop()

    def add_to(self, plant: MultibodyPlant, parameters: ModelParameters | None = None):
        """Adds the robot to an unfinalized plant; returns its model instance."""
        for scale in dataclasses.astuple(parameters or ModelParameters()):
            if not all(np.isfinite(scale)) or min(scale) <= 0:
                raise ValueError(f"mass and inertia scales must be positive, got {scale}")
        (instance,) = Parser(plant).AddModelsFromString(self.urdf_text(parameters), "urdf")
        return instance

    @functools.cached_property
    def torso_top_m(self) -> float:
        """How far the torso's drawing reaches above the hip (m): the top of
        its visual boxes and cylinders in the URDF, for stick figures."""
        root = ET.parse(self.urdf_path).getroot()
        top = 0.0
        for link in root.iter("link"):
            if link.get("name") != self.file.links.torso:
                continue
            for visual in link.iter("visual"):
                origin = visual.find("origin")
                z = float((origin.get("xyz") if origin is not None else "0 0 0").split()[2])
                box, cylinder = visual.find("geometry/box"), visual.find("geometry/cylinder")
                if box is not None:
                    top = max(top, z + float(box.get("size").split()[2]) / 2)
                if cylinder is not None:
                    top = max(top, z + float(cylinder.get("length")) / 2)
        return top

    def value(self, path: str):
        """A value of the robot file by its dotted path (e.g. "fall.min_hip_height_m"),
        the paths `default_value` reads for the default robot."""
        value = self.file
        for key in path.split("."):
            value = getattr(value, key)
        return value

    def stick_links(self) -> tuple[str, ...]:
        """Frames of a stick figure: hip (torso), knees (shins), feet."""
        links = self.file.links
        return (
            links.torso,
            links.left_shin,
            links.left_foot,
            links.right_shin,
            links.right_foot,
        )


@functools.lru_cache(maxsize=32)
def _urdf_text(robot: Robot, key: tuple) -> str:
    parameters = ModelParameters.from_key(key)
    tree = ET.parse(robot.urdf_path)
    for link in tree.getroot().iter("link"):
        part = robot.part_of(link.get("name"))
        inertial = link.find("inertial")
        if part is None or inertial is None:
            continue
        scale = getattr(parameters, part)
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * scale.mass))
        inertia = inertial.find("inertia")
        for name in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
            inertia.set(name, repr(float(inertia.get(name)) * scale.inertia))
    return ET.tostring(tree.getroot(), encoding="unicode")


@functools.lru_cache(maxsize=None)
def _load(folder: str) -> Robot:
    return Robot(Path(folder))


def load_robot(robot: "str | Path | Robot | None" = None) -> "Robot":
    """Returns the Robot of a name (a shipped robot: `shipped_robots()`), of a
    folder, or as it is; None is the default robot. Loaded once per process."""
    if isinstance(robot, Robot):
        return robot
    if robot is None:
        robot = DEFAULT_ROBOT
    text = str(robot)
    if text in shipped_robots():
        return _load(str(robot_folder(text).resolve()))
    path = Path(text)
    if path.is_file() and path.name == ROBOT_FILE:
        path = path.parent
    if not path.is_dir():
        raise RobotError(
            f"{text!r} is neither a shipped robot ({', '.join(shipped_robots())}) "
            f"nor a robot folder (a folder with a {ROBOT_FILE} and its URDF)"
        )
    return _load(str(path.resolve()))


class CoordinateMap:
    """Index maps between a finalized plant's q, v and the station's order.

    The station order is the robot's `station_joints`: [hip_x, hip_z, q_T,
    h_l, h_r, k_l, k_r]. The plant may number its coordinates differently;
    these maps never assume it does not.
    """

    def __init__(self, plant: MultibodyPlant, robot: Robot | None = None):
        robot = load_robot(robot)
        joints = robot.station_joints
        self.q_index = np.array([plant.GetJointByName(n).position_start() for n in joints])
        self.v_index = np.array([plant.GetJointByName(n).velocity_start() for n in joints])
        self.num_positions = plant.num_positions()
        self.num_velocities = plant.num_velocities()
        # Permutation P with x_station = P @ x_plant, for x = [q; v].
        n = len(joints)
        self.state_permutation = np.zeros((2 * n, plant.num_multibody_states()))
        for i, (iq, iv) in enumerate(zip(self.q_index, self.v_index)):
            self.state_permutation[i, iq] = 1.0
            self.state_permutation[n + i, self.num_positions + iv] = 1.0
        # Actuation: u_plant = A @ u_station, u_station = [h_l, h_r, k_l, k_r].
        self.actuation_matrix = np.zeros((plant.num_actuators(), 4))
        for j, name in enumerate(robot.actuator_names):
            actuator = plant.GetJointActuatorByName(name)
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
