"""One step of a simulation: :class:`Snapshot`, with outputs evaluated when first read.

A plant's state vector holds everything the outputs of a step depend on; evaluating every load,
vertical velocity and the deformed shape at every step costs more than the step itself, and a
closed loop reads a few of them.  So a snapshot carries the cheap values (time, rigid-body
values, attitude, position, gust, applied inputs) and the plant's state, and evaluates the rest
through the plant's :class:`SnapshotOutputs` the first time they are read.
"""

from __future__ import annotations

import abc

import numpy as np

from ..errors import InputError


class SnapshotOutputs(abc.ABC):
    """How a plant evaluates the outputs of its snapshots from their stored state.

    ``state`` is whatever the plant stores per snapshot (a 1-D array); ``states`` a stack of
    them (n, ...).  Every method returns trim + perturbation.
    """

    @abc.abstractmethod
    def loads(self, state):
        """(4, n_sides) M1 M2 M3 [N m], F3 [N] at every load station."""

    @abc.abstractmethod
    def vz(self, state):
        """(n_nodes,) [m/s] inertial vertical velocity (up) of every node."""

    @abc.abstractmethod
    def shape(self, state):
        """(n_nodes, 3) [m] node positions, flight frame, about the reference node."""

    @abc.abstractmethod
    def geometry(self, state):
        """(n_geometry,) tip deflection and twist, outer-panel dihedral, angle of attack (:mod:`.geometry`)."""

    @abc.abstractmethod
    def load_values(self, state, index):
        """A few loads by flat index into ``loads.ravel()`` (tuple of int)."""

    @abc.abstractmethod
    def vz_values(self, state, index):
        """A few vertical velocities by 0-based node index (tuple of int)."""

    def imu(self, state, rate, heading_rad):
        """(n_stations, 16) exact IMU values (:data:`.sensors.IMU_TRUTH`) at every station of the description
        (:func:`.sensors.imu_kinematics`); ``rate`` is what the plant stored of the state's rate."""
        raise InputError(f"{type(self).__name__} gives no IMU values")

    def imu_many(self, states, rates, heading_rad):
        """(n, n_stations, 16) :meth:`imu` of many snapshots (``states`` (n, ...), ``rates`` (n, ...) or
        None, ``heading_rad`` (n,)); plants override this with one product; this default loops."""
        return np.array([self.imu(s, None if rates is None else rates[i], h)
                         for i, (s, h) in enumerate(zip(states, heading_rad))])

    def many(self, states, *, load_index=(), vz_index=(), loads=None, shape=None, geometry=False):
        """Outputs of many snapshots at once; ``loads``/``shape`` are lists of positions in
        ``states`` (or None), ``geometry`` whether to evaluate it for all.  Plants override this with
        one product per kind; this default loops."""
        out = {"load_values": np.array([self.load_values(s, load_index) for s in states]).reshape(len(states), -1),
               "vz_values": np.array([self.vz_values(s, vz_index) for s in states]).reshape(len(states), -1)}
        if geometry:
            out["geometry"] = np.array([self.geometry(s) for s in states])
        if loads is not None:
            out["loads"] = np.array([self.loads(states[i]) for i in loads])
        if shape is not None:
            out["shape"] = np.array([self.shape(states[i]) for i in shape])
        return out


class Snapshot:
    """Everything at one step (time t_k, before the step's inputs act).

    Attributes
    ----------
    t_s : float
    rigid : ndarray, shape (9,)
        u v w [m/s], p q r [rad/s], g_x g_y g_z [-] at the reference node, body FLU.
    attitude_rad : ndarray, shape (3,)
        Roll, pitch (nose up), heading.
    position_m : ndarray, shape (3,)
        Flight frame (x along the trim heading, y left, z up), integrated from the rigid velocities.
    gust_mps : ndarray, shape (n_strips,)
        Vertical gust velocity at each strip, held over the step.
    gust_preview_mps : ndarray, shape (n_strips,), or None
        The gust preview (``TurbulenceSettings.preview_time_s`` T > 0): the gust each strip meets at
        t_k + T, i.e. the ``gust_mps`` of the snapshot T later (bit for bit without preview noise),
        plus the preview noise; None without a preview.
    controls_rad : ndarray, shape (n_surfaces,)
        Applied deflections (after the actuator limits), held over the step.
    thrust_n : ndarray, shape (n_motors,)
    loads : ndarray, shape (4, n_sides)
        M1 M2 M3 [N m], F3 [N] at every node side, trim + perturbation; evaluated when first read.
    vz_mps : ndarray, shape (n_nodes,)
        Inertial vertical velocity (up) of every node; evaluated when first read.
    geometry : ndarray, shape (n_geometry,)
        Tip deflection and twist, outer-panel dihedral, angle of attack; evaluated when first read.
    shape_m : ndarray, shape (n_nodes, 3)
        Deformed node positions (flight frame about the reference node); evaluated when first read.
    imu : ndarray, shape (n_stations, 16)
        What an IMU at each station of ``description.imu_stations`` reads, exactly: specific force
        [m/s^2], angular velocity [rad/s] (station FLU) and orientation quaternion (x y z w, in the
        flight frame), then the station's velocity and gravity direction (station FLU)
        (:data:`.sensors.IMU_TRUTH`); evaluated when first read.

    Arrays are shared with the simulator where they do not change; treat them as read-only.
    """

    __slots__ = ("t_s", "rigid", "attitude_rad", "position_m", "gust_mps", "controls_rad", "thrust_n",
                 "gust_preview_mps", "_state", "_outputs", "_loads", "_vz", "_shape", "_geometry", "_rate", "_imu")

    def __init__(self, t_s, loads=None, rigid=None, attitude_rad=None, position_m=None, gust_mps=None,
                 controls_rad=None, thrust_n=None, vz_mps=None, shape_m=None, *, state=None, outputs=None,
                 gust_preview_mps=None, rate=None):
        self.t_s = t_s
        self.rigid = rigid
        self.attitude_rad = attitude_rad
        self.position_m = position_m
        self.gust_mps = gust_mps
        self.controls_rad = controls_rad
        self.thrust_n = thrust_n
        self.gust_preview_mps = gust_preview_mps
        self._loads = loads
        self._vz = vz_mps
        self._shape = shape_m
        self._geometry = None
        self._state = state
        self._outputs = outputs
        self._rate = rate
        self._imu = None

    def _need(self, what):
        if self._state is None:
            raise InputError(f"this Snapshot carries no state to evaluate {what} from")

    @property
    def loads(self):
        if self._loads is None:
            self._need("loads")
            self._loads = self._outputs.loads(self._state)
        return self._loads

    @property
    def vz_mps(self):
        if self._vz is None:
            self._need("vertical velocities")
            self._vz = self._outputs.vz(self._state)
        return self._vz

    @property
    def shape_m(self):
        if self._shape is None:
            self._need("the shape")
            self._shape = self._outputs.shape(self._state)
        return self._shape

    @property
    def geometry(self):
        if self._geometry is None:
            self._need("the geometry outputs")
            self._geometry = self._outputs.geometry(self._state)
        return self._geometry

    @property
    def imu(self):
        if self._imu is None:
            self._need("the IMU values")
            self._imu = self._outputs.imu(self._state, self._rate, self.attitude_rad[2])
        return self._imu

    def load_values(self, index):
        """A few loads, by flat index into ``loads.ravel()`` (a tuple of int), without evaluating all."""
        if self._loads is not None:
            return self._loads.ravel()[list(index)]
        self._need("loads")
        return self._outputs.load_values(self._state, tuple(index))

    def vz_values(self, index):
        """A few vertical velocities, by node index (0-based tuple), without evaluating all."""
        if self._vz is not None:
            return self._vz[list(index)]
        self._need("vertical velocities")
        return self._outputs.vz_values(self._state, tuple(index))

    @staticmethod
    def evaluate_many(snapshots, *, load_index=(), vz_index=(), loads=False, shape=False, geometry=False):
        """Outputs of many snapshots of one simulation at once (one matrix product per kind).

        Parameters
        ----------
        snapshots : sequence of Snapshot
        load_index : tuple of int
            Flat indices into ``loads.ravel()`` (as :meth:`load_values`).
        vz_index : tuple of int
            Node indices (as :meth:`vz_values`).
        loads, shape : bool or sequence of int
            True: also the full loads (n, 4, n_sides) / shapes (n, n_nodes, 3) of every snapshot;
            a sequence of positions: of those snapshots only (in that order).
        geometry : bool
            Also the geometry outputs (n, n_geometry) of every snapshot.

        Returns
        -------
        dict
            ``load_values`` (n, len(load_index)), ``vz_values`` (n, len(vz_index)) and, if asked,
            ``loads``, ``shape`` and ``geometry``; equal to the per-snapshot properties up to rounding.
        """
        snaps = list(snapshots)
        pick = {}
        for key, want in (("loads", loads), ("shape", shape)):
            if want is True:
                pick[key] = list(range(len(snaps)))
            elif want is not False and want is not None:
                pick[key] = [int(i) for i in want]
        outputs = snaps[0]._outputs if snaps else None
        if not snaps or any(s._state is None or s._outputs is not outputs for s in snaps):
            out = {"load_values": np.array([s.load_values(load_index) for s in snaps]).reshape(len(snaps), -1),
                   "vz_values": np.array([s.vz_values(vz_index) for s in snaps]).reshape(len(snaps), -1)}
            if "loads" in pick:
                out["loads"] = np.array([snaps[i].loads for i in pick["loads"]])
            if "shape" in pick:
                out["shape"] = np.array([snaps[i].shape_m for i in pick["shape"]])
            if geometry:
                out["geometry"] = np.array([s.geometry for s in snaps])
            return out
        return outputs.many(np.array([s._state for s in snaps]), load_index=tuple(load_index),
                            vz_index=tuple(vz_index), loads=pick.get("loads"), shape=pick.get("shape"),
                            geometry=bool(geometry))

    @staticmethod
    def evaluate_imu(snapshots):
        """(n, n_stations, 16) exact IMU values (:attr:`imu`) of many snapshots of one simulation at
        once (one product for the linear plant); equal to the per-snapshot :attr:`imu` up to rounding."""
        snaps = list(snapshots)
        outputs = snaps[0]._outputs if snaps else None
        if not snaps or any(s._imu is not None or s._state is None or s._outputs is not outputs for s in snaps):
            return np.array([s.imu for s in snaps])
        rates = None if snaps[0]._rate is None else np.array([s._rate for s in snaps])
        return outputs.imu_many(np.array([s._state for s in snaps]), rates,
                                np.array([s.attitude_rad[2] for s in snaps]))

    def __repr__(self):
        return (f"Snapshot(t_s={self.t_s!r}, rigid={self.rigid!r}, attitude_rad={self.attitude_rad!r}, "
                f"position_m={self.position_m!r})")
