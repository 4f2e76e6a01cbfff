"""Figures of the gust response in the paper's layout and units (Patil & Taylor, Figs. 2-5).

Presentation, so it lives in the command-line layer (``flexgust rms --png``; the validation report
uses it too): the numerics never import matplotlib.

Each function takes results of :mod:`flexgust_ros.analysis.gust_tables` (SI), draws them in the
paper's units (ft, lb, lb-ft, ft/s; frequency axis 0..10 rad/s) and writes one PNG.  matplotlib is
imported inside the functions (object-oriented API, Agg canvas: no display, no global pyplot
state), so the package imports without it; a missing matplotlib is an :class:`InputError`.
Response PSDs are drawn on a logarithmic axis (:data:`PSD_DECADES` below the peak): they peak
sharply below 0.5 rad/s, which the paper's linear (clipped) axes hide.

=================================  ===========================================================
function                           paper figure
=================================  ===========================================================
:func:`plot_strip_response`        Fig. 2(a)-(d): phi_g, |H_fg|^2, |H_xf|^2, PSD for one strip
:func:`plot_whole_aircraft`        Fig. 3(a)-(d): PSD per strip, RMS vs strip, coherence, PSD
                                   of the three spanwise models
:func:`plot_spanwise`              Fig. 4(a)-(d): spanwise RMS of M2, F3, M1, v_z
:func:`plot_payload`               Fig. 5: spanwise RMS bending moment for several payloads
:func:`plot_psd`                   a PSD of any output for the computed cases (``flexgust rms``)
=================================  ===========================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.gust_models import GustModel
from ..errors import InputError
from ..units import FT_M, LBF_N, us_unit

#: [rad/s] the paper's frequency axis
OMEGA_AXIS_RADPS = (0.0, 10.0)
_DPI = 110
_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:gray")
_MODEL_LABEL = {GustModel.NON_UNIFORM.value: "non-uniform gust (3-D)", GustModel.UNIFORM.value: "uniform gust (2-D)",
                GustModel.DISCRETE.value: "spanwise discrete gust"}
_QUANTITY_LABEL = {"M2": "RMS bending moment", "F3": "RMS shear force", "M1": "RMS twisting moment",
                   "vz": "RMS vertical velocity", "M3": "RMS chordwise bending moment"}


def _figure(nrows=1, ncols=1, size=(6.4, 4.2)):
    try:
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - depends on the installation
        raise InputError("figures need matplotlib: pip install 'flexgust_ros[figures]'") from None
    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI, metadata={"Software": None})
    return path


def model_label(text):
    """Legend text of a gust model ('strip:25' -> 'strip 25')."""
    return _MODEL_LABEL.get(text, text.replace(":", " "))


def _band(omega):
    return (omega >= OMEGA_AXIS_RADPS[0]) & (omega <= OMEGA_AXIS_RADPS[1])


#: PSD panels span this many decades below their peak (log axis: the response PSDs peak sharply
#: below 0.5 rad/s and would hide everything else on the paper's linear axis)
PSD_DECADES = 9


def _log_psd_axis(a):
    a.set_yscale("log")
    top = max((np.nanmax(line.get_ydata()) for line in a.get_lines()), default=1.0)
    a.set_ylim(top * 10.0 ** -PSD_DECADES, top * 3.0)


def plot_strip_response(transfer, omega_radps, psd, path, *, length_scale_ft=2500.0):
    """Fig. 2: the gust on one strip; (a) phi_g, (b) |H_fg|^2, (c) |H_xf|^2, (d) PSD of the output.

    Parameters
    ----------
    transfer : StripTransfer
    omega_radps, psd : ndarray
        [rad/s], [unit^2/(rad/s)] PSD of the output for the gust on that strip.
    path : path-like
    """
    unit_us, f = us_unit(transfer.unit)
    fig, ax = _figure(2, 2, (9.0, 6.6))
    w = transfer.omega_radps
    # (a) phi_g in (ft/s)^2 per rad/s
    ax[0, 0].plot(w, transfer.gust_psd / FT_M ** 2, color=_COLOURS[0])
    ax[0, 0].set_ylabel("φ_g (ft² s⁻² / rad s⁻¹)")
    ax[0, 0].set_title(f"(a) gust PSD (unit RMS, L = {length_scale_ft:g} ft)", fontsize=9)
    ax[0, 0].set_yscale("log")
    # (b) |H_fg|^2: (N/m per m/s)^2 -> (lb/ft per ft/s)^2 = lb^2 s^2 / ft^4
    hfg_us = FT_M ** 2 / LBF_N
    ax[0, 1].plot(w, transfer.gust_load_abs2 * hfg_us ** 2, color=_COLOURS[0])
    ax[0, 1].set_ylabel("|H_fg(ω)|² ((lb/ft)² / (ft/s)²)")
    ax[0, 1].set_title("(b) gust velocity → gust load per unit span", fontsize=9)
    # (c) |H_xf|^2 per unit distributed load (consistent with (b) per unit span, so that
    # (d) = (a) (b) (c)): (unit per N/m) -> (unit_us per lb/ft); right axis per total force on the strip
    per_load = f * LBF_N / FT_M
    ax[1, 0].plot(w, transfer.output_per_load_abs2 * per_load ** 2, color=_COLOURS[0])
    ax[1, 0].set_ylabel(f"|H_xf(ω)|² (({unit_us} per lb/ft)²)")
    ax[1, 0].set_title(f"(c) gust load on strip {transfer.strip} → {transfer.output}", fontsize=9)
    width_ft2 = (transfer.element_length_m / FT_M) ** 2
    sec = ax[1, 0].secondary_yaxis("right", functions=(lambda y: y / width_ft2, lambda y: y * width_ft2))
    sec.set_ylabel(f"per total force on the strip (({unit_us}/lb)²)", fontsize=8)
    # (d) output PSD
    b = _band(omega_radps)
    ax[1, 1].plot(omega_radps[b], psd[b] * f ** 2, color=_COLOURS[0])
    ax[1, 1].set_ylabel(f"φ_x ({unit_us}² / rad s⁻¹)")
    ax[1, 1].set_title(f"(d) PSD of {transfer.output}, gust on strip {transfer.strip}", fontsize=9)
    for a in ax.flat:
        a.set_xlim(*OMEGA_AXIS_RADPS)
        a.set_xlabel("ω (rad/s)")
        a.grid(alpha=0.3)
    ax[0, 1].set_ylim(bottom=0)
    ax[1, 0].set_ylim(bottom=0)
    _log_psd_axis(ax[1, 1])
    fig.suptitle(f"Gust on strip {transfer.strip} (cf. Patil & Taylor Fig. 2)", fontsize=10)
    return _save(fig, path)


def plot_whole_aircraft(sweep, table, path, *, coherence=None, psd_strips=(16, 20, 24, 27, 30),
                        length_scale_ft=2500.0):
    """Fig. 3: (a) PSD for gusts on single strips, (b) RMS vs strip, (c) coherence, (d) the three models.

    Parameters
    ----------
    sweep : StripSweep
    table : GustTable
        For (d): its cases at ``length_scale_ft`` (the output of ``table`` is plotted).
    coherence : (separations_m, gamma, omega_radps[, labels]), optional
        For (c), from :func:`~flexgust_ros.analysis.gust_tables.coherence_curves`.
    """
    unit_us, f = us_unit(sweep.unit)
    fig, ax = _figure(2, 2, (9.0, 6.6))
    w = sweep.omega_radps
    b = _band(w)
    for k, s in enumerate(psd_strips):
        i = int(np.flatnonzero(sweep.strips == s)[0])
        ax[0, 0].plot(w[b], sweep.psd[i, b] * f ** 2, color=_COLOURS[k % len(_COLOURS)], label=f"strip {s}")
    ax[0, 0].set_ylabel(f"φ_x ({unit_us}² / rad s⁻¹)")
    ax[0, 0].set_title(f"(a) PSD of {sweep.output}, gust on single strips", fontsize=9)
    ax[0, 0].legend(fontsize=7)
    ax[0, 1].plot(sweep.strips, sweep.rms * f, "o-", color=_COLOURS[0], ms=3)
    ax[0, 1].set_xlim(0, sweep.strips.max())
    ax[0, 1].set_xlabel("strip number")
    ax[0, 1].set_ylabel(f"σ_x ({unit_us})")
    ax[0, 1].set_title(f"(b) RMS of {sweep.output} against the gust strip", fontsize=9)
    ax[0, 1].set_ylim(bottom=0)
    if coherence is not None:
        eta, gamma, wc = coherence[:3]
        labels = coherence[3] if len(coherence) > 3 else [f"{e / FT_M:.0f} ft apart" for e in eta]
        for k, (g, label) in enumerate(zip(gamma, labels)):
            ax[1, 0].plot(wc, g, color=_COLOURS[k % len(_COLOURS)], label=label)
        ax[1, 0].set_ylabel("φ_ij / φ_ii (-)")
        ax[1, 0].set_title(f"(c) normalised cross-spectra (L = {length_scale_ft:g} ft)", fontsize=9)
        ax[1, 0].legend(fontsize=7)
    else:
        ax[1, 0].set_axis_off()
    for k, e in enumerate(table.entries):
        if e.gust_model.startswith("strip") or abs(e.length_scale_ft - length_scale_ft) > 1e-6:
            continue
        st = table.statistics[k]
        j = st.names.index(table.output)
        wt = st.omega_radps
        bt = _band(wt)
        ax[1, 1].plot(wt[bt], st.psd[bt, j] * f ** 2, color=_COLOURS[len(ax[1, 1].lines) % 7],
                      label=model_label(e.gust_model))
    ax[1, 1].set_ylabel(f"φ_x ({unit_us}² / rad s⁻¹)")
    ax[1, 1].set_title(f"(d) PSD of {table.output}, gust on the complete aircraft", fontsize=9)
    ax[1, 1].legend(fontsize=7)
    for a in (ax[0, 0], ax[1, 0], ax[1, 1]):
        a.set_xlim(*OMEGA_AXIS_RADPS)
        a.set_xlabel("ω (rad/s)")
    for a in ax.flat:
        a.grid(alpha=0.3)
    _log_psd_axis(ax[0, 0])
    _log_psd_axis(ax[1, 1])
    fig.suptitle(f"Gust on the whole aircraft, L = {length_scale_ft:g} ft (cf. Patil & Taylor Fig. 3)", fontsize=10)
    return _save(fig, path)


def _spanwise_rows(d, length_scale_ft):
    """Rows of a SpanwiseRMS drawn in Fig. 4: the spanwise models at L, or every case at L if none."""
    at_l = [i for i, c in enumerate(d.cases) if abs(c.length_scale_m / FT_M - length_scale_ft) <= 1e-6]
    models = [i for i in at_l if not str(d.cases[i].spec).startswith("strip")]
    return models or at_l


def plot_spanwise(spanwise, path, *, length_scale_ft=2500.0, quantities=("M2", "F3", "M1", "vz")):
    """Fig. 4: RMS of each quantity along the span (beam station from the left tip) for every model.

    When ``spanwise`` also holds ``V3`` (the body-frame vertical velocity), it is drawn dashed in the
    panel of ``vz``, the inertial one: the paper's Fig. 4(d) does not say which it shows.

    Parameters
    ----------
    spanwise : dict of str -> SpanwiseRMS
    length_scale_ft : float
        Cases at this L are drawn (single-strip cases only when there is nothing else).
    """
    quantities = [q for q in quantities if q in spanwise]
    fig, ax = _figure(2, 2, (9.0, 6.6))
    letters = "abcd"
    for k, (a, q) in enumerate(zip(ax.flat, quantities)):
        d = spanwise[q]
        unit_us, f = us_unit(d.unit)
        overlay = ((spanwise["V3"], "--", " (V3, body frame)"),) if q == "vz" and "V3" in spanwise else ()
        for dd, style, suffix in ((d, "-", " (vz, inertial)" if overlay else ""),) + overlay:
            for n, i in enumerate(_spanwise_rows(dd, length_scale_ft)):
                a.plot(dd.station_ft, dd.rms[i] * f, style, color=_COLOURS[n % len(_COLOURS)],
                       label=model_label(str(dd.cases[i].spec)) + suffix)
        a.set_xlim(0, d.station_ft.max())
        a.set_ylim(bottom=0)
        a.set_xlabel("spanwise distance from the left tip (ft)")
        a.set_ylabel(f"{_QUANTITY_LABEL.get(q, 'RMS ' + q)} ({unit_us})")
        a.set_title(f"({letters[k]}) {q}" + (" and V3" if overlay else ""), fontsize=9)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"Spanwise RMS response for a unit gust, L = {length_scale_ft:g} ft (cf. Patil & Taylor Fig. 4)",
                 fontsize=10)
    return _save(fig, path)


def plot_payload(curves, path, *, quantity="M2", title=None):
    """Fig. 5: spanwise RMS of ``quantity`` for several trims.

    Parameters
    ----------
    curves : sequence of (label, SpanwiseRMS, row)
        The label of each trim (e.g. 'payload = 250 lb'), its distribution and the case row drawn.
    """
    fig, ax = _figure(1, 1, (6.4, 4.2))
    a = ax[0, 0]
    unit_us = None
    for k, (label, d, row) in enumerate(curves):
        unit_us, f = us_unit(d.unit)
        a.plot(d.station_ft, d.rms[row] * f, color=_COLOURS[k % len(_COLOURS)], label=label)
    a.set_xlim(0, max(d.station_ft.max() for _, d, _ in curves))
    a.set_ylim(bottom=0)
    a.set_xlabel("spanwise distance from the left tip (ft)")
    a.set_ylabel(f"{_QUANTITY_LABEL.get(quantity, 'RMS ' + quantity)} ({unit_us})")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    a.set_title(title or "Effect of payload (trim), cf. Patil & Taylor Fig. 5", fontsize=10)
    return _save(fig, path)


def plot_psd(statistics, labels, output, unit, path, *, title=None):
    """PSD of ``output`` for several cases on the paper's 0..10 rad/s axis.

    Parameters
    ----------
    statistics : sequence of ResponseStatistics
    labels : sequence of str
    output, unit : str
        Output name (as in the statistics) and its SI unit.
    """
    unit_us, f = us_unit(unit)
    fig, ax = _figure(1, 1, (6.4, 4.2))
    a = ax[0, 0]
    for k, (s, label) in enumerate(zip(statistics, labels)):
        j = s.names.index(output)
        b = _band(s.omega_radps)
        a.plot(s.omega_radps[b], s.psd[b, j] * f ** 2, color=_COLOURS[k % len(_COLOURS)], label=label)
    a.set_xlim(*OMEGA_AXIS_RADPS)
    _log_psd_axis(a)
    a.set_xlabel("ω (rad/s)")
    a.set_ylabel(f"φ_x ({unit_us}² / rad s⁻¹)")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    a.set_title(title or f"PSD of {output}", fontsize=10)
    return _save(fig, path)
