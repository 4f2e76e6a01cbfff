"""Wall-clock statistics of the simulator node between two ``/diagnostics`` reports (plain Python)."""

from __future__ import annotations

import collections
import time

#: at most this many step periods are kept between two reports (bounded also with diagnostics off)
MAX_PERIODS = 100_000


class WindowStats:
    """Step times, step periods and lockstep waits since the last report.

    Attributes
    ----------
    wall0 : float
        [s] ``time.perf_counter()`` at the start of the window.
    t0_ns : int
        [ns] sim time at the start of the window.
    steps : int
    step_time_sum, step_time_max : float
        [s] wall time of the steps (commands, simulator, publishing).
    step_times : deque of float
        [s] the wall time of each step (for its p99).
    waits : int
        Lockstep waits that ended with an answer or a timeout.
    wait_sum, wait_max : float
        [s] their wall time.
    periods : deque of float
        [s] start-to-start periods of the steps (realtime mode).
    last_start : float or None
        [s] start of the last step in this window.
    """

    def __init__(self):
        self.reset(time.perf_counter(), 0)

    def reset(self, wall, t_ns, keep_last_start=False):
        """A new window from wall time ``wall`` [s] and sim time ``t_ns`` [ns]; with
        ``keep_last_start`` the period from the last step before it to the next one is still kept
        (a reset or retrim restarts the sim time, not the stream: its gap is a period of the stream)."""
        last = self.last_start if keep_last_start else None
        self.wall0 = wall
        self.t0_ns = t_ns
        self.steps = 0
        self.step_time_sum = 0.0
        self.step_time_max = 0.0
        self.step_times = collections.deque(maxlen=MAX_PERIODS)
        self.waits = 0
        self.wait_sum = 0.0
        self.wait_max = 0.0
        self.periods = collections.deque(maxlen=MAX_PERIODS)
        self.last_start = last

    def step_started(self, start, record_period):
        """A step starts at wall time ``start`` [s]; its period is kept when ``record_period``."""
        if record_period and self.last_start is not None:
            self.periods.append(start - self.last_start)
        self.last_start = start

    def step_done(self, seconds):
        """A step took ``seconds`` of wall time."""
        self.steps += 1
        self.step_time_sum += seconds
        self.step_time_max = max(self.step_time_max, seconds)
        self.step_times.append(seconds)

    def waited(self, seconds):
        """A lockstep wait of ``seconds`` [s] ended."""
        self.waits += 1
        self.wait_sum += seconds
        self.wait_max = max(self.wait_max, seconds)

    def values(self, now, t_ns, nominal_period_s=None):
        """The ``/diagnostics`` rates and times of this window at wall time ``now`` and sim time
        ``t_ns``; with ``nominal_period_s`` [s] also the p99 of |period - nominal| and the longest
        period (realtime)."""
        import numpy as np

        wall = now - self.wall0
        out = {
            'real_time_factor': (t_ns - self.t0_ns) / 1e9 / wall if wall > 0 else 0.0,
            'steps_per_s': self.steps / wall if wall > 0 else 0.0,
            'step_time_mean_ms': 1e3 * self.step_time_sum / self.steps if self.steps else 0.0,
            'step_time_p99_ms': 1e3 * float(np.percentile(np.array(self.step_times), 99)) if self.steps else 0.0,
            'step_time_max_ms': 1e3 * self.step_time_max,
        }
        if nominal_period_s is not None and len(self.periods) >= 2:
            periods = np.array(self.periods)
            out['step_period_jitter_p99_ms'] = 1e3 * float(np.percentile(np.abs(periods - nominal_period_s), 99))
            out['step_period_max_ms'] = 1e3 * float(periods.max())
        return out

    def lockstep_values(self):
        """The lockstep wait statistics of this window [ms]."""
        return {
            'lockstep_waits': self.waits,
            'lockstep_wait_mean_ms': 1e3 * self.wait_sum / self.waits if self.waits else 0.0,
            'lockstep_wait_max_ms': 1e3 * self.wait_max,
        }
