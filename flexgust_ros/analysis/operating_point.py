"""The operating point every plant and every gust analysis starts from: trim, linearization, modes."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

from ..cache import cached
from ..config import Aircraft
from .linearize import LinearModel, linearize
from .modes import ModalAnalysis, modal_analysis
from .trim import TrimResult, solve_trim


@dataclass(frozen=True)
class OperatingPoint:
    """A trimmed aircraft, its linearization about the trim (paper eq. 40) and its modes.

    Attributes
    ----------
    trim : TrimResult
    lin : LinearModel
    modes : ModalAnalysis
    timings_s : dict
        [s] wall time of each stage that was computed here (``trim``, ``linearize``, ``modes``),
        or ``cache_load`` alone when :meth:`solve_cached` loaded the point from the disk cache.
    """

    trim: TrimResult
    lin: LinearModel
    modes: ModalAnalysis
    timings_s: dict = field(default_factory=dict, compare=False)

    @property
    def aircraft(self) -> Aircraft:
        return self.trim.aircraft

    @classmethod
    def solve(cls, aircraft: Aircraft, *, trim: TrimResult | None = None, lin: LinearModel | None = None,
              modes: ModalAnalysis | None = None) -> OperatingPoint:
        """Trim ``aircraft`` (TrimError when it cannot be), linearize and decompose; pieces
        given are used as they are (their aircraft must be ``aircraft``)."""
        timings = {}
        t0 = time.perf_counter()
        if trim is None:
            trim = solve_trim(aircraft)
            timings["trim"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        if lin is None:
            lin = linearize(trim)
            timings["linearize"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        if modes is None:
            modes = modal_analysis(lin)
            timings["modes"] = time.perf_counter() - t0
        return cls(trim=trim, lin=lin, modes=modes, timings_s=timings)

    @classmethod
    def solve_cached(cls, aircraft: Aircraft) -> OperatingPoint:
        """:meth:`solve` through the disk cache (:mod:`flexgust_ros.cache`): the same aircraft
        with the same code loads in milliseconds, bit for bit the point solved before."""
        t0 = time.perf_counter()
        op, hit = cached("operating-point", aircraft, lambda: cls.solve(aircraft))
        if hit:
            op = dataclasses.replace(op, timings_s={"cache_load": time.perf_counter() - t0})
        return op
