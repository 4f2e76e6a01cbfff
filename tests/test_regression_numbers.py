"""Our own numbers, pinned: the key figures of docs/validation_data.json within 0.1 %.

The comparisons with the paper elsewhere allow 5-10 % (the model is not the paper's code), so a
regression of our own results by a few per cent would pass them.  Here every figure that the
validation report builds on is recomputed with the library, the way tools/make_validation.py
computes it (the same functions, the same settings, read from the JSON where it records them),
and compared with the value stored in docs/validation_data.json:

* trim of the 250 lb centre-pod case, flexible and "rigid" wing: angle of attack, flap, thrust,
  tip deflection;
* the phugoid eigenvalue at 250 lb and the weight at which it becomes unstable (slow: a
  continuation sweep with bisection trims);
* the seven Table 2 RMS values of the midspan bending moment and their N0 (eq. 50), under the
  default (vertical) gust projection and under the paper's literal unit-normal wording;
* what the time-domain section compares its 24 h records with: the frequency-domain RMS, the exact
  RMS of the sampled system and the integral correlation time that sets the standard error;
* the linear-against-nonlinear section: the linear plant's peaks and RMS in the 1 ft/s 1-cos gusts,
  the phugoid eigenvalue at 350 lb and (slow) the nonlinear plant's peaks and RMS in the 10 ft/s,
  H = 30 ft gust and the phugoid's growth in both plants.  These use the section's own functions
  (tools/validation_nonlinear.py), so the measures are defined once.

When the model changes on purpose, regenerate the JSON on a clean tree (``make validation``) and
commit it with the change; this test then pins the new numbers.
"""

import importlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from flexgust_ros.analysis.frequency import GustProjection
from flexgust_ros.analysis.gust_tables import PAPER_SIGMA_MPS, paper_table2
from flexgust_ros.analysis.payload_sweep import find_onset, sweep_trims, track_branch
from flexgust_ros.config import FT_M, LBM_KG
from flexgust_ros.simulation import (LinearPlant, NonlinearPlant, OperatingPoint, TurbulenceSettings,
                                     rms_relative_standard_error, sampled_output_statistics)
from flexgust_ros.simulation.statistics import integral_correlation_time_s
from flexgust_ros.units import UNIT_KEYS

ROOT = Path(__file__).resolve().parents[1]
DATA_FILE = ROOT / "docs" / "validation_data.json"
SECTIONS = json.loads(DATA_FILE.read_text())["sections"]
#: [-] largest relative difference from the stored value
REL_TOL = 1e-3
#: [lb] the paper's case: the centre pod weighs 250 lb (the default aircraft's)
CENTER_POD_LB = 250.0
#: the trim figures: key in the JSON -> value of a TrimResult in that key's unit
TRIM_FIGURES = {
    "aoa_deg": lambda t: math.degrees(t.angle_of_attack_rad),
    "flap_deg": lambda t: math.degrees(t.flap_rad),
    "thrust_n": lambda t: t.thrust_per_motor_n,
    "tip_deflection_m": lambda t: t.tip_deflection_m,
}


def deviations(rows, rel_tol=REL_TOL):
    """The rows (label, ours, stored) whose relative difference exceeds ``rel_tol``, as text lines."""
    bad = []
    for label, ours, stored in rows:
        rel = abs(ours - stored) / abs(stored)
        if not rel <= rel_tol:      # NaN fails too
            bad.append(f"{label}: ours {ours:.9g}, stored {stored:.9g} ({100 * (ours - stored) / abs(stored):+.4f} %)")
    return bad


def check(rows):
    rows = list(rows)
    assert rows, "nothing compared"
    bad = deviations(rows)
    assert not bad, f"{len(bad)} of {len(rows)} pinned figures moved by more than {100 * REL_TOL:g} %:\n" + "\n".join(bad)


def complex_rows(label, ours, stored):
    """Real and imaginary parts compared separately (a 5 % change of the damping alone must show)."""
    return [(f"{label} real", ours.real, stored[0]), (f"{label} imag", ours.imag, stored[1])]


# ---------------------------------------------------------------------------------------------
# trim and phugoid at 250 lb
# ---------------------------------------------------------------------------------------------


def test_the_default_aircraft_is_the_papers_case(paper_aircraft):
    pod = next(p for p in paper_aircraft.pods if p.name == "center_pod")
    assert pod.mass_kg == pytest.approx(CENTER_POD_LB * LBM_KG, rel=1e-12)


def test_trim_at_250_lb_flexible(paper_trim):
    stored = SECTIONS["trim"]["paper_case"]["flexible"]
    check((f"flexible {k}", f(paper_trim), stored[k]) for k, f in TRIM_FIGURES.items())


def test_trim_at_250_lb_rigid(paper_rigid_trim):
    stored = SECTIONS["trim"]["paper_case"]["rigid"]
    check((f"rigid {k}", f(paper_rigid_trim), stored[k]) for k, f in TRIM_FIGURES.items())


def _phugoid_data():
    d = SECTIONS["phugoid"]["flexible"]
    return np.array(d["center_pod_lb"]), d["phugoid"]


def test_phugoid_at_250_lb(paper_modes):
    w, lam = _phugoid_data()
    i = int(np.flatnonzero(w == CENTER_POD_LB)[0])
    check(complex_rows("phugoid at 250 lb", paper_modes.first("phugoid").eigenvalue, lam[i]))


@pytest.mark.slow
def test_phugoid_onset(paper_aircraft, paper_modes):
    """The tracked phugoid from 250 lb up, on the report's sweep points, to the first sign change
    of its real part and the bisection trims there (about 10 s)."""
    w, lam = _phugoid_data()
    onset = SECTIONS["phugoid"]["onset"]["flexible"]
    step = w[1] - w[0]
    sel = (w >= CENTER_POD_LB) & (w <= onset["bracket_lb"][1] + step)
    sweep = sweep_trims(paper_aircraft, w[sel] * LBM_KG)
    assert not sweep.failures
    track = track_branch(sweep, 0, paper_modes.first("phugoid").eigenvalue)
    ours = find_onset(paper_aircraft, sweep, track)
    assert ours is not None, "the phugoid no longer goes unstable in the stored bracket"
    assert [m / LBM_KG for m in ours.bracket_kg] == pytest.approx(onset["bracket_lb"], abs=1e-9)
    rows = []
    for j, k in enumerate(np.flatnonzero(sel)):
        if j > 0:       # j = 0 is the labelled phugoid that seeds the track, pinned above
            rows += complex_rows(f"tracked phugoid at {w[k]:g} lb", track.eigenvalues[j], lam[k])
    rows += [("onset [lb]", ours.refined_kg / LBM_KG, onset["refined_lb"]),
             ("phugoid frequency at the onset [rad/s]", ours.frequency_radps, onset["frequency_radps"])]
    check(rows)


# ---------------------------------------------------------------------------------------------
# Table 2
# ---------------------------------------------------------------------------------------------


def test_table2(paper_table):
    stored = SECTIONS["gust"]["table2"]
    assert sorted((e["gust_model"], e["length_scale_ft"]) for e in stored) == sorted(
        [(m, L) for m in ("non_uniform", "uniform", "discrete") for L in (2500.0, 500.0)] + [("strip:25", 2500.0)])
    rows = []
    for e in stored:
        ours = paper_table.entry(e["gust_model"], e["length_scale_ft"])
        label = f"{e['gust_model']} L = {e['length_scale_ft']:g} ft"
        rows += [(f"{label} RMS [lb-ft]", ours.rms_us, e["rms_lb_ft"]),
                 (f"{label} N0 [rad/s]", ours.n0_radps, e["n0_rad_per_s"])]
    check(rows)


def test_fig4d_vertical_velocities(paper_linear, paper_modes):
    """The Fig. 4(d) comparison: RMS ranges along the span of the inertial vz and the body-frame V3 for
    the three models, their shares below the band edge, and the quasi-static gains."""
    vg = _tool("validation_gust")
    stored = SECTIONS["gust"]["fig4d"]
    table = paper_table2(paper_linear, paper_modes, spanwise=("vz", "V3"), check_grid=False)
    ours = vg.vertical_velocity_comparison(table, paper_linear, paper_modes)
    rows = []
    for model, e in stored["models"].items():
        for q in ("vz", "V3"):
            for key in ("rms_ft_s", "slow_share", "above_band_rms_ft_s"):
                rows += [(f"{model} {q} {key} {end}", ours["models"][model][q][key][i], e[q][key][i])
                         for i, end in enumerate(("min", "max"))]
        rows += [(f"{model} {k}", ours["models"][model][k], v) for k, v in e.items() if isinstance(v, float)]
    check(rows)


def test_table2_unit_normal(paper_linear, paper_modes):
    stored = SECTIONS["gust"]["table2_unit_normal"]
    table = paper_table2(paper_linear, paper_modes, projection=GustProjection.NORMAL, check_grid=False)
    rows = []
    for e in stored:
        ours = table.entry(e["gust_model"], e["length_scale_ft"])
        label = f"unit normal, {e['gust_model']} L = {e['length_scale_ft']:g} ft"
        rows += [(f"{label} RMS [lb-ft]", ours.rms_us, e["rms_lb_ft"]),
                 (f"{label} N0 [rad/s]", ours.n0_radps, e["n0_rad_per_s"])]
    check(rows)


# ---------------------------------------------------------------------------------------------
# the frequency-domain side of the time-domain section
# ---------------------------------------------------------------------------------------------


def _time_cases(dt_s):
    cases = [c for c in SECTIONS["time"]["cases"] if c["dt_s"] == dt_s]
    assert cases, f"no time-domain case at dt = {dt_s} s in {DATA_FILE.name}"
    return cases


@pytest.mark.parametrize("dt_s", [pytest.param(0.05, id="dt0.05"),
                                  pytest.param(0.01, id="dt0.01", marks=pytest.mark.slow)])
def test_time_section_predictions(dt_s, paper_aircraft, paper_trim, paper_linear, paper_modes):
    """What ``rms_comparison`` sets beside each record: the frequency-domain RMS, the sampled
    system's exact RMS and the integral correlation time (hence the standard error)."""
    op = OperatingPoint.solve(paper_aircraft, trim=paper_trim, lin=paper_linear, modes=paper_modes)
    sim = LinearPlant(op, dt_s=dt_s)
    rows = []
    for case in _time_cases(dt_s):
        sim.set_turbulence(TurbulenceSettings(sigma_mps=PAPER_SIGMA_MPS, length_scale_m=case["length_scale_ft"] * FT_M,
                                              seed=case["seed"]))
        outs = list(case["outputs"].values())
        names = [e["output"] for e in outs]
        fd = sim.predicted_statistics(names)
        sampled, _, _ = sampled_output_statistics(sim, names)
        icorr = integral_correlation_time_s(fd.omega_radps, fd.psd)
        rel_se = rms_relative_standard_error(fd.omega_radps, fd.psd, case["record"]["statistics_duration_s"])
        for i, e in enumerate(outs):
            si = UNIT_KEYS[e["unit"]][0]
            label = f"L = {case['length_scale_ft']:g} ft, dt = {dt_s} s, {e['output']}"
            rows += [(f"{label} frequency-domain RMS", fd[e["output"]], e[f"frequency_domain_rms_{si}"]),
                     (f"{label} sampled-system RMS", sampled[i], e[f"sampled_system_rms_{si}"]),
                     (f"{label} integral correlation time", icorr[i], e["integral_correlation_time_s"]),
                     (f"{label} standard error", rel_se[i] * fd[e["output"]], e[f"standard_error_{si}"])]
    check(rows)


# ---------------------------------------------------------------------------------------------
# the comparison itself
# ---------------------------------------------------------------------------------------------


def _stored_figures():
    t = SECTIONS["trim"]["paper_case"]
    yield from ((f"{v} {k}", t[v][k]) for v in ("flexible", "rigid") for k in TRIM_FIGURES)
    _, lam = _phugoid_data()
    yield from (("phugoid", x) for z in lam for x in z)
    o = SECTIONS["phugoid"]["onset"]["flexible"]
    yield from (("onset", o["refined_lb"]), ("onset frequency", o["frequency_radps"]))
    yield from ((e["gust_model"], e[k]) for e in SECTIONS["gust"]["table2"] for k in ("rms_lb_ft", "n0_rad_per_s"))
    for c in SECTIONS["time"]["cases"]:
        for e in c["outputs"].values():
            si = UNIT_KEYS[e["unit"]][0]
            yield from ((e["output"], e[k]) for k in (f"frequency_domain_rms_{si}", f"sampled_system_rms_{si}",
                                                      "integral_correlation_time_s", f"standard_error_{si}"))
    yield from ((e["gust_model"], e[k]) for e in SECTIONS["gust"]["table2_unit_normal"]
                for k in ("rms_lb_ft", "n0_rad_per_s"))
    for c in _one_cos_cases(1.0):
        yield from ((f"1-cos {k}", o[f"{m}_linear"]) for k, o in c["outputs"].items() for m in ("peak", "rms"))
    for c in _one_cos_cases(10.0):
        if c["gradient_ft"] == 30.0:
            yield from ((f"1-cos {k}", o[f"{m}_nonlinear"]) for k, o in c["outputs"].items() for m in ("peak", "rms"))
    ph = SECTIONS["nonlinear"]["phugoid"]
    yield from (("phugoid 350 lb", x) for x in ph["eigenvalue_per_s"])
    yield from ((f"{p} growth", ph[p][k]) for p in ("nonlinear", "linear") for k in ("growth_per_s", "frequency_radps"))


def test_a_five_percent_change_of_any_pinned_figure_fails():
    figures = list(_stored_figures())
    assert len(figures) > 100
    for label, v in figures:
        assert math.isfinite(v) and v != 0.0, label
        assert not deviations([(label, v, v)])
        assert deviations([(label, 1.05 * v, v)]) and deviations([(label, 0.95 * v, v)]), label


# ---------------------------------------------------------------------------------------------
# linear against nonlinear
# ---------------------------------------------------------------------------------------------


def _tool(name):
    """The module tools/<name>.py: a section's own functions and settings."""
    if str(ROOT / "tools") not in sys.path:
        sys.path.insert(0, str(ROOT / "tools"))
    return importlib.import_module(name)


def _nonlinear_tool():
    return _tool("validation_nonlinear")


def _one_cos_cases(amplitude_ft):
    cases = [c for c in SECTIONS["nonlinear"]["one_minus_cosine"] if c["amplitude_ft_per_s"] == amplitude_ft]
    assert cases, f"no 1-cos case of {amplitude_ft} ft/s in {DATA_FILE.name}"
    return cases


def _one_cos_rows(sim, case, plant):
    tool = _nonlinear_tool()
    dt = SECTIONS["nonlinear"]["dt_s"]
    sim.set_turbulence(tool.one_cos_settings(case["gradient_ft"], case["amplitude_ft_per_s"], case["start_s"]))
    h, stop = tool.run_plant(sim, int(round(case["record_s"] / dt)), [o[1] for o in tool.OUTPUTS])
    assert stop is None, stop
    ours = tool.measures(h, h["t"].size, rms_from_s=case["start_s"])
    label = f"H = {case['gradient_ft']:g} ft, {case['amplitude_ft_per_s']:g} ft/s, {plant}"
    rows = []
    for key, (peak, rms) in ours.items():
        stored = case["outputs"][key]
        rows += [(f"{label} peak {key}", peak, stored[f"peak_{plant}"]), (f"{label} RMS {key}", rms, stored[f"rms_{plant}"])]
    return rows


def test_one_minus_cosine_linear_plant(paper_operating_point):
    sim = LinearPlant(paper_operating_point, dt_s=SECTIONS["nonlinear"]["dt_s"])
    check(row for case in _one_cos_cases(1.0) for row in _one_cos_rows(sim, case, "linear"))


@pytest.mark.slow
def test_one_minus_cosine_nonlinear_plant(paper_operating_point):
    """The 10 ft/s, H = 30 ft gust through the nonlinear plant (90 s at dt = 0.01 s, about 6 s)."""
    case = next(c for c in _one_cos_cases(10.0) if c["gradient_ft"] == 30.0)
    sim = NonlinearPlant(paper_operating_point, dt_s=SECTIONS["nonlinear"]["dt_s"])
    check(_one_cos_rows(sim, case, "nonlinear"))


def test_phugoid_eigenvalue_at_350_lb(paper_aircraft):
    stored = SECTIONS["nonlinear"]["phugoid"]
    op = OperatingPoint.solve(paper_aircraft.with_center_pod_mass(stored["center_pod_lb"] * LBM_KG))
    check(complex_rows(f"phugoid at {stored['center_pod_lb']:g} lb", op.modes.first("phugoid").eigenvalue,
                       stored["eigenvalue_per_s"]))


@pytest.mark.slow
def test_phugoid_growth_at_350_lb(paper_aircraft):
    """Both plants' growth and frequency from the section's own run (200 s of the nonlinear plant)."""
    stored = SECTIONS["nonlinear"]["phugoid"]
    ours = _nonlinear_tool().phugoid_study(paper_aircraft, log=lambda *_: None)
    check((f"{plant} {k}", ours[plant][k], stored[plant][k])
          for plant in ("nonlinear", "linear") for k in ("growth_per_s", "frequency_radps"))
