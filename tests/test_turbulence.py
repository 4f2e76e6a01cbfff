"""Fast tests of flexgust_ros.analysis.turbulence: determinism, seams, memory, shapes, errors.

The statistical properties (variance, PSD, coherence, block boundaries in long records) are in
test_turbulence_statistics.py (marked slow).  Here the absence of seams is proved exactly: the
streaming building blocks are compared with one-shot linear convolution / scipy.signal.upfirdn,
and the stream with chunked reads is compared bitwise with the stream read in one call.
"""
import tracemalloc

import numpy as np
import pytest
from scipy import signal

from flexgust_ros.analysis import turbulence as tb
from flexgust_ros.analysis.spectra import (
    GustModel,
    GustSpec,
    VON_KARMAN_A,
    cross_spectral_matrix,
    von_karman_psd,
)
from flexgust_ros.analysis.turbulence import TurbulenceModel, make_turbulence
from flexgust_ros.errors import InputError

FT = 0.3048                      # [m/ft]
AIRSPEED_MPS = 40.0 * FT         # paper §III
L_SHORT_M = 500.0 * FT           # the short length scale: fastest kernel design (≈1 s)
DT_S = 0.01                      # the integrator step: exercises the two-rate scheme (R = 10)


def paper_strip_y_m():
    """Projected y of the 30 strip centres: 240 ft beam, 8 ft strips, outer 40 ft at 10° dihedral.
    """
    inner = np.arange(4.0, 80.0, 8.0)
    outer = 80.0 + np.arange(4.0, 40.0, 8.0) * np.cos(np.radians(10.0))
    half = np.concatenate([inner, outer])
    return np.concatenate([-half[::-1], half]) * FT


STRIP_Y_M = paper_strip_y_m()


def stochastic(model=TurbulenceModel.NON_UNIFORM, seed=1, **kw):
    dt_s = kw.pop('dt_s', DT_S)
    args = dict(sigma_mps=1.0, length_scale_m=L_SHORT_M, rng=np.random.default_rng(seed))
    args.update(kw)
    return make_turbulence(model, STRIP_Y_M, dt_s, AIRSPEED_MPS, **args)


@pytest.fixture(scope='module')
def non_uniform():
    """One NON_UNIFORM design (L = 500 ft, dt = 0.01 s) shared by the tests via with_generator."""
    return stochastic()


# ---------------------------------------------------------------------------------------------
# Building blocks: exact linear convolution, whatever the piece sizes
# ---------------------------------------------------------------------------------------------

def test_paper_geometry():
    """Paper §III: projected span 238.78 ft; outermost strip centres 230.906 ft apart."""
    assert STRIP_Y_M.size == 30
    assert (STRIP_Y_M[-1] - STRIP_Y_M[0]) / FT == pytest.approx(230.906, abs=1e-3)


@pytest.mark.parametrize('matrix', [False, True])
@pytest.mark.parametrize('dtype, tol', [(np.float64, 1e-12), (np.float32, 3e-6)])
def test_overlap_save_equals_linear_convolution(matrix, dtype, tol):
    """Streamed overlap-save output == one-shot np.convolve of the whole input (no seams)."""
    rng = np.random.default_rng(5)
    half, n_in, n_out = 37, 3, 2
    shape = (half + 1, n_out, n_in) if matrix else (half + 1,)
    right = rng.standard_normal(shape)
    taps = np.concatenate([right[:0:-1], right])          # h[−K..K], even
    fir = tb.OverlapSaveFilter(right, block_size=128, n_inputs=n_in, blocks_per_batch=3,
                               dtype=dtype)
    assert fir.step == 128 - 2 * half
    n_batches = 7
    x = rng.standard_normal((n_in, 2 * half + n_batches * fir.batch_samples))
    fir.prime(x[:, :2 * half])
    per = fir.batch_samples
    pieces = [fir.process(x[:, 2 * half + k * per:2 * half + (k + 1) * per])
              for k in range(n_batches)]
    y = np.concatenate(pieces, axis=1)
    # Reference: y[n] = Σ_k h[k] x[n + K − k] over the concatenated input ('valid' part).
    if matrix:
        ref = np.array([sum(np.convolve(x[j], taps[:, i, j], mode='valid') for j in range(n_in))
                        for i in range(n_out)])
    else:
        ref = np.array([np.convolve(x[j], taps, mode='valid') for j in range(n_in)])
    assert y.shape == ref.shape and y.dtype == dtype
    np.testing.assert_allclose(y, ref, rtol=0, atol=tol * np.abs(ref).max())


def test_polyphase_interpolator_equals_upfirdn():
    """Streamed interpolation in uneven pieces == scipy.signal.upfirdn of the whole input."""
    rng = np.random.default_rng(6)
    factor, p = 5, 4
    taps = factor * signal.firwin(2 * p * factor + 1, 1.0 / factor)
    taps = 0.5 * (taps + taps[::-1])
    x = rng.standard_normal((2, 400))
    interp = tb.PolyphaseInterpolator(taps, factor)
    pieces, start = [], 0
    for size in (3, 8, 1, 50, 138, 200):
        pieces.append(interp.process(x[:, start:start + size]))
        start += size
    y = np.concatenate(pieces, axis=1)
    ref = np.array([signal.upfirdn(taps, xi, up=factor) for xi in x])
    # Our fine sample n is upfirdn sample n + 2PR (the documented delay of 2P coarse samples).
    offset = 2 * p * factor
    np.testing.assert_allclose(y, ref[:, offset:offset + y.shape[1]], rtol=0, atol=1e-12)
    assert y.shape[1] == (x.shape[1] - 2 * p) * factor


def test_building_block_errors():
    with pytest.raises(InputError, match=r'block_size must exceed 2K = 8, got 8'):
        tb.OverlapSaveFilter(np.ones(5), 8, 1)
    with pytest.raises(InputError, match='before prime'):
        tb.OverlapSaveFilter(np.ones(5), 16, 1).process(np.zeros((1, 8)))
    with pytest.raises(InputError, match=r'taps must have length 2 P R \+ 1 with R = 3'):
        tb.PolyphaseInterpolator(np.ones(8), 3)


# ---------------------------------------------------------------------------------------------
# Streams: determinism, chunking, memory
# ---------------------------------------------------------------------------------------------

def test_same_seed_is_bitwise_identical_and_seeds_differ(non_uniform):
    a = non_uniform.with_generator(np.random.default_rng(11)).next(30000)
    b = non_uniform.with_generator(np.random.default_rng(11)).next(30000)
    c = non_uniform.with_generator(np.random.default_rng(12)).next(30000)
    assert np.array_equal(a, b)
    assert not np.any(a == c)


def test_factory_and_with_generator_agree(non_uniform):
    """with_generator(rng) gives the stream make_turbulence(..., rng) gives (same noise)."""
    fresh = stochastic(seed=1).next(5000)
    again = non_uniform.with_generator(np.random.default_rng(1)).next(5000)
    np.testing.assert_array_equal(again, fresh)


def test_chunking_independence(non_uniform):
    """next(1000) x 10 == next(10000), and irregular reads across internal batches, bitwise."""
    whole = non_uniform.with_generator(np.random.default_rng(3))
    ref = whole.next(60000)                   # > two high-band batches and interpolator chunks
    chunked = non_uniform.with_generator(np.random.default_rng(3))
    parts = [chunked.next(1000) for _ in range(10)]
    np.testing.assert_array_equal(np.concatenate(parts), ref[:10000])
    sizes = [1, 0, 7, 2999, 23071, 1, 3921]
    for size in sizes:
        parts.append(chunked.next(size))
    parts.append(chunked.next(60000 - 10000 - sum(sizes)))
    out = np.concatenate(parts)
    np.testing.assert_array_equal(out, ref)
    assert chunked.samples_generated == 60000
    assert chunked.time_s == pytest.approx(600.0)


def test_memory_is_bounded(non_uniform):
    """Internal memory does not grow over 1e4 s of flight (1e6 rows × 30 strips = 240 MB)."""
    stream = non_uniform.with_generator(np.random.default_rng(4))
    design = stream.design
    sizes = []
    tracemalloc.start()
    try:
        for k in range(200):
            stream.next(5000)
            sizes.append(stream.buffer_nbytes)
            if k == 19:
                early = tracemalloc.get_traced_memory()[0]
        late = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    # Kernel spectra plus at most one batch ahead per band (the low band's coarse buffer holds
    # between 0 and one FIR batch + one interpolator chunk, so its size fluctuates but is bounded).
    assert max(sizes) < design.kernel_bytes + 40 * 2**20
    assert max(sizes[100:]) < 1.05 * max(sizes[:100])
    assert late - early < 2**20


def test_output_shape_and_dtype(non_uniform):
    stream = non_uniform.with_generator(np.random.default_rng(0))
    w = stream.next(17)
    assert w.shape == (17, 30) and w.dtype == np.float64 and w.flags.c_contiguous
    assert stream.next(0).shape == (0, 30)


def test_uniform_gives_identical_strips():
    stream = stochastic(TurbulenceModel.UNIFORM)
    w = stream.next(40000)
    assert np.all(w == w[:, :1])
    assert np.std(w[:, 0]) > 0.3


def test_discrete_strips_are_independent_streams():
    stream = stochastic(TurbulenceModel.DISCRETE)
    w = stream.next(40000)
    corr = np.corrcoef(w.T)
    # 400 s records with a 17 s time scale: off-diagonal sample correlations are O(0.2) at most.
    assert np.max(np.abs(corr - np.eye(30))) < 0.5
    spectrum = stream.realized_cross_spectrum(np.array([0.1, 1.0, 30.0]))
    assert np.all(spectrum[:, ~np.eye(30, dtype=bool)] == 0.0)


def test_none_gives_zeros():
    stream = make_turbulence(TurbulenceModel.NONE, STRIP_Y_M, DT_S, AIRSPEED_MPS)
    w = stream.next(1234)
    assert w.shape == (1234, 30) and not np.any(w)
    assert stream.samples_generated == 1234


# ---------------------------------------------------------------------------------------------
# Design: the spectrum actually generated is the Houbolt–Sen one over the whole band
# ---------------------------------------------------------------------------------------------

def test_realized_spectrum_matches_houbolt_sen(non_uniform):
    """Exact spectrum of the generated process (truncated kernels, two bands, interpolator)
    against paper eqs. 46–47, from 0.02 rad/s to the Nyquist frequency 314 rad/s.

    Tolerances: 0.5 % on the PSD (kernel truncation ripples at the lowest frequencies, ≤ 0.3 %
    at 0.02 rad/s for L = 500 ft) and 2e-3 on γ.
    """
    design = non_uniform.design
    assert design.rate_ratio == 10 and design.split_band_radps is not None
    omega = np.concatenate([np.geomspace(0.02, 300.0, 60), [np.pi / DT_S]])
    got = non_uniform.realized_cross_spectrum(omega)
    want = cross_spectral_matrix(omega, STRIP_Y_M, 1.0, L_SHORT_M, AIRSPEED_MPS,
                                 GustSpec(GustModel.NON_UNIFORM))
    diag = np.arange(30)
    np.testing.assert_allclose(got[:, diag, diag], want[:, diag, diag], rtol=5e-3)
    norm = np.sqrt(got[:, diag, diag][:, :, None] * got[:, diag, diag][:, None, :])
    norm_want = np.sqrt(want[:, diag, diag][:, :, None] * want[:, diag, diag][:, None, :])
    assert np.max(np.abs(got / norm - want / norm_want)) < 2e-3


def test_design_report(non_uniform):
    """Kept variance ≥ 99.9 % (the requirement is 99.5 %), expected variance = band-limited σ²."""
    d = non_uniform.design
    assert d.variance_fraction_kept >= 0.999
    assert d.low_kept_fraction >= 0.999 and d.high_kept_fraction >= 0.999
    band = d.band_variance_m2ps2
    np.testing.assert_allclose(d.expected_variance_m2ps2, band, rtol=2e-3)
    assert d.image_to_target_max < 1e-6
    assert d.low_half_length_s >= 4 * VON_KARMAN_A * L_SHORT_M / AIRSPEED_MPS
    assert d.n_strips == 30 and d.dt_s == DT_S and d.coarse_dt_s == pytest.approx(0.1)
    assert d.kernel_bytes < 64 * 2**20
    # The band-limited variance is σ² minus the content above π/dt.
    from scipy import integrate
    above = integrate.quad(von_karman_psd, np.pi / DT_S, np.inf,
                           args=(1.0, L_SHORT_M, AIRSPEED_MPS))[0]
    assert band == pytest.approx(0.99998901 - above, rel=1e-6)


def test_single_rate_at_coarse_step():
    """dt ≥ 0.1 s: one band at dt, no interpolator."""
    d = stochastic(TurbulenceModel.UNIFORM, dt_s=0.2).design
    assert d.rate_ratio == 1 and d.high_taps == 0 and d.interpolator_taps == 0
    assert d.expected_variance_m2ps2[0] == pytest.approx(d.band_variance_m2ps2, rel=2e-3)


def test_coarse_sampling_of_a_short_length_scale():
    """dt = 0.5 s with a L/U = 2.2 s (4.4 samples per time scale): the 8 a L/U kernel misses the
    0.5 % PSD criterion, so a longer candidate is taken."""
    stream = make_turbulence(TurbulenceModel.UNIFORM, STRIP_Y_M, 0.5, AIRSPEED_MPS, sigma_mps=1.0,
                             length_scale_m=20.0, rng=np.random.default_rng(0))
    d = stream.design
    time_scale = VON_KARMAN_A * 20.0 / AIRSPEED_MPS
    assert d.low_half_length_s > 12 * time_scale and d.low_psd_error <= tb.PSD_TOLERANCE
    omega = np.linspace(0.0, np.pi / 0.5, 200)
    got = stream.realized_cross_spectrum(omega)[:, 0, 0]
    want = von_karman_psd(omega, 1.0, 20.0, AIRSPEED_MPS)
    assert np.max(np.abs(got / want - 1.0)) < tb.PSD_TOLERANCE


# ---------------------------------------------------------------------------------------------
# One-minus-cosine gust
# ---------------------------------------------------------------------------------------------

def test_one_minus_cosine_shape_peak_duration():
    gradient_m, amplitude, start = 30.0 * FT, 2.5, 1.0          # H = 30 ft: 2H/U = 1.5 s
    dt = 0.005
    factor = tb.darpa_span_factor(STRIP_Y_M, 238.785 * FT)
    stream = make_turbulence(TurbulenceModel.ONE_MINUS_COSINE, STRIP_Y_M, dt, AIRSPEED_MPS,
                             amplitude_mps=amplitude, gradient_m=gradient_m, start_s=start,
                             span_factor=factor)
    w = np.concatenate([stream.next(100), stream.next(1), stream.next(899)])
    t = np.arange(1000) * dt
    s = AIRSPEED_MPS * (t - start)
    expected = np.where((s >= 0) & (s <= 2 * gradient_m),
                        0.5 * amplitude * (1 - np.cos(np.pi * s / gradient_m)), 0.0)
    np.testing.assert_array_equal(w, expected[:, None] * factor[None, :])
    # Peak w0·f_i at t0 + H/U = 1.75 s (sample 350); zero outside [t0, t0 + 2H/U] = [1, 2.5] s.
    assert stream.duration_s == pytest.approx(1.5)
    mid = np.argmax(factor)
    assert np.argmax(w[:, mid]) == 350
    assert w[350, mid] == pytest.approx(amplitude * factor[mid], rel=1e-14)
    nonzero = np.nonzero(w[:, mid])[0]
    assert t[nonzero[0]] > start and t[nonzero[-1]] < start + 1.5
    assert nonzero.size == 299                              # samples strictly inside (1, 2.5) s


def test_darpa_factor_and_uniform_default():
    f = tb.darpa_span_factor(np.array([-1.0, 0.0, 0.5, 1.0]), 2.0)
    np.testing.assert_allclose(f, [0.0, 1.0, np.sqrt(0.5), 0.0], atol=1e-15)
    stream = make_turbulence(TurbulenceModel.ONE_MINUS_COSINE, STRIP_Y_M, 0.01, AIRSPEED_MPS,
                             amplitude_mps=1.0, gradient_m=10.0)
    w = stream.next(300)
    assert np.all(w == w[:, :1]) and w.max() == pytest.approx(1.0, rel=1e-3)


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------

GOOD = dict(sigma_mps=1.0, length_scale_m=L_SHORT_M)


@pytest.mark.parametrize('kwargs, match', [
    (dict(GOOD, sigma_mps=0.0), r'sigma_mps must be a finite real scalar > 0, got 0\.0'),
    (dict(GOOD, sigma_mps=-1.0), r'sigma_mps .* got -1\.0'),
    (dict(GOOD, sigma_mps=float('nan')), r'sigma_mps .* got nan'),
    (dict(GOOD, sigma_mps=[1.0]), r'sigma_mps must be a finite real scalar'),
    (dict(GOOD, length_scale_m=0.0), r'length_scale_m .* > 0, got 0\.0'),
    (dict(GOOD, length_scale_m=-5.0), r'length_scale_m .* got -5\.0'),
    (dict(GOOD, sigma_mps=None), r'sigma_mps must be a finite real scalar > 0, got None'),
    (dict(GOOD, gradient_m=10.0), r'gradient_m do not apply to TurbulenceModel\.NON_UNIFORM'),
])
def test_bad_stochastic_settings(kwargs, match):
    with pytest.raises(InputError, match=match):
        make_turbulence(TurbulenceModel.NON_UNIFORM, STRIP_Y_M, DT_S, AIRSPEED_MPS,
                        rng=np.random.default_rng(0), **kwargs)


@pytest.mark.parametrize('dt, match', [
    (0.0, r'dt_s must be a finite real scalar > 0, got 0\.0'),
    (-0.01, r'dt_s .* got -0\.01'),
    (0.6, r'dt_s must lie in \[0\.001, 0\.5\] s, got 0\.6'),
    (1e-4, r'dt_s must lie in .* got 0\.0001'),
    (float('inf'), r'dt_s .* got inf'),
])
def test_bad_step(dt, match):
    with pytest.raises(InputError, match=match):
        make_turbulence(TurbulenceModel.NON_UNIFORM, STRIP_Y_M, dt, AIRSPEED_MPS,
                        rng=np.random.default_rng(0), **GOOD)


def test_step_too_large_for_length_scale():
    """dt must resolve the gust time scale: dt ≤ a L/(2U) (here 0.55 s for L = 5 m)."""
    match = r'dt_s = 0\.5 s is too large .* expected dt_s <= a L/\(2U\)'
    with pytest.raises(InputError, match=match):
        make_turbulence(TurbulenceModel.UNIFORM, STRIP_Y_M, 0.5, 50.0, sigma_mps=1.0,
                        length_scale_m=5.0, rng=np.random.default_rng(0))


@pytest.mark.parametrize('speed', [0.0, -12.0, float('nan')])
def test_bad_airspeed(speed):
    with pytest.raises(InputError, match='airspeed_mps must be a finite real scalar > 0'):
        make_turbulence(TurbulenceModel.UNIFORM, STRIP_Y_M, DT_S, speed,
                        rng=np.random.default_rng(0), **GOOD)


@pytest.mark.parametrize('y', [np.zeros((3, 2)), np.array([]), np.array([0.0, np.nan]), 'abc'])
def test_bad_strip_positions(y):
    with pytest.raises(InputError, match='strip_y_m must be a'):
        make_turbulence(TurbulenceModel.NONE, y, DT_S, AIRSPEED_MPS)


@pytest.mark.parametrize('rng', [None, 42, np.random.RandomState(0)])
def test_bad_generator(rng):
    with pytest.raises(InputError, match='rng must be a numpy.random.Generator'):
        make_turbulence(TurbulenceModel.DISCRETE, STRIP_Y_M, DT_S, AIRSPEED_MPS, rng=rng, **GOOD)


def test_model_must_be_enum():
    match = r"model must be a TurbulenceModel, got 'non_uniform'; allowed: NON_UNIFORM"
    with pytest.raises(InputError, match=match):
        make_turbulence('non_uniform', STRIP_Y_M, DT_S, AIRSPEED_MPS)


@pytest.mark.parametrize('kwargs, match', [
    (dict(amplitude_mps=1.0), r'gradient_m must be a finite real scalar > 0, got None'),
    (dict(amplitude_mps=1.0, gradient_m=0.0), r'gradient_m .* got 0\.0'),
    (dict(gradient_m=10.0), r'amplitude_mps must be a finite real scalar, got None'),
    (dict(amplitude_mps=1.0, gradient_m=10.0, span_factor=np.ones(29)),
     r'span_factor must be finite with shape \(30,\)'),
    (dict(amplitude_mps=1.0, gradient_m=10.0, sigma_mps=1.0), r'sigma_mps do not apply'),
    (dict(amplitude_mps=1.0, gradient_m=10.0, start_s=float('nan')), r'start_s .* got nan'),
])
def test_bad_one_minus_cosine(kwargs, match):
    with pytest.raises(InputError, match=match):
        make_turbulence(TurbulenceModel.ONE_MINUS_COSINE, STRIP_Y_M, DT_S, AIRSPEED_MPS, **kwargs)


@pytest.mark.parametrize('n', [-1, 2.0, True, None])
def test_bad_step_count(n):
    stream = make_turbulence(TurbulenceModel.NONE, STRIP_Y_M, DT_S, AIRSPEED_MPS)
    with pytest.raises(InputError, match='n_steps must be an integer >= 0'):
        stream.next(n)


def test_kernel_memory_guard():
    """300 strips at L = 2500 ft would need ~6 GB of kernel spectra: refused before allocation."""
    y = np.linspace(-36.0, 36.0, 300)
    with pytest.raises(InputError, match=r'turbulence kernels would take about \d+ MB'):
        make_turbulence(TurbulenceModel.NON_UNIFORM, y, DT_S, AIRSPEED_MPS, sigma_mps=1.0,
                        length_scale_m=2500 * FT, rng=np.random.default_rng(0))
