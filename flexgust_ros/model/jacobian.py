"""Exact sparse Jacobians by coloured complex-step differentiation.

The discretised equations are local: each row couples a few dozen unknowns (the two nodes of an
element, its inflow states, its flap).  Columns that never share a row are *structurally
orthogonal* and are perturbed together (Curtis-Powell-Reid colouring), so one Jacobian costs as
many residual evaluations as there are colours, at least the number of unknowns of the widest row.

Each evaluation perturbs by i*h (h = 1e-30): Im R(x + i h s) / h = J s to round-off, with no
subtractive cancellation, so the derivative is exact to machine precision (Squire & Trapp 1998).
All colours are evaluated in one batched call of the residual.
"""

from __future__ import annotations

import numpy as np

COMPLEX_STEP = 1e-30


def greedy_coloring(pattern):
    """Colour the columns of a boolean sparsity pattern so that no two columns of one colour share a row.

    Each column takes the smallest colour not used by a column sharing a row.  Two orders are tried,
    natural (which follows the banded element-by-element structure and reaches the lower bound, the
    widest row, for this model) and largest-first; the one with fewer colours wins.

    Returns
    -------
    colors : ndarray of int, shape (n_cols,)
    """
    pattern = np.asarray(pattern, dtype=bool)
    n_rows, n_cols = pattern.shape
    col_rows = [np.flatnonzero(pattern[:, j]) for j in range(n_cols)]
    row_cols = [np.flatnonzero(pattern[i]) for i in range(n_rows)]
    orders = (np.arange(n_cols), np.argsort([-len(r) for r in col_rows], kind="stable"))
    return min((_greedy(order, col_rows, row_cols, n_cols) for order in orders), key=lambda c: c.max(initial=-1))


def _greedy(order, col_rows, row_cols, n_cols):
    colors = np.full(n_cols, -1)
    for j in order:
        used = set()
        for i in col_rows[j]:
            c = colors[row_cols[i]]
            used.update(c[c >= 0].tolist())
        c = 0
        while c in used:
            c += 1
        colors[j] = c
    return colors


class ColoredJacobian:
    """Jacobian of a vector function with a known sparsity pattern.

    Parameters
    ----------
    pattern : ndarray of bool, shape (n_rows, n_cols)
        Superset of the structural non-zeros.
    """

    def __init__(self, pattern):
        self.pattern = np.asarray(pattern, dtype=bool)
        self.colors = greedy_coloring(self.pattern)
        self.n_colors = int(self.colors.max()) + 1 if self.colors.size else 0
        self.seeds = np.zeros((self.n_colors, self.pattern.shape[1]))
        self.seeds[self.colors, np.arange(self.pattern.shape[1])] = 1.0
        self.rows, self.cols = np.nonzero(self.pattern)
        self.row_width = int(self.pattern.sum(axis=1).max()) if self.pattern.size else 0

    def _scatter(self, compressed):
        J = np.zeros(self.pattern.shape)
        J[self.rows, self.cols] = compressed[self.colors[self.cols], self.rows]
        return J

    def evaluate(self, fun, x):
        """Dense J = df/dx at the real point ``x``; ``fun`` takes a batch (n_colors, n_cols), complex."""
        xb = x[None, :] + (1j * COMPLEX_STEP) * self.seeds
        return self._scatter(np.imag(fun(xb)) / COMPLEX_STEP)

    def evaluate_linear(self, fun, x0):
        """Dense J of a function that is affine in its argument (exact with unit real steps)."""
        f0 = fun(x0[None, :])
        return self._scatter(fun(x0[None, :] + self.seeds) - f0)
