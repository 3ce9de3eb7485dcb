"""The robustness monitor against independent truths (issue 2).

* a plain recursive evaluator written here from the definitions in the
  monitor's docstring (loops, no numpy), on random formulas and trajectories;
* RTAMT 0.4.10 as an oracle on linear-inequality formulas;
* hand-computed traces, one or more per operator;
* NNF and duality identities; error messages; margin vs Euclidean.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtlmilp import Polytope, RegionError, SpecError, TrajectoryError, UnknownRegionError, parse, robustness
from mtlmilp.logic import (
    Always, And, Constant, Eventually, Implies, LinearPredicate, Monitor, Not, Or, Region, Release, Until,
    horizon_steps, nnf,
)

from strategies import OUTPUT_NAMES, atoms, formulas, linear_atoms, trajectories

INF = math.inf
DT = 0.5

# Regions with rows deliberately not of unit length: the reference normalises them itself.
RAW_REGIONS = {
    "a": ([[2.0, 0.0], [-1.0, 0.0], [0.0, 3.0], [0.0, -0.5]], [2.0, 1.0, 3.0, 0.5]),  # [-1,1] x [-1,1]
    "b": ([[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]], [1.0, 0.5, 0.5]),  # triangle
    "c": ([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], [2.5, -0.5, 0.0, 2.0]),  # [0.5,2.5] x [-2,0]
}
REGIONS = {name: Polytope(A, b, name) for name, (A, b) in RAW_REGIONS.items()}


# --- the reference evaluator ---------------------------------------------------------------


def ref_margin(name, point):
    """min_i (b_i - a_i.y) / |a_i|, from the raw A, b."""
    A, b = RAW_REGIONS[name]
    best = INF
    for row, bi in zip(A, b):
        norm = math.sqrt(sum(v * v for v in row))
        slack = (bi - sum(v * p for v, p in zip(row, point))) / norm
        best = min(best, slack)
    return best


def steps(seconds):
    n = round(seconds / DT)
    assert abs(n * DT - seconds) < 1e-12
    return n


def window(interval, k, T):
    """Steps k+a .. k+b, cut at the last sample (b = inf: to the last sample)."""
    lo = k + steps(interval.lo)
    hi = T - 1 if math.isinf(interval.hi) else min(k + steps(interval.hi), T - 1)
    return range(lo, hi + 1)


def rho(f, Y, k):
    """Robustness of f at step k of Y (a list of points), straight from the definitions."""
    T = len(Y)
    if isinstance(f, Constant):
        return INF if f.value else -INF
    if isinstance(f, Region):
        return ref_margin(f.name, Y[k])
    if isinstance(f, LinearPredicate):
        point = dict(zip(OUTPUT_NAMES, Y[k]))
        return f.bound - sum(coef * point[name] for name, coef in f.terms)
    if isinstance(f, Not):
        return -rho(f.operand, Y, k)
    if isinstance(f, And):
        return min(rho(f.left, Y, k), rho(f.right, Y, k))
    if isinstance(f, Or):
        return max(rho(f.left, Y, k), rho(f.right, Y, k))
    if isinstance(f, Implies):
        return max(-rho(f.left, Y, k), rho(f.right, Y, k))
    if isinstance(f, Always):
        best = INF
        for j in window(f.interval, k, T):
            best = min(best, rho(f.operand, Y, j))
        return best
    if isinstance(f, Eventually):
        best = -INF
        for j in window(f.interval, k, T):
            best = max(best, rho(f.operand, Y, j))
        return best
    if isinstance(f, Until):
        best = -INF
        for j in window(f.interval, k, T):
            value = rho(f.right, Y, j)
            for i in range(k, j):  # the left operand on [k, j)
                value = min(value, rho(f.left, Y, i))
            best = max(best, value)
        return best
    if isinstance(f, Release):
        return -rho(Until(Not(f.left), Not(f.right), f.interval), Y, k)
    raise TypeError(type(f).__name__)


def ref_signal(f, Y):
    rows = [tuple(float(v) for v in row) for row in Y]
    return np.array([rho(f, rows, k) for k in range(len(rows))])


def assert_witness(result, Y):
    """The witness explains the value: an atom whose own robustness at its step is the formula's."""
    w = result.critical
    if w is None:  # only an empty window (value +-inf) has no deciding atom
        assert math.isinf(result.value)
        return
    assert w.value == result.value
    atom_value = rho(w.node, [tuple(r) for r in Y], w.step)
    assert atom_value == pytest.approx(result.value, abs=1e-9) or atom_value == result.value
    chain = w.chain
    assert chain[0].node == result.formula and chain[0].step == 0
    assert chain[-1].node == w.node and chain[-1].step == w.step and chain[-1].child is None
    for link, nxt in zip(chain, chain[1:]):
        assert nxt.node == link.node.children()[link.child]
        # The value travels unchanged down the chain.
        assert result.signal_of(nxt.node)[nxt.step] == result.value
    if isinstance(w.node, Region):
        assert w.safe and w.atom == w.node.name == w.region
    elif isinstance(w.node, Not):
        assert not w.safe and w.atom == w.node.operand.name == w.region
    if w.face is not None:
        slacks = REGIONS[w.region].slacks(Y[w.step])
        sign = 1.0 if w.safe else -1.0
        assert sign * slacks[w.face] == pytest.approx(result.value)


# --- (a) random formulas against the reference -----------------------------------------------


@settings(max_examples=250, deadline=None)
@given(formulas(max_leaves=7, max_hi_halves=4), trajectories(min_len=1, max_len=9))
def test_monitor_matches_reference(f, Y):
    result = robustness(f, Y, REGIONS, dt=DT, allow_partial=True)
    expected = ref_signal(f, Y)
    np.testing.assert_allclose(result.signal, expected, rtol=0, atol=1e-9)
    assert result.value == pytest.approx(expected[0], abs=1e-9) or result.value == expected[0]
    assert_witness(result, Y)


@settings(max_examples=60, deadline=None)
@given(formulas(max_leaves=6, max_hi_halves=4, bounded_only=True), st.data())
def test_monitor_matches_reference_on_covering_traces(f, data):
    # Without allow_partial: traces that cover the horizon.
    need = horizon_steps(f, DT) + 1
    Y = data.draw(trajectories(min_len=need, max_len=need + 4))
    result = robustness(f, Y, REGIONS, dt=DT)
    np.testing.assert_allclose(result.signal, ref_signal(f, Y), rtol=0, atol=1e-9)
    assert_witness(result, Y)


def test_monitor_is_reusable_and_regions_can_be_overridden():
    mon = Monitor("F[0,1] a", REGIONS, DT)
    Y = np.array([[3.0, 0.0], [0.0, 0.0], [3.0, 0.0]])
    assert mon.evaluate(Y).value == 1.0
    moved = {"a": Polytope.box([2.0, -1.0], [4.0, 1.0])}
    assert mon.evaluate(Y, moved).value == 1.0  # at step 0: x = 3 is 1 inside [2, 4]
    assert mon.evaluate(Y[1:], moved, allow_partial=True).value == 1.0
    assert mon.evaluate(Y, witness=False).critical is None


def _operands(f):
    """The operands of an NNF node (``!p`` is a leaf: the monitor reads it as one signal)."""
    if isinstance(f, (And, Or, Until, Release)):
        return [f.left, f.right]
    if isinstance(f, (Always, Eventually)):
        return [f.operand]
    return []


@settings(max_examples=80, deadline=None)
@given(formulas(max_leaves=7, max_hi_halves=4), trajectories(min_len=1, max_len=6))
def test_monitor_nodes_are_the_distinct_nnf_subformulas_in_evaluation_order(f, Y):
    mon = Monitor(f, REGIONS, DT)
    nodes = mon.nodes
    subformulas, stack = set(), [mon.formula]
    while stack:
        g = stack.pop()
        if g not in subformulas:
            subformulas.add(g)
            stack += _operands(g)
    assert len(set(nodes)) == len(nodes) and set(nodes) == subformulas
    assert nodes[-1] == mon.formula
    position = {g: i for i, g in enumerate(nodes)}
    assert all(position[c] < position[g] for g in nodes for c in _operands(g))  # operands first
    result = mon.evaluate(Y, allow_partial=True, witness=False)
    assert tuple(result.signals) == nodes  # the signals come in node-id order
    assert Monitor(f, REGIONS, DT).nodes == nodes  # the ids are stable across compilations


# --- (b) RTAMT as oracle ----------------------------------------------------------------------

rtamt = pytest.importorskip("rtamt")


def rtamt_text(f):
    """Our formula in RTAMT's discrete-time syntax (bounded operators only)."""
    def iv(interval):
        return f"[{interval.lo:g}:{interval.hi:g}]"

    if isinstance(f, LinearPredicate):
        lhs = " + ".join(f"({c:g})*{n}" for n, c in f.terms)
        return f"({lhs} {'<' if f.strict else '<='} {f.bound:g})"
    if isinstance(f, Not):
        return f"(not {rtamt_text(f.operand)})"
    if isinstance(f, And):
        return f"({rtamt_text(f.left)} and {rtamt_text(f.right)})"
    if isinstance(f, Or):
        return f"({rtamt_text(f.left)} or {rtamt_text(f.right)})"
    if isinstance(f, Always):
        return f"(always{iv(f.interval)} {rtamt_text(f.operand)})"
    if isinstance(f, Eventually):
        return f"(eventually{iv(f.interval)} {rtamt_text(f.operand)})"
    if isinstance(f, Until):
        return f"({rtamt_text(f.left)} until{iv(f.interval)} {rtamt_text(f.right)})"
    raise TypeError(type(f).__name__)


def rtamt_signal(f, Y):
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in OUTPUT_NAMES:
        spec.declare_var(name, "float")
    spec.spec = rtamt_text(f)
    spec.set_sampling_period(DT, "s", 0.1)
    spec.parse()
    trace = {"time": [float(k) for k in range(len(Y))]}  # RTAMT ignores these values
    for i, name in enumerate(OUTPUT_NAMES):
        trace[name] = [float(v) for v in Y[:, i]]
    return np.array([value for _, value in spec.evaluate(trace)], dtype=float)


def _rtamt_formulas():
    leaves = linear_atoms()
    return formulas(leaves, max_leaves=5, bounded_only=True, max_hi_halves=4, implies=False, release=False)


@settings(max_examples=40, deadline=None)
@given(_rtamt_formulas(), st.data())
def test_monitor_matches_rtamt(f, data):
    need = horizon_steps(f, DT) + 1
    Y = data.draw(trajectories(min_len=max(need + 1, 2), max_len=need + 6))
    ours = robustness(f, Y, dt=DT)
    theirs = rtamt_signal(f, Y)
    assert ours.value == pytest.approx(theirs[0], abs=1e-9)
    # Both cut windows at the end of the trace; compare wherever both are finite.
    both = np.isfinite(theirs) & np.isfinite(ours.signal)
    np.testing.assert_allclose(ours.signal[both], theirs[both], atol=1e-9)
    # Until's left operand on [t, t'): a case where [t, t'] would differ.
    assert np.array_equal(np.isfinite(theirs), np.isfinite(ours.signal))


def test_rtamt_until_convention_by_hand():
    # l fails exactly at the step where r first holds: with l on [t, t') until holds.
    f = parse("x <= 0 U[0,1] y >= 1")
    Y = np.array([[-1.0, 0.0], [5.0, 2.0], [5.0, 0.0], [5.0, 0.0]])
    assert robustness(f, Y, dt=DT).value == 1.0
    assert rtamt_signal(f, Y)[0] == 1.0


# --- (c) identities and hand-computed traces -------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(formulas(max_leaves=8, max_hi_halves=4), trajectories(min_len=1, max_len=8))
def test_nnf_preserves_robustness(f, Y):
    # Evaluate the raw formula with the reference (it handles every negation itself).
    np.testing.assert_allclose(ref_signal(nnf(f), Y), ref_signal(f, Y), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(formulas(max_leaves=5, max_hi_halves=4), st.sampled_from([(0, 2), (0.5, 1.5), (1, INF)]),
       trajectories(min_len=1, max_len=8))
def test_dualities(f, bounds, Y):
    from mtlmilp.logic import Interval

    iv = Interval(*bounds)
    G = robustness(Always(f, iv), Y, REGIONS, DT, allow_partial=True).signal
    notFnot = robustness(Not(Eventually(Not(f), iv)), Y, REGIONS, DT, allow_partial=True).signal
    np.testing.assert_array_equal(G, notFnot)
    g = Region("b")
    R = robustness(Release(f, g, iv), Y, REGIONS, DT, allow_partial=True).signal
    notU = robustness(Not(Until(Not(f), Not(g), iv)), Y, REGIONS, DT, allow_partial=True).signal
    np.testing.assert_array_equal(R, notU)
    # F f = true U f
    F = robustness(Eventually(f, iv), Y, REGIONS, DT, allow_partial=True).signal
    U = robustness(Until(Constant(True), f, iv), Y, REGIONS, DT, allow_partial=True).signal
    np.testing.assert_array_equal(F, U)


# One output x; dt = 1 unless said.  Each expected signal is worked out in the comment.
X = np.array([[1.0], [3.0], [-2.0], [0.0], [4.0]])  # x = 1, 3, -2, 0, 4


@pytest.mark.parametrize(
    "text, expected",
    [
        # x <= 2: 2 - x = 1, -1, 4, 2, -2
        ("x <= 2", [1, -1, 4, 2, -2]),
        # x >= 0 is stored as -x <= 0: x itself = 1, 3, -2, 0, 4
        ("x >= 0", [1, 3, -2, 0, 4]),
        # !(x <= 2) = x - 2
        ("!x <= 2", [-1, 1, -4, -2, 2]),
        # (x <= 2) & (x >= 0) = min(2 - x, x) = min(1,1), min(-1,3), min(4,-2), min(2,0), min(-2,4)
        ("x <= 2 & x >= 0", [1, -1, -2, 0, -2]),
        # | = max: max(1,1), max(-1,3), max(4,-2), max(2,0), max(-2,4)
        ("x <= 2 | x >= 0", [1, 3, 4, 2, 4]),
        # x >= 0 -> x <= 2 = max(-x, 2 - x) = 2 - x here
        ("x >= 0 -> x <= 2", [1, -1, 4, 2, -2]),
        # G[0,1] x >= 0: min(x_k, x_k+1) = min(1,3), min(3,-2), min(-2,0), min(0,4), min(4) (cut)
        ("G[0,1] x >= 0", [1, -2, -2, 0, 4]),
        # F[1,2] x >= 0: max over k+1..k+2 = max(3,-2), max(-2,0), max(0,4), max(4), empty -> -inf
        ("F[1,2] x >= 0", [3, 0, 4, 4, -INF]),
        # G x >= 0 (to the end): suffix minima = -2, -2, -2, 0, 4
        ("G x >= 0", [-2, -2, -2, 0, 4]),
        # F[1,inf] x >= 0: max of x over k+1.. = 4, 4, 4, 4, empty -> -inf
        ("F[1,inf] x >= 0", [4, 4, 4, 4, -INF]),
        # G[3,4] x >= 0: k=0: min(0,4)=0; k=1: min(4)=4; k>=2: empty -> +inf
        ("G[3,4] x >= 0", [0, 4, INF, INF, INF]),
    ],
)
def test_hand_traces(text, expected):
    result = robustness(text, X, dt=1.0, allow_partial=True)
    np.testing.assert_array_equal(result.signal, np.array(expected, dtype=float))


def test_until_by_hand():
    # l: x >= 0 -> 1, 3, -2, 0, 4;  r: x >= 3 -> x - 3 = -2, 0, -5, -3, 1.
    # k=0, U[0,2]: j=0: min(r0) = -2; j=1: min(r1=0, l0=1) = 0; j=2: min(-5, 1, 3) = -5  -> 0
    # k=1: j=1: 0; j=2: min(-5, l1=3) = -5; j=3: min(-3, 3, -2) = -3  -> 0
    # k=2: j=2: -5; j=3: min(-3, l2=-2) = -3; j=4: min(1, -2, 0) = -2  -> -2
    # k=3: j=3: -3; j=4: min(1, l3=0) = 0  -> 0;   k=4: j=4: 1  -> 1
    result = robustness("x >= 0 U[0,2] x >= 3", X, dt=1.0, allow_partial=True)
    np.testing.assert_array_equal(result.signal, [0, 0, -2, 0, 1])
    # U[1,2] at k=0: j=1: 0; j=2: -5  -> 0;  at k=3: j=4: 0;  at k=4: empty -> -inf
    result = robustness("x >= 0 U[1,2] x >= 3", X, dt=1.0, allow_partial=True)
    np.testing.assert_array_equal(result.signal, [0, -3, -2, 0, -INF])
    # Unbounded: k=2: best over j=2..4 is j=4: min(1, -2, 0) = -2; j=3: min(-3, -2) = -3 -> -2
    result = robustness("x >= 0 U x >= 3", X, dt=1.0)
    np.testing.assert_array_equal(result.signal, [0, 0, -2, 0, 1])
    # Release = !(!l U !r): r = x - 3, l = x at k=4: R[0,2] -> -(max(min(-(1)))) = 1
    result = robustness("x >= 0 R[0,2] x >= 3", X, dt=1.0, allow_partial=True)
    # !l = -x: -1,-3,2,0,-4;  !r = 3 - x: 2, 0, 5, 3, -1
    # (!l U !r) k=0: j=0: 2; j=1: min(0, -1) = -1; j=2: min(5, -1, -3) = -3 -> 2, so R = -2
    # k=1: j=1: 0; j=2: min(5, -3) = -3; j=3: min(3, -3, 2) = -3 -> 0, R = 0
    # k=2: j=2: 5 -> 5 (others smaller), R = -5;  k=3: j=3: 3, j=4: min(-1, 0) -> 3, R = -3
    # k=4: j=4: -1, R = 1
    np.testing.assert_array_equal(result.signal, [-2, 0, -5, -3, 1])


def test_region_hand_trace_and_witness():
    # a = [-1,1]^2 (rows not normalised in RAW_REGIONS).  Points: (0,0), (0.5,0), (3,0).
    # margin: 1, 0.5, -2.  G[0,1] a at 0: min(1, 0.5) = 0.5, decided at step 1 by face +x (face 0).
    Y = np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0]])
    r = robustness("G[0,1] a", Y, REGIONS, dt=1.0)
    assert r.value == 0.5
    assert (r.critical.atom, r.critical.step, r.critical.face, r.critical.safe) == ("a", 1, 0, True)
    # G[0,2] !a: -margin = -1, -0.5, 2; min is -1 at step 0, face: least slack of a at (0,0) is a tie
    # between all four faces (slack 1) -> the first, face 0.
    r = robustness("G[0,2] !a", Y, REGIONS, dt=1.0)
    assert r.value == -1.0
    assert (r.critical.atom, r.critical.step, r.critical.face, r.critical.safe) == ("a", 0, 0, False)


def test_witness_ties_go_left_and_earliest():
    # x = 1 throughout: x <= 2 and x >= 0 both have robustness 1 at every step.
    Y = np.array([[1.0], [1.0], [1.0]])
    r = robustness("G[0,2] (x <= 2 & x >= 0)", Y, dt=1.0)
    assert r.value == 1.0
    assert (r.critical.atom, r.critical.step) == ("x <= 2", 0)
    assert [link.child for link in r.critical.chain] == [0, 0, None]
    r = robustness("F[0,2] (x >= 0 | x <= 2)", Y, dt=1.0)
    assert (r.critical.atom, r.critical.step) == ("x >= 0", 0)
    # Earliest step in a window, also when the minimum is not at the start.
    Y = np.array([[0.0], [1.5], [1.5], [1.0]])
    r = robustness("G[0,3] x <= 2", Y, dt=1.0)
    assert (r.value, r.critical.step) == (0.5, 1)
    # Until: l = 2 - x = 1, 1; r = y = -5, 1.  At j = 1 the goal r(1) = 1 ties with l(0) = 1:
    # the right operand (the goal at j) is reported.
    Y = np.array([[1.0, -5.0], [1.0, 1.0]])
    r = robustness("x <= 2 U[0,1] y >= 0", Y, dt=1.0)
    assert (r.value, r.critical.atom, r.critical.step) == (1.0, "y >= 0", 1)
    # ... and when the left operand is strictly smaller, the earliest step of its minimum.
    Y = np.array([[1.5, -5.0], [1.5, 1.0]])
    r = robustness("x <= 2 U[0,1] y >= 0", Y, dt=1.0)
    assert (r.value, r.critical.atom, r.critical.step) == (0.5, "x <= 2", 0)


# --- (d) errors -------------------------------------------------------------------------


def test_unknown_region():
    with pytest.raises(UnknownRegionError, match=r"unknown region 'goal' in the formula \(defined: a, b, c\)"):
        robustness("F goal", np.zeros((3, 2)), REGIONS, 1.0)
    with pytest.raises(KeyError):  # also a KeyError, and its message is not quoted
        robustness("F goal & a", np.zeros((3, 2)), {}, 1.0)


def test_trajectory_shape():
    with pytest.raises(TrajectoryError, match=r"must be a \(steps x outputs\) array, got shape \(2, 2, 2\)"):
        robustness("a", np.zeros((2, 2, 2)), REGIONS, 1.0)
    with pytest.raises(TrajectoryError, match=r"got shape \(0, 2\)"):
        robustness("a", np.zeros((0, 2)), REGIONS, 1.0)
    with pytest.raises(TrajectoryError, match="NaN or infinite"):
        robustness("a", np.array([[0.0, np.nan]]), REGIONS, 1.0)
    with pytest.raises(TrajectoryError, match="3 outputs, but 2 output names"):
        robustness("x <= 1", np.zeros((2, 3)), dt=1.0, output_names=["x", "y"])


def test_dt_is_required():
    with pytest.raises(SpecError, match="`dt` is required"):
        robustness("a", np.zeros((2, 2)), REGIONS)
    assert robustness("a", np.zeros((2, 2)), REGIONS, 1.0).value == robustness("a", np.zeros((2, 2)), REGIONS,
                                                                                 dt=1.0).value


def test_trajectory_shorter_than_horizon():
    f = "G[0,2] F[0,1] x <= 1"  # horizon 3 s = 6 steps of 0.5 s -> 7 samples
    with pytest.raises(TrajectoryError, match=r"has 5 samples, the formula's horizon needs 7 \(6 steps of dt = 0.5 s\)"):
        robustness(f, np.zeros((5, 1)), dt=0.5)
    partial = robustness(f, np.array([[0.0], [2.0], [2.0], [2.0], [0.5]]), dt=0.5, allow_partial=True)
    # F[0,1] (x<=1) = max over k..k+2: 1, -1, 0.5, 0.5, 0.5 -> G[0,2] at 0: min(1, -1, 0.5) = -1
    assert partial.value == -1.0
    assert robustness(f, np.zeros((7, 1)), dt=0.5).value == 1.0  # exactly the horizon is enough


def test_region_dimension_mismatch():
    with pytest.raises(TrajectoryError, match="region 'a' is 2-dimensional, the trajectory has 3 outputs"):
        robustness("a", np.zeros((2, 3)), REGIONS, dt=1.0)


def test_unknown_output_name():
    with pytest.raises(SpecError, match=r"unknown output 'z' in 'x \+ z <= 1' \(outputs: x, y\)"):
        robustness("x + z <= 1", np.zeros((2, 2)), dt=1.0)
    assert robustness("q <= 1", np.zeros((2, 1)), output_names=["q"], dt=1.0).value == 1.0
    # default names: x, y, z up to three outputs, then y0, y1, ...
    assert robustness("y3 <= 1", np.zeros((2, 4)), dt=1.0).value == 1.0


def test_monitor_resolves_output_names_per_trajectory_width():
    # Default names depend on the width: x, y for two outputs, y0 .. y3 for four.
    mon = Monitor("y <= 1", None, 1.0)
    assert mon.evaluate(np.array([[0.0, 5.0]])).value == -4.0
    with pytest.raises(SpecError, match=r"unknown output 'y' in 'y <= 1' \(outputs: y0, y1, y2, y3\)"):
        mon.evaluate(np.array([[0.0, 5.0, 7.0, 9.0]]))
    mon = Monitor("x <= 1 & z >= 0", None, 1.0)
    assert mon.evaluate(np.array([[0.0, 5.0, 7.0]])).value == 1.0
    with pytest.raises(SpecError, match="unknown output 'z'"):
        mon.evaluate(np.array([[0.0, 5.0]]))
    assert mon.evaluate(np.array([[3.0, 0.0, 7.0]])).value == -2.0


def test_bad_semantics():
    with pytest.raises(SpecError, match="semantics must be one of margin, euclidean, got 'l2'"):
        robustness("a", np.zeros((1, 2)), REGIONS, semantics="l2", dt=1.0)


# --- (e) margin vs Euclidean ---------------------------------------------------------------


@settings(max_examples=100, deadline=None)
@given(trajectories(min_len=1, max_len=6))
def test_euclidean_equals_margin_inside_and_is_below_outside(Y):
    for name in REGIONS:
        m = robustness(name, Y, REGIONS, dt=1.0).signal
        e = robustness(name, Y, REGIONS, semantics="euclidean", dt=1.0).signal
        inside = m >= 0
        np.testing.assert_allclose(e[inside], m[inside], atol=1e-12)
        assert np.all(e[~inside] <= m[~inside] + 1e-12)


def test_euclidean_near_a_corner():
    # (2, 2) is outside a = [-1,1]^2 by 1 along each axis: margin -1, distance sqrt(2).
    Y = np.array([[2.0, 2.0], [2.0, 0.0]])
    assert robustness("a", Y, REGIONS, dt=1.0).value == -1.0
    assert robustness("a", Y, REGIONS, semantics="euclidean", dt=1.0).value == pytest.approx(-math.sqrt(2))
    # Beside a face both agree; for a negated region the corner point is *more* robust.
    assert robustness("F[1,1] a", Y, REGIONS, dt=1.0, semantics="euclidean").value == -1.0
    assert robustness("!a", Y, REGIONS, semantics="euclidean", dt=1.0).value == pytest.approx(math.sqrt(2))
