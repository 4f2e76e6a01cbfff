"""The paper's gust-response tables and distributions: Table 2, Figs. 2-5 (Patil & Taylor, AIAA 2006-1638).

Numerics only: every function returns a frozen dataclass of SI arrays (with helpers for the
paper's US customary units) and never prints or writes files.  The command line
(``flexgust rms``), the figures (:mod:`flexgust_ros.cli.figures`) and the validation report use them.

=========================  ===================================================================
function                   paper
=========================  ===================================================================
:func:`paper_table2`       Table 2: RMS of the midspan bending moment for the non-uniform
                           (Houbolt-Sen), uniform and spanwise-discrete gust at L = 2500 and
                           500 ft, plus the gust on strip 25 only (Sec. III.A text); optionally the
                           spanwise distributions of Fig. 4 from the same frequency sweep
:func:`spanwise_rms`       Figs. 4-5: RMS of M2, F3, M1, v_z and V3 at every node side, against the
                           beam station from the left tip
:func:`strip_sweep`        Fig. 3(a)-(b): response to the gust on each strip alone
:func:`strip_transfer`     Fig. 2(a)-(c): gust PSD, |H_fg|^2 and |H_xf|^2 of one strip
:func:`coherence_curves`   Fig. 3(c): normalised Houbolt-Sen cross-spectra
=========================  ===================================================================

All cases of one call share one frequency grid and one evaluation of the response matrix
(:func:`~.frequency.response_statistics_many`), so adding outputs or cases costs little.

Units.  Inputs and stored results are SI: sigma in m/s, L in m, loads in N m and N, velocities in
m/s.  :func:`flexgust_ros.units.us_unit` gives the paper's unit and factor of any output unit (lb-ft, lb, ft/s).
The paper's Table 2 is for a unit gust RMS (1 ft/s), so its values are intensities
A = sigma_y / sigma_w in lb-ft per ft/s; :attr:`TableEntry.paper_us` scales them by the sigma of
the run (the response is linear in sigma).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..units import FT_M, us_unit
from .frequency import (
    DEFAULT_CUTOFF_RADPS, DEFAULT_PROJECTION, GustCase, GustProjection, gust_load_transfer, modal_response,
    response_statistics_many,
    strip_geometry)
from .linearize import LinearModel
from .modes import ModalAnalysis, modal_analysis
from .outputs import midspan_name, outputs, resolve, spanwise_names
from .spectra import GustModel, GustSpec, houbolt_sen_coherence, von_karman_psd

__all__ = [
    "FIG4_QUANTITIES", "PAPER_LENGTH_SCALES_FT", "PAPER_MODELS", "PAPER_N_STRIPS", "PAPER_SIGMA_MPS", "PAPER_STRIP",
    "PAPER_TABLE2_LB_FT", "GustTable", "Ordering", "SpanwiseRMS", "StripSweep", "StripTransfer",
    "TableEntry", "coherence_curves", "paper_cases", "paper_table2", "spanwise_rms", "strip_sweep", "strip_transfer",
]

#: [m/s] the paper's unit gust RMS, 1 ft/s
PAPER_SIGMA_MPS = FT_M
#: [ft] the two turbulence length scales of Table 2
PAPER_LENGTH_SCALES_FT = (2500.0, 500.0)
#: the three spanwise gust models of Table 2, in the paper's order
PAPER_MODELS = tuple(m.value for m in (GustModel.NON_UNIFORM, GustModel.UNIFORM, GustModel.DISCRETE))
#: [-] the strip of the single-strip case (Fig. 2 and the text of Sec. III.A), from the left tip
PAPER_STRIP = 25
#: [-] the paper's 30 strips: its spanwise-discrete and single-strip values hold for this mesh only
PAPER_N_STRIPS = 30
#: [ft] the single-strip case is quoted for L = 2500 ft only
PAPER_STRIP_LENGTH_SCALE_FT = 2500.0
#: [lb-ft per ft/s] Table 2 of the paper ("midspan bending moment RMS values (lb-ft) for unit gust
#: RMS"), keyed by (gust model, L [ft]); the strip-25 value (145) is from the text of Sec. III.A
PAPER_TABLE2_LB_FT = {
    ("non_uniform", 2500.0): 631.0, ("uniform", 2500.0): 142.0, ("discrete", 2500.0): 1753.0,
    ("non_uniform", 500.0): 1019.0, ("uniform", 500.0): 187.0, ("discrete", 500.0): 1374.0,
    ("strip:25", 2500.0): 145.0,
}
#: the quantities of Fig. 4: flatwise bending moment, shear force, twisting moment, vertical velocity;
#: Fig. 4(d)'s "vertical velocity" twice, inertial (vz) and body-frame (V3, the deformed frame's
#: velocity measure of the paper's intrinsic formulation), since the paper does not say which
FIG4_QUANTITIES = ("M2", "F3", "M1", "vz", "V3")

def _ft(length_m):
    return float(length_m) / FT_M


def _same_length(a_ft, b_ft):
    return abs(a_ft - b_ft) <= 1e-6 * max(abs(b_ft), 1.0)


def _label(spec: GustSpec):
    return str(spec)


# ---------------------------------------------------------------------------------------------
# Shared evaluation
# ---------------------------------------------------------------------------------------------


def _evaluate(lin, modes, names, cases, projection, check_grid, cutoff_radps):
    modes = modal_analysis(lin) if modes is None else modes
    resp = modal_response(lin, list(names), modes, cutoff_radps=cutoff_radps)
    stats = response_statistics_many(resp, lin, cases, projection=projection, check_grid=check_grid)
    return resp, stats


def _check_projection(projection):
    if not isinstance(projection, GustProjection):
        raise InputError(f"projection {projection!r}: expected a GustProjection "
                         f"({', '.join(p.value for p in GustProjection)})")


def _check_quantities(quantities, lin):
    out = []
    for q in quantities:
        names, station = spanwise_names(q, lin)  # raises InputError for an unknown quantity
        out.append((q, names, station))
    return out


# ---------------------------------------------------------------------------------------------
# Spanwise distributions (Figs. 4-5)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SpanwiseRMS:
    """RMS of one quantity at every node side along the span, for several gust cases.

    Attributes
    ----------
    quantity : str
        'M2', 'F3', 'M1', 'vz', ... (see :mod:`.outputs`).
    unit : str
        SI unit of the quantity.
    names : tuple of str
        Output names from the left tip to the right tip (two sides per interior node for loads).
    station_m : ndarray, shape (n_points,)
        [m] beam station of each point from the left tip (the paper's "spanwise distance").
    cases : tuple of GustCase
    rms : ndarray, shape (n_cases, n_points)
        [unit] RMS of each point for each case.
    """

    quantity: str
    unit: str
    names: tuple
    station_m: np.ndarray
    cases: tuple
    rms: np.ndarray

    @property
    def station_ft(self):
        """[ft] beam station from the left tip."""
        return self.station_m / FT_M

    @property
    def unit_us(self):
        return us_unit(self.unit)[0]

    @property
    def rms_us(self):
        """[paper's unit] RMS, shape (n_cases, n_points)."""
        return self.rms * us_unit(self.unit)[1]

    def index(self, gust_model, length_scale_ft):
        """Row of the case (gust model text, L in ft), or raise InputError."""
        for i, c in enumerate(self.cases):
            if _label(c.spec) == gust_model and _same_length(_ft(c.length_scale_m), length_scale_ft):
                return i
        raise InputError(f"no case {gust_model!r} at L = {length_scale_ft:g} ft in this distribution")

    def of(self, gust_model, length_scale_ft):
        """[unit] RMS along the span of one case."""
        return self.rms[self.index(gust_model, length_scale_ft)]


def _spanwise_from(stats, cases, units_by_name, quantities):
    result = {}
    for q, names, station in quantities:
        rms = np.array([[s[n] for n in names] for s in stats])
        result[q] = SpanwiseRMS(quantity=q, unit=units_by_name[names[0]], names=tuple(names),
                                station_m=np.asarray(station, float), cases=tuple(cases), rms=rms)
    return result


def spanwise_rms(lin: LinearModel, modes: ModalAnalysis | None = None, cases=(), quantities=FIG4_QUANTITIES, *,
                 projection=DEFAULT_PROJECTION, check_grid=False,
                 cutoff_radps=DEFAULT_CUTOFF_RADPS) -> dict:
    """RMS distributions along the span (paper Fig. 4; Fig. 5 for other trims).

    Parameters
    ----------
    lin : LinearModel
    modes : ModalAnalysis, optional
        Modal analysis of ``lin`` (computed when omitted).
    cases : sequence of GustCase
    quantities : sequence of str
        Load components ('M1'..'M3', 'F1'..'F3', at both sides of every interior node) or velocities
        ('vz', 'V1'.., 'W1'.., at every node).
    projection : GustProjection
    check_grid : bool
        Also integrate on a 2x refined grid (see :func:`~.frequency.response_statistics_many`).

    Returns
    -------
    dict of str -> SpanwiseRMS

    Raises
    ------
    InputError
        Unknown quantity, no cases, bad case.
    UnstableTrimError
        The trim of ``lin`` is unstable.
    """
    cases = list(cases)
    if not cases:
        raise InputError("spanwise_rms: expected at least one GustCase")
    _check_projection(projection)
    qs = _check_quantities(quantities, lin)
    names = [n for _, ns, _ in qs for n in ns]
    resp, stats = _evaluate(lin, modes, names, cases, projection, check_grid, cutoff_radps)
    units = dict(zip(resp.outputs.names, resp.outputs.units))
    return _spanwise_from(stats, cases, units, qs)


# ---------------------------------------------------------------------------------------------
# Table 2
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TableEntry:
    """One cell of Table 2 for one output.

    Attributes
    ----------
    gust_model : str
        'non_uniform', 'uniform', 'discrete' or 'strip:N'.
    length_scale_m : float
        [m] L.
    rms : float
        [SI unit of the output] sigma_y.
    rms_us : float
        [paper's unit] sigma_y.
    paper_us : float or None
        [paper's unit] the paper's value scaled to the run's sigma (None when the paper has none).
    intensity : float
        [SI unit per m/s] A = sigma_y / sigma_w (eq. 48).
    n0_radps, n0_hz : float
        Characteristic frequency N0 (eq. 50) in rad/s, and N0 / 2 pi in Hz.
    grid_change : float or None
        [-] relative change of the RMS on a 2x refined grid (None if not checked).
    """

    gust_model: str
    length_scale_m: float
    rms: float
    rms_us: float
    paper_us: float | None
    intensity: float
    n0_radps: float
    n0_hz: float
    grid_change: float | None

    @property
    def length_scale_ft(self):
        return _ft(self.length_scale_m)

    @property
    def difference_percent(self):
        """[%] (ours - paper) / paper, None without a paper value."""
        if self.paper_us is None:
            return None
        return 100.0 * (self.rms_us - self.paper_us) / self.paper_us


@dataclass(frozen=True)
class Ordering:
    """A qualitative statement about Table 2 and whether our values satisfy it.

    Attributes
    ----------
    statement : str
    source : str
        Where the paper makes it ('text' of Sec. III.A or 'Table 2').
    holds : bool
        True when our values satisfy it.
    ours_us, paper_us : tuple of float
        The values compared, in the paper's unit, in the order of the statement.
    """

    statement: str
    source: str
    holds: bool
    ours_us: tuple
    paper_us: tuple


@dataclass(frozen=True)
class GustTable:
    """Table 2 for one output and its frequency sweep.

    Attributes
    ----------
    output : str
        Canonical output name (e.g. 'M2@16r').
    unit, unit_us : str
        SI and paper's unit of the output.
    sigma_mps : float
        [m/s] gust RMS.
    projection : GustProjection
    entries : tuple of TableEntry
        One per case, in the order of :attr:`cases`.
    cases : tuple of GustCase
    statistics : tuple of ResponseStatistics
        Every output of the sweep (PSDs included) per case.
    spanwise : dict of str -> SpanwiseRMS
        The distributions requested with ``spanwise=`` (same sweep), else empty.
    paper_comparable : bool
        True when the output is the paper's midspan bending moment (so :attr:`TableEntry.paper_us`
        is set where the paper has a value; the discrete and single-strip values need the paper's
        30 strips).
    """

    output: str
    unit: str
    unit_us: str
    sigma_mps: float
    projection: GustProjection
    entries: tuple
    cases: tuple
    statistics: tuple
    spanwise: dict = field(default_factory=dict)
    paper_comparable: bool = False

    @property
    def omega_radps(self):
        """[rad/s] the shared frequency grid."""
        return self.statistics[0].omega_radps

    @property
    def max_grid_change(self):
        """[-] largest relative RMS change on the refined grid over every output and case (None if unchecked)."""
        ch = [s.grid_change for s in self.statistics if s.grid_change is not None]
        return float(max(np.max(c) for c in ch)) if ch else None

    def index(self, gust_model, length_scale_ft):
        for i, e in enumerate(self.entries):
            if e.gust_model == gust_model and _same_length(e.length_scale_ft, length_scale_ft):
                return i
        return None

    def entry(self, gust_model, length_scale_ft) -> TableEntry | None:
        """The entry of (gust model text, L in ft), or None."""
        i = self.index(gust_model, length_scale_ft)
        return None if i is None else self.entries[i]

    def rms(self, name, gust_model, length_scale_ft):
        """[SI] RMS of any output of the sweep (e.g. an ``extra_outputs`` name) for one case."""
        i = self.index(gust_model, length_scale_ft)
        if i is None:
            raise InputError(f"no case {gust_model!r} at L = {length_scale_ft:g} ft in this table")
        return self.statistics[i][name]

    def orderings(self):
        """The qualitative statements of the paper about Table 2 that this table can check."""
        e = self.entry
        out = []

        def add(statement, source, entries, paper_keys, relation):
            if any(x is None for x in entries):
                return
            ours = tuple(x.rms_us for x in entries)
            paper = tuple(PAPER_TABLE2_LB_FT.get(k) for k in paper_keys)
            out.append(Ordering(statement=statement, source=source, holds=bool(relation(*ours)), ours_us=ours,
                                paper_us=paper if all(p is not None for p in paper) else ()))

        add("discrete > non-uniform > uniform at L = 2500 ft", "text (Sec. III.A: uniform under-, discrete "
            "over-predicts) and Table 2",
            (e("discrete", 2500), e("non_uniform", 2500), e("uniform", 2500)),
            (("discrete", 2500.0), ("non_uniform", 2500.0), ("uniform", 2500.0)), lambda a, b, c: a > b > c)
        add("uniform < gust on strip 25 only at L = 2500 ft", "text (Sec. III.A: 142 < 145 lb-ft)",
            (e("uniform", 2500), e("strip:25", 2500)), (("uniform", 2500.0), ("strip:25", 2500.0)),
            lambda a, b: a < b)
        add("non-uniform rises from L = 2500 to 500 ft", "Table 2",
            (e("non_uniform", 2500), e("non_uniform", 500)), (("non_uniform", 2500.0), ("non_uniform", 500.0)),
            lambda a, b: b > a)
        add("uniform rises from L = 2500 to 500 ft", "Table 2",
            (e("uniform", 2500), e("uniform", 500)), (("uniform", 2500.0), ("uniform", 500.0)), lambda a, b: b > a)
        add("discrete falls from L = 2500 to 500 ft", "Table 2",
            (e("discrete", 2500), e("discrete", 500)), (("discrete", 2500.0), ("discrete", 500.0)),
            lambda a, b: b < a)
        return out


def paper_cases(n_strips, *, sigma_mps=PAPER_SIGMA_MPS, length_scales_m=None, models=PAPER_MODELS,
                strip=PAPER_STRIP, strip_length_scale_m=None):
    """The gust cases of Table 2: every model at every length scale, then the single strip (if any)."""
    ls = [L * FT_M for L in PAPER_LENGTH_SCALES_FT] if length_scales_m is None else list(length_scales_m)
    if not ls:
        raise InputError("expected at least one length scale")
    cases = [GustCase(GustSpec.parse(m, n_strips), sigma_mps, L) for L in ls for m in models]
    if not cases and strip is None:
        raise InputError("no gust case: expected at least one model or a strip")
    if strip is not None:
        Ls = PAPER_STRIP_LENGTH_SCALE_FT * FT_M if strip_length_scale_m is None else strip_length_scale_m
        cases.append(GustCase(GustSpec.parse(f"strip:{strip}", n_strips), sigma_mps, Ls))
    return cases


def paper_table2(lin: LinearModel, modes: ModalAnalysis | None = None, *, output="midspan_bending_moment",
                 sigma_mps=PAPER_SIGMA_MPS, length_scales_m=None, models=PAPER_MODELS, strip=PAPER_STRIP,
                 strip_length_scale_m=None, projection=DEFAULT_PROJECTION, check_grid=True,
                 spanwise=(), extra_outputs=(), cutoff_radps=DEFAULT_CUTOFF_RADPS) -> GustTable:
    """Table 2 of the paper for ``output``, optionally with the spanwise distributions (Fig. 4).

    Parameters
    ----------
    lin : LinearModel
    modes : ModalAnalysis, optional
        Modal analysis of ``lin`` (computed when omitted).
    output : str
        Any output name of :mod:`.outputs`; the paper's Table 2 is for the default,
        'midspan_bending_moment' (M2 right of the centre pod).
    sigma_mps : float
        [m/s] gust RMS (the paper: 1 ft/s).
    length_scales_m : sequence of float, optional
        [m] turbulence length scales (default the paper's 2500 and 500 ft).
    models : sequence of str
        Spanwise gust models computed at every length scale (default the three of Table 2).
    strip : int or None
        Also the gust on this strip alone (default 25, the paper's case; None to skip).
    strip_length_scale_m : float, optional
        [m] L of the single-strip case (default 2500 ft, as the paper).
    projection : GustProjection
        Unit gust normal to every strip (the paper's literal reading) or vertical gust projected.
    check_grid : bool
        Also integrate on a 2x refined grid and report the relative change.
    spanwise : sequence of str
        Quantities whose distributions along the span are evaluated in the same sweep
        (e.g. :data:`FIG4_QUANTITIES`).
    extra_outputs : sequence of str
        Further outputs evaluated in the same sweep (see :meth:`GustTable.rms`).

    Returns
    -------
    GustTable

    Raises
    ------
    InputError
        Unknown output, model or quantity, strip out of range, sigma or L not > 0.
    UnstableTrimError
        The trim of ``lin`` is unstable (no stationary response).
    """
    _check_projection(projection)
    n_strips = lin.model.geometry.n_elements
    cases = paper_cases(n_strips, sigma_mps=sigma_mps, length_scales_m=length_scales_m, models=models,
                        strip=strip, strip_length_scale_m=strip_length_scale_m)
    main = resolve(output, lin)
    outputs([main, *extra_outputs], lin)  # validate names before the expensive part
    qs = _check_quantities(spanwise, lin)
    names = list(dict.fromkeys([main, *(resolve(n, lin) for n in extra_outputs),
                                *(n for _, ns, _ in qs for n in ns)]))
    resp, stats = _evaluate(lin, modes, names, cases, projection, check_grid, cutoff_radps)
    units = dict(zip(resp.outputs.names, resp.outputs.units))
    unit = units[main]
    unit_us, factor = us_unit(unit)
    comparable = main == midspan_name(lin)
    sigma_fps = sigma_mps / FT_M
    k = resp.outputs.index(main)
    entries = []
    for c, s in zip(cases, stats):
        label = _label(c.spec)
        L_ft = _ft(c.length_scale_m)
        paper = None
        mesh_dependent = c.spec.model in (GustModel.DISCRETE, GustModel.STRIP)
        if comparable and not (mesh_dependent and n_strips != PAPER_N_STRIPS):
            for (m, Lp), v in PAPER_TABLE2_LB_FT.items():
                if m == label and _same_length(L_ft, Lp):
                    paper = v * sigma_fps
        entries.append(TableEntry(
            gust_model=label, length_scale_m=float(c.length_scale_m), rms=float(s.rms[k]),
            rms_us=float(s.rms[k] * factor), paper_us=paper, intensity=float(s.intensity[k]),
            n0_radps=float(s.n0_radps[k]), n0_hz=float(s.n0_hz[k]),
            grid_change=None if s.grid_change is None else float(s.grid_change[k])))
    return GustTable(output=main, unit=unit, unit_us=unit_us, sigma_mps=float(sigma_mps), projection=projection,
                     entries=tuple(entries), cases=tuple(cases), statistics=tuple(stats),
                     spanwise=_spanwise_from(stats, cases, units, qs), paper_comparable=comparable)


# ---------------------------------------------------------------------------------------------
# Single strips (Figs. 2-3)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StripSweep:
    """Response of one output to the gust on each strip alone (Fig. 3(a)-(b)).

    Attributes
    ----------
    output, unit : str
    strips : ndarray of int
        1-based strip numbers from the left tip.
    length_scale_m, sigma_mps : float
    rms : ndarray, shape (n_strips,)
        [unit] RMS for the gust on each strip.
    omega_radps : ndarray, shape (n_w,)
    psd : ndarray, shape (n_strips, n_w)
        [unit^2/(rad/s)] one-sided PSD of the output for each strip.
    """

    output: str
    unit: str
    strips: np.ndarray
    length_scale_m: float
    sigma_mps: float
    rms: np.ndarray
    omega_radps: np.ndarray
    psd: np.ndarray


def strip_sweep(lin: LinearModel, modes: ModalAnalysis | None = None, *, output="midspan_bending_moment",
                sigma_mps=PAPER_SIGMA_MPS, length_scale_m=PAPER_STRIP_LENGTH_SCALE_FT * FT_M, strips=None,
                projection=DEFAULT_PROJECTION, cutoff_radps=DEFAULT_CUTOFF_RADPS) -> StripSweep:
    """RMS and PSD of ``output`` for the gust on each strip alone (paper Fig. 3(a)-(b))."""
    _check_projection(projection)
    n = lin.model.geometry.n_elements
    strips = np.arange(1, n + 1) if strips is None else np.asarray(strips, int)
    cases = [GustCase(GustSpec.parse(f"strip:{int(s)}", n), sigma_mps, length_scale_m) for s in strips]
    main = resolve(output, lin)
    resp, stats = _evaluate(lin, modes, [main], cases, projection, False, cutoff_radps)
    return StripSweep(output=main, unit=resp.outputs.units[0], strips=strips, length_scale_m=float(length_scale_m),
                      sigma_mps=float(sigma_mps), rms=np.array([s.rms[0] for s in stats]),
                      omega_radps=stats[0].omega_radps, psd=np.array([s.psd[:, 0] for s in stats]))


@dataclass(frozen=True)
class StripTransfer:
    """The three factors of the single-strip response (paper Fig. 2(a)-(c)).

    Attributes
    ----------
    output, unit : str
    strip : int
    omega_radps : ndarray
    gust_psd : ndarray
        [(m/s)^2/(rad/s)] one-sided Von Karman PSD phi_g (Fig. 2(a)).
    gust_load_abs2 : ndarray
        [(N/m per m/s)^2] |H_fg|^2, Sears lift per unit span per unit gust (Fig. 2(b)).
    output_per_load_abs2 : ndarray
        [(unit per N/m)^2] |H_xf|^2 of the output per unit distributed load on the strip, in the
        strip's gust projection.
    element_length_m : float
        [m] strip width: the output per total force on the strip is H_xf / element_length_m.
    """

    output: str
    unit: str
    strip: int
    omega_radps: np.ndarray
    gust_psd: np.ndarray
    gust_load_abs2: np.ndarray
    output_per_load_abs2: np.ndarray
    element_length_m: float

    @property
    def output_per_force_abs2(self):
        """[(unit per N)^2] |H_xf|^2 per total force on the strip (the paper's Fig. 2(c) normalisation)."""
        return self.output_per_load_abs2 / self.element_length_m ** 2


def strip_transfer(lin: LinearModel, modes: ModalAnalysis | None = None, *, output="midspan_bending_moment",
                   strip=PAPER_STRIP, omega_radps=None, sigma_mps=PAPER_SIGMA_MPS,
                   length_scale_m=PAPER_STRIP_LENGTH_SCALE_FT * FT_M, projection=DEFAULT_PROJECTION,
                   cutoff_radps=DEFAULT_CUTOFF_RADPS) -> StripTransfer:
    """|H_fg|^2, |H_xf|^2 and phi_g of the gust on one strip (paper Fig. 2(a)-(c)); default 0..10 rad/s."""
    _check_projection(projection)
    n = lin.model.geometry.n_elements
    spec = GustSpec.parse(f"strip:{strip}", n)
    w = np.linspace(0.0, 10.0, 1001) if omega_radps is None else np.asarray(omega_radps, float)
    main = resolve(output, lin)
    modes = modal_analysis(lin) if modes is None else modes
    resp = modal_response(lin, [main], modes, cutoff_radps=cutoff_radps)
    p = strip_geometry(lin).projection(projection)[spec.strip - 1]
    H = resp.transfer(w)[:, 0, spec.strip - 1] * p
    U = lin.model.aircraft.flight.airspeed_m_per_s
    return StripTransfer(
        output=main, unit=resp.outputs.units[0], strip=spec.strip, omega_radps=w,
        gust_psd=np.asarray(von_karman_psd(w, sigma_mps, length_scale_m, U), float),
        gust_load_abs2=np.abs(gust_load_transfer(w, lin)) ** 2, output_per_load_abs2=np.abs(H) ** 2,
        element_length_m=float(lin.model.geometry.element_length_m))


def coherence_curves(lin: LinearModel, omega_radps, *, length_scale_m=PAPER_STRIP_LENGTH_SCALE_FT * FT_M,
                     separations_strips=(0, 5, 10, 15, 20, 25), from_strip=1):
    """Normalised Houbolt-Sen cross-spectra gamma(omega) between ``from_strip`` and strips k apart (Fig. 3(c)).

    Returns (separations_m, gamma) with gamma of shape (n_separations, n_w).
    """
    y = strip_geometry(lin).y_m
    n = y.size
    idx = [from_strip - 1 + k for k in separations_strips]
    if any(not 0 <= i < n for i in idx):
        raise InputError(f"separations {separations_strips} from strip {from_strip} leave strips 1..{n}")
    eta = np.abs(y[idx] - y[from_strip - 1])
    U = lin.model.aircraft.flight.airspeed_m_per_s
    g = houbolt_sen_coherence(np.asarray(omega_radps, float)[None, :], eta[:, None], length_scale_m, U)
    return eta, np.asarray(g)

