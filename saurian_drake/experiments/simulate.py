"""The station with zero torque or with the joints held (`saurian simulate`).

`simulate(scenario=...)` returns the recorded tape; `summary` is the short
text the command prints.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    MatrixGain,
    Saturation,
)

from saurian_drake.model.dynamics import pinned_model
from saurian_drake.systems.scenario import Scenario
from saurian_drake.systems.station import MakeSaurianStation, set_station_state
from saurian_drake.systems.terrain import make_profile

# Rows of the station's measured_state that are the joints' [q; v].
_JOINT_STATE_ROWS = [3, 4, 5, 6, 10, 11, 12, 13]


@dataclasses.dataclass
class Tape:
    """What a simulation recorded, sampled every plant step."""

    t: np.ndarray  # (N,) s
    state: np.ndarray  # (N, 14) station order
    contact_forces: np.ndarray  # (N, 4) [F_lx, F_lz, F_rx, F_rz] N
    nonfoot_contact: np.ndarray  # (N,) count of non-foot bodies on the ground
    max_penetration_m: float  # deepest foot penetration over the run
    wall_time_s: float

    @property
    def realtime_factor(self) -> float:
        return float(self.t[-1] / self.wall_time_s) if self.wall_time_s > 0 else 0.0


def initial_state(scenario: Scenario):
    """Station-order q, v of the scenario's initial condition (at rest)."""
    init = scenario.initial
    q = np.concatenate([[init.hip_x_m, 0.0, init.torso_pitch_rad], init.joints_rad])
    # Place the hip so that the lowest foot is clearance_m above the ground.
    model = pinned_model(scenario.plant.model, scenario.robot)
    q_s = np.concatenate([init.joints_rad, [init.torso_pitch_rad]])
    hip = model.hip_position(q_s)  # relative to the left foot
    left = -hip
    right = model.swing_foot_position(q_s) - hip
    profile = make_profile(scenario.terrain)
    z = [foot[1] - profile.height(init.hip_x_m + foot[0]) for foot in (left, right)]
    q[1] = init.clearance_m - min(z)
    return q, np.zeros(7)


def simulate(*, scenario: Scenario, duration_s: float | None = None) -> Tape:
    """Runs the scenario open loop (zero torque) or with its joint hold."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeSaurianStation(scenario))
    hold = scenario.joint_hold
    if hold is None:
        torques = builder.AddNamedSystem("zero_torque", ConstantVectorSource(np.zeros(4)))
        builder.Connect(torques.get_output_port(), station.GetInputPort("actuation"))
    else:
        posture = hold.posture_rad or scenario.initial.joints_rad
        select = builder.AddNamedSystem("joint_state", MatrixGain(np.eye(14)[_JOINT_STATE_ROWS]))
        pid = builder.AddNamedSystem(
            "joint_hold",
            PidController(
                kp=np.full(4, hold.kp_Nm_per_rad),
                ki=np.zeros(4),
                kd=np.full(4, hold.kd_Nms_per_rad),
            ),
        )
        desired = builder.AddNamedSystem(
            "posture", ConstantVectorSource(np.concatenate([posture, np.zeros(4)]))
        )
        torque_limit = scenario.controller.torque_limit_Nm
        limit = builder.AddNamedSystem(
            "torque_limit",
            Saturation(np.full(4, -torque_limit), np.full(4, torque_limit)),
        )
        builder.Connect(station.GetOutputPort("measured_state"), select.get_input_port())
        builder.Connect(select.get_output_port(), pid.get_input_port_estimated_state())
        builder.Connect(desired.get_output_port(), pid.get_input_port_desired_state())
        builder.Connect(pid.get_output_port_control(), limit.get_input_port())
        builder.Connect(limit.get_output_port(), station.GetInputPort("actuation"))
    hip_force = builder.AddNamedSystem("no_hip_force", ConstantVectorSource(np.zeros(2)))
    builder.Connect(hip_force.get_output_port(), station.GetInputPort("hip_force"))

    period = scenario.plant_config.time_step
    state_log = LogVectorOutput(station.GetOutputPort("measured_state"), builder, period)
    force_log = LogVectorOutput(station.GetOutputPort("contact_forces"), builder, period)
    other_log = LogVectorOutput(station.GetOutputPort("nonfoot_contact"), builder, period)
    diagram = builder.Build()

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    q, v = initial_state(scenario)
    set_station_state(station, station.GetMyMutableContextFromRoot(context), q, v)

    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    deepest = [0.0]

    def monitor(root_context):
        results = plant.get_contact_results_output_port().Eval(plant_context)
        for i in range(results.num_point_pair_contacts()):
            depth = results.point_pair_contact_info(i).point_pair().depth
            deepest[0] = max(deepest[0], depth)

    simulator.set_monitor(monitor)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration_s if duration_s is not None else scenario.duration_s)
    wall = time.perf_counter() - start
    states = state_log.FindLog(context)
    return Tape(
        t=states.sample_times(),
        state=states.data().T,
        contact_forces=force_log.FindLog(context).data().T,
        nonfoot_contact=other_log.FindLog(context).data()[0],
        max_penetration_m=deepest[0],
        wall_time_s=wall,
    )


def summary(tape: Tape) -> str:
    final = tape.state[-1]
    forces = tape.contact_forces[-1]
    lines = [
        f"simulated {tape.t[-1]:.2f} s in {tape.wall_time_s:.2f} s "
        f"({tape.realtime_factor:.1f}x real time)",
        f"final hip (x, z) = ({final[0]:.3f}, {final[1]:.3f}) m, "
        f"torso pitch {np.degrees(final[2]):.1f} deg",
        f"final foot normal forces: left {forces[1]:.1f} N, right {forces[3]:.1f} N",
        f"deepest foot penetration {1e3 * tape.max_penetration_m:.2f} mm",
        f"non-foot bodies on the ground at the end: {int(tape.nonfoot_contact[-1])}",
    ]
    return "\n".join(lines)
