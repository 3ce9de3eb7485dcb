"""System models: linear (:class:`LinearSystem`) and hybrid (:class:`MLDSystem`)."""

from mtlmilp.systems.disturbance import Disturbance, DisturbancePolicy
from mtlmilp.systems.library import double_integrator, thruster_double_integrator
from mtlmilp.systems.linear import DiscreteSystem, LinearSystem
from mtlmilp.systems.mld import MLDSystem, TrajectoryResidual

__all__ = [
    "DiscreteSystem",
    "Disturbance",
    "DisturbancePolicy",
    "LinearSystem",
    "MLDSystem",
    "TrajectoryResidual",
    "double_integrator",
    "thruster_double_integrator",
]
