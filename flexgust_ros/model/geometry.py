"""Undeformed geometry of the discretised wing: nodes, element frames, kinks and attachments.

Frames
------
Aircraft frame (FLU, REP 103): x forward, y left, z up, origin at the midspan reference node.
Beam frame b of each element (paper Sec. II.A): b1 along the reference line from the left tip
towards the right tip, b2 chordwise forward, b3 = b1 x b2 (up on the flat centre panel).  The
elements are straight (initial curvature k = 0); the dihedral breaks are kinks at nodes, carried by
a constant rotation between the frames of the two elements that meet there.

Node n (0-based here, ``n + 1`` in the paper's figures) lies ``n * dl`` along the beam from the left
tip.  Element e runs from node e to node e + 1.  The nodal state of a node is stored in its *node
frame*: the frame of the element to its right (the left element's frame for the right tip).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Aircraft


@dataclass(frozen=True)
class Geometry:
    """Discretised undeformed geometry.

    Attributes
    ----------
    n_elements, n_nodes : int
    element_length_m : float
        [m] dl, equal for all elements.
    node_position_m : ndarray, shape (n_nodes, 3)
        [m] undeformed nodes in the aircraft frame (FLU).
    element_frame : ndarray, shape (n_elements, 3, 3)
        Columns b1, b2, b3 of each element, in FLU.
    node_frame : ndarray, shape (n_nodes, 3, 3)
        Frame in which each node's state is stored (its right element's; left one for the tip).
    left_to_node : ndarray, shape (n_nodes, 3, 3)
        Maps components in the left element's frame to the node frame (identity except at kinks;
        identity placeholder at the left tip, which has no left element).
    element_dihedral_rad : ndarray, shape (n_elements,)
        [rad] local dihedral of each element (positive: the outboard end higher).
    reference_node : int
        The midspan node, where the flight condition is prescribed and gravity is integrated.
    """

    n_elements: int
    n_nodes: int
    element_length_m: float
    node_position_m: np.ndarray
    element_frame: np.ndarray
    node_frame: np.ndarray
    left_to_node: np.ndarray
    element_dihedral_rad: np.ndarray
    reference_node: int

    def node_at_station(self, beam_station_m):
        """Index of the node at a beam station measured from midspan (positive right)."""
        k = (beam_station_m + 0.5 * self.n_elements * self.element_length_m) / self.element_length_m
        return int(round(k))

    @property
    def strip_midpoint_m(self):
        """[m] undeformed element midpoints in FLU, shape (n_elements, 3)."""
        return 0.5 * (self.node_position_m[:-1] + self.node_position_m[1:])

    @property
    def beam_station_node_m(self):
        """[m] beam station of each node measured from the left tip (the paper's figure axis)."""
        return np.arange(self.n_nodes) * self.element_length_m


def build_geometry(aircraft: Aircraft) -> Geometry:
    """Nodes and frames of the wing of ``aircraft``."""
    st = aircraft.structure
    ne = st.n_elements
    dl = st.element_length_m
    half = ne // 2

    # dihedral of each right-half element, walking outwards along the panels
    right = np.empty(half)
    edges = np.cumsum([p.length_m for p in st.half_wing_panels])
    for i in range(half):
        mid = (i + 0.5) * dl
        panel = int(np.searchsorted(edges, mid))
        right[i] = st.half_wing_panels[min(panel, len(st.half_wing_panels) - 1)].dihedral_rad
    dihedral = np.concatenate([right[::-1], right])  # element e = 0 is the left tip

    frames = np.empty((ne, 3, 3))
    for e in range(ne):
        g = dihedral[e]
        # b1 points right (-y) and, outboard on the right half, up; on the left half the beam
        # runs from the raised tip inwards, so b1 points right and down.
        sign = 1.0 if e >= half else -1.0
        b1 = np.array([0.0, -np.cos(g), sign * np.sin(g)])
        b2 = np.array([1.0, 0.0, 0.0])
        b3 = np.cross(b1, b2)
        frames[e] = np.column_stack([b1, b2, b3])

    nodes = np.zeros((ne + 1, 3))
    for e in range(half, ne):
        nodes[e + 1] = nodes[e] + dl * frames[e][:, 0]
    for e in range(half - 1, -1, -1):
        nodes[e] = nodes[e + 1] - dl * frames[e][:, 0]

    node_frame = np.concatenate([frames, frames[-1:]], axis=0)
    left_to_node = np.tile(np.eye(3), (ne + 1, 1, 1))
    for n in range(1, ne + 1):
        left_to_node[n] = node_frame[n].T @ frames[n - 1]
    return Geometry(
        n_elements=ne,
        n_nodes=ne + 1,
        element_length_m=dl,
        node_position_m=nodes,
        element_frame=frames,
        node_frame=node_frame,
        left_to_node=left_to_node,
        element_dihedral_rad=dihedral,
        reference_node=half,
    )
