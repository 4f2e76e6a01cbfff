"""Time-domain section of the validation report: long simulations against the frequency domain.

Called by ``tools/make_validation.py``::

    from validation_time import time_section
    lines, data = [], {}
    time_section(lines, data)      # appends Markdown lines, fills JSON-able numbers

The paper's case (250 lb centre pod, sigma = 1 ft/s, non-uniform Houbolt-Sen turbulence) at both
length scales: a 24 h batch record at dt = 0.05 s (the same records as the slow test
tests/test_simulation_statistics.py), the RMS of the midspan bending moment, the midspan shear and
the tip vertical velocity against :func:`flexgust_ros.simulation.frequency_domain_statistics`, with
the standard error of the time-domain RMS for that record length (from the output PSD) and, as a
check of it, batch means over 10-minute batches.  Also one hour at the node's dt = 0.01 s.
Nothing here is tuned; the seeds are the test's.  About a minute on a 2-CPU machine.
"""

from __future__ import annotations

import time

from flexgust_ros.analysis.linearize import linearize
from flexgust_ros.analysis.modes import modal_analysis
from flexgust_ros.analysis.trim import solve_trim
from flexgust_ros.blas import blas_threads
from flexgust_ros.config import load_aircraft
from flexgust_ros.simulation import (LinearPlant, OperatingPoint, TurbulenceSettings, rms_comparison,
                                     transient_s)
from flexgust_ros.units import FT_M, UNIT_KEYS

#: ``w``: the reference node's body-frame vertical velocity (its V3, the candidate of Fig. 4(d))
NAMES = ("M2@16r", "F3@16r", "vz@31", "w")
LABELS = ("midspan bending moment", "midspan shear", "tip vertical velocity", "midspan body-frame vertical velocity")
#: (length scale [ft], seed, dt [s], record [h]): the slow test's two records and one at the node's dt
CASES = ((2500.0, 20060638, 0.05, 24.0), (500.0, 1638, 0.05, 24.0), (2500.0, 7, 0.01, 1.0))
#: the acceptance of the time-domain check: within this many standard errors (their meaning:
#: docs/physics.md#rms-sampling-error) and this relative deviation
MAX_STANDARD_ERRORS, MAX_RELATIVE_DEVIATION = 3.0, 0.05


def time_section(lines, data):
    aircraft = load_aircraft()
    trim = solve_trim(aircraft)
    lin = linearize(trim)
    modes = modal_analysis(lin)
    sims = {}
    rows, cases, all_ok, unresolved = [], [], True, 0
    for length_ft, seed, dt, hours in CASES:
        if dt not in sims:
            sims[dt] = LinearPlant(OperatingPoint.solve(aircraft, trim=trim, lin=lin, modes=modes), dt_s=dt)
        sim = sims[dt]
        sim.set_turbulence(TurbulenceSettings(sigma_mps=FT_M, length_scale_m=length_ft * FT_M, seed=seed))
        skip = transient_s(sim)
        n = int(round((hours * 3600.0 + skip) / dt))
        t0 = time.perf_counter()
        with blas_threads(1):
            _, y = sim.run_outputs(n, NAMES)
        wall = time.perf_counter() - t0
        res = rms_comparison(sim, y, NAMES, labels=LABELS, skip_s=skip, batch_s=600.0)
        rec = res["record"]
        case = {"length_scale_ft": length_ft, "seed": seed, "dt_s": dt, "record": rec, "batch_wall_s": wall,
                "outputs": {}}
        for label in LABELS:
            e = res[label]
            key = UNIT_KEYS[e["unit"]][2]  # the paper's US unit, as in the keys
            td, fd = e[f"time_domain_rms_{key}"], e[f"frequency_domain_rms_{key}"]
            # the 5 % test needs a record that resolves 5 % (3 standard errors below it): the 1 h record of
            # the body-frame w, with most of its variance below 0.1 rad/s, has a standard error near 6 %
            resolves = MAX_STANDARD_ERRORS * e["ratio_standard_error"] < MAX_RELATIVE_DEVIATION
            within_se = abs(e["deviation_in_standard_errors"]) < MAX_STANDARD_ERRORS
            ok = within_se and (abs(e["ratio"] - 1.0) < MAX_RELATIVE_DEVIATION or not resolves)
            all_ok &= ok
            unresolved += within_se and not resolves
            case["outputs"][label] = e
            bm = e["batch_means_relative_standard_error"]
            rows.append(f"| {length_ft:g} | {dt:g} | {rec['statistics_duration_s'] / 3600:.1f} | {label} ({e['output']}) "
                        f"| {fd:.4g} {e['unit_us']} | {td:.4g} {e['unit_us']} | {100 * (e['ratio'] - 1):+.2f} % "
                        f"| {100 * e['ratio_standard_error']:.2f} % | "
                        f"{'—' if bm is None else f'{100 * bm:.2f} %'} | {e['deviation_in_standard_errors']:+.2f} "
                        f"| {e['sampled_to_frequency_domain_ratio']:.4f} "
                        f"| {('yes' if resolves else 'yes (3 s.e. only: 3 s.e. > 5 %)') if ok else 'NO'} |")
        cases.append(case)
    data["cases"] = cases
    worst = max(abs(c["outputs"][lb]["deviation_in_standard_errors"]) for c in cases for lb in LABELS)
    worst_rel = max(abs(c["outputs"][lb]["ratio"] - 1.0) for c in cases for lb in LABELS)
    data["summary"] = [
        f"Time domain against frequency domain (non-uniform turbulence, 250 lb, 1 ft/s; 24 h at dt 0.05 s for "
        f"L = 2500 and 500 ft, 1 h at dt 0.01 s): largest deviation {worst:.2f} standard errors and "
        f"{100 * worst_rel:.2f} %; {'all within' if all_ok else 'NOT all within'} 3 standard errors and 5 %"
        + (f" ({unresolved} row(s) whose record is too short to resolve 5 %: within 3 standard errors)" if unresolved
           else "") + "."]
    lines += [
        "The paper's case, non-uniform (Houbolt–Sen) turbulence of σ = 1 ft/s synthesised by the streaming "
        "generator, Berci–Righi Sears filters, modal zero-order hold (`flexgust_ros.simulation`), against the "
        "frequency-domain RMS of the same linear model with the exact Sears function (eqs. 45–49). The first "
        "10 slowest time constants "
        f"({transient_s(sims[0.05]):.0f} s) are left out. Standard error: of the time-domain RMS for that record "
        "length, from the output PSD (Var σ̂²/σ⁴ = (2/T)∫ρ²dτ); batch means over 10-min batches beside it as a check. "
        "'sampled/freq' is the exact RMS of the simulated discrete system (ZOH of the gust at dt, the Sears fit, "
        "band limit π/dt) over the frequency-domain value: the part of a difference that is not sampling error. "
        "The 5 % test applies where the record resolves it (3 standard errors below 5 %).",
        "",
        "| L [ft] | dt [s] | record [h] | output | frequency domain | time domain | difference | s.e. (PSD) "
        "| s.e. (batch means) | deviation [s.e.] | sampled/freq | within 3 s.e. and 5 % |",
        "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---|",
        *rows,
        "",
    ]
