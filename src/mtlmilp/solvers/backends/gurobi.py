"""Gurobi backend (gurobipy), same interface as the HiGHS one.

gurobipy is imported when a :class:`GurobiBackend` is created, so the package
works without it.  The pip wheel carries a size-limited licence (at most 2000
variables and 2000 linear constraints); ``optimize()`` then fails with error
10010, which is raised here as :class:`~mtlmilp.errors.SolverLicenseError`.

Gurobi has no ranged rows, so a row :math:`lo < a^\\top x < hi` with both
bounds finite is stored as :math:`a^\\top x - s = 0`, :math:`lo \\le s \\le hi`
with a range column :math:`s` that is not part of the reported solution.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from mtlmilp.encoding.model import MilpModel
from mtlmilp.errors import SolverError, SolverLicenseError
from mtlmilp.solvers.backends.base import (Backend, BackendResult, ClosedModel, SolverOptions, bounds_pair,
                                          check_indices)
from mtlmilp.status import Status

__all__ = ["GurobiBackend", "GUROBI_STATUS_MAP", "PIP_LICENSE_LIMIT", "PIP_QUADRATIC_LIMIT"]

#: Largest number of variables / linear constraints of the pip licence.
PIP_LICENSE_LIMIT = 2000
#: Largest number of variables of the pip licence once the objective has a quadratic term.
PIP_QUADRATIC_LIMIT = 200
_SIZE_LIMIT_ERRNO = 10010
_INF = 1e100  # GRB.INFINITY

#: Gurobi status code -> (raw name, status with a solution, status without).
GUROBI_STATUS_MAP: dict[int, tuple[str, Status, Status]] = {
    1: ("LOADED", Status.ERROR, Status.ERROR),
    2: ("OPTIMAL", Status.OPTIMAL, Status.ERROR),
    3: ("INFEASIBLE", Status.INFEASIBLE, Status.INFEASIBLE),
    4: ("INF_OR_UNBD", Status.ERROR, Status.ERROR),
    5: ("UNBOUNDED", Status.ERROR, Status.ERROR),
    6: ("CUTOFF", Status.ERROR, Status.ERROR),
    7: ("ITERATION_LIMIT", Status.FEASIBLE, Status.TIME_LIMIT),
    8: ("NODE_LIMIT", Status.FEASIBLE, Status.TIME_LIMIT),
    9: ("TIME_LIMIT", Status.FEASIBLE, Status.TIME_LIMIT),
    10: ("SOLUTION_LIMIT", Status.FEASIBLE, Status.TIME_LIMIT),
    11: ("INTERRUPTED", Status.FEASIBLE, Status.TIME_LIMIT),
    12: ("NUMERIC", Status.FEASIBLE, Status.ERROR),
    13: ("SUBOPTIMAL", Status.FEASIBLE, Status.ERROR),
    14: ("INPROGRESS", Status.FEASIBLE, Status.ERROR),
    15: ("USER_OBJ_LIMIT", Status.FEASIBLE, Status.ERROR),
    16: ("WORK_LIMIT", Status.FEASIBLE, Status.TIME_LIMIT),
    17: ("MEM_LIMIT", Status.FEASIBLE, Status.ERROR),
    18: ("LOCALLY_OPTIMAL", Status.FEASIBLE, Status.ERROR),
    19: ("LOCALLY_INFEASIBLE", Status.ERROR, Status.ERROR),
}


def _import_gurobipy():
    try:
        import gurobipy
    except ImportError as exc:
        raise SolverError(
            "Gurobi is not available: install it with `pip install gurobipy` "
            "(or `pip install mtlmilp[gurobi]`), or use backend 'highs'"
        ) from exc
    return gurobipy


def _clip(v: np.ndarray) -> np.ndarray:
    return np.clip(np.asarray(v, dtype=float), -_INF, _INF)


def _row_form(lo: np.ndarray, hi: np.ndarray):
    """Split row bounds into Gurobi senses/rhs; ``ranged`` rows need a range column."""
    lo_f, hi_f = np.isfinite(lo), np.isfinite(hi)
    equal = lo_f & hi_f & (lo == hi)
    ranged = lo_f & hi_f & (lo < hi)
    sense = np.full(lo.shape, "<", dtype="<U1")
    rhs = np.where(hi_f, hi, _INF)
    only_lo = lo_f & ~hi_f
    sense[only_lo] = ">"
    rhs[only_lo] = lo[only_lo]
    sense[equal | ranged] = "="
    rhs[equal] = lo[equal]
    rhs[ranged] = 0.0
    return sense, rhs, ranged


class GurobiBackend(Backend):
    """A live Gurobi model of a :class:`~mtlmilp.encoding.model.MilpModel`.

    Solves the same problem as :class:`~mtlmilp.solvers.backends.highs.HighsBackend`
    (or its LP relaxation with ``relax=True``, by dual simplex, warm after edits).

    Raises
    ------
    SolverError
        If gurobipy is not installed or Gurobi rejects the model.
    SolverLicenseError
        From :meth:`solve`, when the model exceeds the licence.
    """

    def __init__(self, model: MilpModel, options: SolverOptions | None = None, relax: bool = False):
        gp = _import_gurobipy()
        self._gp = gp
        self.model = model
        self.options = options or SolverOptions()
        self.relax = bool(relax)
        opts = self.options
        try:
            env = gp.Env(empty=True)
            env.setParam("OutputFlag", 1 if opts.verbose else 0)
            env.start()
            m = gp.Model(env=env)
            m.Params.Threads = int(opts.threads)
            m.Params.Seed = int(opts.seed)
            m.Params.MIPGap = float(opts.mip_gap)
            if opts.time_limit is not None:
                m.Params.TimeLimit = float(opts.time_limit)
            if self.relax:
                m.Params.Method = 1  # dual simplex: warm after bound changes
        except gp.GurobiError as exc:
            raise SolverError(f"Gurobi could not start: {exc}") from exc
        self._env, self._m = env, m
        n = model.n_cols
        self._integrality = np.zeros(n, dtype=bool) if self.relax else model.integrality.copy()
        vtype = np.where(self._integrality, gp.GRB.INTEGER, gp.GRB.CONTINUOUS)
        xv = m.addMVar(n, lb=_clip(model.col_lo), ub=_clip(model.col_hi), obj=np.asarray(model.c, float),
                       vtype=vtype)
        self._vars: list = xv.tolist()
        if model.is_quadratic:
            # c'x + x' diag(q) x (a convex MIQP / QP)
            m.setMObjective(sp.diags(np.asarray(model.q, float)).tocsr(), np.asarray(model.c, float), 0.0,
                            xQ_L=xv, xQ_R=xv, xc=xv, sense=gp.GRB.MINIMIZE)
        self._constrs: list = []
        self._range_vars: list = []
        self._add_matrix_rows(model.A.tocsr(), np.asarray(model.row_lo, float), np.asarray(model.row_hi, float))
        m.update()

    def _add_matrix_rows(self, A: sp.csr_matrix, lo: np.ndarray, hi: np.ndarray) -> None:
        gp, m = self._gp, self._m
        r = A.shape[0]
        if r == 0:
            return
        sense, rhs, ranged = _row_form(lo, hi)
        k = int(np.count_nonzero(ranged))
        variables = self._vars
        if k:
            rv = m.addMVar(k, lb=lo[ranged], ub=hi[ranged]).tolist()
            P = sp.csr_matrix((-np.ones(k), (np.flatnonzero(ranged), np.arange(k))), shape=(r, k))
            A = sp.hstack([A, P], format="csr")
            variables = variables + rv
        x_all = gp.MVar.fromlist(variables)
        constrs = m.addMConstr(A, x_all, sense, rhs).tolist()
        self._constrs.extend(constrs)
        rmap = [None] * r
        if k:
            for j, i in enumerate(np.flatnonzero(ranged)):
                rmap[i] = rv[j]
        self._range_vars.extend(rmap)

    @property
    def n_cols(self) -> int:
        return len(self._vars)

    @property
    def n_rows(self) -> int:
        return len(self._constrs)

    @property
    def gurobi_model(self):
        """The underlying ``gurobipy.Model`` (for tests and advanced use; no algorithm of mtlmilp uses it)."""
        return self._m

    def set_time_limit(self, seconds: float | None) -> None:
        super().set_time_limit(seconds)
        self._m.Params.TimeLimit = self._gp.GRB.INFINITY if seconds is None else float(seconds)

    def set_presolve(self, on: bool) -> None:
        self._m.Params.Presolve = -1 if on else 0  # -1: Gurobi's automatic default

    # -- solving ----------------------------------------------------------
    def write_model(self, path: str) -> None:
        """Write the model with Gurobi's ``Model.write`` (``.mps`` or ``.lp``)."""
        try:
            self._m.update()
            self._m.write(str(path))
        except self._gp.GurobiError as exc:
            raise SolverError(f"Gurobi could not write {path}: {exc}") from exc

    def _progress_callback(self):
        """A Gurobi callback that stops on Ctrl-C (:mod:`mtlmilp.solvers.interrupt`) and reports incumbents
        (MIPSOL) and ticks (MIP) to ``options.progress``."""
        from mtlmilp.solvers import interrupt
        from mtlmilp.solvers.progress import Ticker

        GRB = self._gp.GRB
        ticker = Ticker(self.options.progress, "full") if self.options.progress is not None else None

        def callback(model, where):
            if interrupt.requested():
                model.terminate()
            if ticker is None:
                return
            if where == GRB.Callback.MIPSOL:
                ticker.emit("incumbent", model.cbGet(GRB.Callback.MIPSOL_NODCNT),
                            model.cbGet(GRB.Callback.MIPSOL_OBJ), model.cbGet(GRB.Callback.MIPSOL_OBJBND))
            elif where == GRB.Callback.MIP and ticker.due():
                best = model.cbGet(GRB.Callback.MIP_OBJBST)
                ticker.emit("tick", model.cbGet(GRB.Callback.MIP_NODCNT), best if abs(best) < _INF else None,
                            model.cbGet(GRB.Callback.MIP_OBJBND))

        return callback

    def solve(self) -> BackendResult:
        """Run Gurobi on the current model (see :data:`GUROBI_STATUS_MAP`)."""
        gp, m = self._gp, self._m
        t0 = time.perf_counter()
        try:
            callback = self._progress_callback()
            m.optimize(callback) if callback is not None else m.optimize()
        except gp.GurobiError as exc:
            if getattr(exc, "errno", None) == _SIZE_LIMIT_ERRNO:
                if self.model.is_quadratic:
                    raise SolverLicenseError(
                        f"the model has {m.NumVars} variables ({self.model.n_quadratic} with quadratic terms) "
                        f"and {m.NumConstrs} constraints; the Gurobi licence allows fewer (pip licence: "
                        f"{PIP_QUADRATIC_LIMIT} variables once the objective is quadratic). Use method 'bnb' "
                        f"(HiGHS) or a full licence"
                    ) from exc
                raise SolverLicenseError(
                    f"the model has {m.NumVars} variables and {m.NumConstrs} constraints; the Gurobi "
                    f"licence allows fewer (pip licence: {PIP_LICENSE_LIMIT} each). Use backend 'highs' "
                    f"or a full licence"
                ) from exc
            raise SolverError(f"Gurobi failed: {exc}") from exc
        solve_s = time.perf_counter() - t0
        code = int(m.Status)
        message = ""
        if code in GUROBI_STATUS_MAP:
            raw, with_sol, without_sol = GUROBI_STATUS_MAP[code]
        else:  # a status a newer gurobipy added: say so instead of a silent error
            raw, with_sol, without_sol = f"STATUS_{code}", Status.ERROR, Status.ERROR
            message = f"Gurobi status code {code} is not recognised by mtlmilp (treated as an error)"
        if raw == "INTERRUPTED":  # Ctrl-C (Gurobi catches SIGINT itself, or our callback terminated it)
            from mtlmilp.solvers import interrupt

            interrupt.note()
        has_sol = int(m.SolCount) > 0
        status = with_sol if has_sol else without_sol
        x = objective = bound = gap = None
        if has_sol and status.has_solution:
            x = np.asarray(m.getAttr("X", self._vars), dtype=float)
            objective = float(m.ObjVal)
        is_mip = bool(m.IsMIP)
        nodes = 0
        if is_mip:
            nodes = int(m.NodeCount)
            if status.has_solution or status is Status.TIME_LIMIT:
                try:
                    b = float(m.ObjBound)
                    bound = b if np.isfinite(b) and abs(b) < _INF else None
                    gap = float(m.MIPGap) if has_sol else None
                except (gp.GurobiError, AttributeError):
                    pass
        elif status is Status.OPTIMAL:
            bound, gap = objective, 0.0
        return BackendResult(status=status, raw_status=raw, x=x, objective=objective, bound=bound,
                             gap=gap, iterations=int(m.IterCount), nodes=nodes, solve_s=solve_s,
                             message=message)

    # -- live edits -------------------------------------------------------
    def change_row_bounds(self, idx, lo, hi) -> None:
        idx, lo, hi = bounds_pair(idx, lo, hi, self.n_rows, "row")
        if not idx.size:
            return
        m = self._m
        sense, rhs, ranged = _row_form(lo, hi)
        set_sense, set_rhs = [], []
        for j, i in enumerate(idx):
            c, rv = self._constrs[i], self._range_vars[i]
            if rv is not None:
                # a row stored with a range column keeps it: its bounds carry the row's bounds
                rv.LB, rv.UB = max(lo[j], -_INF), min(hi[j], _INF)
                continue
            if ranged[j]:
                rv = m.addVar(lb=lo[j], ub=hi[j])
                m.chgCoeff(c, rv, -1.0)
                self._range_vars[i] = rv
            set_sense.append(c)
            set_rhs.append(float(rhs[j]))
            c.Sense = str(sense[j])
        if set_rhs:
            m.setAttr("RHS", set_sense, set_rhs)
        m.update()

    def change_col_bounds(self, idx, lo, hi) -> None:
        idx, lo, hi = bounds_pair(idx, lo, hi, self.n_cols, "column")
        if idx.size:
            vs = [self._vars[i] for i in idx]
            self._m.setAttr("LB", vs, _clip(lo).tolist())
            self._m.setAttr("UB", vs, _clip(hi).tolist())
            self._m.update()

    def change_costs(self, idx, costs) -> None:
        idx, costs, _ = bounds_pair(idx, costs, costs, self.n_cols, "column")
        if idx.size:
            self._m.setAttr("Obj", [self._vars[i] for i in idx], costs.tolist())
            self._m.update()

    def set_integrality(self, idx, integer) -> None:
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        flags = np.broadcast_to(np.asarray(integer, dtype=bool), idx.shape)
        check_indices(idx, self.n_cols, "column")
        GRB = self._gp.GRB
        vs = [self._vars[i] for i in idx]
        self._m.setAttr("VType", vs, [GRB.INTEGER if f else GRB.CONTINUOUS for f in flags])
        self._integrality[idx] = flags
        self._m.update()

    def add_cols(self, lb, ub, cost=0.0, integer=False) -> np.ndarray:
        """Append columns with no matrix entries (``integer`` ignored when relaxed)."""
        lb = np.atleast_1d(np.asarray(lb, dtype=float))
        ub = np.broadcast_to(np.asarray(ub, dtype=float), lb.shape)
        cost = np.broadcast_to(np.asarray(cost, dtype=float), lb.shape)
        flags = np.broadcast_to(np.asarray(integer, dtype=bool), lb.shape) & (not self.relax)
        GRB = self._gp.GRB
        new = self._m.addMVar(lb.size, lb=_clip(lb), ub=_clip(ub), obj=cost,
                              vtype=np.where(flags, GRB.INTEGER, GRB.CONTINUOUS)).tolist()
        idx = np.arange(self.n_cols, self.n_cols + lb.size, dtype=np.int64)
        self._vars.extend(new)
        self._integrality = np.concatenate([self._integrality, flags])
        self._m.update()
        return idx

    def add_rows(self, rows, cols, vals, lo, hi) -> np.ndarray:
        """Append rows ``lo <= M x <= hi`` given as LOCAL COO triplets."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        lo_arr = np.atleast_1d(np.asarray(lo, dtype=float))
        hi_arr = np.atleast_1d(np.asarray(hi, dtype=float))
        r = max(lo_arr.size, hi_arr.size, int(rows.max()) + 1 if rows.size else 0)
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        check_indices(cols, self.n_cols, "column")
        A = sp.csr_matrix((np.asarray(vals, dtype=float).reshape(-1), (rows, cols)), shape=(r, self.n_cols))
        idx = np.arange(self.n_rows, self.n_rows + r, dtype=np.int64)
        self._add_matrix_rows(A, np.broadcast_to(lo_arr, (r,)).astype(float),
                              np.broadcast_to(hi_arr, (r,)).astype(float))
        self._m.update()
        return idx

    def set_start(self, x) -> None:
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != self.n_cols:
            raise SolverError(f"`x` has {x.size} entries, the model has {self.n_cols} columns")
        self._m.setAttr("Start", self._vars, x.tolist())
        self._m.update()

    def close(self) -> None:
        """Free the Gurobi model and environment now (idempotent; also done on garbage collection)."""
        if not isinstance(self._m, ClosedModel):
            self._m.dispose()
            self._env.dispose()
            self._m = self._env = ClosedModel("Gurobi")
