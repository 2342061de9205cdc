"""The vector loop equations of a planar linkage in its joint coordinates, and their derivative.

For one loop (`analytic.linkage.graph.Loop`) of links L_0 .. L_{k-1}, joint J_m joining L_m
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
from analytic.linkage.graph import LinkageGraph, Prismatic


@dataclass(frozen=True)
class LoopEquations:
    """Residual and constraint Jacobian of every loop of `graph` (3 rows per loop). The
    loops' joints are laid end to end in flat arrays (one entry per joint of each loop)
    so that every loop is evaluated by the same few array operations."""

    graph: LinkageGraph
    values: FloatArray = field(init=False, repr=False, compare=False)
    _arr: dict[str, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        joints = self.graph.joints
        idx: list[int] = []
        sense: list[int] = []
        loop_id: list[int] = []
        d: list[FloatArray] = []
        u: list[tuple[float, float]] = []
        for n, loop in enumerate(self.graph.loops):
            p = np.array([joints[i].at for i in loop.joints], dtype=np.float64)
            d.append(p - np.roll(p, 1, axis=0))  # d_m = p_m - p_{m-1}
            idx += loop.joints
            sense += loop.sense
            loop_id += [n] * len(loop.joints)
            u += [
                j.direction if isinstance(j, Prismatic) else (0.0, 0.0)
                for j in (joints[i] for i in loop.joints)
            ]
        ids = np.array(loop_id)
        arr = {
            "idx": np.array(idx),
            "sense": np.array(sense, dtype=np.float64),
            "loop": ids,
            "revolute": np.array([not isinstance(joints[i], Prismatic) for i in idx]),
            "d": np.concatenate(d),
            "u": np.array(u, dtype=np.float64),
            "start": np.searchsorted(ids, np.arange(len(self.graph.loops))),
        }
        object.__setattr__(self, "_arr", arr)
        values = np.array([j.value for j in joints], dtype=np.float64)
        values.setflags(write=False)
        object.__setattr__(self, "values", values)

    @property
    def n_rows(self) -> int:
        return 3 * len(self.graph.loops)

    def evaluate(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(residual (..., 3 L), C = d residual / d q (..., 3 L, J)) at q (..., J) (module
        docstring): per loop the rows [x [m], y [m], angle [rad]]."""
        q = np.asarray(q, dtype=np.float64)
        batch = q.reshape(-1, q.shape[-1])
        res, jac = self._evaluate(batch)
        return res.reshape((*q.shape[:-1], -1)), jac.reshape((*q.shape[:-1], *jac.shape[1:]))

    def _evaluate(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """`evaluate` for q of shape (n, J)."""
        ar = self._arr
        idx, sense, rev, start, loop = (
            ar[k] for k in ("idx", "sense", "revolute", "start", "loop")
        )
        delta = sense * (q[:, idx] - self.values[idx])  # (n, K)
        turn = np.where(rev, delta, 0.0)
        excl = np.cumsum(turn, axis=1) - turn  # turns before each joint, loops end to end
        phi = excl - excl[:, start][:, loop]
        c, s = np.cos(phi), np.sin(phi)
        slide = np.where(rev, 0.0, delta)
        vx = ar["d"][:, 0] + slide * ar["u"][:, 0]
        vy = ar["d"][:, 1] + slide * ar["u"][:, 1]
        w = np.stack([c * vx - s * vy, s * vx + c * vy], axis=-1)  # (n, K, 2)
        total = np.add.reduceat(w, start, axis=1)  # (n, L, 2)
        angle = np.add.reduceat(turn, start, axis=1)  # (n, L)
        res = np.concatenate([total, angle[..., None]], axis=-1).reshape(len(q), -1)
        inclusive = np.cumsum(w, axis=1)
        before = inclusive[:, start] - w[:, start]
        after = total[:, loop] - (inclusive - before[:, loop])  # sum of w_n, n > m
        ux, uy = ar["u"][:, 0], ar["u"][:, 1]
        col_x = np.where(rev, -after[..., 1], c * ux - s * uy) * sense
        col_y = np.where(rev, after[..., 0], s * ux + c * uy) * sense
        jac = np.zeros((len(q), self.n_rows, len(self.values)))
        angle_col = np.broadcast_to(np.where(rev, sense, 0.0), col_x.shape)
        for row, col in ((0, col_x), (1, col_y), (2, angle_col)):
            np.add.at(jac.transpose(1, 2, 0), (3 * loop + row, idx), col.T)
        return res, jac

    def residual(self, q: FloatArray) -> FloatArray:
        """The loop-closure residual (3 L,): per loop [x [m], y [m], angle [rad]]."""
        return self.evaluate(q)[0]

    def jacobian(self, q: FloatArray) -> FloatArray:
        """C = d residual / d q, shape (3 L, J) (module docstring)."""
        return self.evaluate(q)[1]
