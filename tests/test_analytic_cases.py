"""Seeded random geometries and configurations shared by the analytic tests (no tests here)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from analytic import CylinderCrank, FourBar, ParameterError, Series, SliderCrank

SEED = 20260  # one seed for every generator: failures reproduce

# Inputs are drawn this far (as a fraction of the input range) from every singular input:
# the finite difference of a ratio that grows like 1/sqrt(distance) needs the margin to
# keep its truncation error below FD_RTOL.
SINGULAR_MARGIN = 0.02


# Smallest series assembly range used, as a fraction of the first chain's input range.
MIN_SERIES_FRACTION = 0.1


def rng(salt: int) -> np.random.Generator:
    return np.random.default_rng([SEED, salt])


def cylinder_cranks(n: int, salt: int = 1) -> list[CylinderCrank]:
    g = rng(salt)
    out = []
    while len(out) < n:
        l1, l2 = g.uniform(0.2, 2.0, 2)
        e = g.uniform(-1.0, 1.0) * (l1 + l2) * 0.9
        if e == 0.0:
            continue
        out.append(CylinderCrank(float(l1), float(l2), float(e)))
    return out


def four_bars(n: int, salt: int = 2) -> list[FourBar]:
    g = rng(salt)
    out = []
    while len(out) < n:
        try:
            out.append(FourBar(*(float(v) for v in g.uniform(0.2, 2.0, 4))))
        except ParameterError:
            continue
    return out


def slider_cranks(n: int, salt: int = 3) -> list[SliderCrank]:
    g = rng(salt)
    out = []
    while len(out) < n:
        l2, l3 = g.uniform(0.2, 2.0, 2)
        e = g.uniform(-1.0, 1.0) * (l2 + l3) * 0.9
        out.append(SliderCrank(float(l2), float(l3), float(e)))
    return out


def excavators(n: int, salt: int = 4) -> list[Series]:
    g = rng(salt)
    out: list[Series] = []
    cranks = cylinder_cranks(4 * n, salt + 100)
    bars = four_bars(4 * n, salt + 200)
    for cc, fb in zip(cranks, bars, strict=True):
        try:
            ex = Series(cc, fb, float(g.uniform(-np.pi, np.pi)))
            widths = [np.subtract(*ex.input_range(branch=b)) for b in ex.branches()]
        except ParameterError:
            continue
        # keep series whose assembly range is a real interval on every branch, not a sliver
        # the four-bar allows near a dead centre (no room there for a finite difference)
        lo, hi = cc.input_range()
        if min(abs(w) for w in widths) < MIN_SERIES_FRACTION * (hi - lo):
            continue
        out.append(ex)
        if len(out) == n:
            break
    return out


def configurations(chain: Any, n: int, salt: int) -> Iterator[tuple[Any, np.ndarray]]:
    """(branch, inputs) pairs: n inputs per branch, uniform over the range, at least
    SINGULAR_MARGIN of the range away from the ends and from every singular input."""
    g = rng(salt)
    for b in chain.branches():
        try:
            lo, hi = (
                chain.input_range(branch=b) if isinstance(chain, Series) else chain.input_range()
            )
        except ParameterError:
            continue
        width = hi - lo
        x = g.uniform(lo + SINGULAR_MARGIN * width, hi - SINGULAR_MARGIN * width, 4 * n)
        for sing in chain.singularities(branch=b):
            x = x[np.abs(x - sing.input) > SINGULAR_MARGIN * width]
        if x.size:
            yield b, x[:n]
