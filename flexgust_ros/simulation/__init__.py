"""Time-domain gust encounters of the flying wing: the simulator interface and its plants.

Modules
-------
:mod:`.interface`    :class:`Simulator` (what every plant offers), :class:`SimulatorDescription`,
                     :class:`OutputLayout`, :class:`TrimValues`, :class:`Stability`, :class:`PlantKind`
:mod:`.settings`     :class:`TurbulenceSettings`, :class:`SimulationSettings`
:mod:`.snapshot`     :class:`Snapshot`: one step, outputs evaluated when first read
:mod:`.record`       :class:`SimulationRecord`: a batch run's histories, its ``.npz`` file
:mod:`.inputs`       actuators (rate and position limits) and the gust stream, shared by the plants
:mod:`.kinematics`   attitude, heading and position of the reference node
:mod:`.gust_system`  the modal system of the linearized aircraft with its Sears filters
:mod:`.linear`       :class:`LinearPlant`
:mod:`.sensors`      IMUs and strain gauges: exact values of a snapshot, the sampled, noisy, delayed measurement
:mod:`.statistics`   frequency-domain prediction, sampled-system RMS, sampling errors, :class:`BatchRms`

Start with :func:`build_simulator`::

    from flexgust_ros.config import load_aircraft
    from flexgust_ros.simulation import SimulationSettings, build_simulator

    sim = build_simulator(load_aircraft(), SimulationSettings(dt_s=0.01))
    snap = sim.step()
"""

from __future__ import annotations

from ..analysis.operating_point import OperatingPoint
from ..analysis.turbulence import TurbulenceModel
from ..errors import InputError
from .interface import (GUST_QUANTITY, GUST_UNIT, LOAD_QUANTITIES, LOAD_UNITS, RIGID_NAMES, RIGID_UNITS, RMS_OUTPUTS,
                        OutputLayout, PlantKind, Simulator, SimulatorDescription, Stability, TrimValues)
from .kinematics import body_to_flight, world_points
from .linear import LinearPlant
from .nonlinear import NonlinearPlant
from .record import NPZ_KEYS, SimulationRecord, write_npz_atomic
from .settings import MAX_STEP_S, STOCHASTIC_MODELS, SimulationSettings, TurbulenceSettings
from .snapshot import Snapshot
from .statistics import (BatchRms, batch_means_relative_standard_error, frequency_domain_statistics,
                         rms_comparison, rms_relative_standard_error, sampled_output_statistics, transient_s)


def build_simulator(aircraft_or_point, settings: SimulationSettings = SimulationSettings()) -> Simulator:
    """The plant ``settings.plant`` about the trim of an aircraft.

    Parameters
    ----------
    aircraft_or_point : Aircraft or OperatingPoint
        An aircraft (trimmed, linearized and decomposed here: seconds, or milliseconds from the disk
        cache, :meth:`OperatingPoint.solve_cached`) or an operating point already solved
        (:meth:`OperatingPoint.solve`; reuse it for many simulators of one aircraft).
    settings : SimulationSettings
    """
    op = aircraft_or_point if isinstance(aircraft_or_point, OperatingPoint) else OperatingPoint.solve_cached(aircraft_or_point)
    if settings.plant is PlantKind.LINEAR:
        return LinearPlant(op, dt_s=settings.dt_s, turbulence=settings.turbulence, projection=settings.projection)
    if settings.plant is PlantKind.NONLINEAR:
        return NonlinearPlant(op, dt_s=settings.dt_s, turbulence=settings.turbulence, projection=settings.projection)
    raise InputError(f"plant {settings.plant.value!r} is not available")


__all__ = [
    "GUST_QUANTITY", "GUST_UNIT", "LOAD_QUANTITIES", "LOAD_UNITS", "RIGID_NAMES", "RIGID_UNITS", "RMS_OUTPUTS",
    "MAX_STEP_S", "NPZ_KEYS",
    "STOCHASTIC_MODELS", "BatchRms", "LinearPlant", "NonlinearPlant", "OperatingPoint", "OutputLayout", "PlantKind",
    "SimulationRecord", "SimulationSettings", "Simulator", "SimulatorDescription", "Snapshot", "Stability",
    "TrimValues", "TurbulenceModel", "TurbulenceSettings", "batch_means_relative_standard_error", "body_to_flight", "build_simulator",
    "frequency_domain_statistics", "rms_comparison", "rms_relative_standard_error", "sampled_output_statistics",
    "transient_s", "world_points", "write_npz_atomic",
]
