"""The simulator interface: what every plant offers and every adapter uses.

A *plant* (the linear modal plant of :mod:`.linear`; the nonlinear plant to come) is a
:class:`Simulator`.  The ROS node, the example controller's tests, the command line, the demo,
the rerun sink and the campaign runner talk to a plant through this interface only:

* :attr:`Simulator.description`: a frozen :class:`SimulatorDescription` of everything that does
  not change while the plant runs (output layout and labels, load stations, strips, pods,
  surfaces, motors, trim values, actuator limits, stability of the trim, dt);
* :meth:`Simulator.command` (flap deflections [rad]) and :attr:`Simulator.thrust_n` [N];
* :meth:`Simulator.step` -> :class:`~.snapshot.Snapshot` (closed loops, one step at a time);
* :meth:`Simulator.run` -> :class:`~.record.SimulationRecord` (open-loop batch) and
  :meth:`Simulator.run_outputs` (a few outputs, for long statistical runs);
* :meth:`Simulator.reset` (optionally with a new seed) and :meth:`Simulator.set_turbulence`;
* :meth:`Simulator.predicted_statistics`: the frequency-domain RMS of the paper (eqs. 45-49)
  for the plant's trim and gust, the cross-check of a time-domain run.

Conventions (REP 103, SI): body axes FLU (x forward, y left, z up) at the reference node
(midspan); the flight frame has x along the trim heading, y left, z up.  Every output value is
trim plus perturbation.  A snapshot of step k holds the values at t_k = k dt, before the step's
inputs act; the gust and the applied deflections it reports are those held over [t_k, t_k + dt).
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass, field

import numpy as np

from ..errors import FlexgustError, InputError

#: the load quantities of every load station: twisting, flatwise and chordwise bending moment, flatwise shear
LOAD_QUANTITIES = ("M1", "M2", "M3", "F3")
#: their SI units
LOAD_UNITS = ("N m", "N m", "N m", "N")
#: the gust input of each aerodynamic strip (a snapshot's ``gust_mps``): velocity normal to the strip
GUST_QUANTITY = "w_gust"
#: its SI unit
GUST_UNIT = "m/s"
#: rigid-body outputs at the reference node, body FLU: velocities, rates, gravity direction
RIGID_NAMES = ("u", "v", "w", "p", "q", "r", "g_x", "g_y", "g_z")
RIGID_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "-", "-", "-")
#: steps per chunk of the generic batch (:meth:`Simulator.run`): a record of each goes to ``on_chunk``
GENERIC_CHUNK_STEPS = 4096
#: outputs of the RMS cross-check (aliases resolved by :meth:`SimulatorDescription.resolve`)
RMS_OUTPUTS = ("midspan_bending_moment", "midspan_shear", "tip_vz")


class PlantKind(enum.Enum):
    """Which model of the aircraft a simulator marches in time."""

    LINEAR = "linear"  #: the linearized aircraft about trim, modal, exact zero-order hold
    NONLINEAR = "nonlinear"  #: the full intrinsic-beam and Peters model, marched implicitly


def _frozen(a, dtype=float):
    c = np.array(a, dtype=dtype)
    c.flags.writeable = False
    return c


@dataclass(frozen=True)
class OutputLayout:
    """Names of the simulation outputs, grouped.

    Attributes
    ----------
    load_names : tuple of str
        ``"M2@16r"`` etc.: quantity x node side, quantities in :data:`LOAD_QUANTITIES` order, each
        over the node sides from the left tip (node 1-based from the left tip, side ``l``/``r``).
    load_station_m : ndarray
        [m] beam station (from the left tip) of each node side, shape (n_sides,).
    rigid_names : tuple of str
        Velocities and rates at the reference node in body FLU, then the gravity vector (FLU).
    n_sides : int
    vz_names : tuple of str
        ``"vz@1"`` ... ``"vz@31"``: inertial vertical velocity (up) of every node, from the left tip.
    node_station_m : ndarray
        [m] beam station (from the left tip) of each node, shape (n_nodes,).
    geometry_names, geometry_units : tuple of str
        Tip deflection and twist, outer-panel dihedral, angle of attack (:mod:`.geometry`).
    """

    load_names: tuple
    load_station_m: np.ndarray
    rigid_names: tuple
    n_sides: int
    vz_names: tuple = ()
    node_station_m: np.ndarray = None
    geometry_names: tuple = ()
    geometry_units: tuple = ()

    @property
    def n_loads(self):
        return len(self.load_names)

    @property
    def n_nodes(self):
        return len(self.vz_names)

    @property
    def n_geometry(self):
        return len(self.geometry_names)

    @property
    def names(self):
        """Every scalar output: loads, rigid-body values, vertical velocities, geometry (shape excluded)."""
        return self.load_names + self.rigid_names + self.vz_names + self.geometry_names

    @property
    def side_names(self):
        """``"16r"``-style labels of the load stations (node and side), from the left tip."""
        return tuple(n.split("@", 1)[1] for n in self.load_names[:self.n_sides])

    def index(self, name):
        """Row of output ``name`` (``"M2@16r"``, ``"u"``, ``"vz@31"``) in :attr:`names`."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"unknown simulation output {name!r}: expected a load such as 'M2@16r' "
                             f"({', '.join(LOAD_QUANTITIES)} at node sides), a rigid-body value "
                             f"({', '.join(self.rigid_names)}), 'vz@N' (N = 1..{self.n_nodes}) or one of "
                             f"{', '.join(self.geometry_names)}") from None

    def load_slice(self, quantity):
        i = LOAD_QUANTITIES.index(quantity)
        return slice(i * self.n_sides, (i + 1) * self.n_sides)

    def unit(self, name):
        """SI unit of output ``name``."""
        i = self.index(name)
        if i < self.n_loads:
            return LOAD_UNITS[i // self.n_sides]
        i -= self.n_loads
        if i < len(self.rigid_names):
            return RIGID_UNITS[i]
        i -= len(self.rigid_names)
        if i < self.n_nodes:
            return "m/s"
        return self.geometry_units[i - self.n_nodes]

    def group(self, name):
        """(group, position in it) of output ``name``: group 'loads' (position into loads.ravel()),
        'rigid', 'vz' or 'geometry'."""
        i = self.index(name)
        for group, n in (("loads", self.n_loads), ("rigid", len(self.rigid_names)), ("vz", self.n_nodes)):
            if i < n:
                return group, i
            i -= n
        return "geometry", i


@dataclass(frozen=True)
class TrimValues:
    """The outputs and inputs at trim (the values every perturbation is measured from).

    Attributes
    ----------
    controls_rad : ndarray, shape (n_surfaces,)
    thrust_n : ndarray, shape (n_motors,)
    loads : ndarray, shape (4, n_sides)
        M1 M2 M3 [N m], F3 [N] at every load station.
    rigid : ndarray, shape (9,)
        :data:`RIGID_NAMES` at the reference node.
    vz_mps : ndarray, shape (n_nodes,)
    shape_m : ndarray, shape (n_nodes, 3)
        Node positions, flight frame, about the reference node.
    geometry : ndarray, shape (n_geometry,)
        Tip deflection and twist, outer-panel dihedral, angle of attack (:mod:`.geometry`).
    attitude_rad : ndarray, shape (3,)
        Roll, pitch (nose up), heading (0).
    angle_of_attack_rad, flap_rad, thrust_per_motor_n, tip_deflection_m : float
        The trim summary (:class:`~flexgust_ros.analysis.trim.TrimResult`).
    """

    controls_rad: np.ndarray
    thrust_n: np.ndarray
    loads: np.ndarray
    rigid: np.ndarray
    vz_mps: np.ndarray
    shape_m: np.ndarray
    geometry: np.ndarray
    attitude_rad: np.ndarray
    angle_of_attack_rad: float
    flap_rad: float
    thrust_per_motor_n: float
    tip_deflection_m: float

    def __post_init__(self):
        for name in ("controls_rad", "thrust_n", "loads", "rigid", "vz_mps", "shape_m", "geometry", "attitude_rad"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True)
class Stability:
    """Stability of the trim (eigenvalues of the linearization, paper eq. 40).

    Attributes
    ----------
    stable : bool
    unstable_modes : tuple of str
        Labels of the modes with a positive real part.
    phugoid_eigenvalue_per_s : complex or None
        [1/s] the phugoid's eigenvalue (upper half plane), None when no mode carries that label.
    """

    stable: bool
    unstable_modes: tuple
    phugoid_eigenvalue_per_s: complex | None

    @classmethod
    def of(cls, modes):
        """From a :class:`~flexgust_ros.analysis.modes.ModalAnalysis`."""
        try:
            ph = complex(modes.first("phugoid").eigenvalue)
        except Exception:  # noqa: BLE001 - the labelling found no phugoid (e.g. a very light aircraft)
            ph = None
        return cls(stable=bool(modes.stable), unstable_modes=tuple(m.label for m in modes.unstable_modes),
                   phugoid_eigenvalue_per_s=ph)

    def text(self):
        """One line: ``stable; phugoid -0.0512+0.4019j 1/s`` or ``UNSTABLE: phugoid``."""
        if not self.stable:
            return f"UNSTABLE: {', '.join(self.unstable_modes)}"
        if self.phugoid_eigenvalue_per_s is None:
            return "stable"
        ph = self.phugoid_eigenvalue_per_s
        return f"stable; phugoid {ph.real:+.4f}{ph.imag:+.4f}j 1/s"

    def as_dict(self):
        out = {"stable": self.stable, "unstable_modes": list(self.unstable_modes)}
        if self.phugoid_eigenvalue_per_s is not None:
            ph = self.phugoid_eigenvalue_per_s
            out["phugoid_eigenvalue_per_s"] = [ph.real, ph.imag]
        return out


@dataclass(frozen=True)
class SimulatorDescription:
    """What a plant is: everything an adapter needs that does not change while it runs.

    Attributes
    ----------
    plant : PlantKind
    aircraft_name : str
    dt_s : float
        [s] the constant step.
    outputs : OutputLayout
        Names of the loads, rigid-body values and vertical velocities of a snapshot or record.
    surface_names, motor_names, pod_names : tuple of str
        In aircraft-file order (the order of deflection, thrust and pod arrays).
    pod_nodes : tuple of int
        0-based node of each pod.
    pod_hang_m : tuple of float
        [m] how far below its node each pod hangs (node frame).
    strip_y_m : ndarray, shape (n_strips,)
        [m] spanwise position (flight frame, y left) of each aerodynamic strip at trim, from the
        left tip: where the gust is sampled.
    midspan_node : int
        1-based node of the reference node (midspan), as in the output names.
    deflection_limit_rad, rate_limit_rad_per_s : float
        Actuator position and rate limits (every surface).
    trim : TrimValues
    stability : Stability
    aliases : dict
        Output aliases (``midspan_bending_moment`` -> ``M2@16r``, ...), see :meth:`resolve`.
    imu_stations : ImuStations or None
        Where a snapshot's :attr:`~.snapshot.Snapshot.imu` values are (:mod:`.sensors`).
    """

    plant: PlantKind
    aircraft_name: str
    dt_s: float
    outputs: OutputLayout
    surface_names: tuple
    motor_names: tuple
    pod_names: tuple
    pod_nodes: tuple
    pod_hang_m: tuple
    strip_y_m: np.ndarray
    midspan_node: int
    deflection_limit_rad: float
    rate_limit_rad_per_s: float
    trim: TrimValues
    stability: Stability
    aliases: dict = field(default_factory=dict)
    imu_stations: object = None

    def __post_init__(self):
        object.__setattr__(self, "strip_y_m", _frozen(self.strip_y_m))

    @property
    def n_strips(self):
        return self.strip_y_m.size

    @property
    def n_nodes(self):
        return self.outputs.n_nodes

    def resolve(self, name):
        """The canonical output name of ``name`` (an alias or already canonical)."""
        return self.aliases.get(name, name)

    def output_index(self, name):
        """Row of an output (or alias) in :attr:`OutputLayout.names`."""
        return self.outputs.index(self.resolve(name))


class Simulator(abc.ABC):
    """A plant that marches the aircraft in time under gusts and commands.

    Subclasses set :attr:`description` and implement the abstract methods; the batch methods
    have generic implementations on top of :meth:`step` that a plant may replace with faster
    ones giving the same values.
    """

    description: SimulatorDescription

    # ------------------------------------------------------------------ inputs
    @abc.abstractmethod
    def command(self, deflection_rad):
        """Set the commanded deflection of every surface [rad] (absolute, surface order of the
        description); the actuators follow at their rate limit, within their position limit.
        NaN, infinite or wrongly shaped commands raise InputError (the last valid one is kept)."""

    @property
    @abc.abstractmethod
    def thrust_n(self):
        """[N] thrust of every motor (settable; no motor dynamics), a read-only array."""

    @thrust_n.setter
    @abc.abstractmethod
    def thrust_n(self, value):
        ...

    @property
    @abc.abstractmethod
    def command_rad(self):
        """[rad] the commanded deflections (read-only array)."""

    @property
    @abc.abstractmethod
    def controls_rad(self):
        """[rad] the applied deflections at the current step (read-only array)."""

    # ------------------------------------------------------------------ time
    @property
    @abc.abstractmethod
    def k(self):
        """Index of the next step (t_k = k dt is the time of the next snapshot)."""

    @property
    def t_s(self):
        return self.k * self.description.dt_s

    @abc.abstractmethod
    def step(self):
        """Advance one step with the current command; returns the :class:`~.snapshot.Snapshot`
        at the start of the step."""

    def run(self, n_steps, progress=None, *, shape_stride=0, keep=True, on_chunk=None, on_snapshot=None):
        """Open-loop batch run of ``n_steps`` with the current (held) command, from the current state.

        Parameters
        ----------
        n_steps : int
        progress : callable(done, total), optional
        shape_stride : int
            If > 0, also evaluate the deformed shape at the steps whose global index is a multiple
            of ``shape_stride`` (e.g. 2 at dt = 0.01 s for 50 frames per second).
        keep : bool
            False: return None and keep nothing (use ``on_chunk``); memory then stays bounded by
            one chunk whatever ``n_steps``.
        on_chunk : callable(SimulationRecord), optional
            Called with the record of every chunk of steps as it is done.
        on_snapshot : callable(Snapshot), optional
            Called with every snapshot in order, each row of the records (e.g. a
            :class:`~.sensors.SensorHistory`; the last good snapshot of a failed step too); only this
            generic batch offers it (call ``Simulator.run(plant, ...)`` on a plant with its own).

        Returns
        -------
        SimulationRecord or None
        """
        from .record import concatenate_records, record_from_snapshots

        n_steps = check_steps(n_steps)
        shape_stride = check_shape_stride(shape_stride)
        kept = []
        done = 0
        while done < n_steps:
            n = min(GENERIC_CHUNK_STEPS, n_steps - done)
            snaps = []
            try:
                for _ in range(n):
                    snaps.append(self.step())
                    if on_snapshot is not None:
                        on_snapshot(snaps[-1])
            except FlexgustError as exc:
                # the record up to the last good step goes with the error (and to on_chunk)
                last = getattr(exc, "snapshot", None)
                if last is not None:
                    snaps.append(last)
                    if on_snapshot is not None:  # a row of the record: the sensors see it too
                        on_snapshot(last)
                if snaps:
                    rec = record_from_snapshots(self, snaps, shape_stride)
                    if on_chunk is not None:
                        on_chunk(rec)
                    kept.append(rec)
                exc.record = concatenate_records(kept) if kept and keep else None
                raise
            rec = record_from_snapshots(self, snaps, shape_stride)
            if on_chunk is not None:
                on_chunk(rec)
            if keep:
                kept.append(rec)
            done += n
            if progress is not None:
                progress(done, n_steps)
        return concatenate_records(kept) if keep else None

    def run_outputs(self, n_steps, names, progress=None):
        """Batch run that keeps only the named outputs, as perturbations about trim.

        Returns
        -------
        t_s : ndarray, shape (n_steps,)
        y : ndarray, shape (n_steps, len(names))
            [output units] ``output - trim`` of each name (:attr:`OutputLayout.names` or an alias).
        """
        n_steps = check_steps(n_steps)
        d = self.description
        idx = [d.output_index(n) for n in names]
        t = np.empty(n_steps)
        y = np.empty((n_steps, len(idx)))
        done = 0

        def keep_chunk(rec):
            nonlocal done
            n = rec.n_steps
            t[done:done + n] = rec.t_s
            for j, name in enumerate(names):
                y[done:done + n, j] = rec.perturbation(d.resolve(name))
            done += n

        self.run(n_steps, progress, keep=False, on_chunk=keep_chunk)
        return t, y

    # ------------------------------------------------------------------ state
    @abc.abstractmethod
    def reset(self, seed=None):
        """Back to trim at t = 0 with a fresh turbulence stream (same seed: the same encounter);
        ``seed`` replaces the turbulence seed."""

    @property
    @abc.abstractmethod
    def turbulence_settings(self):
        """The :class:`~.settings.TurbulenceSettings` of the run."""

    @abc.abstractmethod
    def set_turbulence(self, turbulence):
        """Replace the gust settings and :meth:`reset`."""

    @abc.abstractmethod
    def shape_m(self):
        """[m] deformed node positions now (flight frame, about the reference node), shape (n_nodes, 3)."""

    # ------------------------------------------------------------------ statistics
    @abc.abstractmethod
    def predicted_statistics(self, names=RMS_OUTPUTS, *, check_grid=False):
        """The frequency-domain prediction of the RMS of ``names`` (eqs. 45-49, exact Sears
        function) for this plant's trim and gust settings; a
        :class:`~flexgust_ros.analysis.frequency.ResponseStatistics`.  InputError for a
        deterministic gust (1-cos, none)."""

    @abc.abstractmethod
    def settings(self):
        """The run's settings (SI units in the key names), JSON-serialisable."""


def check_steps(n_steps):
    """``n_steps`` as an int > 0, else InputError."""
    if isinstance(n_steps, bool) or not (isinstance(n_steps, (int, np.integer)) and n_steps > 0):
        raise InputError(f"number of steps {n_steps!r}: expected a positive integer")
    return int(n_steps)


def check_shape_stride(shape_stride):
    if isinstance(shape_stride, bool) or not isinstance(shape_stride, (int, np.integer)) or shape_stride < 0:
        raise InputError(f"shape_stride {shape_stride!r}: expected an integer >= 0")
    return int(shape_stride)
