"""Benchmark of the ROS 2 simulator node ``flexgust_node`` (real rclpy, processes as a user runs them).

Cases (each a fresh node process, paper aircraft, dt = 0.01 s, every state topic -- /clock, odom,
wing/loads, gust/velocity, control_surfaces/state -- published every step, rerun off unless noted):

1. ``fast``: time_mode fast, a listener in this process subscribed to odom and wing/loads;
   real-time factor = sim time / wall time over a fixed number of steps (target >= 20x).
   Also with the rerun file sink on, to show its cost.  The full run (not ``--quick``) steps one hour
   of simulated flight (360 000 steps) without rerun, for the RSS series (target < 1.5 GB, flat).
2. ``lockstep``: time_mode lockstep with ``flexgust_gla_controller`` (``use_sim_time`` true) in
   another process, and no other subscriber to the state topics (this process reads /diagnostics
   only); steps per wall second from the node's step counter (target >= 500).
3. ``realtime``: time_mode realtime at 100 Hz; jitter of the publish period: the node's own
   step-start period (from /diagnostics, ``step_period_jitter_p99_ms``) and the arrival period of
   odom at this listener, p99 of |period - 10 ms| (target < 2 ms).  Repeated with the rerun file
   sink on, to show what the recording costs in real time.
4. Node RSS sampled (``/proc/<pid>/status`` VmRSS) during every case (target < 1.5 GB, no growth:
   last sample vs the sample taken once the node is ready).

Machine load matters: the load average at start and end is printed with the results; on the
2-core test machine other jobs run concurrently, so the numbers are lower bounds of what an idle
machine gives.

Run: ``.venv/bin/python bench/bench_node.py [--quick]`` (a few minutes; --quick: shorter runs).
Writes ``bench/results_node.json``.  Not a test.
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
from flexgust_ros.ros.child import ChildNode, ros_args, ros_env

ROOT = Path(__file__).resolve().parents[1]
NODE_YAML = ROOT / 'config' / 'flexgust_node.yaml'
GLA_YAML = ROOT / 'config' / 'gla_controller.yaml'
DOMAIN = 150 + os.getpid() % 50
TARGET_FAST_RTF = 20.0
TARGET_LOCKSTEP_STEPS_PER_S = 500.0
TARGET_JITTER_P99_MS = 2.0
TARGET_RSS_MB = 1500.0
STARTUP_S = 240.0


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

    def call_pause(self, pause):
        from std_srvs.srv import SetBool

        cli = self.node.create_client(SetBool, ifc.SRV_PAUSE.path())
        assert cli.wait_for_service(timeout_sec=20)
        fut = cli.call_async(SetBool.Request(data=pause))
        end = time.monotonic() + 20
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.01)
        self.node.destroy_client(cli)
        return fut.done() and fut.result().success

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


def run_fast(lis, steps, rerun, tmp):
    name = 'fast_rerun' if rerun else 'fast'
    node = Node('flexgust_ros.ros.node', sim_args(time_mode='fast', gust__model='non_uniform', start_paused=True,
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
        return {'case': name, 'completed': ok, 'steps_received': len(lis.odom), 'loads_received': lis.n_loads,
                'real_time_factor': sim_s / span if span > 0 else None,
                'real_time_factor_node': float(lis.diag['real_time_factor']) if lis.diag else None,
                'step_time_mean_ms': float(lis.diag['step_time_mean_ms']) if lis.diag else None,
                'rss_mb': [r for _, r in node.rss]}
    finally:
        node.stop()


def run_lockstep(steps, tmp):
    """Only the simulator and the controller touch the state topics; this process reads /diagnostics."""
    lis = Listener(state=False)
    gla = Node('flexgust_ros.ros.gla_controller', ['--params-file', str(GLA_YAML)], tmp / 'gla.log')
    node = Node('flexgust_ros.ros.node', sim_args(time_mode='lockstep', gust__model='non_uniform',
                                                   rerun__mode='off', lockstep_timeout_s=1.0,
                                                   diagnostics_rate_hz=1.0, markers_rate_hz=10.0),
                tmp / 'lockstep.log')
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
        return {'case': 'lockstep', 'completed': ok, 'steps': n, 'steps_per_s': rate,
                'lockstep_timeouts': int(d.get('lockstep_timeouts', -1)),
                'lockstep_wait_mean_ms': float(d.get('lockstep_wait_mean_ms', 'nan')),
                'step_time_mean_ms': float(d.get('step_time_mean_ms', 'nan')),
                'rss_mb': [r for _, r in node.rss]}
    finally:
        node.stop()
        gla.stop()
        lis.close()


def run_realtime(lis, seconds, tmp, rerun=False):
    name = 'realtime_rerun' if rerun else 'realtime'
    node = Node('flexgust_ros.ros.node', sim_args(time_mode='realtime', gust__model='non_uniform',
                                                   rerun__mode='file' if rerun else 'off',
                                                   rerun__path=str(tmp / f'{name}.rrd'),
                                                   diagnostics_rate_hz=0.2, markers_rate_hz=10.0),
                tmp / f'{name}.log')
    try:
        assert node.wait_for_log('ready in', STARTUP_S), node.log_path.read_text()
        node.sample()
        wait(lambda: lis.node.count_publishers(ifc.ODOM.name) > 0, 20)
        time.sleep(1.0)
        lis.reset()
        wait(lambda: False, seconds, node)
        t = np.array([a for a, _ in lis.odom])
        period = np.diff(t)
        dev_ms = 1e3 * np.abs(period - 0.01)
        d = lis.diag or {}
        node.sample()
        return {'case': 'realtime_100hz' + ('_rerun_file' if rerun else ''), 'messages': len(t),
                'rate_hz': (len(t) - 1) / (t[-1] - t[0]),
                'arrival_jitter_p50_ms': float(np.percentile(dev_ms, 50)),
                'arrival_jitter_p99_ms': float(np.percentile(dev_ms, 99)),
                'arrival_jitter_max_ms': float(dev_ms.max()),
                'node_step_period_jitter_p99_ms': float(d.get('step_period_jitter_p99_ms', 'nan')),
                'rss_mb': [r for _, r in node.rss]}
    finally:
        node.stop()


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    quick = '--quick' in argv
    tmp = Path(tempfile.mkdtemp(prefix='flexgust_bench_node_'))  # node logs and the .rrd of the rerun case
    print(f'node logs in {tmp}')
    load0 = loadavg()
    results = []
    lis = Listener()
    try:
        results.append(run_fast(lis, 6000 if quick else 360_000, False, tmp))  # full: one hour of flight (memory)
        results.append(run_fast(lis, 6000 if quick else 20000, True, tmp))
    finally:
        lis.close()
    results.append(run_lockstep(2000 if quick else 10000, tmp))
    lis = Listener()
    try:
        results.append(run_realtime(lis, 20 if quick else 60, tmp))
        results.append(run_realtime(lis, 20 if quick else 60, tmp, rerun=True))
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
    fast = results[0]
    lock = results[2]
    rt = results[3]
    rss_max = max(r['rss_mb_max'] or 0 for r in results)
    growth = max((r['rss_mb_last'] or 0) - (r['rss_mb_ready'] or 0) for r in results)
    verdicts = [
        ('fast real-time factor', fast['real_time_factor'], f'>= {TARGET_FAST_RTF:g}',
         (fast['real_time_factor'] or 0) >= TARGET_FAST_RTF),
        ('lockstep steps/s', lock['steps_per_s'], f'>= {TARGET_LOCKSTEP_STEPS_PER_S:g}',
         lock['steps_per_s'] >= TARGET_LOCKSTEP_STEPS_PER_S),
        ('realtime arrival jitter p99 [ms]', rt['arrival_jitter_p99_ms'], f'< {TARGET_JITTER_P99_MS:g}',
         rt['arrival_jitter_p99_ms'] < TARGET_JITTER_P99_MS),
        ('realtime node period jitter p99 [ms]', rt['node_step_period_jitter_p99_ms'], f'< {TARGET_JITTER_P99_MS:g}',
         rt['node_step_period_jitter_p99_ms'] < TARGET_JITTER_P99_MS),
        ('node RSS max [MB]', rss_max, f'< {TARGET_RSS_MB:g}', rss_max < TARGET_RSS_MB),
        ('node RSS growth ready -> end [MB]', growth, '~0', growth < 50),
    ]
    print('\nsummary (target; met?):')
    for name, value, target, ok in verdicts:
        print(f'  {name:40s} {value:10.2f}   target {target:8s} {"met" if ok else "NOT met"}')
    out = {'load_average_start': load0, 'load_average_end': load1, 'cpus': os.cpu_count(), 'results': results,
           'summary': [{'name': n, 'value': v, 'target': t, 'met': bool(ok)} for n, v, t, ok in verdicts]}
    (ROOT / 'bench' / 'results_node.json').write_text(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
