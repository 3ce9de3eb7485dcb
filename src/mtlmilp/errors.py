"""The exception hierarchy: one root, every class also a built-in.

Catch :class:`MtlMilpError` to catch everything this package raises on purpose;
catch the built-in (``ValueError``, ``KeyError``, ``RuntimeError``) where that is
what the calling code already expects.
"""

from __future__ import annotations


class MtlMilpError(Exception):
    """Root of every error raised by mtlmilp."""


class SpecError(MtlMilpError, ValueError):
    """A formula is malformed or does not fit the problem (bounds, names)."""


class ParseError(SpecError):
    """A formula's text does not follow the grammar.

    ``line`` and ``column`` are 1-based; ``expected`` lists what the grammar
    would have accepted at that point.
    """

    def __init__(self, message: str, line: int, column: int, expected: tuple[str, ...] = ()):
        super().__init__(message)
        self.line = line
        self.column = column
        self.expected = expected


class UnknownRegionError(SpecError, KeyError):
    """A formula names a region that is not defined."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class RegionError(MtlMilpError, ValueError):
    """A polytope is empty, unbounded where a bound is needed, or malformed."""


class TrajectoryError(MtlMilpError, ValueError):
    """A trajectory has the wrong shape or does not cover the formula's horizon."""


class SystemModelError(MtlMilpError, ValueError):
    """A system's matrices, bounds or initial state are inconsistent."""


class ControllerError(MtlMilpError, ValueError):
    """The receding-horizon controller was given something it cannot act on: an invalid event,
    a step out of order or past the horizon, a measured state or region of the wrong shape."""


class ScenarioError(MtlMilpError, ValueError):
    """A scenario file is invalid; the message names the key path."""


class CampaignError(MtlMilpError, ValueError):
    """A campaign file (``mtlmilp sweep``) or its results folder is invalid; the message names the key."""


class EncodingError(MtlMilpError, ValueError):
    """A formula cannot be encoded (e.g. an unbounded output under a disjunction)."""


class SolverError(MtlMilpError, RuntimeError):
    """The MILP/LP solver failed or is not available."""


class BackendIndexError(SolverError, IndexError):
    """A row or column index outside a backend's live model (a caller's mistake, not bad input)."""


class SolverLicenseError(SolverError):
    """The solver's licence does not cover the model (e.g. Gurobi's pip licence:
    at most 2000 variables and 2000 linear constraints)."""


class SolverOptionsError(SolverError, ValueError):
    """An unknown backend name or an invalid solver option."""
