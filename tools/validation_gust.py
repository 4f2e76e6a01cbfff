"""Gust-response section of the validation report: Table 2, Figs. 2-5 and a sensitivity study.

Called by ``tools/make_validation.py``::

    from validation_gust import gust_section
    lines, data = [], {}
    gust_section(lines, data, FIGURES)      # appends Markdown lines, fills JSON-able numbers

Everything is computed here from the package (:mod:`flexgust_ros.analysis.gust_tables`); the only
typed-in numbers are the paper's, in ``gust_tables.PAPER_TABLE2_LB_FT``.  Nothing is tuned: the
baseline is the library's default model (centre pod 250 lb, the vertical gust field projected on each
strip's normal, :data:`~flexgust_ros.analysis.frequency.DEFAULT_PROJECTION`, 6 inflow states,
30 elements, M2 on the right side of the midspan node); Table 2 also carries the paper's literal
wording (a unit gust normal to every strip) as a second set of columns, and the sensitivity study
only reports how far each modelling choice moves the numbers.  Run time one to two minutes on a
2-CPU machine (eight trims and eigen-analyses, one of them with 48 elements).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from flexgust_ros.cli import figures
from flexgust_ros.analysis.frequency import (
    DEFAULT_PROJECTION, GustCase, GustProjection, modal_response, response_statistics_many, strip_geometry)
from flexgust_ros.analysis.gust_tables import (
    FIG4_QUANTITIES, PAPER_MODELS, PAPER_SIGMA_MPS, PAPER_TABLE2_LB_FT, coherence_curves, paper_table2, spanwise_rms, strip_sweep, strip_transfer)
from flexgust_ros.analysis.linearize import linearize
from flexgust_ros.analysis.modes import modal_analysis
from flexgust_ros.analysis.outputs import midspan_name
from flexgust_ros.analysis.spectra import GustSpec
from flexgust_ros.analysis.trim import solve_trim
from flexgust_ros.config import load_aircraft
from flexgust_ros.errors import FlexgustError
from flexgust_ros.units import FT_M, LBM_KG, us_unit

#: [lb] the paper's case (its "payload" is the weight of the whole centre pod)
CENTER_POD_LB = 250.0
#: [lb] Fig. 5 payloads, read as centre-pod weights like the paper's 250 lb case
FIG5_CENTER_POD_LB = (250.0, 150.0, 50.0)
LB_FT = us_unit("N m")[1]        # N m -> lb-ft


def _model(aircraft):
    tr = solve_trim(aircraft)
    lin = linearize(tr)
    return tr, lin, modal_analysis(lin)


def _pct(ours, ref):
    return None if ours is None or ref in (None, 0) else 100.0 * (ours - ref) / ref


def _fmt(x, nd=1):
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def _fmt_pct(x, nd=1):
    return "—" if x is None else f"{x:+.{nd}f} %"


def _md_table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "|".join([":---"] + ["---:"] * (len(header) - 1)) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


def _variance_fraction(stats, name, lo, hi):
    """Share of the variance of output ``name`` between ``lo`` and ``hi`` rad/s (trapezoid on the grid)."""
    w = stats.omega_radps
    p = stats.psd[:, stats.names.index(name)]
    total = np.trapezoid(p, w) + p[0] * w[0]
    sel = (w >= lo) & (w <= hi)
    part = np.trapezoid(p[sel], w[sel]) + (p[0] * w[0] if lo <= 0 else 0.0)
    return float(part / total)


def _phugoid(ma):
    ph = ma.first("phugoid")
    return None if ph is None else [ph.eigenvalue.real, ph.eigenvalue.imag]


# ---------------------------------------------------------------------------------------------
# Sensitivity study
# ---------------------------------------------------------------------------------------------

STUDY_COLUMNS = (("non_uniform", 2500.0), ("uniform", 2500.0), ("non_uniform", 500.0), ("uniform", 500.0),
                 ("strip:25", 2500.0))


def _study_values(lin, ma, *, projection=DEFAULT_PROJECTION, output="midspan_bending_moment"):
    n = lin.model.geometry.n_elements
    t = paper_table2(lin, ma, output=output, models=("non_uniform", "uniform"), strip=25 if n == 30 else None,
                     projection=projection, check_grid=False)
    vals = {}
    for m, L in STUDY_COLUMNS:
        e = t.entry(m, L)
        vals[f"{m}@{L:g}"] = None if e is None else e.rms_us
    u = t.entry("uniform", 2500.0)
    vals["uniform_n0_radps@2500"] = u.n0_radps
    return vals


def sensitivity_study(base_aircraft, base, log=print):
    """Rows {label, factor, values (lb-ft), phugoid, note} for each modelling choice, baseline first."""
    tr0, lin0, ma0 = base
    rows = []

    def add(label, factor, make, **kw):
        t0 = time.perf_counter()
        try:
            tr, lin, ma = make()
            vals = _study_values(lin, ma, **kw)
            rows.append({"label": label, "factor": factor, "values_lb_ft": vals, "phugoid_per_s": _phugoid(ma),
                         "n_states": int(lin.n_states), "note": None, "seconds": time.perf_counter() - t0})
        except FlexgustError as exc:  # e.g. an unstable trim: reported, not hidden
            rows.append({"label": label, "factor": factor, "values_lb_ft": None, "phugoid_per_s": None,
                         "n_states": None, "note": str(exc), "seconds": time.perf_counter() - t0})
        log(f"[validation_gust]   {label}: {time.perf_counter() - t0:.1f} s")

    n_in = base_aircraft.aero.n_inflow_states
    n_el = base_aircraft.structure.n_elements
    add(f"baseline ({n_in} inflow states, vertical gust projected on each strip's normal, centre pod "
        f"{CENTER_POD_LB:g} lb, pod aerodynamics on, M2@16r, {n_el} elements)", "baseline", lambda: base)
    for n in (4, 8):
        if n != n_in:
            add(f"{n} inflow states", "inflow states", lambda n=n: _model(base_aircraft.with_inflow_states(n)))
    add("unit gust normal to every strip (the paper's literal wording; no cos of the local dihedral)",
        "gust projection", lambda: base, projection=GustProjection.NORMAL)
    empty_lb = base_aircraft.center_pod_empty_mass_kg / LBM_KG
    w = CENTER_POD_LB + empty_lb
    add(f"centre pod {w:g} lb ({CENTER_POD_LB:g} lb payload on the {empty_lb:g} lb empty pod, Patil & Hodges reading)",
        "payload reading", lambda: _model(base_aircraft.with_center_pod_mass(w * LBM_KG)))
    pods = tuple(dataclasses.replace(p, lift_slope_per_rad=0.0, drag_coefficient=0.0) for p in base_aircraft.pods)
    add("pod aerodynamics off (pods' lift slope and drag coefficient 0)", "pod aerodynamics",
        lambda: _model(dataclasses.replace(base_aircraft, pods=pods)))
    add("left side of the midspan node (M2@16l)", "node side", lambda: base, output=f"M2@{lin0.model.geometry.reference_node + 1}l")
    add("48 elements (5 ft strips; no strip-25 case)", "elements",
        lambda: _model(base_aircraft.with_elements(48)))
    return rows


def _study_text(rows, base_vals, sum_strip_rms_lb_ft, bands, cos_range):
    """Plain statements of what moves the uniform value, computed from the rows."""
    out = []
    moves = []
    for r in rows[1:]:
        v = r["values_lb_ft"]
        if v is None:
            out.append(f"- {r['factor']}: not evaluated — {r['note']}")
            continue
        d = {L: _pct(v[f"uniform@{L:g}"], base_vals[f"uniform@{L:g}"]) for L in (2500.0, 500.0)}
        dn = {L: _pct(v[f"non_uniform@{L:g}"], base_vals[f"non_uniform@{L:g}"]) for L in (2500.0, 500.0)}
        gap = max(abs(_pct(v[f"{m}@{L:g}"], PAPER_TABLE2_LB_FT[(m, L)]))
                  for m in ("non_uniform", "uniform") for L in (2500.0, 500.0))
        moves.append((max(abs(d[2500.0]), abs(d[500.0])), r, d, dn, gap))
    if not moves:
        return out
    moves.sort(key=lambda m: -m[0])
    big = [m for m in moves if m[0] > 10.0]
    small = [m for m in moves if m[0] <= 10.0]
    for _, r, d, dn, gap in big:
        v = r["values_lb_ft"]
        ph = r["phugoid_per_s"]
        out.append(f"- **{r['factor']}** ({r['label']}): uniform {v['uniform@2500']:.1f} / {v['uniform@500']:.1f} lb-ft, "
                   f"{d[2500.0]:+.0f} % / {d[500.0]:+.0f} % against the baseline (paper 142 / 187); non-uniform "
                   f"{dn[2500.0]:+.1f} % / {dn[500.0]:+.1f} %; uniform N0 {v['uniform_n0_radps@2500']:.2f} rad/s"
                   + (f"; phugoid λ = {ph[0]:+.4f} ± {abs(ph[1]):.4f}i 1/s" if ph else "")
                   + f". Largest difference from the paper over the four model cells: {gap:.0f} %.")
    if small:
        worst = max(small, key=lambda m: m[0])
        out.append(f"- {', '.join(sorted({m[1]['factor'] for m in small}))}: the uniform value changes by "
                   f"{worst[0]:.0f} % at most, the non-uniform by "
                   f"{max(max(abs(x) for x in m[3].values()) for m in small):.1f} % at most.")
    best = min(moves, key=lambda m: m[4])
    base_gap = max(abs(_pct(base_vals[f"{m}@{L:g}"], PAPER_TABLE2_LB_FT[(m, L)]))
                   for m in ("non_uniform", "uniform") for L in (2500.0, 500.0))
    u0 = base_vals["uniform@2500"]
    need = [abs(PAPER_TABLE2_LB_FT[("uniform", L)] - base_vals[f"uniform@{L:g}"]) for L in (2500.0, 500.0)]
    b = bands["uniform"]
    nu_max = max(max(abs(x) for x in m[3].values()) for m in moves)
    payload_note = ""
    for _, r, d, _, _ in moves:
        if r["factor"] == "payload reading" and r["phugoid_per_s"] and rows[0]["phugoid_per_s"]:
            payload_note = (f" (the payload-reading variant moves the phugoid real part from "
                            f"{rows[0]['phugoid_per_s'][0]:+.4f} to {r['phugoid_per_s'][0]:+.4f} 1/s and multiplies the "
                            f"uniform RMS by {1 + d[2500.0] / 100:.1f})")
    if best[4] < base_gap - 0.5:
        closest = (f"the variant closest to the paper is the **{best[1]['factor']}** one (every non-uniform and uniform "
                   f"cell within {best[4]:.0f} % of the paper, against {base_gap:.0f} % for the baseline)")
    else:
        closest = (f"no variant brings every non-uniform and uniform cell closer to the paper than the baseline's "
                   f"{base_gap:.0f} %")
    out += ["", (
        f"In words: only the uniform value is sensitive. The factor that moves it most is the "
        f"**{moves[0][1]['factor']}** ({moves[0][2][2500.0]:+.0f} % / {moves[0][2][500.0]:+.0f} %); {closest}. "
        "No variant is adopted for being closer to the paper: the study only bounds how much each reading can "
        "matter."), "",
        ("Why the uniform value is so sensitive. Where its variance lies (Fig. 3(d)): "
         f"{100 * b['below_0.1_rad_per_s']:.0f} % below 0.1 rad/s (non-uniform "
         f"{100 * bands['non_uniform']['below_0.1_rad_per_s']:.0f} %), {100 * b['phugoid_band']:.0f} % in the phugoid "
         f"band (±25 % around the phugoid frequency; non-uniform {100 * bands['non_uniform']['phugoid_band']:.0f} %) and "
         f"{100 * b['above_1_rad_per_s']:.0f} % above 1 rad/s"
         + payload_note + ". It is a small residual of cancelling "
         f"strip contributions: the 30 single-strip RMS values add up to Σσ_n = {sum_strip_rms_lb_ft:.0f} lb-ft while "
         f"their phased sum has an RMS of {u0:.0f} lb-ft ({100 * u0 / sum_strip_rms_lb_ft:.1f} %). Weighting each "
         "strip's gust load by (1 + δ_n) shifts the uniform RMS by at most max|δ_n| Σσ_n (Minkowski), i.e. up to "
         f"{0.01 * sum_strip_rms_lb_ft:.0f} lb-ft per 1 % of uneven change along the span; the paper's values are "
         f"{need[0]:.0f} and {need[1]:.0f} lb-ft from ours, within reach of an uneven change of about "
         f"{100 * max(need) / sum_strip_rms_lb_ft:.1f} % of the strip loads (the gust projection is such a change: "
         f"cos of the local dihedral, {cos_range[0]:.3f}–{cos_range[1]:.3f} along the span). The non-uniform value "
         f"carries no such cancellation and moves by {nu_max:.0f} % at most in the whole study.")]
    return out


# ---------------------------------------------------------------------------------------------
# What the gust projection does to Table 2
# ---------------------------------------------------------------------------------------------


def projection_change(table, table_n, sweeps_n, cos_gamma):
    """Numbers of the change from the unit-normal reading (``table_n``) to the vertical projection
    (``table``): per cell the ratio; for the uniform gust the cancellation of the strip responses and
    the bound that the projection's uneven part puts on the change.

    Under the unit-normal reading strip n alone gives the output x_n (RMS sigma_n, ``sweeps_n``); the
    vertical projection feeds it cos(Gamma_n) times the gust, so the uniform response becomes
    sum_n cos(Gamma_n) x_n.  For any constant c, sigma(sum c_n x_n) - c sigma(sum x_n) is bounded by
    sum_n |c_n - c| sigma_n (Minkowski): a spanwise-constant factor only scales the RMS, and only the
    uneven part of cos(Gamma_n) can change it by more; c is the sigma-weighted mean of cos(Gamma_n).
    """
    cos_gamma = np.asarray(cos_gamma, dtype=float)
    cells = []
    for e in table.entries:
        en = table_n.entry(e.gust_model, e.length_scale_ft)
        cells.append({"gust_model": e.gust_model, "length_scale_ft": e.length_scale_ft, "vertical_lb_ft": e.rms_us,
                      "unit_normal_lb_ft": en.rms_us, "paper_lb_ft": e.paper_us,
                      "change_percent": _pct(e.rms_us, en.rms_us),
                      "unit_normal_difference_percent": en.difference_percent,
                      "vertical_difference_percent": e.difference_percent})
    uniform = {}
    for L, sw in sweeps_n.items():
        sig = sw.rms * LB_FT
        c_bar = float(np.sum(cos_gamma * sig) / np.sum(sig))
        un = table_n.entry("uniform", L).rms_us
        uv = table.entry("uniform", L).rms_us
        uniform[f"{L:g}"] = {
            "sum_strip_rms_lb_ft": float(sig.sum()), "uniform_unit_normal_lb_ft": un, "uniform_vertical_lb_ft": uv,
            "residual_fraction": un / float(sig.sum()), "weighted_mean_cos": c_bar,
            "largest_uneven_part": float(np.abs(cos_gamma - c_bar).max()),
            "bound_lb_ft": float(np.sum(np.abs(cos_gamma - c_bar) * sig)),
            "change_beyond_scaling_lb_ft": abs(uv - c_bar * un)}
    return {"cells": cells, "uniform": uniform, "cos_min": float(cos_gamma.min()), "cos_max": float(cos_gamma.max()),
            "cos_by_strip": cos_gamma.tolist()}


def _projection_text(change):
    """The paragraph on what the vertical projection does to Table 2, from :func:`projection_change`."""
    cells = change["cells"]
    unif = [c for c in cells if c["gust_model"] == "uniform"]
    u = change["uniform"]

    def moves(model):
        return " / ".join(f"{c['change_percent']:+.1f} %" for c in cells if c["gust_model"] == model)

    strips = [c for c in cells if c["gust_model"].startswith("strip:")]
    strip_txt = "; ".join(f"the {c['gust_model'].replace(':', ' ')} value by {c['change_percent']:+.1f} % (its own "
                          f"cos Γ is {change['cos_by_strip'][int(c['gust_model'].split(':')[1]) - 1]:.4f})"
                          for c in strips)
    c_bar = u["2500"]["weighted_mean_cos"]
    parts = []
    for c in unif:
        k = f"{c['length_scale_ft']:g}"
        d = u[k]
        parts.append(f"at L = {k} ft the 30 single-strip RMS values add up to Σσ_n = {d['sum_strip_rms_lb_ft']:.0f} lb-ft "
                     f"while the uniform gust's phased sum has an RMS of {d['uniform_unit_normal_lb_ft']:.1f} lb-ft "
                     f"({100 * d['residual_fraction']:.1f} % of it); the σ-weighted mean of cos Γ_n is "
                     f"{d['weighted_mean_cos']:.4f} and its uneven part reaches {d['largest_uneven_part']:.4f}, which "
                     f"bounds the change beyond that scaling by Σ|cos Γ_n − c̄|σ_n = {d['bound_lb_ft']:.0f} lb-ft "
                     f"(Minkowski); the change is {d['change_beyond_scaling_lb_ft']:.0f} lb-ft")
    return (
        "What the projection does. The vertical projection multiplies the gust of strip n by cos Γ_n, the cosine of "
        f"its local dihedral at trim ({change['cos_min']:.3f}–{change['cos_max']:.3f} along the span). A factor "
        "equal on every strip would scale every RMS by that factor; the σ-weighted mean of cos Γ_n is "
        f"{c_bar:.4f} ({100 * (c_bar - 1):+.1f} %). The discrete values (independent strips) move by "
        f"{moves('discrete')} (L = 2500 / 500 ft), as such a scaling, {strip_txt}. The non-uniform values move by "
        f"{moves('non_uniform')}, up although no strip's gust grows: the Houbolt–Sen field is correlated across the "
        "span, so its strip responses partly cancel as well. The uniform value moves by "
        + " and ".join(f"{c['change_percent']:+.0f} % (L = {c['length_scale_ft']:g} ft)" for c in unif)
        + ", because its response is a small residual of strip responses that cancel: "
        + "; ".join(parts) + ". The uneven part of cos Γ_n changes the cancellation, and the bound shows that "
        "a change of this size needs no more than that. The vertical projection is the default because a "
        "turbulence field is vertical in the flight frame and each strip of the deformed wing meets its "
        "component along the strip's normal (the only reading the nonlinear plant has, so that the two plants "
        "agree at small amplitude), not because of where it puts the uniform value against the paper.")


# ---------------------------------------------------------------------------------------------
# The section
# ---------------------------------------------------------------------------------------------


#: [rad/s] the band split of the Fig. 4(d) comparison: below it the quasi-static response and the
#: slow real modes, above it the phugoid (0.40 rad/s) and the structure
SLOW_BAND_RADPS = 0.1
#: [ft/s] Fig. 4(d) of the paper as read off the plot: three nearly flat curves in this range (axis 0-0.5)
PAPER_FIG4D_FT_S = (0.3, 0.4)


def vertical_velocity_comparison(table, lin, ma):
    """Fig. 4(d) twice: the inertial vertical velocity vz and the body-frame V3 (deformed frame) of every
    node for the three models at L = 2500 ft, with the share of each variance below
    :data:`SLOW_BAND_RADPS`, the RMS of the band above it, and the gain |V3 / w_g| of the uniform gust at
    the lowest frequency of the grid (the quasi-static limit)."""
    from flexgust_ros.analysis.spectra import von_karman_psd

    U = lin.model.aircraft.flight.airspeed_m_per_s
    ref = lin.model.geometry.reference_node + 1
    out = {"slow_band_radps": SLOW_BAND_RADPS, "paper_ft_s": list(PAPER_FIG4D_FT_S), "models": {}}
    for model in PAPER_MODELS:
        st = table.statistics[table.index(model, 2500.0)]
        w = st.omega_radps
        row = {}
        for q in ("vz", "V3"):
            d = table.spanwise[q]
            rms = d.of(model, 2500.0) / FT_M
            slow = np.array([_variance_fraction(st, n, 0.0, SLOW_BAND_RADPS) for n in d.names])
            fast = rms * np.sqrt(1.0 - slow)
            row[q] = {"rms_ft_s": [float(rms.min()), float(rms.max())],
                      "slow_share": [float(slow.min()), float(slow.max())],
                      "above_band_rms_ft_s": [float(fast.min()), float(fast.max())]}
        if model == "uniform":
            k = st.names.index(f"V3@{ref}")
            gust = von_karman_psd(w[:1], PAPER_SIGMA_MPS, 2500.0 * FT_M, U)[0]
            row["quasi_static_gain_V3"] = float(np.sqrt(st.psd[0, k] / gust))
            row["quasi_static_omega_radps"] = float(w[0])
            kz = st.names.index(f"vz@{ref}")
            row["quasi_static_gain_vz"] = float(np.sqrt(st.psd[0, kz] / gust))
        if model == "non_uniform":  # what a lower integration limit at the band edge would do to Table 2
            mid = midspan_name(lin)
            share = _variance_fraction(st, mid, 0.0, SLOW_BAND_RADPS)
            row["midspan_M2_above_band_lb_ft"] = float(st[mid] * LB_FT * math.sqrt(1.0 - share))
            row["midspan_M2_paper_lb_ft"] = float(PAPER_TABLE2_LB_FT[("non_uniform", 2500.0)])
        out["models"][model] = row
    out["phugoid_per_s"] = _phugoid(ma)
    return out


def vertical_velocity_text(c):
    """The Markdown of :func:`vertical_velocity_comparison`."""
    lo, hi = c["paper_ft_s"]
    band = c["slow_band_radps"]
    rows = []
    for model, r in c["models"].items():
        cells = [model.replace("_", "-")]
        for q in ("vz", "V3"):
            e = r[q]
            cells += [f"{e['rms_ft_s'][0]:.2f}–{e['rms_ft_s'][1]:.2f}",
                      f"{100 * e['slow_share'][0]:.0f}–{100 * e['slow_share'][1]:.0f} %",
                      f"{e['above_band_rms_ft_s'][0]:.2f}–{e['above_band_rms_ft_s'][1]:.2f}"]
        rows.append(cells)
    m = c["models"]
    nu, un, di = (m[k]["V3"]["rms_ft_s"] for k in ("non_uniform", "uniform", "discrete"))
    fast_nu = m["non_uniform"]["V3"]["above_band_rms_ft_s"]
    fast_un = m["uniform"]["V3"]["above_band_rms_ft_s"]
    slow_nu = m["non_uniform"]["V3"]["slow_share"]
    g = m["uniform"]
    ph = c["phugoid_per_s"]
    lines = ["### Fig. 4(d): which vertical velocity", "",
             "The paper's Fig. 4(d) is titled 'vertical velocity' without saying in which frame. Two candidates, both "
             "outputs of the frequency domain (`vz@N`, `V3@N`) and of the simulation (`vz@N` at every node; `w`, the "
             "reference node's body FLU velocity, is its `V3`): the inertial vertical velocity (up) and the body-frame "
             "velocity V3 along the deformed section's normal b3, the velocity measure of the paper's intrinsic "
             "formulation. RMS along the span for σ_w = 1 ft/s, L = 2500 ft, with the share of the variance below "
             f"{band:g} rad/s and the RMS of the band above it:", "",
             *_md_table(["model", "vz [ft/s]", f"vz share < {band:g} rad/s", f"vz above {band:g} rad/s [ft/s]",
                         "V3 [ft/s]", f"V3 share < {band:g} rad/s", f"V3 above {band:g} rad/s [ft/s]"], rows), "",
             f"Paper (read off Fig. 4(d), whose axis ends at 0.5 ft/s): three nearly flat curves at {lo:g}–{hi:g} ft/s.",
             "",
             f"- The paper most likely plotted V3. Its axis ends at 0.5 ft/s, below every value of our vz "
             f"({min(r['vz']['rms_ft_s'][0] for r in m.values()):.2f}–{max(r['vz']['rms_ft_s'][1] for r in m.values()):.2f} ft/s); "
             "V3 is a state of the intrinsic formulation the paper writes its equations in (all measure numbers in "
             "the deformed frame), and it is as flat along the span as the paper's curves.",
             f"- Ours disagrees in level: V3 is {nu[0]:.2f}–{nu[1]:.2f} ft/s (non-uniform) and {un[0]:.2f}–{un[1]:.2f} "
             f"ft/s (uniform), {nu[0] / hi:.1f}–{nu[1] / lo:.1f}× the paper's; the discrete model's {di[0]:.2f}–{di[1]:.2f} "
             "ft/s lies in the paper's range.",
             f"- The excess sits below {band:g} rad/s, well under the phugoid "
             f"(λ = {ph[0]:+.4f} ± {abs(ph[1]):.4f}i 1/s): {100 * slow_nu[0]:.0f}–{100 * slow_nu[1]:.0f} % of the "
             f"non-uniform V3 variance. Above {band:g} rad/s V3 is {fast_nu[0]:.2f}–{fast_nu[1]:.2f} ft/s (non-uniform) "
             f"and {fast_un[0]:.2f}–{fast_un[1]:.2f} ft/s (uniform), the paper's level. The gust enters, as in the "
             "paper, only as strip lift; in a slow gust the aircraft settles to a new equilibrium in which the "
             "body-frame velocity carries a large part of the gust and the inertial path little of it (uniform gust "
             f"at {g['quasi_static_omega_radps']:g} rad/s: |V3/w_g| = {g['quasi_static_gain_V3']:.3f}, "
             f"|vz/w_g| = {g['quasi_static_gain_vz']:.3f}), and the Von Kármán spectrum at L = 2500 ft puts most of "
             "its variance at these frequencies. A response this slow (periods over a minute) is what the "
             "frequency-domain RMS weighs most and what a plot of 0–10 rad/s does not show; a lower integration "
             f"limit near {band:g} rad/s in the paper would explain its level, but would also lower our non-uniform "
             f"Table 2 value to {m['non_uniform']['midspan_M2_above_band_lb_ft']:.0f} lb-ft against the paper's "
             f"{m['non_uniform']['midspan_M2_paper_lb_ft']:g}, so that alone does not explain it. We report the "
             "disagreement as it is; no parameter was changed for it.", ""]
    return lines


def _fig_link(figures_dir, path):
    return f"{Path(figures_dir).name}/{Path(path).name}"


def gust_section(lines: list, data: dict, figures_dir: Path, log=print) -> None:
    """Append the gust-response section (Markdown) to ``lines`` and its numbers to ``data``.

    Figures are written into ``figures_dir`` as ``gust_*.png`` and linked relative to its parent
    (the document is expected next to the figures directory, as docs/VALIDATION.md).
    """
    t_start = time.perf_counter()
    figures_dir = Path(figures_dir)
    figures_dir.mkdir(parents=True, exist_ok=True)
    aircraft = load_aircraft().with_center_pod_mass(CENTER_POD_LB * LBM_KG)
    base = _model(aircraft)
    tr, lin, ma = base
    mid = midspan_name(lin)
    log(f"[validation_gust] baseline trim + modes: {time.perf_counter() - t_start:.1f} s")

    # --- Table 2 with the Fig. 4 distributions in one sweep ------------------------------------
    t0 = time.perf_counter()
    table = paper_table2(lin, ma, spanwise=FIG4_QUANTITIES, extra_outputs=(f"M2@{mid.split('@')[1][:-1]}l",))
    t_table = time.perf_counter() - t0
    log(f"[validation_gust] Table 2 + spanwise ({table.omega_radps.size} frequencies, grid check): {t_table:.1f} s")
    t0 = time.perf_counter()
    # the paper's literal wording beside it, and the single-strip responses under it that explain the change
    table_n = paper_table2(lin, ma, projection=GustProjection.NORMAL, check_grid=False)
    sweeps_n = {L: strip_sweep(lin, ma, length_scale_m=L * FT_M, projection=GustProjection.NORMAL)
                for L in (2500.0, 500.0)}
    change = projection_change(table, table_n, sweeps_n, strip_geometry(lin).normal_vertical)
    log(f"[validation_gust] unit-normal reading and its strip sweeps: {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    sweep = strip_sweep(lin, ma)
    sum_sigma_n = float(np.sum(sweep.rms) * LB_FT)
    transfer = strip_transfer(lin, ma, strip=25)
    wc = np.linspace(0.0, 10.0, 501)
    seps = (0, 5, 10, 15, 20, 25)
    eta, gamma = coherence_curves(lin, wc, separations_strips=seps)
    coh_labels = ["auto"] + [f"{k} strips apart ({e / FT_M:.0f} ft)" for k, e in zip(seps[1:], eta[1:])]
    # exact identity of the discrete model on one grid: sigma_discrete^2 = sum of single-strip sigma^2
    n_s = lin.model.geometry.n_elements
    one = [GustCase(GustSpec.parse(g, n_s), FT_M, 2500.0 * FT_M)
           for g in ["discrete"] + [f"strip:{k}" for k in range(1, n_s + 1)]]
    st = response_statistics_many(modal_response(lin, [mid], ma), lin, one, check_grid=False)
    identity = abs(st[0].rms[0] ** 2 - sum(s.rms[0] ** 2 for s in st[1:])) / st[0].rms[0] ** 2
    # where the variance of each model sits: the phugoid band and low frequencies
    ph = ma.first("phugoid")
    w_ph = abs(ph.eigenvalue.imag)
    bands = {}
    for m in PAPER_MODELS:
        s = table.statistics[table.index(m, 2500.0)]
        bands[m] = {"below_0.1_rad_per_s": _variance_fraction(s, mid, 0.0, 0.1),
                    "phugoid_band": _variance_fraction(s, mid, 0.75 * w_ph, 1.25 * w_ph),
                    "above_1_rad_per_s": _variance_fraction(s, mid, 1.0, np.inf)}
    log(f"[validation_gust] strip sweep and transfer functions: {time.perf_counter() - t0:.1f} s")

    # --- sensitivity study ----------------------------------------------------------------------
    t0 = time.perf_counter()
    rows = sensitivity_study(aircraft, base, log=log)
    t_study = time.perf_counter() - t0

    # --- Fig. 5: payload -------------------------------------------------------------------------
    t0 = time.perf_counter()
    case = GustCase(GustSpec.parse("non_uniform", lin.model.geometry.n_elements), FT_M, 2500.0 * FT_M)
    payload = []
    for w in FIG5_CENTER_POD_LB:
        if w == CENTER_POD_LB:
            d = table.spanwise["M2"]
            row = d.index("non_uniform", 2500.0)
            ph = _phugoid(ma)
        else:
            _, lin_w, ma_w = _model(aircraft.with_center_pod_mass(w * LBM_KG))
            d = spanwise_rms(lin_w, ma_w, [case], quantities=("M2",))["M2"]
            row = 0
            ph = _phugoid(ma_w)
        m2 = d.rms[row] * LB_FT
        payload.append({"center_pod_lb": w, "label": f"payload = {w:g} lb", "spanwise": (d, row),
                        "midspan_rms_lb_ft": float(m2[d.names.index(mid)]), "max_rms_lb_ft": float(m2.max()),
                        "station_of_max_ft": float(d.station_ft[int(np.argmax(m2))]), "phugoid_per_s": ph})
    t_payload = time.perf_counter() - t0
    log(f"[validation_gust] Fig. 5 payloads: {t_payload:.1f} s")

    # --- figures ---------------------------------------------------------------------------------
    st25 = table.statistics[table.index("strip:25", 2500.0)]
    figs = {
        "fig2": figures.plot_strip_response(transfer, st25.omega_radps, st25.psd[:, st25.names.index(mid)],
                                            figures_dir / "gust_fig2_strip25.png"),
        "fig3": figures.plot_whole_aircraft(sweep, table, figures_dir / "gust_fig3_whole_aircraft.png",
                                            coherence=(eta, gamma, wc, coh_labels)),
        "fig4": figures.plot_spanwise(table.spanwise, figures_dir / "gust_fig4_spanwise_rms.png"),
        "fig5": figures.plot_payload([(p["label"], *p["spanwise"]) for p in payload],
                                     figures_dir / "gust_fig5_payload.png"),
    }

    # --- Markdown --------------------------------------------------------------------------------
    L = lines
    L += [f"σ_w = 1 ft/s, U = {lin.model.aircraft.flight.airspeed_m_per_s / FT_M:g} ft/s at sea level, centre pod "
          f"{CENTER_POD_LB:g} lb, {lin.model.geometry.n_elements} strips, the gust a vertical velocity field of "
          "which each strip sees the component along its normal at trim (the `vertical` projection, the library's "
          f"default, `{DEFAULT_PROJECTION.value}`), Sears gust lift per unit span, one-sided Von Kármán / "
          "Houbolt–Sen spectra (`flexgust rms` prints the same table). The second set of columns is the paper's "
          "literal wording, a unit gust normal to every strip (`--projection normal`). "
          f"Output: {mid}, the flatwise bending moment on the right side "
          f"of the midspan node. The response is evaluated in modal form ({ma.eigenvalues.size} finite modes, "
          f"{len(table.statistics[0].names)} outputs) on {table.omega_radps.size} frequencies from "
          f"{table.omega_radps[0]:g} to {table.omega_radps[-1]:g} rad/s; Table 2 and the spanwise "
          f"distributions of Fig. 4 (five quantities: vz and V3 for panel d) took {t_table:.1f} s including the grid check.", ""]
    L += ["### Table 2: midspan bending moment RMS for a unit gust RMS", ""]
    rows_t = []
    for e, c in zip(table.entries, change["cells"]):
        en = table_n.entry(e.gust_model, e.length_scale_ft)
        rows_t.append([e.gust_model.replace("_", "-"), f"{e.length_scale_ft:g}", _fmt(e.paper_us, 0), _fmt(e.rms_us),
                       _fmt_pct(e.difference_percent), _fmt(e.rms), f"{e.n0_radps:.3f}", f"{e.n0_hz:.4f}",
                       f"{e.grid_change:.1e}", _fmt(en.rms_us), _fmt_pct(en.difference_percent),
                       f"{en.n0_radps:.3f}", _fmt_pct(c["change_percent"])])
    L += _md_table(["gust model", "L [ft]", "paper [lb-ft]", "vertical: ours [lb-ft]", "difference", "ours [N m]",
                    "N0 [rad/s]", "N0/2π [Hz]", "grid change", "unit normal: ours [lb-ft]", "difference",
                    "N0 [rad/s]", "vertical / unit normal"], rows_t)
    L += ["", "The strip-25 value (gust on strip 25 only, L = 2500 ft) is from the paper's text (145 lb-ft). N0 is "
          "eq. 50 in rad/s; N0/2π is Rice's zero up-crossing rate. Since σ_w = 1 ft/s, the RMS values are also the "
          "intensities A (lb-ft per ft/s). 'grid change' is that of the vertical columns; the unit-normal ones are "
          "evaluated on the same grid.", "", _projection_text(change), ""]
    unif = [abs(table.entry("uniform", Lf).difference_percent) for Lf in (2500.0, 500.0)]
    L += ["### Orderings stated by the paper", ""]
    ords = table.orderings()
    for o in ords:
        L.append(f"- {'✅' if o.holds else '❌'} {o.statement}: ours "
                 + " vs ".join(f"{v:.1f}" for v in o.ours_us) + " lb-ft; paper "
                 + " vs ".join(f"{v:g}" for v in o.paper_us) + f" ({o.source}).")
    mid_l = table.rms(f"M2@{mid.split('@')[1][:-1]}l", "non_uniform", 2500.0) * LB_FT
    L += ["", f"Grid convergence: refining every part of the frequency grid 2× changes no RMS of the sweep (any output, "
          f"any case) by more than {table.max_grid_change:.1e} (relative). Consistency: the spanwise-discrete variance "
          f"equals the sum of the 30 single-strip variances to {identity:.1e}. Left and right of the midspan node "
          f"the non-uniform RMS is {mid_l:.1f} and {table.entry('non_uniform', 2500.0).rms_us:.1f} lb-ft (a symmetric "
          "spectrum gives mirror-symmetric RMS).", ""]

    others = [abs(e.difference_percent) for e in table.entries
              if e.paper_us is not None and e.gust_model in ("non_uniform", "discrete")]
    L += ["### Sensitivity study (what moves the uniform value)", "",
          f"The uniform-gust RMS differs from the paper by {unif[0]:.0f} % (L = 2500 ft) and {unif[1]:.0f} % (500 ft), "
          f"the non-uniform and discrete ones by {min(others):.1f}–{max(others):.1f} %. Each row changes one "
          "modelling choice of the baseline "
          "and reruns trim, linearization, modes and the gust cases (values in lb-ft, differences against the "
          "paper):", ""]
    head = ["variant", "non-uniform 2500", "uniform 2500", "non-uniform 500", "uniform 500", "strip 25",
            "uniform N0 [rad/s]", "phugoid λ [1/s]"]
    rows_s = [["paper"] + [f"{PAPER_TABLE2_LB_FT[c]:g}" for c in STUDY_COLUMNS] + ["—", "—"]]
    for r in rows:
        v = r["values_lb_ft"]
        if v is None:
            rows_s.append([r["label"]] + ["—"] * 5 + ["—", r["note"]])
            continue
        cells = []
        for c in STUDY_COLUMNS:
            x = v[f"{c[0]}@{c[1]:g}"]
            cells.append("—" if x is None else f"{x:.1f} ({_fmt_pct(_pct(x, PAPER_TABLE2_LB_FT[c]), 0)})")
        ph = r["phugoid_per_s"]
        rows_s.append([r["label"]] + cells + [f"{v['uniform_n0_radps@2500']:.2f}",
                                             "—" if ph is None else f"{ph[0]:+.4f} ± {abs(ph[1]):.4f}i"])
    L += _md_table(head, rows_s)
    base_vals = rows[0]["values_lb_ft"]
    L += ["", "What the study shows:", ""]
    nv = strip_geometry(lin).normal_vertical
    L += _study_text(rows, base_vals, sum_sigma_n, bands, (float(nv.min()), float(nv.max())))
    L += ["", f"(Study run time {t_study:.0f} s.)", ""]

    L += ["### Fig. 5: effect of payload", "",
          "Non-uniform gust, L = 2500 ft; payload read as the centre-pod weight, as the paper's 250 lb case.", ""]
    L += _md_table(["centre pod [lb]", f"RMS {mid} [lb-ft]", "largest RMS along the span [lb-ft]", "at [ft from left tip]",
                    "phugoid λ [1/s]"],
                   [[f"{p['center_pod_lb']:g}", f"{p['midspan_rms_lb_ft']:.1f}", f"{p['max_rms_lb_ft']:.1f}",
                     f"{p['station_of_max_ft']:.0f}",
                     "—" if p["phugoid_per_s"] is None else
                     f"{p['phugoid_per_s'][0]:+.4f} ± {abs(p['phugoid_per_s'][1]):.4f}i"] for p in payload])
    mids = [p["midspan_rms_lb_ft"] for p in payload]
    trend = ("falls" if all(a > b for a, b in zip(mids, mids[1:])) else
             "rises" if all(a < b for a, b in zip(mids, mids[1:])) else "is not monotonic")
    L += ["", f"Our root bending RMS {trend} as the payload goes 250 → 150 → 50 lb "
          f"({' → '.join(f'{m:.0f}' for m in mids)} lb-ft). The paper's Fig. 5 shows the three curves on a 0–1000 lb-ft "
          "axis with the root values ordered by payload; no numbers are given, so this is a qualitative check.", ""]

    L += ["### Figures", ""]
    captions = {
        "fig2": "Fig. 2: gust on strip 25, L = 2500 ft — (a) gust PSD, (b) |H_fg|² per unit span (5.71 at ω → 0), "
                "(c) |H_xf|² of the midspan M2 per unit load on strip 25 (right axis: per total force on the 8 ft "
                "strip), (d) PSD of the midspan M2 (log axis).",
        "fig3": "Fig. 3: (a) midspan M2 PSD for gusts on strips 16, 20, 24, 27, 30; (b) RMS of the midspan M2 against "
                "the gust strip; (c) normalised Houbolt–Sen cross-spectra; (d) midspan M2 PSD for the three models.",
        "fig4": "Fig. 4: spanwise RMS of M2, F3, M1 and the vertical velocity (inertial v_z solid, body-frame V3 dashed) for the three models, L = 2500 ft (loads on both sides of "
                "every node, so pod discontinuities at 40 and 200 ft show as steps).",
        "fig5": "Fig. 5: spanwise RMS bending moment for centre pods of 250, 150 and 50 lb (non-uniform, L = 2500 ft).",
    }
    for k, p in figs.items():
        L += [f"![{captions[k]}]({_fig_link(figures_dir, p)})", "", f"*{captions[k]}*", ""]
    L += ["Notes. PSD panels use a logarithmic axis: the responses peak sharply below 0.5 rad/s, which the paper's "
          "linear, clipped axes hide.", ""]
    fig4d = vertical_velocity_comparison(table, lin, ma)
    L += vertical_velocity_text(fig4d)
    data["fig4d"] = fig4d

    # --- data ------------------------------------------------------------------------------------
    cells = ", ".join(f"{e.gust_model} L={e.length_scale_ft:g} ft {e.rms_us:.1f}/{e.paper_us:g} "
                      f"({e.difference_percent:+.1f} %)" for e in table.entries if e.paper_us is not None)
    n_hold = sum(bool(o.holds) for o in ords)
    unif_n = ", ".join(f"L={c['length_scale_ft']:g} ft {c['unit_normal_lb_ft']:.1f} ({c['change_percent']:+.0f} % "
                       "from it to the vertical projection)" for c in change["cells"] if c["gust_model"] == "uniform")
    rest = [c["change_percent"] for c in change["cells"] if c["gust_model"] != "uniform"]
    data["summary"] = [f"Table 2, midspan bending moment RMS for σ = 1 ft/s, vertical gust projected on each strip "
                       f"(the default), ours/paper [lb-ft]: {cells}. {n_hold} of {len(ords)} orderings stated by the "
                       f"paper hold. Under the paper's literal unit-normal wording the uniform values are {unif_n}; "
                       f"the other cells move by {min(rest):+.1f} to {max(rest):+.1f} % (the uniform RMS is a small "
                       "residual of cancelling strip responses; see the gust section)."]
    data.update({
        "units": "RMS in lb-ft (and N m where named), sigma_w = 1 ft/s, L in ft, N0 in rad/s and Hz",
        "output": mid,
        "projection": DEFAULT_PROJECTION.value,
        "table2_unit_normal": [{"gust_model": e.gust_model, "length_scale_ft": e.length_scale_ft, "rms_lb_ft": e.rms_us,
                                "paper_rms_lb_ft": e.paper_us, "difference_percent": e.difference_percent,
                                "n0_rad_per_s": e.n0_radps} for e in table_n.entries],
        "projection_change": change,
        "table2": [{"gust_model": e.gust_model, "length_scale_ft": e.length_scale_ft, "rms_lb_ft": e.rms_us,
                    "rms_n_m": e.rms, "paper_rms_lb_ft": e.paper_us, "difference_percent": e.difference_percent,
                    "n0_rad_per_s": e.n0_radps, "n0_hz": e.n0_hz, "grid_change_relative": e.grid_change}
                   for e in table.entries],
        "orderings": [{"statement": o.statement, "source": o.source, "holds": o.holds, "ours_lb_ft": list(o.ours_us),
                       "paper_lb_ft": list(o.paper_us)} for o in ords],
        "grid": {"n_frequencies": int(table.omega_radps.size), "max_grid_change_relative": table.max_grid_change,
                 "discrete_identity_relative": identity},
        "midspan_left_right_non_uniform_2500_lb_ft": [mid_l, table.entry("non_uniform", 2500.0).rms_us],
        "strip_rms_lb_ft": (sweep.rms * LB_FT).tolist(),
        "sum_strip_rms_lb_ft": sum_sigma_n,
        "variance_fractions_2500": bands,
        "sensitivity": [{k: v for k, v in r.items()} for r in rows],
        "payload": [{k: v for k, v in p.items() if k != "spanwise"} for p in payload],
        "spanwise_non_uniform_2500": {q: {"unit_us": d.unit_us, "station_ft": d.station_ft.tolist(),
                                          "rms_us": d.rms_us[d.index("non_uniform", 2500.0)].tolist()}
                                      for q, d in table.spanwise.items()},
        "figures": [_fig_link(figures_dir, p) for p in figs.values()],
        "seconds": {"table2_spanwise": t_table, "sensitivity": t_study, "payload": t_payload,
                    "total": time.perf_counter() - t_start},
    })
    log(f"[validation_gust] done in {time.perf_counter() - t_start:.1f} s")


if __name__ == "__main__":  # standalone preview: writes build/validation_gust.md and figures next to it
    import json
    import sys

    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "build" / "validation_gust"
    lines, data = [], {}
    gust_section(lines, data, out / "figures")
    (out / "validation_gust.md").write_text("\n".join(lines) + "\n")
    (out / "validation_gust.json").write_text(json.dumps(data, indent=1, default=float) + "\n")
    print(f"wrote {out}")
