"""flexgust_node streaming in realtime mode, seen from another process.

The tests share one node process (uniform gust, seed 11, started paused so the first step is seen;
the linear plant) on a DDS domain of its own (test_node_helpers.SharedNode): a test that changes it
for good is marked ``spends_node`` and the next test gets a new one.  Before the first test sees a
node, its first N_COMPARE steps have run without commands.  The same simulation is built once in
the test process with the library, for the comparisons.  The comparison with the library runs for
the nonlinear plant too (its own node, first); the bag test has a node of its own (last).
"""
from __future__ import annotations

import collections
import contextlib
import dataclasses
import json
import math
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from flexgust_ros.ros import interface as ifc
from test_node_helpers import (ROOT, STARTUP_S, Ros, assert_recording_covers, diag_values,  # noqa: F401
                               SharedNode, module_domain_id, pause_request, per_test_timeout, require_rclpy,
                               ros_env_for, start_sim, timeout, wait_until)

TEST_TIMEOUT_S = 90.0
#: [s] added to every test's timeout: its node's start-up (trim, linearization, turbulence design)
SETUP_S = STARTUP_S
SEED = 11
DT_S = 0.01
COMMAND_TIMEOUT_S = 0.3
N_COMPARE = 300  # steps compared with the library
#: the node's sensors: exact values (compared with the library), IMUs every step 2 steps late, the strain
#: gauges every second step
SENSORS_YAML = '''sensors:
  noise: false
  imu: {latency_steps: 2}
  strain: {sample_rate_hz: 50.0, stations: [M2@16r, M1@16r]}
'''
IMU_LATENCY = 2
PREVIEW_S = 0.5  # gust.preview_time_s of the stream's node: 50 steps


@pytest.fixture(scope='module')
def libraries(paper_operating_point):
    """The library's own simulation of the node's settings, per plant (built once, on the session's
    trim of the default aircraft)."""
    from flexgust_ros.simulation import (PlantKind, SimulationSettings, TurbulenceModel, TurbulenceSettings,
                                         build_simulator)

    op = paper_operating_point
    turbulence = TurbulenceSettings(model=TurbulenceModel.UNIFORM, seed=SEED)
    built = {}

    def of(plant):
        if plant not in built:
            built[plant] = build_simulator(op, SimulationSettings(plant=PlantKind(plant), dt_s=DT_S,
                                                                  turbulence=turbulence))
        return built[plant]
    return of


@pytest.fixture(scope='module')
def streams(tmp_path_factory, libraries):
    """This module's shared node, one (plant, bag) at a time (:class:`test_node_helpers.SharedNode`)."""
    with contextlib.closing(SharedNode(lambda key: _started_stream(tmp_path_factory.mktemp('stream'),
                                                                   libraries, key),
                                       alive=lambda s: s['proc'].returncode() is None)) as pool:
        yield pool


@pytest.fixture
def sensors_on():
    """Requested by a test whose ``stream`` node has the sensors of :data:`SENSORS_YAML` (the other
    tests' nodes have none, so that their timing bounds see the node they were written for)."""
    return True


@pytest.fixture
def stream(streams, request):
    """A node of the linear plant, or of ``request.param`` (indirect parametrization): a plant name, or
    a dict with ``plant`` and ``bag`` (record a bag of every topic in ``stream['bag']``: a test of the
    bag only, as it costs the node CPU); with sensors when the test requests ``sensors_on``; shared
    with the other tests that ask for the same."""
    require_rclpy()
    param = getattr(request, 'param', 'linear')
    param = param if isinstance(param, dict) else {'plant': param}
    yield streams.get((param.get('plant', 'linear'), bool(param.get('bag')), 'sensors_on' in request.fixturenames))
    streams.release(request)


@contextlib.contextmanager
def _started_stream(tmp_path, libraries, key):
    plant, with_bag, with_sensors = key
    domain = module_domain_id()  # a new domain id for every node
    rrd = tmp_path / 'stream.rrd'
    bag = tmp_path / 'bag'
    sensors = ''
    if with_sensors:
        sensors = tmp_path / 'sensors.yaml'
        sensors.write_text(SENSORS_YAML)
    env = ros_env_for(domain)
    proc = start_sim(env, tmp_path, plant=plant, time_mode='realtime', dt_s=DT_S, gust__model='uniform',
                     gust__seed=SEED, gust__preview_time_s=PREVIEW_S, start_paused=True, command_timeout_s=COMMAND_TIMEOUT_S,
                     markers_rate_hz=5.0, diagnostics_rate_hz=4.0, rerun__mode='file', rerun__path=str(rrd),
                     sensors__file=str(sensors), **({'bag__path': str(bag)} if with_bag else {}))
    ros = Ros(domain)
    try:
        rec = {
            'clock': ros.record(ifc.CLOCK),
            'odom': ros.record(ifc.ODOM),
            'loads': ros.record(ifc.LOADS),
            'gust': ros.record(ifc.GUST),
            'preview': ros.record(ifc.GUST_PREVIEW),
            'surfaces': ros.record(ifc.SURFACE_STATE),
            'markers': ros.record(ifc.MARKERS, keep=20),
            'diag': ros.record(ifc.DIAGNOSTICS, keep=50),
            'trim': ros.record(ifc.SURFACE_TRIM),
        }
        if sensors:
            rec.update(imu_center=ros.record(ifc.imu_topic('imu/center_pod')),
                       imu_tip=ros.record(ifc.imu_topic('imu/right_tip')), strain=ros.record(ifc.STRAIN))
        assert proc.wait_for_log('ready in', STARTUP_S), proc.log()
        assert wait_until(lambda: ros.node.count_publishers(ifc.ODOM.name) > 0 and rec['trim'], 20)
        time.sleep(0.5)  # let every subscription match before the first step
        res = ros.call(ifc.SRV_PAUSE, pause_request(False))
        assert res is not None and res.success, res
        # the first N_COMPARE steps run before any test commands the node (they are compared with the library)
        assert wait_until(lambda: rec['diag'] and all(len(rec[k]) >= N_COMPARE for k in ('clock', 'odom', 'loads', 'gust')),
                          30), (len(rec['clock']), proc.log()[-2000:])
        yield {'proc': proc, 'ros': ros, 'rec': rec, 'ref': libraries(plant), 'rrd': rrd, 'env': env, 'plant': plant,
               'bag': bag}
    finally:
        ros.close()
        proc.stop()


def _by_stamp(records, stamp_of):
    """{stamp [ns]: the first message with it} of (arrival, message) records."""
    out = {}
    for _, m in records:
        out.setdefault(stamp_of(m), m)
    return out


@timeout(60)
@pytest.mark.parametrize('stream', ['nonlinear', 'linear'], indirect=True)  # (the linear node then stays for the next test)
def test_every_step_is_stamped_alike_on_every_topic_and_equals_the_library(stream, sensors_on):
    """Given the node and the library with the same settings (either plant), when N steps run
    without commands, seen from this independent client: the odom, wing/loads and gust/velocity of
    each step carry the same stamp, which is that step's /clock; paired by that stamp, the loads,
    gusts, rigid-body state and the deformed positions equal the library's step by step."""
    from flexgust_ros.ros.conversions import cloud_array, loads_from_cloud, stamp_ns
    from flexgust_ros.simulation import GUST_QUANTITY

    rec, ros = stream['rec'], stream['ros']
    assert f"{stream['plant']} plant" in stream['proc'].log()
    assert wait_until(lambda: all(len(rec[k]) >= N_COMPARE for k in ('odom', 'loads', 'gust', 'clock')), 30)
    with ros.lock:
        got = {k: list(rec[k]) for k in ('odom', 'loads', 'gust', 'clock')}
    dt_ns = int(round(DT_S * 1e9))
    expected = [k * dt_ns for k in range(N_COMPARE)]
    # every step once, in order, on each topic (reliable, deep queue: nothing lost): the k-th message
    # of each topic is step k, and the three carry the same stamp, that step's /clock
    stamps = {k: [stamp_ns(m.header.stamp) for _, m in got[k][:N_COMPARE]] for k in ('odom', 'loads', 'gust')}
    for topic, s in stamps.items():
        assert s == expected, (topic, s[:5])
    clocks = {stamp_ns(m.clock) for _, m in got['clock']}
    assert set(expected) <= clocks
    # how often a step's odom arrived before its loads (why a controller must pair by stamp)
    arrival = {k: {stamp_ns(m.header.stamp): t for t, m in got[k]} for k in ('odom', 'loads')}
    early = sum(arrival['odom'][t] < arrival['loads'][t] for t in expected)
    print(f"\n{stream['plant']} plant: odom before its loads in {early} of {N_COMPARE} steps")
    odom = _by_stamp(got['odom'], lambda m: stamp_ns(m.header.stamp))
    loads = _by_stamp(got['loads'], lambda m: stamp_ns(m.header.stamp))
    gusts = _by_stamp(got['gust'], lambda m: stamp_ns(m.header.stamp))
    ref = stream['ref']
    ref.reset()
    lay = ref.description.outputs
    imu_ref, strain_ref = [], []
    strain_index = [lay.load_names.index(n) for n in ('M2@16r', 'M1@16r')]
    nodes = np.array([int(n.split('@')[1][:-1]) - 1 for n in lay.load_names[:lay.n_sides]])
    for k, t in enumerate(expected):
        snap = ref.step()
        assert loads[t].header.frame_id == gusts[t].header.frame_id == 'odom'
        np.testing.assert_allclose(loads_from_cloud(loads[t]), snap.loads.T, rtol=1e-10, atol=1e-8,
                                   err_msg=f'loads at step {k}')
        pts = cloud_array(loads[t])
        wing = snap.shape_m + snap.position_m
        np.testing.assert_allclose(np.stack([pts['x'], pts['y'], pts['z']], -1), wing[nodes], rtol=1e-6, atol=1e-5,
                                   err_msg=f'load stations at step {k}')
        g = cloud_array(gusts[t])
        np.testing.assert_allclose(g[GUST_QUANTITY], snap.gust_mps, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.stack([g['x'], g['y'], g['z']], -1), 0.5 * (wing[:-1] + wing[1:]), rtol=1e-6,
                                   atol=1e-5, err_msg=f'strip centres at step {k}')
        tw = odom[t].twist.twist
        np.testing.assert_allclose([tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z],
                                   snap.rigid[:6], rtol=1e-10, atol=1e-10)
        p = odom[t].pose.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], snap.position_m, rtol=1e-10, atol=1e-9)
        imu_ref.append(snap.imu)
        strain_ref.append(snap.load_values(strain_index))
    _check_sensors(stream, np.array(imu_ref), np.array(strain_ref), dt_ns)


def _check_sensors(stream, imu_ref, strain_ref, dt_ns):
    """imu/<station> and wing/strain (noise off): frame, stamp t_k, the library's exact values of step
    k - latency (IMU) and of every second step (strain), the labelled layout."""
    from flexgust_ros.ros.conversions import stamp_ns, strain_labels

    rec, ros = stream['rec'], stream['ros']
    n = imu_ref.shape[0]
    assert wait_until(lambda: len(rec['imu_tip']) >= n - IMU_LATENCY and len(rec['strain']) >= n // 2, 10)
    with ros.lock:
        got = {k: list(rec[k]) for k in ('imu_center', 'imu_tip', 'strain')}
    stations = stream['ref'].description.imu_stations.names
    for key, station in (('imu_center', 'center_pod'), ('imu_tip', 'right_tip')):
        i = stations.index(station)
        msgs = [m for _, m in got[key]][:n - IMU_LATENCY]
        # the first sample is published IMU_LATENCY steps after it was taken, then one a step
        assert [stamp_ns(m.header.stamp) for m in msgs] == [(k + IMU_LATENCY) * dt_ns for k in range(len(msgs))]
        assert {m.header.frame_id for m in msgs} == {f'{station}_imu'}
        assert list(msgs[0].linear_acceleration_covariance) == [0.0] * 9  # noise off: no noise variance
        for k, m in enumerate(msgs):
            a, w, q = m.linear_acceleration, m.angular_velocity, m.orientation
            np.testing.assert_allclose([a.x, a.y, a.z, w.x, w.y, w.z, q.x, q.y, q.z, q.w], imu_ref[k, i, :10],
                                       rtol=1e-9, atol=1e-9, err_msg=f'{station} at step {k + IMU_LATENCY}')
    strain = [m for _, m in got['strain']][:n // 2]
    assert strain_labels(strain[0]) == ('M2@16r', 'M1@16r')
    for j, m in enumerate(strain):
        np.testing.assert_allclose(m.data, strain_ref[2 * j], rtol=1e-10, atol=1e-8)


@timeout(30)
def test_every_topic_has_the_documented_type_and_layout(stream, sensors_on):
    from sensor_msgs.msg import PointField
    from visualization_msgs.msg import Marker

    from flexgust_ros.ros.conversions import GUST_FIELDS, LOAD_FIELDS, cloud_array, station_rows

    ros, rec, ref = stream['ros'], stream['rec'], stream['ref']
    assert wait_until(lambda: rec['markers'] and rec['diag'], 10)
    # the graph as the node made it: every topic and service of the interface module with its type
    # and QoS (docs/ros-interface.md documents the same table, tests/test_ros_interface_docs.py)
    types = dict(ros.node.get_topic_names_and_types())
    imu = [ifc.imu_topic(f'imu/{n}') for n in ref.description.imu_stations.names]  # the node has a sensors file
    for topic in [t for t in ifc.TOPICS if t is not ifc.IMU] + imu:
        assert topic.type_name in types.get(topic.path(), []), (topic.path(), types.get(topic.path()))
        if topic.direction == 'published':
            (info,) = ros.node.get_publishers_info_by_topic(topic.path())
        else:
            (info,) = [i for i in ros.node.get_subscriptions_info_by_topic(topic.path()) if i.node_name == ifc.SIM_NODE_NAME]
        assert info.node_name == ifc.SIM_NODE_NAME, info
        assert info.qos_profile.reliability.name.lower() == topic.qos.reliability, (topic.name, info.qos_profile)
        assert info.qos_profile.durability.name.lower() == topic.qos.durability, (topic.name, info.qos_profile)
    services = dict(ros.node.get_service_names_and_types())
    for srv in ifc.SERVICES:
        assert srv.type_name in services.get(srv.path(), []), (srv.path(), services.get(srv.path()))
        # the node's own (~/reset is /flexgust_sim/reset), not a generic name at the root
        assert srv.path() == f'/{ifc.SIM_NODE_NAME}/{srv.name[2:]}' and f'/{srv.name[2:]}' not in services, services
    lay = ref.description.outputs
    n_sides = lay.n_sides
    loads = rec['loads'][-1][1]
    assert [f.name for f in loads.fields] == [n for n, _ in LOAD_FIELDS] == ['x', 'y', 'z', 'beam_station_m', 'M1',
                                                                             'M2', 'M3', 'F3', 'node', 'side']
    assert {f.name: f.datatype for f in loads.fields}['M2'] == PointField.FLOAT64
    assert (loads.height, loads.width, loads.point_step, len(loads.data)) == (1, n_sides, 56, 56 * n_sides)
    assert loads.header.frame_id == 'odom'
    pts = cloud_array(loads)
    mid = lay.load_names.index('M2@16r') - n_sides
    assert station_rows(pts, 16, 1).tolist() == [mid] == [30]  # node 16, right side
    np.testing.assert_allclose(pts['beam_station_m'], lay.load_station_m, rtol=1e-6)
    gust = rec['gust'][-1][1]
    assert [f.name for f in gust.fields] == [n for n, _ in GUST_FIELDS] and gust.width == 30
    assert '/wing/stations' not in types  # the station layout is in the loads cloud
    odom = rec['odom'][-1][1]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    q = odom.pose.pose.orientation
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, rel_tol=1e-12)
    surf = rec['surfaces'][-1][1]
    assert list(surf.name) == list(ref.description.surface_names) and len(surf.position) == 6
    trim = rec['trim'][-1][1]
    np.testing.assert_allclose(trim.position, ref.description.trim.controls_rad, rtol=1e-10)
    markers = rec['markers'][-1][1].markers
    kinds = [(m.ns, m.type) for m in markers]
    assert kinds[0] == ('wing', Marker.LINE_STRIP) and len(markers[0].points) == 31
    assert kinds[1] == ('pods', Marker.SPHERE_LIST) and len(markers[1].points) == 3
    assert kinds[2:] == [('gust', Marker.ARROW)] * 30
    assert all(m.header.frame_id == 'odom' for m in markers)
    values = diag_values(rec['diag'][-1][1])
    for key in ('real_time_factor', 'step_time_mean_ms', 'commands.not_finite', 'commands.unknown_name',
                'commands.wrong_length', 'commands.clamped', 'commands.stale_fallback', 'stable', 'time_mode'):
        assert key in values, key
    assert values['time_mode'] == 'realtime' and values['stable'] == 'True'


@timeout(40)
def test_gust_preview_at_t_equals_gust_velocity_at_t_plus_the_preview_time_bit_for_bit(stream):
    """Given the node with gust.preview_time_s = 0.5 s (50 steps), seen from another process: the
    w_gust of gust/preview stamped t equals the w_gust of gust/velocity stamped t + 0.5 s exactly
    (and the library's preview), for every step received; the layout is that of gust/velocity."""
    from flexgust_ros.ros.conversions import GUST_FIELDS, cloud_array, stamp_ns
    from flexgust_ros.simulation import GUST_QUANTITY

    rec, ros = stream['rec'], stream['ros']
    p = round(PREVIEW_S / DT_S)
    n = 200
    assert wait_until(lambda: len(rec['gust']) >= n + p and len(rec['preview']) >= n, 30)
    with ros.lock:
        gust = _by_stamp(list(rec['gust']), lambda m: stamp_ns(m.header.stamp))
        preview = _by_stamp(list(rec['preview']), lambda m: stamp_ns(m.header.stamp))
    dt_ns, t_ns = int(round(DT_S * 1e9)), int(round(PREVIEW_S * 1e9))
    assert sorted(preview)[:n] == [k * dt_ns for k in range(n)]  # every step from the first, once
    first = preview[0]
    assert [f.name for f in first.fields] == [name for name, _ in GUST_FIELDS] and first.width == 30
    assert first.header.frame_id == 'odom'
    ref = stream['ref']
    ref.set_turbulence(dataclasses.replace(ref.turbulence_settings, preview_time_s=PREVIEW_S))
    try:
        for k in range(n):
            t = k * dt_ns
            w = cloud_array(preview[t])[GUST_QUANTITY]
            assert np.array_equal(w, cloud_array(gust[t + t_ns])[GUST_QUANTITY]), f'step {k}'
            assert np.array_equal(w, ref.step().gust_preview_mps), f'step {k}'
    finally:
        ref.set_turbulence(dataclasses.replace(ref.turbulence_settings, preview_time_s=0.0))
    assert np.ptp([cloud_array(preview[k * dt_ns])[GUST_QUANTITY][0] for k in range(n)]) > 0  # a gust that varies


@timeout(20)
def test_clock_advances_by_dt_per_step_and_stamps_follow_it(stream):
    rec = stream['rec']
    clocks = [m.clock.sec * 10 ** 9 + m.clock.nanosec for _, m in rec['clock']]
    # the first /clock (t = 0, latched at start-up) may repeat; afterwards one per step
    steps = np.diff(np.unique(clocks))
    assert steps.size > 100 and np.all(steps == int(DT_S * 1e9)), np.unique(steps)
    odom = {m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for _, m in rec['odom']}
    assert {t for t in odom if t <= max(clocks)} <= set(clocks)  # (newer odom arrived since clocks was read)


@timeout(120)
def test_compute_rms_matches_the_library_and_does_not_stall_the_stream(stream):
    """Given the stream, when compute_rms runs (seconds of frequency-domain work in the node), the
    100 Hz stream keeps its rate and the predicted RMS equal the library's for the same settings."""
    from flexgust_ros.ros.rms import rms_output_names

    ros, rec, ref = stream['ros'], stream['rec'], stream['ref']
    t0 = time.monotonic()
    res = ros.call(ifc.SRV_COMPUTE_RMS, timeout=100)
    t1 = time.monotonic()
    assert res is not None and res.success, res
    wall = t1 - t0
    doc = json.loads(res.message)
    # the library's analysis of the same trim and gust
    names = rms_output_names(ref)
    assert names == ('M2@16r', 'F3@16r', 'vz@31')
    stats = ref.predicted_statistics(names)
    assert set(doc['outputs']) == set(names)
    assert doc['stability']['stable'] is True
    for name in names:
        entry = doc['outputs'][name]
        assert entry['predicted_rms'] == pytest.approx(stats[name], rel=1e-9), name
        assert entry['time_domain_rms'] > 0
        assert entry['ratio'] == pytest.approx(entry['time_domain_rms'] / entry['predicted_rms'])
    assert doc['gust'] == {'model': 'uniform', 'sigma_mps': 0.3048, 'length_scale_m': 762.0, 'seed': SEED,
                           'preview_time_s': PREVIEW_S, 'preview_noise_mps': 0.0}
    # the stream did not stop while the node computed (realtime 100 Hz): a blocked executor would
    # show one gap as long as the call; a loaded host shows hiccups of a fraction of a second (0.66 s
    # once in CI), so the bound is half the call, at least a quarter second; and sim time kept pace
    window = [(t, m) for t, m in rec['odom'] if t0 <= t <= t1]
    arrivals = [t0] + [t for t, _ in window] + [t1]
    assert max(np.diff(arrivals)) < max(0.25, 0.5 * wall), \
        f'longest gap {max(np.diff(arrivals)):.3f} s in a {wall:.2f} s call'
    if len(window) >= 2:
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in window]
        assert stamps[-1] - stamps[0] >= 0.6 * (window[-1][0] - window[0][0]) - 3 * DT_S
    # a second call is served from the cached prediction
    res2 = ros.call(ifc.SRV_COMPUTE_RMS, timeout=30)
    assert json.loads(res2.message)['outputs']['M2@16r']['predicted_rms'] == doc['outputs']['M2@16r']['predicted_rms']


def _latest_diag(rec):
    return diag_values(rec['diag'][-1][1])


def _wait_diag(rec, pred, timeout_s):
    return wait_until(lambda: rec['diag'] and pred(_latest_diag(rec)), timeout_s)


@timeout(60)
def test_bad_commands_are_counted_and_the_node_keeps_stepping(stream):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    ros, rec, ref = stream['ros'], stream['rec'], stream['ref']
    pub, arr, thrust = ros.publisher(ifc.COMMAND), ros.publisher(ifc.COMMANDS), ros.publisher(ifc.THRUST)
    assert wait_until(lambda: pub.get_subscription_count() > 0 and arr.get_subscription_count() > 0
                      and thrust.get_subscription_count() > 0, 10)
    before = _latest_diag(rec)

    def js(names, pos):
        m = JointState()
        m.name = list(names)
        m.position = [float(p) for p in pos]
        return m

    bad = [
        js(['flap_left_outer'], [math.nan]), js(['flap_left_outer'], [math.inf]),  # not finite
        js(['aileron'], [0.0]),  # unknown name
        js(['flap_left_outer', 'flap_right_outer'], [0.0]),  # wrong length
    ]
    t_bad = time.monotonic()
    for m in bad:
        pub.publish(m)
    arr.publish(Float64MultiArray(data=[0.0] * 5))  # wrong length (6 surfaces)
    arr.publish(Float64MultiArray(data=[math.nan] * 6))  # not finite
    thrust.publish(Float64MultiArray(data=[1.0, 2.0, 3.0]))  # wrong length (5 motors or 1)
    thrust.publish(Float64MultiArray(data=[-5.0]))  # beyond limits: clamped to 0
    pub.publish(js(['flap_right_mid'], [2.0]))  # beyond the 30 deg limit: clamped

    def grew(d, key, n):
        return int(d[key]) - int(before[key]) >= n

    def counted(d):
        return (grew(d, 'commands.not_finite', 3) and grew(d, 'commands.unknown_name', 1)
                and grew(d, 'commands.wrong_length', 2) and grew(d, 'commands.clamped', 1)
                and grew(d, 'commands.thrust_wrong_length', 1) and grew(d, 'commands.thrust_clamped', 1))
    assert _wait_diag(rec, counted, 10), str({k: (before[k], v) for k, v in _latest_diag(rec).items()
                                              if k.startswith('commands.')})
    # each reason was warned about (the warnings are throttled per topic and reason, so the first one
    # does not hide the others) and named in the /diagnostics messages
    warned = [f'{ifc.COMMAND.name}: command rejected ({r})' for r in ('not_finite', 'unknown_name', 'wrong_length')]
    warned += [f'{ifc.COMMANDS.name}: command rejected ({r})' for r in ('wrong_length', 'not_finite')]
    warned += [f'{ifc.THRUST.name}: command rejected (wrong_length)', f'{ifc.THRUST.name}: thrust clamped',
               f'{ifc.COMMAND.name}: deflection beyond']
    log = stream['proc'].log
    assert wait_until(lambda: all(w in log() for w in warned), 5), [w for w in warned if w not in log()]
    messages = [m.status[0].message for t, m in list(rec['diag']) if t >= t_bad]
    named = collections.Counter()
    for text in messages:  # '<n> commands rejected or lockstep timeouts since the last report: not_finite 3, ...'
        for reason, n in re.findall(r'(\w+) (\d+)', text.partition(': ')[2]):
            named[reason] += int(n)
    assert (named['not_finite'], named['unknown_name'], named['wrong_length'], named['thrust_wrong_length']) == \
        (3, 1, 2, 1), messages
    # the clamped command drove the surface to its position limit (rate limited on the way), before
    # the stale-command fallback took it back to trim
    i = list(ref.description.surface_names).index('flap_right_mid')
    assert wait_until(lambda: any(math.isclose(m.position[i], ref.description.deflection_limit_rad, rel_tol=1e-12)
                                  for _, m in rec['surfaces'][-200:]), 5)
    # then a 1 kHz flood of valid commands for 2 s, while counting steps.  The command queue keeps the
    # latest 10 messages: what the node cannot take in time is dropped, the stepping goes on.
    before = _latest_diag(rec)
    c0 = len(rec['clock'])
    t0 = time.monotonic()
    n_flood = 0
    trim = ref.description.trim.controls_rad
    while time.monotonic() - t0 < 2.0:
        pub.publish(js(['flap_left_outer', 'flap_right_outer'], [trim[0] + 0.01 * math.sin(n_flood), trim[5]]))
        n_flood += 1
        target = t0 + n_flood * 1e-3
        while time.monotonic() < target:
            pass
    flood_rate = n_flood / (time.monotonic() - t0)
    stepped = len(rec['clock']) - c0
    # the test's own publisher aims at 1 kHz; on a loaded host it reaches less (860/s once in CI).
    # Five commands per step still overflow the 10-deep queue, which is what is under test.
    assert flood_rate >= 5 / DT_S, f'the test published only {flood_rate:.0f} commands/s'
    # the claim is that the flood does not stall the stepping (a blocked executor would give ~0):
    # the test's own busy 1 kHz publisher takes a core, so a loaded host gave 117 of 200 real-time steps once
    assert stepped >= 0.4 * 2.0 / DT_S, f'{stepped} steps during the flood'
    assert _wait_diag(rec, lambda d: grew(d, 'commands.accepted', int(0.25 * n_flood)), 10), \
        (n_flood, before['commands.accepted'], _latest_diag(rec)['commands.accepted'])
    assert stream['proc'].popen.poll() is None


@timeout(40)
def test_stale_commands_fall_back_to_trim(stream):
    from sensor_msgs.msg import JointState

    ros, rec, ref = stream['ros'], stream['rec'], stream['ref']
    pub = ros.publisher(ifc.COMMAND)
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10)
    i = list(ref.description.surface_names).index('flap_left_mid')
    trim = ref.description.trim.controls_rad[i]
    before = int(_latest_diag(rec)['commands.stale_fallback'])
    target = trim + 0.05
    m = JointState(name=['flap_left_mid'], position=[target])
    from flexgust_ros.ros.conversions import stamp_ns

    n0 = len(rec['surfaces'])
    pub.publish(m)
    assert wait_until(lambda: math.isclose(rec['surfaces'][-1][1].position[i], target, abs_tol=1e-12), 5)
    # nothing refreshes it: after command_timeout_s of sim time it returns to trim (measured in the
    # stamps, sim time: a loaded host delivers the messages late, which a wall-clock bound misreads)
    assert wait_until(lambda: math.isclose(rec['surfaces'][-1][1].position[i], trim, abs_tol=1e-12), 10)
    seen = [(stamp_ns(msg.header.stamp), msg.position[i]) for _, msg in list(rec['surfaces'])[n0:]]
    t_reached = next(t for t, p in seen if math.isclose(p, target, abs_tol=1e-12))
    t_back = next(t for t, p in seen if t > t_reached and math.isclose(p, trim, abs_tol=1e-12))
    assert (t_back - t_reached) * 1e-9 >= 0.8 * COMMAND_TIMEOUT_S, (t_reached, t_back)
    assert _wait_diag(rec, lambda d: int(d['commands.stale_fallback']) > before, 5)


@timeout(60)
def test_the_documented_trim_relative_command_moves_the_outer_flaps_from_trim(stream):
    """The example of docs/ros-interface.md#trim-relative-command, run as written: the outer flaps
    go to their trim + 5 deg (not to 5 deg absolute, which is nearly the trim)."""
    rec, ref = stream['rec'], stream['ref']
    doc = (ROOT / 'docs' / 'ros-interface.md').read_text()
    code = doc.split('<!-- trim-relative example -->', 1)[1].split('```python\n', 1)[1].split('```', 1)[0]
    names = list(ref.description.surface_names)
    trim = ref.description.trim.controls_rad
    target = {n: trim[names.index(n)] + math.radians(5.0) for n in ('flap_left_outer', 'flap_right_outer')}
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, '-c', code], env=stream['env'], capture_output=True, text=True, timeout=45)
    assert res.returncode == 0, res.stdout + res.stderr
    held = [m for t, m in list(rec['surfaces']) if t >= t0
            and all(math.isclose(m.position[names.index(n)], v, abs_tol=1e-12) for n, v in target.items())]
    assert len(held) > 50, len(held)  # held at trim + 5 deg for most of the 2 s (100 Hz)
    assert math.degrees(target['flap_left_outer']) == pytest.approx(10.19, abs=0.01)


@timeout(40)
def test_parameter_sets_out_of_range_are_rejected_with_a_reason(stream):
    ros, rec = stream['ros'], stream['rec']
    cases = {
        'real_time_factor': 1000.0,  # above the range
        'markers_rate_hz': -1.0,  # below the range
        'command_timeout_s': math.nan,  # not finite
        'dt_s': 0.02,  # read-only: needs a restart
        'gust.model': 'dryden',  # not a choice
        'gust.seed': -3,  # below the integer range
    }
    for name, value in cases.items():
        res = ros.set_parameters(ifc.SIM_NODE_NAME, {name: value})
        assert res is not None and not res[0].successful, (name, res)
        assert res[0].reason, name
    res = ros.set_parameters(ifc.SIM_NODE_NAME, {'gust.model': 'dryden'})
    assert 'non_uniform' in res[0].reason  # the reason lists the choices
    ok = ros.set_parameters(ifc.SIM_NODE_NAME, {'diagnostics_rate_hz': 5.0, 'gust.length_scale_m': 700.0})
    assert ok is not None and ok[0].successful, ok
    assert _wait_diag(rec, lambda d: 'gust.length_scale_m' in d['pending_retrim'], 5)
    assert ros.set_parameters(ifc.SIM_NODE_NAME, {'gust.length_scale_m': 762.0})[0].successful
    # the descriptors carry units, ranges and read-only flags
    from rcl_interfaces.srv import DescribeParameters

    desc = ros.call(DescribeParameters, DescribeParameters.Request(names=['dt_s', 'real_time_factor', 'gust.seed',
                                                                            'time_mode']),
                    name=f'/{ifc.SIM_NODE_NAME}/describe_parameters')
    d = {x.name: x for x in desc.descriptors}
    assert d['dt_s'].read_only and d['dt_s'].description.startswith('[s]')
    assert d['dt_s'].floating_point_range[0].to_value == 0.1
    assert not d['real_time_factor'].read_only and d['real_time_factor'].floating_point_range[0].to_value == 100.0
    assert d['gust.seed'].integer_range[0].from_value == 0
    assert 'lockstep' in d['time_mode'].additional_constraints
    n = len(rec['clock'])
    assert wait_until(lambda: len(rec['clock']) > n + 50, 5), 'the node stopped stepping'


@timeout(30)
def test_pause_stops_and_resumes_the_clock(stream):
    ros, rec = stream['ros'], stream['rec']
    res = ros.call(ifc.SRV_PAUSE, pause_request(True))
    assert res.success and res.message.startswith('paused')
    time.sleep(0.5)
    n = len(rec['clock'])
    time.sleep(0.5)
    assert len(rec['clock']) == n
    res = ros.call(ifc.SRV_PAUSE, pause_request(False))
    assert res.success
    assert wait_until(lambda: len(rec['clock']) > n + 20, 5)


@timeout(200)
@pytest.mark.spends_node  # a new trim and gust
def test_retrim_applies_changed_parameters_while_the_stream_goes_on(stream):
    """Given a changed centre-pod mass and gust sigma (pending), retrim trims again in a worker while
    the old trim keeps streaming, then restarts the clock at t = 0 on the new trim."""
    ros, rec = stream['ros'], stream['rec']
    old_flap = rec['trim'][-1][1].position[0]
    assert ros.set_parameters(ifc.SIM_NODE_NAME, {'center_pod_kg': 130.0, 'gust.sigma_mps': 0.5})[0].successful
    t0 = time.monotonic()
    res = ros.call(ifc.SRV_RETRIM, timeout=190)
    t1 = time.monotonic()
    assert res is not None and res.success, res
    assert 'trim: angle of attack' in res.message
    arrivals = [t0] + [t for t, _ in rec['odom'] if t0 <= t <= t1]
    gaps = np.diff(arrivals)
    at = arrivals[int(np.argmax(gaps))] - t0
    # a trim in the node's own executor would stop the stream for the whole retrim (10-40 s); a loaded
    # host gives hiccups (0.66 s once in CI while the worker trimmed on the second core)
    assert max(gaps) < 0.25 * (t1 - t0), f'longest gap {max(gaps):.3f} s at {at:.2f} s of a {t1 - t0:.1f} s retrim'
    assert len(arrivals) - 1 >= 0.3 * (t1 - t0) / DT_S, f'{len(arrivals) - 1} states in a {t1 - t0:.1f} s retrim'
    assert wait_until(lambda: rec['trim'][-1][1].position[0] != old_flap, 5)
    from flexgust_ros.config import load_aircraft
    from flexgust_ros.ros.conversions import loads_from_cloud, stamp_ns
    from flexgust_ros.simulation import (OperatingPoint, SimulationSettings, TurbulenceModel, TurbulenceSettings,
                                         build_simulator)

    op = OperatingPoint.solve(load_aircraft().with_center_pod_mass(130.0))
    np.testing.assert_allclose(rec['trim'][-1][1].position, op.trim.flap_rad, rtol=1e-9)
    # the restart is the first backward jump of the stamps after the call: found in the stamps, not
    # in the first arrivals after the reply, since a loaded host delivers many old-trim ticks late
    def since_call():
        with ros.lock:
            return [m.clock.sec * 10 ** 9 + m.clock.nanosec for t, m in rec['clock'] if t >= t0]

    def first_jump(ns):
        return next((i for i in range(1, len(ns)) if ns[i] < ns[i - 1]), None)

    assert wait_until(lambda: first_jump(since_call()) is not None, 20), 'the clock did not jump back'
    after = since_call()
    k = first_jump(after)
    assert after[k] == 0, f'the clock jumped back to {after[k]} ns, not to 0'
    # (t = 0 is published more than once: on the restart, and with the first state of the new trim)
    assert np.all(np.diff(after[k:]) >= 0) and after[-1] > 0, 'the clock after the restart does not run on'
    # the retrimmed plant (built in the child, sent back pickled) streams what the library's plant
    # of the new trim and gust gives
    ref = build_simulator(op, SimulationSettings(dt_s=DT_S, turbulence=TurbulenceSettings(
        model=TurbulenceModel.UNIFORM, sigma_mps=0.5, seed=SEED)))
    n = 200
    assert wait_until(lambda: len(rec['loads']) >= len(rec['odom']) and len(rec['odom']) > n + 1000, 20)
    with ros.lock:
        odom, loads = list(rec['odom']), list(rec['loads'])
    start = next(i for i, (t, m) in enumerate(odom) if t >= t0 and stamp_ns(m.header.stamp) == 0)
    first = next(i for i, (t, m) in enumerate(loads) if t >= t0 and stamp_ns(m.header.stamp) == 0)
    for k in range(n):
        assert stamp_ns(odom[start + k][1].header.stamp) == k * int(DT_S * 1e9)
        assert stamp_ns(loads[first + k][1].header.stamp) == k * int(DT_S * 1e9)  # the new trim's step k
        np.testing.assert_allclose(loads_from_cloud(loads[first + k][1]), ref.step().loads.T, rtol=1e-10, atol=1e-8,
                                   err_msg=f'loads at step {k} after the retrim')
    assert _wait_diag(rec, lambda d: d['pending_retrim'] == 'none', 5)
    doc = json.loads(ros.call(ifc.SRV_COMPUTE_RMS, timeout=100).message)
    assert doc['center_pod_kg'] == 130.0 and doc['gust']['sigma_mps'] == 0.5


@timeout(60)
@pytest.mark.spends_node  # stopped
def test_sigint_exits_zero_and_leaves_a_valid_recording(stream):
    from flexgust_ros.recording.rerun_sink import read_entity

    proc, rec = stream['proc'], stream['rec']
    rc = proc.stop()  # SIGINT
    assert rc == 0, proc.log()
    last = rec['clock'][-1][1].clock
    assert_recording_covers(stream['rrd'], 0.0, last.sec + 1e-9 * last.nanosec)
    t, cols = read_entity(stream['rrd'], '/loads/bending_moment')
    assert t.size > 100 and np.all(np.diff(np.unique(t)) > 0)
    assert 'Traceback' not in proc.log()


@timeout(90)
@pytest.mark.spends_node  # stopped (its own node: the bag's; last, so that no other test waits for a new start)
@pytest.mark.parametrize('stream', [{'plant': 'linear', 'bag': True}], indirect=True, ids=['bag'])
def test_the_bag_holds_what_was_published_and_received_and_reads_after_sigterm(stream):
    """Given the stream's node recording a bag (bag.path; every topic by default), when it runs, is
    reset (the sim clock jumps back to 0), runs on, receives a command, is paused and gets SIGTERM:
    it exits 0 and the bag, read with rosbags (not the writing code), holds every message this
    client received on each topic, equal in every field and in order, and on the per-step topics exactly
    as many as were published (the client received them all: reliable, deep queues, paused before
    the signal); the received command once; the log time rises across the reset while the stamps
    and /clock start again at 0 (publish_time, read with mcap, is the stamp); metadata.yaml has
    the file's counts."""
    import signal

    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from sensor_msgs.msg import JointState

    from flexgust_ros.ros.conversions import stamp_ns

    rec, ros, proc = stream['rec'], stream['ros'], stream['proc']
    assert wait_until(lambda: len(rec['odom']) > 100, 20)
    res = ros.call(ifc.SRV_RESET)
    assert res is not None and res.success, res
    command = JointState(name=['flap_left_outer'], position=[0.1])
    pub = ros.publisher(ifc.COMMAND)
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(command)
    n_reset = len(rec['odom'])
    assert wait_until(lambda: len(rec['odom']) > n_reset + 100, 20)
    res = ros.call(ifc.SRV_PAUSE, pause_request(True))
    assert res is not None and res.success, res
    time.sleep(1.0)  # what was published before the pause reaches this client
    assert proc.stop(signal.SIGTERM) == 0, proc.log()[-2000:]
    assert 'bag closed' in proc.log()
    bag = stream['bag']
    assert sorted(p.name for p in bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml']
    with ros.lock:
        got = {k: [m for _, m in v] for k, v in rec.items()}
    with AnyReader([bag]) as reader:
        listed = {c.topic: c.msgcount for c in reader.connections}  # from metadata.yaml
        in_bag = collections.defaultdict(list)
        for con, log_ns, raw in reader.messages():  # rosbags' deserializer refuses a wrong CDR size
            in_bag[con.topic].append((log_ns, bytes(raw), reader.deserialize(raw, con.msgtype)))
    assert set(listed) == {t.path() for t in ifc.TOPICS if t not in ifc.SENSOR_TOPICS}  # (no sensors file)
    assert {t: len(v) for t, v in in_bag.items() if v} == {t: n for t, n in listed.items() if n}
    topic_of = {'clock': ifc.CLOCK, 'odom': ifc.ODOM, 'loads': ifc.LOADS, 'gust': ifc.GUST,
                'preview': ifc.GUST_PREVIEW, 'surfaces': ifc.SURFACE_STATE, 'markers': ifc.MARKERS,
                'diag': ifc.DIAGNOSTICS, 'trim': ifc.SURFACE_TRIM}
    # how many more the bag may have than this client received: the /clock of t = 0 published with
    # the start-up, before this client's subscription matched; of the markers and diagnostics (sent
    # by wall-clock timers, also while paused) this test keeps only the last, and one may have gone
    # out as the signal came
    extra = {'clock': 1, 'markers': None, 'diag': None}
    for key, topic in topic_of.items():  # the messages equal field by field (rclpy's __eq__)
        recorded = [deserialize_message(raw, topic.type_class()) for _, raw, _ in in_bag[topic.path()]]
        received = got[key]
        assert received, key
        if extra.get(key, 0) is None:  # a contiguous run of the bag, ending at most 2 before its end
            start = recorded.index(received[0])
            assert recorded[start:start + len(received)] == received, key
            assert len(recorded) - (start + len(received)) <= 2, (key, len(recorded), start, len(received))
        else:
            assert 0 <= len(recorded) - len(received) <= extra.get(key, 0), (key, len(recorded), len(received))
            assert recorded[len(recorded) - len(received):] == received, key
    assert [deserialize_message(raw, JointState) for _, raw, _ in in_bag[ifc.COMMAND.path()]] == [command]
    # the reset: the log time always rises, the stamps (and /clock) go back to 0 once
    odom = in_bag[ifc.ODOM.path()]
    logs = [log for log, _, _ in odom]
    stamps = [stamp_ns(m.header.stamp) for _, _, m in odom]
    assert all(b > a for a, b in zip(logs, logs[1:]))
    back = [i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1]]
    assert len(back) == 1 and stamps[back[0]] == 0, back
    clocks = [stamp_ns(m.clock) for _, _, m in in_bag[ifc.CLOCK.path()]]
    assert clocks.count(0) >= 3  # start-up, first step, reset
    with open(bag / 'bag_0.mcap', 'rb') as f:
        publish = [(m.log_time, m.publish_time) for _, _, m in make_reader(f).iter_messages(topics=[ifc.ODOM.path()])]
    assert [p for _, p in publish] == stamps and [log for log, _ in publish] == logs
