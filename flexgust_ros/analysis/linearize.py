"""Linearization about a trim: [A] x_dot + [B] x = [G] u, paper eq. (40).

[A] = dR/dx_dot is constant (the model's mass matrix), [B] = dR/dx at the trim and
[G] = -dR/du, all exact (complex-step).  The inputs u are the perturbations of every flap
deflection [rad], every motor's thrust [N] and a distributed load [N/m] on each aerodynamic strip
along its trim lift direction, through which the gust loads of eqs. (41)-(44) enter.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..model.layout import Layout
from ..model.system import AeroelasticModel
from .trim import TrimResult


@dataclass(frozen=True)
class LinearModel:
    """The linear descriptor system about a trim.

    Attributes
    ----------
    trim : TrimResult
    A, B : ndarray, shape (n_states, n_states)
        Mass and stiffness-like matrices of eq. (40); A is singular (algebraic rows).
    G : ndarray, shape (n_states, n_inputs)
        Input matrix for the inputs of ``model.inputs``.
    timings_s : dict
    """

    trim: TrimResult
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    timings_s: dict = field(default_factory=dict)

    @property
    def model(self) -> AeroelasticModel:
        return self.trim.model

    @property
    def states(self) -> Layout:
        return self.model.states

    @property
    def inputs(self) -> Layout:
        return self.model.inputs

    @property
    def n_states(self):
        return self.A.shape[0]

    def input_matrix(self, block):
        """Columns of G for one input block ('flap', 'thrust' or 'strip_load')."""
        return self.G[:, self.inputs.slices[block]]


def linearize(trim: TrimResult) -> LinearModel:
    """Linearize the model about ``trim`` (exact derivatives)."""
    m = trim.model
    t0 = time.perf_counter()
    A = m.mass_matrix()
    t1 = time.perf_counter()
    B = m.jacobian_x(trim.x, trim.u)
    t2 = time.perf_counter()
    G = -m.jacobian_u(trim.x, trim.u)
    t3 = time.perf_counter()
    return LinearModel(trim=trim, A=A, B=B, G=G,
                       timings_s={"mass_matrix": t1 - t0, "jacobian_x": t2 - t1, "jacobian_u": t3 - t2})
