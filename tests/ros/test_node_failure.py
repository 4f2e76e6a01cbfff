"""flexgust_node with the nonlinear plant when a step fails, seen from another process.

One node (``plant: nonlinear``, realtime, started paused) flies into a 1-cos gust of 8 m/s, which
drives the tip strip past the 20 deg of attached flow at t = 2.65 s: the plant's step raises
OutOfRangeError.  The library's NonlinearPlant of the same settings, stepped in this process, says
which step fails and what every step before it publishes.  One test walks through the whole
failure (the stop, /diagnostics, the log, the recording, the services, reset, SIGINT), because
each node start-up costs 10-30 s.
"""
from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest

from flexgust_ros.ros import interface as ifc
from test_node_helpers import (STARTUP_S, Ros, diag_values, module_domain_id, pause_request,  # noqa: F401
                               per_test_timeout, require_rclpy, ros_env_for, start_sim, timeout, wait_until)

TEST_TIMEOUT_S = 120.0
SETUP_S = STARTUP_S
DT_S = 0.01
#: [m/s] amplitude of the 1-cos gust (the node's gust.sigma_mps)
AMPLITUDE_MPS = 8.0
#: diagnostics_rate_hz of the node: its ERROR must come at once, not at the next report
DIAG_RATE_HZ = 0.2


@pytest.fixture(scope='module')
def library(paper_operating_point):
    """The states the node must publish: the library's nonlinear plant up to the step that raises
    (on the session's operating point of load_aircraft(), tests/conftest.py, as the node's)."""
    from flexgust_ros.errors import OutOfRangeError
    from flexgust_ros.simulation import PlantKind, SimulationSettings, TurbulenceModel, TurbulenceSettings, build_simulator

    turbulence = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, sigma_mps=AMPLITUDE_MPS,
                                    amplitude_mps=AMPLITUDE_MPS, length_scale_m=762.0, seed=1)
    sim = build_simulator(paper_operating_point, SimulationSettings(plant=PlantKind.NONLINEAR, dt_s=DT_S,
                                                              turbulence=turbulence))
    snaps = []
    with pytest.raises(OutOfRangeError) as caught:
        for _ in range(2000):
            snaps.append(sim.step())
    snaps.append(caught.value.snapshot)  # the last good state: the start of the failed step
    return {'snaps': snaps, 'error': caught.value}


@timeout(150)
def test_a_failed_step_stops_the_node_with_an_error_and_a_closed_recording(tmp_path, library):
    """Given the nonlinear plant in a violent 1-cos gust, when a step raises OutOfRangeError:
    the states up to the last good one equal the library's and no step follows (/clock stays);
    /diagnostics reports ERROR with the cause and its time at once; the log has one ERROR line and
    no traceback; the .rrd ends at the last good state; pause refuses to resume, compute_rms
    answers; reset starts again from t = 0 and fails again at the same step; SIGINT exits 0."""
    require_rclpy()
    from diagnostic_msgs.msg import DiagnosticStatus

    from flexgust_ros.recording.rerun_sink import ENTITY_PATHS, read_entity
    from flexgust_ros.ros.conversions import loads_from_cloud, stamp_ns

    snaps = library['snaps']
    k_fail = len(snaps) - 1
    t_fail_ns = k_fail * int(DT_S * 1e9)
    assert 200 < k_fail < 400, k_fail  # 2.65 s on the paper's aircraft
    domain = module_domain_id()
    rrd = tmp_path / 'failure.rrd'
    sim = start_sim(ros_env_for(domain), tmp_path, plant='nonlinear', time_mode='realtime', dt_s=DT_S,
                    gust__model='one_minus_cosine', gust__sigma_mps=AMPLITUDE_MPS, start_paused=True,
                    diagnostics_rate_hz=DIAG_RATE_HZ, markers_rate_hz=5.0, rerun__mode='file', rerun__path=str(rrd))
    ros = Ros(domain)
    try:
        rec = {'clock': ros.record(ifc.CLOCK, keep=5000), 'odom': ros.record(ifc.ODOM, keep=5000),
               'loads': ros.record(ifc.LOADS, keep=5000), 'diag': ros.record(ifc.DIAGNOSTICS, keep=50)}
        assert sim.wait_for_log('ready in', STARTUP_S), sim.log()
        assert 'nonlinear plant' in sim.log()
        assert wait_until(lambda: ros.node.count_publishers(ifc.ODOM.name) > 0, 20)
        time.sleep(0.5)  # let every subscription match before the first step
        assert ros.call(ifc.SRV_PAUSE, pause_request(False)).success
        assert sim.wait_for_log('stepping stopped', 30), sim.log()[-3000:]
        t_logged = time.monotonic()
        # /diagnostics at once (the next periodic report would be 5 s later)
        assert wait_until(lambda: rec['diag'] and diag_values(rec['diag'][-1][1])['state'] == 'failed', 2.0), \
            [diag_values(m)['state'] for _, m in rec['diag']]
        status = rec['diag'][-1][1].status[0]
        values = diag_values(rec['diag'][-1][1])
        assert status.level == DiagnosticStatus.ERROR and status.message.startswith('stepping stopped: OutOfRangeError'), status
        assert 'angle of attack' in status.message and 'from t = 2.65 s' in status.message, status.message
        assert values['failure'] in status.message and float(values['failure_time_s']) == pytest.approx(2.65)
        assert values['plant'] == 'nonlinear'
        # no step after the last good state, and every published state is the library's
        time.sleep(1.0)
        clocks = [stamp_ns(m.clock) for _, m in rec['clock']]
        assert clocks[-1] == t_fail_ns and max(clocks) == t_fail_ns, (clocks[-3:], t_fail_ns)
        assert len(rec['odom']) == k_fail + 1 and len(rec['loads']) == k_fail + 1
        for k, ((_, loads), (_, odom)) in enumerate(zip(rec['loads'], rec['odom'])):
            assert stamp_ns(odom.header.stamp) == stamp_ns(loads.header.stamp) == k * int(DT_S * 1e9)
            np.testing.assert_allclose(loads_from_cloud(loads), snaps[k].loads.T, rtol=1e-10, atol=1e-8,
                                       err_msg=f'loads at step {k}')
        assert sim.wait_for_log('rerun recording flushed and closed', 5), sim.log()[-2000:]
        log = sim.log()
        errors = [line for line in log.splitlines() if '[ERROR]' in line]
        assert len(errors) == 1 and 'stepping stopped: OutOfRangeError in the step from t = 2.65 s' in errors[0], errors
        # the recording is closed and readable: it ends at the last good state
        for key in ('bending_moment', 'shear', 'gust'):
            t, cols = read_entity(rrd, ENTITY_PATHS[key])
            assert t.size == k_fail + 1 and t[0] == 0.0 and t[-1] == pytest.approx(k_fail * DT_S), (key, t[-3:])
        # the services still answer
        res = ros.call(ifc.SRV_PAUSE, pause_request(False))
        assert res is not None and not res.success and 'OutOfRangeError' in res.message, res
        res = ros.call(ifc.SRV_COMPUTE_RMS, timeout=60)
        assert res is not None and not res.success and json.loads(res.message)['steps'] == k_fail + 1, res
        assert len(rec['clock']) == len(clocks), 'a step after the failure'
        assert time.monotonic() - t_logged < 60
        # reset: from the trim at t = 0 again, into the same gust, the same failure at the same step
        n_odom = len(rec['odom'])
        res = ros.call(ifc.SRV_RESET, timeout=60)
        assert res is not None and res.success, res
        assert wait_until(lambda: len(rec['odom']) >= n_odom + k_fail + 1 and sim.log().count('stepping stopped') == 2,
                          30), (len(rec['odom']) - n_odom, sim.log()[-2000:])
        again = rec['odom'][n_odom:]
        assert [stamp_ns(m.header.stamp) for _, m in again] == [k * int(DT_S * 1e9) for k in range(k_fail + 1)]
        assert 'this run is not recorded' in sim.log()
        assert wait_until(lambda: diag_values(rec['diag'][-1][1])['state'] == 'failed', 5)
    finally:
        ros.close()
        rc = sim.stop(signal.SIGINT)
    assert rc == 0, sim.log()[-3000:]
    assert 'Traceback' not in sim.log()
