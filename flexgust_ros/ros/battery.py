"""One scenario of the controller battery: the simulator node and a controller in ROS 2 lockstep,
open loop then closed loop on the same seed (docs/campaigns.md#controller-battery).

The campaign worker (:func:`flexgust_ros.campaign.analyses.controller_battery`) calls
:func:`fly_scenario`, which reuses the driver of ``flexgust demo`` (:mod:`.demo`: :class:`~.demo.Link`,
the driver's rclpy context and recorder, and :class:`~.demo.Run`, the node as a child process, its
flight to a sim time and the pause there) and returns the recorded arrays; the metrics are
computed by the campaign layer.

One case, on a DDS domain of its own (:func:`claim_domain`):

1. the simulator node starts paused in lockstep with the scenario's gust, payload and airspeed;
2. **closed loop**: the controller's command line starts with the node (its start-up overlaps
   the node's trim and modes), its ``control_surfaces/command`` remapped to the battery's relay
   (:data:`RELAY_ARGS`): the driver forwards each command once it has recorded the step it
   answers, so the lockstep waits for the recorder as well and no sample is lost (a reliable
   reader that falls more than the writer's 10 samples behind loses some: seen in 120 s runs at a
   load of 8 on 2 cores); once the controller publishes and subscribes to ``odom`` the node is
   unpaused;
3. the controller is stopped (SIGINT, exit status 0 expected), the node is reset (t = 0, the same
   turbulence seed, trim) and flies again: **open loop**, no controller process; the driver answers
   every state with an empty command stamped like it (a valid lockstep answer that leaves the trim
   deflections in place), also once the step is recorded;
4. each loop flies until ``control_surfaces/state`` reports the scenario's duration, is paused from
   the driver's callback (a few steps of overshoot, cut off by stamp), and ``/diagnostics`` after
   the pause gives the lockstep counters (counted since the node's start: the closed loop's are the
   difference).

Both children run in process groups of their own that die with the worker thread that started
them (:class:`~.child.ChildNode` ``own_group``); they are killed when the case ends, fails or
passes its wall limit, and a worker killed outright takes them with it.  Imports rclpy only when a
scenario is flown.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import FlexgustError
from . import interface as ifc

#: DDS domains of the battery: on Linux, 215-232 are clear of the ephemeral ports as are 0-101
#: (ROS 2 Jazzy documentation, "About Domain ID", platform-specific constraints); the tests and
#: ``flexgust demo`` use 1-200
DOMAINS = tuple(range(215, 233))
#: [s] how long a candidate domain is watched for other nodes before it is used
PROBE_S = 0.5
#: where the domain locks live (one file per domain, flock: released when the process dies)
LOCK_DIR = Path(tempfile.gettempdir()) / 'flexgust_ros_dds_domains'
#: [s] after the controller shows up in the graph: for the latched trim to reach it and
#: for its odom subscription to match the simulator's writer (a state sent before that is lost and
#: costs one lockstep timeout; 0.5 s, the demo's wait, was seen to be too short at a load of 7 on 2 cores)
LATCH_S = 1.0
#: appended to the controller's command line: its commands go to the battery's relay, which forwards
#: each to the simulator once the step it answers is recorded (the node then waits for the recorder
#: too, so nothing is lost however far the recorder falls behind); any rclpy or rclcpp node takes it
RELAY_ARGS = ('--ros-args', '-r', f'{ifc.COMMAND.name}:={ifc.BATTERY_RELAY.name}')
#: [s] SIGINT -> exit of the controller before it is killed (between the loops)
STOP_TIMEOUT_S = 10.0
#: [s] SIGINT -> exit of any child at the end of a case before its group is killed (a node inside a
#: LAPACK call of its start-up does not see SIGINT until the call returns)
KILL_TIMEOUT_S = 3.0
_NS = 1_000_000_000


class BatteryError(FlexgustError):
    """A battery case failed (one line: which process, which stage); recorded as the case's error."""


def controller_argv(command):
    """The controller's command line with ``{python}`` and ``{config}`` expanded."""
    from ..config import config_dir

    subs = {'python': sys.executable, 'config': str(config_dir())}
    return [a.format(**subs) if '{' in a else a for a in command]


class DomainClaim:
    """A DDS domain held by this process: an flock on its file and the driver's :class:`~.demo.Link`."""

    def __init__(self, domain, fd, link):
        self.domain, self._fd, self.link = domain, fd, link

    def release(self):
        try:
            self.link.close()
        finally:
            os.close(self._fd)  # the lock goes with the descriptor


def claim_domain(key, candidates=DOMAINS):
    """A free DDS domain for case ``key``: the first of ``candidates`` from a place derived from the key
    (and this worker's pid) that no other process of this machine holds (flock) and on which no
    ROS node answers within :data:`PROBE_S`.  Returns a :class:`DomainClaim`."""
    from .demo import Link

    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = int(hashlib.sha256(f'{key}:{os.getpid()}'.encode()).hexdigest(), 16) % len(candidates)
    order = candidates[start:] + candidates[:start]
    for d in order:
        fd = os.open(LOCK_DIR / f'{d}.lock', os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        link = None
        try:
            link = Link(d, record=True)
            time.sleep(PROBE_S)
            if not link.others():
                return DomainClaim(d, fd, link)
        except BaseException:
            if link is not None:
                link.close()
            os.close(fd)
            raise
        link.close()
        os.close(fd)
    raise BatteryError(f'no free DDS domain among {candidates[0]}..{candidates[-1]} (all held or in use)')


def _wait(pred, deadline, alive, what):
    while not pred():
        alive()
        if time.monotonic() > deadline:
            raise BatteryError(f'case timeout: {what}')
        time.sleep(0.05)


def _take(link, end_ns, dt_ns, title):
    """The recorded arrays of one loop, cut at ``end_ns``: t [s], loads (n, stations, 4), gust (n, strips),
    surfaces (n, surfaces); BatteryError when a step is missing."""
    with link.lock:
        loads, gusts, samples = list(link.loads), list(link.gusts), list(link.samples)
        names = list(link.names or [])
    # every stamp from 0 in order on each topic, else samples were lost
    stamps = np.array([t for t, _ in samples], dtype=np.int64)
    n = int(np.count_nonzero(stamps < end_ns))
    expected = np.arange(n, dtype=np.int64) * dt_ns
    for topic, rec in ((ifc.SURFACE_STATE.name, samples), (ifc.LOADS.name, loads), (ifc.GUST.name, gusts)):
        got = np.array([t for t, _ in rec[:n]], dtype=np.int64)
        if n < 2 or not np.array_equal(got, expected):
            raise BatteryError(f'{title} run: {topic} stamps are not the steps 0..{n - 1} (samples lost)')
    return {'t_s': expected / _NS, 'loads': np.array([v for _, v in loads[:n]]),
            'gust': np.array([v for _, v in gusts[:n]]),
            'surfaces': np.array([pos for _, pos in samples[:n]]), 'surface_names': names}


def fly_scenario(key, sim_params, controller, duration_s, timeout_s, *, cwd=None, say=None):
    """Fly one scenario open and closed loop; returns the recorded runs.

    Parameters
    ----------
    key : str
        The case (where its DDS domain search starts).
    sim_params : dict
        Parameters of the simulator node over ``config/flexgust_node.yaml`` (gust, payload, dt_s,
        lockstep_timeout_s, ...).
    controller : sequence of str
        The controller's command line (``{python}``, ``{config}`` expanded).
    duration_s : float
        [s] sim time of each loop.
    timeout_s : float
        [s] wall limit of the whole case.

    Returns
    -------
    dict
        ``open`` and ``closed``: {``t_s``, ``loads``, ``gust``, ``surfaces``, ``surface_names``,
        ``lockstep_timeouts``, ``lockstep_stamp_mismatch``, ``commands_accepted``, ``steps``,
        ``wall_s``}; ``stations`` (table, column names: node, side of each ``wing/loads`` point), ``trim`` (surface ->
        rad), ``dt_s``, ``domain``.

    Raises
    ------
    BatteryError
        A child that dies, a failed service, lost samples, or the wall limit.
    """
    from std_srvs.srv import Trigger

    from .demo import DemoError, Run

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # the driver's own contexts
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    say = say or (lambda _text: None)
    t_start = time.monotonic()
    deadline = t_start + timeout_s
    argv = controller_argv(controller)
    claim = claim_domain(key)
    link = claim.link
    run = None
    log_dir = Path(tempfile.mkdtemp(prefix='flexgust_battery_'))
    try:
        params = {'markers_rate_hz': 0.0, 'diagnostics_rate_hz': 10.0, **sim_params}
        # the controller starts with the simulator (its start-up hides behind the node's trim and
        # modes); nothing steps before the node is unpaused
        link.relay(True)  # the controller's commands reach the node through the recorder
        run = Run('case', 'closed-loop', claim.domain, link, params, argv + list(RELAY_ARGS), log_dir, None,
                  own_group=True, cwd=cwd)
        _wait(lambda: link.trim is not None and link.pause_ready(), deadline, run.alive,
              'the simulator was not ready')
        say(f'simulator ready ({time.monotonic() - t_start:.1f} s)')
        dt_s = float(sim_params.get('dt_s', 0.01))
        dt_ns = int(round(dt_s * _NS))
        end_ns = int(round(duration_s * _NS))
        out = {'trim': dict(link.trim), 'dt_s': dt_s, 'domain': claim.domain}
        # closed loop: the controller connected (publishing to the relay, a subscriber on odom)
        _wait(lambda: link.relaying() and link.node.count_subscribers(ifc.ODOM.name) > 0, deadline, run.alive,
              f'the controller did not connect (a publisher on {ifc.COMMAND.name}, remapped to '
              f'{ifc.BATTERY_RELAY.name}, and a subscriber on {ifc.ODOM.name})')
        time.sleep(LATCH_S)
        say(f'closed loop ({time.monotonic() - t_start:.1f} s)')
        res = run.fly(duration_s, deadline, say, rms=False)
        out['closed'] = {**_take(link, end_ns, dt_ns, 'closed-loop'), **_counters(res, None)}
        out['stations'] = link.stations  # (node, side) of each wing/loads point
        # open loop on the same seed: the controller stopped, the node reset to t = 0 (trim), the
        # driver answers every state with trim
        rc = run.gla.stop(timeout=STOP_TIMEOUT_S)
        run.children.remove(run.gla)
        if rc != 0:
            raise BatteryError(f'the controller exited with status {rc} after SIGINT (expected 0; last line of its '
                               f'log: {run.gla.tail(1).strip()!r})')
        run.gla = None
        link.relay(False)
        r = link.call(Trigger, ifc.SRV_RESET.path(), Trigger.Request(), max(1.0, deadline - time.monotonic()),
                      run.alive)
        if not r.success:
            raise BatteryError(f'{ifc.SRV_RESET.path()} failed: {r.message}')
        run.title = 'open-loop'
        link.answer_with_trim(True)
        _wait(link.answering, deadline, run.alive, 'the driver\'s trim answers did not connect to the simulator')
        say(f'open loop ({time.monotonic() - t_start:.1f} s)')
        res = run.fly(duration_s, deadline, say, rms=False)
        out['open'] = {**_take(link, end_ns, dt_ns, 'open-loop'), **_counters(res, out['closed'])}
        link.answer_with_trim(False)
        say(f'done ({time.monotonic() - t_start:.1f} s)')
        return out
    except DemoError as exc:
        child = exc.args[1] if len(exc.args) > 1 else None
        tail = f' (last line of its log: {child.tail(1).strip()!r})' if child is not None else ''
        raise BatteryError(f'{exc.args[0]}{tail}') from None
    finally:
        if run is not None:
            run.kill(timeout=KILL_TIMEOUT_S)
        claim.release()
        shutil.rmtree(log_dir, ignore_errors=True)


def _counters(res, before):
    """The lockstep counters of a loop (``before``: those of the earlier loop of the same node)."""
    keys = ('lockstep_timeouts', 'lockstep_stamp_mismatch', 'commands_accepted')
    out = {k: int(res[k]) - (int(before[k + '_total']) if before else 0) for k in keys}
    out.update({k + '_total': int(res[k]) for k in keys})
    out.update({'steps': int(res['steps']), 'wall_s': float(res['wall_s'])})
    return out
