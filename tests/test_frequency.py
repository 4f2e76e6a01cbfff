"""Frequency-domain gust response: modal sweep, gust-model identities, Table 2, errors, CLI.

The trim, linearization, modal analysis and Table 2 of the paper's aircraft (centre pod 250 lb) are
the session fixtures of tests/conftest.py; the whole file runs in well under a minute.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from flexgust_ros.analysis.frequency import (
    DEFAULT_CUTOFF_RADPS,
    GustCase,
    GustProjection,
    direct_transfer,
    gust_load_transfer,
    modal_response,
    response_statistics_many,
)
from flexgust_ros.analysis.gust_tables import (
    PAPER_TABLE2_LB_FT,
    paper_table2,
    spanwise_rms,
)
from flexgust_ros.analysis.linearize import linearize
from flexgust_ros.analysis.modes import modal_analysis
from flexgust_ros.analysis.outputs import spanwise_names
from flexgust_ros.analysis.spectra import GustModel, GustSpec, von_karman_psd
from flexgust_ros.analysis.trim import solve_trim
from flexgust_ros.config import load_aircraft
from flexgust_ros.errors import InputError, UnstableTrimError
from flexgust_ros.units import FT_M, LBF_N, LBM_KG

CLI = [sys.executable, "-m", "flexgust_ros.cli"]
N_STRIPS = 30
L2500 = 2500.0 * FT_M
#: outputs checked against the direct solve: Table 2's, a shear, a twist, a velocity, both sides of a pod node
CHECK_OUTPUTS = ["midspan_bending_moment", "F3@16r", "M1@16r", "vz@16", "M2@6l", "M2@6r"]
#: [rad/s] frequencies of the modal-vs-direct comparison (0 and the whole analysis band, past the paper's 10)
CHECK_OMEGA = np.array([0.0, 1e-4, 1e-3, 0.01, 0.1, 0.4, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0])
#: modal sweep with every finite mode vs dense complex solves, relative to the largest entry of each row
EXACT_TOLERANCE = 1e-8
#: the default cutoff residualises modes above 600 rad/s statically; below 10 rad/s (the paper's
#: plotted band) its error stays below this (measured 3.5e-5, on vz at 10 rad/s)
CUTOFF_BOUND_BELOW_10 = 1e-4


@pytest.fixture(scope="module")
def base(paper_linear, paper_modes):
    return paper_linear, paper_modes


@pytest.fixture(scope="module")
def table(paper_table):
    return paper_table                                # with the 2x grid check


@pytest.fixture(scope="module")
def spanwise(base, table):
    lin, ma = base
    cases = [c for c in table.cases if c.length_scale_m == L2500 and c.spec.model is not GustModel.STRIP]
    return spanwise_rms(lin, ma, cases, quantities=("M2", "vz"))


def _rel_row_error(H, D):
    """max over strips of |H - D| / max_s |D|, shape (n_w, n_y)."""
    return np.abs(H - D).max(axis=2) / np.abs(D).max(axis=2)


# ---------------------------------------------------------------------------------------------
# modal form against the direct solve
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def direct(base):
    return direct_transfer(base[0], CHECK_OUTPUTS, CHECK_OMEGA)


def test_modal_sweep_with_all_modes_equals_direct_solves(base, direct):
    lin, ma = base
    D = direct
    H = modal_response(lin, CHECK_OUTPUTS, ma, cutoff_radps=None).transfer(CHECK_OMEGA)
    assert H.shape == D.shape == (CHECK_OMEGA.size, len(CHECK_OUTPUTS), N_STRIPS)
    err = _rel_row_error(H, D)
    assert err.max() < EXACT_TOLERANCE, f"worst {err.max():.2e} at omega {CHECK_OMEGA[np.argmax(err.max(1))]}"


def test_default_cutoff_stays_within_its_bound_below_10_radps(base, direct):
    lin, ma = base
    band = CHECK_OMEGA <= 10.0
    r = modal_response(lin, CHECK_OUTPUTS, ma)
    assert r.eigenvalues.size < ma.eigenvalues.size            # the cutoff does drop modes
    assert np.all(np.abs(r.eigenvalues) < DEFAULT_CUTOFF_RADPS)
    err = _rel_row_error(r.transfer(CHECK_OMEGA[band]), direct[band])
    assert err.max() < CUTOFF_BOUND_BELOW_10
    assert err[0].max() < 1e-12                                 # the static response stays exact


# ---------------------------------------------------------------------------------------------
# identities between the gust models
# ---------------------------------------------------------------------------------------------


def _strip_cases(length_scale_m=L2500):
    return [GustCase(GustSpec(GustModel.STRIP, n), FT_M, length_scale_m) for n in range(1, N_STRIPS + 1)]


@pytest.fixture(scope="module")
def one_grid(base):
    """Discrete, uniform, non-uniform and the 30 single strips on one grid (midspan M2 and a tip output)."""
    lin, ma = base
    resp = modal_response(lin, ["midspan_bending_moment", "F3@10l", "vz@31"], ma)
    cases = [GustCase(GustSpec(m), FT_M, L2500) for m in (GustModel.DISCRETE, GustModel.UNIFORM,
                                                          GustModel.NON_UNIFORM)] + _strip_cases()
    # the identities below are those of the unit gust normal to every strip
    return resp, response_statistics_many(resp, lin, cases, check_grid=False, projection=GustProjection.NORMAL)


def test_discrete_variance_is_the_sum_of_single_strip_variances(one_grid):
    _, st = one_grid
    discrete, strips = st[0], st[3:]
    total = sum(s.rms ** 2 for s in strips)
    np.testing.assert_allclose(discrete.rms ** 2, total, rtol=1e-10)


def _summed_response_rms(resp, lin, stats, reduce):
    """RMS of reduce(X_s) with X_s the single-strip responses (Sears included), on the grid of ``stats``."""
    w = stats.omega_radps
    X = resp.transfer(w) * gust_load_transfer(w, lin)[:, None, None]
    phi = von_karman_psd(w, FT_M, L2500, lin.model.aircraft.flight.airspeed_m_per_s)[:, None]
    psd = reduce(X) * phi
    return np.sqrt(np.trapezoid(psd, w, axis=0) + psd[0] * w[0])


def test_uniform_equals_the_summed_single_input_response(base, one_grid):
    lin, _ = base
    resp, st = one_grid
    rms = _summed_response_rms(resp, lin, st[1], lambda X: np.abs(X.sum(axis=2)) ** 2)
    np.testing.assert_allclose(st[1].rms, rms, rtol=1e-10)


def test_non_uniform_lies_between_its_bounds(base, one_grid):
    """|Gamma_ij| <= 1 gives psd <= (sum_s |X_s|)^2 phi; Minkowski gives sigma_abs <= sum_s sigma_s."""
    lin, _ = base
    resp, st = one_grid
    discrete, uniform, non_uniform, strips = st[0], st[1], st[2], st[3:]
    sigma_abs = _summed_response_rms(resp, lin, non_uniform, lambda X: np.abs(X).sum(axis=2) ** 2)
    sum_strips = sum(s.rms for s in strips)
    assert np.all(non_uniform.rms > 0)
    assert np.all(non_uniform.rms <= sigma_abs * (1 + 1e-12))
    assert np.all(uniform.rms <= sigma_abs * (1 + 1e-12))
    assert np.all(sigma_abs <= sum_strips * (1 + 1e-12))
    assert np.all(non_uniform.rms <= math.sqrt(N_STRIPS) * discrete.rms)   # lambda_max(Gamma) <= n


def test_gust_load_transfer_at_zero_frequency_is_2_pi_rho_u_b(base):
    lin, _ = base
    a = lin.model.aircraft
    expected = 2 * math.pi * a.flight.air_density_kg_per_m3 * a.flight.airspeed_m_per_s * a.aero.semichord_m
    h0 = gust_load_transfer(np.array([0.0, 1e-9]), lin)
    np.testing.assert_allclose(np.abs(h0), expected, rtol=1e-9)
    assert expected == pytest.approx(114.38, rel=1e-3)                   # [N/m per m/s]
    # the paper's Fig. 2(b): |H_fg(0)|^2 = 5.71 (lb/ft per ft/s)^2
    to_us = FT_M ** 2 / LBF_N
    assert (expected * to_us) ** 2 == pytest.approx(5.71, abs=0.005)
    assert abs(gust_load_transfer(10.0, lin)) < abs(h0[0])              # Sears low-pass


def test_vertical_projection_scales_each_strip_by_its_cosine(base):
    lin, ma = base
    resp = modal_response(lin, ["midspan_bending_moment"], ma)
    from flexgust_ros.analysis.frequency import strip_geometry
    c = strip_geometry(lin).normal_vertical
    cases = [GustCase(GustSpec(GustModel.STRIP, 25), FT_M, L2500)]
    n = response_statistics_many(resp, lin, cases, check_grid=False, projection=GustProjection.NORMAL)[0].rms[0]
    v = response_statistics_many(resp, lin, cases, check_grid=False, projection=GustProjection.VERTICAL)[0].rms[0]
    assert 0.9 < c[24] < 1.0
    assert v == pytest.approx(c[24] * n, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Table 2
# ---------------------------------------------------------------------------------------------


def test_table2_orderings_stated_by_the_paper_hold(table):
    ords = table.orderings()
    statements = {o.statement for o in ords}
    for s in ("discrete > non-uniform > uniform at L = 2500 ft", "uniform < gust on strip 25 only at L = 2500 ft",
              "non-uniform rises from L = 2500 to 500 ft"):
        assert s in statements
    failed = [(o.statement, o.ours_us) for o in ords if not o.holds]
    assert not failed
    # the paper's own values satisfy the same statements (the checks are not vacuous)
    p = PAPER_TABLE2_LB_FT
    assert p[("discrete", 2500.0)] > p[("non_uniform", 2500.0)] > p[("uniform", 2500.0)]
    assert p[("uniform", 2500.0)] < p[("strip:25", 2500.0)]


def test_table2_grid_is_converged_and_values_are_consistent(table):
    assert table.max_grid_change < 1e-3
    assert table.output == "M2@16r" and table.paper_comparable
    for e in table.entries:
        assert e.rms_us == pytest.approx(e.rms / (LBF_N * FT_M))
        assert e.n0_hz == pytest.approx(e.n0_radps / (2 * math.pi))
        assert e.intensity == pytest.approx(e.rms / FT_M)
        assert e.paper_us is not None
    # non-uniform and discrete reproduce the paper to 10 %; uniform is a documented discrepancy
    for m in ("non_uniform", "discrete"):
        for L in (2500.0, 500.0):
            assert abs(table.entry(m, L).difference_percent) < 10.0, (m, L)


def test_spanwise_rms_is_mirror_symmetric_for_a_symmetric_gust(base, spanwise):
    lin, _ = base
    d = spanwise["M2"]
    n_nodes = lin.model.geometry.n_nodes
    mirror = [f"M2@{n_nodes + 1 - int(n[3:-1])}{'l' if n[-1] == 'r' else 'r'}" for n in d.names]
    for model in ("non_uniform", "uniform", "discrete"):
        row = d.of(model, 2500.0)
        rms = dict(zip(d.names, row))
        assert max(abs(rms[a] - rms[b]) for a, b in zip(d.names, mirror)) < 1e-8 * row.max(), model
    names, station = spanwise_names("M2", lin)
    assert list(d.names) == names and station[0] == 0.0 and d.station_ft[-1] == pytest.approx(240.0)
    vz = spanwise["vz"]
    assert vz.unit == "m/s" and len(vz.names) == n_nodes and vz.unit_us == "ft/s"


def test_flu_outputs_are_the_reference_nodes_beam_frame_velocities(base):
    """``u v w p q r`` (the simulation's rigid-body names) are V and Omega of the reference node mapped
    to body FLU (x = b2 forward, y = -b1, z = b3 up): the frequency domain and the simulation compare
    ``w`` with the body-frame vertical velocity V3 of Fig. 4(d)."""
    from flexgust_ros.analysis.outputs import outputs
    from flexgust_ros.simulation.gust_system import flu_rows

    lin, _ = base
    ref = lin.model.geometry.reference_node + 1
    flu = outputs(list("uvwpqr"), lin).C
    beam = outputs([f"V2@{ref}", f"V1@{ref}", f"V3@{ref}", f"W2@{ref}", f"W1@{ref}", f"W3@{ref}"], lin).C
    np.testing.assert_array_equal(flu, beam * np.array([1, -1, 1, 1, -1, 1])[:, None])
    np.testing.assert_array_equal(flu, flu_rows(lin)[0][:6])  # the simulation's rigid-body rows
    assert outputs(["w", "q"], lin).units == ("m/s", "rad/s")


def test_spanwise_rms_agrees_with_table2_at_midspan(table, spanwise):
    d = spanwise["M2"]
    for model in ("non_uniform", "uniform", "discrete"):
        mid = d.of(model, 2500.0)[d.names.index(table.output)]
        # table 2 integrates on the union of the L = 2500 and 500 ft grids: equal to the grid convergence
        assert mid == pytest.approx(table.entry(model, 2500.0).rms, rel=1e-4)


# ---------------------------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------------------------


def test_unstable_trim_is_refused_naming_the_phugoid():
    lin = linearize(solve_trim(load_aircraft().with_center_pod_mass(400.0 * LBM_KG)))
    ma = modal_analysis(lin)
    with pytest.raises(UnstableTrimError, match="phugoid"):
        modal_response(lin, ["midspan_bending_moment"], ma)
    with pytest.raises(UnstableTrimError, match="phugoid"):
        paper_table2(lin, ma, check_grid=False)


@pytest.mark.parametrize("kwargs, match", [
    ({"sigma_mps": FT_M, "length_scale_m": 0.0}, "length scale"),
    ({"sigma_mps": FT_M, "length_scale_m": -L2500}, "length scale"),
    ({"sigma_mps": FT_M, "length_scale_m": math.inf}, "length scale"),
    ({"sigma_mps": 0.0, "length_scale_m": L2500}, "sigma"),
    ({"sigma_mps": -1.0, "length_scale_m": L2500}, "sigma"),
    ({"sigma_mps": math.nan, "length_scale_m": L2500}, "sigma"),
])
def test_bad_gust_case_is_an_input_error(kwargs, match):
    with pytest.raises(InputError, match=match):
        GustCase(GustSpec(GustModel.UNIFORM), **kwargs)


@pytest.mark.parametrize("text", ["strip:0", "strip:31", "strip:-1", "strip", "gusty", "uniform:3"])
def test_bad_gust_model_is_an_input_error(text):
    with pytest.raises(InputError):
        GustSpec.parse(text, N_STRIPS)


def test_bad_names_and_strips_are_input_errors(base):
    lin, ma = base
    with pytest.raises(InputError, match="unknown output"):
        modal_response(lin, ["bending_everywhere"], ma)
    with pytest.raises(InputError, match="out of range"):
        modal_response(lin, ["M2@32r"], ma)
    resp = modal_response(lin, ["midspan_bending_moment"], ma)
    with pytest.raises(InputError, match="strip 31"):
        response_statistics_many(resp, lin, [GustCase(GustSpec(GustModel.STRIP, 31), FT_M, L2500)])
    with pytest.raises(InputError, match="strip"):
        GustSpec(GustModel.STRIP, 0)
    with pytest.raises(InputError):
        paper_table2(lin, ma, strip=31)
    with pytest.raises(InputError, match="unknown output"):
        paper_table2(lin, ma, output="M7@16r")
    with pytest.raises(InputError, match="no gust case"):
        paper_table2(lin, ma, models=(), strip=None)
    with pytest.raises(InputError, match="length scale"):
        paper_table2(lin, ma, length_scales_m=[-1.0])
    with pytest.raises(InputError, match="spanwise quantity"):
        spanwise_rms(lin, ma, [GustCase(GustSpec(GustModel.UNIFORM), FT_M, L2500)], quantities=("Q9",))


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------


def run(*args):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("args, match", [
    (("--gust-model", "strip:31"), "strip 31 is out of range"),
    (("--length-scale-ft", "0"), "--length-scale-ft"),
])
def test_cli_rms_bad_input_is_one_line_and_status_2(args, match):
    p = run("rms", *args)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], p.stderr


def test_cli_rms_single_case_json_and_psd_file(tmp_path):
    npz = tmp_path / "psd.npz"
    p = run("rms", "--gust-model", "strip:25", "--json", "--psd", str(npz))
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    (c,) = d["cases"]
    for key in ("rms_lb_ft", "rms_n_m", "paper_rms_lb_ft", "difference_percent", "n0_rad_per_s", "n0_hz",
                "intensity_lb_ft_per_ft_per_s", "grid_change_relative", "length_scale_ft"):
        assert key in c
    assert c["paper_rms_lb_ft"] == 145.0 and c["rms_lb_ft"] == pytest.approx(c["rms_n_m"] / (LBF_N * FT_M))
    assert c["n0_hz"] == pytest.approx(c["n0_rad_per_s"] / (2 * math.pi))
    z = np.load(d["psd_file"])
    w, psd = z["omega_radps"], z["psd_si"][0, :, 0]
    assert str(z["output_names"][0]) == "M2@16r" and str(z["psd_units_us"][0]) == "(lb-ft)^2/(rad/s)"
    assert math.sqrt(np.trapezoid(psd, w) + psd[0] * w[0]) == pytest.approx(c["rms_n_m"], rel=1e-12)
    np.testing.assert_allclose(z["psd_us"][0, :, 0], psd / (LBF_N * FT_M) ** 2, rtol=1e-12)


def test_figures_render_from_the_table(table, spanwise, tmp_path):
    pytest.importorskip("matplotlib")
    from flexgust_ros.cli import figures

    p = figures.plot_spanwise(spanwise, tmp_path / "fig4.png", quantities=("M2", "vz"))
    q = figures.plot_psd(table.statistics[:3], ["a", "b", "c"], table.output, table.unit, tmp_path / "psd.png")
    assert p.stat().st_size > 10_000 and q.stat().st_size > 10_000
