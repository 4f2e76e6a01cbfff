"""``flexgust simulate``: a time-domain gust encounter from the command line (docs/cli.md#flexgust-simulate).

This module checks every argument (before the seconds-long set-up), runs a
:class:`~flexgust_ros.simulation.Simulator` in batch and writes the report, the JSON document
(``--json``), the result file streamed while the run goes (``--out``), the arrays (``--npz``) and
the rerun recording (``--rrd``).

``--json`` (stochastic gust models) compares the time-domain RMS of the perturbation about trim of
the midspan bending moment, the midspan shear and the tip vertical velocity with the paper's
frequency-domain prediction for the same settings and modal cutoff
(:func:`~flexgust_ros.simulation.rms_comparison`): ratio, and the standard error of the
time-domain RMS for the record length used, Var(sigma_hat^2)/sigma^4 = (2/T) int rho^2 d tau from
the output PSD.  The first 10 slowest time constants (about 200 s) are left out, or half the
record if it is shorter than 400 s (then ``transient_included`` is true).

``--out FILE`` streams every time history into an Arrow IPC stream
(:class:`~flexgust_ros.recording.results.ResultsWriter`), chunk by chunk as the plant computes them:
the run keeps no record in memory, and a run that is interrupted (Ctrl-C: exit status 130 and one
line naming the file and the steps it holds; or killed) or stopped by the plant leaves a readable
file with every chunk done.  ``--npz FILE`` writes :data:`~flexgust_ros.simulation.NPZ_KEYS`
(uncompressed: the whole record is held in memory, for short runs), through a temporary file
renamed on success; ``--rrd FILE`` likewise.  ``--sensors FILE`` feeds every snapshot to a
:class:`~flexgust_ros.simulation.sensors.SensorHistory`: with ``--out`` its samples go into the same
record batches (columns ``imu/...``, ``strain/...``; the history holds one chunk of rows), with
``--npz`` it keeps them all for the ``.npz``.  Every path is checked before the run, and no two may
name the same file.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..analysis.gust_models import TurbulenceModel
from ..errors import InputError
from ..units import FT_M, KEY_UNITS, LBM_KG, UNIT_KEYS
from .common import add_center_pod_option, add_common_options, aircraft_from_args
from .validate import finite, integer, positive, writable_file

NAME = "simulate"
HELP = "time-domain gust encounter: loads, motion and RMS against the frequency domain; result files"

#: the names of ``--gust-model``
GUST_MODELS = tuple(m.value for m in TurbulenceModel)
MAX_DURATION_S = 48 * 3600.0
#: an --npz record larger than this in memory is refused before the run
MAX_NPZ_BYTES = 2 * 2**30
#: outputs compared in --json, with their JSON keys
COMPARED = (("midspan_bending_moment", "midspan_bending_moment"), ("midspan_shear", "midspan_shear"),
            ("tip_vertical_velocity", "tip_vz"))
#: outputs that show the nonlinearity, reported beside them (names of flexgust_ros.simulation.geometry; the
#: right tip and outer panel: the gusts of this command are spanwise symmetric on average)
GEOMETRY_REPORTED = (("tip_deflection", "dz@{n}"), ("tip_twist", "twist@{n}"), ("outer_panel_dihedral", "dihedral@r"),
                     ("angle_of_attack", "alpha"))
#: names of --plant
PLANTS = ("linear", "nonlinear")


def add_parser(sub):
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    add_common_options(p)
    add_center_pod_option(p)
    p.add_argument("--duration-s", type=float, default=60.0, metavar="T", help="simulated time [s] (default 60)")
    p.add_argument("--dt-s", type=float, default=0.01, metavar="DT", help="time step [s], 0 < DT <= 0.1 (default 0.01)")
    p.add_argument("--gust-model", default=TurbulenceModel.NON_UNIFORM.value, metavar="MODEL",
                   help=f"{', '.join(GUST_MODELS)} (default {TurbulenceModel.NON_UNIFORM.value})")
    p.add_argument("--length-scale-ft", type=float, default=2500.0, metavar="L",
                   help="turbulence length scale [ft] (default 2500)")
    p.add_argument("--sigma-fps", type=float, default=1.0, metavar="S", help="RMS gust velocity [ft/s] (default 1)")
    p.add_argument("--gust-amplitude-fps", type=float, default=1.0, metavar="A",
                   help="1-cos gust amplitude [ft/s] (default 1)")
    p.add_argument("--gust-gradient-ft", type=float, default=30.0, metavar="H",
                   help="1-cos gust gradient distance [ft] (default 30)")
    p.add_argument("--gust-start-s", type=float, default=1.0, metavar="T0", help="1-cos gust start [s] (default 1)")
    p.add_argument("--seed", type=int, default=1, metavar="N", help="turbulence seed (default 1)")
    p.add_argument("--plant", default="linear", metavar="PLANT",
                   help="linear (the linearized aircraft, exact modal steps) or nonlinear (the full model marched "
                        "implicitly, about 30x slower) (default linear)")
    p.add_argument("--rrd", metavar="FILE", help="write a rerun recording (.rrd)")
    p.add_argument("--rrd-rate-hz", type=float, default=50.0, metavar="HZ",
                   help="3-D frames per simulated second in --rrd (default 50)")
    p.add_argument("--out", metavar="FILE",
                   help="stream every time history to an Arrow IPC stream file (.arrows) while the run goes")
    p.add_argument("--npz", metavar="FILE", help="write the time histories to a NumPy .npz file (short runs: the "
                                                 "whole record is held in memory)")
    p.add_argument("--sensors", metavar="FILE",
                   help="simulate the IMUs and strain gauges of a sensor file (config/sensors.yaml); their samples go "
                        "to --out (streamed, in the same batches) and --npz (the run then steps one snapshot at a "
                        "time)")
    return p


def check_arguments(args):
    """All argument checks that need no model (fast); returns the derived settings."""
    from ..analysis.turbulence import MIN_STEP_S
    from ..simulation import MAX_STEP_S

    dt = finite(args.dt_s, "--dt-s", above=0.0, at_most=MAX_STEP_S, what=f"a time step 0 < dt <= {MAX_STEP_S} s")
    finite(dt, "--dt-s", at_least=MIN_STEP_S, what=f"at least {MIN_STEP_S} s (the turbulence kernel limit)")
    duration = finite(args.duration_s, "--duration-s", above=0.0, at_most=MAX_DURATION_S,
                      what=f"a duration 0 < T <= {MAX_DURATION_S:.0f} s (48 h)")
    n_steps = int(round(duration / dt))
    if n_steps < 1:
        raise InputError(f"--duration-s {duration!r} is shorter than one step of {dt!r} s")
    if args.gust_model not in GUST_MODELS:
        raise InputError(f"--gust-model {args.gust_model!r}: expected one of {', '.join(GUST_MODELS)}")
    if args.plant not in PLANTS:
        raise InputError(f"--plant {args.plant!r}: expected one of {', '.join(PLANTS)}")
    sigma = positive(args.sigma_fps, "--sigma-fps", what="a finite RMS gust velocity > 0 ft/s")
    length = positive(args.length_scale_ft, "--length-scale-ft", what="a finite length scale > 0 ft")
    amplitude = finite(args.gust_amplitude_fps, "--gust-amplitude-fps", what="a finite amplitude in ft/s")
    gradient = positive(args.gust_gradient_ft, "--gust-gradient-ft", what="a finite gradient > 0 ft")
    start = finite(args.gust_start_s, "--gust-start-s", at_least=0.0, what="a finite start time >= 0 s")
    integer(args.seed, "--seed", at_least=0, what="an integer >= 0")
    rate = positive(args.rrd_rate_hz, "--rrd-rate-hz", what="a finite rate > 0 Hz")
    out = writable_file(args.out, "--out") if args.out else None
    npz = writable_file(args.npz, "--npz") if args.npz else None
    rrd = writable_file(args.rrd, "--rrd") if args.rrd else None
    files = [(option, text, path) for option, text, path in (("--out", args.out, out), ("--npz", args.npz, npz),
                                                             ("--rrd", args.rrd, rrd)) if path is not None]
    for i, (option, text, path) in enumerate(files):
        for other, _, other_path in files[i + 1:]:
            if path.resolve() == other_path.resolve():
                raise InputError(f"{option} and {other} name the same file {text!r}")
    if npz is not None:
        per_step = 8 * (4 * 60 + 9 + 3 + 3 + 30 + 6 + 31 + 3)  # loads, rigid, attitude, position, gust, flaps, vz, t
        need = n_steps * per_step
        if need > MAX_NPZ_BYTES:
            raise InputError(f"--npz of {n_steps} steps would hold about {need / 2**30:.1f} GB in memory (more than "
                             f"{MAX_NPZ_BYTES / 2**30:.0f} GB): use --out (streamed), shorten --duration-s or raise "
                             "--dt-s")
    sensors = None
    if args.sensors is not None:
        from ..simulation.sensors import load_sensor_settings

        from ..simulation.sensors import sample_divisor

        sensors = load_sensor_settings(args.sensors)
        for group in ("imu", "strain"):  # the stations are checked against the plant once it is built
            sample_divisor(getattr(sensors, group).sample_rate_hz, dt, group)
    if out is not None:
        from ..recording.results import require_pyarrow

        require_pyarrow()  # refuse a missing pyarrow before the run
    if rrd is not None:
        from ..recording.rerun_sink import require_rerun

        require_rerun()  # refuse a missing rerun-sdk before the run
    return {"dt_s": dt, "duration_s": duration, "n_steps": n_steps, "sigma_mps": sigma * FT_M,
            "length_scale_m": length * FT_M, "amplitude_mps": amplitude * FT_M, "gradient_m": gradient * FT_M,
            "start_s": start, "rrd_rate_hz": rate, "out": out, "npz": npz, "rrd": rrd, "sensors": sensors}


class _Progress:
    """A one-line progress bar on stderr, only when stderr is a terminal."""

    def __init__(self, total_s, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.total_s = total_s
        self.t0 = time.perf_counter()
        self._last = -1.0

    def __call__(self, done, total):
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.2 and done < total:
            return
        self._last = now
        frac = done / total
        bar = "#" * int(30 * frac)
        wall = now - self.t0
        self.stream.write(f"\rsimulate [{bar:<30}] {100 * frac:5.1f} %  t = {frac * self.total_s:9.1f} s  "
                          f"{frac * self.total_s / max(wall, 1e-9):7.0f}x real time")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()

    def end_line(self):
        """End an unfinished progress line (before a message on the same stream)."""
        if self.enabled and self._last >= 0.0:
            self.stream.write("\n")
            self.stream.flush()


def _temporary_beside(path):
    from ..simulation.record import umask_mode

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, umask_mode())
    return Path(tmp)


def run(args):
    """The ``simulate`` command; returns the JSON document (``--json``) or None.

    A run that the plant stops (OutOfRangeError, NewtonConvergenceError: a named FlexgustError)
    writes its files up to the last good step, reports the same document with ``"stopped"`` set
    (its message and time), and ends with exit status 1.  Ctrl-C during the run closes the
    ``--out`` file with every chunk done, prints one line naming it and the steps it holds, and
    ends with exit status 130 (the ``--npz`` and ``--rrd`` files are not written).
    """
    from ..blas import blas_threads
    from ..errors import FlexgustError
    from ..recording.results import ResultsFileError
    from ..simulation import (STOCHASTIC_MODELS, PlantKind, SimulationSettings, TurbulenceSettings, build_simulator,
                              rms_comparison)

    opt = check_arguments(args)
    aircraft = aircraft_from_args(args, args.center_pod_lb)
    model = TurbulenceModel(args.gust_model)
    settings = TurbulenceSettings(model=model, sigma_mps=opt["sigma_mps"], length_scale_m=opt["length_scale_m"],
                                  seed=int(args.seed), amplitude_mps=opt["amplitude_mps"],
                                  gradient_m=opt["gradient_m"], start_s=opt["start_s"])
    t_setup = time.perf_counter()
    with blas_threads(1):
        sim = build_simulator(aircraft, SimulationSettings(plant=PlantKind(args.plant), dt_s=opt["dt_s"],
                                                           turbulence=settings))
        setup_s = time.perf_counter() - t_setup
        n = opt["n_steps"]
        desc = sim.description
        history = None
        if opt["sensors"] is not None:  # checked against the plant (rates, stations) before any file is opened
            from ..simulation.sensors import SensorHistory, SensorModel

            # the samples are kept whole only for --npz; --out takes the rows of each chunk
            history = SensorHistory(SensorModel.from_seed(desc, opt["sensors"], int(args.seed)),
                                    keep=opt["npz"] is not None, rows=opt["out"] is not None)
        run_settings = {**sim.settings(), "duration_s": opt["duration_s"], "n_steps": n,
                        "sigma_ft_per_s": opt["sigma_mps"] / FT_M, "length_scale_ft": opt["length_scale_m"] / FT_M,
                        "center_pod_lb": aircraft.center_pod_mass_kg / LBM_KG}
        reported = list(COMPARED) + [(label, name.format(n=desc.n_nodes)) for label, name in GEOMETRY_REPORTED]
        names = [desc.resolve(alias) for _, alias in reported]
        # Only the compared outputs are kept whole (the RMS needs them); the peaks are running maxima,
        # so that without --npz nothing else grows with the run.
        compare = model in STOCHASTIC_MODELS and desc.stability.stable
        series = np.empty((n, len(COMPARED))) if compare else None
        peaks = np.zeros(len(names))
        sink = rrd_tmp = writer = None
        stride = 0
        if opt["rrd"] is not None:
            from ..recording.rerun_sink import RerunSink, open_recording

            rrd_tmp = _temporary_beside(opt["rrd"])
            rec = open_recording(rrd_tmp, recording_id=f"flexgust-simulate-seed-{int(args.seed)}")
            sink = RerunSink.for_simulation(rec, sim, rate_hz=opt["rrd_rate_hz"])
            stride = sink.frame_stride
        done = [0]

        def on_chunk(chunk):
            if writer is not None:
                writer.write(chunk)  # first: the file holds every chunk that anything else saw
            a = done[0]
            b = a + chunk.n_steps
            for j, nm in enumerate(names):
                y = chunk.perturbation(nm)
                peaks[j] = np.maximum(peaks[j], np.abs(y).max())
                if series is not None and j < len(COMPARED):
                    series[a:b, j] = y
            done[0] = b
            if sink is not None:
                sink.log_record(chunk)

        progress = _Progress(opt["duration_s"])
        stopped = None
        written = []  # the --rrd and --npz files done (each written whole, at the end)
        try:
            if opt["out"] is not None:
                from ..recording.results import ResultsWriter

                writer = ResultsWriter(opt["out"], desc, run_settings, sensors=history,
                                       metadata={"command": "flexgust simulate", "gust_model": model.value})
            t_run = time.perf_counter()
            try:
                if history is None:
                    record = sim.run(n, progress=progress, shape_stride=stride, keep=opt["npz"] is not None,
                                     on_chunk=on_chunk)
                else:  # the generic batch: one snapshot at a time, each to the sensors
                    from ..simulation import Simulator

                    record = Simulator.run(sim, n, progress=progress, shape_stride=stride, keep=opt["npz"] is not None,
                                           on_chunk=on_chunk, on_snapshot=history)
            except ResultsFileError as exc:  # the file, not the plant, failed (a full disk): one line, status 2
                writer.close_after(exc, quiet=True)
                raise
            except FlexgustError as exc:  # the plant stopped the run: keep what it computed
                record = getattr(exc, "record", None)
                stopped = {"error": type(exc).__name__, "message": " ".join(str(exc).split()),
                           "time_s": done[0] * opt["dt_s"]}
                if writer is not None:
                    writer.close_after(exc)
            if writer is not None:
                writer.close()
            run_s = time.perf_counter() - t_run
            if sink is not None:
                sink.close()
                rec.disconnect()
                os.replace(rrd_tmp, opt["rrd"])
                rrd_tmp = None
                written.append("rrd")
            if record is not None and opt["npz"] is not None:
                if history is None:
                    record.save_npz(opt["npz"])
                else:
                    from ..simulation import write_npz_atomic

                    write_npz_atomic(opt["npz"], {**record.npz_arrays(), **history.npz_arrays()})
                written.append("npz")
            m = done[0]
            comparison, skipped = None, None
            if model in STOCHASTIC_MODELS and stopped is None:
                if compare:
                    k = len(COMPARED)
                    comparison = rms_comparison(sim, series[:m], names[:k], labels=[c[0] for c in COMPARED])
                else:
                    skipped = (f"no frequency-domain comparison: the trim is unstable "
                               f"({', '.join(desc.stability.unstable_modes)}), a gust PSD about it is meaningless")
        except KeyboardInterrupt as exc:
            progress.end_line()
            if writer is not None:
                writer.close_after(exc, quiet=True)  # (a file already closed keeps its end marker)
            print(_interrupted_line(writer, done[0], opt, written), file=sys.stderr)
            return 130
        finally:
            if rrd_tmp is not None and rrd_tmp.exists():
                rrd_tmp.unlink()
    units = {label: UNIT_KEYS[desc.outputs.unit(nm)] for (label, _), nm in zip(reported, names)}
    doc = {
        "settings": run_settings,
        "outputs": {label: nm for (label, _), nm in zip(reported, names)},
        "stability": desc.stability.as_dict(),
        "run": {"setup_wall_s": setup_s, "run_wall_s": run_s, "steps_done": m,
                "real_time_factor": m * opt["dt_s"] / run_s if run_s > 0 else None, **_engine_stats(sim)},
        "stopped": stopped,
        "peak_perturbation": {label: None if not m else {f"value_{si}": float(v), f"value_{us}": float(v) * f}
                              for (label, _), v in zip(reported, peaks) for si, _, us, f in [units[label]]},
        "rms": None if comparison is None else {k: v for k, v in comparison.items() if k != "record"},
        "rms_skipped": skipped,
        "statistics_record": None if comparison is None else comparison["record"],
        "files": {"out": None if writer is None else str(opt["out"]),
                  "npz": None if opt["npz"] is None or record is None else str(opt["npz"]),
                  "rrd": None if opt["rrd"] is None else str(opt["rrd"])},
    }
    if not args.json:
        _print_report(doc)
    if stopped is not None:
        print(f"flexgust simulate: stopped: {stopped['message']}", file=sys.stderr)
        return (doc if args.json else None), 1
    return doc if args.json else None


def _interrupted_line(writer, steps_done, opt, written):
    """The one line of a run ended by Ctrl-C: the --out file and the steps it holds, the files not written."""
    from ..recording.results import ResultsStatus

    lost = [f"--{kind}" for kind in ("npz", "rrd") if opt[kind] is not None and kind not in written]
    lost = f"; {' and '.join(lost)} not written" if lost else ""
    if writer is None:
        return f"flexgust simulate: interrupted after {steps_done} steps (t = {steps_done * opt['dt_s']:.6g} s){lost}"
    if writer.status is ResultsStatus.COMPLETE:  # after the run, in the statistics
        return (f"flexgust simulate: interrupted after the run: {str(writer.path)!r} holds all {writer.steps} "
                f"steps{lost}")
    if writer.steps == 0:
        return f"flexgust simulate: interrupted: {str(writer.path)!r} holds no step yet (no chunk was done){lost}"
    return (f"flexgust simulate: interrupted: {str(writer.path)!r} holds the first {writer.steps} steps "
            f"(t = 0 to {writer.t_last_s:.6g} s){lost}")


def _engine_stats(sim):
    """Newton work per step of the nonlinear plant (empty for the linear plant)."""
    engine = getattr(sim, "engine", None)
    if engine is None:
        return {}
    per = engine.stats().per_step()
    return {"newton_iterations_per_step": per["newton_iterations"], "residuals_per_step": per["residual_evaluations"],
            "jacobians_per_step": per["jacobian_evaluations"], "factorizations_per_step": per["factorizations"]}


def _print_report(doc):
    s = doc["settings"]
    r = doc["run"]
    print(f"flexgust simulate: {s['plant']} plant, {s['model']} gust, {s['duration_s']:g} s at dt = {s['dt_s']:g} s "
          f"({s['n_steps']} steps), centre pod {s['center_pod_lb']:.1f} lb, seed {s['seed']}")
    rate = f" ({r['real_time_factor']:.0f}x real time)" if r["real_time_factor"] else ""
    newton = (f", {r['newton_iterations_per_step']:.2f} Newton iterations a step"
              if "newton_iterations_per_step" in r else "")
    print(f"  set-up {r['setup_wall_s']:.1f} s, run {r['run_wall_s']:.2f} s{rate}{newton}")
    if not doc["stability"]["stable"]:
        print(f"  the trim is unstable: {', '.join(doc['stability']['unstable_modes'])}")
    if doc["stopped"]:
        print(f"  stopped after {r['steps_done']} steps (t = {doc['stopped']['time_s']:.4g} s): {doc['stopped']['error']}")
    for label, p in doc["peak_perturbation"].items():
        if p is None:
            continue
        text = "  ".join(f"{v:10.5g} {KEY_UNITS[k[len('value_'):]]:<5}" for k, v in p.items())
        print(f"  peak |perturbation| {label:<24} {text}")
    if doc["rms_skipped"]:
        print(f"  {doc['rms_skipped']}")
    if doc["rms"]:
        rec = doc["statistics_record"]
        print(f"  RMS over {rec['statistics_duration_s']:.0f} s after {rec['statistics_start_s']:.0f} s"
              f"{' (transient included: record shorter than 20 time constants)' if rec['transient_included'] else ''}:")
        print(f"  {'output':<24} {'time domain':>12} {'freq. domain':>12} {'ratio':>7} {'1 s.e.':>7}")
        for label, e in doc["rms"].items():
            si = next(k for k in e if k.startswith("time_domain_rms_"))[len("time_domain_rms_"):]
            print(f"  {label:<24} {e['time_domain_rms_' + si]:12.5g} {e['frequency_domain_rms_' + si]:12.5g} "
                  f"{e['ratio']:7.4f} {e['ratio_standard_error']:7.4f}  [{e['unit']}]")
    for kind, path in doc["files"].items():
        if path:
            print(f"  wrote {kind}: {path}")
