"""Reductions: the reformulations between the user's :class:`~mtlmilp.problem.Problem` and a method.

After cvxpy's ``reductions/``: each :class:`Reduction` maps a problem to an equivalent one
(``apply``) and the method's answer back to the problem it was given (``invert``, re-verified
there); :func:`solving_chain` is the chain :func:`mtlmilp.solve` runs: the dense-time strengthening
(:mod:`mtlmilp.reductions.dense_time`) and the rescaling of lengths (:mod:`mtlmilp.reductions.scaling`).
"""

from .chain import Chain, solving_chain
from .dense_time import StrengthenForDenseTime
from .reduction import Reduction
from .scaling import Rescale

__all__ = ["Chain", "Reduction", "Rescale", "StrengthenForDenseTime", "solving_chain"]
