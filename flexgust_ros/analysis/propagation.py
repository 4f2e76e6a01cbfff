"""Exact propagation of the real modal form of the linearised aircraft (paper eq. 40).

The linearised aircraft ``A x' + B x = G u``, ``y = C x + D u`` (with a constant, *singular* ``A``:
docs/physics.md#singular-a) is brought to modal form once, from the eigenvectors of the QZ
decomposition of its pencil (:func:`flexgust_ros.analysis.modes.modal_analysis`;
:func:`flexgust_ros.simulation.gust_system.build_gust_system` adds the Sears gust filters and the
static residual of the fast and algebraic directions). This module takes that real modal
state-space, discretises it exactly for piecewise-constant inputs (zero-order hold), and propagates
it fast, either in batch chunks (:class:`ChunkPropagator`) or one step at a time for closed loops
(:class:`Stepper`).

Pipeline::

    ModalSystem(eigenvalues, Bm, Cm, Dm)  continuous, real block-diagonal
    discretize(modal_system, dt_s)        -> DiscreteModalSystem  exact ZOH, closed form per block
    ChunkPropagator(discrete).submit(u)   batch, chunk by chunk, BLAS-bound
    Stepper(discrete).step(u_k) -> y_k    per step (allocation-free with out=)

Symbols
-------
============  =================  ==============================================================
symbol        shape              meaning
============  =================  ==============================================================
``lambda``    (n_z,)             [rad/s] modal eigenvalues
``zeta``      (n_pairs,)         complex modal coordinates of the pairs
``z``         (n_z,)             real modal state (see *State layout*)
``Am..Dm``    —                  real modal state-space ``z' = Am z + Bm u, y = Cm z + Dm u``
``Phi``       (n_z, n_z)         ``expm(Am dt)``, block diagonal
``Gamma``     (n_z, n_u)         ``∫_0^dt expm(Am s) ds Bm`` (ZOH input matrix)
============  =================  ==============================================================

State layout
------------
The real modal state ``z`` is ordered ``[Re zeta_1, Im zeta_1, ..., Re zeta_P, Im zeta_P,
r_1, ..., r_R]``: first the ``P = n_pairs`` complex-conjugate pairs, each represented by the
coordinate ``zeta_j`` of its eigenvalue ``lambda_j = sigma_j + i omega_j`` with
``omega_j > 0``, then the ``R = n_real`` real modes. Because a pair occupies two adjacent float64
slots holding ``(Re zeta, Im zeta)``, the pair part of ``z`` *is* the complex vector ``zeta``
viewed as ``complex128``: the recursion multiplies it by the complex diagonal ``e^{lambda dt}`` in
one vectorised operation, while every matrix product (inputs, outputs) stays a real BLAS call on
the real view. This is why the real 2x2-block form and the "complex half-set, take 2 Re"
form are the same thing here, at the cost of neither: no complex GEMM (4x the flops) and no
packing copies. The 2x2 block of a pair is ``[[sigma, -omega], [omega, sigma]]`` (the
transpose of the ``[[sigma, omega], [-omega, sigma]]`` convention, which would describe
``conj(zeta)``).

References
----------
.. [1] Patil, M. J. and Taylor, D. J., "Gust Response of Highly Flexible Aircraft",
   AIAA 2006-1638, eq. 40 (the linearised descriptor system).
.. [2] docs/physics.md#singular-a (why the modal form comes from QZ, not from -B⁻¹A:
   docs/physics.md#inverse-b-route).
.. [3] scipy.signal.lsim: the ZOH algorithm (augmented-matrix exponential) reduced here to
   closed form per 1x1 / 2x2 block.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from typing import Optional

import numpy as np

from flexgust_ros.errors import InputError

__all__ = [
    "DEFAULT_CHUNK_STEPS",
    "PHI1_SERIES_THRESHOLD",
    "SCAN_BLOCK_STEPS",
    "ChunkPropagator",
    "DiscreteModalSystem",
    "ModalSystem",
    "Stepper",
    "discretize",
    "scan_blocks",
]

PHI1_SERIES_THRESHOLD = 1e-5
"""[-] Below this ``|lambda dt|``, ``phi1(x) = (e^x - 1)/x`` uses its Taylor series.

Four terms leave a truncation error ``|x|^4/120 < 1e-22``; above it the ``expm1``-based formula
is accurate to a few ulp, so there is no cancellation anywhere and ``lambda = 0`` is exact.
"""

DEFAULT_CHUNK_STEPS = 8192
"""[-] Time steps per batch chunk: ~25 MB of work arrays for 300 states, BLAS-efficient."""

SCAN_BLOCK_STEPS = 64
"""[-] Steps per scan block of :func:`scan_blocks` (about sqrt of a chunk): bounds the Python loop
to ~2*64 passes."""

_BUFFER_ALIGNMENT_BYTES = 64
"""[B] Stepper buffers are cache-line aligned so that every Stepper runs the same kernels."""


# ----------------------------------------------------------------------------------------------
# Validation helpers
# ----------------------------------------------------------------------------------------------

def _real_matrix(name, value, shape=None):
    """Return ``value`` as a finite float64 2-D array, checking ``shape`` (None = any)."""
    arr = np.asarray(value)
    if np.iscomplexobj(arr):
        raise InputError(f"{name} must be real, got dtype {arr.dtype}")
    try:
        arr = np.asarray(arr, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a real numeric array: {exc}") from None
    if arr.ndim != 2:
        raise InputError(f"{name} must be 2-D, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f"{name} has a non-finite entry {arr[tuple(bad)]} at index {tuple(bad)}")
    return arr


def _positive_finite(name, value):
    """Return ``value`` as a float, requiring it to be finite and > 0."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a real number, got {value!r}") from None
    if not (math.isfinite(number) and number > 0.0):
        raise InputError(f"{name} must be finite and > 0, got {number!r}")
    return number


def _index_selection(name, selection, n_total):
    """Return ``selection`` (None = all) as an int array of indices into ``range(n_total)``."""
    if selection is None:
        return np.arange(n_total)
    index = np.asarray(selection)
    if index.ndim != 1 or not (index.size == 0 or np.issubdtype(index.dtype, np.integer)):
        raise InputError(f"{name} must be a 1-D sequence of integer indices, got {selection!r}")
    index = index.astype(np.intp)
    if index.size and (index.min() < -n_total or index.max() >= n_total):
        raise InputError(f"{name} indices must lie in [0, {n_total}), "
                         f"got {index.min()}..{index.max()}")
    return index % n_total if n_total else index


def _frozen(arr):
    """Return a read-only, C-contiguous copy of ``arr``."""
    out = np.array(arr, copy=True, order="C")
    out.flags.writeable = False
    return out


def _aligned_zeros(shape, dtype=np.float64):
    """Zero array whose data start on a ``_BUFFER_ALIGNMENT_BYTES`` boundary."""
    dtype = np.dtype(dtype)
    n_bytes = int(np.prod(shape)) * dtype.itemsize
    raw = np.zeros(n_bytes + _BUFFER_ALIGNMENT_BYTES, dtype=np.uint8)
    offset = (-raw.ctypes.data) % _BUFFER_ALIGNMENT_BYTES
    return raw[offset:offset + n_bytes].view(dtype).reshape(shape)


# ----------------------------------------------------------------------------------------------
# Continuous modal system
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ModalSystem:
    """Real block-diagonal modal state-space of a descriptor system.

    ``z' = Am z + Bm u``, ``y = Cm z + Dm u``, with ``Am`` block diagonal: 2x2 blocks
    ``[[sigma, -omega], [omega, sigma]]`` for the complex pairs, then 1x1 blocks (see the module
    docstring, *State layout*). Built from the aircraft's modes by
    :func:`flexgust_ros.simulation.gust_system.build_gust_system`; any modal data will do (e.g. a
    rigid-body integrator, ``lambda = 0``).

    Parameters
    ----------
    eigenvalues_radps : ndarray, shape (n_z,), complex
        [rad/s] eigenvalues of ``Am`` in state order: ``lambda_1, conj(lambda_1), ...,
        lambda_P, conj(lambda_P)`` with ``Im lambda_j > 0``, then the real eigenvalues.
    Bm : ndarray, shape (n_z, n_u)
        [state/input] modal input matrix.
    Cm : ndarray, shape (n_y, n_z)
        [output/state] modal output matrix.
    Dm : ndarray, shape (n_y, n_u)
        [output/input] feedthrough, including the static contribution of the algebraic and
        residualised directions (so the ``omega = 0`` gain is exact).
    residualised_eigenvalues_radps : ndarray, shape (n_res,), complex
        [rad/s] dynamic eigenvalues with ``|lambda| >= cutoff_radps``, folded into ``Dm``.
    cutoff_radps : float or None
        [rad/s] residualisation cutoff used (None: every dynamic mode kept).
    """

    eigenvalues_radps: np.ndarray
    Bm: np.ndarray
    Cm: np.ndarray
    Dm: np.ndarray
    residualised_eigenvalues_radps: np.ndarray = field(
        default_factory=lambda: np.zeros(0, dtype=np.complex128))
    cutoff_radps: Optional[float] = None

    def __post_init__(self):
        lam = np.asarray(self.eigenvalues_radps, dtype=np.complex128)
        if lam.ndim != 1 or not np.isfinite(lam).all():
            raise InputError("eigenvalues_radps must be a finite 1-D array, "
                             f"got shape {lam.shape}")
        n_z = lam.size
        is_complex = lam.imag != 0.0
        n_pairs, odd = divmod(int(is_complex.sum()), 2)
        leading = slice(0, 2 * n_pairs)
        if odd or is_complex[2 * n_pairs:].any() or not is_complex[leading].all():
            raise InputError("eigenvalues_radps must list the complex pairs first, then the real "
                             f"eigenvalues; got imaginary parts {lam.imag}")
        if (lam.imag[0:2 * n_pairs:2] <= 0).any() or \
                (lam[1:2 * n_pairs:2] != np.conj(lam[0:2 * n_pairs:2])).any():
            raise InputError("each complex pair must be (lambda, conj(lambda)) with Im lambda > 0")
        Bm = _real_matrix("Bm", self.Bm)
        n_u = Bm.shape[1]
        if Bm.shape[0] != n_z:
            raise InputError(f"Bm must have shape (n_z={n_z}, n_u), got {Bm.shape}")
        Cm = _real_matrix("Cm", self.Cm)
        if Cm.shape[1] != n_z:
            raise InputError(f"Cm must have shape (n_y, n_z={n_z}), got {Cm.shape}")
        Dm = _real_matrix("Dm", self.Dm, (Cm.shape[0], n_u))
        object.__setattr__(self, "eigenvalues_radps", _frozen(lam))
        object.__setattr__(self, "Bm", _frozen(Bm))
        object.__setattr__(self, "Cm", _frozen(Cm))
        object.__setattr__(self, "Dm", _frozen(Dm))
        object.__setattr__(self, "residualised_eigenvalues_radps",
                           _frozen(np.asarray(self.residualised_eigenvalues_radps, np.complex128)))

    @property
    def n_states(self):
        """int: number of real modal states ``n_z = 2 n_pairs + n_real``."""
        return self.eigenvalues_radps.size

    @property
    def n_pairs(self):
        """int: number of complex-conjugate pairs (2x2 blocks), stored first."""
        return int(np.count_nonzero(self.eigenvalues_radps.imag)) // 2

    @property
    def n_real(self):
        """int: number of real modes (1x1 blocks), stored after the pairs."""
        return self.n_states - 2 * self.n_pairs

    @property
    def n_inputs(self):
        """int: number of inputs ``n_u``."""
        return self.Bm.shape[1]

    @property
    def n_outputs(self):
        """int: number of outputs ``n_y``."""
        return self.Cm.shape[0]

    @property
    def Am(self):
        """ndarray, shape (n_z, n_z): [rad/s] the dense block-diagonal modal state matrix."""
        n_p = self.n_pairs
        lam = self.eigenvalues_radps
        am = np.zeros((self.n_states, self.n_states))
        pair = np.arange(0, 2 * n_p, 2)
        am[pair, pair] = am[pair + 1, pair + 1] = lam[pair].real
        am[pair, pair + 1] = -lam[pair].imag
        am[pair + 1, pair] = lam[pair].imag
        real = np.arange(2 * n_p, self.n_states)
        am[real, real] = lam[real].real
        return am


# ----------------------------------------------------------------------------------------------
# Exact zero-order-hold discretisation
# ----------------------------------------------------------------------------------------------

def _phi1(x):
    """``phi1(x) = (e^x - 1) / x`` elementwise, exact at and near ``x = 0`` (real or complex).

    ``|x| < PHI1_SERIES_THRESHOLD``: ``1 + x/2 + x²/6 + x³/24`` (Horner). Otherwise
    ``e^x - 1`` without cancellation: ``expm1(x)`` for real ``x``; for ``x = a + ib``,
    ``e^x - 1 = expm1(a) cos b - 2 sin²(b/2) + i e^a sin b``.
    """
    x = np.asarray(x)
    out = np.empty_like(x)
    small = np.abs(x) < PHI1_SERIES_THRESHOLD
    xs = x[small]
    out[small] = 1.0 + xs * (1.0 / 2.0 + xs * (1.0 / 6.0 + xs * (1.0 / 24.0)))
    xl = x[~small]
    with np.errstate(over="ignore", invalid="ignore"):
        if np.iscomplexobj(xl):
            a, b = xl.real, xl.imag
            em1 = ((np.expm1(a) * np.cos(b) - 2.0 * np.sin(0.5 * b) ** 2)
                   + 1j * (np.exp(a) * np.sin(b)))
        else:
            em1 = np.expm1(xl)
        out[~small] = em1 / xl
    return out


@dataclass(frozen=True, eq=False)
class DiscreteModalSystem:
    """Exact zero-order-hold discretisation of a :class:`ModalSystem`.

    ``z_{k+1} = Phi z_k + Gamma u_k``, ``y_k = C z_k + D u_k``, with ``u`` constant on
    ``[t_k, t_k + dt)``. ``Phi`` is block diagonal and stored compactly as the complex diagonal
    of the pairs and the real diagonal of the real modes (same state layout as the system).

    Parameters
    ----------
    system : ModalSystem
        The continuous modal system (eigenvalues, ``Cm``, ``Dm``, state map).
    dt_s : float
        [s] time step.
    phi_pairs : ndarray, shape (n_pairs,), complex
        [-] ``exp(lambda_j dt)`` of each pair's representative ``lambda_j`` (Im > 0).
    phi_real : ndarray, shape (n_real,)
        [-] ``exp(lambda_j dt)`` of each real mode.
    Gamma : ndarray, shape (n_z, n_u)
        [state/input] ZOH input matrix.
    """

    system: ModalSystem
    dt_s: float
    phi_pairs: np.ndarray
    phi_real: np.ndarray
    Gamma: np.ndarray

    def __post_init__(self):
        if not isinstance(self.system, ModalSystem):
            raise InputError(f"system must be a ModalSystem, got {type(self.system).__name__}")
        object.__setattr__(self, "dt_s", _positive_finite("dt_s", self.dt_s))
        phi_pairs = np.asarray(self.phi_pairs, dtype=np.complex128)
        phi_real = np.asarray(self.phi_real, dtype=np.float64)
        if phi_pairs.shape != (self.system.n_pairs,) or phi_real.shape != (self.system.n_real,):
            raise InputError(f"phi_pairs/phi_real must have shapes ({self.system.n_pairs},)/"
                             f"({self.system.n_real},), got {phi_pairs.shape}/{phi_real.shape}")
        gamma = _real_matrix("Gamma", self.Gamma, self.system.Bm.shape)
        if not (np.isfinite(phi_pairs).all() and np.isfinite(phi_real).all()):
            raise InputError("phi_pairs/phi_real must be finite")
        object.__setattr__(self, "phi_pairs", _frozen(phi_pairs))
        object.__setattr__(self, "phi_real", _frozen(phi_real))
        object.__setattr__(self, "Gamma", _frozen(gamma))

    @property
    def n_states(self):
        """int: number of real modal states ``n_z``."""
        return self.system.n_states

    @property
    def n_inputs(self):
        """int: number of inputs ``n_u``."""
        return self.system.n_inputs

    @property
    def n_outputs(self):
        """int: number of outputs ``n_y``."""
        return self.system.n_outputs

    @property
    def C(self):
        """ndarray, shape (n_y, n_z): output matrix (``system.Cm``)."""
        return self.system.Cm

    @property
    def D(self):
        """ndarray, shape (n_y, n_u): feedthrough (``system.Dm``)."""
        return self.system.Dm

    @property
    def Phi(self):
        """ndarray, shape (n_z, n_z): dense block-diagonal state-transition matrix.

        A pair block on ``(Re zeta, Im zeta)`` is ``[[Re phi, -Im phi], [Im phi, Re phi]]``.
        Meant for references and interoperability (e.g. ``scipy.signal.dlsim``).
        """
        n_p = self.system.n_pairs
        phi = np.zeros((self.n_states, self.n_states))
        pair = np.arange(0, 2 * n_p, 2)
        phi[pair, pair] = phi[pair + 1, pair + 1] = self.phi_pairs.real
        phi[pair, pair + 1] = -self.phi_pairs.imag
        phi[pair + 1, pair] = self.phi_pairs.imag
        real = np.arange(2 * n_p, self.n_states)
        phi[real, real] = self.phi_real
        return phi


def discretize(system, dt_s):
    """Exact zero-order-hold discretisation of a modal system, in closed form per block.

    Algorithm: to integrate ``zeta' = lambda zeta + b u`` over one step with ``u`` held, the
    scipy ``lsim`` augmented exponential ``expm([[lambda dt, b dt], [0, 0]])`` has the closed
    form ``[[e^{lambda dt}, dt phi1(lambda dt) b], [0, 1]]``, ``phi1(x) = (e^x - 1)/x``::

        zeta_{k+1} = e^{lambda dt} zeta_k + dt phi1(lambda dt) b u_k

    evaluated vectorised over all modes (complex ``lambda`` for the pairs, real for the rest),
    with a Taylor branch for ``|lambda dt| < PHI1_SERIES_THRESHOLD`` so that ``lambda ≈ 0``
    (rigid-body integrators, ``phi1(0) = 1``) is exact and never divides by ``lambda``. A pair
    then maps to the real rows ``Gamma_p + i Gamma_q = dt phi1(lambda dt) (Bm_p + i Bm_q)``.

    Parameters
    ----------
    system : ModalSystem
        Continuous modal system.
    dt_s : float
        [s] time step, finite and > 0.

    Returns
    -------
    DiscreteModalSystem

    Raises
    ------
    InputError
        ``dt_s`` not finite and > 0, or an unstable mode overflowing in one step.
    """
    if not isinstance(system, ModalSystem):
        raise InputError(f"system must be a ModalSystem, got {type(system).__name__}")
    dt = _positive_finite("dt_s", dt_s)
    n_p, n_z = system.n_pairs, system.n_states
    lam = system.eigenvalues_radps
    x_pairs = lam[0:2 * n_p:2] * dt
    x_real = lam[2 * n_p:].real * dt
    with np.errstate(over="ignore"):
        phi_pairs, phi_real = np.exp(x_pairs), np.exp(x_real)
    gamma_pairs = dt * _phi1(x_pairs)
    gamma_real = dt * _phi1(x_real)
    finite = (np.isfinite(phi_pairs).all() and np.isfinite(phi_real).all()
              and np.isfinite(gamma_pairs).all() and np.isfinite(gamma_real).all())
    if not finite:
        raise InputError(f"dt_s = {dt!r} overflows exp(lambda dt) for max Re(lambda) = "
                         f"{lam.real.max():.6g} rad/s: the step is far too long for this mode")
    Bm = system.Bm
    gb = gamma_pairs[:, None] * (Bm[0:2 * n_p:2] + 1j * Bm[1:2 * n_p:2])
    Gamma = np.empty_like(Bm)
    Gamma[0:2 * n_p:2], Gamma[1:2 * n_p:2] = gb.real, gb.imag
    Gamma[2 * n_p:n_z] = gamma_real[:, None] * Bm[2 * n_p:]
    return DiscreteModalSystem(system=system, dt_s=dt, phi_pairs=phi_pairs, phi_real=phi_real,
                               Gamma=Gamma)


# ----------------------------------------------------------------------------------------------
# Batch propagation
# ----------------------------------------------------------------------------------------------

def scan_blocks(u_blocks, z_blocks, phi, phi_block, z_start):
    """Diagonal recursion ``z[k+1] = phi z[k] + u[k]`` over a chunk, vectorised over modes.

    ``u_blocks``/``z_blocks`` are ``(n_blocks, L_b, n)`` views of ``L = n_blocks L_b``
    consecutive steps (real or complex); ``phi_block = phi**L_b``. Writes ``z[k]`` for the
    ``L`` steps of the chunk, starting from ``z[0] = z_start``, and returns ``z[L]``.

    Algorithm (three passes over the chunk, a Python loop of ``2 L_b + n_blocks`` numpy calls
    instead of ``L``):

    1. block-local end values from a zero start, by Horner over each block (all blocks at
       once, the accumulator stays in cache): ``e[b] = sum_i phi**(L_b-1-i) u[b, i]``;
    2. block-start states, a short sequential carry: ``z[b+1, 0] = phi**L_b z[b, 0] + e[b]``;
    3. the recursion itself inside every block from its true start (all blocks at once):
       ``z[b, m] = phi z[b, m-1] + u[b, m-1]``.

    Exact in exact arithmetic, and each step is the same two roundings as the sequential
    recursion, stable mode or not.
    """
    n_blocks, block = z_blocks.shape[:2]
    local_end = u_blocks[:, 0].copy()
    for i in range(1, block):
        local_end *= phi
        local_end += u_blocks[:, i]
    starts = np.empty((n_blocks + 1, phi.size), dtype=z_blocks.dtype)
    starts[0] = z_start
    for b in range(n_blocks):
        np.multiply(starts[b], phi_block, out=starts[b + 1])
        starts[b + 1] += local_end[b]
    z_blocks[:, 0] = starts[:-1]
    for m in range(1, block):
        np.multiply(z_blocks[:, m - 1], phi, out=z_blocks[:, m])
        z_blocks[:, m] += u_blocks[:, m - 1]
    return starts[-1]


def _checked_inputs(u, n_u):
    u = np.asarray(u)
    if u.ndim != 2 or u.shape[1] != n_u or np.iscomplexobj(u):
        raise InputError(f"u must be real with shape (n_steps, n_u={n_u}), got shape {u.shape} "
                         f"dtype {u.dtype}")
    u = np.asarray(u, dtype=np.float64)
    if not np.isfinite(u).all():
        step, column = np.argwhere(~np.isfinite(u))[0]
        raise InputError(f"u has a non-finite value {u[step, column]} at step {step}, "
                         f"input {column}")
    return u


def _checked_chunk(chunk_steps, n_steps=None):
    """Steps per chunk (at most ``n_steps`` if given), rounded up to a multiple of the scan block."""
    if isinstance(chunk_steps, bool) or not isinstance(chunk_steps, (int, np.integer)) \
            or chunk_steps < 1:
        raise InputError(f"chunk_steps must be a positive integer, got {chunk_steps!r}")
    n = int(chunk_steps) if n_steps is None else min(int(chunk_steps), max(n_steps, 1))
    return -(-n // SCAN_BLOCK_STEPS) * SCAN_BLOCK_STEPS


class ChunkPropagator:
    """Stateful batch propagation, chunk by chunk, for callers that make their inputs as they go.

    Each :meth:`submit` of up to ``chunk_steps`` steps runs ``U = u Gamma^T`` and the diagonal scan
    (:func:`scan_blocks`) at once, in the calling thread, and advances :attr:`state`; the output
    product ``y = [Z, u] [C, D]^T`` is queued on one worker thread (``overlap_outputs``), so the
    caller can make the next chunk's inputs and scan it meanwhile. The returned future resolves to
    ``out`` once it holds the outputs; the chunks' products run in submission order. Two work
    buffers alternate: a submit waits for the product of the chunk before last. With
    ``overlap_outputs=False`` everything runs in the caller's thread and the future is already done.
    Use it as a context manager (or call :meth:`close`): leaving waits for the queued products.

    Convention: ``z_{k+1} = Phi z_k + Gamma u_k`` and ``y_k = C z_k + D u_k``: ``y_k`` is the output
    at ``t_k = k dt`` from the state at the *start* of step ``k`` (before the input ``u_k`` acts on
    it) plus the feedthrough of ``u_k``, as in ``scipy.signal.dlsim``. Per chunk::

        U = u_chunk @ Gamma.T                           one BLAS GEMM
        Z: z[k+1] = phi * z[k] + U[k]                   blocked diagonal scan (scan_blocks)
        Y = [Z, u_chunk] @ [C, D].T                     one BLAS GEMM, written into ``out``

    The scan runs on the complex view of the pair columns and the real view of the real columns,
    vectorised over all modes and blocks: ``2 (2 L_b + n_blocks)`` numpy calls per chunk and mode
    kind (~500 for 8192 steps), none per step. Measured alternatives (bench/bench_propagation.py):
    ``scipy.signal.lfilter`` per mode costs 2-3x more, packing included (it needs contiguous complex
    per-mode series, i.e. copies and a transposed layout). Splitting the scan over ``scan_threads``
    threads (numpy releases the GIL in its loops) only ever paid with BLAS itself single-threaded
    (``flexgust_ros.blas.blas_threads(1)``) on a loaded machine: -10% for a whole run, +-0 on a
    quiet one; with multi-threaded BLAS it costs +10-30% (the OpenBLAS workers still hold the cores
    between GEMMs), hence the default of 1. Results are bitwise reproducible run to run on a given
    machine for given ``chunk_steps`` and ``scan_threads`` (fixed operation order; BLAS with a fixed
    thread count); different ``scan_threads`` were also bitwise equal here, which numpy's
    elementwise loops make likely but do not promise. The overlapped output products are the same
    operations on the same data, so the result is bitwise that of the sequential order; the overlap
    pays on two free cores with one OpenBLAS thread (bench/bench_simulation.py).

    Parameters
    ----------
    system : DiscreteModalSystem
    z0 : array_like, shape (n_z,), optional
        Initial modal state (default zero).
    outputs : sequence of int, optional
        Output rows (default all).
    chunk_steps : int
        Most steps per submit (rounded up to a multiple of the scan block).
    scan_threads : int
        Threads sharing the scan (default 1; 2 helps when BLAS runs one thread).
    overlap_outputs : bool
        Output products on a worker thread.
    """

    def __init__(self, system, z0=None, *, outputs=None, chunk_steps=DEFAULT_CHUNK_STEPS, scan_threads=1,
                 overlap_outputs=True):
        if not isinstance(system, DiscreteModalSystem):
            raise InputError(f"system must be a DiscreteModalSystem, got {type(system).__name__}")
        if isinstance(scan_threads, bool) or not isinstance(scan_threads, (int, np.integer)) \
                or scan_threads < 1:
            raise InputError(f"scan_threads must be a positive integer, got {scan_threads!r}")
        self.system = system
        n_z, n_u, n_p = system.n_states, system.n_inputs, system.system.n_pairs
        self._n = (n_z, n_u, n_p, n_z - 2 * n_p)
        self._z = _initial_state(z0, n_z)
        self.outputs = _index_selection("outputs", outputs, system.n_outputs)
        self.chunk_steps = _checked_chunk(chunk_steps)

        # Work arrays. work = [Z | u | pad] and modal_input = [U | pad] have an even number of
        # float64 per row, so that their pair columns view as complex128 (zero pads in Gamma, C).
        chunk = self.chunk_steps
        n_w = n_z + n_u + (n_z + n_u) % 2
        n_zp = n_z + n_z % 2
        self._works = [np.zeros((chunk, n_w)) for _ in range(2 if overlap_outputs else 1)]
        self._pending = [None] * len(self._works)
        self._count = 0
        self._modal_input = np.zeros((chunk, n_zp))
        gamma_t = np.zeros((n_zp, n_u))
        gamma_t[:n_z] = system.Gamma
        self._gamma_t = gamma_t.T
        output_t = np.zeros((self.outputs.size, n_w))
        output_t[:, :n_z] = system.C[self.outputs]
        output_t[:, n_z:n_z + n_u] = system.D[self.outputs]
        self._output_t = output_t.T
        self._u_slot = slice(n_z, n_z + n_u)
        block = SCAN_BLOCK_STEPS
        self._phi_block = (system.phi_pairs ** block, system.phi_real ** block)
        self._z_end = np.empty(n_z)
        # Each scan thread takes a contiguous range of the pairs and one of the real modes.
        self._parts = list(zip(_split(n_p, int(scan_threads)), _split(n_z - 2 * n_p, int(scan_threads))))
        self._scan_pool = ThreadPoolExecutor(max_workers=int(scan_threads)) if scan_threads > 1 else None
        self._out_pool = ThreadPoolExecutor(max_workers=1) if overlap_outputs else None

    @property
    def state(self):
        """Modal state after the last submitted step (a copy)."""
        return self._z.copy()

    def submit(self, u, out=None, *, then=None, checked=False):
        """Propagate the steps ``u`` (shape ``(n, n_u)``, ``n <= chunk_steps``) and queue their outputs.

        ``out`` (shape ``(n, n_outputs)``, float64) receives the outputs; a new array if None.
        ``then(out)``, if given, runs right after the product, on the same thread (the worker, in
        submission order): post-processing that should overlap the next scan too.
        Returns a :class:`concurrent.futures.Future` whose result is ``out``, or ``then(out)``.
        ``checked=True`` skips the input validation (the caller did it).
        """
        n_z, n_u, n_p, n_r = self._n
        if not checked:
            u = _checked_inputs(u, n_u)
        n_k = u.shape[0]
        if not 0 < n_k <= self.chunk_steps:
            raise InputError(f"submit takes 1 to chunk_steps={self.chunk_steps} steps, got {n_k}")
        if out is None:
            out = np.empty((n_k, self.outputs.size))
        elif out.shape != (n_k, self.outputs.size) or out.dtype != np.float64:
            raise InputError(f"out must be float64 with shape {(n_k, self.outputs.size)}, got {out.shape} {out.dtype}")
        slot = self._count % len(self._works)
        self._count += 1
        work = self._works[slot]
        if self._pending[slot] is not None:  # the product of the chunk before last still reads this buffer
            self._pending[slot].result()
            self._pending[slot] = None
        block = SCAN_BLOCK_STEPS
        n_blocks = -(-n_k // block)
        n_k_padded = n_blocks * block
        z, z_end, modal_input = self._z, self._z_end, self._modal_input
        work[:n_k, self._u_slot] = u
        work[n_k:n_k_padded, self._u_slot] = 0.0   # padded steps: zero input, never output
        np.matmul(work[:n_k_padded, self._u_slot], self._gamma_t, out=modal_input[:n_k_padded])
        pair_shape, real_shape = (n_blocks, block, n_p), (n_blocks, block, n_r)
        pair_views = real_views = None
        if n_p:
            pair_views = (
                modal_input[:n_k_padded, :2 * n_p].view(np.complex128).reshape(pair_shape, copy=False),
                work[:n_k_padded, :2 * n_p].view(np.complex128).reshape(pair_shape, copy=False),
                self.system.phi_pairs, self._phi_block[0], z[:2 * n_p].view(np.complex128),
                z_end[:2 * n_p].view(np.complex128))
        if n_r:
            real_views = (
                modal_input[:n_k_padded, 2 * n_p:n_z].reshape(real_shape, copy=False),
                work[:n_k_padded, 2 * n_p:n_z].reshape(real_shape, copy=False),
                self.system.phi_real, self._phi_block[1], z[2 * n_p:], z_end[2 * n_p:])
        scan = partial(_scan_parts, pair_views, real_views)
        if self._scan_pool is None:
            scan(self._parts[0])
        else:
            for _ in self._scan_pool.map(scan, self._parts):
                pass
        # The state after the chunk: the carry, or the row after the last step if padded.
        z[:] = z_end if n_k == n_k_padded else work[n_k, :n_z]
        if self._out_pool is None:
            done = Future()
            done.set_result(_product_into(work[:n_k], self._output_t, out, then))
            return done
        fut = self._out_pool.submit(_product_into, work[:n_k], self._output_t, out, then)
        self._pending[slot] = fut
        return fut

    def close(self):
        """Wait for the queued output products and stop the threads (re-raises a worker error)."""
        try:
            for i, f in enumerate(self._pending):
                if f is not None:
                    self._pending[i] = None
                    f.result()
        finally:
            for pool in (self._scan_pool, self._out_pool):
                if pool is not None:
                    pool.shutdown(wait=True)
            self._scan_pool = self._out_pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _product_into(a, b, out, then=None):
    np.matmul(a, b, out=out)
    return out if then is None else then(out)


def _split(n_items, n_parts):
    """``n_parts`` contiguous slices covering ``range(n_items)`` as evenly as possible."""
    edges = np.linspace(0, n_items, n_parts + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def _scan_parts(pair_views, real_views, part):
    """Run :func:`scan_blocks` on a range of the pairs and a range of the real modes.

    ``*_views = (U blocks, Z blocks, phi, phi**L_b, start state, end state)`` (or None);
    ``part = (pair slice, real slice)``. Writes the end states of those modes.
    """
    for views, modes in ((pair_views, part[0]), (real_views, part[1])):
        if views is not None and modes.stop > modes.start:
            u_v, z_v, phi, phi_block, start, end = views
            end[modes] = scan_blocks(u_v[..., modes], z_v[..., modes], phi[modes],
                                     phi_block[modes], start[modes])


def _initial_state(z0, n_z):
    """Validated float64 copy of the initial modal state (zeros if None)."""
    if z0 is None:
        return np.zeros(n_z)
    z = np.array(z0, dtype=np.float64, copy=True)
    if z.shape != (n_z,):
        raise InputError(f"z0 must have shape (n_z={n_z},), got {z.shape}")
    if not np.isfinite(z).all():
        raise InputError(f"z0 has non-finite entries at {np.flatnonzero(~np.isfinite(z))[:5]}")
    return z


# ----------------------------------------------------------------------------------------------
# Per-step propagation
# ----------------------------------------------------------------------------------------------

def _stepper_copy(system, z0, outputs, w, steps):
    """A :class:`Stepper` of ``system`` at the block ``w`` = [z | u] after ``steps`` steps (unpickling)."""
    stepper = Stepper(system, z0, outputs=outputs)
    stepper._w[:] = w
    stepper._steps = steps
    return stepper


class Stepper:
    """Per-step propagation of a discrete modal system, for closed loops.

    Each :meth:`step` returns ``y_k = C z_k + D u_k`` and then advances
    ``z_{k+1} = Phi z_k + Gamma u_k`` — the convention of :class:`ChunkPropagator`. A step is two BLAS
    GEMVs and three in-place vector operations on preallocated, 64-byte-aligned buffers::

        w = [z | u_k]            (u_k copied into its slot)
        y = [C, D] @ w           GEMV
        g = Gamma @ u_k          GEMV
        zeta *= phi_pairs        complex view of the pair states
        r *= phi_real            real modes
        z += g

    Determinism: two Steppers fed the same inputs give bitwise identical outputs (same kernels,
    same alignment, fixed BLAS threads). Against :class:`ChunkPropagator` they agree to a few ulp per
    step (~1e-14 relative), not bitwise: the batch uses GEMM and the blocked scan, whose
    operation order differs from the sequential GEMV recursion.

    Parameters
    ----------
    system : DiscreteModalSystem
        The discretised modal system.
    z0 : array_like, shape (n_z,), optional
        Initial modal state (default zero); also the state :meth:`reset` returns to.
    outputs : sequence of int, optional
        Output rows returned by :meth:`step` (default all ``n_y``).
    """

    def __init__(self, system, z0=None, *, outputs=None):
        if not isinstance(system, DiscreteModalSystem):
            raise InputError(f"system must be a DiscreteModalSystem, got {type(system).__name__}")
        n_z, n_u, n_p = system.n_states, system.n_inputs, system.system.n_pairs
        rows = _index_selection("outputs", outputs, system.n_outputs)
        self._system = system
        self._outputs = rows
        self._z_initial = _initial_state(z0, n_z)
        self._n_z, self._n_u, self._n_y = n_z, n_u, rows.size
        self._u_shape = (n_u,)
        self._w = _aligned_zeros(n_z + n_u)
        self._z = self._w[:n_z]
        self._u = self._w[n_z:]
        self._z_pairs = self._z[:2 * n_p].view(np.complex128)
        self._z_real = self._z[2 * n_p:]
        self._output_matrix = _aligned_zeros((rows.size, n_z + n_u))
        self._output_matrix[:, :n_z] = system.C[rows]
        self._output_matrix[:, n_z:] = system.D[rows]
        self._gamma = _aligned_zeros((n_z, n_u))
        self._gamma[:] = system.Gamma
        self._phi_pairs = _aligned_zeros(n_p, np.complex128)
        self._phi_pairs[:] = system.phi_pairs
        self._phi_real = _aligned_zeros(n_z - 2 * n_p)
        self._phi_real[:] = system.phi_real
        self._modal_input = _aligned_zeros(n_z)
        self.reset()

    @property
    def system(self):
        """DiscreteModalSystem: the system being propagated."""
        return self._system

    def __reduce__(self):
        # the state, input and pair buffers are views of one aligned block, which pickle would copy
        # apart (the state would then no longer advance); a copy is built anew and given the state
        return (_stepper_copy, (self._system, self._z_initial, self._outputs, self._w.copy(), self._steps))

    @property
    def outputs(self):
        """ndarray, shape (n_sel,), int: output rows returned by :meth:`step`."""
        return self._outputs.copy()

    @property
    def state(self):
        """ndarray, shape (n_z,): copy of the current modal state ``z_k``."""
        return self._z.copy()

    @property
    def steps_taken(self):
        """int: number of steps since construction or the last :meth:`reset`."""
        return self._steps

    def reset(self, z0=None):
        """Return to ``z0`` (default: the constructor's ``z0``) and zero the step counter."""
        self._z[:] = self._z_initial if z0 is None else _initial_state(z0, self._n_z)
        self._u[:] = 0.0
        self._steps = 0

    def step(self, u_k, out=None):
        """Output at the start of the step, then advance the state by one step.

        Parameters
        ----------
        u_k : array_like, shape (n_u,)
            Input held over ``[t_k, t_k + dt)``.
        out : ndarray, shape (n_sel,), float64, C-contiguous, optional
            Where to write ``y_k`` (avoids the one allocation of a step).

        Returns
        -------
        y_k : ndarray, shape (n_sel,)
            ``C z_k + D u_k``.

        Raises
        ------
        InputError
            Wrong shape or non-finite ``u_k`` (the state is left untouched), or a bad ``out``.
        """
        if type(u_k) is not np.ndarray:
            u_k = np.asarray(u_k, dtype=np.float64)
        if u_k.shape != self._u_shape or u_k.dtype.kind == "c":
            raise InputError(f"u_k must be real with shape (n_u={self._n_u},), "
                             f"got shape {u_k.shape} dtype {u_k.dtype}")
        u = self._u
        u[:] = u_k
        if not math.isfinite(u.dot(u)):      # nan/inf (or |u| > 1e154) in one BLAS call
            bad = np.flatnonzero(~np.isfinite(u))
            u[:] = 0.0
            raise InputError(f"u_k must be finite, got {u_k[bad[:5]] if bad.size else 'overflow'} "
                             f"at inputs {bad[:5]} (step {self._steps})")
        if out is None:
            out = np.empty(self._n_y)
        elif not (isinstance(out, np.ndarray) and out.shape == (self._n_y,)
                  and out.dtype == np.float64 and out.flags.c_contiguous):
            raise InputError(f"out must be a C-contiguous float64 array of shape ({self._n_y},)")
        np.dot(self._output_matrix, self._w, out=out)
        np.dot(self._gamma, u, out=self._modal_input)
        np.multiply(self._z_pairs, self._phi_pairs, out=self._z_pairs)
        np.multiply(self._z_real, self._phi_real, out=self._z_real)
        np.add(self._z, self._modal_input, out=self._z)
        self._steps += 1
        return out
