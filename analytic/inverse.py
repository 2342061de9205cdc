"""The inverse problem of any chain: the input that puts its primary output at a given value.

Between two consecutive singular inputs the output is a strictly monotone function of the
input (J = d output / d input vanishes only at a J = 0 singularity, and J^-1 = 0 only at an
end of the input range or a dead centre, where the output turns), so on such an interval
the inverse exists and is unique. It is found for any chain of the `Chain` protocol, composed
ones included, from its forward displacement and its Jacobian: interpolation on a grid of
the interval, then Newton steps x <- x + (target - output(x)) / J(x), which converge
quadratically where J is bounded away from zero. The input rate then follows from the
velocity relation, x_dot = J^-1 theta_dot.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from analytic.chain import Chain, FloatArray
from analytic.errors import AssemblyError

# Grid on which the monotone output is tabulated before Newton refines the interpolation.
INVERSE_GRID = 1025

# Newton steps after interpolation: the interpolation error on a 1025-point grid is
# ~(range / 1024)^2 times the curvature, so two steps reach round-off; a third is margin.
NEWTON_STEPS = 3


def input_of_output(
    chain: Chain[Any], output: ArrayLike, *, branch: Any, interval: tuple[float, float]
) -> FloatArray:
    """Inputs x in `interval` (a piece of the input range with no singular input inside)
    whose primary output is `output` [the output's unit]. AssemblyError for an output the
    interval does not reach (naming the interval's output range)."""
    lo, hi = interval
    grid = np.linspace(lo, hi, INVERSE_GRID)
    table = chain.pose(grid, branch=branch)[chain.output_name]
    if table[-1] < table[0]:
        grid, table = grid[::-1], table[::-1]
    target = np.asarray(output, dtype=np.float64)
    slack = 1e-9 * max(1.0, float(np.max(np.abs(table))))
    if np.any(target < table[0] - slack) or np.any(target > table[-1] + slack):
        raise AssemblyError(
            f"{chain.output_name} outside [{table[0]:.9g}, {table[-1]:.9g}], what the "
            f"{chain.input_name} interval [{lo:.9g}, {hi:.9g}] reaches on branch {branch}"
        )
    x = np.interp(target, table, grid)
    for _ in range(NEWTON_STEPS):
        theta = chain.pose(x, branch=branch)[chain.output_name]
        ratio = chain.jacobian(x, branch=branch)[chain.output_name]
        x = np.clip(x + (target - theta) / ratio, lo, hi)
    return np.asarray(x, dtype=np.float64)
