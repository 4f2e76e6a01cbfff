"""Building the node's simulator: at start-up in the node's process, for ``retrim`` in a child process.

:func:`build_simulation` trims, linearizes, analyses the modes and builds the plant (the slow part:
10-40 s); :class:`BuildProcess` runs it in a spawned, niced child process (:func:`build_child`), so
that its LAPACK calls, which hold the GIL for up to a second at a time, do not stall the node's
stream.  The child sends the built plant back pickled, the linear and the nonlinear one alike (a
copy steps bit for bit as the original; the nonlinear plant's sparse factorization is made again
on unpickling, a few milliseconds).  Only the operating point to reuse goes to the child, not the
running plant: the parent pickles what it sends while holding the GIL.  Imports no ROS package.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import threading
import time

from ..errors import FlexgustError
from ..simulation import (OperatingPoint, PlantKind, SimulationSettings, Stability, TurbulenceModel, TurbulenceSettings,
                          build_simulator)
from .params import SimSettings

#: the environment variables that fix the BLAS thread count of a freshly started numpy
BLAS_THREAD_VARS = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


@dataclasses.dataclass
class Built:
    """A simulator and the pieces it was made of (reused by retrim when the aircraft is unchanged)."""

    settings: SimSettings
    aircraft: object
    sim: object
    log: list


def reusable_operating_point(previous: Built | None, settings: SimSettings):
    """The operating point of ``previous`` if ``settings`` have the same aircraft key (file, centre
    pod mass, airspeed), else None."""
    if previous is not None and previous.settings.aircraft_key == settings.aircraft_key:
        return previous.sim.operating_point
    return None


def build_simulation(settings: SimSettings, base_aircraft, reuse: OperatingPoint | None = None) -> Built:
    """Trim, linearize, analyse the modes and build the simulator (the slow part: 10-40 s).

    ``reuse``: the trim, linear model and modes of the same aircraft (:func:`reusable_operating_point`).
    The plant takes one step and is reset before it is returned, so that its first step in the
    stream does not load the nonlinear plant's compiled kernels (0.4 s from numba's cache, about
    10 s when they are compiled for the first time).  ``Built.log`` holds one line per stage.

    Raises FlexgustError (TrimError, UnstableTrimError, ConfigError, InputError) with its reason.
    """
    log = []
    aircraft = base_aircraft.with_center_pod_mass(settings.center_pod_kg).with_airspeed(settings.airspeed_mps)
    turb = TurbulenceSettings(model=TurbulenceModel(settings.gust_model), sigma_mps=settings.sigma_mps,
                              length_scale_m=settings.length_scale_m, seed=settings.seed,
                              amplitude_mps=settings.sigma_mps, gradient_m=settings.gradient_m,
                              start_s=settings.start_s, preview_time_s=settings.preview_time_s,
                              preview_noise_mps=settings.preview_noise_mps)
    # checked before the trim: a bad gust setting (e.g. a preview that is not a whole number of steps) fails at once
    sim_settings = SimulationSettings(plant=PlantKind(settings.plant), dt_s=settings.dt_s, turbulence=turb)
    if reuse is not None:
        op = reuse
        log.append('trim, linear model and modes reused (aircraft unchanged)')
    else:
        op = OperatingPoint.solve_cached(aircraft)
        tr, tm = op.trim, op.timings_s

        def took(stage):
            return f'{tm[stage]:.1f} s' if stage in tm else 'from the cache'

        log.append(f'trim: angle of attack {math.degrees(tr.angle_of_attack_rad):.4f} deg, flap '
                   f'{math.degrees(tr.flap_rad):.4f} deg, thrust {tr.thrust_per_motor_n:.4f} N per motor, tip '
                   f'deflection {tr.tip_deflection_m:.4f} m ({tr.iterations} Newton iterations, residual '
                   f'{tr.residual_norm:.2e}, {took("trim")})')
        log.append(f'linearized: {op.lin.A.shape[0]} states ({took("linearize")})')
        log.append(f'modes: {Stability.of(op.modes).text()} ({took("modes")})')
        if 'cache_load' in tm:
            log.append(f'trim, linear model and modes loaded from the disk cache ({tm["cache_load"]:.2f} s)')
    t0 = time.perf_counter()
    sim = build_simulator(op, sim_settings)
    t1 = time.perf_counter()
    sim.step()
    sim.reset()
    log.append(f'integrator: dt {settings.dt_s:g} s, {sim.description.plant.value} plant, gust '
               f'{settings.gust_model} (sigma {settings.sigma_mps:g} m/s, L {settings.length_scale_m:g} m, seed '
               f'{settings.seed}' + (f', preview {settings.preview_time_s:g} s' if settings.preview_time_s > 0 else '')
               + f') ({t1 - t0:.1f} s; first step {time.perf_counter() - t1:.2f} s)')
    return Built(settings=settings, aircraft=aircraft, sim=sim, log=log)


def build_child(conn, settings, base_aircraft, reuse):
    """Entry point of the retrim process: build, send ``(True, Built)`` or ``(False, message)``.

    It runs niced, with single-threaded BLAS (set by :class:`BuildProcess`), so that it takes the
    spare CPU and not the stream's.
    """
    try:
        os.nice(10)
    except OSError:
        pass
    try:
        result = (True, build_simulation(settings, base_aircraft, reuse))
    except Exception as exc:  # noqa: BLE001 - every failure goes back as one line
        result = (False, f'{type(exc).__name__}: {exc}' if not isinstance(exc, FlexgustError) else str(exc))
    try:
        conn.send(result)
    finally:
        conn.close()


class BuildProcess:
    """``build_simulation`` in a spawned child process (not a thread: the QZ and linear solves of a
    retrim hold the GIL for up to a second at a time, which would stall the stream)."""

    def __init__(self):
        self._procs = set()
        self._lock = threading.Lock()

    def run(self, settings, base_aircraft, previous):
        """Blocks the calling (worker) thread until the child answers; returns the Built.

        ``previous`` (the running Built) gives the operating point to reuse; only that goes to the child.
        Raises FlexgustError with the child's reason (or its exit code when it died).
        """
        ctx = multiprocessing.get_context('spawn')
        recv, send = ctx.Pipe(duplex=False)
        reuse = reusable_operating_point(previous, settings)
        # build_child is pickled by its module name (flexgust_ros.ros.build, never __main__), so the
        # spawned child imports this module, not the node's script
        proc = ctx.Process(target=build_child, args=(send, settings, base_aircraft, reuse), daemon=True,
                           name='flexgust-retrim')
        with self._lock:
            self._procs.add(proc)
        try:
            saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARS}
            os.environ.update({k: '1' for k in BLAS_THREAD_VARS})  # read by the child's numpy import
            try:
                proc.start()
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
            send.close()
            try:
                ok, payload = recv.recv()
            except EOFError:
                raise FlexgustError(f'the retrim process ended without a result (exit code {proc.exitcode})') from None
        finally:
            recv.close()
            proc.join(10)
            with self._lock:
                self._procs.discard(proc)
        if not ok:
            raise FlexgustError(payload)
        return payload

    def terminate(self):
        """End every running child (the node is shutting down)."""
        with self._lock:
            procs = list(self._procs)
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
