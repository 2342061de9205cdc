"""A planar linkage of revolute and prismatic joints, solved from its loop equations.

Displacement: the loop equations (`analytic.linkage.loops`) F(q) = 0 in the joint
coordinates q, split into the inputs x (one per degree of freedom) and the dependent
coordinates y, are solved for y by Newton from a nearby configuration. Along an input path
the assembly mode is kept by continuation: small steps, each predicted from the velocity
solution and corrected by Newton (`follow`).

Velocity by the derivative method: the time derivative of the loop equations,

    C(q) qdot = A ydot + B xdot = 0,   A = dF/dy,  B = dF/dx,

gives ydot = -A^-1 B xdot, i.e. J = dq/dx = [I; -A^-1 B] (one column per input). For the
cylinder crank (lecture 26: cos theta2 = (l1^2 + l2^2 - s^2 - e^2) / (2 l1 l2), whose time
derivative is -sin theta2 theta2_dot = -s s_dot / (l1 l2)) this is the same relation, written
for the loop's joint coordinates instead of the cosine rule. A singular A is an output
(forward) singularity, where J is unbounded; where J restricted to chosen outputs loses rank
the outputs lock (input singularity; `analytic.linkage.singular`).

Rows of F that are dependent at the known pose (e.g. a loop's angle row when all its
joints are prismatic) are dropped, and the mobility is J - rank C at the known pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from analytic.chain import FloatArray
from analytic.errors import AssemblyError, ParameterError, SingularityError
from analytic.linkage.graph import LinkageGraph, Prismatic
from analytic.linkage.loops import LoopEquations

# Relative singular value (of the scaled constraint Jacobian) below which a row or a
# direction counts as dependent at the known pose: far above round-off (1e-16), far below
# any real mechanism's conditioning away from a singular configuration.
RANK_TOL = 1e-9

# Newton stops when every scaled residual (position rows / linkage size, angle rows [rad])
# is at or below this: the loop residual is then <= 1e-13 of the linkage's size, below the
# 1e-12 m the cross-checks ask of a metre-sized linkage.
NEWTON_TOL = 1e-13
NEWTON_ITERATIONS = 30

# Continuation: the largest predicted change of any dependent coordinate per step [rad, or
# the linkage's size for a slide], and the corrector's largest acceptable share of it
# (a larger correction means the predictor was poor: the step is halved, not taken).
MAX_STEP = 0.05
CORRECTOR_SHARE = 0.25
MIN_STEP_FRACTION = 1e-12


@dataclass(frozen=True)
class PlanarLinkage:
    """`graph` driven at the joints named in `inputs` (one per degree of freedom)."""

    graph: LinkageGraph
    inputs: tuple[str, ...]
    equations: LoopEquations = field(init=False, repr=False, compare=False)
    rows: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "equations", LoopEquations(self.graph))
        idx = [self.graph.index(n) for n in self.inputs]
        if len(set(idx)) != len(idx):
            raise ParameterError(f"inputs must be distinct joints, got {self.inputs!r}")
        rows = self._independent_rows()
        object.__setattr__(self, "rows", rows)
        mobility = len(self.graph.joints) - len(rows)
        if mobility != len(idx):
            raise ParameterError(
                f"the linkage has mobility {mobility} at the known pose (Gruebler count "
                f"{self.graph.gruebler_mobility()}), so it needs {mobility} input joint(s); "
                f"got {len(idx)}: {', '.join(self.inputs) or 'none'}"
            )
        a = self._scaled(self.q0)[:, self.dependent]
        if np.linalg.svd(a, compute_uv=False)[-1] <= RANK_TOL * max(1.0, np.abs(a).max()):
            raise ParameterError(
                f"inputs {', '.join(self.inputs)} do not drive the linkage at the known pose "
                f"(the dependent joints' constraint matrix is singular there); choose other "
                f"input joints or a known pose away from a singular configuration"
            )

    # --- coordinates and scales ---------------------------------------------------

    @property
    def q0(self) -> FloatArray:
        """Joint coordinates at the known pose (the joints' `value`s), shape (J,)."""
        return np.array(self.equations.values)

    @property
    def names(self) -> tuple[str, ...]:
        return self.graph.joint_names()

    @cached_property
    def input_index(self) -> np.ndarray:
        return np.array([self.graph.index(n) for n in self.inputs], dtype=int)

    @cached_property
    def dependent(self) -> np.ndarray:
        """Indices of the dependent joint coordinates, in joint order."""
        inputs = set(self.input_index.tolist())
        return np.array([i for i in range(len(self.names)) if i not in inputs], dtype=int)

    @property
    def mobility(self) -> int:
        return len(self.inputs)

    @cached_property
    def size(self) -> float:
        """Length scale of the linkage [m]: the largest distance of two joint centres."""
        return _size(self.graph)

    @cached_property
    def col_scale(self) -> FloatArray:
        """Per joint: 1 for a hinge [rad], the linkage's size for a slide [m]."""
        return np.array([self.size if isinstance(j, Prismatic) else 1.0 for j in self.graph.joints])

    def _row_scale(self, rows: np.ndarray) -> FloatArray:
        return np.where(rows % 3 == 2, 1.0, self.size)

    @cached_property
    def row_scale(self) -> FloatArray:
        """Per selected row: the linkage's size for a position row [m], 1 for an angle row."""
        return self._row_scale(self.rows)

    def _scaled(self, q: FloatArray) -> FloatArray:
        """The selected rows of C, scaled to O(1): position rows / size, slides * size."""
        c = self.equations.jacobian(q)[self.rows]
        return np.asarray(c * self.col_scale[None, :] / self.row_scale[:, None], dtype=np.float64)

    def _independent_rows(self) -> np.ndarray:
        return independent_rows(self.graph)

    def residual(self, q: ArrayLike) -> FloatArray:
        """Every loop's residual at q, shape (3 L,): [x [m], y [m], angle [rad]] per loop."""
        return self.equations.residual(np.asarray(q, dtype=np.float64))

    def coordinates(self, q: ArrayLike) -> dict[str, FloatArray]:
        """q by joint name (the last axis of q is the joint axis)."""
        arr = np.asarray(q, dtype=np.float64)
        return {n: arr[..., i] for i, n in enumerate(self.names)}

    # --- displacement ---------------------------------------------------------------

    def _converged(self, res: FloatArray) -> bool:
        return bool(np.max(np.abs(res / self.row_scale)) <= NEWTON_TOL)

    def solve(
        self, x: ArrayLike, *, seed: ArrayLike | None = None, iterations: int = NEWTON_ITERATIONS
    ) -> FloatArray:
        """Joint coordinates (J,) with the inputs at x (M,), by Newton on the dependent
        coordinates from `seed` (default the known pose): the nearest solution, which is
        the seed's assembly mode only if the seed is near; use `follow` along a path.
        AssemblyError when Newton does not converge (x outside the assembly range, or
        the seed too far); SingularityError at a singular A."""
        q = self.q0 if seed is None else np.array(seed, dtype=np.float64)
        q[self.input_index] = np.atleast_1d(np.asarray(x, dtype=np.float64))
        dep, polished = self.dependent, False
        for _ in range(iterations):
            res, c = self.equations.evaluate(q)
            res, ok = res[self.rows], self._converged(res[self.rows])
            if ok and polished:
                return q
            polished = ok  # one more step once converged: the error falls to round-off
            try:
                q[dep] -= np.linalg.solve(c[self.rows][:, dep], res)
            except np.linalg.LinAlgError as err:
                raise SingularityError(
                    f"Newton met a singular configuration (A = dF/d(dependent) singular) "
                    f"solving for inputs {self._fmt(x)}; start from a pose off the singularity"
                ) from err
            if not np.all(np.isfinite(q)):
                break
        if np.all(np.isfinite(q)) and self._converged(self.equations.residual(q)[self.rows]):
            return q
        raise AssemblyError(
            f"the loops do not close for inputs {self._fmt(x)}: Newton did not converge in "
            f"{iterations} iterations (the inputs are outside the assembly range, or too far "
            f"from the seed pose); keep the inputs within the range or use follow()"
        )

    def solve_batch(
        self, x: FloatArray, seeds: FloatArray, *, iterations: int = NEWTON_ITERATIONS
    ) -> tuple[FloatArray, np.ndarray]:
        """`solve` for n configurations at once: inputs x (n, M) from seeds (n, J); returns
        (q (n, J), converged (n,) bool) instead of raising, so that the caller can retry
        the few that did not converge another way."""
        q = np.array(seeds, dtype=np.float64)
        q[:, self.input_index] = x
        dep = self.dependent
        done = np.zeros(len(q), dtype=bool)
        polished = np.zeros(len(q), dtype=bool)
        for _ in range(iterations):
            active = ~done
            if not active.any():
                break
            res, c = self.equations.evaluate(q[active])
            res = res[:, self.rows]
            ok = np.max(np.abs(res / self.row_scale), axis=1) <= NEWTON_TOL
            idx = np.flatnonzero(active)
            done[idx[ok & polished[idx]]] = True
            polished[idx] = ok
            a = c[:, self.rows][:, :, dep]
            singular = np.linalg.cond(a) > 1e15
            step = np.zeros_like(res)
            good = ~singular
            step[good] = np.linalg.solve(a[good], res[good][..., None])[..., 0]
            upd = q[idx]
            upd[:, dep] -= step
            upd[singular] = np.nan
            keep = ~done[idx]
            q[idx[keep]] = upd[keep]
            done[idx[~np.all(np.isfinite(upd), axis=1)]] = True
        res = self.equations.evaluate(q)[0][:, self.rows]
        finite = np.all(np.isfinite(q), axis=1)
        ok = finite & (
            np.max(np.abs(np.where(finite[:, None], res, np.inf) / self.row_scale), axis=1)
            <= NEWTON_TOL
        )
        return q, ok

    def jacobian_batch(self, q: FloatArray) -> FloatArray:
        """`jacobian` for n configurations at once: (n, J, M); SingularityError if A is
        singular at any of them."""
        c = self.equations.evaluate(q)[1][:, self.rows]
        a, b = c[:, :, self.dependent], c[:, :, self.input_index]
        out = np.zeros((len(q), len(self.names), self.mobility))
        out[:, self.input_index] = np.eye(self.mobility)
        try:
            out[:, self.dependent] = -np.linalg.solve(a, b)
        except np.linalg.LinAlgError as err:
            raise SingularityError(
                "J is unbounded at one of the configurations: A = dF/d(dependent) is "
                "singular there (an output singularity); evaluate off it"
            ) from err
        if not np.all(np.isfinite(out)):
            raise SingularityError("J is unbounded here: A = dF/d(dependent) is singular")
        return out

    def det_a_batch(self, q: FloatArray) -> FloatArray:
        """`det_a` for n configurations (n,)."""
        c = self.equations.evaluate(q)[1][:, self.rows]
        c = c * self.col_scale[None, None, :] / self.row_scale[None, :, None]
        return np.asarray(np.linalg.det(c[:, :, self.dependent]), dtype=np.float64)

    def _fmt(self, x: ArrayLike) -> str:
        vals = np.atleast_1d(np.asarray(x, dtype=np.float64))
        return ", ".join(f"{n} = {v:.9g}" for n, v in zip(self.inputs, vals, strict=False))

    # --- velocity -------------------------------------------------------------------

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """J = dq/dx, shape (J, M): the derivative method (module docstring), rows of the
        inputs the identity. SingularityError where A is singular (J unbounded)."""
        q = np.asarray(q, dtype=np.float64)
        c = self.equations.jacobian(q)[self.rows]
        a, b = c[:, self.dependent], c[:, self.input_index]
        out = np.zeros((len(self.names), self.mobility))
        out[self.input_index] = np.eye(self.mobility)
        try:
            out[self.dependent] = -np.linalg.solve(a, b)
        except np.linalg.LinAlgError as err:
            raise SingularityError(
                "J is unbounded here: A = dF/d(dependent) is singular (an output singularity: "
                "an end of the assembly range or a dead centre); evaluate off it"
            ) from err
        if not np.all(np.isfinite(out)):
            raise SingularityError("J is unbounded here: A = dF/d(dependent) is singular")
        return out

    # --- continuation ---------------------------------------------------------------

    def follow(self, path: ArrayLike, *, seed: ArrayLike | None = None) -> FloatArray:
        """Joint coordinates along the input path, shape (n, J), path (n, M) (or (n,) for
        one input): continued from `seed` (default the known pose) through its own inputs
        to path[0] and on, keeping its assembly mode. Each step is predicted from J and
        corrected by Newton; SingularityError where the path runs into or across an
        output singularity (det A = 0: an end of the assembly range), AssemblyError where
        Newton fails."""
        pts = np.asarray(path, dtype=np.float64).reshape(-1, self.mobility)
        q = self.q0 if seed is None else self.solve(np.asarray(seed)[self.input_index], seed=seed)
        out = np.empty((len(pts), len(self.names)))
        for k, target in enumerate(pts):
            q = self._advance(q, target)
            out[k] = q
        return out

    def det_a(self, q: FloatArray) -> float:
        """det of the scaled A at q: its sign marks the side of an output singularity."""
        return float(np.linalg.det(self._scaled(q)[:, self.dependent]))

    def _advance(self, q: FloatArray, target: FloatArray) -> FloatArray:
        """Continuation from q to inputs `target` (see `follow`)."""
        limit, sign = 1.0, np.sign(self.det_a(q))
        while True:
            x = q[self.input_index]
            dx = target - x
            try:
                dq = self.jacobian(q) @ dx
            except SingularityError as err:
                raise self._stuck(x, target) from err
            size = float(np.max(np.abs(dq / self.col_scale)))
            step = min(1.0, limit, MAX_STEP / size if size > 0 else 1.0)
            pred = q + step * dq
            try:
                new = self.solve(pred[self.input_index], seed=pred, iterations=8)
                moved = float(np.max(np.abs((new - pred) / self.col_scale)))
                good = (
                    moved <= CORRECTOR_SHARE * max(step * size, 1e-8)
                    and np.sign(self.det_a(new)) == sign
                )
            except (AssemblyError, SingularityError):
                good = False
            if not good:
                limit = step / 2
                if limit < MIN_STEP_FRACTION:
                    raise self._stuck(x, target)
                continue
            if step == 1.0:
                new[self.input_index] = target
                return new
            q, limit = new, min(1.0, 2 * limit)

    def _stuck(self, x: FloatArray, target: FloatArray) -> SingularityError:
        return SingularityError(
            f"the input path cannot be followed past {self._fmt(x)} towards "
            f"{self._fmt(target)}: an output singularity (det A = 0: an end of the assembly "
            f"range, or a configuration where assembly modes meet) lies in between; keep "
            f"the path within the assembly range on one side of it"
        )

    # --- drawing --------------------------------------------------------------------

    def link_transforms(self, q: ArrayLike) -> dict[str, tuple[float, FloatArray]]:
        """Each link's displacement from the known pose: (rotation angle [rad], translation
        (2,) [m]) such that a point p of the link (known-pose coordinates) is at
        R(angle) p + translation. Composed along the spanning tree from the ground."""
        q = np.asarray(q, dtype=np.float64)
        values = self.equations.values
        out: dict[str, tuple[float, FloatArray]] = {self.graph.ground: (0.0, np.zeros(2))}
        for link, edge in self.graph.tree.items():  # breadth-first: parents come first
            angle, shift = out[edge.parent]
            joint = self.graph.joints[edge.joint]
            delta = edge.sense * (q[edge.joint] - values[edge.joint])
            rot, at = _rotation(angle), np.array(joint.at)
            if isinstance(joint, Prismatic):  # p -> p + delta u, u the same in both links
                out[link] = (angle, shift + delta * rot @ np.array(joint.direction))
            else:  # p -> R(delta) (p - c) + c about the centre c, then the parent's motion
                out[link] = (angle + delta, shift + rot @ (at - _rotation(delta) @ at))
        return out

    def link_angles(self, q: ArrayLike) -> dict[str, float]:
        """Each link's rotation from its known-pose orientation [rad] (ground 0)."""
        return {k: v[0] for k, v in self.link_transforms(q).items()}

    def points(self, q: ArrayLike) -> dict[str, FloatArray]:
        """Each joint's centre at q [m], shape (2,): a hinge's centre, and for a slide the
        point `at` carried by its second link."""
        tf = self.link_transforms(q)
        out = {}
        for joint in self.graph.joints:
            angle, shift = tf[joint.links[1]]
            out[joint.name] = _rotation(angle) @ np.array(joint.at) + shift
        return out


def _size(graph: LinkageGraph) -> float:
    p = np.array([j.at for j in graph.joints])
    return float(max(np.max(np.hypot(*(p[:, None, :] - p[None, :, :]).T)), 1e-300))


def independent_rows(graph: LinkageGraph) -> np.ndarray:
    """Indices of a maximal set of independent rows of the loop equations' Jacobian at the
    known pose (scaled: position rows by the linkage's size, slides times it)."""
    equations = LoopEquations(graph)
    c = equations.jacobian(np.array(equations.values))
    size = _size(graph)
    all_rows = np.arange(c.shape[0])
    cols = np.array([size if isinstance(j, Prismatic) else 1.0 for j in graph.joints])
    c = c * cols[None, :] / np.where(all_rows % 3 == 2, 1.0, size)[:, None]
    keep: list[int] = []
    for i in all_rows:
        trial = c[np.array([*keep, i], dtype=int)]
        s = np.linalg.svd(trial, compute_uv=False)
        if s[-1] > RANK_TOL * max(1.0, s[0]):
            keep.append(int(i))
    return np.array(keep, dtype=int)


def mobility(graph: LinkageGraph) -> int:
    """Degrees of freedom of `graph` at its known pose: joints minus the rank of the loop
    equations' Jacobian (Gruebler's count corrected for special geometry)."""
    return len(graph.joints) - len(independent_rows(graph))


def _rotation(angle: float) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])
