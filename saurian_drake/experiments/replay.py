"""The replay page of a run written earlier: `saurian replay`, `saurian hardware --record`.

A run's log holds the measured state at every controller sample (on the
robot: the boom node's hip and pitch and the drives' joint angles); the
replay plays it back into the same Meshcat scene a walk's `--record` draws
(the robot, the boom, the terrain, the camera following the hip and the
feet's paths), from the log alone, after the run: nothing in the run's loop
is involved. The robot and the terrain come from the folder's run.json
(`runs.write_run_record`), or from a scenario named for a folder without one
(a walk's), else the default robot on level ground.
"""

import logging
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    Role,
    SceneGraph,
)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain, TrajectorySource
from pydrake.systems.rendering import MultibodyPositionToGeometryPose
from pydrake.trajectories import PiecewisePolynomial

from saurian_drake.experiments.analysis import station_states
from saurian_drake.experiments.outputs import write_file_atomically
from saurian_drake.experiments.runs import RunFolder
from saurian_drake.model.dynamics import pinned_model
from saurian_drake.model.robot import CoordinateMap, load_robot
from saurian_drake.systems.terrain import Flat, TerrainProfile, add_terrain, make_profile
from saurian_drake.systems.visualization import FollowAndTrail, make_meshcat

log = logging.getLogger(__name__)

_FRAME_PERIOD_S = 1 / 32


def replay_scene(run: RunFolder, scenario=None) -> tuple[str | None, np.ndarray]:
    """The robot (name or folder, None: the default) and terrain segments
    (m) to draw `run` in: the scenario's if one is named, else the run's
    record, else the default robot on level ground (logged)."""
    if scenario is not None:
        return scenario.robot, make_profile(scenario.terrain).segments
    if run.record is not None:
        segments = run.terrain_segments
        if segments is None:
            segments = make_profile(Flat()).segments
        return run.robot, segments
    log.warning(
        "%s has no run.json: drawing the default robot on level "
        "ground (name the run's scenario with --scenario to draw its own)",
        run.path,
    )
    return None, make_profile(Flat()).segments


def replay_html(run: RunFolder, *, robot=None, terrain_segments=None) -> str:
    """The standalone Meshcat page that plays `run`'s measured states back
    in its own time (the robot `robot` on `terrain_segments`); returns its
    HTML."""
    t = np.asarray(run.logs["t"], float)
    states = station_states(run.logs)
    keep = np.concatenate([[True], np.diff(t) > 0])  # strictly increasing times
    t, states = t[keep], states[keep]
    r = load_robot(robot)
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    # The plant only places the geometry: it is never stepped.
    plant = MultibodyPlant(time_step=0.0)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    r.add_to(plant)
    if terrain_segments is None:
        terrain_segments = make_profile(Flat()).segments
    add_terrain(plant, TerrainProfile(np.asarray(terrain_segments, float)), ProximityProperties())
    plant.Finalize()
    coordinates = CoordinateMap(plant, r)
    source = builder.AddNamedSystem(
        "measured_state", TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, states.T))
    )
    # Station order -> the plant's positions.
    select = np.zeros((plant.num_positions(), states.shape[1]))
    select[coordinates.q_index, np.arange(len(coordinates.q_index))] = 1.0
    positions = builder.AddNamedSystem("positions", MatrixGain(select))
    to_pose = builder.AddNamedSystem("to_pose", MultibodyPositionToGeometryPose(plant))
    builder.Connect(source.get_output_port(), positions.get_input_port())
    builder.Connect(positions.get_output_port(), to_pose.get_input_port())
    builder.Connect(
        to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id())
    )
    meshcat = make_meshcat(announce=False)
    MeshcatVisualizer.AddToBuilder(
        builder,
        scene_graph,
        meshcat,
        MeshcatVisualizerParams(role=Role.kIllustration, publish_period=_FRAME_PERIOD_S),
    )
    follower = builder.AddNamedSystem("follow_and_trail", FollowAndTrail(meshcat, robot=robot))
    builder.Connect(source.get_output_port(), follower.get_input_port())
    # The walk's side view (systems.visualization.add_visualization).
    leg = float(pinned_model(robot=robot).hip_position(np.zeros(5))[1])
    meshcat.Set2dRenderMode(xmin=-1.35 * leg, xmax=1.35 * leg, ymin=-0.27 * leg, ymax=2.0 * leg)
    simulator = Simulator(builder.Build())
    meshcat.StartRecording()
    simulator.AdvanceTo(float(t[-1]))
    meshcat.StopRecording()
    meshcat.PublishRecording()
    return meshcat.StaticHtml()


def write_replay(run: RunFolder, path: Path, scenario=None) -> Path:
    """Writes `run`'s replay page (`replay_html`, the scene of `replay_scene`)
    to `path`; returns it."""
    robot, segments = replay_scene(run, scenario)
    html = replay_html(run, robot=robot, terrain_segments=segments)
    return write_file_atomically(path, html)
