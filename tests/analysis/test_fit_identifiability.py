"""The identifiability analysis on residuals known in closed form: two
parameters that enter only as a product, and a third on its own."""

import math

import numpy as np
import pytest

from hpm.analysis.fit.identifiability import identifiability, jacobian, linearised_profile
from hpm.analysis.fit.candidates import Candidate

# x1 and x2 enter only as the product x1 x2; x3 alone. Log scales with
# different ranges, so the null direction in unit coordinates is not (1, -1).
PARAMETERS = [Candidate("a", 0.5, 4.0, "log", "test range for a", 1.0),
              Candidate("b", 0.1, 10.0, "log", "test range for b", 1.0),
              Candidate("c", 1.0, 3.0, "linear", "test range for c", 2.0)]
LOG_RANGE = np.array([math.log(8.0), math.log(100.0)])


def residuals(u):
    x1, x2, x3 = (p.from_unit(v) for p, v in zip(PARAMETERS, u))
    return np.array([math.log(x1 * x2 / 2.0), math.log(x1 * x2 / 2.2), math.log(x3 / 2.0)])


def batch(points):
    return [residuals(u) for u in points]


# The least-squares optimum: x1 x2 = sqrt(2 * 2.2), x3 = 2.
U0 = np.array([PARAMETERS[0].to_unit(1.0), PARAMETERS[1].to_unit(math.sqrt(4.4)), 0.5])


def test_finite_differences_match_the_hand_jacobian():
    # d log(x1 x2) / du_j = log range of x_j; d log(x3) / du3 = 2 / x3 at x3 = 2
    hand = np.array([[LOG_RANGE[0], LOG_RANGE[1], 0.0], [LOG_RANGE[0], LOG_RANGE[1], 0.0],
                     [0.0, 0.0, 1.0]])
    J, r0 = jacobian(batch, U0, np.full(3, 1e-4))
    np.testing.assert_allclose(r0, residuals(U0))
    # the grid rounding of from_unit (10 digits) limits the central difference
    np.testing.assert_allclose(J, hand, rtol=1e-4, atol=1e-5)
    forward, _ = jacobian(batch, U0, np.full(3, 1e-4), central=False)
    np.testing.assert_allclose(forward, hand, rtol=1e-3, atol=1e-3)


def test_a_step_past_a_bound_goes_the_other_way():
    at_top = np.array([1.0, 0.0, 0.5])
    J, _ = jacobian(batch, at_top, np.full(3, 1e-4))
    np.testing.assert_allclose(J[0, :2], LOG_RANGE, rtol=1e-3)


def test_the_product_is_the_null_direction():
    J, _ = jacobian(batch, U0, np.full(3, 1e-4))
    ident = identifiability(J, [p.key for p in PARAMETERS])
    # singular values: |grad log(x1 x2)| * sqrt(2) rows, the x3 row, and zero
    np.testing.assert_allclose(ident.singular_values[:2],
                               [math.sqrt(2) * np.linalg.norm(LOG_RANGE), 1.0], rtol=1e-4)
    assert ident.singular_values[2] < 1e-6 * ident.singular_values[0]
    assert ident.null == [2]
    # x1 x2 constant: L1 du1 + L2 du2 = 0, direction (L2, -L1, 0) / |L|
    hand = np.array([LOG_RANGE[1], -LOG_RANGE[0], 0.0]) / np.linalg.norm(LOG_RANGE)
    null = ident.directions[:, 2]
    assert abs(abs(null @ hand) - 1.0) < 1e-6
    # the narrower log range moves further along it: a is the worst determined
    assert ident.worst == 0
    names = [n for n, _ in ident.combination(2)]
    assert names == ["a", "b"]
    # a and b are determined only along their product; c alone
    assert ident.rank == 2
    np.testing.assert_allclose(ident.determined_share,
                               [LOG_RANGE[0] / np.linalg.norm(LOG_RANGE),
                                LOG_RANGE[1] / np.linalg.norm(LOG_RANGE), 1.0], rtol=1e-6)
    np.testing.assert_allclose(ident.sensitivity, [math.sqrt(2) * LOG_RANGE[0],
                                                   math.sqrt(2) * LOG_RANGE[1], 1.0], rtol=1e-4)


def test_the_profile_along_the_product_is_flat_where_b_can_compensate():
    J, r0 = jacobian(batch, U0, np.full(3, 1e-4))
    ident = identifiability(J, [p.key for p in PARAMETERS])
    grid = np.linspace(0.0, 1.0, 5)
    points, predicted = linearised_profile(J, r0, U0, ident.worst, grid)
    for u, g in zip(points, predicted):
        assert u[0] in grid
        # b re-fitted keeps the product: the residuals are those of the optimum
        np.testing.assert_allclose(residuals(u), r0, atol=1e-4)
        assert g == pytest.approx(float(r0 @ r0), abs=1e-6)
    np.testing.assert_allclose(r0, [math.log(math.sqrt(4.4) / 2.0),
                                    math.log(math.sqrt(4.4) / 2.2), 0.0], atol=1e-9)


def test_the_profile_of_an_undetermined_parameter_leaves_the_others_at_the_optimum():
    """More parameters than residuals, away from an optimum, and parameter 2
    moving no residual: its profile keeps every other coordinate (a re-fit
    that also descended would zero the linear model far away and clip that
    back to the cube) and predicts the objective at ``u0`` all along."""
    rng = np.random.default_rng(7)
    J = rng.normal(scale=0.5, size=(4, 9))
    J[:, 2] = 0.0
    r0 = rng.normal(scale=0.5, size=4)
    u0 = rng.uniform(0.2, 0.8, size=9)
    grid = np.linspace(0.0, 1.0, 7)
    points, predicted = linearised_profile(J, r0, u0, 2, grid)
    for x, u, g in zip(grid, points, predicted):
        assert u[2] == x
        np.testing.assert_allclose(np.delete(u, 2), np.delete(u0, 2), atol=1e-12)
        assert g == pytest.approx(float(r0 @ r0), rel=1e-12)


def test_the_profile_compensates_within_the_cube():
    """A determined parameter: the re-fit undoes at most what its move does
    (the zero re-fit is feasible) and every point lies in the unit cube."""
    rng = np.random.default_rng(8)
    J = rng.normal(scale=2.0, size=(4, 9))
    r0 = rng.normal(scale=0.5, size=4)
    u0 = rng.uniform(0.2, 0.8, size=9)
    points, _ = linearised_profile(J, r0, u0, 2, np.linspace(0.0, 1.0, 7))
    for u in points:
        assert np.all((0.0 <= u) & (u <= 1.0))
        moved = J[:, 2] * (u[2] - u0[2])
        assert np.sum((J @ (u - u0)) ** 2) <= float(moved @ moved) + 1e-12


def test_the_linearised_sd_is_the_spread_of_least_squares_estimates():
    """A linear model with noise of sd 0.01 on 200 residuals: the relative
    sd the analysis gives each parameter against 2000 least-squares fits of
    noisy data (the prior is negligible at this precision); the product
    x1 x2 leaves x1 and x2 undetermined, x3 determined."""
    rng = np.random.default_rng(5)
    m, sd = 200, 0.01
    A = np.column_stack([np.ones(m), np.linspace(0, 1, m), np.sin(np.linspace(0, 6, m))])
    u0 = np.array([0.4, 0.5, 0.6])
    spans = np.array([3.0, 5.0, 0.2])
    values = np.array([10.0, 20.0, 4.0])
    ident = identifiability(A, ["p", "q", "r"], residual_sd=np.full(m, sd), values=values,
                            spans=spans)
    fits = np.array([np.linalg.lstsq(A, A @ u0 + sd * rng.standard_normal(m), rcond=None)[0]
                     for _ in range(2000)])
    empirical = fits.std(axis=0) * spans / values
    np.testing.assert_allclose(ident.relative_sd, empirical, rtol=0.06)
    assert ident.determined == [n for n, s in zip("pqr", empirical) if s <= 0.01]

    J, _ = jacobian(batch, U0, np.full(3, 1e-4))
    spans = [p.unit_span(p.from_unit(u)) for p, u in zip(PARAMETERS, U0)]
    values = [p.from_unit(u) for p, u in zip(PARAMETERS, U0)]
    ident = identifiability(J, "abc", residual_sd=np.full(3, 1e-3), values=values, spans=spans)
    assert ident.determined == ["c"], ident.relative_sd
