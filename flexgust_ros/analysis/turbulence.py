"""Streaming gust-velocity generators: spanwise-correlated Von Kármán turbulence and 1−cos gusts.

A :class:`TurbulenceStream` delivers the vertical gust velocity w [m/s] at the n aerodynamic
strips, one row per integrator step of ``dt_s``, for as long as it is asked, with memory that does
not grow with the run length.  Build one with :func:`make_turbulence`.

Models (:class:`TurbulenceModel`)
---------------------------------
=================  ================================================================================
NON_UNIFORM        Houbolt–Sen cross-spectra of the 2-D Von Kármán field (paper eqs. 46–47)
UNIFORM            one Von Kármán signal, identical on every strip (rank-1 cross-spectral matrix)
DISCRETE           independent Von Kármán signals on every strip (identity coherence)
NONE               w = 0
ONE_MINUS_COSINE   deterministic discrete gust (w0/2)(1 − cos(π s/H)), 0 ≤ s = U(t − t0) ≤ 2H
=================  ================================================================================

The spectra come from :mod:`flexgust_ros.analysis.spectra` (one-sided PSDs in (m/s)²/(rad/s),
∫_0^∞ φ dω = σ²); this module does not restate their formulas.

Algorithm: matrix square-root FIR driven by white noise, run by overlap-save
---------------------------------------------------------------------------
(docs/physics.md#turbulence-synthesis.)  For a stationary vector process with one-sided
cross-spectral matrix S(ω) = φ(ω) Γ(ω), Γ the real symmetric coherence matrix:

1. **Square root.**  Γ(ω) = V Λ Vᵀ (``eigh``); negative eigenvalues (rounding; Γ is PSD in exact
   arithmetic) are clipped to 0 and Γ^½ = V Λ₊^½ Vᵀ is the *symmetric* root.  A symmetric root of a
   real spectrum is real and even in ω, so its kernel h(t) is real and even (zero phase).
2. **Scaling.**  Unit-variance discrete white noise at step Δ has the one-sided PSD Δ/π per rad/s.
   With H(ω) = √(π/Δ) √φ(ω) Γ(ω)^½ the filtered noise y = h ∗ e has (Δ/π) H Hᵀ = φ Γ = S(ω)
   for 0 ≤ ω ≤ π/Δ.  Nothing above the Nyquist frequency is generated: the sampled process is the
   gust band-limited to π/Δ (it does not alias), so its variance is ∫_0^{π/Δ} φ dω
   (:attr:`KernelDesign.band_variance_m2ps2`), e.g. 0.9989 σ² at Δ = 0.01 s for L = 2500 ft.
3. **Kernel.**  H on an FFT grid of period ≥ 2.2 T_max → inverse rFFT → even taps h[k]; keep
   |k Δ| ≤ T with a cos² taper over the last 10 %.  T is the shortest of
   (4, 5, 6, 7, 8, 10, 12, 16, 24) a L/U that meets *both* criteria, for every strip:

   * the taps keep ≥ 99.9 % of the untruncated kernel energy (= variance), and
   * the PSD of the truncated kernel differs from the target by ≤ 0.5 % of φ(ω) at every ω.

   The second criterion is the binding one: the √φ kernel has a long, slowly decaying tail that
   carries little energy but much of H(0); cutting it at 4 a L/U keeps 99.99 % of the variance yet
   leaves a PSD ripple of up to ±5 % below ω ≈ 10 U/(a L).  8 a L/U is needed (error 0.25 %).
4. **Overlap-save.**  y[n] = Σ_{|k|≤K} h[k] e[n − k] for one unbounded noise sequence e from the
   injected generator.  Each FFT block of size B holds the 2K previous noise samples plus B − 2K
   new ones; the circular convolution with the circularly centred kernel equals the linear one at
   block samples K … B−1−K, which are kept.  Successive blocks therefore tile one linear
   convolution: there are no seams and the output is exactly stationary.  Because h is even its
   block spectrum is *real*, so the product per frequency is a real (n×n)·(n×2) matrix product.

Two rates (why, and why the spectrum is still right in the whole band)
-----------------------------------------------------------------------
For L = 2500 ft (762 m) and U = 40 ft/s (12.19 m/s) the kernel spans ±8 a L/U ≈ ±670 s: at the
integrator step of 0.01 s that is 134 000 taps, and the 30×30 block spectra would take ~4 GB.  The
spectrum is therefore split into two complementary bands,

    S(ω) = S(ω) D(ω)²  +  S(ω) (1 − D(ω)²),

with D = cos θ, θ = (π/2) β(u), β(u) = u − sin(2πu)/(2π) a smooth step of u = (ω − ω₁)/(ω₂ − ω₁)
clipped to [0, 1], ω₁ = 0.15 ω_c, ω₂ = 0.30 ω_c and ω_c = π/Δ_c the Nyquist frequency of a coarse
step Δ_c = R Δ ≈ 0.1 s (R integer).  D and √(1 − D²) = sin θ are flat at both ends of the split.

* **Low band** (ω < ω₂; the long kernel and the full coherence): synthesised at Δ_c, then
  interpolated to Δ by a streaming polyphase FIR g (Kaiser-windowed sinc, cut-off ω_c, transition
  ω₂ → 2ω_c − ω₂, 120 dB stop band).  The pass-band response G(ω)/R is divided out of the low-band
  design (target S D² R²/G²), so the interpolated band carries exactly S D².  Its images near
  multiples of 2ω_c stay below 1e-7 of the gust PSD there (reported as
  :attr:`KernelDesign.image_to_target_max`; the worst is the DC line imaged to 2ω_c); the
  cyclostationarity with period Δ_c that a non-ideal interpolator causes is of the same size.
* **High band** (ω > ω₁; full coherence): synthesised at Δ with its own overlap-save FIR.  Its
  kernel only has to resolve the split width ω₂ − ω₁ (4.7 rad/s at Δ_c = 0.1 s): ±4 s (801 taps
  at 0.01 s) keeps > 99.999 % of its energy and its PSD to 0.1 %.

The bands use independent noise (two generators spawned from the injected one), so their spectra
add to S D² + S (1 − D²) = S at every ω up to π/Δ, including the 10–300 rad/s content an
integrator at 0.01 s can see.  :meth:`FirTurbulenceStream.realized_cross_spectrum` evaluates the
exact spectral matrix of what is generated (truncated kernels, split, interpolator) and
the tests compare it with the Houbolt–Sen matrix over 0.002–314 rad/s (PSD within 0.25 %, γ within
1e-4 for L = 2500 ft).  With Δ ≥ 0.1 s (R = 1) there is a single band at Δ.  The FFTs and kernel
products run in float32 (relative rounding ~1e-6 of the signal, far below any statistical
tolerance); outputs are float64.  Cost (30 strips, L = 2500 ft, Δ = 0.01 s): kernel spectra 63 MB,
design ≈ 3.5 s of CPU, ≈ 0.55 s of CPU per simulated hour read in chunks, plus ≈ 2 µs per call of
:meth:`TurbulenceStream.next` (bench/bench_turbulence.py).

Frozen turbulence and strip positions
-------------------------------------
The field w_g(x − U t, y) is frozen in the air mass and convected at the true airspeed U
(Taylor's hypothesis; docs/physics.md#frozen-turbulence).  All strips of this straight wing share
one chordwise station, so the gust at strip i is w_g(−U t, y_i): no per-strip delay is applied.
A chordwise offset Δx_i would add a pure delay Δx_i/U (cross-spectrum × e^{−iω(Δx_i − Δx_j)/U}); it
is **not** offered, because it makes the kernel spectra complex (twice the cost and memory) for a
wing that does not need it.  ``strip_y_m`` are the projected horizontal spanwise positions at the trim shape.

Randomness comes only from the injected :class:`numpy.random.Generator`; equal seeds give bitwise
equal streams, independent of how the output is chunked by :meth:`TurbulenceStream.next`.

Symbols
-------
=====  =====  ==========================================================================
σ      m/s    RMS gust velocity (``sigma_mps``)
L      m      Von Kármán integral length scale (``length_scale_m``)
U      m/s    true airspeed (``airspeed_mps``)
a      –      Von Kármán constant, :data:`flexgust_ros.analysis.spectra.VON_KARMAN_A`
Δ      s      output step (``dt_s``); Δ_c = R Δ the coarse step of the low band
K      –      kernel half-length in samples (2K + 1 taps)
H, w0  m, m/s gradient distance and amplitude of the 1−cos gust
=====  =====  ==========================================================================

References
----------
.. [1] M. J. Patil and D. J. Taylor, "Gust Response of Highly Flexible Aircraft",
   AIAA 2006-1638, §II.D (eqs. 45–47) and §III.
.. [2] docs/physics.md#turbulence-synthesis (matrix FIR + overlap-save, the two bands) and
   docs/physics.md#frozen-turbulence.
.. [3] 14 CFR / CS-25.341(a): the 1−cos discrete gust shape.
"""

from __future__ import annotations

import abc
import copy
import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import fft as sp_fft
from scipy import integrate

from flexgust_ros.analysis.gust_models import TurbulenceModel
from flexgust_ros.analysis.spectra import VON_KARMAN_A, houbolt_sen_coherence, von_karman_psd
from flexgust_ros.errors import InputError

__all__ = [
    "MAX_STEP_S",
    "MIN_STEP_S",
    "FirTurbulenceStream",
    "KernelDesign",
    "NoTurbulenceStream",
    "OneMinusCosineStream",
    "OverlapSaveFilter",
    "PolyphaseInterpolator",
    "TurbulenceModel",
    "TurbulenceStream",
    "darpa_span_factor",
    "make_turbulence",
]

MAX_STEP_S = 0.5
"""[s] Largest accepted output step; the stochastic models also need dt ≤ a L/(2U)."""

MIN_STEP_S = 1e-3
"""[s] Smallest accepted output step (the high-band kernel has 2·4 s/dt + 1 taps)."""

COARSE_STEP_TARGET_S = 0.1
"""[s] Target coarse step Δ_c of the low band: Δ_c = R Δ with R = floor(target/Δ)."""

MAX_LOW_BAND_TAPS = 16384
"""[-] Δ_c is raised above its target when the longest candidate low kernel would exceed this."""

KERNEL_LENGTHS_IN_TIME_SCALES = (4.0, 5.0, 6.0, 7.0, 8.0, 10.0, 12.0, 16.0, 24.0)
"""[-] Candidate low-band kernel half-lengths T in units of a L/U, tried in this order (8 is the
usual outcome; the longer ones are needed only when dt is a sizeable fraction of a L/U)."""

HIGH_BAND_LENGTHS_IN_SPLIT_PERIODS = (2.0, 3.0, 4.0, 6.0, 8.0)
"""[-] Candidate high-band half-lengths in units of 2π/(ω₂ − ω₁)."""

TAPER_FRACTION = 0.1
"""[-] Fraction of the kernel half-length covered by the cos² taper."""

MIN_KEPT_FRACTION = 0.999
"""[-] A band's truncated, tapered kernel must keep this fraction of its variance (per strip)."""

PSD_TOLERANCE = 0.005
"""[-] A band's truncated kernel PSD may differ from its target by this fraction of φ(ω)."""

SPLIT_BAND = (0.15, 0.30)
"""[-] Split band (ω₁, ω₂) as fractions of the coarse Nyquist frequency π/Δ_c."""

INTERPOLATOR_ATTENUATION_DB = 120.0
"""[dB] Stop-band attenuation of the low-band interpolator."""

MAX_KERNEL_BYTES = 512 * 2**20
"""[B] Kernel spectra larger than this are refused (InputError) rather than allocated."""

_BATCH_BYTES = 8 * 2**20
"""[B] Target size of one high-band batch of output samples (generated ahead)."""

_INTERP_CHUNK = 2048
"""[-] Coarse samples interpolated per call (fixed: the arithmetic never depends on chunking)."""

_OUTPUT_CHUNK = 4096
"""[-] Rows of summed output prepared at a time (fixed, for chunking independence)."""

_DESIGN_PERIOD_FACTOR = 2.2
"""[-] Design FFT grid period / longest candidate half-length (tails beyond wrap negligibly)."""

_FLOAT = np.float32
"""Working precision of the streaming FFTs and kernel products."""


_STOCHASTIC = (TurbulenceModel.NON_UNIFORM, TurbulenceModel.UNIFORM, TurbulenceModel.DISCRETE)


# ----------------------------------------------------------------------------------------------
# Input checking
# ----------------------------------------------------------------------------------------------

def _real_scalar(name: str, value, *, positive: bool = False) -> float:
    """Return ``value`` as a finite float (and > 0 if ``positive``), else raise InputError."""
    expected = "a finite real scalar > 0" if positive else "a finite real scalar"
    if isinstance(value, bool) or value is None or np.ndim(value) != 0:
        raise InputError(f"{name} must be {expected}, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {expected}, got {value!r}") from None
    if not math.isfinite(out) or (positive and out <= 0.0):
        raise InputError(f"{name} must be {expected}, got {out!r}")
    return out


def _strip_positions(strip_y_m) -> np.ndarray:
    """Validate strip positions: finite, 1-D, non-empty."""
    try:
        y = np.array(strip_y_m, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"strip_y_m must be a non-empty 1-D array of finite floats [m], got {strip_y_m!r}"
        ) from None
    if y.ndim != 1 or y.size == 0 or not np.all(np.isfinite(y)):
        raise InputError(
            "strip_y_m must be a non-empty 1-D array of finite floats [m], "
            f"got shape {y.shape}: {y!r}"
        )
    return y


def _step_count(n_steps) -> int:
    """Validate the argument of :meth:`TurbulenceStream.next`."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
        raise InputError(f"n_steps must be an integer >= 0, got {n_steps!r}")
    return int(n_steps)


# ----------------------------------------------------------------------------------------------
# DSP building blocks
# ----------------------------------------------------------------------------------------------

def _circular_even(right: np.ndarray, size: int) -> np.ndarray:
    """Place the even kernel h[−K..K] (given as h[0..K], axis 0) circularly centred in ``size``."""
    half = right.shape[0] - 1
    circ = np.zeros((size,) + right.shape[1:])
    circ[: half + 1] = right
    if half:
        circ[size - half:] = right[:0:-1]
    return circ


class OverlapSaveFilter:
    """Streaming zero-phase FIR filter y[n] = Σ_{k=−K}^{K} h[k] x[n − k], by overlap-save.

    The input is one unbounded sequence fed in pieces to :meth:`process`; the output is exactly
    the linear convolution of that sequence (no seams between pieces or FFT blocks).  The first
    2K input samples only fill the history (:meth:`prime`): output sample n is centred on input
    sample n + K of the concatenated input.

    Parameters
    ----------
    right_taps : ndarray, shape (K + 1,) or (K + 1, n_out, n_in)
        [output unit / input unit] h[0], …, h[K] of the even kernel, h[−k] = h[k].  A 1-D kernel is
        applied to each of ``n_inputs`` inputs independently (then n_out = n_in).
    block_size : int
        FFT size B > 2K (a power of two is fastest).
    n_inputs : int
        Number of input sequences; must equal ``right_taps.shape[2]`` for a matrix kernel.
    blocks_per_batch : int, optional
        Blocks transformed together; :meth:`process` takes multiples of :attr:`batch_samples`.
    dtype : {numpy.float64, numpy.float32}, optional
        Working precision of the FFTs and products.

    Notes
    -----
    Block j holds input samples j·s … j·s + B − 1, s = B − 2K.  With the kernel circularly centred
    (lag k at index k mod B), the circular convolution equals the linear one at block indices
    K … B − 1 − K, which are kept.  The spectrum of an even kernel is real, so the product per
    frequency is one real (n_out × n_in)·(n_in × 2 n_b) matmul over the stacked real and
    imaginary parts of the n_b blocks of a batch.
    """

    def __init__(self, right_taps: np.ndarray, block_size: int, n_inputs: int,
                 blocks_per_batch: int = 1, dtype=np.float64):
        right_taps = np.asarray(right_taps, dtype=float)
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.dtype(np.float64), np.dtype(np.float32)):
            raise InputError(f"dtype must be float64 or float32, got {dtype!r}")
        if right_taps.ndim not in (1, 3) or right_taps.shape[0] < 1:
            raise InputError(
                f"right_taps must have shape (K+1,) or (K+1, n_out, n_in), got {right_taps.shape}"
            )
        half = right_taps.shape[0] - 1
        if block_size <= 2 * half:
            raise InputError(f"block_size must exceed 2K = {2 * half}, got {block_size}")
        if right_taps.ndim == 3 and right_taps.shape[2] != n_inputs:
            raise InputError(
                f"right_taps take {right_taps.shape[2]} inputs, but n_inputs = {n_inputs}"
            )
        if blocks_per_batch < 1:
            raise InputError(f"blocks_per_batch must be >= 1, got {blocks_per_batch}")
        self.half_length = half
        self.block_size = int(block_size)
        self.step = self.block_size - 2 * half
        self.n_inputs = int(n_inputs)
        self.n_outputs = right_taps.shape[1] if right_taps.ndim == 3 else self.n_inputs
        self.blocks_per_batch = int(blocks_per_batch)
        n_freq = self.block_size // 2 + 1
        if right_taps.ndim == 1:
            spectrum = sp_fft.rfft(_circular_even(right_taps, self.block_size)).real
        else:
            # One output row at a time keeps the (B, n, n) circular kernel out of memory.
            spectrum = np.empty((n_freq,) + right_taps.shape[1:], dtype=self.dtype)
            for i in range(self.n_outputs):
                row = _circular_even(right_taps[:, i, :], self.block_size)
                spectrum[:, i, :] = sp_fft.rfft(row, axis=0).real
        # Real because the circularly centred kernel is even; the imaginary part is rounding.
        self.spectrum = np.ascontiguousarray(spectrum, dtype=self.dtype)
        self.spectrum.setflags(write=False)
        self._history = None

    def fresh(self) -> OverlapSaveFilter:
        """A copy without history that shares this filter's (read-only) kernel spectrum."""
        clone = copy.copy(self)
        clone._history = None
        return clone

    @property
    def batch_samples(self) -> int:
        """[-] Input (= output) samples per batch."""
        return self.step * self.blocks_per_batch

    @property
    def primed(self) -> bool:
        """Whether :meth:`prime` has been called."""
        return self._history is not None

    @property
    def nbytes(self) -> int:
        """[B] Memory held: kernel spectrum plus the input history."""
        return self.spectrum.nbytes + (0 if self._history is None else self._history.nbytes)

    def prime(self, history: np.ndarray) -> None:
        """Set the first 2K input samples, shape (n_in, 2K)."""
        history = np.asarray(history)
        if history.shape != (self.n_inputs, 2 * self.half_length):
            expected = (self.n_inputs, 2 * self.half_length)
            raise InputError(f"history must have shape {expected}, got {history.shape}")
        self._history = history.astype(self.dtype)

    def process(self, x: np.ndarray) -> np.ndarray:
        """Filter the next input samples.

        Parameters
        ----------
        x : ndarray, shape (n_in, m)
            Next m input samples, m a multiple of :attr:`batch_samples`.

        Returns
        -------
        ndarray, shape (n_out, m)
            The next m output samples (in :attr:`dtype`).
        """
        if self._history is None:
            raise InputError("OverlapSaveFilter.process called before prime()")
        x = np.asarray(x, dtype=self.dtype)
        if x.ndim != 2 or x.shape[0] != self.n_inputs or x.shape[1] % self.batch_samples:
            raise InputError(
                f"x must have shape ({self.n_inputs}, multiple of {self.batch_samples}), "
                f"got {x.shape}"
            )
        out = np.empty((self.n_outputs, x.shape[1]), dtype=self.dtype)
        per = self.batch_samples
        for start in range(0, x.shape[1], per):
            out[:, start:start + per] = self._batch(x[:, start:start + per])
        return out

    def _batch(self, x: np.ndarray) -> np.ndarray:
        nb, b, half, s = self.blocks_per_batch, self.block_size, self.half_length, self.step
        full = np.concatenate([self._history, x], axis=1)                  # (n_in, 2K + nb·s)
        self._history = full[:, full.shape[1] - 2 * half:].copy()
        windows = np.lib.stride_tricks.sliding_window_view(full, b, axis=1)
        blocks = windows[:, ::s]                                             # (n_in, nb, B)
        spec = sp_fft.rfft(blocks, axis=-1)                                  # (n_in, nb, nf)
        if self.spectrum.ndim == 1:
            spec *= self.spectrum
            prod = spec
        else:
            stacked = np.ascontiguousarray(spec.transpose(2, 0, 1))          # (nf, n_in, nb)
            stacked = stacked.view(self.dtype)                               # (nf, n_in, 2nb)
            prod = np.matmul(self.spectrum, stacked).view(spec.dtype).transpose(1, 2, 0)
        y = sp_fft.irfft(prod, n=b, axis=-1)                                 # (n_out, nb, B)
        return y[:, :, half:b - half].reshape(self.n_outputs, nb * s)


class PolyphaseInterpolator:
    """Streaming FIR interpolation by an integer factor R: y = g ∗ (x upsampled by zero insertion).

    With the even taps g[j], |j| ≤ P R, the fine output is

        y[q R + r] = Σ_{k=−P}^{P} g[r + k R] x[q − k],   0 ≤ r < R,

    evaluated per phase r as a (2P+1)-tap coarse-rate FIR (one matmul of sliding windows).  Fine
    sample q R + r needs coarse samples up to q + P, so the first 2P coarse samples fed only fill
    the history: fine sample 0 is centred on coarse sample P.  Exactly LTI: no seams between calls.

    Parameters
    ----------
    taps : ndarray, shape (2 P R + 1,)
        [-] Even interpolation filter at the fine rate; DC gain R for unit gain.
    factor : int
        R ≥ 1.
    """

    def __init__(self, taps: np.ndarray, factor: int):
        taps = np.asarray(taps, dtype=float)
        if isinstance(factor, bool) or int(factor) != factor or factor < 1:
            raise InputError(f"factor must be an integer >= 1, got {factor!r}")
        factor = int(factor)
        if taps.ndim != 1 or (taps.size - 1) % (2 * factor):
            raise InputError(
                f"taps must have length 2 P R + 1 with R = {factor}, got shape {taps.shape}"
            )
        self.taps = taps.copy()
        self.taps.setflags(write=False)
        self.factor = factor
        self.half_width = (taps.size - 1) // (2 * factor)
        p, r = self.half_width, factor
        centre = p * r
        # phase_taps[l, ph] = g[ph + (P − l) R]: window element l is x[q − (P − l)].
        self.phase_taps = np.zeros((2 * p + 1, r))
        for l in range(2 * p + 1):
            for ph in range(r):
                j = ph + (p - l) * r
                if abs(j) <= centre:
                    self.phase_taps[l, ph] = taps[centre + j]
        self.phase_taps.setflags(write=False)
        self._history = None

    def fresh(self) -> PolyphaseInterpolator:
        """A copy without history, sharing the taps."""
        clone = copy.copy(self)
        clone._history = None
        return clone

    @property
    def nbytes(self) -> int:
        """[B] Memory held."""
        return self.phase_taps.nbytes + (0 if self._history is None else self._history.nbytes)

    def gain(self, omega_radps: np.ndarray, dt_s: float) -> np.ndarray:
        """G(ω)/R, the (real) frequency response at the fine step ``dt_s`` divided by R."""
        centre = self.half_width * self.factor
        omega = np.asarray(omega_radps, dtype=float)
        return _even_dtft(self.taps[centre:], omega, dt_s) / self.factor

    def process(self, x: np.ndarray) -> np.ndarray:
        """Interpolate the next coarse samples.

        Parameters
        ----------
        x : ndarray, shape (n, m)
            Next m coarse samples of n signals.

        Returns
        -------
        ndarray, shape (n, m_out · R)
            Fine samples; m_out = m, except that the first 2P coarse samples ever fed yield none.
        """
        x = np.asarray(x, dtype=float)
        if self._history is None:
            self._history = np.empty((x.shape[0], 0))
        full = np.concatenate([self._history, x], axis=1)
        n_q = full.shape[1] - 2 * self.half_width
        if n_q <= 0:
            self._history = full
            return np.empty((x.shape[0], 0))
        windows = np.lib.stride_tricks.sliding_window_view(full, 2 * self.half_width + 1, axis=1)
        y = np.matmul(windows, self.phase_taps)                               # (n, n_q, R)
        self._history = full[:, n_q:].copy()
        return y.reshape(x.shape[0], n_q * self.factor)


# ----------------------------------------------------------------------------------------------
# Kernel design
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class KernelDesign:
    """What a :class:`FirTurbulenceStream` generates and what it costs.

    Attributes
    ----------
    model : TurbulenceModel
        NON_UNIFORM, UNIFORM or DISCRETE.
    n_strips : int
        [-] Number of strips (output columns).
    sigma_mps, length_scale_m, airspeed_mps : float
        [m/s], [m], [m/s] σ, L and U of the design.
    dt_s : float
        [s] Output step Δ.
    rate_ratio : int
        [-] R = Δ_c / Δ; 1 means a single band at Δ.
    coarse_dt_s : float
        [s] Step Δ_c of the low band.
    split_band_radps : tuple of float or None
        [rad/s] (ω₁, ω₂) of the band split; None when R = 1.
    low_half_length_s, high_half_length_s : float
        [s] Kernel half-lengths T of the low and high band (high: 0.0 when R = 1).
    low_taps, high_taps : int
        [-] Kernel lengths 2K + 1 (high: 0 when R = 1).
    low_block_size, high_block_size : int
        [-] Overlap-save FFT sizes B (high: 0 when R = 1).
    low_block_step : int
        [-] New coarse samples per low-band block, B − 2K.  Low-band block j ≥ 1 starts at fine
        sample (j · low_block_step − interpolator_half_width) · R (at j · low_block_step if R = 1).
    high_block_step : int
        [-] New fine samples per high-band block; block j starts at fine sample
        j · high_block_step.
    interpolator_taps, interpolator_half_width : int
        [-] Interpolator length 2 P R + 1 and P (0 when R = 1).
    low_kept_fraction, high_kept_fraction : float
        [-] min over strips of truncated-and-tapered / untruncated kernel energy per band.
    variance_fraction_kept : float
        [-] The same for the sum of both bands (the output variance).
    low_psd_error, high_psd_error : float
        [-] max over ω and strips of |PSD of the truncated kernel − band target| / φ(ω).
    expected_variance_m2ps2 : ndarray, shape (n_strips,)
        [(m/s)²] Variance of the generated process (time average over the interpolation phase).
    band_variance_m2ps2 : float
        [(m/s)²] ∫_0^{π/Δ} φ dω: the variance of the gust band-limited to the output Nyquist.
    image_to_target_max : float
        [-] Largest ratio of interpolation-image PSD to the gust PSD at the image frequency
        (0.0 when R = 1).
    clipped_eigenvalue_min : float
        [-] Most negative eigenvalue of the coherence matrix before clipping (0.0 if none).
    kernel_bytes : int
        [B] Memory of the kernel spectra held by the stream (shared by :meth:`with_generator`).
    design_time_s : float
        [s] Wall time of the design.
    """

    model: TurbulenceModel
    n_strips: int
    sigma_mps: float
    length_scale_m: float
    airspeed_mps: float
    dt_s: float
    rate_ratio: int
    coarse_dt_s: float
    split_band_radps: tuple[float, float] | None
    low_half_length_s: float
    high_half_length_s: float
    low_taps: int
    high_taps: int
    low_block_size: int
    high_block_size: int
    low_block_step: int
    high_block_step: int
    interpolator_taps: int
    interpolator_half_width: int
    low_kept_fraction: float
    high_kept_fraction: float
    variance_fraction_kept: float
    low_psd_error: float
    high_psd_error: float
    expected_variance_m2ps2: np.ndarray
    band_variance_m2ps2: float
    image_to_target_max: float
    clipped_eigenvalue_min: float
    kernel_bytes: int
    design_time_s: float


def _next_pow2(n: float) -> int:
    return 1 << max(0, math.ceil(math.log2(max(n, 1.0))))


def _split_angle(omega: np.ndarray, w1: float, w2: float) -> np.ndarray:
    """θ(ω) = (π/2) β(u) of the band split; D = cos θ (low band), √(1 − D²) = sin θ (high band)."""
    u = np.clip((omega - w1) / (w2 - w1), 0.0, 1.0)
    return 0.5 * np.pi * (u - np.sin(2.0 * np.pi * u) / (2.0 * np.pi))


def _even_dtft(right: np.ndarray, omega: np.ndarray, step_s: float) -> np.ndarray:
    """DTFT of an even kernel from h[0..K] (axis 0): H(ω) = h[0] + 2 Σ_{k≥1} h[k] cos(ω k Δ)."""
    k = np.arange(1, right.shape[0])
    rest = right[1:].reshape(k.size, -1)
    out = np.empty((omega.size, rest.shape[1]))
    for start in range(0, omega.size, 64):                  # bounded (64 × K) cosine table
        w = omega[start:start + 64]
        cosines = np.cos(np.outer(w, k * step_s))
        out[start:start + 64] = right[0].reshape(1, -1) + 2.0 * (cosines @ rest)
    return out.reshape((omega.size,) + right.shape[1:])


class _Coherence:
    """Symmetric square roots Γ(ω)^½ of the Houbolt–Sen coherence matrix (NON_UNIFORM only)."""

    def __init__(self, strip_y_m: np.ndarray, length_scale_m: float, airspeed_mps: float):
        separation = np.abs(strip_y_m[:, None] - strip_y_m[None, :])
        # Separations repeat (symmetric wing, equal strips): evaluate γ once per distinct value.
        self._unique, inverse = np.unique(separation, return_inverse=True)
        self._inverse = inverse.reshape(separation.shape)
        self._length, self._speed = length_scale_m, airspeed_mps
        self.clipped_min = 0.0

    def root(self, omega: np.ndarray) -> np.ndarray:
        """Γ^½ at each ω, shape (n_w, n, n); eigenvalues below 0 are clipped (and recorded)."""
        gamma = houbolt_sen_coherence(omega[:, None], self._unique[None, :],
                                      self._length, self._speed)
        lam, vec = np.linalg.eigh(gamma[:, self._inverse])
        self.clipped_min = min(self.clipped_min, float(lam.min()))
        root_lam = np.sqrt(np.clip(lam, 0.0, None))
        return np.matmul(vec * root_lam[:, None, :], vec.transpose(0, 2, 1))


@dataclass(frozen=True)
class _Band:
    """Result of :func:`_design_band`."""

    right_taps: np.ndarray     # (K+1,) or (K+1, n, n): h[0..K]
    kept: np.ndarray           # (n,) or (1,): kept energy per strip
    total: np.ndarray          # untruncated energy per strip
    psd_error: float           # max |PSD_T − target| / φ


def _taper(half: int) -> np.ndarray:
    """1 on lags 0..K(1 − f), then cos² down to 0 at lag K + 1 (weights for h[0..K])."""
    out = np.ones(half + 1)
    n_taper = max(1, int(round(TAPER_FRACTION * half)))
    out[half + 1 - n_taper:] = np.cos(0.5 * np.pi * np.arange(1, n_taper + 1) / (n_taper + 1)) ** 2
    return out


def _design_band(phi, weight, coherence, n_strips, step_s, candidate_groups) -> _Band:
    """Design the even taps of one band (module notes, step 3).

    Parameters
    ----------
    phi : callable
        ω [rad/s] -> φ(ω) [(m/s)²/(rad/s)], the full one-point gust PSD.
    weight : callable
        ω -> amplitude weight ≥ 0 of this band (the band PSD target is φ · weight²).
    coherence : _Coherence or None
        None: one scalar kernel (UNIFORM, DISCRETE).
    n_strips : int
        [-] Strips (matrix size) when ``coherence`` is given.
    step_s : float
        [s] Sample step of this band.
    candidate_groups : sequence of sequences of float
        [s] Candidate half-lengths T, ascending, in groups that share one design grid (sized for
        the group's longest T); the first T meeting both criteria is used.

    Returns
    -------
    _Band

    Raises
    ------
    InputError
        No candidate meets the criteria.
    """
    worst = None
    for candidates_s in candidate_groups:
        if not candidates_s:
            continue
        band, worst = _design_band_on_grid(phi, weight, coherence, n_strips, step_s, candidates_s)
        if band is not None:
            return band
    raise InputError(
        f"no turbulence kernel up to ±{worst[0]:.1f} s at step {step_s} s meets the design "
        f"criteria (kept variance {worst[1]:.5f} >= {MIN_KEPT_FRACTION}, PSD error "
        f"{worst[2]:.4f} <= {PSD_TOLERANCE}); check length_scale_m, airspeed_mps and dt_s"
    )


def _band_psd_error(right, rows, phi, weight, step_s) -> float:
    """max over ω and ``rows`` of |PSD of the truncated even kernel − φ weight²| / φ.

    The kernel spectrum is sampled 4× denser than the kernel length needs, so the truncation
    ripple (period ≈ 2π/T in ω) is resolved.
    """
    half = right.shape[0] - 1
    n_check = sp_fft.next_fast_len(8 * half + 2, real=True)
    w_check = np.arange(n_check // 2 + 1) * (2.0 * np.pi / (n_check * step_s))
    full = phi(w_check)
    target = full * weight(w_check) ** 2
    error = 0.0
    for i in rows:
        circ = _circular_even(right[:, i, :], n_check)
        h_spec = sp_fft.rfft(circ, axis=0).real                                   # (nf, width)
        band_psd = (step_s / np.pi) * np.sum(h_spec**2, axis=1)
        error = max(error, float(np.max(np.abs(band_psd - target) / full)))
    return error


def _design_band_on_grid(phi, weight, coherence, n_strips, step_s, candidates_s):
    """One design grid for ``candidates_s``: (band or None, (T, kept, PSD error) of the last)."""
    t_max = max(candidates_s)
    m = max(256, math.ceil(_DESIGN_PERIOD_FACTOR * t_max / step_s))
    m = sp_fft.next_fast_len(m, real=True)
    omega = np.arange(m // 2 + 1) * (2.0 * np.pi / (m * step_s))
    amp = np.sqrt(np.pi / step_s * phi(omega)) * weight(omega)
    live = np.nonzero(amp > 0.0)[0]
    top = live.max() + 1                       # irfft pads the bins above ``top`` with zeros
    k_max = min(m // 2 - 1, math.ceil(t_max / step_s))
    width = 1 if coherence is None else n_strips
    if coherence is None:
        roots = amp[live].reshape(-1, 1, 1)
    else:
        roots = np.empty((live.size, width, width))
        for chunk in np.array_split(np.arange(live.size), max(1, live.size // 512)):
            roots[chunk] = amp[live[chunk], None, None] * coherence.root(omega[live[chunk]])
    # h[0..K_max] of the untruncated (grid-periodic) kernel, symmetrised, and energy per strip.
    right_all = np.empty((k_max + 1, width, width))
    total = np.zeros(width)
    for i in range(width):
        row = np.zeros((top, width))
        row[live] = roots[:, i, :]
        h = sp_fft.irfft(row, n=m, axis=0)                                       # (m, width)
        total[i] = np.sum(h**2)
        mirrored = np.concatenate([h[:1], h[:m - k_max - 1:-1]], axis=0)          # h[0], h[−1], …
        right_all[:, i, :] = 0.5 * (h[: k_max + 1] + mirrored)
    del roots
    # The PSD error is nearly the same on every strip: screen candidates on one, confirm on all.
    screen = [width // 2]
    worst = None
    for t_half in candidates_s:
        half = min(k_max, max(8, math.ceil(t_half / step_s)))
        right = right_all[: half + 1] * _taper(half)[:, None, None]
        kept = (right[0] ** 2 + 2.0 * np.sum(right[1:] ** 2, axis=0)).sum(axis=1)
        kept_ok = bool(np.all(kept >= MIN_KEPT_FRACTION * total))
        if not kept_ok:
            worst = (t_half, float(np.min(kept / total)), float("nan"))
            continue
        error = _band_psd_error(right, screen, phi, weight, step_s)
        if error <= PSD_TOLERANCE and width > len(screen):
            error = max(error, _band_psd_error(right, range(width), phi, weight, step_s))
        worst = (t_half, float(np.min(kept / total)), error)
        if error <= PSD_TOLERANCE:
            # ``right`` is a new array (not a view of right_all): no copy needed.
            taps = right[:, 0, 0].copy() if coherence is None else right
            return _Band(taps, kept, total, error), worst
    return None, worst


# ----------------------------------------------------------------------------------------------
# Streams
# ----------------------------------------------------------------------------------------------

class TurbulenceStream(abc.ABC):
    """An unbounded stream of vertical gust velocity at the strips, sampled every ``dt_s``.

    Row k of the concatenated output of :meth:`next` is the gust at t_k = k · dt_s.

    Attributes
    ----------
    model : TurbulenceModel
        The model this stream generates.
    n_strips : int
        [-] Number of strips (output columns).
    dt_s : float
        [s] Output step.
    """

    def __init__(self, model: TurbulenceModel, n_strips: int, dt_s: float):
        self.model = model
        self.n_strips = int(n_strips)
        self.dt_s = float(dt_s)
        self._count = 0

    @property
    def samples_generated(self) -> int:
        """[-] Number of rows returned by :meth:`next` so far."""
        return self._count

    @property
    def time_s(self) -> float:
        """[s] Time of the next row, ``samples_generated · dt_s``."""
        return self._count * self.dt_s

    @property
    def buffer_nbytes(self) -> int:
        """[B] Memory held by the stream (kernels, histories, samples generated ahead)."""
        return 0

    def next(self, n_steps: int) -> np.ndarray:
        """Return the next ``n_steps`` rows of gust velocity.

        Parameters
        ----------
        n_steps : int
            [-] Number of steps, ≥ 0.

        Returns
        -------
        ndarray, shape (n_steps, n_strips)
            [m/s] Vertical gust velocity w at t_k = k · dt_s, k = samples_generated, … (float64,
            C order).  The values do not depend on how a run is split into calls.

        Raises
        ------
        InputError
            ``n_steps`` not an integer ≥ 0.
        """
        n = n_steps if type(n_steps) is int and n_steps >= 0 else _step_count(n_steps)
        out = self._generate(n)
        self._count += n
        return out

    @abc.abstractmethod
    def _generate(self, n: int) -> np.ndarray:
        """Rows samples_generated … samples_generated + n − 1, shape (n, n_strips)."""


class NoTurbulenceStream(TurbulenceStream):
    """w = 0 on every strip (:attr:`TurbulenceModel.NONE`)."""

    def _generate(self, n: int) -> np.ndarray:
        return np.zeros((n, self.n_strips))


class OneMinusCosineStream(TurbulenceStream):
    """Deterministic 1−cos discrete gust (CS-25.341(a) shape), optionally varying along the span.

    w_i(t) = f_i (w0/2) (1 − cos(π s/H)) for 0 ≤ s = U (t − t0) ≤ 2H, else 0.

    Attributes
    ----------
    amplitude_mps : float
        [m/s] w0, the peak where f_i = 1, reached at s = H.
    gradient_m : float
        [m] Gust gradient distance H (half the gust length).
    start_s : float
        [s] t0, when the gust front reaches the strips.
    airspeed_mps : float
        [m/s] U.
    span_factor : ndarray, shape (n_strips,)
        [-] f_i, e.g. :func:`darpa_span_factor`; ones for the spanwise-uniform rule gust.
    """

    def __init__(self, n_strips, dt_s, airspeed_mps, amplitude_mps, gradient_m, start_s,
                 span_factor):
        super().__init__(TurbulenceModel.ONE_MINUS_COSINE, n_strips, dt_s)
        self.airspeed_mps = airspeed_mps
        self.amplitude_mps = amplitude_mps
        self.gradient_m = gradient_m
        self.start_s = start_s
        self.span_factor = span_factor
        self.span_factor.setflags(write=False)

    @property
    def duration_s(self) -> float:
        """[s] Gust duration 2H/U."""
        return 2.0 * self.gradient_m / self.airspeed_mps

    def _generate(self, n: int) -> np.ndarray:
        t = (self._count + np.arange(n)) * self.dt_s
        s = self.airspeed_mps * (t - self.start_s)
        inside = (s >= 0.0) & (s <= 2.0 * self.gradient_m)
        bump = 0.5 * self.amplitude_mps * (1.0 - np.cos(np.pi * s / self.gradient_m))
        shape = np.where(inside, bump, 0.0)
        return shape[:, None] * self.span_factor[None, :]


class _BandSource:
    """Fixed-size batches of one band: white noise → overlap-save FIR (→ interpolator).

    Every FIR batch and every interpolator call has the same size, so the arithmetic (and the
    noise drawn) never depends on how the output is requested.
    """

    def __init__(self, fir: OverlapSaveFilter, rng: np.random.Generator, interpolator=None):
        self.fir, self.rng, self.interp = fir, rng, interpolator
        self._coarse = np.empty((fir.n_outputs, 0), dtype=fir.dtype)
        self._buf = np.empty((fir.n_outputs, 0))
        self._pos = 0

    @property
    def nbytes(self) -> int:
        return (self.fir.nbytes + self._coarse.nbytes + self._buf.nbytes
                + (0 if self.interp is None else self.interp.nbytes))

    def _fir_batch(self) -> np.ndarray:
        fir, draw = self.fir, self.rng.standard_normal
        if not fir.primed:
            fir.prime(draw((fir.n_inputs, 2 * fir.half_length), dtype=fir.dtype))
        return fir.process(draw((fir.n_inputs, fir.batch_samples), dtype=fir.dtype))

    def _refill(self) -> None:
        if self.interp is None:
            self._buf = self._fir_batch()
        else:
            while self._coarse.shape[1] < _INTERP_CHUNK:
                self._coarse = np.concatenate([self._coarse, self._fir_batch()], axis=1)
            self._buf = self.interp.process(self._coarse[:, :_INTERP_CHUNK])
            self._coarse = self._coarse[:, _INTERP_CHUNK:].copy()
        self._pos = 0

    def read_into(self, out: np.ndarray, add: bool) -> None:
        """Write (or add) the next out.shape[0] samples into ``out``, shape (n, n_streams)."""
        done = 0
        while done < out.shape[0]:
            if self._pos >= self._buf.shape[1]:
                self._refill()
            take = min(out.shape[0] - done, self._buf.shape[1] - self._pos)
            chunk = self._buf[:, self._pos:self._pos + take].T
            if add:
                out[done:done + take] += chunk
            else:
                out[done:done + take] = chunk
            done += take
            self._pos += take


class FirTurbulenceStream(TurbulenceStream):
    """Stationary Von Kármán turbulence by matrix square-root FIR and overlap-save (module notes).

    Built by :func:`make_turbulence`; :meth:`with_generator` starts further streams with the same
    kernels.

    Attributes
    ----------
    design : KernelDesign
        Kernel lengths, block sizes, kept variance, PSD error and memory of this stream.
    """

    def __init__(self, model, strip_y_m, dt_s, airspeed_mps, sigma_mps, length_scale_m, rng):
        super().__init__(model, strip_y_m.size, dt_s)
        started = time.perf_counter()
        n = strip_y_m.size
        time_scale = VON_KARMAN_A * length_scale_m / airspeed_mps
        low_candidates = [c * time_scale for c in KERNEL_LENGTHS_IN_TIME_SCALES]
        # Sized for the usual outcome, T = 8 a L/U (module notes, step 3).
        coarse_target = max(COARSE_STEP_TARGET_S, 16.0 * time_scale / MAX_LOW_BAND_TAPS)
        ratio = max(1, int(math.floor(coarse_target / dt_s + 1e-9)))
        coarse_dt = ratio * dt_s
        coherence = (_Coherence(strip_y_m, length_scale_m, airspeed_mps)
                     if model is TurbulenceModel.NON_UNIFORM else None)
        self._n_streams = 1 if model is TurbulenceModel.UNIFORM else n
        matrix_entries = n * n if coherence is not None else 1
        # Refuse before allocating: the low-band block spectrum for the usual T = 8 a L/U (the
        # memory actually allocated is checked again after the design).
        estimate = (_next_pow2(32.0 * time_scale / coarse_dt) // 2 + 1) * matrix_entries * 4
        if estimate > MAX_KERNEL_BYTES:
            raise InputError(
                f"turbulence kernels would take about {estimate / 2**20:.0f} MB (> "
                f"{MAX_KERNEL_BYTES / 2**20:.0f} MB) for {n} strips, L = {length_scale_m} m, "
                f"U = {airspeed_mps} m/s; expected fewer strips or a shorter a L/U"
            )

        def phi(omega):
            return von_karman_psd(omega, sigma_mps, length_scale_m, airspeed_mps)

        if ratio > 1:
            nyq_c = np.pi / coarse_dt
            w1, w2 = SPLIT_BAND[0] * nyq_c, SPLIT_BAND[1] * nyq_c
            # Kaiser-windowed sinc with its cut-off at the coarse Nyquist frequency; the transition
            # runs from ω₂ to 2ω_c − ω₂, the lowest image of ω₂ (width normalised to π/Δ).
            width = 2.0 * (nyq_c - w2) / (np.pi / dt_s)
            # imported here: scipy.signal (it imports scipy.stats) is 1-3 s of every process's start-up
            # that imports the simulation, and only this interpolator design needs it
            from scipy import signal

            n_kaiser, beta = signal.kaiserord(INTERPOLATOR_ATTENUATION_DB, width)
            p = max(1, math.ceil((n_kaiser - 1) / (2 * ratio)))
            g = ratio * signal.firwin(2 * p * ratio + 1, 1.0 / ratio, window=("kaiser", beta))
            interp = PolyphaseInterpolator(0.5 * (g + g[::-1]), ratio)

            def low_weight(omega):
                # cos(π/2) is 6e-17, not 0: make the low band end exactly at ω₂.
                d = np.where(omega < w2, np.cos(_split_angle(omega, w1, w2)), 0.0)
                out = np.zeros_like(omega)
                live = d > 0.0
                out[live] = d[live] / np.abs(interp.gain(omega[live], dt_s))
                return out

            def high_weight(omega):
                return np.sin(_split_angle(omega, w1, w2))

            split = (float(w1), float(w2))
        else:
            interp, split = None, None

            def low_weight(omega):
                return np.ones_like(omega)

        low = _design_band(phi, low_weight, coherence, n, coarse_dt,
                           [[c for c in low_candidates if c <= 8.0 * time_scale],
                            [c for c in low_candidates if c > 8.0 * time_scale]])
        low_half = low.right_taps.shape[0] - 1
        low_block = _next_pow2(max(512, 4 * low_half))
        self._low_fir = OverlapSaveFilter(low.right_taps, low_block, self._n_streams, dtype=_FLOAT)
        low = _Band(None, low.kept, low.total, low.psd_error)             # drop the taps
        if ratio > 1:
            period = 2.0 * np.pi / (w2 - w1)
            high_candidates = [c * period for c in HIGH_BAND_LENGTHS_IN_SPLIT_PERIODS]
            high = _design_band(phi, high_weight, coherence, n, dt_s,
                                [high_candidates[:3], high_candidates[3:]])
            high_half = high.right_taps.shape[0] - 1
            high_block = _next_pow2(max(512, 8 * high_half))
            itemsize = np.dtype(_FLOAT).itemsize
            per_block = (high_block - 2 * high_half) * self._n_streams * itemsize * 3
            blocks = max(1, min(16, _BATCH_BYTES // per_block))
            self._high_fir = OverlapSaveFilter(high.right_taps, high_block, self._n_streams,
                                               blocks_per_batch=blocks, dtype=_FLOAT)
            high = _Band(None, high.kept, high.total, high.psd_error)
        else:
            high, high_half, high_block, self._high_fir = None, 0, 0, None
        # Templates: never run themselves; each stream runs fresh copies sharing their spectra.
        self._interp = interp
        self._coarse_dt, self._ratio = coarse_dt, ratio
        self._start(rng)

        kernel_bytes = self._low_fir.spectrum.nbytes
        if high is not None:
            kernel_bytes += self._high_fir.spectrum.nbytes
        if kernel_bytes > MAX_KERNEL_BYTES:
            raise InputError(
                f"turbulence kernels take {kernel_bytes / 2**20:.0f} MB (> "
                f"{MAX_KERNEL_BYTES / 2**20:.0f} MB) for {n} strips, L = {length_scale_m} m, "
                f"U = {airspeed_mps} m/s, dt = {dt_s} s; expected fewer strips or a shorter a L/U"
            )
        band_var = integrate.quad(phi, 0.0, np.pi / dt_s, limit=500, points=[1.0 / time_scale])[0]
        low_var, image_max = self._low_band_variance(phi)

        def per_strip(values):
            """Scalar kernels (UNIFORM, DISCRETE) give one value for every strip."""
            return np.broadcast_to(np.asarray(values, dtype=float), (n,)).copy()

        low_kept, low_total = per_strip(low.kept), per_strip(low.total)
        high_kept = per_strip(0.0 if high is None else high.kept)
        high_total = per_strip(0.0 if high is None else high.total)
        expected = per_strip(low_var) + high_kept
        expected.setflags(write=False)
        self.design = KernelDesign(
            model=model,
            n_strips=n,
            sigma_mps=sigma_mps,
            length_scale_m=length_scale_m,
            airspeed_mps=airspeed_mps,
            dt_s=dt_s,
            rate_ratio=ratio,
            coarse_dt_s=coarse_dt,
            split_band_radps=split,
            low_half_length_s=low_half * coarse_dt,
            high_half_length_s=high_half * dt_s,
            low_taps=2 * low_half + 1,
            high_taps=0 if high is None else 2 * high_half + 1,
            low_block_size=low_block,
            high_block_size=high_block,
            low_block_step=self._low_fir.step,
            high_block_step=0 if high is None else self._high_fir.step,
            interpolator_taps=0 if interp is None else interp.taps.size,
            interpolator_half_width=0 if interp is None else interp.half_width,
            low_kept_fraction=float(np.min(low_kept / low_total)),
            high_kept_fraction=1.0 if high is None else float(np.min(high_kept / high_total)),
            variance_fraction_kept=float(np.min((low_kept + high_kept)
                                                / (low_total + high_total))),
            low_psd_error=low.psd_error,
            high_psd_error=0.0 if high is None else high.psd_error,
            expected_variance_m2ps2=expected,
            band_variance_m2ps2=float(band_var),
            image_to_target_max=float(image_max),
            clipped_eigenvalue_min=0.0 if coherence is None else float(coherence.clipped_min),
            kernel_bytes=int(kernel_bytes),
            design_time_s=time.perf_counter() - started,
        )

    def _start(self, rng: np.random.Generator) -> None:
        """(Re)start the noise: independent child generators for the low and the high band."""
        try:
            rng_low, rng_high = rng.spawn(2)
        except (TypeError, ValueError) as exc:           # a bit generator without SeedSequence
            raise InputError(f"rng must be a spawnable numpy.random.Generator ({exc})") from None
        if self._high_fir is None:
            self._sources = [_BandSource(self._low_fir.fresh(), rng_low)]
        else:
            self._sources = [_BandSource(self._low_fir.fresh(), rng_low, self._interp.fresh()),
                             _BandSource(self._high_fir.fresh(), rng_high)]
        self._out = np.empty((0, self.n_strips))
        self._out_pos = 0
        self._count = 0

    def with_generator(self, rng: np.random.Generator) -> FirTurbulenceStream:
        """A new stream with this design driven by ``rng``; the kernels are shared, not copied.

        Designing the kernels takes seconds; use this for Monte-Carlo ensembles.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the new stream's noise.

        Returns
        -------
        FirTurbulenceStream
            Starts at sample 0; bitwise equal to ``make_turbulence(...)`` with the same arguments
            and a generator in the same state as ``rng``.
        """
        if not isinstance(rng, np.random.Generator):
            raise InputError(f"rng must be a numpy.random.Generator, got {rng!r}")
        clone = copy.copy(self)
        clone._start(rng)
        return clone

    # -- diagnostics -----------------------------------------------------------------------

    def _interp_gain2(self, omega: np.ndarray) -> np.ndarray:
        """|G(ω)/R|² of the interpolator at the fine rate (1 for a single band)."""
        if self._interp is None:
            return np.ones_like(omega)
        return self._interp.gain(omega, self.dt_s) ** 2

    def _low_band_variance(self, phi):
        """Fine-rate variance of the low band per stream, and the worst image/target PSD ratio.

        The interpolated low band has the time-averaged one-sided PSD |G(ω)/R|² φ_c(ω) on
        0 … π/Δ, φ_c the coarse PSD (periodic in 2ω_c and even).  On the fine rFFT grid of size
        R·B (B the low block size) every bin k maps to coarse bin c(k) = k mod B folded into
        0 … B/2, so G comes from one FFT of the interpolator and the integral is a weighted sum
        of the coarse PSD (Parseval, exact when G = R).  Bins above ω_c are images.
        """
        fir, dtc = self._low_fir, self._coarse_dt
        nf = fir.spectrum.shape[0]
        d_omega = 2.0 * np.pi / (fir.block_size * dtc)
        if fir.spectrum.ndim == 1:
            coarse_psd = ((dtc / np.pi) * fir.spectrum.astype(float) ** 2)[:, None]     # (nf, 1)
        else:
            coarse_psd = np.empty(fir.spectrum.shape[:2])                                # (nf, n)
            for start in range(0, nf, 1024):                  # float64 a chunk at a time
                part = fir.spectrum[start:start + 1024].astype(float)
                coarse_psd[start:start + 1024] = (dtc / np.pi) * np.sum(part**2, axis=2)
        if self._interp is None:
            weights = np.full(nf, d_omega)
            weights[[0, -1]] *= 0.5
            return weights @ coarse_psd, 0.0
        n_fine = fir.block_size * self._ratio
        centre = self._interp.half_width * self._ratio
        g_right = self._interp.taps[centre:] / self._ratio
        gain2 = sp_fft.rfft(_circular_even(g_right, n_fine)).real ** 2            # |G/R|², k ≤ n/2
        k = np.arange(gain2.size)
        folded = k % fir.block_size
        folded = np.minimum(folded, fir.block_size - folded)
        weights = np.full(gain2.size, d_omega)
        weights[[0, -1]] *= 0.5
        per_coarse_bin = np.bincount(folded, weights=weights * gain2, minlength=nf)
        variance = per_coarse_bin @ coarse_psd
        image = k > nf - 1                                      # fine bins above ω_c
        ratio = gain2[image] * coarse_psd.max(axis=1)[folded[image]] / phi(k[image] * d_omega)
        return variance, float(ratio.max()) if ratio.size else 0.0

    def realized_cross_spectrum(self, omega_radps: ArrayLike) -> np.ndarray:
        """Exact one-sided cross-spectral matrix of the generated (time-averaged) process.

        Evaluated from the truncated, tapered kernels in use, the band split and the interpolator
        response: what a very long record converges to.  Compare with
        :func:`flexgust_ros.analysis.spectra.cross_spectral_matrix`.

        Parameters
        ----------
        omega_radps : array_like, shape (n_w,)
            [rad/s] Frequencies, 0 ≤ ω ≤ π/dt_s.

        Returns
        -------
        ndarray, shape (n_w, n_strips, n_strips)
            [(m/s)²/(rad/s)] Real symmetric CSD.

        Raises
        ------
        InputError
            A frequency outside [0, π/dt_s] or not finite.
        """
        omega = np.asarray(omega_radps, dtype=float).reshape(-1)
        bad = ~np.isfinite(omega) | (omega < 0.0) | (omega > np.pi / self.dt_s * (1.0 + 1e-12))
        if np.any(bad):
            raise InputError(
                f"omega_radps must lie in [0, pi/dt_s = {np.pi / self.dt_s:.6g}] rad/s, "
                f"got e.g. {omega[bad][0]!r}"
            )
        total = np.zeros((omega.size, self._n_streams, self._n_streams))
        bands = [(self._low_fir, self._coarse_dt, self._interp_gain2(omega))]
        if self._high_fir is not None:
            bands.append((self._high_fir, self.dt_s, np.ones_like(omega)))
        for fir, step, gain2 in bands:
            h = self._kernel_response(fir, omega, step)          # (n_w,) or (n_w, n_out, n_in)
            if h.ndim == 1:
                total += ((step / np.pi) * gain2 * h**2)[:, None, None] * np.eye(self._n_streams)
            else:
                total += (step / np.pi) * gain2[:, None, None] * np.matmul(h, h.transpose(0, 2, 1))
        if self._n_streams == 1:
            return np.broadcast_to(total, (omega.size, self.n_strips, self.n_strips)).copy()
        return total

    @staticmethod
    def _kernel_response(fir: OverlapSaveFilter, omega: np.ndarray, step_s: float) -> np.ndarray:
        """DTFT of the filter's even kernel at ω, recovered from its block spectrum."""
        half, spectrum = fir.half_length, fir.spectrum
        if spectrum.ndim == 1:
            h = sp_fft.irfft(spectrum.astype(float), n=fir.block_size)[: half + 1]
            return _even_dtft(h, omega, step_s)
        out = np.empty((omega.size,) + spectrum.shape[1:])
        for i in range(spectrum.shape[1]):
            h = sp_fft.irfft(spectrum[:, i, :].astype(float), n=fir.block_size, axis=0)[: half + 1]
            out[:, i, :] = _even_dtft(h, omega, step_s)
        return out

    # -- streaming -------------------------------------------------------------------------

    @property
    def buffer_nbytes(self) -> int:
        return sum(src.nbytes for src in self._sources) + self._out.nbytes

    def _refill_output(self) -> None:
        """Next :data:`_OUTPUT_CHUNK` rows: sum of the bands, strips in columns (fixed size)."""
        acc = np.empty((_OUTPUT_CHUNK, self._n_streams))
        for k, src in enumerate(self._sources):
            src.read_into(acc, add=k > 0)
        self._out = np.repeat(acc, self.n_strips, axis=1) if self._n_streams == 1 else acc
        self._out_pos = 0

    def _generate(self, n: int) -> np.ndarray:
        pos = self._out_pos
        if pos + n <= self._out.shape[0]:                  # fast path: one step per call is cheap
            self._out_pos = pos + n
            return self._out[pos:pos + n].copy()
        result = np.empty((n, self.n_strips))
        done = 0
        while done < n:
            if self._out_pos >= self._out.shape[0]:
                self._refill_output()
            take = min(n - done, self._out.shape[0] - self._out_pos)
            result[done:done + take] = self._out[self._out_pos:self._out_pos + take]
            self._out_pos += take
            done += take
        return result


# ----------------------------------------------------------------------------------------------
# Factory
# ----------------------------------------------------------------------------------------------

def darpa_span_factor(strip_y_m: ArrayLike, span_m: float) -> np.ndarray:
    """Spanwise amplitude factor cos(π y / b) of the "DARPA" non-uniform discrete gust.

    Parameters
    ----------
    strip_y_m : array_like, shape (n_strips,)
        [m] Projected spanwise strip positions, 0 on the centre line.
    span_m : float
        [m] Projected span b; the factor is 1 on the centre line and 0 at y = ±b/2.

    Returns
    -------
    ndarray, shape (n_strips,)
        [-] Factor f_i for ``make_turbulence(..., span_factor=f)``.

    References
    ----------
    SHARPy ``gustvelocityfield.DARPA`` (shape only; docs/physics.md#discrete-gust-shape).
    """
    y = _strip_positions(strip_y_m)
    span = _real_scalar("span_m", span_m, positive=True)
    return np.cos(np.pi * y / span)


def make_turbulence(
    model: TurbulenceModel,
    strip_y_m: ArrayLike,
    dt_s: float,
    airspeed_mps: float,
    *,
    sigma_mps: float | None = None,
    length_scale_m: float | None = None,
    rng: np.random.Generator | None = None,
    amplitude_mps: float | None = None,
    gradient_m: float | None = None,
    start_s: float | None = None,
    span_factor: ArrayLike | None = None,
) -> TurbulenceStream:
    """Build the gust stream for one run.

    Parameters
    ----------
    model : TurbulenceModel
        Gust model.
    strip_y_m : array_like, shape (n_strips,)
        [m] Projected horizontal spanwise position of each strip's gust point at trim; its length
        sets n_strips for every model (NON_UNIFORM also uses the separations).
    dt_s : float
        [s] Output step (the integrator step), MIN_STEP_S ≤ dt_s ≤ MAX_STEP_S and, for the
        stochastic models, dt_s ≤ a L / (2U).
    airspeed_mps : float
        [m/s] True airspeed U > 0 (frozen-turbulence convection speed).
    sigma_mps : float
        [m/s] RMS gust velocity σ > 0.  NON_UNIFORM, UNIFORM, DISCRETE only.
    length_scale_m : float
        [m] Von Kármán integral length scale L > 0.  Stochastic models only.
    rng : numpy.random.Generator
        The only source of randomness: two child generators are spawned from it (which advances
        its spawn counter, not its stream).  Stochastic models only.
    amplitude_mps : float
        [m/s] 1−cos gust amplitude w0 (any sign).  ONE_MINUS_COSINE only.
    gradient_m : float
        [m] Gust gradient distance H > 0.  ONE_MINUS_COSINE only.
    start_s : float, optional
        [s] Time t0 at which the gust starts (default 0).  ONE_MINUS_COSINE only.
    span_factor : array_like, shape (n_strips,), optional
        [-] Per-strip amplitude factor (default ones), e.g. :func:`darpa_span_factor`.
        ONE_MINUS_COSINE only.

    Returns
    -------
    TurbulenceStream
        :class:`FirTurbulenceStream` (stochastic models; designing its kernels takes ~1–3 s),
        :class:`OneMinusCosineStream` or :class:`NoTurbulenceStream`.  NONE ignores every
        keyword argument.

    Raises
    ------
    InputError
        ``model`` not a TurbulenceModel; non-positive or non-finite σ, L, U, dt_s or H; dt_s out
        of range; wrong shapes; ``rng`` not a Generator; a required keyword missing or a keyword
        given that does not apply to ``model``; kernels over :data:`MAX_KERNEL_BYTES`.
    """
    if not isinstance(model, TurbulenceModel):
        raise InputError(
            f"model must be a TurbulenceModel, got {model!r}; allowed: "
            + ", ".join(m.name for m in TurbulenceModel)
        )
    y = _strip_positions(strip_y_m)
    dt = _real_scalar("dt_s", dt_s, positive=True)
    if not MIN_STEP_S <= dt <= MAX_STEP_S:
        raise InputError(f"dt_s must lie in [{MIN_STEP_S}, {MAX_STEP_S}] s, got {dt!r}")
    speed = _real_scalar("airspeed_mps", airspeed_mps, positive=True)
    if model is TurbulenceModel.NONE:
        return NoTurbulenceStream(model, y.size, dt)

    stochastic = {"sigma_mps": sigma_mps, "length_scale_m": length_scale_m, "rng": rng}
    discrete = {"amplitude_mps": amplitude_mps, "gradient_m": gradient_m, "start_s": start_s,
                "span_factor": span_factor}
    foreign = discrete if model in _STOCHASTIC else stochastic
    stray = [k for k, v in foreign.items() if v is not None]
    if stray:
        raise InputError(f"{', '.join(stray)} do not apply to TurbulenceModel.{model.name}")

    if model is TurbulenceModel.ONE_MINUS_COSINE:
        amplitude = _real_scalar("amplitude_mps", amplitude_mps)
        gradient = _real_scalar("gradient_m", gradient_m, positive=True)
        start = 0.0 if start_s is None else _real_scalar("start_s", start_s)
        if span_factor is None:
            factor = np.ones(y.size)
        else:
            factor = np.array(span_factor, dtype=float)
            if factor.shape != y.shape or not np.all(np.isfinite(factor)):
                raise InputError(
                    f"span_factor must be finite with shape {y.shape} (one per strip), got shape "
                    f"{factor.shape}: {factor!r}"
                )
        return OneMinusCosineStream(y.size, dt, speed, amplitude, gradient, start, factor)

    sigma = _real_scalar("sigma_mps", sigma_mps, positive=True)
    length = _real_scalar("length_scale_m", length_scale_m, positive=True)
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng must be a numpy.random.Generator, got {rng!r}")
    dt_max = VON_KARMAN_A * length / (2.0 * speed)
    if dt > dt_max:
        raise InputError(
            f"dt_s = {dt} s is too large for L = {length} m at U = {speed} m/s: "
            f"expected dt_s <= a L/(2U) = {dt_max:.4g} s"
        )
    return FirTurbulenceStream(model, y, dt, speed, sigma, length, rng)
