"""Dense-time robustness of a system's trajectory: ``mtlmilp.robustness(..., continuous_time=True)``.

The monitor side of continuous time: the system's path between samples
(:mod:`mtlmilp.systems.intersample`) judged by the certified dense-time bound
(:mod:`mtlmilp.logic.dense`).  The synthesis side, the strengthening that turns a
continuous-time problem into a sampled one, is a reduction:
:mod:`mtlmilp.reductions.dense_time`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["dense_robustness_of", "continuous_path", "robustness"]


def continuous_path(system, x, u, y=None):
    """The path between samples of ``(x, u)`` (:func:`mtlmilp.systems.intersample.output_path`)."""
    from .systems.intersample import output_path

    return output_path(system, x, u, y)


def dense_robustness_of(formula, regions, system, x, u, y=None, output_names=None):
    """:func:`mtlmilp.logic.dense.dense_robustness` of a state/input trajectory of ``system``."""
    from .logic.dense import dense_robustness

    path = continuous_path(system, x, u, y)
    names = output_names if output_names is not None else getattr(system, "output_names", None)
    return dense_robustness(formula, path, regions, float(system.dt), names)


def robustness(formula, trajectory, regions=None, dt: float | None = None, *, output_names=None,
               semantics: str = "margin", allow_partial: bool = False, continuous_time: bool = False, system=None,
               inputs=None):
    """The monitor, at the samples or over dense time (``mtlmilp.robustness``).

    Without ``continuous_time`` this is :func:`mtlmilp.logic.robustness` (``trajectory`` are the
    output samples).  With ``continuous_time=True`` it returns the dense-time bound
    (:class:`~mtlmilp.logic.dense.DenseRobustness`, margin semantics): with ``system`` and
    ``inputs`` (shape (T-1, m)), ``trajectory`` are the **states** and the path between samples is
    the system's (exact ZOH when it has a continuous-time model, chords otherwise); without a
    system, ``trajectory`` are the outputs and the path is the straight chords between them.

    Parameters
    ----------
    formula : Formula or str
    trajectory : array_like, shape (T, p) or (T, n)
        Output samples ``dt`` seconds apart; with ``continuous_time`` and ``system``, the states.
    regions : mapping of name to Polytope
    dt : float
        Sample time in seconds; required (the time bounds are in seconds, a silent default would be a
        unit trap), except with ``system``, whose ``dt`` it is then.
    output_names : sequence of str, optional
        Column names for linear atoms (default ``x, y, z`` / ``y0, ...``, or the system's); this and
        the arguments after it are keyword-only.
    semantics : {"margin", "euclidean"}
        Only ``margin`` over dense time.
    allow_partial : bool
        Sampled only: accept a trajectory shorter than the horizon.
    continuous_time : bool
        Return the dense-time bound instead of the sampled robustness.
    system : LinearSystem or MLDSystem, optional
        Whose path runs between the samples (with ``inputs``).
    inputs : array_like, shape (T-1, m), optional
        The inputs held over each sample interval.

    Returns
    -------
    RobustnessResult or DenseRobustness

    Examples
    --------
    >>> import numpy as np
    >>> from mtlmilp import Polytope, robustness
    >>> from mtlmilp.systems import double_integrator
    >>> robot = double_integrator(1, dt=1.0, input_bounds=4.0)
    >>> x = np.array([[0.0, 0.0], [2.0, 4.0]])      # p(t) = 2 t^2 on [0, 1]
    >>> walls = {"wall": Polytope.box([0.2], [1.5])}
    >>> robustness("G !wall", x[:, :1], walls, dt=1.0).value   # both samples are outside
    0.2
    >>> bound = robustness("G !wall", x, walls, continuous_time=True, system=robot, inputs=[[4.0]])
    >>> round(bound.value, 3), bound.dip.between  # the arc goes 0.65 deep; a certified lower bound
    (-0.719, True)
    """
    from .logic import robustness as sampled

    if dt is None and system is not None:
        dt = system.dt
    if not continuous_time:
        return sampled(formula, trajectory, regions, dt, output_names=output_names, semantics=semantics,
                       allow_partial=allow_partial)
    if dt is None:
        from .errors import SpecError

        raise SpecError("`dt` is required: the sample time of the trajectory in seconds "
                        "(robustness(formula, trajectory, regions, dt))")
    from .errors import SpecError
    from .logic.dense import dense_robustness
    from .systems.intersample import output_path

    if semantics != "margin":
        raise SpecError("continuous_time robustness uses the margin semantics")
    if system is None:
        y = np.asarray(trajectory, dtype=float)
        path = output_path(None, y=y)
        object.__setattr__(path, "dt", float(dt))
        return dense_robustness(formula, path, regions, float(dt), output_names)
    if inputs is None:
        raise SpecError("continuous_time robustness of a system's states needs its `inputs`")
    names = output_names if output_names is not None else system.output_names
    return dense_robustness(formula, output_path(system, trajectory, inputs), regions, float(system.dt), names)
