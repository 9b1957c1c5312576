"""Every test of a module that starts ROS 2 processes or DDS participants carries the ``ros`` marker.

Such modules use the helpers of ``rosutil`` (``Processes``, ``ros_env``) or the test-local nodes built on
them (``Listener``, ``Probe``); their tests are marked here, so ``pytest -m "not ros"`` runs the core,
the file formats and the command line without starting a node (docs/architecture.md).
"""

import pytest

ROS_HELPERS = ("Processes", "ros_env", "node_env", "Listener", "Probe", "unique_domain_id")


def pytest_collection_modifyitems(items):
    for item in items:
        module = getattr(item, "module", None)
        if module is not None and any(name in vars(module) for name in ROS_HELPERS):
            item.add_marker(pytest.mark.ros)
