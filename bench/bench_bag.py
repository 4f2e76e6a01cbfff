"""Benchmark of the node's rosbag2 recording (bag.path): the cost per step of publishing a step's
state topics with and without the bag, in the same process.

Builds the default linear plant (the node's settings: non-uniform turbulence, dt 0.01 s), an rclpy
node with the simulator node's publishers (flexgust_ros.ros.outputs.Outputs, no subscriber), and
times ``Outputs.step`` over the same snapshots, alternating runs without a bag (the baseline: the
messages filled and published as the node does) and with a bag of every topic (each message
serialised, cut to its length, published as bytes and written to the MCAP file), best and median
of a few runs; also the parts of the bag's cost per message (serialise, cut, write).

Run: ``.venv/bin/python bench/bench_bag.py`` (about a minute with the trim). Not a test. The
machine may be shared: the load average is printed; read wall times against it, and the ratio
rather than the seconds.
"""

import gc
import os
import statistics
import tempfile
import time
from pathlib import Path

N_STEPS = 2000
RUNS = 3


def main():
    import rclpy
    from rclpy.serialization import serialize_message

    from flexgust_ros.config import load_aircraft
    from flexgust_ros.ros import interface as ifc
    from flexgust_ros.ros.bag import BagRecorder, bag_endpoints
    from flexgust_ros.ros.outputs import Outputs
    from flexgust_ros.simulation import OperatingPoint, SimulationSettings, build_simulator

    print(f'load average at start: {os.getloadavg()}')
    sim = build_simulator(OperatingPoint.solve(load_aircraft()), SimulationSettings())
    snaps = [sim.step() for _ in range(N_STEPS)]
    for s in snaps:  # evaluated once, outside the timing (the node reads them for the clouds)
        s.loads, s.shape_m  # noqa: B018
    dt_ns = int(round(sim.description.dt_s * 1e9))
    gc.collect()
    gc.freeze()  # as the node does after its start-up: the collector's passes skip what is built
    rclpy.init()
    node = rclpy.create_node('bench_bag')
    out = Outputs(node, sim.description)
    times = {'without bag': [], 'with bag': []}
    with tempfile.TemporaryDirectory() as tmp:
        for run in range(RUNS):
            for label in times:
                bag = None
                if label == 'with bag':
                    bag = BagRecorder(Path(tmp) / f'b{run}', bag_endpoints(['']), ifc.SIM_NODE_NAME, '/', dt_ns)
                out.bag = bag
                t0 = time.perf_counter()
                for k, s in enumerate(snaps):
                    out.step(s, k * dt_ns)
                times[label].append((time.perf_counter() - t0) / N_STEPS)
                if bag is not None:
                    bag.close()
                    size = bag.writer.file.stat().st_size
        out.bag = None
        # the parts of the bag's cost, per message of the step's topics
        bag = BagRecorder(Path(tmp) / 'parts', bag_endpoints(['']), ifc.SIM_NODE_NAME, '/', dt_ns)
        out.msgs.fill(snaps[-1], 0)
        parts = {}
        for topic, _, msg in out._step:
            data = serialize_message(msg)
            t0 = time.perf_counter()
            for _ in range(300):
                serialize_message(msg)
            t1 = time.perf_counter()
            for _ in range(300):
                bag._length[topic](data)
            t2 = time.perf_counter()
            for _ in range(300):
                bag.writer.write(bag._name[topic], 0, 0, data)
            t3 = time.perf_counter()
            parts[topic.name] = ((t1 - t0) / 300, (t2 - t1) / 300, (t3 - t2) / 300, len(data))
        bag.close()
    node.destroy_node()
    rclpy.try_shutdown()
    base, rec = (statistics.median(times[k]) for k in ('without bag', 'with bag'))
    print(f'{N_STEPS} steps, {RUNS} runs each; per step: without bag best {min(times["without bag"]) * 1e3:.3f} ms, '
          f'median {base * 1e3:.3f} ms; with bag best {min(times["with bag"]) * 1e3:.3f} ms, median {rec * 1e3:.3f} ms; '
          f'ratio of medians {rec / base:.2f}; bag file {size / N_STEPS:.0f} B per step')
    print('per message [us]: topic, serialise, cut (CdrLength), write (mcap), bytes')
    for name, (a, b, c, n) in parts.items():
        print(f'  {name:24s} {a * 1e6:7.1f} {b * 1e6:7.1f} {c * 1e6:7.1f} {n:6d}')
    print(f'load average at end: {os.getloadavg()}')


if __name__ == '__main__':
    main()
