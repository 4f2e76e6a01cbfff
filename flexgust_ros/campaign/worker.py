"""What runs on a Dask worker: one case at a time, with the operating points of its variants cached.

:func:`run_case` is the task function.  It looks the case's variant up in a per-process cache
(:func:`resources`, keyed by :meth:`~.spec.Variant.key`: the aircraft file, centre-pod mass,
airspeed and altitude), so the trim, linearization and modal decomposition of a variant (seconds)
are computed once per worker process and shared by all of that variant's cases the worker runs,
and so are the plants built about it (the turbulence kernels are designed once) and the
frequency-domain predictions.  A plant is reset to trim before each case (``set_turbulence``), so
a case's result does not depend on which cases ran before it on the same worker.

Every case runs with one OpenBLAS thread (:class:`~flexgust_ros.blas.blas_threads`): one worker
process per core, and the same arithmetic, bit for bit, whichever worker or machine of the same
build runs it.  A case that fails returns its error (type, message, the time of the last good step
for a run that left the model's range) instead of raising, so the campaign goes on.
"""

from __future__ import annotations

import os
import socket
import time
from collections import OrderedDict

import numpy as np

from ..analysis.frequency import psd_integral
from ..analysis.operating_point import OperatingPoint
from ..blas import blas_threads
from ..config import load_aircraft
from ..errors import FlexgustError
from ..simulation import LinearPlant, SimulationSettings, build_simulator, sampled_output_statistics
from ..simulation.settings import TurbulenceSettings
from .analyses import ANALYSIS_FUNCTIONS, WITHOUT_OPERATING_POINT
from .isa import isa_density

#: variants whose operating point (and plants) a worker keeps; a plant with turbulence kernels
#: holds about 60 MB, an operating point about 20 MB
CACHE_VARIANTS = 3

_CACHE: OrderedDict = OrderedDict()


def variant_aircraft(variant):
    """The aircraft of a variant: the file's, with the variant's mass, airspeed and ISA density."""
    a = load_aircraft(variant.aircraft_file)
    if variant.center_pod_mass_kg is not None:
        a = a.with_center_pod_mass(variant.center_pod_mass_kg)
    if variant.airspeed_m_per_s is not None:
        a = a.with_airspeed(variant.airspeed_m_per_s)
    if variant.altitude_m is not None:
        a = a.with_air_density(isa_density(variant.altitude_m))
    return a


class VariantResources:
    """The operating point of one variant and what is built about it, kept by the worker.

    Attributes
    ----------
    operating_point : OperatingPoint or None
    error : Exception or None
        Why the variant has no operating point (e.g. a TrimError), raised again for every case.
    solve_s : float
        [s] wall time of the operating point.
    """

    def __init__(self, variant):
        self.variant = variant
        self.operating_point = None
        self.error = None
        self._simulators = {}
        self._predicted = {}
        t0 = time.perf_counter()
        try:
            self.operating_point = OperatingPoint.solve_cached(variant_aircraft(variant))
        except FlexgustError as exc:
            self.error = exc
        self.solve_s = time.perf_counter() - t0

    def simulator(self, plant, dt_s, turbulence=None):
        """A plant about the operating point (one per plant, step and turbulence kernel); the caller
        sets the case's gust with ``set_turbulence``, which resets it to trim."""
        key = (plant, dt_s, None if turbulence is None or not turbulence.stochastic else turbulence.kernel_key())
        sim = self._simulators.get(key)
        if sim is None:
            settings = SimulationSettings(plant=plant, dt_s=dt_s,
                                          turbulence=turbulence if turbulence is not None else TurbulenceSettings())
            sim = self._simulators[key] = build_simulator(self.operating_point, settings)
        return sim

    def predicted(self, plant, dt_s, turbulence, names):
        """(frequency-domain statistics of ``names``, (RMS, N0 [Hz], 1 - rho(dt)) of the sampled system or
        None for the nonlinear plant) for a stochastic gust; cached (the seed does not matter).

        rho(dt) = R(dt) / R(0) is the correlation of consecutive samples, from the sampled sequence's
        exact PSD phi: 1 - rho = int phi (1 - cos w dt) dw / int phi dw, written with 2 sin^2(w dt / 2)
        so that the small difference from 1 is not lost to rounding."""
        key = (plant, dt_s, turbulence.kernel_key(), names)
        hit = self._predicted.get(key)
        if hit is None:
            sim = self.simulator(plant, dt_s, turbulence)
            sampled = None
            if isinstance(sim, LinearPlant):
                rms, w, psd = sampled_output_statistics(sim, list(names))
                m2 = np.trapezoid(psd * w[:, None] ** 2, w, axis=0)
                var = psd_integral(w, psd)
                decorrelation = psd_integral(w, psd * 2.0 * np.sin(0.5 * w * dt_s)[:, None] ** 2) / var
                sampled = (rms, np.sqrt(m2 / var) / (2.0 * np.pi), decorrelation)
            hit = self._predicted[key] = (sim.predicted_statistics(list(names)), sampled)
        return hit


def resources(variant):
    """(VariantResources of ``variant``, True if it came from the cache)."""
    key = variant.key()
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit, True
    res = VariantResources(variant)
    _CACHE[key] = res
    while len(_CACHE) > CACHE_VARIANTS:
        _CACHE.popitem(last=False)
    return res, False


def clear_cache():
    _CACHE.clear()


def worker_name():
    return f"{socket.gethostname()}:{os.getpid()}"


def run_case(case):
    """Run one case; a dict with its rows or its error (never raises for a FlexgustError).

    Keys: ``case_id``, ``analysis``, ``index``, ``status`` ('ok', 'error', or 'out_of_range' for a
    run that stopped at the edge of the model's range with the rows up to there), ``rows`` (dict
    of columns, or None), ``error_type``, ``error``, ``error_time_s``, ``elapsed_s``,
    ``operating_point_s`` (0 when the variant came from the cache), ``cached``, ``worker``.
    """
    t0 = time.perf_counter()
    out = {"case_id": case.case_id, "analysis": case.analysis, "index": case.index, "status": "ok", "rows": None,
           "error_type": None, "error": None, "error_time_s": None, "worker": worker_name()}
    with blas_threads(1):
        if case.analysis in WITHOUT_OPERATING_POINT:  # e.g. the battery: the simulator node trims itself
            res, cached = None, False
            out["operating_point_s"] = 0.0
        else:
            res, cached = resources(case.variant)
            out["operating_point_s"] = 0.0 if cached else res.solve_s
        out["cached"] = cached
        try:
            if res is not None and res.error is not None:
                raise res.error
            result = ANALYSIS_FUNCTIONS[case.analysis](case, res)
            rows, stopped = result if isinstance(result, tuple) else (result, None)
            out["rows"] = {k: list(v) if not hasattr(v, "tolist") else v.tolist() for k, v in rows.items()}
            if stopped is not None:
                _error(out, stopped, "out_of_range")
        except FlexgustError as exc:
            _error(out, exc, "error")
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def _error(out, exc, status):
    out["status"] = status
    out["error_type"] = type(exc).__name__
    out["error"] = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    t = getattr(exc, "time_s", None)
    out["error_time_s"] = None if t is None else float(t)
