"""The walk's figures show what a roboticist looks for, readably."""

import unicodedata

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from saurian_drake.experiments.analysis import step_records
from saurian_drake.experiments.plots import forces_figure, phase_portrait_figure, tracking_figure
from saurian_drake.experiments.walk import DEFAULT_SCENARIO, walk
from saurian_drake.systems.scenario import load_scenario


@pytest.fixture(scope="module")
def logs():
    return walk(scenario=load_scenario(DEFAULT_SCENARIO), steps=3).logs


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_tracking_error_has_its_own_scale_and_the_limit_stays_visible(logs, tmp_path):
    dut = tracking_figure(logs, tmp_path / "tracking.png", torque_limit_Nm=5.0)
    angles, error, torques = dut.axes[0], dut.axes[4], dut.axes[5]
    # The error axis is scaled to the error (a fraction of a degree), not to
    # the joint angles (tens of degrees).
    assert np.ptp(error.get_ylim()) < 0.1 * np.ptp(angles.get_ylim())
    assert (
        max(abs(y) for y in error.get_ylim()) > np.degrees(np.abs(logs["tracking_error"])[1:]).max()
    )
    # Both limit lines are inside the torque axis and no legend covers it.
    low, high = torques.get_ylim()
    assert low < -5.0 and high > 5.0
    canvas = FigureCanvasAgg(dut)  # pyplot has let go of the figure
    canvas.draw()
    renderer = canvas.get_renderer()
    plot_area = torques.get_window_extent(renderer)
    assert not _overlaps(torques.get_legend().get_window_extent(renderer), plot_area)


def test_single_support_forces_have_their_own_scale_and_the_pass_threshold(logs, tmp_path):
    dut = forces_figure(logs, tmp_path / "forces.png", friction=0.6)
    whole, single, ratio = dut.axes[:3]
    # Touchdown peaks (hundreds of N) set the whole walk's scale; single
    # support (tens of N, the body weight of 52 N) has its own.
    assert whole.get_ylim()[1] > 300
    assert single.get_ylim()[1] < 100
    levels = {
        round(line.get_ydata()[0], 3) for line in ratio.get_lines() if len(line.get_ydata()) == 2
    }
    assert {0.6, 0.57} <= levels
    labels = [t.get_text() for t in whole.get_legend().get_texts()]
    assert any("touchdown" in label for label in labels)
    assert any("first step" in label for label in labels)
    caption = " ".join(t.get_text() for t in dut.texts)
    assert "first step" in caption and "excluded" in caption


def test_phase_portrait_labels_render_and_mark_impacts_and_flow(logs, tmp_path):
    dut = phase_portrait_figure(logs, tmp_path / "phase.png")
    ax = dut.axes[0]
    label = ax.get_ylabel()
    assert label == "dΘ/dt (deg/s)"
    assert not any(unicodedata.combining(c) for c in label + ax.get_xlabel())
    impacts = [line for line in ax.get_lines() if line.get_marker() == "x"]
    assert len(impacts) == len(step_records(logs))
    arrows = [a for a in ax.texts if getattr(a, "arrow_patch", None) is not None]
    assert len(arrows) >= len(step_records(logs))
