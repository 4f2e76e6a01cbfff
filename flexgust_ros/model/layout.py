"""Named layouts of the state, equation and input vectors: the only place offsets live.

A :class:`Layout` is an ordered list of named blocks, each an array of a fixed shape stored
contiguously (row-major) in the flat vector.  ``layout.view(x, "M_r")`` returns the block as an
array of its shape (with any leading batch axes of ``x`` kept), and ``layout.labels`` names every
entry, so message layouts and rerun entity paths come from here rather than from hand-typed lists.

State of the aeroelastic model (paper Sec. II.C): per node n the internal force and moment on its
left and right sides ``F_l, F_r, M_l, M_r``, the velocities ``V, Omega`` and the gravity vector
``g`` (all measure numbers in the node frame), and per element the Peters inflow states
``lambda``.  Nodes and elements are numbered from 1 at the left tip in labels, as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import prod

import numpy as np

NODE_FIELDS = ("F_l", "F_r", "M_l", "M_r", "V", "Omega", "g")


@dataclass(frozen=True)
class Block:
    """A named block: ``shape`` entries with labels ``f"{name}[{i+1}].{j+1}"`` for a 2-D block."""

    name: str
    shape: tuple[int, ...]
    item_names: tuple[str, ...] | None = None  # optional names of the first axis' entries

    @property
    def size(self):
        return prod(self.shape)

    def labels(self):
        if len(self.shape) == 1:
            if self.item_names is not None:
                return tuple(self.item_names)
            return tuple(f"{self.name}[{i + 1}]" for i in range(self.shape[0]))
        n, m = self.shape
        return tuple(f"{self.name}[{i + 1}].{j + 1}" for i in range(n) for j in range(m))


@dataclass(frozen=True)
class Layout:
    """Ordered named blocks of a flat vector."""

    blocks: tuple[Block, ...]
    slices: dict = field(init=False, repr=False, compare=False)
    size: int = field(init=False)

    def __post_init__(self):
        slices, start = {}, 0
        for b in self.blocks:
            if b.name in slices:
                raise ValueError(f"duplicate block {b.name!r}")
            slices[b.name] = slice(start, start + b.size)
            start += b.size
        object.__setattr__(self, "slices", slices)
        object.__setattr__(self, "size", start)

    def block(self, name) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def view(self, x, name):
        """Block ``name`` of ``x`` (shape ``(..., size)``) reshaped to ``(..., *block.shape)``."""
        x = np.asarray(x) if not isinstance(x, np.ndarray) else x
        return x[..., self.slices[name]].reshape(x.shape[:-1] + self.block(name).shape)

    def index(self, name, *item):
        """Flat index of one entry, e.g. ``index("M_r", node, component)`` (0-based item)."""
        b = self.block(name)
        return self.slices[name].start + int(np.ravel_multi_index(item, b.shape))

    def indices(self, name):
        """Flat indices of a whole block, shaped like the block."""
        s = self.slices[name]
        return np.arange(s.start, s.stop).reshape(self.block(name).shape)

    @property
    def labels(self):
        return tuple(lbl for b in self.blocks for lbl in b.labels())

    def zeros(self, dtype=float):
        return np.zeros(self.size, dtype=dtype)

    def pack(self, dtype=float, **blocks):
        """A vector with the given blocks filled in (others zero)."""
        x = self.zeros(dtype)
        for name, value in blocks.items():
            x[self.slices[name]] = np.asarray(value, dtype=dtype).reshape(-1)
        return x


def state_layout(n_nodes, n_elements, n_inflow) -> Layout:
    """The aeroelastic state x of eq. (39)."""
    blocks = [Block(f, (n_nodes, 3)) for f in NODE_FIELDS]
    blocks.append(Block("lambda", (n_elements, n_inflow)))
    return Layout(tuple(blocks))


def equation_layout(n_nodes, n_elements, n_inflow) -> Layout:
    """The residual rows, in the order the model writes them.

    ``elem_*`` are eqs. (9)-(12) and the spatial gravity equation (20) of each element;
    ``node_F``/``node_M`` the jump conditions across each node (point masses, thrust, pods);
    ``tip_*`` the free-end conditions; ``gravity_ref`` eq. (21) at the reference node; ``inflow``
    eq. (36) of each element.
    """
    e3 = (n_elements, 3)
    return Layout((
        Block("elem_F", e3), Block("elem_M", e3), Block("elem_V", e3), Block("elem_Omega", e3),
        Block("elem_g", e3), Block("node_F", (n_nodes, 3)), Block("node_M", (n_nodes, 3)),
        Block("tip_left_F", (3,)), Block("tip_left_M", (3,)), Block("tip_right_F", (3,)),
        Block("tip_right_M", (3,)), Block("gravity_ref", (3,)), Block("inflow", (n_elements, n_inflow)),
    ))


def input_layout(surface_names, motor_names, n_elements) -> Layout:
    """The inputs u: flap deflections [rad], thrust per motor [N], distributed strip loads [N/m].

    The strip load of element e acts along the local lift direction of that strip (perpendicular to
    the relative wind in the section plane) at the aerodynamic centre; it is the input through which
    gust loads enter the linear model (paper eqs. 41-44).
    """
    return Layout((
        Block("flap", (len(surface_names),), tuple(surface_names)),
        Block("thrust", (len(motor_names),), tuple(motor_names)),
        Block("strip_load", (n_elements,)),
    ))
