"""A step-length schedule: the target sl_d as a function of the step count.

The step length is the generator's control input (Sec. 5.2-5.3, Fig. 4). A
scenario's `gait.step_length_schedule` changes the target during a walk:
after `after_step` completed support-leg exchanges it becomes
`step_length_m`. With n the step count and sl_0 the scenario's
`gait.step_length_m`,

    sl_d(n) = sl_0 + Σ_i Δ_i · clamp(n - a_i + 1, 0, 1),

where Δ_i is the i-th change of the target and a_i its `after_step` (n is a
whole number, so each clamp is 0 before the change and 1 from it on). The
system is made of Drake's compiled primitives: about 1 µs a tick or less
(its Eval after a new input, against a PassThrough's, best of 15 runs on the
shared machine: 0.5-1.1 µs), where a Python system costs about ten.
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import AffineSystem, Saturation

from saurian_drake.systems.fields import non_negative, positive

# A step has settled to its target within this (m).
SETTLED_TOLERANCE_M = 0.005


@dataclasses.dataclass
class StepLengthChange:
    """One change of the target step length, under `gait.step_length_schedule`."""

    # Completed support-leg exchanges after which the target changes (0: from
    # the start); strictly increasing along the schedule.
    after_step: int = non_negative(0)
    # The new target sl_d (m), within the gait library's range.
    step_length_m: float = positive(0.15)


def step_length_targets(step_length_m: float, schedule, step_count) -> np.ndarray:
    """sl_d (m) at each step count (completed exchanges) in `step_count`."""
    n = np.asarray(step_count, float)
    target = np.full(n.shape, float(step_length_m))
    for change in schedule:
        target[n >= change.after_step] = change.step_length_m
    return target


class StepLengthSchedule(Diagram):
    """The target step length from the step count, in Drake's primitives.

    .. pydrake_system::

        name: StepLengthSchedule
        input_ports:
        - gait_phase (3: [stance, t of the last exchange s, step count], the
          CompoundController's)
        output_ports:
        - step_length (1: target sl_d, m)

    `step_length_m` is the target before the first change of `schedule` (a
    list of StepLengthChange, `after_step` increasing). The controller's
    gait phase is its state, so reading it here makes no algebraic loop.
    """

    def __init__(self, step_length_m: float, schedule):
        super().__init__()
        after = np.array([c.after_step for c in schedule], float)
        levels = np.array([step_length_m] + [c.step_length_m for c in schedule], float)
        k = len(after)
        builder = DiagramBuilder()
        # clamp(n - a_i + 1, 0, 1) for each change: 0 before it, 1 from it on.
        count = np.zeros((k, 3))
        count[:, 2] = 1.0
        ramps = builder.AddNamedSystem("steps_past_changes", _feedthrough(count, 1.0 - after))
        steps = builder.AddNamedSystem("changes_reached", Saturation(np.zeros(k), np.ones(k)))
        target = builder.AddNamedSystem(
            "target", _feedthrough(np.diff(levels)[None, :], levels[:1])
        )
        builder.Connect(ramps.get_output_port(), steps.get_input_port())
        builder.Connect(steps.get_output_port(), target.get_input_port())
        builder.ExportInput(ramps.get_input_port(), "gait_phase")
        builder.ExportOutput(target.get_output_port(), "step_length")
        builder.BuildInto(self)


def _feedthrough(D, y0) -> AffineSystem:
    """y = D u + y0, without state."""
    rows, columns = D.shape
    return AffineSystem(
        np.zeros((0, 0)), np.zeros((0, columns)), np.zeros(0), np.zeros((rows, 0)), D, y0
    )


def settling(records, step_length_m: float, schedule, tolerance_m=SETTLED_TOLERANCE_M):
    """How the measured steps followed each change of the schedule.

    `records` are the walk's step records (`analysis.step_records`: one row
    per exchange, the step length in column 3); step k (1-based) is taken
    under the target of step count k - 1. Returns one dict per change:
    `after_step`, `from_m`, `to_m`, `steps` (taken under this target),
    `steps_to_settle` (the first step s = 1, 2, ... after the change from
    which every step under this target is within `tolerance_m`; None if the
    last one is not), `final_error_m` (the last step's length less the
    target) and `max_settled_error_m` (the largest |error| from the settled
    step on).
    """
    lengths = np.asarray(records, float).reshape(-1, 5)[:, 3]
    n = len(lengths)
    targets = step_length_targets(step_length_m, schedule, np.arange(n))
    result = []
    previous = step_length_m
    for i, change in enumerate(schedule):
        start = change.after_step
        stop = min(schedule[i + 1].after_step if i + 1 < len(schedule) else n, n)
        error = lengths[start:stop] - targets[start:stop]
        outside = np.flatnonzero(np.abs(error) > tolerance_m)
        settled = None
        if len(error) and (not len(outside) or outside[-1] < len(error) - 1):
            settled = int(outside[-1] + 2) if len(outside) else 1
        result.append(
            {
                "after_step": change.after_step,
                "from_m": float(previous),
                "to_m": float(change.step_length_m),
                "steps": int(len(error)),
                "steps_to_settle": settled,
                "final_error_m": float(error[-1]) if len(error) else None,
                "max_settled_error_m": float(np.abs(error[settled - 1 :]).max())
                if settled
                else None,
            }
        )
        previous = change.step_length_m
    return result
