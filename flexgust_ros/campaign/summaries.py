"""Summaries of the campaign tables: load envelopes, critical gradients, the stability boundary and
the level-crossing counts against Rice's formula (tables derived from the per-case rows).

=============================  ===============================================================
table                          rows
=============================  ===============================================================
``design_loads_envelope``      per gust model and load station: the largest and smallest design
                               load over the variants, and the variant of each
``discrete_gust_envelope``     per variant, plant and load station: the largest and smallest load
                               over gradients and directions, the critical gradient (largest
                               peak increment) and whether every case ran to its end
``envelope_boundary``          per airspeed and altitude: the centre-pod masses bracketing the
                               first loss of stability, the mass where the mode that turns
                               unstable crosses Re = 0 (linear interpolation of its real part
                               between them) and the first mass without trim
``monte_carlo_rice``           per variant, plant, output and level: the mean count over seeds,
                               its standard error (seed-to-seed scatter / sqrt(n)), Rice's count
                               and their difference in standard errors
``controller_battery_summary`` per battery case and load output: RMS and peak open and closed
                               loop and their reductions, beside the case's largest flap RMS and
                               RMS rate (closed loop), its lockstep timeouts and the largest
                               open/closed difference of the gust (0: the same gust)
=============================  ===============================================================
"""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow as pa

VARIANT_COLUMNS = ("center_pod_mass_kg", "airspeed_m_per_s", "altitude_m", "air_density_kg_per_m3", "plant")


def _cols(table, names):
    return {n: table.column(n).to_numpy(zero_copy_only=False) for n in names if n in table.column_names}


def _groups(cols, keys):
    """{key tuple: row indices} in order of first appearance (NaN keys compare equal)."""
    out = {}
    n = len(next(iter(cols.values())))
    for i in range(n):
        k = tuple(_key(cols[c][i]) for c in keys)
        out.setdefault(k, []).append(i)
    return out


def _key(v):
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    return v.item() if hasattr(v, "item") else v


def _table(rows):
    return pa.table({k: pa.array(v) for k, v in rows.items()}) if rows and next(iter(rows.values())) else None


def design_loads_envelope(table):
    ok = _ok(table)
    c = _cols(ok, ("gust_model", "output", "quantity", "station_m", "unit", "design_max_si", "design_min_si",
                   "center_pod_mass_kg", "airspeed_m_per_s", "altitude_m"))
    if "output" not in c or not len(c["output"]):  # no case of the analysis succeeded
        return None
    rows = {k: [] for k in ("gust_model", "output", "quantity", "station_m", "unit", "design_max_si",
                            "max_center_pod_mass_kg", "max_airspeed_m_per_s", "max_altitude_m", "design_min_si",
                            "min_center_pod_mass_kg", "min_airspeed_m_per_s", "min_altitude_m", "n_variants")}
    for (model, output), idx in _groups(c, ("gust_model", "output")).items():
        idx = np.array(idx)
        hi = idx[np.argmax(c["design_max_si"][idx])]
        lo = idx[np.argmin(c["design_min_si"][idx])]
        for k, v in (("gust_model", model), ("output", output), ("quantity", c["quantity"][hi]),
                     ("station_m", float(c["station_m"][hi])), ("unit", c["unit"][hi]),
                     ("design_max_si", float(c["design_max_si"][hi])),
                     ("max_center_pod_mass_kg", float(c["center_pod_mass_kg"][hi])),
                     ("max_airspeed_m_per_s", float(c["airspeed_m_per_s"][hi])),
                     ("max_altitude_m", float(c["altitude_m"][hi])),
                     ("design_min_si", float(c["design_min_si"][lo])),
                     ("min_center_pod_mass_kg", float(c["center_pod_mass_kg"][lo])),
                     ("min_airspeed_m_per_s", float(c["airspeed_m_per_s"][lo])),
                     ("min_altitude_m", float(c["altitude_m"][lo])), ("n_variants", len(idx))):
            rows[k].append(v)
    return _table(rows)


def _ok(table, statuses=("ok",)):
    mask = np.isin(table.column("status").to_numpy(zero_copy_only=False), statuses)
    return table.filter(pa.array(mask))


def discrete_gust_envelope(table):
    t = _ok(table, ("ok", "out_of_range"))
    c = _cols(t, (*VARIANT_COLUMNS, "output", "quantity", "station_m", "unit", "trim_si", "max_si", "min_si",
                  "peak_increment_si", "gradient_m", "direction", "status"))
    if "output" not in c or not len(c["output"]):  # no case of the analysis succeeded
        return None
    rows = {k: [] for k in (*VARIANT_COLUMNS, "output", "quantity", "station_m", "unit", "trim_si", "max_si",
                            "min_si", "critical_gradient_m", "critical_direction", "peak_increment_si", "n_cases",
                            "all_complete")}
    for key, idx in _groups(c, (*VARIANT_COLUMNS, "output")).items():
        idx = np.array(idx)
        crit = idx[np.argmax(c["peak_increment_si"][idx])]
        for k, v in zip(VARIANT_COLUMNS, key):
            rows[k].append(float(v) if k != "plant" and v != "nan" else (math.nan if v == "nan" else v))
        rows["output"].append(key[-1])
        rows["quantity"].append(c["quantity"][crit])
        rows["station_m"].append(float(c["station_m"][crit]))
        rows["unit"].append(c["unit"][crit])
        rows["trim_si"].append(float(c["trim_si"][crit]))
        rows["max_si"].append(float(np.max(c["max_si"][idx])))
        rows["min_si"].append(float(np.min(c["min_si"][idx])))
        rows["critical_gradient_m"].append(float(c["gradient_m"][crit]))
        rows["critical_direction"].append(int(c["direction"][crit]))
        rows["peak_increment_si"].append(float(c["peak_increment_si"][crit]))
        rows["n_cases"].append(len(idx))
        rows["all_complete"].append(bool(np.all(c["status"][idx] == "ok")))
    return _table(rows)


def _boundary(m0, m1, parts0, parts1):
    """(mass, label) where the first mode stable at ``m0`` and unstable at ``m1`` crosses Re = 0
    (linear interpolation of its real part); (NaN, '') when no labelled mode below the cutoff does."""
    best = (math.nan, "")
    for label, b in parts1.items():
        a = parts0.get(label)
        if a is None or not (a <= 0.0 < b):
            continue
        m = m0 + (m1 - m0) * (-a) / (b - a)
        if not m >= best[0]:  # NaN compares False: the first candidate wins, then the lighter
            best = (m, label)
    return best


def envelope_boundary(table):
    c = _cols(table, ("center_pod_mass_kg", "airspeed_m_per_s", "altitude_m", "status", "stable",
                      "mode_real_parts_json"))
    if not c or "stable" not in c:
        return None
    rows = {k: [] for k in ("airspeed_m_per_s", "altitude_m", "last_stable_kg", "first_unstable_kg",
                            "boundary_kg", "boundary_mode", "first_without_trim_kg", "n_points")}
    for (u, h), idx in _groups(c, ("airspeed_m_per_s", "altitude_m")).items():
        idx = sorted(idx, key=lambda i: c["center_pod_mass_kg"][i])
        m = [float(c["center_pod_mass_kg"][i]) for i in idx]
        ok = [c["status"][i] == "ok" for i in idx]
        stable = [bool(c["stable"][i]) if ok[j] and c["stable"][i] is not None else None for j, i in enumerate(idx)]
        parts = [json.loads(c["mode_real_parts_json"][i]) if ok[j] else {} for j, i in enumerate(idx)]
        last, first, boundary, mode = math.nan, math.nan, math.nan, ""
        for j in range(len(idx) - 1):
            if stable[j] is True and stable[j + 1] is False:
                last, first = m[j], m[j + 1]
                boundary, mode = _boundary(m[j], m[j + 1], parts[j], parts[j + 1])
                break
        no_trim = next((m[j] for j in range(len(idx)) if not ok[j]), math.nan)
        rows["airspeed_m_per_s"].append(float(u))
        rows["altitude_m"].append(math.nan if h == "nan" else float(h))
        rows["last_stable_kg"].append(last)
        rows["first_unstable_kg"].append(first)
        rows["boundary_kg"].append(boundary)
        rows["boundary_mode"].append(mode)
        rows["first_without_trim_kg"].append(no_trim)
        rows["n_points"].append(len(idx))
    return _table(rows)


def monte_carlo_rice(table):
    t = _ok(table)
    c = _cols(t, (*VARIANT_COLUMNS, "output", "unit", "level_sigma", "level_si", "rms_fd_si", "n0_hz_fd",
                  "rms_sampled_si", "n0_hz_sampled",
                  "rms_td_si", "up_crossings", "down_crossings", "rice_expected", "sampled_expected", "peak_max_si",
                  "peak_min_si", "expected_peak_si", "counted_s", "seed"))
    if "output" not in c or not len(c["output"]):  # no case of the analysis succeeded
        return None
    rows = {k: [] for k in (*VARIANT_COLUMNS, "output", "unit", "level_sigma", "level_si", "n_seeds", "counted_s",
                            "rice_expected", "sampled_expected", "mean_up", "mean_down", "mean_count", "standard_error",
                            "poisson_standard_error", "difference_in_se", "sampled_difference_in_se", "rms_fd_si", "rms_sampled_si",
                            "n0_hz_fd", "n0_hz_sampled", "mean_rms_td_si",
                            "mean_peak_max_si", "mean_peak_min_si", "expected_peak_si")}
    for key, idx in _groups(c, (*VARIANT_COLUMNS, "output", "level_sigma")).items():
        idx = np.array(idx)
        n = idx.size
        both = 0.5 * (c["up_crossings"][idx] + c["down_crossings"][idx])
        se = float(np.std(both, ddof=1) / math.sqrt(n)) if n > 1 else math.nan
        rice = float(c["rice_expected"][idx[0]])
        for k, v in zip(VARIANT_COLUMNS, key):
            rows[k].append(v if k == "plant" else (math.nan if v == "nan" else float(v)))
        rows["output"].append(key[-2])
        rows["unit"].append(c["unit"][idx[0]])
        rows["level_sigma"].append(float(key[-1]))
        rows["level_si"].append(float(c["level_si"][idx[0]]))
        rows["n_seeds"].append(int(n))
        rows["counted_s"].append(float(c["counted_s"][idx[0]]))
        rows["rice_expected"].append(rice)
        sampled = float(c["sampled_expected"][idx[0]]) if "sampled_expected" in c else math.nan
        rows["sampled_expected"].append(sampled)
        rows["mean_up"].append(float(np.mean(c["up_crossings"][idx])))
        rows["mean_down"].append(float(np.mean(c["down_crossings"][idx])))
        rows["mean_count"].append(float(np.mean(both)))
        rows["standard_error"].append(se)
        # the mean of up and down counts over n seeds if crossings were independent events
        rows["poisson_standard_error"].append(math.sqrt(rice / (2 * n)))
        rows["difference_in_se"].append((float(np.mean(both)) - rice) / se if se > 0 else math.nan)
        rows["sampled_difference_in_se"].append((float(np.mean(both)) - sampled) / se if se > 0 else math.nan)
        for k in ("rms_fd_si", "rms_sampled_si", "n0_hz_fd", "n0_hz_sampled"):
            rows[k].append(float(c[k][idx[0]]))
        rows["mean_rms_td_si"].append(float(np.mean(c["rms_td_si"][idx])))
        rows["mean_peak_max_si"].append(float(np.mean(c["peak_max_si"][idx])))
        rows["mean_peak_min_si"].append(float(np.mean(c["peak_min_si"][idx])))
        rows["expected_peak_si"].append(float(c["expected_peak_si"][idx[0]]))
    return _table(rows)


def controller_battery_summary(table):
    ok = _ok(table)
    if ok.num_rows == 0:
        return None
    keys = ("case_index", "scenario", "gust_model", "center_pod_mass_kg", "airspeed_m_per_s")
    c = _cols(ok, (*keys, "output", "kind", "unit", "rms_open_si", "rms_closed_si", "rms_reduction", "peak_open_si",
                   "peak_closed_si", "peak_reduction", "rate_rms_closed_si_per_s", "open_closed_max_difference_si",
                   "lockstep_timeouts_open", "lockstep_timeouts_closed", "simulated_s"))
    rows = {k: [] for k in (*keys, "output", "unit", "rms_open_si", "rms_closed_si", "rms_reduction", "peak_open_si",
                            "peak_closed_si", "peak_reduction", "flap_rms_closed_rad", "flap_surface",
                            "flap_rate_rms_closed_rad_per_s", "gust_open_closed_max_difference_m_per_s",
                            "lockstep_timeouts_open", "lockstep_timeouts_closed", "simulated_s")}
    for _, idx in _groups({"case_index": c["case_index"]}, ("case_index",)).items():
        surfaces = [i for i in idx if c["kind"][i] == "surface"]
        gust = [i for i in idx if c["kind"][i] == "gust"]
        flap = max(surfaces, key=lambda i: c["rms_closed_si"][i]) if surfaces else None
        for i in (i for i in idx if c["kind"][i] == "load"):
            for k in keys:
                rows[k].append(_key(c[k][i]))
            for k in ("output", "unit", "rms_open_si", "rms_closed_si", "rms_reduction", "peak_open_si",
                      "peak_closed_si", "peak_reduction", "lockstep_timeouts_open", "lockstep_timeouts_closed",
                      "simulated_s"):
                rows[k].append(_key(c[k][i]))
            rows["flap_surface"].append(str(c["output"][flap]) if flap is not None else "")
            rows["flap_rms_closed_rad"].append(float(c["rms_closed_si"][flap]) if flap is not None else math.nan)
            rows["flap_rate_rms_closed_rad_per_s"].append(float(c["rate_rms_closed_si_per_s"][flap])
                                                          if flap is not None else math.nan)
            rows["gust_open_closed_max_difference_m_per_s"].append(
                float(c["open_closed_max_difference_si"][gust[0]]) if gust else math.nan)
    return _table(rows)


#: summary table name -> (analysis, function)
SUMMARIES = {"design_loads_envelope": ("design_loads", design_loads_envelope),
             "discrete_gust_envelope": ("discrete_gust", discrete_gust_envelope),
             "envelope_boundary": ("envelope", envelope_boundary),
             "monte_carlo_rice": ("monte_carlo", monte_carlo_rice),
             "controller_battery_summary": ("controller_battery", controller_battery_summary)}


def summaries(tables):
    """{summary name: table} of the analyses in ``tables``."""
    out = {}
    for name, (analysis, fn) in SUMMARIES.items():
        if analysis in tables:
            t = fn(tables[analysis])
            if t is not None:
                out[name] = t
    return out


def write_summaries(store, tables):
    out = summaries(tables)
    for name, t in out.items():
        store.write_derived(name, t, SUMMARIES[name][0])
    return out
