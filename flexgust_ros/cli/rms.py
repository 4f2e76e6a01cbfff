"""``flexgust rms``: RMS gust response from the command line (Patil & Taylor Table 2, Figs. 2-4;
docs/cli.md#flexgust-rms).

This module checks the arguments, calls the numerics of :mod:`flexgust_ros.analysis.gust_tables`
and turns the result into a report, a JSON document, an ``.npz`` of PSDs (``--psd``) and figures
(``--png``, :mod:`flexgust_ros.cli.figures`).

Without ``--gust-model`` the paper's whole Table 2 is computed: the three spanwise models at
L = 2500 and 500 ft (or at ``--length-scale-ft`` only) and the gust on strip 25 at 2500 ft (on the
paper's 30-strip mesh; the paper's discrete and strip values are shown for that mesh only), side by
side with the paper's values (lb-ft and N m; the paper's values are for sigma_w = 1 ft/s and are
scaled by ``--sigma-fps``).  With ``--gust-model`` one case is computed (L default 2500 ft).

``--psd FILE`` writes a NumPy ``.npz`` (compressed) with the keys

=================  ====================  ================================================
key                shape                 content
=================  ====================  ================================================
omega_radps        (n_w,)                [rad/s] frequency grid shared by every case
output_names       (n_y,)                output names ('M2@16r', ...)
units_si           (n_y,)                SI unit of each output ('N m', 'N', 'm/s')
units_us           (n_y,)                the paper's unit ('lb-ft', 'lb', 'ft/s')
psd_si             (n_c, n_w, n_y)       one-sided PSD [unit_si^2/(rad/s)], int phi d omega = sigma^2
psd_us             (n_c, n_w, n_y)       the same in [unit_us^2/(rad/s)]
psd_units_si       (n_y,)                e.g. '(N m)^2/(rad/s)'
psd_units_us       (n_y,)                e.g. '(lb-ft)^2/(rad/s)'
rms_si, rms_us     (n_c, n_y)            RMS of each output per case
n0_radps           (n_c, n_y)            characteristic frequency N0 (eq. 50) [rad/s]
gust_models        (n_c,)                'non_uniform', 'uniform', 'discrete', 'strip:N'
length_scale_ft    (n_c,)                [ft] L of each case (length_scale_m in m)
sigma_fps          ()                    [ft/s] gust RMS (sigma_mps in m/s)
projection         ()                    'normal' or 'vertical'
description        ()                    this table as text
=================  ====================  ================================================

Outputs are the ``--output`` only, or with ``--spanwise`` also every point of the M2, F3, M1,
vz and V3 distributions.  Integrating ``psd_si`` over ``omega_radps`` (trapezoid, plus
psd[0] * omega[0] for the flat band below the grid) gives ``rms_si ** 2``.
"""

from __future__ import annotations

import numpy as np

from ..analysis.gust_models import GustModel
from ..units import FT_M, LBM_KG, unit_key, us_unit
from .common import add_center_pod_option, add_common_options, aircraft_from_args
from .validate import positive, writable_directory, writable_file

NAME = "rms"
HELP = "RMS gust response: the paper's Table 2, spanwise RMS (Fig. 4), PSD files and figures"

_NPZ_DESCRIPTION = __doc__[__doc__.index("=================  ="):__doc__.index("Outputs are")].strip()


def add_parser(sub):
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    add_common_options(p)
    add_center_pod_option(p)
    p.add_argument("--length-scale-ft", type=float, metavar="L",
                   help="turbulence length scale [ft] (default: Table 2's 2500 and 500; one case: 2500)")
    p.add_argument("--sigma-fps", type=float, default=1.0, metavar="S", help="gust RMS [ft/s] (default 1)")
    p.add_argument("--gust-model", metavar="MODEL",
                   help=f"{', '.join(m.value for m in GustModel if m is not GustModel.STRIP)} or "
                        f"{GustModel.STRIP.value}:N (default: the whole Table 2)")
    p.add_argument("--output", default="midspan_bending_moment", metavar="NAME",
                   help="output, e.g. M2@16r, F3@10l, vz@31 or an alias (default midspan_bending_moment)")
    p.add_argument("--projection", choices=("normal", "vertical"), default="vertical",
                   help="a vertical gust projected on each strip's normal (default: the physical model) or a "
                        "unit gust normal to every strip (the paper's literal reading)")
    p.add_argument("--spanwise", action="store_true", help="also RMS of M2, F3, M1, vz and V3 along the span")
    p.add_argument("--psd", metavar="FILE", help="write the PSDs to an .npz file")
    p.add_argument("--png", metavar="DIR", help="write figures (PNG) into DIR")
    return p


def _quantity_keys(unit):
    unit_us, factor = us_unit(unit)
    return unit_key(unit), unit_key(unit_us), factor


def run(args):
    """Run ``flexgust rms``: the JSON document with ``--json``, else prints the report and returns None."""
    from ..analysis.frequency import GustProjection
    from ..analysis.gust_tables import (FIG4_QUANTITIES, PAPER_N_STRIPS, PAPER_STRIP, PAPER_STRIP_LENGTH_SCALE_FT,
                                        paper_table2)
    from ..analysis.linearize import linearize
    from ..analysis.modes import modal_analysis
    from ..analysis.spectra import GustSpec
    from ..analysis.trim import solve_trim

    sigma_fps = positive(args.sigma_fps, "--sigma-fps")
    L_ft = None if args.length_scale_ft is None else positive(args.length_scale_ft, "--length-scale-ft")
    psd_path = None if args.psd is None else writable_file(args.psd, "--psd")
    png_dir = None if args.png is None else writable_directory(args.png, "--png")
    projection = GustProjection(args.projection)
    aircraft = aircraft_from_args(args, args.center_pod_lb)
    n_strips = aircraft.structure.n_elements
    spec = None if args.gust_model is None else GustSpec.parse(args.gust_model, n_strips)

    tr = solve_trim(aircraft)
    lin = linearize(tr)
    ma = modal_analysis(lin)
    sigma = sigma_fps * FT_M
    spanwise = FIG4_QUANTITIES if args.spanwise else ()
    if spec is None:
        lengths = [L_ft * FT_M] if L_ft is not None else None
        strip = PAPER_STRIP if n_strips == PAPER_N_STRIPS else None  # the paper's strip 25 exists on its mesh only
        strip_L = (L_ft if L_ft is not None else PAPER_STRIP_LENGTH_SCALE_FT) * FT_M
        table = paper_table2(lin, ma, output=args.output, sigma_mps=sigma, length_scales_m=lengths, strip=strip,
                             strip_length_scale_m=strip_L, projection=projection, spanwise=spanwise)
    else:
        L = (L_ft if L_ft is not None else PAPER_STRIP_LENGTH_SCALE_FT) * FT_M
        is_strip = spec.model is GustModel.STRIP
        table = paper_table2(lin, ma, output=args.output, sigma_mps=sigma, length_scales_m=[L],
                             models=() if is_strip else (str(spec),), strip=spec.strip if is_strip else None,
                             strip_length_scale_m=L, projection=projection, spanwise=spanwise)
    doc = _document(tr, table, sigma_fps, projection, table_mode=spec is None)
    if psd_path is not None:
        doc["psd_file"] = str(_write_psd(psd_path, table, sigma_fps))
    if png_dir is not None:
        doc["figures"] = [str(p) for p in _write_figures(png_dir, lin, ma, table, projection, sigma)]
    if args.json:
        return doc
    _print(doc, table)
    return None


# ---------------------------------------------------------------------------------------------
# JSON document
# ---------------------------------------------------------------------------------------------


def _document(tr, table, sigma_fps, projection, table_mode):
    a = tr.aircraft
    k_si, k_us, f = _quantity_keys(table.unit)
    cases = []
    for e in table.entries:
        paper = e.paper_us
        cases.append({
            "gust_model": e.gust_model,
            "length_scale_ft": e.length_scale_ft,
            "length_scale_m": e.length_scale_m,
            f"rms_{k_us}": e.rms_us,
            f"rms_{k_si}": e.rms,
            f"paper_rms_{k_us}": paper,
            f"paper_rms_{k_si}": None if paper is None else paper / f,
            "difference_percent": e.difference_percent,
            f"intensity_{k_us}_per_ft_per_s": e.rms_us / sigma_fps,
            f"intensity_{k_si}_per_m_per_s": e.intensity,
            "n0_rad_per_s": e.n0_radps,
            "n0_hz": e.n0_hz,
            "grid_change_relative": e.grid_change,
        })
    w = table.omega_radps
    doc = {
        "aircraft": a.name,
        "center_pod_lb": a.center_pod_mass_kg / LBM_KG,
        "center_pod_kg": a.center_pod_mass_kg,
        "airspeed_ft_per_s": a.flight.airspeed_m_per_s / FT_M,
        "sigma_ft_per_s": sigma_fps,
        "sigma_m_per_s": sigma_fps * FT_M,
        "projection": projection.value,
        "output": table.output,
        "output_unit_si": table.unit,
        "output_unit_us": table.unit_us,
        "paper_table2": table_mode,
        "paper_values_note": ("paper values: Patil & Taylor Table 2 (strip 25: text of Sec. III.A), for a unit "
                              "gust RMS of 1 ft/s, scaled by sigma" if table.paper_comparable else
                              "the paper gives values for the midspan bending moment only"),
        "cases": cases,
        "orderings": [{"statement": o.statement, "source": o.source, "holds": o.holds,
                       f"ours_{k_us}": list(o.ours_us), f"paper_{k_us}": list(o.paper_us) or None}
                      for o in table.orderings()] if table_mode and table.paper_comparable else [],
        "grid": {"n_frequencies": int(w.size), "omega_min_rad_per_s": float(w[0]),
                 "omega_max_rad_per_s": float(w[-1]), "refinement": 2,
                 "max_grid_change_relative": table.max_grid_change},
    }
    if table.spanwise:
        doc["spanwise"] = {}
        for q, d in table.spanwise.items():
            q_si, q_us, qf = _quantity_keys(d.unit)
            doc["spanwise"][q] = {
                "unit_si": d.unit, "unit_us": d.unit_us, "names": list(d.names),
                "station_from_left_tip_ft": d.station_ft.tolist(),
                "station_from_left_tip_m": d.station_m.tolist(),
                "cases": [{"gust_model": str(c.spec), "length_scale_ft": c.length_scale_m / FT_M,
                           f"rms_{q_us}": (d.rms[i] * qf).tolist(), f"rms_{q_si}": d.rms[i].tolist()}
                          for i, c in enumerate(d.cases)],
            }
    return doc


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------


def _write_psd(path, table, sigma_fps):
    stats = table.statistics
    names = list(stats[0].names)
    units = list(stats[0].units)
    us = [us_unit(u) for u in units]
    factor = np.array([f for _, f in us])
    psd = np.stack([s.psd for s in stats])
    rms = np.stack([s.rms for s in stats])
    np.savez_compressed(
        path,
        omega_radps=stats[0].omega_radps,
        output_names=np.array(names), units_si=np.array(units), units_us=np.array([u for u, _ in us]),
        psd_si=psd, psd_us=psd * factor[None, None, :] ** 2,
        psd_units_si=np.array([f"({u})^2/(rad/s)" for u in units]),
        psd_units_us=np.array([f"({u})^2/(rad/s)" for u, _ in us]),
        rms_si=rms, rms_us=rms * factor[None, :], n0_radps=np.stack([s.n0_radps for s in stats]),
        gust_models=np.array([str(c.spec) for c in table.cases]),
        length_scale_ft=np.array([c.length_scale_m / FT_M for c in table.cases]),
        length_scale_m=np.array([c.length_scale_m for c in table.cases]),
        sigma_fps=np.array(sigma_fps), sigma_mps=np.array(sigma_fps * FT_M),
        projection=np.array(table.projection.value), description=np.array(_NPZ_DESCRIPTION))
    # savez appends .npz to a name without it
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def _safe(name):
    return name.replace("@", "_")


def _write_figures(directory, lin, ma, table, projection, sigma):
    from ..analysis.gust_tables import coherence_curves, strip_sweep, strip_transfer
    from . import figures

    directory.mkdir(parents=True, exist_ok=True)
    written = []
    labels = [f"{figures.model_label(e.gust_model)}, L = {e.length_scale_ft:g} ft" for e in table.entries]
    written.append(figures.plot_psd(table.statistics, labels, table.output, table.unit,
                                    directory / f"psd_{_safe(table.output)}.png"))
    strips = [(i, e) for i, e in enumerate(table.entries) if e.gust_model.startswith("strip")]
    for i, e in strips:
        st = table.statistics[i]
        tf = strip_transfer(lin, ma, output=table.output, strip=int(e.gust_model.split(":")[1]), sigma_mps=sigma,
                            length_scale_m=e.length_scale_m, projection=projection)
        written.append(figures.plot_strip_response(
            tf, st.omega_radps, st.psd[:, st.names.index(table.output)],
            directory / f"fig2_strip{tf.strip}_{_safe(table.output)}.png", length_scale_ft=e.length_scale_ft))
    models = [e for e in table.entries if not e.gust_model.startswith("strip")]
    if len(models) > 1:
        L = models[0].length_scale_m
        sweep = strip_sweep(lin, ma, output=table.output, sigma_mps=sigma, length_scale_m=L, projection=projection)
        w = np.linspace(0.0, 10.0, 501)
        seps = (0, 5, 10, 15, 20, 25)
        eta, gamma = coherence_curves(lin, w, length_scale_m=L, separations_strips=seps)
        labels = ["auto"] + [f"{k} strips apart ({e / FT_M:.0f} ft)" for k, e in zip(seps[1:], eta[1:])]
        written.append(figures.plot_whole_aircraft(
            sweep, table, directory / f"fig3_whole_aircraft_{_safe(table.output)}.png",
            coherence=(eta, gamma, w, labels), length_scale_ft=L / FT_M))
    if table.spanwise:
        L_ft = table.entries[0].length_scale_ft
        written.append(figures.plot_spanwise(table.spanwise, directory / "fig4_spanwise_rms.png",
                                             length_scale_ft=L_ft))
    return written


# ---------------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------------


def _num(x, nd=1, width=8):
    return f"{'-':>{width}}" if x is None else f"{x:{width}.{nd}f}"


def _print(doc, table):
    k_si, k_us, _ = _quantity_keys(table.unit)
    u_si, u_us = table.unit, table.unit_us
    title = "Patil & Taylor Table 2" if doc["paper_table2"] else "Gust response"
    print(f"{title}: RMS of {table.output} for sigma_w = {doc['sigma_ft_per_s']:g} ft/s "
          f"({doc['sigma_m_per_s']:.4g} m/s); {doc['aircraft']}, centre pod {doc['center_pod_lb']:.1f} lb, "
          f"{doc['airspeed_ft_per_s']:.1f} ft/s, gust projection {doc['projection']}")
    hdr = (f"  {'gust model':<12} {'L [ft]':>7} {'ours':>9} {'paper':>9} {'diff':>7}  {'ours':>9} {'paper':>9}"
           f"  {'N0':>7} {'N0':>7}  {'grid':>8}")
    units = (f"  {'':<12} {'':>7} {'[' + u_us + ']':>9} {'[' + u_us + ']':>9} {'[%]':>7}  {'[' + u_si + ']':>9}"
             f" {'[' + u_si + ']':>9}  {'[rad/s]':>7} {'[Hz]':>7}  {'change':>8}")
    print(hdr)
    print(units)
    for c in doc["cases"]:
        d = c["difference_percent"]
        g = c["grid_change_relative"]
        print(f"  {c['gust_model']:<12} {c['length_scale_ft']:7.0f} {c[f'rms_{k_us}']:9.4g} "
              f"{_num(c[f'paper_rms_{k_us}'], 0, 9)} {_num(d, 1, 7)}  {c[f'rms_{k_si}']:9.4g} "
              f"{_num(c[f'paper_rms_{k_si}'], 0, 9)}  {c['n0_rad_per_s']:7.3f} {c['n0_hz']:7.4f}  "
              f"{'-' if g is None else f'{g:8.1e}'}")
    if not table.paper_comparable:
        print("  (the paper gives values for the midspan bending moment only)")
    if doc["orderings"]:
        print("orderings stated by the paper:")
        for o in doc["orderings"]:
            ours = " vs ".join(f"{v:.4g}" for v in o[f"ours_{k_us}"])
            paper = o[f"paper_{k_us}"]
            ptxt = f"; paper {' vs '.join(f'{v:g}' for v in paper)}" if paper and table.paper_comparable else ""
            print(f"  [{'holds' if o['holds'] else 'FAILS'}] {o['statement']}: ours {ours} {u_us}{ptxt}  ({o['source']})")
    g = doc["grid"]
    print(f"grid: {g['n_frequencies']} frequencies {g['omega_min_rad_per_s']:g}..{g['omega_max_rad_per_s']:g} rad/s; "
          f"largest RMS change on a 2x refined grid {g['max_grid_change_relative']:.1e}")
    if table.spanwise:
        _print_spanwise(table)
    if "psd_file" in doc:
        print(f"PSDs written to {doc['psd_file']}")
    for p in doc.get("figures", []):
        print(f"figure: {p}")


def _print_spanwise(table):
    """One block per case: node, station, both sides of each load, v_z at the node."""
    sw = table.spanwise
    loads = [q for q in sw if sw[q].unit != "m/s"]
    vels = [q for q in sw if sw[q].unit == "m/s"]
    for i, c in enumerate(next(iter(sw.values())).cases):
        print(f"\nspanwise RMS, {c.spec}, L = {c.length_scale_m / FT_M:g} ft "
              "(station from the left tip; loads left|right of each node)")
        head = f"  {'node':>4} {'station [ft]':>12}"
        for q in loads:
            head += f"  {q + ' [' + sw[q].unit_us + ']':>21}"
        for q in vels:
            head += f"  {q + ' [' + sw[q].unit_us + ']':>12}"
        print(head)
        node_of = {}
        for q in loads:
            for j, name in enumerate(sw[q].names):
                node = int(name.split("@")[1][:-1])
                node_of.setdefault(node, sw[q].station_ft[j])
        for q in vels:
            for j, name in enumerate(sw[q].names):
                node_of.setdefault(int(name.split("@")[1]), sw[q].station_ft[j])
        for node in sorted(node_of):
            line = f"  {node:4d} {node_of[node]:12.1f}"
            for q in loads:
                d = sw[q]
                f = d.rms_us[i]
                left = d.names.index(f"{q}@{node}l") if f"{q}@{node}l" in d.names else None
                right = d.names.index(f"{q}@{node}r") if f"{q}@{node}r" in d.names else None
                lt = "-" if left is None else f"{f[left]:.4g}"
                rt = "-" if right is None else f"{f[right]:.4g}"
                line += f"  {lt:>10}|{rt:<10}"
            for q in vels:
                d = sw[q]
                name = f"{q}@{node}"
                line += f"  {d.rms_us[i][d.names.index(name)]:12.4g}" if name in d.names else f"  {'-':>12}"
            print(line)
