"""Benchmark of the result files (flexgust_ros/recording/results.py, ``flexgust simulate --out``).

Case: the paper's aircraft (250 lb centre pod), linear plant, non-uniform turbulence, sigma = 1 ft/s,
L = 2500 ft, dt = 0.01 s, one hour of simulated flight (360 000 steps, 906 MB of float64 histories).
The machine is shared and noisy, so every speed is a ratio against the simulation alone (the
plant's batch run with an ``on_chunk`` that does nothing) timed in the same process, interleaved,
medians of the repeats; the 1-min load average is recorded before and after each section.

* **formats**: the same hour streamed chunk by chunk into (a) the Arrow IPC stream of
  :class:`ResultsWriter`, (b) Parquet (pyarrow ``ParquetWriter``, uncompressed, one row group per
  chunk), (c) HDF5 (h5py, one resizable chunked dataset per group, flushed after every chunk; only if
  h5py is installed: it is not a dependency) -> wall time / simulation alone.
* **kills**: ``KILLS`` runs per format killed with SIGKILL at a random file size between 5 and
  400 MB, then read: how many files open and how many rows they give (the Arrow case is the
  command itself, ``flexgust simulate --out``; the others a script writing the same chunks).
* **command**: ``flexgust simulate --duration-s 3600 --dt-s 0.01 --out FILE --json`` run in this
  process (``cli.main``) beside the simulation alone: the run phase (simulation + file + the
  command's statistics per chunk), its real-time factor (target >= 500) and ratio, the set-up, and
  the whole command's wall time (end to end, target >= 500x real time), with an empty disk cache
  (``out_cold_cache``: trim, modes and turbulence kernels solved and stored, flexgust_ros/cache.py)
  and with a warm one (``out``); once more with ``--npz`` as well, and once as a subprocess with a
  warm cache (``out_subprocess``: interpreter start and imports included, what a user waits for).
* **npz**: the 1 h record written by ``SimulationRecord.save_npz`` (uncompressed now) against
  ``numpy.savez_compressed`` of the same arrays (what ``--npz`` did before) and the simulation alone.
* **memory**: ``flexgust simulate --duration-s 28800 --out FILE`` (8 h) as a subprocess at dt = 0.05 s
  and at dt = 0.01 s, RSS sampled every 0.2 s with the simulated time reached (from the file's
  size): RSS at each simulated hour, and its growth from 1 h to 8 h.

Writes ``bench/results_results.json``.  Run: ``.venv/bin/python bench/bench_results.py`` (about
10 minutes on a loaded 2-core machine; the 8 h run at dt = 0.01 s writes a 7 GB temporary file).
``--quick``: one repeat, two kills per format, the memory case at dt = 0.05 s only.  Not a test.
"""

import contextlib
import io
import json
import os
import random
import signal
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

import _report  # noqa: E402
from flexgust_ros import cache, cli  # noqa: E402
from flexgust_ros.blas import blas_threads  # noqa: E402
from flexgust_ros.config import load_aircraft  # noqa: E402
from flexgust_ros.recording.results import GROUPS, ResultsWriter, read_results, result_columns  # noqa: E402
from flexgust_ros.simulation import OperatingPoint, SimulationSettings, build_simulator  # noqa: E402

QUICK = "--quick" in sys.argv
DT_S = 0.01
HOUR_STEPS = int(3600 / DT_S)
REPEATS = 1 if QUICK else 3
KILLS = 2 if QUICK else 8
TARGETS = {"command_run_real_time_factor": 500.0, "command_end_to_end_real_time_factor": 500.0, "memory_growth_beyond_rms_series_1h_to_8h_mb": 30.0}
#: what the command keeps per step for its RMS comparison: the three compared outputs, float64
RMS_SERIES_BYTES_PER_STEP = 24
OUT = ROOT / "bench" / "results_results.json"
CLI = [sys.executable, "-m", "flexgust_ros.cli"]


load = _report.load


def _groups(rec):
    return {g: getattr(rec, attr).reshape(rec.n_steps, -1) for g, attr in GROUPS}


class ParquetChunks:
    """The same columns as a result file, one Parquet row group per chunk."""

    def __init__(self, path, description, settings):
        import pyarrow.parquet as pq

        self.w = ResultsWriter(os.devnull, description, settings)  # for its schema and column blocks
        self.pq = pq.ParquetWriter(str(path), self.w.schema, compression="none")

    def __call__(self, rec):
        self.pq.write_batch(self.w._batch(self.w._columns_of(rec)))

    def close(self):
        self.pq.close()
        self.w.close()


class Hdf5Chunks:
    """One resizable chunked dataset per group, flushed after every chunk."""

    def __init__(self, path, description, settings):
        import h5py

        self.h = h5py.File(str(path), "w")
        self.h.attrs["settings"] = json.dumps(settings)
        self.ds, self.n = {}, 0

    def __call__(self, rec):
        n = rec.n_steps
        for g, a in _groups(rec).items():
            if g not in self.ds:
                self.ds[g] = self.h.create_dataset(g, shape=(0, a.shape[1]), maxshape=(None, a.shape[1]),
                                                   chunks=(n, a.shape[1]), dtype="f8")
            d = self.ds[g]
            d.resize(self.n + n, axis=0)
            d[self.n:] = a
        self.n += n
        self.h.flush()

    def close(self):
        self.h.close()


def _formats():
    out = {"arrow_ipc_stream": lambda p, d, s: ResultsWriter(p, d, s), "parquet": ParquetChunks}
    try:
        import h5py  # noqa: F401

        out["hdf5_flushed"] = Hdf5Chunks
    except ImportError:
        pass
    return out


def bench_formats(sim, tmp):
    formats = _formats()
    walls = {k: [] for k in ["simulation_alone", *formats]}
    sizes = {}
    load0 = load()
    with blas_threads(1):
        for _ in range(REPEATS):
            for kind in walls:
                sim.reset()
                path = tmp / f"fmt.{kind}"
                writer = None if kind == "simulation_alone" else formats[kind](path, sim.description, sim.settings())
                t0 = time.perf_counter()
                sim.run(HOUR_STEPS, keep=False, on_chunk=writer if writer is not None else (lambda rec: None))
                if writer is not None:
                    writer.close()
                walls[kind].append(time.perf_counter() - t0)
                if path.exists():
                    sizes[kind] = path.stat().st_size / 2**20
                    path.unlink()
    base = statistics.median(walls["simulation_alone"])
    out = {"load_average_start": load0, "load_average_end": load(), "simulated_s": 3600.0}
    for kind, w in walls.items():
        m = statistics.median(w)
        out[kind] = {"wall_s": w, "median_wall_s": m, "real_time_factor": 3600.0 / m, "ratio_to_simulation": m / base,
                     "file_mb": sizes.get(kind)}
    return out


KILL_CHILD = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[1])
    sys.path.insert(0, sys.argv[1] + "/bench")
    import bench_results as b
    from flexgust_ros.blas import blas_threads
    from flexgust_ros.config import load_aircraft
    from flexgust_ros.simulation import SimulationSettings, build_simulator
    sim = build_simulator(load_aircraft(), SimulationSettings(dt_s=0.01))
    w = b._formats()[sys.argv[2]](sys.argv[3], sim.description, sim.settings())
    with blas_threads(1):
        sim.run(3_600_000, keep=False, on_chunk=w)
""")


def _read_any(kind, path):
    """Rows a reader of that format gets from ``path``, or raises."""
    if kind == "arrow_ipc_stream":
        return read_results(path).steps
    if kind == "parquet":
        import pyarrow.parquet as pq

        return pq.ParquetFile(str(path)).metadata.num_rows
    import h5py

    with h5py.File(str(path), "r") as h:
        n = h["time"].shape[0]
        h["loads"][n - 1] if n else None  # the data, not only the metadata
        return n


def bench_kills(tmp):
    rng = random.Random(2)
    out = {"load_average_start": load()}
    for kind in _formats():
        path = tmp / f"kill.{kind}"
        trials = []
        for _ in range(KILLS):
            target = rng.uniform(5e6, 400e6)
            if kind == "arrow_ipc_stream":
                cmd = CLI + ["simulate", "--duration-s", "36000", "--out", str(path)]
            else:
                cmd = [sys.executable, "-c", KILL_CHILD, str(ROOT), kind, str(path)]
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            while proc.poll() is None and not (path.exists() and path.stat().st_size > target):
                time.sleep(0.002)
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            size = path.stat().st_size
            try:
                trials.append({"file_mb": size / 2**20, "readable": True, "rows": _read_any(kind, path)})
            except Exception as exc:  # noqa: BLE001 - what a reader of that format says is the result
                trials.append({"file_mb": size / 2**20, "readable": False, "error": f"{type(exc).__name__}: {exc}"[:200]})
            path.unlink()
            print(f"  kill {kind}: {trials[-1]}", flush=True)
        out[kind] = {"trials": trials, "readable": sum(t["readable"] for t in trials), "killed": len(trials)}
    out["load_average_end"] = load()
    return out


def _command(args):
    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        rc = cli.main(args)
    wall = time.perf_counter() - t0
    assert rc == 0, rc
    return json.loads(buf.getvalue()), wall


def _subprocess_command(args, env):
    """The command as a user starts it (interpreter, imports and all): wall time and its JSON."""
    t0 = time.perf_counter()
    done = subprocess.run(CLI + args, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout), wall


def bench_command(sim, tmp):
    """The command in this process, with an empty disk cache ("cold": trim, modes and turbulence
    kernels computed and stored) and with a warm one, and once more as a subprocess with a warm
    cache (what a user's second run costs, interpreter start and imports included)."""
    out_file, npz = tmp / "cmd.arrows", tmp / "cmd.npz"
    base_args = ["simulate", "--duration-s", "3600", "--dt-s", str(DT_S), "--json"]
    warm = tmp / "cache-warm"
    cases = {"simulation_alone": None, "out_cold_cache": base_args + ["--out", str(out_file)],
             "out": base_args + ["--out", str(out_file)],
             "out_and_npz": base_args + ["--out", str(out_file), "--npz", str(npz)],
             "out_subprocess": base_args + ["--out", str(out_file)]}
    res = {k: [] for k in cases}
    saved = os.environ.get(cache.ENV)
    os.environ[cache.ENV] = str(warm)
    _command(base_args[:2] + ["60"] + base_args[3:])  # fills the warm cache (the duration does not enter it)
    load0 = load()
    try:
        for i in range(REPEATS):
            for kind, args in cases.items():
                if args is None:
                    with blas_threads(1):
                        sim.reset()
                        t0 = time.perf_counter()
                        sim.run(HOUR_STEPS, keep=False, on_chunk=lambda rec: None)
                        res[kind].append({"run_wall_s": time.perf_counter() - t0})
                    continue
                os.environ[cache.ENV] = str(tmp / f"cache-cold-{i}") if kind == "out_cold_cache" else str(warm)
                if kind == "out_subprocess":
                    doc, wall = _subprocess_command(args, {**os.environ, "OPENBLAS_NUM_THREADS": "1"})
                else:
                    doc, wall = _command(args)
                res[kind].append({"run_wall_s": doc["run"]["run_wall_s"], "setup_wall_s": doc["run"]["setup_wall_s"],
                                  "command_wall_s": wall, "file_mb": out_file.stat().st_size / 2**20,
                                  "steps_in_file": read_results(out_file).steps if kind == "out" else None})
                for p in (out_file, npz):
                    if p.exists():
                        p.unlink()
    finally:
        if saved is None:
            os.environ.pop(cache.ENV, None)
        else:
            os.environ[cache.ENV] = saved
    base = statistics.median(r["run_wall_s"] for r in res["simulation_alone"])
    out = {"load_average_start": load0, "load_average_end": load(), "simulated_s": 3600.0}
    for kind, rs in res.items():
        run = statistics.median(r["run_wall_s"] for r in rs)
        e = {"runs": rs, "median_run_wall_s": run, "run_real_time_factor": 3600.0 / run,
             "run_ratio_to_simulation": run / base}
        if kind != "simulation_alone":
            cmd = statistics.median(r["command_wall_s"] for r in rs)
            e.update(median_setup_wall_s=statistics.median(r["setup_wall_s"] for r in rs),
                     median_command_wall_s=cmd, command_real_time_factor=3600.0 / cmd)
        out[kind] = e
    return out


def bench_npz(sim, tmp):
    """save_npz (uncompressed) against savez_compressed of the same 1 h record (in memory)."""
    with blas_threads(1):
        sim.reset()
        t0 = time.perf_counter()
        rec = sim.run(HOUR_STEPS)
        sim_s = time.perf_counter() - t0
    arrays = rec.npz_arrays()
    path = tmp / "rec.npz"
    out = {"simulation_keep_s": sim_s, "record_mb": sum(np.asarray(a).nbytes for a in arrays.values()) / 2**20,
           "load_average_start": load()}
    walls = {"savez": [], "savez_compressed": []}
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        rec.save_npz(path)
        walls["savez"].append(time.perf_counter() - t0)
        out["savez_mb"] = path.stat().st_size / 2**20
        path.unlink()
        t0 = time.perf_counter()
        np.savez_compressed(path, **arrays)
        walls["savez_compressed"].append(time.perf_counter() - t0)
        out["savez_compressed_mb"] = path.stat().st_size / 2**20
        path.unlink()
    for k, w in walls.items():
        out[k] = {"wall_s": w, "median_wall_s": statistics.median(w),
                  "ratio_to_simulation": statistics.median(w) / sim_s}
    out["load_average_end"] = load()
    return out


def bench_memory(tmp, dt_s, per_step, hours=8):
    """RSS of an 8 h command run; ``per_step`` [B] what the file grows by per step (8 B a column; the
    batch headers add 0.1 %), from which the simulated time of each sample follows."""
    import psutil

    path = tmp / f"mem_{dt_s}.arrows"
    proc = subprocess.Popen(CLI + ["simulate", "--duration-s", str(hours * 3600), "--dt-s", str(dt_s), "--out",
                                   str(path), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ps = psutil.Process(proc.pid)
    samples = []  # (wall s, simulated s in the file, RSS MB)
    t0 = time.perf_counter()
    while proc.poll() is None:
        try:
            rss = ps.memory_info().rss / 2**20
            size = path.stat().st_size if path.exists() else 0
        except (psutil.NoSuchProcess, FileNotFoundError):
            break
        samples.append((time.perf_counter() - t0, max(0.0, size / per_step * dt_s), rss))
        time.sleep(0.2)
    stdout, stderr = proc.communicate()
    assert proc.returncode == 0, stderr[-2000:]
    doc = json.loads(stdout)
    steps = read_results(path).steps
    path.unlink()
    by_hour = {}
    for h in range(1, hours + 1):
        near = [s for s in samples if s[1] <= h * 3600.0]
        if near:
            by_hour[f"{h}_h"] = near[-1][2]
    rss = [s[2] for s in samples]
    growth = by_hour.get(f"{hours}_h", np.nan) - by_hour.get("1_h", np.nan)
    # the command keeps the three compared outputs whole for its RMS comparison (3 float64 a step)
    series_mb = RMS_SERIES_BYTES_PER_STEP * (hours - 1) * 3600.0 / dt_s / 2**20
    return {"dt_s": dt_s, "hours": hours, "steps": steps, "run_wall_s": doc["run"]["run_wall_s"],
            "setup_wall_s": doc["run"]["setup_wall_s"], "samples": len(samples), "rss_mb_at_simulated_hour": by_hour,
            "peak_rss_mb": max(rss), "growth_1h_to_8h_mb": growth, "rms_series_growth_1h_to_8h_mb": series_mb,
            "growth_beyond_rms_series_mb": growth - series_mb, "file_bytes_per_step": per_step,
            "load_average_end": load()}


def main():
    results = {**_report.header("bench/bench_results.py" + (" --quick" if QUICK else "")),
               "case": {"aircraft": "Patil-Taylor 2006, 250 lb centre pod", "plant": "linear", "gust": "non_uniform",
                        "dt_s": DT_S, "simulated_s": 3600.0}, "targets": TARGETS}
    t_all = time.perf_counter()
    sim = build_simulator(OperatingPoint.solve(load_aircraft()), SimulationSettings(dt_s=DT_S))
    with tempfile.TemporaryDirectory(prefix="bench_results_", dir=os.environ.get("BENCH_TMP")) as d:
        tmp = Path(d)
        results["formats"] = f = bench_formats(sim, tmp)
        print("formats (1 h): " + "; ".join(f"{k} {v['median_wall_s']:.2f} s x{v['ratio_to_simulation']:.2f}"
                                          for k, v in f.items() if isinstance(v, dict)), flush=True)
        results["kills"] = k = bench_kills(tmp)
        print("kills: " + "; ".join(f"{n} {v['readable']}/{v['killed']} readable" for n, v in k.items()
                                    if isinstance(v, dict)), flush=True)
        results["command"] = c = bench_command(sim, tmp)
        print("command (1 h): " + "; ".join(f"{n} run {v['median_run_wall_s']:.2f} s ({v['run_real_time_factor']:.0f}x, "
                                            f"x{v['run_ratio_to_simulation']:.2f})"
                                            + (f", set-up {v['median_setup_wall_s']:.2f} s, end to end "
                                               f"{v['median_command_wall_s']:.2f} s ({v['command_real_time_factor']:.0f}x)"
                                               if "median_command_wall_s" in v else "")
                                            for n, v in c.items() if isinstance(v, dict)), flush=True)
        results["npz"] = z = bench_npz(sim, tmp)
        print(f"npz (1 h, {z['record_mb']:.0f} MB): savez {z['savez']['median_wall_s']:.2f} s, savez_compressed "
              f"{z['savez_compressed']['median_wall_s']:.2f} s, simulation {z['simulation_keep_s']:.2f} s", flush=True)
        per_step = 8 * len(result_columns(sim.description))
        del sim
        results["memory"] = mem = {}
        for dt in ((0.05,) if QUICK else (0.05, 0.01)):
            mem[f"dt_{dt}"] = m = bench_memory(tmp, dt, per_step)
            print(f"memory 8 h at dt {dt}: RSS {m['rss_mb_at_simulated_hour']} MB, growth "
                  f"{m['growth_1h_to_8h_mb']:.1f} MB ({m['rms_series_growth_1h_to_8h_mb']:.1f} MB of it the RMS "
                  "series)", flush=True)
    results["load_average_1min_end"] = load()
    results["total_s"] = time.perf_counter() - t_all
    results["meets_targets"] = {
        "command_run_real_time_factor": c["out"]["run_real_time_factor"] >= TARGETS["command_run_real_time_factor"],
        "command_end_to_end_real_time_factor": {
            kind: c[kind]["command_real_time_factor"] >= TARGETS["command_end_to_end_real_time_factor"]
            for kind in ("out_cold_cache", "out", "out_subprocess")},
        "memory_growth_beyond_rms_series_1h_to_8h_mb": all(
            m["growth_beyond_rms_series_mb"] <= TARGETS["memory_growth_beyond_rms_series_1h_to_8h_mb"]
            for m in mem.values()),
        "arrow_files_readable_after_kill": k["arrow_ipc_stream"]["readable"] == k["arrow_ipc_stream"]["killed"]}
    _report.write(OUT, results, ROOT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
