"""Meshcat: the live view, the page's controls, and recordings.

Drake's built-in Meshcat (`pydrake.geometry.Meshcat`) serves the page on
localhost only. The view shows the robot, boom and terrain
(MeshcatVisualizer), contact-force arrows (ContactVisualizer) and the feet's
paths, and the camera follows the hip along x.
"""

import logging

import numpy as np
from pydrake.geometry import (
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
)
from pydrake.math import RigidTransform
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from saurian_drake.model.dynamics import pinned_model
from saurian_drake.model.robot import GRAVITY

log = logging.getLogger(__name__)

_FRAME_PERIOD_S = 1 / 32


def make_meshcat(announce: bool = True) -> Meshcat:
    """Returns a Meshcat server bound to localhost (nothing leaves the machine).

    Its page is at `web_url()`; `StaticHtml()` gives a standalone page of the
    scene (with a recording, if one was published) that plays offline.
    Without `announce` Drake does not log its URL: a server that only
    records a walk (`saurian walk --record`) is no live view to open.
    """
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    if not announce:
        drake_log.setLevel(logging.WARNING)
    try:
        return Meshcat(MeshcatParams(host="localhost"))
    finally:
        drake_log.setLevel(level)


class FollowAndTrail(LeafSystem):
    """Keeps the hip in view and draws the feet's recent paths.

    Following shifts the whole scene (Meshcat's `/drake` tree) by -hip_x
    rather than moving the camera, so that recordings replay it too.

    .. pydrake_system::

        name: FollowAndTrail
        input_ports:
        - measured_state (14: station order)

    The paths show the last `trail_s` seconds.
    """

    def __init__(self, meshcat: Meshcat, trail_s: float = 1.5, robot=None):
        super().__init__()
        self._meshcat = meshcat
        self._model = pinned_model(robot=robot)
        self._n = int(round(trail_s / _FRAME_PERIOD_S))
        self._input = self.DeclareVectorInputPort("measured_state", 14)
        # Ring buffer of foot positions: [next index, count, n x (l_x, l_z, r_x, r_z)].
        self._trail = self.DeclareDiscreteState(2 + 4 * self._n)
        self.DeclarePeriodicDiscreteUpdateEvent(_FRAME_PERIOD_S, 0.0, self._record)
        self.DeclarePeriodicPublishEvent(_FRAME_PERIOD_S, 0.0, self._draw)

    def _record(self, context, discrete_state):
        x = context.get_discrete_state(self._trail).value().copy()
        y = self._input.Eval(context)
        feet, _ = self._model.feet(y[:7], y[7:])
        i = int(x[0])
        x[2 + 4 * i : 6 + 4 * i] = feet.ravel()
        x[0] = (i + 1) % self._n
        x[1] = min(x[1] + 1, self._n)
        discrete_state.set_value(self._trail, x)

    def _draw(self, context):
        y = self._input.Eval(context)
        self._meshcat.SetTransform("/drake", RigidTransform([-y[0], 0.0, 0.0]), context.get_time())
        x = context.get_discrete_state(self._trail).value()
        count, start = int(x[1]), int(x[0])
        if count < 2:
            return
        order = (np.arange(count) + (start if count == self._n else 0)) % self._n
        points = x[2:].reshape(self._n, 4)[order]
        for k, (name, color) in enumerate(
            (("left", Rgba(0.85, 0.35, 0.2, 1)), ("right", Rgba(0.3, 0.7, 0.3, 1)))
        ):
            path = np.vstack([points[:, 2 * k], np.full(count, -0.25), points[:, 2 * k + 1]])
            self._meshcat.SetLine(f"/drake/foot_paths/{name}", path, 2.0, color)


def add_visualization(builder, plant, scene_graph, meshcat: Meshcat, measured_state, robot=None):
    """Adds the robot view, contact arrows and the camera follower (of
    `robot`, the default robot unless named). The view and the arrows scale
    with the robot: its leg length L (hip to foot, legs straight) and weight."""
    model = pinned_model(robot=robot)
    leg = float(model.hip_position(np.zeros(5))[1])
    weight = model.total_mass * GRAVITY
    MeshcatVisualizer.AddToBuilder(
        builder,
        scene_graph,
        meshcat,
        MeshcatVisualizerParams(role=Role.kIllustration, publish_period=_FRAME_PERIOD_S),
    )
    ContactVisualizer.AddToBuilder(
        builder,
        plant,
        meshcat,
        ContactVisualizerParams(
            # The weight drawn 0.7 L long; forces under 1 % of it not at all.
            publish_period=_FRAME_PERIOD_S,
            newtons_per_meter=weight / (0.7 * leg),
            force_threshold=0.01 * weight,
        ),
    )
    follower = builder.AddNamedSystem("follow_and_trail", FollowAndTrail(meshcat, robot=robot))
    builder.Connect(measured_state, follower.get_input_port())
    # A side view from -y (Drake's 2D default): the robot walks to the right.
    meshcat.Set2dRenderMode(xmin=-1.35 * leg, xmax=1.35 * leg, ymin=-0.27 * leg, ymax=2.0 * leg)


class MeshcatControls(LeafSystem):
    """The page's controls: step-length slider, push button, stop button.

    .. pydrake_system::

        name: MeshcatControls
        output_ports:
        - step_length (1: target sl_d from the slider, m)
        - push (2: [F_x, F_z] on the hip while a push lasts, N)

    Polled at 20 Hz. Stop ends the simulation cleanly (ReachedTermination).
    Without a `step_length_range_m` the page has no slider (a schedule sets
    the target) and `step_length` holds `step_length_m`.
    """

    STEP_LENGTH = "target step length (m)"
    PUSH = "push the hip forward"
    STOP = "stop"
    STOPPED = "stopped from the Meshcat page"

    def __init__(
        self,
        meshcat: Meshcat,
        *,
        step_length_m: float,
        step_length_range_m,
        push_force_N=(3.0, 0.0),
        push_duration_s: float = 0.1,
    ):
        super().__init__()
        self._meshcat = meshcat
        self._slider = step_length_range_m is not None
        if self._slider:  # none when a schedule sets the target
            lo, hi = step_length_range_m
            meshcat.AddSlider(self.STEP_LENGTH, lo, hi, 0.005, step_length_m)
        meshcat.AddButton(self.PUSH)
        meshcat.AddButton(self.STOP)
        self._push_force = np.asarray(push_force_N, float)
        self._push_duration = push_duration_s
        # [step length, end of the current push, push clicks seen]
        self._x = self.DeclareDiscreteState(np.array([step_length_m, -1.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(0.05, 0.0, self._poll)
        self.DeclareVectorOutputPort("step_length", 1, self._calc_sl, {self.xd_ticket()})
        self.DeclareVectorOutputPort("push", 2, self._calc_push)

    def _poll(self, context, discrete_state):
        if self._meshcat.GetButtonClicks(self.STOP) > 0:
            return EventStatus.ReachedTermination(self, self.STOPPED)
        x = context.get_discrete_state(self._x).value().copy()
        if self._slider:
            x[0] = self._meshcat.GetSliderValue(self.STEP_LENGTH)
        clicks = self._meshcat.GetButtonClicks(self.PUSH)
        if clicks > x[2]:
            x[1], x[2] = context.get_time() + self._push_duration, clicks
        discrete_state.set_value(self._x, x)
        return EventStatus.Succeeded()

    def _calc_sl(self, context, output: BasicVector):
        output.SetFromVector([context.get_discrete_state(self._x).value()[0]])

    def _calc_push(self, context, output: BasicVector):
        until = context.get_discrete_state(self._x).value()[1]
        output.SetFromVector(self._push_force if context.get_time() < until else np.zeros(2))
