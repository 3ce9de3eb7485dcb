"""MTL formulas: syntax tree, parser, transformations and the robustness monitor."""

from .ast import (
    FALSE, TRUE, Always, And, Constant, Eventually, Formula, Implies, Interval, LinearPredicate, Not,
    Or, Region, Release, Until,
)
from .parser import parse
from .monitor import ChainLink, CriticalWitness, Monitor, RobustnessResult, default_output_names, robustness
from .transform import (
    check_bounds, check_regions, horizon, horizon_steps, interval_steps, is_nnf, nnf, polarity, regions,
    seconds_to_steps,
)

__all__ = [
    "FALSE", "TRUE", "Always", "And", "ChainLink", "Constant", "CriticalWitness", "Eventually", "Formula",
    "Implies", "Interval", "LinearPredicate", "Monitor", "Not", "Or", "Region", "Release", "RobustnessResult",
    "Until", "check_bounds", "check_regions", "default_output_names", "horizon", "horizon_steps",
    "interval_steps", "is_nnf", "nnf", "parse", "polarity", "regions", "robustness", "seconds_to_steps",
]
