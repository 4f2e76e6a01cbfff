"""Linear-against-nonlinear section of the validation report: the two plants on the same gusts.

Called by ``tools/make_validation.py``::

    from validation_nonlinear import nonlinear_section
    lines, data = [], {}
    nonlinear_section(lines, data, FIGURES)    # appends Markdown lines, fills JSON-able numbers

Both plants of :mod:`flexgust_ros.simulation` are built from one
:class:`~flexgust_ros.analysis.operating_point.OperatingPoint` (the paper's aircraft, centre pod
250 lb) with the library's default gust projection (``vertical``, the only one the nonlinear plant
has) and fed the same gust streams through the same interface; every number below is a ratio or a
difference of what they return.  Nothing is tuned: the seeds, amplitudes and record lengths are
the constants below, chosen before the runs.

* 1-cos gusts, spanwise uniform, H = 30 and 150 ft, amplitudes 0.01 (the small-amplitude limit)
  to 10 ft/s: peak and RMS of the midspan bending moment, peak tip deflection, reference-node angle
  of attack and altitude change, nonlinear over linear;
* non-uniform turbulence, sigma = 1, 3 and 5 ft/s, L = 2500 ft, one seed for both plants and all
  three sigmas (so the gust histories are the same up to the factor sigma), 10 minutes or until
  the nonlinear plant leaves the range of its airloads; a survey of more seeds at 5 ft/s;
* temporal convergence of the nonlinear plant (dt = 0.02 ... 0.0025 s) with the gust held from the
  start of each step (the plants' convention) and from its middle;
* the phugoid at a 350 lb centre pod (unstable): growth of a small eigenvector disturbance in both
  plants against the eigenvalue.

The linear plant's interface starts from trim only (it takes no initial state), so the 350 lb
linear response is stepped here from the linear plant's own modal system
(:func:`linear_free_response`: the same
:func:`~flexgust_ros.simulation.gust_system.build_gust_system` and exact discretisation, started
from the disturbance).  Run time: a few minutes on a loaded 2-CPU machine (the nonlinear plant runs about
0.4-1 ms a step); the section reports its own.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

# one BLAS thread, as tools/make_validation.py (when run alone; must precede numpy's import)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402

import matplotlib  # noqa: E402
import matplotlib.ticker  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from flexgust_ros.analysis import propagation  # noqa: E402
from flexgust_ros.analysis.marching import GustAeroelasticSystem  # noqa: E402
from flexgust_ros.analysis.trim import MAX_ANGLE_OF_ATTACK_RAD  # noqa: E402
from flexgust_ros.config import load_aircraft  # noqa: E402
from flexgust_ros.errors import NewtonConvergenceError, OutOfRangeError  # noqa: E402
from flexgust_ros.simulation import (  # noqa: E402
    LinearPlant, NonlinearPlant, OperatingPoint, TurbulenceModel, TurbulenceSettings)
from flexgust_ros.simulation.gust_system import SIMULATION_CUTOFF_RADPS, build_gust_system  # noqa: E402
from flexgust_ros.units import FT_M, LBM_KG  # noqa: E402

#: [s] step of both plants (the node's)
DT_S = 0.01
#: the compared outputs: (key, output name or "z" for the altitude, label, unit, factor to the shown unit, shown unit)
OUTPUTS = (("M2", "M2@16r", "midspan bending moment", "N m", 1.0, "N m"),
           ("dz", "dz@31", "tip deflection", "m", 1.0, "m"),
           ("alpha", "alpha", "angle of attack at the reference node", "rad", 180.0 / math.pi, "deg"),
           ("z", "z", "altitude change", "m", 1.0, "m"))
#: shown beside them as context: the forward speed at the reference node (the phugoid's variable)
CONTEXT_OUTPUT = "u"
#: a ratio that departs from 1 by more than this is named in the text
DEPARTURE = 0.05

#: 1-cos gusts: gradients H [ft], amplitudes [ft/s] (0.01: the small-amplitude limit), start, record
ONE_COS_GRADIENTS_FT = (30.0, 150.0)
ONE_COS_AMPLITUDES_FT = (0.01, 0.1, 1.0, 2.0, 5.0, 10.0)
ONE_COS_START_S = 1.0
ONE_COS_RECORD_S = 90.0
#: [s] the settling check: the last part of the record against the peak
SETTLE_WINDOW_S = 10.0
#: [-] the small-amplitude limit: the largest difference of the two plants within this fraction of the peak
SMALL_AMPLITUDE_TOL = 0.01

#: turbulence: sigmas [ft/s], L [ft], seed (the settings' default), record [s]
TURBULENCE_SIGMAS_FT = (1.0, 3.0, 5.0)
TURBULENCE_LENGTH_FT = 2500.0
TURBULENCE_SEED = 1
TURBULENCE_RECORD_S = 600.0
#: where sigma = 5 ft/s leaves the airloads' range, over more seeds (each capped at the record)
RANGE_SURVEY_SIGMA_FT = 5.0
RANGE_SURVEY_SEEDS = (1, 2, 3, 4, 5, 6)

#: temporal convergence: steps [s], the gust, the record and the sampling of the histories
CONVERGENCE_DTS_S = (0.02, 0.01, 0.005, 0.0025)
CONVERGENCE_AMPLITUDE_FT = 1.0
CONVERGENCE_GRADIENT_FT = 30.0
CONVERGENCE_RECORD_S = 6.0
CONVERGENCE_EVERY_S = 0.04
CONVERGENCE_OUTPUTS = (("M2@16r", "midspan M2", "N m"), ("F3@16r", "midspan F3", "N"), ("dz@31", "tip deflection", "m"),
                       ("alpha", "angle of attack", "rad"))

#: the phugoid: centre pod [lb], disturbance (airspeed amplitude of the eigenvector [m/s]), record, fit window
PHUGOID_CENTER_POD_LB = 350.0
PHUGOID_DISTURBANCE_MPS = 1e-3
PHUGOID_RECORD_S = 200.0
PHUGOID_FIT_FROM_S = 40.0
#: [-] the growth rate must match the eigenvalue's real part within this
PHUGOID_TOL = 0.05


# ---------------------------------------------------------------------------------------------
# Running the plants
# ---------------------------------------------------------------------------------------------


class ProbedNonlinearPlant(NonlinearPlant):
    """The nonlinear plant, also keeping after every step the largest effective angle of attack over
    the strips (the quantity its range check limits,
    :meth:`~flexgust_ros.analysis.marching.GustAeroelasticSystem.strip_angle_of_attack`)."""

    def clear_probe(self):
        self.probe_t, self.probe_alpha, self.probe_strip = [], [], []

    def step(self):
        snap = super().step()
        a = self.engine.system.strip_angle_of_attack(self.engine.y)
        i = int(np.argmax(np.abs(a)))
        self.probe_t.append(self.engine.t_s)
        self.probe_alpha.append(float(a[i]))
        self.probe_strip.append(i + 1)
        return snap


class _Collector:
    """``on_chunk`` of :meth:`~flexgust_ros.simulation.Simulator.run`: keeps the perturbations of
    :data:`OUTPUTS` (and of ``extra`` names) chunk by chunk."""

    def __init__(self, names):
        self.names = tuple(names)
        self.parts = {k: [] for k in ("t", *self.names)}

    def __call__(self, rec):
        self.parts["t"].append(rec.t_s)
        for n in self.names:
            # the altitude change: the flight path starts at the origin at every reset
            self.parts[n].append(rec.position_m[:, 2] if n == "z" else rec.perturbation(n))

    def arrays(self):
        return {k: np.concatenate(v) if v else np.zeros(0) for k, v in self.parts.items()}


def run_plant(sim, n_steps, names):
    """Run ``sim`` open loop for ``n_steps`` from its current state; (histories, stop) with
    ``stop`` None, or the named error that ended the run early (the histories then end at the last
    good step)."""
    col = _Collector(names)
    if isinstance(sim, ProbedNonlinearPlant):
        sim.clear_probe()
    stop = None
    t0 = time.perf_counter()
    try:
        sim.run(n_steps, keep=False, on_chunk=col)
    except OutOfRangeError as exc:
        stop = {"error": type(exc).__name__, "time_s": exc.time_s, "location": exc.location,
                "value_deg": math.degrees(exc.value), "limit_deg": math.degrees(exc.limit), "message": str(exc)}
    except NewtonConvergenceError as exc:  # reported, not hidden (none is expected in range)
        stop = {"error": type(exc).__name__, "time_s": exc.time_s, "location": "", "value_deg": None,
                "limit_deg": None, "message": str(exc)}
    h = col.arrays()
    h["wall_s"] = time.perf_counter() - t0
    return h, stop


def _probe_summary(sim, t_from=0.0):
    """Largest |effective strip angle of attack| after ``t_from``: value [deg], strip, time."""
    t = np.asarray(sim.probe_t)
    a = np.asarray(sim.probe_alpha)
    if t.size == 0:
        return None
    sel = t >= t_from - 1e-9
    i = int(np.argmax(np.where(sel, np.abs(a), -1.0)))
    return {"max_abs_deg": math.degrees(abs(a[i])), "value_deg": math.degrees(a[i]), "strip": int(sim.probe_strip[i]),
            "time_s": float(t[i])}


def measures(h, n, *, rms_from_s=0.0):
    """{key: (peak, rms)} of :data:`OUTPUTS` in the histories ``h`` of :func:`run_plant` over their first
    ``n`` rows: the largest |perturbation| and the RMS from ``rms_from_s`` on (the encounter of a 1-cos
    gust; the whole record of turbulence)."""
    sel = h["t"][:n] >= rms_from_s - 1e-9
    out = {}
    for key, name, *_ in OUTPUTS:
        y = h[name][:n]
        out[key] = (float(np.abs(y).max()), float(np.sqrt(np.mean(y[sel] ** 2))))
    return out


def _compare(lin, nl, *, rms_from_s=0.0):
    """Per output: peak |perturbation| and RMS (from ``rms_from_s``) of both plants over their common
    rows, the ratios nonlinear / linear, and the largest difference over the linear peak."""
    n = min(lin["t"].size, nl["t"].size)
    t = lin["t"][:n]
    out = {}
    if CONTEXT_OUTPUT in lin and CONTEXT_OUTPUT in nl:
        out["context"] = {"output": CONTEXT_OUTPUT, "peak_linear": float(np.abs(lin[CONTEXT_OUTPUT][:n]).max()),
                          "peak_nonlinear": float(np.abs(nl[CONTEXT_OUTPUT][:n]).max())}
    ml, mn = measures(lin, n, rms_from_s=rms_from_s), measures(nl, n, rms_from_s=rms_from_s)
    for key, name, label, unit, _, _ in OUTPUTS:
        a, b = lin[name][:n], nl[name][:n]
        (pl, rl), (pn, rn) = ml[key], mn[key]
        out[key] = {"output": name, "label": label, "unit": unit, "peak_linear": pl, "peak_nonlinear": pn,
                    "peak_ratio": pn / pl, "rms_linear": rl, "rms_nonlinear": rn, "rms_ratio": rn / rl,
                    "max_difference_over_peak": float(np.abs(b - a).max()) / pl}
    context = out.pop("context", None)
    return out, float(t[-1]) if n else 0.0, context


def _settled(h, t_end_s):
    """Largest change over the last SETTLE_WINDOW_S of each output, over its peak (a response that has
    settled changes little there; the altitude settles to a new constant)."""
    t = h["t"]
    sel = t >= t_end_s - SETTLE_WINDOW_S
    return {key: float(np.ptp(h[name][sel]) / np.abs(h[name]).max()) for key, name, *_ in OUTPUTS}


def one_cos_settings(gradient_ft, amplitude_ft, start_s=ONE_COS_START_S):
    """The spanwise-uniform 1-cos gust of the study."""
    return TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=amplitude_ft * FT_M,
                              gradient_m=gradient_ft * FT_M, start_s=start_s)


def turbulence_settings(sigma_ft, seed=TURBULENCE_SEED):
    """The non-uniform turbulence of the study."""
    return TurbulenceSettings(sigma_mps=sigma_ft * FT_M, length_scale_m=TURBULENCE_LENGTH_FT * FT_M, seed=seed)


def one_minus_cosine_study(op, lin_sim, nl_sim, log):
    n = int(round(ONE_COS_RECORD_S / DT_S))
    names = [o[1] for o in OUTPUTS] + [CONTEXT_OUTPUT]
    cases = []
    for H in ONE_COS_GRADIENTS_FT:
        for A in ONE_COS_AMPLITUDES_FT:
            ts = one_cos_settings(H, A)
            lin_sim.set_turbulence(ts)
            nl_sim.set_turbulence(ts)
            hl, _ = run_plant(lin_sim, n, names)
            hn, stop = run_plant(nl_sim, n, names)
            cmp, t_common, ctx = _compare(hl, hn, rms_from_s=ONE_COS_START_S)
            stats = nl_sim.engine.stats().per_step()
            case = {"gradient_ft": H, "amplitude_ft_per_s": A, "start_s": ONE_COS_START_S, "gust_duration_s": 2 * H * FT_M / op.aircraft.flight.airspeed_m_per_s,
                    "record_s": ONE_COS_RECORD_S, "compared_until_s": t_common, "stopped": stop, "outputs": cmp,
                    "forward_speed_peak_mps": ctx,
                    "strip_angle_of_attack": _probe_summary(nl_sim),
                    "settled_linear": _settled(hl, ONE_COS_RECORD_S) if stop is None else None,
                    "settled_nonlinear": _settled(hn, ONE_COS_RECORD_S) if stop is None else None,
                    "newton_iterations_per_step": stats["newton_iterations"],
                    "jacobian_evaluations": nl_sim.engine.stats().jacobian_evaluations,
                    "wall_s_nonlinear": hn["wall_s"], "wall_s_linear": hl["wall_s"], "steps_nonlinear": int(hn["t"].size)}
            cases.append(case)
            log(f"[validation_nonlinear] 1-cos H = {H:g} ft, {A:g} ft/s: {hn['wall_s']:.1f} s"
                + (f", stopped at {stop['time_s']:.2f} s ({stop['location']})" if stop else "")
                + "; ratios " + ", ".join(f"{k} {v['peak_ratio']:.4f}" for k, v in cmp.items()))
    return cases


def turbulence_study(op, lin_sim, nl_sim, log):
    n = int(round(TURBULENCE_RECORD_S / DT_S))
    names = [o[1] for o in OUTPUTS] + [CONTEXT_OUTPUT]
    cases = []
    for s in TURBULENCE_SIGMAS_FT:
        ts = turbulence_settings(s)
        lin_sim.set_turbulence(ts)
        nl_sim.set_turbulence(ts)
        hl, _ = run_plant(lin_sim, n, names)
        hn, stop = run_plant(nl_sim, n, names)
        cmp, t_common, ctx = _compare(hl, hn)
        stats = nl_sim.engine.stats().per_step()
        cases.append({"sigma_ft_per_s": s, "length_scale_ft": TURBULENCE_LENGTH_FT, "seed": TURBULENCE_SEED,
                      "record_s": TURBULENCE_RECORD_S, "compared_until_s": t_common, "stopped": stop, "outputs": cmp,
                      "forward_speed_peak_mps": ctx,
                      "strip_angle_of_attack": _probe_summary(nl_sim),
                      "newton_iterations_per_step": stats["newton_iterations"],
                      "jacobian_evaluations": nl_sim.engine.stats().jacobian_evaluations,
                      "wall_s_nonlinear": hn["wall_s"], "wall_s_linear": hl["wall_s"],
                      "steps_nonlinear": int(hn["t"].size)})
        log(f"[validation_nonlinear] turbulence sigma = {s:g} ft/s: {hn['wall_s']:.1f} s"
            + (f", stopped at {stop['time_s']:.2f} s ({stop['location']})" if stop else "")
            + "; RMS ratios " + ", ".join(f"{k} {v['rms_ratio']:.4f}" for k, v in cmp.items()))
    return cases


def range_survey(nl_sim, first, log):
    """Where sigma = RANGE_SURVEY_SIGMA_FT turbulence leaves the airloads' range, seed by seed (the
    main run's seed taken from ``first``)."""
    n = int(round(TURBULENCE_RECORD_S / DT_S))
    rows = []
    for seed in RANGE_SURVEY_SEEDS:
        if seed == TURBULENCE_SEED and first is not None:
            stop, probe, wall = first["stopped"], first["strip_angle_of_attack"], 0.0
        else:
            nl_sim.set_turbulence(turbulence_settings(RANGE_SURVEY_SIGMA_FT, seed))
            h, stop = run_plant(nl_sim, n, ())
            probe, wall = _probe_summary(nl_sim), h["wall_s"]
        rows.append({"seed": seed, "stopped": stop, "strip_angle_of_attack": probe, "wall_s": wall})
        log(f"[validation_nonlinear] range survey seed {seed}: "
            + (f"stops at {stop['time_s']:.2f} s ({stop['location']})" if stop else "in range throughout"))
    return rows


# ---------------------------------------------------------------------------------------------
# Temporal convergence
# ---------------------------------------------------------------------------------------------


def convergence_study(op, system, log):
    """The 1-cos response of the nonlinear plant (and of the linear one, whose propagation is exact
    for a held input) at each dt, sampled every CONVERGENCE_EVERY_S; the gust held from the start of
    each step (``start``: sampled at t_k, the plants' convention) or from its middle (``mid``: the
    same stream started dt/2 earlier, i.e. sampled at t_k + dt/2)."""
    names = [o[0] for o in CONVERGENCE_OUTPUTS]
    out = {}
    for plant in ("nonlinear", "linear"):
        for hold in ("start", "mid"):
            hist, walls = [], []
            for dt in CONVERGENCE_DTS_S:
                ts = one_cos_settings(CONVERGENCE_GRADIENT_FT, CONVERGENCE_AMPLITUDE_FT,
                                      ONE_COS_START_S - (0.5 * dt if hold == "mid" else 0.0))
                sim = (NonlinearPlant(op, dt_s=dt, turbulence=ts, system=system) if plant == "nonlinear"
                       else LinearPlant(op, dt_s=dt, turbulence=ts))
                n = int(round(CONVERGENCE_RECORD_S / dt)) + 1
                h, stop = run_plant(sim, n, names)
                if stop is not None:
                    raise RuntimeError(f"convergence run stopped: {stop['message']}")
                every = int(round(CONVERGENCE_EVERY_S / dt))
                hist.append(np.column_stack([h[nm][::every] for nm in names]))
                walls.append(h["wall_s"])
            changes = np.array([np.abs(b - a).max(axis=0) for a, b in zip(hist, hist[1:])])
            orders = np.log2(changes[:-1] / changes[1:])
            peaks = np.abs(hist[-1]).max(axis=0)
            out[f"{plant}_{hold}"] = {"changes": changes, "orders": orders, "peaks_finest": peaks, "wall_s": walls}
            log(f"[validation_nonlinear] convergence {plant}, {hold}-of-step hold: orders "
                + "; ".join(", ".join(f"{p:.2f}" for p in row) for row in orders))
    out["dts_s"] = list(CONVERGENCE_DTS_S)
    out["outputs"] = names
    return out


# ---------------------------------------------------------------------------------------------
# The phugoid at 350 lb
# ---------------------------------------------------------------------------------------------


def linear_free_response(op, mode_index, eps, dt_s, n_steps, output):
    """Perturbation of ``output`` (a simulation output name) of the linear plant's modal system
    (:func:`~flexgust_ros.simulation.gust_system.build_gust_system`, exact discretisation) over
    ``n_steps`` without inputs, from the state perturbation Re(eps v) of the kept oscillatory mode
    v = ``op.modes.right[:, mode_index]`` (upper half plane): the linear plant's own interface starts
    from trim only."""
    gs = build_gust_system(op.lin, op.modes)
    lam = gs.system.eigenvalues_radps
    # the pair (Re, Im) of a mode carries zeta with x = 2 Re(v zeta): Re(eps v) is zeta = eps / 2
    k = int(np.argmin(np.abs(lam - op.modes.eigenvalues[mode_index])))
    z0 = np.zeros(lam.size)
    z0[k], z0[k + 1] = 0.5 * eps.real, 0.5 * eps.imag
    row = gs.layout.names.index(output)  # the system's output rows start with the layout's names
    stepper = propagation.Stepper(propagation.discretize(gs.system, dt_s), z0=z0, outputs=[row])
    u = np.zeros(gs.system.n_inputs)
    y = np.empty(n_steps)
    for i in range(n_steps):
        y[i] = stepper.step(u)[0]
    return np.arange(n_steps) * dt_s, y


def fit_growth(t, y, t_from, guess):
    """(sigma, omega) of y ~ exp(sigma t) (a cos(omega t) + b sin(omega t)) + c over t >= t_from, by
    least squares in log-free form, started from ``guess`` (complex)."""
    sel = t >= t_from
    t, y = t[sel] - t_from, y[sel]
    scale = np.abs(y).max()

    def model(p):
        s, w, a, b, c = p
        return np.exp(s * t) * (a * np.cos(w * t) + b * np.sin(w * t)) + c

    def resid(p):
        return (model(p) - y) / scale

    best = None
    for phase in (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi):
        p0 = [guess.real, abs(guess.imag), scale * math.cos(phase), scale * math.sin(phase), 0.0]
        r = scipy.optimize.least_squares(resid, p0, x_scale=[0.01, 0.1, scale, scale, scale], xtol=1e-14, ftol=1e-14)
        if best is None or r.cost < best.cost:
            best = r
    s, w = best.x[:2]
    return float(s), float(w), float(np.sqrt(2 * best.cost / t.size))


def phugoid_study(base_aircraft, log):
    t0 = time.perf_counter()
    op = OperatingPoint.solve(base_aircraft.with_center_pod_mass(PHUGOID_CENTER_POD_LB * LBM_KG))
    t_op = time.perf_counter() - t0
    ph = op.modes.first("phugoid")
    lam = complex(ph.eigenvalue)
    v = op.modes.right[:, ph.index]
    m = op.trim.model
    # the eigenvector scaled to PHUGOID_DISTURBANCE_MPS of airspeed amplitude at the reference node
    V_ref = m.states.index("V", m.geometry.reference_node, 1)
    eps = PHUGOID_DISTURBANCE_MPS / abs(v[V_ref])
    dx = (eps * v).real
    n = int(round(PHUGOID_RECORD_S / DT_S))
    nl = NonlinearPlant(op, dt_s=DT_S, turbulence=TurbulenceSettings(model=TurbulenceModel.NONE))
    nl.start_from(op.trim.x + dx)
    hn, stop = run_plant(nl, n, ("u", "z"))
    t_lin = time.perf_counter()
    tl, ul = linear_free_response(op, ph.index, complex(eps), DT_S, n, "u")
    t_lin = time.perf_counter() - t_lin
    res = {"center_pod_lb": PHUGOID_CENTER_POD_LB, "eigenvalue_per_s": lam, "disturbance_mps": PHUGOID_DISTURBANCE_MPS,
           "record_s": PHUGOID_RECORD_S, "fit_from_s": PHUGOID_FIT_FROM_S, "stopped": stop,
           "unstable_modes": [{"label": mm.label, "eigenvalue_per_s": complex(mm.eigenvalue)}
                              for mm in op.modes.unstable_modes if mm.eigenvalue.imag >= 0],
           "linear_cutoff_radps": SIMULATION_CUTOFF_RADPS, "operating_point_s": t_op}
    for plant, t, u, wall in (("nonlinear", hn["t"], hn["u"], hn["wall_s"]), ("linear", tl, ul, t_lin)):
        s, w, rel = fit_growth(t, u, PHUGOID_FIT_FROM_S, lam)
        res[plant] = {"growth_per_s": s, "frequency_radps": w, "fit_residual_rms_relative": rel,
                      "growth_error_relative": s / lam.real - 1.0, "frequency_error_relative": w / lam.imag - 1.0,
                      "amplitude_start_mps": float(np.abs(u[t < 20.0]).max()),
                      "amplitude_end_mps": float(np.abs(u[t > t[-1] - 20.0]).max()), "wall_s": wall}
        log(f"[validation_nonlinear] phugoid at {PHUGOID_CENTER_POD_LB:g} lb, {plant}: growth {s:.5f} 1/s "
            f"(eigenvalue {lam.real:.5f}), frequency {w:.5f} rad/s ({lam.imag:.5f}); {wall:.1f} s")
    return res


# ---------------------------------------------------------------------------------------------
# Text
# ---------------------------------------------------------------------------------------------


def _md_table(header, rows, align=None):
    align = align or ("l" + "r" * (len(header) - 1))
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(":---" if a == "l" else "---:" for a in align) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


def _ratio_cell(r):
    """A ratio, bold when it departs from 1 by more than DEPARTURE."""
    txt = f"{r:.3f}"
    return f"**{txt}**" if abs(r - 1.0) > DEPARTURE else txt


def _speed_cell(case):
    s = case["forward_speed_peak_mps"]
    return "—" if s is None else f"{s['peak_linear']:.3g} / {s['peak_nonlinear']:.3g}"


def _stop_text(stop):
    if stop is None:
        return "—"
    if stop["error"] == "OutOfRangeError":
        return f"{stop['time_s']:.2f} s, {stop['location']} at {stop['value_deg']:.1f}°"
    return f"{stop['error']} at {stop['time_s']:.2f} s"


def _departures(cases, group_key, x_key, x_unit):
    """Generated statements: for each group (H, or the turbulence), each output and each measure, the
    smallest x from which the ratio departs from 1 by more than DEPARTURE."""
    lines = []
    groups = sorted({c[group_key] for c in cases}) if group_key else [None]
    for g in groups:
        cs = sorted((c for c in cases if group_key is None or c[group_key] == g), key=lambda c: c[x_key])
        items = []
        for key, _, label, *_ in OUTPUTS:
            for measure in ("peak", "rms"):
                if key != "M2" and measure == "rms":
                    continue
                off = [c for c in cs if abs(c["outputs"][key][f"{measure}_ratio"] - 1.0) > DEPARTURE]
                if not off:
                    continue
                first = off[0]
                last = cs[-1]
                items.append(f"{measure if measure == 'peak' else 'RMS'} {label} from {first[x_key]:g} {x_unit} on "
                             f"({', '.join(f'{c[x_key]:g}: {c['outputs'][key][f'{measure}_ratio']:.3f}' for c in off)})"
                             + ("" if first is last or off[-1] is last else
                                f", back within {100 * DEPARTURE:g} % at {last[x_key]:g} {x_unit}"))
        head = f"H = {g:g} ft" if group_key == "gradient_ft" else "turbulence"
        lines.append(f"- {head}: " + ("; ".join(items) if items else
                                      f"every ratio within {100 * DEPARTURE:g} % of 1") + ".")
    return lines


def _figure(cases, turb, path):
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6), sharey=True)
    colors = {"M2": "C0", "dz": "C1", "alpha": "C2", "z": "C3"}
    for ax, H in zip(axes[:2], ONE_COS_GRADIENTS_FT):
        cs = sorted((c for c in cases if c["gradient_ft"] == H), key=lambda c: c["amplitude_ft_per_s"])
        A = np.array([c["amplitude_ft_per_s"] for c in cs])
        stopped = np.array([c["stopped"] is not None for c in cs])
        for key, _, label, *_ in OUTPUTS:
            r = np.array([c["outputs"][key]["peak_ratio"] for c in cs])
            ax.plot(A, r, "-", color=colors[key], label=f"peak {label}")
            ax.plot(A[~stopped], r[~stopped], "o", color=colors[key], ms=5)
            ax.plot(A[stopped], r[stopped], "o", mfc="none", color=colors[key], ms=7)
        rm = np.array([c["outputs"]["M2"]["rms_ratio"] for c in cs])
        ax.plot(A, rm, "--", color=colors["M2"], label="RMS midspan bending moment")
        ax.set_xscale("log")
        ax.set_title(f"1-cos gust, H = {H:g} ft (spanwise uniform)")
        ax.set_xlabel("gust amplitude [ft/s]")
    S = np.array([c["sigma_ft_per_s"] for c in turb])
    stopped = np.array([c["stopped"] is not None for c in turb])
    ax = axes[2]
    for key, _, label, *_ in OUTPUTS:
        r = np.array([c["outputs"][key]["rms_ratio"] for c in turb])
        p = np.array([c["outputs"][key]["peak_ratio"] for c in turb])
        ax.plot(S, r, "-", color=colors[key], label=f"RMS {label}")
        ax.plot(S, p, ":", color=colors[key], label=f"peak {label}")
        ax.plot(S[~stopped], r[~stopped], "o", color=colors[key], ms=5)
        ax.plot(S[stopped], r[stopped], "o", mfc="none", color=colors[key], ms=7)
    ax.set_title(f"non-uniform turbulence, L = {TURBULENCE_LENGTH_FT:g} ft, seed {TURBULENCE_SEED}")
    ax.set_xlabel("σ_w [ft/s]")
    ax.set_xticks(S)
    axes[0].set_yscale("log")  # shared: ratios from below 1 to several
    ticks = [0.8, 0.9, 1.0, 1.1, 1.25, 1.5, 2.0, 3.0, 4.0, 6.0]
    axes[0].set_yticks(ticks, [f"{t:g}" for t in ticks])
    axes[0].yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    for ax in axes:
        ax.axhspan(1 - DEPARTURE, 1 + DEPARTURE, color="0.85", zorder=0)
        ax.axhline(1.0, color="0.5", lw=0.8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("nonlinear / linear")
    axes[0].legend(fontsize=7, loc="upper left")
    axes[2].legend(fontsize=6, loc="upper left", ncol=2)
    fig.text(0.5, 0.005, f"grey band: ±{100 * DEPARTURE:g} %; open circles: the nonlinear run stopped at the edge of the "
             "airloads' range (compared up to then)", ha="center", fontsize=8)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------
# The section
# ---------------------------------------------------------------------------------------------


def nonlinear_section(lines: list, data: dict, figures_dir: Path, log=print) -> None:
    """Append the linear-against-nonlinear section (Markdown) to ``lines`` and its numbers to ``data``."""
    t_start = time.perf_counter()
    figures_dir = Path(figures_dir)
    figures_dir.mkdir(parents=True, exist_ok=True)
    aircraft = load_aircraft()
    op = OperatingPoint.solve(aircraft)
    system = GustAeroelasticSystem(op.trim.model)
    lin_sim = LinearPlant(op, dt_s=DT_S)
    nl_sim = ProbedNonlinearPlant(op, dt_s=DT_S, system=system)
    nl_sim.clear_probe()
    trim_alpha = system.strip_angle_of_attack(nl_sim.engine.y)
    seconds = {"set_up": time.perf_counter() - t_start}

    t0 = time.perf_counter()
    cases = one_minus_cosine_study(op, lin_sim, nl_sim, log)
    seconds["one_minus_cosine"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    turb = turbulence_study(op, lin_sim, nl_sim, log)
    seconds["turbulence"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    first5 = next((c for c in turb if c["sigma_ft_per_s"] == RANGE_SURVEY_SIGMA_FT), None)
    survey = range_survey(nl_sim, first5, log)
    seconds["range_survey"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    conv = convergence_study(op, system, log)
    seconds["convergence"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    phug = phugoid_study(aircraft, log)
    seconds["phugoid"] = time.perf_counter() - t0
    fig = _figure(cases, turb, figures_dir / "nonlinear_ratio_vs_amplitude.png")
    seconds["total"] = time.perf_counter() - t_start

    U_ft = aircraft.flight.airspeed_m_per_s / FT_M
    L = lines
    L += [f"The paper's aircraft (centre pod 250 lb, {U_ft:g} ft/s) in both plants of `flexgust_ros.simulation`, built "
          "from one `OperatingPoint`: the linear plant (the linearization about trim, modal, exact zero-order hold) and "
          "the nonlinear plant (the full intrinsic-beam and Peters model with the Berci–Righi gust filters in one implicit "
          f"system, two-stage L-stable SDIRK; docs/nonlinear_marching.md), dt = {DT_S:g} s, the same gust stream into both "
          "(the vertical field, seen by each strip along its current normal in the nonlinear plant and along its trim "
          "normal in the linear one). Every value is a perturbation from trim; ratios are nonlinear / linear; a ratio "
          f"that departs from 1 by more than {100 * DEPARTURE:g} % is printed in bold.", "",
          "Outputs: midspan bending moment M2@16r (flatwise, right of the centre pod); tip deflection dz@31 (height of "
          "the right tip above the reference node, less the built-in dihedral); angle of attack `alpha` at the reference "
          "node, atan2(−w, u) of its inertial velocity in body axes (the kinematic angle, without the gust: the air-"
          "relative angle of the strips, with the gust and the inflow, is what the range check below limits); altitude "
          "change z of the reference node (flight frame, integrated from the body velocities alike in both plants). "
          f"Beside them, the largest change of the forward speed u at the reference node (trim airspeed "
          f"{aircraft.flight.airspeed_m_per_s:.2f} m/s), the phugoid's main variable.", ""]

    # ---- 1-cos
    L += ["### 1-cos gusts (spanwise uniform)", "",
          f"Gust front at t = {ONE_COS_START_S:g} s, records of {ONE_COS_RECORD_S:g} s; peak = largest |perturbation| "
          f"over the record, RMS over the encounter (from the gust's arrival to the end of the record). The "
          f"{ONE_COS_AMPLITUDES_FT[0]:g} ft/s row is the small-amplitude limit. 'stopped' is where the nonlinear run "
          "ended at the edge of the airloads' range (the strip and its effective angle of attack); both plants are "
          "then compared up to that time. 'max strip α' is the largest effective angle of attack over the strips in "
          f"the nonlinear run (trim: {math.degrees(np.abs(trim_alpha).max()):.2f}° at most).", ""]
    head = ["H [ft]", "w0 [ft/s]", "peak M2 lin [N m]", "peak M2", "RMS M2", "peak dz@31 lin [m]", "peak dz@31",
            "peak α lin [deg]", "peak α", "peak z lin [m]", "peak z", "peak Δu lin / nonlin [m/s]", "max strip α",
            "stopped", "Newton it./step"]
    rows = []
    for c in cases:
        o = c["outputs"]
        sa = c["strip_angle_of_attack"]
        rows.append([f"{c['gradient_ft']:g}", f"{c['amplitude_ft_per_s']:g}", f"{o['M2']['peak_linear']:.4g}",
                     _ratio_cell(o["M2"]["peak_ratio"]), _ratio_cell(o["M2"]["rms_ratio"]),
                     f"{o['dz']['peak_linear']:.4g}", _ratio_cell(o["dz"]["peak_ratio"]),
                     f"{math.degrees(o['alpha']['peak_linear']):.4g}", _ratio_cell(o["alpha"]["peak_ratio"]),
                     f"{o['z']['peak_linear']:.4g}", _ratio_cell(o["z"]["peak_ratio"]), _speed_cell(c),
                     "—" if sa is None else f"{sa['max_abs_deg']:.1f}° (strip {sa['strip']}, {sa['time_s']:.2f} s)",
                     _stop_text(c["stopped"]), f"{c['newton_iterations_per_step']:.2f}"])
    L += _md_table(head, rows)
    small = [c for c in cases if c["amplitude_ft_per_s"] == ONE_COS_AMPLITUDES_FT[0]]
    worst_small = max(c["outputs"][k]["max_difference_over_peak"] for c in small for k in c["outputs"])
    settled = [c for c in cases if c["settled_nonlinear"] is not None]
    settle_worst = {k: max(max(c["settled_linear"][k], c["settled_nonlinear"][k]) for c in settled)
                    for k, *_ in OUTPUTS}
    L += ["", f"Small-amplitude limit ({ONE_COS_AMPLITUDES_FT[0]:g} ft/s): the largest difference of the two plants' "
          "histories is " + ", ".join(
              f"{c['outputs'][k]['max_difference_over_peak']:.1e}" for c in small for k in c["outputs"])
          + f" of the linear peak (M2, dz, α, z; H = {', '.join(f'{c['gradient_ft']:g}' for c in small)} ft), "
          f"{'within' if worst_small < SMALL_AMPLITUDE_TOL else 'NOT within'} {100 * SMALL_AMPLITUDE_TOL:g} %. Part of "
          "it is the snapshots' convention, not the dynamics: the linear plant's loads at t_k include the direct "
          "feedthrough of the gust held from t_k, the nonlinear plant's are those of its state x_k.", "",
          f"Settling: over the last {SETTLE_WINDOW_S:g} s of the records that ran to the end, each output changes by at "
          "most " + ", ".join(f"{100 * settle_worst[k]:.2g} %" for k, *_ in OUTPUTS)
          + " of its peak (M2, dz, α, z; the altitude settles to a new constant).", "",
          f"Where the ratio departs from 1 by more than {100 * DEPARTURE:g} %:", ""]
    L += _departures(cases, "gradient_ft", "amplitude_ft_per_s", "ft/s")
    U = aircraft.flight.airspeed_m_per_s
    speed = []
    for H in ONE_COS_GRADIENTS_FT:
        cs = [c for c in cases if c["gradient_ft"] == H and c["stopped"] is None]
        off = [c for c in cs if any(abs(o["peak_ratio"] - 1.0) > DEPARTURE for o in c["outputs"].values())]
        ref = off[0] if off else cs[-1]
        sp = ref["forward_speed_peak_mps"]
        speed.append(f"H = {H:g} ft, {ref['amplitude_ft_per_s']:g} ft/s: {sp['peak_linear']:.2f} m/s linear, "
                     f"{sp['peak_nonlinear']:.2f} m/s nonlinear ({100 * sp['peak_nonlinear'] / U:.0f} % of the trim "
                     "airspeed)")
    L += ["", "The departures come with large excursions of the forward speed (the phugoid's main variable): at the "
          "smallest amplitude with a departure (or the largest that ran through) the forward speed "
          "changes by " + "; ".join(speed) + ". The aerodynamic forces grow with the square of the airspeed and the "
          "wing's shape and lift direction follow, so a linearization about the trim speed is a first-order "
          "description of such an excursion only."]
    stopped = [c for c in cases if c["stopped"] is not None]
    if stopped:
        L += ["", "Runs that left the airloads' range: " + "; ".join(
            f"H = {c['gradient_ft']:g} ft, {c['amplitude_ft_per_s']:g} ft/s at t = {c['stopped']['time_s']:.2f} s "
            f"({c['stopped']['location']}, {c['stopped']['value_deg']:.1f}°; the gust lasts "
            f"{c['gust_duration_s']:.1f} s from t = {ONE_COS_START_S:g} s)" for c in stopped)
            + ". Their ratios compare the first part of the response only."]
    L += [""]

    # ---- turbulence
    L += ["### Non-uniform turbulence", "",
          f"Houbolt–Sen non-uniform turbulence, L = {TURBULENCE_LENGTH_FT:g} ft, seed {TURBULENCE_SEED} for both plants "
          f"and all three σ (the same gust history scaled by σ), records of {TURBULENCE_RECORD_S:g} s from trim, RMS and "
          "peak over the time both plants ran (the nonlinear run stops where a strip leaves the range).", ""]
    head = ["σ [ft/s]", "compared [s]", "RMS M2 lin [N m]", "RMS M2", "peak M2", "RMS dz@31 lin [m]", "RMS dz@31",
            "peak dz@31", "RMS α lin [deg]", "RMS α", "peak α", "RMS z lin [m]", "RMS z", "peak z",
            "peak Δu lin / nonlin [m/s]", "max strip α", "stopped", "Newton it./step"]
    rows = []
    for c in turb:
        o = c["outputs"]
        sa = c["strip_angle_of_attack"]
        rows.append([f"{c['sigma_ft_per_s']:g}", f"{c['compared_until_s']:.1f}", f"{o['M2']['rms_linear']:.4g}",
                     _ratio_cell(o["M2"]["rms_ratio"]), _ratio_cell(o["M2"]["peak_ratio"]),
                     f"{o['dz']['rms_linear']:.4g}", _ratio_cell(o["dz"]["rms_ratio"]), _ratio_cell(o["dz"]["peak_ratio"]),
                     f"{math.degrees(o['alpha']['rms_linear']):.4g}", _ratio_cell(o["alpha"]["rms_ratio"]),
                     _ratio_cell(o["alpha"]["peak_ratio"]), f"{o['z']['rms_linear']:.4g}", _ratio_cell(o["z"]["rms_ratio"]),
                     _ratio_cell(o["z"]["peak_ratio"]), _speed_cell(c),
                     "—" if sa is None else f"{sa['max_abs_deg']:.1f}° (strip {sa['strip']}, {sa['time_s']:.1f} s)",
                     _stop_text(c["stopped"]), f"{c['newton_iterations_per_step']:.2f}"])
    L += _md_table(head, rows)
    L += ["", f"Where the ratio departs from 1 by more than {100 * DEPARTURE:g} % (against σ):", ""]
    L += _departures(turb, None, "sigma_ft_per_s", "ft/s")
    L += ["", f"Range survey at σ = {RANGE_SURVEY_SIGMA_FT:g} ft/s (the same L, seeds {', '.join(map(str, RANGE_SURVEY_SEEDS))}, "
          f"each up to {TURBULENCE_RECORD_S:g} s): " + "; ".join(
              f"seed {r['seed']}: " + (f"stops at {r['stopped']['time_s']:.1f} s ({r['stopped']['location']}, "
                                       f"{r['stopped']['value_deg']:.1f}°)" if r["stopped"] else
                                       f"in range throughout (max strip α {r['strip_angle_of_attack']['max_abs_deg']:.1f}°)")
              for r in survey) + ".", ""]
    ok = [c for c in turb if c["stopped"] is None]
    newton_fail = [c for c in cases + turb if c["stopped"] and c["stopped"]["error"] != "OutOfRangeError"]
    L += [("No Newton failure in any run: every early stop is the range check." if not newton_fail else
           "Newton failures: " + "; ".join(_stop_text(c["stopped"]) for c in newton_fail) + "."),
          "" if ok else "No σ ran the whole record in range.", ""]

    # ---- figure
    L += [f"![Ratio nonlinear / linear against the gust amplitude]({figures_dir.name}/{fig.name})", "",
          "*Nonlinear / linear: peaks of the four outputs (solid) and the RMS of the midspan bending moment (dashed) "
          "against the 1-cos amplitude for H = 30 and 150 ft; RMS (solid) and peaks (dotted) against σ for the "
          "turbulence.*", ""]

    # ---- range
    L += ["### What the aerodynamic model does not capture", "",
          "The airloads are Peters–Johnson thin-aerofoil strip theory with finite-state inflow (eqs. 22–37): attached "
          "flow, lift linear in the angle of attack, no stall, no separation, no dynamic stall; the gust lift is Sears' "
          "(eq. 38) for the trim airspeed. The nonlinear plant keeps the geometric nonlinearity of the wing (large "
          "deflection and rotation, lift along the deformed strip's normal, follower thrust) but not an aerodynamic one. "
          f"It therefore stops a step that ends with a strip's effective angle of attack beyond "
          f"{math.degrees(MAX_ANGLE_OF_ATTACK_RAD):.0f}° (`OutOfRangeError`, the state before kept): past that the model "
          "would keep producing lift that a real wing does not. From the runs above:"]
    exits = [(f"1-cos H = {c['gradient_ft']:g} ft, {c['amplitude_ft_per_s']:g} ft/s", c) for c in cases if c["stopped"]]
    exits += [(f"turbulence σ = {c['sigma_ft_per_s']:g} ft/s", c) for c in turb if c["stopped"]]
    inside = [(f"1-cos H = {c['gradient_ft']:g} ft, {c['amplitude_ft_per_s']:g} ft/s", c) for c in cases
              if not c["stopped"] and c["amplitude_ft_per_s"] >= 5.0]
    inside += [(f"turbulence σ = {c['sigma_ft_per_s']:g} ft/s", c) for c in turb if not c["stopped"]]
    L += [f"- leaves the range: " + ("; ".join(f"{n} at {c['stopped']['time_s']:.2f} s ({c['stopped']['location']})"
                                               for n, c in exits) if exits else "no run") + ";",
          "- stays inside: " + ("; ".join(f"{n} (largest strip angle {c['strip_angle_of_attack']['max_abs_deg']:.1f}°, "
                                          f"strip {c['strip_angle_of_attack']['strip']})" for n, c in inside)
                                if inside else "none of the 5 and 10 ft/s gusts") + ".",
          "",
          ("Strips at the exits: " + ", ".join(sorted({c["stopped"]["location"] for _, c in exits},
                                                      key=lambda x: int(x.split()[-1])))
           + f" (of {len(trim_alpha)}, numbered from the left tip). " if exits else "")
          + f"The reference node's kinematic angle of attack (without the gust) changes by at most "
          f"{math.degrees(max(c['outputs']['alpha']['peak_nonlinear'] for c in cases + turb)):.1f}° in the nonlinear "
          "runs; it is taken against the inertial velocity, so it includes the aircraft's being carried by the "
          "gust, while the range check is on the strips' air-relative angle, where the gust, the inflow and the "
          "wing's own motion add up. What the nonlinear plant does after an exit is not physics the model stands "
          "for, so no run continues past one.", ""]

    # ---- convergence
    dts = conv["dts_s"]
    L += ["### Temporal convergence", "",
          f"1-cos gust of {CONVERGENCE_AMPLITUDE_FT:g} ft/s, H = {CONVERGENCE_GRADIENT_FT:g} ft, at dt = "
          + ", ".join(f"{d:g}" for d in dts) + f" s; histories over {CONVERGENCE_RECORD_S:g} s compared every "
          f"{CONVERGENCE_EVERY_S:g} s; 'change' is the largest difference over the history between dt and dt/2, the "
          "observed order log2 of the ratio of successive changes. 'start' holds the gust from the start of each step "
          "(sampled at t_k, as both plants take the turbulence streams); 'mid' samples the same gust at t_k + dt/2 (the "
          "stream started dt/2 earlier), a second-order representation of the smooth gust. The linear plant's "
          "propagation is exact for the held input, so its changes are those of the hold alone.", ""]
    head = ["plant", "hold"] + [f"{lbl}: change {dts[i]:g}→{dts[i + 1]:g}" for lbl in ("M2",) for i in range(len(dts) - 1)] \
        + ["orders M2", "orders F3", "orders dz@31", "orders α", "largest change at dt 0.01→0.005 / peak"]
    rows = []
    i01 = dts.index(0.01) if 0.01 in dts else 1
    for plant in ("nonlinear", "linear"):
        for hold in ("start", "mid"):
            r = conv[f"{plant}_{hold}"]
            ch, od, pk = r["changes"], r["orders"], r["peaks_finest"]
            rows.append([plant, hold] + [f"{ch[i, 0]:.3g} N m" for i in range(len(dts) - 1)]
                        + [", ".join(f"{p:.2f}" for p in od[:, j]) for j in range(od.shape[1])]
                        + [f"{(ch[i01] / pk).max():.1e}"])
    L += _md_table(head, rows)
    nl_s, nl_m = conv["nonlinear_start"]["orders"], conv["nonlinear_mid"]["orders"]
    L += ["", f"The nonlinear plant converges at order {nl_m.min():.2f}–{nl_m.max():.2f} with the mid-step sample, the "
          f"integrator's second order, and at {nl_s.min():.2f}–{nl_s.max():.2f} with the start-of-step hold that the "
          "plants use: the held sample lags the gust by dt/2 on average, an O(dt) error of the input that dominates "
          "the O(dt²) of the integrator; the exact linear propagation shows the same first order "
          f"({conv['linear_start']['orders'].min():.2f}–{conv['linear_start']['orders'].max():.2f}) with that hold. So at "
          "dt = 0.01 s the hold, not the integrator, sets the time-step error of both plants (largest change at "
          "0.01→0.005 s over the peak, last column). The altitude is left out: its integration from the body "
          "velocities (forward Euler, shared by the plants) is first order by construction.", ""]
    lin_m = conv["linear_mid"]["orders"]
    if lin_m.min() < 1.5:
        per = ", ".join(f"{lbl} {lin_m[:, j].min():.2f}–{lin_m[:, j].max():.2f}"
                        for j, (_, lbl, _) in enumerate(CONVERGENCE_OUTPUTS))
        L += [f"With the mid-step sample the linear plant's observed orders are {per}. Its loads at t_k carry the "
              "direct feedthrough of the sample held from t_k (the statically residualised fast modes and the fast "
              "Sears terms), which with this sample is the gust at t_k + dt/2, not at t_k: an O(dt) error of the "
              "reported load, not of the propagation (the nonlinear plant's loads are those of its state and have no "
              "such term).", ""]

    # ---- phugoid
    p = phug
    lam = p["eigenvalue_per_s"]
    others = [mm for mm in p["unstable_modes"] if abs(mm["eigenvalue_per_s"] - lam) > 1e-9 * abs(lam)]
    other_txt = ("" if not others else
                 "; also unstable: " + ", ".join(f"{mm['label']} ({mm['eigenvalue_per_s'].real:+.3g} ± "
                                                 f"{abs(mm['eigenvalue_per_s'].imag):.0f}i 1/s)" for mm in others)
                 + (f", above the linear plant's cutoff of {SIMULATION_CUTOFF_RADPS:g} rad/s (residualised statically "
                    "there) and damped by the L-stable integrator at this step in the nonlinear plant"
                    if all(abs(mm["eigenvalue_per_s"]) > SIMULATION_CUTOFF_RADPS for mm in others) else ""))
    L += [f"### The phugoid at {PHUGOID_CENTER_POD_LB:g} lb", "",
          f"Centre pod {PHUGOID_CENTER_POD_LB:g} lb: the trim is unstable (phugoid λ = {lam.real:+.5f} ± "
          f"{abs(lam.imag):.5f}i 1/s{other_txt}). Both plants start "
          f"from trim plus the real part of the phugoid eigenvector, scaled to {1e3 * PHUGOID_DISTURBANCE_MPS:g} mm/s of "
          f"airspeed at the reference node, and run {PHUGOID_RECORD_S:g} s without gust or command; the forward speed "
          f"u(t) is fitted over t ≥ {PHUGOID_FIT_FROM_S:g} s with e^(σt)(a cos ωt + b sin ωt) + c by least squares. The "
          "linear plant's interface starts from trim only (it takes no initial state), so its side is the linear "
          "plant's modal system stepped from that disturbance (tools/validation_nonlinear.py, "
          "`linear_free_response`).", ""]
    rows = [[plant, f"{p[plant]['growth_per_s']:+.5f}", f"{100 * p[plant]['growth_error_relative']:+.2f} %",
             f"{p[plant]['frequency_radps']:.5f}", f"{100 * p[plant]['frequency_error_relative']:+.3f} %",
             f"{p[plant]['fit_residual_rms_relative']:.1e}",
             f"{1e3 * p[plant]['amplitude_start_mps']:.2f} → {1e3 * p[plant]['amplitude_end_mps']:.1f}"]
            for plant in ("nonlinear", "linear")]
    L += _md_table(["plant", "growth σ [1/s]", "σ / Re λ − 1", "ω [rad/s]", "ω / Im λ − 1", "fit residual / peak",
                    "\\|u\\| first → last 20 s [mm/s]"], rows)
    g = p["nonlinear"]["growth_error_relative"]
    L += ["", f"The nonlinear plant's growth matches the eigenvalue's real part to {100 * g:+.2f} % "
          f"({'within' if abs(g) < PHUGOID_TOL else 'NOT within'} {100 * PHUGOID_TOL:g} %); the linear side recovers "
          "it to the fit's resolution (a check of the fit). "
          + (f"The nonlinear run stopped at {p['stopped']['time_s']:.1f} s ({p['stopped']['location']})."
             if p["stopped"] else ""), ""]

    sec = seconds
    L += [f"Run time by part: set-up {sec['set_up']:.0f} s, 1-cos {sec['one_minus_cosine']:.0f} s, "
          f"turbulence {sec['turbulence']:.0f} s, range survey {sec['range_survey']:.0f} s, convergence "
          f"{sec['convergence']:.0f} s, phugoid {sec['phugoid']:.0f} s.", ""]

    # ---- summary and data
    c10 = {c["gradient_ft"]: c for c in cases if c["amplitude_ft_per_s"] == max(ONE_COS_AMPLITUDES_FT)}
    data["summary"] = [
        "Linear against nonlinear (1-cos, spanwise uniform; dt 0.01 s): at " + "; ".join(
            f"H = {H:g} ft, {c['amplitude_ft_per_s']:g} ft/s" + (
                f" (stopped at the airloads' range at {c['stopped']['time_s']:.1f} s)" if c["stopped"] else "")
            + " the peak ratios nonlinear/linear are " + ", ".join(
                f"{c['outputs'][k]['label'].split(' at ')[0]} {c['outputs'][k]['peak_ratio']:.2f}" for k, *_ in OUTPUTS)
            for H, c in c10.items())
        + f"; at {ONE_COS_AMPLITUDES_FT[0]:g} ft/s the plants agree to {100 * worst_small:.2g} % of the peak. "
        "Turbulence (L = 2500 ft, seed 1): " + "; ".join(
            f"σ = {c['sigma_ft_per_s']:g} ft/s " + (f"stops at {c['stopped']['time_s']:.0f} s ({c['stopped']['location']})"
                                                    if c["stopped"] else f"{c['compared_until_s']:.0f} s in range")
            + f", RMS M2 ratio {c['outputs']['M2']['rms_ratio']:.3f}" for c in turb)
        + f". Observed order at dt 0.02→0.0025 s: {nl_m.min():.2f}–{nl_m.max():.2f} (gust sampled mid-step), "
        f"{nl_s.min():.2f}–{nl_s.max():.2f} (held from the step's start, as the plants do). Phugoid at "
        f"{PHUGOID_CENTER_POD_LB:g} lb: nonlinear growth {p['nonlinear']['growth_per_s']:.5f} 1/s against "
        f"Re λ = {lam.real:.5f} ({100 * g:+.1f} %)."]
    data.update({
        "units": "loads N m, deflection and altitude m, angles rad (deg where named), amplitudes and sigma ft/s, times s",
        "dt_s": DT_S, "departure": DEPARTURE, "outputs": [{"key": k, "output": n, "label": lb, "unit": u}
                                                          for k, n, lb, u, *_ in OUTPUTS],
        "trim_max_strip_angle_of_attack_deg": math.degrees(float(np.abs(trim_alpha).max())),
        "one_minus_cosine": cases, "turbulence": turb, "range_survey": survey,
        "convergence": conv, "phugoid": p, "figure": f"{figures_dir.name}/{fig.name}", "seconds": seconds,
    })
    log(f"[validation_nonlinear] done in {seconds['total']:.1f} s")


if __name__ == "__main__":  # standalone preview: writes build/validation_nonlinear/ (markdown, JSON, figure)
    import json
    import os
    import sys

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from make_validation import jsonable

    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "build" / "validation_nonlinear"
    lines, data = [], {}
    nonlinear_section(lines, data, out / "figures")
    (out / "validation_nonlinear.md").write_text("\n".join(lines) + "\n")
    (out / "validation_nonlinear.json").write_text(json.dumps(jsonable(data), indent=1) + "\n")
    print(f"wrote {out}")
