"""The planar linkage from its graph (analytic.linkage.planar*): against the closed forms of the
four kinds, against finite differences of itself, and on chains none of the kinds covers."""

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
    LinkageChain,
    LinkageGraph,
    ParameterError,
    PlanarLinkage,
    Prismatic,
    Revolute,
    SingularityError,
    SingularityKind,
    singularities_along,
)
from analytic.chain import wrap_angle
from analytic.linkage import kinds as linkage_kinds

# Linkage against closed form, over the stroke (101 inputs, ends excluded, every branch).
# Measured on 2 chains of each kind (seeded): coordinates within 4.1e-14 (rad or m, the
# four-bar next to its toggle), J within 2.1e-13 relative to max(1, |J|) (the excavator's J
# next to a dead centre, where both sides lose digits as 1/distance). The issue asks 1e-12.
CLOSED_FORM_ATOL = 1e-12
CLOSED_FORM_JAC_RTOL = 1e-12

# J against a five-point central difference of the linkage's own displacement, step
# FD_STEP of the input range, at inputs 2 % of the range from any singular one (truncation
# ~h^4 f^(5), round-off ~1e-16 / h), relative to max(1, |J|). Measured: 7.8e-11 on the kinds
# (next to a dead centre), 2.0e-11 on the six-bars, 1.9e-11 on the five-bar (both columns);
# the issue asks 1e-8.
FD_STEP = 2e-5
FD_RTOL = 1e-8

# Loop residual along a path [m]: Newton stops at 1e-13 of the linkage's size and polishes
# once more. Measured: <= 2.9e-15 m over the kinds' strokes, 8.9e-16 m on the six-bars,
# 4.4e-16 m along the five-bar's path; the issue asks 1e-12 m.
RESIDUAL_ATOL = 1e-12

# Singular inputs against the closed form's (four-bar toggles and rocker limits) [rad]:
# measured within 8.9e-16 on the cases below (the refinement stops at 1e-15 of arc length);
# the issue asks 1e-9.
SINGULAR_ATOL = 1e-9

N_CHAINS = 2


def _rel(a: Any, b: Any) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


# --- linkages none of the four kinds covers -------------------------------------------


def five_bar() -> PlanarLinkage:
    """Two ground cranks O1, O2 (the inputs) carrying two links pinned together at C."""
    o1, o2, a1, a2, c = (0.0, 0.0), (1.0, 0.0), (-0.1, 0.5), (1.2, 0.6), (0.45, 1.1)
    return PlanarLinkage(
        LinkageGraph(
            (
                Revolute("O1", ("ground", "crank1"), o1, float(np.arctan2(a1[1], a1[0]))),
                Revolute("A1", ("crank1", "distal1"), a1),
                Revolute("C", ("distal1", "distal2"), c),
                Revolute("A2", ("crank2", "distal2"), a2),
                Revolute("O2", ("ground", "crank2"), o2, float(np.arctan2(0.6, 0.2))),
            )
        ),
        ("O1", "O2"),
    )


def watt_six_bar() -> PlanarLinkage:
    """Watt I: a four-bar O2-A-B-O4 whose rocker is ternary (O4, B, C) and drives the dyad
    C-D-O6; the ternary ground and rocker are adjacent (they share O4)."""
    p = {
        "O2": (0, 0),
        "A": (0.2, 0.45),
        "B": (1.1, 0.8),
        "O4": (1.0, 0),
        "C": (1.5, 0.55),
        "D": (2.3, 1.0),
        "O6": (2.1, 0.1),
    }
    links = {
        "O2": ("ground", "crank"),
        "A": ("crank", "coupler"),
        "B": ("coupler", "rocker"),
        "O4": ("ground", "rocker"),
        "C": ("rocker", "link5"),
        "D": ("link5", "link6"),
        "O6": ("ground", "link6"),
    }
    return PlanarLinkage(LinkageGraph(tuple(Revolute(n, links[n], p[n]) for n in links)), ("O2",))


def stephenson_six_bar(a: tuple[float, float] = (0.2, 0.45)) -> PlanarLinkage:
    """Stephenson III: a four-bar O2-A-B-O4 whose coupler is ternary (A, B, C) and drives
    the dyad C-D-O6; the ternary ground and coupler share no joint. With the crank pin A
    at (0.2, 0.45) the crank turns fully; at (0.5, 0.75) it rocks between two toggles."""
    p = {
        "O2": (0, 0),
        "A": a,
        "B": (1.1, 0.8),
        "O4": (1.0, 0),
        "C": (0.7, 1.3),
        "D": (-0.4, 1.0),
        "O6": (-0.5, 0.1),
    }
    links = {
        "O2": ("ground", "crank"),
        "A": ("crank", "coupler"),
        "B": ("coupler", "rocker"),
        "O4": ("ground", "rocker"),
        "C": ("coupler", "link5"),
        "D": ("link5", "link6"),
        "O6": ("ground", "link6"),
    }
    return PlanarLinkage(LinkageGraph(tuple(Revolute(n, links[n], p[n]) for n in links)), ("O2",))


SIX_BARS = {
    "watt": watt_six_bar,
    "stephenson": stephenson_six_bar,
    "stephenson-rocking": lambda: stephenson_six_bar((0.5, 0.75)),
}


# --- the graph -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "links", "joints", "mobility"),
    [
        (five_bar, 5, 5, 2),
        (watt_six_bar, 6, 7, 1),
        (stephenson_six_bar, 6, 7, 1),
    ],
    ids=["five-bar", "watt", "stephenson"],
)
def test_loops_and_mobility(build: Any, links: int, joints: int, mobility: int) -> None:
    lk = build()
    assert len(lk.graph.links) == links and len(lk.graph.joints) == joints
    assert len(lk.graph.loops) == joints - links + 1  # L = J - N + 1
    assert lk.graph.gruebler_mobility() == mobility == lk.mobility
    for loop in lk.graph.loops:  # each loop is a cycle: consecutive links share its joint
        for m, j in enumerate(loop.joints):
            pair = (loop.links[m], loop.links[(m + 1) % len(loop.links)])
            assert lk.graph.joints[j].links == pair[:: loop.sense[m]]
    assert np.max(np.abs(lk.residual(lk.q0))) <= RESIDUAL_ATOL


def test_rank_mobility_corrects_gruebler_for_special_geometry() -> None:
    """A parallelogram with a second coupler, parallel and equal: Gruebler counts 0 (a
    structure), the rank of the constraint Jacobian finds the one degree of freedom."""
    pts = {"O2": (0.0, 0.0), "A": (0.3, 0.5), "B": (1.3, 0.5), "O4": (1.0, 0.0)}
    joints = [
        Revolute("O2", ("ground", "crank"), pts["O2"]),
        Revolute("A", ("crank", "coupler"), pts["A"]),
        Revolute("B", ("coupler", "rocker"), pts["B"]),
        Revolute("O4", ("ground", "rocker"), pts["O4"]),
        Revolute("E", ("crank", "bar"), (0.15, 0.25)),
        Revolute("F", ("bar", "rocker"), (1.15, 0.25)),
    ]
    graph = LinkageGraph(tuple(joints))
    assert graph.gruebler_mobility() == 0
    lk = PlanarLinkage(graph, ("O2",))
    assert lk.mobility == 1
    q = lk.follow([0.0, 0.4])[-1]
    assert np.max(np.abs(lk.residual(q))) <= RESIDUAL_ATOL


def _fourbar_joints() -> list[Any]:
    return [
        Revolute("O2", ("ground", "crank"), (0, 0)),
        Revolute("A", ("crank", "coupler"), (0.2, 0.4)),
        Revolute("B", ("coupler", "rocker"), (1.1, 0.8)),
        Revolute("O4", ("ground", "rocker"), (1.0, 0)),
    ]


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: LinkageGraph((*_fourbar_joints(), _fourbar_joints()[0])), "unique; repeated: O2"),
        (lambda: Revolute("X", ("a", "a"), (0, 0)), "two different links"),
        (lambda: Revolute("X", ("a", "b"), (0, np.nan)), "finite point"),
        (lambda: Prismatic("X", ("a", "b"), (0, 0), (0, 0)), "nonzero 2-vector"),
        (lambda: LinkageGraph(tuple(_fourbar_joints()), ground="base"), "ground link 'base'"),
        (lambda: LinkageGraph(tuple(_fourbar_joints()[:3])), "no closed loop"),
        (
            lambda: LinkageGraph((*_fourbar_joints(), Revolute("Z", ("x", "y"), (0, 0)))),
            "not connected to the ground",
        ),
        (lambda: PlanarLinkage(LinkageGraph(tuple(_fourbar_joints())), ()), "mobility 1"),
        (lambda: PlanarLinkage(LinkageGraph(tuple(_fourbar_joints())), ("Q",)), "'Q' not found"),
        (lambda: PlanarLinkage(five_bar().graph, ("O1",)), "needs 2 input"),
        (lambda: LinkageChain(five_bar(), "C", "C"), "mobility 2"),
    ],
    ids=[
        "duplicate",
        "self-joint",
        "nan",
        "zero-direction",
        "no-ground",
        "open",
        "detached",
        "no-input",
        "unknown-input",
        "too-few-inputs",
        "chain-of-mobility-two",
    ],
)
def test_bad_linkages_are_refused_with_a_clear_message(make: Any, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        make()


# --- the loop equations and their derivative -----------------------------------------


def _all_linkages() -> list[tuple[str, PlanarLinkage]]:
    kinds = [
        ("cylinder-crank", linkage_kinds.cylinder_crank(cylinder_cranks(1)[0]).chain.linkage),
        ("slider-crank", linkage_kinds.slider_crank(slider_cranks(1)[0]).chain.linkage),
        ("excavator", linkage_kinds.cylinder_four_bar(excavators(3)[0]).chain.linkage),
    ]
    return [*kinds, ("five-bar", five_bar()), *((k, f()) for k, f in SIX_BARS.items())]


@pytest.mark.parametrize(
    ("name", "lk"), _all_linkages(), ids=lambda v: v if isinstance(v, str) else ""
)
def test_constraint_jacobian_is_the_derivative_of_the_residual(
    name: str, lk: PlanarLinkage
) -> None:
    """C = dF/dq against a central difference of the loop residual, at random joint
    coordinates (not on the loops: the identity holds everywhere)."""
    g = rng(31)
    for _ in range(5):
        q = lk.q0 + g.uniform(-0.5, 0.5, lk.q0.shape) * lk.col_scale
        h = 1e-6
        fd = np.stack(
            [(lk.residual(q + h * e) - lk.residual(q - h * e)) / (2 * h) for e in np.eye(len(q))],
            axis=1,
        )
        assert np.max(np.abs(lk.equations.jacobian(q) - fd)) <= 1e-8 * max(1.0, lk.size)


# --- the four kinds: the general method equals their closed forms ---------------------

KIND_CASES = [
    *((c, linkage_kinds.cylinder_crank) for c in cylinder_cranks(N_CHAINS)),
    *((c, linkage_kinds.four_bar) for c in four_bars(N_CHAINS)),
    *((c, linkage_kinds.slider_crank) for c in slider_cranks(N_CHAINS)),
    *((c, linkage_kinds.cylinder_four_bar) for c in excavators(3)[:N_CHAINS]),
]


def _kind_id(case: Any) -> str:
    chain = case[0]
    return f"{chain.kind}-{[c for c, _ in KIND_CASES if c.kind == chain.kind].index(chain)}"


def _stroke(chain: Any, branch: Any) -> np.ndarray:
    lo, hi = chain.input_range(branch=branch)
    return np.linspace(lo, hi, 101)[1:-1]


@pytest.fixture(scope="module", params=KIND_CASES, ids=_kind_id)
def kind_case(request: pytest.FixtureRequest) -> tuple[Any, linkage_kinds.Mapped]:
    chain, build = request.param
    return chain, build(chain)


def test_kinds_as_graphs_equal_their_closed_forms_on_every_branch(kind_case: Any) -> None:
    chain, mapped = kind_case
    assert (
        set(mapped.chain.branches())
        == {b for b in chain.branches() if b in mapped.chain.branches()}
        and len(mapped.chain.branches()) >= 2
    )
    worst_x = worst_j = 0.0
    for b in mapped.chain.branches():
        x = _stroke(chain, b)
        closed, rates = chain.pose(x, branch=b), chain.jacobian(x, branch=b)
        general = mapped.pose(mapped.chain.pose(x, branch=b))
        general_rates = mapped.rates(mapped.chain.jacobian(x, branch=b), chain.input_name)
        for name, value in closed.items():
            diff = general[name] - value
            diff = diff if name == chain.input_name else wrap_angle(diff)
            worst_x = max(worst_x, float(np.max(np.abs(diff))))
        assert set(general_rates) == set(rates)
        for name, value in rates.items():
            worst_j = max(worst_j, _rel(general_rates[name], value))
    assert worst_x <= CLOSED_FORM_ATOL and worst_j <= CLOSED_FORM_JAC_RTOL, (worst_x, worst_j)


def test_kinds_as_graphs_draw_the_closed_forms_points(kind_case: Any) -> None:
    """Joint centres for drawing: every point both name (pivots, pins) coincides [m]."""
    chain, mapped = kind_case
    for b in mapped.chain.branches():
        x = _stroke(chain, b)[::10]
        closed, general = chain.points(x, branch=b), mapped.chain.points(x, branch=b)
        common = set(closed) & set(general)
        assert len(common) >= 3, common
        for name in common:
            np.testing.assert_allclose(general[name], closed[name], rtol=0, atol=CLOSED_FORM_ATOL)


def test_kinds_as_graphs_assemble_over_their_closed_forms_strokes(kind_case: Any) -> None:
    """The traced branch covers the closed form's stroke (a cylinder crank's may go on
    past s = 0 to negative throws, which the closed form leaves out); their singularities
    inside the stroke are the closed form's, kind for kind."""
    chain, mapped = kind_case
    for b in mapped.chain.branches():
        lo, hi = chain.input_range(branch=b)
        glo, ghi = mapped.chain.input_range(branch=b)
        assert glo <= lo + SINGULAR_ATOL and ghi >= hi - SINGULAR_ATOL
        ends = (lo - SINGULAR_ATOL, hi + SINGULAR_ATOL)
        general = [s for s in mapped.chain.singularities(branch=b) if ends[0] <= s.input <= ends[1]]
        closed = chain.singularities(branch=b)
        assert [s.kind for s in general] == [s.kind for s in closed], b
        for g, c in zip(general, closed, strict=True):
            assert abs(g.input - c.input) <= SINGULAR_ATOL, (b, g, c)


def _fd_worst(lc: Any, branch: Any, xs: np.ndarray, h: float) -> float:
    """Worst relative gap of J and the five-point difference of pose, over xs."""
    stencil = xs[:, None] + h * np.array([-2.0, -1.0, 1.0, 2.0])
    pose = lc.pose(stencil, branch=branch)
    worst = 0.0
    for name, rate in lc.jacobian(xs, branch=branch).items():
        p = pose[name]
        fd = (p[:, 0] - 8 * p[:, 1] + 8 * p[:, 2] - p[:, 3]) / (12 * h)
        worst = max(worst, _rel(rate, fd))
    return worst


def test_kinds_jacobian_equals_finite_difference_of_own_displacement(kind_case: Any) -> None:
    chain, mapped = kind_case
    lc = mapped.chain
    worst = 0.0
    for b, xs in configurations(chain, 4, salt=7):
        if b in lc.branches():
            lo, hi = lc.input_range(branch=b)
            worst = max(worst, _fd_worst(lc, b, xs, FD_STEP * (hi - lo)))
    assert 0.0 < worst <= FD_RTOL, worst


# --- four-bar singularities where the closed form puts them ----------------------------

FOUR_BAR_CLASSES = {
    "crank-rocker": FourBar(1.0, 0.3, 0.9, 0.7),
    "triple-rocker": FourBar(1.0, 0.8, 0.9, 0.75),
    "double-rocker": FourBar(1.0, 0.7, 0.35, 0.8),
    "rocker-crank": FourBar(1.0, 0.8, 0.9, 0.3),
    "drag-link": FourBar(0.5, 1.0, 0.9, 0.7),
}


INVERSE = SingularityKind.INVERSE_ZERO


def _toggle_rocker_angle(fb: FourBar, theta2: float) -> float:
    """theta4 at a crank toggle, from the geometry alone: coupler and rocker on the line
    A-O4, B at l4 from O4 (towards A, except when folded with the coupler the longer).
    At a toggle theta4 is a square-root function of theta2, so this is compared rather
    than the closed form's theta4 there, which was measured 1.0e-8 rad off it at the
    double-rocker's upper limit angle (its factored k not exactly 0 one ulp from the end)."""
    d = fb.l2 * np.array([np.cos(theta2), np.sin(theta2)]) - np.array([fb.l1, 0.0])
    folded = abs(np.hypot(*d) - abs(fb.l3 - fb.l4)) < abs(np.hypot(*d) - fb.l3 - fb.l4)
    sign = -1.0 if folded and fb.l3 > fb.l4 else 1.0
    return float(np.arctan2(sign * d[1], sign * d[0]))


@pytest.mark.parametrize("fb", FOUR_BAR_CLASSES.values(), ids=FOUR_BAR_CLASSES.keys())
def test_four_bar_singularities_located_where_the_closed_form_says(fb: FourBar) -> None:
    assert fb.grashof().value in FOUR_BAR_CLASSES and FOUR_BAR_CLASSES[fb.grashof().value] == fb
    mapped = linkage_kinds.four_bar(fb)
    for b in (1, -1):
        general, closed = mapped.chain.singularities(branch=b), fb.singularities(branch=b)
        assert [s.kind for s in general] == [s.kind for s in closed]
        for g, c in zip(general, closed, strict=True):
            assert abs(g.input - c.input) <= SINGULAR_ATOL
            expected = _toggle_rocker_angle(fb, g.input) if g.kind is INVERSE else c.output
            assert abs(wrap_angle(g.output - expected)) <= SINGULAR_ATOL
        np.testing.assert_allclose(
            mapped.chain.input_range(branch=b), fb.input_range(), rtol=0, atol=SINGULAR_ATOL
        )


# A bifurcation is located less sharply than a fold: next to it the constraint Jacobian G
# itself loses rank and the corrector's accuracy drops. Measured on the change-point
# four-bar below: 4.2e-8 rad (branch +1) and 2.1e-8 rad (branch -1) from theta2 = 0.
BIFURCATION_ATOL = 1e-7


def test_change_point_four_bar_bifurcation_is_passed_on_the_smooth_continuation() -> None:
    """s + l = p + q: at theta2 = 0 every link lies on the ground line and the closed
    form's two branches (the sign of e3 x e4) cross. The linkage reports an output
    singularity there (det A changes sign, the input moves on) and carries on along the
    smooth continuation, which is the closed form's other branch beyond it."""
    fb = FourBar(1.0, 0.8, 0.9, 0.7)
    assert fb.grashof().value == "change-point"
    chain = linkage_kinds.four_bar(fb).chain
    for b in (1, -1):
        found = chain.singularities(branch=b)
        assert [s.kind for s in found] == [INVERSE] * 3
        assert abs(found[1].input) <= BIFURCATION_ATOL and "cross" in found[1].description
        before, after = np.array([-0.3, -0.01]), np.array([0.01, 0.3])
        if chain.seeds is not None and b in chain.seeds:
            seed_side = before if chain.seeds[b][0] < 0 else after
            other = after if seed_side is before else before
            same = chain.pose(seed_side, branch=b)["O4"]
            np.testing.assert_allclose(same, fb.pose(seed_side, branch=b)["theta4"], atol=1e-12)
            swapped = chain.pose(other, branch=b)["O4"]
            np.testing.assert_allclose(swapped, fb.pose(other, branch=-b)["theta4"], atol=1e-12)


# --- a five-bar: mobility two, a two-column J --------------------------------------------


def _five_bar_path(lk: PlanarLinkage, n: int = 25) -> np.ndarray:
    x0 = lk.q0[lk.input_index]
    t = np.linspace(0.0, 1.0, n)[:, None]
    return x0 + 0.3 * np.hstack([np.sin(3 * t), np.sin(2 * t) - t])


def test_five_bar_followed_along_a_path_keeps_its_loops_closed() -> None:
    lk = five_bar()
    path = _five_bar_path(lk)
    q = lk.follow(path)
    np.testing.assert_array_equal(q[:, lk.input_index], path)
    assert np.max(np.abs(lk.residual(q[None, -1]))) <= RESIDUAL_ATOL
    assert max(np.max(np.abs(lk.residual(qq))) for qq in q) <= RESIDUAL_ATOL
    back = lk.follow(path[::-1], seed=q[-1])  # and back: the same assembly mode
    np.testing.assert_allclose(back[-1], q[0], rtol=0, atol=1e-12)


def test_five_bar_two_column_jacobian_equals_finite_differences() -> None:
    lk = five_bar()
    worst = 0.0
    for q in lk.follow(_five_bar_path(lk, 6)):
        jac = lk.jacobian(q)
        assert jac.shape == (5, 2)
        h = FD_STEP
        for col in range(2):
            e = np.eye(2)[col] * h
            x = q[lk.input_index]
            pts = [lk.solve(x + k * e, seed=q) for k in (-2, -1, 1, 2)]
            fd = (pts[0] - 8 * pts[1] + 8 * pts[2] - pts[3]) / (12 * h)
            worst = max(worst, _rel(jac[:, col], fd))
    assert 0.0 < worst <= FD_RTOL, worst


def test_five_bar_output_singularity_where_the_distal_links_align() -> None:
    """Spreading the cranks apart stretches the two distal links into one line: the path
    stops there, at an output singularity, and the located pose has them collinear."""
    lk = five_bar()
    x0 = lk.q0[lk.input_index]
    path = [x0, x0 + np.array([0.9, -0.9])]
    found = singularities_along(lk, path, outputs=("A1", "A2"))
    assert found and found[-1].kind is SingularityKind.INVERSE_ZERO
    pts = lk.points(found[-1].q)
    d1, d2 = pts["C"] - pts["A1"], pts["A2"] - pts["C"]
    cross = (d1[0] * d2[1] - d1[1] * d2[0]) / (np.hypot(*d1) * np.hypot(*d2))
    assert abs(cross) <= SINGULAR_ATOL
    with pytest.raises(SingularityError, match="cannot be followed past"):
        lk.follow(path)


def _fd_outputs_jacobian(lk: PlanarLinkage, q: np.ndarray, outputs: list[int]) -> np.ndarray:
    """d(outputs)/d(inputs) by central differences of `solve` (independent of J)."""
    x, h = q[lk.input_index], 1e-6
    cols = []
    for e in np.eye(lk.mobility) * h:
        plus, minus = lk.solve(x + e, seed=q), lk.solve(x - e, seed=q)
        cols.append((plus - minus)[outputs] / (2 * h))
    return np.column_stack(cols)


def test_five_bar_input_singularity_where_the_outputs_jacobian_loses_rank() -> None:
    """Along a path that turns the cranks towards each other, the Jacobian of the elbow
    hinges A1, A2 loses rank once: the finite-difference Jacobian's determinant changes
    sign across the located inputs."""
    lk = five_bar()
    x0 = lk.q0[lk.input_index]
    path = np.array([x0, x0 + np.array([-1.5, 1.5])])
    found = singularities_along(lk, path, outputs=("A1", "A2"))
    assert [s.kind for s in found] == [SingularityKind.JACOBIAN_ZERO]
    outputs = [lk.graph.index("A1"), lk.graph.index("A2")]
    step = 1e-3 * (path[1] - path[0])
    dets = [
        np.linalg.det(
            _fd_outputs_jacobian(lk, lk.solve(found[0].inputs + k * step, seed=found[0].q), outputs)
        )
        for k in (-1, 1)
    ]
    assert dets[0] * dets[1] < 0


# --- Watt and Stephenson six-bars: mobility one -------------------------------------------


@pytest.fixture(scope="module", params=list(SIX_BARS), ids=list(SIX_BARS))
def six_bar(request: pytest.FixtureRequest) -> LinkageChain:
    return LinkageChain(SIX_BARS[request.param](), "O6", "O6")


def test_six_bar_jacobian_equals_finite_difference_and_loops_stay_closed(
    six_bar: LinkageChain,
) -> None:
    lo, hi = six_bar.input_range(branch=1)
    sing = [s.input for s in six_bar.singularities(branch=1)]
    xs = np.linspace(lo, hi, 41)[1:-1]
    xs = xs[np.all(np.abs(xs[:, None] - np.array([*sing, np.inf])) > 0.02 * (hi - lo), axis=1)]
    assert _fd_worst(six_bar, 1, xs, FD_STEP * (hi - lo)) <= FD_RTOL
    q = six_bar._configurations(np.linspace(lo, hi, 201), 1)
    assert np.max(np.abs(six_bar.linkage.equations.evaluate(q)[0])) <= RESIDUAL_ATOL


def test_six_bar_singularities_are_what_they_are_classified_as(six_bar: LinkageChain) -> None:
    """Every located singularity checked independently: at an output singularity A is
    singular (its smallest singular value ~0, the input at an end of the range); at an
    input singularity the output is extremal (d output/d input changes sign across it)."""
    lk = six_bar.linkage
    lo, hi = six_bar.input_range(branch=1)
    found = six_bar.singularities(branch=1)
    ends = [s.input for s in found if s.kind is INVERSE]
    assert found and (ends == [lo, hi] if hi - lo < 2 * np.pi else not ends)
    for s in found:
        q = six_bar._configurations(np.array([s.input]), 1)[0]
        a = lk._scaled(q)[:, lk.dependent]
        smallest = np.linalg.svd(a, compute_uv=False)[-1]
        if s.kind is SingularityKind.INVERSE_ZERO:
            assert s.input in (lo, hi) and smallest <= 1e-6  # ~sqrt of the input's error
        else:
            h = 1e-4 * (hi - lo)
            rate = six_bar.jacobian(np.array([s.input - h, s.input + h]), branch=1)["O6"]
            assert rate[0] * rate[1] < 0 and smallest > 1e-3


def test_six_bar_pose_outside_its_range_is_refused(six_bar: LinkageChain) -> None:
    lo, hi = six_bar.input_range(branch=1)
    if hi - lo < 2 * np.pi:
        with pytest.raises(AssemblyError, match="outside the range"):
            six_bar.pose(hi + 0.1, branch=1)
    with pytest.raises(ParameterError, match="branch 7 unknown"):
        six_bar.pose(lo, branch=7)


# --- the lecture's 3R1P chain, checked independently -----------------------------------


def test_lecture_cylinder_crank_jacobian_and_its_slips() -> None:
    """Lecture 26's J = s / (l1 l2 sin theta2) equals the loop equations' J; the
    transcript's differentiation step (-theta2_dot s sin theta2 = -2 s s_dot / (2 l1 l2))
    would give J = 1 / (l1 l2 sin theta2), and its IC slide's theta2_dot = (s / (s cos phi -
    e sin phi)) l2 s_dot a J l2^2 too large: both are slips (l2 != 1 makes them differ)."""
    cc = CylinderCrank(0.5, 0.3, 0.05)
    mapped = linkage_kinds.cylinder_crank(cc)
    lo, hi = cc.input_range()
    s = np.linspace(lo, hi, 41)[1:-1]
    for b in (1, -1):
        pose = mapped.pose(mapped.chain.pose(s, branch=b))
        j = mapped.rates(mapped.chain.jacobian(s, branch=b), "s")["theta2"]
        t2, t4 = pose["theta2"], pose["theta4"]
        lecture = s / (cc.l1 * cc.l2 * np.sin(t2))
        assert _rel(j, lecture) <= CLOSED_FORM_JAC_RTOL
        phi = t2 - t4
        ic = s / (s * np.cos(phi) - cc.e * np.sin(phi)) / cc.l2  # the comparison slide's
        assert _rel(j, ic) <= 1e-10
        slip_step = 1.0 / (cc.l1 * cc.l2 * np.sin(t2))
        slip_ic = s / (s * np.cos(phi) - cc.e * np.sin(phi)) * cc.l2
        assert _rel(j, slip_step) > 0.1 and _rel(j, slip_ic) > 0.1


def test_lecture_cylinder_crank_singularities() -> None:
    """J = 0 at s = 0 (reachable when |e| >= |l1 - l2|) and J^-1 = 0 at theta2 = 0, pi."""
    cc = CylinderCrank(0.5, 0.3, 0.25)
    mapped = linkage_kinds.cylinder_crank(cc)
    found = mapped.chain.singularities(branch=1)
    zero = [s for s in found if s.kind is SingularityKind.JACOBIAN_ZERO]
    assert len(zero) == 1 and abs(zero[0].input) <= SINGULAR_ATOL
    dead = [s for s in found if s.kind is INVERSE]
    assert all(abs(abs(wrap_angle(s.output)) - np.pi) <= 1e-7 for s in dead)  # theta2 = pi
    assert max(s.input for s in dead) == pytest.approx(cc.input_range()[1], abs=SINGULAR_ATOL)


# --- refusals ------------------------------------------------------------------------------


def test_continuation_and_newton_refuse_what_they_cannot_do() -> None:
    lk = linkage_kinds.four_bar(FOUR_BAR_CLASSES["triple-rocker"]).chain.linkage
    _, hi = FOUR_BAR_CLASSES["triple-rocker"].input_range()
    with pytest.raises(SingularityError, match=r"cannot be followed past .* an output singularity"):
        lk.follow([0.0, hi + 0.2])
    with pytest.raises(AssemblyError, match="the loops do not close"):
        lk.solve([hi + 0.2])
    chain = linkage_kinds.four_bar(FOUR_BAR_CLASSES["triple-rocker"]).chain
    with pytest.raises(AssemblyError, match="outside the range"):
        chain.pose(hi + 0.01, branch=-1)
