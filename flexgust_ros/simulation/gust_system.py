"""The diagonal modal system of the linearized aircraft with one Sears gust filter per strip.

Pipeline (the linear plant, :mod:`.linear`)
-------------------------------------------
1. Trim, linearize and decompose (QZ) the aircraft: eigenvalues lambda_j, right/left eigenvectors
   normalised w_j^H A v_j = 1 (:mod:`flexgust_ros.analysis.modes`).
2. Gust loads in the time domain (paper eq. 38): each strip's lift per unit span is the output of a
   Berci-Righi indicial state-space driven by the gust wash at the strip,

       z_i' = -(b_i U/b) z_i + w,    L_g = 2 pi rho U b sum_i A_i (b_i U/b) z_i,

   whose frequency response is 2 pi rho U b S_0(k) with |S_0| = |S| within 0.5 % for k <= 1.  The
   lift enters the model through its strip-load input only: the gust is not also fed to the inflow
   or the section velocities, so nothing is counted twice.
3. The Sears states drive the aircraft modes, z_a' = Lambda z_a + K z_s + ...; the block-triangular
   system is diagonalised exactly by z_a = zeta + M z_s with M_js = K_js / (p_s - lambda_j)
   (a diagonal Sylvester equation), so the whole encounter is one diagonal modal system.
4. Modes faster than the cutoff (and the Sears poles above it) are residualised statically.

Outputs
-------
The modal system's output rows are, in this order (:attr:`GustModelSystem.output_slices`):

* ``loads``: M1, M2, M3, F3 at every node side (:attr:`OutputLayout.load_names`, ``"M2@16r"``);
* ``rigid``: u v w [m/s], p q r [rad/s] and the gravity direction g_x g_y g_z at the reference node,
  body FLU (:data:`~.interface.RIGID_NAMES`);
* ``vz``: inertial vertical velocity (up) of every node, ``"vz@1"`` ... ``"vz@31"`` [m/s]
  (:func:`flexgust_ros.analysis.outputs.output_row`);
* ``geometry``: tip deflection and twist, outer-panel dihedral, angle of attack, linearized about
  trim (:mod:`.geometry`);
* ``shape``: the node positions (3 per node) [m], flight frame about the reference node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis import propagation
from ..analysis.frequency import DEFAULT_PROJECTION, static_feedthrough, strip_geometry
from ..analysis.linearize import LinearModel
from ..analysis.modes import ModalAnalysis
from ..analysis.outputs import BEAM_TO_FLU, outputs, spanwise_names
from ..analysis.sears import sears_state_space
from ..model.shape import deformed_shape
from .geometry import geometry_outputs, linear_rows
from .interface import LOAD_QUANTITIES, RIGID_NAMES, OutputLayout

#: [rad/s] aircraft and Sears modes faster than this are residualised statically by the time-domain
#: plant: a 0.01 s step resolves up to ~300 rad/s, and the response energy lies below 20 rad/s
SIMULATION_CUTOFF_RADPS = 100.0


def output_layout(lin: LinearModel) -> OutputLayout:
    """Names and stations of the simulation outputs of the aircraft ``lin`` was linearized from."""
    load_names, stations = [], None
    for q in LOAD_QUANTITIES:
        names, stations = spanwise_names(q, lin)
        load_names += names
    vz_names, node_stations = spanwise_names("vz", lin)
    geo = geometry_outputs(lin.model)
    return OutputLayout(load_names=tuple(load_names), load_station_m=np.asarray(stations),
                        rigid_names=RIGID_NAMES, n_sides=len(stations), vz_names=tuple(vz_names),
                        node_station_m=np.asarray(node_stations), geometry_names=geo.names,
                        geometry_units=geo.units)


def geometry_matrix(lin: LinearModel, shape_rows):
    """(rows (n_geometry, n_states), trim values) of the geometry outputs, linearized about trim."""
    from .geometry import evaluate

    geo = geometry_outputs(lin.model)
    C_rigid, _ = flu_rows(lin)
    trim = lin.trim
    shape_trim = trim.shape.node_position_m
    rigid_trim = C_rigid @ trim.x
    rows = linear_rows(geo, shape_rows, shape_trim, C_rigid, rigid_trim)
    return rows, evaluate(geo, trim.x, shape_trim, rigid_trim)


def flu_rows(lin: LinearModel):
    """Rows mapping the reference node's V, Omega, g (beam frame b1 right, b2 fwd, b3 up) to FLU."""
    st = lin.model.states
    ref = lin.model.geometry.reference_node
    to_flu = BEAM_TO_FLU
    rows = []
    for field_name in ("V", "Omega", "g"):
        idx = st.indices(field_name)[ref]
        block = np.zeros((3, st.size))
        block[:, idx] = to_flu
        rows.append(block)
    return np.vstack(rows), to_flu


def shape_matrix(lin: LinearModel, eps=1e-6):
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


def trim_vertical_velocity(lin: LinearModel):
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
    system : propagation.ModalSystem
        Inputs: flap (n_surfaces) [rad], thrust (n_motors) [N], strip gust (n_strips) [m/s];
        outputs: loads, rigid-body rows, vertical velocities, shape rows (:attr:`output_slices`).
    layout : OutputLayout
    n_surfaces, n_motors, n_strips, n_shape : int
    """

    system: propagation.ModalSystem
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
        d = c + lay.n_geometry
        return {"loads": slice(0, a), "rigid": slice(a, b), "vz": slice(b, c), "geometry": slice(c, d),
                "shape": slice(d, d + self.n_shape)}


def build_gust_system(lin: LinearModel, modes: ModalAnalysis, *, cutoff_radps=SIMULATION_CUTOFF_RADPS,
                      projection=DEFAULT_PROJECTION) -> GustModelSystem:
    """Assemble the diagonal modal system of the gust encounter (module docstring, steps 2-3)."""
    m = lin.model
    a = m.aircraft
    n_s, n_m = len(m.surface_names), len(m.motor_names)
    n_strips = m.geometry.n_elements
    # ---- outputs
    layout = output_layout(lin)
    C_rigid, _ = flu_rows(lin)
    C_loads = outputs(list(layout.load_names), lin).C
    C_vz = outputs(list(layout.vz_names), lin).C
    S = shape_matrix(lin)
    C_geometry, _ = geometry_matrix(lin, S)
    C = np.vstack([C_loads, C_rigid, C_vz, C_geometry, S])
    # ---- aircraft modes (kept) and the static residual of the rest
    lam = modes.eigenvalues
    keep = np.abs(lam) < cutoff_radps
    lam_k = lam[keep]
    V, W = modes.right[:, keep], modes.left[:, keep]
    proj = strip_geometry(lin).projection(projection)
    G_c = np.hstack([lin.input_matrix("flap"), lin.input_matrix("thrust")])  # (n, n_s + n_m)
    G_s = lin.input_matrix("strip_load") * proj[None, :]  # a unit strip-lift per unit normal wash
    CV = C @ V
    WGc = W.conj().T @ G_c
    WGs = W.conj().T @ G_s  # (n_a, n_strips)
    # C x_static of the residualised + algebraic directions
    D0_c = static_feedthrough(lin, C, G_c, CV, lam_k, WGc)
    D0_s = static_feedthrough(lin, C, G_s, CV, lam_k, WGs)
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
    K = WGs @ Cs  # (n_a, n_strips * n_g)
    Mxy = K / (p_s[None, :] - lam_k[:, None])
    # modal inputs: zeta' = Lambda zeta + W^H G_c u_c + (W^H G_s d_g - M Bs) w ; z_s' = P z_s + Bs w
    B_zeta = np.hstack([WGc, WGs * d_g - Mxy @ Bs])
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
    system = propagation.ModalSystem(
        eigenvalues_radps=np.array(eig, dtype=complex), Bm=np.array(Bm_rows), Cm=np.array(Cm_cols).T, Dm=D,
        residualised_eigenvalues_radps=lam[~keep], cutoff_radps=cutoff_radps)
    return GustModelSystem(system=system, layout=layout, n_surfaces=n_s, n_motors=n_m, n_strips=n_strips,
                           n_shape=S.shape[0])


#: [-] two load output rows whose [C, D] rows differ by less than this (relative) are evaluated once
LOAD_ROW_RTOL = 1e-12


def distinct_load_rows(load_names, rows):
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
