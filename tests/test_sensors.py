"""Sensors: exact IMU kinematics of both plants, the sampling/noise/latency model, the sensor file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from flexgust_ros.analysis.turbulence import TurbulenceModel
from flexgust_ros.errors import ConfigError
from flexgust_ros.simulation import PlantKind, SimulationSettings, TurbulenceSettings, body_to_flight, build_simulator
from flexgust_ros.simulation.kinematics import attitude_quaternion
from flexgust_ros.simulation.sensors import (HISTORY_BLOCK_STEPS, IMU_CHANNELS, IMU_TRUTH, SENSOR_NPZ_KEYS, ImuSettings,
                                             SensorHistory, SensorModel, SensorSettings, StrainSettings,
                                             load_sensor_settings, sensor_generators, sensor_settings_from_dict)
from flexgust_ros.simulation.snapshot import Snapshot

REPO = Path(__file__).resolve().parents[1]
COL = {name: i for i, name in enumerate(IMU_TRUTH)}
F, W, Q, VEL, G = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), slice(13, 16)


@pytest.fixture(scope="module", params=[PlantKind.LINEAR, PlantKind.NONLINEAR], ids=lambda p: p.value)
def gust_run(request, paper_operating_point):
    """A 1-cos gust (1 m/s, H = 30 m) on either plant: the exact IMU values of every step."""
    turb = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=1.0, gradient_m=30.0, start_s=0.2)
    sim = build_simulator(paper_operating_point, SimulationSettings(plant=request.param, dt_s=0.005, turbulence=turb))
    snaps = [sim.step() for _ in range(1200)]  # 6 s: the gust passes in 2H/U = 4.9 s
    return sim, np.array([s.imu for s in snaps]), np.array([s.t_s for s in snaps])


@pytest.mark.parametrize("plant", [PlantKind.LINEAR, PlantKind.NONLINEAR], ids=lambda p: p.value)
def test_trim_specific_force_is_g_up_the_local_deformed_frame(paper_operating_point, plant):
    sim = build_simulator(paper_operating_point, SimulationSettings(
        plant=plant, turbulence=TurbulenceSettings(model=TurbulenceModel.NONE)))
    g0 = paper_operating_point.aircraft.flight.gravity_m_per_s2
    imu = sim.step().imu
    f = imu[:, F]
    # the size is g and its direction is against the local gravity of each station's deformed frame
    assert np.all(np.abs(np.linalg.norm(f, axis=1) - g0) < 1e-6 * g0)
    np.testing.assert_allclose(f, -g0 * imu[:, G], atol=1e-6 * g0)
    # in the flight frame it points straight up at every station (orientation and force agree)
    for row in imu:
        x, y, z, w = row[Q]
        Rq = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                       [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                       [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(Rq @ row[F], [0.0, 0.0, g0], atol=1e-6 * g0)
    assert np.abs(imu[:, W]).max() < 1e-12
    # the stations are not all alike: the wing bends up to the tips at trim (dihedral seen by the IMUs)
    assert np.ptp(imu[:, COL["f_y"]]) > 0.1 * g0


def test_quaternion_is_the_rotation_of_body_to_flight():
    rng = np.random.default_rng(3)
    for roll, pitch, heading in rng.uniform(-1.2, 1.2, size=(20, 3)):
        x, y, z, w = attitude_quaternion(roll, pitch, heading)
        Rq = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                       [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                       [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(Rq, body_to_flight(np.array([roll, pitch, heading])), atol=1e-12)


def test_gust_accelerometer_integrates_to_the_station_velocity_change(gust_run, paper_operating_point):
    sim, imu, t = gust_run
    g0 = paper_operating_point.aircraft.flight.gravity_m_per_s2
    dt = sim.description.dt_s
    v = imu[..., VEL]
    # dv/dt in the rotating station frame = (f + g0 g) - omega x v
    rate = imu[..., F] + g0 * imu[..., G] - np.cross(imu[..., W], v)
    integral = np.concatenate([np.zeros((1,) + v.shape[1:]), np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt, axis=0)])
    change = v - v[0]
    peak = np.abs(change).max(axis=0)  # per station and axis
    assert peak[:, 2].min() > 0.05  # the gust moves every station up and down by at least 5 cm/s
    err = np.abs(integral - change).max(axis=0)
    # trapezoidal integration error (O(dt^2)), far below the response itself
    assert np.all(err < 0.01 * peak.max(axis=0) + 1e-6), (err, peak)


def test_gust_gyro_is_the_rotation_rate_of_the_station_frame(gust_run):
    """The gravity direction is fixed in space, so in a station frame turning at omega it moves as
    g' = -omega x g: the gyro against the turning of the frame the model's g states see.  The linear
    plant holds it to first order, g' = -omega x g_trim (omega x (g - g_trim) is of second order, here
    as large as the small vertical part of the first-order term)."""
    sim, imu, t = gust_run
    dt = sim.description.dt_s
    g = imu[..., G]
    omega = imu[..., W]
    gdot = (g[2:] - g[:-2]) / (2 * dt)
    about = g[:1] if sim.description.plant is PlantKind.LINEAR else g[1:-1]
    predicted = -np.cross(omega[1:-1], about)
    scale = np.abs(predicted).max(axis=0)
    assert scale.max() > 1e-3  # the stations pitch and roll by more than a milliradian per second
    err = np.abs(gdot - predicted).max(axis=0)
    assert np.all(err < 0.02 * scale.max(axis=0) + 1e-7), (err, scale)


# ---------------------------------------------------------------------------------------- the measurement
class _Stub:
    """A snapshot with known exact values (all a sensor model reads of one)."""

    def __init__(self, k, n_imu, n_loads=8):
        self.imu = np.zeros((n_imu, len(IMU_TRUTH)))
        self.imu[:, :len(IMU_CHANNELS)] = k + np.arange(len(IMU_CHANNELS))
        self._loads = 1000.0 * k + np.arange(n_loads)

    def load_values(self, index):
        return self._loads[list(index)]


@pytest.fixture(scope="module")
def description(paper_operating_point):
    return build_simulator(paper_operating_point, SimulationSettings(
        turbulence=TurbulenceSettings(model=TurbulenceModel.NONE))).description


def _stub_snapshot(description, k, n_imu):
    s = _Stub(k, n_imu, description.outputs.n_loads)
    return s


def _run(description, settings, n, seed=1):
    model = SensorModel(description, settings, sensor_generators(seed))
    n_imu = len(description.imu_stations.names)
    return model, [model.update(_stub_snapshot(description, k, n_imu), k) for k in range(n)]


def test_noise_off_gives_the_exact_values_at_the_sample_steps(description):
    settings = SensorSettings(noise=False, imu=ImuSettings(sample_rate_hz=50.0),
                              strain=StrainSettings(sample_rate_hz=25.0))
    model, out = _run(description, settings, 40)
    lay = model.layout
    for k, s in enumerate(out):
        assert (s.imu is not None) == (k % 2 == 0)
        assert (s.strain is not None) == (k % 4 == 0)
        if s.imu is not None:
            np.testing.assert_array_equal(s.imu[:, 0], k)  # the exact value of this very step
            assert s.imu_t_s == pytest.approx(k * 0.01)
        if s.strain is not None:
            np.testing.assert_array_equal(s.strain, 1000.0 * k + np.array(lay.strain_index))
    assert lay.imu_variance == (0.0, 0.0) and lay.strain_variance == 0.0


@pytest.mark.parametrize("latency", [0, 1, 7])
def test_latency_is_exactly_the_configured_steps(description, latency):
    settings = SensorSettings(noise=False, imu=ImuSettings(latency_steps=latency),
                              strain=StrainSettings(sample_rate_hz=50.0, latency_steps=latency + 2))
    _, out = _run(description, settings, 30)
    for k, s in enumerate(out):
        if k < latency:
            assert s.imu is None
        else:
            np.testing.assert_array_equal(s.imu[:, 0], k - latency)
        j = k - latency - 2
        if j >= 0 and j % 2 == 0:
            assert s.strain[0] == pytest.approx(1000.0 * j, abs=100)
            assert s.strain_t_s == pytest.approx(j * 0.01)
        else:
            assert s.strain is None


def test_white_noise_psd_matches_the_density(description):
    density_a, density_g = 0.004, 3.3937e-4
    settings = SensorSettings(imu=ImuSettings(accel_bias_random_walk_m_per_s3_per_sqrt_hz=0.0,
                                              gyro_bias_random_walk_rad_per_s2_per_sqrt_hz=0.0,
                                              accel_noise_density_m_per_s2_per_sqrt_hz=density_a,
                                              gyro_noise_density_rad_per_s_per_sqrt_hz=density_g),
                              strain=StrainSettings(moment_bias_random_walk_n_m_per_sqrt_s=0.0))
    n = 2 ** 16
    _, out = _run(description, settings, n)
    err = np.array([s.imu[0, :6] for s in out]) - (np.arange(n)[:, None] + np.arange(6))
    fs = 100.0
    f, p = signal.welch(err, fs=fs, nperseg=1024, axis=0, return_onesided=False)
    # two-sided density: sigma_w^2.  n / 512 - 1 = 127 half-overlapping segments averaged over 1024 bins:
    # the mean over the bins has a relative sampling error well below 1 %
    mean = p.mean(axis=0)
    np.testing.assert_allclose(mean[:3], density_a ** 2, rtol=0.03)
    np.testing.assert_allclose(mean[3:], density_g ** 2, rtol=0.03)
    # and it is flat (white): the low and the high half of the band agree
    lo, hi = p[np.abs(f) < 25].mean(axis=0), p[np.abs(f) >= 25].mean(axis=0)
    np.testing.assert_allclose(lo, hi, rtol=0.05)
    assert np.all(err[:, :] != 0)


def test_bias_random_walk_increments(description):
    rw = 0.006
    settings = SensorSettings(imu=ImuSettings(accel_noise_density_m_per_s2_per_sqrt_hz=0.0,
                                              gyro_noise_density_rad_per_s_per_sqrt_hz=0.0,
                                              accel_bias_random_walk_m_per_s3_per_sqrt_hz=rw))
    n = 20000
    _, out = _run(description, settings, n)
    bias = np.array([s.imu[0, 0] for s in out]) - np.arange(n)
    steps = np.diff(bias)
    # increments per sample: sigma_b sqrt(1 / f_s); relative sampling error of a variance ~ sqrt(2 / n) = 1 %
    assert np.var(steps) == pytest.approx(rw ** 2 / 100.0, rel=0.05)


def test_noise_is_seeded_and_separate_from_the_gust_stream(description):
    settings = SensorSettings()
    _, a = _run(description, settings, 50, seed=4)
    _, b = _run(description, settings, 50, seed=4)
    _, c = _run(description, settings, 50, seed=5)
    assert all(np.array_equal(x.imu, y.imu) and np.array_equal(x.strain, y.strain) for x, y in zip(a, b))
    assert not np.array_equal(a[10].imu, c[10].imu)
    imu_rng, _ = sensor_generators(4)
    assert not np.array_equal(imu_rng.standard_normal(8), np.random.default_rng(4).standard_normal(8))
    # a reset with the seed's generators repeats the noise (what the node's reset does)
    model, first = _run(description, settings, 30, seed=4)
    model.reset(sensor_generators(4))
    n_imu = len(description.imu_stations.names)
    again = [model.update(_stub_snapshot(description, k, n_imu), k) for k in range(30)]
    assert all(np.array_equal(x.imu, y.imu) and np.array_equal(x.strain, y.strain) for x, y in zip(first, again))


@pytest.mark.parametrize("imu_hz, imu_latency, strain_hz, strain_latency", [
    (100.0, 0, 100.0, 0), (50.0, 3, 25.0, 1), (25.0, 37, 100.0, 100), (100.0, 1, 12.5, 9)])
def test_a_block_of_steps_measures_as_step_by_step(description, imu_hz, imu_latency, strain_hz, strain_latency):
    """update_block (what SensorHistory uses) over blocks of every size, latencies longer than a block
    included, publishes what update does step by step, bit for bit, noise and bias on."""
    settings = SensorSettings(imu=ImuSettings(sample_rate_hz=imu_hz, latency_steps=imu_latency),
                              strain=StrainSettings(sample_rate_hz=strain_hz, latency_steps=strain_latency))
    n = 400
    n_imu = len(description.imu_stations.names)
    model, steps = _run(description, settings, n, seed=6)
    block = SensorModel(description, settings, sensor_generators(6))
    lay = block.layout
    sizes = np.random.default_rng(0).integers(1, 60, 40)
    k0, got = 0, {"imu": [], "imu_k": [], "strain": [], "strain_k": []}
    for size in sizes:
        size = int(min(size, n - k0))
        if size == 0:
            break
        at_imu, at_strain = block.take_steps(k0, size)
        snaps = [_stub_snapshot(description, k, n_imu) for k in range(k0, k0 + size)]
        imu_exact = np.array([snaps[i].imu[list(lay.imu_index), :len(IMU_CHANNELS)] for i in at_imu])
        strain_exact = np.array([snaps[i].load_values(lay.strain_index) for i in at_strain])
        imu, ji, strain, js = block.update_block(k0, size, imu_exact, strain_exact)
        got["imu"] += list(imu)
        got["strain"] += list(strain)
        got["imu_k"] += list(ji + imu_latency)
        got["strain_k"] += list(js + strain_latency)
        k0 += size
    assert k0 == n
    want_imu = [(k, x.imu, x.imu_t_s) for k, x in enumerate(steps) if x.imu is not None]
    want_strain = [(k, x.strain, x.strain_t_s) for k, x in enumerate(steps) if x.strain is not None]
    assert got["imu_k"] == [k for k, _, _ in want_imu] and got["strain_k"] == [k for k, _, _ in want_strain]
    assert np.array(got["imu"]).tobytes() == np.array([v for _, v, _ in want_imu]).tobytes()
    assert np.array(got["strain"]).tobytes() == np.array([v for _, v, _ in want_strain]).tobytes()


@pytest.mark.parametrize("plant", [PlantKind.LINEAR, PlantKind.NONLINEAR], ids=lambda p: p.value)
def test_the_history_measures_the_node_s_samples(paper_operating_point, plant):
    """SensorHistory evaluates the exact values of a block of snapshots at once; its samples are
    those of SensorModel.update step by step (the node's path) to rounding, with the same times."""
    sim = build_simulator(paper_operating_point, SimulationSettings(plant=plant, turbulence=TurbulenceSettings(
        model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=1.0, start_s=0.05)))
    settings = SensorSettings(imu=ImuSettings(sample_rate_hz=50.0, latency_steps=1),
                              strain=StrainSettings(sample_rate_hz=25.0))
    history = SensorHistory(SensorModel.from_seed(sim.description, settings, 2))
    per_step = SensorModel.from_seed(sim.description, settings, 2)
    imu, imu_t, strain, strain_t = [], [], [], []
    for k in range(HISTORY_BLOCK_STEPS + 90 if plant is PlantKind.LINEAR else 90):
        snap = sim.step()
        history(snap)
        s = per_step.update(snap, k)
        if s.imu is not None:
            imu.append(s.imu)
            imu_t.append(s.imu_t_s)
        if s.strain is not None:
            strain.append(s.strain)
            strain_t.append(s.strain_t_s)
    z = history.npz_arrays()
    assert z["imu_t_s"].tobytes() == np.array(imu_t).tobytes() and z["strain_t_s"].tobytes() == np.array(strain_t).tobytes()
    imu = np.array(imu)
    assert z["imu"].shape == imu.shape and np.ptp(imu[:, :, 2]) > 1e-3  # the gust moves the accelerometers
    np.testing.assert_allclose(z["imu"], imu, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(z["strain"], np.array(strain), rtol=1e-12, atol=1e-9)
    # the exact values of a block, against the snapshots' own
    snaps = [sim.step() for _ in range(20)]
    batch = Snapshot.evaluate_imu(snaps)
    np.testing.assert_allclose(batch, np.array([s.imu for s in snaps]), rtol=1e-12, atol=1e-12)


def test_sensors_do_not_change_the_gust_of_a_seed(paper_operating_point):
    settings = SimulationSettings(turbulence=TurbulenceSettings(model=TurbulenceModel.NON_UNIFORM, seed=3))
    plain = build_simulator(paper_operating_point, settings)
    with_sensors = build_simulator(paper_operating_point, settings)
    model = SensorModel(with_sensors.description, SensorSettings(), sensor_generators(3))
    for k in range(50):
        a, b = plain.step(), with_sensors.step()
        model.update(b, k)
        np.testing.assert_array_equal(a.gust_mps, b.gust_mps)
        np.testing.assert_array_equal(a.rigid, b.rigid)


# ---------------------------------------------------------------------------------------- the sensor file
def test_default_file_is_the_defaults():
    assert load_sensor_settings(REPO / "config" / "sensors.yaml") == SensorSettings()


@pytest.mark.parametrize("block, match", [
    ({"imu": {"sample_rate": 100.0}}, "unknown key 'imu.sample_rate'"),
    ({"strain": {"moment_noise_density_n_m_per_sqrt_hz": -1.0}}, "expected a value >= 0"),
    ({"imu": {"latency_steps": 101}}, "latency_steps = 101: expected 0 .. latency_buffer_steps = 100"),
    ({"colour": 1}, "unknown key 'colour'"),
])
def test_bad_sensor_blocks_are_refused(block, match):
    with pytest.raises(ConfigError, match=match):
        sensor_settings_from_dict({"sensors": block})


def test_rates_and_stations_are_checked_against_the_plant(description):
    for settings, match in [
        (SensorSettings(imu=ImuSettings(sample_rate_hz=30.0)), "sample_rate_hz = 30: expected a divisor of the step rate 100 Hz"),
        (SensorSettings(imu=ImuSettings(stations=("nose",))), "unknown station 'nose'"),
        (SensorSettings(strain=StrainSettings(stations=("F3@16r",))), "'F3@16r': expected a moment"),
    ]:
        with pytest.raises(ConfigError, match=match):
            SensorModel(description, settings, sensor_generators(1))


def test_cli_refuses_a_bad_sensor_file_with_one_line(tmp_path):
    bad = tmp_path / "sensors.yaml"
    bad.write_text("sensors:\n  imu:\n    sample_rate_hz: 33.0\n")
    out = tmp_path / "run.npz"
    p = subprocess.run([sys.executable, "-m", "flexgust_ros.cli", "simulate", "--duration-s", "0.1", "--sensors",
                        str(bad), "--npz", str(out)], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "sample_rate_hz = 33" in lines[0], p.stderr
    assert list(tmp_path.iterdir()) == [bad]  # nothing half-written


def test_cli_writes_the_sensor_samples_to_the_npz_and_the_result_file(tmp_path):
    from flexgust_ros.recording.results import read_results

    out, arrows = tmp_path / "run.npz", tmp_path / "run.arrows"
    p = subprocess.run([sys.executable, "-m", "flexgust_ros.cli", "simulate", "--duration-s", "0.2", "--gust-model",
                        "none", "--sensors", str(REPO / "config" / "sensors.yaml"), "--npz", str(out),
                        "--out", str(arrows)], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    f = read_results(arrows)
    with np.load(out) as z:
        # the streamed samples are those the whole history kept for the .npz, bit for bit
        assert set(f.sensors) == set(SENSOR_NPZ_KEYS) <= set(z.files)
        for key in SENSOR_NPZ_KEYS:
            assert f.sensors[key].tobytes() == z[key].tobytes() and f.sensors[key].shape == z[key].shape, key
        assert z["imu"].shape == (20, 5, len(IMU_CHANNELS)) and z["strain"].shape == (20, 4)
        assert list(z["imu_labels"]) == ["imu/left_pod", "imu/center_pod", "imu/right_pod", "imu/left_tip",
                                         "imu/right_tip"]
        np.testing.assert_allclose(z["imu_t_s"], 0.01 * np.arange(20))
        # no gust: the centre pod's accelerometer reads g up to its noise (sigma 0.04 m/s^2 at 100 Hz)
        g0 = 9.80665
        f = z["imu"][:, 1, :3]
        assert abs(np.linalg.norm(f, axis=1).mean() - g0) < 0.05
        assert 0.01 < np.std(f[:, 2]) < 0.1
        np.testing.assert_allclose(z["strain"][:, 0], z["loads"][:, 1, list(z["load_names"][60:120]).index("M2@16r")],
                                   atol=50)


def test_node_session_samples_restarts_and_rebuilds_its_sensors(paper_operating_point):
    """The node's SimSession (plain Python): a sample per step from its snapshots, the same samples
    after a reset, sensors rebuilt on the simulator of a retrim (seeded from its gust seed)."""
    import types

    from flexgust_ros.ros.session import SimSession

    def built(seed):
        sim = build_simulator(paper_operating_point, SimulationSettings(
            turbulence=TurbulenceSettings(model=TurbulenceModel.UNIFORM, seed=seed)))
        return types.SimpleNamespace(sim=sim)

    session = SimSession(built(2), [""], ("a", "b", "c"), lambda *a: None, lambda exc: None)
    session.set_sensors(SensorSettings(imu=ImuSettings(latency_steps=1)))

    def samples(n):
        out = []
        for _ in range(n):
            snap, _ = session.step(0)
            s = session.sensor_sample
            out.append(None if s.imu is None else s.imu.copy())
            assert snap is not None
        return out

    first = samples(10)
    assert first[0] is None and all(s is not None for s in first[1:])  # one step of latency
    session.sim.reset()
    session.restart()
    assert all(np.array_equal(a, b) for a, b in zip(first[1:], samples(10)[1:]))  # the same noise again
    session.adopt(built(9), "off")
    assert session.sensors.description is session.sim.description
    other = samples(10)
    assert not np.array_equal(other[5], first[5])  # another seed: another noise (and gust)
