"""The linear plant: the linearized aircraft about trim with its Sears gust filters, stepped exactly.

The diagonal modal system of :mod:`.gust_system` (aircraft modes below the cutoff, one Berci-Righi
filter per strip, the rest residualised statically) is discretised exactly for piecewise-constant
inputs (zero-order hold) by :func:`flexgust_ros.analysis.propagation.discretize` and stepped either
per step (:meth:`LinearPlant.step`, closed loops) or in batch (:meth:`LinearPlant.run`).

Inputs per step: flap deflections [rad] (after the actuator's position and rate limits), thrust per
motor [N], and the strip gust velocities [m/s] from a turbulence stream, all held over the step.

Per step, :meth:`LinearPlant.step` propagates the state and evaluates only the nine rigid-body
rows (a closed loop needs them every step); the loads, the vertical velocities and the shape of a
:class:`~.snapshot.Snapshot` are evaluated from its stored state the first time they are read, so
a caller that reads them every step pays for them and one that does not, does not.  The batch
evaluates loads, rigid-body rows and vertical velocities at every step, and the shape at every
``shape_stride``-th step.  The two sides of a node that carries no nodal load have equal internal
loads (their output rows agree to 1.5e-14): such a pair is evaluated once and copied (105 of the
240 load rows of the paper's aircraft), which takes 37 % off the batch's output product.

Threads: the batch pipelines two threads (the output products and their post-processing of one
chunk on a worker while the next chunk's gust is made and scanned); OpenBLAS's own threads then
only compete with it, so :class:`flexgust_ros.blas.blas_threads` (1) around a run is what
``flexgust simulate`` and the benchmarks use.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from ..analysis import propagation
from ..analysis.frequency import DEFAULT_PROJECTION, GustProjection
from ..analysis.operating_point import OperatingPoint
from ..analysis.trim import MAX_ANGLE_OF_ATTACK_RAD
from ..errors import InputError, OutOfRangeError
from .description import describe
from .geometry import linear_alpha
from .gust_system import SIMULATION_CUTOFF_RADPS, build_gust_system, distinct_load_rows
from .interface import LOAD_QUANTITIES, RMS_OUTPUTS, PlantKind, check_shape_stride, check_steps
from .plant import Plant
from .record import SimulationRecord
from .sensors import imu_kinematics, imu_kinematics_many, imu_stations
from .settings import TurbulenceSettings, check_step
from .snapshot import Snapshot, SnapshotOutputs

#: steps per batch chunk of :meth:`LinearPlant.run` (memory per chunk ~ 8192 x 400 x 8 B = 26 MB)
BATCH_CHUNK_STEPS = 8192


class _OutputMaps(SnapshotOutputs):
    """Rows [C, D] and trim values of the outputs a snapshot evaluates from its state [z, u]."""

    __slots__ = ("loads_rows", "loads_expand", "loads_trim", "vz_rows", "vz_trim", "geometry_rows", "geometry_trim",
                 "shape_rows", "shape_trim", "_cache", "imu_rows")

    def __init__(self, loads, loads_expand, loads_trim, vz, vz_trim, geometry, geometry_trim, shape, shape_trim):
        self.loads_rows, self.loads_expand, self.loads_trim = loads, loads_expand, loads_trim
        self.vz_rows, self.vz_trim = vz, vz_trim
        self.geometry_rows, self.geometry_trim = geometry, geometry_trim
        self.shape_rows, self.shape_trim = shape, shape_trim
        self._cache = {}
        self.imu_rows = None  # (_ImuRows) set by the plant

    def imu(self, state, rate, heading_rad):
        return self.imu_rows.values(state, heading_rad)

    def imu_many(self, states, rates, heading_rad):
        return self.imu_rows.values_many(states, heading_rad)

    def all_loads(self, zu):
        """(..., n_loads) load perturbations from states (..., n_z + n_u)."""
        return (zu @ self.loads_rows.T)[..., self.loads_expand]

    def rows(self, kind, index):
        """(rows of [C, D], trim values) of a few outputs of ``kind`` ('loads' or 'vz'), cached by index."""
        key = (kind, index)
        hit = self._cache.get(key)
        if hit is None:
            idx = np.asarray(index, dtype=int)
            if kind == "loads":
                matrix, trim = self.loads_rows[self.loads_expand[idx]], self.loads_trim
            else:
                matrix, trim = self.vz_rows[idx], self.vz_trim
            hit = (np.ascontiguousarray(matrix), np.ravel(trim)[idx].copy())
            self._cache[key] = hit
        return hit

    def loads(self, state):
        return self.loads_trim + self.all_loads(state).reshape(self.loads_trim.shape)

    def vz(self, state):
        return self.vz_trim + self.vz_rows @ state

    def shape(self, state):
        return self.shape_trim + (self.shape_rows @ state).reshape(-1, 3)

    def geometry(self, state):
        return self.geometry_trim + self.geometry_rows @ state

    def load_values(self, state, index):
        rows, trim = self.rows("loads", index)
        return trim + rows @ state

    def vz_values(self, state, index):
        rows, trim = self.rows("vz", index)
        return trim + rows @ state

    def many(self, states, *, load_index=(), vz_index=(), loads=None, shape=None, geometry=False):
        Z = states
        out = {}
        rows, trim = self.rows("loads", load_index)
        out["load_values"] = trim + Z @ rows.T
        rows, trim = self.rows("vz", vz_index)
        out["vz_values"] = trim + Z @ rows.T
        if geometry:
            out["geometry"] = self.geometry_trim + Z @ self.geometry_rows.T
        if loads is not None:
            Zl = Z[loads]
            out["loads"] = self.loads_trim + self.all_loads(Zl).reshape((Zl.shape[0],) + self.loads_trim.shape)
        if shape is not None:
            Zs = Z[shape]
            out["shape"] = self.shape_trim + (Zs @ self.shape_rows.T).reshape(Zs.shape[0], self.shape_trim.shape[0], 3)
        return out


class _ImuRows:
    """The IMU stations' V, Omega, g and the rates of V and Omega as rows on [z, u].

    The outputs are y = C z + D u with z' = A z + B u over a step (u held), so the rates at t_k are
    C A z + C B u: the retained dynamics' derivative (the residualised modes are static, and D u is
    constant over the step).
    """

    __slots__ = ("rows", "trim", "n", "offset_m", "trim_yaw_rad", "g0")

    def __init__(self, system, extra, trim_x, model, stations):
        C = system.Cm[extra]
        D = system.Dm[extra]
        n = len(stations.nodes)
        # extra rows per station node: V (3), Omega (3), g (3)
        vw = np.concatenate([np.arange(9 * i, 9 * i + 6) for i in range(n)])
        rate = np.hstack([C[vw] @ system.Am, C[vw] @ system.Bm])
        self.rows = np.ascontiguousarray(np.vstack([np.hstack([C, D]), rate]))
        st = model.states
        tr = np.concatenate([np.concatenate([st.view(trim_x, f)[node] for f in ("V", "Omega", "g")])
                             for node in stations.nodes])
        self.trim = np.concatenate([tr, np.zeros(vw.size)])
        self.n = n
        self.offset_m, self.trim_yaw_rad = stations.offset_m, stations.trim_yaw_rad
        self.g0 = model.g0

    @staticmethod
    def state_rows(model, stations):
        """(9 n, n_states) unit rows of V, Omega, g at each station node (the gust system's extra rows)."""
        st = model.states
        rows = []
        for node in stations.nodes:
            for f in ("V", "Omega", "g"):
                for c in range(3):
                    r = np.zeros(st.size)
                    r[st.index(f, node, c)] = 1.0
                    rows.append(r)
        return np.array(rows)

    def _states(self, y):
        """(..., n, 5, 3) V, Omega, V', Omega', g of the rows' values ``y`` (..., n_rows)."""
        n = self.n
        lead = y.shape[:-1]
        states = np.empty(lead + (n, 5, 3))
        s = y[..., :9 * n].reshape(lead + (n, 3, 3))  # V, Omega, g
        states[..., 0:2, :] = s[..., 0:2, :]
        states[..., 4, :] = s[..., 2, :]
        states[..., 2:4, :] = y[..., 9 * n:].reshape(lead + (n, 2, 3))  # V', Omega'
        return states

    def values(self, zu, heading_rad):
        y = self.trim + self.rows @ zu
        return imu_kinematics(self._states(y), self.offset_m, self.g0, heading_rad, self.trim_yaw_rad)

    def values_many(self, zu, heading_rad):
        """:meth:`values` of states (m, n_z + n_u): one product for all."""
        y = self.trim + zu @ self.rows.T
        return imu_kinematics_many(self._states(y), self.offset_m, self.g0, heading_rad, self.trim_yaw_rad)


class LinearPlant(Plant):
    """The flying wing in a gust encounter, linearized about trim: the :class:`~.interface.Simulator`
    of the linear modal model.

    Parameters
    ----------
    operating_point : OperatingPoint
        Trim, linearization and modes (:meth:`OperatingPoint.solve`).
    dt_s : float
        [s] constant step, 0 < dt <= 0.1.
    turbulence : TurbulenceSettings
    projection : GustProjection
        How the vertical gust becomes each strip's normal wash.
    cutoff_radps : float
        [rad/s] modes faster than this are residualised statically.

    Notes
    -----
    Setting up takes about a second (shape map, discretisation, the turbulence kernel design);
    :meth:`reset` (optionally with a new seed) reuses the turbulence kernels (a new noise stream
    only), so it costs milliseconds; :meth:`set_turbulence` redesigns them only when the model,
    sigma or L change.  Unstable trims run (their modes grow as exp(Re lambda t)); only
    :meth:`predicted_statistics` refuses them (UnstableTrimError).  A perturbation that takes the
    angle of attack at the reference node beyond +-:data:`~flexgust_ros.analysis.trim.MAX_ANGLE_OF_ATTACK_RAD`
    (attached flow) stops the run with :class:`~flexgust_ros.errors.OutOfRangeError`: a linear model
    is meaningless far before; :meth:`reset` to go on.
    """

    def __init__(self, operating_point: OperatingPoint, *, dt_s=0.01, turbulence=TurbulenceSettings(),
                 projection=DEFAULT_PROJECTION, cutoff_radps=SIMULATION_CUTOFF_RADPS):
        if not isinstance(operating_point, OperatingPoint):
            raise InputError(f"operating_point must be an OperatingPoint, got {type(operating_point).__name__}")
        self.dt_s = check_step(dt_s)
        if not isinstance(turbulence, TurbulenceSettings):
            raise InputError(f"turbulence must be a TurbulenceSettings, got {type(turbulence).__name__}")
        self.operating_point = op = operating_point
        self.cutoff_radps = float(cutoff_radps)
        self.projection = GustProjection(projection)
        stations = imu_stations(op.trim.model, op.trim.shape)
        self.gust_system = build_gust_system(op.lin, op.modes, cutoff_radps=self.cutoff_radps,
                                             projection=self.projection,
                                             extra_rows=_ImuRows.state_rows(op.trim.model, stations))
        self.discrete = propagation.discretize(self.gust_system.system, self.dt_s)
        self.description = d = describe(op, PlantKind.LINEAR, self.dt_s, self.gust_system.layout)
        tr = d.trim
        self._set_up_inputs(turbulence)
        lay = d.outputs
        osl = self.gust_system.output_slices
        self._osl = osl
        self._rigid_rows = np.arange(osl["rigid"].start, osl["rigid"].stop)
        dsc = self.discrete
        CD = np.hstack([dsc.C, dsc.D])
        # The two sides of a node without a nodal load carry the same internal load: their output rows
        # are equal to rounding (1.5e-14 measured; the other pairs differ by >= 4 %).  Each such pair
        # is evaluated once (105 of the 240 load rows here), which cuts the batch output product by 37 %.
        unique, expand = distinct_load_rows(lay.load_names, CD[osl["loads"]])
        self._load_rows = osl["loads"].start + unique
        self._load_expand = expand
        self._trim_loads_flat = tr.loads.ravel().copy()
        self._maps = _OutputMaps(np.ascontiguousarray(CD[self._load_rows]), expand, tr.loads,
                                 np.ascontiguousarray(CD[osl["vz"]]), tr.vz_mps,
                                 np.ascontiguousarray(CD[osl["geometry"]]), tr.geometry,
                                 np.ascontiguousarray(CD[osl["shape"]]), tr.shape_m)
        self._maps.imu_rows = _ImuRows(self.gust_system.system, osl["extra"], op.trim.x, op.trim.model, stations)
        self._slices = self.gust_system.input_slices
        self._u = np.zeros(self.discrete.n_inputs)
        self.reset()

    # ------------------------------------------------------------------ state
    def _reset_state(self):
        self.stepper = propagation.Stepper(self.discrete, outputs=self._rigid_rows)
        self._u = np.zeros(self.discrete.n_inputs)
        self._y_rigid = np.empty(self._rigid_rows.size)

    def _thrust_changed(self, thrust_n):
        self._u[self._slices["thrust"]] = thrust_n - self.description.trim.thrust_n

    def step(self):
        """Advance one step with the current command; returns the snapshot at the start of the step.

        Cost: the state update plus the nine rigid-body rows; the snapshot's loads, vertical
        velocities and shape are evaluated (from its stored state) only if read.
        """
        act = self._actuators
        if act.step():
            np.subtract(act.applied, act.trim_rad, out=self._u[self._slices["flap"]])
        gust = self._gust.next()
        u = self._u
        u[self._slices["gust"]] = gust
        zu = np.concatenate((self.stepper.state, u))
        y = self.stepper.step(u, out=self._y_rigid)
        rigid = self.description.trim.rigid + y
        alpha = linear_alpha(rigid, self.description.trim.rigid)
        if not -MAX_ANGLE_OF_ATTACK_RAD <= alpha <= MAX_ANGLE_OF_ATTACK_RAD:
            raise self._out_of_range(self._k, alpha)
        attitude, position = self._path.step(rigid)
        snap = Snapshot(self._k * self.dt_s, rigid=rigid, attitude_rad=attitude, position_m=position, gust_mps=gust,
                        controls_rad=act.applied, thrust_n=self._thrust_view, state=zu, outputs=self._maps,
                        gust_preview_mps=self._gust.preview_mps)
        self._k += 1
        return snap

    def _out_of_range(self, k, alpha):
        t = k * self.dt_s
        return OutOfRangeError(
            f"t = {t:.4g} s: the angle of attack at the reference node (linearized) reaches {math.degrees(alpha):.1f} deg, beyond "
            f"the {math.degrees(MAX_ANGLE_OF_ATTACK_RAD):.0f} deg of attached flow (and far beyond the small "
            f"perturbations a linear model stands for); the run stops at t = {t - self.dt_s:.4g} s, reset to go on",
            t - self.dt_s, "angle_of_attack_rad", "reference node", alpha, MAX_ANGLE_OF_ATTACK_RAD)

    def shape_m(self):
        z = self.stepper.state
        return self._maps.shape(np.concatenate((z, self._u)))

    # ------------------------------------------------------------------ batch
    def _chunks(self, n_steps, rows, post, chunk_steps=BATCH_CHUNK_STEPS, progress=None):
        """Advance ``n_steps`` open loop (held command) in chunks; yields ``post(k0, n, controls, gust,
        rigid, y, attitude, position)`` of every chunk, ``y`` the output rows ``rows`` (the rigid rows
        are always evaluated, first, for the attitude and position).

        Pipelined by one chunk: the output product of chunk c and ``post`` run on the propagator's
        worker thread (in chunk order) while this thread makes chunk c + 1's gust and scans it
        (:class:`propagation.ChunkPropagator`; the same values as the sequential order).  ``y`` is a
        view of a buffer reused two chunks later: ``post`` copies what it keeps.
        """
        sl = self._slices
        trim = self.description.trim
        rows = np.concatenate([self._rigid_rows, np.asarray(rows, dtype=int)])
        n_r = self._rigid_rows.size
        chunk = min(int(chunk_steps), n_steps)
        u = np.empty((chunk, self.discrete.n_inputs))
        y_buffers = [np.empty((chunk, rows.size)) for _ in range(2)]

        def job(y, k0, n, ctrl, g):
            r = trim.rigid + y[:, :n_r]
            att, pos = self._path.chunk(r)
            return post(k0, n, ctrl, g, r, y[:, n_r:], att, pos)

        queued = None  # (steps done after it, future) of the chunk whose outputs are being computed
        done = c = 0
        with propagation.ChunkPropagator(self.discrete, self.stepper.state, outputs=rows, chunk_steps=chunk,
                                       overlap_outputs=n_steps > chunk) as prop:
            while done < n_steps or queued is not None:
                ahead = None
                if done < n_steps:
                    n = min(chunk, n_steps - done)
                    ctrl = self._actuators.held(n)
                    u[:n, sl["flap"]] = ctrl - trim.controls_rad
                    u[:n, sl["thrust"]] = self.thrust_n - trim.thrust_n
                    g = self._gust.take(n)
                    u[:n, sl["gust"]] = g
                    fut = prop.submit(u[:n], out=y_buffers[c % 2][:n], checked=True,
                                      then=partial(job, k0=self._k + done, n=n, ctrl=ctrl, g=g))
                    done += n
                    c += 1
                    ahead = (done, fut)
                if queued is not None:
                    yield queued[1].result()
                    if progress is not None:
                        progress(queued[0], n_steps)
                queued = ahead
            z = prop.state
        self._k += n_steps
        self.stepper.reset(z)
        self._u[:] = u[(n_steps - 1) % chunk]

    def run(self, n_steps, progress=None, *, shape_stride=0, keep=True, on_chunk=None):
        n_steps = check_steps(n_steps)
        shape_stride = check_shape_stride(shape_stride)
        d = self.description
        lay = d.outputs
        osl = self._osl
        n_q = len(LOAD_QUANTITIES)
        rows = [self._load_rows, np.arange(osl["vz"].start, osl["geometry"].stop)]  # vz, then geometry
        if shape_stride:
            rows.append(np.arange(osl["shape"].start, osl["shape"].stop))
        rows = np.concatenate(rows)
        n_l, n_vz, n_g = self._load_rows.size, lay.n_nodes, lay.n_geometry  # distinct load rows, then expanded
        n_lvg = n_l + n_vz + n_g
        n_s, n_c = d.n_strips, len(d.surface_names)
        trim = d.trim
        shape_rows = None
        if keep:  # the whole record is allocated once; chunks are views into it
            full = dict(t=np.empty(n_steps), loads=np.empty((n_steps, n_q, lay.n_sides)), rigid=np.empty((n_steps, 9)),
                        att=np.empty((n_steps, 3)), pos=np.empty((n_steps, 3)), gust=np.empty((n_steps, n_s)),
                        ctrl=np.empty((n_steps, n_c)), vz=np.empty((n_steps, n_vz)), geo=np.empty((n_steps, n_g)))
            if shape_stride:
                shape_rows = np.flatnonzero((self._k + np.arange(n_steps)) % shape_stride == 0)
                full["shape"] = np.empty((shape_rows.size, n_vz, 3))
        k_start = self._k

        def post(k0, n, ctrl, g, r, y, att, pos):  # on the propagator's worker, chunk by chunk
            a = k0 - k_start
            b = a + n
            if keep:
                t, loads, vz, geo = full["t"][a:b], full["loads"][a:b], full["vz"][a:b], full["geo"][a:b]
                for key, value in (("rigid", r), ("att", att), ("pos", pos), ("gust", g), ("ctrl", ctrl)):
                    full[key][a:b] = value
                r, att, pos, g, ctrl = (full[key][a:b] for key in ("rigid", "att", "pos", "gust", "ctrl"))
            else:
                t, loads, vz, geo = np.empty(n), np.empty((n, n_q, lay.n_sides)), np.empty((n, n_vz)), np.empty((n, n_g))
            np.multiply(k0 + np.arange(n), self.dt_s, out=t)
            flat = loads.reshape(n, -1)  # a view (contiguous rows): take + add, no temporary (2x faster)
            np.take(y[:, :n_l], self._load_expand, axis=1, out=flat, mode="wrap")  # valid indices: 'wrap' skips the bounds check (2x)
            flat += self._trim_loads_flat
            np.add(trim.vz_mps, y[:, n_l:n_l + n_vz], out=vz)
            np.add(trim.geometry, y[:, n_l + n_vz:n_lvg], out=geo)
            alpha = geo[:, -1]  # the linearized angle of attack at the reference node (geometry 'alpha')
            bad = np.flatnonzero(np.abs(alpha) > MAX_ANGLE_OF_ATTACK_RAD)
            if bad.size and not stop:  # the chunk ends at the last step inside the range; the run stops
                cut = int(bad[0])
                exc = self._out_of_range(k0 + cut, alpha[cut])
                exc.rows_kept, exc.chunk_start = a + cut, a
                stop.append(exc)
                t, loads, r, att, pos, g, ctrl, vz, geo = (v[:cut] for v in (t, loads, r, att, pos, g, ctrl, vz, geo))
            if shape_stride:
                idx = np.arange((-k0) % shape_stride, t.shape[0], shape_stride)
                shapes = trim.shape_m + y[idx, n_lvg:].reshape(idx.size, -1, 3)
                if keep:
                    lo = np.searchsorted(shape_rows, a)
                    full["shape"][lo:lo + idx.size] = shapes
            else:
                idx, shapes = None, None
            return a, ((t, loads, r, att, pos, g, ctrl, vz, geo, shapes, idx) if on_chunk is not None else None)

        stop = []  # the OutOfRangeError of the chunk that left the range
        for a, pieces in self._chunks(n_steps, rows, post, progress=progress):
            if on_chunk is not None:
                on_chunk(self._record(*pieces))
            if stop and a >= stop[0].chunk_start:  # (the worker may have flagged a later chunk already)
                break  # closes the pipeline (the state is stale: reset to go on)
        if stop:
            exc, m = stop[0], stop[0].rows_kept
            exc.record = None  # the record up to the last step inside the range goes with the error
            if keep and m:
                sr = shape_rows[shape_rows < m] if shape_rows is not None else None
                exc.record = self._record(full["t"][:m], full["loads"][:m], full["rigid"][:m], full["att"][:m],
                                          full["pos"][:m], full["gust"][:m], full["ctrl"][:m], full["vz"][:m],
                                          full["geo"][:m], full["shape"][:sr.size] if sr is not None else None, sr)
            raise exc
        if not keep:
            return None
        return self._record(full["t"], full["loads"], full["rigid"], full["att"], full["pos"], full["gust"],
                            full["ctrl"], full["vz"], full["geo"], full.get("shape"), shape_rows)

    def _record(self, t, loads, rigid, att, pos, gust, ctrl, vz, geo, shapes, idx):
        d = self.description
        tr = d.trim
        return SimulationRecord(t_s=t, loads=loads, rigid=rigid, attitude_rad=att, position_m=pos, gust_mps=gust,
                                controls_rad=ctrl, layout=d.outputs, strip_y_m=d.strip_y_m.copy(),
                                settings=self.settings(), vz_mps=vz, geometry=geo, shape_m=shapes, shape_index=idx,
                                trim_loads=tr.loads, trim_rigid=tr.rigid, trim_vz_mps=tr.vz_mps,
                                trim_geometry=tr.geometry, surface_names=d.surface_names)

    def run_outputs(self, n_steps, names, progress=None, *, chunk_steps=65536):
        """Batch run that keeps only the named outputs, as perturbations about trim (cheaper than
        :meth:`run` for long statistical runs: few output rows).

        Returns
        -------
        t_s : ndarray, shape (n_steps,)
        y : ndarray, shape (n_steps, len(names))
            [output units] ``output - trim`` of each name (:attr:`OutputLayout.names` or an alias).
        """
        n_steps = check_steps(n_steps)
        d = self.description
        idx = np.array([d.output_index(nm) for nm in names], dtype=int)
        t = np.empty(n_steps)
        y_out = np.empty((n_steps, idx.size))
        k_start = self._k

        def post(k0, n, _c, _g, _r, y, _a, _p):
            a = k0 - k_start
            t[a:a + n] = (k0 + np.arange(n)) * self.dt_s
            y_out[a:a + n] = y

        for _ in self._chunks(n_steps, idx, post, chunk_steps=chunk_steps, progress=progress):
            pass
        return t, y_out

    # ------------------------------------------------------------------ statistics
    def predicted_statistics(self, names=RMS_OUTPUTS, *, check_grid=False):
        from .statistics import frequency_domain_statistics

        return frequency_domain_statistics(self.operating_point, self.turbulence_settings, names,
                                           cutoff_radps=self.cutoff_radps, projection=self.projection,
                                           check_grid=check_grid)

    def settings(self):
        return {**super().settings(), "cutoff_radps": self.cutoff_radps}
