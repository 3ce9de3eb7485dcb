"""HiGHS backend (highspy), with live edits for warm LP re-solves.

The model goes in as one :class:`highspy.HighsLp` filled from the CSC arrays of
the :class:`~mtlmilp.encoding.model.MilpModel` (the fast path: no per-column
Python objects).  With ``relax=True`` the integrality is dropped and the object
is the node LP of a branch-and-bound: after row or column bound changes the
next :meth:`HighsBackend.solve` starts dual simplex from the current basis,
and HiGHS skips presolve because a valid basis is present.

Facts this module relies on (``shared/reference/solver-facts.md``): the
``threads`` option only takes effect after ``resetGlobalScheduler(True)``
once a solve has run in the process; a time-limit stop may leave no primal
solution; HiGHS does not always honour its time limit promptly, so an
interrupt callback enforces our own wall-clock deadline.  A QP (HiGHS's
active-set solver) reads its time limit and its own interrupt callback every
iteration, so a QP always has the callback armed (Ctrl-C), and is solved with
``qp_regularization_value = 0`` (the default perturbs the Hessian).
"""

from __future__ import annotations

import time
from typing import Any, cast

import numpy as np

from mtlmilp.encoding.model import MilpModel
from mtlmilp.errors import SolverError
from mtlmilp.geometry.small_lp import set_highs_threads
from mtlmilp.solvers.backends.base import (
    Backend,
    BackendResult,
    ClosedModel,
    SolverOptions,
    bounds_pair,
    check_indices,
    csr_pieces,
    model_names,
)
from mtlmilp.solvers import interrupt
from mtlmilp.status import Status

__all__ = ["HighsBackend", "HIGHS_STATUS_MAP"]

_RawHighs: Any  # highspy's bare core, or its public class
try:  # pragma: no cover - import guard
    import highspy
except ImportError:  # pragma: no cover
    highspy = None  # type: ignore[assignment]  # the backend then refuses to start
    _RawHighs = None
else:
    try:  # the bare core: no banner, no Python callbacks
        from highspy._core import _Highs as _RawHighs
    except ImportError:  # pragma: no cover - other highspy layouts: the public class works too
        _RawHighs = highspy.Highs

#: HiGHS model status name -> (status with a primal solution, status without).
HIGHS_STATUS_MAP: dict[str, tuple[Status, Status]] = {
    "kNotset": (Status.ERROR, Status.ERROR),
    "kLoadError": (Status.ERROR, Status.ERROR),
    "kModelError": (Status.ERROR, Status.ERROR),
    "kPresolveError": (Status.ERROR, Status.ERROR),
    "kSolveError": (Status.ERROR, Status.ERROR),
    "kPostsolveError": (Status.ERROR, Status.ERROR),
    "kModelEmpty": (Status.OPTIMAL, Status.OPTIMAL),
    "kOptimal": (Status.OPTIMAL, Status.ERROR),
    "kInfeasible": (Status.INFEASIBLE, Status.INFEASIBLE),
    # not proven either way; our models are bounded in practice, but we do not guess
    "kUnboundedOrInfeasible": (Status.ERROR, Status.ERROR),
    "kUnbounded": (Status.ERROR, Status.ERROR),
    "kObjectiveBound": (Status.FEASIBLE, Status.ERROR),
    "kObjectiveTarget": (Status.FEASIBLE, Status.ERROR),
    "kTimeLimit": (Status.FEASIBLE, Status.TIME_LIMIT),
    "kIterationLimit": (Status.FEASIBLE, Status.TIME_LIMIT),
    "kUnknown": (Status.FEASIBLE, Status.ERROR),
    "kSolutionLimit": (Status.FEASIBLE, Status.TIME_LIMIT),
    # interrupts come from our own wall-clock guard
    "kInterrupt": (Status.FEASIBLE, Status.TIME_LIMIT),
    "kHighsInterrupt": (Status.FEASIBLE, Status.TIME_LIMIT),
    "kMemoryLimit": (Status.FEASIBLE, Status.ERROR),
}

_GUARD_SLACK_S = 0.25


def _require_highspy() -> None:
    if highspy is None:
        raise SolverError("HiGHS is not available: install `highspy` (pip install highspy)")


def _check(status, what: str) -> None:
    if status == highspy.HighsStatus.kError:
        raise SolverError(f"HiGHS failed in {what}")


def _guard_callback(callback_type, message, data_out, data_in, state):
    """Our deadline (``state[0]``), for a MIP progress reports to ``state[1]`` (a Ticker or None), and the stop check."""
    deadline, ticker, stop = state
    if data_in is not None and (time.perf_counter() > deadline[0] or stop()):
        data_in.user_interrupt = True  # our deadline, or Ctrl-C (solvers/interrupt.py)
    if ticker is None or data_out is None:
        return
    cb = highspy.cb.HighsCallbackType
    if callback_type == cb.kCallbackMipImprovingSolution:
        ticker.emit("incumbent", data_out.mip_node_count, data_out.mip_primal_bound, data_out.mip_dual_bound)
    elif callback_type == cb.kCallbackMipInterrupt and ticker.due():
        ticker.emit("tick", data_out.mip_node_count, data_out.mip_primal_bound, data_out.mip_dual_bound)


class HighsBackend(Backend):
    """A live HiGHS model of a :class:`~mtlmilp.encoding.model.MilpModel`.

    Solves

    .. math::

        \\min_x c^\\top x \\;\\text{s.t.}\\; r^{lo} \\le A x \\le r^{hi},\\;
        l \\le x \\le u,\\; x_j \\in \\mathbb{Z}\\ (j \\in \\mathcal{I}),

    or its LP relaxation (``relax=True``: :math:`\\mathcal{I} = \\emptyset`).  A model
    with a quadratic term (:attr:`MilpModel.q`) goes in with its Hessian;
    HiGHS solves it as a convex QP when no column is integer (it has no
    mixed-integer QP solver: callers refuse that combination first).

    Parameters
    ----------
    model : MilpModel
    options : SolverOptions, optional
    relax : bool
        Drop integrality (the LP is warm re-solved after edits).

    Raises
    ------
    SolverError
        If highspy is missing or rejects the model.
    """

    def __init__(self, model: MilpModel, options: SolverOptions | None = None, relax: bool = False):
        _require_highspy()
        self.model = model
        self.options = options or SolverOptions()
        self.relax = bool(relax)
        self._deadline = [np.inf]
        self._guard_on = False
        h = _RawHighs()
        # must precede every other call, or HiGHS prints its banner
        h.setOptionValue("output_flag", bool(self.options.verbose))
        h.setOptionValue("log_to_console", bool(self.options.verbose))
        h.setOptionValue("random_seed", int(self.options.seed))
        h.setOptionValue("mip_rel_gap", float(self.options.mip_gap))
        # HiGHS's default absolute gap (1e-6) would override a tight relative gap near a zero optimum.
        h.setOptionValue("mip_abs_gap", 1e-9)
        if self.relax:
            h.setOptionValue("solver", "simplex")
        if model.is_quadratic:
            # HiGHS adds qp_regularization_value (1e-7) to the Hessian's diagonal: the optimum of another
            # problem.  And on a singular Hessian (a zero input weight) the perturbed active-set method
            # cycled at one objective value without end (doorway2 with input weights [1, 0]: 120,000
            # iterations in 2 s), where the QP as stated takes 83.
            h.setOptionValue("qp_regularization_value", 0.0)
        self._h = h
        self._integrality = np.zeros(model.n_cols, dtype=bool) if self.relax else model.integrality.copy()
        self._n_cols = model.n_cols
        self._n_rows = model.n_rows
        self._pass_model(model)

    # -- loading ----------------------------------------------------------
    def _pass_model(self, model: MilpModel) -> None:
        lp = highspy.HighsLp()
        lp.num_col_ = model.n_cols
        lp.num_row_ = model.n_rows
        lp.col_cost_ = np.asarray(model.c, dtype=float)
        lp.col_lower_ = np.asarray(model.col_lo, dtype=float)
        lp.col_upper_ = np.asarray(model.col_hi, dtype=float)
        lp.row_lower_ = np.asarray(model.row_lo, dtype=float)
        lp.row_upper_ = np.asarray(model.row_hi, dtype=float)
        A = model.A
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.num_col_ = model.n_cols
        lp.a_matrix_.num_row_ = model.n_rows
        lp.a_matrix_.start_ = A.indptr.astype(np.int32)
        lp.a_matrix_.index_ = A.indices.astype(np.int32)
        lp.a_matrix_.value_ = A.data.astype(float)
        _check(self._h.passModel(lp), "passModel")
        if model.is_quadratic:
            # HiGHS minimises c'x + 1/2 x'Hx: H = 2 diag(q), lower triangle by columns
            cols = np.flatnonzero(cast(np.ndarray, model.q)).astype(np.int32)
            start = np.searchsorted(cols, np.arange(model.n_cols + 1)).astype(np.int32)
            _check(self._h.passHessian(model.n_cols, cols.size, int(highspy.HessianFormat.kTriangular), start,
                                       cols, 2.0 * np.asarray(model.q, float)[cols]), "passHessian")
        integer = np.flatnonzero(self._integrality).astype(np.int32)
        if integer.size:
            # one vectorised call instead of a Python list of HighsVarType
            _check(
                self._h.changeColsIntegrality(integer.size, integer, np.ones(integer.size, dtype=np.uint8)),
                "changeColsIntegrality",
            )

    @property
    def n_cols(self) -> int:
        return self._n_cols

    @property
    def n_rows(self) -> int:
        return self._n_rows

    @property
    def highs(self):
        """The underlying ``highspy`` object (for tests and advanced use; no algorithm of mtlmilp uses it)."""
        return self._h

    def set_presolve(self, on: bool) -> None:
        _check(self._h.setOptionValue("presolve", "on" if on else "off"), "setOptionValue(presolve)")

    def close(self) -> None:
        """Free the HiGHS model now (idempotent)."""
        if not isinstance(self._h, ClosedModel):
            self._h.clearModel()
            self._h = ClosedModel("HiGHS")

    # -- solving ----------------------------------------------------------
    def _apply_threads(self) -> None:
        # one bookkeeping for the process-wide scheduler, shared with the geometry's small LPs
        set_highs_threads(self._h, int(self.options.threads))

    def _arm_guard(self) -> None:
        limit = self.options.time_limit
        progress = self.options.progress if self._integrality.any() else None
        if limit is None:
            self._h.setOptionValue("time_limit", np.inf)
            self._deadline[0] = np.inf
            if progress is None and not self._integrality.any() and not self.model.is_quadratic:
                return  # an LP: no callback per simplex iteration (Ctrl-C is polled between LPs)
        else:
            self._h.setOptionValue("time_limit", float(limit))
            self._deadline[0] = time.perf_counter() + limit + max(_GUARD_SLACK_S, 0.1 * limit)
        if not self._guard_on:
            from mtlmilp.solvers.progress import Ticker

            cb = highspy.cb.HighsCallbackType
            ticker = Ticker(progress, "full") if progress is not None else None
            # highspy keeps no reference to the user data: hold it here, or the callback reads freed memory
            self._callback_state = (self._deadline, ticker, interrupt.stop_check())
            _check(self._h.setCallback(_guard_callback, self._callback_state), "setCallback")
            kinds = [cb.kCallbackSimplexInterrupt, cb.kCallbackIpmInterrupt, cb.kCallbackMipInterrupt]
            qp_kind = getattr(cb, "kHighsCallbackQpInterrupt", getattr(cb, "kCallbackQpInterrupt", None))
            if qp_kind is not None:  # the active-set QP solver polls it every iteration (a QP has no other)
                kinds.append(qp_kind)
            if ticker is not None:
                kinds.append(cb.kCallbackMipImprovingSolution)
            for kind in kinds:
                _check(self._h.startCallback(kind), "startCallback")
            self._guard_on = True

    def solve(self) -> BackendResult:
        """Run HiGHS on the current model.

        Returns
        -------
        BackendResult
            ``status`` follows :data:`HIGHS_STATUS_MAP`: a limit with a primal
            solution gives ``FEASIBLE``, without one ``TIME_LIMIT``.
        """
        h = self._h
        self._apply_threads()
        self._arm_guard()
        t0 = time.perf_counter()
        run_status = h.run()
        solve_s = time.perf_counter() - t0
        model_status = h.getModelStatus()
        raw = model_status.name
        info = h.getInfo()
        has_primal = int(info.primal_solution_status) == int(highspy.SolutionStatus.kSolutionStatusFeasible)
        if raw == "kModelEmpty":
            has_primal = True
        message = ""
        if raw in HIGHS_STATUS_MAP:
            with_sol, without_sol = HIGHS_STATUS_MAP[raw]
        else:  # a status a newer highspy added: say so instead of a silent error
            with_sol = without_sol = Status.ERROR
            message = f"HiGHS model status `{raw}` is not recognised by mtlmilp (treated as an error)"
        status = with_sol if has_primal else without_sol
        if run_status == highspy.HighsStatus.kError and status is not Status.INFEASIBLE:
            status = Status.ERROR
        x = objective = bound = gap = None
        if has_primal and status.has_solution:
            x = np.asarray(h.getSolution().col_value, dtype=float)[: self._n_cols].copy()
            objective = float(info.objective_function_value)
        is_mip = bool(self._integrality.any())
        if is_mip:
            nodes = max(int(info.mip_node_count), 0)
            if status.has_solution or status is Status.TIME_LIMIT:
                b = float(info.mip_dual_bound)
                bound = b if np.isfinite(b) else None
                g = float(info.mip_gap)
                gap = g if np.isfinite(g) else None
        else:
            nodes = 0
            if status is Status.OPTIMAL:
                bound, gap = objective, 0.0
        return BackendResult(
            status=status,
            raw_status=raw,
            x=x,
            objective=objective,
            bound=bound,
            gap=gap,
            iterations=max(int(info.simplex_iteration_count), 0) + max(int(getattr(info, "qp_iteration_count", 0)), 0),
            nodes=nodes,
            solve_s=solve_s,
            message=message,
        )

    def tune_for_resolves(self) -> None:
        """Devex pricing and no scaling: after each edit HiGHS would otherwise rescale the LP and rebuild
        its dual steepest-edge weights, a fixed cost of every re-solve.  Measured on bnb's node LPs
        (4-obstacle eventually family, N = 120, 821 LPs): 5.8 s -> 4.0 s of CPU, same nodes and optimum."""
        _check(self._h.setOptionValue("simplex_dual_edge_weight_strategy", 1), "setOptionValue(devex)")
        _check(self._h.setOptionValue("simplex_scale_strategy", 0), "setOptionValue(simplex_scale_strategy)")

    def dual_ray(self):
        """HiGHS's dual ray of the last LP solve (``getDualRay``), or ``None`` when it has none."""
        if self._integrality.any():
            return None
        try:
            status, has_ray, values = self._h.getDualRay()
        except Exception:  # noqa: BLE001 - an older highspy without the call: no ray
            return None
        if status == highspy.HighsStatus.kError or not has_ray:
            return None
        ray = np.asarray(values, dtype=float)[: self._n_rows]
        return ray if ray.size == self._n_rows and np.all(np.isfinite(ray)) else None

    # -- live edits -------------------------------------------------------
    def change_row_bounds(self, idx, lo, hi) -> None:
        idx, lo, hi = bounds_pair(idx, lo, hi, self._n_rows, "row")
        if idx.size:
            _check(self._h.changeRowsBounds(idx.size, idx.astype(np.int32), lo, hi), "changeRowsBounds")

    def change_col_bounds(self, idx, lo, hi) -> None:
        idx, lo, hi = bounds_pair(idx, lo, hi, self._n_cols, "column")
        if idx.size:
            _check(self._h.changeColsBounds(idx.size, idx.astype(np.int32), lo, hi), "changeColsBounds")

    def change_costs(self, idx, costs) -> None:
        idx, costs, _ = bounds_pair(idx, costs, costs, self._n_cols, "column")
        if idx.size:
            _check(self._h.changeColsCost(idx.size, idx.astype(np.int32), costs), "changeColsCost")

    def set_integrality(self, idx, integer) -> None:
        """Mark columns integer or continuous.

        With ``relax=True`` this makes the named columns integer in the live
        model, i.e. the caller explicitly turns the LP back into a MIP.
        """
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        flags = np.broadcast_to(np.asarray(integer, dtype=bool), idx.shape)
        check_indices(idx, self._n_cols, "column")
        if idx.size:
            _check(
                self._h.changeColsIntegrality(idx.size, idx.astype(np.int32), flags.astype(np.uint8)),
                "changeColsIntegrality",
            )
            self._integrality[idx] = flags

    def add_cols(self, lb, ub, cost=0.0, integer=False) -> np.ndarray:
        """Append columns with no matrix entries (``integer`` ignored when relaxed)."""
        lb = np.atleast_1d(np.asarray(lb, dtype=float))
        ub = np.broadcast_to(np.asarray(ub, dtype=float), lb.shape).astype(float)
        cost = np.broadcast_to(np.asarray(cost, dtype=float), lb.shape).astype(float)
        k = lb.size
        empty_i = np.zeros(0, dtype=np.int32)
        _check(self._h.addCols(k, cost, lb, ub, 0, empty_i, empty_i, np.zeros(0)), "addCols")
        idx = np.arange(self._n_cols, self._n_cols + k, dtype=np.int64)
        self._n_cols += k
        flags = np.broadcast_to(np.asarray(integer, dtype=bool), lb.shape) & (not self.relax)
        self._integrality = np.concatenate([self._integrality, flags])
        if flags.any():
            sel = idx[flags].astype(np.int32)
            _check(self._h.changeColsIntegrality(sel.size, sel, np.ones(sel.size, dtype=np.uint8)),
                   "changeColsIntegrality")
        return idx

    def add_rows(self, rows, cols, vals, lo, hi) -> np.ndarray:
        """Append rows ``lo <= M x <= hi`` given as LOCAL COO triplets."""
        lo_arr = np.atleast_1d(np.asarray(lo, dtype=float))
        hi_arr = np.atleast_1d(np.asarray(hi, dtype=float))
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        r = max(lo_arr.size, hi_arr.size, int(rows.max()) + 1 if rows.size else 0)
        lo_arr = np.broadcast_to(lo_arr, (r,)).astype(float)
        hi_arr = np.broadcast_to(hi_arr, (r,)).astype(float)
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        check_indices(cols, self._n_cols, "column")
        starts, index, value = csr_pieces(rows, cols, vals, r)
        _check(self._h.addRows(r, lo_arr, hi_arr, index.size, starts, index, value), "addRows")
        idx = np.arange(self._n_rows, self._n_rows + r, dtype=np.int64)
        self._n_rows += r
        return idx

    def write_model(self, path: str) -> None:
        """Write the model with HiGHS's ``writeModel`` (the format follows the suffix: ``.mps`` or ``.lp``).

        Columns and rows are named after the model's blocks (:func:`.base.model_names`).
        """
        cols, rows = model_names(self.model)
        for j, name in enumerate(cols[: self._n_cols]):
            _check(self._h.passColName(j, name), "passColName")
        for i, name in enumerate(rows[: self._n_rows]):
            _check(self._h.passRowName(i, name), "passRowName")
        _check(self._h.writeModel(str(path)), f"writeModel({path})")

    def set_start(self, x) -> None:
        """Offer ``x`` (all current columns) as the start of the next MIP solve."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != self._n_cols:
            raise SolverError(f"`x` has {x.size} entries, the model has {self._n_cols} columns")
        idx = np.arange(self._n_cols, dtype=np.int32)
        _check(self._h.setSolution(self._n_cols, idx, x), "setSolution")
