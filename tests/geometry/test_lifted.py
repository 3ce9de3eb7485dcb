"""LiftedPolytope (issue 23): a polytope stored on the few coordinates it reads agrees with its dense copy."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from mtlmilp import Polytope
from mtlmilp.errors import RegionError
from mtlmilp.geometry.lifted import LiftedPolytope


def _pair(d=0.5):
    A = np.array([[1, 0, -1, 0], [-1, 0, 1, 0], [0, 1, 0, -1], [0, -1, 0, 1]], float)
    return Polytope(A, np.full(4, d), "sep")


def _dense(lifted: LiftedPolytope) -> Polytope:
    A = np.zeros((lifted.n_faces, lifted.dim))
    A[:, lifted.columns] = lifted.base.A
    return Polytope(A, lifted.base.b, lifted.name)


@pytest.mark.parametrize("seed", range(5))
def test_measures_agree_with_the_dense_polytope(seed):
    rng = np.random.default_rng(seed)
    cols = rng.choice(12, size=4, replace=False)
    lifted = LiftedPolytope(_pair(), cols, 12, "sep.a.b")
    dense = _dense(lifted)
    Y = rng.normal(size=(30, 12))
    assert np.allclose(lifted.A, dense.A) and lifted.dim == 12 and lifted.n_faces == 4
    assert np.allclose(lifted.slacks(Y), dense.slacks(Y))
    assert np.allclose(lifted.margin(Y), dense.margin(Y))
    assert np.allclose(lifted.signed_distance(Y), dense.signed_distance(Y))
    assert lifted.chebyshev()[1] == pytest.approx(dense.chebyshev()[1], abs=1e-7)
    assert not lifted.is_bounded() and not dense.is_bounded()
    lo, hi = lifted.bounding_box()
    d_lo, d_hi = dense.bounding_box()
    assert np.allclose(lo, d_lo) and np.allclose(hi, d_hi)
    for grown, ref in ((lifted.bloat(0.2), dense.bloat(0.2)), (lifted.shrink(0.1), dense.shrink(0.1))):
        assert isinstance(grown, LiftedPolytope) and np.allclose(grown.margin(Y), ref.margin(Y))
    twin = LiftedPolytope(lifted.base, cols, 12)
    assert lifted == twin and hash(lifted) == hash(twin) and lifted != lifted.bloat(0.1)
    back = pickle.loads(pickle.dumps(lifted))
    assert back == lifted and np.allclose(back.margin(Y), lifted.margin(Y))


def test_restricted_keeps_the_columns_it_reads():
    lifted = LiftedPolytope(_pair(), [6, 7, 2, 3], 10)
    small = lifted.restricted([2, 3, 6, 7])  # a group of two agents: dense in its 4 outputs
    Y = np.random.default_rng(1).normal(size=(8, 10))
    assert np.allclose(small.margin(Y[:, [2, 3, 6, 7]]), lifted.margin(Y))
    big = lifted.restricted(list(range(10)))  # not much larger than its 4 columns: dense
    assert np.allclose(big.margin(Y), lifted.margin(Y))
    with pytest.raises(RegionError, match="outside the kept"):
        lifted.restricted([2, 3])


def test_bad_columns_are_refused():
    with pytest.raises(RegionError, match="distinct columns"):
        LiftedPolytope(_pair(), [0, 0, 1, 2], 5)
    with pytest.raises(RegionError, match="distinct columns"):
        LiftedPolytope(_pair(), [0, 1, 2, 5], 5)


def test_distance_by_cached_projections_matches_one_face_set_at_a_time():
    rng = np.random.default_rng(3)
    for _ in range(20):
        d = int(rng.integers(2, 5))
        faces = int(rng.integers(d + 1, 2 * d + 3))
        P = Polytope(rng.normal(size=(faces, d)), rng.uniform(0.5, 1.5, faces))
        Y = 3 * rng.normal(size=(40, d))
        inside = np.where((P.b[None] - Y @ P.A.T).min(axis=1) >= 0, 0.0, np.inf)
        one_by_one = P._distance_by_face_sets(Y, inside, 1e-9 * (1 + np.abs(P.b).max()), False)
        assert np.allclose(P.distance(Y), one_by_one)
