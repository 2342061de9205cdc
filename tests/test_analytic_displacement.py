"""Displacement: round trips, loop closure, and singularities where the closed form says."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from test_analytic_cases import (
    configurations,
    cylinder_cranks,
    excavators,
    four_bars,
    rng,
    slider_cranks,
)

from analytic import (
    AssemblyError,
    CylinderCrank,
    FourBar,
    GrashofClass,
    Series,
    SingularityError,
    SingularityKind,
    SliderCrank,
)

# Round trips and loop closure: closed forms composed with their inverses, exact up to
# round-off. Measured worst: 6.8e-15 (cylinder crank theta2 -> s -> theta2), 1.2e-14 rad
# (slider theta2 -> x -> theta2), 1.2e-15 m (four-bar loop closure); the brief's bound is 1e-12.
ROUND_TRIP_TOL = 1e-12

# A ratio evaluated at a computed J = 0 configuration: the numerator is a sine of an angle
# difference that vanishes to round-off; measured worst 1.6e-15.
ZERO_RATIO_TOL = 1e-12

# A pose this far (relative to the input range) past a range's end must fail to assemble:
# pose() takes 1e-12 of the range past an end as round-off and refuses 1e-10 (measured on
# the series below).
RANGE_EDGE = 1e-9

# Locating a rocker's / crank's extreme on a grid of GRID points over the range: the grid
# spacing (range / GRID), with a factor 2 for the argmax's side.
GRID = 20001

# "Near" a singularity: this fraction of the range from it.
NEAR = 1e-6


def _wrap(a: Any) -> Any:
    return np.mod(np.asarray(a) + np.pi, 2 * np.pi) - np.pi


# --- round trips -------------------------------------------------------------------


@pytest.mark.parametrize("cc", cylinder_cranks(10), ids=lambda c: f"e={c.e:+.3f}")
def test_cylinder_crank_theta2_to_s_to_theta2(cc: CylinderCrank) -> None:
    for branch, s in configurations(cc, 50, salt=31):
        t = cc.theta2(s, branch=branch)
        np.testing.assert_allclose(cc.throw(t), s, rtol=0, atol=ROUND_TRIP_TOL)
        np.testing.assert_allclose(
            cc.theta2(cc.throw(t), branch=branch), t, rtol=0, atol=ROUND_TRIP_TOL
        )
        assert np.all(np.sign(t) == branch)


@pytest.mark.parametrize("fb", four_bars(10), ids=lambda c: c.grashof().value)
def test_four_bar_points_close_the_loop_and_reproduce_the_angles(fb: FourBar) -> None:
    for branch, t in configurations(fb, 50, salt=32):
        pose, pts = fb.pose(t, branch=branch), fb.points(t, branch=branch)
        ab, o4b = pts["B"] - pts["A"], pts["B"] - pts["O4"]
        np.testing.assert_allclose(np.linalg.norm(ab, axis=-1), fb.l3, atol=ROUND_TRIP_TOL)
        np.testing.assert_allclose(np.linalg.norm(o4b, axis=-1), fb.l4, atol=ROUND_TRIP_TOL)
        t3 = np.arctan2(ab[..., 1], ab[..., 0])
        np.testing.assert_allclose(_wrap(t3 - pose["theta3"]), 0, atol=ROUND_TRIP_TOL)
        # branch convention: sign(sin(theta4 - theta3))
        assert np.all(np.sign(np.sin(pose["theta4"] - pose["theta3"])) == branch)
        # the other branch is the mirror image in the ground line (where -theta2 is in the
        # modelled range: not for two disjoint intervals, of which one is modelled)
        lo, hi = fb.input_range()
        if lo > 0 and hi <= np.pi:
            continue
        mirror = fb.pose(-t, branch=-branch)
        np.testing.assert_allclose(_wrap(mirror["theta4"] + pose["theta4"]), 0, atol=1e-12)


@pytest.mark.parametrize("fb", four_bars(10), ids=lambda c: c.grashof().value)
def test_four_bar_theta2_recovered_from_the_rocker_pin(fb: FourBar) -> None:
    """theta2 -> B -> theta2: the crank tip is where the circles about O2 (l2) and B (l3)
    meet, on the side given by the branch; its angle must be the theta2 we started from."""
    for branch, t in configurations(fb, 50, salt=33):
        b = fb.points(t, branch=branch)["B"]
        d2 = np.sum(b**2, axis=-1)
        k1 = fb.l2**2 - fb.l3**2 + d2
        k2 = np.sqrt(np.maximum(4 * fb.l2**2 * d2 - k1**2, 0.0))
        n = np.stack([-b[..., 1], b[..., 0]], axis=-1)
        cands = [k1[..., None] * b + s * k2[..., None] * n for s in (1.0, -1.0)]
        err = np.minimum(*(np.abs(_wrap(np.arctan2(c[..., 1], c[..., 0]) - t)) for c in cands))
        assert np.max(err) <= 1e-9  # one of two roots; sqrt near tangency costs digits


@pytest.mark.parametrize("sc", slider_cranks(12), ids=lambda c: f"e={c.e:+.2f}")
def test_slider_crank_theta2_to_x_to_theta2(sc: SliderCrank) -> None:
    for branch, x in configurations(sc, 50, salt=34):
        t = sc.theta2(x, branch=branch)
        x2 = sc.x_from_theta2(t, branch=branch)
        np.testing.assert_allclose(_wrap(sc.theta2(x2, branch=branch) - t), 0, atol=ROUND_TRIP_TOL)
        unique = sc.l3 > sc.l2 + abs(sc.e)
        rod_forward = np.cos(sc.pose(x, branch=branch)["theta3"]) > 0
        # where x_from_theta2 is the inverse of theta2 (its docstring): back to x exactly
        keep = np.ones_like(x, bool) if unique else rod_forward
        np.testing.assert_allclose(x2[keep], x[keep], rtol=0, atol=ROUND_TRIP_TOL)
        pts = sc.points(x, branch=branch)
        np.testing.assert_allclose(
            np.linalg.norm(pts["B"] - pts["A"], axis=-1), sc.l3, atol=ROUND_TRIP_TOL
        )


@pytest.mark.parametrize("ex", excavators(4, salt=41), ids=lambda c: f"alpha={c.alpha:+.2f}")
def test_series_points_are_the_second_chain_turned_about_the_pivot(ex: Series) -> None:
    for branch, s in configurations(ex, 20, salt=35):
        pts = ex.points(s, branch=branch)
        np.testing.assert_allclose(pts["out.O2"], pts["R"], atol=ROUND_TRIP_TOL)
        arm = pts["out.O4"] - pts["R"]
        np.testing.assert_allclose(
            np.arctan2(arm[..., 1], arm[..., 0]), _wrap(ex.alpha), atol=ROUND_TRIP_TOL
        )
        guide = pts["out.A"] - pts["R"]  # the four-bar crank lies along the guide link RQ
        rq = pts["Q"] - pts["R"]
        cross = guide[..., 0] * rq[..., 1] - guide[..., 1] * rq[..., 0]
        np.testing.assert_allclose(cross, 0, atol=ROUND_TRIP_TOL)
        pose = ex.pose(s, branch=branch)
        np.testing.assert_allclose(pose["out.theta2"], pose["theta2"] - ex.alpha)


# --- singularities -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("cc", "kinds"),
    [
        (CylinderCrank(1.0, 0.8, 0.5), ["J = 0", "J^-1 = 0"]),  # |e| > |l1 - l2|: s_min = 0
        (CylinderCrank(1.0, 0.8, -0.5), ["J = 0", "J^-1 = 0"]),
        (CylinderCrank(1.0, 0.4, 0.2), ["J^-1 = 0", "J^-1 = 0"]),  # |e| < |l1 - l2|
    ],
    ids=["e>|l1-l2|", "e<-|l1-l2|", "e<|l1-l2|"],
)
@pytest.mark.parametrize("branch", [1, -1])
def test_cylinder_crank_singularities(cc: CylinderCrank, kinds: list[str], branch: int) -> None:
    sings = cc.singularities(branch=branch)
    assert [s.kind.value for s in sings] == kinds
    lo, hi = cc.input_range()
    for sing in sings:
        near = sing.input + (NEAR if sing.input == lo else -NEAR) * (hi - lo)
        if sing.kind is SingularityKind.JACOBIAN_ZERO:
            assert sing.input == 0.0 == lo
            assert cc.J(0.0, branch=branch) == 0.0
            with pytest.raises(SingularityError, match="J\\^-1 = ds/d theta2 is infinite"):
                cc.J_inv(0.0, branch=branch)
            assert np.isfinite(cc.J_inv(near, branch=branch))
            assert abs(cc.J_inv(near, branch=branch)) > 1e2
        else:
            assert sing.input in (lo, hi)
            np.testing.assert_allclose(np.sin(sing.output), 0.0, atol=1e-15)
            assert cc.J_inv(sing.input, branch=branch) == 0.0
            with pytest.raises(SingularityError, match="dead centre"):
                cc.J(sing.input, branch=branch)
            assert np.isfinite(cc.J(near, branch=branch))
            assert abs(cc.J(near, branch=branch)) > 1e2


FOUR_BAR_CASES = {
    "crank-rocker": FourBar(4.0, 1.0, 4.0, 3.0),
    "drag-link": FourBar(1.0, 2.0, 2.0, 2.5),
    "triple-rocker": FourBar(3.0, 2.0, 2.0, 2.0),
    "rocker-crank": FourBar(5.0, 1.0, 4.8, 0.5),
    "crank-past-pi-only": FourBar(1.0, 1.2, 3.0, 1.0),
}


def test_four_bar_cases_are_what_their_names_say() -> None:
    got = {k: v.grashof().value for k, v in FOUR_BAR_CASES.items()}
    assert got["crank-rocker"] == "crank-rocker"
    assert got["drag-link"] == "drag-link"
    assert got["triple-rocker"] == "triple-rocker"
    assert got["rocker-crank"] == "rocker-crank"
    lo, hi = FOUR_BAR_CASES["crank-past-pi-only"].input_range()
    assert 0 < lo < np.pi < hi < 2 * np.pi
    assert FourBar(2.0, 1.0, 2.0, 1.0).grashof() is GrashofClass.CHANGE_POINT
    assert FourBar(3.0, 2.5, 1.0, 2.8).grashof() is GrashofClass.DOUBLE_ROCKER


@pytest.mark.parametrize("fb", FOUR_BAR_CASES.values(), ids=FOUR_BAR_CASES.keys())
@pytest.mark.parametrize("branch", [1, -1])
def test_four_bar_singularities_where_predicted(fb: FourBar, branch: int) -> None:
    lo, hi = fb.input_range()
    full = hi - lo == 2 * np.pi
    sings = fb.singularities(branch=branch)
    inverse = [s for s in sings if s.kind is SingularityKind.INVERSE_ZERO]
    zero = [s for s in sings if s.kind is SingularityKind.JACOBIAN_ZERO]
    # limit angles from the closed form |AO4| = l3 +- l4 (cosine rule in O2 A O4)
    predicted = []
    for r in (fb.l3 + fb.l4, abs(fb.l3 - fb.l4)):
        c = (fb.l1**2 + fb.l2**2 - r**2) / (2 * fb.l1 * fb.l2)
        if abs(c) <= 1:
            predicted += [np.arccos(c), -np.arccos(c)]
    assert (len(inverse) == 0) == full
    for s in inverse:
        assert np.min(np.abs(_wrap(s.input - np.array(predicted)))) <= 1e-12
        pose = fb.pose(s.input, branch=branch)
        np.testing.assert_allclose(np.sin(pose["theta4"] - pose["theta3"]), 0, atol=1e-12)
        with pytest.raises(SingularityError, match="limit angle of the crank"):
            fb.jacobian(s.input, branch=branch)
        near = s.input + (NEAR if s.input == lo else -NEAR) * (hi - lo)
        assert abs(fb.jacobian(near, branch=branch)["theta4"]) > 1e2
    # rocker extremes on a fine grid are the J = 0 configurations
    t = np.linspace(lo, hi, GRID)
    t4 = np.unwrap(fb.pose(t, branch=branch)["theta4"])
    d = np.diff(t4)
    turns = np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0] + 1
    assert len(zero) == len(turns)
    for s, i in zip(zero, turns, strict=True):
        assert abs(s.input - t[i]) <= 2 * (hi - lo) / GRID
        assert abs(fb.jacobian(s.input, branch=branch)["theta4"]) <= ZERO_RATIO_TOL
        pose = fb.pose(s.input, branch=branch)
        np.testing.assert_allclose(np.sin(pose["theta3"] - pose["theta2"]), 0, atol=1e-12)
        np.testing.assert_allclose(_wrap(pose["theta4"] - s.output), 0, atol=1e-12)
    if fb.grashof() is GrashofClass.CRANK_ROCKER:
        assert len(zero) == 2 and not inverse


SLIDER_CASES = {
    "usual": SliderCrank(1.0, 3.0, 0.5),
    "crank-longer": SliderCrank(2.0, 1.0, 0.3),
    "wide": SliderCrank(1.0, 1.5, 0.6),
}


@pytest.mark.parametrize("sc", SLIDER_CASES.values(), ids=SLIDER_CASES.keys())
@pytest.mark.parametrize("branch", [1, -1])
def test_slider_crank_singularities_where_predicted(sc: SliderCrank, branch: int) -> None:
    lo, hi = sc.input_range()
    x_out = np.sqrt((sc.l2 + sc.l3) ** 2 - sc.e**2)
    assert hi == pytest.approx(x_out, rel=1e-15)
    if abs(sc.e) < abs(sc.l2 - sc.l3):
        assert lo == pytest.approx(np.sqrt((sc.l3 - sc.l2) ** 2 - sc.e**2), rel=1e-15)
    else:
        assert lo == -hi
    sings = sc.singularities(branch=branch)
    inverse = [s for s in sings if s.kind is SingularityKind.INVERSE_ZERO]
    zero = [s for s in sings if s.kind is SingularityKind.JACOBIAN_ZERO]
    assert [s.input for s in inverse] == [lo, hi]
    for s in inverse:
        with pytest.raises(SingularityError, match="dead centre"):
            sc.jacobian(s.input, branch=branch)
        near = s.input + (NEAR if s.input == lo else -NEAR) * (hi - lo)
        assert abs(sc.jacobian(near, branch=branch)["theta2"]) > 1e2
    x = np.linspace(lo, hi, GRID)
    t2 = np.unwrap(sc.theta2(x, branch=branch))
    d = np.diff(t2)
    turns = np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0] + 1
    assert len(zero) == len(turns)
    for s, i in zip(zero, turns, strict=True):
        assert abs(s.input - x[i]) <= 2 * (hi - lo) / GRID
        assert abs(sc.jacobian(s.input, branch=branch)["theta2"]) <= ZERO_RATIO_TOL
        np.testing.assert_allclose(
            _wrap(sc.theta2(s.input, branch=branch) - s.output), 0, atol=1e-12
        )
    if sc is SLIDER_CASES["usual"]:
        assert not zero


def test_series_singularities_carry_both_chains() -> None:
    ex = Series(CylinderCrank(1.0, 0.4, 0.1), FourBar(3.0, 2.0, 2.0, 2.0), 0.3)
    for branch in [(1, 1), (1, -1), (-1, 1), (-1, -1)]:
        lo, hi = ex.input_range(branch=branch)
        sings = ex.singularities(branch=branch)
        assert [s.input for s in sings] == sorted(s.input for s in sings)
        for s in sings:
            assert lo <= s.input <= hi
            if s.kind is SingularityKind.JACOBIAN_ZERO:
                j = ex.jacobian(s.input, branch=branch)["out.theta4"]
                assert abs(j) <= 1e-9
            else:
                with pytest.raises(SingularityError):
                    ex.jacobian(s.input, branch=branch)
        # the four-bar's limit angle ends the series range on this geometry
        assert hi < ex.first.input_range()[1]
        assert any(s.input == hi and "second chain" in s.description for s in sings)
        # the second's input is at its range end exactly there
        t2p = ex.pose(hi, branch=branch)["out.theta2"]
        assert abs(abs(t2p) - ex.second.input_range()[1]) <= 1e-12


def _assembles(chain: Series, x: float, branch: Any) -> bool:
    try:
        chain.pose(x, branch=branch)
    except AssemblyError:
        return False
    return True


def test_series_ranges_are_where_it_assembles() -> None:
    """Each branch's range is exactly where the series assembles on it (everywhere inside,
    not just past either end); the range without a branch is the intersection over all
    four branches, equal to it (a range too narrow fails as one too wide does)."""
    ex = Series(CylinderCrank(1.0, 0.4, 0.1), FourBar(3.0, 2.0, 2.0, 2.0), 0.3)
    branches = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    ranges = {b: ex.input_range(branch=b) for b in branches}
    for b, (blo, bhi) in ranges.items():
        assert all(_assembles(ex, x, b) for x in np.linspace(blo, bhi, 201)), b
        past = RANGE_EDGE * (bhi - blo)
        assert not _assembles(ex, blo - past, b) and not _assembles(ex, bhi + past, b), b
    lo, hi = ex.input_range()
    assert (lo, hi) == (max(r[0] for r in ranges.values()), min(r[1] for r in ranges.values()))
    assert all(_assembles(ex, x, b) for b in branches for x in np.linspace(lo, hi, 201))
    past = RANGE_EDGE * (hi - lo)
    for x in (lo - past, hi + past):
        assert not all(_assembles(ex, x, b) for b in branches), x
    assert len({r[1] for r in ranges.values()}) == 2  # the branches differ: not a trivial case


def test_random_configurations_rng_is_seeded() -> None:
    assert rng(5).uniform() == rng(5).uniform()
