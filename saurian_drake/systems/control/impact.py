"""Detection of the support-leg exchange (the guard of eq. 10), one tick.

The swing foot lands when, after a minimum time in swing and ahead of the
stance foot, its normal contact force crosses a threshold (contact onset,
when foot forces are measured) or, from kinematics alone, it is at the
stance foot's height while moving down. The minimum swing time and the
forward-step condition make the detector robust to chatter right after an
exchange and to scuffing as the swing foot passes the stance foot.

A compiled function over arrays; `control.compound` runs it first in every
control tick, so the generator and the GPI see the new stance leg at the
very sample of the exchange.
"""

import dataclasses

from saurian_drake.model.jit import jit, record_dtype
from saurian_drake.model.pinned import foot_motion
from saurian_drake.systems.fields import NON_NEGATIVE, POSITIVE, require


@dataclasses.dataclass
class ImpactDetectorConfig:
    """Thresholds of the support-leg exchange detector (s, m, N), under a
    scenario's `gait.detector`."""

    # Shortest swing phase that can end in an exchange (s).
    min_swing_time_s: float = 0.12
    # The swing foot must be at least this far ahead of the stance foot (m).
    min_step_length_m: float = 0.04
    # Normal force on the swing foot that counts as contact onset (N).
    contact_force_N: float = 5.0
    # Height above the terrain that counts as touching, by kinematics (m).
    height_tolerance_m: float = 0.001

    def __post_init__(self):
        require(self, POSITIVE, "min_swing_time_s", "contact_force_N")
        require(self, NON_NEGATIVE, "min_step_length_m", "height_tolerance_m")

# `ImpactDetectorConfig` as `landed` takes it (`jit.as_record`).
DETECTOR_RECORD = record_dtype(ImpactDetectorConfig)

STEP_RECORD_FIELDS = ("time_s", "eta1_minus", "theta_minus", "step_length_m", "duration_s")


@jit
def landed(config, t, t_last, stance, terms, y, forces, has_forces):
    """(exchange at this sample?, step length m) of the measured state y.

    `config` is an `ImpactDetectorConfig` as a `DETECTOR_RECORD`; `terms`
    are the kernels' at y; `forces` the feet's [F_x, F_z] (4, N), used when
    `has_forces` (contact onset), else the kinematic guard.
    """
    if t - t_last < config.min_swing_time_s:
        return False, 0.0
    swing = 1 - stance
    x_swing, z_swing, _, zd_swing = foot_motion(terms, y, swing)
    x_stance, z_stance, _, _ = foot_motion(terms, y, stance)
    step = x_swing - x_stance
    if step < config.min_step_length_m:
        return False, step
    if has_forces:  # contact onset
        return forces[2 * swing + 1] > config.contact_force_N, step
    # Kinematics only (no foot sensors): the guard of eq. (10), the ground
    # level with the stance foot.
    return z_swing - z_stance <= config.height_tolerance_m and zd_swing < 0, step
