#!/usr/bin/env python3
"""Generate the validation report: ``docs/VALIDATION.md``, ``docs/figures/*.png`` and ``docs/validation_data.json``.

Run by ``make validation`` (``.venv/bin/python tools/make_validation.py``).  Every number in the
document is computed here from the package's own output; nothing is typed in by hand except the
published reference values, which are named constants below (or read from
``docs/reference_data/``) together with their source.

Structure
---------
Each section of the document is one function ``section_<name>(ctx) -> Section`` listed in
:data:`SECTIONS`; it computes its results, writes its figures through ``ctx.figure(...)`` and
returns the Markdown body, a few summary lines for the top of the document and its raw numbers
(stored under the section's key in the JSON file).  To add a section, write such a function and
append it to :data:`SECTIONS`.

Readings of "payload".  Patil & Taylor (AIAA 2006-1638) call the weight of the whole centre pod
the payload (their case: 250 lb); Patil & Hodges (J. Aircraft 2006, and AeroBeams.jl which
digitized their figures) count payload on top of a 60 lb empty centre pod.  Everything here is
computed against the centre-pod weight W and quoted in both readings where it matters:
P&H payload = W - 60 lb.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

# One BLAS thread unless the caller says otherwise: on this project's shared 2-core machines the
# multithreaded OpenBLAS solves and QZ slow down several-fold as soon as another job runs, and
# single-threaded they are as fast when the machine is idle (measured).  Must precede numpy's import.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FIGURES = DOCS / "figures"
REPORT = DOCS / "VALIDATION.md"
DATA_FILE = DOCS / "validation_data.json"
PH_TRIM_CSV = DOCS / "reference_data" / "patil_hodges_2006_trim.csv"

import numpy as np  # noqa: E402
import scipy.interpolate  # noqa: E402
import scipy.linalg  # noqa: E402
from scipy.sparse.linalg import LinearOperator, eigs  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from flexgust_ros.analysis.linearize import linearize  # noqa: E402
from flexgust_ros.analysis.modes import (  # noqa: E402
    INFINITE_RATIO, NEUTRAL_ABSOLUTE, NEUTRAL_RELATIVE, equilibrated_pencil, modal_analysis)
from flexgust_ros.analysis.payload_sweep import (  # noqa: E402
    ONSET_BISECTIONS, TrimSweep, bisect_onset, find_onset, follow, stability_point, sweep_trims, track_branch)
from flexgust_ros.analysis.trim import solve_trim  # noqa: E402
from flexgust_ros.config import load_aircraft  # noqa: E402
from flexgust_ros.errors import TrimError  # noqa: E402
from flexgust_ros.units import FT_M, LBM_KG  # noqa: E402

# --------------------------------------------------------------------------------------------
# Published values (the only hand-entered numbers) and run settings
# --------------------------------------------------------------------------------------------

#: [lb] Patil & Taylor's case: the centre pod weighs 250 lb
PAPER_CENTER_POD_LB = 250.0
#: [lb] Patil & Taylor: the phugoid becomes unstable at a payload of 320 lb (their payload = centre-pod weight)
PAPER_PHUGOID_ONSET_LB = 320.0
#: the paper's "rigid" wing: every rigidity times 50
RIGID_FACTOR = 50.0

TRIM_WEIGHTS_LB = np.arange(0.0, 600.0 + 1e-9, 20.0)
TRIM_TABLE_STEP_LB = 40.0
PH_COMPARE_PAYLOADS_LB = (0.0, 100.0, 190.0, 250.0, 300.0, 400.0, 500.0)
PHUGOID_WEIGHTS_LB = np.arange(0.0, 600.0 + 1e-9, 10.0)
PHUGOID_GRID_STEP_LB = 50.0         # full labelled eigen-analysis every 50 lb
RIGID_EXTENSION_STEP_LB = 50.0      # rigid wing: continue past 600 lb to find its onset
RIGID_EXTENSION_MAX_LB = 1500.0
CONVERGENCE_ELEMENTS = (6, 12, 24, 30, 48)   # element counts keeping nodes at every 40 ft
CONVERGENCE_INFLOW = (4, 6, 8)

VARIANTS = {"flexible": "flexible", "rigid": f"rigid (stiffness x{RIGID_FACTOR:g})"}


# --------------------------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------------------------


def kg(lb):
    return float(lb) * LBM_KG


def lb(kg_):
    return float(kg_) / LBM_KG


def ph_payload(center_pod_lb, ctx):
    """Patil & Hodges payload [lb] of a centre pod of ``center_pod_lb``."""
    return center_pod_lb - ctx.empty_pod_lb


def fmt(x, nd=3, signed=False):
    """Fixed-point text of a number, '—' for None/NaN."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if abs(x) < 0.5 * 10.0 ** -nd:
        x = 0.0                     # no "-0.000"
    return f"{x:+.{nd}f}" if signed else f"{x:.{nd}f}"


def fmt_pct(diff, ref, nd=1):
    if diff is None or ref is None or ref == 0:
        return "—"
    return f"{100.0 * diff / abs(ref):+.{nd}f} %"


def fmt_complex(z, nd=4):
    if z is None:
        return "—"
    return f"{z.real:+.{nd}f} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.{nd}f}i"


def md_table(header, rows, align=None):
    """A Markdown table; ``align`` is a string of 'l'/'r' per column (default: first left, rest right)."""
    align = align or ("l" + "r" * (len(header) - 1))
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def jsonable(obj):
    """Numpy arrays/scalars and complex numbers to JSON types (complex -> [re, im])."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [jsonable(float(obj.real)), jsonable(float(obj.imag))]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def git_info():
    """(commit, dirty) of the repository, or (None, None) when not available."""
    def run(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=20)
    try:
        head = run("rev-parse", "--short=12", "HEAD")
        status = run("status", "--porcelain")
    except (OSError, subprocess.SubprocessError):
        return None, None
    commit = head.stdout.strip() if head.returncode == 0 else None
    dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
    return commit, dirty


def deg(rad):
    return math.degrees(rad)


# --------------------------------------------------------------------------------------------
# Reference data
# --------------------------------------------------------------------------------------------


def read_reference_csv(path):
    """{series: (payload_lb array, value array)} from a '#'-commented CSV with series,payload_lb,value."""
    rows = [line for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]
    out = {}
    for rec in csv.DictReader(rows):
        out.setdefault(rec["series"], ([], []))
        out[rec["series"]][0].append(float(rec["payload_lb"]))
        out[rec["series"]][1].append(float(rec["value"]))
    result = {}
    for k, (p, v) in out.items():
        p, v = np.array(p), np.array(v)
        order = np.argsort(p, kind="stable")
        result[k] = (p[order], v[order])
    return result


def interp_inside(p, v, x):
    """Linear interpolation of (p, v) at x, None outside [p.min(), p.max()]."""
    if x < p[0] - 1e-9 or x > p[-1] + 1e-9:
        return None
    return float(np.interp(x, p, v))


# --------------------------------------------------------------------------------------------
# Context and sections
# --------------------------------------------------------------------------------------------


@dataclass
class Section:
    key: str
    title: str
    body: str
    summary: list = field(default_factory=list)
    data: dict = field(default_factory=dict)
    seconds: float = 0.0


@dataclass
class Context:
    aircraft: object                       # the paper's aircraft (flexible, 250 lb centre pod)
    reference: dict                        # Patil & Hodges digitized trim data
    rigid: bool = True                     # also run the rigid-wing phugoid sweep
    full_spectrum: bool = False            # search every phugoid-sweep point's full spectrum
    figures: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    _sweeps: dict = field(default_factory=dict)

    def sweep(self, variant) -> TrimSweep:
        """The shared continuation sweep of a variant over PHUGOID_WEIGHTS_LB (cached)."""
        if variant not in self._sweeps:
            self._sweeps[variant] = sweep_trims(self.variant(variant), PHUGOID_WEIGHTS_LB * LBM_KG)
        return self._sweeps[variant]

    def sweep_lb(self, variant):
        """(weights [lb], trims, failures as (weight [lb], message)) of :meth:`sweep`."""
        s = self.sweep(variant)
        return PHUGOID_WEIGHTS_LB, list(s.trims), [(float(PHUGOID_WEIGHTS_LB[i]), msg) for i, msg in s.failures]

    @property
    def empty_pod_lb(self):
        return self.aircraft.center_pod_empty_mass_kg / LBM_KG

    def variant(self, name):
        """The aircraft of a variant ('flexible' or 'rigid')."""
        return self.aircraft if name == "flexible" else self.aircraft.with_stiffness_factor(RIGID_FACTOR)

    def figure(self, fig, name):
        FIGURES.mkdir(parents=True, exist_ok=True)
        path = FIGURES / name
        fig.savefig(path, dpi=110, metadata={"Software": None})
        plt.close(fig)
        self.figures.append(path)
        return path.relative_to(DOCS).as_posix()


def add_payload_axis(ax, ctx, label="Patil & Hodges payload = W − {e:g} lb  [lb]"):
    """Secondary x axis on top in P&H's payload reading."""
    e = ctx.empty_pod_lb
    sec = ax.secondary_xaxis("top", functions=(lambda w: w - e, lambda p: p + e))
    sec.set_xlabel(label.format(e=e), fontsize=8)
    sec.tick_params(labelsize=8)
    return sec


# --------------------------------------------------------------------------------------------
# Trim and eigenvalue machinery used by the sections
# --------------------------------------------------------------------------------------------


def finite_eigenvalues(lin):
    """All finite eigenvalues of (lambda A + B) v = 0 (no eigenvectors, no labels)."""
    A, B = equilibrated_pencil(lin)
    alpha, beta = scipy.linalg.eigvals(-B, A, homogeneous_eigvals=True)
    finite = np.abs(beta) > INFINITE_RATIO * np.abs(alpha)
    return alpha[finite] / beta[finite]


def is_unstable(lam):
    """The criterion of :attr:`flexgust_ros.analysis.modes.Mode.stable`, negated."""
    return lam.real > NEUTRAL_RELATIVE * abs(lam) + NEUTRAL_ABSOLUTE


# --------------------------------------------------------------------------------------------
# Section a: trim against centre-pod weight
# --------------------------------------------------------------------------------------------


TRIM_QUANTITIES = (
    # key, label, unit, P&H series prefix, converter from TrimResult
    ("aoa_deg", "angle of attack", "deg", "aoa", lambda t: deg(t.angle_of_attack_rad)),
    ("flap_deg", "flap deflection", "deg", "flap", lambda t: deg(t.flap_rad)),
    ("thrust_n", "thrust per motor", "N", "thrust", lambda t: t.thrust_per_motor_n),
    ("tip_deflection_m", "tip deflection", "m", None, lambda t: t.tip_deflection_m),
)
PH_SERIES_SUFFIX = {"aoa": "_deg", "flap": "_deg", "thrust": "_N"}


def section_trim(ctx: Context) -> Section:
    ref = ctx.reference
    e = ctx.empty_pod_lb
    W = TRIM_WEIGHTS_LB
    sweeps, splines, failures, timings = {}, {}, {}, {}
    for v in VARIANTS:
        t0 = time.perf_counter()
        Wall, trims_all, fail_all = ctx.sweep_lb(v)  # shared with the phugoid section (finer steps)
        pick = [int(np.argmin(np.abs(Wall - w))) for w in W]
        assert np.allclose(Wall[pick], W), "trim weights must be a subset of the shared sweep"
        trims = [trims_all[i] for i in pick]
        fail = [f for f in fail_all if np.any(np.isclose(f[0], W))]
        timings[v] = time.perf_counter() - t0
        failures[v] = fail
        ok = np.array([t is not None for t in trims])
        sweeps[v] = {"center_pod_lb": W[ok], "ph_payload_lb": W[ok] - e,
                     "iterations": [t.iterations for t in trims if t is not None],
                     "residual_norm": [t.residual_norm for t in trims if t is not None]}
        for key, _, _, _, conv in TRIM_QUANTITIES:
            sweeps[v][key] = np.array([conv(t) for t in trims if t is not None])
        splines[v] = {key: scipy.interpolate.CubicSpline(W[ok], sweeps[v][key]) for key, *_ in TRIM_QUANTITIES}

    # the paper's case, trimmed directly (cold start)
    case = {}
    for v in VARIANTS:
        tr = solve_trim(ctx.variant(v).with_center_pod_mass(kg(PAPER_CENTER_POD_LB)))
        case[v] = {key: conv(tr) for key, _, _, _, conv in TRIM_QUANTITIES}
        case[v].update(iterations=tr.iterations, residual_norm=tr.residual_norm, wall_s=tr.timings_s.get("total"))

    def ph_value(prefix, v, payload):
        s = ref.get(f"{prefix}_{v}{PH_SERIES_SUFFIX[prefix]}")
        return None if s is None else interp_inside(s[0], s[1], payload)

    # ---- figure
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
    colors = {"flexible": "C0", "rigid": "C1"}
    for ax, (key, label, unit, prefix, _) in zip(axes.ravel(), TRIM_QUANTITIES):
        for v in VARIANTS:
            ax.plot(sweeps[v]["center_pod_lb"], sweeps[v][key], "-o", ms=3, color=colors[v], label=f"ours, {VARIANTS[v]}")
            if prefix:
                s = ref.get(f"{prefix}_{v}{PH_SERIES_SUFFIX[prefix]}")
                if s is not None and not (prefix == "thrust" and v == "rigid"):
                    name = ("Patil & Hodges (digitized), flexible and rigid (one flat series)" if prefix == "thrust"
                            else f"Patil & Hodges (digitized), {v}")
                    ax.plot(s[0] + e, s[1], "x" if v == "flexible" else "+", color=colors[v] if prefix != "thrust" else "k",
                            ms=6, ls="none", label=name)
        ax.axvline(PAPER_CENTER_POD_LB, color="0.6", ls=":", lw=1)
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        add_payload_axis(ax, ctx)
    for ax in axes[1]:
        ax.set_xlabel("centre-pod weight W [lb]  (= Patil & Taylor payload)")
    fig.suptitle("Trim in level flight at 40 ft/s against centre-pod weight\n"
                 f"(Patil & Hodges points plotted at W = {e:g} lb + their payload; dotted line: the paper's "
                 f"{PAPER_CENTER_POD_LB:g} lb case)", fontsize=10)
    fig.tight_layout()
    fig_path = ctx.figure(fig, "trim_vs_payload.png")

    # ---- tables
    body = []
    body.append(
        "Level flight at 40 ft/s, sea level; trim unknowns: angle of attack (state at the midspan reference node), one "
        "common flap deflection of all six flap groups (positive trailing edge down) and one equal thrust of the five "
        f"motors. Sweep of the centre-pod weight W = 0..{W[-1]:g} lb in {W[1] - W[0]:g} lb steps (points of a continuation "
        f"sweep in {PHUGOID_WEIGHTS_LB[1] - PHUGOID_WEIGHTS_LB[0]:g} lb steps, each trim starting from the previous one, "
        f"shared with section 2), flexible wing and the \"rigid\" wing (all rigidities x{RIGID_FACTOR:g}). "
        f"Patil & Hodges (P&H) give payload on top of a {e:g} lb empty centre pod, so their payload p corresponds to "
        f"W = p + {e:g} lb here.")
    body.append(f"![Trim against centre-pod weight]({fig_path})")
    body.append("Definitions that differ from the reference: our angle of attack is that of the flight velocity at the "
                "midspan reference node, atan(−V₃/V₂); AeroBeams (whose digitization of P&H is the reference) labels "
                "its curve \"trim root AoA\", the effective angle of attack of the mid-span element. Tip deflection is the "
                "rise of the wing tips relative to midspan, deformed minus undeformed (no reference values).")
    for v, fail in failures.items():
        if fail:
            body.append(f"**Trim failures ({VARIANTS[v]}):** " + "; ".join(f"W = {w:g} lb: {m}" for w, m in fail))

    body.append(f"### Trim at every {TRIM_TABLE_STEP_LB:g} lb\n")
    rows = []
    for w in np.arange(0.0, W[-1] + 1e-9, TRIM_TABLE_STEP_LB):
        r = [fmt(w, 0), fmt(w - e, 0)]
        for key, *_ in TRIM_QUANTITIES:
            for v in VARIANTS:
                i = np.flatnonzero(np.isclose(sweeps[v]["center_pod_lb"], w))
                r.append(fmt(sweeps[v][key][i[0]], 3 if key != "thrust_n" else 2) if i.size else "—")
        rows.append(r)
    hdr = ["W [lb]", "P&H payload [lb]"]
    for _, label, unit, *_ in TRIM_QUANTITIES:
        hdr += [f"{label} flex. [{unit}]", f"{label} rigid [{unit}]"]
    body.append(md_table(hdr, rows))

    # the paper's case
    body.append(f"### The paper's case: centre pod {PAPER_CENTER_POD_LB:g} lb (P&H payload {PAPER_CENTER_POD_LB - e:g} lb)\n")
    rows = []
    for key, label, unit, prefix, _ in TRIM_QUANTITIES:
        for v in VARIANTS:
            ours = case[v][key]
            theirs = ph_value(prefix, v, PAPER_CENTER_POD_LB - e) if prefix else None
            diff = None if theirs is None else ours - theirs
            rows.append([f"{label} [{unit}]", VARIANTS[v], fmt(theirs, 3), fmt(ours, 3), fmt(diff, 3, True),
                         fmt_pct(diff, theirs)])
    rows.append(["tip deflection [ft]", VARIANTS["flexible"], "—", fmt(case["flexible"]["tip_deflection_m"] / FT_M, 2), "—", "—"])
    body.append(md_table(["quantity", "wing", "P&H (digitized, interpolated)", "ours", "ours − P&H", "difference"], rows,
                         "llrrrr"))
    body.append(f"Converged to a scaled residual of {case['flexible']['residual_norm']:.1e} in "
                f"{case['flexible']['iterations']} Newton iterations from a cold start "
                f"({case['flexible']['wall_s']:.2f} s).")

    # ours vs P&H at their payloads
    body.append("### Ours against Patil & Hodges\n")
    body.append(f"At P&H payloads {', '.join(f'{p:g}' for p in PH_COMPARE_PAYLOADS_LB)} lb, i.e. W = payload + {e:g} lb. "
                "Ours: cubic interpolation of the sweep above; P&H: linear interpolation of the digitized points, only "
                "inside their digitized payload range (— outside it). Difference = ours − P&H, in the quantity's unit and "
                "in per cent of the P&H value.")
    comparison = {}
    for key, label, unit, prefix, _ in TRIM_QUANTITIES:
        if not prefix:
            continue
        rows = []
        comparison[key] = {}
        for p in PH_COMPARE_PAYLOADS_LB:
            r = [fmt(p, 0), fmt(p + e, 0)]
            for v in VARIANTS:
                ours = float(splines[v][key](p + e))
                theirs = ph_value(prefix, v, p)
                diff = None if theirs is None else ours - theirs
                r += [fmt(theirs, 3), fmt(ours, 3), fmt(diff, 3, True), fmt_pct(diff, theirs)]
                comparison[key].setdefault(v, []).append({"ph_payload_lb": p, "center_pod_lb": p + e, "ph": theirs,
                                                          "ours": ours, "diff": diff})
            rows.append(r)
        hdr = ["P&H payload [lb]", "W [lb]"]
        for v in VARIANTS:
            hdr += [f"P&H {v}", f"ours {v}", "Δ", "Δ %"]
        body.append(f"**{label.capitalize()} [{unit}]**\n\n" + md_table(hdr, rows))

    # statistics over all digitized points
    body.append("**Over every digitized point** (ours interpolated at W = payload + "
                f"{e:g} lb; Δ = ours − P&H):\n")
    rows, stats, summary = [], {}, []
    for key, label, unit, prefix, _ in TRIM_QUANTITIES:
        if not prefix:
            continue
        for v in VARIANTS:
            name = f"{prefix}_{v}{PH_SERIES_SUFFIX[prefix]}"
            if name not in ref:
                continue
            p, val = ref[name]
            d = splines[v][key](p + e) - val
            i = int(np.argmax(np.abs(d)))
            st = {"series": name, "n": int(p.size), "payload_range_lb": [float(p[0]), float(p[-1])],
                  "diff_min": float(d.min()), "diff_max": float(d.max()), "diff_rms": float(np.sqrt(np.mean(d ** 2))),
                  "max_abs_diff": float(abs(d[i])), "max_abs_at_payload_lb": float(p[i]),
                  "max_abs_pct": float(100 * abs(d[i]) / abs(val[i]))}
            stats[name] = st
            rows.append([f"{label}, {v}", st["n"], f"{p[0]:.0f}..{p[-1]:.0f}", fmt(d.min(), 3, True), fmt(d.max(), 3, True),
                         fmt(st["diff_rms"], 3), f"{abs(d[i]):.3f} ({st['max_abs_pct']:.1f} %) at {p[i]:.0f} lb"])
            st["diff_mean"] = float(d.mean())
            sign = ("higher" if d.min() > 0 else "lower" if d.max() < 0 else None)
            trend = (f"ours is {sign} than P&H everywhere, by {np.abs(d).min():.2f}..{np.abs(d).max():.2f} {unit}"
                     if sign else f"ours − P&H ranges {d.min():+.2f}..{d.max():+.2f} {unit}")
            summary.append(f"Trim {label}, {VARIANTS[v]}: {trend} over P&H payloads {p[0]:.0f}..{p[-1]:.0f} lb "
                           f"(largest |Δ| {abs(d[i]):.2f} {unit} at payload {p[i]:.0f} lb, where P&H give {val[i]:.2f} {unit}: "
                           f"{st['max_abs_pct']:.1f} %).")
    body.append(md_table(["quantity", "points", "P&H payload range [lb]", "min Δ", "max Δ", "RMS Δ", "largest abs. Δ (% of P&H) at payload"], rows,
                         "lrrrrrr"))
    fl, rg = stats.get("flap_flexible_deg"), stats.get("flap_rigid_deg")
    if fl and rg:
        body.append(f"The flap offset is nearly the same for the flexible and the rigid wing (mean Δ {fl['diff_mean']:+.3f} "
                    f"and {rg['diff_mean']:+.3f} deg), i.e. it does not come from the structure; it is the largest "
                    "disagreement in trim. At P&H payloads near 500 lb the flexible flap angle itself goes to zero, so "
                    "the per-cent difference there is large while the absolute one stays about 0.3 deg.")
    thrust_note = ("The P&H thrust \"reference\" is one flat level of 37 N read off their figure for all payloads and "
                   "for both wings (see the CSV header), not a digitized curve: our thrust varies by only "
                   f"{sweeps['flexible']['thrust_n'].min():.2f}..{sweeps['flexible']['thrust_n'].max():.2f} N over the sweep, "
                   "so the comparison says only that the drag level agrees to about one per cent.")
    body.append(thrust_note)

    return Section(
        key="trim", title="Trim against centre-pod weight", body="\n\n".join(body), summary=summary,
        data={"sweeps": sweeps, "paper_case": case, "comparison": comparison, "statistics": stats,
              "failures": failures, "sweep_seconds": timings, "figure": fig_path})


# --------------------------------------------------------------------------------------------
# Section b: phugoid and stability against centre-pod weight
# --------------------------------------------------------------------------------------------


def phugoid_sweep(ctx, variant, full_spectrum_everywhere):
    """Trims, labelled eigen-analyses every PHUGOID_GRID_STEP_LB, the tracked phugoid at every weight.

    Returns a dict of results (see the keys at the end).
    """
    base = ctx.variant(variant)
    sweep = ctx.sweep(variant)
    weights, trims, failures = ctx.sweep_lb(variant)
    n = len(weights)
    grid = [i for i, w in enumerate(weights) if abs(w / PHUGOID_GRID_STEP_LB - round(w / PHUGOID_GRID_STEP_LB)) < 1e-9]
    labelled, unstable, flight = {}, {}, {}
    for i in grid:
        if trims[i] is None:
            continue
        lin = linearize(trims[i])
        ma = modal_analysis(lin)
        point = stability_point(trims[i], ma)
        labelled[i] = None if point.phugoid is None else point.phugoid.eigenvalue
        unstable[i] = [describe_mode(lin, ma, m) for m in point.unstable]
        flight[i] = [(m.label, m.eigenvalue) for m in ma.modes
                     if m.kind == "flight" and m.symmetric and m.eigenvalue.imag >= 0 and abs(m.eigenvalue) < 1.0]

    # seed: the labelled phugoid at the paper's case (or the grid point nearest to it)
    seeds = [i for i in grid if labelled.get(i) is not None]
    i0 = min(seeds, key=lambda i: abs(weights[i] - PAPER_CENTER_POD_LB))
    track = track_branch(sweep, i0, labelled[i0])
    lam = list(track.eigenvalues)
    lost = {d: (float(weights[i]), why) for d, (i, why) in track.lost.items()}

    # other unstable eigenvalues at every weight (unlabelled, full spectrum)
    other_unstable = [None] * n
    if full_spectrum_everywhere:
        for i in range(n):
            if trims[i] is None:
                continue
            if i in unstable:
                other_unstable[i] = [d["eigenvalue"] for d in unstable[i]
                                     if lam[i] is None or abs(d["eigenvalue"] - lam[i]) > 1e-6 * abs(d["eigenvalue"])]
                continue
            ev = finite_eigenvalues(linearize(trims[i]))
            ev = ev[(ev.imag >= 0)]
            bad = [complex(z) for z in ev if is_unstable(z)]
            other_unstable[i] = [z for z in bad if lam[i] is None or abs(z - lam[i]) > 1e-6 * abs(z)]

    onset = onset_lb(find_onset(base, sweep, track, ONSET_BISECTIONS))
    return {"weights": weights, "trims": trims, "failures": failures, "grid": grid, "labelled": labelled,
            "unstable": unstable, "flight": flight, "lambda": lam, "lost": lost, "seed_index": i0,
            "other_unstable": other_unstable, "onset": onset}


def describe_mode(lin, ma, mode):
    """A mode's label and eigenvalue, the share of its strain energy in the internal forces F (extension and
    shear, against the moments M: bending and torsion), and its eigenvalue recomputed by shift-invert on the
    unequilibrated pencil (relative difference to the QZ value), to tell round-off from the model's own."""
    m = lin.model
    st, sec = m.states, m.section
    v = ma.right[:, mode.index]
    e_f = sum(float(np.sum(np.abs(st.view(v, f)) ** 2 * np.diag(sec.R))) for f in ("F_l", "F_r"))
    e_m = sum(float(np.sum(np.abs(st.view(v, f)) ** 2 * np.diag(sec.T))) for f in ("M_l", "M_r"))
    lam = mode.eigenvalue
    sigma = lam * (1 + 1e-9) + 1e-9j * abs(lam)
    lu = scipy.linalg.lu_factor(-lin.B - sigma * lin.A, check_finite=False)
    op = LinearOperator(lin.A.shape, matvec=lambda x: scipy.linalg.lu_solve(lu, lin.A @ x, check_finite=False),
                        dtype=complex)
    mu = eigs(op, k=1, which="LM", return_eigenvectors=False, v0=np.ones(lin.A.shape[0], dtype=complex))
    lam_raw = complex(sigma + 1.0 / mu[0])
    return {"label": mode.label, "eigenvalue": lam, "force_energy_share": e_f / max(e_f + e_m, 1e-300),
            "unscaled_eigenvalue": lam_raw, "unscaled_relative_difference": abs(lam_raw - lam) / abs(lam)}


def onset_lb(onset):
    """The report's form (weights in lb) of a :class:`~flexgust_ros.analysis.payload_sweep.PhugoidOnset`."""
    if onset is None:
        return None
    return {"bracket_lb": [lb(m) for m in onset.bracket_kg], "linear_lb": lb(onset.linear_kg),
            "refined_lb": lb(onset.refined_kg), "final_bracket_lb": [lb(m) for m in onset.final_bracket_kg],
            "bisection_points": [(lb(m), z) for m, z in onset.bisection_points],
            "frequency_radps": onset.frequency_radps}


def extend_rigid(ctx, res):
    """Continue the rigid-wing phugoid branch past the sweep in coarse steps until it goes unstable."""
    base = ctx.variant("rigid")
    w = [float(x) for x in res["weights"]]
    lam = list(res["lambda"])
    if lam[-1] is None or lam[-2] is None:
        return None
    trim, pts = res["trims"][-1], []
    wa, la, wb, lb_ = w[-2], lam[-2], w[-1], lam[-1]
    while wb < RIGID_EXTENSION_MAX_LB - 1e-9:
        wn = wb + RIGID_EXTENSION_STEP_LB
        try:
            tr = solve_trim(base.with_center_pod_mass(kg(wn)), initial=trim)
        except TrimError as exc:
            return {"points": pts, "onset": None, "stopped": f"no trim at W = {wn:g} lb: {exc}"}
        found = follow(linearize(tr), lb_ + (lb_ - la) * (wn - wb) / (wb - wa))
        if found is None:
            return {"points": pts, "onset": None, "stopped": f"phugoid branch lost at W = {wn:g} lb"}
        pts.append((wn, found))
        if lb_.real <= 0.0 < found.real:
            onset = onset_lb(bisect_onset(base, kg(wb), kg(wn), trim, lb_, found, ONSET_BISECTIONS))
            return {"points": pts, "onset": onset, "stopped": None}
        wa, la, wb, lb_, trim = wb, lb_, wn, found, tr
    return {"points": pts, "onset": None, "stopped": f"still stable at W = {wb:g} lb (search limit)"}


def section_phugoid(ctx: Context) -> Section:
    e = ctx.empty_pod_lb
    W = PHUGOID_WEIGHTS_LB
    variants = ["flexible"] + (["rigid"] if ctx.rigid else [])
    res, ext, seconds = {}, None, {}
    for v in variants:
        t0 = time.perf_counter()
        res[v] = phugoid_sweep(ctx, v, full_spectrum_everywhere=(ctx.full_spectrum and v == "flexible"))
        if v == "rigid" and res[v]["onset"] is None:
            ext = extend_rigid(ctx, res[v])
        seconds[v] = time.perf_counter() - t0

    flex = res["flexible"]
    body, summary = [], []
    body.append(
        f"Flexible and rigid wing, centre-pod weight W = 0..{W[-1]:g} lb in {W[1] - W[0]:g} lb steps (trims by continuation; "
        "the trim section uses the same trims). "
        f"At every {PHUGOID_GRID_STEP_LB:g} lb the full labelled eigen-analysis (`modal_analysis`, QZ of the whole "
        "pencil) is run; at every point the phugoid eigenvalue is followed along its branch from the labelled phugoid at "
        f"W = {W[flex['seed_index']]:g} lb (shift-invert Arnoldi about the extrapolated eigenvalue; it is checked against "
        "the label at every grid point). Other unstable modes are looked for in the full spectrum at every grid point"
        + (f" and, in this run, at every {W[1] - W[0]:g} lb point" if ctx.full_spectrum else
           " (`--full-spectrum` extends that search to every sweep point)") + ". The onset is where the phugoid's real part changes sign: first by linear interpolation between the "
        f"two sweep points around the crossing, then refined by {ONSET_BISECTIONS} bisection trims between them.")

    # ---- figure
    fig, axes = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True)
    colors = {"flexible": "C0", "rigid": "C1"}
    for v in variants:
        r = res[v]
        ok = [i for i in range(len(W)) if r["lambda"][i] is not None]
        w_ok = np.array([W[i] for i in ok])
        z = np.array([r["lambda"][i] for i in ok])
        axes[0].plot(w_ok, z.real, "-", marker=".", color=colors[v], label=f"ours, {VARIANTS[v]}")
        axes[1].plot(w_ok, np.abs(z), "-", marker=".", color=colors[v], label=f"ours, {VARIANTS[v]}: natural frequency |λ|")
        axes[1].plot(w_ok, z.imag, "--", color=colors[v], lw=1, label=f"ours, {VARIANTS[v]}: damped frequency Im λ")
        if r["onset"]:
            axes[0].plot([r["onset"]["refined_lb"]], [0.0], "o", mfc="none", color=colors[v], ms=9,
                         label=f"our onset, {v}: W = {r['onset']['refined_lb']:.1f} lb")
    for ax in axes:
        ax.axvline(PAPER_PHUGOID_ONSET_LB, color="C3", ls="--", lw=1.2,
                   label=f"Patil & Taylor onset: {PAPER_PHUGOID_ONSET_LB:g} lb" if ax is axes[0] else None)
        ax.axvline(PAPER_CENTER_POD_LB, color="0.6", ls=":", lw=1)
        ax.grid(alpha=0.3)
        add_payload_axis(ax, ctx)
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[0].set_ylabel("phugoid real part Re λ [1/s]")
    axes[1].set_ylabel("phugoid frequency [rad/s]")
    axes[1].set_xlabel("centre-pod weight W [lb]  (= Patil & Taylor payload; dotted: their 250 lb case)")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    fig.suptitle("Phugoid eigenvalue against centre-pod weight (level flight, 40 ft/s)", fontsize=10)
    fig.tight_layout()
    fig_path = ctx.figure(fig, "phugoid_vs_payload.png")
    body.append(f"![Phugoid against centre-pod weight]({fig_path})")

    # ---- table every 50 lb
    for v in variants:
        r = res[v]
        rows = []
        for i in r["grid"]:
            z = r["lambda"][i]
            lab = r["labelled"].get(i)
            if z is not None:
                check = "✓" if lab is not None and abs(lab - z) <= 1e-6 * abs(z) else (
                    f"label on {fmt_complex(lab)}" if lab is not None else "no label")
            else:
                check = f"not oscillatory; 'phugoid' label on {fmt_complex(lab)}" if lab is not None else "—"
            zz = z if z is not None else None
            rows.append([fmt(W[i], 0), fmt(W[i] - e, 0), fmt(zz.real, 4, True) if zz else "—",
                         fmt(zz.imag, 4) if zz else "—", fmt(abs(zz), 4) if zz else "—",
                         fmt(-zz.real / abs(zz), 4, True) if zz else "—",
                         fmt(2 * math.pi / zz.imag, 1) if zz else "—", check])
        body.append(f"### Phugoid every {PHUGOID_GRID_STEP_LB:g} lb, {VARIANTS[v]}\n\n" + md_table(
            ["W [lb]", "P&H payload [lb]", "Re λ [1/s]", "Im λ [rad/s]", "ω_n = \\|λ\\| [rad/s]", "damping ratio ζ",
             "period [s]", "label check"], rows))
        if r["lost"].get(-1):
            wl, why = r["lost"][-1]
            body.append(f"Below W = {wl + (W[1] - W[0]):g} lb the branch could not be followed ({VARIANTS[v]}: at "
                        f"W = {wl:g} lb {why}; the phugoid pair is no longer oscillatory there, and `modal_analysis`'s "
                        "'phugoid' label then falls on a faster symmetric mode, as the check column shows).")
        if r["lost"].get(+1):
            wl, why = r["lost"][+1]
            body.append(f"Above W = {wl - (W[1] - W[0]):g} lb the branch could not be followed ({VARIANTS[v]}: {why}).")
        if r["failures"]:
            body.append(f"Trim failures ({VARIANTS[v]}): " + "; ".join(f"W = {w:g} lb: {m}" for w, m in r["failures"]))

    # ---- onset
    body.append("### Onset of the phugoid instability\n")
    rows, onset_data = [], {}
    o = flex["onset"]
    if o:
        w_on = o["refined_lb"]
        rows.append(["Patil & Taylor: payload = centre-pod weight", fmt(PAPER_PHUGOID_ONSET_LB, 0), fmt(w_on, 1),
                     fmt(w_on - PAPER_PHUGOID_ONSET_LB, 1, True), fmt_pct(w_on - PAPER_PHUGOID_ONSET_LB, PAPER_PHUGOID_ONSET_LB)])
        rows.append([f"Patil & Hodges: payload on top of the {e:g} lb pod (same weight: {PAPER_PHUGOID_ONSET_LB:g} − {e:g})",
                     fmt(PAPER_PHUGOID_ONSET_LB - e, 0), fmt(w_on - e, 1), fmt(w_on - PAPER_PHUGOID_ONSET_LB, 1, True),
                     fmt_pct(w_on - PAPER_PHUGOID_ONSET_LB, PAPER_PHUGOID_ONSET_LB - e)])
        rows.append([f"if the paper's {PAPER_PHUGOID_ONSET_LB:g} lb were a P&H payload (centre pod "
                     f"{PAPER_PHUGOID_ONSET_LB + e:g} lb)", fmt(PAPER_PHUGOID_ONSET_LB, 0), fmt(w_on - e, 1),
                     fmt(w_on - e - PAPER_PHUGOID_ONSET_LB, 1, True), fmt_pct(w_on - e - PAPER_PHUGOID_ONSET_LB, PAPER_PHUGOID_ONSET_LB)])
        body.append(md_table(["reading of \"payload\"", "paper [lb]", "ours [lb]", "ours − paper [lb]", "difference"], rows,
                             "lrrrr"))
        body.append(
            f"Flexible wing: Re λ changes sign between W = {o['bracket_lb'][0]:g} and {o['bracket_lb'][1]:g} lb; linear "
            f"interpolation gives W = {o['linear_lb']:.2f} lb, {len(o['bisection_points'])} bisection trims narrow the "
            f"bracket to {o['final_bracket_lb'][0]:.3f}..{o['final_bracket_lb'][1]:.3f} lb and give "
            f"**W = {w_on:.1f} lb** (P&H payload {w_on - e:.1f} lb), where the phugoid's frequency is "
            f"{o['frequency_radps']:.3f} rad/s. Bisection points: "
            + ", ".join(f"{w:.2f} lb: {fmt_complex(z, 5)}" for w, z in o["bisection_points"]) + ".")
        summary.append(f"Phugoid onset (flexible): ours W = {w_on:.1f} lb centre-pod weight (P&H payload {w_on - e:.1f} lb) "
                       f"against Patil & Taylor's {PAPER_PHUGOID_ONSET_LB:g} lb: {w_on - PAPER_PHUGOID_ONSET_LB:+.1f} lb "
                       f"({100 * (w_on - PAPER_PHUGOID_ONSET_LB) / PAPER_PHUGOID_ONSET_LB:+.1f} %).")
        onset_data["flexible"] = o
    else:
        body.append(f"**No onset found for the flexible wing in 0..{W[-1]:g} lb** (the tracked phugoid keeps one sign).")
        summary.append(f"Phugoid onset (flexible): none found in 0..{W[-1]:g} lb, against the paper's "
                       f"{PAPER_PHUGOID_ONSET_LB:g} lb.")
    if ctx.rigid:
        rr = res["rigid"]
        if rr["onset"]:
            body.append(f"Rigid wing (x{RIGID_FACTOR:g}): onset at W = {rr['onset']['refined_lb']:.1f} lb "
                        f"(P&H payload {rr['onset']['refined_lb'] - e:.1f} lb).")
            onset_data["rigid"] = rr["onset"]
        else:
            zs = [z for z in rr["lambda"] if z is not None]
            zmax = max(zs, key=lambda z: z.real)
            txt = (f"Rigid wing (x{RIGID_FACTOR:g}): the phugoid stays stable over the whole sweep 0..{W[-1]:g} lb "
                   f"(largest real part {zmax.real:+.4f} 1/s, at W = {W[rr['lambda'].index(zmax)]:g} lb).")
            if ext:
                if ext["onset"]:
                    wr = ext["onset"]["refined_lb"]
                    txt += (f" Continuing its branch beyond the sweep in {RIGID_EXTENSION_STEP_LB:g} lb steps, it becomes "
                            f"unstable at **W = {wr:.1f} lb** (P&H payload {wr - e:.1f} lb; bracket "
                            f"{ext['onset']['bracket_lb'][0]:g}..{ext['onset']['bracket_lb'][1]:g} lb, refined by "
                            f"{len(ext['onset']['bisection_points'])} bisection trims)")
                    txt += f", {wr / o['refined_lb']:.2f} times the flexible wing's onset weight." if o else "."
                    onset_data["rigid"] = ext["onset"]
                else:
                    txt += f" Beyond the sweep: {ext['stopped']}."
                body.append(txt)
            summary.append(txt.replace("**", ""))
            onset_data["rigid_extension"] = ext
    else:
        body.append("The rigid-wing phugoid sweep was skipped in this run (`--no-rigid`).")

    # ---- the paper's case
    i250 = int(np.argmin(np.abs(W - PAPER_CENTER_POD_LB)))
    z = flex["lambda"][i250]
    body.append(f"### Phugoid at the paper's case, W = {W[i250]:g} lb (P&H payload {W[i250] - e:g} lb)\n")
    rows = [[VARIANTS[v], fmt_complex(res[v]["lambda"][i250], 5), fmt(abs(res[v]["lambda"][i250]), 4),
             fmt(res[v]["lambda"][i250].imag, 4), fmt(-res[v]["lambda"][i250].real / abs(res[v]["lambda"][i250]), 4, True),
             fmt(2 * math.pi / res[v]["lambda"][i250].imag, 1),
             fmt(math.log(2) / abs(res[v]["lambda"][i250].real), 1)]
            for v in variants if res[v]["lambda"][i250] is not None]
    body.append(md_table(["wing", "λ [1/s]", "ω_n [rad/s]", "ω_d [rad/s]", "ζ", "period [s]", "time to half amplitude [s]"],
                         rows, "lrrrrrr"))
    body.append("No published phugoid eigenvalue is in the reference data, so this is ours only.")
    summary.append(f"Phugoid at W = {W[i250]:g} lb (flexible): λ = {fmt_complex(z, 4)} 1/s, ω_n = {abs(z):.3f} rad/s, "
                   f"ζ = {-z.real / abs(z):.3f}, period {2 * math.pi / z.imag:.1f} s (no published value to compare).")

    # ---- other unstable modes
    body.append("### Other unstable modes\n")
    other = {}
    for v in variants:
        r = res[v]
        for i in r["grid"]:
            for d in r["unstable"].get(i, []):
                zz = d["eigenvalue"]
                if r["lambda"][i] is not None and abs(zz - r["lambda"][i]) <= 1e-6 * abs(zz):
                    continue
                other.setdefault(v, []).append({"center_pod_lb": float(W[i]), **d})
    lines = []
    for v in variants:
        if not other.get(v):
            lines.append(f"- {VARIANTS[v]}: none at any {PHUGOID_GRID_STEP_LB:g} lb grid point besides the phugoid.")
            continue
        rows = [[fmt(d["center_pod_lb"], 0), d["label"], fmt_complex(d["eigenvalue"], 4),
                 f"{d['eigenvalue'].real / abs(d['eigenvalue']):.1e}", f"{d['force_energy_share']:.3f}",
                 f"{d['unscaled_relative_difference']:.0e}"] for d in other[v]]
        lines.append(f"- {VARIANTS[v]}, at the {PHUGOID_GRID_STEP_LB:g} lb grid points (labelled by `modal_analysis`):\n\n"
                     + md_table(["W [lb]", "label", "λ [1/s]", "Re λ / \\|λ\\|", "strain energy share in F",
                                 "rel. diff. unequilibrated pencil"], rows, "rlrrrr"))
    if ctx.full_spectrum:
        first = next((W[i] for i, x in enumerate(flex["other_unstable"]) if x), None)
        counts = [(W[i], len(x)) for i, x in enumerate(flex["other_unstable"]) if x]
        if first is None:
            lines.append(f"- flexible, full spectrum at every {W[1] - W[0]:g} lb point: no unstable eigenvalue other than "
                         "the phugoid anywhere in the sweep.")
        else:
            hf = [zz for x in flex["other_unstable"] if x for zz in x]
            lines.append(f"- flexible, full spectrum at every {W[1] - W[0]:g} lb point: eigenvalues other than the phugoid "
                         f"lie in the right half plane from W = {first:g} lb on ("
                         + ", ".join(f"{w:g} lb: {c}" for w, c in counts) + " upper-half-plane eigenvalues) at "
                         f"{min(abs(q) for q in hf):.0f}..{max(abs(q) for q in hf):.0f} rad/s.")
    body.append("\n".join(lines))
    allo = [d for v in variants for d in other.get(v, [])]
    if allo:
        zs = [d["eigenvalue"] for d in allo]
        w_first = min(d["center_pod_lb"] for d in allo)
        fmin = min(d["force_energy_share"] for d in allo)
        fmax = max(d["force_energy_share"] for d in allo)
        rmax = max(d["unscaled_relative_difference"] for d in allo)
        remax = max(z.real for z in zs)
        txt = (f"Besides the phugoid, the linear model has weakly unstable eigenvalues at {min(abs(z) for z in zs):.0f}.."
               f"{max(abs(z) for z in zs):.0f} rad/s from W = {w_first:g} lb (grid points) on, with Re λ up to "
               f"{remax:.3f} 1/s (amplitude doubling in {math.log(2) / remax:.0f} s). {100 * fmin:.0f}..{100 * fmax:.0f} % of "
               "their strain energy is in extension and shear (the internal forces F) rather than bending and torsion: "
               "they involve the extensional/shear dynamics of the nearly inextensible, shear-rigid beam (EA = GA = "
               f"{ctx.aircraft.structure.section.axial_rigidity_n:.3g} N) and lie far above any frequency the "
               "aerodynamics or the flight dynamics reach; `modal_analysis` names them after the largest "
               "bending/torsion share, which is why they carry 'flatwise bending' labels. Shift-invert Arnoldi on the "
               f"unequilibrated pencil reproduces them to a relative {rmax:.0e}, so they are a property of the "
               "discretised equations, not round-off of the QZ. They are no physical instability of the aircraft, but "
               "a linear simulation at these weights would carry them (unless such modes are truncated).")
        body.append(txt)
        summary.append(txt.split(" Shift-invert")[0].replace("Besides the phugoid, the linear model",
                                                               "Other unstable modes: the linear model"))
    data = {}
    for v in variants:
        r = res[v]
        data[v] = {
            "center_pod_lb": W, "ph_payload_lb": W - e,
            "phugoid": [r["lambda"][i] for i in range(len(W))],
            "grid": {float(W[i]): {"labelled_phugoid": r["labelled"].get(i), "unstable": r["unstable"].get(i),
                                   "slow_symmetric_flight_modes": r["flight"].get(i)} for i in r["grid"]},
            "other_unstable_full_spectrum": r["other_unstable"], "tracking_lost": r["lost"],
            "trim_failures": r["failures"], "seconds": seconds[v]}
    data["onset"] = onset_data
    data["paper_onset_lb"] = PAPER_PHUGOID_ONSET_LB
    data["figure"] = fig_path
    return Section(key="phugoid", title="Phugoid and stability against centre-pod weight", body="\n\n".join(body),
                   summary=summary, data=data)


# --------------------------------------------------------------------------------------------
# Section c: discretisation and inflow convergence
# --------------------------------------------------------------------------------------------


def section_convergence(ctx: Context) -> Section:
    base = ctx.aircraft.with_center_pod_mass(kg(PAPER_CENTER_POD_LB))
    n_inflow0 = base.aero.n_inflow_states
    n_el0 = base.structure.n_elements
    cases = [("elements", n, base.with_elements(n)) for n in CONVERGENCE_ELEMENTS]
    cases += [("inflow", n, base.with_inflow_states(n)) for n in CONVERGENCE_INFLOW]
    # the labelled phugoid of the baseline seeds a shift-invert search in every other discretisation
    t0 = time.perf_counter()
    seed = modal_analysis(linearize(solve_trim(base))).first("phugoid").eigenvalue
    t_seed = time.perf_counter() - t0
    results = []
    for kind, n, a in cases:
        t0 = time.perf_counter()
        tr = solve_trim(a)
        lin = linearize(tr)
        ph = follow(lin, seed)
        results.append({"kind": kind, "n": n, "n_elements": a.structure.n_elements,
                        "n_inflow_states": a.aero.n_inflow_states, "n_states": tr.model.n_states,
                        "aoa_deg": deg(tr.angle_of_attack_rad), "flap_deg": deg(tr.flap_rad),
                        "thrust_n": tr.thrust_per_motor_n, "tip_deflection_m": tr.tip_deflection_m,
                        "phugoid": ph, "seconds": time.perf_counter() - t0})
    body = [f"Centre pod {PAPER_CENTER_POD_LB:g} lb, flexible wing. Pods, motors and flap ends sit at multiples of 40 ft "
            "along the 240 ft beam, so only element counts that are multiples of 6 keep them on nodes (10, 20 and 40 "
            f"are rejected by the configuration). The baseline is {n_el0} elements and {n_inflow0} inflow states; "
            "differences are against the finest case of each study. The phugoid eigenvalue is the one nearest to the "
            f"labelled phugoid of the baseline ({fmt_complex(seed, 5)} 1/s, full `modal_analysis`, {t_seed:.1f} s), found "
            "by shift-invert Arnoldi in each discretisation."]
    summary = []
    for kind, title, n0 in (("elements", "Number of elements", n_inflow0), ("inflow", "Number of inflow states", n_el0)):
        rs = [r for r in results if r["kind"] == kind]
        fine = rs[-1]
        rows = []
        for r in rs:
            z = r["phugoid"]
            dz = None if (z is None or fine["phugoid"] is None) else z - fine["phugoid"]
            rows.append([r["n"], r["n_states"], fmt(r["aoa_deg"], 4), fmt(r["aoa_deg"] - fine["aoa_deg"], 4, True),
                         fmt(r["flap_deg"], 4), fmt(r["flap_deg"] - fine["flap_deg"], 4, True),
                         fmt(r["tip_deflection_m"], 3), fmt_complex(z, 5),
                         "—" if dz is None else f"{abs(dz):.1e}", f"{r['seconds']:.1f}"])
        other = f"{n0} inflow states" if kind == "elements" else f"{n0} elements"
        body.append(f"### {title} ({other})\n\n" + md_table(
            ["n", "states", "AoA [deg]", "Δ AoA", "flap [deg]", "Δ flap", "tip defl. [m]", "phugoid λ [1/s]",
             "\\|Δλ\\| [1/s]", "trim + phugoid [s]"], rows))
        base_r = next(r for r in rs if (r["n_elements"] == n_el0 and r["n_inflow_states"] == n_inflow0))
        dz = abs(base_r["phugoid"] - fine["phugoid"])
        summary.append(f"{title}: baseline ({n_el0} el., {n_inflow0} inflow) vs finest ({fine['n']}): "
                       f"Δ AoA {base_r['aoa_deg'] - fine['aoa_deg']:+.4f} deg, Δ flap {base_r['flap_deg'] - fine['flap_deg']:+.4f} deg, "
                       f"|Δλ phugoid| {dz:.1e} 1/s.")
    return Section(key="convergence", title="Discretisation and inflow convergence", body="\n\n".join(body),
                   summary=summary, data={"cases": results, "seed_phugoid": seed})


def section_gust(ctx: Context) -> Section:
    """Frequency-domain gust response: Table 2, Figs. 2-5 and the sensitivity study (tools/validation_gust.py)."""
    from validation_gust import gust_section

    lines, data = [], {}
    gust_section(lines, data, FIGURES)
    text = "\n".join(lines)
    if text.startswith("## "):  # the section heading is rendered by the assembler
        text = text.split("\n", 1)[1]
    return Section(key="gust", title="Gust response in the frequency domain (Table 2, Figs. 2-5)",
                   body=text.strip(), summary=data.get("summary", []), data=data)


def section_time(ctx: Context) -> Section:
    """Time-domain simulation against the frequency domain (tools/validation_time.py)."""
    from validation_time import time_section

    lines, data = [], {}
    time_section(lines, data)
    return Section(key="time", title="Time domain against the frequency domain",
                   body="\n".join(lines).strip(), summary=data.get("summary", []), data=data)


def section_nonlinear(ctx: Context) -> Section:
    """The linear plant against the nonlinear one on the same gusts (tools/validation_nonlinear.py)."""
    from validation_nonlinear import nonlinear_section

    lines, data = [], {}
    nonlinear_section(lines, data, FIGURES)
    ctx.figures.append(FIGURES / Path(data["figure"]).name)
    return Section(key="nonlinear", title="Linear against nonlinear", body="\n".join(lines).strip(),
                   summary=data.get("summary", []), data=data)


SECTIONS = [section_trim, section_phugoid, section_convergence, section_gust, section_time, section_nonlinear]


# --------------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------------


def render(ctx, sections, total_s, started, git):
    commit, dirty = git
    rev = "no git commit" if commit is None else f"git commit `{commit}`" + (" with uncommitted changes" if dirty else "")
    a = ctx.aircraft
    lines = [
        "<!-- Generated by tools/make_validation.py; do not edit by hand: run `make validation`. -->",
        "# Validation",
        "",
        f"*Generated by `tools/make_validation.py` (`make validation`) on {started:%Y-%m-%d %H:%M} UTC from {rev}; "
        f"run time {total_s:.0f} s. Every number below is computed by that script from the package's output.*",
        "",
        f"Aircraft: `{a.name}` (config/patil_taylor_2006.yaml), {a.structure.n_elements} elements, "
        f"{a.aero.n_inflow_states} inflow states per element, level flight at "
        f"{a.flight.airspeed_m_per_s / FT_M:g} ft/s at sea level. References: Patil & Taylor, \"Gust Response of Highly "
        "Flexible Aircraft\", AIAA 2006-1638 (the paper; payload = centre-pod weight, case 250 lb); Patil & Hodges, "
        "\"Flight Dynamics of Highly Flexible Flying Wings\", J. Aircraft 43(6), 2006, trim curves digitized by "
        "AeroBeams.jl (docs/reference_data/patil_hodges_2006_trim.csv; payload on top of a "
        f"{ctx.empty_pod_lb:g} lb empty centre pod). Throughout, W is the centre-pod weight and the P&H payload is "
        f"W − {ctx.empty_pod_lb:g} lb.",
        "",
        "## Summary",
        "",
    ]
    for s in sections:
        lines += [f"- {x}" for x in s.summary]
    lines += [""]
    for note in ctx.notes:
        lines += [f"> {note}", ""]
    lines += ["## Contents", ""]
    for k, s in enumerate(sections, 1):
        # GitHub's heading anchor: lower case, punctuation dropped, spaces to hyphens
        anchor = re.sub(r"[^\w\- ]", "", f"{k}. {s.title}".lower()).replace(" ", "-")
        lines.append(f"{k}. [{s.title}](#{anchor})")
    lines.append("")
    for k, s in enumerate(sections, 1):
        lines += [f"## {k}. {s.title}", "", s.body, "", f"*Section run time: {s.seconds:.0f} s.*", ""]
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    lines += ["---", "",
              f"Run on {platform.machine()} with {os.cpu_count()} CPUs, Python {platform.python_version()}, "
              f"numpy {np.__version__}, scipy {scipy.__version__}"
              + (f"; load average at the end {load[0]:.1f}" if load else "") + ". Raw numbers: "
              "[validation_data.json](validation_data.json).", ""]
    return re.sub(r"\n{3,}", "\n\n", "\n".join(lines))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-rigid", action="store_true", help="skip the rigid-wing phugoid sweep")
    parser.add_argument("--full-spectrum", action="store_true",
                        help="search the full spectrum of every phugoid-sweep point for unstable modes, not only every "
                             f"{PHUGOID_GRID_STEP_LB:g} lb (about a minute more)")
    parser.add_argument("--only", nargs="*", metavar="SECTION",
                        help="run only these sections (function names without 'section_'); the document then has only them")
    args = parser.parse_args(argv)
    started = datetime.datetime.now(datetime.timezone.utc)
    # the state of the tree before this run writes its figures and documents (which would make it dirty)
    git = git_info()
    t_start = time.perf_counter()
    ctx = Context(aircraft=load_aircraft(), reference=read_reference_csv(PH_TRIM_CSV), rigid=not args.no_rigid,
                  full_spectrum=args.full_spectrum)
    chosen = [f for f in SECTIONS if not args.only or f.__name__.removeprefix("section_") in args.only]
    sections = []
    for f in chosen:
        t0 = time.perf_counter()
        print(f"[make_validation] {f.__name__} ...", flush=True)
        s = f(ctx)
        s.seconds = time.perf_counter() - t0
        print(f"[make_validation] {f.__name__} done in {s.seconds:.1f} s", flush=True)
        sections.append(s)
    total = time.perf_counter() - t_start
    DOCS.mkdir(parents=True, exist_ok=True)
    REPORT.write_text(render(ctx, sections, total, started, git))
    commit, dirty = git
    data = {"generated_by": "tools/make_validation.py", "generated_utc": started.isoformat(timespec="seconds"),
            "git_commit": commit, "git_dirty": dirty, "run_seconds": total,
            "units": "weights in lb (centre-pod weight W; P&H payload = W - empty pod), angles in deg, thrust in N, "
                     "tip deflection in m, eigenvalues [re, im] in 1/s",
            "empty_center_pod_lb": ctx.empty_pod_lb,
            "sections": {s.key: {"title": s.title, "seconds": s.seconds, **s.data} for s in sections}}
    DATA_FILE.write_text(json.dumps(jsonable(data), indent=1) + "\n")
    print(f"[make_validation] wrote {REPORT.relative_to(ROOT)}, {DATA_FILE.relative_to(ROOT)} and "
          f"{len(ctx.figures)} figure(s) in {total:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
