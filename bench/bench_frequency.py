"""Benchmark of the frequency-domain gust response on the paper's aircraft.

Times, in one process, after trim and linearization of the base case (centre pod 250 lb):

(a) the whole of Table 2 (non-uniform, uniform and discrete gusts at L = 2500 and 500 ft, plus the
    gust on strip 25) together with the spanwise RMS of M2, F3, M1, v_z and V3 (Fig. 4) for both
    length scales: ``modal_analysis`` + ``modal_response`` + ``response_statistics_many``
    (``check_grid=False``), against one dense eigendecomposition with left and right vectors of
    the equilibrated pencil, ``scipy.linalg.eig(-B, A)`` — both of the full 831-state pencil and of
    the pencil deflated of its algebraic rows as ``modes.modal_analysis`` now runs it.
    Target: ratio <= 3.
(b) the modal frequency sweep against dense complex solves per frequency (``direct_transfer``),
    on the same grid, for the midspan bending moment and all 30 strip inputs.  The direct solves
    are timed on an evenly spread subset of the grid and scaled linearly to the whole grid (said in
    the output); the same subset gives the largest relative difference.  Target: speed-up >= 20.

Every timing is the best of a few repeats, interleaved so that a varying machine load affects
both sides of each ratio alike; (a) also reports process CPU time (all threads), which other
processes on a shared machine disturb much less than wall time.  Writes ``bench/results_frequency.json``.

Run: ``.venv/bin/python bench/bench_frequency.py`` (about a minute).  Not a test.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import scipy
import scipy.linalg

from flexgust_ros.analysis.frequency import (
    direct_transfer, modal_response, response_statistics_many)
from flexgust_ros.analysis.gust_tables import FIG4_QUANTITIES, paper_cases
from flexgust_ros.analysis.linearize import linearize
from flexgust_ros.analysis.modes import algebraic_deflation, equilibrated_pencil, modal_analysis
from flexgust_ros.analysis.outputs import midspan_name, spanwise_names
from flexgust_ros.analysis.trim import solve_trim
from flexgust_ros.config import load_aircraft

RESULTS = Path(__file__).resolve().parent / "results_frequency.json"
REPEATS = 3                  # best of, for (a) and the eigendecompositions
SWEEP_REPEATS = 5            # best of, for the modal sweep
DIRECT_SUBSET = 48           # frequencies of the grid solved directly
TARGET_RATIO = 3.0
TARGET_SPEEDUP = 20.0
PAPER_BAND_RADPS = 10.0


def best(fn, repeats):
    """(best wall seconds, all wall seconds, result of the last call)."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), times, out


def cpu(fn):
    """(wall seconds, process CPU seconds over all threads) of one call: the CPU time is much less
    sensitive than the wall time to other processes on a shared machine."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def main():
    t_all = time.perf_counter()
    tr = solve_trim(load_aircraft())
    lin = linearize(tr)
    n_strips = lin.model.geometry.n_elements
    names = [midspan_name(lin)]
    for q in FIG4_QUANTITIES:
        names += [n for n in spanwise_names(q, lin)[0] if n not in names]
    cases = paper_cases(n_strips)
    A, B = equilibrated_pencil(lin)
    alg, N, _, _ = algebraic_deflation(A, B)
    Ad, Bd = A[~alg] @ N, B[~alg] @ N

    def pipeline():
        ma = modal_analysis(lin)
        resp = modal_response(lin, names, ma)
        stats = response_statistics_many(resp, lin, cases, check_grid=False)
        return ma, resp, stats

    def eig_full():
        return scipy.linalg.eig(-B, A, left=True, right=True, homogeneous_eigvals=True)

    def eig_deflated():
        return scipy.linalg.eig(-Bd, Ad, left=True, right=True, homogeneous_eigvals=True)

    # --- (a) interleaved repeats -------------------------------------------------------------
    t_pipe, t_full, t_defl = [], [], []
    for _ in range(REPEATS):
        t_pipe.append(cpu(pipeline))
        t_full.append(cpu(eig_full))
        t_defl.append(cpu(eig_deflated))
    (t_pipe, c_pipe), (t_full, c_full), (t_defl, c_defl) = ([list(x) for x in zip(*t)] for t in (t_pipe, t_full, t_defl))
    ma, resp, stats = pipeline()
    # split of the pipeline (one more run, for the report only)
    t0 = time.perf_counter()
    ma2 = modal_analysis(lin)
    t1 = time.perf_counter()
    resp2 = modal_response(lin, names, ma2)
    t2 = time.perf_counter()
    response_statistics_many(resp2, lin, cases, check_grid=False)
    t3 = time.perf_counter()
    a = {
        "n_states": int(lin.n_states), "n_states_deflated": int(Ad.shape[0]), "n_outputs": len(names),
        "n_cases": len(cases), "n_frequencies": int(stats[0].omega_radps.size),
        "n_modes_kept": int(resp.eigenvalues.size), "n_finite_modes": int(ma.eigenvalues.size),
        "pipeline_s": min(t_pipe), "pipeline_runs_s": t_pipe,
        "split_s": {"modal_analysis": t1 - t0, "modal_response": t2 - t1, "response_statistics_many": t3 - t2},
        "eig_full_pencil_s": min(t_full), "eig_full_runs_s": t_full,
        "eig_deflated_pencil_s": min(t_defl), "eig_deflated_runs_s": t_defl,
    }
    a["pipeline_cpu_s"], a["eig_full_pencil_cpu_s"], a["eig_deflated_pencil_cpu_s"] = min(c_pipe), min(c_full), min(c_defl)
    a["ratio_vs_full_eig"] = a["pipeline_s"] / a["eig_full_pencil_s"]
    a["ratio_vs_deflated_eig"] = a["pipeline_s"] / a["eig_deflated_pencil_s"]
    a["cpu_ratio_vs_full_eig"] = a["pipeline_cpu_s"] / a["eig_full_pencil_cpu_s"]
    a["cpu_ratio_vs_deflated_eig"] = a["pipeline_cpu_s"] / a["eig_deflated_pencil_cpu_s"]
    a["target_ratio"] = TARGET_RATIO
    a["meets_target_vs_full_eig"] = a["ratio_vs_full_eig"] <= TARGET_RATIO
    a["meets_target_vs_deflated_eig"] = a["ratio_vs_deflated_eig"] <= TARGET_RATIO

    # --- (b) modal sweep vs direct solves on the same grid -----------------------------------
    omega = stats[0].omega_radps
    out = [midspan_name(lin)]
    r_def = modal_response(lin, out, ma)
    r_all = modal_response(lin, out, ma, cutoff_radps=None)
    t_sweep, _, H = best(lambda: r_def.transfer(omega), SWEEP_REPEATS)
    t_sweep_all, _, _ = best(lambda: r_all.transfer(omega), SWEEP_REPEATS)
    t_build, _, _ = best(lambda: modal_response(lin, out, ma), SWEEP_REPEATS)
    idx = np.unique(np.linspace(0, omega.size - 1, DIRECT_SUBSET).round().astype(int))
    w_sub = omega[idx]
    t_dir, _, D = best(lambda: direct_transfer(lin, out, w_sub), 1)
    per_freq = t_dir / w_sub.size
    direct_total = per_freq * omega.size

    def rel(Hm):
        e = np.abs(Hm - D).max(axis=2) / np.abs(D).max(axis=2)
        return float(e.max()), float(e[w_sub <= PAPER_BAND_RADPS].max())

    e_def, e_def_band = rel(H[idx])
    e_all, e_all_band = rel(r_all.transfer(w_sub))
    b = {
        "n_frequencies": int(omega.size), "n_direct_frequencies": int(w_sub.size), "n_strip_inputs": n_strips,
        "output": out[0],
        "modal_sweep_s": t_sweep, "modal_sweep_all_modes_s": t_sweep_all, "modal_response_build_s": t_build,
        "direct_per_frequency_s": per_freq, "direct_subset_s": t_dir,
        "direct_whole_grid_s_scaled": direct_total, "direct_scaled_note":
            f"direct solves timed on {w_sub.size} of {omega.size} grid frequencies and scaled linearly",
        "speedup_sweep": direct_total / t_sweep,
        "speedup_sweep_all_modes": direct_total / t_sweep_all,
        "speedup_including_modal_analysis": direct_total / (a["split_s"]["modal_analysis"] + t_build + t_sweep),
        "max_rel_difference_default_cutoff": e_def, "max_rel_difference_default_cutoff_below_10_radps": e_def_band,
        "max_rel_difference_all_modes": e_all, "max_rel_difference_all_modes_below_10_radps": e_all_band,
        "relative_difference_definition": "max over strips |H_modal - H_direct| / max over strips |H_direct|, "
                                          "worst frequency of the subset",
        "target_speedup": TARGET_SPEEDUP,
    }
    b["meets_target"] = b["speedup_sweep"] >= TARGET_SPEEDUP

    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    res = {"benchmark": "bench/bench_frequency.py", "machine": platform.machine(), "cpus": os.cpu_count(),
           "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
           "load_average_1min_end": None if load is None else load[0],
           "table2_spanwise_vs_eig": a, "modal_sweep_vs_direct": b, "total_s": time.perf_counter() - t_all}
    RESULTS.write_text(json.dumps(res, indent=1) + "\n")

    print(f"(a) Table 2 ({a['n_cases']} cases) + spanwise RMS of {', '.join(FIG4_QUANTITIES)} "
          f"({a['n_outputs']} outputs, {a['n_frequencies']} frequencies, {a['n_modes_kept']} of "
          f"{a['n_finite_modes']} modes kept), after linearization:")
    print(f"    modal_analysis + modal_response + response_statistics_many: {a['pipeline_s']:.2f} s "
          f"(split {a['split_s']['modal_analysis']:.2f} + {a['split_s']['modal_response']:.2f} + "
          f"{a['split_s']['response_statistics_many']:.2f} s)")
    print(f"    one dense eig with vectors, full {a['n_states']}-state pencil: {a['eig_full_pencil_s']:.2f} s -> "
          f"ratio {a['ratio_vs_full_eig']:.2f} (CPU time {a['cpu_ratio_vs_full_eig']:.2f}; target <= {TARGET_RATIO:g}: "
          f"{'met' if a['meets_target_vs_full_eig'] else 'NOT met'})")
    print(f"    one dense eig with vectors, deflated {a['n_states_deflated']}-state pencil (as modal_analysis): "
          f"{a['eig_deflated_pencil_s']:.2f} s -> ratio {a['ratio_vs_deflated_eig']:.2f} "
          f"(CPU time {a['cpu_ratio_vs_deflated_eig']:.2f}; {'met' if a['meets_target_vs_deflated_eig'] else 'NOT met'})")
    print(f"(b) modal sweep vs direct complex solves, {b['output']} x {n_strips} strip inputs on {b['n_frequencies']} "
          "frequencies:")
    print(f"    modal sweep {b['modal_sweep_s'] * 1e3:.1f} ms (all modes {b['modal_sweep_all_modes_s'] * 1e3:.1f} ms; "
          f"building the modal response {b['modal_response_build_s'] * 1e3:.1f} ms)")
    print(f"    direct {b['direct_per_frequency_s'] * 1e3:.1f} ms per frequency -> {b['direct_whole_grid_s_scaled']:.1f} s "
          f"for the grid ({b['direct_scaled_note']})")
    print(f"    speed-up {b['speedup_sweep']:.0f}x (all modes {b['speedup_sweep_all_modes']:.0f}x; including "
          f"modal_analysis {b['speedup_including_modal_analysis']:.1f}x); target >= {TARGET_SPEEDUP:g}x: "
          f"{'met' if b['meets_target'] else 'NOT met'}")
    print(f"    max relative difference: default cutoff {b['max_rel_difference_default_cutoff']:.1e} "
          f"({b['max_rel_difference_default_cutoff_below_10_radps']:.1e} below 10 rad/s), all modes "
          f"{b['max_rel_difference_all_modes']:.1e}")
    print(f"load average at the end {res['load_average_1min_end']}; wrote {RESULTS.relative_to(Path.cwd()) if RESULTS.is_relative_to(Path.cwd()) else RESULTS}")


if __name__ == "__main__":
    main()
