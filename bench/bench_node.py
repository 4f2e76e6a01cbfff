"""Benchmark of the ROS 2 simulator node ``flexgust_node`` (real rclpy, processes as a user runs them).

Cases (each a fresh node process, paper aircraft, dt = 0.01 s, non-uniform turbulence sigma 1 ft/s,
every state topic -- /clock, odom, wing/loads, gust/velocity, control_surfaces/state -- published
every step, rerun off unless noted), each with the linear plant and with the nonlinear plant
(``plant`` parameter), in the same run:

1. ``fast``: time_mode fast, a listener in this process subscribed to odom and wing/loads;
   real-time factor = sim time / wall time over a fixed number of steps (target >= 20x, linear).
   Also with the rerun file sink on (linear), to show its cost.  The full run (not ``--quick``)
   steps one hour of simulated flight (360 000 steps) without rerun, for the RSS series (target
   < 1.5 GB, flat).
2. ``lockstep``: time_mode lockstep with ``flexgust_gla_controller`` (``use_sim_time`` true,
   enabled: the example controller) in another process, and no other subscriber to the state
   topics (this process reads /diagnostics only); steps per wall second from the node's step
   counter (target >= 500 linear, >= 100 nonlinear).
3. ``realtime``: time_mode realtime at 100 Hz; the node's step time (wall time of one step with its
   publishing; p99 per 5 s /diagnostics report, the largest report but the first, which includes
   the start: target < 10 ms, the period, for the nonlinear plant: it keeps up), the jitter of the
   publish period: the node's own step-start period (``step_period_jitter_p99_ms``, the largest
   report but the first) and the arrival period of odom at this listener, p99 of |period - 10 ms|
   (target < 2 ms, linear), and the p99 and longest arrival period.  Repeated with the rerun file
   sink on (linear), to show what the recording costs in real time.
4. ``retrim``: realtime at 100 Hz, then a retrim to a new centre-pod mass (the child process
   trims, linearizes and builds the plant, which comes back pickled) while the old trim streams:
   the longest odom arrival gap during the retrim and the node's longest step period.
5. Node RSS sampled (``/proc/<pid>/status`` VmRSS) during every case (target < 1.5 GB, no growth:
   last sample vs the sample taken once the node is ready; a retrim's step, the new plant it holds,
   is reported apart).

Machine load matters: the load average at start and end is printed with the results; on the
2-core test machine other jobs run concurrently, so the numbers are lower bounds of what an idle
machine gives.

Run: ``.venv/bin/python bench/bench_node.py [--quick]`` (--quick: shorter runs, 7 min 41 s on the
2-core machine at load 0.7 to 3.2; the full run is longer: each one-hour fast case may take up to
its 600 s cap).  Writes ``bench/results_node.json``;
``--resummarize`` recomputes only its summary (verdicts) from the stored results.  Not a test.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from flexgust_ros.ros import interface as ifc
from flexgust_ros.ros.child import ChildNode, call_service, ros_args, ros_env

ROOT = Path(__file__).resolve().parents[1]
NODE_YAML = ROOT / 'config' / 'flexgust_node.yaml'
GLA_YAML = ROOT / 'config' / 'gla_controller.yaml'
RESULTS = ROOT / 'bench' / 'results_node.json'
DOMAIN = 150 + os.getpid() % 50
PLANTS = ('linear', 'nonlinear')
TARGET_FAST_RTF = 20.0
TARGET_LOCKSTEP_STEPS_PER_S = {'linear': 500.0, 'nonlinear': 100.0}
TARGET_JITTER_P99_MS = 2.0
#: [ms] the step period at 100 Hz: the nonlinear plant keeps up in real time when p99 of its step time is below it
TARGET_STEP_TIME_P99_MS = 10.0
TARGET_RSS_MB = 1500.0
STARTUP_S = 240.0
#: [kg] the centre-pod mass of the retrim case (the aircraft file has 113.4)
RETRIM_CENTER_POD_KG = 130.0


def env():
    return ros_env(DOMAIN)


def rss_mb(pid):
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def loadavg():
    return tuple(float(x) for x in Path('/proc/loadavg').read_text().split()[:3])


class Node(ChildNode):
    """A node subprocess (log in a file next to it) with RSS samples."""

    def __init__(self, module, args, log):
        log = Path(log)
        super().__init__(log.stem, module, args, env(), log.parent, cwd=log.parent)
        self.rss = []

    def sample(self):
        r = rss_mb(self.pid)
        if r is not None:
            self.rss.append((time.monotonic(), r))


def sim_args(**params):
    return ros_args(NODE_YAML, {k.replace('__', '.'): v for k, v in params.items()})


class Listener:
    """rclpy in this process: records arrival times of odom and the latest diagnostics."""

    def __init__(self, state=True):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN)
        self.node = rclpy.create_node('flexgust_bench', context=self.ctx)
        qos = ifc.STATE_QOS.profile(depth=100)  # reliable: every sample counts
        self.odom = []  # (arrival monotonic, stamp ns)
        self.n_loads = 0
        self.diag = None
        if state:
            self.node.create_subscription(Odometry, ifc.ODOM.name, self._on_odom, qos)
            self.node.create_subscription(ifc.LOADS.type_class(), ifc.LOADS.name, self._on_loads, qos)
        self.diag_history = []  # (arrival, values)
        self.node.create_subscription(DiagnosticArray, ifc.DIAGNOSTICS.name, self._on_diag, ifc.STATE_QOS.profile())
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.th = threading.Thread(target=self._spin, daemon=True)
        self.th.start()

    def _spin(self):
        try:
            self.ex.spin()
        except Exception:  # noqa: BLE001 - context shut down
            pass

    def _on_odom(self, m):
        self.odom.append((time.monotonic(), m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec))

    def _on_loads(self, m):
        self.n_loads += 1

    def _on_diag(self, m):
        for s in m.status:
            if s.name == ifc.DIAGNOSTIC_NAME:
                self.diag = {kv.key: kv.value for kv in s.values}
                self.diag_history.append((time.monotonic(), self.diag))

    def reset(self):
        self.odom = []
        self.n_loads = 0
        self.diag = None

    def call(self, srv_type, name, request, timeout=20.0):
        """A service call from this thread (the executor spins in another); the response or None."""
        return call_service(self.node, srv_type, name, request, timeout)

    def call_pause(self, pause):
        from std_srvs.srv import SetBool

        res = self.call(SetBool, ifc.SRV_PAUSE.path(), SetBool.Request(data=pause))
        return res is not None and res.success

    def set_parameter(self, name, value):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        res = self.call(SetParameters, f'/{ifc.SIM_NODE_NAME}/set_parameters',
                        SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
        return res is not None and res.results[0].successful

    def close(self):
        self.ex.shutdown(timeout_sec=2)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


def wait(pred, timeout, node=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        if node is not None:
            node.sample()
        time.sleep(0.05)
    return pred()


def run_fast(lis, steps, rerun, tmp, plant):
    name = f'fast_{plant}' + ('_rerun' if rerun else '')
    node = Node('flexgust_ros.ros.node', sim_args(plant=plant, time_mode='fast', gust__model='non_uniform',
                                                   start_paused=True,
                                                   rerun__mode='file' if rerun else 'off',
                                                   rerun__path=str(tmp / 'bench_fast.rrd'), diagnostics_rate_hz=1.0,
                                                   markers_rate_hz=10.0),
                tmp / f'{name}.log')
    try:
        assert node.wait_for_log('ready in', STARTUP_S), node.log_path.read_text()
        node.sample()
        wait(lambda: lis.node.count_publishers(ifc.ODOM.name) > 0, 20)
        time.sleep(0.5)
        lis.reset()
        t0 = time.monotonic()
        assert lis.call_pause(False)
        ok = wait(lambda: len(lis.odom) >= steps, 600, node)
        wall = time.monotonic() - t0
        sim_s = (lis.odom[-1][1] - lis.odom[0][1]) / 1e9 if lis.odom else 0.0
        span = lis.odom[-1][0] - lis.odom[0][0] if len(lis.odom) > 1 else wall
        node.sample()
        return {'case': name, 'plant': plant, 'completed': ok, 'steps_received': len(lis.odom),
                'loads_received': lis.n_loads,
                'real_time_factor': sim_s / span if span > 0 else None,
                'real_time_factor_node': float(lis.diag['real_time_factor']) if lis.diag else None,
                'step_time_mean_ms': float(lis.diag['step_time_mean_ms']) if lis.diag else None,
                'failure': lis.diag.get('failure') if lis.diag else None,
                'rss_mb': [r for _, r in node.rss]}
    finally:
        node.stop()


def run_lockstep(steps, tmp, plant):
    """Only the simulator and the controller touch the state topics; this process reads /diagnostics."""
    lis = Listener(state=False)
    gla = Node('flexgust_ros.ros.gla_controller', ['--params-file', str(GLA_YAML)], tmp / f'gla_{plant}.log')
    node = Node('flexgust_ros.ros.node', sim_args(plant=plant, time_mode='lockstep', gust__model='non_uniform',
                                                   rerun__mode='off', lockstep_timeout_s=1.0,
                                                   diagnostics_rate_hz=1.0, markers_rate_hz=10.0),
                tmp / f'lockstep_{plant}.log')
    try:
        assert node.wait_for_log('ready in', STARTUP_S), node.log_path.read_text()
        node.sample()
        assert node.wait_for_log('controller connected', 60), node.log_path.read_text()
        wait(lambda: lis.diag is not None and int(lis.diag['steps']) > 200, 60, node)
        first = lis.diag_history[-1]
        ok = wait(lambda: int(lis.diag['steps']) - int(first[1]['steps']) >= steps, 600, node)
        last = lis.diag_history[-1]
        n = int(last[1]['steps']) - int(first[1]['steps'])
        rate = n / (last[0] - first[0]) if last[0] > first[0] else 0.0
        d = last[1]
        node.sample()
        return {'case': f'lockstep_{plant}', 'plant': plant, 'completed': ok, 'steps': n, 'steps_per_s': rate,
                'lockstep_timeouts': int(d.get('lockstep_timeouts', -1)),
                'lockstep_wait_mean_ms': float(d.get('lockstep_wait_mean_ms', 'nan')),
                'step_time_mean_ms': float(d.get('step_time_mean_ms', 'nan')),
                'failure': d.get('failure'),
                'rss_mb': [r for _, r in node.rss]}
    finally:
        node.stop()
        gla.stop()
        lis.close()


def _report_max(history, key, since=None):
    """The largest ``key`` of the /diagnostics reports received after wall time ``since``."""
    vals = [float(d[key]) for t, d in history if key in d and (since is None or t > since)]
    return max(vals) if vals else float('nan')


def _arrivals(lis, t0=None, t1=None):
    return np.array([a for a, _ in lis.odom if (t0 is None or a >= t0) and (t1 is None or a <= t1)])


def _streaming(lis, node):
    """Wait until the realtime ``node`` is ready and ``lis`` hears it; then forget what ``lis`` got."""
    assert node.wait_for_log('ready in', STARTUP_S), node.log_path.read_text()
    node.sample()
    wait(lambda: lis.node.count_publishers(ifc.ODOM.name) > 0, 20)
    time.sleep(1.0)
    lis.reset()
    lis.diag_history = []


def run_realtime(lis, seconds, tmp, plant, rerun=False):
    name = f'realtime_{plant}' + ('_rerun' if rerun else '')
    node = Node('flexgust_ros.ros.node', sim_args(plant=plant, time_mode='realtime', gust__model='non_uniform',
                                                   rerun__mode='file' if rerun else 'off',
                                                   rerun__path=str(tmp / f'{name}.rrd'),
                                                   diagnostics_rate_hz=0.2, markers_rate_hz=10.0),
                tmp / f'{name}.log')
    try:
        _streaming(lis, node)
        wait(lambda: False, seconds, node)
        t = _arrivals(lis)
        period = np.diff(t)
        dev_ms = 1e3 * np.abs(period - 0.01)
        d = lis.diag or {}
        node.sample()
        return {'case': f'realtime_100hz_{plant}' + ('_rerun_file' if rerun else ''), 'plant': plant,
                'messages': len(t), 'rate_hz': (len(t) - 1) / (t[-1] - t[0]),
                'arrival_jitter_p50_ms': float(np.percentile(dev_ms, 50)),
                'arrival_jitter_p99_ms': float(np.percentile(dev_ms, 99)),
                'arrival_jitter_max_ms': float(dev_ms.max()),
                'arrival_period_p99_ms': 1e3 * float(np.percentile(period, 99)),
                'arrival_period_max_ms': 1e3 * float(period.max()),
                # the largest of the 5 s reports after the first (the first includes the start)
                'node_step_period_jitter_p99_ms': _report_max(lis.diag_history[1:], 'step_period_jitter_p99_ms'),
                'node_step_time_p99_ms': _report_max(lis.diag_history[1:], 'step_time_p99_ms'),
                'node_step_time_mean_ms': float(d.get('step_time_mean_ms', 'nan')),
                'node_step_time_max_ms': _report_max(lis.diag_history[1:], 'step_time_max_ms'),
                'failure': d.get('failure'),
                'rss_mb': [r for _, r in node.rss]}
    finally:
        node.stop()


def run_retrim(lis, tmp, plant, before_s=10.0, after_s=5.0):
    """Realtime at 100 Hz; after ``before_s`` a retrim to RETRIM_CENTER_POD_KG: the stream's longest
    gap and the node's longest step period while it runs (the old trim streams until the new plant
    is adopted, then the clock restarts at 0)."""
    from std_srvs.srv import Trigger

    name = f'retrim_{plant}'
    node = Node('flexgust_ros.ros.node', sim_args(plant=plant, time_mode='realtime', gust__model='non_uniform',
                                                   rerun__mode='off', diagnostics_rate_hz=2.0, markers_rate_hz=10.0),
                tmp / f'{name}.log')
    try:
        _streaming(lis, node)
        wait(lambda: False, before_s, node)
        assert lis.set_parameter('center_pod_kg', RETRIM_CENTER_POD_KG)
        t0 = time.monotonic()
        res = lis.call(Trigger, ifc.SRV_RETRIM.path(), Trigger.Request(), timeout=300)
        t1 = time.monotonic()
        wait(lambda: False, after_s, node)
        gaps = np.diff(np.concatenate(([t0], _arrivals(lis, t0, t1 + 0.5))))
        worst = int(np.argmax(gaps))
        node.sample()
        return {'case': f'retrim_realtime_{plant}', 'plant': plant, 'success': bool(res is not None and res.success),
                'retrim_wall_s': t1 - t0, 'messages_during': int(gaps.size),
                'arrival_gap_max_ms': 1e3 * float(gaps.max()),
                'arrival_gap_max_at_s': float(np.concatenate(([t0], _arrivals(lis, t0, t1 + 0.5)))[worst] - t0),
                'arrival_gap_p99_ms': 1e3 * float(np.percentile(gaps, 99)),
                'node_step_period_max_ms': _report_max(lis.diag_history, 'step_period_max_ms', t0),
                'node_step_time_max_ms': _report_max(lis.diag_history, 'step_time_max_ms', t0),
                'message': None if res is None else res.message[:300],
                'rss_mb': [r for _, r in node.rss]}
    finally:
        node.stop()


def summarize(results):
    """The verdicts (name, value, target, met) against the targets and the plant failures."""
    case = {r['case']: r for r in results}
    verdicts = []
    for plant in PLANTS:
        fast, lock, rt = case[f'fast_{plant}'], case[f'lockstep_{plant}'], case[f'realtime_100hz_{plant}']
        retrim = case[f'retrim_realtime_{plant}']
        if plant == 'linear':
            verdicts.append(('linear: fast real-time factor', fast['real_time_factor'], f'>= {TARGET_FAST_RTF:g}',
                             (fast['real_time_factor'] or 0) >= TARGET_FAST_RTF))
        else:
            verdicts.append(('nonlinear: fast real-time factor', fast['real_time_factor'], '-', True))
        target = TARGET_LOCKSTEP_STEPS_PER_S[plant]
        # the step-time target is the nonlinear plant's (does it keep up at 100 Hz), the jitter target
        # the linear plant's; the other plant's value of each is reported with no target ('-')
        step_target = plant == 'nonlinear'
        jitter_target = plant == 'linear'
        verdicts += [
            (f'{plant}: lockstep steps/s', lock['steps_per_s'], f'>= {target:g}', lock['steps_per_s'] >= target),
            (f'{plant}: realtime step time p99 [ms]', rt['node_step_time_p99_ms'],
             f'< {TARGET_STEP_TIME_P99_MS:g}' if step_target else '-',
             rt['node_step_time_p99_ms'] < TARGET_STEP_TIME_P99_MS or not step_target),
            (f'{plant}: realtime arrival jitter p99 [ms]', rt['arrival_jitter_p99_ms'],
             f'< {TARGET_JITTER_P99_MS:g}' if jitter_target else '-',
             rt['arrival_jitter_p99_ms'] < TARGET_JITTER_P99_MS or not jitter_target),
            (f'{plant}: realtime node period jitter p99 [ms]', rt['node_step_period_jitter_p99_ms'],
             f'< {TARGET_JITTER_P99_MS:g}' if jitter_target else '-',
             rt['node_step_period_jitter_p99_ms'] < TARGET_JITTER_P99_MS or not jitter_target),
            (f'{plant}: longest arrival gap in a retrim [ms]', retrim['arrival_gap_max_ms'], '-', retrim['success']),
            (f'{plant}: node RSS growth ready -> end of fast [MB]',
             (fast['rss_mb_last'] or 0) - (fast['rss_mb_ready'] or 0),
             '~0', (fast['rss_mb_last'] or 0) - (fast['rss_mb_ready'] or 0) < 50),
        ]
    rss_max = max(r['rss_mb_max'] or 0 for r in results)
    # a retrim holds the new plant (built in the child, unpickled here): its RSS step is reported, not
    # counted as growth; every other case must stay flat
    growth = max((r['rss_mb_last'] or 0) - (r['rss_mb_ready'] or 0) for r in results
                 if not r['case'].startswith('retrim'))
    verdicts += [('node RSS max [MB]', rss_max, f'< {TARGET_RSS_MB:g}', rss_max < TARGET_RSS_MB),
                 ('node RSS growth ready -> end, any case but retrim [MB]', growth, '~0', growth < 50)]
    verdicts += [(f"{r['plant']}: node RSS step of a retrim [MB]", (r['rss_mb_last'] or 0) - (r['rss_mb_ready'] or 0),
                  '-', True) for r in results if r['case'].startswith('retrim')]
    failures = [(r['case'], r['failure']) for r in results if r.get('failure') not in (None, 'none')]
    return verdicts, failures


def report(verdicts, failures):
    print('\nsummary (target; met?):')
    for name, value, target, ok in verdicts:
        print(f'  {name:54s} {value:10.2f}   target {target:8s} {"met" if ok else "NOT met"}')
    if failures:
        print(f'plant failures: {failures}')


def summary_json(verdicts):
    return [{'name': n, 'value': v, 'target': t, 'met': bool(ok)} for n, v, t, ok in verdicts]


def resummarize():
    """Recompute the summary of the stored results (the measured values unchanged) with this
    script's targets and verdicts."""
    out = json.loads(RESULTS.read_text())
    verdicts, failures = summarize(out['results'])
    report(verdicts, failures)
    out['summary'] = summary_json(verdicts)
    out['plant_failures'] = failures
    RESULTS.write_text(json.dumps(out, indent=2))
    return 0


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if '--resummarize' in argv:
        return resummarize()
    quick = '--quick' in argv
    tmp = Path(tempfile.mkdtemp(prefix='flexgust_bench_node_'))  # node logs and the .rrd of the rerun cases
    print(f'node logs in {tmp}')
    load0 = loadavg()
    results = []
    lis = Listener()
    try:
        for plant in PLANTS:  # full: one hour of flight each (memory)
            results.append(run_fast(lis, 6000 if quick else 360_000, False, tmp, plant))
        results.append(run_fast(lis, 6000 if quick else 20000, True, tmp, 'linear'))
    finally:
        lis.close()
    for plant in PLANTS:
        results.append(run_lockstep(2000 if quick else 10000, tmp, plant))
    lis = Listener()
    try:
        for plant in PLANTS:
            results.append(run_realtime(lis, 20 if quick else 60, tmp, plant))
        results.append(run_realtime(lis, 20 if quick else 60, tmp, 'linear', rerun=True))
        for plant in PLANTS:
            results.append(run_retrim(lis, tmp, plant))
    finally:
        lis.close()
    load1 = loadavg()
    print(f'load average (1, 5, 15 min) at start {load0}, at end {load1}; {os.cpu_count()} CPUs')
    for r in results:
        rss = r.pop('rss_mb')
        r['rss_mb_series'] = [round(x, 1) for x in rss[::max(1, len(rss) // 20)]]
        r['rss_mb_ready'] = rss[0] if rss else None
        r['rss_mb_max'] = max(rss) if rss else None
        r['rss_mb_last'] = rss[-1] if rss else None
        print(json.dumps(r))
    verdicts, failures = summarize(results)
    report(verdicts, failures)
    out = {'load_average_start': load0, 'load_average_end': load1, 'cpus': os.cpu_count(), 'quick': quick,
           'results': results, 'plant_failures': failures,
           'summary': summary_json(verdicts)}
    RESULTS.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
