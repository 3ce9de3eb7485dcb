"""Receding-horizon control (the paper's Algorithm 2) and the plants it drives."""

from .plants import DisturbedPlant, DoubleIntegratorPlant, ModelPlant, NoisyMeasurement, UnicyclePlant, make_plant
from .rhc import (
    MarginShortfall, RecedingHorizonController, RecedingHorizonResult, RunVerdict, StepRecord, StepStatus,
    absent_region,
    available_methods,
    controller_for_scenario,    default_method, run_receding_horizon,
)

__all__ = [
    "DisturbedPlant", "DoubleIntegratorPlant", "MarginShortfall", "ModelPlant", "NoisyMeasurement", "RecedingHorizonController", "RecedingHorizonResult", "RunVerdict",
    "StepRecord", "StepStatus",
    "UnicyclePlant", "absent_region", "available_methods", "controller_for_scenario", "default_method", "make_plant",
    "run_receding_horizon",
]
