"""Saurian in Drake: the five-link planar biped on a boom and its compound controller.

What this module names (``__all__``) is the stable public API; everything else
in the package may change. A walk, with its logs and metrics::

    from saurian_drake import load_scenario, walk

    result = walk(scenario=load_scenario("diagrams/walk.yaml"), steps=6)
    print(result.metrics["mean_speed_mps"])

Build your own diagram around the station's ports (`actuation` in, 4 torques
[h_l, h_r, k_l, k_r] in N·m; `measured_state` out, 14) as the README's "Build
your own diagram" shows. Units are SI in every API (m, kg, s, rad, N, N·m);
the coordinates are those of ``docs/conventions.md``.
"""

from saurian_drake.errors import SaurianError
from saurian_drake.experiments.stability import ClosedLoopMap, gait_stability
from saurian_drake.experiments.walk import WalkingDiagram, WalkResult, build_walking_diagram, walk
from saurian_drake.gaits.design import DesignSettings, analyse_gait, design_gait
from saurian_drake.gaits.library import load_library
from saurian_drake.model.dynamics import (
    SwingDynamics,
    impact_map,
    stance_foot_force,
    swing_dynamics,
    swing_foot_position,
    theta,
)
from saurian_drake.model.robot import ModelParameters, Robot, RobotError, load_robot
from saurian_drake.systems.contact import ContactSensing
from saurian_drake.systems.control.compound import CompoundController
from saurian_drake.systems.control.impact import ImpactDetectorConfig
from saurian_drake.systems.control.trajectory import TrajectoryConfig
from saurian_drake.systems.scenario import ControllerConfig, Scenario, load_scenario
from saurian_drake.systems.schedule import StepLengthChange, StepLengthSchedule
from saurian_drake.systems.station import MakeSaurianStation, contact_sensing, set_station_state
from saurian_drake.systems.visualization import make_meshcat

# As an attribute of the package, `walk` is this function, not the module of
# the same name (so `import saurian_drake.experiments.walk as m` binds the function too);
# reach the module with `from saurian_drake.experiments.walk import ...` or importlib.


__all__ = [
    # Scenarios and the station.
    "Scenario",
    "load_scenario",
    "MakeSaurianStation",
    "set_station_state",
    # The walking diagram.
    "WalkingDiagram",
    "build_walking_diagram",
    "WalkResult",
    "walk",
    "make_meshcat",
    # The controller (Fig. 12): detector, generator and GPI in one tick.
    "CompoundController",
    "ControllerConfig",
    "ImpactDetectorConfig",
    "TrajectoryConfig",
    "ContactSensing",
    "contact_sensing",
    # The step length as the control input (Sec. 5.2-5.3).
    "StepLengthChange",
    "StepLengthSchedule",
    # Gaits.
    "load_library",
    "DesignSettings",
    "design_gait",
    "analyse_gait",
    # The closed-loop Poincaré map (Sec. 4).
    "ClosedLoopMap",
    "gait_stability",
    # Robots: a folder with a URDF and a robot file (`urdf/<name>/`).
    "Robot",
    "RobotError",
    "load_robot",
    # The pinned swing-phase and impact dynamics (eqs. 1, 7-8).
    "ModelParameters",
    "SwingDynamics",
    "swing_dynamics",
    "impact_map",
    "theta",
    "swing_foot_position",
    "stance_foot_force",
    # Errors a user can cause.
    "SaurianError",
]
