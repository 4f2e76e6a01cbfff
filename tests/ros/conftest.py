"""Fixtures for tests that start real rclpy nodes.

Every test gets its own DDS domain id (1..100) and discovery is limited to this machine, so
parallel test runs and other ROS processes on the network cannot see each other; the workers of a
pytest-xdist run take disjoint ids (test_node_helpers.domain_slot).
"""
import itertools
import os
from pathlib import Path

import pytest

from test_node_helpers import domain_slot

# Must be set before rclpy creates any context (in this process and in subprocesses it starts).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; warns if set

_HERE = Path(__file__).resolve().parent
_counter = itertools.count()


def in_ci():
    return os.environ.get('CI', '').strip().lower() in {'1', 'true', 'yes', 'on'}


def require_rclpy():
    """Import rclpy; skip when it is missing locally, but FAIL when it is missing in CI."""
    try:
        import rclpy
    except ImportError as exc:
        msg = f'rclpy is not importable ({exc}); run `make venv`'
        if in_ci():
            pytest.fail(msg, pytrace=False)
        pytest.skip(msg)
    return rclpy


def pytest_collection_modifyitems(config, items):
    """Mark everything under tests/ros with @pytest.mark.ros (select with -m ros / -m "not ros")."""
    for item in items:
        if _HERE in Path(str(item.path)).resolve().parents:
            item.add_marker(pytest.mark.ros)


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    """Keep each phase's report on the item (``item.rep_call``): a shared node
    (test_node_helpers.SharedNode) is ended after a test that failed."""
    rep = yield
    setattr(item, f'rep_{rep.when}', rep)
    return rep


@pytest.fixture
def domain_id():
    """A DDS domain id in 1..100, different for each test of this process (and of the other
    pytest-xdist workers of the run)."""
    return 1 + domain_slot(next(_counter), 7)


@pytest.fixture
def ros_env(domain_id):
    """Environment for a ROS subprocess that should talk to this test's domain."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


@pytest.fixture
def rclpy_module():
    return require_rclpy()


@pytest.fixture
def ros_context(rclpy_module, domain_id):
    """An initialised, isolated rclpy Context on this test's domain; shut down afterwards."""
    ctx = rclpy_module.Context()
    rclpy_module.init(context=ctx, domain_id=domain_id)
    try:
        yield ctx
    finally:
        rclpy_module.try_shutdown(context=ctx)
