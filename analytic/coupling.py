"""A polynomial coupling of two joints, as MuJoCo's joint equality writes it (a gripper's
mimic): the follower b moves with the leader a as

    q_b - q_b0 = c0 + c1 d + c2 d^2 + c3 d^3 + c4 d^4,   d = q_a - q_a0,

offsets from the initial pose (qpos0), and its time derivative gives the rate ratio

    q_b_dot / q_a_dot = c1 + 2 c2 d + 3 c3 d^2 + 4 c4 d^3.

Chains whose inputs are coupled so are one mechanism: the follower chain's joints move at
its own Jacobian times this ratio (and the ratio of the inputs' analytic units).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from analytic.chain import FloatArray, as_float_array, check_finite
from analytic.errors import ParameterError

MAX_DEGREE = 4  # MuJoCo's polycoef holds five coefficients


@dataclass(frozen=True)
class PolynomialCoupling:
    """q_b - q_b0 = sum_k coefs[k] d^k, d = q_a - q_a0 (module docstring)."""

    coefs: tuple[float, ...]

    def __post_init__(self) -> None:
        if not 1 <= len(self.coefs) <= MAX_DEGREE + 1:
            raise ParameterError(
                f"a polynomial coupling has 1 to {MAX_DEGREE + 1} coefficients (polycoef), "
                f"got {len(self.coefs)}"
            )
        check_finite(**{f"c{k}": float(c) for k, c in enumerate(self.coefs)})

    def follower(self, d: ArrayLike) -> FloatArray:
        """q_b - q_b0 at leader offsets d = q_a - q_a0, shape of d."""
        x = as_float_array(d, "d")
        return np.asarray(np.polynomial.polynomial.polyval(x, self.coefs), dtype=np.float64)

    def rate(self, d: ArrayLike) -> FloatArray:
        """dq_b / dq_a at leader offsets d, shape of d."""
        x = as_float_array(d, "d")
        slope = np.polynomial.polynomial.polyder(np.asarray(self.coefs, dtype=np.float64))
        return np.asarray(np.polynomial.polynomial.polyval(x, slope) + 0.0 * x, dtype=np.float64)
