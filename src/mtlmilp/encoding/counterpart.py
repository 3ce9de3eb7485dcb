"""The robust counterpart of every row over a disturbance box (robust synthesis, :mod:`mtlmilp.solvers.robust`).

With ``w_j = c + d_j``, ``|d_j| <= r`` (the box's midpoint and radius) and the policy written about
the midpoint, ``u_k = ubar_k + sum_{j<k} K_kj d_j``, the state is

.. math::

    x_k = \\bar x_k + \\sum_{j<k} P_{kj} d_j, \\qquad \\bar x_{k+1} = A \\bar x_k + B \\bar u_k + E c,
    \\qquad P_{j+1,j} = E, \\quad P_{k+1,j} = A P_{kj} + B K_{kj},

linear in ``(ubar, K)`` (Goulart, Kerrigan and Maciejowski 2006).  A row ``a.y_k >= b`` holds for
every ``d`` iff

.. math::

    a.\\bar y_k - \\sum_{j<k} \\sum_q r_q\\, |a.C P_{kj}[:, q]| \\ge b ,

so each row gets one *margin* column ``S = sum_{j,q} r_q t_{jq}`` with ``t_{jq} >= +-(a.C P_kj)[:, q]``
(exact at the optimum: nothing gains from a larger ``t``).  Margins are shared by every row whose
direction ``C^T a`` is the same up to scale and sign (a box's opposite faces, a state bound on the
same coordinate), so their number is the number of directions times ``N^2 q / 2``, not the number of
rows.  Input bounds get the same treatment with ``K``; since ``2 sum_{j,q} r_q |K_kj[i,q]| <= hi_i - lo_i``,
finite input bounds bound ``K``, hence ``P`` and every margin, hence finite big-M values.

Open loop (``K = 0``) makes every ``P`` a constant, every margin a number: the rows are only tightened.

A receding-horizon re-plan at step ``i`` (``problem.fixed_inputs`` with ``i`` rows) has a measured past:
its disturbances ``w_0 .. w_{i-1}`` already acted, so the sums above run over ``j >= i`` only
(:func:`history_steps`) and the past's rows are the nominal ones, on fixed values.

Under a disjunction the robust row is guarded as the nominal one (:mod:`mtlmilp.encoding.predicates`),
so a choice of face or step is made once for all disturbances: sound, and conservative.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np

from ..errors import EncodingError
from ..problem import Problem
from ..systems.linear import LinearSystem, interval_image
from .model import MilpBuilder
from .predicates import _FEAS_TOL, AtomEncoder

__all__ = ["PolicyColumns", "RobustAtomEncoder", "encode_policy", "history_steps", "robust_state_bounds"]


def history_steps(problem: Problem) -> int:
    """``i``, the steps a receding-horizon re-plan has already taken (``problem.fixed_inputs``'s rows).

    Their inputs are applied and their disturbances measured: only ``w_i .. w_{N-1}`` range over the box,
    the nominal trajectory has ``E c`` from step ``i`` on only, and the policy feeds back ``w_j``, ``j >= i``.
    """
    return 0 if problem.fixed_inputs is None else int(problem.fixed_inputs.shape[0])


@dataclass
class PolicyColumns:
    """The policy's columns and the state responses, and the shared margin columns.

    ``K_kj = Kp[k, j] - Km[k, j]`` (m, q) column indices of its non-negative parts (``-1``: none, ``j >= k``
    or open loop), ``|K| <= K_max``; ``P_kj = Pp[k, j] - Pm[k, j]`` (n, q) likewise (``-1``: a constant,
    ``P_const[k, j]``), with interval bounds ``P_lo``, ``P_hi``.
    """

    problem: Problem
    builder: MilpBuilder
    affine: bool
    Kp: np.ndarray
    Km: np.ndarray
    K_max: np.ndarray
    Pp: np.ndarray
    Pm: np.ndarray
    P_const: np.ndarray
    P_lo: np.ndarray
    P_hi: np.ndarray
    radius: np.ndarray
    #: The first step whose disturbance ranges over the box (:func:`history_steps`); earlier ones are measured.
    first: int = 0
    _margins: dict = field(default_factory=dict)
    _t_rows: list = field(default_factory=list)
    #: State coordinates whose robust bounds a margin's column bound relies on (they must get their rows).
    relied_on: set = field(default_factory=set)

    @property
    def N(self) -> int:
        return self.Pp.shape[1]

    def state_margin(self, c: np.ndarray, k: int) -> tuple[int | None, float, float, float]:
        """The largest increase of ``c.x_k`` over the box: ``coef * column + const`` (column may be None), and
        the largest value of the column part, as ``(column, coef, const, max_term)``."""
        c = np.asarray(c, dtype=float)
        nrm = float(np.linalg.norm(c))
        if k == 0 or nrm == 0.0:
            return None, 0.0, 0.0, 0.0
        unit = c / nrm
        first = unit[np.flatnonzero(np.abs(unit) > 1e-12)[0]]
        unit = unit if first > 0 else -unit
        key = (k, tuple(np.round(unit, 12)))
        got = self._margins.get(key)
        if got is None:
            got = self._margins[key] = self._margin(unit, k)
        col, const, hi = got
        return col, nrm, nrm * const, nrm * hi

    def _margin(self, c: np.ndarray, k: int) -> tuple[int | None, float, float]:
        """``S = sum_{j<k} sum_q r_q |c.P_kj[:, q]|`` as ``(column or None, constant part, max of the column)``.

        ``P = P+ - P-`` with both parts non-negative, so along a coordinate ``e_i`` the term is
        ``r_q (P+ + P-)[i, q]`` (no row: at least ``|P[i, q]|``, and equal where it matters); along any
        other direction an auxiliary ``t >= +-c.P`` per (step, component).
        """
        r = self.radius
        const = 0.0
        nonzero = np.flatnonzero(c != 0)
        coordinate = int(nonzero[0]) if len(nonzero) == 1 else None
        s_cols: list[int] = []
        s_vals: list[float] = []
        total = 0.0
        t_terms: list[tuple[int, int, float, float]] = []  # (j, q, bound, r_q)
        for j in range(self.first, k):
            for q in range(len(r)):
                if r[q] == 0:
                    continue
                if self.Pp[k, j, 0, q] < 0:  # a constant response (k = j + 1: E)
                    const += r[q] * abs(float(c @ self.P_const[k, j, :, q]))
                    continue
                lo, hi = interval_image(c[None, :], self.P_lo[k, j, :, q], self.P_hi[k, j, :, q])
                bound = max(abs(float(lo[0])), abs(float(hi[0])))
                if bound <= 0:
                    continue
                total += r[q] * bound
                if coordinate is not None:
                    s_cols += [int(self.Pp[k, j, coordinate, q]), int(self.Pm[k, j, coordinate, q])]
                    s_vals += [float(r[q] * c[coordinate])] * 2
                else:
                    t_terms.append((j, q, bound, float(r[q])))
        if not s_cols and not t_terms:
            return None, const, 0.0
        b = self.builder
        # the robust state bounds (always added) give S_{e_i} <= (hi_i - lo_i) / 2, and |c.v| <= sum_i |c_i| |v_i|:
        # a far smaller bound than the intervals of P when the gains' bounds are loose (big-M values follow it)
        sysm = self.problem.system
        half = (np.asarray(sysm.state_upper, float) - np.asarray(sysm.state_lower, float)) / 2.0
        used = np.abs(c) > 0
        if np.all(np.isfinite(half[used])):
            total = min(total, float(np.abs(c[used]) @ half[used]))
            self.relied_on.update(int(i) for i in np.flatnonzero(used))
        if t_terms:
            t = b.add_vars(len(t_terms), 0.0, [tm[2] for tm in t_terms], name="robust_abs")
            for ti, (j, q, _bound, rq) in zip(t, t_terms):
                cols = np.concatenate([self.Pp[k, j, nonzero, q], self.Pm[k, j, nonzero, q], [ti]])
                pv = c[nonzero]
                # t - c.P+ + c.P- >= 0 and t + c.P+ - c.P- >= 0
                self._t_rows.append((cols, np.concatenate([-pv, pv, [1.0]]), 0.0, np.inf))
                self._t_rows.append((cols, np.concatenate([pv, -pv, [1.0]]), 0.0, np.inf))
                s_cols.append(int(ti))
                s_vals.append(rq)
        S = int(b.add_vars(1, 0.0, total, name="robust_margin")[0])
        self._t_rows.append((np.array([S, *s_cols]), np.array([1.0, *(-v for v in s_vals)]), 0.0, 0.0))
        # the fixed part (the latest disturbance's, P_{k,k-1} = E) stays: S holds only the policy's terms
        return S, const, total

    def flush(self) -> None:
        """Add the margins' rows (collected while the atoms asked for them)."""
        if not self._t_rows:
            return
        sizes = [len(cols) for cols, *_ in self._t_rows]
        rows = np.repeat(np.arange(len(sizes)), sizes)
        self.builder.add_rows(rows, np.concatenate([c for c, *_ in self._t_rows]),
                              np.concatenate([v for _, v, *_ in self._t_rows]),
                              np.array([lo for *_, lo, _ in self._t_rows]),
                              np.array([hi for *_, hi in self._t_rows]), name="robust_margins", n_rows=len(sizes))
        self._t_rows.clear()


def encode_policy(builder: MilpBuilder, problem: Problem, traj, affine: bool) -> PolicyColumns:
    """Add the policy's gains, the state responses ``P`` and the robust input bounds.

    ``traj`` is the nominal trajectory (its ``u`` columns are ``ubar``, its dynamics carry ``E c``).
    The robust state bounds follow with :func:`robust_state_bounds` (after the formula's rows, which
    decide which margins exist).
    """
    sysm = problem.system
    dist = problem.disturbance
    assert dist is not None  # Problem's validator: robust needs a disturbance
    A, B, E = np.asarray(sysm.A, float), np.asarray(cast(LinearSystem, sysm).B, float), dist.matrix
    n, m = B.shape
    q = E.shape[1]
    N = problem.horizon_steps
    r = dist.radius
    first = history_steps(problem)
    ulo, uhi = np.asarray(sysm.input_lower, float), np.asarray(sysm.input_upper, float)
    Kp = -np.ones((N, N, m, q), dtype=np.int64)
    Km = -np.ones((N, N, m, q), dtype=np.int64)
    K_lo = np.zeros((N, N, m, q))
    K_hi = np.zeros((N, N, m, q))
    if affine:
        span = uhi - ulo
        active = r > 0
        if np.any(active) and not np.all(np.isfinite(span)):
            raise EncodingError("affine disturbance feedback needs finite input bounds (they bound the gains, "
                                "hence the big-M values): give input_lower/input_upper, or use policy open-loop")
        with np.errstate(divide="ignore", invalid="ignore"):
            kmax = np.where(active[None, :], span[:, None] / (2.0 * np.where(active, r, 1.0))[None, :], 0.0)
        for k in range(first + 1, N):
            for j in range(first, k):
                Kp[k, j] = builder.add_vars(m * q, 0.0, kmax.reshape(-1), name="gain").reshape(m, q)
                Km[k, j] = builder.add_vars(m * q, 0.0, kmax.reshape(-1), name="gain").reshape(m, q)
                K_lo[k, j], K_hi[k, j] = -kmax, kmax
    Pp = -np.ones((N + 1, N, n, q), dtype=np.int64)
    Pm = -np.ones((N + 1, N, n, q), dtype=np.int64)
    P_const = np.zeros((N + 1, N, n, q))
    P_lo = np.zeros((N + 1, N, n, q))
    P_hi = np.zeros((N + 1, N, n, q))
    rows: list[tuple[list[int], list[float], float]] = []
    for j in range(first, N):  # the measured past's disturbances are no longer uncertain: no response
        P_const[j + 1, j] = E
        P_lo[j + 1, j] = P_hi[j + 1, j] = E
        for k in range(j + 1, N):
            if not affine:
                P_const[k + 1, j] = A @ P_const[k, j]
                P_lo[k + 1, j] = P_hi[k + 1, j] = P_const[k + 1, j]
                continue
            # interval bounds of A P_kj + B K_kj, column by column
            for qq in range(q):
                alo, ahi = interval_image(A, P_lo[k, j, :, qq], P_hi[k, j, :, qq])
                blo, bhi = interval_image(B, K_lo[k, j, :, qq], K_hi[k, j, :, qq])
                P_lo[k + 1, j, :, qq], P_hi[k + 1, j, :, qq] = alo + blo, ahi + bhi
            big = np.maximum(np.abs(P_lo[k + 1, j]), np.abs(P_hi[k + 1, j])).reshape(-1)
            Pp[k + 1, j] = builder.add_vars(n * q, 0.0, big, name="response").reshape(n, q)
            Pm[k + 1, j] = builder.add_vars(n * q, 0.0, big, name="response").reshape(n, q)
            # P_{k+1,j} - A P_kj - B K_kj = 0 (P_kj a constant when k = j + 1)
            for i in range(n):
                for qq in range(q):
                    cs, vs = [int(Pp[k + 1, j, i, qq]), int(Pm[k + 1, j, i, qq])], [1.0, -1.0]
                    rhs = 0.0
                    for l in np.flatnonzero(A[i]):
                        if Pp[k, j, l, qq] >= 0:
                            cs += [int(Pp[k, j, l, qq]), int(Pm[k, j, l, qq])]
                            vs += [-A[i, l], A[i, l]]
                        else:
                            rhs += A[i, l] * P_const[k, j, l, qq]
                    for l in np.flatnonzero(B[i]):
                        if Kp[k, j, l, qq] >= 0:
                            cs += [int(Kp[k, j, l, qq]), int(Km[k, j, l, qq])]
                            vs += [-B[i, l], B[i, l]]
                    rows.append((cs, vs, rhs))
    if rows:
        sizes = [len(cs) for cs, _, _ in rows]
        builder.add_rows(np.repeat(np.arange(len(rows)), sizes), np.concatenate([cs for cs, _, _ in rows]),
                         np.concatenate([vs for _, vs, _ in rows]), np.array([x[2] for x in rows]),
                         np.array([x[2] for x in rows]), name="responses", n_rows=len(rows))
    pc = PolicyColumns(problem, builder, affine, Kp, Km, K_hi, Pp, Pm, P_const, P_lo, P_hi, r, first=first)
    _robust_input_bounds(pc, traj)
    return pc


def robust_state_bounds(pc: PolicyColumns, traj, states=None) -> None:
    """``xbar_k +- S <= bounds`` for every finite bound of the states ``states`` (default all) and of every
    state a margin's column bound relies on.  A caller that leaves states out solves a relaxation and must
    check those bounds over the box afterwards (the adversary does)."""
    problem, builder = pc.problem, pc.builder
    sysm = problem.system
    n = sysm.n_states
    N = pc.N
    chosen = set(range(n)) if states is None else set(states) | pc.relied_on
    lo, hi = np.asarray(sysm.state_lower, float), np.asarray(sysm.state_upper, float)
    cols_l: list = []
    vals_l: list = []
    los: list = []
    his: list = []
    for k in range(1, N + 1):
        for i in sorted(chosen):
            if not (np.isfinite(lo[i]) or np.isfinite(hi[i])):
                continue
            col, coef, const, _ = pc.state_margin(np.eye(n)[i], k)
            x = int(traj.x[k, i])
            for sign, bound in ((1.0, hi[i]), (-1.0, lo[i])):
                if not np.isfinite(bound):
                    continue
                # sign * x + S <= sign * bound
                cs, vs = [x], [sign]
                if col is not None:
                    cs.append(col)
                    vs.append(coef)
                cols_l.append(cs)
                vals_l.append(vs)
                los.append(-np.inf)
                his.append(sign * bound - const)
    _add(builder, cols_l, vals_l, los, his, "robust_state_bounds")
    pc.flush()


def _add(builder: MilpBuilder, cols_l, vals_l, los, his, name: str) -> None:
    if cols_l:
        sizes = [len(c) for c in cols_l]
        builder.add_rows(np.repeat(np.arange(len(sizes)), sizes), np.concatenate(cols_l), np.concatenate(vals_l),
                         np.array(los), np.array(his), name=name, n_rows=len(sizes))


def _robust_input_bounds(pc: PolicyColumns, traj) -> None:
    """``ubar_k +- S^u <= bounds`` for every finite input bound, ``S^u = sum_{j,q} r_q |K_kj[i, q]|``."""
    builder = pc.builder
    sysm = pc.problem.system
    N = pc.N
    cols_l: list = []
    vals_l: list = []
    los: list = []
    his: list = []
    ulo, uhi = np.asarray(sysm.input_lower, float), np.asarray(sysm.input_upper, float)
    r = pc.radius
    if pc.affine:
        for k in range(1, N):
            for i in range(sysm.n_inputs):
                # S^u = sum r_q (K+ + K-)[i, q] >= sum r_q |K[i, q]|
                terms = [(int(pc.Kp[k, j, i, q]), int(pc.Km[k, j, i, q]), float(r[q]))
                         for j in range(pc.first, k) for q in range(len(r)) if r[q] > 0 and pc.Kp[k, j, i, q] >= 0]
                if not terms:
                    continue
                u = int(traj.u[k, i])
                for sign, bound in ((1.0, uhi[i]), (-1.0, ulo[i])):
                    if not np.isfinite(bound):
                        continue
                    cols_l.append([u, *(c for kp, km, _ in terms for c in (kp, km))])
                    vals_l.append([sign, *(v for _, _, rq in terms for v in (rq, rq))])
                    los.append(-np.inf)
                    his.append(sign * bound)
    _add(builder, cols_l, vals_l, los, his, "robust_input_bounds")


class RobustAtomEncoder(AtomEncoder):
    """:class:`AtomEncoder` whose every row holds for every disturbance of the box (its robust counterpart).

    A safe row ``a.y_k <= thr`` becomes ``a.ybar_k + S <= thr``, a separating face ``a.y_k >= thr``
    becomes ``a.ybar_k - S >= thr``, with ``S`` the margin of direction ``C^T a`` at step ``k``
    (:meth:`PolicyColumns.state_margin`); big-M values add the margin's largest value.
    """

    def __init__(self, *args, policy: PolicyColumns, C: np.ndarray, **kwargs):
        super().__init__(*args, **kwargs)
        if self.rho_col is not None:
            raise EncodingError("robust synthesis does not maximise robustness")
        self.policy = policy
        self.C = np.asarray(C, float)

    def _margin(self, a: np.ndarray, k: int):
        return self.policy.state_margin(self.C.T @ a, k)

    def safe(self, node, k: int, guard: int | None) -> None:
        hs = self.halfspaces(node, k)
        cols_k = self.y[k]
        for a, b, (nz, a_nz) in zip(hs.A, hs.b, self._face_nonzeros(node, hs, k)):
            col, coef, const, top = self._margin(a, k)
            thr = b - self.rho - const
            cols, vals = cols_k[nz], a_nz
            if col is not None:
                cols, vals = np.append(cols, col), np.append(vals, coef)
            if guard is None:
                self.sink.add(cols, vals, -np.inf, thr)
                continue
            _, mx = self._bounds(a, k, hs.label, "max")
            M = mx + top - thr
            if M <= _FEAS_TOL:
                continue
            self.sink.add(np.append(cols, guard), np.append(vals, M), -np.inf, thr + M)

    def unsafe(self, node, k: int, guard: int | None) -> np.ndarray | None:
        hs = self.halfspaces(node, k)
        cols_k = self.y[k]
        faces, Ms, margins = [], [], []
        for i, (a, b) in enumerate(zip(hs.A, hs.b)):
            col, coef, const, top = self._margin(a, k)
            thr = b + self.rho + const
            mn, mx = self._bounds(a, k, hs.label, "min")
            if mn - top >= thr - _FEAS_TOL:
                return None  # this face always separates, whatever the disturbance
            if mx < thr - _FEAS_TOL:
                continue  # this face can never separate
            faces.append(i)
            Ms.append(thr + top - mn)
            margins.append((col, coef, thr))
        if not faces:
            self.false(guard)
            return np.zeros(0, dtype=np.int64)
        w = self.builder.add_vars(len(faces), 0.0, 1.0, integer=True, name="face")
        if guard is None:
            self.sink.add(w, np.ones(len(faces)), 1.0, np.inf)
        else:
            self.sink.add(np.append(w, guard), np.append(np.ones(len(faces)), -1.0), 0.0, np.inf)
        nonzeros = self._face_nonzeros(node, hs, k)
        for wi, i, M, (col, coef, thr) in zip(w, faces, Ms, margins):
            nz, a_nz = nonzeros[i]
            cols, vals = np.append(cols_k[nz], wi), np.append(a_nz, -M)
            if col is not None:
                cols, vals = np.append(cols, col), np.append(vals, -coef)
            self.sink.add(cols, vals, thr - M, np.inf)
        return w
