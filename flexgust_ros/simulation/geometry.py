"""Outputs that show how far the wing is from its trim shape: tip deflection and twist, the dihedral of
the outer panels, the angle of attack at the reference node.

They are where a very flexible wing departs from a linear model first (the lift tilts with the
dihedral, the pitch stiffness changes with the twist), so both plants report them, defined once
here:

=================  ====  =================================================================================
name               unit  definition
=================  ====  =================================================================================
``dz@N``           m     deflection of node N: its height above the reference node, flight frame (z up)
                         without the rigid attitude perturbation (the shape of
                         :class:`~.snapshot.Snapshot`), less that height on the undeformed wing (the
                         built-in dihedral); N = the tips; at trim the trim's tip deflection
``twist@N``        rad   elastic twist of node N relative to the reference node, nose up positive: the
                         torsional curvature kappa_1 = M1_bar / GJ (eq. 5) integrated along the beam
``dihedral@l|r``   rad   dihedral of the left/right outer panel (from its root node to the tip): the
                         angle of the root-to-tip chord above the horizontal, in the same frame as ``dz``
``alpha``          rad   angle of attack at the reference node, atan2(-w, u) of the body FLU velocity
=================  ====  =================================================================================

The nonlinear plant evaluates them exactly (:func:`evaluate`); the linear plant carries their
linearization about trim (:func:`linear_rows`), so the ratio of the two plants' responses measures
the nonlinearity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.system import AeroelasticModel


@dataclass(frozen=True)
class GeometryOutputs:
    """Which nodes and states the geometry outputs of an aircraft use.

    Attributes
    ----------
    names, units : tuple of str
    tip_nodes : tuple of int
        0-based left and right tip nodes.
    undeformed_dz_m : ndarray, shape (2,)
        [m] height of the tips above the reference node on the undeformed wing.
    panel_root_nodes : tuple of int
        0-based root nodes of the left and right outer panels.
    twist_rows : ndarray, shape (2, n_states)
        twist@tips = twist_rows @ x (linear in the moment states).
    """

    names: tuple
    units: tuple
    tip_nodes: tuple
    undeformed_dz_m: np.ndarray
    panel_root_nodes: tuple
    twist_rows: np.ndarray

    @property
    def n(self):
        return len(self.names)


def geometry_outputs(model: AeroelasticModel) -> GeometryOutputs:
    """The geometry outputs of ``model``'s aircraft (module docstring)."""
    geo = model.geometry
    st = model.states
    a = model.aircraft
    n = geo.n_nodes
    ref = geo.reference_node
    tips = (0, n - 1)
    outer = a.structure.half_wing_panels[-1].length_m
    half = 0.5 * a.structure.beam_length_m
    roots = (geo.node_at_station(-(half - outer)), geo.node_at_station(half - outer))
    # kappa_1 of element e = (M_r[e] + M_l[e+1]) / 2 / GJ; the twist of the right tip sums the elements
    # from the reference node outwards, the left tip's the elements inboard of it with a minus sign
    gj = a.structure.section.torsional_rigidity_n_m2
    w = 0.5 * geo.element_length_m / gj
    rows = np.zeros((2, st.size))
    for e in range(geo.n_elements):
        sign, row = (-1.0, 0) if e < ref else (1.0, 1)
        rows[row, st.index("M_r", e, 0)] += sign * w
        rows[row, st.index("M_l", e + 1, 0)] += sign * w
    names = (f"dz@{tips[0] + 1}", f"dz@{tips[1] + 1}", f"twist@{tips[0] + 1}", f"twist@{tips[1] + 1}",
             "dihedral@l", "dihedral@r", "alpha")
    units = ("m", "m", "rad", "rad", "rad", "rad", "rad")
    z0 = geo.node_position_m[:, 2] - geo.node_position_m[ref, 2]
    return GeometryOutputs(names=names, units=units, tip_nodes=tips, undeformed_dz_m=z0[list(tips)],
                           panel_root_nodes=roots, twist_rows=rows)


def evaluate(defn: GeometryOutputs, x, shape_m, rigid):
    """Exact values from states ``x`` (..., n_states), shapes (..., n_nodes, 3) and rigid-body rows
    (..., 9); shape (..., 7)."""
    shape_m = np.asarray(shape_m)
    rigid = np.asarray(rigid)
    (lt, rt), (lr, rr) = defn.tip_nodes, defn.panel_root_nodes
    dz = shape_m[..., [lt, rt], 2] - defn.undeformed_dz_m
    twist = np.asarray(x) @ defn.twist_rows.T
    d_left = shape_m[..., lt, :] - shape_m[..., lr, :]
    d_right = shape_m[..., rt, :] - shape_m[..., rr, :]
    dihedral = np.stack([np.arctan2(d_left[..., 2], np.abs(d_left[..., 1])),
                         np.arctan2(d_right[..., 2], np.abs(d_right[..., 1]))], axis=-1)
    alpha = np.arctan2(-rigid[..., 2], rigid[..., 0])[..., None]
    return np.concatenate([dz, twist, dihedral, alpha], axis=-1)


def linear_alpha(rigid, rigid_trim):
    """[rad] the angle of attack linearized about trim, alpha_t + d atan2(-w, u), from rigid-body rows
    (..., 9): the ``alpha`` of the linear plant."""
    u, w = rigid_trim[0], rigid_trim[2]
    du, dw = rigid[..., 0] - u, rigid[..., 2] - w
    return np.arctan2(-w, u) + (-u * dw + w * du) / (u * u + w * w)


def linear_rows(defn: GeometryOutputs, shape_rows, shape_trim_m, rigid_rows, rigid_trim):
    """Rows of the linearization about trim: (n_geometry, n_states) from the shape map d(positions)/dx
    ``shape_rows`` (3 n_nodes, n_states) and the rigid-body rows (9, n_states), with the trim values."""
    S = np.asarray(shape_rows).reshape(-1, 3, shape_rows.shape[-1])
    (lt, rt), (lr, rr) = defn.tip_nodes, defn.panel_root_nodes
    rows = [S[lt, 2], S[rt, 2], defn.twist_rows[0], defn.twist_rows[1]]
    for tip, root in ((lt, lr), (rt, rr)):
        dy = shape_trim_m[tip, 1] - shape_trim_m[root, 1]
        dz = shape_trim_m[tip, 2] - shape_trim_m[root, 2]
        # d atan2(dz, |dy|) = (|dy| d(dz) - dz sign(dy) d(dy)) / (dy^2 + dz^2)
        r2 = dy * dy + dz * dz
        rows.append((abs(dy) * (S[tip, 2] - S[root, 2]) - dz * np.sign(dy) * (S[tip, 1] - S[root, 1])) / r2)
    u, w = rigid_trim[0], rigid_trim[2]
    rows.append((-u * rigid_rows[2] + w * rigid_rows[0]) / (u * u + w * w))  # d atan2(-w, u)
    C = np.vstack(rows)
    return C
