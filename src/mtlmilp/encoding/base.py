"""The model every method starts from: dynamics, bounds and cost, without the formula.

``full`` adds the whole formula's rows to it, ``critical`` the rows of the atoms it finds critical,
``bnb`` an LP of it with a bank of atom rows (:mod:`mtlmilp.solvers`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..logic.bounds import robustness_cap
from ..problem import Problem
from .dynamics import TrajectoryVars, encode_dynamics
from .model import MilpBuilder

__all__ = ["base_model", "robustness_column"]


def base_model(problem: Problem, builder: MilpBuilder | None = None,
               cost: str | None = "objective") -> tuple[MilpBuilder, TrajectoryVars]:
    """Dynamics, bounds and cost only: the paper's MILP-cur of Algorithm 1, step 1.

    ``cost`` is the form of the input/state cost (``"objective"``: the problem's own).
    """
    builder = builder or MilpBuilder()
    traj = encode_dynamics(
        builder, problem.system, problem.x0, problem.horizon_steps,
        input_weights=problem.input_weights, state_weights=problem.state_weights, x_ref=problem.x_ref,
        cost=problem.objective.cost_kind if cost == "objective" else cost,
    )
    if problem.fixed_inputs is not None:
        # Algorithm 2: the applied inputs are history; fixing them fixes the past states.
        cols = traj.u[: problem.fixed_inputs.shape[0]].reshape(-1)
        vals = problem.fixed_inputs.reshape(-1)
        builder.fix_columns(cols, vals)
    if problem.uses_inputs:
        traj = _with_input_signal(problem, traj)
    return builder, traj


def _with_input_signal(problem: Problem, traj: TrajectoryVars) -> TrajectoryVars:
    """``traj`` whose ``y`` columns are the formula's signal :math:`(y_k, u_k)` (:meth:`Problem.signal`).

    The input columns are the ``u_k`` columns themselves (``u_{N-1}`` again at step ``N``, the held
    input), bounded by the input bounds, so every encoder reads an input atom like an output atom.
    """
    m = problem.system.n_inputs
    held = np.vstack([traj.u, traj.u[-1:]])[:, :m]
    lo = np.broadcast_to(np.asarray(problem.system.input_lower, float)[:m], held.shape)
    hi = np.broadcast_to(np.asarray(problem.system.input_upper, float)[:m], held.shape)
    return replace(traj, y=np.hstack([traj.y, held]), y_lower=np.hstack([traj.y_lower, lo]),
                   y_upper=np.hstack([traj.y_upper, hi]))


def robustness_column(builder: MilpBuilder, problem: Problem, traj: TrajectoryVars,
                      y_lower=None, y_upper=None) -> tuple[int, float]:
    """The ``max_robustness`` column ``r`` in ``[rho_d, cap]`` with cost ``-1``; returns ``(column, cap)``.

    The cap comes from the output bounds ``y_lower``/``y_upper`` (default the trajectory's columns').
    """
    if y_lower is None or y_upper is None:
        y_lower, y_upper = traj.y_lower, traj.y_upper
    cap = robustness_cap(problem, y_lower, y_upper)
    col = int(builder.add_vars(1, problem.rho_d, cap, cost=-1.0, name="robustness")[0])
    return col, cap
