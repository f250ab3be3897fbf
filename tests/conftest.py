"""Fixtures of the hardware tests: a virtual-bus configuration (`config`) and
scripted drives and boom node on it (`robot`), both per test; and, for every
test, a copy of the kernel's CPU folder in place of the real one, so that a
real-time run's `poll_idle` never changes this machine's idle states."""

import pytest

from saurian_drake.systems.hardware import scheduling
from tests.test_hardware_interface import ScriptedRobot, virtual_config


@pytest.fixture(autouse=True)
def fake_cpu_sysfs(tmp_path_factory, monkeypatch):
    """cpuN/power/pm_qos_resume_latency_us for CPUs 0-63, each "0"."""
    root = tmp_path_factory.mktemp("cpu")
    for cpu in range(64):
        power = root / f"cpu{cpu}" / "power"
        power.mkdir(parents=True)
        (power / "pm_qos_resume_latency_us").write_text("0\n")
    monkeypatch.setattr(scheduling, "CPU_SYSFS", root)
    return root


@pytest.fixture
def config():
    return virtual_config()


@pytest.fixture
def robot(config):
    robot = ScriptedRobot(config)
    yield robot
    robot.close()
