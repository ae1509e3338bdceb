"""Attitude error vector used by the control laws (thesis §3.1, eq 3.6).

The thesis does not say whether the vector part of q_err is sign-flipped when
w_err < 0. Two conventions, a parameter of every controller:

* ``shortest``: v = sign(w_err)·v_err, i.e. always rotate the short way
  (the usual choice in the attitude-control literature);
* ``raw``: v = v_err as integrated (the thesis's fuzzy input
  1 − |1 − 2·acos(w_err)/π| hints at this: it treats w_err < 0 as a large error).

docs/control_conventions.md records which reproduces Table 5.2 better.
"""
from __future__ import annotations

import numpy as np

ERROR_SIGNS = ("shortest", "raw")


def error_vector(q_err, convention: str) -> np.ndarray:
    """Vector part of q_err under the chosen sign convention."""
    q_err = np.asarray(q_err, dtype=float)
    if convention == "raw":
        return q_err[1:].copy()
    if convention == "shortest":
        return q_err[1:] * (-1.0 if q_err[0] < 0.0 else 1.0)
    raise ValueError(f"error_sign={convention!r}: must be one of {ERROR_SIGNS}")


def error_vector_floats(q_err, convention: str) -> tuple:
    """:func:`error_vector` of a 4-sequence of floats, as a tuple of floats (the same values)."""
    w, x, y, z = q_err
    if convention == "raw":
        return (x, y, z)
    if convention == "shortest":
        sign = -1.0 if w < 0.0 else 1.0
        return (x * sign, y * sign, z * sign)
    raise ValueError(f"error_sign={convention!r}: must be one of {ERROR_SIGNS}")
