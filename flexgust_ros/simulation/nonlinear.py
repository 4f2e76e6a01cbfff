"""The nonlinear plant: the full intrinsic-beam and Peters model marched in time under gusts and commands.

:class:`NonlinearPlant` is the :class:`~.interface.Simulator` of
:class:`~flexgust_ros.analysis.marching.NonlinearMarcher` (the residual of eq. 39 and one
Berci-Righi gust filter per strip in one implicit system, two-stage L-stable SDIRK, modified
Newton; docs/nonlinear_marching.md).  It shares with the linear plant the actuators, the gust
stream and the flight-path integration (:mod:`.inputs`, :mod:`.kinematics`), the description and
the output names, so the same commands and seed give the same inputs and the same outputs, and at
small amplitude the same response (tests/test_plants.py, tests/test_nonlinear_plant.py).

Outputs come from the state x_k itself: the loads are its internal-force states (the node sides'
F and M), the velocities its V and Omega, the vertical velocities -(g . V)/|g| at every node, the
shape the integrated curvatures (:func:`flexgust_ros.model.shape.deformed_positions`), the geometry
outputs exactly (:func:`.geometry.evaluate`).  The snapshot of step k holds x_k, which the step
k - 1 computed with the inputs of that step: unlike the linear plant's, its loads carry no direct
feedthrough of the deflection applied over [t_k, t_k + dt), so a flap step shows in the loads one
step later (at most 3.6e-3 of the peak of F3 in a step response, docs/nonlinear_marching.md).

The gust of the nonlinear plant is the vertical field of the turbulence stream, of which each strip
of the deformed wing sees the component along its current normal and whose lift acts along that
normal: the ``vertical`` projection of the linear models.  The unit-normal reading has no meaning
for a deforming wing, so this plant refuses it.

A step that fails (Newton does not converge, a non-finite state, a strip beyond attached flow)
raises the engine's named error with the snapshot of the last good step attached as
``error.snapshot``; :meth:`~.interface.Simulator.run` then attaches the record up to that step as
``error.record``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..analysis.frequency import GustProjection
from ..analysis.marching import GustAeroelasticSystem, MarchingSettings, NonlinearMarcher
from ..analysis.operating_point import OperatingPoint
from ..analysis.outputs import outputs
from ..errors import FlexgustError, InputError
from ..model.shape import deformed_positions
from .description import describe
from .geometry import evaluate as evaluate_geometry
from .geometry import geometry_outputs
from .gust_system import flu_rows, output_layout
from .interface import RMS_OUTPUTS, PlantKind
from .plant import Plant
from .sensors import imu_kinematics, imu_kinematics_many
from .settings import TurbulenceSettings, check_step
from .snapshot import Snapshot, SnapshotOutputs


class _StateOutputs(SnapshotOutputs):
    """The outputs of a nonlinear snapshot from its model state x (layout ``model.states``)."""

    def __init__(self, op: OperatingPoint, layout):
        m = op.trim.model
        self.model = m
        st = m.states
        C = outputs(list(layout.load_names), op.lin).C
        self.load_index = np.argmax(C != 0, axis=1)  # each load is one state (a unit row)
        self.load_shape = (len(layout.load_names) // layout.n_sides, layout.n_sides)
        self.V_index = st.indices("V")
        self.g_index = st.indices("g")
        C_rigid, _ = flu_rows(op.lin)
        self.rigid_cols = np.flatnonzero(np.any(C_rigid != 0, axis=0))
        self.rigid_matrix = np.ascontiguousarray(C_rigid[:, self.rigid_cols])
        self.geometry_defn = geometry_outputs(m)
        self.start_frame = op.trim.shape.reference_frame
        self.imu_stations = None  # set by the plant from its description

    def _imu_states(self, x, rate):
        i = self.imu_index
        return np.stack([x[..., i[0]], x[..., i[1]], rate[..., i[0]], rate[..., i[1]], x[..., i[2]]], axis=-2)

    def imu(self, x, rate, heading_rad):
        """Exact IMU values from x_k and the integrator's rate at t_k (that of the step that ended there)."""
        s = self.imu_stations
        return imu_kinematics(self._imu_states(x, rate), s.offset_m, self.model.g0, heading_rad, s.trim_yaw_rad)

    def imu_many(self, x, rate, heading_rad):
        s = self.imu_stations
        return imu_kinematics_many(self._imu_states(x, rate), s.offset_m, self.model.g0, heading_rad, s.trim_yaw_rad)

    def rigid(self, x):
        return x[..., self.rigid_cols] @ self.rigid_matrix.T

    def loads(self, x):
        return x[self.load_index].reshape(self.load_shape)

    def _vz(self, x, nodes):
        V = x[..., self.V_index[nodes]]
        g = x[..., self.g_index[nodes]]
        return -np.einsum("...i,...i->...", g, V) / np.linalg.norm(g, axis=-1)

    def vz(self, x):
        return self._vz(x, slice(None))

    def shape(self, x):
        # one state a step: the compiled chain (0.3 ms against 0.8 ms), whatever else the process loaded
        return deformed_positions(self.model, x, self.start_frame, compiled=np.ndim(x) == 1)

    def geometry(self, x):
        return evaluate_geometry(self.geometry_defn, x, self.shape(x), self.rigid(x))

    def load_values(self, x, index):
        return x[self.load_index[list(index)]]

    def vz_values(self, x, index):
        return self._vz(x, list(index))

    def many(self, states, *, load_index=(), vz_index=(), loads=None, shape=None, geometry=False):
        X = states
        out = {"load_values": X[:, self.load_index[list(load_index)]],
               "vz_values": self._vz(X, list(vz_index)).reshape(X.shape[0], -1)}
        if loads is not None:
            out["loads"] = X[loads][:, self.load_index].reshape((len(loads),) + self.load_shape)
        need = sorted(set(range(X.shape[0])) if geometry else set(shape or ()))
        if need:
            shapes = deformed_positions(self.model, X[need], self.start_frame)
            if shape is not None:
                pos = {k: i for i, k in enumerate(need)}
                out["shape"] = shapes[[pos[k] for k in shape]]
            if geometry:
                out["geometry"] = evaluate_geometry(self.geometry_defn, X, shapes, self.rigid(X))
        elif shape is not None:
            out["shape"] = np.zeros((0, self.model.geometry.n_nodes, 3))
        return out


class NonlinearPlant(Plant):
    """The flying wing marched in time with its full nonlinear model.

    Parameters
    ----------
    operating_point : OperatingPoint
        The trim to start from (and its linearization and modes, for the description, the
        stability and the frequency-domain prediction).
    dt_s : float
        [s] constant step, 0 < dt <= 0.1.
    turbulence : TurbulenceSettings
    marching : MarchingSettings, optional
        Integrator, Newton tolerance and refresh policy, range check; its ``dt_s`` is replaced by
        ``dt_s``.
    projection : GustProjection
        Only ``VERTICAL`` (module docstring).
    system : GustAeroelasticSystem, optional
        Reuse one built for the operating point's model (its Jacobian colouring takes a second).

    Notes
    -----
    Unstable trims run (the time domain is where a user watches the phugoid diverge); the run
    stops with :class:`~flexgust_ros.errors.OutOfRangeError` when a strip leaves attached flow.
    """

    def __init__(self, operating_point: OperatingPoint, *, dt_s=0.01, turbulence=TurbulenceSettings(),
                 marching: MarchingSettings | None = None, projection=GustProjection.VERTICAL,
                 system: GustAeroelasticSystem | None = None):
        if not isinstance(operating_point, OperatingPoint):
            raise InputError(f"operating_point must be an OperatingPoint, got {type(operating_point).__name__}")
        if GustProjection(projection) is not GustProjection.VERTICAL:
            raise InputError("the nonlinear plant's gust is the vertical field seen along each strip's current "
                             "normal: projection must be 'vertical' (the unit-normal reading exists only in the "
                             "linear models)")
        self.dt_s = check_step(dt_s)
        self.operating_point = op = operating_point
        self.projection = GustProjection.VERTICAL
        marching = MarchingSettings() if marching is None else marching
        if not isinstance(marching, MarchingSettings):
            raise InputError(f"marching must be a MarchingSettings, got {type(marching).__name__}")
        self.marching_settings = dataclasses.replace(marching, dt_s=self.dt_s)
        self.engine = NonlinearMarcher(op.trim, self.marching_settings, system=system)
        self.description = d = describe(op, PlantKind.NONLINEAR, self.dt_s, output_layout(op.lin))
        self._set_up_inputs(turbulence)
        self._outputs = _StateOutputs(op, d.outputs)
        self._outputs.imu_stations = d.imu_stations
        self._outputs.imu_index = [self._outputs.model.states.indices(f)[list(d.imu_stations.nodes)]
                                   for f in ("V", "Omega", "g")]
        self._start_x = None
        self.reset()

    # ------------------------------------------------------------------ state
    def _reset_state(self):
        self.engine.reset(self._start_x)

    def start_from(self, x):
        """Restart at t = 0 from model state ``x`` (e.g. trim plus a small multiple of an eigenvector,
        which satisfies the algebraic equations to first order), with a fresh gust stream; :meth:`reset`
        returns to trim."""
        self._start_x = x
        try:
            super().reset()
        finally:
            self._start_x = None

    def step(self):
        """Advance one step with the current command; returns the snapshot at the start of the step.

        Raises the engine's named error (NewtonConvergenceError, NonFiniteStateError,
        OutOfRangeError) with ``error.snapshot``, the snapshot of the last good step; the plant stays
        at that step.
        """
        act = self._actuators
        act.step()
        gust = self._gust.next()
        x = self.engine.x.copy()
        rate = self.engine.rate[:x.size].copy()
        rigid = self._outputs.rigid(x)
        attitude, position = self._path.step(rigid)
        snap = Snapshot(self._k * self.dt_s, rigid=rigid, attitude_rad=attitude, position_m=position, gust_mps=gust,
                        controls_rad=act.applied, thrust_n=self._thrust_view, state=x, outputs=self._outputs,
                        gust_preview_mps=self._gust.preview_mps, rate=rate)
        try:
            self.engine.step(act.applied, self._thrust_view, gust)
        except FlexgustError as exc:
            exc.snapshot = snap
            raise
        self._k += 1
        return snap

    def shape_m(self):
        return self._outputs.shape(self.engine.x)

    # ------------------------------------------------------------------ statistics
    def predicted_statistics(self, names=RMS_OUTPUTS, *, check_grid=False):
        """The frequency-domain prediction of the linearization about this plant's trim (the small-
        amplitude limit of the nonlinear plant, ``vertical`` projection)."""
        from .statistics import frequency_domain_statistics

        return frequency_domain_statistics(self.operating_point, self.turbulence_settings, names,
                                           projection=GustProjection.VERTICAL, check_grid=check_grid)

    def settings(self):
        m = self.marching_settings
        return {**super().settings(), "integrator": m.integrator.value, "newton_tolerance": m.tolerance}
