"""The nonlinear time-marching engine (analysis/marching.py): what each test proves.

1. The compiled residual equals the NumPy reference to round-off; the extended Jacobian (model
   plus Berci-Righi strips) equals column-by-column complex steps; at trim the strips' vertical
   normal is the cosine of the local dihedral.
2. Trim hold: without gust or command nothing moves (2 s here, 600 s in the slow test).
3. Small amplitude: a 0.01 ft/s 1-cos gust (H = 30 and 150 ft) gives the linear plant's response
   (vertical projection) within 1 % of its peak for the main outputs: midspan M2 and F3, tip
   vertical velocity, u, w, q; sigma = 0.01 ft/s turbulence gives its RMS within 1 % (pointwise
   see the test).
4. Temporal convergence: second order with a mid-step hold of the gust, first order with the
   start-of-step hold (the input's dt/2 lag).
5. Determinism bit for bit, per step and after reset; an absurd gust raises the named error with
   labels and leaves the engine at its last good state; a state without a gravity direction raises
   the non-finite error.
6. Slow: 600 s trim hold, the 350 lb phugoid's growth against the linear eigenvalue, a 10 ft/s
   1-cos gust with the loads' consistency, 10 minutes of turbulence at sigma = 1 and 5 ft/s (the
   latter leaves the model's attached-flow range and stops with the named error).
"""

import math

import numpy as np
import pytest

from flexgust_ros.analysis.frequency import GustProjection, strip_geometry
from flexgust_ros.analysis.linearize import linearize
from flexgust_ros.analysis.marching import (GustAeroelasticSystem, Integrator, MarchingSettings,
                                            NonlinearMarcher)
from flexgust_ros.analysis.modes import modal_analysis
from flexgust_ros.analysis.trim import residual_scale, solve_trim
from flexgust_ros.analysis.turbulence import TurbulenceModel, make_turbulence
from flexgust_ros.config import FT_M, LBM_KG, load_aircraft
from flexgust_ros.errors import InputError, NewtonConvergenceError, NonFiniteStateError, OutOfRangeError
from flexgust_ros.model import kernel
from flexgust_ros.model.jacobian import COMPLEX_STEP
from flexgust_ros.model.shape import element_steps
from flexgust_ros.simulation import LinearPlant, TurbulenceSettings

#: small-amplitude agreement with the linear plant, fraction of the peak (1-cos) or RMS (turbulence)
SMALL_AMPLITUDE_TOL = 0.01
OUTPUTS = ("M2", "F3", "vz_tip", "u", "w", "q")


@pytest.fixture(scope="module")
def base(paper_aircraft, paper_trim, paper_linear, paper_modes, paper_operating_point):
    return (paper_aircraft, paper_trim, paper_linear, paper_modes, GustAeroelasticSystem(paper_trim.model),
            paper_operating_point)


def trim_inputs(trim):
    inp = trim.model.inputs
    return trim.u[inp.slices["flap"]].copy(), trim.u[inp.slices["thrust"]].copy()


def main_outputs(model, x):
    """Midspan M2 and F3 (right side), tip vertical velocity -(g.V)/|g|, and u, w, q of the reference
    node in body FLU (u = V_2, w = V_3, q = -Omega_1 in the beam frame b1 right, b2 forward, b3 up)."""
    st, ref = model.states, model.geometry.reference_node
    V, g, W = st.view(x, "V"), st.view(x, "g"), st.view(x, "Omega")
    return np.array([st.view(x, "M_r")[ref, 1], st.view(x, "F_r")[ref, 2],
                     -(g[-1] @ V[-1]) / np.linalg.norm(g[-1]), V[ref, 1], V[ref, 2], -W[ref, 0]])


def linear_outputs(sim, snap):
    """The linear plant's main outputs (as :func:`main_outputs`) from its snapshot at t_k.

    The snapshot includes the direct feedthrough D u_k of the input that starts at t_k, while the
    engine's state at t_k is the end of the step driven by u_{k-1} (docs/nonlinear_marching.md,
    section 3: at most 3.6e-3 of the peak of F3 in these gusts)."""
    d = sim.description
    lay = d.outputs
    idx = (lay.load_names.index(f"M2@{d.midspan_node}r"), lay.load_names.index(f"F3@{d.midspan_node}r"))
    loads = snap.load_values(idx)
    return np.array([loads[0], loads[1], snap.vz_values((lay.n_nodes - 1,))[0], snap.rigid[0], snap.rigid[2],
                     snap.rigid[4]])


def run_against_linear(base, turbulence, n_steps, cutoff_radps=100.0, substeps=1):
    """Linear plant (vertical projection) and engine side by side on the same gust samples (the
    engine may take ``substeps`` steps per sample); perturbation histories (n_steps, 6) of
    :data:`OUTPUTS`."""
    aircraft, trim, lin, modes, system, op = base
    sim = LinearPlant(op, dt_s=0.01, turbulence=turbulence, projection=GustProjection.VERTICAL,
                      cutoff_radps=cutoff_radps)
    eng = NonlinearMarcher(trim, MarchingSettings(dt_s=0.01 / substeps), system=system)
    flap, thrust = trim_inputs(trim)
    y0 = main_outputs(trim.model, trim.x)
    lin_out, nl_out = np.empty((n_steps, 6)), np.empty((n_steps, 6))
    lin0 = None
    for k in range(n_steps):
        snap = sim.step()
        if lin0 is None:
            tr = sim.description.trim
            lay = sim.description.outputs
            m2, f3 = (lay.load_names.index(f"M2@{sim.description.midspan_node}r"),
                      lay.load_names.index(f"F3@{sim.description.midspan_node}r"))
            lin0 = np.array([tr.loads.ravel()[m2], tr.loads.ravel()[f3], tr.vz_mps[-1], tr.rigid[0], tr.rigid[2],
                             tr.rigid[4]])
        lin_out[k] = linear_outputs(sim, snap) - lin0
        nl_out[k] = main_outputs(trim.model, eng.x) - y0
        for _ in range(substeps):
            eng.step(flap, thrust, snap.gust_mps)
    return lin_out, nl_out, eng


# ---------------------------------------------------------------------------------------------
# 1. The extended system
# ---------------------------------------------------------------------------------------------

@pytest.mark.skipif(not kernel.available(), reason="numba not installed")
def test_compiled_residual_equals_the_reference(base):
    _, trim, _, _, system, _ = base
    m = trim.model
    from flexgust_ros.analysis.modes import state_scale

    rng = np.random.default_rng(4)
    s, rs = state_scale(m), residual_scale(m)
    comp = kernel.CompiledResidual(m)
    for _ in range(3):
        x = trim.x + 0.05 * s * rng.standard_normal(s.size)
        xd = 0.3 * s * rng.standard_normal(s.size)
        u = trim.u + 0.1 * rng.standard_normal(trim.u.size)
        ref, got = m.residual(xd, x, u), comp.residual(xd, x, u)
        size = np.abs(ref / rs).max()
        assert np.abs((got - ref) / rs).max() <= 1e-14 * size
        gbar = np.empty((m.geometry.n_elements, 3))
        comp.residual(xd, x, u, gbar_out=gbar)
        assert np.array_equal(gbar, m.element_gravity(x))
    # and the extended system's fast path equals its reference path
    y = np.concatenate([x, 0.01 * rng.standard_normal(system.n - system.n_x)])
    yd = np.concatenate([xd, rng.standard_normal(system.n - system.n_x)])
    controls, gust = u[:system.n_controls], rng.standard_normal(system.n_strips)
    ref = system.residual(yd, y, controls, gust)
    got = system.residual_into(yd, y, controls, gust)
    scale = system.equation_scale
    assert np.abs((got - ref) / scale).max() <= 1e-14 * np.abs(ref / scale).max()


@pytest.mark.skipif(not kernel.available(), reason="numba not installed")
def test_compiled_lu_solve_and_engine_equal_the_reference_paths(base):
    """The compiled triangular solves against SuperLU's, and 100 steps of turbulence with the
    compiled residual against the NumPy one (same Jacobian): equal to round-off."""
    aircraft, trim, lin, _, system, _ = base
    eng = NonlinearMarcher(trim, system=system)
    rng = np.random.default_rng(6)
    b = rng.standard_normal(system.n)
    ref = eng._lu.lu.solve(b)
    assert np.abs(eng._lu.solve(b) - ref).max() <= 1e-12 * np.abs(ref).max()
    plain = NonlinearMarcher(trim, system=GustAeroelasticSystem(trim.model, compiled=False))
    gust = make_turbulence(TurbulenceModel.NON_UNIFORM, strip_geometry(lin).y_m, 0.01,
                           aircraft.flight.airspeed_m_per_s, sigma_mps=1.0, length_scale_m=2500 * FT_M,
                           rng=np.random.default_rng(9)).next(100)
    flap, thrust = trim_inputs(trim)
    for k in range(100):
        eng.step(flap, thrust, gust[k])
        plain.step(flap, thrust, gust[k])
    diff = np.abs(eng.y - plain.y) / system.scale
    print(f"compiled against NumPy residual after 1 s: {diff.max():.2e} of scale")
    assert diff.max() < 1e-9


def test_compiled_shape_of_one_state_equals_the_numpy_loops(base):
    """The compiled chain of element frames (model/kernel.py chain_frames, the nonlinear plant's
    per-step shape) against the NumPy loops over a batch of one: node frames and positions of a
    perturbed, strongly deformed state equal to round-off, from the reference node and from a tip."""
    from flexgust_ros.model import kernel, shape

    _, trim, *_ = base
    m = trim.model
    x = trim.x + 1e-2 * np.random.default_rng(3).standard_normal(trim.x.size) * np.abs(trim.x).max()
    frame = shape.reference_attitude(np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    assert kernel.available() and shape._compiled_chain() is not None
    for start in (m.geometry.reference_node, 0):
        C1, r1 = shape._integrate(m, x, start, frame, compiled=True)
        C2, r2 = shape._integrate(m, x[None], start, frame[None])
        assert np.abs(r1 - r2[0]).max() <= 1e-12 * np.abs(r2).max()
        assert np.abs(C1 - C2[0]).max() <= 1e-12


def test_extended_jacobian_equals_single_complex_steps(base):
    """The coloured Jacobian of [x; z] against one complex step per column, on columns of every kind."""
    _, trim, _, _, system, _ = base
    rng = np.random.default_rng(5)
    y = np.concatenate([trim.x, 0.01 * rng.standard_normal(system.n - system.n_x)])
    controls, gust = trim.u[:system.n_controls], 2.0 + rng.standard_normal(system.n_strips)
    rows, cols, vals = system.jacobian(y, controls, gust)
    J = np.zeros((system.n, system.n))
    J[rows, cols] = vals
    lay = system.unknowns
    picks = [lay.index("g", 7, 2), lay.index("F_r", 15, 2), lay.index("Omega", 30, 0), lay.index("lambda", 3, 1),
             lay.index("sears", 0, 5), lay.index("sears", 17, 0), lay.index("V", 15, 1)]
    for j in picks:
        yc = y.astype(complex)
        yc[j] += 1j * COMPLEX_STEP
        col = np.imag(system.residual(np.zeros(system.n), yc, controls, gust)) / COMPLEX_STEP
        assert np.abs(col - J[:, j]).max() <= 1e-12 * np.abs(col).max(), lay.labels[j]


def test_strip_normals_at_trim_are_the_cosine_of_the_local_dihedral(base):
    """-g_bar_3/|g_bar| at trim against the trim shape: within 1e-6 (second order in the element's
    rotation; 5.9e-7 measured) of the normal at each element's
    midpoint, and within 6e-4 of strip_geometry's (taken at each element's left node)."""
    _, trim, lin, _, system, _ = base
    m = trim.model
    y = np.concatenate([trim.x, np.zeros(system.n - system.n_x)])
    nv = system.normal_vertical(y)
    shape = trim.shape
    st, sec = m.states, m.section
    Fbar = 0.5 * (st.view(trim.x, "F_r")[:-1] + st.view(trim.x, "F_l")[1:])
    Mbar = 0.5 * (st.view(trim.x, "M_r")[:-1] + st.view(trim.x, "M_l")[1:])
    R_half, _ = element_steps(Mbar @ sec.T.T, Fbar @ sec.R.T, 0.5 * m.geometry.element_length_m)
    mid_b3_z = np.einsum("ej,ejk->ek", shape.node_frame[:-1, 2, :], R_half)[:, 2]
    print(f"strip normals: {nv.min():.4f}..{nv.max():.4f}; against the midpoint frames "
          f"{np.abs(nv - mid_b3_z).max():.2e}, against strip_geometry "
          f"{np.abs(nv - strip_geometry(lin).normal_vertical).max():.2e}")
    assert 0.95 < nv.min() and nv.max() < 0.999
    assert np.abs(nv - mid_b3_z).max() < 1e-6
    assert np.abs(nv - strip_geometry(lin).normal_vertical).max() < 6e-4


def test_bad_settings_and_inputs_are_refused(base):
    _, trim, _, _, system, _ = base
    for bad in (dict(dt_s=0.0), dict(dt_s=0.5), dict(integrator="bdf2"), dict(rho_inf=1.5), dict(tolerance=0.0),
                dict(max_iterations=0), dict(refresh_contraction=1.0)):
        with pytest.raises(InputError):
            MarchingSettings(**bad)
    eng = NonlinearMarcher(trim, system=system)
    flap, thrust = trim_inputs(trim)
    with pytest.raises(InputError):
        eng.step(flap[:-1], thrust, np.zeros(system.n_strips))
    with pytest.raises(InputError):
        eng.step(flap, thrust, np.full(system.n_strips, np.nan))
    with pytest.raises(InputError):
        NonlinearMarcher(trim, MarchingSettings(integrator=Integrator.GENERALIZED_ALPHA),
                         system=system).reset(trim.x * 1.001)
    assert eng.k == 0


# ---------------------------------------------------------------------------------------------
# 2. Trim hold
# ---------------------------------------------------------------------------------------------

def hold_drift(base, n_steps):
    """Largest |y(t) - y_trim| / scale over ``n_steps`` without gust or command, and the loads' drift
    relative to the largest trim load of their kind."""
    _, trim, _, _, system, _ = base
    eng = NonlinearMarcher(trim, system=system)
    flap, thrust = trim_inputs(trim)
    y0 = eng.y.copy()
    zero = np.zeros(system.n_strips)
    drift = 0.0
    st = trim.model.states
    load_scale = {f: np.abs(st.view(trim.x, f)).max() for f in ("F_l", "F_r", "M_l", "M_r")}
    load_drift = 0.0
    for k in range(n_steps):
        eng.step(flap, thrust, zero)
        if k % 100 == 99 or k == n_steps - 1:
            drift = max(drift, float(np.max(np.abs(eng.y - y0) / system.scale)))
            load_drift = max(load_drift, max(float(np.abs(st.view(eng.x, f) - st.view(trim.x, f)).max() / s)
                                             for f, s in load_scale.items()))
    return drift, load_drift, eng


def test_trim_hold_short(base):
    drift, load_drift, eng = hold_drift(base, 200)
    print(f"trim hold 2 s: state drift {drift:.2e} of scale, loads {load_drift:.2e}; {eng.stats().per_step()}")
    assert drift < 1e-9 and load_drift < 1e-9


@pytest.mark.slow
def test_trim_hold_600_s(base):
    drift, load_drift, eng = hold_drift(base, 60000)
    print(f"trim hold 600 s: state drift {drift:.2e} of scale, loads {load_drift:.2e}; {eng.stats().per_step()}")
    assert drift < 1e-6 and load_drift < 1e-6


# ---------------------------------------------------------------------------------------------
# 3. Small amplitude against the linear plant
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("gradient_ft", [30.0, 150.0])
def test_small_one_minus_cosine_equals_the_linear_plant(base, gradient_ft):
    aircraft = base[0]
    H = gradient_ft * FT_M
    s = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=0.01 * FT_M, gradient_m=H,
                           start_s=0.5)
    n = int(round((0.5 + 2 * H / aircraft.flight.airspeed_m_per_s + 5.0) / 0.01))
    lin_out, nl_out, eng = run_against_linear(base, s, n)
    peak = np.abs(lin_out).max(axis=0)
    err = np.abs(nl_out - lin_out).max(axis=0) / peak
    print(f"H = {gradient_ft:g} ft: max |nonlinear - linear| / peak: "
          + ", ".join(f"{o} {e:.2e}" for o, e in zip(OUTPUTS, err)) + f"; {eng.stats().per_step()}")
    assert np.all(err < SMALL_AMPLITUDE_TOL), dict(zip(OUTPUTS, err))


def test_small_turbulence_equals_the_linear_plant(base):
    """sigma = 0.01 ft/s, non-uniform, L = 2500 ft, 30 s.  The RMS of every output equals the linear
    plant's within 1 % (measured 0.02-0.19 %), and the RMS of the pointwise difference is within 1 %
    of the RMS for M2, tip v_z, u and w (measured 0.36, 0.23, 0.13, 0.15 %).  Midspan F3 and q differ
    more, pointwise: 1.95 % and 1.31 % of their RMS (max 17 % and 9 %, in the first second).  That
    difference lies at 60-320 rad/s (95 % of its energy), where the held turbulence still excites
    lightly damped modes (zeta 0.002-0.02) that a 0.01 s step does not resolve (omega dt 0.6-3.2);
    they carry 0.3 % of the signal's energy.  docs/nonlinear_marching.md has the spectra."""
    s = TurbulenceSettings(model=TurbulenceModel.NON_UNIFORM, sigma_mps=0.01 * FT_M, length_scale_m=2500 * FT_M,
                           seed=11)
    lin_out, nl_out, eng = run_against_linear(base, s, 3000)
    rms = np.sqrt(np.mean(lin_out ** 2, axis=0))
    rms_ratio = np.sqrt(np.mean(nl_out ** 2, axis=0)) / rms
    diff = np.sqrt(np.mean((nl_out - lin_out) ** 2, axis=0)) / rms
    worst = np.abs(nl_out - lin_out).max(axis=0) / rms
    print("turbulence 30 s: RMS ratio " + ", ".join(f"{o} {r:.5f}" for o, r in zip(OUTPUTS, rms_ratio))
          + "; RMS of the difference / RMS " + ", ".join(f"{o} {e:.2e}" for o, e in zip(OUTPUTS, diff))
          + "; max difference / RMS " + ", ".join(f"{o} {e:.2e}" for o, e in zip(OUTPUTS, worst)))
    assert np.all(np.abs(rms_ratio - 1.0) < SMALL_AMPLITUDE_TOL), dict(zip(OUTPUTS, rms_ratio))
    pointwise = dict(zip(OUTPUTS, diff))
    for name in ("M2", "vz_tip", "u", "w"):
        assert pointwise[name] < SMALL_AMPLITUDE_TOL, pointwise
    assert pointwise["F3"] < 0.03 and pointwise["q"] < 0.015, pointwise


# ---------------------------------------------------------------------------------------------
# 4. Temporal convergence
# ---------------------------------------------------------------------------------------------

def one_cos_histories(base, dts, midpoint, amplitude_ft=1.0, t_end_s=3.0, every_s=0.04):
    """Midspan M2 and F3, u and tip V_3 every ``every_s`` under a 1-cos gust (H = 30 ft) held over each
    step, sampled at the start of the step (the turbulence streams' convention) or at its middle."""
    aircraft, trim, lin, _, system, _ = base
    m = trim.model
    st, ref = m.states, m.geometry.reference_node
    flap, thrust = trim_inputs(trim)
    out = []
    for dt in dts:
        n = int(round(t_end_s / dt))
        w = make_turbulence(TurbulenceModel.ONE_MINUS_COSINE, strip_geometry(lin).y_m, dt,
                            aircraft.flight.airspeed_m_per_s, amplitude_mps=amplitude_ft * FT_M,
                            gradient_m=30 * FT_M, start_s=0.2 - (0.5 * dt if midpoint else 0.0)).next(n)
        eng = NonlinearMarcher(trim, MarchingSettings(dt_s=dt), system=system)
        per = int(round(every_s / dt))
        h = []
        for k in range(n):
            eng.step(flap, thrust, w[k])
            if (k + 1) % per == 0:
                x = eng.x
                h.append([st.view(x, "M_r")[ref, 1], st.view(x, "F_r")[ref, 2], st.view(x, "V")[ref, 1],
                          st.view(x, "V")[-1, 2]])
        out.append(np.array(h))
    return out


def observed_orders(histories):
    d = np.array([np.abs(b - a).max(axis=0) for a, b in zip(histories, histories[1:])])
    return d, np.log2(d[:-1] / d[1:])


def test_second_order_convergence(base):
    """1 ft/s 1-cos, dt = 0.04 ... 0.005 s, max over the history of the change at each halving.

    Held at the middle of each step (a second-order representation of the smooth gust) the engine
    converges at second order in every output (measured 1.87-2.09).  Held from the start of the
    step, as the turbulence streams and the linear plant hold it, the input itself lags by dt/2 and
    the response converges at first order (1.01-1.07): the hold, not the integrator, then sets the
    error (at dt = 0.01 s: 1.9 N m of a ~225 N m M2 response, against 0.023 N m at mid-step)."""
    dts = (0.04, 0.02, 0.01, 0.005)
    d, p = observed_orders(one_cos_histories(base, dts, midpoint=True))
    print(f"mid-step hold: changes {d.tolist()}, orders {p.tolist()}")
    assert np.all((p > 1.8) & (p < 2.2))
    d, p = observed_orders(one_cos_histories(base, dts, midpoint=False))
    print(f"start-of-step hold: changes {d.tolist()}, orders {p.tolist()}")
    assert np.all((p > 0.9) & (p < 1.2))


# ---------------------------------------------------------------------------------------------
# 5. Determinism and failures
# ---------------------------------------------------------------------------------------------

def test_bit_identical_per_step_and_after_reset(base):
    aircraft, trim, lin, _, system, _ = base
    gust = make_turbulence(TurbulenceModel.NON_UNIFORM, strip_geometry(lin).y_m, 0.01,
                           aircraft.flight.airspeed_m_per_s, sigma_mps=1.0, length_scale_m=2500 * FT_M,
                           rng=np.random.default_rng(3)).next(300)
    flap, thrust = trim_inputs(trim)

    def run(eng):
        out = []
        for k in range(300):
            f = flap + (math.radians(2.0) if k >= 100 else 0.0)
            eng.step(f, thrust, gust[k])
            out.append(eng.y.copy())
        return np.array(out), eng.stats()

    eng = NonlinearMarcher(trim, system=system)
    a, sa = run(eng)
    eng.reset()
    b, sb = run(eng)
    c, _ = run(NonlinearMarcher(trim, system=system))
    assert np.array_equal(a, b) and np.array_equal(a, c)
    assert sa.newton_iterations == sb.newton_iterations


def test_absurd_gust_raises_the_named_error_and_keeps_the_last_good_state(base):
    """100 m/s: with the range check off (it would stop the run at the first step of the gust) the
    Newton iteration fails, with the time, the history and the rows by label."""
    aircraft, trim, lin, _, system, _ = base
    eng = NonlinearMarcher(trim, MarchingSettings(max_angle_of_attack_rad=None), system=system)
    flap, thrust = trim_inputs(trim)
    w = make_turbulence(TurbulenceModel.ONE_MINUS_COSINE, strip_geometry(lin).y_m, 0.01,
                        aircraft.flight.airspeed_m_per_s, amplitude_mps=100.0, gradient_m=30 * FT_M,
                        start_s=0.1).next(300)
    last = None
    with pytest.raises(NewtonConvergenceError) as info:
        for k in range(300):
            last = eng.y.copy(), eng.k
            eng.step(flap, thrust, w[k])
    err = info.value
    print(err)
    assert err.time_s == pytest.approx(last[1] * eng.dt_s)
    assert err.history and err.largest_rows
    assert all(name in system.equations.labels for name, _ in err.largest_rows)
    assert np.array_equal(eng.y, last[0]) and eng.k == last[1]
    assert f"t = {err.time_s:.4g} s" in str(err) and err.largest_rows[0][0] in str(err)


def test_a_sustained_strong_gust_stops_at_the_edge_of_attached_flow(base):
    """10 ft/s, H = 150 ft (7.6 s long): an outer strip passes 20 deg and the run stops with
    OutOfRangeError naming it; the state kept is the last one inside the range."""
    aircraft, trim, lin, _, system, _ = base
    eng = NonlinearMarcher(trim, system=system)
    flap, thrust = trim_inputs(trim)
    w = make_turbulence(TurbulenceModel.ONE_MINUS_COSINE, strip_geometry(lin).y_m, 0.01,
                        aircraft.flight.airspeed_m_per_s, amplitude_mps=10 * FT_M, gradient_m=150 * FT_M,
                        start_s=0.5).next(1000)
    with pytest.raises(OutOfRangeError) as info:
        for k in range(1000):
            eng.step(flap, thrust, w[k])
    err = info.value
    print(err)
    assert err.time_s == pytest.approx(eng.t_s) and err.location.startswith("strip ")
    assert abs(err.value) > err.limit
    alpha = system.strip_angle_of_attack(eng.y)
    assert np.abs(alpha).max() <= err.limit


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_a_state_without_gravity_direction_raises_the_non_finite_error(base):
    """|g| = 0 makes the strips' normal 0/0: the step raises NonFiniteStateError naming the rows."""
    _, trim, _, _, system, _ = base
    eng = NonlinearMarcher(trim, system=system)
    x = trim.x.copy()
    x[trim.model.states.slices["g"]] = 0.0
    eng.reset(x)
    flap, thrust = trim_inputs(trim)
    with pytest.raises(NonFiniteStateError) as info:
        eng.step(flap, thrust, np.zeros(system.n_strips))
    print(info.value)
    assert info.value.largest_rows and all(n in system.equations.labels for n, _ in info.value.largest_rows)
    assert eng.k == 0 and np.array_equal(eng.x, x)


# ---------------------------------------------------------------------------------------------
# 6. Slow: phugoid growth, large amplitude
# ---------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_phugoid_growth_at_350_lb_matches_the_linear_eigenvalue():
    aircraft = load_aircraft().with_center_pod_mass(350 * LBM_KG)
    trim = solve_trim(aircraft)
    lin = linearize(trim)
    modes = modal_analysis(lin)
    ph = modes.first("phugoid")
    assert ph.eigenvalue.real > 0
    v, w = modes.right[:, ph.index], modes.left[:, ph.index]
    V_ref = trim.model.states.index("V", trim.model.geometry.reference_node, 1)
    x0 = trim.x + (0.01 / abs(v[V_ref])) * v.real  # 1 cm/s of airspeed
    eng = NonlinearMarcher(trim)
    eng.reset(x0)
    flap, thrust = trim_inputs(trim)
    zero = np.zeros(eng.n_strips)
    wA = w.conj() @ lin.A
    t, q = [], []
    for k in range(24000):
        eng.step(flap, thrust, zero)
        if k % 50 == 49:
            t.append(eng.t_s)
            q.append(abs(wA @ (eng.x - trim.x)))
    t, q = np.array(t), np.array(q)
    use = t >= 40.0
    sigma = np.polyfit(t[use], np.log(q[use]), 1)[0]
    print(f"350 lb: phugoid {ph.eigenvalue:.5f} 1/s, growth from the nonlinear run {sigma:.5f} 1/s "
          f"({sigma / ph.eigenvalue.real - 1:+.2%}), modal amplitude x{q[-1] / q[0]:.3g} over {t[-1]:.0f} s")
    assert sigma == pytest.approx(ph.eigenvalue.real, rel=0.05)


def outboard_shear_check(trim, system, eng):
    """Midspan shear (right side, flight frame) against the sum of the applied minus inertial forces
    of the outboard elements and nodes, each rotated by its frame of the deformed shape."""
    from flexgust_ros.model.shape import deformed_shape

    m = trim.model
    st, eq = m.states, m.equations
    ref = m.geometry.reference_node
    y = eng.y.copy()
    yd = eng.rate.copy()
    for f in ("F_l", "F_r", "M_l", "M_r"):  # without internal loads the force rows are inertia - applied
        y[st.slices[f]] = 0.0
        yd[st.slices[f]] = 0.0
    r = system.residual(yd, y, eng.last_controls, eng.last_gust)
    shape = deformed_shape(m, eng.x)
    Fbar = 0.5 * (st.view(eng.x, "F_r")[:-1] + st.view(eng.x, "F_l")[1:])
    Mbar = 0.5 * (st.view(eng.x, "M_r")[:-1] + st.view(eng.x, "M_l")[1:])
    dl = m.geometry.element_length_m
    R_half, _ = element_steps(Mbar @ m.section.T.T, Fbar @ m.section.R.T, 0.5 * dl)
    total = np.zeros(3)
    for e in range(ref, m.geometry.n_elements):
        C_mid = shape.node_frame[e] @ R_half[e]
        total += C_mid @ (-eq.view(r, "elem_F")[e]) * dl
    for n in range(ref + 1, m.geometry.n_nodes):
        total += shape.node_frame[n] @ (-eq.view(r, "node_F")[n])
    shear = shape.node_frame[ref] @ st.view(eng.x, "F_r")[ref]
    return shear, total


@pytest.mark.slow
def test_large_one_minus_cosine_runs_and_the_loads_are_consistent(base):
    aircraft, trim, lin, _, system, _ = base
    eng = NonlinearMarcher(trim, system=system)
    flap, thrust = trim_inputs(trim)
    w = make_turbulence(TurbulenceModel.ONE_MINUS_COSINE, strip_geometry(lin).y_m, 0.01,
                        aircraft.flight.airspeed_m_per_s, amplitude_mps=10 * FT_M, gradient_m=30 * FT_M,
                        start_s=0.5).next(1500)
    m = trim.model
    ref = m.geometry.reference_node
    m2 = []
    worst = 0.0
    for k in range(1500):
        eng.step(flap, thrust, w[k])
        m2.append(m.states.view(eng.x, "M_r")[ref, 1])
        if k % 25 == 0:
            shear, total = outboard_shear_check(trim, system, eng)
            worst = max(worst, np.abs(shear - total).max() / np.abs(shear).max())
    m2 = np.array(m2)
    m2_trim = m.states.view(trim.x, "M_r")[ref, 1]
    print(f"10 ft/s 1-cos: midspan M2 {m2_trim:.0f} N m at trim, {m2.min():.0f}..{m2.max():.0f}; shear balance "
          f"worst {worst:.2e} of the shear; {eng.stats().per_step()}")
    assert worst < 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("sigma_ft, seed", [(1.0, 8), (5.0, 2)])
def test_ten_minutes_of_turbulence_without_a_newton_failure(base, sigma_ft, seed):
    """Up to 600 s of non-uniform turbulence (L = 2500 ft): no Newton failure while the state is
    inside the model's range.  At sigma = 1 ft/s the run completes.  At sigma = 5 ft/s (a gust angle
    of RMS 7 deg at 40 ft/s) every seed tried (1-6) drives an outer strip's effective angle of
    attack beyond the 20 deg of attached flow within 3-176 s (seed 2: 175.5 s, 28.4 deg at strip 1);
    the run then stops with OutOfRangeError and keeps the last state in range.  Without the check,
    seeds 1, 3 and 8 diverge within seconds after that (angles of attack of 85-180 deg, the same
    with the generalized-alpha method and at dt/4) until Newton fails: the model outside its range,
    not the solver."""
    aircraft, trim, lin, _, system, _ = base
    eng = NonlinearMarcher(trim, system=system)
    flap, thrust = trim_inputs(trim)
    stream = make_turbulence(TurbulenceModel.NON_UNIFORM, strip_geometry(lin).y_m, 0.01,
                             aircraft.flight.airspeed_m_per_s, sigma_mps=sigma_ft * FT_M, length_scale_m=2500 * FT_M,
                             rng=np.random.default_rng(seed))
    stopped = None
    try:
        for block in range(60):
            w = stream.next(1000)
            for k in range(1000):
                eng.step(flap, thrust, w[k])
    except OutOfRangeError as err:
        stopped = err
    st = eng.stats()
    print(f"sigma = {sigma_ft:g} ft/s, seed {seed}: {eng.t_s:.2f} s, {'stopped: ' + str(stopped) if stopped else 'completed'}; "
          f"{st.per_step()}, factorizations {st.factorizations}")
    assert np.all(np.isfinite(eng.y))
    if sigma_ft <= 1.0:
        assert stopped is None and eng.k == 60000
    else:
        assert stopped is None or (stopped.time_s == pytest.approx(eng.t_s) and abs(stopped.value) > stopped.limit)
