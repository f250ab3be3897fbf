"""The live view of a hardware run: the snapshot's shared memory, the loop's
stop flag, the viewer's step count, and the page in a real browser."""

import json
import multiprocessing
import re
import subprocess
import sys
import threading

import numpy as np
import pytest
from PIL import Image

from saurian_drake.experiments.browser import browser_page
from saurian_drake.experiments.live_view import SETTLE_S, STEPS, STOP, StepCounter
from saurian_drake.experiments.walk import walk
from saurian_drake.systems.emulator.robot import CanRobotEmulator
from saurian_drake.systems.hardware.config import JOINTS, drive_of
from saurian_drake.systems.hardware.interface import STOPPED_FROM_PAGE
from saurian_drake.systems.hardware.protocol import EXIT_MOTOR_MODE
from saurian_drake.systems.hardware.snapshot import (
    RECORD_SIZE,
    STATE,
    TIME,
    TORQUES,
    LiveSnapshot,
)
from saurian_drake.systems.hardware.station import hardware_session
from saurian_drake.systems.scenario import load_scenario
from tests.test_hardware_hil import HIL, assert_safe_stop_was_last, hil_scenario, sent_by_host

TICKS = 20000


def _record(k: int) -> tuple[float, np.ndarray, np.ndarray]:
    """Tick k's record: every field a function of k, so a torn one shows."""
    return k * 1e-3, k + np.arange(14.0), -k - np.arange(4.0)


def _write_ticks(name: str, ticks: int) -> None:
    snapshot = LiveSnapshot(name)
    for k in range(ticks):
        t, y, u = _record(k)
        snapshot.write(t, y, u)
    snapshot.close()


@pytest.fixture
def snapshot():
    shared = LiveSnapshot(slots=64)
    yield shared
    shared.close()


def test_a_reader_in_another_process_sees_whole_ticks_in_order(snapshot):
    """A writer process streams ticks through a small ring as fast as it can;
    every record read is one whole tick, in order, and every tick is either
    read or counted as missed."""
    writer = multiprocessing.get_context("spawn").Process(
        target=_write_ticks, args=(snapshot.name, TICKS)
    )
    writer.start()
    after, read, missed = 0, [], 0
    while after < TICKS:
        after, records, lost = snapshot.read_new(after)
        read.extend(records)
        missed += lost
        if not writer.is_alive() and snapshot.head == after:
            break
    writer.join(timeout=60)
    assert writer.exitcode == 0
    assert len(read) + missed == TICKS == after
    records = np.array(read)
    assert records.shape[1] == RECORD_SIZE
    k = np.rint(records[:, TIME] * 1e3)
    assert np.all(np.diff(k) > 0)
    np.testing.assert_array_equal(records[:, STATE], k[:, None] + np.arange(14.0))
    np.testing.assert_array_equal(records[:, TORQUES], -k[:, None] - np.arange(4.0))
    assert k[-1] == TICKS - 1  # the newest tick is never lost


def test_a_reader_behind_the_ring_gets_the_newest_ticks(snapshot):
    for k in range(3 * snapshot.slots + 5):
        snapshot.write(*_record(k))
    after, records, lost = snapshot.read_new(0)
    assert after == 3 * snapshot.slots + 5
    assert lost == 2 * snapshot.slots + 5
    np.testing.assert_array_equal(
        np.rint(records[:, TIME] * 1e3), np.arange(lost, after, dtype=float)
    )
    assert snapshot.read_new(after)[1].shape == (0, RECORD_SIZE)


def test_the_stop_flag_and_the_end_cross_processes(snapshot):
    viewer = LiveSnapshot(snapshot.name)
    try:
        assert not snapshot.stop_requested() and viewer.stop_at is None
        viewer.request_stop(123.5)
        viewer.request_stop(456.0)  # the first click is the one kept
        assert snapshot.stop_requested() and snapshot.stop_at == 123.5
        assert not viewer.ended
        snapshot.end()
        assert viewer.ended
    finally:
        viewer.close()


def _walk_watched(scenario, output, snapshot, steps):
    with CanRobotEmulator(scenario) as emulator:
        with hardware_session(output, snapshot=snapshot) as session:
            result = walk(scenario=scenario, steps=steps)
    return result, session, emulator


def test_the_viewer_counts_the_steps_the_controller_took(tmp_path):
    """Every tick the loop wrote, through the controller's own detector, gives
    the exchanges at the very ticks the controller made them; and the loop
    that writes the snapshot walks exactly as the one without."""
    scenario = hil_scenario()
    snapshot = LiveSnapshot(slots=8192)
    try:
        watched, session, _ = _walk_watched(scenario, tmp_path / "watched", snapshot, 4)
        assert session.fault is None
        after, records, lost = snapshot.read_new(0)
    finally:
        snapshot.close()
    assert lost == 0 and after == len(records) > 1000
    counter = StepCounter(scenario)
    assert counter.add(records) == watched.metrics["steps"] == 4
    logged = watched.logs["last_step"][:, 0]
    times = logged[np.flatnonzero(np.diff(logged) != 0) + 1]
    np.testing.assert_allclose(counter.exchanges, times, rtol=0, atol=1e-9)
    # The walk's log, tick by tick, against a run without the snapshot.
    with CanRobotEmulator(scenario):
        with hardware_session(tmp_path / "plain"):
            plain = walk(scenario=scenario, steps=4)
    for key, values in plain.logs.items():
        np.testing.assert_array_equal(watched.logs[key], values, err_msg=key)


def test_the_stop_flag_is_the_safe_stop(tmp_path):
    """A stop asked for before the first tick: that tick makes the safe stop
    with the page's reason, and every drive's last frame is "exit motor mode"."""
    scenario = hil_scenario()
    snapshot = LiveSnapshot()
    try:
        snapshot.request_stop(1.0)
        result, session, emulator = _walk_watched(scenario, tmp_path, snapshot, 4)
    finally:
        snapshot.close()
    assert session.fault == STOPPED_FROM_PAGE
    assert result.metrics["stop_reason"] == f"safe stop: {STOPPED_FROM_PAGE}"
    assert not result.metrics["fell"] and result.metrics["steps"] == 0
    assert_safe_stop_was_last(scenario, emulator, tmp_path / scenario.hardware.capture_file)


def _pixels(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=float)


def test_the_page_draws_the_robot_and_its_stop_ends_the_run(tmp_path):
    """`saurian hardware hil_virtual_can.yaml --emulate --meshcat` (lockstep):
    a browser on its page sees the robot walk and the steps counted, clicks
    Stop; the run makes the safe stop (every drive's last frame "exit motor
    mode"), says why, writes its results and exits as for Ctrl-C."""
    steps = 60
    output = tmp_path / "run"
    command = [sys.executable, "-m", "saurian_drake.cli", "hardware", str(HIL)]
    command += ["--emulate", "--meshcat", "--steps", str(steps), "--output", str(output)]
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = []
    try:
        for line in run.stderr:
            err.append(line)
            found = re.search(r"live view at (http://localhost:\d+)", line)
            if found:
                break
        assert found, "".join(err)
        rest = threading.Thread(target=lambda: err.extend(run.stderr), daemon=True)
        rest.start()
        with browser_page(found.group(1)) as (page, errors):
            page.wait_for_timeout(1000 * SETTLE_S + 2500)  # the run starts SETTLE_S after
            page.screenshot(path=str(tmp_path / "walking.png"))
            page.get_by_text("Open Controls").click()
            readout = page.locator("li.cr", has_text=STEPS).locator("input").first
            seen_steps = float(readout.input_value())
            page.get_by_text(STOP, exact=True).click()
            # stderr is the thread's alone (communicate would read it too, and
            # could take the last lines from it); stdout is a line or two.
            run.wait(timeout=120)
            out = run.stdout.read()
            page_errors = list(errors)
        rest.join(timeout=10)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 130, "".join(err)
    assert page_errors == []
    assert f"saurian hardware: safe stop: {STOPPED_FROM_PAGE}" in "".join(err)
    assert f"safe stop: {STOPPED_FROM_PAGE}" in out
    # The robot is drawn (not a blank canvas) with the ground and the bars.
    image = _pixels(tmp_path / "walking.png")
    assert image.std() > 20
    assert (np.abs(image - 255).sum(axis=2) > 100).mean() > 0.02
    m = json.loads((output / "metrics.json").read_text())
    assert m["hardware"]["safe_stop_reason"] == STOPPED_FROM_PAGE
    assert m["stop_reason"] == f"safe stop: {STOPPED_FROM_PAGE}"
    assert m["stopped_by_user"] and not m["fell"]
    assert 0 < seen_steps <= m["steps"] < steps
    view = m["hardware"]["live_view"]
    assert view["stop_clicked_at"] is not None and view["click_to_last_exit_ms"] > 0
    assert m["hardware"]["viewer_fps"] > 0
    assert view["steps_counted"] == m["steps"] and view["ticks_missed"] == 0
    # Every drive's last frame from the host: "exit motor mode".
    sent = sent_by_host(output / "can.log")
    config = load_scenario(HIL).hardware
    for joint in JOINTS:
        assert sent[drive_of(config, joint).drive_id][-1] == EXIT_MOTOR_MODE, joint
