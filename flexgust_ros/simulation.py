"""Time-domain gust encounter of the linearized aircraft: the simulator the node and the CLI drive.

Pipeline
--------
1. Trim, linearize and decompose (QZ) the aircraft: eigenvalues lambda_j, right/left eigenvectors
   normalised w_j^H A v_j = 1 (:mod:`flexgust_ros.analysis.modes`).
2. Gust loads in the time domain (paper eq. 38): each strip's lift per unit span is the output of a
   Berci-Righi indicial state-space driven by the gust at the strip's leading edge,

       z_i' = -(b_i U/b) z_i + w_LE,    L_g = 2 pi rho U b sum_i A_i (b_i U/b) z_i,

   whose frequency response is 2 pi rho U b S_0(k) with |S_0| = |S| within 0.5 % for k <= 1.  The
   lift enters the model through its strip-load input only: the gust is not also fed to the inflow
   or the section velocities, so nothing is counted twice.
3. The Sears states drive the aircraft modes, z_a' = Lambda z_a + K z_s + ...; the block-triangular
   system is diagonalised exactly by z_a = zeta + M z_s with M_js = K_js / (p_s - lambda_j)
   (a diagonal Sylvester equation), so the whole encounter is one diagonal modal system.
4. That system is discretised exactly for piecewise-constant inputs (zero-order hold) and stepped
   either per step (:class:`GustSimulation.step`, closed loops) or in batch (:meth:`GustSimulation.run`).

Inputs per step: flap deflections [rad] (after the actuator's position and rate limits), thrust per
motor [N], and the strip gust velocities [m/s] from a turbulence stream.

Outputs
-------
The modal system's output rows are, in this order (:attr:`GustModelSystem.output_slices`):

* ``loads``: M1, M2, M3, F3 at every node side (:attr:`OutputLayout.load_names`, ``"M2@16r"``);
* ``rigid``: u v w [m/s], p q r [rad/s] and the gravity direction g_x g_y g_z at the reference node,
  body FLU (:data:`RIGID_NAMES`);
* ``vz``: inertial vertical velocity (up) of every node, ``"vz@1"`` … ``"vz@31"`` [m/s]
  (:func:`flexgust_ros.analysis.outputs.output_row`);
* ``shape``: the node positions (3 per node) [m], flight frame about the reference node.

Every value reported is trim plus perturbation, except where a name says ``perturbation``.  The
two sides of a node that carries no nodal load have equal internal loads (their output rows agree
to 1.5e-14): such a pair is evaluated once and copied (105 of the 240 load rows of the paper's
aircraft), which takes 37 % off the batch's output product.
Attitude (roll and pitch from the gravity direction, pitch positive nose up), heading and position
are integrated from the rigid-body rows (forward Euler, exact for the trim).

Per step, :meth:`GustSimulation.step` propagates the state and evaluates only the nine rigid-body
rows (a closed loop needs them every step); the loads, the vertical velocities and the shape of a
:class:`Snapshot` are evaluated from its stored state the first time they are read, so a caller
that reads them every step pays for them and one that does not, does not.  The batch
(:meth:`GustSimulation.run`) evaluates loads, rigid-body rows and vertical velocities at every step,
and the shape at every ``shape_stride``-th step.

Threads: the batch pipelines two threads (the output products and their post-processing of one
chunk on a worker while the next chunk's gust is made and scanned); OpenBLAS's own threads then
only compete with it, so :class:`blas_threads` (1) around a run is what ``flexgust simulate`` and
the benchmarks use (bench/bench_simulation.py).

Statistics
----------
:func:`frequency_domain_statistics` is the frequency-domain prediction of the paper (eqs. 45-49,
exact Sears function) for the simulation's gust settings and modal cutoff;
:func:`sampled_output_statistics` is the exact variance of the *sampled* outputs of the simulated
discrete system itself (Berci-Righi filters, zero-order hold of the gust at ``dt``);
:func:`rms_relative_standard_error` is the sampling error of a time-domain RMS of a record of
length T; :func:`rms_comparison` puts them side by side (``flexgust simulate --json``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from .analysis import integrate
from .analysis.frequency import GustProjection, strip_geometry
from .analysis.linearize import LinearModel, linearize
from .analysis.modes import ModalAnalysis, modal_analysis
from .analysis.outputs import outputs, resolve, spanwise_names
from .analysis.sears import sears_state_space
from .analysis.trim import TrimResult, solve_trim
from .analysis.turbulence import TurbulenceModel, make_turbulence
from .config import FT_M, LBF_N, Aircraft
from .errors import InputError
from .model.shape import deformed_shape

LOAD_QUANTITIES = ("M1", "M2", "M3", "F3")
#: [rad/s] aircraft and Sears modes faster than this are residualised statically: a 0.01 s step
#: resolves up to ~300 rad/s, and the response energy lies below 20 rad/s
DEFAULT_CUTOFF_RADPS = 100.0
MAX_STEP_S = 0.1
#: steps of gust drawn from the turbulence stream at a time by the per-step interface
GUST_BLOCK_STEPS = 4096
#: steps per batch chunk of :meth:`GustSimulation.run` (memory per chunk ~ 8192 x 400 x 8 B = 26 MB)
BATCH_CHUNK_STEPS = 8192
#: the stochastic turbulence models (the others are deterministic)
STOCHASTIC_MODELS = (TurbulenceModel.NON_UNIFORM, TurbulenceModel.UNIFORM, TurbulenceModel.DISCRETE)


@dataclass(frozen=True)
class OutputLayout:
    """Names of the simulation outputs, grouped.

    Attributes
    ----------
    load_names : tuple of str
        ``"M2@16r"`` etc.: quantity x node side, quantities in :data:`LOAD_QUANTITIES` order, each
        over the node sides from the left tip.
    load_station_m : ndarray
        [m] beam station (from the left tip) of each node side, shape (n_sides,).
    rigid_names : tuple of str
        Velocities and rates at the reference node in body FLU, then the gravity vector (FLU).
    n_sides : int
    vz_names : tuple of str
        ``"vz@1"`` … ``"vz@31"``: inertial vertical velocity (up) of every node, from the left tip.
    node_station_m : ndarray
        [m] beam station (from the left tip) of each node, shape (n_nodes,).
    """

    load_names: tuple
    load_station_m: np.ndarray
    rigid_names: tuple
    n_sides: int
    vz_names: tuple = ()
    node_station_m: np.ndarray = None

    @property
    def n_loads(self):
        return len(self.load_names)

    @property
    def n_nodes(self):
        return len(self.vz_names)

    @property
    def names(self):
        """Every scalar output, in the order of the modal system's rows (shape rows excluded)."""
        return self.load_names + self.rigid_names + self.vz_names

    def index(self, name):
        """Row of output ``name`` (``"M2@16r"``, ``"u"``, ``"vz@31"``) in :attr:`names`."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"unknown simulation output {name!r}: expected a load such as 'M2@16r' "
                             f"({', '.join(LOAD_QUANTITIES)} at node sides), a rigid-body value "
                             f"({', '.join(self.rigid_names)}) or 'vz@N' (N = 1..{self.n_nodes})") from None

    def load_slice(self, quantity):
        i = LOAD_QUANTITIES.index(quantity)
        return slice(i * self.n_sides, (i + 1) * self.n_sides)


RIGID_NAMES = ("u", "v", "w", "p", "q", "r", "g_x", "g_y", "g_z")
RIGID_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "-", "-", "-")


def _flu_rows(lin: LinearModel):
    """Rows mapping the reference node's V, Omega, g (beam frame b1 right, b2 fwd, b3 up) to FLU."""
    st = lin.model.states
    ref = lin.model.geometry.reference_node
    to_flu = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # FLU = P b
    rows = []
    for field_name in ("V", "Omega", "g"):
        idx = st.indices(field_name)[ref]
        block = np.zeros((3, st.size))
        block[:, idx] = to_flu
        rows.append(block)
    return np.vstack(rows), to_flu


def _shape_matrix(lin: LinearModel, eps=1e-6):
    """d(node positions)/dx at trim, positions in the trim flight frame relative to the reference
    node with the reference attitude held (rigid motion is added separately).

    The shape depends on the state only through each element's average force and moment (its strain
    and curvature), so central differences in those 6 values per element suffice; the two nodal
    values that make up an average each carry half of its derivative.
    """
    m = lin.model
    st = m.states
    trim = lin.trim
    frame = trim.shape.reference_frame
    ne, nn = m.geometry.n_elements, m.geometry.n_nodes
    S = np.zeros((3 * nn, st.size))
    for field_r, field_l in (("F_r", "F_l"), ("M_r", "M_l")):
        scale = np.abs(st.view(trim.x, field_r)).max() + 1.0
        h = eps * scale
        for e in range(ne):
            for c in range(3):
                xp, xm = trim.x.copy(), trim.x.copy()
                for f, node in ((field_r, e), (field_l, e + 1)):
                    i = st.index(f, node, c)
                    xp[i] += h
                    xm[i] -= h
                rp = deformed_shape(m, xp, start_node=m.geometry.reference_node, start_frame=frame).node_position_m
                rm = deformed_shape(m, xm, start_node=m.geometry.reference_node, start_frame=frame).node_position_m
                d = (rp - rm).ravel() / (2 * h)  # derivative per unit change of both ends = of the average
                S[:, st.index(field_r, e, c)] = 0.5 * d
                S[:, st.index(field_l, e + 1, c)] = 0.5 * d
    return S


def _trim_vertical_velocity(lin: LinearModel):
    """[m/s] inertial vertical velocity (up) of every node at trim, -(g . V)/|g| (zero in level flight)."""
    st = lin.model.states
    V = st.view(lin.trim.x, "V")
    g = st.view(lin.trim.x, "g")
    return -np.einsum("ni,ni->n", g, V) / np.linalg.norm(g, axis=1)


@dataclass(frozen=True)
class GustModelSystem:
    """The diagonal modal system of aircraft + Sears gust filters, and what its rows and columns mean.

    Attributes
    ----------
    system : integrate.ModalSystem
        Inputs: flap (n_surfaces) [rad], thrust (n_motors) [N], strip gust (n_strips) [m/s];
        outputs: loads, rigid-body rows, vertical velocities, shape rows (:attr:`output_slices`).
    layout : OutputLayout
    n_surfaces, n_motors, n_strips, n_shape : int
    """

    system: integrate.ModalSystem
    layout: OutputLayout
    n_surfaces: int
    n_motors: int
    n_strips: int
    n_shape: int

    @property
    def input_slices(self):
        a, b = self.n_surfaces, self.n_surfaces + self.n_motors
        return {"flap": slice(0, a), "thrust": slice(a, b), "gust": slice(b, b + self.n_strips)}

    @property
    def output_slices(self):
        """Row ranges of the output groups ``loads``, ``rigid``, ``vz`` and ``shape``."""
        lay = self.layout
        a = lay.n_loads
        b = a + len(lay.rigid_names)
        c = b + lay.n_nodes
        return {"loads": slice(0, a), "rigid": slice(a, b), "vz": slice(b, c), "shape": slice(c, c + self.n_shape)}


def build_gust_system(lin: LinearModel, modes: ModalAnalysis, *, cutoff_radps=DEFAULT_CUTOFF_RADPS,
                      projection=GustProjection.NORMAL) -> GustModelSystem:
    """Assemble the diagonal modal system of the gust encounter (module docstring, steps 2-3)."""
    m = lin.model
    a = m.aircraft
    n_s, n_m = len(m.surface_names), len(m.motor_names)
    n_strips = m.geometry.n_elements
    # ---- outputs
    load_names, stations = [], None
    for q in LOAD_QUANTITIES:
        names, stations = spanwise_names(q, lin)
        load_names += names
    n_sides = len(stations)
    vz_names, node_stations = spanwise_names("vz", lin)
    C_rigid, _ = _flu_rows(lin)
    C_loads = outputs(load_names, lin).C
    C_vz = outputs(vz_names, lin).C
    S = _shape_matrix(lin)
    C = np.vstack([C_loads, C_rigid, C_vz, S])
    layout = OutputLayout(load_names=tuple(load_names), load_station_m=np.asarray(stations),
                          rigid_names=RIGID_NAMES, n_sides=n_sides, vz_names=tuple(vz_names),
                          node_station_m=np.asarray(node_stations))
    # ---- aircraft modes (kept) and the static residual of the rest
    lam = modes.eigenvalues
    keep = np.abs(lam) < cutoff_radps
    lam_k = lam[keep]
    V, W = modes.right[:, keep], modes.left[:, keep]
    proj = strip_geometry(lin).projection(projection)
    G_c = np.hstack([lin.input_matrix("flap"), lin.input_matrix("thrust")])  # (n, n_s + n_m)
    G_s = lin.input_matrix("strip_load") * proj[None, :]  # a unit strip-lift per unit normal wash
    CV = C @ V
    import scipy.linalg

    def static(G):  # C x_static of the residualised + algebraic directions: C B^-1 G + sum C v w^H G / lambda
        return C @ scipy.linalg.solve(lin.B, G) + ((CV / lam_k[None, :]) @ (W.conj().T @ G))

    D0_c = static(G_c).real
    D0_s = static(G_s).real
    # ---- Sears filters, one per strip, all with the same poles
    sss = sears_state_space(a.aero.semichord_m, a.flight.airspeed_m_per_s)
    rho, U, b = a.flight.air_density_kg_per_m3, a.flight.airspeed_m_per_s, a.aero.semichord_m
    gain = 2 * math.pi * rho * U * b
    poles = -sss.a_radps  # (n_g,)
    c_g = gain * sss.c_vector()  # L_g = sum c_g z
    fast = np.abs(poles) >= cutoff_radps
    d_g = float((c_g[fast] / -poles[fast]).sum())  # static share of the residualised Sears terms: c/(−p)
    p_kept, c_kept = poles[~fast], c_g[~fast]
    n_g = p_kept.size
    # Sears states z_s ordered strip-major: (strip, term); the load of strip n is sum_i c_i z_{n,i}
    p_s = np.tile(p_kept, n_strips)
    Cs = np.zeros((n_strips, n_strips * n_g))
    for n in range(n_strips):
        Cs[n, n * n_g:(n + 1) * n_g] = c_kept
    Bs = np.zeros((n_strips * n_g, n_strips))
    for n in range(n_strips):
        Bs[n * n_g:(n + 1) * n_g, n] = 1.0
    WGs = W.conj().T @ G_s  # (n_a, n_strips)
    K = WGs @ Cs  # (n_a, n_strips * n_g)
    Mxy = K / (p_s[None, :] - lam_k[:, None])
    # modal inputs: zeta' = Lambda zeta + W^H G_c u_c + (W^H G_s d_g - M Bs) w ; z_s' = P z_s + Bs w
    B_zeta = np.hstack([W.conj().T @ G_c, WGs * d_g - Mxy @ Bs])
    C_zs = (CV @ Mxy).real + D0_s @ Cs
    D = np.hstack([D0_c, D0_s * d_g])
    # ---- real layout: pairs (Im > 0) first as (Re, Im), then real modes incl. the Sears states
    upper = np.flatnonzero(lam_k.imag > 0)
    real = np.flatnonzero(lam_k.imag == 0)
    eig = []
    Bm_rows, Cm_cols = [], []
    for j in upper:
        eig += [lam_k[j], np.conj(lam_k[j])]
        Bm_rows += [B_zeta[j].real, B_zeta[j].imag]
        Cm_cols += [2 * CV[:, j].real, -2 * CV[:, j].imag]
    for j in real:
        eig.append(lam_k[j].real)
        Bm_rows.append(B_zeta[j].real)
        Cm_cols.append(CV[:, j].real)
    n_in = n_s + n_m + n_strips
    for k in range(p_s.size):
        eig.append(p_s[k])
        row = np.zeros(n_in)
        row[n_s + n_m:] = Bs[k]
        Bm_rows.append(row)
        Cm_cols.append(C_zs[:, k])
    system = integrate.ModalSystem(
        eigenvalues_radps=np.array(eig, dtype=complex), Bm=np.array(Bm_rows), Cm=np.array(Cm_cols).T, Dm=D,
        residualised_eigenvalues_radps=lam[~keep], cutoff_radps=cutoff_radps)
    return GustModelSystem(system=system, layout=layout, n_surfaces=n_s, n_motors=n_m, n_strips=n_strips,
                           n_shape=S.shape[0])


# ---------------------------------------------------------------------------------------------
# The simulator
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TurbulenceSettings:
    """Gust settings of a run (SI)."""

    model: TurbulenceModel = TurbulenceModel.NON_UNIFORM
    sigma_mps: float = 0.3048
    length_scale_m: float = 2500 * 0.3048
    seed: int = 1
    amplitude_mps: float = 0.3048  # 1-cos only
    gradient_m: float = 30.0  # 1-cos only
    start_s: float = 1.0  # 1-cos only

    def __post_init__(self):
        if not isinstance(self.model, TurbulenceModel):
            raise InputError(f"turbulence model {self.model!r}: expected one of "
                             f"{', '.join(m.value for m in TurbulenceModel)}")
        for name in ("sigma_mps", "length_scale_m", "gradient_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r}: expected a finite value > 0")
        for name in ("amplitude_mps", "start_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise InputError(f"{name} = {v!r}: expected a finite value")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError(f"seed = {self.seed!r}: expected an integer >= 0")


class _OutputMaps:
    """Rows [C, D] and trim values of the outputs a :class:`Snapshot` evaluates on demand."""

    __slots__ = ("loads", "loads_expand", "loads_trim", "vz", "vz_trim", "shape", "shape_trim", "_cache")

    def __init__(self, loads, loads_expand, loads_trim, vz, vz_trim, shape, shape_trim):
        self.loads, self.loads_expand, self.loads_trim = loads, loads_expand, loads_trim
        self.vz, self.vz_trim = vz, vz_trim
        self.shape, self.shape_trim = shape, shape_trim
        self._cache = {}

    def all_loads(self, zu):
        """(..., n_loads) load perturbations from states (..., n_z + n_u)."""
        return (zu @ self.loads.T)[..., self.loads_expand]

    def rows(self, kind, index):
        """(rows of [C, D], trim values) of a few outputs of ``kind`` ('loads' or 'vz'), cached by index."""
        key = (kind, index)
        hit = self._cache.get(key)
        if hit is None:
            idx = np.asarray(index, dtype=int)
            if kind == "loads":
                matrix, trim = self.loads[self.loads_expand[idx]], self.loads_trim
            else:
                matrix, trim = self.vz[idx], self.vz_trim
            hit = (np.ascontiguousarray(matrix), np.ravel(trim)[idx].copy())
            self._cache[key] = hit
        return hit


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
    controls_rad : ndarray, shape (n_surfaces,)
        Applied deflections (after the actuator limits).
    thrust_n : ndarray, shape (n_motors,)
    loads : ndarray, shape (4, n_sides)
        M1 M2 M3 [N m], F3 [N] at every node side, trim + perturbation; evaluated when first read.
    vz_mps : ndarray, shape (n_nodes,)
        Inertial vertical velocity (up) of every node; evaluated when first read.
    shape_m : ndarray, shape (n_nodes, 3)
        Deformed node positions (flight frame about the reference node); evaluated when first read.

    Arrays are shared with the simulator where they do not change; treat them as read-only.
    """

    __slots__ = ("t_s", "rigid", "attitude_rad", "position_m", "gust_mps", "controls_rad", "thrust_n",
                 "_zu", "_maps", "_loads", "_vz", "_shape")

    def __init__(self, t_s, loads=None, rigid=None, attitude_rad=None, position_m=None, gust_mps=None,
                 controls_rad=None, thrust_n=None, vz_mps=None, shape_m=None, *, state=None, maps=None):
        self.t_s = t_s
        self.rigid = rigid
        self.attitude_rad = attitude_rad
        self.position_m = position_m
        self.gust_mps = gust_mps
        self.controls_rad = controls_rad
        self.thrust_n = thrust_n
        self._loads = loads
        self._vz = vz_mps
        self._shape = shape_m
        self._zu = state
        self._maps = maps

    def _need(self, what):
        if self._zu is None:
            raise InputError(f"this Snapshot carries no state to evaluate {what} from")

    @property
    def loads(self):
        if self._loads is None:
            self._need("loads")
            m = self._maps
            self._loads = m.loads_trim + m.all_loads(self._zu).reshape(m.loads_trim.shape)
        return self._loads

    @property
    def vz_mps(self):
        if self._vz is None:
            self._need("vertical velocities")
            m = self._maps
            self._vz = m.vz_trim + m.vz @ self._zu
        return self._vz

    def load_values(self, index):
        """A few loads, by flat index into ``loads.ravel()`` (a tuple of int), without evaluating all."""
        if self._loads is not None:
            return self._loads.ravel()[list(index)]
        self._need("loads")
        rows, trim = self._maps.rows("loads", tuple(index))
        return trim + rows @ self._zu

    def vz_values(self, index):
        """A few vertical velocities, by node index (0-based tuple), without evaluating all."""
        if self._vz is not None:
            return self._vz[list(index)]
        self._need("vertical velocities")
        rows, trim = self._maps.rows("vz", tuple(index))
        return trim + rows @ self._zu

    @property
    def shape_m(self):
        if self._shape is None:
            self._need("the shape")
            m = self._maps
            self._shape = m.shape_trim + (m.shape @ self._zu).reshape(-1, 3)
        return self._shape

    @staticmethod
    def evaluate_many(snapshots, *, load_index=(), vz_index=(), loads=False, shape=False):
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

        Returns
        -------
        dict
            ``load_values`` (n, len(load_index)), ``vz_values`` (n, len(vz_index)) and, if asked,
            ``loads`` and ``shape``; equal to the per-snapshot properties up to rounding.
        """
        snaps = list(snapshots)
        out = {}
        pick = {}
        for key, want in (("loads", loads), ("shape", shape)):
            if want is True:
                pick[key] = list(range(len(snaps)))
            elif want is not False and want is not None:
                pick[key] = [int(i) for i in want]
        maps = snaps[0]._maps if snaps else None
        states = [s._zu for s in snaps]
        if not snaps or any(z is None for z in states) or any(s._maps is not maps for s in snaps):
            out["load_values"] = np.array([s.load_values(load_index) for s in snaps]).reshape(len(snaps), -1)
            out["vz_values"] = np.array([s.vz_values(vz_index) for s in snaps]).reshape(len(snaps), -1)
            if "loads" in pick:
                out["loads"] = np.array([snaps[i].loads for i in pick["loads"]])
            if "shape" in pick:
                out["shape"] = np.array([snaps[i].shape_m for i in pick["shape"]])
            return out
        Z = np.array(states)
        rows, trim = maps.rows("loads", tuple(load_index))
        out["load_values"] = trim + Z @ rows.T
        rows, trim = maps.rows("vz", tuple(vz_index))
        out["vz_values"] = trim + Z @ rows.T
        if "loads" in pick:
            Zl = Z[pick["loads"]]
            out["loads"] = maps.loads_trim + maps.all_loads(Zl).reshape((Zl.shape[0],) + maps.loads_trim.shape)
        if "shape" in pick:
            Zs = Z[pick["shape"]]
            out["shape"] = maps.shape_trim + (Zs @ maps.shape.T).reshape(Zs.shape[0], maps.shape_trim.shape[0], 3)
        return out

    def __repr__(self):
        return (f"Snapshot(t_s={self.t_s!r}, rigid={self.rigid!r}, attitude_rad={self.attitude_rad!r}, "
                f"position_m={self.position_m!r})")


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
    shape_m : ndarray, shape (n_frames, n_nodes, 3) or None
        Deformed node positions at the rows ``shape_index`` (``run(..., shape_stride=k)``).
    shape_index : ndarray of int, shape (n_frames,) or None
        Rows of the record (indices into ``t_s``) at which ``shape_m`` was evaluated.
    trim_loads : ndarray, shape (4, n_sides)
    trim_rigid : ndarray, shape (9,)
    trim_vz_mps : ndarray, shape (n_nodes,)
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
    shape_m: np.ndarray = None
    shape_index: np.ndarray = None
    trim_loads: np.ndarray = None
    trim_rigid: np.ndarray = None
    trim_vz_mps: np.ndarray = None
    surface_names: tuple = ()

    @property
    def n_steps(self):
        return self.t_s.shape[0]

    def load(self, name):
        """[N m or N] time history of one load output, e.g. ``"M2@16r"`` (trim + perturbation)."""
        i = self.layout.load_names.index(name)
        q, k = divmod(i, self.layout.n_sides)
        return self.loads[:, q, k]

    def output(self, name):
        """Time history of any output of :attr:`OutputLayout.names` (trim + perturbation)."""
        lay = self.layout
        i = lay.index(name)
        if i < lay.n_loads:
            q, k = divmod(i, lay.n_sides)
            return self.loads[:, q, k]
        i -= lay.n_loads
        if i < len(lay.rigid_names):
            return self.rigid[:, i]
        return self.vz_mps[:, i - len(lay.rigid_names)]

    def perturbation(self, name):
        """Time history of an output minus its trim value."""
        lay = self.layout
        i = lay.index(name)
        if i < lay.n_loads:
            q, k = divmod(i, lay.n_sides)
            trim = self.trim_loads[q, k]
        elif i < lay.n_loads + len(lay.rigid_names):
            trim = self.trim_rigid[i - lay.n_loads]
        else:
            trim = self.trim_vz_mps[i - lay.n_loads - len(lay.rigid_names)]
        return self.output(name) - trim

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
            "load_units": np.array(["N m", "N m", "N m", "N"]),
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
            "seed": np.array(int(self.settings.get("seed", -1))),
            "settings_json": np.array(json.dumps(self.settings, sort_keys=True)),
            "description": np.array("\n".join(f"{k}: {v}" for k, v in NPZ_KEYS.items())),
        }
        assert set(arrays) == set(NPZ_KEYS)
        return arrays

    def save_npz(self, path):
        """Write :meth:`npz_arrays` to ``path`` (``.npz``, compressed) atomically: into a temporary file
        in the same directory, renamed over ``path`` only when complete, removed on any failure."""
        write_npz_atomic(path, self.npz_arrays())


def _umask_mode(mode=0o666):
    """``mode`` less the process umask: what ``open()`` would give a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


def write_npz_atomic(path, arrays):
    """``numpy.savez_compressed`` into a temporary file beside ``path``, then ``os.replace``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


#: [-] two load output rows whose [C, D] rows differ by less than this (relative) are evaluated once
LOAD_ROW_RTOL = 1e-12


def _distinct_load_rows(load_names, rows):
    """(indices of the distinct rows, index of each row among them): the left side of a node whose row
    equals its right side's to LOAD_ROW_RTOL is represented by the right side."""
    position = {name: i for i, name in enumerate(load_names)}
    rep = np.arange(len(load_names))
    for i, name in enumerate(load_names):
        j = position.get(name[:-1] + "r") if name.endswith("l") else None
        if j is not None and np.abs(rows[i] - rows[j]).max() <= LOAD_ROW_RTOL * np.abs(rows[j]).max():
            rep[i] = j
    unique = np.unique(rep)
    return unique, np.searchsorted(unique, rep)


# ---------------------------------------------------------------------------------------------
# BLAS threads
# ---------------------------------------------------------------------------------------------

_BLAS_SET = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
             "openblas_set_num_threads")
_BLAS_GET = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads64_",
             "openblas_get_num_threads")


def _openblas_handles():
    """(get, set) ctypes functions of every OpenBLAS shipped in the numpy and scipy wheels (cached)."""
    global _OPENBLAS
    try:
        return _OPENBLAS
    except NameError:
        pass
    import ctypes
    import glob

    import scipy

    handles = []
    for pkg in (np, scipy):
        libs = os.path.join(os.path.dirname(os.path.dirname(pkg.__file__)), f"{pkg.__name__}.libs")
        for path in sorted(glob.glob(os.path.join(libs, "*openblas*.so*"))):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            get = next((getattr(lib, n) for n in _BLAS_GET if hasattr(lib, n)), None)
            put = next((getattr(lib, n) for n in _BLAS_SET if hasattr(lib, n)), None)
            if get is not None and put is not None:
                get.restype = ctypes.c_int
                put.argtypes = [ctypes.c_int]
                handles.append((get, put))
    _OPENBLAS = handles
    return handles


class blas_threads:
    """Context manager: run the enclosed code with ``n`` OpenBLAS threads (numpy's and scipy's).

    On a machine whose cores are shared with other processes, OpenBLAS's threads wait for each
    other: measured here (2 cores, load 4-6), a (100 x 415)(415 x 240) product took 48 ms with 2
    threads and 0.4 ms with 1, and a batch hour of simulation 2-3x longer.  The batch uses the
    second core itself: its output products and post-processing run on a worker thread while the
    next chunk is scanned (:class:`flexgust_ros.analysis.integrate.ChunkPropagator`).  Does
    nothing if no OpenBLAS is found; restores the previous counts on exit.
    """

    def __init__(self, n=1):
        self.n = int(n)
        self._saved = []

    def __enter__(self):
        self._saved = []
        for get, put in _openblas_handles():
            self._saved.append((put, int(get())))
            put(self.n)
        return self

    def __exit__(self, *exc):
        for put, n in self._saved:
            put(n)
        self._saved = []
        return False


class GustSimulation:
    """The flying wing in a gust encounter: trim, linear model, turbulence, actuators, integrator.

    Parameters
    ----------
    aircraft : Aircraft
    dt_s : float
        [s] constant step, 0 < dt <= 0.1.
    turbulence : TurbulenceSettings
    cutoff_radps : float
    projection : GustProjection
    trim, lin, modes : optional precomputed pieces (their aircraft must be ``aircraft``)

    Notes
    -----
    Setting up takes seconds (trim, QZ, shape map, the turbulence kernel design); :meth:`reset`
    (optionally with a new seed) reuses the turbulence kernels (a new noise stream only), so it
    costs milliseconds; :meth:`set_turbulence` redesigns them only when the model, sigma or L
    change.  Closed loops call :meth:`command` (flaps, rate then position limited) and may set
    :attr:`thrust_n`, then :meth:`step`; :meth:`run` and :meth:`run_outputs` are the batch.
    """

    def __init__(self, aircraft: Aircraft, *, dt_s=0.01, turbulence=TurbulenceSettings(),
                 cutoff_radps=DEFAULT_CUTOFF_RADPS, projection=GustProjection.NORMAL,
                 trim: TrimResult | None = None, lin: LinearModel | None = None, modes: ModalAnalysis | None = None):
        if isinstance(dt_s, bool) or not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s)
                                           and 0 < dt_s <= MAX_STEP_S):
            raise InputError(f"time step {dt_s!r} s: expected 0 < dt <= {MAX_STEP_S} s")
        if not isinstance(turbulence, TurbulenceSettings):
            raise InputError(f"turbulence must be a TurbulenceSettings, got {type(turbulence).__name__}")
        self.aircraft = aircraft
        self.dt_s = float(dt_s)
        self.turbulence_settings = turbulence
        self.cutoff_radps = float(cutoff_radps)
        self.projection = projection
        self.trim = trim if trim is not None else solve_trim(aircraft)
        self.lin = lin if lin is not None else linearize(self.trim)
        self.modes = modes if modes is not None else modal_analysis(self.lin)
        from .analysis.frequency import require_stable

        require_stable(self.modes)
        self.gust_system = build_gust_system(self.lin, self.modes, cutoff_radps=cutoff_radps, projection=projection)
        self.discrete = integrate.discretize(self.gust_system.system, self.dt_s)
        m = self.trim.model
        self.surface_names = m.surface_names
        self.motor_names = m.motor_names
        self.strip_y_m = strip_geometry(self.lin).y_m
        self.pod_nodes = tuple(int(n) for n in m.pod_nodes)
        self.pod_hang_m = tuple(float(p.hang_below_m) for p in aircraft.pods)
        self.midspan_node = m.geometry.reference_node + 1  # 1-based, as in the output names
        lay = self.gust_system.layout
        C_trim = outputs(list(lay.load_names), self.lin).C
        self.trim_loads = (C_trim @ self.trim.x).reshape(len(LOAD_QUANTITIES), lay.n_sides)
        C_rigid, _ = _flu_rows(self.lin)
        self.trim_rigid = C_rigid @ self.trim.x
        self.trim_vz_mps = _trim_vertical_velocity(self.lin)
        self.trim_controls_rad = self.trim.u[m.inputs.slices["flap"]].copy()
        self.trim_thrust_n = self.trim.u[m.inputs.slices["thrust"]].copy()
        self.trim_shape_m = (self.trim.shape.node_position_m).copy()
        self.trim_attitude_rad = np.array(_roll_pitch(*self.trim_rigid[6:9]) + (0.0,))
        lim = self.aircraft.control_limits
        self.deflection_limit_rad = lim.deflection_limit_rad
        self.rate_limit_rad_per_s = lim.rate_limit_rad_per_s
        osl = self.gust_system.output_slices
        self._osl = osl
        self._n_loads = lay.n_loads
        self._n_batch = osl["vz"].stop  # loads, rigid, vz
        self._rigid_rows = np.arange(osl["rigid"].start, osl["rigid"].stop)
        d = self.discrete
        CD = np.hstack([d.C, d.D])
        # The two sides of a node without a nodal load carry the same internal load: their output rows
        # are equal to rounding (1.5e-14 measured; the other pairs differ by >= 4 %).  Each such pair
        # is evaluated once (105 of the 240 load rows here), which cuts the batch output product by 37 %.
        unique, expand = _distinct_load_rows(lay.load_names, CD[osl["loads"]])
        self._load_rows = osl["loads"].start + unique
        self._load_expand = expand
        self._trim_loads_flat = self.trim_loads.ravel().copy()
        self._maps = _OutputMaps(np.ascontiguousarray(CD[self._load_rows]), expand, self.trim_loads,
                                 np.ascontiguousarray(CD[osl["vz"]]), self.trim_vz_mps,
                                 np.ascontiguousarray(CD[osl["shape"]]), self.trim_shape_m)
        self._slices = self.gust_system.input_slices
        self._rate_step = self.rate_limit_rad_per_s * self.dt_s
        self._delta = np.zeros(len(self.surface_names))
        self._stream_template = None
        self.reset()

    # ------------------------------------------------------------------ state
    def _make_stream(self):
        s = self.turbulence_settings
        U = self.aircraft.flight.airspeed_m_per_s
        if s.model in STOCHASTIC_MODELS:
            rng = np.random.default_rng(s.seed)
            if self._stream_template is None:  # designing the kernels takes seconds: once per simulation
                self._stream_template = make_turbulence(s.model, self.strip_y_m, self.dt_s, U,
                                                        sigma_mps=s.sigma_mps, length_scale_m=s.length_scale_m,
                                                        rng=rng)
                return self._stream_template
            return self._stream_template.with_generator(rng)
        if s.model is TurbulenceModel.ONE_MINUS_COSINE:
            return make_turbulence(s.model, self.strip_y_m, self.dt_s, U, amplitude_mps=s.amplitude_mps,
                                   gradient_m=s.gradient_m, start_s=s.start_s)
        return make_turbulence(s.model, self.strip_y_m, self.dt_s, U)

    def reset(self, seed=None):
        """Back to trim at t = 0 with a fresh turbulence stream (same seed: same encounter).

        ``seed`` (optional) replaces the turbulence seed; the kernels are reused either way.
        """
        if seed is not None:
            self.turbulence_settings = dataclasses.replace(self.turbulence_settings, seed=seed)
        self.stream = self._make_stream()
        self.stepper = integrate.Stepper(self.discrete, outputs=self._rigid_rows)
        self.k = 0
        self.controls_rad = self.trim_controls_rad.copy()
        self.command_rad = self.trim_controls_rad.copy()
        self.heading_rad = 0.0
        self.position_m = np.zeros(3)
        self._gust_buffer = np.zeros((0, self.gust_system.n_strips))
        self._gust_pos = 0
        self._u = np.zeros(self.discrete.n_inputs)
        self._y_rigid = np.empty(self._rigid_rows.size)
        self._settled = True  # controls == command: the actuator step is a no-op
        self._controls_view = self._frozen(self.controls_rad)
        self.thrust_n = self.trim_thrust_n

    @property
    def thrust_n(self):
        """[N] thrust of every motor (settable; no actuator dynamics), a read-only array."""
        return self._thrust_view

    @thrust_n.setter
    def thrust_n(self, value):
        t = np.array(value, dtype=float)
        if t.shape != (len(self.motor_names),) or not np.all(np.isfinite(t)):
            raise InputError(f"thrust {t.tolist()} N: expected {len(self.motor_names)} finite values, one per motor "
                             f"{', '.join(self.motor_names)}")
        self._thrust_view = self._frozen(t)
        self._u[self._slices["thrust"]] = t - self.trim_thrust_n

    def set_turbulence(self, turbulence: TurbulenceSettings):
        """Replace the gust settings and :meth:`reset`; the turbulence kernels are redesigned only if
        the model, sigma or the length scale changed (a new seed reuses them)."""
        if not isinstance(turbulence, TurbulenceSettings):
            raise InputError(f"turbulence must be a TurbulenceSettings, got {type(turbulence).__name__}")
        old = self.turbulence_settings
        if (turbulence.model, turbulence.sigma_mps, turbulence.length_scale_m) != \
                (old.model, old.sigma_mps, old.length_scale_m):
            self._stream_template = None
        self.turbulence_settings = turbulence
        self.reset()

    @staticmethod
    def _frozen(a):
        c = a.copy()
        c.flags.writeable = False
        return c

    @property
    def t_s(self):
        return self.k * self.dt_s

    @property
    def layout(self) -> OutputLayout:
        return self.gust_system.layout

    def command(self, deflection_rad):
        """Set the commanded deflection of every surface [rad]; NaN or infinite commands are refused
        (the last valid command is kept)."""
        d = np.asarray(deflection_rad, dtype=float)
        if d.shape != (len(self.surface_names),):
            raise InputError(f"command has shape {d.shape}: expected ({len(self.surface_names)},) deflections, "
                             f"one per surface {', '.join(self.surface_names)}")
        if not np.all(np.isfinite(d)):
            raise InputError(f"command {d.tolist()} rad is not finite: refused, last valid command kept")
        self.command_rad = d.copy()
        self._settled = False

    def _actuate(self):
        """One step of the actuators: rate limit, then position limit."""
        # np.minimum/np.maximum with out= cost a fraction of np.clip on six values
        step = self._rate_step
        c, d = self.controls_rad, self._delta
        np.subtract(self.command_rad, c, out=d)
        np.minimum(d, step, out=d)
        np.maximum(d, -step, out=d)
        c += d
        np.minimum(c, self.deflection_limit_rad, out=c)
        np.maximum(c, -self.deflection_limit_rad, out=c)
        if np.array_equal(c, self._controls_view):
            # settled: the command is reached, or the position limit holds the surface short of it
            self._settled = True
            return
        np.subtract(c, self.trim_controls_rad, out=self._u[self._slices["flap"]])
        self._controls_view = self._frozen(c)

    def _next_gust(self):
        """The gust of the next step, drawn from the stream in blocks (generated ahead of time)."""
        if self._gust_pos >= self._gust_buffer.shape[0]:
            self._gust_buffer = self.stream.next(GUST_BLOCK_STEPS)
            self._gust_pos = 0
        g = self._gust_buffer[self._gust_pos]
        self._gust_pos += 1
        return g

    def step(self):
        """Advance one step with the current command; returns the snapshot at the start of the step.

        Cost: the state update plus the nine rigid-body rows; the snapshot's loads, vertical
        velocities and shape are evaluated (from its stored state) only if read.
        """
        if not self._settled:
            self._actuate()
        gust = self._next_gust()
        u = self._u
        u[self._slices["gust"]] = gust
        zu = np.concatenate((self.stepper.state, u))
        y = self.stepper.step(u, out=self._y_rigid)
        rigid = self.trim_rigid + y
        uu, vv, ww, _, q, r, gx, gy, gz = rigid.tolist()
        roll = math.atan2(-gy, -gz)
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        pitch = math.asin(min(1.0, max(-1.0, -gx / norm)))
        heading = self.heading_rad
        pos = self.position_m
        snap = Snapshot(self.k * self.dt_s, rigid=rigid, attitude_rad=np.array((roll, pitch, heading)),
                        position_m=pos.copy(), gust_mps=gust, controls_rad=self._controls_view,
                        thrust_n=self._thrust_view, state=zu, maps=self._maps)
        # heading and position: forward Euler with the rates at the start of the step (_rigid_rates)
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        y1 = cr * vv - sr * ww
        z1 = sr * vv + cr * ww
        xl = cp * uu - sp * z1
        zl = sp * uu + cp * z1
        ch, sh = math.cos(heading), math.sin(heading)
        dt = self.dt_s
        self.heading_rad = heading + dt * (q * sr + r * cr) / max(cp, 1e-6)
        pos[0] += dt * (ch * xl - sh * y1)
        pos[1] += dt * (sh * xl + ch * y1)
        pos[2] += dt * zl
        self.k += 1
        return snap

    def shape_m(self):
        """[m] deformed node positions (trim + elastic perturbation), flight frame, about the reference node,
        from the current state and the last inputs (a :class:`Snapshot` has its own ``shape_m``)."""
        z = self.stepper.state
        m = self._maps
        return m.shape_trim + (m.shape @ np.concatenate((z, self._u))).reshape(-1, 3)

    def world_points(self, shape_m, attitude_rad, position_m):
        """Node positions in the flight frame including the rigid motion; see :func:`world_points`."""
        return world_points(shape_m, attitude_rad, position_m, self.trim_attitude_rad)

    # ------------------------------------------------------------------ batch
    def _check_steps(self, n_steps):
        if isinstance(n_steps, bool) or not (isinstance(n_steps, (int, np.integer)) and n_steps > 0):
            raise InputError(f"number of steps {n_steps!r}: expected a positive integer")
        return int(n_steps)

    def _chunks(self, n_steps, rows, post, chunk_steps=BATCH_CHUNK_STEPS, progress=None):
        """Advance ``n_steps`` open loop (held command) in chunks; yields ``post(k0, n, controls, gust,
        rigid, y, attitude, position)`` of every chunk, ``y`` the output rows ``rows`` (the rigid rows
        are always evaluated, first, for the attitude and position).

        Pipelined by one chunk: the output product of chunk c and ``post`` run on the propagator's
        worker thread (in chunk order) while this thread makes chunk c + 1's gust and scans it
        (:class:`integrate.ChunkPropagator`; the same values as the sequential order).  ``y`` is a
        view of a buffer reused two chunks later: ``post`` copies what it keeps.
        """
        sl = self._slices
        rows = np.concatenate([self._rigid_rows, np.asarray(rows, dtype=int)])
        n_r = self._rigid_rows.size
        chunk = min(int(chunk_steps), n_steps)
        u = np.empty((chunk, self.discrete.n_inputs))
        y_buffers = [np.empty((chunk, rows.size)) for _ in range(2)]

        def job(y, k0, n, ctrl, g):
            r = self.trim_rigid + y[:, :n_r]
            att, pos = self._integrate_attitude(r)
            return post(k0, n, ctrl, g, r, y[:, n_r:], att, pos)

        queued = None  # (steps done after it, future) of the chunk whose outputs are being computed
        done = c = 0
        with integrate.ChunkPropagator(self.discrete, self.stepper.state, outputs=rows, chunk_steps=chunk,
                                       overlap_outputs=n_steps > chunk) as prop:
            while done < n_steps or queued is not None:
                ahead = None
                if done < n_steps:
                    n = min(chunk, n_steps - done)
                    ctrl = self._actuate_held(n)
                    u[:n, sl["flap"]] = ctrl - self.trim_controls_rad
                    u[:n, sl["thrust"]] = self.thrust_n - self.trim_thrust_n
                    g = self._take_gust(n)
                    u[:n, sl["gust"]] = g
                    fut = prop.submit(u[:n], out=y_buffers[c % 2][:n], checked=True,
                                      then=partial(job, k0=self.k + done, n=n, ctrl=ctrl, g=g))
                    done += n
                    c += 1
                    ahead = (done, fut)
                if queued is not None:
                    yield queued[1].result()
                    if progress is not None:
                        progress(queued[0], n_steps)
                queued = ahead
            z = prop.state
        self.k += n_steps
        self.stepper.reset(z)
        self._u[:] = u[(n_steps - 1) % chunk]
        self._controls_view = self._frozen(self.controls_rad)
        self._settled = bool(np.array_equal(self.controls_rad, self.command_rad))

    def _integrate_attitude(self, r):
        """Attitude and position over a chunk of rigid-body rows ``r``, continuing the run's heading
        and position (forward Euler, as the per-step interface: the value at step k uses the rates
        up to step k - 1)."""
        roll, pitch = _roll_pitch(r[:, 6], r[:, 7], r[:, 8])
        hd0, _ = _rigid_rates(r, roll, pitch, 0.0)
        heading = self.heading_rad + self.dt_s * np.concatenate([[0.0], np.cumsum(hd0)[:-1]])
        _, dp = _rigid_rates(r, roll, pitch, heading)
        att = np.column_stack([roll, pitch, heading])
        pos = self.position_m + self.dt_s * np.vstack([np.zeros(3), np.cumsum(dp, axis=0)[:-1]])
        self.heading_rad = float(heading[-1] + self.dt_s * hd0[-1])
        self.position_m = pos[-1] + self.dt_s * dp[-1]
        return att, pos

    def run(self, n_steps, progress=None, *, shape_stride=0, keep=True, on_chunk=None):
        """Open-loop batch run of ``n_steps`` with the current (held) command, from the current state.

        Parameters
        ----------
        n_steps : int
        progress : callable(done, total), optional
        shape_stride : int
            If > 0, also evaluate the deformed shape at the steps whose global index is a multiple
            of ``shape_stride`` (e.g. 2 at dt = 0.01 s for 50 frames per second).
        keep : bool
            False: return None and keep nothing (use ``on_chunk``); memory then stays bounded by one
            chunk whatever ``n_steps``.
        on_chunk : callable(SimulationRecord), optional
            Called with the record of every chunk of :data:`BATCH_CHUNK_STEPS` steps as it is done.

        Returns
        -------
        SimulationRecord or None
        """
        n_steps = self._check_steps(n_steps)
        if isinstance(shape_stride, bool) or not isinstance(shape_stride, (int, np.integer)) or shape_stride < 0:
            raise InputError(f"shape_stride {shape_stride!r}: expected an integer >= 0")
        lay = self.layout
        osl = self._osl
        n_q = len(LOAD_QUANTITIES)
        rows = [self._load_rows, np.arange(osl["vz"].start, osl["vz"].stop)]
        if shape_stride:
            rows.append(np.arange(osl["shape"].start, osl["shape"].stop))
        rows = np.concatenate(rows)
        n_l, n_vz = self._load_rows.size, lay.n_nodes  # distinct load rows evaluated, then expanded
        n_s, n_c = self.gust_system.n_strips, len(self.surface_names)
        shape_rows = None
        if keep:  # the whole record is allocated once; chunks are views into it
            full = dict(t=np.empty(n_steps), loads=np.empty((n_steps, n_q, lay.n_sides)), rigid=np.empty((n_steps, 9)),
                        att=np.empty((n_steps, 3)), pos=np.empty((n_steps, 3)), gust=np.empty((n_steps, n_s)),
                        ctrl=np.empty((n_steps, n_c)), vz=np.empty((n_steps, n_vz)))
            if shape_stride:
                shape_rows = np.flatnonzero((self.k + np.arange(n_steps)) % shape_stride == 0)
                full["shape"] = np.empty((shape_rows.size, n_vz, 3))
        k_start = self.k

        def post(k0, n, ctrl, g, r, y, att, pos):  # on the propagator's worker, chunk by chunk
            a = k0 - k_start
            b = a + n
            if keep:
                t, loads, vz = full["t"][a:b], full["loads"][a:b], full["vz"][a:b]
                for key, value in (("rigid", r), ("att", att), ("pos", pos), ("gust", g), ("ctrl", ctrl)):
                    full[key][a:b] = value
                r, att, pos, g, ctrl = (full[key][a:b] for key in ("rigid", "att", "pos", "gust", "ctrl"))
            else:
                t, loads, vz = np.empty(n), np.empty((n, n_q, lay.n_sides)), np.empty((n, n_vz))
            np.multiply(k0 + np.arange(n), self.dt_s, out=t)
            flat = loads.reshape(n, -1)  # a view (contiguous rows): take + add, no temporary (2x faster)
            np.take(y[:, :n_l], self._load_expand, axis=1, out=flat, mode="wrap")  # valid indices: 'wrap' skips the bounds check (2x)
            flat += self._trim_loads_flat
            np.add(self.trim_vz_mps, y[:, n_l:n_l + n_vz], out=vz)
            if shape_stride:
                idx = np.arange((-k0) % shape_stride, n, shape_stride)
                shapes = self.trim_shape_m + y[idx, n_l + n_vz:].reshape(idx.size, -1, 3)
                if keep:
                    lo = np.searchsorted(shape_rows, a)
                    full["shape"][lo:lo + idx.size] = shapes
            else:
                idx, shapes = None, None
            return (t, loads, r, att, pos, g, ctrl, vz, shapes, idx) if on_chunk is not None else None

        for pieces in self._chunks(n_steps, rows, post, progress=progress):
            if on_chunk is not None:
                on_chunk(self._record(*pieces))
        if not keep:
            return None
        return self._record(full["t"], full["loads"], full["rigid"], full["att"], full["pos"], full["gust"],
                            full["ctrl"], full["vz"], full.get("shape"), shape_rows)

    def _record(self, t, loads, rigid, att, pos, gust, ctrl, vz, shapes, idx):
        return SimulationRecord(t_s=t, loads=loads, rigid=rigid, attitude_rad=att, position_m=pos, gust_mps=gust,
                                controls_rad=ctrl, layout=self.layout, strip_y_m=self.strip_y_m.copy(),
                                settings=self.settings(), vz_mps=vz, shape_m=shapes, shape_index=idx,
                                trim_loads=self.trim_loads, trim_rigid=self.trim_rigid,
                                trim_vz_mps=self.trim_vz_mps, surface_names=tuple(self.surface_names))

    def run_outputs(self, n_steps, names, progress=None, *, chunk_steps=65536):
        """Batch run that keeps only the named outputs, as perturbations about trim.

        Cheaper than :meth:`run` for long statistical runs (few output rows).

        Returns
        -------
        t_s : ndarray, shape (n_steps,)
        y : ndarray, shape (n_steps, len(names))
            [output units] ``output - trim`` of each name (:attr:`OutputLayout.names`).
        """
        n_steps = self._check_steps(n_steps)
        lay = self.layout
        idx = np.array([lay.index(resolve(nm, self.lin)) for nm in names], dtype=int)
        t = np.empty(n_steps)
        y_out = np.empty((n_steps, idx.size))
        k_start = self.k

        def post(k0, n, _c, _g, _r, y, _a, _p):
            a = k0 - k_start
            t[a:a + n] = (k0 + np.arange(n)) * self.dt_s
            y_out[a:a + n] = y

        for _ in self._chunks(n_steps, idx, post, chunk_steps=chunk_steps, progress=progress):
            pass
        return t, y_out

    def _actuate_held(self, n):
        """Actuator positions over ``n`` steps of a held command, in closed form (rate limit, then
        position limit): the same values as ``n`` calls of :meth:`_actuate`."""
        step = self.rate_limit_rad_per_s * self.dt_s
        c0 = self.controls_rad.copy()
        gap = self.command_rad - c0
        k = np.arange(1, n + 1)[:, None]
        path = c0 + np.clip(gap, -k * step, k * step)
        path = np.clip(path, -self.deflection_limit_rad, self.deflection_limit_rad)
        self.controls_rad[:] = path[-1]
        return path

    def _take_gust(self, n):
        out = np.empty((n, self.gust_system.n_strips))
        have = min(n, self._gust_buffer.shape[0] - self._gust_pos)
        out[:have] = self._gust_buffer[self._gust_pos:self._gust_pos + have]
        self._gust_pos += have
        if have < n:
            out[have:] = self.stream.next(n - have)
        return out

    def settings(self):
        """The run's settings (SI units in the key names), JSON-serialisable."""
        s = self.turbulence_settings
        d = dataclasses.asdict(s)
        d["model"] = s.model.value
        d["seed"] = int(s.seed)
        d["dt_s"] = self.dt_s
        d["center_pod_kg"] = self.aircraft.center_pod_mass_kg
        d["airspeed_m_per_s"] = self.aircraft.flight.airspeed_m_per_s
        d["cutoff_radps"] = self.cutoff_radps
        d["projection"] = self.projection.value
        d["midspan_node"] = self.midspan_node
        return d


def _roll_pitch(gx, gy, gz):
    """Roll and pitch [rad] from the gravity vector in body FLU: g = (-sin th, -sin ph cos th, -cos ph cos th)."""
    norm = np.sqrt(gx * gx + gy * gy + gz * gz)
    return np.arctan2(-gy, -gz), np.arcsin(np.clip(-gx / norm, -1.0, 1.0))


def _rigid_rates(rigid, roll, pitch, heading):
    """Heading rate [rad/s] and velocity in the flight frame [m/s] (x along the trim heading, z up)
    from body FLU velocities and rates, for scalars or arrays of steps."""
    rigid = np.asarray(rigid)
    x, y, z, q, r = (rigid[..., i] for i in (0, 1, 2, 4, 5))
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    heading_rate = (q * sr + r * cr) / np.maximum(cp, 1e-6)
    # body FLU -> level: roll about x, then pitch nose-up, then heading about z
    y1 = cr * y - sr * z
    z1 = sr * y + cr * z
    xl = cp * x - sp * z1
    zl = sp * x + cp * z1
    ch, sh = np.cos(heading), np.sin(heading)
    v = np.stack([ch * xl - sh * y1, sh * xl + ch * y1, zl], axis=-1)
    return heading_rate, v


def body_to_flight(attitude_rad):
    """Rotation matrices body FLU -> flight frame for (..., 3) roll, pitch (nose up), heading:
    R = R_z(heading) R_y(-pitch) R_x(roll), the rotation used by the position integration."""
    a = np.asarray(attitude_rad, dtype=float)
    cr, sr = np.cos(a[..., 0]), np.sin(a[..., 0])
    cp, sp = np.cos(a[..., 1]), np.sin(a[..., 1])
    ch, sh = np.cos(a[..., 2]), np.sin(a[..., 2])
    R = np.empty(a.shape[:-1] + (3, 3))
    # R_y(-pitch) R_x(roll) = [[cp, -sp sr, -sp cr], [0, cr, -sr], [sp, cp sr, cp cr]]
    m00, m01, m02 = cp, -sp * sr, -sp * cr
    m10, m11, m12 = np.zeros_like(cp), cr, -sr
    m20, m21, m22 = sp, cp * sr, cp * cr
    R[..., 0, 0] = ch * m00 - sh * m10
    R[..., 0, 1] = ch * m01 - sh * m11
    R[..., 0, 2] = ch * m02 - sh * m12
    R[..., 1, 0] = sh * m00 + ch * m10
    R[..., 1, 1] = sh * m01 + ch * m11
    R[..., 1, 2] = sh * m02 + ch * m12
    R[..., 2, 0] = m20
    R[..., 2, 1] = m21
    R[..., 2, 2] = m22
    return R


def world_points(shape_m, attitude_rad, position_m, trim_attitude_rad):
    """[m] points in the flight frame including the rigid motion.

    ``shape_m`` (..., n, 3) is given in the trim flight frame about the reference node (attitude
    held at trim); the rigid rotation since trim, R(attitude) R(trim attitude)^T, is applied about
    the reference node and the reference node's position is added.  Vectorised over leading axes
    of ``shape_m``, ``attitude_rad`` (..., 3) and ``position_m`` (..., 3).
    """
    R = body_to_flight(attitude_rad) @ np.swapaxes(body_to_flight(trim_attitude_rad), -1, -2)
    pts = np.asarray(shape_m) @ np.swapaxes(R, -1, -2)
    return pts + np.asarray(position_m)[..., None, :]


# ---------------------------------------------------------------------------------------------
# Statistics: frequency-domain prediction, sampled-system prediction, sampling error
# ---------------------------------------------------------------------------------------------

#: SI unit -> (JSON key suffix, US unit, US key suffix, factor US per SI)
UNIT_KEYS = {
    "N m": ("n_m", "lb-ft", "lb_ft", 1.0 / (LBF_N * FT_M)),
    "N": ("n", "lb", "lb", 1.0 / LBF_N),
    "m/s": ("m_per_s", "ft/s", "ft_per_s", 1.0 / FT_M),
    "rad/s": ("rad_per_s", "rad/s", "rad_per_s", 1.0),
}


def gust_spec(sim: GustSimulation):
    """The frequency-domain gust model (:class:`~flexgust_ros.analysis.spectra.GustSpec`) of a
    stochastic simulation; InputError for 1-cos or no gust."""
    from .analysis.spectra import GustSpec

    model = sim.turbulence_settings.model
    if model not in STOCHASTIC_MODELS:
        raise InputError(f"gust model {model.value!r} is deterministic: no frequency-domain RMS to compare with")
    return GustSpec.parse(model.value, sim.gust_system.n_strips)


def frequency_domain_statistics(sim: GustSimulation, names, *, check_grid=False):
    """The paper's frequency-domain prediction (eqs. 45-49, exact Sears function) of the RMS of
    ``names`` for the simulation's gust settings, projection and modal cutoff
    (:func:`flexgust_ros.analysis.frequency.response_statistics`)."""
    from .analysis.frequency import modal_response, response_statistics

    s = sim.turbulence_settings
    resp = modal_response(sim.lin, list(names), sim.modes, cutoff_radps=sim.cutoff_radps)
    return response_statistics(resp, sim.lin, gust_spec(sim), sigma_mps=s.sigma_mps,
                               length_scale_m=s.length_scale_m, projection=sim.projection, check_grid=check_grid)


def _psd_integral(omega, psd):
    """Trapezoid over the grid plus the flat band below its first point (as frequency.py)."""
    return np.trapezoid(psd, omega, axis=0) + psd[0] * omega[0]


def sampled_output_statistics(sim: GustSimulation, names, omega_radps=None):
    """RMS of the *sampled* outputs y_k of the simulated discrete system itself.

    The simulation holds each gust sample over its step (zero-order hold) and filters it with the
    Berci-Righi state space; its outputs at t_k are y_k = C z_k + D u_k.  With the discrete
    transfer matrix H_d(e^{i w dt}) = C (e^{i w dt} I - Phi)^-1 Gamma + D (diagonal modal form) and
    the gust sequence's one-sided cross-spectral matrix Phi_g(w) on 0 <= w <= pi/dt (the target
    Houbolt-Sen matrix: the turbulence stream is generated band-limited to pi/dt, without
    aliasing), the exact variance of y_k is

        sigma_y^2 = int_0^{pi/dt} H_d Phi_g H_d^H dw.

    The ratio to :func:`frequency_domain_statistics` therefore measures everything the time
    discretisation changes (ZOH of the gust, the band limit pi/dt, the Berci-Righi fit of the
    Sears function, the static residualisation of the Sears poles above the cutoff).

    Returns
    -------
    rms : ndarray, shape (len(names),)
    omega_radps : ndarray, shape (n_w,)
    psd : ndarray, shape (n_w, len(names))
        One-sided PSD of the sampled outputs.
    """
    from .analysis.frequency import OMEGA_MIN_RADPS, frequency_grid
    from .analysis.spectra import cross_spectral_matrix

    spec = gust_spec(sim)
    s = sim.turbulence_settings
    U = sim.aircraft.flight.airspeed_m_per_s
    d = sim.discrete
    lay = sim.layout
    rows = np.array([lay.index(resolve(nm, sim.lin)) for nm in names], dtype=int)
    nyq = math.pi / sim.dt_s
    if omega_radps is None:
        w = frequency_grid(sim.modes.eigenvalues, s.length_scale_m, U)
        w = np.unique(np.concatenate([w[w < nyq], np.geomspace(w[-1], nyq, 200) if nyq > w[-1] else [],
                                      [min(nyq, w[-1])]]))
        w = w[(w >= OMEGA_MIN_RADPS) & (w <= nyq)]
    else:
        w = np.asarray(omega_radps, dtype=float)
    gs = sim.gust_system.input_slices["gust"]
    n_p = d.system.n_pairs
    C, D, Gam = d.C[rows], d.D[rows][:, gs], d.Gamma[:, gs]
    c_pair = 0.5 * (C[:, 0:2 * n_p:2] - 1j * C[:, 1:2 * n_p:2])      # (n_y, n_p)
    g_pair = Gam[0:2 * n_p:2] + 1j * Gam[1:2 * n_p:2]                 # (n_p, n_s)
    c_real, g_real = C[:, 2 * n_p:], Gam[2 * n_p:]
    psd = np.empty((w.size, rows.size))
    for k0 in range(0, w.size, 64):
        wc = w[k0:k0 + 64]
        zc = np.exp(1j * wc * sim.dt_s)[:, None]
        dp = 1.0 / (zc - d.phi_pairs[None, :])                         # (n_w, n_p)
        dpc = 1.0 / (zc - np.conj(d.phi_pairs)[None, :])
        dr = 1.0 / (zc - d.phi_real[None, :])
        H = ((c_pair[None] * dp[:, None, :]) @ g_pair
             + (np.conj(c_pair)[None] * dpc[:, None, :]) @ np.conj(g_pair)
             + (c_real[None] * dr[:, None, :]) @ g_real + D[None])
        Phi = cross_spectral_matrix(wc, sim.strip_y_m, s.sigma_mps, s.length_scale_m, U, spec)
        psd[k0:k0 + 64] = (np.einsum("wys,wys->wy", H.real @ Phi, H.real)
                           + np.einsum("wys,wys->wy", H.imag @ Phi, H.imag))
    return np.sqrt(_psd_integral(w, psd)), w, psd


def integral_correlation_time_s(omega_radps, psd):
    """[s] I = int_{-inf}^{inf} rho(tau)^2 d tau of a process with one-sided PSD ``psd``.

    With R(tau) = int_0^inf phi(w) cos(w tau) dw, Parseval gives int R^2 d tau = pi int_0^inf phi^2 dw,
    so I = pi int phi^2 dw / sigma^4 (vectorised over the columns of ``psd``).
    """
    var = _psd_integral(omega_radps, psd)
    return math.pi * _psd_integral(omega_radps, psd ** 2) / var ** 2


def rms_relative_standard_error(omega_radps, psd, duration_s):
    """[-] Relative 1-sigma sampling error of the RMS of a record of length T of a zero-mean
    Gaussian stationary process with one-sided PSD ``psd``.

    For sigma_hat^2 = (1/T) int_0^T y^2 dt and T much longer than the correlation time,
    Var(sigma_hat^2) = (2/T) int R(tau)^2 d tau, so Var(sigma_hat^2)/sigma^4 = 2 I / T
    (:func:`integral_correlation_time_s`), and sigma_hat = sqrt(sigma_hat^2) has the relative error
    sqrt(2 I / T) / 2 = sqrt(I / (2 T)).  (Check: the gust itself, L = 2500 ft, U = 40 ft/s, has
    I = 33.4 s, i.e. 1.0 % at 48 h; shared/reference/turbulence.md section 3.1.)
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"record length {duration_s!r} s: expected > 0")
    return np.sqrt(integral_correlation_time_s(omega_radps, psd) / (2.0 * duration_s))


def batch_means_relative_standard_error(y, n_batches):
    """[-] Relative 1-sigma error of the RMS of each column of ``y`` (zero-mean records) by batch
    means: the record is cut into ``n_batches`` equal batches, the batch means of y^2 are treated as
    independent (valid for batches much longer than the correlation time), and
    SE(sigma_hat)/sigma_hat = SE(mean y^2) / (2 mean y^2)."""
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    n = (y.shape[0] // n_batches) * n_batches
    if n_batches < 2 or n == 0:
        raise InputError(f"{n_batches} batches of a record of {y.shape[0]} samples: expected >= 2 non-empty batches")
    m = (y[:n] ** 2).reshape(n_batches, -1, y.shape[1]).mean(axis=1)
    se_var = m.std(axis=0, ddof=1) / math.sqrt(n_batches)
    return se_var / (2.0 * m.mean(axis=0))


def transient_s(sim: GustSimulation, time_constants=10.0):
    """[s] ``time_constants`` times the slowest time constant of the simulated system
    (1 / min |Re lambda| over the kept modes and the Sears filters)."""
    lam = sim.discrete.system.eigenvalues_radps
    return time_constants / float(np.min(np.abs(lam.real)))


def rms_comparison(sim: GustSimulation, y, names, labels=None, *, skip_s=None, check_grid=False,
                   batch_s=None):
    """Time-domain RMS of the perturbation records ``y`` (n_steps, len(names)) beside the frequency
    predictions, their ratio and the sampling error of the time-domain value.

    Parameters
    ----------
    sim : GustSimulation
        The simulation the records come from (gust settings, dt, cutoff).
    y : ndarray, shape (n_steps, n_names)
        Output minus trim, one row per step from t = 0.
    names : sequence of str
        Output names (:attr:`OutputLayout.names` or an alias of :func:`~.outputs.resolve`).
    labels : sequence of str, optional
        Keys of the result (default: the names).
    skip_s : float, optional
        [s] initial transient left out (default :func:`transient_s`, i.e. 10 slowest time
        constants, but at most half the record).
    batch_s : float, optional
        [s] batch length of the batch-means check (default 600 s; reported only with >= 10 batches).

    Returns
    -------
    dict
        ``record`` (lengths used) and one entry per label: ``output``, ``unit``, then with the unit
        in the key names (SI and the paper's US unit): ``time_domain_rms_*``,
        ``frequency_domain_rms_*`` (:func:`frequency_domain_statistics`), ``sampled_system_rms_*``
        (:func:`sampled_output_statistics`), ``standard_error_*`` (1 sigma of the time-domain RMS,
        :func:`rms_relative_standard_error` from the frequency-domain PSD and the record length),
        ``ratio`` (time / frequency domain), ``ratio_standard_error``, ``deviation_in_standard_errors``,
        ``sampled_to_frequency_domain_ratio``, ``integral_correlation_time_s`` and, when the record
        holds >= 10 batches, ``batch_means_relative_standard_error``.
    """
    y = np.asarray(y, dtype=float)
    names = [resolve(n, sim.lin) for n in names]
    labels = list(names) if labels is None else list(labels)
    n = y.shape[0]
    duration = n * sim.dt_s
    skip = transient_s(sim) if skip_s is None else float(skip_s)
    transient_included = skip > 0.5 * duration
    skip = min(skip, 0.5 * duration)
    k0 = int(math.ceil(skip / sim.dt_s - 1e-9))
    used = y[k0:]
    T = used.shape[0] * sim.dt_s
    td = np.sqrt(np.mean(used ** 2, axis=0))
    fd = frequency_domain_statistics(sim, names, check_grid=check_grid)
    fd_rms = np.array([fd[nm] for nm in names])
    sampled, _, _ = sampled_output_statistics(sim, names)
    icorr = integral_correlation_time_s(fd.omega_radps, fd.psd)
    rel_se = np.sqrt(icorr / (2.0 * T))
    batch_s = 600.0 if batch_s is None else float(batch_s)
    n_batches = int(T // batch_s)
    bm = batch_means_relative_standard_error(used, n_batches) if n_batches >= 10 else None
    out = {"record": {"duration_s": duration, "statistics_start_s": k0 * sim.dt_s, "statistics_duration_s": T,
                      "n_steps": n, "transient_time_s": transient_s(sim),
                      "transient_included": bool(transient_included),
                      "batch_length_s": batch_s if bm is not None else None,
                      "n_batches": n_batches if bm is not None else None}}
    for i, (label, nm) in enumerate(zip(labels, names)):
        unit = fd.units[i]
        si, us_unit, us, factor = UNIT_KEYS[unit]
        ratio = td[i] / fd_rms[i]
        e = {"output": nm, "unit": unit, "unit_us": us_unit}
        for suffix, f in ((si, 1.0), (us, factor)):
            e[f"time_domain_rms_{suffix}"] = float(td[i] * f)
            e[f"frequency_domain_rms_{suffix}"] = float(fd_rms[i] * f)
            e[f"sampled_system_rms_{suffix}"] = float(sampled[i] * f)
            e[f"standard_error_{suffix}"] = float(rel_se[i] * fd_rms[i] * f)
        e["ratio"] = float(ratio)
        e["ratio_standard_error"] = float(rel_se[i])
        e["deviation_in_standard_errors"] = float((ratio - 1.0) / rel_se[i])
        e["sampled_to_frequency_domain_ratio"] = float(sampled[i] / fd_rms[i])
        e["integral_correlation_time_s"] = float(icorr[i])
        e["batch_means_relative_standard_error"] = None if bm is None else float(bm[i])
        out[label] = e
    return out
