"""Statistics of gust encounters: the frequency-domain prediction, the exact RMS of the sampled
linear system, and the sampling error of a time-domain RMS (the three estimators this package uses).

* :func:`frequency_domain_statistics`: the paper's prediction (eqs. 45-49, exact Sears function)
  about an operating point; :meth:`~.interface.Simulator.predicted_statistics` of every plant.
* :func:`sampled_output_statistics`: the exact variance of the *sampled* outputs of the linear
  plant's discrete system itself (Berci-Righi filters, zero-order hold of the gust at ``dt``).
* :func:`rms_relative_standard_error` (from the PSD) and :class:`BatchRms` (streaming, batch
  means) for the sampling error of a time-domain RMS of a record of length T;
  :func:`rms_comparison` puts them side by side (``flexgust simulate --json``).
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.frequency import DEFAULT_PROJECTION, psd_integral
from ..analysis.operating_point import OperatingPoint
from ..errors import InputError
from ..units import UNIT_KEYS
from .gust_system import SIMULATION_CUTOFF_RADPS
from .interface import Simulator
from .linear import LinearPlant
from .settings import STOCHASTIC_MODELS, TurbulenceSettings


def gust_spec(turbulence: TurbulenceSettings, n_strips):
    """The frequency-domain gust model (:class:`~flexgust_ros.analysis.spectra.GustSpec`) of a
    stochastic turbulence setting; InputError for 1-cos or no gust."""
    from ..analysis.spectra import GustSpec

    model = turbulence.model
    if model not in STOCHASTIC_MODELS:
        raise InputError(f"gust model {model.value!r} is deterministic: no frequency-domain RMS to compare with")
    return GustSpec.parse(model.value, n_strips)


def frequency_domain_statistics(op: OperatingPoint, turbulence: TurbulenceSettings, names, *,
                                cutoff_radps=SIMULATION_CUTOFF_RADPS, projection=DEFAULT_PROJECTION,
                                check_grid=False):
    """The paper's frequency-domain prediction (eqs. 45-49, exact Sears function) of the RMS of
    ``names`` about the operating point ``op`` for the gust settings ``turbulence``
    (:func:`flexgust_ros.analysis.frequency.response_statistics`); what
    :meth:`~.interface.Simulator.predicted_statistics` returns."""
    from ..analysis.frequency import modal_response, response_statistics
    from ..analysis.outputs import resolve

    names = [resolve(n, op.lin) for n in names]
    resp = modal_response(op.lin, names, op.modes, cutoff_radps=cutoff_radps)
    return response_statistics(resp, op.lin, gust_spec(turbulence, op.lin.model.geometry.n_elements),
                               sigma_mps=turbulence.sigma_mps, length_scale_m=turbulence.length_scale_m,
                               projection=projection, check_grid=check_grid)


def sampled_output_statistics(sim: LinearPlant, names, omega_radps=None):
    """RMS of the *sampled* outputs y_k of the simulated discrete system itself.

    The simulation holds each gust sample over its step (zero-order hold) and filters it with the
    Berci-Righi state space; its outputs at t_k are y_k = C z_k + D u_k.  With the discrete
    transfer matrix H_d(e^{i w dt}) = C (e^{i w dt} I - Phi)^-1 Gamma + D (diagonal modal form) and
    the gust sequence's one-sided cross-spectral matrix Phi_g(w) on 0 <= w <= pi/dt (the target
    Houbolt-Sen matrix: the turbulence stream is generated band-limited to pi/dt, without
    aliasing), the exact variance of y_k is

        sigma_y^2 = int_0^{pi/dt} H_d Phi_g H_d^H dw.

    The ratio to :func:`frequency_domain_statistics` therefore measures everything the time
    discretisation changes (ZOH of the gust, the band limit pi/dt, the Berci-Righi fit of the
    Sears function, the static residualisation of the Sears poles above the cutoff).

    Returns
    -------
    rms : ndarray, shape (len(names),)
    omega_radps : ndarray, shape (n_w,)
    psd : ndarray, shape (n_w, len(names))
        One-sided PSD of the sampled outputs.
    """
    from ..analysis.frequency import OMEGA_MIN_RADPS, frequency_grid
    from ..analysis.spectra import cross_spectral_matrix

    s = sim.turbulence_settings
    desc = sim.description
    spec = gust_spec(s, desc.n_strips)
    U = sim.operating_point.aircraft.flight.airspeed_m_per_s
    d = sim.discrete
    rows = np.array([desc.output_index(nm) for nm in names], dtype=int)
    nyq = math.pi / sim.dt_s
    if omega_radps is None:
        w = frequency_grid(sim.operating_point.modes.eigenvalues, s.length_scale_m, U)
        w = np.unique(np.concatenate([w[w < nyq], np.geomspace(w[-1], nyq, 200) if nyq > w[-1] else [],
                                      [min(nyq, w[-1])]]))
        w = w[(w >= OMEGA_MIN_RADPS) & (w <= nyq)]
    else:
        w = np.asarray(omega_radps, dtype=float)
    gs = sim.gust_system.input_slices["gust"]
    n_p = d.system.n_pairs
    C, D, Gam = d.C[rows], d.D[rows][:, gs], d.Gamma[:, gs]
    c_pair = 0.5 * (C[:, 0:2 * n_p:2] - 1j * C[:, 1:2 * n_p:2])      # (n_y, n_p)
    g_pair = Gam[0:2 * n_p:2] + 1j * Gam[1:2 * n_p:2]                 # (n_p, n_s)
    c_real, g_real = C[:, 2 * n_p:], Gam[2 * n_p:]
    psd = np.empty((w.size, rows.size))
    for k0 in range(0, w.size, 64):
        wc = w[k0:k0 + 64]
        zc = np.exp(1j * wc * sim.dt_s)[:, None]
        dp = 1.0 / (zc - d.phi_pairs[None, :])                         # (n_w, n_p)
        dpc = 1.0 / (zc - np.conj(d.phi_pairs)[None, :])
        dr = 1.0 / (zc - d.phi_real[None, :])
        H = ((c_pair[None] * dp[:, None, :]) @ g_pair
             + (np.conj(c_pair)[None] * dpc[:, None, :]) @ np.conj(g_pair)
             + (c_real[None] * dr[:, None, :]) @ g_real + D[None])
        Phi = cross_spectral_matrix(wc, desc.strip_y_m, s.sigma_mps, s.length_scale_m, U, spec)
        psd[k0:k0 + 64] = (np.einsum("wys,wys->wy", H.real @ Phi, H.real)
                           + np.einsum("wys,wys->wy", H.imag @ Phi, H.imag))
    return np.sqrt(psd_integral(w, psd)), w, psd


def integral_correlation_time_s(omega_radps, psd):
    """[s] I = int_{-inf}^{inf} rho(tau)^2 d tau of a process with one-sided PSD ``psd``.

    With R(tau) = int_0^inf phi(w) cos(w tau) dw, Parseval gives int R^2 d tau = pi int_0^inf phi^2 dw,
    so I = pi int phi^2 dw / sigma^4 (vectorised over the columns of ``psd``).
    """
    var = psd_integral(omega_radps, psd)
    return math.pi * psd_integral(omega_radps, psd ** 2) / var ** 2


def rms_relative_standard_error(omega_radps, psd, duration_s):
    """[-] Relative 1-sigma sampling error of the RMS of a record of length T of a zero-mean
    Gaussian stationary process with one-sided PSD ``psd``.

    For sigma_hat^2 = (1/T) int_0^T y^2 dt and T much longer than the correlation time,
    Var(sigma_hat^2) = (2/T) int R(tau)^2 d tau, so Var(sigma_hat^2)/sigma^4 = 2 I / T
    (:func:`integral_correlation_time_s`), and sigma_hat = sqrt(sigma_hat^2) has the relative error
    sqrt(2 I / T) / 2 = sqrt(I / (2 T)).  (Check: the gust itself, L = 2500 ft, U = 40 ft/s, has
    I = 33.4 s, i.e. 1.0 % at 48 h; docs/physics.md#rms-sampling-error.)
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"record length {duration_s!r} s: expected > 0")
    return np.sqrt(integral_correlation_time_s(omega_radps, psd) / (2.0 * duration_s))


def batch_means_relative_standard_error(y, n_batches):
    """[-] Relative 1-sigma error of the RMS of each column of ``y`` (zero-mean records) by batch
    means: the record is cut into ``n_batches`` equal batches, the batch means of y^2 are treated as
    independent (valid for batches much longer than the correlation time), and
    SE(sigma_hat)/sigma_hat = SE(mean y^2) / (2 mean y^2)."""
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    n = (y.shape[0] // n_batches) * n_batches
    if n_batches < 2 or n == 0:
        raise InputError(f"{n_batches} batches of a record of {y.shape[0]} samples: expected >= 2 non-empty batches")
    m = (y[:n] ** 2).reshape(n_batches, -1, y.shape[1]).mean(axis=1)
    se_var = m.std(axis=0, ddof=1) / math.sqrt(n_batches)
    return se_var / (2.0 * m.mean(axis=0))


def transient_s(sim: Simulator, time_constants=10.0):
    """[s] ``time_constants`` times the slowest time constant of the plant's linearization
    (1 / min |Re lambda| over the modes below the simulation cutoff and the Sears filters)."""
    from ..analysis.sears import sears_state_space

    op = sim.operating_point
    lam = op.modes.eigenvalues
    lam = lam[np.abs(lam) < SIMULATION_CUTOFF_RADPS]
    a = op.aircraft
    sears = -sears_state_space(a.aero.semichord_m, a.flight.airspeed_m_per_s).a_radps
    rates = np.abs(np.concatenate([lam.real, sears[np.abs(sears) < SIMULATION_CUTOFF_RADPS]]))
    return time_constants / float(np.min(rates))


def _predictions(sim: Simulator, names, check_grid):
    """(frequency-domain statistics, sampled-system RMS or None) of ``names``: 0.5-1 s of work that
    depends on the operating point, the plant's settings (not the seed) and the names only, so it is
    kept in the disk cache (:mod:`flexgust_ros.cache`) beside the point it comes from."""
    from ..cache import cache_dir, cached

    def compute():
        fd = sim.predicted_statistics(names, check_grid=check_grid)
        sampled = sampled_output_statistics(sim, names)[0] if isinstance(sim, LinearPlant) else None
        return fd, sampled

    if cache_dir() is None:  # no key needed (the point's digest pickles 27 MB)
        return compute()
    settings = {k: v for k, v in sim.settings().items() if k != "seed"}
    key = (sim.operating_point.digest, type(sim).__name__, sorted(settings.items()), tuple(names), bool(check_grid))
    return cached("rms-prediction", key, compute)[0]


def rms_comparison(sim: Simulator, y, names, labels=None, *, skip_s=None, check_grid=False,
                   batch_s=None):
    """Time-domain RMS of the perturbation records ``y`` (n_steps, len(names)) beside the frequency
    predictions, their ratio and the sampling error of the time-domain value.

    Parameters
    ----------
    sim : Simulator
        The plant the records come from (gust settings, dt, trim).
    y : ndarray, shape (n_steps, n_names)
        Output minus trim, one row per step from t = 0.
    names : sequence of str
        Output names (:attr:`OutputLayout.names` or an alias of :func:`~.outputs.resolve`).
    labels : sequence of str, optional
        Keys of the result (default: the names).
    skip_s : float, optional
        [s] initial transient left out (default :func:`transient_s`, i.e. 10 slowest time
        constants, but at most half the record).
    batch_s : float, optional
        [s] batch length of the batch-means check (default 600 s; reported only with >= 10 batches).

    Returns
    -------
    dict
        ``record`` (lengths used) and one entry per label: ``output``, ``unit``, then with the unit
        in the key names (SI and the paper's US unit): ``time_domain_rms_*``,
        ``frequency_domain_rms_*`` (:func:`frequency_domain_statistics`), ``sampled_system_rms_*``
        (:func:`sampled_output_statistics`), ``standard_error_*`` (1 sigma of the time-domain RMS,
        :func:`rms_relative_standard_error` from the frequency-domain PSD and the record length),
        ``ratio`` (time / frequency domain), ``ratio_standard_error``, ``deviation_in_standard_errors``,
        ``sampled_to_frequency_domain_ratio``, ``integral_correlation_time_s`` and, when the record
        holds >= 10 batches, ``batch_means_relative_standard_error``.
    """
    y = np.asarray(y, dtype=float)
    desc = sim.description
    names = [desc.resolve(n) for n in names]
    labels = list(names) if labels is None else list(labels)
    n = y.shape[0]
    dt = desc.dt_s
    duration = n * dt
    skip = transient_s(sim) if skip_s is None else float(skip_s)
    transient_included = skip > 0.5 * duration
    skip = min(skip, 0.5 * duration)
    k0 = int(math.ceil(skip / dt - 1e-9))
    used = y[k0:]
    T = used.shape[0] * dt
    td = np.sqrt(np.mean(used ** 2, axis=0))
    fd, sampled = _predictions(sim, names, check_grid)
    fd_rms = np.array([fd[nm] for nm in names])
    icorr = integral_correlation_time_s(fd.omega_radps, fd.psd)
    rel_se = np.sqrt(icorr / (2.0 * T))
    batch_s = 600.0 if batch_s is None else float(batch_s)
    n_batches = int(T // batch_s)
    bm = batch_means_relative_standard_error(used, n_batches) if n_batches >= 10 else None
    out = {"record": {"duration_s": duration, "statistics_start_s": k0 * dt, "statistics_duration_s": T,
                      "n_steps": n, "transient_time_s": transient_s(sim),
                      "transient_included": bool(transient_included),
                      "batch_length_s": batch_s if bm is not None else None,
                      "n_batches": n_batches if bm is not None else None}}
    for i, (label, nm) in enumerate(zip(labels, names)):
        unit = fd.units[i]
        si, us_unit, us, factor = UNIT_KEYS[unit]
        ratio = td[i] / fd_rms[i]
        e = {"output": nm, "unit": unit, "unit_us": us_unit}
        for suffix, f in ((si, 1.0), (us, factor)):
            e[f"time_domain_rms_{suffix}"] = float(td[i] * f)
            e[f"frequency_domain_rms_{suffix}"] = float(fd_rms[i] * f)
            e[f"sampled_system_rms_{suffix}"] = None if sampled is None else float(sampled[i] * f)
            e[f"standard_error_{suffix}"] = float(rel_se[i] * fd_rms[i] * f)
        e["ratio"] = float(ratio)
        e["ratio_standard_error"] = float(rel_se[i])
        e["deviation_in_standard_errors"] = float((ratio - 1.0) / rel_se[i])
        e["sampled_to_frequency_domain_ratio"] = None if sampled is None else float(sampled[i] / fd_rms[i])
        e["integral_correlation_time_s"] = float(icorr[i])
        e["batch_means_relative_standard_error"] = None if bm is None else float(bm[i])
        out[label] = e
    return out


class BatchRms:
    """Time-domain RMS of some outputs about their sample mean, with a batch-means standard error.

    The RMS is the standard deviation of the whole record.  For its uncertainty the record is cut
    into consecutive blocks of ``block_steps`` steps; with the record mean m, each complete block b
    gives the mean square deviation v_b = mean_b((y - m)^2), the variance estimate is (close to) the
    mean of the v_b, and its standard error is std(v_b) / sqrt(n_blocks) (batch means: blocks much
    longer than the correlation time are nearly independent).  The RMS error follows from
    d(sqrt v) = dv / (2 sqrt v).  With 10 s blocks that holds for the structural and short-period
    response, less so for the lightly damped phugoid (the error is then optimistic).
    """

    def __init__(self, n, block_steps):
        self.n = n
        self.block_steps = int(block_steps)
        self.reset()

    def reset(self):
        self.count = 0
        self.total_sum = np.zeros(self.n)
        self.total_sq = np.zeros(self.n)
        self.block_sum = np.zeros(self.n)
        self.block_sq = np.zeros(self.n)
        self.block_count = 0
        self.blocks = []  # (sum, sum of squares) of each complete block

    def add(self, y):
        self.count += 1
        self.total_sum += y
        self.total_sq += y * y
        self.block_sum += y
        self.block_sq += y * y
        self.block_count += 1
        if self.block_count == self.block_steps:
            self.blocks.append((self.block_sum.copy(), self.block_sq.copy()))
            self.block_sum[:] = 0.0
            self.block_sq[:] = 0.0
            self.block_count = 0

    def result(self):
        """(rms, rms standard error or None, n_blocks); rms is None before two samples."""
        if self.count < 2:
            return None, None, 0
        m = self.total_sum / self.count
        rms = np.sqrt(np.maximum(self.total_sq / self.count - m * m, 0.0))
        nb = len(self.blocks)
        if nb < 2:
            return rms, None, nb
        k = self.block_steps
        v = np.array([sq / k - 2.0 * m * sm / k + m * m for sm, sq in self.blocks])  # mean_b((y - m)^2)
        se_var = v.std(axis=0, ddof=1) / math.sqrt(nb)
        return rms, se_var / np.maximum(2.0 * rms, 1e-300), nb
