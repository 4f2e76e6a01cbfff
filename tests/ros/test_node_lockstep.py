"""Lockstep: flexgust_node and flexgust_gla_controller in two processes close the loop.

The tests share one simulator (non-uniform turbulence, seed 5; the linear plant, and the nonlinear
one for the determinism test, first) and one controller process on a DDS domain of their own
(test_node_helpers.SharedNode; a test that changes them for good is marked ``spends_node`` and the
next test gets new ones).  Runs are separated with pause + reset (t back to 0, same seed):
two open-loop runs (controller answering with trim) must be identical, a closed-loop run must lower
the midspan bending-moment RMS against an open-loop one; a stopped controller (SIGSTOP) shows the
timeouts; SIGTERM/SIGINT leave a valid recording.
"""
from __future__ import annotations

import contextlib
import math
import signal
import time

import numpy as np
import pytest

from flexgust_ros.ros import interface as ifc
from test_node_helpers import (STARTUP_S, Ros, SharedNode, assert_recording_covers, diag_values,  # noqa: F401
                               module_domain_id, pause_request, per_test_timeout, require_rclpy, ros_env_for,
                               start_gla, start_sim, timeout, wait_until)

TEST_TIMEOUT_S = 120.0
#: [s] added to every test's timeout: the start-up of its simulator and controller
SETUP_S = STARTUP_S + 60.0
SEED = 5
DT_S = 0.01
N_RUN = 3000  # steps per run (30 s of flight)
SKIP = 200  # steps of start-up transient left out of the RMS
LOCKSTEP_TIMEOUT_S = 2.0  # generous while the runs must be deterministic
COMMAND_TIMEOUT_S = 0.2
#: while the controller is stopped: a step per 0.15 s, trim after 5 held steps
LOCKSTEP_TIMEOUT_STOPPED_S = 0.15
COMMAND_TIMEOUT_STOPPED_S = 0.05


@pytest.fixture(scope='module')
def loops(tmp_path_factory):
    """This module's shared simulator and controller, one plant at a time (:class:`test_node_helpers.SharedNode`)."""
    with contextlib.closing(SharedNode(lambda plant: _started_loop(tmp_path_factory.mktemp('lockstep'), plant),
                                       alive=lambda s: s['sim'].returncode() is None
                                       and s['gla'].returncode() is None)) as pool:
        yield pool


@pytest.fixture
def loop(loops, request):
    """A simulator of the linear plant, or of ``request.param`` (indirect parametrization), and a
    controller, shared with the other tests that ask for the same plant."""
    require_rclpy()
    yield loops.get(getattr(request, 'param', 'linear'))
    loops.release(request)


@contextlib.contextmanager
def _started_loop(tmp_path, plant):
    domain = module_domain_id()  # a new domain id for every simulator and controller
    env = ros_env_for(domain)
    rrd = tmp_path / 'lockstep.rrd'
    # (the per-test timeout, SETUP_S included, bounds the start-up)
    sim = start_sim(env, tmp_path, plant=plant, time_mode='lockstep', dt_s=DT_S, gust__model='non_uniform', gust__seed=SEED,
                    lockstep_timeout_s=LOCKSTEP_TIMEOUT_S, command_timeout_s=COMMAND_TIMEOUT_S, start_paused=True,
                    rerun__mode='file', rerun__path=str(rrd), markers_rate_hz=0.0, diagnostics_rate_hz=4.0)
    gla = start_gla(env, tmp_path, enabled=False)
    ros = Ros(domain)
    try:
        rec = {
            'clock': ros.record(ifc.CLOCK, keep=20000),
            'odom': ros.record(ifc.ODOM, keep=20000),
            'loads': ros.record(ifc.LOADS, keep=20000),
            'surfaces': ros.record(ifc.SURFACE_STATE, keep=20000),
            'commands': ros.record(ifc.COMMAND, keep=20000),
            'diag': ros.record(ifc.DIAGNOSTICS, keep=50),
            'trim': ros.record(ifc.SURFACE_TRIM),
        }
        assert sim.wait_for_log('ready in', STARTUP_S), sim.log()
        assert f'{plant} plant' in sim.log()
        assert gla.wait_for_log('gain', 30), gla.log()
        assert wait_until(lambda: ros.node.count_publishers(ifc.ODOM.name) > 0, 20)
        yield {'sim': sim, 'gla': gla, 'ros': ros, 'rec': rec, 'rrd': rrd, 'plant': plant}
    finally:
        ros.close()
        gla.stop()
        sim.stop()


def _quiet(rec, timeout_s=10.0, settle_s=0.4):
    """Wait until no state message arrived for ``settle_s``."""
    def quiet():
        last = rec['odom'][-1][0] if rec['odom'] else 0.0
        return time.monotonic() - last > settle_s
    return wait_until(quiet, timeout_s)


def _run(loop, enabled):
    """Pause, reset to t = 0, set the controller, run N_RUN lockstep steps; returns the recorded run."""
    ros, rec = loop['ros'], loop['rec']
    assert ros.call(ifc.SRV_PAUSE, pause_request(True)).success
    assert _quiet(rec)
    res = ros.set_parameters(ifc.CONTROLLER_NODE_NAME, {'enabled': enabled})
    assert res is not None and res[0].successful
    for key, v in rec.items():
        if key != 'trim':  # latched: sent once
            with ros.lock:
                v.clear()
    res = ros.call(ifc.SRV_RESET, timeout=60)
    assert res is not None and res.success, res
    t0 = time.monotonic()
    assert ros.call(ifc.SRV_PAUSE, pause_request(False)).success
    assert wait_until(lambda: len(rec['odom']) >= N_RUN and len(rec['loads']) >= N_RUN, 90), len(rec['odom'])
    wall = time.monotonic() - t0
    assert ros.call(ifc.SRV_PAUSE, pause_request(True)).success
    assert _quiet(rec)
    from flexgust_ros.ros.conversions import loads_from_cloud, stamp_ns

    odom = [m for _, m in rec['odom'][:N_RUN]]
    loads = [m for _, m in rec['loads'][:N_RUN]]
    run = {
        'stamps': np.array([stamp_ns(m.header.stamp) for m in odom]),
        'loads_stamps': np.array([stamp_ns(m.header.stamp) for m in loads]),
        'loads': np.array([loads_from_cloud(m) for m in loads]),
        'twist': np.array([[m.twist.twist.linear.z, m.twist.twist.angular.y] for m in odom]),
        'flaps': np.array([list(m.position) for _, m in rec['surfaces'][:N_RUN]]),
        'command_stamps': [stamp_ns(m.header.stamp) for _, m in rec['commands']],
        'diag': diag_values(rec['diag'][-1][1]),
        'steps_per_s': N_RUN / wall,
    }
    return run


def _m2(run):
    from flexgust_ros.ros.conversions import LOAD_QUANTITIES

    # station of M2@16r in the loads cloud: node 16, right side (the fields node, side)
    return run['loads'][:, 30, LOAD_QUANTITIES.index('M2')]


@timeout(150)
@pytest.mark.parametrize('loop', ['nonlinear', 'linear'], indirect=True)  # (the linear pair then stays for the next tests)
def test_lockstep_closes_the_loop_deterministically(loop):
    """Given the same seed and the same (trim) commands, two lockstep runs after a reset are
    identical, with either plant; every step was answered with the stamp of the state it answers."""
    a = _run(loop, enabled=False)
    b = _run(loop, enabled=False)
    for run in (a, b):
        assert np.array_equal(run['stamps'], np.arange(N_RUN) * int(DT_S * 1e9))
        assert np.array_equal(run['loads_stamps'], run['stamps'])  # the k-th loads are step k's
        assert set(run['stamps'].tolist()) <= set(run['command_stamps'])  # each state answered
        assert int(run['diag']['lockstep_timeouts']) == 0, run['diag']
    assert np.array_equal(a['loads'], b['loads'])
    assert np.array_equal(a['twist'], b['twist'])
    # the controller paired every odom with the loads of its stamp: nothing dropped, nothing stale
    assert 'without a partner' not in loop['gla'].log(), loop['gla'].log()[-2000:]
    print(f"\nlockstep, {loop['plant']} plant: {a['steps_per_s']:.0f} and {b['steps_per_s']:.0f} steps/s "
          'with the controller in another process')


@timeout(100)
def test_gla_controller_reduces_the_midspan_bending_moment(loop):
    """Same seed, open loop vs closed loop: the controller lowers the RMS of M2@16r (about its mean,
    after the first 2 s), at a modest flap activity."""
    a = _run(loop, enabled=False)
    c = _run(loop, enabled=True)
    assert int(c['diag']['lockstep_timeouts']) == 0, c['diag']
    m_open, m_closed = _m2(a)[SKIP:], _m2(c)[SKIP:]
    rms_open, rms_closed = m_open.std(), m_closed.std()
    outer = c['flaps'][SKIP:, 0]  # flap_left_outer
    inner = c['flaps'][SKIP:, 2]  # flap_left_inner
    flap_rms = math.degrees((outer - outer.mean()).std())
    flap_rate_rms = math.degrees(np.diff(outer).std() / DT_S)
    reduction = 1.0 - rms_closed / rms_open
    trim = loop['rec']['trim'][-1][1].position
    print(f'\nGLA: M2@16r RMS {rms_open:.1f} -> {rms_closed:.1f} N m ({100 * reduction:.1f} % lower); outer flap RMS '
          f'{flap_rms:.2f} deg, rate RMS {flap_rate_rms:.2f} deg/s, '
          f'peak {math.degrees(np.abs(outer - trim[0]).max()):.2f}'
          f' deg from trim; inner flap RMS {math.degrees(inner.std()):.2f} deg')
    assert reduction > 0.15
    assert flap_rms < 5.0 and flap_rate_rms < 30.0
    # the symmetric law: both outer flaps move together, the inner ones opposite
    np.testing.assert_allclose(c['flaps'][:, 0], c['flaps'][:, 5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(c['flaps'][:, 2], c['flaps'][:, 3], rtol=0, atol=1e-12)


@timeout(90)
@pytest.mark.spends_node  # other timeouts, controller enabled
def test_a_silent_controller_gets_timeouts_then_trim(loop):
    """Given the controller stopped (SIGSTOP), the simulator steps once per lockstep timeout with the
    last command held, counts each timeout, and falls back to trim after command_timeout_s of sim
    time; a command with a stamp other than t_k is stored but does not release a step.  When the
    controller resumes, the loop closes again."""
    from sensor_msgs.msg import JointState

    ros, rec, gla = loop['ros'], loop['rec'], loop['gla']
    res = ros.set_parameters(ifc.SIM_NODE_NAME, {'lockstep_timeout_s': LOCKSTEP_TIMEOUT_STOPPED_S,
                                                 'command_timeout_s': COMMAND_TIMEOUT_STOPPED_S})
    assert res is not None and res[0].successful, res
    assert ros.set_parameters(ifc.CONTROLLER_NODE_NAME, {'enabled': True})[0].successful
    pub = ros.publisher(ifc.COMMAND)
    i = 1  # flap_left_mid: the controller does not move it
    trim = rec['trim'][-1][1].position[i]
    assert ros.call(ifc.SRV_PAUSE, pause_request(False)).success
    try:
        n_start = len(rec['odom'])
        assert wait_until(lambda: len(rec['odom']) > n_start + 200, 30)  # the loop runs again
        before = diag_values(rec['diag'][-1][1])
        gla.send_signal(signal.SIGSTOP)
        time.sleep(0.2)
        n0 = len(rec['clock'])
        s0 = len(rec['surfaces'])
        t0 = time.monotonic()
        pub.publish(JointState(name=['flap_left_mid'], position=[trim + 0.05]))  # stamp 0: not the awaited one
        # 5 s, not 3: one fresh-clone run saw a transient stall of about 2 s (7 steps in 3 s; isolated
        # runs give 19 of 20), which a 5 s window absorbs without loosening the bounds
        time.sleep(5.0)
        stepped = len(rec['clock']) - n0
        wall = time.monotonic() - t0
        # one step per timeout instead of hundreds per second; the lower bound only says that the
        # timeouts do step (a loaded host fires the wall timer late: 0.4 of the expected steps failed once)
        expected = wall / LOCKSTEP_TIMEOUT_STOPPED_S
        assert 0.25 * expected <= stepped <= 1.5 * expected + 3, (stepped, expected, diag_values(rec['diag'][-1][1]))
        assert wait_until(lambda: int(diag_values(rec['diag'][-1][1])['lockstep_timeouts'])
                          >= int(before['lockstep_timeouts']) + 0.25 * expected, 5)
        d = diag_values(rec['diag'][-1][1])
        assert int(d['lockstep_stamp_mismatch']) > int(before['lockstep_stamp_mismatch'])
        assert int(d['commands.stale_fallback']) > int(before['commands.stale_fallback'])
        # held (it reached the commanded value), then back at trim once stale
        seen = [m.position[i] for _, m in rec['surfaces'][s0:]]
        k_hold = [k for k, v in enumerate(seen) if math.isclose(v, trim + 0.05, abs_tol=1e-12)]
        assert k_hold, seen[:10]
        assert math.isclose(seen[-1], trim, abs_tol=1e-12), seen[-5:]
        assert k_hold[-1] < len(seen) - 1  # held for a while, then released to trim
    finally:
        gla.send_signal(signal.SIGCONT)
    # resumed: the steps come fast again and the timeouts stop growing
    n1 = len(rec['clock'])
    assert wait_until(lambda: len(rec['clock']) > n1 + 300, 20), (
        len(rec['clock']) - n1, diag_values(rec['diag'][-1][1]), gla.log()[-2000:],
        [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in rec['commands'][-5:]],
        [(m.clock.sec, m.clock.nanosec) for _, m in rec['clock'][-5:]])
    time.sleep(0.6)
    t_a = int(diag_values(rec['diag'][-1][1])['lockstep_timeouts'])
    n2 = len(rec['clock'])
    time.sleep(1.0)
    # answered steps, not timeouts: five times what timeouts alone would step in that second (an
    # absolute 100 steps/s failed at load 7-9 with 68, the same loop that gives hundreds when idle)
    assert len(rec['clock']) - n2 > 5 * 1.0 / LOCKSTEP_TIMEOUT_STOPPED_S
    assert int(diag_values(rec['diag'][-1][1])['lockstep_timeouts']) - t_a <= 2


@timeout(60)
@pytest.mark.spends_node  # stopped
def test_sigterm_and_sigint_exit_zero_and_the_recording_is_valid(loop):
    from flexgust_ros.recording.rerun_sink import read_entity

    _run(loop, enabled=True)  # 3000 closed-loop steps to record (paused at the end)
    assert loop['sim'].stop(signal.SIGTERM) == 0, loop['sim'].log()
    assert loop['gla'].stop(signal.SIGINT) == 0, loop['gla'].log()
    assert 'stamp pairing of odom and wing/loads: paired' in loop['gla'].log(), loop['gla'].log()[-2000:]
    last = loop['rec']['clock'][-1][1].clock
    assert_recording_covers(loop['rrd'], 0.0, last.sec + 1e-9 * last.nanosec)
    t, cols = read_entity(loop['rrd'], '/loads/bending_moment')
    assert t.size > 1000 and cols
    assert 'Traceback' not in loop['sim'].log() + loop['gla'].log()
