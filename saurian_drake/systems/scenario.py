"""Typed scenarios: one YAML file per experiment, loaded with yaml_load_typed.

A scenario is a tree of dataclasses with a default for every field, so a file
names only what differs from the nominal robot on flat ground. Variants are
chosen with YAML tags, e.g. `terrain: !Stairs {steps: [...]}`. Each config
lives beside the system it configures (the terrain's in `terrain`, the
simulated robot's in `station`, the controller's in `control.config`, the
CAN hardware's in `hardware.config`, ...); this module composes them, and
the plant and the integrator are Drake's own `MultibodyPlantConfig`
(`plant_config`) and `SimulatorConfig` (`simulator_config`).

The world the station is, is declared once, by the tag of `station`:

- `!Simulated {}` (the default): the MultibodyPlant with point contact on the
  terrain, stepped as `plant_config` says, the robot `plant` describes;
- `!Rigid {}`: the paper's pinned model with rigid impacts (`plant.model`'s
  masses), integrated as `simulator_config` says;
- `!CanHardware {buses: ..., drives: ..., watchdog: ...}`: the robot over CAN,
  which `saurian hardware` walks.

One union rather than a `kind` string beside a `hardware:` section: the
fields that belong to one world only (the buses, drives and watchdog) sit in
that world's branch, and nothing downstream has to guess the world from
port or subsystem names. The robot's own description (`plant`: masses,
contact, drives) stays outside the union because every world uses it: the
rigid model its masses, and a CAN scenario its whole for the emulator's
plant and for `saurian walk`, which simulates a CAN scenario's robot
(`Scenario.simulated()`) rather than driving the motors.

Errors are reported as `ScenarioError("FILE: field 'a.b[2].c': why")`: the raw
YAML is checked against the schema before it is loaded, so that an unknown
key, a wrong type or a value against its field's rule (`systems.fields`)
names the field it is in; the rules between fields (`__post_init__`) run on
the loaded tree, with the same path in their message. A file written for an
older layout (`plant.time_step_s`, `plant.kind`, a top-level `hardware:`)
is refused in one line that says what to write instead.
"""

import copyreg
import dataclasses
import logging
import math
import re
import typing
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from saurian_drake.errors import FieldError, ScenarioError
from saurian_drake.gaits.library import load_library
from saurian_drake.model.dynamics import pinned_model
from saurian_drake.model.falls import FallLimits
from saurian_drake.model.robot import (
    DEFAULT_ROBOT,
    LinkScale,
    ModelParameters,
    RobotError,
    load_robot,
)
from saurian_drake.systems.actuators import check_actuators, check_drive_loop, is_ideal
from saurian_drake.systems.control.config import ControllerConfig, GaitConfig, library_problem
from saurian_drake.systems.disturbances import Disturbances, Impulse
from saurian_drake.systems.fields import (
    NON_NEGATIVE,
    POSITIVE,
    Rule,
    checked,
    listed,
    non_negative,
    positive,
    rule_of,
    sign_problem,
)
from saurian_drake.systems.hardware.config import CanHardware, Drive, robot_drives
from saurian_drake.systems.rigid import Rigid
from saurian_drake.systems.schedule import StepLengthChange
from saurian_drake.systems.station import ContactParameters, InitialState, PlantConfig, Simulated
from saurian_drake.systems.terrain import Flat, Rough, Slope, Slopes, Stairs, Step, Terrain

# The configs composed here, importable from this module by their names.
__all__ = [
    "CanHardware",
    "ContactParameters",
    "ControllerConfig",
    "Disturbances",
    "FallLimits",
    "Flat",
    "GaitConfig",
    "Impulse",
    "InitialState",
    "JointHold",
    "PlantConfig",
    "Rigid",
    "Rough",
    "Scenario",
    "ScenarioError",
    "Simulated",
    "Slope",
    "Slopes",
    "Stairs",
    "Station",
    "Step",
    "StepLengthChange",
    "Terrain",
    "check_schema",
    "load_scenario",
]


def _drake_config(kind, values: dict):
    return kind(**values)


def _reduce_drake_config(config):
    values = {f.name: getattr(config, f.name) for f in config.__fields__}
    return _drake_config, (type(config), values)


# Drake's config structs do not pickle, and a scenario travels by pickle to
# the processes that run its parts (the emulator's plant, a campaign's runs).
for _kind in (MultibodyPlantConfig, SimulatorConfig):
    copyreg.pickle(_kind, _reduce_drake_config)

# The world of the station (see the module docstring), chosen by its tag.
Station = typing.Union[Simulated, Rigid, CanHardware]


@dataclasses.dataclass
class JointHold:
    """A saturated PD that holds the joints at a posture (`saurian simulate`)."""

    # Posture [h_l, h_r, k_l, k_r] (rad); empty holds the initial joints.
    posture_rad: typing.List[float] = listed(list, lengths=(0, 4))
    # Proportional gain (N·m/rad) and derivative gain (N·m·s/rad).
    kp_Nm_per_rad: float = non_negative(40.0)
    kd_Nms_per_rad: float = non_negative(1.0)


def _plant_config() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(time_step=1.0e-3, discrete_contact_approximation="tamsi")


def _simulator_config() -> SimulatorConfig:
    # The rigid model's error-controlled integration between its events; a
    # step at most the controller's period (1 ms).
    return SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1.0e-6, max_step_size=1.0e-3)


# The scenario's fields that are the robot's, and where its robot file gives
# them (the configs' own defaults read the same paths of the default robot's
# file, `model.robot.default_value`).
ROBOT_DEFAULTS = {
    "controller.torque_limit_Nm": "torque_limit_Nm",
    "plant.contact.friction": "friction_coefficient",
    "gait.library": "walk.library",
    "gait.step_length_m": "walk.step_length_m",
    "gait.initial_step_length_m": "walk.step_length_m",
    "fall.min_hip_height_m": "fall.min_hip_height_m",
    "fall.max_torso_pitch_rad": "fall.max_torso_pitch_rad",
}


def robot_problem(name: str) -> str | None:
    """Why `name` is not a robot `load_robot` can load, or None."""
    try:
        load_robot(name)
    except RobotError as e:
        return str(e)
    return None


log = logging.getLogger(__name__)


# The controller's ticks a step at least: the generator, the detector and
# the GPI each act once a tick. Measured on walk.yaml (8 steps): at 5 ms a
# tick (83 ticks in the library's shortest step) the walk holds but its
# torque peaks rise from 3.0 to 3.9 N·m; at 8 ms (52 ticks) it falls within
# three steps. 100 keeps a margin below what still walks.
MIN_TICKS_PER_STEP = 100


def check_controller_period(period_s: float, library: str, robot=None) -> None:
    """Raises FieldError unless `controller.period_s` gives MIN_TICKS_PER_STEP
    ticks in the shortest step of the gait library (its gaits' period_s)."""
    shortest = min(g.period_s for g in load_library(library, robot).gaits)
    top = shortest / MIN_TICKS_PER_STEP
    if period_s > top:
        raise FieldError(
            "controller.period_s",
            f"{period_s:g} s is longer than {top:.3g} s, a {MIN_TICKS_PER_STEP}th of the "
            f"shortest step of the gait library {library!r} ({shortest:.3f} s): the "
            "controller acts once a tick and cannot track a step in fewer ticks",
        )


def transition_timing(scenario) -> tuple[float, float]:
    """(5·τ_sl, t_avg/2) in s: the paper's condition 5·τ_sl ≤ t_avg/2 (Sec.
    5.3.1, after eq. 56) that sl_r settles within half a step, τ_sl the
    scenario's `gait.trajectory.tau_sl_s` and t_avg the mean step duration
    of its gait library's gaits."""
    gaits = load_library(scenario.gait.library, scenario.robot).gaits
    t_avg = sum(g.period_s for g in gaits) / len(gaits)
    return 5.0 * scenario.gait.trajectory.tau_sl_s, t_avg / 2.0


def warn_transition_timing(scenario, source: str) -> bool:
    """Logs a warning naming `source` (the scenario's file) and both figures
    where the scenario breaks 5·τ_sl ≤ t_avg/2 (`transition_timing`);
    returns whether it does."""
    five_tau, half_step = transition_timing(scenario)
    if five_tau <= half_step:
        return False
    log.warning(
        "%s: 5·τ_sl = %.3f s > t_avg/2 = %.3f s (gait.trajectory.tau_sl_s %g s, the mean step "
        "of library %r %.3f s): against the paper's 5·τ_sl ≤ t_avg/2, sl_r settling within "
        "half a step",
        source,
        five_tau,
        half_step,
        scenario.gait.trajectory.tau_sl_s,
        scenario.gait.library,
        2 * half_step,
    )
    return True


def standing_hip_height_m(parameters: ModelParameters | None = None, robot=None) -> float:
    """The hip's height above level ground with the legs straight down (m),
    from the model: the hip above the foot frame, and the foot's sphere
    reaching below the frame by its radius less its centre's height."""
    radius, centre = load_robot(robot).foot_sphere(parameters)
    hip = pinned_model(parameters, robot).hip_position(np.zeros(5))[1]
    return float(hip + radius - centre)


def check_fall_height(fall: FallLimits, parameters: ModelParameters, robot=None) -> None:
    """Raises FieldError unless `fall.min_hip_height_m` is below the
    robot's standing hip height (at or above it, every state is a fall)."""
    standing = standing_hip_height_m(parameters, robot)
    if fall.min_hip_height_m >= standing:
        raise FieldError(
            "fall.min_hip_height_m",
            f"{fall.min_hip_height_m:g} m is not below the robot's standing hip height "
            f"({standing:.3f} m, legs straight): the walk would be a fall at once",
        )


@dataclasses.dataclass
class Scenario:
    """One experiment: what `load_scenario` returns.

    Every field has a default (the nominal robot walking 20 steps on level
    ground), so a file names only what differs; units are SI, named in each
    field's name or comment. The defaults that are the robot's (its torque
    limit, friction, gait library and step length, fall limits) come from
    its robot file: `load_scenario` takes them from the file's `robot`,
    `Scenario.for_robot` builds them.
    """

    # The robot: a shipped one's name (`saurian`, `rabbit`) or a robot
    # folder (relative to the working directory), `saurian_drake.load_robot`.
    robot: str = checked(DEFAULT_ROBOT, robot_problem)

    # How Drake steps the simulated plant (Drake's names: time_step in s,
    # discrete_contact_approximation tamsi, sap, similar or lagged, ...).
    plant_config: MultibodyPlantConfig = dataclasses.field(default_factory=_plant_config)
    # How Drake's Simulator integrates (the rigid model's continuous state;
    # Drake's names: integration_scheme, accuracy, max_step_size in s, ...).
    simulator_config: SimulatorConfig = dataclasses.field(default_factory=_simulator_config)
    # The simulated robot: masses, contact, drives.
    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    # The world the station is: !Simulated {}, !Rigid {} or !CanHardware {...}.
    station: Station = dataclasses.field(default_factory=Simulated)
    terrain: Terrain = dataclasses.field(default_factory=Flat)
    initial: InitialState = dataclasses.field(default_factory=InitialState)
    # Simulated time (s).
    duration_s: float = positive(2.0)
    # Joint hold for `saurian simulate`; none means zero torque.
    joint_hold: typing.Optional[JointHold] = None
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    gait: GaitConfig = dataclasses.field(default_factory=GaitConfig)
    disturbances: Disturbances = dataclasses.field(default_factory=Disturbances)
    fall: FallLimits = dataclasses.field(default_factory=FallLimits)
    # Support-leg exchanges a walk takes (`saurian walk --steps` overrides).
    steps: int = positive(20)

    def __post_init__(self):
        """The rules between configs: the library is one of the robot's, the
        controller samples each step often enough, a fall is below the robot's
        standing height, a CAN station needs the robot's CAN map, the drives
        need the contact plant, and their explicit forces and own loop must
        be stable at its step."""
        why = library_problem(self.gait.library, self.robot)
        if why is not None:
            raise FieldError("gait.library", why)
        check_controller_period(self.controller.period_s, self.gait.library, self.robot)
        check_fall_height(self.fall, self.plant.model, self.robot)
        robot = load_robot(self.robot)
        if isinstance(self.station, CanHardware) and robot.file.no_can_map_reason:
            raise FieldError(
                "station", f"{robot.name} has no CAN map: {robot.file.no_can_map_reason}"
            )
        a, model = self.plant.actuators, self.plant.model
        time_step_s = self.plant_config.time_step
        kd = self.controller.drive_damping_Nms_per_rad
        rigid = isinstance(self.station, Rigid)
        if rigid and not is_ideal(a):
            raise FieldError("plant.actuators", "only the contact plant models the drives")
        check_actuators(a, model, time_step_s, self.robot)
        if kd == 0:
            return
        drives = self.station.drives if isinstance(self.station, CanHardware) else [Drive()]
        for drive in drives:
            top = drive.gear_ratio**2 * drive.ranges.kd_Nms_per_rad[1]
            if kd > top:
                raise FieldError(
                    "controller.drive_damping_Nms_per_rad",
                    f"{kd:g} N·m·s/rad is beyond what drive {drive.joint}'s MIT kd field "
                    f"carries ({top:g} N·m·s/rad at the joint: the drives' "
                    "ranges.kd_Nms_per_rad times gear_ratio²)",
                )
        if rigid:
            raise FieldError(
                "controller.drive_damping_Nms_per_rad",
                "only the contact plant models the drives' own loop",
            )
        check_drive_loop(kd, a, model, time_step_s, self.robot)

    @classmethod
    def for_robot(cls, robot: str = DEFAULT_ROBOT) -> "Scenario":
        """The defaults of a scenario of `robot` (a name or folder): the
        robot's torque limit, friction, gait library, step length and fall
        limits where the robot file gives them."""
        r = load_robot(robot)
        scenario = cls()  # the default robot's, valid, then made the robot's
        scenario.robot = str(robot)
        for field, source in ROBOT_DEFAULTS.items():
            *parents, name = field.split(".")
            config = scenario
            for parent in parents:
                config = getattr(config, parent)
            setattr(config, name, r.value(source))
        return scenario

    @property
    def hardware(self) -> CanHardware:
        """The robot over CAN that the station is; raises ScenarioError when
        the station is simulated."""
        if not isinstance(self.station, CanHardware):
            raise ScenarioError(
                f"the station is !{type(self.station).__name__}; a run on hardware needs "
                "`station: !CanHardware {...}` with the robot's buses, drives and watchdog "
                "(see diagrams/hil_virtual_can.yaml)"
            )
        return self.station

    def simulated(self) -> "Scenario":
        """This scenario in simulation: a CAN station becomes the Simulated
        plant its emulator runs (`plant_config`, `plant`); a simulated
        scenario is returned as it is."""
        if isinstance(self.station, CanHardware):
            return dataclasses.replace(self, station=Simulated())
        return self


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


def _duplicate_key(node, path: str = "") -> tuple[str, int, int] | None:
    """(field, line, earlier line) of the first key given twice in a mapping
    of the composed YAML `node` (YAML forbids it; PyYAML keeps the last)."""
    if isinstance(node, yaml.MappingNode):
        seen = {}
        for key, value in node.value:
            name = key.value if isinstance(key, yaml.ScalarNode) else str(key.value)
            sub = f"{path}.{name}" if path else name
            if name in seen:
                return sub, key.start_mark.line + 1, seen[name]
            seen[name] = key.start_mark.line + 1
            found = _duplicate_key(value, sub)
            if found is not None:
                return found
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            found = _duplicate_key(item, f"{path}[{i}]")
            if found is not None:
                return found
    return None


def _read_yaml(name: str, text: str):
    """The raw YAML of a source (tags as `__tag__`); raises ScenarioError
    naming the source and the line of a syntax error, or the field whose
    key is given twice."""
    loader = _TagLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        duplicate = _duplicate_key(node)
        if duplicate is not None:
            field, line, first = duplicate
            lines = f"line {line}" if line == first else f"lines {first} and {line}"
            raise ScenarioError(f"{name}: field '{field}': given twice ({lines}); keep one")
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = e.problem + (f" ({e.context})" if e.context else "")
        raise ScenarioError(f"{name}: not valid YAML{where}: {what}") from None
    except yaml.YAMLError as e:
        raise ScenarioError(f"{name}: not valid YAML: {e}".replace("\n", " ")) from None
    finally:
        loader.dispose()


# The rules of the fields of configs that are not ours, in the form of our
# fields' metadata (`systems.fields.Rule`), by type and field.
FOREIGN_RULES = {
    MultibodyPlantConfig: {
        # Our station is a discrete plant.
        "time_step": Rule(sign=POSITIVE),
        "penetration_allowance": Rule(sign=POSITIVE),
        "stiction_tolerance": Rule(sign=POSITIVE),
        "contact_model": Rule(choices=("point", "hydroelastic", "hydroelastic_with_fallback")),
        "discrete_contact_approximation": Rule(choices=("tamsi", "sap", "similar", "lagged")),
        "contact_surface_representation": Rule(choices=("triangle", "polygon")),
        "sap_near_rigid_threshold": Rule(sign=NON_NEGATIVE),
    },
    SimulatorConfig: {
        "integration_scheme": Rule(choices=tuple(GetIntegrationSchemes())),
        "max_step_size": Rule(sign=POSITIVE),
        "accuracy": Rule(sign=POSITIVE),
        "target_realtime_rate": Rule(sign=NON_NEGATIVE),
    },
    LinkScale: {"mass": Rule(sign=POSITIVE), "inertia": Rule(sign=POSITIVE)},
}

# Fields of an older layout, and what to write instead (one line each).
MOVED = {
    "plant.time_step_s": "now `plant_config: {time_step: ...}` (Drake's MultibodyPlantConfig)",
    "plant.discrete_contact_approximation": (
        "now `plant_config: {discrete_contact_approximation: ...}` (Drake's MultibodyPlantConfig)"
    ),
    "plant.kind": (
        "the world is now declared by `station: !Simulated {}` (was kind: contact) or "
        "`station: !Rigid {}` (was kind: rigid)"
    ),
    "hardware": (
        "the robot over CAN is now the station: write `station: !CanHardware {...}` "
        "with this section's fields"
    ),
}


def _fields(schema) -> list:
    """(name, type, Rule or None) of each field of a dataclass or of one of
    Drake's serializable config structs (`__fields__`)."""
    foreign = FOREIGN_RULES.get(schema, {})
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return [
            (f.name, hints[f.name], rule_of(f) or foreign.get(f.name))
            for f in dataclasses.fields(schema)
        ]
    return [(f.name, f.type, foreign.get(f.name)) for f in schema.__fields__]


def _is_config(schema) -> bool:
    return dataclasses.is_dataclass(schema) or hasattr(schema, "__fields__")


def check_schema(schema, raw, path: str, rule: Rule | None = None) -> None:
    """Raises ScenarioError(message) naming the first bad field under path.

    `rule` is the field's own (its metadata), for the raw value at path.
    """
    where = f"field '{path}'" if path else "the top level"
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin is typing.Union:
        options = [a for a in args if a is not type(None)]
        if raw is None and type(None) in args:
            return
        if len(options) == 1:
            return check_schema(options[0], raw, path, rule)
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
        entries = Rule(sign=rule.sign) if rule is not None and rule.sign else None
        for i, item in enumerate(raw):
            check_schema(args[0], item, f"{path}[{i}]", entries)
        if rule is None:
            return
        if rule.lengths and len(raw) not in rule.lengths:
            raise ScenarioError(
                f"{where}: expected {' or '.join(map(str, rule.lengths))} values, got {len(raw)}"
            )
        if rule.increasing:
            key = rule.increasing
            default = getattr(args[0](), key)
            values = [item.get(key, default) for item in raw]
            for i in range(1, len(values)):
                if values[i] <= values[i - 1]:
                    raise ScenarioError(
                        f"field '{path}[{i}].{key}': {values[i]!r} does not come after "
                        f"{values[i - 1]!r} (it must increase strictly)"
                    )
        return
    if _is_config(schema):
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise ScenarioError(f"{where}: expected a mapping, got {raw!r}")
        fields = {name: (kind, rule) for name, kind, rule in _fields(schema)}
        for key, value in raw.items():
            if key == "__tag__":
                continue
            sub = f"{path}.{key}" if path else str(key)
            if key not in fields:
                if sub in MOVED:
                    raise ScenarioError(f"field '{sub}': moved; {MOVED[sub]}")
                raise ScenarioError(
                    f"field '{sub}': unknown; known fields: {', '.join(sorted(fields))}"
                )
            check_schema(fields[key][0], value, sub, fields[key][1])
        return
    if schema is str:
        if not isinstance(raw, str):
            raise ScenarioError(f"{where}: expected text, got {raw!r}")
        if rule is not None and rule.choices and raw not in rule.choices:
            raise ScenarioError(f"{where}: {raw!r} is not one of {', '.join(rule.choices)}")
        why = rule.check(raw) if rule is not None and rule.check else None
        if why is not None:
            raise ScenarioError(f"{where}: {why}")
        return
    if schema in (float, int):
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ScenarioError(f"{where}: expected a number, got {raw!r}")
        if schema is int and not float(raw).is_integer():
            raise ScenarioError(f"{where}: expected a whole number, got {raw!r}")
        if not math.isfinite(raw):
            raise ScenarioError(f"{where}: must be finite, got {raw!r}")
        why = sign_problem(rule.sign, raw) if rule is not None else None
        if why is not None:
            raise ScenarioError(f"{where}: {why}")
        return
    if schema is bool and not isinstance(raw, bool):
        raise ScenarioError(f"{where}: expected true or false, got {raw!r}")


def check_rules(config, path: str = "") -> None:
    """Runs the rules between fields (`__post_init__`) of every dataclass in
    a loaded tree, innermost first; raises ScenarioError("field 'PATH.f': why")."""
    if isinstance(config, list):
        for i, item in enumerate(config):
            check_rules(item, f"{path}[{i}]")
        return
    if not dataclasses.is_dataclass(config):
        return
    for f in dataclasses.fields(config):
        check_rules(getattr(config, f.name), f"{path}.{f.name}" if path else f.name)
    post_init = getattr(config, "__post_init__", None)
    if post_init is None:
        return
    try:
        post_init()
    except FieldError as e:
        field = f"{path}.{e.field}" if path else e.field
        raise ScenarioError(f"field '{field}': {e.why}") from None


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
    raws = []
    for name, text in sources:
        raw = _read_yaml(name, text)
        if raw is None:
            raise ScenarioError(
                f"{name}: empty; a scenario is a YAML mapping (`{{}}` takes every default)"
            )
        try:
            check_schema(schema, raw, "")
        except ScenarioError as e:
            raise ScenarioError(f"{name}: {e}") from None
        raws.append(raw)
    robots = [raw.get("robot") for raw in raws if isinstance(raw, dict) and "robot" in raw]
    if robots and hasattr(schema, "for_robot"):
        result = schema.for_robot(robots[-1])
    else:
        result = schema()
    for name, text in sources:
        try:
            result = yaml_load_typed(schema=schema, data=text, defaults=result)
        except (RuntimeError, ValueError) as e:  # what the check did not catch
            raise ScenarioError(f"{name}: {e}") from None
    stations = [raw.get("station") for raw in raws if isinstance(raw, dict)]
    names_drives = any(isinstance(st, dict) and "drives" in st for st in stations)
    if isinstance(result, Scenario) and isinstance(result.station, CanHardware):
        robot = load_robot(result.robot)
        if not names_drives and robot.can_map_path is not None:
            # The robot's CAN map, unless the station names its drives.
            result.station.drives = robot_drives(robot)
    source = " with ".join(n for n, _ in sources)
    try:
        check_rules(result)
    except ScenarioError as e:
        raise ScenarioError(f"{source}: {e}") from None
    if isinstance(result, Scenario):
        warn_transition_timing(result, source or "<defaults>")
    return result
