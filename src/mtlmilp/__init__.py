"""mtlmilp: optimal controller synthesis from Metric Temporal Logic with MILP.

Implements Saha & Julius, "An MILP Approach for Real-time Optimal Controller
Synthesis with Metric Temporal Logic Specifications" (ACC 2016), and goes
beyond it with an exact lazy branch-and-bound.
"""

from . import _moved
from .errors import (
    ControllerError, EncodingError, MtlMilpError, ParseError, RegionError, ScenarioError, SolverError, SpecError,
    SystemModelError, TrajectoryError, UnknownRegionError,
)
from .geometry import Polytope
from .logic import Monitor, RobustnessResult, horizon, nnf, parse, polarity
from .problem import Problem
from .continuous import robustness
from .solvers.api import solve
from .result import SynthesisResult
from .status import Status
from .systems import Disturbance, DisturbancePolicy, LinearSystem, MLDSystem, double_integrator

_moved.install()  # old import paths of moved modules (mtlmilp.result, ...) for one release

# The receding-horizon controller is imported on first use (PEP 562): a one-shot
# `mtlmilp solve` does not need it, and it costs start-up time.
_LAZY = {"RecedingHorizonController": ".control", "run_receding_horizon": ".control"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__version__ = "0.1.0"

__all__ = [
    "ControllerError", "EncodingError", "Monitor", "Problem", "SynthesisResult", "solve", "MtlMilpError", "ParseError", "Polytope", "RegionError", "RobustnessResult",
    "ScenarioError", "SolverError", "SpecError", "Status", "SystemModelError", "TrajectoryError",
    "UnknownRegionError", "horizon", "nnf", "parse", "polarity", "robustness", "__version__",
    "Disturbance", "DisturbancePolicy", "LinearSystem", "MLDSystem", "double_integrator", "RecedingHorizonController",
    "run_receding_horizon",
]
