"""What every plant must do, tested through the Simulator interface only (parameterized over PLANTS).

1. The description is consistent: layout sizes, trim values, aliases, stability.
2. Per step (lazy outputs) and batch agree; the generic batch of the interface (built on step)
   agrees with the plant's own; run_outputs gives the batch's perturbations.
3. Determinism: same seed and commands give bitwise equal outputs, after a reset and in a freshly
   built plant; another seed differs.
4. Actuators: a step command is rate limited, then position limited; a NaN command is refused and
   the last valid one kept; thrust is settable and acts in both interfaces.
5. Statistics: a stochastic gust has a frequency-domain prediction, a deterministic one a named error.

A new plant joins by adding its PlantKind to PLANTS (and its tolerances below if it is not exact).
"""

import numpy as np
import pytest

from flexgust_ros.analysis.turbulence import TurbulenceModel
from flexgust_ros.config import FT_M
from flexgust_ros.errors import InputError
from flexgust_ros.simulation import (PlantKind, SimulationSettings, Simulator, Snapshot,
                                     TurbulenceSettings, build_simulator)

PLANTS = [PlantKind.LINEAR, PlantKind.NONLINEAR]
#: per step against batch: GEMV vs GEMM + blocked scan (linear plant), a few ulp per step
INTERFACE_RTOL = 1e-10
SEED = 7


@pytest.fixture(scope="module")
def operating_point(paper_operating_point):
    """Trim, linear model and modes of the paper's aircraft (250 lb centre pod), shared by the run."""
    return paper_operating_point


@pytest.fixture(scope="module", params=PLANTS, ids=lambda p: p.value)
def sim(request, operating_point):
    return build_simulator(operating_point, SimulationSettings(plant=request.param,
                                                               turbulence=TurbulenceSettings(seed=SEED)))


# ---------------------------------------------------------------------------------------------
# 1. The description
# ---------------------------------------------------------------------------------------------

def test_the_description_names_and_sizes_every_output(sim):
    d = sim.description
    assert isinstance(sim, Simulator) and d.dt_s == 0.01
    lay = d.outputs
    n_sides, n_nodes = lay.n_sides, lay.n_nodes
    assert (n_sides, n_nodes, d.n_strips) == (60, 31, 30)
    assert len(lay.load_names) == 4 * n_sides and lay.load_names[lay.n_sides + 30] == "M2@16r"
    assert lay.side_names[0] == "1r" and lay.side_names[-1] == "31l"
    assert lay.index("vz@31") == lay.n_loads + 9 + 30 and lay.unit("F3@16r") == "N" and lay.unit("q") == "rad/s"
    assert d.resolve("midspan_bending_moment") == "M2@16r" and d.resolve("tip_vz") == "vz@31"
    assert d.midspan_node == 16 and len(d.pod_nodes) == len(d.pod_hang_m) == len(d.pod_names) == 3
    tr = d.trim
    assert tr.loads.shape == (4, n_sides) and tr.shape_m.shape == (n_nodes, 3) and tr.rigid.shape == (9,)
    assert tr.controls_rad.shape == (len(d.surface_names),) and tr.thrust_n.shape == (len(d.motor_names),)
    assert abs(tr.vz_mps).max() < 1e-9  # level flight
    assert tr.rigid[1] == pytest.approx(0.0, abs=1e-9) and tr.rigid[0] > 0  # flying forward, no sideslip
    assert not tr.loads.flags.writeable and not d.strip_y_m.flags.writeable
    assert d.stability.stable and d.stability.phugoid_eigenvalue_per_s.imag > 0
    assert d.stability.text().startswith("stable; phugoid")
    # the geometry outputs at trim: the trim's tip deflection, the built-in 10 deg dihedral plus the bending
    assert lay.geometry_names == ("dz@1", "dz@31", "twist@1", "twist@31", "dihedral@l", "dihedral@r", "alpha")
    g = dict(zip(lay.geometry_names, tr.geometry))
    assert g["dz@31"] == pytest.approx(tr.tip_deflection_m, rel=1e-12) and g["dz@1"] == pytest.approx(g["dz@31"])
    assert np.degrees(g["dihedral@r"]) > 10.0 and g["alpha"] == pytest.approx(tr.angle_of_attack_rad, rel=1e-9)
    assert lay.unit("twist@31") == "rad" and lay.group("alpha") == ("geometry", 6)


# ---------------------------------------------------------------------------------------------
# 2. Per step, batch and the generic batch
# ---------------------------------------------------------------------------------------------

def _assert_records_agree(a, b, rtol=INTERFACE_RTOL):
    for name in ("loads", "vz_mps", "geometry", "rigid", "attitude_rad", "position_m", "controls_rad"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.abs(x - y).max() <= rtol * max(np.abs(y).max(), 1e-300), name
    assert np.array_equal(a.gust_mps, b.gust_mps) and np.array_equal(a.t_s, b.t_s)


def test_per_step_and_batch_agree(sim):
    sim.reset()
    snaps = [sim.step() for _ in range(300)]
    sim.reset()
    rec = sim.run(300, shape_stride=3)
    assert rec.shape_index.tolist() == list(range(0, 300, 3))
    checks = {
        "loads": (np.array([s.loads for s in snaps]), rec.loads),
        "vz": (np.array([s.vz_mps for s in snaps]), rec.vz_mps),
        "geometry": (np.array([s.geometry for s in snaps]), rec.geometry),
        "rigid": (np.array([s.rigid for s in snaps]), rec.rigid),
        "attitude": (np.array([s.attitude_rad for s in snaps]), rec.attitude_rad),
        "position": (np.array([s.position_m for s in snaps]), rec.position_m),
        "shape": (np.array([s.shape_m for s in snaps])[rec.shape_index], rec.shape_m),
    }
    for name, (a, b) in checks.items():
        assert np.abs(a - b).max() <= INTERFACE_RTOL * np.abs(b).max(), name
    assert np.array_equal(np.array([s.gust_mps for s in snaps]), rec.gust_mps)
    assert np.array_equal(np.array([s.t_s for s in snaps]), rec.t_s)
    # vectorised evaluation of many snapshots equals the per-snapshot properties
    ev = Snapshot.evaluate_many(snaps[:50], load_index=(5, 77), vz_index=(0, 30), loads=True, shape=True)
    assert np.allclose(ev["loads"], checks["loads"][0][:50], rtol=1e-12, atol=1e-9)
    assert np.allclose(ev["load_values"], checks["loads"][0][:50].reshape(50, -1)[:, [5, 77]], rtol=1e-12, atol=1e-9)
    assert np.allclose(ev["vz_values"], checks["vz"][0][:50][:, [0, 30]], rtol=1e-12, atol=1e-15)
    assert np.allclose(rec.perturbation("M2@16r"), rec.load("M2@16r") - sim.description.trim.loads[1, 30])
    sim.reset()


def test_the_generic_batch_of_the_interface_agrees_with_the_plants(sim):
    """Simulator.run (chunks of steps through evaluate_many) is what a plant without a batch of its
    own uses; it equals the plant's batch, chunk records included."""
    n = 5000  # more than one chunk of the generic batch
    sim.reset()
    sim.command(sim.description.trim.controls_rad + 0.01)
    generic_chunks = []
    generic = Simulator.run(sim, n, shape_stride=10, on_chunk=generic_chunks.append)
    sim.reset()
    sim.command(sim.description.trim.controls_rad + 0.01)
    own = sim.run(n, shape_stride=10)
    _assert_records_agree(generic, own)
    assert np.array_equal(generic.shape_index, own.shape_index)
    assert np.abs(generic.shape_m - own.shape_m).max() <= INTERFACE_RTOL * np.abs(own.shape_m).max()
    assert sum(c.n_steps for c in generic_chunks) == n and generic_chunks[0].t_s[0] == 0.0
    assert generic.settings == own.settings
    sim.reset()


def test_run_outputs_are_the_batchs_perturbations(sim):
    names = ["midspan_bending_moment", "F3@10l", "vz@31", "q"]
    sim.reset()
    t, y = sim.run_outputs(400, names)
    sim.reset()
    rec = sim.run(400)
    assert np.array_equal(t, rec.t_s)
    for j, name in enumerate(names):
        ref = rec.perturbation(sim.description.resolve(name))
        assert np.abs(y[:, j] - ref).max() <= INTERFACE_RTOL * np.abs(rec.output(sim.description.resolve(name))).max()
    sim.reset()


# ---------------------------------------------------------------------------------------------
# 3. Determinism
# ---------------------------------------------------------------------------------------------

def _closed_loop(sim, n=400):
    """A deterministic closed loop: flaps fed back from the midspan bending moment."""
    d = sim.description
    out = []
    for k in range(n):
        s = sim.step()
        if k % 10 == 0:
            gain = 1e-5 * (s.loads[1, 30] - d.trim.loads[1, 30])
            sim.command(d.trim.controls_rad - gain)
        out.append(np.concatenate([s.loads.ravel(), s.rigid, s.vz_mps, s.gust_mps, s.controls_rad,
                                   s.attitude_rad, s.position_m]))
    return np.array(out)


def test_same_seed_and_commands_are_bitwise_identical(sim):
    sim.reset(seed=SEED)
    a = _closed_loop(sim)
    sim.reset(seed=SEED)
    b = _closed_loop(sim)
    assert np.array_equal(a, b)
    sim.reset(seed=SEED + 1)
    c = _closed_loop(sim)
    assert not np.allclose(a, c)
    sim.reset(seed=SEED)


def test_a_fresh_simulation_repeats_the_run(sim, operating_point):
    """Two independently built plants (same seed, same commands) are bitwise equal."""
    fresh = build_simulator(operating_point, SimulationSettings(plant=sim.description.plant,
                                                                turbulence=TurbulenceSettings(seed=SEED)))
    sim.reset(seed=SEED)
    assert np.array_equal(_closed_loop(fresh, 200), _closed_loop(sim, 200))
    sim.reset(seed=SEED)


def test_reset_restarts_at_trim_with_the_same_encounter(sim):
    sim.reset()
    first = [sim.step() for _ in range(5)]
    sim.command(sim.description.trim.controls_rad + 0.02)
    sim.step()
    sim.reset()
    assert sim.k == 0 and sim.t_s == 0.0
    assert np.array_equal(sim.controls_rad, sim.description.trim.controls_rad)
    assert np.array_equal(sim.command_rad, sim.description.trim.controls_rad)
    again = [sim.step() for _ in range(5)]
    for a, b in zip(first, again):
        assert np.array_equal(a.gust_mps, b.gust_mps) and np.array_equal(a.rigid, b.rigid)
        assert np.array_equal(a.loads, b.loads) and np.array_equal(a.position_m, b.position_m)
    assert np.array_equal(again[0].position_m, np.zeros(3))
    sim.reset()


def test_set_turbulence_changes_the_gust(sim):
    sim.set_turbulence(TurbulenceSettings(model=TurbulenceModel.NONE))
    snaps = [sim.step() for _ in range(50)]
    assert all(not s.gust_mps.any() for s in snaps)
    # no gust, no command: the trim holds
    scale = np.abs(sim.description.trim.loads).max()
    assert np.abs(snaps[-1].loads - sim.description.trim.loads).max() <= 1e-9 * scale
    sim.set_turbulence(TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=FT_M,
                                          gradient_m=30 * FT_M, start_s=0.1))
    w = np.array([sim.step().gust_mps for _ in range(100)])
    assert w.max() == pytest.approx(FT_M, rel=1e-3)
    sim.set_turbulence(TurbulenceSettings(seed=SEED))
    assert sim.turbulence_settings.model is TurbulenceModel.NON_UNIFORM and sim.k == 0


# ---------------------------------------------------------------------------------------------
# 4. Actuators and thrust
# ---------------------------------------------------------------------------------------------

def test_step_command_is_rate_then_position_limited(sim):
    d = sim.description
    sim.reset()
    rate = d.rate_limit_rad_per_s * d.dt_s
    limit = d.deflection_limit_rad
    c0 = d.trim.controls_rad.copy()
    target = np.full_like(c0, 1.0)  # beyond the position limit (30 deg)
    target[0] = c0[0] - 0.05  # one surface a small step down
    sim.command(target)
    applied = np.array([sim.step().controls_rad for _ in range(40)])
    k = np.arange(1, 41)[:, None]
    expected = np.clip(c0 + np.clip(target - c0, -k * rate, k * rate), -limit, limit)
    assert np.allclose(applied, expected, rtol=0, atol=1e-15)
    assert np.all(applied[-1, 1:] == limit) and applied[-1, 0] == pytest.approx(c0[0] - 0.05, abs=1e-15)
    assert np.all(np.abs(np.diff(applied, axis=0)) <= rate * (1 + 1e-12))
    # the batch's actuator gives the same path
    sim.reset()
    sim.command(target)
    assert np.allclose(sim.run(40).controls_rad, expected, rtol=0, atol=1e-15)
    sim.reset()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_command_is_refused_and_the_last_valid_one_kept(sim, bad):
    sim.reset()
    good = sim.description.trim.controls_rad + 0.01
    sim.command(good)
    command = good.copy()
    command[2] = bad
    with pytest.raises(InputError, match="not finite"):
        sim.command(command)
    assert np.array_equal(sim.command_rad, good)
    for _ in range(5):
        s = sim.step()
    assert np.allclose(s.controls_rad, good) and np.all(np.isfinite(s.loads))
    with pytest.raises(InputError, match="shape"):
        sim.command(good[:3])
    sim.reset()


def test_thrust_is_settable_and_acts_in_both_interfaces(sim):
    d = sim.description
    sim.reset()
    more = d.trim.thrust_n + 5.0
    sim.thrust_n = more
    snaps = [sim.step() for _ in range(200)]
    assert np.array_equal(snaps[-1].thrust_n, more)
    assert snaps[-1].rigid[0] > d.trim.rigid[0]  # more thrust: faster
    sim.reset()
    sim.thrust_n = more
    rec = sim.run(200)
    assert np.allclose(rec.rigid, np.array([s.rigid for s in snaps]), rtol=1e-12, atol=1e-12)
    with pytest.raises(InputError, match="one per motor"):
        sim.thrust_n = [1.0, np.nan, 1.0, 1.0, 1.0]
    sim.reset()
    assert np.array_equal(sim.thrust_n, d.trim.thrust_n)


# ---------------------------------------------------------------------------------------------
# 5. Statistics
# ---------------------------------------------------------------------------------------------

def test_predicted_statistics(sim):
    stats = sim.predicted_statistics()
    assert stats.names == ("M2@16r", "F3@16r", "vz@31")
    assert all(r > 0 for r in stats.rms) and stats.units == ("N m", "N", "m/s")
    sim.set_turbulence(TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE))
    with pytest.raises(InputError, match="deterministic"):
        sim.predicted_statistics()
    sim.set_turbulence(TurbulenceSettings(seed=SEED))


# ---------------------------------------------------------------------------------------------
# 6. Gust preview
# ---------------------------------------------------------------------------------------------

PREVIEW_S = 0.5  # 50 steps of 0.01 s


def _gust_and_preview(sim, n):
    snaps = [sim.step() for _ in range(n)]
    return np.array([s.gust_mps for s in snaps]), np.array([s.gust_preview_mps for s in snaps])


@pytest.mark.parametrize("gust", [
    dict(model=TurbulenceModel.NON_UNIFORM),
    dict(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=FT_M, gradient_m=30 * FT_M, start_s=1.0)],
    ids=["non_uniform", "one_minus_cosine"])
def test_the_preview_at_t_is_the_gust_applied_at_t_plus_the_preview_time_bit_for_bit(sim, gust):
    """Given a preview of T = 50 dt, the snapshot's preview at step k equals the gust of step k + 50
    exactly (per step, after a batch run, after a reset with another seed), and the applied gust is
    the one of the same run without a preview."""
    p = round(PREVIEW_S / sim.description.dt_s)
    try:
        sim.set_turbulence(TurbulenceSettings(seed=SEED, **gust))
        plain, none = _gust_and_preview(sim, 300)
        assert all(v is None for v in none)  # no preview asked: none given
        sim.set_turbulence(TurbulenceSettings(seed=SEED, preview_time_s=PREVIEW_S, **gust))
        g, w = _gust_and_preview(sim, 300)
        assert np.array_equal(g, plain)  # the look-ahead changes no applied gust
        assert np.array_equal(w[:-p], g[p:])
        if gust["model"] is TurbulenceModel.ONE_MINUS_COSINE:
            # the front reaches the wing at 1 s: the preview sees it at 0.5 s, before any gust acts
            assert np.all(g[:100] == 0) and np.all(w[:50] == 0) and w[50:100].max() > 0.1 * FT_M
        else:
            assert np.std(g) > 0.1 * FT_M and np.unique(g[-1]).size == g.shape[1]  # non-uniform along the span
        # a batch run between steps keeps the stream and the preview aligned
        sim.reset()
        sim.run(137)
        g2, w2 = _gust_and_preview(sim, 120)
        assert np.array_equal(g2, g[137:257]) and np.array_equal(w2, w[137:257])
        # a reset with another seed: another encounter, the same equality
        sim.reset(seed=SEED + 1)
        g3, w3 = _gust_and_preview(sim, 200)
        assert np.array_equal(w3[:-p], g3[p:])
        if gust["model"] is TurbulenceModel.NON_UNIFORM:
            assert not np.array_equal(g3, g[:200])
    finally:
        sim.set_turbulence(TurbulenceSettings(seed=SEED))


def test_preview_noise_is_white_with_its_sigma_and_changes_neither_gust_nor_seed(sim):
    """Preview noise of 0.1 m/s: the applied gust is that of the noise-free run bit for bit; the
    preview minus the exact future gust has mean 0, the asked standard deviation and no correlation
    from step to step or strip to strip; the same seed repeats it."""
    p, n, sigma = round(PREVIEW_S / sim.description.dt_s), 1500, 0.1
    try:
        sim.set_turbulence(TurbulenceSettings(seed=SEED, preview_time_s=PREVIEW_S))
        g0, w0 = _gust_and_preview(sim, n)
        sim.set_turbulence(TurbulenceSettings(seed=SEED, preview_time_s=PREVIEW_S, preview_noise_mps=sigma))
        g, w = _gust_and_preview(sim, n)
        assert np.array_equal(g, g0)
        e = w[:-p] - g[p:]
        m = e.size
        assert abs(e.mean()) < 5 * sigma / np.sqrt(m)
        assert abs(e.std() / sigma - 1) < 5 / np.sqrt(2 * m)
        r_time = np.corrcoef(e[:-1].ravel(), e[1:].ravel())[0, 1]
        r_span = np.corrcoef(e[:, :-1].ravel(), e[:, 1:].ravel())[0, 1]
        r_gust = np.corrcoef(e.ravel(), g[p:].ravel())[0, 1]
        assert max(abs(r_time), abs(r_span), abs(r_gust)) < 5 / np.sqrt(m)
        sim.reset()
        g1, w1 = _gust_and_preview(sim, 100)
        assert np.array_equal(w1, w[:100]) and np.array_equal(g1, g[:100])
    finally:
        sim.set_turbulence(TurbulenceSettings(seed=SEED))


def test_a_preview_that_is_not_a_whole_number_of_steps_is_refused(sim):
    with pytest.raises(InputError, match=r"preview_time_s = 0.505 s is not a multiple of the step dt = 0.01 s"):
        sim.set_turbulence(TurbulenceSettings(seed=SEED, preview_time_s=0.505))
    assert sim.turbulence_settings.preview_time_s == 0  # refused: nothing changed
    assert sim.step().gust_preview_mps is None
    with pytest.raises(InputError, match="not a multiple"):
        SimulationSettings(dt_s=0.01, turbulence=TurbulenceSettings(preview_time_s=0.015))
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(InputError, match="preview_time_s"):
            TurbulenceSettings(preview_time_s=bad)
    with pytest.raises(InputError, match="preview_noise_mps"):
        TurbulenceSettings(preview_time_s=0.5, preview_noise_mps=-1.0)
    with pytest.raises(InputError, match="preview_noise_mps = 0.1 with preview_time_s = 0"):
        TurbulenceSettings(preview_noise_mps=0.1)
    sim.reset()
