"""What counts as a fall of a walk: the state checks of the WalkMonitor.

Compiled (`fall_code`), because the monitor runs them inside the walk's
loop: there numpy's and Python's few steps cost 25 µs a check.
"""

import math

from saurian_drake.model.jit import jit
from saurian_drake.model.pinned import terrain_height
from saurian_drake.model.robot import FallLimits

__all__ = ["FALL_PREFIX", "FallLimits", "fall_code", "fall_message"]

WALKING, DIVERGED, HIP_LOW, TORSO_PITCH = range(4)
# How the reason of a run that ended at a fall begins (the walk reads it so).
FALL_PREFIX = "fall: "


@jit
def fall_code(y, segments, min_hip_height, max_torso_pitch):
    """What the station-order state y shows: WALKING, or the first of
    DIVERGED (a non-finite value), HIP_LOW (the hip's height above the ground
    under it, segments [x0, z0, x1, z1], below the limit, m) and TORSO_PITCH
    (|q_T| beyond the limit, rad)."""
    for value in y:
        if not math.isfinite(value):
            return DIVERGED
    if y[1] - terrain_height(segments, y[0]) < min_hip_height:
        return HIP_LOW
    if abs(y[2]) > max_torso_pitch:
        return TORSO_PITCH
    return WALKING


def fall_message(code: int, y, segments) -> str | None:
    """The reason a user reads for `fall_code`'s answer (None: walking)."""
    if code == WALKING:
        return None
    if code == DIVERGED:
        return "the simulation diverged (non-finite state)"
    if code == HIP_LOW:
        hip_height = y[1] - terrain_height(segments, y[0])
        return f"hip {hip_height:.3f} m above the ground, below the limit"
    return f"torso pitch {y[2]:.2f} rad beyond the limit"
