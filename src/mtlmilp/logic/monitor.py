"""Quantitative semantics of MTL over sampled trajectories, with the critical witness.

Definitions (discrete time, trajectory ``y_0 .. y_{T-1}``, bounds in steps)::

    rho(p, k)            = d(y_k, O(p))           signed distance: margin or Euclidean
    rho(!p, k)           = -rho(p, k)
    rho(a.y <= c, k)     = c - a.y_k
    rho(f & g, k)        = min(rho(f, k), rho(g, k));   |  is max
    rho(G[a,b] f, k)     = min_{j in [k+a, k+b]} rho(f, j);   F is max
    rho(l U[a,b] r, k)   = max_{j in [k+a, k+b]} min(rho(r, j), min_{i in [k, j)} rho(l, i))
    rho(l R[a,b] r, k)   = -rho(!l U[a,b] !r, k)

Conventions:

* **Until** takes the left operand on ``[k, j)`` (``j`` excluded), as S-TaLiRo
  and RTAMT do.
* **Finite traces.** Windows are cut at the last sample: an empty window gives
  ``+inf`` for ``G`` and ``R`` and ``-inf`` for ``F`` and ``U``, as in RTAMT.
  An unbounded operator (``G f``) runs to the last sample.  The value at step
  0 is only meaningful when the trajectory covers the formula's horizon, so
  :func:`robustness` raises :class:`~mtlmilp.errors.TrajectoryError` when it
  has fewer than ``horizon_steps + 1`` samples, unless ``allow_partial=True``.
* The **critical witness** follows the value down from the root at step 0:
  at a min (``&``, ``G``) into the operand and step that attain it, at a max
  (``|``, ``F``) likewise, through ``U``/``R`` into the deciding operand; ties
  go to the left operand and the earliest step, except in ``U``/``R``, where a
  tie between the right operand at the release step and the left one goes right.  It ends at an atom whose own
  robustness at its step equals the formula's.  The chain lists the NNF nodes
  on the way, so that a solver can see the disjunctions it passed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import SpecError, TrajectoryError
from ..geometry import Polytope, RegionSchedule
from .ast import (
    Always, And, Constant, Eventually, Formula, LinearPredicate, Not, Or, Region, Release, Until,
)
from .transform import check_regions, horizon_steps as _horizon_steps, interval_steps, nnf

SEMANTICS = ("margin", "euclidean")


def default_output_names(n_outputs: int) -> tuple[str, ...]:
    """``x, y, z`` for up to three outputs, else ``y0, y1, ...``."""
    return ("x", "y", "z")[:n_outputs] if n_outputs <= 3 else tuple(f"y{i}" for i in range(n_outputs))


# --- sliding windows, vectorised --------------------------------------------------


def _window(x: np.ndarray, lo: int, hi: int | None, op) -> np.ndarray:
    """``out[k] = op(x[k+lo .. k+hi])`` cut at the end of ``x`` (the identity of ``op`` when empty).

    A bounded window is van Herk / Gil-Werman, O(T) whatever its width: ``x`` from ``k + lo`` on, padded
    with the identity to whole blocks of ``w = hi - lo + 1``, has per block a prefix and a suffix
    ``op``-accumulation, and ``out[k] = op(suffix[k], prefix[k + w - 1])``.  Two buffers in all (fresh
    memory is the slow part of a long trajectory), the results in place.
    """
    T = x.size
    identity = np.inf if op is np.minimum else -np.inf
    if hi is None:  # to the end of the trace
        out = np.full(T, identity)
        if lo < T:
            out[: T - lo] = op.accumulate(x[::-1])[::-1][lo:]
        return out
    width = hi - lo + 1
    if width == 1:
        out = np.full(T, identity)
        out[: max(T - lo, 0)] = x[lo:]
        return out
    blocks = -(-(T + width - 1) // width)  # every k < T reads up to k + width - 1
    suffix = np.full(blocks * width, identity)
    suffix[: max(T - lo, 0)] = x[lo:]
    grid = suffix.reshape(blocks, width)
    prefix = op.accumulate(grid, axis=1)
    flipped = grid[:, ::-1]
    op.accumulate(flipped, axis=1, out=flipped)  # numpy buffers the overlap
    prefix = prefix.reshape(-1)
    return op(suffix[:T], prefix[width - 1 : width - 1 + T], out=suffix[:T])


def _until(left: np.ndarray, right: np.ndarray, lo: int, hi: int | None) -> np.ndarray:
    """Vectorised ``l U[lo,hi] r`` (left operand on ``[k, j)``), cut at the end of the trace.

    With ``M_w(k) = min l[k .. k+w)`` and ``U_w(k) = max_{j in [k, k+w)} min(r(j), min l[k .. j))``,
    windows compose: ``U_{v+w}(k) = max(U_v(k), min(M_v(k), U_w(k+v)))`` and
    ``M_{v+w}(k) = min(M_v(k), M_w(k+v))``.  Doubling ``w = 1, 2, 4, ..`` (``U_1 = r``, ``M_1 = l``) and
    adding the powers in the binary digits of ``hi - lo + 1`` takes O(T log(hi - lo)) in about
    ``4 log2(hi - lo)`` in-place array passes, instead of one pass per step of the window; then
    ``(l U[lo,hi] r)(k) = min(M_lo(k), U_{hi-lo+1}(k+lo))``.  Only min and max: the values are exact,
    whatever the grouping.  Past the last sample ``l = +inf`` and ``r = -inf`` (windows are cut).
    """
    T = left.size
    hi = T - 1 if hi is None else min(hi, T - 1)  # a window past the last sample reads -inf for r there
    if lo > hi:
        return np.full(T, -np.inf)
    width = hi - lo + 1
    n = T + width  # every read is at k + (width - 1) for k < T; beyond the trace, the identities
    # the window [k+lo, k+hi] starts lo steps on: read l and r from k + lo
    u_pow, m_pow = np.full(n, -np.inf), np.full(n, np.inf)
    u_pow[: T - lo], m_pow[: T - lo] = right[lo:], left[lo:]
    tmp = np.empty(n)
    u_acc: Any = None  # set at the lowest set bit of width (>= 1)
    m_acc: Any = None
    size, offset = 1, 0
    while True:
        if width & size:
            if u_acc is None:
                u_acc, m_acc = u_pow.copy(), m_pow.copy()
            else:  # append a window of `size` at `offset`: past the end of u_pow it is -inf, so the tail stays
                t = tmp[: n - offset]
                np.minimum(m_acc[: n - offset], u_pow[offset:], out=t)
                np.maximum(u_acc[: n - offset], t, out=u_acc[: n - offset])
                np.minimum(m_acc[: n - offset], m_pow[offset:], out=m_acc[: n - offset])
            offset += size
        if 2 * size > width:
            break
        t = tmp[: n - size]  # square: windows of `size` twice
        np.minimum(m_pow[: n - size], u_pow[size:], out=t)
        np.maximum(u_pow[: n - size], t, out=u_pow[: n - size])
        np.minimum(m_pow[: n - size], m_pow[size:], out=m_pow[: n - size])  # numpy buffers the overlap
        size *= 2
    out = u_acc[:T]
    if lo == 0:
        return out.copy()
    return np.minimum(_window(left, 0, lo - 1, np.minimum), out)


# --- compiled formula -------------------------------------------------------------


@dataclass(frozen=True)
class ChainLink:
    """One step of the witness chain: ``node`` (NNF) at ``step``; ``child`` is the operand index taken next."""

    node: Formula
    step: int
    child: int | None


@dataclass(frozen=True)
class CriticalWitness:
    """The atom instance whose robustness equals the formula's.

    ``atom`` is the region name or the inequality's text; ``safe`` is False for
    a negated region (an unsafe set) and for constants that are false;
    ``face`` is the deciding face of a region (least slack inside, most
    violated outside) or ``None``.
    """

    atom: str
    node: Formula
    step: int
    face: int | None
    safe: bool
    value: float
    chain: tuple[ChainLink, ...]

    @property
    def region(self) -> str | None:
        node = self.node.operand if isinstance(self.node, Not) else self.node
        return node.name if isinstance(node, Region) else None


@dataclass(frozen=True)
class RobustnessResult:
    """Robustness of one trajectory: ``value`` at step 0, ``signal`` at every step, ``critical`` witness.

    ``signals`` maps every NNF node to its signal, in the order of
    :attr:`Monitor.nodes` (so ``list(signals.values())[i]`` is the signal of node id ``i``).

    Attributes
    ----------
    value : float
        The robustness at step 0.
    signal : numpy.ndarray, shape (T,)
        The robustness at every step.
    critical : CriticalWitness or None
        The atom instance that attains ``value`` (``None`` when asked not to compute it).
    formula : Formula
        The NNF that was evaluated.
    semantics : str
        ``"margin"`` or ``"euclidean"``.
    signals : mapping of Formula to numpy.ndarray
        Every NNF node's signal.
    """

    value: float
    signal: np.ndarray
    critical: CriticalWitness | None
    formula: Formula  # the NNF that was evaluated
    semantics: str
    signals: Mapping[Formula, np.ndarray] = field(repr=False)

    def signal_of(self, node: Formula) -> np.ndarray:
        """The robustness signal of a subformula (an NNF node of :attr:`formula`)."""
        return self.signals[node]


@dataclass
class _Op:
    node: Formula
    kind: str
    children: tuple[int, ...] = ()
    lo: int = 0
    hi: int | None = None
    region: Any = None  # a str for the region kinds
    columns: Any = None  # ndarrays for "linear"
    coeffs: Any = None
    bound: float = 0.0


class Monitor:
    """A formula compiled once for repeated evaluation (solvers call this in their loops).

    Parameters
    ----------
    formula : Formula or str
    regions : mapping of region name to :class:`~mtlmilp.geometry.Polytope`
        Or a :class:`~mtlmilp.geometry.RegionSchedule`: then region ``p`` at step ``k`` is
        ``regions.at(p, k)`` (a world that changes over time; docs/conventions.md).
    dt : float
        Sample time in seconds; every time bound must be a multiple of it.
    output_names : sequence of str, optional
        Names of the trajectory's columns for linear atoms; default
        :func:`default_output_names`.
    semantics : {"margin", "euclidean"}
    n_outputs : int, optional
        The regions live in the first ``n_outputs`` columns of a trajectory; the columns after
        them (the inputs, for predicates such as ``u0 <= 0.5``) are read by linear atoms only.
        Default: every column is an output.

    Attributes
    ----------
    nodes : tuple of Formula
        The distinct NNF nodes in evaluation order (every node after its
        operands, the root last).  A node's position is its stable integer id:
        equal subformulas share one id, and :meth:`evaluate` returns the
        signals in this order.
    """

    def __init__(
        self,
        formula: Formula | str,
        regions: Mapping[str, Polytope] | None,
        dt: float,
        output_names: Sequence[str] | None = None,
        semantics: str = "margin",
        n_outputs: int | None = None,
    ):
        from .parser import parse

        if isinstance(formula, str):
            formula = parse(formula)
        if not isinstance(formula, Formula):
            raise SpecError(f"`formula` must be a Formula or its text, got {type(formula).__name__}")
        for key, poly in dict(regions or {}).items():
            if not isinstance(poly, Polytope):
                raise SpecError(f"region '{key}' must be a Polytope, got {type(poly).__name__}")
        if semantics not in SEMANTICS:
            raise SpecError(f"semantics must be one of {', '.join(SEMANTICS)}, got {semantics!r}")
        self.formula = nnf(formula)
        self.dt = float(dt)
        self.semantics = semantics
        self.regions = regions if isinstance(regions, RegionSchedule) else dict(regions or {})
        check_regions(self.formula, self.regions)
        self.horizon_steps = _horizon_steps(self.formula, self.dt)
        self.output_names = tuple(output_names) if output_names is not None else None
        # regions live in the first n_outputs columns; later ones (inputs) are only read by linear atoms
        self.n_outputs = None if n_outputs is None else int(n_outputs)
        self._resolved_names: tuple[str, ...] | None = None  # names the linear atoms' columns refer to
        self._ops: list[_Op] = []
        self._index: dict[Formula, int] = {}
        self._root = self._compile(self.formula)
        self.nodes: tuple[Formula, ...] = tuple(op.node for op in self._ops)

    # Compile the NNF into post-order ops; equal subformulas share one op.
    def _compile(self, f: Formula) -> int:
        if f in self._index:
            return self._index[f]
        if isinstance(f, Constant):
            op = _Op(f, "const", bound=math.inf if f.value else -math.inf)
        elif isinstance(f, Region):
            op = _Op(f, "region", region=f.name)
        elif isinstance(f, Not):
            if not isinstance(f.operand, Region):
                raise TypeError("the monitor expects negation normal form")
            op = _Op(f, "not_region", region=f.operand.name)
        elif isinstance(f, LinearPredicate):
            op = _Op(f, "linear", coeffs=np.array([c for _, c in f.terms]), bound=f.bound)
        elif isinstance(f, (And, Or)):
            kids = (self._compile(f.left), self._compile(f.right))
            op = _Op(f, "and" if isinstance(f, And) else "or", kids)
        elif isinstance(f, (Always, Eventually)):
            lo, hi = _steps(f, self.dt)
            op = _Op(f, "always" if isinstance(f, Always) else "eventually", (self._compile(f.operand),), lo, hi)
        elif isinstance(f, (Until, Release)):
            lo, hi = _steps(f, self.dt)
            kids = (self._compile(f.left), self._compile(f.right))
            op = _Op(f, "until" if isinstance(f, Until) else "release", kids, lo, hi)
        else:
            raise TypeError(f"the monitor has no case for formula node {type(f).__name__}")
        self._ops.append(op)
        self._index[f] = len(self._ops) - 1
        return len(self._ops) - 1

    # --- evaluation ---------------------------------------------------------
    def _trajectory(self, trajectory, regions: Mapping[str, Polytope], allow_partial: bool) -> np.ndarray:
        try:
            Y = np.asarray(trajectory, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"a trajectory must be a numeric (steps x outputs) array: {exc}") from None
        if Y.ndim == 1:
            Y = Y[:, None]
        if Y.ndim != 2 or Y.shape[0] == 0:
            raise TrajectoryError(f"a trajectory must be a (steps x outputs) array, got shape {np.shape(trajectory)}")
        if not np.all(np.isfinite(Y)):
            raise TrajectoryError("the trajectory contains NaN or infinite values")
        need = self.horizon_steps
        if need is not None and Y.shape[0] < need + 1 and not allow_partial:
            raise TrajectoryError(
                f"the trajectory has {Y.shape[0]} samples, the formula's horizon needs {need + 1} "
                f"({need} steps of dt = {self.dt:g} s); pass allow_partial=True to cut windows at the end"
            )
        names = self.output_names or default_output_names(Y.shape[1])
        if len(names) != Y.shape[1]:
            raise TrajectoryError(f"the trajectory has {Y.shape[1]} outputs, but {len(names)} output names were given")
        # Columns are resolved per set of names: a later trajectory of another width
        # (default names) must not reuse columns resolved for the first one.
        resolve = names != self._resolved_names
        for op in self._ops:
            if op.kind == "linear" and resolve:
                cols = []
                for name in op.node.names:  # type: ignore[attr-defined]
                    if name not in names:
                        raise SpecError(f"unknown output '{name}' in '{op.node}' (outputs: {', '.join(names)})")
                    cols.append(names.index(name))
                op.columns = np.array(cols, dtype=int)
            elif op.region is not None and regions[op.region].dim != (self.n_outputs or Y.shape[1]):
                raise TrajectoryError(
                    f"region '{op.region}' is {regions[op.region].dim}-dimensional, the trajectory has "
                    f"{self.n_outputs or Y.shape[1]} outputs"
                )
        self._resolved_names = names
        return Y

    def evaluate(
        self, trajectory, regions: Mapping[str, Polytope] | None = None, *, allow_partial: bool = False,
        witness: bool = True, atom_signals: Mapping[Formula, np.ndarray] | None = None,
    ) -> RobustnessResult:
        """Robustness of ``trajectory`` (shape (T, outputs)); ``regions`` overrides the compiled ones.

        ``atom_signals`` replaces the signals of the atoms it names (NNF atom nodes: a region, a negated
        region, a linear atom) by the given arrays of length ``T``; the rest of the formula is combined
        from them as usual.  The infeasibility diagnosis uses it with +-1 signals (proven false / not).

        ``regions`` may be a :class:`~mtlmilp.geometry.RegionSchedule` (it then replaces the compiled
        regions); a plain mapping replaces the named regions at every step.
        """
        if regions is None:
            regs = self.regions
        elif isinstance(regions, RegionSchedule):
            regs = regions
        elif isinstance(self.regions, RegionSchedule):
            keep = {k: v for k, v in self.regions.history.items() if k not in regions}
            regs = RegionSchedule({**self.regions, **regions}, keep)
        else:
            regs = {**self.regions, **regions}
        if regions is not None:
            check_regions(self.formula, regs)
        Y = self._trajectory(trajectory, regs, allow_partial)
        T = Y.shape[0]
        sig: list[np.ndarray] = []
        for op in self._ops:
            k = op.kind
            if atom_signals is not None and op.node in atom_signals:
                s = np.array(atom_signals[op.node], dtype=float)
            elif k == "const":
                s = np.full(T, op.bound)
            elif k in ("region", "not_region"):
                Yr = Y if self.n_outputs is None else Y[:, : self.n_outputs]  # regions read the outputs only
                if isinstance(regs, RegionSchedule) and op.region in regs.changing:
                    s = np.empty(T)
                    for a, b, poly in regs.segments(op.region, T):
                        s[a:b] = self._measure(poly, Yr[a:b])
                else:
                    s = self._measure(regs[op.region], Yr)
                if k == "not_region":
                    s = -s
            elif k == "linear":
                # bound - (c_0 y_0 + c_1 y_1 + ...), output by output: a matrix product would go to BLAS,
                # whose threads are slow on a long trajectory (as in Polytope.margin)
                s = Y[:, op.columns[0]] * op.coeffs[0]
                for col, coeff in zip(op.columns[1:].tolist(), op.coeffs[1:].tolist()):
                    s += Y[:, col] * coeff
                np.subtract(op.bound, s, out=s)
            elif k == "and":
                s = np.minimum(sig[op.children[0]], sig[op.children[1]])
            elif k == "or":
                s = np.maximum(sig[op.children[0]], sig[op.children[1]])
            elif k == "always":
                s = _window(sig[op.children[0]], op.lo, op.hi, np.minimum)
            elif k == "eventually":
                s = _window(sig[op.children[0]], op.lo, op.hi, np.maximum)
            elif k == "until":
                s = _until(sig[op.children[0]], sig[op.children[1]], op.lo, op.hi)
            elif k == "release":
                s = -_until(-sig[op.children[0]], -sig[op.children[1]], op.lo, op.hi)
            else:  # pragma: no cover - _compile makes no other kind
                raise TypeError(k)
            sig.append(s)
        root = sig[self._root]
        for s in sig:
            s.setflags(write=False)
        signals = {op.node: s for op, s in zip(self._ops, sig)}
        critical = self._witness(sig, Y, regs) if witness else None
        return RobustnessResult(float(root[0]), root, critical, self.formula, self.semantics, signals)

    def _measure(self, poly: Polytope, Y: np.ndarray) -> np.ndarray:
        s = poly.signed_distance(Y) if self.semantics == "euclidean" else poly.margin(Y)
        return np.asarray(s, dtype=float)

    # --- witness ----------------------------------------------------------------
    def _witness(self, sig: list[np.ndarray], Y: np.ndarray, regs: Mapping[str, Polytope]) -> CriticalWitness | None:
        T = Y.shape[0]
        chain: list[ChainLink] = []
        i, k = self._root, 0
        while True:
            op = self._ops[i]
            kind = op.kind
            if kind in ("const", "region", "not_region", "linear"):
                chain.append(ChainLink(op.node, k, None))
                break
            if kind in ("and", "or"):
                a, b = op.children
                pick_left = sig[a][k] <= sig[b][k] if kind == "and" else sig[a][k] >= sig[b][k]
                child: int | None
                child, nk = (0, k) if pick_left else (1, k)
            elif kind in ("always", "eventually"):
                lo = k + op.lo
                hi = T - 1 if op.hi is None else min(k + op.hi, T - 1)
                if lo > hi:  # empty window: the value is the identity, no atom decides it
                    chain.append(ChainLink(op.node, k, None))
                    return None
                window = sig[op.children[0]][lo : hi + 1]
                nk = lo + int(np.argmin(window) if kind == "always" else np.argmax(window))
                child = 0
            else:  # until / release
                child, nk = self._until_witness(op, sig, k, T)
                if child is None:
                    chain.append(ChainLink(op.node, k, None))
                    return None
            chain.append(ChainLink(op.node, k, child))
            i, k = op.children[child], nk
        op = self._ops[i]
        node = op.node
        value = float(sig[i][k])
        face = None
        if op.kind in ("region", "not_region"):
            # Least slack: inside, the nearest face; outside, the most violated one.
            poly = regs.at(op.region, k) if isinstance(regs, RegionSchedule) else regs[op.region]
            yk = Y[k] if self.n_outputs is None else Y[k, : self.n_outputs]
            face = int(np.argmin(poly.slacks(yk)))
            atom, safe = op.region, op.kind == "region"
        elif op.kind == "linear":
            atom, safe = str(node), True
        else:
            atom, safe = str(node), bool(node.value)  # type: ignore[attr-defined]
        return CriticalWitness(atom, node, k, face, safe, value, tuple(chain))

    def _until_witness(self, op: _Op, sig: list[np.ndarray], k: int, T: int) -> tuple[int | None, int]:
        left, right = sig[op.children[0]], sig[op.children[1]]
        if op.kind == "release":  # R = -( !l U !r ): same search with min/max swapped
            left, right = -left, -right
        lo = k + op.lo
        hi = T - 1 if op.hi is None else min(k + op.hi, T - 1)
        if lo > hi:
            return None, k
        js = np.arange(lo, hi + 1)
        prefix = np.minimum.accumulate(np.concatenate([[np.inf], left[k:hi]]))  # prefix[d] = min l[k .. k+d)
        before = prefix[js - k]
        cand = np.minimum(right[js], before)
        j = int(js[int(np.argmax(cand))])
        if right[j] <= prefix[j - k]:
            return 1, j
        return 0, k + int(np.argmin(left[k:j]))


def robustness(
    formula: Formula | str,
    trajectory,
    regions: Mapping[str, Polytope] | None = None,
    dt: float | None = None,
    *,
    output_names: Sequence[str] | None = None,
    semantics: str = "margin",
    allow_partial: bool = False,
) -> RobustnessResult:
    """Robustness of ``trajectory`` (shape (steps, outputs)) for ``formula``, with its critical witness.

    Parameters
    ----------
    formula : Formula or str
    trajectory : array_like, shape (T, p)
        Output samples ``y_0 .. y_{T-1}``, ``dt`` seconds apart.
    regions : mapping of name to Polytope, optional
        The regions the formula names (``None`` for a formula of linear atoms only).
    dt : float
        Sample time in seconds; required (the formula's time bounds are in seconds, so a
        silent default would be a unit trap), positionally or as ``dt=``.
    output_names : sequence of str, optional
        Column names for linear atoms (default ``x, y, z`` / ``y0, y1, ...``); keyword-only,
        as are the arguments after it (the order of :class:`Monitor` does not matter then).
    semantics : {"margin", "euclidean"}
        ``margin`` is ``min_i (b_i - a_i.y)`` (what the MILP encodes);
        ``euclidean`` is the exact signed distance (S-TaLiRo's).
    allow_partial : bool
        Accept a trajectory shorter than the horizon (windows cut at the end).

    Returns
    -------
    RobustnessResult
        ``value`` (float, step 0), ``signal`` (per step), ``critical`` witness.

    Examples
    --------
    >>> import numpy as np
    >>> from mtlmilp import Polytope, robustness
    >>> goal = Polytope.box([4, 4], [5, 5])
    >>> y = np.array([[0.0, 0.0], [4.5, 4.5]])
    >>> r = robustness("F[0,1] goal", y, {"goal": goal}, dt=1.0)
    >>> r.value, r.critical.step
    (0.5, 1)
    """
    if dt is None:
        raise SpecError("`dt` is required: the sample time of the trajectory in seconds "
                        "(robustness(formula, trajectory, regions, dt))")
    return Monitor(formula, regions, dt, output_names, semantics).evaluate(trajectory, allow_partial=allow_partial)


def _steps(f, dt: float) -> tuple[int, int | None]:
    """``f``'s interval in steps; an error names ``f`` (printed only then: printing every node of a large
    formula cost more than compiling it)."""
    try:
        return interval_steps(f.interval, dt)
    except SpecError:
        return interval_steps(f.interval, dt, f"'{f}'")
