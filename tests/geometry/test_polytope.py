"""Polytopes: normalisation, boxes, margin, exact signed distance, bloat/shrink, checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from mtlmilp import Polytope, RegionError


def test_rows_are_normalised_to_unit_length():
    P = Polytope([[3.0, 4.0], [0.0, -2.0]], [10.0, 1.0])
    np.testing.assert_allclose(np.linalg.norm(P.A, axis=1), 1.0)
    np.testing.assert_allclose(P.A, [[0.6, 0.8], [0.0, -1.0]])
    np.testing.assert_allclose(P.b, [2.0, 0.5])
    # The slack of a row is then the Euclidean distance to its hyperplane.
    assert P.slacks([0.0, 0.0])[0] == pytest.approx(2.0)
    assert not P.A.flags.writeable and not P.b.flags.writeable


def test_box_faces():
    B = Polytope.box([0.0, -1.0], [2.0, 3.0], name="goal")
    # faces ordered +e0, -e0, +e1, -e1
    np.testing.assert_array_equal(B.A, [[1, 0], [-1, 0], [0, 1], [0, -1]])
    np.testing.assert_array_equal(B.b, [2.0, 0.0, 3.0, 1.0])
    assert (B.dim, B.n_faces, B.name) == (2, 4, "goal")
    assert B == Polytope([[1, 0], [-1, 0], [0, 1], [0, -1]], [2, 0, 3, 1])
    assert B.bounding_box()[0].tolist() == [0.0, -1.0] and B.bounding_box()[1].tolist() == [2.0, 3.0]


def test_box_vertices_counter_clockwise():
    V = Polytope.box([0.0, -1.0], [2.0, 3.0]).vertices()
    assert sorted(map(tuple, V.tolist())) == [(0.0, -1.0), (0.0, 3.0), (2.0, -1.0), (2.0, 3.0)]
    # Counter-clockwise: the shoelace area is positive.
    x, y = V[:, 0], V[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(8.0)
    tri = Polytope([[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]], [1.0, 0.0, 0.0])
    assert sorted(map(tuple, tri.vertices().tolist())) == [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0)]
    with pytest.raises(RegionError, match="only computed for 2-D polytopes, this one is 3-D"):
        Polytope.box([0, 0, 0], [1, 1, 1]).vertices()
    with pytest.raises(RegionError, match="unbounded"):
        Polytope([[1.0, 0.0]], [1.0]).vertices()


def test_margin_is_vectorised():
    B = Polytope.box([-1.0, -1.0], [1.0, 1.0])
    Y = np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0], [2.0, 2.0], [1.0, -1.0]])
    m = B.margin(Y)
    assert m.shape == (5,)
    np.testing.assert_allclose(m, [1.0, 0.5, -2.0, -1.0, 0.0])
    assert B.margin([0.5, 0.0]) == 0.5 and isinstance(B.margin([0.5, 0.0]), float)
    for point, value in zip(Y, m):
        assert B.margin(point) == value
    np.testing.assert_array_equal(B.contains(Y), [True, True, False, False, True])


def test_points_of_the_wrong_dimension():
    with pytest.raises(RegionError, match=r"region 'a' is 2-dimensional, points have shape \(3,\)"):
        Polytope.box([0, 0], [1, 1], name="a").margin([1.0, 2.0, 3.0])


def _random_polytope(rng, dim, faces):
    """Halfspaces around a centre (each at a positive distance), plus a box so it is bounded."""
    centre = rng.uniform(-2, 2, dim)
    normals = rng.normal(size=(faces, dim)) * rng.uniform(0.2, 3.0, (faces, 1))  # not unit length
    offsets = rng.uniform(0.2, 2.0, faces) * np.linalg.norm(normals, axis=1)
    A = np.vstack([normals, np.eye(dim), -np.eye(dim)])
    b = np.concatenate([normals @ centre + offsets, centre + 3.0, -(centre - 3.0)])
    return Polytope(A, b), centre


def _projection_distance(P, y, centre):
    """min |z - y| s.t. A z <= b by SLSQP (independent of Polytope.distance).

    SLSQP sometimes stops early ("positive directional derivative"), so it is
    started from two points and the closest *feasible* answer is kept.
    """
    best = math.inf
    for x0 in (np.clip(y, centre - 3.0, centre + 3.0), centre):
        res = minimize(
            lambda z: 0.5 * np.sum((z - y) ** 2), x0=x0, jac=lambda z: z - y,
            constraints=[{"type": "ineq", "fun": lambda z: P.b - P.A @ z, "jac": lambda z: -P.A}],
            method="SLSQP", options={"ftol": 1e-12, "maxiter": 500},
        )
        if np.all(P.A @ res.x <= P.b + 1e-8):
            best = min(best, float(np.linalg.norm(res.x - y)))
    assert math.isfinite(best), "SLSQP found no feasible point"
    return best


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([2, 3]), st.integers(3, 6))
def test_signed_distance_against_scipy_projection(seed, dim, faces):
    rng = np.random.default_rng(seed)
    P, centre = _random_polytope(rng, dim, faces)
    Y = centre + rng.uniform(-5, 5, (6, dim))
    sd = P.signed_distance(Y)
    m = P.margin(Y)
    for y, s, mi in zip(Y, sd, m):
        if mi >= 0:
            assert s == pytest.approx(mi)  # inside: the margin (distance to the nearest face)
        else:
            assert s == pytest.approx(-_projection_distance(P, y, centre), abs=1e-6)
            assert s <= mi + 1e-12  # the margin is a lower bound of the distance
    assert P.signed_distance(Y[0]) == pytest.approx(sd[0])


def test_signed_distance_by_hand():
    B = Polytope.box([-1.0, -1.0], [1.0, 1.0])
    Y = np.array([[2.0, 2.0], [4.0, 0.0], [0.0, 0.25], [1.0, 1.0]])
    np.testing.assert_allclose(B.signed_distance(Y), [-math.sqrt(2), -3.0, 0.75, 0.0])
    np.testing.assert_allclose(B.distance(Y), [math.sqrt(2), 3.0, 0.0, 0.0])


def test_bloat_and_shrink():
    B = Polytope.box([0.0, 0.0], [4.0, 2.0])
    assert B.bloat(0.5) == Polytope.box([-0.5, -0.5], [4.5, 2.5])
    assert B.shrink(0.5) == Polytope.box([0.5, 0.5], [3.5, 1.5])
    assert B.bloat(0.5).shrink(0.5) == B
    # The margin moves by exactly r (rows are unit length).
    Y = np.array([[1.0, 1.0], [5.0, 1.0], [-1.0, -3.0]])
    np.testing.assert_allclose(B.bloat(0.3).margin(Y), B.margin(Y) + 0.3)
    np.testing.assert_allclose(B.shrink(0.3).margin(Y), B.margin(Y) - 0.3)
    tilted = Polytope([[1.0, 1.0], [-2.0, 0.0], [0.0, -5.0]], [2.0, 0.0, 0.0])
    np.testing.assert_allclose(tilted.bloat(1.0).b, tilted.b + 1.0)
    # Shrinking past the inradius (1 for a 2-wide strip) leaves nothing.
    assert not B.shrink(0.99).is_empty()
    assert B.shrink(1.01).is_empty()
    with pytest.raises(RegionError, match="is empty: no point satisfies all 4 faces"):
        B.shrink(1.5).require_nonempty()


def test_empty_box_raises():
    with pytest.raises(RegionError, match="region 'g' is empty: lower bound 3 exceeds upper bound 1 in dimension 1"):
        Polytope.box([0.0, 3.0], [1.0, 1.0], name="g")
    with pytest.raises(RegionError, match="`lo` has 2 entries, `hi` has 3"):
        Polytope.box([0.0, 0.0], [1.0, 1.0, 1.0])


def test_malformed_polytopes_raise():
    with pytest.raises(RegionError, match="row 1 of `A` is zero"):
        Polytope([[1.0, 0.0], [0.0, 0.0]], [1.0, 1.0])
    with pytest.raises(RegionError, match="`b` has 1 entries, `A` has 2 rows"):
        Polytope([[1.0, 0.0], [0.0, 1.0]], [1.0])
    with pytest.raises(RegionError, match="must be finite"):
        Polytope([[1.0, 0.0]], [np.inf])


@pytest.mark.parametrize(
    "A, b, empty, bounded",
    [
        ([[1, 0], [-1, 0], [0, 1], [0, -1]], [1, 1, 1, 1], False, True),  # square
        ([[1, 0], [-1, 0]], [1, 1], False, False),  # strip
        ([[1, 0]], [0], False, False),  # half-plane
        ([[1, 0], [-1, 0]], [-1, 0], True, False),  # x <= -1 and x >= 0
        ([[1, 1], [-1, 0], [0, -1]], [1, 0, 0], False, True),  # triangle
        ([[1, 1], [-1, -1], [1, -1], [-1, 1]], [0, 0, 0, 0], False, True),  # a single point
        ([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], [1, 1, 1, 1], False, False),  # 3-D prism
    ],
)
def test_is_empty_and_is_bounded(A, b, empty, bounded):
    P = Polytope(A, b)
    assert P.is_empty() == empty
    assert P.is_bounded() == bounded
    if not bounded:
        with pytest.raises(RegionError, match="is unbounded"):
            P.require_bounded()
