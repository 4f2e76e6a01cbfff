"""A batch run's time histories: :class:`SimulationRecord`, and its ``.npz`` file."""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .interface import LOAD_QUANTITIES, LOAD_UNITS, RIGID_UNITS, OutputLayout

#: keys of :meth:`SimulationRecord.save_npz`, with their meaning (also written into the file)
NPZ_KEYS = {
    "t_s": "(n,) [s] time of each row, t_k = k dt (start of the step)",
    "gust_mps": "(n, n_strips) [m/s] gust velocity normal to each strip (from the left tip), held over the step",
    "strip_y_m": "(n_strips,) [m] projected spanwise position of each strip at trim (flight frame, y left)",
    "midspan_bending_moment_nm": "(n,) [N m] M2 on the right side of the midspan node (paper Table 2), trim + perturbation",
    "midspan_shear_n": "(n,) [N] F3 on the right side of the midspan node, trim + perturbation",
    "tip_vertical_velocity_mps": "(n,) [m/s] inertial vertical velocity (up) of the right tip node",
    "loads": "(n, 4, n_sides) M1 M2 M3 [N m], F3 [N] at every node side, trim + perturbation",
    "trim_loads": "(4, n_sides) the loads at trim",
    "load_names": "(4 n_sides,) names of loads.reshape(n, -1) columns, e.g. 'M2@16r' (node 16, right side)",
    "load_quantities": "(4,) 'M1', 'M2', 'M3', 'F3': axis 1 of loads",
    "load_units": "(4,) 'N m', 'N m', 'N m', 'N'",
    "load_station_m": "(n_sides,) [m] beam station of each node side, from the left tip: axis 2 of loads",
    "vz_mps": "(n, n_nodes) [m/s] inertial vertical velocity (up) of every node (from the left tip)",
    "node_station_m": "(n_nodes,) [m] beam station of each node, from the left tip",
    "controls_rad": "(n, n_surfaces) [rad] applied flap deflections",
    "surface_names": "(n_surfaces,) control surface names (columns of controls_rad)",
    "rigid": "(n, 9) u v w [m/s], p q r [rad/s], g_x g_y g_z [-]: reference node, body FLU",
    "rigid_names": "(9,) names of the rigid columns",
    "rigid_units": "(9,) units of the rigid columns",
    "attitude_rad": "(n, 3) [rad] roll, pitch (nose up), heading",
    "position_m": "(n, 3) [m] position of the reference node, flight frame (x along the trim heading, y left, z up)",
    "geometry": "(n, n_geometry) tip deflection [m] and twist [rad], outer-panel dihedral [rad], angle of attack [rad]",
    "geometry_names": "(n_geometry,) names of the geometry columns, e.g. 'dz@31', 'twist@31', 'dihedral@r', 'alpha'",
    "geometry_units": "(n_geometry,) units of the geometry columns",
    "seed": "() turbulence seed",
    "settings_json": "() the run's settings as JSON text (SI units in the key names)",
    "description": "() this table as text",
}


@dataclass(frozen=True)
class SimulationRecord:
    """A batch run; all arrays have one row per step (time t_k at the start of the step).

    Attributes
    ----------
    t_s : ndarray, shape (n,)
    loads : ndarray, shape (n, 4, n_sides)
        Trim + perturbation.
    rigid : ndarray, shape (n, 9)
    attitude_rad, position_m : ndarray, shape (n, 3)
    gust_mps : ndarray, shape (n, n_strips)
    controls_rad : ndarray, shape (n, n_surfaces)
    layout : OutputLayout
    strip_y_m : ndarray, shape (n_strips,)
    settings : dict
    vz_mps : ndarray, shape (n, n_nodes) or None
        Inertial vertical velocity (up) of every node.
    geometry : ndarray, shape (n, n_geometry) or None
        :attr:`OutputLayout.geometry_names`: tip deflection and twist, outer-panel dihedral, angle of attack.
    shape_m : ndarray, shape (n_frames, n_nodes, 3) or None
        Deformed node positions at the rows ``shape_index`` (``run(..., shape_stride=k)``).
    shape_index : ndarray of int, shape (n_frames,) or None
        Rows of the record (indices into ``t_s``) at which ``shape_m`` was evaluated.
    trim_loads : ndarray, shape (4, n_sides)
    trim_rigid : ndarray, shape (9,)
    trim_vz_mps : ndarray, shape (n_nodes,)
    trim_geometry : ndarray, shape (n_geometry,)
    surface_names : tuple of str
    """

    t_s: np.ndarray
    loads: np.ndarray
    rigid: np.ndarray
    attitude_rad: np.ndarray
    position_m: np.ndarray
    gust_mps: np.ndarray
    controls_rad: np.ndarray
    layout: OutputLayout
    strip_y_m: np.ndarray
    settings: dict = field(default_factory=dict)
    vz_mps: np.ndarray = None
    geometry: np.ndarray = None
    shape_m: np.ndarray = None
    shape_index: np.ndarray = None
    trim_loads: np.ndarray = None
    trim_rigid: np.ndarray = None
    trim_vz_mps: np.ndarray = None
    trim_geometry: np.ndarray = None
    surface_names: tuple = ()

    @property
    def n_steps(self):
        return self.t_s.shape[0]

    def load(self, name):
        """[N m or N] time history of one load output, e.g. ``"M2@16r"`` (trim + perturbation)."""
        i = self.layout.load_names.index(name)
        q, k = divmod(i, self.layout.n_sides)
        return self.loads[:, q, k]

    def _column(self, name):
        """(history, trim value) of output ``name``."""
        group, i = self.layout.group(name)
        if group == "loads":
            q, k = divmod(i, self.layout.n_sides)
            return self.loads[:, q, k], self.trim_loads[q, k]
        history, trim = {"rigid": (self.rigid, self.trim_rigid), "vz": (self.vz_mps, self.trim_vz_mps),
                         "geometry": (self.geometry, self.trim_geometry)}[group]
        return history[:, i], trim[i]

    def output(self, name):
        """Time history of any output of :attr:`OutputLayout.names` (trim + perturbation)."""
        return self._column(name)[0]

    def perturbation(self, name):
        """Time history of an output minus its trim value."""
        history, trim = self._column(name)
        return history - trim

    def npz_arrays(self):
        """The arrays of :meth:`save_npz` (keys and meaning: :data:`NPZ_KEYS`)."""
        lay = self.layout
        mid = self.settings.get("midspan_node", (lay.n_nodes + 1) // 2)
        arrays = {
            "t_s": self.t_s,
            "gust_mps": self.gust_mps,
            "strip_y_m": self.strip_y_m,
            "midspan_bending_moment_nm": self.load(f"M2@{mid}r"),
            "midspan_shear_n": self.load(f"F3@{mid}r"),
            "tip_vertical_velocity_mps": self.vz_mps[:, -1],
            "loads": self.loads,
            "trim_loads": self.trim_loads,
            "load_names": np.array(lay.load_names),
            "load_quantities": np.array(LOAD_QUANTITIES),
            "load_units": np.array(LOAD_UNITS),
            "load_station_m": lay.load_station_m,
            "vz_mps": self.vz_mps,
            "node_station_m": lay.node_station_m,
            "controls_rad": self.controls_rad,
            "surface_names": np.array(self.surface_names),
            "rigid": self.rigid,
            "rigid_names": np.array(lay.rigid_names),
            "rigid_units": np.array(RIGID_UNITS),
            "attitude_rad": self.attitude_rad,
            "position_m": self.position_m,
            "geometry": self.geometry,
            "geometry_names": np.array(lay.geometry_names),
            "geometry_units": np.array(lay.geometry_units),
            "seed": np.array(int(self.settings.get("seed", -1))),
            "settings_json": np.array(json.dumps(self.settings, sort_keys=True)),
            "description": np.array("\n".join(f"{k}: {v}" for k, v in NPZ_KEYS.items())),
        }
        assert set(arrays) == set(NPZ_KEYS)
        return arrays

    def save_npz(self, path):
        """Write :meth:`npz_arrays` to ``path`` (``.npz``, uncompressed) atomically: into a temporary file
        in the same directory, renamed over ``path`` only when complete, removed on any failure."""
        write_npz_atomic(path, self.npz_arrays())


def umask_mode(mode=0o666):
    """``mode`` less the process umask: what ``open()`` would give a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


def write_npz_atomic(path, arrays):
    """``numpy.savez`` into a temporary file beside ``path``, then ``os.replace``.

    Uncompressed: the histories are float64 noise to zlib (a 1 h record at dt = 0.01 s shrinks
    from 1.3 GB to 614 MB in about 24 s, eight times the simulation), whereas storing them costs about
    what writing the bytes does.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.chmod(tmp, umask_mode())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def record_from_snapshots(sim, snapshots, shape_stride=0):
    """The :class:`SimulationRecord` of consecutive snapshots of ``sim`` (the generic batch of
    :meth:`~.interface.Simulator.run`): every output evaluated, the shape at the steps whose index
    is a multiple of ``shape_stride`` (none if 0)."""
    from .snapshot import Snapshot

    d = sim.description
    snaps = list(snapshots)
    t = np.array([s.t_s for s in snaps])
    shape_rows = None
    if shape_stride:
        k = np.rint(t / d.dt_s).astype(np.int64)
        shape_rows = np.flatnonzero(k % shape_stride == 0)
    ev = Snapshot.evaluate_many(snaps, vz_index=tuple(range(d.n_nodes)), loads=True, geometry=True,
                                shape=shape_rows.tolist() if shape_rows is not None else False)
    tr = d.trim
    return SimulationRecord(
        t_s=t, loads=ev["loads"], rigid=np.array([s.rigid for s in snaps]),
        attitude_rad=np.array([s.attitude_rad for s in snaps]), position_m=np.array([s.position_m for s in snaps]),
        gust_mps=np.array([s.gust_mps for s in snaps]), controls_rad=np.array([s.controls_rad for s in snaps]),
        layout=d.outputs, strip_y_m=d.strip_y_m.copy(), settings=sim.settings(), vz_mps=ev["vz_values"],
        geometry=ev["geometry"], shape_m=ev.get("shape"), shape_index=shape_rows, trim_loads=tr.loads,
        trim_rigid=tr.rigid, trim_vz_mps=tr.vz_mps, trim_geometry=tr.geometry, surface_names=d.surface_names)


def concatenate_records(records):
    """One :class:`SimulationRecord` of consecutive records of one run."""
    records = list(records)
    first = records[0]
    if len(records) == 1:
        return first
    cat = {name: np.concatenate([getattr(r, name) for r in records])
           for name in ("t_s", "loads", "rigid", "attitude_rad", "position_m", "gust_mps", "controls_rad", "vz_mps",
                        "geometry")}
    shapes = [r.shape_m for r in records if r.shape_m is not None]
    shape_m = shape_index = None
    if shapes:
        offsets = np.cumsum([0] + [r.n_steps for r in records[:-1]])
        shape_m = np.concatenate(shapes)
        shape_index = np.concatenate([r.shape_index + o for r, o in zip(records, offsets) if r.shape_m is not None])
    return dataclasses.replace(first, shape_m=shape_m, shape_index=shape_index, **cat)
