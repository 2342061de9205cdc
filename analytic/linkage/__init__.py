"""Any planar linkage from its graph of links and R/P joints: its loop equations, displacement
by Newton and continuation, velocities by the derivative method, singularities along a path.

- `chain`: A planar linkage of mobility one seen as a chain (`analytic.chain.Chain`).
- `flat`: A planar linkage written as named numbers, and read back: how the suite's metadata
  (a flat dict of parameters [m, rad]) carries any linkage, topology included.
- `graph`: A planar linkage as a graph: links (ground included) joined by revolute and prismatic
  joints.
- `kinds`: The project's four chain kinds rebuilt as planar-linkage graphs, for cross-checks.
- `loops`: The vector loop equations of a planar linkage in its joint coordinates, and their
  derivative.
- `planar`: A planar linkage of revolute and prismatic joints, solved from its loop equations.
- `singular`: Singular configurations of a planar linkage, located along a path and classified.
"""

__all__ = [
    "chain",
    "flat",
    "graph",
    "kinds",
    "loops",
    "planar",
    "singular",
]
