"""Deformed shape of the wing from the intrinsic state, by integrating the curvatures.

The intrinsic formulation carries no displacements; the shape follows from the kinematics of the
deformed frames along the beam, C' = C (k~ + kappa~) and r' = C (e1 + gamma).  Over an element of
constant kappa_bar and gamma_bar both are integrated exactly by one 4x4 matrix exponential (in
closed form, :func:`element_steps`),

    expm([[kappa~, e1 + gamma], [0, 0]] dl) = [[R, p], [0, 1]],   C_end = C_start R,  r_end = r_start + C_start p.

The *flight frame* in which positions are returned is built at the reference node from the
velocity and gravity there: x along the flight velocity, z up (against gravity), y to the left, so
at level trim it is the FLU frame of REP 103 aligned with the horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .system import E1, AeroelasticModel


def _skew(v):
    """Skew matrices of vectors v (..., 3) -> (..., 3, 3)."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1), np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def element_steps(kappa, gamma, dl):
    """Rotation R and offset p over elements of constant curvature ``kappa`` and strain ``gamma``.

    Closed form of expm([[k~, e1 + gamma], [0, 0]] dl) (Rodrigues), vectorised over elements:
    R = I + s K + c K^2 and p = (dl I + c K + d K^2)(e1 + gamma) with K = k~, theta = |k| dl,
    s = sin(theta)/|k|, c = (1 - cos theta)/|k|^2, d = (theta - sin theta)/|k|^3 (series for small theta).
    """
    K = _skew(kappa)
    K2 = K @ K
    k = np.linalg.norm(kappa, axis=-1)
    th = k * dl
    small = th < 1e-4
    ks = np.where(small, 1.0, k)
    ths = np.where(small, 1.0, th)
    s = np.where(small, dl * (1 - th ** 2 / 6), np.sin(ths) / ks)
    c = np.where(small, dl ** 2 * (0.5 - th ** 2 / 24), (1 - np.cos(ths)) / ks ** 2)
    d = np.where(small, dl ** 3 * (1 / 6 - th ** 2 / 120), (ths - np.sin(ths)) / ks ** 3)
    eye = np.eye(3)
    R = eye + s[..., None, None] * K + c[..., None, None] * K2
    v = E1 + gamma
    p = dl * v + c[..., None] * (K @ v[..., None])[..., 0] + d[..., None] * (K2 @ v[..., None])[..., 0]
    return R, p


@dataclass(frozen=True)
class DeformedShape:
    """Node positions and frames of the deformed wing in the flight frame.

    Attributes
    ----------
    node_position_m : ndarray, shape (n_nodes, 3)
        [m] nodes, origin at the reference node, flight frame (x along V, z up).
    node_frame : ndarray, shape (n_nodes, 3, 3)
        Columns b1, b2, b3 of each node frame in the flight frame.
    reference_frame : ndarray, shape (3, 3)
        Columns of the reference node frame in the flight frame (its attitude).
    """

    node_position_m: np.ndarray
    node_frame: np.ndarray
    reference_frame: np.ndarray

    def point_below(self, node, offset_node_frame_m):
        """[m] position of a point attached at ``node`` with an offset given in its node frame."""
        return self.node_position_m[node] + self.node_frame[node] @ offset_node_frame_m


def reference_attitude(V_ref, g_ref):
    """Columns of the reference node frame in the flight frame (x along V, z against g)."""
    x = V_ref / np.linalg.norm(V_ref)
    z = -g_ref / np.linalg.norm(g_ref)
    z = z - (z @ x) * x  # exact for level flight; projects out any climb or descent
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    return np.vstack([x, y, z])  # rows: flight axes in node components -> maps node comps to flight comps


def _compiled_chain():
    """The compiled :func:`~.kernel.chain_frames`, or None without numba."""
    from .kernel import available, chain_frames

    return chain_frames if available() else None


def _integrate(model: AeroelasticModel, x, start_node, start_frame, compiled=False):
    """Node frames and positions for states ``x`` (..., n_states) from ``start_node`` whose frame is
    ``start_frame`` (..., 3, 3): the loops of :func:`deformed_shape`, vectorised over leading axes.

    ``compiled``: for one state, chain the frames in the compiled loop (equal to round-off, not bit
    for bit).  Only the nonlinear plant's per-step shape asks for it, always, so that what a
    computation gives never depends on whether some other part of the process loaded numba."""
    st, geo, sec = model.states, model.geometry, model.section
    F_l, F_r = st.view(x, "F_l"), st.view(x, "F_r")
    M_l, M_r = st.view(x, "M_l"), st.view(x, "M_r")
    Fbar = 0.5 * (F_r[..., :-1, :] + F_l[..., 1:, :])
    Mbar = 0.5 * (M_r[..., :-1, :] + M_l[..., 1:, :])
    gam = Fbar @ sec.R.T + Mbar @ sec.S.T
    kap = Fbar @ sec.S + Mbar @ sec.T.T
    R, p = element_steps(kap, gam, geo.element_length_m)
    Cl = geo.left_to_node
    lead = np.shape(x)[:-1]
    chain = _compiled_chain() if compiled and not lead and np.ndim(start_frame) == 2 else None
    if chain is not None:  # one state (a step's shape): the loops below, compiled
        C_node, r = np.empty((geo.n_nodes, 3, 3)), np.empty((geo.n_nodes, 3))
        chain(R, p, np.ascontiguousarray(Cl, dtype=float), int(start_node), np.ascontiguousarray(start_frame, dtype=float),
              C_node, r)
        return C_node, r
    C_node = np.empty(lead + (geo.n_nodes, 3, 3))
    r = np.zeros(lead + (geo.n_nodes, 3))
    C_node[..., start_node, :, :] = start_frame
    for e in range(start_node, geo.n_elements):  # outwards to the right: element e starts at node e
        Ce = C_node[..., e, :, :]
        r[..., e + 1, :] = r[..., e, :] + (Ce @ p[..., e, :, None])[..., 0]
        C_node[..., e + 1, :, :] = Ce @ R[..., e, :, :] @ Cl[e + 1].T
    for e in range(start_node - 1, -1, -1):  # outwards to the left: element e ends at node e + 1
        Ce = C_node[..., e + 1, :, :] @ Cl[e + 1] @ np.swapaxes(R[..., e, :, :], -1, -2)  # R^-1 = R^T
        C_node[..., e, :, :] = Ce
        r[..., e, :] = r[..., e + 1, :] - (Ce @ p[..., e, :, None])[..., 0]
    return C_node, r


def deformed_shape(model: AeroelasticModel, x, *, start_node=None, start_frame=None) -> DeformedShape:
    """Integrate the element curvatures of state ``x`` outwards from a node of known attitude.

    By default from the reference (midspan) node, whose attitude follows from its velocity and
    gravity (:func:`reference_attitude`); a clamped beam passes its root node and frame instead.
    """
    st, geo = model.states, model.geometry
    ref = geo.reference_node if start_node is None else start_node
    frame = (reference_attitude(st.view(x, "V")[ref], st.view(x, "g")[ref]) if start_frame is None else start_frame)
    C_node, r = _integrate(model, x, ref, frame)
    return DeformedShape(node_position_m=r, node_frame=C_node, reference_frame=C_node[geo.reference_node])


def deformed_positions(model: AeroelasticModel, x, start_frame, *, compiled=False):
    """[m] node positions (..., n_nodes, 3) of states ``x`` (..., n_states), from the reference node
    held at ``start_frame`` (3, 3): :func:`deformed_shape`'s positions for many states at once
    (``compiled``: see :func:`_integrate`)."""
    _, r = _integrate(model, np.asarray(x, dtype=float), model.geometry.reference_node, start_frame, compiled)
    return r
