"""Golden-section search exactly as REFERENCE.md section 6, as an ask/tell state machine.

The compiled kernels and plain Python drive the same two functions, so the search the mapper runs
is the search the tests check. State `st` (9,): a, b, x1, x2, f1, f2, phase, iterations, evaluations.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

PHI = (np.sqrt(5.0) - 1.0) / 2.0
TIE = 1e-12  # D(x1) and D(x2) closer than this are a tie
_A, _B, _X1, _X2, _F1, _F2, _PHASE, _ITERS, _EVALS = range(9)
_WANT_F1_THEN_F2, _WANT_F2_THEN_REDUCE, _WANT_F1, _WANT_F2 = 0.0, 1.0, 2.0, 3.0
STATE_SIZE = 9


@njit(cache=True, nogil=True)
def golden_begin(st: np.ndarray, a: float, b: float) -> float:
    """Start a search of [a, b] in st (9,); returns the first point to evaluate (x1)."""
    st[_ITERS], st[_EVALS] = 0.0, 0.0
    return _bracket(st, a, b)


@njit(cache=True, nogil=True)
def _bracket(st: np.ndarray, a: float, b: float) -> float:
    """Set the bracket [a, b] with both interior points to be evaluated; returns x1."""
    st[_A], st[_B] = a, b
    st[_X1] = b - PHI * (b - a)
    st[_X2] = a + PHI * (b - a)
    st[_PHASE] = _WANT_F1_THEN_F2
    return st[_X1]


@njit(cache=True, nogil=True)
def golden_tell(st: np.ndarray, fx: float, eps: float) -> float:
    """Report f at the point last asked for; returns the next point to evaluate, or NaN when done."""
    st[_EVALS] += 1.0
    phase = st[_PHASE]
    if phase == _WANT_F1_THEN_F2:
        st[_F1] = fx
        st[_PHASE] = _WANT_F2_THEN_REDUCE
        return st[_X2]
    if phase == _WANT_F1:
        st[_F1] = fx
    else:
        st[_F2] = fx
    st[_ITERS] += 1.0
    a, b, x1, x2, f1, f2 = st[_A], st[_B], st[_X1], st[_X2], st[_F1], st[_F2]
    if f1 - f2 > TIE:  # minimum in [x1, b]; old x2 becomes the new x1
        st[_A], st[_X1], st[_F1] = x1, x2, f2
        if b - x1 < eps or x1 <= a:  # x1 <= a: the bracket cannot shrink (eps below float resolution)
            return np.nan
        st[_X2] = x1 + PHI * (b - x1)
        st[_PHASE] = _WANT_F2
        return st[_X2]
    if f2 - f1 > TIE:  # minimum in [a, x2]; old x1 becomes the new x2
        st[_B], st[_X2], st[_F2] = x2, x1, f1
        if x2 - a < eps or x2 >= b:
            return np.nan
        st[_X1] = x2 - PHI * (x2 - a)
        st[_PHASE] = _WANT_F1
        return st[_X1]
    st[_A], st[_B] = x1, x2  # tie: keep [x1, x2], both interior points are new
    if x2 - x1 < eps or (x1 <= a and x2 >= b):
        return np.nan
    return _bracket(st, x1, x2)


@njit(cache=True, nogil=True)
def golden_result(st: np.ndarray) -> float:
    """k* = midpoint of the final bracket."""
    return 0.5 * (st[_A] + st[_B])


def golden_section(f: Callable[[float], float], a: float, b: float, eps: float = 0.01) -> tuple[float, int, int]:
    """Minimize a unimodal f on [a, b]: (k*, iterations, evaluations). For use from Python."""
    if not (np.isfinite(a) and np.isfinite(b) and a < b and eps > 0):
        raise ValueError(f"golden_section needs finite a < b and eps > 0, got a={a}, b={b}, eps={eps}")
    st = np.empty(STATE_SIZE)
    x = golden_begin(st, a, b)
    while not np.isnan(x):
        x = golden_tell(st, float(f(x)), eps)
    return golden_result(st), int(st[_ITERS]), int(st[_EVALS])
