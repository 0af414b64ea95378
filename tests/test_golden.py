"""Golden-section search: against a dense grid, the exact counts of REFERENCE.md section 6, the tie rule."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.mapping.golden import PHI, golden_section


def expected_iterations(width: float, eps: float) -> int:
    """Smallest n with width * phi^n < eps."""
    n = 0
    while width * PHI**n >= eps:
        n += 1
    return n


TRANSFORMS = {"identity": lambda y: y, "log1p": np.log1p, "sqrt": np.sqrt, "atan": np.arctan}


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    a=st.floats(-5, 5),
    width=st.floats(0.05, 10),
    where=st.floats(-0.3, 1.3),
    left=st.tuples(st.floats(1, 100), st.floats(0.5, 2.5)),
    right=st.tuples(st.floats(1, 100), st.floats(0.5, 2.5)),
    transform=st.sampled_from(sorted(TRANSFORMS)),
    eps=st.sampled_from([1e-3, 1e-2, 5e-2]),
)
def test_golden_matches_dense_grid_on_unimodal_functions(a, width, where, left, right, transform, eps):
    """Strictly unimodal: an increasing transform of different power laws left and right of c.

    Steep enough (scale >= 1, power <= 2.5) that points eps/4 from c differ by more than the tie
    tolerance, so a tie can never cut the minimizer out of the bracket.
    """
    b = a + width
    c = a + where * width  # the minimizer, possibly outside [a, b]: then f is monotone on it

    def f(x):
        d = np.asarray(x, dtype=float) - c
        y = np.where(d < 0, left[0] * np.abs(d) ** left[1], right[0] * np.abs(d) ** right[1])
        return TRANSFORMS[transform](y)

    grid = np.linspace(a, b, 20001)
    x_grid = grid[np.argmin(f(grid))]
    seen: list[float] = []
    k, iters, evals = golden_section(lambda x: seen.append(float(f(x))) or seen[-1], a, b, eps)
    assert a <= k <= b
    # the minimizer stays inside the final bracket (narrower than eps) whose midpoint is k
    assert abs(k - x_grid) <= eps / 2 + width / 20000 + 1e-9
    assert evals == len(seen)
    values = np.sort(seen)
    if np.all(np.diff(values) > 1e-12):  # no two values equal, so no tie can have happened
        assert iters == expected_iterations(width, eps)
        assert evals == iters + 1  # one new evaluation per iteration after the first
    else:  # ties narrow faster and cost one more evaluation each
        assert iters <= expected_iterations(width, eps) and iters + 1 <= evals <= 2 * iters


def test_width_one_eps_001_is_ten_iterations_eleven_evaluations():
    calls = []

    def f(x):
        calls.append(x)
        return (x - 0.8123) ** 2

    k, iters, evals = golden_section(f, 0.5, 1.5, 0.01)
    assert (iters, evals, len(calls)) == (10, 11, 11)
    assert abs(k - 0.8123) < 0.005
    assert len(set(calls)) == 11  # every evaluation is at a new point: the interior point is reused


def test_tie_keeps_the_inner_bracket_and_costs_one_more_evaluation():
    """A function symmetric about the midpoint ties at every step: [a, b] -> [x1, x2] each time."""
    calls = []

    def f(x):
        calls.append(x)
        return (x - 1.0) ** 2

    k, iters, evals = golden_section(f, 0.5, 1.5, 0.01)
    n = 0
    while (2 * PHI - 1) ** n >= 0.01:  # [x1, x2] is (2 phi - 1) of [a, b]
        n += 1
    assert iters == n and evals == 2 * n == len(calls)
    assert k == pytest.approx(1.0, abs=1e-12)


def test_constant_function_ties_to_the_midpoint():
    k, _, _ = golden_section(lambda x: 3.0, 0.5, 1.5, 0.01)
    assert k == pytest.approx(1.0, abs=1e-12)


def test_one_tie_then_normal_steps():
    """A plateau only around the first two points: exactly one tie, so one extra evaluation."""
    x1, x2 = 1.5 - PHI, 0.5 + PHI

    def f(x):
        return 0.0 if abs(x - x1) < 1e-9 or abs(x - x2) < 1e-9 else (x - 0.9) ** 2 + 0.5

    k, iters, evals = golden_section(f, 0.5, 1.5, 0.01)
    width_after_tie = x2 - x1
    assert iters == 1 + expected_iterations(width_after_tie, 0.01)
    assert evals == iters + 2  # 2 to start, 2 after the tie, then 1 per iteration
    assert x1 <= k <= x2


def test_invalid_interval_is_refused():
    with pytest.raises(ValueError, match="a < b"):
        golden_section(lambda x: x, 1.0, 1.0, 0.01)
