"""Benchmark of flexgust_ros.simulation: batch, per step, per step with rerun, memory.

Case: the paper's aircraft (250 lb centre pod), non-uniform Houbolt-Sen turbulence, sigma = 1 ft/s,
L = 2500 ft, dt = 0.01 s.  Measured in this process (medians of repeated runs; the 1-min load
average is recorded before and after, since the machine is shared):

* **batch**: one hour of simulated flight (360 000 steps), every output kept (loads M1 M2 M3 F3
  at 60 node sides, 9 rigid-body values, vz at 31 nodes, gust, flaps, attitude, position)
  -> real-time factor (target >= 1000).  Run with one OpenBLAS thread (``blas_threads(1)``, what
  ``flexgust simulate`` uses) and with the default thread count.
* **dlsim**: ``scipy.signal.dlsim`` on the same discrete system (dense Phi, Gamma, C, D, the same
  280 output rows).  dlsim is a Python loop per step, so it is timed on the first
  ``DLSIM_STEPS`` steps and scaled linearly to one hour (stated in the results); its outputs are
  compared with the batch on that slice.  Speed-up target >= 10x.
* **per step**: ``LinearPlant.step()`` in a loop, and with the snapshot's loads read every
  step -> us/step and real-time factor (targets <= 50 us, >= 200x).
* **per step with rerun**: ``RerunSink.log_snapshot`` every step to an .rrd file, 3-D at 50 Hz,
  spanwise at 10 Hz, flushed with the default policy (10 s of simulated time or 0.25 s of wall
  time, whichever first), every 2 s of simulated time, and with ``FILE_FLUSH_POLICY`` (once per
  simulated minute) (target >= 200x real time).
* **reset**: ``GustSimulation.reset()`` (same seed) and ``reset(seed=...)`` against designing the
  turbulence kernels again (``make_turbulence`` with the simulation's settings, what the first
  ``reset`` of a new simulation does), as a time ratio in this process (target <= 0.01: a reset
  reuses the kernels and costs milliseconds against seconds).
* **memory**: in a fresh subprocess, peak RSS after set-up, after 1 h and after 4 h of batch
  simulation in chunks without keeping the outputs (target: no growth), and the peak of a 1 h
  run keeping every output (target < 2 GB); and RSS after every simulated hour of per-step rerun
  logging to a file (3 h, default flush policy and FILE_FLUSH_POLICY; target: no growth).

``--reset`` runs only the reset case and updates its entry in ``bench/results_simulation.json``.
``--rerun-memory-hours 24`` runs only the file-policy rerun memory case for 24 simulated hours
(about 6 minutes, a 7 GB temporary .rrd) and writes ``bench/results_rerun_memory.json``.

Writes ``bench/results_simulation.json``.  Run: ``.venv/bin/python bench/bench_simulation.py``
(about 5 minutes on a loaded 2-core machine).  Not a test.
"""

import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))  # modal_reference: the batch run of a whole input array

from scipy.signal import dlsim  # noqa: E402

import _report  # noqa: E402
from flexgust_ros.analysis.linearize import linearize  # noqa: E402
from flexgust_ros.analysis.modes import modal_analysis  # noqa: E402
from flexgust_ros.analysis.trim import solve_trim  # noqa: E402
from flexgust_ros.config import load_aircraft  # noqa: E402
from flexgust_ros.blas import blas_threads  # noqa: E402
from flexgust_ros.simulation import LinearPlant, OperatingPoint  # noqa: E402

DT_S = 0.01
HOUR_STEPS = int(3600 / DT_S)
BATCH_REPEATS = 3
DLSIM_STEPS = 10_000
STEP_N = 20_000
STEP_REPEATS = 5
RERUN_STEPS = 20_000
RERUN_REPEATS = 3
RESET_REPEATS = 20
DESIGN_REPEATS = 3
TARGETS = {"batch_real_time_factor": 1000.0, "speedup_vs_dlsim": 10.0, "per_step_us": 50.0,
           "per_step_real_time_factor": 200.0, "per_step_rerun_real_time_factor": 200.0, "peak_rss_gb": 2.0,
           "reset_to_kernel_design_ratio": 0.01}
OUT = ROOT / "bench" / "results_simulation.json"


load = _report.load


def timed(fn, repeats):
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def bench_batch(sim):
    out = {"simulated_s": HOUR_STEPS * DT_S, "steps": HOUR_STEPS}
    for label, threads in (("one_blas_thread", 1), ("default_blas_threads", None)):
        def run():
            sim.reset()
            rec = sim.run(HOUR_STEPS)
            out["record_bytes"] = int(sum(getattr(rec, k).nbytes for k in (
                "t_s", "loads", "rigid", "attitude_rad", "position_m", "gust_mps", "controls_rad", "vz_mps")))
        if threads:
            with blas_threads(threads):
                wall, cpu = timed(run, BATCH_REPEATS)
        else:
            wall, cpu = timed(run, 1)
        out[label] = {"wall_s": wall, "cpu_s": cpu, "median_wall_s": statistics.median(wall),
                      "real_time_factor": 3600.0 / statistics.median(wall),
                      "real_time_factor_cpu": 3600.0 / statistics.median(cpu)}
    return out


def bench_dlsim(sim, batch_s_per_hour):
    d = sim.discrete
    rows = np.concatenate([sim._load_rows, np.arange(sim._osl["rigid"].start, sim._osl["vz"].stop)])
    all_rows = np.arange(sim._osl["vz"].stop)
    sim.reset()
    u = np.zeros((DLSIM_STEPS, d.n_inputs))
    u[:, sim.gust_system.input_slices["gust"]] = sim.stream.next(DLSIM_STEPS)
    system = (d.Phi, d.Gamma, d.C[all_rows], d.D[all_rows], d.dt_s)
    # the batch uses two threads (scan | output products); dlsim is timed with one BLAS thread and
    # with the default count, and the faster of the two is the baseline
    walls = {}
    for label, threads in (("one_blas_thread", 1), ("default_blas_threads", None)):
        with blas_threads(threads) if threads else contextlib.nullcontext():
            t0 = time.perf_counter()
            _, y_dlsim, _ = dlsim(system, u)
            walls[label] = time.perf_counter() - t0
    dl = min(walls.values())
    from modal_reference import simulate

    with blas_threads(1):
        y = simulate(d, u, outputs=all_rows).y
    per_hour = dl * HOUR_STEPS / DLSIM_STEPS
    return {"steps_timed": DLSIM_STEPS, "wall_s": dl, "wall_s_by_threads": walls, "scaled_to_one_hour_s": per_hour,
            "note": f"dlsim timed on {DLSIM_STEPS} steps and scaled linearly to {HOUR_STEPS}; the faster of one "
                    f"and the default BLAS threads; same discrete system (dense Phi {d.n_states}x{d.n_states}) "
                    f"and all {all_rows.size} output rows",
            "n_output_rows_dlsim": int(all_rows.size), "n_output_rows_batch": int(rows.size),
            "max_relative_difference": float(np.abs(y_dlsim - y).max() / np.abs(y).max()),
            "speedup": per_hour / batch_s_per_hour}


def bench_step(sim):
    out = {}
    for label, read_loads in (("step", False), ("step_reading_loads", True)):
        sim.reset()

        def run():
            step = sim.step
            if read_loads:
                for _ in range(STEP_N):
                    step().loads
            else:
                for _ in range(STEP_N):
                    step()
        for _ in range(2000):
            sim.step()
        with blas_threads(1):
            wall, cpu = timed(run, STEP_REPEATS)
        us = [w / STEP_N * 1e6 for w in wall]
        us_cpu = [c / STEP_N * 1e6 for c in cpu]
        out[label] = {"us_per_step": us, "median_us_per_step": statistics.median(us),
                      "real_time_factor": DT_S * 1e6 / statistics.median(us),
                      "cpu_us_per_step": us_cpu, "median_cpu_us_per_step": statistics.median(us_cpu)}
    return out


def bench_reset(sim):
    """Reset (same seed, new seed) against a new kernel design with the same settings."""
    from flexgust_ros.analysis.turbulence import make_turbulence

    s = sim.turbulence_settings
    d = sim.description
    U = sim.operating_point.aircraft.flight.airspeed_m_per_s
    seeds = iter(range(1, 10 ** 6))
    sim.step()
    same, _ = timed(sim.reset, RESET_REPEATS)
    new_seed, _ = timed(lambda: sim.reset(seed=next(seeds)), RESET_REPEATS)
    design, _ = timed(lambda: make_turbulence(s.model, d.strip_y_m, d.dt_s, U, sigma_mps=s.sigma_mps,
                                              length_scale_m=s.length_scale_m, rng=np.random.default_rng(s.seed)),
                      DESIGN_REPEATS)
    sim.reset(seed=s.seed)
    med = {k: statistics.median(v) for k, v in (("reset", same), ("reset_new_seed", new_seed), ("design", design))}
    return {"reset_s": same, "reset_new_seed_s": new_seed, "kernel_design_s": design,
            "median_reset_s": med["reset"], "median_reset_new_seed_s": med["reset_new_seed"],
            "median_kernel_design_s": med["design"],
            "ratio_reset_to_design": max(med["reset"], med["reset_new_seed"]) / med["design"]}


def reset_only():
    """``--reset``: the reset case alone, merged into the existing results file."""
    sim = LinearPlant(OperatingPoint.solve(load_aircraft()), dt_s=DT_S)
    r = bench_reset(sim)
    results = json.loads(OUT.read_text()) if OUT.exists() else {}
    results["reset"] = {**r, "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "load_average_1min": load()}
    results.setdefault("targets", TARGETS)["reset_to_kernel_design_ratio"] = TARGETS["reset_to_kernel_design_ratio"]
    results.setdefault("meets_targets", {})["reset_to_kernel_design_ratio"] = (
        r["ratio_reset_to_design"] <= TARGETS["reset_to_kernel_design_ratio"])
    OUT.write_text(json.dumps(results, indent=1) + "\n")
    print(f"reset: {1e3 * r['median_reset_s']:.2f} ms (new seed {1e3 * r['median_reset_new_seed_s']:.2f} ms) against "
          f"{r['median_kernel_design_s']:.2f} s for a kernel design: ratio {r['ratio_reset_to_design']:.1e}; "
          f"wrote {OUT.relative_to(ROOT)}")
    return 0


def bench_rerun(sim):
    from flexgust_ros.recording.rerun_sink import FILE_FLUSH_POLICY, RerunSink, open_recording

    out = {}
    for label, flush in (("default_flush", {}), ("flush_every_2_s", {"flush_every_s": 2.0}),
                         ("file_policy", FILE_FLUSH_POLICY)):
        walls, cpus = [], []
        sizes = []
        for _ in range(RERUN_REPEATS):
            with tempfile.TemporaryDirectory() as d:
                path = Path(d) / "bench.rrd"
                sim.reset()
                with blas_threads(1):
                    rec = open_recording(path)
                    sink = RerunSink.for_simulation(rec, sim, rate_hz=50.0, spanwise_rate_hz=10.0, **flush)
                    t0, c0 = time.perf_counter(), time.process_time()
                    for _ in range(RERUN_STEPS):
                        sink.log_snapshot(sim.step())
                    sink.close()
                    rec.disconnect()
                    walls.append(time.perf_counter() - t0)
                    cpus.append(time.process_time() - c0)
                sizes.append(path.stat().st_size)
        us = [w / RERUN_STEPS * 1e6 for w in walls]
        out[label] = {"steps": RERUN_STEPS, "rate_hz_3d": 50.0, "rate_hz_spanwise": 10.0, "us_per_step": us,
                      "median_us_per_step": statistics.median(us),
                      "median_cpu_us_per_step_all_threads": statistics.median(cpus) / RERUN_STEPS * 1e6,
                      "real_time_factor": DT_S * 1e6 / statistics.median(us), "rrd_bytes": sizes[-1]}
    return out


MEMORY_SCRIPT = textwrap.dedent('''
    import json, resource, sys, time
    import psutil
    sys.path.insert(0, sys.argv[1])
    from flexgust_ros.blas import blas_threads
    from flexgust_ros.config import load_aircraft
    from flexgust_ros.simulation import SimulationSettings, build_simulator
    proc = psutil.Process()
    def rss(): return proc.memory_info().rss / 2**20
    def peak(): return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = {}
    sim = build_simulator(load_aircraft(), SimulationSettings(dt_s=0.01))
    out["after_setup"] = {"rss_mb": rss(), "peak_mb": peak()}
    hour = 360000
    sums = [0.0]
    def on_chunk(rec):
        sums[0] += float((rec.loads[:, 1, 30] - sim.description.trim.loads[1, 30]) @ (rec.loads[:, 1, 30] - sim.description.trim.loads[1, 30]))
    with blas_threads(1):
        t0 = time.perf_counter()
        for h in range(1, int(sys.argv[2]) + 1):
            sim.run(hour, keep=False, on_chunk=on_chunk)
            out[f"after_{h}_h_streamed"] = {"rss_mb": rss(), "peak_mb": peak(), "wall_s": time.perf_counter() - t0}
        sim.reset()
        rec = sim.run(hour)
        out["after_1_h_kept"] = {"rss_mb": rss(), "peak_mb": peak(), "record_mb": rec.loads.nbytes / 2**20}
    print(json.dumps(out))
''')


RERUN_MEMORY_SCRIPT = textwrap.dedent('''
    import json, os, sys, tempfile, time
    import psutil
    sys.path.insert(0, sys.argv[1])
    from flexgust_ros.blas import blas_threads
    from flexgust_ros.config import load_aircraft
    from flexgust_ros.simulation import SimulationSettings, build_simulator
    from flexgust_ros.recording.rerun_sink import FILE_FLUSH_POLICY, RerunSink, open_recording
    proc = psutil.Process()
    policy = FILE_FLUSH_POLICY if sys.argv[3] == "file_policy" else {}
    sim = build_simulator(load_aircraft(), SimulationSettings(dt_s=0.01))
    out = {"policy": sys.argv[3], "rss_mb": [], "rrd_mb": []}
    with tempfile.TemporaryDirectory() as d, blas_threads(1):
        path = os.path.join(d, "mem.rrd")
        rec = open_recording(path)
        sink = RerunSink.for_simulation(rec, sim, rate_hz=50.0, spanwise_rate_hz=10.0, **policy)
        out["rss_mb"].append(proc.memory_info().rss / 2**20)
        out["rrd_mb"].append(0.0)
        t0 = time.perf_counter()
        for h in range(int(sys.argv[2])):
            for _ in range(360000):
                sink.log_snapshot(sim.step())
            out["rss_mb"].append(proc.memory_info().rss / 2**20)
            out["rrd_mb"].append(os.path.getsize(path) / 2**20)
        sink.close()
        rec.disconnect()
        out["wall_s"] = time.perf_counter() - t0
    print(json.dumps(out))
''')


def bench_rerun_memory(hours=3, policies=("default_flush", "file_policy")):
    """RSS per simulated hour of per-step rerun logging (3-D at 50 Hz, spanwise at 10 Hz) to a file,
    with the sink's default flush policy and with FILE_FLUSH_POLICY, each in a fresh subprocess."""
    out = {"hours": hours}
    for policy in policies:
        p = subprocess.run([sys.executable, "-c", RERUN_MEMORY_SCRIPT, str(ROOT), str(hours), policy],
                           capture_output=True, text=True, timeout=600 * hours)
        if p.returncode != 0:
            out[policy] = {"error": p.stderr[-2000:]}
            continue
        d = json.loads(p.stdout.strip().splitlines()[-1])
        rss = d["rss_mb"]
        d["growth_mb_per_hour_after_first"] = (rss[-1] - rss[1]) / max(1, hours - 1)
        out[policy] = d
    return out


def bench_memory(hours=4):
    p = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, str(ROOT), str(hours)], capture_output=True, text=True,
                       timeout=3600)
    if p.returncode != 0:
        return {"error": p.stderr[-2000:]}
    d = json.loads(p.stdout.strip().splitlines()[-1])
    streamed = [d[f"after_{h}_h_streamed"]["peak_mb"] for h in range(1, hours + 1)]
    d["peak_growth_1_h_to_%d_h_mb" % hours] = streamed[-1] - streamed[0]
    d["peak_rss_gb"] = max(v["peak_mb"] for v in d.values() if isinstance(v, dict)) / 1024
    return d


def long_rerun_memory(hours):
    """``--rerun-memory-hours N``: only the file-policy rerun memory run, for N simulated hours (24
    for the table of docs/performance.md); writes bench/results_rerun_memory.json."""
    out = {"benchmark": "bench/bench_simulation.py --rerun-memory-hours", "cpus": os.cpu_count(),
           "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "load_average_1min_start": load()}
    out.update(bench_rerun_memory(hours, policies=("file_policy",)))
    out["load_average_1min_end"] = load()
    path = ROOT / "bench" / "results_rerun_memory.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    d = out["file_policy"]
    print(json.dumps(d) if "error" in d else
          f"RSS per hour [MB]: {', '.join(f'{v:.0f}' for v in d['rss_mb'])}; peak {max(d['rss_mb']):.0f} MB; "
          f".rrd {d['rrd_mb'][-1] / 1024:.2f} GB; {d['wall_s']:.0f} s wall; wrote {path.relative_to(ROOT)}")
    return 0


def main():
    if "--rerun-memory-hours" in sys.argv:
        return long_rerun_memory(int(sys.argv[sys.argv.index("--rerun-memory-hours") + 1]))
    if "--reset" in sys.argv:
        return reset_only()
    results = {**_report.header("bench/bench_simulation.py"),
               "case": {"aircraft": "Patil-Taylor 2006, 250 lb centre pod", "gust": "non_uniform",
                        "sigma_ft_per_s": 1.0, "length_scale_ft": 2500.0, "dt_s": DT_S}, "targets": TARGETS}
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    aircraft = load_aircraft()
    trim = solve_trim(aircraft)
    lin = linearize(trim)
    modes = modal_analysis(lin)
    t1 = time.perf_counter()
    sim = LinearPlant(OperatingPoint.solve(aircraft, trim=trim, lin=lin, modes=modes), dt_s=DT_S)
    t2 = time.perf_counter()
    d = sim.discrete
    results["setup"] = {"trim_linearize_modes_s": t1 - t0, "gust_simulation_s": t2 - t1,
                        "turbulence_design_s": sim.stream.design.design_time_s, "n_modal_states": d.n_states,
                        "n_inputs": d.n_inputs, "n_output_rows_batch": int(sim._load_rows.size + 9 + 31),
                        "n_load_rows_distinct": int(sim._load_rows.size)}
    print(f"set-up: modes {t1 - t0:.1f} s, simulation {t2 - t1:.1f} s; {d.n_states} states", flush=True)
    results["batch_one_hour"] = b = bench_batch(sim)
    print(f"batch 1 h: {b['one_blas_thread']['median_wall_s']:.2f} s ({b['one_blas_thread']['real_time_factor']:.0f}x); "
          f"default BLAS threads {b['default_blas_threads']['median_wall_s']:.2f} s", flush=True)
    results["dlsim"] = dl = bench_dlsim(sim, b["one_blas_thread"]["median_wall_s"])
    print(f"dlsim: {dl['scaled_to_one_hour_s']:.1f} s per hour (scaled), speed-up {dl['speedup']:.1f}x, "
          f"max rel diff {dl['max_relative_difference']:.1e}", flush=True)
    results["per_step"] = st = bench_step(sim)
    print(f"per step: {st['step']['median_us_per_step']:.1f} us ({st['step']['real_time_factor']:.0f}x), "
          f"reading loads {st['step_reading_loads']['median_us_per_step']:.1f} us", flush=True)
    results["reset"] = rs = bench_reset(sim)
    print(f"reset: {1e3 * rs['median_reset_s']:.2f} ms, new seed {1e3 * rs['median_reset_new_seed_s']:.2f} ms, "
          f"kernel design {rs['median_kernel_design_s']:.2f} s: ratio {rs['ratio_reset_to_design']:.1e}", flush=True)
    results["per_step_rerun"] = rr = bench_rerun(sim)
    print(f"per step + rerun: {rr['default_flush']['median_us_per_step']:.1f} us "
          f"({rr['default_flush']['real_time_factor']:.0f}x); flush every 2 s "
          f"{rr['flush_every_2_s']['median_us_per_step']:.1f} us", flush=True)
    print(f"  file policy {rr['file_policy']['median_us_per_step']:.1f} us", flush=True)
    del sim
    results["memory"] = mem = bench_memory()
    print(f"memory: {json.dumps(mem)}", flush=True)
    results["memory_rerun"] = rmem = bench_rerun_memory()
    print("memory with rerun: " + "; ".join(
        f"{k} RSS {', '.join(f'{v:.0f}' for v in rmem[k]['rss_mb'])} MB "
        f"(+{rmem[k]['growth_mb_per_hour_after_first']:.1f} MB/h)" for k in ("default_flush", "file_policy")
        if "rss_mb" in rmem[k]), flush=True)
    results["load_average_1min_end"] = load()
    results["total_s"] = time.perf_counter() - t_all
    results["meets_targets"] = {
        "batch_real_time_factor": b["one_blas_thread"]["real_time_factor"] >= TARGETS["batch_real_time_factor"],
        "speedup_vs_dlsim": dl["speedup"] >= TARGETS["speedup_vs_dlsim"],
        "per_step_us": st["step"]["median_us_per_step"] <= TARGETS["per_step_us"],
        "per_step_real_time_factor": st["step"]["real_time_factor"] >= TARGETS["per_step_real_time_factor"],
        "per_step_rerun_real_time_factor":
            rr["default_flush"]["real_time_factor"] >= TARGETS["per_step_rerun_real_time_factor"],
        "peak_rss_gb": mem.get("peak_rss_gb", float("inf")) < TARGETS["peak_rss_gb"],
        "reset_to_kernel_design_ratio": rs["ratio_reset_to_design"] <= TARGETS["reset_to_kernel_design_ratio"],
    }
    _report.write(OUT, results, ROOT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
