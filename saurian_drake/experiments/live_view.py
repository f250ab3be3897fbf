"""The live view of a run on hardware: the measured robot in Meshcat, and a Stop button.

`LiveView(scenario)` (a context manager, in the run's process) creates the
loop's `hardware.snapshot.LiveSnapshot` and starts the viewer, a process of
its own (spawned): the loop's only cost is the snapshot's write and the
stop flag's poll in each tick, and the page is drawn by another interpreter,
niced below the loop and, in real time, off the loop's CPUs
(`hardware.scheduling.cpus`) if others are left. The viewer owns the Meshcat server (localhost only,
`visualization.make_meshcat`) and, `FRAME_RATE_HZ` times a second, draws

- the robot as measured (the boom's hip travel, height and pitch, the
  drives' joint angles), with the same model, terrain and side view as the
  simulated walk's page (`visualization`), the scene following the hip;
- each joint's commanded torque as a bar scaled to the controller's torque
  limit (the limit is the frame; left leg orange, right green, hips above
  knees);
- the steps taken (a read-out in the controls), counted with the
  controller's own detector (`control.impact.landed`, the kinematic guard the
  hardware branch uses) over every tick's measured state, so that it counts
  what the controller counted;

and it polls its Stop button every `_POLL_S` between frames. The run waits
for the page: it starts `SETTLE_S` after a browser has opened it, so that
the browser's start and the page's loading (which on the 2-vCPU machine of
docs/hardware.md held the loop's tick up to 9.6 ms) come before the drives
enter motor mode. A click sets
the snapshot's stop flag; the loop's next tick makes the safe stop with the
reason `STOPPED_FROM_PAGE` (frames first, logging after), as for Ctrl-C.
When the run is over the viewer reports its frame rate (`summary`:
`viewer_fps`, frames, ticks it missed, when the click was seen).
"""

import dataclasses
import logging
import multiprocessing
import os
import signal
import time

import numpy as np
from pydrake.geometry import Box, MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Role
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from saurian_drake.model import kernels
from saurian_drake.model.dynamics import pinned_model
from saurian_drake.model.jit import fill_record
from saurian_drake.model.robot import CoordinateMap, load_robot
from saurian_drake.systems.control.compound import model_terms
from saurian_drake.systems.control.impact import DETECTOR_RECORD, landed
from saurian_drake.systems.hardware.config import JOINTS
from saurian_drake.systems.hardware.interface import STOPPED_FROM_PAGE
from saurian_drake.systems.hardware.snapshot import STATE, TIME, TORQUES, LiveSnapshot
from saurian_drake.systems.station import contact_properties
from saurian_drake.systems.terrain import add_terrain, make_profile
from saurian_drake.systems.visualization import make_meshcat

log = logging.getLogger(__name__)

FRAME_RATE_HZ = 50.0
# The Stop button is polled this often between frames (s).
_POLL_S = 0.002
# The viewer process runs at this niceness above the run's.
_NICE = 5
# It gets this long to start, and to report after the run (s).
_START_S = 120.0
# How long after a browser opened the page the run starts (s): its scripts
# and the scene load in that time.
SETTLE_S = 3.0
_END_S = 10.0

STOP = "stop"
STEPS = "steps taken"

__all__ = ["FRAME_RATE_HZ", "STOP", "STEPS", "STOPPED_FROM_PAGE", "LiveView", "StepCounter"]


class StepCounter:
    """The support-leg exchanges in a run's ticks, as the controller detects them.

    `add(records)` takes ticks (`snapshot` records, in order). The
    controller's tick at time t + T reads the measured state of the
    interface's tick at t (T the control period), so a record of time t is
    judged at t + T; the controller starts with the left leg in support and
    its last exchange at t = 0.
    """

    def __init__(self, scenario):
        control = scenario.controller
        self._kernels = kernels.load_kernels(scenario.robot)
        self._p = kernels.parameter_vector(control.internal_model)
        self._rotor = control.reflected_inertia_kg_m2
        self._period = control.period_s
        self._detector = np.zeros(1, DETECTOR_RECORD)
        fill_record(self._detector[0], scenario.gait.detector)
        self._no_forces = np.full(4, np.nan)
        self.steps = 0
        # The controller's tick-clock time of each exchange (s).
        self.exchanges: list[float] = []
        self.stance = 0
        self._t_last = 0.0
        self._first = True

    def add(self, records: np.ndarray) -> int:
        """Counts the exchanges in `records`; returns the steps so far."""
        for record in records:
            t = record[TIME] + self._period
            y = np.ascontiguousarray(record[STATE])
            if self._first:  # the controller's first tick starts the step
                self._first = False
                continue
            terms = model_terms(y[:7], self._p, self._rotor, self._kernels)
            exchange, _ = landed(
                self._detector[0], t, self._t_last, self.stance, terms, y, self._no_forces, False
            )
            if exchange:
                self.stance = 1 - self.stance
                self._t_last = t
                self.steps += 1
                self.exchanges.append(t)
        return self.steps


class HardwarePage:
    """The page's drawing (in the viewer's process): robot, torque bars, read-out, Stop."""

    def __init__(self, meshcat, scenario):
        self._meshcat = meshcat
        simulated = scenario.simulated()
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlant(simulated.plant_config, builder)
        robot = load_robot(simulated.robot)
        robot.add_to(plant, simulated.plant.model)
        add_terrain(
            plant, make_profile(simulated.terrain), contact_properties(simulated.plant.contact)
        )
        plant.Finalize()
        MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
        self._diagram = builder.Build()
        self._context = self._diagram.CreateDefaultContext()
        self._plant, self._coordinates = plant, CoordinateMap(plant, robot)
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        # The walk's side view (`visualization.add_visualization`), scaled to the leg.
        leg = float(pinned_model(robot=robot).hip_position(np.zeros(5))[1])
        meshcat.Set2dRenderMode(xmin=-1.35 * leg, xmax=1.35 * leg, ymin=-0.27 * leg, ymax=2.0 * leg)
        self._limit = scenario.controller.torque_limit_Nm
        self._bars(leg)
        meshcat.AddSlider(STEPS, 0, 10000, 1, 0)
        meshcat.AddButton(STOP)

    def _bars(self, leg: float) -> None:
        """Four bars above the robot: [h_l, h_r, k_l, k_r], full width = the limit."""
        # Top left of the side view, clear of the torso (it leans forward).
        self._half_width = 0.42 * leg
        self._bar_x = -0.85 * leg
        self._bar_z = [1.9 * leg - i * 0.07 * leg for i in range(4)]
        self._bar_height = 0.05 * leg
        left, right = Rgba(0.85, 0.35, 0.2, 1), Rgba(0.3, 0.7, 0.3, 1)
        for i, joint in enumerate(JOINTS):
            frame = f"/torques/{joint}/limit"
            self._meshcat.SetObject(
                frame,
                Box(2 * self._half_width, 0.001, self._bar_height),
                Rgba(0.5, 0.5, 0.5, 0.25),
            )
            self._meshcat.SetTransform(frame, RigidTransform([self._bar_x, 0.0, self._bar_z[i]]))
            # A unit box, stretched to the torque each frame.
            color = left if i % 2 == 0 else right
            self._meshcat.SetObject(
                f"/torques/{joint}/bar", Box(1.0, 0.002, self._bar_height), color
            )
        self._meshcat.SetObject(
            "/torques/zero", Box(0.004, 0.003, 4 * 0.07 * leg), Rgba(0.2, 0.2, 0.2, 1)
        )
        self._meshcat.SetTransform(
            "/torques/zero",
            RigidTransform([self._bar_x, 0.0, self._bar_z[0] - 1.5 * 0.07 * leg]),
        )

    def draw(self, record: np.ndarray, steps: int) -> None:
        """One frame: the robot at the record's measured state, its torques, the steps."""
        y = record[STATE]
        self._plant.SetPositions(self._plant_context, self._coordinates.plant_q(y[:7]))
        self._diagram.ForcedPublish(self._context)
        # The hip stays in view: the scene moves by -hip_x (as the walk's page does).
        self._meshcat.SetTransform("/drake", RigidTransform([-y[0], 0.0, 0.0]))
        for i, (joint, u) in enumerate(zip(JOINTS, record[TORQUES])):
            share = float(np.clip(u / self._limit, -1.0, 1.0))
            length = max(abs(share) * self._half_width, 1e-4)
            X = np.eye(4)
            X[0, 0] = length
            X[0, 3] = self._bar_x + 0.5 * length * np.sign(share)
            X[2, 3] = self._bar_z[i]
            self._meshcat.SetTransform(f"/torques/{joint}/bar", X)
        self._meshcat.SetSliderValue(STEPS, steps)

    def stop_clicked(self) -> bool:
        return self._meshcat.GetButtonClicks(STOP) > 0


def _serve(connection, memory_name: str, scenario, frame_rate_Hz: float, parent: int) -> None:
    """The viewer's process: draws the run until it ends (or its process
    `parent` is gone, even killed outright), then reports."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run ends it, after its stop
    os.nice(_NICE)
    # Off the loop's own CPUs, if it has some and others are left.
    config = scenario.hardware
    if config.realtime_rate > 0 and config.scheduling.cpus:
        others = set(os.sched_getaffinity(0)) - set(config.scheduling.cpus)
        if others:
            os.sched_setaffinity(0, others)
    try:
        meshcat = make_meshcat(announce=False)
        page = HardwarePage(meshcat, scenario)
        counter = StepCounter(scenario)
        snapshot = LiveSnapshot(memory_name)
    except Exception as e:  # reported to the run, which raises it
        connection.send(("error", f"{type(e).__name__}: {e}"))
        return
    connection.send(("ready", meshcat.web_url()))
    while meshcat.GetNumActiveConnections() == 0:  # the run waits for its page
        if os.getppid() != parent or connection.poll():
            snapshot.close()
            return
        time.sleep(0.05)
    time.sleep(SETTLE_S)
    connection.send(("open", None))
    frame_s = 1.0 / frame_rate_Hz
    seen, lost, frames = 0, 0, []
    clicked_at = None
    next_frame = time.monotonic()
    while not snapshot.ended and os.getppid() == parent:
        seen, records, missed = snapshot.read_new(seen)
        lost += missed
        if len(records):
            counter.add(records)
            page.draw(records[-1], counter.steps)
            frames.append(time.monotonic())
        next_frame += frame_s
        # Between frames: the Stop button, every _POLL_S.
        while (now := time.monotonic()) < next_frame and not snapshot.ended:
            if clicked_at is None and page.stop_clicked():
                clicked_at = time.time()
                snapshot.request_stop(clicked_at)
            time.sleep(min(_POLL_S, max(next_frame - now, 0.0)))
        if now > next_frame + frame_s:  # drawing fell behind: no burst to catch up
            next_frame = now
    seen, records, missed = snapshot.read_new(seen)
    counter.add(records)
    if len(records):
        page.draw(records[-1], counter.steps)
    span = frames[-1] - frames[0] if len(frames) > 1 else 0.0
    if os.getppid() != parent:  # nobody to report to
        snapshot.close()
        return
    connection.send(
        (
            "summary",
            {
                "viewer_fps": (len(frames) - 1) / span if span > 0 else None,
                "frames": len(frames),
                "ticks_seen": seen,
                "ticks_missed": lost + missed,
                "steps_counted": counter.steps,
                "stop_clicked_at": clicked_at,
            },
        )
    )
    snapshot.close()
    try:
        connection.recv()  # the page stays up until the run lets it go
    except (EOFError, OSError):
        pass  # the run is gone


@dataclasses.dataclass
class ViewSummary:
    """What the viewer reported when the run ended."""

    url: str
    viewer_fps: float | None = None
    frames: int = 0
    ticks_seen: int = 0
    ticks_missed: int = 0
    steps_counted: int = 0
    # When the viewer saw the Stop click (time.time()), if it did.
    stop_clicked_at: float | None = None


class LiveView:
    """The viewer of a run on hardware (a context manager; see the module).

    `snapshot` is what the run's `hardware_session` takes; `url` the page's
    address; `summary` (a ViewSummary) is there once it has ended.
    """

    def __init__(self, scenario, *, frame_rate_Hz: float = FRAME_RATE_HZ):
        self._arguments = (scenario, frame_rate_Hz)
        self.snapshot: LiveSnapshot | None = None
        self.url: str | None = None
        self.summary: ViewSummary | None = None
        self._process = None
        self._connection = None

    def __enter__(self) -> "LiveView":
        self.snapshot = LiveSnapshot()
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(
            target=_serve,
            args=(child, self.snapshot.name, *self._arguments, os.getpid()),
            name="saurian-live-view",
            daemon=True,
        )
        self._process.start()
        child.close()
        try:
            if not self._connection.poll(_START_S):
                raise RuntimeError(f"the live view did not start in {_START_S:g} s")
            status, detail = self._connection.recv()
            if status == "error":
                raise RuntimeError(f"the live view failed to start: {detail}")
        except BaseException:
            self._end()
            raise
        self.url = detail
        log.info("live view at %s (its Stop button is a safe stop)", self.url)
        log.info("the run starts %g s after the page is open in a browser", SETTLE_S)
        try:
            while not self._connection.poll(0.2):  # Ctrl-C ends the wait
                if not self._process.is_alive():
                    raise RuntimeError("the live view ended before its page was opened")
            self._connection.recv()
        except BaseException:
            self._end()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.snapshot.end()
        report = {}
        try:
            if self._connection.poll(_END_S):
                report = self._connection.recv()[1]
        except (EOFError, BrokenPipeError):
            log.error("the live view ended early (exit code %s)", self._process.exitcode)
        self.summary = ViewSummary(url=self.url, **report)
        self._end()

    def _end(self) -> None:
        try:
            self._connection.send("end")
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout=_END_S)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self._connection.close()
        self.snapshot.close()
