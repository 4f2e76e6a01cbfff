"""The time-domain gust simulation (docs/physics.md#time-domain): what each test proves.

1. Integration is exact: the aircraft's own discrete modal system equals ``scipy.linalg.expm`` of
   its augmented matrix over a slice of steps; a 1-cos gust response equals an independent BDF2
   integration of the descriptor matrices lin.A, lin.B, lin.G with the Sears states appended.
2. The world shape: a rigid roll rotates the trim shape about the reference node.
3. The sampling-error formula reproduces the documented 1.0 % at 48 h for the gust itself.
4. ``flexgust simulate``: the .rrd holds wing, loads and gust over the whole run, the .npz holds
   the documented arrays, the JSON carries the comparison; bad input is one line, exit status 2.

What every plant must do (per step against batch, determinism, actuators, thrust, the description)
is tested against the Simulator interface in test_plants.py; the statistical cross-check against the
frequency domain is in test_simulation_statistics.py (slow).
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexgust_ros import cli
from flexgust_ros.analysis import propagation
from flexgust_ros.analysis.frequency import strip_geometry
from flexgust_ros.analysis.outputs import output_row
from flexgust_ros.analysis.sears import BERCI_RIGHI_A, BERCI_RIGHI_B
from flexgust_ros.analysis.spectra import von_karman_psd
from flexgust_ros.analysis.turbulence import TurbulenceModel
from flexgust_ros.config import FT_M
from flexgust_ros.errors import InputError
from flexgust_ros.blas import blas_threads, openblas_handles
from flexgust_ros.simulation import (NPZ_KEYS, LinearPlant, OperatingPoint, TurbulenceSettings,
                                     rms_relative_standard_error, world_points)
from modal_reference import simulate

#: expm of the augmented matrix and the closed-form ZOH are both exact; rounding over 60 steps
EXPM_RTOL = 1e-9
#: 1-cos against BDF2 at 1 ms: max |error| / peak (required: 1 %; measured 0.37 % at H = 30 ft,
#: the residualisation of modes above 100 rad/s excited by the held gust; 0.03 % at 200 ft)
ONE_COS_TOL = 0.01
#: per step against batch: GEMV vs GEMM + blocked scan, a few ulp per step
INTERFACE_RTOL = 1e-10
CLI = [sys.executable, "-m", "flexgust_ros.cli"]


@pytest.fixture(scope="module")
def base(paper_aircraft, paper_trim, paper_linear, paper_modes):
    """Trim, linear model and modes of the paper's aircraft (250 lb centre pod), shared by the run."""
    return paper_aircraft, paper_trim, paper_linear, paper_modes


@pytest.fixture(scope="module")
def sim(paper_operating_point):
    return LinearPlant(paper_operating_point, dt_s=0.01, turbulence=TurbulenceSettings(seed=7))


@pytest.fixture(scope="module")
def one_cos_sim(paper_operating_point):
    s = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=FT_M, gradient_m=30 * FT_M,
                           start_s=1.0)
    return LinearPlant(paper_operating_point, dt_s=0.01, turbulence=s)


# ---------------------------------------------------------------------------------------------
# 1. Exactness
# ---------------------------------------------------------------------------------------------

def test_discrete_system_equals_expm_of_the_augmented_matrix(sim):
    """z' = Am z + Bm u with u held: [[Phi, Gamma], [0, I]] = expm([[Am, Bm], [0, 0]] dt)."""
    system, d = sim.gust_system.system, sim.discrete
    n_z, n_u = system.n_states, system.n_inputs
    M = np.zeros((n_z + n_u, n_z + n_u))
    M[:n_z, :n_z] = system.Am
    M[:n_z, n_z:] = system.Bm
    E = sla.expm(M * sim.dt_s)
    Phi, Gamma = E[:n_z, :n_z], E[:n_z, n_z:]
    assert np.allclose(d.Phi, Phi, rtol=0, atol=EXPM_RTOL)
    assert np.abs(d.Gamma - Gamma).max() <= EXPM_RTOL * np.abs(Gamma).max()
    # and the propagation over a slice of steps, inputs of realistic size (gust 0.3 m/s, flaps 1 deg)
    rng = np.random.default_rng(3)
    n = 60
    u = np.zeros((n, n_u))
    sl = sim.gust_system.input_slices
    u[:, sl["gust"]] = 0.3 * rng.standard_normal((n, sim.gust_system.n_strips))
    u[:, sl["flap"]] = math.radians(1.0) * rng.standard_normal((n, len(sim.description.surface_names)))
    z = np.zeros(n_z)
    y_ref = np.empty((n, system.n_outputs))
    for k in range(n):
        y_ref[k] = system.Cm @ z + system.Dm @ u[k]
        z = Phi @ z + Gamma @ u[k]
    y = simulate(d, u).y
    stepper = propagation.Stepper(d)
    y_step = np.array([stepper.step(u[k]) for k in range(n)])
    osl = sim.gust_system.output_slices
    for group in ("loads", "rigid", "vz", "shape"):
        rows = osl[group]
        scale = np.abs(y_ref[:, rows]).max()
        assert np.abs(y[:, rows] - y_ref[:, rows]).max() <= EXPM_RTOL * scale, group
        assert np.abs(y_step[:, rows] - y_ref[:, rows]).max() <= EXPM_RTOL * scale, group


def bdf2_reference(lin, aircraft, gust, t_end_s, h_s, output, wash=None):
    """Independent reference: the descriptor system of eq. 40 plus six Berci-Righi states per strip,

        [A 0; 0 I] [x; z]' + [B, -G_s C_z; 0, diag(a)] [x; z] = [0; 1] w(t),

    integrated by BDF2 at step h with one sparse LU (no eigen-decomposition, no residualisation).
    The Sears terms come straight from the published coefficients: z_i' = -a_i z_i + w with
    a_i = b_i U / b, and the strip lift 2 pi rho U b sum_i A_i a_i z_i.  ``gust(t)`` is the
    spanwise-uniform gust [m/s], ``wash`` (n_strips,) the normal wash of each strip per unit gust
    (the projection; default 1); returns ``output @ x`` at t = 0, h, 2h, ...
    """
    n = lin.n_states
    U, b = aircraft.flight.airspeed_m_per_s, aircraft.aero.semichord_m
    rho = aircraft.flight.air_density_kg_per_m3
    weights = np.array(BERCI_RIGHI_A) / np.sum(BERCI_RIGHI_A)
    rates = np.array(BERCI_RIGHI_B) * U / b
    n_strips, n_g = lin.model.geometry.n_elements, rates.size
    Cz = sp.kron(sp.eye(n_strips), (2 * math.pi * rho * U * b * weights * rates)[None, :])
    A = sp.block_diag([sp.csr_matrix(lin.A), sp.eye(n_strips * n_g)]).tocsc()
    B = sp.bmat([[sp.csr_matrix(lin.B), -sp.csr_matrix(lin.input_matrix("strip_load")) @ Cz],
                 [None, sp.diags(np.tile(rates, n_strips))]]).tocsc()
    wash = np.ones(n_strips) if wash is None else np.asarray(wash)
    forcing = np.concatenate([np.zeros(n), np.repeat(wash, n_g)])
    lu = spla.splu(((1.5 / h_s) * A + B).tocsc())
    n_steps = int(round(t_end_s / h_s))
    x_prev = x = np.zeros(n + n_strips * n_g)  # at rest before the gust: x(-h) = x(0) = 0 exactly
    out = [0.0]
    for k in range(1, n_steps + 1):
        x_prev, x = x, lu.solve(forcing * gust(k * h_s) + A @ ((4.0 * x - x_prev) / (2.0 * h_s)))
        out.append(output @ x[:n])
    return np.array(out)


@pytest.mark.parametrize("gradient_ft", [30.0, 200.0])
def test_one_minus_cosine_equals_bdf2_reference(one_cos_sim, base, gradient_ft):
    """Same input (the simulation's held 1-cos samples), same linear system, BDF2 at 1 ms."""
    aircraft, _, lin, _ = base
    sim = one_cos_sim
    sim.set_turbulence(TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=FT_M,
                                          gradient_m=gradient_ft * FT_M, start_s=1.0))
    U = aircraft.flight.airspeed_m_per_s
    n = int(round((1.0 + 2 * gradient_ft * FT_M / U + 5.0) / sim.dt_s))
    record = sim.run(n)
    m2 = record.perturbation("M2@16r")
    w = record.gust_mps[:, 0]
    assert np.all(record.gust_mps == w[:, None]) and w.max() == pytest.approx(FT_M, rel=1e-3)

    def held(t):  # the zero-order hold of the simulation's samples, right-continuous
        return w[min(int(math.floor(t / sim.dt_s + 1e-9)), n - 1)]

    h = 1e-3
    row, _ = output_row("M2@16r", lin)
    wash = strip_geometry(lin).projection(sim.projection)
    ref = bdf2_reference(lin, aircraft, held, (n - 1) * sim.dt_s, h, row, wash)[::int(round(sim.dt_s / h))]
    error = np.abs(m2 - ref).max() / np.abs(ref).max()
    print(f"H = {gradient_ft:g} ft: peak M2 perturbation {np.abs(ref).max():.2f} N m, "
          f"max |error| / peak = {error:.2e}")
    assert error < ONE_COS_TOL


def test_one_minus_cosine_converges_to_the_smooth_gust(base):
    """At dt = 2 ms the held gust is close to the smooth 1-cos: the response is within 1 % of BDF2
    fed with the continuous gust (measured 0.24 % at H = 30 ft; 1.2 % at dt = 10 ms)."""
    aircraft, trim, lin, modes = base
    H = 30 * FT_M
    s = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=FT_M, gradient_m=H, start_s=1.0)
    sim = LinearPlant(OperatingPoint.solve(aircraft, trim=trim, lin=lin, modes=modes), dt_s=0.002, turbulence=s)
    U = aircraft.flight.airspeed_m_per_s
    n = int(round((1.0 + 2 * H / U + 5.0) / sim.dt_s))
    m2 = sim.run(n).perturbation("M2@16r")

    def smooth(t):
        x = U * (t - 1.0)
        return 0.5 * FT_M * (1 - math.cos(math.pi * x / H)) if 0.0 <= x <= 2 * H else 0.0

    row, _ = output_row("M2@16r", lin)
    wash = strip_geometry(lin).projection(sim.projection)
    ref = bdf2_reference(lin, aircraft, smooth, (n - 1) * sim.dt_s, 1e-3, row, wash)[::2]
    error = np.abs(m2 - ref).max() / np.abs(ref).max()
    print(f"dt = 2 ms against the smooth gust: max |error| / peak = {error:.2e}")
    assert error < ONE_COS_TOL


# ---------------------------------------------------------------------------------------------
# 2. The world shape
# ---------------------------------------------------------------------------------------------

def test_shape_in_the_world_frame(sim):
    """At trim the world shape is the trim shape; a rigid roll rotates it about the reference node."""
    pts = world_points(sim.description.trim.shape_m, sim.description.trim.attitude_rad, np.zeros(3), sim.description.trim.attitude_rad)
    assert np.allclose(pts, sim.description.trim.shape_m, atol=1e-12)
    roll = sim.description.trim.attitude_rad + np.array([0.1, 0.0, 0.0])
    pts = world_points(sim.description.trim.shape_m, roll, np.array([1.0, 2.0, 3.0]), sim.description.trim.attitude_rad)
    assert np.allclose(np.linalg.norm(pts - [1.0, 2.0, 3.0], axis=1), np.linalg.norm(sim.description.trim.shape_m, axis=1))
    left_tip = pts[0] - [1.0, 2.0, 3.0]  # y > 0 is the left tip; a positive roll lifts it
    assert left_tip[2] > sim.description.trim.shape_m[0, 2]


def test_bad_construction_arguments(base):
    aircraft, trim, lin, modes = base
    for dt in (0.0, -0.01, 0.2, float("nan")):
        with pytest.raises(InputError, match="time step"):
            LinearPlant(OperatingPoint.solve(aircraft, trim=trim, lin=lin, modes=modes), dt_s=dt)
    with pytest.raises(InputError, match="sigma_mps"):
        TurbulenceSettings(sigma_mps=0.0)
    with pytest.raises(InputError, match="length_scale_m"):
        TurbulenceSettings(length_scale_m=-1.0)
    with pytest.raises(InputError, match="seed"):
        TurbulenceSettings(seed=-1)


# ---------------------------------------------------------------------------------------------
# 3. Sampling error of an RMS
# ---------------------------------------------------------------------------------------------

def test_rms_standard_error_reproduces_the_reference_value():
    """docs/physics.md#statistics-check-values: the Von Karman gust itself (L = 2500 ft, U = 40 ft/s) has
    int rho^2 d tau = 33.4 s, i.e. a 1-sigma error of sigma_hat of 1.0 % at 48 h (2.4 % at 8 h)."""
    omega = np.concatenate([[0.0], np.geomspace(1e-6, 1e3, 20001)])
    psd = von_karman_psd(omega, 1.0, 2500.0 * FT_M, 40.0 * FT_M)[:, None]
    assert rms_relative_standard_error(omega[1:], psd[1:], 48 * 3600.0)[0] == pytest.approx(0.0098, abs=2e-4)
    assert rms_relative_standard_error(omega[1:], psd[1:], 8 * 3600.0)[0] == pytest.approx(0.024, abs=5e-4)


def test_blas_threads_restores_the_previous_count():
    with blas_threads(2):  # the tests run with one thread (conftest): start from another count
        before = [get() for get, _ in openblas_handles()]
        assert before and all(n == 2 for n in before)
        with blas_threads(1):
            assert all(get() == 1 for get, _ in openblas_handles())
        assert [get() for get, _ in openblas_handles()] == before


# ---------------------------------------------------------------------------------------------
# 4. The command line
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def simulate_run(tmp_path_factory):
    """One 20 s run of `flexgust simulate` writing .rrd, .npz and JSON (about 20 s)."""
    d = tmp_path_factory.mktemp("simulate")
    rrd, npz = d / "run.rrd", d / "run.npz"
    p = subprocess.run(CLI + ["simulate", "--duration-s", "20", "--seed", "3", "--rrd", str(rrd), "--npz", str(npz),
                              "--json"], capture_output=True, text=True, timeout=600)
    return p, rrd, npz, d


def test_simulate_json(simulate_run):
    p, _, _, _ = simulate_run
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""  # no progress bar when stderr is not a terminal
    doc = json.loads(p.stdout)
    assert doc["settings"]["n_steps"] == 2000 and doc["settings"]["seed"] == 3
    assert doc["outputs"] == {"midspan_bending_moment": "M2@16r", "midspan_shear": "F3@16r",
                              "tip_vertical_velocity": "vz@31", "tip_deflection": "dz@31", "tip_twist": "twist@31",
                              "outer_panel_dihedral": "dihedral@r", "angle_of_attack": "alpha"}
    m = doc["rms"]["midspan_bending_moment"]
    for key in ("time_domain_rms_n_m", "frequency_domain_rms_n_m", "standard_error_n_m", "time_domain_rms_lb_ft",
                "ratio", "ratio_standard_error", "sampled_system_rms_n_m"):
        assert math.isfinite(m[key]), key
    assert m["ratio"] == pytest.approx(m["time_domain_rms_n_m"] / m["frequency_domain_rms_n_m"])
    assert doc["rms"]["tip_vertical_velocity"]["unit"] == "m/s"
    assert "time_domain_rms_m_per_s" in doc["rms"]["tip_vertical_velocity"]
    assert doc["statistics_record"]["transient_included"] is True  # 20 s is shorter than 20 time constants


def test_simulate_npz_holds_the_documented_arrays(simulate_run):
    p, _, npz, d = simulate_run
    assert p.returncode == 0, p.stderr
    with np.load(npz) as f:
        assert set(f.files) == set(NPZ_KEYS)
        n = 2000
        assert f["t_s"].shape == (n,) and f["t_s"][-1] == pytest.approx(19.99)
        assert f["gust_mps"].shape == (n, 30) and f["strip_y_m"].shape == (30,)
        assert f["loads"].shape == (n, 4, 60)
        assert list(f["load_quantities"]) == ["M1", "M2", "M3", "F3"]
        assert f["load_names"].shape == (240,) and f["load_station_m"].shape == (60,)
        names = list(f["load_names"])
        i = names.index("M2@16r")
        assert np.array_equal(f["loads"].reshape(n, -1)[:, i], f["midspan_bending_moment_nm"])
        assert f["controls_rad"].shape == (n, 6) and f["surface_names"].shape == (6,)
        assert f["rigid"].shape == (n, 9) and list(f["rigid_names"])[:3] == ["u", "v", "w"]
        assert f["vz_mps"].shape == (n, 31) and np.array_equal(f["vz_mps"][:, -1], f["tip_vertical_velocity_mps"])
        assert int(f["seed"]) == 3
        settings = json.loads(str(f["settings_json"]))
        assert settings["dt_s"] == 0.01 and settings["model"] == "non_uniform"
    assert not list(d.glob(".*.tmp"))  # no temporary file left behind


def test_simulate_rrd_holds_wing_loads_and_gust_over_the_whole_run(simulate_run):
    from flexgust_ros.recording.rerun_sink import ENTITY_PATHS, read_entity, spanwise_path

    p, rrd, npz, _ = simulate_run
    assert p.returncode == 0, p.stderr
    for key, column, rows in (("wing", "LineStrips3D:strips", 1000), ("bending_moment", "Scalars:scalars", 2000),
                              ("gust_arrows", "Arrows3D:vectors", 1000), ("pods", "Points3D:positions", 1000),
                              ("attitude", "Scalars:scalars", 2000)):
        t, cols = read_entity(rrd, ENTITY_PATHS[key])
        assert t.size == rows, key
        assert t[0] == 0.0 and t[-1] == pytest.approx(19.99 if rows == 2000 else 19.98), key
        assert column in cols, (key, list(cols))
    t, cols = read_entity(rrd, ENTITY_PATHS["wing"])
    strip = np.array(cols["LineStrips3D:strips"][-1][0])
    assert strip.shape == (31, 3)
    t, cols = read_entity(rrd, ENTITY_PATHS["bending_moment"])
    with np.load(npz) as f:
        assert np.allclose(np.array(cols["Scalars:scalars"])[:, 0], f["midspan_bending_moment_nm"])
    t, cols = read_entity(rrd, spanwise_path("M2"))
    assert t.size == 200 and np.array(cols["LineStrips2D:strips"][0][0]).shape == (60, 2)
    from rerun.chunk import RrdReader

    assert len(RrdReader(str(rrd)).blueprints()) == 1


@pytest.mark.parametrize("flush", [{"flush_every_s": 0.5}, {"max_latency_s": 1e-9}, "file"],
                         ids=["sim_time", "wall_latency", "file_policy"])
def test_per_step_rerun_logging(sim, tmp_path, flush, monkeypatch):
    """Whatever triggers the flushes (0.5 s of simulated time, a wall latency so short that every
    step is sent alone, or the file policy: nothing sent before close, the snapshots evaluated every
    EVALUATE_ROWS steps), the recording holds every step once."""
    from flexgust_ros.recording import rerun_sink
    from flexgust_ros.recording.rerun_sink import ENTITY_PATHS, RerunSink, open_recording, read_entity

    if flush == "file":
        monkeypatch.setattr(rerun_sink, "EVALUATE_ROWS", 32)
        flush = rerun_sink.FILE_FLUSH_POLICY
    sim.reset()
    path = tmp_path / "steps.rrd"
    rec = open_recording(path)
    sink = RerunSink.for_simulation(rec, sim, rate_hz=25.0, **flush)
    snaps = []
    for k in range(130):
        snaps.append(sim.step())
        sink.log_snapshot(snaps[-1])
        if flush.get("max_latency_s") == 1e-9:
            assert not sink._snaps  # sent at once
        if flush is rerun_sink.FILE_FLUSH_POLICY:
            assert len(sink._snaps) == (k + 1) % 32 and sink._pending_rows == (k + 1) // 32 * 32
    sink.close()
    rec.disconnect()
    t, cols = read_entity(path, ENTITY_PATHS["bending_moment"])
    assert t.size == 130 and t[-1] == pytest.approx(1.29)
    assert np.allclose(np.array(cols["Scalars:scalars"])[:, 0], [s.loads[1, 30] for s in snaps])
    t, cols = read_entity(path, ENTITY_PATHS["wing"])
    assert np.allclose(t, np.arange(0, 130, 4) * 0.01)
    sim.reset()


def _main_one_line(capsys, *argv):
    rc = cli.main(list(argv))
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    return rc, lines


@pytest.mark.parametrize("args, match", [
    (("--dt-s", "0"), "0 < dt <= 0.1"),
    (("--dt-s", "-0.01"), "0 < dt <= 0.1"),
    (("--dt-s", "0.2"), "0 < dt <= 0.1"),
    (("--duration-s", "0"), "0 < T <= 172800"),
    (("--duration-s", "2e5"), "0 < T <= 172800"),
    (("--duration-s", "nan"), "0 < T <= 172800"),
    (("--sigma-fps", "0"), "RMS gust velocity > 0"),
    (("--sigma-fps", "-1"), "RMS gust velocity > 0"),
    (("--length-scale-ft", "0"), "length scale > 0"),
    (("--gust-model", "dryden"), "expected one of non_uniform, uniform, discrete"),
    (("--gust-gradient-ft", "0"), "gradient > 0"),
    (("--npz", "/nonexistent-dir/run.npz"), "does not exist"),
    (("--npz", "/proc/run.npz"), "cannot write"),
    (("--rrd", "/tmp"), "is a directory"),
    (("--dt-s", "abc"), "invalid float value"),
])
def test_simulate_bad_input_is_one_line_and_status_2(capsys, args, match):
    rc, lines = _main_one_line(capsys, "simulate", *args)
    assert rc == 2
    assert len(lines) == 1 and match in lines[0], lines


def test_simulate_bad_input_exit_status_of_the_process(tmp_path):
    p = subprocess.run(CLI + ["simulate", "--sigma-fps", "0", "--npz", str(tmp_path / "x.npz")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.npz").exists()


def test_recordings_of_the_same_run_are_equal(sim, tmp_path):
    """log_time and log_tick are off and the recording id fixed: two recordings of the same seed
    hold the same data (`rerun rrd compare --unordered`), another seed differs."""
    from pathlib import Path

    from flexgust_ros.recording.rerun_sink import RerunSink, open_recording

    paths = []
    for seed in (7, 7, 8):
        sim.reset(seed=seed)
        record = sim.run(300, shape_stride=2)
        path = tmp_path / f"run{len(paths)}.rrd"
        rec = open_recording(path)
        sink = RerunSink.for_simulation(rec, sim)
        sink.log_record(record)
        sink.close()
        rec.disconnect()
        paths.append(path)
    sim.reset(seed=7)
    rerun_cli = Path(sys.executable).with_name("rerun")
    if not rerun_cli.exists():
        pytest.skip("the rerun command-line tool is not installed beside the interpreter")
    same = subprocess.run([str(rerun_cli), "rrd", "compare", "--unordered", str(paths[0]), str(paths[1])],
                          capture_output=True, text=True, timeout=120)
    assert same.returncode == 0, same.stderr[-2000:]
    other = subprocess.run([str(rerun_cli), "rrd", "compare", "--unordered", str(paths[0]), str(paths[2])],
                           capture_output=True, text=True, timeout=120)
    assert other.returncode != 0


def test_missing_rerun_is_a_named_error(monkeypatch):
    from flexgust_ros.errors import FlexgustError
    from flexgust_ros.recording import rerun_sink

    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(rerun_sink.RerunUnavailableError, match="pip install rerun-sdk") as info:
        rerun_sink.open_recording()
    assert isinstance(info.value, FlexgustError)


def test_simulate_the_nonlinear_plant_reports_the_geometry_outputs():
    p = subprocess.run(CLI + ["simulate", "--plant", "nonlinear", "--gust-model", "one_minus_cosine", "--duration-s", "5",
                              "--gust-amplitude-fps", "2", "--json"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["settings"]["plant"] == "nonlinear" and doc["stopped"] is None and doc["rms"] is None
    assert doc["outputs"]["tip_deflection"] == "dz@31" and doc["outputs"]["angle_of_attack"] == "alpha"
    peaks = doc["peak_perturbation"]
    assert peaks["tip_deflection"]["value_m"] > 0 and peaks["angle_of_attack"]["value_deg"] > 0.5
    assert 1.0 <= doc["run"]["newton_iterations_per_step"] < 10


def test_simulate_an_unstable_trim_skips_only_the_frequency_domain(tmp_path):
    """At 350 lb the phugoid is unstable: a stochastic run still runs and says in one line why there
    is no comparison; a 1-cos run that diverges stops with exit status 1, one line on stderr, and the
    .npz holds every step up to the last one inside the range."""
    p = subprocess.run(CLI + ["simulate", "--center-pod-lb", "350", "--duration-s", "10", "--json"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["rms"] is None and "unstable" in doc["rms_skipped"] and doc["stability"]["stable"] is False
    npz = tmp_path / "diverge.npz"
    p = subprocess.run(CLI + ["simulate", "--center-pod-lb", "350", "--gust-model", "one_minus_cosine", "--duration-s",
                              "600", "--npz", str(npz)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 1 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "stopped" in lines[0] and "attached flow" in lines[0], p.stderr
    assert "stopped after" in p.stdout
    with np.load(npz) as f:
        t_end = f["t_s"][-1]
        assert 60.0 < t_end < 600.0 and abs(np.degrees(f["geometry"][-1, -1])) <= 20.0


def test_simulate_refuses_an_unknown_plant(capsys):
    rc, lines = _main_one_line(capsys, "simulate", "--plant", "quadratic")
    assert rc == 2 and len(lines) == 1 and "expected one of linear, nonlinear" in lines[0]
