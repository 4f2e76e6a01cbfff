"""Named linear outputs y = C x of the linearized aircraft: loads at node sides, velocities.

Output names
------------
``M1``, ``M2``, ``M3``, ``F1``, ``F2``, ``F3`` at a node side: internal moment/force components in
the deformed frame (M1 twisting, M2 flatwise bending, M3 chordwise bending, F3 shear).  Written
``"M2@16r"``: node 16 (1-based from the left tip, as in the paper's figures), right side.
``vz@n``: inertial vertical velocity (up) of node n, v_z = -(g . V)/|g| with the nodal gravity
state, so its perturbation is exact without attitude states.  ``V1..V3@n``, ``W1..W3@n``: body
velocities and angular rates in the node frame (b1 along the beam to the right, b2 forward, b3 up,
deformed).  ``u v w p q r``: the reference node's V and Omega in body FLU (x forward = b2, y left =
-b1, z up = b3, :data:`BEAM_TO_FLU`), the names the simulation uses for them; so ``w`` is ``V3`` of
the reference node, the body-frame vertical velocity.

``midspan_bending_moment`` is the paper's Table 2 quantity: M2 on the right side of the midspan
node, "to the right of the centre pod" (docs/physics.md#midspan-bending-moment).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .linearize import LinearModel

LOAD_QUANTITIES = ("M1", "M2", "M3", "F1", "F2", "F3")
UNITS = {"M": "N m", "F": "N", "V": "m/s", "W": "rad/s", "vz": "m/s"}
_PATTERN = re.compile(r"^(M[123]|F[123])@(\d+)([lr])$|^(V[123]|W[123]|vz)@(\d+)$")
#: body FLU = BEAM_TO_FLU @ (b1, b2, b3) of the reference node (b1 right, b2 forward, b3 up)
BEAM_TO_FLU = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
BEAM_TO_FLU.flags.writeable = False
#: the reference node's velocity and angular rate in body FLU: (name, state field, FLU axis)
FLU_OUTPUTS = {name: (field, axis) for field, names in (("V", "uvw"), ("Omega", "pqr"))
               for axis, name in enumerate(names)}


@dataclass(frozen=True)
class OutputSet:
    """Rows of C with their names and units.

    Attributes
    ----------
    names : tuple of str
    units : tuple of str
    C : ndarray, shape (n_outputs, n_states)
    """

    names: tuple
    units: tuple
    C: np.ndarray

    def index(self, name):
        return self.names.index(name)


def midspan_name(lin: LinearModel):
    return f"M2@{lin.model.geometry.reference_node + 1}r"


def output_aliases(lin: LinearModel):
    """Aliases of named outputs: ``midspan_bending_moment`` -> ``M2@16r`` and so on."""
    n_ref = lin.model.geometry.reference_node + 1
    return {
        "midspan_bending_moment": f"M2@{n_ref}r",
        "midspan_shear": f"F3@{n_ref}r",
        "midspan_twisting_moment": f"M1@{n_ref}r",
        "tip_vz": f"vz@{lin.model.geometry.n_nodes}",
        "midspan_vz": f"vz@{n_ref}",
    }


def resolve(name, lin: LinearModel):
    """Canonical output name for an alias (``midspan_bending_moment``, ``midspan_shear``, ``tip_vz``)."""
    return output_aliases(lin).get(name, name)


def output_row(name, lin: LinearModel):
    """One row of C for output ``name`` (see module docstring)."""
    m = lin.model
    st = m.states
    row = np.zeros(st.size)
    canonical = resolve(name, lin)
    if canonical in FLU_OUTPUTS:
        field, axis = FLU_OUTPUTS[canonical]
        row[st.indices(field)[m.geometry.reference_node]] = BEAM_TO_FLU[axis]
        return row, UNITS["V" if field == "V" else "W"]
    match = _PATTERN.match(canonical)
    if not match:
        raise InputError(f"unknown output {name!r}: expected e.g. 'M2@16r' (M1..M3, F1..F3 at node N, side l/r), "
                         "'vz@31', 'V3@16', 'W1@16', u v w p q r (reference node, body FLU), or an alias midspan_bending_moment, midspan_shear, "
                         "midspan_twisting_moment, tip_vz, midspan_vz")
    if match.group(1):
        q, node, side = match.group(1), int(match.group(2)), match.group(3)
        _check_node(node, m, name)
        field = f"{q[0]}_{side}"
        row[st.index(field, node - 1, int(q[1]) - 1)] = 1.0
        return row, UNITS[q[0]]
    q, node = match.group(4), int(match.group(5))
    _check_node(node, m, name)
    if q == "vz":
        V = st.view(lin.trim.x, "V")[node - 1]
        g = st.view(lin.trim.x, "g")[node - 1]
        gn = np.linalg.norm(g)
        row[st.indices("g")[node - 1]] = -V / gn
        row[st.indices("V")[node - 1]] = -g / gn
        return row, UNITS["vz"]
    field = "V" if q[0] == "V" else "Omega"
    row[st.index(field, node - 1, int(q[1]) - 1)] = 1.0
    return row, UNITS[q[0]]


def _check_node(node, m, name):
    if not 1 <= node <= m.geometry.n_nodes:
        raise InputError(f"output {name!r}: node {node} out of range 1..{m.geometry.n_nodes}")


def outputs(names, lin: LinearModel) -> OutputSet:
    rows, units = zip(*(output_row(n, lin) for n in names))
    return OutputSet(names=tuple(resolve(n, lin) for n in names), units=tuple(units), C=np.vstack(rows))


def spanwise_names(quantity, lin: LinearModel):
    """Every node side of a load quantity from the left tip to the right tip (2 per interior node),
    or every node for a velocity; returns (names, beam station from the left tip [m])."""
    geo = lin.model.geometry
    s = geo.beam_station_node_m
    if quantity in LOAD_QUANTITIES:
        names, st = [], []
        for n in range(geo.n_nodes):
            for side in ("l", "r"):
                if (n == 0 and side == "l") or (n == geo.n_nodes - 1 and side == "r"):
                    continue  # free-end sides carry zero load by construction
                names.append(f"{quantity}@{n + 1}{side}")
                st.append(s[n])
        return names, np.array(st)
    if quantity in ("vz", "V1", "V2", "V3", "W1", "W2", "W3"):
        return [f"{quantity}@{n + 1}" for n in range(geo.n_nodes)], s.copy()
    raise InputError(f"unknown spanwise quantity {quantity!r}: expected one of "
                     f"{', '.join(LOAD_QUANTITIES + ('vz', 'V1', 'V2', 'V3', 'W1', 'W2', 'W3'))}")
