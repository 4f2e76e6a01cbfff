"""The plain-Python parts of the simulator node, without ROS: command validation and storage, the
warning throttle, the lockstep protocol, the /diagnostics status, the compute_rms statistics and the
window statistics, the record of a failed step, the controller's pairing of messages by stamp
(flexgust_ros.ros.commands, .lockstep, .diagnostics, .rms, .timing, .session, .pairing, and the
simulation package's BatchRms).  None of these modules imports rclpy or a message package
(tests/test_import_boundaries.py checks it in a fresh interpreter)."""
from __future__ import annotations

import collections
import math
import types

import numpy as np
import pytest

from flexgust_ros.ros.commands import (CommandInput, CommandRejected, CommandState, WarnThrottle, parse_array_command,
                                       parse_joint_command, parse_thrust_command)
from flexgust_ros.errors import FlexgustError, OutOfRangeError
from flexgust_ros.ros.diagnostics import ERROR, OK, WARN, Problems, level_and_message, state_text
from flexgust_ros.ros.lockstep import IGNORED, KEPT, LOST, MISMATCH, RELEASE, SETTLE_S, STEP, Lockstep
from flexgust_ros.ros.pairing import StampPairing
from flexgust_ros.ros.session import StepFailure
from flexgust_ros.ros.timing import WindowStats
from flexgust_ros.simulation import BatchRms


def joint(names=(), positions=(), stamp_ns=0):
    """A JointState-like message (the modules read fields only)."""
    return types.SimpleNamespace(name=list(names), position=list(positions),
                                 header=types.SimpleNamespace(stamp=types.SimpleNamespace(sec=0, nanosec=stamp_ns)))


def array(values):
    return types.SimpleNamespace(data=list(values))


# ------------------------------------------------------------------------------ commands
def test_joint_commands_are_validated_by_reason():
    index = {'a': 0, 'b': 1, 'c': 2}
    idx, val = parse_joint_command(joint(['c', 'a'], [0.1, 0.2]), index)
    assert list(idx) == [2, 0] and list(val) == [0.1, 0.2]
    for msg, reason in [(joint(['a', 'b'], [0.1]), 'wrong_length'), (joint(['x'], [0.1]), 'unknown_name'),
                        (joint(['a', 'a'], [0.1, 0.2]), 'duplicate_name'), (joint(['a'], [math.nan]), 'not_finite'),
                        (joint(['a'], [-math.inf]), 'not_finite')]:
        with pytest.raises(CommandRejected) as exc:
            parse_joint_command(msg, index)
        assert exc.value.reason == reason
    idx, val = parse_joint_command(joint(), index)
    assert idx.size == 0 and val.size == 0


def test_array_and_thrust_commands_are_validated():
    with pytest.raises(CommandRejected, match='3 values, expected 2') as exc:
        parse_array_command(array([1.0, 2.0, 3.0]), 2, 'x')
    assert exc.value.reason == 'wrong_length'
    with pytest.raises(CommandRejected) as exc:
        parse_array_command(array([1.0, math.nan]), 2, 'x')
    assert exc.value.reason == 'not_finite'
    np.testing.assert_array_equal(parse_thrust_command(array([7.0]), 5), [7.0] * 5)
    with pytest.raises(CommandRejected) as exc:
        parse_thrust_command(array([1.0, 2.0]), 5)
    assert exc.value.reason == 'wrong_length'


def test_command_state_clamps_and_falls_back_to_trim_when_stale():
    cs = CommandState([0.1, 0.1, 0.1], [30.0, 30.0], limit_rad=0.5)
    assert cs.set_deflections(np.array([0, 2]), np.array([0.2, 0.9]), t_ns=0) == 1  # 0.9 clamped to 0.5
    assert cs.counts['clamped'] == 1 and cs.counts['accepted'] == 1
    d, _ = cs.effective(t_ns=100, timeout_ns=200)
    np.testing.assert_array_equal(d, [0.2, 0.1, 0.5])
    d, _ = cs.effective(t_ns=201, timeout_ns=200)  # stale: both commanded surfaces back to trim
    np.testing.assert_array_equal(d, [0.1, 0.1, 0.1])
    assert cs.counts['stale_fallback'] == 2
    cs.effective(t_ns=10 ** 9, timeout_ns=200)  # never-commanded or already reverted: no new fallback
    assert cs.counts['stale_fallback'] == 2
    v = cs.thrust_version
    assert cs.set_thrust(np.array([-1.0, 500.0]), 0, thrust_max_n=200.0)
    np.testing.assert_array_equal(cs.thrust, [0.0, 200.0])
    assert cs.thrust_version == v + 1
    _, t = cs.effective(t_ns=10 ** 9, timeout_ns=0)  # timeout 0: never stale
    np.testing.assert_array_equal(t, [0.0, 200.0])


def test_command_state_reset_goes_back_to_a_new_trim_and_keeps_the_counters():
    cs = CommandState([0.1, 0.1], [30.0], limit_rad=0.5)
    cs.set_deflections(np.array([0]), np.array([0.3]), t_ns=0)
    v = cs.deflection_version
    cs.reset([0.2, 0.2], [40.0])
    np.testing.assert_array_equal(cs.deflection, [0.2, 0.2])
    np.testing.assert_array_equal(cs.thrust, [40.0])
    assert cs.deflection_version > v and cs.counts['accepted'] == 1
    d, _ = cs.effective(t_ns=10 ** 12, timeout_ns=1)  # nothing commanded after the reset: nothing stale
    np.testing.assert_array_equal(d, [0.2, 0.2])
    assert cs.counts['stale_fallback'] == 0


def _input(period_s=2.0, clock=None):
    warnings = []
    state = CommandState([0.0] * 3, [10.0] * 2, limit_rad=0.5)
    throttle = WarnThrottle(period_s, clock=clock or (lambda: 0.0))

    def warn(key, text):
        if throttle(key) is not None:
            warnings.append((key, text))

    ci = CommandInput(state, {'a': 0, 'b': 1, 'c': 2}, [2, 0], 2, ('cmd', 'cmds', 'thrust'), warn)
    return ci, state, warnings


def test_command_input_counts_stores_and_warns():
    ci, state, warnings = _input()
    assert ci.joint(joint(['a'], [0.9]), 10)  # clamped, stored
    assert state.deflection[0] == 0.5 and state.counts['clamped'] == 1
    assert not ci.joint(joint(['x'], [0.0]), 10)
    assert not ci.array(array([1.0]), 10)
    assert ci.array(array([0.1, 0.2]), 20)  # surfaces c, a
    np.testing.assert_array_equal(state.deflection, [0.2, 0.0, 0.1])
    assert not ci.thrust(array([1.0, 2.0, 3.0]), 20, 100.0)
    assert ci.thrust(array([500.0]), 20, 100.0)
    np.testing.assert_array_equal(state.thrust, [100.0, 100.0])
    assert (state.counts['unknown_name'], state.counts['wrong_length'], state.counts['thrust_wrong_length'],
            state.counts['thrust_clamped'], state.counts['accepted'], state.counts['thrust_accepted']) == (1, 1, 1, 1, 2, 1)
    assert [k for k, _ in warnings] == [('cmd', 'clamped'), ('cmd', 'unknown_name'), ('cmds', 'wrong_length'),
                                        ('thrust', 'wrong_length'), ('thrust', 'clamped')]


def test_warn_throttle_lets_one_warning_per_key_and_period_through_and_counts_the_rest():
    now = [0.0]
    throttle = WarnThrottle(2.0, clock=lambda: now[0])
    assert throttle('a') == 0
    assert throttle('a') is None and throttle('a') is None
    assert throttle('b') == 0  # another key is not held back by 'a'
    now[0] = 2.5
    assert throttle('a') == 2  # through again, with the two suppressed since
    assert throttle('b') == 0


# ------------------------------------------------------------------------------ lockstep
def test_lockstep_waits_for_a_settled_controller_then_releases_on_the_awaited_stamp():
    counts = collections.Counter()
    ls = Lockstep(counts)
    assert not ls.started
    assert not ls.poll(True, 0.0)
    assert not ls.poll(False, 0.1)  # a drop restarts the settling
    assert not ls.poll(True, 0.2)
    assert ls.poll(True, 0.2 + SETTLE_S)
    assert ls.started
    ls.stepped(0, now=1.0)
    assert ls.answer(5, can_step=True) == MISMATCH and counts['lockstep_stamp_mismatch'] == 1
    assert ls.answer(0, can_step=False) == KEPT and ls.answered  # paused: released at resume
    assert ls.answer(0, can_step=True) == RELEASE
    assert ls.release(now=1.25) == pytest.approx(0.25)
    assert ls.await_ns is None and not ls.answered
    assert ls.answer(0, can_step=True) == IGNORED  # nothing awaited
    ls.stepped(10, now=2.0)
    assert ls.timeout(connected=True) == STEP and counts['lockstep_timeout'] == 1
    ls.restart()
    assert not ls.started and ls.await_ns is None


def test_lockstep_goes_back_to_waiting_when_the_controller_is_gone():
    """A timeout without a controller (no command publisher or no odom subscriber) is not a step
    with the held command but the end of the loop: back to waiting, nothing awaited, until a
    controller has been connected for SETTLE_S again."""
    counts = collections.Counter()
    ls = Lockstep(counts)
    assert ls.poll(True, 0.0) is False and ls.poll(True, SETTLE_S)
    ls.stepped(70, now=1.0)
    assert ls.timeout(connected=False) == LOST
    assert (counts['lockstep_controller_lost'], counts['lockstep_timeout']) == (1, 0)
    assert not ls.started and ls.await_ns is None
    assert ls.answer(70, can_step=True) == IGNORED  # a late answer of the old controller releases nothing
    assert not ls.poll(True, 5.0) and ls.poll(True, 5.0 + SETTLE_S)  # a new controller, settled
    assert ls.started


# ------------------------------------------------------------------------------ diagnostics
def test_problems_since_the_last_report_and_the_status_level():
    counts = collections.Counter({'accepted': 5, 'not_finite': 2})
    problems = Problems()
    assert problems.since_last(counts) == {'not_finite': 2}
    assert problems.since_last(counts) == {}
    counts['lockstep_timeout'] += 3
    counts['clamped'] += 1  # clamping is not a problem
    new = problems.since_last(counts)
    assert new == {'lockstep_timeout': 3}
    assert level_and_message(True, new, 'running')[0] == WARN
    assert level_and_message(True, {}, 'running') == (OK, 'running')
    assert level_and_message(False, {}, 'running') == (ERROR, 'unstable trim')


def test_a_failed_step_is_named_with_its_first_line_and_time_and_makes_the_status_an_error():
    """A step that raised: its class, the first line of its message and the time of the last good
    state (the error's own time_s when it has one, else the start of the step); the status then says
    'failed' (after 'finished' and a busy job, before 'paused') with level ERROR and the cause,
    whether or not the trim is stable."""
    exc = OutOfRangeError('t = 2.66 s: the angle of attack of strip 30 reaches 20.4 deg\nmore detail', 2.65,
                          'angle_of_attack_rad', 'strip 30', 0.356, 0.349)
    f = StepFailure.of(exc, 9.99, True)
    assert (f.kind, f.time_s, f.published) == ('OutOfRangeError', 2.65, True)
    assert f.first_line == 't = 2.66 s: the angle of attack of strip 30 reaches 20.4 deg'
    assert f.text() == 'OutOfRangeError in the step from t = 2.65 s: ' + f.first_line
    g = StepFailure.of(FlexgustError('no time here'), 1.25, False)  # no time_s attribute: the step's start
    assert (g.time_s, g.first_line, g.published) == (1.25, 'no time here', False)
    for stable in (True, False):
        level, message = level_and_message(stable, {'not_finite': 2}, 'failed', f)
        assert level == ERROR and message == 'stepping stopped: ' + f.text()
    assert state_text(finished=False, busy=None, paused=True, waiting=True, failed=True) == 'failed'
    assert state_text(finished=False, busy='resetting', paused=False, waiting=False, failed=True) == 'resetting'
    assert state_text(finished=True, busy=None, paused=False, waiting=False, failed=True) == 'finished'
    assert state_text(finished=False, busy=None, paused=True, waiting=False) == 'paused'


def test_window_stats_rates_and_lockstep_waits():
    w = WindowStats()
    w.reset(100.0, 0)
    for i in range(4):
        w.step_started(100.0 + 0.01 * i, record_period=True)
        w.step_done(0.002)
    w.waited(0.004)
    w.waited(0.002)
    v = w.values(now=100.05, t_ns=40_000_000, nominal_period_s=0.01)
    assert v['steps_per_s'] == pytest.approx(4 / 0.05)
    assert v['real_time_factor'] == pytest.approx(0.04 / 0.05)
    assert v['step_time_mean_ms'] == pytest.approx(2.0) and v['step_time_max_ms'] == pytest.approx(2.0)
    assert v['step_time_p99_ms'] == pytest.approx(2.0)
    assert v['step_period_jitter_p99_ms'] == pytest.approx(0.0, abs=1e-9)
    assert v['step_period_max_ms'] == pytest.approx(10.0)
    lv = w.lockstep_values()
    assert lv['lockstep_waits'] == 2 and lv['lockstep_wait_mean_ms'] == pytest.approx(3.0)
    assert 'step_period_jitter_p99_ms' not in w.values(now=100.05, t_ns=0, nominal_period_s=None)
    w.reset(150.0, 0, keep_last_start=True)  # a reset or retrim: the gap to the next step is a period
    w.step_started(150.5, record_period=True)
    assert list(w.periods) == [pytest.approx(150.5 - 100.03)]
    w.reset(200.0, 40_000_000)
    assert w.steps == 0 and not w.periods and not w.step_times and w.last_start is None
    # the p99 of the step time sees three slow steps in two hundred, the mean hardly
    for i in range(200):
        w.step_started(200.0 + 0.01 * i, record_period=True)
        w.step_done(0.009 if i % 70 == 0 else 0.001)
    v = w.values(now=202.0, t_ns=40_000_000 + 200 * 10_000_000, nominal_period_s=0.01)
    assert v['step_time_p99_ms'] == pytest.approx(9.0) and v['step_time_mean_ms'] < 1.2


# ------------------------------------------------------------------------------ statistics
def test_batch_rms_estimates_sigma_and_its_standard_error():
    rng = np.random.default_rng(3)
    b = BatchRms(2, block_steps=1000)
    x = rng.standard_normal((20000, 2)) * [2.0, 0.5] + [10.0, -3.0]  # the mean is removed
    for row in x:
        b.add(row)
    rms, se, nb = b.result()
    assert nb == 20
    np.testing.assert_allclose(rms, [2.0, 0.5], rtol=0.03)
    # white noise: se(sigma) = sigma / sqrt(2 N)
    np.testing.assert_allclose(se, np.array([2.0, 0.5]) / math.sqrt(2 * 20000), rtol=0.5)
    b.reset()
    assert b.result() == (None, None, 0)


def test_an_empty_joint_command_is_valid_and_changes_nothing():
    """An empty JointState (no surface named) is a valid answer: at start, when no surface holds a
    command, after some did and after they all fell back to trim; it is counted as accepted and
    leaves every deflection, stamp and version as it was."""
    ci, state, warnings = _input()
    for when in ('nothing commanded yet', 'one surface commanded', 'all stale again'):
        if when == 'one surface commanded':
            assert ci.joint(joint(['b'], [0.3]), 0)
        if when == 'all stale again':
            state.effective(t_ns=10 ** 9, timeout_ns=1)
        before = (state.deflection.copy(), state.deflection_t_ns.copy(), state.deflection_version)
        accepted = state.counts['accepted']
        assert ci.joint(joint(), 100), when
        assert state.counts['accepted'] == accepted + 1, when
        np.testing.assert_array_equal(state.deflection, before[0])
        np.testing.assert_array_equal(state.deflection_t_ns, before[1])
        assert state.deflection_version == before[2], when
    assert warnings == []
    d, _ = state.effective(t_ns=2 * 10 ** 9, timeout_ns=1)  # still consistent afterwards
    np.testing.assert_array_equal(d, [0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------ interface
def test_services_are_the_nodes_own_and_topics_follow_the_namespace():
    from flexgust_ros.ros import interface as ifc

    assert [s.path() for s in ifc.SERVICES] == ['/flexgust_sim/compute_rms', '/flexgust_sim/reset',
                                                '/flexgust_sim/retrim', '/flexgust_sim/pause']
    assert ifc.SRV_PAUSE.path(namespace='/uav1') == '/uav1/flexgust_sim/pause'
    assert ifc.SRV_PAUSE.path(node_name='sim2') == '/sim2/pause'
    assert (ifc.ODOM.path(), ifc.ODOM.path(namespace='uav1/')) == ('/odom', '/uav1/odom')
    assert ifc.CLOCK.path(namespace='/uav1') == '/clock' and ifc.DIAGNOSTICS.path(namespace='/x') == '/diagnostics'
    assert len({t.name for t in ifc.TOPICS}) == len(ifc.TOPICS)
    assert set(ifc.STEP_ORDER) <= set(ifc.TOPICS) and ifc.STEP_ORDER[0] is ifc.CLOCK
    assert ifc.CONSUMER_QOS.text() == 'best effort, volatile, keep last 10'


def test_each_rejection_reason_has_its_own_warning_throttle():
    """Within one throttle period, a warning for every (topic, reason), so that one frequent reason
    cannot hide the others; the repeats of one reason are held back."""
    ci, state, warnings = _input()
    for msg in (joint(['a'], [math.nan]), joint(['a'], [math.nan]), joint(['x'], [0.0]), joint(['a', 'b'], [0.0])):
        assert not ci.joint(msg, 0)
    assert not ci.array(array([math.nan, 0.0]), 0)
    assert not ci.thrust(array([math.nan]), 0, 100.0)
    assert [k for k, _ in warnings] == [('cmd', 'not_finite'), ('cmd', 'unknown_name'), ('cmd', 'wrong_length'),
                                        ('cmds', 'not_finite'), ('thrust', 'not_finite')]


def test_the_diagnostics_message_names_the_reasons_and_their_counts():
    level, message = level_and_message(True, {'not_finite': 3, 'unknown_name': 1, 'lockstep_timeout': 2}, 'running')
    assert level == WARN
    assert message == '6 commands rejected or lockstep timeouts since the last report: not_finite 3, unknown_name 1, ' \
                      'lockstep_timeout 2'


# ------------------------------------------------------------------------------ compute_rms
def test_compute_rms_document_puts_the_time_domain_rms_beside_the_prediction():
    from flexgust_ros.ros.rms import TimeDomainRms, rms_document
    from flexgust_ros.simulation import Stability

    aliases = {'midspan_bending_moment': 'M2@2r', 'midspan_shear': 'F3@2r', 'tip_vz': 'vz@3'}
    lay = types.SimpleNamespace(load_names=('M2@1r', 'M2@2r', 'F3@1r', 'F3@2r'))
    sim = types.SimpleNamespace(description=types.SimpleNamespace(outputs=lay, dt_s=0.5,
                                                                  resolve=lambda a: aliases.get(a, a)))
    td = TimeDomainRms(sim)
    assert td.names == ('M2@2r', 'F3@2r', 'vz@3') and td.block_s == 10.0  # loads first, then velocities
    rng = np.random.default_rng(0)
    for _ in range(100):  # 50 s: 5 blocks of 10 s
        loads, vz = rng.standard_normal(4) * [0, 2.0, 0, 3.0], rng.standard_normal(3) * [0, 0, 0.5]
        td.add(types.SimpleNamespace(load_values=lambda idx, v=loads: v[list(idx)],
                                     vz_values=lambda idx, v=vz: v[list(idx)]))
    stats = types.SimpleNamespace(names=('M2@2r', 'F3@2r', 'vz@3'), units=('N m', 'N', 'm/s'),
                                  rms=np.array([2.0, 3.0, 0.5]), n0_hz=np.array([0.1, 0.3, 0.1]), grid_change=None)
    stable = Stability(stable=True, unstable_modes=(), phugoid_eigenvalue_per_s=None)
    ok, doc = rms_document({'steps': 100}, (True, (stats, 0.25)), td, stable)
    assert ok and doc['steps'] == 100 and doc['time_domain_blocks'] == 5 and doc['block_s'] == 10.0
    rms, _, _ = td.batch.result()
    for j, name in enumerate(stats.names):
        e = doc['outputs'][name]
        assert e['alias'] == {v: k for k, v in aliases.items()}[name]
        assert e['time_domain_rms'] == pytest.approx(rms[j]) and e['ratio'] == pytest.approx(rms[j] / stats.rms[j])
        assert e['ratio_standard_error'] > 0
    ok, doc = rms_document({'steps': 100}, (False, ValueError('no prediction')), td, stable)
    assert not ok and doc == {'steps': 100, 'error': 'no prediction'}


# ---------------------------------------------------------------------------------------------
# the controller's pairing of odom and wing/loads by stamp
# ---------------------------------------------------------------------------------------------

def test_pairing_hands_out_each_step_once_whichever_topic_comes_first():
    p = StampPairing(('odom', 'loads'))
    assert p.add('loads', 0, 'L0') is None
    pair = p.add('odom', 0)
    assert (pair.t_ns, pair.values, pair.restarted) == (0, {'odom': None, 'loads': 'L0'}, False)
    assert p.add('odom', 10) is None  # odom of step 1 first (one run in four from another process)
    pair = p.add('loads', 10, 'L1')
    assert (pair.t_ns, pair.values['loads']) == (10, 'L1')
    assert p.add('odom', 10) is None and p.duplicates['odom'] == 1  # a repeat: not answered twice
    assert (p.paired, p.n_unpaired) == (2, 0)


def test_pairing_never_uses_a_stale_partner_and_counts_what_it_drops():
    """A lost wing/loads leaves its odom unanswered (counted), and the next step pairs with its own
    loads, not with the previous ones."""
    p = StampPairing(('odom', 'loads'))
    assert p.add('loads', 0, 'L0') is None and p.add('odom', 0).values['loads'] == 'L0'
    assert p.add('odom', 10) is None  # its loads are lost
    assert p.add('loads', 20, 'L2') is None
    pair = p.add('odom', 20)
    assert pair.t_ns == 20 and pair.values['loads'] == 'L2'
    assert p.unpaired == {'odom': 1, 'loads': 0} and p.text() == 'paired 2, unpaired odom 1 loads 0'
    # loads without their odom: dropped at the next pair
    assert p.add('loads', 30, 'L3') is None and p.add('loads', 40, 'L4') is None
    assert p.add('odom', 40).values['loads'] == 'L4' and p.unpaired['loads'] == 1
    # a stream that runs ahead holds at most `keep` messages
    q = StampPairing(('odom', 'loads'), keep=3)
    for k in range(5):
        assert q.add('loads', k, k) is None
    assert q.unpaired['loads'] == 2 and q.add('odom', 1) is None and q.add('odom', 4).values['loads'] == 4


def test_pairing_across_a_reset_pairs_only_messages_of_the_same_run():
    """After a reset (time back to 0), a message of the old run never pairs with one of the new
    run, whichever topic sees the reset first; the first pair of the new run says so."""
    p = StampPairing(('odom', 'loads'))
    for k in range(3):
        p.add('loads', 10 * k, f'old{k}')
        assert p.add('odom', 10 * k).values['loads'] == f'old{k}'
    assert p.add('loads', 30, 'old3') is None  # published before the pause; its odom is lost
    assert p.add('loads', 0, 'new0') is None  # the new run's loads see the reset first
    assert p.add('loads', 10, 'new1') is None
    pair = p.add('odom', 0)
    assert (pair.t_ns, pair.values['loads'], pair.restarted) == (0, 'new0', True)
    assert p.add('odom', 10).values['loads'] == 'new1'
    assert p.unpaired == {'odom': 0, 'loads': 1}  # old3
    # the old run's odom of 20 (its loads lost) must not pair with the new run's loads of 20
    p = StampPairing(('odom', 'loads'))
    for k in range(2):
        p.add('odom', 10 * k)
        p.add('loads', 10 * k, f'old{k}')
    assert p.add('odom', 20) is None
    for k in range(3):
        assert p.add('loads', 10 * k, f'new{k}') is None
    pair = p.add('odom', 0)
    assert (pair.values['loads'], pair.restarted) == ('new0', True)
    assert [p.add('odom', t).values['loads'] for t in (10, 20)] == ['new1', 'new2']
    assert p.unpaired == {'odom': 1, 'loads': 0}
    # a late message of the old run still pairs within its run, after the other topic saw the reset
    p = StampPairing(('odom', 'loads'))
    p.add('loads', 0, 'old0')
    p.add('odom', 0)
    assert p.add('odom', 10) is None and p.add('odom', 0) is None  # the reset seen on odom first
    assert p.add('loads', 10, 'old1').values['loads'] == 'old1'
    pair = p.add('loads', 0, 'new0')
    assert (pair.values['loads'], pair.restarted) == ('new0', True)
    with pytest.raises(ValueError):
        StampPairing(('odom',))
