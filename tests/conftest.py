"""Fixtures of the hardware tests: a virtual-bus configuration (`config`) and
scripted drives and boom node on it (`robot`), both per test."""

import pytest

from tests.test_hardware_interface import ScriptedRobot, virtual_config


@pytest.fixture
def config():
    return virtual_config()


@pytest.fixture
def robot(config):
    robot = ScriptedRobot(config)
    yield robot
    robot.close()
