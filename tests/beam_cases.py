"""Structural test cases: the wing's beam alone (no aerodynamics, no gravity), clamped or free.

Shared by the beam verification tests.  The clamped case replaces the free-end conditions of the
left tip by V = Omega = 0 there; tip loads are follower loads at the right tip node.
"""

import dataclasses

import numpy as np
import scipy.linalg

from flexgust_ros.config import Panel, load_aircraft
from flexgust_ros.model.system import AeroelasticModel


def straight_beam_aircraft(n_elements=30):
    """The paper's wing section on a straight 240 ft beam, massless pods, one motor at midspan."""
    a = load_aircraft()
    half = 0.5 * a.structure.beam_length_m
    pods = tuple(dataclasses.replace(p, mass_kg=0.0, lift_slope_per_rad=0.0, drag_coefficient=0.0)
                 for p in a.pods if p.name == "center_pod")
    structure = dataclasses.replace(a.structure, half_wing_panels=(Panel(half, 0.0),), n_elements=n_elements)
    motors = tuple(m for m in a.motors if m.beam_station_m == 0.0)
    surfaces = (dataclasses.replace(a.control_surfaces[0], from_station_m=-half, to_station_m=half),)
    return dataclasses.replace(a, structure=structure, pods=pods, motors=motors, control_surfaces=surfaces)


class BeamOnly(AeroelasticModel):
    """The beam with aerodynamics and gravity switched off (inflow states decay trivially)."""

    def __init__(self, aircraft, clamped=False, tip_force=(0.0, 0.0, 0.0), tip_moment=(0.0, 0.0, 0.0)):
        super().__init__(aircraft)
        self.g0 = 0.0
        self.clamped = clamped
        self.tip_force = np.asarray(tip_force, float)
        self.tip_moment = np.asarray(tip_moment, float)

    def _airloads(self, Vbar, Wbar, Vdbar, Wdbar, lam, lamd, u):
        z = np.zeros(np.broadcast_shapes(Vbar.shape, Vdbar.shape), dtype=np.result_type(Vbar, Vdbar, lam, lamd))
        return z, z, lamd + lam

    def residual(self, xdot, x, u):
        r = super().residual(xdot, x, u)
        eq, st = self.equations, self.states
        if self.clamped:
            r[..., eq.slices["tip_left_F"]] = st.view(x, "V")[..., 0, :]
            r[..., eq.slices["tip_left_M"]] = st.view(x, "Omega")[..., 0, :]
        # with no gravity the g vector is a dummy: pin its direction instead of its kinematics
        g_ref = st.view(x, "g")[..., self.geometry.reference_node, :]
        r[..., eq.indices("gravity_ref")[:2]] = g_ref[..., :2]
        r[..., eq.indices("node_F")[-1]] -= self.tip_force
        r[..., eq.indices("node_M")[-1]] -= self.tip_moment
        return r


def rest_state(model):
    x = model.states.zeros()
    x[model.states.slices["g"]] = np.tile([0.0, 0.0, -1.0], model.geometry.n_nodes)
    return x


def solve_static(model, x0=None, tol=1e-10, max_iter=30):
    """Newton on R(0, x, 0) = 0."""
    u = model.inputs.zeros()
    xd = model.states.zeros()
    x = rest_state(model) if x0 is None else x0.copy()
    for _ in range(max_iter):
        r = model.residual(xd, x, u)
        if np.max(np.abs(r)) < tol:
            return x
        x = x - np.linalg.solve(model.jacobian_x(x, u), r)
    raise AssertionError(f"static solve did not converge: |r| = {np.max(np.abs(r)):.3g}")


def frequencies(model, x=None):
    """[rad/s] natural frequencies (|Im lambda| of the finite eigenvalues, upper half-plane)."""
    x = rest_state(model) if x is None else x
    A = model.mass_matrix()
    B = model.jacobian_x(x, model.inputs.zeros())
    w = scipy.linalg.eigvals(-B, A, homogeneous_eigvals=True)
    alpha, beta = w
    fin = np.abs(beta) > 1e-12 * np.abs(alpha)
    lam = alpha[fin] / beta[fin]
    return np.sort(lam.imag[lam.imag > 1e-6])
