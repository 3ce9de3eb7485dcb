"""MILP encodings: the matrix-form model and builder, system dynamics, formulas.

Import submodules directly (``mtlmilp.encoding.model``,
``mtlmilp.encoding.dynamics``); this package re-exports only the core types.
"""

from mtlmilp.encoding.model import MilpBuilder, MilpModel

__all__ = ["MilpBuilder", "MilpModel"]
