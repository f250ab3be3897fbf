"""The controller's and the gait's configs: a scenario's `controller` and `gait`.

Plain dataclasses with a default for every field (loaded with
`yaml_load_typed` as part of the scenario); the rules on a field sit in its
metadata (`systems.fields`), the rules between fields in `__post_init__`.
"""

import dataclasses
import typing
from pathlib import Path

from saurian_drake.errors import FieldError
from saurian_drake.gaits.library import GaitLibraryError, read_library
from saurian_drake.model.robot import ModelParameters, default_value, load_robot
from saurian_drake.systems.control.gpi import DESIGNS, HELD
from saurian_drake.systems.control.impact import ImpactDetectorConfig
from saurian_drake.systems.control.trajectory import TrajectoryConfig
from saurian_drake.systems.fields import NEGATIVE, Rule, listed, non_negative, positive
from saurian_drake.systems.schedule import StepLengthChange


@dataclasses.dataclass
class ControllerConfig:
    """The GPI controller (Sec. 3) and its sampling."""

    # Closed-loop roots of the dominant polynomial (33) (1/s), Sec. 6.
    roots: typing.List[float] = listed(
        lambda: [-40.0, -50.0, -60.0, -65.0, -70.0, -75.0], sign=NEGATIVE, lengths=(6,)
    )
    # Sampling period of the controller, generator and detector (s).
    period_s: float = positive(1.0e-3)
    # How the roots become the sampled compensator's gains (`gpi.gpi_design`):
    # "sampled" places the sampled loop's poles, with its loop delay, at
    # e^{s_i T}; "continuous" runs the continuous-time gains of eq. (33) with
    # forward-Euler integrators, as the paper writes them.
    design: str = dataclasses.field(
        default="sampled", metadata={"rule": Rule(choices=DESIGNS)}
    )
    # How long after its measurement a command starts to act (s), which the
    # sampled design compensates; unset: the station's (one plant step in
    # simulation, plus the sensing's delay; on CAN hardware a period more,
    # but in lockstep with the emulator). Less than `gpi.HELD` (8) periods.
    loop_delay_s: typing.Optional[float] = None
    # Torque saturation of every joint (N·m), eq. (52); the robot file's
    # torque_limit_Nm unless set.
    torque_limit_Nm: float = positive(factory=lambda: default_value("torque_limit_Nm"))
    # The controller's own model (feedback linearization, z⁻); it stays
    # nominal when the simulated robot's masses change.
    internal_model: ModelParameters = dataclasses.field(default_factory=ModelParameters)
    # The drives' reflected inertia G²·J its model adds on each joint
    # (kg·m²; `plant.actuators`); 0 is the paper's model, without rotors.
    reflected_inertia_kg_m2: float = non_negative(0.0)
    # The MIT command's kd, joint side (N·m·s/rad): each drive then closes
    # τ = τ_GPI + kd·(q̇_tick - q̇_motor) on its own encoder at its own rate
    # (each plant step in simulation), q̇_tick the rates the controller
    # measured at its latest tick; 0 sends pure torque commands, the
    # paper's controller. To the controller the loop is an inertia of about
    # kd·1.5 ms a joint, which its model may add (reflected_inertia_kg_m2).
    drive_damping_Nms_per_rad: float = non_negative(0.0)
    # Torque reversals through a backlashed drive (0, the default: off).
    # When a joint's command changes sign, its magnitude is held at most
    # this (N·m) for `reversal_dwell_s`, so that the rotor crosses the play
    # slowly and meets the other flank softly; a rotor of J kg·m² crosses a
    # play b under a torque τ in about sqrt(2·b·J/τ) with the link at rest.
    # Both or neither are set.
    reversal_torque_Nm: float = non_negative(0.0)
    reversal_dwell_s: float = non_negative(0.0)

    def __post_init__(self):
        delay = self.loop_delay_s
        if delay is not None and not 0.0 <= delay < HELD * self.period_s:
            raise FieldError(
                "loop_delay_s",
                f"must be at least 0 and less than {HELD} periods "
                f"({HELD * self.period_s:g} s), got {delay!r}",
            )
        torque, dwell = self.reversal_torque_Nm, self.reversal_dwell_s
        if torque > 0 and dwell == 0:
            raise FieldError(
                "reversal_dwell_s",
                "needs > 0 with reversal_torque_Nm > 0 "
                "(how long a reversed command is held at the cap, s)",
            )
        if dwell > 0 and torque == 0:
            raise FieldError(
                "reversal_torque_Nm",
                "needs > 0 with reversal_dwell_s > 0 "
                "(the cap on a reversed command, N·m; both 0 leave reversals alone)",
            )


def library_problem(name: str, robot=None) -> str | None:
    """Why `name` is neither one of the robot's gait libraries (`robot`: a
    name or folder, the default robot unless given) nor a readable library
    file, or None."""
    r = load_robot(robot)
    if name in r.library_names:
        return None
    if not Path(name).is_file():
        return (
            f"{name!r} is neither one of {r.name}'s libraries ({', '.join(r.library_names)}) "
            "nor a library file"
        )
    try:
        read_library(name)
    except GaitLibraryError as e:
        return str(e)
    return None


@dataclasses.dataclass
class GaitConfig:
    """The adaptive trajectory generator (Sec. 5.3)."""

    # Target step length sl_d (m), within the gait library's range (the
    # robot file's `walk.step_length_m` unless set).
    step_length_m: float = positive(factory=lambda: default_value("walk.step_length_m"))
    # The gait whose fixed point starts the walk (m).
    initial_step_length_m: float = positive(factory=lambda: default_value("walk.step_length_m"))
    # The gait library: one of the robot's (its robot file's `libraries`;
    # Saurian's `efficient`, the least effort, 0.31-0.37 m/s, and `paper`,
    # every gait at the paper's 0.42 m/s), or a library file (relative to
    # the working directory) that `saurian design-gaits` wrote.
    library: str = dataclasses.field(default_factory=lambda: default_value("walk.library"))
    # Changes of the target during the walk, e.g. [{after_step: 8,
    # step_length_m: 0.19}]: after that many completed steps sl_d becomes it.
    step_length_schedule: typing.List[StepLengthChange] = listed(list, increasing="after_step")
    trajectory: TrajectoryConfig = dataclasses.field(default_factory=TrajectoryConfig)
    detector: ImpactDetectorConfig = dataclasses.field(default_factory=ImpactDetectorConfig)
