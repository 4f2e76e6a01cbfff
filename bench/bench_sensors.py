"""Benchmark of the sensors (flexgust_ros/simulation/sensors.py): their cost per step against the plant's step.

Case: the paper's aircraft, non-uniform turbulence (sigma 1 ft/s, L 2500 ft), dt = 0.01 s, the default
sensors file (five IMUs and four strain gauges at 100 Hz, noise on).  Measured in this process, one
OpenBLAS thread, medians of 5 repetitions, as ratios (the 2-core machine is shared):

* per step: ``plant.step()`` alone, against ``plant.step()`` + ``SensorModel.update`` (the snapshot's
  exact IMU values, the noise, the delay line): what the node adds per step before publishing;
* batch: the plant's own ``run`` against the generic batch with a ``SensorHistory``
  (``flexgust simulate --sensors``);
* ``--out``: the plant's own ``run`` streaming into a result file (``flexgust simulate --out``)
  against the generic batch streaming the plant and the sensor samples into one
  (``flexgust simulate --sensors --out``: a ``SensorHistory`` with ``rows=True, keep=False``), over
  three chunks of the generic batch for the linear plant; the bytes a step takes in each file.

Writes ``bench/results_sensors.json``.  Run: ``.venv/bin/python bench/bench_sensors.py`` (about a
minute).  Not a test.
"""

import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import _report  # noqa: E402
from flexgust_ros.blas import blas_threads  # noqa: E402
from flexgust_ros.config import load_aircraft  # noqa: E402
from flexgust_ros.simulation import OperatingPoint, PlantKind, SimulationSettings, Simulator, build_simulator  # noqa: E402
from flexgust_ros.recording.results import ResultsWriter  # noqa: E402
from flexgust_ros.simulation.interface import GENERIC_CHUNK_STEPS  # noqa: E402
from flexgust_ros.simulation.sensors import SensorHistory, SensorModel, load_sensor_settings, sensor_generators  # noqa: E402

STEPS = {PlantKind.LINEAR: 3000, PlantKind.NONLINEAR: 300}
#: steps of the --out case: three chunks of the generic batch (linear), one (nonlinear)
OUT_STEPS = {PlantKind.LINEAR: 3 * GENERIC_CHUNK_STEPS, PlantKind.NONLINEAR: 300}
REPEAT = 5


def _median(fn):
    times = []
    for _ in range(REPEAT):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main():
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="bench-sensors-"))
    results = _report.header("sensors")
    op = OperatingPoint.solve(load_aircraft())
    settings = load_sensor_settings(ROOT / "config" / "sensors.yaml")
    with blas_threads(1):
        for plant, n in STEPS.items():
            sim = build_simulator(op, SimulationSettings(plant=plant))
            model = SensorModel(sim.description, settings, sensor_generators(1))

            def steps():
                sim.reset()
                for _ in range(n):
                    sim.step()

            def steps_with_sensors():
                sim.reset()
                model.reset(sensor_generators(1))
                for k in range(n):
                    model.update(sim.step(), k)

            def batch():
                sim.reset()
                sim.run(n, keep=False)

            def batch_with_sensors():
                sim.reset()
                Simulator.run(sim, n, keep=False, on_snapshot=SensorHistory(SensorModel(
                    sim.description, settings, sensor_generators(1))))

            m = OUT_STEPS[plant]
            plant_file, sensors_file = tmp / f"{plant.value}.arrows", tmp / f"{plant.value}-sensors.arrows"

            def out_plant():
                sim.reset()
                with ResultsWriter(plant_file, sim.description, sim.settings()) as out:
                    sim.run(m, keep=False, on_chunk=out)

            def out_with_sensors():
                sim.reset()
                history = SensorHistory(SensorModel.from_seed(sim.description, settings, 1), keep=False, rows=True)
                with ResultsWriter(sensors_file, sim.description, sim.settings(), sensors=history) as out:
                    Simulator.run(sim, m, keep=False, on_chunk=out, on_snapshot=history)

            step_s, with_s = _median(steps), _median(steps_with_sensors)
            batch_s, batch_with_s = _median(batch), _median(batch_with_sensors)
            out_s, out_with_s = _median(out_plant), _median(out_with_sensors)
            results[plant.value] = {
                "steps": n, "step_us": 1e6 * step_s / n, "step_with_sensors_us": 1e6 * with_s / n,
                "sensors_per_step_us": 1e6 * (with_s - step_s) / n,
                "step_with_sensors_to_step_ratio": with_s / step_s,
                "batch_us_per_step": 1e6 * batch_s / n, "batch_with_sensors_us_per_step": 1e6 * batch_with_s / n,
                "batch_with_sensors_to_batch_ratio": batch_with_s / batch_s,
                "out_steps": m, "out_us_per_step": 1e6 * out_s / m, "out_with_sensors_us_per_step": 1e6 * out_with_s / m,
                "out_with_sensors_to_out_ratio": out_with_s / out_s,
                "out_bytes_per_step": plant_file.stat().st_size / m,
                "out_with_sensors_bytes_per_step": sensors_file.stat().st_size / m}
            print(plant.value, results[plant.value])
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()
    results["load_average_1min_end"] = _report.load()
    results["total_s"] = time.perf_counter() - t0
    _report.write(ROOT / "bench" / "results_sensors.json", results, ROOT)


if __name__ == "__main__":
    main()
