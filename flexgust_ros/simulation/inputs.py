"""What drives a plant, step by step: the flap actuators and the gust stream.

Both are shared by every plant, so the same commands and the same seed give the same applied
deflections and the same gust whichever model of the aircraft is marched.
"""

from __future__ import annotations

import numpy as np

from ..analysis.turbulence import TurbulenceModel, make_turbulence
from ..cache import cached
from ..errors import InputError
from .settings import TurbulenceSettings, preview_steps

#: steps of gust drawn from the turbulence stream at a time by the per-step interface
GUST_BLOCK_STEPS = 4096


def frozen(a):
    """A read-only copy of ``a``."""
    c = np.array(a, dtype=float)
    c.flags.writeable = False
    return c


class Actuators:
    """The flap actuators: a rate limit, then a position limit, per step of dt.

    Parameters
    ----------
    surface_names : tuple of str
    trim_rad : ndarray, shape (n_surfaces,)
        [rad] trim deflections (the start and the reset value).
    deflection_limit_rad, rate_limit_rad_per_s : float
    dt_s : float
    """

    def __init__(self, surface_names, trim_rad, deflection_limit_rad, rate_limit_rad_per_s, dt_s):
        self.surface_names = tuple(surface_names)
        self.trim_rad = frozen(trim_rad)
        self.deflection_limit_rad = float(deflection_limit_rad)
        self.rate_limit_rad_per_s = float(rate_limit_rad_per_s)
        self.dt_s = float(dt_s)
        self._rate_step = self.rate_limit_rad_per_s * self.dt_s
        self._delta = np.zeros(len(self.surface_names))
        self.reset()

    def reset(self):
        self.position_rad = self.trim_rad.copy()
        self.command_rad = self.trim_rad.copy()
        self.applied = frozen(self.position_rad)  # read-only copy handed to snapshots
        self.settled = True  # position == command (or held at the position limit): a step is a no-op

    def command(self, deflection_rad):
        """Set the commanded deflection of every surface [rad]; NaN or infinite commands are refused
        (the last valid command is kept)."""
        d = np.asarray(deflection_rad, dtype=float)
        if d.shape != (len(self.surface_names),):
            raise InputError(f"command has shape {d.shape}: expected ({len(self.surface_names)},) deflections, "
                             f"one per surface {', '.join(self.surface_names)}")
        if not np.all(np.isfinite(d)):
            raise InputError(f"command {d.tolist()} rad is not finite: refused, last valid command kept")
        self.command_rad = d.copy()
        self.settled = False

    def step(self):
        """One step of dt; True when the applied deflection changed (:attr:`applied` is new)."""
        if self.settled:
            return False
        # np.minimum/np.maximum with out= cost a fraction of np.clip on six values
        step = self._rate_step
        c, d = self.position_rad, self._delta
        np.subtract(self.command_rad, c, out=d)
        np.minimum(d, step, out=d)
        np.maximum(d, -step, out=d)
        c += d
        np.minimum(c, self.deflection_limit_rad, out=c)
        np.maximum(c, -self.deflection_limit_rad, out=c)
        if np.array_equal(c, self.applied):
            # settled: the command is reached, or the position limit holds the surface short of it
            self.settled = True
            return False
        self.applied = frozen(c)
        return True

    def held(self, n):
        """Positions over ``n`` steps of the held command, in closed form (rate limit, then position
        limit): the same values as ``n`` calls of :meth:`step`; shape (n, n_surfaces)."""
        c0 = self.position_rad.copy()
        gap = self.command_rad - c0
        k = np.arange(1, n + 1)[:, None]
        path = c0 + np.clip(gap, -k * self._rate_step, k * self._rate_step)
        path = np.clip(path, -self.deflection_limit_rad, self.deflection_limit_rad)
        self.position_rad[:] = path[-1]
        self.applied = frozen(self.position_rad)
        self.settled = bool(np.array_equal(self.position_rad, self.command_rad))
        return path


class GustSource:
    """The gust velocity of every strip, step by step or in blocks, from :class:`TurbulenceSettings`.

    Designing the turbulence kernels takes seconds; they are designed once and reused by every
    :meth:`reset` (a new seed is a new noise stream only) until the model, sigma or the length
    scale change, and kept in the disk cache (:mod:`flexgust_ros.cache`) for the next run.

    Gust preview: with ``preview_time_s`` T = P dt > 0 the source draws the stream P steps ahead
    of what it applies and, after each :meth:`next`, :attr:`preview_mps` is the row it will apply
    P steps later: the field frozen in the air and convected at the airspeed reaches every strip
    T later, which a sensor ahead of the wing (a lidar) measures.  The streams give the same rows
    however they are split into calls, so the look-ahead changes no applied gust, and the
    preview at step k is bit for bit the gust of step k + P (with the noise off).  The preview
    noise comes from a generator spawned from the run's seed after the turbulence's own
    (``Generator.spawn``), so turning it on changes neither the gust nor the preview's exact part.
    """

    def __init__(self, settings: TurbulenceSettings, strip_y_m, dt_s, airspeed_mps):
        if not isinstance(settings, TurbulenceSettings):
            raise InputError(f"turbulence must be a TurbulenceSettings, got {type(settings).__name__}")
        self.settings = settings
        self.strip_y_m = np.asarray(strip_y_m, dtype=float)
        self.dt_s = float(dt_s)
        self.airspeed_mps = float(airspeed_mps)
        self._template = None
        self.reset()

    @property
    def n_strips(self):
        return self.strip_y_m.size

    def _make_stream(self, rng):
        s = self.settings
        U = self.airspeed_mps
        if s.stochastic:
            if self._template is None:
                # a pristine template (never run), designed once per inputs and code: the disk cache
                # keeps it, and with_generator gives the stream make_turbulence would with ``rng``
                def design():
                    return make_turbulence(s.model, self.strip_y_m, self.dt_s, U, sigma_mps=s.sigma_mps,
                                           length_scale_m=s.length_scale_m, rng=np.random.default_rng(0))

                inputs = (*s.kernel_key(), self.strip_y_m.tobytes(), self.dt_s, U)
                self._template, _ = cached("turbulence", inputs, design)
            return self._template.with_generator(rng)
        if s.model is TurbulenceModel.ONE_MINUS_COSINE:
            return make_turbulence(s.model, self.strip_y_m, self.dt_s, U, amplitude_mps=s.amplitude_mps,
                                   gradient_m=s.gradient_m, start_s=s.start_s)
        return make_turbulence(s.model, self.strip_y_m, self.dt_s, U)

    def reset(self, settings: TurbulenceSettings | None = None):
        """Back to the start of the encounter, optionally with new settings."""
        if settings is not None and not isinstance(settings, TurbulenceSettings):
            raise InputError(f"turbulence must be a TurbulenceSettings, got {type(settings).__name__}")
        s = self.settings if settings is None else settings
        self.preview_steps = preview_steps(s.preview_time_s, self.dt_s)  # before any change: refused, nothing changed
        if s.kernel_key() != self.settings.kernel_key():
            self._template = None
        self.settings = s
        rng = np.random.default_rng(s.seed)
        self.stream = self._make_stream(rng)
        # spawned after the stream's own children: the gust does not depend on whether it is drawn
        self._noise = rng.spawn(1)[0] if s.preview_noise_mps > 0 else None
        self._noise_mps = float(s.preview_noise_mps)
        self._buffer = np.zeros((0, self.n_strips))
        self._pos = 0
        #: the preview (n_strips,) [m/s] of the step last returned by :meth:`next` (None: no preview)
        self.preview_mps = None

    def _ahead(self, n):
        """At least ``n`` rows buffered from the next one on (drawn in blocks of GUST_BLOCK_STEPS)."""
        have = self._buffer.shape[0] - self._pos
        if have < n:
            self._buffer = np.concatenate((self._buffer[self._pos:], self.stream.next(max(GUST_BLOCK_STEPS, n - have))))
            self._pos = 0

    def next(self):
        """The gust of the next step (n_strips,), drawn from the stream in blocks; with a preview
        also sets :attr:`preview_mps`, the gust of the step P later (plus the preview noise)."""
        p = self.preview_steps
        if self._pos + p >= self._buffer.shape[0]:
            self._ahead(p + 1)
        g = self._buffer[self._pos]
        if p:
            w = self._buffer[self._pos + p]
            if self._noise is not None:
                w = w + self._noise_mps * self._noise.standard_normal(self.n_strips)
            self.preview_mps = w
        self._pos += 1
        return g

    def take(self, n):
        """The gust of the next ``n`` steps (n, n_strips), continuing :meth:`next` (a preview and its
        noise advance alike; :attr:`preview_mps` is cleared: it belongs to no step of a block)."""
        p = self.preview_steps
        if p:
            self._ahead(n + p)
            out = self._buffer[self._pos:self._pos + n].copy()
            self._pos += n
            if self._noise is not None:
                self._noise.standard_normal((n, self.n_strips))  # the noise of those steps, not needed
            self.preview_mps = None
            return out
        out = np.empty((n, self.n_strips))
        have = min(n, self._buffer.shape[0] - self._pos)
        out[:have] = self._buffer[self._pos:self._pos + have]
        self._pos += have
        if have < n:
            out[have:] = self.stream.next(n - have)
        return out
