"""``flexgust demo``: the simulator node and the example controller in lockstep, open loop then closed loop.

A thin driver around two real ROS 2 processes per run, ``flexgust_sim`` (``flexgust_ros.ros.node``)
and ``flexgust_gla_controller`` (``flexgust_ros.ros.gla_controller``), started with their shipped
YAML files (``config/``, found next to the package, not in the working directory) and a few ``-p``
overrides:

- run A, open loop: ``time_mode lockstep``, the plant of ``--plant`` (the node's ``plant``
  parameter, linear by default), non-uniform turbulence with the given seed, no rerun recording;
  the controller with ``enabled: false`` (it answers every state with the trim
  deflections: open loop with the same lockstep timing);
- run B, closed loop: the same seed, the controller enabled, the rerun recording to ``--rrd``.

Both simulators start paused, at the same time (each trims and builds its simulator: 5-40 s) on two
DDS domains of their own (discovery limited to this machine).  Each run is unpaused, flies until
``control_surfaces/state`` reports the sim time ``--duration-s``, is paused again from the driver's
subscription callback (the lockstep overshoots by the few steps the pause request takes to arrive:
the step count of each run is printed; the state awaiting the controller's answer stays answered),
and the node's ``compute_rms`` service gives the frequency-domain prediction and the time-domain
RMS of that run (about its mean, over the whole record from t = 0).  ``/diagnostics`` gives the
lockstep timeouts; the closed run's ``control_surfaces/state`` (best effort: the received samples
are counted) gives the flap cost.  Both processes of a run are then stopped with SIGINT and must exit
with status 0.

Failures (a child that dies, a failed service, no progress, the wall timeout) end the driver with
one line and status 1; the children are always stopped (also on Ctrl-C, SIGTERM or SIGHUP).

The command line (options, their checks, the report) is :mod:`flexgust_ros.cli.demo`
(``flexgust demo``); this module imports rclpy only when it runs.  The campaign's controller
battery (:mod:`flexgust_ros.ros.battery`) flies its scenarios with the same :class:`Link` (recording
every step, and answering the lockstep with trim for its open loop) and :class:`Run`.
"""

from __future__ import annotations

import json
import math
import os
import random
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from . import interface as ifc
from .child import ChildNode, ros_args, ros_env

#: [s] wall time without a new state while a run should be stepping before it gives up
STALL_S = 60.0
#: [s] a compute_rms call (the first one computes the frequency-domain prediction)
RMS_TIMEOUT_S = 180.0
#: [s] SIGINT -> exit of a child (the node flushes its rerun recording first)
STOP_TIMEOUT_S = 60.0
#: env var: the DDS domain id of run A (run B uses the next one)
DOMAIN_ENV = 'FLEXGUST_DEMO_DOMAIN_ID'
#: the outputs of compute_rms, in print order: (alias, quantity, unit)
OUTPUTS = (('midspan_bending_moment', 'midspan bending moment'),
           ('midspan_shear', 'midspan shear'),
           ('tip_vz', 'tip vertical velocity'))
_NS = 1_000_000_000


class DemoError(Exception):
    """The demo failed: one line for the user."""


def _config_file(name):
    from ..config import config_dir

    path = config_dir() / name
    if not path.is_file():
        raise DemoError(f'cannot find {name} (looked in {path.parent})')
    return path


def _yaml_params(path):
    import yaml

    with open(path) as fh:
        doc = yaml.safe_load(fh)
    for value in doc.values():
        if isinstance(value, dict) and 'ros__parameters' in value:
            return value['ros__parameters']
    return {}


# ---------------------------------------------------------------------------------------------
# the driver's own ROS side (one rclpy Context per DDS domain)
# ---------------------------------------------------------------------------------------------

class Link:
    """An rclpy Context on ``domain`` with the driver's node, spun in a thread.

    It watches ``control_surfaces/state`` (best effort: never slows the simulator; every sample is
    stamped, so what was lost is counted), keeps the latest ``/diagnostics`` and the latched trim,
    and pauses the simulator from the state callback as soon as the sim time reaches ``end_ns``.
    """

    def __init__(self, domain, record=False):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool

        self.rclpy = rclpy
        self.domain = domain
        self.ctx = rclpy.Context()
        # no rclpy signal handlers: Ctrl-C stays a KeyboardInterrupt of the driver, which stops the children
        rclpy.init(context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.name = f'flexgust_demo_d{domain}'  # one node per domain: distinct names for rosout
        self.node = rclpy.create_node(self.name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.end_ns = None
        self.samples = []  # (stamp_ns, positions) of control_surfaces/state
        self.first_wall = self.last_wall = None
        self.names = None
        self.trim = None
        self.diag = None  # (wall time, {key: value})
        self.pause_future = None
        self._SetBool = SetBool
        self._pause = self.node.create_client(SetBool, ifc.SRV_PAUSE.path())
        # best effort (never slows the simulator); the battery's recorder needs every step: reliable
        self.node.create_subscription(JointState, ifc.SURFACE_STATE.name, self._on_state,
                                      ifc.STATE_QOS.profile(depth=1000) if record
                                      else ifc.CONSUMER_QOS.profile(depth=100))
        self.node.create_subscription(JointState, ifc.SURFACE_TRIM.name, self._on_trim, ifc.LATCHED_QOS.profile())
        self.node.create_subscription(DiagnosticArray, ifc.DIAGNOSTICS.name, self._on_diag, ifc.STATE_QOS.profile())
        # the controller battery (``record``): wing/loads and gust/velocity of every step (stamped
        # clouds), subscribed reliably with a deep queue (a recorder that needs every sample:
        # docs/ros-interface.md#topics)
        self.loads, self.gusts, self.stations = [], [], None
        self._answer_pub = self._answer_sub = None
        self._relay_pub = self._relay_sub = None
        self._pending = None  # (stamp_ns, JointState) held until its step is recorded
        self._JointState = JointState
        if record:
            # (no odom subscription: the simulator takes a subscriber on odom for a controller)
            deep = ifc.STATE_QOS.profile(depth=1000)
            self.node.create_subscription(ifc.LOADS.type_class(), ifc.LOADS.name, self._on_loads, deep)
            self.node.create_subscription(ifc.GUST.type_class(), ifc.GUST.name, self._on_gust, deep)
        self._thread = threading.Thread(target=self._spin, name=f'rclpy domain {domain}', daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutting the context down ends the spin
            pass

    # callbacks (executor thread) --------------------------------------------------------------
    def _on_state(self, msg):
        t_ns = msg.header.stamp.sec * _NS + msg.header.stamp.nanosec
        now = time.monotonic()
        with self.lock:
            if self.end_ns is None:
                return
            if self.names is None:
                self.names = list(msg.name)
            self.samples.append((t_ns, tuple(msg.position)))
            if self.first_wall is None:
                self.first_wall = (now, t_ns)
            self.last_wall = (now, t_ns)
            if t_ns >= self.end_ns and self.pause_future is None:
                self.pause_future = self._pause.call_async(self._SetBool.Request(data=True))
        self._release()

    def _on_loads(self, msg):
        from .conversions import cloud_array, loads_from_cloud

        t_ns = msg.header.stamp.sec * _NS + msg.header.stamp.nanosec
        with self.lock:
            if self.stations is None:  # the station of each point: constant fields of the cloud
                pts = cloud_array(msg)
                self.stations = (np.column_stack([pts['node'], pts['side']]).astype(float), ['node', 'side'])
            if self.end_ns is not None:
                self.loads.append((t_ns, loads_from_cloud(msg)))
        self._release()

    def _on_gust(self, msg):
        from .conversions import GUST_QUANTITY, cloud_array

        t_ns = msg.header.stamp.sec * _NS + msg.header.stamp.nanosec
        with self.lock:
            if self.end_ns is not None:
                self.gusts.append((t_ns, cloud_array(msg)[GUST_QUANTITY].astype(float)))
        self._release()

    def _release(self):
        """Send the held answer once its step is recorded (state, loads and gust of every step up to
        its stamp): the simulator waits for it, so a recorder that falls behind loses nothing."""
        with self.lock:
            pending = self._pending
            if pending is None or self._forward_pub is None:
                return
            n = len(self.samples)
            if not (n and self.samples[-1][0] >= pending[0] and len(self.loads) >= n and len(self.gusts) >= n):
                return
            self._pending = None
        self._forward_pub.publish(pending[1])

    @property
    def _forward_pub(self):
        return self._answer_pub if self._answer_pub is not None else self._relay_pub

    def _hold(self, msg):
        with self.lock:
            self._pending = (msg.header.stamp.sec * _NS + msg.header.stamp.nanosec, msg)
        self._release()

    def _on_relay(self, msg):
        """Closed loop of the battery: the controller's answer (remapped to BATTERY_RELAY), forwarded."""
        self._hold(msg)

    def relay(self, on):
        """Forward the controller's commands from BATTERY_RELAY to the simulator (``on``), each once
        the step it answers is recorded; or stop."""
        if on and self._relay_pub is None:
            self._relay_pub = self.node.create_publisher(self._JointState, ifc.COMMAND.name, ifc.COMMAND_QOS.profile())
            self._relay_sub = self.node.create_subscription(self._JointState, ifc.BATTERY_RELAY.name, self._on_relay,
                                                            ifc.COMMAND_QOS.profile(depth=100))
        elif not on and self._relay_pub is not None:
            self.node.destroy_subscription(self._relay_sub)
            self.node.destroy_publisher(self._relay_pub)
            self._relay_pub = self._relay_sub = None
            self._pending = None

    def relaying(self):
        """The controller publishes to the relay and the relay is connected to the simulator."""
        return (self._relay_pub is not None and self._relay_pub.get_subscription_count() > 0
                and self._relay_sub.get_publisher_count() > 0)

    def _on_answer(self, msg):
        """Open loop of the battery: answer each state at once with an empty command stamped like it
        (a valid lockstep answer that changes nothing: the trim deflections stay)."""
        cmd = self._JointState()
        cmd.header.stamp = msg.header.stamp
        self._hold(cmd)

    def answering(self):
        """The trim answers are connected both ways to the simulator (odom in, commands out)."""
        return (self._answer_pub is not None and self._answer_pub.get_subscription_count() > 0
                and self._answer_sub.get_publisher_count() > 0)

    def answer_with_trim(self, on):
        """Be the lockstep's controller (``on``) or stop being one: a publisher on
        control_surfaces/command and a subscriber on odom that answers every state with trim."""
        from nav_msgs.msg import Odometry

        if on and self._answer_pub is None:
            self._answer_pub = self.node.create_publisher(self._JointState, ifc.COMMAND.name,
                                                          ifc.COMMAND_QOS.profile())
            self._answer_sub = self.node.create_subscription(Odometry, ifc.ODOM.name, self._on_answer,
                                                             ifc.CONSUMER_QOS.profile())
        elif not on and self._answer_pub is not None:
            self.node.destroy_subscription(self._answer_sub)
            self.node.destroy_publisher(self._answer_pub)
            self._answer_pub = self._answer_sub = None
            self._pending = None

    def _on_trim(self, msg):
        with self.lock:
            self.trim = dict(zip(msg.name, msg.position))

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name == ifc.DIAGNOSTIC_NAME:
                with self.lock:
                    self.diag = (time.monotonic(), {kv.key: kv.value for kv in s.values})

    # main thread ------------------------------------------------------------------------------
    def others(self):
        """Names of the nodes of other processes visible in this domain."""
        return [n for n in self.node.get_node_names() if n != self.name]

    def arm(self, end_ns):
        with self.lock:
            self.end_ns = int(end_ns)
            self.samples = []
            self.loads, self.gusts = [], []
            self._pending = None
            self.first_wall = self.last_wall = None
            self.pause_future = None

    def call(self, srv_type, name, request, timeout, alive):
        """A service call; ``alive()`` raises if a child died meanwhile.  Returns the response."""
        cli = self.node.create_client(srv_type, name)
        try:
            end = time.monotonic() + timeout
            while not cli.service_is_ready():
                alive()
                if time.monotonic() > end:
                    raise DemoError(f'service {name} is not available (domain {self.domain})')
                time.sleep(0.05)
            fut = cli.call_async(request)
            while not fut.done():
                alive()
                if time.monotonic() > end:
                    raise DemoError(f'service {name} did not answer within {timeout:g} s')
                time.sleep(0.02)
            res = fut.result()
            if res is None:
                raise DemoError(f'service {name} failed: {fut.exception()}')
            return res
        finally:
            self.node.destroy_client(cli)

    def pause_ready(self):
        return self._pause.service_is_ready()

    def close(self):
        try:
            self.executor.shutdown(timeout_sec=2.0)
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown(context=self.ctx)
            self._thread.join(timeout=3.0)


def pick_domains(n, say):
    """``n`` DDS domain ids: ``$FLEXGUST_DEMO_DOMAIN_ID`` and the next ones, or random ones in 1..100
    where no other ROS node answers within 0.5 s.  Returns ``[(domain, Link), ...]``."""
    given = os.environ.get(DOMAIN_ENV, '').strip()
    if given:
        try:
            first = int(given)
        except ValueError:
            raise DemoError(f'{DOMAIN_ENV}={given!r}: expected an integer') from None
        if not 0 <= first <= 232 - n:
            raise DemoError(f'{DOMAIN_ENV}={first}: expected 0..{232 - n} (run B uses the next id)')
        return [(d, Link(d)) for d in range(first, first + n)]
    rng = random.SystemRandom()
    chosen = []
    try:
        for _ in range(n):
            for attempt in range(6):
                d = rng.choice([d for d in range(1, 101) if d not in {c for c, _ in chosen}])
                link = Link(d)
                time.sleep(0.5)
                busy = link.others()
                if not busy or attempt == 5:
                    if busy:
                        say(f'note: DDS domain {d} already has nodes ({", ".join(busy)}); using it anyway')
                    chosen.append((d, link))
                    break
                link.close()
    except BaseException:
        for _, link in chosen:
            link.close()
        raise
    return chosen


# ---------------------------------------------------------------------------------------------
# one run: a simulator and a controller on a domain of their own
# ---------------------------------------------------------------------------------------------

def sim_params(opts, rrd):
    """The ``-p`` overrides of a run's simulator: lockstep, paused, the plant and seed of ``opts``,
    the recording to ``rrd`` (None: no recording)."""
    params = {'plant': getattr(opts, 'plant', 'linear'), 'time_mode': 'lockstep', 'gust.model': 'non_uniform',
              'gust.seed': int(opts.seed), 'start_paused': True, 'duration_s': 0.0, 'max_steps': 0,
              'rerun.mode': 'file' if rrd else 'off'}
    if rrd:
        params['rerun.path'] = str(rrd)
    if getattr(opts, 'config', None):
        params['aircraft_config'] = str(Path(opts.config).expanduser().resolve())
    return params


class Run:
    """A simulator node in lockstep on ``domain`` (started paused) and, optionally, a controller.

    ``sim_params`` override ``config/flexgust_node.yaml`` (lockstep, start paused, no end of its
    own: the driver pauses it at the end of a flight).  ``controller`` is None (no controller:
    :meth:`Link.answer_with_trim`, or :meth:`start_controller` later), ``(module, args)`` of a
    ``python -m`` node, or a whole command line (``argv``).  ``own_group``: the children in process
    groups of their own that die with the thread that started them (:class:`ChildNode`).
    """

    def __init__(self, key, title, domain, link, sim_params, controller, log_dir, echo, *, own_group=False,
                 cwd=None):
        self.key, self.title, self.domain, self.link = key, title, domain, link
        self.log_dir, self.echo, self.own_group, self.cwd = log_dir, echo, own_group, cwd
        params = {'time_mode': 'lockstep', 'start_paused': True, 'duration_s': 0.0, 'max_steps': 0,
                  'rerun.mode': 'off', **sim_params}
        self.env = ros_env(domain)
        self.children = []
        self.gla = None
        self.sim = self._start(f'sim {key}', 'flexgust_ros.ros.node',
                               ros_args(_config_file('flexgust_node.yaml'), params))
        if controller is not None:
            self.start_controller(controller)

    @classmethod
    def demo(cls, key, title, domain, link, enabled, rrd, opts, log_dir, echo):
        """A run of ``flexgust demo``: non-uniform turbulence of the demo's seed, the example controller
        (``enabled``), the rerun recording to ``rrd`` (None: none)."""
        run = cls(key, title, domain, link, sim_params(opts, rrd), ('flexgust_ros.ros.gla_controller',
                                                     ros_args(_config_file('gla_controller.yaml'),
                                                              {'enabled': bool(enabled)})), log_dir, echo)
        run.enabled, run.rrd = enabled, rrd
        return run

    def start_controller(self, controller):
        """Start the controller (``(module, args)`` or a command line); replaces a stopped one."""
        if isinstance(controller, tuple) and len(controller) == 2 and isinstance(controller[1], list):
            module, args = controller
            self.gla = self._start(f'gla {self.key}', module, args)
        else:
            self.gla = self._start(f'controller {self.key}', None, None, argv=list(controller))
        return self.gla

    def _start(self, name, module, args, argv=None):
        child = ChildNode(name, module, args, self.env, self.log_dir, echo=self.echo, argv=argv,
                          own_group=self.own_group, cwd=self.cwd)
        self.children.append(child)
        return child

    def alive(self):
        for c in self.children:
            rc = c.returncode()
            if rc is not None:
                raise DemoError(f'{c.name} ({c.what}) {_exit_text(rc)} during the {self.title} run', c)

    def ready(self):
        """The simulator serves its pause service and sent its trim; the controller publishes commands."""
        with self.link.lock:
            trim = self.link.trim is not None
        return (trim and self.link.pause_ready()
                and self.link.node.count_publishers(ifc.COMMAND.name) > 0)

    def fly(self, duration_s, deadline, say, rms=True):
        """Unpause, fly ``duration_s`` of sim time, pause; returns the run's numbers (with ``rms`` those
        of ``compute_rms``, which needs a stochastic gust)."""
        from std_srvs.srv import SetBool, Trigger

        link = self.link
        end_ns = int(round(duration_s * _NS))
        link.arm(end_ns)
        res = link.call(SetBool, ifc.SRV_PAUSE.path(), SetBool.Request(data=False), 30.0, self.alive)
        if not res.success:
            raise DemoError(f'{ifc.SRV_PAUSE.path()} false failed in the {self.title} run: {res.message}')
        wall0 = time.monotonic()
        marks = [duration_s * f for f in (0.25, 0.5, 0.75)]
        last_count, last_change = 0, wall0
        while True:
            self.alive()
            now = time.monotonic()
            if now > deadline:
                raise DemoError(f'wall timeout: the {self.title} run is at t = {self._t_s():.2f} s of '
                                f'{duration_s:g} s after {now - wall0:.0f} s')
            with link.lock:
                fut = link.pause_future
                count = len(link.samples)
                diag = link.diag
            if fut is not None and fut.done():
                break
            if diag is not None and diag[1].get('state') == 'failed':
                # the plant stopped (a nonlinear step out of the model's range, a Newton failure):
                # the node says why at once, so say that rather than wait for a stall
                raise DemoError(f'the {self.title} run stopped at t = {self._t_s():.2f} s: the simulator '
                                f'failed a step: {diag[1].get("failure", "?")}')
            if count != last_count:
                last_count, last_change = count, now
            elif now - last_change > STALL_S:
                raise DemoError(f'the {self.title} run stopped stepping at t = {self._t_s():.2f} s (no '
                                f'control_surfaces/state for {STALL_S:g} s; '
                                + ('is the controller connected?)' if not count else 'lockstep stalled)'))
            while marks and self._t_s() >= marks[0]:
                say(f'  t = {marks.pop(0):g} s of {duration_s:g} s ({now - wall0:.1f} s wall)')
            time.sleep(0.05)
        res = fut.result()
        if res is None or not res.success:
            raise DemoError(f'{ifc.SRV_PAUSE.path()} true failed in the {self.title} run: '
                            f'{getattr(res, "message", fut.exception())}')
        # wait until the stream is quiet (paused), then for a /diagnostics report made after that
        quiet_since = None
        end = time.monotonic() + 20.0
        while True:
            self.alive()
            with link.lock:
                last = link.last_wall[0]
            now = time.monotonic()
            if now - last > 0.5:
                quiet_since = now
                break
            if now > end:
                raise DemoError(f'the {self.title} run did not pause')
            time.sleep(0.05)
        end = time.monotonic() + 20.0
        while True:
            self.alive()
            with link.lock:
                diag = link.diag
            if diag is not None and diag[0] > quiet_since and diag[1].get('state') == 'paused':
                break
            if time.monotonic() > end:
                raise DemoError(f'no /diagnostics report of the paused simulator in the {self.title} run '
                                f'(last: {diag[1].get("state") if diag else None})')
            time.sleep(0.05)
        d = diag[1]
        if rms:
            name = ifc.SRV_COMPUTE_RMS.path()
            res = link.call(Trigger, name, Trigger.Request(), RMS_TIMEOUT_S, self.alive)
            try:
                doc = json.loads(res.message)
            except ValueError:
                raise DemoError(f'{name} answered something that is not JSON: {res.message[:200]!r}') from None
            if not res.success:
                raise DemoError(f'{name} failed in the {self.title} run: {doc.get("error", res.message)}')
            steps, t_s = int(doc['steps']), doc['t_s']
        else:
            doc = None
            steps, t_s = int(d['steps']), float(d['sim_time_s'])
        with link.lock:
            samples = list(link.samples)
            (w0, t0), (w1, t1) = link.first_wall, link.last_wall
            names, trim = link.names, dict(link.trim)
        dt_ns = int(round(t_s * _NS / steps))
        out = {
            'steps': steps,
            't_s': t_s,
            'dt_s': dt_ns / _NS,
            'wall_s': w1 - w0,
            'steps_per_s': (t1 - t0) / dt_ns / (w1 - w0) if w1 > w0 else None,
            'lockstep_timeouts': int(d.get('lockstep_timeouts', 0)),
            'lockstep_stamp_mismatch': int(d.get('lockstep_stamp_mismatch', 0)),
            'commands_accepted': int(d.get('commands.accepted', 0)),
            'commands_stale_fallback': int(d.get('commands.stale_fallback', 0)),
            'surface_state_samples': len(samples),
        }
        if doc is not None:
            out['compute_rms'] = doc
        out['flap'] = flap_cost(samples, names, trim, dt_ns, steps)
        return out

    def _t_s(self):
        with self.link.lock:
            return self.link.last_wall[1] / _NS if self.link.last_wall else 0.0

    def stop(self):
        """SIGINT to the simulator, then to the controller; both must exit with status 0."""
        bad = []
        for c in (self.sim, self.gla) if self.gla is not None else (self.sim,):
            rc = c.stop(timeout=STOP_TIMEOUT_S)
            if rc != 0:
                bad.append((c, rc))
        if bad:
            c, rc = bad[0]
            raise DemoError(f'{c.name} {_exit_text(rc)} after SIGINT (expected status 0)', c)

    def kill(self, timeout=10.0):
        """Stop every child (SIGINT, SIGKILL after ``timeout``), whatever state it is in."""
        for c in self.children:
            try:
                c.stop(timeout=timeout)
            except Exception:  # noqa: BLE001 - best effort in cleanup
                pass


def _exit_text(rc):
    if rc < 0:
        try:
            return f'was killed by {signal.Signals(-rc).name}'
        except ValueError:
            return f'was killed by signal {-rc}'
    return f'exited with status {rc}'


def flap_cost(samples, names, trim, dt_ns, steps, surface='flap_left_outer'):
    """Deflection statistics of ``surface`` from the received ``control_surfaces/state`` samples [deg]."""
    if not samples or names is None or surface not in names:
        return {'surface': surface, 'samples': len(samples), 'steps': steps}
    i = names.index(surface)
    t = np.array([s[0] for s in samples], dtype=np.int64)
    x = np.array([s[1][i] for s in samples])
    order = np.argsort(t, kind='stable')
    t, x = t[order], x[order]
    consecutive = np.diff(t) == dt_ns
    rate = np.diff(x)[consecutive] / (dt_ns / _NS)
    return {
        'surface': surface,
        'samples': int(t.size),
        'steps': steps,
        'rate_pairs': int(consecutive.sum()),
        'rms_about_mean_deg': math.degrees(float(x.std())),
        'rate_rms_deg_per_s': math.degrees(float(np.sqrt(np.mean(rate ** 2)))) if rate.size else None,
        'peak_from_trim_deg': math.degrees(float(np.abs(x - trim[surface]).max())) if surface in trim else None,
        'trim_deg': math.degrees(trim[surface]) if surface in trim else None,
    }


# ---------------------------------------------------------------------------------------------
# the demo
# ---------------------------------------------------------------------------------------------

def _rerun_command():
    exe = shutil.which('rerun')
    if exe:
        return 'rerun'
    venv = Path(sys.executable).parent / 'rerun'
    if venv.exists():
        try:
            return str(venv.relative_to(Path.cwd()))
        except ValueError:
            return str(venv)
    return 'rerun'


def _shown_path(p):
    try:
        return str(Path(p).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def run_demo(opts, say):
    """Run A (open loop) and run B (closed loop); returns the result document.  Raises DemoError.

    ``opts``: ``duration_s``, ``seed``, ``plant`` (default linear), ``rrd``, ``quiet_children``, ``config`` and
    ``wall_timeout_s`` [s], the limit of the whole demo, checked and resolved by the caller
    (:func:`flexgust_ros.cli.demo.run_cli`).
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # the driver's own contexts
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    wall0 = time.monotonic()
    wall_timeout_s = opts.wall_timeout_s
    deadline = wall0 + wall_timeout_s
    rrd = Path(opts.rrd).expanduser().resolve()
    rrd.parent.mkdir(parents=True, exist_ok=True)
    if rrd.exists():
        rrd.unlink()
    gla_params = _yaml_params(_config_file('gla_controller.yaml'))
    log_dir = Path(tempfile.mkdtemp(prefix='flexgust_demo_'))
    echo = None if opts.quiet_children else say
    runs = {}
    links = []
    ok = False
    try:
        (da, la), (db, lb) = pick_domains(2, say)
        links = [la, lb]
        say(f'DDS domains {da} (open loop) and {db} (closed loop), discovery on this machine only'
            + (f'; child logs in {log_dir} (kept if the demo fails)' if opts.quiet_children else ''))
        say(f'starting flexgust_sim ({getattr(opts, "plant", "linear")} plant) and flexgust_gla_controller for both '
            'runs (each simulator trims, linearizes and builds its integrator: 5-40 s) ...')
        runs['open'] = Run.demo('A', 'open-loop', da, la, False, None, opts, log_dir, echo)
        runs['closed'] = Run.demo('B', 'closed-loop', db, lb, True, rrd, opts, log_dir, echo)
        while not all(r.ready() for r in runs.values()):
            for r in runs.values():
                r.alive()
            if time.monotonic() > deadline:
                raise DemoError(f'wall timeout: the nodes were not ready after {wall_timeout_s:g} s')
            time.sleep(0.1)
        time.sleep(0.5)  # the latched trim reaches the controllers
        startup_s = time.monotonic() - wall0
        say(f'ready in {startup_s:.1f} s')
        results = {}
        for key, text in (('open', 'run A, open loop (controller enabled: false, it answers with trim)'),
                          ('closed', f'run B, closed loop (controller enabled: true), recording {_shown_path(rrd)}')):
            say(f'{text}: {opts.duration_s:g} s of flight in lockstep ...')
            r = runs[key]
            results[key] = res = r.fly(opts.duration_s, deadline, say)
            say(f'  {res["steps"]} steps (t = {res["t_s"]:g} s) in {res["wall_s"]:.1f} s wall: '
                f'{res["steps_per_s"]:.0f} steps/s, lockstep timeouts {res["lockstep_timeouts"]}')
            r.stop()
            r.alive = lambda: None  # stopped on purpose
        if not rrd.is_file():
            raise DemoError(f'the closed-loop simulator wrote no recording at {rrd}')
        ok = True
    except DemoError as exc:
        child = exc.args[1] if len(exc.args) > 1 else None
        if opts.quiet_children:
            for r in runs.values():
                for c in r.children:
                    if child is None or c is child:
                        print(f'--- last lines of {c.name} ({c.log_path}) ---\n{c.tail()}\n---', file=sys.stderr)
        raise DemoError(exc.args[0]) from None
    finally:
        for r in runs.values():
            r.kill()
        for link in links:
            link.close()
        if ok or not opts.quiet_children:  # kept (and named) when a quiet run failed
            shutil.rmtree(log_dir, ignore_errors=True)
    return _document(opts, results, startup_s, time.monotonic() - wall0, rrd, (da, db), gla_params)


def _document(opts, results, startup_s, wall_s, rrd, domains, gla_params):
    a, b = results['open'], results['closed']
    rms_a, rms_b = a['compute_rms'], b['compute_rms']
    by_alias = {e['alias']: name for name, e in rms_a['outputs'].items()}
    outputs = {}
    for alias, quantity in OUTPUTS:
        name = by_alias.get(alias)
        if name is None:
            continue
        ea, eb = rms_a['outputs'][name], rms_b['outputs'][name]
        pred = ea['predicted_rms']
        se = lambda e: e['ratio_standard_error'] * pred if e['ratio_standard_error'] is not None else None  # noqa: E731
        open_rms, closed_rms = ea['time_domain_rms'], eb['time_domain_rms']
        outputs[name] = {
            'alias': alias, 'quantity': quantity, 'unit': ea['unit'],
            'predicted_rms': pred, 'n0_hz': ea['n0_hz'],
            'open_loop_rms': open_rms, 'open_loop_rms_standard_error': se(ea),
            'ratio': ea['ratio'], 'ratio_standard_error': ea['ratio_standard_error'],
            'closed_loop_rms': closed_rms, 'closed_loop_rms_standard_error': se(eb),
            'reduction': (1.0 - closed_rms / open_rms) if open_rms else None,
        }
    return {
        'duration_s': opts.duration_s,
        'seed': opts.seed,
        'plant': getattr(opts, 'plant', 'linear'),
        'gust': rms_a['gust'],
        'dt_s': a['dt_s'],
        'domains': {'open_loop': domains[0], 'closed_loop': domains[1]},
        'startup_wall_s': startup_s,
        'total_wall_s': wall_s,
        'controller': {k: gla_params.get(k) for k in ('gain_rad_per_nm', 'lowpass_hz', 'mean_time_constant_s',
                                                      'authority_rad', 'inner_ratio', 'station')},
        'outputs': outputs,
        'open_loop': {k: v for k, v in a.items() if k != 'compute_rms'},
        'closed_loop': {k: v for k, v in b.items() if k != 'compute_rms'},
        'compute_rms': {'open_loop': rms_a, 'closed_loop': rms_b},
        'rrd': {'path': str(rrd), 'bytes': rrd.stat().st_size, 'open_with': f'{_rerun_command()} {_shown_path(rrd)}'},
        'rms_note': 'RMS about the record mean over the whole run from t = 0 (the node\'s compute_rms); '
                    'predicted = frequency domain (open loop, the linear model); reduction = 1 - closed / open',
    }


def rclpy_missing():
    """None, or one line saying why rclpy cannot be imported."""
    try:
        import rclpy  # noqa: F401
    except ImportError as exc:
        return f'rclpy is not importable ({exc}); run `make venv` (or use `flexgust demo --no-ros`)'
    return None
