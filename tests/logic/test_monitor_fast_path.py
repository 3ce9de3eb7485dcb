"""The monitor's fast path (issue 17) against the implementation it replaced, kept here as the reference.

The replaced code: windows by van Herk / Gil-Werman on freshly padded copies, bounded until by one pass
per step of the window and unbounded until by a Python loop, linear atoms and region slacks by matrix
products.  The new code must give the same signals: bit for bit where only min/max are involved (windows,
until), to 1e-12 where sums of products are (linear atoms, slacks of tilted faces).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtlmilp.geometry import Polytope
from mtlmilp.logic import Monitor
from mtlmilp.logic import monitor as monitor_module

from strategies import formulas, trajectories


# --- the replaced implementation -----------------------------------------------------------------------
def _old_sliding(x, width, op):
    n = x.size
    if width == 1:
        return x.copy()
    blocks = -(-n // width)
    padded = np.full(blocks * width, np.inf if op is np.minimum else -np.inf)
    padded[:n] = x
    grid = padded.reshape(blocks, width)
    prefix = op.accumulate(grid, axis=1).reshape(-1)
    suffix = op.accumulate(grid[:, ::-1], axis=1)[:, ::-1].reshape(-1)
    count = n - width + 1
    return op(suffix[:count], prefix[width - 1 : width - 1 + count])


def _old_window(x, lo, hi, op):
    T = x.size
    identity = np.inf if op is np.minimum else -np.inf
    if hi is None:
        out = np.full(T, identity)
        if lo < T:
            out[: T - lo] = op.accumulate(x[::-1])[::-1][lo:]
        return out
    padded = np.full(T + hi + 1, identity)
    padded[:T] = x
    return _old_sliding(padded, hi - lo + 1, op)[lo : lo + T]


def _old_until(left, right, lo, hi):
    T = left.size
    if hi is None:
        u0, acc = np.empty(T), -math.inf
        lv, rv = left.tolist(), right.tolist()
        for k in range(T - 1, -1, -1):
            acc = max(rv[k], min(lv[k], acc))
            u0[k] = acc
        shifted = np.full(T, -np.inf)
        if lo < T:
            shifted[: T - lo] = u0[lo:]
        return shifted if lo == 0 else np.minimum(_old_window(left, 0, lo - 1, np.minimum), shifted)
    hi = min(hi, T - 1)
    out = np.full(T, -np.inf)
    if lo > hi:
        return out
    run_min = np.full(T, np.inf)
    l_pad = np.concatenate([left, np.full(hi + 1, np.inf)])
    r_pad = np.concatenate([right, np.full(hi + 1, -np.inf)])
    for d in range(hi + 1):
        if d >= lo:
            np.maximum(out, np.minimum(r_pad[d : d + T], run_min), out=out)
        np.minimum(run_min, l_pad[d : d + T], out=run_min)
    return out


def _signals(values, specials, draw_T, data):
    T = data.draw(draw_T)
    x = np.array(data.draw(st.lists(values, min_size=T, max_size=T)), dtype=float)
    mask = np.array(data.draw(st.lists(st.booleans(), min_size=T, max_size=T)), dtype=bool)
    x[mask & (np.arange(T) % 3 == 0)] = specials
    return x


_values = st.integers(-6, 6).map(lambda k: k / 2)  # many ties
_bounds = st.tuples(st.integers(0, 30), st.one_of(st.none(), st.integers(0, 30)))


@settings(max_examples=250, deadline=None)
@given(st.data(), _bounds, st.sampled_from([np.minimum, np.maximum]))
def test_window_is_the_old_window_bit_for_bit(data, bounds, op):
    lo, extra = bounds
    x = _signals(_values, -op.identity if op.identity is not None else np.inf, st.integers(1, 40), data)
    hi = None if extra is None else lo + extra
    new, old = monitor_module._window(x, lo, hi, op), _old_window(x, lo, hi, op)
    assert new.shape == old.shape and np.array_equal(new, old)


@pytest.mark.slow
@settings(max_examples=250, deadline=None)
@given(st.data(), _bounds)
def test_until_is_the_old_until_bit_for_bit(data, bounds):
    lo, extra = bounds
    left = _signals(_values, np.inf, st.integers(1, 40), data)
    right = _signals(_values, -np.inf, st.just(left.size), data)
    hi = None if extra is None else lo + extra
    new, old = monitor_module._until(left, right, lo, hi), _old_until(left, right, lo, hi)
    assert np.array_equal(new, old), (lo, hi)


@pytest.mark.parametrize("lo, hi", [(0, 100), (3, 250), (0, None), (7, None), (0, 1), (40, 41)])
def test_until_and_windows_on_a_long_trajectory(lo, hi):
    rng = np.random.default_rng(lo)
    left, right = rng.normal(size=5000), rng.normal(size=5000)
    assert np.array_equal(monitor_module._until(left, right, lo, hi), _old_until(left, right, lo, hi))
    for op in (np.minimum, np.maximum):
        assert np.array_equal(monitor_module._window(left, lo, hi, op), _old_window(left, lo, hi, op))


# random tilted faces as well as boxes: their slacks are sums of products
_RNG = np.random.default_rng(17)
REGIONS = {
    "a": Polytope.box([-1.0, -1.0], [1.0, 1.0], "a"),
    "b": Polytope(_RNG.normal(size=(5, 2)), _RNG.uniform(0.5, 2.0, size=5), "b"),
    "c": Polytope(_RNG.normal(size=(3, 2)), _RNG.uniform(-0.5, 1.0, size=3), "c"),
}


def _old_evaluate(formula, Y, semantics):
    """The whole monitor with the replaced window, until and slack code (linear atoms: see below)."""
    with pytest.MonkeyPatch.context() as m:
        m.setattr(monitor_module, "_window", _old_window)
        m.setattr(monitor_module, "_until", _old_until)
        m.setattr(Polytope, "_margin", lambda self, Y: (self.b[None, :] - Y @ self.A.T).min(axis=1))
        mon = Monitor(formula, REGIONS, 0.5, semantics=semantics)
        result = mon.evaluate(Y, allow_partial=True)
    return result


@settings(max_examples=120, deadline=None)
@given(formulas(max_leaves=8, max_hi_halves=6), trajectories(min_len=1, max_len=30),
       st.sampled_from(["margin", "euclidean"]))
def test_monitor_signals_agree_with_the_replaced_code(f, Y, semantics):
    Y = Y + np.linspace(0.0, 0.013, Y.shape[0])[:, None]  # off the quarter grid: tilted faces round
    new = Monitor(f, REGIONS, 0.5, semantics=semantics).evaluate(Y, allow_partial=True)
    old = _old_evaluate(f, Y, semantics)
    assert list(new.signals) == list(old.signals)
    for node in new.signals:
        a, b = new.signals[node], old.signals[node]
        both_finite = np.isfinite(a) & np.isfinite(b)
        assert np.array_equal(np.isfinite(a), np.isfinite(b)) and np.array_equal(a[~both_finite], b[~both_finite])
        np.testing.assert_allclose(a[both_finite], b[both_finite], rtol=0, atol=1e-12)


def test_linear_atoms_agree_with_the_matrix_product():
    rng = np.random.default_rng(3)
    Y = rng.normal(size=(10_000, 3)) * 5
    mon = Monitor("2.5*x - 0.5*y + 3*z <= 1.25", None, 0.5, output_names=("x", "y", "z"))
    expected = 1.25 - Y @ np.array([2.5, -0.5, 3.0])
    np.testing.assert_allclose(mon.evaluate(Y).signal, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("T", [1, 7, 3000])
def test_margin_and_slacks_agree_bit_for_bit_and_with_the_matrix_product(T):
    rng = np.random.default_rng(T)
    Y = rng.normal(size=(T, 2)) * 3
    for poly in REGIONS.values():
        old = poly.b[None, :] - Y @ poly.A.T
        np.testing.assert_allclose(poly.slacks(Y), old, rtol=0, atol=1e-12)
        assert np.array_equal(poly.margin(Y), poly.slacks(Y).min(axis=1))  # the witness's face is the margin's
        assert poly.margin(Y[0]) == poly.slacks(Y[0]).min()
