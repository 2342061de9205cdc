"""The vector loop equations of a planar linkage in its joint coordinates, and their derivative.

For one loop (`analytic.linkage_graph.Loop`) of links L_0 .. L_{k-1}, joint J_m joining L_m
to L_{m+1} with sense sigma_m, p_m the centre of J_m at the known pose, and
d_m = p_m - p_{m-1} the vector across link L_m from the joint it is entered by to the
joint it is left by (at the known pose, in L_m's frame), the absolute angle of L_m in
L_0's frame is

    phi_0 = 0,   phi_{m+1} = phi_m + sigma_m dtheta_m   (revolute J_m; prismatic: phi_m),

with dtheta_m = q_m - value_m. Walking round the loop and back to the start:

    sum_m R(phi_m) d_m  +  sum_{m prismatic} sigma_m ds_m R(phi_m) u_m  = 0     (2 rows, [m])
    sum_{m revolute} sigma_m dtheta_m = 0                                       (1 row, [rad])

(u_m the sliding direction, ds_m = q_m - value_m). At the known pose every dtheta, ds is 0
and the first sum telescopes to 0. Differentiating with respect to time, with
w_m = R(phi_m) (d_m + sigma_m ds_m u_m) and perp(v) = v turned +90 deg:

    d/dt (position rows) = sum_{m revolute} sigma_m qdot_m perp(sum_{n > m} w_n)
                         + sum_{m prismatic} sigma_m qdot_m R(phi_m) u_m,
    d/dt (angle row)     = sum_{m revolute} sigma_m qdot_m,

i.e. C(q) qdot = 0 with C the (3 L) x J constraint Jacobian returned by `jacobian`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from analytic.chain import FloatArray
from analytic.linkage_graph import LinkageGraph, Prismatic


@dataclass(frozen=True)
class _LoopArrays:
    joints: np.ndarray  # (k,) joint indices
    sense: FloatArray  # (k,)
    revolute: np.ndarray  # (k,) bool
    d: FloatArray  # (k, 2) vectors across the links [m]
    u: FloatArray  # (k, 2) sliding directions (0 for a revolute)


def _perp(v: FloatArray) -> FloatArray:
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _rotate(phi: FloatArray, v: FloatArray) -> FloatArray:
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


@dataclass(frozen=True)
class LoopEquations:
    """Residual and constraint Jacobian of every loop of `graph` (3 rows per loop)."""

    graph: LinkageGraph
    _loops: tuple[_LoopArrays, ...] = field(init=False, repr=False, compare=False)
    values: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        joints = self.graph.joints
        arrays = []
        for loop in self.graph.loops:
            idx = np.asarray(loop.joints)
            p = np.array([joints[i].at for i in idx], dtype=np.float64)
            u = np.array(
                [j.direction if isinstance(j, Prismatic) else (0.0, 0.0) for j in
                 (joints[i] for i in idx)],
                dtype=np.float64,
            )
            revolute = np.array([not isinstance(joints[i], Prismatic) for i in idx])
            d = p - np.roll(p, 1, axis=0)  # d_m = p_m - p_{m-1}
            arrays.append(_LoopArrays(idx, np.asarray(loop.sense, float), revolute, d, u))
        object.__setattr__(self, "_loops", tuple(arrays))
        values = np.array([j.value for j in joints], dtype=np.float64)
        values.setflags(write=False)
        object.__setattr__(self, "values", values)

    @property
    def n_rows(self) -> int:
        return 3 * len(self._loops)

    def _terms(self, loop: _LoopArrays, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(phi, w): the links' angles phi_m (k,) and the walk's vectors w_m (k, 2)."""
        delta = q[loop.joints] - self.values[loop.joints]
        turn = np.where(loop.revolute, loop.sense * delta, 0.0)
        phi = np.concatenate([[0.0], np.cumsum(turn)[:-1]])
        slide = np.where(loop.revolute, 0.0, loop.sense * delta)
        w = _rotate(phi, loop.d + slide[:, None] * loop.u)
        return phi, w

    def residual(self, q: FloatArray) -> FloatArray:
        """The loop-closure residual (3 L,): per loop [x [m], y [m], angle [rad]]."""
        out = np.empty(self.n_rows)
        for n, loop in enumerate(self._loops):
            _, w = self._terms(loop, q)
            delta = q[loop.joints] - self.values[loop.joints]
            out[3 * n : 3 * n + 2] = w.sum(axis=0)
            out[3 * n + 2] = float(np.sum(np.where(loop.revolute, loop.sense * delta, 0.0)))
        return out

    def jacobian(self, q: FloatArray) -> FloatArray:
        """C = d residual / d q, shape (3 L, J) (module docstring)."""
        out = np.zeros((self.n_rows, len(self.values)))
        for n, loop in enumerate(self._loops):
            phi, w = self._terms(loop, q)
            after = np.cumsum(w[::-1], axis=0)[::-1] - w  # sum_{n > m} w_n
            slide_dir = _rotate(phi, loop.u)
            col = np.where(loop.revolute[:, None], _perp(after), slide_dir)
            col = col * loop.sense[:, None]
            for m, j in enumerate(loop.joints):  # a joint may appear in a loop only once
                out[3 * n : 3 * n + 2, j] += col[m]
                if loop.revolute[m]:
                    out[3 * n + 2, j] += loop.sense[m]
        return out
