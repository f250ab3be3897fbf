"""Test order: the real-time tests first, while the machine is quietest."""

REALTIME = "test_hardware_realtime.py"


def pytest_collection_modifyitems(session, config, items):
    items.sort(key=lambda item: item.path.name != REALTIME)
