"""Settings of a simulation run: the plant, the step and the gust (:class:`SimulationSettings`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis.frequency import DEFAULT_PROJECTION, GustProjection
from ..analysis.turbulence import TurbulenceModel
from ..errors import InputError
from ..units import FT_M
from .interface import PlantKind

#: [s] the longest step: the modal cutoff and the Sears poles need dt well below their time scales
MAX_STEP_S = 0.1
#: the stochastic turbulence models (the others are deterministic)
STOCHASTIC_MODELS = (TurbulenceModel.NON_UNIFORM, TurbulenceModel.UNIFORM, TurbulenceModel.DISCRETE)


@dataclass(frozen=True)
class TurbulenceSettings:
    """Gust settings of a run (SI).

    Attributes
    ----------
    model : TurbulenceModel
    sigma_mps : float
        [m/s] RMS gust velocity of the stochastic models.
    length_scale_m : float
        [m] Von Karman length scale L.
    seed : int
        Seed of the turbulence generator (``numpy.random.default_rng(seed)``).
    amplitude_mps, gradient_m, start_s : float
        1-cos gust: [m/s] peak velocity, [m] gradient H (half the gust length), [s] time at which
        the gust front reaches the reference node.
    preview_time_s : float
        [s] T of the gust preview (:attr:`~.snapshot.Snapshot.gust_preview_mps`): the gust each strip
        will meet T later, as a sensor ahead of the wing measures the frozen field convected at the
        airspeed; 0 = no preview.  A multiple of the step dt (checked by :func:`preview_steps`).
    preview_noise_mps : float
        [m/s] standard deviation of white Gaussian noise added to the preview (0 = the exact
        future gust), drawn from its own generator so that the gust itself does not change.
    """

    model: TurbulenceModel = TurbulenceModel.NON_UNIFORM
    sigma_mps: float = FT_M
    length_scale_m: float = 2500 * FT_M
    seed: int = 1
    amplitude_mps: float = FT_M
    gradient_m: float = 30.0
    start_s: float = 1.0
    preview_time_s: float = 0.0
    preview_noise_mps: float = 0.0

    def __post_init__(self):
        if not isinstance(self.model, TurbulenceModel):
            raise InputError(f"turbulence model {self.model!r}: expected one of "
                             f"{', '.join(m.value for m in TurbulenceModel)}")
        for name in ("sigma_mps", "length_scale_m", "gradient_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r}: expected a finite value > 0")
        for name in ("amplitude_mps", "start_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise InputError(f"{name} = {v!r}: expected a finite value")
        for name in ("preview_time_s", "preview_noise_mps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"{name} = {v!r}: expected a finite value >= 0")
        if self.preview_noise_mps > 0 and self.preview_time_s == 0:
            raise InputError(f"preview_noise_mps = {self.preview_noise_mps!r} with preview_time_s = 0: the noise is "
                             "that of a gust preview, which is off; set preview_time_s > 0 or the noise to 0")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError(f"seed = {self.seed!r}: expected an integer >= 0")

    @property
    def stochastic(self):
        return self.model in STOCHASTIC_MODELS

    def kernel_key(self):
        """What the turbulence kernels depend on (a new seed reuses them)."""
        return (self.model, self.sigma_mps, self.length_scale_m)


def preview_steps(preview_time_s, dt_s):
    """The steps P = T / dt of a gust preview of ``preview_time_s`` T; InputError unless T is a
    whole number of steps (to 1e-9 of a step).

    A preview that is not a multiple of dt is refused rather than rounded: the preview at t_k is
    the gust applied at t_(k+P), exactly, and a rounded T would silently be another time.
    """
    steps = round(preview_time_s / dt_s)
    if abs(preview_time_s / dt_s - steps) > 1e-9:
        raise InputError(f"preview_time_s = {preview_time_s!r} s is not a multiple of the step dt = {dt_s!r} s "
                         f"({preview_time_s / dt_s:.6g} steps); the nearest multiple is {steps * dt_s:.6g} s")
    return int(steps)


def check_step(dt_s):
    """``dt_s`` as a float in (0, MAX_STEP_S], else InputError."""
    if isinstance(dt_s, bool) or not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s)
                                      and 0 < dt_s <= MAX_STEP_S):
        raise InputError(f"time step {dt_s!r} s: expected 0 < dt <= {MAX_STEP_S} s")
    return float(dt_s)


@dataclass(frozen=True)
class SimulationSettings:
    """How to simulate: which plant, the step, the gust and how it meets the wing.

    Attributes
    ----------
    plant : PlantKind
    dt_s : float
        [s] constant step, 0 < dt <= :data:`MAX_STEP_S`.
    turbulence : TurbulenceSettings
    projection : GustProjection
        How the vertical gust becomes each strip's normal wash.
    """

    plant: PlantKind = PlantKind.LINEAR
    dt_s: float = 0.01
    turbulence: TurbulenceSettings = TurbulenceSettings()
    projection: GustProjection = DEFAULT_PROJECTION

    def __post_init__(self):
        if not isinstance(self.plant, PlantKind):
            raise InputError(f"plant {self.plant!r}: expected one of {', '.join(p.value for p in PlantKind)}")
        check_step(self.dt_s)
        if not isinstance(self.turbulence, TurbulenceSettings):
            raise InputError(f"turbulence must be a TurbulenceSettings, got {type(self.turbulence).__name__}")
        preview_steps(self.turbulence.preview_time_s, self.dt_s)
        if not isinstance(self.projection, GustProjection):
            raise InputError(f"projection {self.projection!r}: expected one of "
                             f"{', '.join(p.value for p in GustProjection)}")
