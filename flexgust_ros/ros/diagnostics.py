"""The ``/diagnostics`` status of ``flexgust_sim``: its key/values, level and message (plain Python;
:func:`flexgust_ros.ros.conversions.diagnostic_array_msg` makes the message).

docs/ros-interface.md#diagnostics lists the keys.
"""

from __future__ import annotations

import collections

#: the command counters reported as ``commands.<key>``
COMMAND_COUNTERS = ('accepted', 'clamped', 'not_finite', 'unknown_name', 'duplicate_name', 'wrong_length',
                    'stale_fallback', 'thrust_accepted', 'thrust_clamped', 'thrust_not_finite', 'thrust_wrong_length',
                    'thrust_stale_fallback')
#: the counters whose growth since the last report makes the report a warning
PROBLEM_COUNTERS = ('not_finite', 'unknown_name', 'duplicate_name', 'wrong_length', 'lockstep_timeout',
                    'thrust_not_finite', 'thrust_wrong_length')
#: the status levels (``diagnostic_msgs/DiagnosticStatus`` OK, WARN, ERROR)
OK, WARN, ERROR = 'ok', 'warn', 'error'


def state_text(*, finished, busy, paused, waiting, failed=False):
    """The ``state`` of the status: ``finished``, the ``busy`` job (``resetting``), ``failed`` (a step
    raised: stepping stopped), ``paused``, ``waiting for controller`` (lockstep without a controller)
    or ``running``, in that precedence."""
    if finished:
        return 'finished'
    if busy is not None:
        return busy
    if failed:
        return 'failed'
    if paused:
        return 'paused'
    return 'waiting for controller' if waiting else 'running'


def status_values(*, state, time_mode, steps, t_ns, window, now, nominal_period_s, counts, stability, pending,
                  plant='linear', failure=None):
    """The key/values of the status.

    Parameters
    ----------
    state : str
        ``running``, ``paused``, ``waiting for controller``, ``resetting``, ``failed``, ``finished``.
    time_mode : str
    steps : int
    t_ns : int
        [ns] sim time.
    window : WindowStats
        Since the last report, at wall time ``now`` [s].
    nominal_period_s : float or None
        [s] the step period of the realtime mode (for the jitter), None in the other modes.
    counts : Counter
        The node's command and lockstep counters.
    stability : Stability
    pending : set of str
        Parameters waiting for a retrim.
    plant : str
        ``linear`` or ``nonlinear``.
    failure : StepFailure or None
        Why the stepping stopped (:class:`flexgust_ros.ros.session.StepFailure`).
    """
    values = {'state': state, 'plant': plant, 'time_mode': time_mode, 'sim_time_s': t_ns / 1e9, 'steps': steps,
              **window.values(now, t_ns, nominal_period_s)}
    if time_mode == 'lockstep':
        values.update(window.lockstep_values())
        values.update({'lockstep_timeouts': counts['lockstep_timeout'],
                       'lockstep_stamp_mismatch': counts['lockstep_stamp_mismatch'],
                       'lockstep_controller_lost': counts['lockstep_controller_lost']})
    values.update({'commands.' + key: counts[key] for key in COMMAND_COUNTERS})
    values.update({'stable': stability.stable,
                   'unstable_modes': ','.join(stability.unstable_modes) or 'none',
                   'stability': stability.text(),
                   'pending_retrim': ','.join(sorted(pending)) or 'none',
                   'failure': 'none' if failure is None else failure.text(),
                   'failure_time_s': 'none' if failure is None else failure.time_s})
    return values


class Problems:
    """The growth of :data:`PROBLEM_COUNTERS` from one report to the next."""

    def __init__(self):
        self._prev = collections.Counter()

    def since_last(self, counts):
        """``{counter: growth}`` of the counters that grew since the last call."""
        new = {k: counts[k] - self._prev[k] for k in PROBLEM_COUNTERS if counts[k] > self._prev[k]}
        self._prev = collections.Counter(counts)
        return new


def level_and_message(stable, problems, state, failure=None):
    """The status level (:data:`OK`, :data:`WARN`, :data:`ERROR`) and message of a report:
    ERROR naming the ``failure`` of a step (:class:`flexgust_ros.ros.session.StepFailure`), ERROR for
    an unstable trim, WARN naming each counter of ``problems`` (:meth:`Problems.since_last`) with its
    growth, else OK with the ``state``."""
    if failure is not None:
        return ERROR, 'stepping stopped: ' + failure.text()
    if not stable:
        return ERROR, 'unstable trim'
    if problems:
        named = ', '.join(f'{k} {n}' for k, n in problems.items())
        return WARN, f'{sum(problems.values())} commands rejected or lockstep timeouts since the last report: {named}'
    return OK, state
