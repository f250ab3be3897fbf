"""Where a walk starts: the robot just after an impact on its gait's orbit.

`initial_walking_state(scenario, library)` is the station-order state that
the walk (`experiments.walk`) and the emulator's plant (`systems.emulator`)
start from: the fixed point of the scenario's initial gait (its hybrid zero
dynamics on the controller's pinned model), placed on the terrain.
"""

from saurian_drake.gaits.zero_dynamics import HybridZeroDynamics, post_impact_state
from saurian_drake.model.dynamics import pinned_model
from saurian_drake.systems.scenario import Scenario
from saurian_drake.systems.terrain import make_profile


def initial_walking_state(scenario: Scenario, library):
    """Station-order (q, v) just after an impact on the initial gait's orbit.

    The left leg is in support, its foot at x = 0 on the ground.
    """
    gait = library.gait(scenario.gait.initial_step_length_m)
    model = pinned_model(scenario.controller.internal_model, scenario.robot)
    hzd = HybridZeroDynamics(gait.constraints, model)
    q_s, v_s, _ = post_impact_state(hzd, gait.fixed_point)
    ground = make_profile(scenario.terrain).height(0.0)
    return model.full_state(q_s, v_s, stance=0, stance_foot=(0.0, ground))
