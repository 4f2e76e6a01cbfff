"""Result files (flexgust_ros/recording/results.py, ``flexgust simulate --out``): what each test proves.

1. Reading a result file back gives the in-memory SimulationRecord of the same run bit for bit
   (both plants: the linear plant's pipelined batch and the generic per-step batch), with the
   layout's names and SI units on the columns and the settings, seed and versions as metadata,
   readable with plain pyarrow.
2. A run that the plant stops leaves a file that ends at the last good step (the record that goes
   with the error), marked "stopped" with the reason.
3. Whatever byte the file is cut at (a writer killed mid-batch), the reader returns every complete
   batch and says the file was not closed; a Ctrl-C during a batch is held until the batch and its
   step count are written.
4. The command line: ``--out`` with ``--npz`` gives the same arrays in both files; SIGINT mid-run
   exits 130 with one line naming the file and the steps it holds, SIGKILL leaves a file with every
   batch complete at the kill; both hold exactly the steps of an in-memory run of the same settings.
5. Bad input (an unwritable ``--out``, two options naming one file) is one line, exit status 2, and
   creates nothing; the numerics import neither pyarrow nor this adapter.
6. Sensors (``--sensors`` with ``--out``): the samples read back equal, bit for bit, those of an
   in-memory SensorHistory of the same seed, in columns named from the sensor layout with their
   units, null where nothing is published; the plant's columns are those of the run without sensors;
   the history holds one chunk of rows, not the run; a run the plant stops, a Ctrl-C during a write
   and SIGINT to the command (item 4) keep the sensors of every step written.
"""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.ipc as ipc
import pytest

from flexgust_ros import cli
from flexgust_ros.errors import InputError, OutOfRangeError
from flexgust_ros.recording.results import (FORMAT, ResultsFileError, ResultsStatus, ResultsWriter, iter_records,
                                            iter_results, read_results, result_columns)
from flexgust_ros.simulation import NPZ_KEYS, LinearPlant, Simulator, TurbulenceModel, TurbulenceSettings
from flexgust_ros.simulation import interface as simulator_interface
from flexgust_ros.simulation import sensors as sensors_module
from flexgust_ros.simulation.interface import GENERIC_CHUNK_STEPS
from flexgust_ros.simulation.linear import BATCH_CHUNK_STEPS
from flexgust_ros.simulation.sensors import (SENSOR_NPZ_KEYS, ImuSettings, SensorHistory, SensorModel, SensorSettings,
                                             StrainSettings, load_sensor_settings, sensor_columns)

CLI = [sys.executable, "-m", "flexgust_ros.cli"]
SENSORS_FILE = str(Path(__file__).resolve().parents[1] / "config" / "sensors.yaml")
#: sensors below the step rate and late, so that a row may hold an IMU sample, a strain sample, both or none
SLOW_SENSORS = SensorSettings(imu=ImuSettings(sample_rate_hz=50.0, latency_steps=3),
                              strain=StrainSettings(sample_rate_hz=25.0, latency_steps=1))
#: the arrays of a SimulationRecord that a result file carries (the shape is not written)
ARRAYS = ("t_s", "loads", "rigid", "attitude_rad", "position_m", "gust_mps", "controls_rad", "vz_mps", "geometry",
          "strip_y_m", "trim_loads", "trim_rigid", "trim_vz_mps", "trim_geometry")


def assert_same_sensors(history_arrays, sensors):
    """The sensor arrays of a result file equal those of an in-memory SensorHistory bit for bit."""
    assert set(sensors) == set(SENSOR_NPZ_KEYS) == set(history_arrays)
    for key, x in history_arrays.items():
        y = sensors[key]
        assert x.dtype == y.dtype and x.shape == y.shape, key
        assert x.tobytes() == y.tobytes(), key


def assert_same_record(a, b, n=None):
    """Every array of record ``b`` equals the first ``n`` rows (all if None) of ``a`` bit for bit,
    and the layout and names are the same."""
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        if n is not None and name in ARRAYS[:9]:
            x = x[:n]
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name
    for f in dataclasses.fields(a.layout):
        x, y = getattr(a.layout, f.name), getattr(b.layout, f.name)
        assert np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y, f.name
    assert a.surface_names == b.surface_names
    assert b.shape_m is None and b.shape_index is None


@pytest.fixture(scope="module")
def linear(paper_operating_point):
    return LinearPlant(paper_operating_point, dt_s=0.01, turbulence=TurbulenceSettings(seed=5))


# ---------------------------------------------------------------------------------------------
# 1. The round trip
# ---------------------------------------------------------------------------------------------

def test_read_back_equals_the_in_memory_record_of_the_linear_plant(linear, tmp_path):
    """20 000 steps: two full batch chunks of the linear plant and a partial one."""
    path = tmp_path / "run.arrows"
    linear.reset()
    with ResultsWriter(path, linear.description, linear.settings()) as out:
        record = linear.run(20_000, keep=True, on_chunk=out)
    assert out.steps == 20_000 and out.status is ResultsStatus.COMPLETE
    f = read_results(path)
    assert f.status is ResultsStatus.COMPLETE and f.steps == 20_000 and not f.incomplete_tail
    assert_same_record(record, f.record)
    assert f.record.settings == linear.settings() and f.seed == 5 == f.settings["seed"]
    assert set(f.versions) >= {"flexgust_ros", "numpy", "pyarrow"}
    chunks = list(iter_records(path))
    assert [c.n_steps for c in chunks] == [8192, 8192, 20_000 - 2 * 8192]
    assert chunks[1].t_s[0] == record.t_s[8192]
    linear.reset()


def test_read_back_equals_the_in_memory_record_of_the_nonlinear_plant(paper_operating_point, tmp_path):
    """The generic batch (per step, chunks of GENERIC_CHUNK_STEPS) of the nonlinear plant in a 1-cos gust."""
    from flexgust_ros.simulation import NonlinearPlant

    sim = NonlinearPlant(paper_operating_point, dt_s=0.02, turbulence=TurbulenceSettings(
        model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=0.5, start_s=0.1))
    path = tmp_path / "nonlinear.arrows"
    with ResultsWriter(path, sim.description, sim.settings()) as out:
        record = sim.run(60, keep=True, on_chunk=out)
    f = read_results(path)
    assert f.status is ResultsStatus.COMPLETE and f.steps == 60
    assert np.ptp(record.output("alpha")) > 1e-3  # the gust moved the aircraft: the values are not trivial
    assert_same_record(record, f.record)
    assert f.description["plant"] == "nonlinear" and "numba" in f.versions


def test_columns_are_named_after_the_layout_with_units(linear, tmp_path):
    """A reader with plain pyarrow finds every output by its layout name, its unit and the metadata."""
    path = tmp_path / "names.arrows"
    linear.reset()
    d = linear.description
    with ResultsWriter(path, d, linear.settings(), metadata={"note": "unit test"}) as out:
        record = linear.run(500, keep=True, on_chunk=out)
    with pa.OSFile(str(path)) as fh:
        table = ipc.open_stream(fh).read_all()
    names = table.schema.names
    lay = d.outputs
    assert names == [c.name for c in result_columns(d)]
    assert names[0] == "t" and set(lay.names) <= set(names)
    g = names.index("gust@1")
    assert names[g:g + d.n_strips] == [f"gust@{i + 1}" for i in range(d.n_strips)]
    assert set(d.surface_names) <= set(names) and {"roll", "pitch", "heading", "x", "y", "z"} <= set(names)
    unit = {f.name: f.metadata[b"unit"].decode() for f in table.schema}
    assert unit["t"] == "s" and unit["M2@16r"] == "N m" and unit["F3@16r"] == "N" and unit["vz@31"] == "m/s"
    assert unit["alpha"] == "rad" and unit["gust@1"] == "m/s" and unit[d.surface_names[0]] == "rad" and unit["x"] == "m"
    for name in ("M2@16r", f"F3@{lay.side_names[0]}", "u", "g_z", "vz@31", "dz@31", "alpha"):
        assert table.column(name).to_numpy().tobytes() == record.output(name).tobytes(), name
    assert table.column("gust@7").to_numpy().tobytes() == record.gust_mps[:, 6].tobytes()
    assert table.column("heading").to_numpy().tobytes() == record.attitude_rad[:, 2].tobytes()
    meta = table.schema.metadata
    assert meta[b"flexgust.format"].decode() == FORMAT
    assert json.loads(meta[b"flexgust.settings"]) == linear.settings()
    assert json.loads(meta[b"flexgust.seed"]) == 5
    assert json.loads(meta[b"flexgust.metadata"]) == {"note": "unit test"}
    assert json.loads(meta[b"flexgust.versions"])["numpy"] == np.__version__
    assert b"M2@16r" in meta[b"flexgust.readme"]
    assert table.num_rows == 500  # the end marker is an empty batch
    linear.reset()


# ---------------------------------------------------------------------------------------------
# 2. A run the plant stops
# ---------------------------------------------------------------------------------------------

def test_a_run_the_plant_stops_ends_at_the_last_good_step(paper_operating_point, tmp_path):
    """A 1-cos gust of 10 m/s at 100 s (after the first chunk) takes the linearized angle of attack
    past 20 deg: the file holds the record that goes with the OutOfRangeError, marked stopped."""
    sim = LinearPlant(paper_operating_point, dt_s=0.01, turbulence=TurbulenceSettings(
        model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=10.0, start_s=100.0))
    path = tmp_path / "stopped.arrows"
    with pytest.raises(OutOfRangeError) as info:
        with ResultsWriter(path, sim.description, sim.settings()) as out:
            sim.run(30_000, keep=True, on_chunk=out)
    kept = info.value.record
    assert 10_000 < kept.n_steps < 30_000
    f = read_results(path)
    assert f.status is ResultsStatus.STOPPED and "OutOfRangeError" in f.message and "attached flow" in f.message
    assert f.steps == kept.n_steps and not f.incomplete_tail
    assert_same_record(kept, f.record)
    assert abs(np.degrees(f.record.output("alpha")[-1])) <= 20.0


# ---------------------------------------------------------------------------------------------
# 3. Torn files and Ctrl-C during a write
# ---------------------------------------------------------------------------------------------

def test_a_file_cut_anywhere_reads_to_its_last_complete_batch(linear, tmp_path):
    """Chunks of 700 steps written one by one; the file cut at the end of each batch and at bytes
    inside the next one (its metadata, its body, its last byte): every complete batch is read."""
    path = tmp_path / "full.arrows"
    linear.reset()
    record = linear.run(2800, keep=True)
    ends = []
    with ResultsWriter(path, linear.description, linear.settings()) as out:
        ends.append(path.stat().st_size)  # after the schema (and an empty batch)
        for k in range(4):
            out.write(dataclasses.replace(record, **{a: getattr(record, a)[700 * k:700 * (k + 1)] for a in ARRAYS[:9]}))
            ends.append(path.stat().st_size)
    data = path.read_bytes()
    cut = tmp_path / "cut.arrows"
    for k in range(4):
        size = ends[k + 1] - ends[k]
        for at in (ends[k], ends[k] + 3, ends[k] + 200, ends[k] + size // 2, ends[k + 1] - 1):
            cut.write_bytes(data[:at])
            f = read_results(cut)
            assert f.status is ResultsStatus.TRUNCATED and f.steps == 700 * k, (k, at)
            assert f.incomplete_tail == (at != ends[k]), (k, at)
            assert_same_record(record, f.record, n=700 * k)
    cut.write_bytes(data[:ends[4]])  # every batch, no end marker
    f = read_results(cut)
    assert f.status is ResultsStatus.TRUNCATED and f.steps == 2800 and not f.incomplete_tail
    cut.write_bytes(data[:ends[0]])  # killed before the first chunk: zero steps
    f = read_results(cut)
    assert f.status is ResultsStatus.TRUNCATED and f.steps == 0 and f.record.loads.shape == (0, 4, 60)
    cut.write_bytes(data[:100])  # inside the schema
    with pytest.raises(ResultsFileError, match="not an Arrow IPC stream"):
        read_results(cut)
    linear.reset()


@pytest.mark.parametrize("sensors", [False, True], ids=["plant", "sensors"])
def test_ctrl_c_during_a_batch_is_raised_after_it_is_written(linear, tmp_path, sensors):
    linear.reset()
    history = None
    if sensors:
        history = SensorHistory(SensorModel.from_seed(linear.description, SLOW_SENSORS, 5), rows=True)
        record = Simulator.run(linear, 300, keep=True, on_snapshot=history)
    else:
        record = linear.run(300, keep=True)
    path = tmp_path / "sigint.arrows"
    out = ResultsWriter(path, linear.description, linear.settings(), sensors=history)
    real = out._writer.write_batch

    def interrupted_write(batch, **kw):
        os.kill(os.getpid(), signal.SIGINT)  # arrives while the batch is being written
        time.sleep(0.01)
        return real(batch, **kw)

    out._writer.write_batch = interrupted_write
    with pytest.raises(KeyboardInterrupt):
        out.write(record)
    assert out.steps == 300  # the batch and its count went together
    out._writer.write_batch = real
    out.close_after(KeyboardInterrupt())
    f = read_results(path)
    assert f.status is ResultsStatus.INTERRUPTED and f.steps == 300
    assert_same_record(record, f.record)
    if sensors:
        assert_same_sensors(history.npz_arrays(), f.sensors)
        assert f.sensors["imu"].shape[0] == (300 - 3 + 1) // 2  # every second step after the latency
    else:
        assert f.sensors is None
    linear.reset()


def test_the_writer_refuses_what_it_cannot_write(linear, tmp_path):
    linear.reset()
    record = linear.run(10, keep=True)
    with pytest.raises(ResultsFileError, match="cannot create the result file"):
        ResultsWriter(tmp_path / "missing" / "x.arrows", linear.description, linear.settings())
    with pytest.raises(InputError, match="JSON-serialisable"):
        ResultsWriter(tmp_path / "x.arrows", linear.description, {"seed": 1, "bad": object()})
    out = ResultsWriter(tmp_path / "y.arrows", linear.description, linear.settings())
    with pytest.raises(InputError, match="record gust has 29 columns, the result file of this plant 30"):
        out.write(dataclasses.replace(record, gust_mps=record.gust_mps[:, 1:]))
    out.write(record)
    out.close()
    with pytest.raises(ResultsFileError, match="is closed"):
        out.write(record)
    assert read_results(tmp_path / "y.arrows").steps == 10
    model = SensorModel.from_seed(linear.description, SensorSettings(), 5)
    with pytest.raises(InputError, match="SensorHistory made with rows=True"):
        ResultsWriter(tmp_path / "z.arrows", linear.description, linear.settings(), sensors=SensorHistory(model))
    # the linear plant's own batch gives no snapshot to the sensors: refused, not written without them
    history = SensorHistory(model, keep=False, rows=True)
    with pytest.raises(InputError, match="the sensors saw 0 steps since the last chunk, the record has 10"):
        with ResultsWriter(tmp_path / "z.arrows", linear.description, linear.settings(), sensors=history) as out:
            linear.run(10, keep=False, on_chunk=out)
    assert read_results(tmp_path / "z.arrows").steps == 0
    linear.reset()


def test_not_a_result_file_is_a_named_error(tmp_path):
    p = tmp_path / "other.arrows"
    with pa.OSFile(str(p), "wb") as fh, ipc.new_stream(fh, pa.schema([("a", pa.float64())])) as w:
        w.write_batch(pa.record_batch([pa.array([1.0])], names=["a"]))
    with pytest.raises(ResultsFileError, match="not a flexgust result file"):
        read_results(p)
    with pytest.raises(ResultsFileError, match="cannot open"):
        read_results(tmp_path / "missing.arrows")


# ---------------------------------------------------------------------------------------------
# 6. Sensors in the result file (the command line's in 4.)
# ---------------------------------------------------------------------------------------------

def test_sensor_samples_read_back_equal_the_in_memory_history(linear, tmp_path, monkeypatch):
    """2000 steps in chunks of 300 (the generic batch's chunk made small, the sensors' block with it:
    a chunk is a multiple of the block, as at their defaults): the file's samples are those of a
    SensorHistory that kept the whole run, its plant columns those of the run without sensors, and
    the streaming history never held more than one chunk of rows."""
    assert GENERIC_CHUNK_STEPS % sensors_module.HISTORY_BLOCK_STEPS == 0
    monkeypatch.setattr(simulator_interface, "GENERIC_CHUNK_STEPS", 300)
    monkeypatch.setattr(sensors_module, "HISTORY_BLOCK_STEPS", 100)
    n, d = 2000, linear.description
    path = tmp_path / "sensors.arrows"
    linear.reset()
    history = SensorHistory(SensorModel.from_seed(d, SLOW_SENSORS, 5), keep=False, rows=True)
    held = []
    with ResultsWriter(path, d, linear.settings(), sensors=history) as out:
        def write(chunk):
            held.append(history.buffered_steps)
            out.write(chunk)

        Simulator.run(linear, n, keep=False, on_chunk=write, on_snapshot=history)
    # memory: one chunk of rows at a time, in a buffer that did not grow with the run, no samples kept
    assert held == [300] * 6 + [200] and history.buffered_steps == 0
    assert history.buffer_capacity < n
    with pytest.raises(InputError, match="keeps no samples"):
        history.npz_arrays()

    linear.reset()
    whole = SensorHistory(SensorModel.from_seed(d, SLOW_SENSORS, 5))
    plain = Simulator.run(linear, n, keep=True)  # the plant alone
    linear.reset()
    Simulator.run(linear, n, keep=False, on_snapshot=whole)
    f = read_results(path)
    assert f.status is ResultsStatus.COMPLETE and f.steps == n
    assert_same_sensors(whole.npz_arrays(), f.sensors)
    assert_same_record(plain, f.record)
    assert f.sensors["imu"].shape == (n // 2 - 1, 5, 10) and f.sensors["strain"].shape == (n // 4, 4)
    # chunk by chunk: the samples of each batch are those published in its steps
    parts = list(iter_results(path))
    assert [r.n_steps for r, _ in parts] == [300] * 6 + [200]
    assert np.concatenate([x["imu_t_s"] for _, x in parts]).tobytes() == f.sensors["imu_t_s"].tobytes()

    # plain pyarrow: the columns after the plant's, named from the sensor layout, units, nulls, metadata
    with pa.OSFile(str(path)) as fh:
        table = ipc.open_stream(fh).read_all()
    lay = history.model.layout
    names = table.schema.names
    n_plant = len(result_columns(d))
    assert names[n_plant:] == [c[0] for c in sensor_columns(lay)]
    assert "imu/center_pod/f_z" in names and "imu/right_tip/q_w" in names and "strain/M2@16r" in names
    unit = {f.name: f.metadata[b"unit"].decode() for f in table.schema}
    assert unit["imu/t"] == unit["strain/t"] == "s" and unit["imu/left_tip/f_x"] == "m/s^2"
    assert unit["imu/left_tip/omega_y"] == "rad/s" and unit["strain/M1@16r"] == "N m"
    assert not table.schema.field("M2@16r").nullable and table.schema.field("strain/M2@16r").nullable
    k = np.arange(n)
    imu_at = (k >= 3) & ((k - 3) % 2 == 0)
    strain_at = (k >= 1) & ((k - 1) % 4 == 0)
    for name, at in (("imu/t", imu_at), ("imu/center_pod/f_x", imu_at), ("strain/t", strain_at),
                     ("strain/M2@9l", strain_at)):
        col = table.column(name).combine_chunks()
        assert np.array_equal(col.is_valid().to_numpy(zero_copy_only=False), at), name
        raw = np.frombuffer(col.buffers()[1], dtype=float, count=n)  # what a reader ignoring validity sees
        assert np.isnan(raw[~at]).all() and np.isfinite(raw[at]).all(), name
    t = table.column("imu/t").to_numpy(zero_copy_only=False)
    assert t[imu_at].tobytes() == ((k[imu_at] - 3) * d.dt_s).tobytes()  # taken three steps before
    meta = json.loads(table.schema.metadata[b"flexgust.sensors"])
    assert meta["seed"] == 5 and meta["settings"] == json.loads(json.dumps(dataclasses.asdict(SLOW_SENSORS)))
    assert meta["settings"]["imu"]["latency_steps"] == 3 and meta["settings"]["strain"]["sample_rate_hz"] == 25.0
    assert meta["layout"]["imu_steps"] == 2 and meta["layout"]["strain_latency_steps"] == 1
    assert meta["layout"]["imu_labels"] == list(lay.imu_labels)
    assert b"imu/<station>/f_x" in table.schema.metadata[b"flexgust.readme"]
    linear.reset()


def test_the_sensors_of_a_run_the_plant_stops_end_with_its_record(paper_operating_point, tmp_path, monkeypatch):
    """The nonlinear plant in a 1-cos gust of 10 m/s leaves its range: the record ends at the last
    good snapshot, which the sensors see too, so the file's sensor rows end with its plant rows."""
    from flexgust_ros.simulation import NonlinearPlant

    monkeypatch.setattr(simulator_interface, "GENERIC_CHUNK_STEPS", 40)
    sim = NonlinearPlant(paper_operating_point, dt_s=0.02, turbulence=TurbulenceSettings(
        model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=10.0, start_s=0.1))
    noiseless = SensorSettings(noise=False, imu=ImuSettings(sample_rate_hz=50.0), strain=StrainSettings(sample_rate_hz=12.5))
    history = SensorHistory(SensorModel.from_seed(sim.description, noiseless, 1), rows=True)
    path = tmp_path / "stopped.arrows"
    with pytest.raises(OutOfRangeError) as info:
        with ResultsWriter(path, sim.description, sim.settings(), sensors=history) as out:
            Simulator.run(sim, 500, keep=True, on_chunk=out, on_snapshot=history)
    kept = info.value.record
    f = read_results(path)
    assert f.status is ResultsStatus.STOPPED and 40 < f.steps == kept.n_steps == history.steps < 500
    assert_same_record(kept, f.record)
    assert_same_sensors(history.npz_arrays(), f.sensors)
    # noise off, no latency: the last IMU sample is the exact value of the last good step
    assert f.sensors["imu_t_s"][-1] == f.record.t_s[-1]


# ---------------------------------------------------------------------------------------------
# 4. The command line
# ---------------------------------------------------------------------------------------------

def test_simulate_out_and_npz_hold_the_same_arrays(tmp_path):
    out, npz = tmp_path / "run.arrows", tmp_path / "run.npz"
    p = subprocess.run(CLI + ["simulate", "--duration-s", "100", "--seed", "4", "--out", str(out), "--npz", str(npz),
                              "--json"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["files"]["out"] == str(out) and doc["files"]["npz"] == str(npz)
    f = read_results(out)
    assert f.status is ResultsStatus.COMPLETE and f.steps == 10_000 and f.seed == 4
    assert f.settings == doc["settings"] and f.metadata["command"] == "flexgust simulate"
    arrays = f.record.npz_arrays()
    with np.load(npz) as z:
        assert set(z.files) == set(NPZ_KEYS)
        for key in set(NPZ_KEYS) - {"settings_json"}:
            assert z[key].tobytes() == np.asarray(arrays[key]).tobytes(), key
        # the plant's settings; the file has the command's too (duration, US units)
        assert json.loads(str(z["settings_json"])).items() <= f.settings.items()
        assert z.zip.getinfo("loads.npy").compress_type == 0  # stored, not deflated
    assert not list(tmp_path.glob(".*.tmp"))


def test_simulate_stopped_by_the_plant_keeps_the_file_to_the_last_good_step(tmp_path):
    """At 350 lb the phugoid is unstable and a 1-cos gust makes it diverge: exit status 1, the file
    ends where the .npz ends (the last step inside the range), marked stopped."""
    out, npz = tmp_path / "diverge.arrows", tmp_path / "diverge.npz"
    p = subprocess.run(CLI + ["simulate", "--center-pod-lb", "350", "--gust-model", "one_minus_cosine", "--duration-s",
                              "600", "--out", str(out), "--npz", str(npz)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 1 and "stopped" in p.stderr
    f = read_results(out)
    assert f.status is ResultsStatus.STOPPED and "OutOfRangeError" in f.message
    with np.load(npz) as z:
        assert f.steps == z["t_s"].size < 60_000
        assert z["loads"].tobytes() == f.record.loads.tobytes() and z["geometry"].tobytes() == f.record.geometry.tobytes()
    assert abs(np.degrees(f.record.output("alpha")[-1])) <= 20.0


@pytest.fixture(scope="module")
def cli_operating_point():
    """The operating point of `flexgust simulate`'s defaults, built the way the command builds it."""
    from flexgust_ros.cli.common import aircraft_from_args
    from flexgust_ros.simulation import OperatingPoint

    args = cli.build_parser().parse_args(["simulate"])
    return OperatingPoint.solve(aircraft_from_args(args, args.center_pod_lb))


def _replay(op, f):
    """The in-memory run of the settings written in result file ``f``, as long as the file."""
    s = f.settings
    fields = {k.name for k in dataclasses.fields(TurbulenceSettings)}
    turb = TurbulenceSettings(**{k: (TurbulenceModel(v) if k == "model" else v) for k, v in s.items() if k in fields})
    return LinearPlant(op, dt_s=s["dt_s"], turbulence=turb).run(f.steps, keep=True)


def _replay_sensors(op, f):
    """The in-memory run of result file ``f`` with the sensors of the default sensor file: the
    generic batch's record and the SensorHistory's arrays."""
    s = f.settings
    fields = {k.name for k in dataclasses.fields(TurbulenceSettings)}
    turb = TurbulenceSettings(**{k: (TurbulenceModel(v) if k == "model" else v) for k, v in s.items() if k in fields})
    sim = LinearPlant(op, dt_s=s["dt_s"], turbulence=turb)
    history = SensorHistory(SensorModel.from_seed(sim.description, load_sensor_settings(SENSORS_FILE), f.seed))
    return Simulator.run(sim, f.steps, keep=True, on_snapshot=history), history.npz_arrays()


def _start_long_run(path, batches, extra=(), chunk=BATCH_CHUNK_STEPS):
    """A 10 h `flexgust simulate --out path` (with the options ``extra``), returned with the rows seen
    once the file holds ``batches`` complete batches of ``chunk`` steps."""
    proc = subprocess.Popen(CLI + ["simulate", "--duration-s", "36000", "--seed", "9", "--out", str(path), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and path.stat().st_size > 0:
            try:
                with pa.memory_map(str(path)) as fh:
                    r = ipc.open_stream(fh)
                    rows = 0
                    try:
                        while True:
                            rows += r.read_next_batch().num_rows
                    except (StopIteration, pa.ArrowInvalid, OSError):
                        pass
                if rows >= batches * chunk:
                    return proc, rows
            except (pa.ArrowInvalid, OSError):
                pass
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"the run did not write {batches} batches in time: {proc.communicate()[1][-2000:]}")


def test_simulate_interrupted_by_sigint_keeps_every_step_done(tmp_path, cli_operating_point):
    """With --sensors (the generic batch, chunks of GENERIC_CHUNK_STEPS): the plant's columns and the
    sensor samples of every chunk done; the SIGKILL test below runs the linear plant's own batch."""
    path = tmp_path / "sigint.arrows"
    proc, seen = _start_long_run(path, 3, ("--sensors", SENSORS_FILE), chunk=GENERIC_CHUNK_STEPS)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    f = read_results(path)
    assert f.status is ResultsStatus.INTERRUPTED and not f.incomplete_tail
    assert f.steps >= seen and f.steps % GENERIC_CHUNK_STEPS == 0
    assert len(lines) == 1 and "interrupted" in lines[0] and str(path) in lines[0], stderr
    assert f"holds the first {f.steps} steps" in lines[0] and f"{f.record.t_s[-1]:.6g} s" in lines[0]
    record, sensors = _replay_sensors(cli_operating_point, f)
    assert_same_record(record, f.record)
    assert_same_sensors(sensors, f.sensors)
    assert f.sensors["imu"].shape[0] == f.steps  # the default sensors publish at every step
    assert f.sensor_metadata["seed"] == 9 == f.seed


def test_simulate_killed_leaves_every_complete_batch(tmp_path, cli_operating_point):
    path = tmp_path / "sigkill.arrows"
    proc, seen = _start_long_run(path, 3)
    proc.kill()  # SIGKILL: no handler runs, nothing is closed
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    f = read_results(path)
    assert f.status is ResultsStatus.TRUNCATED
    assert f.steps >= seen and f.steps % BATCH_CHUNK_STEPS == 0
    assert_same_record(_replay(cli_operating_point, f), f.record)


# ---------------------------------------------------------------------------------------------
# 5. Bad input and the import boundary
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("args, match", [
    (("--out", "/nonexistent-dir/run.arrows"), "--out '/nonexistent-dir/run.arrows': directory '/nonexistent-dir' does not exist"),
    (("--sensors", SENSORS_FILE, "--out", "/proc/run.arrows"), "--out '/proc/run.arrows': cannot write in '/proc'"),
    (("--out", "/proc/run.arrows"), "--out '/proc/run.arrows': cannot write in '/proc'"),
    (("--out", "/tmp"), "--out '/tmp' is a directory"),
    (("--out", "{d}/same.x", "--npz", "{d}/same.x"), "--out and --npz name the same file"),
    (("--out", "{d}/same.x", "--rrd", "{d}/./same.x"), "--out and --rrd name the same file"),
])
def test_simulate_bad_out_is_one_line_status_2_and_writes_nothing(capsys, tmp_path, args, match):
    args = [a.format(d=tmp_path) for a in args]
    rc = cli.main(["simulate", *args])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and match in lines[0], lines
    assert list(tmp_path.iterdir()) == []


def test_the_numerics_import_neither_pyarrow_nor_the_results_adapter():
    from test_import_boundaries import CHECKED_PACKAGES, run_checker

    imported, violations = run_checker(CHECKED_PACKAGES, ["pyarrow", "flexgust_ros.recording"])
    assert set(CHECKED_PACKAGES) <= set(imported)
    assert violations == []
