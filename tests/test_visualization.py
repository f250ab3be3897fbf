"""Meshcat in a real headless browser, the page's controls, and the diagram
pictures."""

import re
import threading
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pydrake.systems.analysis import Simulator

from saurian_drake.experiments.analysis import step_records
from saurian_drake.experiments.browser import browser_page, screenshots
from saurian_drake.experiments.pictures import system_and_port_names, walking_diagram
from saurian_drake.experiments.walk import DEFAULT_SCENARIO, build_walking_diagram, walk
from saurian_drake.systems.control.compound import LAST_STEP, PHASE
from saurian_drake.systems.scenario import load_scenario
from saurian_drake.systems.station import set_station_state
from saurian_drake.systems.visualization import MeshcatControls, make_meshcat

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"


def _pixels(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=float)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("recording")
    meshcat = make_meshcat()
    result = walk(
        scenario=load_scenario(DEFAULT_SCENARIO),
        steps=4,
        meshcat=meshcat,
        record_html=out / "walk.html",
    )
    return out, result


def test_recording_replays_in_a_real_browser(recording):
    out, result = recording
    assert result.metrics["steps"] == 4
    page = out / "walk.html"
    shots = {out / "early.png": 600, out / "late.png": 1800}
    errors = screenshots(page.as_uri(), shots)
    assert errors == []
    early, late = (_pixels(p) for p in shots)
    # The robot is drawn (not a blank canvas), and it moved between moments.
    for image in (early, late):
        assert image.std() > 20
        assert (np.abs(image - 255).sum(axis=2) > 100).mean() > 0.02
    assert np.abs(early - late).sum(axis=2).astype(bool).mean() > 0.005


def test_live_view_and_the_stop_button(tmp_path):
    """A browser on the live page clicks Stop; the walk ends cleanly.

    Meshcat belongs to the thread that made it, so the walk runs here and the
    browser in a thread of its own.
    """
    meshcat = make_meshcat()
    url = meshcat.web_url()
    seen = {}

    def look_and_stop():
        try:
            with browser_page(url) as (page, errors):
                page.wait_for_timeout(2500)
                page.screenshot(path=str(tmp_path / "live.png"))
                page.get_by_text("Open Controls").click()
                page.get_by_text(MeshcatControls.STOP, exact=True).click()
                page.wait_for_timeout(1000)
                seen["errors"] = list(errors)
        except Exception as e:  # reported below, in the test's thread
            seen["failure"] = e

    browser = threading.Thread(target=look_and_stop)
    browser.start()
    result = walk(
        scenario=load_scenario(DEFAULT_SCENARIO),
        steps=60,
        meshcat=meshcat,
        live_controls=True,
        realtime_rate=1.0,
    )
    browser.join(timeout=60)
    assert "failure" not in seen, seen.get("failure")
    assert seen["errors"] == []
    m = result.metrics
    assert m["stopped_by_user"] and not m["fell"] and m["steps"] < 60
    assert _pixels(tmp_path / "live.png").std() > 20


def test_the_slider_changes_the_walked_step_length():
    meshcat = make_meshcat()
    scenario = load_scenario(DEFAULT_SCENARIO, data="gait: {step_length_m: 0.13}")
    walking = build_walking_diagram(scenario, meshcat=meshcat, live_controls=True)
    simulator = Simulator(walking.diagram)
    context = simulator.get_mutable_context()
    set_station_state(
        walking.station,
        walking.station.GetMyMutableContextFromRoot(context),
        walking.initial_q,
        walking.initial_v,
    )
    simulator.AdvanceTo(4.0)
    meshcat.SetSliderValue(MeshcatControls.STEP_LENGTH, 0.17)
    simulator.AdvanceTo(9.0)
    log = walking.loggers["walk"].FindLog(context)
    t, last = log.sample_times(), None
    outputs = log.data().T[:, 14:]
    records = step_records(
        {"step_count": outputs[:, PHASE][:, 2], "last_step": outputs[:, LAST_STEP]}
    )
    before = records[(records[:, 0] > 2.0) & (records[:, 0] < 4.0), 3]
    after = records[records[:, 0] > 6.5, 3]
    assert len(before) >= 2 and len(after) >= 2, (t[-1], last)
    assert after.mean() > before.mean() + 0.02


@pytest.mark.parametrize(
    "name, scenario",
    [
        ("walking.svg", DEFAULT_SCENARIO),
        ("hardware.svg", DIAGRAMS / "hil_virtual_can.yaml"),
    ],
)
def test_committed_pictures_show_the_real_diagrams(name, scenario):
    svg = (DIAGRAMS / name).read_text()
    shown = {re.sub(r"^name=", "", t) for t in re.findall(r">([^<>]+)</text>", svg)}
    diagram = walking_diagram(load_scenario(scenario))
    missing = {n for n in system_and_port_names(diagram) if n not in shown}
    assert not missing, f"{name} is out of date (run saurian diagram): {sorted(missing)}"


def test_meshcat_draws_rabbit_as_its_urdf_says(tmp_path):
    """RABBIT in Meshcat: its own links under its own model's path, and a
    recording that shows a robot of its size (taller than Saurian's view)."""
    meshcat = make_meshcat()
    result = walk(
        scenario=load_scenario(DIAGRAMS / "rabbit" / "walk.yaml"),
        steps=2,
        meshcat=meshcat,
        record_html=tmp_path / "rabbit.html",
    )
    assert result.metrics["steps"] == 2
    for link in ("torso", "left_femur", "right_tibia", "left_toe"):
        assert meshcat.HasPath(f"/drake/visualizer/rabbit/{link}"), link
    assert not meshcat.HasPath("/drake/visualizer/saurian")
    shot = tmp_path / "rabbit.png"
    assert screenshots((tmp_path / "rabbit.html").as_uri(), {shot: 1200}) == []
    image = _pixels(shot)
    drawn = np.abs(image - 255).sum(axis=2) > 100
    # The robot fills much of the view's height, as the view is scaled to its leg.
    rows = np.flatnonzero(drawn.mean(axis=1) > 0.002)
    assert rows.size and (rows.max() - rows.min()) > 0.5 * image.shape[0]
