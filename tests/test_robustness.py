"""The Sec. 6 experiments (issue 5): every scenario of diagrams/ passes.

Each walks its whole scenario under the one pass criterion of the report
and the campaigns (`campaign.passed`): no fall, and after the first step the
stance foot loaded and inside the friction cone with a 5 % margin in single
support, and each touchdown's impulse inside the cone.
"""

import numpy as np
import pytest

from saurian_drake.experiments.analysis import step_records
from saurian_drake.experiments.campaign import Engine, passed
from saurian_drake.experiments.walk import walk
from saurian_drake.gaits.library import load_library
from saurian_drake.systems.scenario import load_scenario
from tests.test_scenario import DIAGRAMS

SCENARIOS = (
    "slopes",
    "stairs",
    "push_forward",
    "push_backward",
    "torque_impulse",
    "mass_80",
    "mass_120",
    "everything",
)


def _walk(name):
    """One scenario's walk: (scenario, metrics, step records, logs)."""
    scenario = load_scenario(DIAGRAMS / f"{name}.yaml")
    result = walk(scenario=scenario)
    return scenario, result.metrics, step_records(result.logs), result.logs


@pytest.fixture(scope="module")
def walks():
    """The walks of every scenario, two at a time (one per core)."""
    engine = Engine(workers=2, progress=False)
    try:
        runs = dict(zip(SCENARIOS, engine.map(_walk, list(SCENARIOS), "scenarios")))
    finally:
        engine.close()
    return runs.__getitem__


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_passes(walks, name):
    scenario, m, *_ = walks(name)
    assert not m["fell"], m["fall_reason"]
    assert m["steps"] == scenario.steps
    assert passed(m, scenario.plant.contact.friction), {
        k: m[k] for k in ("min_normal_force_N", "max_friction_ratio", "max_impulse_ratio")
    }


def test_pushes_change_the_speed_as_in_fig_9(walks):
    """Forward faster, backward slower than the nominal walk (the paper:
    0.53 and 0.20 m/s around 0.42 m/s)."""
    forward, backward = (walks(n)[1]["mean_speed_mps"] for n in ("push_forward", "push_backward"))
    nominal = load_library().gait(0.15).speed_mps
    assert forward > 1.1 * nominal and backward < nominal / 1.1


def test_terrain_needs_no_torque_saturation(walks):
    """Over ±3° and ±10 mm the motors keep headroom: no tick at the limit."""
    for name in ("slopes", "stairs"):
        assert walks(name)[1]["torque_saturated_fraction"] == 0.0, name


def test_speed_recovers_after_the_torque_impulses(walks):
    """Figs. 9-10: the step speed of the last four steps is back within 5 %
    of the speed before the impulses (after steps ten and fourteen)."""
    scenario, _, records, logs = walks("torque_impulse")
    speed = records[:, 3] / records[:, 4]
    before, after = np.mean(speed[2:10]), np.mean(speed[-4:])
    assert after == pytest.approx(before, rel=0.05)
    # Each impulse did strike: the tracking error in the 0.1 s from it is
    # far above that of the same phase one step earlier.
    error = np.max(np.abs(logs["joints"] - logs["references"]), axis=1)

    def peak(t0):
        return error[(logs["t"] >= t0) & (logs["t"] < t0 + 0.1)].max()

    impulses = scenario.disturbances.impulses
    assert len(impulses) == 2
    for impulse in impulses:
        hit, earlier = (records[impulse.after_step - k, 0] + impulse.delay_s for k in (1, 2))
        assert peak(hit) > 5 * peak(earlier)
