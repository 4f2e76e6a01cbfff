"""Result files: a run's time histories streamed, chunk by chunk, into an Arrow IPC stream (``.arrows``).

:class:`ResultsWriter` is an ``on_chunk`` of :meth:`~flexgust_ros.simulation.Simulator.run`: each chunk
of steps becomes one record batch appended to the file as soon as the plant has computed it, so the
memory of a run does not depend on its length and the file always holds every chunk done so far.
:func:`read_results` gives back the :class:`~flexgust_ros.simulation.SimulationRecord` (the same
arrays, bit for bit), :func:`iter_records` one chunk at a time.

Why the Arrow IPC *streaming* format (Apache Arrow columnar format specification, "IPC Streaming
Format"; pyarrow, which rerun-sdk needs anyway): the file is a schema message followed by one
self-delimited message per record batch, and is only ever appended to.  Whatever stops the writer
(Ctrl-C, a plant that leaves its range, SIGKILL), the bytes already written stay valid, and a reader
that stops at the first incomplete message finds every complete batch (:func:`iter_records` does).
Parquet, by contrast, writes its schema and row-group index in a footer at close: a killed writer
leaves a file no Parquet reader opens.  HDF5 extends a dataset by rewriting its metadata (B-tree,
dataspace) in place, so it is consistent only after each flush, and not during one (some of our
SIGKILLed HDF5 files did not open); it would also be a new dependency.  The measured speeds and kill
tests are in ``docs/cli.md`` (result files) and ``bench/bench_results.py``.

Layout
------
One float64 column per scalar, named after the :class:`~flexgust_ros.simulation.OutputLayout`
labels (:func:`result_columns`), each with its SI unit and group in the field metadata:

=============  ===========================  =========================================================
group          columns                      meaning
=============  ===========================  =========================================================
``time``       ``t``                        [s] t_k = k dt, the start of the step (the row's time)
``loads``      ``M1@1r`` ... ``F3@31l``     M1 M2 M3 [N m], F3 [N] at every node side (node 1-based
                                            from the left tip, side l/r), trim + perturbation
``rigid``      ``u v w p q r g_x g_y g_z``  reference node, body FLU: velocities [m/s], rates
                                            [rad/s], gravity direction [-]
``vz``         ``vz@1`` ... ``vz@31``       [m/s] inertial vertical velocity (up) of every node
``geometry``   ``dz@31``, ``alpha`` ...     tip deflection and twist, outer-panel dihedral, angle of
                                            attack (m, rad)
``gust``       ``gust@1`` ... ``gust@30``   [m/s] gust normal to each strip (1-based from the left
                                            tip), held over the step
``controls``   the surface names            [rad] applied flap deflections
``attitude``   ``roll pitch heading``       [rad] of the reference node (pitch nose up)
``position``   ``x y z``                    [m] reference node, flight frame (x along the trim
                                            heading, y left, z up)
=============  ===========================  =========================================================

Schema metadata (UTF-8 JSON unless noted): ``flexgust.format`` (text, :data:`FORMAT`),
``flexgust.description`` (what a :class:`~flexgust_ros.simulation.SimulationRecord` needs besides
the histories: the layout's names and stations, strip positions, the trim values, surface names, dt,
plant, aircraft), ``flexgust.settings`` (the run's settings, SI units in the key names),
``flexgust.seed``, ``flexgust.versions`` (flexgust_ros, numpy, scipy, pyarrow, python, and
numba when the plant is nonlinear), ``flexgust.metadata`` (the caller's extra keys) and
``flexgust.readme`` (a summary of this layout, as text).  :meth:`ResultsWriter.close` appends an empty batch whose
custom metadata ``flexgust.end`` says how the run ended (:class:`ResultsStatus`); a file without it
was not closed (its writer was killed, or is still writing).

The shape (node positions) of a record is not written: it is evaluated at a stride only, and the
geometry columns carry the deflections that summarise it.

Sensors
-------
A writer given a :class:`~flexgust_ros.simulation.sensors.SensorHistory` (``sensors=``, made with
``rows=True`` and fed the run's snapshots: ``flexgust simulate --sensors --out``) appends the
sensor samples to the same record batches, after the plant's columns, from
:func:`~flexgust_ros.simulation.sensors.sensor_columns` (the sensor layout's labels, the names of the
topics and of the ``.npz``):

=============  ===================================  ==============================================
group          columns                              meaning
=============  ===================================  ==============================================
``imu``        ``imu/t``, ``imu/center_pod/f_x``    [s] when the sample published at this step was
               ... ``imu/right_tip/q_w``            taken (t - latency); per station f_x f_y f_z
                                                    [m/s^2], omega_x omega_y omega_z [rad/s] (station
                                                    FLU), q_x q_y q_z q_w [-] (station frame in the
                                                    flight frame): the measurement
``strain``     ``strain/t``, ``strain/M2@16r`` ...  [s] as above; the measured moment [N m] of each
                                                    bridge (``M2@16r`` alone is the plant's exact load)
=============  ===================================  ==============================================

A row holds what the sensors publish at that step, as the node's topics do; at a step where a group
publishes nothing (its rate a divisor of the step rate, or before its latency has passed) the
group's columns are null (Arrow's validity bitmap; the values under it are NaN, so a reader that
ignores validity sees NaN).  Why these columns and not a table of their own: an Arrow IPC stream has
one schema, and a second stream in a second file would break "one file holds every step written";
a sample is known at the step it is published, so every batch carries the samples of its own steps
and nothing waits for a later chunk; a reader finds a sample beside the loads and motion of the same
step.  The cost is the nulls between samples at rates below the step rate (the values buffer is not
compacted; at the defaults, 100 Hz at dt = 0.01 s, there are none).  The schema metadata key
``flexgust.sensors`` holds the sensor settings (noise, rates, latencies, the densities, as the
sensor file), ``seed`` (the generators are ``sensor_generators(seed)``, apart from the gust's) and
the layout (labels, steps per sample, latencies, per-sample noise variances).
:func:`read_results` gives the samples back as ``ResultsFile.sensors``, the arrays of
:data:`~flexgust_ros.simulation.sensors.SENSOR_NPZ_KEYS` (bit for bit those of the run's
in-memory ``SensorHistory``: the writer's own, or one that kept the whole run, the chunks being
multiples of its block), :func:`iter_results` chunk by chunk.
"""

from __future__ import annotations

import contextlib
import enum
import json
import platform
import signal
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FlexgustError, InputError
from ..simulation import SimulationRecord
from ..simulation.interface import OutputLayout
from ..simulation.record import concatenate_records
from ..simulation.sensors import SensorHistory, SensorLayout, sensor_arrays, sensor_settings_json

#: the value of the schema metadata key ``flexgust.format``
FORMAT = "flexgust-results/1"
#: the column groups, in column order, with the :class:`SimulationRecord` attribute each comes from
GROUPS = (("time", "t_s"), ("loads", "loads"), ("rigid", "rigid"), ("vz", "vz_mps"), ("geometry", "geometry"),
          ("gust", "gust_mps"), ("controls", "controls_rad"), ("attitude", "attitude_rad"),
          ("position", "position_m"))
ATTITUDE_NAMES = ("roll", "pitch", "heading")
POSITION_NAMES = ("x", "y", "z")
_END_KEY = b"flexgust.end"
#: the column groups of a writer's ``sensors`` (after :data:`GROUPS`)
SENSOR_GROUPS = ("imu", "strain")


class ResultsFileError(FlexgustError, OSError):
    """A result file cannot be written or read (names the path and what was found)."""


class ResultsStatus(enum.Enum):
    """How the run of a result file ended."""

    COMPLETE = "complete"  #: every step asked for was written
    #: the plant stopped the run (a FlexgustError, e.g. OutOfRangeError): rows up to the last good step
    STOPPED = "stopped"
    INTERRUPTED = "interrupted"  #: Ctrl-C (KeyboardInterrupt): every chunk done before it
    FAILED = "failed"  #: another exception ended the run
    TRUNCATED = "truncated"  #: no end marker: the writer was killed (or is still writing)


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.ipc  # noqa: F401 - the submodule is used as pa.ipc
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ResultsFileError(f"pyarrow is needed for result files but cannot be imported ({exc}); "
                               "install it with: pip install pyarrow") from None
    return pa


def require_pyarrow():
    """Raise :class:`ResultsFileError` unless pyarrow imports (a check before a long run)."""
    _pyarrow()


@dataclass(frozen=True)
class Column:
    """One column of a result file: its name, SI unit and group (:data:`GROUPS`)."""

    name: str
    unit: str
    group: str


def result_columns(description):
    """The :class:`Column` s of a result file of a plant with this
    :class:`~flexgust_ros.simulation.SimulatorDescription`, in file order."""
    lay = description.outputs
    cols = [Column("t", "s", "time")]
    cols += [Column(n, lay.unit(n), "loads") for n in lay.load_names]
    cols += [Column(n, lay.unit(n), "rigid") for n in lay.rigid_names]
    cols += [Column(n, "m/s", "vz") for n in lay.vz_names]
    cols += [Column(n, u, "geometry") for n, u in zip(lay.geometry_names, lay.geometry_units)]
    cols += [Column(f"gust@{i + 1}", "m/s", "gust") for i in range(description.n_strips)]
    cols += [Column(n, "rad", "controls") for n in description.surface_names]
    cols += [Column(n, "rad", "attitude") for n in ATTITUDE_NAMES]
    cols += [Column(n, "m", "position") for n in POSITION_NAMES]
    names = [c.name for c in cols]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"result file columns {dup} appear twice (a surface named like an output?): "
                         "rename the control surfaces in the aircraft file")
    return tuple(cols)


def _floats(a):
    return np.asarray(a, dtype=float).tolist()  # JSON floats are repr(): they read back bit for bit


def _description_doc(d):
    lay, tr = d.outputs, d.trim
    return {"aircraft_name": d.aircraft_name, "plant": d.plant.value, "dt_s": d.dt_s, "midspan_node": d.midspan_node,
            "load_names": list(lay.load_names), "load_station_m": _floats(lay.load_station_m),
            "n_sides": lay.n_sides, "rigid_names": list(lay.rigid_names), "vz_names": list(lay.vz_names),
            "node_station_m": _floats(lay.node_station_m), "geometry_names": list(lay.geometry_names),
            "geometry_units": list(lay.geometry_units), "strip_y_m": _floats(d.strip_y_m),
            "surface_names": list(d.surface_names), "motor_names": list(d.motor_names), "pod_names": list(d.pod_names),
            "trim": {"loads": _floats(tr.loads), "rigid": _floats(tr.rigid), "vz_mps": _floats(tr.vz_mps),
                     "geometry": _floats(tr.geometry), "controls_rad": _floats(tr.controls_rad),
                     "thrust_n": _floats(tr.thrust_n), "attitude_rad": _floats(tr.attitude_rad)},
            "stability": d.stability.as_dict()}


def _versions(plant):
    import scipy

    from .. import __version__

    pa = _pyarrow()
    out = {"flexgust_ros": __version__, "numpy": np.__version__, "scipy": scipy.__version__, "pyarrow": pa.__version__,
           "python": platform.python_version()}
    if plant == "nonlinear":
        import numba

        out["numba"] = numba.__version__
    return out


def _readme(sensors=False):
    lines = [f"{FORMAT}: Arrow IPC stream, one record batch per chunk of steps, one float64 column per scalar",
             "(field metadata: unit, group). Groups, in column order: " + ", ".join(g for g, _ in GROUPS) + ".",
             "t [s] = k dt, the start of the step; loads M1 M2 M3 [N m] F3 [N] at node sides 'M2@16r' (node from the",
             "left tip, side l/r); rigid u v w [m/s] p q r [rad/s] g_x g_y g_z [-] (reference node, body FLU); vz@N [m/s]",
             "inertial vertical velocity of node N; geometry (tip deflection and twist, outer-panel dihedral, angle of",
             "attack); gust@S [m/s] normal to strip S (from the left tip, held over the step); the applied flap",
             "deflections [rad] by surface name; roll pitch heading [rad]; x y z [m] flight frame. Loads, rigid, vz and",
             "geometry are trim + perturbation (trim values in flexgust.description). The last, empty batch's custom",
             "metadata flexgust.end = {status, message, steps}; without it the writer did not close (killed)."]
    if sensors:
        lines += ["Sensors (groups imu, strain; settings, seed and layout in flexgust.sensors): what is published at",
                  "the step, null where a group publishes nothing. imu/t, strain/t [s] when that sample was taken;",
                  "imu/<station>/f_x f_y f_z [m/s^2] omega_x omega_y omega_z [rad/s] (station FLU) q_x q_y q_z q_w;",
                  "strain/<load label> [N m] measured moment."]
    return "\n".join(lines)


def _sensors_doc(history):
    import dataclasses

    model = history.model
    return {"settings": json.loads(sensor_settings_json(model.settings)), "seed": model.seed,
            "generators": "flexgust_ros.simulation.sensors.sensor_generators(seed)",
            "layout": dataclasses.asdict(model.layout)}


def _sensor_layout(doc):
    return SensorLayout(**{k: tuple(v) if isinstance(v, list) else v for k, v in doc["layout"].items()})


@contextlib.contextmanager
def _sigint_deferred():
    """Hold a Ctrl-C until the block is done (main thread only), so a batch and the step count that
    goes with it are written together; the KeyboardInterrupt is raised after the block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            if callable(previous):
                previous(signal.SIGINT, None)  # Python's default handler raises KeyboardInterrupt here
            elif previous == signal.SIG_DFL:
                signal.raise_signal(signal.SIGINT)


class ResultsWriter:
    """Streams a run's time histories to an Arrow IPC stream file, one record batch per chunk.

    Use it as ``on_chunk`` of :meth:`~flexgust_ros.simulation.Simulator.run` (``keep=False`` keeps
    the memory bounded by one chunk whatever the run length), and close it, or use it as a context
    manager, which records how the run ended::

        with ResultsWriter("run.arrows", sim.description, sim.settings()) as out:
            sim.run(n_steps, keep=False, on_chunk=out)

    Parameters
    ----------
    path : str or Path
        The file, created (or truncated) now; the batches go straight to it, unbuffered, so that
        every batch written is on its way to the disk when the writer dies.
    description : SimulatorDescription
        Of the plant whose records are written (column names, units, trim values).
    settings : dict
        The run's settings (JSON-serialisable, SI units in the key names), e.g. ``sim.settings()``;
        its ``seed`` is also written as ``flexgust.seed``.
    metadata : dict, optional
        Extra JSON-serialisable keys (``flexgust.metadata``), e.g. what the command line asked for.
    sensors : SensorHistory, optional
        Made with ``rows=True`` and given every snapshot of the run (``on_snapshot`` of the generic
        :meth:`~flexgust_ros.simulation.Simulator.run`): each :meth:`write` appends the sensor rows of
        its chunk's steps (module docstring, Sensors)::

            history = SensorHistory(SensorModel.from_seed(desc, sensor_settings, seed), keep=False, rows=True)
            with ResultsWriter("run.arrows", desc, sim.settings(), sensors=history) as out:
                Simulator.run(sim, n_steps, keep=False, on_chunk=out, on_snapshot=history)

    Attributes
    ----------
    steps : int
        Rows written so far.
    t_last_s : float or None
        [s] time of the last row written.
    status : ResultsStatus or None
        How it was closed (None while open).
    """

    def __init__(self, path, description, settings, *, metadata=None, sensors=None):
        pa = self._pa = _pyarrow()
        self.path = Path(path)
        self.description = description
        if sensors is not None and not (isinstance(sensors, SensorHistory) and sensors.rows):
            raise InputError("sensors must be a SensorHistory made with rows=True (it keeps the rows of each chunk), "
                             f"got {type(sensors).__name__}")
        self.sensors = sensors
        plant_columns = result_columns(description)
        sensor_cols = () if sensors is None else tuple(Column(*c) for c in sensors.columns)
        self.columns = plant_columns + sensor_cols
        self._n_plant = len(plant_columns)
        #: (rows of the block, row of the sample time) of each sensor group: the group is null where its time is NaN
        self._nullable = []
        for g in SENSOR_GROUPS:
            idx = [i for i, c in enumerate(self.columns) if c.group == g]
            if idx:
                self._nullable.append((slice(idx[0], idx[-1] + 1), idx[0]))
        names = [c.name for c in self.columns]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InputError(f"result file columns {dup} appear twice (a sensor station named like an output?)")
        lay = description.outputs
        #: columns of each group: a record of another plant is refused, not written into wrong columns
        self._widths = {"loads": lay.n_loads, "rigid": len(lay.rigid_names), "vz": lay.n_nodes,
                        "geometry": lay.n_geometry, "gust": description.n_strips,
                        "controls": len(description.surface_names), "attitude": 3, "position": 3}
        try:
            seed = json.dumps(int(settings["seed"])) if "seed" in settings else "null"
            meta = {"flexgust.format": FORMAT, "flexgust.description": json.dumps(_description_doc(description)),
                    "flexgust.settings": json.dumps(settings, sort_keys=True, allow_nan=False),
                    "flexgust.seed": seed, "flexgust.versions": json.dumps(_versions(description.plant.value)),
                    "flexgust.metadata": json.dumps(metadata or {}, sort_keys=True, allow_nan=False),
                    "flexgust.readme": _readme(sensors is not None)}
            if sensors is not None:
                meta["flexgust.sensors"] = json.dumps(_sensors_doc(sensors), allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise InputError(f"result file metadata must be JSON-serialisable and finite: {exc}") from None
        self.schema = pa.schema([pa.field(c.name, pa.float64(), nullable=i >= self._n_plant,
                                          metadata={"unit": c.unit, "group": c.group})
                                 for i, c in enumerate(self.columns)], metadata=meta)
        self.steps = 0
        self.t_last_s = None
        self.status = None
        try:
            self._file = pa.OSFile(str(self.path), "wb")
        except OSError as exc:
            raise ResultsFileError(f"cannot create the result file {str(self.path)!r}: {exc}") from None
        try:
            self._writer = pa.ipc.new_stream(self._file, self.schema)
            # pyarrow writes the schema with the first batch: an empty one now makes the file readable
            # (zero steps) from the start, so a run killed before its first chunk leaves a valid file
            self._writer.write_batch(self._batch(np.empty((len(self.columns), 0))))
        except OSError as exc:
            self._file.close()
            raise ResultsFileError(f"cannot write the result file {str(self.path)!r}: {exc}") from None
        except BaseException:
            self._file.close()
            raise

    def _columns_of(self, record):
        """The (n_columns, n) float64 block of ``record`` (and the sensors' rows of its steps), one
        contiguous row per column."""
        n = record.n_steps
        block = np.empty((len(self.columns), n))
        if self.sensors is not None:
            rows = self.sensors.take_columns()
            if rows.shape[1] != n:
                raise InputError(f"the sensors saw {rows.shape[1]} steps since the last chunk, the record has {n}: "
                                 "give the SensorHistory every snapshot of the run (on_snapshot of Simulator.run)")
            block[self._n_plant:] = rows
        i = 0
        for group, attr in GROUPS:
            a = getattr(record, attr)
            if group == "time":
                block[0] = a
                i = 1
                continue
            a = a.reshape(n, -1)
            if a.shape[1] != self._widths[group]:
                raise InputError(f"record {group} has {a.shape[1]} columns, the result file of this plant "
                                 f"{self._widths[group]}: a record of another plant?")
            block[i:i + a.shape[1]] = a.T
            i += a.shape[1]
        return block

    def _batch(self, block):
        """A record batch of the rows of ``block`` (no copy: each column's buffer is a row of it)."""
        pa = self._pa
        n = block.shape[1]
        validity = [None] * block.shape[0]
        nulls = [0] * block.shape[0]
        for rows, t in self._nullable:
            valid = ~np.isnan(block[t])
            n_null = n - int(np.count_nonzero(valid))
            if n_null:
                bits = pa.py_buffer(np.packbits(valid, bitorder="little"))  # Arrow's bitmaps: LSB first
                for i in range(rows.start, rows.stop):
                    validity[i], nulls[i] = bits, n_null
        arrays = [pa.Array.from_buffers(pa.float64(), n, [v, pa.py_buffer(row)], null_count=k)
                  for row, v, k in zip(block, validity, nulls)]
        return pa.RecordBatch.from_arrays(arrays, schema=self.schema)

    def write(self, record):
        """Append the rows of a :class:`SimulationRecord` (a chunk of the run) as one record batch."""
        if self.status is not None:
            raise ResultsFileError(f"result file {str(self.path)!r} is closed ({self.status.value})")
        if record.n_steps == 0:
            return
        batch = self._batch(self._columns_of(record))
        with _sigint_deferred():
            try:
                self._writer.write_batch(batch)
            except OSError as exc:
                raise ResultsFileError(f"writing the result file {str(self.path)!r} after {self.steps} steps "
                                       f"failed: {exc}") from None
            self.steps += record.n_steps
            self.t_last_s = float(record.t_s[-1])

    __call__ = write

    def close(self, status=ResultsStatus.COMPLETE, message=""):
        """Write the end marker (``status``, ``message``, the steps written) and close the file; a
        second call does nothing."""
        if self.status is not None:
            return
        status = ResultsStatus(status)
        end = json.dumps({"status": status.value, "message": str(message), "steps": self.steps})
        batch = self._batch(np.empty((len(self.columns), 0)))
        with _sigint_deferred():
            try:
                self._writer.write_batch(batch, custom_metadata={_END_KEY: end.encode()})
                self._writer.close()
            except OSError as exc:
                raise ResultsFileError(f"closing the result file {str(self.path)!r} after {self.steps} steps "
                                       f"failed: {exc}") from None
            finally:
                self._file.close()
                self.status = status

    def __enter__(self):
        return self

    def close_after(self, exc, *, quiet=False):
        """Close with the status that the exception ``exc`` that ended the run stands for (None:
        complete): INTERRUPTED for KeyboardInterrupt, STOPPED for a FlexgustError (the plant stopped
        the run: the rows end at its last good step), FAILED for anything else, a failure of this
        file included.  ``quiet``: a failure to close is not raised (the exception that ended the
        run is the one to report; the file keeps its complete batches)."""
        if exc is None:
            status, message = ResultsStatus.COMPLETE, ""
        elif isinstance(exc, KeyboardInterrupt):
            status, message = ResultsStatus.INTERRUPTED, "interrupted (KeyboardInterrupt)"
        else:
            status = (ResultsStatus.STOPPED if isinstance(exc, FlexgustError) and not isinstance(exc, ResultsFileError)
                      else ResultsStatus.FAILED)
            message = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        try:
            self.close(status, message)
        except ResultsFileError:
            if not quiet:
                raise

    def __exit__(self, kind, exc, tb):
        self.close_after(exc, quiet=exc is not None)
        return False


@dataclass(frozen=True)
class ResultsFile:
    """What :func:`read_results` found in a result file.

    Attributes
    ----------
    path : Path
    record : SimulationRecord
        Every complete row (zero rows if none was written); ``shape_m`` is None.
    status : ResultsStatus
        How the run ended; TRUNCATED if the file has no end marker (the writer was killed).
    message : str
        The end marker's message (why the run stopped).
    steps : int
        Rows read.
    incomplete_tail : bool
        True if the file ends in an incomplete message (a batch being written when the writer
        died), which was left out.
    settings, description, versions, metadata : dict
        The schema metadata (``flexgust.settings`` ...).
    seed : int or None
    units : dict
        SI unit of every column.
    sensors : dict or None
        The sensor samples (``flexgust simulate --sensors``): the arrays of
        :data:`~flexgust_ros.simulation.sensors.SENSOR_NPZ_KEYS`, those of the run's in-memory
        ``SensorHistory`` bit for bit; None if the file has no sensors.
    sensor_metadata : dict or None
        ``flexgust.sensors``: ``settings``, ``seed``, ``layout``.
    """

    path: Path
    record: SimulationRecord
    status: ResultsStatus
    message: str
    steps: int
    incomplete_tail: bool
    settings: dict
    description: dict
    versions: dict
    metadata: dict
    seed: int | None
    units: dict = field(default_factory=dict)
    sensors: dict | None = None
    sensor_metadata: dict | None = None


class _Reader:
    """The schema of a result file and its batches as records (the one decoder of the format)."""

    def __init__(self, path):
        pa = _pyarrow()
        self.path = Path(path)
        try:
            self._source = pa.memory_map(str(self.path), "r")
        except OSError as exc:
            raise ResultsFileError(f"cannot open the result file {str(self.path)!r}: {exc}") from None
        try:
            self._stream = pa.ipc.open_stream(self._source)
        except (pa.ArrowInvalid, OSError) as exc:
            self._source.close()
            raise ResultsFileError(f"{str(self.path)!r} is not an Arrow IPC stream (or was killed before its schema "
                                   f"was written): {exc}") from None
        schema = self._stream.schema
        meta = {k.decode(): v.decode() for k, v in (schema.metadata or {}).items()}
        if meta.get("flexgust.format") != FORMAT:
            self._source.close()
            raise ResultsFileError(f"{str(self.path)!r} is an Arrow stream but not a flexgust result file "
                                   f"(flexgust.format {meta.get('flexgust.format')!r}, expected {FORMAT!r})")
        self.meta = meta
        self.description = d = json.loads(meta["flexgust.description"])
        self.settings = json.loads(meta["flexgust.settings"])
        self.versions = json.loads(meta["flexgust.versions"])
        self.metadata = json.loads(meta.get("flexgust.metadata", "{}"))
        self.seed = json.loads(meta.get("flexgust.seed", "null"))
        self.units = {f.name: f.metadata[b"unit"].decode() for f in schema}
        self.layout = OutputLayout(
            load_names=tuple(d["load_names"]), load_station_m=np.array(d["load_station_m"]),
            rigid_names=tuple(d["rigid_names"]), n_sides=int(d["n_sides"]), vz_names=tuple(d["vz_names"]),
            node_station_m=np.array(d["node_station_m"]), geometry_names=tuple(d["geometry_names"]),
            geometry_units=tuple(d["geometry_units"]))
        groups = [f.metadata[b"group"].decode() for f in schema]
        self._slices = {}
        for g, _ in GROUPS:
            idx = [i for i, x in enumerate(groups) if x == g]
            self._slices[g] = slice(idx[0], idx[-1] + 1) if idx else slice(0, 0)
        self.sensor_metadata = self.sensor_layout = None
        if "flexgust.sensors" in meta:
            self.sensor_metadata = json.loads(meta["flexgust.sensors"])
            self.sensor_layout = _sensor_layout(self.sensor_metadata)
            for g in SENSOR_GROUPS:
                idx = [i for i, x in enumerate(groups) if x == g]
                self._slices[g] = slice(idx[0], idx[-1] + 1)
        self.end = None
        self.incomplete_tail = False

    def _samples(self, cols, g):
        """(sample times, values (n_samples, n_values)) of sensor group ``g`` in a batch's columns."""
        s = self._slices[g]
        t = cols[s.start]
        valid = t.is_valid().to_numpy(zero_copy_only=False)
        values = np.empty((int(np.count_nonzero(valid)), s.stop - s.start - 1))
        for j, c in enumerate(cols[s.start + 1:s.stop]):
            values[:, j] = c.to_numpy(zero_copy_only=False)[valid]
        return t.to_numpy(zero_copy_only=False)[valid], values

    def chunks(self):
        """Yield (record, sensor samples or None) of every complete batch, the samples as
        ``(imu_t_s, imu, strain_t_s, strain)``; stops as :meth:`records`."""
        for record, cols in self._batches():
            yield record, (None if self.sensor_layout is None else self._samples(cols, "imu") + self._samples(cols, "strain"))

    def records(self):
        """Yield the :class:`SimulationRecord` of every complete batch; stop at the end marker, the end
        of the file, or the first incomplete message (:attr:`incomplete_tail`)."""
        for record, _ in self._batches():
            yield record

    def _batches(self):
        pa = _pyarrow()
        d, tr = self.description, self.description["trim"]
        n_q = len(d["load_names"]) // d["n_sides"]
        static = dict(layout=self.layout, strip_y_m=np.array(d["strip_y_m"]), settings=self.settings,
                      trim_loads=np.array(tr["loads"]), trim_rigid=np.array(tr["rigid"]),
                      trim_vz_mps=np.array(tr["vz_mps"]), trim_geometry=np.array(tr["geometry"]),
                      surface_names=tuple(d["surface_names"]))
        try:
            while True:
                try:
                    batch, custom = self._stream.read_next_batch_with_custom_metadata()
                except StopIteration:
                    return
                except (pa.ArrowInvalid, OSError):
                    self.incomplete_tail = True
                    return
                if custom is not None and _END_KEY in custom:
                    self.end = json.loads(custom[_END_KEY].decode())
                    return
                n = batch.num_rows
                if n == 0:
                    continue
                cols = batch.columns

                def group(g, n=n, cols=cols):
                    s = self._slices[g]
                    out = np.empty((n, s.stop - s.start))
                    for j, c in enumerate(cols[s]):
                        out[:, j] = c.to_numpy(zero_copy_only=True)
                    return out

                yield SimulationRecord(
                    t_s=cols[0].to_numpy(zero_copy_only=True).copy(),
                    loads=group("loads").reshape(n, n_q, d["n_sides"]), rigid=group("rigid"),
                    attitude_rad=group("attitude"), position_m=group("position"), gust_mps=group("gust"),
                    controls_rad=group("controls"), vz_mps=group("vz"), geometry=group("geometry"), **static), cols
        finally:
            self._source.close()

    def sensor_arrays(self, samples):
        """The :data:`SENSOR_NPZ_KEYS` arrays of a list of batches' sensor samples (of :meth:`chunks`)."""
        def cat(k):
            parts = [x[k] for x in samples]
            return np.concatenate(parts) if parts else np.empty(0)

        return sensor_arrays(self.sensor_layout, json.dumps(self.sensor_metadata["settings"], sort_keys=True),
                             cat(0), cat(1), cat(2), cat(3))

    def empty_record(self):
        d = self.description
        z = {g: np.empty((0, s.stop - s.start)) for g, s in self._slices.items()}
        tr = d["trim"]
        return SimulationRecord(
            t_s=np.empty(0), loads=np.empty((0, len(d["load_names"]) // d["n_sides"], d["n_sides"])), rigid=z["rigid"],
            attitude_rad=z["attitude"], position_m=z["position"], gust_mps=z["gust"], controls_rad=z["controls"],
            layout=self.layout, strip_y_m=np.array(d["strip_y_m"]), settings=self.settings, vz_mps=z["vz"],
            geometry=z["geometry"], trim_loads=np.array(tr["loads"]), trim_rigid=np.array(tr["rigid"]),
            trim_vz_mps=np.array(tr["vz_mps"]), trim_geometry=np.array(tr["geometry"]),
            surface_names=tuple(d["surface_names"]))


def iter_records(path):
    """Yield the :class:`SimulationRecord` of every complete batch of a result file, in order (memory:
    one batch at a time).  A file whose writer was killed yields every batch written completely
    before; :func:`read_results` also says how the run ended."""
    yield from _Reader(path).records()


def iter_results(path):
    """Yield (record, sensors) of every complete batch of a result file, in order: the
    :class:`SimulationRecord` and the :data:`~flexgust_ros.simulation.sensors.SENSOR_NPZ_KEYS`
    arrays of the samples published in its steps (None without sensors)."""
    reader = _Reader(path)
    for record, samples in reader.chunks():
        yield record, None if samples is None else reader.sensor_arrays([samples])


def read_results(path):
    """Read a whole result file: a :class:`ResultsFile` whose ``record`` holds the same arrays as the
    run's in-memory :class:`SimulationRecord` (bit for bit), without the shape, and ``sensors`` the
    sensor samples (as the run's ``SensorHistory.npz_arrays()``) if the file has them."""
    reader = _Reader(path)
    chunks = list(reader.chunks())
    records = [r for r, _ in chunks]
    sensors = None if reader.sensor_layout is None else reader.sensor_arrays([c for _, c in chunks])
    record = concatenate_records(records) if records else reader.empty_record()
    if reader.end is not None:
        status, message = ResultsStatus(reader.end["status"]), reader.end.get("message", "")
    else:
        status, message = ResultsStatus.TRUNCATED, "no end marker: the writer did not close the file (killed?)"
    return ResultsFile(path=reader.path, record=record, status=status, message=message, steps=record.n_steps,
                       incomplete_tail=reader.incomplete_tail, settings=reader.settings,
                       description=reader.description, versions=reader.versions, metadata=reader.metadata,
                       seed=reader.seed, units=reader.units, sensors=sensors, sensor_metadata=reader.sensor_metadata)
