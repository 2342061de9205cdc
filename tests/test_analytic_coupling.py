"""The polynomial joint coupling (MuJoCo's joint equality, a gripper's mimic): its rate
ratio against finite differences of its offset, and bad coefficients refused."""

from __future__ import annotations

import numpy as np
import pytest

from analytic.coupling import PolynomialCoupling
from analytic.errors import ParameterError

# Central difference of a quartic with step 1e-6 on offsets of order 1: truncation
# ~1e-12, round-off ~1e-10. Measured: at most 5.0e-10 over 20 seeded draws.
FD_TOL = 1e-8
STEP = 1e-6


def test_rate_is_the_derivative_of_the_follower() -> None:
    rng = np.random.default_rng(19)
    for _ in range(20):
        coupling = PolynomialCoupling(tuple(rng.uniform(-2, 2, size=5)))
        d = rng.uniform(-1, 1, size=8)
        fd = (coupling.follower(d + STEP) - coupling.follower(d - STEP)) / (2 * STEP)
        assert np.max(np.abs(coupling.rate(d) - fd)) <= FD_TOL


def test_mimic_moves_one_for_one() -> None:
    mimic = PolynomialCoupling((0.0, 1.0, 0.0, 0.0, 0.0))
    d = np.linspace(-1.0, 1.0, 5)
    assert np.array_equal(mimic.follower(d), d)
    assert np.array_equal(mimic.rate(d), np.ones(5))
    assert PolynomialCoupling((0.3,)).rate(0.5) == 0.0  # a joint held at an offset


@pytest.mark.parametrize(
    ("coefs", "match"),
    [((), "1 to 5 coefficients"), ((0.0,) * 6, "1 to 5 coefficients"), ((0.0, np.nan), "c1")],
)
def test_bad_coefficients_are_refused(coefs: tuple[float, ...], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        PolynomialCoupling(coefs)
