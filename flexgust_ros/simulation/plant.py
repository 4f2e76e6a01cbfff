"""What every plant shares: actuators, gust stream, flight path, thrust, time and settings (:class:`Plant`).

A plant subclass builds its :attr:`~.interface.Simulator.description`, calls :meth:`Plant._set_up_inputs`
and implements :meth:`Plant._reset_state` (its own state back to trim), ``step``, ``shape_m`` and
``predicted_statistics``; the inputs, their validation and the bookkeeping live here once, so the same
commands and seed give both plants the same applied deflections, thrust and gust.
"""

from __future__ import annotations

import abc
import dataclasses

import numpy as np

from ..errors import InputError
from .inputs import Actuators, GustSource, frozen
from .interface import Simulator
from .kinematics import FlightPath
from .settings import TurbulenceSettings


class Plant(Simulator):
    """A :class:`~.interface.Simulator` with the shared inputs (module docstring)."""

    def _set_up_inputs(self, turbulence: TurbulenceSettings):
        d = self.description
        tr = d.trim
        self._actuators = Actuators(d.surface_names, tr.controls_rad, d.deflection_limit_rad, d.rate_limit_rad_per_s,
                                    d.dt_s)
        self._gust = GustSource(turbulence, d.strip_y_m, d.dt_s, self.operating_point.aircraft.flight.airspeed_m_per_s)
        self._path = FlightPath(d.dt_s)
        self._k = 0
        self._thrust_view = frozen(tr.thrust_n)

    @abc.abstractmethod
    def _reset_state(self):
        """The plant's own state back to trim at t = 0 (the inputs are reset by the caller)."""

    def _thrust_changed(self, thrust_n):
        """Hook: the plant takes a new thrust [N] (validated, read-only)."""

    def _restart(self):
        self._k = 0
        self._actuators.reset()
        self._path.reset()
        self._reset_state()
        self.thrust_n = self.description.trim.thrust_n

    # ------------------------------------------------------------------ the interface
    def reset(self, seed=None):
        if seed is not None:
            self._gust.reset(dataclasses.replace(self._gust.settings, seed=seed))
        else:
            self._gust.reset()
        self._restart()

    @property
    def turbulence_settings(self):
        return self._gust.settings

    def set_turbulence(self, turbulence: TurbulenceSettings):
        """Replace the gust settings and :meth:`reset`; the turbulence kernels are redesigned only if
        the model, sigma or the length scale changed (a new seed reuses them)."""
        self._gust.reset(turbulence)
        self._restart()

    @property
    def stream(self):
        """The turbulence stream of the run (:mod:`flexgust_ros.analysis.turbulence`)."""
        return self._gust.stream

    @property
    def k(self):
        return self._k

    @property
    def thrust_n(self):
        return self._thrust_view

    @thrust_n.setter
    def thrust_n(self, value):
        d = self.description
        t = np.array(value, dtype=float)
        if t.shape != (len(d.motor_names),) or not np.all(np.isfinite(t)):
            raise InputError(f"thrust {t.tolist()} N: expected {len(d.motor_names)} finite values, one per motor "
                             f"{', '.join(d.motor_names)}")
        self._thrust_view = frozen(t)
        self._thrust_changed(self._thrust_view)

    @property
    def command_rad(self):
        return self._actuators.command_rad

    @property
    def controls_rad(self):
        return self._actuators.applied

    def command(self, deflection_rad):
        self._actuators.command(deflection_rad)

    def settings(self):
        s = self.turbulence_settings
        d = dataclasses.asdict(s)
        d["model"] = s.model.value
        d["seed"] = int(s.seed)
        d["dt_s"] = self.description.dt_s
        a = self.operating_point.aircraft
        d["center_pod_kg"] = a.center_pod_mass_kg
        d["airspeed_m_per_s"] = a.flight.airspeed_m_per_s
        d["projection"] = self.projection.value
        d["midspan_node"] = self.description.midspan_node
        d["plant"] = self.description.plant.value
        return d
