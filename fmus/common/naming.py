"""FMU variable naming (docs/architecture.md): vectors flattened with a component suffix.

Plain Python (no pythonfmu), so that the mapping from FMU parameter values to model
objects can be shared by the FMU wrappers and the orchestrator's model-code loop.
"""
from __future__ import annotations

COMPONENTS = {3: ("x", "y", "z"), 4: ("w", "x", "y", "z")}


def vector(values, prefix: str, n: int) -> tuple:
    """(values[prefix_x], …) as floats, for a 3-vector (x, y, z) or a quaternion (w, x, y, z)."""
    return tuple(float(values[f"{prefix}_{c}"]) for c in COMPONENTS[n])
