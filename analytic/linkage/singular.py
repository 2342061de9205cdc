"""Singular configurations of a planar linkage, located along a path and classified.

With inputs x(t) = x_a + t v on a line of input space, the configurations whose inputs lie
on it form a curve: F(y, x(t)) = 0 in the unknowns (y, t), y the dependent coordinates, r
equations in r + 1 unknowns. The curve is traced by arc-length continuation (predictor
along its tangent T, the null vector of G = [A, B v]; corrector by Newton on F = 0 and
T . (z - z_pred) = 0), which stays well conditioned where A is singular. Two measures are
watched for sign changes between steps, each then bracketed and refined by bisection on
the arc length:

- det A (equivalently the tangent's t component, T_t = 0: the input turns back): an
  *output (forward) singularity*, J = -A^-1 B unbounded; for one input the lecture's
  J^-1 = 0, the chain at a dead centre or an end of its range (`INVERSE_ZERO`). Where det A
  changes sign but the input moves on, two assembly modes cross (a bifurcation, where G
  itself loses rank): reported as `INVERSE_ZERO` too, and the trace goes straight on;
- det K_out, K = adj(A) B (= det(A) dy/dx, smooth through det A = 0), restricted to the
  rows of chosen outputs, one per input: an *input (inverse) singularity*, the outputs'
  Jacobian rank-deficient; for one input the lecture's J = 0 (`JACOBIAN_ZERO`).

All quantities are scaled (slides by the linkage's size) so that the measures are unit-free.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from analytic.chain import FloatArray, SingularityKind
from analytic.errors import AssemblyError, ParameterError
from analytic.linkage.planar import NEWTON_TOL, PlanarLinkage

# Arc-length steps (scaled units: rad, or the linkage's size): first, largest, smallest.
# The largest keeps a bracket of a sign change short; the smallest, reached only by
# repeated corrector failure (a bifurcation or a cusp), ends the trace with an error.
STEP_INIT, STEP_MAX, STEP_MIN = 0.02, 0.1, 1e-10

# Tangents of consecutive points must agree to this cosine, else the step is halved: a
# sharper turn means the corrector may have jumped to another piece of the curve.
TANGENT_COS = 0.98

# Refinement on the arc length: until the bracket is below this (scaled units); the input
# there is then exact to round-off, a fold's input even to O(bracket^2).
BISECT_TOL = 1e-15
BISECT_STEPS = 80
CORRECTOR_ITERATIONS = 12


class LinkageSingularity(NamedTuple):
    """A singular configuration met along a path."""

    kind: SingularityKind
    inputs: FloatArray  # (M,) the inputs there
    q: FloatArray  # (J,) every joint coordinate there
    description: str


OUTPUT_SINGULAR = (
    "output singularity: A = dF/d(dependent) loses rank, the dependent rates are unbounded "
    "(J infinite, J^-1 = 0): the inputs cannot move across here (a dead centre, an end "
    "of the assembly range)"
)
BIFURCATION = (
    "output singularity where assembly modes cross (a bifurcation, e.g. a change-point "
    "four-bar with every link on one line): A loses rank while the input moves on; the "
    "trace keeps to the smooth continuation through it"
)
INPUT_SINGULAR = (
    "input singularity: the outputs' Jacobian loses rank (J = 0 for one input): the "
    "outputs lock whatever the input rates"
)


@dataclass
class Curve:
    """The configurations of `linkage` with inputs x_a + t v, in scaled unknowns z."""

    linkage: PlanarLinkage
    x_a: FloatArray
    v: FloatArray
    outputs: np.ndarray  # joint indices of the outputs (dependent joints), one per input
    base: FloatArray = field(init=False)  # a configuration, for the inputs' slots
    w: FloatArray = field(init=False)  # z = (y / w_y, t / w_t)

    def __post_init__(self) -> None:
        lk = self.linkage
        vs = self.v / lk.col_scale[lk.input_index]
        norm = float(np.linalg.norm(vs))
        if norm == 0.0:
            raise ParameterError("a path segment of zero length has no direction")
        self.w = np.append(lk.col_scale[lk.dependent], 1.0 / norm)
        self.base = lk.q0
        dep = {int(i): k for k, i in enumerate(lk.dependent)}
        missing = [lk.names[i] for i in self.outputs if int(i) not in dep]
        if missing or len(self.outputs) != lk.mobility:
            raise ParameterError(
                f"singularities need {lk.mobility} output joint(s) among the dependent "
                f"ones ({', '.join(lk.names[i] for i in lk.dependent)}); got "
                f"{', '.join(lk.names[i] for i in self.outputs) or 'none'}"
            )
        self._out_rows = [dep[int(i)] for i in self.outputs]

    def q(self, z: FloatArray) -> FloatArray:
        q = self.base.copy()
        q[self.linkage.dependent] = z[:-1] * self.w[:-1]
        q[self.linkage.input_index] = self.x_a + z[-1] * self.w[-1] * self.v
        return q

    def z(self, q: FloatArray) -> FloatArray:
        lk = self.linkage
        dx = q[lk.input_index] - self.x_a
        t = float(dx @ self.v / (self.v @ self.v))
        return np.append(q[lk.dependent], t) / self.w

    def t(self, z: FloatArray) -> float:
        return float(z[-1] * self.w[-1])

    def _f_g(self, z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(scaled residual (r,), G = dF/dz (r, r + 1), scaled B (r, M))."""
        lk, q = self.linkage, self.q(z)
        rs = lk.row_scale
        res_all, c_all = lk.equations.evaluate(q)
        res, c = res_all[lk.rows] / rs, c_all[lk.rows] / rs[:, None]
        a = c[:, lk.dependent] * self.w[:-1][None, :]
        b = c[:, lk.input_index]
        g = np.column_stack([a, (b @ self.v) * self.w[-1]])
        return res, g, b * lk.col_scale[lk.input_index][None, :]

    def tangent(self, z: FloatArray, ref: FloatArray | None) -> FloatArray:
        """Unit null vector of G at z, oriented along `ref` (else with t increasing)."""
        return self.state(z, ref)[0]

    def state(
        self, z: FloatArray, ref: FloatArray | None
    ) -> tuple[FloatArray, tuple[float, float]]:
        """(tangent, (det A, det K_out)) at z, from one evaluation of the loops: the
        tangent is the unit null vector of G oriented along `ref` (else t increasing);
        the measures are scaled (module docstring)."""
        _, g, b = self._f_g(z)
        t = np.linalg.svd(g)[2][-1]
        sign = np.sign(t @ ref) if ref is not None else np.sign(t[-1])
        t = t * (sign if sign != 0 else 1.0)
        u, s, vt = np.linalg.svd(g[:, :-1])  # A: w of a dependent coordinate is its scale
        det_sign = np.linalg.det(u) * np.linalg.det(vt)
        cof = np.array([np.prod(np.delete(s, i)) for i in range(len(s))])
        k = (det_sign * (vt.T * cof[None, :]) @ u.T) @ b  # adj(A) B
        return t, (float(det_sign * np.prod(s)), float(np.linalg.det(k[self._out_rows])))

    def correct(self, z_pred: FloatArray, normal: FloatArray) -> FloatArray | None:
        """The point of the curve on the hyperplane through z_pred normal to `normal`,
        by Newton; None if it does not converge."""
        z, polished = z_pred.copy(), False
        for _ in range(CORRECTOR_ITERATIONS):
            res, g, _ = self._f_g(z)
            ok = np.max(np.abs(res)) <= NEWTON_TOL
            if ok and polished:
                return z
            polished = ok
            lhs = np.vstack([g, normal])
            rhs = np.append(res, normal @ (z - z_pred))
            try:
                z = z - np.linalg.solve(lhs, rhs)
            except np.linalg.LinAlgError:
                return None
            if not np.all(np.isfinite(z)):
                return None
        return z if np.max(np.abs(self._f_g(z)[0])) <= NEWTON_TOL else None

    def measures(self, z: FloatArray) -> tuple[float, float]:
        """(det A, det K_out) at z, both scaled (module docstring)."""
        return self.state(z, None)[1]


class Trace(NamedTuple):
    """Points of a traced curve in order of travel, and the singularities met."""

    t: FloatArray  # (n,) the path parameter at each point
    q: FloatArray  # (n, J) the configurations
    singularities: tuple[tuple[float, LinkageSingularity], ...]  # (t, singularity)
    folded: bool  # the trace ended at an output singularity (the input turned back)


MAX_TRACE_STEPS = 200_000


def trace(curve: Curve, q_start: FloatArray, *, t_end: float | None, forward: bool = True) -> Trace:
    """Arc-length continuation of `curve` from q_start, t increasing (forward) or
    decreasing, until t reaches t_end (the last point put exactly there) or the input
    turns back at an output singularity (the last point is the fold). Every sign change of
    the two measures on the way is refined and reported."""
    z = curve.z(q_start)
    tan, meas = curve.state(z, None)
    tan = tan * (1.0 if forward else -1.0)
    ts, qs, found = [curve.t(z)], [curve.q(z)], []
    h = STEP_INIT
    for _ in range(MAX_TRACE_STEPS):
        new = curve.correct(z + h * tan, tan)
        new_tan, new_meas = curve.state(new, tan) if new is not None else (None, (0.0, 0.0))
        if new is None or new_tan is None or float(new_tan @ tan) < TANGENT_COS:
            h /= 2
            if h < STEP_MIN:
                raise AssemblyError(
                    f"the configuration curve cannot be followed past t = {curve.t(z):.9g} "
                    f"(inputs {curve.linkage._fmt(curve.q(z)[curve.linkage.input_index])}): "
                    f"the corrector fails however short the step (a bifurcation, where "
                    f"assembly modes cross); trace from a pose on either side of it"
                )
            continue
        fold = np.sign(new_tan[-1]) != np.sign(tan[-1])
        if not fold and np.sign(new_meas[0]) != np.sign(meas[0]) and meas[0] != 0.0:
            zb = _bisect(curve, z, tan, h, lambda zz, tt: curve.measures(zz)[0])
            found.append((curve.t(zb), _singularity(curve, zb, None)))
        elif not fold and np.sign(new_meas[1]) != np.sign(meas[1]) and meas[1] != 0.0:
            zi = _bisect(curve, z, tan, h, lambda zz, tt: curve.measures(zz)[1])
            found.append((curve.t(zi), _singularity(curve, zi, SingularityKind.JACOBIAN_ZERO)))
        if fold:
            zf = _bisect(curve, z, tan, h, lambda zz, tt: float(tt[-1]))
            found.append((curve.t(zf), _singularity(curve, zf, SingularityKind.INVERSE_ZERO)))
            ts.append(curve.t(zf))
            qs.append(curve.q(zf))
            return Trace(np.array(ts), np.array(qs), tuple(found), True)
        if t_end is not None and (curve.t(new) - t_end) * (1 if forward else -1) >= 0.0:
            x_end = curve.x_a + t_end * curve.v
            q_end = curve.linkage.solve(x_end, seed=_interpolate(curve, z, new, t_end))
            ts.append(t_end)
            qs.append(q_end)
            return Trace(np.array(ts), np.array(qs), tuple(found), False)
        z, tan, meas = new, new_tan, new_meas
        ts.append(curve.t(z))
        qs.append(curve.q(z))
        h = min(1.5 * h, STEP_MAX)
    raise AssemblyError(
        f"the configuration curve was not closed after {MAX_TRACE_STEPS} steps; the "
        f"input range is unbounded or far larger than the linkage"
    )


def _interpolate(curve: Curve, z0: FloatArray, z1: FloatArray, t: float) -> FloatArray:
    t0, t1 = curve.t(z0), curve.t(z1)
    f = (t - t0) / (t1 - t0) if t1 != t0 else 0.0
    return curve.q(z0 + f * (z1 - z0))


def _bisect(curve: Curve, z: FloatArray, tan: FloatArray, h: float, g) -> FloatArray:  # type: ignore[no-untyped-def]
    """The point between z and z + h tan (along the arc) where g(z, tangent) changes
    sign: regula falsi with the Illinois correction on the arc length (superlinear for a
    simple root, never leaving the bracket), each trial point corrected onto the curve."""

    def at(sigma: float) -> tuple[FloatArray, float]:
        zz = curve.correct(z + sigma * tan, tan)
        if zz is None:
            raise AssemblyError("the corrector failed while refining a singularity")
        return zz, float(g(zz, curve.tangent(zz, tan)))

    lo, hi = 0.0, h
    g_lo = float(g(z, tan))
    z_hi, g_hi = at(hi)
    best, side = z_hi, 0
    for _ in range(BISECT_STEPS):
        if hi - lo <= BISECT_TOL or g_lo == g_hi:
            break
        mid = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        best, g_mid = at(mid)
        if g_mid == 0.0:
            break
        if np.sign(g_mid) == np.sign(g_lo):
            lo, g_lo = mid, g_mid
            g_hi = g_hi / 2 if side == -1 else g_hi
            side = -1
        else:
            hi, g_hi = mid, g_mid
            g_lo = g_lo / 2 if side == 1 else g_lo
            side = 1
    return best


def _singularity(curve: Curve, z: FloatArray, kind: SingularityKind | None) -> LinkageSingularity:
    """The singularity at z; kind None for a bifurcation (det A = 0 without a fold)."""
    q = curve.q(z)
    text = {SingularityKind.INVERSE_ZERO: OUTPUT_SINGULAR, None: BIFURCATION}.get(
        kind, INPUT_SINGULAR
    )
    kind = SingularityKind.INVERSE_ZERO if kind is None else kind
    return LinkageSingularity(kind, q[curve.linkage.input_index].copy(), q, text)


def singularities_along(
    linkage: PlanarLinkage,
    path: ArrayLike,
    *,
    outputs: tuple[str, ...],
    seed: ArrayLike | None = None,
) -> tuple[LinkageSingularity, ...]:
    """The singular configurations met along the polyline `path` of inputs (n, M), in
    order, each located and classified (module docstring), for the Jacobian of the joints
    named in `outputs` (one per input, dependent joints). The linkage is continued from
    `seed` (default the known pose) to path[0]; the search stops at the first output
    singularity, past which the path cannot go on the seed's assembly mode."""
    pts = np.asarray(path, dtype=np.float64).reshape(-1, linkage.mobility)
    out_idx = np.array([linkage.graph.index(n) for n in outputs], dtype=int)
    q = linkage.follow(pts[:1], seed=seed)[0]
    found: list[LinkageSingularity] = []
    for a, b in itertools.pairwise(pts):
        curve = Curve(linkage, a, b - a, out_idx)
        tr = trace(curve, q, t_end=1.0)
        found += [s for _, s in tr.singularities]
        if tr.folded:
            break
        q = tr.q[-1]
    return tuple(found)
