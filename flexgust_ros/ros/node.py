"""``flexgust_node``: the ROS 2 adapter around a :class:`flexgust_ros.simulation.Simulator`.

The node owns no physics.  It turns parameters (:mod:`.params`) into a simulator (:mod:`.build`; the
linear or the nonlinear plant, parameter ``plant``), steps it on a wall timer (``realtime``), as fast
as the executor allows (``fast``) or in lockstep with a controller (``lockstep``), publishes every
step's :class:`~flexgust_ros.simulation.Snapshot` through :mod:`.conversions` on the topics of
:mod:`.interface`, and validates and stores commands (:mod:`.commands`).  The node is the time
source: it publishes ``/clock`` and stamps every message with the simulation time (it keeps
``use_sim_time`` false itself).  docs/ros-interface.md documents the interface: topics
(docs/ros-interface.md#topics), the per-step order (docs/ros-interface.md#step-order), services
(docs/ros-interface.md#services), parameters (docs/ros-interface.md#parameters) and the lockstep
protocol (docs/ros-interface.md#lockstep-protocol).

Threads: everything runs on one ``SingleThreadedExecutor`` (measured with rclpy of Jazzy,
cross-process: the multi-threaded executor delivered under a third of a 300 Hz-2 kHz stream, the
single-threaded one all of it).  The slow jobs run outside it: ``compute_rms``'s frequency-domain
analysis and ``reset`` in a worker thread, ``retrim``'s trim + linearization + QZ in a spawned,
niced child process (those LAPACK calls hold the GIL for up to a second, which stalled the stream
when they ran in a thread).  Their services are coroutines in their own callback group that await
the worker, so the stream keeps going while they run.

A step that raises (a FlexgustError of the plant: the nonlinear plant's Newton iteration that does
not converge, a non-finite state, a strip beyond attached flow) stops the stepping: the last good
state, which the error carries, is published and recorded, ``/diagnostics`` reports ERROR with the
error's first line and time, the rerun recording is flushed and closed, and the node goes on
serving its services (``reset`` and ``retrim`` start again from the trim, without a recording).

Known limitations: the command queues keep the latest 10 messages (a flood drops the oldest);
after ``reset``/``retrim`` a rerun recording continues on the same timeline from t = 0; the markers
place the elastic shape at the reference node without the rigid attitude perturbation.
"""

from __future__ import annotations

import gc
import json
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from ..errors import FlexgustError
from . import conversions as cv
from . import interface as ifc
from .bag import check_bag_parameters, open_node_bag
from .build import BuildProcess, build_simulation
from .commands import WarnThrottle
from .diagnostics import Problems, level_and_message, state_text, status_values
from .lockstep import LOST, RELEASE, Lockstep
from .outputs import Outputs
from .params import AIRCRAFT_CONFIG, SimSettings, check_value, descriptor, load_base_aircraft, load_sensors, param_specs
from .rms import predict_rms, rms_document
from .session import SimSession
from .sink import open_sink
from .timing import WindowStats

#: [s] wall time the fast mode steps before it lets the executor process commands and services
FAST_TURN_S = 0.002
#: [s] throttle of the warnings about rejected or clamped commands and lockstep timeouts
WARN_THROTTLE_S = 2.0
#: the failure exit status of main() (bad aircraft file, parameter or trim)
EXIT_STARTUP_FAILED = 2

_NS = 1_000_000_000


class StartupError(FlexgustError):
    """The node cannot start (one line, shown by main)."""


def in_worker(wake, fn):
    """Run ``fn`` in a daemon thread; returns an rclpy Future the executor can await, done with
    ``(True, result)`` or ``(False, exception)``; ``wake`` (a guard condition) is triggered then so
    that the executor resumes the awaiting coroutine at once."""
    fut = Future()

    def run():
        try:
            fut.set_result((True, fn()))
        except Exception as exc:  # noqa: BLE001 - reported to the caller
            fut.set_result((False, exc))
        wake.trigger()

    threading.Thread(target=run, name='flexgust-worker', daemon=True).start()
    return fut


class FlexgustNode(Node):
    """The simulator node ``flexgust_sim`` (see the module docstring and docs/ros-interface.md)."""

    def __init__(self, **kwargs):
        super().__init__(ifc.SIM_NODE_NAME, **kwargs)
        self._t_start = time.perf_counter()
        self.finished = Future()
        self._specs = {}
        self._pending = set()
        self._base_aircraft = None
        self.add_on_set_parameters_callback(self._validate_parameters)
        self._declare_parameters()
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._time_mode = self._p('time_mode')
        self._dt_s = self._p('dt_s')
        self._dt_ns = int(round(self._dt_s * _NS))
        self._cache_live()
        settings = self._settings()
        try:  # a bad sensors file or bag path ends the start before the seconds of trimming
            sensors, sensors_path = load_sensors(self._p('sensors.file'))
            check_bag_parameters(self._p('bag.path'), self._p('bag.topics'))
        except FlexgustError as exc:
            raise StartupError(str(exc)) from None
        self.get_logger().info(
            f'aircraft {self._base_aircraft.name!r} from {settings.aircraft_path}; {settings.plant} plant; centre pod '
            f'{settings.center_pod_kg:g} kg, airspeed {settings.airspeed_mps:g} m/s; trimming ...')
        try:
            built = build_simulation(settings, self._base_aircraft)
        except FlexgustError as exc:
            raise StartupError(str(exc)) from None
        for line in built.log:
            self.get_logger().info(line)
        self._throttle = WarnThrottle(WARN_THROTTLE_S)
        self._session = SimSession(built, self._p('surfaces'), (ifc.COMMAND.name, ifc.COMMANDS.name, ifc.THRUST.name),
                                   self._warn, self._on_sink_error)
        try:
            self._session.set_sensors(sensors)
        except FlexgustError as exc:
            raise StartupError(str(exc)) from None
        if sensors is not None:
            lay = self._session.sensors.layout
            self.get_logger().info(f'sensors from {sensors_path}: {", ".join(lay.imu_labels)} every {lay.imu_steps} '
                                   f'steps, wing/strain ({", ".join(lay.strain_labels)}) every {lay.strain_steps}; '
                                   f'noise {"on" if sensors.noise else "off"}')
        self._paused = bool(self._p('start_paused'))
        self._busy = None  # 'resetting' | None: stepping suspended while a worker owns the simulator
        self._retrim_running = False
        self._builder = BuildProcess()
        self._lockstep = Lockstep(self._session.cmd.counts)
        self._prediction = None  # (Built, future)
        self._problems = Problems()
        self._window = WindowStats()
        try:  # now with the sensor topics, which the built simulator names
            self._bag = open_node_bag(self._p('bag.path'), self._p('bag.topics'),
                                      None if sensors is None else self._session.sensors.layout, self.get_name(),
                                      self.get_namespace(), self._dt_ns, self._on_bag_error)
        except FlexgustError as exc:
            raise StartupError(str(exc)) from None
        try:
            self._session.sink = open_sink(self._p('rerun.mode'), self._p('rerun.path'), self._p('rerun.url'),
                                           self._sim, self.get_logger())
            self._create_interfaces()
            self._out.static(self._sim.description, 0)
        except BaseException:
            if self._bag is not None:
                self._bag.abort()  # the node does not start: no half-written bag
            raise
        if self._bag is not None:
            self.get_logger().info(f'recording {len(self._bag.topics)} topics into the bag {self._bag.writer.path}')
        self._log_ready()
        if not self._paused:
            self._kick()

    # -------------------------------------------------------------- parameters
    def _declare_parameters(self):
        self.declare_parameter(AIRCRAFT_CONFIG.name, AIRCRAFT_CONFIG.default, descriptor(AIRCRAFT_CONFIG))
        try:
            self._base_aircraft, self._aircraft_path = load_base_aircraft(self._p(AIRCRAFT_CONFIG.name))
        except FlexgustError as exc:
            raise StartupError(str(exc)) from None
        specs = param_specs(self._base_aircraft.center_pod_mass_kg, self._base_aircraft.flight.airspeed_m_per_s)
        self._specs = {s.name: s for s in specs}
        for s in specs:
            self.declare_parameter(s.name, s.default, descriptor(s))

    def _p(self, name):
        return self.get_parameter(name).value

    def _validate_parameters(self, params):
        """on-set callback: choices and cross-checks the descriptors cannot express."""
        surfaces = None if self._base_aircraft is None else [s.name for s in self._base_aircraft.control_surfaces]
        for prm in params:
            reason = check_value(prm.name, prm.value, self._specs.get(prm.name), surfaces)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        """post-set callback: live parameters act now, 'retrim' ones wait for the retrim service."""
        if not hasattr(self, '_sim'):
            return  # still declaring
        self._cache_live()
        for prm in params:
            spec = self._specs.get(prm.name)
            if spec is None:
                continue
            if spec.kind == 'retrim':
                self._pending.add(prm.name)
                self.get_logger().info(f'{prm.name} = {prm.value!r}: takes effect at the next retrim')
            elif prm.name == 'real_time_factor' and self._time_mode == 'realtime':
                self._step_timer.timer_period_ns = int(self._dt_ns / prm.value)
            elif prm.name == 'lockstep_timeout_s' and self._time_mode == 'lockstep':
                self._timeout_timer.timer_period_ns = int(prm.value * _NS)
            elif prm.name in ('markers_rate_hz', 'diagnostics_rate_hz'):
                self._make_rate_timers()

    def _cache_live(self):
        """Per-step parameters read once per set, not once per step."""
        self._live = {'command_timeout_ns': int(self._p('command_timeout_s') * _NS),
                      'max_steps': self._p('max_steps'), 'duration_s': self._p('duration_s'),
                      'thrust_max_n': self._p('thrust_max_n')}

    def _settings(self):
        return SimSettings.from_parameters(self._aircraft_path, self._p)

    # -------------------------------------------------------------- setup
    @property
    def _sim(self):
        return self._session.sim

    def _previews(self):
        """The simulator previews the gust (gust/preview is published)."""
        return self._session.built.settings.preview_time_s > 0

    def _create_interfaces(self):
        self._out = Outputs(self, self._sim.description, self._previews(), bag=self._bag)
        if self._session.sensors is not None:
            self._out.sensors(self._session.sensors.layout)
        for topic, cb in ((ifc.COMMAND, self._on_command), (ifc.COMMANDS, self._on_commands),
                          (ifc.THRUST, self._on_thrust)):
            self.create_subscription(topic.type_class(), topic.name, self._recorded(topic, cb), topic.qos.profile())
        slow = ReentrantCallbackGroup()  # coroutine services: await workers without blocking the stream
        for srv, cb, group in ((ifc.SRV_COMPUTE_RMS, self._on_compute_rms, slow), (ifc.SRV_RESET, self._on_reset, slow),
                               (ifc.SRV_RETRIM, self._on_retrim, slow), (ifc.SRV_PAUSE, self._on_pause, None)):
            self.create_service(srv.type_class(), srv.name, cb, callback_group=group)
        self._wake = self.create_guard_condition(lambda: None, callback_group=MutuallyExclusiveCallbackGroup())
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._step_timer = self._timeout_timer = self._connect_timer = None
        if self._time_mode == 'realtime':
            self._step_timer = self.create_timer(self._dt_s / self._p('real_time_factor'), self._on_step_timer,
                                                 clock=self._steady, autostart=False)
        elif self._time_mode == 'fast':
            self._fast_gc = self.create_guard_condition(self._on_fast)
        else:
            self._timeout_timer = self.create_timer(self._p('lockstep_timeout_s'), self._on_lockstep_timeout,
                                                    clock=self._steady, autostart=False)
            self._connect_timer = self.create_timer(0.05, self._on_connect_poll, clock=self._steady, autostart=False)
        self._markers_timer = self._diag_timer = None
        self._make_rate_timers()

    def _make_rate_timers(self):
        for t in (self._markers_timer, self._diag_timer):
            if t is not None:
                self.destroy_timer(t)
        self._markers_timer = self._diag_timer = None
        mr, dr = self._p('markers_rate_hz'), self._p('diagnostics_rate_hz')
        if mr > 0:
            self._markers_timer = self.create_timer(1.0 / mr, self._on_markers, clock=self._steady)
        if dr > 0:
            self._diag_timer = self.create_timer(1.0 / dr, self._on_diagnostics, clock=self._steady)

    def _log_ready(self):
        s = self._settings()
        self.get_logger().info(
            f'ready in {time.perf_counter() - self._t_start:.1f} s: {s.plant} plant, time_mode {self._time_mode}, '
            f'dt {self._dt_s:g} s'
            + (f', real-time factor {self._p("real_time_factor"):g}' if self._time_mode == 'realtime' else '')
            + f', gust {s.gust_model}, surfaces {", ".join(self._sim.description.surface_names)}'
            + (', paused' if self._paused else ''))

    # -------------------------------------------------------------- stepping
    def _can_step(self):
        return (not self._paused and self._busy is None and self._session.failure is None
                and not self.finished.done())

    def _kick(self):
        """Start (or resume) stepping in the current time mode."""
        if not self._can_step():
            return
        if self._time_mode == 'realtime':
            self._step_timer.reset()
        elif self._time_mode == 'fast':
            self._fast_gc.trigger()
        elif not self._lockstep.started:
            self._lockstep.wait_for_controller()
            self._connect_timer.reset()
        elif self._lockstep.await_ns is not None:
            if self._lockstep.answered:
                self._lockstep_release()
            else:
                self._timeout_timer.reset()

    def _halt(self):
        for t in (self._step_timer, self._timeout_timer, self._connect_timer):
            if t is not None:
                t.cancel()

    def _advance(self):
        """One step: commands -> simulator (-> rerun) -> messages."""
        start = time.perf_counter()
        self._window.step_started(start, self._time_mode == 'realtime')
        snap, t_ns = self._session.step(self._live['command_timeout_ns'])
        if snap is not None:
            self._out.step(snap, t_ns)
            if self._session.sensors is not None:
                self._out.sensor_step(self._session.sensor_sample, t_ns)
        self._window.step_done(time.perf_counter() - start)
        if self._session.failure is not None:
            self._fail()
        elif self._reached_end():
            self._finish()

    def _fail(self):
        """A step raised: stop stepping (the last good state is published), report ERROR at once,
        flush and close the recording; the services go on (reset and retrim start again)."""
        self._halt()
        failure = self._session.failure
        self.get_logger().error(
            f'stepping stopped: {failure.text()}' + ('' if failure.published else ' (the error carried no state to '
                                                      'publish)') + '; reset or retrim to start again from the trim')
        if self._session.sink is not None:
            self._session.close_sink()
            self.get_logger().info(f'rerun recording flushed and closed at t = {failure.time_s:.6g} s')
        if self._diag_timer is not None:
            self._on_diagnostics()

    def _on_sink_error(self, exc):
        self.get_logger().error(f'rerun recording stopped: {exc}')

    def _on_bag_error(self, exc):
        self.get_logger().error(f'bag recording stopped: {exc} ({self._bag.writer.path} is finished at shutdown as '
                                'far as it was written)')

    def _reached_end(self):
        n, d, k = self._live['max_steps'], self._live['duration_s'], self._session.k
        return (n > 0 and k >= n) or (d > 0 and k * self._dt_s >= d - 1e-9 * self._dt_s)

    def _finish(self):
        self._halt()
        if not self.finished.done():
            k = self._session.k
            self.get_logger().info(f'finished after {k} steps (t = {k * self._dt_s:.6g} s)')
            self.finished.set_result(k)

    def _on_step_timer(self):
        if self._can_step():
            self._advance()

    def _on_fast(self):
        """Fast mode: steps for up to FAST_TURN_S of wall time, then hands the executor a turn
        (commands, services, timers) and is called again through its guard condition."""
        end = time.perf_counter() + FAST_TURN_S
        while self._can_step():
            self._advance()
            if time.perf_counter() >= end:
                break
        if self._can_step():
            self._fast_gc.trigger()

    # lockstep ---------------------------------------------------------
    def _controller_connected(self):
        """A controller: a publisher on the command topic and a subscriber on odom."""
        return self.count_publishers(ifc.COMMAND.name) > 0 and self._out.odom_subscribers() > 0

    def _on_connect_poll(self):
        """Lockstep: wait for a controller (before the first step and after a reset or retrim)."""
        if not self._can_step():
            self._connect_timer.cancel()
            return
        if self._lockstep.poll(self._controller_connected(), time.perf_counter()):
            self._connect_timer.cancel()
            self.get_logger().info('lockstep: controller connected, ' + ('resuming' if self._session.k else 'starting'))
            self._lockstep_step()

    def _lockstep_step(self):
        self._advance()
        if self.finished.done() or self._session.failure is not None:
            return
        self._lockstep.stepped(self._session.t_ns - self._dt_ns, time.perf_counter())
        if self._can_step():
            self._timeout_timer.reset()

    def _lockstep_release(self):
        self._window.waited(self._lockstep.release(time.perf_counter()))
        self._timeout_timer.cancel()
        self._lockstep_step()

    def _on_lockstep_timeout(self):
        self._timeout_timer.cancel()
        awaited = self._lockstep.await_ns
        if awaited is None or not self._can_step():
            return
        if self._lockstep.timeout(self._controller_connected()) == LOST:
            self.get_logger().warning(f'lockstep: the controller is gone (no publisher on {ifc.COMMAND.name} or no '
                                      f'subscriber on {ifc.ODOM.name}) at t = {awaited / _NS:.6f} s; waiting for a '
                                      'controller')
            self._kick()  # -> the connect poll
            return
        self._warn(('lockstep', 'timeout'), f'lockstep: no command stamped t = {awaited / _NS:.6f} s within '
                   f'{self._p("lockstep_timeout_s"):g} s; stepping with the last command held')
        self._lockstep_release()

    # -------------------------------------------------------------- commands
    def _warn(self, key, text):
        """A warning, throttled per ``key`` to one per WARN_THROTTLE_S."""
        suppressed = self._throttle(key)
        if suppressed is not None:
            self.get_logger().warning(text + (f' ({suppressed} more like it not shown)' if suppressed else ''))

    def _recorded(self, topic, callback):
        """``callback`` of a subscription to ``topic``, after the bag (if any) has recorded the message."""
        def on_message(msg):
            if self._bag is not None:
                self._bag.record(topic, msg, self._session.t_ns)
            callback(msg)
        return on_message

    def _on_command(self, msg):
        if not self._session.input.joint(msg, self._session.t_ns):
            return
        # the awaited answer releases the step (while paused it is kept for the resume)
        if (self._lockstep.await_ns is not None
                and self._lockstep.answer(cv.stamp_ns(msg.header.stamp), self._can_step()) == RELEASE):
            self._lockstep_release()

    def _on_commands(self, msg):
        self._session.input.array(msg, self._session.t_ns)

    def _on_thrust(self, msg):
        self._session.input.thrust(msg, self._session.t_ns, self._live['thrust_max_n'])

    # -------------------------------------------------------------- wall-rate outputs
    def _on_markers(self):
        snap = self._session.last_snap
        if snap is None or self._busy is not None:
            return
        self._out.markers(self._sim.shape_m(), snap, self._session.t_ns)  # shape_m(): after the last step

    def diagnostics_values(self):
        """The key/values of the ``/diagnostics`` status (docs/ros-interface.md#diagnostics)."""
        return status_values(
            state=state_text(finished=self.finished.done(), busy=self._busy, paused=self._paused,
                             waiting=self._time_mode == 'lockstep' and not self._lockstep.started,
                             failed=self._session.failure is not None),
            time_mode=self._time_mode, steps=self._session.k, t_ns=self._session.t_ns,
            window=self._window, now=time.perf_counter(), counts=self._session.cmd.counts,
            nominal_period_s=self._dt_s / self._p('real_time_factor') if self._time_mode == 'realtime' else None,
            stability=self._sim.description.stability, pending=self._pending,
            plant=self._sim.description.plant.value, failure=self._session.failure)

    def _on_diagnostics(self):
        values = self.diagnostics_values()
        level, message = level_and_message(self._sim.description.stability.stable,
                                           self._problems.since_last(self._session.cmd.counts), values['state'],
                                           self._session.failure)
        self._out.diagnostics(self._session.t_ns, level, message, self._base_aircraft.name, values)
        self._window.reset(time.perf_counter(), self._session.t_ns)

    # -------------------------------------------------------------- services
    def _on_pause(self, request, response):
        self._paused = bool(request.data)
        if self._paused:
            self._halt()
        else:
            self._kick()
        failure = self._session.failure
        if failure is not None and not self._paused:
            response.success = False
            response.message = f'stepping stopped: {failure.text()}; reset or retrim to start again'
            return response
        response.success = True
        response.message = f'{"paused" if self._paused else "running"} at t = {self._session.k * self._dt_s:.6g} s'
        return response

    async def _on_compute_rms(self, request, response):
        built = self._session.built
        settings = built.settings
        if self._prediction is None or self._prediction[0] is not built:
            self._prediction = (built, in_worker(self._wake, lambda: predict_rms(built.sim, settings)))
        prediction = await self._prediction[1]
        k = self._session.k
        header = {'t_s': k * self._dt_s, 'steps': k, 'gust': settings.gust_json(),
                  'center_pod_kg': settings.center_pod_kg, 'airspeed_mps': settings.airspeed_mps,
                  'pending_retrim': sorted(self._pending)}
        response.success, doc = rms_document(header, prediction, self._session.rms, built.sim.description.stability)
        response.message = json.dumps(doc)
        return response

    def _refused_busy(self, response):
        """The response of a reset/retrim asked while one is running (None when free)."""
        if self._busy is None and not self._retrim_running:
            return None
        response.success = False
        response.message = f'busy ({self._busy or "retrim"})'
        return response

    async def _on_reset(self, request, response):
        if self._refused_busy(response):
            return response
        self._busy = 'resetting'
        self._halt()
        ok, result = await in_worker(self._wake, self._sim.reset)
        self._note_restart()
        self._restart_time()
        self._busy = None
        self._kick()
        response.success = bool(ok)
        response.message = 'reset to trim at t = 0' if ok else f'reset failed: {result}'
        return response

    async def _on_retrim(self, request, response):
        if self._refused_busy(response):
            return response
        settings, previous, base = self._settings(), self._session.built, self._base_aircraft
        self._retrim_running = True
        self.get_logger().info(f'retrim: centre pod {settings.center_pod_kg:g} kg, airspeed '
                               f'{settings.airspeed_mps:g} m/s, gust {settings.gust_json()} ...')
        try:
            ok, result = await in_worker(self._wake, lambda: self._builder.run(settings, base, previous))
        finally:
            self._retrim_running = False
        if not ok:
            response.success = False
            response.message = f'retrim failed, the previous trim is kept: {result}'
            self.get_logger().error(response.message)
            return response
        for line in result.log:
            self.get_logger().info(line)
        self._halt()
        self._pending.clear()
        self._note_restart()
        self._session.adopt(result, self._p('rerun.mode'))
        self._out.set_preview(self._previews())
        if self._session.sensors is not None:
            self._out.sensors(self._session.sensors.layout)
        self._restart_time()
        self._out.static(self._sim.description, 0)
        self._kick()
        response.success = True
        response.message = ' | '.join(result.log)
        return response

    def _note_restart(self):
        """Before a reset or retrim: say that a failed run starts again, and without a recording."""
        failure = self._session.failure
        if failure is not None:
            self.get_logger().info(f'starting again from the trim after the failure at t = {failure.time_s:.6g} s'
                                   + ('' if self._session.sink is not None or self._p('rerun.mode') in ('off', False)
                                      else '; the rerun recording was closed at the failure: this run is not '
                                      'recorded'))

    def _restart_time(self):
        """Back to t = 0 (a backward jump of /clock) with trim commands and fresh statistics."""
        self._session.restart()
        self._lockstep.restart()
        self._window.reset(time.perf_counter(), 0, keep_last_start=True)
        if self._bag is not None:
            self._bag.restart()
        if not self.finished.done():
            self._out.clock(0)

    # -------------------------------------------------------------- shutdown
    def close(self):
        """Flush the recordings (rerun, bag) and end a running retrim process (called by main in
        ``finally``, also after SIGINT/SIGTERM)."""
        self._halt()
        self._builder.terminate()
        try:
            self._session.close_sink()
        finally:
            if self._bag is not None:
                bag, self._bag = self._bag, None
                self._out.bag = None
                bag.close()
                self.get_logger().info(f'bag closed: {bag.writer.message_count} messages in {bag.writer.path}')


def main(args=None):
    """Console script ``flexgust_node``: ``flexgust_node --ros-args --params-file config/flexgust_node.yaml``."""
    rclpy.init(args=args)
    sys.setswitchinterval(0.001)  # bound the GIL hand-over latency while a worker thread computes
    node = None
    status = 0
    try:
        node = FlexgustNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # the start-up's objects (model, modal matrices, interfaces) out of the cyclic collector's
        # sight: its full passes over them were pauses of milliseconds in the stepping loop
        gc.collect()
        gc.freeze()
        # spin_once in a loop, not spin_until_future_complete: in rclpy 7.1 that adds a done
        # callback to the future on every executor turn, so memory grows until the future is done
        # (25 MB per 100 000 turns measured)
        node.finished.add_done_callback(lambda _: executor.wake())
        while rclpy.ok() and not node.finished.done():
            executor.spin_once()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except FlexgustError as exc:  # StartupError included
        rclpy.logging.get_logger(ifc.SIM_NODE_NAME).fatal('cannot start: ' + ' '.join(str(exc).split()))
        status = EXIT_STARTUP_FAILED
    except (rclpy.exceptions.InvalidParameterValueException, rclpy.exceptions.InvalidParameterTypeException,
            rclpy.exceptions.ParameterException) as exc:
        rclpy.logging.get_logger(ifc.SIM_NODE_NAME).fatal('cannot start: bad parameter: ' + ' '.join(str(exc).split()))
        status = EXIT_STARTUP_FAILED
    except Exception:  # noqa: BLE001
        # a SIGINT/SIGTERM shuts the context down; a callback already under way then fails to
        # publish ("publisher's context is invalid"): that is the shutdown, not an error
        if rclpy.ok() or node is None:
            raise
    finally:
        if node is not None:
            try:
                node.close()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
