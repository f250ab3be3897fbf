"""Typed scenarios: one YAML file per experiment, loaded with yaml_load_typed.

A scenario is a tree of dataclasses with a default for every field, so a file
names only what differs from the nominal robot on flat ground. Variants are
chosen with YAML tags, e.g. `terrain: !Stairs {steps: [...]}`.

Errors are reported as `ScenarioError("FILE: field 'a.b[2].c': why")`: the raw
YAML is checked against the schema before it is loaded, so that an unknown
key, a wrong type or a bad value names the field it is in.
"""

import dataclasses
import math
import re
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from saurian_drake.errors import ScenarioError
from saurian_drake.gaits.library import LIBRARIES, GaitLibraryError, read_library
from saurian_drake.model.robot import FRICTION_COEFFICIENT, TORQUE_LIMIT_NM, ModelParameters
from saurian_drake.systems import actuators
from saurian_drake.systems.actuators import Actuators
from saurian_drake.systems.control.impact import ImpactDetectorConfig
from saurian_drake.systems.control.trajectory import TrajectoryConfig
from saurian_drake.systems.disturbances import Disturbances
from saurian_drake.systems.hardware.config import CanHardware
from saurian_drake.systems.schedule import StepLengthChange


@dataclasses.dataclass
class ContactParameters:
    """Point contact between the robot and the terrain (effective values)."""

    # Effective normal stiffness of a foot on the ground (N/m).
    stiffness_N_per_m: float = 1.0e6
    # Hunt-Crossley dissipation (s/m).
    dissipation_s_per_m: float = 20.0
    # Coulomb friction coefficient (static and dynamic).
    friction: float = FRICTION_COEFFICIENT


@dataclasses.dataclass
class PlantConfig:
    """The simulated robot."""

    # "contact": the MultibodyPlant with point contact on the terrain;
    # "rigid": the pinned model with rigid impacts (eqs. 1, 7-10).
    kind: str = "contact"
    # Discrete time step of the plant (s).
    time_step_s: float = 1.0e-3
    # Drake's discrete contact approximation: tamsi, sap, similar or lagged.
    discrete_contact_approximation: str = "tamsi"
    # Masses and inertias of the simulated robot (the real one, in studies).
    model: ModelParameters = dataclasses.field(default_factory=ModelParameters)
    contact: ContactParameters = dataclasses.field(default_factory=ContactParameters)
    # The physical robot's imperfections (Sec. 6.5), all off by default.
    actuators: Actuators = dataclasses.field(default_factory=Actuators)


@dataclasses.dataclass
class Flat:
    """Level ground at height 0."""


@dataclasses.dataclass
class Slope:
    # Inclination (rad); positive is uphill in the walking direction.
    angle_rad: float = 0.0
    # Horizontal length of this slope (m).
    length_m: float = 0.5
    # Height change at the start of this slope, a stair edge (m); + is up.
    height_m: float = 0.0


@dataclasses.dataclass
class Slopes:
    """Level ground until start_x_m, then the slopes in order, then level.

    A slope may start with a height change (`height_m`), so one walk can have
    both slopes and stairs.
    """

    segments: typing.List[Slope] = dataclasses.field(default_factory=list)
    # Where the first slope starts (m).
    start_x_m: float = 0.5


@dataclasses.dataclass
class Step:
    # Height change at the start of this step (m); positive is up.
    height_m: float = 0.0
    # Horizontal length of the step's tread (m).
    length_m: float = 0.3


@dataclasses.dataclass
class Stairs:
    """Level ground until start_x_m, then steps up or down, then level."""

    steps: typing.List[Step] = dataclasses.field(default_factory=list)
    # Where the first height change is (m).
    start_x_m: float = 0.5


@dataclasses.dataclass
class Rough:
    """Seeded random ground: a piecewise-linear profile of random heights."""

    # Seed of the random heights (the same seed gives the same ground).
    seed: int = 0
    # Heights are uniform in [-amplitude_m, amplitude_m].
    amplitude_m: float = 0.005
    # Horizontal distance between the profile's vertices (m).
    segment_length_m: float = 0.1
    # Where the rough part starts, and its length (m).
    start_x_m: float = 0.5
    length_m: float = 5.0


Terrain = typing.Union[Flat, Slopes, Stairs, Rough]


@dataclasses.dataclass
class InitialState:
    """The robot at rest at t = 0."""

    # Hip position along the walk (m).
    hip_x_m: float = 0.0
    # Height of the lowest foot above the terrain below it (m).
    clearance_m: float = 0.0
    # Torso pitch q_T (rad).
    torso_pitch_rad: float = 0.0
    # Joint angles [h_l, h_r, k_l, k_r] (rad).
    joints_rad: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])


@dataclasses.dataclass
class JointHold:
    """A saturated PD that holds the joints at a posture (tests, drop)."""

    # Posture [h_l, h_r, k_l, k_r] (rad); empty holds the initial joints.
    posture_rad: typing.List[float] = dataclasses.field(default_factory=list)
    # Proportional gain (N·m/rad) and derivative gain (N·m·s/rad).
    kp_Nm_per_rad: float = 40.0
    kd_Nms_per_rad: float = 1.0


@dataclasses.dataclass
class ControllerConfig:
    """The GPI controller (Sec. 3) and its sampling."""

    # Closed-loop roots of the dominant polynomial (33) (1/s), Sec. 6.
    roots: typing.List[float] = dataclasses.field(
        default_factory=lambda: [-40.0, -50.0, -60.0, -65.0, -70.0, -75.0]
    )
    # Sampling period of the controller, generator and detector (s).
    period_s: float = 1.0e-3
    # Torque saturation of every joint (N·m), eq. (52).
    torque_limit_Nm: float = TORQUE_LIMIT_NM
    # The controller's own model (feedback linearization, z⁻); it stays
    # nominal when the simulated robot's masses change.
    internal_model: ModelParameters = dataclasses.field(default_factory=ModelParameters)
    # The drives' reflected inertia G²·J its model adds on each joint
    # (kg·m²; `plant.actuators`); 0 is the paper's model, without rotors.
    reflected_inertia_kg_m2: float = 0.0
    # The MIT command's kd, joint side (N·m·s/rad): each drive then closes
    # τ = τ_GPI + kd·(q̇_tick - q̇_motor) on its own encoder at its own rate
    # (each plant step in simulation), q̇_tick the rates the controller
    # measured at its latest tick; 0 sends pure torque commands, the
    # paper's controller. To the controller the loop is an inertia of about
    # kd·1.5 ms a joint, which its model may add (reflected_inertia_kg_m2).
    drive_damping_Nms_per_rad: float = 0.0
    # Torque reversals through a backlashed drive (0, the default: off).
    # When a joint's command changes sign, its magnitude is held at most
    # this (N·m) for `reversal_dwell_s`, so that the rotor crosses the play
    # slowly and meets the other flank softly; a rotor of J kg·m² crosses a
    # play b under a torque τ in about sqrt(2·b·J/τ) with the link at rest.
    reversal_torque_Nm: float = 0.0
    reversal_dwell_s: float = 0.0


@dataclasses.dataclass
class GaitConfig:
    """The adaptive trajectory generator (Sec. 5.3)."""

    # Target step length sl_d (m), within the gait library's range.
    step_length_m: float = 0.15
    # The gait whose fixed point starts the walk (m).
    initial_step_length_m: float = 0.15
    # The gait library: a shipped one, `efficient` (the least effort, 0.31-
    # 0.37 m/s) or `paper` (every gait at the paper's 0.42 m/s), or a library
    # file (relative to the working directory) that `saurian design-gaits` wrote.
    library: str = "efficient"
    # Changes of the target during the walk, e.g. [{after_step: 8,
    # step_length_m: 0.19}]: after that many completed steps sl_d becomes it.
    step_length_schedule: typing.List[StepLengthChange] = dataclasses.field(default_factory=list)
    trajectory: TrajectoryConfig = dataclasses.field(default_factory=TrajectoryConfig)
    detector: ImpactDetectorConfig = dataclasses.field(default_factory=ImpactDetectorConfig)


@dataclasses.dataclass
class FallLimits:
    """When a walk counts as a fall (it then ends)."""

    # Lowest hip height above the ground below it (m).
    min_hip_height_m: float = 0.2
    # Largest |torso pitch| (rad).
    max_torso_pitch_rad: float = 1.0


@dataclasses.dataclass
class Scenario:
    """One experiment: what `load_scenario` returns.

    Every field has a default (the nominal robot walking 20 steps on level
    ground), so a file names only what differs; units are SI, named in each
    field's name or comment.
    """

    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    terrain: Terrain = dataclasses.field(default_factory=Flat)
    initial: InitialState = dataclasses.field(default_factory=InitialState)
    # Simulated time (s).
    duration_s: float = 2.0
    # Joint hold for `saurian simulate`; none means zero torque.
    joint_hold: typing.Optional[JointHold] = None
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    gait: GaitConfig = dataclasses.field(default_factory=GaitConfig)
    disturbances: Disturbances = dataclasses.field(default_factory=Disturbances)
    fall: FallLimits = dataclasses.field(default_factory=FallLimits)
    # Support-leg exchanges a walk takes (`saurian walk --steps` overrides).
    steps: int = 20
    # The robot over CAN (the station's hardware branch, `saurian hardware`).
    hardware: CanHardware = dataclasses.field(default_factory=CanHardware)


# ---- loading and checking ---------------------------------------------------


class _TagLoader(yaml.SafeLoader):
    """Reads `!Tag {...}` as {"__tag__": "Tag", ...} for the schema check."""


def _tagged(loader, tag_suffix, node):
    if isinstance(node, yaml.MappingNode):
        value = loader.construct_mapping(node, deep=True)
    else:
        value = {}
    return {"__tag__": tag_suffix, **value}


_TagLoader.add_multi_constructor("!", _tagged)
# Read 1e5 and 1.0e6 as numbers (YAML 1.2), as yaml_load_typed does.
_TagLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)

# Fields that must be strictly positive, by name.
_POSITIVE = {
    "period_s",
    "torque_limit_Nm",
    "step_length_m",
    "initial_step_length_m",
    "tau_sl_s",
    "k_tau_per_s",
    "curvature_fade_rad",
    "min_swing_time_s",
    "contact_force_N",
    "min_hip_height_m",
    "max_torso_pitch_rad",
    "steps",
    "after_step",
    "mass",
    "inertia",
    "time_step_s",
    "stiffness_N_per_m",
    "friction",
    "length_m",
    "segment_length_m",
    "duration_s",
} | actuators.POSITIVE_FIELDS
_NON_NEGATIVE = {
    "extend_rad",
    "dissipation_s_per_m",
    "clearance_m",
    "amplitude_m",
    "kp_Nm_per_rad",
    "kd_Nms_per_rad",
    "min_step_length_m",
    "height_tolerance_m",
    "delay_s",
    "duration_s",
    "reversal_torque_Nm",
    "reversal_dwell_s",
} | actuators.NON_NEGATIVE_FIELDS
_NEGATIVE = {"roots"}
# Where a field's rule is not its name's, by path (list indices left out).
_NON_NEGATIVE_AT = {"gait.step_length_schedule.after_step"}
# Lists whose entries' field must increase strictly, by the list's name.
_INCREASING = {"step_length_schedule": "after_step"}
_CHOICES = {
    "discrete_contact_approximation": ("tamsi", "sap", "similar", "lagged"),
    "kind": ("contact", "rigid"),
}
_LENGTHS = {
    "joints_rad": (4,),
    "posture_rad": (0, 4),
    "roots": (6,),
    "hip_force_N": (2,),
    "joint_torques_Nm": (4,),
}


def check_schema(schema, raw, path: str) -> None:
    """Raises ScenarioError(message) naming the first bad field under path."""
    where = f"field '{path}'" if path else "the top level"
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin is typing.Union:
        options = [a for a in args if a is not type(None)]
        if raw is None and type(None) in args:
            return
        if len(options) == 1:
            return check_schema(options[0], raw, path)
        names = [o.__name__ for o in options]
        tag = raw.get("__tag__") if isinstance(raw, dict) else None
        if tag is None:
            raise ScenarioError(f"{where}: needs a tag, one of !{', !'.join(names)}")
        if tag not in names:
            raise ScenarioError(
                f"{where}: unknown tag !{tag}; expected one of !{', !'.join(names)}"
            )
        return check_schema(options[names.index(tag)], raw, path)
    if origin in (list, typing.List):
        if not isinstance(raw, list):
            raise ScenarioError(f"{where}: expected a list, got {raw!r}")
        for i, item in enumerate(raw):
            check_schema(args[0], item, f"{path}[{i}]")
        name = path.rsplit(".", 1)[-1]
        if name in _LENGTHS and len(raw) not in _LENGTHS[name]:
            raise ScenarioError(
                f"{where}: expected {' or '.join(map(str, _LENGTHS[name]))} values, got {len(raw)}"
            )
        if name in _INCREASING:
            key = _INCREASING[name]
            default = getattr(args[0](), key)
            values = [item.get(key, default) for item in raw]
            for i in range(1, len(values)):
                if values[i] <= values[i - 1]:
                    raise ScenarioError(
                        f"field '{path}[{i}].{key}': {values[i]!r} does not come after "
                        f"{values[i - 1]!r} (it must increase strictly)"
                    )
        return
    if dataclasses.is_dataclass(schema):
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise ScenarioError(f"{where}: expected a mapping, got {raw!r}")
        hints = typing.get_type_hints(schema)
        known = {f.name for f in dataclasses.fields(schema)}
        for key, value in raw.items():
            if key == "__tag__":
                continue
            sub = f"{path}.{key}" if path else str(key)
            if key not in known:
                raise ScenarioError(
                    f"field '{sub}': unknown; known fields: {', '.join(sorted(known))}"
                )
            check_schema(hints[key], value, sub)
        return
    name = path.rsplit(".", 1)[-1].split("[")[0]
    if schema is str:
        if not isinstance(raw, str):
            raise ScenarioError(f"{where}: expected text, got {raw!r}")
        if name in _CHOICES and raw not in _CHOICES[name]:
            raise ScenarioError(f"{where}: {raw!r} is not one of {', '.join(_CHOICES[name])}")
        if path == "gait.library":
            _check_library(raw, where)
        return
    if schema in (float, int):
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ScenarioError(f"{where}: expected a number, got {raw!r}")
        if schema is int and not float(raw).is_integer():
            raise ScenarioError(f"{where}: expected a whole number, got {raw!r}")
        if not math.isfinite(raw):
            raise ScenarioError(f"{where}: must be finite, got {raw!r}")
        non_negative = re.sub(r"\[\d+\]", "", path) in _NON_NEGATIVE_AT
        if name in _POSITIVE and not non_negative and raw <= 0:
            raise ScenarioError(f"{where}: must be positive, got {raw!r}")
        if (name in _NON_NEGATIVE or non_negative) and raw < 0:
            raise ScenarioError(f"{where}: must not be negative, got {raw!r}")
        if name in _NEGATIVE and raw >= 0:
            raise ScenarioError(f"{where}: must be negative (a stable root), got {raw!r}")
        return
    if schema is bool and not isinstance(raw, bool):
        raise ScenarioError(f"{where}: expected true or false, got {raw!r}")


def _check_library(name: str, where: str) -> None:
    """A shipped library's name or a readable library file."""
    if name in LIBRARIES:
        return
    if not Path(name).is_file():
        raise ScenarioError(
            f"{where}: {name!r} is neither a shipped library ({', '.join(LIBRARIES)}) "
            "nor a library file"
        )
    try:
        read_library(name)
    except GaitLibraryError as e:
        raise ScenarioError(f"{where}: {e}") from None


def check_reversals(controller: ControllerConfig) -> None:
    """Raises ScenarioError("field 'controller.reversal_…': why") when the
    reversals' shaping has a cap without a dwell or a dwell without a cap."""
    torque, dwell = controller.reversal_torque_Nm, controller.reversal_dwell_s
    if torque > 0 and dwell == 0:
        raise ScenarioError(
            "field 'controller.reversal_dwell_s': needs > 0 with reversal_torque_Nm > 0 "
            "(how long a reversed command is held at the cap, s)"
        )
    if dwell > 0 and torque == 0:
        raise ScenarioError(
            "field 'controller.reversal_torque_Nm': needs > 0 with reversal_dwell_s > 0 "
            "(the cap on a reversed command, N·m; both 0 leave reversals alone)"
        )


def load_scenario(filename=None, *, data=None, schema=Scenario):
    """Loads a scenario file, then applies the optional `data` override.

    Returns an instance of `schema` (a Scenario by default; SI units, as its
    fields name them). Either argument may be omitted: without both it is
    the defaults. Raises ScenarioError naming the file and the field on any
    bad input.
    """
    sources = []
    if filename is not None:
        path = Path(filename)
        if path.is_dir():
            raise ScenarioError(f"{filename}: is a folder, not a scenario file")
        if not path.is_file():
            raise ScenarioError(f"{filename}: no such scenario file")
        try:
            sources.append((str(filename), path.read_text(encoding="utf-8")))
        except UnicodeDecodeError:
            raise ScenarioError(f"{filename}: not a text file (a scenario is UTF-8 YAML)") from None
        except OSError as e:
            raise ScenarioError(f"{filename}: cannot be read ({e.strerror})") from None
    if data is not None:
        sources.append(("<override>", data))
    for name, text in sources:
        try:
            raw = yaml.load(text, Loader=_TagLoader)
        except yaml.YAMLError as e:
            raise ScenarioError(f"{name}: not valid YAML: {e}".replace("\n", " "))
        if raw is None:
            raise ScenarioError(
                f"{name}: empty; a scenario is a YAML mapping (`{{}}` takes every default)"
            )
        try:
            check_schema(schema, raw, "")
        except ScenarioError as e:
            raise ScenarioError(f"{name}: {e}") from None
    result = schema()
    for name, text in sources:
        try:
            result = yaml_load_typed(schema=schema, data=text, defaults=result)
        except (RuntimeError, ValueError) as e:  # what the check did not catch
            raise ScenarioError(f"{name}: {e}") from None
    if isinstance(result, Scenario):
        try:
            actuators.check_actuators(result.plant)
            actuators.check_drive_loop(result)
            check_reversals(result.controller)
        except ScenarioError as e:
            raise ScenarioError(f"{' with '.join(n for n, _ in sources)}: {e}") from None
    return result
