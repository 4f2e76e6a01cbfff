"""Figures of a campaign's tables and the markdown report that links them (matplotlib, Agg).

=========================================  ======================================================
figure                                     from
=========================================  ======================================================
``design_loads_span_<variant>.png``        M2 design loads P_1g +- U_sigma A along the span per
                                           gust model, and the ratio non-uniform / uniform
``discrete_gust_peak_vs_gradient.png``     midspan M2 and F3 peak increments against H, per plant
                                           and direction
``discrete_gust_envelope_span.png``        the M2 load envelope along the span over every gradient
``monte_carlo_rice.png``                   mean level-crossing counts (+- 2 standard errors)
                                           against Rice's N(y) for each output
``envelope_stability.png``                 stable and unstable variants over centre-pod mass and
                                           airspeed, with the stability boundary
``controller_battery_reductions.png``      RMS and peak reduction (1 - closed / open) of every
                                           load output per battery scenario
=========================================  ======================================================

Figures need matplotlib (the ``figures`` extra); without it the report lists the tables only.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from ..units import FT_M, LBM_KG, us_unit


def _cols(table, *names):
    return [table.column(n).to_numpy(zero_copy_only=False) for n in names]


def _variant_label(m_kg, u_mps, h_m):
    text = f"{m_kg / LBM_KG:.0f} lb, {u_mps / FT_M:.1f} ft/s"
    return text if not np.isfinite(h_m) else f"{text}, {h_m:.0f} m"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path):
    """Lay out, write at the report's resolution and close ``fig``; its path."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def design_load_figures(table, directory, max_variants=4):
    plt = _plt()
    ok = table.filter(table.column("status").to_numpy(zero_copy_only=False) == "ok")
    if not ok.num_rows:
        return []
    m, u, h, q, model, st, dmax, dmin, trim, ratio = _cols(
        ok, "center_pod_mass_kg", "airspeed_m_per_s", "altitude_m", "quantity", "gust_model", "station_m",
        "design_max_si", "design_min_si", "trim_si", "ratio_to_uniform")
    hk = np.where(np.isnan(h), -1.0, h)  # NaN (the file's density) as a key that compares equal
    keys = list(dict.fromkeys(zip(m.tolist(), u.tolist(), hk.tolist())))[:max_variants]
    written = []
    for i, key in enumerate(keys):
        sel = (m == key[0]) & (u == key[1]) & (hk == key[2]) & (q == "M2")
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        order = None
        for g in dict.fromkeys(model[sel]):
            s = sel & (model == g)
            order = np.argsort(st[s], kind="stable")
            line, = a1.plot(st[s][order], dmax[s][order], label=f"{g}: 1 g + U_sigma A")
            a1.plot(st[s][order], dmin[s][order], color=line.get_color(), ls="--")
            if g != "uniform" and np.all(np.isfinite(ratio[s])):
                a2.plot(st[s][order], ratio[s][order], color=line.get_color(), label=f"{g} / uniform")
        s = sel & (model == model[sel][0])
        order = np.argsort(st[s], kind="stable")
        a1.plot(st[s][order], trim[s][order], color="k", lw=1, label="1 g trim")
        a1.set_ylabel("M2 [N m]")
        a1.set_title(f"Design loads along the span (CS-25.341(b) style), "
                     f"{_variant_label(key[0], key[1], math.nan if key[2] < 0 else key[2])}")
        a1.legend(fontsize=8)
        a2.set_xlabel("beam station from the left tip [m]")
        a2.set_ylabel("A ratio to the uniform gust [-]")
        a2.legend(fontsize=8)
        path = _save(plt, fig, directory / f"design_loads_span_{i}.png")
        written.append(path)
    return written


def discrete_gust_figures(table, envelope, directory):
    plt = _plt()
    written = []
    keep = np.isin(table.column("status").to_numpy(zero_copy_only=False), ["ok", "out_of_range"])
    t = table.filter(keep)
    if not t.num_rows:
        return written
    out, plant, hgrad, direction, inc, status, m, u = _cols(
        t, "output", "plant", "gradient_m", "direction", "peak_increment_si", "status", "center_pod_mass_kg",
        "airspeed_m_per_s")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    variant0 = (m[0], u[0])
    for ax, name, unit in zip(axes, ("M2@16r", "F3@16r"), ("N m", "N")):
        for p in dict.fromkeys(plant):
            for d in (1, -1):
                s = (out == name) & (plant == p) & (direction == d) & (m == variant0[0]) & (u == variant0[1])
                if not s.any():
                    continue
                order = np.argsort(hgrad[s])
                ax.plot(hgrad[s][order] / FT_M, inc[s][order], marker="o", ls="-" if d > 0 else "--",
                        label=f"{p}, {'up' if d > 0 else 'down'}")
                bad = s & (status == "out_of_range")
                if bad.any():
                    ax.plot(hgrad[bad] / FT_M, inc[bad], "x", color="red", ms=9)
        ax.set_xlabel("gradient H [ft]")
        ax.set_ylabel(f"peak increment of {name} [{unit}]")
        ax.legend(fontsize=8)
    fig.suptitle(f"Tuned 1-cos gusts, {_variant_label(variant0[0], variant0[1], math.nan)} "
                 "(x: stopped at the edge of the model's range)")
    path = _save(plt, fig, directory / "discrete_gust_peak_vs_gradient.png")
    written.append(path)
    if envelope is not None:
        q, st, mx, mn, tr, plant_e, me, ue = _cols(envelope, "quantity", "station_m", "max_si", "min_si", "trim_si",
                                                  "plant", "center_pod_mass_kg", "airspeed_m_per_s")
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for p in dict.fromkeys(plant_e):
            s = (q == "M2") & (plant_e == p) & (me == variant0[0]) & (ue == variant0[1])
            order = np.argsort(st[s], kind="stable")
            line, = ax.plot(st[s][order], mx[s][order], label=f"{p}: max over H and direction")
            ax.plot(st[s][order], mn[s][order], color=line.get_color(), ls="--", label=f"{p}: min")
            ax.plot(st[s][order], tr[s][order], color="k", lw=1)
        ax.set_xlabel("beam station from the left tip [m]")
        ax.set_ylabel("M2 [N m]")
        ax.set_title("1-cos load envelope along the span (black: 1 g trim)")
        ax.legend(fontsize=8)
        path = _save(plt, fig, directory / "discrete_gust_envelope_span.png")
        written.append(path)
    return written


def monte_carlo_figure(rice, directory):
    plt = _plt()
    out, k, mean, se, expected, sampled = _cols(rice, "output", "level_sigma", "mean_count", "standard_error",
                                                "rice_expected", "sampled_expected")
    names = list(dict.fromkeys(out))
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4), squeeze=False)
    for ax, name in zip(axes[0], names):
        s = out == name
        kk = np.linspace(0, max(k[s].max(), 0.1), 100)
        n0t = expected[s][np.argmin(k[s])] / math.exp(-0.5 * k[s].min() ** 2)
        ax.semilogy(kk, n0t * np.exp(-0.5 * kk ** 2), "k-", label="Rice N0 T exp(-y^2/2 sigma^2)")
        if np.any(np.isfinite(sampled[s])):
            ax.semilogy(k[s], sampled[s], "kx", label="the same for the sequence sampled at dt")
        ax.errorbar(k[s], np.maximum(mean[s], 1e-3), yerr=2 * np.nan_to_num(se[s]), fmt="o", capsize=3,
                    label="time domain, mean of seeds +- 2 SE")
        ax.set_xlabel("level y / sigma_y (frequency domain)")
        ax.set_ylabel("crossings per record")
        ax.set_title(name)
        ax.legend(fontsize=7)
    path = _save(plt, fig, directory / "monte_carlo_rice.png")
    return [path]


def envelope_figure(table, boundary, directory):
    plt = _plt()
    m, u, status = _cols(table, "center_pod_mass_kg", "airspeed_m_per_s", "status")
    # no column of the analysis's values when no variant could be trimmed: all are marked "no trim"
    stable = _cols(table, "stable")[0] if "stable" in table.column_names else [None] * table.num_rows
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ok = status == "ok"
    st = np.array([bool(x) if x is not None else False for x in stable])
    ax.plot(m[ok & st] / LBM_KG, u[ok & st] / FT_M, "o", color="tab:green", label="stable")
    ax.plot(m[ok & ~st] / LBM_KG, u[ok & ~st] / FT_M, "s", color="tab:red", label="unstable")
    if (~ok).any():
        ax.plot(m[~ok] / LBM_KG, u[~ok] / FT_M, "x", color="k", label="no trim")
    if boundary is not None:
        bu, bm = _cols(boundary, "airspeed_m_per_s", "boundary_kg")
        good = np.isfinite(bm)
        if good.any():
            order = np.argsort(bu[good])
            ax.plot(bm[good][order] / LBM_KG, bu[good][order] / FT_M, "k-", label="stability boundary")
    ax.set_xlabel("centre pod [lb]")
    ax.set_ylabel("airspeed [ft/s]")
    ax.set_title("Trim and stability envelope")
    ax.legend(fontsize=8)
    path = _save(plt, fig, directory / "envelope_stability.png")
    return [path]


def battery_figure(summary, directory):
    plt = _plt()
    idx, scen, m, out, rr, pr = _cols(summary, "case_index", "scenario", "center_pod_mass_kg", "output",
                                      "rms_reduction", "peak_reduction")
    cases = list(dict.fromkeys(idx.tolist()))
    outputs = list(dict.fromkeys(out.tolist()))
    labels = [f"{scen[idx == c][0]}\n{m[idx == c][0] / LBM_KG:.0f} lb" for c in cases]
    fig, axes = plt.subplots(1, 2, figsize=(max(7.0, 1.6 * len(cases) + 3), 4.2), sharey=True)
    width = 0.8 / len(outputs)
    x = np.arange(len(cases))
    for ax, values, title in ((axes[0], rr, "RMS reduction"), (axes[1], pr, "peak reduction")):
        for j, name in enumerate(outputs):
            v = [100 * values[(idx == c) & (out == name)][0] for c in cases]
            ax.bar(x + (j - (len(outputs) - 1) / 2) * width, v, width, label=name)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(x, labels, fontsize=7)
        ax.set_title(f"{title}, 1 - closed / open loop")
    axes[0].set_ylabel("[%]")
    axes[1].legend(fontsize=7)
    path = _save(plt, fig, directory / "controller_battery_reductions.png")
    return [path]


def _battery_summary(summary):
    idx, scen, g, m, out, unit, ro, rc, rr, po, pc, pr, flap, fr, name, to, tc, gd, sim = _cols(
        summary, "case_index", "scenario", "gust_model", "center_pod_mass_kg", "output", "unit", "rms_open_si",
        "rms_closed_si", "rms_reduction", "peak_open_si", "peak_closed_si", "peak_reduction", "flap_rms_closed_rad",
        "flap_rate_rms_closed_rad_per_s", "flap_surface", "lockstep_timeouts_open", "lockstep_timeouts_closed",
        "gust_open_closed_max_difference_m_per_s", "simulated_s")
    lines = ["RMS and peak of the increment from the value at t = 0 (the trim), open and closed loop on the same "
             "seed; reduction = 1 - closed / open. Flap: the surface with the largest closed-loop RMS about its "
             "trim. Gust difference: the largest |open - closed| gust velocity of any strip and step (0: the same "
             "gust).", "",
             "| scenario | gust | centre pod [lb] | T [s] | output | RMS open | RMS closed | RMS reduction | peak open "
             "| peak closed | peak reduction | flap RMS [deg] | flap rate RMS [deg/s] | timeouts open/closed "
             "| gust difference [m/s] |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for i in range(len(idx)):
        lines.append(f"| {scen[i]} | {g[i]} | {m[i] / LBM_KG:.0f} | {sim[i]:g} | {out[i]} | {ro[i]:.1f} {unit[i]} | "
                     f"{rc[i]:.1f} {unit[i]} | {100 * rr[i]:.1f} % | {po[i]:.1f} | {pc[i]:.1f} | {100 * pr[i]:.1f} % | "
                     f"{math.degrees(flap[i]):.2f} ({name[i]}) | {math.degrees(fr[i]):.2f} | {to[i]}/{tc[i]} | "
                     f"{gd[i]:.3g} |")
    return lines


def _read(out, name):
    p = out / f"{name}.parquet"
    return pq.read_table(p) if p.exists() else None


def write_report(campaign, out, tables, *, figures=True, report=True):
    """Write the figures (``out/figures``) and ``out/report.md``; the paths written."""
    out = Path(out)
    fig_dir = out / "figures"
    written, figs, note = [], [], None
    if figures:
        try:
            _plt()
        except ImportError:
            note = "matplotlib is not installed (the 'figures' extra): no figures"
        else:
            fig_dir.mkdir(parents=True, exist_ok=True)
            if "design_loads" in tables:
                figs += design_load_figures(tables["design_loads"], fig_dir)
            if "discrete_gust" in tables:
                figs += discrete_gust_figures(tables["discrete_gust"], _read(out, "discrete_gust_envelope"), fig_dir)
            if "monte_carlo" in tables and _read(out, "monte_carlo_rice") is not None:
                figs += monte_carlo_figure(_read(out, "monte_carlo_rice"), fig_dir)
            if "envelope" in tables:
                figs += envelope_figure(tables["envelope"], _read(out, "envelope_boundary"), fig_dir)
            if "controller_battery" in tables and _read(out, "controller_battery_summary") is not None:
                figs += battery_figure(_read(out, "controller_battery_summary"), fig_dir)
    written += figs
    if report:
        path = out / "report.md"
        path.write_text(_markdown(campaign, out, tables, figs, note))
        written.append(path)
    return written


def _markdown(campaign, out, tables, figs, note):
    lines = [f"# Campaign {campaign.name}", "", f"Campaign file: `{campaign.source}`. Values in the tables are SI; "
             "each table's schema metadata `flexgust_campaign` holds the column units, the settings and the "
             "package versions.", "", "## Tables", "", "| table | rows | cases | failed |", "|---|---|---|---|"]
    for name, t in tables.items():
        status = t.column("status").to_numpy(zero_copy_only=False)
        ids = t.column("case_id").to_numpy(zero_copy_only=False)
        failed = len(set(ids[status != "ok"]))
        lines.append(f"| [`{name}.parquet`]({name}.parquet) | {t.num_rows} | {len(set(ids))} | {failed} |")
    for extra in ("design_loads_envelope", "discrete_gust_envelope", "envelope_boundary", "monte_carlo_rice",
                  "controller_battery_summary"):
        if (out / f"{extra}.parquet").exists():
            lines.append(f"| [`{extra}.parquet`]({extra}.parquet) | summary | | |")
    if "design_loads" in tables:
        lines += ["", "## Continuous-turbulence design loads", ""] + _design_summary(tables["design_loads"])
    if (out / "discrete_gust_envelope.parquet").exists():
        lines += ["", "## Tuned discrete gusts", ""] + _gust_summary(_read(out, "discrete_gust_envelope"))
    if (out / "envelope_boundary.parquet").exists():
        lines += ["", "## Stability boundary", ""] + _boundary_summary(_read(out, "envelope_boundary"))
    if "monte_carlo" in tables and (out / "monte_carlo_rice.parquet").exists():
        lines += ["", "## Level crossings against Rice's formula", ""] + _rice_summary(_read(out, "monte_carlo_rice"))
    if "controller_battery" in tables and (out / "controller_battery_summary.parquet").exists():
        lines += ["", "## Controller scenario battery", ""] + _battery_summary(_read(out, "controller_battery_summary"))
    lines += ["", "## Figures", ""]
    if note:
        lines.append(note)
    for f in figs:
        rel = f.relative_to(out)
        lines += [f"![{f.stem}]({rel})", ""]
    return "\n".join(lines) + "\n"


def _design_summary(table):
    ok = table.filter(table.column("status").to_numpy(zero_copy_only=False) == "ok")
    if not ok.num_rows:
        return ["No variant had a stable trim (see the error column)."]
    out, model, a, ratio = _cols(ok, "output", "gust_model", "intensity_si_per_m_per_s", "ratio_to_uniform")
    m, u = _cols(ok, "center_pod_mass_kg", "airspeed_m_per_s")
    lines = ["Midspan bending moment M2@16r, first variant (A in N m per m/s; lb-ft per ft/s):", "",
             "| gust model | A [N m/(m/s)] | A [lb-ft/(ft/s)] | ratio to uniform |", "|---|---|---|---|"]
    first = (m == m[0]) & (u == u[0]) & (out == "M2@16r")
    for g, ai, ri in zip(model[first], a[first], ratio[first]):
        lines.append(f"| {g} | {ai:.1f} | {ai * us_unit('N m')[1] * FT_M:.1f} | {ri:.2f} |")
    return lines


def _rice_summary(rice):
    out, k, mean, se, expected, z, sampled, zs = _cols(rice, "output", "level_sigma", "mean_count", "standard_error",
                                                       "rice_expected", "difference_in_se", "sampled_expected",
                                                       "sampled_difference_in_se")
    lines = ["Rice: N0 T exp(-y^2 / 2 sigma^2) of the continuous process; sampled: the expected count of the "
             "sequence sampled at dt (consecutive samples correlated by rho(dt)), which a record can show.", "",
             "| output | level [sigma] | mean count | standard error | Rice | difference [SE] | sampled | "
             "difference [SE] |", "|---|---|---|---|---|---|---|---|"]
    for row in zip(out, k, mean, se, expected, z, sampled, zs):
        lines.append(f"| {row[0]} | {row[1]:g} | {row[2]:.1f} | {row[3]:.2f} | {row[4]:.1f} | {row[5]:+.2f} | "
                     f"{row[6]:.1f} | {row[7]:+.2f} |")
    return lines


def _gust_summary(env):
    out, plant, m, u, mx, mn, tr, h, d, ok = _cols(env, "output", "plant", "center_pod_mass_kg", "airspeed_m_per_s",
                                                   "max_si", "min_si", "trim_si", "critical_gradient_m",
                                                   "critical_direction", "all_complete")
    lines = ["Midspan loads over every gradient and direction (the critical gradient gives the largest "
             "increment; 'no' under complete: a run stopped at the edge of the model's range):", "",
             "| centre pod [lb] | airspeed [ft/s] | plant | output | 1 g | max | min | critical H [ft] | direction "
             "| complete |", "|---|---|---|---|---|---|---|---|---|---|"]
    for i in np.flatnonzero(np.isin(out, ["M2@16r", "F3@16r"])):
        lines.append(f"| {m[i] / LBM_KG:.0f} | {u[i] / FT_M:.1f} | {plant[i]} | {out[i]} | {tr[i]:.1f} | {mx[i]:.1f} | "
                     f"{mn[i]:.1f} | {h[i] / FT_M:g} | {'up' if d[i] > 0 else 'down'} | {'yes' if ok[i] else 'no'} |")
    return lines


def _boundary_summary(b):
    u, h, last, first, kg, mode = _cols(b, "airspeed_m_per_s", "altitude_m", "last_stable_kg", "first_unstable_kg",
                                        "boundary_kg", "boundary_mode")
    lines = ["| airspeed [ft/s] | altitude [m] | last stable [lb] | first unstable [lb] | boundary [lb] | mode |",
             "|---|---|---|---|---|---|"]
    for row in zip(u, h, last, first, kg, mode):
        lines.append(f"| {row[0] / FT_M:.1f} | {'file' if np.isnan(row[1]) else f'{row[1]:.0f}'} | "
                     f"{row[2] / LBM_KG:.1f} | {row[3] / LBM_KG:.1f} | {row[4] / LBM_KG:.1f} | {row[5] or '-'} |")
    return lines
