"""The simulator of ``flexgust_sim`` and what goes with it, without ROS: the commands it is given,
the step counter (the node's sim time), the time-domain RMS of ``compute_rms``, the rerun sink and
the failure of a step.

:class:`SimSession` is the part of the node that steps; the node (:mod:`.node`) decides *when*
(timers, lockstep) and publishes what a step returns.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import FlexgustError
from .commands import CommandInput, CommandState
from .rms import TimeDomainRms
from .sink import close_sink, renew_sink

_NS = 1_000_000_000


@dataclasses.dataclass(frozen=True)
class StepFailure:
    """A step of the simulator that raised: the stepping stops at the last good state.

    Attributes
    ----------
    kind : str
        The error's class (``OutOfRangeError``, ``NewtonConvergenceError``, ...).
    first_line : str
        The first line of its message.
    time_s : float
        [s] sim time of the last good state (the start of the step that failed).
    published : bool
        The last good state was published and recorded (the error carried its snapshot).
    """

    kind: str
    first_line: str
    time_s: float
    published: bool

    @classmethod
    def of(cls, exc, time_s, published):
        """From the error ``exc`` raised by the step that started at ``time_s`` [s]; the error's own
        ``time_s`` attribute, when it has a finite one, is taken instead."""
        t = getattr(exc, 'time_s', None)
        t = float(t) if isinstance(t, (int, float)) and math.isfinite(t) else float(time_s)
        lines = str(exc).strip().splitlines()
        return cls(type(exc).__name__, lines[0] if lines else type(exc).__name__, t, bool(published))

    def text(self):
        """One line for the log and ``/diagnostics``."""
        return f'{self.kind} in the step from t = {self.time_s:.6g} s: {self.first_line}'


class SimSession:
    """One simulator (a :class:`~.build.Built`) stepped with the latest valid commands.

    Parameters
    ----------
    built : Built
    surfaces : sequence of str
        Order of the values of ``control_surfaces/commands`` (empty: every surface in
        aircraft-file order).
    topics : (str, str, str)
        Names of the joint, array and thrust command topics (for the warnings).
    warn : callable(key, text)
        Warnings about refused or clamped commands (:class:`~.commands.CommandInput`).
    on_sink_error : callable(Exception)
        Called when the rerun sink fails; the recording then stops, the simulation goes on.

    Attributes
    ----------
    k : int
        Index of the next step; the sim time of the next published state is ``k dt``.
    cmd : CommandState
    input : CommandInput
    rms : TimeDomainRms
    sink : RerunSink or None
    last_snap : Snapshot or None
        The snapshot of the last step (None before the first one).
    failure : StepFailure or None
        Why the stepping stopped (a step raised a FlexgustError); None while it can go on.
    """

    def __init__(self, built, surfaces, topics, warn, on_sink_error):
        self.built = built
        self.sim = built.sim
        d = self.sim.description
        self.dt_ns = int(round(d.dt_s * _NS))
        index_of = {n: i for i, n in enumerate(d.surface_names)}
        order = [n for n in surfaces if n]
        array_order = np.array([index_of[n] for n in order] if order else range(len(d.surface_names)), dtype=int)
        self.cmd = CommandState(d.trim.controls_rad, d.trim.thrust_n, d.deflection_limit_rad)
        self.input = CommandInput(self.cmd, index_of, array_order, len(d.motor_names), topics, warn)
        self.rms = TimeDomainRms(self.sim)
        self.sink = None
        self._on_sink_error = on_sink_error
        self.k = 0
        self.last_snap = None
        self.failure = None
        self.sensor_settings = None
        self.sensors = None  # SensorModel with a sensors file
        self.sensor_sample = None  # what the sensors publish at the last step
        self._deflection_version = None  # None: command the simulator at its first step
        self._thrust_version = self.cmd.thrust_version

    @property
    def t_ns(self):
        """[ns] sim time of the next step's state."""
        return self.k * self.dt_ns

    def step(self, command_timeout_ns):
        """Command the simulator (only when a command changed), step it, record the snapshot in
        the RMS statistics and the sink; returns ``(snapshot, t_ns)`` of the state to publish.

        When the step raises a FlexgustError, :attr:`failure` is set and the snapshot the error
        carries (``error.snapshot``: the last good state, at the start of the failed step) is
        recorded and returned like any other; ``(None, t_ns)`` when it carries none.  The caller
        must not step again until :meth:`restart`.
        """
        sim = self.sim
        t_ns = self.k * self.dt_ns
        deflection, thrust = self.cmd.effective(t_ns, command_timeout_ns)
        if self._deflection_version != self.cmd.deflection_version:  # (validation and copy: ~12 us)
            sim.command(deflection)
            self._deflection_version = self.cmd.deflection_version
        if self._thrust_version != self.cmd.thrust_version:
            sim.thrust_n = thrust.copy()  # the simulator's settable per-motor thrust [N]
            self._thrust_version = self.cmd.thrust_version
        try:
            snap = sim.step()
        except FlexgustError as exc:
            snap = getattr(exc, 'snapshot', None)
            self.failure = StepFailure.of(exc, t_ns / _NS, snap is not None)
            if snap is None:
                return None, t_ns
        self.last_snap = snap
        if self.sensors is not None:
            self.sensor_sample = self.sensors.update(snap, self.k)
        # recorded before it is published: a shutdown (SIGINT/SIGTERM) that makes a publish fail
        # mid-step must not leave a published step missing from the recording
        self.rms.add(snap)
        if self.sink is not None:
            try:
                self.sink.log_snapshot(snap)
            except Exception as exc:  # noqa: BLE001 - the recording stops, the simulation goes on
                self._on_sink_error(exc)
                self.close_sink()
        self.k += 1
        return snap, t_ns

    def set_sensors(self, settings):
        """Sensors of ``settings`` (SensorSettings or None) on the current simulator, seeded from its gust
        seed; ConfigError when they do not fit it (a station it lacks, a rate that does not divide the step's)."""
        from ..simulation.sensors import SensorModel, sensor_generators

        self.sensor_settings = settings
        self.sensors = None if settings is None else SensorModel(
            self.sim.description, settings, sensor_generators(self.sim.turbulence_settings.seed))

    def restart(self):
        """Back to t = 0 with trim commands and fresh statistics (the simulator itself is reset by
        its own ``reset``); the sensors restart from the seed."""
        from ..simulation.sensors import sensor_generators

        self.k = 0
        self.cmd.reset()
        self.rms.reset()
        self.last_snap = None
        self.failure = None
        self.sensor_sample = None
        if self.sensors is not None:
            self.sensors.reset(sensor_generators(self.sim.turbulence_settings.seed))

    def adopt(self, built, rerun_mode):
        """Continue with a new simulator (a retrim): trim commands of its trim, fresh statistics,
        a sink for it on the same recording, t = 0."""
        self.built = built
        self.sim = built.sim
        d = self.sim.description
        self._deflection_version = None
        self.cmd.reset(d.trim.controls_rad, d.trim.thrust_n)
        self.cmd.limit_rad = d.deflection_limit_rad
        self.rms = TimeDomainRms(self.sim)
        self.set_sensors(self.sensor_settings)
        self.restart()
        if self.sink is not None:
            try:
                self.sink = renew_sink(self.sink, self.sim, rerun_mode)
            except Exception as exc:  # noqa: BLE001
                self.sink = None
                self._on_sink_error(exc)

    def close_sink(self):
        """Flush and close the recording (idempotent)."""
        sink, self.sink = self.sink, None
        if sink is not None:
            close_sink(sink)
