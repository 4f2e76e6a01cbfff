"""The campaign analyses: one function per analysis, from an operating point to the rows of one case.

Each function takes the :class:`~.spec.Case` and what the worker shares between the cases of one
variant (:class:`~.worker.VariantResources`: the :class:`~flexgust_ros.analysis.operating_point.OperatingPoint`
and the simulators built about it) and returns its rows as a dict of equal-length columns (one row
per output, SI values; the unit of a value column is in the row's ``unit`` column or in the
column's name).  They compute nothing themselves that the analysis and simulation layers already
compute: the frequency domain is :func:`~flexgust_ros.analysis.frequency.response_statistics_many`
(the sweep of ``flexgust rms``), the encounters are plants of
:func:`~flexgust_ros.simulation.build_simulator`, the stability is
:func:`~flexgust_ros.analysis.payload_sweep.stability_point`.

Analyses
--------
``design_loads``    A and N0 (paper eqs. 48, 50) of every load station for each spanwise gust
                    model; the design loads P_1g +- U_sigma A of CS-25.341(b); the ratio of each
                    model's A to the uniform gust's.
``discrete_gust``   one 1-cos gust of CS-25.341(a) (U_ds = U_ref (H / 350 ft)^(1/6), up or down):
                    the largest and smallest value of every load station and when it occurs.
``envelope``        trim values, the phugoid, the unstable modes, the spectral abscissa.
``monte_carlo``     one seed of turbulence: RMS, peaks and level-crossing counts of the outputs,
                    beside Rice's N(y) = N0 T exp(-y^2 / (2 sigma^2)) from the frequency domain.
``controller_battery``  one scenario flown in ROS 2 lockstep against the simulator node, open and
                    closed loop on the same seed (:func:`flexgust_ros.ros.battery.fly_scenario`):
                    RMS and peak of the loads, flaps and gust, and their reduction.  It needs
                    no operating point in the worker (the node trims for itself).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from ..analysis.frequency import DEFAULT_CUTOFF_RADPS, GustCase, modal_response, response_statistics_many
from ..analysis.gust_models import GustModel, TurbulenceModel
from ..analysis.gust_tables import PAPER_SIGMA_MPS
from ..analysis.outputs import OutputSet, outputs, spanwise_names
from ..analysis.payload_sweep import stability_point
from ..analysis.spectra import GustSpec
from ..errors import OutOfRangeError
from ..simulation.gust_system import distinct_load_rows
from ..simulation.interface import LOAD_QUANTITIES
from ..simulation.settings import TurbulenceSettings
from .spec import DiscreteGust

#: Euler's constant, of the expected largest peak (Davenport 1964)
EULER_GAMMA = 0.5772156649015329


def load_stations(lin):
    """(names, quantity, node, side, station [m]) of every load station, the simulator's order."""
    names, quantity, node, side, station = [], [], [], [], []
    for q in LOAD_QUANTITIES:
        ns, st = spanwise_names(q, lin)
        for n, s in zip(ns, st):
            names.append(n)
            quantity.append(q)
            where = n.split("@", 1)[1]
            node.append(int(where[:-1]))
            side.append(where[-1])
            station.append(float(s))
    return names, quantity, node, side, station


def _station_columns(lin):
    names, quantity, node, side, station = load_stations(lin)
    units = [("N" if q.startswith("F") else "N m") for q in quantity]
    return names, {"output": names, "quantity": quantity, "node": node, "side": side, "station_m": station,
                   "unit": units}


# --------------------------------------------------------------------------------------------
# Continuous turbulence design loads
# --------------------------------------------------------------------------------------------


def distinct_response(resp, names):
    """The modal response restricted to its distinct load rows (the two sides of a node without a
    nodal load carry the same internal load), and the index of each output among them."""
    unique, expand = distinct_load_rows(names, np.hstack([resp.CV, resp.D0]))
    out = resp.outputs
    reduced = OutputSet(names=tuple(out.names[i] for i in unique), units=tuple(out.units[i] for i in unique),
                        C=out.C[unique])
    return dataclasses.replace(resp, CV=resp.CV[unique], D0=resp.D0[unique], outputs=reduced), expand


def design_loads(case, resources):
    """A, N0 and the design loads of every load station for each gust model (one case per variant)."""
    p = case.parameters
    op = resources.operating_point
    lin = op.lin
    names, columns = _station_columns(lin)
    trim = outputs(names, lin).C @ op.trim.x  # the load rows select internal-force states: exact 1 g loads
    resp, expand = distinct_response(modal_response(lin, names, op.modes), names)
    n_strips = lin.model.geometry.n_elements
    cases = [GustCase(GustSpec.parse(m.value, n_strips), PAPER_SIGMA_MPS, p.length_scale_m) for m in p.gust_models]
    stats = response_statistics_many(resp, lin, cases, projection=p.projection, check_grid=False)
    intensity = {m: s.intensity[expand] for m, s in zip(p.gust_models, stats)}
    uniform = intensity.get(GustModel.UNIFORM)
    rows = {k: [] for k in (*columns, "gust_model", "trim_si", "intensity_si_per_m_per_s", "n0_rad_per_s",
                            "n0_hz", "rms_at_u_sigma_si", "design_max_si", "design_min_si", "ratio_to_uniform")}
    for m, s in zip(p.gust_models, stats):
        a = intensity[m]
        for k, v in columns.items():
            rows[k].extend(v)
        rows["gust_model"].extend([m.value] * len(names))
        rows["trim_si"].extend(trim)
        rows["intensity_si_per_m_per_s"].extend(a)
        rows["n0_rad_per_s"].extend(s.n0_radps[expand])
        rows["n0_hz"].extend(s.n0_hz[expand])
        rows["rms_at_u_sigma_si"].extend(p.u_sigma_m_per_s * a)
        rows["design_max_si"].extend(trim + p.u_sigma_m_per_s * a)
        rows["design_min_si"].extend(trim - p.u_sigma_m_per_s * a)
        rows["ratio_to_uniform"].extend(a / uniform if uniform is not None else np.full(len(names), np.nan))
    return rows


# --------------------------------------------------------------------------------------------
# Tuned discrete gusts
# --------------------------------------------------------------------------------------------


def discrete_gust_settings(case, airspeed_mps):
    """The 1-cos gust of a discrete-gust case and its number of steps (the gust passes at ``airspeed_mps``)."""
    p = case.parameters
    h = case.detail["gradient_m"]
    u = airspeed_mps
    amplitude = case.detail["direction"] * DiscreteGust.amplitude_mps(p.u_ref_m_per_s, h)
    turbulence = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=amplitude, gradient_m=h,
                                    start_s=p.start_s)
    n_steps = int(math.ceil((p.start_s + 2.0 * h / u + p.settle_s) / p.dt_s))
    return turbulence, n_steps


def discrete_gust(case, resources):
    """Peaks of every load station in one 1-cos encounter; an encounter that leaves the model's range
    (OutOfRangeError) keeps the peaks up to its last good step and is marked with the error."""
    p = case.parameters
    sim = resources.simulator(case.variant.plant, p.dt_s)
    turbulence, n_steps = discrete_gust_settings(case, sim.operating_point.aircraft.flight.airspeed_m_per_s)
    sim.set_turbulence(turbulence)
    stopped = None
    try:
        rec = sim.run(n_steps)
    except OutOfRangeError as exc:
        stopped, rec = exc, exc.record
        if rec is None or rec.n_steps < 2:
            raise
    loads = rec.loads.reshape(rec.n_steps, -1)  # (n_steps, quantity x side): the order of load_stations
    trim = sim.description.trim.loads.ravel()
    names, columns = _station_columns(sim.operating_point.lin)
    i_max, i_min = np.argmax(loads, axis=0), np.argmin(loads, axis=0)
    cols = np.arange(loads.shape[1])
    rows = dict(columns)
    rows.update({
        "gradient_m": [case.detail["gradient_m"]] * len(names),
        "direction": [case.detail["direction"]] * len(names),
        "amplitude_m_per_s": [turbulence.amplitude_mps] * len(names),
        "trim_si": trim, "max_si": loads[i_max, cols], "min_si": loads[i_min, cols],
        "t_max_s": rec.t_s[i_max], "t_min_s": rec.t_s[i_min],
        "peak_increment_si": np.maximum(loads[i_max, cols] - trim, trim - loads[i_min, cols]),
        "simulated_s": [float(rec.t_s[-1])] * len(names),
    })
    return rows, stopped


# --------------------------------------------------------------------------------------------
# Envelope
# --------------------------------------------------------------------------------------------


def envelope(case, resources):
    """Trim and stability of one variant: one row."""
    op = resources.operating_point
    tr = op.trim
    sp = stability_point(tr, op.modes)
    lam = op.modes.eigenvalues
    ph = sp.phugoid
    return {
        "angle_of_attack_rad": [tr.angle_of_attack_rad], "flap_rad": [tr.flap_rad],
        "thrust_per_motor_n": [tr.thrust_per_motor_n], "tip_deflection_m": [tr.tip_deflection_m],
        "phugoid_real_per_s": [ph.eigenvalue.real if ph else math.nan],
        "phugoid_imag_per_s": [ph.eigenvalue.imag if ph else math.nan],
        "phugoid_damping_ratio": [ph.damping_ratio if ph else math.nan],
        "stable": [sp.stable], "n_unstable": [len(sp.unstable)],
        "unstable_modes": [", ".join(f"{m.label} ({m.eigenvalue.real:+.5f}{m.eigenvalue.imag:+.5f}j 1/s)"
                                     for m in sp.unstable)],
        "spectral_abscissa_per_s": [float(np.max(lam.real))],
        # the real part of every labelled mode below the frequency-domain cutoff (upper half-plane
        # member of a pair): the stability boundary follows the mode that turns unstable
        "mode_real_parts_json": [json.dumps({m.label: m.eigenvalue.real for m in op.modes.modes
                                             if m.eigenvalue.imag >= 0 and abs(m.eigenvalue) < DEFAULT_CUTOFF_RADPS},
                                            sort_keys=True)],
    }


# --------------------------------------------------------------------------------------------
# Monte Carlo turbulence
# --------------------------------------------------------------------------------------------


def crossings(y, level):
    """(up-crossings of ``level``, down-crossings of ``-level``) of the samples ``y`` (n_steps,)."""
    up = np.count_nonzero((y[:-1] < level) & (y[1:] >= level))
    down = np.count_nonzero((y[:-1] > -level) & (y[1:] <= -level))
    return int(up), int(down)


def rice_rate(n0_hz, sigma, level):
    """[1/s] Rice's rate of up-crossings of ``level`` by a Gaussian process of RMS ``sigma`` with
    zero up-crossing rate ``n0_hz``: N(y) = N0 exp(-y^2 / (2 sigma^2))."""
    return n0_hz * math.exp(-0.5 * (level / sigma) ** 2)


def sampled_up_crossing_probability(decorrelation, sigma, level):
    """Probability that a stationary Gaussian sequence of RMS ``sigma`` crosses ``level`` upwards
    between two consecutive samples whose correlation is rho = 1 - ``decorrelation``:
    P(y_k < Y <= y_k+1) = Phi(u) - Phi_2(u, u; rho) = 2 T(u, sqrt((1 - rho) / (1 + rho))), u = Y / sigma,
    with Owen's T function (Owen 1956).  At u = 0 it is arccos(rho) / (2 pi).  This is exact for the
    sampled sequence a simulation counts on, where Rice's N0 of the continuous process (the second
    spectral moment) counts also the crossings that fall between two samples, which a record
    sampled every dt cannot see."""
    from scipy.special import owens_t

    rho = 1.0 - decorrelation
    return 2.0 * float(owens_t(level / sigma, math.sqrt(decorrelation / (1.0 + rho))))


def expected_peak(n0_hz, sigma, duration_s):
    """Expected largest value over ``duration_s`` of a Gaussian process (Davenport 1964):
    sigma (sqrt(2 ln nu) + gamma / sqrt(2 ln nu)), nu = N0 T."""
    nu = n0_hz * duration_s
    if nu <= 1.0:
        return math.nan
    r = math.sqrt(2.0 * math.log(nu))
    return sigma * (r + EULER_GAMMA / r)


def monte_carlo_turbulence(p, seed):
    return TurbulenceSettings(model=p.gust_model, sigma_mps=p.sigma_m_per_s, length_scale_m=p.length_scale_m,
                              seed=int(seed))


def monte_carlo(case, resources):
    """One seed: RMS, peaks and level crossings of each output against Rice's formula.

    The levels are multiples of the RMS sigma of the simulated process, and Rice's count uses its
    N0: on the linear plant both come from the exact PSD of the sampled system up to pi/dt
    (:func:`~flexgust_ros.simulation.statistics.sampled_output_statistics`), because the paper's
    band (to 60 rad/s) leaves out structural modes that add zero crossings (the midspan shear's
    N0 is 0.354 Hz in the band and 0.419 Hz up to pi/dt at dt = 0.01 s); the paper-band values are
    kept beside them (``rms_fd_si``, ``n0_hz_fd``).  On the nonlinear plant the paper's band is used.
    """
    from ..simulation.statistics import transient_s

    p = case.parameters
    seed = case.detail["seed"]
    turbulence = monte_carlo_turbulence(p, seed)
    sim = resources.simulator(case.variant.plant, p.dt_s, turbulence)
    sim.set_turbulence(turbulence)
    d = sim.description
    names = [d.resolve(n) for n in p.outputs]
    skip = transient_s(sim) if p.transient_s is None else p.transient_s
    n_skip = int(math.ceil(skip / p.dt_s))
    n_count = int(round(p.duration_s / p.dt_s))
    _, y = sim.run_outputs(n_skip + n_count, names)
    y = y[n_skip:]
    fd, sampled = resources.predicted(case.variant.plant, p.dt_s, turbulence, tuple(names))
    T = n_count * p.dt_s
    rows = {k: [] for k in ("output", "unit", "level_sigma", "level_si", "rms_fd_si", "n0_hz_fd", "rms_sampled_si",
                            "n0_hz_sampled", "step_decorrelation", "rms_td_si", "up_crossings", "down_crossings",
                            "rice_expected", "sampled_expected",
                            "peak_max_si", "peak_min_si", "expected_peak_si", "counted_s", "transient_s")}
    for j, name in enumerate(names):
        # Rice's count from the statistics of what the plant simulates: the sampled system's exact
        # PSD up to pi/dt (linear plant), else the paper's band (eqs. 49-50, up to 60 rad/s)
        sigma = float(fd.rms[j] if sampled is None else sampled[0][j])
        n0 = float(fd.n0_hz[j] if sampled is None else sampled[1][j])
        yj = y[:, j]
        for k in p.levels_sigma:
            level = k * sigma
            up, down = crossings(yj, level)
            rows["output"].append(name)
            rows["unit"].append(d.outputs.unit(name))
            rows["level_sigma"].append(float(k))
            rows["level_si"].append(level)
            rows["rms_fd_si"].append(float(fd.rms[j]))
            rows["n0_hz_fd"].append(float(fd.n0_hz[j]))
            rows["rms_sampled_si"].append(math.nan if sampled is None else float(sampled[0][j]))
            rows["n0_hz_sampled"].append(math.nan if sampled is None else float(sampled[1][j]))
            rows["step_decorrelation"].append(math.nan if sampled is None else float(sampled[2][j]))
            rows["rms_td_si"].append(float(np.sqrt(np.mean(yj ** 2))))
            rows["up_crossings"].append(up)
            rows["down_crossings"].append(down)
            rows["rice_expected"].append(rice_rate(n0, sigma, level) * T)
            # the same count for the sequence as sampled (n_count - 1 pairs of consecutive samples)
            rows["sampled_expected"].append(math.nan if sampled is None else (n_count - 1) * sampled_up_crossing_probability(
                float(sampled[2][j]), sigma, level))
            rows["peak_max_si"].append(float(yj.max()))
            rows["peak_min_si"].append(float(yj.min()))
            rows["expected_peak_si"].append(expected_peak(n0, sigma, T))
            rows["counted_s"].append(T)
            rows["transient_s"].append(n_skip * p.dt_s)
    return rows


#: analysis name -> function(case, resources) -> rows, or (rows, stopping error)
ANALYSIS_FUNCTIONS = {"design_loads": design_loads, "discrete_gust": discrete_gust, "envelope": envelope,
                      "monte_carlo": monte_carlo}


# --------------------------------------------------------------------------------------------
# Controller scenario battery
# --------------------------------------------------------------------------------------------

#: the battery's aliases of load stations at the reference node (the wing root of each half-wing)
BATTERY_ALIASES = {"midspan_bending_moment": "M2", "midspan_shear": "F3", "midspan_twisting_moment": "M1"}


def battery_station(name, stations):
    """(canonical name, row in wing/loads, quantity column) of a battery output, from the node's
    (node, side) of each ``wing/loads`` point; ``InputError`` when the aircraft has no such station."""
    from ..errors import InputError

    table, columns = stations
    nodes, sides = table[:, columns.index("node")], table[:, columns.index("side")]
    if name in BATTERY_ALIASES:
        ref = (int(nodes.max()) - 1) // 2 + 1  # the middle node: the reference node of the model
        name = f"{BATTERY_ALIASES[name]}@{ref}r"
    quantity, where = name.split("@", 1)
    node, side = int(where[:-1]), 1 if where[-1] == "r" else -1
    hit = np.flatnonzero((nodes == node) & (sides == side))
    if hit.size != 1:
        raise InputError(f"controller_battery.outputs: {name} is not a load station of this aircraft")
    return name, int(hit[0]), LOAD_QUANTITIES.index(quantity)


def _reduction(a, b):
    return 1.0 - b / a if a > 0 else math.nan


def _signal_stats(y, ref, dt_s):
    """RMS of y - ref, standard deviation, peak |y - ref|, largest, smallest, RMS rate (over the steps)."""
    d = y - ref
    rate = np.diff(y, axis=0) / dt_s
    return {"rms": float(np.sqrt(np.mean(d ** 2))), "std": float(np.std(y)), "peak": float(np.max(np.abs(d))),
            "max": float(np.max(y)), "min": float(np.min(y)),
            "rate_rms": float(np.sqrt(np.mean(rate ** 2))) if rate.size else math.nan}


BATTERY_COLUMNS = ("output", "kind", "unit", "reference_si", "rms_open_si", "rms_closed_si", "rms_reduction",
                   "std_open_si", "std_closed_si", "std_reduction", "peak_open_si", "peak_closed_si",
                   "peak_reduction", "max_open_si", "max_closed_si", "min_open_si", "min_closed_si",
                   "rate_rms_open_si_per_s", "rate_rms_closed_si_per_s", "open_closed_max_difference_si",
                   "steps", "simulated_s", "lockstep_timeouts_open", "lockstep_timeouts_closed",
                   "lockstep_stamp_mismatch_closed", "commands_accepted_closed")


def battery_rows(rec, outputs):
    """The rows of one battery case from the recorded runs of :func:`~flexgust_ros.ros.battery.fly_scenario`.

    One row per load output (RMS and peak of the increment from the value at t = 0, which is the
    trim: the state starts at trim and the first command acts over the second step), per control
    surface (about its trim deflection) and one for the gust (all strips, about zero).  The
    reductions are 1 - closed / open.
    """
    o, c = rec["open"], rec["closed"]
    dt = rec["dt_s"]
    n = min(len(o["t_s"]), len(c["t_s"]))
    rows = {k: [] for k in BATTERY_COLUMNS}
    items = []
    for name in outputs:
        canonical, i, q = battery_station(name, rec["stations"])
        y0, y1 = o["loads"][:n, i, q], c["loads"][:n, i, q]
        items.append((canonical, "load", "N" if canonical.startswith("F") else "N m", y0, y1, float(y0[0])))
    for j, surface in enumerate(o["surface_names"]):
        items.append((surface, "surface", "rad", o["surfaces"][:n, j], c["surfaces"][:n, j],
                      float(rec["trim"].get(surface, math.nan))))
    items.append(("gust", "gust", "m/s", o["gust"][:n].ravel(), c["gust"][:n].ravel(), 0.0))
    for name, kind, unit, y0, y1, ref in items:
        if kind == "gust":
            a = _signal_stats(y0, ref, dt)
            b = _signal_stats(y1, ref, dt)
            a["rate_rms"] = b["rate_rms"] = math.nan  # strips x steps: no rate
        else:
            a, b = _signal_stats(y0, ref, dt), _signal_stats(y1, ref, dt)
        rows["output"].append(name)
        rows["kind"].append(kind)
        rows["unit"].append(unit)
        rows["reference_si"].append(ref)
        for k in ("rms", "std", "peak"):
            rows[f"{k}_open_si"].append(a[k])
            rows[f"{k}_closed_si"].append(b[k])
            rows[f"{k}_reduction"].append(_reduction(a[k], b[k]))
        for k in ("max", "min"):
            rows[f"{k}_open_si"].append(a[k])
            rows[f"{k}_closed_si"].append(b[k])
        rows["rate_rms_open_si_per_s"].append(a["rate_rms"])
        rows["rate_rms_closed_si_per_s"].append(b["rate_rms"])
        rows["open_closed_max_difference_si"].append(float(np.max(np.abs(y1 - y0))))
        rows["steps"].append(n)
        rows["simulated_s"].append(n * dt)
        rows["lockstep_timeouts_open"].append(o["lockstep_timeouts"])
        rows["lockstep_timeouts_closed"].append(c["lockstep_timeouts"])
        rows["lockstep_stamp_mismatch_closed"].append(c["lockstep_stamp_mismatch"])
        rows["commands_accepted_closed"].append(c["commands_accepted"])
    return rows


def battery_scenario(case):
    return next(sc for sc in case.parameters.scenarios if sc.name == case.detail["scenario"])


def battery_node_parameters(case):
    """The simulator node's parameters of a battery case: the scenario's gust, the variant's plant,
    payload and airspeed (the aircraft file's when not given), the battery's step and lockstep timeout."""
    p, v = case.parameters, case.variant
    params = battery_scenario(case).node_parameters(p.dt_s)
    if v.plant is not None:
        params["plant"] = v.plant.value
    params["lockstep_timeout_s"] = float(p.lockstep_timeout_s)
    if v.aircraft_file is not None:
        params["aircraft_config"] = str(v.aircraft_file)
    if v.center_pod_mass_kg is not None:
        params["center_pod_kg"] = float(v.center_pod_mass_kg)
    if v.airspeed_m_per_s is not None:
        params["airspeed_mps"] = float(v.airspeed_m_per_s)
    return params


def controller_battery(case, resources):
    """One scenario open and closed loop in ROS 2 lockstep (``resources`` is not used: the node trims)."""
    from ..ros.battery import fly_scenario

    p = case.parameters
    sc = battery_scenario(case)
    rec = fly_scenario(case.case_id, battery_node_parameters(case), p.controller, sc.duration_s, p.case_timeout_s,
                       cwd=p.working_directory)
    return battery_rows(rec, p.outputs)


ANALYSIS_FUNCTIONS["controller_battery"] = controller_battery
#: analyses that need no operating point in the worker
WITHOUT_OPERATING_POINT = frozenset({"controller_battery"})
