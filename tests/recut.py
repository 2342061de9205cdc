"""One planar loop written as MJCF with its tree cut at a chosen pin, every body frame moved
off its joint and turned, and the cut closed by a site-form or a body-form `<connect>`:
the same mechanism as its author might have written it (tests/test_recognise_cuts.py).

A loop is links L0 (the ground), L1, ..., L(n-1) and pins P0..P(n-1), pin i joining link i
and link i+1 (mod n). Cut at pin k: links 1..k hang from the ground through pins 0..k-1,
links n-1 down to k+1 through pins n-1 down to k+1, and a connect closes pin k. The
mechanism lies in the world x-z plane (analytic (x, y) is world (x, 0, y)), hinge axes
(0, -1, 0), as the builder writes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from analytic import CylinderCrank, FourBar, SliderCrank
from analytic.chain import Chain


@dataclass(frozen=True)
class LoopPin:
    name: str  # the analytic point, or the slide's name
    type: str  # "hinge" or "slide"
    point: np.ndarray  # world [m] (a slide: where its joint is written)
    axis: np.ndarray  # world unit axis


@dataclass(frozen=True)
class PlanarLoop:
    kind: str
    chain: Chain[object]
    x0: float
    links: tuple[str, ...]  # links[0] is the ground
    pins: tuple[LoopPin, ...]
    input_pin: int  # the index of the driven pin

    def hinge_cuts(self) -> list[int]:
        """The pins a connect can replace: every hinge but the driven one."""
        return [i for i, p in enumerate(self.pins) if p.type == "hinge" and i != self.input_pin]


AXIS = np.array([0.0, -1.0, 0.0])


def _w(v: np.ndarray) -> np.ndarray:
    return np.array([float(v[0]), 0.0, float(v[1])])


def four_bar(
    l1: float, l2: float, l3: float, l4: float, theta2: float, *, branch: int = 1
) -> PlanarLoop:
    chain = FourBar(l1, l2, l3, l4)
    pts = {k: _w(v) for k, v in chain.points(theta2, branch=branch).items()}
    pins = tuple(LoopPin(n, "hinge", pts[n], AXIS) for n in ("O2", "A", "B", "O4"))
    return PlanarLoop("four-bar", chain, theta2, ("ground", "crank", "coupler", "rocker"), pins, 0)


def slider_crank(l2: float, l3: float, e: float, x: float) -> PlanarLoop:
    chain = SliderCrank(l2, l3, e)
    pts = {k: _w(v) for k, v in chain.points(x, branch=1).items()}
    slide = LoopPin("slide", "slide", pts["B"], np.array([1.0, 0.0, 0.0]))
    pins = (*(LoopPin(n, "hinge", pts[n], AXIS) for n in ("O", "A", "B")), slide)
    return PlanarLoop("slider-crank", chain, x, ("ground", "crank", "rod", "slider"), pins, 3)


def cylinder_crank(l1: float, l2: float, e: float, s: float) -> PlanarLoop:
    chain = CylinderCrank(l1, l2, e)
    pts = {k: _w(v) for k, v in chain.points(s, branch=1).items()}
    psi = float(chain.pose(s, branch=1)["psi"])
    u = np.array([np.cos(psi), 0.0, np.sin(psi)])
    r, q, p = (LoopPin(n, "hinge", pts[n], AXIS) for n in ("R", "Q", "P"))
    slide = LoopPin("slide", "slide", (pts["Q"] + pts["P"]) / 2, u)
    return PlanarLoop(
        "cylinder-crank", chain, s, ("ground", "crank", "piston", "barrel"), (r, q, slide, p), 2
    )


def _rotation(k: int) -> np.ndarray:
    """A frame turned about a tilted axis by an angle that depends on k (never identity)."""
    axis = np.array([0.3, 0.8 - 0.1 * k, 0.5])
    axis /= np.linalg.norm(axis)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, axis, 0.7 + 0.9 * k)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def _f(v: np.ndarray) -> str:
    return " ".join(repr(float(c)) for c in v)


def _quat(mat: np.ndarray) -> str:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat.reshape(9))
    return _f(quat)


def _connect(
    loop: PlanarLoop, cut: int, form: str, frames: dict[int, tuple[np.ndarray, np.ndarray]]
) -> tuple[str, str]:
    """(a site in the world, or "", the connect) closing the loop at pin `cut`."""
    sides = (cut, (cut + 1) % len(loop.pins))
    if form == "site":
        ground = f'<site name="cut_ground" pos="{_f(loop.pins[cut].point)}"/>' if 0 in sides else ""
        one, two = (loop.links[k] for k in sides)
        return ground, f'<connect name="cut" site1="cut_{one}" site2="cut_{two}"/>'
    first, second = sorted(sides, reverse=True) if 0 in sides else sides  # body1 moves
    pos, rot = frames[first]
    body2 = f' body2="{loop.links[second]}"' if second else ""  # absent: the world
    anchor = rot.T @ (loop.pins[cut].point - pos)
    return "", f'<connect name="cut" body1="{loop.links[first]}"{body2} anchor="{_f(anchor)}"/>'


def write(loop: PlanarLoop, cut: int, *, form: str, ctrlrange: tuple[float, float]) -> str:
    """The loop's MJCF with its tree cut at pin `cut`, closed by a `form` ("site" or
    "body") connect; a position servo on the driven pin with `ctrlrange` (qpos units)."""
    n = len(loop.pins)
    assert loop.pins[cut].type == "hinge" and cut != loop.input_pin
    frames = {
        i: (loop.pins[(i - 1) % n].point + np.array([0.11, 0.05, -0.07]) * i, _rotation(i))
        for i in range(1, n)
    }
    frames[0] = (np.zeros(3), np.eye(3))
    # child link -> (parent link, the pin joining them)
    parent = {i: (i - 1, i - 1) for i in range(1, cut + 1)}
    parent |= {i: ((i + 1) % n, i) for i in range(cut + 1, n)}
    children: dict[int, list[int]] = {}
    for child, (up, _) in sorted(parent.items()):
        children.setdefault(up, []).append(child)

    sides = (cut, (cut + 1) % n)

    def body(i: int, indent: str) -> str:
        pos, rot = frames[i]
        ppos, prot = frames[parent[i][0]]
        pin = loop.pins[parent[i][1]]
        name = loop.links[i]
        jpos, jaxis = rot.T @ (pin.point - pos), rot.T @ pin.axis
        joint = (
            f'<joint name="{pin.name}_pin" type="{pin.type}" pos="{_f(jpos)}" axis="{_f(jaxis)}"/>'
        )
        geom = f'<geom type="sphere" size="0.02" pos="{_f(rot.T @ (pin.point - pos))}"/>'
        inner = "".join(body(c, indent + "  ") for c in children.get(i, []))
        sites = ""
        if form == "site" and i in sides:
            sites = f'<site name="cut_{name}" pos="{_f(rot.T @ (loop.pins[cut].point - pos))}"/>'
        return (
            f'\n{indent}<body name="{name}" pos="{_f(prot.T @ (pos - ppos))}" '
            f'quat="{_quat(prot.T @ rot)}">{joint}{geom}{sites}{inner}</body>'
        )

    world = "".join(body(c, "    ") for c in children.get(0, []))
    ground_site, connect = _connect(loop, cut, form, frames)
    world += ground_site
    driven = loop.pins[loop.input_pin].name
    lo, hi = ctrlrange
    return f"""<mujoco model="{loop.kind}-cut-{loop.pins[cut].name}-{form}">
  <option timestep="0.001" gravity="0 0 0"/>
  <worldbody>{world}
  </worldbody>
  <default><equality solref="-1.5e6 -500" solimp="0.9999 0.9999 0.001 0.5 2"/></default>
  <equality>{connect}</equality>
  <actuator>
    <position name="drive" joint="{driven}_pin" kp="1000" ctrlrange="{lo!r} {hi!r}"/>
  </actuator>
</mujoco>
"""
