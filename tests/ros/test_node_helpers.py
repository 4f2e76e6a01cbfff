"""Shared helpers of the flexgust_node tests (no tests here).

A node process is expensive to start (trim + QZ + turbulence kernels: 5-50 s on a loaded machine),
so each test module starts its processes once, on a DDS domain of its own (ids 101..200; the
function-scoped ``domain_id`` fixture of conftest.py uses 1..100), and its tests share them
(:class:`SharedNode`).  The test process joins that domain with its own rclpy Context and a
listener node spun in a thread.  Every wait is bounded; every test also runs under
:func:`alarm_timeout`.
"""
from __future__ import annotations

import contextlib
import itertools
import os
import signal
import threading
import time
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parents[2]
NODE_YAML = ROOT / 'config' / 'flexgust_node.yaml'
GLA_YAML = ROOT / 'config' / 'gla_controller.yaml'
#: [s] the longest a node may take to start here (trim + QZ + kernels on a loaded 2-core machine)
STARTUP_S = 150.0
_module_counter = itertools.count()


def require_rclpy():
    """Import rclpy; skip locally without it, FAIL in CI (as conftest.require_rclpy)."""
    try:
        import rclpy
    except ImportError as exc:
        msg = f'rclpy is not importable ({exc}); run `make venv`'
        if os.environ.get('CI', '').strip().lower() in {'1', 'true', 'yes', 'on'}:
            pytest.fail(msg, pytrace=False)
        pytest.skip(msg)
    return rclpy


def timeout(seconds):
    """Decorator: the per-test limit of :func:`per_test_timeout`."""
    def deco(fn):
        fn.timeout_s = seconds
        return fn
    return deco


def module_domain_id():
    """A DDS domain id in 101..200, different on every call in this process (one per started node
    set), and disjoint from the ids of the other pytest-xdist workers of the run (conftest.domain_slot)."""
    return 101 + domain_slot(next(_module_counter), 13)


def domain_slot(n, stride):
    """Slot 0..99 of this process's ``n``-th DDS domain id.  The pid (times ``stride``) sets the
    first slot, so that concurrent pytest runs on the machine start apart; under pytest-xdist
    every worker of a run takes its own residue class (worker w of k: the slots congruent to w mod k),
    from a start shared by the run, so that two workers never use the same id at once."""
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')
    if not worker.startswith('gw'):
        return (os.getpid() * stride + n) % 100
    w, k = int(worker[2:]), max(1, int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')))
    run = int(os.environ.get('PYTEST_XDIST_TESTRUNUID', '0')[:8] or '0', 16)
    return ((run * stride + n) % (100 // k)) * k + w % k


def ros_env_for(domain):
    from flexgust_ros.ros.child import ros_env

    return ros_env(domain)


@contextlib.contextmanager
def alarm_timeout(seconds, what='test'):
    """Fail (not hang) if the block takes longer than ``seconds`` (SIGALRM; main thread only)."""
    def fire(signum, frame):
        raise TimeoutError(f'{what} exceeded its {seconds:g} s timeout')

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _child(module, args, env, cwd, name):
    from flexgust_ros.ros.child import ChildNode

    return ChildNode(name, module, args, env, cwd, cwd=cwd)


def node_args(**params):
    """``--params-file config/flexgust_node.yaml -p k:=v ...``; ``a__b`` names the parameter ``a.b``."""
    from flexgust_ros.ros.child import ros_args

    return ros_args(NODE_YAML, {k.replace('__', '.'): v for k, v in params.items()})


def start_sim(env, cwd, name='sim', **params):
    return _child('flexgust_ros.ros.node', node_args(**params), env, cwd, name)


def start_gla(env, cwd, name='gla', **params):
    from flexgust_ros.ros.child import ros_args

    return _child('flexgust_ros.ros.gla_controller', ros_args(GLA_YAML, params), env, cwd, name)


class Ros:
    """An rclpy Context on ``domain`` with one node spun by a SingleThreadedExecutor in a thread."""

    def __init__(self, domain, name='flexgust_test'):
        self.rclpy = require_rclpy()
        from rclpy.executors import SingleThreadedExecutor

        self.ctx = self.rclpy.Context()
        self.rclpy.init(context=self.ctx, domain_id=domain)
        self.node = self.rclpy.create_node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutdown of the context ends the spin
            pass

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)
        self._thread.join(timeout=3.0)

    def record(self, topic, keep=None):
        """Subscribe to ``topic`` (an :class:`flexgust_ros.ros.interface.Endpoint`) and append
        (wall time, message) to the returned list.  Latched topics with their own QoS, the others
        reliably with a deep queue (a test needs every sample)."""
        from flexgust_ros.ros import interface as ifc

        out = []
        qos = topic.qos.profile() if topic.qos is ifc.LATCHED_QOS else ifc.STATE_QOS.profile(depth=1000)

        def cb(msg):
            with self.lock:
                out.append((time.monotonic(), msg))
                if keep is not None and len(out) > keep:
                    del out[:len(out) - keep]

        self.node.create_subscription(topic.type_class(), topic.name, cb, qos)
        return out

    def publisher(self, topic):
        """A publisher on ``topic`` (an Endpoint) with its QoS."""
        return self.node.create_publisher(topic.type_class(), topic.name, topic.qos.profile())

    def call(self, service, request=None, timeout=30.0, name=None):
        """Call ``service`` (an Endpoint of the simulator, or a service type with its full ``name``)
        from the test thread (the executor spins elsewhere); None on timeout."""
        if name is None:
            srv_type, name = service.type_class(), service.path()
            request = srv_type.Request() if request is None else request
        else:
            srv_type = service
        from flexgust_ros.ros.child import call_service

        return call_service(self.node, srv_type, name, request, timeout)

    def set_parameters(self, node_name, params, timeout=10.0):
        """SetParameters on another node; returns the list of SetParametersResult (or None)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in params.items()])
        res = self.call(SetParameters, req, timeout, name=f'/{node_name}/set_parameters')
        return None if res is None else list(res.results)


class SharedNode:
    """One started node set of a test module, handed to consecutive tests while it can serve them.

    ``start(key)`` is a context manager that starts the node set of ``key`` (a plant, say), yields
    what the tests get, and stops it on exit.  :meth:`get` returns the running set if it was started
    for the same key, else stops it and starts the one of ``key``: one set runs at a time, so that an
    idle node does not take CPU from the node under test (order parametrizations so that each key's
    tests are consecutive).  :meth:`release` ends the set after a test that failed, that is marked
    ``@pytest.mark.spends_node`` (it changes the node for good: stops it, retrims it, changes its
    timeouts), or whose processes have exited; the next test then gets a fresh set.  A failure
    therefore never leaves a half-changed node to the tests after it.
    """

    def __init__(self, start, alive):
        self._start, self._alive = start, alive
        self._key = self._value = self._stack = None

    def get(self, key):
        if self._stack is not None and (self._key != key or not self._alive(self._value)):
            self.close()
        if self._stack is None:
            stack = contextlib.ExitStack()
            value = stack.enter_context(self._start(key))
            self._key, self._value, self._stack = key, value, stack
        return self._value

    def release(self, request):
        """After the test of ``request``: keep the set only if the test passed, did not spend it and
        its processes still run."""
        rep = getattr(request.node, 'rep_call', None)
        failed = rep is None or not rep.passed
        if self._stack is not None and (failed or request.node.get_closest_marker('spends_node') is not None
                                        or not self._alive(self._value)):
            self.close()

    def close(self):
        stack, self._key, self._value, self._stack = self._stack, None, None, None
        if stack is not None:
            stack.close()


def pause_request(paused):
    """The request of the simulator's pause service (``SetBool``)."""
    from flexgust_ros.ros.interface import SRV_PAUSE

    return SRV_PAUSE.type_class().Request(data=paused)


def wait_until(pred, timeout, interval=0.02):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(interval)
    return bool(pred())


def diag_values(msg):
    from flexgust_ros.ros.conversions import diagnostic_values
    from flexgust_ros.ros.interface import DIAGNOSTIC_NAME

    return diagnostic_values(msg, DIAGNOSTIC_NAME)


@pytest.fixture(autouse=True)
def per_test_timeout(request):
    """Every test of a module that imports this fixture fails after ``@timeout(s)`` seconds
    (default: the module's ``TEST_TIMEOUT_S``, else 120 s)."""
    seconds = getattr(request.function, 'timeout_s', getattr(request.module, 'TEST_TIMEOUT_S', 120.0))
    seconds += getattr(request.module, 'SETUP_S', 0.0)  # a module whose tests start their own nodes
    with alarm_timeout(seconds, request.node.name):
        yield


def assert_recording_covers(rrd, t_first_s, t_last_s, frame_period_s=0.1):
    """The .rrd holds the wing shape, the loads, the gust velocities and the gust arrows from
    ``t_first_s`` to at least ``t_last_s`` (3-D entities to within one frame period)."""
    import numpy as np

    from flexgust_ros.recording.rerun_sink import ENTITY_PATHS, read_entity

    for key, column, slack in (('bending_moment', 'Scalars:scalars', 1e-9), ('shear', 'Scalars:scalars', 1e-9),
                               ('gust', 'Scalars:scalars', 1e-9), ('wing', 'LineStrips3D:strips', frame_period_s),
                               ('gust_arrows', 'Arrows3D:vectors', frame_period_s)):
        t, cols = read_entity(rrd, ENTITY_PATHS[key])
        assert t.size > 1 and column in cols, (key, t.size, list(cols))
        assert t[0] <= t_first_s + slack and t[-1] >= t_last_s - slack - 1e-9, (key, t[0], t[-1], t_first_s, t_last_s)
    t, cols = read_entity(rrd, ENTITY_PATHS['wing'])
    assert np.array(cols['LineStrips3D:strips'][-1][0]).shape == (31, 3)
